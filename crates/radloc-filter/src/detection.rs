//! The detection-limit map (beyond the paper): for every point of the free
//! region, the weakest source (cps at 1 m) that the measurements taken so
//! far would have revealed there with a stated probability, given the
//! background and the sources already found. It is what a clearance survey
//! can sign: "no source stronger than X is left at this point, at 95 %".
//!
//! **Model.** A source of intensity q at point p adds q·a_i(p) to the
//! detected rate of reading i, to first order, with
//!
//! ```text
//! a_i(p) = e^(−τλ_i) (1 − τλ_i) / (d_i(p)² + D²)
//! ```
//!
//! (the paralyzable counter's slope at the reading's true rate λ_i times the
//! geometric factor of [`physics`](radloc_core::physics)). With the reading
//! variances V_i ([`reading_variance`]: the counter's own plus a white
//! over-dispersion), the best estimate of q at p has standard deviation
//! σ_q(p) = 1/√S(p), with the information S(p) = Σ_i a_i(p)² / V_i.
//!
//! **Decision rule.** The refinement ([`refine`](crate::refine)) adds a
//! source when it gains at least G nats, G = max(3/2 ln n, `min_gain`); a
//! source exactly at p gains z²/2 with z = q̂/σ_q ~ N(q/σ_q, 1). It is
//! detected with probability at least `confidence` when
//!
//! ```text
//! q ≥ L(p) = (√(2G) + z_c) · σ_q(p),   z_c = Φ⁻¹(confidence)
//! ```
//!
//! (Currie's detection limit, with the critical level set by the
//! refinement's own threshold). With G = 12 nats and 95 %, L = 6.54 σ_q.
//!
//! **Background variation.** The refinement lets the background vary
//! smoothly (σ_f, ℓ: `filter.background_*`), and a weak source seen only
//! from afar looks like a hill of it. So each point's information is that
//! of q with a local background bump β·ρ_i(p), ρ_i = e^(−d_i²/2ℓ²) (the
//! field's correlation between p and reading i), and a local quadratic
//! of it: b_ij = slope_i·ρ_i·m_j with m = {1, u, v, u², uv, v²} and
//! (u, v) the reading's offset from p over ℓ, each coefficient with prior
//! N(0, σ_f²). They are profiled out: S = S_aa − cᵀ (B + I/σ_f²)⁻¹ c with
//! S_aa = Σ a²/V, c_j = Σ a b_j/V, B_jk = Σ b_j b_k/V. This is a local
//! stand-in for the refinement's whole background field.
//!
//! **Found sources.** Their counts enter through λ_i (larger variance, lower
//! slope near them). Points within `exclusion` (m) of a found source are
//! masked: a second source that close is not told apart from the first.
//!
//! **Incremental.** [`DetectionMap::add`] adds one reading's information to
//! the grid points within `cutoff` of it (O(points in a disc)); the limit
//! of every point is read off at any time.

use crate::refine::{BackgroundDesign, reading_variance};
use radloc_core::Region;
use radloc_core::math::{Point, Real};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Information of a reading is added only within this distance (m): at
/// 15 m a reading's a² is 2·10⁻⁵ of its value at 1 m.
pub const DEFAULT_CUTOFF: Real = 15.0;

/// Largest number of grid points of a map; a larger site gets a coarser grid.
pub const MAX_POINTS: usize = 200_000;

