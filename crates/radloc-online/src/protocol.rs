//! The wire protocol of `radloc online` (interface.md, "Online mode"): one
//! JSON object per line, each way, UTF-8, `\n`-terminated (a trailing `\r`
//! is ignored). The robot sends requests, the server answers each with
//! exactly one reply line, in order.
//!
//! Requests ([`parse_request`]):
//!
//! | request | fields |
//! |---|---|
//! | measurement | `t` (s), `x`, `y` (m, the scenario's frame), `heading` (rad, counter-clockwise from +x), `cps` (detected count rate); `"type": "measurement"` optional |
//! | estimate query | `{"type": "estimate"}` |
//! | stop | `{"type": "stop"}`: the summary, then the server ends |
//!
//! Every field of a measurement is required and must be a finite JSON
//! number; `cps` must not be negative. Unknown fields are an error that
//! names the field (a misspelt key is caught, not ignored). Lines of
//! whitespace only are ignored and get no reply; a line longer than
//! [`MAX_LINE_BYTES`] is answered with an error.
//!
//! Replies ([`Reply`], tagged by `"type"`): `command` (to a measurement),
//! `estimate`, `summary` (to a stop, and at the end of input) and `error`
//! (to any line that could not be used; it changes nothing).
//!
//! | reply | fields |
//! |---|---|
//! | command | `t`, `iteration`, `command` (`v`, `omega`), `planner`, `turn_in_place`, `done`, `completed`, `capped`, `warning` (only for a pose outside the region), the estimate (`expected_source_count`, `estimated_background`, `estimated_sources`), `visited_cells`, `free_cells`, `detection_limit` (below) |
//! | estimate | `t` (null before the first measurement), `iteration`, `done`, `completed`, `capped`, the estimate, `visited_cells`, `free_cells`, `detection_limit` |
//! | summary | the session's `summary.json` (planner `online`) |
//! | error | `error`: why the line was not used |
//!
//! `detection_limit` ([`DetectionLimit`]) is there only when the session
//! keeps the in-survey detection-limit map (`survey.stop = "detection"` or
//! `planner.kind = "detection"` or `"sweep"`); otherwise the field is left out and the
//! replies are those of a session without it.

use radloc_core::math::Real;
use radloc_core::measurement::Measurement;
use radloc_filter::{DetectionSummary, EstimatedSource};
use radloc_planner::{Command, Mode};
use radloc_sim::summary::Summary;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// The longest request line accepted (bytes, without the newline).
pub const MAX_LINE_BYTES: usize = 64 * 1024;

/// The fields of a measurement request, in the order they are written.
pub const MEASUREMENT_FIELDS: [&str; 5] = ["t", "x", "y", "heading", "cps"];

/// A parsed request.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// A detector reading at a pose; `heading` is always `Some`.
    Measurement(Measurement),
    /// Asks for the current estimate; changes nothing.
    Estimate,
    /// Ends the session: the summary is the reply.
    Stop,
}

/// Why a request line was refused. The message is sent back as
/// `{"type": "error", "error": message}`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ProtocolError(pub String);

impl ProtocolError {
    fn new(s: impl Into<String>) -> Self {
        Self(s.into())
    }
}

