//! The plot area of map-like figures (map, snapshot) and its exact
//! pixel ↔ metre mapping.
//!
//! Both axes have the same scale (metres per pixel). Pixel `(px, py)` is the
//! square of side [`MapFrame::metres_per_pixel`] centred on
//! [`MapFrame::pixel_centre`]; `px` grows to the east (x), `py` to the south
//! (−y). Every mark of these figures, and every heatmap pixel, is placed
//! through this one mapping.

use radloc_core::{Point, Real, Region};

use crate::FigureOptions;
use crate::font::Fonts;

/// Where a map's plot area lies in the image and which metres it shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapFrame {
    /// Column of the plot area's leftmost pixel.
    pub left: i32,
    /// Row of the plot area's top pixel.
    pub top: i32,
    /// Width of the plot area in pixels.
    pub width: u32,
    /// Height of the plot area in pixels.
    pub height: u32,
    /// x (m) at the centre of the leftmost pixel column.
    pub x_min: Real,
    /// y (m) at the centre of the top pixel row.
    pub y_max: Real,
    /// Metres per pixel, the same on both axes.
    pub metres_per_pixel: Real,
}

impl MapFrame {
    /// The point (m) at the centre of pixel `(px, py)`.
    pub fn pixel_centre(&self, px: i32, py: i32) -> Point {
        Point::new(
            self.x_min + (px - self.left) as Real * self.metres_per_pixel,
            self.y_max - (py - self.top) as Real * self.metres_per_pixel,
        )
    }

    /// Continuous pixel coordinates of `p`; integers are pixel centres.
    pub fn to_pixel(&self, p: Point) -> (f64, f64) {
        (
            self.left as f64 + (p.x - self.x_min) / self.metres_per_pixel,
            self.top as f64 + (self.y_max - p.y) / self.metres_per_pixel,
        )
    }

    /// The pixel whose square contains `p` (it may lie outside the frame).
    pub fn pixel_of(&self, p: Point) -> (i32, i32) {
        let (x, y) = self.to_pixel(p);
        (x.round() as i32, y.round() as i32)
    }

    /// Whether pixel `(px, py)` belongs to the plot area.
    pub fn contains_pixel(&self, px: i32, py: i32) -> bool {
        px >= self.left
            && py >= self.top
            && px < self.left + self.width as i32
            && py < self.top + self.height as i32
    }

    /// x (m) at the centre of the rightmost pixel column.
    pub fn x_max(&self) -> Real {
        self.x_min + (self.width as Real - 1.0) * self.metres_per_pixel
    }

    /// y (m) at the centre of the bottom pixel row.
    pub fn y_min(&self) -> Real {
        self.y_max - (self.height as Real - 1.0) * self.metres_per_pixel
    }

    /// One past the rightmost column.
    pub(crate) fn right(&self) -> i32 {
        self.left + self.width as i32
    }

    /// One past the bottom row.
    pub(crate) fn bottom(&self) -> i32 {
        self.top + self.height as i32
    }

    /// The plot area as a clip rectangle in continuous pixel coordinates.
    pub(crate) fn clip(&self) -> crate::marks::ClipRect {
        crate::marks::ClipRect {
            x0: self.left as f64 - 0.5,
            y0: self.top as f64 - 0.5,
            x1: self.right() as f64 - 0.5,
            y1: self.bottom() as f64 - 0.5,
        }
    }
}

/// The plot area that [`draw_map`](crate::draw_map) and
/// [`draw_snapshot`](crate::draw_snapshot) use for `region` at `opts`'
/// size: the region's bounding box with a small margin, at equal scale on
/// both axes, as large as the room left by the title, axes, colour bar and
/// legend allows.
///
/// ```
/// use radloc_core::{Point, Scenario};
/// use radloc_plot::{FigureOptions, map_frame};
///
/// let site = Scenario::reference_site();
/// let f = map_frame(&site.region, &FigureOptions::default());
/// let p = Point::new(12.5, 6.5);
/// let (px, py) = f.pixel_of(p);
/// assert!(f.contains_pixel(px, py));
/// assert!(f.pixel_centre(px, py).dist(p) <= f.metres_per_pixel);
/// ```
pub fn map_frame(region: &Region, opts: &FigureOptions) -> MapFrame {
    MapLayout::new(region.bbox(), opts.width, opts.height, opts.font_scale).frame
}

