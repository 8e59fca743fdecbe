//! Colour bars (plotters has none): a log-scaled viridis bar with decade
//! ticks and minor ticks, and a discrete bar for counts.

use plotters::coord::Shift;
use plotters::element::{BitMapElement, PathElement};
use plotters::prelude::{DrawingArea, DrawingBackend};
use plotters::style::RGBColor;
use plotters::style::text_anchor::{HPos, VPos};

use crate::axes::nice_step;
use crate::error::DrawResult;
use crate::font::{Fonts, text_style, vertical_text};
use crate::marks::{BLACK, rect, stroke};

/// A tick of a logarithmic axis.
#[derive(Debug, Clone, PartialEq)]
pub struct LogTick {
    pub value: f64,
    /// A power of ten.
    pub major: bool,
    pub label: Option<String>,
}

/// `n` in superscript digits (DejaVu Sans has them all).
pub(crate) fn superscript(n: i32) -> String {
    const SUP: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if n < 0 {
        s.push('⁻');
    }
    for c in n.unsigned_abs().to_string().chars() {
        s.push(SUP[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

/// A plain label for `m × 10^k` (no exponent for moderate values).
fn plain_label(m: u32, k: i32) -> String {
    if (-2..=4).contains(&k) {
        let v = m as f64 * 10f64.powi(k);
        let decimals = if k < 0 { (-k) as usize } else { 0 };
        format!("{v:.decimals$}")
    } else {
        format!("{m}×10{}", superscript(k))
    }
}

/// Ticks of a log axis over `[vmin, vmax]` (both > 0): major ticks at powers
/// of ten, labelled 10ᵏ; minor ticks at 2…9 × 10ᵏ. When fewer than two
/// powers of ten fall in the range, minor ticks at 2 and 5 (or, in very short
/// ranges, all of them) get plain labels as well.
pub fn log_ticks(vmin: f64, vmax: f64) -> Vec<LogTick> {
    let (lo, hi) = (vmin.min(vmax), vmin.max(vmax));
    if !(lo > 0.0 && hi.is_finite()) {
        return Vec::new();
    }
    let inside = |v: f64| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9);
    let (k0, k1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let mut out = Vec::new();
    for k in k0..=k1 {
        for m in 1..=9u32 {
            let v = m as f64 * 10f64.powi(k);
            if inside(v) {
                out.push(LogTick {
                    value: v,
                    major: m == 1,
                    label: (m == 1).then(|| format!("10{}", superscript(k))),
                });
            }
        }
    }
    let majors = out.iter().filter(|t| t.major).count();
    if majors < 2 {
        let decades = hi.log10() - lo.log10();
        let label_all = decades < 0.5;
        for t in out.iter_mut().filter(|t| !t.major) {
            let k = t.value.log10().floor() as i32;
            let m = (t.value / 10f64.powi(k)).round() as u32;
            if label_all || m == 2 || m == 5 {
                t.label = Some(plain_label(m, k));
            }
        }
        if label_all {
            for t in out.iter_mut().filter(|t| t.major) {
                let k = t.value.log10().round() as i32;
                t.label = Some(plain_label(1, k));
            }
        }
    }
    out
}

/// A vertical colour bar of `w × h` px with its top-left at `(x, top)`: the
/// colour at fraction `t` ∈ [0, 1] of the height (0 at the bottom) is
/// `cmap(t)`; `vmin`…`vmax` map to the bottom…top on a log scale.
pub(crate) fn draw_log_colorbar<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (x, top, w, h): (i32, i32, i32, i32),
    (vmin, vmax): (f64, f64),
    cmap: fn(f64) -> RGBColor,
    label: &str,
    fonts: &Fonts,
) -> DrawResult {
    let (w, h) = (w.max(2), h.max(2));
    let mut buf = vec![0u8; (w * h * 3) as usize];
    for r in 0..h {
        let c = cmap(1.0 - r as f64 / (h - 1) as f64);
        for q in 0..w {
            let i = ((r * w + q) * 3) as usize;
            buf[i..i + 3].copy_from_slice(&[c.0, c.1, c.2]);
        }
    }
    if let Some(img) = BitMapElement::with_owned_buffer((x, top), (w as u32, h as u32), buf) {
        root.draw(&img)?;
    }
    rect(root, (x - 1, top - 1), (x + w, top + h), stroke(BLACK, 1.0))?;
    let (l0, l1) = (vmin.log10(), vmax.log10());
    let row = |v: f64| top as f64 + (1.0 - (v.log10() - l0) / (l1 - l0)) * (h - 1) as f64;
    let major = fonts.px(8.0).max(3.0) as i32;
    let minor = fonts.px(4.0).max(2.0) as i32;
    let style = text_style(fonts.tick, BLACK, HPos::Left, VPos::Center);
    let mut widest = 0;
    for t in log_ticks(vmin, vmax) {
        let y = row(t.value).round() as i32;
        let len = if t.major { major } else { minor };
        root.draw(&PathElement::new(
            vec![(x + w, y), (x + w + len, y)],
            stroke(BLACK, 1.0),
        ))?;
        if let Some(lbl) = t.label {
            let (tw, _) = root.estimate_text_size(&lbl, &style)?;
            widest = widest.max(tw as i32);
            root.draw_text(&lbl, &style, (x + w + major + fonts.px(4.0) as i32, y))?;
        }
    }
    let xt = x + w + major + fonts.px(4.0) as i32 + widest + (fonts.label * 0.9) as i32;
    root.draw_text(label, &vertical_text(fonts.label), (xt, top + h / 2))?;
    Ok(())
}

/// A discrete colour bar for counts 0…`max_count`, one block each (labels
/// thinned to a nice step).
pub(crate) fn draw_count_colorbar<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (x, top, w, h): (i32, i32, i32, i32),
    max_count: usize,
    colour: &dyn Fn(usize) -> RGBColor,
    label: &str,
    fonts: &Fonts,
) -> DrawResult {
    let n = max_count + 1;
    let block = h as f64 / n as f64;
    // One bitmap, so that PNG and SVG show the same blocks without seams.
    let (w, h) = (w.max(2), h.max(2));
    let mut buf = vec![0u8; (w * h * 3) as usize];
    let block_of = |r: i32| ((h - 1 - r) as f64 / block).floor().min(max_count as f64) as usize;
    for r in 0..h {
        let c = block_of(r);
        // A white seam between blocks tall enough to show one.
        let seam = block >= 5.0 && r > 0 && block_of(r - 1) != c;
        let col = if seam {
            RGBColor(255, 255, 255)
        } else {
            colour(c)
        };
        for q in 0..w {
            let i = ((r * w + q) * 3) as usize;
            buf[i..i + 3].copy_from_slice(&[col.0, col.1, col.2]);
        }
    }
    if let Some(img) = BitMapElement::with_owned_buffer((x, top), (w as u32, h as u32), buf) {
        root.draw(&img)?;
    }
    rect(root, (x - 1, top - 1), (x + w, top + h), stroke(BLACK, 1.0))?;
    let step = nice_step(n as f64 / 10.0).max(1.0) as usize;
    let style = text_style(fonts.tick, BLACK, HPos::Left, VPos::Center);
    let len = fonts.px(6.0).max(3.0) as i32;
    let mut widest = 0;
    for c in (0..n).step_by(step) {
        let y = (top as f64 + h as f64 - (c as f64 + 0.5) * block).round() as i32;
        root.draw(&PathElement::new(
            vec![(x + w, y), (x + w + len, y)],
            stroke(BLACK, 1.0),
        ))?;
        let lbl = c.to_string();
        let (tw, _) = root.estimate_text_size(&lbl, &style)?;
        widest = widest.max(tw as i32);
        root.draw_text(&lbl, &style, (x + w + len + fonts.px(4.0) as i32, y))?;
    }
    let xt = x + w + len + fonts.px(4.0) as i32 + widest + (fonts.label * 0.9) as i32;
    root.draw_text(label, &vertical_text(fonts.label), (xt, top + h / 2))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decade_ticks_over_three_decades() {
        let t = log_ticks(300.0, 76_000.0);
        let majors: Vec<f64> = t.iter().filter(|t| t.major).map(|t| t.value).collect();
        assert_eq!(majors, vec![1e3, 1e4]);
        let labels: Vec<&str> = t.iter().filter_map(|t| t.label.as_deref()).collect();
        assert_eq!(labels, vec!["10³", "10⁴"]);
        // Minor ticks: 3..9 × 10², 2..9 × 10³, 2..7 × 10⁴.
        assert_eq!(t.len(), 7 + 1 + 8 + 1 + 6);
        assert!(t.iter().all(|t| (300.0..=76_000.0).contains(&t.value)));
    }

    #[test]
    fn short_ranges_label_minor_ticks() {
        let t = log_ticks(450.0, 3000.0);
        let labels: Vec<&str> = t.iter().filter_map(|t| t.label.as_deref()).collect();
        assert_eq!(labels, vec!["500", "10³", "2000"]);
        let t = log_ticks(450.0, 900.0);
        let labels: Vec<&str> = t.iter().filter_map(|t| t.label.as_deref()).collect();
        assert_eq!(labels, vec!["500", "600", "700", "800", "900"]);
    }

    #[test]
    fn superscripts() {
        assert_eq!(superscript(3), "³");
        assert_eq!(superscript(-12), "⁻¹²");
        assert_eq!(plain_label(2, 6), "2×10⁶");
        assert_eq!(plain_label(5, -1), "0.5");
    }
}
