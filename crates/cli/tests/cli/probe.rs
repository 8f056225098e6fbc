//! `hapbrake probe` against `hapbrake emulate` (both binaries): the CANopen scan over
//! SLCAN and the serial board's HelloAck, as JSON and as a table; `--nodes A-B`.

use std::process::Command;

use serde_json::Value;

use crate::support::{emulate_process, one_at_a_time, KillOnDrop};

/// `hapbrake emulate --protocol PROTOCOL --pty --nodes 3,9`: the process and its pty.
fn emulate(protocol: &str) -> (KillOnDrop, String) {
    emulate_process(&["--protocol", protocol, "--nodes", "3,9"])
}

fn probe(backend: &str, extra: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_hapbrake"))
        .args(["probe", "--backend", backend])
        .args(extra)
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn probe_finds_the_emulated_drives_and_says_they_are_usable() {
    let _one = one_at_a_time();
    let emu = emulate("slcan");
    let (code, out, err) = probe(&format!("slcan:{}", emu.1), &["--json", "--nodes", "1-12"]);
    assert_eq!(code, Some(0), "{err}");
    let j: Value = serde_json::from_str(&out).unwrap();
    let nodes = j["nodes"].as_array().unwrap();
    let ids: Vec<u64> = nodes.iter().map(|n| n["node"].as_u64().unwrap()).collect();
    assert_eq!(ids, [3, 9], "{j}");
    for n in nodes {
        assert_eq!(n["profile"], 402);
        assert_eq!(n["name"], "hapbrake emulated CiA 402 brake drive");
        assert_eq!(n["usable"], true, "{n}");
        assert_eq!(n["encoder_increments_per_rev"], 16384);
        assert_eq!(n["rated_torque_mnm"], 565);
    }
    let (code, out, _) = probe(&format!("slcan:{}", emu.1), &["--nodes", "1-4"]);
    assert_eq!(code, Some(0));
    assert!(
        out.contains("brake drive?") && out.contains("   3  "),
        "{out}"
    );
    assert!(!out.contains("   9  "), "node 9 is outside 1-4: {out}");
}

#[test]
fn probe_reads_the_serial_boards_hello() {
    let _one = one_at_a_time();
    let emu = emulate("serial");
    let (code, out, err) = probe(&format!("serial:{}", emu.1), &["--json"]);
    assert_eq!(code, Some(0), "{err}");
    let j: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["brakes"], 2, "{j}");
    assert_eq!(j["counts_per_rev"], serde_json::json!([16384, 16384]));
}

#[test]
fn probe_errors_name_the_backend() {
    let (code, _, err) = probe("sim", &[]);
    assert_eq!(code, Some(2));
    assert!(err.contains("probe needs a device backend"), "{err}");
    let (code, _, err) = probe("slcan:/dev/does-not-exist", &[]);
    assert_eq!(code, Some(3));
    assert!(
        err.contains("slcan:/dev/does-not-exist") && err.contains("plugged in"),
        "{err}"
    );
}

/// `--nodes A-B` ([`hapbrake_cli::probe::parse_range`]): one id or a range in 1–127.
#[test]
fn ranges() {
    use hapbrake_cli::probe::parse_range;
    assert_eq!(parse_range("1-8"), Ok((1, 8)));
    assert_eq!(parse_range("5"), Ok((5, 5)));
    assert!(parse_range("0-3").is_err());
    assert!(parse_range("9-3").is_err());
    assert!(parse_range("1-128").is_err());
}
