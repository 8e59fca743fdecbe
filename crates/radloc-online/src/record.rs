//! Recorded sessions: every line received and every reply, one JSON object
//! per line, written and flushed to the operating system line by line (and
//! synced to the disk after each line with `--fsync`).
//!
//! ```text
//! {"header":{"format":"radloc-online-record","version":1,"radloc":"0.1.0","seed":1,"scenario":"reference-site","digest":"9c0f..."}}
//! {"event":"connected 127.0.0.1:50142"}
//! {"in":"{\"t\":0.0,\"x\":0.85,\"y\":0.85,\"heading\":0.61,\"cps\":512.0}"}
//! {"out":{"type":"command","t":0.0,"iteration":1,"command":{"v":0.6,"omega":0.0},...}}
//! {"skipped":"not UTF-8 text"}
//! {"out":{"type":"error","error":"not UTF-8 text"}}
//! ```
//!
//! * `header`: the first line; the seed and a digest of the scenario's
//!   parameters, so that a resume with other settings is refused.
//! * `in`: a line received, verbatim (as a JSON string), written *before*
//!   it is handled; `skipped`: a line that could not be kept verbatim (not
//!   UTF-8, too long), which changes nothing.
//! * `out`: the reply to the line before it, written before it is sent.
//! * `event`: connections, resumes, the end of input; informative only.
//!
//! A session is rebuilt by handing every `in` line to a fresh [`Session`]
//! with the same scenario and seed ([`replay`]); each reply is checked
//! against the recorded `out`, so a record that does not match the
//! settings is refused rather than silently continued. A crash can leave a
//! last line without its newline: it is dropped (and cut off the file on
//! resume), and a last `in` without its `out` is answered again. A crash
//! while the record was being created leaves it empty or with a part of
//! its header ([`is_unstarted`]): no line had been read yet, and a resume
//! starts the record afresh.
//!
//! [`crate::input`] reads the measurements a record's session used, for
//! `radloc localize`.

use crate::session::{Handled, Session};
use radloc_core::scenario::Scenario;
use radloc_sim::csv_io::CsvError;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::fs::{File, OpenOptions};
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The `format` of a record's header.
pub const RECORD_FORMAT: &str = "radloc-online-record";
/// The record format's version.
pub const RECORD_VERSION: u32 = 1;

/// A record could not be read, written or continued.
#[derive(Debug, Error)]
pub enum RecordError {
    #[error("{file}: {error}")]
    Io { file: String, error: std::io::Error },
    #[error("{file}:{line}: {message}")]
    Line {
        file: String,
        line: usize,
        message: String,
    },
    #[error("{file}: {message}")]
    File { file: String, message: String },
    #[error(transparent)]
    Csv(#[from] CsvError),
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RecordError + '_ {
    move |source| RecordError::Io {
        file: path.display().to_string(),
        error: source,
    }
}

/// The first line of a record.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    pub format: String,
    pub version: u32,
    /// The radloc version that wrote it.
    pub radloc: String,
    pub seed: u64,
    /// The scenario's name (for people).
    pub scenario: String,
    /// [`scenario_digest`] of the scenario's parameters (for the check).
    pub digest: String,
}

impl Header {
    pub fn new(seed: u64, scenario: &Scenario) -> Self {
        Self {
            format: RECORD_FORMAT.into(),
            version: RECORD_VERSION,
            radloc: env!("CARGO_PKG_VERSION").into(),
            seed,
            scenario: scenario.name.clone(),
            digest: scenario_digest(scenario),
        }
    }
}

/// One line of a record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Entry {
    Header(Header),
    In(String),
    Skipped(String),
    Out(Value),
    Event(String),
}

/// The digest of `scenario` kept in a record's header:
/// [`Scenario::digest`] (everything the session's replies depend on, not
/// the name, description or file path).
pub fn scenario_digest(s: &Scenario) -> String {
    s.digest()
}

/// Appends entries to a record, one `write` per line.
pub struct Recorder {
    file: File,
    path: PathBuf,
    sync: bool,
    buf: Vec<u8>,
}

