//! The active planner of the paper (§"Control algorithm"; algorithm.md §5):
//! the switch ([`switch`]) picks the entropy-based local
//! planner ([`local`]) or the curiosity-based global planner
//! ([`global`]); each gives a criterion f(u) over the
//! feasible candidate actions ([`safety`]), and the action
//! taken is
//!
//! ```text
//! argmin over feasible u of  a·f(u) + b·g(u)
//! ```
//!
//! with g the obstacle repulsion ([`repulsion`]). Ties go
//! to the earlier action of `robot.actions`. When no forward action is
//! feasible the robot turns in place: towards the steering point in global
//! mode, towards the nearer opening in local mode.
//!
//! The global planner's sub-goal is kept until the robot enters its cell
//! or it becomes visited, and is recomputed whenever the global planner
//! resumes after local steps. The curiosity of the cells (one pass over the
//! particles per free cell) is computed only when a sub-goal is chosen and
//! the robot's own cell is not the answer.
//!
//! Two departures from algorithm.md §5.5, both defaults because without
//! them closed-loop runs on cluttered sites circle for ever and end capped
//! (see the crate's `tests/closed_loop.rs`), both switchable for a study:
//!
//! * **Steering** ([`Steering::Lookahead`]): where the straight segment to
//!   the sub-goal's centre is blocked, steer at the farthest visible point
//!   of the shortest free path to it ([`navigation`](crate::navigation))
//!   rather than at the next A* cell's centre ([`Steering::NextCell`]),
//!   which is often behind the same obstacle.
//! * **Carrot** ([`DEFAULT_CARROT`], 1.5 m): the steering point is pulled
//!   in to at most this distance from the robot, along the free segment to
//!   it. The criterion f = d/max d over the candidates spans only about
//!   (step length)/d, a few per cent for a goal 15 m away, and the
//!   repulsion g then traps the robot in loops next to obstacles; with the
//!   carrot f spans about 0.5.
//!
//! A third departure, a default because the paper's own figure needs it:
//!
//! * **Curiosity ties** ([`DEFAULT_CURIOSITY_TIE`], 1 %): the target is the
//!   most curious unvisited cell ([`TargetRule::MostCurious`]), but cells
//!   within 1 % of the highest curiosity count as tied with it and the one
//!   cheapest to reach wins. 1 % is about the Monte Carlo error of the
//!   curiosity itself, so the exact rule's choice among them is noise: late
//!   in a survey, when every unvisited cell reads background, several lie
//!   within a fraction of a per cent of one another, and the exact rule
//!   takes whichever is highest, however far. On the reference site (500 runs) the exact rule takes 311
//!   iterations, 0.66 × the systematic survey, and finds S3 in 65 % of
//!   runs; with the tolerance 303 (0.64 ×) and 60 %. `curiosity_tie = 0`
//!   is the exact rule.
//!
//! [`TargetRule::MostCuriousAny`] (the paper's literal "highest-curiosity
//! cell", visited or not), [`TargetRule::Cheapest`] and
//! [`TargetRule::CuriosityPerCost`] are study options.
//!
//! Beyond the paper, `planner.kind` chooses two more planners with the same
//! steering (candidates, safety, repulsion, look-ahead and carrot):
//! `"detection"`, always a global target by the detection-limit map
//! ([`coverage`]), and `"sweep"`, a lawn-mower at `planner.sweep_spacing`
//! ([`Sweep`], reported as mode `systematic`) and then the detection
//! planner's targets. On the way, within `planner.sweep_detour` m of path
//! cost, the sweep turns aside to a cell whose visit clears map points
//! the rest of the lawn-mower will not pass near (the corner it cut, the
//! strip the repulsion kept it from): a detour now instead of a return
//! trip after the sweep (`ActivePlanner::sweep_detour`, reported as mode
//! `global`).

use crate::coverage::{self, CoverageModel, CoverageTarget, MIN_VALUE};
use crate::global::{self, GlobalOptions, NextBest, TargetRule};
use crate::local;
use crate::navigation::{Field, NavGrid};
use crate::repulsion::repulsion;
use crate::safety::{self, Candidate};
use crate::sweep::Sweep;
use crate::switch::{self, SwitchReason};
use crate::world::{Command, Decision, Map, Mode, Planner, World};
use radloc_core::math::{Point, Real};
use radloc_core::scenario::PlannerKindParam;
use radloc_filter::View32;

