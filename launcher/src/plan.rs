//! Which processes a launch file asks for, and the command line of each.
//!
//! No setting travels as a flag: every process reads its own section of the run's resolved
//! launch file (`--launch`, also in `$APFNAV_LAUNCH`). The command line carries only the wiring:
//! the namespace, scenario and cycle, the facts file, core, priority and wait, and what only
//! the launcher knows (subscriber counts, the run directory's pty and truth file).

use crate::config::{Implementation, Launch, RestartPolicy};
use crate::supervisor::ProcessSpec;
use runtime::{LAUNCH_ENV, NAMESPACE_ENV};
use std::path::{Path, PathBuf};

/// The virtual microcontroller's pseudo-terminal (a symlink in the run directory).
pub const MCU_PTY: &str = "mcu.pty";
/// The simavr runner of the Arduino firmware, relative to the launch file.
pub const FIRMWARE_RUNNER: &str = "firmware/build/apfnav-sim";
/// The virtual microcontroller's true pose, one `cycle x y theta` line per cycle.
pub const TRUTH_FILE: &str = "truth.txt";
/// The resolved launch file in the run directory, which every process reads.
pub const LAUNCH_FILE: &str = "launch.toml";

pub struct Plan {
    pub specs: Vec<ProcessSpec>,
}

fn builtin(
    slot: &'static str,
    exe: &Path,
    common: &[String],
    extra: Vec<String>,
    restart: RestartPolicy,
    max_restarts: u32,
    env: &[(String, String)],
) -> ProcessSpec {
    let mut args = vec!["__process".to_string(), slot.to_string()];
    args.extend_from_slice(common);
    args.extend(extra);
    ProcessSpec {
        slot,
        program: exe.to_path_buf(),
        args,
        env: env.to_vec(),
        restart,
        max_restarts,
    }
}

#[allow(clippy::too_many_arguments)]
fn slot_spec(
    slot: &'static str,
    implementation: Implementation,
    command: &[String],
    core: Option<usize>,
    priority: Option<i32>,
    wait: crate::config::WaitKind,
    restart: RestartPolicy,
    max_restarts: u32,
    extra: Vec<String>,
    ctx: &SpecContext,
) -> Option<ProcessSpec> {
    match implementation {
        // A remote slot's process runs on the other host; the bridge stands in for it here.
        Implementation::Off | Implementation::Remote => None,
        Implementation::External => Some(ProcessSpec {
            slot,
            program: PathBuf::from(&command[0]),
            args: command[1..].to_vec(),
            env: ctx.env.clone(),
            restart,
            max_restarts,
        }),
        _ => {
            let mut common = ctx.common.clone();
            if let Some(c) = core {
                common.extend(["--core".into(), c.to_string()]);
            }
            if let Some(p) = priority {
                common.extend(["--fifo-priority".into(), p.to_string()]);
            }
            common.extend([
                "--wait".into(),
                wait.strategy().name().into(),
                "--facts".into(),
                ctx.facts_dir
                    .join(format!("{slot}.json"))
                    .display()
                    .to_string(),
            ]);
            Some(builtin(
                slot,
                &ctx.exe,
                &common,
                extra,
                restart,
                max_restarts,
                &ctx.env,
            ))
        }
    }
}

struct SpecContext {
    exe: PathBuf,
    common: Vec<String>,
    env: Vec<(String, String)>,
    facts_dir: PathBuf,
}

