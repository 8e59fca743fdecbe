//! `radloc study`: the Monte Carlo study of the paper's Table 2; `radloc
//! study merge` joins the shards of one study.

use crate::common::ScenarioArgs;
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use radloc_core::Scenario;
use radloc_planner::Map;
use radloc_planner::active::ActivePlanner;
use radloc_sim::study::{RunRecord, StudySpec};
use radloc_sim::study_io::{
    RunLog, StudyReport, dedup_sorted, execute, pending, read_runs, read_spec, write_file_atomic,
    write_or_check_spec,
};
use radloc_sim::survey::PlannerKind;
use radloc_sim::table::render_table;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    pub action: Option<Action>,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Study seed (every run's seeds derive from it).
    #[arg(long, default_value_t = 1, value_parser = crate::common::parse_seed, allow_negative_numbers = true)]
    pub seed: u64,
    /// Directory for table.md, study.json and runs.jsonl; nothing is written without it.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print study.json on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Active runs; each systematic order and each no-source series gets runs/5.
    #[arg(long, default_value_t = 500)]
    pub runs: usize,
    /// Runs of each systematic order (default: runs/5).
    #[arg(long, value_name = "N")]
    pub systematic_runs: Option<usize>,
    /// Runs of each no-source series (default: runs/5).
    #[arg(long, value_name = "N")]
    pub no_source_runs: Option<usize>,
    /// Planners to compare, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "active,systematic,systematic-reversed"
    )]
    pub planners: Vec<String>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run only the K-th of N disjoint parts of the study (1-based), e.g. `--shard 2/8`.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Continue the study in DIR where it stopped (its settings are read from DIR).
    #[arg(long, value_name = "DIR", conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    /// Fresh measurement noise for every systematic run instead of one dataset.
    #[arg(long)]
    pub fresh_noise: bool,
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
    write_file_atomic(
        &p,
        (serde_json::to_string_pretty(report)? + "\n").as_bytes(),
    )
    .with_context(|| format!("cannot write {}", p.display()))?;
    let p = dir.join("table.md");
    write_file_atomic(&p, table.as_bytes())
        .with_context(|| format!("cannot write {}", p.display()))?;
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

pub fn run(a: Args) -> Result<ExitCode> {
    if let Some(Action::Merge(m)) = a.action {
        return merge(m, &a.scenario);
    }
    let (dir, spec, scenario) = match &a.resume {
        Some(dir) => {
            let spec = read_spec(dir)
                .with_context(|| format!("cannot resume the study in {}", dir.display()))?;
            let scenario = Scenario::load(
                (!spec.scenario_path().is_empty()).then(|| Path::new(spec.scenario_path())),
                &spec.overrides,
            )?;
            (Some(dir.clone()), spec, scenario)
        }
        None => {
            let scenario = a.scenario.load()?;
            let mut planners = Vec::new();
            for p in &a.planners {
                planners.push(PlannerKind::parse(p.trim()).with_context(|| {
                    format!("--planners: unknown planner {p:?} (active, systematic, systematic-reversed)")
                })?);
            }
            if a.runs == 0 {
                bail!("--runs must be at least 1");
            }
            let mut spec = StudySpec::paper(a.seed, a.runs);
            spec.planners = planners;
            if let Some(n) = a.systematic_runs {
                spec.systematic_runs = n;
            }
            if let Some(n) = a.no_source_runs {
                spec.no_source_runs = n;
            }
            spec.fresh_noise = a.fresh_noise;
            spec.set_scenario(&scenario, a.scenario.scenario.as_deref());
            spec.overrides = a.scenario.set.clone();
            (a.out.clone(), spec, scenario)
        }
    };
    let shard = a.shard.as_deref().map(parse_shard).transpose()?;
    let jobs = match shard {
        Some((k, n)) => spec.shard(k, n),
        None => spec.jobs(),
    };
    let mut done = Vec::new();
    let log = match &dir {
        Some(d) => {
            std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
            write_or_check_spec(d, &spec)?;
            done = read_runs(&d.join("runs.jsonl"))?;
            done.retain(|r| jobs.contains(&r.job));
            Some(RunLog::open(&d.join("runs.jsonl"))?)
        }
        None => None,
    };
    let todo = pending(&jobs, &done);
    let threads = a.threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    if threads == 0 {
        bail!("--threads must be at least 1");
    }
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
        a.shard.clone(),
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
            && prev != &s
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
        Scenario::load(
            (!spec.scenario_path().is_empty()).then(|| Path::new(spec.scenario_path())),
            &spec.overrides,
        )?
    };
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
        std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
        write_or_check_spec(d, &spec)?;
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
