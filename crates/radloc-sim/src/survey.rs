//! Whole surveys: the active survey in the simulator, the systematic survey
//! (simulated once, then fed to the filter in original or reversed order)
//! and the replay of recorded measurements. All run the [`Engine`].

use crate::engine::{Engine, Outcome, StepApart};
use crate::metrics::{
    FilterEndMetrics, IterationScore, LOCALIZATION_RADIUS, RunMetrics, ScoreFold, run_metrics,
    score_iteration,
};
use crate::site::SimulatedSite;
use radloc_core::math::{Point, Pose, Real};
use radloc_core::measurement::Measurement;
use radloc_core::physics::Source;
use radloc_core::rng::{RadRng, Stream, stream_rng};
use radloc_core::scenario::FilterMethod;
use radloc_core::scenario::{Scenario, StartSpec};
use radloc_filter::{
    DetectionConfig, DetectionMap, DetectionSummary, Estimate, EstimatedSource, FilterError,
    RefineConfig, Refined, refine,
};
use radloc_planner::kinematics::{arc, arc_points};
use radloc_planner::systematic::systematic_samples;
use radloc_planner::{Command, Mode, Planner, Visits};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::time::Instant;

/// Which survey to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlannerKind {
    Active,
    Systematic,
    SystematicReversed,
}

impl PlannerKind {
    pub fn as_str(self) -> &'static str {
        match self {
            PlannerKind::Active => "active",
            PlannerKind::Systematic => "systematic",
            PlannerKind::SystematicReversed => "systematic-reversed",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "active" => Some(Self::Active),
            "systematic" => Some(Self::Systematic),
            "systematic-reversed" => Some(Self::SystematicReversed),
            _ => None,
        }
    }
}

/// One iteration as recorded.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct IterationRecord {
    pub iteration: usize,
    pub t: Real,
    /// Pose at which the measurement was taken.
    pub pose: Pose,
    pub cps: Real,
    /// The rule that chose the command after this measurement (active), or
    /// `systematic` for a pre-planned survey.
    pub mode: Mode,
    pub turn_in_place: bool,
    pub subgoal: Option<usize>,
    pub expected_count: Real,
    pub count: usize,
    pub background: Real,
    pub sources: Vec<EstimatedSource>,
    pub n_eff: Real,
    pub resampled: bool,
    /// The command chosen after this measurement (active surveys).
    #[serde(default)]
    pub command: Option<Command>,
}

impl IterationRecord {
    /// The filter's estimate after this iteration, as recorded (the record
    /// does not keep whether the source count fell back: `false`).
    pub fn estimate(&self) -> Estimate {
        Estimate {
            expected_count: self.expected_count,
            count: self.count,
            count_fallback: false,
            background: self.background,
            sources: self.sources.clone(),
        }
    }
}

/// What an observer sees after every iteration.
pub struct IterationView<'a> {
    pub engine: &'a Engine,
    pub record: &'a IterationRecord,
    pub outcome: &'a Outcome,
    /// Poses of all measurements so far, this one included.
    pub trajectory: &'a [Pose],
    /// The measurements used so far, this one included (one per pose of
    /// `trajectory`).
    pub measurements: &'a [Measurement],
    /// This is the survey's final iteration.
    pub last: bool,
}

