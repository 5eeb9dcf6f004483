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

/// The hardware watchdog in a mission: the test build of `make -C firmware sim`
/// (build-stall-mission/, `-DTEST_STALL_AT_CYCLE=20`) hangs its loop, motors on, right after
/// cycle 20 started. A stall longer than the AVR watchdog's 250 ms is a reset on this board,
/// so a stall of 3 cycles ends as a reset mid-run does: serial-io sees the boot McuHello, sends
/// HostHello and Stop, the board's next Telemetry reports it stopped, and the run ends as a
/// fault (exit 3) with the reset in the events and the motors at PWM 0 since the reset.
#[test]
#[ignore = "needs `make -C firmware sim` (gcc-avr, avr-libc, arduino-core-avr, simavr, libsimavr-dev)"]
fn a_hung_firmware_loop_is_reset_by_the_watchdog_and_the_run_ends_stopped() {
    let runner = repo().join("firmware/build/apfnav-sim");
    let elf = repo().join("firmware/build-stall-mission/apfnav_mega.elf");
    assert!(
        runner.exists() && elf.exists(),
        "build the emulated firmware first: make -C firmware sim"
    );
    let dir = std::env::temp_dir().join(format!("apfnav-fw-stall-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch directory");
    let pty = dir.join("board.pty");
    let stats = dir.join("stats.json");
    let mut board = Command::new(&runner)
        .arg("--elf")
        .arg(&elf)
        .arg("--pty-link")
        .arg(&pty)
        .arg("--stats")
        .arg(&stats)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("the simavr runner starts");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while !pty.exists() {
        assert!(
            std::time::Instant::now() < deadline,
            "no pty from the runner"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let out = dir.join("run");
    let o = Command::new(EXE)
        .arg("--config")
        .arg(repo().join("launch.toml"))
        .args(["--swap", "link=serial", "--set"])
        .arg(format!("serial.port=\"{}\"", pty.display()))
        .args(["--quiet", "--max-duration", "120s"])
        .arg("--out")
        .arg(&out)
        .output()
        .expect("launcher runs");
    // The runner rewrites its stats every second of emulated time.
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let _ = board.kill();
    let _ = board.wait();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "a fault exits 3: {stderr}");
    let s: Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("summary.json")).expect("summary.json"),
    )
    .expect("json");
    assert_eq!(s["end_reason"], "fault", "{s}");
    assert_eq!(s["reached"], false, "{s}");
    assert_eq!(s["robot_stopped"], true, "{s}");
    let events = s["events"].to_string();
    assert!(
        events.contains("the microcontroller reset mid-run (link exit 75)")
            && events.contains("the board reports its wheels stopped"),
        "{s}"
    );
    let stats: Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).expect("runner stats"))
            .expect("json");
    assert_eq!(stats["boot_hellos"], 2, "one reset: {stats}");
    assert!(
        stats["pwm_max_before_last_boot"].as_i64().unwrap_or(0) > 50,
        "the motors were driven before the hang: {stats}"
    );
    assert_eq!(
        stats["pwm_max_since_last_boot"], 0,
        "motors off since the reset: {stats}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
