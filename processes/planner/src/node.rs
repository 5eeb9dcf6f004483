//! The planner process: pose estimate in, setpoints out, through the shared runner.

use crate::goals::GoalPorts;
use clap::Parser;
use runtime::{CommonArgs, Section, Settings};
use scenario::Scenario;
use stages::{PlannerConfig, PlannerStage};
use std::ffi::OsString;
use std::time::Duration;

#[derive(Debug, Parser)]
#[command(
    name = "planner",
    about = "APF planner with vortex field and trajectory controller"
)]
pub struct Args {
    /// The `[planner]` table of the launch file (`vortex`), beside the slot keys.
    #[command(flatten)]
    pub settings: Settings<PlannerSection>,
    #[command(flatten)]
    pub common: CommonArgs,
    /// Subscribe to the range sensor's scans (`apfnav/scan`) and plan on them: wiring the
    /// launcher gives when the `[sensor]` slot is on and the scenario's perception is "sensed".
    #[arg(long)]
    pub with_scan: bool,
    /// How long to wait for a cycle's scan once its pose is in (wall time; the launcher gives
    /// one cycle's wall-clock budget). The scan and the pose are computed in parallel from the
    /// same telemetry (a scan of 360 beams takes tens of microseconds), so this only bounds a
    /// late or dead sensor; then the cycle is planned on the last scan's points, which stay
    /// where they were seen (world frame).
    #[arg(long, default_value = "480ms", value_parser = humantime::parse_duration)]
    pub scan_wait: Duration,
    /// Plan on a scan at most this many cycles older than the pose; past that, command a stop
    /// each cycle until a fresh scan comes (the launcher gives its hang bound,
    /// `watchdog_cycles + 2`, so the planner never plans past it on a frozen sensor's scan).
    #[arg(long, default_value_t = stages::DEFAULT_MAX_SCAN_AGE_CYCLES)]
    pub max_scan_age_cycles: u64,
    /// Follow the routes of the route process: step on its `apfnav/routed_pose` (each cycle's
    /// pose, scan and route in force) instead of odometry's pose, and plan no route here. The
    /// wiring the launcher gives when the `[route]` slot is on (the variant must be "route").
    #[arg(long)]
    pub route_from_bus: bool,
}

/// Where the planner's settings are in the launch file.
pub struct PlannerSection;

impl Section for PlannerSection {
    type Settings = apf::PlannerSettings;
    const NAME: &'static str = "planner";
    const IN_SLOT: bool = true;
}

pub fn main_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("planner", args, |args: Args| {
        let (scenario, _) = Scenario::load(&args.common.scenario)?;
        let cycle_s = args.common.cycle.as_secs_f64();
        args.settings.check(scenario.perception)?;
        let config = PlannerConfig::from_settings(
            &scenario,
            &args.settings,
            cycle_s,
            args.max_scan_age_cycles,
        );
        if args.route_from_bus {
            if config.variant != apf::PlannerVariant::Route {
                return Err(format!(
                    "--route-from-bus: the planner follows routes only with planner.variant = \"route\", not {:?}",
                    config.variant.name()
                )
                .into());
            }
            runtime::say!(
                "planner: following the route process's routes (apfnav/routed_pose); no route planned here"
            );
            let mut stage = stages::FollowingPlanner::new(config, &scenario);
            return runtime::serve_stage_with_hook(&args.common, "planner", &mut stage, |bus| {
                GoalPorts::open(bus, false)
            });
        }
        let mut stage = PlannerStage::new(config, &scenario);
        if let Some(failure) = stage.route_failure() {
            runtime::say!("planner: no route: {failure}");
        } else if !stage.route_waypoints().is_empty() {
            let map = if stage.is_sensed() {
                "the map from the scans (unknown cells free until seen; replanned as they are)"
            } else {
                "the known world"
            };
            runtime::say!(
                "planner: route of {} waypoints planned on {map}",
                stage.route_waypoints().len()
            );
        }
        let with_route = stage.route().is_some();
        let ports = |bus: &runtime::Bus| GoalPorts::open(bus, with_route);
        if args.with_scan && stage.is_sensed() {
            runtime::serve_side_stage_with_hook(
                &args.common,
                "planner",
                &mut stage,
                args.scan_wait,
                ports,
            )
        } else {
            runtime::serve_stage_with_hook(&args.common, "planner", &mut stage, ports)
        }
    })
}
