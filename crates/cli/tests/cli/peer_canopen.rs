//! The independent-peer tier of CANopen: hapbrake against the Python `canopen` (2.4) and
//! `python-can` (4.6) libraries over SLCAN on a pseudo-terminal — code nobody here wrote
//! on the other end of the wire.
//!
//! - `tests/peer/drive402.py`: two CiA 402 drives on `canopen.LocalNode` (object
//!   dictionary from `crates/hw/eds/cia402-generic.eds`, parsed by `canopen`), behind a
//!   Lawicel adapter written in Python from the CAN232 manual; `hapbrake run --backend
//!   slcan:PTY` is the master. `peer_drives_*` and `peer_host_loss_*`.
//! - `tests/peer/master402.py`: the library's master (`BaseNode402`, python-can's
//!   `slcan` interface) driving `hapbrake emulate --protocol slcan`. `peer_master_*`.
//!
//! The venv comes from `tests/peer/setup.sh` (pinned versions, under target/); without
//! python3, venv or the registry every test here prints `SKIPPED: …` and passes.
//! Timing is never asserted: the host-loss test prints the measured release time
//! (docs/safety.md §6 has the numbers) and only asserts that the release happened.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::support::one_at_a_time;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn eds() -> String {
    repo()
        .join("crates/hw/eds/cia402-generic.eds")
        .display()
        .to_string()
}

/// The venv's python, or `None` when it cannot be made: then one line `SKIPPED: <test>:
/// <why>` on stdout (shown by `.ci/run`'s peer step, which runs this module with
/// `--nocapture`) and the test passes.
pub(crate) fn python() -> Option<PathBuf> {
    let test = std::thread::current()
        .name()
        .unwrap_or("peer_canopen")
        .to_string();
    let out = Command::new("bash")
        .arg(repo().join("tests/peer/setup.sh"))
        .output();
    let out = match out {
        Ok(o) => o,
        Err(e) => {
            println!("SKIPPED: {test}: cannot run bash tests/peer/setup.sh: {e}");
            return None;
        }
    };
    let text = String::from_utf8_lossy(&out.stdout);
    let last = text.lines().last().unwrap_or("").trim().to_string();
    if !out.status.success() {
        let why = last.strip_prefix("SKIP: ").unwrap_or(&last);
        println!("SKIPPED: {test}: {why}");
        return None;
    }
    Some(PathBuf::from(last))
}

/// Kills the child when dropped (also when a test panics).
struct KillOnDrop(Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A Python peer process with its stdout lines.
pub(crate) struct Peer {
    child: Child,
    lines: Receiver<String>,
    seen: Vec<String>,
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Peer {
    fn spawn(py: &Path, script: &str, args: &[&str]) -> Peer {
        let mut child = Command::new(py)
            .arg(repo().join("tests/peer").join(script))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("python peer");
        let out = child.stdout.take().unwrap();
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            for l in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(l).is_err() {
                    break;
                }
            }
        });
        Peer {
            child,
            lines: rx,
            seen: Vec::new(),
        }
    }

    /// The first line starting with `prefix`, waiting at most `wait`.
    fn line_starting(&mut self, prefix: &str, wait: Duration) -> Option<String> {
        let end = Instant::now() + wait;
        loop {
            let left = end.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(l) => {
                    self.seen.push(l.clone());
                    if l.starts_with(prefix) {
                        return Some(l);
                    }
                }
                Err(_) => return None,
            }
        }
    }

    /// SIGTERM, then every JSON event it printed (it prints a summary on SIGTERM).
    fn finish(mut self) -> Vec<Value> {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let end = Instant::now() + Duration::from_secs(10);
        while let Ok(l) = self
            .lines
            .recv_timeout(end.saturating_duration_since(Instant::now()))
        {
            self.seen.push(l);
        }
        std::mem::take(&mut self.seen)
            .iter()
            .filter_map(|l| serde_json::from_str::<Value>(l).ok())
            .collect()
    }
}