/// Watches a survey (progress, snapshots for figures, logs). The library
/// never prints; observers do.
pub trait SurveyObserver {
    fn on_iteration(&mut self, _view: &IterationView<'_>) {}

    /// Whether [`SurveyObserver::on_iteration`] of `iteration` reads the
    /// engine (the filter's particles, the visits, the map). When it does
    /// not, a replay may compute estimates on a second thread and call
    /// `on_iteration` later, with [`IterationView::engine`] at a later
    /// iteration; the record, outcome, trajectory and measurements are
    /// always the iteration's own. Default: it does.
    fn wants_engine(&self, _iteration: usize, _last: bool) -> bool {
        true
    }

    /// Whether the run keeps every iteration's record and the trajectory
    /// ([`SurveyRun::records`], [`IterationView::trajectory`]). When it
    /// does not, a replay keeps only the last record and score (the counts
    /// of iterations and modes are kept whole, the other scores folded,
    /// [`ScoreFold`], counting the localizing iterations: the metrics'
    /// per-iteration `errors` are then empty), and the view's trajectory
    /// is empty: the memory then grows with a recording's length only by
    /// its measurements and what is kept per reading (the confirmation's
    /// columns, the final fit's). Default: it does.
    fn keeps_history(&self) -> bool {
        true
    }
}

/// An observer that does nothing.
pub struct NoObserver;
impl SurveyObserver for NoObserver {
    fn wants_engine(&self, _iteration: usize, _last: bool) -> bool {
        false
    }
}

/// An observer that does nothing and keeps no history: a replay for its
/// summary alone ([`SurveyObserver::keeps_history`]).
pub struct SummaryOnly;
impl SurveyObserver for SummaryOnly {
    fn wants_engine(&self, _iteration: usize, _last: bool) -> bool {
        false
    }
    fn keeps_history(&self) -> bool {
        false
    }
}

/// A finished survey.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SurveyRun {
    pub planner: PlannerKind,
    pub seed: u64,
    pub run: u64,
    /// Boundary vertex the active survey started from.
    pub start_vertex: Option<usize>,
    pub no_sources: bool,
    /// Every iteration's record, or only the last one when the run kept
    /// no history ([`SurveyObserver::keeps_history`]).
    pub records: Vec<IterationRecord>,
    /// The iterations per planner mode (their sum: the iterations), when
    /// `records` does not hold every iteration.
    #[serde(default)]
    pub counted: Option<Vec<(Mode, usize)>>,
    pub measurements: Vec<Measurement>,
    /// Every iteration's score, or only the last one when the run kept no
    /// history: the others are then in `folded`.
    pub scores: Vec<IterationScore>,
    /// The scores of every iteration before those in `scores`, folded
    /// ([`ScoreFold`]), when the run kept no history.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub folded: Option<ScoreFold>,
    /// Stopped by the iteration cap before every cell was visited.
    pub capped: bool,
    /// Every free cell visited.
    pub completed: bool,
    pub visit_counts: Vec<usize>,
    pub min_samples: usize,
    /// Times the estimate's source count fell back (algorithm.md §3.6).
    pub count_fallbacks: usize,
    /// Steps whose path left the free region (must be 0).
    pub safety_violations: usize,
    pub truth_labels: Vec<String>,
    /// The final refinement (`filter.method = "refined"`).
    #[serde(default)]
    pub refined: Option<Refined>,
    /// How the final estimate compares with the truth.
    #[serde(default)]
    pub end: EndScore,
    /// The detection-limit map of every measurement under the final
    /// estimate ([`final_detection_map`]): made by the simulation when the
    /// survey used one ([`crate::engine::uses_detection_map`]), else by
    /// the caller that wants it (`radloc survey`, `radloc localize`).
    #[serde(default)]
    pub detection_limit: Option<DetectionSummary>,
    /// The rule that ended an active survey: "cells" or "detection"
    /// (`survey.stop`); None when it did not end by its rule.
    #[serde(default)]
    pub stopped_by: Option<String>,
    pub wall_time_s: Real,
}

/// The final estimate against the truth: intensities and background.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EndScore {
    /// Per true source: (estimated − true) / true intensity of the nearest
    /// valid hypothesis, when localized at the end.
    pub intensity_rel_errors: Vec<Option<Real>>,
    /// Estimated − true mean background (cps).
    pub background_error: Real,
    /// With the refinement: the same figures by the filter's own final
    /// estimate, its validity confirmed by the readings when
    /// `filter.confirm_move` > 0 (without it, what `filter.method =
    /// "paper"` ends the same survey with).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub filter: Option<Box<FilterEnd>>,
}

/// The end of a survey by the filter's final estimate alone, kept beside
/// the refined end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FilterEnd {
    /// The final iteration's score by the filter's estimate.
    pub score: IterationScore,
    pub intensity_rel_errors: Vec<Option<Real>>,
    pub background_error: Real,
}

/// The final estimate as points, intensities and a background.
struct FinalEstimate {
    valid: Vec<(Point, Real)>,
    background: Real,
}

impl FinalEstimate {
    fn of(estimate: &Estimate, refined: Option<&Refined>) -> Self {
        match refined {
            Some(r) => Self {
                valid: r
                    .valid_sources()
                    .map(|s| (Point::new(s.x, s.y), s.intensity))
                    .collect(),
                background: r.background,
            },
            None => Self {
                valid: estimate
                    .valid_sources()
                    .map(|s| (Point::new(s.x, s.y), s.intensity))
                    .collect(),
                background: estimate.background,
            },
        }
    }
}

