//! Global planner: curiosity, the next-best cell and where to steer
//! (paper §"Control algorithm", eq. 14; algorithm.md §5.5).
//!
//! * **Curiosity** of free cell C_i: the weighted standard deviation over
//!   the particles of the expected detected rate λ' (dead time included, at
//!   detector height D) at the cell centre c_i ([`curiosity`]; cps; in
//!   single precision, to about 1e-4 relative).
//! * **Search** ([`cell_path`]): A* over the free cells, 8-connected (4 as
//!   an option), moves only between free cells; entering cell j from cell i
//!   costs ‖c_j − c_i‖ + δ·C̄/(C_j + ε) (m), with C̄ the mean curiosity over
//!   the free cells and ε = 1e-9·C̄ + 1e-12, so that a cell of average
//!   curiosity costs one cell step extra. The heuristic is the straight-line
//!   distance to the goal's centre, which never exceeds the remaining cost.
//! * **Next-best cell** ([`next_best_cell`]): the robot's own cell when it
//!   is free and unvisited; else the first unvisited cell on the path from
//!   the free cell nearest the robot to the most curious unvisited cell; if
//!   there is no path, the unvisited cell whose centre is nearest the robot.
//!   Study options ([`next_best_cell_with`], [`TargetRule`]): aim at the
//!   cheapest unvisited cell, or at the best curiosity per path cost, and
//!   drop the curiosity term of the cost.
//! * **Steering** ([`steering_point`], algorithm.md's rule): the sub-goal's
//!   centre, unless the straight segment to it leaves the free region (an
//!   obstacle or a concave stretch of the boundary in the way); then the
//!   centre of the next cell on the A* path to the sub-goal. The
//!   [`ActivePlanner`](crate::active::ActivePlanner) uses a look-ahead
//!   on a fine grid instead by default ([`navigation`](crate::navigation)).
//!
//! How long a sub-goal is kept is the [`ActivePlanner`](crate::active::ActivePlanner)'s
//! business.

