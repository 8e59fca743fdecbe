//! Drawing primitives in pixel coordinates: clipped and dashed polylines,
//! markers (star, triangle, dots) and the legend swatches built from them.

use plotters::coord::Shift;
use plotters::element::{Circle, PathElement, Polygon, Rectangle};
use plotters::prelude::{DrawingArea, DrawingBackend};
use plotters::style::{Color, RGBAColor, RGBColor, ShapeStyle};

use crate::error::DrawResult;

/// A point in continuous pixel coordinates.
pub(crate) type Px = (f64, f64);

pub(crate) const BLACK: RGBColor = RGBColor(0, 0, 0);
pub(crate) const WHITE: RGBColor = RGBColor(255, 255, 255);
/// Estimates (Okabe–Ito vermillion).
pub(crate) const ESTIMATE: RGBColor = RGBColor(213, 94, 0);
/// The start pose (Okabe–Ito bluish green).
pub(crate) const START: RGBColor = RGBColor(0, 158, 115);
/// Obstacles.
pub(crate) const OBSTACLE: RGBColor = RGBColor(150, 150, 150);
pub(crate) const OBSTACLE_EDGE: RGBColor = RGBColor(90, 90, 90);
/// Visited cells' frames (Okabe–Ito vermillion).
pub(crate) const VISITED: RGBColor = RGBColor(213, 94, 0);

/// An axis-aligned rectangle in continuous pixel coordinates.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ClipRect {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl ClipRect {
    pub(crate) fn contains(&self, p: Px) -> bool {
        p.0 >= self.x0 && p.0 <= self.x1 && p.1 >= self.y0 && p.1 <= self.y1
    }
}

/// Liang–Barsky: the part of segment `a`–`b` inside `r`.
pub(crate) fn clip_segment(a: Px, b: Px, r: &ClipRect) -> Option<(Px, Px)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [
        (-dx, a.0 - r.x0),
        (dx, r.x1 - a.0),
        (-dy, a.1 - r.y0),
        (dy, r.y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then_some((
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ))
}

/// Splits a polyline into the runs that lie inside `r`.
pub(crate) fn clip_polyline(pts: &[Px], r: &ClipRect) -> Vec<Vec<Px>> {
    let mut runs: Vec<Vec<Px>> = Vec::new();
    let mut cur: Vec<Px> = Vec::new();
    if pts.len() == 1 && r.contains(pts[0]) {
        return vec![pts.to_vec()];
    }
    for w in pts.windows(2) {
        match clip_segment(w[0], w[1], r) {
            Some((a, b)) => {
                let joined = cur
                    .last()
                    .is_some_and(|l| (l.0 - a.0).abs() < 1e-9 && (l.1 - a.1).abs() < 1e-9);
                if !joined {
                    if cur.len() > 1 {
                        runs.push(std::mem::take(&mut cur));
                    }
                    cur.clear();
                    cur.push(a);
                }
                cur.push(b);
            }
            None => {
                if cur.len() > 1 {
                    runs.push(std::mem::take(&mut cur));
                }
                cur.clear();
            }
        }
    }
    if cur.len() > 1 {
        runs.push(cur);
    }
    runs
}

/// Cuts a polyline into dashes of length `on` separated by `off` (px).
pub(crate) fn dash(pts: &[Px], on: f64, off: f64) -> Vec<Vec<Px>> {
    let mut out = Vec::new();
    let mut cur: Vec<Px> = Vec::new();
    let (mut drawing, mut left) = (true, on);
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let mut t = 0.0;
        while len - t > 1e-9 {
            let step = left.min(len - t);
            let p0 = (a.0 + (b.0 - a.0) * t / len, a.1 + (b.1 - a.1) * t / len);
            let t1 = t + step;
            let p1 = (a.0 + (b.0 - a.0) * t1 / len, a.1 + (b.1 - a.1) * t1 / len);
            if drawing {
                if cur.is_empty() {
                    cur.push(p0);
                }
                cur.push(p1);
            }
            left -= step;
            t = t1;
            if left <= 1e-9 {
                if drawing && cur.len() > 1 {
                    out.push(std::mem::take(&mut cur));
                }
                cur.clear();
                drawing = !drawing;
                left = if drawing { on } else { off };
            }
        }
    }
    if cur.len() > 1 {
        out.push(cur);
    }
    out
}

