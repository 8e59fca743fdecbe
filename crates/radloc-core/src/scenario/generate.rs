//! Random sites for tests and campaigns (`radloc scenario generate --seed
//! N`): a random simple boundary, 0-15 obstacles and 0-6 sources, valid by
//! construction and the same for the same seed.
//!
//! * The boundary is a star-shaped polygon: 5-12 vertices at jittered,
//!   increasing angles about the origin (neighbours 0.3-1.7 times the even
//!   spacing apart, so under 123°), at random radii between 0.6 R and R, R
//!   between 6 and 16 m; simple because its vertices are in angular order
//!   about a point of its kernel.
//! * Each obstacle is a convex polygon (3-6 vertices on a circle of radius
//!   0.3-1.2 m at jittered, increasing angles), whose circle keeps [`CLEARANCE`] from the
//!   boundary and from every other obstacle's circle; so obstacles are
//!   strictly inside, disjoint, and leave a gap a robot fits through.
//! * An obstacle is kept only if the free cells (at the site's cell size)
//!   stay connected: one set in the planner's 8-connected cell graph, two
//!   neighbouring cells linked when the straight segment between their
//!   centres is free. No cell is cut off.
//! * Sources are uniform in the free region, at least 0.3 m from any
//!   obstacle, of intensity log-uniform in 1 000-50 000 cps at 1 m.
//!
//! Coordinates are rounded to the centimetre and the site is checked with
//! the same [`Region`] and [`CellGrid`] that validation uses, so the TOML
//! text is exactly the site that was checked. Every draw comes from one
//! generator seeded by the seed; tries are bounded (a boundary is drawn at
//! most [`MAX_TRIES`] times, then a plain rectangle is taken).
//!
//! ```
//! use radloc_core::scenario::generate::{generate, generate_toml};
//!
//! let text = generate_toml(42);
//! assert_eq!(text, generate_toml(42));
//! let s = generate(42, &[]).unwrap();
//! assert!(s.sources.len() <= 6 && s.region.obstacles().len() <= 15);
//! ```

use super::{Scenario, ScenarioError};
use crate::geometry::{CellGrid, Region};
use crate::math::{Point, Real};
use crate::rng::{RadRng, Stream, stream_rng};
use rand::RngExt;
use std::f64::consts::TAU;
use std::fmt::Write as _;

/// Smallest gap (m) between an obstacle's circle and the boundary or
/// another obstacle's circle.
pub const CLEARANCE: Real = 1.0;

/// Most attempts at a boundary with a free cell.
pub const MAX_TRIES: usize = 100;

/// Most obstacles and sources of a generated site.
pub const MAX_OBSTACLES: usize = 15;
pub const MAX_SOURCES: usize = 6;

/// A generated site: its geometry, sources and cell size.
#[derive(Debug, Clone)]
pub struct GeneratedSite {
    pub seed: u64,
    pub boundary: Vec<Point>,
    pub obstacles: Vec<Vec<Point>>,
    /// (position, intensity in cps at 1 m).
    pub sources: Vec<(Point, Real)>,
    pub cell_size: Real,
    /// Seed of the site's background field.
    pub field_seed: u64,
}

fn round_cm(v: Real) -> Real {
    (v * 100.0).round() / 100.0
}

fn rounded(p: Point) -> Point {
    Point::new(round_cm(p.x), round_cm(p.y))
}

/// `n` increasing angles, each `jitter` (a fraction of the even spacing
/// 2π/n, below 0.5) off the evenly spaced ones after a random rotation: the
/// gaps between neighbours lie within (1 ± 2·jitter)·2π/n. Drawn directly,
/// no rejection.
fn spread_angles(rng: &mut RadRng, n: usize, jitter: Real) -> Vec<Real> {
    let step = TAU / n as Real;
    let offset = rng.random::<Real>() * TAU;
    (0..n)
        .map(|i| offset + (i as Real + rng.random_range(-jitter..=jitter)) * step)
        .collect()
}

fn star_polygon(rng: &mut RadRng, n: usize, r_min: Real, r_max: Real) -> Vec<Point> {
    // Gaps of 0.3-1.7 × 2π/n: under 123° at n = 5, so the origin is
    // inside and the vertices are in angular order about it.
    spread_angles(rng, n, 0.35)
        .iter()
        .map(|&t| {
            let r = r_min + (r_max - r_min) * rng.random::<Real>();
            Point::new(r * t.cos(), r * t.sin())
        })
        .collect()
}

