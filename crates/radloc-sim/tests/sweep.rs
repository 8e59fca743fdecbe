//! The sweep planner's detours (`planner.sweep_detour`): on the reference
//! site from start vertex 1, whose sweep starts by the upper right corner
//! and cuts it, the robot turns back for the corner while it is near
//! (global decisions between systematic ones) instead of coming back for
//! it after the sweep; without detours every global decision comes after
//! the last systematic one. The paper's method and 300 particles keep the
//! test short (the planner reads the detection map, not the particles'
//! number).

use radloc_core::Scenario;
use radloc_planner::Mode;
use radloc_planner::active::ActivePlanner;
use radloc_sim::survey::{ActiveOptions, NoObserver, RunSeed, SurveyRun, run_active};

fn sweep(detour: &str, seed: u64) -> SurveyRun {
    let sets: Vec<String> = [
        "filter.particles=300",
        "filter.method=\"paper\"",
        "planner.kind=\"sweep\"",
        "survey.stop=\"detection\"",
        detour,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let s = Scenario::load(None, &sets).unwrap();
    let opts = ActiveOptions {
        seed: RunSeed { seed, run: 0 },
        no_sources: false,
        start_vertex: Some(1),
    };
    let planner = Box::new(ActivePlanner::from_params(&s.planner));
    run_active(&s, &opts, planner, &mut NoObserver).unwrap()
}

/// Global decisions before the last systematic one (detours), and after it.
fn global_before_and_after(r: &SurveyRun) -> (usize, usize) {
    let modes: Vec<Mode> = r.records.iter().map(|rec| rec.mode).collect();
    let last = modes
        .iter()
        .rposition(|&m| m == Mode::Systematic)
        .expect("the sweep ran");
    let before = modes[..last].iter().filter(|&&m| m == Mode::Global).count();
    let after = modes[last..].iter().filter(|&&m| m == Mode::Global).count();
    (before, after)
}

#[test]
fn detours_come_back_for_the_cut_corner_while_near() {
    for seed in 1..=3 {
        let with = sweep("planner.sweep_detour=6", seed);
        let without = sweep("planner.sweep_detour=0", seed);
        assert!(with.completed && without.completed, "seed {seed}");
        let (before_with, after_with) = global_before_and_after(&with);
        let (before_without, after_without) = global_before_and_after(&without);
        // Without detours the sweep is never interrupted.
        assert_eq!(before_without, 0, "seed {seed}");
        // With them it is, early: the corner is the sweep's start.
        assert!(before_with > 0, "seed {seed}");
        let first = with
            .records
            .iter()
            .position(|rec| rec.mode == Mode::Global)
            .unwrap();
        assert!(
            first < with.records.len() / 3,
            "seed {seed}: first detour at {first}"
        );
        // And less is left for after the sweep.
        assert!(
            after_with < after_without,
            "seed {seed}: {after_with} global decisions after the sweep with detours, {after_without} without"
        );
        eprintln!(
            "seed {seed}: {} / {} iterations; global before the sweep's end {before_with} / {before_without}, after {after_with} / {after_without}",
            with.iterations(),
            without.iterations()
        );
    }
}
