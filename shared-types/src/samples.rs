use crate::Header;
#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;
use kinematics::{Pose2, WheelSpeeds};
use scenario::MissionState;

/// Room for the PI periods of one cycle (the paper has 13).
pub const MAX_PI_PERIODS: usize = 16;

/// Telemetry status bits.
pub const STATUS_WATCHDOG: u32 = 1 << 0;
pub const STATUS_FAULT: u32 = 1 << 1;
pub const STATUS_STOPPED: u32 = 1 << 2;
/// The telemetry comes from a simulated robot and `true_pose` is meaningful.
pub const STATUS_SIMULATED: u32 = 1 << 3;
/// The robot has collided with an obstacle (set by the simulated robot from the cycle of the
/// collision on; the robot is held there). `true_pose` is then where it touched.
pub const STATUS_COLLISION: u32 = 1 << 4;
/// The microcontroller stalled before this cycle (set by the link): its clock (`tick_ms`)
/// stepped further than the cycles it reported, or its cycle counter counted cycles for which
/// it sent no Telemetry. Either way the wheels turned on at the last command for longer than
/// the cycles say, so odometry measures that time from the counts alone (docs/protocol.md
/// section 5.5).
pub const STATUS_STALL: u32 = 1 << 5;

/// Odometry's own marks on a pose, in `PoseEstimate::link_status` above the telemetry's bits.
/// The cycle's count deltas (or its clock step) were more than its PI periods and lag can
/// explain: the pose integrates the counts, but when in the cycle the wheels turned is not
/// known, so the path between the two poses is a guess (the pose is degraded).
pub const POSE_FROM_COUNTS: u32 = 1 << 8;
/// The counts could not be used (travel no wheel can turn in the time): the cycle's travel
/// beyond its periods is an estimate from the setpoints, and may be wrong (degraded).
pub const POSE_UNCOUNTED: u32 = 1 << 9;
/// Either degraded mark.
pub const POSE_DEGRADED: u32 = POSE_FROM_COUNTS | POSE_UNCOUNTED;

/// Right and left wheel angular speeds.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.WheelPair.v1")
)]
pub struct WheelPair {
    pub right_rad_s: f64,
    pub left_rad_s: f64,
}

impl From<WheelSpeeds> for WheelPair {
    fn from(w: WheelSpeeds) -> Self {
        Self {
            right_rad_s: w.right_rad_s,
            left_rad_s: w.left_rad_s,
        }
    }
}

impl From<WheelPair> for WheelSpeeds {
    fn from(w: WheelPair) -> Self {
        WheelSpeeds::new(w.right_rad_s, w.left_rad_s)
    }
}

/// A planar pose.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.PoseSample.v1")
)]
pub struct PoseSample {
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
}

impl From<Pose2> for PoseSample {
    fn from(p: Pose2) -> Self {
        Self {
            x_m: p.x_m,
            y_m: p.y_m,
            theta_rad: p.theta_rad,
        }
    }
}

impl From<PoseSample> for Pose2 {
    fn from(p: PoseSample) -> Self {
        Pose2::new(p.x_m, p.y_m, p.theta_rad)
    }
}

