//! Crash consistency: `radloc study` and `radloc online --record` killed
//! with SIGKILL at seeded random points, over and over, and resumed each
//! time. No finished run is lost, the resumed study ends with the table of
//! an uninterrupted one, and the robot gets the same replies as from an
//! uninterrupted session.
//!
//! A kill can also tear the last line being written (a write cut short, as
//! a power cut or a kill during a multi-page write leaves it); the tests
//! tear it themselves now and then, where the kill landed during that write.

use radloc_online::robot::{Link, SimRobot};
use radloc_sim::survey::{ActiveOptions, RunSeed};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

const RADLOC: &str = env!("CARGO_BIN_EXE_radloc");
/// Few particles: the properties do not depend on N, and the test stays fast.
const PARTICLES: &str = "filter.particles=500";

/// A scratch directory, removed when the test ends (passed or not).
fn scratch(tag: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("radloc-cli-crash-{tag}-"))
        .tempdir()
        .unwrap()
}

/// SplitMix64: the kill points come from a seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

/// The bytes of `path` up to its last newline (its complete lines).
fn complete_part(path: &Path) -> Vec<u8> {
    let b = std::fs::read(path).unwrap_or_default();
    let end = b.iter().rposition(|&c| c == b'\n').map_or(0, |i| i + 1);
    b[..end].to_vec()
}

/// Cuts 1 to len-1 bytes off the last line of `path` (with its newline),
/// as a write cut short leaves it; false if the file has no such line.
fn tear_last_line(path: &Path, rng: &mut Rng) -> bool {
    let b = std::fs::read(path).unwrap();
    if !b.ends_with(b"\n") {
        return false;
    }
    let start = b[..b.len() - 1]
        .iter()
        .rposition(|&c| c == b'\n')
        .map_or(0, |i| i + 1);
    let line = b.len() - start; // with its newline
    if line < 2 {
        return false;
    }
    let keep = 1 + (rng.next() % (line as u64 - 1)) as usize;
    let f = std::fs::OpenOptions::new().write(true).open(path).unwrap();
    f.set_len((start + keep) as u64).unwrap();
    true
}

fn stderr_file(dir: &Path, n: usize) -> (PathBuf, File) {
    let p = dir.join(format!("stderr-{n}.txt"));
    let f = File::create(&p).unwrap();
    (p, f)
}

/// Removes the fields that hold wall times (the only ones that may differ).
fn without_times(v: &mut Value) {
    match v {
        Value::Object(m) => {
            for k in ["wall_time_s", "runs_per_second"] {
                m.remove(k);
            }
            m.values_mut().for_each(without_times);
        }
        Value::Array(a) => a.iter_mut().for_each(without_times),
        _ => {}
    }
}

// ---------------------------------------------------------------- study --

const STUDY: [&str; 12] = [
    "--seed",
    "3",
    "--runs",
    "5",
    "--systematic-runs",
    "1",
    "--no-source-runs",
    "1",
    "--set",
    PARTICLES,
    "--threads",
    "2",
];

/// What an ended study holds: study.json and table.md without wall times,
/// and runs.jsonl as a set of runs (keyed by job, each without its time).
#[derive(Debug, PartialEq)]
struct StudyState {
    study: Value,
    table: String,
    runs: BTreeMap<String, Value>,
    lines: usize,
}

fn study_state(dir: &Path) -> StudyState {
    let mut study: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("study.json")).unwrap()).unwrap();
    without_times(&mut study);
    study.as_object_mut().unwrap().remove("threads");
    let table = std::fs::read_to_string(dir.join("table.md"))
        .unwrap()
        .lines()
        .filter(|l| !l.contains("wall time"))
        .collect::<Vec<_>>()
        .join("\n");
    let text = std::fs::read_to_string(dir.join("runs.jsonl")).unwrap();
    let mut runs = BTreeMap::new();
    let mut lines = 0;
    for l in text.lines() {
        let mut v: Value = serde_json::from_str(l).unwrap();
        without_times(&mut v);
        runs.insert(v["job"].to_string(), v);
        lines += 1;
    }
    StudyState {
        study,
        table,
        runs,
        lines,
    }
}

