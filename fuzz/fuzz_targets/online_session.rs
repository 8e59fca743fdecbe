//! A live session (`radloc online`) fed arbitrary bytes as its input
//! lines, recorded; then the record is read back and replayed into a fresh
//! session, which must reproduce every reply (what `--resume` relies on).

#![no_main]

use libfuzzer_sys::fuzz_target;
use radloc_fuzz::{SEED, scratch_dir, site};
use radloc_online::Server;
use radloc_online::record::{read_record, replay};
use radloc_online::session::Session;
use radloc_planner::active::ActivePlanner;

fn session() -> Session {
    let s = site();
    Session::new(s, SEED, Box::new(ActivePlanner::from_params(&s.planner)))
}

fuzz_target!(|data: &[u8]| {
    let path = scratch_dir().join("session.jsonl");
    let _ = std::fs::remove_file(&path);
    let mut server = Server::recording(session(), &path, false).expect("a new record");
    let mut replies = Vec::new();
    server
        .serve_lines(data, &mut replies)
        .expect("serving from memory does not fail");
    let used = server.session().iterations();
    assert!(used <= server.session().cap());
    for r in server.session().records() {
        assert!(site().region.is_free(r.pose.position()));
    }
    for line in replies.split(|&b| b == b'\n').filter(|l| !l.is_empty()) {
        let v: serde_json::Value = serde_json::from_slice(line).expect("every reply is JSON");
        assert!(v.get("type").is_some(), "every reply has a type");
    }
    let record = read_record(&path).expect("the record reads back");
    let mut again = session();
    let report = replay(&mut again, &record).expect("the record replays");
    assert_eq!(
        again.iterations(),
        used,
        "the replay uses the same measurements"
    );
    assert!(report.unanswered.is_none() || report.lines > 0);
});
