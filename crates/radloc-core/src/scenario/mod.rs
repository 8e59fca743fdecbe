//! Scenario files: parse (raw structs, unknown keys rejected), apply
//! `--set KEY=VALUE` overrides, then validate into a [`Scenario`] whose
//! invariants the algorithms rely on.
//!
//! The reference site of the paper is built in: [`Scenario::reference_site`].

pub mod defaults;
pub mod generate;
mod geojson_region;
pub mod raw;

use crate::geometry::{CellGrid, GeometryError, Region};
use crate::limits;
use crate::math::{Point, Real};
use crate::num::{Compact, count};
use crate::physics::Source;
use raw::RawRegionTable;
pub use raw::RawScenario;
use serde::Serialize;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The reference site's scenario text, as built into the binary.
pub const REFERENCE_SITE_TOML: &str = include_str!("../../../../scenarios/reference-site.toml");

/// Name under which the built-in scenario is reported.
pub const BUILTIN_NAME: &str = "<built-in reference-site>";

/// A scenario that failed to load; its message names the file and, where
/// known, the line or field.
#[derive(Debug, Error)]
pub enum ScenarioError {
    // The cause is part of the message (and not a `source()`), so that a
    // printed error chain does not repeat it.
    #[error("{file}: cannot read: {error}")]
    Io { file: String, error: std::io::Error },
    #[error("{file}:{line}: {message}")]
    Parse {
        file: String,
        line: usize,
        message: String,
    },
    /// An invalid value; `key` names the parameters it is about
    /// (space-separated), so that an override can be blamed for it.
    #[error("{file}: {message}")]
    Invalid {
        file: String,
        key: String,
        message: String,
    },
    #[error("{file}: region: {error}")]
    Geometry { file: String, error: GeometryError },
    #[error("--set {assignment}: {message}")]
    Override { assignment: String, message: String },
}

/// A true source of a scenario (ground truth for the simulator and the
/// evaluation only).
#[derive(Debug, Clone, Serialize)]
pub struct TrueSource {
    pub label: String,
    pub position: Point,
    /// Mean count rate at 1 m (cps).
    pub intensity: Real,
    pub nuclide: Option<String>,
    pub activity_mbq: Option<Real>,
}

impl TrueSource {
    pub fn source(&self) -> Source {
        Source {
            x: self.position.x,
            y: self.position.y,
            intensity: self.intensity,
        }
    }
}

/// The site's background (algorithm.md §7).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BackgroundParams {
    pub rate: Real,
    pub variation_sigma: Real,
    pub variation_length: Real,
    pub field_seed: u64,
    pub no_source_mean: Real,
    pub no_source_sigma: Real,
}

/// How the simulator counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CountModel {
    Paralyzable,
    Poisson,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct DetectorParams {
    /// D (m).
    pub height: Real,
    /// τ (s).
    pub dead_time: Real,
    /// Δt (s).
    pub sample_period: Real,
    pub counts: CountModel,
}

/// Where an active survey starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StartSpec {
    /// A boundary vertex drawn from the run's seed.
    RandomVertex,
    /// Boundary vertex K.
    Vertex(usize),
    /// A given position.
    Position(Point),
}

#[derive(Debug, Clone, Serialize)]
pub struct RobotParams {
    /// Candidate actions (v m/s, ω rad/s).
    pub actions: Vec<(Real, Real)>,
    pub start: StartSpec,
    /// Turn-in-place angular rate (rad/s).
    pub turn_rate: Real,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct SurveyParams {
    pub cell_size: Real,
    pub min_samples_per_cell: usize,
    pub line_spacing: Real,
    pub speed: Real,
    /// 0: 4 × the systematic survey's sample count.
    pub max_iterations: usize,
    pub stop: StopRule,
    /// Target detection limit (cps at 1 m).
    pub detect_intensity: Real,
    /// Probability of detection the limits are stated at (0.5 to 0.999 999).
    pub detect_confidence: Real,
    /// Grid spacing of the detection-limit map (m); 0: automatic.
    pub detect_grid: Real,
    /// Masking radius around found sources in the map (m).
    pub detect_exclusion: Real,
    /// Fraction of the free, unmasked area that must be at the target.
    pub detect_area: Real,
    /// The survey's map counts the readings' white over-dispersion.
    pub detect_white: bool,
}

/// When an active survey ends (besides the iteration cap).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopRule {
    /// The paper's: every free cell holds s_min samples.
    Cells,
    /// The detection limit is at or below `survey.detect_intensity` over
    /// the free region.
    Detection,
}

/// Which active planner drives the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlannerKindParam {
    /// The paper's: entropy-based local planner, curiosity-based global
    /// planner and the switch between them.
    Paper,
    /// Global targets by the detection-limit map: the free cell whose
    /// visit lowers the map most per metre of path; no local planner.
    Detection,
    /// A lawn-mower sweep at `planner.sweep_spacing`, then the detection
    /// planner's targets for what the sweep left above the target.
    Sweep,
}

/// How newborn source intensities are proposed (algorithm.md §3.5 step 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BirthProposal {
    /// The paper's: λ ~ Poisson(ν_t·(d² + D²)).
    Measured,
    /// The lower true rate −W₀(−τν)/τ instead of ν.
    DeadTimeAware,
}

/// Which localization method makes the final estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FilterMethod {
    /// The paper's particle filter alone.
    Paper,
    /// The paper's filter, then a batch maximum-likelihood fit of every
    /// measurement at the end (radloc_filter::refine).
    Refined,
}

