//! The site's spatially varying terrestrial background (algorithm.md §7).
//!
//! The true background rate at a ground position p (m) is
//!
//! ```text
//! λ_B,true(p) = max(0, rate + f(p)),
//! f(p) = σ·sqrt(2/M)·Σ_k cos(ω_k·p + b_k),   k = 1..M,
//! ```
//!
//! a smooth Gaussian random field of standard deviation σ =
//! `variation_sigma` (cps) and squared-exponential correlation
//! exp(−d²/(2ℓ²)), ℓ = `variation_length` (m), built from M = 400 random
//! Fourier features with ω_k ~ N(0, I/ℓ²) and b_k ~ U(0, 2π) (Rahimi &
//! Recht's construction). The field belongs to the site: it is drawn from
//! `field_seed` only (stream [`Stream::Field`] of run 0), so every run of a
//! study sees the same terrain. `variation_sigma = 0` gives exactly the
//! constant `rate`, the paper's idealised model.
//!
//! Reference: A. Rahimi, B. Recht, "Random Features for Large-Scale Kernel
//! Machines", NIPS 2007.

use radloc_core::Point;
use radloc_core::Real;
use radloc_core::rng::{Stream, stream_rng};
use radloc_core::scenario::BackgroundParams;
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};

/// Number of random Fourier features of the field.
pub const FIELD_FEATURES: usize = 400;

/// The background field of a site: `rate` plus a smooth Gaussian random
/// field, floored at 0 (cps).
///
/// ```
/// use radloc_core::{Point, Scenario};
/// use radloc_sim::BackgroundField;
///
/// let site = Scenario::reference_site();
/// let field = BackgroundField::new(&site.background);
/// let r = field.rate_at(Point::new(10.0, 5.0));
/// assert!(r >= 0.0);
/// // The same seed gives the same terrain.
/// assert_eq!(r, BackgroundField::new(&site.background).rate_at(Point::new(10.0, 5.0)));
/// ```
#[derive(Debug, Clone)]
pub struct BackgroundField {
    rate: Real,
    /// σ·sqrt(2/M), the amplitude of every feature (cps).
    amplitude: Real,
    /// x components of the frequencies ω_k (rad/m).
    wx: Vec<Real>,
    /// y components of the frequencies ω_k (rad/m).
    wy: Vec<Real>,
    /// Phases b_k (rad).
    phase: Vec<Real>,
}

impl BackgroundField {
    /// Draws the field of a site from `params.field_seed`.
    pub fn new(params: &BackgroundParams) -> Self {
        let sigma = params.variation_sigma;
        if sigma.is_nan() || sigma <= 0.0 {
            return Self {
                rate: params.rate,
                amplitude: 0.0,
                wx: Vec::new(),
                wy: Vec::new(),
                phase: Vec::new(),
            };
        }
        let mut rng = stream_rng(params.field_seed, 0, Stream::Field);
        let inv_l = 1.0 / params.variation_length;
        let m = FIELD_FEATURES;
        let (mut wx, mut wy, mut phase) = (
            Vec::with_capacity(m),
            Vec::with_capacity(m),
            Vec::with_capacity(m),
        );
        for _ in 0..m {
            let nx: Real = StandardNormal.sample(&mut rng);
            let ny: Real = StandardNormal.sample(&mut rng);
            wx.push(nx * inv_l);
            wy.push(ny * inv_l);
            phase.push(rng.random_range(0.0..std::f64::consts::TAU));
        }
        Self {
            rate: params.rate,
            amplitude: sigma * (2.0 / m as Real).sqrt(),
            wx,
            wy,
            phase,
        }
    }

    /// The mean background `rate` (cps).
    pub fn mean_rate(&self) -> Real {
        self.rate
    }

    /// The zero-mean variation f(p) alone (cps), not floored.
    pub fn variation_at(&self, p: Point) -> Real {
        let s: Real = self
            .wx
            .iter()
            .zip(&self.wy)
            .zip(&self.phase)
            .map(|((&wx, &wy), &b)| (wx * p.x + wy * p.y + b).cos())
            .sum();
        self.amplitude * s
    }

