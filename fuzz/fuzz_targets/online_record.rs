//! Records of `radloc online --record`: reading, the measurements that
//! `radloc localize` takes from them (screened by the session's gate), and the replay of `--resume` (with
//! the header made to match the small site, so that every record that
//! parses is replayed).

#![no_main]

use libfuzzer_sys::fuzz_target;
use radloc_fuzz::{SEED, scratch_dir, site};
use radloc_online::read_input;
use radloc_online::record::{read_record, replay};
use radloc_online::session::Session;
use radloc_planner::active::ActivePlanner;

/// Entries replayed at most (the reader sees them all).
const MAX_ENTRIES: usize = 64;

fuzz_target!(|data: &[u8]| {
    let path = scratch_dir().join("record.jsonl");
    std::fs::write(&path, data).expect("the scratch file is writable");
    let s = site();
    if let Ok(input) = read_input(&path, s, Some(SEED)) {
        let ms = &input.measurements;
        assert!(!ms.is_empty());
        assert_eq!(input.summary.used, ms.len());
        for m in ms {
            assert!(s.region.is_free(m.position()), "a used measurement is free");
        }
    }
    let Ok(mut record) = read_record(&path) else {
        return;
    };
    assert!(record.complete_bytes as usize <= data.len());
    let mut session = Session::new(s, SEED, Box::new(ActivePlanner::from_params(&s.planner)));
    record.header = session.header().clone();
    record.entries.truncate(MAX_ENTRIES);
    if let Ok(report) = replay(&mut session, &record) {
        assert!(report.checked <= report.lines);
        assert!(session.iterations() <= report.lines);
    }
});