/// The variance of the filter's likelihood kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum KernelForm {
    /// The paper's eq. 8: variance κλ'/Δt of the particle's expected
    /// detected rate λ' (its −½ ln λ' pulls the fit κ/2 below the data).
    Paper,
    /// The reading's variance κ·max(ν, 1)/Δt, the same for every
    /// particle: weighted least squares, without that pull.
    Reading,
}

/// The particle filter's parameters (paper Table 1).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FilterParams {
    pub particles: usize,
    pub max_sources: usize,
    pub background_min: Real,
    pub background_max: Real,
    pub intensity_shape: Real,
    pub intensity_scale: Real,
    pub kappa: Real,
    pub resample_threshold: Real,
    pub xi: Real,
    pub birth_probability: Real,
    pub death_probability: Real,
    pub birth_sigma: Real,
    pub birth_proposal: BirthProposal,
    pub valid_variance: Real,
    pub method: FilterMethod,
    /// σ_f (cps) and ℓ (m) of the background field the refinement allows.
    pub background_variation: Real,
    pub background_length: Real,
    /// Least gain (nats) of a source the refinement keeps.
    pub refine_min_gain: Real,
    /// Sweeps of moves checked against the whole measurement history at
    /// each resampling (0: the paper's regularisation, unchecked).
    pub history_moves: usize,
    /// The variance of the likelihood kernel.
    pub kernel: KernelForm,
    /// The local fit's largest move (m) from a hypothesis it confirms (0:
    /// no confirmation).
    pub confirm_move: Real,
    /// The local fit's largest position sd (m) for a confirmation.
    pub confirm_sd: Real,
    /// A confirmed hypothesis is reported at its local fit (else at the
    /// filter's own position and intensity).
    pub confirm_at_fit: bool,
}

/// The confirmation the reported estimate gets ([`FilterParams::confirmation`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Confirmation {
    /// Largest move (m) of the local fit from the hypothesis.
    pub max_move: Real,
    /// Largest sd (m) of the fit's position.
    pub max_sd: Real,
    /// Report a confirmed hypothesis at its fit.
    pub at_fit: bool,
}

impl FilterParams {
    /// The checked sweeps the filter runs: `history_moves` under the
    /// refined method, none under the paper's.
    pub fn checked_sweeps(&self) -> usize {
        match self.method {
            FilterMethod::Paper => 0,
            FilterMethod::Refined => self.history_moves,
        }
    }

    /// The confirmation the reported estimate gets: under the refined
    /// method with `confirm_move` > 0; none under the paper's.
    pub fn confirmation(&self) -> Option<Confirmation> {
        match self.method {
            FilterMethod::Refined if self.confirm_move > 0.0 => Some(Confirmation {
                max_move: self.confirm_move,
                max_sd: self.confirm_sd,
                at_fit: self.confirm_at_fit,
            }),
            _ => None,
        }
    }

    /// The kernel the filter uses: `kernel` under the refined method, the
    /// paper's under the paper's.
    pub fn kernel_form(&self) -> KernelForm {
        match self.method {
            FilterMethod::Paper => KernelForm::Paper,
            FilterMethod::Refined => self.kernel,
        }
    }
}

/// Entropy rescaling of the local planner (algorithm.md §5.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum EntropyScaling {
    Max,
    MinMax,
}

/// The global planner's target rule (algorithm.md §5.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TargetRule {
    /// algorithm.md's Decision: the most curious unvisited cell.
    MostCurious,
    /// The paper's words: the path to the most curious cell, visited or
    /// not, and its first unvisited cell.
    MostCuriousAny,
    /// The unvisited cell of the lowest path cost.
    Cheapest,
    /// The unvisited cell of the highest curiosity per path cost.
    CuriosityPerCost,
}

/// Where the global planner steers when the sub-goal is behind an obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SteeringRule {
    /// The farthest visible point of the shortest free path.
    Lookahead,
    /// The centre of the next cell on the A* path (algorithm.md §5.5).
    NextCell,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct PlannerParams {
    pub kind: PlannerKindParam,
    pub switch_threshold: Real,
    pub boundary_radius: Real,
    pub obstacle_radius: Real,
    pub a: Real,
    pub b: Real,
    pub entropy_scaling: EntropyScaling,
    pub eight_connected: bool,
    pub path_check_step: Real,
    pub target: TargetRule,
    pub steering: SteeringRule,
    /// Largest robot-to-steering-point distance (m); None: no limit.
    pub carrot: Option<Real>,
    pub curiosity_cost: bool,
    /// Relative tolerance under which two curiosities count as equal when
    /// the global planner picks its target (0: exact).
    pub curiosity_tie: Real,
    /// Line spacing (m) of the sweep planner's lawn-mower.
    pub sweep_spacing: Real,
    /// Angle (degrees) of the sweep planner's lines to the x axis.
    pub sweep_angle: Real,
    /// Path cost (m) within which the sweep planner turns aside to a cell
    /// the rest of its lawn-mower leaves above the target (0: never).
    pub sweep_detour: Real,
    /// Clearance (m) of the sweep's lap of the boundary before its lines
    /// (0: no lap).
    pub sweep_loop: Real,
    /// How much further in (m) than the lap the sweep's lines end and turn.
    pub sweep_inset: Real,
    /// Decisions ahead the sweep's path follower looks (0: steer at a point
    /// ahead on the path, like the other planners).
    pub sweep_track: usize,
}