/// Where the global planner steers when the straight segment to the
/// sub-goal's centre leaves the free region.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Steering {
    /// algorithm.md §5.5: the centre of the next cell on the A* path
    /// ([`global::steering_point`]). Circles behind obstacles.
    NextCell,
    /// Default (Deviation, [`navigation`](crate::navigation)): the farthest
    /// visible point of the shortest free path to the sub-goal's centre.
    #[default]
    Lookahead,
}

/// One candidate's scores in the last decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scored {
    pub candidate: Candidate,
    /// The planner's criterion, rescaled (entropy or distance).
    pub f: Real,
    /// The repulsion.
    pub g: Real,
    /// a·f + b·g.
    pub total: Real,
}

/// What the last decision looked at, for observers and figures.
#[derive(Debug, Clone, Default)]
pub struct DecisionInfo {
    pub reason: Option<SwitchReason>,
    /// The feasible candidates with their scores (empty on a turn in place).
    pub scored: Vec<Scored>,
    /// The global planner's steering point.
    pub steer: Option<Point>,
    /// The global planner's last choice of sub-goal (when made this step).
    pub next_best: Option<NextBest>,
    /// Whether the curiosity was computed this step.
    pub curiosity_computed: bool,
    /// The detection planner's choice of sub-goal (when made this step).
    pub coverage: Option<CoverageTarget>,
}

/// Counters over a survey.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ActiveStats {
    pub local: usize,
    pub global: usize,
    pub turns_in_place: usize,
    /// Decisions that computed the curiosity.
    pub curiosity_passes: usize,
    /// Sub-goals chosen.
    pub subgoals: usize,
}

/// The active planner (see the module docs).
///
/// ```
/// use radloc_planner::active::ActivePlanner;
/// use radloc_planner::Planner;
///
/// let p = ActivePlanner::new();
/// assert_eq!(p.name(), "active");
/// ```
#[derive(Debug, Clone)]
pub struct ActivePlanner {
    kind: PlannerKindParam,
    steering: Steering,
    /// Longest distance (m) from the robot to the steering point; None: no limit.
    carrot: Option<Real>,
    target: TargetRule,
    curiosity_cost: bool,
    curiosity_tie: Real,
    nav: Option<NavGrid>,
    field: Option<Field>,
    subgoal: Option<usize>,
    /// The detection planner's last choice.
    info_coverage: Option<CoverageTarget>,
    /// A point to steer at instead of the sub-goal cell's centre.
    goal_point: Option<Point>,
    /// The detection planner's last choice found nothing worth a visit.
    exhausted: bool,
    /// Decisions since the detection planner chose its sub-goal.
    subgoal_age: usize,
    /// Cells the detection planner gave up reaching.
    blocked: Vec<usize>,
    /// The sweep planner's lawn-mower, once started.
    sweep: Option<Sweep>,
    /// Per map point, the sweep's last pass near it ([`Sweep::last_passes`]).
    last_pass: Vec<Real>,
    /// The sweep planner's detour under way, and its age (decisions).
    detour: Option<CoverageTarget>,
    detour_age: usize,
    /// Decisions on the sweep (every [`DETOUR_EVERY`]-th looks for a detour).
    sweep_decisions: usize,
    last_mode: Option<Mode>,
    /// Curiosity per free cell, from the last sub-goal choice.
    curiosity: Vec<Real>,
    /// The f32 copy of the particles the curiosity and entropy kernels read.
    view: View32,
    candidates: Vec<Candidate>,
    f: Vec<Real>,
    points: Vec<Point>,
    info: DecisionInfo,
    stats: ActiveStats,
}

/// The sweep planner looks for a detour every this many decisions on its
/// path (`planner.sweep_detour` > 0).
pub const DETOUR_EVERY: usize = 4;

/// A detour must clear at least this many map points' requirement.
pub const DETOUR_MIN_VALUE: Real = 4.0;

/// Default longest distance from the robot to the steering point (m).
pub const DEFAULT_CARROT: Real = 1.5;

/// Default relative tolerance of curiosity ties in the target choice: about
/// one Monte Carlo standard error of the curiosity at N = 10^4 (the
/// bootstrap in `tests/closed_loop.rs` measured a median of 1.1 % for the
/// most curious unvisited cell).
pub const DEFAULT_CURIOSITY_TIE: Real = 0.01;

