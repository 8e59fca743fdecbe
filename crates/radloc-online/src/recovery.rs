//! The command for a robot reported outside the free region.
//!
//! Inside the region the planners never leave it (hard safety), but a real
//! robot's localization can jump: a pose outside the boundary or inside an
//! obstacle. Such a measurement is not used; the reply steers back the way
//! the global planner does for condition 2 of the switch (the robot in no
//! free cell): towards the centre of the free cell nearest the robot. Of the
//! robot's actions (`robot.actions`) and the turn in place towards that
//! centre, the one whose end pose after Δt is nearest the centre is taken
//! (ties to the earlier action, the turn in place last). No action is
//! feasible from outside the free region, so feasibility is not asked.

use radloc_core::math::{Point, Pose};
use radloc_planner::kinematics::arc;
use radloc_planner::safety::turn_towards;
use radloc_planner::{Command, Map};

/// Where a robot at `p` outside the free region is steered: the centre of
/// the nearest free cell (the region's centroid if there is none).
pub fn recovery_target(map: &Map, p: Point) -> Point {
    match map.cells.nearest_free(p) {
        Some(k) => map.cells.centres()[k],
        None => map.region.centroid(),
    }
}

/// The command that leads a robot at `pose` back inside (module docs).
///
/// ```
/// use radloc_core::{math::Pose, Scenario};
/// use radloc_online::recovery::{back_inside, recovery_target};
/// use radloc_planner::{kinematics::arc, Map};
///
/// let map = Map::from_scenario(&Scenario::reference_site());
/// let outside = Pose::new(-5.0, -5.0, 0.0);
/// let c = back_inside(&map, outside);
/// let goal = recovery_target(&map, outside.position());
/// let end = arc(outside, c.v, c.omega, map.detector.sample_period);
/// assert!(end.position().dist(goal) <= outside.position().dist(goal));
/// ```
pub fn back_inside(map: &Map, pose: Pose) -> Command {
    let goal = recovery_target(map, pose.position());
    let dt = map.detector.sample_period;
    let turn = turn_towards(pose, goal, map.robot.turn_rate);
    let candidates = map
        .robot
        .actions
        .iter()
        .map(|&(v, omega)| Command { v, omega })
        .chain(std::iter::once(turn));
    let mut best = turn;
    let mut best_d = f64::INFINITY;
    for c in candidates {
        let d = arc(pose, c.v, c.omega, dt).position().dist(goal);
        if d < best_d {
            best = c;
            best_d = d;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_core::Scenario;

    #[test]
    fn heads_back_from_every_side() {
        let s = Scenario::reference_site();
        let map = Map::from_scenario(&s);
        let (min, max) = s.region.bbox();
        let dt = map.detector.sample_period;
        // Poses outside the bounding box, facing towards and away from it.
        for &(x, y) in &[
            (min.x - 3.0, min.y - 3.0),
            (max.x + 2.0, 0.5 * (min.y + max.y)),
            (0.5 * (min.x + max.x), max.y + 4.0),
        ] {
            for k in 0..8 {
                let pose = Pose::new(x, y, k as f64 * std::f64::consts::FRAC_PI_4);
                let goal = recovery_target(&map, pose.position());
                let c = back_inside(&map, pose);
                let d0 = pose.position().dist(goal);
                let d1 = arc(pose, c.v, c.omega, dt).position().dist(goal);
                assert!(d1 <= d0 + 1e-12, "{pose:?} {c:?}");
                // Facing away, it turns in place rather than driving off.
                if c.v == 0.0 {
                    assert_eq!(c.omega.abs(), map.robot.turn_rate);
                }
            }
        }
        // Facing the goal, it drives forward.
        let p = Point::new(min.x - 3.0, min.y - 3.0);
        let g = recovery_target(&map, p);
        let pose = Pose::new(p.x, p.y, (g.y - p.y).atan2(g.x - p.x));
        assert!(back_inside(&map, pose).v > 0.0);
    }
}
