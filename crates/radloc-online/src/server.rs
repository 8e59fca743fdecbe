//! The drivers of a [`Session`]: request lines from a reader (stdin) or
//! from a TCP connection, replies back, every line recorded when asked.
//!
//! * [`Server::serve_lines`]: one reader, one writer. End of input writes
//!   the summary line and ends.
//! * [`Server::serve_tcp`]: one robot per process. Connections are taken
//!   one at a time; a new connection takes over from the current one (a
//!   robot reconnecting after a network drop, whose old connection may
//!   still look open here), which is told so and closed. A connection that
//!   closes leaves the session as it is, waiting for the robot to
//!   reconnect; a `stop` request ends it.
//!
//! Nothing is printed: what happens is reported to the caller's
//! [`ServerEvent`] sink.

use crate::protocol::{ErrorReply, MAX_LINE_BYTES, Reply};
use crate::record::{
    Entry, Record, RecordError, Recorder, ReplayReport, is_unstarted, read_record, replay,
};
use crate::session::{Handled, Response, Session};
use std::fmt;
use std::io::{BufRead, BufReader, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use thiserror::Error;

/// A server failed (the input could not be read, the record not written).
/// Bad request lines are never errors: they are answered.
#[derive(Debug, Error)]
pub enum ServerError {
    // The cause is the `source()` (a closed stdout is recognised by it),
    // so it is not repeated here.
    #[error("{what}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Record(#[from] RecordError),
}

fn io(what: &str) -> impl FnOnce(std::io::Error) -> ServerError + '_ {
    move |source| ServerError::Io {
        what: what.into(),
        source,
    }
}

/// How a server ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// A `stop` request.
    Stopped,
    /// End of input (line mode only).
    EndOfInput,
}

/// What a server reports as it runs.
#[derive(Debug, Clone)]
pub enum ServerEvent {
    Connected(SocketAddr),
    /// The connection closed; the session waits for the next one.
    Disconnected(SocketAddr),
    /// A new connection took over from this one.
    Superseded(SocketAddr),
    /// A measurement outside the free region (the warning sent).
    Warning(String),
    /// A line refused (the error sent).
    Refused(String),
    /// Accepting a connection failed (the server goes on).
    AcceptFailed(String),
}

impl fmt::Display for ServerEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ServerEvent::Connected(a) => write!(f, "robot connected from {a}"),
            ServerEvent::Disconnected(a) => {
                write!(f, "robot at {a} disconnected; waiting for it to reconnect")
            }
            ServerEvent::Superseded(a) => write!(f, "a new connection took over from {a}"),
            ServerEvent::Warning(w) => write!(f, "warning: {w}"),
            ServerEvent::Refused(e) => write!(f, "refused a line: {e}"),
            ServerEvent::AcceptFailed(e) => write!(f, "accepting a connection failed: {e}"),
        }
    }
}

/// Latencies from a measurement line received to its reply written.
#[derive(Debug, Clone, Default)]
pub struct Latencies {
    samples: Vec<Duration>,
}

/// Order statistics of [`Latencies`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatencySummary {
    pub count: usize,
    pub median: Duration,
    pub p90: Duration,
    pub p99: Duration,
    pub max: Duration,
}

impl Latencies {
    pub fn push(&mut self, d: Duration) {
        self.samples.push(d);
    }

    pub fn samples(&self) -> &[Duration] {
        &self.samples
    }

