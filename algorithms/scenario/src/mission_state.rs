//! What can become of a mission: the planner's verdict, carried as a code in the samples.

/// What the planner thinks of the mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum MissionState {
    Driving = 0,
    GoalReached = 1,
    Stalled = 2,
    Timeout = 3,
    /// The planner refused its input (e.g. a NaN) and commands a stop.
    Fault = 4,
    /// No route leads to the goal (the route variant): the robot stops.
    Unreachable = 5,
}

impl MissionState {
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => Self::Driving,
            1 => Self::GoalReached,
            2 => Self::Stalled,
            3 => Self::Timeout,
            4 => Self::Fault,
            5 => Self::Unreachable,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Driving => "driving",
            Self::GoalReached => "goal_reached",
            Self::Stalled => "stalled",
            Self::Timeout => "timeout",
            Self::Fault => "fault",
            Self::Unreachable => "unreachable",
        }
    }

    pub fn is_final(self) -> bool {
        self != Self::Driving
    }
}
