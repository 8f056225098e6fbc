//! SLCAN: arbitrary bytes through the line splitter and the line parser must never
//! panic; a parsed frame must re-encode to a line that parses to the same frame.
#![no_main]

use hapbrake_hw::can::slcan::{encode_frame, parse_line, Chunk, Line, LineSplitter, MAX_LINE};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = parse_line(data);
    let mut split = LineSplitter::<MAX_LINE>::new();
    for &b in data {
        if let Some(Chunk::Line(l)) = split.push(b) {
            if let Ok(Line::Frame(f)) = parse_line(l) {
                let mut buf = [0u8; MAX_LINE];
                let n = encode_frame(&f, &mut buf).expect("a parsed frame re-encodes");
                assert_eq!(parse_line(&buf[..n - 1]), Ok(Line::Frame(f)));
            }
        }
    }
});
