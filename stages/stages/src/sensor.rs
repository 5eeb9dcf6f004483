//! The simulated range sensor as a stage: the cycle's telemetry in (its true pose at the sample
//! time), one scan of the scenario's world out. The range-sensor process and the in-process
//! closed loop run this same step.

use crate::{Stage, StepOutcome};
use kinematics::Pose2;
use plant::Scanner;
use shared_types::{
    SampleError, ScanSample, Stamp, Telemetry, MAX_SCAN_BEAMS, SCAN_NO_RETURN, STATUS_SIMULATED,
};
use world::{SensorSettings, World};

/// Scans `world` from the true pose each telemetry carries.
#[derive(Debug, Clone)]
pub struct SensorStage {
    scanner: Scanner,
    world: World,
}

impl SensorStage {
    pub fn new(settings: SensorSettings, world: World) -> Self {
        Self {
            scanner: Scanner::new(settings),
            world,
        }
    }

    /// One scan from `pose` into a sample (header left default: the caller's). Allocates
    /// nothing: the scanner reuses its fixed array and the sample is plain data.
    pub fn scan_from(&mut self, pose: Pose2) -> ScanSample {
        let settings = *self.scanner.settings();
        let scan = self.scanner.scan(pose, &self.world);
        let mut out = ScanSample {
            pose: pose.into(),
            angle_min_rad: settings.beam_angle_rad(0) as f32,
            angle_increment_rad: if scan.ranges_m().len() > 1 {
                (settings.beam_angle_rad(1) - settings.beam_angle_rad(0)) as f32
            } else {
                0.0
            },
            range_max_m: settings.range_max_m as f32,
            n_beams: scan.ranges_m().len().min(MAX_SCAN_BEAMS) as u32,
            ..ScanSample::default()
        };
        for (o, r) in out.ranges_m.iter_mut().zip(scan.ranges_m()) {
            *o = if r.is_finite() {
                *r as f32
            } else {
                SCAN_NO_RETURN
            };
        }
        out
    }

    /// One cycle: the scan from the telemetry's true pose. Telemetry without a true pose (not
    /// from a simulated robot) or with a non-finite one is refused and nothing is published:
    /// the planner then sees no scan for the cycle.
    pub fn step(&mut self, input: &Telemetry) -> Result<ScanSample, SampleError> {
        if input.status & STATUS_SIMULATED == 0 {
            return Err(SampleError {
                sample: "telemetry",
                field: "status (no true pose: not a simulated robot)",
                value: f64::from(input.status),
            });
        }
        let p = input.true_pose;
        for (field, v) in [
            ("true_pose.x_m", p.x_m),
            ("true_pose.y_m", p.y_m),
            ("true_pose.theta_rad", p.theta_rad),
        ] {
            if !v.is_finite() {
                return Err(SampleError {
                    sample: "telemetry",
                    field,
                    value: v,
                });
            }
        }
        let mut out = self.scan_from(p.into());
        out.header = input.header;
        Ok(out)
    }
}

impl Stage for SensorStage {
    type Input = Telemetry;
    type Output = ScanSample;
    // The stamp trail has no sensor points (adding them would change every sample's layout):
    // the scan carries the telemetry's stamps on, and its own times in its fields.
    const RECEIVED: Option<Stamp> = None;
    const PUBLISHED: Option<Stamp> = None;

    fn stamp_output(output: &mut ScanSample, received_ns: u64, published_ns: u64) {
        output.sensor_received_ns = received_ns;
        output.sensor_published_ns = published_ns;
    }

    fn step(&mut self, input: &Telemetry) -> StepOutcome<ScanSample> {
        match SensorStage::step(self, input) {
            Ok(s) => StepOutcome::Publish(s),
            Err(error) => StepOutcome::Refused {
                error,
                fallback: None,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use world::{Point2, Wall};

    fn wall_ahead() -> World {
        World {
            walls: vec![Wall::new(
                Point2::new(2.0, -3.0),
                Point2::new(2.0, 3.0),
                0.0,
            )],
            ..World::default()
        }
    }

    #[test]
    fn a_scan_of_a_wall_ahead_reads_its_distance_and_no_return_behind() {
        let settings = SensorSettings {
            beams: 4,
            noise_std_m: 0.0,
            ..SensorSettings::default()
        };
        let mut s = SensorStage::new(settings, wall_ahead());
        let t = Telemetry {
            status: STATUS_SIMULATED,
            true_pose: Pose2::new(0.5, 0.0, 0.0).into(),
            ..Default::default()
        };
        let scan = s.step(&t).expect("a scan");
        assert!(scan.check().is_ok());
        assert_eq!(scan.n_beams, 4);
        assert!((scan.ranges_m[0] - 1.5).abs() < 1e-6, "{:?}", scan.ranges());
        // Behind (beam 2 at pi) the wall is out of range: no return, finite.
        assert_eq!(scan.ranges_m[2], SCAN_NO_RETURN);
        assert!(!scan.is_return(scan.ranges_m[2]));
        assert!((scan.beam_angle_rad(2) - std::f64::consts::PI).abs() < 1e-6);
    }

    #[test]
    fn telemetry_without_a_true_pose_is_refused() {
        let mut s = SensorStage::new(SensorSettings::default(), wall_ahead());
        let e = s.step(&Telemetry::default()).expect_err("no true pose");
        assert!(e.field.contains("no true pose"), "{e}");
    }
}
