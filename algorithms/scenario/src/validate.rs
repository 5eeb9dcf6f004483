//! Semantic checks that serde cannot express. Each failure names the key and why.

use crate::Scenario;
use world::{Point2, Shape, WORLD_LIMIT_M};

type Failure = (String, String);

/// A number as a reader writes it: 1e308 rather than its 309 digits.
fn shown(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e7).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

fn finite(key: &str, v: f64) -> Result<f64, Failure> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err((
            key.to_string(),
            format!("is {v}: it must be a finite number"),
        ))
    }
}

/// Greater than 0 and at most `max`: the bounds keep every product the planner and the
/// plant form finite, and the error names them.
fn positive(key: &str, v: f64, max: f64) -> Result<f64, Failure> {
    finite(key, v)?;
    if v > 0.0 && v <= max {
        Ok(v)
    } else {
        Err((
            key.to_string(),
            format!(
                "is {}: it must be greater than 0 and at most {}",
                shown(v),
                shown(max)
            ),
        ))
    }
}

/// 0 or more and at most `max`.
fn non_negative(key: &str, v: f64, max: f64) -> Result<f64, Failure> {
    finite(key, v)?;
    if (0.0..=max).contains(&v) {
        Ok(v)
    } else {
        Err((
            key.to_string(),
            format!(
                "is {}: it must be 0 or more and at most {}",
                shown(v),
                shown(max)
            ),
        ))
    }
}

/// A coordinate: within the world's bound.
fn coordinate(key: &str, v: f64) -> Result<f64, Failure> {
    finite(key, v)?;
    if v.abs() <= WORLD_LIMIT_M {
        Ok(v)
    } else {
        Err((
            key.to_string(),
            format!(
                "is {}: it must lie within ±{WORLD_LIMIT_M} m (the world's bound)",
                shown(v)
            ),
        ))
    }
}

/// The largest gain (xi, eta, F_max, the controller's K, the PI gains): far above any tuning
/// that drives a robot, and small enough that a gain times a bounded length stays finite.
pub const GAIN_MAX: f64 = 1.0e6;
/// The largest decay rate gamma of Eq. 4: (1/rho)^(gamma+1) stays finite for rho >= 1 mm.
const GAMMA_MAX: f64 = 10.0;
/// The smallest and largest body, wheel and axle dimension, m.
const BODY_MIN_M: f64 = 1.0e-3;
const BODY_MAX_M: f64 = 10.0;
/// The fastest wheel, rad/s (about 100 000 rpm).
pub const WHEEL_SPEED_MAX_RAD_S: f64 = 1.0e4;

/// The most point obstacles, walls, circles and polygons a world holds. Every cycle the planner
/// looks at each known shape and the simulated robot checks its body against all of them on
/// each 1 ms step, so the cost of a cycle grows with them: at these limits it stays within
/// milliseconds.
pub const MAX_POINTS: usize = 1000;
pub const MAX_WALLS: usize = 1000;
pub const MAX_CIRCLES: usize = 1000;
pub const MAX_POLYGONS: usize = 256;
/// The most corners of one polygon, and of all polygons together.
pub const MAX_POLYGON_POINTS: usize = 256;
pub const MAX_POLYGON_POINTS_TOTAL: usize = 4096;
/// The most waypoints before the goal: the planner's goal queue holds them all at once.
pub const MAX_WAYPOINTS: usize = 62;

/// A world past the size limits, named by its key.
fn world_size(s: &Scenario) -> Result<(), Failure> {
    let counts = [
        ("obstacles", s.obstacles.len(), MAX_POINTS),
        ("walls", s.walls.len(), MAX_WALLS),
        ("circles", s.circles.len(), MAX_CIRCLES),
        ("polygons", s.polygons.len(), MAX_POLYGONS),
        ("waypoints", s.waypoints.len(), MAX_WAYPOINTS),
    ];
    for (key, n, max) in counts {
        if n > max {
            return Err((key.into(), format!("has {n} entries: at most {max}")));
        }
    }
    let mut total = 0;
    for (i, g) in s.polygons.iter().enumerate() {
        let n = g.points.len();
        if n > MAX_POLYGON_POINTS {
            return Err((
                format!("polygons[{i}].points"),
                format!("has {n} corners: at most {MAX_POLYGON_POINTS}"),
            ));
        }
        total += n;
    }
    if total > MAX_POLYGON_POINTS_TOTAL {
        return Err((
            "polygons".into(),
            format!("have {total} corners in all: at most {MAX_POLYGON_POINTS_TOTAL}"),
        ));
    }
    Ok(())
}
/// The longest time constant, stall window or timeout, s (about eleven days).
const DURATION_MAX_S: f64 = 1.0e6;

