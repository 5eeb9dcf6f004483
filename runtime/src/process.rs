use crate::{
    run_side_stage_then, run_stage_then, CommonArgs, MonotonicClock, RuntimeError, SideStage,
    Stage, Termination,
};
use shared_types::Sample;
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
    serve(
        common,
        process,
        stage,
        None::<fn(&mut S) -> Option<shared_types::Command>>,
    )
}

/// [`serve_stage`] with a second output: after each cycle's output, `extra` is asked for a
/// sample to publish on its own service (the planner's route, when it changed).
pub fn serve_stage_with_extra<S: Stage, E: Sample>(
    common: &CommonArgs,
    process: &str,
    stage: &mut S,
    extra: impl FnMut(&mut S) -> Option<E>,
) -> Result<(), Box<dyn Error>> {
    serve(common, process, stage, Some(extra))
}

fn serve<S: Stage, E: Sample>(
    common: &CommonArgs,
    process: &str,
    stage: &mut S,
    extra: Option<impl FnMut(&mut S) -> Option<E>>,
) -> Result<(), Box<dyn Error>> {
    let termination = Termination::install()?;
    let (bus, scheduling) = common.start(process)?;
    let input = bus.input::<S::Input>(16)?;
    let mut output = bus.output::<S::Output>()?;
    let mut after = extra_publisher(&bus, extra)?;
    let (_, counters) = run_stage_then(
        stage,
        &input,
        &mut output,
        common.wait,
        &MonotonicClock,
        &termination,
        None,
        |e| crate::say!("{process}: {e}"),
        &mut after,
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

/// The `after` of a runner that publishes what `extra` hands it on the bus (nothing without).
fn extra_publisher<S, E: Sample>(
    bus: &crate::Bus,
    extra: Option<impl FnMut(&mut S) -> Option<E>>,
) -> Result<impl FnMut(&mut S) -> Result<(), RuntimeError>, RuntimeError> {
    let mut port = match extra {
        Some(f) => Some((f, bus.output::<E>()?)),
        None => None,
    };
    Ok(move |stage: &mut S| {
        if let Some((f, out)) = port.as_mut() {
            if let Some(sample) = f(stage) {
                out.publish(sample)?;
            }
        }
        Ok(())
    })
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
    serve_side(
        common,
        process,
        stage,
        side_timeout,
        None::<fn(&mut S) -> Option<shared_types::Command>>,
    )
}

/// [`serve_side_stage`] with a second output, as [`serve_stage_with_extra`].
pub fn serve_side_stage_with_extra<S: SideStage, E: Sample>(
    common: &CommonArgs,
    process: &str,
    stage: &mut S,
    side_timeout: Duration,
    extra: impl FnMut(&mut S) -> Option<E>,
) -> Result<(), Box<dyn Error>> {
    serve_side(common, process, stage, side_timeout, Some(extra))
}

fn serve_side<S: SideStage, E: Sample>(
    common: &CommonArgs,
    process: &str,
    stage: &mut S,
    side_timeout: Duration,
    extra: Option<impl FnMut(&mut S) -> Option<E>>,
) -> Result<(), Box<dyn Error>> {
    let termination = Termination::install()?;
    let (bus, scheduling) = common.start(process)?;
    let side = bus.input::<S::Side>(16)?;
    let input = bus.input::<S::Input>(16)?;
    let mut output = bus.output::<S::Output>()?;
    let mut after = extra_publisher(&bus, extra)?;
    let (_, counters, pairing) = run_side_stage_then(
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
        &mut after,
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