use crate::world::{Map, Visits};
use radloc_core::geometry::CellGrid;
use radloc_core::math::{Point, Real};
use radloc_filter::{ParticleFilter, View32};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Curiosity (cps) of every point of `centres`, into `out` (cleared
/// first): the weighted sd of λ' over the particles, in single precision
/// through `view` (loaded here; [`radloc_filter::view32`]).
pub fn curiosity(
    filter: &ParticleFilter,
    centres: &[Point],
    view: &mut View32,
    out: &mut Vec<Real>,
) {
    view.load(filter);
    out.clear();
    out.extend(centres.iter().map(|&c| view.spread_at(c).1));
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Open {
    f: Real,
    g: Real,
    node: usize,
}

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, o: &Self) -> Ordering {
        // A max-heap: the lowest f first, then the highest g (deeper), then
        // the lowest index, for a deterministic order.
        o.f.total_cmp(&self.f)
            .then(self.g.total_cmp(&o.g))
            .then(o.node.cmp(&self.node))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// The cost of entering each free cell beyond the step length:
/// δ·C̄/(C_j + ε) (m), ε = 1e-9·C̄ + 1e-12.
pub fn entry_penalties(cell_size: Real, curiosity: &[Real]) -> Vec<Real> {
    if curiosity.is_empty() {
        return Vec::new();
    }
    let mean = curiosity.iter().sum::<Real>() / curiosity.len() as Real;
    let eps = 1e-9 * mean + 1e-12;
    curiosity
        .iter()
        .map(|&c| cell_size * mean / (c.max(0.0) + eps))
        .collect()
}

/// The cheapest path of free cells from `start` to `goal` (both included)
/// under the curiosity cost, or None when `goal` cannot be reached.
pub fn cell_path(
    cells: &CellGrid,
    curiosity: &[Real],
    start: usize,
    goal: usize,
    eight: bool,
) -> Option<Vec<usize>> {
    let penalty = entry_penalties(cells.size, curiosity);
    path_with_penalties(cells, &penalty, start, goal, eight)
}

fn path_with_penalties(
    cells: &CellGrid,
    penalty: &[Real],
    start: usize,
    goal: usize,
    eight: bool,
) -> Option<Vec<usize>> {
    let n = cells.len();
    let c = cells.centres();
    let mut g = vec![Real::INFINITY; n];
    let mut parent = vec![usize::MAX; n];
    let mut closed = vec![false; n];
    let mut heap = BinaryHeap::new();
    g[start] = 0.0;
    heap.push(Open {
        f: c[start].dist(c[goal]),
        g: 0.0,
        node: start,
    });
    while let Some(Open { g: gi, node: i, .. }) = heap.pop() {
        if closed[i] || gi > g[i] {
            continue;
        }
        if i == goal {
            return Some(path_from_parents(&parent, start, goal));
        }
        closed[i] = true;
        for j in cells.neighbours(i, eight) {
            if closed[j] {
                continue;
            }
            let gj = gi + c[i].dist(c[j]) + penalty[j];
            if gj < g[j] {
                g[j] = gj;
                parent[j] = i;
                heap.push(Open {
                    f: gj + c[j].dist(c[goal]),
                    g: gj,
                    node: j,
                });
            }
        }
    }
    None
}

/// Why a cell was chosen as the next-best cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NextBestRule {
    /// The robot's own cell is free and unvisited.
    OwnCell,
    /// The first unvisited cell on the A* path to the most curious unvisited cell.
    OnPath,
    /// No path to the most curious cell: the Euclidean-nearest unvisited cell.
    Nearest,
}

/// The global planner's choice of sub-goal.
#[derive(Debug, Clone, PartialEq)]
pub struct NextBest {
    /// The next-best cell (the sub-goal).
    pub cell: usize,
    /// The most curious unvisited cell (the search's target), when searched.
    pub target: Option<usize>,
    /// The A* path from the start cell to the target (empty when not searched
    /// or when no path exists).
    pub path: Vec<usize>,
    pub rule: NextBestRule,
}

/// Which unvisited cell the global planner's search aims at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TargetRule {
    /// algorithm.md §5.5 (Decision): the most curious unvisited cell.
    #[default]
    MostCurious,
    /// The paper's words ("an optimal path from the current position to
    /// the highest-curiosity cell"): the most curious free cell, visited or
    /// not; the next-best cell is the first unvisited one on the path to
    /// it. When that path holds none, [`TargetRule::MostCurious`] (study
    /// option).
    MostCuriousAny,
    /// The unvisited cell of the lowest path cost (study option).
    Cheapest,
    /// The unvisited cell of the highest curiosity per path cost, C_j /
    /// (cost_j + δ) (study option).
    CuriosityPerCost,
}

/// Options of the global planner's search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalOptions {
    /// 8-connected cell graph (else 4).
    pub eight_connected: bool,
    pub target: TargetRule,
    /// Add the curiosity term δ·C̄/(C_j + ε) to the step cost (paper);
    /// false: plain distances (study option).
    pub curiosity_cost: bool,
    /// [`TargetRule::MostCurious`]: unvisited cells whose curiosity is
    /// within this fraction of the highest are tied with it, and the one of
    /// lowest path cost is the target (0: exact ties, broken by distance).
    pub curiosity_tie: Real,
}

impl GlobalOptions {
    /// The paper's rules with the map's neighbourhood.
    pub fn paper(eight_connected: bool) -> Self {
        Self {
            eight_connected,
            target: TargetRule::MostCurious,
            curiosity_cost: true,
            curiosity_tie: 0.0,
        }
    }
}

