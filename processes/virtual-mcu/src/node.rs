//! The virtual-mcu process: one simulated cycle per `cycle / time_scale` of wall time, its
//! Telemetry frame paced onto the pty at the wire speed of `--baud`, host frames applied as they
//! arrive. Between events it blocks on the pty master (`runtime::run_fd_device`) with the next
//! deadline as the timeout: no busy loop, no blind sleeps. The loop body is `device::Device`,
//! the pty that can vanish `pty::PtyLink`, the counters `counters::RunCounters`. The simulated
//! robot's settings are the `[sim]` table (`--launch`, `--set`).

use crate::device::{Device, DeviceConfig};
use crate::{
    FaultConfig, FaultInjector, Firmware, LossKind, McuSettings, PtyLink, Reset, ResetPoint, Stall,
    TelemetryLoss,
};
use clap::Parser;
use link_protocol::PROTOCOL_VERSION;
use runtime::{
    apply_scheduling, run_fd_device, Clock, CommonArgs, MonotonicClock, Settings, SimSection,
    Termination,
};
use scenario::Scenario;
use std::error::Error;
use std::ffi::OsString;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::time::Duration;

#[derive(Debug, Clone, Parser)]
#[command(
    name = "virtual-mcu",
    about = "Simulated microcontroller behind a pseudo-terminal"
)]
pub struct Args {
    /// The `[sim]` table of the launch file, as for sim-robot.
    #[command(flatten)]
    pub sim: Settings<SimSection>,
    #[command(flatten)]
    pub common: CommonArgs,
    /// Create a symlink here pointing at the pty slave (removed at exit).
    #[arg(long)]
    pub pty_link: PathBuf,
    /// Append `cycle x_m y_m theta_rad` of the true pose here, one line per cycle.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Emulated wire speed: 10 bits per byte (the launcher passes the `[serial]` baud, so the
    /// two ends agree).
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// Protocol version announced in the McuHello (to test the host's refusal).
    #[arg(long, default_value_t = PROTOCOL_VERSION)]
    pub announce_version: u8,
    /// Probability that a frame (either direction) is lost.
    #[arg(long, default_value_t = 0.0)]
    pub drop_rate: f64,
    /// Probability that a byte (either direction) gets a random bit flipped.
    #[arg(long, default_value_t = 0.0)]
    pub corrupt_rate: f64,
    /// Probability that an outgoing frame is held back by --delay.
    #[arg(long, default_value_t = 0.0)]
    pub delay_rate: f64,
    #[arg(long, default_value = "20ms", value_parser = humantime::parse_duration)]
    pub delay: Duration,
    /// Every N cycles, send 32 random bytes (0: never).
    #[arg(long, default_value_t = 0)]
    pub noise_burst_every: u64,
    /// At this cycle the port vanishes (pty closed, symlink removed) ...
    #[arg(long)]
    pub vanish_at_cycle: Option<u64>,
    /// ... for this long, then comes back as a new pty behind the same symlink, and the board
    /// boots (an unplugged board lost its USB power): the boot McuHello, cycles from 0.
    #[arg(long, default_value = "1s", value_parser = humantime::parse_duration)]
    pub vanish_for: Duration,
    #[arg(long, default_value_t = 1)]
    pub fault_seed: u64,
    /// Lose the Telemetry frames of --lose-telemetry-frames consecutive cycles, starting this
    /// many cycles after the first cycle a host Setpoint had arrived before (0 = that cycle), so
    /// that the loss hits the same point of a mission whatever the host's start-up time. The
    /// cycles still run; only their frames are lost.
    #[arg(long)]
    pub lose_telemetry_after: Option<u64>,
    #[arg(long, default_value_t = 1)]
    pub lose_telemetry_frames: u64,
    /// How they are lost: not sent (drop) or sent with a bit flipped (corrupt).
    #[arg(long, value_enum, default_value_t = LossKind::Drop)]
    pub lose_telemetry_by: LossKind,
    /// Stall the firmware's loop at the start of this cycle (counted as for
    /// --lose-telemetry-after) for --stall-cycles cycles' worth of time, the motors holding
    /// their last command.
    #[arg(long)]
    pub stall_after: Option<u64>,
    #[arg(long, default_value_t = 3)]
    pub stall_cycles: u64,
    /// The stalled slots advance the cycle counter (default: the counter does not move, no
    /// cycle ran).
    #[arg(long)]
    pub stall_counts_cycles: bool,
    /// Reset the board at this cycle (counted as for --lose-telemetry-after), at --reset-at.
    #[arg(long)]
    pub reset_after: Option<u64>,
    #[arg(long, value_enum, default_value_t = ResetPoint::CycleStart)]
    pub reset_at: ResetPoint,
    /// After the reset's boot McuHello, run no cycle until a HostHello arrives.
    #[arg(long)]
    pub reset_waits_for_host_hello: bool,
}

