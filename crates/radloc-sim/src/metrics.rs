//! Evaluation against the truth (algorithm.md §8, the paper's Table 2).
//!
//! Per iteration: a source is *localized* when at least one valid
//! hypothesis lies within [`LOCALIZATION_RADIUS`] of it (its error is the
//! distance to the nearest one); a valid hypothesis with no source within
//! that radius is a *false positive*; a valid hypothesis within the radius
//! of a source that another valid hypothesis is nearer to, and nearest to
//! no source, is a *duplicate* (not a false positive, counted apart).

use radloc_core::math::{Point, Real};
use serde::{Deserialize, Serialize};

/// Radius (m) within which a valid hypothesis localizes a source.
pub const LOCALIZATION_RADIUS: Real = 1.5;

/// The score of one iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationScore {
    /// Per true source: the error (m) when localized.
    pub errors: Vec<Option<Real>>,
    pub valid: usize,
    pub false_positives: usize,
    pub duplicates: usize,
}

/// Scores the valid hypotheses `valid` against the true sources `truth`.
pub fn score_iteration(valid: &[Point], truth: &[Point], radius: Real) -> IterationScore {
    let errors: Vec<Option<Real>> = truth
        .iter()
        .map(|s| {
            valid
                .iter()
                .map(|h| h.dist(*s))
                .filter(|&d| d <= radius)
                .min_by(|a, b| a.total_cmp(b))
        })
        .collect();
    // The hypothesis nearest to each source (within the radius).
    let nearest: Vec<Option<usize>> = truth
        .iter()
        .map(|s| {
            (0..valid.len())
                .filter(|&k| valid[k].dist(*s) <= radius)
                .min_by(|&a, &b| {
                    valid[a]
                        .dist(*s)
                        .total_cmp(&valid[b].dist(*s))
                        .then(a.cmp(&b))
                })
        })
        .collect();
    let mut fp = 0;
    let mut dup = 0;
    for (k, h) in valid.iter().enumerate() {
        let near_any = truth.iter().any(|s| h.dist(*s) <= radius);
        if !near_any {
            fp += 1;
        } else if !nearest.contains(&Some(k)) {
            dup += 1;
        }
    }
    IterationScore {
        errors,
        valid: valid.len(),
        false_positives: fp,
        duplicates: dup,
    }
}

/// Per run and source (algorithm.md §8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceRunMetrics {
    pub label: String,
    pub ever_localized: bool,
    pub localized_at_end: bool,
    /// First localizing iteration (from 1).
    pub first_localized_iteration: Option<usize>,
    /// Localizing iterations / total iterations.
    pub localized_fraction: Real,
    /// Error at the final iteration, when localized there.
    pub final_error_m: Option<Real>,
    /// Errors of every localizing iteration.
    pub errors: Vec<Real>,
}

/// Per run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    pub iterations: usize,
    pub sources: Vec<SourceRunMetrics>,
    /// Σ over iterations of false positives.
    pub false_positives: usize,
    /// Σ over iterations of valid hypotheses.
    pub valid_hypotheses: usize,
    /// Iterations with at least one false positive.
    pub iterations_with_false_positive: usize,
    /// Σ over iterations of duplicates.
    pub duplicates: usize,
    /// First iteration at which every source has been localized at least once.
    pub iterations_to_localize_all: Option<usize>,
    /// False positives and duplicates at the final iteration.
    pub final_false_positives: usize,
    pub final_duplicates: usize,
    /// Per true source: relative intensity error of the final estimate,
    /// when localized at the end.
    #[serde(default)]
    pub final_intensity_rel_errors: Vec<Option<Real>>,
    /// Final estimated − true mean background (cps).
    #[serde(default)]
    pub final_background_error: Option<Real>,
    /// The final detection-limit map's p95 (cps at 1 m) and the fraction of
    /// the free area at or below `survey.detect_intensity`.
    #[serde(default)]
    pub final_detection_p95: Option<Real>,
    #[serde(default)]
    pub final_detection_area: Option<Real>,
    /// With the refinement: the end by the filter's own final estimate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub filter_end: Option<FilterEndMetrics>,
}

/// The end of a run by the filter's final estimate alone (the paper's
/// method at the end of the same survey), beside the refined end.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FilterEndMetrics {
    /// Per true source: localized at the final iteration.
    pub localized: Vec<bool>,
    /// Per true source: the relative intensity error, when localized.
    pub intensity_rel_errors: Vec<Option<Real>>,
    /// Estimated − true mean background (cps).
    pub background_error: Real,
    pub false_positives: usize,
}

