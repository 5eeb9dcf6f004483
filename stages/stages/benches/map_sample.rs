//! Filling the map sample (`stages::fill_map_sample`, what the planner's hook publishes on
//! `apfnav/map`): on the sensed room with a door after ten scans (its 2 m-bordered map), and
//! on a known 20 m x 20 m world at 2 cm (1 M grid cells, the largest the route grids get).
//! Prints the median and the fastest of the runs (on a shared machine the fastest is the least
//! disturbed). Run: `cargo bench -p stages --bench map_sample`.

use kinematics::Pose2;
use scenario::Scenario;
use shared_types::MapSample;
use stages::{fill_map_sample, PlannerConfig, RouteMemory, SensorStage};
use std::time::Instant;

fn memory(s: &Scenario) -> RouteMemory {
    let config = PlannerConfig {
        variant: apf::PlannerVariant::Route,
        ..PlannerConfig::from_scenario(s, true, 0.48)
    };
    RouteMemory::plan(&config, s)
}

/// Median and fastest milliseconds of `runs` fills.
fn time_ms(runs: usize, memory: &RouteMemory, out: &mut MapSample) -> (f64, f64) {
    let mut ms: Vec<f64> = (0..runs)
        .map(|i| {
            let t = Instant::now();
            assert!(fill_map_sample(memory, i as u64, out));
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    (ms[runs / 2], ms[0])
}

fn report(what: &str, memory: &RouteMemory, out: &mut MapSample) {
    let spec = *memory.grid().expect("a grid").spec();
    let (median, fastest) = time_ms(50, memory, out);
    println!(
        "{what}: {} x {} grid cells -> {} x {} map cells (decimation {}): median {median:.3} ms, fastest {fastest:.3} ms",
        spec.width, spec.height, out.width, out.height, out.decimation
    );
}

fn main() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let (room, _) =
        Scenario::load(&root.join("scenarios/room_door_sensed.toml")).expect("the sensed room");
    let mut sensed = memory(&room);
    let mut sensor = SensorStage::new(room.sensor, room.world());
    let start = room.start_pose();
    for k in 0..10 {
        let pose = Pose2::new(start.x_m + 0.05 * f64::from(k), start.y_m, start.theta_rad);
        sensed.take_scan(&sensor.scan_from(pose), pose);
    }
    let mut out = Box::<MapSample>::default();
    report("sensed room, 10 scans", &sensed, &mut out);
    let hall = Scenario::parse(
        "[start]\nx_m = 0\ny_m = 0\n[goal]\nx_m = 19.5\ny_m = 19.5\n\
         [[circles]]\ncentre = [10, 10]\nradius_m = 0.5\n",
        "hall",
    )
    .expect("valid")
    .0;
    report("known 20 m x 20 m", &memory(&hall), &mut out);
}
