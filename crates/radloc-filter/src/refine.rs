//! The final refinement (beyond the paper): a batch maximum-likelihood fit
//! of sources and background over every measurement of a survey, started
//! from the particle filter's hypotheses, with the number of sources decided
//! by the data and uncertainties from the curvature of the likelihood.
//!
//! The particle filter of the paper weighs each reading once, with a
//! tempered kernel (κ = 225), and forgets what its resampling throws away.
//! At the end of a survey every measurement is still at hand, so the
//! estimate a survey team gets can be the one the whole record supports:
//!
//! * **Likelihood.** Each reading ν_i (cps over Δt) is normal about the
//!   detected rate μ_i = λ_i e^(−τλ_i) with the paralyzable counter's
//!   variance over Δt plus a white over-dispersion σ_w² estimated from the
//!   data ([`white_noise_variance`]): V_i = Var[N | λ_i] / Δt² + σ_w².
//! * **Background.** λ_i = b₀ + f(x_i) + Σ_j I_j / (d_ij² + D²). The site's
//!   smooth background variation f is a Gaussian field of standard deviation
//!   σ_f and correlation length ℓ, represented by Gaussian bumps of width
//!   ℓ/√2 on a grid with independent N(0, σ_β²) weights (a low-rank Gaussian
//!   process; σ_β² = σ_f² h² / (π w²) for grid spacing h and width w). With
//!   it a hill of the terrain is not mistaken for a source.
//! * **Fit.** Levenberg-Marquardt on the penalised negative log-likelihood
//!   with the variances held at the current iterate (iteratively reweighted
//!   least squares), source intensities as logarithms (positive), positions
//!   kept inside the outer boundary.
//! * **Model selection.** From the filter's hypotheses, sources are removed
//!   while the weakest one's removal costs less than the threshold, and
//!   added at the best position of a scan of the site (the score test of
//!   one more source, the background profiled out) while the refit gains
//!   more than it; a source misfit about it is tried as two. The threshold is the Bayesian information
//!   criterion's 3/2 ln n nats per source (three parameters), n the number
//!   of readings, floored at `min_gain` nats to keep the false alarms of a
//!   scan over the whole site rare.
//! * **Uncertainty.** The inverse Gauss-Newton Hessian at the optimum gives
//!   the standard deviations of every position, intensity and b₀.
//!
//! References: Schwarz, "Estimating the dimension of a model", Ann. Stat. 6
//! (1978); Rasmussen & Williams, *Gaussian Processes for Machine Learning*
//! (2006), §2; Nocedal & Wright, *Numerical Optimization* (2006), §10.3;
//! Knoll, *Radiation Detection and Measurement* (2010), §4.VII.

use crate::bordered::{Bordered, BorderedFactor};
use nalgebra::{DMatrix, DVector};
use radloc_core::Region;
use radloc_core::math::{Point, Real};
use radloc_core::measurement::Measurement;
use radloc_core::physics::{LN_2PI, Source, paralyzable_count_variance};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_1_SQRT_2;

/// Largest number of background bumps; a larger site gets a coarser grid.
pub const MAX_BASIS: usize = 800;

/// Positions of the site scan the forward step refits from: its strongest
/// local maxima, at least [`SCAN_SEPARATION`] m apart.
pub const SCAN_CANDIDATES: usize = 8;

/// See [`SCAN_CANDIDATES`] (m).
pub const SCAN_SEPARATION: Real = 2.0;

/// Sources of a refined model closer than this (m) are one source
/// (`Problem::merge_coincident`).
pub const COINCIDENT: Real = 0.01;

/// A source's removal is also refitted from the model whose nearest other
/// source within this distance (m) takes its intensity
/// (`Problem::removal_starts`): next to a strong source the paralysed
/// counter makes the likelihood of one source's intensity and position
/// far from convex, and the refit from the model without it alone can stop
/// in a poorer minimum, overstating what the removal costs.
pub const TRANSFER_RADIUS: Real = 1.0;

/// Points of the coarse grid on which the scan's profiled information is
/// computed (at most about; the spacing is at least 1 m).
const PROFILE_POINTS: usize = 1500;

/// Readings farther than this (m) from a point are left out of its
/// profiled information (at 15 m a reading's g² is 2·10⁻⁵ of its value at
/// 1 m).
const PROFILE_CUTOFF: Real = 15.0;

/// Most readings the profiled share is summed over; a longer record is
/// sampled evenly ([`Problem::profile_grid`]).
const PROFILE_READINGS: usize = 20_000;

/// Least share of a point's information the profiling may leave: rounding
/// in S − uᵀH⁻¹u must not make a point's score unbounded.
const PROFILE_FLOOR: Real = 1e-3;

/// [`Problem::profile_grid`]'s ratios, row-major over a grid from `lo`.
struct ProfileGrid {
    lo: Point,
    step: Real,
    nx: usize,
    ny: usize,
    ratio: Vec<Real>,
}

impl ProfileGrid {
    /// The ratio at the grid point nearest `p`.
    fn at(&self, p: Point) -> Real {
        let cell = |t: Real, n: usize| ((t / self.step).round().max(0.0) as usize).min(n - 1);
        let i = cell(p.x - self.lo.x, self.nx);
        let j = cell(p.y - self.lo.y, self.ny);
        self.ratio[j * self.nx + i]
    }
}

/// The split step looks at the readings within this distance (m) of a
/// source for a misfit.
const SPLIT_RADIUS: Real = 3.0;

/// Half the distances (m) between the two sources a split tries.
const SPLIT_OFFSETS: [Real; 2] = [0.75, 1.5];

/// Nats by which a later split candidate must beat the best one so far to
/// replace it (all hold the same number of parameters). Most candidates
/// end in the best one's basin, at its objective: with the margin they
/// are given up as hopeless instead of fitted to convergence.
const SPLIT_MARGIN: Real = 3.0;

/// Bumps are cut off beyond this many widths (e^(−4.5) ≈ 1 %).
const BASIS_CUTOFF: Real = 3.0;

/// What the refinement needs to know.
#[derive(Debug, Clone)]
pub struct RefineConfig {
    /// Detector height D (m).
    pub height: Real,
    /// Dead time τ (s).
    pub dead_time: Real,
    /// Sample period Δt (s).
    pub sample_period: Real,
    /// σ_f (cps): standard deviation of the smooth background variation;
    /// 0 for a constant background.
    pub background_variation: Real,
    /// ℓ (m): its correlation length.
    pub background_length: Real,
    /// Most sources a model may hold.
    pub max_sources: usize,
    /// Floor of the gain (nats) a source must bring to be kept.
    pub min_gain: Real,
    /// A hypothesis is valid when both position variances are below this (m²).
    pub valid_variance: Real,
    pub region: Region,
}

impl RefineConfig {
    /// The refinement's settings for a scenario (detector, region and the
    /// `filter.background_*`, `filter.refine_min_gain`, `filter.max_sources`
    /// and `filter.valid_variance` keys).
    pub fn from_scenario(s: &radloc_core::scenario::Scenario) -> Self {
        Self {
            height: s.detector.height,
            dead_time: s.detector.dead_time,
            sample_period: s.detector.sample_period,
            background_variation: s.filter.background_variation,
            background_length: s.filter.background_length,
            max_sources: s.filter.max_sources,
            min_gain: s.filter.refine_min_gain,
            valid_variance: s.filter.valid_variance,
            region: s.region.clone(),
        }
    }
}

/// One refined source.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RefinedSource {
    pub x: Real,
    pub y: Real,
    /// Count rate at 1 m (cps).
    pub intensity: Real,
    /// Standard deviations (m, m, cps).
    pub sd_x: Real,
    pub sd_y: Real,
    pub sd_intensity: Real,
    /// How much worse (nats) the best model without this source fits.
    pub gain: Real,
    /// Both position variances below the validity threshold.
    pub valid: bool,
}

/// The refined estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Refined {
    pub sources: Vec<RefinedSource>,
    /// Mean background b₀ (cps) and its standard deviation.
    pub background: Real,
    pub background_sd: Real,
    /// Log-likelihood of the readings at the optimum (nats).
    pub log_likelihood: Real,
    /// The same with the background field's prior: the objective the fit
    /// maximises (nats).
    pub penalized_log_likelihood: Real,
    /// The white over-dispersion σ_w (cps) estimated from the data.
    pub white_noise_sd: Real,
    /// The gain (nats) a source had to bring.
    pub threshold: Real,
    /// Readings used.
    pub measurements: usize,
    /// Background bumps in the model.
    pub basis_functions: usize,
}

impl Refined {
    pub fn valid_sources(&self) -> impl Iterator<Item = &RefinedSource> {
        self.sources.iter().filter(|s| s.valid)
    }

    /// The valid sources as plain [`Source`]s.
    pub fn valid_as_sources(&self) -> Vec<Source> {
        self.valid_sources()
            .map(|s| Source {
                x: s.x,
                y: s.y,
                intensity: s.intensity,
            })
            .collect()
    }
}

/// Variance (cps²) of a reading over `dt` for true rate `rate`: the
/// paralyzable counter's count variance over Δt², plus `white_var`.
pub fn reading_variance(rate: Real, tau: Real, dt: Real, white_var: Real) -> Real {
    (paralyzable_count_variance(rate.max(0.0), tau, dt) / (dt * dt) + white_var).max(1e-6)
}

/// The white over-dispersion σ_w² (cps²) of a series of readings: the
/// variance of successive differences (robustly, from their median absolute
/// deviation: sources and background hills change slowly along the path),
/// halved, less the counting variance of the median reading; never below 0.
pub fn white_noise_variance(ms: &[Measurement], tau: Real, dt: Real) -> Real {
    white_noise_variance_by(ms.len(), |i| ms[i].cps, tau, dt)
}

/// [`white_noise_variance`] of the readings' rates `cps` (cps), in order.
pub fn white_noise_variance_of(cps: &[Real], tau: Real, dt: Real) -> Real {
    white_noise_variance_by(cps.len(), |i| cps[i], tau, dt)
}

/// [`white_noise_variance`] of the `n` rates `cps(0..n)`, in order
/// (its medians by [`Medians`]: one buffer of n values, none over more
/// than [`STREAM_MIN`] readings).
fn white_noise_variance_by(n: usize, cps: impl Fn(usize) -> Real, tau: Real, dt: Real) -> Real {
    if n < 8 {
        return 0.0;
    }
    let mut medians = Medians::new(n, n > STREAM_MIN);
    let d = |i: usize| cps(i + 1) - cps(i);
    let med_d = medians.of(n - 1, d);
    let mad = medians.of(n - 1, |i| (d(i) - med_d).abs()) * MAD_TO_SD;
    let noise = 0.5 * mad * mad;
    let med_z = medians.of(n, &cps);
    let counting = reading_variance(med_z, tau, dt, 0.0);
    (noise - counting).max(0.0)
}

/// The standard deviation of a normal distribution per unit of its
/// median absolute deviation.
const MAD_TO_SD: Real = 1.482_602_218_505_602;

/// The medians of series made on demand, one after another: by
/// selection on one reused buffer, or (`stream`: a long record) by
/// passes over the values ([`median_by`]), holding none of them. The
/// same numbers either way.
struct Medians {
    buf: Option<Vec<Real>>,
}

impl Medians {
    fn new(n: usize, stream: bool) -> Self {
        Self {
            buf: (!stream).then(|| Vec::with_capacity(n)),
        }
    }

    /// The median of `f(0..m)`.
    fn of(&mut self, m: usize, f: impl Fn(usize) -> Real) -> Real {
        match &mut self.buf {
            None => median_by(m, f),
            Some(buf) => {
                buf.clear();
                buf.extend((0..m).map(f));
                median(buf)
            }
        }
    }
}

/// The median of `v` (reordered), by selection: the middle element of the
/// sorted order (total order), or the mean of the middle two.
fn median(v: &mut [Real]) -> Real {
    if v.is_empty() {
        return 0.0;
    }
    let n = v.len();
    let (lower, &mut mid, _) = v.select_nth_unstable_by(n / 2, Real::total_cmp);
    if n % 2 == 1 {
        mid
    } else {
        let below = lower.iter().copied().max_by(Real::total_cmp).unwrap_or(mid);
        0.5 * (below + mid)
    }
}

/// The key of `x` whose unsigned order is [`Real::total_cmp`]'s.
fn order_key(x: Real) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 1 { !b } else { b | 1 << 63 }
}

/// [`median`] of the `n` values `f(0..n)` without holding them: the
/// middle one by four counting passes over them, 16 bits of its
/// [`order_key`] a pass, and for an even `n` the one below it by one
/// more. Each value is computed once a pass; the memory is one table of
/// 2^16 counts. The same value as [`median`] of the values, bit for bit.
fn median_by(n: usize, f: impl Fn(usize) -> Real) -> Real {
    if n == 0 {
        return 0.0;
    }
    // The rank-k key, 16 bits at a time from the top: among the keys
    // that share the bits found so far, the bucket of the next 16 that
    // holds rank k.
    let mut k = n / 2;
    let (mut prefix, mut counts) = (0u64, vec![0usize; 1 << 16]);
    for level in 0..4u32 {
        let shift = 48 - 16 * level;
        let high = |key: u64| if level == 0 { 0 } else { key >> (shift + 16) };
        counts.fill(0);
        for i in 0..n {
            let key = order_key(f(i));
            if high(key) == prefix {
                counts[((key >> shift) & 0xffff) as usize] += 1;
            }
        }
        let mut bucket = 0;
        while k >= counts[bucket] {
            k -= counts[bucket];
            bucket += 1;
        }
        prefix = (prefix << 16) | bucket as u64;
    }
    let mid = from_order_key(prefix);
    if n % 2 == 1 {
        return mid;
    }
    // Rank n/2 − 1: the largest value below the middle one when n/2 are
    // below it, else (values equal to it fill the rank) the middle one.
    let (mut below, mut largest) = (0, None::<Real>);
    for i in 0..n {
        let x = f(i);
        if order_key(x) < prefix {
            below += 1;
            if largest.is_none_or(|l| x.total_cmp(&l).is_gt()) {
                largest = Some(x);
            }
        }
    }
    let lower = match largest {
        Some(l) if below == n / 2 => l,
        _ => mid,
    };
    0.5 * (lower + mid)
}

/// The value whose [`order_key`] is `key`.
fn from_order_key(key: u64) -> Real {
    Real::from_bits(if key >> 63 == 1 {
        key & !(1 << 63)
    } else {
        !key
    })
}

/// Widest window of bumps a reading sees, per axis (at most 9: the
/// cutoff spans six widths and the grid spacing is at least one width).
const WINDOW_MAX: usize = 12;

