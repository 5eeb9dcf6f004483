//! The logger: subscribes to every service and writes each sample, as it arrives, to
//! `DIR/run.mcap` (one `json` channel per service with a `jsonschema` schema, a `/world`
//! channel with the scenario, the scenario and launch files attached; Foxglove, `mcap` CLI,
//! Python's `mcap` package) and to one JSON Lines file per service under `DIR/log/`
//! (pandas: `pd.read_json(path, lines=True)`; jq).
//! It counts received samples against the publishers' sequence numbers, so a gap is reported
//! instead of silently missing.

mod gaps;
pub mod mcap_sink;
pub mod node;
pub mod schema;
mod sink;

pub use gaps::GapCounter;
pub use sink::JsonLinesSink;
