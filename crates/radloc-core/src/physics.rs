//! The measurement model of the paper (eqs. 6-8, algorithm.md §2).
//!
//! * Expected true rate at the detector: λ = λ_B + Σ_j λ_j / (d_j² + D²),
//!   with λ_j the source's mean count rate at 1 m (cps) and D the detector
//!   height (m).
//! * Paralyzable dead time: λ' = λ·exp(−τλ). Only ever evaluated forwards,
//!   never inverted.
//! * Likelihood kernel: N(ν; λ', κλ'/Δt), in logs.

use crate::math::{Point, Real};

/// Floor of a detected rate before it enters a logarithm or a division (cps).
pub const RATE_FLOOR: Real = 1e-9;

/// ln(2π).
pub const LN_2PI: Real = 1.837_877_066_409_345_3;

/// One point source: position (m) and mean count rate at 1 m (cps).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Source {
    pub x: Real,
    pub y: Real,
    pub intensity: Real,
}

/// Contribution of one source at horizontal squared distance `d2` (m²)
/// seen by a detector at height `height` (m): λ_j / (d² + D²).
#[inline(always)]
pub fn source_rate(intensity: Real, d2: Real, height: Real) -> Real {
    intensity / (d2 + height * height)
}

/// Expected true rate (eq. 6) at `p` for background `background` and
/// `sources`, detector height `height`.
pub fn expected_rate(p: Point, background: Real, sources: &[Source], height: Real) -> Real {
    background
        + sources
            .iter()
            .map(|s| source_rate(s.intensity, p.dist2(Point::new(s.x, s.y)), height))
            .sum::<Real>()
}

/// Paralyzable dead time (eq. 7): λ' = λ·exp(−τλ).
#[inline(always)]
pub fn dead_time(rate: Real, tau: Real) -> Real {
    rate * (-tau * rate).exp()
}

/// The detected rate at which the paralyzable counter peaks, 1/(eτ).
pub fn dead_time_peak(tau: Real) -> Real {
    1.0 / (std::f64::consts::E * tau)
}

/// No counter reports more than this (cps): one count per nanosecond. The
/// bound of [`max_plausible_rate`] without dead time.
pub const MAX_RATE_ANY_DETECTOR: Real = 1e9;

/// The highest detected rate (cps) a reading of a paralyzable counter with
/// dead time `tau` (s), counted over `dt` (s), can plausibly show: above
/// it the reading is a fault (a corrupt value, another unit), not data.
///
/// The counter's mean never exceeds its peak 1/(eτ) ([`dead_time_peak`]).
/// The bound leaves room for two things: a dead time up to half the one
/// configured (twice the peak, c = 2/(eτ)), and the count noise at that
/// rate, ten standard deviations of a Poisson count over Δt, 10·√(c/Δt).
/// So the bound is c + 10·√(c/Δt), and at most
/// [`MAX_RATE_ANY_DETECTOR`] (also the bound when τ = 0). For the
/// reference detector (τ = 20 µs, Δt = 1 s): 38 706 cps, against a peak of
/// 18 394 cps.
///
/// ```
/// use radloc_core::physics::{dead_time_peak, max_plausible_rate};
///
/// let m = max_plausible_rate(2e-5, 1.0);
/// assert!((m - 38_706.0).abs() < 1.0);
/// assert!(m > 2.0 * dead_time_peak(2e-5));
/// assert_eq!(max_plausible_rate(0.0, 1.0), 1e9);
/// ```
pub fn max_plausible_rate(tau: Real, dt: Real) -> Real {
    if tau <= 0.0 {
        return MAX_RATE_ANY_DETECTOR;
    }
    let c = 2.0 * dead_time_peak(tau);
    (c + 10.0 * (c / dt).sqrt()).min(MAX_RATE_ANY_DETECTOR)
}

/// Log of the likelihood kernel (eq. 8): ln N(ν; λ', κλ'/Δt), with λ'
/// floored at [`RATE_FLOOR`].
#[inline(always)]
pub fn log_kernel(nu: Real, detected: Real, kappa: Real, dt: Real) -> Real {
    let l = detected.max(RATE_FLOOR);
    let var = kappa * l / dt;
    let d = nu - l;
    -0.5 * (LN_2PI + var.ln()) - d * d / (2.0 * var)
}

/// Principal branch W₀ of the Lambert W function for x ≥ −1/e.
/// Returns NaN below −1/e.
pub fn lambert_w0(x: Real) -> Real {
    let branch = -1.0 / std::f64::consts::E;
    if x < branch {
        return Real::NAN;
    }
    if x == 0.0 {
        return 0.0;
    }
    // Initial guess: series about the branch point, or log form for large x.
    let mut w = if x < -0.3 {
        let p = (2.0 * (std::f64::consts::E * x + 1.0)).sqrt();
        -1.0 + p - p * p / 3.0
    } else if x < 3.0 {
        x / (1.0 + x)
    } else {
        let l = x.ln();
        l - l.ln()
    };
    for _ in 0..50 {
        let ew = w.exp();
        let f = w * ew - x;
        let wp1 = w + 1.0;
        if wp1.abs() < 1e-15 {
            break;
        }
        // Halley's step.
        let dw = f / (ew * wp1 - (w + 2.0) * f / (2.0 * wp1));
        w -= dw;
        if dw.abs() <= 1e-15 * (1.0 + w.abs()) {
            break;
        }
    }
    w
}

