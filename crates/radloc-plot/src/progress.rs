//! The progress of one survey: E[r] and each source's localization error
//! against iteration, with the planner's mode as a coloured band.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use radloc_core::Real;

use crate::chart::{axis_height, axis_width, mesh, y_title};
use crate::error::DrawResult;
use crate::font::{Fonts, text_style};
use crate::legend::{Entry, draw_legend};
use crate::marks::{self, BLACK as K, Mark, MarkSizes};
use crate::render::{Figure, write_figure};
use crate::{FigureOptions, PlotError, series_colour};

/// One series with gaps: `values[k]` belongs to the k-th iteration of its
/// figure; None where there is no value (e.g. the source is not localized).
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorSeries {
    pub label: String,
    pub values: Vec<Option<Real>>,
}

/// What [`draw_progress`] shows; every per-iteration vector is aligned with
/// `iterations`.
#[derive(Debug, Clone, Default)]
pub struct ProgressData {
    pub iterations: Vec<usize>,
    /// E\[r\], the expected number of sources.
    pub expected_sources: Vec<Real>,
    /// Drawn as a dashed line on the E\[r\] panel.
    pub true_source_count: Option<usize>,
    /// Localization error (m) of each true source.
    pub errors: Vec<ErrorSeries>,
    /// A dashed line on the error panel (e.g. 1.5 m).
    pub error_threshold: Option<Real>,
    /// The planner's mode at each iteration (e.g. "local", "global",
    /// "systematic"); empty: no band.
    pub modes: Vec<String>,
    /// Default: "Survey progress".
    pub title: Option<String>,
}

/// The colour of a planner mode: fixed for the paper's three, then the
/// remaining colours in order of first appearance.
pub(crate) fn mode_colours(modes: &[String]) -> Vec<(String, RGBColor)> {
    let known = |m: &str| match m.to_ascii_lowercase().as_str() {
        "local" => Some(RGBColor(86, 180, 233)),       // sky blue
        "global" => Some(RGBColor(240, 228, 66)),      // yellow
        "systematic" => Some(RGBColor(204, 121, 167)), // reddish purple
        _ => None,
    };
    let spare = [
        RGBColor(160, 160, 160),
        RGBColor(0, 158, 115),
        RGBColor(230, 159, 0),
        RGBColor(0, 114, 178),
    ];
    let mut out: Vec<(String, RGBColor)> = Vec::new();
    let mut next = 0;
    for m in modes {
        if out.iter().any(|(n, _)| n == m) {
            continue;
        }
        let c = known(m).unwrap_or_else(|| {
            next += 1;
            spare[(next - 1) % spare.len()]
        });
        out.push((m.clone(), c));
    }
    out
}

/// Runs of `Some` values as (x, y) polylines.
/// One error series with gaps where it is None: lines for the runs of
/// values, a dot for a single value between gaps.
pub(crate) fn draw_error_series<DB: DrawingBackend>(
    chart: &mut crate::chart::Chart<DB>,
    f: &Fonts,
    xs: &[f64],
    values: &[Option<Real>],
    c: RGBColor,
) -> DrawResult {
    for run in runs(xs, values) {
        if run.len() == 1 {
            chart.draw_series(std::iter::once(Circle::new(
                run[0],
                f.px(3.0).max(2.0) as i32,
                c.filled(),
            )))?;
        } else {
            chart.draw_series(LineSeries::new(
                run,
                c.stroke_width(f.px(2.2).max(1.0) as u32),
            ))?;
        }
    }
    Ok(())
}

pub(crate) fn runs(xs: &[f64], ys: &[Option<Real>]) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur = Vec::new();
    for (x, y) in xs.iter().zip(ys) {
        match y {
            Some(v) if v.is_finite() => cur.push((*x, *v)),
            _ => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
            }
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Draws the progress figure into `stem.png` / `stem.svg`.
pub fn draw_progress(
    data: &ProgressData,
    path_stem: &Path,
    opts: &FigureOptions,
) -> Result<Vec<PathBuf>, PlotError> {
    let n = data.iterations.len();
    if n == 0 {
        return Err(PlotError::Data("progress: no iterations".into()));
    }
    if data.expected_sources.len() != n {
        return Err(PlotError::Data(format!(
            "progress: {} E[r] values for {n} iterations",
            data.expected_sources.len()
        )));
    }
    for e in &data.errors {
        if e.values.len() != n {
            return Err(PlotError::Data(format!(
                "progress: {} error values of {} for {n} iterations",
                e.values.len(),
                e.label
            )));
        }
    }
    if !data.modes.is_empty() && data.modes.len() != n {
        return Err(PlotError::Data(format!(
            "progress: {} modes for {n} iterations",
            data.modes.len()
        )));
    }
    let fig = ProgressFigure {
        d: data,
        fonts: Fonts::new(opts.width, opts.height, opts.font_scale),
        size: (opts.width, opts.height),
    };
    write_figure(&fig, path_stem, opts)
}

struct ProgressFigure<'a> {
    d: &'a ProgressData,
    fonts: Fonts,
    size: (u32, u32),
}

