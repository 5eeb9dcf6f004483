//! The planner process: pose estimate in, setpoints out, through the shared runner.

use clap::Parser;
use runtime::{CommonArgs, Section, Settings};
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
        let base = PlannerConfig::from_scenario(&scenario, args.settings.vortex, cycle_s);
        let config = PlannerConfig {
            variant: args.settings.variant,
            sensed: base.sensed.map(|_| args.settings.aggregation),
            ..base
        };
        let mut stage = PlannerStage::new(config, &scenario);
        runtime::serve_stage(&args.common, "planner", &mut stage)
    })
}
