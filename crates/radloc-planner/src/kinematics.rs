//! Differential-drive (unicycle) kinematics over one sample period
//! (algorithm.md §5.3): the exact arc.

use radloc_core::math::{Point, Pose, Real, wrap_angle};

/// Pose after driving (v, ω) for `dt` from `pose`, on the exact arc:
/// for ω ≠ 0, x' = x + v/ω (sin(θ + ωΔt) − sin θ),
/// y' = y − v/ω (cos(θ + ωΔt) − cos θ), θ' = θ + ωΔt; for ω = 0 the line.
pub fn arc(pose: Pose, v: Real, omega: Real, dt: Real) -> Pose {
    let th = pose.heading;
    if omega.abs() < 1e-12 {
        Pose::new(pose.x + v * dt * th.cos(), pose.y + v * dt * th.sin(), th)
    } else {
        let th2 = th + omega * dt;
        Pose::new(
            pose.x + v / omega * (th2.sin() - th.sin()),
            pose.y - v / omega * (th2.cos() - th.cos()),
            wrap_angle(th2),
        )
    }
}

/// Points along the arc, from the start to the end pose inclusive, no
/// further apart than `step` metres (and at least the two ends).
pub fn arc_points(pose: Pose, v: Real, omega: Real, dt: Real, step: Real) -> Vec<Point> {
    let len = (v * dt).abs();
    let k = ((len / step).ceil() as usize).max(1);
    (0..=k)
        .map(|i| arc(pose, v, omega, dt * i as Real / k as Real).position())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn straight_line() {
        let p = arc(Pose::new(1.0, 2.0, 0.0), 0.6, 0.0, 1.0);
        assert!((p.x - 1.6).abs() < 1e-12 && (p.y - 2.0).abs() < 1e-12 && p.heading == 0.0);
        let p = arc(Pose::new(0.0, 0.0, FRAC_PI_2), 0.5, 0.0, 2.0);
        assert!(p.x.abs() < 1e-12 && (p.y - 1.0).abs() < 1e-12);
    }

    #[test]
    fn quarter_turn() {
        // v = π/2 m/s, ω = π/2 rad/s for 1 s: a quarter circle of radius 1
        // from (0,0) heading +x ends at (1, 1) heading +y.
        let p = arc(Pose::new(0.0, 0.0, 0.0), FRAC_PI_2, FRAC_PI_2, 1.0);
        assert!((p.x - 1.0).abs() < 1e-12, "{p:?}");
        assert!((p.y - 1.0).abs() < 1e-12, "{p:?}");
        assert!((p.heading - FRAC_PI_2).abs() < 1e-12);
        // Turning right (ω < 0) mirrors it.
        let q = arc(Pose::new(0.0, 0.0, 0.0), FRAC_PI_2, -FRAC_PI_2, 1.0);
        assert!((q.x - 1.0).abs() < 1e-12 && (q.y + 1.0).abs() < 1e-12);
        // The paper's (0.4, π/4) for 1 s: radius 0.4/(π/4) = 0.50930 m,
        // end at (R sin 45°, R (1 − cos 45°)) = (0.36013, 0.14917).
        let r = arc(Pose::new(0.0, 0.0, 0.0), 0.4, PI / 4.0, 1.0);
        assert!(
            (r.x - 0.360_127).abs() < 1e-6 && (r.y - 0.149_170).abs() < 1e-6,
            "{r:?}"
        );
    }

    #[test]
    fn sampled_arc_has_fine_spacing() {
        let pts = arc_points(Pose::new(0.0, 0.0, 0.0), 0.6, 0.0, 1.0, 0.05);
        assert_eq!(pts.len(), 13);
        assert!(pts.windows(2).all(|w| w[0].dist(w[1]) <= 0.05 + 1e-12));
        // Turning in place: both ends are the same point.
        let pts = arc_points(Pose::new(1.0, 1.0, 0.0), 0.0, 1.0, 1.0, 0.05);
        assert_eq!(pts.len(), 2);
    }
}
