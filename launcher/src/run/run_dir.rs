//! The run directory: one run's files, and only one run's, in a directory that is the launcher's
//! own. A directory that already holds a run is refused (or, with `--force`, emptied of that
//! run's files first); one that holds anything else, belongs to another user or can be written
//! by everyone is always refused; and it is locked while a run uses it, so two launches on one
//! `--out` cannot interleave their files.

use crate::error::RunError;
use std::fs::File;
use std::os::fd::AsRawFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

/// The lock file inside a run directory, held for the whole run.
pub const RUN_LOCK: &str = ".run.lock";

/// Space set aside at the start of a run and given back just before the summary is written,
/// so that a disk the log filled still takes the run's summary and status (a full disk once
/// left an empty summary.json).
pub const RESERVE: &str = ".reserve";
/// The reserve's size: summary.json and status.json take about 10 KiB each.
pub const RESERVE_BYTES: usize = 64 * 1024;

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

/// What a run writes at the top of its directory (the launcher, its processes and the tools run
/// on it afterwards). `--force` removes these and nothing else.
const RUN_NAMES: [&str; 21] = [
    RUN_LOCK,
    RESERVE,
    "summary.json",
    "status.json",
    "run.mcap",
    "run.mcap.cut",
    "run.mcap.repaired",
    "run.mcap.repair.json",
    "log",
    "facts",
    "logs",
    "csv",
    "launch.toml",
    "scenario.toml",
    "truth.txt",
    "mcu.pty",
    "foxglove.addr",
    "trajectory.svg",
    "trajectory.png",
    "wheel_speeds.svg",
    "latency.svg",
];

/// The marker of a directory the launcher made: its lock file beside a summary or a status. A
/// project that merely has a launch.toml or a logs/ folder is not a run.
const MARKER_WITH: [&str; 2] = ["summary.json", "status.json"];

/// Whether `name` is one a run writes: one of [`RUN_NAMES`], a later logger's `run.N.mcap`, a
/// half-written `NAME.tmp` / `STEM.part.EXT` of one of them, or a picture's drawing directory.
fn is_run_name(name: &str) -> bool {
    if RUN_NAMES.contains(&name) {
        return true;
    }
    let numbered_mcap = name
        .strip_prefix("run.")
        .and_then(|n| n.strip_suffix(".mcap"))
        .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()));
    let tmp = name.strip_suffix(".tmp").is_some_and(is_run_name);
    let part = name
        .split_once(".part.")
        .is_some_and(|(stem, ext)| is_run_name(&format!("{stem}.{ext}")));
    // The private directory a picture is drawn in, left if the drawing process was killed.
    let drawing = name.starts_with(".plot.");
    numbered_mcap || tmp || part || drawing
}

/// Why an existing `--out` is not ours to write into: a link in its place, another user's, or
/// one that others may write (they could plant files in it while the run goes). A group-writable
/// directory is accepted: with per-user groups (umask 002) that is every directory a user makes.
fn ownership_problem(path: &Path) -> Result<Option<String>, RunError> {
    use std::os::unix::fs::MetadataExt;
    let meta = std::fs::symlink_metadata(path).map_err(|source| RunError::CreateDir {
        path: path.to_path_buf(),
        source,
    })?;
    // SAFETY: geteuid has no preconditions and cannot fail.
    let me = unsafe { libc::geteuid() };
    Ok(if meta.file_type().is_symlink() {
        Some("is a symbolic link (give the directory it points to)".into())
    } else if !meta.is_dir() {
        Some("is not a directory".into())
    } else if meta.uid() != me {
        Some(format!(
            "belongs to user {} and not to you ({me})",
            meta.uid()
        ))
    } else if meta.mode() & 0o002 != 0 {
        Some(format!(
            "can be written by every user (mode {:o})",
            meta.mode() & 0o7777
        ))
    } else {
        None
    })
}

/// Directories `--force` never empties, whatever they hold: the root, the home directory, the
/// current directory and every directory above it.
fn protected(path: &Path) -> Option<&'static str> {
    let real = path.canonicalize().ok()?;
    if real == Path::new("/") {
        return Some("the root directory");
    }
    if std::env::var_os("HOME").and_then(|h| Path::new(&h).canonicalize().ok())
        == Some(real.clone())
    {
        return Some("your home directory");
    }
    let cwd = std::env::current_dir().ok()?.canonicalize().ok()?;
    cwd.starts_with(&real)
        .then_some("the current directory or one above it")
}

/// What is in the directory: the names a run writes and the others (links other than the pty's
/// are never a run's).
struct Contents {
    run: Vec<String>,
    foreign: Vec<String>,
}

