//! The regularized particle filter (algorithm.md §3): prior, log-domain
//! correction, N_eff, low-variance resampling below N_thr, regularisation,
//! birth and death. It is independent of how the data were gathered: the
//! simulator, a CSV replay and a live robot all drive [`ParticleFilter::step`].

use crate::align::ReferenceMatch;
use crate::estimate::{Estimate, estimate, estimate_with};
use crate::particles::ParticleSet;
use crate::regularize::{MoveCounts, birth_death, jitter, jitter_scaled, random_walk_scale};
use crate::resample::low_variance;
use radloc_core::Region;
use radloc_core::math::{Point, Real};
use radloc_core::measurement::Measurement;
use radloc_core::physics::{LN_2PI, Source};
use radloc_core::rng::RadRng;
use radloc_core::scenario::{FilterParams, Scenario};
use rand::RngExt;
use rand_distr::{Distribution, Gamma};
use std::sync::Arc;
use thiserror::Error;

/// Particles per parallel task of the history's likelihood.
const HISTORY_CHUNK: usize = 2048;

/// What the filter needs to know besides its own parameters.
#[derive(Debug, Clone)]
pub struct FilterConfig {
    pub params: FilterParams,
    /// Detector height D (m).
    pub height: Real,
    /// Dead time τ (s).
    pub dead_time: Real,
    /// Sample period Δt (s).
    pub sample_period: Real,
    pub region: Region,
}

impl FilterConfig {
    pub fn from_scenario(s: &Scenario) -> Self {
        Self {
            params: s.filter,
            height: s.detector.height,
            dead_time: s.detector.dead_time,
            sample_period: s.detector.sample_period,
            region: s.region.clone(),
        }
    }
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum FilterError {
    #[error("measurement at t = {t}: {what}")]
    BadMeasurement { t: Real, what: String },
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// Iteration number, from 1.
    pub iteration: usize,
    /// N_eff after the correction, before any resampling.
    pub n_eff: Real,
    pub resampled: bool,
    /// log m_t, m_t = (1/N) Σ ŵ_i: the predictive likelihood over N.
    pub log_mean_weight: Real,
    /// log(m_t / mean(m_1..m_t)): the planner switch's quantity (§5.2).
    pub log_relative_mean_weight: Real,
    pub moves: MoveCounts,
}

/// The particle filter.
#[derive(Debug, Clone)]
pub struct ParticleFilter {
    cfg: FilterConfig,
    rng: RadRng,
    /// The particles. They change only at a resampling, which replaces
    /// them: a holder of [`ParticleFilter::shared_particles`] keeps the set
    /// it was given.
    ps: Arc<ParticleSet>,
    log_w: Vec<Real>,
    w: Vec<Real>,
    scratch: Vec<Real>,
    iteration: usize,
    /// logsumexp of log m_1..log m_t.
    log_m_sum: Real,
    last: Option<StepInfo>,
    fallbacks: usize,
    /// Bumped whenever the particles change (resampling).
    epoch: u64,
    reference_match: ReferenceMatch,
    /// Buffers reused by resampling.
    spare: Option<Box<(ParticleSet, ParticleSet)>>,
    /// With checked moves (`filter.history_moves`): every measurement so
    /// far (position, reading) and, per particle in the order of `ps`, the
    /// sum of its log kernel over them.
    history: Vec<(Point, Real)>,
    history_ll: Vec<Real>,
}

/// The prior probability of r sources (algorithm.md §3.2 Decision):
/// P(r) ∝ r_max + 1 − r for r = 1..r_max, 0 otherwise.
pub fn prior_count_probability(r: usize, r_max: usize) -> Real {
    if r == 0 || r > r_max {
        return 0.0;
    }
    let total = (r_max * (r_max + 1) / 2) as Real;
    (r_max + 1 - r) as Real / total
}

/// The source count of the prior for a uniform draw `u` ∈ [0, 1): the
/// inverse of its cumulative distribution.
pub fn prior_count(u: Real, r_max: usize) -> usize {
    let mut c = 0.0;
    for r in 1..=r_max {
        c += prior_count_probability(r, r_max);
        if u < c {
            return r;
        }
    }
    r_max
}

/// Draws the prior (algorithm.md §3.2) into a new particle set.
pub fn draw_prior(cfg: &FilterConfig, rng: &mut RadRng) -> ParticleSet {
    let p = &cfg.params;
    let n = p.particles;
    let rmax = p.max_sources;
    let mut ps = ParticleSet::zeros(n, rmax);

    let gamma = Gamma::new(p.intensity_shape, p.intensity_scale).expect("validated parameters");
    let (min, max) = cfg.region.bbox();
    let mut sources = Vec::with_capacity(rmax);
    for i in 0..n {
        let r = prior_count(rng.random::<Real>(), rmax);
        let bg = rng.random_range(p.background_min..p.background_max);
        sources.clear();
        for _ in 0..r {
            let pos = loop {
                let q = Point::new(
                    rng.random_range(min.x..=max.x),
                    rng.random_range(min.y..=max.y),
                );
                if cfg.region.in_boundary(q) {
                    break q;
                }
            };
            sources.push(Source {
                x: pos.x,
                y: pos.y,
                intensity: gamma.sample(rng),
            });
        }
        ps.set_particle(i, bg, &sources);
    }
    ps.sort_by_count();
    ps
}

impl ParticleFilter {
    /// A filter initialised from the prior, drawing from `rng`.
    pub fn new(cfg: FilterConfig, mut rng: RadRng) -> Self {
        let ps = draw_prior(&cfg, &mut rng);
        Self::from_particles(cfg, ps, rng)
    }

