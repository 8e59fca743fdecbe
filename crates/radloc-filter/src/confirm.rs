//! The data's check of the estimate during a survey (docs/confirm.md).
//!
//! The paper's filter calls a hypothesis valid when its particles agree on
//! its position (both variances under 1.5 m²). Agreement is not evidence:
//! a cloud that collapsed where no reading was taken, or between two
//! sources it holds as one, agrees as well as one on a source. The
//! confirmation asks the readings themselves: a fit of the hypothesis'
//! position, intensity and a local background to the readings within
//! [`WINDOW`] of it, the estimate's other sources held fixed, started at
//! the hypothesis. The hypothesis stays valid when the fit lands within
//! `max_move` of it, pins its position to `max_sd` (both axes) and finds
//! its intensity within a factor of [`INTENSITY_RATIO`].
//!
//! Model of reading i (position p_i, detected rate ν_i):
//! λ_i = b + L_i + e^s / (|p_i − (x, y)|² + D²), with L_i the other
//! sources' rates, and its detected rate μ_i = λ_i e^(−λ_i τ). The fit
//! minimises Σ (ν_i − μ_i)² / V_i with V_i the reading's variance
//! ([`crate::refine::reading_variance`] at ν_i, with the series' white
//! noise) by
//! Levenberg-Marquardt over (x, y, s, b); the sd of x and y are those of
//! (JᵀV⁻¹J)⁻¹ at the fit.

use crate::estimate::Estimate;
use crate::refine::white_noise_variance_of;
use nalgebra::{Matrix4, Vector4};
use radloc_core::math::{Point, Real};
use radloc_core::measurement::Measurement;
use radloc_core::physics::paralyzable_count_variance;
use radloc_core::scenario::Confirmation;
use std::collections::HashMap;

/// Radius (m) of the readings a hypothesis is checked against: where a
/// source of a few thousand cps at 1 m still stands out of the background.
pub const WINDOW: Real = 6.0;
/// Most readings (the latest) a check uses: bounds its cost on a long
/// recording.
pub const MAX_READINGS: usize = 200;
/// Fewest readings within the window for a check; with fewer the
/// hypothesis is not confirmed.
pub const MIN_READINGS: usize = 6;
/// Two confirmed hypotheses whose fits lie closer than this (m) are one
/// source.
pub const SAME_SOURCE: Real = 1.0;
/// Largest ratio between the fit's intensity and the hypothesis'.
pub const INTENSITY_RATIO: Real = 2.0;
/// Iterations of the fit.
const MAX_ITERATIONS: usize = 40;
/// ln of the largest intensity (1e8 cps at 1 m).
const LN_I_MAX: Real = 18.42;

/// What a confirmation needs to know.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfirmConfig {
    /// The scenario's rules: the fit's largest move and sd (m), and
    /// whether a confirmed hypothesis is reported at its local fit
    /// (position and intensity; a second one whose fit lands within
    /// [`SAME_SOURCE`] of an earlier one's is then not valid).
    pub rules: Confirmation,
    /// Detector height D (m).
    pub height: Real,
    /// Dead time τ (s).
    pub dead_time: Real,
    /// Sample period Δt (s).
    pub sample_period: Real,
}

impl ConfirmConfig {
    /// The scenario's confirmation, or None when it asks for none
    /// (`filter.confirm_move` = 0, or the paper's method).
    pub fn from_scenario(s: &radloc_core::scenario::Scenario) -> Option<Self> {
        Some(Self {
            rules: s.filter.confirmation()?,
            height: s.detector.height,
            dead_time: s.detector.dead_time,
            sample_period: s.detector.sample_period,
        })
    }
}

/// The local fit of one hypothesis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalCheck {
    pub x: Real,
    pub y: Real,
    pub intensity: Real,
    pub background: Real,
    pub sd_x: Real,
    pub sd_y: Real,
    /// Readings the fit used.
    pub readings: usize,
    /// Σ (ν − μ)² / V over them at the fit.
    pub chi2: Real,
}

impl LocalCheck {
    /// Whether the fit confirms a hypothesis at `at` of `intensity`.
    pub fn confirms(&self, at: Point, intensity: Real, cfg: &ConfirmConfig) -> bool {
        let r = &cfg.rules;
        Point::new(self.x, self.y).dist(at) <= r.max_move
            && self.sd_x <= r.max_sd
            && self.sd_y <= r.max_sd
            && self.intensity <= INTENSITY_RATIO * intensity
            && self.intensity * INTENSITY_RATIO >= intensity
    }
}