/// Dijkstra from `start` over the free cells: (cost, parent) per cell,
/// infinite cost and `usize::MAX` parent where unreachable.
fn costs_from(
    cells: &CellGrid,
    penalty: &[Real],
    start: usize,
    eight: bool,
) -> (Vec<Real>, Vec<usize>) {
    let n = cells.len();
    let c = cells.centres();
    let mut g = vec![Real::INFINITY; n];
    let mut parent = vec![usize::MAX; n];
    let mut heap = BinaryHeap::new();
    g[start] = 0.0;
    heap.push(Open {
        f: 0.0,
        g: 0.0,
        node: start,
    });
    while let Some(Open { g: gi, node: i, .. }) = heap.pop() {
        if gi > g[i] {
            continue;
        }
        for j in cells.neighbours(i, eight) {
            let gj = gi + c[i].dist(c[j]) + penalty[j];
            if gj < g[j] {
                g[j] = gj;
                parent[j] = i;
                heap.push(Open {
                    f: gj,
                    g: gj,
                    node: j,
                });
            }
        }
    }
    (g, parent)
}

/// Path costs (m, plain distances over the cell graph) from free cell
/// `start` to every free cell; infinite where unreachable.
pub fn costs_from_start(cells: &CellGrid, start: usize, eight: bool) -> Vec<Real> {
    costs_from(cells, &vec![0.0; cells.len()], start, eight).0
}

/// The path from `start` to `goal` along a search's parent pointers.
fn path_from_parents(parent: &[usize], start: usize, goal: usize) -> Vec<usize> {
    let mut path = vec![goal];
    let mut k = goal;
    while k != start {
        k = parent[k];
        path.push(k);
    }
    path.reverse();
    path
}

/// Whether [`next_best_cell`] needs the curiosity: false when the robot's
/// own cell is free and unvisited, or every cell is visited.
pub fn needs_curiosity(cells: &CellGrid, visits: &Visits, robot: Point) -> bool {
    if visits.all_visited() {
        return false;
    }
    !matches!(cells.free_cell_of(robot), Some(k) if !visits.is_visited(k))
}

/// The next-best cell (see the module docs) under the paper's rules; None
/// when every cell is visited. `curiosity` is per free cell; it may be
/// empty when [`needs_curiosity`] is false.
pub fn next_best_cell(
    cells: &CellGrid,
    visits: &Visits,
    robot: Point,
    curiosity: &[Real],
    eight: bool,
) -> Option<NextBest> {
    next_best_cell_with(
        cells,
        visits,
        robot,
        curiosity,
        &GlobalOptions::paper(eight),
    )
}

