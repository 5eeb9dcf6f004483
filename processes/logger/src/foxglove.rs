//! Channels in Foxglove's well-known schemas (JSON encoding), so Foxglove Studio's 3D panel
//! shows the robot: `foxglove.PoseInFrame` poses (odometry, and the simulated true pose) and a
//! `foxglove.SceneUpdate` with the scenario's obstacles and goal. Field names follow
//! foxglove/schemas.

use serde_json::{json, Value};
use shared_types::PoseSample;

/// The odometry estimate (one message per `PoseEstimate` sample).
pub const ODOMETRY_POSE_TOPIC: &str = "/odometry/pose";
/// The simulated robot's true pose (one message per telemetry sample with STATUS_SIMULATED).
pub const TRUE_POSE_TOPIC: &str = "/true/pose";
/// The scenario as 3D primitives (one message at start).
pub const SCENE_TOPIC: &str = "/scene";
pub const POSE_IN_FRAME_SCHEMA_NAME: &str = "foxglove.PoseInFrame";
pub const SCENE_UPDATE_SCHEMA_NAME: &str = "foxglove.SceneUpdate";
/// The frame of every pose and entity.
pub const FRAME_ID: &str = "world";

/// Height of the obstacle cylinders, m.
const OBSTACLE_HEIGHT_M: f64 = 0.2;
/// Smallest drawn obstacle radius (point obstacles stay visible), m.
const MIN_DRAWN_RADIUS_M: f64 = 0.03;
/// Thickness of the flat discs (influence radius, precision circle), m.
const DISC_HEIGHT_M: f64 = 0.01;
/// Diameter of the goal sphere, m.
const GOAL_SPHERE_M: f64 = 0.1;

fn numbers(names: &[&str]) -> Value {
    let props: serde_json::Map<String, Value> = names
        .iter()
        .map(|n| (n.to_string(), json!({ "type": "number" })))
        .collect();
    json!({ "type": "object", "properties": props, "required": names })
}

fn time_schema() -> Value {
    json!({
        "type": "object",
        "title": "time",
        "properties": {
            "sec": { "type": "integer", "minimum": 0 },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 },
        },
        "required": ["sec", "nsec"],
    })
}

fn pose_schema() -> Value {
    json!({
        "type": "object",
        "title": "foxglove.Pose",
        "properties": {
            "position": numbers(&["x", "y", "z"]),
            "orientation": numbers(&["x", "y", "z", "w"]),
        },
        "required": ["position", "orientation"],
    })
}

/// JSON Schema of `foxglove.PoseInFrame`.
pub fn pose_in_frame_schema() -> Value {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": POSE_IN_FRAME_SCHEMA_NAME,
        "description": "A timestamped pose for an object or reference frame in 3D space",
        "type": "object",
        "properties": {
            "timestamp": time_schema(),
            "frame_id": { "type": "string" },
            "pose": pose_schema(),
        },
        "required": ["timestamp", "frame_id", "pose"],
    })
}

/// JSON Schema of `foxglove.SceneUpdate` (the primitives this logger writes in full, the others
/// as objects).
pub fn scene_update_schema() -> Value {
    let color = numbers(&["r", "g", "b", "a"]);
    let size = numbers(&["x", "y", "z"]);
    let array_of = |items: Value| json!({ "type": "array", "items": items });
    let cylinder = json!({
        "type": "object",
        "title": "foxglove.CylinderPrimitive",
        "properties": {
            "pose": pose_schema(),
            "size": size,
            "bottom_scale": { "type": "number" },
            "top_scale": { "type": "number" },
            "color": color,
        },
        "required": ["pose", "size", "bottom_scale", "top_scale", "color"],
    });
    let sphere = json!({
        "type": "object",
        "title": "foxglove.SpherePrimitive",
        "properties": { "pose": pose_schema(), "size": size, "color": color },
        "required": ["pose", "size", "color"],
    });
    let any = json!({ "type": "object" });
    let entity = json!({
        "type": "object",
        "title": "foxglove.SceneEntity",
        "properties": {
            "timestamp": time_schema(),
            "frame_id": { "type": "string" },
            "id": { "type": "string" },
            "lifetime": time_schema(),
            "frame_locked": { "type": "boolean" },
            "metadata": array_of(json!({
                "type": "object",
                "properties": { "key": { "type": "string" }, "value": { "type": "string" } },
                "required": ["key", "value"],
            })),
            "arrows": array_of(any.clone()),
            "cubes": array_of(any.clone()),
            "spheres": array_of(sphere),
            "cylinders": array_of(cylinder),
            "lines": array_of(any.clone()),
            "triangles": array_of(any.clone()),
            "texts": array_of(any.clone()),
            "models": array_of(any.clone()),
        },
        "required": [
            "timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata", "arrows",
            "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models",
        ],
    });
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": SCENE_UPDATE_SCHEMA_NAME,
        "description": "An update to the entities displayed in a 3D scene",
        "type": "object",
        "properties": {
            "deletions": array_of(any),
            "entities": array_of(entity),
        },
        "required": ["deletions", "entities"],
    })
}