/// The background bumps: their grid, width and prior standard deviation,
/// and for every reading the window of bumps it sees. A bump's value
/// e^(−d²/(2w²)) is the product of an x and a y factor, and along an axis
/// of the grid the factors follow g_(t+1) = g_t · a · b^(2t+1) with
/// b = e^(−h²/(2w²)), so four numbers per reading give all of them; the
/// values themselves (some thirty per reading) are stored only while
/// they fit in [`BUMP_CACHE`].
struct Basis {
    width: Real,
    prior_sd: Real,
    len: usize,
    nx: usize,
    ny: usize,
    /// Bump (i, j) is number j·nx + i when x is the inner (shorter) axis,
    /// i·ny + j otherwise: the bumps' block of the normal matrix is banded
    /// with a half-bandwidth of about the window's extent times the
    /// shorter axis.
    x_inner: bool,
    lo: Point,
    h: Real,
    reach2: Real,
    /// b^(2t+1) for t = 0, 1, …
    steps: [Real; WINDOW_MAX],
    /// The cutoff (m) and 1/(2w²).
    reach: Real,
    inv2w2: Real,
    /// Every reading's (bump, value) pairs, when they take at most
    /// [`BUMP_CACHE`] entries in all: read at every iteration of every
    /// fit, they are worth storing for a survey; a long recording
    /// computes them afresh each time from the reading's position (the
    /// same values: [`Basis::window`], then the products).
    cache: Option<BumpCache>,
    /// The largest difference of two bump indices a reading sees: the
    /// half-bandwidth of the bumps' block of the normal matrix.
    bandwidth: usize,
}

/// Most (bump, value) pairs [`Basis`] stores (12 bytes each).
const BUMP_CACHE: usize = 1 << 20;

/// Every reading's (bump, value) pairs: reading r's are at
/// `start[r]..start[r + 1]`.
struct BumpCache {
    start: Vec<u32>,
    bump: Vec<u32>,
    value: Vec<Real>,
}

/// The bumps (i, j) a reading may see: i0 ≤ i < i0 + ni, j0 ≤ j < j0 + nj
/// (those within the cutoff); the x factor of bump i0 + t is
/// gx·ax^t·b^(t²), the y factor likewise.
#[derive(Debug, Clone, Copy)]
struct Window {
    i0: u32,
    j0: u32,
    ni: u8,
    nj: u8,
    gx: Real,
    ax: Real,
    gy: Real,
    ay: Real,
}

impl Basis {
    fn new(cfg: &RefineConfig, ms: &[Measurement]) -> Self {
        let empty = Basis {
            width: 0.0,
            prior_sd: 0.0,
            len: 0,
            nx: 0,
            ny: 0,
            x_inner: true,
            lo: Point::new(0.0, 0.0),
            h: 1.0,
            reach2: 0.0,
            steps: [0.0; WINDOW_MAX],
            reach: 0.0,
            inv2w2: 0.0,
            cache: None,
            bandwidth: 0,
        };
        if !(cfg.background_variation > 0.0 && cfg.background_length > 0.0) {
            return empty;
        }
        let w = cfg.background_length / std::f64::consts::SQRT_2;
        let (min, max) = cfg.region.bbox();
        let (lo, hi) = (min - Point::new(w, w), max + Point::new(w, w));
        let mut h = w;
        let dims = |h: Real| {
            (
                ((hi.x - lo.x) / h).ceil() as usize + 1,
                ((hi.y - lo.y) / h).ceil() as usize + 1,
            )
        };
        while {
            let (nx, ny) = dims(h);
            nx * ny > MAX_BASIS
        } {
            h *= 1.1;
        }
        let (nx, ny) = dims(h);
        let prior_sd = cfg.background_variation * h / (std::f64::consts::PI.sqrt() * w);
        let reach = BASIS_CUTOFF * w;
        let inv2w2 = 0.5 / (w * w);
        let mut steps = [0.0; WINDOW_MAX];
        for (t, s) in steps.iter_mut().enumerate() {
            *s = (-inv2w2 * h * h * (2 * t + 1) as Real).exp();
        }
        let mut basis = Basis {
            width: w,
            prior_sd,
            len: nx * ny,
            nx,
            ny,
            x_inner: nx <= ny,
            lo,
            h,
            reach2: reach * reach,
            steps,
            reach,
            inv2w2,
            cache: None,
            bandwidth: 0,
        };
        basis.bandwidth = ms
            .iter()
            .map(|m| basis.window(m.position()))
            .filter(|w| w.ni > 0 && w.nj > 0)
            .map(|w| {
                let (ni, nj) = (w.ni as usize - 1, w.nj as usize - 1);
                if basis.x_inner {
                    nj * nx + ni
                } else {
                    ni * ny + nj
                }
            })
            .max()
            .unwrap_or(0);
        let entries: usize = ms
            .iter()
            .map(|m| {
                let w = basis.window(m.position());
                w.ni as usize * w.nj as usize
            })
            .sum();
        if entries <= BUMP_CACHE {
            let mut c = BumpCache {
                start: Vec::with_capacity(ms.len() + 1),
                bump: Vec::with_capacity(entries),
                value: Vec::with_capacity(entries),
            };
            c.start.push(0);
            for (r, z) in ms.iter().enumerate() {
                basis.for_each(r, z.position(), |k, v| {
                    c.bump.push(k as u32);
                    c.value.push(v);
                });
                c.start.push(c.bump.len() as u32);
            }
            basis.cache = Some(c);
        }
        basis
    }

    /// The bumps a reading at `p` may see, and its factors.
    fn window(&self, p: Point) -> Window {
        let (h, reach, inv2w2) = (self.h, self.reach, self.inv2w2);
        // One axis: the first index, the count, and the factors g, a.
        let axis = |p: Real, lo: Real, n: usize| -> (usize, usize, Real, Real) {
            let i0 = (((p - reach - lo) / h).floor().max(0.0)) as usize;
            let i1 = ((((p + reach - lo) / h).ceil()) as usize).min(n - 1);
            let count = if i1 >= i0 { i1 - i0 + 1 } else { 0 };
            assert!(
                count <= WINDOW_MAX,
                "a bump window of {count} > {WINDOW_MAX}"
            );
            let d0 = p - (lo + i0 as Real * h);
            (
                (i0),
                count,
                (-d0 * d0 * inv2w2).exp(),
                (2.0 * inv2w2 * h * d0).exp(),
            )
        };
        let (i0, ni, gx, ax) = axis(p.x, self.lo.x, self.nx);
        let (j0, nj, gy, ay) = axis(p.y, self.lo.y, self.ny);
        if ni == 0 || nj == 0 {
            return Window {
                i0: 0,
                j0: 0,
                ni: 0,
                nj: 0,
                gx: 0.0,
                ax: 0.0,
                gy: 0.0,
                ay: 0.0,
            };
        }
        Window {
            i0: i0 as u32,
            j0: j0 as u32,
            ni: ni as u8,
            nj: nj as u8,
            gx,
            ax,
            gy,
            ay,
        }
    }

    /// Calls `f(bump, value)` for every bump within the cutoff of reading
    /// `r` (at `p`), in increasing bump order.
    #[inline]
    fn for_each(&self, r: usize, p: Point, mut f: impl FnMut(usize, Real)) {
        if self.len == 0 {
            return;
        }
        if let Some(c) = &self.cache {
            let (a, b) = (c.start[r] as usize, c.start[r + 1] as usize);
            for (&k, &v) in c.bump[a..b].iter().zip(&c.value[a..b]) {
                f(k as usize, v);
            }
            return;
        }
        let w = self.window(p);
        let (ni, nj) = (w.ni as usize, w.nj as usize);
        let mut fx = [0.0; WINDOW_MAX];
        let mut fy = [0.0; WINDOW_MAX];
        let mut g = w.gx;
        for t in 0..ni {
            fx[t] = g;
            g *= w.ax * self.steps[t];
        }
        let mut g = w.gy;
        for u in 0..nj {
            fy[u] = g;
            g *= w.ay * self.steps[u];
        }
        let (i0, j0) = (w.i0 as usize, w.j0 as usize);
        let mut dx2 = [0.0; WINDOW_MAX];
        for (t, d) in dx2.iter_mut().enumerate().take(ni) {
            let dx = p.x - (self.lo.x + (i0 + t) as Real * self.h);
            *d = dx * dx;
        }
        let mut dy2 = [0.0; WINDOW_MAX];
        for (u, d) in dy2.iter_mut().enumerate().take(nj) {
            let dy = p.y - (self.lo.y + (j0 + u) as Real * self.h);
            *d = dy * dy;
        }
        if self.x_inner {
            for u in 0..nj {
                let row = (j0 + u) * self.nx + i0;
                for t in 0..ni {
                    if dx2[t] + dy2[u] <= self.reach2 {
                        f(row + t, fx[t] * fy[u]);
                    }
                }
            }
        } else {
            for t in 0..ni {
                let col = (i0 + t) * self.ny + j0;
                for u in 0..nj {
                    if dx2[t] + dy2[u] <= self.reach2 {
                        f(col + u, fx[t] * fy[u]);
                    }
                }
            }
        }
    }

    /// The number of bump (i, j) (i along x).
    #[cfg(test)]
    fn index(&self, i: usize, j: usize) -> usize {
        if self.x_inner {
            j * self.nx + i
        } else {
            i * self.ny + j
        }
    }
}

/// The model's parameters: θ = [b₀, β₁..β_m, (x, y, ln I) per source].
#[derive(Debug, Clone)]
struct Params {
    theta: Vec<Real>,
    m: usize,
}

impl Params {
    fn sources(&self) -> usize {
        (self.theta.len() - 1 - self.m) / 3
    }
    fn source(&self, j: usize) -> (Real, Real, Real) {
        let k = 1 + self.m + 3 * j;
        (self.theta[k], self.theta[k + 1], self.theta[k + 2].exp())
    }
    fn push_source(&mut self, s: Source) {
        self.theta
            .extend_from_slice(&[s.x, s.y, s.intensity.max(1.0).ln()]);
    }
    /// The first source fainter than 1 cps at 1 m.
    fn faint(&self) -> Option<usize> {
        self.faint_from(0)
    }
    /// The first source from the `first`-th on fainter than 1 cps at 1 m.
    fn faint_from(&self, first: usize) -> Option<usize> {
        (first..self.sources()).find(|&j| self.theta[1 + self.m + 3 * j + 2] < 0.0)
    }
    fn without(&self, j: usize) -> Params {
        let mut p = self.clone();
        let k = 1 + self.m + 3 * j;
        p.theta.drain(k..k + 3);
        p
    }
    /// [`Params::without`] source `j`, its intensity added to the nearest
    /// other source when one lies within `radius` (m); None otherwise.
    fn handed_over(&self, j: usize, radius: Real) -> Option<Params> {
        let (x, y, q) = self.source(j);
        let at = Point::new(x, y);
        let (k, _) = (0..self.sources())
            .filter(|&k| k != j)
            .map(|k| {
                let (xk, yk, _) = self.source(k);
                (k, at.dist(Point::new(xk, yk)))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
            .filter(|&(_, d)| d <= radius)?;
        let mut p = self.without(j);
        let k = if k > j { k - 1 } else { k };
        let i = 1 + p.m + 3 * k + 2;
        p.theta[i] = (p.theta[i].exp() + q).ln();
        Some(p)
    }
}

/// The fitting problem over one survey.
pub struct Problem<'a> {
    cfg: &'a RefineConfig,
    ms: &'a [Measurement],
    basis: Basis,
    white_var: Real,
    /// [`PROFILE_READINGS`] (a test may lower it).
    profile_readings: usize,
    /// Over more readings than this, evaluations keep no columns
    /// ([`STREAM_MIN`]; a test may lower it).
    stream_min: usize,
    /// Readings the scan whitens at a time ([`SCAN_BLOCK`]; a test may
    /// lower it, to a multiple of 4).
    scan_block: usize,
}

/// The result of [`Problem::fit_from`].
#[derive(Debug, Clone, PartialEq)]
pub struct LocalFit {
    pub log_likelihood: Real,
    pub penalized_log_likelihood: Real,
    pub background: Real,
    pub sources: Vec<Source>,
}

/// Every reading's rates at one parameter vector: the true rate λ, the
/// detected rate μ and dμ/dλ, with the sources (x, y, I) whose
/// derivatives are taken (`src`). Over more than [`Problem::stream_min`]
/// readings (a long recording) the columns are not kept: `at` holds the
/// parameters, and each reading's rates are made again where they are
/// needed ([`Problem::rates_at`]), the same numbers.
#[derive(Debug, Default)]
struct Evaluation {
    src: Vec<(Real, Real, Real)>,
    lam: Vec<Real>,
    mu: Vec<Real>,
    dmu: Vec<Real>,
    /// The evaluation without columns: θ and all its sources.
    at: Option<(Vec<Real>, Vec<SourceTerm>)>,
}

/// A source's (x, y, I) as the rates take it.
type SourceTerm = (Real, Real, Real);

/// A source's geometric factor at a reading, 1/(d² + D²) with
/// `d2h` = D²: the one expression both the rates and their derivatives
/// use (the derivatives recompute it rather than keep it a reading).
#[inline]
fn geometric(z: &Measurement, x: Real, y: Real, d2h: Real) -> Real {
    1.0 / ((z.x - x).powi(2) + (z.y - y).powi(2) + d2h)
}

impl Evaluation {
    /// The evaluation of the background alone (b₀ and the bumps) with the
    /// sources' rates kept in μ and dμ/dλ: what
    /// [`Problem::profile_grid`] takes. The true rates are dropped (they
    /// are not needed there).
    fn into_field(self) -> Self {
        Self {
            src: Vec::new(),
            lam: Vec::new(),
            mu: self.mu,
            dmu: self.dmu,
            at: self.at,
        }
    }
}

/// A fitted model.
#[derive(Debug, Clone)]
struct Fit {
    params: Params,
    /// Penalised negative log-likelihood (nats).
    objective: Real,
    /// Negative log-likelihood of the readings alone.
    nll: Real,
}

/// When [`Problem::run`] gives a fit up: once it clearly cannot end below
/// `target` ([`Problem::fit_unless_hopeless`]), judged at its first
/// `within` iterations; with `faint` = Some(j), also once one of the
/// sources from the j-th on (a candidate's new ones) fades below 1 cps at
/// 1 m.
#[derive(Debug, Clone, Copy)]
struct GiveUp {
    target: Real,
    faint: Option<usize>,
    within: usize,
}

/// The iterations of a removal's refit at which the hopeless test runs:
/// a refit that is not clearly hopeless by then is finished without it
/// (the test's undamped factorisation would cost more than it saves).
const REMOVAL_TESTED: usize = 8;

/// The normal equations of a refinement over more readings than this are
/// summed in chunks of this many, in parallel (a long recording; a
/// survey's refinements hold fewer and sum in one chunk).
const NE_CHUNK: usize = 8192;
/// Readings a trial's objective evaluates at a time
/// ([`Problem::trial_objective`]), and in parallel chunks of.
const TRIAL_BLOCK: usize = 8 * NE_CHUNK;
const TRIAL_CHUNK: usize = 2048;
/// Over more readings than this an evaluation keeps no columns (see
/// [`Evaluation`]): a long recording's fits hold nothing a reading beyond
/// the readings themselves, at the price of evaluating each reading again
/// where it is used. A multiple of 4 (the scan's lanes).
const STREAM_MIN: usize = TRIAL_BLOCK;

/// A Levenberg-Marquardt fit in progress ([`Problem::run`]).
struct Lm {
    p: Params,
    /// The damping.
    lm: Real,
    /// The evaluation at `p` (a trial is scored without one:
    /// [`Problem::trial_objective`]).
    ev: Evaluation,
    /// The readings' variances at `p`, and the weighted objective.
    v: Vec<Real>,
    s: Real,
    /// Successive iterations the hopeless test has failed.
    hopeless: usize,
    iterations: usize,
    /// The iteration the fit was given up at, when it was: its normal
    /// equations and the first trial's step if the test made it.
    pending: Option<Pending>,
    /// Given up and put aside: `ev` and `v` are emptied (a survey's fit
    /// of 65 536 readings holds some 2 MB in them; a longer record's
    /// hold no columns anyway) and made again from `p` when the fit
    /// resumes: the same numbers, as they are a function of `p` alone.
    shelved: bool,
}

impl Lm {
    /// The fit given up, its per-reading buffers freed.
    fn shelve(mut self: Box<Self>) -> Box<Self> {
        self.ev = Evaluation::default();
        self.v = Vec::new();
        self.shelved = true;
        self
    }
}

struct Pending {
    h: Bordered,
    g: DVector<Real>,
    /// The first trial's step, when the hopeless test made it.
    first: Option<Option<DVector<Real>>>,
}

const LN_I_MAX: Real = 18.42; // ln 1e8 cps at 1 m

/// A fit has converged once a step gains, or is predicted to gain, less
/// than this share of the objective or of [`CONVERGED_SCALE`] nats,
/// whichever is larger (at least 10⁻⁶ nats: far below any decision's
/// margin, and a small survey does not chase rounding).
const CONVERGED: Real = 1e-10;
const CONVERGED_SCALE: Real = 1e4;

/// Damping (Levenberg-Marquardt's λ) up to which a candidate's
/// hopelessness is judged by the first trial's own step.
const LIGHT_DAMPING: Real = 1e-3;

impl<'a> Problem<'a> {
    /// The problem over `ms`, its white noise estimated from the readings.
    pub fn new(cfg: &'a RefineConfig, ms: &'a [Measurement]) -> Self {
        let white_var = white_noise_variance(ms, cfg.dead_time, cfg.sample_period);
        Self::with_white_variance(cfg, ms, white_var)
    }

