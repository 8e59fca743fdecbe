//! Safety campaign: seeded active surveys on random sites
//! ([`radloc_core::scenario::generate`]), one site per run, each run
//! checked for
//!
//! * samples outside the free region (every recorded pose must be free),
//!   and steps whose path leaves it (re-sampled every 1 cm, as in
//!   `safety.rs`, and the survey's own count);
//! * panics (each run under `catch_unwind`) and filter errors;
//! * NaN or infinite numbers anywhere in the run (its records, scores and
//!   refinement) and its `summary.json`, found by walking their serialised
//!   form ([`finite`]), so that fields added later are checked too;
//! * the end: completed (every free cell visited) or capped, and then the
//!   cause (which cells stayed unvisited, and how close to a wall).
//!
//! `fifty_runs` is part of the test suite; the full campaign is
//!
//! ```text
//! cargo test --release -p radloc-sim --test campaign -- --ignored --nocapture
//! ```
//!
//! (10 000 runs; `RADLOC_CAMPAIGN_RUNS=N` for another count,
//! `RADLOC_CAMPAIGN_ONLY=8980,9014` for the runs of those numbers,
//! `RADLOC_CAMPAIGN_SETS='planner.kind="sweep";survey.stop="detection"'`
//! for `--set` overrides on every site, separated by `;`). The filter
//! runs with 300 particles for speed; the planner's safety rules do not
//! depend on the particle count.

#[path = "campaign/finite.rs"]
mod finite;

use radloc_core::scenario::Scenario;
use radloc_core::scenario::generate::generate;
use radloc_planner::active::ActivePlanner;
use radloc_planner::kinematics::arc_points;
use radloc_sim::summary::Summary;
use radloc_sim::survey::{ActiveOptions, NoObserver, RunSeed, SurveyRun, run_active};
use rayon::prelude::*;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::Instant;

/// A capped run counts as trapped when its last `TRAP_WINDOW` poses lie
/// within `TRAP_RADIUS` (m) of their mean.
const TRAP_WINDOW: usize = 100;
const TRAP_RADIUS: f64 = 1.5;

/// Seed of the surveys' randomness (the site of run `i` is generated from
/// seed `i`).
const CAMPAIGN_SEED: u64 = 2027;

/// How one run ended.
#[derive(Debug)]
enum End {
    Completed,
    /// The iteration cap, with the cause; `trapped`: the robot stayed in
    /// one spot (a loop of the planner).
    Capped {
        trapped: bool,
        cause: String,
    },
    /// The filter refused a step.
    Error(String),
    Panicked(String),
}

#[derive(Debug)]
struct RunCheck {
    run: u64,
    end: End,
    iterations: usize,
    /// Recorded poses outside the free region.
    outside_samples: usize,
    /// Steps whose 1 cm re-sampled path leaves the free region, plus the
    /// survey's own count.
    unsafe_steps: usize,
    /// Names of the non-finite numbers found.
    non_finite: Vec<String>,
}

/// Every number of the run (records, scores, the refinement) and of its
/// summary.
fn non_finite(r: &SurveyRun, s: &Summary) -> Vec<String> {
    let mut out = finite::non_finite_paths(r, 10);
    out.extend(
        finite::non_finite_paths(s, 10)
            .into_iter()
            .map(|p| format!("summary {p}")),
    );
    out
}

