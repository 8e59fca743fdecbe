//! Whole surveys on one thread: an active survey of the reference site
//! (about 300 iterations at N = 10^4) and a systematic one (472 samples).

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, criterion_group, criterion_main};
use radloc_core::Scenario;
use radloc_filter::{RefineConfig, refine};
use radloc_planner::active::ActivePlanner;
use radloc_sim::survey::{
    ActiveOptions, NoObserver, RunSeed, SurveyRun, run_active, run_systematic,
};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let s = Scenario::reference_site();
    let seed = RunSeed { seed: 1, run: 0 };
    let mut g = c.benchmark_group("survey");
    g.sample_size(10);
    g.bench_function("active survey, reference site, N=1e4, one thread", |b| {
        b.iter(|| {
            let opts = ActiveOptions {
                seed,
                no_sources: false,
                start_vertex: Some(2),
            };
            let planner = Box::new(ActivePlanner::from_params(&s.planner));
            black_box(
                run_active(&s, &opts, planner, &mut NoObserver)
                    .unwrap()
                    .iterations(),
            )
        })
    });
    g.bench_function(
        "systematic survey, reference site, N=1e4, one thread",
        |b| {
            b.iter(|| {
                black_box(
                    run_systematic(&s, seed, seed, false, false, &mut NoObserver)
                        .unwrap()
                        .iterations(),
                )
            })
        },
    );
    // The refinement alone, on the active survey's 304 readings and on the
    // systematic survey's 472, from the filter's final hypotheses.
    let opts = ActiveOptions {
        seed,
        no_sources: false,
        start_vertex: Some(2),
    };
    let planner = Box::new(ActivePlanner::from_params(&s.planner));
    let active = run_active(&s, &opts, planner, &mut NoObserver).unwrap();
    let sys = run_systematic(&s, seed, seed, false, false, &mut NoObserver).unwrap();
    for (name, run) in [("active", &active), ("systematic", &sys)] {
        let label = format!(
            "refinement of the {name} survey's {} readings",
            run.measurements.len()
        );
        bench_refinement(&mut g, &label, &s, run);
    }
    // And on the large field's systematic survey (80 × 50 m, 782
    // background bumps): the banded solver's case.
    let large = Scenario::load(
        Some(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/large-field.toml"
        ))),
        &[],
    )
    .unwrap();
    let run = run_systematic(&large, seed, seed, false, false, &mut NoObserver).unwrap();
    let label = format!(
        "refinement of the large field's systematic survey, {} readings",
        run.measurements.len()
    );
    bench_refinement(&mut g, &label, &large, &run);
    g.finish();
}

/// The refinement of `run`'s readings from the filter's final hypotheses.
fn bench_refinement(
    g: &mut BenchmarkGroup<'_, WallTime>,
    label: &str,
    s: &Scenario,
    run: &SurveyRun,
) {
    let cfg = RefineConfig::from_scenario(s);
    let last = run.records.last().unwrap().estimate();
    let starts = last.as_sources();
    g.bench_function(label, |b| {
        b.iter(|| {
            black_box(
                refine(&cfg, &run.measurements, last.background, &starts)
                    .unwrap()
                    .sources
                    .len(),
            )
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
