//! Error messages say what is wrong once, about what the user typed.

use super::*;

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn causes_are_printed_once() {
    for args in [
        vec!["scenario", "--scenario", "/nonexistent/site.toml"],
        vec!["localize", "--measurements", "/nonexistent/m.csv"],
        vec!["study", "--resume", "/nonexistent/study"],
    ] {
        let out = radloc(&args);
        fails_with(&out, &["No such file or directory"]);
        assert_eq!(
            stderr(&out).matches("No such file or directory").count(),
            1,
            "{}",
            stderr(&out)
        );
    }
    // A GeoJSON region that is missing.
    let scratch = tmp("msg-geojson");
    let d = scratch.path();
    let f = scenario_file(d, "[region]\ngeojson = \"nope.geojson\"\n");
    let out = radloc(&["scenario", "--scenario", &f]);
    fails_with(&out, &["nope.geojson", "cannot read"]);
    assert_eq!(stderr(&out).matches("(os error 2)").count(), 1);
}

#[test]
fn set_errors_blame_the_set() {
    // The built-in scenario is valid: an invalid value is the override's.
    let out = radloc(&["survey", "--set", "survey.cell_size=-1"]);
    fails_with(
        &out,
        &["radloc: error: --set survey.cell_size=-1: survey.cell_size must be positive"],
    );
    assert!(!stderr(&out).contains("built-in"), "{}", stderr(&out));
    // A constraint between two keys blames the one that was set.
    fails_with(
        &radloc(&["scenario", "--set", "filter.background_min=800"]),
        &["--set filter.background_min=800: filter.background_min (800) must be below"],
    );
    // Of several overrides, the one at fault.
    fails_with(
        &radloc(&[
            "scenario",
            "--set",
            "filter.particles=500",
            "--set",
            "detector.height=0",
            "--set",
            "planner.a=2",
        ]),
        &["--set detector.height=0: detector.height must be positive"],
    );
    // A type error names its own override.
    let out = radloc(&[
        "scenario",
        "--set",
        "filter.particles=500",
        "--set",
        "survey.speed=fast",
    ]);
    fails_with(&out, &["--set survey.speed=fast:"]);
    assert!(!stderr(&out).contains("particles"), "{}", stderr(&out));
    // A file's own mistake is still the file's, whatever is set.
    let scratch = tmp("msg-set");
    let d = scratch.path();
    let f = scenario_file(d, &format!("{SQUARE}[detector]\nheight = -1\n"));
    fails_with(
        &radloc(&[
            "scenario",
            "--scenario",
            &f,
            "--set",
            "filter.particles=500",
        ]),
        &[&format!("{f}: detector.height must be positive")],
    );
    // A region override blames the override.
    fails_with(
        &radloc(&[
            "scenario",
            "--set",
            "region.boundary=[[0,0],[10,10],[10,0],[0,10]]",
        ]),
        &["--set region.boundary=", "not simple"],
    );
}

#[test]
fn a_negative_seed_says_what_a_seed_is() {
    for cmd in ["survey", "localize", "study", "online", "sim-robot"] {
        let out = radloc(&[cmd, "--seed", "-1"]);
        fails_with(&out, &["--seed", "'-1'", "non-negative integer"]);
        assert!(!stderr(&out).contains("unexpected argument"), "{cmd}");
    }
    fails_with(
        &radloc(&["survey", "--seed", "1.5"]),
        &["'1.5'", "non-negative integer"],
    );
    // Other command-line mistakes are one line too, with clap's tip.
    fails_with(
        &radloc(&["survey", "--sed", "3"]),
        &["unexpected argument '--sed'", "'--seed'", "--help"],
    );
}

#[test]
fn connect_errors_name_connect() {
    let out = radloc(&["sim-robot", "--connect", "foo:bar"]);
    fails_with(&out, &["--connect foo:bar: not an address"]);
    assert!(!stderr(&out).contains("--listen"), "{}", stderr(&out));
    fails_with(
        &radloc(&["online", "--listen", "foo:bar"]),
        &["--listen foo:bar: not an address"],
    );
}

#[test]
fn huge_numbers_are_printed_compactly() {
    let out = radloc(&["scenario", "--set", "detector.height=-1e300"]);
    fails_with(&out, &["got -1e300"]);
    assert!(stderr(&out).len() < 200, "{}", stderr(&out));
    let scratch = tmp("msg-huge");
    let d = scratch.path();
    let f = scenario_file(
        d,
        &format!("{SQUARE}[[sources]]\nposition = [5, 5]\nintensity = 1e300\n"),
    );
    let out = radloc(&["scenario", "--scenario", &f]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("1e300 cps at 1 m"), "{text}");
    assert!(!text.contains("0000000000"), "{text}");
}