pub(crate) fn ipt(p: Px) -> (i32, i32) {
    (p.0.round() as i32, p.1.round() as i32)
}

/// A closed polygon approximating a circle.
pub(crate) fn circle_pts(c: Px, r: f64) -> Vec<Px> {
    let n = ((r * 0.8).ceil() as usize).clamp(16, 128);
    (0..=n)
        .map(|k| {
            let a = k as f64 / n as f64 * std::f64::consts::TAU;
            (c.0 + r * a.cos(), c.1 + r * a.sin())
        })
        .collect()
}

/// A five-pointed star of outer radius `r`, pointing up.
pub(crate) fn star_pts(c: Px, r: f64) -> Vec<Px> {
    (0..10)
        .map(|k| {
            let rr = if k % 2 == 0 { r } else { r * 0.45 };
            let a = -std::f64::consts::FRAC_PI_2 + k as f64 * std::f64::consts::PI / 5.0;
            (c.0 + rr * a.cos(), c.1 + rr * a.sin())
        })
        .collect()
}

/// An isosceles triangle of length `len` pointing along `heading` (rad,
/// counter-clockwise from +x in metres; pixel y grows downwards), centred on
/// its centroid.
pub(crate) fn triangle_pts(c: Px, heading: f64, len: f64) -> Vec<Px> {
    let (dx, dy) = (heading.cos(), -heading.sin());
    let (nx, ny) = (-dy, dx);
    let half_w = len * 0.32;
    let tip = (c.0 + dx * len * 2.0 / 3.0, c.1 + dy * len * 2.0 / 3.0);
    let back = (c.0 - dx * len / 3.0, c.1 - dy * len / 3.0);
    vec![
        tip,
        (back.0 + nx * half_w, back.1 + ny * half_w),
        (back.0 - nx * half_w, back.1 - ny * half_w),
    ]
}

pub(crate) fn stroke(c: RGBColor, w: f64) -> ShapeStyle {
    ShapeStyle {
        color: c.to_rgba(),
        filled: false,
        stroke_width: w.round().max(1.0) as u32,
    }
}

pub(crate) fn stroke_a(c: RGBAColor, w: f64) -> ShapeStyle {
    ShapeStyle {
        color: c,
        filled: false,
        stroke_width: w.round().max(1.0) as u32,
    }
}

/// Draws polyline runs.
pub(crate) fn polylines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    runs: &[Vec<Px>],
    style: ShapeStyle,
) -> DrawResult {
    for run in runs {
        let pts: Vec<(i32, i32)> = run.iter().map(|&p| ipt(p)).collect();
        root.draw(&PathElement::new(pts, style))?;
    }
    Ok(())
}

/// Draws a polyline clipped to `clip`, optionally dashed, optionally with a
/// halo (a wider line underneath) so it reads on any background.
pub(crate) fn line<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    pts: &[Px],
    clip: &ClipRect,
    colour: RGBAColor,
    width: f64,
    dashed: Option<(f64, f64)>,
    halo: Option<(RGBAColor, f64)>,
) -> DrawResult {
    let mut runs = clip_polyline(pts, clip);
    if let Some((on, off)) = dashed {
        runs = runs.iter().flat_map(|r| dash(r, on, off)).collect();
    }
    if let Some((hc, hw)) = halo {
        polylines(root, &runs, stroke_a(hc, width + 2.0 * hw))?;
    }
    polylines(root, &runs, stroke_a(colour, width))
}

/// A filled polygon with an outline.
pub(crate) fn polygon<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    pts: &[Px],
    fill: Option<RGBAColor>,
    edge: Option<(RGBAColor, f64)>,
) -> DrawResult {
    let ipts: Vec<(i32, i32)> = pts.iter().map(|&p| ipt(p)).collect();
    if let Some(f) = fill {
        root.draw(&Polygon::new(ipts.clone(), f.filled()))?;
    }
    if let Some((c, w)) = edge {
        let mut closed = ipts;
        if let Some(&first) = closed.first() {
            closed.push(first);
        }
        root.draw(&PathElement::new(closed, stroke_a(c, w)))?;
    }
    Ok(())
}