fn study_command(dir: &Path, fresh: bool) -> Command {
    let mut c = Command::new(RADLOC);
    c.arg("study");
    if fresh {
        c.args(STUDY).arg("--out").arg(dir);
    } else {
        c.arg("--resume").arg(dir).args(["--threads", "2"]);
    }
    c.stdin(Stdio::null()).stdout(Stdio::null());
    c
}

#[test]
fn a_study_killed_at_random_points_and_resumed_ends_with_the_same_table() {
    let tmp = scratch("study");
    let reference = tmp.path().join("reference");
    let t0 = Instant::now();
    let (err, f) = stderr_file(tmp.path(), 0);
    let status = study_command(&reference, true).stderr(f).status().unwrap();
    assert!(
        status.success(),
        "{}",
        std::fs::read_to_string(err).unwrap()
    );
    let full = t0.elapsed();
    let want = study_state(&reference);
    assert_eq!(want.lines, 10);
    assert_eq!(want.runs.len(), 10);

    let mut rng = Rng(0x5eed_0001);
    let (mut kills, mut torn, mut spawns, mut studies) = (0, 0, 0, 0);
    while kills < 25 {
        let dir = tmp.path().join(format!("killed-{studies}"));
        let mut in_a_row = 0;
        loop {
            // Nothing is recorded before spec.json: then the study starts
            // again from scratch, as its user would.
            let fresh = !dir.join("spec.json").exists();
            let runs = dir.join("runs.jsonl");
            let before = complete_part(&runs);
            spawns += 1;
            let (err, f) = stderr_file(tmp.path(), spawns);
            let mut child = study_command(&dir, fresh).stderr(f).spawn().unwrap();
            // Kill points over the first half of an uninterrupted run: a
            // resumed study has less to do, so they reach its end too
            // (the last runs, study.json, table.md and the figures written).
            // Later in a series of kills they come later, so that every
            // study ends.
            let later = 1.0 + in_a_row as f64 / 4.0;
            std::thread::sleep(full.mul_f64(0.5 * later * rng.unit()));
            if let Some(status) = child.try_wait().unwrap() {
                assert!(
                    status.success(),
                    "resumed study failed: {}",
                    std::fs::read_to_string(&err).unwrap()
                );
                break;
            }
            child.kill().unwrap();
            child.wait().unwrap();
            kills += 1;
            in_a_row += 1;
            // No finished run lost: the lines complete before are still there.
            let after = complete_part(&runs);
            assert!(
                after.starts_with(&before),
                "runs.jsonl lost finished runs after kill {kills}"
            );
            if rng.chance(0.3) && tear_last_line(&runs, &mut rng) {
                torn += 1;
            }
        }
        let got = study_state(&dir);
        assert_eq!(got.lines, want.lines, "killed study {studies}: a run twice");
        assert_eq!(got.runs, want.runs, "killed study {studies}: runs.jsonl");
        assert_eq!(got.table, want.table, "killed study {studies}: table.md");
        assert_eq!(got.study, want.study, "killed study {studies}: study.json");
        studies += 1;
    }
    eprintln!(
        "study: {kills} kills ({torn} torn lines) over {studies} studies, {spawns} processes; \
         uninterrupted {:.2} s, test {:.1} s",
        full.as_secs_f64(),
        t0.elapsed().as_secs_f64()
    );
}

// --------------------------------------------------------------- online --

const SEED: u64 = 4;

/// Extra requests between the measurements, the same in every session: an
/// estimate query and a malformed line (answered, changing nothing).
fn extra_lines(k: usize) -> Vec<&'static str> {
    let mut v = Vec::new();
    if k % 23 == 7 {
        v.push(r#"{"type":"estimate"}"#);
    }
    if k % 41 == 13 {
        v.push("not json");
    }
    v
}

/// A link that logs every request and reply and adds [`extra_lines`].
struct Logged<L> {
    inner: L,
    exchanges: usize,
    log: Vec<(String, String)>,
}

