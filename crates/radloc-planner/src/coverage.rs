//! The detection planner's target (beyond the paper): the free cell whose
//! visit lowers the detection-limit map
//! ([`DetectionMap`]) most per metre of path.
//!
//! * **Deficit.** A free, unmasked map point p needs the information
//!   S* = (factor / target)² for its limit to reach the target
//!   (`survey.detect_intensity`); its deficit is D(p) = max(0, S* − S(p)).
//! * **Value of a cell.** A visit to free cell c is modelled as k readings
//!   at its centre, k = δ / (v_max Δt) (the samples of crossing it), at the
//!   rate the current estimate predicts there (background and found
//!   sources: near a strong found source the readings are noisy and worth
//!   little, so the robot does not hover there). It gives point p the
//!   information ΔS: its information without the background field, times
//!   the share the field has left of the point's information so far
//!   ([`DetectionMap::profile_ratio`]; a cheap stand-in for the map's own
//!   increment). Its value is
//!   Σ_p min(D(p), ΔS) / S*: the area (in map points) it clears.
//!   When no cell is worth [`MIN_VALUE`], the map cannot be improved from
//!   where the robot can go: the planner reports it exhausted.
//! * **Choice.** Over the free cells other than the one whose centre the
//!   robot is at ([`REACHED`]) (and those
//!   the planner gave up reaching: [`SUBGOAL_PATIENCE`]), the
//!   highest value / (path cost + δ), the path cost that of the cell graph
//!   (Dijkstra, plain distances). When no cell has value (the map is at the
//!   target wherever the robot can improve it) the cheapest unvisited cell,
//!   so that `survey.stop = "cells"` still ends.

use crate::global::costs_from_start;
use crate::world::{Map, Visits};
use radloc_core::math::{Point, Real};
use radloc_filter::{DetectionMap, Estimate};

/// Map points farther than this many cell sizes from a cell's centre do
/// not count in its value.
pub const VALUE_RADIUS_CELLS: Real = 2.0;

/// A sub-goal not reached within this many iterations plus four per metre
/// of path cost is given up, and its cell is not chosen again (the robot
/// may be unable to get there).
pub const SUBGOAL_PATIENCE: usize = 40;

/// A sub-goal is reached when the robot is this close to its centre (m):
/// the visit the value models is made there.
pub const REACHED: Real = 1.0;

/// A value below this (map points) is no value.
pub const MIN_VALUE: Real = 0.5;

/// The detection planner's choice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoverageTarget {
    pub cell: usize,
    /// Map points the visit clears (see the module docs); 0 for the
    /// fallback to the cheapest unvisited cell.
    pub value: Real,
    /// Path cost from the robot's cell (m).
    pub cost: Real,
}

/// What a visit is worth: the per-cell model of the module docs.
pub struct CoverageModel<'a> {
    map: &'a Map,
    det: &'a DetectionMap,
    found: Vec<Point>,
    estimate: &'a Estimate,
    need: Real,
    readings_per_visit: Real,
    radius: Real,
}

impl<'a> CoverageModel<'a> {
    pub fn new(map: &'a Map, det: &'a DetectionMap, estimate: &'a Estimate) -> Self {
        let vmax = map
            .robot
            .actions
            .iter()
            .map(|a| a.0.abs())
            .fold(0.0, Real::max)
            .max(1e-3);
        let dt = map.detector.sample_period.max(1e-6);
        Self {
            map,
            det,
            found: estimate.found_positions(),
            estimate,
            need: det.required_information(map.survey.detect_intensity),
            readings_per_visit: (map.cells.size / (vmax * dt)).max(1.0),
            radius: VALUE_RADIUS_CELLS * map.cells.size,
        }
    }

    /// The value of a visit to free cell `cell` (map points cleared).
    pub fn value(&self, cell: usize) -> Real {
        self.value_where(cell, |_| true)
    }

    /// [`CoverageModel::value`] counting only the map points `k` with
    /// `counts(k)`.
    pub fn value_where(&self, cell: usize, counts: impl Fn(usize) -> bool) -> Real {
        let c = self.map.cells.centres()[cell];
        let rate = self.estimate.predicted_rate(c, self.map.detector.height);
        if self.need.is_nan() || self.need <= 0.0 {
            return 0.0;
        }
        let info = self.det.information();
        let w = self.readings_per_visit * self.det.reading_weight(rate);
        let h2 = self.map.detector.height * self.map.detector.height;
        let mut v = 0.0;
        self.det.for_points_near(c, self.radius, |k, p, d2| {
            let deficit = self.need - info[k];
            if deficit > 0.0 && counts(k) && !self.masked(p) {
                // The visit's information without the field, times the
                // share the field has left of the point's information so
                // far (a cheap stand-in for the local approximation's increment).
                let g = 1.0 / (d2 + h2);
                let gain = w * g * g * self.det.profile_ratio(k);
                v += deficit.min(gain);
            }
        });
        v / self.need
    }

    fn masked(&self, p: Point) -> bool {
        let r2 = self.det.config().exclusion.powi(2);
        self.found.iter().any(|s| s.dist2(p) <= r2)
    }
}

