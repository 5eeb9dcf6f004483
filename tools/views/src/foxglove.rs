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
/// The range sensor's scans as `foxglove.LaserScan`, in the true robot's frame [`BASE_LINK`]
/// (the scanner sits at the robot's centre, x forward), one message per scan sample.
pub const SCAN_TOPIC: &str = "/scan";
/// The robot's frames: world -> base_link from the true pose (simulated links only) and
/// world -> base_link_estimate from odometry, one `foxglove.FrameTransform` per sample.
pub const TF_TOPIC: &str = "/tf";
pub const POSE_IN_FRAME_SCHEMA_NAME: &str = "foxglove.PoseInFrame";
pub const SCENE_UPDATE_SCHEMA_NAME: &str = "foxglove.SceneUpdate";
pub const FRAME_TRANSFORM_SCHEMA_NAME: &str = "foxglove.FrameTransform";
pub const LASER_SCAN_SCHEMA_NAME: &str = "foxglove.LaserScan";
/// The true robot (its frame follows `/true/pose`).
pub const BASE_LINK: &str = "base_link";
/// The robot as odometry estimates it (its frame follows `/odometry/pose`).
pub const BASE_LINK_ESTIMATE: &str = "base_link_estimate";
/// Entity id of the path trail in `/scene`.
pub const TRAIL_ID: &str = "trail";
/// Most points a trail keeps: when full, every other point is dropped, so a long run's trail
/// stays bounded in size and still spans the whole run.
pub const TRAIL_MAX_POINTS: usize = 2000;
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

/// The official JSON Schemas of the Foxglove messages this logger writes, vendored from the
/// npm package `@foxglove/schemas` 2.1.0 (MIT) by `schemas/foxglove/update.sh`, so run.mcap
/// carries exactly the schema Foxglove checks against. CI validates every message of a fresh
/// run against the same package's schemas (`tests/validate_foxglove.py`).
const POSE_IN_FRAME_SCHEMA: &str = include_str!("../schemas/foxglove/PoseInFrame.json");
const SCENE_UPDATE_SCHEMA: &str = include_str!("../schemas/foxglove/SceneUpdate.json");
const FRAME_TRANSFORM_SCHEMA: &str = include_str!("../schemas/foxglove/FrameTransform.json");
const LASER_SCAN_SCHEMA: &str = include_str!("../schemas/foxglove/LaserScan.json");

fn vendored(text: &str) -> Value {
    // The files are checked in and parsed by this crate's tests: they are valid JSON.
    serde_json::from_str(text).unwrap_or(Value::Null)
}

/// JSON Schema of `foxglove.PoseInFrame`.
pub fn pose_in_frame_schema() -> Value {
    vendored(POSE_IN_FRAME_SCHEMA)
}

/// JSON Schema of `foxglove.SceneUpdate`.
pub fn scene_update_schema() -> Value {
    vendored(SCENE_UPDATE_SCHEMA)
}

/// JSON Schema of `foxglove.FrameTransform`.
pub fn frame_transform_schema() -> Value {
    vendored(FRAME_TRANSFORM_SCHEMA)
}

/// JSON Schema of `foxglove.LaserScan`.
pub fn laser_scan_schema() -> Value {
    vendored(LASER_SCAN_SCHEMA)
}

/// A `time` of a nanosecond count (the logger passes Unix-epoch nanoseconds).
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

/// The `foxglove.FrameTransform` of `child` (a robot frame) in the world at `ns`.
pub fn frame_transform(ns: u64, child: &str, pose: &PoseSample) -> Value {
    let p = planar_pose(pose.x_m, pose.y_m, 0.0, pose.theta_rad);
    json!({
        "timestamp": time(ns),
        "parent_frame_id": FRAME_ID,
        "child_frame_id": child,
        "translation": p["position"],
        "rotation": p["orientation"],
    })
}

