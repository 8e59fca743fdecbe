//! Label switching (algorithm.md §3.5 step 2, §3.6): a particle's sources
//! are an unordered set, so before averaging or computing spreads over the
//! particles with the same source count, their sources are put in a
//! consistent order: matched to a reference (the particle of highest
//! weight) by minimum total squared distance, then matched once more to the
//! aligned weighted mean. The match is exhaustive for up to
//! [`EXHAUSTIVE_MAX`] sources and greedy (closest pair first) above.

use crate::particles::ParticleSet;
use radloc_core::math::Real;

/// Largest source count matched exhaustively (4! = 24 permutations).
pub const EXHAUSTIVE_MAX: usize = 4;

/// All permutations of 0..k, for k ≤ [`EXHAUSTIVE_MAX`].
fn permutations(k: usize) -> &'static [[u8; EXHAUSTIVE_MAX]] {
    use std::sync::OnceLock;
    static TABLES: OnceLock<Vec<Vec<[u8; EXHAUSTIVE_MAX]>>> = OnceLock::new();
    let t = TABLES.get_or_init(|| {
        (0..=EXHAUSTIVE_MAX)
            .map(|k| {
                let mut out = Vec::new();
                let mut cur = [0u8; EXHAUSTIVE_MAX];
                fn rec(
                    slot: usize,
                    k: usize,
                    used: u8,
                    cur: &mut [u8; EXHAUSTIVE_MAX],
                    out: &mut Vec<[u8; EXHAUSTIVE_MAX]>,
                ) {
                    if slot == k {
                        out.push(*cur);
                        return;
                    }
                    for s in 0..k {
                        if used & (1 << s) == 0 {
                            cur[slot] = s as u8;
                            rec(slot + 1, k, used | (1 << s), cur, out);
                        }
                    }
                }
                rec(0, k, 0, &mut cur, &mut out);
                out
            })
            .collect()
    });
    &t[k]
}

/// The permutation of one particle's `k` sources onto `k` reference
/// positions: `out[slot] = source index` minimising Σ‖s − ref_slot‖².
pub fn match_sources(src: &[(Real, Real)], reference: &[(Real, Real)], out: &mut [usize]) {
    let k = reference.len();
    debug_assert_eq!(src.len(), k);
    debug_assert_eq!(out.len(), k);
    let cost = |a: usize, b: usize| {
        let dx = src[a].0 - reference[b].0;
        let dy = src[a].1 - reference[b].1;
        dx * dx + dy * dy
    };
    if k <= 1 {
        if k == 1 {
            out[0] = 0;
        }
        return;
    }
    if k == 2 {
        let keep = cost(0, 0) + cost(1, 1);
        let swap = cost(1, 0) + cost(0, 1);
        if swap < keep {
            out[0] = 1;
            out[1] = 0;
        } else {
            out[0] = 0;
            out[1] = 1;
        }
        return;
    }
    if k <= EXHAUSTIVE_MAX {
        // cost[slot][source], then every permutation.
        let mut c = [[0.0; EXHAUSTIVE_MAX]; EXHAUSTIVE_MAX];
        for (slot, row) in c.iter_mut().enumerate().take(k) {
            for (a, v) in row.iter_mut().enumerate().take(k) {
                *v = cost(a, slot);
            }
        }
        let mut best = Real::INFINITY;
        let mut best_p = &permutations(k)[0];
        for p in permutations(k) {
            let mut total = 0.0;
            for slot in 0..k {
                total += c[slot][p[slot] as usize];
            }
            if total < best {
                best = total;
                best_p = p;
            }
        }
        for slot in 0..k {
            out[slot] = best_p[slot] as usize;
        }
    } else {
        // Greedy: the closest remaining (source, slot) pair first. k ≤ 64
        // (validated r_max), so the used sets fit in bit masks.
        let mut src_used = 0u64;
        let mut ref_used = 0u64;
        for _ in 0..k {
            let mut bi = (0, 0);
            let mut bc = Real::INFINITY;
            for a in 0..k {
                if src_used & (1 << a) != 0 {
                    continue;
                }
                for b in 0..k {
                    if ref_used & (1 << b) != 0 {
                        continue;
                    }
                    let c = cost(a, b);
                    if c < bc {
                        bc = c;
                        bi = (a, b);
                    }
                }
            }
            src_used |= 1 << bi.0;
            ref_used |= 1 << bi.1;
            out[bi.1] = bi.0;
        }
    }
}

/// [`match_sources`] of the consecutive particles `lo..hi` (all with `K`
/// sources, 2 ≤ K ≤ [`EXHAUSTIVE_MAX`]) to `target`, four particles at a
/// time: `out[(i − lo)·K + slot]`. Each lane makes the same operations as
/// the scalar match (the costs dx·dx + dy·dy, the permutation totals added
/// slot by slot, the first permutation of least total kept), so the
/// result is the same bit for bit.
fn match_run<const K: usize>(
    ps: &ParticleSet,
    lo: usize,
    hi: usize,
    target: &[(Real, Real)],
    out: &mut [u8],
) {
    use wide::f64x4;
    debug_assert!((2..=EXHAUSTIVE_MAX).contains(&K));
    debug_assert_eq!(target.len(), K);
    debug_assert_eq!(out.len(), (hi - lo) * K);
    let perms = permutations(K);
    let mut i = lo;
    while i + 4 <= hi {
        let c = lane_costs::<K>(ps, i, target);
        let mut best = f64x4::splat(Real::INFINITY);
        let mut best_p = f64x4::ZERO;
        for (pk, p) in perms.iter().enumerate() {
            let mut total = c[p[0] as usize][0];
            for slot in 1..K {
                total += c[p[slot] as usize][slot];
            }
            let better = total.simd_lt(best);
            best = better.select(total, best);
            best_p = better.select(f64x4::splat(pk as Real), best_p);
        }
        for (lane, &pk) in best_p.to_array().iter().enumerate() {
            let m = i + lane - lo;
            out[m * K..(m + 1) * K].copy_from_slice(&perms[pk as usize][..K]);
        }
        i += 4;
    }
    // The last few, one at a time.
    match_scalar(ps, K, i, hi, target, &mut out[(i - lo) * K..]);
}

