//! Simulation and evaluation of radloc: the simulated site (sources, the
//! site's background field, the paralyzable detector), the survey engine
//! that every driver runs, whole surveys (active, systematic, replay), the
//! metrics of the paper's Table 2 and the Monte Carlo study.

pub mod csv_io;
pub mod detector;
pub mod engine;
pub mod field;
pub mod metrics;
pub mod site;
pub mod study;
pub mod study_io;
pub mod summary;
pub mod survey;
pub mod table;
pub use field::BackgroundField;