    /// The problem over `ms` with a given white variance σ_w² (cps²).
    pub fn with_white_variance(
        cfg: &'a RefineConfig,
        ms: &'a [Measurement],
        white_var: Real,
    ) -> Self {
        Self {
            basis: Basis::new(cfg, ms),
            cfg,
            ms,
            white_var,
            profile_readings: PROFILE_READINGS,
            stream_min: STREAM_MIN,
            scan_block: SCAN_BLOCK,
        }
    }

    /// True rate, detected rate and its derivative by the true rate of
    /// reading `i` under `theta` with sources `src` (x, y, I).
    fn eval(&self, theta: &[Real], src: &[(Real, Real, Real)], i: usize) -> (Real, Real, Real) {
        let z = &self.ms[i];
        let d2h = self.cfg.height * self.cfg.height;
        let mut lam = theta[0];
        self.basis
            .for_each(i, z.position(), |k, v| lam += theta[1 + k] * v);
        for &(x, y, l) in src {
            lam += l * geometric(z, x, y, d2h);
        }
        let lam = lam.max(0.0);
        let tau = self.cfg.dead_time;
        let e = (-tau * lam).exp();
        (lam, lam * e, e * (1.0 - tau * lam))
    }

    /// Every reading's rates at `p`, into `ev` (its buffers reused).
    fn evaluate(&self, p: &Params, ev: &mut Evaluation) {
        self.evaluate_by(p, ev, NE_CHUNK);
    }

    /// [`Problem::evaluate`], by chunks of `chunk` readings in parallel
    /// when there are more.
    fn evaluate_by(&self, p: &Params, ev: &mut Evaluation, chunk: usize) {
        ev.src.clear();
        ev.src.extend((0..p.sources()).map(|j| p.source(j)));
        ev.lam.clear();
        ev.mu.clear();
        ev.dmu.clear();
        ev.at = None;
        let n = self.ms.len();
        if n > self.stream_min {
            ev.lam.shrink_to_fit();
            ev.mu.shrink_to_fit();
            ev.dmu.shrink_to_fit();
            ev.at = Some((p.theta.clone(), ev.src.clone()));
            return;
        }
        if n > chunk {
            // Each reading's rates by themselves: in parallel by chunks,
            // the same numbers.
            ev.lam.resize(n, 0.0);
            ev.mu.resize(n, 0.0);
            ev.dmu.resize(n, 0.0);
            let src = &ev.src;
            ev.lam
                .par_chunks_mut(chunk)
                .zip(ev.mu.par_chunks_mut(chunk))
                .zip(ev.dmu.par_chunks_mut(chunk))
                .enumerate()
                .for_each(|(c, ((lam, mu), dmu))| {
                    for (r, ((l, m), d)) in lam.iter_mut().zip(mu).zip(dmu).enumerate() {
                        (*l, *m, *d) = self.eval(&p.theta, src, c * chunk + r);
                    }
                });
            return;
        }
        for i in 0..n {
            let (lam, mu, dmu) = self.eval(&p.theta, &ev.src, i);
            ev.lam.push(lam);
            ev.mu.push(mu);
            ev.dmu.push(dmu);
        }
    }

    fn evaluated(&self, p: &Params) -> Evaluation {
        let mut ev = Evaluation::default();
        self.evaluate(p, &mut ev);
        ev
    }

    fn prior_term(&self, p: &Params) -> Real {
        if self.basis.len == 0 {
            return 0.0;
        }
        let inv = 1.0 / (self.basis.prior_sd * self.basis.prior_sd);
        0.5 * inv
            * p.theta[1..1 + self.basis.len]
                .iter()
                .map(|b| b * b)
                .sum::<Real>()
    }

    /// Reading `i`'s (λ, μ, dμ/dλ) in `ev`: its columns, or made again.
    #[inline]
    fn rates_at(&self, ev: &Evaluation, i: usize) -> (Real, Real, Real) {
        match &ev.at {
            None => (ev.lam[i], ev.mu[i], ev.dmu[i]),
            Some((theta, src)) => self.eval(theta, src, i),
        }
    }

    #[inline]
    fn variance_of(&self, lam: Real) -> Real {
        reading_variance(
            lam,
            self.cfg.dead_time,
            self.cfg.sample_period,
            self.white_var,
        )
    }

    /// `f(i)` for every reading, handed to `consume` in reading order:
    /// made by blocks of [`TRIAL_BLOCK`] readings, in parallel chunks of
    /// [`TRIAL_CHUNK`] within a block (a sum taken in `consume` is then
    /// the plain sum in reading order, on any number of threads).
    fn blocked<T: Copy + Default + Send>(
        &self,
        f: impl Fn(usize) -> T + Sync,
        consume: impl FnMut(usize, T),
    ) {
        self.blocked_by(TRIAL_BLOCK, TRIAL_CHUNK, f, consume)
    }

    fn blocked_by<T: Copy + Default + Send>(
        &self,
        block: usize,
        chunk: usize,
        f: impl Fn(usize) -> T + Sync,
        mut consume: impl FnMut(usize, T),
    ) {
        let n = self.ms.len();
        if n <= chunk {
            for i in 0..n {
                consume(i, f(i));
            }
            return;
        }
        let mut buf = vec![T::default(); n.min(block)];
        for start in (0..n).step_by(block) {
            let these = &mut buf[..(n - start).min(block)];
            let part = |(c, out): (usize, &mut [T])| {
                for (r, o) in out.iter_mut().enumerate() {
                    *o = f(start + c * chunk + r);
                }
            };
            if these.len() > chunk {
                these.par_chunks_mut(chunk).enumerate().for_each(part);
            } else {
                part((0, these));
            }
            for (r, &t) in these.iter().enumerate() {
                consume(start + r, t);
            }
        }
    }

    /// Variances of the readings evaluated in `ev` (empty when it keeps
    /// no columns: [`Problem::mu_dmu_variance`] makes them).
    fn variances(&self, ev: &Evaluation) -> Vec<Real> {
        if ev.at.is_some() {
            return Vec::new();
        }
        ev.lam
            .iter()
            .map(|&lam| {
                reading_variance(
                    lam,
                    self.cfg.dead_time,
                    self.cfg.sample_period,
                    self.white_var,
                )
            })
            .collect()
    }

    /// ½ Σ (ν − μ)²/V with fixed variances, plus the prior, at `p`
    /// (evaluated in `ev`).
    fn weighted_objective(&self, p: &Params, ev: &Evaluation, v: &[Real]) -> Real {
        let mut s = 0.0;
        self.blocked(
            |i| self.mu_dmu_variance(ev, v, i),
            |i, (mu, _, vi)| {
                let e = self.ms[i].cps - mu;
                s += 0.5 * e * e / vi;
            },
        );
        s + self.prior_term(p)
    }

    /// [`Problem::weighted_objective`] at `p`, evaluated on the way by
    /// blocks of readings (in parallel within a block, the sum in reading
    /// order: the same number, without an evaluation a reading).
    fn trial_objective(&self, p: &Params, ev: &Evaluation, v: &[Real]) -> Real {
        self.trial_objective_by(p, ev, v, TRIAL_BLOCK, TRIAL_CHUNK)
    }

    /// [`Problem::trial_objective`] by blocks of `block` readings, in
    /// parallel chunks of `chunk`; the variances those of the point `ev`
    /// (with `v`) evaluates.
    fn trial_objective_by(
        &self,
        p: &Params,
        ev: &Evaluation,
        v: &[Real],
        block: usize,
        chunk: usize,
    ) -> Real {
        let src: Vec<(Real, Real, Real)> = (0..p.sources()).map(|j| p.source(j)).collect();
        let mut s = 0.0;
        let add = |i: usize, (m, vi): (Real, Real)| {
            let e = self.ms[i].cps - m;
            s += 0.5 * e * e / vi;
        };
        self.blocked_by(
            block,
            chunk,
            |i| {
                (
                    self.eval(&p.theta, &src, i).1,
                    self.mu_dmu_variance(ev, v, i).2,
                )
            },
            add,
        );
        s + self.prior_term(p)
    }

    /// Negative log-likelihood with the variances at the evaluated point
    /// itself.
    fn nll(&self, ev: &Evaluation) -> Real {
        let mut s = 0.0;
        self.blocked(
            |i| self.rates_at(ev, i),
            |i, (lam, mu, _)| {
                let v = self.variance_of(lam);
                let e = self.ms[i].cps - mu;
                s += 0.5 * (LN_2PI + v.ln() + e * e / v);
            },
        );
        s
    }

    fn in_bounds(&self, p: &Params) -> bool {
        (0..p.sources()).all(|j| {
            let k = 1 + p.m + 3 * j;
            let (x, y, u) = (p.theta[k], p.theta[k + 1], p.theta[k + 2]);
            x.is_finite()
                && y.is_finite()
                && u.is_finite()
                && u <= LN_I_MAX
                && self.cfg.region.in_boundary(Point::new(x, y))
        }) && p.theta.iter().all(|t| t.is_finite())
    }

    /// Gauss-Newton normal matrix H and gradient g of the weighted
    /// objective at `p` (evaluated in `ev`; variances `v`). H is returned
    /// by blocks ([`Bordered`]): the bumps' banded block, and as its border
    /// b₀ then the sources' (x, y, ln I) in θ's order; g in θ's order.
    fn normal_equations(
        &self,
        p: &Params,
        ev: &Evaluation,
        v: &[Real],
    ) -> (Bordered, DVector<Real>) {
        self.normal_equations_by(p, ev, v, NE_CHUNK)
    }

    /// [`Problem::normal_equations`] summed in chunks of `chunk` readings.
    fn normal_equations_by(
        &self,
        p: &Params,
        ev: &Evaluation,
        v: &[Real],
        chunk: usize,
    ) -> (Bordered, DVector<Real>) {
        let n = self.ms.len();
        // Chunks in parallel on a long recording, their sums added in chunk
        // order: the same numbers on any number of threads, and on one
        // chunk the plain sum over the readings.
        let (mut h, mut grad) = if n > chunk {
            let parts: Vec<(Bordered, DVector<Real>)> = (0..n.div_ceil(chunk))
                .into_par_iter()
                .map(|c| self.normal_sums(p, ev, v, c * chunk..((c + 1) * chunk).min(n)))
                .collect();
            let mut parts = parts.into_iter();
            let (mut h, mut grad) = parts.next().expect("at least two chunks");
            for (hc, gc) in parts {
                h.add(&hc);
                grad += gc;
            }
            (h, grad)
        } else {
            self.normal_sums(p, ev, v, 0..n)
        };
        if self.basis.len > 0 {
            let inv = 1.0 / (self.basis.prior_sd * self.basis.prior_sd);
            for k in 0..self.basis.len {
                h.add_band(k, k, inv);
                grad[1 + k] -= inv * p.theta[1 + k];
            }
        }
        (h, grad)
    }

    /// The readings' part of the Gauss-Newton matrix and the gradient
    /// (`normal_equations` without the prior) over the readings `range`.
    fn normal_sums(
        &self,
        p: &Params,
        ev: &Evaluation,
        v: &[Real],
        range: std::ops::Range<usize>,
    ) -> (Bordered, DVector<Real>) {
        let np = p.theta.len();
        let nb = np - p.m;
        let mut h = Bordered::zeros(p.m, nb, self.basis.bandwidth);
        let mut grad = DVector::<Real>::zeros(np);
        // This reading's non-zero derivatives: bumps (index, value) in
        // increasing order, then the border's.
        let mut bumps: Vec<(usize, Real)> = Vec::new();
        let mut border: Vec<Real> = vec![0.0; nb];
        let w = h.half_bandwidth();
        for i in range {
            let (mu, dmu, vi) = self.mu_dmu_variance(ev, v, i);
            let wi = 1.0 / vi;
            let e = self.ms[i].cps - mu;
            self.jacobian_row(i, dmu, &ev.src, &mut bumps, &mut border);
            for (a, &(ka, va)) in bumps.iter().enumerate() {
                let va = va * wi;
                grad[1 + ka] += va * e;
                // Row ka of the band: column kb at slot kb + w − ka.
                let row = h.band_row_mut(ka);
                for &(kb, vb) in &bumps[..=a] {
                    row[kb + w - ka] += va * vb;
                }
                h.add_border_row(ka, va, &border);
            }
            for r in 0..nb {
                let vr = border[r] * wi;
                grad[if r == 0 { 0 } else { p.m + r }] += vr * e;
                for (c, &vc) in border[..=r].iter().enumerate() {
                    h.add_corner(r, c, vr * vc);
                }
            }
        }
        (h, grad)
    }

    /// Reading `i`'s μ, dμ/dλ and variance in `ev` (with the variances
    /// `v`; the columns need not hold λ).
    #[inline]
    fn mu_dmu_variance(&self, ev: &Evaluation, v: &[Real], i: usize) -> (Real, Real, Real) {
        match &ev.at {
            None => (ev.mu[i], ev.dmu[i], v[i]),
            Some((theta, src)) => {
                let (lam, mu, dmu) = self.eval(theta, src, i);
                (mu, dmu, self.variance_of(lam))
            }
        }
    }