fn contents(path: &Path) -> Result<Contents, RunError> {
    let entries = std::fs::read_dir(path).map_err(|source| RunError::CreateDir {
        path: path.to_path_buf(),
        source,
    })?;
    let mut c = Contents {
        run: Vec::new(),
        foreign: Vec::new(),
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let link = e.file_type().is_ok_and(|t| t.is_symlink());
        if is_run_name(&name) && (!link || name == "mcu.pty") {
            c.run.push(name);
        } else {
            c.foreign.push(if link {
                format!("{name} (a symbolic link)")
            } else {
                name
            });
        }
    }
    c.run.sort();
    c.foreign.sort();
    Ok(c)
}

fn not_a_run(path: &Path, held: &[String]) -> RunError {
    RunError::RunDirNotARun {
        path: path.to_path_buf(),
        found: format!(
            "{}, but no {RUN_LOCK} beside a summary.json or status.json",
            listed(held)
        ),
    }
}

/// At most the first few names, then how many more.
fn listed(names: &[String]) -> String {
    const SHOWN: usize = 8;
    let mut s = names
        .iter()
        .take(SHOWN)
        .cloned()
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > SHOWN {
        s += &format!(" and {} more", names.len() - SHOWN);
    }
    s
}

/// Claims `path` for a new run: creates it, checks it is ours, locks it, and refuses it if it
/// holds anything. With `force`, a directory that holds a recognised run (its marker, and only
/// what a run writes) is emptied of the run's files first; anything else is always refused, and
/// the refusal names what is there.
pub fn claim(path: &Path, force: bool) -> Result<RunDir, RunError> {
    std::fs::create_dir_all(path).map_err(|source| RunError::CreateDir {
        path: path.to_path_buf(),
        source,
    })?;
    if let Some(why) = ownership_problem(path)? {
        return Err(RunError::RunDirNotOurs {
            path: path.to_path_buf(),
            why,
        });
    }
    let found = contents(path)?;
    if !found.foreign.is_empty() {
        return Err(RunError::RunDirNotARun {
            path: path.to_path_buf(),
            found: listed(&found.foreign),
        });
    }
    let locked = found.run.iter().any(|n| n == RUN_LOCK);
    let marked = locked && found.run.iter().any(|n| MARKER_WITH.contains(&n.as_str()));
    let held: Vec<String> = found.run.into_iter().filter(|n| n != RUN_LOCK).collect();
    // Without a lock file of its own, a directory holding a run's names is no run: nothing is
    // created in it (not even the lock).
    if !held.is_empty() && !locked {
        return Err(not_a_run(path, &held));
    }
    let lock_path = path.join(RUN_LOCK);
    let lock = File::options()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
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
    if !held.is_empty() && !marked {
        return Err(not_a_run(path, &held));
    }
    if !held.is_empty() {
        if !force {
            return Err(RunError::RunDirHoldsARun {
                path: path.to_path_buf(),
                found: listed(&held),
            });
        }
        if let Some(what) = protected(path) {
            return Err(RunError::RunDirProtected {
                path: path.to_path_buf(),
                what,
            });
        }
        for name in held {
            let p = path.join(&name);
            let is_dir = std::fs::symlink_metadata(&p).is_ok_and(|m| m.is_dir());
            let gone = if is_dir {
                std::fs::remove_dir_all(&p)
            } else {
                std::fs::remove_file(&p)
            };
            match gone {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(RunError::Write { path: p, source: e })
                }
                _ => {}
            }
        }
    }
    for d in [path.join("facts"), path.join("logs")] {
        std::fs::create_dir_all(&d).map_err(|source| RunError::CreateDir { path: d, source })?;
    }
    // Written, not only sized: a sparse file would reserve nothing.
    let reserve = path.join(RESERVE);
    shared_types::run_files::write_new(&reserve, &[0u8; RESERVE_BYTES]).map_err(|source| {
        RunError::Write {
            path: reserve,
            source,
        }
    })?;
    Ok(RunDir {
        path: path.to_path_buf(),
        _lock: lock,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn scratch(tag: &str) -> PathBuf {
        let base = std::env::temp_dir().join(format!("apfnav-rundir-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        base
    }

    #[test]
    fn a_directory_that_holds_a_run_is_refused_unless_forced_and_a_busy_one_always() {
        let base = scratch("run");
        let first = claim(&base, false).expect("a new directory");
        let busy = claim(&base, true)
            .err()
            .expect("locked while a run uses it");
        assert!(busy.to_string().contains("in use"), "{busy}");
        std::fs::write(base.join("summary.json"), "{}").expect("summary");
        std::fs::write(base.join("logs/planner.log"), "a line").expect("log");
        drop(first);
        let used = claim(&base, false).err().expect("holds a run");
        assert!(used.to_string().contains("summary.json"), "{used}");
        assert!(used.to_string().contains("--force"), "{used}");
        let forced = claim(&base, true).expect("forced");
        assert!(!base.join("summary.json").exists());
        assert!(!base.join("logs/planner.log").exists());
        drop(forced);
        let _ = std::fs::remove_dir_all(&base);
    }

    #[test]
    fn force_never_empties_a_directory_holding_anything_but_a_run() {
        let base = scratch("foreign");
        drop(claim(&base, false).expect("a run"));
        std::fs::write(base.join("summary.json"), "{}").expect("summary");
        std::fs::create_dir_all(base.join("papers")).expect("papers");
        std::fs::write(base.join("papers/draft.tex"), "mine").expect("a user's file");
        for force in [false, true] {
            let e = claim(&base, force).err().expect("refused").to_string();
            assert!(e.contains("papers") && !e.contains("--force"), "{e}");
        }
        assert!(base.join("papers/draft.tex").exists());
        assert!(base.join("summary.json").exists(), "nothing removed at all");
        let _ = std::fs::remove_dir_all(&base);
    }

    #[test]
    fn names_a_run_uses_are_no_marker_of_a_run() {
        // A project root: launch.toml and logs/, but no lock beside a summary or a status.
        let base = scratch("project");
        std::fs::create_dir_all(base.join("logs")).expect("logs");
        std::fs::write(base.join("logs/notes"), "mine").expect("notes");
        std::fs::write(base.join("launch.toml"), "cycle = \"480ms\"").expect("launch");
        for force in [false, true] {
            let e = claim(&base, force).err().expect("refused").to_string();
            assert!(
                e.contains("launch.toml") && e.contains("no .run.lock"),
                "{e}"
            );
            assert!(!e.contains("--force"), "{e}");
        }
        assert!(base.join("logs/notes").exists());
        assert!(
            !base.join(RUN_LOCK).exists(),
            "nothing is added to a refused directory"
        );
        let _ = std::fs::remove_dir_all(&base);
    }

    #[test]
    fn force_refuses_the_root_and_the_current_directory() {
        assert_eq!(protected(Path::new("/")), Some("the root directory"));
        let cwd = std::env::current_dir().expect("cwd");
        assert!(protected(&cwd).is_some());
        assert!(protected(cwd.parent().expect("a parent")).is_some());
        assert_eq!(
            protected(&std::env::temp_dir().join("apfnav-nowhere-else")),
            None
        );
    }

    #[test]
    fn a_directory_others_can_write_or_a_link_in_its_place_is_refused() {
        let base = scratch("open");
        std::fs::create_dir_all(&base).expect("dir");
        std::fs::set_permissions(&base, std::fs::Permissions::from_mode(0o1777)).expect("chmod");
        let e = claim(&base, false).err().expect("refused").to_string();
        assert!(e.contains("every user"), "{e}");
        std::fs::set_permissions(&base, std::fs::Permissions::from_mode(0o755)).expect("chmod");
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } == 0 {
            // Root can hand the directory to another user: then it is not ours to write into.
            std::os::unix::fs::chown(&base, Some(65534), None).expect("chown");
            let e = claim(&base, false).err().expect("refused").to_string();
            assert!(e.contains("belongs to user 65534"), "{e}");
            std::os::unix::fs::chown(&base, Some(0), None).expect("chown back");
        }
        let link = scratch("open-link");
        std::os::unix::fs::symlink(&base, &link).expect("link");
        let e = claim(&link, false).err().expect("refused").to_string();
        assert!(e.contains("symbolic link"), "{e}");
        let _ = std::fs::remove_file(&link);
        let _ = std::fs::remove_dir_all(&base);
    }

    #[test]
    fn a_planted_link_makes_the_directory_refused_and_its_target_untouched() {
        let base = scratch("planted");
        std::fs::create_dir_all(&base).expect("dir");
        let victim = scratch("planted-victim");
        std::fs::write(&victim, "precious").expect("victim");
        std::os::unix::fs::symlink(&victim, base.join(RESERVE)).expect("plant");
        for force in [false, true] {
            let e = claim(&base, force).err().expect("refused").to_string();
            assert!(e.contains(".reserve (a symbolic link)"), "{e}");
        }
        assert_eq!(
            std::fs::read_to_string(&victim).expect("victim"),
            "precious"
        );
        let _ = std::fs::remove_file(&victim);
        let _ = std::fs::remove_dir_all(&base);
    }

    #[test]
    fn the_names_a_run_writes() {
        for n in [
            "run.2.mcap",
            "summary.json.tmp",
            "trajectory.part.png",
            "mcu.pty.tmp",
        ] {
            assert!(is_run_name(n), "{n}");
        }
        for n in ["src", ".git", "run.x.mcap", "notes.part.txt", "thesis.tex"] {
            assert!(!is_run_name(n), "{n}");
        }
    }
}
