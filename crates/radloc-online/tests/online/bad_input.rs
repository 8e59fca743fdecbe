//! Bad input is answered, never fatal, and changes nothing.

use crate::common::*;
use crate::tcp::spawn_server;
use radloc_core::math::Pose;
use radloc_core::measurement::Measurement;
use radloc_online::gate::Limits;
use radloc_online::protocol::{MAX_LINE_BYTES, Reply, measurement_line};
use radloc_online::recovery::recovery_target;
use radloc_online::robot::{Link, SimRobot, TcpLink};
use radloc_online::server::Server;
use radloc_planner::Map;
use radloc_planner::kinematics::arc;
use std::time::Duration;

/// A link that, before every `every`-th measurement, sends each kind of bad
/// line and checks its reply, then the real one.
struct Saboteur<L: Link> {
    inner: L,
    map: Map,
    max_rate: f64,
    every: usize,
    n: usize,
    last: Option<(String, String)>,
    kinds_seen: std::collections::BTreeSet<&'static str>,
}

impl<L: Link> Saboteur<L> {
    fn expect_error(&mut self, kind: &'static str, line: &str, needle: &str) {
        let reply = self.inner.exchange(line).unwrap();
        match Reply::parse(&reply).unwrap() {
            Reply::Error(e) => assert!(e.error.contains(needle), "{kind}: {line} -> {}", e.error),
            r => panic!("{kind}: {line} -> {r:?}"),
        }
        self.kinds_seen.insert(kind);
    }

