use super::*;

const GOOD: &str =
    "cycle = \"480ms\"\nscenario = \"scenarios/paper.toml\"\n\n[planner]\nvortex = true\n";

fn parse(text: &str, sets: &[&str], swaps: &[&str]) -> Result<Launch, ConfigError> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let swaps: Vec<String> = swaps.iter().map(|s| s.to_string()).collect();
    Launch::parse(text, "launch.toml", PathBuf::from("."), &sets, &swaps)
}

#[test]
fn the_shipped_launch_file_is_valid() {
    let text = include_str!("../../../launch.toml");
    let l = parse(text, &[], &[]).expect("launch.toml");
    assert_eq!(l.config.cycle, Duration::from_millis(480));
    assert_eq!(l.config.link.implementation, Implementation::Sim);
    assert!(l.config.planner.vortex && l.config.odometry.predict);
}

#[test]
fn overrides_reach_their_keys() {
    let l = parse(
        GOOD,
        &[
            "planner.vortex=false",
            "odometry.predict=false",
            "cycle=10ms",
            "sim.time_scale=20",
        ],
        &["link=sim"],
    )
    .expect("valid");
    assert!(!l.config.planner.vortex);
    assert!(!l.config.odometry.predict);
    assert_eq!(l.config.cycle, Duration::from_millis(10));
    assert_eq!(l.config.sim.time_scale, 20.0);
}

/// Every malformed or contradictory file is refused, and the message names the key (and, for
/// the file itself, the line).
#[test]
fn bad_launch_files_are_refused_with_key_and_line() {
    // (what, file text, --set, --swap, words the message must contain)
    type Case<'a> = (
        &'a str,
        &'a str,
        &'a [&'a str],
        &'a [&'a str],
        &'a [&'a str],
    );
    let cases: &[Case] = &[
        (
            "unknown top-level key",
            "scenario = \"s\"\ncolour = 1\n",
            &[],
            &[],
            &["colour", "line 2"],
        ),
        (
            "unknown slot key",
            "scenario = \"s\"\n[planner]\nvortx = false\n",
            &[],
            &[],
            &["vortx", "line 3"],
        ),
        (
            "bad wait strategy",
            "scenario = \"s\"\n[odometry]\nwait = \"sleep\"\n",
            &[],
            &[],
            &["sleep", "line 3"],
        ),
        (
            "bad cycle",
            "scenario = \"s\"\ncycle = \"fast\"\n",
            &[],
            &[],
            &["cycle", "line 2"],
        ),
        (
            "zero cycle",
            "scenario = \"s\"\ncycle = \"0ms\"\n",
            &[],
            &[],
            &["cycle"],
        ),
        (
            "a cycle no timer can wait for",
            "scenario = \"s\"\ncycle = \"1000000h\"\n",
            &[],
            &[],
            &["cycle", "between 1ms and 10s"],
        ),
        (
            "a virtual serial line too slow for the scaled cycle",
            "scenario = \"s\"\n[link]\nimpl = \"virtual-serial\"\n[sim]\ntime_scale = 100\n",
            &[],
            &[],
            &[
                "sim.time_scale",
                "virtual-serial",
                "115200 baud",
                "at most 46",
            ],
        ),
        (
            "a serial cycle shorter than its frames",
            "scenario = \"s\"\ncycle = \"5ms\"\n[link]\nimpl = \"serial\"\n",
            &[],
            &[],
            &["`cycle` is 5ms", "serial link"],
        ),
        (
            "a watchdog that stops the robot at every cycle",
            "scenario = \"s\"\n[sim]\nwatchdog_cycles = 0\n",
            &[],
            &[],
            &["sim.watchdog_cycles", "at least 1"],
        ),
        (
            "missing scenario",
            "cycle = \"480ms\"\n",
            &[],
            &[],
            &["scenario"],
        ),
        (
            "bad restart",
            "scenario = \"s\"\n[planner]\nrestart = \"sometimes\"\n",
            &[],
            &[],
            &["sometimes", "line 3"],
        ),
        (
            "wrong type",
            "scenario = \"s\"\n[planner]\nvortex = \"yes\"\n",
            &[],
            &[],
            &["vortex", "line 3"],
        ),
        ("syntax", "scenario = \"s\n", &[], &[], &["line 1"]),
        (
            "external without command",
            "scenario = \"s\"\n[planner]\nimpl = \"external\"\n",
            &[],
            &[],
            &["planner.command"],
        ),
        (
            "command without external",
            "scenario = \"s\"\n[planner]\ncommand = [\"x\"]\n",
            &[],
            &[],
            &["planner.command"],
        ),
        (
            "sim as planner",
            "scenario = \"s\"\n[planner]\nimpl = \"sim\"\n",
            &[],
            &[],
            &["planner.impl"],
        ),
        (
            "priority out of range",
            "scenario = \"s\"\n[planner]\npriority = 120\n",
            &[],
            &[],
            &["planner.priority"],
        ),
        (
            "negative time scale",
            "scenario = \"s\"\n[sim]\ntime_scale = -2.0\n",
            &[],
            &[],
            &["sim.time_scale"],
        ),
        (
            "unknown key via --set",
            GOOD,
            &["planner.vortx=false"],
            &[],
            &["vortx", "--set", "overrides"],
        ),
        (
            "bad value via --set",
            GOOD,
            &["cycle=soon"],
            &[],
            &["cycle"],
        ),
        (
            "--set without =",
            GOOD,
            &["planner.vortex"],
            &[],
            &["KEY=VALUE"],
        ),
        ("--swap unknown slot", GOOD, &[], &["brain=sim"], &["brain"]),
        (
            "--swap unknown impl",
            GOOD,
            &[],
            &["link=teleport"],
            &["teleport"],
        ),
    ];
    for (what, text, sets, swaps, needles) in cases {
        match parse(text, sets, swaps) {
            Ok(_) => panic!("{what}: accepted"),
            Err(e) => {
                for n in *needles {
                    assert!(e.0.contains(n), "{what}: {:?} does not mention {n:?}", e.0);
                }
            }
        }
    }
}

