//! Regularisation after resampling (algorithm.md §3.5): per source count,
//! a Gaussian jitter with the Musso bandwidth (Musso, Oudjane & Le Gland,
//! "Improving regularised particle filters", in *Sequential Monte Carlo
//! Methods in Practice*, 2001, doi:10.1007/978-1-4757-3437-9_12), then
//! dissolving of hypotheses that left the boundary, then birth and death.

use crate::align::{align_subset, moments};
use crate::particles::ParticleSet;
use radloc_core::Region;
use radloc_core::math::{Point, Real};
use radloc_core::physics::{Source, lower_true_rate};
use radloc_core::rng::RadRng;
use radloc_core::scenario::{BirthProposal, FilterParams};
use rand::RngExt;
use rand_distr::{Distribution, Poisson, StandardNormal};

/// The Musso optimal Gaussian-kernel bandwidth for a state of dimension `d`
/// and `n` particles: h = A(d)·n^(−1/(d+4)), A(d) = (4/(d+2))^(1/(d+4)).
pub fn musso_bandwidth(d: usize, n: usize) -> Real {
    let d = d as Real;
    let e = 1.0 / (d + 4.0);
    (4.0 / (d + 2.0)).powf(e) * (n as Real).powf(-e)
}

/// What one regularisation did (for diagnostics).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MoveCounts {
    pub dissolved: usize,
    pub births: usize,
    pub deaths: usize,
    /// Particles whose moves the measurement history rejected
    /// (`filter.history_moves`).
    pub rejected: usize,
}

fn normal(rng: &mut RadRng) -> Real {
    StandardNormal.sample(rng)
}

/// Reflects `v` into [lo, hi].
pub fn reflect(v: Real, lo: Real, hi: Real) -> Real {
    let mut v = v;
    for _ in 0..4 {
        if v < lo {
            v = 2.0 * lo - v;
        } else if v > hi {
            v = 2.0 * hi - v;
        } else {
            return v;
        }
    }
    v.clamp(lo, hi)
}

/// Jitters every subset of equal source count of the freshly resampled set
/// `ps` (weights 1/N). `reference_weight[m]` is the pre-resampling weight of
/// particle m's ancestor; the highest one in a subset is its alignment
/// reference. Dissolves sources that left the boundary or whose intensity
/// fell to zero or below.
pub fn jitter(
    ps: &mut ParticleSet,
    reference_weight: &[Real],
    params: &FilterParams,
    region: &Region,
    rng: &mut RadRng,
) -> usize {
    let xi = params.xi;
    jitter_scaled(ps, reference_weight, params, region, rng, |d, nk| {
        musso_bandwidth(d, nk) / xi
    })
}

/// The random-walk scale 2.38/√d of a Metropolis move of a d-dimensional
/// state, relative to the posterior's spread (Gelman, Roberts & Gilks,
/// "Efficient Metropolis jumping rules", Bayesian Statistics 5, 1996).
pub fn random_walk_scale(d: usize) -> Real {
    2.38 / (d as Real).sqrt()
}

/// [`jitter`] with the bandwidth `scale(d, n_k)` (relative to the
/// subset's spread, d = 1 + 3k) instead of the Musso one over ξ.
pub fn jitter_scaled(
    ps: &mut ParticleSet,
    reference_weight: &[Real],
    params: &FilterParams,
    region: &Region,
    rng: &mut RadRng,
    scale: impl Fn(usize, usize) -> Real,
) -> usize {
    let n = ps.len();
    let mut by_count: Vec<Vec<usize>> = vec![Vec::new(); ps.r_max() + 1];
    for i in 0..n {
        by_count[ps.count(i)].push(i);
    }
    let mut dissolved = 0;
    for (k, members) in by_count.iter().enumerate() {
        let nk = members.len();
        if nk < 2 {
            continue;
        }
        let d = 1 + 3 * k;
        let h = scale(d, nk);
        let reference = *members
            .iter()
            .max_by(|&&a, &&b| {
                reference_weight[a]
                    .total_cmp(&reference_weight[b])
                    .then(b.cmp(&a))
            })
            .expect("non-empty subset");
        let ones = vec![1.0; nk];
        let al = align_subset(ps, members, &ones, reference);
        let mom = moments(ps, &al, &ones);
        let sb = mom.background_var.sqrt() * h;
        let sd: Vec<(Real, Real, Real)> = mom
            .var
            .iter()
            .map(|&(vx, vy, vl)| (vx.sqrt() * h, vy.sqrt() * h, vl.sqrt() * h))
            .collect();
        for (m, &i) in members.iter().enumerate() {
            if sb > 0.0 {
                let b = ps.background(i) + sb * normal(rng);
                ps.bg[i] = reflect(b, params.background_min, params.background_max);
            }
            for slot in 0..k {
                let j = al.perm[m * k + slot];
                let (ax, ay, al_) = sd[slot];
                if ax == 0.0 && ay == 0.0 && al_ == 0.0 {
                    continue;
                }
                let s = ps.source(i, j);
                let moved = Source {
                    x: s.x + ax * normal(rng),
                    y: s.y + ay * normal(rng),
                    intensity: s.intensity + al_ * normal(rng),
                };
                ps.set_source(i, j, moved);
            }
        }
    }
    // Dissolve: positions outside the outer boundary, non-positive intensity.
    for i in 0..n {
        let mut j = 0;
        while j < ps.count(i) {
            let s = ps.source(i, j);
            if s.intensity.is_nan()
                || s.intensity <= 0.0
                || !region.in_boundary(Point::new(s.x, s.y))
            {
                ps.remove_source(i, j);
                dissolved += 1;
            } else {
                j += 1;
            }
        }
    }
    dissolved
}