/// Whether the free cells of `region` at `size` are one connected set of
/// the 8-connected cell graph whose edges are free straight segments
/// between the cell centres.
fn cells_connected(region: &Region, size: Real) -> bool {
    let g = CellGrid::new(region, size);
    if g.is_empty() {
        return false;
    }
    let mut seen = vec![false; g.len()];
    let mut stack = vec![0];
    seen[0] = true;
    let mut reached = 1;
    while let Some(k) = stack.pop() {
        for n in g.neighbours(k, true) {
            if !seen[n] && region.segment_is_free(g.centres()[k], g.centres()[n]) {
                seen[n] = true;
                reached += 1;
                stack.push(n);
            }
        }
    }
    reached == g.len()
}

fn boundary_of(rng: &mut RadRng, cell_size: Real) -> Option<(Vec<Point>, Region)> {
    for _ in 0..MAX_TRIES {
        let n = rng.random_range(5..=12);
        let r_max = rng.random_range(6.0..16.0);
        let raw = star_polygon(rng, n, 0.6 * r_max, r_max);
        // Shift the bounding box's corner to (0, 0).
        let min_x = raw.iter().map(|p| p.x).fold(Real::INFINITY, Real::min);
        let min_y = raw.iter().map(|p| p.y).fold(Real::INFINITY, Real::min);
        let b: Vec<Point> = raw
            .iter()
            .map(|&p| rounded(p - Point::new(min_x, min_y)))
            .collect();
        if let Ok(region) = Region::new(&b, &[])
            && cells_connected(&region, cell_size)
        {
            return Some((b, region));
        }
    }
    None
}

fn obstacle_ring(rng: &mut RadRng, c: Point, radius: Real) -> Vec<Point> {
    let m = rng.random_range(3..=6);
    // Gaps of 0.5-1.5 × 2π/m: at most 180° (m = 3), never a sliver.
    spread_angles(rng, m, 0.25)
        .iter()
        .map(|&t| rounded(c + Point::new(radius * t.cos(), radius * t.sin())))
        .collect()
}

/// Generates the site of `seed` (module docs).
pub fn generate_site(seed: u64) -> GeneratedSite {
    let mut rng = stream_rng(seed, 0, Stream::Other);
    let cell_size = [2.5, 3.0, 3.5, 4.0][rng.random_range(0..4)];
    let (boundary, mut region) = boundary_of(&mut rng, cell_size).unwrap_or_else(|| {
        let b = vec![
            Point::new(0.0, 0.0),
            Point::new(12.0, 0.0),
            Point::new(12.0, 9.0),
            Point::new(0.0, 9.0),
        ];
        let r = Region::new(&b, &[]).expect("a rectangle is a valid region");
        (b, r)
    });
    let (min, max) = region.bbox();
    let mut obstacles: Vec<Vec<Point>> = Vec::new();
    let mut circles: Vec<(Point, Real)> = Vec::new();
    let wanted = rng.random_range(0..=MAX_OBSTACLES);
    let mut tries = 0;
    while obstacles.len() < wanted && tries < 40 * MAX_OBSTACLES {
        tries += 1;
        let radius = rng.random_range(0.3..1.2);
        let c = Point::new(
            rng.random_range(min.x..max.x),
            rng.random_range(min.y..max.y),
        );
        // The circle's rounded vertices may move 1 cm: 0.01 of margin.
        if !region.in_boundary(c) || region.dist_to_boundary(c) < radius + CLEARANCE + 0.01 {
            continue;
        }
        if circles
            .iter()
            .any(|&(o, r)| o.dist(c) < r + radius + CLEARANCE + 0.02)
        {
            continue;
        }
        let ring = obstacle_ring(&mut rng, c, radius);
        let mut with = obstacles.clone();
        with.push(ring);
        let Ok(r) = Region::new(&boundary, &with) else {
            continue;
        };
        if !cells_connected(&r, cell_size) {
            continue;
        }
        obstacles = with;
        circles.push((c, radius));
        region = r;
    }
    let mut sources = Vec::new();
    let wanted = rng.random_range(0..=MAX_SOURCES);
    let mut tries = 0;
    while sources.len() < wanted && tries < 1000 {
        tries += 1;
        let p = rounded(Point::new(
            rng.random_range(min.x..max.x),
            rng.random_range(min.y..max.y),
        ));
        let clear = (0..obstacles.len()).all(|i| region.dist_to_obstacle(i, p) >= 0.3);
        if region.is_free(p) && clear {
            let intensity = (1e3 * 50.0_f64.powf(rng.random::<Real>())).round();
            sources.push((p, intensity));
        }
    }
    GeneratedSite {
        seed,
        boundary,
        obstacles,
        sources,
        cell_size,
        field_seed: rng.random_range(1..1_000_000),
    }
}

fn ring_text(ring: &[Point]) -> String {
    let pts: Vec<String> = ring
        .iter()
        .map(|p| format!("[{:?}, {:?}]", p.x, p.y))
        .collect();
    format!("[{}]", pts.join(", "))
}

