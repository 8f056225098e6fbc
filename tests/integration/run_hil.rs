//! `hapbrake run` against the device emulator over a pseudo-terminal: the real loop with
//! the real drivers (`--backend serial:PTY`, `--backend slcan:PTY`) and the emulated
//! board or CANopen drives with the simulated arm behind them.
//!
//! Index:
//! - `serial_run_completes`, `slcan_run_completes`: 1 s runs, exit 0, every tick logged;
//! - `serial_silent_device_*`, `serial_device_fault_*`: a device that stops answering or
//!   reports a fault ends the run with exit 3, a complete log, and the release on the wire.

use hapbrake_emu::harness::one_at_a_time;
use std::path::{Path, PathBuf};

use hapbrake_cli::run::{execute, Backend, RunArgs, RunResult};
use hapbrake_cli::ExitCode;
use hapbrake_emu::harness::{temp_dir, Emu};
use hapbrake_emu::{Faults, Protocol, SimPlant};
use tempfile::TempDir;

fn start(protocol: Protocol, faults: Faults) -> Emu {
    Emu::builder(protocol)
        .faults(faults)
        .plant(Box::new(SimPlant::paper(0.001).expect("plant")))
        .start()
}

/// A log file in a directory removed when the returned guard drops.
fn log_path(name: &str) -> (TempDir, PathBuf) {
    let dir = temp_dir("run-hil");
    let log = dir.path().join(name);
    (dir, log)
}

fn run(backend: Backend, duration: f64, log: &Path) -> RunResult {
    let args = RunArgs {
        backend,
        cfg: hapbrake_cli::args::ConfigArgs {
            config: None,
            // Tolerate a loaded CI machine (correctness, not timing) and the pty's latency.
            set: vec![
                "loop.max_consecutive_misses=1000000".into(),
                "serial.reply_timeout_ms=100".into(),
                "serial.max_blind_ms=300".into(),
                "serial.watchdog_ms=300".into(),
                "canopen.pdo_timeout_ms=100".into(),
                "canopen.host_heartbeat_timeout_ms=300".into(),
                // the drives' heartbeats (50 ms) may be held up by a stalled machine
                "canopen.heartbeat_timeout_ms=2000".into(),
            ],
            scene: None,
        },
        controller: None,
        duration: Some(duration),
        log: Some(log.to_path_buf()),
        json: true,
        no_rt: true,
        no_spin: false,
        naive_sleep: false,
        lockstep: false,
        print_config: false,
        force: false,
        live: Default::default(),
        ve: None,
        device: None,
    };
    execute(&args).expect("run")
}

fn log_rows(log: &Path) -> u64 {
    std::fs::read_to_string(log).unwrap().lines().count() as u64 - 1
}

/// The summary's `log_written` is the file's rows, and the file ends at a whole row.
fn assert_log_is_its_summary(r: &RunResult, log: &Path) {
    let text = std::fs::read_to_string(log).unwrap();
    assert!(text.ends_with('\n'), "the log ends in a partial row");
    assert_eq!(r.summary.run.log_written, log_rows(log), "{}", r.summary);
}

#[test]
fn serial_run_completes() {
    let _one = one_at_a_time();
    let emu = start(Protocol::Serial, Faults::default());
    let (_dir, log) = log_path("serial.csv");
    let r = run(Backend::Serial(emu.path.clone()), 1.0, &log);
    let rep = emu.finish();
    assert_eq!(r.code, ExitCode::Success, "{:?} {}", r.message, r.summary);
    assert_eq!(r.summary.run.ticks, 1000);
    assert_eq!(r.summary.run.exit_reason, "completed");
    assert_eq!(log_rows(&log), 1000);
    assert_log_is_its_summary(&r, &log);
    assert!(rep.commands >= 1000, "{}", rep.commands);
    // The brakes did work during the run, and the last command released them.
    assert!(rep.recorded.iter().any(|c| !c.is_release()));
    assert!(rep.recorded.last().unwrap().is_release());
}

#[test]
fn slcan_run_completes() {
    let _one = one_at_a_time();
    let emu = start(Protocol::Slcan, Faults::default());
    let (_dir, log) = log_path("slcan.csv");
    let r = run(Backend::Slcan(emu.path.clone()), 1.0, &log);
    let rep = emu.finish();
    assert_eq!(r.code, ExitCode::Success, "{:?} {}", r.message, r.summary);
    assert_eq!(r.summary.run.ticks, 1000);
    assert_eq!(log_rows(&log), 1000);
    assert_log_is_its_summary(&r, &log);
    assert!(rep.recorded.last().unwrap().is_release());
}

#[test]
fn serial_silent_device_exits_3_with_complete_log() {
    let _one = one_at_a_time();
    let emu = start(
        Protocol::Serial,
        Faults {
            stop_after: Some(400),
            ..Faults::default()
        },
    );
    let (_dir, log) = log_path("silent.csv");
    let r = run(Backend::Serial(emu.path.clone()), 5.0, &log);
    emu.finish();
    assert_eq!(r.code, ExitCode::Device, "{}", r.summary);
    assert_eq!(r.summary.run.exit_reason, "device_error");
    let msg = r.message.clone().unwrap();
    assert!(msg.contains("read"), "{msg}");
    let ticks = r.summary.run.ticks;
    assert!((390..=410).contains(&ticks), "{ticks}");
    // Every tick with a sample is in the log (the failed read has none).
    assert_eq!(log_rows(&log), ticks - 1);
    assert_log_is_its_summary(&r, &log);
}

#[test]
fn serial_device_fault_exits_3_and_releases() {
    let _one = one_at_a_time();
    let emu = start(
        Protocol::Serial,
        Faults {
            fault_after: Some(300),
            ..Faults::default()
        },
    );
    let (_dir, log) = log_path("fault.csv");
    let r = run(Backend::Serial(emu.path.clone()), 5.0, &log);
    let rep = emu.finish();
    assert_eq!(r.code, ExitCode::Device, "{}", r.summary);
    let ticks = r.summary.run.ticks;
    assert!(ticks < 1000, "{ticks}");
    assert_eq!(log_rows(&log), ticks - 1);
    assert_log_is_its_summary(&r, &log);
    assert!(rep.recorded.last().unwrap().is_release());
}
