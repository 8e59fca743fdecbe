//! Geodesic steering around obstacles: a fine navigation grid over the free
//! region, a distance field to a goal and a look-ahead point.
//!
//! **Deviation** (from algorithm.md §5.5, proposed as a Decision): the
//! global planner's criterion is the Euclidean distance from p' to a
//! steering point. Where the straight segment from the robot to the
//! sub-goal's centre leaves the free region, the spec steers at the centre
//! of the next cell on the A* path. With 3 m cells and obstacles of 1-2 m,
//! that centre is often behind the same obstacle (or *is* the sub-goal,
//! when it is adjacent), and a forward-only robot pulled at a point behind
//! an obstacle and pushed off it by g circles for ever (seen on the
//! `corridor` and `many-obstacles` scenarios: capped runs). Here the
//! steering point is instead the farthest point of the shortest free path
//! to the sub-goal's centre that the robot can see in a straight line
//! ("look-ahead" or string pulling), so it is always visible.
//!
//! The grid: square nodes of side `res` (0.25 m, coarser for large regions
//! so that there are at most [`MAX_NODES`]) anchored at the bounding box's
//! minimum corner; a node is usable when its centre is free. Eight
//! neighbours; an edge is usable when its segment is free. An edge costs
//! its length times the mean of its ends' factors 1 + [`CLEARANCE_WEIGHT`]·g,
//! g the repulsion of §5.6 at the node, so paths keep the clearance the
//! action criterion asks for.

use radloc_core::geometry::Region;
use radloc_core::math::{Point, Real};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Preferred node spacing (m).
pub const RESOLUTION: Real = 0.25;
/// Most nodes of a navigation grid.
pub const MAX_NODES: usize = 60_000;
/// Weight of the repulsion in the edge cost factor.
pub const CLEARANCE_WEIGHT: Real = 4.0;
/// Most path nodes examined for the look-ahead.
const LOOKAHEAD_NODES: usize = 160;

const NONE: u32 = u32::MAX;

/// The navigation grid of a region.
#[derive(Debug, Clone)]
pub struct NavGrid {
    origin: Point,
    res: Real,
    nx: usize,
    ny: usize,
    /// Cost factor per node; infinite for nodes whose centre is not free.
    factor: Vec<Real>,
    /// Per node, a bit per neighbour direction (see `DIRS`): the edge is free.
    edges: Vec<u8>,
}

const DIRS: [(i64, i64); 8] = [
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
];

