//! `radloc sim-robot`: a simulated robot playing the other end of `radloc
//! online --listen` over TCP: the simulator's site and kinematics, the
//! protocol in between. With the same scenario and seed it gives the
//! trajectory and estimate of `radloc survey`, bit for bit.

use crate::cmd_online::listen_addr;
use crate::common::{RunArgs, ScenarioArgs};
use crate::output::{print_summary, write_measurements_csv, write_summary};
use anyhow::{Context, Result, bail};
use radloc_core::num::Compact;
use radloc_online::robot::{SimRobot, TcpLink};
use radloc_online::server::Latencies;
use radloc_sim::survey::{ActiveOptions, RunSeed};
use std::process::ExitCode;
use std::time::Duration;

/// Longest `--retry` (s).
const MAX_RETRY_S: f64 = 86_400.0;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Address of `radloc online --listen` (HOST:PORT, or a port on loopback).
    #[arg(long, value_name = "ADDR")]
    pub connect: String,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub run: RunArgs,
    /// Boundary vertex to start from (default: drawn from the seed, as `radloc survey`).
    #[arg(long, value_name = "K")]
    pub start: Option<usize>,
    /// How long to keep trying to connect, and to reconnect after a lost
    /// connection (seconds, at most 86400: one day).
    #[arg(
        long,
        value_name = "SECS",
        default_value_t = 10.0,
        allow_negative_numbers = true
    )]
    pub retry: f64,
}

pub fn run(a: Args) -> Result<ExitCode> {
    let scenario = a.scenario.load()?;
    if let Some(k) = a.start {
        let n = scenario.region.boundary().len();
        if k >= n {
            bail!("--start {k}: the boundary has {n} vertices (0..{})", n - 1);
        }
    }
    if !(a.retry.is_finite() && a.retry >= 0.0) {
        bail!(
            "--retry {}: expected a non-negative number of seconds",
            Compact(a.retry)
        );
    }
    if a.retry > MAX_RETRY_S {
        bail!(
            "--retry {}: at most {MAX_RETRY_S} s (one day) of trying to connect",
            Compact(a.retry)
        );
    }
    let out = a.run.out_dir("sim-robot", &a.scenario.inputs())?;
    let addr = listen_addr("--connect", &a.connect)?.to_string();
    let opts = ActiveOptions {
        seed: RunSeed {
            seed: a.run.seed,
            run: 0,
        },
        no_sources: false,
        start_vertex: a.start,
    };
    let mut robot = SimRobot::new(&scenario, &opts);
    let mut link = TcpLink::connect(&addr, Duration::from_secs_f64(a.retry))
        .with_context(|| format!("cannot connect to {addr}"))?;
    let mut summary = robot
        .run(&mut link)
        .with_context(|| format!("the session with {addr} failed"))?;
    summary.start_vertex = robot.start_vertex();
    summary.safety_violations = summary.safety_violations.max(robot.safety_violations());
    let mut rt = Latencies::default();
    for &d in robot.round_trips() {
        rt.push(d);
    }
    if let Some(s) = rt.summary() {
        eprintln!(
            "radloc sim-robot: {} measurements, round trip median {:.2} ms, max {:.2} ms, {} reconnects",
            s.count,
            s.median.as_secs_f64() * 1e3,
            s.max.as_secs_f64() * 1e3,
            link.reconnects()
        );
    }
    if let Some(dir) = &out {
        write_summary(dir, &summary)?;
        write_measurements_csv(dir, robot.measurements())?;
    }
    if a.run.json {
        outln!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_summary(&summary)?;
        if let Some(dir) = &out {
            outln!("files      {}", dir.dir().display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
