//! Scenario files as parsed, before validation. Every table and key is
//! optional except `[region]`; the defaults are the paper's values
//! (algorithm.md §9). Unknown keys are rejected.

use serde::{Deserialize, Serialize};

/// A scenario file as parsed.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawScenario {
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default)]
    pub description: Option<String>,
    /// Either a table (`boundary`, `obstacles`, or `geojson = "file"`) or a
    /// path to a GeoJSON file.
    pub region: toml::Value,
    #[serde(default)]
    pub sources: Vec<RawSource>,
    #[serde(default)]
    pub background: RawBackground,
    #[serde(default)]
    pub detector: RawDetector,
    #[serde(default)]
    pub robot: RawRobot,
    #[serde(default)]
    pub survey: RawSurvey,
    #[serde(default)]
    pub filter: RawFilter,
    #[serde(default)]
    pub planner: RawPlanner,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawRegionTable {
    #[serde(default)]
    pub boundary: Option<Vec<[f64; 2]>>,
    #[serde(default)]
    pub obstacles: Vec<Vec<[f64; 2]>>,
    /// A GeoJSON file holding the region, relative to the scenario file.
    #[serde(default)]
    pub geojson: Option<String>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawSource {
    pub position: [f64; 2],
    /// Mean count rate at 1 m (cps).
    pub intensity: f64,
    #[serde(default)]
    pub label: Option<String>,
    #[serde(default)]
    pub nuclide: Option<String>,
    #[serde(default)]
    pub activity_mbq: Option<f64>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawBackground {
    /// Mean background (cps).
    pub rate: f64,
    /// Standard deviation of the site's smooth background field (cps).
    pub variation_sigma: f64,
    /// Correlation length of that field (m).
    pub variation_length: f64,
    /// Seed of the site's field (the terrain, the same for every run).
    pub field_seed: u64,
    /// Mean of the no-source Gaussian readings (cps).
    pub no_source_mean: f64,
    /// Standard deviation of the no-source Gaussian readings (cps).
    pub no_source_sigma: f64,
}

impl Default for RawBackground {
    fn default() -> Self {
        Self {
            rate: 500.0,
            variation_sigma: 65.0,
            variation_length: 3.0,
            field_seed: 1,
            no_source_mean: 500.0,
            no_source_sigma: 70.0,
        }
    }
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawDetector {
    /// Detector height above the ground (m).
    pub height: f64,
    /// Paralyzable dead time of the summed channel (s).
    pub dead_time: f64,
    /// Sample period Δt (s).
    pub sample_period: f64,
    /// Simulated counter: "paralyzable" or "poisson".
    pub counts: String,
}

impl Default for RawDetector {
    fn default() -> Self {
        Self {
            height: 0.5,
            dead_time: 2e-5,
            sample_period: 1.0,
            counts: "paralyzable".into(),
        }
    }
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawRobot {
    /// Candidate actions (v m/s, ω rad/s).
    pub actions: Vec<[f64; 2]>,
    /// "random-vertex", "vertex:K" or a position [x, y].
    pub start: toml::Value,
    /// Angular rate of a turn in place when no forward action is feasible (rad/s).
    pub turn_rate: f64,
}

impl Default for RawRobot {
    fn default() -> Self {
        use std::f64::consts::PI;
        Self {
            actions: vec![
                [0.6, 0.0],
                [0.5, PI / 8.0],
                [0.5, -PI / 8.0],
                [0.4, PI / 4.0],
                [0.4, -PI / 4.0],
            ],
            start: toml::Value::String("random-vertex".into()),
            turn_rate: PI / 4.0,
        }
    }
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawSurvey {
    /// Cell size δ (m).
    pub cell_size: f64,
    /// Samples that make a cell visited (s_min).
    pub min_samples_per_cell: usize,
    /// Systematic survey line spacing (m).
    pub line_spacing: f64,
    /// Systematic survey speed (m/s).
    pub speed: f64,
    /// Iteration cap of an active survey; 0 = 4 × the systematic sample count.
    pub max_iterations: usize,
    /// When an active survey ends: "cells" (every free cell visited) or
    /// "detection" (the detection limit at or below `detect_intensity`
    /// over the free region).
    pub stop: String,
    /// Target detection limit (cps at 1 m).
    pub detect_intensity: f64,
    /// Probability of detection the limit is stated at.
    pub detect_confidence: f64,
    /// Grid spacing of the detection-limit map (m); 0: automatic.
    pub detect_grid: f64,
    /// Points this close to a found source are masked in the map (m).
    pub detect_exclusion: f64,
    /// Fraction of the free, unmasked area that must be at or below
    /// `detect_intensity` for `stop = "detection"`.
    pub detect_area: f64,
    /// The survey's own map (stop rule, planners) counts the white
    /// over-dispersion the readings' check estimates, as the final map does.
    pub detect_white: bool,
}

impl Default for RawSurvey {
    fn default() -> Self {
        Self {
            cell_size: 3.0,
            min_samples_per_cell: 3,
            line_spacing: 1.0,
            speed: 0.6,
            max_iterations: 0,
            stop: "cells".into(),
            detect_intensity: 1000.0,
            detect_confidence: 0.95,
            detect_grid: 0.0,
            detect_exclusion: 1.0,
            detect_area: 1.0,
            detect_white: false,
        }
    }
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawFilter {
    /// Number of particles N.
    pub particles: usize,
    /// Most sources per particle r_max.
    pub max_sources: usize,
    /// Background prior λ_B,min (cps).
    pub background_min: f64,
    /// Background prior λ_B,max (cps).
    pub background_max: f64,
    /// Intensity prior Gamma shape α.
    pub intensity_shape: f64,
    /// Intensity prior Gamma scale β (cps at 1 m).
    pub intensity_scale: f64,
    /// Variance factor κ of the likelihood kernel.
    pub kappa: f64,
    /// Resampling threshold N_thr on N_eff.
    pub resample_threshold: f64,
    /// Bandwidth divisor ξ.
    pub xi: f64,
    /// Birth probability p_B.
    pub birth_probability: f64,
    /// Death probability p_D.
    pub death_probability: f64,
    /// Newborn position spread σ_birth (m).
    pub birth_sigma: f64,
    /// Newborn intensity proposal: "measured" (paper) or "dead-time-aware".
    pub birth_proposal: String,
    /// Variance (m²) under which a hypothesis is valid, in both axes.
    pub valid_variance: f64,
    /// "paper": the paper's filter alone; "refined": the paper's filter,
    /// then a batch fit of every measurement at the end of the survey.
    pub method: String,
    /// σ_f (cps): the smooth background variation the refinement allows.
    pub background_variation: f64,
    /// ℓ (m): its correlation length.
    pub background_length: f64,
    /// Least gain (nats) of a source the refinement keeps.
    pub refine_min_gain: f64,
    /// Sweeps of moves checked against every measurement so far at each
    /// resampling (0: the paper's unchecked regularisation). Used only
    /// with method = "refined".
    pub history_moves: usize,
    /// The variance of the likelihood kernel: "paper" (κλ'/Δt, the
    /// particle's expected rate) or "reading" (κ·ν/Δt, the reading's).
    pub kernel: String,
    /// During the survey a hypothesis the filter holds valid is reported
    /// valid only when a local fit of the readings about it lands within
    /// this distance (m) of it (0: the filter's validity alone). Used only
    /// with method = "refined".
    pub confirm_move: f64,
    /// ... and pins its position to this standard deviation (m) or better.
    pub confirm_sd: f64,
    /// Where a confirmed hypothesis is reported: "fit" (the local fit's
    /// position and intensity) or "filter" (the filter's own).
    pub confirm_report: String,
}

impl Default for RawFilter {
    fn default() -> Self {
        Self {
            particles: 10_000,
            max_sources: 10,
            background_min: 250.0,
            background_max: 750.0,
            intensity_shape: 2.0,
            intensity_scale: 12_000.0,
            kappa: 225.0,
            resample_threshold: 2000.0,
            xi: 2.55,
            birth_probability: 1.0 / 100.0,
            death_probability: 1.0 / 600.0,
            birth_sigma: 2.0,
            birth_proposal: "measured".into(),
            valid_variance: 1.5,
            method: "refined".into(),
            background_variation: 65.0,
            background_length: 3.0,
            refine_min_gain: 12.0,
            history_moves: 0,
            kernel: "paper".into(),
            confirm_move: 1.0,
            confirm_sd: 0.5,
            confirm_report: "fit".into(),
        }
    }
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawPlanner {
    /// "paper": the paper's active planner (entropy, curiosity, switch);
    /// "detection": the global target by the detection-limit map;
    /// "sweep": a lawn-mower at `sweep_spacing`, then the detection targets.
    pub kind: String,
    /// Switch threshold ŵ_thr on the relative mean unnormalised weight.
    pub switch_threshold: f64,
    /// Repulsion radius of the outer boundary R_R (m).
    pub boundary_radius: f64,
    /// Repulsion radius of the obstacles R_O (m).
    pub obstacle_radius: f64,
    /// Weight a of the criterion f(u).
    pub a: f64,
    /// Weight b of the repulsion g(u).
    pub b: f64,
    /// Rescaling of the entropy: "max" (paper) or "min-max".
    pub entropy_scaling: String,
    /// Cell graph of the global planner: 8 or 4.
    pub neighbourhood: u32,
    /// Spacing (m) at which an action's path is checked against the region.
    pub path_check_step: f64,
    /// Global planner's target: "most-curious" (the most curious unvisited
    /// cell), "most-curious-any" (the path to the most curious cell,
    /// visited or not), "cheapest" (the unvisited cell of lowest path cost)
    /// or "curiosity-per-cost".
    pub target: String,
    /// Steering behind obstacles: "lookahead" (farthest visible point of the
    /// shortest free path) or "next-cell" (centre of the next A* cell).
    pub steering: String,
    /// Largest distance (m) from the robot to its steering point; 0: none.
    pub carrot: f64,
    /// Curiosity term δ·C̄/(C_j + ε) in the path cost (paper) or not.
    pub curiosity_cost: bool,
    /// Relative tolerance of curiosity ties in the target choice: unvisited
    /// cells within it of the most curious one are tied, and the cheapest
    /// to reach wins. 0: exact ties only.
    pub curiosity_tie: f64,
    /// Line spacing (m) of the sweep planner's lawn-mower
    /// (`kind = "sweep"`).
    pub sweep_spacing: f64,
    /// Angle (degrees) of the sweep planner's lines to the x axis.
    pub sweep_angle: f64,
    /// Path cost (m) within which the sweep planner turns aside to a
    /// cell the rest of its lawn-mower leaves above the target; 0: never.
    pub sweep_detour: f64,
    /// Clearance (m) of a lap of the boundary the sweep drives before its
    /// lines (then over the region inside the lap); 0: no lap.
    pub sweep_loop: f64,
    /// How much further in (m) than the lap the sweep's lines end and
    /// turn (with `sweep_loop` > 0); 0: at the lap.
    pub sweep_inset: f64,
    /// Decisions ahead the sweep's path follower looks; 0: it steers at a
    /// point ahead on the path like the other planners.
    pub sweep_track: usize,
}

impl Default for RawPlanner {
    fn default() -> Self {
        Self {
            kind: "paper".into(),
            switch_threshold: 0.35,
            boundary_radius: 1.5,
            obstacle_radius: 1.0,
            a: 1.0,
            b: 1.0,
            entropy_scaling: "max".into(),
            neighbourhood: 8,
            path_check_step: 0.05,
            target: "most-curious".into(),
            steering: "lookahead".into(),
            carrot: 1.5,
            curiosity_cost: true,
            curiosity_tie: 0.01,
            sweep_spacing: 2.0,
            sweep_angle: 90.0,
            sweep_detour: 6.0,
            sweep_loop: 0.0,
            sweep_inset: 0.0,
            sweep_track: 0,
        }
    }
}
