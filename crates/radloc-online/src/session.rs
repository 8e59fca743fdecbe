//! One live survey: the [`Engine`] of the simulator driven by request
//! lines. A [`Session`] turns each line into exactly one reply and is
//! deterministic: the same scenario, seed and lines give the same replies,
//! bit for bit, which is what recording and resuming rely on.
//!
//! A measurement that is used advances the engine one step (filter, visit
//! count, planner) exactly as one iteration of the simulated active survey
//! does; the reply carries the planner's command for the next sample period.
//! Any line that is refused leaves the session as it was: a malformed
//! line, a rate the detector cannot report, a time out of order or
//! jumping too far ahead ([`gate`](crate::gate)). And no reply ever
//! carries a NaN or an infinity: a step whose estimate or command is not
//! finite (which those checks should make impossible) is answered with an
//! error, and its measurement is not counted as used.

use crate::gate::{Gate, Limits, Refusal, Verdict};
use crate::protocol::{
    CommandReply, DetectionLimit, ErrorReply, EstimateReply, Reply, Request, parse_request,
};
use crate::record::Header;
use crate::recovery::back_inside;
use radloc_core::math::{Point, Pose, Real};
use radloc_core::measurement::Measurement;
use radloc_core::rng::Stream;
use radloc_core::scenario::Scenario;
use radloc_filter::Estimate;
use radloc_planner::kinematics::arc_points;
use radloc_planner::{Command, Mode, Planner};
use radloc_sim::engine::Engine;
use radloc_sim::metrics::{IterationScore, LOCALIZATION_RADIUS, score_iteration};
use radloc_sim::summary::{InputSummary, Summary};
use radloc_sim::survey::{
    IterationRecord, IterationView, PlannerKind, RunSeed, SurveyObserver, SurveyRun, iteration_cap,
};
use std::time::Instant;

/// What a line did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handled {
    /// A measurement advanced the engine.
    Stepped,
    /// A retransmitted measurement, answered again.
    Repeated,
    /// A measurement outside the free region: a warning and a command back.
    Outside,
    /// An estimate query.
    Estimate,
    /// A stop: the reply is the summary; the session should end.
    Stop,
    /// Refused with an error reply.
    Rejected,
}

/// The reply to one line and what the line did.
#[derive(Debug, Clone)]
pub struct Response {
    /// The reply, one line of JSON without the newline.
    pub line: String,
    pub handled: Handled,
}

impl Response {
    pub fn stop(&self) -> bool {
        self.handled == Handled::Stop
    }
}

/// A live survey (module docs).
pub struct Session {
    engine: Engine,
    gate: Gate,
    seed: u64,
    header: Header,
    scenario_name: String,
    scenario: Scenario,
    truth: Vec<Point>,
    truth_labels: Vec<String>,
    cap: usize,
    dt: Real,
    path_step: Real,
    records: Vec<IterationRecord>,
    measurements: Vec<Measurement>,
    scores: Vec<IterationScore>,
    trajectory: Vec<Pose>,
    /// The estimate after the last step (the prior's before the first).
    last_estimate: Estimate,
    last_reply: Option<String>,
    violations: usize,
    /// The survey's stop rule held after the last step (`survey.stop`).
    stopped: bool,
    input: InputSummary,
    observer: Option<Box<dyn SurveyObserver + Send>>,
    started: Instant,
}

impl Session {
    /// A session on `scenario` whose filter draws from the stream of
    /// `seed` that `radloc survey --seed` uses, with `planner` (the active
    /// planner, for the survey's behaviour).
    pub fn new(scenario: &Scenario, seed: u64, planner: Box<dyn Planner>) -> Self {
        let rs = RunSeed { seed, run: 0 };
        let engine = Engine::new(scenario, rs.rng(Stream::Filter), Some(planner));
        let last_estimate = engine.filter().peek_estimate();
        Self {
            engine,
            gate: Gate::new(Limits::of(&scenario.detector)),
            seed,
            header: Header::new(seed, scenario),
            scenario_name: scenario.name.clone(),
            scenario: scenario.clone(),
            truth: scenario.sources.iter().map(|s| s.position).collect(),
            truth_labels: scenario.sources.iter().map(|s| s.label.clone()).collect(),
            cap: iteration_cap(scenario),
            dt: scenario.detector.sample_period,
            path_step: scenario.planner.path_check_step,
            records: Vec::new(),
            measurements: Vec::new(),
            scores: Vec::new(),
            trajectory: Vec::new(),
            last_estimate,
            last_reply: None,
            violations: 0,
            stopped: false,
            input: InputSummary {
                format: "online".into(),
                ..InputSummary::default()
            },
            observer: None,
            started: Instant::now(),
        }
    }