/// Why a capped run stopped short: whether the robot was trapped (its
/// last poses within 1.5 m of one another, and the period when they
/// repeat exactly), the global planner's sub-goal, and the unvisited
/// cells with the distance of their centres to the nearest wall (boundary
/// or obstacle).
fn cap_cause(s: &Scenario, r: &SurveyRun) -> (bool, String) {
    let cells = s.cells();
    let unvisited: Vec<usize> = (0..cells.len())
        .filter(|&k| r.visit_counts[k] < r.min_samples)
        .collect();
    let wall = |k: usize| {
        let c = cells.centres()[k];
        (0..s.region.obstacles().len())
            .map(|i| s.region.dist_to_obstacle(i, c))
            .fold(s.region.dist_to_boundary(c), f64::min)
    };
    let n = r.records.len();
    let tail = &r.records[n.saturating_sub(TRAP_WINDOW)..];
    let (mx, my) = tail.iter().fold((0.0, 0.0), |(x, y), rec| {
        (
            x + rec.pose.x / tail.len() as f64,
            y + rec.pose.y / tail.len() as f64,
        )
    });
    let centre = radloc_core::math::Point::new(mx, my);
    let spread = tail
        .iter()
        .map(|rec| rec.pose.position().dist(centre))
        .fold(0.0, f64::max);
    let trapped = tail.len() == TRAP_WINDOW && spread <= TRAP_RADIUS;
    let last = &r.records[n - 1];
    let period = (1..=TRAP_WINDOW / 2)
        .find(|&p| (n - TRAP_WINDOW / 2..n).all(|i| r.records[i].pose == r.records[i - p].pose));
    // The two walls nearest the trap (a narrow gap between them is the
    // usual cause: the repulsion from both sides outweighs the pull of the
    // steering point).
    let mut walls: Vec<(f64, String)> = (0..s.region.obstacles().len())
        .map(|i| {
            (
                s.region.dist_to_obstacle(i, centre),
                format!("obstacle {i}"),
            )
        })
        .collect();
    walls.push((s.region.dist_to_boundary(centre), "the boundary".into()));
    walls.sort_by(|a, b| a.0.total_cmp(&b.0));
    let near: Vec<String> = walls
        .iter()
        .take(2)
        .map(|(d, w)| format!("{w} {d:.2} m"))
        .collect();
    let how = if trapped {
        format!(
            "trapped: the last {TRAP_WINDOW} poses within {spread:.2} m of ({mx:.2}, {my:.2}) \
             (nearest walls: {}){}, {:?} mode, sub-goal {}",
            near.join(", "),
            period
                .map(|p| format!(", repeating every {p} iterations"))
                .unwrap_or_default(),
            last.mode,
            last.subgoal
                .map(|k| format!(
                    "cell {k} at ({:.2}, {:.2})",
                    cells.centres()[k].x,
                    cells.centres()[k].y
                ))
                .unwrap_or_else(|| "none".into())
        )
    } else {
        format!("moving: the last {TRAP_WINDOW} poses spread over {spread:.2} m")
    };
    let shown: Vec<String> = unvisited
        .iter()
        .take(3)
        .map(|&k| {
            let c = cells.centres()[k];
            format!(
                "cell {k} at ({:.2}, {:.2}) {} samples, {:.2} m from a wall",
                c.x,
                c.y,
                r.visit_counts[k],
                wall(k)
            )
        })
        .collect();
    (
        trapped,
        format!(
            "cap of {} iterations reached with {} of {} cells unvisited; {how}; unvisited: {}",
            r.iterations(),
            unvisited.len(),
            cells.len(),
            shown.join("; ")
        ),
    )
}

fn check_run(s: &Scenario, run: u64) -> Result<RunCheck, String> {
    let opts = ActiveOptions {
        seed: RunSeed {
            seed: CAMPAIGN_SEED,
            run,
        },
        no_sources: false,
        start_vertex: None,
    };
    let planner = Box::new(ActivePlanner::from_params(&s.planner));
    let r = run_active(s, &opts, planner, &mut NoObserver).map_err(|e| e.to_string())?;
    let dt = s.detector.sample_period;
    let outside_samples = r
        .records
        .iter()
        .filter(|rec| !s.region.is_free(rec.pose.position()))
        .count();
    // The last record of a completed run has no step after it.
    let stepped = if r.completed {
        &r.records[..r.records.len() - 1]
    } else {
        &r.records[..]
    };
    let unsafe_paths = stepped
        .iter()
        .filter(|rec| {
            rec.command.is_some_and(|c| {
                !s.region
                    .path_is_free(&arc_points(rec.pose, c.v, c.omega, dt, 0.01))
            })
        })
        .count();
    let positions: Vec<(f64, f64)> = s
        .sources
        .iter()
        .map(|t| (t.position.x, t.position.y))
        .collect();
    let summary = Summary::of(&r, &s.name, &positions);
    let end = if r.completed {
        End::Completed
    } else if r.capped {
        let (trapped, cause) = cap_cause(s, &r);
        End::Capped { trapped, cause }
    } else {
        End::Error("neither completed nor capped".into())
    };
    Ok(RunCheck {
        run,
        end,
        iterations: r.iterations(),
        outside_samples,
        unsafe_steps: unsafe_paths + r.safety_violations,
        non_finite: non_finite(&r, &summary),
    })
}

/// The generated sites' `--set` overrides: the particle count, then
/// those of `RADLOC_CAMPAIGN_SETS` (`;`-separated).
fn site_sets(particles: usize) -> Vec<String> {
    let mut sets = vec![format!("filter.particles={particles}")];
    if let Ok(extra) = std::env::var("RADLOC_CAMPAIGN_SETS") {
        sets.extend(
            extra
                .split(';')
                .filter(|e| !e.trim().is_empty())
                .map(String::from),
        );
    }
    sets
}

