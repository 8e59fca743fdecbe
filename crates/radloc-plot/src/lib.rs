//! Figures of radloc: the survey map, snapshots of the filter, progress
//! plots, study plots, an animated GIF and a self-contained HTML report.
//!
//! A pure drawing library: every function takes plain data (structs defined
//! here, holding `radloc-core` types) and writes files; nothing here runs
//! the filter or the planner. Figures are written as `stem.png` and
//! `stem.svg` (see [`FigureOptions`]); map-like figures use metres on both
//! axes at the same scale, and [`map_frame`] gives their exact pixel ↔ metre
//! mapping.
//!
//! Text uses DejaVu Sans, embedded in the library (no font needs to be
//! installed; fontconfig is never used). Colours are colour-blind safe:
//! viridis for count rates, ColorBrewer Blues for sample counts, Okabe–Ito
//! for categories.
//!
//! Units: metres for positions, counts per second (cps) for rates.

mod axes;
mod chart;
mod base64;
mod colorbar;
mod colormap;
mod error;
mod font;
mod frame;
mod legend;
mod map;
mod marks;
mod options;
mod render;
mod site;
mod snapshot;

pub use base64::base64_encode;
pub use colorbar::{LogTick, log_ticks};
pub use colormap::{OKABE_ITO, blues, series_colour, viridis};
pub use error::PlotError;
pub use font::FONT_FAMILY;
pub use frame::{MapFrame, map_frame};
pub use map::{LabelledPoint, MapData, draw_map};
pub use options::FigureOptions;
pub use snapshot::{
    CellSquare, Estimate, GridField, HEATMAP_MAX_COLOUR, SnapshotData, draw_snapshot,
};
mod animation;
mod progress;
mod report;
mod study;

pub use animation::{GifOptions, write_gif};
pub use progress::{ErrorSeries, ProgressData, draw_progress};
pub use report::{FigureImage, Report, ReportFigure, html_escape};
pub use study::{
    FalsePositiveMeasure, PlannerStudy, StudyData, draw_error_pattern, draw_iteration_histogram,
};
