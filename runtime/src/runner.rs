use crate::{Clock, Input, Listener, Output, RuntimeError, Termination, WaitStrategy};
use shared_types::{Header, Sample, SampleError};
use stages::{SideStage, Stage, StepOutcome};
use std::time::Duration;

/// Why [`run_stage`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageExit {
    Terminated,
    /// `max_cycles` inputs were processed (benchmarks, tests).
    CycleLimit,
}

/// Counters a stage loop keeps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StageCounters {
    pub processed: u64,
    pub refused: u64,
    /// Inputs whose sequence number jumped (samples lost upstream or overwritten here).
    pub input_gaps: u64,
}

/// What every stage loop keeps across cycles.
#[derive(Debug, Default)]
struct Books {
    counters: StageCounters,
    last_seq: Option<u64>,
}

impl Books {
    /// Everything after a step: counts a jump in the input's sequence numbers, stamps the
    /// receive time, counts the outcome, and publishes the output (or a refusal's fallback)
    /// with the input's cycle and stamp trail and its own publish stamp.
    fn conclude<S: Stage>(
        &mut self,
        mut header: Header,
        outcome: StepOutcome<S::Output>,
        received_ns: u64,
        output: &mut Output<S::Output>,
        clock: &impl Clock,
        on_refused: &mut impl FnMut(&SampleError),
    ) -> Result<(), RuntimeError> {
        if let Some(prev) = self.last_seq {
            if header.seq != prev + 1 {
                self.counters.input_gaps += 1;
            }
        }
        self.last_seq = Some(header.seq);
        if let Some(stamp) = S::RECEIVED {
            header.stamps.set(stamp, received_ns);
        }
        let out = match outcome {
            StepOutcome::Publish(o) => {
                self.counters.processed += 1;
                Some(o)
            }
            StepOutcome::Refused { error, fallback } => {
                self.counters.refused += 1;
                on_refused(&error);
                fallback
            }
        };
        if let Some(mut o) = out {
            let h = o.header_mut();
            h.cycle = header.cycle;
            h.stamps = header.stamps;
            let published_ns = clock.now_ns();
            if let Some(stamp) = S::PUBLISHED {
                h.stamps.set(stamp, published_ns);
            }
            S::stamp_output(&mut o, received_ns, published_ns);
            output.publish(o)?;
        }
        Ok(())
    }
}

/// What a stage's process does on ports of its own around the steps (the planner: the goal
/// requests it takes between cycles, the goal statuses it publishes after each step). It must
/// not allocate or block.
pub trait StepHook<S: Stage> {
    /// What it counted, for the process's facts (beside the stage's counters).
    type Counters: serde::Serialize;
    /// The listener of the hook's own input, read between cycles: the stage's wait watches it
    /// beside the stage's input ([`Input::wait_beside`]). `None`: the hook has no input.
    fn beside(&self) -> Option<&Listener> {
        None
    }
    /// Reads the hook's own input. Called before the next step whenever its listener fired,
    /// or the wait could not tell (it spun, or the stage's input was already there): every
    /// sample notified before the stage's input is taken before that input's step, and the
    /// hook's input is not looked at on the cycle's path when nothing came on it.
    fn between_cycles(&mut self, _stage: &mut S) -> Result<(), RuntimeError> {
        Ok(())
    }
    fn after_step(&mut self, stage: &mut S) -> Result<(), RuntimeError>;
    fn counters(&self) -> Self::Counters;
}

/// No work around the steps.
pub struct NoHook;

impl<S: Stage> StepHook<S> for NoHook {
    type Counters = ();
    fn after_step(&mut self, _: &mut S) -> Result<(), RuntimeError> {
        Ok(())
    }
    fn counters(&self) {}
}

/// The loop of every transform stage. Per cycle it allocates nothing: the sample is read in
/// place, the step is a pure function, and the output is written into a loaned slot.
#[allow(clippy::too_many_arguments)]
pub fn run_stage<S: Stage>(
    stage: &mut S,
    input: &Input<S::Input>,
    output: &mut Output<S::Output>,
    strategy: WaitStrategy,
    clock: &impl Clock,
    termination: &Termination,
    max_cycles: Option<u64>,
    on_refused: impl FnMut(&SampleError),
) -> Result<(StageExit, StageCountersView), RuntimeError> {
    run_stage_with_hook(
        stage,
        &mut NoHook,
        input,
        output,
        strategy,
        clock,
        termination,
        max_cycles,
        on_refused,
    )
}

/// [`run_stage`] with `hook` called between cycles and after each step.
#[allow(clippy::too_many_arguments)]
pub fn run_stage_with_hook<S: Stage>(
    stage: &mut S,
    hook: &mut impl StepHook<S>,
    input: &Input<S::Input>,
    output: &mut Output<S::Output>,
    strategy: WaitStrategy,
    clock: &impl Clock,
    termination: &Termination,
    max_cycles: Option<u64>,
    mut on_refused: impl FnMut(&SampleError),
) -> Result<(StageExit, StageCountersView), RuntimeError> {
    let mut books = Books::default();
    // Wake up now and then even without data, to notice a termination request.
    const IDLE_WAKE: Duration = Duration::from_millis(100);
    loop {
        if termination.requested() {
            return Ok((StageExit::Terminated, StageCountersView(books.counters)));
        }
        if max_cycles.is_some_and(|m| books.counters.processed + books.counters.refused >= m) {
            return Ok((StageExit::CycleLimit, StageCountersView(books.counters)));
        }
        let woken = input.wait_beside(strategy, IDLE_WAKE, clock, hook.beside())?;
        if woken.beside_due() {
            hook.between_cycles(stage)?;
        }
        loop {
            let received_ns = clock.now_ns();
            let handled = input.with_next(|sample| {
                let header = *sample.header();
                let outcome = stage.step(sample);
                (header, outcome)
            })?;
            let Some((header, outcome)) = handled else {
                break;
            };
            books.conclude::<S>(header, outcome, received_ns, output, clock, &mut on_refused)?;
            hook.after_step(stage)?;
        }
    }
}

