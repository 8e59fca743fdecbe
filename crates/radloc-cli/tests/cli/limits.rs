//! Sizes beyond what the machine can hold are refused when the scenario is
//! checked, with one line naming the parameter and the limit (each of these
//! used to abort with out-of-memory or panic).

use super::*;

fn set_fails(kv: &str, needles: &[&str]) {
    let mut all = vec!["--set", kv];
    all.extend_from_slice(needles);
    fails_with(&radloc(&["survey", "--set", kv]), &all);
}

#[test]
fn cell_size_too_fine_for_the_grid() {
    for cs in ["1e-6", "0.001"] {
        set_fails(
            &format!("survey.cell_size={cs}"),
            &["survey.cell_size", "grid cells", "1 000 000 allowed"],
        );
    }
}

#[test]
fn boundary_far_too_large() {
    let scratch = tmp("limits-boundary");
    let d = scratch.path();
    for (size, needles) in [
        ("1e9", ["vertex 1 [1e9, 0]", "±1e8 m"]),
        ("1e300", ["vertex 1 [1e300, 0]", "±1e8 m"]),
        ("2e5", ["spans 200000 m × 200000 m", "100 km"]),
    ] {
        let f = scenario_file(
            d,
            &format!("[region]\nboundary = [[0,0],[{size},0],[{size},{size}],[0,{size}]]\n"),
        );
        let mut all = vec![f.as_str(), "region"];
        all.extend_from_slice(&needles);
        fails_with(&radloc(&["scenario", "--scenario", &f]), &all);
    }
}

#[test]
fn particles_beyond_the_memory_limit() {
    set_fails(
        "filter.particles=1000000000",
        &["filter.particles = 1e9", "720 GB", "2 GB"],
    );
}

#[test]
fn action_speed_and_check_step() {
    set_fails(
        "robot.actions=[[1e300, 0]]",
        &[
            "robot.actions[0]",
            "1e300 m/s",
            "2e301 points",
            "10 000 allowed",
        ],
    );
    set_fails(
        "planner.path_check_step=1e-9",
        &[
            "planner.path_check_step = 1e-9 m",
            "600 000 000 points",
            "10 000 allowed",
        ],
    );
}

#[test]
fn systematic_lines_and_samples() {
    set_fails(
        "survey.line_spacing=1e-6",
        &[
            "survey.line_spacing = 1e-6 m",
            "16 400 000 systematic lines",
            "100 000 allowed",
        ],
    );
    set_fails(
        "survey.speed=1e-9",
        &["survey.speed 1e-9 m/s", "samples", "1 000 000 allowed"],
    );
}

#[test]
fn sample_period_either_way() {
    set_fails(
        "detector.sample_period=1e-9",
        &[
            "detector.sample_period 1e-9 s",
            "samples",
            "1 000 000 allowed",
        ],
    );
    set_fails(
        "detector.sample_period=1e9",
        &[
            "detector.sample_period 1e9 s",
            "1.2e10 points",
            "10 000 allowed",
        ],
    );
}

#[test]
fn turn_rate_and_iteration_cap() {
    set_fails(
        "robot.turn_rate=1e-6",
        &[
            "robot.turn_rate = 1e-6 rad/s",
            "full turn",
            "10 000 allowed",
        ],
    );
    set_fails(
        "survey.max_iterations=1000000000000",
        &["survey.max_iterations", "4 000 000 iterations"],
    );
}

fn geojson_fails(name: &str, coords: &str, needles: &[&str]) {
    let scratch = tmp(&format!("limits-geojson-{name}"));
    let d = scratch.path();
    std::fs::write(
        d.join("r.geojson"),
        format!(r#"{{"type":"Polygon","coordinates":[{coords}]}}"#),
    )
    .unwrap();
    let f = scenario_file(d, "[region]\ngeojson = \"r.geojson\"\n");
    let mut all = vec!["r.geojson"];
    all.extend_from_slice(needles);
    fails_with(&radloc(&["scenario", "--scenario", &f]), &all);
}

#[test]
fn geojson_regions_in_metres_or_out_of_range() {
    // 20 m read as 20°: the likely mistake is named.
    geojson_fails(
        "metres",
        "[[0,0],[20,0],[20,20],[0,20],[0,0]]",
        &[
            "20° of longitude × 20° of latitude",
            "100 km",
            "\"radloc:metric\": true",
        ],
    );
    // A latitude out of range in a later vertex (not only the first).
    geojson_fails(
        "latitude",
        "[[16.6,49.2],[16.601,49.2],[16.601,95],[16.6,49.201],[16.6,49.2]]",
        &["vertex 2", "[16.601, 95]", "latitude within ±90°"],
    );
    geojson_fails(
        "degree",
        "[[16,49],[17,49],[17,50],[16,50],[16,49]]",
        &["about 73 km × 111 km", "100 km"],
    );
    geojson_fails(
        "world",
        "[[-180,-80],[180,-80],[180,80],[-180,80],[-180,-80]]",
        &["360° of longitude × 160° of latitude", "100 km"],
    );
}

#[test]
fn retry_beyond_a_day() {
    fails_with(
        &radloc(&["sim-robot", "--connect", "1", "--retry", "1e300"]),
        &["--retry 1e300", "86400"],
    );
    fails_with(
        &radloc(&["sim-robot", "--connect", "1", "--retry", "-1"]),
        &["--retry -1", "non-negative"],
    );
}