/// A dimension of the robot's body, its wheels or its axle.
fn body_length(key: &str, v: f64) -> Result<f64, Failure> {
    finite(key, v)?;
    if (BODY_MIN_M..=BODY_MAX_M).contains(&v) {
        Ok(v)
    } else {
        Err((
            key.to_string(),
            format!(
                "is {} m: it must be between {BODY_MIN_M} m and {BODY_MAX_M} m",
                shown(v)
            ),
        ))
    }
}

/// Returns warnings for valid but suspicious settings, or the first failure.
pub fn validate(s: &Scenario) -> Result<Vec<String>, Failure> {
    let mut warnings = Vec::new();
    world_size(s)?;
    coordinate("start.x_m", s.start.x_m)?;
    coordinate("start.y_m", s.start.y_m)?;
    finite("start.theta_rad", s.start.theta_rad)?;
    coordinate("goal.x_m", s.goal.x_m)?;
    coordinate("goal.y_m", s.goal.y_m)?;
    positive(
        "goal.precision_radius_m",
        s.goal.precision_radius_m,
        WORLD_LIMIT_M,
    )?;
    for (i, w) in s.waypoints.iter().enumerate() {
        coordinate(&format!("waypoints[{i}].x_m"), w.x_m)?;
        coordinate(&format!("waypoints[{i}].y_m"), w.y_m)?;
        if let Some(r) = w.precision_radius_m {
            positive(
                &format!("waypoints[{i}].precision_radius_m"),
                r,
                WORLD_LIMIT_M,
            )?;
        }
    }

    let a = &s.apf;
    positive("apf.xi", a.xi, GAIN_MAX)?;
    positive("apf.eta", a.eta, GAIN_MAX)?;
    positive("apf.rho0_m", a.rho0_m, WORLD_LIMIT_M)?;
    positive("apf.force_max", a.force_max, GAIN_MAX)?;
    finite("apf.gamma", a.gamma)?;
    if a.gamma <= 1.0 || a.gamma > GAMMA_MAX {
        return Err((
            "apf.gamma".into(),
            format!(
                "is {}: the decay rate must be greater than 1 (Eq. 4) and at most {GAMMA_MAX}",
                a.gamma
            ),
        ));
    }

    let c = &s.controller;
    positive("controller.k_right", c.k_right, GAIN_MAX)?;
    positive("controller.k_left", c.k_left, GAIN_MAX)?;
    positive(
        "controller.wheel_speed_max_rad_s",
        c.wheel_speed_max_rad_s,
        WHEEL_SPEED_MAX_RAD_S,
    )?;

    let r = &s.robot;
    body_length("robot.body_radius_m", r.body_radius_m)?;
    body_length("robot.wheel_radius_m", r.wheel_radius_m)?;
    body_length("robot.wheel_separation_m", r.wheel_separation_m)?;
    if r.pi_periods_per_cycle == 0 || r.pi_periods_per_cycle > 16 {
        return Err((
            "robot.pi_periods_per_cycle".into(),
            format!("is {}: it must be between 1 and 16", r.pi_periods_per_cycle),
        ));
    }
    positive("robot.pi_period_fraction", r.pi_period_fraction, 1.0)?;
    if r.pi_periods_per_cycle as f64 * r.pi_period_fraction > 1.0 {
        return Err((
            "robot.pi_period_fraction".into(),
            format!(
                "is {}: {} PI periods would not fit in one cycle",
                r.pi_period_fraction, r.pi_periods_per_cycle
            ),
        ));
    }
    for (name, g) in [("robot.pi_right", r.pi_right), ("robot.pi_left", r.pi_left)] {
        non_negative(&format!("{name}.kp"), g.kp, GAIN_MAX)?;
        non_negative(&format!("{name}.ki"), g.ki, GAIN_MAX)?;
    }
    let m = &r.motor;
    positive(
        "robot.motor.speed_at_full_pwm_rad_s",
        m.speed_at_full_pwm_rad_s,
        WHEEL_SPEED_MAX_RAD_S,
    )?;
    positive(
        "robot.motor.time_constant_s",
        m.time_constant_s,
        DURATION_MAX_S,
    )?;
    positive("robot.motor.pwm_max", m.pwm_max, GAIN_MAX)?;
    non_negative("robot.motor.dead_zone_pwm", m.dead_zone_pwm, GAIN_MAX)?;
    if m.dead_zone_pwm >= m.pwm_max {
        return Err((
            "robot.motor.dead_zone_pwm".into(),
            format!(
                "is {}: it must be below robot.motor.pwm_max ({})",
                m.dead_zone_pwm, m.pwm_max
            ),
        ));
    }
    if m.encoder_counts_per_rev == 0 {
        return Err((
            "robot.motor.encoder_counts_per_rev".into(),
            "is 0: it must be at least 1".into(),
        ));
    }
    positive("robot.motor.gear_ratio", m.gear_ratio, GAIN_MAX)?;

    let l = &s.limits;
    positive("limits.stall_window_s", l.stall_window_s, DURATION_MAX_S)?;
    non_negative("limits.stall_progress_m", l.stall_progress_m, WORLD_LIMIT_M)?;
    positive("limits.timeout_s", l.timeout_s, DURATION_MAX_S)?;

    for (i, o) in s.obstacles.iter().enumerate() {
        coordinate(&format!("obstacles[{i}].x_m"), o.x_m)?;
        coordinate(&format!("obstacles[{i}].y_m"), o.y_m)?;
        non_negative(
            &format!("obstacles[{i}].radius_m"),
            o.radius_m,
            WORLD_LIMIT_M,
        )?;
        let what = format!("at ({}, {}) with radius {} m", o.x_m, o.y_m, o.radius_m);
        let d_start = (s.start.x_m - o.x_m).hypot(s.start.y_m - o.y_m) - o.radius_m;
        let d_goal = (s.goal.x_m - o.x_m).hypot(s.goal.y_m - o.y_m) - o.radius_m;
        let key = format!("obstacles[{i}]");
        keep_clear(s, &key, &what, d_start, d_goal)?;
        keep_waypoints_clear(s, &key, &what, |x, y| {
            (x - o.x_m).hypot(y - o.y_m) - o.radius_m
        })?;
        if d_goal <= a.rho0_m {
            warnings.push(format!(
                "obstacles[{i}] at ({}, {}) is {:.2} m from the goal, within its influence radius \
                 rho0_m = {} m: the repulsive field may keep the robot from reaching the goal",
                o.x_m, o.y_m, d_goal, a.rho0_m
            ));
        }
    }
    let start = Point2::new(s.start.x_m, s.start.y_m);
    let goal = Point2::new(s.goal.x_m, s.goal.y_m);
    let shaped = |key: String, shape: &dyn Shape, check: Result<(), world::ShapeFailure>| {
        check.map_err(|(field, reason)| (format!("{key}.{field}"), reason))?;
        keep_clear(
            s,
            &key,
            "",
            shape.signed_distance_m(start),
            shape.signed_distance_m(goal),
        )?;
        keep_waypoints_clear(s, &key, "", |x, y| {
            shape.signed_distance_m(Point2::new(x, y))
        })
    };
    for (i, w) in s.walls.iter().enumerate() {
        shaped(format!("walls[{i}]"), w, w.check())?;
    }
    for (i, c) in s.circles.iter().enumerate() {
        shaped(format!("circles[{i}]"), c, c.check())?;
    }
    for (i, g) in s.polygons.iter().enumerate() {
        shaped(format!("polygons[{i}]"), g, g.check())?;
    }
    s.sensor
        .check()
        .map_err(|(field, reason)| (format!("sensor.{field}"), reason))?;
    Ok(warnings)
}