/// `c[a][slot]`: the squared distance (dx·dx + dy·dy, as the scalar match
/// computes it) from source `a` of particles `i..i + 4`, one per lane, to
/// target `slot`.
fn lane_costs<const K: usize>(
    ps: &ParticleSet,
    i: usize,
    target: &[(Real, Real)],
) -> [[wide::f64x4; K]; K] {
    use wide::f64x4;
    let n = ps.len();
    let load = |v: &[Real], at: usize| f64x4::from([v[at], v[at + 1], v[at + 2], v[at + 3]]);
    std::array::from_fn(|a| {
        let x = load(&ps.sx, a * n + i);
        let y = load(&ps.sy, a * n + i);
        std::array::from_fn(|slot| {
            let dx = x - f64x4::splat(target[slot].0);
            let dy = y - f64x4::splat(target[slot].1);
            dx * dx + dy * dy
        })
    })
}

/// [`match_sources`]'s greedy match (K > [`EXHAUSTIVE_MAX`]) of the
/// consecutive particles `lo..hi`, all with `K` sources, to `target`, four
/// particles at a time: `out[(i − lo)·K + slot]`. Each lane makes the
/// scalar match's choices: the same costs (dx·dx + dy·dy), compared in the
/// same order with the same strict test, a used source or slot made
/// infinite by adding ∞ (a cost plus 0 is itself).
fn match_greedy_run<const K: usize>(
    ps: &ParticleSet,
    lo: usize,
    hi: usize,
    target: &[(Real, Real)],
    out: &mut [u8],
) {
    use wide::f64x4;
    debug_assert!(K > EXHAUSTIVE_MAX && K <= 8);
    debug_assert_eq!(target.len(), K);
    debug_assert_eq!(out.len(), (hi - lo) * K);
    let inf = f64x4::splat(Real::INFINITY);
    let mut i = lo;
    while i + 4 <= hi {
        let c = lane_costs::<K>(ps, i, target);
        let mut src_used = [[0.0; 4]; K];
        let mut ref_used = [[0.0; 4]; K];
        for _ in 0..K {
            let mut bc = inf;
            let mut bi = f64x4::ZERO;
            for (a, row) in c.iter().enumerate() {
                let ra = f64x4::from(src_used[a]);
                for (b, &v) in row.iter().enumerate() {
                    let v = (v + ra) + f64x4::from(ref_used[b]);
                    let better = v.simd_lt(bc);
                    bc = better.select(v, bc);
                    bi = better.select(f64x4::splat((a * K + b) as Real), bi);
                }
            }
            for (lane, &ix) in bi.to_array().iter().enumerate() {
                let ix = ix as usize;
                let (a, b) = (ix / K, ix % K);
                src_used[a][lane] = Real::INFINITY;
                ref_used[b][lane] = Real::INFINITY;
                out[(i + lane - lo) * K + b] = a as u8;
            }
        }
        i += 4;
    }
    // The last few, one at a time.
    match_scalar(ps, K, i, hi, target, &mut out[(i - lo) * K..]);
}

/// [`match_sources`] of the particles `lo..hi` (all with `k` sources) to
/// `target`, one at a time: `out[(i − lo)·k + slot]`.
fn match_scalar(
    ps: &ParticleSet,
    k: usize,
    lo: usize,
    hi: usize,
    target: &[(Real, Real)],
    out: &mut [u8],
) {
    let mut src = vec![(0.0, 0.0); k];
    let mut o = vec![0usize; k];
    for i in lo..hi {
        for (j, s) in src.iter_mut().enumerate() {
            let q = ps.source(i, j);
            *s = (q.x, q.y);
        }
        match_sources(&src, target, &mut o);
        let m = i - lo;
        for (p, &v) in out[m * k..(m + 1) * k].iter_mut().zip(&o) {
            *p = v as u8;
        }
    }
}

/// [`match_run`] for a run of `k` sources, any k ≥ 2 (scalar above
/// [`EXHAUSTIVE_MAX`]).
fn match_run_any(
    ps: &ParticleSet,
    k: usize,
    lo: usize,
    hi: usize,
    target: &[(Real, Real)],
    out: &mut [u8],
) {
    match k {
        2 => match_run::<2>(ps, lo, hi, target, out),
        3 => match_run::<3>(ps, lo, hi, target, out),
        4 => match_run::<4>(ps, lo, hi, target, out),
        5 => match_greedy_run::<5>(ps, lo, hi, target, out),
        6 => match_greedy_run::<6>(ps, lo, hi, target, out),
        7 => match_greedy_run::<7>(ps, lo, hi, target, out),
        8 => match_greedy_run::<8>(ps, lo, hi, target, out),
        _ => match_scalar(ps, k, lo, hi, target, out),
    }
}

