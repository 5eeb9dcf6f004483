//! Goals at run time: what a person or a program asks the mission to reach (service `goal`),
//! and what became of each request (service `goal_status`).
//!
//! Any process may publish a [`GoalSample`] (the command line, the Foxglove and Zenoh bridges,
//! the scenario's waypoints); the mission owner answers every one with [`GoalStatusSample`]s,
//! from `accepted` or `refused` to a final outcome. A goal is identified by `(source, id)`.

use crate::Header;
#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// Who asked for a goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum GoalSource {
    /// The scenario's `[goal]` or one of its `[[waypoints]]`.
    Scenario = 0,
    /// `apf-nav goal` on this machine.
    CommandLine = 1,
    /// A Foxglove client, through the bridge (`/goal_pose`).
    Foxglove = 2,
    /// A Zenoh peer, through the bridge (`<key_prefix>/goal`).
    Zenoh = 3,
}

impl GoalSource {
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => Self::Scenario,
            1 => Self::CommandLine,
            2 => Self::Foxglove,
            3 => Self::Zenoh,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Scenario => "scenario",
            Self::CommandLine => "command_line",
            Self::Foxglove => "foxglove",
            Self::Zenoh => "zenoh",
        }
    }
}

/// What a goal request asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum GoalMode {
    /// Drop the current goal and every queued one, and go here now (preemption).
    Replace = 0,
    /// Go here after the goals already queued.
    Append = 1,
}

impl GoalMode {
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => Self::Replace,
            1 => Self::Append,
            _ => return None,
        })
    }
}

/// A goal request: service `goal`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.GoalSample.v1")
)]
pub struct GoalSample {
    pub header: Header,
    /// Chosen by the source, unique among its own requests (0 is never used).
    pub id: u64,
    /// [`GoalSource`] as u32.
    pub source: u32,
    /// [`GoalMode`] as u32.
    pub mode: u32,
    /// The goal in the world frame.
    pub x_m: f64,
    pub y_m: f64,
    /// The heading to end at; used only when `has_heading` is 1. The paper's mission has no
    /// final heading, so a planner may accept it and report it as not enforced.
    pub heading_rad: f64,
    pub has_heading: u32,
    pub _pad: u32,
    /// Reached when the robot is this close; 0 means the scenario's precision radius.
    pub precision_m: f64,
}

/// What became of a goal request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum GoalState {
    /// Valid, and queued behind others.
    Queued = 0,
    /// The one being driven to.
    Active = 1,
    Reached = 2,
    /// A later `Replace` request took its place.
    Preempted = 3,
    /// Never driven to: see the reason.
    Refused = 4,
    /// No route leads to it (the route layer): the robot stopped.
    Unreachable = 5,
    Stalled = 6,
    Timeout = 7,
}

impl GoalState {
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => Self::Queued,
            1 => Self::Active,
            2 => Self::Reached,
            3 => Self::Preempted,
            4 => Self::Refused,
            5 => Self::Unreachable,
            6 => Self::Stalled,
            7 => Self::Timeout,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Active => "active",
            Self::Reached => "reached",
            Self::Preempted => "preempted",
            Self::Refused => "refused",
            Self::Unreachable => "unreachable",
            Self::Stalled => "stalled",
            Self::Timeout => "timeout",
        }
    }

    /// Whether nothing more will happen to the goal.
    pub fn is_final(self) -> bool {
        !matches!(self, Self::Queued | Self::Active)
    }
}

/// Why a goal was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum GoalRefusal {
    /// Not refused.
    None = 0,
    /// A coordinate, the heading or the precision is NaN or infinite.
    NotFinite = 1,
    /// Outside the world's bounds.
    OutOfBounds = 2,
    /// Inside (or within the body radius of) a known obstacle.
    InsideObstacle = 3,
    /// The precision radius is negative or larger than the world allows.
    BadPrecision = 4,
    /// Run-time goals are off (`accept_goals = false`) where it came in.
    NotAccepted = 5,
    /// The queue is full.
    QueueFull = 6,
    /// The run is ending (stopped, faulted or out of time).
    RunEnding = 7,
    /// An unknown source or mode code.
    Malformed = 8,
}

