//! The estimate of the particle set (paper eqs. 11-12, algorithm.md §3.6).

use crate::align::{ReferenceMatch, align_subset, moments, moments_cached};
use crate::particles::ParticleSet;
use radloc_core::math::{Point, Real};
use radloc_core::physics::{Source, source_rate};
use serde::{Deserialize, Serialize};

/// Weight under which a source count is taken to hold no weight.
pub const EMPTY_COUNT_WEIGHT: Real = 1e-3;

/// One estimated source.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EstimatedSource {
    pub x: Real,
    pub y: Real,
    /// Mean count rate at 1 m (cps).
    pub intensity: Real,
    pub var_x: Real,
    pub var_y: Real,
    /// var_x and var_y below the validity threshold (1.5 m²).
    pub valid: bool,
}

impl EstimatedSource {
    /// Position and intensity as a plain [`Source`].
    pub fn source(&self) -> Source {
        Source {
            x: self.x,
            y: self.y,
            intensity: self.intensity,
        }
    }
}

/// The filter's estimate at one iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// E\[r\] = Σ w_i r_i, unrounded.
    pub expected_count: Real,
    /// The source count whose particles make the estimate.
    pub count: usize,
    /// True when floor(E\[r\] + 0.5) held no weight and a neighbour was used.
    pub count_fallback: bool,
    /// Weighted mean background of the estimate's particles (cps).
    pub background: Real,
    pub sources: Vec<EstimatedSource>,
}

impl Estimate {
    /// The valid hypotheses.
    pub fn valid_sources(&self) -> impl Iterator<Item = &EstimatedSource> {
        self.sources.iter().filter(|s| s.valid)
    }

    /// The true rate (cps, no dead time) the estimate predicts at `p` for a
    /// detector at `height`: its background and its valid sources.
    pub fn predicted_rate(&self, p: Point, height: Real) -> Real {
        self.background
            + self
                .valid_sources()
                .map(|s| source_rate(s.intensity, p.dist2(Point::new(s.x, s.y)), height))
                .sum::<Real>()
    }

    /// Every hypothesis as a plain [`Source`], valid or not.
    pub fn as_sources(&self) -> Vec<Source> {
        self.sources.iter().map(EstimatedSource::source).collect()
    }

    /// The valid hypotheses as plain [`Source`]s.
    pub fn valid_as_sources(&self) -> Vec<Source> {
        self.valid_sources().map(EstimatedSource::source).collect()
    }

    /// Positions of the valid sources (the sources found).
    pub fn found_positions(&self) -> Vec<Point> {
        self.valid_sources().map(|s| Point::new(s.x, s.y)).collect()
    }
}

/// Picks the source count of the estimate: r̂ = floor(E\[r\] + 0.5), or, if
/// that count holds (almost) no weight, the nearest count that holds
/// weight, the more probable one on a tie.
pub fn choose_count(mass: &[Real], expected: Real) -> (usize, bool) {
    let rmax = mass.len() - 1;
    let rhat = ((expected + 0.5).floor().max(0.0) as usize).min(rmax);
    if mass[rhat] >= EMPTY_COUNT_WEIGHT {
        return (rhat, false);
    }
    let best = (0..=rmax)
        .filter(|&r| mass[r] >= EMPTY_COUNT_WEIGHT)
        .min_by(|&a, &b| {
            a.abs_diff(rhat)
                .cmp(&b.abs_diff(rhat))
                .then(mass[b].total_cmp(&mass[a]))
        });
    match best {
        Some(r) => (r, true),
        // No count holds 0.1 % of the weight: take the heaviest.
        None => (
            (0..=rmax)
                .max_by(|&a, &b| mass[a].total_cmp(&mass[b]).then(b.cmp(&a)))
                .unwrap_or(0),
            true,
        ),
    }
}

/// The estimate of `ps` under normalised weights `w`.
pub fn estimate(ps: &ParticleSet, w: &[Real], valid_variance: Real) -> Estimate {
    estimate_with(ps, w, valid_variance, None)
}