    /// Attaches an observer called after every step (figures, logs).
    pub fn with_observer(mut self, observer: Box<dyn SurveyObserver + Send>) -> Self {
        self.observer = Some(observer);
        self
    }

    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The header of a record of this session (seed, scenario digest).
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// Measurements used so far.
    pub fn iterations(&self) -> usize {
        self.records.len()
    }

    /// The measurements used, in order.
    pub fn measurements(&self) -> &[Measurement] {
        &self.measurements
    }

    /// One record per measurement used, as the simulated survey keeps them.
    pub fn records(&self) -> &[IterationRecord] {
        &self.records
    }

    /// The iteration cap of the survey (`survey.max_iterations`, or 4 × the
    /// systematic survey's samples).
    pub fn cap(&self) -> usize {
        self.cap
    }

    /// The survey's stop rule holds (`survey.stop`: every free cell
    /// visited, or the detection limit reached).
    pub fn completed(&self) -> bool {
        self.stopped
    }

    /// The cap reached before every cell was visited.
    pub fn capped(&self) -> bool {
        !self.completed() && self.iterations() >= self.cap
    }

    /// The survey is over (completed or capped).
    pub fn done(&self) -> bool {
        self.completed() || self.capped()
    }

    /// Answers one request line (never fails: a bad line gets an error reply).
    pub fn handle_line(&mut self, line: &str) -> Response {
        match parse_request(line) {
            Ok(req) => self.handle(req),
            Err(e) => reject(e.0),
        }
    }

    /// Answers one request.
    pub fn handle(&mut self, req: Request) -> Response {
        match req {
            Request::Measurement(z) => self.measurement(z),
            Request::Estimate => Response {
                line: Reply::Estimate(self.estimate_reply()).to_line(),
                handled: Handled::Estimate,
            },
            Request::Stop => Response {
                line: Reply::Summary(Box::new(self.summary())).to_line(),
                handled: Handled::Stop,
            },
        }
    }

    /// What the measurements sent so far became (the `input` of the
    /// summary).
    pub fn input(&self) -> &InputSummary {
        &self.input
    }

    fn measurement(&mut self, z: Measurement) -> Response {
        let region = &self.engine.map().region;
        let verdict = self.gate.check(region, &z);
        self.input.rows += 1;
        let i = &mut self.input;
        match &verdict {
            Ok(Verdict::Accept) => {} // counted by step()
            Ok(Verdict::Repeat) => i.repeated += 1,
            Ok(Verdict::Outside(_)) => i.skipped_outside_region += 1,
            Err(r) => match r.kind {
                Refusal::NegativeRate | Refusal::ImpossibleRate => i.skipped_impossible_rate += 1,
                Refusal::TimeOutOfRange | Refusal::TimeOrder | Refusal::TimeGap => {
                    i.skipped_bad_time += 1
                }
            },
        }
        match verdict {
            Err(e) => reject(e.message),
            Ok(Verdict::Repeat) => Response {
                line: self
                    .last_reply
                    .clone()
                    .expect("a repeat follows a used measurement"),
                handled: Handled::Repeated,
            },
            Ok(Verdict::Outside(warning)) => {
                let pose = pose_of(&z);
                let command = back_inside(self.engine.map(), pose);
                let turn = command.v == 0.0;
                let mut r =
                    self.command_reply(z.t, command, Mode::Global, turn, &self.last_estimate);
                r.warning = Some(warning);
                Response {
                    line: Reply::Command(r).to_line(),
                    handled: Handled::Outside,
                }
            }
            Ok(Verdict::Accept) => self.step(z),
        }
    }

