//! The Monte Carlo study of the paper's Table 2 (algorithm.md §8).
//!
//! A study is a fixed, ordered list of jobs (series × index); every job has
//! its own seeds derived from (study seed, job), so the results do not
//! depend on the number of threads, on sharding or on resuming. Finished
//! runs are appended to `runs.jsonl` as they finish; the table is computed
//! from the runs sorted in job order.

use crate::metrics::RunMetrics;
use crate::survey::{
    ActiveOptions, NoObserver, PlannerKind, RunSeed, SurveyRun, replay, reversed, run_active,
    simulate_systematic,
};
use radloc_core::math::Real;
use radloc_core::measurement::Measurement;
use radloc_core::scenario::Scenario;
use radloc_filter::FilterError;
use radloc_planner::{Map, Planner};
use serde::{Deserialize, Serialize};

/// A series of runs: one planner, with or without sources.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
pub struct Series {
    pub planner: PlannerKind,
    pub no_sources: bool,
}

impl Series {
    pub fn name(&self) -> String {
        if self.no_sources {
            format!("{} (no sources)", self.planner.as_str())
        } else {
            self.planner.as_str().to_string()
        }
    }

    fn namespace(&self) -> u64 {
        let p = match self.planner {
            PlannerKind::Active => 0,
            PlannerKind::Systematic => 1,
            PlannerKind::SystematicReversed => 2,
        };
        (p + if self.no_sources { 3 } else { 0 }) * 1_000_000
    }
}

/// One run of a study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
pub struct Job {
    pub series: Series,
    pub index: usize,
}

impl Job {
    /// The run's seeds.
    pub fn seed(&self, study_seed: u64) -> RunSeed {
        RunSeed {
            seed: study_seed,
            run: self.series.namespace() + self.index as u64,
        }
    }
}

/// Most runs a study may hold in all: every run's errors per iteration are
/// kept in memory for the table (about 15 kB a run on the reference site).
pub const MAX_RUNS: usize = 100_000;

/// The study's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudySpec {
    pub seed: u64,
    /// Active runs.
    pub runs: usize,
    /// Runs of each systematic order (default runs / 5).
    pub systematic_runs: usize,
    /// Runs of each no-source series (default runs / 5).
    pub no_source_runs: usize,
    pub planners: Vec<PlannerKind>,
    /// Fresh measurement noise per systematic run instead of one dataset.
    pub fresh_noise: bool,
    /// The scenario's name.
    pub scenario: String,
    /// The scenario file, as an absolute path ("" for the built-in
    /// reference site), so that a study resumes from any directory.
    pub scenario_file: String,
    pub overrides: Vec<String>,
    /// [`Scenario::digest`] of the scenario the study began on (empty in
    /// studies written before it was kept): a resume on an edited
    /// scenario is refused.
    #[serde(default)]
    pub scenario_digest: String,
}

impl StudySpec {
    /// The paper's protocol scaled to `runs` active runs.
    pub fn paper(seed: u64, runs: usize) -> Self {
        Self {
            seed,
            runs,
            systematic_runs: (runs / 5).max(1),
            no_source_runs: (runs / 5).max(1),
            planners: vec![
                PlannerKind::Active,
                PlannerKind::Systematic,
                PlannerKind::SystematicReversed,
            ],
            fresh_noise: false,
            scenario: String::new(),
            scenario_file: String::new(),
            overrides: Vec::new(),
            scenario_digest: String::new(),
        }
    }

    /// Records which scenario the study runs on: its name, its file (made
    /// absolute) and its digest.
    pub fn set_scenario(&mut self, scenario: &Scenario, file: Option<&std::path::Path>) {
        self.scenario = scenario.name.clone();
        self.scenario_file = file
            .map(|p| {
                std::path::absolute(p)
                    .unwrap_or_else(|_| p.to_path_buf())
                    .display()
                    .to_string()
            })
            .unwrap_or_default();
        self.scenario_digest = scenario.digest();
    }

