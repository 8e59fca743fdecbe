//! `radloc study`: the Monte Carlo study of the paper's Table 2; `radloc
//! study merge` joins the shards of one study.

use crate::common::ScenarioArgs;
use crate::outdir::prepare_study_dir;
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use radloc_core::Scenario;
use radloc_core::files::write_atomic;
use radloc_planner::Map;
use radloc_planner::active::ActivePlanner;
use radloc_sim::study::MAX_RUNS;
use radloc_sim::study::{RunRecord, StudySpec};
use radloc_sim::study_io::{
    Part, RunLog, StudyReport, dedup_sorted, execute, pending, read_runs, read_spec,
    read_spec_part, write_or_check_spec,
};
use radloc_sim::survey::PlannerKind;
use radloc_sim::table::render_table;
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// Active runs unless `--runs` says otherwise.
const DEFAULT_RUNS: usize = 500;
/// The planners compared unless `--planners` says otherwise.
const DEFAULT_PLANNERS: &str = "active,systematic,systematic-reversed";

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    pub action: Option<Action>,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Study seed (every run's seeds derive from it) [default: 1].
    #[arg(long, value_parser = crate::common::parse_seed, allow_negative_numbers = true)]
    pub seed: Option<u64>,
    /// Directory for table.md, study.json and runs.jsonl; nothing is written without it.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print study.json on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Active runs; each systematic order and each no-source series gets
    /// runs/5 [default: 500]. A study holds at most 100 000 runs in all.
    #[arg(long)]
    pub runs: Option<usize>,
    /// Runs of each systematic order (default: runs/5).
    #[arg(long, value_name = "N")]
    pub systematic_runs: Option<usize>,
    /// Runs of each no-source series (default: runs/5).
    #[arg(long, value_name = "N")]
    pub no_source_runs: Option<usize>,
    /// Planners to compare, comma-separated [default: active,systematic,systematic-reversed].
    #[arg(long, value_delimiter = ',')]
    pub planners: Option<Vec<String>>,
    /// Worker threads (default: all cores; at most 4 per core, at least 16
    /// and at most 1024 allowed). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run only the K-th of N disjoint parts of the study (1-based), e.g. `--shard 2/8`.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Continue the study in DIR where it stopped, with the settings kept in
    /// DIR (its seed, runs, planners, shard and scenario; options that
    /// repeat them are accepted, options that differ are an error).
    #[arg(long, value_name = "DIR", conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    /// Fresh measurement noise for every systematic run instead of one dataset.
    #[arg(long)]
    pub fresh_noise: bool,
    /// Write into an --out directory that holds another command's output
    /// (its files are removed first). A directory holding a study is
    /// never replaced: the same study resumes there, another is refused.
    #[arg(long, requires = "out")]
    pub force: bool,
}

#[derive(clap::Subcommand, Debug)]
pub enum Action {
    /// Join the shards of one study into the table an unsharded run gives.
    Merge(MergeArgs),
}

#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// The shards' output directories.
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Where the merged study goes (default: print only).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print study.json on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write into an --out directory that holds another command's output
    /// (its files are removed first).
    #[arg(long, requires = "out")]
    pub force: bool,
}

fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let (k, n) = s
        .split_once('/')
        .context("--shard: expected K/N, e.g. 1/4")?;
    let k: usize = k
        .trim()
        .parse()
        .with_context(|| format!("--shard {s}: K is not a number"))?;
    let n: usize = n
        .trim()
        .parse()
        .with_context(|| format!("--shard {s}: N is not a number"))?;
    if n == 0 || k == 0 || k > n {
        bail!("--shard {s}: need 1 <= K <= N");
    }
    Ok((k, n))
}

pub fn planner_factory(map: &Map) -> Box<dyn radloc_planner::Planner> {
    Box::new(ActivePlanner::from_params(&map.planner))
}

/// study.json and table.md, each replaced whole (a kill leaves the old
/// file or the new one).
fn write_outputs(dir: &Path, report: &StudyReport, table: &str) -> Result<()> {
    let p = dir.join("study.json");
    write_atomic(
        &p,
        (serde_json::to_string_pretty(report)? + "\n").as_bytes(),
    )
    .with_context(|| format!("cannot write {}", p.display()))?;
    let p = dir.join("table.md");
    write_atomic(&p, table.as_bytes()).with_context(|| format!("cannot write {}", p.display()))?;
    Ok(())
}