impl<L: Link> Logged<L> {
    fn new(inner: L) -> Self {
        Self {
            inner,
            exchanges: 0,
            log: Vec::new(),
        }
    }
    fn one(&mut self, line: &str) -> std::io::Result<String> {
        let reply = self.inner.exchange(line)?;
        self.log.push((line.to_string(), reply.clone()));
        Ok(reply)
    }
}

impl<L: Link> Link for Logged<L> {
    fn exchange(&mut self, line: &str) -> std::io::Result<String> {
        for extra in extra_lines(self.exchanges) {
            self.one(extra)?;
        }
        self.exchanges += 1;
        self.one(line)
    }
}

/// One `radloc online` process over its stdin/stdout.
struct Online {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    stderr: PathBuf,
}

fn online_args(record: &Path) -> Vec<String> {
    let mut a: Vec<String> = ["online", "--seed", &SEED.to_string(), "--set", PARTICLES]
        .iter()
        .map(|s| s.to_string())
        .collect();
    // A record that exists is resumed, as its operator would after a crash.
    a.push(
        if record.exists() {
            "--resume"
        } else {
            "--record"
        }
        .into(),
    );
    a.push(record.display().to_string());
    a
}

impl Online {
    fn start(args: &[String], dir: &Path, n: usize) -> Self {
        let (stderr, f) = stderr_file(dir, n);
        let mut child = Command::new(RADLOC)
            .args(args)
            .current_dir(dir)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(f)
            .spawn()
            .unwrap();
        Self {
            stdin: child.stdin.take().unwrap(),
            stdout: BufReader::new(child.stdout.take().unwrap()),
            child,
            stderr,
        }
    }

    fn send(&mut self, line: &str) -> std::io::Result<()> {
        self.stdin.write_all(format!("{line}\n").as_bytes())?;
        self.stdin.flush()
    }

    /// The next complete reply line, None at the end of output.
    fn reply(&mut self) -> Option<String> {
        let mut s = String::new();
        match self.stdout.read_line(&mut s) {
            Ok(n) if n > 0 && s.ends_with('\n') => Some(s.trim_end().to_string()),
            _ => None,
        }
    }

    fn fail(&mut self, what: &str) -> ! {
        let _ = self.child.kill();
        let status = self.child.wait();
        panic!(
            "{what}: {status:?}: {}",
            std::fs::read_to_string(&self.stderr).unwrap_or_default()
        );
    }
}

/// A link to `radloc online --record`, whose process it kills with SIGKILL
/// at seeded random points and restarts with `--resume`; a request whose
/// reply did not arrive is sent again to the resumed process, as a robot
/// does.
///
/// The record is the only thing a resume reads, and it is only appended
/// to, one `write` per line: whatever a kill at an earlier moment of the
/// same exchange would have left on the disk is a prefix of what a later
/// kill leaves. An exchange takes about 100 µs here, too short to aim a
/// kill inside it by timing, so after the kill the record is cut back to
/// the state of a kill at a random earlier point of the exchange: before
/// the line was read, in the middle of writing its `in` (a torn line),
/// after it (the reply being computed), in the middle of its `out`, or
/// after the `out` but before the reply was sent. The robot then has no
/// reply and sends the line again. Kills while a process starts (loading,
/// creating the record, replaying it) are aimed by timing.
struct Killer {
    dir: PathBuf,
    record: PathBuf,
    rng: Rng,
    server: Option<Online>,
    spawns: usize,
    /// The exchanges (counted from 0) during which the process is killed.
    kill_at: std::collections::BTreeSet<usize>,
    exchanges: usize,
    /// The probability of a kill while a process starts.
    p_start: f64,
    stats: KillStats,
}

#[derive(Debug, Default)]
struct KillStats {
    kills: usize,
    /// Kills while a process started.
    at_start: usize,
    /// Kills during an exchange, by the point the record was left at:
    /// before the `in`, inside it, after it, inside the `out`, after it
    /// (reply not sent), after the reply.
    points: [usize; 6],
    /// Kills while the record was created (left empty or torn in its header).
    creating: usize,
}

impl Killer {
    fn kill(&mut self) -> Online {
        let mut s = self.server.take().expect("a server");
        s.child.kill().unwrap();
        s.child.wait().unwrap();
        self.stats.kills += 1;
        s
    }

