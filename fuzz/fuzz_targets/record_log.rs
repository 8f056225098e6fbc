//! `hapbrake plot`'s input: arbitrary bytes as a CSV log must never panic; each row is a
//! record or an error naming its line, read alone and with the axis columns of another
//! device (docs/log.md, "Other devices").
#![no_main]

use hapbrake_record::RecordReader;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match RecordReader::new(data) {
        Ok(mut r) => {
            for row in r.records() {
                if let Err(e) = row {
                    assert!(!e.to_string().is_empty());
                }
            }
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
    if let Ok(mut r) = RecordReader::new(data) {
        let axes = r.has_axes();
        for row in r.axis_records() {
            match row {
                Ok((_, a)) => assert_eq!(a.is_some(), axes),
                Err(e) => assert!(!e.to_string().is_empty()),
            }
        }
    }
});
