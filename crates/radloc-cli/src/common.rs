//! Options shared by the subcommands (interface.md).

use crate::outdir::OutDir;
use anyhow::Result;
use radloc_core::Scenario;
use std::path::{Path, PathBuf};

/// Scenario and parameter overrides.
#[derive(clap::Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// Scenario file (TOML); default: the built-in reference site.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Override a scenario parameter, e.g. `--set filter.particles=2000` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl ScenarioArgs {
    pub fn load(&self) -> Result<Scenario> {
        Ok(Scenario::load(self.scenario.as_deref(), &self.set)?)
    }

    /// The scenario file, if one was given (an input no output may replace).
    pub fn inputs(&self) -> Vec<&Path> {
        self.scenario.as_deref().into_iter().collect()
    }
}

/// A `--seed` value: a non-negative integer that fits 64 bits.
pub fn parse_seed(s: &str) -> std::result::Result<u64, String> {
    s.trim().parse::<u64>().map_err(|_| {
        format!(
            "the seed must be a non-negative integer (0 to {})",
            u64::MAX
        )
    })
}

/// Seed, output directory and output format.
#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// Seed of every random draw (the same seed gives the same result).
    #[arg(long, default_value_t = 1, value_parser = parse_seed, allow_negative_numbers = true)]
    pub seed: u64,
    /// Directory for the result files; nothing is written without it.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the machine-readable result (JSON) on stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Write into an --out directory that holds another command's output
    /// (its files are removed first).
    #[arg(long, requires = "out")]
    pub force: bool,
}

impl RunArgs {
    /// Opens the output directory for `command`, if one was given
    /// ([`OutDir::open`]); `inputs` are the files the command reads.
    pub fn out_dir(&self, command: &str, inputs: &[&Path]) -> Result<Option<OutDir>> {
        self.out
            .as_deref()
            .map(|d| OutDir::open(d, command, self.force, inputs))
            .transpose()
    }
}
