//! The embedded font (DejaVu Sans) and the text styles built on it.
//!
//! The TTF is compiled into the library and registered with plotters'
//! `ab_glyph` renderer on first use, so no font needs to be installed and
//! fontconfig is never consulted. Licence: `assets/DejaVuSans-LICENSE.txt`.

use std::sync::OnceLock;

use plotters::style::{
    Color, FontStyle, FontTransform, IntoFont, RGBColor, TextStyle,
    text_anchor::{HPos, Pos, VPos},
};

use crate::PlotError;

/// The family name the embedded font is registered under.
pub const FONT_FAMILY: &str = "DejaVu Sans";

/// What SVG files name instead, so that viewers without DejaVu Sans fall back
/// to a similar sans-serif face.
pub(crate) const SVG_FONT_FAMILY: &str = "DejaVu Sans, Verdana, Arial, sans-serif";

static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTERED: OnceLock<bool> = OnceLock::new();

/// Registers the embedded font (once per process).
pub(crate) fn ensure_font() -> Result<(), PlotError> {
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, FONT_BYTES).is_ok()
    });
    if ok { Ok(()) } else { Err(PlotError::Font) }
}

/// A text style of `size` px in `colour`, anchored at `(h, v)`.
pub(crate) fn text_style(size: f64, colour: RGBColor, h: HPos, v: VPos) -> TextStyle<'static> {
    (FONT_FAMILY, size)
        .into_font()
        .color(&colour.to_rgba())
        .pos(Pos::new(h, v))
}

/// Black text of `size` px, left/top anchored.
pub(crate) fn text(size: f64) -> TextStyle<'static> {
    text_style(size, RGBColor(0, 0, 0), HPos::Left, VPos::Top)
}

/// Rotated (reading bottom to top) centred text, for vertical axis titles.
pub(crate) fn vertical_text(size: f64) -> TextStyle<'static> {
    text_style(size, RGBColor(0, 0, 0), HPos::Center, VPos::Center)
        .transform(FontTransform::Rotate270)
}

/// Font sizes (px) of one figure, scaled with its size.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fonts {
    /// The figure's scale: 1 at 1000 × 800 px.
    pub s: f64,
    pub title: f64,
    pub label: f64,
    pub tick: f64,
    pub legend: f64,
    pub small: f64,
}

impl Fonts {
    pub(crate) fn new(width: u32, height: u32, font_scale: f64) -> Self {
        let s = (width as f64 / 1000.0).min(height as f64 / 800.0).max(0.2);
        let f = s * font_scale.max(0.1);
        // Below ~11 px DejaVu Sans gets hard to read; keep a floor.
        let at_least = |v: f64, min: f64| v.max(min);
        Self {
            s,
            title: at_least(26.0 * f, 12.0),
            label: at_least(21.0 * f, 11.0),
            tick: at_least(18.0 * f, 10.0),
            legend: at_least(18.0 * f, 10.0),
            small: at_least(15.0 * f, 9.0),
        }
    }

    /// A length of `v` px at the reference size, scaled.
    pub(crate) fn px(&self, v: f64) -> f64 {
        v * self.s
    }
}
