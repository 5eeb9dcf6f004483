//! The bridge process: the channels, the server, then `runtime::run_sink_after_cycle` over every service
//! into [`BridgeSink`] until termination; the facts file at the end.

use crate::intake::GoalIntake;
use crate::sdk_refusals::SdkRefusals;
use crate::server::{self, WORLD_TOPIC};
use crate::sink::{BridgeSink, GoalLane, Out, ServiceOut};
use crate::{BridgeCounters, FoxgloveSection, SettingsError};
use clap::Parser;
use foxglove::{ChannelBuilder, Context, FoxgloveError, Schema};
use runtime::{
    run_sink_after_cycle, AfterCycleInputs, Clock, CommonArgs, MonotonicClock, Settings,
    Termination,
};
use shared_types::services;
use std::error::Error;
use std::ffi::OsString;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;
use views::derived::{Derived, View};

/// How long a stopping bridge leaves its connected clients to take the messages already queued.
const STOP_LINGER: Duration = Duration::from_millis(500);

/// The file in the run directory that holds the address the server listens on
/// (`127.0.0.1:8765` and a newline), written once the server is up: with `bind` port 0 it is
/// the only way to know the port.
pub const ADDRESS_FILE: &str = "foxglove.addr";

#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error(transparent)]
    Settings(#[from] SettingsError),
    #[error("cannot listen on {bind}: {source}")]
    Listen {
        bind: SocketAddr,
        #[source]
        source: FoxgloveError,
    },
    #[error("cannot add the channel {topic}: {source}")]
    Channel {
        topic: String,
        #[source]
        source: FoxgloveError,
    },
    #[error("no JSON schema for service {0}")]
    NoSchema(&'static str),
    #[error("cannot write {}: {source}", path.display())]
    AddressFile {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

#[derive(Debug, Parser)]
#[command(
    name = "foxglove-bridge",
    about = "Serves the run's services live over the Foxglove WebSocket protocol, and takes goals from clients when accept_goals is on"
)]
pub struct Args {
    /// The `[foxglove]` table of the launch file (`bind`, `allow_remote`, `message_backlog`,
    /// `accept_goals`, ...).
    #[command(flatten)]
    pub foxglove: Settings<FoxgloveSection>,
    #[command(flatten)]
    pub common: CommonArgs,
    /// Run directory: the bound address goes to DIR/foxglove.addr.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn main_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("foxglove-bridge", args, run)
}

fn run(args: Args) -> Result<(), Box<dyn Error>> {
    let termination = Termination::install()?;
    run_with(&args, &termination)?;
    Ok(())
}

/// A `json` channel with its `jsonschema` schema, as run.mcap has it.
fn channel(
    ctx: &Arc<Context>,
    topic: &'static str,
    schema_name: &str,
    schema: &serde_json::Value,
) -> Result<Out, BridgeError> {
    let channel = ChannelBuilder::new(topic)
        .context(ctx)
        .message_encoding("json")
        .schema(Schema::new(
            schema_name,
            "jsonschema",
            schema.to_string().into_bytes(),
        ))
        .build_raw()
        .map_err(|source| BridgeError::Channel {
            topic: topic.to_string(),
            source,
        })?;
    Ok(Out {
        topic,
        channel,
        sent: 0,
    })
}

/// Unix-epoch nanoseconds minus `monotonic_now_ns`, read now.
fn unix_minus_monotonic_ns(monotonic_now_ns: u64) -> i128 {
    let unix_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i128)
        .unwrap_or(0);
    unix_ns - monotonic_now_ns as i128
}

fn write_address(dir: &Path, address: SocketAddr) -> Result<(), BridgeError> {
    let path = dir.join(ADDRESS_FILE);
    // Written whole to a new foxglove.addr.tmp, then renamed: a reader never sees half an
    // address, and a link planted in the run directory is replaced, not followed.
    shared_types::run_files::write_replacing(&path, format!("{address}\n").as_bytes())
        .map_err(|source| BridgeError::AddressFile { path, source })
}