/// [`match_sources`] for 2 ≤ k ≤ [`EXHAUSTIVE_MAX`] (the same `out`), also
/// returning the best permutation's total cost and the next best's.
fn match_exhaustive(
    src: &[(Real, Real)],
    reference: &[(Real, Real)],
    out: &mut [usize],
) -> (Real, Real) {
    let k = reference.len();
    debug_assert!((2..=EXHAUSTIVE_MAX).contains(&k));
    let cost = |a: usize, b: usize| {
        let dx = src[a].0 - reference[b].0;
        let dy = src[a].1 - reference[b].1;
        dx * dx + dy * dy
    };
    if k == 2 {
        let keep = cost(0, 0) + cost(1, 1);
        let swap = cost(1, 0) + cost(0, 1);
        if swap < keep {
            out[0] = 1;
            out[1] = 0;
            return (swap, keep);
        }
        out[0] = 0;
        out[1] = 1;
        return (keep, swap);
    }
    let mut c = [[0.0; EXHAUSTIVE_MAX]; EXHAUSTIVE_MAX];
    for (slot, row) in c.iter_mut().enumerate().take(k) {
        for (a, v) in row.iter_mut().enumerate().take(k) {
            *v = cost(a, slot);
        }
    }
    let perms = permutations(k);
    let (mut best, mut second) = (Real::INFINITY, Real::INFINITY);
    let mut best_p = &perms[0];
    for p in perms {
        let mut total = 0.0;
        for slot in 0..k {
            total += c[slot][p[slot] as usize];
        }
        if total < best {
            second = best;
            best = total;
            best_p = p;
        } else if total < second {
            second = total;
        }
    }
    for slot in 0..k {
        out[slot] = best_p[slot] as usize;
    }
    (best, second)
}

/// The sources of a subset of particles (all with `k` sources) in a
/// consistent order.
#[derive(Debug, Clone)]
pub struct Alignment {
    pub k: usize,
    pub members: Vec<usize>,
    /// `perm[m * k + slot]`: the source of `members[m]` in aligned `slot`.
    pub perm: Vec<usize>,
}

/// Weighted means and variances of the aligned parameters.
#[derive(Debug, Clone)]
pub struct Moments {
    pub background_mean: Real,
    pub background_var: Real,
    /// Per aligned slot: (mean x, mean y, mean λ).
    pub mean: Vec<(Real, Real, Real)>,
    /// Per aligned slot: (var x, var y, var λ).
    pub var: Vec<(Real, Real, Real)>,
}

fn positions(ps: &ParticleSet, i: usize, k: usize) -> Vec<(Real, Real)> {
    (0..k)
        .map(|j| {
            let s = ps.source(i, j);
            (s.x, s.y)
        })
        .collect()
}

/// Aligns `members` (all with `k` sources) to the sources of `reference`,
/// then to their aligned weighted mean. `weights[m]` is the weight of
/// `members[m]` (need not be normalised, must not all be zero).
pub fn align_subset(
    ps: &ParticleSet,
    members: &[usize],
    weights: &[Real],
    reference: usize,
) -> Alignment {
    align_with(
        ps,
        members,
        weights,
        reference,
        0,
        &mut ReferenceMatch::default(),
        false,
    )
}

/// Pass-1 permutations (to the reference particle) of every particle with
/// a given source count, valid while the particle set and the reference
/// are unchanged (between resamplings the set is static); and pass-2
/// permutations (to the aligned mean) made against an earlier mean, the
/// *anchor*, reused while the mean has not moved enough to change them.
#[derive(Debug, Clone, Default)]
pub struct ReferenceMatch {
    /// (source count, reference particle, particle-set epoch).
    pub key: Option<(usize, usize, u64)>,
    /// `perm[i * k + slot]` for particles i with the key's count.
    pub perm: Vec<u8>,
    /// (source count, particle-set epoch) of the pass-2 matches.
    pub pass2_key: Option<(usize, u64)>,
    /// The mean positions the pass-2 matches were made against.
    pub anchor: Vec<(Real, Real)>,
    /// `pass2_perm[i * k + slot]`.
    pub pass2_perm: Vec<u8>,
    /// Per particle: by how much (m²) its best permutation's cost at the
    /// anchor is below the next best's, less a round-off allowance; not
    /// positive when the particle has no usable match.
    pub pass2_slack: Vec<Real>,
    /// Per particle: the largest distance between two of its sources (m).
    pub pass2_diameter: Vec<Real>,
    /// A buffer for the permutations of [`moments_cached`].
    pub scratch: Vec<u8>,
    /// A buffer for the members' aligned values in [`moments_cached`].
    pub values: Vec<Real>,
}

/// A pass-2 match made against the anchor still holds for a mean that
/// moved by δ_s per slot when its slack exceeds 2·d·Σ‖δ_s‖ (d the
/// particle's diameter): a permutation's cost changes with the mean by
/// −2 Σ (s_p(slot) − anchor_slot)·δ_slot + Σ‖δ‖², so the cost difference
/// of two permutations changes by at most 2·d·Σ‖δ_s‖. Re-anchor when more
/// than this share of the members would be matched afresh.
const REANCHOR_SHARE: usize = 8;

