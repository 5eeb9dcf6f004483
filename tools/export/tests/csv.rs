//! A synthetic run directory in the logger's formats, exported, read back with a plain split.

use export::records::read_jsonl;
use export::{export_csv, export_csv_from, ExportError, RunRecords, Source, CSV_FILES};
use shared_types::{
    services, Command, CycleReport, Header, PoseEstimate, PoseSample, SetpointSample, Stamp,
    Stamps, Telemetry, WheelPair, STATUS_SIMULATED,
};
use std::io::Write;
use std::path::Path;

const CYCLES: u64 = 12;

fn header(cycle: u64) -> Header {
    let mut stamps = Stamps::default();
    for (i, s) in Stamp::ALL.iter().enumerate() {
        stamps.set(*s, 5_000_000_000 + 480_000_000 * cycle + 7_000 * i as u64);
    }
    Header {
        cycle,
        seq: cycle + 1,
        stamps,
    }
}

fn telemetry(cycle: u64) -> Telemetry {
    let c = cycle as f64;
    let mut t = Telemetry {
        header: header(cycle),
        n_periods: 13,
        status: STATUS_SIMULATED,
        pi_period_s: 0.033,
        lag_s: 0.051,
        setpoint_in_force: WheelPair {
            right_rad_s: 5.0 + c / 3.0,
            left_rad_s: -0.1 * c,
        },
        setpoint_next: WheelPair {
            right_rad_s: 5.5,
            left_rad_s: 1e-9 * c,
        },
        last_setpoint_seq: cycle,
        // Near the i32 wrap, as a long run's counters are.
        count_right: i32::MAX.wrapping_add(cycle as i32 * 40),
        count_left: -(cycle as i32) * 35,
        mcu_cycle: u32::MAX.wrapping_add(cycle as u32),
        counts_per_wheel_rev: 576,
        true_pose: PoseSample {
            x_m: 0.1 * c,
            y_m: (c * 0.7).sin(),
            theta_rad: std::f64::consts::PI / (c + 1.0),
        },
        ..Default::default()
    };
    for (i, m) in t.measured[..13].iter_mut().enumerate() {
        m.right_rad_s = 4.0 + c / 7.0 + i as f64 * 0.01;
        m.left_rad_s = 3.0 - (i as f64).sqrt();
    }
    t
}

fn pose(cycle: u64) -> PoseEstimate {
    let c = cycle as f64;
    PoseEstimate {
        header: header(cycle),
        pose: PoseSample {
            x_m: 0.1 * c + 1e-4,
            y_m: c.cos(),
            theta_rad: 0.3,
        },
        predicted: PoseSample {
            x_m: 0.1 * c + 0.05,
            y_m: c.cos() + 0.01,
            theta_rad: 0.31,
        },
        use_predicted: 1,
        link_status: STATUS_SIMULATED,
        bridged_cycles: (cycle % 3) as u32,
    }
}

fn setpoint(cycle: u64) -> SetpointSample {
    let c = cycle as f64;
    SetpointSample {
        header: header(cycle),
        wheels: WheelPair {
            right_rad_s: 6.0 - c / 11.0,
            left_rad_s: 2.0 + c / 13.0,
        },
        force_x: 2.5 * (c / 5.0).cos(),
        // A refused input's unknown distance; cycle 4 has a non-finite force (JSON null).
        force_y: if cycle == 4 { f64::NAN } else { 0.25 * c },
        input_pose: pose(cycle).predicted,
        distance_to_goal_m: if cycle == 3 { -1.0 } else { 3.5 - 0.1 * c },
        state: (cycle == CYCLES - 1) as u32,
        vortex_active: matches!(cycle % 3, 0) as u32,
    }
}

fn log_ns(cycle: u64) -> u64 {
    5_000_000_000 + 480_000_000 * cycle + 90_000
}

