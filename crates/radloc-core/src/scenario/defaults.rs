//! Every key of a scenario file with its default and meaning, as a
//! commented TOML file (`radloc scenario --defaults`).
//!
//! The values are the `Default`s of the raw tables ([`super::raw`]),
//! serialised, so they cannot drift from what a scenario without the key
//! gets; [`KEYS`] gives the meaning of each, and a test checks that it
//! names every key of every table and no other.

use super::raw::{RawBackground, RawDetector, RawFilter, RawPlanner, RawRobot, RawSurvey};

/// A table of the scenario file, its meaning, and the meaning of each of
/// its keys (in the order printed).
pub struct TableDoc {
    pub table: &'static str,
    pub about: &'static str,
    pub keys: &'static [(&'static str, &'static str)],
}

/// The parameter tables and their keys (algorithm.md §9 for the paper's
/// values).
pub const KEYS: &[TableDoc] = &[
    TableDoc {
        table: "background",
        about: "The site's background radiation (algorithm.md §7).",
        keys: &[
            ("rate", "Mean background count rate (cps)."),
            (
                "variation_sigma",
                "Standard deviation of the site's smooth background field (cps); 0: uniform.",
            ),
            ("variation_length", "Correlation length of that field (m)."),
            (
                "field_seed",
                "Seed of the field: the site's terrain, the same for every run.",
            ),
            (
                "no_source_mean",
                "Mean of the Gaussian readings of a no-source survey (cps).",
            ),
            (
                "no_source_sigma",
                "Standard deviation of those readings (cps).",
            ),
        ],
    },
    TableDoc {
        table: "detector",
        about: "The detector on the robot.",
        keys: &[
            ("height", "Height D of the detector above the ground (m)."),
            (
                "dead_time",
                "Paralyzable dead time τ of the summed channel (s); 0: none.",
            ),
            ("sample_period", "Sample period Δt (s)."),
            (
                "counts",
                "Simulated counter: \"paralyzable\" (exact) or \"poisson\".",
            ),
        ],
    },
    TableDoc {
        table: "robot",
        about: "The robot's motion.",
        keys: &[
            (
                "actions",
                "Candidate actions [v, ω]: linear speed (m/s, positive) and turn rate (rad/s).",
            ),
            (
                "start",
                "Where an active survey starts: \"random-vertex\" (drawn from the seed), \"vertex:K\" or a position [x, y].",
            ),
            (
                "turn_rate",
                "Turn rate of a turn in place when no forward action is feasible (rad/s).",
            ),
        ],
    },
    TableDoc {
        table: "survey",
        about: "Cells, the systematic survey, and when a survey ends.",
        keys: &[
            ("cell_size", "Cell size δ (m)."),
            (
                "min_samples_per_cell",
                "Samples s_min that make a cell visited.",
            ),
            ("line_spacing", "Line spacing of the systematic survey (m)."),
            ("speed", "Speed of the systematic survey (m/s)."),
            (
                "max_iterations",
                "Iteration cap of an active survey; 0: 4 × the systematic survey's samples.",
            ),
            (
                "stop",
                "When an active survey ends: \"cells\" (every free cell visited, the paper's) or \"detection\" (the detection limit at or below detect_intensity over the free region).",
            ),
            (
                "detect_intensity",
                "Target detection limit (cps at 1 m) of survey.stop = \"detection\" and of the map's area fraction.",
            ),
            (
                "detect_confidence",
                "Probability of detection the detection limits are stated at.",
            ),
            (
                "detect_grid",
                "Grid spacing of the detection-limit map (m); 0: automatic (0.5 m, coarser on large sites).",
            ),
            (
                "detect_exclusion",
                "Points this close to a found source are masked in the detection-limit map (m).",
            ),
            (
                "detect_area",
                "Fraction of the free, unmasked area that must be at or below detect_intensity for stop = \"detection\" (1: all of it; corners the robot keeps away from may never be).",
            ),
            (
                "detect_white",
                "The survey's own detection-limit map (the detection stop's and the planners') counts the white over-dispersion the readings' check estimates, as the final map does: longer surveys whose stop is closer to the final map's statement (false: the counter's variance alone; ignored without that check: filter.method = \"paper\" or filter.confirm_move = 0).",
            ),
        ],
    },
    TableDoc {
        table: "filter",
        about: "The particle filter (the paper's Table 1).",
        keys: &[
            ("particles", "Number of particles N."),
            ("max_sources", "Most sources per particle r_max (1 to 64)."),
            ("background_min", "Background prior λ_B,min (cps)."),
            ("background_max", "Background prior λ_B,max (cps)."),
            ("intensity_shape", "Intensity prior: Gamma shape α."),
            (
                "intensity_scale",
                "Intensity prior: Gamma scale β (cps at 1 m).",
            ),
            ("kappa", "Variance factor κ of the likelihood kernel."),
            (
                "resample_threshold",
                "Resampling threshold N_thr on the effective sample size.",
            ),
            ("xi", "Bandwidth divisor ξ of the regularisation."),
            ("birth_probability", "Birth probability p_B."),
            ("death_probability", "Death probability p_D."),
            (
                "birth_sigma",
                "Position spread σ_birth of a newborn source (m).",
            ),
            (
                "birth_proposal",
                "Newborn intensity proposal: \"measured\" (the paper's) or \"dead-time-aware\".",
            ),
            (
                "valid_variance",
                "Variance (m²) under which an estimated source is valid, in both axes.",
            ),
            (
                "method",
                "\"refined\": the filter, then a batch fit of every measurement at the end; \"paper\": the paper's filter alone.",
            ),
            (
                "background_variation",
                "σ_f (cps): the smooth background variation the refinement allows (0: a constant background).",
            ),
            (
                "background_length",
                "ℓ (m): the correlation length of that variation.",
            ),
            (
                "refine_min_gain",
                "Least gain (nats) of a source the refinement keeps (with the information criterion's 3/2 ln n).",
            ),
            (
                "history_moves",
                "Sweeps of moves checked against every measurement so far at each resampling (0: the paper's unchecked regularisation; ignored with method = \"paper\").",
            ),
            (
                "kernel",
                "Variance of the likelihood kernel: \"paper\" (κλ'/Δt, eq. 8) or \"reading\" (κ·ν/Δt, the reading's own).",
            ),
            (
                "confirm_move",
                "During the survey a valid hypothesis is reported valid only when a local fit of the readings within 6 m lands within this distance (m) of it (0: the filter's validity alone; ignored with method = \"paper\").",
            ),
            (
                "confirm_sd",
                "... and pins its position to this standard deviation (m) or better.",
            ),
            (
                "confirm_report",
                "Where a confirmed source is reported during the survey: \"fit\" (the local fit's position and intensity) or \"filter\" (the filter's own).",
            ),
        ],
    },
    TableDoc {
        table: "planner",
        about: "The active planner: local entropy planner, global curiosity planner, the switch.",
        keys: &[
            (
                "kind",
                "\"paper\": the paper's planner (entropy, curiosity, switch); \"detection\": targets by the detection-limit map, no local planner; \"sweep\": a lawn-mower at sweep_spacing, then the detection planner's targets.",
            ),
            (
                "switch_threshold",
                "Switch threshold ŵ_thr on the relative mean unnormalised weight.",
            ),
            (
                "boundary_radius",
                "Repulsion radius R_R of the outer boundary (m).",
            ),
            (
                "obstacle_radius",
                "Repulsion radius R_O of the obstacles (m).",
            ),
            ("a", "Weight a of the criterion f(u)."),
            ("b", "Weight b of the repulsion g(u)."),
            (
                "entropy_scaling",
                "Rescaling of the entropy: \"max\" (the paper's) or \"min-max\".",
            ),
            ("neighbourhood", "Cell graph of the global planner: 8 or 4."),
            (
                "path_check_step",
                "Spacing at which an action's path is checked against the region (m).",
            ),
            (
                "target",
                "Global target: \"most-curious\" (unvisited cell), \"most-curious-any\" (the paper's literal rule), \"cheapest\" or \"curiosity-per-cost\".",
            ),
            (
                "steering",
                "Steering behind obstacles: \"lookahead\" (farthest visible point of the free path) or \"next-cell\".",
            ),
            (
                "carrot",
                "Largest distance from the robot to its steering point (m); 0: no limit.",
            ),
            (
                "curiosity_cost",
                "Curiosity term δ·C̄/(C_j + ε) in the path cost (the paper's) or not.",
            ),
            (
                "curiosity_tie",
                "Relative tolerance of curiosity ties: the cheapest of the tied cells wins; 0: exact ties only.",
            ),
            (
                "sweep_spacing",
                "Line spacing of the sweep planner's lawn-mower (m; kind = \"sweep\").",
            ),
            (
                "sweep_angle",
                "Angle of the sweep planner's lines to the x axis (degrees; 90: lines along y).",
            ),
            (
                "sweep_detour",
                "Path cost (m) within which the sweep planner turns aside to a cell that the rest of its lawn-mower leaves above the detection target (a detour now, not a return trip after the sweep); 0: never.",
            ),
            (
                "sweep_loop",
                "Clearance (m) of a lap of the boundary the sweep drives before its lines, which then cover the region inside the lap; 0: no lap.",
            ),
            (
                "sweep_inset",
                "With a lap (sweep_loop > 0): how much further in (m) the lines end and turn, the lap covering the strip between; 0: at the lap.",
            ),
            (
                "sweep_track",
                "Decisions ahead (1 to 4) the sweep's path follower looks: it takes the first action of the feasible sequence that stays nearest a point moving along the path at full speed; 0: it steers at a point ahead on the path like the other planners.",
            ),
        ],
    },
];

