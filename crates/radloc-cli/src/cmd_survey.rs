//! `radloc survey`: simulate one survey and localize the sources.

use crate::common::{RunArgs, ScenarioArgs};
use crate::figures::draw_survey;
use crate::output::{FigureArgs, print_summary, summary_of, write_files};
use anyhow::{Result, bail};
use radloc_planner::active::ActivePlanner;
use radloc_sim::survey::{
    ActiveOptions, NoObserver, PlannerKind, RunSeed, run_active, run_systematic,
};
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub run: RunArgs,
    /// Which survey: the information-driven planner or the lawn-mower path.
    #[arg(long, default_value = "active", value_parser = ["active", "systematic", "systematic-reversed"])]
    pub planner: String,
    /// Boundary vertex to start the active survey from (default: drawn from the seed).
    #[arg(long, value_name = "K")]
    pub start: Option<usize>,
    /// The paper's no-source case: readings are Gaussian noise N(500, 70²).
    #[arg(long)]
    pub no_sources: bool,
    #[command(flatten)]
    pub figures: FigureArgs,
}

pub fn run(a: Args) -> Result<ExitCode> {
    a.figures.check(a.run.out.is_some())?;
    let scenario = a.scenario.load()?;
    let kind = PlannerKind::parse(&a.planner).expect("clap checked the value");
    if let Some(k) = a.start {
        if kind != PlannerKind::Active {
            bail!(
                "--start {k}: only the active survey starts at a chosen vertex; the {} survey follows its fixed path from its own start",
                kind.as_str()
            );
        }
        let n = scenario.region.boundary().len();
        if k >= n {
            bail!("--start {k}: the boundary has {n} vertices (0..{})", n - 1);
        }
    }
    let mut obs = a
        .figures
        .observer(&scenario, a.run.out.is_some(), a.no_sources)?;
    let out = a.run.out_dir("survey", &a.scenario.inputs())?;
    let seed = RunSeed {
        seed: a.run.seed,
        run: 0,
    };
    let observer: &mut dyn radloc_sim::survey::SurveyObserver = match obs.as_mut() {
        Some(o) => o,
        None => &mut NoObserver,
    };
    let run = match kind {
        PlannerKind::Active => {
            let opts = ActiveOptions {
                seed,
                no_sources: a.no_sources,
                start_vertex: a.start,
            };
            let planner = Box::new(ActivePlanner::from_params(&scenario.planner));
            run_active(&scenario, &opts, planner, observer)?
        }
        PlannerKind::Systematic | PlannerKind::SystematicReversed => run_systematic(
            &scenario,
            seed,
            seed,
            kind == PlannerKind::SystematicReversed,
            a.no_sources,
            observer,
        )?,
    };
    let s = summary_of(&run, &scenario);
    let mut drawn = None;
    if let Some(dir) = &out {
        write_files(dir, &s, &run, true)?;
        if let Some(o) = &obs {
            drawn = Some(draw_survey(dir, &scenario, &run, &s, o, !a.no_sources)?);
        }
    }
    if a.run.json {
        outln!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        print_summary(&s)?;
        if let Some(dir) = &out {
            outln!("files      {}", dir.dir().display());
        }
        if let Some((files, t)) = &drawn {
            outln!("figures    {} files, drawn in {:.2} s", files.len(), t);
        }
    }
    Ok(ExitCode::SUCCESS)
}