    /// Reading `i`'s non-zero derivatives of μ (with dμ/dλ = `dmu`, the
    /// sources `src` differentiated): the bumps' (index, value) in
    /// increasing order into `bumps`, then b₀'s and the sources' (x, y,
    /// ln I) into `border` (of length 1 + 3k).
    #[inline]
    fn jacobian_row(
        &self,
        i: usize,
        dmu: Real,
        src: &[(Real, Real, Real)],
        bumps: &mut Vec<(usize, Real)>,
        border: &mut [Real],
    ) {
        let z = &self.ms[i];
        let d2h = self.cfg.height * self.cfg.height;
        bumps.clear();
        self.basis
            .for_each(i, z.position(), |kb, b| bumps.push((kb, dmu * b)));
        border[0] = dmu;
        for (j, &(x, y, l)) in src.iter().enumerate() {
            let q = geometric(z, x, y, d2h);
            let c = dmu * l * 2.0 * q * q;
            border[1 + 3 * j] = c * (z.x - x);
            border[2 + 3 * j] = c * (z.y - y);
            border[3 + 3 * j] = dmu * l * q;
        }
    }

    /// The share of a new source's information that is left at each point
    /// once the background (b₀ and the bumps) is refitted:
    /// r(c) = (S(c) − uᵀ H⁻¹ u) / S(c), with S(c) = Σ_i g_i²/V_i the
    /// information of an intensity at c alone, u = Σ_i g_i J_i / V_i its
    /// coupling to the background (g_i = dμ_i/dλ · 1/(d_i² + D²), J_i
    /// reading i's derivatives by b₀ and the bumps) and H their
    /// Gauss-Newton matrix at `p`. The found sources enter through the
    /// rates only, as in the detection map (profiling them too lets a
    /// candidate beside a strong source score the small misfits of its
    /// position). On a coarse grid ([`PROFILE_POINTS`]), readings within
    /// [`PROFILE_CUTOFF`] (at most [`PROFILE_READINGS`] of them, evenly
    /// sampled); `None` when H is not definite. `ev` is the evaluation at
    /// `p` made [`Evaluation::into_field`] (no copy of it is made: the
    /// memory of a long recording's scan).
    fn profile_grid(&self, p: &Params, ev: &Evaluation, v: &[Real]) -> Option<ProfileGrid> {
        debug_assert!(ev.src.is_empty());
        let n = self.ms.len();
        // The background alone (b₀ and the bumps): the found sources
        // enter through the rates, as in the detection map.
        let field = Params {
            theta: p.theta[..1 + p.m].to_vec(),
            m: p.m,
        };
        let p = &field;
        let (h, _) = self.normal_equations(p, ev, v);
        let fac = h.factor(0.0)?;
        let (m, nb) = (p.m, p.theta.len() - p.m);
        // Every `stride`-th reading, its weight times `stride`, when there
        // are more than PROFILE_READINGS (a long recording): S and u are
        // sums over the readings near a point, and a share of them
        // estimates each.
        let stride = n.div_ceil(self.profile_readings.max(1)).max(1);
        let sampled: Vec<usize> = (0..n).step_by(stride).collect();
        // The sampled readings' derivatives, flattened.
        let mut offsets = Vec::with_capacity(sampled.len() + 1);
        // (The bumps' numbers, below MAX_BASIS, and values apart: 12 bytes
        // an entry, not 16.)
        let mut flat_k: Vec<u32> = Vec::new();
        let mut flat_b: Vec<Real> = Vec::new();
        let mut borders = vec![0.0; sampled.len() * nb];
        let mut bumps = Vec::new();
        // The sampled readings' dμ/dλ and variances.
        let mut gv: Vec<(Real, Real)> = Vec::with_capacity(sampled.len());
        offsets.push(0);
        for (r, &i) in sampled.iter().enumerate() {
            let (_, dmu, vi) = self.mu_dmu_variance(ev, v, i);
            gv.push((dmu, vi));
            self.jacobian_row(
                i,
                dmu,
                &ev.src,
                &mut bumps,
                &mut borders[r * nb..(r + 1) * nb],
            );
            flat_k.extend(bumps.iter().map(|&(k, _)| k as u32));
            flat_b.extend(bumps.iter().map(|&(_, b)| b));
            offsets.push(flat_b.len());
        }
        let scale = stride as Real;
        let (min, max) = self.cfg.region.bbox();
        let area = self.cfg.region.area().max(1.0);
        let step = (area / PROFILE_POINTS as Real).sqrt().max(1.0);
        let nx = ((max.x - min.x) / step).ceil() as usize + 1;
        let ny = ((max.y - min.y) / step).ceil() as usize + 1;
        let d2h = self.cfg.height * self.cfg.height;
        let r2 = PROFILE_CUTOFF * PROFILE_CUTOFF;
        let ratio: Vec<Real> = (0..ny)
            .into_par_iter()
            .flat_map_iter(|jy| {
                let (flat_k, flat_b, offsets, borders, fac, sampled, gv) =
                    (&flat_k, &flat_b, &offsets, &borders, &fac, &sampled, &gv);
                let mut ua = vec![0.0; m];
                let mut uc = vec![0.0; nb];
                (0..nx).map(move |ix| {
                    let c = Point::new(min.x + ix as Real * step, min.y + jy as Real * step);
                    ua.fill(0.0);
                    uc.fill(0.0);
                    let mut s = 0.0;
                    for (r, &i) in sampled.iter().enumerate() {
                        let d2 = self.ms[i].position().dist2(c);
                        if d2 > r2 {
                            continue;
                        }
                        let (dmu, vi) = gv[r];
                        let gi = dmu / (d2 + d2h);
                        let wi = scale * gi / vi;
                        s += wi * gi;
                        let span = offsets[r]..offsets[r + 1];
                        for (&k, &b) in flat_k[span.clone()].iter().zip(&flat_b[span]) {
                            ua[k as usize] += wi * b;
                        }
                        for (u, b) in uc.iter_mut().zip(&borders[r * nb..(r + 1) * nb]) {
                            *u += wi * b;
                        }
                    }
                    if !(s > 0.0 && s.is_finite()) {
                        return 1.0;
                    }
                    let q = fac.inverse_quadratic(&mut ua, &uc);
                    let r = (s - q) / s;
                    if r.is_finite() {
                        r.clamp(PROFILE_FLOOR, 1.0)
                    } else {
                        1.0
                    }
                })
            })
            .collect();
        Some(ProfileGrid {
            lo: min,
            step,
            nx,
            ny,
            ratio,
        })
    }

    /// H⁻¹ g in θ's order, from H's factors.
    fn solve(f: &BorderedFactor, m: usize, g: &DVector<Real>) -> DVector<Real> {
        let mut gc = Vec::with_capacity(g.len() - m);
        gc.push(g[0]);
        gc.extend_from_slice(&g.as_slice()[1 + m..]);
        let (xa, xc) = f.solve(&g.as_slice()[1..1 + m], &gc);
        let mut x = DVector::<Real>::zeros(g.len());
        x[0] = xc[0];
        x.as_mut_slice()[1..1 + m].copy_from_slice(&xa);
        x.as_mut_slice()[1 + m..].copy_from_slice(&xc[1..]);
        x
    }

    /// Levenberg-Marquardt from `p`.
    fn fit(&self, p: Params, max_iter: usize) -> Fit {
        self.resume(self.begin(p), max_iter)
    }

    /// Goes on with the fit `st` to at most `max_iter` iterations in all,
    /// without a target.
    fn resume(&self, st: Box<Lm>, max_iter: usize) -> Fit {
        self.run(st, max_iter, None)
            .unwrap_or_else(|st| self.finished(st))
    }

    /// [`Self::fit`], given up (`None`) once the fit clearly cannot end
    /// with an objective below `target`: a candidate model that would be
    /// rejected anyway. "Clearly": at two successive iterations the
    /// objective less ten times the Gauss-Newton prediction of what is
    /// left to gain (½ gᵀH⁻¹g), less 2 nats, is still above the target.
    /// With the target at the acceptance threshold this changes no
    /// decision; it saves the slow crawl of a spurious source through a
    /// flat valley. With a target, a fit in which a source fades below
    /// 1 cps at 1 m is given up too (such a source would be pruned, and
    /// the model refitted without it).
    fn fit_unless_hopeless(
        &self,
        p: Params,
        max_iter: usize,
        target: Option<Real>,
        new_from: usize,
    ) -> Option<Fit> {
        let give_up = target.map(|target| GiveUp {
            target,
            faint: Some(new_from),
            within: usize::MAX,
        });
        self.run(self.begin(p), max_iter, give_up).ok()
    }

    /// A Levenberg-Marquardt fit about to start from `p`.
    fn begin(&self, p: Params) -> Box<Lm> {
        let ev = self.evaluated(&p);
        let v = self.variances(&ev);
        let s = self.weighted_objective(&p, &ev, &v);
        Box::new(Lm {
            p,
            lm: 1e-3,
            ev,
            v,
            s,
            hopeless: 0,
            iterations: 0,
            pending: None,
            shelved: false,
        })
    }

    /// Runs the fit `st` to at most `max_iter` iterations in all, given
    /// up as [`GiveUp`] says: `Ok` when it ends, `Err` with the fit as it
    /// stands when given up. A fit given up by the hopeless test is
    /// returned as it was before that iteration: run again, it goes on
    /// exactly as if it had never been tested (the test changes nothing it
    /// keeps).
    fn run(
        &self,
        mut st: Box<Lm>,
        max_iter: usize,
        give_up: Option<GiveUp>,
    ) -> Result<Fit, Box<Lm>> {
        self.unshelve(&mut st);
        while st.iterations < max_iter {
            // The normal equations (and the first trial's step) of the
            // iteration at which the fit was given up, when it was.
            let (h, g, mut first) = match st.pending.take() {
                Some(Pending { h, g, first }) => (h, g, first),
                None => {
                    let (h, g) = self.normal_equations(&st.p, &st.ev, &st.v);
                    (h, g, None)
                }
            };
            let Lm {
                p,
                lm,
                ev,
                v,
                s,
                hopeless,
                iterations,
                ..
            } = &mut *st;
            // The Levenberg-Marquardt step at damping `lm` (None: the
            // damped H is not definite).
            let step = |lm: Real, p: &Params| h.factor(lm).map(|c| Self::solve(&c, p.m, &g));
            if let Some(GiveUp { target, within, .. }) = give_up
                && *iterations < within
            {
                let objective = self.nll(ev) + self.prior_term(p);
                let left = if objective - 2.0 > target {
                    // Under light damping the first trial's own step
                    // gives the prediction (slightly smaller than the
                    // undamped one: a candidate is given up a little
                    // sooner); under heavy damping the undamped factor.
                    let light = *lm <= LIGHT_DAMPING;
                    let made = step(if light { *lm } else { 0.0 }, p);
                    let left = made.as_ref().map_or(Real::INFINITY, |d| 0.5 * g.dot(d));
                    if light {
                        first = Some(made);
                    }
                    left
                } else {
                    Real::INFINITY
                };
                if objective - 10.0 * left - 2.0 > target {
                    *hopeless += 1;
                    if *hopeless >= 2 {
                        *hopeless = 0;
                        st.pending = Some(Pending { h, g, first });
                        return Err(st.shelve());
                    }
                } else {
                    *hopeless = 0;
                }
            }
            *iterations += 1;
            let mut improved = false;
            for _ in 0..12 {
                let Some(delta) = first.take().unwrap_or_else(|| step(*lm, p)) else {
                    *lm *= 10.0;
                    continue;
                };
                // The step's predicted gain, ½ gᵀδ: below the tolerance
                // the fit has converged, and a step that fails to improve
                // on rounding is not retried under more damping (each
                // retry a factorisation).
                let tolerance = CONVERGED * s.abs().max(CONVERGED_SCALE);
                let converged = 0.5 * g.dot(&delta) < tolerance;
                let mut cand = p.clone();
                for (t, d) in cand.theta.iter_mut().zip(delta.iter()) {
                    *t += d;
                }
                if self.in_bounds(&cand) {
                    let sc = self.trial_objective(&cand, ev, v);
                    if sc <= *s {
                        let gained = *s - sc;
                        *p = cand;
                        self.evaluate(p, ev);
                        *lm = (*lm * 0.3).max(1e-9);
                        improved = true;
                        *v = self.variances(ev);
                        *s = self.weighted_objective(p, ev, v);
                        // A candidate whose new source fades below 1 cps
                        // at 1 m would be pruned after its fit: it is
                        // given up now, not after the slow crawl of ln I.
                        // (An old source may fade: the new one explains
                        // its readings better.)
                        if give_up
                            .and_then(|g| g.faint)
                            .is_some_and(|first| p.faint_from(first).is_some())
                        {
                            return Err(st.shelve());
                        }
                        if gained < tolerance {
                            return Ok(self.finished(st));
                        }
                        break;
                    }
                }
                if converged {
                    return Ok(self.finished(st));
                }
                *lm *= 10.0;
            }
            if !improved {
                break;
            }
        }
        Ok(self.finished(st))
    }

    /// The evaluation and variances of a shelved fit made again at its
    /// parameters.
    fn unshelve(&self, st: &mut Lm) {
        if st.shelved {
            st.ev = self.evaluated(&st.p);
            st.v = self.variances(&st.ev);
            st.shelved = false;
        }
    }

    /// The fit `st` as it stands.
    fn finished(&self, mut st: Box<Lm>) -> Fit {
        self.unshelve(&mut st);
        let Lm { p, ev, .. } = *st;
        self.finish(p, &ev)
    }

    /// The fit at `p` (evaluated in `ev`).
    fn finish(&self, p: Params, ev: &Evaluation) -> Fit {
        let nll = self.nll(ev);
        Fit {
            objective: nll + self.prior_term(&p),
            nll,
            params: p,
        }
    }

    fn start(&self, background: Real, sources: &[Source]) -> Params {
        let mut p = Params {
            theta: vec![0.0; 1 + self.basis.len],
            m: self.basis.len,
        };
        p.theta[0] = background;
        for s in sources {
            if s.intensity.is_finite()
                && s.intensity > 0.0
                && self.cfg.region.in_boundary(Point::new(s.x, s.y))
            {
                p.push_source(*s);
            }
        }
        p
    }

    /// A local fit from `background` and `sources` (no model selection).
    pub fn fit_from(&self, background: Real, sources: &[Source]) -> LocalFit {
        let f = self.fit(self.start(background, sources), 200);
        LocalFit {
            log_likelihood: -f.nll,
            penalized_log_likelihood: -f.objective,
            background: f.params.theta[0],
            sources: (0..f.params.sources())
                .map(|j| {
                    let (x, y, intensity) = f.params.source(j);
                    Source { x, y, intensity }
                })
                .collect(),
        }
    }

    /// The white variance σ_w² (cps²) in use.
    pub fn white_variance(&self) -> Real {
        self.white_var
    }