fn describe(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

fn number(obj: &serde_json::Map<String, Value>, name: &str) -> Result<Real, ProtocolError> {
    match obj.get(name) {
        None => Err(ProtocolError::new(format!(
            "missing field `{name}` (a measurement has t, x, y, heading, cps)"
        ))),
        Some(Value::Number(n)) => match n.as_f64() {
            Some(v) if v.is_finite() => Ok(v),
            _ => Err(ProtocolError::new(format!(
                "`{name}` must be a finite number, got {n}"
            ))),
        },
        Some(v) => Err(ProtocolError::new(format!(
            "`{name}` must be a finite number, got {}",
            describe(v)
        ))),
    }
}

/// Parses one request line (see the module docs). Only the syntax and the
/// fields are checked here; whether a measurement fits the session (time
/// order, the region) is the [`Gate`](crate::gate::Gate)'s business.
///
/// ```
/// use radloc_online::protocol::{parse_request, Request};
///
/// let r = parse_request(r#"{"t": 12.0, "x": 3.1, "y": 4.2, "heading": 0.3, "cps": 612.0}"#).unwrap();
/// let Request::Measurement(z) = r else { panic!() };
/// assert_eq!((z.t, z.cps, z.heading), (12.0, 612.0, Some(0.3)));
/// assert_eq!(parse_request(r#"{"type": "stop"}"#), Ok(Request::Stop));
/// let e = parse_request(r#"{"t": 1, "x": 0, "y": 0, "heading": 0}"#).unwrap_err();
/// assert!(e.0.contains("missing field `cps`"));
/// ```
pub fn parse_request(line: &str) -> Result<Request, ProtocolError> {
    let value: Value = serde_json::from_str(line).map_err(|e| {
        let hint = if ["NaN", "Infinity", "inf"].iter().any(|w| line.contains(w)) {
            " (NaN and Infinity are not JSON numbers: send finite numbers)"
        } else {
            ""
        };
        ProtocolError::new(format!("invalid JSON: {e}{hint}"))
    })?;
    let Value::Object(obj) = value else {
        return Err(ProtocolError::new(format!(
            "expected a JSON object, got {}",
            describe(&value)
        )));
    };
    let kind = match obj.get("type") {
        None => "measurement",
        Some(Value::String(s)) => s.as_str(),
        Some(v) => {
            return Err(ProtocolError::new(format!(
                "`type` must be a string, got {}",
                describe(v)
            )));
        }
    };
    let allowed: &[&str] = match kind {
        "measurement" => &["type", "t", "x", "y", "heading", "cps"],
        "estimate" | "stop" => &["type"],
        other => {
            return Err(ProtocolError::new(format!(
                "unknown request type {other:?} (expected \"measurement\", \"estimate\" or \"stop\")"
            )));
        }
    };
    if let Some(k) = obj.keys().find(|k| !allowed.contains(&k.as_str())) {
        return Err(ProtocolError::new(format!(
            "unknown field `{k}` in a {kind} request (allowed: {})",
            allowed.join(", ")
        )));
    }
    Ok(match kind {
        "estimate" => Request::Estimate,
        "stop" => Request::Stop,
        _ => Request::Measurement(Measurement {
            t: number(&obj, "t")?,
            x: number(&obj, "x")?,
            y: number(&obj, "y")?,
            heading: Some(number(&obj, "heading")?),
            cps: number(&obj, "cps")?,
        }),
    })
}

/// The request line of measurement `z` (no `type`, fields in the order of
/// [`MEASUREMENT_FIELDS`]); numbers round-trip exactly. `z.heading` must be
/// set.
pub fn measurement_line(z: &Measurement) -> String {
    debug_assert!(
        z.heading.is_some(),
        "an online measurement carries its heading"
    );
    serde_json::to_string(z).expect("a measurement serialises")
}

/// The answer to a measurement: the command for the next sample period and
/// the estimate after the measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandReply {
    /// Time of the measurement answered (s).
    pub t: Real,
    /// Measurements used so far (the filter's iteration, from 1).
    pub iteration: usize,
    /// Drive this for the next sample period; (0, 0) when `done`.
    pub command: Command,
    /// The rule that chose the command: `local` or `global`.
    pub planner: Mode,
    /// True when no forward action was feasible and the robot turns in place.
    pub turn_in_place: bool,
    /// The survey is over: every free cell visited (`completed`) or the
    /// iteration cap reached (`capped`).
    pub done: bool,
    pub completed: bool,
    pub capped: bool,
    /// Set when the measurement was not used: its pose is outside the free
    /// region; the command then leads back inside.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warning: Option<String>,
    /// E\[r\], the expected number of sources.
    pub expected_source_count: Real,
    /// Estimated background (cps).
    pub estimated_background: Real,
    pub estimated_sources: Vec<EstimatedSource>,
    /// Free cells with at least `survey.min_samples_per_cell` samples.
    pub visited_cells: usize,
    pub free_cells: usize,
    /// The in-survey detection-limit map's figures, when the session keeps
    /// the map (module docs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detection_limit: Option<DetectionLimit>,
}

/// The figures of the session's detection-limit map after the last
/// measurement used: the engine's in-survey map (each reading under the
/// estimate of its moment, the local background approximation), the one
/// the detection stop and planner go by. It is optimistic where points were
/// seen only from afar; the final map of the `summary` is the statement.
/// The names are those of `detection_limit` in `summary.json`; a limit that
/// is unbounded (a point no reading sees) is `null`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectionLimit {
    /// Probability of detection the limits are stated at.
    pub confidence: Real,
    /// `survey.detect_intensity` (cps at 1 m).
    pub target_cps_at_1m: Real,
    /// The highest limit over the free area, without the points within
    /// `survey.detect_exclusion` of a valid estimated source (cps at 1 m).
    pub max_cps_at_1m: Option<Real>,
    /// The 95th percentile of the limit over that area.
    pub p95_cps_at_1m: Option<Real>,
    /// Fraction of that area at or below the target.
    pub area_fraction_below_target: Real,
}

impl From<&DetectionSummary> for DetectionLimit {
    fn from(s: &DetectionSummary) -> Self {
        Self {
            confidence: s.confidence,
            target_cps_at_1m: s.target_cps_at_1m,
            max_cps_at_1m: s.max_cps_at_1m,
            p95_cps_at_1m: s.p95_cps_at_1m,
            area_fraction_below_target: s.area_fraction_below_target,
        }
    }
}

