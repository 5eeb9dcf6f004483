//! The run's MCAP file: one `json` channel per service with a `jsonschema` schema, a `/world`
//! channel with the scenario, attachments and a `run` metadata record.
//!
//! Chunks are closed at least every `chunk_interval` (and at `MAX_CHUNK_MESSAGES` messages or
//! `CHUNK_BYTES` bytes), and the file is flushed then, so a logger killed by SIGKILL leaves a
//! file whose complete chunks can still be read (without the summary section:
//! `mcap recover`, or a linear reader that stops at the first incomplete record).
//! [`McapSink::finish`] writes the summary section.
//!
//! Times: every record's `log_time` and `publish_time` are Unix-epoch nanoseconds, as Foxglove
//! and `ros2 bag` expect, so a run shows at the wall-clock time it ran. The samples inside keep
//! their CLOCK_MONOTONIC stamps; the `clock` metadata record gives the offset between the two
//! (`unix_minus_monotonic_ns`), so a reader can map either onto the other.

use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, WriteOptions, Writer};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Uncompressed chunk size at which a chunk is closed regardless of time.
pub const CHUNK_BYTES: u64 = 256 * 1024;
/// Messages after which a chunk is closed regardless of time.
pub const MAX_CHUNK_MESSAGES: u64 = 2000;

/// The name of the metadata record that holds the clock offset.
pub const CLOCK_METADATA: &str = "clock";
/// Its key: Unix-epoch time minus CLOCK_MONOTONIC time, ns, taken when the file was started.
pub const UNIX_MINUS_MONOTONIC_NS: &str = "unix_minus_monotonic_ns";

/// Unix-epoch nanoseconds minus `monotonic_now_ns`, read now.
fn unix_minus_monotonic_ns(monotonic_now_ns: u64) -> i128 {
    let unix_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i128)
        .unwrap_or(0);
    unix_ns - monotonic_now_ns as i128
}

pub struct McapSink {
    writer: Writer<BufWriter<File>>,
    path: PathBuf,
    /// Added to a monotonic time to give the Unix-epoch time written in the records.
    unix_offset_ns: i128,
    chunk_interval_ns: u64,
    last_flush_ns: u64,
    unflushed: u64,
}

/// An MCAP error, naming the file.
fn err(path: &Path, what: &str, e: mcap::McapError) -> String {
    format!("{what} {}: {e}", path.display())
}

impl McapSink {
    pub fn create(path: &Path, chunk_interval_ns: u64, now_ns: u64) -> Result<Self, String> {
        let file = shared_types::run_files::create_new(path)
            .map_err(|e| format!("cannot create {}: {e}", path.display()))?;
        Self::start(file, path, chunk_interval_ns, now_ns)
    }

    /// Creates `path` only if there is no such file yet (`Ok(None)` if there is): a restarted
    /// logger never overwrites what an earlier instance wrote.
    pub fn create_new(
        path: &Path,
        chunk_interval_ns: u64,
        now_ns: u64,
    ) -> Result<Option<Self>, String> {
        // create_new also refuses a link planted under the name (O_EXCL): it is never followed.
        let file = match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
        {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => return Ok(None),
            Err(e) => return Err(format!("cannot create {}: {e}", path.display())),
        };
        Self::start(file, path, chunk_interval_ns, now_ns).map(Some)
    }

