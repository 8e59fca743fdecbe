//! Core types of radloc: numbers and points ([`math`]), the region of
//! interest ([`geometry`]), scenario files ([`scenario`]), the measurement
//! model of the paper ([`physics`]), seeded randomness ([`rng`]), the
//! largest sizes a scenario may ask for ([`limits`]), numbers for
//! messages ([`num`]) and files written whole ([`files`]).
//!
//! Units throughout: metres, seconds, counts per second (cps); angles in
//! radians counter-clockwise from +x. The frame is local, metric and
//! right-handed (x east, y north).
//!
//! Reference: T. Lazna, L. Zalud, "Localizing Multiple Radiation Sources
//! Actively with a Particle Filter".

pub mod files;
pub mod geometry;
pub mod limits;
pub mod math;
pub mod measurement;
pub mod num;
pub mod offset;
pub mod physics;
pub mod rng;
pub mod scenario;

pub use geometry::Region;
pub use math::{Point, Pose, Real};
pub use measurement::Measurement;
pub use scenario::{Scenario, ScenarioError};
