//! Prints the outcome of the paper's three experiments on the simulated robot:
//! `cargo run --release -p mission --example experiments`.
use mission::{simulate, MissionOptions};
use scenario::Scenario;

fn main() {
    let scenario = Scenario::paper();
    for (name, opts) in [
        ("experiment 1 (no vortex)", MissionOptions::EXPERIMENT_1),
        ("experiment 2 (all features)", MissionOptions::EXPERIMENT_2),
        ("experiment 3 (no prediction)", MissionOptions::EXPERIMENT_3),
    ] {
        let (o, records) = simulate(&scenario, &opts);
        println!(
            "{name}: {:?} after {} cycles ({:.1} s), final ({:.3}, {:.3}), goal error {:.3} m, min centre distance {:.3} m, vortex cycles {}, odometry ({:.3}, {:.3})",
            o.end_reason, o.cycles, o.duration_s, o.final_pose.x_m, o.final_pose.y_m, o.goal_error_m,
            o.min_centre_distance_m, o.vortex_cycles, o.odometry_pose.x_m, o.odometry_pose.y_m
        );
        if std::env::args().any(|a| a == "-v") {
            for r in records.iter().step_by(4) {
                let p = r.true_pose();
                println!(
                    "  c{:3} true ({:.3},{:.3},{:.2}) sp ({:.2},{:.2}) F ({:.2},{:.2}) v{} d {:.3}",
                    r.telemetry.header.cycle,
                    p.x_m,
                    p.y_m,
                    p.theta_rad,
                    r.setpoint.wheels.right_rad_s,
                    r.setpoint.wheels.left_rad_s,
                    r.setpoint.force_x,
                    r.setpoint.force_y,
                    r.setpoint.vortex_active,
                    r.setpoint.distance_to_goal_m
                );
            }
        }
    }
}