/// Side (m) of the squares the readings are indexed by.
const CELL: Real = 2.0;
/// A previous fit is a check's start when its hypothesis lay this close
/// (m) to the one checked.
const WARM_RADIUS: Real = 0.5;

/// The readings so far, indexed by position, and the confirmation of
/// estimates against them.
#[derive(Debug, Clone)]
pub struct Confirmer {
    cfg: ConfirmConfig,
    /// The readings indexed so far.
    n: usize,
    /// Their positions and rates, in the order taken, when the confirmer
    /// keeps them ([`Confirmer::push`]; empty when the caller keeps the
    /// record: [`Confirmer::push_from`]).
    xs: Vec<Real>,
    ys: Vec<Real>,
    rates: Vec<Real>,
    /// Reading indices (increasing) per square of side [`CELL`]: the
    /// squares' lists, and where each square's list is.
    lists: Vec<Vec<u32>>,
    grid: HashMap<(i64, i64), usize>,
    white_var: Real,
    /// Scratch: the readings of one check and their columns.
    near: Vec<u32>,
    cols: Columns,
    /// The last confirmation's hypotheses and their fits (x, y, ln I, b).
    previous: Vec<(Point, Vector4<Real>)>,
    current: Vec<(Point, Vector4<Real>)>,
}

/// A reading's counting variance over Δt² (cps²) at its own rate `cps`.
fn counting_variance(cfg: &ConfirmConfig, cps: Real) -> Real {
    let dt = cfg.sample_period;
    paralyzable_count_variance(cps.max(1.0).max(0.0), cfg.dead_time, dt) / (dt * dt)
}

fn cell_of(p: Point) -> (i64, i64) {
    ((p.x / CELL).floor() as i64, (p.y / CELL).floor() as i64)
}

impl Confirmer {
    pub fn new(cfg: ConfirmConfig) -> Self {
        Self {
            cfg,
            n: 0,
            xs: Vec::new(),
            ys: Vec::new(),
            rates: Vec::new(),
            lists: Vec::new(),
            grid: HashMap::new(),
            white_var: 0.0,
            near: Vec::new(),
            cols: Columns::default(),
            previous: Vec::new(),
            current: Vec::new(),
        }
    }

    pub fn config(&self) -> &ConfirmConfig {
        &self.cfg
    }

    /// The white variance σ_w² (cps²) in use.
    pub fn white_variance(&self) -> Real {
        self.white_var
    }

    /// Adds a reading, kept by the confirmer. A non-finite position or
    /// rate is kept out of the checks. The white noise is re-estimated
    /// from the whole series at 8, 16, 32, ... readings and every 256
    /// readings beyond 256. Not to be mixed with [`Confirmer::push_from`].
    pub fn push(&mut self, z: &Measurement) {
        debug_assert_eq!(self.rates.len(), self.n, "push after push_from");
        self.xs.push(z.x);
        self.ys.push(z.y);
        self.rates.push(z.cps);
        self.index(z);
        if self.white_noise_due() {
            let w =
                white_noise_variance_of(&self.rates, self.cfg.dead_time, self.cfg.sample_period);
            self.set_white(w);
        }
    }

    /// Adds the last reading of `record`, which the caller keeps (and
    /// hands to [`Confirmer::confirm_from`]): the confirmer then holds
    /// only its index of them, not a copy. `record` holds the readings
    /// added so far and this one. The same checks as with
    /// [`Confirmer::push`], bit for bit.
    pub fn push_from(&mut self, record: &[Measurement]) {
        assert_eq!(record.len(), self.n + 1, "one reading more than indexed");
        debug_assert!(self.rates.is_empty(), "push_from after push");
        self.index(&record[self.n]);
        if self.white_noise_due() {
            let w = crate::refine::white_noise_variance(
                record,
                self.cfg.dead_time,
                self.cfg.sample_period,
            );
            self.set_white(w);
        }
    }

    /// Whether the white noise is re-estimated at this many readings: 8,
    /// 16, 32, ... and every 256 beyond 256.
    fn white_noise_due(&self) -> bool {
        let n = self.n;
        n >= 8 && (n.is_power_of_two() || n % 256 == 0)
    }

    fn set_white(&mut self, w: Real) {
        self.white_var = if w.is_finite() { w } else { 0.0 };
    }

