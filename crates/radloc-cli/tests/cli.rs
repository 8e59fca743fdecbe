//! The command line as users see it: help, the built-in scenario, clear
//! one-line errors (never a panic) for bad input, and the same estimate
//! from `survey` and from `localize` on what `survey` recorded.

use std::path::Path;
use std::process::{Command, Output};

#[path = "cli/contradictions.rs"]
mod contradictions;
#[path = "cli/limits.rs"]
mod limits;
#[path = "cli/messages.rs"]
mod messages;

fn radloc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_radloc"))
        .args(args)
        .output()
        .expect("runs")
}

/// A scratch directory, removed when the test ends (passed or not).
fn tmp(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("radloc-cli-{name}-"))
        .tempdir()
        .unwrap()
}

/// The command failed with a one-line error containing every `needle`.
fn fails_with(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "expected a failure, stderr: {err}");
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(!err.contains("panicked"), "a panic: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} not in {err}");
    }
}

fn scenario_file(dir: &Path, text: &str) -> String {
    let p = dir.join("site.toml");
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

const SQUARE: &str = "[region]\nboundary = [[0,0],[12,0],[12,12],[0,12]]\n";

#[test]
fn help_and_version() {
    for sub in ["survey", "localize", "study", "scenario"] {
        let out = radloc(&[sub, "--help"]);
        assert!(out.status.success(), "{sub} --help");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("--scenario"), "{sub}: {text}");
    }
    let out = radloc(&["--version"]);
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("radloc "));
}

