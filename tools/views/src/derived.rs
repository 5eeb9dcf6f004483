//! Which Foxglove messages a sample produces, and on which channel: the one decision the
//! logger (run.mcap) and the live bridge both follow, so the two show the same thing.
//!
//! A `PoseEstimate` gives a `foxglove.PoseInFrame` on `/odometry/pose` and the
//! `base_link_estimate` frame on `/tf`; a telemetry sample of a simulated link gives the true
//! pose on `/true/pose` and the `base_link` frame on `/tf`. The trail (the true path where there
//! is one, else odometry's) is rewritten on `/scene` at the pace [`Trail::push`] sets. A scan
//! gives a `foxglove.LaserScan` on `/scan`. A goal status that makes a goal active shows it on
//! `/scene` (entity `current_goal`); its end, with no other goal active, removes it. A route
//! (the route variant's, when it changes) replaces the `route` entity of `/scene` with a line
//! through its waypoints. A map (the route variant's) gives a `foxglove.Grid` on `/map`.

use crate::foxglove::{self, Trail};
use crate::grid;
use serde_json::Value;
use shared_types::{
    GoalState, GoalStatusSample, MapSample, PoseEstimate, PoseSample, RouteSample, Sample,
    ScanSample, Stamp, Telemetry, STATUS_SIMULATED,
};
use std::any::Any;

/// A channel in Foxglove's well-known schemas.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    OdometryPose,
    TruePose,
    Tf,
    Scene,
    /// The range sensor's scan, `foxglove.LaserScan` in the robot's frame.
    Scan,
    /// The route variant's map, `foxglove.Grid` in the world frame.
    Map,
}

impl View {
    /// Every view, in the order their channels are added to run.mcap.
    pub const ALL: [View; 6] = [
        View::Scene,
        View::OdometryPose,
        View::TruePose,
        View::Tf,
        View::Scan,
        View::Map,
    ];

    pub fn topic(self) -> &'static str {
        match self {
            View::OdometryPose => foxglove::ODOMETRY_POSE_TOPIC,
            View::TruePose => foxglove::TRUE_POSE_TOPIC,
            View::Tf => foxglove::TF_TOPIC,
            View::Scene => foxglove::SCENE_TOPIC,
            View::Scan => foxglove::SCAN_TOPIC,
            View::Map => grid::MAP_TOPIC,
        }
    }

    pub fn schema_name(self) -> &'static str {
        match self {
            View::OdometryPose | View::TruePose => foxglove::POSE_IN_FRAME_SCHEMA_NAME,
            View::Tf => foxglove::FRAME_TRANSFORM_SCHEMA_NAME,
            View::Scene => foxglove::SCENE_UPDATE_SCHEMA_NAME,
            View::Scan => foxglove::LASER_SCAN_SCHEMA_NAME,
            View::Map => grid::GRID_SCHEMA_NAME,
        }
    }

    /// The vendored official JSON Schema of the channel's messages.
    pub fn schema(self) -> Value {
        match self {
            View::OdometryPose | View::TruePose => foxglove::pose_in_frame_schema(),
            View::Tf => foxglove::frame_transform_schema(),
            View::Scene => foxglove::scene_update_schema(),
            View::Scan => foxglove::laser_scan_schema(),
            View::Map => grid::grid_schema(),
        }
    }
}

/// The time a sample's data belongs to (CLOCK_MONOTONIC ns): its cycle's telemetry time, the
/// `TelemetryArrived` stamp every sample of the cycle carries (a pose and a scan copy the
/// telemetry's header). The derived messages are logged and stamped with it, so the poses,
/// `/tf` and `/scan` of one cycle carry one time and sort together, however late each sample
/// reached the logger or the bridge. `received_ns` (the receive time) stands in for a sample
/// without the stamp, or with one later than its receipt (not of this clock).
pub fn data_time_ns(sample: &dyn Any, received_ns: u64) -> u64 {
    fn stamp<T: Sample>(s: &T) -> u64 {
        s.header().stamps.get(Stamp::TelemetryArrived)
    }
    let t = if let Some(p) = sample.downcast_ref::<PoseEstimate>() {
        stamp(p)
    } else if let Some(t) = sample.downcast_ref::<Telemetry>() {
        stamp(t)
    } else if let Some(scan) = sample.downcast_ref::<ScanSample>() {
        stamp(scan)
    } else {
        0
    };
    if t > 0 && t <= received_ns {
        t
    } else {
        received_ns
    }
}

/// The state behind the derived messages: the trail so far.
#[derive(Debug, Clone, Default)]
pub struct Derived {
    trail: Trail,
    /// The goal `/scene` shows as the current one: (source, id).
    current_goal: Option<(u32, u64)>,
}

