//! Where a restarted odometry picks up. A restart from the last pose alone loses the robot's
//! travel while no odometry ran (the planner got no pose, so the link's watchdog stopped the
//! wheels, but they turned until then). With the encoder counts of the telemetry that pose
//! came from, the first telemetry after the restart bridges that gap from the counts, as a
//! lost frame is bridged.

use kinematics::{Pose2, WheelSpeeds};
use shared_types::{Telemetry, MAX_PI_PERIODS};
use std::fmt;
use std::str::FromStr;
use wheel_odometry::{lag_update_applies, WheelTravel};

/// The last published pose and what odometry kept of the telemetry it integrated last.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResumePoint {
    /// The pose published for that telemetry (after its lag update).
    pub pose: Pose2,
    pub mcu_cycle: u32,
    pub count_right: i32,
    pub count_left: i32,
    pub counts_per_wheel_rev: u32,
    /// The wheel travel that pose's lag update added (0 if there was none).
    pub lag_travel: WheelTravel,
    /// The setpoints that telemetry announced for the cycles after it.
    pub setpoint_next: WheelSpeeds,
    /// The cycle's length, s (PI periods and lag).
    pub cycle_s: f64,
}

impl ResumePoint {
    /// The resume point of `pose`, the estimate odometry published for `t` with its lag update
    /// on or off (`lag_compensation`).
    pub fn new(pose: Pose2, t: &Telemetry, lag_compensation: bool) -> Self {
        let n = f64::from(t.n_periods);
        let setpoints: WheelSpeeds = t.setpoint_in_force.into();
        let last = (t.n_periods as usize)
            .min(MAX_PI_PERIODS)
            .checked_sub(1)
            .map(|i| WheelSpeeds::from(t.measured[i]));
        let lag_travel = if lag_compensation && lag_update_applies(setpoints, last, t.lag_s) {
            WheelTravel {
                right_rad: setpoints.right_rad_s * t.lag_s,
                left_rad: setpoints.left_rad_s * t.lag_s,
            }
        } else {
            WheelTravel::default()
        };
        Self {
            pose,
            mcu_cycle: t.mcu_cycle,
            count_right: t.count_right,
            count_left: t.count_left,
            counts_per_wheel_rev: t.counts_per_wheel_rev,
            lag_travel,
            setpoint_next: t.setpoint_next.into(),
            cycle_s: t.pi_period_s * n + t.lag_s,
        }
    }
}

/// `X,Y,THETA,MCU_CYCLE,COUNT_R,COUNT_L,COUNTS_PER_REV,LAG_R_RAD,LAG_L_RAD,NEXT_R,NEXT_L,
/// CYCLE_S`: the form of
/// odometry's `--resume` argument, written by the launcher and read back by the process.
impl fmt::Display for ResumePoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            self.pose.x_m,
            self.pose.y_m,
            self.pose.theta_rad,
            self.mcu_cycle,
            self.count_right,
            self.count_left,
            self.counts_per_wheel_rev,
            self.lag_travel.right_rad,
            self.lag_travel.left_rad,
            self.setpoint_next.right_rad_s,
            self.setpoint_next.left_rad_s,
            self.cycle_s
        )
    }
}

impl FromStr for ResumePoint {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let fields: Vec<&str> = s.split(',').map(str::trim).collect();
        let [x, y, th, cycle, r, l, cpr, lr, ll, nr, nl, cycle_s] = fields[..] else {
            return Err(format!(
                "{s:?}: expected 12 comma-separated values X,Y,THETA,MCU_CYCLE,COUNT_R,COUNT_L,\
                 COUNTS_PER_REV,LAG_R_RAD,LAG_L_RAD,NEXT_R,NEXT_L,CYCLE_S"
            ));
        };
        let real = |name: &str, v: &str| -> Result<f64, String> {
            match v.parse::<f64>() {
                Ok(n) if n.is_finite() => Ok(n),
                _ => Err(format!("{name} {v:?} in {s:?}: not a finite number")),
            }
        };
        let int = |name: &str, v: &str| -> Result<i64, String> {
            v.parse::<i64>()
                .map_err(|e| format!("{name} {v:?} in {s:?}: {e}"))
        };
        let u32_of = |name: &str, v: &str| -> Result<u32, String> {
            u32::try_from(int(name, v)?).map_err(|e| format!("{name} {v:?} in {s:?}: {e}"))
        };
        let i32_of = |name: &str, v: &str| -> Result<i32, String> {
            i32::try_from(int(name, v)?).map_err(|e| format!("{name} {v:?} in {s:?}: {e}"))
        };
        Ok(Self {
            pose: Pose2::new(real("X", x)?, real("Y", y)?, real("THETA", th)?),
            mcu_cycle: u32_of("MCU_CYCLE", cycle)?,
            count_right: i32_of("COUNT_R", r)?,
            count_left: i32_of("COUNT_L", l)?,
            counts_per_wheel_rev: u32_of("COUNTS_PER_REV", cpr)?,
            lag_travel: WheelTravel {
                right_rad: real("LAG_R_RAD", lr)?,
                left_rad: real("LAG_L_RAD", ll)?,
            },
            setpoint_next: WheelSpeeds::new(real("NEXT_R", nr)?, real("NEXT_L", nl)?),
            cycle_s: real("CYCLE_S", cycle_s)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_argument_reads_back_what_was_written() {
        let r = ResumePoint {
            pose: Pose2::new(1.25, -0.5, 0.785_398_163_397_448_4 + 1e-9),
            mcu_cycle: 4_000_000_000,
            count_right: -2_000_000_000,
            count_left: 17,
            counts_per_wheel_rev: 576,
            lag_travel: WheelTravel {
                right_rad: -0.102,
                left_rad: 1e-3,
            },
            setpoint_next: WheelSpeeds::new(3.5, -1.0 / 3.0),
            cycle_s: 0.48,
        };
        assert_eq!(r.to_string().parse::<ResumePoint>(), Ok(r));
    }

    #[test]
    fn a_bad_argument_names_the_field() {
        let e = "1,2,3,4,5,6,7,8,9".parse::<ResumePoint>().unwrap_err();
        assert!(e.contains("expected 12"), "{e}");
        let e = "1,2,nan,4,5,6,7,8,9,1,2,0.48"
            .parse::<ResumePoint>()
            .unwrap_err();
        assert!(e.contains("THETA"), "{e}");
        let e = "1,2,3,-4,5,6,7,8,9,1,2,0.48"
            .parse::<ResumePoint>()
            .unwrap_err();
        assert!(e.contains("MCU_CYCLE"), "{e}");
    }
}
