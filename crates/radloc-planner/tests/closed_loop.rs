//! End-to-end checks of the active planner in a small closed loop of its
//! own (filter + planner + kinematics + a simple simulated reading), apart
//! from the survey engine of radloc-sim.
//!
//! The reading: λ' = dead_time(expected_rate(p, 500, true sources, D), τ)
//! plus Gaussian noise of sd √λ', floored at 0 (no background field). Each
//! measurement position is counted in its cell; a run ends when every cell
//! is visited, or at a cap of 4 × 440 iterations.
//!
//! The `#[ignore]`d `study_reference_site` reports (does not assert) the
//! figures of ~20 seeds at N = 10^4:
//! `cargo test --release -p radloc-planner --test closed_loop -- --ignored --nocapture`.

use radloc_core::math::{Point, Pose, Real};
use radloc_core::measurement::Measurement;
use radloc_core::physics::{Source, dead_time, expected_rate};
use radloc_core::rng::{Stream, stream_rng};
use radloc_core::scenario::Scenario;
use radloc_filter::{FilterConfig, ParticleFilter};
use radloc_planner::kinematics::{arc, arc_points};
use radloc_planner::start::random_start;
use radloc_planner::{ActivePlanner, Map, Mode, Planner, Visits, World};
use rand_distr::{Distribution, StandardNormal};
use std::path::PathBuf;
use std::time::{Duration, Instant};

const CAP: usize = 4 * 440;
const BACKGROUND: Real = 500.0;

fn scenario(name: &str, overrides: &[&str]) -> Scenario {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    if name == "reference-site" {
        return Scenario::load(None, &o).unwrap();
    }
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/{name}.toml"));
    Scenario::load(Some(&p), &o).unwrap()
}

#[derive(Debug, Clone, Default)]
struct Run {
    iterations: usize,
    capped: bool,
    local: usize,
    global: usize,
    turns: usize,
    /// Per true source: localized at any iteration / at the end.
    ever: Vec<bool>,
    at_end: Vec<bool>,
    /// First iteration at which every source had been localized.
    all_localized_at: Option<usize>,
    decide_time: Duration,
    max_decide: Duration,
    /// Decision times (µs) by kind: local, global with curiosity, other global.
    times: [Vec<Real>; 3],
    decisions: usize,
    start_vertex: usize,
}

fn localized(est: &radloc_filter::Estimate, s: &Source) -> bool {
    est.valid_sources()
        .any(|h| Point::new(h.x, h.y).dist(Point::new(s.x, s.y)) <= 1.5)
}

/// One closed-loop run; panics if the robot leaves the free region.
fn run(s: &Scenario, seed: u64) -> Run {
    run_with(s, seed, &mut |_, _, _| {})
}

