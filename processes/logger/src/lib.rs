//! The logger: subscribes to every service and writes each sample, as it arrives, to one JSON
//! Lines file per service under `DIR/log/` (pandas: `pd.read_json(path, lines=True)`; jq).
//! It counts received samples against the publishers' sequence numbers, so a gap is reported
//! instead of silently missing.

mod gaps;
pub mod node;
mod sink;

pub use gaps::GapCounter;
pub use sink::JsonLinesSink;