/// The `foxglove.LaserScan` of a scan taken at `ns`, in [`BASE_LINK`]. Foxglove's LaserScan has
/// no range limits and JSON has no infinity, so a beam without a return is written as range 0
/// with intensity 0 (a return has intensity 1): colour by intensity to hide them.
pub fn laser_scan(ns: u64, scan: &shared_types::ScanSample) -> Value {
    let ranges = scan.ranges();
    let last = ranges.len().saturating_sub(1);
    let returns = ranges.iter().map(|&r| scan.is_return(r));
    json!({
        "timestamp": time(ns),
        "frame_id": BASE_LINK,
        "pose": planar_pose(0.0, 0.0, 0.0, 0.0),
        "start_angle": scan.beam_angle_rad(0),
        "end_angle": scan.beam_angle_rad(last),
        "ranges": ranges
            .iter()
            .map(|&r| if scan.is_return(r) { f64::from(r) } else { 0.0 })
            .collect::<Vec<f64>>(),
        "intensities": returns.map(|hit| if hit { 1.0 } else { 0.0 }).collect::<Vec<f64>>(),
    })
}

/// A path drawn as it grows: the points so far, thinned to at most [`TRAIL_MAX_POINTS`].
#[derive(Debug, Clone, Default)]
pub struct Trail {
    points: Vec<(f64, f64)>,
    /// Keep one point in `stride` (doubles whenever the trail is thinned).
    stride: u64,
    seen: u64,
    /// The point count at which the trail is next due to be written out.
    due_at: u64,
}

/// The trail is written out after every point at first, then after every `seen / TRAIL_PACE`
/// points: a viewer watches it grow, and the number of writes grows only with the logarithm of
/// the run's length (about 170 for an 18,000-cycle soak), whatever the clock.
pub const TRAIL_PACE: u64 = 25;

impl Trail {
    pub fn new() -> Self {
        Self {
            points: Vec::with_capacity(TRAIL_MAX_POINTS),
            stride: 1,
            seen: 0,
            due_at: 1,
        }
    }

    /// Adds a point; true when the trail is due to be written out (see [`TRAIL_PACE`]).
    pub fn push(&mut self, x_m: f64, y_m: f64) -> bool {
        if !(x_m.is_finite() && y_m.is_finite()) {
            return false;
        }
        self.seen += 1;
        let due = self.seen >= self.due_at;
        if due {
            self.due_at = self.seen + (self.seen / TRAIL_PACE).max(1);
        }
        if !(self.seen - 1).is_multiple_of(self.stride) {
            return due;
        }
        if self.points.len() == TRAIL_MAX_POINTS {
            let mut i = 0;
            self.points.retain(|_| {
                i += 1;
                i % 2 == 1
            });
            self.stride *= 2;
        }
        self.points.push((x_m, y_m));
        due
    }

    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }
}

/// The `foxglove.SceneUpdate` that replaces the trail entity with the path so far.
pub fn trail_update(ns: u64, trail: &Trail) -> Value {
    let points: Vec<Value> = trail
        .points()
        .iter()
        .map(|(x, y)| json!({ "x": x, "y": y, "z": 0.005 }))
        .collect();
    let line = json!({
        "type": 0,
        "pose": planar_pose(0.0, 0.0, 0.0, 0.0),
        "thickness": 0.01,
        "scale_invariant": false,
        "points": points,
        "color": color(0.12, 0.47, 0.71, 1.0),
        "colors": [],
        "indices": [],
    });
    json!({
        "deletions": [],
        "entities": [entity(
            ns,
            TRAIL_ID,
            Vec::new(),
            Vec::new(),
            Vec::new(),
            vec![line],
            Vec::new(),
        )],
    })
}

/// The scene entity of the planner's route (replaced by each new route).
pub const ROUTE_ID: &str = "route";

