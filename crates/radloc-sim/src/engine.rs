//! The survey engine: one measurement in, the filter corrected (and
//! resampled), the estimate made, the visit counted and, when a planner is
//! attached, the next command chosen (algorithm.md §3.7). The simulator,
//! the replay of a recorded survey and the live robot mode all drive
//! [`Engine::step`]; none has its own copy of the loop.

use radloc_core::math::{Point, Pose, Real};
use radloc_core::measurement::Measurement;
use radloc_core::physics::Source;
use radloc_core::rng::RadRng;
use radloc_core::scenario::{Scenario, StopRule};
use radloc_filter::confirm::{ConfirmConfig, Confirmer};
use radloc_filter::{
    DetectionConfig, DetectionMap, Estimate, FilterConfig, FilterError, ParticleFilter,
    RefineConfig, Refined, StepInfo, refine,
};

/// A candidate source is checked when a reading is taken within this
/// distance of it (m).
pub const CHECK_RADIUS: Real = 1.5;

/// After this many refinements of the detection stop's check, whatever
/// they find counts as settled.
pub const MAX_CHECK_REFINEMENTS: usize = 8;

/// A candidate whose position sd (the larger of x and y) is at most this
/// (m) is settled once a reading is within [`CHECK_RADIUS`] of it.
pub const SETTLED_SD: Real = 0.1;

/// Otherwise it is settled when the refinement before had a candidate
/// within this distance of it (m).
pub const STABLE_SHIFT: Real = 0.5;

/// A candidate the robot has steered at for this many iterations without
/// a reading within [`CHECK_RADIUS`] counts as checked (it may lie where
/// the robot cannot go), and so does any later candidate within
/// [`CHECK_RADIUS`] of it.
pub const CHECK_PATIENCE: usize = 40;

/// The check of `survey.stop = "detection"` (beyond the paper): when the
/// map is at the target everywhere, the refinement is run on the
/// measurements so far, and the survey ends only once a reading has been
/// taken within [`CHECK_RADIUS`] of every source it finds and a refinement
/// after the last such reading agrees. A source barely above the limit is
/// detected, but its first fit can sit metres off; one look from close by
/// pins it.
#[derive(Debug, Clone, Default)]
struct Confirm {
    measurements: Vec<Measurement>,
    /// Candidate positions and whether they are checked.
    candidates: Vec<(Point, bool)>,
    /// The candidates of the refinement before.
    previous: Vec<Point>,
    /// Candidates given up on (CHECK_PATIENCE).
    abandoned: Vec<Point>,
    /// Measurements held at the last refinement (None: never run).
    refined_at: Option<usize>,
    /// Measurements held when the last candidate was checked.
    checked_at: usize,
    /// Iterations spent steering at the current candidate.
    chasing: usize,
    refinements: usize,
    /// The last refinement's starting point (background, sources) and
    /// result, on the first `measurements.len()` measurements of the
    /// moment: the end of a survey that stops right after it reuses it.
    last_fit: Option<CheckFit>,
}

/// A check refinement's inputs (besides the measurements) and result.
#[derive(Debug, Clone)]
struct CheckFit {
    n: usize,
    background: Real,
    starts: Vec<Source>,
    refined: Option<Refined>,
}
use radloc_planner::{Decision, Map, Planner, Visits, World};

/// The result of one step.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub info: StepInfo,
    /// The estimate the survey reports (checked by the readings when
    /// `filter.confirm_move` > 0; the engine decides by the filter's own,
    /// [`Engine::own_estimate`]).
    pub estimate: Estimate,
    /// Free cell of the measurement, if any.
    pub cell: Option<usize>,
    /// The next command, when a planner is attached.
    pub decision: Option<Decision>,
    /// Every free cell visited after this step.
    pub all_visited: bool,
    /// Free, unmasked points of the detection-limit map still above
    /// `survey.detect_intensity` after this step.
    pub points_above_target: usize,
    /// The survey's stop rule holds after this step (`survey.stop`).
    pub done: bool,
}

/// What [`Engine::step_filter`] knows of an iteration before its estimate.
#[derive(Debug, Clone, Copy)]
pub struct StepApart {
    pub info: StepInfo,
    pub cell: Option<usize>,
    pub all_visited: bool,
}

/// Whether a survey of `scenario` keeps a detection-limit map as it goes:
/// for `survey.stop = "detection"` or `planner.kind = "detection"`.
pub fn uses_detection_map(scenario: &Scenario) -> bool {
    scenario.survey.stop == StopRule::Detection
        || scenario.planner.kind != radloc_core::scenario::PlannerKindParam::Paper
}

/// Filter + visit counting + optional planner.
pub struct Engine {
    map: Map,
    filter: ParticleFilter,
    planner: Option<Box<dyn Planner>>,
    visits: Visits,
    /// Kept when the stop rule or the planner needs it.
    detection: Option<DetectionMap>,
    stop: StopRule,
    target: Real,
    /// `survey.detect_area`.
    area: Real,
    /// `survey.detect_white`: the map takes the check's white noise.
    detect_white: bool,
    /// The planner's last decision found no visit worth making.
    exhausted: bool,
    refine_cfg: RefineConfig,
    confirm: Confirm,
    /// The readings' check of the reported estimate (`filter.confirm_move`).
    confirmer: Option<Confirmer>,
}

