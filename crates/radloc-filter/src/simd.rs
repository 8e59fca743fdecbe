//! The transcendental hot loops of the filter (the paper's eqs. 7-8 over
//! every particle, the normalisation and the entropy). With AVX2 they run
//! four particles at a time on `wide`'s `exp`/`ln` (within 1-2 ulp of
//! libm); without it, on libm one particle at a time, which is faster
//! there. The x86-64 builds of this project enable AVX2 (see
//! `.cargo/config.toml`); results are reproducible for a given build.

use radloc_core::math::Real;
use radloc_core::physics::RATE_FLOOR;

/// Whether the four-wide path is compiled in.
pub const WIDE: bool = cfg!(target_feature = "avx2");

#[inline(always)]
fn load(s: &[Real]) -> wide::f64x4 {
    wide::f64x4::from([s[0], s[1], s[2], s[3]])
}

/// e^x for x ≤ 0, with the underflow range (x < −745.2, where e^x is 0 in
/// f64) answered directly: libm's underflow path is slow, and most weights
/// of a converged filter are there.
#[inline(always)]
pub fn exp_or_zero(x: Real) -> Real {
    if x < -745.2 { 0.0 } else { x.exp() }
}

/// The log kernel of one reading ν for a particle's true rate λ, with the
/// dead time of eq. 7 (λ' = max(λ e^(−τλ), floor)):
/// - the paper's (eq. 8), variance κλ'/Δt:
///   `c0 − ½ ln λ' − (ν − λ')² · inv2k / λ'`;
/// - the reading's (`reading`), variance κ·max(ν, 1)/Δt, the same for
///   every particle: `c − (ν − λ')² · k` with c = c0 − ½ ln max(ν, 1),
///   k = inv2k / max(ν, 1).
#[derive(Debug, Clone, Copy)]
pub struct KernelTerm {
    pub nu: Real,
    pub tau: Real,
    pub c: Real,
    pub k: Real,
    pub reading: bool,
}

impl KernelTerm {
    /// `c0` = −½ ln(2π κ/Δt) and `inv2k` = Δt/(2κ) of the kernel.
    pub fn new(nu: Real, tau: Real, c0: Real, inv2k: Real, reading: bool) -> Self {
        if reading {
            let v = nu.max(1.0);
            Self {
                nu,
                tau,
                c: c0 - 0.5 * v.ln(),
                k: inv2k / v,
                reading,
            }
        } else {
            Self {
                nu,
                tau,
                c: c0,
                k: inv2k,
                reading,
            }
        }
    }

    /// The term for the true rate `l`.
    #[inline(always)]
    pub fn of(&self, l: Real) -> Real {
        let ld = (l * (-self.tau * l).exp()).max(RATE_FLOOR);
        let d = self.nu - ld;
        if self.reading {
            self.c - d * d * self.k
        } else {
            self.c - 0.5 * ld.ln() - d * d * self.k / ld
        }
    }
}

/// A [`KernelTerm`]'s constants, four wide.
struct Wide4 {
    ntau: wide::f64x4,
    floor: wide::f64x4,
    nu: wide::f64x4,
    c: wide::f64x4,
    half: wide::f64x4,
    k: wide::f64x4,
}

impl Wide4 {
    fn of(t: &KernelTerm) -> Self {
        use wide::f64x4;
        Self {
            ntau: f64x4::splat(-t.tau),
            floor: f64x4::splat(RATE_FLOOR),
            nu: f64x4::splat(t.nu),
            c: f64x4::splat(t.c),
            half: f64x4::splat(0.5),
            k: f64x4::splat(t.k),
        }
    }

    /// (λ′, ν − λ′) of four true rates.
    #[inline(always)]
    fn detected(&self, r: &[Real]) -> (wide::f64x4, wide::f64x4) {
        let l = load(r);
        let ld = (l * (l * self.ntau).exp()).max(self.floor);
        (ld, self.nu - ld)
    }
}

/// `acc[i] += term(rates[i])`: the log kernel ([`KernelTerm`]) of every
/// particle, for true rates `rates`.
pub fn add_log_kernel(rates: &[Real], acc: &mut [Real], t: &KernelTerm) {
    if !WIDE {
        for (a, &l) in acc.iter_mut().zip(rates) {
            *a += t.of(l);
        }
        return;
    }
    let w = Wide4::of(t);
    let mut ac = acc.chunks_exact_mut(4);
    let mut rc = rates.chunks_exact(4);
    for (a, r) in (&mut ac).zip(&mut rc) {
        let (ld, d) = w.detected(r);
        // Summed onto the accumulator term by term (the order of the
        // paper's weights since the first version).
        let v = if t.reading {
            load(a) + w.c - d * d * w.k
        } else {
            load(a) + w.c - w.half * ld.ln() - d * d * w.k / ld
        };
        a.copy_from_slice(&v.to_array());
    }
    for (a, &l) in ac.into_remainder().iter_mut().zip(rc.remainder()) {
        *a += t.of(l);
    }
}