/// The defaults of the parameter tables, as TOML tables by name.
pub fn default_tables() -> Vec<(&'static str, toml::Table)> {
    fn table<T: serde::Serialize>(v: T) -> toml::Table {
        toml::Table::try_from(v).expect("a default table serialises")
    }
    vec![
        ("background", table(RawBackground::default())),
        ("detector", table(RawDetector::default())),
        ("robot", table(RawRobot::default())),
        ("survey", table(RawSurvey::default())),
        ("filter", table(RawFilter::default())),
        ("planner", table(RawPlanner::default())),
    ]
}

const HEAD: &str = "\
# Every key of a radloc scenario file, with its default and its meaning.
# Only [region] is required; every other table and key may be left out, and
# then takes the value shown here (the paper's). Units: m, s, cps.

# name = \"my-site\"        # shown in reports (default: \"unnamed\")
# description = \"...\"     # one line for people

# [region]                # required
# boundary = [[0.0, 0.0], [20.0, 0.0], [20.0, 15.0], [0.0, 15.0]]
#                         # the outer boundary [x, y] (m), open or closed, either orientation
# obstacles = [[[6.0, 6.0], [8.0, 6.0], [8.0, 8.0], [6.0, 8.0]]]
#                         # rings inside the boundary (default: none)
# geojson = \"site.geojson\" # instead of boundary: a GeoJSON Polygon (WGS 84, or
#                         # metric with \"radloc:metric\": true); also `region = \"site.geojson\"`

