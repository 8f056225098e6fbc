//! `SerialDevice<S>` of the knob, spatial and four-brake planar shapes against an
//! independent peer: a board of 1, 3 or 4 brakes in Python's standard library
//! (`tests/peer/board.py`, written from docs/protocol.md, not from hapbrake-hw's codec or
//! board session), on a pseudo-terminal it opens.
//!
//! - the HelloAck's counts per revolution and limits, distinct per brake, are the
//!   `DeviceInfo`'s, in order;
//! - a command of distinct per-brake torques reaches the board as those mN·m (the peer's
//!   summary), brake i's in slot i, clamped to brake i's own limit by the host;
//! - the peer moves each encoder by its brake's torque (mN·m) per command: the host's
//!   velocity of brake i is torque_i · 2π / cpr_i per ms, its angle the sum, its hand torque
//!   the peer's (−1)^i · 100 (i + 1) mN·m, so a slot mix-up either way shows;
//! - the release reaches the board as n zeros; a board of another count is the
//!   `BrakeCount` mismatch, a force-sensing board to a 1- or 3-DOF device `ForceDims`.
//!
//! Without python3 the test prints `SKIPPED: …` and passes.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::Duration;

use hapbrake_core::shape::{Knob, Planar4, Shape, Spatial};
use hapbrake_core::vector::Vector;
use hapbrake_core::{BrakeCommand, Device, DeviceError, ErrorKind, Vec3, Vec4};
use hapbrake_hw::serial::{SerialConfig, SerialDevice, SerialError};
use serde_json::Value;

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/peer/board.py")
}

/// The Python board: the process (killed when dropped), its stdin (closing it asks for
/// the summary), its stdout lines.
struct Board {
    child: Child,
    stdin: Option<ChildStdin>,
    lines: Receiver<String>,
    pty: String,
}

impl Board {
    fn start(counts: &[u32], limits: &[u16], force: bool) -> Option<Board> {
        let join = |v: &[String]| v.join(",");
        let mut cmd = Command::new("python3");
        cmd.arg(script())
            .arg("--brakes")
            .arg(counts.len().to_string())
            .arg("--counts")
            .arg(join(&counts.iter().map(u32::to_string).collect::<Vec<_>>()))
            .arg("--limits")
            .arg(join(&limits.iter().map(u16::to_string).collect::<Vec<_>>()));
        if force {
            cmd.arg("--force");
        }
        let mut child = match cmd
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
        {
            Ok(c) => c,
            Err(e) => {
                println!("SKIPPED: peer_board_shapes: cannot run python3: {e}");
                return None;
            }
        };
        let stdout = child.stdout.take().unwrap();
        let (tx, lines) = channel();
        std::thread::spawn(move || {
            for l in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(l).is_err() {
                    break;
                }
            }
        });
        let pty = lines
            .recv_timeout(Duration::from_secs(20))
            .expect("the peer board prints its pty");
        let stdin = child.stdin.take();
        Some(Board {
            child,
            stdin,
            lines,
            pty,
        })
    }

    /// Close its stdin: the peer's summary of what it received.
    fn summary(mut self) -> Value {
        drop(self.stdin.take());
        let line = self
            .lines
            .recv_timeout(Duration::from_secs(20))
            .expect("the peer's summary");
        serde_json::from_str(&line).unwrap()
    }
}

