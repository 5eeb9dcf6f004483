//! A goal from a Foxglove client: which client channels may carry one (`/goal_pose`, JSON,
//! `geometry_msgs/msg/PoseStamped` as the 3D panel's publish tool and the Publish panel send
//! it, or `foxglove.PoseInFrame`), and the message read into a position and a heading. Pure:
//! no server, no bus.

use serde::Deserialize;
use views::foxglove::{FRAME_ID, POSE_IN_FRAME_SCHEMA_NAME};

/// The only topic a client may publish on.
pub const GOAL_POSE_TOPIC: &str = "/goal_pose";
/// The only message encoding taken (the one the server declares).
pub const JSON_ENCODING: &str = "json";
/// The ROS 2 name Foxglove uses, and the ROS 1 name of the same message (same JSON shape).
pub const POSE_STAMPED_SCHEMAS: [&str; 2] =
    ["geometry_msgs/msg/PoseStamped", "geometry_msgs/PoseStamped"];

/// Why a client message is not a goal.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NotAGoal {
    #[error("topic {0:?}: goals are taken on {GOAL_POSE_TOPIC} only")]
    Topic(String),
    #[error("encoding {0:?}: {GOAL_POSE_TOPIC} takes {JSON_ENCODING:?} only")]
    Encoding(String),
    #[error(
        "schema {0:?}: {GOAL_POSE_TOPIC} takes geometry_msgs/msg/PoseStamped or \
         foxglove.PoseInFrame"
    )]
    Schema(String),
    #[error("malformed {schema} message: {why}")]
    Malformed { schema: &'static str, why: String },
    #[error(
        "frame_id {0:?}: goals are taken in the {FRAME_ID:?} frame, the one /tf and /scene use"
    )]
    Frame(String),
}

/// What a client channel carries, once its topic, encoding and schema were checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalSchema {
    PoseStamped,
    PoseInFrame,
}

impl GoalSchema {
    /// The schema a client channel must have to carry goals, or why it cannot.
    pub fn of_channel(topic: &str, encoding: &str, schema_name: &str) -> Result<Self, NotAGoal> {
        if topic != GOAL_POSE_TOPIC {
            return Err(NotAGoal::Topic(topic.to_string()));
        }
        if encoding != JSON_ENCODING {
            return Err(NotAGoal::Encoding(encoding.to_string()));
        }
        if POSE_STAMPED_SCHEMAS.contains(&schema_name) {
            Ok(Self::PoseStamped)
        } else if schema_name == POSE_IN_FRAME_SCHEMA_NAME {
            Ok(Self::PoseInFrame)
        } else {
            Err(NotAGoal::Schema(schema_name.to_string()))
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::PoseStamped => POSE_STAMPED_SCHEMAS[0],
            Self::PoseInFrame => POSE_IN_FRAME_SCHEMA_NAME,
        }
    }
}

/// A goal in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalPose {
    pub x_m: f64,
    pub y_m: f64,
    /// The yaw of the message's orientation; `None` when it has none (no orientation, or a
    /// zero quaternion).
    pub heading_rad: Option<f64>,
}

#[derive(Deserialize)]
struct Point {
    x: f64,
    y: f64,
}

#[derive(Deserialize)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Deserialize)]
struct Pose {
    position: Point,
    orientation: Option<Quaternion>,
}

#[derive(Deserialize)]
struct RosHeader {
    frame_id: String,
}

/// `geometry_msgs/msg/PoseStamped` in JSON (the stamp and any other field are not read).
#[derive(Deserialize)]
struct PoseStamped {
    header: RosHeader,
    pose: Pose,
}

/// `foxglove.PoseInFrame` in JSON.
#[derive(Deserialize)]
struct PoseInFrame {
    frame_id: String,
    pose: Pose,
}

/// The rotation about z of a unit quaternion (the yaw of a ZYX rotation); `None` for one too
/// short to have a direction.
pub fn yaw_of_quaternion_rad(x: f64, y: f64, z: f64, w: f64) -> Option<f64> {
    let norm = (x * x + y * y + z * z + w * w).sqrt();
    if !norm.is_finite() || norm <= 1e-9 {
        return None;
    }
    let (x, y, z, w) = (x / norm, y / norm, z / norm, w / norm);
    Some((2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z)))
}

