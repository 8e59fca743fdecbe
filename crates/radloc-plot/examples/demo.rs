//! Draws every figure of radloc-plot on the reference site's geometry with
//! synthetic data (no filter is run), and times the per-survey figures.
//!
//! ```text
//! cargo run --release -p radloc-plot --example demo -- OUTDIR
//! ```

use std::path::PathBuf;
use std::time::Instant;

use radloc_core::geometry::CellGrid;
use radloc_core::physics::{Source, expected_rate};
use radloc_core::{Point, Pose, Real, Region, Scenario};
use radloc_plot::*;

/// A small deterministic generator (xorshift64*), enough for fake data.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// A wandering path through free space, one point per second at ~0.5 m/s.
fn trajectory(region: &Region, start: Pose, n: usize, rng: &mut Rng) -> Vec<Pose> {
    let mut out = vec![start];
    let mut p = start;
    for _ in 1..n {
        let mut turned = 0;
        loop {
            let h = p.heading + rng.normal() * 0.25 + if turned > 0 { 0.7 } else { 0.0 };
            let q = Point::new(p.x + 0.5 * h.cos(), p.y + 0.5 * h.sin());
            if region.segment_is_free(p.position(), q) && region.dist_to_boundary(q) > 0.4 {
                p = Pose::new(q.x, q.y, h);
                break;
            }
            turned += 1;
            p.heading += 0.7;
            if turned > 40 {
                break;
            }
        }
        out.push(p);
    }
    out
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out: PathBuf = std::env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("target/radloc-plot-demo"));
    std::fs::create_dir_all(&out)?;
    let site = Scenario::reference_site();
    let region = site.region.clone();
    let cells = CellGrid::new(&region, site.survey.cell_size);
    let sources: Vec<Source> = site.sources.iter().map(|s| s.source()).collect();
    let truth: Vec<LabelledPoint> = site
        .sources
        .iter()
        .map(|s| LabelledPoint::new(s.label.clone(), s.position))
        .collect();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let b0 = region.boundary()[0];
    let c = region.centroid();
    let start = Pose::new(b0.x + 0.8, b0.y + 0.6, (c.y - b0.y).atan2(c.x - b0.x));
    let n_iter = 240;
    let poses = trajectory(&region, start, n_iter, &mut rng);
    let path: Vec<Point> = poses.iter().map(|p| p.position()).collect();
    let opts = FigureOptions::default();
    let t0 = Instant::now();
    let mut written = Vec::new();

    // Map.
    let mut map = MapData::new(region.clone(), cells.clone());
    for p in &path {
        if let Some(k) = cells.free_cell_of(*p) {
            map.samples[k] += 1;
        }
    }
    map.min_samples = site.survey.min_samples_per_cell;
    map.sources = truth.clone();
    map.start = Some(start);
    map.trajectory = path.clone();
    written.extend(draw_map(&map, &out.join("map"), &opts)?);

    // Snapshots: a 200×200 heatmap of the expected rate and 2000 particles.
    let field = GridField::over_region(&region, 200, |p| {
        expected_rate(p, site.background.rate, &sources, site.detector.height)
    });
    let mut frames = Vec::new();
    for (k, &it) in [10usize, 60, 140, 239].iter().enumerate() {
        let snap = snapshot(&region, &field, &truth, &poses[..=it], it, k, &mut rng);
        written.extend(draw_snapshot(
            &snap,
            &out.join(format!("snapshot_{it:04}")),
            &opts,
        )?);
        frames.push(snap);
    }
    // Progress.
    let progress = progress_data(n_iter, &truth, &mut rng);
    written.extend(draw_progress(&progress, &out.join("progress"), &opts)?);
    let survey_time = t0.elapsed();

    // Study figures.
    let t1 = Instant::now();
    let study = study_data(&truth, &mut rng);
    written.extend(draw_error_pattern(
        &study,
        &out.join("error_pattern"),
        &opts,
    )?);
    written.extend(draw_iteration_histogram(
        &study,
        &out.join("iterations"),
        &opts,
    )?);
    let study_time = t1.elapsed();

    // GIF: every 8th iteration.
    let t2 = Instant::now();
    let gif_frames: Vec<SnapshotData> = (8..n_iter)
        .step_by(8)
        .map(|it| {
            let stage = (it * 4 / n_iter).min(3);
            let mut s = snapshot(&region, &field, &truth, &poses[..=it], it, stage, &mut rng);
            s.particles.truncate(1000);
            s
        })
        .collect();
    let gif_opts = GifOptions::default();
    let gif = write_gif(&gif_frames, &out.join("survey.gif"), &gif_opts)?;
    // One frame as PNG at the GIF's size, to compare with the GIF.
    let mut small = gif_opts.figure_options();
    small.png = true;
    written.extend(draw_snapshot(
        &gif_frames[20],
        &out.join("gif_frame_20"),
        &small,
    )?);
    written.push(gif.clone());
    let gif_time = t2.elapsed();

    // Report.
    let t3 = Instant::now();
    let report = Report::new("radloc survey report (synthetic demo data)")
        .with_intro(
            "Reference site, three sources. All numbers below are synthetic: this page \
             only demonstrates the figures.",
        )
        .with_summary(
            vec![
                "source".into(),
                "nuclide".into(),
                "localized at".into(),
                "final error (m)".into(),
            ],
            vec![
                vec!["S1".into(), "Cs-137".into(), "31".into(), "0.32".into()],
                vec!["S2".into(), "Co-60".into(), "92".into(), "0.41".into()],
                vec!["S3".into(), "Co-60".into(), "151".into(), "0.77".into()],
            ],
        )
        .with_figure_file(
            "Survey map: samples per cell, trajectory and true sources.",
            &out.join("map.png"),
        )?
        .with_figure_file("Snapshot at iteration 239.", &out.join("snapshot_0239.svg"))?
        .with_figure_file("Progress of the survey.", &out.join("progress.png"))?
        .with_figure_file(
            "Error pattern over the study's runs.",
            &out.join("error_pattern.png"),
        )?
        .with_figure_file("Total iterations per planner.", &out.join("iterations.png"))?
        .with_figure_file("The survey, every 8th iteration.", &gif)?
        .with_parameters(radloc_core::scenario::REFERENCE_SITE_TOML);
    written.push(report.write(&out.join("report.html"))?);
    let report_time = t3.elapsed();

    println!(
        "per-survey figures (map, 4 snapshots with a 200×200 heatmap and 2000 particles, progress; PNG + SVG): {:.3} s",
        survey_time.as_secs_f64()
    );
    println!(
        "study figures (error pattern, histogram): {:.3} s",
        study_time.as_secs_f64()
    );
    println!(
        "GIF ({} frames): {:.3} s",
        gif_frames.len(),
        gif_time.as_secs_f64()
    );
    println!("report: {:.3} s", report_time.as_secs_f64());
    for p in &written {
        println!("{}", p.display());
    }
    let _ = frames;
    Ok(())
}