/// `sensor` is the range sensor's implementation for this run's scenario
/// ([`Launch::sensor_implementation`]); when it is on, the planner subscribes to its scans.
pub fn plan(
    launch: &Launch,
    namespace: &str,
    run_dir: &Path,
    telemetry_subscribers: usize,
    sensor: Implementation,
) -> Result<Plan, String> {
    let c = &launch.config;
    let exe = std::env::current_exe().map_err(|e| format!("cannot find my own executable: {e}"))?;
    let scenario = launch.scenario_path();
    let cycle = humantime::format_duration(c.cycle)
        .to_string()
        .replace(' ', "");
    let launch_file = run_dir.join(LAUNCH_FILE).display().to_string();
    let ctx = SpecContext {
        exe,
        common: vec![
            "--namespace".into(),
            namespace.into(),
            "--scenario".into(),
            scenario.display().to_string(),
            "--cycle".into(),
            cycle.clone(),
            "--launch".into(),
            launch_file.clone(),
        ],
        env: vec![
            (NAMESPACE_ENV.into(), namespace.into()),
            ("APFNAV_SCENARIO".into(), scenario.display().to_string()),
            ("APFNAV_CYCLE".into(), cycle),
            ("APFNAV_RUN_DIR".into(), run_dir.display().to_string()),
            (LAUNCH_ENV.into(), launch_file.clone()),
        ],
        facts_dir: run_dir.join("facts"),
    };
    let mut specs = Vec::new();
    let l = &c.logger;
    specs.extend(slot_spec(
        "logger",
        l.implementation,
        &l.command,
        l.core,
        l.priority,
        l.wait,
        l.restart,
        l.max_restarts,
        vec![
            "--out".into(),
            run_dir.display().to_string(),
            // The run's copy of the launch file, attached to run.mcap.
            "--launch-file".into(),
            launch_file,
        ],
        &ctx,
    ));
    let f = &c.foxglove;
    specs.extend(slot_spec(
        "foxglove",
        f.implementation,
        &f.command,
        f.core,
        f.priority,
        f.wait,
        f.restart,
        f.max_restarts,
        // The bound address goes to the run directory (foxglove.addr).
        vec!["--out".into(), run_dir.display().to_string()],
        &ctx,
    ));
    let p = &c.planner;
    let sensor_on = sensor != Implementation::Off;
    let scan_args = || {
        // A cycle's scan is waited for up to the cycle's wall-clock length.
        let wall_cycle = c.cycle.div_f64(c.sim.time_scale.max(1e-3));
        vec![
            "--with-scan".to_string(),
            "--scan-wait".into(),
            format!("{}us", wall_cycle.as_micros().max(1)),
            // The launcher's hang bound: the planner never plans past it on a stale scan.
            format!("--max-scan-age-cycles={}", c.hang_cycles()),
        ]
    };
    let planner_args = match (c.route_on(), sensor_on) {
        // The scan comes with the route process's sample: the planner waits on nothing else.
        (true, true) => vec![
            "--route-from-bus".to_string(),
            format!("--max-scan-age-cycles={}", c.hang_cycles()),
        ],
        (true, false) => vec!["--route-from-bus".to_string()],
        (false, true) => scan_args(),
        (false, false) => Vec::new(),
    };
    specs.extend(slot_spec(
        "planner",
        p.implementation,
        &p.command,
        p.core,
        p.priority,
        p.wait,
        p.restart,
        p.max_restarts,
        planner_args,
        &ctx,
    ));
    // The route process after the planner (which reads its samples) and before odometry
    // (whose poses it reads); it pairs each pose with its scan as the sensed planner would.
    let r = &c.route;
    specs.extend(slot_spec(
        "route",
        r.implementation,
        &r.command,
        r.core,
        r.priority,
        r.wait,
        r.restart,
        r.max_restarts,
        if sensor_on { scan_args() } else { Vec::new() },
        &ctx,
    ));
    let o = &c.odometry;
    specs.extend(slot_spec(
        "odometry",
        o.implementation,
        &o.command,
        o.core,
        o.priority,
        o.wait,
        o.restart,
        o.max_restarts,
        Vec::new(),
        &ctx,
    ));
    // The sensor before the link: the link waits for every telemetry reader, the sensor's too.
    let r = &c.sensor;
    specs.extend(
        slot_spec(
            "sensor",
            sensor,
            &r.command,
            r.core,
            r.priority,
            r.wait,
            r.restart,
            r.max_restarts,
            Vec::new(),
            &ctx,
        )
        .map(|mut spec| {
            if sensor == Implementation::Builtin {
                spec.args[1] = "range-sensor".to_string();
            }
            spec
        }),
    );
    // The bridge starts before the link, so that it sees the first cycle and, with a remote
    // slot, the other host is there before the robot moves.
    let z = &c.zenoh;
    let remote: Vec<String> = c
        .remote_slots()
        .into_iter()
        .flat_map(|slot| ["--remote".to_string(), slot.to_string()])
        .collect();
    specs.extend(slot_spec(
        "zenoh",
        z.implementation,
        &z.command,
        z.core,
        z.priority,
        z.wait,
        z.restart,
        z.max_restarts,
        remote,
        &ctx,
    ));
    let k = &c.link;
    let serial = &c.serial;
    // serial-io's port is the pty in the run directory when the far end is simulated.
    let serial_args = |port: Option<String>| {
        let mut args = vec![format!("--wait-subscribers={telemetry_subscribers}")];
        if let Some(port) = port {
            args.extend([
                "--set".into(),
                format!("port={}", toml::Value::String(port)),
            ]);
        }
        args
    };
    let pty = || Some(run_dir.join(MCU_PTY).display().to_string());
    let link = |process: &str, args: Vec<String>| {
        slot_spec(
            "link",
            Implementation::Builtin,
            &k.command,
            k.core,
            k.priority,
            k.wait,
            k.restart,
            k.max_restarts,
            args,
            &ctx,
        )
        .map(|mut spec| {
            spec.args[1] = process.to_string();
            spec
        })
    };
    match k.implementation {
        Implementation::Sim => {
            specs.extend(link(
                "sim-robot",
                vec![format!("--wait-subscribers={telemetry_subscribers}")],
            ));
        }
        Implementation::VirtualSerial => {
            // The "hardware": a simulated microcontroller behind a pseudo-terminal, its wire
            // at the host's baud.
            let mut args = vec![
                "__process".to_string(),
                "virtual-mcu".to_string(),
                "--pty-link".into(),
                run_dir.join(MCU_PTY).display().to_string(),
                "--truth".into(),
                run_dir.join(TRUTH_FILE).display().to_string(),
                format!("--baud={}", serial.baud),
            ];
            args.extend(ctx.common.iter().cloned());
            args.extend([
                "--facts".into(),
                ctx.facts_dir.join("mcu.json").display().to_string(),
            ]);
            specs.push(ProcessSpec {
                slot: "mcu",
                program: ctx.exe.clone(),
                args,
                env: ctx.env.clone(),
                restart: RestartPolicy::Never,
                max_restarts: 0,
            });
            specs.extend(link("serial-io", serial_args(pty())));
        }
        Implementation::Serial => {
            specs.extend(link("serial-io", serial_args(None)));
        }
        Implementation::FirmwareEmulated => {
            // The real firmware in an emulated ATmega2560, its UART on a pty.
            let runner = launch.base_dir.join(FIRMWARE_RUNNER);
            if !runner.exists() {
                return Err(format!(
                    "link.impl = \"firmware-emulated\" needs {}: build it with `make -C firmware sim` \
                     (Debian packages gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev libsimavrparts1)",
                    runner.display()
                ));
            }
            specs.push(ProcessSpec {
                slot: "mcu",
                program: runner,
                args: vec![
                    "--pty-link".into(),
                    run_dir.join(MCU_PTY).display().to_string(),
                    "--truth".into(),
                    run_dir.join(TRUTH_FILE).display().to_string(),
                    "--stats".into(),
                    ctx.facts_dir.join("mcu-stats.json").display().to_string(),
                ],
                env: ctx.env.clone(),
                restart: RestartPolicy::Never,
                max_restarts: 0,
            });
            specs.extend(link("serial-io", serial_args(pty())));
        }
        Implementation::Replay => {
            specs.extend(link(
                "replay",
                vec![format!("--wait-subscribers={telemetry_subscribers}")],
            ));
        }
        _ => {
            specs.extend(slot_spec(
                "link",
                k.implementation,
                &k.command,
                k.core,
                k.priority,
                k.wait,
                k.restart,
                k.max_restarts,
                Vec::new(),
                &ctx,
            ));
        }
    }
    Ok(Plan { specs })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn launch(sets: &[&str], swaps: &[&str]) -> Launch {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let swaps: Vec<String> = swaps.iter().map(|s| s.to_string()).collect();
        let text = include_str!("../../launch.toml");
        Launch::parse(text, "launch.toml", PathBuf::from("."), &sets, &swaps).expect("valid")
    }

    /// Settings reach the processes through the launch file only: the command lines carry the
    /// wiring and `--launch`, never a setting's flag.
    #[test]
    fn processes_get_the_launch_file_not_their_settings_as_flags() {
        let run_dir = Path::new("/run/x");
        for (sets, swaps) in [
            (&["planner.vortex=false", "sim.time_scale=20"][..], &[][..]),
            (&["sim.lockstep=true"][..], &["link=virtual-serial"][..]),
            (&[][..], &["link=serial"][..]),
            (
                &["replay.run=\"r\"", "replay.lockstep=true"][..],
                &["link=replay"][..],
            ),
        ] {
            let plan =
                plan(&launch(sets, swaps), "ns", run_dir, 3, Implementation::Off).expect("plan");
            for spec in &plan.specs {
                let line = spec.command_line();
                for flag in [
                    "--vortex",
                    "--predict",
                    "--lag-compensation",
                    "--time-scale",
                    "--lockstep",
                    "--speed",
                    "--noise",
                    "--seed",
                    "--watchdog-cycles",
                    "--stale-setpoint-cycles",
                    "--hello-timeout",
                    "--run",
                ] {
                    assert!(!line.contains(flag), "{line}");
                }
                assert!(line.contains("--launch /run/x/launch.toml"), "{line}");
                assert!(spec
                    .env
                    .contains(&(LAUNCH_ENV.to_string(), "/run/x/launch.toml".to_string())));
            }
        }
        let plan = plan(
            &launch(&[], &["link=virtual-serial"]),
            "ns",
            run_dir,
            3,
            Implementation::Off,
        )
        .expect("plan");
        let link = plan.specs.iter().find(|s| s.slot == "link").expect("link");
        assert!(
            link.command_line()
                .contains("--set port=\"/run/x/mcu.pty\""),
            "{}",
            link.command_line()
        );
    }

    /// With the route slot on, the route process starts after the planner (which reads its
    /// samples) and before odometry (whose poses it reads); the planner is told to follow it,
    /// and with a sensor on the route process takes the scans, not the planner.
    #[test]
    fn the_route_slot_starts_the_route_process_and_the_planner_follows_it() {
        let run_dir = Path::new("/run/x");
        let off = plan(&launch(&[], &[]), "ns", run_dir, 3, Implementation::Builtin).expect("plan");
        assert!(off.specs.iter().all(|s| s.slot != "route"));
        let planner = off
            .specs
            .iter()
            .find(|s| s.slot == "planner")
            .expect("planner");
        assert!(!planner.command_line().contains("--route-from-bus"));
        let on = plan(
            &launch(&[], &["route=builtin"]),
            "ns",
            run_dir,
            3,
            Implementation::Builtin,
        )
        .expect("plan");
        let slots: Vec<&str> = on.specs.iter().map(|s| s.slot).collect();
        let at = |slot: &str| slots.iter().position(|s| *s == slot).expect(slot);
        assert!(
            at("planner") < at("route") && at("route") < at("odometry"),
            "{slots:?}"
        );
        let line = |slot: &str| on.specs[at(slot)].command_line();
        assert!(
            line("route").contains("__process route"),
            "{}",
            line("route")
        );
        assert!(line("route").contains("--with-scan"), "{}", line("route"));
        assert!(
            line("planner").contains("--route-from-bus"),
            "{}",
            line("planner")
        );
        assert!(
            !line("planner").contains("--with-scan"),
            "{}",
            line("planner")
        );
    }
}
