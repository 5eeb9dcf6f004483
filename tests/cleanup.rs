//! What a SIGKILLed launcher leaves behind is found and removed: `apf-nav clean` removes the
//! namespaces whose lock nobody holds, and `status` shows the dead run's processes as gone.
//! Each test uses its own lock directory (`APFNAV_LOCK_DIR`), so launches of other tests running
//! at the same time neither see nor clean its namespace.

mod common;

use common::{processes_of, repo, shm_files_of, temp_dir, wait_running, EXE};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A launch of the default mission into `out`, on namespace `ns`, with the lock files in
/// `locks` (this test's own), at `time_scale`.
fn launch_locked(locks: &Path, out: &Path, ns: &str, time_scale: &str) -> Child {
    Command::new(EXE)
        .env("APFNAV_LOCK_DIR", locks)
        .arg("--config")
        .arg(repo().join("launch.toml"))
        .args(["--out"])
        .arg(out)
        .args(["--quiet", "--namespace", ns, "--max-duration", "60s"])
        .args(["--set", &format!("sim.time_scale={time_scale}")])
        .stdout(Stdio::null())
        .spawn()
        .expect("launcher starts")
}

/// `apf-nav clean` with the lock files in `locks`.
fn run_clean(locks: &Path) -> Output {
    Command::new(EXE)
        .env("APFNAV_LOCK_DIR", locks)
        .arg("clean")
        .output()
        .expect("clean runs")
}

