//! The logger: subscribes to every service and writes each sample, as it arrives, to
//! `DIR/run.mcap` (one `json` channel per service with a `jsonschema` schema, a `/world`
//! channel with the scenario, the scenario and launch files attached; Foxglove, `mcap` CLI,
//! Python's `mcap` package) and to one JSON Lines file per service under `DIR/log/`
//! (pandas: `pd.read_json(path, lines=True)`; jq). The MCAP file also has channels in
//! Foxglove's well-known schemas for the 3D panel: see [`foxglove`].
//! It counts received samples against the publishers' sequence numbers, so a gap is reported
//! instead of silently missing: in the counters, and as a `gap` message on the `/log_gaps` MCAP
//! channel.
//!
//! A restarted logger (same arguments) keeps what the previous instance wrote: it appends to the
//! JSON Lines files (after removing a cut last line), goes on counting after the last sequence
//! number they hold, so the gap it reports is what was lost while no logger ran, and writes its
//! MCAP file to the first free name of `run.mcap`, `run.1.mcap`, `run.2.mcap`, ...

// A node's stderr is its log file in the run directory: `eprintln!` would panic when that
// cannot be written (a full disk), so nodes write through `runtime::say!`.
#![deny(clippy::print_stderr)]

pub mod foxglove;
mod gaps;
pub mod mcap_sink;
pub mod node;
mod recorder;
pub mod schema;
pub mod settings;
mod sink;

pub use gaps::{Gap, GapCounter};
pub use settings::{LoggerSection, LoggerSettings};
pub use sink::{JsonLinesSink, Resumed};
