//! The replay process: a link whose robot is a recording.
//!
//! It publishes the recorded telemetry in order, each with fresh stamps (`TelemetryArrived` and
//! `TelemetryPublished` = now, the others cleared) and its recorded cycle number, paced at
//! `time_scale` times the recorded pace, or in lockstep (`lockstep = true`: the next telemetry as
//! soon as this one was answered); settings from the `[replay]` table (`--launch`, `--set`). It takes the setpoints the pipeline answers with, publishes a
//! `CycleReport` for each (as sim-robot does, so latency is accounted the same way), and compares
//! each with the setpoint recorded for the same cycle. After the last recorded telemetry it waits
//! for its answer (at most `--answer-timeout`) and ends (exit code 0, whatever the comparison
//! found: the facts file has it). A `Stop` command ends the replay early: a last telemetry with
//! `STATUS_STOPPED`, then the link stays up, answering, until SIGTERM or SIGINT, as sim-robot
//! does. SIGTERM or SIGINT alone end it at once, after the same stopped telemetry. At every end it
//! keeps its ports open for `--linger`, so the readers take the last samples.
//!
//! The whole recording is read before the bus opens; the loop itself allocates nothing. The
//! loop is `runtime::run_source` on a `runtime::LinkSide`; `player::Player` is the recording's part.

use crate::player::Player;
use crate::report::stopped_after;
pub use crate::report::ReplayReport;
use crate::{Comparison, Recording, ReplaySection, ReplaySettings};
use clap::Parser;
use runtime::{
    run_source, Bus, Clock, CommonArgs, LinkSide, MonotonicClock, Settings, SourceOptions,
    Termination,
};
use shared_types::{Stamp, Stamps};
use std::error::Error;
use std::ffi::OsString;

#[derive(Debug, Clone, Parser)]
#[command(
    name = "replay",
    about = "Replays a recorded run's telemetry into the pipeline and compares the setpoints"
)]
pub struct Args {
    /// The `[replay]` table of the launch file (`run`, `time_scale`, `lockstep`, `compare`,
    /// `answer_timeout`, `linger`); `args.run` reads it through `Deref`.
    #[command(flatten)]
    pub replay: Settings<ReplaySection>,
    #[command(flatten)]
    pub common: CommonArgs,
    /// Do not start before this many subscribers listen to the telemetry.
    #[arg(long, default_value_t = 1)]
    pub wait_subscribers: usize,
}

impl std::ops::Deref for Args {
    type Target = ReplaySettings;
    fn deref(&self) -> &ReplaySettings {
        &self.replay
    }
}

pub fn main_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("replay", args, |args: Args| {
        let termination = Termination::install()?;
        let report = run_with(&args, &termination)?;
        runtime::say!(
            "replay: {} cycles, {} compared: {} matches, {} mismatches",
            report.cycles,
            report.compared,
            report.matches,
            report.mismatches
        );
        Ok(())
    })
}

/// Replays until the recording ends, a stop command comes, or `termination` is requested;
/// writes the facts file and returns the report. The process's `main` calls it with the
/// signal-driven termination; tests pass [`Termination::manual`].
pub fn run_with(args: &Args, termination: &Termination) -> Result<ReplayReport, Box<dyn Error>> {
    check_speed(args)?;
    let recording = Recording::load(&args.run, args.common.cycle)?;
    replay(args, &recording, termination)
}

fn check_speed(args: &Args) -> Result<(), Box<dyn Error>> {
    match args.problem() {
        None => Ok(()),
        Some((key, why)) => Err(format!("replay `{key}` {why}").into()),
    }
}

/// [`run_with`] of a recording already read (`args.run` only names it in the report).
pub fn replay(
    args: &Args,
    recording: &Recording,
    termination: &Termination,
) -> Result<ReplayReport, Box<dyn Error>> {
    check_speed(args)?;
    if recording.telemetry.is_empty() {
        return Err(format!("no telemetry to replay in {}", recording.describe()).into());
    }
    let (bus, scheduling) = args.common.start("replay")?;
    let report = replay_on(&bus, args, recording, termination)?;
    let counters = serde_json::to_value(&report)
        .map_err(|e| format!("encoding the replay's counters: {e}"))?;
    args.common.finish("replay", scheduling, counters);
    Ok(report)
}

