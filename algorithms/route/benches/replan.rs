//! One full replan (A* + smoothing) and one rasterisation, on a 4 m x 4 m room and on a
//! 20 m x 20 m hall (1 M cells), both at 2 cm; prints the median and the fastest of the runs
//! and the median CPU time of the thread (on a shared machine the fastest is the least disturbed,
//! and the CPU time leaves out what the scheduler gave to others). Run:
//! `cargo bench -p route --bench replan`.

use route::{plan_route, ClearanceGrid, GridSpec, RouteSettings};
use std::hint::black_box;
use std::time::Instant;
use world::{Circle, Point2, Polygon, Wall, World};

fn p(x: f64, y: f64) -> Point2 {
    Point2::new(x, y)
}

/// This thread's CPU time: on a loaded machine it counts what the code costs, not the time
/// the scheduler gave to others.
fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid timespec for the call to write.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Median wall, fastest wall and median CPU milliseconds of `runs` calls.
fn time_ms(runs: usize, mut f: impl FnMut()) -> (f64, f64, f64) {
    let (mut wall, mut cpu): (Vec<f64>, Vec<f64>) = (0..runs)
        .map(|_| {
            let (t, c) = (Instant::now(), thread_cpu_s());
            f();
            (t.elapsed().as_secs_f64() * 1e3, (thread_cpu_s() - c) * 1e3)
        })
        .unzip();
    wall.sort_by(f64::total_cmp);
    cpu.sort_by(f64::total_cmp);
    (wall[runs / 2], wall[0], cpu[runs / 2])
}

/// The paper's three obstacles and a U in front of the goal, in a 4 m x 4 m room.
fn room() -> (World, Point2, Point2) {
    let mut world = World {
        circles: vec![
            Circle::new(p(0.73, 2.14), 0.05),
            Circle::new(p(1.48, 1.44), 0.05),
            Circle::new(p(2.14, 0.73), 0.05),
        ],
        polygons: vec![Polygon::new(vec![
            p(2.0, 2.0),
            p(3.2, 2.0),
            p(3.2, 3.2),
            p(2.0, 3.2),
            p(2.0, 3.0),
            p(3.0, 3.0),
            p(3.0, 2.2),
            p(2.0, 2.2),
        ])],
        ..World::default()
    };
    let corners = [p(-0.4, -0.4), p(3.6, -0.4), p(3.6, 3.6), p(-0.4, 3.6)];
    for i in 0..4 {
        world
            .walls
            .push(Wall::new(corners[i], corners[(i + 1) % 4], 0.05));
    }
    (world, p(0.0, 0.0), p(3.4, 2.6))
}

/// A 20 m x 20 m hall cut by nine walls with alternating gaps: the route snakes through it.
fn hall() -> (World, Point2, Point2) {
    let mut world = World::default();
    for k in 0..9 {
        let x = 2.0 * (k as f64 + 1.0);
        let (lo, hi) = if k % 2 == 0 { (0.0, 18.5) } else { (1.5, 20.0) };
        world.walls.push(Wall::new(p(x, lo), p(x, hi), 0.1));
    }
    let corners = [p(0.0, 0.0), p(20.0, 0.0), p(20.0, 20.0), p(0.0, 20.0)];
    for i in 0..4 {
        world
            .walls
            .push(Wall::new(corners[i], corners[(i + 1) % 4], 0.1));
    }
    (world, p(1.0, 1.0), p(19.0, 19.0))
}

fn bench(name: &str, world: &World, start: Point2, goal: Point2, runs: usize) {
    let settings = RouteSettings::default();
    let spec = GridSpec::covering(world, &[start, goal], 0.1, 0.02).expect("grid");
    let (raster_med, raster_min, raster_cpu) = time_ms(runs, || {
        drop(black_box(ClearanceGrid::from_world(spec, world, 0.5)))
    });
    let grid = ClearanceGrid::from_world(spec, world, 0.5);
    let route = plan_route(&grid, start, goal, &settings).expect("a route exists");
    let (plan_med, plan_min, plan_cpu) = time_ms(runs, || {
        black_box(plan_route(&grid, start, goal, &settings).ok());
    });
    println!(
        "{name}: {} x {} cells ({:.2} M); route {:.2} m, {} waypoints, {} cells expanded",
        spec.width,
        spec.height,
        spec.cells() as f64 / 1e6,
        route.length_m,
        route.waypoints.len(),
        route.expanded_cells
    );
    println!(
        "  rasterise: wall median {raster_med:.2} ms, fastest {raster_min:.2} ms; CPU median {raster_cpu:.2} ms"
    );
    println!(
        "  replan (A* + smoothing): wall median {plan_med:.2} ms, fastest {plan_min:.2} ms; CPU median {plan_cpu:.2} ms"
    );
}

fn main() {
    let (world, start, goal) = room();
    bench("room 4 m x 4 m at 2 cm", &world, start, goal, 21);
    let (world, start, goal) = hall();
    bench("hall 20 m x 20 m at 2 cm", &world, start, goal, 5);
}
