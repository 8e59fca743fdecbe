//! Hard safety over many seeded active surveys: every recorded position is
//! free, every step's path (re-sampled here every 1 cm) stays in the free
//! region, and every run ends by its stop rule, none capped (the paper's
//! planner with every cell visited; the detection and sweep planners with
//! the detection stop). On the
//! reference site and two harder scenarios (a 2.5 m corridor with a dead
//! end, a region with many obstacles). A small particle count keeps the
//! test fast; the planner's rules do not depend on it.

use radloc_core::Scenario;
use radloc_planner::active::ActivePlanner;
use radloc_planner::kinematics::arc_points;
use radloc_sim::survey::{ActiveOptions, NoObserver, RunSeed, run_active};
use rayon::prelude::*;
use std::path::Path;

fn check_scenario(file: Option<&str>, runs: u64) {
    check_scenario_with(file, runs, &[]);
}

fn check_scenario_with(file: Option<&str>, runs: u64, extra: &[&str]) {
    let path = file.map(|f| {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenarios")
            .join(f)
    });
    // The refinement runs after the last step and cannot move the robot:
    // the paper's method keeps the test short.
    let mut sets: Vec<String> = vec![
        "filter.particles=300".into(),
        "filter.method=\"paper\"".into(),
    ];
    sets.extend(extra.iter().map(|e| e.to_string()));
    let s = Scenario::load(path.as_deref(), &sets).unwrap();
    let dt = s.detector.sample_period;
    let results: Vec<(u64, usize)> = (0..runs)
        .into_par_iter()
        .map(|run| {
            let start = std::time::Instant::now();
            let opts = ActiveOptions {
                seed: RunSeed { seed: 2026, run },
                no_sources: false,
                start_vertex: None,
            };
            let planner = Box::new(ActivePlanner::from_params(&s.planner));
            let r = run_active(&s, &opts, planner, &mut NoObserver).unwrap();
            assert_eq!(r.safety_violations, 0, "{}: run {run}", s.name);
            assert!(
                r.completed && !r.capped,
                "{}: run {run} did not finish",
                s.name
            );
            for rec in &r.records {
                assert!(
                    s.region.is_free(rec.pose.position()),
                    "{}: run {run} at {:?}",
                    s.name,
                    rec.pose
                );
            }
            for rec in &r.records[..r.records.len() - 1] {
                let c = rec.command.expect("every step but the last has a command");
                let pts = arc_points(rec.pose, c.v, c.omega, dt, 0.01);
                assert!(
                    s.region.path_is_free(&pts),
                    "{}: run {run} step {}",
                    s.name,
                    rec.iteration
                );
            }
            // One line a run: a long test (`--nocapture`) shows how far it
            // got, and a run that breaks a rule is named by the assert.
            eprintln!(
                "{}: run {run}: {} iterations, safe and complete ({:.1} s)",
                s.name,
                r.iterations(),
                start.elapsed().as_secs_f64()
            );
            (run, r.iterations())
        })
        .collect();
    let mean = results.iter().map(|r| r.1 as f64).sum::<f64>() / results.len() as f64;
    eprintln!(
        "{}: {} runs, mean {:.1} iterations, all safe and complete",
        s.name, runs, mean
    );
}

#[test]
fn reference_site_200_runs() {
    check_scenario(None, 200);
}

#[test]
fn corridor_with_dead_end() {
    check_scenario(Some("corridor.toml"), 200);
}

#[test]
fn many_obstacles() {
    check_scenario(Some("many-obstacles.toml"), 200);
}

#[test]
fn yard_with_close_sources() {
    check_scenario(Some("yard.toml"), 200);
}

#[test]
fn medium_field() {
    check_scenario(Some("medium-field.toml"), 200);
}

/// Several thousand iterations a run: `cargo test --release -p radloc-sim
/// --test safety -- --ignored` (the figures are in BENCHMARKS.md).
#[test]
#[ignore = "about 3 minutes on 2 cores"]
fn large_field_200_runs() {
    check_scenario(Some("large-field.toml"), 200);
}

/// About 26 000 iterations a run.
#[test]
#[ignore = "about half an hour on 2 cores"]
fn huge_field_200_runs() {
    check_scenario(Some("huge-field.toml"), 200);
}

/// The detection planner with the detection stop (it runs the refinement
/// at each check, whatever `filter.method`).
const DETECTION: [&str; 2] = ["planner.kind=\"detection\"", "survey.stop=\"detection\""];

#[test]
fn detection_planner_reference_site_200_runs() {
    check_scenario_with(None, 200, &DETECTION);
}

#[test]
fn detection_planner_corridor() {
    check_scenario_with(Some("corridor.toml"), 100, &DETECTION);
}

#[test]
fn detection_planner_many_obstacles() {
    check_scenario_with(Some("many-obstacles.toml"), 60, &DETECTION);
}

/// A planner (`$sets`) on a scenario of `scenarios/` (`None`: the
/// reference site), 200 runs each (by hand: `cargo test --release -p
/// radloc-sim --test safety -- --ignored detection_planner_200
/// --nocapture`, or `sweep_planner_200`).
macro_rules! planner_200 {
    ($sets:expr; $($name:ident: $file:expr,)*) => {$(
        #[test]
        #[ignore = "minutes to an hour on 2 cores"]
        fn $name() {
            check_scenario_with($file, 200, &$sets);
        }
    )*};
}