# [[sources]]             # optional ground truth, for the simulator and the scores
# position = [12.5, 6.5]  # m
# intensity = 19000.0     # mean count rate at 1 m (cps)
# label = \"S1\"            # default: S1, S2, ... in order
# nuclide = \"Cs-137\"      # optional, for people
# activity_mbq = 80.0     # optional, for people
";

/// The commented TOML of every key with its default (module docs). As
/// TOML it holds the parameter tables with their default values; the
/// region and sources, which have none, are shown in comments.
///
/// ```
/// let text = radloc_core::scenario::defaults::defaults_toml();
/// let t: toml::Table = toml::from_str(&text).unwrap();
/// assert_eq!(t["filter"]["particles"].as_integer(), Some(10_000));
/// ```
pub fn defaults_toml() -> String {
    let mut out = String::from(HEAD);
    let defaults = default_tables();
    for doc in KEYS {
        let (_, values) = defaults
            .iter()
            .find(|(name, _)| *name == doc.table)
            .expect("every documented table has defaults");
        out.push_str(&format!("\n# {}\n[{}]\n", doc.about, doc.table));
        for (key, meaning) in doc.keys {
            let v = values
                .get(*key)
                .unwrap_or_else(|| panic!("{}.{key} is documented but has no default", doc.table));
            out.push_str(&format!("# {meaning}\n{key} = {v}\n"));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_is_documented_once_and_only_keys_that_exist() {
        let defaults = default_tables();
        assert_eq!(
            KEYS.iter().map(|d| d.table).collect::<Vec<_>>(),
            defaults.iter().map(|(n, _)| *n).collect::<Vec<_>>()
        );
        for (doc, (_, values)) in KEYS.iter().zip(&defaults) {
            let mut documented: Vec<&str> = doc.keys.iter().map(|(k, _)| *k).collect();
            documented.sort_unstable();
            let n = documented.len();
            documented.dedup();
            assert_eq!(n, documented.len(), "[{}]: a key twice", doc.table);
            let mut keys: Vec<&str> = values.keys().map(String::as_str).collect();
            keys.sort_unstable();
            assert_eq!(documented, keys, "[{}]", doc.table);
            assert!(doc.keys.iter().all(|(_, m)| !m.is_empty()));
        }
    }

    #[test]
    fn the_printed_tables_are_the_defaults_key_for_key() {
        let printed: toml::Table = toml::from_str(&defaults_toml()).unwrap();
        let defaults = default_tables();
        assert_eq!(printed.len(), defaults.len(), "only the parameter tables");
        for (name, values) in &defaults {
            assert_eq!(printed[*name].as_table(), Some(values), "[{name}]");
        }
    }

    #[test]
    fn the_printed_file_with_a_region_is_the_default_scenario() {
        use crate::Scenario;
        let region = "[region]\nboundary = [[0,0],[12,0],[12,12],[0,12]]\n";
        let text = format!("{}\n{region}", defaults_toml());
        let printed = Scenario::from_toml_str(&text, "defaults.toml", None, &[]).unwrap();
        let bare = Scenario::from_toml_str(region, "bare.toml", None, &[]).unwrap();
        let params = |s: &Scenario| {
            format!(
                "{:?} {:?} {:?} {:?} {:?} {:?}",
                s.background, s.detector, s.robot, s.survey, s.filter, s.planner
            )
        };
        assert_eq!(params(&printed), params(&bare));
        assert!(printed.sources.is_empty());
        // A changed value is seen (the comparison can fail).
        let edited = text.replace("particles = 10000", "particles = 999");
        let s = Scenario::from_toml_str(&edited, "edited.toml", None, &[]).unwrap();
        assert_eq!(s.filter.particles, 999);
        assert_ne!(params(&s), params(&bare));
    }
}
