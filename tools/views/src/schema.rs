//! Hand-written JSON Schemas (draft 2020-12) of the samples as the logger and the Foxglove
//! bridge write them: the serde_json form of each `shared_types` sample. A test checks that
//! every schema names exactly the fields serde writes, so a field added to a sample fails the
//! build's tests until the schema follows.

use serde_json::{json, Value};
use shared_types::{services, MAX_PI_PERIODS, STAMP_COUNT};

fn number(description: &str) -> Value {
    json!({ "type": "number", "description": description })
}

fn integer(description: &str) -> Value {
    json!({ "type": "integer", "minimum": 0, "description": description })
}

fn signed_integer(description: &str) -> Value {
    json!({ "type": "integer", "description": description })
}

fn wheel_pair(description: &str) -> Value {
    json!({
        "type": "object",
        "description": description,
        "properties": {
            "right_rad_s": number("right wheel angular speed, rad/s"),
            "left_rad_s": number("left wheel angular speed, rad/s"),
        },
        "required": ["right_rad_s", "left_rad_s"],
    })
}

fn pose(description: &str) -> Value {
    json!({
        "type": "object",
        "description": description,
        "properties": {
            "x_m": number("x, m"),
            "y_m": number("y, m"),
            "theta_rad": number("heading, rad"),
        },
        "required": ["x_m", "y_m", "theta_rad"],
    })
}

fn header() -> Value {
    let names: Vec<&str> = shared_types::Stamp::ALL.iter().map(|s| s.name()).collect();
    json!({
        "type": "object",
        "description": "carried first in every sample",
        "properties": {
            "cycle": integer("the control cycle this sample belongs to"),
            "seq": integer("per-publisher sequence number, +1 per sample sent"),
            "stamps": {
                "type": "object",
                "properties": {
                    "ns": {
                        "type": "array",
                        "items": { "type": "integer", "minimum": 0 },
                        "minItems": STAMP_COUNT,
                        "maxItems": STAMP_COUNT,
                        "description": format!(
                            "CLOCK_MONOTONIC ns per pipeline point, 0 = not reached, in the order: {}",
                            names.join(", ")
                        ),
                    }
                },
                "required": ["ns"],
            },
        },
        "required": ["cycle", "seq", "stamps"],
    })
}