    /// A filter over a given particle set with uniform weights.
    pub fn from_particles(cfg: FilterConfig, ps: ParticleSet, rng: RadRng) -> Self {
        let n = ps.len();
        let r_max = ps.r_max();
        let spare = || ParticleSet::zeros(n, r_max);
        Self {
            cfg,
            rng,
            log_w: vec![-(n as Real).ln(); n],
            w: vec![1.0 / n as Real; n],
            scratch: vec![0.0; n],
            ps: Arc::new(ps),
            iteration: 0,
            log_m_sum: Real::NEG_INFINITY,
            last: None,
            fallbacks: 0,
            epoch: 0,
            reference_match: ReferenceMatch::default(),
            spare: Some(Box::new((spare(), spare()))),
            history: Vec::new(),
            history_ll: Vec::new(),
        }
    }

    /// Whether moves are checked against the measurement history.
    fn checks_moves(&self) -> bool {
        self.cfg.params.checked_sweeps() > 0
    }

    /// The kernel of reading `nu` (`filter.kernel`).
    fn kernel_for(&self, nu: Real) -> crate::simd::KernelTerm {
        let c = &self.cfg;
        let kappa_dt = c.params.kappa / c.sample_period;
        crate::simd::KernelTerm::new(
            nu,
            c.dead_time,
            -0.5 * (LN_2PI + kappa_dt.ln()),
            0.5 / kappa_dt,
            c.params.kernel_form() == radloc_core::scenario::KernelForm::Reading,
        )
    }

    /// Σ over the measurement history of the log kernel of every particle
    /// of `ps`, into `out` (length N). Particles are summed in chunks of
    /// [`HISTORY_CHUNK`] on rayon; each particle's sum runs over the
    /// history in order, so the result does not depend on the threads.
    fn history_log_kernel(&self, ps: &ParticleSet, out: &mut [Real]) {
        use rayon::prelude::*;
        let height = self.cfg.height;
        let slots = ps.max_count();
        // Each reading's kernel constants once, for every chunk.
        let terms: Vec<_> = self
            .history
            .iter()
            .map(|&(_, nu)| self.kernel_for(nu))
            .collect();
        out.par_chunks_mut(HISTORY_CHUNK)
            .enumerate()
            .for_each(|(k, acc)| {
                acc.fill(0.0);
                let mut rates = vec![0.0; acc.len()];
                for (&(p, _), t) in self.history.iter().zip(&terms) {
                    ps.true_rates_range_at(p, height, slots, k * HISTORY_CHUNK, &mut rates);
                    crate::simd::add_log_kernel(&rates, acc, t);
                }
            });
    }

