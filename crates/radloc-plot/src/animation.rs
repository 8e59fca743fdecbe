//! An animated GIF of snapshots.

use std::path::{Path, PathBuf};

use radloc_core::Real;

use crate::colormap::viridis;
use crate::font::ensure_font;
use crate::marks::{ESTIMATE, START};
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
        return Err(PlotError::Data(format!(
            "gif: fps must be positive, not {}",
            opts.fps
        )));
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
    let mut bytes = Vec::new();
    let mut palette = Palette::new();
    let mut enc =
        gif::Encoder::new(&mut bytes, w as u16, h as u16, &palette.rgb).map_err(encode_err)?;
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
        let indices = palette.index(&rgb);
        let mut frame = gif::Frame::from_indexed_pixels(w as u16, h as u16, indices, None);
        frame.delay = delay;
        enc.write_frame(&frame).map_err(encode_err)?;
    }
    // Writes the trailer.
    enc.into_inner().map_err(encode_err)?;
    crate::render::write_file(path, &bytes)?;
    Ok(path.to_path_buf())
}

/// One 256-colour palette for every frame: so colours do not flicker between
/// frames, and the heatmap's gradient keeps all its steps (a per-frame
/// quantiser gives few entries to colours that cover few pixels, such as the
/// colour bar's top). 144 viridis steps, 64 greys, ramps of the marks'
/// colours, and light viridis tints (translucent white over the heatmap).
struct Palette {
    rgb: Vec<u8>,
    cache: std::collections::HashMap<u32, u8>,
}

impl Palette {
    fn new() -> Self {
        let mut c: Vec<[u8; 3]> = Vec::with_capacity(256);
        for k in 0..144 {
            let v = viridis(k as f64 / 143.0);
            c.push([v.0, v.1, v.2]);
        }
        for k in 0..64 {
            let g = (k as f64 * 255.0 / 63.0).round() as u8;
            c.push([g, g, g]);
        }
        let mix = |a: [u8; 3], b: [u8; 3], t: f64| -> [u8; 3] {
            let m = |i: usize| (a[i] as f64 + (b[i] as f64 - a[i] as f64) * t).round() as u8;
            [m(0), m(1), m(2)]
        };
        let (e, s) = (
            [ESTIMATE.0, ESTIMATE.1, ESTIMATE.2],
            [START.0, START.1, START.2],
        );
        for k in 0..8 {
            c.push(mix([255, 255, 255], e, (k + 1) as f64 / 8.0));
        }
        for k in 0..8 {
            c.push(mix(e, [0, 0, 0], (k + 1) as f64 / 10.0));
        }
        for k in 0..8 {
            c.push(mix(s, [255, 255, 255], k as f64 / 9.0));
        }
        for k in 0..6 {
            let v = viridis(k as f64 / 5.0);
            for t in [0.5, 0.7, 0.85, 0.93] {
                c.push(mix([v.0, v.1, v.2], [255, 255, 255], t));
            }
        }
        debug_assert_eq!(c.len(), 256);
        Self {
            rgb: c.iter().flatten().copied().collect(),
            cache: std::collections::HashMap::new(),
        }
    }

    fn nearest(&self, p: [u8; 3]) -> u8 {
        let mut best = (i32::MAX, 0usize);
        for (k, q) in self.rgb.chunks_exact(3).enumerate() {
            let d = |i: usize| p[i] as i32 - q[i] as i32;
            // Weighted RGB distance (green counts most for lightness).
            let e = 2 * d(0) * d(0) + 4 * d(1) * d(1) + 3 * d(2) * d(2);
            if e < best.0 {
                best = (e, k);
            }
        }
        best.1 as u8
    }

    /// Palette indices of an RGB buffer.
    fn index(&mut self, rgb: &[u8]) -> Vec<u8> {
        let mut out = Vec::with_capacity(rgb.len() / 3);
        for p in rgb.chunks_exact(3) {
            let key = (p[0] as u32) << 16 | (p[1] as u32) << 8 | p[2] as u32;
            let i = match self.cache.get(&key) {
                Some(&i) => i,
                None => {
                    let i = self.nearest([p[0], p[1], p[2]]);
                    self.cache.insert(key, i);
                    i
                }
            };
            out.push(i);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::Palette;

    #[test]
    fn palette_holds_the_figure_colours_exactly() {
        let mut p = Palette::new();
        assert_eq!(p.rgb.len(), 768);
        for c in [
            [0u8, 0, 0],
            [255, 255, 255],
            [68, 1, 84],
            [253, 231, 37],
            [213, 94, 0],
        ] {
            let i = p.index(&c)[0] as usize;
            assert_eq!(&p.rgb[3 * i..3 * i + 3], &c, "{c:?}");
        }
    }
}
