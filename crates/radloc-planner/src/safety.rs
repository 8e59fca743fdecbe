//! Hard safety (algorithm.md §5.3, Decision): which candidate actions the
//! robot may take at all.
//!
//! An action (v, ω) is *feasible* at a pose when its exact arc over Δt,
//! sampled every `planner.path_check_step` metres (see
//! [`arc_points`](crate::kinematics::arc_points)), stays in the free region:
//! inside the closed outer boundary and off every closed obstacle
//! ([`Region::path_is_free`]: each chord between consecutive samples is
//! checked, so a sampled arc never cuts a corner of the region between two
//! free samples). Infeasible actions are removed before any criterion is
//! evaluated. When no forward action is feasible the robot turns in place,
//! v = 0, ω = ±`robot.turn_rate`, towards the goal side
//! ([`turn_towards`]) or, without a goal, towards the side that reaches a
//! feasible heading first ([`turn_towards_opening`]).

use crate::kinematics::{arc, arc_points};
use crate::world::{Command, Map};
use radloc_core::geometry::Region;
use radloc_core::math::{Point, Pose, Real, wrap_angle};

/// A feasible candidate action and where it ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Index of the action in `robot.actions`.
    pub index: usize,
    pub command: Command,
    /// Pose after Δt.
    pub end: Pose,
}

/// Whether driving (v, ω) for `dt` from `pose` keeps the robot in the free
/// region, with the arc sampled every `step` metres.
pub fn action_is_feasible(region: &Region, pose: Pose, v: Real, omega: Real, dt: Real, step: Real) -> bool {
    region.path_is_free(&arc_points(pose, v, omega, dt, step))
}

/// The feasible candidates of `map.robot.actions` at `pose`, into `out`
/// (cleared first), in the order of the action list.
pub fn feasible_candidates(map: &Map, pose: Pose, out: &mut Vec<Candidate>) {
    out.clear();
    let dt = map.detector.sample_period;
    let step = map.planner.path_check_step;
    for (index, &(v, omega)) in map.robot.actions.iter().enumerate() {
        if action_is_feasible(&map.region, pose, v, omega, dt, step) {
            out.push(Candidate {
                index,
                command: Command { v, omega },
                end: arc(pose, v, omega, dt),
            });
        }
    }
}

/// Turn in place towards `goal`: ω = +turn_rate when the goal lies to the
/// left of the heading (or straight behind, or on the robot), −turn_rate
/// when to the right.
pub fn turn_towards(pose: Pose, goal: Point, turn_rate: Real) -> Command {
    let d = goal - pose.position();
    let side = if d.x == 0.0 && d.y == 0.0 {
        0.0
    } else {
        wrap_angle(d.y.atan2(d.x) - pose.heading)
    };
    Command {
        v: 0.0,
        omega: if side >= 0.0 { turn_rate } else { -turn_rate },
    }
}

/// Turn in place towards the side on which a forward action becomes
/// feasible after fewer turns of `turn_rate · Δt` (left on a tie, or when
/// neither side finds one within a full turn).
pub fn turn_towards_opening(map: &Map, pose: Pose) -> Command {
    let rate = map.robot.turn_rate;
    let dt = map.detector.sample_period;
    let step = map.planner.path_check_step;
    let turn = rate * dt;
    let max_turns = ((std::f64::consts::TAU / turn).ceil() as usize).max(1);
    let feasible_at = |heading: Real| {
        let p = Pose::new(pose.x, pose.y, heading);
        map.robot
            .actions
            .iter()
            .any(|&(v, w)| action_is_feasible(&map.region, p, v, w, dt, step))
    };
    for k in 1..=max_turns {
        let a = k as Real * turn;
        if feasible_at(wrap_angle(pose.heading + a)) {
            return Command { v: 0.0, omega: rate };
        }
        if feasible_at(wrap_angle(pose.heading - a)) {
            return Command { v: 0.0, omega: -rate };
        }
    }
    Command { v: 0.0, omega: rate }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Map;
    use radloc_core::scenario::Scenario;

    fn square(x0: Real, y0: Real, s: Real) -> Vec<Point> {
        vec![
            Point::new(x0, y0),
            Point::new(x0 + s, y0),
            Point::new(x0 + s, y0 + s),
            Point::new(x0, y0 + s),
        ]
    }

    #[test]
    fn facing_a_wall_nothing_is_feasible() {
        let r = Region::new(&square(0.0, 0.0, 10.0), &[]).unwrap();
        // 0.3 m from the east wall, facing it: every forward action leaves.
        let p = Pose::new(9.7, 5.0, 0.0);
        for &(v, w) in &[(0.6, 0.0), (0.5, 0.3927), (0.4, 0.7854)] {
            assert!(!action_is_feasible(&r, p, v, w, 1.0, 0.1));
        }
        // Facing away, all are.
        let q = Pose::new(9.7, 5.0, std::f64::consts::PI);
        assert!(action_is_feasible(&r, q, 0.6, 0.0, 1.0, 0.1));
    }

    #[test]
    fn obstacles_block_arcs() {
        let r = Region::new(&square(0.0, 0.0, 10.0), &[square(5.0, 4.0, 2.0)]).unwrap();
        assert!(!action_is_feasible(&r, Pose::new(4.6, 5.0, 0.0), 0.6, 0.0, 1.0, 0.1));
        assert!(action_is_feasible(&r, Pose::new(4.6, 5.0, 0.5 * std::f64::consts::PI), 0.6, 0.0, 1.0, 0.1));
    }

    #[test]
    fn turning_sides() {
        let p = Pose::new(0.0, 0.0, 0.0);
        assert!(turn_towards(p, Point::new(1.0, 1.0), 0.7).omega > 0.0);
        assert!(turn_towards(p, Point::new(1.0, -1.0), 0.7).omega < 0.0);
        assert_eq!(turn_towards(p, Point::new(1.0, -1.0), 0.7).v, 0.0);
        // In the south-east corner facing east: the opening is to the left (north-west).
        let s = Scenario::reference_site();
        let mut map = Map::from_scenario(&s);
        map.region = Region::new(&square(0.0, 0.0, 10.0), &[]).unwrap();
        let c = turn_towards_opening(&map, Pose::new(9.8, 0.3, -0.2));
        assert!(c.omega > 0.0 && c.v == 0.0);
        let c = turn_towards_opening(&map, Pose::new(9.8, 9.7, 0.2));
        assert!(c.omega < 0.0);
    }

    #[test]
    fn candidate_paths_never_leave_the_reference_site() {
        // A dense set of poses over the reference site's bounding box: every
        // candidate reported feasible has a finely sampled path in the free
        // region (checked at 1 cm, ten times finer than the planner's step).
        let s = Scenario::reference_site();
        let map = Map::from_scenario(&s);
        let (min, max) = s.region.bbox();
        let mut out = Vec::new();
        let mut checked = 0;
        let mut x = min.x;
        while x <= max.x {
            let mut y = min.y;
            while y <= max.y {
                let p = Point::new(x, y);
                if s.region.is_free(p) {
                    for k in 0..8 {
                        let pose = Pose::new(x, y, k as Real * std::f64::consts::FRAC_PI_4 + 0.1);
                        feasible_candidates(&map, pose, &mut out);
                        for c in &out {
                            let pts = arc_points(pose, c.command.v, c.command.omega, 1.0, 0.01);
                            assert!(pts.iter().all(|&q| s.region.is_free(q)), "{pose:?} {c:?}");
                            checked += 1;
                        }
                    }
                }
                y += 0.37;
            }
            x += 0.37;
        }
        assert!(checked > 5000, "{checked}");
    }
}
