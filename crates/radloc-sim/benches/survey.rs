//! Whole surveys on one thread: an active survey of the reference site
//! (about 300 iterations at N = 10^4) and a systematic one (472 samples).

use criterion::{Criterion, criterion_group, criterion_main};
use radloc_core::Scenario;
use radloc_planner::active::ActivePlanner;
use radloc_sim::survey::{ActiveOptions, NoObserver, RunSeed, run_active, run_systematic};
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
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