fn title(spec: &StudySpec) -> String {
    format!(
        "radloc study: {} (seed {}, {} active runs, {} per systematic order, {} per no-source series)",
        if spec.scenario.is_empty() {
            "scenario"
        } else {
            &spec.scenario
        },
        spec.seed,
        spec.runs,
        spec.systematic_runs,
        spec.no_source_runs
    )
}

fn finish(
    spec: &StudySpec,
    scenario: &Scenario,
    shard: Option<String>,
    records: &[RunRecord],
    expected: usize,
    wall: f64,
    threads: usize,
    out: Option<&Path>,
    json: bool,
) -> Result<ExitCode> {
    let report = StudyReport::new(spec, shard, records, expected, wall, threads);
    let with_paper = scenario.name == "reference-site";
    let mut table = render_table(&report.series, with_paper, &title(spec));
    table.push_str(&format!(
        "\n{} of {} runs; {:.1} s wall time, {:.2} runs/s on {} threads.\n",
        report.runs_done, report.runs_expected, wall, report.runs_per_second, threads
    ));
    if with_paper {
        table.push_str("\nThe paper's figures come from its real site and data (Lazna & Zalud, Table 2); ours from the simulated reference site.\n");
    }
    if let Some(dir) = out {
        write_outputs(dir, &report, &table)?;
        crate::figures::draw_study(dir, records, &table)?;
    }
    if json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        out!("{table}");
    }
    Ok(ExitCode::SUCCESS)
}

/// `--threads`: default all cores; at most 4 per core (at least 16, at
/// most 1024 allowed on any machine): more only waste memory, and a very
/// large number can exhaust the machine.
fn check_threads(threads: Option<usize>) -> Result<usize> {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let max = (4 * cores).clamp(16, 1024);
    match threads {
        None => Ok(cores),
        Some(0) => bail!("--threads must be at least 1"),
        Some(n) if n > max => bail!(
            "--threads {n}: at most {max} here (4 per core on this machine's {cores}, at least 16, at most 1024); the results do not depend on it"
        ),
        Some(n) => Ok(n),
    }
}

fn parse_planners(list: &[String]) -> Result<Vec<PlannerKind>> {
    list.iter()
        .map(|p| {
            PlannerKind::parse(p.trim()).with_context(|| {
                format!(
                    "--planners: unknown planner {p:?} (active, systematic, systematic-reversed)"
                )
            })
        })
        .collect()
}

fn planner_list(p: &[PlannerKind]) -> String {
    p.iter().map(|k| k.as_str()).collect::<Vec<_>>().join(",")
}

/// The scenario a study's spec names, with the spec's overrides.
fn stored_scenario(
    spec: &StudySpec,
    set: &[String],
) -> Result<Scenario, radloc_core::ScenarioError> {
    Scenario::load(
        (!spec.scenario_path().is_empty()).then(|| Path::new(spec.scenario_path())),
        set,
    )
}