/// Birth and death per particle (algorithm.md §3.5 step 5): one u ~ U(0,1)
/// each; death if u < p_D and r > 0; birth if p_D ≤ u < p_D + p_B and
/// r < r_max, near the newest measurement (φ, ψ, ν).
pub fn birth_death(
    ps: &mut ParticleSet,
    params: &FilterParams,
    region: &Region,
    at: Point,
    nu: Real,
    height: Real,
    dead_time: Real,
    rng: &mut RadRng,
) -> (usize, usize) {
    let mut births = 0;
    let mut deaths = 0;
    let birth_rate = match params.birth_proposal {
        BirthProposal::Measured => nu,
        BirthProposal::DeadTimeAware => lower_true_rate(nu, dead_time).unwrap_or(nu),
    };
    for i in 0..ps.len() {
        let u: Real = rng.random();
        let r = ps.count(i);
        if u < params.death_probability {
            if r > 0 {
                let j = rng.random_range(0..r);
                ps.remove_source(i, j);
                deaths += 1;
            }
        } else if u < params.death_probability + params.birth_probability && r < ps.r_max() {
            let mut pos = None;
            for _ in 0..1000 {
                let p = Point::new(
                    at.x + params.birth_sigma * normal(rng),
                    at.y + params.birth_sigma * normal(rng),
                );
                if region.in_boundary(p) {
                    pos = Some(p);
                    break;
                }
            }
            let Some(p) = pos else { continue };
            let mean = birth_rate * (p.dist2(at) + height * height);
            if !(mean > 0.0 && mean.is_finite()) {
                continue;
            }
            let Ok(pois) = Poisson::new(mean) else {
                continue;
            };
            let lambda: Real = pois.sample(rng);
            if lambda > 0.0 {
                ps.push_source(
                    i,
                    Source {
                        x: p.x,
                        y: p.y,
                        intensity: lambda,
                    },
                );
                births += 1;
            }
        }
    }
    (births, deaths)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn musso_bandwidth_by_hand() {
        // d = 4 (one source), n = 10 000: A = (4/6)^(1/8) = 0.950580,
        // n^(−1/8) = 10^(−0.5) = 0.316228, h = 0.300600.
        let h = musso_bandwidth(4, 10_000);
        assert!((h - (2.0f64 / 3.0).powf(0.125) * 0.1f64.sqrt()).abs() < 1e-12);
        assert!((h - 0.300_600).abs() < 1e-6, "{h}");
        // d = 1 (background only), n = 32: A = (4/3)^(1/5), n^(−1/5) = 1/2.
        let h1 = musso_bandwidth(1, 32);
        assert!((h1 - 0.5 * (4.0f64 / 3.0).powf(0.2)).abs() < 1e-12);
    }

    #[test]
    fn random_walk_scale_by_hand() {
        // d = 4: 2.38 / 2 = 1.19; d = 1: 2.38.
        assert!((random_walk_scale(4) - 1.19).abs() < 1e-12);
        assert!((random_walk_scale(1) - 2.38).abs() < 1e-12);
    }

    #[test]
    fn reflection() {
        assert_eq!(reflect(240.0, 250.0, 750.0), 260.0);
        assert_eq!(reflect(760.0, 250.0, 750.0), 740.0);
        assert_eq!(reflect(500.0, 250.0, 750.0), 500.0);
        let v = reflect(1e9, 250.0, 750.0);
        assert!((250.0..=750.0).contains(&v));
    }
}
