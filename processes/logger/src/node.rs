//! The logger process.

use crate::{GapCounter, JsonLinesSink};
use clap::Parser;
use iceoryx2::prelude::*;
use runtime::{Clock, CommonArgs, Input, MonotonicClock, Termination};
use shared_types::{Command, CycleReport, PoseEstimate, Sample, SetpointSample, Telemetry};
use std::ffi::OsString;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Debug, Parser)]
#[command(name = "logger", about = "Records every sample of every service")]
pub struct Args {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Run directory; files go to DIR/log/.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn main_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("logger", args, run)
}

/// One service being recorded.
struct Channel<T: Sample + serde::Serialize> {
    sink: JsonLinesSink,
    gaps: GapCounter,
    _marker: std::marker::PhantomData<T>,
}

impl<T: Sample + serde::Serialize> Channel<T> {
    fn open(
        bus: &runtime::Bus,
        dir: &std::path::Path,
    ) -> Result<(Self, Input<T>), Box<dyn std::error::Error>> {
        let name = T::SERVICE.rsplit('/').next().unwrap_or(T::SERVICE);
        let path = dir.join(format!("{name}.jsonl"));
        let channel = Self {
            sink: JsonLinesSink::create(&path)
                .map_err(|e| format!("cannot create {}: {e}", path.display()))?,
            gaps: GapCounter::default(),
            _marker: std::marker::PhantomData,
        };
        Ok((channel, bus.input::<T>(256)?))
    }

    fn drain(
        &mut self,
        input: &Input<T>,
        clock: &MonotonicClock,
    ) -> Result<(), Box<dyn std::error::Error>> {
        input.clear_events();
        while let Some(s) = input.try_take()? {
            self.gaps.observe(s.header().seq);
            self.sink
                .write(clock.now_ns(), &s)
                .map_err(|e| format!("writing {}: {e}", self.sink.path()))?;
        }
        Ok(())
    }

    fn report(&self) -> serde_json::Value {
        serde_json::json!({
            "received": self.gaps.received,
            "missing": self.gaps.missing,
            "publisher_restarts": self.gaps.restarts,
        })
    }
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let dir = args.out.join("log");
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let termination = Termination::install()?;
    let (bus, scheduling) = args.common.start("logger")?;
    let (mut telemetry, telemetry_in) = Channel::<Telemetry>::open(&bus, &dir)?;
    let (mut pose, pose_in) = Channel::<PoseEstimate>::open(&bus, &dir)?;
    let (mut setpoint, setpoint_in) = Channel::<SetpointSample>::open(&bus, &dir)?;
    let (mut report, report_in) = Channel::<CycleReport>::open(&bus, &dir)?;
    let (mut command, command_in) = Channel::<Command>::open(&bus, &dir)?;

    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| format!("creating the logger's WaitSet: {e:?}"))?;
    let attach = |l| waitset.attach_notification(l).map_err(|e| format!("{e:?}"));
    let _g1 = attach(telemetry_in.listener())?;
    let _g2 = attach(pose_in.listener())?;
    let _g3 = attach(setpoint_in.listener())?;
    let _g4 = attach(report_in.listener())?;
    let _g5 = attach(command_in.listener())?;
    // Flush to disk at least this often, so a killed logger loses at most this much.
    let _tick = waitset
        .attach_interval(Duration::from_millis(100))
        .map_err(|e| format!("{e:?}"))?;
    let clock = MonotonicClock;
    loop {
        waitset
            .wait_and_process_once(|_| CallbackProgression::Continue)
            .map_err(|e| format!("logger wait: {e:?}"))?;
        telemetry.drain(&telemetry_in, &clock)?;
        pose.drain(&pose_in, &clock)?;
        setpoint.drain(&setpoint_in, &clock)?;
        report.drain(&report_in, &clock)?;
        command.drain(&command_in, &clock)?;
        for sink in [
            &mut telemetry.sink,
            &mut pose.sink,
            &mut setpoint.sink,
            &mut report.sink,
            &mut command.sink,
        ] {
            sink.flush()?;
        }
        if termination.requested() {
            break;
        }
    }
    args.common.finish(
        "logger",
        scheduling,
        serde_json::json!({
            "telemetry": telemetry.report(),
            "pose": pose.report(),
            "setpoint": setpoint.report(),
            "cycle_report": report.report(),
            "command": command.report(),
        }),
    );
    Ok(())
}
