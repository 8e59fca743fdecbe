//! A simulated robot on the other end of the protocol: the simulator's
//! site and robot, talking to `radloc online` over a [`Link`] (a TCP
//! connection, or a child's stdin/stdout).
//!
//! It does exactly what one iteration of the simulated active survey does
//! ([`run_active`](radloc_sim::survey::run_active)): the same start pose
//! ([`start_of`]), the reading at the current pose from the same detector
//! noise stream, then the motion along the exact arc with the command
//! received. With the same scenario and seed, the trajectory and the
//! estimate equal those of `radloc survey`, bit for bit.

use crate::protocol::{CommandReply, Reply, measurement_line};
use radloc_core::geometry::Region;
use radloc_core::math::{Pose, Real};
use radloc_core::measurement::Measurement;
use radloc_core::rng::{RadRng, Stream};
use radloc_core::scenario::Scenario;
use radloc_planner::kinematics::{arc, arc_points};
use radloc_sim::site::SimulatedSite;
use radloc_sim::summary::Summary;
use radloc_sim::survey::{ActiveOptions, iteration_cap, start_of};
use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};
use thiserror::Error;

/// A request-reply channel to a server.
pub trait Link {
    /// Sends one request line (without newline) and returns the reply line.
    fn exchange(&mut self, line: &str) -> std::io::Result<String>;
}

fn send_and_receive<R: BufRead, W: Write>(
    r: &mut R,
    w: &mut W,
    line: &str,
) -> std::io::Result<String> {
    let mut b = Vec::with_capacity(line.len() + 1);
    b.extend_from_slice(line.as_bytes());
    b.push(b'\n');
    w.write_all(&b)?;
    w.flush()?;
    let mut reply = String::new();
    loop {
        reply.clear();
        if r.read_line(&mut reply)? == 0 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                "the server closed the connection",
            ));
        }
        if !reply.trim().is_empty() {
            return Ok(reply.trim_end().to_string());
        }
    }
}

/// A link over a reader and a writer (e.g. a child process's stdout and
/// stdin).
pub struct StreamLink<R, W> {
    reader: R,
    writer: W,
}

impl<R: BufRead, W: Write> StreamLink<R, W> {
    pub fn new(reader: R, writer: W) -> Self {
        Self { reader, writer }
    }

    pub fn reader_mut(&mut self) -> &mut R {
        &mut self.reader
    }

    pub fn writer_mut(&mut self) -> &mut W {
        &mut self.writer
    }
}

impl<R: BufRead, W: Write> Link for StreamLink<R, W> {
    fn exchange(&mut self, line: &str) -> std::io::Result<String> {
        send_and_receive(&mut self.reader, &mut self.writer, line)
    }
}

/// A TCP link that reconnects: when the connection fails before a reply
/// arrives, it connects again (every 20 ms, for up to `retry`) and resends
/// the same line; the server answers a repeated measurement with the reply
/// it gave (or would have given) the first time.
pub struct TcpLink {
    addr: String,
    conn: Option<(BufReader<TcpStream>, TcpStream)>,
    retry: Duration,
    reconnects: usize,
}

impl TcpLink {
    /// Connects to `addr` (retrying for up to `retry`).
    pub fn connect(addr: &str, retry: Duration) -> std::io::Result<Self> {
        let mut l = Self {
            addr: addr.to_string(),
            conn: None,
            retry,
            reconnects: 0,
        };
        l.open(Instant::now() + retry)?;
        Ok(l)
    }

    /// Drops the connection; the next exchange connects to `addr`.
    pub fn redirect(&mut self, addr: &str) {
        self.addr = addr.to_string();
        self.conn = None;
    }

    /// Times a connection was made again after a failure.
    pub fn reconnects(&self) -> usize {
        self.reconnects
    }

    fn open(&mut self, deadline: Instant) -> std::io::Result<()> {
        loop {
            match TcpStream::connect(&self.addr) {
                Ok(s) => {
                    s.set_nodelay(true)?;
                    let r = BufReader::new(s.try_clone()?);
                    self.conn = Some((r, s));
                    return Ok(());
                }
                Err(e) if Instant::now() >= deadline => return Err(e),
                Err(_) => std::thread::sleep(Duration::from_millis(20)),
            }
        }
    }
}

impl Link for TcpLink {
    fn exchange(&mut self, line: &str) -> std::io::Result<String> {
        let mut deadline = None;
        loop {
            if self.conn.is_none() {
                let d = *deadline.get_or_insert_with(|| Instant::now() + self.retry);
                self.open(d)?;
            }
            let (r, w) = self.conn.as_mut().expect("connected");
            match send_and_receive(r, w, line) {
                Ok(reply) => return Ok(reply),
                Err(e) => {
                    self.conn = None;
                    let d = *deadline.get_or_insert_with(|| Instant::now() + self.retry);
                    if Instant::now() >= d {
                        return Err(e);
                    }
                    self.reconnects += 1;
                }
            }
        }
    }
}

