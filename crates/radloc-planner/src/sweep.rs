//! The sweep planner's first phase (beyond the paper, `planner.kind =
//! "sweep"`): a lawn-mower over the region at `planner.sweep_spacing`,
//! driven by the active robot's own steering, before the detection
//! planner's targets take over ([`coverage`](crate::coverage)).
//!
//! A site-wide detection limit needs a pass within some distance of every
//! point (about 2 m for 1000 cps at 1 m on the reference site); a
//! lawn-mower at that spacing gives it along the shortest path, where
//! greedy targets zig-zag. What the sweep leaves above the target (its
//! turns, the strips by the boundary, behind obstacles) is then visited
//! by the detection planner, and the detection stop ends the survey.
//!
//! * **The path** is [`systematic_path`] at the sweep spacing with its
//!   lines at `planner.sweep_angle` to the x axis (the region is rotated,
//!   the path built and rotated back); it is driven from whichever end is
//!   nearer to the robot.
//! * **The lap** (`planner.sweep_loop` > 0, [`looped_path`]): first one
//!   lap of the ring at that clearance from the boundary and the
//!   obstacles, then the lawn-mower over the region inside the ring. The
//!   lap covers the boundary strips and corners a lawn-mower leaves, so
//!   the lines can lie further apart.
//! * **Following it.** The progress s (arc length) is the nearest point of
//!   the path to the robot within [`WINDOW`] m ahead of the current s
//!   (never backwards); the steering point is the path's point [`LEAD`] m
//!   beyond it. The robot's steering (candidate actions, the safety check,
//!   the repulsion) is the other planners'.
//! * **The follower** (`planner.sweep_track` = H > 0, beyond the carrot):
//!   the first action of the feasible sequence of H decisions that stays
//!   nearest a leader moving along the path at the fastest action's speed
//!   ([`Sweep::tracking_costs`]).
//! * **Stalls.** When s has gained less than [`STALL_GAIN`] m over
//!   [`STALL_DECISIONS`] decisions (the repulsion holds the robot off a
//!   stretch of the path, or the stretch cannot be reached), s skips
//!   [`SKIP`] m ahead, so the sweep always ends. While the robot is more
//!   than [`NEAR`] m from the path's point at s (on its way to the path)
//!   only every [`FAR_WINDOWS`]-th stalled window skips.
//! * **The end:** s within [`END`] m of the path's length.

use crate::kinematics::arc;
use crate::repulsion::near_box;
use crate::safety::{Candidate, action_is_feasible};
use crate::systematic::systematic_path;
use crate::world::Map;
use radloc_core::Region;
use radloc_core::math::{Point, Pose, Real};
use radloc_core::offset::clearance_polygons;
use radloc_filter::DetectionMap;

/// How far ahead of the current progress (m of path) the robot's nearest
/// path point is looked for.
pub const WINDOW: Real = 1.5;

/// The steering point's lead over the progress (m of path).
pub const LEAD: Real = 1.0;

/// Decisions over which the progress must gain [`STALL_GAIN`] m.
pub const STALL_DECISIONS: usize = 12;

/// The progress (m) a stall window must gain.
pub const STALL_GAIN: Real = 0.2;

/// How far (m of path) a stalled progress skips ahead.
pub const SKIP: Real = 1.0;

/// The sweep ends when the progress is this close (m) to the path's end.
pub const END: Real = 0.3;

/// A robot within this distance (m) of the path's point at the progress
/// is on the path (for the stall rule).
pub const NEAR: Real = 2.0;

/// Stalled windows, away from the path, per skip.
pub const FAR_WINDOWS: usize = 4;

fn rotate(p: Point, (c, s): (Real, Real)) -> Point {
    Point::new(c * p.x - s * p.y, s * p.x + c * p.y)
}

/// The lawn-mower of `region` at `spacing` with lines at angle `theta`
/// (rad) to x; None when rotated back it is not free.
fn path_at(region: &Region, spacing: Real, theta: Real) -> Option<Vec<Point>> {
    if theta == 0.0 {
        return Some(systematic_path(region, spacing));
    }
    let back = (theta.cos(), theta.sin());
    let there = (back.0, -back.1);
    let ring = |r: &[Point]| r.iter().map(|&p| rotate(p, there)).collect::<Vec<_>>();
    let obstacles: Vec<Vec<Point>> = region.obstacles().iter().map(|o| ring(o)).collect();
    let rotated = Region::new(&ring(region.boundary()), &obstacles).ok()?;
    let path: Vec<Point> = systematic_path(&rotated, spacing)
        .into_iter()
        .map(|p| rotate(p, back))
        .collect();
    region.path_is_free(&path).then_some(path)
}