/// The sweep planner's detour: like [`coverage_target`], over the cells
/// other than the robot's own within `reach` m of path cost (and of
/// straight distance) of the robot, each valued by the map points
/// `counts` accepts (those the rest of the sweep leaves), the best at or
/// above `min_value`; None when there is none.
#[allow(clippy::too_many_arguments)]
pub fn detour_target(
    map: &Map,
    det: &DetectionMap,
    estimate: &Estimate,
    robot: Point,
    blocked: &[usize],
    reach: Real,
    min_value: Real,
    counts: impl Fn(usize) -> bool,
) -> Option<CoverageTarget> {
    let cells = &map.cells;
    let start = cells.nearest_free(robot)?;
    let own = cells.free_cell_of(robot);
    let near: Vec<usize> = (0..cells.len())
        .filter(|&k| Some(k) != own && !blocked.contains(&k))
        .filter(|&k| robot.dist(cells.centres()[k]) <= reach)
        .collect();
    if near.is_empty() {
        return None;
    }
    let cost = costs_from_start(cells, start, map.planner.eight_connected);
    let model = CoverageModel::new(map, det, estimate);
    best_per_cost(
        cells.size,
        &cost,
        near.into_iter().filter(|&k| cost[k] <= reach),
        |k| model.value_where(k, &counts),
        min_value.max(MIN_VALUE),
    )
}

/// Of the cells `candidates` (in order), the one with the highest value /
/// (path cost + `size`) among those worth at least `min_value`.
fn best_per_cost(
    size: Real,
    cost: &[Real],
    candidates: impl Iterator<Item = usize>,
    value: impl Fn(usize) -> Real,
    min_value: Real,
) -> Option<CoverageTarget> {
    let mut best: Option<(Real, CoverageTarget)> = None;
    for k in candidates {
        let value = value(k);
        if value < min_value {
            continue;
        }
        let score = value / (cost[k] + size);
        if best.is_none_or(|b| score > b.0) {
            best = Some((
                score,
                CoverageTarget {
                    cell: k,
                    value,
                    cost: cost[k],
                },
            ));
        }
    }
    best.map(|(_, t)| t)
}

/// The detection planner's next target (module docs); None when no cell has
/// value and every cell is visited, or the grid is empty.
pub fn coverage_target(
    map: &Map,
    det: &DetectionMap,
    estimate: &Estimate,
    visits: &Visits,
    robot: Point,
    blocked: &[usize],
) -> Option<CoverageTarget> {
    let cells = &map.cells;
    let start = cells.nearest_free(robot)?;
    // The cell whose centre the robot is at (the visit just made).
    let own = cells
        .free_cell_of(robot)
        .filter(|&k| robot.dist(cells.centres()[k]) <= REACHED);
    let cost = costs_from_start(cells, start, map.planner.eight_connected);
    let model = CoverageModel::new(map, det, estimate);
    let candidates = (0..cells.len())
        .filter(|&k| Some(k) != own && cost[k].is_finite() && !blocked.contains(&k));
    if let Some(t) = best_per_cost(cells.size, &cost, candidates, |k| model.value(k), MIN_VALUE) {
        return Some(t);
    }
    (0..cells.len())
        .filter(|&k| !visits.is_visited(k) && cost[k].is_finite() && !blocked.contains(&k))
        .min_by(|&a, &b| cost[a].total_cmp(&cost[b]).then(a.cmp(&b)))
        .map(|k| CoverageTarget {
            cell: k,
            value: 0.0,
            cost: cost[k],
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_core::scenario::Scenario;
    use radloc_filter::DetectionConfig;

    /// The reference site's map, with readings at 500 cps every 0.5 m over
    /// its free region except within 3 m of `hole`, and a target of 200 cps at 1 m.
    fn surveyed_but(hole: Point) -> (Map, DetectionMap, Estimate) {
        let s = Scenario::load(None, &["survey.detect_intensity=200".to_string()]).unwrap();
        let map = Map::from_scenario(&s);
        let mut det = DetectionMap::new(DetectionConfig::from_scenario(&s));
        let (min, max) = s.region.bbox();
        let mut at = Vec::new();
        let mut y = min.y;
        while y <= max.y {
            let mut x = min.x;
            while x <= max.x {
                let p = Point::new(x, y);
                if s.region.is_free(p) && p.dist(hole) > 3.0 {
                    at.push(p);
                }
                x += 0.5;
            }
            y += 0.5;
        }
        let rates = vec![500.0; at.len()];
        det.add_all(&at, &rates);
        let estimate = Estimate {
            expected_count: 0.0,
            count: 0,
            count_fallback: false,
            background: 500.0,
            sources: Vec::new(),
        };
        (map, det, estimate)
    }

    #[test]
    fn a_detour_goes_to_the_hole_within_reach_and_only_there() {
        let hole = Point::new(12.0, 3.5);
        let (map, det, est) = surveyed_but(hole);
        let visits = Visits::new(map.cells.len(), 3);
        let robot = Point::new(12.0, 8.0);
        assert!(map.cells.free_cell_of(robot) != map.cells.free_cell_of(hole));
        let all = |_: usize| true;
        let t = detour_target(&map, &det, &est, robot, &[], 6.0, 4.0, all)
            .expect("the hole is worth a detour");
        let c = map.cells.centres()[t.cell];
        assert!(c.dist(hole) <= 2.2, "target {c:?}, hole {hole:?}");
        assert!(t.value >= 4.0 && t.cost <= 6.0, "{t:?}");
        // The same cell is the detection planner's own choice.
        let global = coverage_target(&map, &det, &est, &visits, robot, &[]).unwrap();
        assert_eq!(global.cell, t.cell);
        // Out of reach, blocked, or with no point counted: no detour.
        assert!(detour_target(&map, &det, &est, robot, &[], 2.0, 4.0, all).is_none());
        assert!(
            detour_target(&map, &det, &est, robot, &[t.cell], 6.0, 4.0, all).is_none_or(|u| map
                .cells
                .centres()[u.cell]
                .dist(hole)
                <= 4.5)
        );
        assert!(detour_target(&map, &det, &est, robot, &[], 6.0, 4.0, |_| false).is_none());
        // Worth less than asked: none.
        assert!(detour_target(&map, &det, &est, robot, &[], 6.0, 1e6, all).is_none());
    }
}
