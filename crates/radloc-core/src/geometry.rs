//! The region of interest: one simple outer boundary with zero or more
//! obstacles (holes). This module is the only one that talks to the `geo`
//! crate, so that its API churn touches one file.
//!
//! # Boundary semantics
//!
//! * [`Region::in_boundary`]: the outer boundary is a **closed** set, a point
//!   on its edge is inside.
//! * [`Region::in_obstacle`]: obstacles are closed too, a point on an
//!   obstacle's edge is *in* the obstacle.
//! * [`Region::is_free`] = in the boundary and in no obstacle; so a point on
//!   an obstacle's edge is not free, a point on the outer edge is.

use crate::math::{EPS_GEOM, Point, Real};
use geo::coordinate_position::CoordPos;
use geo::{
    Area, BoundingRect, Centroid, CoordinatePosition, Distance, Euclidean, Intersects, Validation,
};
use geo::{Coord, LineString, Polygon};
use thiserror::Error;

/// A problem with a region's geometry; names the ring it is about.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum GeometryError {
    #[error("{ring} needs at least 3 distinct vertices, found {found}")]
    TooFewVertices { ring: String, found: usize },
    #[error("{ring} has a non-finite coordinate")]
    NonFinite { ring: String },
    #[error("{ring} has zero area")]
    ZeroArea { ring: String },
    #[error("{ring} is not simple: {why}")]
    NotSimple { ring: String, why: String },
    #[error("obstacle {index} is not strictly inside the boundary")]
    ObstacleOutside { index: usize },
    #[error("obstacles {a} and {b} overlap or touch")]
    ObstaclesOverlap { a: usize, b: usize },
}

/// A validated region of interest.
#[derive(Debug, Clone)]
pub struct Region {
    boundary: Vec<Point>,
    obstacles: Vec<Vec<Point>>,
    outer: Polygon<Real>,
    holes: Vec<Polygon<Real>>,
    outer_ring: LineString<Real>,
    hole_rings: Vec<LineString<Real>>,
    min: Point,
    max: Point,
}

fn open_ring(ring: &[Point]) -> Vec<Point> {
    let mut v: Vec<Point> = Vec::with_capacity(ring.len());
    for &p in ring {
        if v.last().is_none_or(|q: &Point| q.dist(p) > EPS_GEOM) {
            v.push(p);
        }
    }
    while v.len() > 1 && v[0].dist(*v.last().unwrap()) <= EPS_GEOM {
        v.pop();
    }
    v
}

fn signed_area(ring: &[Point]) -> Real {
    let n = ring.len();
    let mut s = 0.0;
    for i in 0..n {
        let a = ring[i];
        let b = ring[(i + 1) % n];
        s += a.x * b.y - b.x * a.y;
    }
    0.5 * s
}

fn is_degenerate_line(ring: &[Point]) -> bool {
    ring.windows(3)
        .all(|w| orient(w[0], w[1], w[2]).abs() <= 1e-12)
}

fn line_string(ring: &[Point]) -> LineString<Real> {
    let mut coords: Vec<Coord<Real>> = ring.iter().map(|p| Coord { x: p.x, y: p.y }).collect();
    coords.push(coords[0]);
    LineString::new(coords)
}

fn check_ring(ring: &[Point], name: &str) -> Result<(Vec<Point>, Polygon<Real>), GeometryError> {
    if ring.iter().any(|p| !p.is_finite()) {
        return Err(GeometryError::NonFinite { ring: name.into() });
    }
    let mut open = open_ring(ring);
    if open.len() < 3 {
        return Err(GeometryError::TooFewVertices {
            ring: name.into(),
            found: open.len(),
        });
    }
    let a = signed_area(&open);
    if a < 0.0 {
        open.reverse();
    }
    let poly = Polygon::new(line_string(&open), vec![]);
    if a.abs() > 1e-12
        && let Err(e) = poly.check_validation()
    {
        return Err(GeometryError::NotSimple {
            ring: name.into(),
            why: e.to_string(),
        });
    }
    if a.abs() <= 1e-12 {
        // A self-crossing ring can have zero signed area: say which it is.
        if let Err(e) = poly.check_validation()
            && !is_degenerate_line(&open)
        {
            return Err(GeometryError::NotSimple {
                ring: name.into(),
                why: e.to_string(),
            });
        }
        return Err(GeometryError::ZeroArea { ring: name.into() });
    }
    Ok((open, poly))
}

