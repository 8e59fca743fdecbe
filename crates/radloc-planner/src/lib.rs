//! Planners of radloc (Lazna & Zalud, §3; algorithm.md §4-6): the cell
//! decomposition and visit counting, differential-drive kinematics, hard
//! safety, the information-driven active planner (entropy-based local
//! planner, curiosity-based global planner, obstacle repulsion and the
//! switch between them) and the systematic (lawn-mower) survey.
//!
//! A planner is a component with one job ([`world::Planner::decide`]):
//! choose the next action from the filter's state and the map, so that a
//! better planner can be added beside this one and compared in a study.

pub mod active;
pub mod coverage;
pub mod global;
pub mod kinematics;
pub mod local;
pub mod navigation;
pub mod repulsion;
pub mod safety;
pub mod start;
pub mod sweep;
pub mod switch;
pub mod world;

pub use active::ActivePlanner;
pub use world::{Command, Decision, Map, Mode, Planner, Visits, World};
pub mod systematic;
