//! The measurements `radloc localize` reads: a CSV (interface.md) or the
//! record of a live session (`radloc online --record`), told apart by
//! content ([`is_record`]), screened against the scenario.
//!
//! * A record gives the measurements its session used: its `in` lines
//!   that are measurements and pass the same [`Gate`] the session applied
//!   (sign and size of the rate, time order and gaps, the free region).
//!   With the same scenario and seed, `radloc localize` over them ends with
//!   the session's estimate; a record made with another seed or scenario
//!   (its header's seed and digest) gets a warning.
//! * A CSV's rows are used but those whose pose is outside the scenario's
//!   free region and those whose rate is above what the detector can
//!   report ([`Limits::max_rate`]). Malformed rows, negative rates and rows
//!   out of time order are errors that name the line (interface.md).
//!
//! Nothing is skipped silently: the [`Input`] counts every row by what
//! became of it (the `input` of `summary.json`) and carries one warning
//! line per kind of skip, naming the first line concerned.

use crate::gate::{Gate, Limits, Refusal, Verdict};
use crate::protocol::{Request, parse_request};
use crate::record::{Entry, RecordError, is_record, read_record, scenario_digest};
use radloc_core::measurement::Measurement;
use radloc_core::num::Compact;
use radloc_core::scenario::Scenario;
use radloc_sim::csv_io::each_measurement_row;
use radloc_sim::summary::InputSummary;
use std::path::Path;

/// Measurements read and screened (module docs).
#[derive(Debug, Clone)]
pub struct Input {
    /// The measurements to use, in order.
    pub measurements: Vec<Measurement>,
    /// What became of every row.
    pub summary: InputSummary,
    /// One line each, naming the file (for people; the library prints
    /// nothing).
    pub warnings: Vec<String>,
}

/// The first row of each kind of skip: (line, what).
#[derive(Default)]
struct Firsts {
    outside: Option<(usize, String)>,
    rate: Option<(usize, String)>,
    time: Option<(usize, String)>,
}

fn keep_first(slot: &mut Option<(usize, String)>, line: usize, what: impl FnOnce() -> String) {
    if slot.is_none() {
        *slot = Some((line, what()));
    }
}

/// `rule`: which rates are refused, for the message.
fn skip_warnings(file: &str, s: &InputSummary, f: &Firsts, rule: &str) -> Vec<String> {
    let mut w = Vec::new();
    let of = |n: usize| format!("{n} of {} measurements", s.rows);
    if let Some((line, what)) = &f.outside {
        w.push(format!(
            "{file}: {} are outside the scenario's free region (outside its boundary or inside \
             an obstacle), not used; the first at line {line}: {what}",
            of(s.skipped_outside_region)
        ));
    }
    if let Some((line, what)) = &f.rate {
        w.push(format!(
            "{file}: {} have a count rate the detector cannot report ({rule}), not used; the \
             first at line {line}: {what}",
            of(s.skipped_impossible_rate)
        ));
    }
    if let Some((line, what)) = &f.time {
        w.push(format!(
            "{file}: {} were refused by the session for their time, not used; the first at line \
             {line}: {what}",
            of(s.skipped_bad_time)
        ));
    }
    w
}

fn none_used(file: &str, s: &InputSummary) -> RecordError {
    RecordError::File {
        file: file.into(),
        message: if s.rows == 0 {
            "no measurements".into()
        } else {
            format!(
                "none of its {} measurements can be used ({} outside the free region, {} with an \
                 impossible rate, {} refused for their time)",
                s.rows, s.skipped_outside_region, s.skipped_impossible_rate, s.skipped_bad_time
            )
        },
    }
}

/// Reads the measurements of `path` (a CSV or a record) for `scenario`
/// (module docs). `seed`: the seed the filter will draw from, checked
/// against a record's (None: not checked).
pub fn read_input(
    path: &Path,
    scenario: &Scenario,
    seed: Option<u64>,
) -> Result<Input, RecordError> {
    if is_record(path)? {
        read_record_input(path, scenario, seed)
    } else {
        read_csv_input(path, scenario)
    }
}

