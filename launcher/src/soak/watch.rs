//! What a soak samples while the run goes, from outside it: each process's RSS and open file
//! descriptors (/proc), and the namespace's shared-memory files (/dev/shm), found through the
//! run directory's status.json (pids, namespace). Read once a second, off the run's path.

use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// One look at the run.
#[derive(Debug, Clone, Default)]
pub struct Look {
    /// Seconds since the watch started.
    pub at_s: f64,
    /// Per slot: (RSS KiB, open fds, anonymous RSS KiB).
    pub processes: BTreeMap<String, (u64, u64, u64)>,
    pub shm_files: u64,
    pub shm_bytes: u64,
}

/// (VmRSS, RssAnon) in KiB. RssAnon is the heap and stacks alone: the mapped binary's pages
/// (in VmRSS) come and go with the page cache, which other work on the machine evicts.
fn rss_kib(pid: u64) -> Option<(u64, u64)> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field = |name: &str| -> Option<u64> {
        let line = text.lines().find(|l| l.starts_with(name))?;
        line.split_whitespace().nth(1)?.parse().ok()
    };
    Some((field("VmRSS:")?, field("RssAnon:")?))
}

fn fd_count(pid: u64) -> Option<u64> {
    Some(std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?.count() as u64)
}

/// The namespace's files in /dev/shm: (count, bytes).
pub fn shm_of(namespace: &str) -> (u64, u64) {
    let (mut files, mut bytes) = (0, 0);
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            if runtime::is_resource_of(&e.file_name().to_string_lossy(), namespace) {
                files += 1;
                bytes += e.metadata().map_or(0, |m| m.len());
            }
        }
    }
    (files, bytes)
}

/// One look, if the run's status.json is there and names its processes.
fn look(run_dir: &Path, at_s: f64) -> Option<Look> {
    let text = std::fs::read_to_string(run_dir.join(crate::status::STATUS_FILE)).ok()?;
    let status: serde_json::Value = serde_json::from_str(&text).ok()?;
    if status["finished"] == serde_json::json!(true) {
        return None;
    }
    let mut out = Look {
        at_s,
        ..Look::default()
    };
    for p in status["processes"].as_array()? {
        let (Some(slot), Some(pid)) = (p["slot"].as_str(), p["pid"].as_u64()) else {
            continue;
        };
        if p["running"] != serde_json::json!(true) {
            continue;
        }
        if let (Some((rss, anon)), Some(fds)) = (rss_kib(pid), fd_count(pid)) {
            out.processes.insert(slot.to_string(), (rss, fds, anon));
        }
    }
    if let Some(ns) = status["namespace"].as_str() {
        (out.shm_files, out.shm_bytes) = shm_of(ns);
    }
    Some(out)
}

/// The sampling thread.
pub struct Watch {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<Vec<Look>>,
}

impl Watch {
    /// Looks at the run in `run_dir` every `every` until [`Watch::finish`].
    pub fn start(run_dir: PathBuf, every: Duration) -> Watch {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let started = Instant::now();
            let mut looks = Vec::new();
            while !flag.load(Ordering::Relaxed) {
                if let Some(l) = look(&run_dir, started.elapsed().as_secs_f64()) {
                    if !l.processes.is_empty() {
                        looks.push(l);
                    }
                }
                // Short sleeps, so that the end of the run is not waited for a whole period.
                let next = Instant::now() + every;
                while Instant::now() < next && !flag.load(Ordering::Relaxed) {
                    std::thread::sleep(Duration::from_millis(50));
                }
            }
            looks
        });
        Watch { stop, thread }
    }

    /// Stops the thread and returns what it saw.
    pub fn finish(self) -> Vec<Look> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().unwrap_or_default()
    }
}

/// A process's RSS and fds over a soak.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ProcessTrend {
    pub rss_kib_start: u64,
    /// Highest RSS in the second tenth of the run (after the start-up allocations); `None`
    /// when the process was not up then.
    pub rss_kib_second_tenth: Option<u64>,
    /// Highest RSS in the last tenth.
    pub rss_kib_last_tenth: Option<u64>,
    pub rss_kib_end: u64,
    /// Last tenth minus second tenth.
    pub rss_growth_kib: Option<i64>,
    /// The same for the anonymous RSS (heap, stacks): what a leak grows.
    pub anon_kib_start: u64,
    pub anon_kib_second_tenth: Option<u64>,
    pub anon_kib_last_tenth: Option<u64>,
    pub anon_kib_end: u64,
    pub anon_growth_kib: Option<i64>,
    pub fds_start: u64,
    pub fds_end: u64,
    pub fds_max: u64,
    pub looks: u64,
}

/// What the namespace held in /dev/shm over a soak.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ShmTrend {
    pub files_start: u64,
    pub files_end: u64,
    pub files_max: u64,
    pub bytes_start: u64,
    pub bytes_end: u64,
    pub bytes_max: u64,
}

/// Which tenth (0-9) of `span_s` starting at `t0` the time `t` falls in.
fn tenth(t: f64, t0: f64, span_s: f64) -> usize {
    if span_s <= 0.0 {
        return 0;
    }
    (((t - t0) / span_s) * 10.0).floor().clamp(0.0, 9.0) as usize
}

/// The looks while the run went: up to the first one without the link after it was seen (the
/// link ends first; the stop that follows is not the run).
pub fn while_running(looks: &[Look]) -> &[Look] {
    let first_link = looks.iter().position(|l| l.processes.contains_key("link"));
    let end = first_link
        .and_then(|f| {
            looks[f..]
                .iter()
                .position(|l| !l.processes.contains_key("link"))
                .map(|n| f + n)
        })
        .unwrap_or(looks.len());
    &looks[..end]
}