impl Derived {
    pub fn new() -> Self {
        Self {
            trail: Trail::new(),
            current_goal: None,
        }
    }

    /// Calls `emit` with each message `sample` produces, stamped `unix_ns`, in the order they
    /// are written: the pose, its frame, then (when due) the trail.
    pub fn on_sample<E>(
        &mut self,
        sample: &dyn Any,
        unix_ns: u64,
        emit: &mut impl FnMut(View, &Value) -> Result<(), E>,
    ) -> Result<(), E> {
        if let Some(p) = sample.downcast_ref::<PoseEstimate>() {
            pose(View::OdometryPose, &p.pose, unix_ns, emit)?;
            if p.link_status & STATUS_SIMULATED == 0 {
                self.trail_point(&p.pose, unix_ns, emit)?;
            }
        } else if let Some(t) = sample.downcast_ref::<Telemetry>() {
            if t.status & STATUS_SIMULATED != 0 {
                pose(View::TruePose, &t.true_pose, unix_ns, emit)?;
                self.trail_point(&t.true_pose, unix_ns, emit)?;
            }
        } else if let Some(scan) = sample.downcast_ref::<ScanSample>() {
            emit(View::Scan, &foxglove::laser_scan(unix_ns, scan))?;
        } else if let Some(g) = sample.downcast_ref::<GoalStatusSample>() {
            let key = (g.source, g.id);
            if g.state == GoalState::Active as u32 {
                self.current_goal = Some(key);
                emit(
                    View::Scene,
                    &foxglove::current_goal_update(unix_ns, Some(g)),
                )?;
            } else if self.current_goal == Some(key)
                && GoalState::from_u32(g.state).is_some_and(GoalState::is_final)
            {
                self.current_goal = None;
                emit(View::Scene, &foxglove::current_goal_update(unix_ns, None))?;
            }
        } else if let Some(route) = sample.downcast_ref::<RouteSample>() {
            emit(View::Scene, &foxglove::route_update(unix_ns, route))?;
        } else if let Some(map) = sample.downcast_ref::<MapSample>() {
            emit(View::Map, &grid::map_grid(unix_ns, map))?;
        }
        Ok(())
    }

    fn trail_point<E>(
        &mut self,
        p: &PoseSample,
        unix_ns: u64,
        emit: &mut impl FnMut(View, &Value) -> Result<(), E>,
    ) -> Result<(), E> {
        if self.trail.push(p.x_m, p.y_m) {
            emit(View::Scene, &self.trail_message(unix_ns))?;
        }
        Ok(())
    }

    /// The `/scene` update with the whole trail so far (also written at the end of a run).
    pub fn trail_message(&self, unix_ns: u64) -> Value {
        foxglove::trail_update(unix_ns, &self.trail)
    }
}