/// Folds per-iteration scores (iteration 1 first) into run metrics.
pub fn run_metrics(labels: &[String], scores: &[IterationScore]) -> RunMetrics {
    ScoreFold::default().metrics(labels, scores)
}

/// The scores of a run's iterations folded as they come: what
/// [`run_metrics`] needs of them (sums, counts, each source's first
/// localizing iteration and its errors), without the scores themselves.
/// A long replay that keeps no history folds every score but the last.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ScoreFold {
    iterations: usize,
    /// Per true source: its localizing iterations' (first, count, errors).
    sources: Vec<SourceFold>,
    /// Whether the localizing iterations' errors are kept (they grow with
    /// the run), or only counted ([`ScoreFold::counting`]).
    only_count: bool,
    false_positives: usize,
    valid: usize,
    with_false_positive: usize,
    duplicates: usize,
    /// The last score folded (the final iteration's, when no tail follows).
    last: Option<IterationScore>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct SourceFold {
    first: Option<usize>,
    count: usize,
    errors: Vec<Real>,
}

impl ScoreFold {
    /// A fold that counts the localizing iterations without keeping their
    /// errors: its metrics have every figure but the sources' `errors`,
    /// which are empty, and its memory does not grow with the run.
    pub fn counting() -> Self {
        Self {
            only_count: true,
            ..Self::default()
        }
    }

    /// Folds the next iteration's score.
    pub fn push(&mut self, s: &IterationScore) {
        self.iterations += 1;
        if self.sources.len() < s.errors.len() {
            self.sources
                .resize_with(s.errors.len(), SourceFold::default);
        }
        for (f, e) in self.sources.iter_mut().zip(&s.errors) {
            if let Some(e) = *e {
                f.first.get_or_insert(self.iterations);
                f.count += 1;
                if !self.only_count {
                    f.errors.push(e);
                }
            }
        }
        self.false_positives += s.false_positives;
        self.valid += s.valid;
        self.with_false_positive += usize::from(s.false_positives > 0);
        self.duplicates += s.duplicates;
        match &mut self.last {
            Some(l) => l.clone_from(s),
            None => self.last = Some(s.clone()),
        }
    }