impl Recorder {
    /// Starts a new record at `path` with `header`. An existing non-empty
    /// file is refused (continue it with `--resume`).
    pub fn create(path: &Path, header: &Header, sync: bool) -> Result<Self, RecordError> {
        if std::fs::metadata(path).is_ok_and(|m| m.len() > 0) {
            return Err(RecordError::File {
                file: path.display().to_string(),
                message:
                    "exists and is not empty: continue it with --resume, or choose another file"
                        .into(),
            });
        }
        Self::start(path, header, sync)
    }

    /// Starts a record at `path`, replacing what it holds: after
    /// [`is_unstarted`], or for a new file.
    pub fn start(path: &Path, header: &Header, sync: bool) -> Result<Self, RecordError> {
        let file = OpenOptions::new()
            .create(true)
            .truncate(true)
            .write(true)
            .open(path)
            .map_err(io_err(path))?;
        let mut r = Self {
            file,
            path: path.to_path_buf(),
            sync,
            buf: Vec::new(),
        };
        r.write(&Entry::Header(header.clone()))?;
        Ok(r)
    }

    /// Continues the record at `path`, cutting it to its first
    /// `complete_bytes` bytes (dropping a torn last line).
    pub fn append(path: &Path, complete_bytes: u64, sync: bool) -> Result<Self, RecordError> {
        let mut file = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(io_err(path))?;
        file.set_len(complete_bytes).map_err(io_err(path))?;
        file.seek(SeekFrom::End(0)).map_err(io_err(path))?;
        Ok(Self {
            file,
            path: path.to_path_buf(),
            sync,
            buf: Vec::new(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn put_line(&mut self) -> Result<(), RecordError> {
        self.buf.push(b'\n');
        let r = self.file.write_all(&self.buf).and_then(|_| {
            if self.sync {
                self.file.sync_data()
            } else {
                Ok(())
            }
        });
        self.buf.clear();
        r.map_err(io_err(&self.path))
    }

    /// Writes one entry.
    pub fn write(&mut self, e: &Entry) -> Result<(), RecordError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, e).expect("an entry serialises");
        self.put_line()
    }

    /// Writes a reply line (already JSON) as an `out` entry.
    pub fn write_out(&mut self, reply: &str) -> Result<(), RecordError> {
        self.buf.clear();
        self.buf.extend_from_slice(b"{\"out\":");
        self.buf.extend_from_slice(reply.as_bytes());
        self.buf.push(b'}');
        self.put_line()
    }
}

/// The header line a session with `header` writes first (with its newline).
fn header_line(header: &Header) -> Vec<u8> {
    let mut b = serde_json::to_vec(&Entry::Header(header.clone())).expect("a header serialises");
    b.push(b'\n');
    b
}

/// Whether the record at `path` holds no session yet: it is empty, or holds
/// only a part of the header line a session with `header` writes (a crash
/// while the record was created, before any line was read).
pub fn is_unstarted(path: &Path, header: &Header) -> Result<bool, RecordError> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    Ok(bytes.len() < header_line(header).len() && header_line(header).starts_with(&bytes))
}

/// A record as read.
#[derive(Debug, Clone)]
pub struct Record {
    pub path: PathBuf,
    pub header: Header,
    /// The entries after the header, with their line numbers (from 1).
    pub entries: Vec<(usize, Entry)>,
    /// Length of the file up to its last newline.
    pub complete_bytes: u64,
    /// The file ended in a line without its newline (a torn write), dropped.
    pub torn_tail: bool,
}

/// Reads a record (module docs).
pub fn read_record(path: &Path) -> Result<Record, RecordError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    let complete = bytes
        .iter()
        .rposition(|&b| b == b'\n')
        .map(|i| i + 1)
        .unwrap_or(0);
    let torn_tail = complete < bytes.len();
    let text = std::str::from_utf8(&bytes[..complete]).map_err(|e| RecordError::File {
        file: file.clone(),
        message: format!("not UTF-8 text: {e}"),
    })?;
    let mut header = None;
    let mut entries = Vec::new();
    for (k, l) in text.lines().enumerate() {
        let line = k + 1;
        if l.trim().is_empty() {
            continue;
        }
        let e: Entry = serde_json::from_str(l).map_err(|e| RecordError::Line {
            file: file.clone(),
            line,
            message: format!("not a record entry: {e}"),
        })?;
        match (e, &header) {
            (Entry::Header(h), None) => header = Some(h),
            (Entry::Header(_), Some(_)) => {
                return Err(RecordError::Line {
                    file,
                    line,
                    message: "a second header: one record holds one session".into(),
                });
            }
            (_, None) => {
                return Err(RecordError::Line {
                    file,
                    line,
                    message: "the first entry must be the header".into(),
                });
            }
            (e, Some(_)) => entries.push((line, e)),
        }
    }
    let header = header.ok_or_else(|| RecordError::File {
        file: file.clone(),
        message: "empty: no header (is this a radloc online record?)".into(),
    })?;
    if header.format != RECORD_FORMAT || header.version != RECORD_VERSION {
        return Err(RecordError::Line {
            file,
            line: 1,
            message: format!(
                "format {:?} version {}: this radloc reads {RECORD_FORMAT:?} version {RECORD_VERSION}",
                header.format, header.version
            ),
        });
    }
    Ok(Record {
        path: path.to_path_buf(),
        header,
        entries,
        complete_bytes: complete as u64,
        torn_tail,
    })
}