/// A filled polygon with a rim of `rim` px drawn as a larger copy beneath
/// it, scaled about `centre` (thick stroked outlines swamp small shapes).
/// `inradius` is the distance from `centre` to the nearest edge.
pub(crate) fn rimmed_polygon<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    pts: &[Px],
    centre: Px,
    inradius: f64,
    fill: RGBAColor,
    rim: (RGBAColor, f64),
) -> DrawResult {
    let k = 1.0 + rim.1 / inradius.max(0.5);
    let big: Vec<Px> = pts
        .iter()
        .map(|p| {
            (
                centre.0 + (p.0 - centre.0) * k,
                centre.1 + (p.1 - centre.1) * k,
            )
        })
        .collect();
    polygon(root, &big, Some(rim.0), None)?;
    polygon(root, pts, Some(fill), None)
}

/// The incentre and inradius of a triangle.
pub(crate) fn incircle(t: &[Px]) -> (Px, f64) {
    let d = |a: Px, b: Px| ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt();
    let (a, b, c) = (d(t[1], t[2]), d(t[0], t[2]), d(t[0], t[1]));
    let p = a + b + c;
    let centre = (
        (a * t[0].0 + b * t[1].0 + c * t[2].0) / p,
        (a * t[0].1 + b * t[1].1 + c * t[2].1) / p,
    );
    let area =
        ((t[1].0 - t[0].0) * (t[2].1 - t[0].1) - (t[2].0 - t[0].0) * (t[1].1 - t[0].1)).abs() / 2.0;
    (centre, 2.0 * area / p)
}

/// A filled disc with an outline.
pub(crate) fn disc<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    c: Px,
    r: f64,
    fill: Option<RGBAColor>,
    edge: Option<(RGBAColor, f64)>,
) -> DrawResult {
    let ic = ipt(c);
    let ir = r.round().max(1.0) as i32;
    if let Some((ec, w)) = edge {
        // The outline as a slightly larger disc under the fill: crisper than
        // a stroked circle at small sizes.
        let ew = w.round().max(1.0) as i32;
        if fill.is_some() {
            root.draw(&Circle::new(ic, ir + ew, ec.filled()))?;
        } else {
            root.draw(&Circle::new(ic, ir, stroke_a(ec, w)))?;
        }
    }
    if let Some(f) = fill {
        root.draw(&Circle::new(ic, ir, f.filled()))?;
    }
    Ok(())
}

/// A pixel rectangle (corners inclusive).
pub(crate) fn rect<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    a: (i32, i32),
    b: (i32, i32),
    style: ShapeStyle,
) -> DrawResult {
    root.draw(&Rectangle::new([a, b], style))?;
    Ok(())
}

/// The symbols figures use, drawable both in the plot and as legend swatches.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Mark {
    /// A particle's source hypothesis: a tiny light dot with a dark rim.
    Particle,
    /// A true source: a white star with a black outline.
    TrueSource,
    /// A valid estimate: filled vermillion disc.
    EstimateValid,
    /// An estimate that is not valid: hollow vermillion ring.
    EstimateInvalid,
    /// The robot: black triangle with a white rim, pointing along heading.
    Robot(f64),
    /// The start pose: green triangle with a black rim.
    Start(f64),
    /// A line (polyline marks); dashed or not, with a halo or not.
    Line {
        colour: RGBColor,
        width: f64,
        dashed: bool,
        halo: bool,
    },
    /// An area (filled rectangle swatch).
    Patch { fill: RGBColor, edge: RGBColor },
    /// A circle outline (the estimates' radius).
    Ring { colour: RGBColor },
    /// A cell outline.
    CellFrame {
        colour: RGBColor,
        width: f64,
        dashed: bool,
    },
}

/// Marker sizes (px) at a figure scale `s`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MarkSizes {
    pub particle: f64,
    pub star: f64,
    pub estimate: f64,
    pub robot: f64,
    pub line: f64,
}