/// The whole layout of a map-like figure.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MapLayout {
    pub fonts: Fonts,
    pub frame: MapFrame,
    pub size: (u32, u32),
    /// Baseline row of the title's centre.
    pub title_y: i32,
    /// Left column of the colour bar.
    pub colorbar_x: i32,
    pub colorbar_w: i32,
    /// Top row and height of the legend strip.
    pub legend_top: i32,
    pub legend_rows: usize,
}

impl MapLayout {
    pub(crate) fn new(bbox: (Point, Point), width: u32, height: u32, font_scale: f64) -> Self {
        let f = Fonts::new(width, height, font_scale);
        let title_h = f.title * 1.9;
        let left = f.tick * 2.6 + f.label * 1.4 + f.px(16.0);
        let axis_h = f.tick * 1.6 + f.label * 1.5 + f.px(10.0);
        let legend_rows = 2;
        let legend_h = legend_rows as f64 * f.legend * 1.7 + f.px(6.0);
        let bar_w = f.px(24.0).max(8.0);
        let right = f.px(18.0) + bar_w + f.px(8.0) + f.tick * 3.2 + f.label * 1.5 + f.px(8.0);
        let aw = (width as f64 - left - right).max(40.0).floor();
        let ah = (height as f64 - title_h - axis_h - legend_h - f.px(8.0))
            .max(40.0)
            .floor();

        let (min, max) = bbox;
        let (ex, ey) = ((max.x - min.x).max(1e-6), (max.y - min.y).max(1e-6));
        let pad = (0.025 * ex.max(ey)).max(0.3);
        let (bw, bh) = (ex + 2.0 * pad, ey + 2.0 * pad);
        let mpp = (bw / (aw - 1.0)).max(bh / (ah - 1.0));
        let w = ((bw / mpp).ceil() + 1.0).min(aw) as u32;
        let h = ((bh / mpp).ceil() + 1.0).min(ah) as u32;
        let centre = Point::new(0.5 * (min.x + max.x), 0.5 * (min.y + max.y));

        let block_w = left + w as f64 + right;
        let block_h = title_h + h as f64 + axis_h + legend_h;
        let x_off = ((width as f64 - block_w) / 2.0).max(0.0);
        let y_off = ((height as f64 - block_h) / 2.0).max(0.0);
        let frame = MapFrame {
            left: (x_off + left).round() as i32,
            top: (y_off + title_h).round() as i32,
            width: w,
            height: h,
            x_min: centre.x - (w as Real - 1.0) * mpp / 2.0,
            y_max: centre.y + (h as Real - 1.0) * mpp / 2.0,
            metres_per_pixel: mpp,
        };
        Self {
            fonts: f,
            frame,
            size: (width, height),
            title_y: (y_off + title_h * 0.45).round() as i32,
            colorbar_x: frame.right() + f.px(18.0).round() as i32,
            colorbar_w: bar_w.round() as i32,
            legend_top: frame.bottom() + axis_h.round() as i32,
            legend_rows,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixel_round_trip_and_equal_scale() {
        let l = MapLayout::new(
            (Point::new(0.1, 0.0), Point::new(23.3, 16.4)),
            1000,
            800,
            1.0,
        );
        let f = l.frame;
        assert!(f.width > 500 && f.height > 300, "{f:?}");
        // The whole bounding box is visible.
        assert!(f.x_min < 0.1 && f.x_max() > 23.3 && f.y_min() < 0.0 && f.y_max > 16.4);
        for (px, py) in [(f.left, f.top), (f.right() - 1, f.bottom() - 1), (600, 400)] {
            let p = f.pixel_centre(px, py);
            assert_eq!(f.pixel_of(p), (px, py));
        }
        // Equal scale: one metre is as many pixels across as up.
        let (x0, y0) = f.to_pixel(Point::new(3.0, 3.0));
        let (x1, y1) = f.to_pixel(Point::new(4.0, 4.0));
        assert!(((x1 - x0) - (y0 - y1)).abs() < 1e-9);
        // Fits in the figure with room for the colour bar.
        assert!(l.colorbar_x + l.colorbar_w < 1000);
        assert!(l.legend_top < 800);
    }

    #[test]
    fn tall_regions_are_centred_horizontally() {
        let l = MapLayout::new(
            (Point::new(0.0, 0.0), Point::new(5.0, 40.0)),
            1000,
            800,
            1.0,
        );
        let f = l.frame;
        assert!(f.width < f.height);
        assert!(f.left > 200, "{f:?}");
    }
}
