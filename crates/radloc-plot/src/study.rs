//! Figures of a Monte Carlo study comparing planners: the error pattern (the
//! paper's Fig. 3: mean localization error per source and false-positive
//! occurrences against iteration) and a histogram of total iterations.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use radloc_core::Real;

use crate::axes::nice_step;
use crate::chart::{axis_height, axis_width, mesh, y_title};
use crate::error::DrawResult;
use crate::font::{Fonts, text};
use crate::legend::{Entry, draw_legend};
use crate::marks::{BLACK as K, ESTIMATE, Mark, MarkSizes};
use crate::progress::{ErrorSeries, draw_error_series, iteration_range, upper};
use crate::render::{Figure, write_figure};
use crate::{FigureOptions, PlotError, series_colour};

/// How false positives are counted at each iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FalsePositiveMeasure {
    /// The share of runs (0…1) with at least one false positive; drawn in %.
    #[default]
    Share,
    /// A number of runs (or of false positives).
    Count,
}

/// One planner's results over the runs of a study.
#[derive(Debug, Clone, Default)]
pub struct PlannerStudy {
    pub planner: String,
    /// Iterations at which the series below are given.
    pub iterations: Vec<usize>,
    /// Mean localization error (m) per true source, aligned with
    /// `iterations`; None where no run had localized it.
    pub mean_errors: Vec<ErrorSeries>,
    /// False positives at each iteration (see [`FalsePositiveMeasure`]).
    pub false_positives: Vec<Real>,
    /// Total iterations of each run (for the histogram).
    pub total_iterations: Vec<usize>,
}

/// What the study figures show.
#[derive(Debug, Clone, Default)]
pub struct StudyData {
    pub planners: Vec<PlannerStudy>,
    pub false_positive_measure: FalsePositiveMeasure,
    /// Title of the error pattern (default "Error pattern").
    pub title: Option<String>,
    /// Title of the histogram (default "Total iterations per survey").
    pub histogram_title: Option<String>,
}

impl StudyData {
    fn check(&self, need_series: bool) -> Result<(), PlotError> {
        if self.planners.is_empty() {
            return Err(PlotError::Data("study: no planners".into()));
        }
        if !need_series {
            return Ok(());
        }
        for p in &self.planners {
            let n = p.iterations.len();
            if p.false_positives.len() != n {
                return Err(PlotError::Data(format!(
                    "study: planner {}: {} false-positive values for {n} iterations",
                    p.planner,
                    p.false_positives.len()
                )));
            }
            for e in &p.mean_errors {
                if e.values.len() != n {
                    return Err(PlotError::Data(format!(
                        "study: planner {}: {} error values of {} for {n} iterations",
                        p.planner,
                        e.values.len(),
                        e.label
                    )));
                }
            }
        }
        Ok(())
    }
}

/// Draws the error pattern (one row per planner: mean error per source,
/// false positives) into `stem.png` / `stem.svg`. All panels share the
/// iteration axis; the error panels share their y range.
pub fn draw_error_pattern(
    data: &StudyData,
    path_stem: &Path,
    opts: &FigureOptions,
) -> Result<Vec<PathBuf>, PlotError> {
    data.check(true)?;
    let fig = ErrorPattern {
        d: data,
        fonts: Fonts::new(opts.width, opts.height, opts.font_scale),
        size: (opts.width, opts.height),
    };
    write_figure(&fig, path_stem, opts)
}

/// Draws a histogram of the total iterations of the runs, bars of the
/// planners side by side, with each planner's mean as a dashed line.
pub fn draw_iteration_histogram(
    data: &StudyData,
    path_stem: &Path,
    opts: &FigureOptions,
) -> Result<Vec<PathBuf>, PlotError> {
    data.check(false)?;
    if data.planners.iter().all(|p| p.total_iterations.is_empty()) {
        return Err(PlotError::Data("study: no runs for the histogram".into()));
    }
    let fig = Histogram {
        d: data,
        fonts: Fonts::new(opts.width, opts.height, opts.font_scale),
        size: (opts.width, opts.height),
    };
    write_figure(&fig, path_stem, opts)
}

struct ErrorPattern<'a> {
    d: &'a StudyData,
    fonts: Fonts,
    size: (u32, u32),
}

