//! Figures of one survey (map, snapshots, progress, GIF, report.html) and
//! of a study (error pattern, iteration histogram, report.html): the bridge
//! between the engine's observers and the drawing library.

use crate::outdir::OutDir;
use anyhow::{Context, Result};
use radloc_core::Scenario;
use radloc_core::math::{Point, Real};
use radloc_plot::{
    CellSquare, ErrorSeries, Estimate, FalsePositiveMeasure, FigureImage, FigureOptions,
    GifOptions, GridField, LabelledPoint, MapData, PlannerStudy, ProgressData, Report,
    ReportFigure, SnapshotData, StudyData, draw_error_pattern, draw_iteration_histogram, draw_map,
    draw_progress, draw_snapshot, write_gif,
};
use radloc_sim::study::RunRecord;
use radloc_sim::summary::Summary;
use radloc_sim::survey::{IterationView, SurveyObserver, SurveyRun};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Heatmap resolution: cells along the longer side of the region.
const HEATMAP_CELLS: usize = 120;
/// Particles used for the posterior's mean rate field.
const FIELD_PARTICLES: usize = 1000;
/// Particles whose source hypotheses are drawn as dots.
const DOT_PARTICLES: usize = 500;

/// Which iterations to draw: a list and/or the final one.
#[derive(Debug, Clone, PartialEq)]
pub struct SnapshotSpec {
    pub iterations: Vec<usize>,
    pub final_one: bool,
}

impl SnapshotSpec {
    /// Parses `25,56,final`.
    pub fn parse(s: &str) -> Result<Self> {
        let mut out = SnapshotSpec {
            iterations: Vec::new(),
            final_one: false,
        };
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            if part.eq_ignore_ascii_case("final") || part.eq_ignore_ascii_case("last") {
                out.final_one = true;
            } else {
                let k: usize = part.parse().with_context(|| {
                    format!("--snapshots: {part:?} is neither an iteration number nor `final`")
                })?;
                if k == 0 {
                    anyhow::bail!("--snapshots: iterations are numbered from 1");
                }
                out.iterations.push(k);
            }
        }
        out.iterations.sort_unstable();
        out.iterations.dedup();
        Ok(out)
    }
}

/// Collects snapshot data while a survey runs.
pub struct FigureObserver {
    spec: SnapshotSpec,
    truth: Vec<LabelledPoint>,
    cell_size: Real,
    /// Every how many iterations a GIF frame is taken (None: no GIF).
    gif_every: Option<usize>,
    pub snapshots: Vec<SnapshotData>,
    pub gif_frames: Vec<SnapshotData>,
    pub time_s: f64,
}

impl FigureObserver {
    pub fn new(
        scenario: &Scenario,
        spec: SnapshotSpec,
        gif_every: Option<usize>,
        no_sources: bool,
    ) -> Self {
        let truth = if no_sources {
            Vec::new()
        } else {
            scenario
                .sources
                .iter()
                .map(|s| LabelledPoint::new(s.label.clone(), s.position))
                .collect()
        };
        Self {
            spec,
            truth,
            cell_size: scenario.survey.cell_size,
            gif_every,
            snapshots: Vec::new(),
            gif_frames: Vec::new(),
            time_s: 0.0,
        }
    }

