//! The route the planner's route variant follows (service `route`): published when it changes,
//! for the log, the pictures and the live view.

use crate::{Header, SampleError};
#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// The most waypoints a route sample carries. Smoothed routes have few (the 4 m room's 14, the
/// 20 m snake hall's 99); a longer one keeps its first `MAX_ROUTE_POINTS - 1` and its goal, and
/// says how many it left out.
pub const MAX_ROUTE_POINTS: usize = 256;

/// Why a route was planned (`RouteSample::reason`).
pub const ROUTE_START: u32 = 1;
pub const ROUTE_MAP_CHANGED: u32 = 2;
pub const ROUTE_BLOCKED: u32 = 3;
pub const ROUTE_LEFT_ROUTE: u32 = 4;
pub const ROUTE_NEW_GOAL: u32 = 5;
/// No path: the route is empty and the mission ends `unreachable`.
pub const ROUTE_NONE: u32 = 6;

/// The name of a reason code, `None` for an unknown one.
pub fn route_reason_name(reason: u32) -> Option<&'static str> {
    Some(match reason {
        ROUTE_START => "start",
        ROUTE_MAP_CHANGED => "map_changed",
        ROUTE_BLOCKED => "blocked",
        ROUTE_LEFT_ROUTE => "left_route",
        ROUTE_NEW_GOAL => "new_goal",
        ROUTE_NONE => "none",
        _ => return None,
    })
}

/// A waypoint in the world frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.RoutePoint.v1")
)]
pub struct RoutePoint {
    pub x_m: f64,
    pub y_m: f64,
}

/// A route: straight segments between its first `n_points` points, the robot's position when
/// it was planned first and the goal last. `header.cycle` is the cycle it was planned in.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.RouteSample.v1")
)]
pub struct RouteSample {
    pub header: Header,
    /// Why it was planned: `ROUTE_START`, `ROUTE_MAP_CHANGED`, `ROUTE_BLOCKED`,
    /// `ROUTE_LEFT_ROUTE`, `ROUTE_NEW_GOAL` or `ROUTE_NONE`.
    pub reason: u32,
    /// Valid entries of `points`, at most [`MAX_ROUTE_POINTS`].
    pub n_points: u32,
    /// Waypoints of the route left out (beyond [`MAX_ROUTE_POINTS`]; the goal is always kept).
    pub points_left_out: u32,
    /// How many routes the planner has planned in this run, this one included.
    pub replans: u32,
    /// The route's length along its segments (metres, all of it).
    pub length_m: f64,
    pub points: [RoutePoint; MAX_ROUTE_POINTS],
}

impl Default for RouteSample {
    fn default() -> Self {
        Self {
            header: Header::default(),
            reason: 0,
            n_points: 0,
            points_left_out: 0,
            replans: 0,
            length_m: 0.0,
            points: [RoutePoint::default(); MAX_ROUTE_POINTS],
        }
    }
}

impl RouteSample {
    /// The valid points, in order.
    pub fn points(&self) -> &[RoutePoint] {
        &self.points[..(self.n_points as usize).min(MAX_ROUTE_POINTS)]
    }

    /// Rejects a point count above [`MAX_ROUTE_POINTS`], an unknown reason, and non-finite
    /// points or length.
    pub fn check(&self) -> Result<(), SampleError> {
        const S: &str = "route";
        if self.n_points as usize > MAX_ROUTE_POINTS {
            return Err(SampleError {
                sample: S,
                field: "n_points",
                value: f64::from(self.n_points),
            });
        }
        if route_reason_name(self.reason).is_none() {
            return Err(SampleError {
                sample: S,
                field: "reason",
                value: f64::from(self.reason),
            });
        }
        if !(self.length_m.is_finite() && self.length_m >= 0.0) {
            return Err(SampleError {
                sample: S,
                field: "length_m",
                value: self.length_m,
            });
        }
        for p in self.points() {
            for (field, v) in [("points.x_m", p.x_m), ("points.y_m", p.y_m)] {
                if !v.is_finite() {
                    return Err(SampleError {
                        sample: S,
                        field,
                        value: v,
                    });
                }
            }
        }
        Ok(())
    }
}

// Serialized with only the valid points (serde has no arrays above 32, and the log should not
// carry 256 unused entries).
impl serde::Serialize for RouteSample {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("RouteSample", 7)?;
        st.serialize_field("header", &self.header)?;
        st.serialize_field("reason", &self.reason)?;
        st.serialize_field("n_points", &self.n_points)?;
        st.serialize_field("points_left_out", &self.points_left_out)?;
        st.serialize_field("replans", &self.replans)?;
        st.serialize_field("length_m", &self.length_m)?;
        st.serialize_field("points", self.points())?;
        st.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{offset_of, size_of};

    /// A layout change here must bump the version in the type name.
    #[test]
    fn the_route_sample_layout_is_pinned() {
        assert_eq!(size_of::<RoutePoint>(), 16);
        assert_eq!(
            size_of::<RouteSample>(),
            80 + 16 + 8 + 16 * MAX_ROUTE_POINTS
        );
        assert_eq!(offset_of!(RouteSample, points), 104);
    }

    #[test]
    fn a_route_with_a_non_finite_point_or_an_unknown_reason_is_refused_naming_the_field() {
        let mut r = RouteSample {
            reason: ROUTE_START,
            n_points: 2,
            ..Default::default()
        };
        r.points[1] = RoutePoint { x_m: 1.0, y_m: 2.0 };
        assert_eq!(r.check(), Ok(()));
        r.points[1].y_m = f64::NAN;
        assert_eq!(r.check().map_err(|e| e.field), Err("points.y_m"));
        r.points[1].y_m = 0.0;
        r.reason = 99;
        assert_eq!(r.check().map_err(|e| e.field), Err("reason"));
        r.reason = ROUTE_NONE;
        r.n_points = 300;
        assert_eq!(r.check().map_err(|e| e.field), Err("n_points"));
    }
}
