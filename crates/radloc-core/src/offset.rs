//! Offsetting a region: the part of it that keeps a clearance from the
//! outer boundary and from every obstacle.
//!
//! [`clearance_polygons`] returns the points of a [`Region`] whose distance
//! to the outer boundary ring and to every obstacle is at least `clearance`
//! (m): the boundary shrunk by `clearance` minus the obstacles grown by it
//! (a Minkowski erosion and dilation with a disc). The result may have
//! several parts (a narrow passage closes) or none (the region is too thin).
//!
//! # Boundary semantics and accuracy
//!
//! The result is a closed set given by its rings. Round parts (around the
//! obstacles' corners, at reflex corners of the boundary) are polygonal,
//! with vertices on the exact offset curve and one chord per 0.2 rad, so a
//! chord comes up to `clearance·(1 − cos 0.1)` = 0.5 % of the clearance
//! closer than asked; straight parts are exact up to the rounding of the
//! boolean engine (about 1e-9 relative). Everything inside or on the rings
//! is therefore at least 0.99·`clearance` from the region's rings, hence
//! free for any positive clearance.
//!
//! This module, like [`crate::geometry`], is one of the two places that
//! talk to the `geo` crate.

use crate::geometry::Region;
use crate::math::{EPS_GEOM, Point, Real};
use geo::{Buffer, Coord, LineString, Polygon};

/// One part of a clearance region: an outer ring and its holes, each an
/// open ring (the first vertex is not repeated), counter-clockwise outer
/// ring, clockwise holes.
#[derive(Debug, Clone, PartialEq)]
pub struct ClearancePolygon {
    pub exterior: Vec<Point>,
    pub holes: Vec<Vec<Point>>,
}

impl ClearancePolygon {
    /// The rings of this part, the exterior first.
    pub fn rings(&self) -> impl Iterator<Item = &Vec<Point>> {
        std::iter::once(&self.exterior).chain(self.holes.iter())
    }
}

fn ring(points: &[Point]) -> LineString<Real> {
    let mut c: Vec<Coord<Real>> = points.iter().map(|p| Coord { x: p.x, y: p.y }).collect();
    c.push(c[0]);
    LineString::new(c)
}

fn signed_area(r: &[Point]) -> Real {
    let n = r.len();
    (0..n)
        .map(|i| r[i].x * r[(i + 1) % n].y - r[(i + 1) % n].x * r[i].y)
        .sum::<Real>()
        * 0.5
}

/// The open ring of `ls`, counter-clockwise if `ccw`, else clockwise.
fn open_points(ls: &LineString<Real>, ccw: bool) -> Vec<Point> {
    let mut v: Vec<Point> = Vec::with_capacity(ls.0.len());
    for c in &ls.0 {
        let p = Point::new(c.x, c.y);
        if v.last().is_none_or(|q: &Point| q.dist(p) > EPS_GEOM) {
            v.push(p);
        }
    }
    while v.len() > 1 && v[0].dist(*v.last().unwrap()) <= EPS_GEOM {
        v.pop();
    }
    if (signed_area(&v) > 0.0) != ccw {
        v.reverse();
    }
    v
}

/// The points of `region` at least `clearance` (m, > 0) from its outer
/// boundary and from every obstacle (see the module docs).
///
/// ```
/// use radloc_core::{Point, Region};
/// use radloc_core::offset::clearance_polygons;
///
/// let square = [Point::new(0.0, 0.0), Point::new(10.0, 0.0),
///               Point::new(10.0, 10.0), Point::new(0.0, 10.0)];
/// let r = Region::new(&square, &[]).unwrap();
/// let parts = clearance_polygons(&r, 0.5);
/// assert_eq!(parts.len(), 1);
/// // A 9 m × 9 m square.
/// assert!(parts[0].exterior.iter().all(|p| (0.5 - 1e-9..=9.5 + 1e-9).contains(&p.x)));
/// ```
pub fn clearance_polygons(region: &Region, clearance: Real) -> Vec<ClearancePolygon> {
    let poly = Polygon::new(
        ring(region.boundary()),
        region.obstacles().iter().map(|o| ring(o)).collect(),
    );
    let out = poly.buffer(-clearance);
    out.0
        .iter()
        .map(|p| ClearancePolygon {
            exterior: open_points(p.exterior(), true),
            holes: p
                .interiors()
                .iter()
                .map(|h| open_points(h, false))
                .collect(),
        })
        .filter(|p| p.exterior.len() >= 3)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::geometry::square_ring as square;

    #[test]
    fn shrinks_the_boundary_and_grows_the_obstacles() {
        let r = Region::new(&square(0.0, 0.0, 10.0), &[square(4.0, 4.0, 2.0)]).unwrap();
        let parts = clearance_polygons(&r, 0.5);
        assert_eq!(parts.len(), 1);
        let p = &parts[0];
        assert_eq!(p.holes.len(), 1);
        // 9 × 9 outer square; hole 2 × 2 grown by 0.5: 4 + 4·2·0.5 + π·0.25.
        assert!((signed_area(&p.exterior) - 81.0).abs() < 1e-6);
        let hole = 4.0 + 4.0 + std::f64::consts::PI * 0.25;
        let a = signed_area(&p.holes[0]);
        assert!((-a - hole).abs() < 0.01, "{a}");
        // Every vertex is at the clearance from the nearest ring.
        for q in p.rings().flatten() {
            let d = r.dist_to_boundary(*q).min(r.dist_to_obstacle(0, *q));
            assert!((d - 0.5).abs() < 1e-6, "{q:?} {d}");
        }
    }

    #[test]
    fn a_narrow_passage_splits_the_region() {
        // Two 4 m rooms joined by a 0.8 m wide corridor: at a clearance of
        // 0.5 m the corridor closes, at 0.3 m it stays open.
        let b = [
            Point::new(0.0, 0.0),
            Point::new(4.0, 0.0),
            Point::new(4.0, 1.6),
            Point::new(6.0, 1.6),
            Point::new(6.0, 0.0),
            Point::new(10.0, 0.0),
            Point::new(10.0, 4.0),
            Point::new(6.0, 4.0),
            Point::new(6.0, 2.4),
            Point::new(4.0, 2.4),
            Point::new(4.0, 4.0),
            Point::new(0.0, 4.0),
        ];
        let r = Region::new(&b, &[]).unwrap();
        assert_eq!(clearance_polygons(&r, 0.5).len(), 2);
        assert_eq!(clearance_polygons(&r, 0.3).len(), 1);
        assert!(clearance_polygons(&r, 2.5).is_empty());
    }
}
