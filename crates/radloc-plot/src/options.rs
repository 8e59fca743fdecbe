//! Size and output options shared by every figure.

/// How a figure is rendered and which files are written.
///
/// The PNG is `width × height` pixels; the SVG has the same size in user
/// units, so both show the same layout.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureOptions {
    /// Width in pixels (default 1000).
    pub width: u32,
    /// Height in pixels (default 800).
    pub height: u32,
    /// Multiplies every font size (default 1). Sizes already scale with the
    /// figure; use this to make text larger or smaller than that.
    pub font_scale: f64,
    /// Write `stem.png` (default true).
    pub png: bool,
    /// Write `stem.svg` (default true).
    pub svg: bool,
}

impl Default for FigureOptions {
    fn default() -> Self {
        Self {
            width: 1000,
            height: 800,
            font_scale: 1.0,
            png: true,
            svg: true,
        }
    }
}

impl FigureOptions {
    /// Default options at another size.
    pub fn with_size(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            ..Self::default()
        }
    }

    pub(crate) fn check(&self) -> Result<(), crate::PlotError> {
        if self.width < 200 || self.height < 160 {
            return Err(crate::PlotError::Data(format!(
                "figure size {}×{} px is too small (at least 200×160)",
                self.width, self.height
            )));
        }
        if self.width > 16384 || self.height > 16384 {
            return Err(crate::PlotError::Data(format!(
                "figure size {}×{} px is too large (at most 16384 on a side)",
                self.width, self.height
            )));
        }
        if !(self.font_scale.is_finite() && self.font_scale > 0.0) {
            return Err(crate::PlotError::Data(format!(
                "font_scale must be positive, not {}",
                self.font_scale
            )));
        }
        Ok(())
    }
}