    fn server(&mut self) -> &mut Online {
        while self.server.is_none() {
            self.spawns += 1;
            let args = online_args(&self.record);
            self.server = Some(Online::start(&args, &self.dir, self.spawns));
            if self.rng.chance(self.p_start) {
                let d = Duration::from_micros((self.rng.unit() * 60_000.0) as u64);
                std::thread::sleep(d);
                self.kill();
                self.stats.at_start += 1;
            }
        }
        self.server.as_mut().unwrap()
    }

    /// A start killed while the record was created: the record left empty
    /// (`torn` false) or with a part of its header.
    fn kill_while_creating(&mut self, torn: bool) {
        assert!(self.server.is_none());
        self.spawns += 1;
        let args = online_args(&self.record);
        self.server = Some(Online::start(&args, &self.dir, self.spawns));
        let t0 = Instant::now();
        while !std::fs::read(&self.record).is_ok_and(|b| b.ends_with(b"\n")) {
            let s = self.server.as_mut().unwrap();
            if s.child.try_wait().unwrap().is_some() {
                s.fail("the server ended before writing the record's header");
            }
            assert!(t0.elapsed() < Duration::from_secs(30), "no header written");
            std::thread::sleep(Duration::from_millis(1));
        }
        self.kill();
        let len = std::fs::metadata(&self.record).unwrap().len();
        let keep = if torn {
            1 + self.rng.next() % (len - 1)
        } else {
            0
        };
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(&self.record)
            .unwrap();
        f.set_len(keep).unwrap();
        self.stats.creating += 1;
    }

    /// Cuts the record back to a random point of the exchange whose `in`
    /// and `out` are its last two lines (module docs above); returns which
    /// point (0-4, as in [`KillStats::points`]).
    fn rewind(&mut self, line: &str) -> usize {
        let b = std::fs::read(&self.record).unwrap();
        assert!(b.ends_with(b"\n"));
        let ends: Vec<u64> = b
            .iter()
            .enumerate()
            .filter(|&(_, &c)| c == b'\n')
            .map(|(i, _)| i as u64 + 1)
            .collect();
        let [.., before, in_end, out_end] = ends[..] else {
            panic!("a record of {} lines", ends.len())
        };
        let in_line: Value = serde_json::from_slice(&b[before as usize..in_end as usize]).unwrap();
        assert_eq!(in_line["in"], line, "the last but one line of the record");
        assert!(b[in_end as usize..].starts_with(b"{\"out\":"));
        let point = (self.rng.next() % 5) as usize;
        let inside = |rng: &mut Rng, from: u64, to: u64| from + 1 + rng.next() % (to - from - 1);
        let len = match point {
            0 => before,
            1 => inside(&mut self.rng, before, in_end),
            2 => in_end,
            3 => inside(&mut self.rng, in_end, out_end),
            _ => out_end,
        };
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(&self.record)
            .unwrap();
        f.set_len(len).unwrap();
        point
    }
}

impl Link for Killer {
    fn exchange(&mut self, line: &str) -> std::io::Result<String> {
        let mut kill_now = self.kill_at.contains(&self.exchanges);
        self.exchanges += 1;
        loop {
            let s = self.server();
            if !kill_now {
                if s.send(line).is_err() {
                    s.fail("the server closed its input");
                }
                match s.reply() {
                    Some(r) => return Ok(r),
                    None => s.fail("the server ended without a reply"),
                }
            }
            kill_now = false;
            if s.send(line).is_err() {
                s.fail("the server closed its input");
            }
            let Some(reply) = s.reply() else {
                s.fail("the server ended without a reply")
            };
            self.kill();
            if self.rng.chance(1.0 / 6.0) {
                // Killed after the reply was sent: the robot has it.
                self.stats.points[5] += 1;
                return Ok(reply);
            }
            let point = self.rewind(line);
            self.stats.points[point] += 1;
        }
    }
}

