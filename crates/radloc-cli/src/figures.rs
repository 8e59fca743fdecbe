//! Figures of one survey (map, snapshots, progress, GIF, report.html) and
//! of a study (error pattern, iteration histogram, report.html): the bridge
//! between the engine's observers and the drawing library.

use crate::outdir::OutDir;
use anyhow::{Context, Result};
use radloc_core::Scenario;
use radloc_core::math::{Point, Real};
use radloc_filter::{DetectionMap, DetectionSummary};
use radloc_plot::{
    CellSquare, ErrorSeries, Estimate, FalsePositiveMeasure, FigureImage, FigureOptions,
    GifOptions, GridField, LabelledPoint, MapData, PlannerStudy, ProgressData, Report,
    ReportFigure, SnapshotData, StudyData, draw_error_pattern, draw_iteration_histogram, draw_map,
    draw_progress, draw_snapshot, write_gif,
};
use radloc_sim::study::RunRecord;
use radloc_sim::summary::Summary;
use radloc_sim::survey::{IterationView, SurveyObserver, SurveyRun, final_detection_map};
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

/// What the heatmap of the snapshots and of the GIF's frames shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum SnapshotLayer {
    /// The posterior mean count rate (cps, no dead time).
    #[default]
    Rate,
    /// The detection limit (cps at 1 m) of the measurements taken so far:
    /// the survey's own map when it keeps one (`survey.stop` = "detection",
    /// or `planner.kind` = "detection" or "sweep"), else the map of the measurements so
    /// far under the estimate of that iteration.
    Detection,
}

/// The detection-limit map as a snapshot's heatmap, with its figures.
struct DetectionLayer {
    field: GridField,
    /// Colour-bar title.
    label: String,
    /// "max …, p95 … cps at 1 m; …% of the area ≤ target".
    figures: String,
    summary: DetectionSummary,
}

/// The limits of `map` on its own grid (NaN where a point is not free or
/// no reading sees it) and its summary at `target` with the sources
/// `found` masked.
fn detection_layer(map: &DetectionMap, target: Real, found: &[Point]) -> DetectionLayer {
    let summary = map.summary(target, found);
    let (origin, step, nx, ny) = map.grid();
    let mut values = vec![Real::NAN; nx * ny];
    for (&k, l) in map.grid_indices().iter().zip(map.limits()) {
        if l.is_finite() {
            values[k] = l;
        }
    }
    let cps = |v: Option<Real>| v.map_or("unbounded".to_string(), |v| format!("{v:.0}"));
    DetectionLayer {
        field: GridField {
            origin,
            cell: step,
            nx,
            ny,
            values,
        },
        label: format!(
            "detection limit (cps at 1 m, {:.0} %)",
            100.0 * summary.confidence
        ),
        figures: format!(
            "max {}, p95 {} cps at 1 m; {:.1} % of the area ≤ {:.0}",
            cps(summary.max_cps_at_1m),
            cps(summary.p95_cps_at_1m),
            100.0 * summary.area_fraction_below_target,
            target
        ),
        summary,
    }
}

