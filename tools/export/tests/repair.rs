//! A run.mcap cut short (no footer) is rewritten into a file the standard readers open, with
//! what it held up to the cut; a complete file is left alone.

use export::repair::{mcap_integrity, repair_run, McapIntegrity, CUT_FILE};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;

const MESSAGES: u32 = 3000;

/// A chunked, zstd-compressed run.mcap with two channels and an attachment, like the logger's.
fn write_run_mcap(dir: &Path) -> Vec<u8> {
    let path = dir.join("run.mcap");
    let file = std::fs::File::create(&path).expect("create");
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(4096))
        .create(std::io::BufWriter::new(file))
        .expect("writer");
    let schema = w
        .add_schema("apfnav.Telemetry", "jsonschema", br#"{"type":"object"}"#)
        .expect("schema");
    let a = w
        .add_channel(schema, "apfnav/telemetry", "json", &BTreeMap::new())
        .expect("channel");
    let b = w
        .add_channel(schema, "apfnav/pose", "json", &BTreeMap::new())
        .expect("channel");
    w.attach(&mcap::Attachment {
        log_time: 1,
        create_time: 1,
        name: "launch.toml".into(),
        media_type: "text/plain".into(),
        data: Cow::Borrowed(b"cycle = \"480ms\""),
    })
    .expect("attach");
    for i in 0..MESSAGES {
        let data = format!(
            "{{\"cycle\":{i},\"pad\":\"{}\"}}",
            i.wrapping_mul(2654435761)
        );
        for channel_id in [a, b] {
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence: i,
                    log_time: 1_000 + i as u64,
                    publish_time: 1_000 + i as u64,
                },
                data.as_bytes(),
            )
            .expect("message");
        }
    }
    w.finish().expect("finish");
    drop(w);
    std::fs::read(&path).expect("read back")
}

fn messages_in(path: &Path) -> u64 {
    let bytes = std::fs::read(path).expect("read");
    let messages: Vec<_> = mcap::MessageStream::new(&bytes)
        .expect("a standard reader opens it")
        .collect::<Result<_, _>>()
        .expect("every message reads");
    messages.len() as u64
}

#[test]
fn a_cut_short_file_is_rewritten_from_its_chunks() {
    let dir = tempfile::tempdir().expect("temp dir");
    let whole = write_run_mcap(dir.path());
    assert_eq!(mcap_integrity(dir.path()), McapIntegrity::Complete);
    // As a SIGKILLed logger leaves it: no summary, no footer, the last chunk half written.
    let cut = &whole[..whole.len() * 6 / 10];
    std::fs::write(dir.path().join("run.mcap"), cut).expect("cut");
    assert_eq!(mcap_integrity(dir.path()), McapIntegrity::CutShort);
    let before = std::fs::read(dir.path().join("run.mcap")).expect("read");
    assert!(
        mcap::MessageStream::new(&before)
            .map(|s| s.collect::<Result<Vec<_>, _>>().is_err())
            .unwrap_or(true),
        "the standard reader refuses the cut file"
    );
    assert!(McapIntegrity::CutShort
        .warning(dir.path())
        .is_some_and(|w| w.contains("cut short")));

    let report = repair_run(dir.path()).expect("repair");
    let recovered = messages_in(&dir.path().join("run.mcap"));
    assert_eq!(recovered, report.messages);
    assert!(
        recovered > u64::from(MESSAGES),
        "most of the messages before the cut come back: {report:?}"
    );
    assert!(recovered < 2 * u64::from(MESSAGES), "{report:?}");
    assert_eq!(report.attachments, 1);
    assert_eq!(report.channels, 2);
    let fixed = std::fs::read(dir.path().join("run.mcap")).expect("read");
    let summary = mcap::Summary::read(&fixed)
        .expect("summary reads")
        .expect("a summary section");
    assert_eq!(summary.channels.len(), 2);
    assert_eq!(
        std::fs::read(dir.path().join(CUT_FILE)).expect("original kept"),
        cut
    );
    assert_eq!(
        mcap_integrity(dir.path()),
        McapIntegrity::Repaired {
            messages: report.messages
        }
    );
}

