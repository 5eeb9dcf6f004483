//! The map the route variant plans on, decimated to a fixed size (service `map`): for the log,
//! the pictures and the live view. The route's own grid may hold a million cells; this sample
//! holds at most [`MAX_MAP_SIDE`] x [`MAX_MAP_SIDE`], each the *maximum* occupancy of the grid
//! cells it covers, so an obstacle never vanishes in the decimation.

use crate::{Header, SampleError};
#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// The most cells a map sample has along each side.
pub const MAX_MAP_SIDE: usize = 160;
/// The most cells a map sample has.
pub const MAX_MAP_CELLS: usize = MAX_MAP_SIDE * MAX_MAP_SIDE;
/// A cell none of whose grid cells holds any evidence (never seen by a scan, or evidence
/// balanced: log-odds 0). Occupancy is 0..=100 otherwise.
pub const MAP_UNKNOWN: i8 = -1;
/// A cell that holds a grid cell the route treats as an obstacle (a known shape touches it, or
/// the scans made it occupied). Other cells carry the scans' occupancy probability, in percent
/// (a known world's free cells are 0).
pub const MAP_OCCUPIED: i8 = 100;

/// Where the map came from (`MapSample::source`).
pub const MAP_KNOWN: u32 = 1;
pub const MAP_SENSED: u32 = 2;

/// A decimated occupancy grid in the world frame: `width` x `height` square cells of `cell_m`,
/// row by row from the bottom (`origin`'s row), each cell's occupancy in percent (0 free, 100
/// occupied) or [`MAP_UNKNOWN`]. `header.cycle` is the cycle the map is as of.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("apfnav.MapSample.v1")
)]
pub struct MapSample {
    pub header: Header,
    /// [`MAP_KNOWN`] (the scenario's shapes rasterised) or [`MAP_SENSED`] (built from scans).
    pub source: u32,
    /// Cells per row and rows, each at most [`MAX_MAP_SIDE`].
    pub width: u32,
    pub height: u32,
    /// The route grid's cells per map cell along each side (1: not decimated).
    pub decimation: u32,
    /// The lower-left corner of cell (0, 0), metres in the world frame.
    pub origin_x_m: f64,
    pub origin_y_m: f64,
    /// The side of a cell (the route grid's resolution times `decimation`).
    pub cell_m: f64,
    /// Cells that are [`MAP_OCCUPIED`].
    pub occupied_cells: u32,
    /// How many maps the planner has published in this run, this one included.
    pub maps: u32,
    /// The first `width * height` are valid.
    pub cells: [i8; MAX_MAP_CELLS],
}

impl Default for MapSample {
    fn default() -> Self {
        Self {
            header: Header::default(),
            source: 0,
            width: 0,
            height: 0,
            decimation: 0,
            origin_x_m: 0.0,
            origin_y_m: 0.0,
            cell_m: 0.0,
            occupied_cells: 0,
            maps: 0,
            cells: [MAP_UNKNOWN; MAX_MAP_CELLS],
        }
    }
}

impl MapSample {
    /// The valid cells, row by row from the bottom.
    pub fn cells(&self) -> &[i8] {
        let n = (self.width as usize)
            .saturating_mul(self.height as usize)
            .min(MAX_MAP_CELLS);
        &self.cells[..n]
    }

    /// Rejects an unknown source, a side above [`MAX_MAP_SIDE`], a non-finite or non-positive
    /// geometry, and a cell outside `-1..=100`.
    pub fn check(&self) -> Result<(), SampleError> {
        let refuse = |field, value| {
            Err(SampleError {
                sample: "map",
                field,
                value,
            })
        };
        if !matches!(self.source, MAP_KNOWN | MAP_SENSED) {
            return refuse("source", f64::from(self.source));
        }
        for (field, side) in [("width", self.width), ("height", self.height)] {
            if side as usize > MAX_MAP_SIDE {
                return refuse(field, f64::from(side));
            }
        }
        for (field, v) in [
            ("origin_x_m", self.origin_x_m),
            ("origin_y_m", self.origin_y_m),
        ] {
            if !v.is_finite() {
                return refuse(field, v);
            }
        }
        if !(self.cell_m.is_finite() && self.cell_m > 0.0) {
            return refuse("cell_m", self.cell_m);
        }
        if let Some(c) = self
            .cells()
            .iter()
            .find(|&&c| !(c == MAP_UNKNOWN || (0..=100).contains(&c)))
        {
            return refuse("cells", f64::from(*c));
        }
        Ok(())
    }
}

// Serialized with only the valid cells (serde has no arrays above 32, and a small map should
// not carry 25,600 entries).
impl serde::Serialize for MapSample {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("MapSample", 11)?;
        st.serialize_field("header", &self.header)?;
        st.serialize_field("source", &self.source)?;
        st.serialize_field("width", &self.width)?;
        st.serialize_field("height", &self.height)?;
        st.serialize_field("decimation", &self.decimation)?;
        st.serialize_field("origin_x_m", &self.origin_x_m)?;
        st.serialize_field("origin_y_m", &self.origin_y_m)?;
        st.serialize_field("cell_m", &self.cell_m)?;
        st.serialize_field("occupied_cells", &self.occupied_cells)?;
        st.serialize_field("maps", &self.maps)?;
        st.serialize_field("cells", self.cells())?;
        st.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{offset_of, size_of};

    /// A layout change here must bump the version in the type name.
    #[test]
    fn the_map_sample_layout_is_pinned() {
        assert_eq!(offset_of!(MapSample, source), 80);
        assert_eq!(offset_of!(MapSample, origin_x_m), 96);
        assert_eq!(offset_of!(MapSample, cell_m), 112);
        assert_eq!(offset_of!(MapSample, occupied_cells), 120);
        assert_eq!(offset_of!(MapSample, maps), 124);
        assert_eq!(offset_of!(MapSample, cells), 128);
        assert_eq!(size_of::<MapSample>(), 128 + MAX_MAP_CELLS);
    }

    #[test]
    fn a_map_with_a_bad_cell_side_or_source_is_refused_naming_the_field() {
        let mut m = MapSample {
            source: MAP_SENSED,
            width: 2,
            height: 2,
            decimation: 1,
            cell_m: 0.02,
            ..Default::default()
        };
        m.cells[..4].copy_from_slice(&[0, 100, MAP_UNKNOWN, 37]);
        assert_eq!(m.check(), Ok(()));
        m.cells[3] = 101;
        assert_eq!(m.check().map_err(|e| e.field), Err("cells"));
        m.cells[3] = 0;
        m.width = 161;
        assert_eq!(m.check().map_err(|e| e.field), Err("width"));
        m.width = 2;
        m.cell_m = 0.0;
        assert_eq!(m.check().map_err(|e| e.field), Err("cell_m"));
        m.cell_m = 0.02;
        m.source = 0;
        assert_eq!(m.check().map_err(|e| e.field), Err("source"));
    }
}