impl Drop for Board {
    fn drop(&mut self) {
        if let Some(s) = self.stdin.as_mut() {
            let _ = s.flush();
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn cfg() -> SerialConfig {
    SerialConfig {
        reply_timeout: Duration::from_millis(200),
        max_blind: Duration::from_millis(600),
        watchdog_ms: 1000,
        ..SerialConfig::default()
    }
}

/// Drive the peer board of `counts.len()` brakes as a `SerialDevice<S>` with `torque`
/// (N·m) for 20 ticks; `want_mnm` is what must reach it (clamped to `limits`).
fn drive<S: Shape>(counts: &[u32], limits: &[u16], torque: S::Joint, want_mnm: &[i64]) -> bool {
    let Some(board) = Board::start(counts, limits, false) else {
        return false;
    };
    let mut dev = SerialDevice::<S>::open(&board.pty, cfg()).unwrap();
    let info = dev.configure().unwrap();
    assert_eq!(usize::from(info.brakes), S::BRAKES);
    assert_eq!(info.counts(), counts);
    let lim: Vec<f32> = limits.iter().map(|&l| f32::from(l) * 1e-3).collect();
    assert_eq!(info.limits(), &lim[..]);
    assert!(info.sensors.hand_torque && !info.sensors.hand_force);
    dev.activate().unwrap();
    let mut last = None;
    for _ in 0..20 {
        last = Some(dev.read().unwrap());
        dev.write(&BrakeCommand::new(torque)).unwrap();
    }
    let s = dev.read().unwrap();
    let prev = last.unwrap();
    for (i, (&w, &c)) in want_mnm.iter().zip(counts).enumerate() {
        let per_count = std::f32::consts::TAU / c as f32;
        let v = w as f32 * per_count / 1e-3;
        assert!(
            (s.qdot.get(i) - v).abs() <= 1e-4 * v.abs(),
            "brake {i}: {:?} want {v}",
            s.qdot
        );
        let dq = (s.q.get(i) - prev.q.get(i)) / per_count;
        assert!((dq - w as f32).abs() < 1e-2, "brake {i}: {dq} counts");
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        let ht = s.hand_torque.unwrap().get(i);
        assert!(
            (ht - sign * 0.1 * (i as f32 + 1.0)).abs() < 1e-6,
            "brake {i}: {ht}"
        );
    }
    assert_eq!(s.hand_force, None);
    dev.deactivate().unwrap();
    let sum = board.summary();
    println!("{} brake(s): {sum}", S::BRAKES);
    assert_eq!(sum["bad_frames"], 0);
    let got: Vec<i64> = sum["last_enabled"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_i64().unwrap())
        .collect();
    assert_eq!(got, want_mnm, "the torques that reached the board");
    assert_eq!(sum["last"]["flags"], 0, "the release is the last command");
    assert_eq!(
        sum["last"]["torque"],
        Value::from(vec![0; S::BRAKES]),
        "the release's torques"
    );
    true
}

/// The configure error of a `SerialDevice<S>` against the peer board.
fn refused<S: Shape>(counts: &[u32], limits: &[u16], force: bool) -> Option<SerialError> {
    let board = Board::start(counts, limits, force)?;
    let mut dev = SerialDevice::<S>::open(&board.pty, cfg()).unwrap();
    let e = dev.configure().unwrap_err();
    dev.deactivate().unwrap();
    let sum = board.summary();
    assert_eq!(
        sum["last_enabled"],
        Value::Null,
        "no braking command: {sum}"
    );
    Some(e)
}

#[test]
fn every_shape_drives_an_independent_board_of_its_count() {
    if !drive::<Knob>(&[2048], &[400], -0.25, &[-250]) {
        return;
    }
    drive::<Knob>(&[2048], &[400], 1.5, &[400]);
    drive::<Spatial>(
        &[4096, 8192, 2048],
        &[1000, 565, 300],
        Vec3::new(0.2, -0.4, 0.9),
        &[200, -400, 300],
    );
    drive::<Planar4>(
        &[4096, 4096, 1024, 2048],
        &[500, 600, 700, 800],
        Vec4::new(0.1, -0.2, 0.3, -0.9),
        &[100, -200, 300, -800],
    );
}

#[test]
fn an_independent_board_of_another_count_or_a_force_sensor_is_refused() {
    let Some(e) = refused::<Knob>(&[4096, 4096, 4096], &[500, 500, 500], false) else {
        return;
    };
    assert_eq!(e.kind(), ErrorKind::Mismatch);
    assert!(
        e.to_string().starts_with(
            "the board has 3 brake(s) (its HelloAck, protocol 2.0), the host drives 1"
        ),
        "{e}"
    );
    let e = refused::<Spatial>(&[4096], &[500], false).unwrap();
    assert!(e.to_string().starts_with("the board has 1 brake(s)"), "{e}");
    for e in [
        refused::<Knob>(&[4096], &[500], true).unwrap(),
        refused::<Spatial>(&[4096; 3], &[500; 3], true).unwrap(),
    ] {
        assert!(matches!(e, SerialError::ForceDims { .. }), "{e:?}");
        assert_eq!(e.kind(), ErrorKind::Mismatch);
    }
}
