//! Rendering a figure to an RGB buffer, a PNG file and an SVG file. Every
//! file is encoded in memory and written whole
//! ([`radloc_core::files::write_atomic`]).

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::{BitMapBackend, DrawingArea, DrawingBackend, IntoDrawingArea, SVGBackend};
use plotters::style::WHITE;

use crate::error::{DrawError, DrawResult};
use crate::font::{FONT_FAMILY, SVG_FONT_FAMILY, ensure_font};
use crate::{FigureOptions, PlotError};
use radloc_core::files::write_atomic;

/// Something that draws itself on a white canvas of the size it was laid
/// out for.
pub(crate) trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult;
}

/// `stem` + `.ext` (keeps dots inside the stem, unlike `with_extension`).
pub(crate) fn with_ext(stem: &Path, ext: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Renders `fig` into a `w × h` RGB buffer (3 bytes per pixel, row-major).
pub(crate) fn render_rgb<F: Figure>(fig: &F, w: u32, h: u32) -> Result<Vec<u8>, DrawError> {
    let mut buf = vec![255u8; (w as usize) * (h as usize) * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        fig.draw(&root)?;
        root.present()?;
    }
    Ok(buf)
}

/// Renders `fig` as SVG text.
pub(crate) fn render_svg<F: Figure>(fig: &F, w: u32, h: u32) -> Result<String, DrawError> {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        fig.draw(&root)?;
        root.present()?;
    }
    Ok(fix_svg(s))
}

/// Fixes what plotters' SVG backend writes: a proper MIME type and the
/// xlink namespace for embedded images, and a font fallback list.
fn fix_svg(s: String) -> String {
    s.replacen(
        "xmlns=\"http://www.w3.org/2000/svg\"",
        "xmlns=\"http://www.w3.org/2000/svg\" xmlns:xlink=\"http://www.w3.org/1999/xlink\"",
        1,
    )
    .replace(
        "href=\"data:png;base64,",
        "xlink:href=\"data:image/png;base64,",
    )
    .replace(
        &format!("font-family=\"{FONT_FAMILY}\""),
        &format!("font-family=\"{SVG_FONT_FAMILY}\""),
    )
}

/// Encodes an RGB buffer as PNG at `path` (replaced whole: a failed write
/// leaves no truncated PNG).
pub(crate) fn write_png(path: &Path, rgb: &[u8], w: u32, h: u32) -> Result<(), PlotError> {
    use image::ImageEncoder;
    let mut png = Vec::new();
    let enc = image::codecs::png::PngEncoder::new_with_quality(
        &mut png,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Sub,
    );
    enc.write_image(rgb, w, h, image::ColorType::Rgb8)
        .map_err(|e| PlotError::Encode {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    write_file(path, &png)
}

/// Writes a finished file whole ([`write_atomic`]).
pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), PlotError> {
    write_atomic(path, bytes).map_err(|error| PlotError::Write {
        path: path.to_path_buf(),
        error,
    })
}

/// Writes `stem.png` and/or `stem.svg` as `opts` asks; returns the paths.
pub(crate) fn write_figure<F: Figure>(
    fig: &F,
    stem: &Path,
    opts: &FigureOptions,
) -> Result<Vec<PathBuf>, PlotError> {
    ensure_font()?;
    opts.check()?;
    let (w, h) = (opts.width, opts.height);
    let mut out = Vec::new();
    if opts.png {
        let path = with_ext(stem, "png");
        let rgb = render_rgb(fig, w, h).map_err(|e| PlotError::Draw {
            path: path.clone(),
            message: e.0,
        })?;
        write_png(&path, &rgb, w, h)?;
        out.push(path);
    }
    if opts.svg {
        let path = with_ext(stem, "svg");
        let svg = render_svg(fig, w, h).map_err(|e| PlotError::Draw {
            path: path.clone(),
            message: e.0,
        })?;
        write_file(&path, svg.as_bytes())?;
        out.push(path);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stems_keep_their_dots() {
        assert_eq!(
            with_ext(Path::new("out/run.3/snap_0010"), "png"),
            PathBuf::from("out/run.3/snap_0010.png")
        );
        assert_eq!(with_ext(Path::new("a.b"), "svg"), PathBuf::from("a.b.svg"));
    }
}
