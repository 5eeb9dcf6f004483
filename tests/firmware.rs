//! Hardware in the loop, emulated: the Arduino firmware (firmware/) runs in simavr as an
//! ATmega2560 at 16 MHz in real time, its UART0 on a pseudo-terminal, with the motors, encoders
//! and robot simulated around it; the real serial-io and the whole pipeline drive it.
//!
//! Needs the AVR toolchain and simavr (`make -C firmware sim`), so it is ignored by default;
//! `.ci/run` builds the firmware and runs it with `cargo test -p launcher --test firmware --
//! --ignored`. It takes a real-time mission, about 30 s.

mod common;

use common::{repo, EXE};
use serde_json::Value;
use std::process::Command;

#[test]
#[ignore = "needs `make -C firmware sim` (gcc-avr, avr-libc, arduino-core-avr, simavr, libsimavr-dev)"]
fn experiment_2_reaches_the_goal_with_the_real_firmware_in_the_loop() {
    assert!(
        repo().join("firmware/build/apfnav-sim").exists(),
        "build the emulated firmware first: make -C firmware sim"
    );
    let out = std::env::temp_dir().join(format!("apfnav-fw-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(EXE)
        .arg("--config")
        .arg(repo().join("launch.toml"))
        .args([
            "--swap",
            "link=firmware-emulated",
            "--quiet",
            "--max-duration",
            "120s",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .expect("launcher runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("summary.json")).expect("summary.json"),
    )
    .expect("json");
    assert_eq!(s["reached"], true, "{s}");
    assert_eq!(s["config"]["link"], "firmware-emulated");
    // Scored on the emulated robot's true pose.
    assert!(s["goal_error_m"].as_f64().unwrap_or(9.0) < 0.3, "{s}");
    assert!(s["min_clearance_m"].as_f64().unwrap_or(0.0) > 0.3, "{s}");
    assert_eq!(s["robot_stopped"], true, "{s}");
    assert_eq!(s["leftover_resources"], serde_json::json!([]), "{s}");
    // The firmware's own figures, from the emulator: PI period and UART timing.
    let stats: Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("facts/mcu-stats.json")).expect("runner stats"),
    )
    .expect("json");
    let pi = stats["pi_period_us"]["mean"].as_f64().unwrap_or(0.0);
    assert!((pi - 33_000.0).abs() < 100.0, "emulated PI period {pi} us");
    assert_eq!(stats["mcu_bad_frames"], 0, "{stats}");
    assert_eq!(stats["host_bad_frames"], 0, "{stats}");
}
