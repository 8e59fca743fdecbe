//! Obstacle repulsion g(u) (paper §"Control algorithm", algorithm.md §5.6):
//!
//! ```text
//! g(u) = max(0, R_R − d_R(p'))² + Σ_O max(0, R_O − d_O(p'))²
//! ```
//!
//! with d_R the distance (m) from the new position p' to the outer boundary
//! *ring* and d_O the distance to obstacle O's ring (rings, not the sets,
//! whose distance would be 0 for points inside them). **Decision**: a term
//! counts only inside its radius; the paper's bare square would reward
//! moving *towards* an obstacle farther away than its radius.
//! Units: m², with the radii in m.

use radloc_core::geometry::Region;
use radloc_core::math::{Point, Real};

/// g at `p` for boundary radius `boundary_radius` (R_R) and obstacle radius
/// `obstacle_radius` (R_O), both in metres.
///
/// ```
/// use radloc_core::geometry::Region;
/// use radloc_core::math::Point;
/// use radloc_planner::repulsion::repulsion;
///
/// let sq = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]].map(Point::from);
/// let r = Region::new(&sq, &[]).unwrap();
/// // 0.5 m from the west wall: (1.5 − 0.5)² = 1.
/// assert!((repulsion(&r, Point::new(0.5, 5.0), 1.5, 1.0) - 1.0).abs() < 1e-12);
/// assert_eq!(repulsion(&r, Point::new(5.0, 5.0), 1.5, 1.0), 0.0);
/// ```
pub fn repulsion(region: &Region, p: Point, boundary_radius: Real, obstacle_radius: Real) -> Real {
    let term = |radius: Real, d: Real| {
        let e = radius - d;
        if e > 0.0 { e * e } else { 0.0 }
    };
    let mut g = 0.0;
    if boundary_radius > 0.0 && near_box(region.boundary(), p, boundary_radius, true) {
        g += term(boundary_radius, region.dist_to_boundary(p));
    }
    if obstacle_radius > 0.0 {
        for (i, ring) in region.obstacles().iter().enumerate() {
            if near_box(ring, p, obstacle_radius, false) {
                g += term(obstacle_radius, region.dist_to_obstacle(i, p));
            }
        }
    }
    g
}

/// Cheap pre-test: can `p` be within `radius` of `ring`? For the outer
/// ring (`outer`), a point deep inside its bounding box may still be near
/// an edge, so only the obstacle test prunes.
pub(crate) fn near_box(ring: &[Point], p: Point, radius: Real, outer: bool) -> bool {
    if outer {
        return true;
    }
    let (mut lo, mut hi) = (ring[0], ring[0]);
    for q in ring {
        lo = Point::new(lo.x.min(q.x), lo.y.min(q.y));
        hi = Point::new(hi.x.max(q.x), hi.y.max(q.y));
    }
    p.x >= lo.x - radius && p.x <= hi.x + radius && p.y >= lo.y - radius && p.y <= hi.y + radius
}

#[cfg(test)]
mod tests {
    use super::*;

    use radloc_core::geometry::square_ring as square;

    #[test]
    fn zero_outside_the_radii() {
        let r = Region::new(&square(0.0, 0.0, 10.0), &[square(4.0, 4.0, 2.0)]).unwrap();
        // 2 m from every wall and 1.5 m from the obstacle.
        assert_eq!(repulsion(&r, Point::new(2.0, 2.5), 1.5, 1.0), 0.0);
        // Exactly on a radius: still zero.
        assert_eq!(repulsion(&r, Point::new(1.5, 2.0), 1.5, 1.0), 0.0);
        assert_eq!(repulsion(&r, Point::new(3.0, 5.0), 1.5, 1.0), 0.0);
        // Zero radii turn the terms off.
        assert_eq!(repulsion(&r, Point::new(0.1, 0.1), 0.0, 0.0), 0.0);
    }

    #[test]
    fn hand_values_inside() {
        let r = Region::new(&square(0.0, 0.0, 10.0), &[square(4.0, 4.0, 2.0)]).unwrap();
        // (1.0, 5.0): 1 m from the west wall, 3 m from the obstacle:
        // (1.5 − 1)² = 0.25.
        assert!((repulsion(&r, Point::new(1.0, 5.0), 1.5, 1.0) - 0.25).abs() < 1e-12);
        // (3.6, 5.0): 3.6 m from the wall, 0.4 m from the obstacle: 0.6² = 0.36.
        assert!((repulsion(&r, Point::new(3.6, 5.0), 1.5, 1.0) - 0.36).abs() < 1e-12);
        // (0.5, 0.5) in a corner: 0.5 m from the ring: (1.5 − 0.5)² = 1.
        assert!((repulsion(&r, Point::new(0.5, 0.5), 1.5, 1.0) - 1.0).abs() < 1e-12);
        // Both terms at once, in a 1.2 m gap between the wall and an obstacle.
        let r2 = Region::new(&square(0.0, 0.0, 10.0), &[square(1.2, 4.0, 2.0)]).unwrap();
        // (0.6, 5.0): 0.6 m to the wall, 0.6 m to the obstacle: 0.81 + 0.16.
        assert!((repulsion(&r2, Point::new(0.6, 5.0), 1.5, 1.0) - 0.97).abs() < 1e-12);
    }
}