impl Engine {
    /// A new engine for `scenario`, its filter drawing from `filter_rng`.
    pub fn new(scenario: &Scenario, filter_rng: RadRng, planner: Option<Box<dyn Planner>>) -> Self {
        let map = Map::from_scenario(scenario);
        let visits = Visits::new(map.cells.len(), scenario.survey.min_samples_per_cell);
        Self {
            filter: ParticleFilter::new(FilterConfig::from_scenario(scenario), filter_rng),
            map,
            planner,
            visits,
            detection: uses_detection_map(scenario).then(|| {
                let mut m = DetectionMap::new(DetectionConfig::from_scenario(scenario));
                // The stop and the detection planner ask only whether a
                // point is below the target's information.
                m.settle_at(scenario.survey.detect_intensity);
                m
            }),
            stop: scenario.survey.stop,
            target: scenario.survey.detect_intensity,
            area: scenario.survey.detect_area,
            detect_white: scenario.survey.detect_white,
            exhausted: false,
            refine_cfg: RefineConfig::from_scenario(scenario),
            confirm: Confirm::default(),
            confirmer: ConfirmConfig::from_scenario(scenario).map(Confirmer::new),
        }
    }

    /// Sources of the last check refinement not yet looked at from close by.
    pub fn unchecked_candidates(&self) -> Vec<Point> {
        self.confirm
            .candidates
            .iter()
            .filter(|c| !c.1)
            .map(|c| c.0)
            .collect()
    }

    /// The refinement of `measurements` from `last` when the detection
    /// stop's check has already made it: its last check ran on exactly
    /// these measurements from exactly this estimate (the survey stopped
    /// right after it). `None` when it must be computed. The caller's
    /// scenario must be the engine's (its refinement settings are used).
    pub fn check_refinement_of(
        &self,
        measurements: &[Measurement],
        last: &Estimate,
    ) -> Option<Option<Refined>> {
        let c = &self.confirm;
        let f = c.last_fit.as_ref()?;
        let same = f.n == measurements.len()
            && c.measurements[..f.n] == *measurements
            && f.background.to_bits() == last.background.to_bits()
            && f.starts == last.as_sources();
        same.then(|| f.refined.clone())
    }

    /// Refinements run by the detection stop's check so far.
    pub fn check_refinements(&self) -> usize {
        self.confirm.refinements
    }

    /// The detection stop's check after measurement `z` (see [`Confirm`]).
    fn detection_done(&mut self, z: &Measurement, estimate: &Estimate, map_done: bool) -> bool {
        let c = &mut self.confirm;
        c.measurements.push(*z);
        let n = c.measurements.len();
        let mut newly = false;
        for cand in c.candidates.iter_mut().filter(|c| !c.1) {
            if cand.0.dist(z.position()) <= CHECK_RADIUS {
                cand.1 = true;
                newly = true;
            }
        }
        if c.candidates.iter().any(|c| !c.1) {
            c.chasing += 1;
            if c.chasing > CHECK_PATIENCE {
                // Give up on the nearest unchecked one.
                if let Some(cand) = c
                    .candidates
                    .iter_mut()
                    .filter(|c| !c.1)
                    .min_by(|a, b| a.0.dist(z.position()).total_cmp(&b.0.dist(z.position())))
                {
                    cand.1 = true;
                    newly = true;
                    c.abandoned.push(cand.0);
                }
            }
        }
        if newly {
            c.checked_at = n;
            c.chasing = 0;
        }
        if !map_done {
            return false;
        }
        let all_checked = c.candidates.iter().all(|c| c.1);
        let stale = c.refined_at.is_none_or(|r| r < c.checked_at);
        if all_checked && stale {
            let starts = estimate.as_sources();
            c.refinements += 1;
            c.refined_at = Some(n);
            let refined = refine(
                &self.refine_cfg,
                &c.measurements,
                estimate.background,
                &starts,
            );
            let found: Vec<(Point, Real)> = refined
                .as_ref()
                .map(|r| {
                    r.valid_sources()
                        .map(|s| (Point::new(s.x, s.y), s.sd_x.max(s.sd_y)))
                        .collect()
                })
                .unwrap_or_default();
            c.last_fit = Some(CheckFit {
                n,
                background: estimate.background,
                starts,
                refined,
            });
            let previous = std::mem::take(&mut c.previous);
            c.candidates = found
                .iter()
                .map(|&(p, sd)| {
                    let near = c
                        .measurements
                        .iter()
                        .any(|m| m.position().dist(p) <= CHECK_RADIUS);
                    let settled =
                        sd <= SETTLED_SD || previous.iter().any(|q| q.dist(p) <= STABLE_SHIFT);
                    // One given up on before is not chased again.
                    let abandoned = c.abandoned.iter().any(|q| q.dist(p) <= CHECK_RADIUS);
                    (p, (near && settled) || abandoned)
                })
                .collect();
            c.previous = found.iter().map(|f| f.0).collect();
            // A fit that keeps moving a source (a spurious one near the
            // boundary, say) is not chased for ever.
            if c.refinements >= MAX_CHECK_REFINEMENTS {
                for cand in &mut c.candidates {
                    cand.1 = true;
                }
            }
            c.chasing = 0;
            // The engine's map stays the local approximation of its
            // readings, without white noise unless `survey.detect_white`:
            // fast, and optimistic where points are seen only from afar
            // (docs/detection.md). The final map is the statement.
            return c.candidates.iter().all(|c| c.1);
        }
        all_checked && !stale
    }

