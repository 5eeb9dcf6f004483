//! A restarted logger (the launcher restarts it with the same arguments) keeps what the
//! previous instance wrote: the JSON Lines files are appended to, the MCAP file of the new
//! instance is `run.1.mcap`, and the samples sent while no logger ran are recorded as a gap.

use clap::Parser;
use logger::node::{mcap_path, run_with, Args, GAPS_TOPIC, MCAP_FILE};
use runtime::{Bus, Termination};
use shared_types::{
    services, Command, CycleReport, PoseEstimate, Sample, SetpointSample, Stamp, Telemetry,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

static N: AtomicU32 = AtomicU32::new(0);

fn namespace() -> String {
    format!(
        "t{}x{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

fn scenario_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml")
}

/// The JSON Lines files, by service.
fn jsonl(dir: &Path, service: &str) -> PathBuf {
    let name = service.rsplit('/').next().unwrap_or(service);
    dir.join("log").join(format!("{name}.jsonl"))
}

struct Logger {
    termination: Termination,
    thread: JoinHandle<Result<serde_json::Value, String>>,
}

fn start_logger(ns: &str, out: &Path) -> Logger {
    let scenario = scenario_file();
    let args = Args::try_parse_from([
        "logger".as_ref(),
        "--namespace".as_ref(),
        ns.as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
        "--scenario".as_ref(),
        scenario.as_os_str(),
    ] as [&std::ffi::OsStr; 7])
    .expect("arguments parse");
    let termination = Termination::manual();
    let t = termination.clone();
    let thread = std::thread::spawn(move || run_with(&args, &t).map_err(|e| e.to_string()));
    Logger {
        termination,
        thread,
    }
}

impl Logger {
    fn stop(self) -> serde_json::Value {
        self.termination.request();
        match self.thread.join() {
            Ok(Ok(v)) => v,
            Ok(Err(e)) => panic!("logger failed: {e}"),
            Err(_) => panic!("logger thread panicked"),
        }
    }
}

/// Waits until `count` subscribers listen on every service.
fn wait_for_subscribers(bus: &Bus, count: usize, mut alive: impl FnMut() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let ready = [
            bus.subscriber_count::<Telemetry>(),
            bus.subscriber_count::<PoseEstimate>(),
            bus.subscriber_count::<SetpointSample>(),
            bus.subscriber_count::<CycleReport>(),
            bus.subscriber_count::<Command>(),
            bus.subscriber_count::<shared_types::ScanSample>(),
            bus.subscriber_count::<shared_types::GoalSample>(),
            bus.subscriber_count::<shared_types::GoalStatusSample>(),
            bus.subscriber_count::<shared_types::RouteSample>(),
        ]
        .iter()
        .all(|c| matches!(c, Ok(n) if *n == count));
        if ready {
            return;
        }
        assert!(alive(), "the logger stopped early");
        assert!(
            Instant::now() < deadline,
            "the logger did not (un)subscribe"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

struct Publishers {
    telemetry: runtime::Output<Telemetry>,
    pose: runtime::Output<PoseEstimate>,
    setpoint: runtime::Output<SetpointSample>,
    report: runtime::Output<CycleReport>,
    command: runtime::Output<Command>,
    scan: runtime::Output<shared_types::ScanSample>,
    goal: runtime::Output<shared_types::GoalSample>,
    goal_status: runtime::Output<shared_types::GoalStatusSample>,
    route: runtime::Output<shared_types::RouteSample>,
    map: runtime::Output<shared_types::MapSample>,
}

fn stamped<T: Sample>(cycle: u64) -> T {
    let mut s = T::default();
    s.header_mut().cycle = cycle;
    for (i, stamp) in Stamp::ALL.iter().enumerate() {
        s.header_mut()
            .stamps
            .set(*stamp, 1_000_000 * cycle + 1000 * (i as u64 + 1));
    }
    s
}

impl Publishers {
    fn open(bus: &Bus) -> Self {
        Self {
            telemetry: bus.output().expect("output"),
            pose: bus.output().expect("output"),
            setpoint: bus.output().expect("output"),
            report: bus.output().expect("output"),
            command: bus.output().expect("output"),
            scan: bus.output().expect("output"),
            goal: bus.output().expect("output"),
            goal_status: bus.output().expect("output"),
            route: bus.output().expect("output"),
            map: bus.output().expect("output"),
        }
    }

    /// One sample per service and cycle; sequence numbers run on across calls.
    fn publish_cycles(&mut self, cycles: std::ops::RangeInclusive<u64>) {
        for c in cycles {
            self.telemetry.publish(stamped(c)).expect("publish");
            self.pose.publish(stamped(c)).expect("publish");
            self.setpoint.publish(stamped(c)).expect("publish");
            self.report.publish(stamped(c)).expect("publish");
            self.command.publish(stamped(c)).expect("publish");
            self.scan.publish(stamped(c)).expect("publish");
            self.goal.publish(stamped(c)).expect("publish");
            self.goal_status.publish(stamped(c)).expect("publish");
            self.route.publish(stamped(c)).expect("publish");
            self.map.publish(stamped(c)).expect("publish");
        }
    }
}

/// Messages of a (possibly cut) MCAP file by topic, as JSON.
fn by_topic(bytes: &[u8]) -> BTreeMap<String, Vec<serde_json::Value>> {
    let stream =
        mcap::MessageStream::new_with_options(bytes, mcap::read::Options::IgnoreEndMagic.into())
            .expect("the file starts with the MCAP magic");
    let mut out: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
    for m in stream {
        let Ok(m) = m else { break };
        let v: serde_json::Value = serde_json::from_slice(&m.data).expect("message is JSON");
        out.entry(m.channel.topic.clone()).or_default().push(v);
    }
    out
}

/// The `header.seq` of every line of a JSON Lines file (each line must be a complete sample).
fn seqs(path: &Path) -> Vec<u64> {
    let text = std::fs::read_to_string(path).expect("jsonl readable");
    assert!(text.ends_with('\n'), "{}", path.display());
    text.lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l)
                .unwrap_or_else(|e| panic!("{}: {e}: {l:?}", path.display()));
            v["sample"]["header"]["seq"].as_u64().expect("seq")
        })
        .collect()
}

fn expected_seqs() -> Vec<u64> {
    (1..=10).chain(16..=20).collect()
}

/// The second instance's file: its samples and one gap per service, 11-15.
fn check_second_file(bytes: &[u8]) {
    let topics = by_topic(bytes);
    for service in services::ALL {
        let cycles: Vec<u64> = topics[service]
            .iter()
            .filter_map(|v| v["header"]["cycle"].as_u64())
            .collect();
        assert_eq!(cycles, (16..=20).collect::<Vec<_>>(), "{service}");
    }
    let mut gaps = topics[GAPS_TOPIC].clone();
    gaps.sort_by_key(|g| g["service"].as_str().map(String::from));
    let mut expected: Vec<serde_json::Value> = services::ALL
        .iter()
        .map(|s| serde_json::json!({"service": s, "from_seq": 11, "to_seq": 15}))
        .collect();
    expected.sort_by_key(|g| g["service"].as_str().map(String::from));
    assert_eq!(gaps, expected);
}

#[test]
fn a_restarted_logger_appends_writes_run_1_mcap_and_records_the_gap() {
    let dir = tempfile::tempdir().expect("temp dir");
    let ns = namespace();
    {
        let bus = Bus::open(&ns, "test").expect("bus");
        let mut p = Publishers::open(&bus);

        let first = start_logger(&ns, dir.path());
        wait_for_subscribers(&bus, 1, || !first.thread.is_finished());
        p.publish_cycles(1..=10);
        std::thread::sleep(Duration::from_millis(300));
        let a = first.stop();
        assert_eq!(
            a["mcap_file"],
            mcap_path(dir.path(), 0).display().to_string()
        );
        assert_eq!(a["telemetry"]["received"], 10);
        assert_eq!(a["gap_messages"], 0);
        let before: Vec<Vec<u8>> = services::ALL
            .iter()
            .map(|s| std::fs::read(jsonl(dir.path(), s)).expect("jsonl written"))
            .collect();
        let first_mcap = std::fs::read(dir.path().join(MCAP_FILE)).expect("run.mcap");

        // No logger runs: these are lost.
        wait_for_subscribers(&bus, 0, || true);
        p.publish_cycles(11..=15);

        let second = start_logger(&ns, dir.path());
        wait_for_subscribers(&bus, 1, || !second.thread.is_finished());
        p.publish_cycles(16..=20);
        std::thread::sleep(Duration::from_millis(300));
        let b = second.stop();

        // The first instance's data are intact: the same bytes, followed by the second's.
        for (service, old) in services::ALL.iter().zip(&before) {
            let path = jsonl(dir.path(), service);
            let now = std::fs::read(&path).expect("jsonl");
            assert!(now.starts_with(old), "{service}: the first lines changed");
            assert_eq!(seqs(&path), expected_seqs(), "{service}");
            assert_eq!(
                b[service.rsplit('/').next().unwrap_or(service)]["missing"],
                5
            );
        }
        assert_eq!(
            std::fs::read(dir.path().join(MCAP_FILE)).expect("run.mcap"),
            first_mcap,
            "run.mcap untouched"
        );
        let second_path = mcap_path(dir.path(), 1);
        assert!(second_path.ends_with("run.1.mcap"));
        assert_eq!(b["mcap_file"], second_path.display().to_string());
        assert_eq!(b["gap_messages"].as_u64(), Some(services::ALL.len() as u64));
        assert_eq!(b["telemetry"]["resumed_after_seq"], 10);
        assert_eq!(b["telemetry"]["gaps"], 1);
        assert_eq!(b["telemetry"]["received"], 5);

        let bytes = std::fs::read(&second_path).expect("run.1.mcap exists");
        let summary = mcap::Summary::read(&bytes)
            .expect("summary readable")
            .expect("summary present");
        // The `run` record (beside `clock`).
        let meta = summary
            .metadata_indexes
            .iter()
            .map(|i| mcap::read::metadata(&bytes, i).expect("metadata"))
            .find(|m| m.name == "run")
            .expect("run metadata");
        assert_eq!(meta.metadata.get("instance").map(String::as_str), Some("1"));
        check_second_file(&bytes);
        // The first instance saw no gap: its file has the channel but no gap message.
        assert!(!by_topic(&first_mcap).contains_key(GAPS_TOPIC));

        // A third instance takes the next free name and leaves the others alone.
        let third = start_logger(&ns, dir.path());
        wait_for_subscribers(&bus, 1, || !third.thread.is_finished());
        let c = third.stop();
        assert_eq!(
            c["mcap_file"],
            mcap_path(dir.path(), 2).display().to_string()
        );
        assert_eq!(std::fs::read(&second_path).expect("run.1.mcap"), bytes);
        assert_eq!(
            seqs(&jsonl(dir.path(), services::TELEMETRY)),
            expected_seqs()
        );
    }
    Bus::remove_namespace_segment(&ns).expect("remove the namespace segment");
}

/// The real process, killed (SIGKILL) as a crash would, with a line cut in the middle; the
/// restarted process removes the cut line and goes on.
#[test]
fn a_killed_logger_process_is_restarted_without_losing_its_data() {
    let dir = tempfile::tempdir().expect("temp dir");
    let ns = namespace();
    let spawn = || {
        std::process::Command::new(env!("CARGO_BIN_EXE_logger"))
            .args(["--namespace", &ns, "--set", "chunk_interval=100ms", "--out"])
            .arg(dir.path())
            .arg("--scenario")
            .arg(scenario_file())
            .spawn()
            .expect("logger starts")
    };
    {
        let bus = Bus::open(&ns, "test").expect("bus");
        let mut p = Publishers::open(&bus);
        let mut first = spawn();
        wait_for_subscribers(&bus, 1, || first.try_wait().ok().flatten().is_none());
        p.publish_cycles(1..=10);
        // Longer than the chunk interval plus a wake-up period: the samples are on disk.
        std::thread::sleep(Duration::from_millis(500));
        let killed = std::process::Command::new("kill")
            .args(["-KILL", &first.id().to_string()])
            .status()
            .expect("kill runs");
        assert!(killed.success());
        first.wait().expect("the logger ended");
        bus.cleanup_dead_nodes();
        // What a kill during a write leaves: a cut line.
        let tel = jsonl(dir.path(), services::TELEMETRY);
        let mut cut = std::fs::read(&tel).expect("jsonl");
        let intact = cut.clone();
        cut.extend_from_slice(b"{\"log_ns\":123,\"sample\":{\"header\":{\"cyc");
        std::fs::write(&tel, &cut).expect("write");
        let first_mcap = std::fs::read(dir.path().join(MCAP_FILE)).expect("run.mcap");

        p.publish_cycles(11..=15);
        let mut second = spawn();
        wait_for_subscribers(&bus, 1, || second.try_wait().ok().flatten().is_none());
        p.publish_cycles(16..=20);
        std::thread::sleep(Duration::from_millis(300));
        let term = std::process::Command::new("kill")
            .args(["-TERM", &second.id().to_string()])
            .status()
            .expect("kill runs");
        assert!(term.success());
        assert!(second.wait().expect("the logger ended").success());

        let now = std::fs::read(&tel).expect("jsonl");
        assert!(now.starts_with(&intact), "the complete lines are kept");
        for service in services::ALL {
            assert_eq!(
                seqs(&jsonl(dir.path(), service)),
                expected_seqs(),
                "{service}"
            );
        }
        // The killed instance's file is as it left it, and still readable.
        assert_eq!(
            std::fs::read(dir.path().join(MCAP_FILE)).expect("mcap"),
            first_mcap
        );
        assert_eq!(by_topic(&first_mcap)[services::TELEMETRY].len(), 10);
        let bytes = std::fs::read(mcap_path(dir.path(), 1)).expect("run.1.mcap exists");
        assert!(matches!(mcap::Summary::read(&bytes), Ok(Some(_))));
        check_second_file(&bytes);
    }
    Bus::remove_namespace_segment(&ns).expect("remove the namespace segment");
}