    /// Whether `other` describes the same study: every setting equal, and
    /// the same scenario. When both know the scenario's digest, the digest
    /// decides and the file's path may differ (shards started from other
    /// directories, a scenario moved since).
    pub fn same_study(&self, other: &StudySpec) -> bool {
        if self.scenario_digest.is_empty() || other.scenario_digest.is_empty() {
            return self == other;
        }
        let strip = |s: &StudySpec| StudySpec {
            scenario_file: String::new(),
            ..s.clone()
        };
        strip(self) == strip(other)
    }

    /// How many runs the study holds, computed without listing them (for
    /// checking a size before anything is allocated); saturates.
    pub fn job_count(&self) -> usize {
        let mut n = 0usize;
        for &planner in &self.planners {
            let with = match planner {
                PlannerKind::Active => self.runs,
                _ => self.systematic_runs,
            };
            n = n.saturating_add(with).saturating_add(self.no_source_runs);
        }
        n
    }

    /// The scenario file ("" for the built-in one).
    pub fn scenario_path(&self) -> &str {
        &self.scenario_file
    }

    /// Every job, in the study's fixed order.
    pub fn jobs(&self) -> Vec<Job> {
        let mut out = Vec::new();
        for &no_sources in &[false, true] {
            for &planner in &self.planners {
                let n = match (planner, no_sources) {
                    (PlannerKind::Active, false) => self.runs,
                    (_, false) => self.systematic_runs,
                    (_, true) => self.no_source_runs,
                };
                let series = Series {
                    planner,
                    no_sources,
                };
                out.extend((0..n).map(|index| Job { series, index }));
            }
        }
        out
    }

    /// The jobs of shard `k` (1-based) of `n`.
    pub fn shard(&self, k: usize, n: usize) -> Vec<Job> {
        self.jobs()
            .into_iter()
            .enumerate()
            .filter(|(i, _)| i % n == k - 1)
            .map(|(_, j)| j)
            .collect()
    }
}

/// What a study keeps of one run (one line of `runs.jsonl`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub job: Job,
    pub run_seed: u64,
    pub start_vertex: Option<usize>,
    pub iterations: usize,
    pub capped: bool,
    pub completed: bool,
    pub final_expected_count: Real,
    pub safety_violations: usize,
    pub metrics: RunMetrics,
    /// Per iteration, per source: the error when localized.
    pub errors_by_iteration: Vec<Vec<Option<Real>>>,
    /// Per iteration: the number of false positives.
    pub false_positives_by_iteration: Vec<usize>,
    pub wall_time_s: Real,
}

impl RunRecord {
    pub fn of(job: Job, run: &SurveyRun) -> Self {
        Self {
            job,
            run_seed: run.run,
            start_vertex: run.start_vertex,
            iterations: run.iterations(),
            capped: run.capped,
            completed: run.completed,
            final_expected_count: run.records.last().map(|r| r.expected_count).unwrap_or(0.0),
            safety_violations: run.safety_violations,
            metrics: run.metrics(),
            errors_by_iteration: run.scores.iter().map(|s| s.errors.clone()).collect(),
            false_positives_by_iteration: run.scores.iter().map(|s| s.false_positives).collect(),
            wall_time_s: run.wall_time_s,
        }
    }
}

/// The shared, pre-simulated systematic datasets of a study.
pub struct Datasets {
    with_sources: Vec<Measurement>,
    no_sources: Vec<Measurement>,
}

impl Datasets {
    /// The one systematic dataset with and without sources (study seed).
    pub fn new(scenario: &Scenario, seed: u64) -> Self {
        Self {
            with_sources: simulate_systematic(
                scenario,
                RunSeed {
                    seed,
                    run: 9_000_000,
                },
                false,
            ),
            no_sources: simulate_systematic(
                scenario,
                RunSeed {
                    seed,
                    run: 9_000_001,
                },
                true,
            ),
        }
    }
}

/// Makes a fresh planner for an active run.
pub type PlannerFactory<'a> = &'a (dyn Fn(&Map) -> Box<dyn Planner> + Sync);

