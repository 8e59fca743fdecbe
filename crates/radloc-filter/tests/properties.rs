//! Invariants of the filter under random measurement sequences: weights
//! finite and summing to one, every source hypothesis inside the outer
//! boundary after regularisation, source counts within 0..r_max, and no
//! NaN in the estimate.

use proptest::prelude::*;
use radloc_core::math::Point;
use radloc_core::measurement::Measurement;
use radloc_core::rng::{Stream, stream_rng};
use radloc_core::scenario::Scenario;
use radloc_filter::{FilterConfig, ParticleFilter};

fn small_site() -> Scenario {
    Scenario::load(None, &["filter.particles=300".into()]).unwrap()
}

fn check(pf: &ParticleFilter, s: &Scenario) -> Result<(), TestCaseError> {
    let w = pf.weights();
    prop_assert!(w.iter().all(|x| x.is_finite() && *x >= 0.0));
    let sum: f64 = w.iter().sum();
    prop_assert!((sum - 1.0).abs() < 1e-9, "weights sum to {}", sum);
    prop_assert!(pf.log_weights().iter().all(|l| !l.is_nan()));
    let ps = pf.particles();
    for i in 0..ps.len() {
        prop_assert!(ps.count(i) <= s.filter.max_sources);
        let b = ps.background(i);
        prop_assert!(
            (s.filter.background_min..=s.filter.background_max).contains(&b),
            "background {}",
            b
        );
        for j in 0..ps.count(i) {
            let src = ps.source(i, j);
            prop_assert!(
                s.region.in_boundary(Point::new(src.x, src.y)),
                "source {:?} outside",
                src
            );
            prop_assert!(src.intensity > 0.0 && src.intensity.is_finite());
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn invariants_hold(
        seed in 0u64..1000,
        readings in prop::collection::vec((0.0f64..24.0, 0.0f64..17.0, 0.0f64..60_000.0), 1..40),
    ) {
        let s = small_site();
        let mut cfg = FilterConfig::from_scenario(&s);
        // Resample often, so that regularisation, birth and death run.
        cfg.params.resample_threshold = 250.0;
        let mut pf = ParticleFilter::new(cfg, stream_rng(seed, 0, Stream::Filter));
        check(&pf, &s)?;
        for (k, (x, y, cps)) in readings.into_iter().enumerate() {
            let info = pf.step(&Measurement { t: k as f64, x, y, heading: None, cps }).unwrap();
            prop_assert!(info.n_eff.is_finite() && info.n_eff >= 1.0 - 1e-9);
            prop_assert!(info.log_relative_mean_weight.is_finite());
            check(&pf, &s)?;
            let e = pf.estimate();
            prop_assert!(e.expected_count.is_finite());
            prop_assert!(e.expected_count >= 0.0 && e.expected_count <= s.filter.max_sources as f64);
            prop_assert!(e.background.is_finite());
            for h in &e.sources {
                prop_assert!(h.x.is_finite() && h.y.is_finite() && h.var_x.is_finite() && h.var_y.is_finite());
            }
        }
    }
}

#[test]
fn extreme_readings_never_give_nan() {
    let s = small_site();
    let mut pf = ParticleFilter::new(
        FilterConfig::from_scenario(&s),
        stream_rng(3, 0, Stream::Filter),
    );
    for (k, cps) in [0.0, 1e9, 0.0, 18_394.0, 5e5, 0.0, 1e-300]
        .into_iter()
        .enumerate()
    {
        pf.step(&Measurement {
            t: k as f64,
            x: 10.0,
            y: 5.0,
            heading: None,
            cps,
        })
        .unwrap();
        check(&pf, &s).unwrap();
    }
    assert!(
        pf.step(&Measurement {
            t: 9.0,
            x: 1.0,
            y: 1.0,
            heading: None,
            cps: f64::NAN
        })
        .is_err()
    );
    assert!(
        pf.step(&Measurement {
            t: 9.0,
            x: 1.0,
            y: 1.0,
            heading: None,
            cps: -1.0
        })
        .is_err()
    );
    check(&pf, &s).unwrap();
}
