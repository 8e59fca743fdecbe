//! The replay computes each iteration's estimate on a second thread while
//! the filter goes on (`Engine::estimates_apart`). Its records, scores and
//! end must be those of the engine stepped one iteration at a time, and an
//! observer that reads the engine must see the engine at the iteration it
//! is told about.

use radloc_core::Scenario;
use radloc_core::math::Pose;
use radloc_core::rng::Stream;
use radloc_sim::engine::Engine;
use radloc_sim::survey::{
    IterationView, NoObserver, PlannerKind, RunSeed, SummaryOnly, SurveyObserver, record_of,
    replay, simulate_systematic,
};

fn site() -> Scenario {
    Scenario::load(None, &["filter.particles=2000".into()]).unwrap()
}

/// Checks, at every iteration it wants, that the engine has taken exactly
/// that many steps; wants every `every`-th.
struct Watcher {
    every: usize,
    seen: Vec<usize>,
    checked: usize,
}

impl SurveyObserver for Watcher {
    fn wants_engine(&self, iteration: usize, _last: bool) -> bool {
        iteration % self.every == 0
    }

    fn on_iteration(&mut self, v: &IterationView<'_>) {
        let it = v.record.iteration;
        self.seen.push(it);
        if it % self.every == 0 {
            assert_eq!(v.engine.filter().iteration(), it);
            assert_eq!(v.trajectory.len(), it);
            self.checked += 1;
        }
    }
}

#[test]
fn the_replay_gives_what_stepping_one_iteration_at_a_time_gives() {
    let s = site();
    let seed = RunSeed { seed: 5, run: 2 };
    let ms = simulate_systematic(&s, seed, false);
    assert!(ms.len() > 400);

    // The reference: the engine stepped by hand, the estimate in each step.
    let mut engine = Engine::new(&s, seed.rng(Stream::Filter), None);
    assert!(engine.estimates_apart());
    let by_hand: Vec<String> = ms
        .iter()
        .map(|z| {
            let pose = Pose::new(z.x, z.y, z.heading.unwrap_or(0.0));
            let o = engine.step(z, pose).unwrap();
            serde_json::to_string(&record_of(&o, z, pose, radloc_planner::Mode::Systematic))
                .unwrap()
        })
        .collect();

    let lagging = replay(
        &s,
        &ms,
        seed,
        PlannerKind::Systematic,
        false,
        &mut NoObserver,
    )
    .unwrap();
    let mut w = Watcher {
        every: 37,
        seen: Vec::new(),
        checked: 0,
    };
    let watched = replay(&s, &ms, seed, PlannerKind::Systematic, false, &mut w).unwrap();
    for run in [&lagging, &watched] {
        let records: Vec<String> = run
            .records
            .iter()
            .map(|r| serde_json::to_string(r).unwrap())
            .collect();
        assert_eq!(records, by_hand);
        assert_eq!(run.count_fallbacks, engine.filter().count_fallbacks());
    }
    assert_eq!(
        serde_json::to_string(&lagging.scores).unwrap(),
        serde_json::to_string(&watched.scores).unwrap()
    );
    assert_eq!(
        serde_json::to_string(&lagging.end).unwrap(),
        serde_json::to_string(&watched.end).unwrap()
    );
    // Every iteration, in order, and the wanted ones at their own state.
    assert_eq!(w.seen, (1..=ms.len()).collect::<Vec<_>>());
    assert_eq!(w.checked, ms.len() / 37);
}

#[test]
fn a_short_or_bad_recording_is_replayed_as_before() {
    let s = site();
    let seed = RunSeed { seed: 5, run: 3 };
    let mut ms = simulate_systematic(&s, seed, false);
    // Shorter than the threshold for a second thread: still every record.
    let short = replay(
        &s,
        &ms[..20],
        seed,
        PlannerKind::Systematic,
        false,
        &mut NoObserver,
    )
    .unwrap();
    assert_eq!(short.records.len(), 20);
    // A bad reading in the middle is the filter's error, not a hang or a
    // silently shorter run.
    ms[300].cps = f64::NAN;
    let err = replay(
        &s,
        &ms,
        seed,
        PlannerKind::Systematic,
        false,
        &mut NoObserver,
    );
    assert!(err.is_err());
}

#[test]
fn a_replay_without_history_ends_as_one_with_it() {
    // `radloc localize` without figures keeps no per-iteration history:
    // the same end, counts and metrics, only the last record.
    let s = site();
    let seed = RunSeed { seed: 7, run: 1 };
    let ms = simulate_systematic(&s, seed, false);
    let full = replay(
        &s,
        &ms,
        seed,
        PlannerKind::Systematic,
        false,
        &mut NoObserver,
    )
    .unwrap();
    let lean = replay(
        &s,
        &ms,
        seed,
        PlannerKind::Systematic,
        false,
        &mut SummaryOnly,
    )
    .unwrap();
    assert_eq!(full.records.len(), ms.len());
    assert_eq!(lean.records.len(), 1);
    assert_eq!(lean.iterations(), full.iterations());
    assert_eq!(lean.mode_counts(), full.mode_counts());
    assert_eq!(
        serde_json::to_string(lean.records.last().unwrap()).unwrap(),
        serde_json::to_string(full.records.last().unwrap()).unwrap()
    );
    // The lean replay counts the localizing iterations without keeping
    // their errors: every other figure is the same.
    let mut bare = full.metrics();
    assert!(bare.sources.iter().any(|s| !s.errors.is_empty()));
    for s in &mut bare.sources {
        s.errors.clear();
    }
    assert_eq!(lean.metrics(), bare);
    assert_eq!(lean.refined, full.refined);
    assert_eq!(lean.end, full.end);
    // Handed the measurements' Vec instead of a slice (`radloc localize`): the
    // same run, holding them.
    let owned = replay(
        &s,
        ms.clone(),
        seed,
        PlannerKind::Systematic,
        false,
        &mut SummaryOnly,
    )
    .unwrap();
    assert_eq!(owned.measurements, ms);
    assert_eq!(
        serde_json::to_string(owned.records.last().unwrap()).unwrap(),
        serde_json::to_string(lean.records.last().unwrap()).unwrap()
    );
    assert_eq!(owned.metrics(), lean.metrics());
    assert_eq!(owned.refined, lean.refined);
    assert_eq!(owned.end, lean.end);
}