/// The answer to an estimate query.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimateReply {
    /// Time of the last measurement used, if any.
    pub t: Option<Real>,
    pub iteration: usize,
    pub done: bool,
    pub completed: bool,
    pub capped: bool,
    pub expected_source_count: Real,
    pub estimated_background: Real,
    pub estimated_sources: Vec<EstimatedSource>,
    pub visited_cells: usize,
    pub free_cells: usize,
    /// As in [`CommandReply::detection_limit`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detection_limit: Option<DetectionLimit>,
}

/// The answer to a line that could not be used.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ErrorReply {
    pub error: String,
}

/// A reply line, tagged by `"type"`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum Reply {
    Command(CommandReply),
    Estimate(EstimateReply),
    /// The `summary.json` of the session (planner `online`).
    Summary(Box<Summary>),
    Error(ErrorReply),
}

impl Reply {
    /// The reply as one line of JSON (no newline).
    pub fn to_line(&self) -> String {
        serde_json::to_string(self).expect("a reply serialises")
    }

    /// Parses a reply line (for clients and tests).
    pub fn parse(line: &str) -> Result<Self, serde_json::Error> {
        serde_json::from_str(line)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(line: &str) -> String {
        parse_request(line).unwrap_err().0
    }

    #[test]
    fn measurements_and_queries() {
        let z = match parse_request(
            r#"{"type":"measurement","t":1,"x":2.5,"y":-3,"heading":0.25,"cps":0}"#,
        ) {
            Ok(Request::Measurement(z)) => z,
            r => panic!("{r:?}"),
        };
        assert_eq!(
            z,
            Measurement {
                t: 1.0,
                x: 2.5,
                y: -3.0,
                heading: Some(0.25),
                cps: 0.0
            }
        );
        assert_eq!(
            parse_request(r#"{"type":"estimate"}"#),
            Ok(Request::Estimate)
        );
        assert_eq!(parse_request(" {\"type\":\"stop\"} "), Ok(Request::Stop));
    }

    #[test]
    fn bad_lines_name_the_problem() {
        assert!(err("{\"t\":1").starts_with("invalid JSON"));
        assert!(err("not json").starts_with("invalid JSON"));
        assert!(err(r#"{"t":1,"x":0,"y":0,"heading":0,"cps":NaN}"#).contains("NaN and Infinity"));
        assert!(err("[1,2]").contains("expected a JSON object, got an array"));
        assert!(err(r#"{"t":1,"x":0,"y":0,"cps":1}"#).contains("missing field `heading`"));
        assert!(
            err(r#"{"t":1,"x":0,"y":0,"heading":0,"cps":null}"#)
                .contains("`cps` must be a finite number, got null")
        );
        assert!(
            err(r#"{"t":1,"x":"0","y":0,"heading":0,"cps":1}"#)
                .contains("`x` must be a finite number, got a string")
        );
        assert!(
            err(r#"{"t":1,"x":0,"y":0,"heading":0,"cps":1,"cpm":2}"#)
                .contains("unknown field `cpm`")
        );
        assert!(err(r#"{"type":"pause"}"#).contains("unknown request type \"pause\""));
        assert!(err(r#"{"type":3}"#).contains("`type` must be a string"));
        assert!(err(r#"{"type":"stop","now":true}"#).contains("unknown field `now`"));
        // Out of f64 range is refused by the JSON parser.
        assert!(err(r#"{"t":1,"x":0,"y":0,"heading":0,"cps":1e999}"#).starts_with("invalid JSON"));
    }

    #[test]
    fn numbers_round_trip_exactly() {
        let z = Measurement {
            t: 0.1 + 0.2,
            x: 1.0 / 3.0,
            y: -7.123456789012345e-5,
            heading: Some(-std::f64::consts::PI),
            cps: 612.000000000001,
        };
        assert_eq!(
            parse_request(&measurement_line(&z)),
            Ok(Request::Measurement(z))
        );
    }

    #[test]
    fn replies_are_tagged() {
        let r = Reply::Error(ErrorReply { error: "x".into() });
        assert_eq!(r.to_line(), r#"{"type":"error","error":"x"}"#);
        let c = CommandReply {
            t: 2.0,
            iteration: 3,
            command: Command {
                v: 0.5,
                omega: -0.39,
            },
            planner: Mode::Local,
            turn_in_place: false,
            done: false,
            completed: false,
            capped: false,
            warning: None,
            expected_source_count: 1.1,
            estimated_background: 500.0,
            estimated_sources: vec![],
            visited_cells: 2,
            free_cells: 9,
            detection_limit: None,
        };
        let line = Reply::Command(c.clone()).to_line();
        assert!(line.starts_with(r#"{"type":"command","t":2.0,"iteration":3,"command":{"v":0.5,"omega":-0.39},"planner":"local""#), "{line}");
        match Reply::parse(&line).unwrap() {
            Reply::Command(back) => assert_eq!(back, c),
            r => panic!("{r:?}"),
        }
    }
}