impl Default for ActivePlanner {
    fn default() -> Self {
        Self {
            kind: PlannerKindParam::Paper,
            steering: Steering::default(),
            carrot: Some(DEFAULT_CARROT),
            target: TargetRule::default(),
            curiosity_cost: true,
            curiosity_tie: DEFAULT_CURIOSITY_TIE,
            nav: None,
            field: None,
            subgoal: None,
            info_coverage: None,
            goal_point: None,
            exhausted: false,
            subgoal_age: 0,
            blocked: Vec::new(),
            sweep: None,
            last_pass: Vec::new(),
            detour: None,
            detour_age: 0,
            sweep_decisions: 0,
            last_mode: None,
            curiosity: Vec::new(),
            view: View32::default(),
            candidates: Vec::new(),
            f: Vec::new(),
            points: Vec::new(),
            info: DecisionInfo::default(),
            stats: ActiveStats::default(),
        }
    }
}

impl ActivePlanner {
    /// A planner with the parameters of the map it is given at each decision.
    pub fn new() -> Self {
        Self::default()
    }

    /// A planner with the rules chosen in the scenario's `[planner]` table
    /// (target, steering, carrot, curiosity cost).
    pub fn from_params(p: &radloc_core::scenario::PlannerParams) -> Self {
        use radloc_core::scenario::{SteeringRule, TargetRule as T};
        Self::new()
            .with_kind(p.kind)
            .with_target_rule(match p.target {
                T::MostCurious => TargetRule::MostCurious,
                T::MostCuriousAny => TargetRule::MostCuriousAny,
                T::Cheapest => TargetRule::Cheapest,
                T::CuriosityPerCost => TargetRule::CuriosityPerCost,
            })
            .with_steering(match p.steering {
                SteeringRule::Lookahead => Steering::Lookahead,
                SteeringRule::NextCell => Steering::NextCell,
            })
            .with_carrot(p.carrot)
            .with_curiosity_cost(p.curiosity_cost)
            .with_curiosity_tie(p.curiosity_tie)
    }

    /// Builds what the planner would otherwise build at its first need (the
    /// navigation grid of `map`'s region), so that no decision pays for it.
    pub fn prepare(&mut self, map: &Map) {
        let p = &map.planner;
        if self.nav.is_none() && self.steering == Steering::Lookahead {
            self.nav = Some(NavGrid::new(
                &map.region,
                p.boundary_radius,
                p.obstacle_radius,
            ));
        }
    }

    /// Limits the distance from the robot to the steering point (m); the
    /// point is pulled in along the (free) segment to it. None: no limit.
    pub fn with_carrot(mut self, carrot: Option<Real>) -> Self {
        self.carrot = carrot;
        self
    }

    /// Chooses the planner: the paper's, or targets by the detection-limit
    /// map ([`coverage`]; no local planner, no switch).
    pub fn with_kind(mut self, kind: PlannerKindParam) -> Self {
        self.kind = kind;
        self
    }

    /// Chooses the global planner's target rule (default: the paper's).
    pub fn with_target_rule(mut self, target: TargetRule) -> Self {
        self.target = target;
        self
    }

    /// Turns the curiosity term of the path cost on (paper) or off.
    pub fn with_curiosity_cost(mut self, on: bool) -> Self {
        self.curiosity_cost = on;
        self
    }

    /// Sets the relative tolerance of curiosity ties in the target choice
    /// ([`GlobalOptions::curiosity_tie`]).
    pub fn with_curiosity_tie(mut self, tie: Real) -> Self {
        self.curiosity_tie = tie;
        self
    }

    /// Chooses the steering rule behind obstacles.
    pub fn with_steering(mut self, steering: Steering) -> Self {
        self.steering = steering;
        self
    }

    /// The current sub-goal cell.
    pub fn subgoal(&self) -> Option<usize> {
        self.subgoal
    }

    /// Curiosity per free cell as last computed (empty before the first).
    pub fn curiosity(&self) -> &[Real] {
        &self.curiosity
    }

    /// What the last decision looked at.
    pub fn last_info(&self) -> &DecisionInfo {
        &self.info
    }

    pub fn stats(&self) -> ActiveStats {
        self.stats
    }

