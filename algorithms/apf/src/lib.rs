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
    /// `"paper"` (the default: the paper's method), `"escape"` (with the escape from local
    /// minima of [`escape`]) or `"route"` (following a global route: [`RouteParams`]).
    pub variant: PlannerVariant,
    /// With `perception = "sensed"`: how scan points become obstacles, `"clusters"` (the
    /// default) or `"sectors"` ([`sensed::Aggregation`]).
    pub aggregation: AggregationChoice,
    /// The route variant's settings (`[planner.route]`); unused by the others.
    pub route: RouteParams,
}

impl PlannerSettings {
    /// Refuses settings the planner cannot run with for this scenario: the route variant's
    /// values out of bounds (on a known world it plans on the scenario's shapes, on a sensed
    /// one on the map it builds from the scans).
    pub fn check(&self, _perception: scenario::Perception) -> Result<(), String> {
        if self.variant != PlannerVariant::Route {
            return Ok(());
        }
        self.route.check()
    }

    pub const DEFAULT: Self = Self {
        vortex: true,
        variant: PlannerVariant::Paper,
        aggregation: AggregationChoice::Clusters,
        route: RouteParams::DEFAULT,
    };
}

/// How the route variant plans and follows its route (`[planner.route]` in launch.toml).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RouteParams {
    /// Clearance the route keeps beyond the body's radius where it can: odometry's estimate
    /// drifts from the truth, and where the sweep's route runs touched an obstacle with 0.10 m
    /// the estimate was 0.07-0.14 m off and believed 0.04-0.12 m of room was left. With 0.20
    /// no run of the 1,000 default fields collides. Narrower passages are still used, at a
    /// cost.
    pub margin_m: f64,
    /// How far along the route the carrot runs ahead of the robot.
    pub lookahead_m: f64,
    /// The side of the route grid's cells.
    pub resolution_m: f64,
    /// How far from the body's surface an obstacle repels (rho_0 of Eq. 4 for this variant,
    /// when smaller than the scenario's). The route already keeps the body clear; the field is
    /// the safety layer for drift and swing, and Table 1's 1 m summed over a cluttered field
    /// would push the robot off the route it was given.
    pub repulsion_range_m: f64,
    /// How far the robot may stray from its route before the route is planned again from
    /// where it is.
    pub off_route_m: f64,
    /// In a sensed world: how far beyond the box of the start and the goal the map built from
    /// the scans reaches (the planner is told nothing of the world's extent; a route must find
    /// its way round within it).
    pub map_border_m: f64,
}

impl RouteParams {
    pub const DEFAULT: Self = Self {
        margin_m: 0.20,
        lookahead_m: 0.40,
        resolution_m: 0.02,
        repulsion_range_m: 0.25,
        off_route_m: 0.3,
        map_border_m: 2.0,
    };

    /// Refuses values the route cannot work with, naming the key and its bounds.
    pub fn check(&self) -> Result<(), String> {
        let within = |key: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(format!(
                    "planner.route.{key} = {v}: must be within [{lo}, {hi}]"
                ))
            }
        };
        within("margin_m", self.margin_m, 0.0, 1.0)?;
        within("lookahead_m", self.lookahead_m, 0.05, 5.0)?;
        within("resolution_m", self.resolution_m, 0.005, 0.5)?;
        within("repulsion_range_m", self.repulsion_range_m, 0.02, 5.0)?;
        within("off_route_m", self.off_route_m, 0.05, 5.0)?;
        within("map_border_m", self.map_border_m, 0.0, 20.0)
    }
}

impl Default for RouteParams {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl Default for PlannerSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}
