//! The settings of a simulated 2D range scanner (the scanner itself is `plant::Scanner`).

use serde::Deserialize;
use std::f64::consts::TAU;

/// Most beams one scan can have. A scan is a fixed array of this many ranges (16 KiB of f64),
/// so scanning never allocates; 1024 beams is a 0.35° step over a full turn, finer than the
/// small 2D lidars (360-720 beams) such a robot would carry.
pub const MAX_BEAMS: usize = 1024;

/// A 2D scanner: `beams` rays spread evenly over `fov_rad`, centred on the robot's heading.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSettings {
    /// Rays per scan, 1 to [`MAX_BEAMS`].
    pub beams: u32,
    /// Field of view, above 0 and at most a full turn (2π).
    pub fov_rad: f64,
    /// Longest range measured; a beam that meets nothing within it reports no return.
    pub range_max_m: f64,
    /// Standard deviation of the Gaussian noise added to each returned range; 0 for none.
    pub noise_std_m: f64,
    /// Seed of the noise: the same seed, pose and world give the same scan.
    pub seed: u64,
}

impl Default for SensorSettings {
    fn default() -> Self {
        Self {
            beams: 360,
            fov_rad: TAU,
            range_max_m: 4.0,
            noise_std_m: 0.01,
            seed: 1,
        }
    }
}

impl SensorSettings {
    /// The angle of beam `i` relative to the heading. Over a full turn the beams are 2π/n
    /// apart starting straight ahead (no beam twice at ±π); over a narrower field the first
    /// and last beams lie on its edges; a single beam looks straight ahead.
    pub fn beam_angle_rad(&self, i: usize) -> f64 {
        let n = self.beams.max(1) as usize;
        if n == 1 {
            0.0
        } else if self.fov_rad >= TAU {
            i as f64 * TAU / n as f64
        } else {
            -0.5 * self.fov_rad + i as f64 * self.fov_rad / (n - 1) as f64
        }
    }

    /// Refuses what cannot be scanned, naming the field.
    pub fn check(&self) -> Result<(), crate::ShapeFailure> {
        if self.beams == 0 || self.beams as usize > MAX_BEAMS {
            return Err((
                "beams".into(),
                format!("is {}: it must be between 1 and {MAX_BEAMS}", self.beams),
            ));
        }
        if !(self.fov_rad.is_finite() && self.fov_rad > 0.0 && self.fov_rad <= TAU + 1e-12) {
            return Err((
                "fov_rad".into(),
                format!(
                    "is {}: it must be above 0 and at most 2π ({TAU:.6})",
                    self.fov_rad
                ),
            ));
        }
        if !(self.range_max_m.is_finite()
            && self.range_max_m > 0.0
            && self.range_max_m <= crate::WORLD_LIMIT_M)
        {
            return Err((
                "range_max_m".into(),
                format!(
                    "is {}: it must be a finite number greater than 0, at most {} m",
                    self.range_max_m,
                    crate::WORLD_LIMIT_M
                ),
            ));
        }
        if !(self.noise_std_m.is_finite() && self.noise_std_m >= 0.0) {
            return Err((
                "noise_std_m".into(),
                format!(
                    "is {}: it must be a finite number, 0 or more",
                    self.noise_std_m
                ),
            ));
        }
        Ok(())
    }
}
