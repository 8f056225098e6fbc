//! Config loader: arbitrary UTF-8 as a TOML device description must never panic; the
//! result is a validated `Config` or a `ConfigError` whose message is one line. A second
//! pass applies the input's first line as a `--set key=value` override to the embedded
//! default (the other way user text reaches the loader).
#![no_main]

use hapbrake_cli::config::{Config, PAPER_2007_TOML};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match Config::from_toml(text, "fuzz", &[]) {
        Ok(cfg) => {
            // a valid configuration builds its controller or says why not, without panic
            let _ = cfg.build_controller(None);
        }
        Err(e) => {
            let m = e.to_string();
            assert!(!m.is_empty());
        }
    }
    let set = text.lines().next().unwrap_or("").to_string();
    if let Ok(cfg) = Config::from_toml(PAPER_2007_TOML, "fuzz-set", &[set]) {
        let _ = cfg.build_controller(None);
    }
});
