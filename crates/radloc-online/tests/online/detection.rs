//! The detection-limit figures of the replies: there when the session
//! keeps the in-survey map, left out (the replies unchanged) otherwise.

use crate::common::*;
use radloc_online::robot::{Link, SimRobot};
use radloc_online::server::Server;
use serde_json::Value;

/// A link to an in-process server that keeps every reply line.
struct Keep<'a> {
    server: &'a mut Server,
    lines: Vec<String>,
}

impl Link for Keep<'_> {
    fn exchange(&mut self, line: &str) -> std::io::Result<String> {
        let r = self.server.on_line(line.as_bytes()).unwrap().unwrap().line;
        self.lines.push(r.clone());
        Ok(r)
    }
}

/// `steps` iterations of the simulated robot against a session of
/// `set` with the planner `radloc online` builds; the reply lines of the
/// measurements and of an estimate query before and after them.
fn replies(set: &[&str], steps: usize) -> (String, Vec<String>, String) {
    let s = scenario(set);
    let planner = Box::new(radloc_planner::active::ActivePlanner::from_params(
        &s.planner,
    ));
    let mut server = Server::new(radloc_online::session::Session::new(&s, 5, planner));
    let mut link = Keep {
        server: &mut server,
        lines: Vec::new(),
    };
    let before = link.exchange(r#"{"type":"estimate"}"#).unwrap();
    let mut robot = SimRobot::new(&s, &options(5));
    for _ in 0..steps {
        robot.step(&mut link).unwrap();
    }
    let after = link.exchange(r#"{"type":"estimate"}"#).unwrap();
    let lines = link.lines[1..link.lines.len() - 1].to_vec();
    assert_eq!(lines.len(), steps);
    (before, lines, after)
}

fn parse(line: &str) -> Value {
    serde_json::from_str(line).unwrap()
}

fn keys(v: &Value) -> Vec<String> {
    let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
    k.sort();
    k
}

#[test]
fn replies_carry_the_detection_limit_when_the_session_keeps_the_map() {
    for set in ["survey.stop=detection", "planner.kind=detection"] {
        let (before, lines, after) = replies(&[set], 120);
        // Before any reading nothing is ruled out anywhere.
        let d0 = &parse(&before)["detection_limit"];
        assert_eq!(d0["max_cps_at_1m"], Value::Null, "{set}: {before}");
        assert_eq!(d0["p95_cps_at_1m"], Value::Null, "{set}");
        assert_eq!(d0["area_fraction_below_target"], 0.0, "{set}");
        let mut areas = Vec::new();
        for line in &lines {
            let v = parse(line);
            assert_eq!(v["type"], "command");
            let d = &v["detection_limit"];
            assert_eq!(
                keys(d),
                [
                    "area_fraction_below_target",
                    "confidence",
                    "max_cps_at_1m",
                    "p95_cps_at_1m",
                    "target_cps_at_1m"
                ],
                "{set}: {line}"
            );
            assert_eq!(d["confidence"], 0.95);
            assert_eq!(d["target_cps_at_1m"], 1000.0);
            let area = d["area_fraction_below_target"].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&area), "{set}: {area}");
            if let (Some(max), Some(p95)) =
                (d["max_cps_at_1m"].as_f64(), d["p95_cps_at_1m"].as_f64())
            {
                assert!(p95 <= max && p95 > 0.0, "{set}: {line}");
            }
            areas.push(area);
        }
        // The first reading leaves most of the site more than 15 m away or
        // barely seen: unbounded somewhere, little at the target. After
        // 120 the map has come down over much of it.
        let first = &parse(&lines[0])["detection_limit"];
        assert_eq!(first["max_cps_at_1m"], Value::Null, "{set}: {}", lines[0]);
        assert!(lines[0].contains(r#""max_cps_at_1m":null"#));
        let last = &parse(&lines[lines.len() - 1])["detection_limit"];
        assert!(last["p95_cps_at_1m"].as_f64().is_some(), "{set}: {last}");
        assert!(
            areas[areas.len() - 1] > areas[0] + 0.2,
            "{set}: {} -> {}",
            areas[0],
            areas[areas.len() - 1]
        );
        // An estimate query reports the state the last command reply did.
        assert_eq!(parse(&after)["detection_limit"], *last, "{set}");
        for l in lines.iter().chain([&before, &after]) {
            assert!(!l.contains("NaN") && !l.contains("inf"), "{l}");
        }
    }
}

#[test]
fn replies_leave_it_out_by_default() {
    let (before, lines, after) = replies(&[], 40);
    let command_keys = [
        "capped",
        "command",
        "completed",
        "done",
        "estimated_background",
        "estimated_sources",
        "expected_source_count",
        "free_cells",
        "iteration",
        "planner",
        "t",
        "turn_in_place",
        "type",
        "visited_cells",
    ];
    for line in &lines {
        assert!(!line.contains("detection_limit"), "{line}");
        assert_eq!(keys(&parse(line)), command_keys, "{line}");
        // Written in the same order as before, ending with the cells.
        assert!(line.ends_with(r#","free_cells":29}"#), "{line}");
    }
    for line in [&before, &after] {
        assert!(!line.contains("detection_limit"), "{line}");
        assert!(line.starts_with(r#"{"type":"estimate","t":"#), "{line}");
        assert!(line.ends_with(r#","free_cells":29}"#), "{line}");
    }
}