/// The x range (iterations) with half an iteration either side.
pub(crate) fn iteration_range(its: &[usize]) -> (f64, f64) {
    let lo = its.iter().copied().min().unwrap_or(0) as f64;
    let hi = its.iter().copied().max().unwrap_or(1) as f64;
    if hi > lo {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo - 1.0, hi + 1.0)
    }
}

/// A y range from 0 to a bit above `max`.
pub(crate) fn upper(max: f64) -> f64 {
    if max.is_finite() && max > 0.0 {
        max * 1.12
    } else {
        1.0
    }
}

impl Figure for ProgressFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        let (d, f) = (self.d, &self.fonts);
        let (w, h) = (self.size.0 as i32, self.size.1 as i32);
        let z = MarkSizes::new(f.s);
        let title_h = (f.title * 1.9) as i32;
        let legend_h = (2.0 * f.legend * 1.7 + f.px(8.0)) as i32;
        let axis_h = axis_height(f) as i32;
        let band_h = if d.modes.is_empty() {
            0
        } else {
            (f.px(30.0)).max(12.0) as i32
        };
        let gap = f.px(14.0) as i32;
        let left = axis_width(f);
        let right = f.px(28.0) as i32;
        let bottom_block = if band_h > 0 { band_h + axis_h + gap } else { 0 };
        let panels_h = h - title_h - legend_h - bottom_block - gap;
        let panel_a = (panels_h - gap) / 2;
        let panel_b = panels_h - gap - panel_a;
        let xs: Vec<f64> = d.iterations.iter().map(|&i| i as f64).collect();
        let (x0, x1) = iteration_range(&d.iterations);

        crate::site::title(
            root,
            d.title.as_deref().unwrap_or("Survey progress"),
            w / 2,
            (f.title * 0.9) as i32,
            f,
        )?;

        // E[r].
        let area_a = root.clone().shrink((0, title_h), (w - right, panel_a));
        let er_max = d
            .expected_sources
            .iter()
            .copied()
            .fold(0.0, f64::max)
            .max(d.true_source_count.unwrap_or(0) as f64);
        let ya = upper(er_max.max(1.0));
        let mut chart = ChartBuilder::on(&area_a)
            .x_label_area_size(f.px(6.0) as u32)
            .y_label_area_size(left)
            .build_cartesian_2d(x0..x1, 0.0..ya)?;
        mesh(&mut chart, f, None, false, 11, 7)?;
        y_title(root, &area_a, &chart, f, "E[r]")?;
        if let Some(nt) = d.true_source_count {
            chart.draw_series(DashedLineSeries::new(
                vec![(x0, nt as f64), (x1, nt as f64)],
                f.px(9.0) as i32,
                f.px(6.0) as i32,
                K.stroke_width(f.px(1.6).max(1.0) as u32),
            ))?;
        }
        chart.draw_series(LineSeries::new(
            xs.iter().copied().zip(d.expected_sources.iter().copied()),
            K.stroke_width(f.px(2.5).max(1.0) as u32),
        ))?;

        // Localization errors.
        let area_b = root
            .clone()
            .shrink((0, title_h + panel_a + gap), (w - right, panel_b));
        let e_max = d
            .errors
            .iter()
            .flat_map(|e| e.values.iter().flatten().copied())
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max)
            .max(d.error_threshold.unwrap_or(0.0));
        let yb = upper(e_max.max(0.5));
        let mut chart = ChartBuilder::on(&area_b)
            .x_label_area_size(if band_h > 0 {
                f.px(6.0) as u32
            } else {
                axis_h as u32
            })
            .y_label_area_size(left)
            .build_cartesian_2d(x0..x1, 0.0..yb)?;
        if band_h > 0 {
            mesh(&mut chart, f, None, false, 11, 7)?;
        } else {
            mesh(&mut chart, f, Some("iteration"), true, 11, 7)?;
        }
        y_title(root, &area_b, &chart, f, "localization error (m)")?;
        if let Some(t) = d.error_threshold {
            chart.draw_series(DashedLineSeries::new(
                vec![(x0, t), (x1, t)],
                f.px(7.0) as i32,
                f.px(5.0) as i32,
                RGBColor(110, 110, 110).stroke_width(f.px(1.6).max(1.0) as u32),
            ))?;
        }
        for (k, e) in d.errors.iter().enumerate() {
            draw_error_series(&mut chart, f, &xs, &e.values, series_colour(k))?;
        }

        // Mode band.
        let palette = mode_colours(&d.modes);
        if band_h > 0 {
            let top = title_h + panel_a + gap + panel_b + gap;
            let area_c = root.clone().shrink((0, top), (w - right, band_h + axis_h));
            let mut chart = ChartBuilder::on(&area_c)
                .x_label_area_size(axis_h as u32)
                .y_label_area_size(left)
                .build_cartesian_2d(x0..x1, 0.0..1.0)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .axis_style(K)
                .x_labels(11)
                .y_labels(0)
                .x_label_formatter(&|v| crate::chart::fmt_auto(*v))
                .label_style(crate::font::text(f.tick))
                .axis_desc_style(crate::font::text(f.label))
                .x_desc("iteration")
                .draw()?;
            let mut k = 0;
            while k < d.modes.len() {
                let mut e = k;
                while e + 1 < d.modes.len() && d.modes[e + 1] == d.modes[k] {
                    e += 1;
                }
                let c = palette
                    .iter()
                    .find(|(n, _)| *n == d.modes[k])
                    .map(|p| p.1)
                    .unwrap_or(RGBColor(160, 160, 160));
                let (a, b) = (xs[k] - 0.5, xs[e] + 0.5);
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(a.max(x0), 0.0), (b.min(x1), 1.0)],
                    c.filled(),
                )))?;
                k = e + 1;
            }
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x0, 0.0), (x1, 1.0)],
                K.stroke_width(1),
            )))?;
            let style = text_style(f.label, K, HPos::Right, VPos::Center);
            root.draw_text(
                "mode",
                &style,
                (left as i32 - f.px(10.0) as i32, top + band_h / 2),
            )?;
        }

        // Legend.
        let mut entries: Vec<Entry> = vec![(
            Mark::Line {
                colour: K,
                width: f.px(2.5),
                dashed: false,
                halo: false,
            },
            "E[r]".into(),
        )];
        if d.true_source_count.is_some() {
            entries.push((
                Mark::Line {
                    colour: K,
                    width: f.px(1.6),
                    dashed: true,
                    halo: false,
                },
                "true number of sources".into(),
            ));
        }
        for (k, e) in d.errors.iter().enumerate() {
            entries.push((
                Mark::Line {
                    colour: series_colour(k),
                    width: f.px(2.2),
                    dashed: false,
                    halo: false,
                },
                format!("error of {}", e.label),
            ));
        }
        if let Some(t) = d.error_threshold {
            entries.push((
                Mark::Line {
                    colour: RGBColor(110, 110, 110),
                    width: f.px(1.6),
                    dashed: true,
                    halo: false,
                },
                format!("{} m threshold", crate::map::fmt_len(t)),
            ));
        }
        for (m, c) in &palette {
            entries.push((
                Mark::Patch {
                    fill: *c,
                    edge: marks::BLACK,
                },
                m.clone(),
            ));
        }
        draw_legend(
            root,
            &entries,
            f.px(10.0),
            w as f64 - f.px(10.0),
            (h - legend_h) as f64,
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
    fn gaps_split_series() {
        let xs = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let ys = [None, Some(3.0), Some(2.0), None, Some(1.0), Some(f64::NAN)];
        let r = runs(&xs, &ys);
        assert_eq!(r, vec![vec![(2.0, 3.0), (3.0, 2.0)], vec![(5.0, 1.0)]]);
    }

    #[test]
    fn known_modes_keep_their_colours() {
        let m: Vec<String> = ["global", "custom", "local", "local"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let p = mode_colours(&m);
        assert_eq!(p.len(), 3);
        assert_eq!(p[0], ("global".to_string(), RGBColor(240, 228, 66)));
        assert_eq!(p[2], ("local".to_string(), RGBColor(86, 180, 233)));
    }
}
