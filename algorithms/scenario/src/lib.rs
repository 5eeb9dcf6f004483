//! The mission description shared by every stage: where the robot starts, where it must go,
//! the known obstacles, and the parameters of the paper (Table 1, Section 5.1).
//!
//! A scenario is a TOML file (`scenarios/paper.toml` is the paper's setup). Every section except
//! `start`, `goal` and `obstacles` defaults to the paper's values, so a file names only what it
//! changes. [`Scenario::load`] parses and validates; every error names the key and the reason.
//!
//! Besides the paper's `obstacles` (points, or circles with `radius_m`), the world can hold
//! walls, circles and polygons (the `world` crate's shapes); [`Scenario::world`] gathers them
//! all, the obstacles included, for collisions, clearance and the scanner:
//!
//! ```toml
//! perception = "known"          # or "sensed": the planner must find the obstacles itself
//!
//! [[walls]]                     # a segment with a thickness (rounded ends)
//! from = [0.0, 1.0]
//! to = [3.0, 1.0]
//! thickness_m = 0.05            # default 0.05
//!
//! [[circles]]
//! centre = [1.5, 0.4]
//! radius_m = 0.15
//!
//! [[polygons]]                  # at least 3 corners, either sense
//! points = [[2.0, -0.5], [2.5, -0.5], [2.25, 0.0]]
//!
//! [[waypoints]]                # visited in order before [goal]; optional
//! x_m = 1.0
//! y_m = 0.5
//! precision_radius_m = 0.2      # default: the goal's
//!
//! [robot]
//! body_radius_m = 0.10          # the robot collides closer than this (default 0.10)
//!
//! [sensor]                      # the simulated scanner (plant::Scanner); all optional
//! beams = 360
//! fov_rad = 6.283185307179586
//! range_max_m = 4.0
//! noise_std_m = 0.01
//! seed = 1
//! ```

mod error;
mod mission_state;
mod params;
mod validate;

pub use error::ScenarioError;
pub use mission_state::MissionState;
pub use validate::{
    GAIN_MAX, MAX_CIRCLES, MAX_POINTS, MAX_POLYGONS, MAX_POLYGON_POINTS, MAX_POLYGON_POINTS_TOTAL,
    MAX_WALLS, MAX_WAYPOINTS, WHEEL_SPEED_MAX_RAD_S,
};

/// The largest scenario file read, in bytes: far above any world within the size limits
/// ([`MAX_WALLS`], ...), checked before the file is read or parsed, so a huge file costs
/// nothing.
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// The shortest and the longest control cycle a run or a sweep may have.
pub const MIN_CYCLE: std::time::Duration = std::time::Duration::from_millis(1);
pub const MAX_CYCLE: std::time::Duration = std::time::Duration::from_secs(10);
pub use params::{
    ApfParams, ControllerParams, Goal, MissionLimits, MotorParams, Obstacle, Perception, PiGains,
    RobotParams, StartPose, Waypoint,
};
pub use world::{Circle, Point2, Polygon, SensorSettings, Wall, World};

use kinematics::Pose2;
use serde::Deserialize;
use std::path::Path;
use world::Shape;

/// A validated mission.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A short name used in logs and pictures.
    #[serde(default = "default_name")]
    pub name: String,
    /// Whether the planner is told the obstacles or must sense them (default: told).
    #[serde(default)]
    pub perception: Perception,
    pub start: StartPose,
    pub goal: Goal,
    /// Points visited in order before `goal` (at most [`MAX_WAYPOINTS`]).
    #[serde(default)]
    pub waypoints: Vec<Waypoint>,
    /// The paper's obstacles: points (`radius_m = 0`) or circles.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    #[serde(default)]
    pub walls: Vec<Wall>,
    #[serde(default)]
    pub circles: Vec<Circle>,
    #[serde(default)]
    pub polygons: Vec<Polygon>,
    #[serde(default)]
    pub apf: ApfParams,
    #[serde(default)]
    pub controller: ControllerParams,
    #[serde(default)]
    pub robot: RobotParams,
    #[serde(default)]
    pub limits: MissionLimits,
    /// The simulated scanner.
    #[serde(default)]
    pub sensor: SensorSettings,
}

fn default_name() -> String {
    "unnamed".to_string()
}

/// The paper's scenario (Section 6, Table 1), also shipped as `scenarios/paper.toml`.
pub const PAPER_TOML: &str = include_str!("../../../scenarios/paper.toml");