/// Φ⁻¹(p), the standard normal quantile, for 0 < p < 1 (Acklam's rational
/// approximation: relative error below 1.15e-9).
pub fn normal_quantile(p: Real) -> Real {
    const A: [Real; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [Real; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [Real; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [Real; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    if p.is_nan() || p <= 0.0 {
        return Real::NEG_INFINITY;
    }
    if p >= 1.0 {
        return Real::INFINITY;
    }
    let lo = 0.02425;
    if p < lo {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - lo {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        let q = (-2.0 * (1.0 - p).ln()).sqrt();
        -(((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    }
}

/// Exact points computed together by [`DetectionMap::correct`]: nearby
/// points (consecutive in the grid's order) share each reading's field row.
const EXACT_BLOCK: usize = 32;

/// Nuisance terms of the local background: ρ·{1, u, v, u², uv, v²}.
const NUISANCE: usize = 6;

/// Running sums per point: 1 + 6 + 21.
const SUMS: usize = 1 + NUISANCE + NUISANCE * (NUISANCE + 1) / 2;

/// Adds one reading's terms (weight `w` = slope²/V, squared distance `d2`
/// from `at` to the point `p`) to a point's running sums.
#[allow(clippy::too_many_arguments)]
fn accumulate(
    acc: &mut [Real],
    w: Real,
    d2: Real,
    at: Point,
    p: Point,
    height: Real,
    sf: Real,
    l: Real,
) {
    let g = 1.0 / (d2 + height * height);
    acc[0] += w * g * g;
    if sf > 0.0 {
        let l = l.max(1e-6);
        let rho = (-d2 * 0.5 / (l * l)).exp();
        let (u, v) = ((at.x - p.x) / l, (at.y - p.y) / l);
        let b = [rho, rho * u, rho * v, rho * u * u, rho * u * v, rho * v * v];
        let mut t = 1;
        for i in 0..NUISANCE {
            acc[t] += w * g * b[i];
            t += 1;
        }
        for i in 0..NUISANCE {
            for j in i..NUISANCE {
                acc[t] += w * b[i] * b[j];
                t += 1;
            }
        }
    }
}

/// S_aa − cᵀ (B + I/σ_f²)⁻¹ c from the sums of one point (S_aa alone when
/// σ_f = 0 or the system is singular).
fn profiled(acc: &[Real], sf: Real) -> Real {
    let saa = acc[0];
    if sf <= 0.0 {
        return saa;
    }
    let c = nalgebra::SVector::<Real, NUISANCE>::from_fn(|i, _| acc[1 + i]);
    let mut b = nalgebra::SMatrix::<Real, NUISANCE, NUISANCE>::zeros();
    let mut t = 1 + NUISANCE;
    for i in 0..NUISANCE {
        for j in i..NUISANCE {
            b[(i, j)] = acc[t];
            b[(j, i)] = acc[t];
            t += 1;
        }
    }
    let prior = 1.0 / (sf * sf);
    for i in 0..NUISANCE {
        b[(i, i)] += prior;
    }
    match b.cholesky() {
        Some(ch) => (saa - c.dot(&ch.solve(&c))).max(0.0),
        None => saa,
    }
}

/// What the map needs to know.
#[derive(Debug, Clone)]
pub struct DetectionConfig {
    pub region: Region,
    /// Detector height D (m).
    pub height: Real,
    /// Dead time τ (s).
    pub dead_time: Real,
    /// Sample period Δt (s).
    pub sample_period: Real,
    /// Probability of detection the limit is stated at (e.g. 0.95).
    pub confidence: Real,
    /// The refinement's floor of the gain a source must bring (nats).
    pub min_gain: Real,
    /// Grid spacing (m); 0: automatic ([`auto_grid`]).
    pub grid: Real,
    /// Points this close to a found source are masked (m).
    pub exclusion: Real,
    /// White over-dispersion σ_w² of the readings (cps²).
    pub white_var: Real,
    /// σ_f (cps) and ℓ (m) of the smooth background variation a source
    /// must be told apart from (0: a constant background).
    pub background_variation: Real,
    pub background_length: Real,
    /// Readings add information only within this distance (m).
    pub cutoff: Real,
}

impl DetectionConfig {
    /// The map's settings for a scenario (`survey.detect_*` keys, the
    /// detector, `filter.refine_min_gain`).
    pub fn from_scenario(s: &radloc_core::scenario::Scenario) -> Self {
        Self {
            region: s.region.clone(),
            height: s.detector.height,
            dead_time: s.detector.dead_time,
            sample_period: s.detector.sample_period,
            confidence: s.survey.detect_confidence,
            min_gain: s.filter.refine_min_gain,
            grid: s.survey.detect_grid,
            exclusion: s.survey.detect_exclusion,
            white_var: 0.0,
            background_variation: s.filter.background_variation,
            background_length: s.filter.background_length,
            cutoff: DEFAULT_CUTOFF,
        }
    }
}

/// The automatic grid spacing: 0.5 m, coarser on large sites so that the
/// bounding box holds at most [`MAX_POINTS`] points.
pub fn auto_grid(region: &Region) -> Real {
    let (min, max) = region.bbox();
    let area = ((max.x - min.x) * (max.y - min.y)).max(1e-6);
    (area / MAX_POINTS as Real).sqrt().max(0.5)
}

/// The map's figures over the free region, for summary.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectionSummary {
    /// Probability of detection the limits are stated at.
    pub confidence: Real,
    /// Grid spacing (m).
    pub grid_m: Real,
    /// The target (cps at 1 m) the area fraction refers to.
    pub target_cps_at_1m: Real,
    /// The highest limit over the free, unmasked points (cps at 1 m); None
    /// when some point has no information at all.
    pub max_cps_at_1m: Option<Real>,
    /// Where it is.
    pub max_at: Option<[Real; 2]>,
    /// The 95th percentile of the limit over the free, unmasked area.
    pub p95_cps_at_1m: Option<Real>,
    /// The median.
    pub median_cps_at_1m: Option<Real>,
    /// Fraction of the free, unmasked area whose limit is at or below the target.
    pub area_fraction_below_target: Real,
    /// Free area (m²) and the part masked around found sources.
    pub free_area_m2: Real,
    pub masked_area_m2: Real,
    /// Masking radius around found sources (m).
    pub exclusion_m: Real,
    /// The gain a source must bring (nats) and the factor L·√S.
    pub threshold_nats: Real,
    pub factor: Real,
    /// Readings the map holds.
    pub measurements: usize,
}

/// The readings a map is made of, however they are kept: reading `i`'s
/// position and true rate (cps).
pub trait MapReadings: Sync {
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    fn reading(&self, i: usize) -> (Point, Real);
}

/// Readings kept as columns of positions and rates (the shorter one
/// counts).
struct Columns<'a>(&'a [Point], &'a [Real]);

impl MapReadings for Columns<'_> {
    fn len(&self) -> usize {
        self.0.len().min(self.1.len())
    }
    fn reading(&self, i: usize) -> (Point, Real) {
        (self.0[i], self.1[i])
    }
}

/// The detection-limit map (see the module docs).
#[derive(Debug, Clone)]
pub struct DetectionMap {
    cfg: DetectionConfig,
    origin: Point,
    step: Real,
    nx: usize,
    ny: usize,
    /// Grid index of every free point, and its centre.
    free: Vec<usize>,
    centres: Vec<Point>,
    /// Free-point index of every grid point (usize::MAX: not free).
    slot: Vec<usize>,
    /// Information S per free point (1/cps² at 1 m), after the local
    /// background bump is profiled out (module docs).
    info: Vec<Real>,
    /// The local approximation's own value per free point (`info` may
    /// have been corrected since: [`DetectionMap::correct`]).
    approx: Vec<Real>,
    /// Per free point, [`SUMS`] running sums: Σ a²/V, Σ a·b_j/V, and the
    /// upper triangle of Σ b_i b_j/V.
    sums: Vec<Real>,
    readings: usize,
    /// The target (cps at 1 m) at which [`DetectionMap::add`] stops
    /// profiling a point ([`DetectionMap::settle_at`]; infinite: never).
    settled: Real,
    /// Points whose `info` and `approx` stopped being updated (their sums
    /// still are), and the least `info` among them.
    stale: Vec<bool>,
    least_stale: Real,
}

/// A point is left as it is once its information is this many times what
/// the settled target needs ([`DetectionMap::settle_at`]): the need grows
/// with the log of the number of readings, and a point it overtakes is
/// brought up to date.
const SETTLE_HEADROOM: Real = 1.25;

impl DetectionMap {
    /// An empty map (no reading yet: every limit infinite).
    pub fn new(cfg: DetectionConfig) -> Self {
        let (min, max) = cfg.region.bbox();
        let coarsest = (((max.x - min.x) * (max.y - min.y)).max(1e-6) / MAX_POINTS as Real).sqrt();
        let step = if cfg.grid > 0.0 && cfg.grid.is_finite() {
            cfg.grid.max(coarsest)
        } else {
            auto_grid(&cfg.region)
        };
        let nx = (((max.x - min.x) / step).ceil() as usize).max(1);
        let ny = (((max.y - min.y) / step).ceil() as usize).max(1);
        let mut free = Vec::new();
        let mut centres = Vec::new();
        let mut slot = vec![usize::MAX; nx * ny];
        for j in 0..ny {
            for i in 0..nx {
                let p = Point::new(
                    min.x + (i as Real + 0.5) * step,
                    min.y + (j as Real + 0.5) * step,
                );
                if cfg.region.is_free(p) {
                    slot[j * nx + i] = free.len();
                    free.push(j * nx + i);
                    centres.push(p);
                }
            }
        }
        let n = free.len();
        Self {
            cfg,
            origin: min,
            step,
            nx,
            ny,
            free,
            centres,
            slot,
            info: vec![0.0; n],
            approx: vec![0.0; n],
            sums: vec![0.0; n * SUMS],
            readings: 0,
            settled: Real::INFINITY,
            stale: vec![false; n],
            least_stale: Real::INFINITY,
        }
    }

    /// From now on [`DetectionMap::add`] leaves a point's information as
    /// it is once it is [`SETTLE_HEADROOM`] times what a limit of `target`
    /// (cps at 1 m) needs (its sums still grow). The information only grows
    /// with readings, so the point stays above that need, and whoever asks
    /// only whether points are below it (the stop rule, the detection
    /// planner's deficits) gets the same answers without the point's
    /// profiling at every reading near it. When the need (which grows with
    /// the log of the readings) overtakes such a point, `add` brings it up
    /// to date; so do the limits and the summary, for every point.
    pub fn settle_at(&mut self, target: Real) {
        self.settled = if target > 0.0 { target } else { Real::INFINITY };
    }

    /// The information of point `k` up to date.
    fn current_info(&self, k: usize) -> Real {
        if self.stale[k] {
            self.up_to_date(k).0
        } else {
            self.info[k]
        }
    }

    /// Point `k`'s information and local approximation from its sums as
    /// they stand: the increment of the approximation since it was last
    /// profiled, added to the information.
    fn up_to_date(&self, k: usize) -> (Real, Real) {
        let new = profiled(
            &self.sums[k * SUMS..(k + 1) * SUMS],
            self.cfg.background_variation,
        );
        ((self.info[k] + new - self.approx[k]).max(0.0), new)
    }

    pub fn config(&self) -> &DetectionConfig {
        &self.cfg
    }

    /// Grid spacing (m), origin (the bounding box's lower corner) and size.
    pub fn grid(&self) -> (Point, Real, usize, usize) {
        (self.origin, self.step, self.nx, self.ny)
    }

    /// Centres of the free grid points.
    pub fn points(&self) -> &[Point] {
        &self.centres
    }

    /// Grid index (j·nx + i) of every free point.
    pub fn grid_indices(&self) -> &[usize] {
        &self.free
    }

    /// Information S per free point.
    pub fn information(&self) -> &[Real] {
        &self.info
    }

    pub fn measurements(&self) -> usize {
        self.readings
    }

    /// Information a reading at `at` with true rate `rate` (cps) gives a
    /// source at `p`: a²/V.
    pub fn reading_information(&self, at: Point, rate: Real, p: Point) -> Real {
        let (slope, var) = self.slope_and_variance(rate);
        let a = slope / (at.dist2(p) + self.cfg.height * self.cfg.height);
        a * a / var
    }

    /// a²·(d² + D²)²/V of a reading at true rate `rate`: its information
    /// per unit of the squared geometric factor.
    pub fn reading_weight(&self, rate: Real) -> Real {
        if !rate.is_finite() {
            return 0.0;
        }
        let (slope, var) = self.slope_and_variance(rate);
        let w = slope * slope / var;
        if w.is_finite() { w } else { 0.0 }
    }

    /// Calls `f(k, centre, d²)` for every free point k within `r` (m) of `c`.
    pub fn for_points_near(&self, c: Point, r: Real, mut f: impl FnMut(usize, Point, Real)) {
        if !(c.x.is_finite() && c.y.is_finite()) {
            return;
        }
        let lo_i = ((c.x - r - self.origin.x) / self.step).floor().max(0.0) as usize;
        let lo_j = ((c.y - r - self.origin.y) / self.step).floor().max(0.0) as usize;
        let hi_i = (((c.x + r - self.origin.x) / self.step).ceil().max(0.0) as usize).min(self.nx);
        let hi_j = (((c.y + r - self.origin.y) / self.step).ceil().max(0.0) as usize).min(self.ny);
        let r2 = r * r;
        for j in lo_j..hi_j {
            let y = self.origin.y + (j as Real + 0.5) * self.step;
            let dy2 = (y - c.y) * (y - c.y);
            if dy2 > r2 {
                continue;
            }
            for i in lo_i..hi_i {
                let k = self.slot[j * self.nx + i];
                if k == usize::MAX {
                    continue;
                }
                let x = self.origin.x + (i as Real + 0.5) * self.step;
                let d2 = (x - c.x) * (x - c.x) + dy2;
                if d2 <= r2 {
                    f(k, self.centres[k], d2);
                }
            }
        }
    }

    /// The counter's slope dμ/dλ at true rate `rate`, and the reading's
    /// variance there. The variance is that of at least one count over Δt,
    /// so a reading where nothing is expected is not worth infinite
    /// information.
    fn slope_and_variance(&self, rate: Real) -> (Real, Real) {
        let lam = rate.max(0.0);
        let tl = self.cfg.dead_time * lam;
        let slope = (-tl).exp() * (1.0 - tl);
        let var = reading_variance(
            lam.max(1.0 / self.cfg.sample_period),
            self.cfg.dead_time,
            self.cfg.sample_period,
            self.cfg.white_var,
        );
        (slope, var)
    }

    /// Adds one reading taken at `at` where the true rate (background and
    /// found sources, no dead time) is `rate` cps.
    pub fn add(&mut self, at: Point, rate: Real) {
        if !(at.x.is_finite() && at.y.is_finite() && rate.is_finite()) {
            return;
        }
        self.readings += 1;
        // Beyond the counter's peak the slope is negative: the square counts.
        let w = self.reading_weight(rate);
        if w <= 0.0 {
            self.refresh_overtaken();
            return;
        }
        let h = self.cfg.height;
        let sf = self.cfg.background_variation;
        let l = self.cfg.background_length;
        let mut info = std::mem::take(&mut self.info);
        let mut approx = std::mem::take(&mut self.approx);
        let mut sums = std::mem::take(&mut self.sums);
        let mut stale = std::mem::take(&mut self.stale);
        let settled = if self.settled.is_finite() {
            SETTLE_HEADROOM * self.required_information(self.settled)
        } else {
            Real::INFINITY
        };
        let mut least = self.least_stale;
        self.for_points_near(at, self.cfg.cutoff, |k, p, d2| {
            // a = slope·g and b_j = slope·ρ·m_j: w = slope²/V.
            let acc = &mut sums[k * SUMS..(k + 1) * SUMS];
            accumulate(acc, w, d2, at, p, h, sf, l);
            if stale[k] || info[k] >= settled {
                stale[k] = true;
                least = least.min(info[k]);
                return;
            }
            // The reading's increment of the local approximation, added to
            // what may be a corrected value.
            let new = profiled(acc, sf);
            info[k] = (info[k] + new - approx[k]).max(0.0);
            approx[k] = new;
        });
        self.info = info;
        self.approx = approx;
        self.sums = sums;
        self.stale = stale;
        self.least_stale = least;
        self.refresh_overtaken();
    }

    /// [`DetectionMap::add`] for every reading of `at` with true rates
    /// `rates`, in order, with each touched point's local background
    /// profiled once at the end instead of after every reading: the same
    /// map up to rounding (the per-reading increments telescope), at a
    /// fraction of the cost (one 6 × 6 Cholesky per point instead of one
    /// per point and reading).
    pub fn add_all(&mut self, at: &[Point], rates: &[Real]) {
        self.add_all_from(&Columns(at, rates));
    }

    /// [`DetectionMap::add_all`] for the readings of `readings`, however
    /// they are kept (made one at a time where they are used: a long
    /// record's map holds no column of them).
    pub fn add_all_from(&mut self, readings: &impl MapReadings) {
        let h = self.cfg.height;
        let sf = self.cfg.background_variation;
        let l = self.cfg.background_length;
        let mut sums = std::mem::take(&mut self.sums);
        let mut touched = vec![false; self.info.len()];
        for (p, rate) in (0..readings.len()).map(|i| readings.reading(i)) {
            if !(p.x.is_finite() && p.y.is_finite() && rate.is_finite()) {
                continue;
            }
            self.readings += 1;
            let w = self.reading_weight(rate);
            if w <= 0.0 {
                continue;
            }
            self.for_points_near(p, self.cfg.cutoff, |k, c, d2| {
                accumulate(&mut sums[k * SUMS..(k + 1) * SUMS], w, d2, p, c, h, sf, l);
                touched[k] = true;
            });
        }
        for (k, _) in touched.iter().enumerate().filter(|(_, t)| **t) {
            let new = profiled(&sums[k * SUMS..(k + 1) * SUMS], sf);
            self.info[k] = (self.info[k] + new - self.approx[k]).max(0.0);
            self.approx[k] = new;
            self.stale[k] = false;
        }
        self.sums = sums;
    }

    /// Brings the points [`DetectionMap::settle_at`] left behind up to
    /// date when the settled target's need has overtaken one of them.
    fn refresh_overtaken(&mut self) {
        if self.settled.is_finite() && self.required_information(self.settled) > self.least_stale {
            self.refresh();
        }
    }

    /// Brings every point [`DetectionMap::settle_at`] left behind up to
    /// date.
    fn refresh(&mut self) {
        self.least_stale = Real::INFINITY;
        for k in 0..self.info.len() {
            if self.stale[k] {
                (self.info[k], self.approx[k]) = self.up_to_date(k);
                self.stale[k] = false;
            }
        }
    }

    /// The local approximation's information of free point `k` over its
    /// information without the background field (1 before any reading):
    /// the share of a new reading's information the field leaves, about.
    pub fn profile_ratio(&self, k: usize) -> Real {
        let saa = self.sums.get(k * SUMS).copied().unwrap_or(0.0);
        if saa > 0.0 {
            (self.approx[k] / saa).clamp(0.0, 1.0)
        } else {
            1.0
        }
    }

    /// The sub-grid stride [`DetectionMap::correct`] uses with `m1`
    /// nuisance terms: 1 (every point) when that costs at most about 3·10⁸
    /// operations.
    pub fn exact_stride(&self, m1: usize) -> usize {
        let budget = 3e8 / (m1 as Real * m1 as Real).max(1.0);
        ((self.info.len() as Real / budget.max(1.0)).sqrt().ceil() as usize).max(1)
    }

    /// Counts `n` readings without adding their information (for a map
    /// [`DetectionMap::correct`] then computes exactly at every point).
    pub fn set_readings(&mut self, n: usize) {
        self.readings = n;
    }

    /// Sets the white over-dispersion σ_w² (cps²) of readings added from now on.
    pub fn set_white_variance(&mut self, white_var: Real) {
        if white_var.is_finite() && white_var >= 0.0 {
            self.cfg.white_var = white_var;
        }
    }

    /// Replaces the local approximation by the information with the
    /// refinement's whole background field and b₀ profiled out, for
    /// readings at `at` with true rates `rates` and the field `design` (of
    /// the same readings): S = S_aa − uᵀ M⁻¹ u with M = Σ_i w_i c_i c_iᵀ + P
    /// over the nuisance regressors c_i = (1, φ_i1, …) and u = Σ_i w_i g_i c_i.
    ///
    /// It is exact at a subset of the free points (every point when the
    /// cost allows, about 3·10⁸ operations at most) and carried to the
    /// others as the ratio to the approximation at the nearest one.
    /// Readings added afterwards add their local increments.
    ///
    /// Returns false, changing nothing, when there is nothing to correct
    /// (no reading or no free point) or the nuisance normal matrix is not
    /// definite. With [`DetectionMap::exact_stride`] 1 the result does not
    /// depend on the readings added before: a caller that only wants this
    /// map may skip [`DetectionMap::add`] (and call
    /// [`DetectionMap::set_readings`]) and add them only if this fails.
    pub fn correct(&mut self, design: &BackgroundDesign, at: &[Point], rates: &[Real]) -> bool {
        self.correct_from(design, &Columns(at, rates))
    }

    /// [`DetectionMap::correct`] for the readings of `readings`, however
    /// they are kept (each reading and its weight made again where they
    /// are used: a long record's map holds no column of them).
    pub fn correct_from(&mut self, design: &BackgroundDesign, readings: &impl MapReadings) -> bool {
        let n = readings.len().min(design.readings());
        if n == 0 || self.info.is_empty() {
            return false;
        }
        self.refresh();
        let m1 = design.len + 1;
        // Reading i's position and weight.
        let weighted = |i: usize| {
            let (p, rate) = readings.reading(i);
            (p, self.reading_weight(rate))
        };
        let mut mm = nalgebra::DMatrix::<Real>::zeros(m1, m1);
        let mut wsum = 0.0;
        let mut row = Vec::new();
        for i in 0..n {
            let (a, wi) = weighted(i);
            if !(wi > 0.0 && a.x.is_finite() && a.y.is_finite()) {
                continue;
            }
            wsum += wi;
            row.clear();
            design.for_each(i, a, |k, v| row.push((k, v)));
            let row = &row;
            mm[(0, 0)] += wi;
            for &(k, v) in row {
                mm[(0, 1 + k)] += wi * v;
                mm[(1 + k, 0)] += wi * v;
                for &(l, u) in row {
                    mm[(1 + k, 1 + l)] += wi * v * u;
                }
            }
        }
        // b₀ has a flat prior (a tiny ridge keeps M definite); the bumps
        // N(0, σ_β²).
        mm[(0, 0)] += 1e-9 * wsum + 1e-300;
        if design.len > 0 {
            let p = 1.0 / (design.prior_sd * design.prior_sd).max(1e-300);
            for k in 1..m1 {
                mm[(k, k)] += p;
            }
        }
        let Some(chol) = mm.cholesky() else {
            return false;
        };
        let l = chol.l();
        // Exact points: every `stride`-th in x and y.
        let stride = self.exact_stride(m1);
        let d2h = self.cfg.height * self.cfg.height;
        let r2 = self.cfg.cutoff * self.cfg.cutoff;
        // The exact points in blocks of nearby ones (in parallel: each
        // point's sums run over the readings in order, so the result is
        // the same on any number of threads). A reading's field row is
        // made once per block, only when it reaches a point of the block.
        let picked: Vec<usize> = (0..self.free.len())
            .filter(|&k| {
                let g = self.free[k];
                let (i, j) = (g % self.nx, g / self.nx);
                i % stride == stride / 2 && j % stride == stride / 2
            })
            .collect();
        let exact_at: Vec<(usize, Real)> = picked
            .par_chunks(EXACT_BLOCK)
            .flat_map_iter(|block| {
                let pts: Vec<Point> = block.iter().map(|&k| self.centres[k]).collect();
                let (mut lo, mut hi) = (pts[0], pts[0]);
                for p in &pts {
                    lo = Point::new(lo.x.min(p.x), lo.y.min(p.y));
                    hi = Point::new(hi.x.max(p.x), hi.y.max(p.y));
                }
                let mut u = vec![0.0; pts.len() * m1];
                let mut saa = vec![0.0; pts.len()];
                let mut row: Vec<(usize, Real)> = Vec::new();
                for r in 0..n {
                    let (a, wr) = weighted(r);
                    // No point of the block within reach (the distance to
                    // the block's box is at most that to any of its points).
                    let dx = (lo.x - a.x).max(a.x - hi.x).max(0.0);
                    let dy = (lo.y - a.y).max(a.y - hi.y).max(0.0);
                    let finite = a.x.is_finite() && a.y.is_finite();
                    if !(finite && wr > 0.0 && dx * dx + dy * dy <= r2) {
                        continue;
                    }
                    let mut made = false;
                    for (q, &p) in pts.iter().enumerate() {
                        let d2 = a.dist2(p);
                        if d2.is_nan() || d2 > r2 {
                            continue;
                        }
                        if !made {
                            row.clear();
                            design.for_each(r, a, |b, v| row.push((b, v)));
                            made = true;
                        }
                        let gi = 1.0 / (d2 + d2h);
                        saa[q] += wr * gi * gi;
                        let uq = &mut u[q * m1..(q + 1) * m1];
                        uq[0] += wr * gi;
                        for &(b, v) in &row {
                            uq[1 + b] += wr * gi * v;
                        }
                    }
                }
                let l = &l;
                block.iter().enumerate().map(move |(q, &k)| {
                    let uq = nalgebra::DVector::from_column_slice(&u[q * m1..(q + 1) * m1]);
                    let y = l.solve_lower_triangular(&uq).unwrap_or_else(|| uq.clone());
                    (k, (saa[q] - y.norm_squared()).max(0.0))
                })
            })
            .collect();
        if exact_at.is_empty() {
            return false;
        }
        // Ratio to the approximation at each exact point, carried to the
        // nearest exact point's neighbours.
        let ratio: Vec<(Point, Real)> = exact_at
            .iter()
            .map(|&(k, e)| {
                let a = self.approx[k];
                (self.centres[k], if a > 0.0 { e / a } else { 1.0 })
            })
            .collect();
        let exact: std::collections::HashMap<usize, Real> = exact_at.into_iter().collect();
        let reach = (stride as Real * self.step * 1.5).powi(2);
        for k in 0..self.info.len() {
            if let Some(&e) = exact.get(&k) {
                self.info[k] = e;
                continue;
            }
            let p = self.centres[k];
            let nearest = ratio
                .iter()
                .filter(|(q, _)| q.dist2(p) <= reach)
                .min_by(|a, b| a.0.dist2(p).total_cmp(&b.0.dist2(p)))
                .or_else(|| {
                    ratio
                        .iter()
                        .min_by(|a, b| a.0.dist2(p).total_cmp(&b.0.dist2(p)))
                });
            if let Some(&(_, r)) = nearest {
                self.info[k] = (self.approx[k] * r).max(0.0);
            }
        }
        true
    }

    /// The gain (nats) a source must bring with `n` readings:
    /// max(3/2 ln n, `min_gain`).
    pub fn threshold(&self) -> Real {
        (1.5 * (self.readings.max(1) as Real).ln()).max(self.cfg.min_gain)
    }

    /// L·√S = √(2G) + z_c.
    pub fn factor(&self) -> Real {
        (2.0 * self.threshold()).sqrt() + normal_quantile(self.cfg.confidence)
    }

    /// The limit (cps at 1 m) of every free point; infinite where no
    /// reading sees it.
    pub fn limits(&self) -> Vec<Real> {
        let f = self.factor();
        (0..self.info.len())
            .map(|k| self.current_info(k))
            .map(|s| {
                if s > 0.0 {
                    f / s.sqrt()
                } else {
                    Real::INFINITY
                }
            })
            .collect()
    }

    /// The information a point needs for its limit to be `target`.
    pub fn required_information(&self, target: Real) -> Real {
        let f = self.factor() / target.max(Real::MIN_POSITIVE);
        f * f
    }

    /// Whether free point `k` is masked by one of `found`.
    pub fn masked(&self, k: usize, found: &[Point]) -> bool {
        let r2 = self.cfg.exclusion * self.cfg.exclusion;
        found.iter().any(|s| s.dist2(self.centres[k]) <= r2)
    }

    /// Free, unmasked points whose limit is above `target`, and all free,
    /// unmasked points: one pass.
    pub fn above_and_kept(&self, target: Real, found: &[Point]) -> (usize, usize) {
        let need = self.required_information(target);
        let (mut kept, mut above) = (0usize, 0usize);
        for k in 0..self.info.len() {
            if !self.masked(k, found) {
                kept += 1;
                if self.info[k] < need && self.current_info(k) < need {
                    above += 1;
                }
            }
        }
        (above, kept)
    }

    /// Free, unmasked points whose limit is above `target`.
    pub fn points_above(&self, target: Real, found: &[Point]) -> usize {
        self.above_and_kept(target, found).0
    }

    /// Whether `above` of `kept` points above the target leave the fraction
    /// `area` at or below it.
    pub fn area_met(above: usize, kept: usize, area: Real) -> bool {
        above as Real <= (1.0 - area.clamp(0.0, 1.0)) * kept as Real + 1e-9
    }

    /// Whether at most the fraction 1 − `area` of the free, unmasked points
    /// is above `target`.
    pub fn area_at_target(&self, target: Real, found: &[Point], area: Real) -> bool {
        let (above, kept) = self.above_and_kept(target, found);
        Self::area_met(above, kept, area)
    }

    /// The map's figures with target `target` and the sources `found`.
    pub fn summary(&self, target: Real, found: &[Point]) -> DetectionSummary {
        let cell_area = self.step * self.step;
        let limits = self.limits();
        let mut kept: Vec<(Real, usize)> = Vec::with_capacity(limits.len());
        let mut masked = 0usize;
        for (k, &l) in limits.iter().enumerate() {
            if self.masked(k, found) {
                masked += 1;
            } else {
                kept.push((l, k));
            }
        }
        // Order statistics by selection (a total order: the limit, then the
        // point), the same values a sort would give, in linear time.
        let order = |a: &(Real, usize), b: &(Real, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
        let finite = |v: Real| v.is_finite().then_some(v);
        let mut quantile = |q: Real| -> Option<Real> {
            if kept.is_empty() {
                return None;
            }
            let idx = ((q * kept.len() as Real).ceil() as usize).clamp(1, kept.len()) - 1;
            finite(kept.select_nth_unstable_by(idx, order).1.0)
        };
        let (p95, median) = (quantile(0.95), quantile(0.5));
        let below = kept.iter().filter(|(l, _)| *l <= target).count();
        let last = kept.iter().copied().max_by(order);
        let last = last.as_ref();
        DetectionSummary {
            confidence: self.cfg.confidence,
            grid_m: self.step,
            target_cps_at_1m: target,
            max_cps_at_1m: last.and_then(|l| finite(l.0)),
            max_at: last.map(|l| [self.centres[l.1].x, self.centres[l.1].y]),
            p95_cps_at_1m: p95,
            median_cps_at_1m: median,
            area_fraction_below_target: if kept.is_empty() {
                1.0
            } else {
                below as Real / kept.len() as Real
            },
            free_area_m2: self.info.len() as Real * cell_area,
            masked_area_m2: masked as Real * cell_area,
            exclusion_m: self.cfg.exclusion,
            threshold_nats: self.threshold(),
            factor: self.factor(),
            measurements: self.readings,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(side: Real) -> Region {
        Region::new(
            &[
                Point::new(0.0, 0.0),
                Point::new(side, 0.0),
                Point::new(side, side),
                Point::new(0.0, side),
            ],
            &[],
        )
        .unwrap()
    }

    fn config(side: Real) -> DetectionConfig {
        DetectionConfig {
            region: square(side),
            height: 0.5,
            dead_time: 0.0,
            sample_period: 1.0,
            confidence: 0.95,
            min_gain: 12.0,
            grid: 0.5,
            exclusion: 1.0,
            white_var: 0.0,
            background_variation: 0.0,
            background_length: 3.0,
            cutoff: DEFAULT_CUTOFF,
        }
    }

    #[test]
    fn the_exact_map_does_not_depend_on_the_readings_added_before() {
        // final_detection_map skips the local approximation when every
        // point is exact: the two ways must give the same map.
        let s = radloc_core::scenario::Scenario::load(None, &[]).unwrap();
        let ms: Vec<radloc_core::measurement::Measurement> = (0..300)
            .map(|k| {
                let t = k as Real;
                radloc_core::measurement::Measurement {
                    t,
                    x: 1.0 + 0.06 * t,
                    y: 10.0 + 6.0 * (0.05 * t).sin(),
                    heading: None,
                    cps: 500.0,
                }
            })
            .collect();
        let design =
            crate::refine::background_design(&crate::refine::RefineConfig::from_scenario(&s), &ms);
        let at: Vec<Point> = ms.iter().map(|m| m.position()).collect();
        let rates: Vec<Real> = at.iter().map(|p| 500.0 + 10.0 * p.x).collect();
        let mut with_adds = DetectionMap::new(DetectionConfig::from_scenario(&s));
        for (&p, &r) in at.iter().zip(&rates) {
            with_adds.add(p, r);
        }
        assert_eq!(with_adds.exact_stride(design.len + 1), 1);
        assert!(with_adds.correct(&design, &at, &rates));
        let mut without = DetectionMap::new(DetectionConfig::from_scenario(&s));
        without.set_readings(at.len());
        assert!(without.correct(&design, &at, &rates));
        let (a, b) = (with_adds.limits(), without.limits());
        assert_eq!(a, b);
        assert!(a.iter().filter(|l| l.is_finite()).count() > a.len() / 2);
        // Nothing to correct: false, and the map is left as it was.
        let mut empty = DetectionMap::new(DetectionConfig::from_scenario(&s));
        assert!(!empty.correct(&design, &[], &[]));
        assert!(empty.limits().iter().all(|l| l.is_infinite()));
    }

    #[test]
    fn the_exact_map_is_the_schur_complement_at_every_point() {
        // A 20 m square with the background field on and a 4 m cutoff (so
        // that blocks of points reach only some readings; the readings, on
        // four rows at y ≤ 8.5 m, reach no point above 12.5 m): every
        // point's information against S = S_aa − uᵀ M⁻¹ u made densely here.
        let mut cfg = config(20.0);
        cfg.cutoff = 4.0;
        let ms: Vec<radloc_core::measurement::Measurement> = (0..90)
            .map(|k| {
                let t = k as Real;
                radloc_core::measurement::Measurement {
                    t,
                    x: 0.5 + (t * 0.8) % 19.0,
                    y: 1.0 + 2.5 * (t * 0.8 / 19.0).floor(),
                    heading: None,
                    cps: 500.0,
                }
            })
            .collect();
        let mut rc = crate::refine::RefineConfig::from_scenario(
            &radloc_core::scenario::Scenario::load(None, &[]).unwrap(),
        );
        rc.region = cfg.region.clone();
        rc.background_variation = 60.0;
        rc.background_length = 3.0;
        let design = crate::refine::background_design(&rc, &ms);
        assert!(design.len > 10, "bumps: {}", design.len);
        let at: Vec<Point> = ms.iter().map(|m| m.position()).collect();
        let rates: Vec<Real> = at.iter().map(|p| 480.0 + 4.0 * p.y).collect();
        let mut map = DetectionMap::new(cfg.clone());
        map.set_readings(at.len());
        assert_eq!(map.exact_stride(design.len + 1), 1);
        assert!(map.correct(&design, &at, &rates));
        // Dense: the regressors c_i = (1, φ_i1, …) of every reading.
        let m1 = design.len + 1;
        let w: Vec<Real> = rates.iter().map(|&r| map.reading_weight(r)).collect();
        let c: Vec<nalgebra::DVector<Real>> = (0..ms.len())
            .map(|i| {
                let mut v = nalgebra::DVector::zeros(m1);
                v[0] = 1.0;
                design.for_each(i, at[i], |b, x| v[1 + b] = x);
                v
            })
            .collect();
        let mut mm = nalgebra::DMatrix::<Real>::zeros(m1, m1);
        for (ci, wi) in c.iter().zip(&w) {
            mm += *wi * ci * ci.transpose();
        }
        mm[(0, 0)] += 1e-9 * w.iter().sum::<Real>() + 1e-300;
        for k in 1..m1 {
            mm[(k, k)] += 1.0 / (design.prior_sd * design.prior_sd);
        }
        let inv = mm.cholesky().unwrap();
        let (d2h, r2) = (cfg.height * cfg.height, cfg.cutoff * cfg.cutoff);
        let mut reached = 0;
        for (k, &p) in map.points().iter().enumerate() {
            let mut u = nalgebra::DVector::<Real>::zeros(m1);
            let mut saa = 0.0;
            for i in 0..ms.len() {
                let d2 = at[i].dist2(p);
                if d2 <= r2 {
                    let g = 1.0 / (d2 + d2h);
                    saa += w[i] * g * g;
                    u += w[i] * g * &c[i];
                }
            }
            let want = (saa - u.dot(&inv.solve(&u))).max(0.0);
            let got = map.information()[k];
            reached += usize::from(want > 0.0);
            assert!(
                (got - want).abs() <= 1e-9 * saa.max(1e-300),
                "point {k} at {p:?}: {got} against {want} (S_aa {saa})"
            );
        }
        assert!(reached > map.points().len() / 2, "{reached}");
        assert!(
            reached < map.points().len(),
            "the cutoff leaves some points out"
        );
    }

    #[test]
    fn a_settled_map_answers_the_stop_and_the_planner_as_the_full_one() {
        // A lawn-mower over a 20 m square, five times over, with the
        // background field on (so the profiling matters) and a gain floor
        // of 1 nat, so that the need grows with the log of the readings
        // from the start and overtakes settled points.
        let mut cfg = config(20.0);
        cfg.background_variation = 30.0;
        cfg.min_gain = 1.0;
        cfg.grid = 1.0;
        let target = 600.0;
        let mut full = DetectionMap::new(cfg.clone());
        let mut settled = DetectionMap::new(cfg);
        settled.settle_at(target);
        let mut path = Vec::new();
        for pass in 0..5 {
            for line in 0..10 {
                let x = 1.0 + 2.0 * line as Real + 0.1 * pass as Real;
                for j in 0..40 {
                    let t = 0.25 + 0.5 * j as Real;
                    let y = if line % 2 == 0 { t } else { 20.0 - t };
                    path.push(Point::new(x, y));
                }
            }
        }
        let (mut ever_stale, mut refreshed) = (false, false);
        for (i, &p) in path.iter().enumerate() {
            let was: Vec<bool> = settled.stale.clone();
            full.add(p, 500.0 + 2.0 * p.x);
            settled.add(p, 500.0 + 2.0 * p.x);
            ever_stale |= settled.stale.iter().any(|&s| s);
            refreshed |= was.iter().zip(&settled.stale).any(|(&a, &b)| a && !b);
            assert_eq!(
                full.above_and_kept(target, &[]),
                settled.above_and_kept(target, &[]),
                "reading {i}"
            );
            let need = full.required_information(target);
            for k in 0..full.info.len() {
                let (a, b) = (full.info[k], settled.information()[k]);
                // Below the need (where the stop and the planner look) the
                // two agree up to the rounding of a brought-up-to-date point.
                if a < need || b < need {
                    assert!(
                        (a - b).abs() <= 1e-9 * need,
                        "reading {i} point {k}: {a} {b}"
                    );
                    let (ra, rb) = (full.profile_ratio(k), settled.profile_ratio(k));
                    assert!((ra - rb).abs() <= 1e-9, "reading {i} point {k}");
                }
            }
        }
        assert!(ever_stale && refreshed);
        for (a, b) in full.limits().iter().zip(settled.limits()) {
            assert!((a - b).abs() <= 1e-9 * a, "{a} {b}");
        }
        let (sa, sb) = (full.summary(target, &[]), settled.summary(target, &[]));
        assert_eq!(sa.area_fraction_below_target, sb.area_fraction_below_target);
    }

    #[test]
    fn summary_order_statistics_are_those_of_the_sorted_limits() {
        let mut map = DetectionMap::new(config(20.0));
        let n = map.info.len();
        // Information with repeats and unseen points (infinite limits).
        let mut x: u64 = 12345;
        for k in 0..n {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let r = (x >> 33) % 50;
            map.info[k] = if r < 5 { 0.0 } else { (r as Real) * 1e-6 };
        }
        map.readings = 100;
        let found = [Point::new(5.0, 5.0)];
        let s = map.summary(1000.0, &found);
        let limits = map.limits();
        let mut kept: Vec<(Real, usize)> = (0..n)
            .filter(|&k| !map.masked(k, &found))
            .map(|k| (limits[k], k))
            .collect();
        kept.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let at = |q: Real| {
            let i = ((q * kept.len() as Real).ceil() as usize).clamp(1, kept.len()) - 1;
            kept[i].0
        };
        assert!(at(0.95).is_infinite() && s.p95_cps_at_1m.is_none());
        assert_eq!(s.median_cps_at_1m, Some(at(0.5)));
        let last = kept.last().unwrap();
        assert_eq!(
            s.max_at,
            Some([map.centres[last.1].x, map.centres[last.1].y])
        );
        assert!(s.max_cps_at_1m.is_none());
        // With every point seen the maximum is finite and the same.
        for v in map.info.iter_mut() {
            *v = v.max(1e-7);
        }
        let s = map.summary(1000.0, &found);
        let limits = map.limits();
        let mut kept: Vec<(Real, usize)> = (0..n)
            .filter(|&k| !map.masked(k, &found))
            .map(|k| (limits[k], k))
            .collect();
        kept.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let i95 = ((0.95 * kept.len() as Real).ceil() as usize).clamp(1, kept.len()) - 1;
        assert_eq!(s.p95_cps_at_1m, Some(kept[i95].0));
        assert_eq!(s.max_cps_at_1m, Some(kept.last().unwrap().0));
        let last = kept.last().unwrap();
        assert_eq!(
            s.max_at,
            Some([map.centres[last.1].x, map.centres[last.1].y])
        );
    }

    #[test]
    fn normal_quantiles() {
        // Tables: Φ⁻¹(0.95) = 1.644853627, Φ⁻¹(0.99) = 2.326347874,
        // Φ⁻¹(0.001) = −3.090232306 (all three branches of the fit).
        assert!((normal_quantile(0.95) - 1.644_853_626_951_472).abs() < 2e-9);
        assert!((normal_quantile(0.99) - 2.326_347_874_040_841).abs() < 3e-9);
        assert!((normal_quantile(0.5)).abs() < 1e-12);
        assert!((normal_quantile(0.001) + 3.090_232_306_167_813).abs() < 4e-9);
        assert!((normal_quantile(0.999) - 3.090_232_306_167_813).abs() < 4e-9);
        assert_eq!(normal_quantile(0.0), Real::NEG_INFINITY);
        assert_eq!(normal_quantile(1.0), Real::INFINITY);
    }

    #[test]
    fn one_reading_by_hand() {
        // One reading of 500 cps (τ = 0, Δt = 1 s: V = 500) at (5.25, 5.25),
        // the centre of a grid point. At that point a = 1/D² = 4, S =
        // 16/500 = 0.032; G = 12, factor = √24 + 1.6449 = 6.5439; L =
        // 6.5439/√0.032 = 36.581 cps at 1 m.
        let mut m = DetectionMap::new(config(10.0));
        let at = Point::new(5.25, 5.25);
        m.add(at, 500.0);
        let k = m
            .points()
            .iter()
            .position(|p| p.dist(at) < 1e-9)
            .expect("a grid point there");
        assert!((m.information()[k] - 0.032).abs() < 1e-12);
        assert!((m.factor() - 6.543_833_8).abs() < 1e-6, "{}", m.factor());
        let l = m.limits()[k];
        assert!((l - 36.581).abs() < 1e-2, "{l}");
        // 2 m away: a = 1/4.25, S = 1/(4.25² · 500), L = 6.5439·4.25·√500.
        let j = m
            .points()
            .iter()
            .position(|p| p.dist(Point::new(7.25, 5.25)) < 1e-9)
            .unwrap();
        let want = 6.543_833_8 * 4.25 * 500f64.sqrt();
        assert!((m.limits()[j] - want).abs() < 1e-3 * want);
        assert!(m.reading_information(at, 500.0, m.points()[j]) > 0.0);
    }

    #[test]
    fn dead_time_lowers_the_slope() {
        let mut cfg = config(10.0);
        cfg.dead_time = 2e-5;
        let m = DetectionMap::new(cfg);
        let (p, q) = (Point::new(5.25, 5.25), Point::new(5.25, 5.25));
        // At 10 000 cps: τλ = 0.2, slope e^-0.2·0.8 = 0.65498.
        let s = m.reading_information(p, 10_000.0, q);
        let v = reading_variance(10_000.0, 2e-5, 1.0, 0.0);
        let a = (-0.2f64).exp() * 0.8 * 4.0;
        assert!((s - a * a / v).abs() < 1e-15);
    }

    #[test]
    fn information_adds_up_and_limits_fall_as_one_over_root_n() {
        let mut m = DetectionMap::new(config(10.0));
        let at = Point::new(5.25, 5.25);
        m.add(at, 500.0);
        let l1 = m.limits();
        for _ in 0..3 {
            m.add(at, 500.0);
        }
        let l4 = m.limits();
        for (a, b) in l1.iter().zip(&l4) {
            assert!((a / b - 2.0).abs() < 1e-9);
        }
        assert_eq!(m.measurements(), 4);
    }

    #[test]
    fn summary_masks_found_sources_and_counts_the_area() {
        let mut m = DetectionMap::new(config(10.0));
        assert_eq!(m.points().len(), 400);
        // Nothing measured: no bound anywhere.
        let s = m.summary(1000.0, &[]);
        assert_eq!(s.max_cps_at_1m, None);
        assert_eq!(s.area_fraction_below_target, 0.0);
        // A line of readings across the middle.
        for k in 0..20 {
            m.add(Point::new(0.25 + 0.5 * k as Real, 5.25), 500.0);
        }
        let s = m.summary(1000.0, &[]);
        let max = s.max_cps_at_1m.expect("every point seen");
        assert!(max > 1000.0, "{max}: the corners are 5 m from the line");
        assert!(s.area_fraction_below_target > 0.3 && s.area_fraction_below_target < 1.0);
        assert!(s.p95_cps_at_1m.unwrap() <= max);
        assert!(s.median_cps_at_1m.unwrap() <= s.p95_cps_at_1m.unwrap());
        assert!((s.free_area_m2 - 100.0).abs() < 1e-9);
        assert_eq!(s.masked_area_m2, 0.0);
        // A found source at the worst point masks a disc of radius 1 m.
        let at = s.max_at.unwrap();
        let s2 = m.summary(1000.0, &[Point::new(at[0], at[1])]);
        assert!(s2.masked_area_m2 > 0.5 && s2.masked_area_m2 < std::f64::consts::PI + 1.0);
        assert!(s2.max_cps_at_1m.unwrap() <= max);
        let above = m.points_above(1000.0, &[]);
        let frac = 1.0 - above as Real / 400.0;
        assert!((frac - s.area_fraction_below_target).abs() < 1e-12);
    }

    #[test]
    fn adding_all_at_once_is_adding_one_at_a_time() {
        // A background field on (the default's σ_f), readings along a wave
        // with rates that vary, some invalid; then more after a first batch.
        let s = radloc_core::scenario::Scenario::load(None, &[]).unwrap();
        let cfg = DetectionConfig::from_scenario(&s);
        assert!(cfg.background_variation > 0.0);
        let at: Vec<Point> = (0..200)
            .map(|k| {
                let t = k as Real;
                Point::new(1.0 + 0.09 * t, 10.0 + 6.0 * (0.05 * t).sin())
            })
            .chain([Point::new(Real::NAN, 1.0)])
            .collect();
        let mut rates: Vec<Real> = at.iter().map(|p| 500.0 + 40.0 * p.x).collect();
        rates[7] = Real::NAN;
        let (mut one, mut all) = (DetectionMap::new(cfg.clone()), DetectionMap::new(cfg));
        for (&p, &r) in at.iter().zip(&rates) {
            one.add(p, r);
        }
        all.add_all(&at[..120], &rates[..120]);
        all.add_all(&at[120..], &rates[120..]);
        assert_eq!(one.measurements(), all.measurements());
        assert_eq!(all.measurements(), 199);
        let (a, b) = (one.information(), all.information());
        let mut seen = 0;
        for (x, y) in a.iter().zip(b) {
            assert!(
                (x - y).abs() <= 1e-9 * x.abs().max(1e-12),
                "{x} against {y}"
            );
            seen += usize::from(*x > 0.0);
        }
        assert!(seen > a.len() / 2, "{seen} of {}", a.len());
        for k in 0..a.len() {
            assert!((one.profile_ratio(k) - all.profile_ratio(k)).abs() < 1e-9);
        }
    }

    #[test]
    fn bad_readings_add_nothing_and_no_nan() {
        let mut m = DetectionMap::new(config(10.0));
        m.add(Point::new(Real::NAN, 1.0), 500.0);
        m.add(Point::new(1.0, 1.0), Real::NAN);
        m.add(Point::new(1.0, 1.0), -5.0);
        m.add(Point::new(1e9, 1e9), 500.0);
        assert!(m.information().iter().all(|s| s.is_finite() && *s >= 0.0));
        let s = m.summary(1000.0, &[]);
        let json = serde_json::to_string(&s).unwrap();
        assert!(!json.contains("NaN") && !json.contains("inf"), "{json}");
    }
}
