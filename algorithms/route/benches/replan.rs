//! One full replan (A* + smoothing) and one rasterisation, on a 4 m x 4 m room and on a
//! 20 m x 20 m hall (1 M cells), both at 2 cm; one 360-beam scan into the log-odds map
//! (`ScanMap::integrate`, 4 m range), and a replan on the map the scans built; prints the median and the fastest of the runs
//! and the median CPU time of the thread (on a shared machine the fastest is the least disturbed,
//! and the CPU time leaves out what the scheduler gave to others). Run:
//! `cargo bench -p route --bench replan`.

use route::{
    plan_route, Beam, ClearanceGrid, GridSpec, OccupancyModel, Replanner, RouteSettings, ScanMap,
};
use std::hint::black_box;
use std::time::Instant;
use world::{Circle, Point2, Polygon, Ray, Wall, World};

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

/// A noiseless 360-beam scan of `world` from `from` (4 m range), as the route stage builds it.
fn scan(world: &World, from: Point2) -> Vec<Beam> {
    (0..360)
        .map(|i| {
            let ray = Ray::new(from, f64::from(i).to_radians());
            let hit = world.ray_cast_m(&ray, 4.0);
            Beam {
                from,
                to: ray.at(hit.unwrap_or(4.0)),
                hit: hit.is_some(),
            }
        })
        .collect()
}

/// The room mapped from scans: the first scan into an unknown map (every return new), then a
/// scan from a nearby pose into the map built so far (the cycle's usual case), then a replan on
/// that map with buffers kept (the route stage's replan).
fn bench_scans(world: &World, start: Point2, goal: Point2, runs: usize) {
    let settings = RouteSettings::default();
    let spec = GridSpec::covering(&World::default(), &[start, goal], 2.0, 0.02).expect("grid");
    let interest_m = settings.comfortable_m() + 0.02;
    let first = scan(world, start);
    let next = scan(world, Point2::new(start.x_m + 0.05, start.y_m + 0.03));
    let (first_med, first_min, first_cpu) = time_ms(runs, || {
        let mut map = ScanMap::new(spec, interest_m, OccupancyModel::DEFAULT);
        black_box(map.integrate(first.iter().copied()));
    });
    let mut map = ScanMap::new(spec, interest_m, OccupancyModel::DEFAULT);
    map.integrate(first.iter().copied());
    let (next_med, next_min, next_cpu) = time_ms(runs, || {
        black_box(map.integrate(next.iter().copied()));
    });
    let mut replanner = Replanner::with_capacity(spec.cells(), 2 * (spec.width + spec.height));
    let facts = replanner
        .plan(map.clearance(), start, goal, &settings)
        .expect("a route on the map");
    let (plan_med, plan_min, plan_cpu) = time_ms(runs, || {
        black_box(replanner.plan(map.clearance(), start, goal, &settings).ok());
    });
    println!(
        "room mapped from 360-beam scans: {} x {} cells ({:.2} M); route {:.2} m, {} cells expanded",
        spec.width,
        spec.height,
        spec.cells() as f64 / 1e6,
        facts.length_m,
        facts.expanded_cells
    );
    println!(
        "  first scan into an unknown map (includes making the map): wall median {first_med:.2} ms, fastest {first_min:.2} ms; CPU median {first_cpu:.2} ms"
    );
    println!(
        "  a scan into the map built so far: wall median {next_med:.3} ms, fastest {next_min:.3} ms; CPU median {next_cpu:.3} ms"
    );
    println!(
        "  replan on that map (buffers kept): wall median {plan_med:.2} ms, fastest {plan_min:.2} ms; CPU median {plan_cpu:.2} ms"
    );
}

fn main() {
    let (world, start, goal) = room();
    bench("room 4 m x 4 m at 2 cm", &world, start, goal, 21);
    bench_scans(&world, start, goal, 21);
    let (world, start, goal) = hall();
    bench("hall 20 m x 20 m at 2 cm", &world, start, goal, 5);
}
