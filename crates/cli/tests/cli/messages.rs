//! The messages that misled (issue 13 item 11) and the command-line findings of issue 14
//! (items 2, 3), against the binary: one test each, named after what it guards. The
//! configuration's own findings are in crates/config/tests/config/findings.rs.
//!
//! Index:
//! - `clap_errors_are_one_hapbrake_line_with_exit_2`: clap's errors carry the prefix;
//! - `a_negative_number_gets_its_range_message`: `--duration -1` in every subcommand;
//! - `flags_that_stand_for_keys_are_blamed_by_name`: `--ve-rate 300`, `--controller direct`;
//! - `an_unknown_controller_lists_the_allowed_names`: the same typed `--controller` in run,
//!   sim, sweep and evaluate;
//! - `every_configured_subcommand_takes_config_and_set`: one `ConfigArgs`;
//! - `sim_takes_a_configuration_without_loop_and_run_names_it`;
//! - `run_json_reports_what_it_used_without_f32_noise`: `delta_e_nd`, the config files;
//! - `print_config_shows_the_backend_overlay`: the sim backend's ΔE_nd and deadband;
//! - `json_outputs_have_no_f32_noise`: `sim --json`, `analyze`;
//! - `a_board_answering_an_earlier_command_is_not_told_to_check_the_cable`: seq − 1
//!   (issue 18: named as the board answering the wrong command);
//! - `a_handshake_failure_names_what_affects_the_handshake`.

use crate::support::{
    damage, feedback_seq, one_at_a_time, run_cmd, sim_plant, start_emu, Act, Bounded, Faults,
    Outcome, Protocol,
};
use std::io::Write;
use std::process::{Command, Stdio};
use std::time::Duration;

fn hapbrake(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hapbrake"));
    c.args(args).stdin(Stdio::null());
    c
}

fn run(args: &[&str], name: &str) -> Outcome {
    Bounded::spawn(hapbrake(args), name).wait(Duration::from_secs(60))
}

/// `args` fail with exit 2 and exactly one `hapbrake: error:` line on stderr; that line.
fn usage_error(args: &[&str], name: &str) -> String {
    let o = run(args, name);
    assert_eq!(o.code, Some(2), "{args:?}: {}", o.stderr);
    let lines: Vec<&str> = o.stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{args:?}: one line:\n{}", o.stderr);
    o.error_line().to_string()
}

/// A float printed from an f32 widened to f64 has 16–17 significant digits.
fn has_f32_noise(json: &str) -> Option<String> {
    json.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
        .filter(|t| t.contains('.'))
        .find(|t| {
            let digits = t.split('e').next().unwrap_or("").replace(['-', '.'], "");
            digits.trim_start_matches('0').len() >= 15
        })
        .map(str::to_string)
}

#[test]
fn clap_errors_are_one_hapbrake_line_with_exit_2() {
    let e = usage_error(&["run", "--durration", "1"], "typo-flag");
    assert!(
        e.contains("unexpected argument '--durration'") && e.contains("'--duration'"),
        "{e}"
    );
    let e = usage_error(&["sim"], "missing-scenario");
    assert!(e.contains("--scenario"), "{e}");
    let e = usage_error(&["frobnicate"], "no-such-command");
    assert!(e.contains("frobnicate"), "{e}");
    let e = usage_error(&["run", "--duration", "abc"], "not-a-number");
    assert!(e.contains("abc") && e.contains("--duration"), "{e}");
    // help is still help
    let o = run(&["run", "--help"], "help");
    assert_eq!(o.code, Some(0));
    assert!(o.stdout.contains("--config") && o.stdout.contains("--set"));
}

#[test]
fn a_negative_number_gets_its_range_message() {
    for (args, want) in [
        (
            &["run", "--duration", "-1"][..],
            "--duration -1 is invalid: allowed 0 < S",
        ),
        (
            &["evaluate", "--members", "1", "--duration", "-1"],
            "--duration -1 is invalid: allowed 0 < S",
        ),
        (
            &["evaluate", "--members", "1", "--overdrive", "-5"],
            "--overdrive -5 is invalid: allowed 1 ≤ K ≤ 1000",
        ),
        (
            &["sim", "--scenario", "wall-following", "--duration", "-1"],
            "duration -1 s is invalid",
        ),
        (
            &["sim", "--scenario", "wall-following", "--ve-rate", "-20"],
            "--ve-rate -20: environment.rate_hz = -20 is invalid",
        ),
    ] {
        let e = usage_error(args, "negative");
        assert!(e.contains(want), "{args:?}: {e}");
        assert!(!e.contains("unexpected argument"), "{e}");
    }
}