/// The `foxglove.SceneUpdate` that replaces the route entity with `route`: a line strip through
/// its waypoints, orange, just above the ground and the trail (an empty route, no path, clears
/// it).
pub fn route_update(ns: u64, route: &shared_types::RouteSample) -> Value {
    let points: Vec<Value> = route
        .points()
        .iter()
        .map(|p| json!({ "x": p.x_m, "y": p.y_m, "z": 0.01 }))
        .collect();
    let line = json!({
        "type": 0,
        "pose": planar_pose(0.0, 0.0, 0.0, 0.0),
        "thickness": 0.02,
        "scale_invariant": false,
        "points": points,
        "color": color(1.0, 0.5, 0.05, 0.9),
        "colors": [],
        "indices": [],
    });
    json!({
        "deletions": [],
        "entities": [entity(
            ns,
            ROUTE_ID,
            Vec::new(),
            Vec::new(),
            Vec::new(),
            vec![line],
            Vec::new(),
        )],
    })
}

#[allow(clippy::too_many_arguments)]
fn entity(
    ns: u64,
    id: &str,
    cubes: Vec<Value>,
    spheres: Vec<Value>,
    cylinders: Vec<Value>,
    lines: Vec<Value>,
    texts: Vec<Value>,
) -> Value {
    json!({
        "timestamp": time(ns),
        "frame_id": FRAME_ID,
        "id": id,
        "lifetime": { "sec": 0, "nsec": 0 },
        "frame_locked": false,
        "metadata": [],
        "arrows": [],
        "cubes": cubes,
        "spheres": spheres,
        "cylinders": cylinders,
        "lines": lines,
        "triangles": [],
        "texts": texts,
        "models": [],
    })
}