/// A validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    /// Where it came from (a path, or [`BUILTIN_NAME`]).
    pub origin: String,
    pub region: Region,
    pub sources: Vec<TrueSource>,
    pub background: BackgroundParams,
    pub detector: DetectorParams,
    pub robot: RobotParams,
    pub survey: SurveyParams,
    pub filter: FilterParams,
    pub planner: PlannerParams,
    /// The parameters as parsed (after overrides), for reports.
    pub raw: RawScenario,
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

fn parse_error(file: &str, text: &str, e: toml::de::Error) -> ScenarioError {
    let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(1);
    ScenarioError::Parse {
        file: file.into(),
        line,
        message: e.message().trim().replace('\n', " "),
    }
}

/// Parses a `--set` value as TOML (number, boolean, array, string), falling
/// back to a bare string.
fn parse_override_value(v: &str) -> toml::Value {
    match toml::from_str::<toml::Table>(&format!("v = {v}")) {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(v.into())),
        Err(_) => toml::Value::String(v.into()),
    }
}

fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), ScenarioError> {
    let err = |m: &str| ScenarioError::Override {
        assignment: assignment.into(),
        message: m.into(),
    };
    let (key, value) = assignment
        .split_once('=')
        .ok_or_else(|| err("expected KEY=VALUE"))?;
    let parts: Vec<&str> = key.trim().split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(err("empty key"));
    }
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| err(&format!("`{p}` is not a table")))?;
    }
    t.insert(
        parts[parts.len() - 1].to_string(),
        parse_override_value(value.trim()),
    );
    Ok(())
}

/// The key of a `KEY=VALUE` assignment.
fn override_key(assignment: &str) -> &str {
    assignment
        .split_once('=')
        .map(|(k, _)| k)
        .unwrap_or(assignment)
        .trim()
}

/// An error about parameters that an override set is reported against that
/// `--set`. The built-in scenario is valid, so an error in it with
/// overrides is theirs even when no key matches.
fn blame_override(e: ScenarioError, file: &str, overrides: &[String]) -> ScenarioError {
    let (keys, message): (Vec<&str>, String) = match &e {
        ScenarioError::Invalid { key, message, .. } => (key.split(' ').collect(), message.clone()),
        ScenarioError::Geometry { error, .. } => (vec!["region"], format!("region: {error}")),
        _ => return e,
    };
    let related = |o: &str, k: &str| {
        o == k
            || k.strip_prefix(o)
                .is_some_and(|rest| rest.starts_with('.') || rest.starts_with('['))
            || o.strip_prefix(k).is_some_and(|rest| rest.starts_with('.'))
    };
    if let Some(a) = overrides
        .iter()
        .rev()
        .find(|a| keys.iter().any(|k| related(override_key(a), k)))
    {
        return ScenarioError::Override {
            assignment: a.clone(),
            message,
        };
    }
    if file == BUILTIN_NAME && !overrides.is_empty() {
        return ScenarioError::Override {
            assignment: overrides.join(" "),
            message,
        };
    }
    e
}

/// The region's coordinates and extent against [`limits`], before any
/// geometry is computed.
fn check_region_size(boundary: &[Point], obstacles: &[Vec<Point>]) -> Result<(), String> {
    let rings = std::iter::once(("the boundary".to_string(), boundary)).chain(
        obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| (format!("obstacle {i}"), o.as_slice())),
    );
    for (name, ring) in rings {
        for (k, p) in ring.iter().enumerate() {
            if p.is_finite()
                && (p.x.abs() > limits::MAX_COORDINATE_M || p.y.abs() > limits::MAX_COORDINATE_M)
            {
                return Err(format!(
                    "region: {name}'s vertex {k} [{}, {}] lies beyond ±{:e} m, the farthest a region's coordinates may reach",
                    Compact(p.x),
                    Compact(p.y),
                    limits::MAX_COORDINATE_M
                ));
            }
        }
    }
    let finite: Vec<&Point> = boundary.iter().filter(|p| p.is_finite()).collect();
    if finite.is_empty() {
        return Ok(());
    }
    let (mut lo, mut hi) = (*finite[0], *finite[0]);
    for p in finite {
        lo = Point::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = Point::new(hi.x.max(p.x), hi.y.max(p.y));
    }
    let (w, h) = (hi.x - lo.x, hi.y - lo.y);
    if w > limits::MAX_EXTENT_M || h > limits::MAX_EXTENT_M {
        return Err(format!(
            "region: the boundary spans {} m × {} m, more than the {} km a region may span",
            Compact(w.round()),
            Compact(h.round()),
            limits::MAX_EXTENT_M / 1000.0
        ));
    }
    Ok(())
}

