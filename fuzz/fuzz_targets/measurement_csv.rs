//! The measurements CSV of `radloc localize`: parsing, the screening
//! against the scenario (rows outside the free region or above the
//! detector's highest rate are skipped and counted), then the filter over
//! the first rows used (on a small site), as `radloc localize` runs it.

#![no_main]

use libfuzzer_sys::fuzz_target;
use radloc_fuzz::{SEED, scratch_dir, site};
use radloc_online::gate::Limits;
use radloc_online::read_input;
use radloc_sim::csv_io::parse_measurements;
use radloc_sim::summary::Summary;
use radloc_sim::survey::{NoObserver, PlannerKind, RunSeed, replay};

/// Rows handed to the filter (the parser sees them all).
const MAX_ROWS: usize = 32;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(ms) = parse_measurements(text, "fuzz.csv") {
        assert!(!ms.is_empty());
        for w in ms.windows(2) {
            assert!(w[0].t < w[1].t, "rows are in time order");
        }
        for m in &ms {
            assert!(m.t.is_finite() && m.x.is_finite() && m.y.is_finite());
            assert!(m.cps.is_finite() && m.cps >= 0.0);
        }
    }
    // As `radloc localize` reads it (a file whose first character is `{`
    // is taken as a record).
    let path = scratch_dir().join("measurements.csv");
    std::fs::write(&path, data).expect("the scratch file is writable");
    let s = site();
    let Ok(input) = read_input(&path, s, Some(SEED)) else {
        return;
    };
    let ms = &input.measurements;
    assert!(!ms.is_empty());
    assert_eq!(input.summary.used, ms.len());
    let max_rate = Limits::of(&s.detector).max_rate;
    for m in ms {
        assert!(s.region.is_free(m.position()), "a used row is free");
        assert!(m.cps <= max_rate, "a used rate is possible");
    }
    let seed = RunSeed { seed: SEED, run: 0 };
    let n = ms.len().min(MAX_ROWS);
    if let Ok(run) = replay(
        s,
        &ms[..n],
        seed,
        PlannerKind::Systematic,
        false,
        &mut NoObserver,
    ) {
        let positions: Vec<(f64, f64)> = s
            .sources
            .iter()
            .map(|t| (t.position.x, t.position.y))
            .collect();
        let summary = Summary::of(&run, &s.name, &positions);
        serde_json::to_string(&summary).expect("a summary serialises");
    }
});