/// [`align_subset`] reusing (or filling) the pass-1 matches of `cache`
/// for the particle set of `epoch`: the same result, with half the work
/// while the reference particle stays the same.
pub fn align_subset_cached(
    ps: &ParticleSet,
    members: &[usize],
    weights: &[Real],
    reference: usize,
    epoch: u64,
    cache: &mut ReferenceMatch,
) -> Alignment {
    align_with(ps, members, weights, reference, epoch, cache, true)
}

fn align_with(
    ps: &ParticleSet,
    members: &[usize],
    weights: &[Real],
    reference: usize,
    epoch: u64,
    cache: &mut ReferenceMatch,
    keep_pass2: bool,
) -> Alignment {
    let mut perm = Vec::new();
    let k = align_core(
        ps, members, weights, reference, epoch, cache, keep_pass2, &mut perm,
    );
    Alignment {
        k,
        members: members.to_vec(),
        perm: perm.into_iter().map(usize::from).collect(),
    }
}

/// The weighted moments of the aligned `members` ([`moments`] of
/// [`align_subset_cached`]: the same numbers), without building the
/// alignment.
pub fn moments_cached(
    ps: &ParticleSet,
    members: &[usize],
    weights: &[Real],
    reference: usize,
    epoch: u64,
    cache: &mut ReferenceMatch,
) -> Moments {
    let mut perm = std::mem::take(&mut cache.scratch);
    let k = align_core(
        ps, members, weights, reference, epoch, cache, true, &mut perm,
    );
    let wsum: Real = weights.iter().sum();
    let inv = if wsum > 0.0 { 1.0 / wsum } else { 0.0 };
    let m = match k {
        1 => moments_u8::<1>(ps, members, &perm, weights, inv, &mut cache.values),
        2 => moments_u8::<2>(ps, members, &perm, weights, inv, &mut cache.values),
        3 => moments_u8::<3>(ps, members, &perm, weights, inv, &mut cache.values),
        4 => moments_u8::<4>(ps, members, &perm, weights, inv, &mut cache.values),
        5 => moments_u8::<5>(ps, members, &perm, weights, inv, &mut cache.values),
        6 => moments_u8::<6>(ps, members, &perm, weights, inv, &mut cache.values),
        7 => moments_u8::<7>(ps, members, &perm, weights, inv, &mut cache.values),
        8 => moments_u8::<8>(ps, members, &perm, weights, inv, &mut cache.values),
        _ => moments(
            ps,
            &Alignment {
                k,
                members: members.to_vec(),
                perm: perm.iter().map(|&p| usize::from(p)).collect(),
            },
            weights,
        ),
    };
    cache.scratch = perm;
    m
}

