//! The planner's kernels in single precision: the curiosity of §5.5 (the
//! weighted mean and standard deviation of λ' over the particles at a
//! point, eq. 14) and the entropy after a hypothetical reading of §5.4.
//!
//! The filter itself works in double precision. The planner only ranks
//! cells and candidate actions with these numbers, so they are computed on
//! an f32 copy of the particles and weights ([`View32`]), made once per
//! decision, eight particles at a time: the division of eq. 6 becomes the
//! hardware reciprocal estimate and one Newton step (about 2⁻²² relative),
//! and the exponential and logarithm of eqs. 7-8 cost a fraction of their
//! f64 versions. Errors, measured by the tests against the f64 reference
//! ([`ParticleFilter::detected_rate_spread`],
//! [`ParticleFilter::entropy_after`]): a mean rate to 1e-5 relative, a
//! spread to 1e-4, an entropy to 1e-5 nats for readings up to 10⁴ cps and
//! to 1e-3 nats for a reading of 4·10⁵ cps, far beyond every particle's
//! λ'. The spread comes from two
//! passes (about the mean), so a spread far below the mean (a cell far
//! from every hypothesis, where λ' is the background) loses nothing to
//! cancellation; the entropy's log weights are summed in f64 and only
//! their differences from the maximum are rounded to f32.
//!
//! Coordinates are relative to the centre of the region's bounding box
//! ([`View32::origin`]): the offset is subtracted in f64 from every particle
//! position when the view is loaded and from every query point, and only
//! the difference is rounded to f32. Raw projected coordinates would not
//! do: at a UTM northing of 5 500 000 m an f32 resolves half a metre, at an
//! easting of 500 000 m three centimetres. Relative to the centre a 100 m
//! site is resolved to a few micrometres wherever it lies, and the errors
//! above hold for a site placed at (500 000, 5 500 000) as at the origin
//! (tested).
//!
//! Without AVX2 `wide` runs the same arithmetic on narrower registers; the
//! results are reproducible for a given build.

use crate::ParticleFilter;
use radloc_core::math::{Point, Real};
use radloc_core::physics::{LN_2PI, RATE_FLOOR};
use wide::{f32x8, i32x8};

const LANES: usize = 8;

/// e^x for x ≤ 0 (any x is accepted: above 0 the result is e^x as long as
/// it is finite; below −87 it is e^−87 ≈ 1.6e-38 rather than 0; NaN gives
/// e^−87). Range reduction by ln 2 and the degree-7 Taylor polynomial of
/// e^f on |f| ≤ ln2/2 (2e-7 relative), without the special-case selects of
/// `wide`'s general `exp`.
#[inline(always)]
pub fn exp_f32x8(x: f32x8) -> f32x8 {
    let x = x.fast_max(f32x8::splat(-87.0)).fast_min(f32x8::splat(88.0));
    let k = (x * f32x8::splat(std::f32::consts::LOG2_E)).round_ties_even();
    // ln 2 = 0.693359375 − 2.12194440e-4 (the first part exact in f32).
    let f = k.mul_neg_add(f32x8::splat(0.693_359_4), x);
    let f = k.mul_neg_add(f32x8::splat(-2.121_944_4e-4), f);
    let c = |v: f32| f32x8::splat(v);
    let p = c(1.0 / 5040.0)
        .mul_add(f, c(1.0 / 720.0))
        .mul_add(f, c(1.0 / 120.0))
        .mul_add(f, c(1.0 / 24.0))
        .mul_add(f, c(1.0 / 6.0))
        .mul_add(f, c(0.5))
        .mul_add(f, c(1.0))
        .mul_add(f, c(1.0));
    // 2^k for k in −126..=127: the exponent field.
    let bits: i32x8 = (k.round_int() + i32x8::splat(127)) << 23;
    p * wide::bytemuck::cast::<i32x8, f32x8>(bits)
}