/// One survey, on the generated site of seed `run` with overrides `sets`.
fn one_run(run: u64, sets: &[String]) -> RunCheck {
    let failed = |end| RunCheck {
        run,
        end,
        iterations: 0,
        outside_samples: 0,
        unsafe_steps: 0,
        non_finite: Vec::new(),
    };
    let caught = catch_unwind(AssertUnwindSafe(|| {
        let s = generate(run, sets).map_err(|e| format!("generated site invalid: {e}"))?;
        check_run(&s, run)
    }));
    match caught {
        Ok(Ok(c)) => c,
        Ok(Err(e)) => failed(End::Error(e)),
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "a panic".into());
            failed(End::Panicked(msg))
        }
    }
}

struct Tally {
    runs: usize,
    completed: usize,
    capped: usize,
    /// Capped runs whose robot was trapped in one spot.
    trapped: usize,
    errors: usize,
    panics: usize,
    outside_samples: usize,
    unsafe_steps: usize,
    runs_with_non_finite: usize,
    iterations: usize,
}

/// Runs `runs` surveys, run `i` on the generated site of seed `i`.
fn campaign(runs: &[u64], particles: usize) -> Tally {
    let t0 = Instant::now();
    // Quiet panics: each is counted and reported below.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let sets = site_sets(particles);
    let checks: Vec<RunCheck> = runs.par_iter().map(|&run| one_run(run, &sets)).collect();
    std::panic::set_hook(hook);
    let mut t = Tally {
        runs: checks.len(),
        completed: 0,
        capped: 0,
        trapped: 0,
        errors: 0,
        panics: 0,
        outside_samples: 0,
        unsafe_steps: 0,
        runs_with_non_finite: 0,
        iterations: 0,
    };
    for c in &checks {
        t.iterations += c.iterations;
        t.outside_samples += c.outside_samples;
        t.unsafe_steps += c.unsafe_steps;
        if c.outside_samples > 0 || c.unsafe_steps > 0 {
            eprintln!(
                "run {}: {} samples outside the free region, {} unsafe steps",
                c.run, c.outside_samples, c.unsafe_steps
            );
        }
        if !c.non_finite.is_empty() {
            t.runs_with_non_finite += 1;
            eprintln!("run {}: non-finite {}", c.run, c.non_finite.join(", "));
        }
        match &c.end {
            End::Completed => t.completed += 1,
            End::Capped { trapped, cause } => {
                t.capped += 1;
                t.trapped += usize::from(*trapped);
                eprintln!("run {}: capped: {cause}", c.run);
            }
            End::Error(e) => {
                t.errors += 1;
                eprintln!("run {}: error: {e}", c.run);
            }
            End::Panicked(m) => {
                t.panics += 1;
                eprintln!("run {}: panic: {m}", c.run);
            }
        }
    }
    eprintln!(
        "campaign: {} runs ({} iterations) in {:.1} s on {} threads: {} completed, {} capped ({} of them trapped), \
         {} errors, {} panics, {} samples outside the free region, {} unsafe steps, \
         {} runs with non-finite numbers",
        t.runs,
        t.iterations,
        t0.elapsed().as_secs_f64(),
        rayon::current_num_threads(),
        t.completed,
        t.capped,
        t.trapped,
        t.errors,
        t.panics,
        t.outside_samples,
        t.unsafe_steps,
        t.runs_with_non_finite
    );
    t
}

fn assert_safe(t: &Tally) {
    assert_eq!(t.panics, 0, "panics");
    assert_eq!(t.errors, 0, "errors");
    assert_eq!(t.outside_samples, 0, "samples outside the free region");
    assert_eq!(t.unsafe_steps, 0, "unsafe steps");
    assert_eq!(t.runs_with_non_finite, 0, "runs with non-finite numbers");
    assert_eq!(t.completed + t.capped, t.runs, "every run ends");
    // Capped runs are reported with their cause, not failures; but more
    // than 5 % of them (about 1 % in the full campaign) is a regression of
    // the planner.
    assert!(
        t.capped * 20 <= t.runs,
        "{} of {} runs capped",
        t.capped,
        t.runs
    );
}

#[test]
fn fifty_runs() {
    let runs: Vec<u64> = (0..50).collect();
    let t = campaign(&runs, 200);
    assert_safe(&t);
}

#[test]
#[ignore = "the full campaign: 10 000 runs, tens of minutes"]
fn ten_thousand_runs() {
    let var = |name: &str| std::env::var(name).ok();
    let runs: Vec<u64> = match (var("RADLOC_CAMPAIGN_ONLY"), var("RADLOC_CAMPAIGN_RUNS")) {
        (Some(only), _) => only
            .split(',')
            .map(|r| r.trim().parse().expect("RADLOC_CAMPAIGN_ONLY: run numbers"))
            .collect(),
        (None, Some(n)) => (0..n.parse().expect("RADLOC_CAMPAIGN_RUNS: a count")).collect(),
        (None, None) => (0..10_000).collect(),
    };
    let t = campaign(&runs, 300);
    assert_safe(&t);
}