/// The end of a survey: the refinement when `filter.method` asks for it
/// (replacing the final iteration's score by the refined estimate's), and
/// the final estimate's intensities and background against the truth.
/// `last` is the final reported estimate (the filter alone's end), `start`
/// the filter's own final estimate the refinement starts from (the same
/// unless the reported one was checked by the readings; None: `last`).
/// `made`: the refinement of exactly these measurements from `start`,
/// when already made (the detection stop's last check,
/// [`Engine::check_refinement_of`]); `None` to compute it.
pub fn end_of_survey(
    scenario: &Scenario,
    measurements: &[Measurement],
    last: Option<&Estimate>,
    start: Option<&Estimate>,
    scores: &mut [IterationScore],
    no_sources: bool,
    made: Option<Option<Refined>>,
) -> (Option<Refined>, EndScore) {
    let Some(last) = last else {
        return (None, EndScore::default());
    };
    let start = start.unwrap_or(last);
    let refined = match scenario.filter.method {
        FilterMethod::Paper => None,
        FilterMethod::Refined if made.is_some() => made.flatten(),
        FilterMethod::Refined => {
            let starts = start.as_sources();
            refine(
                &RefineConfig::from_scenario(scenario),
                measurements,
                start.background,
                &starts,
            )
        }
    };
    let fin = FinalEstimate::of(last, refined.as_ref());
    let truth = truth_points(scenario, no_sources);
    let mut filter = None;
    if refined.is_some() {
        if let Some(s) = scores.last_mut() {
            let own = FinalEstimate::of(last, None);
            let (intensity_rel_errors, background_error) = end_errors(scenario, &own, no_sources);
            filter = Some(Box::new(FilterEnd {
                score: s.clone(),
                intensity_rel_errors,
                background_error,
            }));
            let pts: Vec<Point> = fin.valid.iter().map(|v| v.0).collect();
            *s = score_iteration(&pts, &truth, LOCALIZATION_RADIUS);
        }
    }
    let (intensity_rel_errors, background_error) = end_errors(scenario, &fin, no_sources);
    (
        refined,
        EndScore {
            intensity_rel_errors,
            background_error,
            filter,
        },
    )
}

/// The intensities (relative errors, per true source localized) and the
/// background (estimated − true mean) of `fin` against the truth.
fn end_errors(
    scenario: &Scenario,
    fin: &FinalEstimate,
    no_sources: bool,
) -> (Vec<Option<Real>>, Real) {
    let intensity_rel_errors = if no_sources {
        Vec::new()
    } else {
        scenario
            .sources
            .iter()
            .map(|t| {
                fin.valid
                    .iter()
                    .filter(|(p, _)| p.dist(t.position) <= LOCALIZATION_RADIUS)
                    .min_by(|a, b| a.0.dist(t.position).total_cmp(&b.0.dist(t.position)))
                    .map(|(_, i)| (i - t.intensity) / t.intensity)
            })
            .collect()
    };
    let true_bg = if no_sources {
        scenario.background.no_source_mean
    } else {
        scenario.background.rate
    };
    (intensity_rel_errors, fin.background - true_bg)
}

/// The detection-limit map of `measurements` under the final estimate:
/// the refined one when there is one (its background, valid sources and
/// white noise), else the filter's `last`. The survey's own map (the
/// engine's) uses the estimate of each moment instead; this one is what the
/// whole record vouches for.
pub fn final_detection_map(
    scenario: &Scenario,
    measurements: &[Measurement],
    refined: Option<&Refined>,
    last: Option<&Estimate>,
) -> (DetectionMap, Vec<Point>) {
    let mut cfg = DetectionConfig::from_scenario(scenario);
    let h = scenario.detector.height;
    let (background, sources, found): (Real, Vec<Source>, Vec<Point>) = match (refined, last) {
        (Some(r), _) => {
            cfg.white_var = r.white_noise_sd * r.white_noise_sd;
            let v = r.valid_as_sources();
            let found = v.iter().map(|s| Point::new(s.x, s.y)).collect();
            (r.background, v, found)
        }
        (None, Some(e)) => (e.background, e.valid_as_sources(), e.found_positions()),
        (None, None) => (scenario.background.rate, Vec::new(), Vec::new()),
    };
    let mut map = DetectionMap::new(cfg);
    // The readings and their rates under the estimate, made where they
    // are used (no column of them: a long record's map holds nothing a
    // reading).
    struct Rated<'a> {
        ms: &'a [Measurement],
        background: Real,
        sources: &'a [Source],
        h: Real,
    }
    impl radloc_filter::detection::MapReadings for Rated<'_> {
        fn len(&self) -> usize {
            self.ms.len()
        }
        fn reading(&self, i: usize) -> (Point, Real) {
            let p = self.ms[i].position();
            let rate =
                radloc_core::physics::expected_rate(p, self.background, self.sources, self.h);
            (p, rate)
        }
    }
    let rated = Rated {
        ms: measurements,
        background,
        sources: &sources,
        h,
    };
    let design = radloc_filter::refine::background_design(
        &RefineConfig::from_scenario(scenario),
        measurements,
    );
    let add_all = |map: &mut DetectionMap| map.add_all_from(&rated);
    if map.exact_stride(design.len + 1) == 1 {
        // Every point is computed exactly: the local approximation
        // would be overwritten, so it is built only if that fails.
        let finite = (0..measurements.len())
            .map(|i| radloc_filter::detection::MapReadings::reading(&rated, i))
            .filter(|(p, r)| p.x.is_finite() && p.y.is_finite() && r.is_finite())
            .count();
        map.set_readings(finite);
        if !map.correct_from(&design, &rated) {
            map.set_readings(0);
            add_all(&mut map);
        }
    } else {
        add_all(&mut map);
        map.correct_from(&design, &rated);
    }
    (map, found)
}

