//! Scalars, points and poses used by every radloc crate.

use serde::{Deserialize, Serialize};

/// The scalar type of the whole toolkit.
pub type Real = f64;

/// Geometric tolerance (m) used for "on the edge" decisions.
pub const EPS_GEOM: Real = 1e-9;

/// A point of the local metric frame (m).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    pub x: Real,
    pub y: Real,
}

impl Point {
    pub const fn new(x: Real, y: Real) -> Self {
        Self { x, y }
    }

    /// Squared Euclidean distance to `other` (m²).
    #[inline]
    pub fn dist2(self, other: Point) -> Real {
        let dx = self.x - other.x;
        let dy = self.y - other.y;
        dx * dx + dy * dy
    }

    /// Euclidean distance to `other` (m).
    #[inline]
    pub fn dist(self, other: Point) -> Real {
        self.dist2(other).sqrt()
    }

    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

impl std::ops::Add for Point {
    type Output = Point;
    fn add(self, o: Point) -> Point {
        Point::new(self.x + o.x, self.y + o.y)
    }
}

impl std::ops::Sub for Point {
    type Output = Point;
    fn sub(self, o: Point) -> Point {
        Point::new(self.x - o.x, self.y - o.y)
    }
}

impl std::ops::Mul<Real> for Point {
    type Output = Point;
    fn mul(self, k: Real) -> Point {
        Point::new(self.x * k, self.y * k)
    }
}

impl From<[Real; 2]> for Point {
    fn from(a: [Real; 2]) -> Self {
        Point::new(a[0], a[1])
    }
}

/// A robot pose: position (m) and heading (rad, counter-clockwise from +x).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    pub x: Real,
    pub y: Real,
    pub heading: Real,
}

impl Pose {
    pub const fn new(x: Real, y: Real, heading: Real) -> Self {
        Self { x, y, heading }
    }

    pub fn position(&self) -> Point {
        Point::new(self.x, self.y)
    }
}

/// Wraps an angle to (-π, π].
pub fn wrap_angle(a: Real) -> Real {
    let two_pi = std::f64::consts::TAU;
    let mut r = a.rem_euclid(two_pi);
    if r > std::f64::consts::PI {
        r -= two_pi;
    }
    r
}

/// log(Σ exp(x_i)) computed stably; `-inf` for an empty slice or all `-inf`.
pub fn log_sum_exp(xs: &[Real]) -> Real {
    let m = xs.iter().copied().fold(Real::NEG_INFINITY, Real::max);
    if !m.is_finite() {
        return m;
    }
    let s: Real = xs.iter().map(|&x| (x - m).exp()).sum();
    m + s.ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances() {
        let a = Point::new(1.0, 2.0);
        let b = Point::new(4.0, 6.0);
        assert_eq!(a.dist2(b), 25.0);
        assert_eq!(a.dist(b), 5.0);
    }

    #[test]
    fn wraps_angles() {
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-12);
    }

    #[test]
    fn log_sum_exp_is_stable() {
        // log(e^1000 + e^1000) = 1000 + ln 2
        let v = log_sum_exp(&[1000.0, 1000.0]);
        assert!((v - (1000.0 + 2f64.ln())).abs() < 1e-12);
        assert_eq!(log_sum_exp(&[]), Real::NEG_INFINITY);
        assert_eq!(log_sum_exp(&[Real::NEG_INFINITY; 3]), Real::NEG_INFINITY);
    }
}