/// The measurements a record's session used (module docs).
pub fn read_record_input(
    path: &Path,
    scenario: &Scenario,
    seed: Option<u64>,
) -> Result<Input, RecordError> {
    let file = path.display().to_string();
    let rec = read_record(path)?;
    let region = &scenario.region;
    let limits = Limits::of(&scenario.detector);
    let mut gate = Gate::new(limits);
    let h = &rec.header;
    let digest = scenario_digest(scenario);
    let mut s = InputSummary {
        format: "record".into(),
        recorded_seed: Some(h.seed),
        recorded_scenario: Some(h.scenario.clone()),
        scenario_matches: Some(h.digest == digest),
        ..InputSummary::default()
    };
    let mut warnings = Vec::new();
    if let Some(seed) = seed
        && seed != h.seed
    {
        warnings.push(format!(
            "{file}: recorded with --seed {}, localized with --seed {seed}: the estimate will \
             differ from the session's (pass --seed {} to reproduce it)",
            h.seed, h.seed
        ));
    }
    if h.digest != digest {
        warnings.push(format!(
            "{file}: recorded with scenario {:?} (digest {}), localized with {:?} (digest {}), \
             whose region or parameters differ: the measurements are checked against this \
             scenario's region, and the estimate will differ from the session's (pass the \
             session's --scenario and --set options to reproduce it)",
            h.scenario, h.digest, scenario.name, digest
        ));
    }
    let mut firsts = Firsts::default();
    let mut out = Vec::new();
    for (line, e) in &rec.entries {
        let Entry::In(text) = e else { continue };
        let Ok(Request::Measurement(z)) = parse_request(text) else {
            continue;
        };
        s.rows += 1;
        match gate.check(region, &z) {
            Ok(Verdict::Accept) => {
                gate.accept(&z);
                out.push(z);
            }
            Ok(Verdict::Repeat) => s.repeated += 1,
            Ok(Verdict::Outside(_)) => {
                s.skipped_outside_region += 1;
                keep_first(&mut firsts.outside, *line, || {
                    format!("({}, {})", Compact(z.x), Compact(z.y))
                });
            }
            Err(r) => match r.kind {
                Refusal::NegativeRate | Refusal::ImpossibleRate => {
                    s.skipped_impossible_rate += 1;
                    keep_first(&mut firsts.rate, *line, || {
                        format!("cps = {}", Compact(z.cps))
                    });
                }
                Refusal::TimeOutOfRange | Refusal::TimeOrder | Refusal::TimeGap => {
                    s.skipped_bad_time += 1;
                    keep_first(&mut firsts.time, *line, || r.message.clone());
                }
            },
        }
    }
    s.used = out.len();
    if out.is_empty() {
        return Err(none_used(&file, &s));
    }
    let rule = format!("below 0 or above {:.0} cps", limits.max_rate);
    warnings.extend(skip_warnings(&file, &s, &firsts, &rule));
    Ok(Input {
        measurements: out,
        summary: s,
        warnings,
    })
}

/// The usable rows of a measurements CSV (module docs).
pub fn read_csv_input(path: &Path, scenario: &Scenario) -> Result<Input, RecordError> {
    let file = path.display().to_string();
    let region = &scenario.region;
    let limits = Limits::of(&scenario.detector);
    let mut s = InputSummary {
        format: "csv".into(),
        ..InputSummary::default()
    };
    let mut firsts = Firsts::default();
    let mut out = Vec::new();
    // Row by row as the file is read: neither its text nor a second list
    // of its rows is held.
    s.rows = each_measurement_row(path, |line, z| {
        let line = line as usize;
        if z.cps > limits.max_rate {
            s.skipped_impossible_rate += 1;
            keep_first(&mut firsts.rate, line, || {
                format!("cps = {}", Compact(z.cps))
            });
        } else if !region.is_free(z.position()) {
            s.skipped_outside_region += 1;
            keep_first(&mut firsts.outside, line, || {
                format!("({}, {})", Compact(z.x), Compact(z.y))
            });
        } else {
            out.push(z);
        }
    })?;
    out.shrink_to_fit();
    s.used = out.len();
    if out.is_empty() {
        return Err(none_used(&file, &s));
    }
    let rule = format!("above {:.0} cps", limits.max_rate);
    let warnings = skip_warnings(&file, &s, &firsts, &rule);
    Ok(Input {
        measurements: out,
        summary: s,
        warnings,
    })
}

/// The measurements a recorded session used, in order ([`read_record_input`]
/// without the counts and warnings).
pub fn read_record_measurements(
    path: &Path,
    scenario: &Scenario,
) -> Result<Vec<Measurement>, RecordError> {
    Ok(read_record_input(path, scenario, None)?.measurements)
}

/// The measurements of a CSV or a record ([`read_input`] without the
/// counts and warnings).
pub fn read_measurements_any(
    path: &Path,
    scenario: &Scenario,
) -> Result<Vec<Measurement>, RecordError> {
    Ok(read_input(path, scenario, None)?.measurements)
}