/// The lower true rate whose paralyzable reading is `detected`:
/// λ = −W₀(−τν)/τ, defined when τν ≤ 1/e. `None` above the peak.
pub fn lower_true_rate(detected: Real, tau: Real) -> Option<Real> {
    if tau <= 0.0 {
        return Some(detected);
    }
    let x = -tau * detected;
    if x < -1.0 / std::f64::consts::E {
        return None;
    }
    Some(-lambert_w0(x) / tau)
}

/// Variance of the paralyzable count over Δt for a true rate λ (normal
/// approximation): λ'Δt (1 − 2τλ e^(−τλ)).
pub fn paralyzable_count_variance(rate: Real, tau: Real, dt: Real) -> Real {
    let e = (-tau * rate).exp();
    (rate * e * dt * (1.0 - 2.0 * tau * rate * e)).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expected_rate_by_hand() {
        // One source of 1000 cps at 1 m, 3-4-5 triangle away, D = 0.5:
        // 500 + 1000 / (25 + 0.25) = 500 + 39.603960...
        let s = [Source {
            x: 3.0,
            y: 4.0,
            intensity: 1000.0,
        }];
        let l = expected_rate(Point::new(0.0, 0.0), 500.0, &s, 0.5);
        assert!((l - (500.0 + 1000.0 / 25.25)).abs() < 1e-12);
        assert!((l - 539.603_960_396_04).abs() < 1e-9);
        // Reference site: S1 at its own position reads 19000/0.25 + bg.
        let s1 = [Source {
            x: 12.5,
            y: 6.5,
            intensity: 19000.0,
        }];
        assert_eq!(expected_rate(Point::new(12.5, 6.5), 0.0, &s1, 0.5), 76000.0);
    }

    #[test]
    fn dead_time_by_hand() {
        // 76 000 cps with τ = 20 µs: 76000·e^(−1.52) = 76000·0.218712 = 16 622.10
        let d = dead_time(76000.0, 2e-5);
        assert!((d - 76000.0 * (-1.52f64).exp()).abs() < 1e-9);
        assert!((d - 16_622.103).abs() < 0.001, "{d}");
        // The peak is 1/(eτ) = 18 393.97 cps at λ = 1/τ.
        assert!((dead_time(5e4, 2e-5) - dead_time_peak(2e-5)).abs() < 1e-9);
        assert!((dead_time_peak(2e-5) - 18_393.972).abs() < 1e-3);
    }

    #[test]
    fn plausible_rate_by_hand() {
        // τ = 20 µs, Δt = 1 s: c = 2/(e·2e-5) = 36 787.944, √c = 191.797,
        // c + 1917.97 = 38 705.96.
        let c = 2.0 / (std::f64::consts::E * 2e-5);
        assert!((c - 36_787.944).abs() < 1e-3);
        let m = max_plausible_rate(2e-5, 1.0);
        assert!((m - (c + 10.0 * c.sqrt())).abs() < 1e-9);
        assert!((m - 38_705.96).abs() < 0.01, "{m}");
        // A shorter period is noisier: Δt = 0.01 s adds 10·√(100 c).
        let m = max_plausible_rate(2e-5, 0.01);
        assert!((m - (c + 100.0 * c.sqrt())).abs() < 1e-9);
        // Above every simulated reading: the peak plus its noise.
        assert!(max_plausible_rate(2e-5, 1.0) > dead_time_peak(2e-5) + 10.0 * 136.0);
        // No dead time, or a tiny one: the absolute bound.
        assert_eq!(max_plausible_rate(0.0, 1.0), MAX_RATE_ANY_DETECTOR);
        assert_eq!(max_plausible_rate(1e-12, 1.0), MAX_RATE_ANY_DETECTOR);
    }

    #[test]
    fn log_kernel_by_hand() {
        // ν = λ' = 500, κ = 225, Δt = 1: −½ ln(2π·112 500) = −½·13.46859 = −6.73429
        let v = log_kernel(500.0, 500.0, 225.0, 1.0);
        let want = -0.5 * (2.0 * std::f64::consts::PI * 112_500.0f64).ln();
        assert!((v - want).abs() < 1e-12);
        assert!((v - (-6.73429)).abs() < 1e-5, "{v}");
        // One kernel standard deviation away: minus one half more.
        let sd = (225.0f64 * 500.0).sqrt();
        let v1 = log_kernel(500.0 + sd, 500.0, 225.0, 1.0);
        assert!((v - v1 - 0.5).abs() < 1e-12);
        // The floor keeps it finite.
        assert!(log_kernel(500.0, 0.0, 225.0, 1.0).is_finite());
    }

    #[test]
    fn lambert_w_inverts_dead_time() {
        assert!((lambert_w0(std::f64::consts::E) - 1.0).abs() < 1e-12);
        assert!((lambert_w0(-1.0 / std::f64::consts::E) + 1.0).abs() < 1e-6);
        for &l in &[10.0, 500.0, 16000.0, 49_000.0] {
            let nu = dead_time(l, 2e-5);
            let back = lower_true_rate(nu, 2e-5).unwrap();
            assert!((back - l).abs() / l < 1e-9, "{l} -> {back}");
        }
        assert_eq!(lower_true_rate(20_000.0, 2e-5), None);
    }

    #[test]
    fn paralyzable_variance_by_hand() {
        // Far below saturation the count is Poisson: variance ≈ mean.
        let v = paralyzable_count_variance(100.0, 2e-5, 1.0);
        let mean = dead_time(100.0, 2e-5);
        assert!((v - mean * (1.0 - 2.0 * 2e-5 * 100.0 * (-2e-3f64).exp())).abs() < 1e-9);
        assert!((v / mean - 1.0).abs() < 0.005);
    }
}