/// The settings of a study to resume: those kept in `dir`. An option that
/// repeats a kept setting is accepted; one that differs is an error (it
/// used to be ignored).
fn resume_settings(a: &Args, dir: &Path) -> Result<(StudySpec, Part, Scenario)> {
    let (spec, kept_part) = read_spec_part(dir)
        .with_context(|| format!("cannot resume the study in {}", dir.display()))?;
    let same = |flag: &str, given: String, kept: String| -> Result<()> {
        if given != kept {
            bail!(
                "{flag} {given}: the study in {} has {kept}; --resume continues it with its own settings (drop {flag}, or start a new study in another directory)",
                dir.display()
            );
        }
        Ok(())
    };
    if let Some(s) = a.seed
        && s != spec.seed
    {
        same("--seed", s.to_string(), format!("seed {}", spec.seed))?;
    }
    if let Some(n) = a.runs
        && n != spec.runs
    {
        same(
            "--runs",
            n.to_string(),
            format!("{} active runs", spec.runs),
        )?;
    }
    if let Some(n) = a.systematic_runs
        && n != spec.systematic_runs
    {
        same(
            "--systematic-runs",
            n.to_string(),
            format!("{} per systematic order", spec.systematic_runs),
        )?;
    }
    if let Some(n) = a.no_source_runs
        && n != spec.no_source_runs
    {
        same(
            "--no-source-runs",
            n.to_string(),
            format!("{} per no-source series", spec.no_source_runs),
        )?;
    }
    if let Some(list) = &a.planners {
        let given = parse_planners(list)?;
        if given != spec.planners {
            same(
                "--planners",
                planner_list(&given),
                format!("planners {}", planner_list(&spec.planners)),
            )?;
        }
    }
    if a.fresh_noise && !spec.fresh_noise {
        bail!(
            "--fresh-noise: the study in {} uses one systematic dataset; --resume continues it with its own settings",
            dir.display()
        );
    }
    let given_part = a.shard.as_deref().map(parse_shard).transpose()?;
    let part = match (given_part, kept_part) {
        (Some(g), Some(k)) if Some(g) != k => bail!(
            "--shard {}: {} holds {}; resuming it as another shard would run that shard's jobs into this directory",
            a.shard.as_deref().unwrap_or_default(),
            dir.display(),
            match k {
                Some((k, n)) => format!("shard {k}/{n}"),
                None => "the whole study".into(),
            }
        ),
        (Some(g), _) => Some(g),
        (None, Some(k)) => k,
        (None, None) => None,
    };
    let given_scenario = a.scenario.scenario.is_some() || !a.scenario.set.is_empty();
    let scenario = if given_scenario {
        // A scenario given again must be the study's (e.g. its new place
        // after it moved): the same digest.
        let set = if a.scenario.set.is_empty() {
            spec.overrides.clone()
        } else {
            a.scenario.set.clone()
        };
        let s = match &a.scenario.scenario {
            Some(p) => Scenario::load(Some(p), &set)?,
            None => stored_scenario(&spec, &set)?,
        };
        if spec.scenario_digest.is_empty() || s.digest() != spec.scenario_digest {
            bail!(
                "--scenario/--set: not the scenario the study in {} runs on{}; --resume continues it on its own scenario",
                dir.display(),
                if spec.scenario_digest.is_empty() {
                    String::new()
                } else {
                    format!(" (digest {}, given {})", spec.scenario_digest, s.digest())
                }
            );
        }
        s
    } else {
        let s = stored_scenario(&spec, &spec.overrides).with_context(|| {
            format!(
                "the scenario of the study in {} (if it moved, give it with --scenario FILE)",
                dir.display()
            )
        })?;
        if !spec.scenario_digest.is_empty() && s.digest() != spec.scenario_digest {
            bail!(
                "{}: the scenario has changed since the study in {} began (digest {}, now {}); restore it, or start a new study in another directory",
                if spec.scenario_path().is_empty() {
                    radloc_core::scenario::BUILTIN_NAME
                } else {
                    spec.scenario_path()
                },
                dir.display(),
                spec.scenario_digest,
                s.digest()
            );
        }
        s
    };
    Ok((spec, part, scenario))
}

/// The settings of a new study, from the options.
fn fresh_settings(a: &Args) -> Result<(StudySpec, Part, Scenario)> {
    let scenario = a.scenario.load()?;
    let planners = match &a.planners {
        Some(list) => parse_planners(list)?,
        None => parse_planners(
            &DEFAULT_PLANNERS
                .split(',')
                .map(String::from)
                .collect::<Vec<_>>(),
        )?,
    };
    let runs = a.runs.unwrap_or(DEFAULT_RUNS);
    if runs == 0 {
        bail!("--runs must be at least 1");
    }
    let mut spec = StudySpec::paper(a.seed.unwrap_or(1), runs);
    spec.planners = planners;
    if let Some(n) = a.systematic_runs {
        spec.systematic_runs = n;
    }
    if let Some(n) = a.no_source_runs {
        spec.no_source_runs = n;
    }
    let total = spec.job_count();
    if total > MAX_RUNS {
        bail!(
            "--runs {}: the study would hold {} runs in all, more than the {} a study may hold (each run's errors per iteration are kept in memory)",
            runs,
            radloc_core::num::count(total as f64),
            radloc_core::num::count(MAX_RUNS as f64)
        );
    }
    spec.fresh_noise = a.fresh_noise;
    spec.set_scenario(&scenario, a.scenario.scenario.as_deref());
    spec.overrides = a.scenario.set.clone();
    let part = a.shard.as_deref().map(parse_shard).transpose()?;
    Ok((spec, part, scenario))
}

