//! The figures of a survey as a user gets them: every file is written and
//! decodes at the configured size, the final snapshot's heatmap peaks at
//! the strongest source, and the report names every estimated source.

use radloc_core::{Point, Scenario};
use radloc_plot::{FigureOptions, HEATMAP_MAX_COLOUR, map_frame};
use std::path::PathBuf;
use std::process::Command;

fn survey(dir: &PathBuf, extra: &[&str]) -> serde_json::Value {
    let _ = std::fs::remove_dir_all(dir);
    let mut args = vec!["survey", "--seed", "6", "--out", dir.to_str().unwrap()];
    // Snapshots and --no-figures contradict each other.
    if !extra.contains(&"--no-figures") {
        args.extend_from_slice(&["--snapshots", "25,final"]);
    }
    args.extend_from_slice(extra);
    let out = Command::new(env!("CARGO_BIN_EXE_radloc"))
        .args(&args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn survey_figures_decode_peak_at_s1_and_are_reported() {
    let dir = std::env::temp_dir().join(format!("radloc-figures-{}", std::process::id()));
    let summary = survey(&dir, &[]);
    let iterations = summary["iterations"].as_u64().unwrap();
    let final_stem = format!("snapshot-{iterations:03}");
    let opts = FigureOptions::default();
    for stem in ["map", "progress", "snapshot-025", final_stem.as_str()] {
        let png = dir.join(format!("{stem}.png"));
        let img = image::open(&png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
        assert_eq!(
            (img.width(), img.height()),
            (opts.width, opts.height),
            "{stem}"
        );
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        roxmltree::Document::parse(&svg).unwrap_or_else(|e| panic!("{stem}.svg: {e}"));
    }

    // The heatmap pixel closest to the colour map's top lies within 1.5 m of S1.
    let site = Scenario::reference_site();
    let frame = map_frame(&site.region, &opts);
    let img = image::open(dir.join(format!("{final_stem}.png")))
        .unwrap()
        .to_rgb8();
    let top = [
        HEATMAP_MAX_COLOUR.0,
        HEATMAP_MAX_COLOUR.1,
        HEATMAP_MAX_COLOUR.2,
    ];
    let mut best = (u32::MAX, Point::new(0.0, 0.0));
    for (x, y, px) in img.enumerate_pixels() {
        if !frame.contains_pixel(x as i32, y as i32) {
            continue;
        }
        let d: u32 = (0..3)
            .map(|k| (px.0[k] as i32 - top[k] as i32).pow(2) as u32)
            .sum();
        if d < best.0 {
            best = (d, frame.pixel_centre(x as i32, y as i32));
        }
    }
    let s1 = site.sources[0].position;
    assert!(
        best.1.dist(s1) <= 1.5,
        "brightest pixel at {:?}, {} m from S1",
        best.1,
        best.1.dist(s1)
    );

    // The report names every estimated source and every true one.
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let n = summary["estimated_sources"].as_array().unwrap().len();
    assert!(n > 0);
    for k in 1..=n {
        assert!(
            html.contains(&format!("estimate #{k}")),
            "estimate #{k} missing"
        );
    }
    for label in ["S1", "S2", "S3"] {
        assert!(html.contains(&format!("true {label}")), "{label} missing");
    }
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "self-contained"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn no_figures_without_out_or_with_no_figures() {
    let dir = std::env::temp_dir().join(format!("radloc-nofigures-{}", std::process::id()));
    survey(&dir, &["--no-figures", "--set", "filter.particles=1000"]);
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    // And the list of what was written (for a later run into the same dir).
    assert_eq!(
        names,
        vec![".radloc-outputs.json", "measurements.csv", "summary.json"]
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The pixel of `png`'s map frame closest to the colour map's top.
fn top_colour_pixel(png: &std::path::Path, frame: &radloc_plot::MapFrame) -> Point {
    let img = image::open(png).unwrap().to_rgb8();
    let top = [
        HEATMAP_MAX_COLOUR.0,
        HEATMAP_MAX_COLOUR.1,
        HEATMAP_MAX_COLOUR.2,
    ];
    let mut best = (u32::MAX, Point::new(0.0, 0.0));
    for (x, y, px) in img.enumerate_pixels() {
        if !frame.contains_pixel(x as i32, y as i32) {
            continue;
        }
        let d: u32 = (0..3)
            .map(|k| (px.0[k] as i32 - top[k] as i32).pow(2) as u32)
            .sum();
        if d < best.0 {
            best = (d, frame.pixel_centre(x as i32, y as i32));
        }
    }
    best.1
}

#[test]
fn the_detection_layer_draws_the_limit_of_the_readings_so_far() {
    let dir = std::env::temp_dir().join(format!("radloc-layer-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_radloc"))
        .args(["survey", "--seed", "6", "--out", dir.to_str().unwrap()])
        .args(["--snapshots", "30,final", "--snapshot-layer", "detection"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let iterations = summary["iterations"].as_u64().unwrap() as usize;
    assert!(iterations > 30);
    let opts = FigureOptions::default();
    let site = Scenario::reference_site();
    let frame = map_frame(&site.region, &opts);
    let measured: Vec<Point> = std::fs::read_to_string(dir.join("measurements.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
            Point::new(f[1], f[2])
        })
        .collect();
    assert_eq!(measured.len(), iterations);
    for k in [30, iterations] {
        let stem = format!("snapshot-{k:03}");
        let png = dir.join(format!("{stem}.png"));
        let img = image::open(&png)
            .unwrap_or_else(|e| panic!("{}: {e}", png.display()))
            .to_rgb8();
        assert_eq!((img.width(), img.height()), (opts.width, opts.height));
        // A heatmap, not a flat fill: many colours inside the map frame.
        let mut colours = std::collections::HashSet::new();
        for (x, y, px) in img.enumerate_pixels() {
            if frame.contains_pixel(x as i32, y as i32) {
                colours.insert(px.0);
            }
        }
        assert!(colours.len() > 200, "{stem}: {} colours", colours.len());
        // The colour bar says what is shown.
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        roxmltree::Document::parse(&svg).unwrap_or_else(|e| panic!("{stem}.svg: {e}"));
        assert!(svg.contains("detection limit (cps at 1 m, 95 %)"), "{stem}");
        assert!(!svg.contains("posterior mean count rate"), "{stem}");
        // The highest limit lies away from the readings taken so far: it
        // is the limit of those readings, not of the whole survey's.
        let worst = top_colour_pixel(&png, &frame);
        let nearest = measured[..k]
            .iter()
            .map(|p| p.dist(worst))
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest >= 1.5,
            "{stem}: the highest limit at {worst:?}, {nearest:.2} m from a reading"
        );
    }
    // At iteration 30 the robot has seen a small part of the site: the
    // highest limit is far from every reading so far, where the whole
    // survey's readings later pass.
    let worst30 = top_colour_pixel(&dir.join("snapshot-030.png"), &frame);
    let later = measured
        .iter()
        .map(|p| p.dist(worst30))
        .fold(f64::INFINITY, f64::min);
    let first30 = measured[..30]
        .iter()
        .map(|p| p.dist(worst30))
        .fold(f64::INFINITY, f64::min);
    assert!(first30 > 5.0 && later < first30, "{first30} {later}");
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(
        html.contains("Iteration 30: detection limit (cps at 1 m, 95 %) of the readings so far")
    );
    assert!(!html.contains("posterior mean count rate"));
    std::fs::remove_dir_all(&dir).ok();
}
