//! Start pose of an active survey (algorithm.md §5.3, Decision): "the survey
//! can start in any vertex of the polygon".
//!
//! The robot starts [`START_INSET`] (0.5 m) inside boundary vertex K along
//! the interior angle bisector. At a convex vertex the sum of the unit
//! vectors towards the two neighbouring vertices points into the region; at
//! a reflex vertex (interior angle above π) it points out of it, and the
//! opposite direction is taken; at a straight vertex the inward edge normal.
//! The heading points at the region's centroid when the straight segment
//! from the start to the centroid lies in the free region
//! ([`Region::segment_is_free`]), else along the bisector.
//!
//! The start must be a free point. Where the 0.5 m point is not (an
//! obstacle next to the vertex, or a sliver thinner than 0.5 m), the
//! nearest free point along the bisector is taken, searched in 1 cm steps
//! inwards first (0.49, 0.48, ... m), then outwards (0.51, ... 3 m); failing
//! that, the centre of the free cell nearest the vertex.

use radloc_core::geometry::{CellGrid, Region};
use radloc_core::math::{Point, Pose, Real};
use radloc_core::rng::RadRng;
use rand::RngExt;

/// Distance of the start from its vertex along the bisector (m).
pub const START_INSET: Real = 0.5;

fn unit(p: Point) -> Option<Point> {
    let n = (p.x * p.x + p.y * p.y).sqrt();
    (n > 1e-12).then(|| p * (1.0 / n))
}

/// Unit interior angle bisector at boundary vertex `k` (pointing into the
/// region, for convex and reflex vertices alike).
pub fn interior_bisector(region: &Region, k: usize) -> Point {
    let b = region.boundary();
    let n = b.len();
    let v = b[k];
    let prev = b[(k + n - 1) % n];
    let next = b[(k + 1) % n];
    let a = unit(prev - v).expect("distinct vertices");
    let c = unit(next - v).expect("distinct vertices");
    // The ring is counter-clockwise: the interior is to the left of each edge.
    let e_in = v - prev;
    let e_out = next - v;
    let cross = e_in.x * e_out.y - e_in.y * e_out.x;
    match unit(a + c) {
        Some(d) if cross > 1e-12 => d,
        Some(d) if cross < -1e-12 => d * -1.0,
        // Straight vertex: the inward normal of the outgoing edge.
        _ => Point::new(-c.y, c.x),
    }
}

/// The start pose at boundary vertex `vertex` (see the module docs).
///
/// Panics when `vertex` is not a boundary vertex index.
///
/// ```
/// use radloc_core::scenario::Scenario;
/// use radloc_planner::start::start_pose;
///
/// let s = Scenario::reference_site();
/// let p = start_pose(&s.region, 0);
/// assert!(s.region.is_free(p.position()));
/// ```
pub fn start_pose(region: &Region, vertex: usize) -> Pose {
    let v = region.boundary()[vertex];
    let d = interior_bisector(region, vertex);
    let along = |t: Real| v + d * t;
    let inset = (0..50)
        .map(|i| START_INSET - 0.01 * i as Real)
        .chain((1..=250).map(|i| START_INSET + 0.01 * i as Real))
        .find(|&t| region.is_free(along(t)));
    let p = match inset {
        Some(t) => along(t),
        None => {
            let cells = CellGrid::new(region, 1.0);
            cells
                .nearest_free(v)
                .map(|c| cells.centres()[c])
                .expect("the region has free cells")
        }
    };
    let c = region.centroid();
    let heading = if c.dist(p) > 1e-9 && region.segment_is_free(p, c) {
        (c.y - p.y).atan2(c.x - p.x)
    } else {
        d.y.atan2(d.x)
    };
    Pose::new(p.x, p.y, heading)
}

/// A boundary vertex drawn uniformly from `rng` (the study's start
/// stream, algorithm.md §8).
pub fn random_vertex(region: &Region, rng: &mut RadRng) -> usize {
    rng.random_range(0..region.boundary().len())
}