/// The figures of [`final_detection_map`] at `survey.detect_intensity`;
/// None without measurements.
pub fn final_detection(
    scenario: &Scenario,
    measurements: &[Measurement],
    refined: Option<&Refined>,
    last: Option<&Estimate>,
) -> Option<DetectionSummary> {
    if measurements.is_empty() {
        return None;
    }
    let (map, found) = final_detection_map(scenario, measurements, refined, last);
    Some(map.summary(scenario.survey.detect_intensity, &found))
}

impl SurveyRun {
    /// The filter's estimate at the final iteration, from its record.
    pub fn last_estimate(&self) -> Option<Estimate> {
        self.records.last().map(IterationRecord::estimate)
    }

    /// Makes [`SurveyRun::detection_limit`] when the survey did not.
    pub fn ensure_detection_limit(&mut self, scenario: &Scenario) {
        if self.detection_limit.is_none() {
            let last = self.last_estimate();
            self.detection_limit = final_detection(
                scenario,
                &self.measurements,
                self.refined.as_ref(),
                last.as_ref(),
            );
        }
    }

    pub fn iterations(&self) -> usize {
        self.counted
            .as_ref()
            .map_or(self.records.len(), |c| c.iter().map(|m| m.1).sum())
    }

    pub fn metrics(&self) -> RunMetrics {
        let mut m = match &self.folded {
            Some(f) => f.metrics(&self.truth_labels, &self.scores),
            None => run_metrics(&self.truth_labels, &self.scores),
        };
        m.final_intensity_rel_errors = self.end.intensity_rel_errors.clone();
        m.final_background_error = (!self.records.is_empty()).then_some(self.end.background_error);
        m.filter_end = self.end.filter.as_ref().map(|f| FilterEndMetrics {
            localized: f.score.errors.iter().map(Option::is_some).collect(),
            intensity_rel_errors: f.intensity_rel_errors.clone(),
            background_error: f.background_error,
            false_positives: f.score.false_positives,
        });
        if let Some(d) = &self.detection_limit {
            m.final_detection_p95 = d.p95_cps_at_1m;
            m.final_detection_area = Some(d.area_fraction_below_target);
        }
        m
    }

    /// Iterations per planner mode.
    pub fn mode_counts(&self) -> Vec<(Mode, usize)> {
        if let Some(modes) = &self.counted {
            return modes.clone();
        }
        let mut out: Vec<(Mode, usize)> = Vec::new();
        for r in &self.records {
            count_mode(&mut out, r.mode);
        }
        out
    }
}

/// Counts one iteration in `mode` (modes in order of first use).
fn count_mode(counts: &mut Vec<(Mode, usize)>, mode: Mode) {
    match counts.iter_mut().find(|(m, _)| *m == mode) {
        Some(e) => e.1 += 1,
        None => counts.push((mode, 1)),
    }
}

/// The seeds of one run: study seed and run index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunSeed {
    pub seed: u64,
    pub run: u64,
}

impl RunSeed {
    pub fn rng(self, stream: Stream) -> RadRng {
        stream_rng(self.seed, self.run, stream)
    }
}

/// Options of an active survey.
#[derive(Debug, Clone, Copy)]
pub struct ActiveOptions {
    pub seed: RunSeed,
    pub no_sources: bool,
    /// Start vertex; `None` follows the scenario's `robot.start`.
    pub start_vertex: Option<usize>,
}

/// The iteration cap of an active survey: `survey.max_iterations`, or 4 ×
/// the systematic survey's sample count.
pub fn iteration_cap(scenario: &Scenario) -> usize {
    if scenario.survey.max_iterations > 0 {
        scenario.survey.max_iterations
    } else {
        4 * systematic_samples(
            &scenario.region,
            &scenario.survey,
            scenario.detector.sample_period,
        )
        .len()
        .max(1)
    }
}

fn truth_points(scenario: &Scenario, no_sources: bool) -> Vec<Point> {
    if no_sources {
        Vec::new()
    } else {
        scenario.sources.iter().map(|s| s.position).collect()
    }
}

fn truth_labels(scenario: &Scenario, no_sources: bool) -> Vec<String> {
    if no_sources {
        Vec::new()
    } else {
        scenario.sources.iter().map(|s| s.label.clone()).collect()
    }
}

