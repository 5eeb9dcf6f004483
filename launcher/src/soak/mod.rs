//! `apf-nav soak`: a long real-time run of the simulated pipeline (as `profile` runs it, logger
//! on), watched from outside, that says whether anything drifts: the latency of the first,
//! middle and last tenth (all ten), each process's RSS and fds at start, in the second and
//! last tenth and at the end (/proc), the namespace's shared-memory files (/dev/shm), the
//! log's and run.mcap's growth per hour, and the size and drawing time of the run's pictures.

pub mod tenths;
pub mod watch;

use crate::error::RunError;
use crate::profile::{fast_launch, run_fast};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tenths::Tenth;
use watch::{ProcessTrend, ShmTrend, Watch};

#[derive(Debug, Clone)]
pub struct SoakOptions {
    pub run: crate::profile::FastRun,
    /// Draw the run's pictures at the end and report their sizes.
    pub plot: bool,
}

/// A picture of the run: its name and size.
#[derive(Debug, Clone, Serialize)]
pub struct Picture {
    pub name: String,
    pub bytes: u64,
}

/// What `apf-nav soak` reports (and writes with `--json`).
#[derive(Debug, Clone, Serialize)]
pub struct Soak {
    /// How the run ended (`link_finished` when it did all its cycles).
    pub end_reason: String,
    pub events: Vec<String>,
    pub cycles: u64,
    pub cycle_us: f64,
    pub wall_duration_s: f64,
    pub budget_us: f64,
    pub deadline_misses: u64,
    pub deadline_misses_stage_compute: u64,
    pub deadline_misses_host_stall: u64,
    pub log_dropped: u64,
    /// The run's cycle reports in ten tenths (from its log).
    pub tenths: Vec<Tenth>,
    pub processes: BTreeMap<String, ProcessTrend>,
    pub shm: ShmTrend,
    /// How many times the watch looked (once a second).
    pub looks: u64,
    pub mcap_bytes: u64,
    pub mcap_bytes_per_hour: f64,
    pub log_bytes: u64,
    pub log_bytes_per_hour: f64,
    pub pictures: Vec<Picture>,
    /// Reading the log and drawing every picture.
    pub plot_s: Option<f64>,
    pub restarts: BTreeMap<String, u32>,
    pub run_dir: String,
}

fn default_out(launch: &crate::config::Launch) -> PathBuf {
    crate::run::new_run_dir(launch, "soak-")
}

/// Bytes of the run's MCAP files (`run.mcap`, and `run.N.mcap` of restarted loggers).
fn mcap_bytes(run_dir: &Path) -> u64 {
    std::fs::read_dir(run_dir)
        .map(|entries| {
            entries
                .flatten()
                .filter(|e| {
                    let n = e.file_name().to_string_lossy().into_owned();
                    n.starts_with("run.") && n.ends_with(".mcap")
                })
                .map(|e| e.metadata().map_or(0, |m| m.len()))
                .sum()
        })
        .unwrap_or(0)
}

fn dir_bytes(dir: &Path) -> u64 {
    std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .flatten()
                .map(|e| e.metadata().map_or(0, |m| m.len()))
                .sum()
        })
        .unwrap_or(0)
}

/// Draws the run's pictures; their sizes and how long reading and drawing took.
fn pictures(run_dir: &Path) -> Result<(Vec<Picture>, f64), RunError> {
    let (scenario, _) = scenario::Scenario::load(&run_dir.join("scenario.toml"))?;
    let started = Instant::now();
    let files = plots::plot_run(run_dir, &scenario)
        .map_err(|e| RunError::Profile(format!("the pictures of {}: {e}", run_dir.display())))?;
    let took = started.elapsed().as_secs_f64();
    let pictures = files
        .iter()
        .map(|f| Picture {
            name: f
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            bytes: std::fs::metadata(f).map_or(0, |m| m.len()),
        })
        .collect();
    Ok((pictures, took))
}

pub fn soak(opts: &SoakOptions) -> Result<Soak, RunError> {
    let launch = fast_launch(&opts.run)?;
    let out = opts.run.out.clone().unwrap_or_else(|| default_out(&launch));
    let watch = Watch::start(out.clone(), Duration::from_secs(1));
    let ran = run_fast(&launch, opts.run.cycle, opts.run.cycles, Some(out), None);
    let all_looks = watch.finish();
    let looks = watch::while_running(&all_looks);
    let result = ran?;
    let s = result.summary;
    let run_dir = result.run_dir;
    let reports = tenths::read_reports(&run_dir)
        .map_err(|e| RunError::Profile(format!("the soak's latency over time: {e}")))?;
    let budget_ns = (s.budget_us * 1000.0) as u64;
    let per_hour = |bytes: u64| {
        if s.wall_duration_s > 0.0 {
            bytes as f64 * 3600.0 / s.wall_duration_s
        } else {
            0.0
        }
    };
    let (mcap, log) = (mcap_bytes(&run_dir), dir_bytes(&run_dir.join("log")));
    let (pictures, plot_s) = if opts.plot {
        let (p, t) = pictures(&run_dir)?;
        (p, Some(t))
    } else {
        (Vec::new(), None)
    };
    let out = Soak {
        end_reason: s.outcome.end_reason.name().to_string(),
        events: s.events.clone(),
        cycles: s
            .processes
            .get("link")
            .and_then(|p| p.counters::<runtime::LinkCounters>())
            .map_or(0, |c| c.cycles),
        cycle_us: opts.run.cycle.as_secs_f64() * 1e6,
        wall_duration_s: s.wall_duration_s,
        budget_us: s.budget_us,
        deadline_misses: s.deadline_misses,
        deadline_misses_stage_compute: s.deadline_misses_stage_compute,
        deadline_misses_host_stall: s.deadline_misses_host_stall,
        log_dropped: s.log_dropped,
        tenths: tenths::tenths(&reports, budget_ns),
        processes: watch::trends(looks),
        shm: watch::shm_trend(looks),
        looks: looks.len() as u64,
        mcap_bytes: mcap,
        mcap_bytes_per_hour: per_hour(mcap),
        log_bytes: log,
        log_bytes_per_hour: per_hour(log),
        pictures,
        plot_s,
        restarts: s
            .processes
            .iter()
            .map(|(k, p)| (k.clone(), p.restarts))
            .collect(),
        run_dir: run_dir.display().to_string(),
    };
    if let Some(path) = &opts.run.json {
        let bytes = serde_json::to_vec_pretty(&serde_json::to_value(&out)?)?;
        std::fs::write(path, bytes).map_err(|source| RunError::Write {
            path: path.clone(),
            source,
        })?;
    }
    Ok(out)
}

