//! Scenario sections. Defaults are the paper's values (Table 1 and Section 5.1).

use kinematics::RobotGeometry;
use serde::Deserialize;

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartPose {
    pub x_m: f64,
    pub y_m: f64,
    #[serde(default)]
    pub theta_rad: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Goal {
    pub x_m: f64,
    pub y_m: f64,
    /// Radius of the precision circle (paper, Fig. 8): inside it the robot is told to stop.
    #[serde(default = "default_precision_radius_m")]
    pub precision_radius_m: f64,
}

fn default_precision_radius_m() -> f64 {
    0.1
}

/// A point to pass on the way to the goal (`[[waypoints]]`), visited in the file's order
/// before `[goal]`. Without its own precision radius it takes the goal's.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    pub x_m: f64,
    pub y_m: f64,
    pub precision_radius_m: Option<f64>,
}

/// A known obstacle. The paper's obstacles are points (`radius_m = 0`); with a body radius the
/// repulsive field is measured from the obstacle's surface.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    pub x_m: f64,
    pub y_m: f64,
    #[serde(default)]
    pub radius_m: f64,
}

/// What the planner knows of the obstacles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Perception {
    /// The planner is told every obstacle of the file (the paper's setting). Points and
    /// circles (`obstacles`, `circles`) are given as they are; a wall or a polygon is given,
    /// each cycle, as the point of it nearest to the robot, a point obstacle there (so its
    /// repulsion is measured from the shape's nearest surface).
    #[default]
    Known,
    /// The planner is told no obstacle: it must find them with the robot's scanner
    /// (`[sensor]`). The world of the file is then only what the simulated robot collides with
    /// and what the scanner sees.
    Sensed,
}

/// Artificial potential field parameters (Table 1).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ApfParams {
    /// Attraction factor xi (Eq. 3).
    pub xi: f64,
    /// Repulsion factor eta (Eq. 4).
    pub eta: f64,
    /// Potential decay rate gamma > 1 (Eq. 4).
    pub gamma: f64,
    /// Radius of influence rho_0 of each obstacle (Eq. 4).
    pub rho0_m: f64,
    /// Force magnitude limit F_max (Eq. 13).
    pub force_max: f64,
}

impl Default for ApfParams {
    fn default() -> Self {
        Self {
            xi: 2.0,
            eta: 5.0,
            gamma: 3.0,
            rho0_m: 1.0,
            force_max: 2.5,
        }
    }
}

/// Trajectory controller parameters (Eq. 12, Table 1).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerParams {
    pub k_right: f64,
    pub k_left: f64,
    /// The motors' maximum wheel speed; setpoints are clamped to it (Section 5.1: 10 rad/s).
    pub wheel_speed_max_rad_s: f64,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            k_right: 6.0,
            k_left: 6.0,
            wheel_speed_max_rad_s: 10.0,
        }
    }
}

/// One wheel's PI speed controller gains (Table 1); output in PWM counts.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PiGains {
    pub kp: f64,
    pub ki: f64,
}

/// DC motor + gearbox + encoder model of one wheel, used by the simulated robot.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorParams {
    /// Wheel speed at full PWM with the dead zone overcome.
    pub speed_at_full_pwm_rad_s: f64,
    /// First-order time constant of the wheel speed response.
    pub time_constant_s: f64,
    /// PWM below which the motor does not turn (the paper's "considerable dead zone").
    pub dead_zone_pwm: f64,
    /// PWM saturation (8-bit Arduino PWM: 255).
    pub pwm_max: f64,
    /// Encoder counts per motor-shaft revolution.
    pub encoder_counts_per_rev: u32,
    /// Motor revolutions per wheel revolution (the paper's encoders turn 48x faster).
    pub gear_ratio: f64,
}

impl MotorParams {
    /// Encoder counts per wheel revolution (after the gearbox): 12 x 48 = 576 here, the unit of
    /// the telemetry's cumulative counts.
    pub fn counts_per_wheel_rev(&self) -> u32 {
        (f64::from(self.encoder_counts_per_rev) * self.gear_ratio).round() as u32
    }
}

impl Default for MotorParams {
    fn default() -> Self {
        Self {
            speed_at_full_pwm_rad_s: 12.0,
            time_constant_s: 0.06,
            dead_zone_pwm: 40.0,
            pwm_max: 255.0,
            encoder_counts_per_rev: 12,
            gear_ratio: 48.0,
        }
    }
}

/// The robot behind the serial port: geometry, wheel-speed PI loops, motors.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotParams {
    /// The radius of a circle around the wheel axle's midpoint that holds the whole robot: the
    /// robot collides when its true position comes closer than this to an obstacle. The paper
    /// gives no body size; the default, 0.10 m, is half the wheel separation (0.0735 m) plus a
    /// wheel's half width and a little chassis, a 20 cm round robot.
    pub body_radius_m: f64,
    pub wheel_radius_m: f64,
    pub wheel_separation_m: f64,
    /// PI periods per cycle (Section 5.1: 13 of 33 ms in a 480 ms cycle).
    pub pi_periods_per_cycle: u32,
    /// PI period as a fraction of the cycle; the paper's is 33/480.
    pub pi_period_fraction: f64,
    pub pi_right: PiGains,
    pub pi_left: PiGains,
    pub motor: MotorParams,
}

impl Default for RobotParams {
    fn default() -> Self {
        Self {
            body_radius_m: 0.10,
            wheel_radius_m: RobotGeometry::PAPER.wheel_radius_m,
            wheel_separation_m: RobotGeometry::PAPER.wheel_separation_m,
            pi_periods_per_cycle: 13,
            pi_period_fraction: 33.0 / 480.0,
            pi_right: PiGains {
                kp: 25.64,
                ki: 756.00,
            },
            pi_left: PiGains {
                kp: 30.32,
                ki: 667.93,
            },
            motor: MotorParams::default(),
        }
    }
}

impl RobotParams {
    pub fn geometry(&self) -> RobotGeometry {
        RobotGeometry {
            wheel_radius_m: self.wheel_radius_m,
            wheel_separation_m: self.wheel_separation_m,
        }
    }

    /// The PI period for a given control cycle (33 ms at the paper's 480 ms).
    pub fn pi_period_s(&self, cycle_s: f64) -> f64 {
        cycle_s * self.pi_period_fraction
    }

    /// The part of the cycle not covered by PI periods: T_lag1 + T_lag2 of Section 5.1
    /// (51 ms at the paper's 480 ms).
    pub fn lag_s(&self, cycle_s: f64) -> f64 {
        (cycle_s - self.pi_periods_per_cycle as f64 * self.pi_period_s(cycle_s)).max(0.0)
    }
}

/// When a run ends without reaching the goal.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MissionLimits {
    /// A stall: the distance to the goal has not shrunk by `stall_progress_m` within this time.
    pub stall_window_s: f64,
    pub stall_progress_m: f64,
    /// Robot-time limit of a run.
    pub timeout_s: f64,
}

impl Default for MissionLimits {
    fn default() -> Self {
        Self {
            stall_window_s: 15.0,
            stall_progress_m: 0.05,
            timeout_s: 180.0,
        }
    }
}
