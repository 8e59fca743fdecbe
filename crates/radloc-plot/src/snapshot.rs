//! A snapshot of a survey (the paper's Fig. 1b–d): a scalar field on a log
//! colour scale with its colour bar, the particles' source hypotheses, the
//! trajectory, the robot, estimated and true sources and the sub-goal cell.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::element::BitMapElement;
use plotters::prelude::{DrawingArea, DrawingBackend};
use plotters::style::{Color, RGBColor};
use radloc_core::{Point, Pose, Real, Region};

use crate::colorbar::draw_log_colorbar;
use crate::colormap::viridis;
use crate::error::DrawResult;
use crate::frame::{MapFrame, MapLayout};
use crate::legend::draw_legend;
use crate::map::{LabelledPoint, fmt_len};
use crate::marks::{self, BLACK, ESTIMATE, Mark, MarkSizes, WHITE};
use crate::render::{Figure, write_figure};
use crate::site;
use crate::{FigureOptions, PlotError};

/// A scalar field on a regular grid (e.g. the expected count rate, cps).
///
/// Cell `(i, j)` is the square `[origin.x + i·cell, origin.x + (i+1)·cell) ×
/// [origin.y + j·cell, origin.y + (j+1)·cell)`; its value, at
/// `values[j * nx + i]`, belongs to its centre. NaN means "no value" (not
/// drawn), e.g. outside the region.
#[derive(Debug, Clone, PartialEq)]
pub struct GridField {
    pub origin: Point,
    pub cell: Real,
    pub nx: usize,
    pub ny: usize,
    pub values: Vec<Real>,
}

impl GridField {
    /// Evaluates `f` at every cell centre.
    pub fn from_fn(
        origin: Point,
        cell: Real,
        nx: usize,
        ny: usize,
        mut f: impl FnMut(Point) -> Real,
    ) -> Self {
        let mut values = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                values.push(f(Point::new(
                    origin.x + (i as Real + 0.5) * cell,
                    origin.y + (j as Real + 0.5) * cell,
                )));
            }
        }
        Self {
            origin,
            cell,
            nx,
            ny,
            values,
        }
    }

    /// A grid over `region`'s bounding box with `n` cells along its longer
    /// side, evaluating `f` at free cell centres and NaN elsewhere.
    pub fn over_region(region: &Region, n: usize, mut f: impl FnMut(Point) -> Real) -> Self {
        let (min, max) = region.bbox();
        let cell = (max.x - min.x).max(max.y - min.y) / n.max(1) as Real;
        let nx = (((max.x - min.x) / cell).ceil() as usize).max(1);
        let ny = (((max.y - min.y) / cell).ceil() as usize).max(1);
        Self::from_fn(min, cell, nx, ny, |p| {
            if region.is_free(p) { f(p) } else { Real::NAN }
        })
    }

    /// Centre of cell `(i, j)`.
    pub fn centre(&self, i: usize, j: usize) -> Point {
        Point::new(
            self.origin.x + (i as Real + 0.5) * self.cell,
            self.origin.y + (j as Real + 0.5) * self.cell,
        )
    }

    /// The value of the cell containing `p` (None outside the grid or NaN).
    pub fn value_at(&self, p: Point) -> Option<Real> {
        let fx = (p.x - self.origin.x) / self.cell;
        let fy = (p.y - self.origin.y) / self.cell;
        if !(fx >= 0.0 && fy >= 0.0) {
            return None;
        }
        let (i, j) = (fx as usize, fy as usize);
        if i >= self.nx || j >= self.ny {
            return None;
        }
        let v = self.values[j * self.nx + i];
        v.is_finite().then_some(v)
    }

    /// The smallest positive and the largest finite value.
    pub fn positive_range(&self) -> Option<(Real, Real)> {
        let mut lo = Real::INFINITY;
        let mut hi = Real::NEG_INFINITY;
        for &v in &self.values {
            if v.is_finite() {
                if v > 0.0 {
                    lo = lo.min(v);
                }
                hi = hi.max(v);
            }
        }
        (lo.is_finite() && hi > 0.0).then_some((lo, hi))
    }

    fn check(&self) -> Result<(), PlotError> {
        if self.values.len() != self.nx * self.ny {
            return Err(PlotError::Data(format!(
                "field: {} values for a {}×{} grid",
                self.values.len(),
                self.nx,
                self.ny
            )));
        }
        if !(self.cell.is_finite() && self.cell > 0.0) || self.nx == 0 || self.ny == 0 {
            return Err(PlotError::Data(format!(
                "field: cell size {} and grid {}×{} must be positive",
                self.cell, self.nx, self.ny
            )));
        }
        Ok(())
    }
}

