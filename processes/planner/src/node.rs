//! The planner process: pose estimate in, setpoints out, through the shared runner.

use crate::goals::GoalPorts;
use clap::Parser;
use runtime::{CommonArgs, PlannerSection, ScanArgs, Settings};
use scenario::Scenario;
use stages::{PlannerConfig, PlannerStage};
use std::ffi::OsString;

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
    #[command(flatten)]
    pub scan: ScanArgs,
    /// Follow the routes of the route process: step on its `apfnav/routed_pose` (each cycle's
    /// pose, scan and route in force) instead of odometry's pose, and plan no route here. The
    /// wiring the launcher gives when the `[route]` slot is on (the variant must be "route").
    #[arg(long)]
    pub route_from_bus: bool,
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
            args.scan.max_scan_age_cycles,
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
        if args.scan.with_scan && stage.is_sensed() {
            runtime::serve_side_stage_with_hook(
                &args.common,
                "planner",
                &mut stage,
                args.scan.scan_wait,
                ports,
            )
        } else {
            runtime::serve_stage_with_hook(&args.common, "planner", &mut stage, ports)
        }
    })
}
