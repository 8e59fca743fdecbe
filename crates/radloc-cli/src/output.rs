//! Human and machine output of one survey, and the files of `--out`.

use crate::figures::{FigureObserver, SnapshotLayer, SnapshotSpec};
use crate::outdir::OutDir;
use anyhow::{Context, Result, bail};
use radloc_core::Real;
use radloc_core::Scenario;
use radloc_core::measurement::Measurement;
use radloc_core::num::Compact as C;
use radloc_sim::csv_io::write_measurements;
use radloc_sim::summary::{InputSummary, Summary};
use radloc_sim::survey::SurveyRun;

pub fn summary_of(run: &SurveyRun, scenario: &Scenario) -> Summary {
    let pos: Vec<(f64, f64)> = scenario
        .sources
        .iter()
        .map(|s| (s.position.x, s.position.y))
        .collect();
    let mut s = Summary::of(run, &scenario.name, &pos);
    if s.detection_limit.is_none() {
        // The simulation makes the map only when the survey used one.
        let last = run.last_estimate();
        s.detection_limit = radloc_sim::survey::final_detection(
            scenario,
            &run.measurements,
            run.refined.as_ref(),
            last.as_ref(),
        );
    }
    s
}

/// Writes summary.json (and measurements.csv when `with_measurements`).
pub fn write_files(
    dir: &OutDir,
    s: &Summary,
    run: &SurveyRun,
    with_measurements: bool,
) -> Result<()> {
    write_summary(dir, s)?;
    if with_measurements {
        write_measurements_csv(dir, &run.measurements)?;
    }
    Ok(())
}

/// Writes summary.json.
pub fn write_summary(dir: &OutDir, s: &Summary) -> Result<()> {
    dir.write(
        "summary.json",
        (serde_json::to_string_pretty(s)? + "\n").as_bytes(),
    )?;
    Ok(())
}

/// Writes measurements.csv.
pub fn write_measurements_csv(dir: &OutDir, ms: &[Measurement]) -> Result<()> {
    let p = dir.file("measurements.csv")?;
    write_measurements(&p, ms).with_context(|| format!("cannot write {}", p.display()))
}

fn fmt_opt<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map(|x| x.to_string()).unwrap_or_else(|| "-".into())
}

/// What became of the measurements given: "10000 measurements (csv): 3523
/// used, 6477 outside the free region".
fn input_line(i: &InputSummary) -> String {
    let mut parts = vec![format!("{} used", i.used)];
    for (n, what) in [
        (i.repeated, "repeated"),
        (i.skipped_outside_region, "outside the free region"),
        (i.skipped_impossible_rate, "with an impossible rate"),
        (i.skipped_bad_time, "refused for their time"),
        (i.skipped_other, "refused by the filter"),
    ] {
        if n > 0 {
            parts.push(format!("{n} {what}"));
        }
    }
    format!(
        "{} measurements ({}): {}",
        i.rows,
        i.format,
        parts.join(", ")
    )
}

/// The detection-limit line of the terminal summary.
pub fn detection_line(d: &radloc_filter::DetectionSummary) -> String {
    let cps = |v: Option<Real>| match v {
        Some(v) => format!("{:.0}", C(v)),
        None => "unbounded".into(),
    };
    format!(
        "detection  limit at {:.0} %: max {} cps at 1 m{}, p95 {}, median {}; {:.1} % of the free area at or below {:.0}{}",
        100.0 * d.confidence,
        cps(d.max_cps_at_1m),
        d.max_at
            .map(|p| format!(" at ({:.1}, {:.1}) m", p[0], p[1]))
            .unwrap_or_default(),
        cps(d.p95_cps_at_1m),
        cps(d.median_cps_at_1m),
        100.0 * d.area_fraction_below_target,
        d.target_cps_at_1m,
        if d.masked_area_m2 > 0.0 {
            format!(
                " ({:.1} m² within {:.1} m of found sources masked)",
                d.masked_area_m2, d.exclusion_m
            )
        } else {
            String::new()
        }
    )
}

