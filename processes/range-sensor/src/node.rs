//! The range-sensor process: telemetry in, scan out, through the shared runner. The scanner's
//! settings (beams, field of view, range, noise, seed) are the scenario's `[sensor]`, like the
//! world it scans; the `[sensor]` table of the launch file holds only the slot keys.

use clap::Parser;
use runtime::{CommonArgs, NoSettings, Section, Settings};
use scenario::Scenario;
use stages::SensorStage;
use std::ffi::OsString;

#[derive(Debug, Parser)]
#[command(
    name = "range-sensor",
    about = "Simulated 2D range scanner: a scan of the world from each telemetry's true pose"
)]
pub struct Args {
    /// The `[sensor]` table of the launch file (slot keys only).
    #[command(flatten)]
    pub settings: Settings<SensorSection>,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// Where the sensor's slot is in the launch file.
pub struct SensorSection;

impl Section for SensorSection {
    type Settings = NoSettings;
    const NAME: &'static str = "sensor";
    const IN_SLOT: bool = true;
}

pub fn main_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("range-sensor", args, |args: Args| {
        let (scenario, _) = Scenario::load(&args.common.scenario)?;
        let _ = &args.settings;
        let mut stage = SensorStage::new(scenario.sensor, scenario.world());
        runtime::serve_stage(&args.common, "range-sensor", &mut stage)
    })
}
