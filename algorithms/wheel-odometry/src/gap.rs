//! Closing a telemetry gap from the cumulative encoder counts (see the crate's doc comment for
//! the model).

use kinematics::{wrap_angle_rad, Pose2, RobotGeometry, WheelSpeeds};
use std::f64::consts::TAU;

/// Wrapping difference of two cumulative encoder counts (docs/protocol.md section 5.5): exact
/// while fewer than 2^31 counts pass between the two readings.
pub fn count_delta(prev: i32, now: i32) -> i32 {
    now.wrapping_sub(prev)
}

/// Cycles from `prev` to `now` on the microcontroller's wrapping u32 cycle counter: 1 =
/// consecutive, k > 1 = k - 1 cycles missing, 0 = the same cycle again; a value of 2^31 or more
/// is a step back (a reboot), not a gap.
pub fn cycle_gap(prev: u32, now: u32) -> u32 {
    now.wrapping_sub(prev)
}

/// The whole encoder counts a PI period's measured average speed stands for. The speed was
/// computed from a whole number of counts over the period (on the wire rounded to 1 mrad/s,
/// about 0.003 of a count here), so rounding recovers them exactly.
pub fn counts_of_period(speed_rad_s: f64, period_s: f64, counts_per_wheel_rev: u32) -> i64 {
    (speed_rad_s * period_s * f64::from(counts_per_wheel_rev) / TAU).round() as i64
}

/// Wheel angle of `counts` encoder counts, rad (0 when the counts per revolution are unknown).
pub fn counts_to_rad(counts: i64, counts_per_wheel_rev: u32) -> f64 {
    if counts_per_wheel_rev == 0 {
        return 0.0;
    }
    counts as f64 * TAU / f64::from(counts_per_wheel_rev)
}

/// How far each wheel turned, rad of wheel angle (positive forward).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelTravel {
    pub right_rad: f64,
    pub left_rad: f64,
}

/// The pose after the wheels turned by `travel` along one arc of constant curvature (the exact
/// solution of Eq. 1 for wheel speeds in a constant ratio): heading change
/// `dθ = R (φ_R - φ_L) / 2L`, path length `s = R (φ_R + φ_L) / 2`, and the chord
/// `s · sin(dθ/2) / (dθ/2)` along the mean heading `θ + dθ/2`.
pub fn arc_step(geometry: &RobotGeometry, pose: Pose2, travel: WheelTravel) -> Pose2 {
    let r = geometry.wheel_radius_m;
    let s = r / 2.0 * (travel.right_rad + travel.left_rad);
    let d_theta = r / geometry.wheel_separation_m * (travel.right_rad - travel.left_rad);
    let half = 0.5 * d_theta;
    let chord = if half.abs() < 1e-9 {
        s
    } else {
        s * half.sin() / half
    };
    let mean = pose.theta_rad + half;
    Pose2 {
        x_m: pose.x_m + chord * mean.cos(),
        y_m: pose.y_m + chord * mean.sin(),
        theta_rad: wrap_angle_rad(pose.theta_rad + d_theta),
    }
}

/// Faster than this a wheel cannot turn (the wire's limit is 32.767 rad/s): a gap whose counts
/// would need more was not a gap of this microcontroller's counting (a reboot in between), and
/// is not bridged.
pub const MAX_PLAUSIBLE_WHEEL_SPEED_RAD_S: f64 = 40.0;

/// What odometry knows of a gap between the last telemetry it integrated and the current one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gap {
    /// Each wheel's travel that no integrated PI period covers: the count difference between
    /// the two frames minus the counts of the current frame's periods.
    pub travel: WheelTravel,
    /// The previous frame's lag (after its periods, which its counts were read at the end of),
    /// and the setpoints in force during it.
    pub lag_s: f64,
    pub lag_setpoints: WheelSpeeds,
    /// The cycles whose telemetry is missing (the cycle counter's jump minus one), their
    /// length, and the setpoints taken to be in force during them.
    pub missed_cycles: u32,
    pub cycle_s: f64,
    pub missed_setpoints: WheelSpeeds,
}