/// An f32 copy of a filter's particles and weights for the planner's
/// kernels (see the [module](self) docs); reused from decision to decision
/// so that nothing is allocated once it has grown.
#[derive(Debug, Clone, Default)]
pub struct View32 {
    /// Chunks of eight particles (N rounded up).
    chunks: usize,
    /// Chunks that slot j visits (the particles with more than j sources).
    slot_chunks: Vec<usize>,
    x: Vec<f32x8>,
    y: Vec<f32x8>,
    l: Vec<f32x8>,
    bg: Vec<f32x8>,
    w: Vec<f32x8>,
    /// log w (f64, N rounded up to a multiple of eight); −∞ past N.
    lw: Vec<Real>,
    /// The entropy's log weights after the hypothetical reading (f64).
    d: Vec<Real>,
    buf: Vec<f32x8>,
    /// Subtracted from every position before it is rounded to f32.
    origin: Point,
    height: Real,
    tau: Real,
    /// The log kernel's constant and 1/(2κ/Δt) (eq. 8).
    c0: Real,
    inv2k: Real,
    /// The reading's variance (`filter.kernel = "reading"`).
    reading: bool,
}

/// `src` (f64) minus `off` into `dst` (f32, eight per element); lanes past
/// `src` get `fill`.
fn pack(src: &[Real], off: Real, dst: &mut [f32x8], fill: f32) {
    let mut it = src.chunks_exact(LANES);
    let mut d = dst.iter_mut();
    for (s, o) in (&mut it).zip(&mut d) {
        *o = f32x8::from([
            (s[0] - off) as f32,
            (s[1] - off) as f32,
            (s[2] - off) as f32,
            (s[3] - off) as f32,
            (s[4] - off) as f32,
            (s[5] - off) as f32,
            (s[6] - off) as f32,
            (s[7] - off) as f32,
        ]);
    }
    let rest = it.remainder();
    if !rest.is_empty()
        && let Some(o) = d.next()
    {
        let mut a = [fill; LANES];
        for (ai, &si) in a.iter_mut().zip(rest) {
            *ai = (si - off) as f32;
        }
        *o = f32x8::from(a);
    }
}

impl View32 {
    /// A view of `pf` (see [`Self::load`]).
    pub fn of(pf: &ParticleFilter) -> Self {
        let mut v = Self::default();
        v.load(pf);
        v
    }

    /// The point subtracted from every position before it is rounded to
    /// f32: the centre of the region's bounding box (module docs).
    pub fn origin(&self) -> Point {
        self.origin
    }

    /// Copies the filter's current particles and weights; call it again
    /// after the filter has stepped.
    pub fn load(&mut self, pf: &ParticleFilter) {
        let ps = pf.particles();
        let cfg = pf.config();
        let (lo, hi) = cfg.region.bbox();
        self.origin = Point::new(0.5 * (lo.x + hi.x), 0.5 * (lo.y + hi.y));
        let o = self.origin;
        let n = ps.len();
        let nc = n.div_ceil(LANES);
        let slots = ps.max_count();
        self.chunks = nc;
        self.height = cfg.height;
        self.tau = cfg.dead_time;
        let kappa_dt = cfg.params.kappa / cfg.sample_period;
        self.c0 = -0.5 * (LN_2PI + kappa_dt.ln());
        self.inv2k = 0.5 / kappa_dt;
        self.reading = cfg.params.kernel_form() == radloc_core::scenario::KernelForm::Reading;
        self.slot_chunks.clear();
        self.slot_chunks
            .extend((0..slots).map(|j| ps.slot_len(j).div_ceil(LANES)));
        let zero = f32x8::splat(0.0);
        for v in [&mut self.x, &mut self.y, &mut self.l] {
            v.resize(nc * slots, zero);
        }
        for v in [&mut self.bg, &mut self.w, &mut self.buf] {
            v.resize(nc, zero);
        }
        self.lw.clear();
        self.lw.extend_from_slice(pf.log_weights());
        self.lw.resize(nc * LANES, Real::NEG_INFINITY);
        self.d.resize(nc * LANES, 0.0);
        pack(&ps.bg, 0.0, &mut self.bg, 0.0);
        pack(pf.weights(), 0.0, &mut self.w, 0.0);
        for j in 0..slots {
            let m = ps.slot_len(j);
            let src = j * n..j * n + m;
            let dst = j * nc..j * nc + m.div_ceil(LANES);
            pack(&ps.sx[src.clone()], o.x, &mut self.x[dst.clone()], 0.0);
            pack(&ps.sy[src.clone()], o.y, &mut self.y[dst.clone()], 0.0);
            // Particles past m in the last chunk have no source j: their
            // lanes get intensity 0 (as unused slots hold).
            pack(&ps.sl[src], 0.0, &mut self.l[dst], 0.0);
        }
    }