    /// Indexes reading number `self.n`, `z`, by its square.
    fn index(&mut self, z: &Measurement) {
        let k = self.n;
        if z.x.is_finite() && z.y.is_finite() && z.cps.is_finite() {
            let fresh = self.lists.len();
            let l = *self.grid.entry(cell_of(z.position())).or_insert(fresh);
            if l == fresh {
                self.lists.push(Vec::new());
            }
            self.lists[l].push(k as u32);
        }
        self.n = k + 1;
    }

    /// Reading `i`'s counting variance over Δt² (cps²), at its own rate
    /// (made when needed: a long recording keeps no column of them).
    #[cfg(test)]
    fn counting(&self, i: usize) -> Real {
        counting_variance(&self.cfg, self.rates[i])
    }

    /// The readings within [`WINDOW`] of `p`, the latest [`MAX_READINGS`]
    /// of them, in the order taken, into `self.near`: the squares within
    /// reach read whole when they hold few readings, else merged latest
    /// first.
    fn gather(&mut self, p: Point, src: Src<'_>) {
        let Self {
            lists,
            grid,
            xs,
            ys,
            rates,
            near,
            ..
        } = self;
        near.clear();
        let r2 = WINDOW * WINDOW;
        let reach = (WINDOW / CELL).ceil() as i64;
        let (cx, cy) = cell_of(p);
        let mut cells: Vec<&[u32]> = Vec::new();
        for dx in -reach..=reach {
            for dy in -reach..=reach {
                let (x0, y0) = ((cx + dx) as Real * CELL, (cy + dy) as Real * CELL);
                let gx = (x0 - p.x).max(p.x - (x0 + CELL)).max(0.0);
                let gy = (y0 - p.y).max(p.y - (y0 + CELL)).max(0.0);
                if gx * gx + gy * gy > r2 {
                    continue;
                }
                if let Some(&l) = grid.get(&(cx + dx, cy + dy)) {
                    cells.push(&lists[l]);
                }
            }
        }
        let within = |i: u32| {
            let (x, y, _) = src.at(xs, ys, rates, i as usize);
            (x - p.x).powi(2) + (y - p.y).powi(2) <= r2
        };
        let total: usize = cells.iter().map(|c| c.len()).sum();
        if total <= 4 * MAX_READINGS {
            for c in &cells {
                near.extend(c.iter().copied().filter(|&i| within(i)));
            }
            near.sort_unstable();
            if near.len() > MAX_READINGS {
                near.drain(..near.len() - MAX_READINGS);
            }
            return;
        }
        let mut heap: std::collections::BinaryHeap<(u32, usize, usize)> = cells
            .iter()
            .enumerate()
            .map(|(c, v)| (v[v.len() - 1], c, v.len() - 1))
            .collect();
        while let Some((i, c, pos)) = heap.pop() {
            if within(i) {
                near.push(i);
                if near.len() == MAX_READINGS {
                    break;
                }
            }
            if pos > 0 {
                heap.push((cells[c][pos - 1], c, pos - 1));
            }
        }
        near.reverse();
    }

    /// The local fit of source `j` of `est` (the others held fixed) from
    /// the hypothesis, or None when too few readings lie near it or the
    /// fit fails.
    pub fn check(&mut self, est: &Estimate, j: usize) -> Option<LocalCheck> {
        self.check_from(est, j, None, Src::Own)
    }

