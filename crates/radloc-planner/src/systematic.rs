//! The systematic survey: a boustrophedon (lawn-mower) path over the region
//! of interest, the reference trajectory of the paper (algorithm.md §6).
//!
//! # The path
//!
//! Let c = `line_spacing`/2 and F the points of the region at least c from
//! the outer boundary and from every obstacle
//! ([`clearance_polygons`]: the boundary shrunk by c minus the obstacles
//! grown by c).
//!
//! * Lines parallel to x, `line_spacing` apart, the first one c above the
//!   lowest point of the region; a line is kept while its band (± c) meets
//!   F, and is moved into F's vertical extent when it lies just outside it
//!   (so a sharp lowest corner still gets visited).
//! * Each line is cut to its sections inside F (points on F's rings count
//!   as inside, so a line lying along a horizontal edge of F keeps it).
//! * Lines are driven in alternating directions, the first one towards +x
//!   (**Decision**: the paper does not say).
//! * Between two lines the path follows F's outer ring (the shrunk
//!   boundary) the shorter way round.
//! * Where a line is cut by an obstacle, the path follows the obstacle's
//!   grown outline on the side towards the next line (+y), unless that side
//!   is more than [`DETOUR_RATIO`] times longer than the other
//!   (**Decision**: a line that only grazes an obstacle passes it on the
//!   near side).
//! * Two sections that F does not join (a passage narrower than
//!   `line_spacing` splits F) are joined by a shortest path through the
//!   free region itself, with vertices 2 cm off its rings.
//!
//! Every segment is checked with [`Region::segment_is_free`]; this is an
//! invariant of the construction, and a segment that fails (it should not)
//! is replaced by a shortest free path.
//!
//! On the reference site (1 m lines, 0.6 m/s, Δt = 1 s) the path is 283 m
//! long and gives 472 samples (the paper's real survey had 437).
//!
//! # Coverage and limitations
//!
//! Inside F every point is within about 0.6 m of a sample, F's own boundary
//! within a line spacing. Nearer the rings the path leaves slivers: along a
//! boundary edge nearly parallel to the lines every other stretch of the
//! shrunk boundary between two line ends is not driven, and the boundary
//! there can be about 1.4 m from every sample (the reference site's lower
//! left corner; 0.7 % of its free area is beyond 1 m). The option
//! [`SystematicOptions::boundary_cover`] visits those stretches (1.05 m,
//! about 10 % more path). Free points in passages narrower than
//! `line_spacing` are only passed on the way through. The lines do not
//! follow a cell decomposition: where the boundary itself cuts a line (a U
//! shape), every line crosses between the arms along the boundary, which
//! is valid but long.

use radloc_core::Region;
use radloc_core::math::{Point, Pose, Real};
use radloc_core::offset::clearance_polygons;
use radloc_core::scenario::SurveyParams;

/// An obstacle is passed on the side towards the next line unless that
/// side is more than this many times longer than the other.
pub const DETOUR_RATIO: Real = 3.0;

/// Half-height of the pair of probe lines (m) that decide which parts of a
/// line lie in F, so that edges of F lying on the line count as inside.
const PROBE: Real = 1e-6;

/// Consecutive path points closer than this (m) are merged.
const MERGE: Real = 1e-5;

/// Clearance (m) of the vertices of the shortest-path fallback.
const FALLBACK_CLEARANCE: Real = 0.02;

/// The systematic survey's polyline of waypoints over `region` for lines
/// `line_spacing` (m) apart (see the module docs).
///
/// The path starts at the +x-going start of the first line and every
/// segment is free ([`Region::segment_is_free`]). It is empty if the region
/// holds no point at `line_spacing/2` from its rings.
///
/// ```
/// use radloc_core::{Point, Region};
/// use radloc_planner::systematic::systematic_path;
///
/// let square = [Point::new(0.0, 0.0), Point::new(4.0, 0.0),
///               Point::new(4.0, 4.0), Point::new(0.0, 4.0)];
/// let r = Region::new(&square, &[]).unwrap();
/// let path = systematic_path(&r, 1.0);
/// // Four lines at y = 0.5, 1.5, 2.5, 3.5 from x = 0.5 to 3.5 and back.
/// assert_eq!(path.len(), 8);
/// assert!(path[0].dist(Point::new(0.5, 0.5)) < 1e-9);
/// assert!(path.windows(2).all(|w| r.segment_is_free(w[0], w[1])));
/// ```
pub fn systematic_path(region: &Region, line_spacing: Real) -> Vec<Point> {
    systematic_path_with(region, &SystematicOptions::new(line_spacing))
}