fn label(x: f64, y: f64, text: &str) -> Value {
    json!({
        "pose": planar_pose(x, y, OBSTACLE_HEIGHT_M + 0.05, 0.0),
        "billboard": true,
        "font_size": 14.0,
        "scale_invariant": true,
        "color": color(0.1, 0.1, 0.1, 1.0),
        "text": text,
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

/// The id of the `/scene` entity that shows the goal being driven to.
pub const CURRENT_GOAL_ID: &str = "current_goal";

/// The `/scene` update that shows the goal being driven to (a status of state `active`): a
/// sphere over its precision disc, labelled with its number and source; `None` deletes it
/// (the goal ended and no other is active).
pub fn current_goal_update(ns: u64, goal: Option<&shared_types::GoalStatusSample>) -> Value {
    let Some(g) = goal else {
        return json!({
            "deletions": [{ "timestamp": time(ns), "type": 0, "id": CURRENT_GOAL_ID }],
            "entities": [],
        });
    };
    let source = shared_types::GoalSource::from_u32(g.source)
        .map_or("unknown", shared_types::GoalSource::name);
    let colour = || color(0.1, 0.5, 1.0, 1.0);
    let sphere = json!({
        "pose": planar_pose(g.x_m, g.y_m, GOAL_SPHERE_M, 0.0),
        "size": { "x": GOAL_SPHERE_M, "y": GOAL_SPHERE_M, "z": GOAL_SPHERE_M },
        "color": colour(),
    });
    let disc = cylinder(
        g.x_m,
        g.y_m,
        2.0 * g.precision_m.max(MIN_DRAWN_RADIUS_M),
        DISC_HEIGHT_M,
        color(0.1, 0.5, 1.0, 0.3),
    );
    let text = label(g.x_m, g.y_m, &format!("current goal {} ({source})", g.id));
    json!({
        "deletions": [],
        "entities": [entity(ns, CURRENT_GOAL_ID, vec![], vec![sphere], vec![disc], vec![], vec![text])],
    })
}

/// The `foxglove.SceneUpdate` message of a scenario: per obstacle a cylinder for its body and
/// a translucent disc of diameter 2·(radius + rho0) for its influence radius; the goal as a sphere with
/// its precision circle as a flat disc; walls as grey boxes, circles as grey cylinders,
/// polygons as grey closed lines.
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
    // The world's shapes: walls as boxes along their segment, circles as cylinders, polygons
    // as closed lines on the ground.
    let wall_colour = || color(0.45, 0.45, 0.45, 1.0);
    let walls: Vec<Value> = s
        .walls
        .iter()
        .map(|w| {
            let (dx, dy) = (w.to.x_m - w.from.x_m, w.to.y_m - w.from.y_m);
            let length = (dx * dx + dy * dy).sqrt();
            json!({
                "pose": planar_pose(
                    (w.from.x_m + w.to.x_m) / 2.0,
                    (w.from.y_m + w.to.y_m) / 2.0,
                    OBSTACLE_HEIGHT_M / 2.0,
                    dy.atan2(dx),
                ),
                // The ends are rounded (half the thickness past each end point).
                "size": {
                    "x": length + w.thickness_m,
                    "y": w.thickness_m.max(DISC_HEIGHT_M),
                    "z": OBSTACLE_HEIGHT_M,
                },
                "color": wall_colour(),
            })
        })
        .collect();
    for c in &s.circles {
        cylinders.push(cylinder(
            c.centre.x_m,
            c.centre.y_m,
            2.0 * c.radius_m.max(MIN_DRAWN_RADIUS_M),
            OBSTACLE_HEIGHT_M,
            wall_colour(),
        ));
    }
    let lines: Vec<Value> = s
        .polygons
        .iter()
        .map(|g| {
            json!({
                "type": 1, // LINE_LOOP
                "pose": planar_pose(0.0, 0.0, 0.0, 0.0),
                "thickness": 0.03,
                "scale_invariant": false,
                "points": g.points.iter().map(|p| json!({ "x": p.x_m, "y": p.y_m, "z": 0.0 })).collect::<Vec<_>>(),
                "color": wall_colour(),
                "colors": [],
                "indices": [],
            })
        })
        .collect();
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
    let mut texts: Vec<Value> = s
        .obstacles
        .iter()
        .enumerate()
        .map(|(i, o)| label(o.x_m, o.y_m, &format!("obstacle {}", i + 1)))
        .collect();
    texts.push(label(s.start.x_m, s.start.y_m, "start"));
    texts.push(label(g.x_m, g.y_m, "goal"));
    let start_marker = json!({
        "pose": planar_pose(s.start.x_m, s.start.y_m, GOAL_SPHERE_M / 2.0, 0.0),
        "size": { "x": GOAL_SPHERE_M, "y": GOAL_SPHERE_M, "z": GOAL_SPHERE_M },
        "color": color(0.2, 0.3, 0.9, 1.0),
    });
    json!({
        "deletions": [],
        "entities": [entity(
            now_ns,
            "world",
            // The start as a cube, the goal as a sphere, the walls as boxes.
            std::iter::once(start_marker).chain(walls).collect(),
            vec![goal_sphere],
            cylinders,
            lines,
            texts,
        )],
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
    fn the_vendored_schemas_are_the_official_ones() {
        for (schema, title) in [
            (pose_in_frame_schema(), POSE_IN_FRAME_SCHEMA_NAME),
            (scene_update_schema(), SCENE_UPDATE_SCHEMA_NAME),
            (frame_transform_schema(), FRAME_TRANSFORM_SCHEMA_NAME),
            (laser_scan_schema(), LASER_SCAN_SCHEMA_NAME),
        ] {
            assert_eq!(schema["title"], title);
            assert!(schema["properties"].is_object(), "{title}");
        }
    }

    #[test]
    fn a_laser_scan_is_in_the_robot_frame_and_no_return_reads_zero() {
        let mut scan = shared_types::ScanSample {
            n_beams: 3,
            angle_min_rad: -0.5,
            angle_increment_rad: 0.5,
            range_max_m: 4.0,
            ..Default::default()
        };
        scan.ranges_m[..3].copy_from_slice(&[1.5, shared_types::SCAN_NO_RETURN, 4.0]);
        let v = laser_scan(3_000_000_001, &scan);
        assert_eq!(v["frame_id"], BASE_LINK);
        assert_eq!(v["timestamp"]["sec"], 3);
        assert_eq!(v["start_angle"], -0.5);
        assert_eq!(v["end_angle"], 0.5);
        assert_eq!(v["ranges"], json!([1.5, 0.0, 4.0]));
        assert_eq!(v["intensities"], json!([1.0, 0.0, 1.0]));
        let schema = laser_scan_schema();
        for key in schema["required"].as_array().expect("required") {
            assert!(v.get(key.as_str().expect("a name")).is_some(), "{key}");
        }
    }

    #[test]
    fn frame_transform_places_the_robot_frame_in_the_world() {
        let pose = PoseSample {
            x_m: 1.0,
            y_m: -2.0,
            theta_rad: 0.5,
        };
        let v = frame_transform(7, BASE_LINK, &pose);
        assert_eq!(v["parent_frame_id"], FRAME_ID);
        assert_eq!(v["child_frame_id"], BASE_LINK);
        assert_eq!(v["translation"], json!({ "x": 1.0, "y": -2.0, "z": 0.0 }));
        let q = &v["rotation"];
        let f = |k: &str| q[k].as_f64().expect("number");
        assert!((2.0 * f("z").atan2(f("w")) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn the_trail_stays_bounded_and_spans_the_whole_run() {
        let mut t = Trail::new();
        let n = 3 * TRAIL_MAX_POINTS + 17;
        for i in 0..n {
            t.push(i as f64, 0.0);
        }
        assert!(t.points().len() <= TRAIL_MAX_POINTS);
        assert!(t.points().len() > TRAIL_MAX_POINTS / 4);
        assert_eq!(t.points()[0], (0.0, 0.0));
        let last = t.points().last().expect("points").0;
        assert!(
            last > (n - 1) as f64 - 8.0,
            "the newest point is near the end: {last}"
        );
        let v = trail_update(1, &t);
        let line = &v["entities"][0]["lines"][0];
        assert_eq!(line["type"], 0);
        assert_eq!(
            line["points"].as_array().map(Vec::len),
            Some(t.points().len())
        );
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
        assert_eq!(e["cubes"].as_array().map(Vec::len), Some(1), "the start");
        let texts: Vec<&str> = e["texts"]
            .as_array()
            .expect("texts")
            .iter()
            .filter_map(|t| t["text"].as_str())
            .collect();
        assert_eq!(texts.len(), s.obstacles.len() + 2);
        assert!(texts.contains(&"start") && texts.contains(&"goal"));
        assert_eq!(e["cylinders"][1]["color"]["a"], 0.15);
        assert_eq!(e["cylinders"][1]["size"]["x"], 2.0 * s.apf.rho0_m);
    }

    /// Walls are boxes along their segment (length plus the rounded ends), circles cylinders,
    /// polygons closed lines.
    #[test]
    fn scene_shows_walls_circles_and_polygons() {
        let text = "[start]\nx_m = 0\ny_m = 0\n[goal]\nx_m = 3\ny_m = 0\n\
             [[walls]]\nfrom = [1, -1]\nto = [1, 1]\nthickness_m = 0.1\n\
             [[circles]]\ncentre = [2, 1]\nradius_m = 0.2\n\
             [[polygons]]\npoints = [[2, -1], [2.5, -1], [2.5, -0.5]]\n";
        let (s, _) = scenario::Scenario::parse(text, "t").expect("valid");
        let e = &scene_update(1, &s)["entities"][0];
        let cubes = e["cubes"].as_array().expect("cubes");
        assert_eq!(cubes.len(), 2, "the start and the wall");
        assert_eq!(cubes[1]["size"]["x"], 2.1);
        assert_eq!(cubes[1]["size"]["y"], 0.1);
        assert_eq!(cubes[1]["pose"]["position"]["x"], 1.0);
        assert_eq!(
            e["cylinders"].as_array().map(Vec::len),
            Some(2),
            "circle, goal disc"
        );
        let lines = e["lines"].as_array().expect("lines");
        assert_eq!(lines.len(), 1);
        assert_eq!(lines[0]["type"], 1);
        assert_eq!(lines[0]["points"].as_array().map(Vec::len), Some(3));
    }
}
