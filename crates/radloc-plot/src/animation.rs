//! An animated GIF of snapshots.

use std::io::BufWriter;
use std::path::{Path, PathBuf};

use radloc_core::Real;

use crate::font::ensure_font;
use crate::render::render_rgb;
use crate::snapshot::{SnapshotData, SnapshotFigure};
use crate::{FigureOptions, PlotError};

/// Size and pace of [`write_gif`].
#[derive(Debug, Clone, PartialEq)]
pub struct GifOptions {
    /// Frame size in pixels (default 640 × 512).
    pub width: u32,
    pub height: u32,
    /// Frames per second (default 4).
    pub fps: f64,
    /// Multiplies every font size (default 1).
    pub font_scale: f64,
    /// Loop forever (default) or play once.
    pub repeat: bool,
}

impl Default for GifOptions {
    fn default() -> Self {
        Self {
            width: 640,
            height: 512,
            fps: 4.0,
            font_scale: 1.0,
            repeat: true,
        }
    }
}

impl GifOptions {
    /// The figure options of one frame (for [`map_frame`](crate::map_frame)).
    pub fn figure_options(&self) -> FigureOptions {
        FigureOptions {
            width: self.width,
            height: self.height,
            font_scale: self.font_scale,
            png: false,
            svg: false,
        }
    }
}

/// Writes `frames` as an animated GIF at `path`, each drawn like
/// [`draw_snapshot`](crate::draw_snapshot) at the GIF's size. Frames without
/// a `color_range` share one range, the union of all frames' ranges, so
/// colours mean the same count rate throughout.
pub fn write_gif(
    frames: &[SnapshotData],
    path: &Path,
    opts: &GifOptions,
) -> Result<PathBuf, PlotError> {
    ensure_font()?;
    opts.figure_options().check()?;
    if frames.is_empty() {
        return Err(PlotError::Data("gif: no frames".into()));
    }
    if opts.width > u16::MAX as u32 || opts.height > u16::MAX as u32 {
        return Err(PlotError::Data("gif: frames larger than 65535 px".into()));
    }
    if !(opts.fps.is_finite() && opts.fps > 0.0) {
        return Err(PlotError::Data(format!("gif: fps must be positive, not {}", opts.fps)));
    }
    for fr in frames {
        fr.check()?;
    }
    let common = frames
        .iter()
        .filter(|f| f.color_range.is_none())
        .filter_map(SnapshotData::effective_range)
        .fold(None, |acc: Option<(Real, Real)>, (a, b)| {
            Some(acc.map_or((a, b), |(x, y)| (x.min(a), y.max(b))))
        });
    let (w, h) = (opts.width, opts.height);
    let encode_err = |e: gif::EncodingError| PlotError::Encode {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let file = std::fs::File::create(path).map_err(|source| PlotError::Write {
        path: path.to_path_buf(),
        source,
    })?;
    let mut enc = gif::Encoder::new(BufWriter::new(file), w as u16, h as u16, &[])
        .map_err(encode_err)?;
    if opts.repeat {
        enc.set_repeat(gif::Repeat::Infinite).map_err(encode_err)?;
    }
    let delay = (100.0 / opts.fps).round().clamp(2.0, 65535.0) as u16;
    for fr in frames {
        let range = fr.color_range.or(common);
        let fig = SnapshotFigure::new(fr, w, h, opts.font_scale, range);
        let rgb = render_rgb(&fig, w, h).map_err(|e| PlotError::Draw {
            path: path.to_path_buf(),
            message: e.0,
        })?;
        let mut frame = gif::Frame::from_rgb_speed(w as u16, h as u16, &rgb, 20);
        frame.delay = delay;
        enc.write_frame(&frame).map_err(encode_err)?;
    }
    Ok(path.to_path_buf())
}