fn events<'a>(ev: &'a [Value], kind: &'a str) -> impl Iterator<Item = &'a Value> + 'a {
    ev.iter().filter(move |e| e["event"] == kind)
}

fn summary(ev: &[Value]) -> Vec<Value> {
    events(ev, "summary")
        .next()
        .and_then(|s| s["drives"].as_array().cloned())
        .expect("the peer's summary")
}

/// `hapbrake run --backend slcan:PTY` for `duration` s with the settings a Python drive
/// on a shared machine needs (its answers take ~1 ms, sometimes 10).
fn host(pty: &str, duration: f64, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hapbrake"));
    c.args(["run", "--backend", &format!("slcan:{pty}"), "--json"])
        .args(["--duration", &duration.to_string()])
        .args(["--set", "canopen.pdo_timeout_ms=100"])
        // the drives' consumer of the host heartbeat outlasts a blind host's PDO waits
        // (1 ms + 2 × 100 ms): `hapbrake_hw::can::canopen::timing`
        .args(["--set", "canopen.host_heartbeat_timeout_ms=300"])
        .args(["--set", "canopen.sdo_timeout_ms=1000"])
        .args(["--set", "canopen.heartbeat_timeout_ms=2000"])
        .args(["--set", "loop.max_consecutive_misses=1000000"]);
    for s in extra {
        c.args(["--set", s]);
    }
    c.stdout(Stdio::piped()).stderr(Stdio::piped());
    c
}

pub(crate) fn start_drives(py: &Path, args: &[&str]) -> (Peer, String) {
    let eds = eds();
    let mut all = vec!["--eds", eds.as_str()];
    all.extend_from_slice(args);
    let mut p = Peer::spawn(py, "drive402.py", &all);
    let line = p
        .line_starting("pty: ", Duration::from_secs(30))
        .expect("the drives' pty");
    let pty = line.trim_start_matches("pty: ").to_string();
    (p, pty)
}

fn run_json(out: &std::process::Output) -> Value {
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.lines().last().unwrap_or("{}")).unwrap_or(Value::Null)
}

/// Settings of the runs that do not test host loss: a drive of this tier must not
/// mistake a stall of the shared machine for a dead host.
const PATIENT_DRIVES: &str = "canopen.host_heartbeat_timeout_ms=1000";

#[test]
fn peer_drives_run_with_the_mapping_written_by_sdo() {
    let _one = one_at_a_time();
    let Some(py) = python() else { return };
    let (peer, pty) = start_drives(&py, &[]);
    let out = host(&pty, 2.0, &[PATIENT_DRIVES]).output().unwrap();
    let ev = peer.finish();
    let j = run_json(&out);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{j}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(j["ticks"], 2000);
    for d in summary(&ev) {
        let n = d["node"].as_u64().unwrap();
        assert_eq!(d["mode"], 10, "{d}");
        assert_eq!(d["nmt"], "OPERATIONAL");
        assert_eq!(
            d["rpdo1_mapping"],
            serde_json::json!([0x6040_0010u32, 0x6071_0010u32])
        );
        assert_eq!(
            d["tpdo1_mapping"],
            serde_json::json!([0x6041_0010u32, 0x6064_0020u32])
        );
        assert_eq!(d["tpdo2_mapping"], serde_json::json!([0x606C_0020u32]));
        let cob = |k: &str| d["pdo_cob_ids"][k].as_u64().unwrap();
        assert_eq!(cob("0x1800"), 0x180 + n);
        assert_eq!(cob("0x1400"), 0x200 + n);
        for other in ["0x1401", "0x1402", "0x1403", "0x1802", "0x1803"] {
            assert_ne!(
                cob(other) & 0x8000_0000,
                0,
                "{other} of node {n} still valid: {d}"
            );
        }
        assert!(d["syncs"].as_u64().unwrap() >= 2000, "{d}");
        // a clean exit: shutdown, and the host monitoring switched off
        assert_eq!(d["state"], "ready", "{d}");
        assert_eq!(d["consumer_heartbeat"], 0, "{d}");
        assert_eq!(d["abort_connection_option"], 2);
        assert_eq!(d["host_lost"], false);
    }
    let max: Vec<u64> = summary(&ev)
        .iter()
        .map(|d| d["max_permille"].as_u64().unwrap())
        .collect();
    assert!(max.iter().any(|m| *m > 0), "the arm never braked: {max:?}");
}

