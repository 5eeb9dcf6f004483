//! The run directory: one run's files, and only one run's. A directory that already holds a run
//! is refused (or, with `--force`, emptied first), and it is locked while a run uses it, so two
//! launches on one `--out` cannot interleave their files.

use crate::error::RunError;
use std::fs::File;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};

/// The lock file inside a run directory, held for the whole run.
pub const RUN_LOCK: &str = ".run.lock";

/// Space set aside at the start of a run and given back just before the summary is written,
/// so that a disk the log filled still takes the run's summary and status (issue 14: a full
/// disk left an empty summary.json).
pub const RESERVE: &str = ".reserve";
/// The reserve's size: summary.json and status.json take about 10 KiB each.
pub const RESERVE_BYTES: usize = 64 * 1024;

/// Files and folders that only a run writes: any of them means the directory holds a run.
const RUN_FILES: [&str; 9] = [
    "summary.json",
    "status.json",
    "run.mcap",
    "log",
    "facts",
    "logs",
    "launch.toml",
    "scenario.toml",
    "truth.txt",
];

/// A claimed run directory; the lock is released when it is dropped.
pub struct RunDir {
    pub path: PathBuf,
    _lock: File,
}

impl RunDir {
    /// Gives the reserved space back (just before the final files are written).
    pub fn release_reserve(&self) {
        let _ = std::fs::remove_file(self.path.join(RESERVE));
    }
}

impl Drop for RunDir {
    /// However the run ends (a failed start too), the reserve does not stay behind.
    fn drop(&mut self) {
        self.release_reserve();
    }
}

/// Claims `path` for a new run: creates it, locks it, and refuses it if it already holds a run,
/// unless `force`, which removes everything in it first.
pub fn claim(path: &Path, force: bool) -> Result<RunDir, RunError> {
    std::fs::create_dir_all(path).map_err(|source| RunError::CreateDir {
        path: path.to_path_buf(),
        source,
    })?;
    let lock_path = path.join(RUN_LOCK);
    let lock = File::options()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&lock_path)
        .map_err(|source| RunError::CreateDir {
            path: lock_path.clone(),
            source,
        })?;
    // SAFETY: flock on a descriptor we own; the kernel drops it when we exit, however we exit.
    if unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
        return Err(RunError::RunDirInUse {
            path: path.to_path_buf(),
        });
    }
    let held: Vec<String> = std::fs::read_dir(path)
        .map_err(|source| RunError::CreateDir {
            path: path.to_path_buf(),
            source,
        })?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| RUN_FILES.contains(&n.as_str()) || n.starts_with("run.") && n.contains("mcap"))
        .collect();
    if !held.is_empty() {
        if !force {
            return Err(RunError::RunDirHoldsARun {
                path: path.to_path_buf(),
                found: held.join(", "),
            });
        }
        for e in std::fs::read_dir(path).into_iter().flatten().flatten() {
            if e.file_name() == RUN_LOCK {
                continue;
            }
            let p = e.path();
            let gone = if p.is_dir() {
                std::fs::remove_dir_all(&p)
            } else {
                std::fs::remove_file(&p)
            };
            gone.map_err(|source| RunError::Write { path: p, source })?;
        }
    }
    for d in [path.join("facts"), path.join("logs")] {
        std::fs::create_dir_all(&d).map_err(|source| RunError::CreateDir { path: d, source })?;
    }
    // Written, not only sized: a sparse file would reserve nothing.
    let reserve = path.join(RESERVE);
    std::fs::write(&reserve, vec![0u8; RESERVE_BYTES]).map_err(|source| RunError::Write {
        path: reserve,
        source,
    })?;
    Ok(RunDir {
        path: path.to_path_buf(),
        _lock: lock,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_directory_that_holds_a_run_is_refused_unless_forced_and_a_busy_one_always() {
        let base = std::env::temp_dir().join(format!("apfnav-rundir-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let first = claim(&base, false).expect("a new directory");
        let busy = claim(&base, true)
            .err()
            .expect("locked while a run uses it");
        assert!(busy.to_string().contains("in use"), "{busy}");
        std::fs::write(base.join("summary.json"), "{}").expect("summary");
        drop(first);
        let used = claim(&base, false).err().expect("holds a run");
        assert!(used.to_string().contains("summary.json"), "{used}");
        assert!(used.to_string().contains("--force"), "{used}");
        std::fs::write(base.join("notes.txt"), "mine").expect("a user's file");
        let forced = claim(&base, true).expect("forced");
        assert!(!base.join("summary.json").exists());
        assert!(
            !base.join("notes.txt").exists(),
            "--force replaces the directory whole"
        );
        drop(forced);
        let _ = std::fs::remove_dir_all(&base);
    }
}