    /// [`Confirmer::check`] started at `warm` (x, y, ln I, b) when given.
    fn check_from(
        &mut self,
        est: &Estimate,
        j: usize,
        warm: Option<Vector4<Real>>,
        src: Src<'_>,
    ) -> Option<LocalCheck> {
        let h = est.sources.get(j)?;
        let at = Point::new(h.x, h.y);
        if !(at.x.is_finite() && at.y.is_finite()) {
            return None;
        }
        self.gather(at, src);
        if self.near.len() < MIN_READINGS {
            return None;
        }
        let d2h = self.cfg.height * self.cfg.height;
        let tau = self.cfg.dead_time;
        let n = self.near.len();
        let c = &mut self.cols;
        c.clear();
        for &i in &self.near {
            let (x, y, nu) = src.at(&self.xs, &self.ys, &self.rates, i as usize);
            c.px.push(x);
            c.py.push(y);
            c.nu.push(nu);
            // reading_variance(ν, τ, Δt, σ_w²), its counting part kept.
            c.wt.push(1.0 / (counting_variance(&self.cfg, nu) + self.white_var).max(1e-6));
            let mut l = 0.0;
            for (k, s) in est.sources.iter().enumerate() {
                if k != j && s.intensity.is_finite() {
                    l += s.intensity / ((x - s.x).powi(2) + (y - s.y).powi(2) + d2h);
                }
            }
            c.other.push(l);
        }
        let fit = Fit {
            px: &c.px,
            py: &c.py,
            nu: &c.nu,
            wt: &c.wt,
            other: &c.other,
            d2h,
            tau,
        };
        let cold = Vector4::new(
            h.x,
            h.y,
            h.intensity.max(1.0).ln().min(LN_I_MAX),
            if est.background.is_finite() {
                est.background
            } else {
                0.0
            },
        );
        let (p, a, chi2) = fit.solve(warm.unwrap_or(cold))?;
        let cov = a.try_inverse()?;
        let (vx, vy) = (cov[(0, 0)], cov[(1, 1)]);
        if !(vx.is_finite() && vy.is_finite() && vx >= 0.0 && vy >= 0.0) {
            return None;
        }
        Some(LocalCheck {
            x: p[0],
            y: p[1],
            intensity: p[2].exp(),
            background: p[3],
            sd_x: vx.sqrt(),
            sd_y: vy.sqrt(),
            readings: n,
            chi2,
        })
    }

    /// Marks every valid hypothesis of `est` that its local fit does not
    /// confirm as not valid; returns how many were kept valid. A
    /// hypothesis within [`WARM_RADIUS`] of one the last call checked is
    /// first fitted from that fit (a step or two when little changed), and
    /// from itself when that fit does not confirm it.
    pub fn confirm(&mut self, est: &mut Estimate) -> usize {
        self.confirm_in(est, Src::Own)
    }

    /// [`Confirmer::confirm`] against the record the readings were added
    /// from ([`Confirmer::push_from`]); `record` holds at least them.
    pub fn confirm_from(&mut self, record: &[Measurement], est: &mut Estimate) -> usize {
        assert!(record.len() >= self.n, "the record of the readings added");
        self.confirm_in(est, Src::Record(record))
    }

    fn confirm_in(&mut self, est: &mut Estimate, src: Src<'_>) -> usize {
        self.current.clear();
        let mut kept = 0;
        for j in 0..est.sources.len() {
            if !est.sources[j].valid {
                continue;
            }
            let h = est.sources[j];
            let at = Point::new(h.x, h.y);
            let warm = self
                .previous
                .iter()
                .filter(|(q, _)| q.dist(at) <= WARM_RADIUS)
                .min_by(|a, b| a.0.dist(at).total_cmp(&b.0.dist(at)))
                .map(|(_, f)| *f);
            let cfg = self.cfg;
            let confirms =
                |c: &Option<LocalCheck>| c.is_some_and(|c| c.confirms(at, h.intensity, &cfg));
            let mut check = warm.and_then(|w| self.check_from(est, j, Some(w), src));
            let mut ok = confirms(&check);
            if !ok {
                check = self.check_from(est, j, None, src);
                ok = confirms(&check);
            }
            if let Some(c) = check {
                self.current
                    .push((at, Vector4::new(c.x, c.y, c.intensity.ln(), c.background)));
            }
            est.sources[j].valid = ok;
            if let (true, true, Some(c)) = (ok, self.cfg.rules.at_fit, check) {
                let fit = Point::new(c.x, c.y);
                let seen = est.sources[..j]
                    .iter()
                    .any(|s| s.valid && Point::new(s.x, s.y).dist(fit) < SAME_SOURCE);
                let s = &mut est.sources[j];
                (s.x, s.y, s.intensity) = (c.x, c.y, c.intensity);
                s.valid = !seen;
            }
            kept += usize::from(est.sources[j].valid);
        }
        std::mem::swap(&mut self.previous, &mut self.current);
        kept
    }
}

/// Where a check reads the readings: the confirmer's own columns, or the
/// caller's record.
#[derive(Debug, Clone, Copy)]
enum Src<'a> {
    Own,
    Record(&'a [Measurement]),
}

impl Src<'_> {
    /// Reading `i`'s (x, y, cps), from the confirmer's columns `xs`, `ys`,
    /// `rates` or the record.
    #[inline]
    fn at(self, xs: &[Real], ys: &[Real], rates: &[Real], i: usize) -> (Real, Real, Real) {
        match self {
            Src::Own => (xs[i], ys[i], rates[i]),
            Src::Record(r) => (r[i].x, r[i].y, r[i].cps),
        }
    }
}