#[derive(Debug, Clone, Copy, PartialEq)]
struct Open {
    d: Real,
    node: u32,
}

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, o: &Self) -> Ordering {
        o.d.total_cmp(&self.d).then(o.node.cmp(&self.node))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// A distance field to one goal: per node, the cost to the goal and the
/// next node towards it.
#[derive(Debug, Clone)]
pub struct Field {
    pub goal: Point,
    dist: Vec<Real>,
    next: Vec<u32>,
}

impl NavGrid {
    /// Builds the grid of `region`, with the repulsion radii (m) of the
    /// action criterion.
    pub fn new(region: &Region, boundary_radius: Real, obstacle_radius: Real) -> Self {
        let (min, max) = region.bbox();
        let (w, h) = (max.x - min.x, max.y - min.y);
        let res = RESOLUTION.max((w * h / MAX_NODES as Real).sqrt());
        let nx = ((w / res).ceil() as usize).max(1);
        let ny = ((h / res).ceil() as usize).max(1);
        let diag = res * std::f64::consts::SQRT_2;
        let boxes: Vec<(Point, Point)> = region.obstacles().iter().map(|r| ring_box(r)).collect();
        let term = |radius: Real, d: Real| {
            let e = radius - d;
            if e > 0.0 { e * e } else { 0.0 }
        };
        let mut factor = vec![Real::INFINITY; nx * ny];
        // Clearance (m) to the nearest ring, or a lower bound above `diag`.
        let mut clearance = vec![0.0; nx * ny];
        let centre = |i: usize, j: usize| {
            Point::new(
                min.x + (i as Real + 0.5) * res,
                min.y + (j as Real + 0.5) * res,
            )
        };
        for j in 0..ny {
            for i in 0..nx {
                let p = centre(i, j);
                if !region.is_free(p) {
                    continue;
                }
                let k = j * nx + i;
                let db = region.dist_to_boundary(p);
                let mut g = term(boundary_radius, db);
                let mut c = db;
                for (o, &(lo, hi)) in boxes.iter().enumerate() {
                    let bx = (lo.x - p.x).max(p.x - hi.x).max(0.0);
                    let by = (lo.y - p.y).max(p.y - hi.y).max(0.0);
                    let bd = (bx * bx + by * by).sqrt();
                    if bd <= obstacle_radius.max(diag) {
                        let d = region.dist_to_obstacle(o, p);
                        g += term(obstacle_radius, d);
                        c = c.min(d);
                    } else {
                        c = c.min(bd);
                    }
                }
                factor[k] = 1.0 + CLEARANCE_WEIGHT * g;
                clearance[k] = c;
            }
        }
        let mut edges = vec![0u8; nx * ny];
        // Each undirected edge once: directions 0..4 and their opposites 4..8.
        for j in 0..ny {
            for i in 0..nx {
                let k = j * nx + i;
                if !factor[k].is_finite() {
                    continue;
                }
                for (b, &(di, dj)) in DIRS.iter().enumerate().take(4) {
                    let (ni, nj) = (i as i64 + di, j as i64 + dj);
                    if ni < 0 || nj < 0 || ni >= nx as i64 || nj >= ny as i64 {
                        continue;
                    }
                    let m = nj as usize * nx + ni as usize;
                    if !factor[m].is_finite() {
                        continue;
                    }
                    // A segment shorter than an end's clearance lies in the
                    // free disc around that end.
                    let free = clearance[k] > diag
                        || clearance[m] > diag
                        || region.segment_is_free(centre(i, j), centre(ni as usize, nj as usize));
                    if free {
                        edges[k] |= 1 << b;
                        edges[m] |= 1 << (b + 4);
                    }
                }
            }
        }
        Self {
            origin: min,
            res,
            nx,
            ny,
            factor,
            edges,
        }
    }

    /// Node spacing (m).
    pub fn resolution(&self) -> Real {
        self.res
    }

    fn centre(&self, k: usize) -> Point {
        let (i, j) = (k % self.nx, k / self.nx);
        Point::new(
            self.origin.x + (i as Real + 0.5) * self.res,
            self.origin.y + (j as Real + 0.5) * self.res,
        )
    }

    /// Usable nodes within two node steps of `p` that `p` sees in a
    /// straight line, nearest first.
    fn nodes_seen_from(&self, region: &Region, p: Point) -> Vec<usize> {
        let fi = ((p.x - self.origin.x) / self.res - 0.5).floor() as i64;
        let fj = ((p.y - self.origin.y) / self.res - 0.5).floor() as i64;
        let mut out: Vec<usize> = Vec::with_capacity(16);
        for dj in -1..=2 {
            for di in -1..=2 {
                let (i, j) = (fi + di, fj + dj);
                if i < 0 || j < 0 || i >= self.nx as i64 || j >= self.ny as i64 {
                    continue;
                }
                let k = j as usize * self.nx + i as usize;
                if self.factor[k].is_finite() && region.segment_is_free(p, self.centre(k)) {
                    out.push(k);
                }
            }
        }
        out.sort_by(|&a, &b| {
            p.dist2(self.centre(a))
                .total_cmp(&p.dist2(self.centre(b)))
                .then(a.cmp(&b))
        });
        out
    }

    /// The distance field to `goal` (Dijkstra from the nodes `goal` sees).
    pub fn field(&self, region: &Region, goal: Point) -> Field {
        let n = self.nx * self.ny;
        let mut dist = vec![Real::INFINITY; n];
        let mut next = vec![NONE; n];
        let mut heap = BinaryHeap::new();
        for k in self.nodes_seen_from(region, goal) {
            let d = goal.dist(self.centre(k)) * self.factor[k];
            if d < dist[k] {
                dist[k] = d;
                heap.push(Open { d, node: k as u32 });
            }
        }
        while let Some(Open { d, node }) = heap.pop() {
            let k = node as usize;
            if d > dist[k] {
                continue;
            }
            let (i, j) = ((k % self.nx) as i64, (k / self.nx) as i64);
            for (b, &(di, dj)) in DIRS.iter().enumerate() {
                if self.edges[k] & (1 << b) == 0 {
                    continue;
                }
                let m = (j + dj) as usize * self.nx + (i + di) as usize;
                let len = if di != 0 && dj != 0 {
                    self.res * std::f64::consts::SQRT_2
                } else {
                    self.res
                };
                let dm = d + len * 0.5 * (self.factor[k] + self.factor[m]);
                if dm < dist[m] {
                    dist[m] = dm;
                    next[m] = node;
                    heap.push(Open {
                        d: dm,
                        node: m as u32,
                    });
                }
            }
        }
        Field { goal, dist, next }
    }

    /// The farthest point of the shortest free path from `robot` to the
    /// field's goal that `robot` sees in a straight line: the goal itself
    /// when visible, None when the goal cannot be reached from `robot`.
    pub fn lookahead(&self, region: &Region, field: &Field, robot: Point) -> Option<Point> {
        if region.segment_is_free(robot, field.goal) {
            return Some(field.goal);
        }
        let start = self
            .nodes_seen_from(region, robot)
            .into_iter()
            .filter(|&k| field.dist[k].is_finite())
            .min_by(|&a, &b| {
                (robot.dist(self.centre(a)) * self.factor[a] + field.dist[a])
                    .total_cmp(&(robot.dist(self.centre(b)) * self.factor[b] + field.dist[b]))
                    .then(a.cmp(&b))
            })?;
        let mut best = self.centre(start);
        let mut k = start;
        for _ in 0..LOOKAHEAD_NODES {
            let nk = field.next[k];
            if nk == NONE {
                // k is next to the goal; the goal was not visible.
                break;
            }
            k = nk as usize;
            let c = self.centre(k);
            if !region.segment_is_free(robot, c) {
                break;
            }
            best = c;
        }
        Some(best)
    }
}

fn ring_box(ring: &[Point]) -> (Point, Point) {
    let (mut lo, mut hi) = (ring[0], ring[0]);
    for q in ring {
        lo = Point::new(lo.x.min(q.x), lo.y.min(q.y));
        hi = Point::new(hi.x.max(q.x), hi.y.max(q.y));
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(x0: Real, y0: Real, x1: Real, y1: Real) -> Vec<Point> {
        vec![
            Point::new(x0, y0),
            Point::new(x1, y0),
            Point::new(x1, y1),
            Point::new(x0, y1),
        ]
    }

    #[test]
    fn lookahead_is_visible_and_goes_round_the_obstacle() {
        // A wall from y = 2 to y = 8 at x = 4..5 in a 10 × 10 square; the
        // goal behind it.
        let r = Region::new(&rect(0.0, 0.0, 10.0, 10.0), &[rect(4.0, 2.0, 5.0, 8.0)]).unwrap();
        let g = NavGrid::new(&r, 1.5, 1.0);
        let goal = Point::new(7.0, 5.0);
        let f = g.field(&r, goal);
        let robot = Point::new(2.0, 5.5);
        let p = g.lookahead(&r, &f, robot).unwrap();
        assert!(r.segment_is_free(robot, p), "{p:?}");
        // Past the wall's north end (y > 8), the shorter way round.
        assert!(p.y > 8.0 && p.x > 3.0, "{p:?}");
        // Visible goal: itself.
        assert_eq!(g.lookahead(&r, &f, Point::new(8.0, 1.0)), Some(goal));
        // Following look-ahead points with 0.5 m steps reaches the goal.
        let mut q = robot;
        for _ in 0..60 {
            let t = g.lookahead(&r, &f, q).unwrap();
            let d = t - q;
            let n = (d.x * d.x + d.y * d.y).sqrt();
            if n < 0.5 {
                q = t;
                break;
            }
            let q2 = q + d * (0.5 / n);
            assert!(r.segment_is_free(q, q2));
            q = q2;
        }
        assert!(q.dist(goal) < 1e-9, "{q:?}");
    }

    #[test]
    fn narrow_gaps_are_passable() {
        // A wall leaving 0.5 m gaps at both ends: the point robot passes.
        let r = Region::new(&rect(0.0, 0.0, 10.0, 10.0), &[rect(4.0, 0.5, 5.0, 9.5)]).unwrap();
        let g = NavGrid::new(&r, 1.5, 1.0);
        let f = g.field(&r, Point::new(7.0, 5.0));
        let p = g.lookahead(&r, &f, Point::new(2.0, 5.0)).unwrap();
        assert!(r.segment_is_free(Point::new(2.0, 5.0), p));
        assert!(!(p.y > 0.5 && p.y < 9.5 && p.x > 4.0), "{p:?}");
    }
}