/// Per process: start, second tenth, last tenth and end of its RSS, and its fds.
pub fn trends(looks: &[Look]) -> BTreeMap<String, ProcessTrend> {
    let mut out: BTreeMap<String, ProcessTrend> = BTreeMap::new();
    let (Some(first), Some(last)) = (looks.first(), looks.last()) else {
        return out;
    };
    let (t0, span) = (first.at_s, last.at_s - first.at_s);
    for l in looks {
        let k = tenth(l.at_s, t0, span);
        for (slot, &(rss, fds, anon)) in &l.processes {
            let t = out.entry(slot.clone()).or_default();
            if t.looks == 0 {
                t.rss_kib_start = rss;
                t.anon_kib_start = anon;
                t.fds_start = fds;
            }
            t.looks += 1;
            t.rss_kib_end = rss;
            t.anon_kib_end = anon;
            t.fds_end = fds;
            t.fds_max = t.fds_max.max(fds);
            let highest = |v: Option<u64>, x: u64| Some(v.map_or(x, |h| h.max(x)));
            if k == 1 {
                t.rss_kib_second_tenth = highest(t.rss_kib_second_tenth, rss);
                t.anon_kib_second_tenth = highest(t.anon_kib_second_tenth, anon);
            }
            if k == 9 {
                t.rss_kib_last_tenth = highest(t.rss_kib_last_tenth, rss);
                t.anon_kib_last_tenth = highest(t.anon_kib_last_tenth, anon);
            }
        }
    }
    for t in out.values_mut() {
        let growth = |a: Option<u64>, b: Option<u64>| Some(b? as i64 - a? as i64);
        t.rss_growth_kib = growth(t.rss_kib_second_tenth, t.rss_kib_last_tenth);
        t.anon_growth_kib = growth(t.anon_kib_second_tenth, t.anon_kib_last_tenth);
    }
    out
}

/// The namespace's shared memory at the first and last look, and its most.
pub fn shm_trend(looks: &[Look]) -> ShmTrend {
    let (Some(first), Some(last)) = (looks.first(), looks.last()) else {
        return ShmTrend::default();
    };
    ShmTrend {
        files_start: first.shm_files,
        files_end: last.shm_files,
        files_max: looks.iter().map(|l| l.shm_files).max().unwrap_or(0),
        bytes_start: first.shm_bytes,
        bytes_end: last.shm_bytes,
        bytes_max: looks.iter().map(|l| l.shm_bytes).max().unwrap_or(0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(t: f64, rss: u64, fds: u64) -> Look {
        Look {
            at_s: t,
            processes: BTreeMap::from([("logger".to_string(), (rss, fds, rss / 2))]),
            shm_files: 40 + (t as u64 % 2),
            shm_bytes: 1000,
        }
    }

    #[test]
    fn shm_counts_the_namespaces_files_and_not_a_longer_namespaces() {
        let ns = format!("shmcount{}", std::process::id());
        let ours = format!("/dev/shm/{}service_x.data", runtime::resource_prefix(&ns));
        let other = format!(
            "/dev/shm/{}service_x.data",
            runtime::resource_prefix(&format!("{ns}_b"))
        );
        std::fs::write(&ours, [0u8; 100]).expect("write ours");
        std::fs::write(&other, [0u8; 7]).expect("write the other's");
        let counted = shm_of(&ns);
        let _ = std::fs::remove_file(&ours);
        let _ = std::fs::remove_file(&other);
        assert_eq!(counted, (1, 100));
    }

    #[test]
    fn trends_compare_the_second_and_the_last_tenth() {
        // 100 s: start-up growth in the first tenth, then 2 KiB more per tenth.
        let looks: Vec<Look> = (0..=100)
            .map(|t| {
                let rss = if t < 10 {
                    1000 + 100 * t
                } else {
                    2000 + 2 * (t / 10)
                };
                at(t as f64, rss, if t == 50 { 12 } else { 10 })
            })
            .collect();
        let t = &trends(&looks)["logger"];
        assert_eq!(t.rss_kib_start, 1000);
        assert_eq!(t.rss_kib_second_tenth, Some(2002));
        assert_eq!(t.rss_kib_last_tenth, Some(2020));
        assert_eq!(t.rss_growth_kib, Some(18));
        assert_eq!(t.anon_growth_kib, Some(9));
        assert_eq!((t.fds_start, t.fds_end, t.fds_max), (10, 10, 12));
        assert_eq!(t.looks, 101);
        let s = shm_trend(&looks);
        assert_eq!((s.files_start, s.files_end, s.files_max), (40, 40, 41));
        assert!(trends(&[]).is_empty());
        // A process gone before the last tenth (a killed logger) has no growth to report.
        let mut cut = looks.clone();
        for l in &mut cut[80..] {
            l.processes.clear();
        }
        cut[100].processes.insert("link".into(), (1, 1, 1));
        let t = &trends(&cut)["logger"];
        assert_eq!((t.rss_kib_last_tenth, t.rss_growth_kib), (None, None));
        // The stop after the link's end is not part of the run.
        let mut stop: Vec<Look> = looks.iter().take(50).cloned().collect();
        for l in &mut stop {
            l.processes.insert("link".into(), (1, 1, 1));
        }
        stop.extend(looks.iter().skip(50).take(3).cloned());
        assert_eq!(while_running(&stop).len(), 50);
        assert_eq!(while_running(&looks).len(), looks.len());
    }
}
