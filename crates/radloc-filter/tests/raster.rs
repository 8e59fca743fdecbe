//! A filter-only check on the reference site: a crude raster of noisy
//! readings (normal approximation of the counting noise, constant
//! background) must localise the two strong sources.

use radloc_core::math::Point;
use radloc_core::measurement::Measurement;
use radloc_core::physics::{dead_time, expected_rate};
use radloc_core::rng::{Stream, stream_rng};
use radloc_core::scenario::Scenario;
use radloc_filter::{FilterConfig, ParticleFilter};
use rand_distr::{Distribution, Normal};

#[test]
fn raster_localises_strong_sources() {
    let s = Scenario::reference_site();
    let truth = s.true_sources();
    let mut noise = stream_rng(7, 0, Stream::Detector);
    let mut pf = ParticleFilter::new(
        FilterConfig::from_scenario(&s),
        stream_rng(7, 0, Stream::Filter),
    );
    let (min, max) = s.region.bbox();
    let mut t = 0.0;
    let mut y = min.y + 0.5;
    let mut dir = 1.0;
    let t0 = std::time::Instant::now();
    while y < max.y {
        let mut x = if dir > 0.0 { min.x } else { max.x };
        while (dir > 0.0 && x <= max.x) || (dir < 0.0 && x >= min.x) {
            let p = Point::new(x, y);
            if s.region.is_free(p) {
                let l = expected_rate(p, 500.0, &truth, 0.5);
                let ld = dead_time(l, 2e-5);
                let nu = Normal::new(ld, ld.sqrt())
                    .unwrap()
                    .sample(&mut noise)
                    .max(0.0);
                t += 1.0;
                pf.step(&Measurement {
                    t,
                    x,
                    y,
                    heading: None,
                    cps: nu,
                })
                .unwrap();
            }
            x += dir * 0.6;
        }
        dir = -dir;
        y += 1.0;
    }
    let e = pf.estimate();
    eprintln!(
        "{} steps in {:?}; E[r] = {:.2}; {:?}",
        t,
        t0.elapsed(),
        e.expected_count,
        e.sources
    );
    for src in &truth[..2] {
        let best = e
            .valid_sources()
            .map(|h| Point::new(h.x, h.y).dist(Point::new(src.x, src.y)))
            .fold(f64::INFINITY, f64::min);
        assert!(
            best < 1.0,
            "source at ({}, {}) not found: {best}",
            src.x,
            src.y
        );
    }
}
