//! Every figure writes a PNG of the requested size that decodes and an SVG
//! that parses; the heatmap's maximum lands where the field's is; the report
//! holds what it was given.

use std::path::{Path, PathBuf};

use radloc_core::geometry::CellGrid;
use radloc_core::{Point, Pose, Region, Scenario};
use radloc_plot::*;

fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("radloc-plot")
        .join(name);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn site() -> Scenario {
    Scenario::reference_site()
}

fn truth(s: &Scenario) -> Vec<LabelledPoint> {
    s.sources
        .iter()
        .map(|t| LabelledPoint::new(t.label.clone(), t.position))
        .collect()
}

/// Checks the files a figure wrote: a PNG of `w × h` that decodes, and an
/// SVG that is well-formed XML with an `<svg>` root of the same size.
fn check_outputs(paths: &[PathBuf], w: u32, h: u32) -> image::RgbImage {
    assert_eq!(paths.len(), 2, "{paths:?}");
    let png = paths
        .iter()
        .find(|p| p.extension().unwrap() == "png")
        .unwrap();
    let svg = paths
        .iter()
        .find(|p| p.extension().unwrap() == "svg")
        .unwrap();
    let img = image::open(png).expect("PNG decodes").to_rgb8();
    assert_eq!(img.dimensions(), (w, h));
    let text = std::fs::read_to_string(svg).expect("SVG is UTF-8");
    assert!(text.starts_with("<svg"), "{}", &text[..40.min(text.len())]);
    let doc = roxmltree::Document::parse(&text).expect("SVG is well-formed XML");
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    assert_eq!(root.attribute("width"), Some(w.to_string().as_str()));
    assert_eq!(root.attribute("height"), Some(h.to_string().as_str()));
    assert!(
        !text.contains("data:png;"),
        "embedded images carry a proper MIME type"
    );
    // Not blank: some dark pixels (text, axes) and some white.
    let dark = img.pixels().filter(|p| p.0.iter().all(|&c| c < 60)).count();
    assert!(dark > 500, "only {dark} dark pixels");
    img
}

fn map_data(s: &Scenario) -> MapData {
    let cells = CellGrid::new(&s.region, s.survey.cell_size);
    let mut m = MapData::new(s.region.clone(), cells);
    for (k, c) in m.samples.iter_mut().enumerate() {
        *c = k % 7;
    }
    m.sources = truth(s);
    m.start = Some(Pose::new(1.0, 3.0, 0.3));
    m.trajectory = (0..100)
        .map(|k| Point::new(1.0 + 0.15 * k as f64, 3.0 + 2.0 * (k as f64 * 0.1).sin()))
        .collect();
    m
}

#[test]
fn map_writes_png_and_svg() {
    let s = site();
    let opts = FigureOptions::default();
    let paths = draw_map(&map_data(&s), &out_dir("map").join("map"), &opts).unwrap();
    check_outputs(&paths, 1000, 800);
}

#[test]
fn map_at_another_size() {
    let s = site();
    let opts = FigureOptions::with_size(640, 900);
    let paths = draw_map(&map_data(&s), &out_dir("map_tall").join("map"), &opts).unwrap();
    check_outputs(&paths, 640, 900);
}

#[test]
fn map_rejects_mismatched_counts() {
    let s = site();
    let mut m = map_data(&s);
    m.samples.pop();
    let e = draw_map(
        &m,
        &out_dir("map_bad").join("map"),
        &FigureOptions::default(),
    );
    assert!(matches!(e, Err(PlotError::Data(_))), "{e:?}");
}

fn peak_field(region: &Region, peak: Point) -> GridField {
    GridField::over_region(region, 200, |p| 500.0 + 2.0e4 / (p.dist2(peak) + 0.25))
}

fn full_snapshot(s: &Scenario, it: usize) -> SnapshotData {
    let mut d = SnapshotData::new(s.region.clone(), it);
    d.subtitle = Some("E[r] = 2.9".into());
    d.field = Some(peak_field(&s.region, Point::new(12.5, 6.5)));
    d.particles = (0..2000)
        .map(|k| {
            let a = k as f64 * 0.61;
            let r = (k % 40) as f64 * 0.05;
            Point::new(12.5 + r * a.cos(), 6.5 + r * a.sin())
        })
        .collect();
    d.trajectory = vec![
        Point::new(2.0, 4.0),
        Point::new(8.0, 5.0),
        Point::new(11.0, 8.0),
    ];
    d.pose = Some(Pose::new(11.0, 8.0, 1.0));
    d.estimates = vec![
        Estimate {
            position: Point::new(12.7, 6.4),
            valid: true,
        },
        Estimate {
            position: Point::new(6.5, 10.0),
            valid: false,
        },
    ];
    d.true_sources = truth(s);
    d.subgoal = Some(CellSquare {
        centre: Point::new(16.5, 10.5),
        side: 3.0,
    });
    d
}

