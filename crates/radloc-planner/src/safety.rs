//! Hard safety (algorithm.md §5.3, Decision): which candidate actions the
//! robot may take at all.
//!
//! An action (v, ω) is *feasible* at a pose when its exact arc over Δt,
//! sampled every `planner.path_check_step` metres (see
//! [`arc_points`]), stays in the free region:
//! inside the closed outer boundary and off every closed obstacle
//! ([`Region::path_is_free`]: each chord between consecutive samples is
//! checked, so a sampled arc never cuts a corner of the region between two
//! free samples). A chord misses the arc by up to its sagitta (2.5 mm for
//! 0.1 m chords of the tightest arc), enough to clip an obstacle's corner,
//! so a turning action must also pass an exact test: its circular arc
//! crosses or touches no edge of any ring ([`arc_hits_rings`]). Infeasible
//! actions are removed before any criterion is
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
/// region: the arc sampled every `step` metres is a free polyline
/// ([`Region::path_is_free`]) and, for ω ≠ 0, the exact arc meets no ring.
pub fn action_is_feasible(
    region: &Region,
    pose: Pose,
    v: Real,
    omega: Real,
    dt: Real,
    step: Real,
) -> bool {
    region.path_is_free(&arc_points(pose, v, omega, dt, step))
        && (omega.abs() < 1e-12 || v == 0.0 || !arc_hits_rings(region, pose, v, omega, dt))
}

/// Whether the circular arc driven by (v, ω ≠ 0) for `dt` from `pose`
/// crosses or touches an edge of the outer boundary or of an obstacle,
/// apart from at its start point. Exact up to round-off: the circle is
/// intersected with every edge and the intersections are kept when they
/// fall within the arc's sweep.
pub fn arc_hits_rings(region: &Region, pose: Pose, v: Real, omega: Real, dt: Real) -> bool {
    let rho = v / omega;
    let (s, c) = pose.heading.sin_cos();
    let centre = Point::new(pose.x - rho * s, pose.y + rho * c);
    let r = rho.abs();
    let sweep = (omega * dt).abs();
    let rings =
        std::iter::once(region.boundary()).chain(region.obstacles().iter().map(|o| o.as_slice()));
    for ring in rings {
        let n = ring.len();
        for i in 0..n {
            let (a, b) = (ring[i], ring[(i + 1) % n]);
            if edge_meets_arc(a, b, centre, rho, pose.heading, omega, r, sweep) {
                return true;
            }
        }
    }
    false
}

