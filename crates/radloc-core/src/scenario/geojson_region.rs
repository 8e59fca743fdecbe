//! A region from GeoJSON (RFC 7946): a Polygon, or a MultiPolygon of one
//! polygon, whose interior rings are the obstacles. Coordinates are WGS 84
//! longitude/latitude and are projected to a local east-north frame (m)
//! about the polygon's first vertex, unless the file marks itself metric
//! with a top-level member `"radloc:metric": true` (or a feature property
//! `"metric": true`), in which case they are taken as x, y metres.

use crate::limits::MAX_EXTENT_M;
use crate::math::Point;
use crate::num::Compact;
use geojson::{GeoJson, Geometry, GeometryValue};

/// WGS 84 semi-major axis (m) and first eccentricity squared.
const WGS84_A: f64 = 6_378_137.0;
const WGS84_E2: f64 = 6.694_379_990_14e-3;

type Rings = (Vec<Point>, Vec<Vec<Point>>);

fn polygon_of(g: &Geometry) -> Result<Vec<Vec<Vec<f64>>>, String> {
    match &g.value {
        GeometryValue::Polygon { coordinates } => Ok(coordinates
            .iter()
            .map(|r| r.iter().map(|p| p.as_slice().to_vec()).collect())
            .collect()),
        GeometryValue::MultiPolygon { coordinates } if coordinates.len() == 1 => Ok(coordinates[0]
            .iter()
            .map(|r| r.iter().map(|p| p.as_slice().to_vec()).collect())
            .collect()),
        GeometryValue::MultiPolygon { coordinates } => Err(format!(
            "a MultiPolygon region must hold exactly one polygon, found {}",
            coordinates.len()
        )),
        _ => Err("the region must be a Polygon or a one-polygon MultiPolygon".into()),
    }
}

fn ring_name(r: usize) -> String {
    if r == 0 {
        "the exterior ring's".into()
    } else {
        format!("interior ring {r}'s")
    }
}

