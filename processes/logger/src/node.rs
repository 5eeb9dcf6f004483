//! The logger process.

use crate::mcap_sink::McapSink;
use crate::{schema, GapCounter, JsonLinesSink};
use clap::Parser;
use iceoryx2::prelude::*;
use runtime::{Clock, CommonArgs, Input, MonotonicClock, Termination};
use shared_types::{
    services, Command, CycleReport, PoseEstimate, Sample, SetpointSample, Stamp, Telemetry,
};
use std::collections::BTreeMap;
use std::error::Error;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The MCAP file's name in the run directory.
pub const MCAP_FILE: &str = "run.mcap";
/// The topic of the scenario message.
pub const WORLD_TOPIC: &str = "/world";

#[derive(Debug, Parser)]
#[command(name = "logger", about = "Records every sample of every service")]
pub struct Args {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Run directory: DIR/run.mcap, and one JSON Lines file per service in DIR/log/.
    #[arg(long)]
    pub out: PathBuf,
    /// The launch file of the run, attached to the MCAP file.
    #[arg(long)]
    pub launch_file: Option<PathBuf>,
    /// Close an MCAP chunk (and flush the file) at least this often, so a killed logger loses
    /// at most this much.
    #[arg(long, default_value = "1s", value_parser = humantime::parse_duration)]
    pub chunk_interval: Duration,
}

pub fn main_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("logger", args, run)
}

fn run(args: Args) -> Result<(), Box<dyn Error>> {
    let termination = Termination::install()?;
    run_with(&args, &termination)?;
    Ok(())
}

/// The stamp that tells when a service's sample was published, if it has one.
pub fn publish_stamp(service: &str) -> Option<Stamp> {
    match service {
        services::TELEMETRY => Some(Stamp::TelemetryPublished),
        services::POSE => Some(Stamp::OdometryPublished),
        services::SETPOINT => Some(Stamp::PlannerPublished),
        services::CYCLE_REPORT => Some(Stamp::SetpointApplied),
        _ => None,
    }
}

/// One service being recorded.
struct Channel<T: Sample + serde::Serialize> {
    sink: JsonLinesSink,
    mcap_channel: u16,
    gaps: GapCounter,
    _marker: std::marker::PhantomData<T>,
}

impl<T: Sample + serde::Serialize> Channel<T> {
    fn open(
        bus: &runtime::Bus,
        dir: &Path,
        mcap: &mut McapSink,
    ) -> Result<(Self, Input<T>), Box<dyn Error>> {
        let name = T::SERVICE.rsplit('/').next().unwrap_or(T::SERVICE);
        let path = dir.join(format!("{name}.jsonl"));
        let (schema_name, schema) = schema::for_service(T::SERVICE)
            .ok_or_else(|| format!("no JSON schema for service {}", T::SERVICE))?;
        let channel = Self {
            sink: JsonLinesSink::create(&path)
                .map_err(|e| format!("cannot create {}: {e}", path.display()))?,
            mcap_channel: mcap.add_json_channel(T::SERVICE, schema_name, &schema)?,
            gaps: GapCounter::default(),
            _marker: std::marker::PhantomData,
        };
        Ok((channel, bus.input::<T>(256)?))
    }