/// [`next_best_cell`] with options.
pub fn next_best_cell_with(
    cells: &CellGrid,
    visits: &Visits,
    robot: Point,
    curiosity: &[Real],
    opts: &GlobalOptions,
) -> Option<NextBest> {
    if visits.all_visited() || cells.is_empty() {
        return None;
    }
    if let Some(k) = cells.free_cell_of(robot)
        && !visits.is_visited(k)
    {
        return Some(NextBest {
            cell: k,
            target: None,
            path: Vec::new(),
            rule: NextBestRule::OwnCell,
        });
    }
    let c = cells.centres();
    let unvisited = || (0..cells.len()).filter(|&k| !visits.is_visited(k));
    let start = cells.nearest_free(robot).expect("non-empty grid");
    let penalty = if opts.curiosity_cost {
        entry_penalties(cells.size, curiosity)
    } else {
        vec![0.0; cells.len()]
    };
    let nearest = || {
        unvisited()
            .min_by(|&a, &b| {
                robot
                    .dist2(c[a])
                    .total_cmp(&robot.dist2(c[b]))
                    .then(a.cmp(&b))
            })
            .expect("some cell is unvisited")
    };
    // The most curious of `candidates` (ties to the nearer, then the lower
    // index).
    let most_curious = |candidates: &mut dyn Iterator<Item = usize>| {
        candidates
            .max_by(|&a, &b| {
                curiosity[a]
                    .total_cmp(&curiosity[b])
                    .then(robot.dist2(c[b]).total_cmp(&robot.dist2(c[a])))
                    .then(b.cmp(&a))
            })
            .expect("some cell is free")
    };
    let towards_most_curious_unvisited = || {
        let target = most_curious(&mut unvisited());
        (
            target,
            path_with_penalties(cells, &penalty, start, target, opts.eight_connected),
        )
    };
    let (target, path) = match opts.target {
        TargetRule::MostCurious if opts.curiosity_tie > 0.0 => {
            let top = curiosity[most_curious(&mut unvisited())];
            let floor = (1.0 - opts.curiosity_tie) * top;
            let (cost, parent) = costs_from(cells, &penalty, start, opts.eight_connected);
            let best = unvisited()
                .filter(|&k| curiosity[k] >= floor && cost[k].is_finite())
                .min_by(|&a, &b| {
                    cost[a]
                        .total_cmp(&cost[b])
                        .then(curiosity[b].total_cmp(&curiosity[a]))
                        .then(a.cmp(&b))
                });
            match best {
                Some(t) => (t, Some(path_from_parents(&parent, start, t))),
                None => towards_most_curious_unvisited(),
            }
        }
        TargetRule::MostCurious => towards_most_curious_unvisited(),
        TargetRule::MostCuriousAny => {
            // The paper's words: the path to the highest-curiosity cell,
            // visited or not; when it holds no unvisited cell, the rule
            // above.
            let target = most_curious(&mut (0..cells.len()));
            match path_with_penalties(cells, &penalty, start, target, opts.eight_connected) {
                Some(p) if p.iter().any(|&k| !visits.is_visited(k)) => (target, Some(p)),
                _ => towards_most_curious_unvisited(),
            }
        }
        rule => {
            let (cost, parent) = costs_from(cells, &penalty, start, opts.eight_connected);
            let score = |k: usize| match rule {
                TargetRule::Cheapest => -cost[k],
                _ => curiosity[k] / (cost[k] + cells.size),
            };
            let best = unvisited()
                .filter(|&k| cost[k].is_finite())
                .max_by(|&a, &b| score(a).total_cmp(&score(b)).then(b.cmp(&a)));
            match best {
                Some(t) => (t, Some(path_from_parents(&parent, start, t))),
                None => (nearest(), None),
            }
        }
    };
    match path {
        Some(path) => {
            let cell = *path
                .iter()
                .find(|&&k| !visits.is_visited(k))
                .expect("the path holds an unvisited cell");
            Some(NextBest {
                cell,
                target: Some(target),
                path,
                rule: NextBestRule::OnPath,
            })
        }
        None => Some(NextBest {
            cell: nearest(),
            target: Some(target),
            path: Vec::new(),
            rule: NextBestRule::Nearest,
        }),
    }
}