    fn start(file: File, path: &Path, chunk_interval_ns: u64, now_ns: u64) -> Result<Self, String> {
        let options = WriteOptions::new()
            .profile("")
            .compression(Some(mcap::Compression::Zstd))
            // Small chunks compress fast enough on one thread; no worker threads in the logger.
            .compression_threads(0)
            .chunk_size(Some(CHUNK_BYTES));
        let mut writer = Writer::with_options(BufWriter::new(file), options)
            .map_err(|e| err(path, "cannot start", e))?;
        let unix_offset_ns = unix_minus_monotonic_ns(now_ns);
        writer
            .write_metadata(&Metadata {
                name: CLOCK_METADATA.into(),
                metadata: BTreeMap::from([
                    (UNIX_MINUS_MONOTONIC_NS.into(), unix_offset_ns.to_string()),
                    ("log_time".into(), "unix_epoch_ns".into()),
                    ("sample_stamps".into(), "clock_monotonic_ns".into()),
                ]),
            })
            .map_err(|e| err(path, "writing the clock metadata to", e))?;
        Ok(Self {
            writer,
            path: path.to_path_buf(),
            unix_offset_ns,
            chunk_interval_ns,
            last_flush_ns: now_ns,
            unflushed: 0,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The Unix-epoch time of a CLOCK_MONOTONIC time (as written in the records).
    pub fn unix_ns(&self, monotonic_ns: u64) -> u64 {
        (monotonic_ns as i128 + self.unix_offset_ns).clamp(0, u64::MAX as i128) as u64
    }

    /// Adds a `json` channel with its `jsonschema` schema; returns the channel id.
    pub fn add_json_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &serde_json::Value,
    ) -> Result<u16, String> {
        let bytes = serde_json::to_vec(schema).map_err(|e| format!("schema {schema_name}: {e}"))?;
        let schema_id = self
            .writer
            .add_schema(schema_name, "jsonschema", &bytes)
            .map_err(|e| err(&self.path, "adding a schema to", e))?;
        self.writer
            .add_channel(schema_id, topic, "json", &BTreeMap::new())
            .map_err(|e| err(&self.path, "adding a channel to", e))
    }

    /// Writes a message whose times are given in CLOCK_MONOTONIC ns (written as Unix time).
    pub fn write(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<(), String> {
        let (log_time, publish_time) = (self.unix_ns(log_time), self.unix_ns(publish_time));
        self.writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id,
                    sequence,
                    log_time,
                    publish_time,
                },
                data,
            )
            .map_err(|e| err(&self.path, "writing a message to", e))?;
        self.unflushed += 1;
        Ok(())
    }

    pub fn attach(
        &mut self,
        name: &str,
        media_type: &str,
        data: &[u8],
        now_ns: u64,
    ) -> Result<(), String> {
        let now_ns = self.unix_ns(now_ns);
        self.writer
            .attach(&Attachment {
                log_time: now_ns,
                create_time: now_ns,
                name: name.to_string(),
                media_type: media_type.to_string(),
                data: data.into(),
            })
            .map_err(|e| err(&self.path, "attaching to", e))
    }

    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), String> {
        self.writer
            .write_metadata(&Metadata {
                name: name.to_string(),
                metadata: entries,
            })
            .map_err(|e| err(&self.path, "writing metadata to", e))
    }

    /// Closes the current chunk and flushes the file if the interval passed or the chunk holds
    /// many messages. Returns whether it flushed.
    pub fn maybe_flush(&mut self, now_ns: u64) -> Result<bool, String> {
        if self.unflushed == 0 {
            self.last_flush_ns = now_ns;
            return Ok(false);
        }
        if now_ns.saturating_sub(self.last_flush_ns) < self.chunk_interval_ns
            && self.unflushed < MAX_CHUNK_MESSAGES
        {
            return Ok(false);
        }
        self.flush(now_ns)?;
        Ok(true)
    }

    /// Closes the current chunk and flushes the file.
    pub fn flush(&mut self, now_ns: u64) -> Result<(), String> {
        self.writer
            .flush()
            .map_err(|e| err(&self.path, "flushing", e))?;
        self.unflushed = 0;
        self.last_flush_ns = now_ns;
        Ok(())
    }

    /// Writes the last chunk and the summary section.
    /// (Dropping the sink without `finish` also writes the summary, ignoring errors; a killed
    /// logger leaves the chunks flushed so far.)
    pub fn finish(mut self) -> Result<(), String> {
        self.writer
            .finish()
            .map_err(|e| err(&self.path, "finishing", e))?;
        let mut file = self.writer.into_inner();
        file.flush()
            .map_err(|e| format!("flushing {}: {e}", self.path.display()))
    }
}