/// The lawn-mower of `region` at `spacing` (m) with its lines at `angle`
/// (rad) to the x axis; the x-axis one ([`systematic_path`]) when the
/// rotated path is not free (round-off).
pub fn sweep_path(region: &Region, spacing: Real, angle: Real) -> Vec<Point> {
    path_at(region, spacing, angle).unwrap_or_else(|| systematic_path(region, spacing))
}

/// The looped sweep of `region` (`planner.sweep_loop` = `clearance` > 0):
/// the ring of the points `clearance` (m) from the outer boundary and the
/// obstacles (one lap, counter-clockwise), then the lawn-mower at
/// `spacing` (lines at `angle` rad to x) over the region inside that ring,
/// or with `inset` > 0 inside the ring `clearance + inset` from them (the
/// lines' ends and their joins that far in from the lap, which covers the
/// strip between; the ring itself when that one is not a single part).
/// The lap starts and ends at the point of the ring, and the lawn-mower at
/// the end, that make the way from `robot` to the lap plus the join to
/// the lines the shortest. The ring
/// passes the boundary strips and the corners a lawn-mower leaves, so its
/// lines can lie further apart. None when the ring is not a single part
/// (a narrow passage splits it), the inner lawn-mower is empty, or the
/// join is not free: then the plain lawn-mower is driven.
pub fn looped_path(
    region: &Region,
    spacing: Real,
    angle: Real,
    clearance: Real,
    inset: Real,
    robot: Point,
) -> Option<Vec<Point>> {
    let parts = clearance_polygons(region, clearance);
    let [part] = parts.as_slice() else {
        return None;
    };
    let ring = &part.exterior;
    let inset_ring = (inset > 0.0)
        .then(|| clearance_polygons(region, clearance + inset))
        .and_then(|parts| match parts.as_slice() {
            [part] => Some(part.exterior.clone()),
            _ => None,
        });
    let inner = inset_ring
        .and_then(|r| inside_ring(region, &r))
        .or_else(|| inside_ring(region, ring))?;
    let mut lines = path_at(&inner, spacing, angle)?;
    let (&a, &b) = (lines.first()?, lines.last()?);
    // The lap's start and end P (a point of the ring, every LAP_STEP m)
    // and the lines' first point E (either end) with the least
    // robot → P plus P → E, the join free.
    let n = ring.len();
    let mut best: Option<(Real, usize, Real, bool)> = None;
    for k in 0..n {
        let (u, v) = (ring[k], ring[(k + 1) % n]);
        let steps = (u.dist(v) / LAP_STEP).ceil().max(1.0) as usize;
        for i in 0..steps {
            let t = i as Real / steps as Real;
            let at = u + (v - u) * t;
            for (reverse, e) in [(false, a), (true, b)] {
                let cost = robot.dist(at) + at.dist(e);
                if best.is_none_or(|(c, ..)| cost < c) && region.segment_is_free(at, e) {
                    best = Some((cost, k, t, reverse));
                }
            }
        }
    }
    let (_, k, t, reverse) = best?;
    let at = ring[k] + (ring[(k + 1) % n] - ring[k]) * t;
    let mut path = vec![at];
    path.extend((1..=n).map(|i| ring[(k + i) % n]));
    if t > 0.0 {
        path.push(at);
    }
    if reverse {
        lines.reverse();
    }
    path.extend(lines);
    region.path_is_free(&path).then_some(path)
}

/// The region inside `ring` (one of `region`'s clearance rings), with the
/// obstacles of `region` wholly inside it.
fn inside_ring(region: &Region, ring: &[Point]) -> Option<Region> {
    let outer = Region::new(ring, &[]).ok()?;
    let inside: Vec<Vec<Point>> = region
        .obstacles()
        .iter()
        .filter(|o| o.iter().all(|&q| outer.in_boundary(q)))
        .cloned()
        .collect();
    Region::new(ring, &inside).ok()
}