fn object(title: &str, description: &str, properties: Value) -> Value {
    let required: Vec<String> = properties
        .as_object()
        .map(|m| m.keys().cloned().collect())
        .unwrap_or_default();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

/// The schema name (the sample's iceoryx2 type name) and JSON Schema of a service's samples.
pub fn for_service(service: &str) -> Option<(&'static str, Value)> {
    Some(match service {
        services::TELEMETRY => (
            "apfnav.Telemetry.v3",
            object(
                "Telemetry",
                "one cycle of the robot, as reported by the link",
                json!({
                    "header": header(),
                    "n_periods": integer("how many entries of `measured` are valid"),
                    "status": integer("STATUS_* bits: 1 watchdog, 2 fault, 4 stopped, 8 simulated"),
                    "pi_period_s": number("PI period, s"),
                    "lag_s": number("the part of the cycle not covered by PI periods, s"),
                    "measured": {
                        "type": "array",
                        "items": wheel_pair("measured wheel speeds of one PI period"),
                        "maxItems": MAX_PI_PERIODS,
                        "description": "the first n_periods entries are valid",
                    },
                    "setpoint_in_force": wheel_pair("setpoints in force during this cycle"),
                    "setpoint_next": wheel_pair("setpoints in force during the next cycle"),
                    "last_setpoint_seq": integer("sequence number of the last setpoint taken"),
                    "true_pose": pose("simulated robot's true pose (meaningful with status bit 8)"),
                    "count_right": signed_integer("right wheel's cumulative encoder count at the end of the cycle's last PI period (wrapping i32)"),
                    "count_left": signed_integer("left wheel's cumulative encoder count at the end of the cycle's last PI period (wrapping i32)"),
                    "mcu_cycle": integer("the microcontroller's own cycle counter (wrapping u32; counts cycles whose telemetry was lost too)"),
                    "counts_per_wheel_rev": integer("encoder counts per wheel revolution; 0 = the link reports no counts"),
                    "true_min_clearance_m": number("simulated robot's smallest distance from its centre to an obstacle surface over the path driven in this cycle, every integration step (meaningful with status bit 8); 1.7976931348623157e308 = nothing measured"),
                }),
            ),
        ),
        services::POSE => (
            "apfnav.PoseEstimate.v2",
            object(
                "PoseEstimate",
                "the odometry estimate after a cycle",
                json!({
                    "header": header(),
                    "pose": pose("odometry pose at the end of the cycle"),
                    "predicted": pose("the pose one cycle ahead under the next setpoints"),
                    "use_predicted": integer("1 when `predicted` is the planner's input"),
                    "link_status": integer("telemetry status bits passed through"),
                    "bridged_cycles": integer("missed cycles (lost telemetry) this estimate bridged from the encoder counts; 0 normally"),
                }),
            ),
        ),
        services::SETPOINT => (
            "apfnav.SetpointSample.v1",
            object(
                "SetpointSample",
                "the planner's output",
                json!({
                    "header": header(),
                    "wheels": wheel_pair("wheel speed setpoints"),
                    "force_x": number("limited APF force, x"),
                    "force_y": number("limited APF force, y"),
                    "input_pose": pose("the pose the planner used as input"),
                    "distance_to_goal_m": number("negative when unknown"),
                    "state": integer("0 driving, 1 goal_reached, 2 stalled, 3 timeout, 4 fault"),
                    "vortex_active": integer("1 when the vortex field shaped the force"),
                }),
            ),
        ),
        services::CYCLE_REPORT => (
            "apfnav.CycleReport.v1",
            object(
                "CycleReport",
                "sent by the link when it took a setpoint; its header has the cycle's stamp trail",
                json!({
                    "header": header(),
                    "setpoint_seq": integer("sequence number of the setpoint taken"),
                    "wire_time_ns": integer("wire time of the cycle's frames (0 when simulated)"),
                }),
            ),
        ),
        services::COMMAND => (
            "apfnav.Command.v1",
            object(
                "Command",
                "from the launcher to every process",
                json!({
                    "header": header(),
                    "kind": integer("1 = stop"),
                }),
            ),
        ),
        services::SCAN => (
            "apfnav.ScanSample.v1",
            object(
                "ScanSample",
                "one scan of the range sensor, in the robot frame (x forward, y left)",
                json!({
                    "header": header(),
                    "pose": pose("the pose the scan was taken from (simulated scanner: the true pose)"),
                    "angle_min_rad": number("angle of beam 0 from the heading, rad"),
                    "angle_increment_rad": number("angle between consecutive beams, rad"),
                    "range_max_m": number("longest range measured, m; a larger range is no return"),
                    "n_beams": integer("beams in this scan (at most 1024)"),
                    "sensor_received_ns": integer("CLOCK_MONOTONIC ns the sensor took the telemetry (0 = not stamped)"),
                    "sensor_published_ns": integer("CLOCK_MONOTONIC ns the sensor published the scan (0 = not stamped)"),
                    "ranges_m": {
                        "type": "array",
                        "items": { "type": "number", "minimum": 0 },
                        "maxItems": shared_types::MAX_SCAN_BEAMS,
                        "description": "range per beam, m; 3.4028235e38 (f32::MAX) = no return",
                    },
                }),
            ),
        ),
        services::GOAL => (
            "apfnav.GoalSample.v1",
            object(
                "GoalSample",
                "a goal asked for at run time (the command line, a bridge)",
                json!({
                    "header": header(),
                    "id": integer("chosen by the source, unique among its requests (never 0)"),
                    "source": integer("0 scenario, 1 command line, 2 Foxglove, 3 Zenoh"),
                    "mode": integer("0 replace (preempt everything), 1 append (queue)"),
                    "x_m": number("the goal in the world frame, x"),
                    "y_m": number("the goal in the world frame, y"),
                    "heading_rad": number("the heading to end at (used only with has_heading = 1; not enforced)"),
                    "has_heading": integer("1 when heading_rad is set"),
                    "_pad": integer("0"),
                    "precision_m": number("reached this close; 0 = the scenario's precision radius"),
                }),
            ),
        ),
        services::GOAL_STATUS => (
            "apfnav.GoalStatusSample.v2",
            object(
                "GoalStatusSample",
                "what became of a goal: one sample per change, the planner's",
                json!({
                    "header": header(),
                    "id": integer("the request's id"),
                    "source": integer("the request's source"),
                    "state": integer("0 queued, 1 active, 2 reached, 3 preempted, 4 refused, 5 unreachable, 6 stalled, 7 timeout, 8 cancelled"),
                    "refusal": integer("0 none, 1 not finite, 2 out of bounds, 3 inside an obstacle, 4 bad precision, 5 not accepted, 6 queue full, 7 run ending, 8 malformed"),
                    "mode": integer("the request's mode: 0 replace, 1 append (the scenario's goals: 1)"),
                    "x_m": number("the goal, x"),
                    "y_m": number("the goal, y"),
                    "estimated_error_m": number("the robot's estimated distance to the goal then; negative = unknown"),
                    "precision_m": number("the precision radius it is driven with, m"),
                }),
            ),
        ),
        services::ROUTE => (
            "apfnav.RouteSample.v1",
            object(
                "RouteSample",
                "the route the planner's route variant follows, published when it changes",
                json!({
                    "header": header(),
                    "reason": integer("why it was planned: 1 start, 2 map_changed, 3 blocked, 4 left_route, 5 new_goal, 6 none (no path)"),
                    "n_points": integer("waypoints in this sample (at most 256)"),
                    "points_left_out": integer("waypoints of a longer route left out (the goal is kept)"),
                    "replans": integer("routes planned in this run, this one included"),
                    "length_m": number("the route's length along its segments, m"),
                    "points": {
                        "type": "array",
                        "items": {
                            "type": "object",
                            "description": "a waypoint, world frame",
                            "properties": { "x_m": number("x, m"), "y_m": number("y, m") },
                            "required": ["x_m", "y_m"],
                        },
                        "maxItems": shared_types::MAX_ROUTE_POINTS,
                        "description": "the robot's position when planned first, the goal last",
                    },
                }),
            ),
        ),
        services::MAP => (
            "apfnav.MapSample.v1",
            object(
                "MapSample",
                "the map the route variant plans on, decimated: on the first cycle, then when it changed (at most every few cycles)",
                json!({
                    "header": header(),
                    "source": integer("1 the known world rasterised, 2 built from the scans"),
                    "width": integer("cells per row (at most 160)"),
                    "height": integer("rows (at most 160)"),
                    "decimation": integer("route grid cells per map cell along each side"),
                    "origin_x_m": number("lower-left corner of cell (0, 0), x, m"),
                    "origin_y_m": number("lower-left corner of cell (0, 0), y, m"),
                    "cell_m": number("side of a cell, m"),
                    "occupied_cells": integer("cells at 100 (an obstacle to the route)"),
                    "maps": integer("maps published in this run, this one included"),
                    "cells": {
                        "type": "array",
                        "items": { "type": "integer", "minimum": -1, "maximum": 100 },
                        "maxItems": shared_types::MAX_MAP_CELLS,
                        "description": "row by row from the bottom: the most occupied of the grid cells each covers, percent; 100 an obstacle to the route; -1 unknown (no evidence in any)",
                    },
                }),
            ),
        ),
        _ => return None,
    })
}

pub const GAP_SCHEMA_NAME: &str = "apfnav.LogGap.v1";

/// A `gap` message of the `/log_gaps` channel: samples of a service the logger never got.
pub fn gap() -> Value {
    object(
        "LogGap",
        "samples of a service the logger never received (lost, or sent while no logger ran)",
        json!({
            "service": { "type": "string", "description": "the service, e.g. apfnav/telemetry" },
            "from_seq": integer("first missing sequence number"),
            "to_seq": integer("last missing sequence number (inclusive)"),
        }),
    )
}

/// The `gap` message for `from_seq..=to_seq` of `service`.
pub fn gap_message(service: &str, from_seq: u64, to_seq: u64) -> Value {
    json!({ "service": service, "from_seq": from_seq, "to_seq": to_seq })
}

pub const WORLD_SCHEMA_NAME: &str = "apfnav.World.v1";

/// The `/world` message: the scenario's geometry.
pub fn world() -> Value {
    let point = |d: &str| {
        json!({
            "type": "object",
            "description": d,
            "properties": { "x_m": number("x, m"), "y_m": number("y, m") },
            "required": ["x_m", "y_m"],
        })
    };
    let with = |mut p: Value, key: &str, description: &str| {
        p["properties"][key] = number(description);
        if let Some(r) = p["required"].as_array_mut() {
            r.push(key.into());
        }
        p
    };
    let start = with(point("start pose"), "theta_rad", "heading, rad");
    let goal = with(
        point("goal"),
        "precision_radius_m",
        "radius of the precision circle, m",
    );
    let obstacle = with(
        with(
            point("a known obstacle"),
            "radius_m",
            "body radius, m (0 = point obstacle)",
        ),
        "influence_radius_m",
        "radius of influence rho0 of the repulsive field, measured from the surface, m",
    );
    object(
        "World",
        "the scenario of the run",
        json!({
            "name": { "type": "string" },
            "start": start,
            "goal": goal,
            "obstacles": { "type": "array", "items": obstacle },
            "rho0_m": number("apf.rho0_m, the obstacles' radius of influence, m"),
        }),
    )
}

/// The `/world` message for a scenario.
pub fn world_message(s: &scenario::Scenario) -> Value {
    json!({
        "name": s.name,
        "start": { "x_m": s.start.x_m, "y_m": s.start.y_m, "theta_rad": s.start.theta_rad },
        "goal": {
            "x_m": s.goal.x_m,
            "y_m": s.goal.y_m,
            "precision_radius_m": s.goal.precision_radius_m,
        },
        "obstacles": s.obstacles.iter().map(|o| json!({
            "x_m": o.x_m,
            "y_m": o.y_m,
            "radius_m": o.radius_m,
            "influence_radius_m": s.apf.rho0_m,
        })).collect::<Vec<_>>(),
        "rho0_m": s.apf.rho0_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::{
        Command, CycleReport, PoseEstimate, RoutePoint, RouteSample, ScanSample, SetpointSample,
        Telemetry,
    };

    /// Every object's keys equal its schema's `properties` and `required`, recursively;
    /// arrays are checked item by item. Returns the first mismatch.
    fn conforms(path: &str, value: &Value, schema: &Value) -> Result<(), String> {
        match value {
            Value::Object(map) => {
                if schema["type"] != "object" {
                    return Err(format!("{path}: an object, schema says {}", schema["type"]));
                }
                let props = schema["properties"]
                    .as_object()
                    .ok_or(format!("{path}: no properties"))?;
                let required: Vec<&str> = schema["required"]
                    .as_array()
                    .ok_or(format!("{path}: no required"))?
                    .iter()
                    .filter_map(Value::as_str)
                    .collect();
                for k in map.keys() {
                    if !props.contains_key(k) {
                        return Err(format!("{path}.{k}: not in the schema"));
                    }
                }
                for k in props.keys() {
                    if !map.contains_key(k) {
                        return Err(format!("{path}.{k}: in the schema, not in the sample"));
                    }
                    if !required.contains(&k.as_str()) {
                        return Err(format!("{path}.{k}: not required"));
                    }
                }
                for (k, v) in map {
                    conforms(&format!("{path}.{k}"), v, &props[k])?;
                }
                Ok(())
            }
            Value::Array(items) => {
                if schema["type"] != "array" {
                    return Err(format!("{path}: an array, schema says {}", schema["type"]));
                }
                if let Some(max) = schema["maxItems"].as_u64() {
                    if items.len() as u64 > max {
                        return Err(format!("{path}: {} items > maxItems {max}", items.len()));
                    }
                }
                items
                    .iter()
                    .enumerate()
                    .try_for_each(|(i, v)| conforms(&format!("{path}[{i}]"), v, &schema["items"]))
            }
            Value::Number(n) => {
                let ok = match schema["type"].as_str() {
                    Some("number") => true,
                    Some("integer") => match schema["minimum"].as_i64() {
                        Some(min) if min >= 0 => n.is_u64(),
                        _ => n.is_i64(),
                    },
                    _ => false,
                };
                ok.then_some(())
                    .ok_or(format!("{path}: {n} does not fit {}", schema["type"]))
            }
            Value::String(_) => (schema["type"] == "string")
                .then_some(())
                .ok_or(format!("{path}: a string")),
            other => Err(format!("{path}: unexpected {other}")),
        }
    }

    fn check<T: serde::Serialize + shared_types::Sample>() {
        let (_, schema) = for_service(T::SERVICE).expect("a schema");
        let value = serde_json::to_value(T::default()).expect("serialises");
        if let Err(e) = conforms(T::SERVICE, &value, &schema) {
            panic!("schema of {} does not describe the sample: {e}", T::SERVICE);
        }
    }

    #[test]
    fn schemas_describe_every_field_of_every_sample() {
        check::<Telemetry>();
        check::<PoseEstimate>();
        check::<SetpointSample>();
        check::<CycleReport>();
        check::<Command>();
        check::<ScanSample>();
        check::<shared_types::GoalSample>();
        check::<shared_types::GoalStatusSample>();
        check::<RouteSample>();
        let mut route = RouteSample {
            n_points: 2,
            ..RouteSample::default()
        };
        route.points[1] = RoutePoint { x_m: 1.0, y_m: 2.0 };
        let value = serde_json::to_value(route).expect("serialises");
        let (_, schema) = for_service(services::ROUTE).expect("a schema");
        conforms("route", &value, &schema).expect("a route with points conforms");
        check::<shared_types::MapSample>();
        let mut map = shared_types::MapSample {
            width: 2,
            height: 1,
            ..Default::default()
        };
        map.cells[1] = 100;
        let value = serde_json::to_value(map).expect("serialises");
        let (_, schema) = for_service(services::MAP).expect("a schema");
        conforms("map", &value, &schema).expect("a map with cells conforms");
        for s in services::ALL {
            assert!(for_service(s).is_some(), "{s} has no schema");
        }
    }

    #[test]
    fn the_checker_finds_a_missing_field() {
        let (_, mut schema) = for_service(services::POSE).expect("a schema");
        if let Some(p) = schema["properties"].as_object_mut() {
            p.remove("link_status");
        }
        let value = serde_json::to_value(PoseEstimate::default()).expect("serialises");
        let err = conforms("pose", &value, &schema).expect_err("must fail");
        assert!(err.contains("link_status"), "{err}");
    }

    #[test]
    fn gap_message_conforms_to_its_schema() {
        let value = gap_message(services::TELEMETRY, 11, 15);
        conforms("gap", &value, &gap()).expect("conforms");
        assert_eq!(value["to_seq"], 15);
    }

    #[test]
    fn world_message_conforms_to_its_schema() {
        let value = world_message(&scenario::Scenario::paper());
        conforms("world", &value, &world()).expect("conforms");
        assert_eq!(value["obstacles"].as_array().map(Vec::len), Some(3));
    }
}
