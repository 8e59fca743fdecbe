//! Hot paths of the particle filter at N = 10^4 with the prior's source
//! counts: one correction (all weights, normalisation, N_eff) and one
//! resampling plus regularisation (jitter, dissolve, birth/death), and
//! that resampling checked against a 300-reading history.

use criterion::{Criterion, criterion_group, criterion_main};
use radloc_core::math::Point;
use radloc_core::measurement::Measurement;
use radloc_core::rng::{Stream, stream_rng};
use radloc_core::scenario::Scenario;
use radloc_filter::{FilterConfig, ParticleFilter};
use std::hint::black_box;

fn filter() -> ParticleFilter {
    let s = Scenario::reference_site();
    ParticleFilter::new(
        FilterConfig::from_scenario(&s),
        stream_rng(1, 0, Stream::Filter),
    )
}

fn bench(c: &mut Criterion) {
    let z = Measurement {
        t: 0.0,
        x: 10.0,
        y: 6.0,
        heading: None,
        cps: 900.0,
    };
    let base = filter();
    // Correction only (no resampling), repeated on one filter: weights are
    // renormalised every time, so this is the steady-state cost of §3.3.
    let mut pf = filter();
    c.bench_function("correction N=1e4 (prior counts)", |b| {
        b.iter(|| black_box(pf.correct_only(black_box(&z))))
    });
    c.bench_function("resample+regularise N=1e4 (prior counts)", |b| {
        b.iter_batched_ref(
            || {
                let mut pf = base.clone();
                pf.correct_only(&z);
                pf
            },
            |pf| black_box(pf.resample_now(Point::new(z.x, z.y), z.cps)),
            criterion::BatchSize::LargeInput,
        )
    });
    c.bench_function("estimate N=1e4 (prior counts)", |b| {
        b.iter(|| black_box(base.peek_estimate()))
    });
    // The estimate as a survey makes it, with the alignment cache, after
    // 300 noiseless readings of the reference site's three sources along
    // lines 1 m apart: the set and weights stay the same between calls,
    // so every kept match holds (the steady state's cheapest case).
    let site = Scenario::reference_site();
    let mut surveyed = filter();
    for k in 0..300 {
        let (x, y) = (1.0 + (k % 20) as f64, 1.0 + (k / 20) as f64);
        let p = Point::new(x, y);
        let cps = site.background.rate
            + site
                .sources
                .iter()
                .map(|s| {
                    radloc_core::physics::source_rate(
                        s.intensity,
                        p.dist2(s.position),
                        site.detector.height,
                    )
                })
                .sum::<f64>();
        let z = Measurement {
            t: k as f64,
            x,
            y,
            heading: None,
            cps,
        };
        surveyed.step(&z).expect("finite reading");
    }
    c.bench_function("estimate N=1e4, cached, after 300 readings", |b| {
        b.iter(|| black_box(surveyed.estimate()))
    });
    // The same resampling with its moves checked against a history of 300
    // readings (`filter.history_moves = 1`): one whole-history likelihood
    // of every proposed particle, in chunks on rayon.
    let s = Scenario::load(
        None,
        &[
            "filter.history_moves=1".into(),
            "filter.resample_threshold=0".into(),
        ],
    )
    .expect("valid settings");
    let mut checked = ParticleFilter::new(
        FilterConfig::from_scenario(&s),
        stream_rng(1, 0, Stream::Filter),
    );
    for k in 0..300 {
        let z = Measurement {
            t: k as f64,
            x: 1.0 + (k % 30) as f64 * 0.6,
            y: 1.0 + (k / 30) as f64,
            heading: None,
            cps: 900.0,
        };
        checked.step(&z).expect("finite reading");
    }
    c.bench_function("checked resample N=1e4, 300 readings (prior counts)", |b| {
        b.iter_batched_ref(
            || checked.clone(),
            |pf| black_box(pf.resample_now(Point::new(z.x, z.y), z.cps)),
            criterion::BatchSize::LargeInput,
        )
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
