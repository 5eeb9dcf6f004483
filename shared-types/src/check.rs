//! Samples come from other processes: a stage checks what it receives before it uses it.

use crate::{PoseEstimate, ScanSample, SetpointSample, Telemetry, MAX_PI_PERIODS, MAX_SCAN_BEAMS};
use std::fmt;

/// A received sample that must not be used, naming the field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleError {
    pub sample: &'static str,
    pub field: &'static str,
    pub value: f64,
}

impl fmt::Display for SampleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} sample rejected: {} = {} is not a valid value",
            self.sample, self.field, self.value
        )
    }
}

impl std::error::Error for SampleError {}

fn finite(sample: &'static str, field: &'static str, value: f64) -> Result<(), SampleError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(SampleError {
            sample,
            field,
            value,
        })
    }
}

impl Telemetry {
    /// Rejects non-finite values and impossible counts.
    pub fn check(&self) -> Result<(), SampleError> {
        const S: &str = "telemetry";
        if self.n_periods as usize > MAX_PI_PERIODS {
            return Err(SampleError {
                sample: S,
                field: "n_periods",
                value: self.n_periods as f64,
            });
        }
        finite(S, "pi_period_s", self.pi_period_s)?;
        finite(S, "lag_s", self.lag_s)?;
        if self.pi_period_s < 0.0 || self.lag_s < 0.0 {
            return Err(SampleError {
                sample: S,
                field: "pi_period_s/lag_s",
                value: self.pi_period_s.min(self.lag_s),
            });
        }
        for m in &self.measured[..self.n_periods as usize] {
            finite(S, "measured.right_rad_s", m.right_rad_s)?;
            finite(S, "measured.left_rad_s", m.left_rad_s)?;
        }
        for (field, w) in [
            ("setpoint_in_force", self.setpoint_in_force),
            ("setpoint_next", self.setpoint_next),
        ] {
            finite(S, field, w.right_rad_s)?;
            finite(S, field, w.left_rad_s)?;
        }
        Ok(())
    }
}

impl PoseEstimate {
    pub fn check(&self) -> Result<(), SampleError> {
        const S: &str = "pose";
        for (field, p) in [("pose", self.pose), ("predicted", self.predicted)] {
            finite(S, field, p.x_m)?;
            finite(S, field, p.y_m)?;
            finite(S, field, p.theta_rad)?;
        }
        Ok(())
    }
}

impl SetpointSample {
    pub fn check(&self) -> Result<(), SampleError> {
        const S: &str = "setpoint";
        finite(S, "wheels.right_rad_s", self.wheels.right_rad_s)?;
        finite(S, "wheels.left_rad_s", self.wheels.left_rad_s)?;
        Ok(())
    }
}

impl ScanSample {
    /// Rejects a beam count above [`MAX_SCAN_BEAMS`], non-finite or impossible geometry, and
    /// ranges that are negative or non-finite (no return is [`crate::SCAN_NO_RETURN`], finite).
    pub fn check(&self) -> Result<(), SampleError> {
        const S: &str = "scan";
        if self.n_beams as usize > MAX_SCAN_BEAMS {
            return Err(SampleError {
                sample: S,
                field: "n_beams",
                value: self.n_beams as f64,
            });
        }
        finite(S, "pose.x_m", self.pose.x_m)?;
        finite(S, "pose.y_m", self.pose.y_m)?;
        finite(S, "pose.theta_rad", self.pose.theta_rad)?;
        finite(S, "angle_min_rad", self.angle_min_rad.into())?;
        finite(S, "angle_increment_rad", self.angle_increment_rad.into())?;
        let range_max_m = f64::from(self.range_max_m);
        if !(range_max_m.is_finite() && range_max_m > 0.0) {
            return Err(SampleError {
                sample: S,
                field: "range_max_m",
                value: range_max_m,
            });
        }
        for r in self.ranges() {
            let r = f64::from(*r);
            if !(r.is_finite() && r >= 0.0) {
                return Err(SampleError {
                    sample: S,
                    field: "ranges_m",
                    value: r,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_and_infinity_are_named() {
        let mut t = Telemetry {
            n_periods: 2,
            ..Default::default()
        };
        assert!(t.check().is_ok());
        t.measured[1].left_rad_s = f64::NAN;
        let e = t.check().unwrap_err();
        assert_eq!(e.field, "measured.left_rad_s");
        t.measured[1].left_rad_s = 0.0;
        t.n_periods = 17;
        assert_eq!(t.check().unwrap_err().field, "n_periods");

        let mut p = PoseEstimate::default();
        p.predicted.theta_rad = f64::INFINITY;
        assert!(p.check().unwrap_err().to_string().contains("predicted"));

        let mut s = SetpointSample::default();
        s.wheels.right_rad_s = f64::NEG_INFINITY;
        assert_eq!(s.check().unwrap_err().field, "wheels.right_rad_s");
    }

    #[test]
    fn a_scan_with_too_many_beams_or_a_bad_range_is_refused() {
        let mut scan = ScanSample {
            n_beams: 3,
            range_max_m: 4.0,
            ..Default::default()
        };
        scan.ranges_m[..3].copy_from_slice(&[1.0, crate::SCAN_NO_RETURN, 0.0]);
        assert!(scan.check().is_ok());
        assert!(scan.is_return(1.0) && !scan.is_return(crate::SCAN_NO_RETURN));
        scan.ranges_m[1] = f32::NAN;
        assert_eq!(scan.check().unwrap_err().field, "ranges_m");
        scan.ranges_m[1] = -0.5;
        assert_eq!(scan.check().unwrap_err().field, "ranges_m");
        scan.ranges_m[1] = 2.0;
        // Entries past n_beams are not looked at.
        scan.ranges_m[5] = f32::INFINITY;
        assert!(scan.check().is_ok());
        scan.n_beams = MAX_SCAN_BEAMS as u32 + 1;
        assert_eq!(scan.check().unwrap_err().field, "n_beams");
        scan.n_beams = 3;
        scan.range_max_m = 0.0;
        assert_eq!(scan.check().unwrap_err().field, "range_max_m");
        scan.range_max_m = 4.0;
        scan.pose.theta_rad = f64::NAN;
        assert_eq!(scan.check().unwrap_err().field, "pose.theta_rad");
    }
}