// A lean build refuses `foxglove = builtin` before its settings matter (tests/cli.rs).
#[cfg(feature = "foxglove")]
#[test]
fn the_foxglove_slot_is_off_unless_swapped_and_loopback_unless_allowed() {
    let l = parse(GOOD, &[], &[]).expect("valid");
    assert_eq!(l.config.foxglove.implementation, Implementation::Off);
    assert_eq!(l.config.foxglove.bind.to_string(), "127.0.0.1:8765");
    let l = parse(GOOD, &[], &["foxglove=builtin"]).expect("valid");
    assert_eq!(l.config.foxglove.implementation, Implementation::Builtin);
    let e = parse(GOOD, &[], &["foxglove=sim"]).expect_err("not a bridge");
    assert!(e.0.contains("foxglove.impl"), "{e}");
    let remote = ["foxglove.bind=\"0.0.0.0:8765\""];
    let e = parse(GOOD, &remote, &["foxglove=builtin"]).expect_err("remote refused");
    assert!(e.0.contains("allow_remote"), "{e}");
    // Off: its settings do not matter.
    parse(GOOD, &remote, &[]).expect("an unused remote bind is no risk");
    let allowed = [
        "foxglove.bind=\"0.0.0.0:8765\"",
        "foxglove.allow_remote=true",
    ];
    parse(GOOD, &allowed, &["foxglove=builtin"]).expect("allowed explicitly");
}

/// A bridge that only publishes is started again when it dies; one that carries a remote slot
/// keeps `never` (the run cannot go on without it), and a written `restart` is kept. (A lean
/// build refuses the bridge itself: `cli::a_bridge_left_out_of_the_build_is_refused_...`.)
#[cfg(feature = "zenoh")]
#[test]
fn the_zenoh_bridge_restarts_on_failure_by_default_without_a_remote_slot() {
    let restart = |swaps: &[&str], sets: &[&str]| {
        parse(GOOD, sets, swaps)
            .expect("valid")
            .config
            .zenoh
            .restart
    };
    assert_eq!(restart(&["zenoh=builtin"], &[]), RestartPolicy::OnFailure);
    assert_eq!(
        restart(&["zenoh=builtin", "planner=remote"], &[]),
        RestartPolicy::Never
    );
    assert_eq!(
        restart(&["zenoh=builtin"], &["zenoh.restart=\"never\""]),
        RestartPolicy::Never
    );
    assert_eq!(
        restart(
            &["zenoh=builtin", "planner=remote"],
            &["zenoh.restart=\"on-failure\""]
        ),
        RestartPolicy::OnFailure
    );
}

/// The route slot: off by default (the planner keeps its own variant, the paper's); on, it
/// makes the planner the route variant without another key (the resolved file says so); an
/// explicit other variant, a route slot with a remote planner, or a slot implementation it does
/// not take are refused naming the key.
#[test]
fn the_route_slot_is_off_by_default_and_on_makes_the_planner_follow_routes() {
    let l = parse(GOOD, &[], &[]).expect("valid");
    assert_eq!(l.config.route.implementation, Implementation::Off);
    assert!(!l.config.route_on());
    assert_eq!(l.config.planner.variant, apf::PlannerVariant::Paper);
    let l = parse(GOOD, &[], &["route=builtin"]).expect("valid");
    assert!(l.config.route_on());
    assert_eq!(l.config.planner.variant, apf::PlannerVariant::Route);
    let planner: Slot<PlannerSettings> =
        runtime::section_from_str(&l.resolved_text(), "planner").expect("planner section");
    assert_eq!(
        planner.variant,
        apf::PlannerVariant::Route,
        "what the planner reads"
    );
    parse(GOOD, &["planner.variant=\"route\""], &["route=builtin"]).expect("said twice");
    let e = parse(GOOD, &["planner.variant=\"escape\""], &["route=builtin"])
        .expect_err("contradiction");
    assert!(
        e.0.contains("`planner.variant`") && e.0.contains("route.impl"),
        "{e}"
    );
    let e = parse(GOOD, &[], &["route=sim"]).expect_err("not a route");
    assert!(e.0.contains("`route.impl`"), "{e}");
    let e = parse(GOOD, &[], &["route=external"]).expect_err("no command");
    assert!(e.0.contains("`route.command`"), "{e}");
}