/// The start pose at a random boundary vertex, with the vertex drawn.
pub fn random_start(region: &Region, rng: &mut RadRng) -> (usize, Pose) {
    let k = random_vertex(region, rng);
    (k, start_pose(region, k))
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_core::rng::{Stream, stream_rng};
    use radloc_core::scenario::Scenario;

    fn heading_points_inward(region: &Region, p: Pose) -> bool {
        let dir = Point::new(p.heading.cos(), p.heading.sin());
        (1..=5).all(|i| region.is_free(p.position() + dir * (0.1 * i as Real)))
    }

    fn check_all_vertices(region: &Region) {
        for k in 0..region.boundary().len() {
            let p = start_pose(region, k);
            let v = region.boundary()[k];
            assert!(region.is_free(p.position()), "vertex {k}: {p:?}");
            assert!(
                (p.position().dist(v) - START_INSET).abs() < 1e-9,
                "vertex {k}: {p:?}"
            );
            assert!(heading_points_inward(region, p), "vertex {k}: {p:?}");
        }
    }

    #[test]
    fn reference_site_vertices() {
        let s = Scenario::reference_site();
        check_all_vertices(&s.region);
        // The starts look at the centroid, except from the east vertex
        // (23.3, 12.2), whose line of sight the bush (obstacle 1) blocks:
        // that one looks along its bisector.
        let c = s.region.centroid();
        for k in 0..s.region.boundary().len() {
            let p = start_pose(&s.region, k);
            let d = interior_bisector(&s.region, k);
            let want = if k == 2 {
                assert!(!s.region.segment_is_free(p.position(), c));
                d.y.atan2(d.x)
            } else {
                (c.y - p.y).atan2(c.x - p.x)
            };
            assert!((p.heading - want).abs() < 1e-12, "vertex {k}: {p:?}");
        }
    }

    #[test]
    fn l_shape_with_a_reflex_vertex() {
        let l = vec![
            Point::new(0.0, 0.0),
            Point::new(10.0, 0.0),
            Point::new(10.0, 4.0),
            Point::new(4.0, 4.0),
            Point::new(4.0, 10.0),
            Point::new(0.0, 10.0),
        ];
        let r = Region::new(&l, &[]).unwrap();
        check_all_vertices(&r);
        // The reflex vertex (4, 4): the bisector points to (−1, −1)/√2.
        let d = interior_bisector(&r, 3);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((d.x + h).abs() < 1e-12 && (d.y + h).abs() < 1e-12, "{d:?}");
        let p = start_pose(&r, 3);
        assert!((p.x - (4.0 - 0.5 * h)).abs() < 1e-12 && (p.y - (4.0 - 0.5 * h)).abs() < 1e-12);
    }

    #[test]
    fn u_shape_centroid_outside_falls_back_to_the_bisector() {
        // A U whose centroid (5, 4.53) lies in the notch, outside the region.
        let u = vec![
            Point::new(0.0, 0.0),
            Point::new(10.0, 0.0),
            Point::new(10.0, 10.0),
            Point::new(7.0, 10.0),
            Point::new(7.0, 2.0),
            Point::new(3.0, 2.0),
            Point::new(3.0, 10.0),
            Point::new(0.0, 10.0),
        ];
        let r = Region::new(&u, &[]).unwrap();
        assert!(!r.is_free(r.centroid()));
        check_all_vertices(&r);
        // Top-left vertex (0, 10): the centroid is not visible; bisector (1, −1)/√2.
        let p = start_pose(&r, 7);
        assert!(
            (p.heading + std::f64::consts::FRAC_PI_4).abs() < 1e-12,
            "{p:?}"
        );
    }

    #[test]
    fn obstacle_at_the_vertex_moves_the_start() {
        let sq = vec![
            Point::new(0.0, 0.0),
            Point::new(10.0, 0.0),
            Point::new(10.0, 10.0),
            Point::new(0.0, 10.0),
        ];
        // An obstacle covering the 0.5 m point of vertex 0 (0.354, 0.354).
        let ob = vec![
            Point::new(0.3, 0.3),
            Point::new(0.5, 0.3),
            Point::new(0.5, 0.5),
            Point::new(0.3, 0.5),
        ];
        let r = Region::new(&sq, &[ob]).unwrap();
        let p = start_pose(&r, 0);
        assert!(r.is_free(p.position()));
        assert!(p.position().dist(Point::new(0.0, 0.0)) < 0.5);
    }

    #[test]
    fn random_vertices_cover_the_boundary() {
        let s = Scenario::reference_site();
        let mut rng = stream_rng(1, 0, Stream::Start);
        let mut seen = [false; 5];
        for _ in 0..100 {
            let (k, p) = random_start(&s.region, &mut rng);
            seen[k] = true;
            assert_eq!(p, start_pose(&s.region, k));
        }
        assert!(seen.iter().all(|&b| b));
    }
}
