//! The command line as scripts see it: what `apf-nav` prints and the exit codes it returns.

mod common;

use common::EXE;
use std::process::Command;

#[test]
fn version_names_the_release_and_the_protocol_and_exits_0() {
    for flag in ["--version", "-V"] {
        let out = Command::new(EXE).arg(flag).output().expect("apf-nav runs");
        assert_eq!(out.status.code(), Some(0), "{flag}: {out:?}");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            text.starts_with(&format!("apf-nav {} ", env!("CARGO_PKG_VERSION"))),
            "{flag}: {text}"
        );
        assert!(
            text.contains(&format!("protocol v{}", link_protocol::PROTOCOL_VERSION)),
            "{flag}: {text}"
        );
        assert!(text.contains("git "), "{flag}: {text}");
    }
}

/// The launch file path `validate` reports it found (the text before ": valid").
fn found_launch_file(stdout: &[u8]) -> Option<std::path::PathBuf> {
    let text = String::from_utf8_lossy(stdout);
    let found = text.split(": valid").next()?;
    std::path::Path::new(found.trim()).canonicalize().ok()
}

/// Started in a subdirectory of the project, the binary finds the project's launch.toml in a
/// parent directory, as cargo finds Cargo.toml.
#[test]
fn the_launch_file_is_found_in_a_parent_directory() {
    let out = Command::new(EXE)
        .arg("validate")
        .current_dir(common::repo().join("docs"))
        .output()
        .expect("apf-nav runs");
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let expected = common::repo().join("launch.toml").canonicalize().ok();
    assert_eq!(found_launch_file(&out.stdout), expected, "{out:?}");
}

/// Started outside the project, the binary finds the project's launch.toml beside itself (a
/// checkout's target/ directory), or says every place it looked when it lives elsewhere.
#[test]
fn the_launch_file_is_found_from_another_directory_or_the_places_looked_are_named() {
    let elsewhere = common::temp_dir("cli-elsewhere");
    let out = Command::new(EXE)
        .arg("validate")
        .current_dir(&elsewhere)
        .output()
        .expect("apf-nav runs");
    let repo = common::repo().canonicalize().expect("repo");
    let exe = std::path::Path::new(EXE).canonicalize().expect("exe");
    if exe.starts_with(&repo) {
        assert_eq!(out.status.code(), Some(0), "{out:?}");
        assert_eq!(
            found_launch_file(&out.stdout),
            repo.join("launch.toml").canonicalize().ok(),
            "{out:?}"
        );
    } else {
        // CARGO_TARGET_DIR outside the checkout: nothing to find, and the error says where.
        assert_eq!(out.status.code(), Some(1), "{out:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("looked in"), "{err}");
        assert!(err.contains(&elsewhere.display().to_string()), "{err}");
    }
}

/// A launch file that does not exist where it was asked for is an error naming it.
#[test]
fn a_missing_launch_file_is_named() {
    let out = Command::new(EXE)
        .args(["validate", "/nonexistent/launch.toml"])
        .output()
        .expect("apf-nav runs");
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/launch.toml"), "{err}");
}

#[test]
fn an_experiment_the_paper_does_not_have_is_refused() {
    let out = Command::new(EXE)
        .args(["simulate", "--experiment", "4"])
        .output()
        .expect("apf-nav runs");
    assert_eq!(out.status.code(), Some(1), "a usage error: {out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--experiment") && err.contains("1..=3"),
        "{err}"
    );
}

