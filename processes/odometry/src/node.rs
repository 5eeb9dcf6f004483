//! The odometry process: telemetry in, pose estimate out, through the shared runner.

use clap::Parser;
use kinematics::Pose2;
use runtime::{CommonArgs, Section, Settings};
use scenario::Scenario;
use stages::{OdometryConfig, OdometryStage, ResumePoint};
use std::ffi::OsString;

#[derive(Debug, Parser)]
#[command(
    name = "odometry",
    about = "Odometry (Eq. 2) with lag update and prediction"
)]
pub struct Args {
    /// The `[odometry]` table of the launch file (`predict`, `lag_compensation`), beside the
    /// slot keys.
    #[command(flatten)]
    pub settings: Settings<OdometrySection>,
    #[command(flatten)]
    pub common: CommonArgs,
    /// Start from this pose `X,Y,THETA` (m, m, rad) instead of the scenario's start: how a
    /// restarted odometry resumes.
    #[arg(long, value_parser = parse_pose, conflicts_with = "resume")]
    pub start_pose: Option<Pose2>,
    /// Resume where a previous instance stopped: its last pose and the counts of the telemetry
    /// behind it (`stages::ResumePoint`'s form; the launcher writes it on a restart), so the
    /// cycles while no odometry ran are bridged from the counts.
    #[arg(long)]
    pub resume: Option<ResumePoint>,
}

/// Where odometry's settings are in the launch file.
pub struct OdometrySection;

impl Section for OdometrySection {
    type Settings = wheel_odometry::OdometrySettings;
    const NAME: &'static str = "odometry";
    const IN_SLOT: bool = true;
}

fn parse_pose(s: &str) -> Result<Pose2, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}")))
        .collect::<Result<_, _>>()?;
    match v[..] {
        [x, y, th] if v.iter().all(|c| c.is_finite()) => Ok(Pose2::new(x, y, th)),
        _ => Err(format!("{s:?}: expected three finite numbers X,Y,THETA")),
    }
}

pub fn main_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("odometry", args, |args: Args| {
        let (scenario, _) = Scenario::load(&args.common.scenario)?;
        let config = OdometryConfig {
            geometry: scenario.robot.geometry(),
            start: args.start_pose.unwrap_or_else(|| scenario.start_pose()),
            lag_compensation: args.settings.lag_compensation,
            predict: args.settings.predict,
            bridge_gaps: true,
        };
        let mut stage = match args.resume {
            Some(at) => OdometryStage::resume(config, at),
            None => OdometryStage::new(config),
        };
        runtime::serve_stage(&args.common, "odometry", &mut stage)
    })
}