/// The sizes the survey will allocate or loop over, against [`limits`]:
/// `Err((keys, message))`.
fn check_sizes(
    region: &Region,
    detector: &DetectorParams,
    robot: &RobotParams,
    survey: &SurveyParams,
    planner: &PlannerParams,
) -> Result<(), (&'static str, String)> {
    let (lo, hi) = region.bbox();
    let (w, h) = (hi.x - lo.x, hi.y - lo.y);
    let dt = detector.sample_period;

    let cs = survey.cell_size;
    let cells = (w / cs).ceil().max(1.0) * (h / cs).ceil().max(1.0);
    if cells > limits::MAX_GRID_CELLS {
        return Err((
            "survey.cell_size region",
            format!(
                "survey.cell_size = {} m over the region's {} m × {} m bounding box makes {} grid cells, more than the {} allowed: use a survey.cell_size of at least {} m",
                Compact(cs),
                Compact((w * 10.0).round() / 10.0),
                Compact((h * 10.0).round() / 10.0),
                count(cells),
                count(limits::MAX_GRID_CELLS),
                Compact(((w * h / limits::MAX_GRID_CELLS).sqrt() * 1.01 * 1000.0).ceil() / 1000.0)
            ),
        ));
    }

    for (i, &(v, _)) in robot.actions.iter().enumerate() {
        let len = v * dt;
        let points = len / planner.path_check_step;
        if points > limits::MAX_ARC_POINTS {
            return Err((
                "robot.actions detector.sample_period planner.path_check_step",
                format!(
                    "robot.actions[{i}]: one step of {} m/s × detector.sample_period {} s = {} m, checked every planner.path_check_step = {} m, takes {} points, more than the {} allowed",
                    Compact(v),
                    Compact(dt),
                    Compact(len),
                    Compact(planner.path_check_step),
                    count(points.ceil()),
                    count(limits::MAX_ARC_POINTS)
                ),
            ));
        }
    }

    // Lines `spacing` apart across `extent` (m): at most the allowed number.
    let lines_fit = |key: &'static str, what: &str, spacing: Real, extent: Real, across: &str| {
        let lines = extent / spacing;
        if lines > limits::MAX_SYSTEMATIC_LINES {
            return Err((
                key,
                format!(
                    "{key} = {} m over the region's {} m {across} makes {} {what} lines, more than the {} allowed",
                    Compact(spacing),
                    Compact((extent * 10.0).round() / 10.0),
                    count(lines.ceil()),
                    count(limits::MAX_SYSTEMATIC_LINES)
                ),
            ));
        }
        Ok(())
    };
    let ls = survey.line_spacing;
    lines_fit("survey.line_spacing", "systematic", ls, h, "height")?;
    // The sweep's lines may run at any angle: across the bounding box's
    // diagonal at most.
    lines_fit(
        "planner.sweep_spacing",
        "sweep",
        planner.sweep_spacing,
        w.hypot(h),
        "diagonal",
    )?;
    let path = region.free_area() / ls + w;
    let step = survey.speed * dt;
    let samples = path / step;
    if samples > limits::MAX_SYSTEMATIC_SAMPLES {
        return Err((
            "survey.speed detector.sample_period survey.line_spacing",
            format!(
                "the systematic survey's path of about {} m (survey.line_spacing = {} m), sampled every survey.speed {} m/s × detector.sample_period {} s = {} m, takes about {} samples, more than the {} allowed",
                count(path),
                Compact(ls),
                Compact(survey.speed),
                Compact(dt),
                Compact(step),
                count(samples),
                count(limits::MAX_SYSTEMATIC_SAMPLES)
            ),
        ));
    }
    let turn_steps = std::f64::consts::TAU / (robot.turn_rate * dt);
    if turn_steps > limits::MAX_TURN_STEPS {
        return Err((
            "robot.turn_rate detector.sample_period",
            format!(
                "robot.turn_rate = {} rad/s × detector.sample_period {} s takes {} steps for a full turn in place, more than the {} allowed",
                Compact(robot.turn_rate),
                Compact(dt),
                count(turn_steps.ceil()),
                count(limits::MAX_TURN_STEPS)
            ),
        ));
    }

    Ok(())
}

impl Scenario {
    /// The built-in reference site.
    pub fn reference_site() -> Self {
        Self::from_toml_str(REFERENCE_SITE_TOML, BUILTIN_NAME, None, &[])
            .expect("the built-in scenario is valid")
    }

    /// Loads `path`, or the built-in reference site for `None`, and applies
    /// the `KEY=VALUE` overrides.
    pub fn load(path: Option<&Path>, overrides: &[String]) -> Result<Self, ScenarioError> {
        match path {
            None => Self::from_toml_str(REFERENCE_SITE_TOML, BUILTIN_NAME, None, overrides),
            Some(p) => {
                let file = p.display().to_string();
                let text = std::fs::read_to_string(p).map_err(|source| ScenarioError::Io {
                    file: file.clone(),
                    error: source,
                })?;
                Self::from_toml_str(&text, &file, p.parent(), overrides)
            }
        }
    }

    /// Parses and validates scenario text. `base` resolves relative paths
    /// (a GeoJSON region). An invalid value that came from an override is
    /// reported against that `--set KEY=VALUE`, not against the file.
    pub fn from_toml_str(
        text: &str,
        file: &str,
        base: Option<&Path>,
        overrides: &[String],
    ) -> Result<Self, ScenarioError> {
        let mut raw: RawScenario = toml::from_str(text).map_err(|e| parse_error(file, text, e))?;
        if !overrides.is_empty() {
            let mut table: toml::Table =
                toml::from_str(text).map_err(|e| parse_error(file, text, e))?;
            for a in overrides {
                apply_override(&mut table, a)?;
                // Converted after each override, so that a type error names
                // the `--set` that caused it.
                let _: RawScenario = toml::Value::Table(table.clone()).try_into().map_err(
                    |e: toml::de::Error| ScenarioError::Override {
                        assignment: a.clone(),
                        message: e.message().trim().replace('\n', " "),
                    },
                )?;
            }
            raw = toml::Value::Table(table)
                .try_into()
                .map_err(|e: toml::de::Error| ScenarioError::Override {
                    assignment: overrides.join(" "),
                    message: e.message().trim().replace('\n', " "),
                })?;
        }
        Self::validate(raw, file, base).map_err(|e| blame_override(e, file, overrides))
    }

