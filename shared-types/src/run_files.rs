//! How every process creates a file in a run directory: always a new file, never opened through
//! whatever already has the name. A symbolic link planted there (`.reserve -> ~/thesis.tex`) is
//! replaced by the run's own file, not followed, so the victim stays as it was.
//!
//! `O_CREAT | O_EXCL` (`create_new`) fails on any existing name, a symlink included, and
//! `O_NOFOLLOW` refuses to open a symlink; unlinking a name removes the link, never its target.

use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

/// `O_NOFOLLOW`, for a caller that needs its own open flags (read and write of an existing log).
pub const NOFOLLOW: i32 = libc::O_NOFOLLOW;

/// Removes whatever non-directory has this name (a stale file, a planted link); none is fine.
fn unlink(path: &Path) -> io::Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    }
}

/// A new, empty file at `path`, replacing what had the name: its own inode, whatever was there.
pub fn create_new(path: &Path) -> io::Result<File> {
    unlink(path)?;
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .custom_flags(NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
}

/// Writes `bytes` as a new file at `path` (see [`create_new`]).
pub fn write_new(path: &Path, bytes: &[u8]) -> io::Result<()> {
    create_new(path)?.write_all(bytes)
}

/// `path` with `.tmp` after its whole name (`status.json` -> `status.json.tmp`).
pub fn tmp_path(path: &Path) -> PathBuf {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    PathBuf::from(tmp)
}

/// Replaces `path` whole: `bytes` go to a new `NAME.tmp`, which is then renamed over `path`, so a
/// reader sees the old file or the new one, never half of one. The rename replaces a link at
/// `path` itself, not its target. The temporary file is removed when writing fails.
pub fn write_replacing(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let tmp = tmp_path(path);
    let written = write_new(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// Opens `path` to append, creating it if absent; a symlink at `path` is refused (ELOOP), not
/// followed. For the logs a restarted process goes on writing.
pub fn open_append(path: &Path) -> io::Result<File> {
    OpenOptions::new()
        .append(true)
        .create(true)
        .custom_flags(NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
}

/// Opens `path` to read only if it is a regular file: a FIFO is opened without waiting for a
/// writer (`O_NONBLOCK`) and then refused, as are devices (`/dev/zero` never ends) and
/// directories, so a reader never blocks or reads for ever.
pub fn open_regular(path: &Path) -> io::Result<File> {
    let file = OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_CLOEXEC)
        .open(path)?;
    let kind = file.metadata()?.file_type();
    if kind.is_file() {
        Ok(file)
    } else {
        Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{} is not a regular file", path.display()),
        ))
    }
}

/// Reads a regular file whole if it holds at most `max_bytes` (see [`open_regular`]).
pub fn read_regular(path: &Path, max_bytes: u64) -> io::Result<Vec<u8>> {
    use std::io::Read;
    let file = open_regular(path)?;
    let len = file.metadata()?.len();
    if len > max_bytes {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "{} holds {len} bytes, more than the {max_bytes} it may",
                path.display()
            ),
        ));
    }
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(max_bytes).read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// A new directory `PARENT/.NAME.<pid>.<n>` only we can enter (0700), for a library that opens
/// its output by name (a picture backend): it writes there, and the caller renames the result
/// into place. `mkdir` never follows a link and fails on an existing name.
pub fn private_dir(parent: &Path, name: &str) -> io::Result<PathBuf> {
    use std::os::unix::fs::DirBuilderExt;
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let dir = parent.join(format!(
        ".{name}.{}.{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::DirBuilder::new().mode(0o700).create(&dir)?;
    Ok(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("apfnav-runfiles-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("scratch dir");
        d
    }

    #[test]
    fn a_planted_link_is_replaced_and_its_target_left_alone() {
        let d = scratch("link");
        let victim = d.join("victim.txt");
        std::fs::write(&victim, "precious").expect("victim");
        for name in [".reserve", "summary.json.tmp", "summary.json"] {
            let planted = d.join(name);
            std::os::unix::fs::symlink(&victim, &planted).expect("plant");
            write_new(&planted, b"the run's own").expect("written");
            assert!(!planted.is_symlink(), "{name} is the run's own file now");
            assert_eq!(std::fs::read(&planted).expect("read"), b"the run's own");
            assert_eq!(
                std::fs::read_to_string(&victim).expect("victim"),
                "precious"
            );
        }
        let target = d.join("status.json");
        std::os::unix::fs::symlink(&victim, &target).expect("plant");
        std::os::unix::fs::symlink(&victim, tmp_path(&target)).expect("plant tmp");
        write_replacing(&target, b"{}").expect("replaced");
        assert!(!target.is_symlink());
        assert_eq!(
            std::fs::read_to_string(&victim).expect("victim"),
            "precious"
        );
        let log = d.join("planner.log");
        std::os::unix::fs::symlink(&victim, &log).expect("plant log");
        let refused = open_append(&log).expect_err("a linked log is refused");
        assert_eq!(refused.raw_os_error(), Some(libc::ELOOP), "{refused}");
        assert_eq!(
            std::fs::read_to_string(&victim).expect("victim"),
            "precious"
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn only_regular_files_are_read_and_a_fifo_never_blocks() {
        let d = scratch("regular");
        let fifo = d.join("run.mcap");
        let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).expect("path");
        // SAFETY: mkfifo on a NUL-terminated path we own.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let e = open_regular(&fifo).expect_err("a FIFO is refused");
        assert!(e.to_string().contains("not a regular file"), "{e}");
        assert!(open_regular(Path::new("/dev/zero")).is_err());
        assert!(open_regular(&d).is_err(), "a directory");
        let f = d.join("status.json");
        std::fs::write(&f, "{}").expect("file");
        assert_eq!(read_regular(&f, 2).expect("small enough"), b"{}");
        assert!(read_regular(&f, 1).is_err(), "too big");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_private_directory_is_new_and_only_ours() {
        use std::os::unix::fs::PermissionsExt;
        let d = scratch("private");
        let a = private_dir(&d, "plot").expect("first");
        let b = private_dir(&d, "plot").expect("second");
        assert_ne!(a, b);
        let mode = std::fs::metadata(&a).expect("meta").permissions().mode();
        assert_eq!(mode & 0o077, 0, "{mode:o}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