    /// Expected detected rate λ' of every particle at `p` into `buf`.
    fn detected_rates(&mut self, p: Point) {
        let nc = self.chunks;
        let (px, py) = (
            f32x8::splat((p.x - self.origin.x) as f32),
            f32x8::splat((p.y - self.origin.y) as f32),
        );
        let h2 = f32x8::splat((self.height * self.height) as f32);
        let two = f32x8::splat(2.0);
        self.buf.copy_from_slice(&self.bg);
        for (j, &cj) in self.slot_chunks.iter().enumerate() {
            let base = j * nc;
            let (xs, ys, ls) = (
                &self.x[base..base + cj],
                &self.y[base..base + cj],
                &self.l[base..base + cj],
            );
            for (((r, &x), &y), &l) in self.buf[..cj].iter_mut().zip(xs).zip(ys).zip(ls) {
                let dx = x - px;
                let dy = y - py;
                let d = dx.mul_add(dx, dy.mul_add(dy, h2));
                let e = d.recip();
                let e = e * d.mul_neg_add(e, two);
                *r = l.mul_add(e, *r);
            }
        }
        let ntau = f32x8::splat(-self.tau as f32);
        let floor = f32x8::splat(RATE_FLOOR as f32);
        for r in self.buf.iter_mut() {
            let l = *r;
            *r = (l * exp_f32x8(l * ntau)).fast_max(floor);
        }
    }

    /// (weighted mean, weighted sd) over the particles of λ' at `p` (cps):
    /// the curiosity of a cell centred at `p` is the sd.
    pub fn spread_at(&mut self, p: Point) -> (Real, Real) {
        self.detected_rates(p);
        let (mut sw, mut s1) = (f32x8::splat(0.0), f32x8::splat(0.0));
        for (&r, &w) in self.buf.iter().zip(&self.w) {
            sw += w;
            s1 = w.mul_add(r, s1);
        }
        let sw = sw.reduce_add() as Real;
        if sw <= 0.0 || !sw.is_finite() {
            return (0.0, 0.0);
        }
        let mean = s1.reduce_add() as Real / sw;
        let m8 = f32x8::splat(mean as f32);
        let mut s2 = f32x8::splat(0.0);
        for (&r, &w) in self.buf.iter().zip(&self.w) {
            let d = r - m8;
            s2 = (w * d).mul_add(d, s2);
        }
        let var = s2.reduce_add() as Real / sw;
        (mean, var.max(0.0).sqrt())
    }