/// [`run`], calling `hook(t, filter, visits)` after every decision that
/// computed the curiosity.
fn run_with(s: &Scenario, seed: u64, hook: &mut dyn FnMut(usize, &ParticleFilter, &Visits)) -> Run {
    let map = Map::from_scenario(s);
    let truth = s.true_sources();
    let mut pf = ParticleFilter::new(
        FilterConfig::from_scenario(s),
        stream_rng(seed, 0, Stream::Filter),
    );
    let mut noise = stream_rng(seed, 0, Stream::Detector);
    let (k, mut pose): (usize, Pose) =
        random_start(&s.region, &mut stream_rng(seed, 0, Stream::Start));
    let mut visits = Visits::new(map.cells.len(), s.survey.min_samples_per_cell);
    let mut planner = ActivePlanner::new();
    if let Some(c) = std::env::var("RADLOC_CARROT")
        .ok()
        .and_then(|v| v.parse::<Real>().ok())
    {
        planner = planner.with_carrot((c > 0.0).then_some(c));
    }
    match std::env::var("RADLOC_TARGET").as_deref() {
        Ok("cheapest") => {
            planner = planner.with_target_rule(radloc_planner::global::TargetRule::Cheapest)
        }
        Ok("per-cost") => {
            planner = planner.with_target_rule(radloc_planner::global::TargetRule::CuriosityPerCost)
        }
        _ => {}
    }
    if std::env::var("RADLOC_NO_CURIOSITY_COST").is_ok() {
        planner = planner.with_curiosity_cost(false);
    }
    if std::env::var("RADLOC_NEXT_CELL").is_ok() {
        planner = planner.with_steering(radloc_planner::active::Steering::NextCell);
    }
    let dt = s.detector.sample_period;
    // RADLOC_TRACE=file: one line per step, for debugging.
    let mut trace = std::env::var("RADLOC_TRACE")
        .ok()
        .map(|f| std::io::BufWriter::new(std::fs::File::create(format!("{f}.{seed}")).unwrap()));
    let mut r = Run {
        ever: vec![false; truth.len()],
        at_end: vec![false; truth.len()],
        start_vertex: k,
        ..Run::default()
    };
    for t in 1..=CAP {
        let p = pose.position();
        assert!(
            s.region.is_free(p),
            "seed {seed}, t = {t}: robot at {p:?} is not free"
        );
        let lam = dead_time(
            expected_rate(p, BACKGROUND, &truth, s.detector.height),
            s.detector.dead_time,
        );
        let z: Real = StandardNormal.sample(&mut noise);
        let nu = (lam + lam.sqrt() * z).max(0.0);
        let step = pf
            .step(&Measurement {
                t: t as Real * dt,
                x: p.x,
                y: p.y,
                heading: Some(pose.heading),
                cps: nu,
            })
            .unwrap();
        visits.record(map.cells.free_cell_of(p));
        let est = pf.estimate();
        for (i, src) in truth.iter().enumerate() {
            let l = localized(&est, src);
            r.ever[i] |= l;
            r.at_end[i] = l;
        }
        if r.all_localized_at.is_none() && r.ever.iter().all(|&b| b) {
            r.all_localized_at = Some(t);
        }
        r.iterations = t;
        if visits.all_visited() {
            return r;
        }
        let t0 = Instant::now();
        let d = planner.decide(&World {
            map: &map,
            filter: &pf,
            estimate: &est,
            step: &step,
            pose,
            visits: &visits,
            detection: None,
            investigate: &[],
        });
        let el = t0.elapsed();
        if planner.last_info().curiosity_computed {
            hook(t, &pf, &visits);
        }
        let kind = match (d.mode, planner.last_info().curiosity_computed) {
            (Mode::Local, _) => 0,
            (_, true) => 1,
            _ => 2,
        };
        r.times[kind].push(el.as_secs_f64() * 1e6);
        r.decide_time += el;
        r.max_decide = r.max_decide.max(el);
        r.decisions += 1;
        match d.mode {
            Mode::Local => r.local += 1,
            _ => r.global += 1,
        }
        if d.turn_in_place {
            r.turns += 1;
            assert_eq!(d.command.v, 0.0);
        }
        let (v, w) = (d.command.v, d.command.omega);
        if let Some(f) = trace.as_mut() {
            use std::io::Write;
            let info = planner.last_info();
            writeln!(
                f,
                "{t} {:.3} {:.3} {:.3} {:?} {:?} sub={:?} steer={:?} v={v} w={w:.3} lrw={:.3} visited={} nu={nu:.0} r={}",
                pose.x,
                pose.y,
                pose.heading,
                d.mode,
                info.reason,
                d.subgoal,
                info.steer.map(|p| (p.x, p.y)),
                step.log_relative_mean_weight,
                visits.visited_count(),
                est.count
            )
            .unwrap();
        }
        let path = arc_points(pose, v, w, dt, 0.02);
        assert!(
            s.region.path_is_free(&path),
            "seed {seed}, t = {t}: the step {d:?} from {pose:?} leaves the free region"
        );
        pose = arc(pose, v, w, dt);
    }
    r.capped = true;
    r
}

fn check_scenario(name: &str, seeds: std::ops::Range<u64>) {
    let seeds = match std::env::var("RADLOC_CHECK_SEEDS")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
    {
        Some(n) => 0..n,
        None => seeds,
    };
    let s = scenario(name, &["filter.particles=2000"]);
    let cells = s.cells().len();
    for seed in seeds {
        let t0 = Instant::now();
        let r = run(&s, seed);
        eprintln!(
            "{name} seed {seed} (vertex {}): {} iterations ({:.1}/cell), local {} global {} turns {}, \
             localized ever {:?} at end {:?}, {:.2} s",
            r.start_vertex,
            r.iterations,
            r.iterations as Real / cells as Real,
            r.local,
            r.global,
            r.turns,
            r.ever,
            r.at_end,
            t0.elapsed().as_secs_f64()
        );
        assert!(!r.capped, "{name} seed {seed}: capped at {CAP} iterations");
    }
}