/// Runs one job.
pub fn run_job(
    scenario: &Scenario,
    spec: &StudySpec,
    data: &Datasets,
    planner: PlannerFactory<'_>,
    job: Job,
) -> Result<RunRecord, FilterError> {
    let seed = job.seed(spec.seed);
    let ns = job.series.no_sources;
    let run = match job.series.planner {
        PlannerKind::Active => {
            let opts = ActiveOptions {
                seed,
                no_sources: ns,
                start_vertex: None,
            };
            run_active(
                scenario,
                &opts,
                planner(&Map::from_scenario(scenario)),
                &mut NoObserver,
            )?
        }
        kind => {
            let base = if spec.fresh_noise {
                simulate_systematic(scenario, seed, ns)
            } else if ns {
                data.no_sources.clone()
            } else {
                data.with_sources.clone()
            };
            let ms = if kind == PlannerKind::SystematicReversed {
                reversed(&base)
            } else {
                base
            };
            replay(scenario, ms, seed, kind, ns, &mut NoObserver)?
        }
    };
    Ok(RunRecord::of(job, &run))
}

/// Mean and (sample) standard deviation; `None` for no values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanSd {
    pub mean: Real,
    pub sd: Real,
    pub n: usize,
}

pub fn mean_sd(v: &[Real]) -> Option<MeanSd> {
    if v.is_empty() {
        return None;
    }
    let n = v.len() as Real;
    let mean = v.iter().sum::<Real>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - mean) * (x - mean)).sum::<Real>() / (n - 1.0)
    } else {
        0.0
    };
    Some(MeanSd {
        mean,
        sd: var.sqrt(),
        n: v.len(),
    })
}

/// Table 2 figures of one source in one series.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceStats {
    pub label: String,
    /// % of runs localizing it at least once.
    pub localized_pct: Real,
    /// % of runs localizing it at the final iteration.
    pub localized_at_end_pct: Real,
    /// Over the runs that localized it.
    pub first_localizing_iteration: Option<MeanSd>,
    /// % of localizing iterations, over the runs that localized it.
    pub localizing_iterations_pct: Option<MeanSd>,
    /// Pooled over every localizing (run, iteration).
    pub error_m: Option<MeanSd>,
    /// Mean ± sd of the final-iteration error over the runs localized at the end.
    pub final_error_m: Option<MeanSd>,
    /// % of all runs whose final estimate's intensity is within
    /// [`INTENSITY_TOLERANCE`] of the truth.
    #[serde(default)]
    pub intensity_within_pct: Real,
}

/// Relative intensity error under which a final intensity counts as right.
pub const INTENSITY_TOLERANCE: Real = 0.15;
/// Background error (cps) under which a final background counts as right.
pub const BACKGROUND_TOLERANCE: Real = 40.0;

/// Table 2 figures of one series.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeriesStats {
    pub series: Series,
    pub name: String,
    pub runs: usize,
    pub total_iterations: Option<MeanSd>,
    pub capped_runs: usize,
    pub safety_violations: usize,
    /// False positives / valid hypotheses over all iterations, in %.
    pub false_positive_rate_pct: Real,
    /// Share of iterations with at least one false positive, in %.
    pub iterations_with_false_positive_pct: Real,
    pub duplicates: usize,
    pub sources: Vec<SourceStats>,
    /// Over the runs that localized every source.
    pub iterations_to_localize_all: Option<MeanSd>,
    pub runs_localizing_all: usize,
    /// E\[r\] at the final iteration.
    pub final_expected_count: Option<MeanSd>,
    /// % of runs whose final background is within [`BACKGROUND_TOLERANCE`]
    /// of the site's mean.
    #[serde(default)]
    pub background_within_pct: Real,
    /// Final false positives summed over the runs.
    #[serde(default)]
    pub final_false_positives: usize,
    /// The final detection-limit map: p95 (cps at 1 m) and % of the free
    /// area at or below the target, over the runs.
    #[serde(default)]
    pub detection_p95: Option<MeanSd>,
    #[serde(default)]
    pub detection_area_pct: Option<MeanSd>,
    /// With the refinement: the end of the same runs by the filter's own
    /// final estimate (the paper's method), when every run has it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub filter_end: Option<FilterEndStats>,
}

