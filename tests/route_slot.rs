//! The route as a process of its own (`[route]` slot, `--swap route=builtin`), through the real
//! launcher: the route process plans and replans, the planner follows what it hands over with
//! each pose, and the run is `simulate --variant route`'s to 1 mm, known and sensed.

mod common;

use common::{repo, temp_dir, EXE};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn launch(out: &Path, sets: &[&str], swaps: &[&str]) -> Command {
    let mut c = Command::new(EXE);
    c.arg("--config")
        .arg(repo().join("launch.toml"))
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .arg("--max-duration")
        .arg("120s");
    for s in sets {
        c.arg("--set").arg(s);
    }
    for s in swaps {
        c.arg("--swap").arg(s);
    }
    c
}

/// A lockstep run with the route slot on; the launcher's exit must be its end reason's.
fn run(tag: &str, scenario: &str, sets: &[&str]) -> (Output, Value) {
    let out = temp_dir(tag);
    let mut all = vec![
        "sim.lockstep=true".to_string(),
        format!("scenario=\"{scenario}\""),
    ];
    all.extend(sets.iter().map(|s| s.to_string()));
    let all: Vec<&str> = all.iter().map(String::as_str).collect();
    let o = launch(&out, &all, &["route=builtin"])
        .output()
        .expect("launcher runs");
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap_or_else(|_| {
        panic!(
            "no summary.json: {}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )
    });
    let s: Value = serde_json::from_str(&text).expect("summary.json is JSON");
    let end_reason = s["end_reason"].as_str().unwrap_or_default().to_string();
    assert_eq!(
        o.status.code(),
        Some(launcher::exit::of_end_reason(&end_reason)),
        "launcher exit for {end_reason}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    (o, s)
}

fn f(v: &Value) -> f64 {
    v.as_f64().expect("a number")
}

fn simulate_route(scenario: &scenario::Scenario) -> mission::Outcome {
    let options = mission::MissionOptions {
        planner: apf::PlannerSettings {
            variant: apf::PlannerVariant::Route,
            ..apf::PlannerSettings::DEFAULT
        },
        ..mission::MissionOptions::EXPERIMENT_2
    };
    mission::simulate(scenario, &options).0
}

/// The end reason, the final pose to 1 mm, the cycles and the clearance are the in-process
/// run's; every process ended cleanly and nothing is left.
fn assert_matches_simulate(s: &Value, o: &mission::Outcome) {
    assert_eq!(s["end_reason"], o.end_reason.name(), "{s}");
    let (x, y) = (f(&s["final_pose"]["x_m"]), f(&s["final_pose"]["y_m"]));
    assert!((x - o.final_pose.x_m).abs() < 1e-3, "{s}\n{o:?}");
    assert!((y - o.final_pose.y_m).abs() < 1e-3, "{s}\n{o:?}");
    assert_eq!(s["cycles"].as_u64(), Some(o.cycles), "{s}\n{o:?}");
    assert!((f(&s["min_clearance_m"]) - o.min_clearance_m).abs() < 1e-6);
    for (slot, p) in s["processes"].as_object().expect("processes") {
        assert_eq!(p["exit"], "exit status: 0", "{slot}: {p}");
    }
    assert_eq!(s["leftover_resources"], serde_json::json!([]), "{s}");
    for slot in ["odometry", "route", "planner"] {
        assert_eq!(
            s["processes"][slot]["facts"]["counters"]["input_gaps"], 0,
            "{slot}: {s}"
        );
    }
}

fn log_of(s: &Value, process: &str) -> String {
    let dir = PathBuf::from(s["run_dir"].as_str().expect("run_dir"));
    std::fs::read_to_string(dir.join(format!("logs/{process}.log"))).expect("process log")
}

/// The routes as the log has them (`route.jsonl`).
fn routes(s: &Value) -> Vec<Value> {
    logged(s, "route")
}

/// The samples of one service as the log has them (`log/NAME.jsonl`).
fn logged(s: &Value, name: &str) -> Vec<Value> {
    let dir = PathBuf::from(s["run_dir"].as_str().expect("run_dir"));
    std::fs::read_to_string(dir.join(format!("log/{name}.jsonl")))
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).expect("JSON"))
        .map(|m| m["sample"].clone())
        .collect()
}