fn progress_data(n: usize, truth: &[LabelledPoint], rng: &mut Rng) -> ProgressData {
    let iterations: Vec<usize> = (1..=n).collect();
    let found_at = [31usize, 92, 151];
    let expected_sources = iterations
        .iter()
        .map(|&i| {
            let base = found_at
                .iter()
                .filter(|&&a| i >= a.saturating_sub(10))
                .count() as f64;
            (0.6 + base + 0.15 * rng.normal()).max(0.0)
        })
        .collect();
    let errors = truth
        .iter()
        .zip(found_at)
        .map(|(s, a)| ErrorSeries {
            label: s.label.clone(),
            values: iterations
                .iter()
                .map(|&i| {
                    if i < a || (i > a + 40 && i < a + 46) {
                        None
                    } else {
                        let t = (i - a) as f64;
                        Some((0.3 + 2.4 * (-t / 25.0).exp() + 0.08 * rng.normal()).max(0.02))
                    }
                })
                .collect(),
        })
        .collect();
    let modes = iterations
        .iter()
        .map(|&i| match i {
            1..=12 => "systematic",
            60..=75 | 120..=128 | 200..=215 => "global",
            _ => "local",
        })
        .map(String::from)
        .collect();
    ProgressData {
        iterations,
        expected_sources,
        true_source_count: Some(truth.len()),
        errors,
        error_threshold: Some(1.5),
        modes,
        title: Some("Survey progress (synthetic)".into()),
    }
}

