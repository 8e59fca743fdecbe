//! `summary.json` of one survey (interface.md).

use crate::survey::SurveyRun;
use radloc_core::math::Real;
use radloc_filter::{DetectionSummary, EstimatedSource, Refined};
use serde::{Deserialize, Serialize};

/// One true source scored at the final iteration.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TruthSummary {
    pub label: String,
    pub x: Real,
    pub y: Real,
    /// Localized at the final iteration.
    pub localized: bool,
    /// Final-iteration error (m), when localized at the end.
    pub error_m: Option<Real>,
    pub ever_localized: bool,
    pub first_localized_iteration: Option<usize>,
    pub localized_fraction: Real,
}

/// Iterations per planner mode.
/// The particle filter's final estimate.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FilterEstimate {
    pub expected_source_count: Real,
    pub background: Real,
    pub sources: Vec<EstimatedSource>,
}

fn paper_method() -> String {
    "paper".into()
}

/// The refined sources in the filter estimate's shape (variances = sd²).
pub fn refined_as_estimated(r: &Refined) -> Vec<EstimatedSource> {
    r.sources
        .iter()
        .map(|s| EstimatedSource {
            x: s.x,
            y: s.y,
            intensity: s.intensity,
            var_x: s.sd_x * s.sd_x,
            var_y: s.sd_y * s.sd_y,
            valid: s.valid,
        })
        .collect()
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModeCount {
    pub mode: String,
    pub iterations: usize,
}

/// The machine-readable result of one survey.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    pub scenario: String,
    pub planner: String,
    pub seed: u64,
    pub iterations: usize,
    pub capped: bool,
    pub completed: bool,
    pub start_vertex: Option<usize>,
    pub no_sources: bool,
    pub expected_source_count: Real,
    pub estimated_background: Real,
    pub estimated_sources: Vec<EstimatedSource>,
    /// "paper" (the particle filter's final estimate) or "refined" (the
    /// batch fit of every measurement; `estimated_sources` and
    /// `estimated_background` are then the refined ones).
    #[serde(default = "paper_method")]
    pub method: String,
    /// The refinement with uncertainties (`method = "refined"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refined: Option<Refined>,
    /// The particle filter's own final estimate when it is not the one above.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub filter_estimate: Option<FilterEstimate>,
    /// The detection-limit map of every measurement under the final
    /// estimate: the weakest source (cps at 1 m) it would have revealed at
    /// `confidence`, over the free region.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detection_limit: Option<DetectionSummary>,
    /// The rule that ended an active survey ("cells" or "detection").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped_by: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth: Option<Vec<TruthSummary>>,
    /// False positives at the final iteration.
    pub false_positives: usize,
    /// Duplicates at the final iteration.
    pub duplicates: usize,
    /// False positives / valid hypotheses over all iterations.
    pub false_positive_rate: Real,
    pub iterations_to_localize_all: Option<usize>,
    pub modes: Vec<ModeCount>,
    pub count_fallbacks: usize,
    pub safety_violations: usize,
    pub free_cells: usize,
    pub visited_cells: usize,
    pub wall_time_s: Real,
    /// Where the measurements came from and which were used (`radloc
    /// localize`, `radloc online`); absent for a simulated survey.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input: Option<InputSummary>,
}

/// The measurements a survey was given and what became of them. Every
/// measurement row (CSV) or measurement line (record, live session) is
/// counted once: `rows` = `used` + `repeated` + the `skipped_*` counts.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputSummary {
    /// `csv`, `record` (a record of `radloc online`) or `online`.
    pub format: String,
    pub rows: usize,
    pub used: usize,
    /// Retransmissions of the last measurement used (answered again).
    pub repeated: usize,
    /// Poses outside the free region (outside the boundary, on it, or
    /// inside an obstacle).
    pub skipped_outside_region: usize,
    /// Rates below 0 or above what the detector can report.
    pub skipped_impossible_rate: usize,
    /// Times out of range, out of order, or jumping too far ahead.
    pub skipped_bad_time: usize,
    /// Anything else the filter refused.
    pub skipped_other: usize,
    /// A record's seed, scenario name and whether its scenario digest is
    /// this scenario's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recorded_seed: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recorded_scenario: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario_matches: Option<bool>,
}

impl InputSummary {
    /// Measurements not used (but repeats, which were used once).
    pub fn skipped(&self) -> usize {
        self.skipped_outside_region
            + self.skipped_impossible_rate
            + self.skipped_bad_time
            + self.skipped_other
    }
}

impl Summary {
    pub fn of(run: &SurveyRun, scenario_name: &str, positions: &[(Real, Real)]) -> Self {
        let m = run.metrics();
        let last = run.records.last();
        let truth = (!run.truth_labels.is_empty()).then(|| {
            m.sources
                .iter()
                .zip(positions)
                .map(|(s, &(x, y))| TruthSummary {
                    label: s.label.clone(),
                    x,
                    y,
                    localized: s.localized_at_end,
                    error_m: s.final_error_m,
                    ever_localized: s.ever_localized,
                    first_localized_iteration: s.first_localized_iteration,
                    localized_fraction: s.localized_fraction,
                })
                .collect()
        });
        Summary {
            scenario: scenario_name.into(),
            planner: run.planner.as_str().into(),
            seed: run.seed,
            iterations: run.iterations(),
            capped: run.capped,
            completed: run.completed,
            start_vertex: run.start_vertex,
            no_sources: run.no_sources,
            expected_source_count: last.map(|r| r.expected_count).unwrap_or(0.0),
            estimated_background: match &run.refined {
                Some(r) => r.background,
                None => last.map(|r| r.background).unwrap_or(0.0),
            },
            estimated_sources: match &run.refined {
                Some(r) => refined_as_estimated(r),
                None => last.map(|r| r.sources.clone()).unwrap_or_default(),
            },
            method: if run.refined.is_some() {
                "refined".into()
            } else {
                paper_method()
            },
            refined: run.refined.clone(),
            filter_estimate: run.refined.as_ref().and(last).map(|r| FilterEstimate {
                expected_source_count: r.expected_count,
                background: r.background,
                sources: r.sources.clone(),
            }),
            detection_limit: run.detection_limit.clone(),
            stopped_by: run.stopped_by.clone(),
            truth,
            false_positives: m.final_false_positives,
            duplicates: m.final_duplicates,
            false_positive_rate: if m.valid_hypotheses > 0 {
                m.false_positives as Real / m.valid_hypotheses as Real
            } else {
                0.0
            },
            iterations_to_localize_all: m.iterations_to_localize_all,
            modes: run
                .mode_counts()
                .into_iter()
                .map(|(mode, iterations)| ModeCount {
                    mode: mode.as_str().into(),
                    iterations,
                })
                .collect(),
            count_fallbacks: run.count_fallbacks,
            safety_violations: run.safety_violations,
            free_cells: run.visit_counts.len(),
            visited_cells: run
                .visit_counts
                .iter()
                .filter(|&&c| c >= run.min_samples)
                .count(),
            wall_time_s: run.wall_time_s,
            input: None,
        }
    }
}