/// The simulated robot failed.
#[derive(Debug, Error)]
pub enum RobotError {
    #[error("connection")]
    Io(#[from] std::io::Error),
    /// The server refused a request.
    #[error("the server answered with an error: {0}")]
    Refused(String),
    /// The server's reply was not what the protocol promises.
    #[error("unexpected reply: {0}")]
    Protocol(String),
}

/// The simulated robot (module docs).
pub struct SimRobot {
    site: SimulatedSite,
    noise: RadRng,
    region: Region,
    pose: Pose,
    start_vertex: Option<usize>,
    dt: Real,
    path_step: Real,
    cap: usize,
    iteration: usize,
    pending: Option<Measurement>,
    measurements: Vec<Measurement>,
    trajectory: Vec<Pose>,
    violations: usize,
    finished: bool,
    round_trips: Vec<Duration>,
}

impl SimRobot {
    /// The robot of the active survey of `scenario` with `opts` (seed,
    /// start vertex, the no-source mode).
    pub fn new(scenario: &Scenario, opts: &ActiveOptions) -> Self {
        let (pose, start_vertex) = start_of(scenario, opts);
        Self {
            site: SimulatedSite::new(scenario, opts.no_sources),
            noise: opts.seed.rng(if opts.no_sources {
                Stream::NoSource
            } else {
                Stream::Detector
            }),
            region: scenario.region.clone(),
            pose,
            start_vertex,
            dt: scenario.detector.sample_period,
            path_step: scenario.planner.path_check_step,
            cap: iteration_cap(scenario),
            iteration: 0,
            pending: None,
            measurements: Vec::new(),
            trajectory: Vec::new(),
            violations: 0,
            finished: false,
            round_trips: Vec::new(),
        }
    }

    pub fn pose(&self) -> Pose {
        self.pose
    }

    pub fn start_vertex(&self) -> Option<usize> {
        self.start_vertex
    }

    /// The survey is over (the server said `done`, or the cap was reached).
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// The measurements taken and answered, in order.
    pub fn measurements(&self) -> &[Measurement] {
        &self.measurements
    }

    /// The poses of those measurements.
    pub fn trajectory(&self) -> &[Pose] {
        &self.trajectory
    }

    /// Commands whose path left the free region (must be 0).
    pub fn safety_violations(&self) -> usize {
        self.violations
    }

    /// Round-trip times of the measurement exchanges (request written to
    /// reply read, as the robot sees them).
    pub fn round_trips(&self) -> &[Duration] {
        &self.round_trips
    }

    /// One iteration: measure at the current pose (once: a failed exchange
    /// is retried with the same reading), send, receive the command and
    /// drive it for one sample period. Returns the reply.
    pub fn step(&mut self, link: &mut dyn Link) -> Result<CommandReply, RobotError> {
        if self.finished {
            return Err(RobotError::Protocol("the survey is over".into()));
        }
        let z = match self.pending {
            Some(z) => z,
            None => {
                let cps = self.site.reading(self.pose.position(), &mut self.noise);
                let z = Measurement {
                    t: self.iteration as Real * self.dt,
                    x: self.pose.x,
                    y: self.pose.y,
                    heading: Some(self.pose.heading),
                    cps,
                };
                self.pending = Some(z);
                z
            }
        };
        let t0 = Instant::now();
        let line = link.exchange(&measurement_line(&z))?;
        self.round_trips.push(t0.elapsed());
        let reply = match Reply::parse(&line) {
            Ok(Reply::Command(c)) => c,
            Ok(Reply::Error(e)) => return Err(RobotError::Refused(e.error)),
            Ok(_) | Err(_) => return Err(RobotError::Protocol(line)),
        };
        if reply.t != z.t {
            return Err(RobotError::Protocol(format!(
                "a reply for t = {} while waiting for t = {}",
                reply.t, z.t
            )));
        }
        self.pending = None;
        if reply.warning.is_none() {
            self.measurements.push(z);
            self.trajectory.push(self.pose);
        }
        if reply.done {
            self.finished = true;
            return Ok(reply);
        }
        let (v, omega) = (reply.command.v, reply.command.omega);
        if !self
            .region
            .path_is_free(&arc_points(self.pose, v, omega, self.dt, self.path_step))
        {
            self.violations += 1;
        }
        self.pose = arc(self.pose, v, omega, self.dt);
        self.iteration += 1;
        if self.iteration >= self.cap {
            self.finished = true;
        }
        Ok(reply)
    }

    /// Sends `{"type": "stop"}` and returns the session's summary.
    pub fn stop(&mut self, link: &mut dyn Link) -> Result<Summary, RobotError> {
        let line = link.exchange(r#"{"type":"stop"}"#)?;
        match Reply::parse(&line) {
            Ok(Reply::Summary(s)) => Ok(*s),
            Ok(Reply::Error(e)) => Err(RobotError::Refused(e.error)),
            _ => Err(RobotError::Protocol(line)),
        }
    }

    /// Steps until the survey is over, then stops the server and returns
    /// its summary.
    pub fn run(&mut self, link: &mut dyn Link) -> Result<Summary, RobotError> {
        while !self.finished {
            self.step(link)?;
        }
        self.stop(link)
    }
}