    /// Nearest-rank order statistics; None without samples.
    pub fn summary(&self) -> Option<LatencySummary> {
        if self.samples.is_empty() {
            return None;
        }
        let mut s = self.samples.clone();
        s.sort();
        let at = |q: f64| s[((q * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1];
        Some(LatencySummary {
            count: s.len(),
            median: at(0.5),
            p90: at(0.9),
            p99: at(0.99),
            max: s[s.len() - 1],
        })
    }
}

/// One line read by [`read_bounded_line`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineRead {
    /// A line (without its newline) is in the buffer.
    Line,
    /// A line longer than the limit was read and discarded (its length).
    TooLong(usize),
    Eof,
}

/// Reads one `\n`-terminated line into `buf` (cleared first), keeping at
/// most `max` bytes: a longer line is consumed up to its newline and
/// reported as [`LineRead::TooLong`] (the buffer left empty). A last line without a newline counts.
pub fn read_bounded_line<R: BufRead + ?Sized>(
    r: &mut R,
    buf: &mut Vec<u8>,
    max: usize,
) -> std::io::Result<LineRead> {
    buf.clear();
    let mut len = 0usize;
    let mut any = false;
    loop {
        let chunk = match r.fill_buf() {
            Ok(c) => c,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if chunk.is_empty() {
            return Ok(match (any, len > max) {
                (false, _) => LineRead::Eof,
                (true, true) => {
                    buf.clear();
                    LineRead::TooLong(len)
                }
                (true, false) => LineRead::Line,
            });
        }
        any = true;
        let (part, found) = match chunk.iter().position(|&b| b == b'\n') {
            Some(i) => (&chunk[..i], Some(i + 1)),
            None => (chunk, None),
        };
        if len + part.len() <= max {
            buf.extend_from_slice(part);
        }
        len += part.len();
        let used = found.unwrap_or(chunk.len());
        r.consume(used);
        if found.is_some() {
            if len > max {
                buf.clear();
                return Ok(LineRead::TooLong(len));
            }
            return Ok(LineRead::Line);
        }
    }
}

/// A session with its record (module docs).
pub struct Server {
    session: Session,
    recorder: Option<Recorder>,
    latencies: Latencies,
    events: Box<dyn FnMut(ServerEvent) + Send>,
}

impl Server {
    /// A server that records nothing.
    pub fn new(session: Session) -> Self {
        Self {
            session,
            recorder: None,
            latencies: Latencies::default(),
            events: Box::new(|_| {}),
        }
    }

    /// A server that starts a new record at `path` (refused if the file
    /// exists and is not empty); `sync`: sync the file to the disk after
    /// every line.
    pub fn recording(session: Session, path: &Path, sync: bool) -> Result<Self, ServerError> {
        let recorder = Recorder::create(path, session.header(), sync)?;
        Ok(Self {
            recorder: Some(recorder),
            ..Self::new(session)
        })
    }

    /// Rebuilds `session` (fresh, with the record's scenario and seed) from
    /// the record at `path` and continues recording to it. A record that
    /// holds no session yet (a crash while it was created) is started
    /// afresh.
    pub fn resume(
        mut session: Session,
        path: &Path,
        sync: bool,
    ) -> Result<(Self, ReplayReport), ServerError> {
        if is_unstarted(path, session.header())? {
            let torn_tail = std::fs::metadata(path).is_ok_and(|m| m.len() > 0);
            let recorder = Recorder::start(path, session.header(), sync)?;
            let report = ReplayReport {
                lines: 0,
                checked: 0,
                unanswered: None,
                torn_tail,
                restarted: true,
            };
            return Ok((
                Self {
                    recorder: Some(recorder),
                    ..Self::new(session)
                },
                report,
            ));
        }
        let record: Record = read_record(path)?;
        let report = replay(&mut session, &record)?;
        let mut recorder = Recorder::append(path, record.complete_bytes, sync)?;
        if let Some(reply) = &report.unanswered {
            recorder.write_out(reply)?;
        }
        recorder.write(&Entry::Event(format!(
            "resumed after {} lines, {} measurements used",
            report.lines,
            session.iterations()
        )))?;
        Ok((
            Self {
                recorder: Some(recorder),
                ..Self::new(session)
            },
            report,
        ))
    }

    /// Where events go (default: nowhere).
    pub fn with_events(mut self, sink: impl FnMut(ServerEvent) + Send + 'static) -> Self {
        self.events = Box::new(sink);
        self
    }

    pub fn session(&self) -> &Session {
        &self.session
    }

    pub fn into_session(self) -> Session {
        self.session
    }

    /// Latencies of the measurement lines used so far.
    pub fn latencies(&self) -> &Latencies {
        &self.latencies
    }

    fn record(&mut self, e: &Entry) -> Result<(), ServerError> {
        if let Some(r) = &mut self.recorder {
            r.write(e)?;
        }
        Ok(())
    }

    fn record_out(&mut self, line: &str) -> Result<(), ServerError> {
        if let Some(r) = &mut self.recorder {
            r.write_out(line)?;
        }
        Ok(())
    }

    /// Handles one raw line (its bytes, without the newline): records it,
    /// answers it, records the reply. None for a blank line (no reply).
    pub fn on_line(&mut self, raw: &[u8]) -> Result<Option<Response>, ServerError> {
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        if raw.iter().all(u8::is_ascii_whitespace) {
            return Ok(None);
        }
        let r = match std::str::from_utf8(raw) {
            Ok(text) => {
                self.record(&Entry::In(text.to_string()))?;
                self.session.handle_line(text)
            }
            Err(_) => self.refuse("not UTF-8 text".into())?,
        };
        self.record_out(&r.line)?;
        self.report(&r);
        Ok(Some(r))
    }

    /// Answers a line too long to keep (its length in bytes).
    pub fn on_too_long(&mut self, len: usize) -> Result<Response, ServerError> {
        let r = self.refuse(format!(
            "line too long: {len} bytes (at most {MAX_LINE_BYTES})"
        ))?;
        self.record_out(&r.line)?;
        self.report(&r);
        Ok(r)
    }

    fn refuse(&mut self, why: String) -> Result<Response, ServerError> {
        self.record(&Entry::Skipped(why.clone()))?;
        Ok(Response {
            line: Reply::Error(ErrorReply { error: why }).to_line(),
            handled: Handled::Rejected,
        })
    }

    fn report(&mut self, r: &Response) {
        let key = match r.handled {
            Handled::Rejected => "error",
            Handled::Outside => "warning",
            _ => return,
        };
        let msg = serde_json::from_str::<serde_json::Value>(&r.line)
            .ok()
            .and_then(|v| v.get(key).and_then(|m| m.as_str()).map(str::to_string))
            .unwrap_or_default();
        (self.events)(if key == "error" {
            ServerEvent::Refused(msg)
        } else {
            ServerEvent::Warning(msg)
        });
    }

    /// The summary line sent at the end of input (recorded).
    pub fn final_summary(&mut self) -> Result<String, ServerError> {
        let line = Reply::Summary(Box::new(self.session.summary())).to_line();
        self.record(&Entry::Event("end of input".into()))?;
        self.record_out(&line)?;
        Ok(line)
    }

    fn note(&mut self, r: &Response, received: Instant) {
        if r.handled == Handled::Stepped {
            self.latencies.push(received.elapsed());
        }
    }

    /// Serves request lines from `input`, replies to `output` (each flushed),
    /// until a `stop` or the end of input (then the summary line).
    pub fn serve_lines<R: BufRead, W: Write>(
        &mut self,
        mut input: R,
        mut output: W,
    ) -> Result<End, ServerError> {
        let mut buf = Vec::new();
        loop {
            let read = read_bounded_line(&mut input, &mut buf, MAX_LINE_BYTES)
                .map_err(io("cannot read the input"))?;
            let received = Instant::now();
            let r = match read {
                LineRead::Eof => {
                    let line = self.final_summary()?;
                    write_line(&mut output, &line).map_err(io("cannot write the output"))?;
                    return Ok(End::EndOfInput);
                }
                LineRead::TooLong(n) => self.on_too_long(n)?,
                LineRead::Line => match self.on_line(&buf)? {
                    Some(r) => r,
                    None => continue,
                },
            };
            write_line(&mut output, &r.line).map_err(io("cannot write the output"))?;
            self.note(&r, received);
            if r.stop() {
                return Ok(End::Stopped);
            }
        }
    }

    /// Serves robots connecting to `listener` until a `stop` (module docs).
    pub fn serve_tcp(&mut self, listener: TcpListener) -> Result<End, ServerError> {
        let addr = listener
            .local_addr()
            .map_err(io("cannot read the listening address"))?;
        let (tx, rx) = mpsc::channel::<Ev>();
        let closing = Arc::new(AtomicBool::new(false));
        {
            let tx = tx.clone();
            let closing = closing.clone();
            std::thread::spawn(move || accept_loop(listener, tx, closing));
        }
        drop(tx);
        let mut current: Option<(u64, TcpStream, SocketAddr)> = None;
        let result = loop {
            let Ok(ev) = rx.recv() else {
                break Err(ServerError::Io {
                    what: "the listener".into(),
                    source: std::io::Error::other("stopped accepting connections"),
                });
            };
            match ev {
                Ev::Conn(id, stream, peer) => {
                    if let Some((_, old, old_peer)) = current.take() {
                        let line = Reply::Error(ErrorReply {
                            error: "another connection took over this session".into(),
                        })
                        .to_line();
                        let _ = write_line(&mut &old, &line);
                        let _ = old.shutdown(Shutdown::Both);
                        self.record(&Entry::Event(format!("superseded {old_peer}")))?;
                        (self.events)(ServerEvent::Superseded(old_peer));
                    }
                    self.record(&Entry::Event(format!("connected {peer}")))?;
                    (self.events)(ServerEvent::Connected(peer));
                    current = Some((id, stream, peer));
                }
                Ev::AcceptFailed(e) => (self.events)(ServerEvent::AcceptFailed(e)),
                Ev::Closed(id) => {
                    if let Some((cid, _, peer)) = &current
                        && *cid == id
                    {
                        let peer = *peer;
                        current = None;
                        self.record(&Entry::Event(format!("disconnected {peer}")))?;
                        (self.events)(ServerEvent::Disconnected(peer));
                    }
                }
                Ev::Line(id, read, bytes, received) => {
                    let Some((cid, _, _)) = &current else {
                        continue;
                    };
                    if *cid != id {
                        continue;
                    }
                    let r = match read {
                        LineRead::TooLong(n) => self.on_too_long(n)?,
                        _ => match self.on_line(&bytes)? {
                            Some(r) => r,
                            None => continue,
                        },
                    };
                    let (_, stream, _) = current.as_ref().expect("checked above");
                    let sent = write_line(&mut &*stream, &r.line);
                    self.note(&r, received);
                    if r.stop() {
                        let _ = stream.shutdown(Shutdown::Both);
                        break Ok(End::Stopped);
                    }
                    if sent.is_err() {
                        // The reader sees the broken connection and reports
                        // it closed; the robot resends after reconnecting.
                        let _ = stream.shutdown(Shutdown::Both);
                    }
                }
            }
        };
        closing.store(true, Ordering::SeqCst);
        if let Some((_, s, _)) = current {
            let _ = s.shutdown(Shutdown::Both);
        }
        // Wake the accept loop so that it sees `closing` and ends.
        let wake = match addr {
            SocketAddr::V4(a) if a.ip().is_unspecified() => {
                SocketAddr::from(([127, 0, 0, 1], a.port()))
            }
            SocketAddr::V6(a) if a.ip().is_unspecified() => {
                SocketAddr::from((std::net::Ipv6Addr::LOCALHOST, a.port()))
            }
            a => a,
        };
        let _ = TcpStream::connect_timeout(&wake, Duration::from_secs(1));
        result
    }
}

fn write_line<W: Write>(w: &mut W, line: &str) -> std::io::Result<()> {
    let mut b = Vec::with_capacity(line.len() + 1);
    b.extend_from_slice(line.as_bytes());
    b.push(b'\n');
    w.write_all(&b)?;
    w.flush()
}

enum Ev {
    Conn(u64, TcpStream, SocketAddr),
    Line(u64, LineRead, Vec<u8>, Instant),
    Closed(u64),
    AcceptFailed(String),
}

fn accept_loop(listener: TcpListener, tx: mpsc::Sender<Ev>, closing: Arc<AtomicBool>) {
    let mut id = 0u64;
    for conn in listener.incoming() {
        if closing.load(Ordering::SeqCst) {
            return;
        }
        let stream = match conn {
            Ok(s) => s,
            Err(e) => {
                // Back off briefly (e.g. out of file descriptors) and go on.
                if tx.send(Ev::AcceptFailed(e.to_string())).is_err() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(50));
                continue;
            }
        };
        id += 1;
        let _ = stream.set_nodelay(true);
        let Ok(peer) = stream.peer_addr() else {
            continue;
        };
        let Ok(reader) = stream.try_clone() else {
            continue;
        };
        if tx.send(Ev::Conn(id, stream, peer)).is_err() {
            return;
        }
        let tx = tx.clone();
        let cid = id;
        std::thread::spawn(move || {
            let mut r = BufReader::new(reader);
            let mut buf = Vec::new();
            loop {
                match read_bounded_line(&mut r, &mut buf, MAX_LINE_BYTES) {
                    Ok(LineRead::Eof) | Err(_) => {
                        let _ = tx.send(Ev::Closed(cid));
                        return;
                    }
                    Ok(read) => {
                        let line = std::mem::take(&mut buf);
                        if tx.send(Ev::Line(cid, read, line, Instant::now())).is_err() {
                            return;
                        }
                    }
                }
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(input: &[u8], max: usize) -> Vec<(LineRead, Vec<u8>)> {
        let mut r = std::io::BufReader::with_capacity(4, input);
        let mut out = Vec::new();
        let mut buf = Vec::new();
        loop {
            let l = read_bounded_line(&mut r, &mut buf, max).unwrap();
            if l == LineRead::Eof {
                return out;
            }
            out.push((l, buf.clone()));
        }
    }

    #[test]
    fn bounded_lines() {
        let got = lines(b"ab\n0123456789\n\nxyz", 5);
        assert_eq!(
            got,
            vec![
                (LineRead::Line, b"ab".to_vec()),
                (LineRead::TooLong(10), vec![]),
                (LineRead::Line, vec![]),
                (LineRead::Line, b"xyz".to_vec()),
            ]
        );
        assert_eq!(lines(b"", 5), vec![]);
        assert_eq!(
            lines(b"abcdefgh", 5),
            vec![(LineRead::TooLong(8), b"".to_vec())]
        );
    }

    #[test]
    fn latency_order_statistics() {
        let mut l = Latencies::default();
        assert!(l.summary().is_none());
        for ms in [5, 1, 3, 2, 4] {
            l.push(Duration::from_millis(ms));
        }
        let s = l.summary().unwrap();
        assert_eq!(
            (s.count, s.median, s.max),
            (5, Duration::from_millis(3), Duration::from_millis(5))
        );
    }
}
