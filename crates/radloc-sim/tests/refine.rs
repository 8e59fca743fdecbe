//! The final refinement on simulated surveys of the reference site (the
//! simulator's counter, its smooth background field, the planner's path):
//! the refined estimate is the best fit a search from random starts finds,
//! and it finds every source the filter lost.

use radloc_core::Scenario;
use radloc_core::physics::Source;
use radloc_core::rng::{Stream, stream_rng};
use radloc_filter::RefineConfig;
use radloc_filter::refine::Problem;
use radloc_planner::active::ActivePlanner;
use radloc_sim::engine::Engine;
use radloc_sim::survey::{
    ActiveOptions, NoObserver, RunSeed, SurveyRun, run_active, run_systematic,
};
use rand::RngExt;

fn refined_site() -> Scenario {
    Scenario::load(
        None,
        &[
            "filter.method=\"refined\"".into(),
            "filter.particles=3000".into(),
        ],
    )
    .unwrap()
}

#[test]
fn refined_estimate_is_the_best_of_random_restarts() {
    let s = refined_site();
    let seed = RunSeed { seed: 5, run: 1 };
    let run = run_systematic(&s, seed, seed, false, false, &mut NoObserver).unwrap();
    let r = run.refined.as_ref().expect("the refined method refines");
    assert_eq!(r.sources.len(), 3, "{:?}", r.sources);
    let cfg = RefineConfig::from_scenario(&s);
    let white = r.white_noise_sd * r.white_noise_sd;
    let pr = Problem::with_white_variance(&cfg, &run.measurements, white);
    // Twenty fits of three sources from random starts: uniform positions in
    // the boundary's box (kept inside), log-uniform intensities 300..30 000,
    // background 250..750.
    let mut rng = stream_rng(9, 0, Stream::Filter);
    let (min, max) = cfg.region.bbox();
    let mut best = f64::NEG_INFINITY;
    let mut best_bg = 0.0;
    for _ in 0..20 {
        let starts: Vec<Source> = (0..3)
            .map(|_| {
                loop {
                    let x = rng.random_range(min.x..max.x);
                    let y = rng.random_range(min.y..max.y);
                    if cfg.region.in_boundary(radloc_core::math::Point::new(x, y)) {
                        break Source {
                            x,
                            y,
                            intensity: 10f64.powf(rng.random_range(2.5..4.5)),
                        };
                    }
                }
            })
            .collect();
        let f = pr.fit_from(rng.random_range(250.0..750.0), &starts);
        if f.penalized_log_likelihood > best {
            best = f.penalized_log_likelihood;
            best_bg = f.background;
        }
    }
    assert!(
        r.penalized_log_likelihood >= best - 2.0,
        "refined {} vs best of restarts {best}",
        r.penalized_log_likelihood
    );
    assert!(
        (r.background - best_bg).abs() <= 2.0 * r.background_sd,
        "background {} ± {} vs {best_bg}",
        r.background,
        r.background_sd
    );
    // And the site's truth: S1 19 000, S2 11 400, S3 1 380 cps at 1 m, each
    // within four of its standard deviations and 15 %.
    for t in &s.sources {
        let near = r
            .sources
            .iter()
            .find(|e| (e.x - t.position.x).hypot(e.y - t.position.y) < 0.5)
            .unwrap_or_else(|| panic!("{} not refined: {:?}", t.label, r.sources));
        let err = (near.intensity - t.intensity).abs();
        assert!(
            err < 4.0 * near.sd_intensity && err < 0.15 * t.intensity,
            "{}: {near:?}",
            t.label
        );
    }
}

/// An active survey of `s` from a start drawn from `seed`, with `s`'s planner.
fn active(s: &Scenario, seed: RunSeed) -> SurveyRun {
    let opts = ActiveOptions {
        seed,
        no_sources: false,
        start_vertex: None,
    };
    let planner = Box::new(ActivePlanner::from_params(&s.planner));
    run_active(s, &opts, planner, &mut NoObserver).unwrap()
}

#[test]
fn refinement_keeps_the_weak_source_in_active_surveys() {
    // The paper's filter ends with S3 in about 57 % of active surveys; the
    // same surveys refined keep it in every one of these eight.
    let s = refined_site();
    for run in 0..8 {
        let out = active(&s, RunSeed { seed: 21, run });
        let m = out.metrics();
        for src in &m.sources {
            assert!(
                src.localized_at_end,
                "run {run}: {} lost at the end",
                src.label
            );
        }
        assert_eq!(m.final_false_positives, 0, "run {run}");
        let bg = out.end.background_error;
        assert!(bg.abs() < 40.0, "run {run}: background off by {bg}");
    }
}

#[test]
fn the_detection_stops_last_refinement_is_the_end_of_the_survey() {
    // A survey that the detection stop ends right after its check
    // refinement ends with that refinement instead of computing the same
    // fit again: it must be exactly what a fresh refinement of the whole
    // survey from the final estimate gives.
    let s = Scenario::load(
        None,
        &[
            "filter.particles=2000".into(),
            "planner.kind=\"detection\"".into(),
            "survey.stop=\"detection\"".into(),
        ],
    )
    .unwrap();
    let cfg = RefineConfig::from_scenario(&s);
    for run in 0..3 {
        let seed = RunSeed { seed: 8, run };
        let out = active(&s, seed);
        assert!(
            out.completed,
            "run {run} did not stop by the detection limit"
        );
        let end = out.refined.as_ref().expect("the default method refines");
        assert!(!end.sources.is_empty(), "run {run}");
        // The same survey stepped again: the engine holds that fit, for
        // these measurements and the filter's own final estimate only.
        let mut engine = Engine::new(
            &s,
            seed.rng(Stream::Filter),
            Some(Box::new(ActivePlanner::from_params(&s.planner))),
        );
        let mut o = None;
        for (z, rec) in out.measurements.iter().zip(&out.records) {
            o = Some(engine.step(z, rec.pose).unwrap());
        }
        let mut o = o.unwrap();
        assert!(o.done, "run {run}");
        // The reported estimate is the run's last record; the refinement
        // starts from the filter's own.
        assert_eq!(o.estimate, out.records.last().unwrap().estimate());
        let own = engine.own_estimate().expect("the default confirms");
        let fresh =
            radloc_filter::refine(&cfg, &out.measurements, own.background, &own.as_sources());
        assert_eq!(Some(end), fresh.as_ref(), "run {run}");
        o.estimate = own;
        let held = engine.check_refinement_of(&out.measurements, &o.estimate);
        assert_eq!(
            held.as_ref().map(Option::as_ref),
            Some(Some(end)),
            "run {run}"
        );
        let n = out.measurements.len();
        assert!(
            engine
                .check_refinement_of(&out.measurements[..n - 1], &o.estimate)
                .is_none()
        );
        let mut other = o.estimate.clone();
        other.background += 1.0;
        assert!(
            engine
                .check_refinement_of(&out.measurements, &other)
                .is_none()
        );
    }
}
