//! Memory, file descriptors and shared memory of a run, sampled while it goes, so a soak shows
//! whether anything grows (`resources` in summary.json).

use crate::supervisor::Managed;
use serde::Serialize;
use std::collections::BTreeMap;

#[derive(Debug, Default, Clone, Serialize)]
pub struct ResourceWatch {
    #[serde(rename = "processes")]
    pub per_process: BTreeMap<String, ProcessWatch>,
    pub shm_bytes_max: u64,
    pub shm_files_max: u64,
    pub shm_files_first: Option<u64>,
    pub shm_files_last: u64,
}

#[derive(Debug, Default, Clone, Serialize)]
pub struct ProcessWatch {
    pub rss_kib_first: u64,
    pub rss_kib_last: u64,
    pub rss_kib_max: u64,
    pub fds_first: u64,
    pub fds_last: u64,
    pub samples: u64,
}

fn rss_kib(pid: u32) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = text.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn fd_count(pid: u32) -> Option<u64> {
    Some(std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?.count() as u64)
}

impl ResourceWatch {
    pub fn sample(&mut self, procs: &[Managed], namespace: &str) {
        for p in procs {
            let Some(pid) = p.pid() else { continue };
            let (Some(rss), Some(fds)) = (rss_kib(pid), fd_count(pid)) else {
                continue;
            };
            let w = self.per_process.entry(p.spec.slot.to_string()).or_default();
            if w.samples == 0 {
                w.rss_kib_first = rss;
                w.fds_first = fds;
            }
            w.samples += 1;
            w.rss_kib_last = rss;
            w.rss_kib_max = w.rss_kib_max.max(rss);
            w.fds_last = fds;
        }
        let (mut bytes, mut files) = (0u64, 0u64);
        if let Ok(entries) = std::fs::read_dir("/dev/shm") {
            for e in entries.flatten() {
                if runtime::is_resource_of(&e.file_name().to_string_lossy(), namespace) {
                    files += 1;
                    bytes += e.metadata().map(|m| m.len()).unwrap_or(0);
                }
            }
        }
        self.shm_bytes_max = self.shm_bytes_max.max(bytes);
        self.shm_files_max = self.shm_files_max.max(files);
        self.shm_files_first.get_or_insert(files);
        self.shm_files_last = files;
    }
}
