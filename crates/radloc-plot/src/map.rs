//! The survey map (the paper's Fig. 1a): region, obstacles, free cells
//! shaded by the samples taken in each, visited cells framed, true sources,
//! start pose and trajectory.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::{DrawingArea, DrawingBackend};
use plotters::style::text_anchor::{HPos, VPos};
use plotters::style::{Color, RGBColor};
use radloc_core::geometry::CellGrid;
use radloc_core::{Point, Pose, Region};

use crate::colorbar::draw_count_colorbar;
use crate::colormap::{blues, luminance};
use crate::error::DrawResult;
use crate::font::text_style;
use crate::frame::MapLayout;
use crate::legend::draw_legend;
use crate::marks::{self, BLACK, Mark, MarkSizes, VISITED, WHITE};
use crate::render::{Figure, write_figure};
use crate::site;
use crate::{FigureOptions, PlotError};

/// A point with a name (a true source, S1, S2, …).
#[derive(Debug, Clone, PartialEq)]
pub struct LabelledPoint {
    pub label: String,
    pub position: Point,
}

impl LabelledPoint {
    pub fn new(label: impl Into<String>, position: Point) -> Self {
        Self {
            label: label.into(),
            position,
        }
    }
}

/// What [`draw_map`] shows.
#[derive(Debug, Clone)]
pub struct MapData {
    pub region: Region,
    /// The survey's cells; only free cells are drawn.
    pub cells: CellGrid,
    /// Samples taken in each free cell, indexed like `cells.centres()`.
    pub samples: Vec<usize>,
    /// s_min: a cell with at least this many samples counts as visited.
    pub min_samples: usize,
    /// True sources (may be empty).
    pub sources: Vec<LabelledPoint>,
    pub start: Option<Pose>,
    /// The robot's path (may be empty).
    pub trajectory: Vec<Point>,
    /// Write each cell's sample count in it (when the cell is large enough).
    pub show_counts: bool,
    /// Default: "Survey map".
    pub title: Option<String>,
}

impl MapData {
    /// A map with no samples, sources, start or trajectory; s_min = 3.
    pub fn new(region: Region, cells: CellGrid) -> Self {
        let n = cells.len();
        Self {
            region,
            cells,
            samples: vec![0; n],
            min_samples: 3,
            sources: Vec::new(),
            start: None,
            trajectory: Vec::new(),
            show_counts: true,
            title: None,
        }
    }
}

/// Draws the survey map into `stem.png` / `stem.svg`.
///
/// Cells are squares of side `cells.size`, shaded (ColorBrewer Blues) by
/// their sample count, with a discrete colour bar; visited cells (at least
/// `min_samples` samples) get a vermillion frame. Equal scale on both axes,
/// in metres.
pub fn draw_map(
    data: &MapData,
    path_stem: &Path,
    opts: &FigureOptions,
) -> Result<Vec<PathBuf>, PlotError> {
    if data.samples.len() != data.cells.len() {
        return Err(PlotError::Data(format!(
            "map: {} sample counts for {} free cells",
            data.samples.len(),
            data.cells.len()
        )));
    }
    let layout = MapLayout::new(data.region.bbox(), opts.width, opts.height, opts.font_scale);
    write_figure(&MapFigure { d: data, l: layout }, path_stem, opts)
}

struct MapFigure<'a> {
    d: &'a MapData,
    l: MapLayout,
}

impl MapFigure<'_> {
    fn max_count(&self) -> usize {
        self.d
            .samples
            .iter()
            .copied()
            .max()
            .unwrap_or(0)
            .max(self.d.min_samples)
            .max(1)
    }

    fn cell_colour(&self, c: usize) -> RGBColor {
        if c == 0 {
            WHITE
        } else {
            blues(0.12 + 0.88 * c as f64 / self.max_count() as f64)
        }
    }
}

