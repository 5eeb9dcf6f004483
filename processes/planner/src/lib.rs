//! The planner node: pose estimate in, setpoints out (`stages::PlannerStage`), served by the
//! runtime's stage runner.

// A node's stderr is its log file in the run directory: `eprintln!` would panic when that
// cannot be written (a full disk), so nodes write through `runtime::say!`.
#![deny(clippy::print_stderr)]

pub mod goals;
pub mod node;
