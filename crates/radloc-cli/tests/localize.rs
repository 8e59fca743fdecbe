//! `radloc localize` on measurements it cannot all use: rows outside the
//! region and impossible rates in a CSV, the lines a live session refused
//! in its record, a record made with another seed or scenario. Nothing is
//! skipped silently: a warning per kind on stderr, the counts in
//! summary.json and in the printed summary.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};

const RADLOC: &str = env!("CARGO_BIN_EXE_radloc");
const SET: [&str; 2] = ["--set", "filter.particles=500"];

fn radloc(args: &[&str], cwd: &Path) -> Output {
    Command::new(RADLOC)
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("runs")
}

fn ok(out: &Output) -> (String, String) {
    let err = String::from_utf8(out.stderr.clone()).unwrap();
    assert!(out.status.success(), "{err}");
    (String::from_utf8(out.stdout.clone()).unwrap(), err)
}

/// A scratch directory, removed when the test ends (passed or not).
fn tmp(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("radloc-localize-{name}-"))
        .tempdir()
        .unwrap()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// 40 rows across the reference site at y = 5 m, with rows 3 and 25
/// outside the boundary, row 7 inside the first obstacle, rows 11 and 20
/// at rates no detector of the site reports (row k is on line k + 2).
fn bad_csv() -> String {
    let mut s = String::from("t,x,y,cps\n");
    for k in 0..40 {
        let (mut x, mut y, mut cps) = (2.0 + 0.4 * k as f64, 5.0, "600".to_string());
        match k {
            3 | 25 => x = -5.0,
            7 => (x, y) = (7.4, 7.1),
            11 => cps = "1e300".into(),
            20 => cps = "50000".into(),
            _ => {}
        }
        s += &format!("{k},{x},{y},{cps}\n");
    }
    s
}

#[test]
fn csv_rows_outside_the_region_or_with_impossible_rates_are_warned_and_counted() {
    let scratch = tmp("csv");
    let d = scratch.path();
    std::fs::write(d.join("m.csv"), bad_csv()).unwrap();
    let out = radloc(
        &[
            &[
                "localize",
                "--measurements",
                "m.csv",
                "--out",
                "o",
                "--no-figures",
            ],
            &SET[..],
        ]
        .concat(),
        d,
    );
    let (stdout, stderr) = ok(&out);
    // One warning per kind, naming the first line; nothing else on stderr
    // (no progress bar: stderr is not a terminal).
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 2, "{stderr}");
    assert!(
        lines[0].contains("m.csv: 3 of 40 measurements are outside the scenario's free region")
            && lines[0].contains("the first at line 5: (-5, 5)"),
        "{stderr}"
    );
    assert!(
        lines[1].contains("m.csv: 2 of 40 measurements have a count rate the detector cannot report (above 38706 cps)")
            && lines[1].contains("the first at line 13: cps = 1e300"),
        "{stderr}"
    );
    let s = json(&d.join("o/summary.json"));
    let i = &s["input"];
    assert_eq!(i["format"], "csv");
    assert_eq!(
        (
            &i["rows"],
            &i["used"],
            &i["skipped_outside_region"],
            &i["skipped_impossible_rate"]
        ),
        (&40.into(), &35.into(), &3.into(), &2.into())
    );
    assert_eq!(s["iterations"], 35);
    // The printed text says what happened.
    assert!(
        stdout.contains(
            "input      40 measurements (csv): 35 used, 3 outside the free region, 2 with an impossible rate"
        ),
        "{stdout}"
    );
    assert!(!stdout.contains("all measurements used"), "{stdout}");
    // A CSV that is all usable says so, and warns about nothing.
    let good: String = bad_csv()
        .lines()
        .enumerate()
        .filter(|(k, _)| ![5, 9, 13, 22, 27].contains(&(k + 1)))
        .map(|(_, l)| format!("{l}\n"))
        .collect();
    std::fs::write(d.join("good.csv"), good).unwrap();
    let (stdout, stderr) = ok(&radloc(
        &[&["localize", "--measurements", "good.csv"], &SET[..]].concat(),
        d,
    ));
    assert_eq!(stderr, "");
    assert!(
        stdout.contains("35 iterations, all measurements used"),
        "{stdout}"
    );
    assert!(
        stdout.contains("input      35 measurements (csv): 35 used\n"),
        "{stdout}"
    );
}

#[test]
fn a_csv_with_no_usable_row_is_a_one_line_error() {
    let scratch = tmp("none");
    let d = scratch.path();
    std::fs::write(d.join("m.csv"), "t,x,y,cps\n0,-5,5,600\n1,5,5,1e300\n").unwrap();
    let out = radloc(&["localize", "--measurements", "m.csv"], d);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("m.csv: none of its 2 measurements can be used (1 outside the free region, 1 with an impossible rate"),
        "{err}"
    );
}