/// Collects snapshot data while a survey runs.
pub struct FigureObserver {
    spec: SnapshotSpec,
    layer: SnapshotLayer,
    /// For the detection layer when the engine keeps no map.
    scenario: Scenario,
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
        layer: SnapshotLayer,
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
            layer,
            scenario: scenario.clone(),
            truth,
            cell_size: scenario.survey.cell_size,
            gif_every,
            snapshots: Vec::new(),
            gif_frames: Vec::new(),
            time_s: 0.0,
        }
    }

    /// The detection limit as of `view`'s iteration: the engine's map when
    /// it keeps one, else the measurements so far under the current
    /// estimate ([`final_detection_map`] without a refinement).
    fn detection_now(&self, view: &IterationView<'_>) -> DetectionLayer {
        let target = self.scenario.survey.detect_intensity;
        let estimate = &view.outcome.estimate;
        match view.engine.detection() {
            Some(map) => detection_layer(map, target, &estimate.found_positions()),
            None => {
                let (map, found) =
                    final_detection_map(&self.scenario, view.measurements, None, Some(estimate));
                detection_layer(&map, target, &found)
            }
        }
    }

    fn snapshot(&self, view: &IterationView<'_>, heat_cells: usize) -> SnapshotData {
        let engine = view.engine;
        let map = engine.map();
        let filter = engine.filter();
        let region = &map.region;
        let mut snap = SnapshotData::new(region.clone(), view.record.iteration);
        match self.layer {
            SnapshotLayer::Rate => {
                snap.field = Some(rate_field(filter, region, heat_cells));
                snap.field_label = "posterior mean count rate (cps, no dead time)".into();
                snap.subtitle = Some(format!(
                    "{} planner, E[r] = {:.2}",
                    view.record.mode.as_str(),
                    view.record.expected_count
                ));
            }
            SnapshotLayer::Detection => {
                // The map's figures fill the title's width.
                let d = self.detection_now(view);
                snap.field = Some(d.field);
                snap.field_label = d.label;
                snap.subtitle = Some(d.figures);
            }
        }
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
        snap
    }
}

