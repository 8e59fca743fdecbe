//! The planner switch (paper §"Control algorithm"; algorithm.md §5.2).
//!
//! The global planner runs when any of these holds, checked in this order:
//! 1. the robot's current cell is visited;
//! 2. the robot is in no free cell;
//! 3. the relative mean unnormalised weight m_t / mean(m_1..m_t) exceeds
//!    ŵ_thr, in logs: `log_relative_mean_weight > ln ŵ_thr` (the filter's
//!    [`StepInfo`]).
//!
//! Else the local planner runs.

use crate::world::{Map, Mode, Visits};
use radloc_core::math::Point;
use radloc_filter::StepInfo;
use serde::{Deserialize, Serialize};

/// Which condition chose the planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SwitchReason {
    /// Condition 1: the robot's cell is visited (global).
    CellVisited,
    /// Condition 2: the robot is in no free cell (global).
    NotInFreeCell,
    /// Condition 3: the relative mean weight is above ŵ_thr (global).
    WeightRatio,
    /// None holds (local).
    Local,
}

impl SwitchReason {
    pub fn mode(self) -> Mode {
        match self {
            SwitchReason::Local => Mode::Local,
            _ => Mode::Global,
        }
    }
}

/// The switch at robot position `robot` after the filter step `step`.
pub fn switch(map: &Map, robot: Point, visits: &Visits, step: &StepInfo) -> SwitchReason {
    match map.cells.free_cell_of(robot) {
        Some(k) if visits.is_visited(k) => SwitchReason::CellVisited,
        None => SwitchReason::NotInFreeCell,
        Some(_) if step.log_relative_mean_weight > map.planner.switch_threshold.ln() => {
            SwitchReason::WeightRatio
        }
        Some(_) => SwitchReason::Local,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_core::scenario::Scenario;
    use radloc_filter::regularize::MoveCounts;

    fn step(log_rel: f64) -> StepInfo {
        StepInfo {
            iteration: 2,
            n_eff: 5000.0,
            resampled: false,
            log_mean_weight: -7.0,
            log_relative_mean_weight: log_rel,
            moves: MoveCounts::default(),
        }
    }

    #[test]
    fn the_three_conditions() {
        let s = Scenario::reference_site();
        let map = Map::from_scenario(&s);
        let c = map.cells.centres()[0];
        let mut v = Visits::new(map.cells.len(), 3);
        let low = step(0.3f64.ln());
        let high = step(0.4f64.ln());
        // Unvisited free cell, ratio 0.3 < 0.35: local.
        assert_eq!(switch(&map, c, &v, &low), SwitchReason::Local);
        assert_eq!(switch(&map, c, &v, &low).mode(), Mode::Local);
        // Ratio 0.4 > 0.35: global.
        assert_eq!(switch(&map, c, &v, &high), SwitchReason::WeightRatio);
        // At t = 1 the ratio is 1: global.
        assert_eq!(switch(&map, c, &v, &step(0.0)), SwitchReason::WeightRatio);
        // Exactly at the threshold: not above it, local.
        assert_eq!(
            switch(&map, c, &v, &step(0.35f64.ln())),
            SwitchReason::Local
        );
        // Visited cell: global whatever the ratio.
        for _ in 0..3 {
            v.record(Some(0));
        }
        assert_eq!(switch(&map, c, &v, &low), SwitchReason::CellVisited);
        assert_eq!(switch(&map, c, &v, &low).mode(), Mode::Global);
        // No free cell: (0.3, 2.5) is in the region, in a grid cell whose
        // centre lies outside the boundary.
        let p = Point::new(0.3, 2.5);
        assert!(s.region.is_free(p));
        assert_eq!(map.cells.free_cell_of(p), None);
        assert_eq!(switch(&map, p, &v, &low), SwitchReason::NotInFreeCell);
    }
}