impl Figure for ErrorPattern<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        let (d, f) = (self.d, &self.fonts);
        let (w, h) = (self.size.0 as i32, self.size.1 as i32);
        let z = MarkSizes::new(f.s);
        let title_h = (f.title * 1.9) as i32;
        let legend_h = (f.legend * 1.7 + f.px(10.0)) as i32;
        let n = d.planners.len() as i32;
        let rows_h = h - title_h - legend_h;
        let all_its: Vec<usize> = d
            .planners
            .iter()
            .flat_map(|p| p.iterations.iter().copied())
            .collect();
        let (x0, x1) = iteration_range(&all_its);
        let e_max = d
            .planners
            .iter()
            .flat_map(|p| p.mean_errors.iter())
            .flat_map(|e| e.values.iter().flatten().copied())
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let ye = upper(e_max.max(0.5));
        let share = d.false_positive_measure == FalsePositiveMeasure::Share;
        let scale = if share { 100.0 } else { 1.0 };
        let fp_max = d
            .planners
            .iter()
            .flat_map(|p| p.false_positives.iter().copied())
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max)
            * scale;
        let yf = if share {
            upper(fp_max.max(5.0)).min(100.0)
        } else {
            upper(fp_max.max(1.0))
        };
        let fp_desc = if share {
            "runs with a FP (%)"
        } else {
            "false positives"
        };
        let max_sources = d
            .planners
            .iter()
            .map(|p| p.mean_errors.len())
            .max()
            .unwrap_or(0);

        crate::site::title(
            root,
            d.title.as_deref().unwrap_or("Error pattern"),
            w / 2,
            (f.title * 0.9) as i32,
            f,
        )?;
        let body = root.clone().shrink((0, title_h), (w, rows_h));
        let cells = body.split_evenly((n as usize, 2));
        let left = axis_width(f);
        let axis_h = axis_height(f);
        let cap = text(f.label);
        for (r, p) in d.planners.iter().enumerate() {
            let last = r as i32 == n - 1;
            let xs: Vec<f64> = p.iterations.iter().map(|&i| i as f64).collect();
            // Errors.
            let mut chart = ChartBuilder::on(&cells[2 * r])
                .caption(
                    format!("{}: mean localization error", p.planner),
                    cap.clone(),
                )
                .margin_top(f.px(6.0) as u32)
                .margin_right(f.px(16.0) as u32)
                .x_label_area_size(if last { axis_h } else { (f.tick * 1.6) as u32 })
                .y_label_area_size(left)
                .build_cartesian_2d(x0..x1, 0.0..ye)?;
            mesh(&mut chart, f, last.then_some("iteration"), true, 7, 5)?;
            y_title(root, &cells[2 * r], &chart, f, "error (m)")?;
            for (k, e) in p.mean_errors.iter().enumerate() {
                draw_error_series(&mut chart, f, &xs, &e.values, series_colour(k))?;
            }
            // False positives.
            let mut chart = ChartBuilder::on(&cells[2 * r + 1])
                .caption(format!("{}: false positives", p.planner), cap.clone())
                .margin_top(f.px(6.0) as u32)
                .margin_right(f.px(16.0) as u32)
                .x_label_area_size(if last { axis_h } else { (f.tick * 1.6) as u32 })
                .y_label_area_size(left)
                .build_cartesian_2d(x0..x1, 0.0..yf)?;
            mesh(&mut chart, f, last.then_some("iteration"), true, 7, 5)?;
            y_title(root, &cells[2 * r + 1], &chart, f, fp_desc)?;
            let pts: Vec<(f64, f64)> = xs
                .iter()
                .zip(&p.false_positives)
                .filter(|(_, v)| v.is_finite())
                .map(|(x, v)| (*x, v * scale))
                .collect();
            if !pts.is_empty() {
                chart.draw_series(
                    AreaSeries::new(pts, 0.0, ESTIMATE.mix(0.3))
                        .border_style(ESTIMATE.stroke_width(f.px(1.8).max(1.0) as u32)),
                )?;
            }
        }

        let mut entries: Vec<Entry> = Vec::new();
        let labels = d
            .planners
            .iter()
            .find(|p| p.mean_errors.len() == max_sources)
            .map(|p| {
                p.mean_errors
                    .iter()
                    .map(|e| e.label.clone())
                    .collect::<Vec<_>>()
            })
            .unwrap_or_default();
        for (k, l) in labels.iter().enumerate() {
            entries.push((
                Mark::Line {
                    colour: series_colour(k),
                    width: f.px(2.2),
                    dashed: false,
                    halo: false,
                },
                format!("mean error of {l}"),
            ));
        }
        entries.push((
            Mark::Patch {
                fill: RGBColor(242, 206, 178),
                edge: ESTIMATE,
            },
            if share {
                "share of runs with a false positive".to_string()
            } else {
                "false positives".to_string()
            },
        ));
        draw_legend(
            root,
            &entries,
            f.px(10.0),
            w as f64 - f.px(10.0),
            (h - legend_h) as f64 + f.px(2.0),
            1,
            f.legend,
            &z,
        )
    }
}