#[test]
fn flags_that_stand_for_keys_are_blamed_by_name() {
    let e = usage_error(
        &["sim", "--scenario", "wall-following", "--ve-rate", "300"],
        "ve-rate",
    );
    assert!(
        e.starts_with("--ve-rate 300: environment.rate_hz = 300 is invalid") && e.contains("1000"),
        "{e}"
    );
    let e = usage_error(
        &[
            "run",
            "--controller",
            "direct",
            "--set",
            "sensors.hand_force=false",
        ],
        "direct",
    );
    assert!(
        e.starts_with("--controller direct: sensors.hand_force = false is invalid"),
        "{e}"
    );
    let e = usage_error(&["run", "--set", "controller.rate_hz=1e308"], "huge");
    assert!(
        e.starts_with("--set controller.rate_hz=1e308: controller.rate_hz = 1e308 is invalid")
            && e.len() < 200,
        "{e}"
    );
}

#[test]
fn an_unknown_controller_lists_the_allowed_names() {
    for args in [
        &["run", "--controller", "bonded"][..],
        &[
            "sim",
            "--scenario",
            "wall-following",
            "--controller",
            "bonded",
        ],
        &[
            "sweep",
            "--scenario",
            "wall-following",
            "--controller",
            "basic,bonded",
        ],
        &["evaluate", "--controllers", "bonded"],
    ] {
        let e = usage_error(args, "bonded");
        assert!(
            e.contains("'bonded'") && e.contains("basic, indirect, direct, bounded"),
            "{args:?}: {e}"
        );
    }
}

#[test]
fn every_configured_subcommand_takes_config_and_set() {
    for sub in ["run", "sim", "sweep", "analyze", "probe"] {
        let o = run(&[sub, "--help"], "help");
        assert_eq!(o.code, Some(0), "{sub}");
        for flag in ["--config <FILE>", "--set <KEY=VALUE>", "docs/config.md"] {
            assert!(
                o.stdout.contains(flag),
                "{sub} --help lacks {flag}:\n{}",
                o.stdout
            );
        }
    }
    // and a missing file is named the same way by each
    for args in [
        &["run", "--config", "/nonexistent/dev.toml"][..],
        &[
            "sim",
            "--scenario",
            "wall-following",
            "--config",
            "/nonexistent/dev.toml",
        ],
        &["analyze", "--config", "/nonexistent/dev.toml"],
    ] {
        let e = usage_error(args, "no-file");
        assert!(
            e.starts_with("cannot read config /nonexistent/dev.toml"),
            "{e}"
        );
    }
}

/// Issue 14: "`sim` refuses a config without `[loop]`": it does not need one; `run` says
/// that it does.
#[test]
fn sim_takes_a_configuration_without_loop_and_run_names_it() {
    let dir = crate::support::temp_dir("noloop");
    let path = dir.path().join("noloop.toml");
    let text = hapbrake_cli::config::PAPER_2007_TOML;
    let start = text.find("[loop]").unwrap();
    let end = text[start..].find("\n\n").map_or(text.len(), |e| start + e);
    std::fs::write(&path, format!("{}{}", &text[..start], &text[end..])).unwrap();
    let p = path.to_str().unwrap();
    let o = run(
        &[
            "sim",
            "--scenario",
            "wall-following",
            "--duration",
            "0.1",
            "--config",
            p,
            "--json",
        ],
        "noloop-sim",
    );
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    assert_eq!(o.json["ticks"], 100);
    let e = usage_error(&["run", "--config", p, "--duration", "0.1"], "noloop-run");
    assert!(
        e.starts_with(&format!("{p}: hapbrake run needs a [loop] table")),
        "{e}"
    );
}

