//! The survey engine: one measurement in, the filter corrected (and
//! resampled), the estimate made, the visit counted and, when a planner is
//! attached, the next command chosen (algorithm.md §3.7). The simulator,
//! the replay of a recorded survey and the live robot mode all drive
//! [`Engine::step`]; none has its own copy of the loop.

use radloc_core::math::Pose;
use radloc_core::measurement::Measurement;
use radloc_core::rng::RadRng;
use radloc_core::scenario::Scenario;
use radloc_filter::{Estimate, FilterConfig, FilterError, ParticleFilter, StepInfo};
use radloc_planner::{Decision, Map, Planner, Visits, World};

/// The result of one step.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub info: StepInfo,
    pub estimate: Estimate,
    /// Free cell of the measurement, if any.
    pub cell: Option<usize>,
    /// The next command, when a planner is attached.
    pub decision: Option<Decision>,
    /// Every free cell visited after this step.
    pub all_visited: bool,
}

/// Filter + visit counting + optional planner.
pub struct Engine {
    map: Map,
    filter: ParticleFilter,
    planner: Option<Box<dyn Planner>>,
    visits: Visits,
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
        }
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

    pub fn planner_name(&self) -> Option<&str> {
        self.planner.as_deref().map(|p| p.name())
    }

    /// One iteration with measurement `z` taken at `pose`.
    pub fn step(&mut self, z: &Measurement, pose: Pose) -> Result<Outcome, FilterError> {
        let info = self.filter.step(z)?;
        let cell = self.map.cells.free_cell_of(z.position());
        self.visits.record(cell);
        let estimate = self.filter.estimate();
        let decision = self.planner.as_mut().map(|p| {
            p.decide(&World {
                map: &self.map,
                filter: &self.filter,
                estimate: &estimate,
                step: &info,
                pose,
                visits: &self.visits,
            })
        });
        Ok(Outcome {
            info,
            estimate,
            cell,
            decision,
            all_visited: self.visits.all_visited(),
        })
    }
}
