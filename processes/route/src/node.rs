//! The route process: the route variant's map and replans out of the planner, in a process of
//! its own. Each cycle it takes odometry's pose (and, in sensed worlds, the cycle's scan, paired
//! as the sensed planner pairs it), replans when due, and publishes the pose with the route in
//! force on `routed_pose`, which the planner steps on; a new route also goes out on `route`,
//! after the cycle's sample, off the planner's path. A goal the planner makes active (its goal
//! status) is routed to before the next pose.

use clap::Parser;
use runtime::{
    Bus, CommonArgs, Input, MapPort, Output, PlannerSection, RuntimeError, ScanArgs, Settings,
    StepHook,
};
use scenario::Scenario;
use shared_types::{GoalState, GoalStatusSample, RouteSample};
use stages::{PlannerConfig, RouteStage};
use std::ffi::OsString;

#[derive(Debug, Parser)]
#[command(
    name = "route",
    about = "Route process: plans the route on the map and hands it to the planner with each pose"
)]
pub struct Args {
    /// The `[planner]` table of the launch file: the route is planned with its `route` settings
    /// (`planner.route.*`), the ones the in-planner route variant uses.
    #[command(flatten)]
    pub settings: Settings<PlannerSection>,
    #[command(flatten)]
    pub common: CommonArgs,
    #[command(flatten)]
    pub scan: ScanArgs,
}

/// What the route process counted, in its facts beside the stage's counters.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct RouteCounters {
    /// Routes published on `route` (the first, and one per replan).
    pub routes_published: u64,
    /// Routes planned, the first included.
    pub replans: u32,
    /// Routes longer than a sample carries: the planner followed their first points and goal.
    pub routes_truncated: u32,
    /// Goals the planner made active after the first, each routed to.
    pub goals_routed: u64,
    /// Maps published on `map` (the first cycle's, then when the map changed, at most every
    /// [`runtime::MAP_EVERY_CYCLES`]).
    pub maps_published: u64,
}

/// Goal statuses waiting between two poses (the planner publishes a few per goal change).
const STATUS_BUFFER: usize = 16;

/// The route process's own ports: the planner's goal statuses, taken between cycles (a status
/// wakes the process; a goal made active is routed to before the next pose comes), and each
/// new route on `route` and the map on `map` after the cycle's sample.
pub struct RoutePort {
    statuses: Input<GoalStatusSample>,
    out: Output<RouteSample>,
    map: MapPort,
    counters: RouteCounters,
}

impl RoutePort {
    fn open(bus: &Bus) -> Result<Self, RuntimeError> {
        Ok(Self {
            statuses: bus.input(STATUS_BUFFER)?,
            out: bus.output()?,
            map: MapPort::open(bus)?,
            counters: RouteCounters::default(),
        })
    }
}

impl StepHook<RouteStage> for RoutePort {
    type Counters = RouteCounters;

    fn beside(&self) -> Option<&runtime::Listener> {
        Some(self.statuses.listener())
    }

    fn between_cycles(&mut self, stage: &mut RouteStage) -> Result<(), RuntimeError> {
        while let Some(status) = self.statuses.try_take()? {
            if status.state == GoalState::Active as u32 {
                let goal = world::Point2::new(status.x_m, status.y_m);
                if stage.new_goal(status.header.cycle, goal) {
                    self.counters.goals_routed += 1;
                }
            }
        }
        Ok(())
    }

    fn after_step(&mut self, stage: &mut RouteStage) -> Result<(), RuntimeError> {
        if let Some(route) = stage.take_new_route() {
            self.out.publish(route)?;
            self.counters.routes_published += 1;
        }
        self.map
            .after_step(Some(stage.memory()), stage.last_cycle())?;
        self.counters.maps_published = self.map.published();
        let c = stage.counters();
        self.counters.replans = c.replans;
        self.counters.routes_truncated = c.routes_truncated;
        Ok(())
    }

    fn counters(&self) -> RouteCounters {
        self.counters
    }
}

pub fn main_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("route", args, |args: Args| {
        let (scenario, _) = Scenario::load(&args.common.scenario)?;
        let cycle_s = args.common.cycle.as_secs_f64();
        args.settings.check(scenario.perception)?;
        let config = PlannerConfig {
            variant: apf::PlannerVariant::Route,
            ..PlannerConfig::from_settings(
                &scenario,
                &args.settings,
                cycle_s,
                args.scan.max_scan_age_cycles,
            )
        };
        let mut stage = RouteStage::new(&config, &scenario);
        let memory = stage.memory();
        if let Some(failure) = memory.failure() {
            runtime::say!("route: no route: {failure}");
        } else {
            let map = if config.sensed.is_some() {
                "the map from the scans (unknown cells free until seen; replanned as they are)"
            } else {
                "the known world"
            };
            runtime::say!(
                "route: route of {} waypoints planned on {map}",
                memory.waypoints().len()
            );
        }
        if args.scan.with_scan && config.sensed.is_some() {
            runtime::serve_side_stage_with_hook(
                &args.common,
                "route",
                &mut stage,
                args.scan.scan_wait,
                RoutePort::open,
            )
        } else {
            runtime::serve_stage_with_hook(&args.common, "route", &mut stage, RoutePort::open)
        }
    })
}
