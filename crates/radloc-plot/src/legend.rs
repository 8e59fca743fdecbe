//! A legend strip: swatches and labels laid out in centred rows.

use plotters::coord::Shift;
use plotters::prelude::{DrawingArea, DrawingBackend};
use plotters::style::text_anchor::{HPos, VPos};

use crate::error::DrawResult;
use crate::font::text_style;
use crate::marks::{BLACK, Mark, MarkSizes, swatch};

/// One legend entry.
pub(crate) type Entry = (Mark, String);

/// Draws `entries` in rows within `x0..x1`, starting at row `top`, using at
/// most `max_rows` rows of `font` px (the font shrinks, to 60 %, if needed).
pub(crate) fn draw_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    entries: &[Entry],
    x0: f64,
    x1: f64,
    top: f64,
    max_rows: usize,
    font: f64,
    z: &MarkSizes,
) -> DrawResult {
    if entries.is_empty() {
        return Ok(());
    }
    let mut size = font;
    loop {
        let rows = layout(root, entries, x1 - x0, size)?;
        if rows.len() <= max_rows.max(1) || size < font * 0.6 {
            let row_h = font * 1.7;
            for (r, row) in rows.iter().enumerate() {
                let total: f64 = row.iter().map(|(_, w)| w).sum();
                let mut x = x0 + ((x1 - x0) - total).max(0.0) / 2.0;
                let yc = top + row_h * (r as f64 + 0.5);
                for &(k, w) in row {
                    let sw = size * 2.2;
                    swatch(root, entries[k].0, x, x + sw, yc, z)?;
                    let style = text_style(size, BLACK, HPos::Left, VPos::Center);
                    root.draw_text(
                        &entries[k].1,
                        &style,
                        ((x + sw + size * 0.4).round() as i32, yc.round() as i32),
                    )?;
                    x += w;
                }
            }
            return Ok(());
        }
        size *= 0.9;
    }
}

/// Rows of (entry index, width incl. spacing).
fn layout<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    entries: &[Entry],
    width: f64,
    size: f64,
) -> Result<Vec<Vec<(usize, f64)>>, crate::error::DrawError> {
    let style = text_style(size, BLACK, HPos::Left, VPos::Center);
    let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new()];
    let mut used = 0.0;
    for (k, (_, label)) in entries.iter().enumerate() {
        let (tw, _) = root.estimate_text_size(label, &style)?;
        let w = size * 2.2 + size * 0.4 + tw as f64 + size * 1.4;
        if used + w > width && !rows.last().is_some_and(|r| r.is_empty()) {
            rows.push(Vec::new());
            used = 0.0;
        }
        rows.last_mut().expect("a row").push((k, w));
        used += w;
    }
    Ok(rows)
}
