//! A run.mcap cut short (its writer was SIGKILLed or the disk filled: no summary, no footer, a
//! last chunk half written) rewritten into a valid file from what it holds, as `mcap recover`
//! does: every schema, channel, message, attachment and metadata record up to the cut, read
//! through the chunks, then written again with a proper summary and footer.
//!
//! The original is kept beside it as `run.mcap.cut`, and `run.mcap.repair.json` says what was
//! recovered, so any later reader (`status`, `plot`, `export`) can say the run was cut short.
//!
//! A repair refuses what it cannot do right: a run still going (its launcher holds the run
//! directory's lock, and the file is still growing), a file that is not MCAP, a run.mcap.cut
//! already there (the first repair's original is never overwritten), and anything that is not a
//! regular file (a FIFO would block the reader for ever, a device would never end).

use mcap::read::{ChunkFlattener, Options};
use mcap::records::Record;
use std::collections::BTreeMap;
use std::io::{BufWriter, Read, Seek, SeekFrom};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};

/// Beside run.mcap after a repair: what was recovered.
pub const REPAIR_REPORT: &str = "run.mcap.repair.json";
/// The original, cut-short file, kept after a repair.
pub const CUT_FILE: &str = "run.mcap.cut";
/// The lock a launcher holds on its run directory while the run goes (the launcher's
/// `run_dir::RUN_LOCK`).
pub const RUN_LOCK: &str = ".run.lock";

/// The state of a run's run.mcap as a reader finds it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum McapIntegrity {
    /// No run.mcap (the logger was off, or nothing was logged).
    Absent,
    /// Ends with a footer and the closing magic: complete.
    Complete,
    /// No footer: the writer stopped mid-file. `apf-nav repair RUN` makes it readable.
    CutShort,
    /// Repaired after being cut short; `messages` were recovered.
    Repaired { messages: u64 },
    /// Not an MCAP file at all (it does not start with MCAP's magic).
    NotMcap,
    /// Not a file that can be read to its end: a FIFO, a device, a directory (the reason).
    Unreadable(String),
}

impl McapIntegrity {
    /// A line for a reader to print, or None when the file is complete or absent.
    pub fn warning(&self, run_dir: &Path) -> Option<String> {
        match self {
            Self::Absent | Self::Complete => None,
            Self::CutShort => Some(format!(
                "warning: {}/run.mcap was cut short (no footer): the run's log is incomplete; \
                 `apf-nav repair {}` makes it readable",
                run_dir.display(),
                run_dir.display()
            )),
            Self::Repaired { messages } => Some(format!(
                "warning: {}/run.mcap was cut short and repaired ({messages} messages \
                 recovered): the run's log is incomplete",
                run_dir.display()
            )),
            Self::NotMcap => Some(format!(
                "warning: {}/run.mcap is not an MCAP file: the run's log is not there",
                run_dir.display()
            )),
            Self::Unreadable(why) => Some(format!(
                "warning: {}/run.mcap cannot be read: {why}",
                run_dir.display()
            )),
        }
    }
}

/// What a repair did.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RepairReport {
    pub schemas: u64,
    pub channels: u64,
    pub messages: u64,
    pub attachments: u64,
    pub metadata: u64,
    /// Why reading stopped: the record the file was cut in, as the reader said.
    pub stopped_at: String,
}

/// Why a run.mcap could not be repaired.
#[derive(Debug, thiserror::Error)]
pub enum RepairError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is complete (it has a footer): nothing to repair")]
    AlreadyComplete { path: PathBuf },
    #[error("{path} is not an MCAP file (it does not start with MCAP's magic): nothing to repair")]
    NotMcap { path: PathBuf },
    #[error("{} is in use by a running launch (its {RUN_LOCK} is held): the log is still being written; repair it once the run has ended", .run_dir.display())]
    Live { run_dir: PathBuf },
    #[error("{path} already holds the original of an earlier repair: it is never overwritten; move it away to repair again")]
    CutExists { path: PathBuf },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot rewrite {path}: {source}")]
    Mcap {
        path: PathBuf,
        source: mcap::McapError,
    },
}

fn has_footer(bytes: &[u8]) -> bool {
    bytes.ends_with(mcap::MAGIC) && mcap::read::footer(bytes).is_ok()
}

/// The bytes of a file's end that hold the footer and the closing magic (with room to spare).
const TAIL_BYTES: u64 = 64;

/// The file's first bytes and its last [`TAIL_BYTES`], one after the other: all that
/// [`has_footer`] and the magic check read, whatever the file's size. Never the whole file.
fn head_and_tail(path: &Path) -> std::io::Result<Vec<u8>> {
    let mut file = shared_types::run_files::open_regular(path)?;
    let len = file.metadata()?.len();
    let head = (mcap::MAGIC.len() as u64).min(len);
    let mut bytes = vec![0u8; head as usize];
    file.read_exact(&mut bytes)?;
    let tail_from = len.saturating_sub(TAIL_BYTES).max(head);
    file.seek(SeekFrom::Start(tail_from))?;
    file.take(TAIL_BYTES).read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// How a run's run.mcap stands, from its first and last bytes only (a 3 GiB log costs two small
/// reads); a FIFO or a device is reported, never read.
pub fn mcap_integrity(run_dir: &Path) -> McapIntegrity {
    let path = run_dir.join("run.mcap");
    let bytes = match head_and_tail(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return McapIntegrity::Absent,
        Err(e) => return McapIntegrity::Unreadable(e.to_string()),
    };
    if !bytes.starts_with(mcap::MAGIC) {
        return McapIntegrity::NotMcap;
    }
    if let Some(report) = std::fs::read_to_string(run_dir.join(REPAIR_REPORT))
        .ok()
        .and_then(|t| serde_json::from_str::<RepairReport>(&t).ok())
    {
        return McapIntegrity::Repaired {
            messages: report.messages,
        };
    }
    if has_footer(&bytes) {
        McapIntegrity::Complete
    } else {
        McapIntegrity::CutShort
    }
}

/// Takes the run directory's lock, shared, so no launch starts in it while the repair goes; fails
/// when a launch holds it. A directory without the lock (a logger run alone) has no launch.
fn hold_if_ended(run_dir: &Path) -> Result<Option<std::fs::File>, RepairError> {
    let lock_path = run_dir.join(RUN_LOCK);
    let lock = match shared_types::run_files::open_regular(&lock_path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => {
            return Err(RepairError::Read {
                path: lock_path,
                source,
            })
        }
    };
    // SAFETY: flock on a descriptor we own; released when `lock` is dropped.
    if unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_SH | libc::LOCK_NB) } != 0 {
        return Err(RepairError::Live {
            run_dir: run_dir.to_path_buf(),
        });
    }
    Ok(Some(lock))
}