fn robot() -> SimRobot {
    let scenario = radloc_core::Scenario::load(None, &[PARTICLES.to_string()]).unwrap();
    SimRobot::new(
        &scenario,
        &ActiveOptions {
            seed: RunSeed { seed: SEED, run: 0 },
            no_sources: false,
            start_vertex: None,
        },
    )
}

/// The replies, the summary's wall time removed.
fn comparable(log: &[(String, String)]) -> Vec<(String, Value)> {
    log.iter()
        .map(|(q, r)| {
            let mut v: Value = serde_json::from_str(r).unwrap();
            without_times(&mut v);
            // The robot of a killed session resends the lines whose replies
            // it lost: the summary's account of the lines also counts those
            // retransmissions.
            if let Some(i) = v.get_mut("input") {
                let repeated = i["repeated"].as_u64().unwrap();
                i["rows"] = (i["rows"].as_u64().unwrap() - repeated).into();
                i["repeated"] = 0.into();
            }
            (q.clone(), v)
        })
        .collect()
}

struct PlainLink(Online);

impl Link for PlainLink {
    fn exchange(&mut self, line: &str) -> std::io::Result<String> {
        if self.0.send(line).is_err() {
            self.0.fail("the server closed its input");
        }
        match self.0.reply() {
            Some(r) => Ok(r),
            None => self.0.fail("the server ended without a reply"),
        }
    }
}

#[test]
fn an_online_session_killed_at_random_points_and_resumed_gives_the_same_replies() {
    let tmp = scratch("online");
    let t0 = Instant::now();
    // The uninterrupted session.
    let plain = Online::start(
        &online_args(&tmp.path().join("reference.jsonl")),
        tmp.path(),
        0,
    );
    let mut link = Logged::new(PlainLink(plain));
    robot().run(&mut link).unwrap();
    let full = t0.elapsed();
    let mut plain = link.inner.0;
    let status = plain.child.wait().unwrap();
    assert!(status.success());
    let want = comparable(&link.log);
    assert!(want.len() > 100, "{} exchanges", want.len());

    // The same robot against sessions killed at 30 of its exchanges (and
    // now and then while starting).
    let mut killer = Killer {
        dir: tmp.path().to_path_buf(),
        record: tmp.path().join("killed.jsonl"),
        rng: Rng(0x5eed_0002),
        server: None,
        spawns: 0,
        stats: KillStats::default(),
        kill_at: Default::default(),
        exchanges: 0,
        p_start: 0.25,
    };
    while killer.kill_at.len() < 30 {
        let k = (killer.rng.next() % want.len() as u64) as usize;
        killer.kill_at.insert(k);
    }
    let t1 = Instant::now();
    killer.kill_while_creating(false);
    killer.kill_while_creating(true);
    let mut link = Logged::new(killer);
    let mut robot = robot();
    while !robot.finished() {
        robot.step(&mut link).unwrap();
    }
    robot.stop(&mut link).unwrap();
    let stats = &link.inner.stats;
    assert!(stats.kills >= 30, "{stats:?}");
    // Every kill point of an exchange was hit.
    assert!(stats.points.iter().all(|&n| n > 0), "{stats:?}");
    let killed = t1.elapsed();
    // The process that answered the stop ends by itself (unless killed
    // after its reply).
    if let Some(mut last) = link.inner.server.take() {
        assert!(last.child.wait().unwrap().success());
    }
    let got = comparable(&link.log);
    assert_eq!(got.len(), want.len());
    for (k, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(g, w, "exchange {k} differs");
    }
    // The record of the killed session replays, every reply checked.
    let out = Command::new(RADLOC)
        .args(["online", "--seed", &SEED.to_string(), "--set", PARTICLES])
        .arg("--resume")
        .arg(&link.inner.record)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut s: Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut w: Value = serde_json::from_str(&link.log.last().unwrap().1).unwrap();
    without_times(&mut s);
    without_times(&mut w);
    assert_eq!(s, w, "the replayed record's summary");
    eprintln!(
        "online: {:?}, {} processes, {} exchanges; uninterrupted {:.2} s, killed {:.1} s",
        link.inner.stats,
        link.inner.spawns,
        got.len(),
        full.as_secs_f64(),
        killed.as_secs_f64()
    );
}