/// Both passes of the alignment of `members`: `perm[m * k + slot]` is the
/// source of `members[m]` in aligned `slot`. Returns k.
#[allow(clippy::too_many_arguments)]
fn align_core(
    ps: &ParticleSet,
    members: &[usize],
    weights: &[Real],
    reference: usize,
    epoch: u64,
    cache: &mut ReferenceMatch,
    keep_pass2: bool,
    perm: &mut Vec<u8>,
) -> usize {
    let k = ps.count(reference);
    perm.clear();
    perm.resize(members.len() * k, 0);
    if k <= 1 {
        return k;
    }
    let key = (k, reference, epoch);
    let mut src = vec![(0.0, 0.0); k];
    let mut out = vec![0usize; k];
    if cache.key != Some(key) {
        let target = positions(ps, reference, k);
        cache.perm.clear();
        cache.perm.resize(ps.len() * k, 0);
        // Runs of consecutive particles with k sources (the set is sorted
        // by count after every resampling).
        let counts = ps.counts();
        let mut i = 0;
        while i < counts.len() {
            if counts[i] as usize != k {
                i += 1;
                continue;
            }
            let lo = i;
            while i < counts.len() && counts[i] as usize == k {
                i += 1;
            }
            match_run_any(ps, k, lo, i, &target, &mut cache.perm[lo * k..i * k]);
        }
        cache.key = Some(key);
    }
    let target: Vec<(Real, Real)> = {
        let wsum: Real = weights.iter().sum();
        let inv = if wsum > 0.0 { 1.0 / wsum } else { 0.0 };
        let p1 = &cache.perm;
        match k {
            2 => mean_positions_u8::<2>(ps, members, p1, weights, inv).to_vec(),
            3 => mean_positions_u8::<3>(ps, members, p1, weights, inv).to_vec(),
            4 => mean_positions_u8::<4>(ps, members, p1, weights, inv).to_vec(),
            5 => mean_positions_u8::<5>(ps, members, p1, weights, inv).to_vec(),
            6 => mean_positions_u8::<6>(ps, members, p1, weights, inv).to_vec(),
            7 => mean_positions_u8::<7>(ps, members, p1, weights, inv).to_vec(),
            8 => mean_positions_u8::<8>(ps, members, p1, weights, inv).to_vec(),
            _ => {
                let mut mean = vec![(0.0, 0.0); k];
                for (m, &i) in members.iter().enumerate() {
                    let w = weights[m] * inv;
                    for (slot, e) in mean.iter_mut().enumerate() {
                        let s = ps.source(i, p1[i * k + slot] as usize);
                        e.0 += w * s.x;
                        e.1 += w * s.y;
                    }
                }
                mean
            }
        }
    };
    let gather = |i: usize, src: &mut [(Real, Real)]| {
        for (j, s) in src.iter_mut().enumerate() {
            let q = ps.source(i, j);
            *s = (q.x, q.y);
        }
    };
    if !(keep_pass2 && k <= EXHAUSTIVE_MAX) {
        // Runs of members that are consecutive particles.
        let mut m = 0;
        while m < members.len() {
            let lo = m;
            m += 1;
            while m < members.len() && members[m] == members[m - 1] + 1 {
                m += 1;
            }
            let first = members[lo];
            match_run_any(
                ps,
                k,
                first,
                first + (m - lo),
                &target,
                &mut perm[lo * k..m * k],
            );
        }
        return k;
    }
    if cache.pass2_key != Some((k, epoch)) {
        cache.pass2_key = Some((k, epoch));
        cache.anchor = target.clone();
        cache.pass2_perm.clear();
        cache.pass2_perm.resize(ps.len() * k, 0);
        cache.pass2_slack.clear();
        cache.pass2_slack.resize(ps.len(), 0.0);
        cache.pass2_diameter.clear();
        cache.pass2_diameter.resize(ps.len(), 0.0);
    }
    let shift: Real = target
        .iter()
        .zip(&cache.anchor)
        .map(|(t, a)| (t.0 - a.0).hypot(t.1 - a.1))
        .sum();
    let fresh = {
        let (slack, diameter) = (&cache.pass2_slack[..], &cache.pass2_diameter[..]);
        let held = members
            .iter()
            .filter(|&&i| slack[i] > 2.0 * diameter[i] * shift)
            .count();
        members.len() - held
    };
    if fresh * REANCHOR_SHARE > members.len() && shift > 0.0 {
        // Re-anchor at this mean: every member matched afresh and kept,
        // the other particles' matches dropped.
        cache.anchor.clone_from(&target);
        cache.pass2_slack.iter_mut().for_each(|s| *s = 0.0);
    }
    let shift: Real = target
        .iter()
        .zip(&cache.anchor)
        .map(|(t, a)| (t.0 - a.0).hypot(t.1 - a.1))
        .sum();
    // The members whose kept match holds take it; the others are matched
    // below.
    let fresh = match k {
        2 => copy_held::<2>(members, perm, cache, shift),
        3 => copy_held::<3>(members, perm, cache, shift),
        _ => copy_held::<4>(members, perm, cache, shift),
    };
    for m in fresh {
        let i = members[m];
        let pm = &mut perm[m * k..(m + 1) * k];
        gather(i, &mut src);
        let (best, second) = match_exhaustive(&src, &target, &mut out);
        for (p, &o) in pm.iter_mut().zip(&out) {
            *p = o as u8;
        }
        if shift == 0.0 {
            // Matched against the anchor itself: keep it.
            for (c, &o) in cache.pass2_perm[i * k..(i + 1) * k]
                .iter_mut()
                .zip(out.iter())
            {
                *c = o as u8;
            }
            let mut d: Real = 0.0;
            for a in 0..k {
                for b in (a + 1)..k {
                    d = d.max((src[a].0 - src[b].0).hypot(src[a].1 - src[b].1));
                }
            }
            cache.pass2_diameter[i] = d;
            cache.pass2_slack[i] = (second - best) - 1e-9 * (1.0 + best + second);
        }
    }
    k
}

/// Copies the kept pass-2 match of every member for which it holds (its
/// slack above 2·d·`shift`) into `perm` (by member); returns the other
/// members' indices.
fn copy_held<const K: usize>(
    members: &[usize],
    perm: &mut [u8],
    cache: &ReferenceMatch,
    shift: Real,
) -> Vec<usize> {
    let (slack, diameter, kept) = (
        &cache.pass2_slack[..],
        &cache.pass2_diameter[..],
        &cache.pass2_perm[..],
    );
    let mut fresh = Vec::new();
    for (m, (&i, pm)) in members.iter().zip(perm.chunks_exact_mut(K)).enumerate() {
        if slack[i] > 2.0 * diameter[i] * shift {
            let from: &[u8; K] = kept[i * K..(i + 1) * K].try_into().expect("K bytes");
            pm.copy_from_slice(from);
        } else {
            fresh.push(m);
        }
    }
    fresh
}

/// Weighted mean positions of the members under the pass-1 permutations
/// of `perm` (by particle): the pass-2 target, the sums in registers.
fn mean_positions_u8<const K: usize>(
    ps: &ParticleSet,
    members: &[usize],
    perm: &[u8],
    weights: &[Real],
    inv: Real,
) -> [(Real, Real); K] {
    let mut mean = [(0.0, 0.0); K];
    for (&i, &wm) in members.iter().zip(weights) {
        let w = wm * inv;
        for (e, &j) in mean.iter_mut().zip(&perm[i * K..(i + 1) * K]) {
            let s = ps.source(i, j as usize);
            e.0 += w * s.x;
            e.1 += w * s.y;
        }
    }
    mean
}

