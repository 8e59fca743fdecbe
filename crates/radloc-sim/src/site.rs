//! The simulated site: true sources, the site's background field and the
//! detector (algorithm.md §7). Produces the reading at a pose.

use crate::detector::{no_source_reading, reading};
use crate::field::BackgroundField;
use radloc_core::math::{Point, Real};
use radloc_core::physics::{Source, expected_rate};
use radloc_core::rng::RadRng;
use radloc_core::scenario::{DetectorParams, Scenario};

/// What the simulated detector sees.
#[derive(Debug, Clone)]
pub struct SimulatedSite {
    sources: Vec<Source>,
    field: BackgroundField,
    detector: DetectorParams,
    /// The paper's no-source mode: every reading is N(mean, sigma²).
    no_sources: Option<(Real, Real)>,
}

impl SimulatedSite {
    /// The site of `scenario`; with `no_sources`, the paper's no-source mode.
    pub fn new(scenario: &Scenario, no_sources: bool) -> Self {
        Self {
            sources: scenario.true_sources(),
            field: BackgroundField::new(&scenario.background),
            detector: scenario.detector,
            no_sources: no_sources.then_some((
                scenario.background.no_source_mean,
                scenario.background.no_source_sigma,
            )),
        }
    }

    /// The true sources simulated (empty in no-source mode).
    pub fn sources(&self) -> &[Source] {
        if self.no_sources.is_some() {
            &[]
        } else {
            &self.sources
        }
    }

    /// True rate at `p` (background field + sources, eq. 6), no dead time.
    pub fn true_rate(&self, p: Point) -> Real {
        match self.no_sources {
            Some((mean, _)) => mean,
            None => expected_rate(
                p,
                self.field.rate_at(p),
                &self.sources,
                self.detector.height,
            ),
        }
    }

    /// One simulated reading (cps) at `p`.
    pub fn reading(&self, p: Point, rng: &mut RadRng) -> Real {
        match self.no_sources {
            Some((mean, sigma)) => no_source_reading(mean, sigma, rng),
            None => reading(self.true_rate(p), &self.detector, rng),
        }
    }
}
