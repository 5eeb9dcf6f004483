//! The range-sensor node: telemetry in (the simulated robot's true pose at the cycle's sample
//! time), one scan of the scenario's world out (`stages::SensorStage`, `plant::Scanner`),
//! served by the runtime's stage runner.

// A node's stderr is its log file in the run directory: `eprintln!` would panic when that
// cannot be written (a full disk), so nodes write through `runtime::say!`.
#![deny(clippy::print_stderr)]

pub mod node;