/// Read-only view of a stage loop's counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StageCountersView(StageCounters);

impl StageCountersView {
    pub fn processed(&self) -> u64 {
        self.0.processed
    }
    pub fn refused(&self) -> u64 {
        self.0.refused
    }
    pub fn input_gaps(&self) -> u64 {
        self.0.input_gaps
    }
}

/// What [`run_side_stage`] counted beyond [`StageCountersView`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SideCounters {
    /// Inputs stepped with their cycle's side sample.
    pub paired: u64,
    /// Inputs stepped alone: their cycle's side sample had not come within the side timeout.
    pub unpaired: u64,
}

/// The loop of a [`SideStage`] (the sensed planner): as [`run_stage`], and for each input the
/// side sample of the same `header.cycle`, waited for up to `side_timeout` on the side's
/// listener (the scan and the pose are computed in parallel from the same telemetry, so either
/// may come first). Without it in time the input is stepped alone ([`Stage::step`]). The side
/// samples are copied into one slot that is reused, so the loop allocates nothing.
#[allow(clippy::too_many_arguments)]
pub fn run_side_stage<S: SideStage>(
    stage: &mut S,
    input: &Input<S::Input>,
    side: &Input<S::Side>,
    output: &mut Output<S::Output>,
    strategy: WaitStrategy,
    clock: &impl Clock,
    termination: &Termination,
    side_timeout: Duration,
    max_cycles: Option<u64>,
    on_refused: impl FnMut(&SampleError),
) -> Result<(StageExit, StageCountersView, SideCounters), RuntimeError> {
    run_side_stage_with_hook(
        stage,
        &mut NoHook,
        input,
        side,
        output,
        strategy,
        clock,
        termination,
        side_timeout,
        max_cycles,
        on_refused,
    )
}

/// [`run_side_stage`] with `hook` called between cycles and after each step.
#[allow(clippy::too_many_arguments)]
pub fn run_side_stage_with_hook<S: SideStage>(
    stage: &mut S,
    hook: &mut impl StepHook<S>,
    input: &Input<S::Input>,
    side: &Input<S::Side>,
    output: &mut Output<S::Output>,
    strategy: WaitStrategy,
    clock: &impl Clock,
    termination: &Termination,
    side_timeout: Duration,
    max_cycles: Option<u64>,
    mut on_refused: impl FnMut(&SampleError),
) -> Result<(StageExit, StageCountersView, SideCounters), RuntimeError> {
    let mut books = Books::default();
    let mut pairing = SideCounters::default();
    let mut latest: Option<S::Side> = None;
    const IDLE_WAKE: Duration = Duration::from_millis(100);
    let side_timeout_ns = side_timeout.as_nanos().min(u64::MAX as u128) as u64;
    loop {
        if termination.requested() {
            return Ok((
                StageExit::Terminated,
                StageCountersView(books.counters),
                pairing,
            ));
        }
        if max_cycles.is_some_and(|m| books.counters.processed + books.counters.refused >= m) {
            return Ok((
                StageExit::CycleLimit,
                StageCountersView(books.counters),
                pairing,
            ));
        }
        let mut beside_due = input
            .wait_beside(strategy, IDLE_WAKE, clock, hook.beside())?
            .beside_due();
        loop {
            if beside_due {
                hook.between_cycles(stage)?;
                beside_due = false;
            }
            let received_ns = clock.now_ns();
            let Some(sample) = input.try_take()? else {
                break;
            };
            let header = *sample.header();
            let cycle = header.cycle;
            // The newest side sample up to this cycle; wait while it is older.
            let waited_from = clock.now_ns();
            loop {
                while let Some(s) = side.try_take()? {
                    latest = Some(s);
                }
                let have = latest.as_ref().map(|s| s.header().cycle);
                if have.is_some_and(|c| c >= cycle) {
                    break;
                }
                let spent = clock.now_ns().saturating_sub(waited_from);
                if spent >= side_timeout_ns || termination.requested() {
                    break;
                }
                beside_due |= side
                    .wait_beside(
                        strategy,
                        Duration::from_nanos(side_timeout_ns - spent),
                        clock,
                        hook.beside(),
                    )?
                    .beside_due();
            }
            if beside_due {
                hook.between_cycles(stage)?;
                beside_due = false;
            }
            let outcome = match latest.as_ref().filter(|s| s.header().cycle == cycle) {
                Some(s) => {
                    pairing.paired += 1;
                    stage.step_with_side(&sample, s)
                }
                None => {
                    pairing.unpaired += 1;
                    Stage::step(stage, &sample)
                }
            };
            books.conclude::<S>(header, outcome, received_ns, output, clock, &mut on_refused)?;
            hook.after_step(stage)?;
        }
    }
}
