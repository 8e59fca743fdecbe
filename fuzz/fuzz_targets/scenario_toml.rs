//! Scenario files: TOML text, optionally with a GeoJSON region and
//! `--set` overrides, through parsing, validation and what `radloc
//! scenario` computes from a valid scenario.
//!
//! Input: `TOML [\0 GEOJSON [\0 OVERRIDES]]`. The GeoJSON part is written
//! to `region.geojson` beside the scenario (so `region = "region.geojson"`
//! or `[region] geojson = "region.geojson"` reads it); the overrides are
//! one `KEY=VALUE` per line.

#![no_main]

use libfuzzer_sys::fuzz_target;
use radloc_core::Scenario;
use radloc_fuzz::scratch_dir;

fuzz_target!(|data: &[u8]| {
    let mut parts = data.splitn(3, |&b| b == 0);
    let toml = parts.next().unwrap_or_default();
    let geojson = parts.next();
    let overrides: Vec<String> = parts
        .next()
        .map(|o| {
            String::from_utf8_lossy(o)
                .lines()
                .map(str::to_string)
                .collect()
        })
        .unwrap_or_default();
    let Ok(text) = std::str::from_utf8(toml) else {
        return;
    };
    let dir = scratch_dir();
    let region = dir.join("region.geojson");
    match geojson {
        Some(g) => std::fs::write(&region, g).expect("the scratch file is writable"),
        None => {
            let _ = std::fs::remove_file(&region);
        }
    }
    if let Ok(s) = Scenario::from_toml_str(text, "fuzz.toml", Some(dir), &overrides) {
        let cells = s.cells();
        assert!(!cells.is_empty(), "a valid scenario has a free cell");
        for &c in cells.centres() {
            assert!(s.region.is_free(c), "a free cell's centre is free");
        }
        assert!(s.region.free_area() > 0.0);
        let _ = s.region.obstacle_areas();
        for t in &s.sources {
            assert!(s.region.in_boundary(t.position));
        }
    }
});