/// An estimated source.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub position: Point,
    /// Valid estimates (small position variance) are drawn filled, others
    /// hollow.
    pub valid: bool,
}

/// A square on the map (the current sub-goal cell).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellSquare {
    pub centre: Point,
    pub side: Real,
}

/// What [`draw_snapshot`] shows. Build with [`SnapshotData::new`] and set
/// the fields you have.
#[derive(Debug, Clone)]
pub struct SnapshotData {
    pub region: Region,
    /// Shown in the title: "Iteration N".
    pub iteration: usize,
    /// Appended to the title after " · " (e.g. "E\[r\] = 2.4, local planner").
    pub subtitle: Option<String>,
    /// The heatmap (log colour scale); None draws no heatmap.
    pub field: Option<GridField>,
    /// Colour-bar title.
    pub field_label: String,
    /// Fixed colour range (cps); None: the field's positive range.
    pub color_range: Option<(Real, Real)>,
    /// Source hypotheses of the particles (one point per hypothesised source).
    pub particles: Vec<Point>,
    pub trajectory: Vec<Point>,
    pub pose: Option<Pose>,
    pub estimates: Vec<Estimate>,
    /// Radius (m) of the circle drawn around each estimate (the paper's
    /// 1.5 m); 0 draws none.
    pub estimate_radius: Real,
    pub true_sources: Vec<LabelledPoint>,
    pub subgoal: Option<CellSquare>,
}

impl SnapshotData {
    /// An empty snapshot of `region` at `iteration`.
    pub fn new(region: Region, iteration: usize) -> Self {
        Self {
            region,
            iteration,
            subtitle: None,
            field: None,
            field_label: "expected count rate (cps)".into(),
            color_range: None,
            particles: Vec::new(),
            trajectory: Vec::new(),
            pose: None,
            estimates: Vec::new(),
            estimate_radius: 1.5,
            true_sources: Vec::new(),
            subgoal: None,
        }
    }

    pub(crate) fn check(&self) -> Result<(), PlotError> {
        if let Some(f) = &self.field {
            f.check()?;
        }
        if let Some((a, b)) = self.color_range {
            if !(a > 0.0 && b > a && b.is_finite()) {
                return Err(PlotError::Data(format!(
                    "color_range ({a}, {b}) must satisfy 0 < min < max"
                )));
            }
        }
        Ok(())
    }

    /// The colour range this snapshot uses: `color_range`, else the field's.
    pub fn effective_range(&self) -> Option<(Real, Real)> {
        self.color_range
            .or_else(|| self.field.as_ref().and_then(GridField::positive_range))
            .map(widen)
    }
}

/// Makes a degenerate range drawable.
fn widen((a, b): (Real, Real)) -> (Real, Real) {
    if b > a * 1.0001 {
        (a, b)
    } else {
        (a / 2.0, b * 2.0)
    }
}

/// Draws the snapshot into `stem.png` / `stem.svg`.
///
/// Use [`map_frame`](crate::map_frame) with the same region and options to
/// map pixels of the result to metres.
pub fn draw_snapshot(
    data: &SnapshotData,
    path_stem: &Path,
    opts: &FigureOptions,
) -> Result<Vec<PathBuf>, PlotError> {
    data.check()?;
    let fig = SnapshotFigure::new(data, opts.width, opts.height, opts.font_scale, None);
    write_figure(&fig, path_stem, opts)
}

pub(crate) struct SnapshotFigure<'a> {
    d: &'a SnapshotData,
    l: MapLayout,
    range: Option<(Real, Real)>,
}

impl<'a> SnapshotFigure<'a> {
    pub(crate) fn new(
        d: &'a SnapshotData,
        w: u32,
        h: u32,
        font_scale: f64,
        range: Option<(Real, Real)>,
    ) -> Self {
        Self {
            d,
            l: MapLayout::new(d.region.bbox(), w, h, font_scale),
            range: range.or_else(|| d.effective_range()),
        }
    }
}

