//! `hapbrake run` end to end: short real-time runs of the binary on the sim backend.
//! They assert correctness (exit codes, JSON fields, tick counts, the log), not timing.

use crate::support::{one_at_a_time, temp_dir};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use tempfile::TempDir;

fn hapbrake() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hapbrake"))
}

/// `hapbrake run` that tolerates the stalls of a loaded CI machine: these tests check
/// correctness, so a burst of missed deadlines must not end the run.
fn run_cmd() -> Command {
    let mut c = hapbrake();
    c.args(["run", "--set", "loop.max_consecutive_misses=1000000"]);
    c
}

/// A file in a directory removed when the returned guard drops.
fn tmp(name: &str) -> (TempDir, PathBuf) {
    let dir = temp_dir("run-cli");
    let path = dir.path().join(name);
    (dir, path)
}

#[test]
fn one_second_on_the_sim_backend() {
    let _one = one_at_a_time();
    let (_dir, log) = tmp("one.csv");
    let out = run_cmd()
        .args(["--duration", "1", "--json", "--log"])
        .arg(&log)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "stderr: {stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "ticks",
        "missed_deadlines",
        "overruns",
        "jitter_us",
        "compute_us",
        "log_dropped",
        "exit_reason",
    ] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    for q in ["p50", "p99", "p999", "max"] {
        assert!(v["jitter_us"][q].is_number(), "jitter_us.{q}: {v}");
    }
    for phase in ["read", "step", "write"] {
        for q in ["p50", "p99", "max"] {
            assert!(v["compute_us"][phase][q].is_number(), "{phase}.{q}: {v}");
        }
    }
    // ticks = duration × rate exactly: the loop counts ticks, not wall time.
    assert_eq!(v["ticks"], 1000);
    assert_eq!(v["exit_reason"], "completed");
    assert_eq!(v["controller"], "indirect");
    let elapsed = v["elapsed_s"].as_f64().unwrap();
    assert!((0.9..5.0).contains(&elapsed), "elapsed {elapsed}");
    // The log has the contract's columns and every tick (or the drops are counted).
    let text = std::fs::read_to_string(&log).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with(
        "t,x,y,vx,vy,q1,q2,qdot1,qdot2,fve_x,fve_y,fvec_x,fvec_y,alpha,energy,energy_n,tau1,tau2,fh_x,fh_y,region,gamma_deg,contact"
    ));
    let rows = lines.count() as u64;
    assert_eq!(rows + v["log_dropped"].as_u64().unwrap(), 1000);
}

#[test]
fn naive_sleep_and_no_rt_still_complete() {
    let _one = one_at_a_time();
    let out = run_cmd()
        .args([
            "--duration",
            "0.3",
            "--json",
            "--naive-sleep",
            "--no-rt",
            "--controller",
            "basic",
        ])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["ticks"], 300);
    assert_eq!(v["schedule"], "naive-sleep");
    assert_eq!(v["controller"], "basic");
}

#[test]
fn invalid_config_exits_2_naming_the_key() {
    let out = hapbrake()
        .args(["run", "--set", "kinematics.l1=-0.15", "--duration", "1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("kinematics.l1 = -0.15") && stderr.contains("allowed"),
        "{stderr}"
    );
    let out = hapbrake()
        .args(["run", "--set", "environment.rate_hz=300"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("environment.rate_hz"));
    let out = hapbrake()
        .args(["run", "--set", "loop.sched_fifo=1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("sched_fifo"));
}

#[test]
fn unopenable_device_exits_3() {
    let out = hapbrake()
        .args([
            "run",
            "--backend",
            "serial:/nonexistent/tty",
            "--duration",
            "1",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/tty"));
}

#[test]
fn workspace_fault_exits_4_with_a_complete_log() {
    let _one = one_at_a_time();
    // A workspace that the simulated hand leaves: the y bound just above the start.
    let (_dir, log) = tmp("fault.csv");
    let out = run_cmd()
        .args([
            "--duration",
            "3",
            "--json",
            "--no-rt",
            "--set",
            "loop.workspace_max=[0.3, 0.1905]",
            "--log",
        ])
        .arg(&log)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(4), "{stderr}");
    assert!(stderr.contains("left the workspace"), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["exit_reason"], "left_workspace");
    let ticks = v["ticks"].as_u64().unwrap();
    assert!(ticks < 3000, "{ticks}");
    let rows = std::fs::read_to_string(&log).unwrap().lines().count() as u64 - 1;
    assert_eq!(rows + v["log_dropped"].as_u64().unwrap(), ticks);
}

#[test]
fn sigterm_releases_and_exits_5() {
    let _one = one_at_a_time();
    let (_dir, log) = tmp("sigterm.csv");
    let child = run_cmd()
        .args(["--duration", "30", "--json", "--no-rt", "--log"])
        .arg(&log)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until the loop runs (the logger has written 100 rows: it writes the header at
    // once, then whole rows every 100 ms), so that the signal handler is surely installed,
    // however slow the machine.
    let waiting = Instant::now();
    while std::fs::read_to_string(&log).map_or(0, |t| t.lines().count()) <= 100 {
        assert!(waiting.elapsed() < Duration::from_secs(25), "no log rows");
        std::thread::sleep(Duration::from_millis(20));
    }
    let t = Instant::now();
    let status = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    assert!(t.elapsed() < Duration::from_secs(5));
    assert_eq!(
        out.status.code(),
        Some(5),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["exit_reason"], "interrupted");
    let ticks = v["ticks"].as_u64().unwrap();
    assert!(ticks > 100 && ticks < 30_000, "{ticks}");
    let rows = std::fs::read_to_string(&log).unwrap().lines().count() as u64 - 1;
    assert_eq!(rows + v["log_dropped"].as_u64().unwrap(), ticks);
}

#[test]
fn help_lists_the_exit_codes() {
    let out = hapbrake().arg("--help").output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    for line in [
        "0  completed",
        "2  usage or configuration error",
        "3  device error",
        "4  safety fault",
        "5  interrupted",
    ] {
        assert!(text.contains(line), "{line} missing in:\n{text}");
    }
}
