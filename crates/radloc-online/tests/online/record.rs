//! Recording, resuming after a crash, and reading a record offline.

use crate::common::*;
use radloc_online::input::{read_measurements_any, read_record_measurements};
use radloc_online::protocol::Reply;
use radloc_online::record::{Entry, read_record};
use radloc_online::robot::{Link, SimRobot};
use radloc_online::server::Server;
use radloc_sim::survey::{NoObserver, PlannerKind, RunSeed, replay};

/// Runs `steps` robot iterations against a recording server, then "crashes"
/// (drops the server without a word); returns the record's path.
fn crash_after(
    dir: &TempDir,
    s: &radloc_core::Scenario,
    seed: u64,
    robot: &mut SimRobot,
    steps: usize,
) -> std::path::PathBuf {
    let path = dir.join("session.jsonl");
    let mut server = Server::recording(session(s, seed), &path, false).unwrap();
    let mut link = Direct(&mut server);
    for _ in 0..steps {
        robot.step(&mut link).unwrap();
    }
    drop(server);
    path
}

fn resume_and_finish(
    s: &radloc_core::Scenario,
    seed: u64,
    robot: &mut SimRobot,
    path: &std::path::Path,
) -> Server {
    let (mut server, _report) = Server::resume(session(s, seed), path, false).unwrap();
    let mut link = Direct(&mut server);
    robot.run(&mut link).unwrap();
    server
}

#[test]
fn a_resumed_session_ends_like_an_uninterrupted_one() {
    let s = scenario(&[]);
    let seed = 4;
    let want = offline(&s, seed);
    let dir = TempDir::new("resume");
    let mut robot = SimRobot::new(&s, &options(seed));
    let path = crash_after(&dir, &s, seed, &mut robot, 60);
    let server = resume_and_finish(&s, seed, &mut robot, &path);
    assert_same_run(&server.session().survey_run(), &want);
    // The record holds the whole session; resuming it again (after the
    // stop) rebuilds the same state once more.
    let rec = read_record(&path).unwrap();
    assert!(
        rec.entries
            .iter()
            .any(|(_, e)| matches!(e, Entry::Event(ev) if ev.starts_with("resumed")))
    );
    let (again, report) = Server::resume(session(&s, seed), &path, false).unwrap();
    assert_same_run(&again.session().survey_run(), &want);
    assert!(report.checked >= want.iterations());
    assert!(report.unanswered.is_none());
}

#[test]
fn a_torn_last_line_is_dropped_and_the_robot_resends() {
    let s = scenario(&[]);
    let seed = 6;
    let want = offline(&s, seed);
    // Crash while writing the reply (the `in` line is complete, the `out`
    // torn) and while writing the request line itself.
    for cut_in_request in [false, true] {
        let dir = TempDir::new("torn");
        let mut robot = SimRobot::new(&s, &options(seed));
        let path = crash_after(&dir, &s, seed, &mut robot, 30);
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let (last_in, last_out) = (lines[lines.len() - 2], lines[lines.len() - 1]);
        assert!(last_in.starts_with("{\"in\"") && last_out.starts_with("{\"out\""));
        let keep = if cut_in_request {
            // ... the request half written: the server never handled it.
            text.len() - last_out.len() - 1 - last_in.len() / 2 - 1
        } else {
            text.len() - last_out.len() / 2 - 1
        };
        std::fs::write(&path, &text.as_bytes()[..keep]).unwrap();
        // The robot never got the last reply: it sends the same
        // measurement again (a robot that steps back its state).
        let z = *robot.measurements().last().unwrap();
        let mut replay_robot = SimRobot::new(&s, &options(seed));
        let mut sink = Server::new(session(&s, seed));
        for _ in 0..29 {
            replay_robot.step(&mut Direct(&mut sink)).unwrap();
        }
        let (mut server, report) = Server::resume(session(&s, seed), &path, false).unwrap();
        assert!(report.torn_tail);
        assert_eq!(report.unanswered.is_some(), !cut_in_request);
        // Resend the 30th measurement, then go on.
        replay_robot.step(&mut Direct(&mut server)).unwrap();
        assert_eq!(replay_robot.measurements().last(), Some(&z));
        replay_robot.run(&mut Direct(&mut server)).unwrap();
        assert_same_run(&server.session().survey_run(), &want);
        // No line of the record is torn any more.
        let rec = read_record(&path).unwrap();
        assert!(!rec.torn_tail);
    }
}

