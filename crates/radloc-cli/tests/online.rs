//! `radloc online` and `radloc sim-robot` as processes: the whole loop over
//! a real socket on loopback, a server killed midway and resumed, and the
//! stdin/stdout mode.

use radloc_online::robot::{SimRobot, TcpLink};
use radloc_sim::survey::{ActiveOptions, RunSeed};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

const RADLOC: &str = env!("CARGO_BIN_EXE_radloc");
/// Fewer particles than the default: the properties do not depend on N.
const SET: [&str; 2] = ["--set", "filter.particles=2000"];

struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let d =
            std::env::temp_dir().join(format!("radloc-cli-online-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Self(d)
    }
    fn join(&self, p: &str) -> PathBuf {
        self.0.join(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A `radloc online --listen 127.0.0.1:0` child, killed when dropped.
struct OnlineServer {
    child: Child,
    addr: String,
    stderr: mpsc::Receiver<String>,
}

impl OnlineServer {
    fn start(args: &[&str], cwd: &Path) -> Self {
        let mut child = Command::new(RADLOC)
            .arg("online")
            .args(["--listen", "127.0.0.1:0"])
            .args(SET)
            .args(args)
            .current_dir(cwd)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let (tx, rx) = mpsc::channel();
        let err = child.stderr.take().unwrap();
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines() {
                let Ok(line) = line else { return };
                if tx.send(line).is_err() {
                    return;
                }
            }
        });
        let mut seen = Vec::new();
        let addr = loop {
            match rx.recv_timeout(Duration::from_secs(60)) {
                Ok(l) => {
                    if let Some(a) = l.strip_prefix("radloc online: listening on ") {
                        break a.trim().to_string();
                    }
                    seen.push(l);
                }
                Err(_) => {
                    let _ = child.kill();
                    panic!("the server did not start listening: {seen:?}");
                }
            }
        };
        Self {
            child,
            addr,
            stderr: rx,
        }
    }

    /// Waits for the server to end by itself; returns its stdout.
    fn wait(mut self) -> String {
        let mut out = String::new();
        use std::io::Read;
        self.child
            .stdout
            .take()
            .unwrap()
            .read_to_string(&mut out)
            .unwrap();
        let status = self.child.wait().unwrap();
        assert!(
            status.success(),
            "{status:?}: {:?}",
            self.stderr.try_iter().collect::<Vec<_>>()
        );
        out
    }
}

impl Drop for OnlineServer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn radloc(args: &[&str], cwd: &Path) -> std::process::Output {
    let out = Command::new(RADLOC)
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "radloc {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn summary_json(bytes: &[u8]) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_slice(bytes).unwrap();
    // The only fields that may differ: who drove, how long it took, and
    // the live session's account of the lines it was sent.
    for k in ["planner", "wall_time_s", "input"] {
        v.as_object_mut().unwrap().remove(k);
    }
    v
}

#[test]
fn sim_robot_through_online_over_tcp_equals_survey() {
    let dir = TempDir::new("e2e");
    let server = OnlineServer::start(&["--seed", "9"], &dir.0);
    let robot = radloc(
        &[
            &[
                "sim-robot",
                "--connect",
                &server.addr,
                "--seed",
                "9",
                "--json",
                "--out",
                "robot",
            ],
            &SET[..],
        ]
        .concat(),
        &dir.0,
    );
    server.wait();
    let survey = radloc(
        &[
            &["survey", "--seed", "9", "--json", "--out", "survey"],
            &SET[..],
        ]
        .concat(),
        &dir.0,
    );
    assert_eq!(summary_json(&robot.stdout), summary_json(&survey.stdout));
    // The trajectory and readings, byte for byte.
    let a = std::fs::read(dir.join("robot/measurements.csv")).unwrap();
    let b = std::fs::read(dir.join("survey/measurements.csv")).unwrap();
    assert!(a.len() > 1000);
    assert_eq!(a, b);
}

#[test]
fn a_killed_server_resumed_from_its_record_ends_like_an_uninterrupted_one() {
    let dir = TempDir::new("kill");
    let seed = 12;
    let want = radloc(
        &[&["survey", "--seed", "12", "--json"], &SET[..]].concat(),
        &dir.0,
    );
    let scenario = radloc_core::Scenario::load(None, &[SET[1].to_string()]).unwrap();
    let opts = ActiveOptions {
        seed: RunSeed { seed, run: 0 },
        no_sources: false,
        start_vertex: None,
    };
    let mut robot = SimRobot::new(&scenario, &opts);
    let first = OnlineServer::start(&["--seed", "12", "--record", "session.jsonl"], &dir.0);
    let mut link = TcpLink::connect(&first.addr, Duration::from_secs(10)).unwrap();
    for _ in 0..70 {
        robot.step(&mut link).unwrap();
    }
    // Terminate the process (SIGKILL: no chance to clean up).
    drop(first);
    let second = OnlineServer::start(
        &["--seed", "12", "--resume", "session.jsonl", "--json"],
        &dir.0,
    );
    link.redirect(&second.addr);
    let summary = robot.run(&mut link).unwrap();
    let printed = second.wait();
    let mut got = serde_json::to_value(&summary).unwrap();
    for k in ["planner", "wall_time_s", "input"] {
        got.as_object_mut().unwrap().remove(k);
    }
    let mut want = summary_json(&want.stdout);
    // The server does not know where the robot started.
    want.as_object_mut()
        .unwrap()
        .insert("start_vertex".into(), serde_json::Value::Null);
    assert_eq!(got, want);
    assert_eq!(summary_json(printed.as_bytes()), got);
    let rec = std::fs::read_to_string(dir.join("session.jsonl")).unwrap();
    assert!(
        rec.contains("{\"event\":\"resumed after 70 lines, 70 measurements used\"}"),
        "{rec:.300}"
    );
}

#[test]
fn stdin_mode_answers_every_line_and_ends_with_a_summary() {
    let dir = TempDir::new("stdio");
    let mut child = Command::new(RADLOC)
        .args(["online", "--record", "r.jsonl"])
        .args(SET)
        .current_dir(&dir.0)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let lines = [
        r#"{"t": 0.0, "x": 5.0, "y": 5.0, "heading": 0.3, "cps": 612.0}"#,
        "not json",
        r#"{"t": 1.0, "x": 5.4, "y": 5.1, "heading": 0.3}"#,
        r#"{"t": 1.0, "x": 5.4, "y": 5.1, "heading": 0.3, "cps": -2}"#,
        r#"{"t": -1.0, "x": 5.4, "y": 5.1, "heading": 0.3, "cps": 600}"#,
        r#"{"t": 1.0, "x": -40, "y": 5.1, "heading": 0.3, "cps": 600}"#,
        r#"{"t": 1.0, "x": 5.4, "y": 5.1, "heading": 0.3, "cps": 640.0}"#,
        r#"{"type": "estimate"}"#,
    ];
    let mut stdin = child.stdin.take().unwrap();
    for l in lines {
        writeln!(stdin, "{l}").unwrap();
    }
    drop(stdin);
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let kinds: Vec<String> = text
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            let k = v["type"].as_str().unwrap().to_string();
            if v.get("warning").is_some() {
                format!("{k}+warning")
            } else {
                k
            }
        })
        .collect();
    assert_eq!(
        kinds,
        [
            "command",
            "error",
            "error",
            "error",
            "error",
            "command+warning",
            "command",
            "estimate",
            "summary"
        ]
    );
    let last: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    assert_eq!(last["iterations"], 2);
    // A second session into the same record is refused, with a one-line cause.
    let again = Command::new(RADLOC)
        .args(["online", "--record", "r.jsonl"])
        .current_dir(&dir.0)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(again.status.code(), Some(2));
    let err = String::from_utf8(again.stderr).unwrap();
    assert!(
        err.contains("--resume") && err.lines().count() == 1,
        "{err}"
    );
    // Resuming with another seed is refused.
    let other = Command::new(RADLOC)
        .args(["online", "--resume", "r.jsonl", "--seed", "2"])
        .args(SET)
        .current_dir(&dir.0)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(other.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&other.stderr).contains("--seed 1"));
}

