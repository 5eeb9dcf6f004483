//! How long reading a long run's log and drawing its pictures take, and how big they are:
//! `cargo bench -p plots --bench long_run [-- CYCLES]` (default 100,000 cycles of 13 PI
//! periods each, the default cycle's telemetry). Writes the synthetic run into a temporary
//! directory, then times `RunLog::read` and `plot_run` (which reads again).

use plots::{plot_run, RunLog};
use scenario::Scenario;
use shared_types::{
    CycleReport, Header, PoseEstimate, PoseSample, SetpointSample, Stamp, Stamps, Telemetry,
    WheelPair, STATUS_SIMULATED,
};
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::Instant;

fn writer(path: &Path) -> BufWriter<std::fs::File> {
    match std::fs::File::create(path) {
        Ok(f) => BufWriter::new(f),
        Err(e) => panic!("{}: {e}", path.display()),
    }
}

fn line<T: serde::Serialize>(out: &mut impl Write, log_ns: u64, sample: &T) {
    let l = serde_json::json!({ "log_ns": log_ns, "sample": sample });
    if let Err(e) = writeln!(out, "{l}") {
        panic!("writing the synthetic log: {e}");
    }
}

fn synthetic(dir: &Path, cycles: u64) {
    let log = dir.join("log");
    if let Err(e) = std::fs::create_dir_all(&log) {
        panic!("{}: {e}", log.display());
    }
    let mut tel = writer(&log.join("telemetry.jsonl"));
    let mut pose = writer(&log.join("pose.jsonl"));
    let mut set = writer(&log.join("setpoint.jsonl"));
    let mut rep = writer(&log.join("cycle_report.jsonl"));
    for c in 1..=cycles {
        let s = c as f64 / cycles as f64;
        let p = PoseSample {
            x_m: 2.5 * (s * 40.0 * std::f64::consts::PI).sin().abs(),
            y_m: 2.5 * s,
            theta_rad: 0.0,
        };
        let mut stamps = Stamps::default();
        for (i, st) in Stamp::ALL.iter().enumerate() {
            stamps.set(*st, 10_000_000 * c + (i as u64) * (20_000 + c % 7_000));
        }
        let header = Header {
            cycle: c,
            seq: c,
            stamps,
        };
        let wave = (c as f64 * 0.01).sin();
        let mut t = Telemetry {
            header,
            n_periods: 13,
            status: STATUS_SIMULATED,
            pi_period_s: 0.033,
            lag_s: 0.051,
            true_pose: p,
            ..Default::default()
        };
        for i in 0..13 {
            t.measured[i] = WheelPair {
                right_rad_s: 5.0 + wave + 0.01 * i as f64,
                left_rad_s: 5.0 - wave,
            };
        }
        line(&mut tel, c, &t);
        line(
            &mut pose,
            c,
            &PoseEstimate {
                header,
                pose: p,
                ..Default::default()
            },
        );
        line(
            &mut set,
            c,
            &SetpointSample {
                header,
                input_pose: p,
                vortex_active: (c % 3 == 0) as u32,
                ..Default::default()
            },
        );
        line(
            &mut rep,
            c,
            &CycleReport {
                header,
                ..Default::default()
            },
        );
    }
    for mut w in [tel, pose, set, rep] {
        if let Err(e) = w.flush() {
            panic!("writing the synthetic log: {e}");
        }
    }
}

/// Times `RunLog::read` and `plot_run` (which reads again): (read s, telemetry rows, plot s,
/// the pictures).
fn read_and_plot(dir: &Path) -> (f64, usize, f64, Vec<std::path::PathBuf>) {
    let t = Instant::now();
    let log = RunLog::read(dir);
    let read_s = t.elapsed().as_secs_f64();
    let rows = log.map_or(0, |l| l.telemetry.len());
    let t = Instant::now();
    let files = match plot_run(dir, &Scenario::paper()) {
        Ok(f) => f,
        Err(e) => panic!("plot_run: {e}"),
    };
    (read_s, rows, t.elapsed().as_secs_f64(), files)
}

fn main() {
    let cycles: u64 = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(100_000);
    let dir = match tempfile::tempdir() {
        Ok(d) => d,
        Err(e) => panic!("temp dir: {e}"),
    };
    synthetic(dir.path(), cycles);
    let log_bytes: u64 = std::fs::read_dir(dir.path().join("log"))
        .map(|d| {
            d.flatten()
                .map(|e| e.metadata().map_or(0, |m| m.len()))
                .sum()
        })
        .unwrap_or(0);
    let (read_s, rows, plot_s, files) = read_and_plot(dir.path());
    println!(
        "{cycles} cycles ({rows} telemetry rows, log {:.1} MiB): RunLog::read {read_s:.3} s; \
         plot_run (read + 4 pictures) {plot_s:.3} s",
        log_bytes as f64 / 1048576.0
    );
    // The same again with this thread (and so the threads it starts) held to one core: what
    // reading and drawing on two threads gains, measured in this run.
    let pinned = core_affinity::get_core_ids()
        .and_then(|ids| ids.into_iter().next())
        .is_some_and(core_affinity::set_for_current);
    if pinned {
        let (one_read_s, _, one_plot_s, _) = read_and_plot(dir.path());
        println!(
            "  on one core: RunLog::read {one_read_s:.3} s, plot_run {one_plot_s:.3} s \
             (two threads take {:.2} and {:.2} of that)",
            read_s / one_read_s,
            plot_s / one_plot_s
        );
    }
    for f in files {
        let bytes = std::fs::metadata(&f).map_or(0, |m| m.len());
        let name = f.file_name().map(|n| n.to_string_lossy().into_owned());
        println!("  {:<18} {:>9} bytes", name.unwrap_or_default(), bytes);
    }
}
