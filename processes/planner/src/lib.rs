//! The planner: from the robot's (predicted) pose to wheel setpoints.
//!
//! One cycle is [`PlannerStage::step`]: the artificial potential field (Eq. 3-7) with the vortex
//! field (Eq. 8-11), limited (Eq. 13) and turned into wheel speeds (Eq. 12), while
//! [`MissionMonitor`] decides whether the goal is reached or the robot stalled.

pub mod apf;
pub mod controller;
pub mod force_limit;
pub mod mission;
pub mod node;
mod stage;

pub use mission::{MissionMonitor, MissionVerdict};
pub use stage::{PlannerConfig, PlannerStage};

pub type Vec2 = nalgebra::Vector2<f64>;