impl Gap {
    /// The time the gap's travel took: the previous lag and the missed cycles.
    pub fn duration_s(&self) -> f64 {
        self.lag_s.max(0.0) + f64::from(self.missed_cycles) * self.cycle_s.max(0.0)
    }

    /// Whether the travel is physically possible in the gap's duration (see
    /// [`MAX_PLAUSIBLE_WHEEL_SPEED_RAD_S`]) and finite.
    pub fn is_plausible(&self) -> bool {
        let limit = MAX_PLAUSIBLE_WHEEL_SPEED_RAD_S * self.duration_s();
        self.travel.right_rad.is_finite()
            && self.travel.left_rad.is_finite()
            && self.travel.right_rad.abs() <= limit
            && self.travel.left_rad.abs() <= limit
    }
}

/// How much faster than the fastest speed it was measured or commanded at a wheel may turn
/// during a lag or a missed cycle before the counts are called unexplained: the PI
/// controllers' overshoot and a cycle's acceleration toward a new setpoint stay well within it.
pub const EXPLAINED_SPEED_MARGIN_RAD_S: f64 = 2.0;

/// Counts beyond the speed bound that are still explained: a period's measured speed stands
/// for whole counts, but the encoder's edges fall anywhere in the period.
pub const EXPLAINED_SLACK_COUNTS: f64 = 2.0;

impl Gap {
    /// Whether the periods and the lag (and the missed cycles) explain the gap's travel: each
    /// wheel turned no farther than it could at [`EXPLAINED_SPEED_MARGIN_RAD_S`] above the
    /// fastest speed it is known to have had (`last_measured`, the last PI period before the
    /// gap, and the setpoints in force), over the gap's duration, plus
    /// [`EXPLAINED_SLACK_COUNTS`]. A firmware stall that let the wheels turn on while no
    /// cycle ran fails this: its travel needs more time than the lag.
    pub fn is_explained(&self, last_measured: WheelSpeeds, counts_per_wheel_rev: u32) -> bool {
        let slack_rad = if counts_per_wheel_rev == 0 {
            0.0
        } else {
            EXPLAINED_SLACK_COUNTS * TAU / f64::from(counts_per_wheel_rev)
        };
        let m = f64::from(self.missed_cycles);
        let bound = |last: f64, lag_sp: f64, missed_sp: f64| {
            let lag_speed = last.abs().max(lag_sp.abs()) + EXPLAINED_SPEED_MARGIN_RAD_S;
            let cycle_speed = lag_speed.max(missed_sp.abs() + EXPLAINED_SPEED_MARGIN_RAD_S);
            lag_speed * self.lag_s.max(0.0) + cycle_speed * m * self.cycle_s.max(0.0) + slack_rad
        };
        let right = bound(
            last_measured.right_rad_s,
            self.lag_setpoints.right_rad_s,
            self.missed_setpoints.right_rad_s,
        );
        let left = bound(
            last_measured.left_rad_s,
            self.lag_setpoints.left_rad_s,
            self.missed_setpoints.left_rad_s,
        );
        self.travel.right_rad.abs() <= right && self.travel.left_rad.abs() <= left
    }

    /// The gap seen from the previous frame's lag-updated pose rather than from the pose after
    /// its periods: `lag_travel`, the wheel travel the lag update already moved the pose by, is
    /// taken off the measured travel, and the rest goes to the missed cycles. A resumed
    /// odometry, which knows only the pose it published, bridges this way.
    pub fn after_lag(&self, lag_travel: WheelTravel) -> Gap {
        Gap {
            travel: WheelTravel {
                right_rad: self.travel.right_rad - lag_travel.right_rad,
                left_rad: self.travel.left_rad - lag_travel.left_rad,
            },
            lag_s: 0.0,
            lag_setpoints: WheelSpeeds::ZERO,
            ..*self
        }
    }
}