/// The columns of one check's readings.
#[derive(Debug, Clone, Default)]
struct Columns {
    px: Vec<Real>,
    py: Vec<Real>,
    nu: Vec<Real>,
    wt: Vec<Real>,
    other: Vec<Real>,
}

impl Columns {
    fn clear(&mut self) {
        self.px.clear();
        self.py.clear();
        self.nu.clear();
        self.wt.clear();
        self.other.clear();
    }
}

/// One local fit's readings.
struct Fit<'a> {
    px: &'a [Real],
    py: &'a [Real],
    nu: &'a [Real],
    wt: &'a [Real],
    other: &'a [Real],
    d2h: Real,
    tau: Real,
}

impl Fit<'_> {
    /// Σ w (ν − μ)² at `p`.
    fn chi2(&self, p: &Vector4<Real>) -> Real {
        let q = p[2].exp();
        let mut c = 0.0;
        for i in 0..self.nu.len() {
            let g = 1.0 / ((self.px[i] - p[0]).powi(2) + (self.py[i] - p[1]).powi(2) + self.d2h);
            let lam = p[3] + self.other[i] + q * g;
            let r = self.nu[i] - lam * (-lam * self.tau).exp();
            c += self.wt[i] * r * r;
        }
        c
    }

    /// The normal equations at `p`: (χ², JᵀWJ, JᵀWr).
    fn normal(&self, p: &Vector4<Real>) -> (Real, Matrix4<Real>, Vector4<Real>) {
        let q = p[2].exp();
        let mut a = Matrix4::zeros();
        let mut b = Vector4::zeros();
        let mut c = 0.0;
        for i in 0..self.nu.len() {
            let (ex, ey) = (self.px[i] - p[0], self.py[i] - p[1]);
            let g = 1.0 / (ex * ex + ey * ey + self.d2h);
            let lam = p[3] + self.other[i] + q * g;
            let e = (-lam * self.tau).exp();
            let r = self.nu[i] - lam * e;
            let dmu = e * (1.0 - lam * self.tau);
            // dλ/dx = q·2(p_x − x)·g², dλ/dy likewise, dλ/ds = q g, dλ/db = 1.
            let qg2 = 2.0 * q * g * g;
            let j = Vector4::new(dmu * qg2 * ex, dmu * qg2 * ey, dmu * q * g, dmu);
            let w = self.wt[i];
            a += (w * j) * j.transpose();
            b += (w * r) * j;
            c += w * r * r;
        }
        (c, a, b)
    }

    /// Levenberg-Marquardt from `start`: the fit and its JᵀWJ.
    fn solve(&self, start: Vector4<Real>) -> Option<(Vector4<Real>, Matrix4<Real>, Real)> {
        let mut p = start;
        let (mut c, mut a, mut b) = self.normal(&p);
        if !c.is_finite() {
            return None;
        }
        let mut damping = 1e-3;
        for _ in 0..MAX_ITERATIONS {
            let mut m = a;
            for k in 0..4 {
                m[(k, k)] += damping * a[(k, k)].max(1e-12);
            }
            let Some(step) = m.cholesky().map(|ch| ch.solve(&b)) else {
                damping *= 10.0;
                continue;
            };
            // Converged where the model predicts next to no gain (a check
            // started from the last fit of an unchanged hypothesis).
            let predicted = step.dot(&(2.0 * b - a * step));
            if predicted <= 1e-9 * c.max(1.0) && step[0].hypot(step[1]) < 1e-5 {
                break;
            }
            let mut trial = p + step;
            trial[2] = trial[2].clamp(0.0, LN_I_MAX);
            let ct = self.chi2(&trial);
            if ct.is_finite() && ct <= c {
                let gain = c - ct;
                let moved = step[0].hypot(step[1]);
                p = trial;
                (c, a, b) = self.normal(&p);
                damping = (damping * 0.1).max(1e-9);
                if gain <= 1e-9 * c.max(1.0) || moved < 1e-5 && gain <= 1e-6 * c.max(1.0) {
                    break;
                }
            } else {
                damping *= 10.0;
                if damping > 1e8 {
                    break;
                }
            }
        }
        (p.iter().all(|v| v.is_finite()) && c.is_finite()).then_some((p, a, c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::EstimatedSource;

    fn cfg() -> ConfirmConfig {
        ConfirmConfig {
            rules: Confirmation {
                max_move: 1.0,
                max_sd: 0.5,
                at_fit: false,
            },
            height: 0.5,
            dead_time: 2e-5,
            sample_period: 1.0,
        }
    }

    /// Noise-free readings on an 11 × 11 grid of 1 m over (0..10)², from
    /// a source of `q` cps at 1 m at (5, 5) over 500 cps, dead time
    /// included.
    fn readings(q: Real) -> Vec<Measurement> {
        let mut ms = Vec::new();
        for i in 0..=10 {
            for k in 0..=10 {
                let (x, y) = (i as Real, k as Real);
                let lam = 500.0 + q / ((x - 5.0).powi(2) + (y - 5.0).powi(2) + 0.25);
                ms.push(Measurement {
                    t: ms.len() as Real,
                    x,
                    y,
                    heading: None,
                    cps: lam * (-lam * 2e-5).exp(),
                });
            }
        }
        ms
    }

    fn hypothesis(x: Real, y: Real, intensity: Real) -> Estimate {
        Estimate {
            expected_count: 1.0,
            count: 1,
            count_fallback: false,
            background: 480.0,
            sources: vec![EstimatedSource {
                x,
                y,
                intensity,
                var_x: 0.1,
                var_y: 0.1,
                valid: true,
            }],
        }
    }

    fn confirmer(ms: &[Measurement]) -> Confirmer {
        confirmer_with(cfg(), ms)
    }

    fn confirmer_with(cfg: ConfirmConfig, ms: &[Measurement]) -> Confirmer {
        let mut c = Confirmer::new(cfg);
        for z in ms {
            c.push(z);
        }
        c
    }

    #[test]
    fn the_misfit_by_hand() {
        // One reading of 530 cps, 3-4-5 m from a source of 1000 cps at 1 m
        // over 500 cps, D = 0.5 m, τ = 2e-5 s, weight 1/100:
        // λ = 500 + 1000 / 25.25 = 539.60396..., μ = λ e^(−λτ) =
        // 533.81182..., (530 − μ)² / 100 = 0.1452999...
        let f = Fit {
            px: &[3.0],
            py: &[4.0],
            nu: &[530.0],
            wt: &[0.01],
            other: &[0.0],
            d2h: 0.25,
            tau: 2e-5,
        };
        let p = Vector4::new(0.0, 0.0, (1000.0 as Real).ln(), 500.0);
        assert!((f.chi2(&p) - 0.145_299_910_515_860_44).abs() < 1e-12);
        // Another source's rate adds to λ.
        let g = Fit {
            other: &[-39.603_960_396_039_6],
            ..f
        };
        let mu = 500.0 * (-500.0 * 2e-5 as Real).exp();
        assert!((g.chi2(&p) - (530.0 - mu).powi(2) / 100.0).abs() < 1e-9);
    }

    #[test]
    fn the_normal_equations_hold_the_misfits_gradient() {
        // Jᵀ W r = −½ ∂χ²/∂p: against central differences.
        let ms = readings(5000.0);
        let px: Vec<Real> = ms.iter().map(|z| z.x).collect();
        let py: Vec<Real> = ms.iter().map(|z| z.y).collect();
        let nu: Vec<Real> = ms.iter().map(|z| z.cps + 7.0).collect();
        let wt: Vec<Real> = nu.iter().map(|v| 1.0 / v).collect();
        let other = vec![3.0; ms.len()];
        let f = Fit {
            px: &px,
            py: &py,
            nu: &nu,
            wt: &wt,
            other: &other,
            d2h: 0.25,
            tau: 2e-5,
        };
        let p = Vector4::new(5.3, 4.6, (4000.0 as Real).ln(), 470.0);
        let (c, _, b) = f.normal(&p);
        assert!((c - f.chi2(&p)).abs() < 1e-9 * c);
        for k in 0..4 {
            let h = 1e-6;
            let (mut hi, mut lo) = (p, p);
            hi[k] += h;
            lo[k] -= h;
            let d = -0.5 * (f.chi2(&hi) - f.chi2(&lo)) / (2.0 * h);
            assert!(
                (b[k] - d).abs() < 1e-4 * d.abs().max(1.0),
                "{k}: {} {d}",
                b[k]
            );
        }
    }

    #[test]
    fn a_hypothesis_on_the_source_is_confirmed_and_the_fit_finds_it() {
        let ms = readings(5000.0);
        let mut c = confirmer(&ms);
        let mut e = hypothesis(5.3, 4.8, 4000.0);
        let fit = c.check(&e, 0).expect("a fit");
        assert_eq!(
            fit.readings,
            ms.iter()
                .filter(|z| z.position().dist(Point::new(5.3, 4.8)) <= WINDOW)
                .count()
        );
        assert!(
            (fit.x - 5.0).abs() < 1e-6 && (fit.y - 5.0).abs() < 1e-6,
            "{fit:?}"
        );
        assert!((fit.intensity - 5000.0).abs() < 1e-3 && (fit.background - 500.0).abs() < 1e-3);
        assert!(fit.chi2 < 1e-12 && fit.sd_x < 0.05 && fit.sd_y < 0.05);
        assert_eq!(c.confirm(&mut e), 1);
        assert!(e.sources[0].valid);
        // Again, from the last fit: the same answer.
        assert_eq!(c.confirm(&mut e), 1);
    }

    #[test]
    fn a_hypothesis_away_from_the_source_or_of_another_intensity_is_not() {
        let ms = readings(5000.0);
        let mut c = confirmer(&ms);
        // 2.5 m off: the readings put the source at (5, 5).
        let mut e = hypothesis(7.5, 5.0, 5000.0);
        let fit = c.check(&e, 0).expect("a fit");
        assert!(
            Point::new(fit.x, fit.y).dist(Point::new(5.0, 5.0)) < 1e-3,
            "{fit:?}"
        );
        assert_eq!(c.confirm(&mut e), 0);
        assert!(!e.sources[0].valid);
        // In place but three times too strong.
        let mut e = hypothesis(5.0, 5.0, 15000.0);
        assert_eq!(c.confirm(&mut e), 0);
        // Where no reading was taken.
        let mut e = hypothesis(30.0, 30.0, 5000.0);
        assert!(c.check(&e, 0).is_none());
        assert_eq!(c.confirm(&mut e), 0);
        // A hypothesis the filter holds not valid stays so, unchecked.
        let mut e = hypothesis(5.0, 5.0, 5000.0);
        e.sources[0].valid = false;
        assert_eq!(c.confirm(&mut e), 0);
        assert!(!e.sources[0].valid);
    }

    #[test]
    fn the_weights_are_the_refinements_reading_variance() {
        let ms = readings(5000.0);
        let c = confirmer(&ms);
        assert!(c.white_variance() >= 0.0);
        for (i, z) in ms.iter().enumerate() {
            let v = crate::refine::reading_variance(z.cps.max(1.0), 2e-5, 1.0, c.white_variance());
            assert_eq!((c.counting(i) + c.white_variance()).max(1e-6), v);
        }
    }

    #[test]
    fn at_the_fit_a_confirmed_hypothesis_is_reported_where_the_readings_put_it() {
        let ms = readings(5000.0);
        let mut rules = cfg().rules;
        rules.at_fit = true;
        let mut c = confirmer_with(ConfirmConfig { rules, ..cfg() }, &ms);
        let mut e = hypothesis(5.3, 4.8, 4000.0);
        assert_eq!(c.confirm(&mut e), 1);
        let s = e.sources[0];
        assert!(
            (s.x - 5.0).abs() < 1e-6 && (s.y - 5.0).abs() < 1e-6,
            "{s:?}"
        );
        assert!((s.intensity - 5000.0).abs() < 1e-3);
        // The filter's variances stay.
        assert_eq!((s.var_x, s.var_y), (0.1, 0.1));
        // Two hypotheses of one source, each holding half of it: both fits
        // land on it, the second is the same source.
        let mut e = hypothesis(5.3, 4.8, 2500.0);
        e.sources.push(EstimatedSource {
            x: 4.8,
            y: 5.3,
            ..e.sources[0]
        });
        assert_eq!(c.confirm(&mut e), 1);
        assert!(e.sources[0].valid && !e.sources[1].valid, "{:?}", e.sources);
        let (a, b) = (&e.sources[0], &e.sources[1]);
        assert!(Point::new(a.x, a.y).dist(Point::new(b.x, b.y)) < SAME_SOURCE);
        // Not confirmed: left where the filter put it.
        let mut e = hypothesis(7.5, 5.0, 5000.0);
        assert_eq!(c.confirm(&mut e), 0);
        assert_eq!((e.sources[0].x, e.sources[0].y), (7.5, 5.0));
    }

    #[test]
    fn the_rules_by_hand() {
        let c = cfg();
        let at = Point::new(0.0, 0.0);
        let fit = LocalCheck {
            x: 0.6,
            y: 0.8,
            intensity: 2000.0,
            background: 500.0,
            sd_x: 0.5,
            sd_y: 0.5,
            readings: 50,
            chi2: 50.0,
        };
        // 1 m away, sd 0.5 m, twice the intensity: every limit, met.
        assert!(fit.confirms(at, 1000.0, &c));
        assert!(fit.confirms(at, 4000.0, &c));
        assert!(!fit.confirms(at, 999.0, &c));
        assert!(!fit.confirms(at, 4001.0, &c));
        assert!(!LocalCheck { x: 0.61, ..fit }.confirms(at, 1000.0, &c));
        assert!(!LocalCheck { sd_y: 0.51, ..fit }.confirms(at, 1000.0, &c));
        assert!(
            !LocalCheck {
                sd_x: Real::NAN,
                ..fit
            }
            .confirms(at, 1000.0, &c)
        );
    }

    #[test]
    fn the_latest_readings_within_the_window_and_no_bad_one() {
        // The grid 4 and 12 times over (read whole, and merged latest
        // first), plus a reading with no rate: a check uses the latest
        // MAX_READINGS within the window, in the order taken.
        for copies in [4, 12] {
            let mut ms = Vec::new();
            for _ in 0..copies {
                ms.extend(readings(5000.0));
            }
            ms.insert(
                5,
                Measurement {
                    cps: Real::NAN,
                    ..ms[5]
                },
            );
            let mut c = confirmer(&ms);
            for at in [Point::new(5.0, 5.0), Point::new(0.3, 9.1)] {
                c.gather(at, Src::Own);
                let within: Vec<u32> = (0..ms.len() as u32)
                    .filter(|&i| {
                        ms[i as usize].cps.is_finite()
                            && ms[i as usize].position().dist(at) <= WINDOW
                    })
                    .collect();
                let keep = within.len().min(MAX_READINGS);
                assert_eq!(c.near, within[within.len() - keep..], "{copies} {at:?}");
                // Past the cap at the centre, and for the corner with 12.
                assert!(within.len() > MAX_READINGS || (copies == 4 && at.x < 1.0));
            }
            let mut e = hypothesis(5.2, 5.1, 5000.0);
            assert_eq!(c.confirm(&mut e), 1);
        }
    }
    #[test]
    fn a_confirmer_of_the_callers_record_checks_as_one_keeping_a_copy() {
        // Noisy readings of a source of 5000 cps at 1 m at (5, 5), three
        // times over, one without a rate: every 50 readings both
        // confirmers check the same hypotheses, with the same white
        // noise, the same readings and the same results, bit for bit.
        let mut ms = Vec::new();
        for k in 0..3 {
            for (i, z) in readings(5000.0).into_iter().enumerate() {
                let wobble = (((i * 7 + k * 13) % 11) as Real - 5.0) * 6.0;
                ms.push(Measurement {
                    t: ms.len() as Real,
                    cps: z.cps + wobble,
                    ..z
                });
            }
        }
        ms[40].cps = Real::NAN;
        let (mut own, mut record) = (Confirmer::new(cfg()), Confirmer::new(cfg()));
        let mut checked = 0;
        for k in 0..ms.len() {
            own.push(&ms[k]);
            record.push_from(&ms[..=k]);
            assert_eq!(
                own.white_variance().to_bits(),
                record.white_variance().to_bits()
            );
            if k % 50 == 49 {
                for (x, y) in [(5.2, 5.1), (2.0, 8.0), (5.0, 5.0)] {
                    let (mut a, mut b) = (hypothesis(x, y, 5000.0), hypothesis(x, y, 5000.0));
                    let kept = own.confirm(&mut a);
                    assert_eq!(kept, record.confirm_from(&ms, &mut b));
                    assert_eq!(format!("{a:?}"), format!("{b:?}"));
                    assert_eq!(own.near, record.near);
                    checked += kept;
                }
            }
        }
        assert!(own.white_variance() > 0.0);
        // The hypotheses at the source were confirmed, the far one not.
        assert!(checked >= 6, "{checked}");
        assert!(record.xs.is_empty() && record.rates.is_empty());
    }
}
