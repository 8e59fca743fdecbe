//! Hot paths of the active planner at N = 10^4 on the reference site, with
//! a posterior after 120 simulated readings along a lawn-mower line (so the
//! source counts and weights are realistic), all on one thread:
//!
//! * whole decisions of [`ActivePlanner::decide`]: a global one that
//!   chooses a new sub-goal (the curiosity of the 29 free cells, the
//!   search, the steering point, the candidates) and a local one (the
//!   entropy of the 5 candidates); a decision that needed both would cost
//!   their sum;
//! * their kernels: the entropy of the 5 candidates and the curiosity of the
//!   29 cells in single precision (as the planner runs them, the f32 copy
//!   of the particles included), the f32 copy alone, and the f64
//!   references;
//! * the navigation grid and one distance field.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use radloc_core::math::{Point, Pose, Real};
use radloc_core::measurement::Measurement;
use radloc_core::physics::{dead_time, expected_rate};
use radloc_core::rng::{Stream, stream_rng};
use radloc_core::scenario::Scenario;
use radloc_filter::View32;
use radloc_filter::{FilterConfig, ParticleFilter};
use radloc_planner::global::curiosity;
use radloc_planner::local::{entropies, estimate_sources, hypothetical_reading};
use radloc_planner::navigation::NavGrid;
use radloc_planner::{ActivePlanner, Map, Mode, Planner, Visits, World};
use rand_distr::{Distribution, StandardNormal};
use std::hint::black_box;

fn posterior(s: &Scenario) -> ParticleFilter {
    let truth = s.true_sources();
    let mut pf = ParticleFilter::new(
        FilterConfig::from_scenario(s),
        stream_rng(1, 0, Stream::Filter),
    );
    let mut noise = stream_rng(1, 0, Stream::Detector);
    let (min, max) = s.region.bbox();
    let (mut t, mut x, mut y, mut dir) = (0.0, min.x, min.y + 0.5, 1.0);
    while t < 120.0 {
        x += 0.6 * dir;
        if x > max.x || x < min.x {
            dir = -dir;
            y += 1.0;
        }
        let p = Point::new(x, y);
        if !s.region.is_free(p) {
            continue;
        }
        let l = dead_time(expected_rate(p, 500.0, &truth, 0.5), 2e-5);
        let z: Real = StandardNormal.sample(&mut noise);
        t += 1.0;
        pf.step(&Measurement {
            t,
            x,
            y,
            heading: None,
            cps: (l + l.sqrt() * z).max(0.0),
        })
        .unwrap();
    }
    pf
}

/// Benchmarks one decision of `planner` in `world`, each iteration with
/// a fresh clone of it (no state carried between iterations).
fn bench_decision(c: &mut Criterion, name: &str, planner: &ActivePlanner, world: &World<'_>) {
    c.bench_function(name, |b| {
        b.iter_batched(
            || planner.clone(),
            |mut p| black_box(p.decide(black_box(world))),
            BatchSize::SmallInput,
        )
    });
}