    /// The true background rate at ground position `p` (cps):
    /// `rate + f(p)`, floored at 0.
    pub fn rate_at(&self, p: Point) -> Real {
        if self.wx.is_empty() {
            return self.rate;
        }
        (self.rate + self.variation_at(p)).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_core::rng::RadRng;
    use rand::SeedableRng;

    fn params(sigma: Real, length: Real, seed: u64) -> BackgroundParams {
        BackgroundParams {
            rate: 500.0,
            variation_sigma: sigma,
            variation_length: length,
            field_seed: seed,
            no_source_mean: 500.0,
            no_source_sigma: 70.0,
        }
    }

    fn random_points(n: usize, side: Real, seed: u64) -> Vec<Point> {
        let mut rng = RadRng::seed_from_u64(seed);
        (0..n)
            .map(|_| Point::new(rng.random_range(0.0..side), rng.random_range(0.0..side)))
            .collect()
    }

    #[test]
    fn deterministic_for_a_seed_and_distinct_across_seeds() {
        let a = BackgroundField::new(&params(65.0, 3.0, 1));
        let b = BackgroundField::new(&params(65.0, 3.0, 1));
        let c = BackgroundField::new(&params(65.0, 3.0, 2));
        let p = Point::new(3.7, -12.25);
        assert_eq!(a.rate_at(p), b.rate_at(p));
        assert_ne!(a.rate_at(p), c.rate_at(p));
        assert_eq!(a.wx.len(), FIELD_FEATURES);
    }

    #[test]
    fn zero_sigma_is_the_constant_rate() {
        let f = BackgroundField::new(&params(0.0, 3.0, 1));
        for p in random_points(100, 50.0, 3) {
            assert_eq!(f.rate_at(p), 500.0);
        }
    }

    #[test]
    fn floored_at_zero() {
        // σ far above the rate: many points would go negative without the floor.
        let mut p = params(400.0, 3.0, 1);
        p.rate = 10.0;
        let f = BackgroundField::new(&p);
        let pts = random_points(2000, 200.0, 4);
        assert!(pts.iter().all(|&q| f.rate_at(q) >= 0.0));
        assert!(pts.iter().any(|&q| f.rate_at(q) == 0.0));
    }

    #[test]
    fn spatial_standard_deviation_is_sigma() {
        // Over a domain much larger than ℓ, the spatial variance of ONE
        // realisation of the feature sum tends to σ² exactly: each cosine
        // averages to 1/2 in square, cross terms of distinct frequencies
        // average to 0. With 40 000 random points in a 300ℓ × 300ℓ square
        // the sampling error of the standard deviation is about 0.4 %, and
        // the residual cross terms of close frequency pairs about 1 %; the
        // band 0.95..1.05·σ leaves ample room while still failing for a
        // wrong amplitude (e.g. a missing sqrt(2)).
        let sigma = 65.0;
        let l = 3.0;
        let f = BackgroundField::new(&params(sigma, l, 1));
        let pts = random_points(40_000, 300.0 * l, 5);
        let v: Vec<Real> = pts.iter().map(|&p| f.variation_at(p)).collect();
        let n = v.len() as Real;
        let mean = v.iter().sum::<Real>() / n;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<Real>() / (n - 1.0)).sqrt();
        assert!((0.95 * sigma..1.05 * sigma).contains(&sd), "sd {sd}");
        assert!(mean.abs() < 0.05 * sigma, "mean {mean}");
        // The floored rate keeps the mean rate.
        let r = pts.iter().map(|&p| f.rate_at(p)).sum::<Real>() / n;
        assert!((r - 500.0).abs() < 0.05 * sigma, "mean rate {r}");
    }

    #[test]
    fn correlation_at_one_length_is_exp_minus_half() {
        // For one realisation the spatial autocovariance at lag h is
        // σ²·(1/M)·Σ cos(ω_k·h), a Monte Carlo estimate of exp(−|h|²/(2ℓ²)).
        // At |h| = ℓ, cos(ω·h) with ω·h ~ N(0, 1) has a variance of 0.200,
        // so one realisation's correlation has a standard deviation of
        // sqrt(0.2/400) = 0.022 about exp(−1/2) = 0.6065. Averaging 8 seeds
        // and the x and y lags (16 estimates, the two lags of one seed
        // nearly independent) gives about 0.006; the spatial sampling error
        // (4000 points per seed) adds about as much. Tolerance 0.04 is more
        // than 4 standard errors.
        let l = 3.0;
        let want = (-0.5f64).exp();
        let mut sum = 0.0;
        let mut k = 0;
        for seed in 1..=8u64 {
            let f = BackgroundField::new(&params(65.0, l, seed));
            let pts = random_points(4000, 100.0 * l, 100 + seed);
            for lag in [Point::new(l, 0.0), Point::new(0.0, l)] {
                let a: Vec<Real> = pts.iter().map(|&p| f.variation_at(p)).collect();
                let b: Vec<Real> = pts.iter().map(|&p| f.variation_at(p + lag)).collect();
                sum += correlation(&a, &b);
                k += 1;
            }
        }
        let r = sum / k as Real;
        assert!((r - want).abs() < 0.04, "correlation {r}, want {want}");
    }

    fn correlation(a: &[Real], b: &[Real]) -> Real {
        let n = a.len() as Real;
        let ma = a.iter().sum::<Real>() / n;
        let mb = b.iter().sum::<Real>() / n;
        let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
        for (x, y) in a.iter().zip(b) {
            sab += (x - ma) * (y - mb);
            saa += (x - ma) * (x - ma);
            sbb += (y - mb) * (y - mb);
        }
        sab / (saa * sbb).sqrt()
    }
}