impl Region {
    /// Builds and validates a region. Rings may be open or closed, in either
    /// orientation; they are stored open and counter-clockwise.
    pub fn new(boundary: &[Point], obstacles: &[Vec<Point>]) -> Result<Self, GeometryError> {
        let (boundary, outer) = check_ring(boundary, "the boundary")?;
        let mut obs = Vec::new();
        let mut holes = Vec::new();
        for (i, o) in obstacles.iter().enumerate() {
            let (ring, poly) = check_ring(o, &format!("obstacle {i}"))?;
            let outer_ring = outer.exterior();
            let strictly_inside = ring
                .iter()
                .all(|p| outer.coordinate_position(&Coord { x: p.x, y: p.y }) == CoordPos::Inside)
                && !poly.exterior().intersects(outer_ring);
            if !strictly_inside {
                return Err(GeometryError::ObstacleOutside { index: i });
            }
            for (j, other) in holes.iter().enumerate() {
                if poly.intersects(other) {
                    return Err(GeometryError::ObstaclesOverlap { a: j, b: i });
                }
            }
            obs.push(ring);
            holes.push(poly);
        }
        let rect = outer
            .bounding_rect()
            .expect("a valid polygon has a bounding box");
        let outer_ring = outer.exterior().clone();
        let hole_rings = holes.iter().map(|h| h.exterior().clone()).collect();
        Ok(Self {
            boundary,
            obstacles: obs,
            outer,
            holes,
            outer_ring,
            hole_rings,
            min: Point::new(rect.min().x, rect.min().y),
            max: Point::new(rect.max().x, rect.max().y),
        })
    }

    /// Outer boundary vertices, open ring, counter-clockwise.
    pub fn boundary(&self) -> &[Point] {
        &self.boundary
    }

    /// Obstacle rings, open, counter-clockwise.
    pub fn obstacles(&self) -> &[Vec<Point>] {
        &self.obstacles
    }

    /// Minimum and maximum corner of the boundary's bounding box.
    pub fn bbox(&self) -> (Point, Point) {
        (self.min, self.max)
    }

    /// Area inside the outer boundary (m²), obstacles included.
    pub fn area(&self) -> Real {
        self.outer.unsigned_area()
    }

    /// Area of each obstacle (m²).
    pub fn obstacle_areas(&self) -> Vec<Real> {
        self.holes.iter().map(|h| h.unsigned_area()).collect()
    }

    /// Area a robot may drive on: boundary minus obstacles (m²).
    pub fn free_area(&self) -> Real {
        self.area() - self.obstacle_areas().iter().sum::<Real>()
    }

    /// Centroid of the area inside the outer boundary.
    pub fn centroid(&self) -> Point {
        let c = self.outer.centroid().expect("non-empty polygon");
        Point::new(c.x(), c.y())
    }

    /// Inside the outer boundary, edge included (closed set). A point within
    /// [`EPS_GEOM`] of an edge counts as on it. This is the filter's hot
    /// test (every source hypothesis after every jitter), so it is a direct
    /// crossing-number test over the ring rather than the generic `geo` one.
    #[inline]
    pub fn in_boundary(&self, p: Point) -> bool {
        if p.x < self.min.x || p.x > self.max.x || p.y < self.min.y || p.y > self.max.y {
            return false;
        }
        ring_contains_closed(&self.boundary, p)
    }

    /// Inside or on the edge of obstacle `i`.
    pub fn in_obstacle_i(&self, i: usize, p: Point) -> bool {
        self.holes[i].coordinate_position(&Coord { x: p.x, y: p.y }) != CoordPos::Outside
    }

    /// Inside or on the edge of any obstacle.
    pub fn in_obstacle(&self, p: Point) -> bool {
        (0..self.holes.len()).any(|i| self.in_obstacle_i(i, p))
    }

    /// In the boundary (closed) and in no obstacle (closed): where the robot may be.
    pub fn is_free(&self, p: Point) -> bool {
        self.in_boundary(p) && !self.in_obstacle(p)
    }

    /// Distance from `p` to the outer boundary ring (m), whichever side `p` is on.
    pub fn dist_to_boundary(&self, p: Point) -> Real {
        Euclidean.distance(&geo::Point::new(p.x, p.y), &self.outer_ring)
    }

