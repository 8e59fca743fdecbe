//! `radloc`: active localization of multiple radiation sources with a
//! particle filter (Lazna & Zalud). See `radloc --help`.

/// `println!` that returns a closed stdout (e.g. `radloc ... | head`) as an
/// error instead of panicking; `main` then exits quietly.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout(), $($arg)*).map_err(anyhow::Error::from)?
    }};
}

/// `print!` counterpart of [`outln`].
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout(), $($arg)*).map_err(anyhow::Error::from)?
    }};
}

mod cmd_docs;
mod cmd_localize;
mod cmd_online;
mod cmd_scenario;
mod cmd_sim_robot;
mod cmd_study;
mod cmd_survey;
mod common;
mod figures;
mod outdir;
mod output;

use clap::{CommandFactory, Parser, Subcommand};
use std::process::ExitCode;

/// "AVX2" when the filter's kernels were compiled for AVX2 (the default
/// x86-64 build), else "without AVX2".
#[cfg(target_feature = "avx2")]
macro_rules! simd_build {
    () => {
        "AVX2"
    };
}
#[cfg(not(target_feature = "avx2"))]
macro_rules! simd_build {
    () => {
        "without AVX2"
    };
}

/// `radloc --version`: the version, the commit it was built from (from
/// build.rs; "unknown" without git) and the SIMD build.
const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (commit ",
    env!("RADLOC_COMMIT"),
    ", ",
    simd_build!(),
    ")"
);

/// Find radioactive sources with a robot: a regularized particle filter
/// and an information-driven planner (Lazna & Zalud), with the systematic
/// survey, a simulator, Monte Carlo studies and a live mode.
#[derive(Parser)]
#[command(name = "radloc", version = VERSION, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate one survey on a scenario and localize the sources (the main job).
    Survey(cmd_survey::Args),
    /// Run the particle filter over recorded measurements (offline).
    Localize(cmd_localize::Args),
    /// Monte Carlo study over many simulated surveys: the paper's Table 2.
    Study(cmd_study::Args),
    /// Check a scenario file and describe it (area, free cells, sources).
    Scenario(cmd_scenario::Args),
    /// Live mode for a robot: measurements in, motion commands and estimates out (JSON lines).
    Online(cmd_online::Args),
    /// Play a simulated robot against `radloc online --listen` (the whole loop over TCP).
    SimRobot(cmd_sim_robot::Args),
    /// Print the shell completion script for bash, zsh, fish, elvish or powershell.
    Completions(cmd_docs::CompletionsArgs),
    /// Print the manual page (roff), or write one page per command with --out DIR.
    Man(cmd_docs::ManArgs),
}

/// A command-line error as one line, like every other error: clap's first
/// line with its tips appended (help and version are printed as clap does).
fn parse_args() -> Result<Cli, ExitCode> {
    use clap::error::ErrorKind;
    match Cli::try_parse() {
        Ok(cli) => Ok(cli),
        Err(e)
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) =>
        {
            let _ = e.print();
            Err(ExitCode::from(if e.use_stderr() { 2 } else { 0 }))
        }
        Err(e) => {
            eprintln!("radloc: error: {}", one_line(&e.to_string()));
            Err(ExitCode::from(2))
        }
    }
}

/// clap's message without the usage block: the first line, the details
/// below it (missing arguments, possible values), its tips, and a pointer
/// to `--help`.
fn one_line(text: &str) -> String {
    let mut lines = text
        .lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .filter(|l| !l.is_empty());
    let first = lines.next().unwrap_or("invalid arguments");
    let mut out = first.trim_start_matches("error:").trim().to_string();
    for l in lines {
        match l.strip_prefix("tip:") {
            Some(tip) => {
                out.push_str("; ");
                out.push_str(tip.trim());
            }
            None => {
                out.push(' ');
                out.push_str(l);
            }
        }
    }
    out.push_str(" (see --help)");
    out
}

fn main() -> ExitCode {
    let cli = match parse_args() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    let result = match cli.command {
        Command::Survey(a) => cmd_survey::run(a),
        Command::Localize(a) => cmd_localize::run(a),
        Command::Study(a) => cmd_study::run(a),
        Command::Scenario(a) => cmd_scenario::run(a),
        Command::Online(a) => cmd_online::run(a),
        Command::SimRobot(a) => cmd_sim_robot::run(a),
        Command::Completions(a) => cmd_docs::completions(a, Cli::command()),
        Command::Man(a) => cmd_docs::man(a, Cli::command()),
    };
    match result {
        Ok(code) => code,
        Err(e) if broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("radloc: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// Whether the error is stdout closed by the reader.
fn broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