/// Options of the systematic path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SystematicOptions {
    /// Distance between the lines (m).
    pub line_spacing: Real,
    /// **Deviation** (off by default): between two line ends that no join
    /// connects, visit the shrunk boundary out and back where it is more
    /// than this distance (m) from both lines. The paper's path leaves
    /// slivers up to about 1.4 m from every sample along boundary edges
    /// nearly parallel to the lines; 0.5·`line_spacing` brings that to
    /// about 1.05 m at the price of some 10 % more path on the reference
    /// site.
    pub boundary_cover: Option<Real>,
}

impl SystematicOptions {
    /// The paper's path with lines `line_spacing` (m) apart.
    pub fn new(line_spacing: Real) -> Self {
        Self {
            line_spacing,
            boundary_cover: None,
        }
    }
}

/// [`systematic_path`] with options.
pub fn systematic_path_with(region: &Region, options: &SystematicOptions) -> Vec<Point> {
    build_path(region, options).0
}

/// The systematic survey's samples: poses every `speed`·`sample_period` (m)
/// of path length along [`systematic_path`] with `survey.line_spacing`,
/// the first at the path's start, each heading along the path.
///
/// ```
/// use radloc_core::Scenario;
/// use radloc_planner::systematic::systematic_samples;
///
/// let site = Scenario::reference_site();
/// let samples = systematic_samples(&site.region, &site.survey, site.detector.sample_period);
/// assert!(samples.len() > 400 && samples.len() < 480);
/// assert!(samples.iter().all(|p| site.region.is_free(p.position())));
/// ```
pub fn systematic_samples(
    region: &Region,
    survey: &SurveyParams,
    sample_period: Real,
) -> Vec<Pose> {
    let path = systematic_path(region, survey.line_spacing);
    sample_polyline(&path, survey.speed * sample_period)
}

/// Poses every `step` (m) of path length along the polyline `path`, the
/// first at its start, each heading along the segment it lies on (a pose
/// at a vertex takes the outgoing segment's heading, the last one the
/// incoming). A single point gives one pose with heading 0; an empty path
/// none.
pub fn sample_polyline(path: &[Point], step: Real) -> Vec<Pose> {
    assert!(step > 0.0, "the sampling step must be positive, got {step}");
    match path {
        [] => return Vec::new(),
        [p] => return vec![Pose::new(p.x, p.y, 0.0)],
        _ => {}
    }
    let mut out = Vec::new();
    let mut start = 0.0; // arc length at the start of the current segment
    let mut k = 0usize; // next sample index
    let last = path.len() - 2;
    for (i, w) in path.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        let len = a.dist(b);
        if len <= 0.0 {
            continue;
        }
        let heading = (b.y - a.y).atan2(b.x - a.x);
        let end = start + len;
        loop {
            let s = k as Real * step;
            let inside = if i == last { s <= end + 1e-9 } else { s < end };
            if !inside {
                break;
            }
            let t = ((s - start) / len).clamp(0.0, 1.0);
            let p = a + (b - a) * t;
            out.push(Pose::new(p.x, p.y, heading));
            k += 1;
        }
        start = end;
    }
    out
}

/// Where a horizontal line meets a ring of F: `ring`, edge `edge` (from
/// vertex `edge` to `edge + 1`), at `point`.
#[derive(Debug, Clone, Copy)]
struct Crossing {
    ring: usize,
    edge: usize,
    t: Real,
    point: Point,
}

/// A section of a line inside F, from `a` (smaller x) to `b`.
#[derive(Debug, Clone, Copy)]
struct Section {
    a: Crossing,
    b: Crossing,
}

/// F as a flat list of open rings.
struct Rings {
    rings: Vec<Vec<Point>>,
    ymin: Real,
    ymax: Real,
}

impl Rings {
    fn new(region: &Region, clearance: Real) -> Self {
        let rings: Vec<Vec<Point>> = clearance_polygons(region, clearance)
            .into_iter()
            .flat_map(|p| std::iter::once(p.exterior).chain(p.holes))
            .filter(|r| r.len() >= 3)
            .collect();
        let ys = rings.iter().flatten().map(|p| p.y);
        let ymin = ys.clone().fold(Real::INFINITY, Real::min);
        let ymax = ys.fold(Real::NEG_INFINITY, Real::max);
        Self { rings, ymin, ymax }
    }

    /// Sections of the line at height `y` inside F (even-odd rule, a vertex
    /// counts as below the line).
    fn sections_at(&self, y: Real) -> Vec<Section> {
        let mut xs: Vec<Crossing> = Vec::new();
        for (r, ring) in self.rings.iter().enumerate() {
            let n = ring.len();
            for e in 0..n {
                let (p, q) = (ring[e], ring[(e + 1) % n]);
                if (p.y <= y) != (q.y <= y) {
                    let t = (y - p.y) / (q.y - p.y);
                    xs.push(Crossing {
                        ring: r,
                        edge: e,
                        t,
                        point: Point::new(p.x + t * (q.x - p.x), y),
                    });
                }
            }
        }
        xs.sort_by(|a, b| a.point.x.total_cmp(&b.point.x));
        xs.chunks_exact(2)
            .map(|c| Section { a: c[0], b: c[1] })
            .collect()
    }