    /// The detection planner's sub-goal: kept until the robot enters its
    /// cell or a visit there is worth nothing any more, then chosen again
    /// ([`coverage::coverage_target`]).
    fn coverage_subgoal(&mut self, world: &World<'_>) {
        let map = world.map;
        let robot = world.pose.position();
        self.goal_point = None;
        // Candidate sources to look at from close by come first (the
        // detection stop's check), the nearest one.
        if let Some(&p) = world
            .investigate
            .iter()
            .min_by(|a, b| robot.dist2(**a).total_cmp(&robot.dist2(**b)))
        {
            self.subgoal = map
                .cells
                .free_cell_of(p)
                .or_else(|| map.cells.nearest_free(p));
            if map.cells.free_cell_of(p).is_some() {
                self.goal_point = Some(p);
            }
            self.info_coverage = None;
            self.exhausted = false;
            return;
        }
        let Some(det) = world.detection else {
            self.subgoal = None;
            return;
        };
        let keep = match (self.subgoal, self.info_coverage) {
            (Some(g), Some(t))
                if t.cell == g && robot.dist(map.cells.centres()[g]) > coverage::REACHED =>
            {
                if t.value > 0.0 {
                    CoverageModel::new(map, det, world.estimate).value(g) >= MIN_VALUE
                } else {
                    !world.visits.is_visited(g)
                }
            }
            _ => false,
        };
        self.subgoal_age += 1;
        let keep = keep && {
            let limit = coverage::SUBGOAL_PATIENCE
                + self.info_coverage.map_or(0, |t| (4.0 * t.cost) as usize);
            if self.subgoal_age > limit {
                self.blocked.extend(self.subgoal);
                false
            } else {
                true
            }
        };
        if !keep {
            self.subgoal_age = 0;
            let t = coverage::coverage_target(
                map,
                det,
                world.estimate,
                world.visits,
                robot,
                &self.blocked,
            );
            self.subgoal = t.map(|t| t.cell);
            if t.is_some() {
                self.stats.subgoals += 1;
            }
            self.info.coverage = t;
            self.info_coverage = t;
            self.exhausted = t.is_none_or(|t| t.value == 0.0);
        }
    }

    /// The sweep planner's detour (`planner.sweep_detour` > 0): a cell
    /// within that path cost whose visit clears map points the rest of the
    /// lawn-mower will not pass near ([`coverage::detour_target`]), taken
    /// while the robot is close rather than on a return trip after the
    /// sweep. A detour is kept until its centre is reached, it is worth
    /// less than [`DETOUR_MIN_VALUE`] or its patience runs out (then its
    /// cell is blocked); a new one is looked for every [`DETOUR_EVERY`]
    /// decisions on the path. The sweep's progress waits meanwhile.
    fn sweep_detour(&mut self, world: &World<'_>) -> Option<usize> {
        let map = world.map;
        let reach = map.planner.sweep_detour;
        let det = world.detection?;
        let sweep = self.sweep.as_ref()?;
        if reach.is_nan()
            || reach <= 0.0
            || sweep.finished()
            || self.last_pass.len() != det.points().len()
        {
            self.detour = None;
            return None;
        }
        let robot = world.pose.position();
        let s = sweep.progress();
        let last = &self.last_pass;
        let left = |k: usize| last[k] < s;
        if let Some(t) = self.detour {
            self.detour_age += 1;
            let reached = robot.dist(map.cells.centres()[t.cell]) <= coverage::REACHED;
            let patience = coverage::SUBGOAL_PATIENCE + (4.0 * t.cost) as usize;
            let worth = CoverageModel::new(map, det, world.estimate).value_where(t.cell, left)
                >= DETOUR_MIN_VALUE;
            if !reached && worth && self.detour_age <= patience {
                return Some(t.cell);
            }
            if self.detour_age > patience {
                self.blocked.push(t.cell);
            }
            self.detour = None;
        }
        self.sweep_decisions += 1;
        if self.sweep_decisions % DETOUR_EVERY != 0
            || robot.dist(sweep.point_at(s)) > crate::sweep::NEAR
        {
            return None;
        }
        let t = coverage::detour_target(
            map,
            det,
            world.estimate,
            robot,
            &self.blocked,
            reach,
            DETOUR_MIN_VALUE,
            left,
        )?;
        self.detour = Some(t);
        self.detour_age = 0;
        self.stats.subgoals += 1;
        self.info.coverage = Some(t);
        Some(t.cell)
    }