/// Whether segment ab meets the arc of signed radius `rho` about `centre`
/// that starts at heading `heading` and sweeps `sweep` rad in the sense of
/// `omega` (its start point excluded).
fn edge_meets_arc(
    a: Point,
    b: Point,
    centre: Point,
    rho: Real,
    heading: Real,
    omega: Real,
    r: Real,
    sweep: Real,
) -> bool {
    let d = b - a;
    let f = a - centre;
    let qa = d.x * d.x + d.y * d.y;
    let qb = 2.0 * (d.x * f.x + d.y * f.y);
    let qc = f.x * f.x + f.y * f.y - r * r;
    let disc = qb * qb - 4.0 * qa * qc;
    if disc < 0.0 || qa == 0.0 {
        return false;
    }
    let sq = disc.sqrt();
    let tau = std::f64::consts::TAU;
    for u in [(-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)] {
        if !(-1e-12..=1.0 + 1e-12).contains(&u) {
            continue;
        }
        let q = a + d * u - centre;
        // A point of the arc is centre + rho (sin φ, −cos φ), φ = heading + ω t.
        let phi = (q.x / rho).atan2(-q.y / rho);
        let turned = if omega > 0.0 {
            (phi - heading).rem_euclid(tau)
        } else {
            (heading - phi).rem_euclid(tau)
        };
        let turned = if turned > tau - 1e-12 { 0.0 } else { turned };
        if turned > 1e-12 && turned <= sweep + 1e-12 {
            return true;
        }
    }
    false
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
            return Command {
                v: 0.0,
                omega: rate,
            };
        }
        if feasible_at(wrap_angle(pose.heading - a)) {
            return Command {
                v: 0.0,
                omega: -rate,
            };
        }
    }
    Command {
        v: 0.0,
        omega: rate,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Map;
    use radloc_core::scenario::Scenario;

    use radloc_core::geometry::square_ring as square;

    #[test]
    fn facing_a_wall_nothing_is_feasible() {
        let r = Region::new(&square(0.0, 0.0, 10.0), &[]).unwrap();
        // 0.3 m from the east wall, facing it: every forward action leaves.
        let p = Pose::new(9.7, 5.0, 0.0);
        for &(v, w) in &[
            (0.6, 0.0),
            (0.5, std::f64::consts::FRAC_PI_8),
            (0.4, std::f64::consts::FRAC_PI_4),
        ] {
            assert!(!action_is_feasible(&r, p, v, w, 1.0, 0.1));
        }
        // Facing away, all are.
        let q = Pose::new(9.7, 5.0, std::f64::consts::PI);
        assert!(action_is_feasible(&r, q, 0.6, 0.0, 1.0, 0.1));
    }

    #[test]
    fn exact_arc_test_catches_a_clipped_corner() {
        // A pose from a closed-loop run: the tight right arc (0.4, −π/4)
        // passes 0.1 mm inside the corner (9, 2) of an obstacle; 0.1 m chords
        // miss it (sagitta 2.5 mm), the exact test does not.
        let r = Region::new(
            &square(0.0, 0.0, 24.0),
            &[vec![
                Point::new(9.0, 2.0),
                Point::new(11.0, 2.0),
                Point::new(11.0, 3.0),
                Point::new(9.0, 3.0),
            ]],
        )
        .unwrap();
        let pose = Pose::new(
            8.909637815085201,
            2.1227999379137947,
            -std::f64::consts::FRAC_PI_4,
        );
        let (v, w) = (0.4, -std::f64::consts::FRAC_PI_4);
        assert!(r.path_is_free(&arc_points(pose, v, w, 1.0, 0.1)));
        assert!(!r.path_is_free(&arc_points(pose, v, w, 1.0, 0.001)));
        assert!(arc_hits_rings(&r, pose, v, w, 1.0));
        assert!(!action_is_feasible(&r, pose, v, w, 1.0, 0.1));
        // The same arc well clear of the obstacle meets nothing.
        let clear = Pose::new(5.0, 12.0, 0.3);
        assert!(!arc_hits_rings(&r, clear, v, w, 1.0));
        assert!(!arc_hits_rings(&r, clear, v, -w, 1.0));
        // An arc that ends just past a wall: hit by both tests.
        let wall = Pose::new(23.7, 12.0, 0.0);
        assert!(arc_hits_rings(
            &r,
            wall,
            0.5,
            std::f64::consts::FRAC_PI_8,
            1.0
        ));
    }

    #[test]
    fn obstacles_block_arcs() {
        let r = Region::new(&square(0.0, 0.0, 10.0), &[square(5.0, 4.0, 2.0)]).unwrap();
        assert!(!action_is_feasible(
            &r,
            Pose::new(4.6, 5.0, 0.0),
            0.6,
            0.0,
            1.0,
            0.1
        ));
        assert!(action_is_feasible(
            &r,
            Pose::new(4.6, 5.0, 0.5 * std::f64::consts::PI),
            0.6,
            0.0,
            1.0,
            0.1
        ));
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

    fn check_candidates_stay_free(region: &Region, map: &Map, spacing: Real) -> usize {
        let (min, max) = region.bbox();
        let mut out = Vec::new();
        let mut checked = 0;
        let mut x = min.x;
        while x <= max.x {
            let mut y = min.y;
            while y <= max.y {
                if region.is_free(Point::new(x, y)) {
                    for k in 0..8 {
                        let pose = Pose::new(x, y, k as Real * std::f64::consts::FRAC_PI_4 + 0.1);
                        feasible_candidates(map, pose, &mut out);
                        for c in &out {
                            // 5 mm chords: a sagitta of 6 µm.
                            let pts = arc_points(pose, c.command.v, c.command.omega, 1.0, 0.005);
                            assert!(region.path_is_free(&pts), "{pose:?} {c:?}");
                            checked += 1;
                        }
                    }
                }
                y += spacing;
            }
            x += spacing;
        }
        checked
    }

    #[test]
    fn candidate_paths_never_leave_the_region() {
        // Dense sets of poses: every candidate reported feasible has a finely
        // sampled path in the free region.
        let s = Scenario::reference_site();
        let map = Map::from_scenario(&s);
        assert!(check_candidates_stay_free(&s.region, &map, 0.37) > 5000);
        // A cluttered square: eight small obstacles, 1.3 m apart.
        let mut obstacles = Vec::new();
        for i in 0..4 {
            for j in 0..2 {
                obstacles.push(square(1.5 + 2.3 * i as Real, 2.0 + 3.0 * j as Real, 1.0));
            }
        }
        let r = Region::new(&square(0.0, 0.0, 10.5), &obstacles).unwrap();
        let mut m = map.clone();
        m.region = r.clone();
        assert!(check_candidates_stay_free(&r, &m, 0.23) > 5000);
    }
}