fn pose<E>(
    view: View,
    p: &PoseSample,
    unix_ns: u64,
    emit: &mut impl FnMut(View, &Value) -> Result<(), E>,
) -> Result<(), E> {
    emit(view, &foxglove::pose_in_frame(unix_ns, p))?;
    let frame = if view == View::OdometryPose {
        foxglove::BASE_LINK_ESTIMATE
    } else {
        foxglove::BASE_LINK
    };
    emit(View::Tf, &foxglove::frame_transform(unix_ns, frame, p))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `/scene` follows the goal being driven to: shown when it becomes active, replaced by the
    /// next, removed when the last one ends; a refused request changes nothing.
    #[test]
    fn the_scene_shows_the_current_goal() {
        let mut d = Derived::new();
        let status = |id: u64, state: GoalState| GoalStatusSample {
            id,
            state: state as u32,
            x_m: 1.0,
            y_m: 2.0,
            precision_m: 0.1,
            ..GoalStatusSample::default()
        };
        let out = collect(&mut d, &status(1, GoalState::Active));
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].0, View::Scene);
        let entity = &out[0].1["entities"][0];
        assert_eq!(entity["id"], foxglove::CURRENT_GOAL_ID);
        assert_eq!(entity["spheres"][0]["pose"]["position"]["x"], 1.0);
        let text = entity["texts"][0]["text"].as_str().unwrap_or("");
        assert!(text.contains("current goal 1 (scenario)"), "{text}");
        assert!(collect(&mut d, &status(9, GoalState::Refused)).is_empty());
        assert!(collect(&mut d, &status(9, GoalState::Queued)).is_empty());
        let reached = collect(&mut d, &status(1, GoalState::Reached));
        assert_eq!(
            reached[0].1["deletions"][0]["id"],
            foxglove::CURRENT_GOAL_ID
        );
        assert!(collect(&mut d, &status(1, GoalState::Reached)).is_empty());
    }

    fn collect(d: &mut Derived, sample: &dyn Any) -> Vec<(View, Value)> {
        let mut out = Vec::new();
        d.on_sample::<()>(sample, 7, &mut |v, m| {
            out.push((v, m.clone()));
            Ok(())
        })
        .expect("no error");
        out
    }

    /// A route replaces the scene's route entity with a line through its waypoints.
    #[test]
    fn a_route_gives_the_scenes_route_line() {
        let mut d = Derived::new();
        let mut r = RouteSample {
            reason: shared_types::ROUTE_START,
            n_points: 3,
            ..Default::default()
        };
        r.points[1] = shared_types::RoutePoint { x_m: 1.0, y_m: 0.5 };
        r.points[2] = shared_types::RoutePoint { x_m: 2.0, y_m: 0.0 };
        let out = collect(&mut d, &r);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].0, View::Scene);
        let e = &out[0].1["entities"][0];
        assert_eq!(e["id"], foxglove::ROUTE_ID);
        let points = e["lines"][0]["points"].as_array().expect("points");
        assert_eq!(points.len(), 3);
        assert_eq!(points[1]["x"], 1.0);
        assert_eq!(points[1]["y"], 0.5);
    }

    #[test]
    fn a_pose_gives_its_pose_its_frame_and_the_first_trail() {
        let mut d = Derived::new();
        let mut p = PoseEstimate::default();
        p.pose.x_m = 1.5;
        let out = collect(&mut d, &p);
        let views: Vec<View> = out.iter().map(|(v, _)| *v).collect();
        assert_eq!(views, [View::OdometryPose, View::Tf, View::Scene]);
        assert_eq!(out[0].1["pose"]["position"]["x"], 1.5);
        assert_eq!(out[1].1["child_frame_id"], foxglove::BASE_LINK_ESTIMATE);
    }

    #[test]
    fn simulated_telemetry_gives_the_true_pose_and_real_telemetry_nothing() {
        let mut d = Derived::new();
        let mut t = Telemetry {
            status: STATUS_SIMULATED,
            ..Default::default()
        };
        t.true_pose.y_m = -2.0;
        let out = collect(&mut d, &t);
        assert_eq!(out[0].0, View::TruePose);
        assert_eq!(out[1].1["child_frame_id"], foxglove::BASE_LINK);
        t.status = 0;
        assert!(collect(&mut d, &t).is_empty());
        // On a simulated link odometry's pose does not draw the trail.
        let p = PoseEstimate {
            link_status: STATUS_SIMULATED,
            ..Default::default()
        };
        let views: Vec<View> = collect(&mut d, &p).iter().map(|(v, _)| *v).collect();
        assert_eq!(views, [View::OdometryPose, View::Tf]);
    }

    /// The poses, frames and scan of one cycle carry the cycle's telemetry time, whenever each
    /// sample was received; a sample without it, or with a stamp after its receipt, keeps the
    /// receive time.
    #[test]
    fn every_derived_message_of_a_cycle_carries_the_cycles_telemetry_time() {
        let cycle_ns = 5_000_000_000;
        let mut t = Telemetry {
            status: STATUS_SIMULATED,
            ..Default::default()
        };
        t.header.stamps.set(Stamp::TelemetryArrived, cycle_ns);
        let p = PoseEstimate {
            header: t.header,
            ..Default::default()
        };
        let scan = ScanSample {
            header: t.header,
            ..Default::default()
        };
        // Received in a different order, each later than the last.
        for (i, sample) in [&scan as &dyn Any, &p, &t].into_iter().enumerate() {
            let received_ns = cycle_ns + 40_000_000 * (i as u64 + 1);
            assert_eq!(data_time_ns(sample, received_ns), cycle_ns);
        }
        let mut bare = PoseEstimate::default();
        assert_eq!(data_time_ns(&bare, 7), 7, "no stamp");
        bare.header.stamps.set(Stamp::TelemetryArrived, 9);
        assert_eq!(data_time_ns(&bare, 7), 7, "a stamp after its receipt");
        assert_eq!(data_time_ns(&shared_types::Command::default(), 7), 7);
        // The messages' own stamps are the time they are given.
        let mut d = Derived::new();
        let mut out = Vec::new();
        d.on_sample(&scan, 1_700_000_000_123_456_789, &mut |view, m: &Value| {
            out.push((view, m.clone()));
            Ok::<(), ()>(())
        })
        .expect("emitted");
        assert_eq!(out[0].0, View::Scan);
        assert_eq!(out[0].1["timestamp"]["sec"], 1_700_000_000u64);
        assert_eq!(out[0].1["timestamp"]["nsec"], 123_456_789u64);
    }
}
