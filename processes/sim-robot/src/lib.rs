//! The sim-robot node: the simulated microcontroller and robot (`stages::SimMicrocontroller`)
//! as the pipeline's link, on the cycle clock.

// A node's stderr is its log file in the run directory: `eprintln!` would panic when that
// cannot be written (a full disk), so nodes write through `runtime::say!`.
#![deny(clippy::print_stderr)]

pub mod node;
