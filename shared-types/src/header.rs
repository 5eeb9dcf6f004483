#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// The points of one cycle that get a CLOCK_MONOTONIC stamp, in pipeline order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(usize)]
pub enum Stamp {
    /// The cycle's telemetry arrived: the last byte decoded (serial-io) or the cycle's end
    /// computed (sim-robot).
    TelemetryArrived = 0,
    TelemetryPublished,
    OdometryReceived,
    OdometryPublished,
    PlannerReceived,
    PlannerPublished,
    LinkReceived,
    /// The setpoint left the host: the frame written to the port, or taken by the simulated robot.
    SetpointApplied,
}

pub const STAMP_COUNT: usize = 8;

impl Stamp {
    pub const ALL: [Stamp; STAMP_COUNT] = [
        Stamp::TelemetryArrived,
        Stamp::TelemetryPublished,
        Stamp::OdometryReceived,
        Stamp::OdometryPublished,
        Stamp::PlannerReceived,
        Stamp::PlannerPublished,
        Stamp::LinkReceived,
        Stamp::SetpointApplied,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Stamp::TelemetryArrived => "telemetry_arrived",
            Stamp::TelemetryPublished => "telemetry_published",
            Stamp::OdometryReceived => "odometry_received",
            Stamp::OdometryPublished => "odometry_published",
            Stamp::PlannerReceived => "planner_received",
            Stamp::PlannerPublished => "planner_published",
            Stamp::LinkReceived => "link_received",
            Stamp::SetpointApplied => "setpoint_applied",
        }
    }
}

/// Nanosecond CLOCK_MONOTONIC stamps of one cycle; 0 means "not reached".
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.Stamps.v1")
)]
pub struct Stamps {
    pub ns: [u64; STAMP_COUNT],
}

impl Stamps {
    pub fn get(&self, stamp: Stamp) -> u64 {
        self.ns[stamp as usize]
    }

    pub fn set(&mut self, stamp: Stamp, ns: u64) {
        self.ns[stamp as usize] = ns;
    }

    /// Nanoseconds from `from` to `to`, if both were stamped and in order.
    pub fn span_ns(&self, from: Stamp, to: Stamp) -> Option<u64> {
        let (a, b) = (self.get(from), self.get(to));
        (a != 0 && b != 0 && b >= a).then(|| b - a)
    }
}

/// Carried first in every sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.Header.v1")
)]
pub struct Header {
    /// The control cycle this sample belongs to (set by the link, copied downstream).
    pub cycle: u64,
    /// Per-publisher sequence number, +1 per sample sent: a gap means a lost sample.
    pub seq: u64,
    pub stamps: Stamps,
}

/// The named spans of a cycle's stamp trail, in pipeline order: each stage's publish, the hops
/// between processes, the compute inside odometry and planner, and last the whole cycle (`e2e`).
pub const SPANS: [(&str, Stamp, Stamp); 8] = [
    (
        "link_publish",
        Stamp::TelemetryArrived,
        Stamp::TelemetryPublished,
    ),
    (
        "hop_link_odometry",
        Stamp::TelemetryPublished,
        Stamp::OdometryReceived,
    ),
    (
        "odometry",
        Stamp::OdometryReceived,
        Stamp::OdometryPublished,
    ),
    (
        "hop_odometry_planner",
        Stamp::OdometryPublished,
        Stamp::PlannerReceived,
    ),
    ("planner", Stamp::PlannerReceived, Stamp::PlannerPublished),
    (
        "hop_planner_link",
        Stamp::PlannerPublished,
        Stamp::LinkReceived,
    ),
    ("link_apply", Stamp::LinkReceived, Stamp::SetpointApplied),
    ("e2e", Stamp::TelemetryArrived, Stamp::SetpointApplied),
];

/// The spans between consecutive stamps (all of [`SPANS`] but the last, `e2e`).
pub const STAGE_SPAN_COUNT: usize = 7;
