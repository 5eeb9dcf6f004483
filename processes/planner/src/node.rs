//! The planner process: pose estimate in, setpoints out, through the shared runner.

use crate::{PlannerConfig, PlannerStage};
use clap::{ArgAction, Parser};
use runtime::{CommonArgs, Stage, StepOutcome};
use scenario::Scenario;
use shared_types::{PoseEstimate, SetpointSample, Stamp};
use std::ffi::OsString;

impl Stage for PlannerStage {
    type Input = PoseEstimate;
    type Output = SetpointSample;
    const RECEIVED: Stamp = Stamp::PlannerReceived;
    const PUBLISHED: Stamp = Stamp::PlannerPublished;

    fn step(&mut self, input: &PoseEstimate) -> StepOutcome<SetpointSample> {
        match PlannerStage::step(self, input) {
            Ok(s) => StepOutcome::Publish(s),
            // A refused pose still produces an explicit stop for the link.
            Err(error) => StepOutcome::Refused {
                error,
                fallback: Some(self.stop_sample(input)),
            },
        }
    }
}

#[derive(Debug, Parser)]
#[command(
    name = "planner",
    about = "APF planner with vortex field and trajectory controller"
)]
pub struct Args {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Use the vortex field (Eq. 8-11); experiment 1 switches it off.
    #[arg(long, default_value_t = true, action = ArgAction::Set)]
    pub vortex: bool,
}

pub fn main_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("planner", args, |args: Args| {
        let (scenario, _) = Scenario::load(&args.common.scenario)?;
        let cycle_s = args.common.cycle.as_secs_f64();
        let config = PlannerConfig::from_scenario(&scenario, args.vortex, cycle_s);
        let mut stage = PlannerStage::new(config, &scenario);
        runtime::serve_stage(&args.common, "planner", &mut stage)
    })
}