    fn snapshot(&self, view: &IterationView<'_>, heat_cells: usize) -> SnapshotData {
        let engine = view.engine;
        let map = engine.map();
        let filter = engine.filter();
        let region = &map.region;
        let mut snap = SnapshotData::new(region.clone(), view.record.iteration);
        // The posterior's expected true rate (no dead time) over the free region.
        let (min, max) = region.bbox();
        let cell = (max.x - min.x).max(max.y - min.y) / heat_cells as Real;
        let nx = (((max.x - min.x) / cell).ceil() as usize).max(1);
        let ny = (((max.y - min.y) / cell).ceil() as usize).max(1);
        let mut pts = Vec::new();
        let mut idx = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                let p = Point::new(
                    min.x + (i as Real + 0.5) * cell,
                    min.y + (j as Real + 0.5) * cell,
                );
                if region.is_free(p) {
                    pts.push(p);
                    idx.push(j * nx + i);
                }
            }
        }
        let vals = filter.mean_true_rate_field(&pts, FIELD_PARTICLES);
        let mut values = vec![Real::NAN; nx * ny];
        for (k, v) in idx.into_iter().zip(vals) {
            values[k] = v;
        }
        snap.field = Some(GridField {
            origin: min,
            cell,
            nx,
            ny,
            values,
        });
        snap.field_label = "posterior mean count rate (cps, no dead time)".into();
        // Source hypotheses of particles drawn by weight.
        let ps = filter.particles();
        for i in filter.weighted_sample(DOT_PARTICLES) {
            for j in 0..ps.count(i) {
                let s = ps.source(i, j);
                snap.particles.push(Point::new(s.x, s.y));
            }
        }
        snap.trajectory = view.trajectory.iter().map(|p| p.position()).collect();
        snap.pose = view.trajectory.last().copied();
        snap.estimates = estimate_marks(view.record.sources.iter().map(|s| (s.x, s.y, s.valid)));
        snap.true_sources = self.truth.clone();
        snap.subgoal = view.record.subgoal.map(|k| CellSquare {
            centre: map.cells.centres()[k],
            side: self.cell_size,
        });
        snap.subtitle = Some(format!(
            "{} planner, E[r] = {:.2}",
            view.record.mode.as_str(),
            view.record.expected_count
        ));
        snap
    }
}

impl FigureObserver {
    /// A snapshot is drawn at `it`.
    fn snapshot_at(&self, it: usize, last: bool) -> bool {
        self.spec.iterations.binary_search(&it).is_ok() || (self.spec.final_one && last)
    }

    /// A GIF frame is taken at `it`.
    fn frame_at(&self, it: usize, last: bool) -> bool {
        self.gif_every
            .is_some_and(|k| it % k == 1 || k == 1 || last)
    }
}

impl SurveyObserver for FigureObserver {
    fn wants_engine(&self, iteration: usize, last: bool) -> bool {
        self.snapshot_at(iteration, last) || self.frame_at(iteration, last)
    }

    fn on_iteration(&mut self, view: &IterationView<'_>) {
        let t0 = Instant::now();
        let it = view.record.iteration;
        if self.snapshot_at(it, view.last) {
            let s = self.snapshot(view, HEATMAP_CELLS);
            self.snapshots.push(s);
        }
        if self.frame_at(it, view.last) {
            let s = self.snapshot(view, HEATMAP_CELLS / 2);
            self.gif_frames.push(s);
        }
        self.time_s += t0.elapsed().as_secs_f64();
    }
}

/// The detection-limit figure of a finished run: the map of
/// [`radloc_sim::survey::final_detection_map`] on the snapshot view.
pub fn detection_snapshot(
    scenario: &Scenario,
    run: &SurveyRun,
    truth: &[LabelledPoint],
) -> SnapshotData {
    let last = run.last_estimate();
    let (map, found) = radloc_sim::survey::final_detection_map(
        scenario,
        &run.measurements,
        run.refined.as_ref(),
        last.as_ref(),
    );
    let target = scenario.survey.detect_intensity;
    let summary = map.summary(target, &found);
    let (origin, step, nx, ny) = map.grid();
    let mut values = vec![Real::NAN; nx * ny];
    for (&k, l) in map.grid_indices().iter().zip(map.limits()) {
        if l.is_finite() {
            values[k] = l;
        }
    }
    let mut snap = SnapshotData::new(scenario.region.clone(), run.records.len());
    snap.field = Some(GridField {
        origin,
        cell: step,
        nx,
        ny,
        values,
    });
    snap.field_label = format!(
        "detection limit (cps at 1 m, {:.0} %)",
        100.0 * summary.confidence
    );
    snap.trajectory = run.measurements.iter().map(|m| m.position()).collect();
    snap.estimates = match &run.refined {
        Some(r) => estimate_marks(r.sources.iter().map(|s| (s.x, s.y, s.valid))),
        None => estimate_marks(
            run.records
                .last()
                .into_iter()
                .flat_map(|r| r.sources.iter().map(|s| (s.x, s.y, s.valid))),
        ),
    };
    snap.estimate_radius = summary.exclusion_m;
    snap.true_sources = truth.to_vec();
    let cps = |v: Option<Real>| v.map_or("unbounded".to_string(), |v| format!("{v:.0}"));
    snap.subtitle = Some(format!(
        "max {}, p95 {} cps at 1 m; {:.1} % of the area ≤ {:.0}",
        cps(summary.max_cps_at_1m),
        cps(summary.p95_cps_at_1m),
        100.0 * summary.area_fraction_below_target,
        target
    ));
    snap
}