impl Figure for MapFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        let (d, l) = (self.d, &self.l);
        let (f, fonts) = (&l.frame, &l.fonts);
        let z = MarkSizes::new(fonts.s);
        let half = d.cells.size / 2.0;
        let side_px = d.cells.size / f.metres_per_pixel;
        let grid_edge = RGBColor(170, 170, 170);

        // Cells, trimmed to the boundary.
        let boundary = d.region.boundary();
        let square = |c: Point, inset: f64| {
            let h = half - inset;
            site::clip_to_rect(boundary, (c.x - h, c.y - h, c.x + h, c.y + h))
        };
        for (k, &c) in d.cells.centres().iter().enumerate() {
            let poly = site::to_px(f, &square(c, 0.0));
            if poly.len() >= 3 {
                let col = self.cell_colour(d.samples[k]);
                marks::polygon(
                    root,
                    &poly,
                    Some(col.to_rgba()),
                    Some((grid_edge.to_rgba(), 1.0)),
                )?;
            }
        }
        // Visited frames, inset so that neighbours' frames stay apart.
        let inset = (side_px * 0.08).clamp(1.5, fonts.px(6.0)) * f.metres_per_pixel;
        let fw = fonts.px(3.0).max(1.0);
        for (k, &c) in d.cells.centres().iter().enumerate() {
            if d.samples[k] >= d.min_samples && d.min_samples > 0 {
                let mut ring = site::to_px(f, &square(c, inset));
                if let Some(&first) = ring.first() {
                    ring.push(first);
                    marks::line(root, &ring, &f.clip(), VISITED.to_rgba(), fw, None, None)?;
                }
            }
        }
        // Counts.
        if d.show_counts && side_px >= fonts.small * 2.2 {
            for (k, &c) in d.cells.centres().iter().enumerate() {
                let col = self.cell_colour(d.samples[k]);
                let tc = if luminance(col) < 0.3 {
                    WHITE
                } else {
                    RGBColor(40, 40, 40)
                };
                let (x, y) = f.pixel_of(c);
                let style = text_style(fonts.small, tc, HPos::Center, VPos::Center);
                root.draw_text(&d.samples[k].to_string(), &style, (x, y))?;
            }
        }

        site::draw_obstacles(root, f, &d.region, fonts)?;
        site::draw_boundary(root, f, &d.region, fonts)?;

        let clip = f.clip();
        if d.trajectory.len() > 1 {
            let pts = site::to_px(f, &d.trajectory);
            marks::line(
                root,
                &pts,
                &clip,
                RGBColor(40, 40, 40).mix(0.85),
                fonts.px(1.6).max(1.0),
                None,
                None,
            )?;
        }
        if let Some(s) = d.start {
            let c = f.to_pixel(s.position());
            if clip.contains(c) {
                marks::point_mark(root, Mark::Start(s.heading), c, &z)?;
            }
        }
        for s in &d.sources {
            let c = f.to_pixel(s.position);
            if clip.contains(c) {
                marks::point_mark(root, Mark::TrueSource, c, &z)?;
                site::label(
                    root,
                    &s.label,
                    (c.0 + z.star * 1.0, c.1 - z.star * 0.7),
                    fonts.legend,
                    BLACK,
                )?;
            }
        }

        crate::axes::draw_map_axes(root, f, fonts)?;
        let title = d.title.as_deref().unwrap_or("Survey map");
        site::title(root, title, l.size.0 as i32 / 2, l.title_y, fonts)?;
        draw_count_colorbar(
            root,
            (l.colorbar_x, f.top, l.colorbar_w, f.height as i32),
            self.max_count(),
            &|c| self.cell_colour(c),
            "samples per cell",
            fonts,
        )?;

        let mut entries = vec![
            (
                Mark::Line {
                    colour: BLACK,
                    width: fonts.px(2.5),
                    dashed: false,
                    halo: false,
                },
                "boundary".to_string(),
            ),
            (
                Mark::Patch {
                    fill: marks::OBSTACLE,
                    edge: marks::OBSTACLE_EDGE,
                },
                "obstacle".to_string(),
            ),
            (
                Mark::Patch {
                    fill: WHITE,
                    edge: grid_edge,
                },
                format!("free cell ({} m)", fmt_len(d.cells.size)),
            ),
            (
                Mark::CellFrame {
                    colour: VISITED,
                    width: fw,
                    dashed: false,
                },
                format!("visited (≥ {} samples)", d.min_samples),
            ),
        ];
        if d.trajectory.len() > 1 {
            entries.push((
                Mark::Line {
                    colour: RGBColor(40, 40, 40),
                    width: fonts.px(1.6),
                    dashed: false,
                    halo: false,
                },
                "trajectory".into(),
            ));
        }
        if d.start.is_some() {
            entries.push((Mark::Start(0.0), "start".into()));
        }
        if !d.sources.is_empty() {
            entries.push((Mark::TrueSource, "true source".into()));
        }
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

/// A length in metres without trailing zeros.
pub(crate) fn fmt_len(v: f64) -> String {
    let s = format!("{v:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}