/// The record of one step: `mode` is used when no planner decided.
pub fn record_of(o: &Outcome, z: &Measurement, pose: Pose, mode: Mode) -> IterationRecord {
    IterationRecord {
        iteration: o.info.iteration,
        t: z.t,
        pose,
        cps: z.cps,
        mode: o.decision.as_ref().map(|d| d.mode).unwrap_or(mode),
        turn_in_place: o.decision.as_ref().is_some_and(|d| d.turn_in_place),
        subgoal: o.decision.as_ref().and_then(|d| d.subgoal),
        expected_count: o.estimate.expected_count,
        count: o.estimate.count,
        background: o.estimate.background,
        sources: o.estimate.sources.clone(),
        n_eff: o.info.n_eff,
        resampled: o.info.resampled,
        command: o.decision.as_ref().map(|d| d.command),
    }
}

fn score(o: &Outcome, truth: &[Point]) -> IterationScore {
    let valid: Vec<Point> = o
        .estimate
        .valid_sources()
        .map(|s| Point::new(s.x, s.y))
        .collect();
    score_iteration(&valid, truth, LOCALIZATION_RADIUS)
}

/// Where the active survey starts: (pose, vertex index if a vertex).
pub fn start_of(scenario: &Scenario, opts: &ActiveOptions) -> (Pose, Option<usize>) {
    let region = &scenario.region;
    let vertex = match (opts.start_vertex, scenario.robot.start) {
        (Some(k), _) => Some(k % region.boundary().len()),
        (None, StartSpec::Vertex(k)) => Some(k),
        (None, StartSpec::RandomVertex) => {
            let mut rng = opts.seed.rng(Stream::Start);
            Some(radloc_planner::start::random_vertex(region, &mut rng))
        }
        (None, StartSpec::Position(_)) => None,
    };
    match (vertex, scenario.robot.start) {
        (Some(k), _) => (radloc_planner::start::start_pose(region, k), Some(k)),
        (None, StartSpec::Position(p)) => {
            let c = region.centroid();
            (Pose::new(p.x, p.y, (c.y - p.y).atan2(c.x - p.x)), None)
        }
        _ => unreachable!("a vertex is chosen unless the start is a position"),
    }
}

/// Runs an active survey with `planner` in the simulator.
pub fn run_active(
    scenario: &Scenario,
    opts: &ActiveOptions,
    planner: Box<dyn Planner>,
    observer: &mut dyn SurveyObserver,
) -> Result<SurveyRun, FilterError> {
    let t0 = Instant::now();
    let site = SimulatedSite::new(scenario, opts.no_sources);
    let mut noise = opts.seed.rng(if opts.no_sources {
        Stream::NoSource
    } else {
        Stream::Detector
    });
    let mut engine = Engine::new(scenario, opts.seed.rng(Stream::Filter), Some(planner));
    let (mut pose, start_vertex) = start_of(scenario, opts);
    let cap = iteration_cap(scenario);
    let dt = scenario.detector.sample_period;
    let step = scenario.planner.path_check_step;
    let truth = truth_points(scenario, opts.no_sources);
    let mut records = Vec::new();
    let mut measurements = Vec::new();
    let mut scores = Vec::new();
    let mut trajectory = Vec::new();
    let mut violations = 0;
    let mut completed = false;
    let mut last_estimate = None;
    for it in 0..cap {
        let cps = site.reading(pose.position(), &mut noise);
        let z = Measurement {
            t: it as Real * dt,
            x: pose.x,
            y: pose.y,
            heading: Some(pose.heading),
            cps,
        };
        let o = engine.step(&z, pose)?;
        let rec = record_of(&o, &z, pose, Mode::Local);
        trajectory.push(pose);
        measurements.push(z);
        scores.push(score(&o, &truth));
        observer.on_iteration(&IterationView {
            engine: &engine,
            record: &rec,
            outcome: &o,
            trajectory: &trajectory,
            measurements: &measurements,
            last: o.done || it + 1 == cap,
        });
        records.push(rec);
        last_estimate = Some(o.estimate);
        if o.done {
            completed = true;
            break;
        }
        let d = o.decision.expect("the active survey has a planner");
        let pts = arc_points(pose, d.command.v, d.command.omega, dt, step);
        if !scenario.region.path_is_free(&pts) {
            violations += 1;
        }
        pose = arc(pose, d.command.v, d.command.omega, dt);
    }
    // The refinement starts from the filter's own estimate.
    let own = engine.own_estimate();
    let start = own.as_ref().or(last_estimate.as_ref());
    let made = start.and_then(|l| engine.check_refinement_of(&measurements, l));
    let (refined, end) = end_of_survey(
        scenario,
        &measurements,
        last_estimate.as_ref(),
        start,
        &mut scores,
        opts.no_sources,
        made,
    );
    let detection_limit = crate::engine::uses_detection_map(scenario)
        .then(|| {
            final_detection(
                scenario,
                &measurements,
                refined.as_ref(),
                last_estimate.as_ref(),
            )
        })
        .flatten();
    Ok(SurveyRun {
        planner: PlannerKind::Active,
        seed: opts.seed.seed,
        run: opts.seed.run,
        start_vertex,
        no_sources: opts.no_sources,
        records,
        counted: None,
        measurements,
        scores,
        folded: None,
        capped: !completed,
        completed,
        visit_counts: engine.visits().counts().to_vec(),
        min_samples: engine.visits().min_samples(),
        count_fallbacks: engine.filter().count_fallbacks(),
        safety_violations: violations,
        truth_labels: truth_labels(scenario, opts.no_sources),
        refined,
        end,
        detection_limit,
        stopped_by: completed.then(|| stop_name(scenario).to_string()),
        wall_time_s: t0.elapsed().as_secs_f64(),
    })
}