    /// Validates a parsed scenario.
    pub fn validate(
        raw: RawScenario,
        file: &str,
        base: Option<&Path>,
    ) -> Result<Self, ScenarioError> {
        let invalid = |key: &str, m: String| ScenarioError::Invalid {
            file: file.into(),
            key: key.into(),
            message: m,
        };
        // Region.
        let (boundary, obstacles) = match &raw.region {
            toml::Value::String(p) => load_geojson(file, base, p)?,
            v @ toml::Value::Table(_) => {
                let t: RawRegionTable = v.clone().try_into().map_err(|e: toml::de::Error| {
                    invalid("region", format!("region: {}", e.message().trim()))
                })?;
                match (t.boundary, t.geojson) {
                    (Some(_), Some(_)) => {
                        return Err(invalid(
                            "region",
                            "region: give `boundary` or `geojson`, not both".into(),
                        ));
                    }
                    (None, Some(p)) => {
                        let (b, mut o) = load_geojson(file, base, &p)?;
                        o.extend(
                            t.obstacles
                                .iter()
                                .map(|r| r.iter().map(|&a| a.into()).collect()),
                        );
                        (b, o)
                    }
                    (Some(b), None) => (
                        b.iter().map(|&a| a.into()).collect(),
                        t.obstacles
                            .iter()
                            .map(|r| r.iter().map(|&a| a.into()).collect())
                            .collect(),
                    ),
                    (None, None) => {
                        return Err(invalid("region", "region: missing `boundary`".into()));
                    }
                }
            }
            _ => {
                return Err(invalid(
                    "region",
                    "region: expected a table or a GeoJSON file name".into(),
                ));
            }
        };
        check_region_size(&boundary, &obstacles).map_err(|m| invalid("region", m))?;
        let region =
            Region::new(&boundary, &obstacles).map_err(|error| ScenarioError::Geometry {
                file: file.into(),
                error,
            })?;

        // Sources.
        let mut sources = Vec::new();
        for (i, s) in raw.sources.iter().enumerate() {
            let key = format!("sources[{i}]");
            let label = s.label.clone().unwrap_or_else(|| format!("S{}", i + 1));
            let p: Point = s.position.into();
            if !p.is_finite() || !region.in_boundary(p) {
                return Err(invalid(
                    &key,
                    format!(
                        "sources[{i}] ({label}): position [{}, {}] is outside the boundary",
                        Compact(s.position[0]),
                        Compact(s.position[1])
                    ),
                ));
            }
            if !(s.intensity.is_finite() && s.intensity > 0.0) {
                return Err(invalid(
                    &key,
                    format!(
                        "sources[{i}] ({label}): intensity must be a positive rate, got {}",
                        Compact(s.intensity)
                    ),
                ));
            }
            if let Some(a) = s.activity_mbq
                && !(a.is_finite() && a >= 0.0)
            {
                return Err(invalid(
                    &key,
                    format!(
                        "sources[{i}] ({label}): activity_mbq must be finite and non-negative, got {}",
                        Compact(a)
                    ),
                ));
            }
            sources.push(TrueSource {
                label,
                position: p,
                intensity: s.intensity,
                nuclide: s.nuclide.clone(),
                activity_mbq: s.activity_mbq,
            });
        }

        let positive = |name: &str, v: f64| -> Result<f64, ScenarioError> {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(invalid(
                    name,
                    format!("{name} must be positive, got {}", Compact(v)),
                ))
            }
        };
        let non_negative = |name: &str, v: f64| -> Result<f64, ScenarioError> {
            if v.is_finite() && v >= 0.0 {
                Ok(v)
            } else {
                Err(invalid(
                    name,
                    format!("{name} must be finite and non-negative, got {}", Compact(v)),
                ))
            }
        };
        let finite = |name: &str, v: f64| -> Result<f64, ScenarioError> {
            if v.is_finite() {
                Ok(v)
            } else {
                Err(invalid(
                    name,
                    format!("{name} must be a finite number, got {}", Compact(v)),
                ))
            }
        };
        let probability = |name: &str, v: f64| -> Result<f64, ScenarioError> {
            if (0.0..=1.0).contains(&v) {
                Ok(v)
            } else {
                Err(invalid(
                    name,
                    format!("{name} must be within 0..1, got {}", Compact(v)),
                ))
            }
        };

        let b = &raw.background;
        let background = BackgroundParams {
            rate: positive("background.rate", b.rate)?,
            variation_sigma: non_negative("background.variation_sigma", b.variation_sigma)?,
            variation_length: positive("background.variation_length", b.variation_length)?,
            field_seed: b.field_seed,
            no_source_mean: positive("background.no_source_mean", b.no_source_mean)?,
            no_source_sigma: non_negative("background.no_source_sigma", b.no_source_sigma)?,
        };