/// Writes `samples` as the logger does: `{"log_ns":..,"sample":{..}}` per line.
fn write_jsonl<T: serde::Serialize>(path: &Path, samples: &[(u64, T)], tail: &str) {
    let mut f = std::fs::File::create(path).expect("create jsonl");
    for (ns, s) in samples {
        let sample = serde_json::to_string(s).expect("encode");
        writeln!(f, "{{\"log_ns\":{ns},\"sample\":{sample}}}").expect("write");
    }
    f.write_all(tail.as_bytes()).expect("write tail");
}

fn synthetic_run(dir: &Path) {
    let log = dir.join("log");
    std::fs::create_dir_all(&log).expect("mkdir");
    let cycles = 0..CYCLES;
    fn of<T>(f: fn(u64) -> T) -> Vec<(u64, T)> {
        (0..CYCLES).map(|c| (log_ns(c), f(c))).collect()
    }
    // A logger killed while writing the last line leaves it cut: it is skipped.
    write_jsonl(
        &log.join("telemetry.jsonl"),
        &of(telemetry),
        "{\"log_ns\":1,\"sam",
    );
    write_jsonl(&log.join("pose.jsonl"), &of(pose), "");
    write_jsonl(&log.join("setpoint.jsonl"), &of(setpoint), "");
    let reports: Vec<(u64, CycleReport)> = cycles
        .clone()
        .map(|c| {
            (
                log_ns(c) + 1,
                CycleReport {
                    header: header(c),
                    setpoint_seq: c + 1,
                    wire_time_ns: 1234 * c,
                },
            )
        })
        .collect();
    write_jsonl(&log.join("cycle_report.jsonl"), &reports, "");
    // No command.jsonl: a run where nothing was commanded (the file is optional).
}

/// A CSV file as its header and rows of cells, split the plain way.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).expect("csv readable");
    assert!(text.ends_with('\n'), "{}: no final newline", path.display());
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("a header row")
        .split(',')
        .map(String::from)
        .collect();
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), header.len(), "{} row {}", path.display(), i + 1);
    }
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

fn f64_at(row: &[String], i: usize) -> f64 {
    row[i]
        .parse()
        .unwrap_or_else(|e| panic!("cell {:?}: {e}", row[i]))
}