/// The U where the paper's planner stalls, known: no other key than the slot. The route process
/// plans the route, the planner follows it, and the run is the in-process one.
#[test]
fn the_route_slot_leaves_the_u_trap_as_simulate_does() {
    let file = "scenarios/u_trap.toml";
    let (_, s) = run("routeslot", file, &[]);
    let (scenario, _) = scenario::Scenario::load(&repo().join(file)).expect("scenario");
    let expected = simulate_route(&scenario);
    assert_eq!(expected.end_reason, mission::EndReason::GoalReached);
    assert_matches_simulate(&s, &expected);
    assert!(log_of(&s, "route").contains("waypoints planned"));
    assert!(log_of(&s, "planner").contains("following the route process"));
    let published = s["processes"]["route"]["facts"]["counters"]["routes_published"]
        .as_u64()
        .unwrap_or(0);
    assert!(published >= 1, "{s}");
    assert_eq!(
        routes(&s).len() as u64,
        published,
        "the routes are in the log"
    );
    let planner = &s["processes"]["planner"]["facts"]["counters"];
    assert_eq!(
        planner["routes_published"], 0,
        "the planner plans none: {planner}"
    );
    // The map goes out from where it is kept, the route process: a known one exactly once.
    let maps = logged(&s, "map");
    assert_eq!(maps.len(), 1, "one map of the known world");
    assert_eq!(maps[0]["source"], 1, "{}", maps[0]["source"]);
    assert_eq!(
        s["processes"]["route"]["facts"]["counters"]["maps_published"],
        1
    );
    assert_eq!(planner["maps_published"], 0, "{planner}");
}

/// The U seen only by the scanner: the route process maps each cycle's scan, replans as the U
/// appears, and the planner (whose obstacles come from the scan in the same sample) follows;
/// the run is the in-process one.
#[test]
fn the_route_slot_maps_a_sensed_u_trap_and_leaves_it_as_simulate_does() {
    let file = "scenarios/u_trap_sensed.toml";
    let (_, s) = run("routeslotsensed", file, &[]);
    let (scenario, _) = scenario::Scenario::load(&repo().join(file)).expect("scenario");
    let expected = simulate_route(&scenario);
    assert_eq!(expected.end_reason, mission::EndReason::GoalReached);
    assert_matches_simulate(&s, &expected);
    let counters = &s["processes"]["route"]["facts"]["counters"];
    let published = counters["routes_published"].as_u64().unwrap_or(0);
    assert!(published >= 2, "the start and a replan: {counters}");
    assert_eq!(routes(&s).len() as u64, published);
    assert!(log_of(&s, "route").contains("from the scans"));
    // The map from the scans, from the route process, as the walls come into view.
    let maps = logged(&s, "map");
    assert!(maps.len() >= 2, "{} maps", maps.len());
    let occupied = |m: &Value| m["occupied_cells"].as_u64().unwrap_or(0);
    assert!(
        occupied(&maps[maps.len() - 1]) > occupied(&maps[0]),
        "the map's obstacles grow: {} then {}",
        occupied(&maps[0]),
        occupied(&maps[maps.len() - 1])
    );
}

/// A sensed closed room around the start: the route process's first plan on the first scan
/// finds no path, and the planner ends the mission `unreachable` in that cycle (exit 2), the
/// robot never moving, as in process.
#[test]
fn no_path_through_the_route_slot_ends_unreachable_at_once() {
    let dir = temp_dir("routeslot-room");
    let file = dir.join("closed_room.toml");
    std::fs::write(
        &file,
        "perception = \"sensed\"\n[start]\nx_m = 1\ny_m = 1\n[goal]\nx_m = 3.5\ny_m = 1\n\
        [[walls]]\nfrom = [0, 0]\nto = [2, 0]\nthickness_m = 0.05\n\
        [[walls]]\nfrom = [2, 0]\nto = [2, 2]\nthickness_m = 0.05\n\
        [[walls]]\nfrom = [2, 2]\nto = [0, 2]\nthickness_m = 0.05\n\
        [[walls]]\nfrom = [0, 2]\nto = [0, 0]\nthickness_m = 0.05\n",
    )
    .expect("scenario written");
    let (o, s) = run("routeslotroom", &file.display().to_string(), &[]);
    assert_eq!(s["end_reason"], "unreachable", "{s}");
    assert_eq!(o.status.code(), Some(2));
    let (scenario, _) = scenario::Scenario::load(&file).expect("scenario");
    let expected = simulate_route(&scenario);
    assert_eq!(expected.end_reason, mission::EndReason::Unreachable);
    assert_matches_simulate(&s, &expected);
    assert!(
        s["events"].to_string().contains("no path to the goal"),
        "the reason is in the events: {s}"
    );
    let moved_m = (f(&s["final_pose"]["x_m"]) - 1.0).hypot(f(&s["final_pose"]["y_m"]) - 1.0);
    assert!(moved_m < 1e-6, "moved {moved_m} m");
}

