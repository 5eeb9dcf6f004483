//! A stage's hook input (the planner's goal requests) is read between cycles: when it was
//! notified, before the next input's step, and not on the cycles where nothing came on it.

use runtime::{
    run_stage_with_hook, Bus, Input, Listener, MonotonicClock, RuntimeError, StepHook, Termination,
    WaitStrategy,
};
use shared_types::{GoalSample, PoseEstimate, Stamp, Telemetry};
use stages::{Stage, StepOutcome};
use std::time::Duration;

/// Records, for each step, how many requests its hook had taken by then.
#[derive(Default)]
struct Probe {
    taken: u64,
    taken_at_step: Vec<u64>,
}

impl Stage for Probe {
    type Input = Telemetry;
    type Output = PoseEstimate;
    const RECEIVED: Option<Stamp> = Some(Stamp::OdometryReceived);
    const PUBLISHED: Option<Stamp> = Some(Stamp::OdometryPublished);

    fn step(&mut self, _: &Telemetry) -> StepOutcome<PoseEstimate> {
        self.taken_at_step.push(self.taken);
        StepOutcome::Publish(PoseEstimate::default())
    }
}

struct Requests {
    input: Input<GoalSample>,
    calls: u64,
    empty_calls: u64,
}

impl StepHook<Probe> for Requests {
    type Counters = ();
    fn beside(&self) -> Option<&Listener> {
        Some(self.input.listener())
    }
    fn between_cycles(&mut self, stage: &mut Probe) -> Result<(), RuntimeError> {
        self.calls += 1;
        let mut any = false;
        while self.input.try_take()?.is_some() {
            stage.taken += 1;
            any = true;
        }
        if !any {
            self.empty_calls += 1;
        }
        Ok(())
    }
    fn after_step(&mut self, _: &mut Probe) -> Result<(), RuntimeError> {
        Ok(())
    }
    fn counters(&self) {}
}

const CYCLES: u64 = 10;
/// The request goes out before this cycle's input.
const REQUEST_BEFORE: u64 = 4;

#[test]
fn a_hook_input_is_read_when_notified_before_the_next_step_and_not_every_cycle() {
    let ns = format!("hook{}", std::process::id());
    let feeder_ns = ns.clone();
    // The feeder: one input per cycle, each after the stage's output for the last one (so
    // the stage is waiting when it comes), and one request before cycle REQUEST_BEFORE.
    let feeder = std::thread::spawn(move || {
        let bus = Bus::open(&feeder_ns, "hook-feeder").expect("bus");
        let mut telemetry = bus.output::<Telemetry>().expect("output");
        let mut requests = bus.output::<GoalSample>().expect("requests");
        let poses = bus.input::<PoseEstimate>(16).expect("poses");
        while telemetry.subscriber_count() < 1 || requests.subscriber_count() < 1 {
            std::thread::sleep(Duration::from_millis(1));
        }
        for cycle in 0..CYCLES {
            std::thread::sleep(Duration::from_millis(20));
            if cycle == REQUEST_BEFORE {
                requests.publish(GoalSample::default()).expect("request");
                std::thread::sleep(Duration::from_millis(20));
            }
            let mut t = Telemetry::default();
            t.header.cycle = cycle;
            telemetry.publish(t).expect("publish");
            loop {
                poses
                    .wait(
                        WaitStrategy::Event,
                        Duration::from_secs(10),
                        &MonotonicClock,
                    )
                    .expect("wait");
                if poses.try_take().expect("take").is_some() {
                    break;
                }
            }
        }
    });
    let bus = Bus::open(&ns, "hook-stage").expect("bus");
    let input = bus.input::<Telemetry>(16).expect("input");
    let mut output = bus.output::<PoseEstimate>().expect("output");
    let mut hook = Requests {
        input: bus.input::<GoalSample>(16).expect("requests"),
        calls: 0,
        empty_calls: 0,
    };
    let mut stage = Probe::default();
    run_stage_with_hook(
        &mut stage,
        &mut hook,
        &input,
        &mut output,
        WaitStrategy::Event,
        &MonotonicClock,
        &Termination::manual(),
        Some(CYCLES),
        |e| panic!("refused: {e}"),
    )
    .expect("run");
    feeder.join().expect("feeder");

    // The request is taken before the step of the input that came after it, not later.
    let expected: Vec<u64> = (0..CYCLES)
        .map(|c| u64::from(c >= REQUEST_BEFORE))
        .collect();
    assert_eq!(stage.taken_at_step, expected);
    // It was read on its own wake-up. On the other cycles the wait watched the requests'
    // listener and saw nothing, so the requests were not looked at (reading them every cycle
    // would make `empty_calls` CYCLES). A wait that returns without watching (the input
    // already there, after a stall of this test's machine) may add an empty call, so the
    // bound leaves room for stalls on half the cycles.
    assert!(hook.calls >= 1);
    assert!(
        hook.empty_calls <= CYCLES / 2,
        "the requests were read on {} of {CYCLES} cycles with nothing on them",
        hook.empty_calls
    );
    drop((input, output, hook, bus));
    let _ = Bus::remove_namespace_segment(&ns);
}