/// The name of `scenario`'s stop rule: "cells" or "detection".
pub fn stop_name(scenario: &Scenario) -> &'static str {
    match scenario.survey.stop {
        radloc_core::scenario::StopRule::Cells => "cells",
        radloc_core::scenario::StopRule::Detection => "detection",
    }
}

/// Simulates the systematic survey's measurements once (algorithm.md §6),
/// in driving order, with the detector noise of `seed`.
pub fn simulate_systematic(
    scenario: &Scenario,
    seed: RunSeed,
    no_sources: bool,
) -> Vec<Measurement> {
    let site = SimulatedSite::new(scenario, no_sources);
    let mut noise = seed.rng(if no_sources {
        Stream::NoSource
    } else {
        Stream::Detector
    });
    let dt = scenario.detector.sample_period;
    systematic_samples(&scenario.region, &scenario.survey, dt)
        .iter()
        .enumerate()
        .map(|(k, p)| Measurement {
            t: k as Real * dt,
            x: p.x,
            y: p.y,
            heading: Some(p.heading),
            cps: site.reading(p.position(), &mut noise),
        })
        .collect()
}

/// The same samples in reverse order, times renumbered from 0.
pub fn reversed(ms: &[Measurement]) -> Vec<Measurement> {
    let dt = if ms.len() > 1 {
        (ms[1].t - ms[0].t).abs()
    } else {
        1.0
    };
    ms.iter()
        .rev()
        .enumerate()
        .map(|(k, m)| Measurement {
            t: k as Real * dt,
            heading: m
                .heading
                .map(|h| radloc_core::math::wrap_angle(h + std::f64::consts::PI)),
            ..*m
        })
        .collect()
}

/// What the replay does with each iteration's outcome, in order: the
/// engine, the observer, the iteration's index, its outcome and the poses
/// so far.
type Finish<'a> = dyn FnMut(&Engine, &mut dyn SurveyObserver, usize, Outcome, &[Pose]) + 'a;

/// Recordings shorter than this are replayed on one thread.
const APART_MIN: usize = 64;
/// Iterations the estimates may lag behind the filter.
const APART_DEPTH: usize = 16;

