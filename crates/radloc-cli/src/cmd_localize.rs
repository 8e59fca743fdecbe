//! `radloc localize`: the particle filter over recorded measurements.

use crate::common::{RunArgs, ScenarioArgs};
use crate::output::{print_summary, summary_of, write_files};
use anyhow::Result;
use radloc_sim::csv_io::read_measurements;
use radloc_sim::survey::{NoObserver, PlannerKind, RunSeed, replay};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Recorded measurements: CSV with columns t,x,y,cps (extra columns allowed).
    #[arg(long, value_name = "FILE.csv")]
    pub measurements: PathBuf,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub run: RunArgs,
}

pub fn run(a: Args) -> Result<ExitCode> {
    let scenario = a.scenario.load()?;
    let ms = read_measurements(&a.measurements)?;
    let out = a.run.out_dir()?;
    let seed = RunSeed { seed: a.run.seed, run: 0 };
    let run = replay(&scenario, &ms, seed, PlannerKind::Systematic, false, &mut NoObserver)?;
    let mut s = summary_of(&run, &scenario);
    s.planner = "localize".into();
    if let Some(dir) = &out {
        write_files(dir, &s, &run, false)?;
    }
    if a.run.json {
        println!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        print_summary(&s);
    }
    Ok(ExitCode::SUCCESS)
}