fn bench(c: &mut Criterion) {
    let s = Scenario::reference_site();
    let pf = posterior(&s);
    let est = pf.peek_estimate();
    let cells = s.cells();
    let map = Map::from_scenario(&s);

    // Whole decisions. Global: the robot at (16, 11), heading west, in a
    // visited cell, so the planner computes the curiosity and chooses a
    // sub-goal. Local: the same place with its cell unvisited and the
    // relative mean weight below ŵ_thr.
    let pose = Pose {
        x: 16.0,
        y: 11.0,
        heading: std::f64::consts::PI,
    };
    let here = map.cells.free_cell_of(pose.position());
    let mut visited = Visits::new(map.cells.len(), map.survey.min_samples_per_cell);
    for _ in 0..map.survey.min_samples_per_cell {
        visited.record(here);
    }
    let unvisited = Visits::new(map.cells.len(), map.survey.min_samples_per_cell);
    let step = pf.last_step().expect("the posterior has stepped");
    let mut low = step;
    low.log_relative_mean_weight = (0.1 as Real).ln();
    let mut fresh = ActivePlanner::new();
    fresh.prepare(&map);
    let world = World {
        map: &map,
        filter: &pf,
        estimate: &est,
        step: &step,
        pose,
        visits: &visited,
        detection: None,
        investigate: &[],
    };
    // Each iteration decides with a fresh planner: no sub-goal kept.
    let mut decision = |name: &str, world: &World<'_>, mode: Mode| {
        assert_eq!(fresh.clone().decide(world).mode, mode);
        bench_decision(c, name, &fresh, world);
    };
    decision(
        "decision, global with a new sub-goal N=1e4",
        &world,
        Mode::Global,
    );
    let local = World {
        step: &low,
        visits: &unvisited,
        detection: None,
        investigate: &[],
        ..world
    };
    decision("decision, local N=1e4", &local, Mode::Local);

    // Decisions against the size of the site (the scale table of
    // BENCHMARKS.md): the reference site (29 cells), the medium field
    // (about 100), the large field (about 420) and the huge field (about
    // 1800).
    //
    // The detection planner choosing a new target, with a map of readings
    // along lawn-mower lines 6 m apart over the lower half of the site (so
    // that half the map has deficits); no particles are read. The paper's
    // planner choosing a new sub-goal from a prior cloud of N = 10^4 (the
    // curiosity of every cell), the robot at the centroid in a visited cell.
    let site_file = |name: &str| {
        Scenario::load(
            Some(
                &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join(format!("../../scenarios/{name}.toml")),
            ),
            &[],
        )
        .unwrap_or_else(|e| panic!("the {name} scenario: {e}"))
    };
    for (name, site) in [
        ("reference site", s.clone()),
        ("medium field", site_file("medium-field")),
        ("large field", site_file("large-field")),
        ("huge field", site_file("huge-field")),
    ] {
        let dmap = Map::from_scenario(&site);
        let mut det =
            radloc_filter::DetectionMap::new(radloc_filter::DetectionConfig::from_scenario(&site));
        let (min, max) = site.region.bbox();
        let mut y = min.y + 1.0;
        while y < 0.5 * (min.y + max.y) {
            let mut x = min.x;
            while x < max.x {
                let p = Point::new(x, y);
                if site.region.is_free(p) {
                    det.add(p, 500.0);
                }
                x += 0.6;
            }
            y += 6.0;
        }
        let planner =
            ActivePlanner::new().with_kind(radloc_core::scenario::PlannerKindParam::Detection);
        let mut planner = planner;
        planner.prepare(&dmap);
        let c0 = site.region.centroid();
        let robot = Pose {
            x: c0.x,
            y: c0.y,
            heading: 0.0,
        };
        let pfd = ParticleFilter::new(
            FilterConfig::from_scenario(&site),
            stream_rng(1, 0, Stream::Filter),
        );
        let estd = pfd.peek_estimate();
        let vis = Visits::new(dmap.cells.len(), dmap.survey.min_samples_per_cell);
        let w = World {
            map: &dmap,
            filter: &pfd,
            estimate: &estd,
            step: &step,
            pose: robot,
            visits: &vis,
            detection: Some(&det),
            investigate: &[],
        };
        let cells = dmap.cells.len();
        bench_decision(
            c,
            &format!("decision, detection planner, new target, {name} ({cells} cells)"),
            &planner,
            &w,
        );
        // The sweep planner, the robot at the start of its lawn-mower: its
        // first decision builds the path; the later ones follow it.
        let mut sweep =
            ActivePlanner::new().with_kind(radloc_core::scenario::PlannerKindParam::Sweep);
        sweep.prepare(&dmap);
        let start = radloc_planner::sweep::sweep_path(
            &site.region,
            dmap.planner.sweep_spacing,
            dmap.planner.sweep_angle.to_radians(),
        )[0];
        let ws = World {
            pose: Pose {
                x: start.x,
                y: start.y,
                heading: 0.0,
            },
            ..w
        };
        bench_decision(
            c,
            &format!("decision, sweep planner, first (builds the path), {name} ({cells} cells)"),
            &sweep,
            &ws,
        );
        assert_eq!(sweep.decide(&ws).mode, Mode::Systematic);
        bench_decision(
            c,
            &format!("decision, sweep planner, on the path, {name} ({cells} cells)"),
            &sweep,
            &ws,
        );
        // The same with the path follower looking 4 decisions ahead
        // (planner.sweep_track = 4): up to 5^4 action sequences.
        let mut tmap = dmap.clone();
        tmap.planner.sweep_track = 4;
        let wt = World { map: &tmap, ..ws };
        let mut tracking =
            ActivePlanner::new().with_kind(radloc_core::scenario::PlannerKindParam::Sweep);
        tracking.prepare(&tmap);
        assert_eq!(tracking.decide(&wt).mode, Mode::Systematic);
        bench_decision(
            c,
            &format!(
                "decision, sweep planner, on the path, tracking 4 ahead, {name} ({cells} cells)"
            ),
            &tracking,
            &wt,
        );
        // Every DETOUR_EVERY-th decision on the path looks for a detour
        // (the value of every cell within planner.sweep_detour).
        let mut searching = sweep.clone();
        for _ in 2..radloc_planner::active::DETOUR_EVERY {
            searching.decide(&ws);
        }
        bench_decision(
            c,
            &format!("decision, sweep planner, detour search, {name} ({cells} cells)"),
            &searching,
            &ws,
        );
        let mut paper = ActivePlanner::new();
        paper.prepare(&dmap);
        let mut seen = Visits::new(dmap.cells.len(), dmap.survey.min_samples_per_cell);
        let at = dmap.cells.free_cell_of(robot.position());
        for _ in 0..dmap.survey.min_samples_per_cell {
            seen.record(at);
        }
        let wp = World {
            visits: &seen,
            detection: None,
            ..w
        };
        assert_eq!(paper.clone().decide(&wp).mode, Mode::Global);
        bench_decision(
            c,
            &format!("decision, paper planner, new sub-goal, {name} ({cells} cells)"),
            &paper,
            &wp,
        );
    }

    // Kernels.
    let pts: Vec<Point> = (0..5)
        .map(|k| Point::new(10.0 + 0.2 * k as Real, 5.0))
        .collect();
    let mut view = View32::default();
    let mut out = Vec::new();
    c.bench_function("entropy of 5 candidates N=1e4", |b| {
        b.iter(|| {
            entropies(&pf, &est, &s.detector, black_box(&pts), &mut view, &mut out);
            black_box(out[0])
        })
    });
    c.bench_function("curiosity of 29 cells N=1e4", |b| {
        b.iter(|| {
            curiosity(&pf, black_box(cells.centres()), &mut view, &mut out);
            black_box(out[0])
        })
    });
    c.bench_function("f32 copy of the particles N=1e4", |b| {
        b.iter(|| view.load(black_box(&pf)))
    });
    let n = pf.weights().len();
    let (mut rates, mut log_w) = (vec![0.0; n], vec![0.0; n]);
    let sources = estimate_sources(&est);
    c.bench_function("entropy of 5 candidates N=1e4 (f64 reference)", |b| {
        b.iter(|| {
            let mut h = 0.0;
            for &p in black_box(&pts) {
                let nu = hypothetical_reading(&est, &sources, p, &s.detector);
                h += pf.entropy_after(p, nu, &mut rates, &mut log_w);
            }
            black_box(h)
        })
    });
    c.bench_function("curiosity of 29 cells N=1e4 (f64 reference)", |b| {
        b.iter(|| {
            let mut sd = 0.0;
            for &p in black_box(cells.centres()) {
                sd += pf.detected_rate_spread(p, &mut rates).1;
            }
            black_box(sd)
        })
    });

    c.bench_function("navigation grid, reference site", |b| {
        b.iter(|| black_box(NavGrid::new(&s.region, 1.5, 1.0)))
    });
    let nav = NavGrid::new(&s.region, 1.5, 1.0);
    c.bench_function("distance field, reference site", |b| {
        b.iter(|| black_box(nav.field(&s.region, black_box(Point::new(16.0, 11.0)))))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = bench
}
criterion_main!(benches);
