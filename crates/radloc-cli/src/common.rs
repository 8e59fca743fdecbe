//! Options shared by the subcommands (interface.md).

use anyhow::{Context, Result};
use radloc_core::Scenario;
use std::path::PathBuf;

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
}

impl RunArgs {
    /// Creates the output directory, if one was given.
    pub fn out_dir(&self) -> Result<Option<PathBuf>> {
        if let Some(d) = &self.out {
            std::fs::create_dir_all(d)
                .with_context(|| format!("cannot create the output directory {}", d.display()))?;
        }
        Ok(self.out.clone())
    }
}
