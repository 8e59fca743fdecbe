//! `radloc online`: live mode for a robot (interface.md, "Online mode";
//! docs/online.md). JSON lines in (measurements, queries, stop), one reply
//! line out per request, over stdin/stdout or one TCP connection at a time.

use crate::common::{RunArgs, ScenarioArgs};
use crate::output::{print_summary, write_files};
use anyhow::{Context, Result, bail};
use radloc_online::server::{Latencies, Server};
use radloc_online::session::Session;
use radloc_planner::active::ActivePlanner;
use std::net::{SocketAddr, TcpListener, ToSocketAddrs};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub run: RunArgs,
    /// Serve one robot over TCP at ADDR instead of stdin/stdout; a bare
    /// port (e.g. 7878) listens on loopback (127.0.0.1) only.
    #[arg(long, value_name = "ADDR")]
    pub listen: Option<String>,
    /// Record every line received and every reply to FILE (JSON lines,
    /// flushed per line); refused if FILE exists and is not empty.
    #[arg(long, value_name = "FILE", conflicts_with = "resume")]
    pub record: Option<PathBuf>,
    /// Rebuild the session recorded in FILE (same scenario and seed), then
    /// continue it, recording to FILE.
    #[arg(long, value_name = "FILE")]
    pub resume: Option<PathBuf>,
    /// Sync the record to the disk after every line (survives a power
    /// loss; slower on slow storage).
    #[arg(long)]
    pub fsync: bool,
}

/// `ADDR`, or a bare port on loopback; `flag` (`--listen`, `--connect`)
/// names the option in errors.
pub fn listen_addr(flag: &str, s: &str) -> Result<SocketAddr> {
    let s = s.trim();
    if let Ok(port) = s.trim_start_matches(':').parse::<u16>() {
        return Ok(SocketAddr::from(([127, 0, 0, 1], port)));
    }
    s.to_socket_addrs()
        .with_context(|| format!("{flag} {s}: not an address (expected HOST:PORT or a port)"))?
        .next()
        .with_context(|| format!("{flag} {s}: the name resolves to no address"))
}

fn ms(l: &Latencies) -> Option<String> {
    let s = l.summary()?;
    let f = |d: std::time::Duration| format!("{:.2} ms", d.as_secs_f64() * 1e3);
    Some(format!(
        "{} measurement lines, reply latency median {}, p99 {}, max {}",
        s.count,
        f(s.median),
        f(s.p99),
        f(s.max)
    ))
}

pub fn run(a: Args) -> Result<ExitCode> {
    if a.fsync && a.record.is_none() && a.resume.is_none() {
        bail!("--fsync needs --record FILE or --resume FILE");
    }
    let scenario = a.scenario.load()?;
    let mut inputs = a.scenario.inputs();
    inputs.extend(a.record.as_deref());
    inputs.extend(a.resume.as_deref());
    let out = a.run.out_dir("online", &inputs)?;
    let session = Session::new(
        &scenario,
        a.run.seed,
        Box::new(ActivePlanner::from_params(&scenario.planner)),
    );
    let server = match (&a.record, &a.resume) {
        (Some(p), _) => Server::recording(session, p, a.fsync)?,
        (None, Some(p)) => {
            let (server, report) = Server::resume(session, p, a.fsync)?;
            if report.restarted {
                eprintln!(
                    "radloc online: resumed {}: it held no session yet (a crash while it was created); started it afresh",
                    p.display()
                );
            } else {
                eprintln!(
                    "radloc online: resumed {}: {} lines replayed ({} replies checked), {} measurements used{}",
                    p.display(),
                    report.lines,
                    report.checked,
                    server.session().iterations(),
                    if report.torn_tail {
                        "; a torn last line was dropped"
                    } else {
                        ""
                    }
                );
            }
            server
        }
        (None, None) => Server::new(session),
    };
    let mut server = server.with_events(|e| eprintln!("radloc online: {e}"));
    match &a.listen {
        Some(addr) => {
            let addr = listen_addr("--listen", addr)?;
            let listener =
                TcpListener::bind(addr).with_context(|| format!("cannot listen on {addr}"))?;
            let local = listener.local_addr()?;
            if !local.ip().is_loopback() {
                eprintln!(
                    "radloc online: warning: listening beyond loopback; the protocol has no authentication, \
                     anyone who reaches {local} can drive the robot"
                );
            }
            eprintln!("radloc online: listening on {local}");
            server.serve_tcp(listener)?;
        }
        None => {
            server.serve_lines(std::io::stdin().lock(), std::io::stdout().lock())?;
        }
    }
    if let Some(l) = ms(server.latencies()) {
        eprintln!("radloc online: {l}");
    }
    let s = server.session().summary();
    if let Some(dir) = &out {
        write_files(dir, &s, &server.session().survey_run(), true)?;
    }
    // On stdin/stdout the summary line has been sent already.
    if a.listen.is_some() {
        if a.run.json {
            outln!("{}", serde_json::to_string_pretty(&s)?);
        } else {
            print_summary(&s)?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