    /// Distance from `p` to obstacle `i`'s ring (m).
    pub fn dist_to_obstacle(&self, i: usize, p: Point) -> Real {
        Euclidean.distance(&geo::Point::new(p.x, p.y), &self.hole_rings[i])
    }

    /// Whether the straight segment a→b touches any obstacle (closed sets).
    pub fn segment_hits_obstacle(&self, a: Point, b: Point) -> bool {
        let line = geo::Line::new(Coord { x: a.x, y: a.y }, Coord { x: b.x, y: b.y });
        self.holes.iter().any(|h| line.intersects(h))
    }

    /// Whether the segment a→b lies in the free region: both ends in the
    /// closed boundary, no proper crossing of the boundary ring, and no
    /// contact with an obstacle.
    pub fn segment_is_free(&self, a: Point, b: Point) -> bool {
        if !self.in_boundary(a) || !self.in_boundary(b) || self.segment_hits_obstacle(a, b) {
            return false;
        }
        // The mid point guards against chords cutting a reflex corner.
        self.in_boundary((a + b) * 0.5) && !self.crosses_boundary(a, b)
    }

    fn crosses_boundary(&self, a: Point, b: Point) -> bool {
        let n = self.boundary.len();
        for i in 0..n {
            let c = self.boundary[i];
            let d = self.boundary[(i + 1) % n];
            if segments_cross_properly(a, b, c, d) {
                return true;
            }
        }
        false
    }

    /// Whether a polyline (e.g. a sampled arc) stays in the free region.
    pub fn path_is_free(&self, pts: &[Point]) -> bool {
        match pts {
            [] => true,
            [p] => self.is_free(*p),
            _ => pts.windows(2).all(|w| self.segment_is_free(w[0], w[1])),
        }
    }
}

/// Whether `p` is inside the closed polygon `ring` (open ring, any
/// orientation): within [`EPS_GEOM`] of an edge, or inside by the
/// crossing-number rule.
fn ring_contains_closed(ring: &[Point], p: Point) -> bool {
    let n = ring.len();
    let mut inside = false;
    let mut a = ring[n - 1];
    for &b in ring {
        let ex = b.x - a.x;
        let ey = b.y - a.y;
        let cross = ex * (p.y - a.y) - ey * (p.x - a.x);
        let len2 = ex * ex + ey * ey;
        if cross * cross <= EPS_GEOM * EPS_GEOM * len2 {
            let t = ex * (p.x - a.x) + ey * (p.y - a.y);
            if t >= -EPS_GEOM * len2.sqrt() && t <= len2 + EPS_GEOM * len2.sqrt() {
                return true;
            }
        }
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) * ex / ey;
            if p.x < x {
                inside = !inside;
            }
        }
        a = b;
    }
    inside
}