    /// Sections of the closed F on the line at `y`: the union of the
    /// sections just below and just above it.
    fn closed_sections_at(&self, y: Real) -> Vec<Section> {
        let mut all = self.sections_at(y - PROBE);
        all.extend(self.sections_at(y + PROBE));
        all.sort_by(|a, b| a.a.point.x.total_cmp(&b.a.point.x));
        let mut out: Vec<Section> = Vec::with_capacity(all.len());
        for s in all {
            match out.last_mut() {
                Some(l) if s.a.point.x <= l.b.point.x => {
                    if s.b.point.x > l.b.point.x {
                        l.b = s.b;
                    }
                }
                _ => out.push(s),
            }
        }
        out
    }

    /// The two walks along a ring from crossing `a` to crossing `b` (same
    /// ring): forwards (increasing vertex index) and backwards, each the
    /// list of ring vertices passed, without the end points.
    fn walks(&self, a: &Crossing, b: &Crossing) -> [Vec<Point>; 2] {
        let ring = &self.rings[a.ring];
        let n = ring.len();
        let mut fwd = Vec::new();
        if !(a.edge == b.edge && b.t >= a.t) {
            let mut i = (a.edge + 1) % n;
            loop {
                fwd.push(ring[i]);
                if i == b.edge {
                    break;
                }
                i = (i + 1) % n;
            }
        }
        let mut bwd = Vec::new();
        if !(a.edge == b.edge && b.t <= a.t) {
            let stop = (b.edge + 1) % n;
            let mut i = a.edge;
            loop {
                bwd.push(ring[i]);
                if i == stop {
                    break;
                }
                i = (i + n - 1) % n;
            }
        }
        [fwd, bwd]
    }
}

/// Distance from `p` to the segment ab.
fn dist_to_segment(p: Point, a: Point, b: Point) -> Real {
    let d = b - a;
    let l2 = d.x * d.x + d.y * d.y;
    let t = if l2 > 0.0 {
        (((p.x - a.x) * d.x + (p.y - a.y) * d.y) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.dist(a + d * t)
}

fn walk_length(from: Point, via: &[Point], to: Point) -> Real {
    let mut len = 0.0;
    let mut p = from;
    for &q in via.iter().chain(std::iter::once(&to)) {
        len += p.dist(q);
        p = q;
    }
    len
}

impl Rings {
    /// An out-and-back trip from `pos` (on crossing `a`) along the ring
    /// towards crossing `b` (same ring, the shorter way), as far as the
    /// last point of that walk farther than `r` (m) from both `seg_a` and
    /// `seg_b` (the line sections ending at `a` and starting at `b`); `None`
    /// if there is none.
    fn excursion(
        &self,
        a: &Crossing,
        b: &Crossing,
        pos: Point,
        seg_a: (Point, Point),
        seg_b: (Point, Point),
        r: Real,
    ) -> Option<Vec<Point>> {
        if a.ring != b.ring {
            return None;
        }
        let [fwd, bwd] = self.walks(a, b);
        let w = if walk_length(pos, &fwd, b.point) <= walk_length(pos, &bwd, b.point) {
            fwd
        } else {
            bwd
        };
        let uncovered = |q: Point| {
            dist_to_segment(q, seg_a.0, seg_a.1) > r && dist_to_segment(q, seg_b.0, seg_b.1) > r
        };
        // Walk backwards from b, in steps of at most 5 cm, to the first
        // uncovered point.
        let mut chain: Vec<Point> = Vec::with_capacity(w.len() + 2);
        chain.push(pos);
        chain.extend(&w);
        chain.push(b.point);
        for i in (1..chain.len()).rev() {
            let (p, q) = (chain[i - 1], chain[i]);
            let n = (p.dist(q) / 0.05).ceil().max(1.0) as usize;
            for k in 0..n {
                let t = k as Real / n as Real;
                let x = q + (p - q) * t;
                if uncovered(x) {
                    let mut out: Vec<Point> = chain[1..i].to_vec();
                    out.push(x);
                    out.extend(chain[1..i].iter().rev());
                    out.push(pos);
                    return Some(out);
                }
            }
        }
        None
    }
}

/// Shortest paths through the free region itself (visibility graph on the
/// vertices of the region offset by [`FALLBACK_CLEARANCE`]), built on first
/// use.
struct Fallback<'a> {
    region: &'a Region,
    nodes: Vec<Point>,
    adj: Option<Vec<Vec<(usize, Real)>>>,
}

impl<'a> Fallback<'a> {
    fn new(region: &'a Region) -> Self {
        Self {
            region,
            nodes: Vec::new(),
            adj: None,
        }
    }

    fn graph(&mut self) -> &Vec<Vec<(usize, Real)>> {
        if self.adj.is_none() {
            self.nodes = clearance_polygons(self.region, FALLBACK_CLEARANCE)
                .iter()
                .flat_map(|p| p.rings().flatten().copied().collect::<Vec<_>>())
                .filter(|&p| self.region.is_free(p))
                .collect();
            let n = self.nodes.len();
            let mut adj = vec![Vec::new(); n];
            for i in 0..n {
                for j in i + 1..n {
                    let (a, b) = (self.nodes[i], self.nodes[j]);
                    if self.region.segment_is_free(a, b) {
                        let d = a.dist(b);
                        adj[i].push((j, d));
                        adj[j].push((i, d));
                    }
                }
            }
            self.adj = Some(adj);
        }
        self.adj.as_ref().unwrap()
    }

    /// A free polyline from `p` to `q` (both free), without `p` and with `q`.
    fn path(&mut self, p: Point, q: Point) -> Option<Vec<Point>> {
        if self.region.segment_is_free(p, q) {
            return Some(vec![q]);
        }
        if !self.region.is_free(p) || !self.region.is_free(q) {
            return None;
        }
        let region = self.region;
        let adj = self.graph().clone();
        let nodes = &self.nodes;
        let n = nodes.len();
        // Node n is p, node n + 1 is q.
        let from_p: Vec<(usize, Real)> = (0..n)
            .filter(|&i| region.segment_is_free(p, nodes[i]))
            .map(|i| (i, p.dist(nodes[i])))
            .collect();
        let to_q: Vec<Real> = (0..n)
            .map(|i| {
                if region.segment_is_free(nodes[i], q) {
                    nodes[i].dist(q)
                } else {
                    Real::INFINITY
                }
            })
            .collect();
        let mut dist = vec![Real::INFINITY; n];
        let mut prev = vec![usize::MAX; n];
        let mut done = vec![false; n];
        for &(i, d) in &from_p {
            dist[i] = d;
        }
        let (mut best, mut best_node) = (Real::INFINITY, usize::MAX);
        while let Some(u) = (0..n)
            .filter(|&i| !done[i] && dist[i].is_finite())
            .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))
        {
            if dist[u] >= best {
                break;
            }
            done[u] = true;
            if dist[u] + to_q[u] < best {
                best = dist[u] + to_q[u];
                best_node = u;
            }
            for &(v, w) in &adj[u] {
                if !done[v] && dist[u] + w < dist[v] {
                    dist[v] = dist[u] + w;
                    prev[v] = u;
                }
            }
        }
        if best_node == usize::MAX {
            return None;
        }
        let mut chain = vec![q];
        let mut u = best_node;
        while u != usize::MAX {
            chain.push(nodes[u]);
            u = prev[u];
        }
        chain.reverse();
        Some(chain)
    }
}