    fn step(&mut self, z: Measurement) -> Response {
        let pose = pose_of(&z);
        let o = match self.engine.step(&z, pose) {
            Ok(o) => o,
            Err(e) => {
                self.input.skipped_other += 1;
                return reject(e.to_string());
            }
        };
        self.stopped = o.done;
        let d = o
            .decision
            .clone()
            .expect("a session's engine has a planner");
        if let Err(what) = finite(&o.estimate, d.command) {
            self.input.skipped_other += 1;
            return reject(format!(
                "the filter's output after this measurement is not finite ({what}): measurement \
                 not used (a fault of radloc, please report it with the session's record)"
            ));
        }
        self.gate.accept(&z);
        self.input.used += 1;
        let rec = radloc_sim::survey::record_of(&o, &z, pose, d.mode);
        self.trajectory.push(pose);
        let valid: Vec<Point> = o
            .estimate
            .valid_sources()
            .map(|s| Point::new(s.x, s.y))
            .collect();
        self.scores
            .push(score_iteration(&valid, &self.truth, LOCALIZATION_RADIUS));
        self.measurements.push(z);
        if let Some(obs) = self.observer.as_mut() {
            obs.on_iteration(&IterationView {
                engine: &self.engine,
                record: &rec,
                outcome: &o,
                trajectory: &self.trajectory,
                measurements: &self.measurements,
                last: o.done,
            });
        }
        self.records.push(rec);
        // Counted as the simulated survey counts them: every command chosen
        // before the last cell is visited, the one at the cap included.
        if !self.completed() {
            let pts = arc_points(pose, d.command.v, d.command.omega, self.dt, self.path_step);
            if !self.engine.map().region.path_is_free(&pts) {
                self.violations += 1;
            }
        }
        let done = self.done();
        let command = if done {
            Command { v: 0.0, omega: 0.0 }
        } else {
            d.command
        };
        let turn = d.turn_in_place && !done;
        let reply = self.command_reply(z.t, command, d.mode, turn, &o.estimate);
        let line = Reply::Command(reply).to_line();
        self.last_estimate = o.estimate;
        self.last_reply = Some(line.clone());
        Response {
            line,
            handled: Handled::Stepped,
        }
    }

    fn command_reply(
        &self,
        t: Real,
        command: Command,
        mode: Mode,
        turn: bool,
        e: &Estimate,
    ) -> CommandReply {
        let visits = self.engine.visits();
        CommandReply {
            t,
            iteration: self.iterations(),
            command,
            planner: mode,
            turn_in_place: turn,
            done: self.done(),
            completed: self.completed(),
            capped: self.capped(),
            warning: None,
            expected_source_count: e.expected_count,
            estimated_background: e.background,
            estimated_sources: e.sources.clone(),
            visited_cells: visits.visited_count(),
            free_cells: visits.counts().len(),
            detection_limit: self.detection_limit(e),
        }
    }

    /// The figures of the engine's detection-limit map with the valid
    /// sources of `e` masked, when the engine keeps the map (None
    /// otherwise: the field is left out of the reply).
    ///
    /// Made afresh for every reply: one pass over the map's points and a
    /// sort of their limits ([`DetectionMap::summary`]). Measured: 50 µs
    /// on the reference site (1 086 points; a reply's median latency is
    /// 0.7 ms, BENCHMARKS.md) and 1.6 ms on `scenarios/large-field.toml`
    /// (15 139 points), so no reply reuses an older one.
    ///
    /// [`DetectionMap::summary`]: radloc_filter::DetectionMap::summary
    pub fn detection_limit(&self, e: &Estimate) -> Option<DetectionLimit> {
        let map = self.engine.detection()?;
        let s = map.summary(self.scenario.survey.detect_intensity, &e.found_positions());
        Some(DetectionLimit::from(&s))
    }

    /// The answer to an estimate query.
    pub fn estimate_reply(&self) -> EstimateReply {
        let e = &self.last_estimate;
        let visits = self.engine.visits();
        EstimateReply {
            t: self.gate.last().map(|z| z.t),
            iteration: self.iterations(),
            done: self.done(),
            completed: self.completed(),
            capped: self.capped(),
            expected_source_count: e.expected_count,
            estimated_background: e.background,
            estimated_sources: e.sources.clone(),
            visited_cells: visits.visited_count(),
            free_cells: visits.counts().len(),
            detection_limit: self.detection_limit(e),
        }
    }

