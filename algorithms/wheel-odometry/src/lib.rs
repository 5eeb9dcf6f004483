//! Odometry (Section 5.1) as pure functions: the pose from the wheel speeds measured in each PI
//! period (Eq. 2), the lag update that accounts for the part of the cycle the PI periods do not
//! cover, and the pose predicted one cycle ahead.
//!
//! No samples, no transport: `stages::OdometryStage` turns a telemetry sample into a pose
//! estimate with these functions.
//!
//! # Closing gaps from the encoder counts
//!
//! Telemetry carries each wheel's cumulative encoder count (read at the end of the cycle's last
//! PI period) and the microcontroller's cycle counter, which counts every cycle whether or not
//! its telemetry arrived (docs/protocol.md section 5.5). When the counter jumps by k > 1, the
//! telemetry of k - 1 cycles is missing, but not their displacement: the count difference
//! between the two frames (wrapping subtraction, [`count_delta`]) is what each wheel turned from
//! the end of the previous frame's periods to the end of the current frame's. Take away the
//! counts of the current frame's own periods ([`counts_of_period`], which odometry integrates as
//! usual) and what remains, per wheel, is the travel of
//!
//! 1. the previous frame's lag (which its lag update had only estimated from the setpoints; the
//!    gap replaces that estimate with the measurement, so the stage restarts from the pose
//!    after the previous frame's periods), and
//! 2. the k - 1 missed cycles.
//!
//! [`bridge_gap`] integrates it as one arc for the lag and one arc per missed cycle. Each
//! wheel's travel is split over these segments in proportion to |setpoint| × duration, with the
//! setpoints in force as far as odometry knows them: the previous frame's `setpoint_in_force`
//! for its lag, and its `setpoint_next` for every missed cycle (odometry sees no later setpoint;
//! the planner answers no telemetry it did not get, so the microcontroller holds the last one
//! until its watchdog zeroes the wheels). A wheel commanded to rest throughout (coasting) is
//! split by duration. Each arc has constant curvature and is integrated exactly ([`arc_step`]),
//! so each wheel's total travel, and hence the heading change over the gap, is exactly the
//! measured one whatever the split; the split only shapes the path between the two frames
//! (where the heading changed along it). Travel that would need a wheel faster than
//! [`MAX_PLAUSIBLE_WHEEL_SPEED_RAD_S`] (a reboot in between) is not bridged.

use kinematics::{odometry_step, Pose2, RobotGeometry, WheelSpeeds};

mod gap;
pub use gap::{
    arc_step, bridge_gap, count_delta, counts_of_period, counts_to_rad, cycle_gap, Gap,
    WheelTravel, EXPLAINED_SLACK_COUNTS, EXPLAINED_SPEED_MARGIN_RAD_S,
    MAX_PLAUSIBLE_WHEEL_SPEED_RAD_S,
};

/// How a control cycle divides into PI periods and the uncovered lag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleTiming {
    pub pi_period_s: f64,
    pub pi_periods: u32,
    /// T_lag1 + T_lag2 = T_cycle - n T_PI.
    pub lag_s: f64,
}

impl CycleTiming {
    pub fn cycle_s(&self) -> f64 {
        self.pi_period_s * self.pi_periods as f64 + self.lag_s
    }
}

/// Eq. 2 once per PI period, with that period's measured wheel speeds.
pub fn integrate_pi_periods(
    geometry: &RobotGeometry,
    pose: Pose2,
    measured: &[WheelSpeeds],
    pi_period_s: f64,
) -> Pose2 {
    measured
        .iter()
        .fold(pose, |p, w| odometry_step(geometry, p, *w, pi_period_s))
}

/// The lag update (Section 5.1): Eq. 2 over T = T_cycle - n T_PI with the setpoints standing in
/// for the unmeasured speeds. Skipped when the setpoints are zero, and when the wheels were
/// measured standing still although driven (a blocked wheel), where the setpoints would lie.
pub fn lag_update(
    geometry: &RobotGeometry,
    pose: Pose2,
    setpoints: WheelSpeeds,
    last_measured: Option<WheelSpeeds>,
    lag_s: f64,
) -> Pose2 {
    if !lag_update_applies(setpoints, last_measured, lag_s) {
        return pose;
    }
    odometry_step(geometry, pose, setpoints, lag_s)
}

