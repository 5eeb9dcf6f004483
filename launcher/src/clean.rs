//! Namespaces left behind by launches that died without cleaning up (a SIGKILLed launcher):
//! found by their lock file, whose lock nobody holds any more, and removed with everything
//! iceoryx2 left under the namespace's prefix. `apf-nav clean` runs it on demand; every launch
//! runs it at start and says what it removed.

use crate::lock::{check_namespace, lock_dir};
use runtime::Bus;
use std::fs::File;
use std::os::fd::AsRawFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

/// What was removed for one dead namespace.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Removed {
    pub namespace: String,
    /// Files and directories removed (shared memory, iceoryx2's node and service files, the lock).
    pub paths: Vec<String>,
}

/// Whether a live process still names the namespace on its command line (a node started by
/// hand or a child that outlived its launcher): then the namespace is not dead.
fn in_use_by_a_process(namespace: &str) -> bool {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return false;
    };
    let me = std::process::id().to_string();
    entries.flatten().any(|e| {
        let name = e.file_name();
        let name = name.to_string_lossy();
        name.bytes().all(|b| b.is_ascii_digit())
            && name != me
            && std::fs::read(e.path().join("cmdline"))
                .map(|c| c.split(|b| *b == 0).any(|arg| arg == namespace.as_bytes()))
                .unwrap_or(false)
    })
}

/// Removes every namespace whose launch is dead; returns what it removed.
pub fn clean_dead_namespaces() -> Vec<Removed> {
    let Ok(entries) = std::fs::read_dir(lock_dir()) else {
        return Vec::new();
    };
    let mut removed = Vec::new();
    for e in entries.flatten() {
        let path = e.path();
        let Some(namespace) = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_suffix(".lock"))
            .map(str::to_string)
        else {
            continue;
        };
        if check_namespace(&namespace).is_err() {
            continue;
        }
        if let Some(r) = clean_if_dead(&namespace, &path) {
            removed.push(r);
        }
    }
    removed
}

fn clean_if_dead(namespace: &str, lock_path: &Path) -> Option<Removed> {
    let file = File::options()
        .read(true)
        .write(true)
        .custom_flags(shared_types::run_files::NOFOLLOW | libc::O_CLOEXEC)
        .open(lock_path)
        .ok()?;
    // SAFETY: flock on a descriptor we own; released when `file` is dropped.
    let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if rc != 0 || in_use_by_a_process(namespace) {
        return None;
    }
    // Listed before iceoryx2 cleans: what it removes counts as removed too (it removes most).
    let before = crate::run::leftover_resources(namespace);
    // Holding the lock: no launch can start on this namespace while we clean it.
    if let Ok(bus) = Bus::open(namespace, "cleaner") {
        bus.cleanup_dead_nodes();
    }
    let _ = Bus::remove_namespace_segment(namespace);
    remove_files_of(namespace);
    let mut paths: Vec<String> = before
        .into_iter()
        .filter(|p| std::fs::symlink_metadata(p).is_err())
        .collect();
    if std::fs::remove_file(lock_path).is_ok() {
        paths.push(lock_path.display().to_string());
    }
    Some(Removed {
        namespace: namespace.to_string(),
        paths,
    })
}

/// "1 file", "175 files".
pub fn files(n: usize) -> String {
    if n == 1 {
        "1 file".into()
    } else {
        format!("{n} files")
    }
}

/// `apf-nav clean`: prints what it removed, one line per namespace.
pub fn clean_command() -> i32 {
    let removed = clean_dead_namespaces();
    if removed.is_empty() {
        outln!("nothing to clean: no namespace of a dead launch found");
    }
    for r in removed {
        outln!(
            "removed namespace {} ({})",
            r.namespace,
            files(r.paths.len())
        );
    }
    0
}

/// Removes every file of `namespace` that iceoryx2's own cleanup left (a SIGKILLed process's
/// node files among them). Only for a namespace no process runs in, held under its lock: by
/// `clean` for a dead launch's, and by a launch for its own once all its processes are gone.
pub fn remove_files_of(namespace: &str) {
    for p in crate::run::leftover_resources(namespace) {
        let path = PathBuf::from(&p);
        // lstat: a link is removed itself, never what it points to.
        if std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_dir()) {
            let _ = std::fs::remove_dir_all(&path);
        } else {
            let _ = std::fs::remove_file(&path);
        }
    }
}