/// Where the global planner steers for sub-goal `subgoal`: its centre when
/// the straight segment from `robot` to it lies in the free region, else
/// the centre of the next cell on the A* path (under `curiosity`, per free
/// cell, or plain distances when it is empty) from the free cell nearest
/// the robot to the sub-goal. The next cell is the path's second cell when
/// the robot is in the first, else the first. Without a path, the centre.
pub fn steering_point(map: &Map, robot: Point, subgoal: usize, curiosity: &[Real]) -> Point {
    let cells = &map.cells;
    let goal = cells.centres()[subgoal];
    if map.region.segment_is_free(robot, goal) {
        return goal;
    }
    let Some(start) = cells.nearest_free(robot) else {
        return goal;
    };
    let penalty = if curiosity.len() == cells.len() {
        entry_penalties(cells.size, curiosity)
    } else {
        vec![0.0; cells.len()]
    };
    match path_with_penalties(cells, &penalty, start, subgoal, map.planner.eight_connected) {
        Some(path) => {
            let next = if path.len() >= 2 && cells.free_cell_of(robot) == Some(path[0]) {
                path[1]
            } else {
                path[0]
            };
            cells.centres()[next]
        }
        None => goal,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_core::geometry::Region;
    use radloc_core::physics::Source;
    use radloc_core::rng::{Stream, stream_rng};
    use radloc_core::scenario::Scenario;
    use radloc_filter::{FilterConfig, ParticleSet};

    fn rect(x0: Real, y0: Real, x1: Real, y1: Real) -> Vec<Point> {
        vec![
            Point::new(x0, y0),
            Point::new(x1, y0),
            Point::new(x1, y1),
            Point::new(x0, y1),
        ]
    }

    /// A 5 × 3 grid of 3 m cells with a wall obstacle over the cells (2, 0)
    /// and (2, 1): the only way from the left to the right is over row 2.
    fn walled() -> (Region, CellGrid) {
        let r = Region::new(&rect(0.0, 0.0, 15.0, 9.0), &[rect(6.5, 0.5, 8.5, 6.5)]).unwrap();
        let g = CellGrid::new(&r, 3.0);
        (r, g)
    }

    fn cell(g: &CellGrid, i: usize, j: usize) -> usize {
        g.free_at(i, j).unwrap()
    }

    #[test]
    fn curiosity_of_a_hand_made_particle_set() {
        // Three equally weighted particles; the reference site's dead time
        // (20 µs) is applied by hand.
        let s = Scenario::reference_site();
        let cfg = FilterConfig::from_scenario(&s);
        let mut ps = ParticleSet::zeros(3, 2);
        ps.set_particle(0, 400.0, &[]);
        ps.set_particle(
            1,
            500.0,
            &[Source {
                x: 10.0,
                y: 5.0,
                intensity: 1000.0,
            }],
        );
        ps.set_particle(
            2,
            600.0,
            &[
                Source {
                    x: 10.0,
                    y: 5.0,
                    intensity: 1000.0,
                },
                Source {
                    x: 13.0,
                    y: 9.0,
                    intensity: 2500.0,
                },
            ],
        );
        let pf = ParticleFilter::from_particles(cfg, ps, stream_rng(1, 0, Stream::Filter));
        let c = Point::new(10.0, 6.0);
        // True rates at (10, 6), D = 0.5: 400; 500 + 1000/1.25 = 1300;
        // 600 + 800 + 2500/(9 + 9 + 0.25) = 1400 + 136.986301...
        let lam: [Real; 3] = [400.0, 1300.0, 1400.0 + 2500.0 / 18.25];
        let det: Vec<Real> = lam.iter().map(|&l| l * (-2e-5 * l).exp()).collect();
        let mean = det.iter().sum::<Real>() / 3.0;
        let sd = (det.iter().map(|d| (d - mean) * (d - mean)).sum::<Real>() / 3.0).sqrt();
        let mut view = View32::default();
        let mut out = Vec::new();
        curiosity(&pf, &[c, Point::new(0.0, 0.0)], &mut view, &mut out);
        // Single precision: 1e-4 relative (radloc_filter::view32).
        assert!((out[0] - sd).abs() < 1e-4 * sd, "{} vs {sd}", out[0]);
        // By hand: λ' = 396.813, 1266.636, 1490.459; mean 1051.302, sd 471.728.
        assert!((sd - 471.728).abs() < 0.001, "{sd}");
    }

    #[test]
    fn weighted_curiosity_uses_the_current_weights() {
        // Two particles reading 400 and 1300 cps (near-zero dead time
        // effect); after a reading that favours one, the sd shrinks.
        let s = Scenario::reference_site();
        let mut cfg = FilterConfig::from_scenario(&s);
        cfg.params.resample_threshold = 0.0; // keep the two particles as they are
        let mut ps = ParticleSet::zeros(2, 1);
        ps.set_particle(0, 400.0, &[]);
        ps.set_particle(
            1,
            500.0,
            &[Source {
                x: 10.0,
                y: 5.0,
                intensity: 1000.0,
            }],
        );
        let mut pf = ParticleFilter::from_particles(cfg, ps, stream_rng(1, 0, Stream::Filter));
        let c = Point::new(10.0, 6.0);
        let mut view = View32::default();
        let mut out = Vec::new();
        curiosity(&pf, &[c], &mut view, &mut out);
        let before = out[0];
        pf.step(&radloc_core::Measurement {
            t: 1.0,
            x: 0.0,
            y: 0.0,
            heading: None,
            cps: 420.0,
        })
        .unwrap();
        let w = pf.weights().to_vec();
        let det: [Real; 2] = [400.0 * (-0.008f64).exp(), 1300.0 * (-0.026f64).exp()];
        let m = w[0] * det[0] + w[1] * det[1];
        let sd = (w[0] * (det[0] - m).powi(2) + w[1] * (det[1] - m).powi(2)).sqrt();
        curiosity(&pf, &[c], &mut view, &mut out);
        assert!(
            (out[0] - sd).abs() < 1e-4 * sd.max(1.0),
            "{} vs {sd}",
            out[0]
        );
        assert!(out[0] < before);
    }

    #[test]
    fn a_star_goes_around_the_wall() {
        let (_r, g) = walled();
        assert_eq!(g.len(), 13, "two of 15 cells are in the wall");
        let flat = vec![1.0; g.len()];
        let start = cell(&g, 0, 0);
        let goal = cell(&g, 4, 0);
        let path = cell_path(&g, &flat, start, goal, true).unwrap();
        // Equal curiosity: every step costs its length + 3 m. The shortest in
        // steps is (0,0) (1,1) (2,2) (3,1) (4,0): four diagonal steps.
        let want: Vec<usize> = [(0, 0), (1, 1), (2, 2), (3, 1), (4, 0)]
            .iter()
            .map(|&(i, j)| cell(&g, i, j))
            .collect();
        assert_eq!(path, want);
        // 4-connected it must climb to row 2 and come back down: 9 cells.
        let p4 = cell_path(&g, &flat, start, goal, false).unwrap();
        assert_eq!(p4.len(), 9);
        assert_eq!(p4[4], cell(&g, 2, 2));
        for w in p4.windows(2) {
            let (a, b) = (g.coords(w[0]), g.coords(w[1]));
            assert_eq!(a.0.abs_diff(b.0) + a.1.abs_diff(b.1), 1);
        }
    }

    #[test]
    fn a_star_prefers_curious_cells() {
        // An open 5 × 3 grid. From (0, 1) to (4, 1) the straight row is
        // shortest; make row 1 dull and row 0 very curious: the path dips.
        let r = Region::new(&rect(0.0, 0.0, 15.0, 9.0), &[]).unwrap();
        let g = CellGrid::new(&r, 3.0);
        let mut cur = vec![1.0; g.len()];
        for i in 1..4 {
            cur[cell(&g, i, 1)] = 0.01;
            cur[cell(&g, i, 0)] = 100.0;
        }
        let path = cell_path(&g, &cur, cell(&g, 0, 1), cell(&g, 4, 1), true).unwrap();
        let want: Vec<usize> = [(0, 1), (1, 0), (2, 0), (3, 0), (4, 1)]
            .iter()
            .map(|&(i, j)| cell(&g, i, j))
            .collect();
        assert_eq!(path, want);
        // Dijkstra by brute force agrees on the cost: compare with every
        // monotone alternative through row 2 (same by symmetry) — here just
        // check the straight row is dearer.
        let pen = entry_penalties(3.0, &cur);
        let cost = |p: &[usize]| -> Real {
            p.windows(2)
                .map(|w| g.centres()[w[0]].dist(g.centres()[w[1]]) + pen[w[1]])
                .sum()
        };
        let straight: Vec<usize> = (0..5).map(|i| cell(&g, i, 1)).collect();
        assert!(cost(&path) < cost(&straight));
    }

    #[test]
    fn unreachable_goal_has_no_path() {
        // Two rooms joined by nothing: a full-height wall.
        let r = Region::new(&rect(0.0, 0.0, 15.0, 9.0), &[rect(6.2, 0.2, 8.8, 8.8)]).unwrap();
        let g = CellGrid::new(&r, 3.0);
        let flat = vec![1.0; g.len()];
        assert_eq!(
            cell_path(&g, &flat, cell(&g, 0, 0), cell(&g, 4, 0), true),
            None
        );
        // Next-best falls back to the nearest unvisited cell: from (1.5, 1.5)
        // with (0, 0) visited and the curious target across the wall.
        let mut v = Visits::new(g.len(), 3);
        for _ in 0..3 {
            v.record(Some(cell(&g, 0, 0)));
        }
        let mut cur = vec![0.0; g.len()];
        cur[cell(&g, 4, 2)] = 5.0;
        let nb = next_best_cell(&g, &v, Point::new(1.5, 1.5), &cur, true).unwrap();
        assert_eq!(nb.rule, NextBestRule::Nearest);
        assert_eq!(nb.target, Some(cell(&g, 4, 2)));
        assert!(
            nb.cell == cell(&g, 1, 0) || nb.cell == cell(&g, 0, 1),
            "{nb:?}"
        );
    }

    #[test]
    fn next_best_cell_rules() {
        let (_r, g) = walled();
        let mut v = Visits::new(g.len(), 3);
        let visit = |v: &mut Visits, i, j| {
            for _ in 0..3 {
                v.record(Some(cell(&g, i, j)));
            }
        };
        let mut cur = vec![1.0; g.len()];
        cur[cell(&g, 4, 0)] = 10.0;
        // 1. Own cell unvisited: own cell, whatever the curiosity.
        let robot = Point::new(1.0, 1.0);
        assert!(!needs_curiosity(&g, &v, robot));
        let nb = next_best_cell(&g, &v, robot, &[], true).unwrap();
        assert_eq!((nb.cell, nb.rule), (cell(&g, 0, 0), NextBestRule::OwnCell));
        // 2. Own cell visited: the first unvisited cell on the path to the
        //    most curious cell (4, 0); the path is (0,0) (1,1) (2,2) (3,1) (4,0).
        visit(&mut v, 0, 0);
        assert!(needs_curiosity(&g, &v, robot));
        let nb = next_best_cell(&g, &v, robot, &cur, true).unwrap();
        assert_eq!(nb.rule, NextBestRule::OnPath);
        assert_eq!(nb.target, Some(cell(&g, 4, 0)));
        assert_eq!(nb.cell, cell(&g, 1, 1));
        // Visited cells along the path are skipped.
        visit(&mut v, 1, 1);
        visit(&mut v, 2, 2);
        let nb = next_best_cell(&g, &v, robot, &cur, true).unwrap();
        assert_eq!(nb.cell, cell(&g, 3, 1));
        // 3. The target is the most curious *unvisited* cell.
        visit(&mut v, 4, 0);
        cur[cell(&g, 0, 2)] = 5.0;
        let nb = next_best_cell(&g, &v, robot, &cur, true).unwrap();
        assert_eq!(nb.target, Some(cell(&g, 0, 2)));
        assert_eq!(nb.cell, cell(&g, 0, 1));
        // 4. A robot in no free cell (inside the wall's cells, next to it)
        //    starts from the nearest free cell.
        let in_wall_cell = Point::new(6.2, 4.0);
        assert_eq!(g.free_cell_of(in_wall_cell), None);
        assert!(needs_curiosity(&g, &v, in_wall_cell));
        // 5. All visited: nothing.
        for k in 0..g.len() {
            for _ in 0..3 {
                v.record(Some(k));
            }
        }
        assert_eq!(next_best_cell(&g, &v, robot, &cur, true), None);
    }

    #[test]
    fn curiosity_ties_go_to_the_cheapest_cell() {
        // Robot in the visited cell (0, 0); the most curious unvisited cell
        // (4, 2) is far, (1, 0) next door is 0.5 % less curious. Every other
        // cell is dull (0.2) and expensive to enter.
        let (_r, g) = walled();
        let mut v = Visits::new(g.len(), 3);
        for _ in 0..3 {
            v.record(Some(cell(&g, 0, 0)));
        }
        let mut cur = vec![0.2; g.len()];
        cur[cell(&g, 4, 2)] = 1.0;
        cur[cell(&g, 1, 0)] = 0.995;
        let robot = Point::new(1.5, 1.5);
        let opts = |tie| GlobalOptions {
            curiosity_tie: tie,
            ..GlobalOptions::paper(true)
        };
        // Exact rule: the far cell is the target; the path's first
        // unvisited cell is on the way.
        let nb = next_best_cell_with(&g, &v, robot, &cur, &opts(0.0)).unwrap();
        assert_eq!(nb.target, Some(cell(&g, 4, 2)));
        // 1 % tolerance: both are tied and the neighbour is cheaper.
        let nb = next_best_cell_with(&g, &v, robot, &cur, &opts(0.01)).unwrap();
        assert_eq!(nb.target, Some(cell(&g, 1, 0)));
        assert_eq!(nb.cell, cell(&g, 1, 0));
        assert_eq!(nb.path, vec![cell(&g, 0, 0), cell(&g, 1, 0)]);
        // A gap wider than the tolerance is not a tie.
        cur[cell(&g, 1, 0)] = 0.98;
        let nb = next_best_cell_with(&g, &v, robot, &cur, &opts(0.01)).unwrap();
        assert_eq!(nb.target, Some(cell(&g, 4, 2)));
    }

    #[test]
    fn most_curious_any_aims_at_visited_cells_too() {
        // The most curious cell (4, 0) is visited: the target is still it,
        // the next-best cell the first unvisited one on the path to it,
        // (1, 1) on (0,0) (1,1) (2,2) (3,1) (4,0).
        let (_r, g) = walled();
        let mut v = Visits::new(g.len(), 3);
        for (i, j) in [(0, 0), (4, 0)] {
            for _ in 0..3 {
                v.record(Some(cell(&g, i, j)));
            }
        }
        let mut cur = vec![1.0; g.len()];
        cur[cell(&g, 4, 0)] = 10.0;
        cur[cell(&g, 0, 2)] = 5.0;
        let robot = Point::new(1.0, 1.0);
        let any = GlobalOptions {
            target: TargetRule::MostCuriousAny,
            ..GlobalOptions::paper(true)
        };
        let nb = next_best_cell_with(&g, &v, robot, &cur, &any).unwrap();
        assert_eq!(nb.target, Some(cell(&g, 4, 0)));
        assert_eq!(nb.cell, cell(&g, 1, 1));
        // With every cell of that path visited, the most curious unvisited
        // cell (0, 2) is the target.
        for (i, j) in [(1, 1), (2, 2), (3, 1)] {
            for _ in 0..3 {
                v.record(Some(cell(&g, i, j)));
            }
        }
        let nb = next_best_cell_with(&g, &v, robot, &cur, &any).unwrap();
        assert_eq!(nb.target, Some(cell(&g, 0, 2)));
        assert_eq!(nb.cell, cell(&g, 0, 1));
    }

    #[test]
    fn steering_around_an_obstacle() {
        let (r, g) = walled();
        let s = Scenario::reference_site();
        let mut map = Map::from_scenario(&s);
        map.region = r;
        map.cells = g.clone();
        let flat = vec![1.0; g.len()];
        // In the clear: straight at the sub-goal centre.
        let sub = cell(&g, 1, 2);
        assert_eq!(
            steering_point(&map, Point::new(1.0, 1.0), sub, &flat),
            g.centres()[sub]
        );
        // Behind the wall: at the next cell on the path, (1, 1).
        let sub = cell(&g, 4, 0);
        assert_eq!(
            steering_point(&map, Point::new(1.0, 1.0), sub, &flat),
            g.centres()[cell(&g, 1, 1)]
        );
        // From outside any free cell (in the wall's column, north of the
        // wall's cell row 1 but in cell (2, 1) which is not free): the first
        // path cell, the nearest free cell.
        let p = Point::new(6.2, 5.0);
        let n = g.nearest_free(p).unwrap();
        let sp = steering_point(&map, p, sub, &flat);
        assert_eq!(sp, g.centres()[n]);
    }
}