    /// The Metropolis-Hastings check of proposed particles `ps` against
    /// their `parent`s (same order; both sorted by count is fastest): each
    /// is kept with probability min(1, L(proposed)/L(parent)) under the
    /// whole history's kernel, else it becomes its parent again.
    /// `ll` holds the parents' history sums on entry, the kept particles'
    /// on return. Returns the number rejected.
    fn check_against_history(
        &mut self,
        ps: &mut ParticleSet,
        parent: &ParticleSet,
        ll: &mut [Real],
    ) -> usize {
        let n = ps.len();
        let mut proposed = vec![0.0; n];
        self.history_log_kernel(ps, &mut proposed);
        let mut rejected = 0;
        for i in 0..n {
            let a = proposed[i] - ll[i];
            let keep = a >= 0.0 || self.rng.random::<Real>().ln() < a;
            if keep {
                ll[i] = proposed[i];
            } else {
                ps.copy_particle_from(i, parent, i);
                rejected += 1;
            }
        }
        rejected
    }

    pub fn config(&self) -> &FilterConfig {
        &self.cfg
    }

    pub fn particles(&self) -> &ParticleSet {
        &self.ps
    }

    /// The particles as a shared handle: the set of this iteration, kept
    /// unchanged by later steps (for an estimate computed elsewhere).
    pub fn shared_particles(&self) -> Arc<ParticleSet> {
        Arc::clone(&self.ps)
    }

    /// The particle set's epoch: bumped at every resampling (the key of
    /// [`crate::estimate::estimate_with`]'s cache).
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// Normalised weights.
    pub fn weights(&self) -> &[Real] {
        &self.w
    }

    /// Normalised log weights.
    pub fn log_weights(&self) -> &[Real] {
        &self.log_w
    }

    /// Number of steps taken.
    pub fn iteration(&self) -> usize {
        self.iteration
    }

    pub fn last_step(&self) -> Option<StepInfo> {
        self.last
    }

    /// How often the estimate's source count fell back (§3.6 Decision).
    pub fn count_fallbacks(&self) -> usize {
        self.fallbacks
    }

    /// Log-likelihood kernel of every particle for reading `nu` at `p`,
    /// added to `acc` (eq. 8 in logs, with dead time). Returns nothing;
    /// `rates` is scratch of length N.
    fn add_log_kernel(&self, p: Point, nu: Real, rates: &mut [Real], acc: &mut [Real]) {
        let c = &self.cfg;
        self.ps
            .true_rates_at(p, c.height, self.ps.max_count(), rates);
        crate::simd::add_log_kernel(rates, acc, &self.kernel_for(nu));
    }

    /// Normalises log weights in place, writes linear weights, returns
    /// (logsumexp before normalising, N_eff).
    fn normalise(log_w: &mut [Real], w: &mut [Real]) -> (Real, Real) {
        let m = log_w.iter().copied().fold(Real::NEG_INFINITY, Real::max);
        let s = crate::simd::exp_shifted(log_w, w, m);
        let inv = 1.0 / s;
        let ls = s.ln();
        let mut sq = 0.0;
        for (wi, l) in w.iter_mut().zip(log_w.iter_mut()) {
            *wi *= inv;
            *l -= m + ls;
            sq += *wi * *wi;
        }
        (m + ls, 1.0 / sq)
    }

    /// One iteration of §3.7 steps 2-3: correct with `z`, and resample and
    /// regularise when N_eff < N_thr.
    pub fn step(&mut self, z: &Measurement) -> Result<StepInfo, FilterError> {
        if !(z.x.is_finite() && z.y.is_finite()) {
            return Err(FilterError::BadMeasurement {
                t: z.t,
                what: "non-finite position".into(),
            });
        }
        if !(z.cps.is_finite() && z.cps >= 0.0) {
            return Err(FilterError::BadMeasurement {
                t: z.t,
                what: format!("count rate must be finite and non-negative, got {}", z.cps),
            });
        }
        let p = z.position();
        let n = self.ps.len();
        let mut rates = std::mem::take(&mut self.scratch);
        let mut log_w = std::mem::take(&mut self.log_w);
        if self.checks_moves() {
            if self.history_ll.len() != n {
                self.history_ll = vec![0.0; n];
            }
            let c = &self.cfg;
            self.ps
                .true_rates_at(p, c.height, self.ps.max_count(), &mut rates);
            let t = self.kernel_for(z.cps);
            crate::simd::add_log_kernel_twice(&rates, &mut log_w, &mut self.history_ll, &t);
            self.history.push((p, z.cps));
        } else {
            self.add_log_kernel(p, z.cps, &mut rates, &mut log_w);
        }
        let (lse, n_eff) = Self::normalise(&mut log_w, &mut self.w);
        self.log_w = log_w;
        self.scratch = rates;
        self.iteration += 1;
        let log_m = lse - (n as Real).ln();
        self.log_m_sum = log_add_exp(self.log_m_sum, log_m);
        let log_rel = log_m - (self.log_m_sum - (self.iteration as Real).ln());
        let mut info = StepInfo {
            iteration: self.iteration,
            n_eff,
            resampled: false,
            log_mean_weight: log_m,
            log_relative_mean_weight: log_rel,
            moves: MoveCounts::default(),
        };
        if n_eff < self.cfg.params.resample_threshold {
            info.moves = self.resample_and_regularise(p, z.cps);
            info.resampled = true;
        }
        self.last = Some(info);
        Ok(info)
    }