    /// Keeps or chooses the sub-goal; returns the steering point.
    fn global_target(&mut self, world: &World<'_>) -> Option<Point> {
        let map = world.map;
        let robot = world.pose.position();
        if self.kind != PlannerKindParam::Paper {
            self.coverage_subgoal(world);
            return self.steer_to_subgoal(world);
        }
        let resumed = self.last_mode != Some(Mode::Global);
        let keep = !resumed
            && self.subgoal.is_some_and(|g| {
                !world.visits.is_visited(g) && map.cells.free_cell_of(robot) != Some(g)
            });
        if !keep {
            if global::needs_curiosity(&map.cells, world.visits, robot) {
                global::curiosity(
                    world.filter,
                    map.cells.centres(),
                    &mut self.view,
                    &mut self.curiosity,
                );
                self.info.curiosity_computed = true;
                self.stats.curiosity_passes += 1;
            }
            let opts = GlobalOptions {
                eight_connected: map.planner.eight_connected,
                target: self.target,
                curiosity_cost: self.curiosity_cost,
                curiosity_tie: self.curiosity_tie,
            };
            let nb = global::next_best_cell_with(
                &map.cells,
                world.visits,
                robot,
                &self.curiosity,
                &opts,
            );
            self.subgoal = nb.as_ref().map(|n| n.cell);
            if nb.is_some() {
                self.stats.subgoals += 1;
            }
            self.info.next_best = nb;
        }
        self.steer_to_subgoal(world)
    }

    /// The steering point towards the sub-goal (look-ahead, carrot).
    fn steer_to_subgoal(&mut self, world: &World<'_>) -> Option<Point> {
        let map = world.map;
        let robot = world.pose.position();
        let g = self.subgoal?;
        let steer = match (self.steering, self.goal_point) {
            (Steering::NextCell, _) => global::steering_point(map, robot, g, &self.curiosity),
            (Steering::Lookahead, Some(p)) => self.lookahead_to(world, p),
            (Steering::Lookahead, None) => self.lookahead_to(world, map.cells.centres()[g]),
        };
        Some(self.pull_in(robot, steer))
    }

    /// The steering point `steer` pulled in to the carrot's distance from
    /// `robot` (along the segment to it), recorded for observers.
    fn pull_in(&mut self, robot: Point, steer: Point) -> Point {
        let steer = match self.carrot {
            Some(l) if robot.dist(steer) > l => robot + (steer - robot) * (l / robot.dist(steer)),
            _ => steer,
        };
        self.info.steer = Some(steer);
        steer
    }

    /// The steering point towards the sweep's point (`goal_point`): the
    /// look-ahead on the navigation grid, the carrot.
    fn steer_to_point(&mut self, world: &World<'_>) -> Option<Point> {
        let robot = world.pose.position();
        let goal = self.goal_point?;
        let steer = match self.steering {
            Steering::Lookahead => self.lookahead_to(world, goal),
            Steering::NextCell => goal,
        };
        Some(self.pull_in(robot, steer))
    }

    /// The look-ahead point towards `goal` (a sub-goal's centre); the
    /// navigation grid is built at the first need, the distance field once
    /// per goal.
    fn lookahead_to(&mut self, world: &World<'_>, goal: Point) -> Point {
        let map = world.map;
        let robot = world.pose.position();
        if map.region.segment_is_free(robot, goal) {
            return goal;
        }
        let p = &map.planner;
        let nav = self
            .nav
            .get_or_insert_with(|| NavGrid::new(&map.region, p.boundary_radius, p.obstacle_radius));
        if self.field.as_ref().is_none_or(|f| f.goal != goal) {
            self.field = Some(nav.field(&map.region, goal));
        }
        let field = self.field.as_ref().expect("just set");
        nav.lookahead(&map.region, field, robot).unwrap_or(goal)
    }
}

impl Planner for ActivePlanner {
    fn name(&self) -> &str {
        "active"
    }

