//! A mission end to end: the options that select an experiment, the outcome every run reports,
//! and [`simulate`], the deterministic closed loop of planner, odometry and simulated robot in
//! one process (for tests and parameter studies, far faster than real time).

mod closed_loop;
mod goal_log;
mod options;
mod outcome;
mod verdict;

pub use closed_loop::{cycle_limit, simulate, tracker_for, CycleRecord, Simulation};
pub use goal_log::GoalRecord;
pub use options::MissionOptions;
pub use outcome::{
    refusal_reason, CollisionJson, EndPose, EndReason, GoalJson, Outcome, OutcomeTracker, PoseJson,
    PoseSource,
};
pub use verdict::{Disagreement, HostVerdict};
