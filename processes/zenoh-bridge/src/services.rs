//! Which services cross, in which direction: a service is taken from Zenoh exactly when the
//! slot that produces it is configured as remote, and put on Zenoh otherwise.

use shared_types::services;

/// A slot whose process may run on the other host.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RemoteSlot {
    Link,
    Odometry,
    Planner,
}

/// The services of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Service {
    Telemetry,
    Pose,
    Setpoint,
    CycleReport,
    Command,
}

impl Service {
    pub const ALL: [Service; 5] = [
        Service::Telemetry,
        Service::Pose,
        Service::Setpoint,
        Service::CycleReport,
        Service::Command,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    /// The iceoryx2 service name (`apfnav/telemetry`).
    pub fn iceoryx2_name(self) -> &'static str {
        match self {
            Self::Telemetry => services::TELEMETRY,
            Self::Pose => services::POSE,
            Self::Setpoint => services::SETPOINT,
            Self::CycleReport => services::CYCLE_REPORT,
            Self::Command => services::COMMAND,
        }
    }

    pub fn of_iceoryx2_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.iceoryx2_name() == name)
    }

    /// The last chunk of the Zenoh key (`<prefix>/telemetry`).
    pub fn key_suffix(self) -> &'static str {
        match self {
            Self::Telemetry => "telemetry",
            Self::Pose => "pose",
            Self::Setpoint => "setpoint",
            Self::CycleReport => "cycle_report",
            Self::Command => "command",
        }
    }

    /// The sample's versioned type name, the same as its iceoryx2 `type_name`: the schema of
    /// the Zenoh encoding (`application/octet-stream;apfnav.Telemetry.v3`).
    pub fn schema(self) -> &'static str {
        match self {
            Self::Telemetry => "apfnav.Telemetry.v3",
            Self::Pose => "apfnav.PoseEstimate.v2",
            Self::Setpoint => "apfnav.SetpointSample.v1",
            Self::CycleReport => "apfnav.CycleReport.v1",
            Self::Command => "apfnav.Command.v1",
        }
    }

    /// The Zenoh encoding of the service's samples: raw bytes with the type name as schema.
    #[cfg(feature = "transport")]
    pub fn encoding(self) -> zenoh::bytes::Encoding {
        octet_stream(self.schema())
    }

    /// The slot whose process publishes the service; `None` for the launcher's commands, which
    /// never come from another host.
    pub fn producer(self) -> Option<RemoteSlot> {
        match self {
            Self::Telemetry | Self::CycleReport => Some(RemoteSlot::Link),
            Self::Pose => Some(RemoteSlot::Odometry),
            Self::Setpoint => Some(RemoteSlot::Planner),
            Self::Command => None,
        }
    }

    /// Taken from Zenoh (its producer is remote) rather than put on it.
    pub fn is_inbound(self, remote: &[RemoteSlot]) -> bool {
        self.producer().is_some_and(|p| remote.contains(&p))
    }

    pub fn key(self, prefix: &str) -> String {
        format!("{prefix}/{}", self.key_suffix())
    }
}

/// The schema (type name) of a goal request on `<key_prefix>/goal`.
pub const GOAL_SCHEMA: &str = "apfnav.GoalSample.v1";
/// The schema (type name) of a goal state on `<key_prefix>/goal_status`.
pub const GOAL_STATUS_SCHEMA: &str = "apfnav.GoalStatusSample.v2";

/// The schema (type name) of the route variant's route on `<key_prefix>/route`.
pub const ROUTE_SCHEMA: &str = "apfnav.RouteSample.v1";
/// The schema (type name) of the route variant's map on `<key_prefix>/map`.
pub const MAP_SCHEMA: &str = "apfnav.MapSample.v1";

/// Where this host's bridge puts the route its planner follows (put only, never taken).
pub fn route_key(prefix: &str) -> String {
    format!("{prefix}/route")
}

/// Where this host's bridge puts the map its planner's route is planned on.
pub fn map_key(prefix: &str) -> String {
    format!("{prefix}/map")
}

/// Where a peer sends goal requests to this host's run.
pub fn goal_key(prefix: &str) -> String {
    format!("{prefix}/goal")
}

/// Where this host's bridge puts every goal state of its run.
pub fn goal_status_key(prefix: &str) -> String {
    format!("{prefix}/goal_status")
}

/// Raw bytes with a type name as the schema (`application/octet-stream;apfnav.GoalSample.v1`).
#[cfg(feature = "transport")]
pub fn octet_stream(schema: &'static str) -> zenoh::bytes::Encoding {
    zenoh::bytes::Encoding::APPLICATION_OCTET_STREAM.with_schema(schema)
}

/// The liveliness token a bridge declares under its own prefix once its subscribers are
/// declared: the other host waits for it before it publishes into the run.
pub fn alive_key(prefix: &str) -> String {
    format!("{prefix}/bridge_alive")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_remote_planner_lets_in_setpoints_only_and_the_commands_never() {
        let inbound = |remote: &[RemoteSlot]| -> Vec<Service> {
            Service::ALL
                .into_iter()
                .filter(|s| s.is_inbound(remote))
                .collect()
        };
        assert_eq!(inbound(&[]), vec![]);
        assert_eq!(inbound(&[RemoteSlot::Planner]), vec![Service::Setpoint]);
        assert_eq!(
            inbound(&[RemoteSlot::Link, RemoteSlot::Odometry]),
            vec![Service::Telemetry, Service::Pose, Service::CycleReport]
        );
        let all = [RemoteSlot::Link, RemoteSlot::Odometry, RemoteSlot::Planner];
        assert!(!inbound(&all).contains(&Service::Command));
        for s in Service::ALL {
            assert_eq!(Service::of_iceoryx2_name(s.iceoryx2_name()), Some(s));
            assert_eq!(s.key("apfnav/x"), format!("apfnav/x/{}", s.key_suffix()));
        }
    }
}
