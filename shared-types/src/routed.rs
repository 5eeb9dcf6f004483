//! A cycle's pose with the route in force (service `routed_pose`): what the route process
//! (the `[route]` slot) hands the planner each cycle, so that the planner steps on one input
//! (odometry -> route -> planner -> link) and never waits on two.

use crate::{Header, PoseEstimate, RouteSample, SampleError, ScanSample};
#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// One cycle's input to a planner that follows the route process's routes.
///
/// `header` is the pose's (its cycle and stamp trail). `route.replans` counts the routes the
/// route process has planned (0: it could not make its map, a fault); the planner takes
/// `route` as new when that count changes. `route.header.cycle` is the cycle the route was
/// planned at, and `route.reason` is `ROUTE_NONE` (no points) when no path reaches the goal.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.RoutedPose.v1")
)]
pub struct RoutedPose {
    pub header: Header,
    /// The cycle's pose estimate, as odometry published it.
    pub estimate: PoseEstimate,
    /// 1 when `scan` is this cycle's scan (sensed worlds), 0 when none came with the pose.
    pub has_scan: u32,
    /// Room for the alignment of what follows (always 0).
    pub reserved: u32,
    /// The cycle's scan, when `has_scan` is 1 (the sensed planner's obstacles come from it).
    pub scan: ScanSample,
    /// The route in force at this cycle.
    pub route: RouteSample,
}

impl RoutedPose {
    /// The scan of this cycle, if one came with the pose.
    pub fn scan(&self) -> Option<&ScanSample> {
        (self.has_scan != 0).then_some(&self.scan)
    }

    /// Rejects what the pose estimate's and the scan's own checks reject (in that order, so a
    /// planner names the same field as with its inputs taken apart), a `has_scan` other than 0
    /// or 1, and a route [`RouteSample::check`] rejects (unless no route was ever planned).
    pub fn check(&self) -> Result<(), SampleError> {
        self.estimate.check()?;
        if self.has_scan > 1 {
            return Err(SampleError {
                sample: "routed_pose",
                field: "has_scan",
                value: f64::from(self.has_scan),
            });
        }
        if let Some(scan) = self.scan() {
            scan.check()?;
        }
        if self.route.replans > 0 {
            self.route.check()?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{offset_of, size_of};

    /// A layout change here must bump the version in the type name.
    #[test]
    fn the_routed_pose_layout_is_pinned() {
        assert_eq!(offset_of!(RoutedPose, estimate), 80);
        assert_eq!(offset_of!(RoutedPose, has_scan), 224);
        assert_eq!(offset_of!(RoutedPose, scan), 232);
        assert_eq!(offset_of!(RoutedPose, route), 4464);
        assert_eq!(size_of::<RoutedPose>(), 8664);
        assert_eq!(
            size_of::<RoutedPose>(),
            80 + 144 + 8 + size_of::<ScanSample>() + size_of::<RouteSample>()
        );
    }

    #[test]
    fn a_routed_pose_with_a_bad_pose_scan_or_route_is_refused_naming_the_field() {
        let mut r = RoutedPose::default();
        assert_eq!(r.check(), Ok(()), "no route planned yet, no scan");
        r.route.replans = 1;
        assert_eq!(r.check().map_err(|e| e.field), Err("reason"));
        r.route.reason = crate::ROUTE_START;
        assert_eq!(r.check(), Ok(()));
        r.has_scan = 2;
        assert_eq!(r.check().map_err(|e| e.field), Err("has_scan"));
        r.has_scan = 0;
        r.estimate.pose.x_m = f64::NAN;
        assert_eq!(r.check().map_err(|e| e.sample), Err("pose"));
    }
}