/// The end figures of a series by the filter's final estimate alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FilterEndStats {
    /// Per source: % of all runs localizing it at the end.
    pub localized_at_end_pct: Vec<Real>,
    /// Per source: % of all runs with the intensity within
    /// [`INTENSITY_TOLERANCE`].
    pub intensity_within_pct: Vec<Real>,
    /// % of runs with the background within [`BACKGROUND_TOLERANCE`].
    pub background_within_pct: Real,
    /// Final false positives summed over the runs.
    pub final_false_positives: usize,
}

/// [`FilterEndStats`] of `records`, when every one has a filter end.
fn filter_end_stats(records: &[&RunRecord], sources: usize) -> Option<FilterEndStats> {
    let ends: Vec<&crate::metrics::FilterEndMetrics> = records
        .iter()
        .map(|r| r.metrics.filter_end.as_ref())
        .collect::<Option<_>>()?;
    if ends.is_empty() {
        return None;
    }
    let pct = |k: usize| 100.0 * k as Real / ends.len() as Real;
    Some(FilterEndStats {
        localized_at_end_pct: (0..sources)
            .map(|j| {
                pct(ends
                    .iter()
                    .filter(|e| e.localized.get(j) == Some(&true))
                    .count())
            })
            .collect(),
        intensity_within_pct: (0..sources)
            .map(|j| {
                pct(ends
                    .iter()
                    .filter(|e| {
                        e.intensity_rel_errors
                            .get(j)
                            .copied()
                            .flatten()
                            .is_some_and(|x| x.abs() <= INTENSITY_TOLERANCE)
                    })
                    .count())
            })
            .collect(),
        background_within_pct: pct(ends
            .iter()
            .filter(|e| e.background_error.abs() <= BACKGROUND_TOLERANCE)
            .count()),
        final_false_positives: ends.iter().map(|e| e.false_positives).sum(),
    })
}