    /// Entropy −Σ w ln w (nats) of the weights after a hypothetical
    /// reading `nu` (cps) at `p`, on top of the current weights (§5.4).
    ///
    /// The rates and ln λ' are f32; the log weights d_i = log w_i + log
    /// kernel_i are summed in f64, because the kernel's squared error term
    /// can reach 10⁶ nats and more (a reading far from a particle's λ')
    /// where f32 would keep no fraction; d_i − max d is then exponentiated
    /// in f32.
    pub fn entropy_after(&mut self, p: Point, nu: Real) -> Real {
        use wide::f64x4;
        self.detected_rates(p);
        let t = crate::simd::KernelTerm::new(nu, self.tau, self.c0, self.inv2k, self.reading);
        let (nu4, c04, k4, half) = (
            f64x4::splat(nu),
            f64x4::splat(t.c),
            f64x4::splat(t.k),
            f64x4::splat(0.5),
        );
        let mut mx = f64x4::splat(Real::NEG_INFINITY);
        for ((r, lw), d) in self
            .buf
            .iter()
            .zip(self.lw.chunks_exact(LANES))
            .zip(self.d.chunks_exact_mut(LANES))
        {
            let ld = r.to_array();
            let ln = r.ln().to_array();
            for h in 0..2 {
                let q = |a: &[f32; LANES]| {
                    f64x4::from([
                        a[4 * h] as Real,
                        a[4 * h + 1] as Real,
                        a[4 * h + 2] as Real,
                        a[4 * h + 3] as Real,
                    ])
                };
                let (l, lnl) = (q(&ld), q(&ln));
                let w = f64x4::from([lw[4 * h], lw[4 * h + 1], lw[4 * h + 2], lw[4 * h + 3]]);
                let e = nu4 - l;
                let v = if self.reading {
                    w + c04 - e * e * k4
                } else {
                    w + c04 - half * lnl - e * e * k4 / l
                };
                mx = mx.max(v);
                d[4 * h..4 * h + 4].copy_from_slice(&v.to_array());
            }
        }
        let m = mx
            .to_array()
            .into_iter()
            .fold(Real::NEG_INFINITY, Real::max);
        if !m.is_finite() {
            return 0.0;
        }
        let (mut s, mut sl) = (f32x8::splat(0.0), f32x8::splat(0.0));
        for d in self.d.chunks_exact(LANES) {
            // Lanes past N hold −∞: clamped to e^−87 like any weight that far
            // below the maximum.
            let mut a = [0.0f32; LANES];
            for (ai, &di) in a.iter_mut().zip(d) {
                *ai = ((di - m).max(-87.0)) as f32;
            }
            let dm = f32x8::from(a);
            let e = exp_f32x8(dm);
            s += e;
            sl = e.mul_add(dm, sl);
        }
        let (s, sl) = (s.reduce_add() as Real, sl.reduce_add() as Real);
        // w_i = e_i / s, ln w_i = d_i − ln s: H = ln s − Σ e_i d_i / s.
        (s.ln() - sl / s).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FilterConfig;
    use radloc_core::measurement::Measurement;
    use radloc_core::physics::Source;
    use radloc_core::rng::{Stream, stream_rng};
    use radloc_core::scenario::Scenario;

    /// A site placed where projected coordinates put it: UTM-like
    /// easting and northing of the reference site's frame origin.
    const FAR: Point = Point::new(500_000.0, 5_500_000.0);

    /// `--set` options that move the reference site (region and sources)
    /// by `d`.
    fn moved_by(d: Point) -> Vec<String> {
        let s = Scenario::reference_site();
        let pt = |p: &Point| format!("[{:?}, {:?}]", p.x + d.x, p.y + d.y);
        let ring = |r: &[Point]| format!("[{}]", r.iter().map(pt).collect::<Vec<_>>().join(", "));
        let obstacles: Vec<String> = s.region.obstacles().iter().map(|o| ring(o)).collect();
        let sources: Vec<String> = s
            .sources
            .iter()
            .map(|t| {
                format!(
                    "{{label = {:?}, position = {}, intensity = {:?}}}",
                    t.label,
                    pt(&t.position),
                    t.intensity
                )
            })
            .collect();
        vec![
            format!("region.boundary={}", ring(s.region.boundary())),
            format!("region.obstacles=[{}]", obstacles.join(", ")),
            format!("sources=[{}]", sources.join(", ")),
        ]
    }

    /// The reference site moved by `d`, with `n` particles.
    fn site_at(n: usize, d: Point) -> Scenario {
        let mut set = vec![format!("filter.particles={n}")];
        if d != Point::new(0.0, 0.0) {
            set.extend(moved_by(d));
        }
        Scenario::load(None, &set).unwrap()
    }

    fn filter_at(n: usize, readings: &[(Real, Real, Real)], d: Point) -> ParticleFilter {
        let s = site_at(n, d);
        let mut pf = ParticleFilter::new(
            FilterConfig::from_scenario(&s),
            stream_rng(7, 0, Stream::Filter),
        );
        for (k, &(x, y, cps)) in readings.iter().enumerate() {
            pf.step(&Measurement {
                t: k as Real,
                x: x + d.x,
                y: y + d.y,
                heading: None,
                cps,
            })
            .unwrap();
        }
        pf
    }

    fn filter(n: usize, readings: &[(Real, Real, Real)]) -> ParticleFilter {
        filter_at(n, readings, Point::new(0.0, 0.0))
    }

    /// Readings near a strong source at (12.5, 6.5) (+ `d`): unequal
    /// weights, resampled and sorted by count.
    fn converged_at(n: usize, d: Point) -> ParticleFilter {
        let rd: Vec<(Real, Real, Real)> = (0..40)
            .map(|k| {
                let x = 8.0 + 0.2 * k as Real;
                let d2 = (x - 12.5).powi(2) + 0.25 + 0.25;
                (x, 6.0, 500.0 + 19000.0 / d2)
            })
            .collect();
        filter_at(n, &rd, d)
    }

    fn converged(n: usize) -> ParticleFilter {
        converged_at(n, Point::new(0.0, 0.0))
    }

    fn grid_at(d: Point) -> Vec<Point> {
        (0..29)
            .map(|k| Point::new(1.5 + 0.75 * k as Real + d.x, 1.0 + 0.5 * k as Real + d.y))
            .collect()
    }

    fn grid() -> Vec<Point> {
        grid_at(Point::new(0.0, 0.0))
    }

    fn spreads_agree(pf: &ParticleFilter, points: &[Point]) {
        let mut view = View32::of(pf);
        let mut rates = vec![0.0; pf.weights().len()];
        for &p in points {
            let (m, s) = view.spread_at(p);
            let (m64, s64) = pf.detected_rate_spread(p, &mut rates);
            assert!((m - m64).abs() <= 1e-5 * m64, "mean {m} vs {m64} at {p:?}");
            assert!((s - s64).abs() <= 1e-4 * s64, "sd {s} vs {s64} at {p:?}");
        }
    }

    #[test]
    fn exp_against_std() {
        let mut worst: Real = 0.0;
        for k in 0..=8700 {
            let x = -(k as f32) * 0.01;
            let got = exp_f32x8(f32x8::splat(x)).to_array()[0] as Real;
            let want = (x as Real).exp();
            worst = worst.max((got - want).abs() / want);
        }
        assert!(worst < 4e-7, "worst relative error {worst}");
        // Below the range: e^−87, never NaN.
        let v = exp_f32x8(f32x8::from([
            -1e4,
            f32::NEG_INFINITY,
            f32::NAN,
            -87.0,
            0.0,
            1.0,
            5.0,
            -0.5,
        ]));
        let a = v.to_array();
        assert!(a[..4].iter().all(|&e| e > 0.0 && e < 2e-38), "{a:?}");
        assert_eq!(a[4], 1.0);
        assert!((a[5] - std::f32::consts::E).abs() < 1e-6);
        assert!((a[6] as Real - (5.0 as Real).exp()).abs() < 1e-4);
        assert!((a[7] as Real - (-0.5 as Real).exp()).abs() < 1e-7);
    }

    #[test]
    fn spreads_agree_with_f64_on_the_prior() {
        // N = 1003: the last chunk is partial; the prior is unsorted by
        // count and has equal weights.
        spreads_agree(&filter(1003, &[]), &grid());
    }

    #[test]
    fn spreads_agree_with_f64_after_readings() {
        spreads_agree(&converged(2001), &grid());
    }

    #[test]
    fn spreads_agree_with_f64_far_from_the_origin() {
        // The same tolerances with projected coordinates in the millions
        // of metres (raw f32 coordinates would resolve 0.5 m there).
        let pf = converged_at(2001, FAR);
        let view = View32::of(&pf);
        let o = view.origin();
        assert!(
            (o.x - FAR.x - 11.7).abs() < 1e-6 && (o.y - FAR.y - 8.2).abs() < 1e-6,
            "{o:?}"
        );
        spreads_agree(&filter_at(1003, &[], FAR), &grid_at(FAR));
        spreads_agree(&pf, &grid_at(FAR));
    }

    /// `pf`'s particles moved by `d` into a filter on the site moved by
    /// `d`, and the same particles unmoved (both with equal weights).
    fn here_and_far(pf: &ParticleFilter, d: Point) -> (ParticleFilter, ParticleFilter) {
        let n = pf.particles().len();
        let ps = pf.particles();
        let mut far = ps.clone();
        for i in 0..n {
            let moved: Vec<Source> = ps
                .sources(i)
                .into_iter()
                .map(|s| Source {
                    x: s.x + d.x,
                    y: s.y + d.y,
                    ..s
                })
                .collect();
            far.set_particle(i, ps.background(i), &moved);
        }
        let cfg = |d| FilterConfig::from_scenario(&site_at(n, d));
        let rng = || stream_rng(7, 0, Stream::Filter);
        (
            ParticleFilter::from_particles(cfg(Point::new(0.0, 0.0)), ps.clone(), rng()),
            ParticleFilter::from_particles(cfg(d), far, rng()),
        )
    }

    #[test]
    fn the_far_site_gives_the_kernels_of_the_site_at_the_origin() {
        // The same particles, 5.5e6 m away: the positions differ from the
        // ones here by their f64 rounding there (5e-10 m), and the kernels
        // by far less than their tolerances against f64.
        let (here, far) = here_and_far(&converged(2001), FAR);
        let (mut a, mut b) = (View32::of(&here), View32::of(&far));
        for (p, q) in grid().into_iter().zip(grid_at(FAR)) {
            let ((m1, s1), (m2, s2)) = (a.spread_at(p), b.spread_at(q));
            assert!((m1 - m2).abs() <= 1e-6 * m1, "mean {m1} vs {m2} at {p:?}");
            assert!((s1 - s2).abs() <= 1e-5 * s1, "sd {s1} vs {s2} at {p:?}");
            for nu in [480.0, 2500.0, 2e4] {
                let (h1, h2) = (a.entropy_after(p, nu), b.entropy_after(q, nu));
                assert!((h1 - h2).abs() < 1e-6, "H {h1} vs {h2} at {p:?}, ν {nu}");
            }
        }
    }

    #[test]
    fn entropies_agree_with_f64() {
        entropies_agree(Point::new(0.0, 0.0));
    }

    #[test]
    fn entropies_agree_with_f64_far_from_the_origin() {
        entropies_agree(FAR);
    }

    fn entropies_agree(d: Point) {
        let mut view = View32::default();
        let mut rates = vec![0.0; 2001];
        let mut log_w = vec![0.0; 2001];
        for pf in [filter_at(2001, &[], d), converged_at(2001, d)] {
            view.load(&pf);
            for (k, &p) in grid_at(d).iter().enumerate() {
                for nu in [0.0, 480.0, 2500.0 + 300.0 * k as Real, 4e5] {
                    let h = view.entropy_after(p, nu);
                    let h64 = pf.entropy_after(p, nu, &mut rates, &mut log_w);
                    // 4e5 cps is far beyond every particle's λ' (the
                    // strongest source reads about 17 000 cps at 0.5 m
                    // with dead time): there the kernel is large enough
                    // for the f32 rates' rounding to show.
                    let tol = if nu > 1e5 { 1e-3 } else { 1e-5 };
                    assert!((h - h64).abs() < tol, "H {h} vs {h64} at {p:?}, ν {nu}");
                }
            }
        }
    }
}