impl GoalRefusal {
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => Self::None,
            1 => Self::NotFinite,
            2 => Self::OutOfBounds,
            3 => Self::InsideObstacle,
            4 => Self::BadPrecision,
            5 => Self::NotAccepted,
            6 => Self::QueueFull,
            7 => Self::RunEnding,
            8 => Self::Malformed,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::NotFinite => "not_finite",
            Self::OutOfBounds => "out_of_bounds",
            Self::InsideObstacle => "inside_obstacle",
            Self::BadPrecision => "bad_precision",
            Self::NotAccepted => "not_accepted",
            Self::QueueFull => "queue_full",
            Self::RunEnding => "run_ending",
            Self::Malformed => "malformed",
        }
    }
}

/// One change in a goal's life: service `goal_status`. Published when a request is queued,
/// refused, becomes active and ends; the last one for a goal has a final `state`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.GoalStatusSample.v1")
)]
pub struct GoalStatusSample {
    /// `header.cycle` is the cycle at which the state changed.
    pub header: Header,
    pub id: u64,
    /// [`GoalSource`] as u32 (the request's, echoed).
    pub source: u32,
    /// [`GoalState`] as u32.
    pub state: u32,
    /// [`GoalRefusal`] as u32; 0 unless refused.
    pub refusal: u32,
    pub _pad: u32,
    pub x_m: f64,
    pub y_m: f64,
    /// The robot's estimated distance to the goal when the state changed (negative: unknown).
    pub estimated_error_m: f64,
}

impl GoalSample {
    /// What is wrong with the request itself, before any world is consulted (the mission owner
    /// adds the bounds and the obstacles): unknown codes, a non-finite number, a negative
    /// precision. [`GoalRefusal::None`] when nothing is.
    pub fn refusal(&self) -> GoalRefusal {
        if GoalSource::from_u32(self.source).is_none()
            || GoalMode::from_u32(self.mode).is_none()
            || self.has_heading > 1
            || self.id == 0
        {
            return GoalRefusal::Malformed;
        }
        let heading_finite = self.has_heading == 0 || self.heading_rad.is_finite();
        let finite = self.x_m.is_finite()
            && self.y_m.is_finite()
            && heading_finite
            && self.precision_m.is_finite();
        if !finite {
            return GoalRefusal::NotFinite;
        }
        if self.precision_m < 0.0 {
            return GoalRefusal::BadPrecision;
        }
        GoalRefusal::None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn goal() -> GoalSample {
        GoalSample {
            id: 7,
            source: GoalSource::CommandLine as u32,
            mode: GoalMode::Replace as u32,
            x_m: 1.0,
            y_m: 2.0,
            ..GoalSample::default()
        }
    }

    #[test]
    fn a_request_is_refused_for_what_is_wrong_with_it() {
        assert_eq!(goal().refusal(), GoalRefusal::None);
        let nan = GoalSample {
            y_m: f64::NAN,
            ..goal()
        };
        assert_eq!(nan.refusal(), GoalRefusal::NotFinite);
        let bad_heading = GoalSample {
            has_heading: 1,
            heading_rad: f64::INFINITY,
            ..goal()
        };
        assert_eq!(bad_heading.refusal(), GoalRefusal::NotFinite);
        // An unused heading may hold anything.
        let unused_heading = GoalSample {
            heading_rad: f64::NAN,
            ..goal()
        };
        assert_eq!(unused_heading.refusal(), GoalRefusal::None);
        let negative = GoalSample {
            precision_m: -0.1,
            ..goal()
        };
        assert_eq!(negative.refusal(), GoalRefusal::BadPrecision);
        for bad in [
            GoalSample {
                source: 9,
                ..goal()
            },
            GoalSample { mode: 2, ..goal() },
            GoalSample { id: 0, ..goal() },
            GoalSample {
                has_heading: 2,
                ..goal()
            },
        ] {
            assert_eq!(bad.refusal(), GoalRefusal::Malformed, "{bad:?}");
        }
    }

    #[test]
    fn every_code_reads_back() {
        for v in 0..8 {
            let s = GoalState::from_u32(v).expect("state");
            assert_eq!(s as u32, v);
            assert_eq!(s.is_final(), v >= 2, "{}", s.name());
        }
        assert!(GoalState::from_u32(8).is_none());
        for v in 0..9 {
            assert_eq!(GoalRefusal::from_u32(v).expect("refusal") as u32, v);
        }
        for v in 0..4 {
            assert_eq!(GoalSource::from_u32(v).expect("source") as u32, v);
        }
    }
}