#[test]
fn peer_drive_in_fault_at_power_up_is_reset_and_a_stale_heartbeat_is_no_error() {
    let _one = one_at_a_time();
    let Some(py) = python() else { return };
    let (peer, pty) = start_drives(&py, &["--boot-fault", "2", "--stale-heartbeat"]);
    let out = host(&pty, 1.0, &[PATIENT_DRIVES]).output().unwrap();
    let ev = peer.finish();
    let j = run_json(&out);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{j}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        events(&ev, "fault_reset").any(|e| e["node"] == 2),
        "node 2 was not reset: {ev:?}"
    );
}

/// Issue 18, item 2: the start-up race on every run. Both drives had a pre-operational
/// heartbeat queued when the NMT start came; it reaches the bus after the start *and*
/// after each drive's first Operational heartbeat (`LatePreopHeartbeats` in drive402.py:
/// 05, 05, 7F, 7F). CiA 301: a heartbeat reports the state when it was sent, so a 7F
/// within the heartbeat consumer time of the start is no error; the run goes on.
/// `HAPBRAKE_PEER_REPEAT=N` repeats it and prints the count.
#[test]
fn peer_a_preop_heartbeat_queued_before_the_start_arriving_after_operational_is_no_error() {
    let _one = one_at_a_time();
    let Some(py) = python() else { return };
    let repeat: usize = std::env::var("HAPBRAKE_PEER_REPEAT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let mut failed = Vec::new();
    for k in 0..repeat {
        let (peer, pty) = start_drives(&py, &["--late-preop-heartbeat", "1,2"]);
        let out = host(&pty, 1.0, &[PATIENT_DRIVES]).output().unwrap();
        let ev = peer.finish();
        let late: Vec<u64> = events(&ev, "late_preop_heartbeat")
            .filter_map(|e| e["node"].as_u64())
            .collect();
        assert_eq!(late, [1, 2], "the race was not staged: {ev:?}");
        let j = run_json(&out);
        if out.status.code() != Some(0) || j["ticks"] != 1000 {
            failed.push(format!(
                "run {k}: exit {:?}: {}",
                out.status.code(),
                j["error"]
            ));
        }
    }
    println!(
        "start-up race (a 7F after each drive's first 05): {} of {repeat} runs clean",
        repeat - failed.len()
    );
    assert!(failed.is_empty(), "{failed:#?}");
}

/// ... and a drive that really stays pre-operational (its NMT slave never sees the start)
/// is still the fault, at the end of the window: `canopen.heartbeat_timeout_ms` after the
/// start, with the line naming the node and its state.
#[test]
fn peer_a_drive_that_stays_preoperational_is_the_fault() {
    let _one = one_at_a_time();
    let Some(py) = python() else { return };
    let (peer, pty) = start_drives(&py, &["--ignore-start", "2"]);
    let out = host(
        &pty,
        1.0,
        &[PATIENT_DRIVES, "canopen.heartbeat_timeout_ms=300"],
    )
    .output()
    .unwrap();
    let ev = peer.finish();
    let j = run_json(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{j}\n{err}");
    assert!(
        events(&ev, "start_ignored").any(|e| e["node"] == 2),
        "{ev:?}"
    );
    let msg = j["error"].as_str().unwrap_or("");
    assert!(
        msg.contains(
            "device error in configure (DeviceFault): node 2: NMT state PreOperational 300 ms after NMT start (expected Operational)"
        ),
        "{msg}"
    );
    let s = summary(&ev);
    assert_eq!(s[1]["nmt"], "PRE-OPERATIONAL", "{:?}", s[1]);
}

#[test]
fn peer_emcy_warning_is_counted_and_an_error_stops_with_release() {
    let _one = one_at_a_time();
    let Some(py) = python() else { return };
    let (peer, pty) = start_drives(&py, &["--warn", "1@0.3", "--error", "2@1.0"]);
    let out = host(&pty, 10.0, &[PATIENT_DRIVES]).output().unwrap();
    let ev = peer.finish();
    let j = run_json(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{j}\n{err}");
    let msg = j["error"].as_str().unwrap_or("");
    assert!(
        msg.contains("node 2") && msg.contains("EMCY 0x2310"),
        "the error, not the warning, ended the run: {msg}"
    );
    // the warning (0x4210 at 0.3 s) came first and did not end the run
    let warn_t = events(&ev, "emcy")
        .find(|e| e["code"] == 0x4210)
        .and_then(|e| e["t"].as_f64())
        .expect("the warning was sent");
    let err_t = events(&ev, "emcy")
        .find(|e| e["code"] == 0x2310)
        .and_then(|e| e["t"].as_f64())
        .expect("the error was sent");
    assert!(warn_t < err_t);
    assert!(j["ticks"].as_u64().unwrap() > 500, "{j}");
    assert_eq!(j["emcy_warnings"], serde_json::json!([1, 0]), "{j}");
    assert!(
        err.contains(
            "warning: node 1: EMCY 0x4210 (temperature), error register 0x08 [temperature]"
        ),
        "{err}"
    );
    // released on the wire: node 2 is in Fault (torque 0) and node 1 was shut down
    let s = summary(&ev);
    assert_eq!(s[1]["state"], "fault");
    assert_eq!(s[0]["state"], "ready", "{:?}", s[0]);
}

#[test]
fn peer_host_loss_releases_the_brakes_via_0x1016_and_0x6007() {
    let _one = one_at_a_time();
    let Some(py) = python() else { return };
    let repeat: usize = std::env::var("HAPBRAKE_PEER_REPEAT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let mut measured = Vec::new();
    for _ in 0..repeat {
        let (mut peer, pty) = start_drives(&py, &[]);
        // the default consumer timeout (60 ms), and a PDO wait that fits in it (one long
        // wait rather than two short ones: latency, not loss, is what a loaded machine
        // adds on a pty)
        let defaults = [
            "canopen.pdo_timeout_ms=55",
            "canopen.sync_retries=0",
            "canopen.host_heartbeat_timeout_ms=60",
        ];
        let mut child = KillOnDrop(host(&pty, 60.0, &defaults).spawn().unwrap());
        // wait until a drive brakes, from the peer's `state` events and a little time
        peer.line_starting(
            "{\"event\": \"state\", \"node\": 2, \"state\": \"enabled\"",
            Duration::from_secs(30),
        )
        .expect("the drives reached Operation enabled");
        // then until one brakes (a fixed 1.5 s after enabled was, on a busy machine, still
        // before the simulated hand reached the wall: both drives released from 0 ‰), and
        // into the contact, where the wall-following hand keeps pressing
        peer.line_starting("{\"event\": \"braking\"", Duration::from_secs(30))
            .expect("a drive got a braking set-point");
        std::thread::sleep(Duration::from_millis(500));
        child.0.kill().unwrap(); // SIGKILL: no release, no deactivate
        child.0.wait().unwrap();
        let got = peer.line_starting("{\"event\": \"release\"", Duration::from_secs(5));
        let _ = peer.line_starting("{\"event\": \"release\"", Duration::from_secs(2));
        let ev = peer.finish();
        assert!(
            got.is_some(),
            "no drive released after the host died: {ev:?}"
        );
        let rel: Vec<&Value> = events(&ev, "release").collect();
        assert_eq!(rel.len(), 2, "both drives release: {rel:?}");
        for r in &rel {
            assert_eq!(r["permille_after"], 0, "{r}");
            assert_eq!(r["option"], 2, "abort connection option: disable voltage");
        }
        assert!(
            rel.iter()
                .any(|r| r["permille_before"].as_i64().unwrap_or(0) != 0),
            "the host was braking when it died: {rel:?}"
        );
        for r in rel {
            measured.push(r["since_host_frame_ms"].as_f64().unwrap());
        }
    }
    measured.sort_by(f64::total_cmp);
    println!(
        "host loss → torque 0 (ms after the host's last frame, per drive, {} runs): min {:.1}, median {:.1}, max {:.1}",
        repeat,
        measured[0],
        measured[measured.len() / 2],
        measured[measured.len() - 1]
    );
}

#[test]
fn peer_probe_finds_and_judges_the_python_drives() {
    let _one = one_at_a_time();
    let Some(py) = python() else { return };
    let (peer, pty) = start_drives(&py, &[]);
    let out = Command::new(env!("CARGO_BIN_EXE_hapbrake"))
        .args(["probe", "--backend", &format!("slcan:{pty}"), "--json"])
        .args(["--sdo-timeout-ms", "200", "--nodes", "1-4"])
        .output()
        .unwrap();
    let _ = peer.finish();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: Value = serde_json::from_slice(&out.stdout).unwrap();
    let nodes = j["nodes"].as_array().unwrap();
    assert_eq!(nodes.len(), 2, "{j}");
    for n in nodes {
        // 0x1008 from the EDS, uploaded by canopen's SDO server in segments
        assert_eq!(n["name"], "Generic CiA 402 brake drive", "{n}");
        assert_eq!(n["profile"], 402);
        assert_eq!(n["vendor_id"], "0x00000DEF");
        assert_eq!(n["encoder_increments_per_rev"], 16384);
        assert_eq!(n["usable"], true, "{n}");
    }
}

#[test]
fn peer_master_drives_the_emulator() {
    let _one = one_at_a_time();
    let Some(py) = python() else { return };
    let mut emu = KillOnDrop(
        Command::new(env!("CARGO_BIN_EXE_hapbrake"))
            .args([
                "emulate",
                "--protocol",
                "slcan",
                "--pty",
                "--plant",
                "integrator",
                "--fault-after",
                "2000",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let mut first = String::new();
    BufReader::new(emu.0.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    let pty = first.trim().trim_start_matches("pty: ").to_string();
    let eds = eds();
    let mut m = Peer::spawn(
        &py,
        "master402.py",
        &["--pty", &pty, "--eds", &eds, "--fault-node", "2"],
    );
    let result = m.line_starting("{\"ok\"", Duration::from_secs(120));
    let _ = m.finish();
    let result: Value = serde_json::from_str(&result.expect("the master's result")).unwrap();
    assert_eq!(result["ok"], true, "{result}");
    assert_eq!(
        result["nodes"]["1"]["name"],
        "hapbrake emulated CiA 402 brake drive"
    );
    assert_eq!(result["nodes"]["2"]["torque_in_fault"], 0);
    assert_eq!(result["nodes"]["adapter"]["serial"], "HB01", "{result}");
    // python-can 4.6.1 opens with C, S8, an empty line, O (set_bitrate) and O again (its
    // __init__ calls open() after set_bitrate()), and closes with C: by the CAN232 manual
    // the first C (channel closed) and the second O (channel open) are errors (BELL), the
    // rest is accepted; SIGTERM makes the emulator print its counts
    let _ = Command::new("kill")
        .args(["-TERM", &emu.0.id().to_string()])
        .status();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut emu.0.stderr.take().unwrap(), &mut err).unwrap();
    let status = emu.0.wait().unwrap();
    assert!(status.success(), "emulate after SIGTERM: {status:?}: {err}");
    assert!(
        err.contains(", 0 bad frames, 2 adapter errors")
            && err.contains("rejected (BELL, channel state): \"C\" (closed), \"O\" (open)\n"),
        "the emulator's counts: {err}"
    );
}