/// Parses GeoJSON text into (boundary, obstacles) in metres.
pub fn parse(text: &str) -> Result<Rings, String> {
    let gj: GeoJson = text.parse().map_err(|e| format!("not GeoJSON: {e}"))?;
    let mut metric = false;
    let rings = match &gj {
        GeoJson::Geometry(g) => polygon_of(g)?,
        GeoJson::Feature(f) => {
            if let Some(p) = &f.properties {
                metric |= p.get("metric").and_then(|v| v.as_bool()).unwrap_or(false);
            }
            if let Some(m) = &f.foreign_members {
                metric |= m
                    .get("radloc:metric")
                    .and_then(|v| v.as_bool())
                    .unwrap_or(false);
            }
            polygon_of(f.geometry.as_ref().ok_or("the feature has no geometry")?)?
        }
        GeoJson::FeatureCollection(fc) => {
            if let Some(m) = &fc.foreign_members {
                metric |= m
                    .get("radloc:metric")
                    .and_then(|v| v.as_bool())
                    .unwrap_or(false);
            }
            let polys: Vec<_> = fc
                .features
                .iter()
                .filter_map(|f| f.geometry.as_ref().map(|g| (f, g)))
                .filter(|(_, g)| {
                    matches!(
                        g.value,
                        GeometryValue::Polygon { .. } | GeometryValue::MultiPolygon { .. }
                    )
                })
                .collect();
            if polys.len() != 1 {
                return Err(format!(
                    "the feature collection must hold exactly one polygon feature, found {}",
                    polys.len()
                ));
            }
            let (f, g) = polys[0];
            if let Some(p) = &f.properties {
                metric |= p.get("metric").and_then(|v| v.as_bool()).unwrap_or(false);
            }
            polygon_of(g)?
        }
    };
    if rings.is_empty() || rings[0].is_empty() {
        return Err("the polygon has no exterior ring".into());
    }
    for r in &rings {
        for p in r {
            if p.len() < 2 || !p[0].is_finite() || !p[1].is_finite() {
                return Err("a position needs two finite numbers".into());
            }
        }
    }
    // Local tangent-plane projection about the first vertex (or identity).
    let frame = if metric {
        None
    } else {
        for (r, ring) in rings.iter().enumerate() {
            for (k, p) in ring.iter().enumerate() {
                let (lon, lat) = (p[0], p[1]);
                if !(-90.0..=90.0).contains(&lat) || !(-180.0..=180.0).contains(&lon) {
                    return Err(format!(
                        "{} vertex {k}: [{}, {}] is not a WGS 84 longitude/latitude (longitude within ±180°, latitude within ±90°); if the coordinates are metres, mark the file with \"radloc:metric\": true",
                        ring_name(r),
                        Compact(lon),
                        Compact(lat)
                    ));
                }
            }
        }
        let lon0 = rings[0][0][0];
        let lat0 = rings[0][0][1];
        let phi = lat0.to_radians();
        let s = phi.sin();
        let w = (1.0 - WGS84_E2 * s * s).sqrt();
        // Prime-vertical and meridional radii of curvature at lat0.
        let n = WGS84_A / w;
        let m = WGS84_A * (1.0 - WGS84_E2) / (w * w * w);
        let (kx, ky) = (n * phi.cos(), m);
        // The span in degrees and in metres, before anything is projected:
        // a region of tens of "degrees" is most likely metres read as degrees.
        let (mut lo, mut hi) = ((lon0, lat0), (lon0, lat0));
        for p in &rings[0] {
            lo = (lo.0.min(p[0]), lo.1.min(p[1]));
            hi = (hi.0.max(p[0]), hi.1.max(p[1]));
        }
        let (dlon, dlat) = (hi.0 - lo.0, hi.1 - lo.1);
        let (wx, wy) = (dlon.to_radians() * kx, dlat.to_radians() * ky);
        if wx > MAX_EXTENT_M || wy > MAX_EXTENT_M {
            return Err(format!(
                "the region spans {}° of longitude × {}° of latitude (about {} km × {} km), more than the {} km a region may span{}",
                Compact(dlon),
                Compact(dlat),
                (wx / 1000.0).round(),
                (wy / 1000.0).round(),
                MAX_EXTENT_M / 1000.0,
                if dlon.max(dlat) >= 5.0 {
                    "; if the coordinates are metres (a region tens of degrees wide usually is), mark the file with \"radloc:metric\": true"
                } else {
                    ""
                }
            ));
        }
        Some((lon0, lat0, kx, ky))
    };
    let project = |p: &[f64]| match frame {
        None => Point::new(p[0], p[1]),
        Some((lon0, lat0, kx, ky)) => Point::new(
            (p[0] - lon0).to_radians() * kx,
            (p[1] - lat0).to_radians() * ky,
        ),
    };
    let boundary = rings[0].iter().map(|p| project(p)).collect();
    let obstacles = rings[1..]
        .iter()
        .map(|r| r.iter().map(|p| project(p)).collect())
        .collect();
    Ok((boundary, obstacles))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metric_polygon_with_hole() {
        let t = r#"{"type":"Feature","radloc:metric":true,"properties":{},
            "geometry":{"type":"Polygon","coordinates":[
              [[0,0],[10,0],[10,10],[0,10],[0,0]],
              [[4,4],[6,4],[6,6],[4,6],[4,4]]]}}"#;
        let (b, o) = parse(t).unwrap();
        assert_eq!(b.len(), 5);
        assert_eq!(o.len(), 1);
        assert_eq!(b[1], Point::new(10.0, 0.0));
    }

    #[test]
    fn wgs84_is_projected_about_the_first_vertex() {
        // 0.001° of latitude at 49° N is about 111.2 m; of longitude 73.1 m.
        let t = r#"{"type":"Polygon","coordinates":[
              [[16.6,49.2],[16.601,49.2],[16.601,49.201],[16.6,49.201],[16.6,49.2]]]}"#;
        let (b, _) = parse(t).unwrap();
        assert_eq!(b[0], Point::new(0.0, 0.0));
        assert!((b[1].x - 72.9).abs() < 0.5, "{:?}", b[1]);
        assert!((b[3].y - 111.2).abs() < 0.5, "{:?}", b[3]);
    }

    fn polygon(ring: &str) -> String {
        format!(r#"{{"type":"Polygon","coordinates":[{ring}]}}"#)
    }

    #[test]
    fn metres_read_as_degrees_are_a_likely_mistake() {
        let e = parse(&polygon("[[0,0],[20,0],[20,20],[0,20],[0,0]]")).unwrap_err();
        assert!(e.contains("20° of longitude × 20° of latitude"), "{e}");
        assert!(
            e.contains("100 km") && e.contains("\"radloc:metric\": true"),
            "{e}"
        );
    }

    #[test]
    fn a_degree_or_the_world_is_too_wide() {
        let e = parse(&polygon("[[16,49],[17,49],[17,50],[16,50],[16,49]]")).unwrap_err();
        assert!(e.contains("about 73 km × 111 km"), "{e}");
        assert!(
            !e.contains("radloc:metric"),
            "one degree is no sign of metres: {e}"
        );
        let e = parse(&polygon(
            "[[-180,-80],[180,-80],[180,80],[-180,80],[-180,-80]]",
        ))
        .unwrap_err();
        assert!(e.contains("360° of longitude × 160° of latitude"), "{e}");
    }

    #[test]
    fn every_vertex_is_a_longitude_latitude() {
        let e = parse(&polygon(
            "[[16.6,49.2],[16.601,49.2],[16.601,95],[16.6,49.201],[16.6,49.2]]",
        ))
        .unwrap_err();
        assert!(e.contains("exterior ring's vertex 2: [16.601, 95]"), "{e}");
        let hole = "[[16.6,49.2],[16.601,49.2],[16.601,49.201],[16.6,49.201],[16.6,49.2]],\
                    [[16.6005,49.2005],[200,49.2006],[16.6006,49.2006],[16.6005,49.2005]]";
        let e = parse(&polygon(hole)).unwrap_err();
        assert!(
            e.contains("interior ring 1's vertex 1: [200, 49.2006]"),
            "{e}"
        );
    }

    #[test]
    fn rejects_other_geometries() {
        let t = r#"{"type":"Point","coordinates":[1,2]}"#;
        assert!(parse(t).is_err());
    }
}
