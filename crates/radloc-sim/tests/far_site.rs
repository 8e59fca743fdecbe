//! The reference site placed where projected coordinates put a real one,
//! at (500 000, 5 500 000) m (a UTM easting and northing): the planner
//! decides as it does at the origin, and surveys there end as they do at
//! the origin.
//!
//! A survey there is not the same survey bit for bit: f64 positions near
//! 5.5e6 m round to 1e-9 m, unlike near 0, and within some tens of
//! iterations one of the filter's random choices (a Poisson draw, a
//! resampling index) comes out otherwise and the runs part. So the
//! decisions are compared on the same filter state, moved (every decision
//! of a survey), and the surveys by their statistics.

use radloc_core::Scenario;
use radloc_core::math::{Point, Pose, Real};
use radloc_core::physics::Source;
use radloc_core::rng::{Stream, stream_rng};
use radloc_filter::{FilterConfig, ParticleFilter};
use radloc_planner::active::ActivePlanner;
use radloc_planner::{Map, Planner, World};
use radloc_sim::survey::{
    ActiveOptions, IterationView, NoObserver, RunSeed, SurveyObserver, SurveyRun, run_active,
};

const FAR: Point = Point::new(500_000.0, 5_500_000.0);

/// `--set` options that move the reference site (region and sources) by
/// `d`.
fn moved_by(d: Point) -> Vec<String> {
    let s = Scenario::reference_site();
    let pt = |p: &Point| format!("[{:?}, {:?}]", p.x + d.x, p.y + d.y);
    let ring = |r: &[Point]| format!("[{}]", r.iter().map(pt).collect::<Vec<_>>().join(", "));
    let obstacles: Vec<String> = s.region.obstacles().iter().map(|o| ring(o)).collect();
    let sources: Vec<String> = s
        .sources
        .iter()
        .map(|t| {
            format!(
                "{{label = {:?}, position = {}, intensity = {:?}}}",
                t.label,
                pt(&t.position),
                t.intensity
            )
        })
        .collect();
    vec![
        format!("region.boundary={}", ring(s.region.boundary())),
        format!("region.obstacles=[{}]", obstacles.join(", ")),
        format!("sources=[{}]", sources.join(", ")),
    ]
}

/// The reference site, moved by `d`, with `extra` settings.
fn site(d: Point, extra: &[&str]) -> Scenario {
    let mut set: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    if d != Point::new(0.0, 0.0) {
        set.extend(moved_by(d));
    }
    Scenario::load(None, &set).unwrap()
}

/// `ps`'s particles as a filter of `cfg`, moved by `d` (equal weights).
fn filter_of(pf: &ParticleFilter, cfg: &FilterConfig, d: Point) -> ParticleFilter {
    let ps = pf.particles();
    let mut moved = ps.clone();
    for i in 0..ps.len() {
        let sources: Vec<Source> = ps
            .sources(i)
            .into_iter()
            .map(|s| Source {
                x: s.x + d.x,
                y: s.y + d.y,
                ..s
            })
            .collect();
        moved.set_particle(i, ps.background(i), &sources);
    }
    ParticleFilter::from_particles(cfg.clone(), moved, stream_rng(1, 0, Stream::Filter))
}

/// Beside a survey at the origin, two planners decide on its every filter
/// state: one here, one on the same state moved to the far site.
struct Twins {
    here: (Map, FilterConfig, ActivePlanner),
    far: (Map, FilterConfig, ActivePlanner),
    decisions: usize,
    curiosities: usize,
    worst_curiosity: Real,
    worst_command: Real,
}

impl SurveyObserver for Twins {
    fn on_iteration(&mut self, v: &IterationView<'_>) {
        let pf = v.engine.filter();
        let step = v.outcome.info;
        let pose = v.record.pose;
        let decide = |(map, cfg, planner): &mut (Map, FilterConfig, ActivePlanner), d: Point| {
            let f = filter_of(pf, cfg, d);
            let e = f.peek_estimate();
            let world = World {
                map,
                filter: &f,
                estimate: &e,
                step: &step,
                pose: Pose::new(pose.x + d.x, pose.y + d.y, pose.heading),
                visits: v.engine.visits(),
                detection: None,
                investigate: &[],
            };
            let dec = planner.decide(&world);
            let cur = planner
                .last_info()
                .curiosity_computed
                .then(|| planner.curiosity().to_vec());
            (dec, cur, e)
        };
        let (a, ca, ea) = decide(&mut self.here, Point::new(0.0, 0.0));
        let (b, cb, eb) = decide(&mut self.far, FAR);
        let k = v.record.iteration;
        assert_eq!(
            (a.mode, a.turn_in_place, a.subgoal),
            (b.mode, b.turn_in_place, b.subgoal),
            "iteration {k}"
        );
        let dc = (a.command.v - b.command.v)
            .abs()
            .max((a.command.omega - b.command.omega).abs());
        assert!(
            dc < 1e-6,
            "iteration {k}: {:?} vs {:?}",
            a.command,
            b.command
        );
        self.worst_command = self.worst_command.max(dc);
        assert_eq!(ca.is_some(), cb.is_some(), "iteration {k}");
        if let (Some(ca), Some(cb)) = (ca, cb) {
            for (x, y) in ca.iter().zip(&cb) {
                // The f32 kernels' tolerance against f64 (1e-4), at both
                // sites, bounds their difference.
                let r = (x - y).abs() / x.abs().max(1e-9);
                assert!(r < 1e-4, "iteration {k}: curiosity {x} vs {y}");
                self.worst_curiosity = self.worst_curiosity.max(r);
            }
            self.curiosities += 1;
        }
        assert_eq!(ea.count, eb.count, "iteration {k}");
        for (s, t) in ea.sources.iter().zip(&eb.sources) {
            assert!((s.x + FAR.x - t.x).abs() < 1e-6 && (s.y + FAR.y - t.y).abs() < 1e-6);
            assert_eq!(s.valid, t.valid, "iteration {k}");
        }
        self.decisions += 1;
    }
}