    /// The best positions for one more source against the residuals of
    /// `f`: a scan of the site on a grid, scored by the score test's gain
    /// of the best non-negative intensity there with the background
    /// refitted (nats, to second order): ½ (Σ g_i e_i/V_i)² / (S r), with
    /// S r the information left once b₀ and the bumps are profiled out
    /// ([`Self::profile_grid`]). At the optimum `f` the background's
    /// gradient is zero, so the numerator is that of the scan with it
    /// held. Without r (r = 1) the scan misses a weak source the
    /// background field has half absorbed: there it scores the gain of the
    /// source against what the field left over, not what a refit of both
    /// gains.
    fn scan_top(&self, f: &Fit, k: usize) -> Vec<(Point, Real, Real)> {
        let ev = self.evaluated(&f.params);
        let v = self.variances(&ev);
        // Only μ and dμ/dλ are needed from here on.
        let ev = ev.into_field();
        let profile = self.profile_grid(&f.params, &ev, &v);
        let (min, max) = self.cfg.region.bbox();
        let area = self.cfg.region.area().max(1.0);
        let step = (area / 20_000.0).sqrt().max(0.25);
        let d2h = self.cfg.height * self.cfg.height;
        let nx = ((max.x - min.x) / step).ceil() as usize + 1;
        let ny = ((max.y - min.y) / step).ceil() as usize + 1;
        let point =
            |ix: usize, jy: usize| Point::new(min.x + ix as Real * step, min.y + jy as Real * step);
        // Each grid point's sums over the readings (scan_sums), by blocks
        // of SCAN_BLOCK readings: the whitened residuals e and slopes a
        // of a block at a time, the sums' lanes carried from block to
        // block, so that they are the sums over all readings in one pass,
        // bit for bit. Rows in parallel; each point sums in a fixed order
        // whatever the number of threads.
        let n = self.ms.len();
        let inside: Vec<bool> = (0..nx * ny)
            .into_par_iter()
            .map(|idx| self.cfg.region.in_boundary(point(idx % nx, idx / nx)))
            .collect();
        let mut lanes = vec![ScanLanes::default(); nx * ny];
        let block = self.scan_block.min(n.max(1));
        // The block's columns (x, y, e, a), apart so that the lanes load
        // four readings at once.
        let mut cols: [Vec<Real>; 4] = std::array::from_fn(|_| Vec::with_capacity(block));
        for start in (0..n).step_by(block) {
            let end = (start + block).min(n);
            for c in &mut cols {
                c.clear();
                c.resize(end - start, 0.0);
            }
            let [xs, ys, es, as_] = &mut cols;
            // In parallel: each reading of a long record is evaluated
            // again here.
            xs.par_iter_mut()
                .zip(ys.par_iter_mut())
                .zip(es.par_iter_mut().zip(as_.par_iter_mut()))
                .enumerate()
                .with_min_len(TRIAL_CHUNK)
                .for_each(|(r, ((x, y), (e, a)))| {
                    let i = start + r;
                    let z = &self.ms[i];
                    let (mu, dmu, vi) = self.mu_dmu_variance(&ev, &v, i);
                    let sw = 1.0 / vi.sqrt();
                    (*x, *y, *e, *a) = (z.x, z.y, (z.cps - mu) * sw, dmu * sw);
                });
            let last = end == n;
            let cols = &cols;
            lanes.par_chunks_mut(nx).enumerate().for_each(|(jy, row)| {
                for (ix, l) in row.iter_mut().enumerate() {
                    if inside[jy * nx + ix] {
                        l.add(point(ix, jy), cols, d2h, last);
                    }
                }
            });
        }
        drop((ev, v));
        // (gain, intensity) per grid point; gain −∞ where no source helps.
        let grid: Vec<(Real, Real)> = lanes
            .par_iter()
            .enumerate()
            .map(|(idx, l)| {
                if !inside[idx] {
                    return (Real::NEG_INFINITY, 0.0);
                }
                let c = point(idx % nx, idx / nx);
                let (num, den) = l.sums();
                let den = den * profile.as_ref().map_or(1.0, |g| g.at(c));
                if num > 0.0 && den > 0.0 {
                    (0.5 * num * num / den, num / den)
                } else {
                    (Real::NEG_INFINITY, 0.0)
                }
            })
            .collect();
        // Local maxima (no neighbour higher), strongest first, at least
        // SCAN_SEPARATION apart.
        let mut maxima: Vec<(Real, usize)> = Vec::new();
        for jy in 0..ny {
            for ix in 0..nx {
                let g = grid[jy * nx + ix].0;
                if !g.is_finite() {
                    continue;
                }
                let mut top = true;
                for (dx, dy) in [
                    (-1i64, -1i64),
                    (0, -1),
                    (1, -1),
                    (-1, 0),
                    (1, 0),
                    (-1, 1),
                    (0, 1),
                    (1, 1),
                ] {
                    let (x, y) = (ix as i64 + dx, jy as i64 + dy);
                    if x >= 0 && y >= 0 && (x as usize) < nx && (y as usize) < ny {
                        let h = grid[y as usize * nx + x as usize].0;
                        if h > g || (h == g && (y as usize * nx + (x as usize)) < jy * nx + ix) {
                            top = false;
                            break;
                        }
                    }
                }
                if top {
                    maxima.push((g, jy * nx + ix));
                }
            }
        }
        maxima.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let at = |idx: usize| {
            Point::new(
                min.x + (idx % nx) as Real * step,
                min.y + (idx / nx) as Real * step,
            )
        };
        let mut out: Vec<(Point, Real, Real)> = Vec::new();
        for (g, idx) in maxima {
            if out.len() >= k {
                break;
            }
            let c = at(idx);
            if out.iter().all(|o| o.0.dist(c) >= SCAN_SEPARATION) {
                out.push((c, g, grid[idx].1));
            }
        }
        out
    }

    /// Covariance of b₀ and the sources' (x, y, ln I) at `p` (θ without
    /// the bumps, in its order): that block of the inverse Gauss-Newton
    /// Hessian.
    fn covariance(&self, p: &Params) -> Option<DMatrix<Real>> {
        let ev = self.evaluated(p);
        let v = self.variances(&ev);
        let (h, _) = self.normal_equations(p, &ev, &v);
        h.factor(0.0).map(|c| c.border_inverse())
    }

    /// The white variance σ_w² (cps²) re-estimated from the residuals of
    /// `f`: as [`white_noise_variance`], on the successive differences of
    /// the residuals instead of the readings, less each pair's counting
    /// variance.
    fn residual_white_variance(&self, f: &Fit) -> Real {
        let n = self.ms.len();
        if n < 8 {
            return self.white_var;
        }
        let ev = self.evaluated(&f.params);
        let e = |i: usize| self.ms[i].cps - self.rates_at(&ev, i).1;
        let c = |i: usize| {
            reading_variance(
                self.rates_at(&ev, i).0,
                self.cfg.dead_time,
                self.cfg.sample_period,
                0.0,
            )
        };
        let mut medians = Medians::new(n - 1, n > self.stream_min);
        // Successive differences of the residuals, their deviations and
        // the pairs' counting variances.
        let d = |j: usize| e(j + 1) - e(j);
        let med = medians.of(n - 1, d);
        let mad = medians.of(n - 1, |j| (d(j) - med).abs()) * MAD_TO_SD;
        let counting = medians.of(n - 1, |j| 0.5 * (c(j + 1) + c(j)));
        (0.5 * mad * mad - counting).max(0.0)
    }

    /// The refinement: model selection from the filter's `background` and
    /// `sources`, then uncertainties. The white variance is re-estimated
    /// once from the residuals of a first fit.
    pub fn refine(mut self, background: Real, sources: &[Source]) -> Refined {
        let first = self.fit(self.start(background, sources), 100);
        self.white_var = self.residual_white_variance(&first);
        self.select(first.params.clone())
    }

    fn select(&self, start: Params) -> Refined {
        let n = self.ms.len();
        let threshold = (1.5 * (n.max(2) as Real).ln()).max(self.cfg.min_gain);
        let mut f = self.fit(start, 100);
        // Drop sources the fit pushed to nothing.
        f = self.prune_faint(f);
        // The refits of `f` without each of its sources, once made (the
        // report's gains are the same fits).
        let mut removals: Option<Vec<Fit>> = None;
        for _round in 0..4 {
            // Whether the model changed after the backward pass: a round
            // whose only change was a removal ends where its backward pass
            // stopped, and a further round would repeat that pass on the
            // same model, every fit the same, and change nothing.
            let mut changed = false;
            // Backward: remove the least useful source while it is not worth
            // its parameters.
            while f.params.sources() > 0 {
                match self.backward_step(&f, threshold) {
                    Ok(removed) => f = removed,
                    Err(alts) => {
                        removals = Some(alts);
                        break;
                    }
                }
            }
            while f.params.sources() > self.cfg.max_sources {
                let mut alts = self.removals(&f);
                f = alts.swap_remove(Self::weakest(&alts));
                removals = None;
                changed = true;
            }
            // Split: two close sources fitted as one leave a misfit about
            // it that no third source mends.
            if let Some(cand) = self.best_split(&f, threshold) {
                f = cand;
                removals = None;
                changed = true;
            }
            // Forward: add the best-scoring position while the refit gains.
            while f.params.sources() < self.cfg.max_sources {
                // The best refit from the scan's strongest local maxima: the
                // background field may have absorbed part of a weak source,
                // so the scan's single best position is not always its.
                let mut best: Option<Fit> = None;
                for (c, _, i0) in self.scan_top(&f, SCAN_CANDIDATES) {
                    let mut p = f.params.clone();
                    // The field gives back what it took near the candidate.
                    for (i, z) in self.ms.iter().enumerate() {
                        if z.position().dist(c) <= SCAN_SEPARATION {
                            self.basis.for_each(i, z.position(), |k, v| {
                                if v > 0.3 {
                                    p.theta[1 + k] = 0.0;
                                }
                            });
                        }
                    }
                    p.push_source(Source {
                        x: c.x,
                        y: c.y,
                        intensity: (2.0 * i0).max(1.0),
                    });
                    self.consider(p, &f, threshold, true, &mut best);
                }
                match best {
                    Some(cand) => {
                        f = cand;
                        removals = None;
                        changed = true;
                    }
                    None => break,
                }
            }
            if !changed {
                break;
            }
        }
        // Two sources fitted at one point are one source: the model cannot
        // tell their shares apart, and its covariance does not exist.
        let merged = self.merge_coincident(f);
        if merged.1 {
            removals = None;
        }
        self.report(merged.0, threshold, removals)
    }

    /// One step of the backward pass: `f` without its least useful source
    /// when that costs less than `threshold`, else every refit of `f`
    /// without one of its sources (the report's gains). The refits that
    /// clearly cost more are given up at first ([`REMOVAL_TESTED`]), and
    /// finished, exactly as if never stopped, only when none is taken.
    fn backward_step(&self, f: &Fit, threshold: Real) -> Result<Fit, Vec<Fit>> {
        let removal = GiveUp {
            target: f.objective + threshold,
            faint: None,
            within: REMOVAL_TESTED,
        };
        // Each removal from each of its starts (one, or two beside a close
        // source: `removal_starts`), given up once hopeless.
        let mut runs: Vec<Vec<Result<Fit, Box<Lm>>>> = (0..f.params.sources())
            .map(|j| {
                self.removal_starts(&f.params, j)
                    .into_iter()
                    .map(|p| self.run(self.begin(p), 100, Some(removal)))
                    .collect()
            })
            .collect();
        // The cheapest finished refit (the first on a tie).
        let mut taken: Option<(usize, usize, Real)> = None;
        for (j, starts) in runs.iter().enumerate() {
            for (t, alt) in starts.iter().enumerate() {
                if let Ok(alt) = alt
                    && taken.is_none_or(|(_, _, o)| alt.objective < o)
                {
                    taken = Some((j, t, alt.objective));
                }
            }
        }
        if let Some((j, t, o)) = taken
            && o - f.objective < threshold
        {
            return Ok(runs
                .swap_remove(j)
                .swap_remove(t)
                .unwrap_or_else(|st| self.resume(st, 100)));
        }
        let mut alts: Vec<Fit> = runs
            .into_iter()
            .map(|starts| {
                Self::best_of(
                    starts
                        .into_iter()
                        .map(|r| r.unwrap_or_else(|st| self.resume(st, 100))),
                )
            })
            .collect();
        let j = Self::weakest(&alts);
        if alts[j].objective - f.objective < threshold {
            Ok(alts.swap_remove(j))
        } else {
            Err(alts)
        }
    }

    /// Fits candidate `p` and keeps it in `best` when, pruned of faint
    /// sources, it gains more than `threshold` over `f`, beats `best` (a
    /// split, without `grow`, by [`SPLIT_MARGIN`]), and (with `grow`) holds
    /// more sources than `f`. Only the decision matters for a candidate
    /// that is rejected: its fit stops once it clearly cannot beat the bar.
    fn consider(&self, p: Params, f: &Fit, threshold: Real, grow: bool, best: &mut Option<Fit>) {
        let margin = if grow { 0.0 } else { SPLIT_MARGIN };
        let bar = best
            .as_ref()
            .map_or(f.objective - threshold, |b| b.objective - margin);
        // The candidate's new sources are its last: one added, or the two
        // of a split.
        let new = if grow { 1 } else { 2 };
        let new_from = p.sources().saturating_sub(new);
        let Some(cand) = self.fit_unless_hopeless(p, 100, Some(bar), new_from) else {
            return;
        };
        let cand = self.prune_faint(cand);
        if f.objective - cand.objective > threshold
            && (!grow || cand.params.sources() > f.params.sources())
            && best
                .as_ref()
                .is_none_or(|b| cand.objective < b.objective - margin)
        {
            *best = Some(cand);
        }
    }

    /// The best refit of `f` with one of its sources replaced by two
    /// ([`SPLIT_OFFSETS`] along four directions, half its intensity each),
    /// tried for the sources whose readings within [`SPLIT_RADIUS`] the
    /// model misfits by more than `threshold` nats (½ Σ (e²/V − 1)), the
    /// worst first, until one gains more than `threshold` (at most
    /// `max_sources`: the weakest source is dropped from a split that
    /// would exceed it).
    fn best_split(&self, f: &Fit, threshold: Real) -> Option<Fit> {
        let ev = self.evaluated(&f.params);
        let v = self.variances(&ev);
        let r2 = SPLIT_RADIUS * SPLIT_RADIUS;
        // The misfit about each source, the worst first.
        let mut flagged: Vec<(Real, usize)> = (0..f.params.sources())
            .map(|j| {
                let (x, y, _) = f.params.source(j);
                let c = Point::new(x, y);
                let mut excess = 0.0;
                for (i, z) in self.ms.iter().enumerate() {
                    if z.position().dist2(c) <= r2 {
                        let (mu, _, vi) = self.mu_dmu_variance(&ev, &v, i);
                        let e = z.cps - mu;
                        excess += 0.5 * (e * e / vi - 1.0);
                    }
                }
                (excess, j)
            })
            .filter(|&(excess, _)| excess > threshold)
            .collect();
        flagged.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        for (_, j) in flagged {
            let (x, y, intensity) = f.params.source(j);
            let mut best: Option<Fit> = None;
            for d in SPLIT_OFFSETS {
                for (ux, uy) in [
                    (1.0, 0.0),
                    (0.0, 1.0),
                    (FRAC_1_SQRT_2, FRAC_1_SQRT_2),
                    (FRAC_1_SQRT_2, -FRAC_1_SQRT_2),
                ] {
                    let mut p = f.params.without(j);
                    for sgn in [1.0, -1.0] {
                        p.push_source(Source {
                            x: x + sgn * d * ux,
                            y: y + sgn * d * uy,
                            intensity: 0.5 * intensity,
                        });
                    }
                    if self.in_bounds(&p) {
                        self.consider(p, f, threshold, false, &mut best);
                    }
                }
            }
            if let Some(mut cand) = best {
                while cand.params.sources() > self.cfg.max_sources {
                    let mut alts = self.removals(&cand);
                    cand = alts.swap_remove(Self::weakest(&alts));
                }
                if f.objective - cand.objective > threshold {
                    return Some(cand);
                }
            }
        }
        None
    }