        let d = &raw.detector;
        let detector = DetectorParams {
            height: positive("detector.height", d.height)?,
            dead_time: non_negative("detector.dead_time", d.dead_time)?,
            sample_period: positive("detector.sample_period", d.sample_period)?,
            counts: match d.counts.as_str() {
                "paralyzable" => CountModel::Paralyzable,
                "poisson" => CountModel::Poisson,
                o => {
                    return Err(invalid(
                        "detector.counts",
                        format!(
                            "detector.counts must be \"paralyzable\" or \"poisson\", got {o:?}"
                        ),
                    ));
                }
            },
        };

        let r = &raw.robot;
        if r.actions.is_empty() {
            return Err(invalid(
                "robot.actions",
                "robot.actions must not be empty".into(),
            ));
        }
        for (i, a) in r.actions.iter().enumerate() {
            if !(a[0].is_finite() && a[0] > 0.0 && a[1].is_finite()) {
                return Err(invalid(
                    "robot.actions",
                    format!(
                        "robot.actions[{i}]: need a positive finite speed and a finite turn rate, got [{}, {}]",
                        Compact(a[0]),
                        Compact(a[1])
                    ),
                ));
            }
        }
        let start = match &r.start {
            toml::Value::String(s) if s == "random-vertex" => StartSpec::RandomVertex,
            toml::Value::String(s) if s.starts_with("vertex:") => {
                let k: usize = s[7..].parse().map_err(|_| {
                    invalid(
                        "robot.start",
                        format!("robot.start: cannot read a vertex index in {s:?}"),
                    )
                })?;
                if k >= region.boundary().len() {
                    return Err(invalid(
                        "robot.start",
                        format!(
                            "robot.start: vertex {k} does not exist (the boundary has {})",
                            region.boundary().len()
                        ),
                    ));
                }
                StartSpec::Vertex(k)
            }
            toml::Value::Array(a) if a.len() == 2 => {
                let num =
                    |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
                match (num(&a[0]), num(&a[1])) {
                    (Some(x), Some(y)) if region.is_free(Point::new(x, y)) => {
                        StartSpec::Position(Point::new(x, y))
                    }
                    (Some(x), Some(y)) => {
                        return Err(invalid(
                            "robot.start",
                            format!(
                                "robot.start: [{}, {}] is not in the free region",
                                Compact(x),
                                Compact(y)
                            ),
                        ));
                    }
                    _ => {
                        return Err(invalid(
                            "robot.start",
                            "robot.start: expected [x, y] numbers".into(),
                        ));
                    }
                }
            }
            _ => {
                return Err(invalid(
                    "robot.start",
                    "robot.start: expected \"random-vertex\", \"vertex:K\" or [x, y]".into(),
                ));
            }
        };
        let robot = RobotParams {
            actions: r.actions.iter().map(|a| (a[0], a[1])).collect(),
            start,
            turn_rate: positive("robot.turn_rate", r.turn_rate)?,
        };

        let s = &raw.survey;
        if s.min_samples_per_cell == 0 {
            return Err(invalid(
                "survey.min_samples_per_cell",
                "survey.min_samples_per_cell must be at least 1".into(),
            ));
        }
        if s.max_iterations > limits::MAX_ITERATIONS {
            return Err(invalid(
                "survey.max_iterations",
                format!(
                    "survey.max_iterations = {} is more than the {} iterations a survey may take",
                    count(s.max_iterations as Real),
                    count(limits::MAX_ITERATIONS as Real)
                ),
            ));
        }
        let survey = SurveyParams {
            cell_size: positive("survey.cell_size", s.cell_size)?,
            min_samples_per_cell: s.min_samples_per_cell,
            line_spacing: positive("survey.line_spacing", s.line_spacing)?,
            speed: positive("survey.speed", s.speed)?,
            max_iterations: s.max_iterations,
            stop: match s.stop.as_str() {
                "cells" => StopRule::Cells,
                "detection" => StopRule::Detection,
                o => {
                    return Err(invalid(
                        "survey.stop",
                        format!("survey.stop must be \"cells\" or \"detection\", got {o:?}"),
                    ));
                }
            },
            detect_intensity: positive("survey.detect_intensity", s.detect_intensity)?,
            detect_confidence: {
                let c = s.detect_confidence;
                if !(0.5..=0.999_999).contains(&c) {
                    return Err(invalid(
                        "survey.detect_confidence",
                        format!(
                            "survey.detect_confidence must be between 0.5 and 0.999999, got {}",
                            Compact(c)
                        ),
                    ));
                }
                c
            },
            detect_grid: non_negative("survey.detect_grid", s.detect_grid)?,
            detect_exclusion: non_negative("survey.detect_exclusion", s.detect_exclusion)?,
            detect_area: {
                let a = s.detect_area;
                if !(a > 0.0 && a <= 1.0) {
                    return Err(invalid(
                        "survey.detect_area",
                        format!(
                            "survey.detect_area must be above 0 and at most 1, got {}",
                            Compact(a)
                        ),
                    ));
                }
                a
            },
            detect_white: s.detect_white,
        };

