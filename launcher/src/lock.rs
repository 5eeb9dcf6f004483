//! One launch per namespace: the launcher holds an exclusive lock on a file named after the
//! namespace, so a second launch on it is refused instead of fighting over services or a port.

use crate::error::LockError;
use std::fs::File;
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::PathBuf;

pub struct NamespaceLock {
    _file: File,
    path: PathBuf,
}

/// The rule a namespace must follow: it becomes part of file names (the lock file, iceoryx2's
/// shared-memory files), so it may hold no path separator, no dot-dot, nothing a shell or a
/// file system treats specially.
pub const NAMESPACE_RULE: &str = "1 to 48 characters of A-Z, a-z, 0-9, '_' and '-'";

/// Checks a namespace against [`NAMESPACE_RULE`] before anything is named after it.
pub fn check_namespace(namespace: &str) -> Result<(), String> {
    let ok = (1..=48).contains(&namespace.len())
        && namespace
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if ok {
        Ok(())
    } else {
        Err(format!(
            "namespace {namespace:?} is not allowed: it must be {NAMESPACE_RULE}"
        ))
    }
}

/// Where the lock files of all launches on this machine live: `$APFNAV_LOCK_DIR` if set (tests
/// give each launch family its own), else `apfnav-locks` in the temporary directory.
pub fn lock_dir() -> PathBuf {
    std::env::var_os(LOCK_DIR_ENV)
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("apfnav-locks"))
}

/// Overrides [`lock_dir`].
pub const LOCK_DIR_ENV: &str = "APFNAV_LOCK_DIR";

/// Opens (or creates) a lock file, never through a link: the lock directory is in /tmp, where
/// another user could plant one, and the file is truncated once locked.
fn open_lock(path: &std::path::Path) -> std::io::Result<File> {
    File::options()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .custom_flags(shared_types::run_files::NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
}

impl NamespaceLock {
    /// Takes the lock of `namespace`, writing our pid and run directory into it; fails naming
    /// the holder when another launch has it.
    pub fn acquire(namespace: &str, run_dir: &std::path::Path) -> Result<Self, LockError> {
        // Before any file is touched: a namespace like "../../x" must not reach the file system.
        check_namespace(namespace).map_err(LockError::BadName)?;
        let dir = lock_dir();
        std::fs::create_dir_all(&dir).map_err(|source| LockError::CreateDir {
            dir: dir.clone(),
            source,
        })?;
        let path = dir.join(format!("{namespace}.lock"));
        let mut file = open_lock(&path).map_err(|source| LockError::Open {
            path: path.clone(),
            source,
        })?;
        // SAFETY: flock on a file descriptor we own; the kernel drops the lock when we exit,
        // however we exit.
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if rc != 0 {
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            return Err(LockError::InUse {
                namespace: namespace.to_string(),
                holder: holder.trim().to_string(),
                path,
            });
        }
        file.set_len(0)?;
        file.rewind()?;
        let _ = write!(file, "pid {} run {}", std::process::id(), run_dir.display());
        let _ = file.flush();
        Ok(Self { _file: file, path })
    }
}

/// The launch holding `namespace`'s lock, if one runs: its pid and run directory, as its lock
/// file says, and only while that pid lives (a lock file is removed when its launch ends, and
/// a SIGKILLed launch's stays behind with a dead pid). Read only: taking the lock to test it
/// could make a launch starting at that moment fail.
pub fn holder(namespace: &str) -> Option<(u32, PathBuf)> {
    check_namespace(namespace).ok()?;
    let path = lock_dir().join(format!("{namespace}.lock"));
    let text = shared_types::run_files::read_regular(&path, 64 * 1024).ok()?;
    let text = String::from_utf8(text).ok()?;
    let rest = text.strip_prefix("pid ")?;
    let (pid, run) = rest.split_once(" run ")?;
    let pid: u32 = pid.trim().parse().ok()?;
    crate::status::alive(u64::from(pid)).then(|| (pid, PathBuf::from(run.trim())))
}

impl Drop for NamespaceLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lock_file_planted_as_a_link_is_refused_and_its_target_untouched() {
        let dir = std::env::temp_dir().join(format!("apfnav-lock-link-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("dir");
        let victim = dir.join("victim");
        std::fs::write(&victim, "precious").expect("victim");
        let planted = dir.join("ns.lock");
        std::os::unix::fs::symlink(&victim, &planted).expect("plant");
        assert!(open_lock(&planted).is_err());
        assert_eq!(
            std::fs::read_to_string(&victim).expect("victim"),
            "precious"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn namespaces_that_could_leave_the_lock_directory_are_refused() {
        for bad in [
            "",
            "../../x",
            "a/b",
            "x.y",
            "..",
            "a b",
            &"n".repeat(49),
            "ü",
        ] {
            let e = check_namespace(bad).expect_err(bad);
            assert!(e.contains(NAMESPACE_RULE), "{e}");
        }
        for good in ["bench1", "run_2-b", &"n".repeat(48)] {
            assert!(check_namespace(good).is_ok(), "{good}");
        }
    }
}