/// Serves until `termination` is requested; returns the counters (also in the facts file).
pub fn run_with(args: &Args, termination: &Termination) -> Result<BridgeCounters, Box<dyn Error>> {
    let (scenario, _warnings) = scenario::Scenario::load(&args.common.scenario)?;
    let ctx = Context::new();
    let mut service_outs = Vec::with_capacity(services::ALL.len());
    for service in services::ALL {
        let (name, schema) =
            views::schema::for_service(service).ok_or(BridgeError::NoSchema(service))?;
        service_outs.push(ServiceOut::new(channel(&ctx, service, name, &schema)?));
    }
    let mut view_outs = Vec::with_capacity(View::ALL.len());
    for view in View::ALL {
        view_outs.push(channel(
            &ctx,
            view.topic(),
            view.schema_name(),
            &view.schema(),
        )?);
    }
    let world = channel(
        &ctx,
        WORLD_TOPIC,
        views::schema::WORLD_SCHEMA_NAME,
        &views::schema::world(),
    )?;
    let status_out = channel(
        &ctx,
        views::goal::GOAL_STATUS_TOPIC,
        views::goal::GOAL_STATUS_SCHEMA_NAME,
        &views::goal::goal_status_schema(),
    )?;
    // Before the server's threads start, so that every refusal of theirs is counted.
    let sdk_refusals = SdkRefusals::install();
    let accept_goals = args.foxglove.accept_goals;
    let first_goal_id = (unix_minus_monotonic_ns(0) / 1000).clamp(1, i128::from(u64::MAX)) as u64;
    let (intake, intake_rx) = GoalIntake::new(accept_goals, first_goal_id);
    // Pin first: the server's tokio threads inherit this thread's CPU set, so they share the
    // bridge's core instead of landing on the pipeline's. (No SCHED_FIFO for them: only the
    // sink thread gets the slot's priority, in `common.start` below.)
    let _ = runtime::apply_scheduling(args.common.core, None);
    let idle = args.foxglove.sched_idle && args.common.fifo_priority.is_none();
    let mut idle_warning = None;
    if idle {
        if let Err(e) = runtime::set_idle_policy() {
            idle_warning = Some(format!(
                "SCHED_IDLE not permitted ({e}); staying on SCHED_OTHER"
            ));
        }
    }
    let live = server::start(&ctx, &args.foxglove, intake)?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    write_address(&args.out, live.address)?;
    let mode = if accept_goals {
        "taking goals on /goal_pose"
    } else {
        "read-only"
    };
    runtime::say!("foxglove-bridge: serving ws://{} ({mode})", live.address);
    if args.foxglove.wait_for_client {
        runtime::say!("foxglove-bridge: waiting for a client to subscribe before joining the run");
        if !live.watch.wait_subscribed(|| termination.requested()) {
            live.handle.stop().wait_blocking();
            return Err("stopped before any client subscribed".into());
        }
    }
    let clock = MonotonicClock;
    let (bus, mut scheduling) = args.common.start("foxglove-bridge")?;
    match idle_warning {
        Some(w) => {
            runtime::say!("foxglove-bridge: warning: {w}");
            scheduling.warnings.push(w);
        }
        None if idle => scheduling.policy = "SCHED_IDLE",
        None => {}
    }
    let inputs = AfterCycleInputs::open(&bus, 256)?;
    let goals = GoalLane {
        status_out,
        status_in: bus.input(64)?,
        intake: intake_rx,
        // Without accept_goals the bridge is no publisher of goals at all.
        goal_out: if accept_goals {
            Some(bus.output()?)
        } else {
            None
        },
        forwarded: 0,
        cycle: 0,
        sdk_refusals,
    };
    let mut sink = BridgeSink {
        services: service_outs,
        views: view_outs,
        world,
        scenario,
        derived: Derived::new(),
        unix_offset_ns: unix_minus_monotonic_ns(clock.now_ns()),
        watch: live.watch.clone(),
        buf: Vec::with_capacity(4096),
        received: 0,
        missed: 0,
        unsubscribed: 0,
        goals,
        last_map: None,
    };
    // Woken once per cycle (its report): the bridge adds no wake-up to the cycle's path. The
    // tick bounds how late a new client's /scene and /world come, and samples of a link
    // that sends no reports.
    let ran = run_sink_after_cycle(
        &inputs,
        &mut sink,
        &clock,
        termination,
        Duration::from_millis(100),
    );
    // The server drops what its clients' queues still hold when it stops: the last cycles'
    // messages, sent a moment ago, would never reach a client on a loaded machine. A client
    // connected at the end gets a moment to take them first.
    if live
        .watch
        .connected
        .load(std::sync::atomic::Ordering::Relaxed)
        > 0
    {
        std::thread::sleep(STOP_LINGER);
    }
    live.handle.stop().wait_blocking();
    ran?;
    let counters = sink.counters(live.address.to_string());
    args.common.finish("foxglove-bridge", scheduling, &counters);
    Ok(counters)
}
