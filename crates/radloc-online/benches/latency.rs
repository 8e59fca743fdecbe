//! Latency of the live mode: from a measurement line received to its reply
//! written, at the scenario's N (the reference site: N = 10^4), over TCP
//! on loopback with the simulated robot on the other end. A timing
//! harness, not a test: it prints order statistics and asserts nothing.
//!
//!     cargo bench -p radloc-online --bench latency
//!     cargo bench -p radloc-online --bench latency -- --seeds 5 --set filter.particles=20000

use radloc_core::Scenario;
use radloc_online::robot::{SimRobot, TcpLink};
use radloc_online::server::{Latencies, Server};
use radloc_online::session::Session;
use radloc_sim::survey::{ActiveOptions, RunSeed};
use std::net::TcpListener;
use std::time::Duration;

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut seeds = 3u64;
    let mut set = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--seeds" => seeds = it.next().and_then(|s| s.parse().ok()).expect("--seeds N"),
            "--set" => set.push(it.next().expect("--set KEY=VALUE").clone()),
            _ => {} // `cargo bench` passes --bench
        }
    }
    let scenario = Scenario::load(None, &set).expect("scenario");
    println!(
        "live-mode latency: {} with N = {}, {} survey(s) over TCP on loopback",
        scenario.name, scenario.filter.particles, seeds
    );
    let mut server_side = Latencies::default();
    let mut round_trip = Latencies::default();
    for seed in 1..=seeds {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap().to_string();
        let s2 = scenario.clone();
        let server = std::thread::spawn(move || {
            let planner = Box::new(radloc_planner::active::ActivePlanner::new());
            let mut server = Server::new(Session::new(&s2, seed, planner));
            server.serve_tcp(listener).unwrap();
            server.latencies().clone()
        });
        let opts = ActiveOptions {
            seed: RunSeed { seed, run: 0 },
            no_sources: false,
            start_vertex: None,
        };
        let mut robot = SimRobot::new(&scenario, &opts);
        let mut link = TcpLink::connect(&addr, Duration::from_secs(5)).unwrap();
        let summary = robot.run(&mut link).unwrap();
        let l = server.join().unwrap();
        let s = l.summary().unwrap();
        println!(
            "  seed {seed}: {} iterations, server median {:.3} ms, p90 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            summary.iterations,
            ms(s.median),
            ms(s.p90),
            ms(s.p99),
            ms(s.max)
        );
        for &d in l.samples() {
            server_side.push(d);
        }
        for &d in robot.round_trips() {
            round_trip.push(d);
        }
    }
    for (what, l) in [
        ("line received -> reply written (server)", &server_side),
        ("round trip (robot)", &round_trip),
    ] {
        let s = l.summary().unwrap();
        println!(
            "{what}: {} lines, median {:.3} ms, p90 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            s.count,
            ms(s.median),
            ms(s.p90),
            ms(s.p99),
            ms(s.max)
        );
    }
}