#[test]
fn snapshot_writes_png_and_svg() {
    let s = site();
    let opts = FigureOptions::default();
    let paths = draw_snapshot(&full_snapshot(&s, 120), &out_dir("snap").join("s"), &opts).unwrap();
    check_outputs(&paths, 1000, 800);
}

#[test]
fn heatmap_maximum_is_where_the_field_peaks() {
    let s = site();
    let opts = FigureOptions::default();
    for peak in [
        Point::new(9.0, 4.0),
        Point::new(19.0, 9.5),
        Point::new(5.0, 11.0),
    ] {
        let mut d = SnapshotData::new(s.region.clone(), 1);
        d.field = Some(peak_field(&s.region, peak));
        let paths = draw_snapshot(&d, &out_dir("peak").join("peak"), &opts).unwrap();
        let img = check_outputs(&paths, 1000, 800);
        let frame = map_frame(&s.region, &opts);
        let top = HEATMAP_MAX_COLOUR;
        let mut best = (u32::MAX, 0, 0);
        for (x, y, p) in img.enumerate_pixels() {
            if !frame.contains_pixel(x as i32, y as i32) {
                continue;
            }
            let d2 = (p.0[0] as i32 - top.0 as i32).pow(2)
                + (p.0[1] as i32 - top.1 as i32).pow(2)
                + (p.0[2] as i32 - top.2 as i32).pow(2);
            if (d2 as u32) < best.0 {
                best = (d2 as u32, x as i32, y as i32);
            }
        }
        let at = frame.pixel_centre(best.1, best.2);
        assert!(
            at.dist(peak) < 1.5,
            "brightest pixel at {at:?}, field peak at {peak:?}"
        );
        // The mapping is exact, so in fact it is within a couple of pixels.
        assert!(
            at.dist(peak) < 3.0 * frame.metres_per_pixel + 0.1,
            "{at:?} vs {peak:?}"
        );
    }
}

#[test]
fn snapshot_rejects_bad_fields() {
    let s = site();
    let mut d = SnapshotData::new(s.region.clone(), 1);
    let mut f = peak_field(&s.region, Point::new(9.0, 4.0));
    f.values.pop();
    d.field = Some(f);
    let e = draw_snapshot(
        &d,
        &out_dir("snap_bad").join("s"),
        &FigureOptions::default(),
    );
    assert!(matches!(e, Err(PlotError::Data(_))), "{e:?}");
}

fn progress() -> ProgressData {
    let n = 150;
    let iterations: Vec<usize> = (1..=n).collect();
    ProgressData {
        expected_sources: iterations
            .iter()
            .map(|&i| (i as f64 / 40.0).min(3.2))
            .collect(),
        true_source_count: Some(3),
        errors: (0..3)
            .map(|k| ErrorSeries {
                label: format!("S{}", k + 1),
                values: iterations
                    .iter()
                    .map(|&i| {
                        (i > 20 + 30 * k && i % 37 != 0).then(|| 3.0 / (1.0 + i as f64 / 20.0))
                    })
                    .collect(),
            })
            .collect(),
        error_threshold: Some(1.5),
        modes: iterations
            .iter()
            .map(|&i| {
                if (40..60).contains(&i) {
                    "global"
                } else {
                    "local"
                }
                .to_string()
            })
            .collect(),
        iterations,
        title: None,
    }
}

#[test]
fn progress_writes_png_and_svg() {
    let opts = FigureOptions::default();
    let paths = draw_progress(&progress(), &out_dir("progress").join("p"), &opts).unwrap();
    check_outputs(&paths, 1000, 800);
    // Without a mode band.
    let mut p = progress();
    p.modes.clear();
    let paths = draw_progress(&p, &out_dir("progress").join("p2"), &opts).unwrap();
    check_outputs(&paths, 1000, 800);
    p.expected_sources.pop();
    assert!(matches!(
        draw_progress(&p, &out_dir("progress").join("p3"), &opts),
        Err(PlotError::Data(_))
    ));
}

