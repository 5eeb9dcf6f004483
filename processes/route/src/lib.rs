//! The route node: pose estimate (and scan) in, the pose with the route in force out
//! (`stages::RouteStage`), served by the runtime's stage runner; each new route also goes out
//! on `route` for the log and the live view.

// A node's stderr is its log file in the run directory: `eprintln!` would panic when that
// cannot be written (a full disk), so nodes write through `runtime::say!`.
#![deny(clippy::print_stderr)]

pub mod node;
