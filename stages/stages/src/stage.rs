use shared_types::{Sample, SampleError, Stamp};

/// What a step made of its input.
#[derive(Debug, Clone, Copy)]
pub enum StepOutcome<O> {
    Publish(O),
    /// The input was refused (e.g. a NaN). `fallback` is published if given (a stop command).
    Refused {
        error: SampleError,
        fallback: Option<O>,
    },
}

/// A transform stage: state built from config, and one step from input sample to output sample.
/// Whoever drives it (the runtime's runner across processes, the in-process closed loop) owns
/// everything else: waiting, stamps, sequence numbers, publishing.
pub trait Stage {
    type Input: Sample;
    type Output: Sample;
    /// Stamps the runner sets on the way through (None: the stage has no point in the trail).
    const RECEIVED: Option<Stamp>;
    const PUBLISHED: Option<Stamp>;

    fn step(&mut self, input: &Self::Input) -> StepOutcome<Self::Output>;

    /// Called by the runner on an output just before it is published, with when its input was
    /// received and now: a stage with no point in the stamp trail records its times in its
    /// output here (the sensor). Nothing by default.
    fn stamp_output(_output: &mut Self::Output, _received_ns: u64, _published_ns: u64) {}
}

/// A stage that takes, beside its input, a second sample of the same cycle (the sensed
/// planner: the pose estimate and the scan of the same sample time). The runner pairs them by
/// `header.cycle`; when the side sample of a cycle does not come in time, it calls
/// [`Stage::step`] alone and the stage decides what that means (the planner keeps the last
/// scan's points).
pub trait SideStage: Stage {
    type Side: Sample;

    fn step_with_side(
        &mut self,
        input: &Self::Input,
        side: &Self::Side,
    ) -> StepOutcome<Self::Output>;
}