/// The terminal summary.
pub fn print_summary(s: &Summary) -> Result<()> {
    let state = if s.capped {
        if s.stopped_by.is_none() && s.planner == "active" {
            "capped (its stop rule never held)"
        } else {
            "capped (not every cell visited)"
        }
    } else if s.stopped_by.as_deref() == Some("detection") {
        "completed (detection limit at the target everywhere, every source found looked at)"
    } else if s.completed {
        "completed (every cell visited)"
    } else if s.input.as_ref().is_some_and(|i| i.used < i.rows) {
        "not every cell visited"
    } else {
        "all measurements used"
    };
    outln!(
        "{} survey on {}, seed {}: {} iterations, {}",
        s.planner,
        s.scenario,
        s.seed,
        s.iterations,
        state
    );
    if let Some(v) = s.start_vertex {
        outln!("start      boundary vertex {v}");
    }
    if let Some(i) = &s.input {
        outln!("input      {}", input_line(i));
    }
    let modes: Vec<String> = s
        .modes
        .iter()
        .map(|m| format!("{} {}", m.mode, m.iterations))
        .collect();
    outln!("modes      {}", modes.join(", "));
    outln!("cells      {}/{} visited", s.visited_cells, s.free_cells);
    outln!(
        "estimate   E[r] = {:.3}, background {:.0} cps, {} source(s){}",
        C(s.expected_source_count),
        C(s.estimated_background),
        s.estimated_sources.len(),
        if s.refined.is_some() {
            " (refined; E[r] is the filter's)"
        } else {
            ""
        }
    );
    if let Some(r) = &s.refined {
        outln!(
            "refined    batch fit of {} readings: background {:.0} ± {:.0} cps, log-likelihood {:.1}, white noise {:.0} cps, a source must gain {:.1} nats",
            r.measurements,
            r.background,
            r.background_sd,
            r.log_likelihood,
            r.white_noise_sd,
            r.threshold
        );
        for (k, e) in r.sources.iter().enumerate() {
            outln!(
                "  #{:<2} ({:6.2} ± {:.2}, {:6.2} ± {:.2}) m  {:>8.0} ± {:.0} cps at 1 m  gain {:.0} nats  {}",
                k + 1,
                e.x,
                e.sd_x,
                e.y,
                e.sd_y,
                e.intensity,
                e.sd_intensity,
                e.gain,
                if e.valid { "valid" } else { "not valid" }
            );
        }
    }
    if let Some(d) = &s.detection_limit {
        outln!("{}", detection_line(d));
    }
    if let Some(f) = &s.filter_estimate {
        outln!(
            "filter     the particle filter's own final estimate: E[r] = {:.3}, background {:.0} cps",
            f.expected_source_count,
            f.background
        );
    }
    let filter_sources = if s.refined.is_some() {
        &[][..]
    } else {
        &s.estimated_sources[..]
    };
    for (k, e) in filter_sources.iter().enumerate() {
        outln!(
            "  #{:<2} ({:6.2}, {:6.2}) m  {:>8.0} cps at 1 m  var ({:.3}, {:.3}) m²  {}",
            k + 1,
            C(e.x),
            C(e.y),
            C(e.intensity),
            C(e.var_x),
            C(e.var_y),
            if e.valid { "valid" } else { "not valid" }
        );
    }
    if let Some(truth) = &s.truth {
        outln!("truth      localized at the end / error / first localizing iteration / share");
        for t in truth {
            outln!(
                "  {:<4} ({:6.2}, {:6.2}) m  {:<3}  {:>7}  {:>5}  {:>5.1} %{}",
                t.label,
                C(t.x),
                C(t.y),
                if t.localized { "yes" } else { "no" },
                t.error_m
                    .map(|e| format!("{:.2} m", C(e)))
                    .unwrap_or_else(|| "-".into()),
                fmt_opt(t.first_localized_iteration),
                100.0 * t.localized_fraction,
                if !t.localized && t.ever_localized {
                    "  (localized earlier, lost)"
                } else {
                    ""
                }
            );
        }
        outln!(
            "           false positives at the end {}, duplicates {}, false positive rate {:.1} %",
            s.false_positives,
            s.duplicates,
            100.0 * s.false_positive_rate
        );
    } else {
        outln!(
            "           false positives at the end: {}",
            s.false_positives
        );
    }
    if s.safety_violations > 0 {
        outln!(
            "WARNING    {} steps left the free region",
            s.safety_violations
        );
    }
    Ok(())
}

