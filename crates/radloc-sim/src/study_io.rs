//! Running a study's jobs in parallel and keeping them on disk:
//! `runs.jsonl` (one finished run per line, appended and synced to the disk
//! as runs finish), `spec.json` (the study's settings, for `--resume` and
//! merging), `study.json` and `table.md`.
//!
//! A study killed at any moment (a crash, SIGKILL, a power cut) loses no
//! finished run and can be resumed: `runs.jsonl` is only appended to, a
//! line torn by the kill is cut off on resume (its run is run again), and
//! the other files are replaced whole
//! ([`radloc_core::files::write_atomic`]), never left half written.

use crate::study::{
    Datasets, Job, PlannerFactory, RunRecord, SeriesStats, StudySpec, run_job, study_stats,
};
use radloc_core::files::write_atomic;
use radloc_core::scenario::Scenario;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::io::Write;
use std::path::Path;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum StudyError {
    #[error("{file}: {error}")]
    Io { file: String, error: std::io::Error },
    #[error("{file}:{line}: {message}")]
    Parse {
        file: String,
        line: usize,
        message: String,
    },
    #[error("{0}")]
    Mismatch(String),
    #[error("run {job:?}: {message}")]
    Run { job: Job, message: String },
    #[error("cannot start {threads} threads: {message}")]
    Threads { threads: usize, message: String },
}

fn io(file: &Path) -> impl FnOnce(std::io::Error) -> StudyError + '_ {
    move |source| StudyError::Io {
        file: file.display().to_string(),
        error: source,
    }
}

/// Reads `runs.jsonl`, skipping a truncated last line (a run cut short by
/// a crash is simply run again).
pub fn read_runs(path: &Path) -> Result<Vec<RunRecord>, StudyError> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (k, l) in lines.iter().enumerate() {
        if l.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<RunRecord>(l) {
            Ok(r) => out.push(r),
            Err(_) if k + 1 == lines.len() && !text.ends_with('\n') => {}
            Err(e) => {
                return Err(StudyError::Parse {
                    file: path.display().to_string(),
                    line: k + 1,
                    message: e.to_string(),
                });
            }
        }
    }
    Ok(out)
}

/// Appends finished runs to `runs.jsonl`, one line each, written with one
/// `write` and synced to the disk.
pub struct RunLog {
    file: std::sync::Mutex<std::fs::File>,
}

impl RunLog {
    pub fn open(path: &Path) -> Result<Self, StudyError> {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(io(path))?;
        // A truncated last line from a crash is cut off before appending
        // (in place: rewriting the file would lose every run to a second
        // crash meanwhile).
        let bytes = std::fs::read(path).map_err(io(path))?;
        if !bytes.is_empty() && !bytes.ends_with(b"\n") {
            let keep = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
            f.set_len(keep as u64).map_err(io(path))?;
            f.sync_data().map_err(io(path))?;
        }
        Ok(Self {
            file: std::sync::Mutex::new(f),
        })
    }

    pub fn append(&self, r: &RunRecord) -> std::io::Result<()> {
        let mut line = serde_json::to_string(r).map_err(std::io::Error::other)?;
        line.push('\n');
        let mut f = self.file.lock().unwrap_or_else(|e| e.into_inner());
        f.write_all(line.as_bytes())?;
        // A run takes far longer than a sync: every finished run survives
        // a power cut too.
        f.sync_data()
    }
}

/// Runs `jobs` on `threads` threads; `on_done` sees every finished run (in
/// completion order); the result is in job order.
pub fn execute(
    scenario: &Scenario,
    spec: &StudySpec,
    jobs: &[Job],
    planner: PlannerFactory<'_>,
    threads: usize,
    on_done: &(dyn Fn(&RunRecord) + Sync),
) -> Result<Vec<RunRecord>, StudyError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| StudyError::Threads {
            threads,
            message: e.to_string(),
        })?;
    let data = Datasets::new(scenario, spec.seed);
    pool.install(|| {
        // One job per task: runs differ in length, so fine-grained stealing
        // keeps both cores busy to the end.
        jobs.par_iter()
            .with_max_len(1)
            .map(|&job| {
                let r =
                    run_job(scenario, spec, &data, planner, job).map_err(|e| StudyError::Run {
                        job,
                        message: e.to_string(),
                    })?;
                on_done(&r);
                Ok(r)
            })
            .collect()
    })
}

/// The jobs of `all` not yet in `done`.
pub fn pending(all: &[Job], done: &[RunRecord]) -> Vec<Job> {
    let have: HashSet<Job> = done.iter().map(|r| r.job).collect();
    all.iter().copied().filter(|j| !have.contains(j)).collect()
}

/// Keeps one record per job (the first), in job order.
pub fn dedup_sorted(mut records: Vec<RunRecord>) -> Vec<RunRecord> {
    records.sort_by_key(|r| r.job);
    records.dedup_by_key(|r| r.job);
    records
}

/// `study.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StudyReport {
    pub spec: StudySpec,
    /// `K/N` when this is one shard of a study.
    pub shard: Option<String>,
    pub runs_done: usize,
    pub runs_expected: usize,
    pub wall_time_s: f64,
    pub runs_per_second: f64,
    pub threads: usize,
    pub series: Vec<SeriesStats>,
}

impl StudyReport {
    pub fn new(
        spec: &StudySpec,
        shard: Option<String>,
        records: &[RunRecord],
        expected: usize,
        wall_time_s: f64,
        threads: usize,
    ) -> Self {
        Self {
            spec: spec.clone(),
            shard,
            runs_done: records.len(),
            runs_expected: expected,
            wall_time_s,
            runs_per_second: if wall_time_s > 0.0 {
                records.len() as f64 / wall_time_s
            } else {
                0.0
            },
            threads,
            series: study_stats(records),
        }
    }
}