#[test]
fn run_json_reports_what_it_used_without_f32_noise() {
    let _one = one_at_a_time();
    let o = run(
        &[
            "run",
            "--duration",
            "0.2",
            "--json",
            "--no-rt",
            "--set",
            "loop.max_consecutive_misses=1000000",
        ],
        "run-json",
    );
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    let v = &o.json;
    assert_eq!(v["delta_e_nd"], -1e-6, "the sim backend's ΔE_nd: {v}");
    assert_eq!(v["config"], "configs/paper-2007.toml (built in)");
    assert_eq!(v["overlays"][0], "configs/sim-device.toml (built in)");
    assert_eq!(v["sets"][0], "--set loop.max_consecutive_misses=1000000");
    assert_eq!(v["device"]["torque_limit"][0], 0.565);
    let text = o.stdout.trim();
    assert!(
        has_f32_noise(text).is_none(),
        "f32 noise {:?} in {text}",
        has_f32_noise(text)
    );
    // the bounded controller's ΔE_nd is the device's, reported as used
    let o = run(
        &[
            "run",
            "--duration",
            "0.1",
            "--json",
            "--no-rt",
            "--controller",
            "bounded",
            "--set",
            "loop.max_consecutive_misses=1000000",
        ],
        "run-json-bounded",
    );
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    let d = o.json["delta_e_nd"].as_f64().unwrap();
    assert!((-1.1e-6..-0.9e-6).contains(&d), "{d}");
    assert_eq!(o.json["sets"][1], "--controller bounded");
}

#[test]
fn print_config_shows_the_backend_overlay() {
    let o = run(&["run", "--print-config"], "print-sim");
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    assert!(
        o.stdout
            .contains("delta_e_nd = -1e-6  # configs/sim-device.toml (built in)")
            && o.stdout
                .contains("velocity_deadband = [0.5, 0.5]  # configs/sim-device.toml"),
        "{}",
        o.stdout
    );
    assert!(
        o.stdout.contains("[serial]\nbaud_rate = 1000000"),
        "{}",
        o.stdout
    );
    // a real device gets the configuration's own values
    let o = run(
        &["run", "--print-config", "--backend", "serial:/dev/null"],
        "print-serial",
    );
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    assert!(o.stdout.contains("delta_e_nd = -0.001\n"), "{}", o.stdout);
    assert!(!o.stdout.contains("sim-device"), "{}", o.stdout);
}

/// Every key that the binary's `run --print-config` prints (on the sim backend, with its
/// overlay, and on each device backend) has its row in docs/config.md (issue 14's target;
/// `crates/config/tests/config/docs.rs` checks the schema and the defaults against it).
#[test]
fn every_key_of_run_print_config_is_documented() {
    let doc = include_str!("../../../../docs/config.md");
    let mut documented = std::collections::BTreeSet::new();
    for line in doc.lines() {
        let Some((key, _)) = line.strip_prefix("| `").and_then(|r| r.split_once('`')) else {
            continue;
        };
        for n in 1..=8 {
            documented.insert(key.replace("driveN", &format!("drive{n}")));
        }
    }
    for backend in ["sim", "serial:/dev/null", "slcan:/dev/null", "can:vcan9"] {
        let o = run(
            &["run", "--print-config", "--backend", backend],
            "print-documented",
        );
        assert_eq!(o.code, Some(0), "{backend}: {}", o.stderr);
        let mut table = String::new();
        let mut keys = 0;
        for line in o.stdout.lines() {
            if let Some(t) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
                table = t.to_string();
            } else if let Some((k, _)) = line.split_once(" = ").filter(|_| !line.starts_with('#')) {
                let key = format!("{table}.{k}");
                assert!(
                    documented.contains(&key),
                    "{backend}: --print-config prints `{key}`, which docs/config.md does not document"
                );
                keys += 1;
            }
        }
        assert!(
            keys > 100,
            "{backend}: only {keys} keys printed:\n{}",
            o.stdout
        );
    }
}

#[test]
fn json_outputs_have_no_f32_noise() {
    let o = run(
        &[
            "sim",
            "--scenario",
            "wall-following",
            "--duration",
            "0.2",
            "--json",
        ],
        "sim-json",
    );
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    assert_eq!(o.json["delta_e_nd"], -1e-6, "{}", o.json);
    assert_eq!(o.json["velocity_deadband_rad_s"][0], 0.5);
    let mut c = hapbrake(&["analyze"]);
    c.stdin(Stdio::piped()).stdout(Stdio::piped());
    let mut child = c.spawn().unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"{\"q\":[10.4026,-1.9244],\"qdot\":[-1.5,0.04],\"force\":[0,-100]}\n")
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("\"torque_limited\":[0.0,-0.565]"), "{text}");
    assert!(has_f32_noise(&text).is_none(), "{text}");
}