impl MarkSizes {
    pub(crate) fn new(s: f64) -> Self {
        Self {
            particle: (1.5 * s).max(1.0),
            star: (12.0 * s).max(5.0),
            estimate: (7.5 * s).max(3.0),
            robot: (26.0 * s).max(10.0),
            line: (2.0 * s).max(1.0),
        }
    }
}

/// Draws a point mark centred at `c` (skipped for line-like marks).
pub(crate) fn point_mark<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    mark: Mark,
    c: Px,
    z: &MarkSizes,
) -> DrawResult {
    let edge = (z.line * 0.6).max(1.0);
    match mark {
        Mark::Particle => {
            // A small square: crisper than a tiny rasterised circle.
            let (x, y) = ipt(c);
            let a = z.particle.floor() as i32;
            let b = z.particle.ceil() as i32 - 1;
            rect(
                root,
                (x - a, y - a),
                (x + b.max(0), y + b.max(0)),
                WHITE.mix(0.85).filled(),
            )
        }
        Mark::TrueSource => {
            // Hollow, so that an estimate underneath stays visible.
            let mut pts = star_pts(c, z.star);
            pts.push(pts[0]);
            let w = (z.line * 1.1).max(1.0);
            polylines(root, &[pts.clone()], stroke(WHITE, w + 2.0))?;
            polylines(root, &[pts], stroke(BLACK, w))
        }
        Mark::EstimateValid => disc(
            root,
            c,
            z.estimate,
            Some(ESTIMATE.to_rgba()),
            Some((WHITE.to_rgba(), edge)),
        ),
        Mark::EstimateInvalid => {
            let r = z.estimate;
            disc(
                root,
                c,
                r + 1.0,
                None,
                Some((WHITE.to_rgba(), z.line + 2.0)),
            )?;
            disc(root, c, r + 1.0, None, Some((ESTIMATE.to_rgba(), z.line)))
        }
        Mark::Robot(h) => {
            let t = triangle_pts(c, h, z.robot);
            let (ic, ir) = incircle(&t);
            rimmed_polygon(
                root,
                &t,
                ic,
                ir,
                BLACK.to_rgba(),
                (WHITE.to_rgba(), edge * 1.5),
            )
        }
        Mark::Start(h) => {
            let t = triangle_pts(c, h, z.robot * 0.85);
            let (ic, ir) = incircle(&t);
            rimmed_polygon(root, &t, ic, ir, START.to_rgba(), (BLACK.to_rgba(), edge))
        }
        _ => Ok(()),
    }
}