/// [`replay`] on a bus already open, without the facts file.
pub fn replay_on(
    bus: &Bus,
    args: &Args,
    recording: &Recording,
    termination: &Termination,
) -> Result<ReplayReport, Box<dyn Error>> {
    replay_on_clock(bus, args, recording, termination, &MonotonicClock)
}

/// [`replay_on`] with the stamps and the pacing from `clock`.
pub fn replay_on_clock(
    bus: &Bus,
    args: &Args,
    recording: &Recording,
    termination: &Termination,
    clock: &impl Clock,
) -> Result<ReplayReport, Box<dyn Error>> {
    check_speed(args)?;
    let mut link = LinkSide::open(bus, 64)?;
    let mut player = Player {
        recording,
        compare: args.compare,
        comparison: Comparison::new(),
        speed: args.speed(),
        start_ns: None,
        next: 0,
        last_cycle: None,
        answered_published: 0,
    };
    let wait = args.common.wait;
    // Wait (on the event, with a timeout to notice signals) until the pipeline listens.
    link.wait_for_subscribers(
        args.wait_subscribers,
        &mut player,
        wait,
        clock,
        termination,
        |l| l.stopped_by_command(),
    )?;
    let timeout_ns = args.answer_timeout.as_nanos().min(u64::MAX as u128) as u64;
    let options = SourceOptions {
        strategy: wait,
        answer_timeout_ns: timeout_ns,
        stop_ends: true,
        max_cycles: None,
    };
    let (_, published) = run_source(&mut link, &mut player, options, clock, termination)?;
    let ended = |l: &LinkSide| l.stopped_by_command() || termination.requested();
    // The last cycle's answer (in lockstep already waited for).
    let deadline = clock.now_ns().saturating_add(timeout_ns);
    link.serve_until(&mut player, wait, clock, deadline, |l, _| {
        ended(l) || l.last_answered()
    })?;
    if ended(&link) {
        // Not a recorded cycle: its answer is not compared.
        player.compare = false;
        let last = player.next.checked_sub(1).map(|i| &recording.telemetry[i]);
        let mut t = stopped_after(last);
        t.header.stamps = Stamps::default();
        t.header.stamps.set(Stamp::TelemetryArrived, clock.now_ns());
        player.last_cycle = Some(t.header.cycle);
        link.publish(t, clock)?;
    }
    // Stopped by command: the link stays up, answering, until it is told to go (SIGTERM), as
    // sim-robot does.
    if link.stopped_by_command() {
        link.serve_until(&mut player, wait, clock, u64::MAX, |_, _| {
            termination.requested()
        })?;
    }
    let terminated = termination.requested();
    // iceoryx2 drops a publisher's unread samples with it: give the readers (logger, launcher)
    // time to take the last telemetry and cycle reports before the ports go.
    let linger_ns = args.linger.as_nanos().min(u64::MAX as u128) as u64;
    let end = clock.now_ns().saturating_add(linger_ns);
    link.serve_until(&mut player, wait, clock, end, |_, _| false)?;

    let c = &player.comparison;
    Ok(ReplayReport {
        cycles: published,
        compared: c.compared,
        matches: c.matches,
        mismatches: c.mismatches,
        first_mismatches: c.first_mismatches().to_vec(),
        recorded_cycles: recording.telemetry.len() as u64,
        answered: link.answered(),
        unanswered: published.saturating_sub(player.answered_published),
        not_recorded: c.not_recorded,
        compare: args.compare,
        speed: args.speed(),
        pacing: recording.pacing,
        stopped_by_command: link.stopped_by_command(),
        terminated,
        run: args.run.display().to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn arguments_parse_with_their_defaults() {
        let a = Args::try_parse_from(["replay", "--set", "run=runs/x"]).expect("parses");
        assert_eq!(a.speed(), 1.0);
        assert_eq!(a.wait_subscribers, 1);
        assert!(a.compare);
        assert_eq!(a.answer_timeout, Duration::from_secs(1));
        let a = Args::try_parse_from([
            "replay",
            "--set=run=r",
            "--set=lockstep=true",
            "--set=compare=false",
            "--wait-subscribers=3",
            "--set=answer_timeout=250ms",
            "--namespace=n",
        ])
        .expect("parses");
        assert_eq!((a.speed(), a.compare, a.wait_subscribers), (0.0, false, 3));
        assert_eq!(a.answer_timeout, Duration::from_millis(250));
        assert!(
            Args::try_parse_from(["replay"]).is_err(),
            "--run is required"
        );
    }
}