    /// The detection-limit map of the measurements so far, when kept
    /// ([`uses_detection_map`]).
    pub fn detection(&self) -> Option<&DetectionMap> {
        self.detection.as_ref()
    }

    pub fn map(&self) -> &Map {
        &self.map
    }

    pub fn filter(&self) -> &ParticleFilter {
        &self.filter
    }

    pub fn visits(&self) -> &Visits {
        &self.visits
    }

    /// The check the reported estimate gets, if any.
    pub fn confirm_config(&self) -> Option<ConfirmConfig> {
        self.confirmer.as_ref().map(|c| *c.config())
    }

    /// The filter's own estimate now, when the reported one is checked by
    /// the readings (None: the reported one is the filter's): what the
    /// refinement at the end starts from.
    pub fn own_estimate(&self) -> Option<Estimate> {
        self.confirmer.as_ref().map(|_| self.filter.peek_estimate())
    }

    pub fn planner_name(&self) -> Option<&str> {
        self.planner.as_deref().map(|p| p.name())
    }

    /// Whether the estimate of an iteration may be computed apart from
    /// the steps ([`Engine::step_filter`]): nothing in the engine depends
    /// on it (no planner, no detection-limit map, the cells stop rule).
    pub fn estimates_apart(&self) -> bool {
        self.planner.is_none() && self.detection.is_none() && self.stop == StopRule::Cells
    }

    /// [`Engine::step`] without the estimate, for an engine with
    /// [`Engine::estimates_apart`]: the filter's step and the visit.
    /// [`Engine::outcome_of`] completes the outcome once the estimate of
    /// this iteration is known.
    pub fn step_filter(&mut self, z: &Measurement) -> Result<StepApart, FilterError> {
        debug_assert!(self.estimates_apart());
        let info = self.filter.step(z)?;
        let cell = self.map.cells.free_cell_of(z.position());
        self.visits.record(cell);
        Ok(StepApart {
            info,
            cell,
            all_visited: self.visits.all_visited(),
        })
    }

    /// The outcome [`Engine::step`] would have given, from the part of
    /// [`Engine::step_filter`] and the iteration's estimate.
    pub fn outcome_of(step: StepApart, estimate: Estimate) -> Outcome {
        Outcome {
            info: step.info,
            estimate,
            cell: step.cell,
            decision: None,
            all_visited: step.all_visited,
            points_above_target: 0,
            done: step.all_visited,
        }
    }

    /// One iteration with measurement `z` taken at `pose`.
    pub fn step(&mut self, z: &Measurement, pose: Pose) -> Result<Outcome, FilterError> {
        let info = self.filter.step(z)?;
        let cell = self.map.cells.free_cell_of(z.position());
        self.visits.record(cell);
        let estimate = self.filter.estimate();
        let height = self.map.detector.height;
        let found = estimate.found_positions();
        let (mut points_above_target, mut kept) = (0, 0);
        if let Some(det) = self.detection.as_mut() {
            det.add(z.position(), estimate.predicted_rate(z.position(), height));
            (points_above_target, kept) = det.above_and_kept(self.target, &found);
        }
        let all_visited = self.visits.all_visited();
        let done = match self.stop {
            StopRule::Cells => all_visited,
            StopRule::Detection => {
                // At the target, or nothing the planner can reach would
                // lower the map any more.
                let at = self.exhausted
                    || (self.detection.is_some()
                        && DetectionMap::area_met(points_above_target, kept, self.area));
                self.detection_done(z, &estimate, at)
            }
        };
        let investigate = self.unchecked_candidates();
        let decision = self.planner.as_mut().map(|p| {
            p.decide(&World {
                map: &self.map,
                filter: &self.filter,
                estimate: &estimate,
                step: &info,
                pose,
                visits: &self.visits,
                detection: self.detection.as_ref(),
                investigate: &investigate,
            })
        });
        self.exhausted = decision.as_ref().is_some_and(|d| d.exhausted);
        // What the engine decided by is the filter's estimate; what it
        // reports is that estimate checked against the readings.
        let mut estimate = estimate;
        if let Some(c) = self.confirmer.as_mut() {
            c.push(z);
            c.confirm(&mut estimate);
            // The next readings enter the map with the white noise the
            // check now estimates (those before keep theirs).
            if self.detect_white
                && let Some(det) = self.detection.as_mut()
            {
                det.set_white_variance(c.white_variance());
            }
        }
        Ok(Outcome {
            info,
            estimate,
            cell,
            decision,
            all_visited,
            points_above_target,
            done,
        })
    }
}