impl GeneratedSite {
    /// The site as a scenario file (the paper's defaults for every other
    /// parameter).
    pub fn to_toml(&self) -> String {
        let mut t = String::new();
        let _ = writeln!(
            t,
            "# A random site: `radloc scenario generate --seed {}`.",
            self.seed
        );
        let _ = writeln!(t, "# Local metric frame: x east, y north, metres.\n");
        let _ = writeln!(t, "name = \"generated-{}\"", self.seed);
        let _ = writeln!(
            t,
            "description = \"random site of seed {}: {}-vertex boundary, {} obstacles, {} sources\"\n",
            self.seed,
            self.boundary.len(),
            self.obstacles.len(),
            self.sources.len()
        );
        let _ = writeln!(t, "[region]");
        let _ = writeln!(t, "boundary = {}", ring_text(&self.boundary));
        if self.obstacles.is_empty() {
            let _ = writeln!(t, "obstacles = []");
        } else {
            let _ = writeln!(t, "obstacles = [");
            for o in &self.obstacles {
                let _ = writeln!(t, "  {},", ring_text(o));
            }
            let _ = writeln!(t, "]");
        }
        for (i, (p, intensity)) in self.sources.iter().enumerate() {
            let _ = writeln!(t, "\n[[sources]]");
            let _ = writeln!(t, "label = \"S{}\"", i + 1);
            let _ = writeln!(t, "position = [{:?}, {:?}]", p.x, p.y);
            let _ = writeln!(t, "intensity = {intensity:?}");
        }
        let _ = writeln!(t, "\n[background]\nfield_seed = {}", self.field_seed);
        let _ = writeln!(t, "\n[survey]\ncell_size = {:?}", self.cell_size);
        t
    }
}

/// The scenario text of the site of `seed`.
pub fn generate_toml(seed: u64) -> String {
    generate_site(seed).to_toml()
}

/// The validated scenario of the site of `seed`, with `KEY=VALUE`
/// overrides (e.g. `filter.particles=300`). Without overrides it is always
/// `Ok` (the site is valid by construction); an override can make it
/// invalid.
pub fn generate(seed: u64, overrides: &[String]) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml_str(
        &generate_toml(seed),
        &format!("<generated seed {seed}>"),
        None,
        overrides,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_seed_dependent() {
        assert_eq!(generate_toml(7), generate_toml(7));
        assert_ne!(generate_toml(7), generate_toml(8));
    }

    #[test]
    fn angle_gaps_within_their_bounds() {
        let mut rng = stream_rng(2, 0, Stream::Other);
        for n in 3..=12 {
            for _ in 0..200 {
                let a = spread_angles(&mut rng, n, 0.35);
                let step = TAU / n as Real;
                for i in 0..n {
                    let next = if i + 1 < n { a[i + 1] } else { a[0] + TAU };
                    let gap = next - a[i];
                    assert!(gap >= 0.3 * step - 1e-12 && gap <= 1.7 * step + 1e-12);
                }
            }
        }
    }

    #[test]
    fn star_polygons_are_simple() {
        let mut rng = stream_rng(1, 0, Stream::Other);
        for _ in 0..500 {
            let n = rng.random_range(5..=12);
            let b = star_polygon(&mut rng, n, 6.0, 10.0);
            assert!(Region::new(&b, &[]).is_ok(), "{b:?}");
        }
    }

    #[test]
    fn a_cut_off_cell_is_detected() {
        // A wall across a 12 x 12 m square, open 0.2 m at either end (free,
        // but too narrow for a segment between cell centres), cuts the
        // cells right of it off.
        let b = crate::geometry::square_ring(0.0, 0.0, 12.0);
        let open = Region::new(&b, &[]).unwrap();
        assert!(cells_connected(&open, 3.0));
        let wall = vec![
            Point::new(5.5, 0.2),
            Point::new(6.5, 0.2),
            Point::new(6.5, 11.8),
            Point::new(5.5, 11.8),
        ];
        let cut = Region::new(&b, &[wall]).unwrap();
        assert!(!cells_connected(&cut, 3.0));
    }

    #[test]
    fn within_the_stated_ranges() {
        for seed in 0..200 {
            let g = generate_site(seed);
            assert!((5..=12).contains(&g.boundary.len()), "seed {seed}");
            assert!(g.obstacles.len() <= MAX_OBSTACLES);
            assert!(g.sources.len() <= MAX_SOURCES);
            for (_, i) in &g.sources {
                assert!((1000.0..=50_000.0).contains(i), "seed {seed}: {i}");
            }
            for o in &g.obstacles {
                assert!((3..=6).contains(&o.len()));
            }
        }
    }
}