    fn decide(&mut self, world: &World<'_>) -> Decision {
        let map = world.map;
        let pose = world.pose;
        self.info.scored.clear();
        self.info.steer = None;
        self.info.next_best = None;
        self.info.curiosity_computed = false;
        self.info.coverage = None;

        let mut detouring = false;
        let mode = match self.kind {
            PlannerKindParam::Paper => {
                let reason = switch::switch(map, pose.position(), world.visits, world.step);
                self.info.reason = Some(reason);
                reason.mode()
            }
            PlannerKindParam::Detection => {
                self.info.reason = None;
                Mode::Global
            }
            PlannerKindParam::Sweep => {
                self.info.reason = None;
                let robot = pose.position();
                if self.sweep.is_none() {
                    let p = &map.planner;
                    let sweep = Sweep::looped(
                        &map.region,
                        p.sweep_spacing,
                        p.sweep_angle.to_radians(),
                        p.sweep_loop,
                        p.sweep_inset,
                        robot,
                    );
                    if let (true, Some(det)) = (p.sweep_detour > 0.0, world.detection) {
                        self.last_pass = sweep.last_passes(det, p.sweep_spacing);
                    }
                    self.sweep = Some(sweep);
                }
                if let Some(cell) = self.sweep_detour(world) {
                    self.subgoal = Some(cell);
                    self.goal_point = None;
                    detouring = true;
                    Mode::Global
                } else {
                    match self.sweep.as_mut().and_then(|s| s.advance(robot)) {
                        Some(p) => {
                            self.goal_point = Some(p);
                            Mode::Systematic
                        }
                        None => Mode::Global,
                    }
                }
            }
        };
        let steer = match mode {
            Mode::Global if detouring => self.steer_to_subgoal(world),
            Mode::Global => self.global_target(world),
            Mode::Systematic => self.steer_to_point(world),
            Mode::Local => None,
        };
        self.last_mode = Some(mode);
        match mode {
            Mode::Global | Mode::Systematic => self.stats.global += 1,
            Mode::Local => self.stats.local += 1,
        }
        let subgoal = if mode == Mode::Global {
            self.subgoal
        } else {
            None
        };

        safety::feasible_candidates(map, pose, &mut self.candidates);
        if self.candidates.is_empty() {
            self.stats.turns_in_place += 1;
            let command = match steer {
                Some(t) => safety::turn_towards(pose, t, map.robot.turn_rate),
                None => safety::turn_towards_opening(map, pose),
            };
            return Decision {
                command,
                mode,
                turn_in_place: true,
                subgoal,
                exhausted: self.exhausted,
            };
        }

        self.points.clear();
        self.points
            .extend(self.candidates.iter().map(|c| c.end.position()));
        let track = map.planner.sweep_track;
        match (mode, steer, self.sweep.as_ref()) {
            (Mode::Systematic, Some(_), Some(sweep)) if track > 0 => {
                sweep.tracking_costs(map, &self.candidates, track, &mut self.f);
            }
            (Mode::Global | Mode::Systematic, Some(t), _) => {
                self.f.clear();
                self.f.extend(self.points.iter().map(|p| p.dist(t)));
                local::rescale(&mut self.f, radloc_core::scenario::EntropyScaling::Max);
            }
            (Mode::Global | Mode::Systematic, None, _) => {
                // Every cell visited: only the repulsion counts.
                self.f.clear();
                self.f.resize(self.points.len(), 0.0);
            }
            _ => {
                local::entropies(
                    world.filter,
                    world.estimate,
                    &map.detector,
                    &self.points,
                    &mut self.view,
                    &mut self.f,
                );
                local::rescale(&mut self.f, map.planner.entropy_scaling);
            }
        }
        let (a, b) = (map.planner.a, map.planner.b);
        let (rr, ro) = (map.planner.boundary_radius, map.planner.obstacle_radius);
        let mut best = 0;
        for (k, (c, &f)) in self.candidates.iter().zip(&self.f).enumerate() {
            let g = repulsion(&map.region, c.end.position(), rr, ro);
            let total = a * f + b * g;
            self.info.scored.push(Scored {
                candidate: *c,
                f,
                g,
                total,
            });
            if total < self.info.scored[best].total {
                best = k;
            }
        }
        let c = self.candidates[best];
        Decision {
            command: Command {
                v: c.command.v,
                omega: c.command.omega,
            },
            mode,
            turn_in_place: false,
            subgoal,
            exhausted: self.exhausted,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Visits;
    use radloc_core::math::Pose;
    use radloc_core::rng::{Stream, stream_rng};
    use radloc_core::scenario::Scenario;
    use radloc_filter::regularize::MoveCounts;
    use radloc_filter::{FilterConfig, ParticleFilter, StepInfo};

    fn step(log_rel: Real) -> StepInfo {
        StepInfo {
            iteration: 5,
            n_eff: 150.0,
            resampled: false,
            log_mean_weight: -7.0,
            log_relative_mean_weight: log_rel,
            moves: MoveCounts::default(),
        }
    }

    #[test]
    fn scenario_defaults_are_the_planner_defaults() {
        let from = ActivePlanner::from_params(&Scenario::reference_site().planner);
        let new = ActivePlanner::new();
        assert_eq!(from.steering, new.steering);
        assert_eq!(from.carrot, new.carrot);
        assert_eq!(from.target, new.target);
        assert_eq!(from.curiosity_cost, new.curiosity_cost);
        assert_eq!(from.curiosity_tie, new.curiosity_tie);
    }

    fn setup() -> (Scenario, Map, ParticleFilter) {
        let s = Scenario::load(None, &["filter.particles=300".into()]).unwrap();
        let map = Map::from_scenario(&s);
        let pf = ParticleFilter::new(
            FilterConfig::from_scenario(&s),
            stream_rng(3, 0, Stream::Filter),
        );
        (s, map, pf)
    }

    #[test]
    fn modes_sub_goals_and_turns() {
        let (_s, map, pf) = setup();
        let est = pf.peek_estimate();
        let mut visits = Visits::new(map.cells.len(), 3);
        let mut planner = ActivePlanner::new();
        planner.prepare(&map);
        let c = map.cells.centres()[10];
        let pose = Pose::new(c.x + 1.0, c.y, 0.0);
        let world = |pose, st, v: &Visits| -> Decision {
            let st: StepInfo = st;
            let w = World {
                map: &map,
                filter: &pf,
                estimate: &est,
                step: &st,
                pose,
                visits: v,
                detection: None,
                investigate: &[],
            };
            planner.clone().decide(&w)
        };
        // Ratio 1 in an unvisited cell: global, towards the own cell's centre.
        let d = world(pose, step(0.0), &visits);
        assert_eq!(d.mode, Mode::Global);
        assert_eq!(d.subgoal, Some(10));
        assert!(!d.turn_in_place);
        // Low ratio in an unvisited cell: local; the sub-goal is not reported.
        let d = world(pose, step(0.1f64.ln()), &visits);
        assert_eq!((d.mode, d.subgoal), (Mode::Local, None));
        // The robot's cell visited: global, to another cell.
        for _ in 0..3 {
            visits.record(Some(10));
        }
        let d = world(pose, step(0.1f64.ln()), &visits);
        assert_eq!(d.mode, Mode::Global);
        assert!(d.subgoal.is_some_and(|g| g != 10));
        // Facing the boundary 5 cm away: no forward action, turn in place.
        let b = map.region.boundary();
        let mid = (b[0] + b[1]) * 0.5;
        let e = b[1] - b[0];
        let normal_in = Point::new(-e.y, e.x) * (1.0 / (e.x * e.x + e.y * e.y).sqrt());
        let p = mid + normal_in * 0.05;
        let facing_out = (-normal_in.y).atan2(-normal_in.x);
        for lr in [0.0, 0.1f64.ln()] {
            let d = world(Pose::new(p.x, p.y, facing_out), step(lr), &visits);
            assert!(d.turn_in_place, "{d:?}");
            assert_eq!(d.command.v, 0.0);
            assert!((d.command.omega.abs() - map.robot.turn_rate).abs() < 1e-12);
        }
    }

    #[test]
    fn the_chosen_action_is_the_argmin() {
        let (_s, map, pf) = setup();
        let est = pf.peek_estimate();
        let visits = Visits::new(map.cells.len(), 3);
        let mut planner = ActivePlanner::new();
        let c = map.cells.centres()[12];
        // Global (ratio 1) and local (ratio 0.1): both rescale f by its max.
        for lr in [0.0, 0.1f64.ln()] {
            let st = step(lr);
            let w = World {
                map: &map,
                filter: &pf,
                estimate: &est,
                step: &st,
                pose: Pose::new(c.x - 1.2, c.y + 0.3, 0.4),
                visits: &visits,
                detection: None,
                investigate: &[],
            };
            let d = planner.decide(&w);
            let info = planner.last_info();
            assert_eq!(info.scored.len(), map.robot.actions.len());
            let best = info
                .scored
                .iter()
                .min_by(|a, b| a.total.total_cmp(&b.total))
                .unwrap();
            assert_eq!(best.candidate.command, d.command);
            let fmax = info.scored.iter().map(|s| s.f).fold(0.0, Real::max);
            assert!((fmax - 1.0).abs() < 1e-12, "{fmax}");
            for s in &info.scored {
                assert!((s.total - (map.planner.a * s.f + map.planner.b * s.g)).abs() < 1e-12);
            }
        }
    }
}