        let f = &raw.filter;
        if f.particles == 0 {
            return Err(invalid(
                "filter.particles",
                "filter.particles must be at least 1".into(),
            ));
        }
        if f.max_sources == 0 || f.max_sources > 64 {
            return Err(invalid(
                "filter.max_sources",
                format!(
                    "filter.max_sources must be within 1..64, got {}",
                    f.max_sources
                ),
            ));
        }
        let bytes = limits::filter_bytes(f.particles, f.max_sources);
        if bytes > limits::MAX_FILTER_BYTES {
            return Err(invalid(
                "filter.particles",
                format!(
                    "filter.particles = {} of up to filter.max_sources = {} sources need about {} of memory, more than the {} the filter may take: use fewer particles",
                    count(f.particles as Real),
                    f.max_sources,
                    limits::human_bytes(bytes),
                    limits::human_bytes(limits::MAX_FILTER_BYTES)
                ),
            ));
        }
        non_negative("filter.background_min", f.background_min)?;
        positive("filter.background_max", f.background_max)?;
        if f.background_min >= f.background_max {
            return Err(invalid(
                "filter.background_min filter.background_max",
                format!(
                    "filter.background_min ({}) must be below filter.background_max ({})",
                    Compact(f.background_min),
                    Compact(f.background_max)
                ),
            ));
        }
        if !(f.resample_threshold.is_finite() && f.resample_threshold >= 0.0) {
            return Err(invalid(
                "filter.resample_threshold",
                format!(
                    "filter.resample_threshold must be finite and non-negative, got {}",
                    Compact(f.resample_threshold)
                ),
            ));
        }
        probability("filter.birth_probability", f.birth_probability)?;
        probability("filter.death_probability", f.death_probability)?;
        if f.birth_probability + f.death_probability > 1.0 {
            return Err(invalid(
                "filter.birth_probability filter.death_probability",
                "filter.birth_probability + filter.death_probability must not exceed 1".into(),
            ));
        }
        let filter = FilterParams {
            particles: f.particles,
            max_sources: f.max_sources,
            background_min: f.background_min,
            background_max: f.background_max,
            intensity_shape: positive("filter.intensity_shape", f.intensity_shape)?,
            intensity_scale: positive("filter.intensity_scale", f.intensity_scale)?,
            kappa: positive("filter.kappa", f.kappa)?,
            resample_threshold: f.resample_threshold,
            xi: positive("filter.xi", f.xi)?,
            birth_probability: f.birth_probability,
            death_probability: f.death_probability,
            birth_sigma: positive("filter.birth_sigma", f.birth_sigma)?,
            birth_proposal: match f.birth_proposal.as_str() {
                "measured" => BirthProposal::Measured,
                "dead-time-aware" => BirthProposal::DeadTimeAware,
                o => {
                    return Err(invalid(
                        "filter.birth_proposal",
                        format!(
                            "filter.birth_proposal must be \"measured\" or \"dead-time-aware\", got {o:?}"
                        ),
                    ));
                }
            },
            valid_variance: positive("filter.valid_variance", f.valid_variance)?,
            method: match f.method.as_str() {
                "paper" => FilterMethod::Paper,
                "refined" => FilterMethod::Refined,
                o => {
                    return Err(invalid(
                        "filter.method",
                        format!("filter.method must be \"paper\" or \"refined\", got {o:?}"),
                    ));
                }
            },
            background_variation: non_negative(
                "filter.background_variation",
                f.background_variation,
            )?,
            background_length: positive("filter.background_length", f.background_length)?,
            refine_min_gain: non_negative("filter.refine_min_gain", f.refine_min_gain)?,
            history_moves: if f.history_moves <= 16 {
                f.history_moves
            } else {
                return Err(invalid(
                    "filter.history_moves",
                    format!(
                        "filter.history_moves must be within 0..16, got {}",
                        f.history_moves
                    ),
                ));
            },
            kernel: match f.kernel.as_str() {
                "paper" => KernelForm::Paper,
                "reading" => KernelForm::Reading,
                o => {
                    return Err(invalid(
                        "filter.kernel",
                        format!("filter.kernel must be \"paper\" or \"reading\", got {o:?}"),
                    ));
                }
            },
            confirm_move: non_negative("filter.confirm_move", f.confirm_move)?,
            confirm_sd: positive("filter.confirm_sd", f.confirm_sd)?,
            confirm_at_fit: match f.confirm_report.as_str() {
                "fit" => true,
                "filter" => false,
                o => {
                    return Err(invalid(
                        "filter.confirm_report",
                        format!("filter.confirm_report must be \"fit\" or \"filter\", got {o:?}"),
                    ));
                }
            },
        };