    /// The correction of §3.3 alone (no resampling): for benchmarks and
    /// diagnostics. Returns N_eff.
    pub fn correct_only(&mut self, z: &Measurement) -> Real {
        let mut rates = std::mem::take(&mut self.scratch);
        let mut log_w = std::mem::take(&mut self.log_w);
        self.add_log_kernel(z.position(), z.cps, &mut rates, &mut log_w);
        let (_, n_eff) = Self::normalise(&mut log_w, &mut self.w);
        self.log_w = log_w;
        self.scratch = rates;
        n_eff
    }

    /// Resampling and regularisation of §3.4-3.5 now, with births near
    /// (`at`, `nu`): for benchmarks and diagnostics.
    pub fn resample_now(&mut self, at: Point, nu: Real) -> MoveCounts {
        self.resample_and_regularise(at, nu)
    }

    fn resample_and_regularise(&mut self, at: Point, nu: Real) -> MoveCounts {
        let n = self.ps.len();
        let u: Real = self.rng.random::<Real>() / n as Real;
        let idx = low_variance(&self.w, u);
        let ref_w: Vec<Real> = idx.iter().map(|&i| self.w[i]).collect();
        let (mut ps, mut spare) = *self
            .spare
            .take()
            .unwrap_or_else(|| Box::new((ParticleSet::zeros(0, 1), ParticleSet::zeros(0, 1))));
        self.ps.gather_into(&idx, &mut ps);
        let checked = self.checks_moves();
        let (mut ll, parent) = if checked {
            let ll: Vec<Real> = idx.iter().map(|&i| self.history_ll[i]).collect();
            (ll, Some(ps.clone()))
        } else {
            (Vec::new(), None)
        };
        let c = &self.cfg;
        let dissolved = jitter(&mut ps, &ref_w, &c.params, &c.region, &mut self.rng);
        let (births, deaths) = birth_death(
            &mut ps,
            &c.params,
            &c.region,
            at,
            nu,
            c.height,
            c.dead_time,
            &mut self.rng,
        );
        let mut rejected = 0;
        if let Some(mut parent) = parent {
            let mut ref_w = ref_w;
            for sweep in 0..self.cfg.params.checked_sweeps() {
                if sweep > 0 {
                    // A further sweep: a random walk of every particle,
                    // scaled to its count subset's spread, from the kept set.
                    parent.clone_from(&ps);
                    let c = &self.cfg;
                    jitter_scaled(
                        &mut ps,
                        &ref_w,
                        &c.params,
                        &c.region,
                        &mut self.rng,
                        |d, _| random_walk_scale(d),
                    );
                }
                // Sorted by count, the history's rate loops skip empty slots.
                let order = ps.count_order();
                ps.sort_by_count_with(&order, &mut spare);
                parent = parent.gather(&order);
                ll = order.iter().map(|&k| ll[k]).collect();
                ref_w = order.iter().map(|&k| ref_w[k]).collect();
                rejected += self.check_against_history(&mut ps, &parent, &mut ll);
            }
        }
        let order = ps.count_order();
        ps.sort_by_count_with(&order, &mut spare);
        if checked {
            self.history_ll = order.iter().map(|&k| ll[k]).collect();
        }
        // ps now holds the sorted set; the old sets become the spare buffers.
        let old = std::mem::replace(&mut self.ps, Arc::new(ps));
        // A set still shared (an estimate of it in progress elsewhere) is
        // left to its holder; the next resampling allocates afresh.
        let old = Arc::try_unwrap(old).unwrap_or_else(|_| ParticleSet::zeros(0, 1));
        self.spare = Some(Box::new((old, spare)));
        self.epoch += 1;
        self.log_w.fill(-(n as Real).ln());
        self.w.fill(1.0 / n as Real);
        MoveCounts {
            dissolved,
            births,
            deaths,
            rejected,
        }
    }

