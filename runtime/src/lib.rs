//! The one place that knows iceoryx2. Every process opens its services, waits, stamps and
//! publishes through this crate, so the stages themselves stay pure functions.
//!
//! - [`Bus`]: a node in a run's namespace and the services with identical settings.
//! - [`Output`] / [`Input`]: publisher + notifier, subscriber + listener pairs.
//! - [`WaitStrategy`]: block on the event (default), spin, or spin briefly then block.
//! - [`run_stage`]: the loop of a transform stage (odometry, planner): wait, receive, stamp,
//!   step, stamp, publish.
//! - [`run_source`]: the link's cycle clock (sim-robot, replay): produce a sample each cycle,
//!   paced by the clock or in lockstep, serving the link in between.
//! - [`LinkSide`]: what every link shares (sim-robot, serial-io, replay): Stop command,
//!   setpoint -> `CycleReport` with the stamp trail, waiting for subscribers; [`run_fd_link`]
//!   runs a link whose robot is behind an fd (serial-io).
//! - [`run_sink_after_cycle`]: every service into a [`SampleSink`] (the logger, the bridges)
//!   once per cycle, woken by the cycle report; [`run_sink`] woken by every sample (a bridge
//!   that feeds a remote stage).
//! - [`FdWaiter`]: one `ppoll` on extra fds (serial port, pty) and iceoryx2 listeners;
//!   [`run_fd_device`] runs a device off the bus on its timers and one fd (virtual-mcu).
//! - [`Clock`]: injected time, CLOCK_MONOTONIC in real runs.
//! - [`Settings`] / [`load_section`] / [`Slot`]: a node's typed settings from its section of the
//!   run's launch file (`--launch`, `$APFNAV_LAUNCH`), with `--set` on top.

// A node's stderr is its log file in the run directory: `eprintln!` would panic when that
// cannot be written (a full disk), so the runtime writes through `say!`.
#![deny(clippy::print_stderr)]

mod args;
mod bus;
mod clock;
mod error;
mod facts;
mod fdwait;
mod link;
mod map_port;
mod port;
mod process;
mod runner;
mod say;
mod sched;
mod settings;
mod sink;
mod source;
mod termination;
mod wait;

pub use args::{CommonArgs, ScanArgs};
pub use bus::{
    is_resource_of, namespace_from_env, resource_prefix, Bus, MAX_BUFFER, NAMESPACE_ENV,
};
pub use clock::{Clock, ManualClock, MonotonicClock};
pub use error::{CannotWrite, McuReset, RuntimeError, EXIT_CANNOT_WRITE, EXIT_MCU_RESET};
pub use facts::{
    read_counters, BridgeCounters, ChannelCounters, FactsCounters, GoalCounts, LinkCounters,
    LoggerCounters, ProcessFacts, ResourceUsage, ServiceCounts, StageCounters,
};
pub use fdwait::{run_fd_device, FdDevice, FdSlot, FdWaiter, MAX_WAIT_FDS};
pub use link::{run_fd_link, FdLink, LinkHandler, LinkSide};
pub use map_port::{MapPort, MAP_EVERY_CYCLES};
pub use port::{BesideWake, Input, Output, Unnotified, Waker, Woken};

/// An iceoryx2 listener on the bus (an input's wake-ups).
pub type Listener = iceoryx2::port::listener::Listener<iceoryx2::prelude::ipc::Service>;
pub use process::{
    entry, serve_side_stage, serve_side_stage_with_hook, serve_stage, serve_stage_with_hook,
};
pub use runner::{
    run_side_stage, run_side_stage_with_hook, run_stage, run_stage_with_hook, NoHook, SideCounters,
    StageCountersView, StageExit, StepHook,
};
pub use sched::{apply_scheduling, set_idle_policy, SchedulingReport};
pub use settings::{
    apply_set, launch_path, load_section, section_from_str, Implementation, NoSettings,
    PlannerSection, RestartPolicy, Section, Settings, SimSection, Slot, WaitKind, LAUNCH_ENV,
    SLOT_KEYS,
};
pub use sink::{run_sink, run_sink_after_cycle, AfterCycleInputs, AllInputs, SampleSink};
pub use source::{run_source, Pace, Source, SourceExit, SourceOptions};
pub use stages::{SideStage, Stage, StepOutcome};
pub use termination::Termination;
pub use wait::WaitStrategy;
