//! Options that contradict each other, or the directory they point at, are
//! errors instead of being silently ignored.

use super::*;

/// Fewer particles than the default: what is tested does not depend on N.
const FEW: [&str; 2] = ["--set", "filter.particles=200"];

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn with_few(args: &[&str]) -> Vec<String> {
    args.iter()
        .chain(FEW.iter())
        .map(|s| s.to_string())
        .collect()
}

fn run(args: &[String]) -> Output {
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    radloc(&a)
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn start_needs_the_active_planner() {
    for planner in ["systematic", "systematic-reversed"] {
        fails_with(
            &radloc(&["survey", "--planner", planner, "--start", "1"]),
            &["--start 1", "only the active survey", planner],
        );
    }
}

#[test]
fn figure_options_need_out() {
    for cmd in [
        vec!["survey", "--animate"],
        vec!["survey", "--snapshots", "5,final"],
        vec!["survey", "--snapshot-layer", "detection"],
        vec!["localize", "--measurements", "m.csv", "--animate"],
        vec![
            "localize",
            "--measurements",
            "m.csv",
            "--snapshot-layer",
            "rate",
        ],
        vec![
            "localize",
            "--measurements",
            "m.csv",
            "--snapshots",
            "final",
        ],
    ] {
        let flag = cmd[cmd.len() - 1].starts_with("--");
        let name = if flag {
            cmd[cmd.len() - 1]
        } else {
            cmd[cmd.len() - 2]
        };
        fails_with(&radloc(&cmd), &[name, "only with --out DIR"]);
    }
    let scratch = tmp("contra-figs");
    let d = scratch.path();
    let o = d.join("out").display().to_string();
    fails_with(
        &radloc(&["survey", "--out", &o, "--animate-every", "3"]),
        &["--animate-every", "needs --animate"],
    );
    fails_with(
        &radloc(&["survey", "--out", &o, "--no-figures", "--animate"]),
        &["--animate", "--no-figures"],
    );
    fails_with(
        &radloc(&[
            "survey",
            "--out",
            &o,
            "--no-figures",
            "--snapshot-layer",
            "rate",
        ]),
        &["--snapshot-layer", "--no-figures"],
    );
    for cmd in ["survey", "localize"] {
        fails_with(
            &radloc(&[cmd, "--out", &o, "--snapshot-layer", "foo"]),
            &[
                "'foo'",
                "--snapshot-layer",
                "[possible values: rate, detection]",
            ],
        );
    }
    fails_with(&radloc(&["survey", "--force"]), &["--out <DIR>"]);
    // Nothing was written for the refused commands.
    assert!(!d.join("out").join("summary.json").exists());
}

#[test]
fn threads_beyond_reason() {
    fails_with(
        &radloc(&["study", "--runs", "1", "--threads", "100000"]),
        &["--threads 100000", "at most", "4 per core"],
    );
    fails_with(
        &radloc(&["study", "--runs", "1", "--threads", "0"]),
        &["--threads must be at least 1"],
    );
    fails_with(
        &radloc(&["study", "--runs", "1000000000000"]),
        &["--runs 1000000000000", "100 000"],
    );
}

fn lines(p: &Path) -> usize {
    std::fs::read_to_string(p).unwrap().lines().count()
}

#[test]
fn resume_keeps_the_studys_own_settings() {
    let scratch = tmp("contra-resume");
    let d = scratch.path();
    let s = d.join("study").display().to_string();
    let base = [
        "study",
        "--runs",
        "2",
        "--planners",
        "active",
        "--threads",
        "2",
        "--out",
        &s,
    ];
    ok(&run(&with_few(&base)));
    for (flag, value) in [
        ("--runs", "3"),
        ("--seed", "2"),
        ("--planners", "active,systematic"),
        ("--systematic-runs", "4"),
        ("--no-source-runs", "3"),
        ("--shard", "1/2"),
    ] {
        fails_with(
            &radloc(&["study", "--resume", &s, flag, value]),
            &[&format!("{flag} {value}"), &s],
        );
    }
    fails_with(
        &radloc(&["study", "--resume", &s, "--fresh-noise"]),
        &["--fresh-noise", &s],
    );
    fails_with(
        &radloc(&["study", "--resume", &s, "--set", "filter.particles=300"]),
        &["--scenario/--set", "not the scenario"],
    );
    // Repeating the kept settings is fine.
    ok(&radloc(&[
        "study",
        "--resume",
        &s,
        "--runs",
        "2",
        "--seed",
        "1",
        "--planners",
        "active",
        "--set",
        FEW[1],
    ]));
}

#[test]
fn a_resumed_shard_runs_only_its_own_jobs() {
    let scratch = tmp("contra-shard");
    let d = scratch.path();
    let s = d.join("shard-1").display().to_string();
    let base = [
        "study",
        "--runs",
        "3",
        "--planners",
        "active",
        "--shard",
        "1/2",
        "--threads",
        "2",
        "--out",
        &s,
    ];
    ok(&run(&with_few(&base)));
    let runs = Path::new(&s).join("runs.jsonl");
    let mine = lines(&runs);
    assert_eq!(mine, 2, "3 active + 1 no-source runs, every other one");
    // Resumed without --shard: the shard kept in the directory.
    ok(&radloc(&["study", "--resume", &s]));
    assert_eq!(lines(&runs), mine, "no job of the other shard ran here");
    ok(&radloc(&["study", "--resume", &s, "--shard", "1/2"]));
    fails_with(
        &radloc(&["study", "--resume", &s, "--shard", "2/2"]),
        &["--shard 2/2", "holds shard 1/2"],
    );
    assert_eq!(lines(&runs), mine);
    // A fresh shard 2 cannot be started in shard 1's directory either.
    let again = [
        "study",
        "--runs",
        "3",
        "--planners",
        "active",
        "--shard",
        "2/2",
        "--out",
        &s,
    ];
    fails_with(
        &run(&with_few(&again)),
        &["holds shard 1/2", "not shard 2/2"],
    );
}

#[test]
fn an_edited_scenario_is_not_resumed_and_any_directory_may_resume() {
    let scratch = tmp("contra-edited");
    let d = scratch.path();
    let f = scenario_file(
        d,
        &format!("{SQUARE}[[sources]]\nposition = [5, 5]\nintensity = 5000\n"),
    );
    let s = d.join("study").display().to_string();
    // Started from the scenario's directory with a relative path.
    let out = Command::new(env!("CARGO_BIN_EXE_radloc"))
        .args([
            "study",
            "--scenario",
            "site.toml",
            "--runs",
            "2",
            "--planners",
            "active",
        ])
        .args(["--threads", "2", "--out", "study"])
        .args(FEW)
        .current_dir(d)
        .output()
        .unwrap();
    ok(&out);
    // Resumed from elsewhere: the scenario's path was kept absolute.
    let out = Command::new(env!("CARGO_BIN_EXE_radloc"))
        .args(["study", "--resume", &s])
        .current_dir(std::env::temp_dir())
        .output()
        .unwrap();
    ok(&out);
    // A comment changes nothing the study depends on.
    let text = std::fs::read_to_string(&f).unwrap();
    std::fs::write(&f, format!("# a note\n{text}")).unwrap();
    ok(&radloc(&["study", "--resume", &s]));
    // An edited source does.
    std::fs::write(&f, text.replace("5000", "6000")).unwrap();
    fails_with(
        &radloc(&["study", "--resume", &s]),
        &[&f, "has changed since the study", "digest"],
    );
    // Moved: found again with --scenario, when it is the same.
    std::fs::write(&f, &text).unwrap();
    let moved = d.join("moved.toml");
    std::fs::rename(&f, &moved).unwrap();
    fails_with(
        &radloc(&["study", "--resume", &s]),
        &["give it with --scenario FILE", "cannot read"],
    );
    ok(&radloc(&[
        "study",
        "--resume",
        &s,
        "--scenario",
        &moved.display().to_string(),
    ]));
}

#[test]
fn out_directories_hold_one_run() {
    let scratch = tmp("contra-out");
    let d = scratch.path();
    let o = d.join("run");
    let os = o.display().to_string();
    std::fs::create_dir_all(&o).unwrap();
    std::fs::write(o.join("notes.txt"), "mine").unwrap();
    ok(&run(&with_few(&[
        "survey",
        "--out",
        &os,
        "--animate",
        "--animate-every",
        "50",
        "--snapshots",
        "10,final",
    ])));
    assert!(o.join("survey.gif").exists() && o.join("snapshot-010.png").exists());
    // The same command again: the earlier run's files that this one does
    // not write are gone, the user's file stays.
    ok(&run(&with_few(&[
        "survey",
        "--out",
        &os,
        "--snapshots",
        "20",
        "--seed",
        "2",
    ])));
    let now = names(&o);
    assert!(!now.contains(&"survey.gif".into()), "{now:?}");
    assert!(!now.contains(&"snapshot-010.png".into()), "{now:?}");
    assert!(now.contains(&"snapshot-020.png".into()), "{now:?}");
    assert!(now.contains(&"notes.txt".into()), "{now:?}");
    // Another command is refused ...
    let csv = o.join("measurements.csv").display().to_string();
    fails_with(
        &run(&with_few(&[
            "localize",
            "--measurements",
            &csv,
            "--out",
            &os,
        ])),
        &[&os, "holds the output of `radloc survey`", "--force"],
    );
    fails_with(
        &run(&with_few(&["study", "--runs", "1", "--out", &os])),
        &["holds the output of `radloc survey`", "--force"],
    );
    // ... unless --force; the measurements it reads stay.
    ok(&run(&with_few(&[
        "localize",
        "--measurements",
        &csv,
        "--out",
        &os,
        "--force",
        "--no-figures",
    ])));
    assert_eq!(
        names(&o),
        [
            ".radloc-outputs.json",
            "measurements.csv",
            "notes.txt",
            "summary.json"
        ]
    );
    // A study's directory is never written over by a single run.
    let s = d.join("study").display().to_string();
    ok(&run(&with_few(&[
        "study",
        "--runs",
        "1",
        "--planners",
        "active",
        "--out",
        &s,
    ])));
    fails_with(
        &run(&with_few(&["survey", "--out", &s, "--force"])),
        &["holds a study (spec.json)"],
    );
}

#[cfg(unix)]
#[test]
fn a_failed_write_leaves_no_truncated_figure() {
    // A file size limit of 51 200 bytes: summary.json and measurements.csv
    // fit, the map's PNG does not. SIGXFSZ ignored, so the write fails
    // with EFBIG as it would on a full disk.
    let scratch = tmp("contra-efbig");
    let d = scratch.path();
    let o = d.join("run").display().to_string();
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "trap '' XFSZ; ulimit -f 100; exec \"$0\" survey --out '{o}' --set filter.particles=200"
        ))
        .arg(env!("CARGO_BIN_EXE_radloc"))
        .output()
        .unwrap();
    fails_with(&out, &["map.png", "File too large"]);
    let now = names(&d.join("run"));
    assert!(now.contains(&"summary.json".into()), "{now:?}");
    assert!(
        !now.iter()
            .any(|n| n.ends_with(".png") || n.ends_with(".tmp")),
        "a part of a PNG was left: {now:?}"
    );
}