    fn drain(
        &mut self,
        input: &Input<T>,
        clock: &MonotonicClock,
        mcap: &mut McapSink,
    ) -> Result<(), Box<dyn Error>> {
        input.clear_events();
        while let Some(s) = input.try_take()? {
            let log_ns = clock.now_ns();
            let header = s.header();
            self.gaps.observe(header.seq);
            let json = serde_json::to_vec(&s)
                .map_err(|e| format!("encoding a {} sample: {e}", T::SERVICE))?;
            self.sink
                .write_json(log_ns, &json)
                .map_err(|e| format!("writing {}: {e}", self.sink.path()))?;
            let publish_ns = publish_stamp(T::SERVICE)
                .map(|stamp| header.stamps.get(stamp))
                .filter(|&ns| ns != 0)
                .unwrap_or(log_ns);
            // The MCAP sequence field is 32 bits; the full seq is in the JSON.
            mcap.write(
                self.mcap_channel,
                header.seq as u32,
                log_ns,
                publish_ns,
                &json,
            )?;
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

fn read_file(path: &Path, what: &str) -> Result<Vec<u8>, String> {
    std::fs::read(path).map_err(|e| format!("cannot read {what} {}: {e}", path.display()))
}

/// The CLI options, as the `run` metadata record.
fn run_metadata(args: &Args) -> BTreeMap<String, String> {
    let c = &args.common;
    let opt = |v: Option<String>| v.unwrap_or_default();
    let unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0);
    [
        ("process", "logger".to_string()),
        ("pid", std::process::id().to_string()),
        ("started_unix_s", format!("{unix_s:.3}")),
        ("namespace", opt(c.namespace().ok())),
        ("scenario", c.scenario.display().to_string()),
        ("cycle", humantime::format_duration(c.cycle).to_string()),
        ("wait", c.wait.name().to_string()),
        ("core", opt(c.core.map(|v| v.to_string()))),
        ("fifo_priority", opt(c.fifo_priority.map(|v| v.to_string()))),
        (
            "facts",
            opt(c.facts.as_ref().map(|p| p.display().to_string())),
        ),
        ("out", args.out.display().to_string()),
        (
            "launch_file",
            opt(args.launch_file.as_ref().map(|p| p.display().to_string())),
        ),
        (
            "chunk_interval",
            humantime::format_duration(args.chunk_interval).to_string(),
        ),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// Starts the MCAP file: the `/world` channel and message, attachments, the `run` metadata.
fn start_mcap(args: &Args, clock: &MonotonicClock) -> Result<McapSink, Box<dyn Error>> {
    let now = clock.now_ns();
    let scenario_path = &args.common.scenario;
    let scenario_bytes = read_file(scenario_path, "the scenario file")?;
    let (scenario, _warnings) = scenario::Scenario::load(scenario_path)?;
    let launch = match &args.launch_file {
        Some(p) => Some((p, read_file(p, "the launch file")?)),
        None => None,
    };

    let path = args.out.join(MCAP_FILE);
    let interval_ns = args.chunk_interval.as_nanos().min(u64::MAX as u128) as u64;
    let mut mcap = McapSink::create(&path, interval_ns, now)?;
    let world = mcap.add_json_channel(WORLD_TOPIC, schema::WORLD_SCHEMA_NAME, &schema::world())?;
    let world_json = serde_json::to_vec(&schema::world_message(&scenario))
        .map_err(|e| format!("encoding the scenario: {e}"))?;
    mcap.write(world, 1, now, now, &world_json)?;
    mcap.attach(
        &scenario_path.display().to_string(),
        "application/toml",
        &scenario_bytes,
        now,
    )?;
    if let Some((p, bytes)) = launch {
        mcap.attach(&p.display().to_string(), "application/toml", &bytes, now)?;
    }
    mcap.metadata("run", run_metadata(args))?;
    Ok(mcap)
}

/// Records until `termination` is requested: opens the bus, writes DIR/run.mcap and
/// DIR/log/*.jsonl, writes the facts file, and returns the counters (per service: `received`,
/// `missing`, `publisher_restarts`). The process's `main` calls it with the signal-driven
/// termination; tests pass [`Termination::manual`].
pub fn run_with(
    args: &Args,
    termination: &Termination,
) -> Result<serde_json::Value, Box<dyn Error>> {
    let dir = args.out.join("log");
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let clock = MonotonicClock;
    let mut mcap = start_mcap(args, &clock)?;
    let (bus, scheduling) = args.common.start("logger")?;
    let m = &mut mcap;
    let (mut telemetry, telemetry_in) = Channel::<Telemetry>::open(&bus, &dir, m)?;
    let (mut pose, pose_in) = Channel::<PoseEstimate>::open(&bus, &dir, m)?;
    let (mut setpoint, setpoint_in) = Channel::<SetpointSample>::open(&bus, &dir, m)?;
    let (mut report, report_in) = Channel::<CycleReport>::open(&bus, &dir, m)?;
    let (mut command, command_in) = Channel::<Command>::open(&bus, &dir, m)?;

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
    // Flush the JSON Lines files at least this often, and look at the MCAP chunk's age.
    let _tick = waitset
        .attach_interval(Duration::from_millis(100))
        .map_err(|e| format!("{e:?}"))?;
    loop {
        waitset
            .wait_and_process_once(|_| CallbackProgression::Continue)
            .map_err(|e| format!("logger wait: {e:?}"))?;
        let m = &mut mcap;
        telemetry.drain(&telemetry_in, &clock, m)?;
        pose.drain(&pose_in, &clock, m)?;
        setpoint.drain(&setpoint_in, &clock, m)?;
        report.drain(&report_in, &clock, m)?;
        command.drain(&command_in, &clock, m)?;
        for sink in [
            &mut telemetry.sink,
            &mut pose.sink,
            &mut setpoint.sink,
            &mut report.sink,
            &mut command.sink,
        ] {
            sink.flush()
                .map_err(|e| format!("flushing {}: {e}", sink.path()))?;
        }
        mcap.maybe_flush(clock.now_ns())?;
        if termination.requested() {
            break;
        }
    }
    mcap.finish()?;
    let counters = serde_json::json!({
        "telemetry": telemetry.report(),
        "pose": pose.report(),
        "setpoint": setpoint.report(),
        "cycle_report": report.report(),
        "command": command.report(),
    });
    args.common.finish("logger", scheduling, counters.clone());
    Ok(counters)
}
