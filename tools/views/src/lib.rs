//! The run's samples as a viewer sees them, in one place so that every output that shows a run
//! (the logger's run.mcap, the live Foxglove bridge) has the same channels, schemas and
//! messages: [`schema`] holds the JSON Schemas of the samples (and of `/world`, `/log_gaps`),
//! [`foxglove`] the conversion to Foxglove's well-known messages, and [`derived`] which of
//! those messages a sample produces, [`goal`] the `/goal_status` channel, [`grid`] the route's
//! map on `/map`. Pure: no transport,
//! no files.

pub mod derived;
pub mod foxglove;
pub mod goal;
pub mod grid;
pub mod schema;
