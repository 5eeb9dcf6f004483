use serde::Serialize;
use std::fs::File;
use std::io::{BufWriter, Write};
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
            out: BufWriter::new(File::create(path)?),
            path: path.display().to_string(),
        })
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
}