#[test]
fn resume_refuses_other_settings() {
    let s = scenario(&[]);
    let dir = TempDir::new("mismatch");
    let mut robot = SimRobot::new(&s, &options(1));
    let path = crash_after(&dir, &s, 1, &mut robot, 5);
    let e = Server::resume(session(&s, 2), &path, false)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("--seed 1"), "{e}");
    let other = scenario(&["planner.a=0.7"]);
    let e = Server::resume(session(&other, 1), &path, false)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("same --scenario and --set"), "{e}");
    // A new record over an existing one is refused too.
    let e = Server::recording(session(&s, 1), &path, false)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("--resume"), "{e}");
    // A file that is not a record.
    let junk = dir.join("junk.jsonl");
    std::fs::write(&junk, "{\"in\":\"x\"}\n").unwrap();
    let e = Server::resume(session(&s, 1), &junk, false)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("header"), "{e}");
}

#[test]
fn localize_reads_a_record_and_finds_the_same_estimate() {
    let s = scenario(&[]);
    let seed = 8;
    let dir = TempDir::new("localize");
    let path = dir.join("session.jsonl");
    let mut server = Server::recording(session(&s, seed), &path, false).unwrap();
    let mut robot = SimRobot::new(&s, &options(seed));
    {
        let mut link = Direct(&mut server);
        for _ in 0..80 {
            robot.step(&mut link).unwrap();
        }
        // Noise the record must not let through.
        for bad in [
            "garbage",
            r#"{"t":0,"x":1,"y":1,"heading":0,"cps":-1}"#,
            r#"{"t":1e6,"x":-100,"y":-100,"heading":0,"cps":500}"#,
            r#"{"type":"estimate"}"#,
        ] {
            link.exchange(bad).unwrap();
        }
        // A retransmission of the last measurement.
        let last = radloc_online::protocol::measurement_line(robot.measurements().last().unwrap());
        link.exchange(&last).unwrap();
    }
    let online = server.session().survey_run();
    let ms = read_record_measurements(&path, &s).unwrap();
    assert_eq!(json(&ms), json(&online.measurements));
    assert_eq!(json(&read_measurements_any(&path, &s).unwrap()), json(&ms));
    let off = replay(
        &s,
        &ms,
        RunSeed { seed, run: 0 },
        PlannerKind::Systematic,
        false,
        &mut NoObserver,
    )
    .unwrap();
    let (a, b) = (off.records.last().unwrap(), online.records.last().unwrap());
    assert_eq!(json(&a.sources), json(&b.sources));
    assert_eq!(a.expected_count.to_bits(), b.expected_count.to_bits());
    // A CSV still reads as a CSV.
    let csv = dir.join("m.csv");
    radloc_sim::csv_io::write_measurements(&csv, &ms).unwrap();
    assert_eq!(read_measurements_any(&csv, &s).unwrap(), ms);
    // The estimate query's reply matches the last command's estimate.
    let r = server.on_line(br#"{"type":"estimate"}"#).unwrap().unwrap();
    match Reply::parse(&r.line).unwrap() {
        Reply::Estimate(e) => {
            assert_eq!(e.iteration, 80);
            assert_eq!(json(&e.estimated_sources), json(&b.sources));
        }
        r => panic!("{r:?}"),
    }
}

#[test]
fn a_record_killed_while_it_was_created_is_started_afresh() {
    let s = scenario(&[]);
    let seed = 3;
    let want = offline(&s, seed);
    let dir = TempDir::new("unstarted");
    let path = dir.join("session.jsonl");
    // The header a session writes first.
    drop(Server::recording(session(&s, seed), &path, false).unwrap());
    let header = std::fs::read(&path).unwrap();
    assert!(header.ends_with(b"\n") && header.iter().filter(|&&b| b == b'\n').count() == 1);
    // Killed after creating the file, and in the middle of the header.
    for keep in [0, 1, header.len() / 2, header.len() - 1] {
        std::fs::write(&path, &header[..keep]).unwrap();
        let (mut server, report) = Server::resume(session(&s, seed), &path, false).unwrap();
        assert!(report.restarted, "{keep} bytes");
        assert_eq!(report.torn_tail, keep > 0);
        let mut robot = SimRobot::new(&s, &options(seed));
        robot.run(&mut Direct(&mut server)).unwrap();
        assert_same_run(&server.session().survey_run(), &want);
        assert!(std::fs::read(&path).unwrap().starts_with(&header));
    }
    // A complete header is a session of no lines: resumed, not restarted.
    std::fs::write(&path, &header).unwrap();
    let (_, report) = Server::resume(session(&s, seed), &path, false).unwrap();
    assert!(!report.restarted && report.lines == 0);
    // A part of another session's header, or of something else, is refused.
    let other = session(&s, seed + 1);
    let e = Server::resume(other, &path, false)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("--seed 3"), "{e}");
    std::fs::write(&path, b"{\"header\":{\"format\":\"something-else").unwrap();
    let e = Server::resume(session(&s, seed), &path, false)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("header"), "{e}");
}
