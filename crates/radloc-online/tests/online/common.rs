//! Shared helpers of the online tests.

use radloc_core::Scenario;
use radloc_online::robot::Link;
use radloc_online::server::Server;
use radloc_online::session::Session;
use radloc_planner::Planner;
use radloc_sim::survey::{ActiveOptions, NoObserver, RunSeed, SurveyRun, run_active};
use std::path::PathBuf;

/// The active planner, as `radloc survey` builds it.
pub fn planner(_scenario: &Scenario) -> Box<dyn Planner> {
    Box::new(radloc_planner::active::ActivePlanner::new())
}

/// The reference site with fewer particles (the properties tested do not
/// depend on N) and `extra` overrides.
pub fn scenario(extra: &[&str]) -> Scenario {
    let mut set = vec!["filter.particles=1500".to_string()];
    set.extend(extra.iter().map(|s| s.to_string()));
    Scenario::load(None, &set).unwrap()
}

pub fn options(seed: u64) -> ActiveOptions {
    ActiveOptions {
        seed: RunSeed { seed, run: 0 },
        no_sources: false,
        start_vertex: None,
    }
}

pub fn session(s: &Scenario, seed: u64) -> Session {
    Session::new(s, seed, planner(s))
}

/// `radloc survey` in-process: the simulated active survey.
pub fn offline(s: &Scenario, seed: u64) -> SurveyRun {
    run_active(s, &options(seed), planner(s), &mut NoObserver).unwrap()
}

/// Records as JSON text: equal text means equal bits (floats round-trip).
pub fn json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap()
}

/// The session's result matches the simulated survey's, bit for bit:
/// every iteration (pose, reading, mode, estimate), the measurements and
/// the counters.
pub fn assert_same_run(online: &SurveyRun, offline: &SurveyRun) {
    assert_eq!(online.records.len(), offline.records.len(), "iterations");
    for (a, b) in online.records.iter().zip(&offline.records) {
        assert_eq!(json(a), json(b), "iteration {}", b.iteration);
    }
    assert_eq!(json(&online.measurements), json(&offline.measurements));
    assert_eq!(json(&online.scores), json(&offline.scores));
    assert_eq!(online.visit_counts, offline.visit_counts);
    assert_eq!(
        (
            online.capped,
            online.completed,
            online.count_fallbacks,
            online.safety_violations
        ),
        (
            offline.capped,
            offline.completed,
            offline.count_fallbacks,
            offline.safety_violations
        )
    );
}

/// Calls a server in-process: the robot's side without a socket.
pub struct Direct<'a>(pub &'a mut Server);

impl Link for Direct<'_> {
    fn exchange(&mut self, line: &str) -> std::io::Result<String> {
        Ok(self
            .0
            .on_line(line.as_bytes())
            .unwrap()
            .expect("not blank")
            .line)
    }
}

/// A fresh temporary directory, removed on drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> Self {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static N: AtomicUsize = AtomicUsize::new(0);
        let d = std::env::temp_dir().join(format!(
            "radloc-online-{tag}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        ));
        std::fs::create_dir_all(&d).unwrap();
        Self(d)
    }

    pub fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