    /// `f` with every pair of sources closer than [`COINCIDENT`] m made
    /// one (the intensities summed, at the brighter one's position) and
    /// refitted; true when it changed.
    fn merge_coincident(&self, mut f: Fit) -> (Fit, bool) {
        let mut changed = false;
        while let Some(p) = Self::coincident_merged(&f.params) {
            f = self.prune_faint(self.fit(p, 100));
            changed = true;
        }
        (f, changed)
    }

    /// The first pair of sources of `p` closer than [`COINCIDENT`] made
    /// one: the fainter handed over to the brighter ([`Params::handed_over`]).
    fn coincident_merged(p: &Params) -> Option<Params> {
        let n = p.sources();
        (0..n)
            .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
            .find_map(|(a, b)| {
                let (xa, ya, qa) = p.source(a);
                let (xb, yb, qb) = p.source(b);
                (Point::new(xa, ya).dist(Point::new(xb, yb)) < COINCIDENT)
                    .then(|| p.handed_over(if qa >= qb { b } else { a }, COINCIDENT))
                    .flatten()
            })
    }

    /// Removes sources fainter than 1 cps at 1 m, refitting after.
    fn prune_faint(&self, mut f: Fit) -> Fit {
        loop {
            match f.params.faint() {
                Some(j) => f = self.fit(f.params.without(j), 100),
                None => return f,
            }
        }
    }

    /// The refits of `f` without each of its sources in turn.
    fn removals(&self, f: &Fit) -> Vec<Fit> {
        (0..f.params.sources())
            .map(|j| {
                Self::best_of(
                    self.removal_starts(&f.params, j)
                        .into_iter()
                        .map(|p| self.fit(p, 100)),
                )
            })
            .collect()
    }

    /// The starts of source `j`'s removal from `p`: the model without it,
    /// then, when another source lies within [`TRANSFER_RADIUS`], the
    /// model whose nearest source takes its intensity.
    fn removal_starts(&self, p: &Params, j: usize) -> Vec<Params> {
        let mut starts = vec![p.without(j)];
        starts.extend(p.handed_over(j, TRANSFER_RADIUS));
        starts
    }

    /// The fit of lowest objective (the first on a tie).
    fn best_of(fits: impl Iterator<Item = Fit>) -> Fit {
        fits.reduce(|a, b| if b.objective < a.objective { b } else { a })
            .expect("at least one start")
    }

    /// The removal that costs least (the first on a tie).
    fn weakest(alts: &[Fit]) -> usize {
        let mut best = 0;
        for (j, alt) in alts.iter().enumerate() {
            if alt.objective < alts[best].objective {
                best = j;
            }
        }
        best
    }

    /// The result at `f`; `removals` are its refits without each source
    /// when already made.
    fn report(&self, f: Fit, threshold: Real, removals: Option<Vec<Fit>>) -> Refined {
        let cov = self.covariance(&f.params);
        let sd = |k: usize| -> Real {
            cov.as_ref()
                .map(|c| c[(k, k)].max(0.0).sqrt())
                .unwrap_or(Real::INFINITY)
        };
        let removals = match removals {
            Some(r) if r.len() == f.params.sources() => r,
            _ => self.removals(&f),
        };
        let gains: Vec<Real> = removals.iter().map(|r| r.objective - f.objective).collect();
        let sources = (0..f.params.sources())
            .map(|j| {
                let (x, y, intensity) = f.params.source(j);
                let k = 1 + 3 * j;
                let (sx, sy) = (sd(k), sd(k + 1));
                RefinedSource {
                    x,
                    y,
                    intensity,
                    sd_x: sx,
                    sd_y: sy,
                    sd_intensity: intensity * sd(k + 2),
                    gain: gains[j],
                    valid: sx * sx < self.cfg.valid_variance && sy * sy < self.cfg.valid_variance,
                }
            })
            .collect();
        Refined {
            sources,
            background: f.params.theta[0],
            background_sd: sd(0),
            log_likelihood: -f.nll,
            penalized_log_likelihood: -f.objective,
            white_noise_sd: self.white_var.sqrt(),
            threshold,
            measurements: self.ms.len(),
            basis_functions: self.basis.len,
        }
    }

    /// Width (m) of the background bumps (0 without a background field).
    pub fn basis_width(&self) -> Real {
        self.basis.width
    }
}

/// Readings a scan whitens at a time ([`Problem::scan_top`]): a
/// multiple of 4, so that every block but the last fills the lanes whole.
const SCAN_BLOCK: usize = TRIAL_BLOCK;

/// A scan point's sums Σ q e and Σ q² over the readings (q = a/(d² + D²)
/// at the point), in four interleaved lanes (so that the loop vectorises)
/// and the last readings' tail, carried over blocks of readings.
#[derive(Debug, Clone, Copy, Default)]
struct ScanLanes {
    num: [Real; 4],
    den: [Real; 4],
    tail: (Real, Real),
}

impl ScanLanes {
    /// Adds a block of readings' (x, y, e, a) at point `c`; `last`: the
    /// final block (its readings beyond a multiple of 4 go to the tail).
    fn add(&mut self, c: Point, cols: &[Vec<Real>; 4], d2h: Real, last: bool) {
        use wide::f64x4;
        let [xs, ys, e, a] = cols;
        let load = |s: &[Real]| f64x4::from([s[0], s[1], s[2], s[3]]);
        let (cx, cy, dh) = (f64x4::splat(c.x), f64x4::splat(c.y), f64x4::splat(d2h));
        let (mut num, mut den) = (f64x4::from(self.num), f64x4::from(self.den));
        let chunks = xs
            .chunks_exact(4)
            .zip(ys.chunks_exact(4))
            .zip(a.chunks_exact(4).zip(e.chunks_exact(4)));
        for ((x, y), (a, e)) in chunks {
            let (dx, dy) = (load(x) - cx, load(y) - cy);
            let q = load(a) / (dx * dx + dy * dy + dh);
            num += q * load(e);
            den += q * q;
        }
        self.num = num.to_array();
        self.den = den.to_array();
        let full = xs.len() - xs.len() % 4;
        debug_assert!(last || full == xs.len(), "a block not of whole lanes");
        let (mut tn, mut td) = self.tail;
        for i in full..xs.len() {
            let (dx, dy) = (xs[i] - c.x, ys[i] - c.y);
            let q = a[i] / (dx * dx + dy * dy + d2h);
            tn += q * e[i];
            td += q * q;
        }
        self.tail = (tn, td);
    }

    /// (Σ q e, Σ q²).
    fn sums(&self) -> (Real, Real) {
        let (num, den) = (self.num, self.den);
        (
            (num[0] + num[2]) + (num[1] + num[3]) + self.tail.0,
            (den[0] + den[2]) + (den[1] + den[3]) + self.tail.1,
        )
    }
}

/// Refines the filter's final `background` and `sources` over the readings
/// `ms`. `None` without readings.
pub fn refine(
    cfg: &RefineConfig,
    ms: &[Measurement],
    background: Real,
    sources: &[Source],
) -> Option<Refined> {
    let usable =
        |m: &Measurement| m.cps.is_finite() && m.cps >= 0.0 && m.x.is_finite() && m.y.is_finite();
    // A copy only when some reading is left out.
    let ms: std::borrow::Cow<'_, [Measurement]> = if ms.iter().all(usable) {
        ms.into()
    } else {
        ms.iter()
            .filter(|m| usable(m))
            .copied()
            .collect::<Vec<_>>()
            .into()
    };
    if ms.is_empty() {
        return None;
    }
    Some(Problem::new(cfg, &ms).refine(background, sources))
}

/// The refinement's background field over readings `ms`: per reading its
/// non-zero bump values (bump index, value), the number of bumps and their
/// prior standard deviation (cps). No bumps without a field
/// (`background_variation` = 0). The detection-limit map profiles this
/// field out ([`crate::detection`]).
///
/// The values are those of the refinement's basis: stored when they take
/// at most [`BUMP_CACHE`] entries in all, computed afresh from each
/// reading's bump window otherwise (the same values), so that a long
/// recording costs one window (48 bytes) a reading, not its row.
pub struct BackgroundDesign {
    basis: Basis,
    readings: usize,
    pub len: usize,
    pub prior_sd: Real,
}

impl BackgroundDesign {
    /// The readings the design was made of.
    pub fn readings(&self) -> usize {
        self.readings
    }

    /// Calls `f(bump, value)` for every non-zero bump of reading `r`, at
    /// `p` (the reading's position), in increasing bump order.
    #[inline]
    pub fn for_each(&self, r: usize, p: Point, f: impl FnMut(usize, Real)) {
        self.basis.for_each(r, p, f);
    }
}

impl std::fmt::Debug for BackgroundDesign {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BackgroundDesign")
            .field("readings", &self.readings())
            .field("len", &self.len)
            .field("prior_sd", &self.prior_sd)
            .field("stored", &self.basis.cache.is_some())
            .finish()
    }
}