#[test]
fn every_channel_becomes_a_csv_with_flat_columns_and_exact_values() {
    let run = tempfile::tempdir().expect("temp dir");
    let out = tempfile::tempdir().expect("temp dir");
    synthetic_run(run.path());
    let files = export_csv(run.path(), &out.path().join("csv")).expect("export");
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_name().expect("name").to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, CSV_FILES);

    // Telemetry: the header row as documented, one row per complete line.
    let (h, rows) = read_csv(&files[0]);
    let mut expected_start = vec!["cycle".to_string(), "seq".to_string()];
    expected_start.extend(Stamp::ALL.iter().map(|s| format!("stamp_{}_ns", s.name())));
    expected_start.extend(["n_periods", "status", "pi_period_s", "lag_s"].map(String::from));
    expected_start.extend(["measured_0_right_rad_s", "measured_0_left_rad_s"].map(String::from));
    assert_eq!(h[..expected_start.len()], expected_start[..]);
    assert_eq!(
        h[h.len() - 6..],
        [
            "true_x_m",
            "true_y_m",
            "true_theta_rad",
            "true_min_clearance_m",
            "log_ns",
            "t_s"
        ]
        .map(String::from)
    );
    // 2 + 8 stamps + 4 + 16 * 2 measured + 2 * 2 setpoints + 1 + 4 counts and cycle counter
    // (Telemetry.v2) + 3 true pose + the path's clearance (Telemetry.v3) + log_ns + t_s
    assert_eq!(h.len(), 2 + 8 + 4 + 32 + 4 + 1 + 4 + 3 + 1 + 1 + 1);
    assert_eq!(rows.len() as u64, CYCLES, "the cut last line is skipped");
    for (c, row) in (0..CYCLES).zip(&rows) {
        let t = telemetry(c);
        assert_eq!(row[col(&h, "cycle")], c.to_string());
        assert_eq!(row[col(&h, "seq")], (c + 1).to_string());
        assert_eq!(
            row[col(&h, "stamp_planner_received_ns")],
            t.header.stamps.get(Stamp::PlannerReceived).to_string()
        );
        assert_eq!(row[col(&h, "status")], STATUS_SIMULATED.to_string());
        assert_eq!(row[col(&h, "log_ns")], log_ns(c).to_string());
        // Seconds since the run's first cycle (the first telemetry's log time).
        let t_s = f64_at(row, col(&h, "t_s"));
        assert!(
            (t_s - (log_ns(c) - log_ns(0)) as f64 / 1e9).abs() < 1e-12,
            "{t_s}"
        );
        assert_eq!(row[col(&h, "count_right")], t.count_right.to_string());
        assert_eq!(row[col(&h, "count_left")], t.count_left.to_string());
        assert_eq!(row[col(&h, "mcu_cycle")], t.mcu_cycle.to_string());
        assert_eq!(row[col(&h, "counts_per_wheel_rev")], "576");
        for (name, v) in [
            ("measured_3_left_rad_s", t.measured[3].left_rad_s),
            ("measured_12_right_rad_s", t.measured[12].right_rad_s),
            ("measured_15_right_rad_s", 0.0),
            (
                "setpoint_in_force_right_rad_s",
                t.setpoint_in_force.right_rad_s,
            ),
            ("setpoint_next_left_rad_s", t.setpoint_next.left_rad_s),
            ("true_y_m", t.true_pose.y_m),
            ("true_theta_rad", t.true_pose.theta_rad),
            ("pi_period_s", 0.033),
        ] {
            let got = f64_at(row, col(&h, name));
            assert_eq!(got.to_bits(), v.to_bits(), "cycle {c} {name}: {got} != {v}");
        }
    }

    // Pose and setpoint: the `_pose` suffix goes, NaN (JSON null) reads as NaN.
    let (h, rows) = read_csv(&files[1]);
    assert_eq!(rows.len() as u64, CYCLES);
    assert_eq!(
        f64_at(&rows[5], col(&h, "predicted_x_m")),
        pose(5).predicted.x_m
    );
    assert_eq!(f64_at(&rows[5], col(&h, "pose_y_m")), pose(5).pose.y_m);
    assert_eq!(rows[5][col(&h, "use_predicted")], "1");
    assert_eq!(rows[5][col(&h, "bridged_cycles")], "2");
    let (h, rows) = read_csv(&files[2]);
    assert_eq!(rows.len() as u64, CYCLES);
    assert_eq!(rows[4][col(&h, "force_y")], "NaN");
    assert!(f64_at(&rows[4], col(&h, "force_y")).is_nan());
    assert_eq!(f64_at(&rows[3], col(&h, "distance_to_goal_m")), -1.0);
    assert_eq!(
        f64_at(&rows[7], col(&h, "input_x_m")),
        setpoint(7).input_pose.x_m
    );
    assert_eq!(
        f64_at(&rows[7], col(&h, "wheels_left_rad_s")).to_bits(),
        setpoint(7).wheels.left_rad_s.to_bits()
    );
    assert_eq!(rows[9][col(&h, "vortex_active")], "1");
    assert_eq!(rows[(CYCLES - 1) as usize][col(&h, "state")], "1");

    let (h, rows) = read_csv(&files[3]);
    assert_eq!(rows.len() as u64, CYCLES);
    assert_eq!(rows[6][col(&h, "wire_time_ns")], (1234 * 6).to_string());
    assert_eq!(rows[6][col(&h, "setpoint_seq")], "7");

    // No command.jsonl: the header only.
    let (h, rows) = read_csv(&files[4]);
    assert!(rows.is_empty());
    assert_eq!(h.last().map(String::as_str), Some("t_s"));
    assert!(h.contains(&"kind".to_string()));
}