struct Histogram<'a> {
    d: &'a StudyData,
    fonts: Fonts,
    size: (u32, u32),
}

/// Bins for integer data: (first edge, width, count).
pub(crate) fn integer_bins(values: impl Iterator<Item = usize> + Clone) -> (f64, f64, usize) {
    let lo = values.clone().min().unwrap_or(0) as f64;
    let hi = values.max().unwrap_or(1) as f64;
    let width = nice_step(((hi - lo) / 15.0).max(1.0)).round().max(1.0);
    let start = (lo / width).floor() * width;
    let n = (((hi - start) / width).floor() as usize + 1).max(1);
    (start, width, n)
}

impl Figure for Histogram<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        let (d, f) = (self.d, &self.fonts);
        let (w, h) = (self.size.0 as i32, self.size.1 as i32);
        let z = MarkSizes::new(f.s);
        let title_h = (f.title * 1.9) as i32;
        let legend_h = (f.legend * 1.7 * 2.0 + f.px(10.0)) as i32;
        let all = d
            .planners
            .iter()
            .flat_map(|p| p.total_iterations.iter().copied());
        let (start, bw, nb) = integer_bins(all);
        let np = d.planners.len();
        let counts: Vec<Vec<usize>> = d
            .planners
            .iter()
            .map(|p| {
                let mut c = vec![0usize; nb];
                for &t in &p.total_iterations {
                    let b = (((t as f64 - start) / bw).floor() as usize).min(nb - 1);
                    c[b] += 1;
                }
                c
            })
            .collect();
        let c_max = counts.iter().flatten().copied().max().unwrap_or(1) as f64;
        let (x0, x1) = (start, start + nb as f64 * bw);
        let pad = 0.02 * (x1 - x0);

        crate::site::title(
            root,
            d.histogram_title
                .as_deref()
                .unwrap_or("Total iterations per survey"),
            w / 2,
            (f.title * 0.9) as i32,
            f,
        )?;
        let area = root.clone().shrink(
            (0, title_h),
            (w - f.px(28.0) as i32, h - title_h - legend_h),
        );
        let yc = upper(c_max.max(1.0));
        let mut chart = ChartBuilder::on(&area)
            .x_label_area_size(axis_height(f))
            .y_label_area_size(axis_width(f))
            .build_cartesian_2d((x0 - pad)..(x1 + pad), 0.0..yc)?;
        mesh(&mut chart, f, Some("total iterations"), true, 12, 8)?;
        y_title(root, &area, &chart, f, "runs")?;
        for (p, c) in counts.iter().enumerate() {
            let col = series_colour(p);
            for (b, &n) in c.iter().enumerate() {
                if n == 0 {
                    continue;
                }
                let left = start + b as f64 * bw + bw * (0.08 + 0.84 * p as f64 / np as f64);
                let right = left + bw * 0.84 / np as f64;
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(left, 0.0), (right, n as f64)],
                    col.filled(),
                )))?;
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(left, 0.0), (right, n as f64)],
                    K.mix(0.6).stroke_width(1),
                )))?;
            }
        }
        let mut entries: Vec<Entry> = Vec::new();
        for (p, pl) in d.planners.iter().enumerate() {
            let col = series_colour(p);
            let mean = if pl.total_iterations.is_empty() {
                None
            } else {
                Some(
                    pl.total_iterations.iter().sum::<usize>() as f64
                        / pl.total_iterations.len() as f64,
                )
            };
            if let Some(m) = mean {
                chart.draw_series(DashedLineSeries::new(
                    vec![(m, 0.0), (m, yc)],
                    f.px(9.0) as i32,
                    f.px(6.0) as i32,
                    col.stroke_width(f.px(2.2).max(1.0) as u32),
                ))?;
            }
            entries.push((
                Mark::Patch { fill: col, edge: K },
                match mean {
                    Some(m) => format!(
                        "{} ({} runs; dashed: mean {:.0})",
                        pl.planner,
                        pl.total_iterations.len(),
                        m
                    ),
                    None => format!("{} (no runs)", pl.planner),
                },
            ));
        }
        draw_legend(
            root,
            &entries,
            f.px(10.0),
            w as f64 - f.px(10.0),
            (h - legend_h) as f64 + f.px(4.0),
            2,
            f.legend,
            &z,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_bins_cover_the_data() {
        let v = [103usize, 150, 220, 400, 388];
        let (start, w, n) = integer_bins(v.iter().copied());
        assert_eq!(w, 20.0);
        assert_eq!(start, 100.0);
        assert!(start + n as f64 * w > 400.0);
        let (start, w, n) = integer_bins([7usize, 7].iter().copied());
        assert_eq!((start, w, n), (7.0, 1.0, 1));
    }
}