    /// The estimate of §3.6 under the current weights.
    pub fn estimate(&mut self) -> Estimate {
        let e = estimate_with(
            &self.ps,
            &self.w,
            self.cfg.params.valid_variance,
            Some((self.epoch, &mut self.reference_match)),
        );
        if e.count_fallback {
            self.fallbacks += 1;
        }
        e
    }

    /// The estimate without counting fallbacks.
    pub fn peek_estimate(&self) -> Estimate {
        estimate(&self.ps, &self.w, self.cfg.params.valid_variance)
    }

    /// Expected detected rate λ' of every particle at `p` (eqs. 6-7).
    pub fn detected_rates_at(&self, p: Point, out: &mut [Real]) {
        self.ps
            .detected_rates_at(p, self.cfg.height, self.cfg.dead_time, out);
    }

    /// Weighted mean and standard deviation over the particles of the
    /// expected detected rate at `p` (the curiosity of §5.5, eq. 14).
    pub fn detected_rate_spread(&self, p: Point, scratch: &mut [Real]) -> (Real, Real) {
        self.detected_rates_at(p, scratch);
        let mut m = 0.0;
        let mut m2 = 0.0;
        for (&w, &l) in self.w.iter().zip(scratch.iter()) {
            m += w * l;
            m2 += w * l * l;
        }
        (m, (m2 - m * m).max(0.0).sqrt())
    }

    /// Entropy −Σ w ln w of the weights after a hypothetical reading `nu`
    /// at `p`, on top of the current normalised weights (§5.4). The filter
    /// is not changed.
    pub fn entropy_after(
        &self,
        p: Point,
        nu: Real,
        rates: &mut [Real],
        log_w: &mut [Real],
    ) -> Real {
        log_w.copy_from_slice(&self.log_w);
        self.add_log_kernel(p, nu, rates, log_w);
        let m = log_w.iter().copied().fold(Real::NEG_INFINITY, Real::max);
        let (s, sl) = crate::simd::entropy_sums(log_w, m);
        // w_i = e_i / s, ln w_i = d_i − ln s: H = ln s − Σ e_i d_i / s.
        s.ln() - sl / s
    }

    /// At most `m` particle indices drawn by weight: the low-variance
    /// resampling pointers (u = 1/(2N)) thinned to `m` evenly spaced ones.
    /// Deterministic, no random draw; for figures and summaries.
    pub fn weighted_sample(&self, m: usize) -> Vec<usize> {
        let n = self.ps.len();
        let m = m.clamp(1, n);
        let idx = low_variance(&self.w, 0.5 / n as Real);
        (0..m).map(|k| idx[k * n / m]).collect()
    }