planner_200! {
    DETECTION;
    detection_planner_200_corridor: Some("corridor.toml"),
    detection_planner_200_many_obstacles: Some("many-obstacles.toml"),
    detection_planner_200_yard: Some("yard.toml"),
    detection_planner_200_medium_field: Some("medium-field.toml"),
    detection_planner_200_large_field: Some("large-field.toml"),
    detection_planner_200_huge_field: Some("huge-field.toml"),
}

/// The sweep planner (a lawn-mower at `planner.sweep_spacing`, then the
/// detection planner's targets) with the detection stop.
const SWEEP: [&str; 2] = ["planner.kind=\"sweep\"", "survey.stop=\"detection\""];

#[test]
fn sweep_planner_reference_site_200_runs() {
    check_scenario_with(None, 200, &SWEEP);
}

#[test]
fn sweep_planner_corridor() {
    check_scenario_with(Some("corridor.toml"), 40, &SWEEP);
}

#[test]
fn sweep_planner_many_obstacles() {
    check_scenario_with(Some("many-obstacles.toml"), 20, &SWEEP);
}

planner_200! {
    SWEEP;
    sweep_planner_200_corridor: Some("corridor.toml"),
    sweep_planner_200_many_obstacles: Some("many-obstacles.toml"),
    sweep_planner_200_yard: Some("yard.toml"),
    sweep_planner_200_medium_field: Some("medium-field.toml"),
    sweep_planner_200_large_field: Some("large-field.toml"),
    sweep_planner_200_huge_field: Some("huge-field.toml"),
}

/// The sweep planner with its lap of the boundary first
/// (`planner.sweep_loop`, at the spacing measured best with it).
const LOOPED: [&str; 4] = [
    "planner.kind=\"sweep\"",
    "survey.stop=\"detection\"",
    "planner.sweep_loop=1.0",
    "planner.sweep_spacing=2.75",
];

#[test]
fn looped_sweep_reference_site() {
    check_scenario_with(None, 60, &LOOPED);
}

#[test]
fn looped_sweep_many_obstacles() {
    check_scenario_with(Some("many-obstacles.toml"), 10, &LOOPED);
}

planner_200! {
    LOOPED;
    looped_sweep_reference_site_200_runs: None,
    looped_sweep_200_corridor: Some("corridor.toml"),
    looped_sweep_200_many_obstacles: Some("many-obstacles.toml"),
    looped_sweep_200_yard: Some("yard.toml"),
    looped_sweep_200_medium_field: Some("medium-field.toml"),
    looped_sweep_200_large_field: Some("large-field.toml"),
    looped_sweep_200_huge_field: Some("huge-field.toml"),
}

/// The looped sweep with its path follower looking 4 decisions ahead
/// (`planner.sweep_track`): the first action of a sequence is always one
/// of the feasible candidates, so the follower cannot break the hard
/// rule; these runs check it.
const TRACKED: [&str; 5] = [
    "planner.kind=\"sweep\"",
    "survey.stop=\"detection\"",
    "planner.sweep_loop=1.0",
    "planner.sweep_spacing=2.75",
    "planner.sweep_track=4",
];

#[test]
fn tracked_sweep_reference_site() {
    check_scenario_with(None, 30, &TRACKED);
}

#[test]
fn tracked_sweep_many_obstacles() {
    check_scenario_with(Some("many-obstacles.toml"), 10, &TRACKED);
}

planner_200! {
    TRACKED;
    tracked_sweep_reference_site_200_runs: None,
    tracked_sweep_200_corridor: Some("corridor.toml"),
    tracked_sweep_200_many_obstacles: Some("many-obstacles.toml"),
    tracked_sweep_200_yard: Some("yard.toml"),
    tracked_sweep_200_medium_field: Some("medium-field.toml"),
    tracked_sweep_200_large_field: Some("large-field.toml"),
    tracked_sweep_200_huge_field: Some("huge-field.toml"),
}

/// The tracked sweep with its lines 0.5 m in from the lap and 3 m apart
/// (`planner.sweep_inset`; the reference site's shortest measured).
const INSET: [&str; 6] = [
    "planner.kind=\"sweep\"",
    "survey.stop=\"detection\"",
    "planner.sweep_loop=1.0",
    "planner.sweep_spacing=3.0",
    "planner.sweep_track=4",
    "planner.sweep_inset=0.5",
];

#[test]
fn inset_sweep_reference_site() {
    check_scenario_with(None, 30, &INSET);
}

#[test]
fn inset_sweep_corridor() {
    check_scenario_with(Some("corridor.toml"), 20, &INSET);
}

planner_200! {
    INSET;
    inset_sweep_reference_site_200_runs: None,
    inset_sweep_200_corridor: Some("corridor.toml"),
    inset_sweep_200_many_obstacles: Some("many-obstacles.toml"),
    inset_sweep_200_yard: Some("yard.toml"),
    inset_sweep_200_medium_field: Some("medium-field.toml"),
    inset_sweep_200_large_field: Some("large-field.toml"),
    inset_sweep_200_huge_field: Some("huge-field.toml"),
}