fn study_data(truth: &[LabelledPoint], rng: &mut Rng) -> StudyData {
    let planners = [
        ("proposed", 1.0, 260.0),
        ("systematic", 1.8, 420.0),
        ("greedy", 1.3, 330.0),
    ];
    let n = 400;
    StudyData {
        planners: planners
            .iter()
            .map(|&(name, slow, mean_total)| {
                let iterations: Vec<usize> = (1..=n).collect();
                let mean_errors = truth
                    .iter()
                    .enumerate()
                    .map(|(k, s)| {
                        let start = ((25 + 50 * k) as f64 * slow) as usize;
                        ErrorSeries {
                            label: s.label.clone(),
                            values: iterations
                                .iter()
                                .map(|&i| {
                                    (i >= start).then(|| {
                                        let t = (i - start) as f64;
                                        0.35 + 2.0 * (-t / (40.0 * slow)).exp()
                                            + 0.04 * rng.normal()
                                    })
                                })
                                .collect(),
                        }
                    })
                    .collect();
                let false_positives = iterations
                    .iter()
                    .map(|&i| {
                        let t = i as f64;
                        (0.35 * (-((t - 90.0 * slow) / (60.0 * slow)).powi(2)).exp()
                            + 0.03
                            + 0.01 * rng.normal())
                        .clamp(0.0, 1.0)
                    })
                    .collect();
                let total_iterations = (0..60)
                    .map(|_| (mean_total + 45.0 * slow * rng.normal()).max(60.0) as usize)
                    .collect();
                PlannerStudy {
                    planner: name.into(),
                    iterations,
                    mean_errors,
                    false_positives,
                    total_iterations,
                }
            })
            .collect(),
        false_positive_measure: FalsePositiveMeasure::Share,
        title: Some("Error pattern (synthetic, 60 runs per planner)".into()),
        histogram_title: Some("Total iterations per survey (synthetic)".into()),
    }
}

/// A snapshot with particles converging on the sources as `stage` grows.
fn snapshot(
    region: &Region,
    field: &GridField,
    truth: &[LabelledPoint],
    poses: &[Pose],
    iteration: usize,
    stage: usize,
    rng: &mut Rng,
) -> SnapshotData {
    let spread = [3.0, 1.5, 0.7, 0.35][stage.min(3)];
    let found = [1usize, 2, 3, 3][stage.min(3)];
    let mut particles = Vec::with_capacity(2000);
    while particles.len() < 2000 {
        let p = if rng.uniform() < 0.15 {
            let (min, max) = region.bbox();
            Point::new(
                min.x + rng.uniform() * (max.x - min.x),
                min.y + rng.uniform() * (max.y - min.y),
            )
        } else {
            let s = &truth[(rng.next_u64() % found as u64) as usize];
            Point::new(
                s.position.x + 0.3 + rng.normal() * spread,
                s.position.y - 0.2 + rng.normal() * spread,
            )
        };
        if region.is_free(p) {
            particles.push(p);
        }
    }
    let estimates = truth[..found]
        .iter()
        .enumerate()
        .map(|(k, s)| Estimate {
            position: Point::new(s.position.x + 0.3 * spread, s.position.y - 0.2 * spread),
            valid: stage >= 2 || k == 0,
        })
        .collect();
    let pose = *poses.last().expect("a pose");
    let mut snap = SnapshotData::new(region.clone(), iteration);
    snap.subtitle = Some(format!(
        "E[r] = {:.1}",
        found as Real + 0.2 / (stage + 1) as Real
    ));
    snap.field = Some(field.clone());
    snap.particles = particles;
    snap.trajectory = poses.iter().map(|p| p.position()).collect();
    snap.pose = Some(pose);
    snap.estimates = estimates;
    snap.true_sources = truth.to_vec();
    snap.subgoal = Some(CellSquare {
        centre: Point::new(16.5, 10.5),
        side: 3.0,
    });
    snap
}
