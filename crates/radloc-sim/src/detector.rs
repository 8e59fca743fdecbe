//! The simulated detector (algorithm.md §7).
//!
//! The true rate λ (cps) at the detector is counted over the sample period
//! Δt (s) by one of two models ([`CountModel`]):
//!
//! * **Paralyzable** (default): the counter itself. Photons arrive as a
//!   Poisson process of rate λ; an arrival is counted only if the previous
//!   arrival, counted or not, is at least τ earlier. Its mean is
//!   λ'Δt = λΔt·e^(−τλ) (paper eq. 7). Below [`EVENT_BY_EVENT_MAX`] expected
//!   arrivals it is simulated event by event; above, by its normal
//!   approximation with mean λ'Δt and variance λ'Δt(1 − 2τλe^(−τλ)),
//!   rounded and floored at 0.
//! * **Poisson**: Poisson(λ'Δt), simpler and slightly noisier near sources.
//!
//! The reading is counts / Δt (cps); the dead time is never inverted.
//! [`no_source_reading`] is the paper's no-source mode, Gaussian noise
//! N(μ, σ²) floored at 0.

use radloc_core::Real;
use radloc_core::physics::{dead_time, paralyzable_count_variance};
use radloc_core::rng::RadRng;
use radloc_core::scenario::{CountModel, DetectorParams};
use rand_distr::{Distribution, Exp1, Poisson, StandardNormal};

/// Largest expected number of arrivals λΔt simulated event by event; above
/// it the paralyzable counter uses its normal approximation.
pub const EVENT_BY_EVENT_MAX: Real = 2000.0;

/// Counts of a paralyzable counter with dead time `tau` (s) over a window
/// of `dt` (s) for a true rate `rate` (cps), simulated event by event.
///
/// The arrival process is stationary: by memorylessness the last arrival
/// before the window lies an Exp(λ) time before it, independent of the
/// first arrival inside, so the first arrival's predecessor is exactly as
/// in a process that has run forever. Cost: one exponential draw per
/// arrival (λΔt on average).
///
/// ```
/// use radloc_core::rng::{stream_rng, Stream};
/// use radloc_sim::detector::paralyzable_counts_event_by_event;
///
/// let mut rng = stream_rng(7, 0, Stream::Detector);
/// let n = paralyzable_counts_event_by_event(500.0, 2e-5, 1.0, &mut rng);
/// assert!(n > 350 && n < 650);
/// ```
pub fn paralyzable_counts_event_by_event(rate: Real, tau: Real, dt: Real, rng: &mut RadRng) -> u64 {
    if !(rate > 0.0 && dt > 0.0) {
        return 0;
    }
    // Work in units of 1/λ: gaps are Exp(1), the window is λΔt long and
    // the dead time λτ.
    let window = rate * dt;
    let dead = rate * tau;
    let back: Real = Exp1.sample(rng);
    let mut t: Real = Exp1.sample(rng);
    let mut gap = back + t;
    let mut counts = 0u64;
    while t <= window {
        counts += u64::from(gap >= dead);
        gap = Exp1.sample(rng);
        t += gap;
    }
    counts
}

/// Detected counts over one sample period for a true rate `true_rate`
/// (cps) at the detector, by the model of `params.counts`.
///
/// ```
/// use radloc_core::Scenario;
/// use radloc_core::rng::{stream_rng, Stream};
/// use radloc_sim::detector::detected_counts;
///
/// let det = Scenario::reference_site().detector;
/// let mut rng = stream_rng(1, 0, Stream::Detector);
/// // 50 kcps true rate, τ = 20 µs: the counter saturates near 18.4 kcps.
/// let n = detected_counts(50_000.0, &det, &mut rng);
/// assert!((17_500..19_300).contains(&n));
/// assert_eq!(detected_counts(0.0, &det, &mut rng), 0);
/// ```
pub fn detected_counts(true_rate: Real, params: &DetectorParams, rng: &mut RadRng) -> u64 {
    if true_rate.is_nan() || true_rate <= 0.0 {
        return 0;
    }
    let (tau, dt) = (params.dead_time, params.sample_period);
    match params.counts {
        CountModel::Paralyzable => {
            if true_rate * dt <= EVENT_BY_EVENT_MAX {
                paralyzable_counts_event_by_event(true_rate, tau, dt, rng)
            } else {
                let mean = dead_time(true_rate, tau) * dt;
                let sd = paralyzable_count_variance(true_rate, tau, dt).sqrt();
                let z: Real = StandardNormal.sample(rng);
                (mean + sd * z).round().max(0.0) as u64
            }
        }
        CountModel::Poisson => {
            let mean = dead_time(true_rate, tau) * dt;
            match Poisson::new(mean) {
                Ok(p) => {
                    let n: Real = p.sample(rng);
                    n as u64
                }
                // λ'Δt = 0 (underflow far beyond saturation) or absurdly large.
                Err(_) if mean > 1.0 => mean.round() as u64,
                Err(_) => 0,
            }
        }
    }
}

