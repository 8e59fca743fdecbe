//! `radloc localize`: the particle filter over recorded measurements.

use crate::common::{RunArgs, ScenarioArgs};
use crate::figures::draw_survey;
use crate::output::{FigureArgs, print_summary, summary_of, write_files};
use anyhow::Result;
use radloc_sim::survey::{NoObserver, PlannerKind, RunSeed, replay};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Recorded measurements: a CSV with columns t,x,y,cps (extra columns
    /// allowed), or a session record of `radloc online --record`.
    #[arg(long, value_name = "FILE")]
    pub measurements: PathBuf,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub figures: FigureArgs,
}

pub fn run(a: Args) -> Result<ExitCode> {
    let scenario = a.scenario.load()?;
    let ms = radloc_online::read_measurements_any(&a.measurements, &scenario.region)?;
    let out = a.run.out_dir()?;
    let seed = RunSeed {
        seed: a.run.seed,
        run: 0,
    };
    let mut obs = a.figures.observer(&scenario, out.is_some(), false)?;
    let observer: &mut dyn radloc_sim::survey::SurveyObserver = match obs.as_mut() {
        Some(o) => o,
        None => &mut NoObserver,
    };
    let run = replay(
        &scenario,
        &ms,
        seed,
        PlannerKind::Systematic,
        false,
        observer,
    )?;
    let mut s = summary_of(&run, &scenario);
    s.planner = "localize".into();
    if let Some(dir) = &out {
        write_files(dir, &s, &run, false)?;
        if let Some(o) = &obs {
            draw_survey(dir, &scenario, &run, &s, o, !scenario.sources.is_empty())?;
        }
    }
    if a.run.json {
        outln!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        print_summary(&s)?;
    }
    Ok(ExitCode::SUCCESS)
}