    /// The iterations folded.
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// The run metrics of the folded iterations followed by `tail` (the
    /// last of them gives the final-iteration figures). A
    /// [`ScoreFold::counting`] fold leaves every source's `errors` empty.
    pub fn metrics(&self, labels: &[String], tail: &[IterationScore]) -> RunMetrics {
        let mut all = self.clone();
        for s in tail {
            all.push(s);
        }
        let n = all.iterations;
        let last = all.last.as_ref();
        let none = SourceFold::default();
        let sources: Vec<SourceRunMetrics> = labels
            .iter()
            .enumerate()
            .map(|(j, label)| {
                let f = all.sources.get(j).unwrap_or(&none);
                let final_error = last.and_then(|s| s.errors.get(j).copied().flatten());
                SourceRunMetrics {
                    label: label.clone(),
                    ever_localized: f.count > 0,
                    localized_at_end: final_error.is_some(),
                    first_localized_iteration: f.first,
                    localized_fraction: if n > 0 {
                        f.count as Real / n as Real
                    } else {
                        0.0
                    },
                    final_error_m: final_error,
                    errors: f.errors.clone(),
                }
            })
            .collect();
        let all_found = if sources.iter().all(|s| s.ever_localized) {
            sources
                .iter()
                .map(|s| s.first_localized_iteration.unwrap_or(0))
                .max()
        } else {
            None
        };
        RunMetrics {
            iterations: n,
            iterations_to_localize_all: if labels.is_empty() { None } else { all_found },
            false_positives: all.false_positives,
            valid_hypotheses: all.valid,
            iterations_with_false_positive: all.with_false_positive,
            duplicates: all.duplicates,
            final_false_positives: last.map(|s| s.false_positives).unwrap_or(0),
            final_duplicates: last.map(|s| s.duplicates).unwrap_or(0),
            sources,
            final_intensity_rel_errors: Vec::new(),
            final_background_error: None,
            final_detection_p95: None,
            final_detection_area: None,
            filter_end: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn localized_from_3_to_7_of_10() {
        let truth = [Point::new(0.0, 0.0)];
        let errs = [0.5, 0.4, 0.3, 0.2, 0.1];
        let scores: Vec<IterationScore> = (1..=10)
            .map(|t| {
                let valid = if (3..=7).contains(&t) {
                    vec![Point::new(errs[t - 3], 0.0)]
                } else {
                    vec![]
                };
                score_iteration(&valid, &truth, LOCALIZATION_RADIUS)
            })
            .collect();
        let m = run_metrics(&["S1".into()], &scores);
        let s = &m.sources[0];
        assert_eq!(s.first_localized_iteration, Some(3));
        assert!((s.localized_fraction - 0.5).abs() < 1e-12);
        let mean: Real = s.errors.iter().sum::<Real>() / s.errors.len() as Real;
        assert!((mean - 0.3).abs() < 1e-12, "mean of the five errors");
        assert!(s.ever_localized && !s.localized_at_end);
        assert_eq!(s.final_error_m, None);
        assert_eq!(m.iterations_to_localize_all, Some(3));
    }

    #[test]
    fn a_fold_of_the_first_scores_gives_the_metrics_of_all() {
        // Two sources, one localized now and then, a false positive and a
        // duplicate here and there: folding any head of the scores and
        // passing the tail gives run_metrics of them all.
        let truth = [Point::new(0.0, 0.0), Point::new(10.0, 0.0)];
        let scores: Vec<IterationScore> = (0..12)
            .map(|t| {
                let mut valid = vec![Point::new(0.05 * t as Real, 0.0)];
                if t % 3 == 1 {
                    valid.push(Point::new(10.2, 0.1));
                }
                if t % 4 == 2 {
                    valid.push(Point::new(5.0, 5.0));
                }
                if t == 7 {
                    valid.push(Point::new(-0.9, 0.0));
                }
                score_iteration(&valid, &truth, LOCALIZATION_RADIUS)
            })
            .collect();
        let labels = ["S1".to_string(), "S2".to_string()];
        let all = run_metrics(&labels, &scores);
        assert_eq!(all.sources[1].first_localized_iteration, Some(2));
        assert_eq!(all.false_positives, 3);
        assert_eq!(all.duplicates, 1);
        assert_eq!(all.iterations_to_localize_all, Some(2));
        for split in 0..=scores.len() {
            let mut f = ScoreFold::default();
            for s in &scores[..split] {
                f.push(s);
            }
            assert_eq!(f.iterations(), split);
            assert_eq!(f.metrics(&labels, &scores[split..]), all, "split {split}");
            // Counting only: the same metrics but the errors' lists.
            let mut c = ScoreFold::counting();
            for s in &scores[..split] {
                c.push(s);
            }
            let mut bare = all.clone();
            for s in &mut bare.sources {
                s.errors.clear();
            }
            assert_eq!(c.metrics(&labels, &scores[split..]), bare, "split {split}");
        }
        // S2 is localized at t = 1, 4, 7, 10: 4 of 12 iterations.
        let c = ScoreFold::counting().metrics(&labels, &scores);
        assert!(c.sources.iter().all(|s| s.errors.is_empty()));
        assert!((c.sources[1].localized_fraction - 4.0 / 12.0).abs() < 1e-12);
        assert!(c.sources[1].ever_localized);
    }

    #[test]
    fn duplicate_is_not_a_false_positive() {
        let truth = [Point::new(0.0, 0.0), Point::new(10.0, 0.0)];
        let valid = [
            Point::new(0.2, 0.0),
            Point::new(-0.8, 0.0),
            Point::new(5.0, 5.0),
        ];
        let s = score_iteration(&valid, &truth, LOCALIZATION_RADIUS);
        assert_eq!(s.errors[0], Some(0.2));
        assert_eq!(s.errors[1], None);
        assert_eq!(s.duplicates, 1);
        assert_eq!(
            s.false_positives, 1,
            "only the hypothesis far from every source"
        );
        assert_eq!(s.valid, 3);
    }

    #[test]
    fn boundary_of_the_radius_counts() {
        let s = score_iteration(&[Point::new(1.5, 0.0)], &[Point::new(0.0, 0.0)], 1.5);
        assert_eq!(s.errors[0], Some(1.5));
        let s = score_iteration(&[Point::new(1.6, 0.0)], &[Point::new(0.0, 0.0)], 1.5);
        assert_eq!(s.errors[0], None);
        assert_eq!(s.false_positives, 1);
    }

    #[test]
    fn no_source_case() {
        let s = score_iteration(&[Point::new(1.0, 1.0)], &[], 1.5);
        assert_eq!(s.false_positives, 1);
        let m = run_metrics(&[], &[s]);
        assert_eq!(m.iterations_to_localize_all, None);
        assert_eq!(m.iterations_with_false_positive, 1);
    }
}