/// One cycle of the robot, as reported by the link (serial-io or sim-robot): service `telemetry`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.Telemetry.v3")
)]
pub struct Telemetry {
    pub header: Header,
    /// How many entries of `measured` are valid.
    pub n_periods: u32,
    /// STATUS_* bits.
    pub status: u32,
    pub pi_period_s: f64,
    /// The part of the cycle not covered by PI periods (T_lag1 + T_lag2, Section 5.1).
    pub lag_s: f64,
    /// Measured wheel speeds of each PI period of the cycle.
    pub measured: [WheelPair; MAX_PI_PERIODS],
    /// The setpoints that were in force during this cycle.
    pub setpoint_in_force: WheelPair,
    /// The setpoints that will be in force during the next cycle (what the prediction uses).
    pub setpoint_next: WheelPair,
    /// Sequence number of the last setpoint sample the link took.
    pub last_setpoint_seq: u64,
    /// The right wheel's cumulative encoder count, read at the end of the cycle's last PI period
    /// (docs/protocol.md section 5.5): a wrapping i32, positive forward; take differences with
    /// `wrapping_sub`. Meaningful when `counts_per_wheel_rev` > 0.
    pub count_right: i32,
    /// The left wheel's cumulative encoder count, as `count_right`.
    pub count_left: i32,
    /// The microcontroller's own cycle counter (wrapping u32): +1 per cycle whether or not that
    /// cycle's telemetry reached the host, so a jump of k > 1 means k - 1 cycles are missing.
    /// Meaningful when `counts_per_wheel_rev` > 0.
    pub mcu_cycle: u32,
    /// Encoder counts per wheel revolution (576 here); 0 when the link reports no counts
    /// (recordings made before Telemetry.v2, external links that leave them out): odometry then
    /// closes no gaps.
    pub counts_per_wheel_rev: u32,
    /// The simulated robot's true pose at the end of the cycle (meaningful with STATUS_SIMULATED).
    pub true_pose: PoseSample,
    /// The simulated robot's smallest clearance over the path it drove in this cycle: the
    /// distance from its centre to the nearest obstacle surface, over every integration step's
    /// segment (not only at the cycle's end). Meaningful with STATUS_SIMULATED;
    /// [`NO_CLEARANCE_M`] when nothing was measured (no obstacle, a real robot, recordings made
    /// before Telemetry.v3).
    #[serde(default = "no_clearance_m")]
    pub true_min_clearance_m: f64,
}

/// `Telemetry::true_min_clearance_m` when there is nothing to measure it to: the largest
/// finite number (JSON has no infinity), read as "no obstacle near".
pub const NO_CLEARANCE_M: f64 = f64::MAX;

fn no_clearance_m() -> f64 {
    NO_CLEARANCE_M
}

impl Default for Telemetry {
    fn default() -> Self {
        Self {
            header: Header::default(),
            n_periods: 0,
            status: 0,
            pi_period_s: 0.0,
            lag_s: 0.0,
            measured: [WheelPair::default(); MAX_PI_PERIODS],
            setpoint_in_force: WheelPair::default(),
            setpoint_next: WheelPair::default(),
            last_setpoint_seq: 0,
            count_right: 0,
            count_left: 0,
            mcu_cycle: 0,
            counts_per_wheel_rev: 0,
            true_pose: PoseSample::default(),
            true_min_clearance_m: NO_CLEARANCE_M,
        }
    }
}

/// The odometry estimate after a cycle: service `pose`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.PoseEstimate.v2")
)]
pub struct PoseEstimate {
    pub header: Header,
    /// Odometry pose at the end of the cycle.
    pub pose: PoseSample,
    /// The pose one cycle ahead under the next setpoints (Section 5.1).
    pub predicted: PoseSample,
    /// 1 when `predicted` should be the planner's input, 0 when prediction is off.
    pub use_predicted: u32,
    /// Telemetry status bits passed through (bits 0-7, `STATUS_*`), and odometry's marks on
    /// this pose (bits 8-15, `POSE_*`: the pose is degraded).
    pub link_status: u32,
    /// How many missed cycles (lost telemetry frames) this estimate bridged from the encoder
    /// counts before integrating the cycle itself; 0 normally.
    pub bridged_cycles: u32,
}

/// The planner's output: service `setpoint`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.SetpointSample.v1")
)]
pub struct SetpointSample {
    pub header: Header,
    pub wheels: WheelPair,
    /// The limited force (Eq. 13) the setpoints were computed from.
    pub force_x: f64,
    pub force_y: f64,
    /// The pose the planner used as input.
    pub input_pose: PoseSample,
    /// Negative when unknown (a refused input).
    pub distance_to_goal_m: f64,
    /// MissionState as u32.
    pub state: u32,
    /// 1 when the vortex field (Eq. 10) shaped the force this cycle.
    pub vortex_active: u32,
}