/// Aggregates the records of one series (in job order).
pub fn series_stats(series: Series, records: &[&RunRecord]) -> SeriesStats {
    let runs = records.len();
    let total: Vec<Real> = records.iter().map(|r| r.iterations as Real).collect();
    let fp: usize = records.iter().map(|r| r.metrics.false_positives).sum();
    let valid: usize = records.iter().map(|r| r.metrics.valid_hypotheses).sum();
    let fp_iters: usize = records
        .iter()
        .map(|r| r.metrics.iterations_with_false_positive)
        .sum();
    let iters: usize = records.iter().map(|r| r.iterations).sum();
    let labels: Vec<String> = records
        .first()
        .map(|r| r.metrics.sources.iter().map(|s| s.label.clone()).collect())
        .unwrap_or_default();
    let pct = |k: usize| {
        if runs > 0 {
            100.0 * k as Real / runs as Real
        } else {
            0.0
        }
    };
    let sources = labels
        .iter()
        .enumerate()
        .map(|(j, label)| {
            let ms: Vec<_> = records.iter().map(|r| &r.metrics.sources[j]).collect();
            let loc: Vec<_> = ms.iter().filter(|s| s.ever_localized).collect();
            let pooled: Vec<Real> = ms.iter().flat_map(|s| s.errors.iter().copied()).collect();
            SourceStats {
                label: label.clone(),
                localized_pct: pct(loc.len()),
                localized_at_end_pct: pct(ms.iter().filter(|s| s.localized_at_end).count()),
                first_localizing_iteration: mean_sd(
                    &loc.iter()
                        .filter_map(|s| s.first_localized_iteration.map(|v| v as Real))
                        .collect::<Vec<_>>(),
                ),
                localizing_iterations_pct: mean_sd(
                    &loc.iter()
                        .map(|s| 100.0 * s.localized_fraction)
                        .collect::<Vec<_>>(),
                ),
                error_m: mean_sd(&pooled),
                final_error_m: mean_sd(
                    &ms.iter()
                        .filter_map(|s| s.final_error_m)
                        .collect::<Vec<_>>(),
                ),
                intensity_within_pct: pct(records
                    .iter()
                    .filter(|r| {
                        r.metrics
                            .final_intensity_rel_errors
                            .get(j)
                            .copied()
                            .flatten()
                            .is_some_and(|e| e.abs() <= INTENSITY_TOLERANCE)
                    })
                    .count()),
            }
        })
        .collect();
    let all: Vec<Real> = records
        .iter()
        .filter_map(|r| r.metrics.iterations_to_localize_all.map(|v| v as Real))
        .collect();
    SeriesStats {
        series,
        name: series.name(),
        runs,
        total_iterations: mean_sd(&total),
        capped_runs: records
            .iter()
            .filter(|r| r.capped && r.job.series.planner == PlannerKind::Active)
            .count(),
        safety_violations: records.iter().map(|r| r.safety_violations).sum(),
        false_positive_rate_pct: if valid > 0 {
            100.0 * fp as Real / valid as Real
        } else {
            0.0
        },
        iterations_with_false_positive_pct: if iters > 0 {
            100.0 * fp_iters as Real / iters as Real
        } else {
            0.0
        },
        duplicates: records.iter().map(|r| r.metrics.duplicates).sum(),
        sources,
        runs_localizing_all: all.len(),
        iterations_to_localize_all: mean_sd(&all),
        final_expected_count: mean_sd(
            &records
                .iter()
                .map(|r| r.final_expected_count)
                .collect::<Vec<_>>(),
        ),
        background_within_pct: pct(records
            .iter()
            .filter(|r| {
                r.metrics
                    .final_background_error
                    .is_some_and(|e| e.abs() <= BACKGROUND_TOLERANCE)
            })
            .count()),
        final_false_positives: records
            .iter()
            .map(|r| r.metrics.final_false_positives)
            .sum(),
        detection_p95: mean_sd(
            &records
                .iter()
                .filter_map(|r| r.metrics.final_detection_p95)
                .collect::<Vec<_>>(),
        ),
        detection_area_pct: mean_sd(
            &records
                .iter()
                .filter_map(|r| r.metrics.final_detection_area.map(|a| 100.0 * a))
                .collect::<Vec<_>>(),
        ),
        filter_end: filter_end_stats(records, labels.len()),
    }
}

/// The whole table: one entry per series present, in series order.
pub fn study_stats(records: &[RunRecord]) -> Vec<SeriesStats> {
    let mut sorted: Vec<&RunRecord> = records.iter().collect();
    sorted.sort_by_key(|r| r.job);
    let mut series: Vec<Series> = sorted.iter().map(|r| r.job.series).collect();
    series.dedup();
    series
        .into_iter()
        .map(|s| {
            let rs: Vec<&RunRecord> = sorted
                .iter()
                .copied()
                .filter(|r| r.job.series == s)
                .collect();
            series_stats(s, &rs)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jobs_are_ordered_and_sharded_disjointly() {
        let spec = StudySpec::paper(1, 10);
        let jobs = spec.jobs();
        assert_eq!(jobs.len(), 10 + 2 + 2 + 3 * 2);
        let a = spec.shard(1, 3);
        let b = spec.shard(2, 3);
        let c = spec.shard(3, 3);
        assert_eq!(a.len() + b.len() + c.len(), jobs.len());
        let mut all: Vec<Job> = a.into_iter().chain(b).chain(c).collect();
        all.sort();
        let mut sorted = jobs.clone();
        sorted.sort();
        assert_eq!(all, sorted);
        let seeds: std::collections::HashSet<u64> = jobs.iter().map(|j| j.seed(1).run).collect();
        assert_eq!(seeds.len(), jobs.len(), "every job has its own seed");
    }

    #[test]
    fn mean_sd_by_hand() {
        let m = mean_sd(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!(m.mean, 2.5);
        assert!((m.sd - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!(mean_sd(&[]).is_none());
        assert_eq!(mean_sd(&[7.0]).unwrap().sd, 0.0);
    }
}
