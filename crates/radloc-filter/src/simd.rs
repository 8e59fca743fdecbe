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

/// `acc[i] += c0 − ½ ln λ'_i − (ν − λ'_i)² · inv2k / λ'_i` with
/// λ'_i = max(λ_i e^(−τλ_i), floor): the log kernel of eq. 8 with the dead
/// time of eq. 7, for true rates `rates`.
pub fn add_log_kernel(
    rates: &[Real],
    acc: &mut [Real],
    nu: Real,
    tau: Real,
    c0: Real,
    inv2k: Real,
) {
    let scalar = |a: &mut Real, l: Real| {
        let ld = (l * (-tau * l).exp()).max(RATE_FLOOR);
        let d = nu - ld;
        *a += c0 - 0.5 * ld.ln() - d * d * inv2k / ld;
    };
    if !WIDE {
        for (a, &l) in acc.iter_mut().zip(rates) {
            scalar(a, l);
        }
        return;
    }
    use wide::f64x4;
    let (ntau, floor, nu4, c04, half, k4) = (
        f64x4::splat(-tau),
        f64x4::splat(RATE_FLOOR),
        f64x4::splat(nu),
        f64x4::splat(c0),
        f64x4::splat(0.5),
        f64x4::splat(inv2k),
    );
    let mut ac = acc.chunks_exact_mut(4);
    let mut rc = rates.chunks_exact(4);
    for (a, r) in (&mut ac).zip(&mut rc) {
        let l = load(r);
        let ld = (l * (l * ntau).exp()).max(floor);
        let d = nu4 - ld;
        let v = load(a) + c04 - half * ld.ln() - d * d * k4 / ld;
        a.copy_from_slice(&v.to_array());
    }
    for (a, &l) in ac.into_remainder().iter_mut().zip(rc.remainder()) {
        scalar(a, l);
    }
}

/// [`add_log_kernel`] into two accumulators at once: the same term added
/// to `acc` and to `acc2` (the weights and the whole-history sums).
pub fn add_log_kernel_twice(
    rates: &[Real],
    acc: &mut [Real],
    acc2: &mut [Real],
    nu: Real,
    tau: Real,
    c0: Real,
    inv2k: Real,
) {
    assert_eq!(acc.len(), acc2.len());
    let term = |l: Real| {
        let ld = (l * (-tau * l).exp()).max(RATE_FLOOR);
        let d = nu - ld;
        c0 - 0.5 * ld.ln() - d * d * inv2k / ld
    };
    if !WIDE {
        for ((a, b), &l) in acc.iter_mut().zip(acc2.iter_mut()).zip(rates) {
            let v = term(l);
            *a += v;
            *b += v;
        }
        return;
    }
    use wide::f64x4;
    let (ntau, floor, nu4, c04, half, k4) = (
        f64x4::splat(-tau),
        f64x4::splat(RATE_FLOOR),
        f64x4::splat(nu),
        f64x4::splat(c0),
        f64x4::splat(0.5),
        f64x4::splat(inv2k),
    );
    let mut ac = acc.chunks_exact_mut(4);
    let mut bc = acc2.chunks_exact_mut(4);
    let mut rc = rates.chunks_exact(4);
    for ((a, b), r) in (&mut ac).zip(&mut bc).zip(&mut rc) {
        let l = load(r);
        let ld = (l * (l * ntau).exp()).max(floor);
        let d = nu4 - ld;
        let v = c04 - half * ld.ln() - d * d * k4 / ld;
        a.copy_from_slice(&(load(a) + v).to_array());
        b.copy_from_slice(&(load(b) + v).to_array());
    }
    for ((a, b), &l) in ac
        .into_remainder()
        .iter_mut()
        .zip(bc.into_remainder().iter_mut())
        .zip(rc.remainder())
    {
        let v = term(l);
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
        add_log_kernel(&rates, &mut acc, nu, tau, c0, 0.5 / (kappa / dt));
        for (a, &l) in acc.iter().zip(&rates) {
            let want = log_kernel(nu, dead_time(l, tau), kappa, dt);
            assert!(
                (a - want).abs() <= 1e-12 * want.abs().max(1.0),
                "{l}: {a} vs {want}"
            );
        }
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