#[test]
fn builtin_scenario_described() {
    let out = radloc(&["scenario", "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["free_cells"], 29);
    assert_eq!(v["vertices"].as_array().unwrap().len(), 5);
    assert_eq!(v["sources"].as_array().unwrap().len(), 3);
    assert!((v["area_m2"].as_f64().unwrap() - 277.0).abs() < 1.0);
    assert_eq!(v["obstacle_areas_m2"].as_array().unwrap().len(), 3);
    assert!(v["free_area_m2"].as_f64().unwrap() < v["area_m2"].as_f64().unwrap());
}

#[test]
fn malformed_toml() {
    let scratch = tmp("malformed");
    let d = scratch.path();
    let f = scenario_file(d, "[region]\nboundary = [[0,0],[12,0],\n");
    fails_with(
        &radloc(&["scenario", "--scenario", &f]),
        &[&f, ":2:", "unclosed array"],
    );
}

#[test]
fn unknown_key() {
    let scratch = tmp("unknown");
    let d = scratch.path();
    let f = scenario_file(d, &format!("{SQUARE}[filter]\nparticle = 10\n"));
    fails_with(
        &radloc(&["scenario", "--scenario", &f]),
        &[&f, ":4:", "particle"],
    );
    fails_with(
        &radloc(&["scenario", "--set", "planner.nope=1"]),
        &["--set", "nope"],
    );
}

#[test]
fn planner_rules_out_of_range() {
    let cases: [(&str, &[&str]); 6] = [
        (
            "planner.curiosity_tie=1.5",
            &["planner.curiosity_tie", "below 1", "1.5"],
        ),
        (
            "planner.curiosity_tie=-0.1",
            &["planner.curiosity_tie", "non-negative"],
        ),
        (
            "planner.target=nearest",
            &["planner.target", "most-curious-any", "nearest"],
        ),
        (
            "planner.sweep_track=5",
            &["planner.sweep_track", "0 to 4", "5"],
        ),
        ("planner.sweep_track=-1", &["planner.sweep_track", "-1"]),
        (
            "planner.sweep_inset=-0.5",
            &["planner.sweep_inset", "non-negative"],
        ),
    ];
    for (set, needles) in cases {
        fails_with(&radloc(&["survey", "--set", set]), needles);
    }
}

#[test]
fn self_intersecting_boundary() {
    let scratch = tmp("bowtie");
    let d = scratch.path();
    let f = scenario_file(d, "[region]\nboundary = [[0,0],[10,10],[10,0],[0,10]]\n");
    fails_with(
        &radloc(&["scenario", "--scenario", &f]),
        &[&f, "boundary", "not simple"],
    );
}

#[test]
fn obstacle_outside_boundary() {
    let scratch = tmp("outside");
    let d = scratch.path();
    let f = scenario_file(
        d,
        &format!("{SQUARE}obstacles = [[[11,11],[14,11],[14,14],[11,14]]]\n"),
    );
    fails_with(&radloc(&["survey", "--scenario", &f]), &[&f, "obstacle 0"]);
}

#[test]
fn negative_rate() {
    let scratch = tmp("negative");
    let d = scratch.path();
    let f = scenario_file(d, &format!("{SQUARE}[background]\nrate = -500.0\n"));
    fails_with(
        &radloc(&["scenario", "--scenario", &f]),
        &[&f, "background.rate"],
    );
    let f = scenario_file(
        d,
        &format!("{SQUARE}[[sources]]\nposition = [5, 5]\nintensity = -10.0\n"),
    );
    fails_with(&radloc(&["scenario", "--scenario", &f]), &[&f, "intensity"]);
}

fn csv_error(name: &str, text: &str, needles: &[&str]) {
    let scratch = tmp(name);
    let d = scratch.path();
    let p = d.join("m.csv");
    std::fs::write(&p, text).unwrap();
    let f = p.display().to_string();
    let mut all = vec![f.as_str()];
    all.extend_from_slice(needles);
    fails_with(&radloc(&["localize", "--measurements", &f]), &all);
}

#[test]
fn csv_missing_column() {
    csv_error("csv-col", "t,x,cps\n0,1,500\n", &["missing column `y`"]);
}

#[test]
fn csv_non_numeric_nan_negative() {
    csv_error(
        "csv-num",
        "t,x,y,cps\n0,1,2,500\n1,1,2,lots\n",
        &[":3:", "not a number"],
    );
    csv_error("csv-nan", "t,x,y,cps\n0,1,2,NaN\n", &[":2:", "not finite"]);
    csv_error(
        "csv-neg",
        "t,x,y,cps\n0,1,2,500\n1,1,2,-7\n",
        &[":3:", "negative"],
    );
}

#[test]
fn csv_out_of_time_order() {
    csv_error(
        "csv-order",
        "t,x,y,cps\n0,1,2,500\n5,1,2,500\n4,1,2,500\n",
        &[":4:", "time order"],
    );
}

#[test]
fn missing_files_are_named() {
    fails_with(
        &radloc(&["scenario", "--scenario", "/nonexistent/site.toml"]),
        &["/nonexistent/site.toml"],
    );
    fails_with(
        &radloc(&["localize", "--measurements", "/nonexistent/m.csv"]),
        &["/nonexistent/m.csv"],
    );
}

#[test]
fn localize_reproduces_the_survey_estimate() {
    let scratch = tmp("replay");
    let d = scratch.path();
    let out_dir = d.join("survey");
    let o = out_dir.display().to_string();
    let set = ["--set", "filter.particles=2000"];
    for planner in ["systematic", "active"] {
        let out = radloc(&[
            "survey",
            "--planner",
            planner,
            "--seed",
            "5",
            "--out",
            &o,
            "--no-figures",
            set[0],
            set[1],
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let survey: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
                .unwrap();
        let csv = out_dir.join("measurements.csv").display().to_string();
        let out = radloc(&[
            "localize",
            "--measurements",
            &csv,
            "--seed",
            "5",
            "--json",
            set[0],
            set[1],
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let loc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(
            survey["estimated_sources"], loc["estimated_sources"],
            "{planner}"
        );
        assert_eq!(
            survey["expected_source_count"], loc["expected_source_count"],
            "{planner}"
        );
        assert_eq!(survey["iterations"], loc["iterations"]);
        assert!(!survey["estimated_sources"].as_array().unwrap().is_empty());
    }
}

#[test]
fn closed_stdout_is_not_a_panic() {
    use std::process::Stdio;
    // A pipe whose reading end is closed before the command starts, as in
    // `radloc scenario | true`: every write to stdout fails with EPIPE.
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_radloc"))
        .args(["scenario"])
        .stdout(Stdio::from(writer))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.status.success(), "{:?}: {err}", out.status);
}

#[test]
fn scenario_generate_prints_a_valid_site() {
    let out = radloc(&["scenario", "generate", "--seed", "11"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("name = \"generated-11\""), "{text}");
    // The same seed gives the same site; the file it writes is the text.
    assert_eq!(
        radloc(&["scenario", "generate", "--seed", "11"]).stdout,
        text.as_bytes()
    );
    let scratch = tmp("generate");
    let d = scratch.path();
    let f = d.join("g.toml");
    let fs = f.display().to_string();
    let out = radloc(&["scenario", "generate", "--seed", "11", "--out", &fs]);
    assert!(out.status.success() && out.stdout.is_empty());
    assert_eq!(std::fs::read_to_string(&f).unwrap(), text);
    // ... and `radloc scenario` finds it valid.
    let out = radloc(&["scenario", "--scenario", &fs, "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["valid"], true);
    assert!(v["free_cells"].as_u64().unwrap() > 0);
    // Another seed, another site.
    assert_ne!(
        radloc(&["scenario", "generate", "--seed", "12"]).stdout,
        text.as_bytes()
    );
    fails_with(
        &radloc(&["scenario", "generate"]),
        &["required", "--seed <SEED>"],
    );
    fails_with(
        &radloc(&[
            "scenario",
            "generate",
            "--seed",
            "1",
            "--out",
            "/nonexistent/g.toml",
        ]),
        &["cannot write", "/nonexistent/g.toml"],
    );
}