/// The soak's report, as printed.
pub fn report(s: &Soak) -> String {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.1}"));
    let mib = |kib: u64| kib as f64 / 1024.0;
    let mut out = format!(
        "soak: {} cycles of {:.0} us in {:.0} s, ended {}; deadline misses {} (stage compute \
         {}, host stall {}); log_dropped {}\n",
        s.cycles,
        s.cycle_us,
        s.wall_duration_s,
        s.end_reason,
        s.deadline_misses,
        s.deadline_misses_stage_compute,
        s.deadline_misses_host_stall,
        s.log_dropped
    );
    out.push_str(&format!(
        "{:<6} {:>15} {:>9} {:>9} {:>9} {:>9} {:>13} {:>7}\n",
        "tenth", "cycles", "e2e p50", "p90", "p99", "max", "hop l->o p50", "misses"
    ));
    for t in &s.tenths {
        out.push_str(&format!(
            "{:<6} {:>15} {:>9} {:>9} {:>9} {:>9} {:>13} {:>7}\n",
            t.tenth,
            format!("{}-{}", t.first_cycle, t.last_cycle),
            f(t.e2e_us.p50),
            f(t.e2e_us.p90),
            f(t.e2e_us.p99),
            f(t.e2e_us.max),
            f(t.hop_link_odometry_us.p50),
            t.deadline_misses
        ));
    }
    out.push_str(&format!(
        "{:<16} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}\n",
        "RSS MiB / fds", "start", "2nd tenth", "last tenth", "end", "growth", "fds"
    ));
    let opt = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.2}"));
    for (slot, p) in &s.processes {
        out.push_str(&format!(
            "{:<16} {:>10.2} {:>10} {:>10} {:>10.2} {:>10} {:>10}\n",
            slot,
            mib(p.rss_kib_start),
            opt(p.rss_kib_second_tenth.map(mib)),
            opt(p.rss_kib_last_tenth.map(mib)),
            mib(p.rss_kib_end),
            opt(p.rss_growth_kib.map(|g| g as f64 / 1024.0)),
            format!("{}->{} (max {})", p.fds_start, p.fds_end, p.fds_max)
        ));
    }
    out.push_str("anonymous RSS (heap, stacks) MiB: ");
    let anon: Vec<String> = s
        .processes
        .iter()
        .map(|(slot, p)| {
            format!(
                "{slot} {:.2} -> {:.2} (second to last tenth {})",
                mib(p.anon_kib_start),
                mib(p.anon_kib_end),
                opt(p.anon_growth_kib.map(|g| g as f64 / 1024.0))
            )
        })
        .collect();
    out.push_str(&anon.join("; "));
    out.push('\n');
    out.push_str(&format!(
        "/dev/shm: {} -> {} files (max {}), {:.2} -> {:.2} MiB\n",
        s.shm.files_start,
        s.shm.files_end,
        s.shm.files_max,
        s.shm.bytes_start as f64 / 1048576.0,
        s.shm.bytes_end as f64 / 1048576.0
    ));
    out.push_str(&format!(
        "run.mcap {:.1} MiB ({:.1} MiB per hour); log/ {:.1} MiB ({:.1} MiB per hour)\n",
        s.mcap_bytes as f64 / 1048576.0,
        s.mcap_bytes_per_hour / 1048576.0,
        s.log_bytes as f64 / 1048576.0,
        s.log_bytes_per_hour / 1048576.0
    ));
    if let Some(t) = s.plot_s {
        let sizes: Vec<String> = s
            .pictures
            .iter()
            .map(|p| format!("{} {:.0} KiB", p.name, p.bytes as f64 / 1024.0))
            .collect();
        out.push_str(&format!(
            "pictures in {t:.2} s (reading the log included): {}\n",
            sizes.join(", ")
        ));
    }
    for e in &s.events {
        out.push_str(&format!("event: {e}\n"));
    }
    out.push_str(&format!("run directory: {}", s.run_dir));
    out
}
