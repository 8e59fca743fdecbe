//! `radloc localize`: the particle filter over recorded measurements.

use crate::common::{RunArgs, ScenarioArgs};
use crate::figures::draw_survey;
use crate::output::{FigureArgs, print_summary, summary_of, write_files};
use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use radloc_sim::survey::{
    IterationView, PlannerKind, RunSeed, SummaryOnly, SurveyObserver, replay,
};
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

/// A progress bar over the measurements (on stderr, drawn only when it is
/// a terminal), in front of the figure observer.
struct Progress<'a> {
    bar: ProgressBar,
    inner: &'a mut dyn SurveyObserver,
}

impl SurveyObserver for Progress<'_> {
    fn on_iteration(&mut self, view: &IterationView<'_>) {
        self.inner.on_iteration(view);
        self.bar.inc(1);
    }

    fn wants_engine(&self, iteration: usize, last: bool) -> bool {
        self.inner.wants_engine(iteration, last)
    }

    fn keeps_history(&self) -> bool {
        self.inner.keeps_history()
    }
}

fn progress_bar(len: usize) -> ProgressBar {
    let bar = ProgressBar::new(len as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} measurements  {per_sec}  ETA {eta}",
        )
        .expect("valid template"),
    );
    bar
}

pub fn run(a: Args) -> Result<ExitCode> {
    a.figures.check(a.run.out.is_some())?;
    let scenario = a.scenario.load()?;
    let input = radloc_online::read_input(&a.measurements, &scenario, Some(a.run.seed))?;
    for w in &input.warnings {
        eprintln!("radloc localize: warning: {w}");
    }
    let rows = input.measurements.len();
    let mut obs = a.figures.observer(&scenario, a.run.out.is_some(), false)?;
    let mut inputs = a.scenario.inputs();
    inputs.push(&a.measurements);
    let out = a.run.out_dir("localize", &inputs)?;
    let seed = RunSeed {
        seed: a.run.seed,
        run: 0,
    };
    // Without figures only the summary is made: no history is kept.
    let inner: &mut dyn SurveyObserver = match obs.as_mut() {
        Some(o) => o,
        None => &mut SummaryOnly,
    };
    let mut progress = Progress {
        bar: progress_bar(rows),
        inner,
    };
    // The run holds the measurements from here on (no second copy).
    let run = replay(
        &scenario,
        input.measurements,
        seed,
        PlannerKind::Systematic,
        false,
        &mut progress,
    );
    progress.bar.finish_and_clear();
    let run = run?;
    let mut s = summary_of(&run, &scenario);
    s.planner = "localize".into();
    s.input = Some(input.summary);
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

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_sim::survey::simulate_systematic;

    /// Counts the iterations it sees.
    struct Count(usize);
    impl SurveyObserver for Count {
        fn on_iteration(&mut self, _: &IterationView<'_>) {
            self.0 += 1;
        }
    }

    #[test]
    fn the_bar_advances_once_per_measurement_and_passes_every_iteration_on() {
        let s = radloc_core::Scenario::load(None, &["filter.particles=200".into()]).unwrap();
        let seed = RunSeed { seed: 1, run: 0 };
        let ms = simulate_systematic(&s, seed, false);
        let ms = &ms[..50];
        let mut inner = Count(0);
        let mut p = Progress {
            bar: progress_bar(ms.len()),
            inner: &mut inner,
        };
        replay(&s, ms, seed, PlannerKind::Systematic, false, &mut p).unwrap();
        assert_eq!((p.bar.position(), p.bar.length()), (50, Some(50)));
        assert_eq!(inner.0, 50);
    }
}
