//! A region from GeoJSON (RFC 7946): a Polygon, or a MultiPolygon of one
//! polygon, whose interior rings are the obstacles. Coordinates are WGS 84
//! longitude/latitude and are projected to a local east-north frame (m)
//! about the polygon's first vertex, unless the file marks itself metric
//! with a top-level member `"radloc:metric": true` (or a feature property
//! `"metric": true`), in which case they are taken as x, y metres.

use crate::math::Point;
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
        let lon0 = rings[0][0][0];
        let lat0 = rings[0][0][1];
        if !(-90.0..=90.0).contains(&lat0) || !(-180.0..=180.0).contains(&lon0) {
            return Err(format!(
                "coordinates [{lon0}, {lat0}] are not WGS 84 longitude/latitude (mark a metric file with \"radloc:metric\": true)"
            ));
        }
        let phi = lat0.to_radians();
        let s = phi.sin();
        let w = (1.0 - WGS84_E2 * s * s).sqrt();
        // Prime-vertical and meridional radii of curvature at lat0.
        let n = WGS84_A / w;
        let m = WGS84_A * (1.0 - WGS84_E2) / (w * w * w);
        Some((lon0, lat0, n * phi.cos(), m))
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

    #[test]
    fn rejects_other_geometries() {
        let t = r#"{"type":"Point","coordinates":[1,2]}"#;
        assert!(parse(t).is_err());
    }
}