/// The posterior's expected true rate (no dead time) over the free region,
/// `heat_cells` cells along the longer side.
fn rate_field(
    filter: &radloc_filter::ParticleFilter,
    region: &radloc_core::Region,
    heat_cells: usize,
) -> GridField {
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
    GridField {
        origin: min,
        cell,
        nx,
        ny,
        values,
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
    let d = detection_layer(&map, scenario.survey.detect_intensity, &found);
    let mut snap = SnapshotData::new(scenario.region.clone(), run.records.len());
    snap.field = Some(d.field);
    snap.field_label = d.label;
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
    snap.estimate_radius = d.summary.exclusion_m;
    snap.true_sources = truth.to_vec();
    snap.subtitle = Some(d.figures);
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
    let layer = match obs.layer {
        SnapshotLayer::Rate => "posterior mean count rate".to_string(),
        SnapshotLayer::Detection => format!(
            "detection limit (cps at 1 m, {:.0} %) of the readings so far {} (blank: not free, or no reading sees it)",
            100.0 * scenario.survey.detect_confidence,
            if radloc_sim::engine::uses_detection_map(scenario) {
                "from the survey's own map, each reading under the estimate of its moment"
            } else {
                "under the estimate of that iteration"
            }
        ),
    };
    for s in &obs.snapshots {
        let stem = dir.figure(&format!("snapshot-{:03}", s.iteration))?;
        let written = draw_snapshot(s, &stem, &opts)
            .with_context(|| format!("cannot draw {}", stem.display()))?;
        report_figs.push((format!("Iteration {}: {layer}, particles' source hypotheses, estimates (filled: valid) with their 1.5 m circles", s.iteration), written[0].clone()));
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
        let field = match obs.layer {
            SnapshotLayer::Rate => "the filter's final field and hypotheses",
            SnapshotLayer::Detection => {
                "the final snapshot's detection limit and the filter's hypotheses"
            }
        };
        report_figs.push((
            format!("The refined estimate (a batch fit of every measurement; filled: valid) over {field}"),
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
        let caption = match obs.layer {
            SnapshotLayer::Rate => "Animation of the survey".to_string(),
            SnapshotLayer::Detection => format!("Animation of the survey: {layer}"),
        };
        report = report.with_figure(ReportFigure::from_file(caption, gif)?);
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
    use radloc_filter::DetectionConfig;
    use radloc_sim::survey::{PlannerKind, RunSeed, replay, simulate_systematic};

    /// The first 80 readings of the systematic survey replayed with the
    /// detection layer drawn at iteration 20 and at the end (long enough
    /// for the replay to compute estimates on a second thread).
    fn detection_layer_run(set: &[&str]) -> (Scenario, SurveyRun, FigureObserver) {
        let mut set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        set.push("filter.particles=300".into());
        let s = Scenario::load(None, &set).unwrap();
        let seed = RunSeed { seed: 3, run: 0 };
        let ms = simulate_systematic(&s, seed, false);
        let spec = SnapshotSpec::parse("20,final").unwrap();
        let mut obs = FigureObserver::new(&s, spec, SnapshotLayer::Detection, None, false);
        let run = replay(
            &s,
            &ms[..80],
            seed,
            PlannerKind::Systematic,
            false,
            &mut obs,
        )
        .unwrap();
        let drawn: Vec<usize> = obs.snapshots.iter().map(|x| x.iteration).collect();
        assert_eq!(drawn, vec![20, 80]);
        (s, run, obs)
    }

    fn values(snap: &SnapshotData) -> &[Real] {
        &snap.field.as_ref().expect("a heatmap").values
    }

    /// The values' bits (NaN equals NaN).
    fn bits(v: &[Real]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// The snapshot shows `map` as [`detection_layer`] draws it.
    fn assert_shows(snap: &SnapshotData, map: &DetectionMap, found: &[Point], target: Real) {
        let want = detection_layer(map, target, found);
        assert_eq!(bits(values(snap)), bits(&want.field.values));
        assert_eq!(snap.subtitle.as_deref(), Some(want.figures.as_str()));
        assert_eq!(snap.field_label, "detection limit (cps at 1 m, 95 %)");
    }

    #[test]
    fn without_an_engine_map_the_layer_at_k_is_the_map_of_the_first_k_readings() {
        let (s, run, obs) = detection_layer_run(&[]);
        assert!(!radloc_sim::engine::uses_detection_map(&s));
        for snap in &obs.snapshots {
            let k = snap.iteration;
            let estimate = run.records[k - 1].estimate();
            let (map, found) =
                final_detection_map(&s, &run.measurements[..k], None, Some(&estimate));
            assert_eq!(map.measurements(), k);
            assert_shows(snap, &map, &found, s.survey.detect_intensity);
        }
        // And not the whole run's: the layer moved on between the two.
        assert_ne!(
            bits(values(&obs.snapshots[0])),
            bits(values(&obs.snapshots[1]))
        );
    }

    #[test]
    fn with_an_engine_map_the_layer_at_k_is_that_map_as_it_stood_at_k() {
        // The engine's map takes the filter's own estimate; without the
        // confirmation the records hold that estimate.
        let (s, run, obs) =
            detection_layer_run(&["survey.stop=detection", "filter.confirm_move=0"]);
        assert!(radloc_sim::engine::uses_detection_map(&s));
        let h = s.detector.height;
        for snap in &obs.snapshots {
            // Rebuilt the way the engine builds it: each reading under the
            // estimate after it.
            let k = snap.iteration;
            let mut map = DetectionMap::new(DetectionConfig::from_scenario(&s));
            map.settle_at(s.survey.detect_intensity);
            for (z, r) in run.measurements[..k].iter().zip(&run.records) {
                map.add(z.position(), r.estimate().predicted_rate(z.position(), h));
            }
            let found = run.records[k - 1].estimate().found_positions();
            assert_shows(snap, &map, &found, s.survey.detect_intensity);
        }
        // Readings only add information: no limit at iteration 20 is below
        // the final one at the same point (up to rounding), many are above,
        // and a point unbounded at the end was unbounded before.
        let (early, end) = (values(&obs.snapshots[0]), values(&obs.snapshots[1]));
        let mut higher = 0;
        for (a, b) in early.iter().zip(end) {
            if b.is_nan() {
                assert!(a.is_nan(), "{a} at 20, unbounded at 80");
            } else if a.is_nan() || *a > *b {
                higher += 1;
            } else {
                assert!(*a >= *b * (1.0 - 1e-12), "{a} at 20 < {b} at 80");
            }
        }
        assert!(higher > early.len() / 10, "{higher} of {}", early.len());
    }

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