/// [`estimate`] reusing the pass-1 alignment of `cache` while the particle
/// set (its `epoch`) and the reference particle are unchanged: the same
/// result for less work.
pub fn estimate_with(
    ps: &ParticleSet,
    w: &[Real],
    valid_variance: Real,
    cache: Option<(u64, &mut ReferenceMatch)>,
) -> Estimate {
    let mut mass = vec![0.0; ps.r_max() + 1];
    let mut expected = 0.0;
    // A run of particles with the same count (the set is mostly sorted by
    // count) sums in a register: the same additions in the same order as
    // `mass[r] += w` particle by particle, without a store in the chain.
    let counts = &ps.r[..w.len().min(ps.len())];
    let mut i = 0;
    while i < counts.len() {
        let r = counts[i] as usize;
        let mut acc = mass[r];
        let rr = r as Real;
        while i < counts.len() && counts[i] as usize == r {
            acc += w[i];
            expected += w[i] * rr;
            i += 1;
        }
        mass[r] = acc;
    }
    // Σ w = 1 only up to round-off: keep E[r] within 0..r_max.
    let expected = expected.clamp(0.0, ps.r_max() as Real);
    let (count, count_fallback) = choose_count(&mass, expected);
    // Particles whose weight is below 1e-12 of the subset's largest change
    // the means by less than that relative amount: they are left out.
    // The largest weight of the subset, in eight independent lanes (a
    // maximum does not depend on the order it is taken in).
    // Particle i in lane i mod 8, eight at a time.
    let mut lanes = [0.0 as Real; 8];
    let (mut c8, mut w8) = (counts.chunks_exact(8), w.chunks_exact(8));
    for (cs, ws) in (&mut c8).zip(&mut w8) {
        for (l, lane) in lanes.iter_mut().enumerate() {
            if cs[l] as usize == count {
                *lane = lane.max(ws[l]);
            }
        }
    }
    for ((&r, &wi), lane) in c8.remainder().iter().zip(w8.remainder()).zip(&mut lanes) {
        if r as usize == count {
            *lane = lane.max(wi);
        }
    }
    let wmax = lanes.into_iter().fold(0.0, Real::max);
    let floor = wmax * 1e-12;
    // The members and their weights in one pass (every particle has a
    // weight: `counts` covers the set).
    let mut members: Vec<usize> = Vec::with_capacity(counts.len());
    let mut mw: Vec<Real> = Vec::with_capacity(counts.len());
    for (i, (&r, &wi)) in counts.iter().zip(w).enumerate() {
        if r as usize == count && (wi > floor || wmax == 0.0) {
            members.push(i);
            mw.push(wi);
        }
    }
    if members.is_empty() {
        return Estimate {
            expected_count: expected,
            count,
            count_fallback,
            background: 0.0,
            sources: Vec::new(),
        };
    }
    let mw = if mw.iter().sum::<Real>() > 0.0 {
        mw
    } else {
        vec![1.0; members.len()]
    };
    let reference = members[mw
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0)))
        .map(|(m, _)| m)
        .unwrap()];
    let mom = match cache {
        Some((epoch, c)) => moments_cached(ps, &members, &mw, reference, epoch, c),
        None => moments(ps, &align_subset(ps, &members, &mw, reference), &mw),
    };
    let sources = mom
        .mean
        .iter()
        .zip(&mom.var)
        .map(|(&(x, y, l), &(vx, vy, _))| EstimatedSource {
            x,
            y,
            intensity: l,
            var_x: vx,
            var_y: vy,
            valid: vx < valid_variance && vy < valid_variance,
        })
        .collect();
    Estimate {
        expected_count: expected,
        count,
        count_fallback,
        background: mom.background_mean,
        sources,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_core::physics::Source;

    #[test]
    fn count_choice() {
        assert_eq!(choose_count(&[0.0, 0.2, 0.8], 1.8), (2, false));
        assert_eq!(choose_count(&[0.6, 0.4], 0.4), (0, false));
        // E[r] = 2 from half r = 1, half r = 3: r = 2 holds nothing.
        assert_eq!(choose_count(&[0.0, 0.5, 0.0, 0.5], 2.0), (1, true));
        assert_eq!(choose_count(&[0.0, 0.4, 0.0, 0.6], 2.2), (3, true));
    }

    #[test]
    fn two_sources_with_swapped_labels() {
        // Half the particles list (S_a, S_b), half (S_b, S_a); the weighted
        // mean after alignment gives both sources, not their centroid.
        let a = Source {
            x: 12.0,
            y: 6.0,
            intensity: 19000.0,
        };
        let b = Source {
            x: 17.0,
            y: 3.0,
            intensity: 11000.0,
        };
        let n = 8;
        let mut ps = ParticleSet::zeros(n, 4);
        for i in 0..n {
            let jx = 0.1 * (i as f64 - 3.5);
            let a_i = Source { x: a.x + jx, ..a };
            let b_i = Source { y: b.y - jx, ..b };
            if i % 2 == 0 {
                ps.set_particle(i, 480.0 + i as f64, &[a_i, b_i]);
            } else {
                ps.set_particle(i, 480.0 + i as f64, &[b_i, a_i]);
            }
        }
        let w = vec![1.0 / n as f64; n];
        let e = estimate(&ps, &w, 1.5);
        assert_eq!(e.count, 2);
        assert!((e.expected_count - 2.0).abs() < 1e-12);
        let mut s = e.sources.clone();
        s.sort_by(|p, q| p.x.total_cmp(&q.x));
        assert!((s[0].x - 12.0).abs() < 1e-12 && (s[0].y - 6.0).abs() < 1e-12);
        assert!((s[1].x - 17.0).abs() < 1e-12 && (s[1].y - 3.0).abs() < 1e-12);
        assert!((s[0].intensity - 19000.0).abs() < 1e-9);
        // Offsets −0.35..0.35 in steps of 0.1: variance = 0.0525 m².
        assert!((s[0].var_x - 0.0525).abs() < 1e-12, "{}", s[0].var_x);
        assert!(s[0].var_y < 1e-20);
        assert!(s.iter().all(|x| x.valid));
        assert!((e.background - 483.5).abs() < 1e-12);
    }

    #[test]
    fn validity_threshold() {
        let mut ps = ParticleSet::zeros(2, 2);
        ps.set_particle(
            0,
            500.0,
            &[Source {
                x: 0.0,
                y: 0.0,
                intensity: 1.0,
            }],
        );
        ps.set_particle(
            1,
            500.0,
            &[Source {
                x: 3.0,
                y: 0.0,
                intensity: 1.0,
            }],
        );
        // var_x = 2.25 m² ≥ 1.5: not valid.
        let e = estimate(&ps, &[0.5, 0.5], 1.5);
        assert!((e.sources[0].var_x - 2.25).abs() < 1e-12);
        assert!(!e.sources[0].valid);
    }
}