/// [`moments_of`] with the permutations of `perm` (by member). The first
/// pass copies each member's background and aligned sources into `values`
/// (1 + 3K numbers a member), which the second reads in order: the same
/// sums in the same order, one gather instead of two.
fn moments_u8<const K: usize>(
    ps: &ParticleSet,
    members: &[usize],
    perm: &[u8],
    weights: &[Real],
    inv: Real,
    values: &mut Vec<Real>,
) -> Moments {
    let stride = 1 + 3 * K;
    // Kept between calls, grown when needed: every entry used is written
    // below before it is read.
    let need = members.len() * stride;
    if values.len() < need {
        values.resize(need, 0.0);
    }
    let values = &mut values[..need];
    let mut bg_m = 0.0;
    let mut mean = [(0.0, 0.0, 0.0); K];
    for (((&i, pm), &wm), v) in members
        .iter()
        .zip(perm.chunks_exact(K))
        .zip(weights)
        .zip(values.chunks_exact_mut(stride))
    {
        let w = wm * inv;
        let b = ps.background(i);
        bg_m += w * b;
        v[0] = b;
        for ((e, &j), o) in mean.iter_mut().zip(pm).zip(v[1..].chunks_exact_mut(3)) {
            let s = ps.source(i, j as usize);
            e.0 += w * s.x;
            e.1 += w * s.y;
            e.2 += w * s.intensity;
            o[0] = s.x;
            o[1] = s.y;
            o[2] = s.intensity;
        }
    }
    let mut bg_v = 0.0;
    let mut var = [(0.0, 0.0, 0.0); K];
    for (v, &wm) in values.chunks_exact(stride).zip(weights) {
        let w = wm * inv;
        let d = v[0] - bg_m;
        bg_v += w * d * d;
        for ((e, s), &(mx, my, ml)) in var.iter_mut().zip(v[1..].chunks_exact(3)).zip(&mean) {
            e.0 += w * (s[0] - mx) * (s[0] - mx);
            e.1 += w * (s[1] - my) * (s[1] - my);
            e.2 += w * (s[2] - ml) * (s[2] - ml);
        }
    }
    Moments {
        background_mean: bg_m,
        background_var: bg_v,
        mean: mean.to_vec(),
        var: var.to_vec(),
    }
}

/// The sums of [`moments`] for `K` sources, held in registers (the same
/// operations in the same order).
fn moments_of<const K: usize>(
    ps: &ParticleSet,
    al: &Alignment,
    weights: &[Real],
    inv: Real,
) -> Moments {
    let mut bg_m = 0.0;
    let mut mean = [(0.0, 0.0, 0.0); K];
    for ((&i, pm), &wm) in al.members.iter().zip(al.perm.chunks_exact(K)).zip(weights) {
        let w = wm * inv;
        bg_m += w * ps.background(i);
        for (e, &j) in mean.iter_mut().zip(pm) {
            let s = ps.source(i, j);
            e.0 += w * s.x;
            e.1 += w * s.y;
            e.2 += w * s.intensity;
        }
    }
    let mut bg_v = 0.0;
    let mut var = [(0.0, 0.0, 0.0); K];
    for ((&i, pm), &wm) in al.members.iter().zip(al.perm.chunks_exact(K)).zip(weights) {
        let w = wm * inv;
        let d = ps.background(i) - bg_m;
        bg_v += w * d * d;
        for ((e, &j), &(mx, my, ml)) in var.iter_mut().zip(pm).zip(&mean) {
            let s = ps.source(i, j);
            e.0 += w * (s.x - mx) * (s.x - mx);
            e.1 += w * (s.y - my) * (s.y - my);
            e.2 += w * (s.intensity - ml) * (s.intensity - ml);
        }
    }
    Moments {
        background_mean: bg_m,
        background_var: bg_v,
        mean: mean.to_vec(),
        var: var.to_vec(),
    }
}