/// The spacing (m) of the points of the lap's ring that
/// [`looped_path`] tries as its start.
const LAP_STEP: Real = 0.5;

/// A lawn-mower path being followed.
#[derive(Debug, Clone)]
pub struct Sweep {
    path: Vec<Point>,
    /// Arc length at each vertex of `path`.
    cum: Vec<Real>,
    s: Real,
    /// Progress at the start of the current stall window.
    window_start: Real,
    window_age: usize,
    far_stalls: usize,
    skips: usize,
}

impl Sweep {
    /// The lawn-mower of `region` at `spacing` (m), its lines at `angle`
    /// (rad) to x, oriented to start at the end nearer to `robot`. An
    /// empty path makes a finished sweep.
    pub fn new(region: &Region, spacing: Real, angle: Real, robot: Point) -> Self {
        Self::looped(region, spacing, angle, 0.0, 0.0, robot)
    }

    /// [`Sweep::new`] with a lap of the boundary at `clearance` (m) first
    /// and its lines `inset` (m) further in ([`looped_path`]; clearance 0:
    /// no lap, the plain lawn-mower).
    pub fn looped(
        region: &Region,
        spacing: Real,
        angle: Real,
        clearance: Real,
        inset: Real,
        robot: Point,
    ) -> Self {
        if clearance > 0.0
            && let Some(path) = looped_path(region, spacing, angle, clearance, inset, robot)
        {
            return Self::along(path);
        }
        let mut path = sweep_path(region, spacing, angle);
        if let (Some(a), Some(b)) = (path.first(), path.last())
            && robot.dist2(*b) < robot.dist2(*a)
        {
            path.reverse();
        }
        Self::along(path)
    }

    /// A sweep along `path` as given.
    pub fn along(path: Vec<Point>) -> Self {
        let mut cum = Vec::with_capacity(path.len());
        let mut acc = 0.0;
        for (k, p) in path.iter().enumerate() {
            if k > 0 {
                acc += path[k - 1].dist(*p);
            }
            cum.push(acc);
        }
        Self {
            path,
            cum,
            s: 0.0,
            window_start: 0.0,
            window_age: 0,
            far_stalls: 0,
            skips: 0,
        }
    }

    /// The path's length (m).
    pub fn length(&self) -> Real {
        self.cum.last().copied().unwrap_or(0.0)
    }

    /// The progress along the path (m).
    pub fn progress(&self) -> Real {
        self.s
    }

    /// How often a stall made the progress skip ahead.
    pub fn skips(&self) -> usize {
        self.skips
    }

    /// True once the path has been followed to its end.
    pub fn finished(&self) -> bool {
        self.path.len() < 2 || self.s >= self.length() - END
    }

    /// The point of the path at arc length `s` (clamped to the path).
    pub fn point_at(&self, s: Real) -> Point {
        match self.path.len() {
            0 => return Point::new(0.0, 0.0),
            1 => return self.path[0],
            _ => {}
        }
        let s = s.clamp(0.0, self.length());
        // The segment k..k+1 with cum[k] <= s.
        let k = self.cum.partition_point(|&c| c <= s).saturating_sub(1);
        let k = k.min(self.path.len() - 2);
        let (a, b) = (self.path[k], self.path[k + 1]);
        let len = self.cum[k + 1] - self.cum[k];
        if len <= 0.0 {
            return a;
        }
        let t = ((s - self.cum[k]) / len).clamp(0.0, 1.0);
        a + (b - a) * t
    }

    /// Per point of `det`'s grid, the largest arc length at which the path
    /// passes within `within` m of it (sampled every 0.25 m of path);
    /// −∞ for a point it never passes. Once the progress is beyond it, the
    /// rest of the sweep adds little to that point.
    pub fn last_passes(&self, det: &DetectionMap, within: Real) -> Vec<Real> {
        let mut last = vec![Real::NEG_INFINITY; det.points().len()];
        let len = self.length();
        if self.path.len() < 2 || !len.is_finite() {
            return last;
        }
        let samples = ((len / 0.25).ceil() as usize).min(10_000_000);
        for i in 0..=samples {
            let s = len * i as Real / samples.max(1) as Real;
            det.for_points_near(self.point_at(s), within, |k, _, _| {
                last[k] = last[k].max(s);
            });
        }
        last
    }