/// What a run did, for the facts file and for tests.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    pub counters: serde_json::Value,
}

pub fn main_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("virtual-mcu", args, |args: Args| {
        let termination = Termination::install()?;
        run(&args, &termination).map(|_| ())
    })
}

/// Runs the virtual MCU until `termination` is requested or `--max-cycles` are done.
pub fn run(args: &Args, termination: &Termination) -> Result<RunReport, Box<dyn Error>> {
    args.sim.check()?;
    if args.baud == 0 {
        return Err("--baud must be positive".into());
    }
    // The `[mcu]` table of the launch file (scheduled faults); `--set` keys belong
    // to `[sim]`, this node's own section, so they are not applied here.
    let launch = runtime::launch_path(args.common.launch.as_deref());
    let mcu: McuSettings = runtime::load_section(launch.as_deref(), "mcu", &[])?;
    let faults_config = FaultConfig {
        drop_rate: args.drop_rate,
        corrupt_rate: args.corrupt_rate,
        delay_rate: args.delay_rate,
        delay: args.delay,
        noise_burst_every: args.noise_burst_every,
        seed: args.fault_seed,
        telemetry_loss: match (args.lose_telemetry_after, mcu.lose_telemetry_after) {
            (Some(at_cycle), _) => Some(TelemetryLoss {
                at_cycle,
                frames: args.lose_telemetry_frames,
                kind: args.lose_telemetry_by,
            }),
            (None, Some(at_cycle)) => Some(TelemetryLoss {
                at_cycle,
                frames: mcu.lose_telemetry_frames,
                kind: mcu.lose_telemetry_by,
            }),
            (None, None) => None,
        },
        stall: match (args.stall_after, mcu.stall_after) {
            (Some(at_cycle), _) => Some(Stall {
                at_cycle,
                cycles: args.stall_cycles,
                counted: args.stall_counts_cycles,
            }),
            (None, Some(at_cycle)) => Some(Stall {
                at_cycle,
                cycles: mcu.stall_cycles,
                counted: mcu.stall_counts_cycles,
            }),
            (None, None) => None,
        },
        reset: match (args.reset_after, mcu.reset_after) {
            (Some(at_cycle), _) => Some(Reset {
                at_cycle,
                at: args.reset_at,
                waits_for_host_hello: args.reset_waits_for_host_hello,
            }),
            (None, Some(at_cycle)) => Some(Reset {
                at_cycle,
                at: mcu.reset_at,
                waits_for_host_hello: mcu.reset_waits_for_host_hello,
            }),
            (None, None) => None,
        },
    };
    faults_config.check()?;
    let (scenario, _) = Scenario::load(&args.common.scenario)?;
    let scheduling = apply_scheduling(args.common.core, args.common.fifo_priority);
    for w in &scheduling.warnings {
        runtime::say!("virtual-mcu: warning: {w}");
    }
    let cycle_s = args.common.cycle.as_secs_f64();
    let fw = Firmware::new(args.sim.config(&scenario, cycle_s), args.announce_version);
    let faults = FaultInjector::new(faults_config);
    let truth = match &args.truth {
        Some(p) => Some(BufWriter::new(
            shared_types::run_files::create_new(p)
                .map_err(|e| format!("virtual-mcu: creating truth file {}: {e}", p.display()))?,
        )),
        None => None,
    };
    let link = PtyLink::open(&args.pty_link)?;
    if let Some(pty) = &link.pty {
        println!(
            "virtual-mcu: pty {} linked at {}",
            pty.slave_path().display(),
            args.pty_link.display()
        );
    }
    let _ = std::io::stdout().flush();

    let clock = MonotonicClock;
    let config = DeviceConfig {
        wall_cycle_ns: args.sim.wall_cycle_ns(cycle_s),
        baud: args.baud,
        vanish_at_cycle: args.vanish_at_cycle,
        vanish_for: args.vanish_for,
        max_cycles: args.sim.max_cycles,
    };
    let mut device = Device::boot(config, fw, faults, truth, link, clock.now_ns());
    run_fd_device(&mut device, &clock, termination, 100_000_000)?;
    let Device {
        fw,
        faults,
        link,
        tx,
        counters: n,
        ..
    } = device;
    drop(link);
    let counters = n.to_json(&fw, &faults, &tx);
    args.common
        .finish("virtual-mcu", scheduling, counters.clone());
    Ok(RunReport { counters })
}