/// Reads a client's `payload` of `schema` into a goal in the world frame.
pub fn goal_pose(schema: GoalSchema, payload: &[u8]) -> Result<GoalPose, NotAGoal> {
    let malformed = |e: serde_json::Error| NotAGoal::Malformed {
        schema: schema.name(),
        why: e.to_string(),
    };
    let (frame_id, pose) = match schema {
        GoalSchema::PoseStamped => {
            let m: PoseStamped = serde_json::from_slice(payload).map_err(malformed)?;
            (m.header.frame_id, m.pose)
        }
        GoalSchema::PoseInFrame => {
            let m: PoseInFrame = serde_json::from_slice(payload).map_err(malformed)?;
            (m.frame_id, m.pose)
        }
    };
    if frame_id != FRAME_ID {
        return Err(NotAGoal::Frame(frame_id));
    }
    Ok(GoalPose {
        x_m: pose.position.x,
        y_m: pose.position.y,
        heading_rad: pose
            .orientation
            .and_then(|q| yaw_of_quaternion_rad(q.x, q.y, q.z, q.w)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    /// What Foxglove's 3D panel sends for a pose clicked at (2.5, -1) facing +y.
    const CLICKED: &str = r#"{"header":{"stamp":{"sec":1766185200,"nanosec":5000},"frame_id":"world"},
        "pose":{"position":{"x":2.5,"y":-1.0,"z":0.0},
                "orientation":{"x":0.0,"y":0.0,"z":0.7071067811865476,"w":0.7071067811865476}}}"#;

    #[test]
    fn a_clicked_pose_stamped_is_a_goal_with_the_quaternions_yaw() {
        let g = goal_pose(GoalSchema::PoseStamped, CLICKED.as_bytes()).expect("a goal");
        assert_eq!((g.x_m, g.y_m), (2.5, -1.0));
        let yaw = g.heading_rad.expect("a heading");
        assert!((yaw - FRAC_PI_2).abs() < 1e-12, "{yaw}");
        let in_frame = r#"{"timestamp":{"sec":1,"nsec":2},"frame_id":"world",
            "pose":{"position":{"x":1,"y":2,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":0}}}"#;
        let g = goal_pose(GoalSchema::PoseInFrame, in_frame.as_bytes()).expect("a goal");
        assert_eq!((g.x_m, g.y_m, g.heading_rad), (1.0, 2.0, None));
    }

    #[test]
    fn the_yaw_is_the_rotation_about_z_for_any_heading_and_scale() {
        for i in -7..=7 {
            let theta = f64::from(i) * 0.44; // within (-pi, pi]
            let (s, c) = (theta / 2.0).sin_cos();
            let yaw = yaw_of_quaternion_rad(0.0, 0.0, 3.0 * s, 3.0 * c).expect("yaw");
            assert!((yaw - theta).abs() < 1e-12, "{theta} -> {yaw}");
        }
        assert_eq!(yaw_of_quaternion_rad(0.0, 0.0, 0.0, 0.0), None);
        assert_eq!(yaw_of_quaternion_rad(f64::NAN, 0.0, 0.0, 1.0), None);
    }

    #[test]
    fn only_json_poses_on_goal_pose_in_the_world_frame_are_goals() {
        use GoalSchema::*;
        assert_eq!(
            GoalSchema::of_channel("/goal_pose", "json", "geometry_msgs/msg/PoseStamped"),
            Ok(PoseStamped)
        );
        assert_eq!(
            GoalSchema::of_channel("/goal_pose", "json", "foxglove.PoseInFrame"),
            Ok(PoseInFrame)
        );
        assert!(matches!(
            GoalSchema::of_channel("/cmd_vel", "json", "geometry_msgs/msg/Twist"),
            Err(NotAGoal::Topic(_))
        ));
        assert!(matches!(
            GoalSchema::of_channel("/goal_pose", "cdr", "geometry_msgs/msg/PoseStamped"),
            Err(NotAGoal::Encoding(_))
        ));
        assert!(matches!(
            GoalSchema::of_channel("/goal_pose", "json", "geometry_msgs/msg/PointStamped"),
            Err(NotAGoal::Schema(_))
        ));
        let map = CLICKED.replace("\"world\"", "\"map\"");
        assert_eq!(
            goal_pose(PoseStamped, map.as_bytes()),
            Err(NotAGoal::Frame("map".into()))
        );
        for bad in [
            "{",
            "[]",
            r#"{"header":{"frame_id":"world"}}"#,
            r#"{"header":{"frame_id":"world"},"pose":{"position":{"x":"1","y":2}}}"#,
            r#"{"header":{"frame_id":"world"},"pose":{"position":{"x":NaN,"y":2}}}"#,
            r#"{"header":{"frame_id":"world"},"pose":{"position":{"x":1e999,"y":2}}}"#,
        ] {
            let e = goal_pose(PoseStamped, bad.as_bytes()).expect_err(bad);
            assert!(matches!(e, NotAGoal::Malformed { .. }), "{bad}: {e}");
        }
        // The message of another schema is malformed as this one.
        assert!(matches!(
            goal_pose(PoseInFrame, CLICKED.as_bytes()),
            Err(NotAGoal::Malformed { .. })
        ));
    }
}