    /// Updates the progress from the robot's position and returns the
    /// steering point, or None when the sweep is finished.
    pub fn advance(&mut self, robot: Point) -> Option<Point> {
        if self.finished() {
            return None;
        }
        let hi = (self.s + WINDOW).min(self.length());
        let mut best = (Real::INFINITY, self.s);
        let first = self.cum.partition_point(|&c| c <= self.s).saturating_sub(1);
        for k in first..self.path.len() - 1 {
            if self.cum[k] > hi {
                break;
            }
            let (a, b) = (self.path[k], self.path[k + 1]);
            let len = self.cum[k + 1] - self.cum[k];
            let t = if len > 0.0 {
                let (u, v) = (robot - a, b - a);
                ((u.x * v.x + u.y * v.y) / (len * len)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let at = (self.cum[k] + t * len).clamp(self.s, hi);
            let d = robot.dist2(self.point_at(at));
            if d < best.0 {
                best = (d, at);
            }
        }
        self.s = self.s.max(best.1);
        self.window_age += 1;
        if self.window_age >= STALL_DECISIONS {
            if self.s - self.window_start < STALL_GAIN {
                let far = robot.dist(self.point_at(self.s)) > NEAR;
                self.far_stalls = if far { self.far_stalls + 1 } else { 0 };
                if !far || self.far_stalls >= FAR_WINDOWS {
                    self.s += SKIP;
                    self.skips += 1;
                    self.far_stalls = 0;
                }
            }
            self.window_start = self.s;
            self.window_age = 0;
        }
        if self.finished() {
            return None;
        }
        Some(self.point_at(self.s + LEAD))
    }

    /// The path follower's cost of each candidate (`planner.sweep_track` =
    /// `horizon` ≥ 1 decisions), into `out`: a leader moves along the
    /// path from the progress at the fastest action's speed, and a
    /// candidate costs the least sum, over `horizon` decisions, of the
    /// distances from the robot to the leader, over the feasible action
    /// sequences that start with it. A sequence that meets no feasible
    /// action stays where it is for the rest of the horizon.
    pub fn tracking_costs(
        &self,
        map: &Map,
        candidates: &[Candidate],
        horizon: usize,
        out: &mut Vec<Real>,
    ) {
        let reach = longest_step(map);
        let leader: Vec<Point> = (1..=horizon.max(1))
            .map(|k| self.point_at(self.s + reach * k as Real))
            .collect();
        out.clear();
        out.extend(
            candidates
                .iter()
                .map(|c| c.end.position().dist(leader[0]) + tail(map, reach, c.end, &leader[1..])),
        );
    }
}

/// The longest step (m) of `map`'s actions over one sample period.
fn longest_step(map: &Map) -> Real {
    let dt = map.detector.sample_period;
    map.robot
        .actions
        .iter()
        .map(|&(v, _)| v.abs() * dt)
        .fold(0.0, Real::max)
}

/// Whether the open disc of radius `r` about `p` lies in the free region:
/// `p` free, and every ring farther than `r`.
pub fn disc_is_free(region: &Region, p: Point, r: Real) -> bool {
    region.is_free(p)
        && region.dist_to_boundary(p) > r
        && region
            .obstacles()
            .iter()
            .enumerate()
            .all(|(i, ring)| !near_box(ring, p, r, false) || region.dist_to_obstacle(i, p) > r)
}

/// The least sum of distances to `leader` (one point per decision) over
/// the feasible action sequences from `pose`; a sequence that meets no
/// feasible action stays at its pose. `reach`: [`longest_step`].
fn tail(map: &Map, reach: Real, pose: Pose, leader: &[Point]) -> Real {
    let Some((&next, rest)) = leader.split_first() else {
        return 0.0;
    };
    let dt = map.detector.sample_period;
    let step = map.planner.path_check_step;
    // An arc no longer than `reach` stays in the disc of that radius.
    let all_free = disc_is_free(&map.region, pose.position(), reach);
    let mut best = Real::INFINITY;
    for &(v, omega) in &map.robot.actions {
        if all_free || action_is_feasible(&map.region, pose, v, omega, dt, step) {
            let end = arc(pose, v, omega, dt);
            best = best.min(end.position().dist(next) + tail(map, reach, end, rest));
        }
    }
    if best.is_finite() {
        best
    } else {
        leader.iter().map(|p| pose.position().dist(*p)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn l_path() -> Sweep {
        // (0,0) → (4,0) → (4,2): 6 m.
        Sweep::along(vec![
            Point::new(0.0, 0.0),
            Point::new(4.0, 0.0),
            Point::new(4.0, 2.0),
        ])
    }

    #[test]
    fn points_along_the_path() {
        let s = l_path();
        assert_eq!(s.length(), 6.0);
        assert_eq!(s.point_at(1.5), Point::new(1.5, 0.0));
        assert_eq!(s.point_at(5.0), Point::new(4.0, 1.0));
        assert_eq!(s.point_at(-1.0), Point::new(0.0, 0.0));
        assert_eq!(s.point_at(9.0), Point::new(4.0, 2.0));
    }

    #[test]
    fn progress_follows_the_robot_within_the_window() {
        let mut s = l_path();
        // 0.2 m off the first segment at x = 1: progress 1, lead 1 m.
        assert_eq!(s.advance(Point::new(1.0, 0.2)), Some(Point::new(2.0, 0.0)));
        assert_eq!(s.progress(), 1.0);
        // Far ahead along the path: the window (1.5 m) caps the progress.
        s.advance(Point::new(4.0, 1.5));
        assert_eq!(s.progress(), 2.5);
        // Backwards: the progress stays.
        s.advance(Point::new(0.0, 0.0));
        assert_eq!(s.progress(), 2.5);
    }

    #[test]
    fn a_stall_skips_ahead_and_the_sweep_ends() {
        let mut s = l_path();
        let mut steps = 0;
        // The robot held 0.7 m off the path beside (behind) its progress.
        while s
            .advance(s.point_at(s.progress()) + Point::new(-0.5, -0.5))
            .is_some()
        {
            steps += 1;
            assert!(steps < 1000, "the sweep must end");
        }
        // Near the path's start: 6 m, minus the end allowance, skipped 1 m
        // per stalled window.
        assert_eq!(s.skips(), 6);
        assert_eq!(steps, 6 * STALL_DECISIONS - 1);
        assert!(s.finished());
        // Far from it: one skip per FAR_WINDOWS stalled windows.
        let mut s = l_path();
        let mut steps = 0;
        while s.advance(Point::new(-10.0, 0.0)).is_some() {
            steps += 1;
            assert!(steps < 10_000, "the sweep must end");
        }
        assert_eq!(s.skips(), 6);
        assert_eq!(steps, 6 * FAR_WINDOWS * STALL_DECISIONS - 1);
    }

    fn rectangle_10_by_6() -> Region {
        let corners = [(0.0, 0.0), (10.0, 0.0), (10.0, 6.0), (0.0, 6.0)];
        let ring: Vec<Point> = corners.iter().map(|&(x, y)| Point::new(x, y)).collect();
        Region::new(&ring, &[]).unwrap()
    }

    #[test]
    fn starts_at_the_nearer_end() {
        let r = rectangle_10_by_6();
        let a = Sweep::new(&r, 2.0, 0.0, Point::new(0.0, 0.0));
        let b = Sweep::new(&r, 2.0, 0.0, Point::new(10.0, 6.0));
        assert!(a.length() > 20.0);
        assert!((a.length() - b.length()).abs() < 1e-9);
        assert!(a.point_at(0.0).dist(Point::new(0.0, 0.0)) < 2.0);
        assert!(b.point_at(0.0).dist(Point::new(10.0, 6.0)) < 3.0);
    }

    #[test]
    fn lines_at_an_angle() {
        let r = rectangle_10_by_6();
        assert_eq!(sweep_path(&r, 2.0, 0.0), systematic_path(&r, 2.0));
        // Lines along y, 2 m apart across the 10 m: 5 lines of 4 m (1 m
        // from the boundary), joined along the shrunk boundary.
        let p = sweep_path(&r, 2.0, std::f64::consts::FRAC_PI_2);
        assert!(r.path_is_free(&p));
        let mut vertical: Vec<Real> = p
            .windows(2)
            .filter(|w| (w[0].x - w[1].x).abs() < 1e-9 && (w[0].y - w[1].y).abs() > 3.9)
            .map(|w| w[0].x)
            .collect();
        assert_eq!(vertical.len(), 5, "{p:?}");
        vertical.sort_by(|a, b| a.total_cmp(b));
        for (k, x) in vertical.iter().enumerate() {
            assert!((x - (1.0 + 2.0 * k as Real)).abs() < 1e-9, "{vertical:?}");
        }
    }

    #[test]
    fn last_passes_along_a_line() {
        use radloc_filter::detection::DetectionConfig;
        // The reference site's map settings (a 0.5 m grid) on a rectangle.
        let reference = radloc_core::Scenario::load(None, &[]).unwrap();
        let det = DetectionMap::new(DetectionConfig {
            region: rectangle_10_by_6(),
            ..DetectionConfig::from_scenario(&reference)
        });
        // Along y = 1 from x = 1 to x = 9: 8 m.
        let s = Sweep::along(vec![Point::new(1.0, 1.0), Point::new(9.0, 1.0)]);
        let last = s.last_passes(&det, 1.0);
        let at = |x: Real, y: Real| {
            let k = det
                .points()
                .iter()
                .position(|p| p.dist(Point::new(x, y)) < 1e-9)
                .unwrap();
            last[k]
        };
        // (5.25, 1.75) is 0.75 m off the line: last within 1 m of it at
        // x = 5.25 + √(1 − 0.75²) = 5.911, s = 4.911, sampled every 0.25 m.
        let l = at(5.25, 1.75);
        assert!(l > 4.911 - 0.25 && l <= 4.911, "{l}");
        // Past the line's end, within 1 m of (9, 1): its last sample.
        assert_eq!(at(9.25, 1.25), 8.0);
        // 2.25 m off the line: never passed.
        assert_eq!(at(5.25, 3.25), Real::NEG_INFINITY);
    }

    #[test]
    fn a_looped_sweep_laps_the_boundary_then_sweeps_inside() {
        let r = rectangle_10_by_6();
        let robot = Point::new(9.5, 0.5);
        let p = looped_path(&r, 2.0, 0.0, 1.0, 0.0, robot).expect("one ring");
        assert!(r.path_is_free(&p));
        // The lap: the 8 m × 4 m ring 1 m inside, counter-clockwise from a
        // point P of its lower edge back to P (24 m).
        let corners =
            [(9.0, 1.0), (9.0, 5.0), (1.0, 5.0), (1.0, 1.0)].map(|(x, y)| Point::new(x, y));
        let start = p[0];
        assert!(
            (start.y - 1.0).abs() < 1e-9 && (1.0..=9.0).contains(&start.x),
            "{p:?}"
        );
        for (q, c) in p[1..5].iter().zip(&corners) {
            assert!(q.dist(*c) < 1e-9, "{p:?}");
        }
        assert!(p[5].dist(start) < 1e-9, "{p:?}");
        // Then the lawn-mower of the ring's inside at 2 m: lines along x at
        // y = 2 and 4 (1 m inside the ring), from x = 2 to 8, both ends at
        // x = 2, so it starts at (2, 2).
        let lines = &p[6..];
        assert!(lines[0].dist(Point::new(2.0, 2.0)) < 1e-9, "{lines:?}");
        assert!(
            lines
                .iter()
                .all(|q| (2.0 - 1e-9..=8.0 + 1e-9).contains(&q.x))
        );
        let at_y = |y: Real| lines.iter().filter(|q| (q.y - y).abs() < 1e-9).count();
        assert_eq!((at_y(2.0), at_y(4.0), lines.len()), (2, 2, 4), "{lines:?}");
        // P makes robot → P → (2, 2) the shortest, up to the 0.5 m
        // sampling of the ring: below the best corner's (via (9, 1):
        // 0.71 + 7.07 m) and within 0.05 m of the best point of the lower
        // edge (by a 1 mm search).
        let cost = |q: Point| robot.dist(q) + q.dist(lines[0]);
        let exact = (0..=8000)
            .map(|i| cost(Point::new(1.0 + i as Real * 1e-3, 1.0)))
            .fold(Real::INFINITY, Real::min);
        assert!(cost(start) < cost(corners[0]) - 0.1, "{start:?}");
        assert!(
            cost(start) - exact < 0.05,
            "{} against {exact}",
            cost(start)
        );
        let s = Sweep::looped(&r, 2.0, 0.0, 1.0, 0.0, robot);
        assert!((s.length() - (24.0 + start.dist(lines[0]) + 6.0 + 2.0 + 6.0)).abs() < 1e-9);
        // No lap: the plain lawn-mower.
        let plain = Sweep::looped(&r, 2.0, 0.0, 0.0, 0.0, robot);
        assert_eq!(plain.length(), Sweep::new(&r, 2.0, 0.0, robot).length());
        assert_eq!(
            plain.point_at(0.0),
            Sweep::new(&r, 2.0, 0.0, robot).point_at(0.0)
        );
    }

    #[test]
    fn an_inset_moves_the_lines_in_from_the_lap() {
        let r = rectangle_10_by_6();
        let robot = Point::new(9.5, 0.5);
        let p = looped_path(&r, 2.0, 0.0, 1.0, 0.5, robot).unwrap();
        assert!(r.path_is_free(&p));
        // The same lap of the ring 1 m inside ...
        let corners =
            [(9.0, 1.0), (9.0, 5.0), (1.0, 5.0), (1.0, 1.0)].map(|(x, y)| Point::new(x, y));
        for (q, c) in p[1..5].iter().zip(&corners) {
            assert!(q.dist(*c) < 1e-9, "{p:?}");
        }
        assert!(p[5].dist(p[0]) < 1e-9 && (p[0].y - 1.0).abs() < 1e-9);
        // ... then the lawn-mower of the 7 m × 3 m inside of the ring
        // 1.5 m in: lines at y = 2.5 and 3.5 from x = 2.5 to 7.5 (1 m, half
        // the spacing, inside it), against y = 2 and 4 from 2 to 8 without
        // the inset.
        let want = [(2.5, 2.5), (7.5, 2.5), (7.5, 3.5), (2.5, 3.5)];
        assert_eq!(p.len(), 6 + want.len(), "{p:?}");
        for (q, (x, y)) in p[6..].iter().zip(want) {
            assert!(q.dist(Point::new(x, y)) < 1e-9, "{p:?}");
        }
        let length = |p: &[Point]| p.windows(2).map(|w| w[0].dist(w[1])).sum::<Real>();
        let plain = looped_path(&r, 2.0, 0.0, 1.0, 0.0, robot).unwrap();
        assert!(length(&p) < length(&plain) - 2.0);
        // An inset whose ring vanishes (the region is 6 m high: 3 m in
        // there is none) falls back to the lines inside the lap's ring.
        let fallback = looped_path(&r, 2.0, 0.0, 1.0, 2.5, robot).unwrap();
        assert_eq!(fallback, plain);
    }

    #[test]
    fn a_ring_split_by_a_narrow_passage_falls_back_to_the_plain_sweep() {
        // Two 6 m × 6 m rooms joined by a 1 m wide passage: 1 m inside it,
        // the ring falls apart into two.
        let ring: Vec<Point> = [
            (0.0, 0.0),
            (6.0, 0.0),
            (6.0, 2.5),
            (8.0, 2.5),
            (8.0, 0.0),
            (14.0, 0.0),
            (14.0, 6.0),
            (8.0, 6.0),
            (8.0, 3.5),
            (6.0, 3.5),
            (6.0, 6.0),
            (0.0, 6.0),
        ]
        .iter()
        .map(|&(x, y)| Point::new(x, y))
        .collect();
        let r = Region::new(&ring, &[]).unwrap();
        let robot = Point::new(0.5, 0.5);
        assert_eq!(clearance_polygons(&r, 1.0).len(), 2);
        assert_eq!(looped_path(&r, 2.0, 0.0, 1.0, 0.0, robot), None);
        let s = Sweep::looped(&r, 2.0, 0.0, 1.0, 0.0, robot);
        assert_eq!(s.length(), Sweep::new(&r, 2.0, 0.0, robot).length());
    }

    /// The reference site's map (its actions, Δt = 1 s) on `region`.
    fn map_on(region: Region) -> Map {
        let mut map = Map::from_scenario(&radloc_core::scenario::Scenario::reference_site());
        map.region = region;
        map
    }

    #[test]
    fn the_follower_keeps_up_with_the_leader() {
        // A straight path along y = 3; the robot on it, heading along it.
        let map = map_on(rectangle_10_by_6());
        let s = Sweep::along(vec![Point::new(1.0, 3.0), Point::new(9.0, 3.0)]);
        let pose = Pose::new(1.0, 3.0, 0.0);
        let mut cands = Vec::new();
        crate::safety::feasible_candidates(&map, pose, &mut cands);
        assert_eq!(cands.len(), 5);
        let mut cost = Vec::new();
        s.tracking_costs(&map, &cands, 1, &mut cost);
        // The leader 0.6 m ahead at (1.6, 3). Straight: on it. (0.5, π/8):
        // the arc's end (1 + 0.5/ω sin ω, 3 + 0.5/ω (1 − cos ω)) =
        // (1.48723, 3.09692), 0.14870 m from it; (0.4, π/4): (1.36013,
        // 3.14917), 0.28247 m.
        let want = [0.0, 0.14870, 0.14870, 0.28247, 0.28247];
        for (k, (&c, w)) in cost.iter().zip(want).enumerate() {
            assert!((c - w).abs() < 5e-5, "action {k}: {c} against {w}");
        }
        // Two decisions ahead: straight twice is exact, so straight costs 0
        // and stays the best.
        s.tracking_costs(&map, &cands, 2, &mut cost);
        assert!(cost[0].abs() < 1e-12);
        assert!(cost[1..].iter().all(|&c| c > 0.1));
    }

    #[test]
    fn the_follower_turns_before_a_corner() {
        // The path turns left at (3, 1); the robot 1 m before the corner.
        // On the next leader point alone it keeps straight; looking four
        // decisions ahead (the leader 1.4 m round the corner) it starts the
        // turn now.
        let map = map_on(rectangle_10_by_6());
        let s = Sweep::along(vec![
            Point::new(2.0, 1.0),
            Point::new(3.0, 1.0),
            Point::new(3.0, 5.0),
        ]);
        let pose = Pose::new(2.0, 1.0, 0.0);
        let mut cands = Vec::new();
        crate::safety::feasible_candidates(&map, pose, &mut cands);
        let mut cost = Vec::new();
        let best = |cost: &[Real]| {
            (0..cost.len())
                .min_by(|&a, &b| cost[a].total_cmp(&cost[b]))
                .unwrap()
        };
        s.tracking_costs(&map, &cands, 1, &mut cost);
        assert_eq!(cands[best(&cost)].command.omega, 0.0);
        s.tracking_costs(&map, &cands, 4, &mut cost);
        let turn = cands[best(&cost)].command;
        assert!(turn.omega > 0.0 && turn.v == 0.5, "{cost:?}");
    }

    #[test]
    fn a_free_disc_makes_every_action_feasible() {
        // The shortcut of the follower's search: where the disc of the
        // longest step's radius is free, every action is (sampled poses
        // over the reference site, its obstacles included).
        use rand::RngExt;
        let map = Map::from_scenario(&radloc_core::scenario::Scenario::reference_site());
        let mut rng = radloc_core::rng::stream_rng(7, 0, radloc_core::rng::Stream::Filter);
        let (lo, hi) = map.region.bbox();
        let (mut free, mut tried) = (0, 0);
        while tried < 20_000 {
            let p = Point::new(rng.random_range(lo.x..hi.x), rng.random_range(lo.y..hi.y));
            if !map.region.is_free(p) {
                continue;
            }
            tried += 1;
            let pose = Pose::new(p.x, p.y, rng.random_range(-3.2..3.2));
            if disc_is_free(&map.region, p, 0.6) {
                free += 1;
                for &(v, w) in &map.robot.actions {
                    assert!(
                        action_is_feasible(&map.region, pose, v, w, 1.0, 0.05),
                        "{pose:?} ({v}, {w})"
                    );
                }
            } else {
                // Not free: some ring is within 0.6 m.
                let near = map.region.dist_to_boundary(p) <= 0.6
                    || (0..map.region.obstacles().len())
                        .any(|i| map.region.dist_to_obstacle(i, p) <= 0.6);
                assert!(near, "{p:?}");
            }
        }
        // Most of the site is more than 0.6 m from every ring.
        assert!(free > 10_000, "{free}");
    }

    #[test]
    fn an_empty_path_is_finished() {
        let mut s = Sweep::along(Vec::new());
        assert!(s.finished());
        assert_eq!(s.advance(Point::new(0.0, 0.0)), None);
    }
}