/// `radloc online` over stdin with `args`, fed `lines`: the reply lines.
fn online_stdin(args: &[&str], lines: &[String], cwd: &Path) -> (Vec<serde_json::Value>, String) {
    let mut child = Command::new(RADLOC)
        .arg("online")
        .args(args)
        .args(SET)
        .current_dir(cwd)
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
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(out.status.success(), "{err}");
    let text = String::from_utf8(out.stdout).unwrap();
    for field in ["expected_source_count", "estimated_background"] {
        assert!(!text.contains(&format!("\"{field}\":null")), "{text}");
    }
    let replies = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    (replies, err)
}

#[test]
fn a_poisonous_line_is_refused_and_stays_refused_on_resume() {
    let dir = TempDir::new("poison");
    let z = |t: f64, x: f64, cps: &str| {
        format!(r#"{{"t": {t}, "x": {x}, "y": 5.0, "heading": 0.3, "cps": {cps}}}"#)
    };
    let lines = [
        z(0.0, 5.0, "612.0"),
        z(1.0, 5.3, "1e300"),
        z(1.0, 5.3, "640.0"),
        z(1e308, 5.6, "630.0"),
        z(2.0, 5.6, "630.0"),
        z(200000.0, 5.9, "630.0"),
        z(3.0, 5.9, "50000"),
        z(3.0, 5.9, "655.0"),
    ];
    let (replies, _) = online_stdin(&["--record", "r.jsonl"], &lines, &dir.0);
    let kinds: Vec<&str> = replies
        .iter()
        .map(|v| v["type"].as_str().unwrap())
        .collect();
    assert_eq!(
        kinds,
        [
            "command", "error", "command", "error", "command", "error", "error", "command",
            "summary"
        ]
    );
    for (k, needle) in [
        (1, "above what the detector can report"),
        (3, "out of range"),
        (5, "time jumps ahead"),
        (6, "above what the detector can report"),
    ] {
        let e = replies[k]["error"].as_str().unwrap();
        assert!(e.contains(needle), "{e}");
    }
    for r in &replies[..8] {
        if r["type"] == "command" {
            assert!(
                r["expected_source_count"].as_f64().unwrap().is_finite(),
                "{r}"
            );
        }
    }
    let summary = &replies[8];
    assert_eq!(summary["iterations"], 4);
    assert_eq!(summary["input"]["rows"], 8);
    assert_eq!(summary["input"]["used"], 4);
    assert_eq!(summary["input"]["skipped_impossible_rate"], 2);
    assert_eq!(summary["input"]["skipped_bad_time"], 2);
    // Resumed, the record's refused lines are refused again (every reply
    // checked), and the session goes on from its 4 measurements.
    let more = [z(4.0, 6.2, "660.0")];
    let (replies, err) = online_stdin(&["--resume", "r.jsonl"], &more, &dir.0);
    assert!(err.contains("4 measurements used"), "{err}");
    assert_eq!(replies[0]["type"], "command");
    assert_eq!(replies[0]["iteration"], 5);
    assert!(
        replies[0]["expected_source_count"]
            .as_f64()
            .unwrap()
            .is_finite()
    );
    assert_eq!(replies[1]["input"]["skipped_impossible_rate"], 2);
    assert_eq!(replies[1]["input"]["used"], 5);
}