#[test]
fn a_complete_file_is_left_alone() {
    let dir = tempfile::tempdir().expect("temp dir");
    let whole = write_run_mcap(dir.path());
    let e = repair_run(dir.path()).expect_err("nothing to repair");
    assert!(e.to_string().contains("nothing to repair"), "{e}");
    assert_eq!(
        std::fs::read(dir.path().join("run.mcap")).expect("read"),
        whole
    );
}

#[test]
fn a_file_that_is_not_mcap_is_refused_and_left_as_it_was() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("run.mcap");
    std::fs::write(&path, "plain text, no magic").expect("write");
    assert_eq!(mcap_integrity(dir.path()), McapIntegrity::NotMcap);
    let e = repair_run(dir.path()).expect_err("not MCAP");
    assert!(e.to_string().contains("not an MCAP file"), "{e}");
    assert_eq!(
        std::fs::read_to_string(&path).expect("read"),
        "plain text, no magic"
    );
    assert!(!dir.path().join(CUT_FILE).exists());
}

#[test]
fn a_live_run_is_refused_while_its_lock_is_held() {
    use std::os::fd::AsRawFd;
    let dir = tempfile::tempdir().expect("temp dir");
    let whole = write_run_mcap(dir.path());
    let growing = &whole[..whole.len() / 2];
    std::fs::write(dir.path().join("run.mcap"), growing).expect("cut");
    // As the launcher holds it for the whole run.
    let lock = std::fs::File::create(dir.path().join(export::repair::RUN_LOCK)).expect("lock");
    // SAFETY: flock on a descriptor this test owns.
    assert_eq!(
        unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) },
        0
    );
    let e = repair_run(dir.path()).expect_err("a live run");
    assert!(e.to_string().contains("running launch"), "{e}");
    assert_eq!(
        std::fs::read(dir.path().join("run.mcap")).expect("read"),
        growing
    );
    assert!(!dir.path().join(CUT_FILE).exists());
    drop(lock);
    repair_run(dir.path()).expect("once the run has ended");
}

#[test]
fn the_first_original_is_never_overwritten() {
    let dir = tempfile::tempdir().expect("temp dir");
    let whole = write_run_mcap(dir.path());
    let cut = &whole[..whole.len() / 2];
    std::fs::write(dir.path().join(CUT_FILE), "the first original").expect("cut");
    std::fs::write(dir.path().join("run.mcap"), cut).expect("cut");
    let e = repair_run(dir.path()).expect_err("an original is there");
    assert!(e.to_string().contains("never overwritten"), "{e}");
    assert_eq!(
        std::fs::read_to_string(dir.path().join(CUT_FILE)).expect("kept"),
        "the first original"
    );
    assert_eq!(
        std::fs::read(dir.path().join("run.mcap")).expect("read"),
        cut
    );
    assert!(!dir.path().join("run.mcap.repaired").exists());
}

/// A FIFO or a device in run.mcap's place is reported, never read: reading a FIFO blocks until
/// a writer comes, and /dev/zero never ends.
#[test]
fn a_fifo_or_a_device_is_never_read() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("run.mcap");
    let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).expect("path");
    // SAFETY: mkfifo on a NUL-terminated path this test owns.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    assert!(matches!(
        mcap_integrity(dir.path()),
        McapIntegrity::Unreadable(_)
    ));
    assert!(repair_run(dir.path()).is_err());
    std::fs::remove_file(&path).expect("remove");
    std::os::unix::fs::symlink("/dev/zero", &path).expect("link");
    assert!(matches!(
        mcap_integrity(dir.path()),
        McapIntegrity::Unreadable(_)
    ));
    assert!(repair_run(dir.path()).is_err());
}