/// The heatmap of `field` over the frame: RGB, white where there is no value
/// or outside the boundary.
pub(crate) fn heatmap_rgb(
    frame: &MapFrame,
    field: &GridField,
    region: &Region,
    (vmin, vmax): (Real, Real),
) -> Vec<u8> {
    let (w, h) = (frame.width as usize, frame.height as usize);
    let mut buf = vec![255u8; w * h * 3];
    let (l0, l1) = (vmin.log10(), vmax.log10());
    let lf: Vec<f64> = field
        .values
        .iter()
        .map(|&v| {
            if v.is_nan() {
                f64::NAN
            } else {
                v.max(vmin).log10()
            }
        })
        .collect();
    let (nx, ny) = (field.nx, field.ny);
    let spans = site::inside_spans(frame, region.boundary());
    let mpp = frame.metres_per_pixel;
    // Grid coordinate (in cells, 0 at the first centre) of each column.
    let us: Vec<f64> = (0..w)
        .map(|c| (frame.x_min + c as f64 * mpp - field.origin.x) / field.cell - 0.5)
        .collect();
    let axis = |u: f64, n: usize| -> Option<(usize, usize, f64)> {
        if u < -0.5 || u > n as f64 - 0.5 {
            return None;
        }
        if n == 1 {
            return Some((0, 0, 0.0));
        }
        let uc = u.clamp(0.0, (n - 1) as f64);
        let i0 = (uc.floor() as usize).min(n - 2);
        Some((i0, i0 + 1, uc - i0 as f64))
    };
    for (r, row_spans) in spans.iter().enumerate() {
        let y = frame.y_max - r as f64 * mpp;
        let v = (y - field.origin.y) / field.cell - 0.5;
        let Some((j0, j1, fy)) = axis(v, ny) else {
            continue;
        };
        for &(c0, c1) in row_spans {
            for c in c0..c1 {
                let Some((i0, i1, fx)) = axis(us[c], nx) else {
                    continue;
                };
                let q = [
                    lf[j0 * nx + i0],
                    lf[j0 * nx + i1],
                    lf[j1 * nx + i0],
                    lf[j1 * nx + i1],
                ];
                // Bilinear in log space over the neighbours that have a
                // value (renormalised), so edges of the field stay filled.
                let wts = [
                    (1.0 - fx) * (1.0 - fy),
                    fx * (1.0 - fy),
                    (1.0 - fx) * fy,
                    fx * fy,
                ];
                let (mut acc, mut wsum) = (0.0, 0.0);
                for (v, wt) in q.iter().zip(wts) {
                    if v.is_finite() {
                        acc += v * wt;
                        wsum += wt;
                    }
                }
                let lv = if wsum > 1e-9 {
                    acc / wsum
                } else if q.iter().any(|v| v.is_finite()) {
                    // Exactly on a neighbour without value: take any other.
                    q.iter()
                        .copied()
                        .find(|v| v.is_finite())
                        .unwrap_or(f64::NAN)
                } else {
                    f64::NAN
                };
                if lv.is_finite() {
                    let col = viridis((lv - l0) / (l1 - l0));
                    let k = (r * w + c) * 3;
                    buf[k] = col.0;
                    buf[k + 1] = col.1;
                    buf[k + 2] = col.2;
                }
            }
        }
    }
    buf
}