fn orient(a: Point, b: Point, c: Point) -> Real {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

/// True when segments ab and cd cross at a single interior point of both.
fn segments_cross_properly(a: Point, b: Point, c: Point, d: Point) -> bool {
    let o1 = orient(a, b, c);
    let o2 = orient(a, b, d);
    let o3 = orient(c, d, a);
    let o4 = orient(c, d, b);
    let e = 1e-12;
    ((o1 > e && o2 < -e) || (o1 < -e && o2 > e)) && ((o3 > e && o4 < -e) || (o3 < -e && o4 > e))
}

/// The counter-clockwise ring of the axis-aligned square with lower-left
/// corner (x0, y0) and side `side` (m): a convenience for regions and
/// obstacles built in code.
pub fn square_ring(x0: Real, y0: Real, side: Real) -> Vec<Point> {
    vec![
        Point::new(x0, y0),
        Point::new(x0 + side, y0),
        Point::new(x0 + side, y0 + side),
        Point::new(x0, y0 + side),
    ]
}

/// A square grid of cells of side `size` anchored at the minimum corner of
/// the region's bounding box (paper §"Control algorithm", algorithm.md §5.1).
/// A cell is free when its centre is free ([`Region::is_free`]).
#[derive(Debug, Clone)]
pub struct CellGrid {
    pub origin: Point,
    pub size: Real,
    pub nx: usize,
    pub ny: usize,
    /// For every grid cell (row-major, `j * nx + i`), its free-cell index.
    index: Vec<Option<usize>>,
    /// Centres of the free cells, in free-cell index order.
    centres: Vec<Point>,
    /// Grid coordinates (i, j) of each free cell.
    coords: Vec<(usize, usize)>,
}

impl CellGrid {
    pub fn new(region: &Region, size: Real) -> Self {
        let (min, max) = region.bbox();
        let nx = (((max.x - min.x) / size).ceil() as usize).max(1);
        let ny = (((max.y - min.y) / size).ceil() as usize).max(1);
        let mut index = vec![None; nx * ny];
        let mut centres = Vec::new();
        let mut coords = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                let c = Point::new(
                    min.x + (i as Real + 0.5) * size,
                    min.y + (j as Real + 0.5) * size,
                );
                if region.is_free(c) {
                    index[j * nx + i] = Some(centres.len());
                    centres.push(c);
                    coords.push((i, j));
                }
            }
        }
        Self {
            origin: min,
            size,
            nx,
            ny,
            index,
            centres,
            coords,
        }
    }

    /// Number of free cells.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// Centres of the free cells.
    pub fn centres(&self) -> &[Point] {
        &self.centres
    }

    /// Grid coordinates of free cell `k`.
    pub fn coords(&self, k: usize) -> (usize, usize) {
        self.coords[k]
    }

    /// Grid coordinates of the cell containing `p`, if inside the grid.
    pub fn grid_cell(&self, p: Point) -> Option<(usize, usize)> {
        let fx = (p.x - self.origin.x) / self.size;
        let fy = (p.y - self.origin.y) / self.size;
        if !(fx >= 0.0 && fy >= 0.0) {
            return None;
        }
        let (i, j) = (fx.floor() as usize, fy.floor() as usize);
        (i < self.nx && j < self.ny).then_some((i, j))
    }

    /// Free-cell index at grid coordinates (i, j).
    pub fn free_at(&self, i: usize, j: usize) -> Option<usize> {
        if i < self.nx && j < self.ny {
            self.index[j * self.nx + i]
        } else {
            None
        }
    }

    /// Free-cell index of the cell containing `p` (None outside free cells).
    pub fn free_cell_of(&self, p: Point) -> Option<usize> {
        self.grid_cell(p).and_then(|(i, j)| self.free_at(i, j))
    }

    /// Free-cell index whose centre is nearest to `p`.
    pub fn nearest_free(&self, p: Point) -> Option<usize> {
        (0..self.len()).min_by(|&a, &b| {
            p.dist2(self.centres[a])
                .total_cmp(&p.dist2(self.centres[b]))
                .then(a.cmp(&b))
        })
    }

    /// Free neighbours of free cell `k` (8- or 4-connected).
    pub fn neighbours(&self, k: usize, eight: bool) -> Vec<usize> {
        let (i, j) = self.coords[k];
        let mut out = Vec::with_capacity(8);
        for dj in -1i64..=1 {
            for di in -1i64..=1 {
                if (di == 0 && dj == 0) || (!eight && di != 0 && dj != 0) {
                    continue;
                }
                let (ni, nj) = (i as i64 + di, j as i64 + dj);
                if ni < 0 || nj < 0 {
                    continue;
                }
                if let Some(n) = self.free_at(ni as usize, nj as usize) {
                    out.push(n);
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use square_ring as square;

    #[test]
    fn closed_boundary_open_obstacle_semantics() {
        let r = Region::new(&square(0.0, 0.0, 10.0), &[square(4.0, 4.0, 2.0)]).unwrap();
        assert!(
            r.in_boundary(Point::new(0.0, 5.0)),
            "edge of the boundary is inside"
        );
        assert!(r.is_free(Point::new(0.0, 5.0)));
        assert!(
            !r.is_free(Point::new(4.0, 5.0)),
            "edge of an obstacle is not free"
        );
        assert!(!r.is_free(Point::new(5.0, 5.0)));
        assert!(!r.in_boundary(Point::new(-0.1, 5.0)));
        assert!((r.area() - 100.0).abs() < 1e-12);
        assert!((r.free_area() - 96.0).abs() < 1e-12);
    }

    #[test]
    fn fast_boundary_test_agrees_with_geo() {
        let s = crate::scenario::Scenario::reference_site();
        let r = &s.region;
        let mut disagreements = 0;
        for i in 0..200 {
            for j in 0..150 {
                let p = Point::new(-1.0 + i as f64 * 0.127, -1.0 + j as f64 * 0.1234);
                let geo =
                    r.outer.coordinate_position(&Coord { x: p.x, y: p.y }) != CoordPos::Outside;
                if geo != r.in_boundary(p) {
                    disagreements += 1;
                }
            }
        }
        assert_eq!(disagreements, 0);
        // Vertices and edge points are inside (closed set).
        for (k, &v) in r.boundary().iter().enumerate() {
            assert!(r.in_boundary(v), "vertex {k}");
            let w = r.boundary()[(k + 1) % r.boundary().len()];
            assert!(r.in_boundary((v + w) * 0.5), "mid-edge {k}");
            assert!(r.in_boundary(v * 0.3 + w * 0.7), "edge point {k}");
        }
        assert!(!r.in_boundary(Point::new(0.1, 2.3)));
    }

    #[test]
    fn distances_to_rings() {
        let r = Region::new(&square(0.0, 0.0, 10.0), &[square(4.0, 4.0, 2.0)]).unwrap();
        assert!((r.dist_to_boundary(Point::new(1.0, 5.0)) - 1.0).abs() < 1e-12);
        assert!((r.dist_to_obstacle(0, Point::new(5.0, 5.0)) - 1.0).abs() < 1e-12);
        assert!((r.dist_to_obstacle(0, Point::new(2.0, 5.0)) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn rings_open_or_closed_either_orientation() {
        let mut cw = square(0.0, 0.0, 10.0);
        cw.reverse();
        cw.push(cw[0]);
        let r = Region::new(&cw, &[]).unwrap();
        assert_eq!(r.boundary().len(), 4);
        assert!(signed_area(r.boundary()) > 0.0);
    }

    #[test]
    fn rejects_bad_geometry() {
        let bow = vec![
            Point::new(0.0, 0.0),
            Point::new(10.0, 10.0),
            Point::new(10.0, 0.0),
            Point::new(0.0, 10.0),
        ];
        assert!(matches!(
            Region::new(&bow, &[]),
            Err(GeometryError::NotSimple { .. })
        ));
        let line = vec![
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(2.0, 0.0),
        ];
        assert!(matches!(
            Region::new(&line, &[]),
            Err(GeometryError::ZeroArea { .. })
        ));
        let two = vec![
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(0.0, 0.0),
        ];
        assert!(matches!(
            Region::new(&two, &[]),
            Err(GeometryError::TooFewVertices { .. })
        ));
        let outside = Region::new(&square(0.0, 0.0, 10.0), &[square(9.0, 4.0, 2.0)]);
        assert_eq!(
            outside.unwrap_err(),
            GeometryError::ObstacleOutside { index: 0 }
        );
        let overlap = Region::new(
            &square(0.0, 0.0, 10.0),
            &[square(2.0, 2.0, 2.0), square(3.0, 3.0, 2.0)],
        );
        assert_eq!(
            overlap.unwrap_err(),
            GeometryError::ObstaclesOverlap { a: 0, b: 1 }
        );
    }

    #[test]
    fn segments_against_obstacles() {
        let r = Region::new(&square(0.0, 0.0, 10.0), &[square(4.0, 4.0, 2.0)]).unwrap();
        assert!(!r.segment_is_free(Point::new(3.0, 5.0), Point::new(7.0, 5.0)));
        assert!(r.segment_is_free(Point::new(3.0, 1.0), Point::new(7.0, 1.0)));
        assert!(!r.segment_is_free(Point::new(3.0, 1.0), Point::new(11.0, 1.0)));
        // Touching an obstacle corner counts as a hit.
        assert!(!r.segment_is_free(Point::new(3.0, 3.0), Point::new(5.0, 5.0)));
    }

    #[test]
    fn cell_grid_on_a_square() {
        let r = Region::new(&square(0.0, 0.0, 9.0), &[square(3.5, 3.5, 2.0)]).unwrap();
        let g = CellGrid::new(&r, 3.0);
        assert_eq!((g.nx, g.ny), (3, 3));
        assert_eq!(g.len(), 8, "the centre cell's centre is in the obstacle");
        assert_eq!(g.free_cell_of(Point::new(4.5, 4.5)), None);
        let k = g.free_cell_of(Point::new(0.5, 0.5)).unwrap();
        assert_eq!(g.neighbours(k, true).len(), 2);
        assert_eq!(g.neighbours(k, false).len(), 2);
    }
}