/// [`BackgroundDesign`] of readings `ms` under `cfg`.
pub fn background_design(cfg: &RefineConfig, ms: &[Measurement]) -> BackgroundDesign {
    let basis = Basis::new(cfg, ms);
    BackgroundDesign {
        readings: ms.len(),
        len: basis.len,
        prior_sd: basis.prior_sd,
        basis,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_by_selection_is_the_sorted_middle() {
        assert_eq!(median(&mut []), 0.0);
        assert_eq!(median(&mut [3.0, -1.0, 2.0]), 2.0);
        // Even: the mean of the middle two of −1, 2, 3, 10.
        assert_eq!(median(&mut [10.0, 3.0, -1.0, 2.0]), 2.5);
        // Against a sort, on scrambled values with ties (odd and even n).
        for n in [1usize, 2, 5, 64, 101, 1000] {
            let v: Vec<Real> = (0..n)
                .map(|i| ((i * 7919) % 97) as Real * 0.5 - 12.0)
                .collect();
            let mut sorted = v.clone();
            sorted.sort_by(Real::total_cmp);
            let want = if n % 2 == 1 {
                sorted[n / 2]
            } else {
                0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
            };
            assert_eq!(median(&mut v.clone()).to_bits(), want.to_bits(), "n = {n}");
            assert_eq!(median_by(n, |i| v[i]).to_bits(), want.to_bits(), "n = {n}");
        }
    }

    #[test]
    fn median_by_passes_is_the_median_bit_for_bit() {
        // Hand-made: −1, 2, 3, 10 → 2.5; the middle two equal; negative
        // zero below positive zero (total order); ties filling the rank
        // below the middle.
        assert_eq!(median_by(0, |_| 1.0), 0.0);
        assert_eq!(median_by(4, |i| [10.0, 3.0, -1.0, 2.0][i]), 2.5);
        assert_eq!(median_by(4, |i| [5.0, 5.0, 5.0, 1.0][i]), 5.0);
        assert_eq!(median_by(2, |i| [0.0, -0.0][i]).to_bits(), 0.0f64.to_bits());
        assert_eq!(
            median_by(3, |i| [0.0, -0.0, -0.0][i]).to_bits(),
            (-0.0f64).to_bits()
        );
        assert_eq!(
            median_by(5, |i| [-3.5, -1e300, 7.0, -0.25, 1e-300][i]),
            -0.25
        );
        // Against the selection on values that share long key prefixes
        // (counts a second apart, their differences, tiny and huge ones).
        let mut rng = stream_rng(11, 0, Stream::Filter);
        for n in [7usize, 8, 100, 1001, 4096] {
            for scale in [1.0, 1e-9, 1e9] {
                let v: Vec<Real> = (0..n)
                    .map(|_| {
                        let z: Real = StandardNormal.sample(&mut rng);
                        (600.0 + 25.0 * z).round() * scale - 600.0 * scale
                    })
                    .collect();
                let want = median(&mut v.clone());
                assert_eq!(
                    median_by(n, |i| v[i]).to_bits(),
                    want.to_bits(),
                    "n = {n}, {scale}"
                );
            }
        }
    }

    #[test]
    fn the_white_noise_of_a_long_record_is_the_same_without_a_buffer() {
        // Over STREAM_MIN readings the medians are found by passes: the
        // same variance as by selection, bit for bit.
        let mut rng = stream_rng(12, 0, Stream::Detector);
        let n = STREAM_MIN + 1001;
        let cps: Vec<Real> = (0..n)
            .map(|i| {
                let z: Real = StandardNormal.sample(&mut rng);
                let hill = 80.0 * (i as Real / 700.0).sin();
                (500.0 + hill + 30.0 * z).round()
            })
            .collect();
        let by_passes = white_noise_variance_of(&cps, 2e-5, 1.0);
        // The selection path, on the same values (one buffer).
        let mut d: Vec<Real> = (1..n).map(|i| cps[i] - cps[i - 1]).collect();
        let med_d = median(&mut d);
        for x in &mut d {
            *x = (*x - med_d).abs();
        }
        let mad = median(&mut d) * MAD_TO_SD;
        let med_z = median(&mut cps.clone());
        let want = (0.5 * mad * mad - reading_variance(med_z, 2e-5, 1.0, 0.0)).max(0.0);
        assert!(want > 100.0, "{want}");
        assert_eq!(by_passes.to_bits(), want.to_bits());
    }
    use radloc_core::physics::{dead_time, expected_rate};
    use radloc_core::rng::{Stream, stream_rng};
    use radloc_core::scenario::Scenario;
    use rand_distr::{Distribution, StandardNormal};

    fn config(variation: Real) -> RefineConfig {
        let s = Scenario::load(None, &[]).unwrap();
        let mut c = RefineConfig::from_scenario(&s);
        c.background_variation = variation;
        c
    }

    /// Readings on a 0.5 m lawn-mower grid over the reference site: the
    /// detected rate of `sources` over `bg`, plus `noise` × the counting sd
    /// (0 for noiseless data).
    fn readings(
        cfg: &RefineConfig,
        bg: Real,
        sources: &[Source],
        noise: Real,
        seed: u64,
    ) -> Vec<Measurement> {
        let mut rng = stream_rng(seed, 0, Stream::Detector);
        let (min, max) = cfg.region.bbox();
        let mut out = Vec::new();
        let mut y = min.y + 0.25;
        while y < max.y {
            let mut x = min.x + 0.25;
            while x < max.x {
                let p = Point::new(x, y);
                if cfg.region.is_free(p) {
                    let lam = expected_rate(p, bg, sources, cfg.height);
                    let sd = reading_variance(lam, cfg.dead_time, cfg.sample_period, 0.0).sqrt();
                    let e: Real = StandardNormal.sample(&mut rng);
                    out.push(Measurement {
                        t: out.len() as Real,
                        x,
                        y,
                        heading: None,
                        cps: (dead_time(lam, cfg.dead_time) + noise * sd * e).max(0.0),
                    });
                }
                x += 0.5;
            }
            y += 0.5;
        }
        out
    }

    #[test]
    fn reading_variance_by_hand() {
        // 500 cps, τ = 20 µs, Δt = 1 s: 500·e^(−0.01)·(1 − 0.02·e^(−0.01))
        // = 495.0249·0.9801990 = 485.2228, plus a white 100 cps².
        let v = reading_variance(500.0, 2e-5, 1.0, 100.0);
        assert!((v - 585.2228).abs() < 1e-3, "{v}");
        // Over Δt = 0.5 s the count variance is halved, the rate's doubled.
        let v2 = reading_variance(500.0, 2e-5, 0.5, 0.0);
        assert!((v2 - 2.0 * 485.2228).abs() < 2e-3, "{v2}");
    }

    #[test]
    fn white_noise_of_constant_and_noisy_series() {
        let flat: Vec<Measurement> = (0..100)
            .map(|k| Measurement {
                t: k as Real,
                x: k as Real,
                y: 0.0,
                heading: None,
                cps: 500.0,
            })
            .collect();
        assert_eq!(white_noise_variance(&flat, 2e-5, 1.0), 0.0);
        // Counting noise (485.2 cps²) plus a white 50 cps (2500 cps²): the
        // estimate from 20 000 readings is within 10 % (about four of its
        // standard errors).
        let mut rng = stream_rng(3, 0, Stream::Detector);
        let sd = (485.2228 + 2500.0f64).sqrt();
        let noisy: Vec<Measurement> = (0..20_000)
            .map(|k| {
                let e: Real = StandardNormal.sample(&mut rng);
                Measurement {
                    cps: 500.0 + sd * e,
                    ..flat[k % 100]
                }
            })
            .collect();
        let w = white_noise_variance(&noisy, 2e-5, 1.0);
        assert!((w - 2500.0).abs() < 250.0, "{w}");
    }

    /// An 8000 cps source at (12, 7) over 480 cps, read with noise `seed`.
    fn one_strong_source(seed: u64) -> (RefineConfig, [Source; 1], Vec<Measurement>) {
        let cfg = config(65.0);
        let truth = [Source {
            x: 12.0,
            y: 7.0,
            intensity: 8000.0,
        }];
        let ms = readings(&cfg, 480.0, &truth, 1.0, seed);
        (cfg, truth, ms)
    }

    #[test]
    fn a_source_handed_over_to_its_neighbour() {
        // One 8000 cps source fitted as one, then as two parts of it at its
        // point (a third and two thirds): the same model. Handing either
        // part over gives the one-source model; removing either costs
        // nothing (here the refit without it gets there too: the recorded
        // survey below is a case where it does not).
        let (cfg, truth, ms) = one_strong_source(3);
        let pr = Problem::new(&cfg, &ms);
        let one = pr.fit(pr.start(480.0, &truth), 100);
        let (x, y, q) = one.params.source(0);
        let mut two = one.params.without(0);
        for part in [q / 3.0, 2.0 * q / 3.0] {
            two.push_source(Source {
                x,
                y,
                intensity: part,
            });
        }
        let two = pr.fit(two, 100);
        assert!(
            (two.objective - one.objective).abs() < 1e-3,
            "{} {}",
            two.objective,
            one.objective
        );
        for j in 0..2 {
            let handed = two.params.handed_over(j, TRANSFER_RADIUS).unwrap();
            assert_eq!(handed.sources(), 1);
            assert!((handed.source(0).2 - q).abs() < 1e-6 * q);
        }
        assert!(
            one.params.handed_over(0, TRANSFER_RADIUS).is_none(),
            "no neighbour"
        );
        assert_eq!(pr.removal_starts(&one.params, 0).len(), 1);
        assert_eq!(pr.removal_starts(&two.params, 1).len(), 2);
        for r in pr.removals(&two) {
            assert!((r.objective - two.objective).abs() < 0.5);
        }
    }

    #[test]
    fn a_removal_beside_a_coincident_source_is_refitted_from_their_sum() {
        // The readings of a sweep survey of a generated site (campaign run
        // 4432) whose refinement ended with two sources at one point, S2
        // (8.39, 6.41), 4319 cps: 1426 + 2854 cps, the robot passing over
        // them (the counter paralysed). From the model without one part
        // alone, the refit ends hundreds of nats worse than the model
        // itself; with the part handed to the other it costs nothing.
        let site = radloc_core::scenario::generate::generate(
            4432,
            &[
                "planner.kind=\"sweep\"".into(),
                "survey.stop=\"detection\"".into(),
            ],
        )
        .unwrap();
        let cfg = RefineConfig::from_scenario(&site);
        let ms: Vec<Measurement> = include_str!("../tests/data/coincident-pair.csv")
            .lines()
            .skip(1)
            .map(|l| {
                let v: Vec<Real> = l.split(',').map(|f| f.parse().unwrap()).collect();
                Measurement {
                    t: v[0],
                    x: v[1],
                    y: v[2],
                    heading: Some(v[3]),
                    cps: v[4],
                }
            })
            .collect();
        assert_eq!(ms.len(), 265);
        let pr = Problem::with_white_variance(&cfg, &ms, 95.94 * 95.94);
        let start: Vec<Source> = [
            (12.337, 7.990, 5809.0),
            (8.391, 6.410, 1426.0),
            (8.391, 6.410, 2854.0),
            (8.968, 11.624, 4329.0),
            (11.437, 9.679, 3880.0),
            (0.692, 10.734, 4993.0),
        ]
        .iter()
        .map(|&(x, y, intensity)| Source { x, y, intensity })
        .collect();
        let f = pr.fit(pr.start(711.0, &start), 100);
        let (x1, y1, _) = f.params.source(1);
        let (x2, y2, _) = f.params.source(2);
        assert!(Point::new(x1, y1).dist(Point::new(x2, y2)) < 0.01);
        let plain: Vec<Real> = [1, 2]
            .iter()
            .map(|&j| pr.fit(f.params.without(j), 100).objective - f.objective)
            .collect();
        let removals = pr.removals(&f);
        let gains: Vec<Real> = [1, 2]
            .iter()
            .map(|&j| removals[j].objective - f.objective)
            .collect();
        assert!(plain.iter().all(|&g| g > 100.0), "plain {plain:?}");
        assert!(
            gains.iter().all(|&g| g.abs() < 1.0),
            "handed over {gains:?}"
        );
    }

    /// `p` with a wavy background field: every bump's weight non-zero.
    fn with_wavy_field(mut p: Params) -> Params {
        for k in 0..p.m {
            p.theta[1 + k] = 3.0 * ((k as Real) * 0.7).sin();
        }
        p
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let (cfg, _, ms) = one_strong_source(1);
        let pr = Problem::with_white_variance(&cfg, &ms, 100.0);
        let p = with_wavy_field(pr.start(
            470.0,
            &[Source {
                x: 11.7,
                y: 7.4,
                intensity: 7000.0,
            }],
        ));
        let ev = pr.evaluated(&p);
        let v = pr.variances(&ev);
        let (_, g) = pr.normal_equations(&p, &ev, &v);
        let objective = |q: &Params| pr.weighted_objective(q, &pr.evaluated(q), &v);
        // g = −∂S/∂θ for S = ½ Σ e²/V + prior.
        let np = p.theta.len();
        for &k in &[0, 1 + p.m / 2, np - 3, np - 2, np - 1] {
            let h = 1e-5 * p.theta[k].abs().max(1.0);
            let (mut a, mut b) = (p.clone(), p.clone());
            a.theta[k] += h;
            b.theta[k] -= h;
            let num = -(objective(&a) - objective(&b)) / (2.0 * h);
            assert!(
                (num - g[k]).abs() <= 1e-4 * num.abs().max(1.0),
                "θ[{k}]: numeric {num}, analytic {}",
                g[k]
            );
        }
    }

    #[test]
    fn sums_by_chunks_are_the_whole_sums_on_any_thread_count() {
        let (cfg, truth, ms) = one_strong_source(2);
        let pr = Problem::with_white_variance(&cfg, &ms, 100.0);
        let p = with_wavy_field(pr.start(470.0, &truth));
        assert!(p.m > 0 && ms.len() > 10 * 97);
        // The rates, by chunks of 97 readings: bit for bit, with and
        // without sources.
        for q in [p.clone(), pr.start(470.0, &[])] {
            let whole = pr.evaluated(&q);
            let mut by = Evaluation::default();
            pr.evaluate_by(&q, &mut by, 97);
            assert_eq!(whole.lam, by.lam);
            assert_eq!(whole.mu, by.mu);
            assert_eq!(whole.dmu, by.dmu);
            assert_eq!(whole.lam.len(), ms.len());
        }
        // A trial's objective without an evaluation, by blocks and chunks
        // that do not divide the readings: the weighted objective, bit
        // for bit (the variances those of another point, as in a trial).
        let other = pr.evaluated(&pr.start(470.0, &[]));
        let v = pr.variances(&other);
        for q in [p.clone(), pr.start(470.0, &[])] {
            let want = pr.weighted_objective(&q, &pr.evaluated(&q), &v);
            for (block, chunk) in [(97, 13), (1000, 1000), (ms.len(), 7)] {
                let got = pr.trial_objective_by(&q, &other, &v, block, chunk);
                assert_eq!(got.to_bits(), want.to_bits(), "{block} / {chunk}");
            }
            assert_eq!(pr.trial_objective(&q, &other, &v).to_bits(), want.to_bits());
        }
        let ev = pr.evaluated(&p);
        let v = pr.variances(&ev);
        // The normal equations by chunks: the whole sums up to round-off.
        let (hw, gw) = pr.normal_equations_by(&p, &ev, &v, usize::MAX);
        let (hc, gc) = pr.normal_equations_by(&p, &ev, &v, 97);
        let (dw, dc) = (hw.to_dense(), hc.to_dense());
        let scale = dw.amax();
        assert!(scale > 0.0);
        assert!(
            (&dw - &dc).amax() <= 1e-12 * scale,
            "{}",
            (&dw - &dc).amax()
        );
        assert!((&gw - &gc).amax() <= 1e-12 * gw.amax());
        // And the same bits on one thread and on two.
        let on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a pool")
                .install(|| pr.normal_equations_by(&p, &ev, &v, 97))
        };
        let ((h1, g1), (h2, g2)) = (on(1), on(2));
        assert_eq!(h1.to_dense(), h2.to_dense());
        assert_eq!(g1, g2);
        assert_eq!(h1.to_dense(), dc);
    }

    #[test]
    fn bump_values_are_the_gaussians_within_the_cutoff() {
        // The reference site (23 × 16 m: y the inner, shorter axis) and a
        // tall strip (8 × 30 m: x inner).
        let mut tall = config(65.0);
        let corners = [(0.0, 0.0), (8.0, 0.0), (8.0, 30.0), (0.0, 30.0)];
        let corners: Vec<Point> = corners.iter().map(|&(x, y)| Point::new(x, y)).collect();
        tall.region = Region::new(&corners, &[]).unwrap();
        for (cfg, x_inner) in [(config(65.0), false), (tall, true)] {
            let ms = readings(&cfg, 500.0, &[], 0.0, 1);
            let basis = Basis::new(&cfg, &ms);
            // A survey's values are stored; computed afresh (as for a
            // long recording) they are the same to the last bit.
            assert!(basis.cache.is_some());
            let mut fresh = Basis::new(&cfg, &ms);
            fresh.cache = None;
            assert_eq!(basis.x_inner, x_inner);
            let w = basis.width;
            let (lo, h) = (basis.lo, basis.h);
            let reach2 = (BASIS_CUTOFF * w).powi(2);
            assert_eq!(basis.nx * basis.ny, basis.len);
            let mut seen = 0;
            let mut widest = 0;
            for (r, m) in ms.iter().enumerate().step_by(7) {
                let mut got = Vec::new();
                basis.for_each(r, m.position(), |k, v| got.push((k, v)));
                let mut computed = Vec::new();
                fresh.for_each(r, m.position(), |k, v| computed.push((k, v)));
                assert_eq!(got, computed, "reading {r}");
                // Every bump of the grid within the cutoff, in increasing
                // order, with its value e^(−d²/(2w²)) to round-off.
                let mut want = Vec::new();
                for j in 0..basis.ny {
                    for i in 0..basis.nx {
                        let d2 = m
                            .position()
                            .dist2(Point::new(lo.x + i as Real * h, lo.y + j as Real * h));
                        if d2 <= reach2 {
                            want.push((basis.index(i, j), (-d2 / (2.0 * w * w)).exp()));
                        }
                    }
                }
                want.sort_by_key(|e| e.0);
                assert_eq!(got.len(), want.len(), "reading {r}");
                for ((k, v), (kw, vw)) in got.iter().zip(&want) {
                    assert_eq!(k, kw);
                    assert!(
                        (v - vw).abs() <= 1e-13 * vw,
                        "reading {r}, bump {k}: {v} vs {vw}"
                    );
                }
                if let (Some(a), Some(b)) = (got.first(), got.last()) {
                    widest = widest.max(b.0 - a.0);
                }
                seen += got.len();
            }
            assert!(seen > 0);
            // The band holds every pair a reading couples, and it spans
            // a few rows of the shorter axis, not of the longer.
            assert!(widest <= basis.bandwidth, "{widest} > {}", basis.bandwidth);
            assert!(basis.bandwidth < WINDOW_MAX * basis.nx.min(basis.ny));
        }
    }

    /// A strong source whose start lies 5 m off (the filter's hypothesis
    /// of a source it has half forgotten) is found. The first fit leaves it
    /// weak, the background field and a few weak sources take its counts,
    /// and the forward step's candidate at it must not be given up because
    /// one of those weak sources fades: with that rule the refinement
    /// ended with ten weak sources about it (log-likelihood about −61 900
    /// against about −5 300).
    #[test]
    fn a_strong_source_started_far_off_is_found() {
        let (cfg, truth, ms) = one_source();
        for (dx, dy) in [(0.0, -5.0), (0.0, 5.0), (5.0, 0.0), (-3.0, 4.0)] {
            let start = [Source {
                x: truth[0].x + dx,
                y: truth[0].y + dy,
                intensity: truth[0].intensity,
            }];
            let r = refine(&cfg, &ms, 500.0, &start).unwrap();
            assert_eq!(
                r.sources.len(),
                1,
                "start off by ({dx}, {dy}): {:?}",
                r.sources
            );
            let s = r.sources[0];
            assert!(
                Point::new(s.x, s.y).dist(Point::new(truth[0].x, truth[0].y)) < 0.01,
                "{s:?}"
            );
            assert!(
                (s.intensity / truth[0].intensity - 1.0).abs() < 0.01,
                "{s:?}"
            );
            assert!(r.log_likelihood > -6000.0, "{}", r.log_likelihood);
        }
    }

    #[test]
    fn coincident_sources_are_merged_into_one() {
        let (cfg, truth, ms) = one_source();
        let pr = Problem::new(&cfg, &ms);
        let half = |dx: Real| Source {
            x: truth[0].x + dx,
            y: truth[0].y,
            intensity: 0.5 * truth[0].intensity,
        };
        // Two halves at one point: one source of the whole intensity.
        let two = pr.fit(pr.start(500.0, &[half(0.0), half(0.0)]), 100);
        let (one, changed) = pr.merge_coincident(two);
        assert!(changed);
        assert_eq!(one.params.sources(), 1);
        let (x, y, q) = one.params.source(0);
        assert!(
            Point::new(x, y).dist(Point::new(12.0, 7.0)) < 0.01,
            "({x}, {y})"
        );
        assert!((q / 8000.0 - 1.0).abs() < 0.02, "{q}");
        // Its covariance exists, so every sd is finite.
        let r = pr.report(one, 12.0, None);
        assert!(r.sources[0].sd_x.is_finite() && r.sources[0].sd_intensity.is_finite());
        assert!(r.background_sd.is_finite());
        // Sources 1 m apart are left as they are.
        let apart = pr.fit(pr.start(500.0, &[half(-0.5), half(0.5)]), 100);
        let k = apart.params.sources();
        let (kept, changed) = pr.merge_coincident(apart);
        assert!(!changed);
        assert_eq!(kept.params.sources(), k);
    }

    /// One 8000 cps source at (12, 7) over 500 cps with a 65 cps field:
    /// noisy readings (seed 4).
    fn one_source() -> (RefineConfig, [Source; 1], Vec<Measurement>) {
        let cfg = config(65.0);
        let truth = [Source {
            x: 12.0,
            y: 7.0,
            intensity: 8000.0,
        }];
        let ms = readings(&cfg, 500.0, &truth, 1.0, 4);
        (cfg, truth, ms)
    }

    #[test]
    fn only_hopeless_candidates_are_given_up() {
        let (cfg, truth, ms) = one_source();
        let pr = Problem::new(&cfg, &ms);
        let threshold = 12.0;
        // From the background alone, the true source is a candidate worth
        // thousands of nats: never given up, and fitted exactly as without
        // a target.
        let none = pr.fit(pr.start(500.0, &[]), 100);
        let real = pr.start(500.0, &truth);
        let kept = pr
            .fit_unless_hopeless(real.clone(), 100, Some(none.objective - threshold), 0)
            .expect("a real source is not given up");
        let full = pr.fit(real, 100);
        assert_eq!(kept.objective, full.objective);
        assert_eq!(kept.params.theta, full.params.theta);
        assert!(none.objective - full.objective > 1000.0);
        // A spurious second source in a quiet corner gains less than the
        // threshold: given up, and the full fit agrees it is rejected.
        let mut spurious = full.params.clone();
        spurious.push_source(Source {
            x: 4.0,
            y: 12.0,
            intensity: 60.0,
        });
        let target = full.objective - threshold;
        assert!(
            pr.fit_unless_hopeless(spurious.clone(), 100, Some(target), full.params.sources())
                .is_none()
        );
        let done = pr.fit(spurious, 100);
        assert!(full.objective - done.objective < threshold);
        // A target the fit already meets is never hopeless.
        let easy = pr.fit_unless_hopeless(pr.start(500.0, &truth), 100, Some(none.objective), 0);
        assert!(easy.is_some());
    }

    #[test]
    fn a_fit_given_up_and_resumed_is_the_fit_never_given_up() {
        let (cfg, truth, ms) = one_source();
        let pr = Problem::new(&cfg, &ms);
        let threshold = 12.0;
        let full = pr.fit(pr.start(500.0, &truth), 100);
        let mut spurious = full.params.clone();
        spurious.push_source(Source {
            x: 4.0,
            y: 12.0,
            intensity: 60.0,
        });
        // A spurious source that cannot gain the threshold, and the
        // removal of the true one, which costs thousands of nats: both
        // given up, then finished exactly as the fits never tested.
        for (p, target) in [
            (spurious, full.objective - threshold),
            (full.params.without(0), full.objective + threshold),
        ] {
            let give_up = GiveUp {
                target,
                faint: None,
                within: usize::MAX,
            };
            let Err(st) = pr.run(pr.begin(p.clone()), 100, Some(give_up)) else {
                panic!("not given up");
            };
            assert!(st.iterations >= 1 && st.pending.is_some());
            // Put aside without its per-reading buffers.
            assert!(st.shelved && st.v.is_empty() && st.ev.mu.is_empty());
            let resumed = pr.resume(st, 100);
            let never = pr.fit(p, 100);
            assert_eq!(resumed.objective.to_bits(), never.objective.to_bits());
            assert_eq!(resumed.params.theta, never.params.theta);
            // Rightly given up: the finished fit misses the target.
            assert!(never.objective > target, "{} {target}", never.objective);
        }
    }

    #[test]
    fn a_later_split_candidate_must_beat_the_best_by_the_margin() {
        let (cfg, truth, ms) = one_source();
        let pr = Problem::new(&cfg, &ms);
        let threshold = 12.0;
        let good = pr.fit(pr.start(500.0, &truth), 100);
        // The model before the split, far worse than the candidate.
        let before = Fit {
            objective: good.objective + 100.0,
            ..good.clone()
        };
        // The best candidate so far, worse than the one considered (which
        // fits to `good`) by less, then by more, than the margin.
        for (worse_by, replaced) in [(SPLIT_MARGIN - 1.0, false), (SPLIT_MARGIN + 1.0, true)] {
            let first = Fit {
                objective: good.objective + worse_by,
                ..good.clone()
            };
            let mut best = Some(first.clone());
            pr.consider(good.params.clone(), &before, threshold, false, &mut best);
            let best = best.expect("a best candidate");
            assert_eq!(
                best.objective.to_bits() != first.objective.to_bits(),
                replaced
            );
            if replaced {
                assert!((best.objective - good.objective).abs() < 1e-6);
            }
            // A forward candidate (more sources) needs no margin: with one
            // source more than `before` it replaces any worse best.
            let mut smaller = before.clone();
            smaller.params = good.params.without(0);
            let mut best = Some(first.clone());
            pr.consider(good.params.clone(), &smaller, threshold, true, &mut best);
            let best = best.expect("a best candidate");
            assert!((best.objective - good.objective).abs() < 1e-6);
        }
    }

    #[test]
    fn noiseless_data_are_fitted_exactly() {
        let cfg = config(0.0);
        let truth = [Source {
            x: 12.0,
            y: 7.0,
            intensity: 10_000.0,
        }];
        let ms = readings(&cfg, 500.0, &truth, 0.0, 1);
        let pr = Problem::with_white_variance(&cfg, &ms, 0.0);
        let f = pr.fit_from(
            450.0,
            &[Source {
                x: 11.0,
                y: 6.0,
                intensity: 5000.0,
            }],
        );
        let s = f.sources[0];
        assert!(
            (s.x - 12.0).abs() < 1e-4 && (s.y - 7.0).abs() < 1e-4,
            "{s:?}"
        );
        assert!((s.intensity / 10_000.0 - 1.0).abs() < 1e-5, "{s:?}");
        assert!((f.background - 500.0).abs() < 1e-3, "{}", f.background);
    }

    /// The reference site's S1 and S3.
    fn s1_and_s3() -> [Source; 2] {
        [
            Source {
                x: 12.5,
                y: 6.5,
                intensity: 19_000.0,
            },
            Source {
                x: 6.0,
                y: 10.3,
                intensity: 1_380.0,
            },
        ]
    }

    #[test]
    fn selection_finds_both_sources_from_nothing_and_drops_extras() {
        let cfg = config(65.0);
        let truth = s1_and_s3();
        let ms = readings(&cfg, 500.0, &truth, 1.0, 2);
        let check = |r: &Refined| {
            assert_eq!(r.sources.len(), 2, "{:?}", r.sources);
            for t in &truth {
                let near = r
                    .sources
                    .iter()
                    .find(|s| Point::new(s.x, s.y).dist(Point::new(t.x, t.y)) < 0.3)
                    .unwrap_or_else(|| panic!("no source near {t:?}: {:?}", r.sources));
                assert!(near.valid);
                // Within four standard deviations of the truth.
                assert!(
                    (near.intensity - t.intensity).abs() < 4.0 * near.sd_intensity,
                    "{near:?}"
                );
                assert!(near.sd_intensity > 0.0 && near.sd_x > 0.0);
            }
            assert!(
                (r.background - 500.0).abs() < 4.0 * r.background_sd,
                "{r:?}"
            );
        };
        let none = Problem::new(&cfg, &ms).refine(600.0, &[]);
        check(&none);
        let extras = [
            Source {
                x: 12.3,
                y: 6.6,
                intensity: 10_000.0,
            },
            Source {
                x: 12.7,
                y: 6.4,
                intensity: 9_000.0,
            },
            Source {
                x: 20.0,
                y: 4.0,
                intensity: 3_000.0,
            },
            Source {
                x: 8.0,
                y: 13.0,
                intensity: 500.0,
            },
        ];
        let crowded = Problem::new(&cfg, &ms).refine(400.0, &extras);
        check(&crowded);
    }

    /// [`Problem::profile_grid`] at `p`.
    fn profile_at(pr: &Problem, p: &Params) -> ProfileGrid {
        let ev = pr.evaluated(p);
        let v = pr.variances(&ev);
        pr.profile_grid(p, &ev.into_field(), &v).unwrap()
    }

    #[test]
    fn profiled_share_without_a_field_by_hand() {
        // No background field: only b₀ is profiled out. Three readings at
        // the same rate (so the same dμ/dλ and V), 1, 2 and 3 m from a
        // grid point, D = 1 m: q = 1/(d² + 1) = 1/2, 1/5, 1/10, and
        // r = 1 − (Σq)² / (3 Σq²) = 1 − 0.64 / 0.9 = 13/45.
        let mut cfg = config(0.0);
        cfg.height = 1.0;
        let (min, _) = cfg.region.bbox();
        let step = (cfg.region.area() / PROFILE_POINTS as Real).sqrt().max(1.0);
        let c = Point::new(min.x + 2.0 * step, min.y + 3.0 * step);
        let ms: Vec<Measurement> = [(1.0, 0.0), (0.0, 2.0), (3.0, 0.0)]
            .iter()
            .enumerate()
            .map(|(k, &(dx, dy))| Measurement {
                t: k as Real,
                x: c.x + dx,
                y: c.y + dy,
                heading: None,
                cps: 500.0,
            })
            .collect();
        let pr = Problem::with_white_variance(&cfg, &ms, 0.0);
        let r = profile_at(&pr, &pr.start(500.0, &[])).at(c);
        assert!((r - 13.0 / 45.0).abs() < 1e-12, "{r}");
    }

    #[test]
    fn a_long_record_is_profiled_from_a_sample() {
        // Every reading twice in a row: every second one, weighted twice,
        // gives the same sums, so the sampled shares are the whole
        // record's.
        let cfg = config(65.0);
        let truth = [Source {
            x: 12.5,
            y: 6.5,
            intensity: 19_000.0,
        }];
        let once = readings(&cfg, 500.0, &truth, 1.0, 3);
        let ms: Vec<Measurement> = once.iter().flat_map(|m| [*m, *m]).collect();
        let mut pr = Problem::with_white_variance(&cfg, &ms, 25.0);
        let p = pr.start(500.0, &truth);
        let whole = profile_at(&pr, &p);
        pr.profile_readings = once.len();
        let sampled = profile_at(&pr, &p);
        assert!(whole.ratio.iter().any(|&r| r < 0.9));
        for (a, b) in whole.ratio.iter().zip(&sampled.ratio) {
            assert!((a - b).abs() < 1e-9, "{a} against {b}");
        }
    }

    #[test]
    fn a_long_record_keeps_no_columns_and_refines_the_same() {
        // Two sources and a hill of background, noisy readings: refined
        // with every evaluation's columns, and with none (each reading's
        // rates made again where used, as over a long recording) and the
        // scan by blocks of 12 readings: the same refinement, bit for bit.
        let cfg = config(65.0);
        let truth = s1_and_s3();
        let ms = readings(&cfg, 500.0, &truth, 1.0, 7);
        assert!(ms.len() % 12 != 0 && ms.len() > 100);
        let start = [Source {
            x: 12.0,
            y: 6.0,
            intensity: 15_000.0,
        }];
        let kept = Problem::with_white_variance(&cfg, &ms, 25.0);
        let mut made = Problem::with_white_variance(&cfg, &ms, 25.0);
        made.stream_min = 0;
        made.scan_block = 12;
        let p = kept.start(480.0, &start);
        assert_eq!(made.evaluated(&p).mu.len(), 0);
        assert_eq!(kept.evaluated(&p).mu.len(), ms.len());
        let a = kept.refine(480.0, &start);
        let b = made.refine(480.0, &start);
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
        assert_eq!(a.valid_sources().count(), 2, "{a:?}");
    }

    #[test]
    fn a_close_pair_fitted_as_one_is_split() {
        let cfg = config(65.0);
        let truth = [
            Source {
                x: 11.25,
                y: 6.5,
                intensity: 15_000.0,
            },
            Source {
                x: 13.75,
                y: 6.5,
                intensity: 9_000.0,
            },
        ];
        for t in &truth {
            assert!(cfg.region.is_free(Point::new(t.x, t.y)));
        }
        let ms = readings(&cfg, 500.0, &truth, 1.0, 5);
        let pr = Problem::new(&cfg, &ms);
        let merged = [Source {
            x: 12.2,
            y: 6.6,
            intensity: 24_000.0,
        }];
        let one = pr.fit(pr.start(500.0, &merged), 100);
        let threshold = (1.5 * (ms.len() as Real).ln()).max(cfg.min_gain);
        let split = pr
            .best_split(&one, threshold)
            .expect("the merged fit misfits the pair");
        assert_eq!(split.params.sources(), 2);
        assert!(one.objective - split.objective > threshold);
        for t in &truth {
            assert!(
                (0..2).any(|j| {
                    let (x, y, _) = split.params.source(j);
                    Point::new(x, y).dist(Point::new(t.x, t.y)) < 0.2
                }),
                "no source near {t:?}: {:?}",
                split.params
            );
        }
        // And the whole refinement from the merged hypothesis ends with
        // the pair; a well-fitted source is not split.
        let both = pr.fit(pr.start(500.0, &truth), 100);
        assert!(pr.best_split(&both, threshold).is_none());
        let r = pr.refine(500.0, &merged);
        assert_eq!(r.sources.len(), 2, "{:?}", r.sources);
    }

    #[test]
    fn no_source_data_give_no_source() {
        let cfg = config(65.0);
        for seed in 0..5 {
            let ms = readings(&cfg, 500.0, &[], 1.0, 10 + seed);
            let r = Problem::new(&cfg, &ms).refine(
                500.0,
                &[Source {
                    x: 10.0,
                    y: 8.0,
                    intensity: 2000.0,
                }],
            );
            assert!(r.sources.is_empty(), "seed {seed}: {:?}", r.sources);
            assert!((r.background - 500.0).abs() < 4.0 * r.background_sd);
        }
    }

    #[test]
    fn empty_or_bad_readings_give_none_and_no_nan() {
        let cfg = config(65.0);
        assert!(refine(&cfg, &[], 500.0, &[]).is_none());
        let bad = [Measurement {
            t: 0.0,
            x: Real::NAN,
            y: 1.0,
            heading: None,
            cps: 5.0,
        }];
        assert!(refine(&cfg, &bad, 500.0, &[]).is_none());
        // Three readings: too few to say much, but finite.
        let few: Vec<Measurement> = (0..3)
            .map(|k| Measurement {
                t: k as Real,
                x: 5.0 + k as Real,
                y: 5.0,
                heading: None,
                cps: 1e9,
            })
            .collect();
        let r = refine(
            &cfg,
            &few,
            500.0,
            &[Source {
                x: 6.0,
                y: 5.0,
                intensity: 1e12,
            }],
        )
        .unwrap();
        assert!(r.background.is_finite() && r.log_likelihood.is_finite());
        for s in &r.sources {
            assert!(s.x.is_finite() && s.y.is_finite() && s.intensity.is_finite());
        }
    }
}