/// Issue 13 item 11: "a board echoing seq−1 is reported as 'no feedback from the board …
/// check the cable'". From command 300 on, every feedback carries the seq before the
/// command's.
#[test]
fn a_board_answering_an_earlier_command_is_not_told_to_check_the_cable() {
    use hapbrake_hw::protocol::{decode_frame, encode_frame, Message, MAX_WIRE_LEN};
    let _one = one_at_a_time();
    let emu = start_emu(
        Protocol::Serial,
        Faults::default(),
        sim_plant(|_| {}),
        Box::new(|_, b| {
            if feedback_seq(b).is_some_and(|s| s >= 300) {
                if let Ok(Message::Feedback(mut f)) = decode_frame(b, 2) {
                    f.seq = f.seq.wrapping_sub(1);
                    let mut out = [0u8; MAX_WIRE_LEN];
                    let n = encode_frame(&Message::Feedback(f), &mut out).expect("encode");
                    *b = out[..n].to_vec();
                }
            }
            Act::Pass
        }),
    );
    let log = emu.dir().join("behind.csv");
    let mut cmd = run_cmd(&emu.backend(), &log, 5.0);
    // a loaded machine's pty must not time out before seq 300 (the fault matrix's margin)
    cmd.args(["--set", "loop.max_consecutive_misses=1000000"])
        .args(["--set", "serial.reply_timeout_ms=250"])
        .args(["--set", "serial.max_blind_ms=600"])
        .args(["--set", "serial.watchdog_ms=1000"]);
    let o = Bounded::spawn(cmd, "behind").wait(Duration::from_secs(30));
    o.expect(3, "device_error");
    let msg = o.error_line();
    // issue 18 item 3: seq − 1 on every attempt is named as such (the fault matrix's
    // `a_board_one_seq_behind_is_named_and_released` has the exact line, from the
    // emulator's fault injector; this is the same board from a tamper of the wire)
    assert!(
        msg.contains("feedback for seq 300 to command 301")
            && msg.contains("answers the wrong command")
            && msg.contains("firmware")
            && !msg.contains("cable")
            && !msg.contains("not confirmed"),
        "{msg}"
    );
}

/// Issue 13 item 11: "the handshake hint says to raise `serial.reply_timeout_ms`, which
/// does not affect the fixed 200 ms × 3 handshake". Every HelloAck arrives damaged.
#[test]
fn a_handshake_failure_names_what_affects_the_handshake() {
    use hapbrake_hw::protocol::{decode_frame, Message};
    let _one = one_at_a_time();
    let emu = start_emu(
        Protocol::Serial,
        Faults::default(),
        sim_plant(|_| {}),
        Box::new(|_, b| {
            if matches!(decode_frame(b, 2), Ok(Message::HelloAck(_))) {
                damage(b);
            }
            Act::Pass
        }),
    );
    let log = emu.dir().join("hello.csv");
    let o =
        Bounded::spawn(run_cmd(&emu.backend(), &log, 1.0), "hello").wait(Duration::from_secs(30));
    o.expect(3, "device_error");
    let msg = o.error_line();
    assert!(
        msg.contains("HelloAck") && msg.contains("handshake") && msg.contains("serial.baud_rate"),
        "{msg}"
    );
    assert!(!msg.contains("reply_timeout_ms"), "{msg}");
}

/// `evaluate` prints the chaos floor of the penetration criterion beside it (issue 18),
/// over the members where indirect is passive, and takes the levers of
/// docs/robustness.md.
#[test]
fn evaluate_prints_the_chaos_floor_and_takes_the_levers() {
    for extra in [&[][..], &["--overdrive", "5", "--no-lag-prediction"][..]] {
        let base = [
            "evaluate",
            "--members",
            "4",
            "--duration",
            "2",
            "--ve-rates",
            "100",
            "--controllers",
            "indirect,bounded",
        ];
        let mut args = base.to_vec();
        args.extend_from_slice(extra);
        let o = run(&args, "evaluate");
        assert_eq!(o.code, Some(0), "{args:?}: {}", o.stderr);
        assert!(
            o.stdout
                .contains("penetration ≤ 2 × where indirect is passive"),
            "{}",
            o.stdout
        );
        args.push("--json");
        let j = run(&args, "evaluate-json").json;
        let report = &j["report"];
        let passive = report["groups"][0]["passive"]["k"].as_u64().unwrap_or(0);
        let floor = &report["paired"][0]["chaos_floor_where_indirect_passive"];
        if passive > 0 {
            assert!(floor["n"].as_u64().is_some_and(|n| n <= passive), "{j}");
            assert!(
                o.stdout
                    .contains("chaos floor of that criterion: indirect with ΔE_nd × (1 + 1e-4)"),
                "{}",
                o.stdout
            );
        } else {
            assert!(floor.is_null(), "{j}");
        }
    }
}