/// Draws `mark` as a legend swatch in the box `x0..x1` around row `yc`.
pub(crate) fn swatch<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    mark: Mark,
    x0: f64,
    x1: f64,
    yc: f64,
    z: &MarkSizes,
) -> DrawResult {
    let xc = 0.5 * (x0 + x1);
    let h = (x1 - x0) * 0.5;
    let all = ClipRect {
        x0: -1e9,
        y0: -1e9,
        x1: 1e9,
        y1: 1e9,
    };
    match mark {
        Mark::Line {
            colour,
            width,
            dashed,
            halo,
        } => {
            let pts = [(x0, yc), (x1, yc)];
            let d = dashed.then_some((width * 3.0 + 3.0, width * 2.0 + 2.0));
            let hl = halo.then_some((BLACK.mix(0.8), 1.0));
            line(root, &pts, &all, colour.to_rgba(), width, d, hl)
        }
        Mark::Patch { fill, edge } => polygon(
            root,
            &[
                (x0 + 2.0, yc - h * 0.5),
                (x1 - 2.0, yc - h * 0.5),
                (x1 - 2.0, yc + h * 0.5),
                (x0 + 2.0, yc + h * 0.5),
            ],
            Some(fill.to_rgba()),
            Some((edge.to_rgba(), 1.0)),
        ),
        Mark::Ring { colour } => {
            let r = h * 0.55;
            disc(root, (xc, yc), r, None, Some((colour.to_rgba(), z.line)))
        }
        Mark::CellFrame {
            colour,
            width,
            dashed,
        } => {
            let a = h * 0.55;
            let pts = [
                (xc - a, yc - a),
                (xc + a, yc - a),
                (xc + a, yc + a),
                (xc - a, yc + a),
                (xc - a, yc - a),
            ];
            let d = dashed.then_some((width * 2.0 + 2.0, width * 1.5 + 1.0));
            let hl = dashed.then_some((BLACK.mix(0.8), 1.0));
            line(root, &pts, &all, colour.to_rgba(), width, d, hl)
        }
        Mark::Robot(_) => point_mark(root, Mark::Robot(0.0), (xc, yc), z),
        Mark::Start(_) => point_mark(root, Mark::Start(0.0), (xc, yc), z),
        Mark::Particle => {
            // A small cloud on a dark patch, as on the heatmap.
            let bg = crate::colormap::viridis(0.1).to_rgba();
            let a = h * 0.62;
            polygon(
                root,
                &[
                    (xc - 1.6 * a, yc - a),
                    (xc + 1.6 * a, yc - a),
                    (xc + 1.6 * a, yc + a),
                    (xc - 1.6 * a, yc + a),
                ],
                Some(bg),
                None,
            )?;
            for (dx, dy) in [
                (-6.0, -3.0),
                (0.0, 2.0),
                (5.0, -2.0),
                (-2.0, 5.0),
                (7.0, 4.0),
            ] {
                point_mark(
                    root,
                    mark,
                    (xc + dx * z.particle / 1.8, yc + dy * z.particle / 1.8),
                    z,
                )?;
            }
            Ok(())
        }
        _ => point_mark(root, mark, (xc, yc), z),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: ClipRect = ClipRect {
        x0: 0.0,
        y0: 0.0,
        x1: 10.0,
        y1: 10.0,
    };

    #[test]
    fn clips_a_crossing_segment() {
        let (a, b) = clip_segment((-5.0, 5.0), (15.0, 5.0), &R).unwrap();
        assert_eq!(a, (0.0, 5.0));
        assert_eq!(b, (10.0, 5.0));
        assert!(clip_segment((-5.0, -5.0), (-1.0, 20.0), &R).is_none());
        let (a, b) = clip_segment((2.0, 2.0), (3.0, 4.0), &R).unwrap();
        assert_eq!((a, b), ((2.0, 2.0), (3.0, 4.0)));
    }

    #[test]
    fn polyline_leaving_and_reentering_gives_two_runs() {
        let pts = [(1.0, 1.0), (5.0, 1.0), (5.0, 20.0), (8.0, 20.0), (8.0, 2.0)];
        let runs = clip_polyline(&pts, &R);
        assert_eq!(runs.len(), 2);
        assert_eq!(runs[0], vec![(1.0, 1.0), (5.0, 1.0), (5.0, 10.0)]);
        assert_eq!(runs[1], vec![(8.0, 10.0), (8.0, 2.0)]);
    }

    #[test]
    fn dashes_have_the_requested_lengths() {
        let d = dash(&[(0.0, 0.0), (10.0, 0.0)], 3.0, 2.0);
        // 0-3, 5-8, then 10 ends the last gap.
        assert_eq!(d.len(), 2);
        assert_eq!(d[0], vec![(0.0, 0.0), (3.0, 0.0)]);
        assert_eq!(d[1], vec![(5.0, 0.0), (8.0, 0.0)]);
    }

    #[test]
    fn incircle_of_a_right_triangle() {
        let (c, r) = incircle(&[(0.0, 0.0), (3.0, 0.0), (0.0, 4.0)]);
        assert!((r - 1.0).abs() < 1e-12);
        assert!((c.0 - 1.0).abs() < 1e-12 && (c.1 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn triangle_points_along_heading() {
        let t = triangle_pts((0.0, 0.0), 0.0, 9.0);
        assert!((t[0].0 - 6.0).abs() < 1e-9 && t[0].1.abs() < 1e-9);
        // Heading north (π/2) points up the image (negative pixel y).
        let t = triangle_pts((0.0, 0.0), std::f64::consts::FRAC_PI_2, 9.0);
        assert!(t[0].1 < -5.0);
    }
}