/// Accumulates the path, merging near-duplicate points.
struct PathBuilder {
    pts: Vec<Point>,
}

impl PathBuilder {
    fn push(&mut self, p: Point) {
        if self.pts.last().is_none_or(|q| q.dist(p) > MERGE) {
            self.pts.push(p);
        }
    }
}

/// The path and the number of segments the final check had to replace.
fn build_path(region: &Region, options: &SystematicOptions) -> (Vec<Point>, usize) {
    let line_spacing = options.line_spacing;
    assert!(
        line_spacing > 0.0,
        "line spacing must be positive, got {line_spacing}"
    );
    let c = 0.5 * line_spacing;
    let f = Rings::new(region, c);
    if f.rings.is_empty() {
        return (Vec::new(), 0);
    }
    let (lo, hi) = region.bbox();

    // The lines, each with its sections in driving order.
    let mut lines: Vec<(Real, Vec<Section>)> = Vec::new();
    let mut k = 0usize;
    loop {
        let y = lo.y + (k as Real + 0.5) * line_spacing;
        k += 1;
        if y - c > hi.y || y - c > f.ymax {
            break;
        }
        if y + c < f.ymin {
            continue;
        }
        let y = y.clamp(f.ymin, f.ymax);
        let mut sections = f.closed_sections_at(y);
        if sections.is_empty() {
            continue;
        }
        if lines.len() % 2 == 1 {
            sections.reverse();
            for s in &mut sections {
                std::mem::swap(&mut s.a, &mut s.b);
            }
        }
        lines.push((y, sections));
    }

    let mut fallback = Fallback::new(region);
    let mut path = PathBuilder { pts: Vec::new() };
    let mut here: Option<(Point, Crossing)> = None;
    for (li, (y, sections)) in lines.iter().enumerate() {
        for (si, s) in sections.iter().enumerate() {
            let start = Point::new(s.a.point.x, *y);
            if let Some((pos, from)) = here {
                // From the end of the previous section to this one's start.
                let within_line = si > 0;
                let joined = if from.ring == s.a.ring {
                    let [fwd, bwd] = f.walks(&from, &s.a);
                    let lf = walk_length(pos, &fwd, start);
                    let lb = walk_length(pos, &bwd, start);
                    let pick_fwd = if within_line {
                        // Towards the next line: +y.
                        let up = |w: &[Point]| {
                            let hi = w.iter().map(|p| p.y - y).fold(0.0, Real::max);
                            let lo = w.iter().map(|p| y - p.y).fold(0.0, Real::max);
                            hi > lo
                        };
                        match (up(&fwd), up(&bwd)) {
                            (true, false) if lf <= DETOUR_RATIO * lb => true,
                            (false, true) if lb <= DETOUR_RATIO * lf => false,
                            _ => lf <= lb,
                        }
                    } else {
                        lf <= lb
                    };
                    let w = if pick_fwd { fwd } else { bwd };
                    let mut v = w;
                    v.push(start);
                    Some(v)
                } else {
                    fallback.path(pos, start)
                };
                match joined {
                    Some(v) => v.into_iter().for_each(|p| path.push(p)),
                    // Unreachable through the free region (a gap narrower
                    // than twice the fallback clearance): skip the section.
                    None => continue,
                }
            } else {
                path.push(start);
            }
            let end = Point::new(s.b.point.x, *y);
            path.push(end);
            here = Some((end, s.b));
        }
        // Option: where the ends of this line and the previous one are
        // not joined, visit the parts of the shrunk boundary far from both.
        if li > 0
            && let Some(r) = options.boundary_cover
            && let (Some((pos, _)), Some(last), Some(prev)) =
                (here, sections.last(), lines[li - 1].1.first())
        {
            let yp = lines[li - 1].0;
            let seg_a = (Point::new(last.a.point.x, *y), pos);
            let seg_b = (
                Point::new(prev.a.point.x, yp),
                Point::new(prev.b.point.x, yp),
            );
            if let Some(v) = f.excursion(&last.b, &prev.a, pos, seg_a, seg_b, r) {
                v.into_iter().for_each(|p| path.push(p));
            }
        }
    }

    // The final check: every segment free, or replaced.
    let pts = path.pts;
    let mut out = PathBuilder {
        pts: Vec::with_capacity(pts.len()),
    };
    let mut repairs = 0;
    for (i, &p) in pts.iter().enumerate() {
        if i == 0 {
            out.push(p);
            continue;
        }
        let a = *out.pts.last().unwrap();
        if region.segment_is_free(a, p) {
            out.push(p);
        } else if let Some(v) = fallback.path(a, p) {
            repairs += 1;
            v.into_iter().for_each(|q| out.push(q));
        }
    }
    (out.pts, repairs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_core::Scenario;
    use radloc_core::geometry::CellGrid;

    use radloc_core::geometry::square_ring as square;

    fn survey() -> SurveyParams {
        SurveyParams {
            line_spacing: 1.0,
            speed: 0.6,
            ..Scenario::reference_site().survey
        }
    }

    /// A U shape open at the top: 12 m wide, arms 4 m wide, 10 m tall.
    fn u_shape() -> Region {
        let b = [
            Point::new(0.0, 0.0),
            Point::new(12.0, 0.0),
            Point::new(12.0, 10.0),
            Point::new(8.0, 10.0),
            Point::new(8.0, 4.0),
            Point::new(4.0, 4.0),
            Point::new(4.0, 10.0),
            Point::new(0.0, 10.0),
        ];
        Region::new(&b, &[]).unwrap()
    }

    /// An L shape, rotated, with an obstacle.
    fn l_shape() -> Region {
        let b = [
            Point::new(0.0, 0.0),
            Point::new(14.0, 1.0),
            Point::new(13.5, 6.0),
            Point::new(6.0, 5.5),
            Point::new(5.0, 13.0),
            Point::new(-0.5, 12.0),
        ];
        Region::new(&b, &[square(2.0, 2.0, 1.5)]).unwrap()
    }

    /// A 20 m × 15 m room with 12 obstacles, some closer than a line
    /// spacing to each other (their grown outlines merge), some tilted.
    fn many_obstacles() -> Region {
        let mut obs = Vec::new();
        for j in 0..3 {
            for i in 0..4 {
                let x = 2.0 + 4.5 * i as Real + 0.3 * j as Real;
                let y = 2.0 + 4.5 * j as Real;
                obs.push(square(x, y, 1.2 + 0.3 * ((i + j) % 3) as Real));
            }
        }
        // Two obstacles 0.6 m apart (grown outlines overlap).
        obs[1] = square(6.6, 2.0, 1.0);
        obs[2] = square(8.2, 2.0, 1.0);
        // A tilted one.
        obs[5] = vec![
            Point::new(7.2, 7.5),
            Point::new(8.5, 6.8),
            Point::new(9.2, 8.1),
            Point::new(7.9, 8.8),
        ];
        let b = [
            Point::new(0.0, 0.0),
            Point::new(20.0, 0.0),
            Point::new(20.0, 15.0),
            Point::new(0.0, 15.0),
        ];
        Region::new(&b, &obs).unwrap()
    }

    /// Two rooms joined by a 0.8 m corridor: F splits at a spacing of 1 m.
    fn two_rooms() -> Region {
        let b = [
            Point::new(0.0, 0.0),
            Point::new(6.0, 0.0),
            Point::new(6.0, 2.6),
            Point::new(9.0, 2.6),
            Point::new(9.0, 0.0),
            Point::new(15.0, 0.0),
            Point::new(15.0, 6.0),
            Point::new(9.0, 6.0),
            Point::new(9.0, 3.4),
            Point::new(6.0, 3.4),
            Point::new(6.0, 6.0),
            Point::new(0.0, 6.0),
        ];
        Region::new(&b, &[square(2.0, 2.0, 1.0)]).unwrap()
    }

    fn regions() -> Vec<(&'static str, Region)> {
        vec![
            ("square", Region::new(&square(0.0, 0.0, 10.0), &[]).unwrap()),
            ("reference site", Scenario::reference_site().region),
            ("many obstacles", many_obstacles()),
            ("L", l_shape()),
            ("U", u_shape()),
            ("two rooms", two_rooms()),
        ]
    }

    #[test]
    fn square_by_hand() {
        let r = Region::new(&square(0.0, 0.0, 10.0), &[]).unwrap();
        let path = systematic_path(&r, 1.0);
        // 10 lines of 9 m joined by 9 moves of 1 m: 99 m.
        assert_eq!(path.len(), 20);
        let near = |p: Point, x: Real, y: Real| p.dist(Point::new(x, y)) < 1e-6;
        assert!(near(path[0], 0.5, 0.5), "{:?}", path[0]);
        assert!(near(path[1], 9.5, 0.5), "{:?}", path[1]);
        assert!(near(path[2], 9.5, 1.5), "{:?}", path[2]);
        assert!(near(path[19], 0.5, 9.5), "{:?}", path[19]);
        let len: Real = path.windows(2).map(|w| w[0].dist(w[1])).sum();
        assert!((len - 99.0).abs() < 1e-6, "{len}");
        let s = systematic_samples(&r, &survey(), 1.0);
        // Samples at 0, 0.6, ..., 99.0 m: 166.
        assert_eq!(s.len(), 166);
        assert!(near(s[0].position(), 0.5, 0.5) && s[0].heading == 0.0);
        assert!(near(s[1].position(), 1.1, 0.5));
        assert!(near(s[165].position(), 0.5, 9.5));
        // Heading: +x on the first line, +y on the join (9.6 m), −x on the
        // second line.
        assert_eq!(s[14].heading, 0.0);
        assert!((s[16].heading - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((s[17].heading.abs() - std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn sample_polyline_edges() {
        assert!(sample_polyline(&[], 0.6).is_empty());
        assert_eq!(
            sample_polyline(&[Point::new(1.0, 2.0)], 0.6),
            vec![Pose::new(1.0, 2.0, 0.0)]
        );
        // 1.2 m exactly: samples at 0, 0.6 and 1.2 (the end), all heading +y.
        let s = sample_polyline(&[Point::new(0.0, 0.0), Point::new(0.0, 1.2)], 0.6);
        assert_eq!(s.len(), 3);
        assert!(
            s.iter()
                .all(|p| (p.heading - std::f64::consts::FRAC_PI_2).abs() < 1e-12)
        );
        assert!((s[2].y - 1.2).abs() < 1e-12);
    }

    #[test]
    fn every_sample_and_segment_is_free() {
        let options = [
            SystematicOptions::new(1.0),
            SystematicOptions {
                line_spacing: 1.0,
                boundary_cover: Some(0.5),
            },
            SystematicOptions::new(0.7),
        ];
        for (name, r) in regions() {
            for o in &options {
                let (path, repairs) = build_path(&r, o);
                assert!(!path.is_empty(), "{name}");
                assert_eq!(repairs, 0, "{name} {o:?}: the construction needed repairs");
                assert_free(&r, &path, &format!("{name} {o:?}"));
            }
        }
    }

    fn assert_free(r: &Region, path: &[Point], name: &str) {
        for w in path.windows(2) {
            assert!(
                r.segment_is_free(w[0], w[1]),
                "{name}: {:?} -> {:?}",
                w[0],
                w[1]
            );
        }
        let s = sample_polyline(path, 0.6);
        for p in &s {
            assert!(r.is_free(p.position()), "{name}: sample {p:?}");
        }
        // Consecutive samples are one step of path length apart, so never
        // further apart in the plane.
        for w in s.windows(2) {
            assert!(
                w[0].position().dist(w[1].position()) <= 0.6 + 1e-9,
                "{name}"
            );
        }
    }

    /// Distances from the free points of a 0.1 m grid to the nearest sample:
    /// the largest, the largest over points at least `c` from every ring
    /// (inside F), and the fraction farther than 1 m.
    fn gaps(region: &Region, samples: &[Pose], c: Real) -> (Real, Point, Real, Real) {
        let (lo, hi) = region.bbox();
        let (mut worst, mut at, mut worst_f) = (0.0, lo, 0.0);
        let (mut n, mut far) = (0usize, 0usize);
        let h = 0.1;
        let nx = ((hi.x - lo.x) / h).ceil() as usize;
        let ny = ((hi.y - lo.y) / h).ceil() as usize;
        for j in 0..=ny {
            for i in 0..=nx {
                let p = Point::new(lo.x + i as Real * h, lo.y + j as Real * h);
                if !region.is_free(p) {
                    continue;
                }
                let d = samples
                    .iter()
                    .map(|s| s.position().dist2(p))
                    .fold(Real::INFINITY, Real::min)
                    .sqrt();
                n += 1;
                far += usize::from(d > 1.0);
                if d > worst {
                    (worst, at) = (d, p);
                }
                let in_f = region.dist_to_boundary(p) >= c
                    && (0..region.obstacles().len()).all(|k| region.dist_to_obstacle(k, p) >= c);
                if in_f && d > worst_f {
                    worst_f = d;
                }
            }
        }
        (worst, at, worst_f, far as Real / n as Real)
    }

    #[test]
    fn coverage() {
        let cover = SystematicOptions {
            line_spacing: 1.0,
            boundary_cover: Some(0.5),
        };
        for (name, r) in regions() {
            let s = systematic_samples(&r, &survey(), 1.0);
            let grid = CellGrid::new(&r, 3.0);
            let mut hit = vec![false; grid.len()];
            for p in &s {
                if let Some(k) = grid.free_cell_of(p.position()) {
                    hit[k] = true;
                }
            }
            let missed: Vec<Point> = (0..grid.len())
                .filter(|&k| !hit[k])
                .map(|k| grid.centres()[k])
                .collect();
            assert!(
                missed.is_empty(),
                "{name}: cells without a sample at {missed:?}"
            );

            // Inside F, lines 1 m apart sampled every 0.6 m leave at most
            // sqrt(0.5² + 0.3²) = 0.58 m in the open; F's own boundary can
            // lie up to a line spacing from the nearest line where no join
            // drives it (the reference site's lower edge: 0.92 m).
            let (gap, at, gap_f, far) = gaps(&r, &s, 0.5);
            println!(
                "{name}: {} samples; worst gap {gap:.2} m at ({:.1}, {:.1}), inside F {gap_f:.2} m; \
                 {:.2} % of free points farther than 1 m",
                s.len(),
                at.x,
                at.y,
                100.0 * far
            );
            assert!(
                gap_f < 1.0,
                "{name}: a point of F {gap_f:.2} m from every sample"
            );
            // In the 0.5 m strip along the rings the paper's path leaves
            // slivers: along an edge nearly parallel to the lines, every
            // other stretch of the shrunk boundary between two line ends is
            // not driven, and the boundary lies up to about 1.4 m from the
            // nearest line (reference site: its lower left corner). The
            // region below an obstacle that the lines pass on its upper side
            // is a line spacing from the line below.
            assert!(
                gap < 1.5,
                "{name}: a free point {gap:.2} m from every sample at {at:?}"
            );
            assert!(
                far < 0.01,
                "{name}: {:.2} % of free points beyond 1 m",
                100.0 * far
            );

            // The boundary-cover option closes the slivers.
            let path = systematic_path_with(&r, &cover);
            let s = sample_polyline(&path, 0.6);
            let (gap, at, _, _) = gaps(&r, &s, 0.5);
            println!(
                "{name} with boundary cover: {} samples, worst gap {gap:.2} m",
                s.len()
            );
            assert!(gap < 1.1, "{name} (boundary cover): {gap:.2} m at {at:?}");
        }
    }

    #[test]
    fn reference_site_count_and_order() {
        let site = Scenario::reference_site();
        let s = systematic_samples(&site.region, &site.survey, site.detector.sample_period);
        let path = systematic_path(&site.region, site.survey.line_spacing);
        let len: Real = path.windows(2).map(|w| w[0].dist(w[1])).sum();
        println!("reference site: {} samples, path {len:.1} m", s.len());
        // The paper's real survey had 437 samples; our reconstruction of the
        // site gives about 470.
        assert!((410..=500).contains(&s.len()), "{} samples", s.len());
        let closest = |p: Point| {
            (0..s.len())
                .min_by(|&a, &b| {
                    s[a].position()
                        .dist2(p)
                        .total_cmp(&s[b].position().dist2(p))
                })
                .unwrap()
        };
        let first_within = |p: Point, d: Real| s.iter().position(|q| q.position().dist(p) <= d);
        let mut idx = Vec::new();
        for src in &site.sources {
            let k = closest(src.position);
            let d = s[k].position().dist(src.position);
            let f2 = first_within(src.position, 2.0).unwrap();
            let f3 = first_within(src.position, 3.0).unwrap();
            println!(
                "{}: closest approach at sample {k} ({d:.2} m); first within 3 m at {f3}, within 2 m at {f2}",
                src.label
            );
            assert!(
                d < 0.6,
                "{}: the path passes {d:.2} m from it at best",
                src.label
            );
            idx.push((src.label.clone(), k, f3));
        }
        let get = |l: &str| idx.iter().find(|x| x.0 == l).unwrap().clone();
        let (s1, s2, s3) = (get("S1"), get("S2"), get("S3"));
        // The paper first localised S2 near iteration 20, S1 near 65 and S3
        // after 260: the order in which the survey comes near them.
        assert!(s2.1 < s1.1 && s1.1 < s3.1, "closest approach order {idx:?}");
        assert!(
            s2.2 < s1.2 && s1.2 < s3.2,
            "order of coming within 3 m {idx:?}"
        );
        // S2 is passed at 1.7 m on the second line, within the first 25
        // samples; S3 is not approached before sample 150.
        assert!(s2.2 <= 25 && s3.2 >= 150, "{idx:?}");
        // Closest approaches: loose bands around this construction's
        // (S2 on the line y = 3.5, S1 on y = 6.5, S3 on y = 10.5).
        assert!((30..=110).contains(&s2.1), "{idx:?}");
        assert!((130..=250).contains(&s1.1), "{idx:?}");
        assert!((260..=400).contains(&s3.1), "{idx:?}");
    }

    #[test]
    fn scenario_files() {
        // Every scenario of the repository (those that load: their own tests
        // check them): free path, every cell sampled, no point far away.
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let Ok(entries) = std::fs::read_dir(&dir) else {
            return;
        };
        let mut files: Vec<_> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        for f in files {
            let Ok(sc) = Scenario::load(Some(&f), &[]) else {
                continue;
            };
            let name = f.display().to_string();
            let (path, repairs) =
                build_path(&sc.region, &SystematicOptions::new(sc.survey.line_spacing));
            assert_eq!(repairs, 0, "{name}");
            assert_free(&sc.region, &path, &name);
            let s = systematic_samples(&sc.region, &sc.survey, sc.detector.sample_period);
            let grid = sc.cells();
            let hit: std::collections::HashSet<usize> = s
                .iter()
                .filter_map(|p| grid.free_cell_of(p.position()))
                .collect();
            assert_eq!(hit.len(), grid.len(), "{name}: a cell without a sample");
            let (gap, at, _, far) = gaps(&sc.region, &s, 0.5 * sc.survey.line_spacing);
            println!(
                "{name}: {} samples, worst gap {gap:.2} m, {:.2} % beyond 1 m",
                s.len(),
                100.0 * far
            );
            if sc.survey.line_spacing <= 1.0 {
                assert!(gap < 1.5, "{name}: {gap:.2} m at {at:?}");
            }
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]
        /// Random star-shaped regions with up to three random obstacles:
        /// every segment and sample of the path is free.
        #[test]
        fn random_regions_stay_free(
            radii in proptest::collection::vec(4.0..12.0f64, 5..12),
            obstacles in proptest::collection::vec((-4.0..4.0f64, -4.0..4.0f64, 0.3..2.0f64, 0.0..1.6f64), 0..4),
            spacing in 0.6..1.4f64,
        ) {
            let n = radii.len();
            let boundary: Vec<Point> = radii
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    let a = std::f64::consts::TAU * i as Real / n as Real;
                    Point::new(r * a.cos(), r * a.sin())
                })
                .collect();
            let obs: Vec<Vec<Point>> = obstacles
                .iter()
                .map(|&(x, y, s, rot)| {
                    (0..4)
                        .map(|k| {
                            let a = rot + std::f64::consts::FRAC_PI_2 * k as Real;
                            Point::new(x + s * a.cos(), y + s * a.sin())
                        })
                        .collect()
                })
                .collect();
            // Keep only obstacle sets that make a valid region.
            let mut kept: Vec<Vec<Point>> = Vec::new();
            for o in obs {
                kept.push(o);
                if Region::new(&boundary, &kept).is_err() {
                    kept.pop();
                }
            }
            let r = Region::new(&boundary, &kept).unwrap();
            let (path, repairs) = build_path(&r, &SystematicOptions::new(spacing));
            proptest::prop_assert_eq!(repairs, 0);
            assert_free(&r, &path, "random region");
        }
    }
}