#[test]
fn clean_removes_what_a_sigkilled_launcher_left_and_status_shows_it_gone() {
    let base = temp_dir("cleanup");
    let locks = base.join("locks");
    let out = base.join("run");
    let ns = format!("cleanup{}", std::process::id());
    let mut launcher = launch_locked(&locks, &out, &ns, "5");
    // 25 cycles at 5x are 2.4 s: the logger has closed at least two MCAP chunks (1 s each).
    wait_running(&out, 25);
    // SAFETY: signalling the launcher this test started.
    unsafe { libc::kill(launcher.id() as i32, libc::SIGKILL) };
    let _ = launcher.wait();
    let deadline = Instant::now() + Duration::from_secs(5);
    while !processes_of(&ns).is_empty() {
        assert!(Instant::now() < deadline, "children outlived the launcher");
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(
        !shm_files_of(&ns).is_empty(),
        "a SIGKILLed run leaves shared memory"
    );
    assert!(
        locks.join(format!("{ns}.lock")).exists(),
        "and its lock file"
    );

    let status = Command::new(EXE)
        .arg("status")
        .arg(&out)
        .output()
        .expect("status runs");
    let text = String::from_utf8_lossy(&status.stdout);
    assert!(text.contains("not running"), "{text}");
    assert!(
        !text.contains(" up "),
        "no process of a dead launch is up: {text}"
    );
    assert!(text.contains(" gone "), "{text}");

    let clean = run_clean(&locks);
    assert_eq!(clean.status.code(), Some(0), "{clean:?}");
    let said = String::from_utf8_lossy(&clean.stdout);
    assert!(said.contains(&format!("removed namespace {ns}")), "{said}");
    assert_eq!(
        shm_files_of(&ns),
        Vec::<String>::new(),
        "shared memory removed"
    );
    assert!(
        !locks.join(format!("{ns}.lock")).exists(),
        "lock file removed"
    );
    let left = launcher::run::leftover_resources(&ns);
    assert!(left.is_empty(), "iceoryx2 files removed: {left:?}");

    let again = run_clean(&locks);
    assert!(String::from_utf8_lossy(&again.stdout).contains("nothing to clean"));
}

#[test]
fn clean_leaves_a_running_launch_alone() {
    let base = temp_dir("cleanup-live");
    let locks = base.join("locks");
    let out = base.join("run");
    let ns = format!("cleanlive{}", std::process::id());
    let mut launcher = launch_locked(&locks, &out, &ns, "10");
    wait_running(&out, 3);
    let clean = run_clean(&locks);
    let said = String::from_utf8_lossy(&clean.stdout);
    assert!(!said.contains(&ns), "a live launch is not cleaned: {said}");
    assert!(locks.join(format!("{ns}.lock")).exists());
    // SAFETY: signalling the launcher this test started.
    unsafe { libc::kill(launcher.id() as i32, libc::SIGINT) };
    let _ = launcher.wait();
}

/// A start that fails (a missing external program, or a child that exits while starting)
/// leaves nothing of its namespace behind; it used to leave shared memory each attempt.
#[test]
fn a_failed_start_leaves_nothing_behind() {
    for (tag, command) in [
        ("missing", "[\"/nonexistent/planner\"]"),
        ("exits", "[\"/bin/false\"]"),
        // Exiting 0 is no success for a stage: the run is a fault, whatever the timing.
        ("exits0", "[\"/bin/true\"]"),
    ] {
        let base = temp_dir(&format!("failed-start-{tag}"));
        let ns = format!("failstart{tag}{}", std::process::id());
        let o = Command::new(EXE)
            .env("APFNAV_LOCK_DIR", base.join("locks"))
            .arg("--config")
            .arg(repo().join("launch.toml"))
            .arg("--out")
            .arg(base.join("run"))
            .args(["--quiet", "--namespace", &ns])
            .args(["--set", "planner.impl=\"external\""])
            .args(["--set", &format!("planner.command={command}")])
            .output()
            .expect("launcher runs");
        assert_eq!(o.status.code(), Some(3), "{tag}: a fault: {o:?}");
        assert!(processes_of(&ns).is_empty(), "{tag}: no process left");
        assert_eq!(
            shm_files_of(&ns),
            Vec::<String>::new(),
            "{tag}: no shared memory left"
        );
        let left = launcher::run::leftover_resources(&ns);
        assert!(left.is_empty(), "{tag}: no iceoryx2 files left: {left:?}");
    }
}

/// Starts a launch on `ns` and SIGKILLs it once it runs: a dead namespace, as a crash leaves it.
fn dead_namespace(locks: &Path, out: &Path, ns: &str) {
    let mut launcher = launch_locked(locks, out, ns, "5");
    wait_running(out, 3);
    // SAFETY: signalling the launcher this test started.
    unsafe { libc::kill(launcher.id() as i32, libc::SIGKILL) };
    let _ = launcher.wait();
    let deadline = Instant::now() + Duration::from_secs(10);
    // Its children see the launcher gone and exit; only then is the namespace dead.
    while launcher_children_alive(ns) {
        assert!(Instant::now() < deadline, "children outlived the launcher");
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(!shm_files_of(ns).is_empty(), "a dead namespace with files");
}

/// Whether a process names exactly `ns` as an argument (`processes_of` matches substrings, and
/// `ns` is a prefix of the live namespace beside it).
fn launcher_children_alive(ns: &str) -> bool {
    processes_of(ns).into_iter().any(|pid| {
        std::fs::read(format!("/proc/{pid}/cmdline"))
            .is_ok_and(|c| c.split(|b| *b == 0).any(|a| a == ns.as_bytes()))
    })
}

/// Whether every file of `files` is still among `ns`'s.
fn all_there(ns: &str, files: &[String]) -> bool {
    let now = shm_files_of(ns);
    files.iter().all(|f| now.contains(f))
}

/// Cleaning a dead namespace `X` never touches a live `X_Y`: neither `apf-nav clean` nor the
/// clean every launch does at start-up removes its shared memory, so its stop still reaches
/// its link (`robot_stopped: true`). Files used to be matched by substring.
#[test]
fn cleaning_a_dead_namespace_leaves_a_live_one_it_prefixes_alone() {
    let base = temp_dir("cleanup-prefix");
    let locks = base.join("locks");
    let dead = format!("pfx{}", std::process::id());
    let live = format!("{dead}_live");
    // Real time: the live mission takes about 30 s, longer than what follows.
    let mut running = launch_locked(&locks, &base.join("live"), &live, "1");
    wait_running(&base.join("live"), 2);
    let live_files = shm_files_of(&live);
    assert!(!live_files.is_empty());

    dead_namespace(&locks, &base.join("dead1"), &dead);
    let clean = run_clean(&locks);
    let said = String::from_utf8_lossy(&clean.stdout);
    assert!(
        said.contains(&format!("removed namespace {dead} (")),
        "{said}"
    );
    assert!(
        said.contains(" files)"),
        "more than one file, counted: {said}"
    );
    assert!(!said.contains(&live), "{said}");
    assert!(shm_files_of(&dead).is_empty(), "the dead one is gone");
    assert!(all_there(&live, &live_files), "the live one is whole");

    // Dead again, and this time a launch's start-up clean finds it (that launch fails fast).
    dead_namespace(&locks, &base.join("dead2"), &dead);
    let o = Command::new(EXE)
        .env("APFNAV_LOCK_DIR", &locks)
        .arg("--config")
        .arg(repo().join("launch.toml"))
        .arg("--out")
        .arg(base.join("third"))
        .args([
            "--quiet",
            "--namespace",
            &format!("third{}", std::process::id()),
        ])
        .args(["--set", "planner.impl=\"external\""])
        .args(["--set", "planner.command=[\"/bin/false\"]"])
        .output()
        .expect("launcher runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(&format!("cleaned namespace {dead} ")), "{err}");
    assert!(shm_files_of(&dead).is_empty());
    assert!(all_there(&live, &live_files), "the live one is whole");

    // SAFETY: signalling the launcher this test started.
    unsafe { libc::kill(running.id() as i32, libc::SIGINT) };
    assert!(running.wait().expect("ends").code().is_some());
    let s = common::read_json(&base.join("live/summary.json")).expect("summary");
    assert_eq!(s["robot_stopped"], true, "its stop reached its link: {s}");
}
