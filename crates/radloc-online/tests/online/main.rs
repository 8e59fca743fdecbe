//! Integration tests of the live mode (one binary, shared helpers).

mod bad_input;
mod common;
mod detection;
mod record;
mod tcp;
