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
    align_subset_cached(
        ps,
        members,
        weights,
        reference,
        0,
        &mut ReferenceMatch::default(),
    )
}

/// Pass-1 permutations (to the reference particle) of every particle with
/// a given source count, valid while the particle set and the reference
/// are unchanged (between resamplings the set is static).
#[derive(Debug, Clone, Default)]
pub struct ReferenceMatch {
    /// (source count, reference particle, particle-set epoch).
    pub key: Option<(usize, usize, u64)>,
    /// `perm[i * k + slot]` for particles i with the key's count.
    pub perm: Vec<u8>,
}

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
    let k = ps.count(reference);
    let mut al = Alignment {
        k,
        members: members.to_vec(),
        perm: vec![0; members.len() * k],
    };
    if k <= 1 {
        return al;
    }
    let key = (k, reference, epoch);
    let mut src = vec![(0.0, 0.0); k];
    let mut out = vec![0usize; k];
    if cache.key != Some(key) {
        let target = positions(ps, reference, k);
        cache.perm.clear();
        cache.perm.resize(ps.len() * k, 0);
        for i in (0..ps.len()).filter(|&i| ps.count(i) == k) {
            for (j, s) in src.iter_mut().enumerate() {
                let q = ps.source(i, j);
                *s = (q.x, q.y);
            }
            match_sources(&src, &target, &mut out);
            for (slot, &o) in out.iter().enumerate() {
                cache.perm[i * k + slot] = o as u8;
            }
        }
        cache.key = Some(key);
    }
    for (m, &i) in members.iter().enumerate() {
        for slot in 0..k {
            al.perm[m * k + slot] = cache.perm[i * k + slot] as usize;
        }
    }
    let target: Vec<(Real, Real)> = mean_positions(ps, &al, weights);
    for (m, &i) in members.iter().enumerate() {
        for (j, s) in src.iter_mut().enumerate() {
            let q = ps.source(i, j);
            *s = (q.x, q.y);
        }
        match_sources(&src, &target, &mut al.perm[m * k..(m + 1) * k]);
    }
    al
}

/// Weighted mean positions of the aligned subset (the pass-2 target).
fn mean_positions(ps: &ParticleSet, al: &Alignment, weights: &[Real]) -> Vec<(Real, Real)> {
    let k = al.k;
    let wsum: Real = weights.iter().sum();
    let inv = if wsum > 0.0 { 1.0 / wsum } else { 0.0 };
    let mut mean = vec![(0.0, 0.0); k];
    for (m, &i) in al.members.iter().enumerate() {
        let w = weights[m] * inv;
        for (slot, e) in mean.iter_mut().enumerate() {
            let s = ps.source(i, al.perm[m * k + slot]);
            e.0 += w * s.x;
            e.1 += w * s.y;
        }
    }
    mean
}

/// Weighted means and (biased, weighted) variances of the aligned subset.
pub fn moments(ps: &ParticleSet, al: &Alignment, weights: &[Real]) -> Moments {
    let k = al.k;
    let wsum: Real = weights.iter().sum();
    let inv = if wsum > 0.0 { 1.0 / wsum } else { 0.0 };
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
