//! Device descriptions (hapbrake-config, `hapbrake evaluate --device FILE`): arbitrary
//! UTF-8 as a description must never panic; the result is a checked `DeviceFile` (whose
//! model resolves, whose brake count is its model's) or a `ConfigError` whose message is
//! one line.
#![no_main]

use hapbrake_config::parse_device;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match parse_device(text, "fuzz.toml") {
        Ok(d) => {
            assert_eq!(d.brake.len(), d.kinematics.brakes());
            if let Some(w) = &d.workspace {
                let n = d.kinematics.dof();
                assert!(w.min.len() == n && w.max.len() == n);
                assert!(w.min.iter().zip(&w.max).all(|(a, b)| a < b));
            }
            let _ = d.model();
        }
        Err(e) => {
            let m = e.to_string();
            assert!(!m.is_empty() && !m.contains('\n'), "{m:?}");
        }
    }
});