/// `spec.json`: the study's settings and which part of it the directory
/// holds (`"all"`, or `"K/N"` for a shard; absent in studies written before
/// it was kept).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct SpecFile {
    #[serde(flatten)]
    spec: StudySpec,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    shard: Option<String>,
}

/// The part of a study a directory holds: `None` the whole study, or
/// shard `(k, n)`.
pub type Part = Option<(usize, usize)>;

fn part_name(part: Part) -> String {
    match part {
        None => "all".into(),
        Some((k, n)) => format!("{k}/{n}"),
    }
}

fn parse_part(s: &str) -> Option<Part> {
    if s == "all" {
        return Some(None);
    }
    let (k, n) = s.split_once('/')?;
    Some(Some((k.trim().parse().ok()?, n.trim().parse().ok()?)))
}

fn describe_part(part: Part) -> String {
    match part {
        None => "the whole study".into(),
        Some((k, n)) => format!("shard {k}/{n}"),
    }
}

/// Writes `spec.json`, or checks it against an existing one (resume): the
/// same study ([`StudySpec::same_study`]) and the same part of it.
pub fn write_or_check_spec(dir: &Path, spec: &StudySpec, part: Part) -> Result<(), StudyError> {
    let p = dir.join("spec.json");
    if p.exists() {
        let (old, old_part) = read_spec_part(dir)?;
        if !old.same_study(spec) {
            return Err(StudyError::Mismatch(format!(
                "{}: this directory holds a study with other settings; resume it with the same options, or use another directory (--force does not replace a study: remove its files first)",
                p.display()
            )));
        }
        if let Some(old_part) = old_part
            && old_part != part
        {
            return Err(StudyError::Mismatch(format!(
                "{}: this directory holds {} of the study, not {}",
                p.display(),
                describe_part(old_part),
                describe_part(part)
            )));
        }
        return Ok(());
    }
    let file = SpecFile {
        spec: spec.clone(),
        shard: Some(part_name(part)),
    };
    let text = serde_json::to_string_pretty(&file).expect("serialisable") + "\n";
    write_atomic(&p, text.as_bytes()).map_err(io(&p))
}

pub fn read_spec(dir: &Path) -> Result<StudySpec, StudyError> {
    Ok(read_spec_part(dir)?.0)
}

/// The study in `dir` and the part of it the directory holds, when known:
/// from `spec.json`, or for older studies from `study.json`'s `shard`.
pub fn read_spec_part(dir: &Path) -> Result<(StudySpec, Option<Part>), StudyError> {
    let p = dir.join("spec.json");
    let text = std::fs::read_to_string(&p).map_err(io(&p))?;
    let file: SpecFile = serde_json::from_str(&text).map_err(|e| StudyError::Parse {
        file: p.display().to_string(),
        line: e.line(),
        message: e.to_string(),
    })?;
    let part = match &file.shard {
        Some(s) => Some(parse_part(s).ok_or_else(|| StudyError::Parse {
            file: p.display().to_string(),
            line: 1,
            message: format!("shard {s:?} is neither \"all\" nor K/N"),
        })?),
        None => std::fs::read_to_string(dir.join("study.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<StudyReport>(&t).ok())
            .and_then(|r| match r.shard {
                None => Some(None),
                Some(s) => parse_part(&s),
            }),
    };
    Ok((file.spec, part))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(tag: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("radloc-study-io-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn spec_keeps_the_part_of_the_study() {
        let d = tmp("part");
        let spec = StudySpec::paper(1, 10);
        write_or_check_spec(&d, &spec, Some((2, 4))).unwrap();
        let (back, part) = read_spec_part(&d).unwrap();
        assert_eq!(back, spec);
        assert_eq!(part, Some(Some((2, 4))));
        write_or_check_spec(&d, &spec, Some((2, 4))).unwrap();
        let e = write_or_check_spec(&d, &spec, Some((1, 4))).unwrap_err();
        assert!(
            e.to_string()
                .contains("holds shard 2/4 of the study, not shard 1/4"),
            "{e}"
        );
        let e = write_or_check_spec(&d, &spec, None).unwrap_err();
        assert!(e.to_string().contains("not the whole study"), "{e}");
        let other = StudySpec::paper(2, 10);
        let e = write_or_check_spec(&d, &other, Some((2, 4))).unwrap_err();
        assert!(e.to_string().contains("other settings"), "{e}");
        // A spec.json written before the part was kept: unknown.
        std::fs::write(d.join("spec.json"), serde_json::to_string(&spec).unwrap()).unwrap();
        assert_eq!(read_spec_part(&d).unwrap().1, None);
        write_or_check_spec(&d, &spec, Some((1, 4))).unwrap();
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn opening_the_log_cuts_a_torn_line_and_keeps_the_rest_byte_for_byte() {
        let d = tmp("torn");
        let p = d.join("runs.jsonl");
        std::fs::write(&p, "{\"a\":1}\n{\"b\":2}\n{\"jo").unwrap();
        drop(RunLog::open(&p).unwrap());
        assert_eq!(std::fs::read(&p).unwrap(), b"{\"a\":1}\n{\"b\":2}\n");
        // Complete lines are left alone; a torn first line goes entirely.
        drop(RunLog::open(&p).unwrap());
        assert_eq!(std::fs::read(&p).unwrap(), b"{\"a\":1}\n{\"b\":2}\n");
        std::fs::write(&p, "{\"jo").unwrap();
        drop(RunLog::open(&p).unwrap());
        assert_eq!(std::fs::read(&p).unwrap(), b"");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