fn study() -> StudyData {
    let planners = ["proposed", "systematic"]
        .iter()
        .enumerate()
        .map(|(q, name)| {
            let iterations: Vec<usize> = (1..=200).collect();
            PlannerStudy {
                planner: name.to_string(),
                mean_errors: (0..3)
                    .map(|k| ErrorSeries {
                        label: format!("S{}", k + 1),
                        values: iterations
                            .iter()
                            .map(|&i| (i > 10 * (k + 1)).then(|| 2.0 / (1.0 + i as f64 / 30.0)))
                            .collect(),
                    })
                    .collect(),
                false_positives: iterations
                    .iter()
                    .map(|&i| 0.3 * (-(i as f64 - 60.0).powi(2) / 900.0).exp())
                    .collect(),
                total_iterations: (0..40).map(|r| 150 + 50 * q + (r * 7) % 60).collect(),
                iterations,
            }
        })
        .collect();
    StudyData {
        planners,
        ..StudyData::default()
    }
}

#[test]
fn study_figures_write_png_and_svg() {
    let opts = FigureOptions::default();
    let dir = out_dir("study");
    check_outputs(
        &draw_error_pattern(&study(), &dir.join("e"), &opts).unwrap(),
        1000,
        800,
    );
    check_outputs(
        &draw_iteration_histogram(&study(), &dir.join("h"), &opts).unwrap(),
        1000,
        800,
    );
    let mut counts = study();
    counts.false_positive_measure = FalsePositiveMeasure::Count;
    check_outputs(
        &draw_error_pattern(&counts, &dir.join("c"), &opts).unwrap(),
        1000,
        800,
    );
}

#[test]
fn png_or_svg_alone() {
    let opts = FigureOptions {
        svg: false,
        ..FigureOptions::default()
    };
    let paths = draw_progress(&progress(), &out_dir("only").join("p"), &opts).unwrap();
    assert_eq!(paths.len(), 1);
    assert_eq!(paths[0].extension().unwrap(), "png");
}

#[test]
fn gif_has_every_frame_at_its_size() {
    let s = site();
    let frames: Vec<SnapshotData> = (0..3).map(|k| full_snapshot(&s, 10 * k)).collect();
    let opts = GifOptions {
        width: 400,
        height: 320,
        ..GifOptions::default()
    };
    let path = out_dir("gif").join("a.gif");
    write_gif(&frames, &path, &opts).unwrap();
    let mut dec = gif::DecodeOptions::new();
    dec.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = dec.read_info(std::fs::File::open(&path).unwrap()).unwrap();
    assert_eq!((dec.width(), dec.height()), (400, 320));
    let mut n = 0;
    while let Some(f) = dec.read_next_frame().unwrap() {
        assert_eq!((f.width, f.height), (400, 320));
        assert_eq!(f.delay, 25);
        n += 1;
    }
    assert_eq!(n, 3);
    assert!(matches!(
        write_gif(&[], &path, &opts),
        Err(PlotError::Data(_))
    ));
}

#[test]
fn report_contains_what_it_was_given() {
    let dir = out_dir("report");
    let fig = draw_map(
        &map_data(&site()),
        &dir.join("map"),
        &FigureOptions::default(),
    )
    .unwrap();
    let report = Report::new("Survey <7>")
        .with_intro("Synthetic data.")
        .with_summary(
            vec!["source".into(), "error (m)".into()],
            vec![
                vec!["S1".into(), "0.41".into()],
                vec!["S2".into(), "not found".into()],
            ],
        )
        .with_figure_file("The map", &fig[0])
        .unwrap()
        .with_figure_file("The map, as SVG", &fig[1])
        .unwrap()
        .with_parameters("[survey]\ncell_size = 3.0\nmin_samples_per_cell = 3");
    let path = report.write(&dir.join("report.html")).unwrap();
    let html = std::fs::read_to_string(path).unwrap();
    for needle in [
        "<title>Survey &lt;7&gt;</title>",
        "Synthetic data.",
        "<th>error (m)</th>",
        "<td class=\"num\">0.41</td>",
        "<td>not found</td>",
        "The map, as SVG",
        "data:image/png;base64,iVBORw0KGgo",
        "data:image/svg+xml;base64,",
        "cell_size = 3.0",
        "min_samples_per_cell = 3",
    ] {
        assert!(html.contains(needle), "missing {needle:?}");
    }
    assert!(!html.contains("http://") && !html.contains("https://"));
    let missing = ReportFigure::from_file("x", &dir.join("nope.png"));
    assert!(matches!(missing, Err(PlotError::Read { .. })));
}
