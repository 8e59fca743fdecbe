//! A small seeded Monte Carlo on the reference site at the paper's N = 10^4
//! (the full figures come from `radloc study`): the systematic and the
//! active survey localize S1 and S2 at the end with sub-metre error, and
//! the no-source runs end with E[r] < 0.05 and no valid hypothesis.

use radloc_core::Scenario;
use radloc_planner::active::ActivePlanner;
use radloc_sim::survey::{
    ActiveOptions, NoObserver, RunSeed, SurveyRun, run_active, run_systematic,
};
use rayon::prelude::*;

fn site() -> Scenario {
    Scenario::reference_site()
}

fn systematic(seed: u64, no_sources: bool) -> SurveyRun {
    let s = RunSeed {
        seed: 77,
        run: seed,
    };
    run_systematic(&site(), s, s, false, no_sources, &mut NoObserver).unwrap()
}

fn active(seed: u64, no_sources: bool) -> SurveyRun {
    let s = site();
    let opts = ActiveOptions {
        seed: RunSeed {
            seed: 78,
            run: seed,
        },
        no_sources,
        start_vertex: None,
    };
    run_active(
        &s,
        &opts,
        Box::new(ActivePlanner::from_params(&s.planner)),
        &mut NoObserver,
    )
    .unwrap()
}

/// S1 and S2 localized at the end in every run; their mean final error.
fn strong_sources(runs: &[SurveyRun]) -> [f64; 2] {
    let mut mean = [0.0; 2];
    for r in runs {
        let m = r.metrics();
        for j in 0..2 {
            let src = &m.sources[j];
            assert!(
                src.localized_at_end,
                "{} not localized at the end (run {})",
                src.label, r.run
            );
            mean[j] += src.final_error_m.unwrap() / runs.len() as f64;
        }
    }
    mean
}

#[test]
fn systematic_localizes_the_strong_sources() {
    let runs: Vec<SurveyRun> = (0..4)
        .into_par_iter()
        .map(|k| systematic(k, false))
        .collect();
    assert!(runs.iter().all(|r| r.iterations() == runs[0].iterations()));
    let err = strong_sources(&runs);
    eprintln!(
        "systematic: mean final error S1 {:.3} m, S2 {:.3} m",
        err[0], err[1]
    );
    assert!(err.iter().all(|&e| e < 0.5));
}

#[test]
fn active_localizes_the_strong_sources() {
    let runs: Vec<SurveyRun> = (0..4).into_par_iter().map(|k| active(k, false)).collect();
    for r in &runs {
        assert!(r.completed && !r.capped);
    }
    let err = strong_sources(&runs);
    eprintln!(
        "active: mean final error S1 {:.3} m, S2 {:.3} m",
        err[0], err[1]
    );
    assert!(err.iter().all(|&e| e < 0.5));
}

#[test]
fn no_source_runs_end_empty() {
    let runs: Vec<SurveyRun> = (0..2)
        .into_par_iter()
        .flat_map(|k| vec![systematic(k, true), active(k, true)])
        .collect();
    for r in &runs {
        let last = r.records.last().unwrap();
        assert!(
            last.expected_count < 0.05,
            "{:?}: E[r] = {}",
            r.planner,
            last.expected_count
        );
        assert!(
            last.sources.iter().all(|h| !h.valid),
            "{:?}: a valid hypothesis",
            r.planner
        );
        assert_eq!(r.metrics().false_positives, 0, "{:?}", r.planner);
    }
}