impl Figure for SnapshotFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        let (d, l) = (self.d, &self.l);
        let (f, fonts) = (&l.frame, &l.fonts);
        let z = MarkSizes::new(fonts.s);
        let clip = f.clip();

        if let (Some(field), Some(range)) = (&d.field, self.range) {
            let buf = heatmap_rgb(f, field, &d.region, range);
            if let Some(img) =
                BitMapElement::with_owned_buffer((f.left, f.top), (f.width, f.height), buf)
            {
                root.draw(&img)?;
            }
        }
        site::draw_obstacles(root, f, &d.region, fonts)?;
        site::draw_boundary(root, f, &d.region, fonts)?;

        if let Some(sq) = d.subgoal {
            let a = sq.side / 2.0;
            let c = sq.centre;
            let ring: Vec<Point> = vec![
                Point::new(c.x - a, c.y - a),
                Point::new(c.x + a, c.y - a),
                Point::new(c.x + a, c.y + a),
                Point::new(c.x - a, c.y + a),
                Point::new(c.x - a, c.y - a),
            ];
            let w = fonts.px(2.5).max(1.0);
            marks::line(
                root,
                &site::to_px(f, &ring),
                &clip,
                WHITE.to_rgba(),
                w,
                Some((w * 3.0 + 4.0, w * 2.0 + 3.0)),
                Some((BLACK.mix(0.8), 1.0)),
            )?;
        }
        for &p in &d.particles {
            let c = f.to_pixel(p);
            if clip.contains(c) {
                marks::point_mark(root, Mark::Particle, c, &z)?;
            }
        }
        if d.trajectory.len() > 1 {
            marks::line(
                root,
                &site::to_px(f, &d.trajectory),
                &clip,
                WHITE.to_rgba(),
                fonts.px(2.0).max(1.0),
                None,
                Some((BLACK.mix(0.8), 1.0)),
            )?;
        }
        if d.estimate_radius > 0.0 {
            let r_px = d.estimate_radius / f.metres_per_pixel;
            let w = fonts.px(2.0).max(1.0);
            for e in &d.estimates {
                let c = f.to_pixel(e.position);
                let inside = clip.contains((c.0 - r_px - w, c.1 - r_px - w))
                    && clip.contains((c.0 + r_px + w, c.1 + r_px + w));
                if inside {
                    // plotters' circle rasteriser draws rounder rings than a
                    // thick polyline.
                    marks::disc(root, c, r_px, None, Some((WHITE.mix(0.9), w + 2.0)))?;
                    marks::disc(root, c, r_px, None, Some((ESTIMATE.to_rgba(), w)))?;
                } else {
                    let ring = marks::circle_pts(c, r_px);
                    marks::line(
                        root,
                        &ring,
                        &clip,
                        ESTIMATE.to_rgba(),
                        w,
                        None,
                        Some((WHITE.mix(0.9), 1.0)),
                    )?;
                }
            }
        }
        for e in &d.estimates {
            let c = f.to_pixel(e.position);
            if clip.contains(c) {
                let m = if e.valid {
                    Mark::EstimateValid
                } else {
                    Mark::EstimateInvalid
                };
                marks::point_mark(root, m, c, &z)?;
            }
        }
        for s in &d.true_sources {
            let c = f.to_pixel(s.position);
            if clip.contains(c) {
                marks::point_mark(root, Mark::TrueSource, c, &z)?;
            }
        }
        for s in &d.true_sources {
            let c = f.to_pixel(s.position);
            if clip.contains(c) {
                site::label(
                    root,
                    &s.label,
                    (c.0 + z.star * 1.0, c.1 - z.star * 0.7),
                    fonts.legend,
                    BLACK,
                )?;
            }
        }
        if let Some(p) = d.pose {
            let c = f.to_pixel(p.position());
            if clip.contains(c) {
                marks::point_mark(root, Mark::Robot(p.heading), c, &z)?;
            }
        }

        crate::axes::draw_map_axes(root, f, fonts)?;
        let mut title = format!("Iteration {}", d.iteration);
        if let Some(s) = &d.subtitle {
            title.push_str(" · ");
            title.push_str(s);
        }
        site::title(root, &title, l.size.0 as i32 / 2, l.title_y, fonts)?;
        if let (Some(_), Some(range)) = (&d.field, self.range) {
            draw_log_colorbar(
                root,
                (l.colorbar_x, f.top, l.colorbar_w, f.height as i32),
                range,
                viridis,
                &d.field_label,
                fonts,
            )?;
        }

        let mut entries = Vec::new();
        if !d.particles.is_empty() {
            entries.push((Mark::Particle, "particles' source hypotheses".to_string()));
        }
        if d.trajectory.len() > 1 {
            entries.push((
                Mark::Line {
                    colour: WHITE,
                    width: fonts.px(2.0),
                    dashed: false,
                    halo: true,
                },
                "trajectory".into(),
            ));
        }
        if d.pose.is_some() {
            entries.push((Mark::Robot(0.0), "robot".into()));
        }
        if d.estimates.iter().any(|e| e.valid) {
            entries.push((Mark::EstimateValid, "estimate (valid)".into()));
        }
        if d.estimates.iter().any(|e| !e.valid) {
            entries.push((Mark::EstimateInvalid, "estimate (not valid)".into()));
        }
        if !d.estimates.is_empty() && d.estimate_radius > 0.0 {
            entries.push((
                Mark::Ring { colour: ESTIMATE },
                format!("{} m radius", fmt_len(d.estimate_radius)),
            ));
        }
        if !d.true_sources.is_empty() {
            entries.push((Mark::TrueSource, "true source".into()));
        }
        if d.subgoal.is_some() {
            entries.push((
                Mark::CellFrame {
                    colour: WHITE,
                    width: fonts.px(2.5),
                    dashed: true,
                },
                "sub-goal cell".into(),
            ));
        }
        entries.push((
            Mark::Patch {
                fill: marks::OBSTACLE,
                edge: marks::OBSTACLE_EDGE,
            },
            "obstacle".into(),
        ));
        draw_legend(
            root,
            &entries,
            fonts.px(10.0),
            l.size.0 as f64 - fonts.px(10.0),
            l.legend_top as f64,
            l.legend_rows,
            fonts.legend,
            &z,
        )
    }
}

/// The colour of the heatmap's top end (viridis at 1), for tests and callers
/// that look for the field's maximum in a rendered image.
pub const HEATMAP_MAX_COLOUR: RGBColor = RGBColor(253, 231, 37);