#[test]
fn reference_site_closed_loop() {
    check_scenario("reference-site", 0..4);
}

#[test]
fn corridor_closed_loop() {
    check_scenario("corridor", 0..4);
}

#[test]
fn many_obstacles_closed_loop() {
    check_scenario("many-obstacles", 0..4);
}

#[test]
fn scenario_cell_counts() {
    assert_eq!(scenario("reference-site", &[]).cells().len(), 29);
    assert_eq!(scenario("corridor", &[]).cells().len(), 20);
    assert_eq!(scenario("many-obstacles", &[]).cells().len(), 43);
}

/// The figures of the brief: ~20 seeds on the reference site at N = 10^4.
/// Environment: RADLOC_SEEDS (20), RADLOC_SCENARIO (reference-site),
/// RADLOC_SET ("key=value ..." overrides), and the planner options read by
/// `run` (RADLOC_TARGET = cheapest | per-cost, RADLOC_CARROT = metres or 0,
/// RADLOC_NEXT_CELL, RADLOC_NO_CURIOSITY_COST).
#[test]
#[ignore]
fn study_reference_site() {
    let seeds: u64 = std::env::var("RADLOC_SEEDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    let extra: Vec<String> = std::env::var("RADLOC_SET")
        .map(|v| v.split_whitespace().map(String::from).collect())
        .unwrap_or_default();
    let extra: Vec<&str> = extra.iter().map(|s| s.as_str()).collect();
    let name = std::env::var("RADLOC_SCENARIO").unwrap_or_else(|_| "reference-site".into());
    let s = scenario(&name, &extra);
    let runs: Vec<Run> = (0..seeds).map(|seed| run(&s, seed)).collect();
    let n = runs.len() as Real;
    let it: Vec<Real> = runs.iter().map(|r| r.iterations as Real).collect();
    let mean = it.iter().sum::<Real>() / n;
    let sd = (it.iter().map(|x| (x - mean).powi(2)).sum::<Real>() / (n - 1.0).max(1.0)).sqrt();
    let pct = |f: &dyn Fn(&Run) -> bool| 100.0 * runs.iter().filter(|r| f(r)).count() as Real / n;
    let decisions: usize = runs.iter().map(|r| r.decisions).sum();
    let time: Duration = runs.iter().map(|r| r.decide_time).sum();
    let max = runs.iter().map(|r| r.max_decide).max().unwrap_or_default();
    let all: Vec<Real> = runs
        .iter()
        .filter_map(|r| r.all_localized_at)
        .map(|x| x as Real)
        .collect();
    for (i, r) in runs.iter().enumerate() {
        eprintln!(
            "seed {i:2} v{} it {:4} local {:4} global {:4} turns {:3} ever {:?} end {:?} all-at {:?}",
            r.start_vertex,
            r.iterations,
            r.local,
            r.global,
            r.turns,
            r.ever,
            r.at_end,
            r.all_localized_at
        );
    }
    eprintln!("overrides {extra:?}");
    eprintln!(
        "total iterations {mean:.1} ± {sd:.1} (capped {})",
        runs.iter().filter(|r| r.capped).count()
    );
    eprintln!(
        "local share {:.1} %, turns in place {:.1} per run",
        100.0 * runs.iter().map(|r| r.local).sum::<usize>() as Real / decisions as Real,
        runs.iter().map(|r| r.turns).sum::<usize>() as Real / n
    );
    eprintln!(
        "S1 at end {:.0} % (ever {:.0} %), S2 at end {:.0} % (ever {:.0} %), S3 ever {:.0} %, at end {:.0} %",
        pct(&|r| r.at_end[0]),
        pct(&|r| r.ever[0]),
        pct(&|r| r.at_end[1]),
        pct(&|r| r.ever[1]),
        pct(&|r| r.ever[2]),
        pct(&|r| r.at_end[2])
    );
    if !all.is_empty() {
        eprintln!(
            "all three localized in {} runs, first at {:.1} on average",
            all.len(),
            all.iter().sum::<Real>() / all.len() as Real
        );
    }
    eprintln!(
        "decision time: mean {:.1} µs, max {:.1} µs over {decisions} decisions",
        time.as_secs_f64() * 1e6 / decisions as Real,
        max.as_secs_f64() * 1e6
    );
    for (k, name) in [
        "local",
        "global, curiosity computed",
        "global, sub-goal kept",
    ]
    .iter()
    .enumerate()
    {
        let mut v: Vec<Real> = runs
            .iter()
            .flat_map(|r| r.times[k].iter().copied())
            .collect();
        v.sort_by(|a, b| a.total_cmp(b));
        if v.is_empty() {
            continue;
        }
        let q = |f: Real| v[((v.len() - 1) as Real * f).round() as usize];
        eprintln!(
            "  {name}: {} decisions, mean {:.0} µs, median {:.0}, p99 {:.0}, max {:.0}",
            v.len(),
            v.iter().sum::<Real>() / v.len() as Real,
            q(0.5),
            q(0.99),
            q(1.0)
        );
    }
}

/// The Monte Carlo error of the curiosity (the figure behind the default
/// `planner.curiosity_tie`): at every decision of seed 1 that computes the
/// curiosity, 40 bootstrap resamples of the particles (multinomial, by
/// weight) give 40 curiosities per cell; reported are the relative sd
/// over the resamples for the most curious unvisited cell, and the median
/// over the unvisited cells.
/// `cargo test --release -p radloc-planner --test closed_loop -- --ignored curiosity_monte_carlo --nocapture`
#[test]
#[ignore]
fn curiosity_monte_carlo_error() {
    use radloc_filter::View32;
    use rand::RngExt;
    let s = scenario("reference-site", &[]);
    let map = Map::from_scenario(&s);
    let mut rng = stream_rng(99, 0, Stream::Filter);
    let mut view = View32::default();
    let (mut top_errs, mut median_errs) = (Vec::new(), Vec::new());
    run_with(&s, 1, &mut |t, pf, visits| {
        let w = pf.weights();
        let mut cdf = Vec::with_capacity(w.len());
        let mut acc = 0.0;
        for &wi in w {
            acc += wi;
            cdf.push(acc);
        }
        let unvisited: Vec<usize> = (0..map.cells.len())
            .filter(|&k| !visits.is_visited(k))
            .collect();
        let mut full = Vec::new();
        radloc_planner::global::curiosity(pf, map.cells.centres(), &mut view, &mut full);
        let top = *unvisited
            .iter()
            .max_by(|&&a, &&b| full[a].total_cmp(&full[b]))
            .expect("an unvisited cell");
        let mut samples = vec![Vec::new(); map.cells.len()];
        let mut out = Vec::new();
        for _ in 0..40 {
            let idx: Vec<usize> = (0..w.len())
                .map(|_| {
                    let u: Real = rng.random::<Real>() * acc;
                    cdf.partition_point(|&c| c < u).min(w.len() - 1)
                })
                .collect();
            let boot = ParticleFilter::from_particles(
                pf.config().clone(),
                pf.particles().gather(&idx),
                stream_rng(0, 0, Stream::Filter),
            );
            radloc_planner::global::curiosity(&boot, map.cells.centres(), &mut view, &mut out);
            for (k, &c) in out.iter().enumerate() {
                samples[k].push(c);
            }
        }
        let rel = |k: usize| {
            let v = &samples[k];
            let m = v.iter().sum::<Real>() / v.len() as Real;
            let sd =
                (v.iter().map(|x| (x - m).powi(2)).sum::<Real>() / (v.len() - 1) as Real).sqrt();
            sd / m.max(1e-12)
        };
        let mut rels: Vec<Real> = unvisited.iter().map(|&k| rel(k)).collect();
        rels.sort_by(Real::total_cmp);
        let med = rels[rels.len() / 2];
        eprintln!(
            "t {t:3}: {} unvisited, most curious cell {top}: relative sd {:.4}; median over unvisited {:.4}",
            unvisited.len(),
            rel(top),
            med
        );
        top_errs.push(rel(top));
        median_errs.push(med);
    });
    top_errs.sort_by(Real::total_cmp);
    median_errs.sort_by(Real::total_cmp);
    eprintln!(
        "over {} decisions: most curious cell's relative sd, median {:.4} (min {:.4}, max {:.4}); median cell's, median {:.4}",
        top_errs.len(),
        top_errs[top_errs.len() / 2],
        top_errs[0],
        top_errs[top_errs.len() - 1],
        median_errs[median_errs.len() / 2]
    );
}