/// One reading (cps): [`detected_counts`] / Δt.
pub fn reading(true_rate: Real, params: &DetectorParams, rng: &mut RadRng) -> Real {
    detected_counts(true_rate, params, rng) as Real / params.sample_period
}

/// The paper's no-source mode: a reading drawn from N(`mean`, `sigma`²),
/// floored at 0 (cps).
pub fn no_source_reading(mean: Real, sigma: Real, rng: &mut RadRng) -> Real {
    let z: Real = StandardNormal.sample(rng);
    (mean + sigma * z).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_core::rng::{Stream, stream_rng};

    fn det(dt: Real, counts: CountModel) -> DetectorParams {
        DetectorParams {
            height: 0.5,
            dead_time: 2e-5,
            sample_period: dt,
            counts,
        }
    }

    /// Sample mean and unbiased variance of `n` draws.
    fn moments(n: usize, mut draw: impl FnMut() -> Real) -> (Real, Real) {
        let v: Vec<Real> = (0..n).map(|_| draw()).collect();
        let m = v.iter().sum::<Real>() / n as Real;
        let var = v.iter().map(|x| (x - m).powi(2)).sum::<Real>() / (n as Real - 1.0);
        (m, var)
    }

    #[test]
    fn paralyzable_mean_event_by_event() {
        // λ = 50 kcps, τ = 20 µs, Δt = 0.02 s: 1000 expected arrivals (event
        // by event). Mean λ'Δt = 1000·e^(−1) = 367.88 exactly (each arrival is
        // counted with probability e^(−λτ), independently of the window).
        let p = det(0.02, CountModel::Paralyzable);
        assert!(50_000.0 * p.sample_period <= EVENT_BY_EVENT_MAX);
        let mut rng = stream_rng(11, 0, Stream::Detector);
        let n = 20_000;
        let (m, var) = moments(n, || detected_counts(50_000.0, &p, &mut rng) as Real);
        let want = 50_000.0 * (-1.0f64).exp() * 0.02;
        let se = (var / n as Real).sqrt();
        assert!((m - want).abs() < 4.0 * se, "mean {m}, want {want} ± {se}");
        // The dead time matters: far below the λΔt = 1000 arrivals.
        assert!(m < 400.0);
    }

    #[test]
    fn paralyzable_variance_event_by_event() {
        // λ = 20 kcps, τ = 20 µs, Δt = 0.1 s (2000 arrivals, still event by
        // event): mean 1340.6, asymptotic variance λ'Δt(1 − 2τλe^(−τλ)) =
        // 621.7, far below the Poisson 1340.6. The window edges change the
        // variance by well under 1 count² (checked with 200 000 draws). The
        // sample variance of 20 000 near-normal draws has a relative
        // standard error of sqrt(2/20 000) = 1 %; tolerance 5 %.
        let p = det(0.1, CountModel::Paralyzable);
        let mut rng = stream_rng(12, 0, Stream::Detector);
        let (m, var) = moments(20_000, || detected_counts(20_000.0, &p, &mut rng) as Real);
        let want_m = dead_time(20_000.0, 2e-5) * 0.1;
        let want_v = paralyzable_count_variance(20_000.0, 2e-5, 0.1);
        assert!(
            (m - want_m).abs() < 4.0 * (var / 20_000.0).sqrt(),
            "mean {m} vs {want_m}"
        );
        assert!(
            (var / want_v - 1.0).abs() < 0.05,
            "variance {var} vs {want_v}"
        );
    }

    #[test]
    fn paralyzable_normal_regime() {
        // λ = 50 kcps over 1 s: 50 000 arrivals, the normal approximation.
        // Mean 18 394, variance 18 394·(1 − 2e^(−1)) = 4 860.
        let p = det(1.0, CountModel::Paralyzable);
        let mut rng = stream_rng(13, 0, Stream::Detector);
        let n = 20_000;
        let (m, var) = moments(n, || reading(50_000.0, &p, &mut rng));
        let want_m = 50_000.0 * (-1.0f64).exp();
        let want_v = paralyzable_count_variance(50_000.0, 2e-5, 1.0);
        assert!((want_v - 4860.5).abs() < 1.0);
        assert!(
            (m - want_m).abs() < 4.0 * (var / n as Real).sqrt(),
            "mean {m} vs {want_m}"
        );
        assert!(
            (var / want_v - 1.0).abs() < 0.05,
            "variance {var} vs {want_v}"
        );
    }

    #[test]
    fn event_by_event_agrees_with_normal_regime_at_the_switch() {
        // Just below and just above 2000 arrivals the two regimes must give
        // the same mean and variance (no jump in the noise near sources).
        let mut rng = stream_rng(14, 0, Stream::Detector);
        let tau = 2e-5;
        let dt = 0.04;
        let (m, var) = moments(10_000, || {
            paralyzable_counts_event_by_event(50_000.0, tau, dt, &mut rng) as Real
        });
        let want_m = dead_time(50_000.0, tau) * dt;
        let want_v = paralyzable_count_variance(50_000.0, tau, dt);
        assert!(
            (m - want_m).abs() < 4.0 * (var / 10_000.0).sqrt(),
            "{m} vs {want_m}"
        );
        // Relative SE of the variance 1.4 % (edge effects are far smaller): 8 %.
        assert!((var / want_v - 1.0).abs() < 0.08, "{var} vs {want_v}");
    }

    #[test]
    fn poisson_option_mean_and_variance() {
        let p = det(1.0, CountModel::Poisson);
        let mut rng = stream_rng(15, 0, Stream::Detector);
        let n = 20_000;
        let (m, var) = moments(n, || detected_counts(50_000.0, &p, &mut rng) as Real);
        let want = 50_000.0 * (-1.0f64).exp();
        assert!(
            (m - want).abs() < 4.0 * (want / n as Real).sqrt(),
            "mean {m}"
        );
        assert!((var / want - 1.0).abs() < 0.05, "variance {var}");
    }

    #[test]
    fn zero_rate_gives_zero_counts() {
        let mut rng = stream_rng(16, 0, Stream::Detector);
        for model in [CountModel::Paralyzable, CountModel::Poisson] {
            let p = det(1.0, model);
            assert_eq!(detected_counts(0.0, &p, &mut rng), 0);
            assert_eq!(detected_counts(-5.0, &p, &mut rng), 0);
            assert_eq!(detected_counts(Real::NAN, &p, &mut rng), 0);
            assert_eq!(reading(0.0, &p, &mut rng), 0.0);
        }
        // Far beyond saturation λ' underflows to 0: no panic, no counts.
        let p = det(1.0, CountModel::Poisson);
        assert_eq!(detected_counts(1e12, &p, &mut rng), 0);
    }

    #[test]
    fn low_rate_is_poisson_like() {
        // 500 cps, τλ = 0.01: mean 495.0, variance 495.0·(1 − 0.0198) = 485.2.
        let p = det(1.0, CountModel::Paralyzable);
        let mut rng = stream_rng(17, 0, Stream::Detector);
        let (m, var) = moments(20_000, || reading(500.0, &p, &mut rng));
        assert!((m - 495.02).abs() < 4.0 * (var / 20_000.0).sqrt(), "{m}");
        assert!((var / 485.2 - 1.0).abs() < 0.05, "{var}");
    }

    #[test]
    fn deterministic_per_seed() {
        for model in [CountModel::Paralyzable, CountModel::Poisson] {
            for rate in [500.0, 50_000.0] {
                let p = det(1.0, model);
                let draw = |seed| {
                    let mut rng = stream_rng(seed, 3, Stream::Detector);
                    (0..50)
                        .map(|_| detected_counts(rate, &p, &mut rng))
                        .collect::<Vec<_>>()
                };
                assert_eq!(draw(1), draw(1));
                assert_ne!(draw(1), draw(2));
            }
        }
    }

    #[test]
    fn no_source_readings() {
        let mut rng = stream_rng(18, 0, Stream::NoSource);
        let (m, var) = moments(20_000, || no_source_reading(500.0, 70.0, &mut rng));
        assert!((m - 500.0).abs() < 4.0 * 70.0 / (20_000.0f64).sqrt(), "{m}");
        assert!((var.sqrt() / 70.0 - 1.0).abs() < 0.03, "{}", var.sqrt());
        assert_eq!(no_source_reading(500.0, 0.0, &mut rng), 500.0);
        // Floored at 0.
        assert!((0..1000).all(|_| no_source_reading(10.0, 100.0, &mut rng) >= 0.0));
    }
}
