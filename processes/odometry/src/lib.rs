//! Odometry (Section 5.1): the pose from measured wheel speeds, the lag update that accounts for
//! the part of the cycle the PI periods do not cover, and the pose predicted one cycle ahead.

mod integrate;
pub mod node;
mod stage;

pub use integrate::{integrate_pi_periods, lag_update, predict_one_cycle, CycleTiming};
pub use stage::{OdometryConfig, OdometryStage};
