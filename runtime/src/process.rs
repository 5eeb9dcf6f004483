use crate::{run_stage, CommonArgs, MonotonicClock, Stage, Termination};
use std::error::Error;
use std::ffi::OsString;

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