/// The slot on with another variant asked for: the two keys contradict each other, and the
/// launcher says which before anything starts.
#[test]
fn the_route_slot_with_another_planner_variant_is_refused_naming_the_key() {
    let out = temp_dir("routeslot-variant");
    let o = launch(&out, &["planner.variant=\"escape\""], &["route=builtin"])
        .output()
        .expect("launcher runs");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("`planner.variant`"), "{err}");
    assert!(err.contains("route.impl"), "{err}");
}

/// A tour (a waypoint, then the goal round a circle) with the route slot on: the goal the
/// planner makes active next reaches the route process through the planner's goal status, and
/// is routed to from where the robot was then. Each goal ends as in `simulate --variant route`,
/// in the same order. The route for a new goal comes with a later pose than in process (the
/// planner pulls straight at the new goal in the cycles between).
#[test]
fn the_route_slot_routes_to_each_goal_the_planner_makes_active() {
    let dir = temp_dir("routeslot-tour");
    let file = dir.join("tour.toml");
    std::fs::write(
        &file,
        "[start]\nx_m = 0\ny_m = 0\n\
         [[waypoints]]\nx_m = 1.5\ny_m = 0\nprecision_radius_m = 0.2\n\
         [goal]\nx_m = 1.5\ny_m = 1.5\nprecision_radius_m = 0.1\n\
         [[circles]]\ncentre = [0.75, 0.75]\nradius_m = 0.2\n\
         [[circles]]\ncentre = [0.2, 1.8]\nradius_m = 0.1\n",
    )
    .expect("scenario written");
    let (_, s) = run("routeslottour", &file.display().to_string(), &[]);
    let (scenario, _) = scenario::Scenario::load(&file).expect("scenario");
    let expected = simulate_route(&scenario);
    assert_eq!(expected.end_reason, mission::EndReason::GoalReached);
    assert_eq!(s["end_reason"], "goal_reached", "{s}");
    let goals = s["goals"].as_array().expect("goals");
    assert_eq!(goals.len(), expected.goals.len(), "{s}");
    for (g, e) in goals.iter().zip(&expected.goals) {
        assert_eq!(g["outcome"], e.outcome, "{g}\n{e:?}");
        assert_eq!(g["id"].as_u64(), Some(e.id), "{g}");
        println!(
            "goal {}: {} after {} cycles (in process {}), estimated error {:.4} m (in process {:.4})",
            e.id,
            g["outcome"],
            g["cycles"],
            e.cycles,
            f(&g["estimated_error_m"]),
            e.estimated_error_m.unwrap_or(f64::NAN)
        );
    }
    let counters = &s["processes"]["route"]["facts"]["counters"];
    assert_eq!(counters["goals_routed"].as_u64(), Some(1), "{counters}");
    // Not compared: the cycles and the end pose. The status goes out right after the cycle's
    // setpoint, so it normally reaches the route process before the next pose, but on a loaded
    // machine it may come a cycle later (the planner pulls straight at the new goal meanwhile).
    let cycles = s["cycles"].as_u64().expect("cycles");
    let off_m = (f(&s["final_pose"]["x_m"]) - expected.final_pose.x_m)
        .hypot(f(&s["final_pose"]["y_m"]) - expected.final_pose.y_m);
    println!(
        "end: {cycles} cycles (in process {}), final pose {:.6} m from the in-process one",
        expected.cycles, off_m
    );
}
