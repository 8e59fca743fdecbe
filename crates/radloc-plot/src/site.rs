//! The parts map-like figures share: the region (obstacles, boundary),
//! labels with a backdrop, and the title.

use plotters::coord::Shift;
use plotters::element::Rectangle;
use plotters::prelude::{DrawingArea, DrawingBackend};
use plotters::style::text_anchor::{HPos, VPos};
use plotters::style::{Color, RGBColor};
use radloc_core::{Point, Region};

use crate::error::DrawResult;
use crate::font::{Fonts, text_style};
use crate::frame::MapFrame;
use crate::marks::{self, BLACK, OBSTACLE, OBSTACLE_EDGE, Px, WHITE};

pub(crate) fn to_px(frame: &MapFrame, pts: &[Point]) -> Vec<Px> {
    pts.iter().map(|&p| frame.to_pixel(p)).collect()
}

fn closed(frame: &MapFrame, ring: &[Point]) -> Vec<Px> {
    let mut v = to_px(frame, ring);
    if let (Some(&a), Some(&b)) = (v.first(), v.last()) {
        if (a.0 - b.0).abs() + (a.1 - b.1).abs() > 1e-9 {
            v.push(a);
        }
    }
    v
}

/// Obstacles (filled grey).
pub(crate) fn draw_obstacles<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    frame: &MapFrame,
    region: &Region,
    fonts: &Fonts,
) -> DrawResult {
    for ob in region.obstacles() {
        let pts = closed(frame, ob);
        marks::polygon(
            root,
            &pts,
            Some(OBSTACLE.to_rgba()),
            Some((OBSTACLE_EDGE.to_rgba(), fonts.px(1.5))),
        )?;
    }
    Ok(())
}

/// The boundary (black line).
pub(crate) fn draw_boundary<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    frame: &MapFrame,
    region: &Region,
    fonts: &Fonts,
) -> DrawResult {
    let pts = closed(frame, region.boundary());
    let clip = frame.clip();
    marks::line(
        root,
        &pts,
        &clip,
        BLACK.to_rgba(),
        fonts.px(2.5).max(1.0),
        None,
        None,
    )
}

/// Text on a translucent white box, its lower-left corner at `at`.
pub(crate) fn label<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    text: &str,
    at: Px,
    size: f64,
    colour: RGBColor,
) -> DrawResult {
    let style = text_style(size, colour, HPos::Left, VPos::Bottom);
    let (tw, th) = root.estimate_text_size(text, &style)?;
    let pad = (size * 0.2).round() as i32;
    let (x, y) = marks::ipt(at);
    root.draw(&Rectangle::new(
        [
            (x - pad, y - th as i32 - 2 * pad),
            (x + tw as i32 + pad, y + pad / 2),
        ],
        WHITE.mix(0.8).filled(),
    ))?;
    root.draw_text(text, &style, (x, y - pad / 2))?;
    Ok(())
}

/// The figure title, centred.
pub(crate) fn title<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    text: &str,
    x: i32,
    y: i32,
    fonts: &Fonts,
) -> DrawResult {
    let style = text_style(fonts.title, BLACK, HPos::Center, VPos::Center);
    root.draw_text(text, &style, (x, y))?;
    Ok(())
}

/// Sutherland–Hodgman: `subject` (any simple polygon, open ring) clipped to
/// the rectangle `[x0, x1] × [y0, y1]`. For a concave subject the result may
/// contain zero-width bridges along the rectangle's edges, which fill and
/// outline harmlessly.
pub(crate) fn clip_to_rect(
    subject: &[Point],
    (x0, y0, x1, y1): (f64, f64, f64, f64),
) -> Vec<Point> {
    let mut out: Vec<Point> = subject.to_vec();
    // (inside test, intersection) for each of the four half-planes.
    let planes: [(u8, f64); 4] = [(0, x0), (1, x1), (2, y0), (3, y1)];
    for (side, v) in planes {
        let inside = |p: &Point| match side {
            0 => p.x >= v,
            1 => p.x <= v,
            2 => p.y >= v,
            _ => p.y <= v,
        };
        let cut = |a: &Point, b: &Point| {
            if side < 2 {
                let t = (v - a.x) / (b.x - a.x);
                Point::new(v, a.y + t * (b.y - a.y))
            } else {
                let t = (v - a.y) / (b.y - a.y);
                Point::new(a.x + t * (b.x - a.x), v)
            }
        };
        let input = std::mem::take(&mut out);
        let n = input.len();
        for k in 0..n {
            let (a, b) = (&input[(k + n - 1) % n], &input[k]);
            match (inside(a), inside(b)) {
                (true, true) => out.push(*b),
                (true, false) => out.push(cut(a, b)),
                (false, true) => {
                    out.push(cut(a, b));
                    out.push(*b);
                }
                (false, false) => {}
            }
        }
        if out.is_empty() {
            break;
        }
    }
    out
}

/// For each pixel row of the frame, the column ranges whose pixel centres
/// are inside the boundary ring (even–odd rule), relative to `frame.left`.
pub(crate) fn inside_spans(frame: &MapFrame, ring: &[Point]) -> Vec<Vec<(usize, usize)>> {
    let n = ring.len();
    let w = frame.width as usize;
    let mpp = frame.metres_per_pixel;
    (0..frame.height as i32)
        .map(|r| {
            let y = frame.y_max - r as f64 * mpp;
            let mut xs: Vec<f64> = Vec::new();
            for k in 0..n {
                let (a, b) = (ring[k], ring[(k + 1) % n]);
                if (a.y > y) != (b.y > y) {
                    xs.push(a.x + (y - a.y) * (b.x - a.x) / (b.y - a.y));
                }
            }
            xs.sort_by(|a, b| a.total_cmp(b));
            xs.chunks_exact(2)
                .filter_map(|p| {
                    let c0 = ((p[0] - frame.x_min) / mpp).ceil().max(0.0) as usize;
                    let c1 = (((p[1] - frame.x_min) / mpp).ceil().max(0.0) as usize).min(w);
                    (c0 < c1).then_some((c0, c1))
                })
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_a_triangle_to_a_square() {
        let tri = [
            Point::new(0.0, 0.0),
            Point::new(4.0, 0.0),
            Point::new(0.0, 4.0),
        ];
        let c = clip_to_rect(&tri, (0.5, 0.5, 2.5, 2.5));
        // The square's corner (2.5, 2.5) is outside (x + y > 4): a pentagon
        // of area 4 - 0.5 = 3.5.
        let area: f64 = (0..c.len())
            .map(|k| {
                let (a, b) = (c[k], c[(k + 1) % c.len()]);
                a.x * b.y - b.x * a.y
            })
            .sum::<f64>()
            / 2.0;
        assert_eq!(c.len(), 5);
        assert!((area.abs() - 3.5).abs() < 1e-12, "{area}");
        assert!(clip_to_rect(&tri, (5.0, 5.0, 6.0, 6.0)).is_empty());
    }
}
