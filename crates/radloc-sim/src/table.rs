//! `table.md`: the study's figures in the layout of the paper's Table 2,
//! with the paper's own figures beside ours.

use crate::study::{MeanSd, SeriesStats};
use crate::survey::PlannerKind;
use std::fmt::Write;

/// The paper's Table 2 (its real site and data), by planner.
pub struct PaperColumn {
    pub total_iterations: &'static str,
    pub fp_rate: &'static str,
    /// Per source S1..S3: localized %, first iteration, % localizing, error.
    pub sources: [[&'static str; 4]; 3],
    pub no_source_iterations: &'static str,
    pub no_source_fp: &'static str,
    pub no_source_count: &'static str,
}

pub fn paper_column(p: PlannerKind) -> PaperColumn {
    match p {
        PlannerKind::Active => PaperColumn {
            total_iterations: "271 ± 32",
            fp_rate: "4.8",
            sources: [
                ["99.8", "77 ± 38", "58 ± 18", "0.45 ± 0.29"],
                ["100.0", "51 ± 45", "74 ± 19", "0.39 ± 0.25"],
                ["62.8", "176 ± 65", "24 ± 17", "0.47 ± 0.34"],
            ],
            no_source_iterations: "216 ± 22",
            no_source_fp: "0.0",
            no_source_count: "1e-5 ± 3e-4",
        },
        PlannerKind::Systematic => PaperColumn {
            total_iterations: "437",
            fp_rate: "1.8",
            sources: [
                ["100.0", "64 ± 5", "75 ± 11", "0.33 ± 0.24"],
                ["100.0", "22 ± 3", "76 ± 16", "0.43 ± 0.19"],
                ["99.0", "301 ± 11", "30 ± 5", "0.38 ± 0.24"],
            ],
            no_source_iterations: "437",
            no_source_fp: "0.0",
            no_source_count: "0.012 ± 0.005",
        },
        PlannerKind::SystematicReversed => PaperColumn {
            total_iterations: "437",
            fp_rate: "9.0",
            sources: [
                ["100.0", "217 ± 31", "34 ± 9", "0.46 ± 0.37"],
                ["100.0", "311 ± 35", "26 ± 8", "0.48 ± 0.34"],
                ["100.0", "148 ± 4", "29 ± 11", "0.33 ± 0.29"],
            ],
            no_source_iterations: "437",
            no_source_fp: "0.0",
            no_source_count: "0.010 ± 0.003",
        },
    }
}

fn ms(v: &Option<MeanSd>, digits: usize) -> String {
    match v {
        Some(m) if m.n > 1 => format!("{:.*} ± {:.*}", digits, m.mean, digits, m.sd),
        Some(m) => format!("{:.*}", digits, m.mean),
        None => "–".into(),
    }
}

/// `v[j]` as a percentage, or a dash.
fn pct_at(v: &[radloc_core::math::Real], j: usize) -> String {
    v.get(j).map_or("–".into(), |p| format!("{p:.1}"))
}

fn sci(v: &Option<MeanSd>) -> String {
    match v {
        Some(m) => {
            if m.mean.abs() >= 0.01 || m.mean == 0.0 {
                format!("{:.3} ± {:.3}", m.mean, m.sd)
            } else {
                format!("{:.1e} ± {:.1e}", m.mean, m.sd)
            }
        }
        None => "–".into(),
    }
}

/// Renders the table. `with_paper` adds the paper's figures (meaningful on
/// the reference site, whose sources S1-S3 are the paper's).
pub fn render_table(stats: &[SeriesStats], with_paper: bool, title: &str) -> String {
    let main: Vec<&SeriesStats> = stats.iter().filter(|s| !s.series.no_sources).collect();
    let nos: Vec<&SeriesStats> = stats.iter().filter(|s| s.series.no_sources).collect();
    let planners: Vec<PlannerKind> = main.iter().map(|s| s.series.planner).collect();
    let find_nos = |p: PlannerKind| nos.iter().find(|s| s.series.planner == p).copied();
    let mut out = String::new();
    let _ = writeln!(out, "# {title}\n");
    // Header.
    let mut head = String::from("| | |");
    let mut rule = String::from("|---|---|");
    for p in &planners {
        let runs = main
            .iter()
            .find(|s| s.series.planner == *p)
            .map(|s| s.runs)
            .unwrap_or(0);
        let _ = write!(head, " {} (ours, {} runs) |", p.as_str(), runs);
        rule.push_str("---:|");
        if with_paper {
            let _ = write!(head, " {} (paper) |", p.as_str());
            rule.push_str("---:|");
        }
    }
    let _ = writeln!(out, "{head}\n{rule}");
    let row = |out: &mut String, a: &str, b: &str, cells: Vec<(String, String)>| {
        let mut line = format!("| {a} | {b} |");
        for (ours, paper) in cells {
            let _ = write!(line, " {ours} |");
            if with_paper {
                let _ = write!(line, " {paper} |");
            }
        }
        let _ = writeln!(out, "{line}");
    };
    let col = |f: &dyn Fn(&SeriesStats) -> String,
               g: &dyn Fn(&PaperColumn) -> String|
     -> Vec<(String, String)> {
        main.iter()
            .map(|s| (f(s), g(&paper_column(s.series.planner))))
            .collect()
    };
    row(
        &mut out,
        "Total iterations",
        "",
        col(&|s| ms(&s.total_iterations, 0), &|p| {
            p.total_iterations.into()
        }),
    );
    row(
        &mut out,
        "False positive rate (%)",
        "",
        col(&|s| format!("{:.1}", s.false_positive_rate_pct), &|p| {
            p.fp_rate.into()
        }),
    );
    row(
        &mut out,
        "Iterations with a false positive (%)",
        "",
        col(
            &|s| format!("{:.1}", s.iterations_with_false_positive_pct),
            &|_| "–".into(),
        ),
    );
    row(
        &mut out,
        "Duplicate hypotheses (count)",
        "",
        col(&|s| s.duplicates.to_string(), &|_| "–".into()),
    );
    let nsrc = main.first().map(|s| s.sources.len()).unwrap_or(0);
    for j in 0..nsrc {
        let label = main[0].sources[j].label.clone();
        let pj = j.min(2);
        let paper = |k: usize| -> Box<dyn Fn(&PaperColumn) -> String> {
            Box::new(move |p: &PaperColumn| {
                if j < 3 {
                    p.sources[pj][k].to_string()
                } else {
                    "–".into()
                }
            })
        };
        row(
            &mut out,
            &label,
            "Localized? (% of all runs)",
            col(
                &|s| format!("{:.1}", s.sources[j].localized_pct),
                &*paper(0),
            ),
        );
        row(
            &mut out,
            "",
            "Localized at the end (% of all runs)",
            col(
                &|s| format!("{:.1}", s.sources[j].localized_at_end_pct),
                &|_| "–".into(),
            ),
        );
        row(
            &mut out,
            "",
            "First localizing iteration",
            col(
                &|s| ms(&s.sources[j].first_localizing_iteration, 0),
                &*paper(1),
            ),
        );
        row(
            &mut out,
            "",
            "% of localizing iterations",
            col(
                &|s| ms(&s.sources[j].localizing_iterations_pct, 0),
                &*paper(2),
            ),
        );
        row(
            &mut out,
            "",
            "Localization error (m)",
            col(&|s| ms(&s.sources[j].error_m, 2), &*paper(3)),
        );
        row(
            &mut out,
            "",
            "Error at the end (m)",
            col(&|s| ms(&s.sources[j].final_error_m, 2), &|_| "–".into()),
        );
        row(
            &mut out,
            "",
            "Intensity at the end within 15 % (% of all runs)",
            col(
                &|s| format!("{:.1}", s.sources[j].intensity_within_pct),
                &|_| "–".into(),
            ),
        );
    }
    row(
        &mut out,
        "Background at the end within ±40 cps (% of runs)",
        "",
        col(&|s| format!("{:.1}", s.background_within_pct), &|_| {
            "–".into()
        }),
    );
    row(
        &mut out,
        "Detection limit at the end, p95 (cps at 1 m)",
        "",
        col(&|s| ms(&s.detection_p95, 0), &|_| "–".into()),
    );
    row(
        &mut out,
        "Free area at or below the target limit at the end (%)",
        "",
        col(&|s| ms(&s.detection_area_pct, 1), &|_| "–".into()),
    );
    row(
        &mut out,
        "False positives at the end (sum over runs)",
        "",
        col(&|s| s.final_false_positives.to_string(), &|_| "–".into()),
    );
    // With the refinement: the same surveys ended by the filter's own
    // estimate (`filter.method = "paper"`), side by side.
    if main.iter().any(|s| s.filter_end.is_some()) {
        let fe = |f: &dyn Fn(&crate::study::FilterEndStats) -> String| {
            col(&|s| s.filter_end.as_ref().map_or("–".into(), f), &|_| {
                "–".into()
            })
        };
        for j in 0..nsrc {
            let label = format!("{} (filter alone)", main[0].sources[j].label);
            row(
                &mut out,
                &label,
                "Localized at the end (% of all runs)",
                fe(&|f| pct_at(&f.localized_at_end_pct, j)),
            );
            row(
                &mut out,
                "",
                "Intensity at the end within 15 % (% of all runs)",
                fe(&|f| pct_at(&f.intensity_within_pct, j)),
            );
        }
        row(
            &mut out,
            "Background at the end within ±40 cps, filter alone (% of runs)",
            "",
            fe(&|f| format!("{:.1}", f.background_within_pct)),
        );
        row(
            &mut out,
            "False positives at the end, filter alone (sum over runs)",
            "",
            fe(&|f| f.final_false_positives.to_string()),
        );
    }
    row(
        &mut out,
        "Iterations to localize all sources",
        "",
        col(
            &|s| {
                format!(
                    "{} ({} runs)",
                    ms(&s.iterations_to_localize_all, 0),
                    s.runs_localizing_all
                )
            },
            &|_| "–".into(),
        ),
    );
    row(
        &mut out,
        "Capped runs / safety violations",
        "",
        col(
            &|s| format!("{} / {}", s.capped_runs, s.safety_violations),
            &|_| "–".into(),
        ),
    );
    if !nos.is_empty() {
        let cn = |f: &dyn Fn(&SeriesStats) -> String,
                  g: &dyn Fn(&PaperColumn) -> String|
         -> Vec<(String, String)> {
            planners
                .iter()
                .map(|&p| {
                    (
                        find_nos(p).map(f).unwrap_or_else(|| "–".into()),
                        g(&paper_column(p)),
                    )
                })
                .collect()
        };
        row(
            &mut out,
            "No sources",
            "Total iterations",
            cn(&|s| ms(&s.total_iterations, 0), &|p| {
                p.no_source_iterations.into()
            }),
        );
        row(
            &mut out,
            "",
            "False positive rate (%)",
            cn(&|s| format!("{:.1}", s.false_positive_rate_pct), &|p| {
                p.no_source_fp.into()
            }),
        );
        row(
            &mut out,
            "",
            "False positives at the end (sum over runs)",
            cn(&|s| s.final_false_positives.to_string(), &|_| "–".into()),
        );
        row(
            &mut out,
            "",
            "Estimated number of sources",
            cn(&|s| sci(&s.final_expected_count), &|p| {
                p.no_source_count.into()
            }),
        );
        row(
            &mut out,
            "",
            "Runs",
            cn(&|s| s.runs.to_string(), &|_| "–".into()),
        );
    }
    out
}
