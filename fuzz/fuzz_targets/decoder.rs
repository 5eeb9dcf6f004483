//! Feeds arbitrary bytes to the streaming decoder and checks its invariants.
//!
//! Run (stable toolchain): `cd fuzz && cargo fuzz run -s none decoder`
#![no_main]

use libfuzzer_sys::fuzz_target;
use link_protocol::{decode, encode, Decoder, MAX_FRAME_LEN};

fuzz_target!(|data: &[u8]| {
    let mut decoder = Decoder::new();
    let mut results = 0u64;
    for &byte in data {
        if let Some(result) = decoder.push(byte) {
            results += 1;
            match result {
                Ok(frame) => {
                    // Anything accepted must re-encode to a frame that decodes identically.
                    let mut buf = [0u8; MAX_FRAME_LEN];
                    let n = encode(&frame, &mut buf);
                    assert_eq!(decode(&buf[..n]), Ok(frame));
                }
                Err(e) => {
                    let _ = e.to_string();
                }
            }
        }
    }
    let c = decoder.counters();
    assert_eq!(c.bytes, data.len() as u64);
    assert_eq!(c.frames_ok + c.errors(), results);
    // The one-shot decoder must not panic on the same input either.
    let _ = decode(data);
});
