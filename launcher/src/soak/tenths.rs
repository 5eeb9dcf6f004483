//! The latency of a run over time: its cycle reports (the logger's `log/cycle_report.jsonl`)
//! cut into ten tenths in cycle order, each summed up as the run's own table is
//! ([`LatencyBook`]: e2e with the wire time, and the budget's misses).

use crate::latency::{summarize, LatencyBook, LatencyStats};
use serde::Serialize;
use shared_types::CycleReport;
use std::io::BufRead;
use std::path::Path;

/// One tenth of a run.
#[derive(Debug, Clone, Serialize)]
pub struct Tenth {
    /// 1-10.
    pub tenth: u32,
    pub first_cycle: u64,
    pub last_cycle: u64,
    pub e2e_us: LatencyStats,
    /// The hop the logger's listeners used to slow (link -> odometry).
    pub hop_link_odometry_us: LatencyStats,
    pub deadline_misses: u64,
    pub deadline_misses_stage_compute: u64,
}

#[derive(serde::Deserialize)]
struct Line {
    sample: CycleReport,
}

/// Why the cycle reports could not be read.
#[derive(Debug, thiserror::Error)]
pub enum TenthsError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path} line {line}: not a cycle report: {source}")]
    Parse {
        path: String,
        line: usize,
        source: serde_json::Error,
    },
}

/// The cycle reports of a run directory's log, in file order. A cut last line (a killed
/// logger) is skipped; any other bad line is an error naming file and line.
pub fn read_reports(run_dir: &Path) -> Result<Vec<CycleReport>, TenthsError> {
    let path = run_dir.join("log/cycle_report.jsonl");
    let name = path.display().to_string();
    let file = std::fs::File::open(&path).map_err(|source| TenthsError::Read {
        path: name.clone(),
        source,
    })?;
    let mut out = Vec::new();
    let mut cut: Option<(usize, serde_json::Error)> = None;
    for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|source| TenthsError::Read {
            path: name.clone(),
            source,
        })?;
        if let Some((at, source)) = cut.take() {
            return Err(TenthsError::Parse {
                path: name,
                line: at + 1,
                source,
            });
        }
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<Line>(&line) {
            Ok(l) => out.push(l.sample),
            // Only the last line may be cut: decided when another line follows.
            Err(e) => cut = Some((i, e)),
        }
    }
    Ok(out)
}

/// The reports cut into ten tenths in order (fewer when there are fewer than ten).
pub fn tenths(reports: &[CycleReport], budget_ns: u64) -> Vec<Tenth> {
    let n = reports.len();
    (0..10usize)
        .filter_map(|k| {
            let part = &reports[k * n / 10..(k + 1) * n / 10];
            let (first, last) = (part.first()?, part.last()?);
            let mut book = LatencyBook::new(budget_ns);
            for r in part {
                book.record(r);
            }
            Some(Tenth {
                tenth: k as u32 + 1,
                first_cycle: first.header.cycle,
                last_cycle: last.header.cycle,
                e2e_us: summarize(book.e2e()),
                hop_link_odometry_us: book
                    .span("hop_link_odometry")
                    .map(summarize)
                    .unwrap_or_default(),
                deadline_misses: book.misses(),
                deadline_misses_stage_compute: book.misses_by_compute(),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::Stamp;

    fn report(cycle: u64, e2e_us: u64) -> CycleReport {
        let mut r = CycleReport::default();
        r.header.cycle = cycle;
        let t0 = 1_000_000 + cycle * 10_000_000;
        r.header.stamps.set(Stamp::TelemetryArrived, t0);
        r.header
            .stamps
            .set(Stamp::SetpointApplied, t0 + e2e_us * 1000);
        r
    }

    #[test]
    fn ten_tenths_in_cycle_order_with_their_own_latency() {
        // 1,000 cycles; the last tenth is slower, and one cycle in it misses a 1 ms budget.
        let reports: Vec<CycleReport> = (1..=1000)
            .map(|c| {
                report(
                    c,
                    if c > 900 { 400 } else { 200 } + 5000 * (c == 950) as u64,
                )
            })
            .collect();
        let t = tenths(&reports, 1_000_000);
        assert_eq!(t.len(), 10);
        assert_eq!((t[0].first_cycle, t[0].last_cycle), (1, 100));
        assert_eq!((t[9].first_cycle, t[9].last_cycle), (901, 1000));
        let p50 = |x: &Tenth| x.e2e_us.p50.unwrap_or(0.0);
        assert!((p50(&t[0]) - 200.0).abs() < 1.0, "{}", p50(&t[0]));
        assert!((p50(&t[9]) - 400.0).abs() < 1.0, "{}", p50(&t[9]));
        assert_eq!(t.iter().map(|x| x.deadline_misses).sum::<u64>(), 1);
        assert_eq!(t[9].deadline_misses, 1);
        assert_eq!(t[0].e2e_us.count, 100);
        assert_eq!(tenths(&reports[..3], 1_000_000).len(), 3);
    }

    #[test]
    fn a_cut_last_line_is_skipped_and_a_bad_line_named() {
        let dir = tempfile::tempdir().expect("temp dir");
        std::fs::create_dir_all(dir.path().join("log")).expect("mkdir");
        let path = dir.path().join("log/cycle_report.jsonl");
        let line =
            |c| serde_json::json!({"log_ns": 1, "sample": report(c, 200)}).to_string() + "\n";
        std::fs::write(&path, line(1) + &line(2) + "{\"log_ns\":3,\"sam").expect("write");
        assert_eq!(read_reports(dir.path()).expect("read").len(), 2);
        std::fs::write(&path, line(1) + "{\"log_ns\":3}\n" + &line(3)).expect("write");
        let e = read_reports(dir.path()).expect_err("a bad line");
        assert!(e.to_string().contains("line 2"), "{e}");
        assert!(e.to_string().contains("cycle_report.jsonl"), "{e}");
    }
}