pub fn run(a: Args) -> Result<ExitCode> {
    if let Some(Action::Merge(m)) = a.action {
        return merge(m, &a.scenario);
    }
    let threads = check_threads(a.threads)?;
    let (dir, (spec, part, scenario)) = match &a.resume {
        Some(dir) => (Some(dir.clone()), resume_settings(&a, dir)?),
        None => (a.out.clone(), fresh_settings(&a)?),
    };
    let jobs = match part {
        Some((k, n)) => spec.shard(k, n),
        None => spec.jobs(),
    };
    let mut done = Vec::new();
    let log = match &dir {
        Some(d) => {
            if a.resume.is_none() {
                prepare_study_dir(d, a.force)?;
            }
            write_or_check_spec(d, &spec, part)?;
            done = read_runs(&d.join("runs.jsonl"))?;
            let mine: HashSet<_> = jobs.iter().collect();
            done.retain(|r| mine.contains(&r.job));
            Some(RunLog::open(&d.join("runs.jsonl"))?)
        }
        None => None,
    };
    let todo = pending(&jobs, &done);
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} runs  {per_sec}  ETA {eta}",
        )
        .expect("valid template"),
    );
    bar.set_position(done.len() as u64);
    let t0 = Instant::now();
    let log_err = std::sync::Mutex::new(None::<std::io::Error>);
    let new = execute(&scenario, &spec, &todo, &planner_factory, threads, &|r| {
        if let Some(l) = &log
            && let Err(e) = l.append(r)
        {
            *log_err.lock().unwrap_or_else(|e| e.into_inner()) = Some(e);
        }
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    if let Some(e) = log_err.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(e).context("cannot append to runs.jsonl");
    }
    // A resumed study's wall time includes the earlier sessions'.
    let earlier = dir
        .as_deref()
        .and_then(|d| std::fs::read_to_string(d.join("study.json")).ok())
        .and_then(|t| serde_json::from_str::<StudyReport>(&t).ok())
        .map(|r| r.wall_time_s)
        .unwrap_or(0.0);
    let wall = earlier + t0.elapsed().as_secs_f64();
    let records = dedup_sorted(done.into_iter().chain(new).collect());
    finish(
        &spec,
        &scenario,
        part.map(|(k, n)| format!("{k}/{n}")),
        &records,
        jobs.len(),
        wall,
        threads,
        dir.as_deref(),
        a.json,
    )
}

fn merge(m: MergeArgs, scenario_args: &ScenarioArgs) -> Result<ExitCode> {
    let mut spec: Option<StudySpec> = None;
    let mut records = Vec::new();
    for d in &m.dirs {
        let s = read_spec(d)?;
        if let Some(prev) = &spec
            && !prev.same_study(&s)
        {
            bail!(
                "{}: this shard belongs to another study (its settings differ)",
                d.display()
            );
        }
        spec = Some(s);
        records.extend(read_runs(&d.join("runs.jsonl"))?);
    }
    let spec = spec.expect("clap requires a directory");
    let scenario = if scenario_args.scenario.is_some() {
        scenario_args.load()?
    } else {
        stored_scenario(&spec, &spec.overrides)?
    };
    if !spec.scenario_digest.is_empty() && scenario.digest() != spec.scenario_digest {
        bail!(
            "{}: not the scenario the shards ran on (digest {}, now {}); restore it, or give it with --scenario FILE",
            scenario.origin,
            spec.scenario_digest,
            scenario.digest()
        );
    }
    let records = dedup_sorted(records);
    let jobs = spec.jobs();
    let missing = pending(&jobs, &records);
    if !missing.is_empty() {
        bail!(
            "the shards hold {} of the study's {} runs ({} missing, e.g. {} #{}): run the missing shards or --resume them",
            records.len(),
            jobs.len(),
            missing.len(),
            missing[0].series.name(),
            missing[0].index
        );
    }
    if let Some(d) = &m.out {
        prepare_study_dir(d, m.force)?;
        write_or_check_spec(d, &spec, None)?;
        let log = RunLog::open(&d.join("runs.jsonl"))?;
        if read_runs(&d.join("runs.jsonl"))?.is_empty() {
            for r in &records {
                log.append(r).context("cannot write runs.jsonl")?;
            }
        }
    }
    // Shards run side by side: the merged wall time is the longest shard's.
    let wall = m
        .dirs
        .iter()
        .filter_map(|d| std::fs::read_to_string(d.join("study.json")).ok())
        .filter_map(|t| serde_json::from_str::<StudyReport>(&t).ok())
        .map(|r| r.wall_time_s)
        .fold(0.0, f64::max);
    finish(
        &spec,
        &scenario,
        None,
        &records,
        jobs.len(),
        wall,
        1,
        m.out.as_deref(),
        m.json,
    )
}