/// What a replay did.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayReport {
    /// Lines replayed.
    pub lines: usize,
    /// Replies checked against the record.
    pub checked: usize,
    /// The reply to a last line whose reply had not been recorded.
    pub unanswered: Option<String>,
    pub torn_tail: bool,
    /// The record held no session yet ([`is_unstarted`]) and was started
    /// afresh.
    pub restarted: bool,
}

/// Rebuilds `session` from `record` (module docs): checks the header
/// against the session's seed and scenario, hands every `in` line to the
/// session and checks every reply (but summaries, which hold the wall time)
/// against the recorded one.
pub fn replay(session: &mut Session, record: &Record) -> Result<ReplayReport, RecordError> {
    let file = record.path.display().to_string();
    let h = &record.header;
    let mine = session.header();
    if h.seed != mine.seed {
        return Err(RecordError::File {
            file,
            message: format!(
                "recorded with --seed {}, not {}: pass --seed {}",
                h.seed, mine.seed, h.seed
            ),
        });
    }
    if h.digest != mine.digest {
        return Err(RecordError::File {
            file,
            message: format!(
                "recorded with scenario {:?} (digest {}); this scenario ({:?}, digest {}) has other \
                 parameters: pass the same --scenario and --set options",
                h.scenario, h.digest, mine.scenario, mine.digest
            ),
        });
    }
    let mut report = ReplayReport {
        lines: 0,
        checked: 0,
        unanswered: None,
        torn_tail: record.torn_tail,
        restarted: false,
    };
    let es = &record.entries;
    for (k, (line, e)) in es.iter().enumerate() {
        let Entry::In(text) = e else { continue };
        let r = session.handle_line(text);
        report.lines += 1;
        match es.get(k + 1) {
            Some((_, Entry::Out(v))) => {
                if r.handled == Handled::Stop
                    || v.get("type").and_then(Value::as_str) == Some("summary")
                {
                    continue;
                }
                let now: Value = serde_json::from_str(&r.line).expect("a reply is JSON");
                if &now != v {
                    return Err(RecordError::Line {
                        file,
                        line: *line,
                        message: "the reply to this line differs from the recorded one: the record was made \
                                  with other settings or another radloc version, and cannot be continued"
                            .into(),
                    });
                }
                report.checked += 1;
            }
            None => report.unanswered = Some(r.line),
            Some(_) => {}
        }
    }
    Ok(report)
}

/// Whether `path` holds a record rather than a CSV: its first non-blank
/// character is `{`.
pub fn is_record(path: &Path) -> Result<bool, RecordError> {
    use std::io::Read;
    let mut f = File::open(path).map_err(io_err(path))?;
    let mut buf = [0u8; 512];
    let n = f.read(&mut buf).map_err(io_err(path))?;
    Ok(buf[..n].iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{'))
}
