//! Shared styling of the plotters charts (progress and study figures).

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::error::DrawResult;
use crate::font::{Fonts, text, vertical_text};
use crate::marks::BLACK;

pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The shortest decimal form of a tick value (at most 3 decimals).
pub(crate) fn fmt_auto(v: f64) -> String {
    if v.abs() < 1e-9 {
        return "0".into();
    }
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// Height of an x-axis label area with tick labels and a title.
pub(crate) fn axis_height(f: &Fonts) -> u32 {
    (f.tick * 1.3 + f.label * 1.25 + f.px(4.0)) as u32
}

/// Width of a y-axis label area with tick labels and a title.
pub(crate) fn axis_width(f: &Fonts) -> u32 {
    (f.tick * 2.8 + f.label * 1.6 + f.px(12.0)) as u32
}

/// Draws the mesh: light horizontal grid lines, axes, tick labels, and the
/// x title if given; `x_labels` false leaves the x ticks unlabelled.
pub(crate) fn mesh<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    f: &Fonts,
    x_desc: Option<&str>,
    x_labels: bool,
    n_x: usize,
    n_y: usize,
) -> DrawResult {
    let fx = move |v: &f64| {
        if x_labels {
            fmt_auto(*v)
        } else {
            String::new()
        }
    };
    let fy = |v: &f64| fmt_auto(*v);
    let mut m = chart.configure_mesh();
    m.disable_x_mesh()
        .bold_line_style(BLACK.mix(0.12))
        .light_line_style(TRANSPARENT)
        .axis_style(BLACK)
        .x_labels(n_x)
        .y_labels(n_y)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style(text(f.tick))
        .axis_desc_style(text(f.label));
    if let Some(d) = x_desc {
        m.x_desc(d);
    }
    m.draw()?;
    Ok(())
}

/// A vertical axis title at the left edge of `area`, centred on the chart's
/// plotting area. (Drawn here rather than by plotters, whose rotated titles
/// sit differently in PNG and SVG.)
pub(crate) fn y_title<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    area: &DrawingArea<DB, Shift>,
    chart: &Chart<DB>,
    f: &Fonts,
    title: &str,
) -> DrawResult {
    let (_, yr) = chart.plotting_area().get_pixel_range();
    let x = area.get_base_pixel().0 + (f.label * 0.75) as i32;
    root.draw_text(title, &vertical_text(f.label), (x, (yr.start + yr.end) / 2))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::fmt_auto;

    #[test]
    fn tick_values_print_short() {
        assert_eq!(fmt_auto(0.5), "0.5");
        assert_eq!(fmt_auto(2.0), "2");
        assert_eq!(fmt_auto(-0.0), "0");
        assert_eq!(fmt_auto(1.25), "1.25");
        assert_eq!(fmt_auto(150.0), "150");
    }
}