#[test]
fn the_reported_estimate_is_the_filters_with_validity_checked_by_the_readings() {
    // The same survey with and without the confirmation: reported at the
    // filter's position, the same filter (sources, intensities,
    // variances), the validity only taken away, and fewer false positives
    // for it; reported at the fit (the default), a confirmed source moved
    // to its fit. The reversed order, where the filter claims most falsely.
    let s = site();
    let load = |extra: &str| {
        Scenario::load(None, &["filter.particles=2000".into(), extra.into()]).unwrap()
    };
    let off = load("filter.confirm_move=0");
    let at_filter = load("filter.confirm_report=filter");
    let paper = Scenario::load(None, &["filter.method=paper".into()]).unwrap();
    assert!(radloc_filter::confirm::ConfirmConfig::from_scenario(&s).is_some());
    assert!(radloc_filter::confirm::ConfirmConfig::from_scenario(&off).is_none());
    assert!(radloc_filter::confirm::ConfirmConfig::from_scenario(&paper).is_none());
    let seed = RunSeed { seed: 5, run: 4 };
    let ms = radloc_sim::survey::reversed(&simulate_systematic(&s, seed, false));
    let kind = PlannerKind::SystematicReversed;
    let fp = |r: &radloc_sim::survey::SurveyRun| -> usize {
        r.scores[..r.scores.len() - 1]
            .iter()
            .map(|s| s.false_positives)
            .sum()
    };
    let on = replay(&at_filter, &ms, seed, kind, false, &mut NoObserver).unwrap();
    let base = replay(&off, &ms, seed, kind, false, &mut NoObserver).unwrap();
    let mut demoted = 0;
    for (a, b) in on.records.iter().zip(&base.records) {
        assert_eq!(a.sources.len(), b.sources.len());
        for (x, y) in a.sources.iter().zip(&b.sources) {
            assert_eq!(
                (x.x, x.y, x.intensity, x.var_x),
                (y.x, y.y, y.intensity, y.var_x)
            );
            assert!(!x.valid || y.valid, "validity only taken away");
            demoted += usize::from(y.valid && !x.valid);
        }
    }
    assert!(demoted > 0);
    assert!(fp(&on) < fp(&base), "{} against {}", fp(&on), fp(&base));
    // At the fit: the same validity but for a second fit of one source;
    // a confirmed source where its fit put it, the others where the
    // filter put them.
    let fit = replay(&s, &ms, seed, kind, false, &mut NoObserver).unwrap();
    let mut moved = 0;
    for (a, b) in fit.records.iter().zip(&on.records) {
        for (x, y) in a.sources.iter().zip(&b.sources) {
            assert!(!x.valid || y.valid);
            assert_eq!(x.var_x, y.var_x);
            if y.valid {
                moved += usize::from((x.x, x.y) != (y.x, y.y));
            } else {
                assert_eq!((x.x, x.y, x.intensity), (y.x, y.y, y.intensity));
            }
        }
    }
    assert!(moved > 0);
    assert!(fp(&fit) < fp(&base), "{} against {}", fp(&fit), fp(&base));
}

#[test]
fn the_confirmation_changes_no_decision_of_an_active_survey() {
    // The planner, the stop and the refinement take the filter's own
    // estimate: with and without the confirmation an active survey takes
    // the same path and ends with the same refined estimate and detection
    // limit; only what it reports during the survey differs. The paper's
    // planner and the detection planner with the detection stop.
    use radloc_planner::active::ActivePlanner;
    use radloc_sim::survey::{ActiveOptions, run_active};
    let load = |extra: &[&str]| {
        let mut set = vec!["filter.particles=2000".to_string()];
        set.extend(extra.iter().map(|s| s.to_string()));
        Scenario::load(None, &set).unwrap()
    };
    let detection = ["planner.kind=\"detection\"", "survey.stop=\"detection\""];
    let cases = [
        (load(&[]), load(&["filter.confirm_move=0"]), 2),
        (
            load(&detection),
            load(&[detection[0], detection[1], "filter.confirm_move=0"]),
            1,
        ),
    ];
    let mut reported_differently = 0;
    for (on, off, runs) in &cases {
        for run in 0..*runs {
            let opts = ActiveOptions {
                seed: RunSeed { seed: 6, run },
                no_sources: false,
                start_vertex: None,
            };
            let go = |s: &Scenario| {
                run_active(
                    s,
                    &opts,
                    Box::new(ActivePlanner::from_params(&s.planner)),
                    &mut NoObserver,
                )
                .unwrap()
            };
            let (a, b) = (go(on), go(off));
            assert_eq!(a.measurements, b.measurements, "run {run}");
            assert_eq!(a.refined, b.refined, "run {run}");
            assert_eq!(a.detection_limit, b.detection_limit, "run {run}");
            assert_eq!(a.stopped_by, b.stopped_by, "run {run}");
            reported_differently += a
                .records
                .iter()
                .zip(&b.records)
                .filter(|(x, y)| x.sources != y.sources)
                .count();
        }
    }
    assert!(reported_differently > 0);
}
