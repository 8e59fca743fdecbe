//! Hot paths of the active planner at N = 10^4 on the reference site, with
//! a posterior after 120 simulated readings along a lawn-mower line (so the
//! source counts and weights are realistic): the entropy of the 5
//! candidates (local planner), the curiosity of the 29 free cells (global
//! planner, on one thread and over rayon, and the true rates alone, without
//! the dead time's exponential), the navigation grid and one distance field.

use criterion::{Criterion, criterion_group, criterion_main};
use radloc_core::math::{Point, Real};
use radloc_core::measurement::Measurement;
use radloc_core::physics::{dead_time, expected_rate};
use radloc_core::rng::{Stream, stream_rng};
use radloc_core::scenario::Scenario;
use radloc_filter::{FilterConfig, ParticleFilter};
use radloc_planner::global::{curiosity, curiosity_parallel};
use radloc_planner::local::{EntropyScratch, entropies};
use radloc_planner::navigation::NavGrid;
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

fn bench(c: &mut Criterion) {
    let s = Scenario::reference_site();
    let pf = posterior(&s);
    let est = pf.peek_estimate();
    let cells = s.cells();
    let pts: Vec<Point> = (0..5)
        .map(|k| Point::new(10.0 + 0.2 * k as Real, 5.0))
        .collect();
    let mut scratch = EntropyScratch::default();
    let mut out = Vec::new();
    c.bench_function("entropy of 5 candidates N=1e4", |b| {
        b.iter(|| {
            entropies(
                &pf,
                &est,
                &s.detector,
                black_box(&pts),
                &mut scratch,
                &mut out,
            );
            black_box(out[0])
        })
    });
    let mut rates = Vec::new();
    c.bench_function("curiosity of 29 cells N=1e4", |b| {
        b.iter(|| {
            curiosity(&pf, black_box(cells.centres()), &mut rates, &mut out);
            black_box(out[0])
        })
    });
    let slots = pf.particles().max_count();
    let mut tr = vec![0.0; pf.weights().len()];
    c.bench_function("true rates only at 29 cells N=1e4", |b| {
        b.iter(|| {
            for &p in cells.centres() {
                pf.particles().true_rates_at(p, 0.5, slots, &mut tr);
            }
            black_box(tr[0])
        })
    });
    c.bench_function("curiosity of 29 cells N=1e4 (rayon)", |b| {
        b.iter(|| {
            curiosity_parallel(&pf, black_box(cells.centres()), &mut out);
            black_box(out[0])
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