/// Whether [`lag_update`] moves the pose for these inputs (driven, not blocked, a lag).
pub fn lag_update_applies(
    setpoints: WheelSpeeds,
    last_measured: Option<WheelSpeeds>,
    lag_s: f64,
) -> bool {
    let wheels_stood_still = last_measured.is_some_and(|m| m.is_zero());
    !(setpoints.is_zero() || wheels_stood_still || lag_s <= 0.0)
}

/// The prediction (Section 5.1): the pose advanced by the displacement the setpoints produce
/// over one cycle, integrated the way odometry will measure it (n PI periods and the lag).
pub fn predict_one_cycle(
    geometry: &RobotGeometry,
    pose: Pose2,
    setpoints: WheelSpeeds,
    timing: &CycleTiming,
) -> Pose2 {
    let mut p = pose;
    for _ in 0..timing.pi_periods {
        p = odometry_step(geometry, p, setpoints, timing.pi_period_s);
    }
    if timing.lag_s > 0.0 {
        p = odometry_step(geometry, p, setpoints, timing.lag_s);
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: RobotGeometry = RobotGeometry::PAPER;
    const PAPER: CycleTiming = CycleTiming {
        pi_period_s: 0.033,
        pi_periods: 13,
        lag_s: 0.051,
    };

    #[test]
    fn paper_cycle_is_480_ms() {
        assert!((PAPER.cycle_s() - 0.480).abs() < 1e-12);
    }

    #[test]
    fn prediction_at_full_speed_is_the_papers_16_cm() {
        // Section 5.1: 10 rad/s for 0.480 s moves 0.034 * 10 * 0.480 = 0.1632 m.
        let p = predict_one_cycle(&G, Pose2::default(), WheelSpeeds::new(10.0, 10.0), &PAPER);
        assert!((p.x_m - 0.1632).abs() < 1e-12, "{p:?}");
        assert_eq!(p.y_m, 0.0);
    }

    #[test]
    fn lag_update_uses_setpoints_only_when_driven_and_moving() {
        let start = Pose2::default();
        let sp = WheelSpeeds::new(5.0, 5.0);
        // 0.034 * 5 * 0.051 = 0.00867 m.
        let p = lag_update(&G, start, sp, Some(WheelSpeeds::new(4.9, 5.1)), 0.051);
        assert!((p.x_m - 0.00867).abs() < 1e-12);
        assert_eq!(lag_update(&G, start, WheelSpeeds::ZERO, None, 0.051), start);
        assert_eq!(
            lag_update(&G, start, sp, Some(WheelSpeeds::ZERO), 0.051),
            start,
            "a blocked wheel pair must not be moved by its setpoints"
        );
    }

    #[test]
    fn pi_periods_sum_measured_speeds() {
        // Two periods of 6 rad/s straight then nothing: 2 * 0.034 * 6 * 0.033 = 0.013464 m.
        let m = [
            WheelSpeeds::new(6.0, 6.0),
            WheelSpeeds::new(6.0, 6.0),
            WheelSpeeds::ZERO,
        ];
        let p = integrate_pi_periods(&G, Pose2::default(), &m, 0.033);
        assert!((p.x_m - 0.013464).abs() < 1e-12);
    }
}

/// The odometry node's settings: the `[odometry]` table of launch.toml (beside the slot keys).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometrySettings {
    /// Give the planner the pose predicted one cycle ahead (Section 5.1; off in experiment 3).
    pub predict: bool,
    /// Integrate the uncovered lag of each cycle with the setpoints (Section 5.1; off in
    /// experiment 3).
    pub lag_compensation: bool,
}

impl OdometrySettings {
    pub const DEFAULT: Self = Self {
        predict: true,
        lag_compensation: true,
    };
}

impl Default for OdometrySettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}