        let p = &raw.planner;
        let planner = PlannerParams {
            switch_threshold: positive("planner.switch_threshold", p.switch_threshold)?,
            boundary_radius: non_negative("planner.boundary_radius", p.boundary_radius)?,
            obstacle_radius: non_negative("planner.obstacle_radius", p.obstacle_radius)?,
            a: non_negative("planner.a", p.a)?,
            b: non_negative("planner.b", p.b)?,
            entropy_scaling: match p.entropy_scaling.as_str() {
                "max" => EntropyScaling::Max,
                "min-max" => EntropyScaling::MinMax,
                o => {
                    return Err(invalid(
                        "planner.entropy_scaling",
                        format!(
                            "planner.entropy_scaling must be \"max\" or \"min-max\", got {o:?}"
                        ),
                    ));
                }
            },
            eight_connected: match p.neighbourhood {
                8 => true,
                4 => false,
                o => {
                    return Err(invalid(
                        "planner.neighbourhood",
                        format!("planner.neighbourhood must be 4 or 8, got {o}"),
                    ));
                }
            },
            path_check_step: positive("planner.path_check_step", p.path_check_step)?,
            kind: match p.kind.as_str() {
                "paper" => PlannerKindParam::Paper,
                "detection" => PlannerKindParam::Detection,
                "sweep" => PlannerKindParam::Sweep,
                o => {
                    return Err(invalid(
                        "planner.kind",
                        format!(
                            "planner.kind must be \"paper\", \"detection\" or \"sweep\", got {o:?}"
                        ),
                    ));
                }
            },
            target: match p.target.as_str() {
                "most-curious" => TargetRule::MostCurious,
                "most-curious-any" => TargetRule::MostCuriousAny,
                "cheapest" => TargetRule::Cheapest,
                "curiosity-per-cost" => TargetRule::CuriosityPerCost,
                o => {
                    return Err(invalid(
                        "planner.target",
                        format!(
                            "planner.target must be \"most-curious\", \"most-curious-any\", \"cheapest\" or \"curiosity-per-cost\", got {o:?}"
                        ),
                    ));
                }
            },
            steering: match p.steering.as_str() {
                "lookahead" => SteeringRule::Lookahead,
                "next-cell" => SteeringRule::NextCell,
                o => {
                    return Err(invalid(
                        "planner.steering",
                        format!(
                            "planner.steering must be \"lookahead\" or \"next-cell\", got {o:?}"
                        ),
                    ));
                }
            },
            carrot: {
                let c = non_negative("planner.carrot", p.carrot)?;
                (c > 0.0).then_some(c)
            },
            curiosity_cost: p.curiosity_cost,
            curiosity_tie: {
                let t = non_negative("planner.curiosity_tie", p.curiosity_tie)?;
                if t >= 1.0 {
                    return Err(invalid(
                        "planner.curiosity_tie",
                        format!("planner.curiosity_tie must be below 1, got {}", Compact(t)),
                    ));
                }
                t
            },
            sweep_spacing: positive("planner.sweep_spacing", p.sweep_spacing)?,
            sweep_angle: finite("planner.sweep_angle", p.sweep_angle)?,
            sweep_detour: non_negative("planner.sweep_detour", p.sweep_detour)?,
            sweep_loop: non_negative("planner.sweep_loop", p.sweep_loop)?,
            sweep_inset: non_negative("planner.sweep_inset", p.sweep_inset)?,
            sweep_track: {
                if p.sweep_track > 4 {
                    return Err(invalid(
                        "planner.sweep_track",
                        format!("planner.sweep_track must be 0 to 4, got {}", p.sweep_track),
                    ));
                }
                p.sweep_track
            },
        };

        check_sizes(&region, &detector, &robot, &survey, &planner)
            .map_err(|(key, m)| invalid(key, m))?;
        let grid = CellGrid::new(&region, survey.cell_size);
        if grid.is_empty() {
            return Err(invalid(
                "survey.cell_size",
                format!(
                    "no free cell at survey.cell_size = {} m: the region is too small for it",
                    Compact(survey.cell_size)
                ),
            ));
        }

        Ok(Self {
            name: raw.name.clone().unwrap_or_else(|| "unnamed".into()),
            description: raw.description.clone().unwrap_or_default(),
            origin: file.into(),
            region,
            sources,
            background,
            detector,
            robot,
            survey,
            filter,
            planner,
            raw,
        })
    }

    /// A digest of what the scenario describes: a 64-bit FNV-1a hash (16
    /// hex digits) of everything the surveys depend on, as validated (the
    /// region's coordinates, sources, background, detector, robot, survey,
    /// filter and planner parameters), so a GeoJSON file's content counts
    /// rather than its name; not the name, description, file path or the
    /// file's comments and layout. A live session's record and a study keep
    /// it, to notice a scenario changed meanwhile. It detects changes; it is
    /// not a cryptographic hash.
    ///
    /// ```
    /// use radloc_core::Scenario;
    ///
    /// let a = Scenario::reference_site();
    /// let b = Scenario::load(None, &["filter.particles=2000".into()]).unwrap();
    /// assert_eq!(a.digest(), Scenario::reference_site().digest());
    /// assert_ne!(a.digest(), b.digest());
    /// assert_eq!(a.digest().len(), 16);
    /// ```
    pub fn digest(&self) -> String {
        let text = format!(
            "{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}",
            self.region,
            self.sources,
            self.background,
            self.detector,
            self.robot,
            self.survey,
            self.filter,
            self.planner
        );
        format!("{:016x}", fnv1a64(text.as_bytes()))
    }

    /// The cell decomposition at the scenario's cell size.
    pub fn cells(&self) -> CellGrid {
        CellGrid::new(&self.region, self.survey.cell_size)
    }

    /// The true sources as plain [`Source`]s.
    pub fn true_sources(&self) -> Vec<Source> {
        self.sources.iter().map(|s| s.source()).collect()
    }
}

/// The 64-bit FNV-1a hash of `bytes`.
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn load_geojson(
    file: &str,
    base: Option<&Path>,
    rel: &str,
) -> Result<(Vec<Point>, Vec<Vec<Point>>), ScenarioError> {
    let path: PathBuf = match base {
        Some(b) => b.join(rel),
        None => PathBuf::from(rel),
    };
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(&path).map_err(|source| ScenarioError::Io {
        file: shown.clone(),
        error: source,
    })?;
    geojson_region::parse(&text).map_err(|message| ScenarioError::Invalid {
        key: "region".into(),
        file: format!("{shown} (region of {file})"),
        message,
    })
}

#[cfg(test)]
mod tests;