/// Weighted means and (biased, weighted) variances of the aligned subset.
pub fn moments(ps: &ParticleSet, al: &Alignment, weights: &[Real]) -> Moments {
    let k = al.k;
    let wsum: Real = weights.iter().sum();
    let inv = if wsum > 0.0 { 1.0 / wsum } else { 0.0 };
    match k {
        1 => return moments_of::<1>(ps, al, weights, inv),
        2 => return moments_of::<2>(ps, al, weights, inv),
        3 => return moments_of::<3>(ps, al, weights, inv),
        4 => return moments_of::<4>(ps, al, weights, inv),
        _ => {}
    }
    let mut bg_m = 0.0;
    let mut mean = vec![(0.0, 0.0, 0.0); k];
    for (m, &i) in al.members.iter().enumerate() {
        let w = weights[m] * inv;
        bg_m += w * ps.background(i);
        for slot in 0..k {
            let s = ps.source(i, al.perm[m * k + slot]);
            let e = &mut mean[slot];
            e.0 += w * s.x;
            e.1 += w * s.y;
            e.2 += w * s.intensity;
        }
    }
    let mut bg_v = 0.0;
    let mut var = vec![(0.0, 0.0, 0.0); k];
    for (m, &i) in al.members.iter().enumerate() {
        let w = weights[m] * inv;
        let d = ps.background(i) - bg_m;
        bg_v += w * d * d;
        for slot in 0..k {
            let s = ps.source(i, al.perm[m * k + slot]);
            let (mx, my, ml) = mean[slot];
            let e = &mut var[slot];
            e.0 += w * (s.x - mx) * (s.x - mx);
            e.1 += w * (s.y - my) * (s.y - my);
            e.2 += w * (s.intensity - ml) * (s.intensity - ml);
        }
    }
    Moments {
        background_mean: bg_m,
        background_var: bg_v,
        mean,
        var,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_core::physics::Source;

    #[test]
    fn exhaustive_match() {
        let src = [(10.0, 0.0), (0.0, 0.0), (5.0, 5.0)];
        let reference = [(0.1, 0.0), (5.0, 4.9), (9.9, 0.1)];
        let mut out = [0; 3];
        match_sources(&src, &reference, &mut out);
        assert_eq!(out, [1, 2, 0]);
    }

    #[test]
    fn four_wide_matches_are_the_scalar_ones() {
        use radloc_core::rng::{Stream, stream_rng};
        use rand::RngExt;
        let mut rng = stream_rng(7, 0, Stream::Detector);
        // Up to 8 the runs are four wide (exhaustive, then greedy); 9 is
        // the scalar fallback.
        for k in 2..=9 {
            // 23 particles (not a multiple of four), positions on a coarse
            // grid so that exact ties between permutations occur.
            let n = 23;
            let mut ps = ParticleSet::zeros(n, k);
            for i in 0..n {
                let src: Vec<Source> = (0..k)
                    .map(|_| Source {
                        x: rng.random_range(0..4) as f64 * 0.5,
                        y: rng.random_range(0..4) as f64 * 0.5,
                        intensity: 1.0,
                    })
                    .collect();
                ps.set_particle(i, 500.0, &src);
            }
            let target: Vec<(Real, Real)> = (0..k)
                .map(|j| (0.25 + 0.5 * j as f64, 0.75 - 0.25 * j as f64))
                .collect();
            let (lo, hi) = (1, n);
            let mut wide = vec![0u8; (hi - lo) * k];
            match_run_any(&ps, k, lo, hi, &target, &mut wide);
            let mut ties = 0;
            for i in lo..hi {
                let src: Vec<(Real, Real)> = (0..k)
                    .map(|j| (ps.source(i, j).x, ps.source(i, j).y))
                    .collect();
                let mut out = vec![0usize; k];
                match_sources(&src, &target, &mut out);
                let got: Vec<usize> = wide[(i - lo) * k..(i - lo + 1) * k]
                    .iter()
                    .map(|&v| usize::from(v))
                    .collect();
                assert_eq!(got, out, "k = {k}, particle {i}");
                if (3..=EXHAUSTIVE_MAX).contains(&k) {
                    let (best, second) = match_exhaustive(&src, &target, &mut out);
                    ties += usize::from(best == second);
                } else if k > EXHAUSTIVE_MAX {
                    // Equal pair costs: the greedy's first-found rule decides.
                    let mut costs: Vec<u64> = src
                        .iter()
                        .flat_map(|a| {
                            target.iter().map(move |b| {
                                ((a.0 - b.0) * (a.0 - b.0) + (a.1 - b.1) * (a.1 - b.1)).to_bits()
                            })
                        })
                        .collect();
                    let all = costs.len();
                    costs.sort_unstable();
                    costs.dedup();
                    ties += usize::from(costs.len() < all);
                }
            }
            if k > 2 {
                assert!(ties > 0, "k = {k}: the test must hold ties");
            }
        }
    }

    #[test]
    fn greedy_match_for_many_sources() {
        let src: Vec<_> = (0..6).rev().map(|i| (i as f64 * 3.0, 1.0)).collect();
        let reference: Vec<_> = (0..6).map(|i| (i as f64 * 3.0 + 0.2, 1.0)).collect();
        let mut out = [0; 6];
        match_sources(&src, &reference, &mut out);
        assert_eq!(out, [5, 4, 3, 2, 1, 0]);
    }

    #[test]
    fn cached_alignment_is_the_same() {
        let mut ps = ParticleSet::zeros(9, 3);
        let s = |x: f64, y: f64| Source {
            x,
            y,
            intensity: 1.0 + x,
        };
        for i in 0..9 {
            let d = 0.05 * i as f64;
            let v = [s(1.0 + d, 1.0), s(5.0, 5.0 - d), s(9.0 - d, 1.0 + d)];
            let o = match i % 3 {
                0 => [v[0], v[1], v[2]],
                1 => [v[2], v[0], v[1]],
                _ => [v[1], v[2], v[0]],
            };
            ps.set_particle(i, 400.0, &o);
        }
        let members: Vec<usize> = (0..9).collect();
        let mut cache = ReferenceMatch::default();
        for w in [[1.0; 9], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]] {
            let a = align_subset(&ps, &members, &w, 4);
            let b = align_subset_cached(&ps, &members, &w, 4, 7, &mut cache);
            assert_eq!(a.perm, b.perm);
            assert_eq!(cache.key, Some((3, 4, 7)));
        }
        // A subset of the members reuses the same cache.
        let a = align_subset(&ps, &members[2..], &[1.0; 7], 4);
        let b = align_subset_cached(&ps, &members[2..], &[1.0; 7], 4, 7, &mut cache);
        assert_eq!(a.perm, b.perm);
    }

    #[test]
    fn reused_mean_matches_are_the_fresh_ones() {
        // Particles of three sources in shuffled order: a group A about
        // (0, 0), (10, 0), (5, 8), a group B with the first source 2 m to
        // the left and the third 6 m higher, and
        // scattered particles whose best match depends on where the mean
        // is. The weight moves from A to B step by step (the aligned mean
        // moves a little each time), then jumps back. Every alignment
        // equals the one made from scratch.
        let n = 300;
        let mut ps = ParticleSet::zeros(n, 3);
        let mut u = 0.5f64;
        let mut next = || {
            u = (u * 3.7 + 0.123).fract();
            u
        };
        let src = |x: f64, y: f64| Source {
            x,
            y,
            intensity: 1000.0,
        };
        for i in 0..n {
            let mut v = match i % 3 {
                0 => [src(0.0, 0.0), src(10.0, 0.0), src(5.0, 8.0)],
                1 => [src(-2.0, 0.0), src(10.0, 0.0), src(5.0, 14.0)],
                _ => [
                    src(10.0 * next(), 12.0 * next()),
                    src(10.0 * next(), 12.0 * next()),
                    src(10.0 * next(), 12.0 * next()),
                ],
            };
            for s in v.iter_mut().take(2) {
                s.x += 0.3 * next();
                s.y += 0.3 * next();
            }
            v.rotate_left(i % 5 % 3);
            ps.set_particle(i, 500.0, &v);
        }
        let members: Vec<usize> = (0..n).collect();
        let mut cache = ReferenceMatch::default();
        let mut first: Option<Vec<usize>> = None;
        let mut flips = 0;
        for step in 0..70 {
            let f = if step < 60 { step as f64 / 60.0 } else { 0.1 };
            let w: Vec<f64> = (0..n)
                .map(|i| match i % 3 {
                    0 => 1.0 - f,
                    1 => f,
                    _ => 0.01,
                })
                .collect();
            let fresh = align_subset(&ps, &members, &w, 0);
            let cached = align_subset_cached(&ps, &members, &w, 0, 1, &mut cache);
            assert_eq!(fresh.perm, cached.perm, "step {step}");
            // The moments straight from the cache are the same numbers.
            let a = moments(&ps, &fresh, &w);
            let b = moments_cached(&ps, &members, &w, 0, 1, &mut cache);
            assert_eq!(a.mean, b.mean, "step {step}");
            assert_eq!(a.var, b.var, "step {step}");
            assert_eq!(a.background_mean, b.background_mean);
            assert_eq!(a.background_var, b.background_var);
            if let Some(p) = &first {
                flips = flips.max(p.iter().zip(&fresh.perm).filter(|(a, b)| a != b).count());
            } else {
                first = Some(fresh.perm.clone());
            }
        }
        // The test means something: matches changed as the mean moved, and
        // the cache holds kept matches.
        assert!(flips > 0);
        assert!(cache.pass2_slack.iter().any(|&s| s > 0.0));
    }

    #[test]
    fn cached_moments_of_many_sources_are_the_plain_ones() {
        // Five to nine sources (the greedy match; up to eight in registers,
        // nine by the general sums): moments_cached gives the numbers of
        // moments over align_subset, bit for bit, for two weightings.
        for k in 5..=9usize {
            let n = 203;
            let mut ps = ParticleSet::zeros(n, k);
            let mut u = 0.4f64;
            let mut next = || {
                u = (u * 3.7 + 0.123).fract();
                u
            };
            for i in 0..n {
                let mut v: Vec<Source> = (0..k)
                    .map(|j| Source {
                        x: 4.0 * j as f64 + next(),
                        y: 3.0 * (j % 3) as f64 + next(),
                        intensity: 1000.0 * (1.0 + next()),
                    })
                    .collect();
                v.rotate_left(i % k);
                ps.set_particle(i, 400.0 + next(), &v);
            }
            let members: Vec<usize> = (0..n).filter(|i| i % 7 != 3).collect();
            let mut cache = ReferenceMatch::default();
            for step in 0..2 {
                let w: Vec<f64> = members
                    .iter()
                    .map(|&i| 1.0 + ((i * (step + 2)) % 11) as f64)
                    .collect();
                let plain = moments(&ps, &align_subset(&ps, &members, &w, members[5]), &w);
                let cached = moments_cached(&ps, &members, &w, members[5], 3, &mut cache);
                assert_eq!(plain.mean, cached.mean, "k {k} step {step}");
                assert_eq!(plain.var, cached.var, "k {k} step {step}");
                assert_eq!(plain.background_mean, cached.background_mean);
                assert_eq!(plain.background_var, cached.background_var);
                assert_eq!(plain.mean.len(), k);
            }
        }
    }

    #[test]
    fn equal_x_sources_are_told_apart() {
        // Two sources sharing x = 5; sorting by x could not separate them.
        let mut ps = ParticleSet::zeros(4, 3);
        let a = Source {
            x: 5.0,
            y: 2.0,
            intensity: 100.0,
        };
        let b = Source {
            x: 5.0,
            y: 8.0,
            intensity: 900.0,
        };
        ps.set_particle(0, 500.0, &[a, b]);
        ps.set_particle(1, 500.0, &[b, a]);
        ps.set_particle(2, 500.0, &[a, b]);
        ps.set_particle(3, 500.0, &[b, a]);
        let w = [0.25; 4];
        let al = align_subset(&ps, &[0, 1, 2, 3], &w, 0);
        let m = moments(&ps, &al, &w);
        assert!((m.mean[0].1 - 2.0).abs() < 1e-12 && (m.mean[1].1 - 8.0).abs() < 1e-12);
        assert!((m.mean[0].2 - 100.0).abs() < 1e-12);
        assert!(m.var[0].1 < 1e-12 && m.var[1].1 < 1e-12);
    }
}