/// Snapshots drawn unless `--snapshots` says otherwise.
const DEFAULT_SNAPSHOTS: &str = "25,56,100,200,final";
/// Iterations between GIF frames unless `--animate-every` says otherwise.
const DEFAULT_ANIMATE_EVERY: usize = 5;

/// Figure options of `survey` and `localize`. Figures are files: each of
/// these needs `--out` (an error without it, not silently nothing).
#[derive(clap::Args, Debug, Clone)]
pub struct FigureArgs {
    /// Iterations to draw as snapshots (needs --out), e.g. `25,56,final`
    /// [default: 25,56,100,200,final].
    #[arg(long, value_name = "LIST")]
    pub snapshots: Option<String>,
    /// What the snapshots' and the GIF's heatmap shows (needs --out):
    /// `rate`, the posterior mean count rate, or `detection`, the detection
    /// limit (cps at 1 m) of the measurements so far [default: rate].
    #[arg(long, value_enum, value_name = "LAYER")]
    pub snapshot_layer: Option<SnapshotLayer>,
    /// Also write survey.gif, the snapshot view every few iterations (needs --out).
    #[arg(long)]
    pub animate: bool,
    /// Iterations between GIF frames (with --animate) [default: 5].
    #[arg(long, value_name = "N")]
    pub animate_every: Option<usize>,
    /// Write no figures (summary.json and measurements.csv only).
    #[arg(long)]
    pub no_figures: bool,
}

impl FigureArgs {
    /// The options agree with each other and with `--out` (`has_out`).
    pub fn check(&self, has_out: bool) -> Result<()> {
        SnapshotSpec::parse(self.snapshots.as_deref().unwrap_or(DEFAULT_SNAPSHOTS))?;
        if self.animate_every.is_some() && !self.animate {
            bail!("--animate-every sets the GIF's frames: it needs --animate");
        }
        if self.animate_every == Some(0) {
            bail!("--animate-every must be at least 1");
        }
        for (given, flag) in [
            (self.animate, "--animate"),
            (self.snapshots.is_some(), "--snapshots"),
            (self.snapshot_layer.is_some(), "--snapshot-layer"),
        ] {
            if given && !has_out {
                bail!("{flag} draws figures, which are written only with --out DIR");
            }
            if given && self.no_figures {
                bail!("{flag} draws figures, and --no-figures asks for none");
            }
        }
        Ok(())
    }

    /// The figure observer, when figures are to be drawn.
    pub fn observer(
        &self,
        scenario: &Scenario,
        has_out: bool,
        no_sources: bool,
    ) -> Result<Option<FigureObserver>> {
        self.check(has_out)?;
        let spec = SnapshotSpec::parse(self.snapshots.as_deref().unwrap_or(DEFAULT_SNAPSHOTS))?;
        let every = self.animate_every.unwrap_or(DEFAULT_ANIMATE_EVERY);
        Ok((has_out && !self.no_figures).then(|| {
            FigureObserver::new(
                scenario,
                spec,
                self.snapshot_layer.unwrap_or_default(),
                self.animate.then_some(every),
                no_sources,
            )
        }))
    }
}
