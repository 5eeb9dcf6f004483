//! The planner's math, as pure functions: from the robot's position to a force and to wheel
//! speeds.
//!
//! - [`field`]: the artificial potential field (Eq. 3-7) and the vortex field (Eq. 8-11);
//! - [`force_limit`]: Eq. 13;
//! - [`controller`]: the trajectory controller (Eq. 12);
//! - [`monitor`]: whether the goal is reached, the robot stalled or the time ran out;
//! - [`escape`]: beyond the paper, the `escape` planner variant (a committed vortex direction
//!   when progress stops, until a Bug2-like leave rule holds).
//!
//! No samples, no transport: the `stages` crate turns a pose sample into a setpoint sample with
//! these functions.

pub mod controller;
pub mod escape;
pub mod field;
pub mod force_limit;
pub mod monitor;
pub mod sensed;

pub use escape::PlannerVariant;

/// The aggregation of scan points a launch file or the CLI names (`clusters` | `sectors`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AggregationChoice {
    #[default]
    Clusters,
    Sectors,
}

impl AggregationChoice {
    pub const ALL: [AggregationChoice; 2] =
        [AggregationChoice::Clusters, AggregationChoice::Sectors];
    /// Sectors of [`AggregationChoice::Sectors`]: 22.5° each, the count the bench measured.
    pub const SECTOR_COUNT: usize = 16;

    pub fn aggregation(self) -> sensed::Aggregation {
        match self {
            AggregationChoice::Clusters => sensed::Aggregation::Clusters,
            AggregationChoice::Sectors => sensed::Aggregation::Sectors {
                count: Self::SECTOR_COUNT,
            },
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            AggregationChoice::Clusters => "clusters",
            AggregationChoice::Sectors => "sectors",
        }
    }

    /// The choice named `name`, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.name() == name)
    }
}
pub use monitor::{MissionMonitor, MissionVerdict};

pub type Vec2 = nalgebra::Vector2<f64>;

/// The planner node's settings: the `[planner]` table of launch.toml (beside the slot keys).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSettings {
    /// The vortex field (Eq. 8-11); experiment 1 switches it off.
    pub vortex: bool,
    /// `"paper"` (the default: the paper's method) or `"escape"` (with the escape from local
    /// minima of [`escape`]).
    pub variant: PlannerVariant,
    /// With `perception = "sensed"`: how scan points become obstacles, `"clusters"` (the
    /// default) or `"sectors"` ([`sensed::Aggregation`]).
    pub aggregation: AggregationChoice,
}

impl PlannerSettings {
    pub const DEFAULT: Self = Self {
        vortex: true,
        variant: PlannerVariant::Paper,
        aggregation: AggregationChoice::Clusters,
    };
}

impl Default for PlannerSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}