#[test]
fn the_typed_reader_gives_back_the_samples_bit_for_bit() {
    let run = tempfile::tempdir().expect("temp dir");
    synthetic_run(run.path());
    let t = read_jsonl::<Telemetry>(&run.path().join("log/telemetry.jsonl")).expect("read");
    assert_eq!(t.len() as u64, CYCLES);
    for (c, r) in (0..CYCLES).zip(&t) {
        assert_eq!(r.sample, telemetry(c));
        assert_eq!(r.log_ns, log_ns(c));
    }
    let s = read_jsonl::<SetpointSample>(&run.path().join("log/setpoint.jsonl")).expect("read");
    for (c, r) in (0..CYCLES).zip(&s) {
        let (mut got, mut want) = (r.sample, setpoint(c));
        assert_eq!(got.force_y.is_nan(), want.force_y.is_nan());
        (got.force_y, want.force_y) = (0.0, 0.0);
        assert_eq!(got, want);
    }
}

#[test]
fn a_bad_line_is_an_error_naming_the_file_and_line() {
    let run = tempfile::tempdir().expect("temp dir");
    synthetic_run(run.path());
    let path = run.path().join("log/pose.jsonl");
    let text = std::fs::read_to_string(&path).expect("read");
    let mut lines: Vec<&str> = text.lines().collect();
    lines[2] = r#"{"log_ns":5,"sample":{"header":{"cycle":"two"}}}"#;
    std::fs::write(&path, lines.join("\n") + "\n").expect("write");
    let e = export_csv(run.path(), run.path()).expect_err("must fail");
    assert!(matches!(e, ExportError::Parse { line: 3, .. }), "{e:?}");
    let text = e.to_string();
    assert!(text.contains("pose.jsonl line 3: column"), "{text}");

    // A line that is complete (it ends with a newline) but not a sample is not skipped either.
    std::fs::write(&path, text).expect("write");
    let path = run.path().join("log/cycle_report.jsonl");
    std::fs::write(&path, "{\"log_ns\":1,\"sam\n").expect("write");
    let e = export_csv(run.path(), run.path()).expect_err("must fail");
    assert!(e.to_string().contains("cycle_report.jsonl line 1"), "{e}");

    let e = export_csv(&run.path().join("nothing"), run.path()).expect_err("must fail");
    assert!(e.to_string().contains("nothing"), "{e}");
}

/// What the logger writes into its MCAP file, in miniature: a `/world` channel and one `json`
/// channel per service.
fn write_mcap(path: &Path, cycles: std::ops::Range<u64>) -> Vec<u8> {
    let mut w = mcap::Writer::new(std::io::Cursor::new(Vec::new())).expect("writer");
    let schema = w.add_schema("s", "jsonschema", b"{}").expect("schema");
    let world = w
        .add_channel(schema, "/world", "json", &Default::default())
        .expect("channel");
    let ch = |w: &mut mcap::Writer<_>, topic| {
        w.add_channel(schema, topic, "json", &Default::default())
            .expect("channel")
    };
    let (tel, set) = (
        ch(&mut w, services::TELEMETRY),
        ch(&mut w, services::SETPOINT),
    );
    let cmd = ch(&mut w, services::COMMAND);
    let msg = |w: &mut mcap::Writer<_>, channel_id, log_time, data: &[u8]| {
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id,
                sequence: 0,
                log_time,
                publish_time: log_time,
            },
            data,
        )
        .expect("message")
    };
    msg(&mut w, world, 1, br#"{"name":"paper"}"#);
    for c in cycles {
        let json = serde_json::to_vec(&telemetry(c)).expect("encode");
        msg(&mut w, tel, log_ns(c), &json);
        let json = serde_json::to_vec(&setpoint(c)).expect("encode");
        msg(&mut w, set, log_ns(c) + 2, &json);
    }
    let stop = Command {
        header: header(99),
        kind: 1,
    };
    msg(&mut w, cmd, 7, &serde_json::to_vec(&stop).expect("encode"));
    w.finish().expect("finish");
    let bytes = w.into_inner().into_inner();
    std::fs::write(path, &bytes).expect("write mcap");
    bytes
}

