use super::*;

#[test]
fn reference_site_matches_the_paper() {
    let s = Scenario::reference_site();
    assert_eq!(s.cells().len(), 29, "the paper's 29 free cells at δ = 3 m");
    assert!((s.region.area() - 277.0).abs() < 1.0, "{}", s.region.area());
    let areas = s.region.obstacle_areas();
    let want = [1.2, 2.45, 1.0];
    for (a, w) in areas.iter().zip(want) {
        assert!((a - w).abs() < 0.01, "{a} vs {w}");
    }
    assert_eq!(s.sources.len(), 3);
    assert_eq!(s.sources[0].label, "S1");
    assert_eq!(s.filter.particles, 10_000);
    assert_eq!(s.filter.kappa, 225.0);
    assert_eq!(s.robot.actions.len(), 5);
}

fn minimal(extra: &str) -> String {
    format!("[region]\nboundary = [[0,0],[10,0],[10,10],[0,10]]\n{extra}")
}

fn err_of(text: &str) -> String {
    Scenario::from_toml_str(text, "site.toml", None, &[])
        .unwrap_err()
        .to_string()
}

#[test]
fn defaults_are_the_papers() {
    let s = Scenario::from_toml_str(&minimal(""), "m.toml", None, &[]).unwrap();
    assert_eq!(s.filter.max_sources, 10);
    assert_eq!(s.filter.resample_threshold, 2000.0);
    assert_eq!(s.filter.xi, 2.55);
    assert_eq!(s.planner.switch_threshold, 0.35);
    assert_eq!(s.survey.min_samples_per_cell, 3);
    assert_eq!(s.detector.dead_time, 2e-5);
    assert!(s.sources.is_empty());
}

#[test]
fn malformed_toml_names_file_and_line() {
    let e = err_of("[region]\nboundary = [[0,0],[10,0],[10,10]\n");
    assert!(e.starts_with("site.toml:"), "{e}");
    let e = err_of(&minimal("[filter]\nparticles = = 3\n"));
    assert!(e.starts_with("site.toml:4:"), "{e}");
}

#[test]
fn unknown_key_is_named() {
    let e = err_of(&minimal("[filter]\nparticle = 100\n"));
    assert!(e.contains("particle"), "{e}");
    assert!(e.starts_with("site.toml:4"), "{e}");
}

#[test]
fn self_intersecting_boundary() {
    let e = err_of("[region]\nboundary = [[0,0],[10,10],[10,0],[0,10]]\n");
    assert!(e.contains("site.toml") && e.contains("not simple"), "{e}");
}

#[test]
fn obstacle_outside_boundary() {
    let e = err_of(&minimal("").replace(
        "[10,0],[10,10],[0,10]]\n",
        "[10,0],[10,10],[0,10]]\nobstacles = [[[9,9],[12,9],[12,12],[9,12]]]\n",
    ));
    assert!(e.contains("obstacle 0 is not strictly inside"), "{e}");
}

#[test]
fn negative_rate_is_rejected() {
    let e = err_of(&minimal("[background]\nrate = -5.0\n"));
    assert!(e.contains("background.rate") && e.contains("-5"), "{e}");
    let e = err_of(&minimal(
        "[[sources]]\nposition = [5, 5]\nintensity = -1.0\n",
    ));
    assert!(e.contains("sources[0]") && e.contains("intensity"), "{e}");
}

#[test]
fn source_outside_boundary() {
    let e = err_of(&minimal(
        "[[sources]]\nposition = [15, 5]\nintensity = 100.0\n",
    ));
    assert!(e.contains("outside the boundary"), "{e}");
}

#[test]
fn overrides_apply_and_are_checked() {
    let s = Scenario::load(
        None,
        &["filter.particles=2000".into(), "planner.a=0.5".into()],
    )
    .unwrap();
    assert_eq!(s.filter.particles, 2000);
    assert_eq!(s.planner.a, 0.5);
    let s = Scenario::load(None, &["detector.counts=poisson".into()]).unwrap();
    assert_eq!(s.detector.counts, CountModel::Poisson);
    let e = Scenario::load(None, &["filter.nope=1".into()])
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("--set") && e.contains("nope"), "{e}");
    let e = Scenario::load(None, &["filter.particles".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("KEY=VALUE"), "{e}");
    let e = Scenario::load(None, &["filter.kappa=-1".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("filter.kappa"), "{e}");
    // An infinite distance is refused as not finite (it is not negative).
    for set in ["planner.sweep_detour=inf", "filter.resample_threshold=inf"] {
        let e = Scenario::load(None, &[set.into()]).unwrap_err().to_string();
        assert!(
            e.contains("must be finite and non-negative, got inf"),
            "{e}"
        );
    }
}

#[test]
fn start_specs() {
    let s = Scenario::load(None, &["robot.start=\"vertex:2\"".into()]).unwrap();
    assert_eq!(s.robot.start, StartSpec::Vertex(2));
    let s = Scenario::load(None, &["robot.start=[5.0, 5.0]".into()]).unwrap();
    assert_eq!(s.robot.start, StartSpec::Position(Point::new(5.0, 5.0)));
    assert!(Scenario::load(None, &["robot.start=\"vertex:9\"".into()]).is_err());
}

#[test]
fn geojson_region_from_file() {
    let dir = std::env::temp_dir().join(format!("radloc-geojson-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("site.geojson"),
        r#"{"type":"Feature","radloc:metric":true,"properties":{},"geometry":{"type":"Polygon",
        "coordinates":[[[0,0],[12,0],[12,12],[0,12],[0,0]],[[5,5],[7,5],[7,7],[5,7],[5,5]]]}}"#,
    )
    .unwrap();
    std::fs::write(dir.join("s.toml"), "region = \"site.geojson\"\n").unwrap();
    let s = Scenario::load(Some(&dir.join("s.toml")), &[]).unwrap();
    assert!((s.region.area() - 144.0).abs() < 1e-9);
    assert_eq!(s.region.obstacles().len(), 1);
    std::fs::write(dir.join("t.toml"), "[region]\ngeojson = \"site.geojson\"\n").unwrap();
    let t = Scenario::load(Some(&dir.join("t.toml")), &[]).unwrap();
    assert_eq!(t.cells().len(), s.cells().len());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn fnv1a_reference_values() {
    // The published test vectors of FNV-1a, 64 bits.
    assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
    assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
    assert_eq!(fnv1a64(b"foobar"), 0x85944171f73967e8);
}

#[test]
fn digest_follows_the_content_not_the_text() {
    let a = Scenario::from_toml_str(&minimal(""), "a.toml", None, &[]).unwrap();
    let commented = format!("# a comment\n{}\n\n", minimal(""));
    let b = Scenario::from_toml_str(&commented, "elsewhere/b.toml", None, &[]).unwrap();
    assert_eq!(a.digest(), b.digest(), "comments and the path do not count");
    let c = Scenario::from_toml_str(
        &minimal("[filter]\nparticles = 10000\n"),
        "c.toml",
        None,
        &[],
    )
    .unwrap();
    assert_eq!(
        a.digest(),
        c.digest(),
        "a default written out is the default"
    );
    let d = Scenario::from_toml_str(
        &minimal("[filter]\nparticles = 9999\n"),
        "d.toml",
        None,
        &[],
    )
    .unwrap();
    assert_ne!(a.digest(), d.digest());
    let moved = "[region]\nboundary = [[0,0],[10,0],[10,10.5],[0,10]]\n";
    let e = Scenario::from_toml_str(moved, "e.toml", None, &[]).unwrap();
    assert_ne!(a.digest(), e.digest(), "a vertex moved");
}
