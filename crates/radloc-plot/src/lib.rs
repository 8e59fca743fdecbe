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
//!
//! | figure | function | data |
//! |---|---|---|
//! | survey map (paper Fig. 1a) | [`draw_map`] | [`MapData`] |
//! | snapshot (paper Fig. 1b–d) | [`draw_snapshot`] | [`SnapshotData`] |
//! | progress of a survey | [`draw_progress`] | [`ProgressData`] |
//! | error pattern (paper Fig. 3) | [`draw_error_pattern`] | [`StudyData`] |
//! | iterations per planner | [`draw_iteration_histogram`] | [`StudyData`] |
//! | animation | [`write_gif`] | `[SnapshotData]` |
//! | HTML report | [`Report::write`] | [`Report`] |
//!
//! ```
//! use radloc_core::{Point, Scenario};
//! use radloc_plot::{FigureOptions, GridField, LabelledPoint, SnapshotData, draw_snapshot};
//!
//! let site = Scenario::reference_site();
//! let s1 = Point::new(12.5, 6.5);
//! let mut snap = SnapshotData::new(site.region.clone(), 42);
//! snap.field = Some(GridField::over_region(&site.region, 100, |p| {
//!     500.0 + 19_000.0 / (p.dist2(s1) + 0.25)
//! }));
//! snap.true_sources = vec![LabelledPoint::new("S1", s1)];
//! let stem = std::env::temp_dir().join("radloc-plot-doc-snapshot");
//! let written = draw_snapshot(&snap, &stem, &FigureOptions::default())?;
//! assert_eq!(written.len(), 2); // stem.png and stem.svg
//! # for f in &written {
//! #     std::fs::remove_file(f).ok();
//! # }
//! # Ok::<(), radloc_plot::PlotError>(())
//! ```

mod axes;
mod chart;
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
