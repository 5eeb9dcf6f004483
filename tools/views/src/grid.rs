//! The route's map as a `foxglove.Grid` on `/map`, in the world frame just under the route and
//! the trail: one `occupancy` field per cell (INT8: 0..=100 percent, 100 an obstacle to the
//! route, -1 unknown), row by row from the bottom, as the map sample holds it.

use crate::foxglove::{time, FRAME_ID};
use base64::Engine;
use serde_json::{json, Value};
use shared_types::MapSample;

/// The map's channel.
pub const MAP_TOPIC: &str = "/map";
pub const GRID_SCHEMA_NAME: &str = "foxglove.Grid";
/// Below the route line (z = 0.01) and the trail, so both stay visible over it.
const MAP_Z_M: f64 = -0.005;
/// `foxglove.NumericType` INT8.
const INT8: u32 = 2;

/// The official JSON Schema of `foxglove.Grid` (`@foxglove/schemas` 2.1.0, vendored as the
/// others are by `schemas/foxglove/update.sh`).
pub fn grid_schema() -> Value {
    // Checked in and parsed by this crate's tests: valid JSON.
    serde_json::from_str(include_str!("../schemas/foxglove/Grid.json")).unwrap_or(Value::Null)
}

/// The `foxglove.Grid` of `map`, stamped `ns`.
pub fn map_grid(ns: u64, map: &MapSample) -> Value {
    let bytes: Vec<u8> = map.cells().iter().map(|&c| c as u8).collect();
    json!({
        "timestamp": time(ns),
        "frame_id": FRAME_ID,
        "pose": {
            "position": { "x": map.origin_x_m, "y": map.origin_y_m, "z": MAP_Z_M },
            "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 },
        },
        "column_count": map.width,
        "cell_size": { "x": map.cell_m, "y": map.cell_m },
        "row_stride": map.width,
        "cell_stride": 1,
        "fields": [{ "name": "occupancy", "offset": 0, "type": INT8 }],
        "data": base64::engine::general_purpose::STANDARD.encode(bytes),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use base64::Engine;

    /// The grid has every field the official schema requires, and its data decodes back to the
    /// map's cells, row by row from the bottom, unknown as -1.
    #[test]
    fn the_map_grid_carries_the_cells_in_the_world_frame() {
        let mut map = MapSample {
            source: shared_types::MAP_SENSED,
            width: 3,
            height: 2,
            decimation: 2,
            origin_x_m: -1.0,
            origin_y_m: 0.5,
            cell_m: 0.04,
            ..Default::default()
        };
        map.cells[..6].copy_from_slice(&[0, 100, -1, 20, 0, 100]);
        let v = map_grid(2_500_000_000, &map);
        let schema = grid_schema();
        assert_eq!(schema["title"], GRID_SCHEMA_NAME);
        for key in schema["required"].as_array().expect("required") {
            assert!(v.get(key.as_str().expect("a name")).is_some(), "{key}");
        }
        assert_eq!(v["frame_id"], "world");
        assert_eq!(v["timestamp"]["sec"], 2);
        assert_eq!(v["column_count"], 3);
        assert_eq!(v["pose"]["position"]["x"], -1.0);
        assert_eq!(v["cell_size"]["y"], 0.04);
        let data = base64::engine::general_purpose::STANDARD
            .decode(v["data"].as_str().expect("base64"))
            .expect("decodes");
        let cells: Vec<i8> = data.iter().map(|&b| b as i8).collect();
        assert_eq!(cells, [0, 100, -1, 20, 0, 100]);
    }
}