/// The replay's loop with every iteration's estimate computed on a second
/// thread while the filter goes on: the estimate is a function of the
/// iteration's particle set (shared, not copied) and weights (copied), so
/// the outcomes, and their order, are those of [`Engine::step`]. `finish`
/// gets each outcome in order; an iteration whose state the observer
/// wants is finished before the filter steps again. Returns the count of
/// estimate fallbacks, or None, having done nothing, when no thread could
/// be started.
fn replay_apart(
    engine: &mut Engine,
    measurements: &[Measurement],
    observer: &mut dyn SurveyObserver,
    mut trajectory: Option<&mut Vec<Pose>>,
    finish: &mut Finish<'_>,
) -> Result<Option<usize>, FilterError> {
    use radloc_filter::align::ReferenceMatch;
    use radloc_filter::estimate::estimate_with;
    use std::sync::{Arc, mpsc};
    type Job = (Arc<radloc_filter::ParticleSet>, u64, Vec<Real>);
    let valid_variance = engine.filter().config().params.valid_variance;
    use radloc_filter::confirm::Confirmer;
    let confirm_config = engine.confirm_config();
    let (job_tx, job_rx) = mpsc::sync_channel::<Job>(APART_DEPTH);
    // Unbounded: the last stage never waits for the filter's thread.
    let (est_tx, est_rx) = mpsc::channel::<(Estimate, Vec<Real>)>();
    std::thread::scope(|scope| {
        // The readings' check of each estimate runs on a third thread when
        // one can be started: its work (about a quarter of the estimates'
        // on a long recording) then overlaps the alignment's, and the
        // operating system shares the two cores among the three stages.
        // Each stage takes its input in iteration order, so the outcomes
        // are the same as on one thread.
        let (to_check, mut inline_confirmer) = match confirm_config {
            Some(cfg) => {
                let (tx, rx) = mpsc::sync_channel::<(Estimate, Vec<Real>)>(APART_DEPTH);
                let out = est_tx.clone();
                let mut c = Confirmer::new(cfg);
                let checker = move || {
                    for (k, (mut e, w)) in rx.into_iter().enumerate() {
                        // The engine's step confirms its estimate the same
                        // way; the record is here, so the confirmer keeps
                        // only its index of it.
                        c.push_from(&measurements[..=k]);
                        c.confirm_from(measurements, &mut e);
                        if out.send((e, w)).is_err() {
                            break;
                        }
                    }
                };
                match std::thread::Builder::new()
                    .name("checks".into())
                    .spawn_scoped(scope, checker)
                {
                    Ok(_) => (Some(tx), None),
                    // No third thread: the estimates' thread checks.
                    Err(_) => (None, Some(Confirmer::new(cfg))),
                }
            }
            None => (None, None),
        };
        let estimator = move || {
            let mut cache = ReferenceMatch::default();
            for (k, (ps, epoch, w)) in job_rx.into_iter().enumerate() {
                let mut e = estimate_with(&ps, &w, valid_variance, Some((epoch, &mut cache)));
                drop(ps);
                let sent = match (&to_check, inline_confirmer.as_mut()) {
                    (Some(tx), _) => tx.send((e, w)).is_ok(),
                    (None, c) => {
                        // The engine's step confirms its estimate the same way.
                        if let Some(c) = c {
                            c.push_from(&measurements[..=k]);
                            c.confirm_from(measurements, &mut e);
                        }
                        est_tx.send((e, w)).is_ok()
                    }
                };
                if !sent {
                    break;
                }
            }
        };
        if std::thread::Builder::new()
            .name("estimates".into())
            .spawn_scoped(scope, estimator)
            .is_err()
        {
            // No second thread: nothing done, the caller steps as usual.
            return Ok(None);
        }
        let mut pending = std::collections::VecDeque::new();
        let mut spare: Vec<Vec<Real>> = Vec::new();
        let mut fallbacks = 0;
        let mut done = 0;
        let mut take = |e: Estimate,
                        w: Vec<Real>,
                        engine: &Engine,
                        observer: &mut dyn SurveyObserver,
                        pending: &mut std::collections::VecDeque<StepApart>,
                        spare: &mut Vec<Vec<Real>>,
                        trajectory: &[Pose]| {
            spare.push(w);
            fallbacks += usize::from(e.count_fallback);
            let step = pending.pop_front().expect("an estimate answers a step");
            finish(
                engine,
                observer,
                done,
                Engine::outcome_of(step, e),
                trajectory,
            );
            done += 1;
        };
        for (k, z) in measurements.iter().enumerate() {
            let step = engine.step_filter(z)?;
            if let Some(t) = trajectory.as_deref_mut() {
                t.push(Pose::new(z.x, z.y, z.heading.unwrap_or(0.0)));
            }
            let f = engine.filter();
            let mut w = spare.pop().unwrap_or_default();
            w.clear();
            w.extend_from_slice(f.weights());
            pending.push_back(step);
            if job_tx.send((f.shared_particles(), f.epoch(), w)).is_err() {
                break;
            }
            let wants = observer.wants_engine(k + 1, k + 1 == measurements.len());
            // What is ready; when the observer wants this iteration's
            // state, everything up to it.
            while !pending.is_empty() {
                let got = if wants {
                    est_rx.recv().ok()
                } else {
                    est_rx.try_recv().ok()
                };
                let Some((e, w)) = got else { break };
                let t: &[Pose] = trajectory.as_deref().map_or(&[], |v| v.as_slice());
                take(e, w, engine, observer, &mut pending, &mut spare, t);
            }
        }
        drop(job_tx);
        while !pending.is_empty() {
            let Ok((e, w)) = est_rx.recv() else { break };
            let t: &[Pose] = trajectory.as_deref().map_or(&[], |v| v.as_slice());
            take(e, w, engine, observer, &mut pending, &mut spare, t);
        }
        Ok(Some(fallbacks))
    })
}