/// Estimate marks from (x, y, valid).
fn estimate_marks(sources: impl Iterator<Item = (Real, Real, bool)>) -> Vec<Estimate> {
    sources
        .map(|(x, y, valid)| Estimate {
            position: Point::new(x, y),
            valid,
        })
        .collect()
}

fn caption_of(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Draws every per-survey figure into `dir`; returns the files written and
/// the time spent drawing (s).
pub fn draw_survey(
    dir: &OutDir,
    scenario: &Scenario,
    run: &SurveyRun,
    summary: &Summary,
    obs: &FigureObserver,
    with_truth: bool,
) -> Result<(Vec<PathBuf>, f64)> {
    let t0 = Instant::now();
    let opts = FigureOptions::default();
    let mut files = Vec::new();
    let mut report_figs = Vec::new();
    // Map.
    let mut map = MapData::new(scenario.region.clone(), scenario.cells());
    map.samples = run.visit_counts.clone();
    map.min_samples = run.min_samples;
    if with_truth {
        map.sources = obs.truth.clone();
    }
    map.start = run.records.first().map(|r| r.pose);
    map.trajectory = run.records.iter().map(|r| r.pose.position()).collect();
    map.title = Some(format!(
        "{}: {} survey, {} samples",
        scenario.name,
        run.planner.as_str(),
        run.records.len()
    ));
    let written = draw_map(&map, &dir.figure("map")?, &opts).context("cannot draw the map")?;
    report_figs.push(("Map: the region, its free cells shaded by samples taken (visited ones framed), the trajectory and the sources".to_string(), written[0].clone()));
    files.extend(written);
    // Snapshots.
    for s in &obs.snapshots {
        let stem = dir.figure(&format!("snapshot-{:03}", s.iteration))?;
        let written = draw_snapshot(s, &stem, &opts)
            .with_context(|| format!("cannot draw {}", stem.display()))?;
        report_figs.push((format!("Iteration {}: posterior mean count rate, particles' source hypotheses, estimates (filled: valid) with their 1.5 m circles", s.iteration), written[0].clone()));
        files.extend(written);
    }
    // The refined estimate on the final snapshot's field.
    if let (Some(r), Some(last)) = (&run.refined, obs.snapshots.last()) {
        let mut snap = last.clone();
        snap.estimates = estimate_marks(r.sources.iter().map(|s| (s.x, s.y, s.valid)));
        snap.subtitle = Some(format!(
            "refined: batch fit of {} readings, {} source(s), background {:.0} ± {:.0} cps",
            r.measurements,
            r.sources.len(),
            r.background,
            r.background_sd
        ));
        let stem = dir.figure("refined")?;
        let written = draw_snapshot(&snap, &stem, &opts)
            .with_context(|| format!("cannot draw {}", stem.display()))?;
        report_figs.push((
            "The refined estimate (a batch fit of every measurement; filled: valid) over the filter's final field and hypotheses".to_string(),
            written[0].clone(),
        ));
        files.extend(written);
    }
    // The detection-limit map of every measurement under the final estimate.
    if !run.measurements.is_empty() {
        let snap = detection_snapshot(scenario, run, &obs.truth);
        let stem = dir.figure("detection-limit")?;
        let written = draw_snapshot(&snap, &stem, &opts)
            .with_context(|| format!("cannot draw {}", stem.display()))?;
        report_figs.push((
            format!(
                "Detection limit: the weakest source (cps at 1 m) the measurements would have revealed at each point with {:.0} % probability, under the final estimate (blank: not free, or no reading sees it)",
                100.0 * scenario.survey.detect_confidence
            ),
            written[0].clone(),
        ));
        files.extend(written);
    }
    // Progress.
    let mut prog = ProgressData {
        iterations: run.records.iter().map(|r| r.iteration).collect(),
        expected_sources: run.records.iter().map(|r| r.expected_count).collect(),
        true_source_count: with_truth.then_some(run.truth_labels.len()),
        errors: Vec::new(),
        error_threshold: Some(radloc_sim::metrics::LOCALIZATION_RADIUS),
        modes: run
            .records
            .iter()
            .map(|r| r.mode.as_str().to_string())
            .collect(),
        title: Some(format!(
            "{} survey: E[r] and localization error",
            run.planner.as_str()
        )),
    };
    if with_truth {
        for (j, label) in run.truth_labels.iter().enumerate() {
            prog.errors.push(ErrorSeries {
                label: label.clone(),
                values: run.scores.iter().map(|s| s.errors[j]).collect(),
            });
        }
    }
    let written = draw_progress(&prog, &dir.figure("progress")?, &opts)
        .context("cannot draw the progress figure")?;
    report_figs.push((
        "Progress: E[r], each source's localization error and the planner mode against iteration"
            .to_string(),
        written[0].clone(),
    ));
    files.extend(written);
    let draw_time = t0.elapsed().as_secs_f64() + obs.time_s;
    // GIF.
    if !obs.gif_frames.is_empty() {
        let p = write_gif(
            &obs.gif_frames,
            &dir.file("survey.gif")?,
            &GifOptions::default(),
        )
        .context("cannot write survey.gif")?;
        files.push(p);
    }
    // Report.
    let mut report = Report::new(format!(
        "radloc: {} survey on {}",
        run.planner.as_str(),
        scenario.name
    ))
    .with_intro(format!(
        "Seed {}. {} iterations{}. E[r] = {:.3} at the end.",
        summary.seed,
        summary.iterations,
        if summary.capped {
            ", capped"
        } else if summary.completed {
            ", every cell visited"
        } else {
            ""
        },
        summary.expected_source_count
    ));
    let mut rows = Vec::new();
    for (k, e) in summary.estimated_sources.iter().enumerate() {
        rows.push(vec![
            format!("estimate #{}", k + 1),
            format!("{:.2}", e.x),
            format!("{:.2}", e.y),
            format!("{:.0}", e.intensity),
            format!("{:.3} / {:.3}", e.var_x, e.var_y),
            if e.valid { "valid" } else { "not valid" }.into(),
        ]);
    }
    if let Some(truth) = &summary.truth {
        for t in truth {
            rows.push(vec![
                format!("true {}", t.label),
                format!("{:.2}", t.x),
                format!("{:.2}", t.y),
                String::new(),
                t.error_m
                    .map(|e| format!("error {e:.2} m"))
                    .unwrap_or_else(|| "not localized at the end".into()),
                t.first_localized_iteration
                    .map(|i| format!("first localized at {i}"))
                    .unwrap_or_else(|| "never localized".into()),
            ]);
        }
    }
    report = report.with_summary(
        [
            "",
            "x (m)",
            "y (m)",
            "intensity (cps at 1 m)",
            "var x / var y (m²)",
            "state",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect(),
        rows,
    );
    for (caption, path) in report_figs {
        let mut f = ReportFigure::from_file(caption, &path)?;
        if f.caption.is_empty() {
            f.caption = caption_of(&path);
        }
        report = report.with_figure(f);
    }
    if let Some(gif) = files
        .iter()
        .find(|p| p.extension().is_some_and(|e| e == "gif"))
    {
        report = report.with_figure(ReportFigure::from_file("Animation of the survey", gif)?);
    }
    report = report.with_parameters(toml::to_string(&scenario.raw).unwrap_or_default());
    files.push(report.write(&dir.file("report.html")?)?);
    Ok((files, draw_time))
}

/// Draws the study figures and report into `dir`.
pub fn draw_study(dir: &Path, records: &[RunRecord], table_md: &str) -> Result<Vec<PathBuf>> {
    let opts = FigureOptions::default();
    let mut planners: Vec<PlannerStudy> = Vec::new();
    let mut series: Vec<_> = records.iter().map(|r| r.job.series).collect();
    series.sort();
    series.dedup();
    for s in series.iter().filter(|s| !s.no_sources) {
        let rs: Vec<&RunRecord> = records.iter().filter(|r| r.job.series == *s).collect();
        let len = rs.iter().map(|r| r.iterations).max().unwrap_or(0);
        let labels: Vec<String> = rs
            .first()
            .map(|r| r.metrics.sources.iter().map(|m| m.label.clone()).collect())
            .unwrap_or_default();
        let mut mean_errors: Vec<ErrorSeries> = labels
            .iter()
            .map(|l| ErrorSeries {
                label: l.clone(),
                values: Vec::with_capacity(len),
            })
            .collect();
        let mut fps = Vec::with_capacity(len);
        for t in 0..len {
            let alive: Vec<&&RunRecord> = rs.iter().filter(|r| r.iterations > t).collect();
            for (j, e) in mean_errors.iter_mut().enumerate() {
                let v: Vec<Real> = alive
                    .iter()
                    .filter_map(|r| r.errors_by_iteration[t][j])
                    .collect();
                e.values
                    .push((!v.is_empty()).then(|| v.iter().sum::<Real>() / v.len() as Real));
            }
            let with_fp = alive
                .iter()
                .filter(|r| r.false_positives_by_iteration[t] > 0)
                .count();
            // A share (0..1): the figure shows it in %.
            fps.push(if alive.is_empty() {
                0.0
            } else {
                with_fp as Real / alive.len() as Real
            });
        }
        planners.push(PlannerStudy {
            planner: s.planner.as_str().into(),
            iterations: (1..=len).collect(),
            mean_errors,
            false_positives: fps,
            total_iterations: rs.iter().map(|r| r.iterations).collect(),
        });
    }
    let data = StudyData {
        planners,
        false_positive_measure: FalsePositiveMeasure::Share,
        title: Some(
            "Localization error pattern (mean over runs localizing the source) and false positives"
                .into(),
        ),
        histogram_title: Some("Total iterations per run".into()),
    };
    let mut files = draw_error_pattern(&data, &dir.join("error-pattern"), &opts)?;
    files.extend(draw_iteration_histogram(
        &data,
        &dir.join("iterations"),
        &opts,
    )?);
    let (header, rows) = markdown_table(table_md);
    let mut report = Report::new("radloc study")
        .with_intro(
            table_md
                .lines()
                .next()
                .unwrap_or("")
                .trim_start_matches("# ")
                .to_string(),
        )
        .with_summary(header, rows);
    for f in files
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
    {
        report = report.with_figure(ReportFigure {
            caption: caption_of(f),
            image: FigureImage::Png(std::fs::read(f)?),
        });
    }
    files.push(report.write(&dir.join("report.html"))?);
    Ok(files)
}

/// The first pipe table of a markdown text: (header, rows).
pub fn markdown_table(md: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let cells = |l: &str| -> Vec<String> {
        l.trim()
            .trim_matches('|')
            .split('|')
            .map(|c| c.trim().to_string())
            .collect()
    };
    let lines: Vec<&str> = md
        .lines()
        .filter(|l| l.trim_start().starts_with('|'))
        .collect();
    if lines.is_empty() {
        return (Vec::new(), Vec::new());
    }
    let header = cells(lines[0]);
    let rows = lines.iter().skip(2).map(|l| cells(l)).collect();
    (header, rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_snapshot_lists() {
        let s = SnapshotSpec::parse("56, 25,final").unwrap();
        assert_eq!(s.iterations, vec![25, 56]);
        assert!(s.final_one);
        assert!(SnapshotSpec::parse("0").is_err());
        assert!(SnapshotSpec::parse("x").is_err());
    }

    #[test]
    fn markdown_tables() {
        let (h, r) = markdown_table("# t\n\n| a | b |\n|---|---|\n| 1 | 2 |\n");
        assert_eq!(h, vec!["a", "b"]);
        assert_eq!(r, vec![vec!["1".to_string(), "2".to_string()]]);
    }
}