#[test]
fn without_a_log_directory_the_mcap_files_of_every_logger_instance_are_read_in_order() {
    let run = tempfile::tempdir().expect("temp dir");
    // A restarted logger wrote run.1.mcap after run.mcap; run.10.mcap sorts after run.2.mcap.
    write_mcap(&run.path().join("run.mcap"), 0..4);
    write_mcap(&run.path().join("run.1.mcap"), 4..6);
    write_mcap(&run.path().join("run.2.mcap"), 6..7);
    write_mcap(&run.path().join("run.10.mcap"), 7..9);
    std::fs::write(run.path().join("run.x.mcap"), b"not one of ours").expect("write");
    let out = run.path().join("csv");
    let files = export_csv(run.path(), &out).expect("export");
    let (h, rows) = read_csv(&files[0]);
    let cycles: Vec<String> = rows.iter().map(|r| r[col(&h, "cycle")].clone()).collect();
    assert_eq!(cycles, (0..9).map(|c| c.to_string()).collect::<Vec<_>>());
    assert_eq!(
        f64_at(&rows[5], col(&h, "measured_2_right_rad_s")),
        telemetry(5).measured[2].right_rad_s
    );
    assert_eq!(rows[5][col(&h, "log_ns")], log_ns(5).to_string());
    let (h, rows) = read_csv(&files[2]);
    assert_eq!(rows.len(), 9);
    assert_eq!(rows[4][col(&h, "force_y")], "NaN");
    let (_, rows) = read_csv(&files[4]);
    assert_eq!(rows.len(), 4, "one stop command per file");
    let (_, rows) = read_csv(&files[1]);
    assert!(rows.is_empty(), "no pose channel");

    // A file cut short by a killed logger is read up to where it was cut, not refused.
    let bytes = std::fs::read(run.path().join("run.10.mcap")).expect("read");
    std::fs::write(run.path().join("run.10.mcap"), &bytes[..bytes.len() / 2]).expect("write");
    let r = RunRecords::read(run.path(), Source::Mcap).expect("a cut file reads");
    assert!(r.telemetry.len() >= 7 && r.telemetry.len() <= 9);

    // With a log/ directory, Auto reads the JSON Lines; Mcap can still be asked for.
    synthetic_run(run.path());
    let r = RunRecords::read(run.path(), Source::Auto).expect("read");
    assert_eq!(r.telemetry.len() as u64, CYCLES);
    let files = export_csv_from(run.path(), &out, Source::Mcap).expect("export");
    let (_, rows) = read_csv(&files[0]);
    assert!((7..=9).contains(&rows.len()), "{} rows", rows.len());
}

/// A run with maps exports its CSV files all the same and says why its maps are not among them,
/// naming the file they are in; a run without says nothing.
#[test]
fn a_run_with_maps_says_why_they_are_not_exported() {
    let run = tempfile::tempdir().expect("temp dir");
    synthetic_run(run.path());
    assert_eq!(export::not_exported(run.path()), Vec::<String>::new());
    std::fs::write(run.path().join(export::MAP_LOG), "").expect("map log");
    let why = export::not_exported(run.path());
    assert_eq!(why.len(), 1, "{why:?}");
    assert!(
        why[0].contains("log/map.jsonl") && why[0].contains("not exported"),
        "{why:?}"
    );
    let out = tempfile::tempdir().expect("temp dir");
    assert_eq!(
        export_csv(run.path(), out.path()).expect("export").len(),
        CSV_FILES.len()
    );
}
