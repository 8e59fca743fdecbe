//! One detector reading at a known pose: the input of the particle filter,
//! whoever gathered it (simulator, recorded CSV, live robot).

use crate::math::{Point, Real};
use serde::{Deserialize, Serialize};

/// A measurement z_t = (φ_t, ψ_t, ν_t) with its time and, when known, the
/// robot's heading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// Time (s).
    pub t: Real,
    /// Position (m).
    pub x: Real,
    pub y: Real,
    /// Heading (rad), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heading: Option<Real>,
    /// Detected count rate (cps), dead time included.
    pub cps: Real,
}

impl Measurement {
    pub fn position(&self) -> Point {
        Point::new(self.x, self.y)
    }
}
