//! The sim-robot process: the simulated microcontroller and robot on the far side of the link.
//!
//! It owns the cycle clock, as the firmware does: each cycle it drives the robot, publishes the
//! telemetry, and takes the setpoints the pipeline sends back; they act from the next cycle
//! boundary. Between cycles it blocks on the setpoint event, never spins or sleeps blindly.
//! The loop is `runtime::run_source` on a `runtime::LinkSide`; this file is the robot's part.

use clap::Parser;
use plant::SimSettings;
use runtime::{
    run_source, Clock, CommonArgs, LinkHandler, LinkSide, MonotonicClock, Pace, Settings,
    SimSection, Source, SourceOptions, Termination,
};
use scenario::Scenario;
use shared_types::{SetpointSample, Stamp, Telemetry};
use stages::{Received, SimMicrocontroller};
use std::ffi::OsString;

#[derive(Debug, Parser)]
#[command(name = "sim-robot", about = "Simulated microcontroller and robot")]
pub struct Args {
    /// The `[sim]` table of the launch file (`time_scale`, `lockstep`, `noise`, `seed`,
    /// `actuation_delay_cycles`, `watchdog_cycles`, `max_cycles`); `args.lockstep` reads it
    /// through `Deref`.
    #[command(flatten)]
    pub sim: Settings<SimSection>,
    #[command(flatten)]
    pub common: CommonArgs,
    /// Do not start driving before this many subscribers listen to the telemetry.
    #[arg(long, default_value_t = 1)]
    pub wait_subscribers: usize,
}

impl std::ops::Deref for Args {
    type Target = SimSettings;
    fn deref(&self) -> &SimSettings {
        &self.sim
    }
}

pub fn main_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("sim-robot", args, run)
}

/// The simulated robot as a link's source: one `run_cycle` per cycle, setpoints to its latch.
struct Robot {
    mcu: SimMicrocontroller,
    lockstep: bool,
    wall_cycle_ns: u64,
    next_cycle_ns: Option<u64>,
}

impl LinkHandler for Robot {
    fn on_stop(&mut self, _now_ns: u64) {
        self.mcu.stop();
    }

    fn on_setpoint(&mut self, s: &SetpointSample, _received_ns: u64) -> Option<u64> {
        match self.mcu.receive(s) {
            Ok(Received::Latched) => {}
            // As the board does: not latched, no cycle report (it was not applied); the
            // watchdog counts the cycle as one without a setpoint.
            Ok(Received::Aged {
                answers_cycle,
                age_cycles,
            }) => {
                let aged = self.mcu.aged_setpoints();
                if aged <= 5 || aged.is_multiple_of(100) {
                    runtime::say!(
                        "sim-robot: setpoint answering cycle {answers_cycle} refused, \
                         {age_cycles} cycles old at cycle {} (at most {} allowed); {aged} so far",
                        self.mcu.cycle(),
                        link_protocol::MAX_SETPOINT_AGE_CYCLES
                    );
                }
                return None;
            }
            Err(e) => runtime::say!("sim-robot: {e}; wheels commanded to zero"),
        }
        Some(0)
    }
}

impl Source for Robot {
    fn pace(&mut self, now_ns: u64, stopped: bool) -> Pace {
        // Once stopped, lockstep falls back to the clock: nobody answers a stopped robot's
        // cycles, and running them flat out would flood the readers.
        if self.lockstep && !stopped {
            self.next_cycle_ns = Some(now_ns);
            return Pace::Lockstep;
        }
        let next = self
            .next_cycle_ns
            .map_or(now_ns, |t| t + self.wall_cycle_ns);
        self.next_cycle_ns = Some(next);
        Pace::At(next)
    }

    fn produce(&mut self) -> Option<Telemetry> {
        Some(self.mcu.run_cycle())
    }
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    args.sim.check()?;
    let (scenario, _) = Scenario::load(&args.common.scenario)?;
    let termination = Termination::install()?;
    let (bus, scheduling) = args.common.start("sim-robot")?;
    let mut link = LinkSide::open(&bus, 16)?;
    let cycle_s = args.common.cycle.as_secs_f64();
    let clock = MonotonicClock;
    let mut robot = Robot {
        mcu: SimMicrocontroller::new(args.sim.config(&scenario, cycle_s)),
        lockstep: args.lockstep,
        wall_cycle_ns: args.sim.wall_cycle_ns(cycle_s),
        next_cycle_ns: None,
    };
    let wait = args.common.wait;
    // Wait (on the event, with a timeout to notice signals) until the pipeline listens.
    link.wait_for_subscribers(
        args.wait_subscribers,
        &mut robot,
        wait,
        &clock,
        &termination,
        |_| false,
    )?;
    let options = SourceOptions {
        strategy: wait,
        answer_timeout_ns: 1_000_000_000,
        stop_ends: false,
        max_cycles: args.sim.max_cycles,
    };
    let (_, cycles) = run_source(&mut link, &mut robot, options, &clock, &termination)?;
    // Whatever ended the loop, the robot ends stopped.
    let mcu = &mut robot.mcu;
    mcu.stop();
    let mut last = mcu.run_cycle();
    last.header
        .stamps
        .set(Stamp::TelemetryArrived, clock.now_ns());
    link.publish_unstamped(last)?;
    let counters = runtime::LinkCounters {
        cycles,
        watchdog_trips: mcu.latch().watchdog_trips(),
        rejected_setpoints: mcu.rejected_setpoints(),
        stopped_by_command: link.stopped_by_command(),
    };
    // The link's common counters, and the setpoints refused for their age.
    let mut facts = serde_json::to_value(counters)?;
    facts["aged_setpoints"] = mcu.aged_setpoints().into();
    args.common.finish("sim-robot", scheduling, facts);
    Ok(())
}
