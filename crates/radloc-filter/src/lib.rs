//! The regularized particle filter of radloc (Lazna & Zalud, §2; algorithm.md
//! §2-3): an unknown number of static point sources, their positions and
//! intensities, and a constant background, estimated from a detector's count
//! rate with paralyzable dead time, with per-count regularisation and birth
//! and death of source hypotheses.
//!
//! * [`particles::ParticleSet`]: the contiguous particle layout.
//! * [`filter::ParticleFilter`]: the filter, driven one measurement at a time.
//! * [`resample`], [`regularize`], [`align`], [`estimate`]: the pieces, each
//!   a pure function where possible.
//!
//! References: Ristic, Morelande & Gunatilaka, "Information driven search for
//! point sources of gamma radiation", Signal Processing 90 (2010),
//! doi:10.1016/j.sigpro.2009.10.006; Musso, Oudjane & Le Gland (2001);
//! Thrun, Burgard & Fox, *Probabilistic Robotics* (2005).

pub mod align;
pub mod bordered;
pub mod confirm;
pub mod detection;
pub mod estimate;
pub mod filter;
pub mod particles;
pub mod refine;
pub mod regularize;
pub mod resample;
pub mod simd;
pub mod view32;

pub use detection::{DetectionConfig, DetectionMap, DetectionSummary};
pub use estimate::{Estimate, EstimatedSource};
pub use filter::{FilterConfig, FilterError, ParticleFilter, StepInfo, draw_prior};
pub use particles::ParticleSet;
pub use refine::{RefineConfig, Refined, RefinedSource, refine};
pub use view32::View32;