/// Feeds recorded (or pre-simulated) measurements to the filter: the
/// offline localization, and the systematic survey. The run keeps the
/// measurements ([`SurveyRun::measurements`]): given a slice it copies
/// them at the end, given a `Vec` it takes it (a long recording is then
/// held once).
pub fn replay<'a>(
    scenario: &Scenario,
    measurements: impl Into<Cow<'a, [Measurement]>>,
    seed: RunSeed,
    kind: PlannerKind,
    no_sources: bool,
    observer: &mut dyn SurveyObserver,
) -> Result<SurveyRun, FilterError> {
    let data: Cow<'a, [Measurement]> = measurements.into();
    let measurements: &[Measurement] = &data;
    let t0 = Instant::now();
    let mut engine = Engine::new(scenario, seed.rng(Stream::Filter), None);
    let truth = truth_points(scenario, no_sources);
    let keep = observer.keeps_history();
    let mut records = Vec::new();
    let mut scores = Vec::new();
    // Without history only the counts are folded: a localize of a long
    // recording keeps no error per iteration (its summary reports none).
    let mut fold = ScoreFold::counting();
    let mut trajectory = Vec::new();
    let mut last_estimate = None;
    let mut fallbacks_apart = 0;
    let mut modes = Vec::new();
    let pose_of = |z: &Measurement| Pose::new(z.x, z.y, z.heading.unwrap_or(0.0));
    let mut finish = |engine: &Engine,
                      observer: &mut dyn SurveyObserver,
                      k: usize,
                      o: Outcome,
                      trajectory: &[Pose]| {
        let z = &measurements[k];
        let rec = record_of(&o, z, pose_of(z), Mode::Systematic);
        if !keep && let Some(previous) = scores.pop() {
            fold.push(&previous);
        }
        scores.push(score(&o, &truth));
        observer.on_iteration(&IterationView {
            engine,
            record: &rec,
            outcome: &o,
            trajectory: if keep { &trajectory[..=k] } else { &[] },
            measurements: &measurements[..=k],
            last: k + 1 == measurements.len(),
        });
        count_mode(&mut modes, rec.mode);
        if !keep {
            records.clear();
        }
        records.push(rec);
        last_estimate = Some(o.estimate);
    };
    // A second thread pays only when a core is free for it: not inside a
    // study's pool (every core runs a survey there), not on one core.
    let free_core = rayon::current_thread_index().is_none()
        && std::thread::available_parallelism().is_ok_and(|n| n.get() > 1);
    let apart = if free_core && engine.estimates_apart() && measurements.len() >= APART_MIN {
        replay_apart(
            &mut engine,
            measurements,
            observer,
            keep.then_some(&mut trajectory),
            &mut finish,
        )?
    } else {
        None
    };
    if let Some(n) = apart {
        fallbacks_apart = n;
    } else {
        for (k, z) in measurements.iter().enumerate() {
            let pose = pose_of(z);
            let o = engine.step(z, pose)?;
            if keep {
                trajectory.push(pose);
            }
            finish(&engine, observer, k, o, &trajectory);
        }
    }
    let own = engine.own_estimate();
    let start = own.as_ref().or(last_estimate.as_ref());
    let made = start.and_then(|l| engine.check_refinement_of(measurements, l));
    let (refined, end) = end_of_survey(
        scenario,
        measurements,
        last_estimate.as_ref(),
        start,
        &mut scores,
        no_sources,
        made,
    );
    let detection_limit = crate::engine::uses_detection_map(scenario)
        .then(|| {
            final_detection(
                scenario,
                measurements,
                refined.as_ref(),
                last_estimate.as_ref(),
            )
        })
        .flatten();
    let visits: &Visits = engine.visits();
    Ok(SurveyRun {
        planner: kind,
        seed: seed.seed,
        run: seed.run,
        start_vertex: None,
        no_sources,
        records,
        counted: (!keep).then_some(modes),
        measurements: data.into_owned(),
        scores,
        folded: (!keep).then_some(fold),
        capped: false,
        completed: visits.all_visited(),
        visit_counts: visits.counts().to_vec(),
        min_samples: visits.min_samples(),
        count_fallbacks: engine.filter().count_fallbacks() + fallbacks_apart,
        safety_violations: 0,
        truth_labels: truth_labels(scenario, no_sources),
        refined,
        end,
        detection_limit,
        stopped_by: None,
        wall_time_s: t0.elapsed().as_secs_f64(),
    })
}

/// The systematic survey of `scenario`: simulated with the detector noise
/// of `data_seed`, fed to a filter seeded by `filter_seed`.
pub fn run_systematic(
    scenario: &Scenario,
    data_seed: RunSeed,
    filter_seed: RunSeed,
    reversed_order: bool,
    no_sources: bool,
    observer: &mut dyn SurveyObserver,
) -> Result<SurveyRun, FilterError> {
    let mut ms = simulate_systematic(scenario, data_seed, no_sources);
    let kind = if reversed_order {
        ms = reversed(&ms);
        PlannerKind::SystematicReversed
    } else {
        PlannerKind::Systematic
    };
    replay(scenario, ms, filter_seed, kind, no_sources, observer)
}
