//! The route's map on the bus (`apfnav/map`): whichever process holds the route's memory (the
//! planner in the route variant, or the route process) publishes it through this port, after
//! the cycle's own sample, off the cycle's path.

use crate::{Bus, Output, RuntimeError};
use shared_types::MapSample;
use stages::RouteMemory;

/// The fewest cycles between two map samples: a scan map changes on most cycles while the robot
/// explores, and a map is up to 25 kB and one pass over the route grid to fill (a known map
/// never changes: it goes out once).
pub const MAP_EVERY_CYCLES: u64 = 5;

/// The map's port: a sample filled in place (allocated once) and when the last went out.
pub struct MapPort {
    out: Output<MapSample>,
    sample: Box<MapSample>,
    /// Cycles stepped since the last map, and the route memory's map changes then.
    cycles_since: u64,
    changes: Option<u64>,
    published: u64,
}

impl MapPort {
    pub fn open(bus: &Bus) -> Result<Self, RuntimeError> {
        Ok(Self {
            out: bus.output()?,
            sample: Box::default(),
            cycles_since: 0,
            changes: None,
            published: 0,
        })
    }

    /// After a step of `cycle`: the map on the first cycle, then when it changed and at least
    /// [`MAP_EVERY_CYCLES`] cycles after the last. Returns whether one went out.
    pub fn after_step(
        &mut self,
        memory: Option<&RouteMemory>,
        cycle: u64,
    ) -> Result<bool, RuntimeError> {
        self.cycles_since += 1;
        let Some(memory) = memory else {
            return Ok(false);
        };
        let changes = memory.map_changes();
        let due = match self.changes {
            None => true,
            Some(c) => c != changes && self.cycles_since >= MAP_EVERY_CYCLES,
        };
        if !due || !stages::fill_map_sample(memory, cycle, &mut self.sample) {
            return Ok(false);
        }
        self.sample.maps = (self.published + 1) as u32;
        self.out.publish(*self.sample)?;
        (self.cycles_since, self.changes) = (0, Some(changes));
        self.published += 1;
        Ok(true)
    }

    /// Maps published so far.
    pub fn published(&self) -> u64 {
        self.published
    }
}