/// A `time` of a CLOCK_MONOTONIC nanosecond count.
pub fn time(ns: u64) -> Value {
    let sec = (ns / 1_000_000_000).min(u32::MAX as u64);
    json!({ "sec": sec, "nsec": ns % 1_000_000_000 })
}

/// A pose in the plane: z = 0, heading `theta_rad` about z.
fn planar_pose(x: f64, y: f64, z: f64, theta_rad: f64) -> Value {
    let half = theta_rad / 2.0;
    json!({
        "position": { "x": x, "y": y, "z": z },
        "orientation": { "x": 0.0, "y": 0.0, "z": half.sin(), "w": half.cos() },
    })
}

/// The `foxglove.PoseInFrame` message of a pose logged at `log_ns`.
pub fn pose_in_frame(log_ns: u64, pose: &PoseSample) -> Value {
    json!({
        "timestamp": time(log_ns),
        "frame_id": FRAME_ID,
        "pose": planar_pose(pose.x_m, pose.y_m, 0.0, pose.theta_rad),
    })
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({ "r": r, "g": g, "b": b, "a": a })
}

fn cylinder(x: f64, y: f64, diameter: f64, height: f64, color: Value) -> Value {
    json!({
        "pose": planar_pose(x, y, height / 2.0, 0.0),
        "size": { "x": diameter, "y": diameter, "z": height },
        "bottom_scale": 1.0,
        "top_scale": 1.0,
        "color": color,
    })
}

/// The `foxglove.SceneUpdate` message of a scenario: per obstacle a cylinder for its body and
/// a translucent disc of diameter 2·(radius + rho0) for its influence radius; the goal as a sphere with
/// its precision circle as a flat disc.
pub fn scene_update(now_ns: u64, s: &scenario::Scenario) -> Value {
    let rho0 = s.apf.rho0_m;
    let mut cylinders = Vec::new();
    for o in &s.obstacles {
        let d = 2.0 * o.radius_m.max(MIN_DRAWN_RADIUS_M);
        cylinders.push(cylinder(
            o.x_m,
            o.y_m,
            d,
            OBSTACLE_HEIGHT_M,
            color(0.8, 0.2, 0.2, 1.0),
        ));
        cylinders.push(cylinder(
            o.x_m,
            o.y_m,
            // rho0 is measured from the obstacle's surface (Eq. 4 with a body radius).
            2.0 * (o.radius_m + rho0),
            DISC_HEIGHT_M,
            color(1.0, 0.6, 0.0, 0.15),
        ));
    }
    let g = &s.goal;
    cylinders.push(cylinder(
        g.x_m,
        g.y_m,
        2.0 * g.precision_radius_m,
        DISC_HEIGHT_M,
        color(0.1, 0.8, 0.1, 0.3),
    ));
    let goal_sphere = json!({
        "pose": planar_pose(g.x_m, g.y_m, GOAL_SPHERE_M / 2.0, 0.0),
        "size": { "x": GOAL_SPHERE_M, "y": GOAL_SPHERE_M, "z": GOAL_SPHERE_M },
        "color": color(0.1, 0.8, 0.1, 1.0),
    });
    json!({
        "deletions": [],
        "entities": [{
            "timestamp": time(now_ns),
            "frame_id": FRAME_ID,
            "id": "world",
            "lifetime": { "sec": 0, "nsec": 0 },
            "frame_locked": false,
            "metadata": [],
            "arrows": [],
            "cubes": [],
            "spheres": [goal_sphere],
            "cylinders": cylinders,
            "lines": [],
            "triangles": [],
            "texts": [],
            "models": [],
        }],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_quaternion_is_unit_and_about_z() {
        let v = pose_in_frame(
            3_500_000_000,
            &PoseSample {
                x_m: 1.0,
                y_m: 2.0,
                theta_rad: 1.2,
            },
        );
        assert_eq!(v["timestamp"], json!({ "sec": 3, "nsec": 500_000_000 }));
        let q = &v["pose"]["orientation"];
        let f = |k: &str| q[k].as_f64().expect("number");
        let norm = (f("x").powi(2) + f("y").powi(2) + f("z").powi(2) + f("w").powi(2)).sqrt();
        assert!((norm - 1.0).abs() < 1e-12);
        assert!((2.0 * f("z").atan2(f("w")) - 1.2).abs() < 1e-12);
    }

    #[test]
    fn scene_has_two_cylinders_per_obstacle_and_the_goal() {
        let s = scenario::Scenario::paper();
        let v = scene_update(1, &s);
        let e = &v["entities"][0];
        assert_eq!(
            e["cylinders"].as_array().map(Vec::len),
            Some(2 * s.obstacles.len() + 1)
        );
        assert_eq!(e["spheres"].as_array().map(Vec::len), Some(1));
        assert_eq!(e["cylinders"][1]["color"]["a"], 0.15);
        assert_eq!(e["cylinders"][1]["size"]["x"], 2.0 * s.apf.rho0_m);
    }
}
