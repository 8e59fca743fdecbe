//! The whole loop across a real socket: the simulated robot through the
//! server gives the simulated survey, bit for bit.

use crate::common::*;
use radloc_online::protocol::Reply;
use radloc_online::robot::{Link, SimRobot, StreamLink, TcpLink};
use radloc_online::server::{End, Server, ServerEvent};
use radloc_online::session::Session;
use std::io::{BufReader, Read};
use std::net::TcpListener;
use std::net::TcpStream;
use std::sync::mpsc;
use std::time::Duration;

/// Starts a server on 127.0.0.1:0 in a thread; returns its address and
/// the thread (which hands back the session when stopped).
pub fn spawn_server(
    make: impl FnOnce() -> Server + Send + 'static,
) -> (
    String,
    std::thread::JoinHandle<(End, Session)>,
    mpsc::Receiver<String>,
) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let (tx, rx) = mpsc::channel();
    let h = std::thread::spawn(move || {
        let mut server = make().with_events(move |e: ServerEvent| {
            let _ = tx.send(e.to_string());
        });
        let end = server.serve_tcp(listener).unwrap();
        (end, server.into_session())
    });
    (addr, h, rx)
}

#[test]
fn simulated_robot_over_tcp_equals_the_simulated_survey() {
    let s = scenario(&[]);
    let seed = 3;
    let want = offline(&s, seed);
    let s2 = s.clone();
    let (addr, server, _events) = spawn_server(move || Server::new(session(&s2, seed)));
    let mut link = TcpLink::connect(&addr, Duration::from_secs(5)).unwrap();
    let mut robot = SimRobot::new(&s, &options(seed));
    let summary = robot.run(&mut link).unwrap();
    let (end, session) = server.join().unwrap();
    assert_eq!(end, End::Stopped);
    assert_same_run(&session.survey_run(), &want);
    // The robot's own trajectory and readings are the survey's.
    assert_eq!(json(&robot.measurements()), json(&want.measurements));
    assert_eq!(robot.safety_violations(), 0);
    assert_eq!(link.reconnects(), 0);
    // The summary sent back has the survey's result.
    let w = radloc_sim::summary::Summary::of(
        &want,
        &s.name,
        &s.sources
            .iter()
            .map(|x| (x.position.x, x.position.y))
            .collect::<Vec<_>>(),
    );
    assert_eq!(summary.planner, "online");
    assert_eq!(summary.iterations, w.iterations);
    assert_eq!(json(&summary.estimated_sources), json(&w.estimated_sources));
    assert_eq!(
        summary.expected_source_count.to_bits(),
        w.expected_source_count.to_bits()
    );
    assert_eq!(json(&summary.truth), json(&w.truth));
    assert_eq!((summary.completed, summary.capped), (w.completed, w.capped));
    assert!(
        want.iterations() > 50,
        "a real survey: {}",
        want.iterations()
    );
}

#[test]
fn a_new_connection_takes_over_and_queries_do_not_disturb() {
    let s = scenario(&[]);
    let seed = 5;
    let s2 = s.clone();
    let (addr, server, events) = spawn_server(move || Server::new(session(&s2, seed)));
    let mut robot = SimRobot::new(&s, &options(seed));
    // The first connection: a plain one, which does not reconnect.
    let raw = TcpStream::connect(&addr).unwrap();
    let mut first = StreamLink::new(BufReader::new(raw.try_clone().unwrap()), raw);
    for _ in 0..5 {
        robot.step(&mut first).unwrap();
    }
    // An estimate query over the same connection.
    let e = first.exchange(r#"{"type":"estimate"}"#).unwrap();
    match Reply::parse(&e).unwrap() {
        Reply::Estimate(e) => assert_eq!(e.iteration, 5),
        r => panic!("{r:?}"),
    }
    // The robot reconnects (its old connection still open): the new one
    // takes over, the old one is told and closed.
    let mut second = TcpLink::connect(&addr, Duration::from_secs(5)).unwrap();
    for _ in 0..5 {
        robot.step(&mut second).unwrap();
    }
    let mut rest = String::new();
    first.reader_mut().read_to_string(&mut rest).unwrap();
    assert!(rest.contains("another connection took over"), "{rest:?}");
    while !robot.finished() {
        robot.step(&mut second).unwrap();
    }
    robot.stop(&mut second).unwrap();
    let (_, session) = server.join().unwrap();
    assert_same_run(&session.survey_run(), &offline(&s, seed));
    let ev: Vec<String> = events.try_iter().collect();
    assert!(ev.iter().any(|e| e.contains("took over")), "{ev:?}");
}