/// A record of `radloc online` fed `lines` on stdin.
fn record(dir: &Path, name: &str, seed: &str, lines: &[String]) -> serde_json::Value {
    let mut child = Command::new(RADLOC)
        .args(["online", "--record", name, "--seed", seed])
        .args(SET)
        .current_dir(dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    for l in lines {
        writeln!(stdin, "{l}").unwrap();
    }
    drop(stdin);
    let (stdout, _) = ok(&child.wait_with_output().unwrap());
    serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
}

#[test]
fn a_record_gives_what_its_session_used_and_counts_what_it_refused() {
    let scratch = tmp("record");
    let d = scratch.path();
    let z = |t: f64, x: f64, y: f64, cps: &str| {
        format!(r#"{{"t": {t}, "x": {x}, "y": {y}, "heading": 0.0, "cps": {cps}}}"#)
    };
    let mut lines: Vec<String> = (0..10)
        .map(|k| z(k as f64, 2.0 + 1.5 * k as f64, 5.0, "600"))
        .collect();
    let extra = [
        z(10.0, -5.0, 5.0, "600"),  // outside
        z(10.0, 9.0, 5.0, "1e300"), // impossible
        z(10.0, 9.0, 5.0, "-1"),    // impossible
        z(1e6, 9.0, 5.0, "600"),    // a jump of 11 days
        lines[9].clone(),           // a retransmission
        "not json".to_string(),     // not a measurement
        z(10.0, 16.0, 6.0, "620"),  // used
    ];
    lines.extend(extra.iter().cloned());
    let session = record(d, "r.jsonl", "1", &lines);
    let want = serde_json::json!({
        "format": "record", "rows": 16, "used": 11, "repeated": 1,
        "skipped_outside_region": 1, "skipped_impossible_rate": 2,
        "skipped_bad_time": 1, "skipped_other": 0,
        "recorded_seed": 1, "recorded_scenario": "reference-site", "scenario_matches": true,
    });
    // The session's own account, and localize's of its record, agree.
    let mut online = session["input"].clone();
    online["format"] = "record".into();
    for k in ["recorded_seed", "recorded_scenario", "scenario_matches"] {
        online[k] = want[k].clone();
    }
    assert_eq!(online, want);
    let out = radloc(
        &[
            &[
                "localize",
                "--measurements",
                "r.jsonl",
                "--out",
                "o",
                "--no-figures",
            ],
            &SET[..],
        ]
        .concat(),
        d,
    );
    let (stdout, stderr) = ok(&out);
    let s = json(&d.join("o/summary.json"));
    assert_eq!(s["input"], want);
    assert_eq!(s["iterations"], 11);
    assert_eq!(s["estimated_sources"], session["estimated_sources"]);
    assert!(
        stdout.contains(
            "input      16 measurements (record): 11 used, 1 repeated, 1 outside the free region, \
             2 with an impossible rate, 1 refused for their time"
        ),
        "{stdout}"
    );
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 3, "{stderr}");
    assert!(
        lines[0].contains("1 of 16 measurements are outside") && lines[0].contains("line "),
        "{stderr}"
    );
    assert!(
        lines[1].contains("2 of 16 measurements have a count rate")
            && lines[1].contains("below 0 or above 38706 cps"),
        "{stderr}"
    );
    assert!(
        lines[2].contains("1 of 16 measurements were refused by the session for their time")
            && lines[2].contains("time jumps ahead"),
        "{stderr}"
    );
    // Another seed, or another scenario: a warning each, and the summary
    // says so.
    let (_, stderr) = ok(&radloc(
        &[
            &["localize", "--measurements", "r.jsonl", "--seed", "2"],
            &SET[..],
        ]
        .concat(),
        d,
    ));
    assert!(
        stderr.contains("r.jsonl: recorded with --seed 1, localized with --seed 2: the estimate will differ from the session's (pass --seed 1 to reproduce it)"),
        "{stderr}"
    );
    assert!(!stderr.contains("recorded with scenario"), "{stderr}");
    let out = radloc(
        &[
            "localize",
            "--measurements",
            "r.jsonl",
            "--set",
            "filter.particles=600",
            "--json",
        ],
        d,
    );
    let (stdout, stderr) = ok(&out);
    assert!(
        stderr.contains("r.jsonl: recorded with scenario \"reference-site\" (digest ")
            && stderr.contains("whose region or parameters differ"),
        "{stderr}"
    );
    assert!(!stderr.contains("--seed"), "{stderr}");
    let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(s["input"]["scenario_matches"], false);
}
