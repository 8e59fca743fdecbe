//! Metric axes around a map frame: a box, ticks at a common step on both
//! axes, tick labels and axis titles in metres.

use plotters::coord::Shift;
use plotters::prelude::{DrawingArea, DrawingBackend};
use plotters::style::text_anchor::{HPos, VPos};

use crate::error::DrawResult;
use crate::font::{Fonts, text_style, vertical_text};
use crate::frame::MapFrame;
use crate::marks::{BLACK, stroke};

/// The smallest of 1, 2, 5 × 10^k that is at least `raw`.
pub(crate) fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(raw.log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        if m * p >= raw * (1.0 - 1e-9) {
            return m * p;
        }
    }
    10.0 * p
}

/// Formats a tick value with as many decimals as `step` needs.
pub(crate) fn tick_label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10()).ceil() as usize
    };
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s.trim_start_matches(['-', '0', '.']).is_empty() {
        s[1..].to_string()
    } else {
        s
    }
}

/// Multiples of `step` within `[lo, hi]`.
pub(crate) fn ticks(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// Draws the frame, ticks and labels of a map. Axis titles: "x (m)", "y (m)".
pub(crate) fn draw_map_axes<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    f: &MapFrame,
    fonts: &Fonts,
) -> DrawResult {
    let (l, t, r, b) = (f.left - 1, f.top - 1, f.right(), f.bottom());
    crate::marks::rect(root, (l, t), (r, b), stroke(BLACK, 1.0))?;
    let span = (f.x_max() - f.x_min).max(f.y_max - f.y_min());
    let step = nice_step(span / 8.0);
    let tick_len = fonts.px(7.0).max(3.0).round() as i32;
    let tick_style = text_style(fonts.tick, BLACK, HPos::Center, VPos::Top);
    for x in ticks(f.x_min, f.x_max(), step) {
        let px = f.to_pixel(radloc_core::Point::new(x, f.y_max)).0.round() as i32;
        root.draw(&plotters::element::PathElement::new(
            vec![(px, b), (px, b + tick_len)],
            stroke(BLACK, 1.0),
        ))?;
        root.draw_text(
            &tick_label(x, step),
            &tick_style,
            (px, b + tick_len + fonts.px(3.0) as i32),
        )?;
    }
    let ytick_style = text_style(fonts.tick, BLACK, HPos::Right, VPos::Center);
    for y in ticks(f.y_min(), f.y_max, step) {
        let py = f.to_pixel(radloc_core::Point::new(f.x_min, y)).1.round() as i32;
        root.draw(&plotters::element::PathElement::new(
            vec![(l - tick_len, py), (l, py)],
            stroke(BLACK, 1.0),
        ))?;
        root.draw_text(
            &tick_label(y, step),
            &ytick_style,
            (l - tick_len - fonts.px(4.0) as i32, py),
        )?;
    }
    let xc = (f.left + f.right()) / 2;
    root.draw_text(
        "x (m)",
        &text_style(fonts.label, BLACK, HPos::Center, VPos::Top),
        (
            xc,
            b + tick_len + (fonts.tick * 1.35) as i32 + fonts.px(4.0) as i32,
        ),
    )?;
    let yc = (f.top + f.bottom()) / 2;
    let x_title = l - tick_len - (fonts.tick * 2.3) as i32 - (fonts.label * 0.7) as i32;
    root.draw_text("y (m)", &vertical_text(fonts.label), (x_title, yc))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_steps() {
        assert_eq!(nice_step(2.9), 5.0);
        assert_eq!(nice_step(1.0), 1.0);
        assert_eq!(nice_step(1.01), 2.0);
        assert_eq!(nice_step(0.03), 0.05);
        assert_eq!(nice_step(6.0), 10.0);
    }

    #[test]
    fn tick_values_and_labels() {
        assert_eq!(ticks(-0.4, 23.7, 5.0), vec![0.0, 5.0, 10.0, 15.0, 20.0]);
        assert_eq!(tick_label(10.0, 5.0), "10");
        assert_eq!(tick_label(0.5, 0.5), "0.5");
        assert_eq!(tick_label(-0.0, 1.0), "0");
    }
}