/// [`add_log_kernel`] into two accumulators at once: the same term added
/// to `acc` and to `acc2` (the weights and the whole-history sums).
pub fn add_log_kernel_twice(rates: &[Real], acc: &mut [Real], acc2: &mut [Real], t: &KernelTerm) {
    assert_eq!(acc.len(), acc2.len());
    if !WIDE {
        for ((a, b), &l) in acc.iter_mut().zip(acc2.iter_mut()).zip(rates) {
            let v = t.of(l);
            *a += v;
            *b += v;
        }
        return;
    }
    let w = Wide4::of(t);
    let mut ac = acc.chunks_exact_mut(4);
    let mut bc = acc2.chunks_exact_mut(4);
    let mut rc = rates.chunks_exact(4);
    for ((a, b), r) in (&mut ac).zip(&mut bc).zip(&mut rc) {
        let (ld, d) = w.detected(r);
        let v = if t.reading {
            w.c - d * d * w.k
        } else {
            w.c - w.half * ld.ln() - d * d * w.k / ld
        };
        a.copy_from_slice(&(load(a) + v).to_array());
        b.copy_from_slice(&(load(b) + v).to_array());
    }
    for ((a, b), &l) in ac
        .into_remainder()
        .iter_mut()
        .zip(bc.into_remainder().iter_mut())
        .zip(rc.remainder())
    {
        let v = t.of(l);
        *a += v;
        *b += v;
    }
}

/// `w[i] = e^(log_w[i] − m)`; returns Σ w.
pub fn exp_shifted(log_w: &[Real], w: &mut [Real], m: Real) -> Real {
    if !WIDE {
        let mut s = 0.0;
        for (wi, &l) in w.iter_mut().zip(log_w) {
            *wi = exp_or_zero(l - m);
            s += *wi;
        }
        return s;
    }
    use wide::f64x4;
    let m4 = f64x4::splat(m);
    let mut s4 = f64x4::splat(0.0);
    let mut wc = w.chunks_exact_mut(4);
    let mut lc = log_w.chunks_exact(4);
    for (wi, l) in (&mut wc).zip(&mut lc) {
        let e = (load(l) - m4).exp();
        s4 += e;
        wi.copy_from_slice(&e.to_array());
    }
    let mut s = s4.reduce_add();
    for (wi, &l) in wc.into_remainder().iter_mut().zip(lc.remainder()) {
        *wi = exp_or_zero(l - m);
        s += *wi;
    }
    s
}

/// (Σ e^(l − m), Σ e^(l − m)·(l − m)) over `log_w`: the sums of the entropy.
pub fn entropy_sums(log_w: &[Real], m: Real) -> (Real, Real) {
    let scalar = |l: Real| {
        let d = l - m;
        let e = exp_or_zero(d);
        (e, e * d)
    };
    if !WIDE {
        return log_w.iter().fold((0.0, 0.0), |(s, sl), &l| {
            let (e, ed) = scalar(l);
            (s + e, sl + ed)
        });
    }
    use wide::f64x4;
    let m4 = f64x4::splat(m);
    let (mut s4, mut sl4) = (f64x4::splat(0.0), f64x4::splat(0.0));
    let mut lc = log_w.chunks_exact(4);
    for l in &mut lc {
        let d = load(l) - m4;
        let e = d.exp();
        s4 += e;
        sl4 += e * d;
    }
    let (mut s, mut sl) = (s4.reduce_add(), sl4.reduce_add());
    for &l in lc.remainder() {
        let (e, ed) = scalar(l);
        s += e;
        sl += ed;
    }
    (s, sl)
}