    /// Posterior mean of the true rate λ (no dead time) at each of `points`,
    /// using at most `max_particles` particles drawn systematically by
    /// weight (for maps of the radiation field).
    pub fn mean_true_rate_field(&self, points: &[Point], max_particles: usize) -> Vec<Real> {
        let picked = self.weighted_sample(max_particles);
        let m = picked.len();
        let sub = self.ps.gather(&picked);
        let mut out = vec![0.0; m];
        let slots = sub.max_count();
        points
            .iter()
            .map(|&p| {
                sub.true_rates_at(p, self.cfg.height, slots, &mut out);
                out.iter().sum::<Real>() / m as Real
            })
            .collect()
    }
}

fn log_add_exp(a: Real, b: Real) -> Real {
    if a == Real::NEG_INFINITY {
        return b;
    }
    if b == Real::NEG_INFINITY {
        return a;
    }
    let m = a.max(b);
    m + ((a - m).exp() + (b - m).exp()).ln()
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_core::rng::{Stream, stream_rng};

    #[test]
    fn prior_count_by_hand() {
        // r_max = 3: P = 3/6, 2/6, 1/6.
        assert_eq!(prior_count_probability(1, 3), 0.5);
        assert!((prior_count_probability(3, 3) - 1.0 / 6.0).abs() < 1e-15);
        assert_eq!(prior_count_probability(0, 3), 0.0);
        assert_eq!(prior_count(0.0, 3), 1);
        assert_eq!(prior_count(0.49, 3), 1);
        assert_eq!(prior_count(0.51, 3), 2);
        assert_eq!(prior_count(0.83, 3), 2);
        assert_eq!(prior_count(0.84, 3), 3);
        assert_eq!(prior_count(0.999_999, 3), 3);
        // r_max = 10: E[r] = Σ r (11 − r) / 55 = (605 − 385) / 55 = 4, and
        // E[r²] = (11·385 − 3025) / 55 = 22, so sd(r) = √6.
        let e: Real = (1..=10)
            .map(|r| r as Real * prior_count_probability(r, 10))
            .sum();
        let e2: Real = (1..=10)
            .map(|r| (r * r) as Real * prior_count_probability(r, 10))
            .sum();
        assert!((e - 4.0).abs() < 1e-12 && (e2 - 22.0).abs() < 1e-12);
    }

    /// A filter of `n` copies of one particle (background 500, one source
    /// of 10 000 cps at 1 m at (10, 10)), with `sets` on the reference site.
    fn one_source_filter(n: usize, sets: &[&str]) -> ParticleFilter {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let s = Scenario::load(None, &sets).unwrap();
        let cfg = FilterConfig::from_scenario(&s);
        let mut ps = ParticleSet::zeros(n, cfg.params.max_sources);
        let src = Source {
            x: 10.0,
            y: 10.0,
            intensity: 10_000.0,
        };
        for i in 0..n {
            ps.set_particle(i, 500.0, &[src]);
        }
        ParticleFilter::from_particles(cfg, ps, stream_rng(3, 0, Stream::Filter))
    }

    /// Noiseless readings along a line past (10, 10): the source's
    /// expected detected rate.
    fn readings_past_the_source(f: &ParticleFilter, k: usize) -> Vec<Measurement> {
        let c = f.config();
        let src = Source {
            x: 10.0,
            y: 10.0,
            intensity: 10_000.0,
        };
        (0..k)
            .map(|t| {
                let p = Point::new(4.0 + 0.5 * t as Real, 9.0);
                let l = radloc_core::physics::expected_rate(p, 500.0, &[src], c.height);
                Measurement {
                    t: t as Real,
                    x: p.x,
                    y: p.y,
                    heading: None,
                    cps: l * (-c.dead_time * l).exp(),
                }
            })
            .collect()
    }

    #[test]
    fn the_history_sums_are_the_steps_kernels() {
        // No resampling (N_thr = 0): each particle's history sum is the
        // sum of the kernels its weight took, so log-weight differences
        // equal history-sum differences, and a fresh evaluation over the
        // history (in chunks, in parallel) gives the same sums.
        let mut f = one_source_filter(
            5000,
            &["filter.history_moves=1", "filter.resample_threshold=0"],
        );
        // Make the particles differ: move the source of particle i.
        let mut ps = (*f.ps).clone();
        for i in 0..ps.len() {
            let s = ps.source(i, 0);
            let moved = Source {
                x: s.x + 0.001 * i as Real,
                ..s
            };
            ps.set_source(i, 0, moved);
        }
        f.ps = Arc::new(ps);
        let zs = readings_past_the_source(&f, 30);
        for z in &zs {
            f.step(z).unwrap();
        }
        assert_eq!(f.history.len(), 30);
        let mut fresh = vec![0.0; f.ps.len()];
        f.history_log_kernel(&f.ps, &mut fresh);
        for i in 0..f.ps.len() {
            assert!(
                (fresh[i] - f.history_ll[i]).abs() < 1e-9 * fresh[i].abs(),
                "{i}: {} vs {}",
                fresh[i],
                f.history_ll[i]
            );
            let dw = f.log_w[i] - f.log_w[0];
            let dl = f.history_ll[i] - f.history_ll[0];
            assert!((dw - dl).abs() < 1e-6, "{i}: {dw} vs {dl}");
        }
        // By hand for particle 0 and the first reading alone: the kernel is
        // c0 − ½ ln λ' − (ν − λ')²/(2κλ'/Δt) with ν = λ', so c0 − ½ ln ν.
        let mut g = one_source_filter(10, &["filter.history_moves=1"]);
        g.step(&zs[0]).unwrap();
        let c0 = -0.5 * (LN_2PI + (225.0 as Real).ln());
        let expect = c0 - 0.5 * zs[0].cps.ln();
        assert!(
            (g.history_ll[0] - expect).abs() < 1e-9,
            "{}",
            g.history_ll[0]
        );
    }

    #[test]
    fn checked_moves_do_not_depend_on_the_threads() {
        // A filter from the prior with 3 checked sweeps and resampling at
        // every step, over readings past a source: the same particles,
        // weights and history sums on 1 and 3 threads (the history's sums
        // run in chunks of particles on rayon, each in reading order).
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let s = Scenario::load(
                    None,
                    &[
                        "filter.particles=5000".into(),
                        "filter.history_moves=3".into(),
                        "filter.resample_threshold=5001".into(),
                    ],
                )
                .unwrap();
                let mut f = ParticleFilter::new(
                    FilterConfig::from_scenario(&s),
                    stream_rng(9, 0, Stream::Filter),
                );
                let zs = readings_past_the_source(&f, 25);
                let mut rejected = 0;
                for z in &zs {
                    rejected += f.step(z).unwrap().moves.rejected;
                }
                let ps = f.particles();
                let state: Vec<(u32, Real)> = (0..ps.len())
                    .map(|i| (ps.counts()[i], ps.background(i)))
                    .collect();
                (state, f.history_ll.clone(), rejected)
            })
        };
        let (a, la, ra) = run(1);
        let (b, lb, rb) = run(3);
        assert!(ra > 0, "some moves are rejected");
        assert_eq!(ra, rb);
        assert_eq!(a, b);
        assert_eq!(la, lb);
    }

    #[test]
    fn the_history_keeps_a_source_its_measurements_support() {
        // Every particle proposes the death of its one source (p_D = 0.9
        // of them, no births). Unchecked, 90 % of the particles lose it;
        // checked against 40 readings that need it, none does.
        let sets = ["filter.death_probability=0.9", "filter.birth_probability=0"];
        let mut unchecked = one_source_filter(2000, &sets);
        let with: Vec<&str> = sets
            .iter()
            .copied()
            .chain(["filter.history_moves=1"])
            .collect();
        let mut checked = one_source_filter(2000, &with);
        let zs = readings_past_the_source(&checked, 40);
        for z in &zs {
            unchecked.correct_only(z);
            checked.step(z).unwrap();
        }
        let at = zs[39].position();
        let u = unchecked.resample_now(at, zs[39].cps);
        let c = checked.resample_now(at, zs[39].cps);
        let lost = |f: &ParticleFilter| f.particles().counts().iter().filter(|&&r| r == 0).count();
        assert!(u.deaths > 1700 && lost(&unchecked) == u.deaths, "{u:?}");
        assert!(c.deaths > 1700, "{c:?}");
        assert_eq!(c.rejected, c.deaths, "{c:?}");
        assert_eq!(lost(&checked), 0);
        // Kept or moved (the jitter of identical particles is nil), every
        // particle's history sum is the one of the common parent, up to
        // rounding (a fresh sum against the running one).
        let ll0 = checked.history_ll[0];
        assert!(ll0.is_finite() && ll0 < 0.0);
        assert!(
            checked
                .history_ll
                .iter()
                .all(|&l| (l - ll0).abs() < 1e-9 * ll0.abs())
        );
    }

    #[test]
    fn drawn_prior_has_the_papers_moments() {
        let s = Scenario::load(None, &["filter.particles=20000".into()]).unwrap();
        let cfg = FilterConfig::from_scenario(&s);
        let ps = draw_prior(&cfg, &mut stream_rng(5, 0, Stream::Filter));
        let n = ps.len() as Real;
        let mean_r = ps.counts().iter().map(|&r| r as Real).sum::<Real>() / n;
        // Standard error √6/√20000 = 0.017: four of them.
        assert!((mean_r - 4.0).abs() < 0.07, "E[r] = {mean_r}");
        let mean_bg = ps.backgrounds().iter().sum::<Real>() / n;
        // U(250, 750): mean 500, sd 144, standard error 1.0.
        assert!((mean_bg - 500.0).abs() < 4.0, "{mean_bg}");
        let (mut sum_l, mut k) = (0.0, 0.0);
        for i in 0..ps.len() {
            for j in 0..ps.count(i) {
                let src = ps.source(i, j);
                assert!(s.region.in_boundary(Point::new(src.x, src.y)));
                sum_l += src.intensity;
                k += 1.0;
            }
        }
        // Gamma(2, scale 12000): mean 24000, sd 16 971; about 80 000 draws,
        // standard error 60 cps.
        assert!((sum_l / k - 24_000.0).abs() < 300.0, "{}", sum_l / k);
    }
}
