//! What a planner sees and what it answers. A planner is a component with
//! one job: choose the next motion command from the filter's state and the
//! map ([`Planner::decide`]). The survey engine owns the loop.

use radloc_core::geometry::{CellGrid, Region};
use radloc_core::math::{Point, Pose, Real};
use radloc_core::scenario::{DetectorParams, PlannerParams, RobotParams, Scenario, SurveyParams};
use radloc_filter::{DetectionMap, Estimate, ParticleFilter, StepInfo};
use serde::{Deserialize, Serialize};

/// The static map and parameters shared by all planners of a survey.
#[derive(Debug, Clone)]
pub struct Map {
    pub region: Region,
    pub cells: CellGrid,
    pub planner: PlannerParams,
    pub robot: RobotParams,
    pub detector: DetectorParams,
    pub survey: SurveyParams,
}

impl Map {
    pub fn from_scenario(s: &Scenario) -> Self {
        Self {
            region: s.region.clone(),
            cells: s.cells(),
            planner: s.planner,
            robot: s.robot.clone(),
            detector: s.detector,
            survey: s.survey,
        }
    }
}

/// Samples taken per free cell (algorithm.md §4, §5.1).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Visits {
    counts: Vec<usize>,
    min_samples: usize,
    visited: usize,
}

impl Visits {
    pub fn new(cells: usize, min_samples: usize) -> Self {
        Self {
            counts: vec![0; cells],
            min_samples,
            visited: 0,
        }
    }

    /// Counts a sample in free cell `cell` (None: outside every free cell).
    pub fn record(&mut self, cell: Option<usize>) {
        if let Some(k) = cell {
            self.counts[k] += 1;
            if self.counts[k] == self.min_samples {
                self.visited += 1;
            }
        }
    }

    /// A cell is visited when it holds at least s_min samples.
    pub fn is_visited(&self, cell: usize) -> bool {
        self.counts[cell] >= self.min_samples
    }

    pub fn all_visited(&self) -> bool {
        self.visited == self.counts.len()
    }

    pub fn visited_count(&self) -> usize {
        self.visited
    }

    pub fn counts(&self) -> &[usize] {
        &self.counts
    }

    pub fn min_samples(&self) -> usize {
        self.min_samples
    }
}

/// A velocity command for the next sample period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// Linear velocity (m/s).
    pub v: Real,
    /// Angular velocity (rad/s).
    pub omega: Real,
}

/// Which rule chose a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Entropy-based local planner (§5.4).
    Local,
    /// Curiosity-based global planner (§5.5).
    Global,
    /// A pre-planned systematic survey (§6).
    Systematic,
}

impl Mode {
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Local => "local",
            Mode::Global => "global",
            Mode::Systematic => "systematic",
        }
    }
}

/// A planner's answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    pub command: Command,
    pub mode: Mode,
    /// True when no forward action was feasible and the robot turns in place.
    pub turn_in_place: bool,
    /// The global planner's sub-goal cell, when it has one.
    pub subgoal: Option<usize>,
    /// The detection planner finds no visit that would lower the
    /// detection-limit map any more.
    #[serde(default)]
    pub exhausted: bool,
}

/// Everything a planner may look at for one decision.
pub struct World<'a> {
    pub map: &'a Map,
    pub filter: &'a ParticleFilter,
    pub estimate: &'a Estimate,
    /// The filter's report on the measurement just taken.
    pub step: &'a StepInfo,
    /// The robot's pose where the measurement was taken.
    pub pose: Pose,
    pub visits: &'a Visits,
    /// The detection-limit map of the measurements so far, when kept.
    pub detection: Option<&'a DetectionMap>,
    /// Candidate sources to look at from close by before the survey may
    /// end (`survey.stop = "detection"`); empty otherwise.
    pub investigate: &'a [Point],
}

/// A planner: chooses the next command.
pub trait Planner: Send {
    /// A short name for reports ("active", ...).
    fn name(&self) -> &str;

    /// The command for the next sample period.
    fn decide(&mut self, world: &World<'_>) -> Decision;
}

/// Position of a free cell's centre.
pub fn cell_centre(map: &Map, cell: usize) -> Point {
    map.cells.centres()[cell]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn visits_count_to_s_min() {
        let mut v = Visits::new(2, 3);
        v.record(Some(0));
        v.record(Some(0));
        v.record(None);
        assert!(!v.is_visited(0));
        v.record(Some(0));
        assert!(v.is_visited(0));
        v.record(Some(0));
        assert_eq!(v.visited_count(), 1);
        assert!(!v.all_visited());
        for _ in 0..3 {
            v.record(Some(1));
        }
        assert!(v.all_visited());
    }
}
