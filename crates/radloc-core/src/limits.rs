//! The largest sizes a scenario may ask for. Every size the algorithms
//! allocate or loop over follows from parameters a user can set (the
//! region, `survey.cell_size`, `filter.particles`, the robot's actions,
//! the sample period, ...); a scenario is checked against these limits
//! when it is validated, before anything is allocated, and a scenario
//! beyond one of them is an error that names the parameters and the limit.
//!
//! The limits are fixed (not taken from the machine), so a scenario valid
//! on one machine is valid on every other. They are far above the paper's
//! site (277 m², 29 cells, 10⁴ particles, 12 points per arc, about 440
//! systematic samples); see the table in the README.

use crate::math::Real;

/// Largest |x| or |y| of a region vertex (m): twice the Earth's
/// circumference, room for any projected frame (UTM northings are below
/// 10⁷ m).
pub const MAX_COORDINATE_M: Real = 1e8;

/// Largest width or height of a region's bounding box (m).
pub const MAX_EXTENT_M: Real = 100_000.0;

/// Most cells of the survey's cell grid (the bounding box's width over
/// `survey.cell_size` times its height over `survey.cell_size`).
pub const MAX_GRID_CELLS: Real = 1e6;

/// Largest memory estimate of the particle filter (bytes), see
/// [`filter_bytes`].
pub const MAX_FILTER_BYTES: Real = 2e9;

/// Bytes per particle, and per source slot of a particle, of the filter's
/// arrays (measured: 0.72 kB per particle at `filter.max_sources` = 10,
/// 3.5 kB at 64).
pub const PARTICLE_BYTES: Real = 200.0;
pub const SOURCE_SLOT_BYTES: Real = 52.0;

/// Most points at which one step of one action is checked against the
/// region (`v` · `detector.sample_period` / `planner.path_check_step`).
pub const MAX_ARC_POINTS: Real = 10_000.0;

/// Most steps of `robot.turn_rate` · `detector.sample_period` a full turn
/// in place may take.
pub const MAX_TURN_STEPS: Real = 10_000.0;

/// Most lines of the systematic survey (the bounding box's height over
/// `survey.line_spacing`).
pub const MAX_SYSTEMATIC_LINES: Real = 100_000.0;

/// Most samples of the systematic survey (about the free area over
/// `survey.line_spacing`, over `survey.speed` · `detector.sample_period`).
pub const MAX_SYSTEMATIC_SAMPLES: Real = 1e6;

/// Most iterations of one survey (`survey.max_iterations`; the default cap
/// is 4 × the systematic samples, so at most this too).
pub const MAX_ITERATIONS: usize = 4_000_000;

/// The particle filter's memory estimate (bytes) for `particles` particles
/// of up to `max_sources` sources each.
///
/// ```
/// use radloc_core::limits::filter_bytes;
///
/// // The paper's 10⁴ particles of up to 10 sources: about 7 MB.
/// assert_eq!(filter_bytes(10_000, 10), 7.2e6);
/// ```
pub fn filter_bytes(particles: usize, max_sources: usize) -> Real {
    particles as Real * (PARTICLE_BYTES + SOURCE_SLOT_BYTES * max_sources as Real)
}

/// Bytes as people read them: `7.2 MB`, `8 GB`.
pub fn human_bytes(b: Real) -> String {
    let units = [(1e12, "TB"), (1e9, "GB"), (1e6, "MB"), (1e3, "kB")];
    for (scale, unit) in units {
        if b >= scale {
            let v = b / scale;
            return if v >= 1e3 {
                format!("{} {unit}", crate::num::Compact(v.round()))
            } else {
                format!("{} {unit}", (v * 10.0).round() / 10.0)
            };
        }
    }
    format!("{b} B")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_read_well() {
        assert_eq!(human_bytes(7.2e6), "7.2 MB");
        assert_eq!(human_bytes(2e9), "2 GB");
        assert_eq!(human_bytes(512.0), "512 B");
        assert_eq!(human_bytes(1e300), "1e288 TB");
    }

    #[test]
    fn the_papers_site_is_far_inside_every_limit() {
        let s = crate::Scenario::reference_site();
        assert!(filter_bytes(s.filter.particles, s.filter.max_sources) < MAX_FILTER_BYTES / 100.0);
        let fastest = s.robot.actions.iter().map(|a| a.0).fold(0.0, Real::max);
        let points = fastest * s.detector.sample_period / s.planner.path_check_step;
        assert!(points < MAX_ARC_POINTS / 100.0, "{points}");
        let (lo, hi) = s.region.bbox();
        assert!(hi.x - lo.x < MAX_EXTENT_M / 1000.0);
        let grid = (s.cells().nx * s.cells().ny) as Real;
        assert!(grid < MAX_GRID_CELLS / 1000.0);
    }
}