impl SetpointSample {
    pub fn mission_state(&self) -> Option<MissionState> {
        MissionState::from_u32(self.state)
    }
}

/// Sent by the link when it took a setpoint: service `cycle_report`. Its header carries the
/// complete stamp trail of the cycle.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.CycleReport.v1")
)]
pub struct CycleReport {
    pub header: Header,
    pub setpoint_seq: u64,
    /// Wire time of the cycle's frames at the configured baud (0 for the simulated robot).
    pub wire_time_ns: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum CommandKind {
    /// Stop the wheels now and ignore setpoints until the end of the run.
    Stop = 1,
}

/// From the launcher to every process: service `command`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.Command.v1")
)]
pub struct Command {
    pub header: Header,
    pub kind: u32,
}

/// Most beams one scan sample carries (the simulated scanner's `world::MAX_BEAMS`; `stages`
/// asserts they agree). The sample is 4,232 bytes whatever the beam count: a scanner with more
/// beams must be configured down to this (the scenario's validation refuses more).
pub const MAX_SCAN_BEAMS: usize = 1024;

/// The range of a beam that met nothing within `range_max_m`. Finite so that every sample is
/// NaN- and infinity-free (and JSON-encodable); any range above `range_max_m` reads as "no
/// return", this is the one value written.
pub const SCAN_NO_RETURN: f32 = f32::MAX;

/// One scan of the range sensor: service `scan`. Beam `i` points at `angle_min_rad + i *
/// angle_increment_rad` in the robot frame (x forward along the heading, y to the left,
/// angles counter-clockwise from x; the scanner sits at the robot's centre), and its range is
/// `ranges_m[i]` in metres, or [`SCAN_NO_RETURN`]. Only the first `n_beams` entries are valid.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.ScanSample.v1")
)]
pub struct ScanSample {
    /// The cycle of the telemetry whose sample time the scan was taken at, and its stamps.
    pub header: Header,
    /// The pose the scan was taken from, in the world frame, when the sensor knows it: the
    /// simulated scanner fills the true pose at the cycle's sample time. A planner puts the
    /// points into the world with its own pose estimate of the same time, never with this.
    pub pose: PoseSample,
    pub angle_min_rad: f32,
    pub angle_increment_rad: f32,
    pub range_max_m: f32,
    /// Valid entries of `ranges_m`, at most [`MAX_SCAN_BEAMS`].
    pub n_beams: u32,
    /// CLOCK_MONOTONIC ns when the sensor took the cycle's telemetry and when it published
    /// the scan (0: not stamped). The cycle's stamp trail (`header.stamps`, the telemetry's)
    /// has no sensor points, so the sensor's own are here; the launcher's latency table reads
    /// them (`sensor`, `hop_link_sensor`).
    pub sensor_received_ns: u64,
    pub sensor_published_ns: u64,
    pub ranges_m: [f32; MAX_SCAN_BEAMS],
}

impl Default for ScanSample {
    fn default() -> Self {
        Self {
            header: Header::default(),
            pose: PoseSample::default(),
            angle_min_rad: 0.0,
            angle_increment_rad: 0.0,
            range_max_m: 0.0,
            n_beams: 0,
            sensor_received_ns: 0,
            sensor_published_ns: 0,
            ranges_m: [SCAN_NO_RETURN; MAX_SCAN_BEAMS],
        }
    }
}

impl ScanSample {
    /// The valid ranges, in beam order.
    pub fn ranges(&self) -> &[f32] {
        &self.ranges_m[..(self.n_beams as usize).min(MAX_SCAN_BEAMS)]
    }

    /// Beam `i`'s angle in the robot frame.
    pub fn beam_angle_rad(&self, i: usize) -> f64 {
        f64::from(self.angle_min_rad) + i as f64 * f64::from(self.angle_increment_rad)
    }

    /// Whether a range is a return (not [`SCAN_NO_RETURN`] or anything else beyond range).
    pub fn is_return(&self, range_m: f32) -> bool {
        range_m <= self.range_max_m
    }
}