    /// The session as a finished survey run (planner `active`, no start
    /// vertex: the robot chose where to start).
    pub fn survey_run(&self) -> SurveyRun {
        let visits = self.engine.visits();
        let mut scores = self.scores.clone();
        // The refinement starts from the filter's own estimate; the filter
        // alone's end is the last reported one.
        let last = (!self.records.is_empty()).then_some(&self.last_estimate);
        let own = last.map(|l| self.engine.own_estimate().unwrap_or_else(|| l.clone()));
        let (refined, end) = radloc_sim::survey::end_of_survey(
            &self.scenario,
            &self.measurements,
            last,
            own.as_ref(),
            &mut scores,
            false,
            own.as_ref()
                .and_then(|l| self.engine.check_refinement_of(&self.measurements, l)),
        );
        let detection_limit = radloc_sim::survey::final_detection(
            &self.scenario,
            &self.measurements,
            refined.as_ref(),
            last,
        );
        SurveyRun {
            planner: PlannerKind::Active,
            seed: self.seed,
            run: 0,
            start_vertex: None,
            no_sources: false,
            records: self.records.clone(),
            counted: None,
            measurements: self.measurements.clone(),
            scores,
            folded: None,
            capped: self.capped(),
            completed: self.completed(),
            visit_counts: visits.counts().to_vec(),
            min_samples: visits.min_samples(),
            count_fallbacks: self.engine.filter().count_fallbacks(),
            safety_violations: self.violations,
            truth_labels: self.truth_labels.clone(),
            refined,
            end,
            detection_limit,
            stopped_by: self
                .completed()
                .then(|| radloc_sim::survey::stop_name(&self.scenario).to_string()),
            wall_time_s: self.started.elapsed().as_secs_f64(),
        }
    }

    /// The `summary.json` of the session so far (planner `online`; scored
    /// against the scenario's sources, if it has any).
    pub fn summary(&self) -> Summary {
        let positions: Vec<(Real, Real)> = self.truth.iter().map(|p| (p.x, p.y)).collect();
        let mut s = Summary::of(&self.survey_run(), &self.scenario_name, &positions);
        s.planner = "online".into();
        s.input = Some(self.input.clone());
        s
    }
}

/// Ok when every number of `e` and `c` that a reply carries is finite,
/// else the first that is not.
fn finite(e: &Estimate, c: Command) -> Result<(), String> {
    let mut named = vec![
        ("expected_source_count", e.expected_count),
        ("estimated_background", e.background),
        ("command.v", c.v),
        ("command.omega", c.omega),
    ];
    for s in &e.sources {
        named.extend([
            ("estimated_sources.x", s.x),
            ("estimated_sources.y", s.y),
            ("estimated_sources.intensity", s.intensity),
            ("estimated_sources.var_x", s.var_x),
            ("estimated_sources.var_y", s.var_y),
        ]);
    }
    match named.into_iter().find(|(_, v)| !v.is_finite()) {
        Some((name, v)) => Err(format!("{name} = {v}")),
        None => Ok(()),
    }
}

fn reject(error: String) -> Response {
    Response {
        line: Reply::Error(ErrorReply { error }).to_line(),
        handled: Handled::Rejected,
    }
}

fn pose_of(z: &Measurement) -> Pose {
    Pose::new(z.x, z.y, z.heading.unwrap_or(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_filter::EstimatedSource;

    #[test]
    fn non_finite_outputs_are_named() {
        let src = EstimatedSource {
            x: 1.0,
            y: 2.0,
            intensity: 3.0,
            var_x: 0.1,
            var_y: 0.1,
            valid: true,
        };
        let e = Estimate {
            expected_count: 1.0,
            count: 1,
            count_fallback: false,
            background: 500.0,
            sources: vec![src],
        };
        let c = Command { v: 0.5, omega: 0.0 };
        assert_eq!(finite(&e, c), Ok(()));
        let nan = Estimate {
            expected_count: Real::NAN,
            ..e.clone()
        };
        assert_eq!(finite(&nan, c).unwrap_err(), "expected_source_count = NaN");
        let inf = Estimate {
            sources: vec![EstimatedSource {
                var_y: Real::INFINITY,
                ..src
            }],
            ..e.clone()
        };
        assert_eq!(
            finite(&inf, c).unwrap_err(),
            "estimated_sources.var_y = inf"
        );
        let c = Command {
            v: 0.5,
            omega: Real::NEG_INFINITY,
        };
        assert_eq!(finite(&e, c).unwrap_err(), "command.omega = -inf");
    }
}
