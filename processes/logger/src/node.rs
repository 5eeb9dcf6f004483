//! The logger process: `runtime::run_sink_after_cycle` over every service into
//! `recorder::Logger`. It reads after the cycle, as the bridges do: no publisher on the cycle's
//! path notifies it (a listener in the telemetry service's notify list delays odometry's
//! wake-up), and it wakes on the cycle report, a command, or its tick.

use crate::recorder::{start_mcap, Logger};
use crate::{LoggerSection, LoggerSettings};
use clap::Parser;
use runtime::{
    run_sink_after_cycle, AfterCycleInputs, CommonArgs, MonotonicClock, Settings, Termination,
    MAX_BUFFER,
};
use shared_types::{services, Stamp};
use std::error::Error;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The MCAP file's name in the run directory (of the first logger instance; a restarted one
/// writes [`mcap_path`] of the first free index).
pub const MCAP_FILE: &str = "run.mcap";
/// The topic of the scenario message.
pub const WORLD_TOPIC: &str = "/world";
/// The topic of the `gap` messages (schema [`schema::gap`]).
pub const GAPS_TOPIC: &str = "/log_gaps";
/// How many logger instances may write MCAP files into one run directory.
pub const MAX_INSTANCES: u32 = 1000;

/// Unread samples the logger keeps per service. Every service gives at most one sample per
/// cycle and the logger drains them all at each cycle report (at least every [`TICK`] without
/// reports), so nothing is lost while it is fewer than this many cycles behind: 2.56 s at a
/// 10 ms cycle, 256 ms at the fastest (1 ms). What overflows is overwritten by iceoryx2 and
/// counted from the sequence numbers (`missing`; the run's `log_dropped`).
pub const BUFFER_SAMPLES: usize = MAX_BUFFER;

/// The longest the logger sleeps without a cycle report or a command: the JSON Lines files
/// are flushed at least this often (the launcher's frozen-logger watch reads their growth).
pub const TICK: Duration = Duration::from_millis(100);

/// The MCAP file of the logger instance `index` (0 = the first): `run.mcap`, `run.1.mcap`, ...
pub fn mcap_path(dir: &Path, index: u32) -> PathBuf {
    if index == 0 {
        dir.join(MCAP_FILE)
    } else {
        dir.join(format!("run.{index}.mcap"))
    }
}

#[derive(Debug, Parser)]
#[command(name = "logger", about = "Records every sample of every service")]
pub struct Args {
    /// The `[logger]` table of the launch file (`chunk_interval`), beside the slot keys;
    /// `args.chunk_interval` reads it through `Deref`.
    #[command(flatten)]
    pub logger: Settings<LoggerSection>,
    #[command(flatten)]
    pub common: CommonArgs,
    /// Run directory: DIR/run.mcap, and one JSON Lines file per service in DIR/log/.
    #[arg(long)]
    pub out: PathBuf,
    /// The launch file of the run, attached to the MCAP file.
    #[arg(long)]
    pub launch_file: Option<PathBuf>,
}

impl std::ops::Deref for Args {
    type Target = LoggerSettings;
    fn deref(&self) -> &LoggerSettings {
        &self.logger
    }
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

/// Records until `termination` is requested: opens the bus, writes DIR/run.mcap (or, when an
/// earlier instance left it, the first free `run.N.mcap`) and appends to DIR/log/*.jsonl,
/// writes the facts file, and returns the counters (per service: `received`, `missing`, `gaps`,
/// `publisher_restarts`, `resumed_after_seq`, `dropped_cut_line_bytes`; and `mcap_file`,
/// `gap_messages`). The process's `main` calls it with the signal-driven termination; tests
/// pass [`Termination::manual`].
pub fn run_with(
    args: &Args,
    termination: &Termination,
) -> Result<serde_json::Value, Box<dyn Error>> {
    let dir = args.out.join("log");
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let clock = MonotonicClock;
    let recorder = start_mcap(args, &clock)?;
    let mcap_file = recorder.mcap.path().display().to_string();
    let (bus, scheduling) = args.common.start("logger")?;
    let mut logger = Logger::open(recorder, &dir)?;
    let inputs = AfterCycleInputs::open(&bus, BUFFER_SAMPLES)?;
    // Each wake-up drains every service, flushes the JSON Lines files and looks at the MCAP
    // chunk's age.
    run_sink_after_cycle(&inputs, &mut logger, &clock, termination, TICK)?;
    let gap_messages = logger.recorder.gap_messages;
    let counters = runtime::LoggerCounters {
        mcap_file,
        gap_messages,
        telemetry: logger.report(services::TELEMETRY),
        pose: logger.report(services::POSE),
        setpoint: logger.report(services::SETPOINT),
        cycle_report: logger.report(services::CYCLE_REPORT),
        command: logger.report(services::COMMAND),
        scan: logger.report(services::SCAN),
        goal: logger.report(services::GOAL),
        goal_status: logger.report(services::GOAL_STATUS),
        route: logger.report(services::ROUTE),
        map: logger.report(services::MAP),
    };
    // The whole path, whatever the trail's pace left out at the end.
    logger
        .recorder
        .write_trail(runtime::Clock::now_ns(&clock))?;
    logger.recorder.mcap.finish()?;
    args.common.finish("logger", scheduling, &counters);
    Ok(serde_json::to_value(&counters)?)
}