/// Refuses an obstacle that covers a waypoint or comes closer to it than the robot's body
/// radius, as [`keep_clear`] does for the start and the goal; `distance_m` is the signed
/// distance from the obstacle's surface to a point.
fn keep_waypoints_clear(
    s: &Scenario,
    key: &str,
    what: &str,
    distance_m: impl Fn(f64, f64) -> f64,
) -> Result<(), Failure> {
    let body = s.robot.body_radius_m;
    let sep = if what.is_empty() { "" } else { " " };
    for (i, w) in s.waypoints.iter().enumerate() {
        let d = distance_m(w.x_m, w.y_m);
        let place = format!("waypoints[{i}] ({}, {})", w.x_m, w.y_m);
        if d <= 0.0 {
            return Err((key.to_string(), format!("{what}{sep}covers {place}")));
        }
        if d < body {
            return Err((
                key.to_string(),
                format!(
                    "{what}{sep}is {d:.3} m from {place}, closer than the robot's body radius \
                     robot.body_radius_m = {body} m: the robot would touch it there"
                ),
            ));
        }
    }
    Ok(())
}

/// Refuses an obstacle that covers the start or the goal, or comes closer to either than the
/// robot's body radius (the robot would collide standing there). `d_*` are signed distances
/// from the obstacle's surface.
fn keep_clear(
    s: &Scenario,
    key: &str,
    what: &str,
    d_start: f64,
    d_goal: f64,
) -> Result<(), Failure> {
    let body = s.robot.body_radius_m;
    let sep = if what.is_empty() { "" } else { " " };
    for (place, x, y, d) in [
        ("start", s.start.x_m, s.start.y_m, d_start),
        ("goal", s.goal.x_m, s.goal.y_m, d_goal),
    ] {
        if d <= 0.0 {
            return Err((
                key.to_string(),
                format!("{what}{sep}covers the {place} ({x}, {y})"),
            ));
        }
        if d < body {
            return Err((
                key.to_string(),
                format!(
                    "{what}{sep}is {d:.3} m from the {place} ({x}, {y}), closer than the robot's \
                     body radius robot.body_radius_m = {body} m: the robot would touch it there"
                ),
            ));
        }
    }
    Ok(())
}