/// λ' = max(λ e^(−τλ), floor) in place (eq. 7).
pub fn dead_time_in_place(rates: &mut [Real], tau: Real) {
    if !WIDE {
        for o in rates.iter_mut() {
            *o = (*o * (-tau * *o).exp()).max(RATE_FLOOR);
        }
        return;
    }
    use wide::f64x4;
    let (ntau, floor) = (f64x4::splat(-tau), f64x4::splat(RATE_FLOOR));
    let mut rc = rates.chunks_exact_mut(4);
    for r in &mut rc {
        let l = load(r);
        r.copy_from_slice(&(l * (l * ntau).exp()).max(floor).to_array());
    }
    for o in rc.into_remainder() {
        *o = (*o * (-tau * *o).exp()).max(RATE_FLOOR);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_core::physics::{dead_time, log_kernel};

    #[test]
    fn kernel_matches_the_scalar_equations() {
        let rates: Vec<Real> = (0..103).map(|i| 1e-12 + (i * i * 37) as Real).collect();
        let mut acc = vec![0.0; rates.len()];
        let (kappa, dt, tau, nu) = (225.0, 1.0, 2e-5, 900.0);
        let c0 = -0.5 * (radloc_core::physics::LN_2PI + (kappa / dt as Real).ln());
        let t = KernelTerm::new(nu, tau, c0, 0.5 / (kappa / dt), false);
        add_log_kernel(&rates, &mut acc, &t);
        let mut acc1 = vec![1.0; rates.len()];
        let mut acc2 = vec![0.0; rates.len()];
        add_log_kernel_twice(&rates, &mut acc1, &mut acc2, &t);
        for (i, (a, &l)) in acc.iter().zip(&rates).enumerate() {
            let want = log_kernel(nu, dead_time(l, tau), kappa, dt);
            assert!(
                (a - want).abs() <= 1e-12 * want.abs().max(1.0),
                "{l}: {a} vs {want}"
            );
            assert!((acc2[i] - want).abs() <= 1e-12 * want.abs().max(1.0));
            assert!((acc1[i] - 1.0 - want).abs() <= 1e-12 * want.abs().max(1.0));
        }
    }

    #[test]
    fn the_readings_kernel_by_hand() {
        // κ = 225, Δt = 1, ν = 900, no dead time: variance 225 · 900 =
        // 202 500, so ln N(900; λ', 202 500) for every particle:
        // −½ ln(2π · 202 500) − (900 − λ')²/405 000. λ' = 900: −7.028 186;
        // λ' = 1350: that − 0.5 (450² / 405 000 = 0.5).
        let c0 = -0.5 * (radloc_core::physics::LN_2PI + (225.0 as Real).ln());
        let t = KernelTerm::new(900.0, 0.0, c0, 0.5 / 225.0, true);
        let base = -0.5 * (2.0 * std::f64::consts::PI * 202_500.0).ln();
        assert!((base - -7.028_186).abs() < 1e-6, "{base}");
        let rates = vec![900.0, 1350.0, 900.0, 900.0, 450.0];
        let mut acc = vec![0.0; rates.len()];
        add_log_kernel(&rates, &mut acc, &t);
        assert!((acc[0] - base).abs() < 1e-12);
        assert!((acc[1] - (base - 0.5)).abs() < 1e-12);
        assert!((acc[4] - (base - 0.5)).abs() < 1e-12, "the scalar tail");
        // A zero reading takes the variance of ν = 1: κ.
        let z = KernelTerm::new(0.0, 0.0, c0, 0.5 / 225.0, true);
        assert!((z.of(15.0) - (c0 - 225.0 / 450.0)).abs() < 1e-12);
    }

    #[test]
    fn exp_sums_match() {
        let lw: Vec<Real> = (0..77).map(|i| -(i as Real) * 13.7).collect();
        let mut w = vec![0.0; lw.len()];
        let s = exp_shifted(&lw, &mut w, 0.0);
        let want: Real = lw.iter().map(|l| l.exp()).sum();
        assert!((s - want).abs() < 1e-15 * want);
        for (a, l) in w.iter().zip(&lw) {
            assert!((a - l.exp()).abs() <= 1e-15 * l.exp().max(1e-300));
        }
        let (s2, sl) = entropy_sums(&lw, 0.0);
        assert!((s2 - want).abs() < 1e-15 * want);
        let want_sl: Real = lw.iter().map(|l| l.exp() * l).sum();
        assert!((sl - want_sl).abs() < 1e-12 * want_sl.abs());
        let mut r = vec![50_000.0, 500.0, 0.0, 1e6, 18_000.0];
        dead_time_in_place(&mut r, 2e-5);
        assert!((r[0] - dead_time(50_000.0, 2e-5)).abs() < 1e-9);
        assert_eq!(r[2], RATE_FLOOR);
    }
}