/// `--namespace ../../x` used to create and then delete `x.lock` outside the lock directory.
/// The name is now checked before any file is touched, and refused with the rule named.
#[test]
fn a_namespace_that_leaves_the_lock_directory_is_refused_and_touches_nothing() {
    let dir = common::temp_dir("cli-namespace");
    let victim = dir.join("x.lock");
    std::fs::write(&victim, "not ours").expect("victim file");
    let lock_dir = std::env::temp_dir().join("apfnav-locks");
    let escape = pathdiff(&lock_dir, &dir).join("x");
    let out = Command::new(EXE)
        .args(["--namespace", &escape.display().to_string(), "--quiet"])
        .output()
        .expect("apf-nav runs");
    assert_eq!(out.status.code(), Some(1), "a usage error: {out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("A-Z, a-z, 0-9"), "the rule is named: {err}");
    assert_eq!(
        std::fs::read_to_string(&victim).ok().as_deref(),
        Some("not ours"),
        "the file outside the lock directory is untouched"
    );
}

/// A relative path from `from` to `to` made of `..` and `to`'s components.
fn pathdiff(from: &std::path::Path, to: &std::path::Path) -> std::path::PathBuf {
    let mut p = std::path::PathBuf::new();
    for _ in from.components().skip(1) {
        p.push("..");
    }
    p.join(to.strip_prefix("/").unwrap_or(to))
}

/// In an 80-column terminal the live status line is rewritten in place, cut to 79 characters:
/// it never wraps (it used to leave 32 lines of scrollback). Through a real pseudo-terminal.
#[test]
fn the_status_line_fits_an_80_column_terminal_and_never_wraps() {
    use std::io::Read;
    use std::os::fd::{FromRawFd, OwnedFd};
    let (mut master, mut slave) = (0, 0);
    let size = libc::winsize {
        ws_row: 24,
        ws_col: 80,
        ws_xpixel: 0,
        ws_ypixel: 0,
    };
    // SAFETY: openpty fills the two descriptors, which we then own.
    let rc = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null(),
            &size,
        )
    };
    assert_eq!(rc, 0, "openpty");
    // SAFETY: both descriptors were just opened and are owned here only.
    let (master, slave) = unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) };
    let out = common::temp_dir("cli-tty");
    let mut child = Command::new(EXE)
        .arg("--config")
        .arg(common::repo().join("launch.toml"))
        .arg("--out")
        .arg(&out)
        .args(["--set", "sim.time_scale=10", "--max-duration", "60s"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::from(slave))
        .spawn()
        .expect("apf-nav runs");
    let reader = std::thread::spawn(move || {
        let mut file = std::fs::File::from(master);
        let mut bytes = Vec::new();
        let mut buf = [0u8; 4096];
        // Ends with EIO once the child closed the terminal.
        while let Ok(n) = file.read(&mut buf) {
            if n == 0 {
                break;
            }
            bytes.extend_from_slice(&buf[..n]);
        }
        bytes
    });
    let status = child.wait().expect("apf-nav ends");
    let bytes = reader.join().expect("reader");
    assert_eq!(status.code(), Some(0), "the goal is reached");
    let text = String::from_utf8_lossy(&bytes).replace("\x1b[K", "");
    let status_lines: Vec<&str> = text
        .split(['\r', '\n'])
        .filter(|s| s.starts_with("cycle"))
        .collect();
    assert!(
        status_lines.len() >= 3,
        "the line was rewritten as the run went: {text:?}"
    );
    for s in &status_lines {
        assert!(
            s.chars().count() <= 79,
            "{} columns: {s:?}",
            s.chars().count()
        );
    }
    let full = status_lines
        .iter()
        .filter(|s| s.chars().count() == 79)
        .count();
    assert!(
        full > 0,
        "the line is long enough that it was cut: {status_lines:?}"
    );
    // Rewritten in place: the status lines share very few newlines (the last one only).
    let newlines_among_status = text
        .split('\n')
        .filter(|l| l.split('\r').any(|s| s.starts_with("cycle")))
        .count();
    assert!(
        newlines_among_status <= 2,
        "the status wrapped or scrolled: {text:?}"
    );
}

