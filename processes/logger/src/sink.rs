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

    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }

    pub fn path(&self) -> &str {
        &self.path
    }
}
