//! The study gives the same numbers on 1 or 2 threads, sharded and merged,
//! and interrupted then resumed.

use radloc_core::Scenario;
use radloc_planner::active::ActivePlanner;
use radloc_planner::{Map, Planner};
use radloc_sim::study::{RunRecord, StudySpec, study_stats};
use radloc_sim::study_io::{RunLog, dedup_sorted, execute, pending, read_runs};

fn scenario() -> Scenario {
    Scenario::load(None, &["filter.particles=400".into()]).unwrap()
}

fn factory(map: &Map) -> Box<dyn Planner> {
    Box::new(ActivePlanner::from_params(&map.planner))
}

fn spec() -> StudySpec {
    let mut s = StudySpec::paper(11, 4);
    s.systematic_runs = 2;
    s.no_source_runs = 1;
    s
}

fn stats_json(records: &[RunRecord]) -> String {
    let mut v = serde_json::to_value(study_stats(records)).unwrap();
    // Wall times differ between runs; everything else must not.
    strip_times(&mut v);
    serde_json::to_string(&v).unwrap()
}

fn strip_times(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(m) => {
            m.remove("wall_time_s");
            m.values_mut().for_each(strip_times);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(strip_times),
        _ => {}
    }
}

fn run(jobs: &[radloc_sim::study::Job], threads: usize) -> Vec<RunRecord> {
    let s = scenario();
    execute(&s, &spec(), jobs, &factory, threads, &|_| {}).unwrap()
}

#[test]
fn threads_shards_and_resume_agree() {
    let spec = spec();
    let all = spec.jobs();
    assert_eq!(all.len(), 4 + 2 + 2 + 3);
    let one = run(&all, 1);
    let two = run(&all, 2);
    let a = stats_json(&one);
    assert_eq!(a, stats_json(&two), "1 thread vs 2 threads");
    for (x, y) in one.iter().zip(&two) {
        assert_eq!(x.iterations, y.iterations);
        assert_eq!(x.metrics, y.metrics);
    }

    // Shards 1/2 and 2/2 merged.
    let mut merged = run(&spec.shard(1, 2), 2);
    merged.extend(run(&spec.shard(2, 2), 1));
    let merged = dedup_sorted(merged);
    assert_eq!(a, stats_json(&merged), "sharded and merged");

    // Interrupted after a few runs (a truncated last line from a crash),
    // then resumed from runs.jsonl.
    let dir = std::env::temp_dir().join(format!("radloc-study-resume-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("runs.jsonl");
    let _ = std::fs::remove_file(&path);
    {
        let log = RunLog::open(&path).unwrap();
        for r in one.iter().take(5) {
            log.append(r).unwrap();
        }
    }
    let mut text = std::fs::read_to_string(&path).unwrap();
    text.push_str("{\"job\": {\"series\"");
    std::fs::write(&path, text).unwrap();
    let done = read_runs(&path).unwrap();
    assert_eq!(done.len(), 5, "the truncated line is skipped");
    let todo = pending(&all, &done);
    assert_eq!(todo.len(), all.len() - 5);
    let log = RunLog::open(&path).unwrap();
    let rest = {
        let s = scenario();
        execute(&s, &spec, &todo, &factory, 2, &|r| log.append(r).unwrap()).unwrap()
    };
    let resumed = dedup_sorted(read_runs(&path).unwrap());
    assert_eq!(resumed.len(), all.len());
    assert_eq!(rest.len(), todo.len());
    assert_eq!(a, stats_json(&resumed), "interrupted and resumed");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_filter_alone_rows_are_the_paper_methods_end_of_the_same_surveys() {
    // Without the confirmation the filter-alone rows are the paper's end;
    // with it (the default) they hold at most as many sources and false
    // positives, the surveys being the same.
    let spec = spec();
    let jobs = spec.jobs();
    let with = |method: &str, confirm: &str| {
        let s = Scenario::load(
            None,
            &[
                "filter.particles=400".into(),
                format!("filter.method=\"{method}\""),
                format!("filter.confirm_move={confirm}"),
            ],
        )
        .unwrap();
        study_stats(&execute(&s, &spec, &jobs, &factory, 2, &|_| {}).unwrap())
    };
    let refined = with("refined", "0");
    let paper = with("paper", "1");
    let confirmed = with("refined", "1");
    for (c, p) in confirmed.iter().zip(&paper) {
        let f = c.filter_end.as_ref().expect("the filter's end");
        for (k, s) in p.sources.iter().enumerate() {
            assert!(f.localized_at_end_pct[k] <= s.localized_at_end_pct);
        }
        assert!(f.final_false_positives <= p.final_false_positives);
        assert_eq!(c.total_iterations, p.total_iterations);
    }
    assert_eq!(refined.len(), paper.len());
    let mut compared = 0;
    for (r, p) in refined.iter().zip(&paper) {
        assert_eq!(r.series, p.series);
        assert!(
            p.filter_end.is_none(),
            "the paper's method has no second end"
        );
        let f = r
            .filter_end
            .as_ref()
            .expect("the refined series keep the filter's end");
        let by_source = |v: &dyn Fn(&radloc_sim::study::SourceStats) -> f64| {
            p.sources.iter().map(v).collect::<Vec<_>>()
        };
        assert_eq!(
            f.localized_at_end_pct,
            by_source(&|s| s.localized_at_end_pct)
        );
        assert_eq!(
            f.intensity_within_pct,
            by_source(&|s| s.intensity_within_pct)
        );
        assert_eq!(f.background_within_pct, p.background_within_pct);
        assert_eq!(f.final_false_positives, p.final_false_positives);
        // The surveys themselves are the same.
        assert_eq!(r.total_iterations, p.total_iterations);
        compared += 1;
    }
    assert!(compared >= 4);
    let table = radloc_sim::table::render_table(&refined, true, "t");
    assert!(table.contains("S3 (filter alone) | Localized at the end"));
    assert!(table.contains("False positives at the end, filter alone"));
    assert!(!radloc_sim::table::render_table(&paper, true, "t").contains("filter alone"));
}