/// Into a pipe, the status is plain lines now and then (none rewritten with `\r`), and
/// `--quiet` writes none.
#[test]
fn into_a_pipe_the_status_is_plain_lines_and_quiet_is_silent() {
    for quiet in [false, true] {
        let out = common::temp_dir("cli-pipe");
        let mut c = Command::new(EXE);
        c.arg("--config")
            .arg(common::repo().join("launch.toml"))
            .arg("--out")
            .arg(&out)
            .args(["--set", "sim.lockstep=true"]);
        if quiet {
            c.arg("--quiet");
        }
        let o = c.output().expect("apf-nav runs");
        assert_eq!(o.status.code(), Some(0), "{o:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        let lines: Vec<&str> = err.lines().filter(|l| l.contains("to goal")).collect();
        if quiet {
            assert!(lines.is_empty(), "--quiet: {err}");
        } else {
            assert!(!lines.is_empty(), "a progress line: {err}");
            assert!(
                !err.contains('\r'),
                "no in-place rewriting into a pipe: {err:?}"
            );
            assert!(lines.iter().all(|l| l.starts_with("cycle")), "{err}");
        }
    }
}

/// A launch of the lockstep mission into `out` (fast: no waiting between cycles).
fn lockstep(out: &std::path::Path) -> Command {
    let mut c = Command::new(EXE);
    c.arg("--config")
        .arg(common::repo().join("launch.toml"))
        .arg("--out")
        .arg(out)
        .args(["--set", "sim.lockstep=true", "--max-duration", "120s"]);
    c
}

/// `--force` replaces only a run: a directory that holds anything else (a project root with
/// its own launch.toml and logs/) is refused with or without it, nothing in it is removed, and
/// the refusal does not suggest `--force`.
#[test]
fn force_never_empties_a_directory_that_is_not_a_run() {
    let dir = common::temp_dir("cli-project");
    let files = [
        "launch.toml",
        "logs/notes.txt",
        "src/main.rs",
        "papers/draft.tex",
        ".git/HEAD",
    ];
    for f in files {
        let p = dir.join(f);
        std::fs::create_dir_all(p.parent().expect("parent")).expect("dirs");
        std::fs::write(&p, "mine").expect("a user's file");
    }
    for force in [false, true] {
        let mut c = lockstep(&dir);
        c.arg("--quiet");
        if force {
            c.arg("--force");
        }
        let o = c.output().expect("apf-nav runs");
        assert_eq!(o.status.code(), Some(1), "refused: {o:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("papers") && err.contains("src"), "{err}");
        assert!(!err.contains("--force"), "no --force offered: {err}");
        for f in files {
            assert_eq!(
                std::fs::read_to_string(dir.join(f)).expect("still there"),
                "mine",
                "{f}"
            );
        }
        assert!(!dir.join("summary.json").exists(), "no run was started");
    }
}

/// A symbolic link planted in an existing `--out` is never written through: the run refuses
/// the directory, naming the link, and the link's target keeps its bytes.
#[test]
fn a_link_planted_in_the_run_directory_is_never_written_through() {
    let base = common::temp_dir("cli-planted");
    let victim = base.join("victim.txt");
    std::fs::write(&victim, "precious").expect("victim");
    let out = base.join("run");
    std::fs::create_dir_all(&out).expect("out");
    for name in [".reserve", "summary.json.tmp", "status.json.tmp"] {
        std::os::unix::fs::symlink(&victim, out.join(name)).expect("plant");
    }
    let o = lockstep(&out)
        .arg("--quiet")
        .output()
        .expect("apf-nav runs");
    assert_eq!(o.status.code(), Some(1), "refused: {o:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(".reserve (a symbolic link)"), "{err}");
    assert_eq!(
        std::fs::read_to_string(&victim).expect("victim"),
        "precious"
    );
}

/// A stdout whose reader has gone (a pipe closed at the other end) and a full stderr
/// (`/dev/full`) lose the printed lines and nothing else: summary.json is written and the exit
/// code is the mission's (0: the goal reached), not a panic's 101.
#[test]
fn a_closed_stdout_and_a_full_stderr_do_not_decide_the_outcome() {
    let out = common::temp_dir("cli-closed-stdout");
    let (reader, writer) = std::io::pipe().expect("pipe");
    drop(reader);
    let full = std::fs::File::options()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full");
    // Not --quiet: the progress lines go to the full stderr too.
    let status = lockstep(&out)
        .stdout(writer)
        .stderr(full)
        .status()
        .expect("apf-nav runs");
    assert_eq!(
        status.code(),
        Some(0),
        "the mission's exit code: {status:?}"
    );
    let s = common::read_json(&out.join("summary.json")).expect("summary.json written");
    assert_eq!(s["end_reason"], "goal_reached", "{s}");
}

/// `plot RUN --out FILE` with one run draws its trajectory into FILE (it used to ignore
/// `--out` and redraw the run's own pictures).
#[test]
fn plot_of_one_run_honours_out() {
    let base = common::temp_dir("cli-plot-out");
    let run = base.join("run");
    let o = lockstep(&run)
        .arg("--quiet")
        .output()
        .expect("apf-nav runs");
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let own = std::fs::read(run.join("trajectory.svg")).expect("the run's own picture");
    std::fs::remove_file(run.join("wheel_speeds.svg")).expect("remove");
    let picture = base.join("elsewhere.svg");
    let o = Command::new(EXE)
        .arg("plot")
        .arg(&run)
        .arg("--out")
        .arg(&picture)
        .output()
        .expect("plot runs");
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let drawn = std::fs::read(&picture).expect("drawn where --out says");
    assert!(drawn.starts_with(b"<svg"), "an SVG");
    assert!(
        !run.join("wheel_speeds.svg").exists(),
        "the run's pictures untouched"
    );
    assert_eq!(std::fs::read(run.join("trajectory.svg")).expect("own"), own);
    assert!(String::from_utf8_lossy(&o.stdout).contains("elsewhere.svg"));
}

/// `repair` refuses what is not an MCAP file, with a non-zero exit and the reason, and leaves
/// the file as it was (it used to call it "repaired", exit 0).
#[test]
fn repair_refuses_a_file_that_is_not_mcap() {
    let run = common::temp_dir("cli-repair-text");
    std::fs::write(run.join("run.mcap"), "not a log at all\n").expect("write");
    let o = Command::new(EXE)
        .arg("repair")
        .arg(&run)
        .output()
        .expect("repair runs");
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not an MCAP file"), "{err}");
    assert_eq!(
        std::fs::read_to_string(run.join("run.mcap")).expect("kept"),
        "not a log at all\n"
    );
    assert!(!run.join("run.mcap.cut").exists());
}

/// `sweep` refuses a number out of its bounds before it runs or allocates anything, naming the
/// option and the bound, exit 1 (these used to abort on a huge allocation, exhaust memory, run
/// for minutes or print meaningless tables with exit 0).
#[test]
fn sweep_refuses_numbers_out_of_bounds_with_the_bound_named() {
    let out_dir = common::temp_dir("sweep-bounds");
    let cases: &[(&[&str], &str)] = &[
        (
            &["--fields", "1000000000000"],
            "--fields: 10000000000000 runs",
        ),
        (&["--densities", "1e9"], "--densities: 1000000000"),
        (&["--densities", "nan"], "--densities: NaN"),
        (
            &["--cycles-ms", "0.001"],
            "--cycles-ms: 0.001 ms: a cycle must lie between 1 ms",
        ),
        (&["--cycles-ms", "1e9"], "and 10000 ms"),
        (&["--noises=-1"], "--noises: -1 rad/s"),
        (
            &["--xis", "nan"],
            "--xis: scenario of the sweep: `apf.xi` is NaN",
        ),
        (&["--threads", "1000000000"], "--threads: at most 256"),
    ];
    for (args, words) in cases {
        let o = Command::new(EXE)
            .arg("sweep")
            .args(["--quiet", "--out"])
            .arg(&out_dir)
            .args(*args)
            .output()
            .expect("apf-nav runs");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(words), "{args:?}: {words:?} not in {err}");
        assert!(
            !out_dir.join("sweep.csv").exists(),
            "{args:?} wrote a table"
        );
    }
}

/// A bridge is a cargo feature of the launcher. A binary built without it refuses a launch
/// that asks for it before anything starts (exit 1), naming the feature and the cargo command
/// that builds it in; a binary built with it accepts the same launch.
#[test]
fn a_bridge_left_out_of_the_build_is_refused_with_the_cargo_command_that_adds_it() {
    let version = Command::new(EXE)
        .arg("--version")
        .output()
        .expect("apf-nav runs");
    let version = String::from_utf8_lossy(&version.stdout).to_string();
    let bridges = version
        .split("bridges built: ")
        .nth(1)
        .unwrap_or_else(|| panic!("--version names no bridges: {version}"));
    for (slot, built) in [
        ("foxglove", cfg!(feature = "foxglove")),
        ("zenoh", cfg!(feature = "zenoh")),
    ] {
        assert_eq!(bridges.contains(slot), built, "{slot}: {version}");
        let swap = format!("{slot}=builtin");
        let checked = Command::new(EXE)
            .args(["validate", "--swap", &swap])
            .current_dir(common::repo())
            .output()
            .expect("apf-nav runs");
        if built {
            assert_eq!(checked.status.code(), Some(0), "{slot}: {checked:?}");
            continue;
        }
        let out = common::temp_dir(&format!("cli-unbuilt-{slot}")).join("run");
        let run = Command::new(EXE)
            .args(["--swap", &swap, "--quiet", "--out"])
            .arg(&out)
            .current_dir(common::repo())
            .output()
            .expect("apf-nav runs");
        for (what, o) in [("validate", &checked), ("run", &run)] {
            let stderr = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(1), "{slot} {what}: {o:?}");
            assert!(
                stderr.contains(&format!("{slot}.impl")),
                "{slot} {what}: {stderr}"
            );
            assert!(
                stderr.contains(&format!("cargo build --release --features {slot}")),
                "{slot} {what}: {stderr}"
            );
        }
        assert!(
            !out.join("summary.json").exists(),
            "{slot}: a refused launch ran"
        );
    }
}

/// A held run (`--hold`) on its own namespace, at 10x real time; returns the launcher.
fn held_run(out: &std::path::Path, namespace: &str) -> std::process::Child {
    Command::new(EXE)
        .arg("--config")
        .arg(common::repo().join("launch.toml"))
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--hold", "--max-duration", "120s", "--namespace"])
        .arg(namespace)
        .args(["--set", "sim.time_scale=10"])
        .spawn()
        .expect("launcher starts")
}

/// `apf-nav goal X Y` to `namespace`, with `extra` arguments.
fn goal(namespace: &str, x: &str, y: &str, extra: &[&str]) -> Command {
    let mut c = Command::new(EXE);
    c.args(["goal", x, y, "--namespace", namespace]).args(extra);
    c
}

/// Goals sent with `apf-nav goal` to a held run: the first is reached (exit 0); a second is
/// preempted by a third (exit 2, then 0); a NaN goal, one inside an obstacle and one far
/// outside the world are refused with their reasons (exit 1) and the robot does not move for
/// them; the interrupted held run, its last goal reached, exits 0 with every goal's outcome.
#[test]
fn goals_sent_to_a_held_run_are_reached_preempted_or_refused_with_their_reasons() {
    use std::io::BufRead;
    let out = common::temp_dir("goal-held");
    let namespace = format!("goalheld{}", std::process::id());
    let mut launcher = held_run(&out, &namespace);
    // The scenario's goal first: the run holds once it is reached.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let line = common::read_json(&out.join("status.json"))
            .and_then(|s| s["line"].as_str().map(String::from))
            .unwrap_or_default();
        if line.ends_with("goal_reached") {
            break;
        }
        assert!(
            launcher.try_wait().expect("wait").is_none(),
            "the held run ended"
        );
        assert!(
            std::time::Instant::now() < deadline,
            "never reached: {line}"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }

    let first = goal(&namespace, "1.0", "2.5", &["--precision", "0.12"])
        .output()
        .expect("goal runs");
    let text = String::from_utf8_lossy(&first.stdout);
    assert_eq!(first.status.code(), Some(0), "{text}");
    assert!(
        text.contains("active") && text.contains("reached"),
        "{text}"
    );

    // The second waits for its outcome; once it is being driven to, a third takes its place.
    let mut second = goal(&namespace, "2.5", "1.0", &[])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("goal runs");
    let mut lines = std::io::BufReader::new(second.stdout.take().expect("stdout")).lines();
    let mut seen = String::new();
    for line in lines.by_ref() {
        let line = line.expect("a line");
        seen += &line;
        if line.contains(": active") {
            break;
        }
    }
    assert!(seen.contains(": active"), "{seen}");
    std::thread::sleep(std::time::Duration::from_millis(500));
    let third = goal(&namespace, "1.5", "2.7", &[])
        .output()
        .expect("goal runs");
    let text = String::from_utf8_lossy(&third.stdout);
    assert_eq!(third.status.code(), Some(0), "{text}");
    let rest: Vec<String> = lines.map(|l| l.expect("a line")).collect();
    let status = second.wait().expect("wait");
    assert_eq!(status.code(), Some(2), "{rest:?}");
    assert!(rest.iter().any(|l| l.contains(": preempted")), "{rest:?}");

    for (x, y, reason) in [
        ("nan", "1.0", "not_finite"),
        ("1.48", "1.44", "inside_obstacle"),
        ("1e5", "0", "out_of_bounds"),
    ] {
        let refused = goal(&namespace, x, y, &[]).output().expect("goal runs");
        let text = String::from_utf8_lossy(&refused.stdout);
        assert_eq!(refused.status.code(), Some(1), "{text}");
        assert!(text.contains(&format!("refused ({reason}: ")), "{text}");
    }

    // SAFETY: signalling the child we spawned.
    unsafe { libc::kill(launcher.id() as i32, libc::SIGINT) };
    let status = launcher.wait().expect("wait");
    let s = common::read_json(&out.join("summary.json")).expect("summary.json");
    assert_eq!(status.code(), Some(0), "the last goal was reached: {s}");
    assert_eq!(s["end_reason"], "goal_reached", "{s}");
    assert_eq!(s["robot_stopped"], true);
    assert_eq!(s["leftover_resources"], serde_json::json!([]), "{s}");
    let goals = s["goals"].as_array().expect("goals");
    let outcomes: Vec<(&str, &str, Option<&str>)> = goals
        .iter()
        .map(|g| {
            (
                g["source"].as_str().unwrap_or("?"),
                g["outcome"].as_str().unwrap_or("?"),
                g["refusal"].as_str(),
            )
        })
        .collect();
    assert_eq!(
        outcomes,
        [
            ("scenario", "reached", None),
            ("command_line", "reached", None),
            ("command_line", "preempted", None),
            ("command_line", "reached", None),
            ("command_line", "refused", Some("not_finite")),
            ("command_line", "refused", Some("inside_obstacle")),
            ("command_line", "refused", Some("out_of_bounds")),
        ],
        "{s}"
    );
    assert_eq!(goals[1]["precision_m"], 0.12, "{s}");
    let third = &goals[3];
    let true_error_m = third["true_error_m"].as_f64().expect("simulated");
    println!("third goal: true error {true_error_m:.3} m at its outcome");
    // The verdict is the robot's own (its estimate inside the 0.1 m circle); the true pose is
    // off by odometry's drift over the four legs driven so far (0.23-0.26 m in three runs).
    assert!(
        third["estimated_error_m"]
            .as_f64()
            .is_some_and(|e| e <= 0.1),
        "{third}"
    );
    assert!(true_error_m < 0.4, "{third}");
    assert_eq!(s["goal"]["x_m"], 1.5);
    // Nothing moved for the refused goals: from the third goal's outcome on, every setpoint
    // is a stop.
    let reached_cycle = third["cycles"].as_u64().expect("cycles");
    let log = std::fs::read_to_string(out.join("log/setpoint.jsonl")).expect("setpoint log");
    let mut after = 0;
    for line in log.lines() {
        let v: serde_json::Value = serde_json::from_str(line).expect("JSON");
        let sp = &v["sample"];
        if sp["header"]["cycle"]
            .as_u64()
            .is_some_and(|c| c >= reached_cycle)
        {
            after += 1;
            assert_eq!(sp["wheels"]["right_rad_s"], 0.0, "{sp}");
            assert_eq!(sp["wheels"]["left_rad_s"], 0.0, "{sp}");
        }
    }
    assert!(after > 0, "setpoints after the third goal");
    let events = s["events"].to_string();
    assert!(events.contains("refused because"), "{events}");
}

/// A held run whose goal was reached stays up, the robot stopped, until its wall-clock limit,
/// and then exits with the goal's outcome (0), not as a timeout.
#[test]
fn a_held_run_outlives_its_goal_until_max_duration_and_exits_with_its_outcome() {
    let out = common::temp_dir("goal-hold-limit");
    let o = Command::new(EXE)
        .arg("--config")
        .arg(common::repo().join("launch.toml"))
        .arg("--out")
        .arg(&out)
        .args([
            "--quiet",
            "--max-duration",
            "20s",
            "--set",
            "sim.time_scale=20",
        ])
        .args(["--set", "mission.hold=true"])
        .output()
        .expect("launcher runs");
    let s = common::read_json(&out.join("summary.json")).expect("summary.json");
    assert_eq!(o.status.code(), Some(0), "{s}");
    assert_eq!(s["end_reason"], "goal_reached", "{s}");
    assert!(s["events"].to_string().contains("max duration"), "{s}");
    // The link went on cycling long after the goal, the robot stopped.
    let link_cycles = s["processes"]["link"]["facts"]["counters"]["cycles"]
        .as_u64()
        .expect("link cycles");
    let mission_cycles = s["cycles"].as_u64().expect("cycles");
    assert!(
        link_cycles > mission_cycles + 10,
        "{link_cycles} vs {mission_cycles}"
    );
    assert_eq!(s["robot_stopped"], true);
}

/// `profile` measures the pipeline and, in the same invocation, the bare chain beside it
/// (interleaved, half a cycle after each of its cycles) and in a window before it and one
/// after it: its JSON holds the three, how far the two windows differ, the overhead against
/// the interleaved chain and against the windows' mean, and the stages' share of the path,
/// and the run directory keeps every chain's facts. (What the figures are is not asserted: these
/// machines are shared; `docs/performance.md` has measured ones.)
#[test]
fn profile_reports_the_bare_chain_beside_before_and_after_the_pipeline() {
    let dir = common::temp_dir("cli-profile");
    let json = dir.join("profile.json");
    let run_dir = dir.join("run");
    let out = Command::new(EXE)
        .args([
            "profile",
            "--cycles",
            "120",
            "--bare-samples",
            "60",
            "--json",
        ])
        .arg(&json)
        .arg("--out")
        .arg(&run_dir)
        .current_dir(common::repo())
        .output()
        .expect("apf-nav runs");
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    for line in [
        "interleaved with the pipeline",
        "before the pipeline",
        "after the pipeline",
        "overhead:",
        "separate windows:",
        "stage compute",
    ] {
        assert!(text.contains(line), "{line:?} missing from:\n{text}");
    }
    let p: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&json).expect("profile.json")).expect("json");
    for window in ["bare_chain_before", "bare_chain"] {
        let samples = p[format!("{window}_samples")].as_u64().expect(window);
        assert!(samples > 0 && samples <= 60, "{window}: {samples}");
        assert!(p[format!("{window}_e2e_us")]["p50"]
            .as_f64()
            .is_some_and(|v| v > 0.0));
    }
    let (a, b) = (
        p["bare_chain_before_e2e_us"]["p50"]
            .as_f64()
            .expect("before"),
        p["bare_chain_e2e_us"]["p50"].as_f64().expect("after"),
    );
    let spread = p["bare_chain_spread"].as_f64().expect("spread");
    assert!(
        ((a - b).abs() / ((a + b) / 2.0) - spread).abs() < 1e-9,
        "{p}"
    );
    let e2e = p["latency_us"]["e2e"]["p50"].as_f64().expect("e2e");
    let windows = p["overhead_ratio_windows"].as_f64().expect("ratio");
    assert!((e2e / ((a + b) / 2.0) - windows).abs() < 1e-9, "{p}");
    // Beside the pipeline for its cycles but the first and the last few (it leaves the
    // pipeline's namespace before the end).
    let beside = p["bare_chain_interleaved_samples"]
        .as_u64()
        .expect("interleaved");
    assert!(beside > 0 && beside < 120, "{beside}");
    let c = p["bare_chain_interleaved_e2e_us"]["p50"]
        .as_f64()
        .expect("interleaved p50");
    let ratio = p["overhead_ratio"].as_f64().expect("ratio");
    assert!((e2e / c - ratio).abs() < 1e-9, "{p}");
    let share = p["stage_compute_share"].as_f64().expect("share");
    assert!(share > 0.0 && share < 1.0, "{share}");
    for facts in [
        "before-bare-chain-link.json",
        "interleaved-bare-chain-link.json",
        "bare-chain-link.json",
    ] {
        assert!(run_dir.join("facts").join(facts).is_file(), "{facts}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