/// One wheel's share of the gap's travel for the lag and for each missed cycle: in proportion
/// to |setpoint| × duration, or to the duration alone when the wheel was commanded to rest
/// throughout (it coasted).
fn shares(lag_setpoint: f64, missed_setpoint: f64, gap: &Gap) -> (f64, f64) {
    let m = f64::from(gap.missed_cycles);
    let lag_s = gap.lag_s.max(0.0);
    let cycle_s = gap.cycle_s.max(0.0);
    let (w_lag, w_cycle) = (lag_setpoint.abs() * lag_s, missed_setpoint.abs() * cycle_s);
    let total = w_lag + m * w_cycle;
    if total > 0.0 && total.is_finite() {
        return (w_lag / total, w_cycle / total);
    }
    let total = lag_s + m * cycle_s;
    if total > 0.0 {
        (lag_s / total, cycle_s / total)
    } else if m > 0.0 {
        (0.0, 1.0 / m)
    } else {
        (1.0, 0.0)
    }
}

/// Closes a gap (see the crate's doc comment): from `pose`, the pose after the previous frame's
/// periods, one arc for the previous frame's lag and one per missed cycle, whose wheel travels
/// are the gap's travel split in proportion to the setpoints in force. Each wheel's total travel
/// over the gap is exactly the measured one.
pub fn bridge_gap(geometry: &RobotGeometry, pose: Pose2, gap: &Gap) -> Pose2 {
    let (r_lag, r_cycle) = shares(
        gap.lag_setpoints.right_rad_s,
        gap.missed_setpoints.right_rad_s,
        gap,
    );
    let (l_lag, l_cycle) = shares(
        gap.lag_setpoints.left_rad_s,
        gap.missed_setpoints.left_rad_s,
        gap,
    );
    let t = gap.travel;
    let mut p = pose;
    if r_lag != 0.0 || l_lag != 0.0 {
        p = arc_step(
            geometry,
            p,
            WheelTravel {
                right_rad: t.right_rad * r_lag,
                left_rad: t.left_rad * l_lag,
            },
        );
    }
    let per_cycle = WheelTravel {
        right_rad: t.right_rad * r_cycle,
        left_rad: t.left_rad * l_cycle,
    };
    for _ in 0..gap.missed_cycles {
        p = arc_step(geometry, p, per_cycle);
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const G: RobotGeometry = RobotGeometry::PAPER;
    const CPR: u32 = 576;

    fn gap(travel: WheelTravel, missed: u32, sp: WheelSpeeds) -> Gap {
        Gap {
            travel,
            lag_s: 0.051,
            lag_setpoints: sp,
            missed_cycles: missed,
            cycle_s: 0.480,
            missed_setpoints: sp,
        }
    }

    /// The gap travel a wrapped pair of counts gives, as the stage computes it.
    fn travel_of(prev: (i32, i32), now: (i32, i32), period_counts: (i64, i64)) -> WheelTravel {
        WheelTravel {
            right_rad: counts_to_rad(i64::from(count_delta(prev.0, now.0)) - period_counts.0, CPR),
            left_rad: counts_to_rad(i64::from(count_delta(prev.1, now.1)) - period_counts.1, CPR),
        }
    }

    #[test]
    fn counts_and_cycles_wrap() {
        assert_eq!(count_delta(i32::MAX, i32::MIN), 1);
        assert_eq!(count_delta(i32::MIN, i32::MAX), -1);
        assert_eq!(count_delta(-5, 7), 12);
        assert_eq!(cycle_gap(u32::MAX, 1), 2);
        assert_eq!(cycle_gap(9, 9), 0);
        assert!(cycle_gap(10, 3) >= 1 << 31, "a step back is no gap");
    }

    #[test]
    fn a_period_speed_gives_back_its_counts() {
        // 15 counts in 33 ms, as the simulated encoder and the wire (mrad/s) report them.
        let exact = 15.0 * TAU / 576.0 / 0.033;
        assert_eq!(counts_of_period(exact, 0.033, CPR), 15);
        let wire = (exact * 1000.0).round() / 1000.0;
        assert_eq!(counts_of_period(wire, 0.033, CPR), 15);
        assert_eq!(counts_of_period(-wire, 0.033, CPR), -15);
    }

    #[test]
    fn a_straight_gap_moves_the_measured_distance() {
        // 576 counts = one wheel turn = 2 pi R = 0.21363 m on both wheels.
        let t = WheelTravel {
            right_rad: TAU,
            left_rad: TAU,
        };
        let p = bridge_gap(&G, Pose2::default(), &gap(t, 3, WheelSpeeds::new(5.0, 5.0)));
        assert!((p.x_m - TAU * 0.034).abs() < 1e-12, "{p:?}");
        assert!(p.y_m.abs() < 1e-12 && p.theta_rad.abs() < 1e-12, "{p:?}");
    }

    #[test]
    fn an_arc_ends_on_the_circle() {
        // Right wheel 2 rad, left 1 rad: dθ = 0.034 / 0.147 rad, radius s / dθ.
        let t = WheelTravel {
            right_rad: 2.0,
            left_rad: 1.0,
        };
        let p = arc_step(&G, Pose2::default(), t);
        let d_theta = 0.034 / 0.147;
        let radius = 0.034 * 1.5 / d_theta;
        assert!((p.theta_rad - d_theta).abs() < 1e-12);
        assert!((p.x_m - radius * d_theta.sin()).abs() < 1e-12, "{p:?}");
        assert!(
            (p.y_m - radius * (1.0 - d_theta.cos())).abs() < 1e-12,
            "{p:?}"
        );
    }

    #[test]
    fn the_split_follows_the_setpoints() {
        // Setpoints zero in the lag: all the travel goes to the missed cycles, and with equal
        // setpoints there the result is the one arc of the whole travel.
        let t = WheelTravel {
            right_rad: 3.0,
            left_rad: 2.0,
        };
        let g = Gap {
            lag_setpoints: WheelSpeeds::ZERO,
            ..gap(t, 4, WheelSpeeds::new(3.0, 2.0))
        };
        let bridged = bridge_gap(&G, Pose2::new(1.0, 2.0, 0.3), &g);
        let one_arc = arc_step(&G, Pose2::new(1.0, 2.0, 0.3), t);
        assert!(
            (bridged.x_m - one_arc.x_m).abs() < 1e-12,
            "{bridged:?} {one_arc:?}"
        );
        assert!((bridged.y_m - one_arc.y_m).abs() < 1e-12);
        assert!((bridged.theta_rad - one_arc.theta_rad).abs() < 1e-12);
        // Everything commanded to rest: the coasting travel is spread over the durations.
        let rest = gap(t, 2, WheelSpeeds::ZERO);
        let p = bridge_gap(&G, Pose2::default(), &rest);
        let whole = arc_step(&G, Pose2::default(), t);
        assert!((p.theta_rad - whole.theta_rad).abs() < 1e-12);
    }

    #[test]
    fn implausible_travel_is_not_a_gap() {
        let g = gap(
            WheelTravel {
                right_rad: 1e6,
                left_rad: 0.0,
            },
            2,
            WheelSpeeds::new(5.0, 5.0),
        );
        assert!(!g.is_plausible());
        let ok = gap(
            WheelTravel {
                right_rad: 5.0,
                left_rad: 5.0,
            },
            2,
            WheelSpeeds::new(5.0, 5.0),
        );
        assert!(ok.is_plausible());
    }

    #[test]
    fn a_lag_explains_its_travel_and_a_stall_does_not() {
        // 10 rad/s in the periods and the setpoint: a 51 ms lag turns the wheel 0.51 rad.
        let sp = WheelSpeeds::new(10.0, 10.0);
        let lag = |r: f64, l: f64| Gap {
            missed_cycles: 0,
            ..gap(
                WheelTravel {
                    right_rad: r,
                    left_rad: l,
                },
                0,
                sp,
            )
        };
        assert!(lag(0.51, 0.51).is_explained(sp, CPR));
        // Stopped during the lag (a Stop, a blocked wheel): less travel is explained.
        assert!(lag(0.0, 0.1).is_explained(sp, CPR));
        // 1.4 s of a stall at 10 rad/s on top of the lag: 14 rad more than the lag allows.
        assert!(!lag(0.51 + 14.0, 0.51 + 14.0).is_explained(sp, CPR));
        // One wheel alone is enough.
        assert!(!lag(0.51, 2.0).is_explained(sp, CPR));
        // Three missed cycles at the same speed are explained by the missed cycles.
        let three = gap(
            WheelTravel {
                right_rad: 0.51 + 3.0 * 4.8,
                left_rad: 0.51 + 3.0 * 4.8,
            },
            3,
            sp,
        );
        assert!(three.is_explained(sp, CPR));
    }

    proptest! {
        /// The bridged pose depends on how far the wheels turned, never on where the wrapping
        /// counters stood: the same travel across the i32 wrap gives the same pose as from 0.
        #[test]
        fn bridging_is_the_same_across_the_count_wrap(
            start_r in any::<i32>(),
            start_l in any::<i32>(),
            d_r in -200_000i32..200_000,
            d_l in -200_000i32..200_000,
            p_r in -500i64..500,
            p_l in -500i64..500,
            missed in 1u32..12,
            sp_r in -10.0f64..10.0,
            sp_l in -10.0f64..10.0,
        ) {
            let now = (start_r.wrapping_add(d_r), start_l.wrapping_add(d_l));
            let wrapped = travel_of((start_r, start_l), now, (p_r, p_l));
            let from_zero = travel_of((0, 0), (d_r, d_l), (p_r, p_l));
            prop_assert_eq!(wrapped, from_zero);
            let sp = WheelSpeeds::new(sp_r, sp_l);
            let a = bridge_gap(&G, Pose2::default(), &gap(wrapped, missed, sp));
            let b = bridge_gap(&G, Pose2::default(), &gap(from_zero, missed, sp));
            prop_assert_eq!(a, b);
        }

        /// Whatever the split, each wheel's travel over the gap is the measured one: the
        /// heading change is exactly R (φ_R - φ_L) / 2L of the total travel.
        #[test]
        fn the_heading_change_is_the_measured_one(
            d_r in -3000i64..3000,
            d_l in -3000i64..3000,
            missed in 1u32..12,
            sp_lag in -10.0f64..10.0,
            sp_r in -10.0f64..10.0,
            sp_l in -10.0f64..10.0,
        ) {
            let t = WheelTravel {
                right_rad: counts_to_rad(d_r, CPR),
                left_rad: counts_to_rad(d_l, CPR),
            };
            let g = Gap {
                lag_setpoints: WheelSpeeds::new(sp_lag, sp_lag),
                ..gap(t, missed, WheelSpeeds::new(sp_r, sp_l))
            };
            let p = bridge_gap(&G, Pose2::default(), &g);
            let expected = wrap_angle_rad(0.034 / 0.147 * (t.right_rad - t.left_rad));
            let diff = wrap_angle_rad(p.theta_rad - expected);
            prop_assert!(diff.abs() < 1e-9, "{} vs {}", p.theta_rad, expected);
            // Straight-line travel never exceeds the longer wheel's path.
            let reach = 0.034 * t.right_rad.abs().max(t.left_rad.abs());
            prop_assert!(p.x_m.hypot(p.y_m) <= reach + 1e-9);
        }
    }
}
