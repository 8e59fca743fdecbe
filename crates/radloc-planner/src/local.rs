//! Local planner: the entropy criterion (paper §"Control algorithm", eq. 13;
//! algorithm.md §5.4).
//!
//! For each feasible candidate with end position p', the noise-free reading
//! of the current estimate θ̂ is predicted, λ'(p', θ̂) = λ·e^(−τλ) with
//! λ = λ̂_B + Σ_j λ̂_j / ((x̂_j − φ')² + (ŷ_j − ψ')² + D²) (eqs. 6-7; for
//! r̂ = 0 the sum is empty and λ = λ̂_B, the estimated background). That
//! reading is treated as a measurement: every particle is weighted with it
//! on top of its current normalised weight, the weights are normalised and
//! H(u) = −Σ w_i ln w_i ([`View32::entropy_after`], single-precision rates,
//! to 1e-5 nats; [`ParticleFilter::entropy_after`] is the f64 reference).
//! The lowest entropy wins. Entropies are rescaled ([`rescale`]): by the
//! maximum (paper, f = H / max H) or, as an option, min–max.

use radloc_core::math::{Point, Real};
use radloc_core::physics::{Source, dead_time, expected_rate};
use radloc_core::scenario::{DetectorParams, EntropyScaling};
use radloc_filter::{Estimate, ParticleFilter, View32};

/// The estimate's sources as plain [`Source`]s (all r̂ of them, valid or
/// not: θ̂ is the whole estimate).
pub fn estimate_sources(estimate: &Estimate) -> Vec<Source> {
    estimate.as_sources()
}

/// The noise-free detected rate λ'(p, θ̂) (cps) of the estimate at `p`.
pub fn hypothetical_reading(
    estimate: &Estimate,
    sources: &[Source],
    p: Point,
    detector: &DetectorParams,
) -> Real {
    dead_time(
        expected_rate(p, estimate.background, sources, detector.height),
        detector.dead_time,
    )
}

/// Entropy H(u) after the hypothetical reading at each of `points`, into
/// `out` (cleared first). One pass over the particles per point, in single
/// precision through `view` (loaded here; [`radloc_filter::view32`]).
pub fn entropies(
    filter: &ParticleFilter,
    estimate: &Estimate,
    detector: &DetectorParams,
    points: &[Point],
    view: &mut View32,
    out: &mut Vec<Real>,
) {
    out.clear();
    view.load(filter);
    let sources = estimate_sources(estimate);
    for &p in points {
        let nu = hypothetical_reading(estimate, &sources, p, detector);
        out.push(view.entropy_after(p, nu));
    }
}

/// Rescales criterion values in place. `Max`: v / max v (all 0 when the
/// maximum is not positive). `MinMax`: (v − min)/(max − min), all 0 when
/// they are equal.
pub fn rescale(values: &mut [Real], scaling: EntropyScaling) {
    if values.is_empty() {
        return;
    }
    let max = values.iter().copied().fold(Real::NEG_INFINITY, Real::max);
    match scaling {
        EntropyScaling::Max => {
            if max > 0.0 && max.is_finite() {
                values.iter_mut().for_each(|v| *v /= max);
            } else {
                values.fill(0.0);
            }
        }
        EntropyScaling::MinMax => {
            let min = values.iter().copied().fold(Real::INFINITY, Real::min);
            let span = max - min;
            if span > 0.0 && span.is_finite() {
                values.iter_mut().for_each(|v| *v = (*v - min) / span);
            } else {
                values.fill(0.0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_core::rng::{Stream, stream_rng};
    use radloc_core::scenario::Scenario;
    use radloc_filter::{EstimatedSource, FilterConfig, ParticleSet};

    #[test]
    fn rescaling() {
        let mut v = [2.0, 4.0, 3.0];
        rescale(&mut v, EntropyScaling::Max);
        assert_eq!(v, [0.5, 1.0, 0.75]);
        let mut v = [2.0, 4.0, 3.0];
        rescale(&mut v, EntropyScaling::MinMax);
        assert_eq!(v, [0.0, 1.0, 0.5]);
        let mut v = [3.0, 3.0];
        rescale(&mut v, EntropyScaling::MinMax);
        assert_eq!(v, [0.0, 0.0]);
    }

    fn est(bg: Real, sources: &[(Real, Real, Real)]) -> Estimate {
        Estimate {
            expected_count: sources.len() as Real,
            count: sources.len(),
            count_fallback: false,
            background: bg,
            sources: sources
                .iter()
                .map(|&(x, y, l)| EstimatedSource {
                    x,
                    y,
                    intensity: l,
                    var_x: 0.1,
                    var_y: 0.1,
                    valid: true,
                })
                .collect(),
        }
    }

    #[test]
    fn hypothetical_reading_by_hand() {
        let s = Scenario::reference_site();
        // r̂ = 0: the estimated background through the dead time.
        let e0 = est(480.0, &[]);
        let r0 = hypothetical_reading(&e0, &[], Point::new(3.0, 3.0), &s.detector);
        assert!((r0 - 480.0 * (-480.0 * 2e-5f64).exp()).abs() < 1e-9);
        // One source of 1000 cps at 1 m, 3-4-5 away, D = 0.5.
        let e1 = est(500.0, &[(3.0, 4.0, 1000.0)]);
        let src = estimate_sources(&e1);
        let l = 500.0 + 1000.0 / 25.25;
        let r1 = hypothetical_reading(&e1, &src, Point::new(0.0, 0.0), &s.detector);
        assert!((r1 - l * (-l * 2e-5f64).exp()).abs() < 1e-9);
    }

    #[test]
    fn informative_positions_have_lower_entropy() {
        // Two equally weighted hypotheses: a source at (5, 5) or at (15, 5).
        // A reading next to either one tells them apart (low entropy); one
        // equidistant from both does not (entropy ln 2).
        let s = Scenario::reference_site();
        let cfg = FilterConfig::from_scenario(&s);
        let mut ps = ParticleSet::zeros(2, 2);
        ps.set_particle(
            0,
            500.0,
            &[Source {
                x: 5.0,
                y: 5.0,
                intensity: 5000.0,
            }],
        );
        ps.set_particle(
            1,
            500.0,
            &[Source {
                x: 15.0,
                y: 5.0,
                intensity: 5000.0,
            }],
        );
        let pf = ParticleFilter::from_particles(cfg, ps, stream_rng(1, 0, Stream::Filter));
        let e = est(500.0, &[(5.0, 5.0, 5000.0)]);
        let mut view = View32::default();
        let mut h = Vec::new();
        let pts = [Point::new(5.5, 5.0), Point::new(10.0, 5.0)];
        entropies(&pf, &e, &s.detector, &pts, &mut view, &mut h);
        assert!(h[0] < 1e-6, "{h:?}");
        // Single-precision rates: ln 2 to 1e-6.
        assert!((h[1] - std::f64::consts::LN_2).abs() < 1e-6, "{h:?}");
    }
}