#[test]
fn the_planner_decides_at_the_far_site_as_at_the_origin() {
    let set = ["filter.particles=2000"];
    let (here, far) = (site(Point::new(0.0, 0.0), &set), site(FAR, &set));
    let twin = |s: &Scenario| {
        let map = Map::from_scenario(s);
        let mut p = ActivePlanner::from_params(&s.planner);
        p.prepare(&map);
        (map, FilterConfig::from_scenario(s), p)
    };
    let (mh, mf) = (Map::from_scenario(&here), Map::from_scenario(&far));
    assert_eq!(mh.cells.len(), mf.cells.len());
    for (a, b) in mh.cells.centres().iter().zip(mf.cells.centres()) {
        assert!((a.x + FAR.x - b.x).abs() < 1e-6 && (a.y + FAR.y - b.y).abs() < 1e-6);
    }
    for seed in [1, 2] {
        let mut twins = Twins {
            here: twin(&here),
            far: twin(&far),
            decisions: 0,
            curiosities: 0,
            worst_curiosity: 0.0,
            worst_command: 0.0,
        };
        let opts = ActiveOptions {
            seed: RunSeed { seed, run: 0 },
            no_sources: false,
            start_vertex: None,
        };
        let run = run_active(
            &here,
            &opts,
            Box::new(ActivePlanner::from_params(&here.planner)),
            &mut twins,
        )
        .unwrap();
        assert_eq!(twins.decisions, run.iterations());
        assert!(twins.curiosities > 20, "{}", twins.curiosities);
        eprintln!(
            "seed {seed}: {} decisions, {} curiosity passes, worst curiosity difference {:e} \
             (relative), worst command difference {:e}",
            twins.decisions, twins.curiosities, twins.worst_curiosity, twins.worst_command
        );
    }
}

fn stats(runs: &[SurveyRun]) -> (Real, Real) {
    let it: Vec<Real> = runs.iter().map(|r| r.iterations() as Real).collect();
    let n = it.len() as Real;
    let mean = it.iter().sum::<Real>() / n;
    let var = it.iter().map(|x| (x - mean).powi(2)).sum::<Real>() / (n - 1.0);
    (mean, var)
}

#[test]
fn surveys_at_the_far_site_end_as_at_the_origin() {
    // A constant background: the simulated terrain is drawn in absolute
    // coordinates, so the far site would have other hills.
    let set = ["filter.particles=2000", "background.variation_sigma=0"];
    let (here, far) = (site(Point::new(0.0, 0.0), &set), site(FAR, &set));
    let runs = |s: &Scenario| -> Vec<SurveyRun> {
        (0..12)
            .map(|run| {
                let opts = ActiveOptions {
                    seed: RunSeed { seed: 7, run },
                    no_sources: false,
                    start_vertex: None,
                };
                let p = Box::new(ActivePlanner::from_params(&s.planner));
                run_active(s, &opts, p, &mut NoObserver).unwrap()
            })
            .collect()
    };
    let (a, b) = (runs(&here), runs(&far));
    let mut same_start = 0;
    for (r, q) in a.iter().zip(&b) {
        assert!(q.completed && !q.capped && q.safety_violations == 0);
        // The same start and first steps, until the runs part.
        let p = r.records[0].pose;
        let f = q.records[0].pose;
        if (p.x + FAR.x - f.x).abs() < 1e-6 && (p.y + FAR.y - f.y).abs() < 1e-6 {
            same_start += 1;
        }
    }
    assert_eq!(same_start, a.len());
    let ((ma, va), (mb, vb)) = (stats(&a), stats(&b));
    let se = ((va + vb) / a.len() as Real).sqrt();
    eprintln!(
        "iterations: origin {ma:.1} ± {:.1}, far {mb:.1} ± {:.1}",
        va.sqrt(),
        vb.sqrt()
    );
    assert!((ma - mb).abs() < 3.0 * se, "{ma} vs {mb} (se {se})");
    // The sources found as often (at any iteration: with 2000 particles
    // the end alone is a coin toss), within three standard deviations of
    // the difference of two binomial counts.
    let found = |runs: &[SurveyRun], k: usize| {
        runs.iter()
            .filter(|r| r.metrics().sources[k].ever_localized)
            .count()
    };
    for k in 0..3 {
        let (x, y) = (found(&a, k), found(&b, k));
        let n = a.len() as Real;
        let p = (x + y) as Real / (2.0 * n);
        let sd = (2.0 * n * p * (1.0 - p)).sqrt();
        eprintln!("source {k} found: origin {x}, far {y} of {n}");
        assert!(
            x.abs_diff(y) as Real <= 3.0 * sd + 1.0,
            "source {k}: {x} vs {y}"
        );
    }
}
