use serde::Serialize;
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// One JSON Lines file: `{"log_ns": .., "sample": {..}}` per line.
pub struct JsonLinesSink {
    out: BufWriter<File>,
    path: String,
}

#[derive(Serialize)]
struct Line<'a, T: Serialize> {
    log_ns: u64,
    sample: &'a T,
}

impl JsonLinesSink {
    pub fn create(path: &Path) -> std::io::Result<Self> {
        Ok(Self {
            out: BufWriter::new(shared_types::run_files::create_new(path)?),
            path: path.display().to_string(),
        })
    }

    /// Opens `path` for appending, creating it if needed: a restarted logger goes on after what
    /// the previous instance wrote. A cut last line (an instance killed while writing it) is
    /// removed first, so every line of the file stays one complete sample.
    pub fn open_append(path: &Path) -> std::io::Result<(Self, Resumed)> {
        // Never through a link planted in the run directory: O_NOFOLLOW refuses it.
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .custom_flags(shared_types::run_files::NOFOLLOW)
            .open(path)?;
        let len = file.metadata()?.len();
        let (keep, last_line) = complete_part(&mut file, len)?;
        if keep < len {
            file.set_len(keep)?;
        }
        drop(file);
        let file = shared_types::run_files::open_append(path)?;
        let resumed = Resumed {
            kept_bytes: keep,
            dropped_bytes: len - keep,
            last_line,
        };
        Ok((
            Self {
                out: BufWriter::new(file),
                path: path.display().to_string(),
            },
            resumed,
        ))
    }

    pub fn write<T: Serialize>(&mut self, log_ns: u64, sample: &T) -> std::io::Result<()> {
        serde_json::to_writer(&mut self.out, &Line { log_ns, sample })?;
        self.out.write_all(b"\n")
    }

    /// Writes a line around a sample already encoded as JSON (the same line as [`Self::write`]).
    pub fn write_json(&mut self, log_ns: u64, sample_json: &[u8]) -> std::io::Result<()> {
        write!(self.out, "{{\"log_ns\":{log_ns},\"sample\":")?;
        self.out.write_all(sample_json)?;
        self.out.write_all(b"}\n")
    }

    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }

    pub fn path(&self) -> &str {
        &self.path
    }
}

/// What [`JsonLinesSink::open_append`] found in the file.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Resumed {
    /// Bytes of complete lines kept from earlier instances.
    pub kept_bytes: u64,
    /// Bytes of a cut last line that were removed.
    pub dropped_bytes: u64,
    /// The last complete line (without its newline), if any.
    pub last_line: Option<String>,
}

/// The length of the file's complete lines and the last of them, read from the end (in growing
/// windows: only the tail of a long file is read).
fn complete_part(file: &mut File, len: u64) -> std::io::Result<(u64, Option<String>)> {
    let mut window = 64 * 1024u64;
    loop {
        let start = len.saturating_sub(window);
        let mut buf = Vec::with_capacity((len - start) as usize);
        file.seek(SeekFrom::Start(start))?;
        Read::by_ref(file).take(len - start).read_to_end(&mut buf)?;
        let last_nl = buf.iter().rposition(|&b| b == b'\n');
        let prev_nl = last_nl.and_then(|i| buf[..i].iter().rposition(|&b| b == b'\n'));
        match (last_nl, prev_nl) {
            (Some(l), Some(p)) => {
                let line = String::from_utf8_lossy(&buf[p + 1..l]).into_owned();
                return Ok((start + l as u64 + 1, Some(line)));
            }
            (Some(l), None) if start == 0 => {
                let line = String::from_utf8_lossy(&buf[..l]).into_owned();
                return Ok((l as u64 + 1, Some(line)));
            }
            (None, _) if start == 0 => return Ok((0, None)),
            _ => window *= 2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_json_writes_the_same_line_as_write() {
        let dir = tempfile::tempdir().expect("temp dir");
        let (a, b) = (dir.path().join("a.jsonl"), dir.path().join("b.jsonl"));
        let sample = shared_types::SetpointSample {
            vortex_active: 1,
            ..Default::default()
        };
        let mut sa = JsonLinesSink::create(&a).expect("create");
        let mut sb = JsonLinesSink::create(&b).expect("create");
        sa.write(42, &sample).expect("write");
        let json = serde_json::to_vec(&sample).expect("encode");
        sb.write_json(42, &json).expect("write");
        sa.flush().expect("flush");
        sb.flush().expect("flush");
        let (ta, tb) = (
            std::fs::read(&a).expect("read"),
            std::fs::read(&b).expect("read"),
        );
        assert_eq!(String::from_utf8_lossy(&ta), String::from_utf8_lossy(&tb));
        assert!(ta.starts_with(b"{\"log_ns\":42,\"sample\":{"));
    }

    #[test]
    fn append_keeps_what_was_there_and_drops_a_cut_last_line() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("t.jsonl");
        // A new file.
        let (mut sink, r) = JsonLinesSink::open_append(&path).expect("open");
        assert_eq!(r, Resumed::default());
        sink.write(1, &1u32).expect("write");
        sink.flush().expect("flush");
        drop(sink);
        // A killed instance left a cut line after two complete ones.
        std::fs::write(
            &path,
            format!("{}\n{}\n{{\"log_ns\":3,\"sam", "a".repeat(100_000), "b"),
        )
        .expect("write");
        let (mut sink, r) = JsonLinesSink::open_append(&path).expect("open");
        assert_eq!(r.kept_bytes, 100_003);
        assert_eq!(r.dropped_bytes, 16);
        assert_eq!(r.last_line.as_deref(), Some("b"));
        sink.write(4, &4u32).expect("write");
        sink.flush().expect("flush");
        let text = std::fs::read_to_string(&path).expect("read");
        assert!(text.starts_with(&"a".repeat(100_000)));
        assert!(
            text.ends_with("\nb\n{\"log_ns\":4,\"sample\":4}\n"),
            "{}",
            &text[100_000..]
        );

        // A long last line (longer than the first window) and a single line.
        let long = "c".repeat(200_000);
        std::fs::write(&path, format!("x\n{long}\n")).expect("write");
        let (_, r) = JsonLinesSink::open_append(&path).expect("open");
        assert_eq!(r.last_line.as_deref(), Some(long.as_str()));
        std::fs::write(&path, "only\n").expect("write");
        let (_, r) = JsonLinesSink::open_append(&path).expect("open");
        assert_eq!((r.kept_bytes, r.last_line.as_deref()), (5, Some("only")));
        // Nothing but a cut line: nothing kept.
        std::fs::write(&path, "{\"log").expect("write");
        let (_, r) = JsonLinesSink::open_append(&path).expect("open");
        assert_eq!((r.kept_bytes, r.dropped_bytes, r.last_line), (0, 5, None));
        assert_eq!(std::fs::read(&path).expect("read").len(), 0);
    }
}
