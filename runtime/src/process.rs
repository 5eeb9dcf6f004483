use crate::{
    run_side_stage_with_hook, run_stage_with_hook, Bus, CommonArgs, MonotonicClock, NoHook,
    RuntimeError, SideStage, Stage, StepHook, Termination,
};
use std::error::Error;
use std::ffi::OsString;
use std::time::Duration;

/// A process's `main`: parses its arguments, runs it, turns an error into a message naming the
/// process and exit code 1.
pub fn entry<A: clap::Parser>(
    process: &str,
    args: impl IntoIterator<Item = OsString>,
    run: impl FnOnce(A) -> Result<(), Box<dyn Error>>,
) -> i32 {
    let args = match A::try_parse_from(args) {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return e.exit_code();
        }
    };
    match run(args) {
        Ok(()) => 0,
        Err(e) => {
            crate::say!("{process}: error: {e}");
            if e.downcast_ref::<crate::CannotWrite>().is_some() {
                crate::EXIT_CANNOT_WRITE
            } else if e.downcast_ref::<crate::McuReset>().is_some() {
                crate::EXIT_MCU_RESET
            } else {
                1
            }
        }
    }
}

/// A stage's counters in its facts, and its hook's beside them.
#[derive(serde::Serialize)]
struct HookedCounters<C> {
    #[serde(flatten)]
    stage: crate::StageCounters,
    #[serde(flatten)]
    hook: C,
}

/// Everything a transform-stage process does besides its step: signals, scheduling, the bus,
/// its input and output ports, the loop, and the facts file at the end.
pub fn serve_stage<S: Stage>(
    common: &CommonArgs,
    process: &str,
    stage: &mut S,
) -> Result<(), Box<dyn Error>> {
    serve_stage_with_hook(common, process, stage, |_| Ok(NoHook))
}

/// [`serve_stage`] with a [`StepHook`] on ports of its own, opened by `hook` on the process's
/// bus; its counters go into the facts beside the stage's.
pub fn serve_stage_with_hook<S: Stage, H: StepHook<S>>(
    common: &CommonArgs,
    process: &str,
    stage: &mut S,
    hook: impl FnOnce(&Bus) -> Result<H, RuntimeError>,
) -> Result<(), Box<dyn Error>> {
    let termination = Termination::install()?;
    let (bus, scheduling) = common.start(process)?;
    let input = bus.input::<S::Input>(16)?;
    let mut output = bus.output::<S::Output>()?;
    let mut hook = hook(&bus)?;
    let (_, counters) = run_stage_with_hook(
        stage,
        &mut hook,
        &input,
        &mut output,
        common.wait,
        &MonotonicClock,
        &termination,
        None,
        |e| crate::say!("{process}: {e}"),
    )?;
    common.finish(
        process,
        scheduling,
        HookedCounters {
            stage: crate::StageCounters {
                processed: counters.processed(),
                refused: counters.refused(),
                input_gaps: counters.input_gaps(),
            },
            hook: hook.counters(),
        },
    );
    Ok(())
}

/// [`serve_stage`] for a [`SideStage`]: also subscribes to the side service and pairs each
/// input with the side sample of its cycle ([`crate::run_side_stage`]). How many inputs went
/// without theirs is printed at the end (a count, not a per-cycle line).
pub fn serve_side_stage<S: SideStage>(
    common: &CommonArgs,
    process: &str,
    stage: &mut S,
    side_timeout: Duration,
) -> Result<(), Box<dyn Error>> {
    serve_side_stage_with_hook(common, process, stage, side_timeout, |_| Ok(NoHook))
}

/// [`serve_side_stage`] with a [`StepHook`], as [`serve_stage_with_hook`].
pub fn serve_side_stage_with_hook<S: SideStage, H: StepHook<S>>(
    common: &CommonArgs,
    process: &str,
    stage: &mut S,
    side_timeout: Duration,
    hook: impl FnOnce(&Bus) -> Result<H, RuntimeError>,
) -> Result<(), Box<dyn Error>> {
    let termination = Termination::install()?;
    let (bus, scheduling) = common.start(process)?;
    let side = bus.input::<S::Side>(16)?;
    let input = bus.input::<S::Input>(16)?;
    let mut output = bus.output::<S::Output>()?;
    let mut hook = hook(&bus)?;
    let (_, counters, pairing) = run_side_stage_with_hook(
        stage,
        &mut hook,
        &input,
        &side,
        &mut output,
        common.wait,
        &MonotonicClock,
        &termination,
        side_timeout,
        None,
        |e| crate::say!("{process}: {e}"),
    )?;
    crate::say!(
        "{process}: {} inputs paired with their {} sample, {} without (stepped on the last one)",
        pairing.paired,
        <S::Side as shared_types::Sample>::SERVICE,
        pairing.unpaired
    );
    common.finish(
        process,
        scheduling,
        HookedCounters {
            stage: crate::StageCounters {
                processed: counters.processed(),
                refused: counters.refused(),
                input_gaps: counters.input_gaps(),
            },
            hook: hook.counters(),
        },
    );
    Ok(())
}
