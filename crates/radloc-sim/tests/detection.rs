//! The detection-limit map against the detector it describes: a source of
//! half the mapped limit's intensity is claimed by the default method
//! (filter, then refinement) in at most 10 % of seeded surveys; one of the
//! limit's intensity is found in at least 90 %.
//!
//! The surveys are the reference site's lawn-mower path with 4 m between
//! its lines (so that the map varies between them), without the site's
//! sources; the map is computed from a survey of the empty site.

use radloc_core::Scenario;
use radloc_core::math::{Point, Real};
use radloc_core::scenario::TrueSource;
use radloc_sim::metrics::LOCALIZATION_RADIUS;
use radloc_sim::survey::simulate_systematic;
use radloc_sim::survey::{NoObserver, PlannerKind, RunSeed, final_detection_map, replay};

const RUNS: u64 = 40;

fn empty_site() -> Scenario {
    let mut s = Scenario::load(
        None,
        &[
            "survey.line_spacing=4.0".into(),
            "filter.particles=1000".into(),
        ],
    )
    .unwrap();
    s.sources.clear();
    s
}

fn with_source(base: &Scenario, at: Point, intensity: Real) -> Scenario {
    let mut s = base.clone();
    s.sources = vec![TrueSource {
        label: "X".into(),
        position: at,
        intensity,
        nuclide: None,
        activity_mbq: None,
    }];
    s
}

/// Runs in which the refined estimate holds a valid source within the
/// localization radius of `at` (`claimed`), out of [`RUNS`].
fn found(s: &Scenario, at: Point) -> usize {
    (0..RUNS)
        .filter(|&k| {
            let seed = RunSeed { seed: 77, run: k };
            let ms = simulate_systematic(s, seed, false);
            let run = replay(
                s,
                &ms,
                seed,
                PlannerKind::Systematic,
                false,
                &mut NoObserver,
            )
            .unwrap();
            let r = run.refined.expect("the default method refines");
            r.valid_sources()
                .any(|q| Point::new(q.x, q.y).dist(at) <= LOCALIZATION_RADIUS)
        })
        .count()
}

/// The worst interior point of the map of an empty-site survey, and its
/// limit (cps at 1 m).
fn worst_interior_point(base: &Scenario) -> (Point, Real) {
    let seed = RunSeed { seed: 76, run: 0 };
    let ms = simulate_systematic(base, seed, false);
    let run = replay(
        base,
        &ms,
        seed,
        PlannerKind::Systematic,
        false,
        &mut NoObserver,
    )
    .unwrap();
    let (map, found_before) = final_detection_map(base, &ms, run.refined.as_ref(), None);
    assert!(
        found_before.is_empty(),
        "the empty site has no source: {found_before:?}"
    );
    // Midway between two lines, 3 m or more inside the boundary, where the
    // limit is highest among such points: the worst place a source could
    // hide.
    let limits = map.limits();
    let (k, &limit) = map
        .points()
        .iter()
        .zip(&limits)
        .enumerate()
        .filter(|(_, (p, l))| base.region.dist_to_boundary(**p) >= 3.0 && l.is_finite())
        .map(|(k, (_, l))| (k, l))
        .max_by(|a, b| a.1.total_cmp(b.1))
        .expect("interior points");
    let at = map.points()[k];
    assert!(
        (200.0..20_000.0).contains(&limit),
        "limit {limit} cps at 1 m at {at:?}"
    );
    (at, limit)
}

#[test]
fn a_source_at_half_the_limit_is_not_claimed() {
    let base = empty_site();
    let (at, limit) = worst_interior_point(&base);
    let at_half = found(&with_source(&base, at, 0.5 * limit), at);
    eprintln!(
        "limit {limit:.0} cps at 1 m at ({:.2}, {:.2}): claimed in {at_half}/{RUNS} at half",
        at.x, at.y
    );
    assert!(
        at_half * 10 <= RUNS as usize,
        "{at_half}/{RUNS} at half the limit"
    );
}

#[test]
fn a_source_at_the_limit_is_found() {
    let base = empty_site();
    let (at, limit) = worst_interior_point(&base);
    let at_limit = found(&with_source(&base, at, limit), at);
    eprintln!(
        "limit {limit:.0} cps at 1 m at ({:.2}, {:.2}): found in {at_limit}/{RUNS}",
        at.x, at.y
    );
    assert!(
        at_limit * 10 >= 9 * RUNS as usize,
        "{at_limit}/{RUNS} at the limit"
    );
}

/// `survey.detect_white`: the survey's own map (the detection stop's)
/// takes, for each reading, the white noise the readings' check has
/// estimated from the readings before it, so the same readings leave
/// every point's limit at least as high as without it, and higher where
/// the background's noise dominates. Without the key the map keeps the
/// counter's variance alone.
#[test]
fn the_survey_map_counts_the_checks_white_noise_when_asked() {
    use radloc_core::math::Pose;
    use radloc_core::rng::Stream;
    use radloc_filter::confirm::{ConfirmConfig, Confirmer};
    use radloc_sim::engine::Engine;

    let seed = RunSeed { seed: 12, run: 0 };
    let map_after = |white: bool| {
        let s = Scenario::load(
            None,
            &[
                "filter.particles=500".into(),
                "survey.stop=\"detection\"".into(),
                format!("survey.detect_white={white}"),
            ],
        )
        .unwrap();
        let ms = simulate_systematic(&s, seed, false);
        let mut engine = Engine::new(&s, seed.rng(Stream::Filter), None);
        for z in &ms {
            let pose = Pose::new(z.x, z.y, z.heading.unwrap_or(0.0));
            engine.step(z, pose).unwrap();
        }
        // The check's own estimate after the same readings: what the map
        // would give the next one.
        let mut check = Confirmer::new(ConfirmConfig::from_scenario(&s).unwrap());
        for z in &ms {
            check.push(z);
        }
        let map = engine.detection().expect("the detection stop keeps a map");
        (map.config().white_var, check.white_variance(), map.limits())
    };
    let (plain_white, _, plain) = map_after(false);
    let (white, expected, counted) = map_after(true);
    assert_eq!(plain_white, 0.0);
    assert!(expected > 0.0, "the check estimates some white noise");
    assert_eq!(white.to_bits(), expected.to_bits());
    assert_eq!(plain.len(), counted.len());
    let (mut higher, mut lower) = (0, 0);
    for (a, b) in plain.iter().zip(&counted) {
        if a.is_finite() && b.is_finite() {
            higher += usize::from(b > a);
            lower += usize::from(b < a);
        }
    }
    assert_eq!(lower, 0, "white noise never lowers a limit");
    assert!(
        higher * 2 > plain.len(),
        "{higher} of {} points higher",
        plain.len()
    );
}
