use crate::{run_side_stage, run_stage, CommonArgs, MonotonicClock, SideStage, Stage, Termination};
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

/// Everything a transform-stage process does besides its step: signals, scheduling, the bus,
/// its input and output ports, the loop, and the facts file at the end.
pub fn serve_stage<S: Stage>(
    common: &CommonArgs,
    process: &str,
    stage: &mut S,
) -> Result<(), Box<dyn Error>> {
    let termination = Termination::install()?;
    let (bus, scheduling) = common.start(process)?;
    let input = bus.input::<S::Input>(16)?;
    let mut output = bus.output::<S::Output>()?;
    let (_, counters) = run_stage(
        stage,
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
        crate::StageCounters {
            processed: counters.processed(),
            refused: counters.refused(),
            input_gaps: counters.input_gaps(),
        },
    );
    Ok(())
}

/// [`serve_stage`] for a [`SideStage`]: also subscribes to the side service and pairs each
/// input with the side sample of its cycle ([`run_side_stage`]). How many inputs went without
/// theirs is printed at the end (a count, not a per-cycle line).
pub fn serve_side_stage<S: SideStage>(
    common: &CommonArgs,
    process: &str,
    stage: &mut S,
    side_timeout: Duration,
) -> Result<(), Box<dyn Error>> {
    let termination = Termination::install()?;
    let (bus, scheduling) = common.start(process)?;
    let side = bus.input::<S::Side>(16)?;
    let input = bus.input::<S::Input>(16)?;
    let mut output = bus.output::<S::Output>()?;
    let (_, counters, pairing) = run_side_stage(
        stage,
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
        crate::StageCounters {
            processed: counters.processed(),
            refused: counters.refused(),
            input_gaps: counters.input_gaps(),
        },
    );
    Ok(())
}