impl Scenario {
    /// Reads and validates a scenario file. Warnings (valid but suspicious settings) are
    /// returned beside the scenario so the caller decides how to show them.
    pub fn load(path: &Path) -> Result<(Scenario, Vec<String>), ScenarioError> {
        let io = |message: String| ScenarioError::Io {
            path: path.display().to_string(),
            message,
        };
        let file = std::fs::File::open(path).map_err(|e| io(e.to_string()))?;
        let size = file.metadata().map_err(|e| io(e.to_string()))?.len();
        if size > MAX_SCENARIO_BYTES {
            return Err(io(format!(
                "it has {size} bytes: a scenario has at most {MAX_SCENARIO_BYTES}"
            )));
        }
        // Read at most one byte past the limit: a file that grows meanwhile (or a device that
        // reports no size) is refused the same way.
        let mut text = String::new();
        std::io::Read::read_to_string(
            &mut std::io::Read::take(file, MAX_SCENARIO_BYTES + 1),
            &mut text,
        )
        .map_err(|e| io(e.to_string()))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Validates a scenario built or changed in code, as [`Self::parse`] validates a file's.
    pub fn validate(&self, origin: &str) -> Result<Vec<String>, ScenarioError> {
        validate::validate(self).map_err(|(key, reason)| ScenarioError::Invalid {
            origin: origin.to_string(),
            key,
            reason,
        })
    }

    /// Parses and validates scenario text; `origin` names the source in errors.
    pub fn parse(text: &str, origin: &str) -> Result<(Scenario, Vec<String>), ScenarioError> {
        if text.len() as u64 > MAX_SCENARIO_BYTES {
            return Err(ScenarioError::Syntax {
                origin: origin.to_string(),
                message: format!(
                    "it has {} bytes: a scenario has at most {MAX_SCENARIO_BYTES}",
                    text.len()
                ),
            });
        }
        if text.trim().is_empty() {
            return Err(ScenarioError::Empty {
                origin: origin.to_string(),
            });
        }
        let scenario: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Syntax {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        let warnings = scenario.validate(origin)?;
        Ok((scenario, warnings))
    }

    /// The paper's scenario.
    pub fn paper() -> Scenario {
        // The shipped file is checked by this crate's tests, so parsing it cannot fail.
        match Self::parse(PAPER_TOML, "scenarios/paper.toml") {
            Ok((s, _)) => s,
            Err(e) => panic!("the built-in paper scenario is invalid: {e}"),
        }
    }

    /// The goals in the order they are visited: each waypoint (with the goal's precision
    /// radius unless it has its own), then the goal.
    pub fn goals(&self) -> Vec<Goal> {
        self.waypoints
            .iter()
            .map(|w| Goal {
                x_m: w.x_m,
                y_m: w.y_m,
                precision_radius_m: w.precision_radius_m.unwrap_or(self.goal.precision_radius_m),
            })
            .chain(std::iter::once(self.goal))
            .collect()
    }

    pub fn start_pose(&self) -> Pose2 {
        Pose2::new(self.start.x_m, self.start.y_m, self.start.theta_rad)
    }

    /// Every obstacle of the file as shapes: walls, then circles (the `obstacles`, points as
    /// circles of radius 0, followed by the `circles`), then polygons.
    pub fn world(&self) -> World {
        World {
            walls: self.walls.clone(),
            circles: self
                .obstacles
                .iter()
                .map(|o| Circle::new(Point2::new(o.x_m, o.y_m), o.radius_m))
                .chain(self.circles.iter().copied())
                .collect(),
            polygons: self.polygons.clone(),
        }
    }

    /// True when the file has shapes beyond the paper's `obstacles`.
    pub fn has_shapes(&self) -> bool {
        !(self.walls.is_empty() && self.circles.is_empty() && self.polygons.is_empty())
    }

    /// Distance from a point to the closest obstacle surface (the centre distance minus the
    /// obstacle's radius; for walls and polygons, to their nearest face), negative inside one,
    /// or infinity without obstacles.
    pub fn clearance_m(&self, x_m: f64, y_m: f64) -> f64 {
        let p = Point2::new(x_m, y_m);
        let obstacles = self
            .obstacles
            .iter()
            .map(|o| (x_m - o.x_m).hypot(y_m - o.y_m) - o.radius_m);
        let circles = self.circles.iter().map(|c| c.signed_distance_m(p));
        let walls = self.walls.iter().map(|w| w.signed_distance_m(p));
        let polygons = self.polygons.iter().map(|g| g.signed_distance_m(p));
        obstacles
            .chain(circles)
            .chain(walls)
            .chain(polygons)
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests;