    fn sabotage(&mut self, z: &Measurement) {
        let f = |t: f64, x: f64, y: f64, cps: String| {
            format!(r#"{{"t":{t:?},"x":{x:?},"y":{y:?},"heading":0.5,"cps":{cps}}}"#)
        };
        self.expect_error("invalid JSON", "this is not JSON", "invalid JSON");
        self.expect_error(
            "truncated JSON",
            &f(z.t, z.x, z.y, "5".into())[..20],
            "invalid JSON",
        );
        self.expect_error("not an object", "[1, 2, 3]", "expected a JSON object");
        self.expect_error(
            "missing field",
            &format!(r#"{{"t":{},"x":{},"y":{},"heading":0.1}}"#, z.t, z.x, z.y),
            "missing field `cps`",
        );
        self.expect_error(
            "null rate",
            &f(z.t, z.x, z.y, "null".into()),
            "finite number",
        );
        self.expect_error(
            "NaN rate",
            &f(z.t, z.x, z.y, "NaN".into()),
            "NaN and Infinity",
        );
        self.expect_error(
            "infinite rate",
            &f(z.t, z.x, z.y, "1e999".into()),
            "invalid JSON",
        );
        self.expect_error(
            "string rate",
            &f(z.t, z.x, z.y, "\"612\"".into()),
            "finite number, got a string",
        );
        self.expect_error(
            "negative rate",
            &f(z.t, z.x, z.y, "-3.5".into()),
            "negative count rate",
        );
        // Readings no detector gives, and clocks that jump: refused, so
        // they cannot poison the session (every later estimate undefined,
        // every later time "backwards").
        self.expect_error(
            "absurd rate",
            &f(z.t, z.x, z.y, "1e300".into()),
            "above what the detector can report",
        );
        self.expect_error(
            "rate above the detector's maximum",
            &f(z.t, z.x, z.y, format!("{:?}", 1.01 * self.max_rate)),
            "above what the detector can report",
        );
        self.expect_error(
            "absurd time",
            &f(1e308, z.x, z.y, "5".into()),
            "out of range",
        );
        if self.last.is_some() {
            self.expect_error(
                "time jump",
                &f(z.t + 2.0 * 86_400.0, z.x, z.y, "5".into()),
                "time jumps ahead",
            );
        }
        self.expect_error(
            "unknown field",
            &format!(
                r#"{{"t":{},"x":{},"y":{},"heading":0.1,"cps":5,"cpm":5}}"#,
                z.t, z.x, z.y
            ),
            "unknown field `cpm`",
        );
        self.expect_error(
            "unknown type",
            r#"{"type":"pause"}"#,
            "unknown request type",
        );
        if let Some((last_line, last_reply)) = self.last.clone() {
            let last: Measurement = serde_json::from_str(&last_line).unwrap();
            self.expect_error(
                "time backwards",
                &f(last.t - 0.5, z.x, z.y, "5".into()),
                "time goes backwards",
            );
            self.expect_error(
                "same time, other values",
                &f(last.t, z.x, z.y, (last.cps + 1.0).to_string()),
                "times must increase",
            );
            // A retransmission gets the same reply again.
            assert_eq!(self.inner.exchange(&last_line).unwrap(), last_reply);
            self.kinds_seen.insert("repeat");
        }
        // Outside the region: a warning and a command back inside.
        let (min, _) = self.map.region.bbox();
        let out = Pose::new(min.x - 2.0, min.y - 1.0, 0.3);
        let line = measurement_line(&Measurement {
            t: z.t,
            x: out.x,
            y: out.y,
            heading: Some(out.heading),
            cps: 600.0,
        });
        match Reply::parse(&self.inner.exchange(&line).unwrap()).unwrap() {
            Reply::Command(c) => {
                assert!(
                    c.warning.as_deref().unwrap().contains("outside the region"),
                    "{c:?}"
                );
                let goal = recovery_target(&self.map, out.position());
                let end = arc(
                    out,
                    c.command.v,
                    c.command.omega,
                    self.map.detector.sample_period,
                );
                assert!(end.position().dist(goal) <= out.position().dist(goal));
            }
            r => panic!("outside: {r:?}"),
        }
        self.kinds_seen.insert("outside");
        // A query changes nothing either.
        assert!(matches!(
            Reply::parse(&self.inner.exchange(r#"{"type":"estimate"}"#).unwrap()).unwrap(),
            Reply::Estimate(_)
        ));
    }
}

impl<L: Link> Link for Saboteur<L> {
    fn exchange(&mut self, line: &str) -> std::io::Result<String> {
        if let Ok(z) = serde_json::from_str::<Measurement>(line) {
            if self.n % self.every == 0 {
                self.sabotage(&z);
            }
            self.n += 1;
            let reply = self.inner.exchange(line)?;
            self.last = Some((line.to_string(), reply.clone()));
            return Ok(reply);
        }
        self.inner.exchange(line)
    }
}

#[test]
fn every_kind_of_bad_line_is_answered_and_changes_nothing() {
    let s = scenario(&[]);
    let seed = 11;
    let s2 = s.clone();
    let (addr, server, _events) = spawn_server(move || Server::new(session(&s2, seed)));
    let mut link = Saboteur {
        inner: TcpLink::connect(&addr, Duration::from_secs(5)).unwrap(),
        map: Map::from_scenario(&s),
        max_rate: Limits::of(&s.detector).max_rate,
        every: 7,
        n: 0,
        last: None,
        kinds_seen: Default::default(),
    };
    let mut robot = SimRobot::new(&s, &options(seed));
    robot.run(&mut link).unwrap();
    let (_, session) = server.join().unwrap();
    assert_same_run(&session.survey_run(), &offline(&s, seed));
    assert_eq!(link.kinds_seen.len(), 19, "{:?}", link.kinds_seen);
}

#[test]
fn line_mode_survives_blank_binary_and_huge_lines() {
    // Fixed measurements (the survey's own), interleaved with lines no
    // JSON parser sees: blank, CRLF, not UTF-8, longer than the limit.
    let s = scenario(&[]);
    let ms = offline(&s, 2).measurements;
    let ms = &ms[..40];
    let mut input: Vec<u8> = Vec::new();
    let mut bad = 0;
    for (k, z) in ms.iter().enumerate() {
        match k % 4 {
            0 => input.extend_from_slice(b"\n   \n"),
            1 => {
                input.extend_from_slice(b"{\"t\":\xff\xfe}\n");
                bad += 1;
            }
            2 => {
                input.extend(std::iter::repeat_n(b'x', MAX_LINE_BYTES + 10));
                input.push(b'\n');
                bad += 1;
            }
            _ => {}
        }
        input.extend_from_slice(measurement_line(z).as_bytes());
        input.extend_from_slice(if k % 2 == 0 { b"\r\n" } else { b"\n" });
    }
    let mut out = Vec::new();
    let mut server = Server::new(session(&s, 2));
    server.serve_lines(&input[..], &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    let replies: Vec<Reply> = text.lines().map(|l| Reply::parse(l).unwrap()).collect();
    // One reply per non-blank line, then the summary at the end of input.
    assert_eq!(replies.len(), ms.len() + bad + 1);
    let errors: Vec<&str> = replies
        .iter()
        .filter_map(|r| match r {
            Reply::Error(e) => Some(e.error.as_str()),
            _ => None,
        })
        .collect();
    assert_eq!(errors.len(), bad);
    assert!(errors.iter().any(|e| e.contains("not UTF-8")));
    assert!(errors.iter().any(|e| e.contains("line too long")));
    assert!(matches!(replies.last(), Some(Reply::Summary(_))));
    // The same as a session fed only the good lines.
    let mut clean = session(&s, 2);
    for z in ms {
        clean.handle_line(&measurement_line(z));
    }
    let got = server.into_session();
    assert_eq!(json(&got.records()), json(&clean.records()));
    assert_eq!(got.iterations(), ms.len());
}

/// The replies to `lines`, fed one by one to a session.
fn replies(s: &radloc_core::Scenario, seed: u64, lines: &[String]) -> Vec<String> {
    let mut session = session(s, seed);
    lines.iter().map(|l| session.handle_line(l).line).collect()
}

#[test]
fn one_impossible_reading_or_clock_jump_poisons_nothing() {
    // The survey's own measurements, with a reading of 1e300 cps, one far
    // above the detector's maximum, a time of 1e308 and a jump of two days
    // thrown in: the poison lines get errors, every other line the reply
    // of the clean session, bit for bit, every number finite.
    let s = scenario(&[]);
    let seed = 3;
    let ms = offline(&s, seed).measurements;
    let ms = &ms[..30];
    let max = Limits::of(&s.detector).max_rate;
    let mut lines = Vec::new();
    let mut poison = Vec::new();
    for (k, z) in ms.iter().enumerate() {
        let bad = |t: f64, cps: f64| measurement_line(&Measurement { t, cps, ..*z });
        let p = match k {
            5 => Some(bad(z.t, 1e300)),
            9 => Some(bad(z.t, 1.5 * max)),
            13 => Some(bad(1e308, z.cps)),
            17 => Some(bad(z.t + 2.0 * 86_400.0, z.cps)),
            _ => None,
        };
        if let Some(p) = p {
            lines.push(p.clone());
            poison.push(p);
        }
        lines.push(measurement_line(z));
    }
    let clean: Vec<String> = ms.iter().map(measurement_line).collect();
    let want = replies(&s, seed, &clean);
    let got = replies(&s, seed, &lines);
    let mut good = want.iter();
    for (line, reply) in lines.iter().zip(&got) {
        if poison.contains(line) {
            assert!(
                matches!(Reply::parse(reply).unwrap(), Reply::Error(_)),
                "{line} -> {reply}"
            );
        } else {
            assert_eq!(reply, good.next().unwrap(), "{line}");
            assert!(!reply.contains("null") && !reply.contains("NaN"), "{reply}");
            match Reply::parse(reply).unwrap() {
                Reply::Command(c) => {
                    assert!(c.expected_source_count.is_finite());
                    assert!(c.estimated_background.is_finite());
                }
                r => panic!("{r:?}"),
            }
        }
    }
    assert!(good.next().is_none());
    // The summary counts them.
    let mut session = session(&s, seed);
    for l in &lines {
        session.handle_line(l);
    }
    let i = session.input();
    assert_eq!(
        (
            i.rows,
            i.used,
            i.skipped_impossible_rate,
            i.skipped_bad_time
        ),
        (34, 30, 2, 2)
    );
    assert_eq!(session.summary().input.as_ref(), Some(i));
}