/// Rewrites the run's cut-short run.mcap into a valid file; the original becomes
/// `run.mcap.cut`. A complete file is left alone, and a live run, a file that is not MCAP or an
/// earlier repair's original are refused (an error says which).
pub fn repair_run(run_dir: &Path) -> Result<RepairReport, RepairError> {
    let _held = hold_if_ended(run_dir)?;
    let path = run_dir.join("run.mcap");
    let read_err = |source| RepairError::Read {
        path: path.clone(),
        source,
    };
    let mut bytes = Vec::new();
    shared_types::run_files::open_regular(&path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(read_err)?;
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(RepairError::NotMcap { path });
    }
    if has_footer(&bytes) {
        return Err(RepairError::AlreadyComplete { path });
    }
    let cut = run_dir.join(CUT_FILE);
    if std::fs::symlink_metadata(&cut).is_ok() {
        return Err(RepairError::CutExists { path: cut });
    }
    let fixed = run_dir.join("run.mcap.repaired");
    let report = rewrite(&bytes, &fixed)?;
    // A second name for the original, made only if none exists: an earlier original is never
    // replaced, even by a repair racing this one.
    std::fs::hard_link(&path, &cut).map_err(|source| {
        let _ = std::fs::remove_file(&fixed);
        if source.kind() == std::io::ErrorKind::AlreadyExists {
            RepairError::CutExists { path: cut.clone() }
        } else {
            RepairError::Write {
                path: cut.clone(),
                source,
            }
        }
    })?;
    std::fs::rename(&fixed, &path).map_err(|source| RepairError::Write {
        path: path.clone(),
        source,
    })?;
    let report_path = run_dir.join(REPAIR_REPORT);
    let text = serde_json::to_string_pretty(&report).unwrap_or_default();
    shared_types::run_files::write_replacing(&report_path, text.as_bytes()).map_err(|source| {
        RepairError::Write {
            path: report_path,
            source,
        }
    })?;
    Ok(report)
}

fn rewrite(bytes: &[u8], out: &Path) -> Result<RepairReport, RepairError> {
    let mcap_err = |source| RepairError::Mcap {
        path: out.to_path_buf(),
        source,
    };
    let file = shared_types::run_files::create_new(out).map_err(|source| RepairError::Write {
        path: out.to_path_buf(),
        source,
    })?;
    let mut writer = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .create(BufWriter::new(file))
        .map_err(mcap_err)?;
    let mut report = RepairReport {
        schemas: 0,
        channels: 0,
        messages: 0,
        attachments: 0,
        metadata: 0,
        stopped_at: "the end of the file".into(),
    };
    let records = ChunkFlattener::new_with_options(bytes, Options::IgnoreEndMagic.into())
        .map_err(mcap_err)?;
    for record in records {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                // The cut: everything before it is kept.
                report.stopped_at = e.to_string();
                break;
            }
        };
        match record {
            Record::Schema { header, data } => {
                writer
                    .add_schema_with_id(header.id, &header.name, &header.encoding, &data)
                    .map_err(mcap_err)?;
                report.schemas += 1;
            }
            Record::Channel(c) => {
                writer
                    .add_channel_with_id(
                        c.id,
                        c.schema_id,
                        &c.topic,
                        &c.message_encoding,
                        &c.metadata,
                    )
                    .map_err(mcap_err)?;
                report.channels += 1;
            }
            Record::Message { header, data } => {
                writer
                    .write_to_known_channel(&header, &data)
                    .map_err(mcap_err)?;
                report.messages += 1;
            }
            Record::Attachment { header, data, .. } => {
                writer
                    .attach(&mcap::Attachment {
                        log_time: header.log_time,
                        create_time: header.create_time,
                        name: header.name,
                        media_type: header.media_type,
                        data,
                    })
                    .map_err(mcap_err)?;
                report.attachments += 1;
            }
            Record::Metadata(m) => {
                writer.write_metadata(&m).map_err(mcap_err)?;
                report.metadata += 1;
            }
            _ => {}
        }
    }
    writer
        .write_metadata(&mcap::records::Metadata {
            name: "apfnav.repair".into(),
            metadata: BTreeMap::from([
                ("messages_recovered".into(), report.messages.to_string()),
                ("stopped_at".into(), report.stopped_at.clone()),
            ]),
        })
        .map_err(mcap_err)?;
    writer.finish().map_err(mcap_err)?;
    Ok(report)
}
