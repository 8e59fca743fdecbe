//! `radloc scenario`: check a scenario and describe it; `radloc scenario
//! generate`: print a random valid site.

use crate::common::ScenarioArgs;
use anyhow::{Context, Result};
use radloc_core::num::Compact as C;
use radloc_core::scenario::generate::generate_toml;
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;

/// The size limits a scenario is checked against (`radloc_core::limits`),
/// shown by `radloc scenario --help`.
const LIMITS_HELP: &str = "\
Size limits, checked before anything is allocated (beyond one, an error names the parameters):
        1e8 m  a region vertex's |x|, |y|
       100 km  each side of the region's bounding box
    1 000 000  grid cells: width / survey.cell_size x height / survey.cell_size
         2 GB  the filter: filter.particles x (200 + 52 x filter.max_sources) bytes
       10 000  points checking a step: speed x detector.sample_period / planner.path_check_step
       10 000  steps of a turn in place: 2 pi / (robot.turn_rate x detector.sample_period)
      100 000  systematic lines: height / survey.line_spacing
    1 000 000  systematic samples: about free area / survey.line_spacing / (survey.speed x detector.sample_period)
    4 000 000  survey.max_iterations";

#[derive(clap::Args, Debug)]
#[command(after_long_help = LIMITS_HELP)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    pub action: Option<Action>,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Print JSON instead of the description.
    #[arg(long)]
    pub json: bool,
    /// Print every scenario key with its default and meaning (a commented
    /// TOML file to start a scenario from).
    #[arg(long, conflicts_with_all = ["json", "scenario", "set"])]
    pub defaults: bool,
}

#[derive(clap::Subcommand, Debug)]
pub enum Action {
    /// Print a random valid site as a scenario file: a random simple
    /// boundary, 0-15 obstacles, 0-6 sources (the same site for the same seed).
    Generate(GenerateArgs),
}

#[derive(clap::Args, Debug)]
pub struct GenerateArgs {
    /// Seed of the site.
    #[arg(long)]
    pub seed: u64,
    /// Write the scenario to FILE instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

fn generate(a: GenerateArgs) -> Result<ExitCode> {
    let text = generate_toml(a.seed);
    match &a.out {
        Some(f) => {
            std::fs::write(f, &text).with_context(|| format!("cannot write {}", f.display()))?
        }
        None => out!("{text}"),
    }
    Ok(ExitCode::SUCCESS)
}

pub fn run(a: Args) -> Result<ExitCode> {
    if let Some(Action::Generate(g)) = a.action {
        return generate(g);
    }
    if a.defaults {
        out!("{}", radloc_core::scenario::defaults::defaults_toml());
        return Ok(ExitCode::SUCCESS);
    }
    let s = a.scenario.load()?;
    let cells = s.cells();
    let obstacle_areas = s.region.obstacle_areas();
    if a.json {
        let v = json!({
            "name": s.name,
            "origin": s.origin,
            "area_m2": s.region.area(),
            "free_area_m2": s.region.free_area(),
            "obstacle_areas_m2": obstacle_areas,
            "free_cells": cells.len(),
            "cell_size_m": s.survey.cell_size,
            "vertices": s.region.boundary().iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
            "obstacles": s.region.obstacles().iter()
                .map(|o| o.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>()).collect::<Vec<_>>(),
            "sources": s.sources.iter().map(|t| json!({
                "label": t.label, "x": t.position.x, "y": t.position.y,
                "intensity": t.intensity, "nuclide": t.nuclide, "activity_mbq": t.activity_mbq,
            })).collect::<Vec<_>>(),
            "valid": true,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!("scenario   {} ({})", s.name, s.origin);
        if !s.description.is_empty() {
            outln!("           {}", s.description);
        }
        outln!(
            "area       {:.1} m² inside the boundary, {:.1} m² free",
            C(s.region.area()),
            C(s.region.free_area())
        );
        outln!("boundary   {} vertices", s.region.boundary().len());
        let oa: Vec<String> = obstacle_areas
            .iter()
            .map(|a| format!("{:.2}", C(*a)))
            .collect();
        outln!(
            "obstacles  {} ({} m²)",
            obstacle_areas.len(),
            if oa.is_empty() {
                "-".into()
            } else {
                oa.join(", ")
            }
        );
        outln!(
            "cells      {} free at {} m",
            cells.len(),
            C(s.survey.cell_size)
        );
        if s.sources.is_empty() {
            outln!("sources    none given");
        } else {
            outln!("sources    {}", s.sources.len());
            for t in &s.sources {
                outln!(
                    "  {:<4} ({:6.2}, {:6.2}) m  {:>9.0} cps at 1 m{}",
                    t.label,
                    C(t.position.x),
                    C(t.position.y),
                    C(t.intensity),
                    t.nuclide
                        .as_deref()
                        .map(|n| format!("  {n}"))
                        .unwrap_or_default()
                );
            }
        }
        outln!("valid      yes");
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::LIMITS_HELP;
    use radloc_core::limits::*;
    use radloc_core::num::count;

    #[test]
    fn the_help_states_the_limits_of_the_code() {
        for n in [
            MAX_GRID_CELLS,
            MAX_ARC_POINTS,
            MAX_TURN_STEPS,
            MAX_SYSTEMATIC_LINES,
            MAX_SYSTEMATIC_SAMPLES,
            MAX_ITERATIONS as f64,
        ] {
            assert!(LIMITS_HELP.contains(&count(n)), "{n}");
        }
        assert!(LIMITS_HELP.contains(&format!(" {:e} m ", MAX_COORDINATE_M)));
        assert!(LIMITS_HELP.contains(&format!("{} km", MAX_EXTENT_M / 1000.0)));
        assert!(LIMITS_HELP.contains(&human_bytes(MAX_FILTER_BYTES)));
        assert!(LIMITS_HELP.contains(&format!(
            "({} + {} x filter.max_sources)",
            PARTICLE_BYTES, SOURCE_SLOT_BYTES
        )));
    }
}