// Serialized with only the valid ranges (serde has no arrays above 32, and the log should not
// carry a thousand unused entries).
impl serde::Serialize for ScanSample {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("ScanSample", 9)?;
        st.serialize_field("header", &self.header)?;
        st.serialize_field("pose", &self.pose)?;
        st.serialize_field("angle_min_rad", &self.angle_min_rad)?;
        st.serialize_field("angle_increment_rad", &self.angle_increment_rad)?;
        st.serialize_field("range_max_m", &self.range_max_m)?;
        st.serialize_field("n_beams", &self.n_beams)?;
        st.serialize_field("sensor_received_ns", &self.sensor_received_ns)?;
        st.serialize_field("sensor_published_ns", &self.sensor_published_ns)?;
        st.serialize_field("ranges_m", self.ranges())?;
        st.end()
    }
}

/// What the transport needs of a sample: iceoryx2's `ZeroCopySend` when the `iceoryx2` feature
/// is on (the runtime turns it on), nothing otherwise, so that pure crates and the in-process
/// simulation use the samples without compiling iceoryx2.
#[cfg(feature = "iceoryx2")]
pub trait Transportable: ZeroCopySend {}
#[cfg(feature = "iceoryx2")]
impl<T: ZeroCopySend> Transportable for T {}
/// See the `iceoryx2` variant.
#[cfg(not(feature = "iceoryx2"))]
pub trait Transportable {}
#[cfg(not(feature = "iceoryx2"))]
impl<T> Transportable for T {}

/// Every sample type: plain data with a [`Header`] first.
pub trait Sample: Copy + Default + core::fmt::Debug + Transportable + 'static {
    /// The service this sample travels on.
    const SERVICE: &'static str;
    fn header(&self) -> &Header;
    fn header_mut(&mut self) -> &mut Header;
}

macro_rules! sample {
    ($t:ty, $service:expr) => {
        impl Sample for $t {
            const SERVICE: &'static str = $service;
            fn header(&self) -> &Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }
        }
    };
}

sample!(Telemetry, crate::services::TELEMETRY);
sample!(PoseEstimate, crate::services::POSE);
sample!(SetpointSample, crate::services::SETPOINT);
sample!(CycleReport, crate::services::CYCLE_REPORT);
sample!(Command, crate::services::COMMAND);
sample!(ScanSample, crate::services::SCAN);
sample!(crate::RouteSample, crate::services::ROUTE);
sample!(crate::MapSample, crate::services::MAP);
sample!(crate::RoutedPose, crate::services::ROUTED_POSE);
sample!(crate::GoalSample, crate::services::GOAL);
sample!(crate::GoalStatusSample, crate::services::GOAL_STATUS);

#[cfg(test)]
mod layout {
    use super::*;
    use core::mem::{align_of, offset_of, size_of};

    /// The sizes of the versioned samples: a change here must bump the version in the type
    /// name (`apfnav.Telemetry.v3`, `apfnav.PoseEstimate.v2`).
    #[test]
    fn sample_layouts_are_pinned() {
        assert_eq!(size_of::<Header>(), 80);
        assert_eq!(size_of::<Telemetry>(), 448);
        assert_eq!(offset_of!(Telemetry, count_right), 400);
        assert_eq!(offset_of!(Telemetry, true_pose), 416);
        assert_eq!(offset_of!(Telemetry, true_min_clearance_m), 440);
        assert_eq!(size_of::<PoseEstimate>(), 144);
        assert_eq!(offset_of!(PoseEstimate, bridged_cycles), 136);
        assert_eq!(align_of::<Telemetry>(), 8);
        assert_eq!(size_of::<ScanSample>(), 4232);
        assert_eq!(offset_of!(ScanSample, ranges_m), 136);
        assert_eq!(size_of::<crate::GoalSample>(), 136);
        assert_eq!(size_of::<crate::GoalStatusSample>(), 136);
        assert_eq!(offset_of!(crate::GoalStatusSample, precision_m), 128);
    }
}
