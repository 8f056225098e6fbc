//! The fault matrix: every fault a user's device can meet, as an automated test of the
//! real `hapbrake run` binary against the device emulator on a pseudo-terminal.
//!
//! The emulator (`hapbrake_emu`, the logic of `hapbrake emulate`, in its pty harness)
//! runs in a thread of this test on the master side of a pty pair; the binary opens the
//! slave (`--backend serial:/dev/pts/N` or `slcan:/dev/pts/N`), exactly as it opens a USB
//! adapter. Faults come from the emulator's fault injector (`Faults`: stop, fault,
//! stale), from a [`Plant`] wrapper (an impossible encoder jump) or from a [`Tamper`] on
//! the link (a burst of corrupt frames, one late frame, a cut cable, lost heartbeats, a
//! drive that leaves Operation enabled). A NaN cannot cross either wire (both carry integers), so
//! that row drives the CLI's own `run::drive` in-process with a device that returns NaN.
//!
//! Every row asserts, where the fault allows it:
//! - **release**: the brakes were braking before the fault, and the last command on the
//!   wire (the emulator's `--record` file) is the release (serial: enable = 0, zero
//!   torque; CANopen: zero target torque on both nodes);
//! - **message**: exactly one `hapbrake: error: …` line on stderr naming the cause (no
//!   panic, no backtrace, no Debug dump);
//! - **exit code**: the distinct code of the cause (3 device, 4 safety fault, 5 signal, 1
//!   log I/O);
//! - **detection**: the fault is seen within a bounded number of ticks of its injection;
//! - **log**: the CSV holds every sample up to the fault (rows + `log_dropped` =
//!   `ticks` of the `--json` summary; the last row's `t` within a few ms of the end).
//!
//! Index (fault → test):
//! - device disconnect mid-run → `disconnect_mid_run_is_a_device_error` (the link cut),
//!   `emulator_process_killed_mid_run_is_a_device_error` (`hapbrake emulate` killed)
//! - a burst of corrupt frames → `corrupt_burst_is_a_device_error_naming_the_bad_frame`
//!   (a single corrupt frame is recovered: `single_corrupt_frame_is_recovered_by_a_resend`)
//! - a frame arriving late → `late_frame_beyond_the_timeout_is_a_device_error`
//! - a stale encoder → `stale_encoder_is_a_device_error`
//! - an impossible jump in a sensor → `encoder_jump_is_a_safety_fault`
//! - a NaN in a sensor → `nan_sensor_is_a_safety_fault`
//! - the board reports a fault → `board_fault_is_a_device_error`
//! - the board answers the handshake with a HelloAck that breaks the protocol (a bad
//!   field; another major version and length) → `a_bad_hello_ack_is_named_not_silence`
//! - the board has another brake count than the configuration (a valid 2.0 HelloAck of
//!   three brakes) → `a_board_of_another_brake_count_is_refused_naming_the_key` (exit 2)
//! - the board answers command N with seq N − 1 (a firmware off-by-one), from the first
//!   command and from command 300 → `a_board_one_seq_behind_is_named_and_released`
//! - CANopen: EMCY → `canopen_emcy_is_a_device_error`; leaves Operation enabled →
//!   `canopen_drive_leaving_operation_enabled_is_a_device_error`; heartbeat stops →
//!   `canopen_heartbeat_loss_is_a_device_error`; node silent → `canopen_silent_node_is_a_device_error`;
//!   stale encoder → `canopen_stale_encoder_is_a_device_error`
//! - SocketCAN → `socketcan_row_on_vcan0` (ignored unless `--features vcan`)
//! - N consecutive missed deadlines → `consecutive_missed_deadlines_are_a_safety_fault`
//! - SIGINT, SIGTERM → `sigint_releases_and_exits_5`, `sigterm_releases_and_exits_5`
//! - the host dies (SIGKILL) → `host_killed_the_board_watchdog_releases`
//! - the passivity guard in release mode → `passivity_guard_release_is_a_safety_fault`
//! - a full disk for the log → `full_disk_for_the_log_is_reported`
//! - a singular arm configuration → `singular_configuration_is_a_safety_fault`,
//!   `singular_configuration_on_the_sim_backend_via_set`
//! - leaving the workspace → `leaving_the_workspace_is_a_safety_fault`
//!
//! The rows run one at a time (a lock), each bounded by a timeout that kills the child, so
//! a hung binary fails the test instead of hanging CI.

use crate::support::{
    damage, feedback_seq, one_at_a_time, pass, run_cmd, sim_plant, start_emu, start_emu_with,
    temp_dir, Act, Bounded, Emu, Faults, HelloAckFault, Outcome, Plant, PlantSample, Protocol,
    Tamper,
};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------------------
// The log and the record.

pub(crate) struct LogRow {
    pub t: f64,
    /// `tau1/2`: the torque written (hardware) or acting (the simulated device).
    pub tau: [f64; 2],
    /// `tau_cmd1/2`: the torque commanded, 0 on a tick that released the brakes.
    pub tau_cmd: [f64; 2],
}

pub(crate) fn read_log(path: &Path) -> Vec<LogRow> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let (t, t1, t2) = (col("t"), col("tau1"), col("tau2"));
    let (c1, c2) = (col("tau_cmd1"), col("tau_cmd2"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |i: usize| {
                f.get(i)
                    .and_then(|s| s.parse::<f64>().ok())
                    .unwrap_or(f64::NAN)
            };
            LogRow {
                t: num(t),
                tau: [num(t1), num(t2)],
                tau_cmd: [num(c1), num(c2)],
            }
        })
        .collect()
}

/// Whether the faulting tick has a sample: a tick whose `read` failed has no sensors to
/// log (the loop counts it in `ticks` and releases), every other tick is logged.
#[derive(Clone, Copy, PartialEq)]
pub(crate) enum Last {
    Logged,
    ReadFailed,
}

/// Every sample up to the fault is in the log, the last one at the end of the run.
pub(crate) fn assert_log_complete(o: &Outcome, log: &Path, last_tick: Last) -> Vec<LogRow> {
    let rows = read_log(log);
    let dropped = o.json["log_dropped"].as_u64().expect("log_dropped");
    let expect = match last_tick {
        Last::Logged => o.ticks(),
        Last::ReadFailed => o.ticks() - 1,
    };
    assert_eq!(
        rows.len() as u64 + dropped,
        expect,
        "log rows + dropped vs ticks ({})",
        o.json
    );
    assert_eq!(dropped, 0, "no sample dropped in a short run");
    assert_eq!(o.json["log_written"], expect, "{}", o.json);
    assert_log_is_its_summary(o, log);
    if let (Some(last), true) = (rows.last(), o.json["backend"] == "sim") {
        // the simulated device's log is in simulated time: tick k at k·T (T the
        // controller's f32 period), whatever the wall clock did
        let expect_t = (rows.len() as f64 - 1.0) * f64::from(1e-3f32);
        assert!(
            (last.t - expect_t).abs() < 1e-9,
            "last row t = {} s, (rows − 1)·T = {expect_t} s",
            last.t
        );
    } else if let Some(last) = rows.last() {
        let elapsed = o.json["elapsed_s"].as_f64().expect("elapsed_s");
        // a failed read ends after the driver's timeouts (2 attempts × 250 ms here); a
        // host stall inside a wait gives it a fresh window (hapbrake_hw::wait), so on a
        // busy machine up to twice that (measured: 1.00 s at load 6)
        let slack = match last_tick {
            Last::Logged => 0.2,
            Last::ReadFailed => 0.2 + 4.0 * 0.25,
        };
        assert!(
            last.t <= elapsed + 1e-6 && elapsed - last.t < slack,
            "last row t = {} s, run ended at {elapsed} s",
            last.t
        );
        let period = 1e-3;
        let expect_t = (rows.len() as f64 - 1.0) * period;
        assert!(
            last.t + 1e-9 >= expect_t,
            "last row t = {} s < (ticks − 1)·T = {expect_t} s",
            last.t
        );
    }
    rows
}

/// What every row checks of the log, whatever else it does: `log_written` in the summary
/// is the number of whole rows in the file, and the file ends at a whole row (issue 13,
/// item 5).
pub(crate) fn assert_log_is_its_summary(o: &Outcome, log: &Path) {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let written = o.json["log_written"].as_u64().expect("log_written");
    if text.is_empty() {
        assert_eq!(written, 0, "an empty log: {}", o.json);
        return;
    }
    assert!(
        text.ends_with('\n'),
        "the log ends in a partial row: …{:?}",
        &text[text.len().saturating_sub(80)..]
    );
    let lines: Vec<&str> = text.lines().collect();
    let cols = lines[0].split(',').count();
    assert!(
        lines.iter().all(|l| l.split(',').count() == cols),
        "every row whole"
    );
    assert_eq!(
        lines.len() as u64 - 1,
        written,
        "rows in the file vs log_written ({})",
        o.json
    );
}

#[derive(Clone, Copy, Debug)]
pub(crate) enum Rec {
    Serial { enable: bool, torque: [i32; 2] },
    Can { node: u8, target: i32 },
}

pub(crate) fn read_record(path: &Path) -> Vec<Rec> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let mut lines = text.lines();
    let header = lines.next().unwrap_or("");
    let serial = header.starts_with("t_us,seq,enable");
    lines
        .filter_map(|l| {
            let f: Vec<i64> = l.split(',').filter_map(|x| x.parse().ok()).collect();
            if serial && f.len() == 5 {
                Some(Rec::Serial {
                    enable: f[2] != 0,
                    torque: [f[3] as i32, f[4] as i32],
                })
            } else if !serial && f.len() == 4 {
                Some(Rec::Can {
                    node: f[1] as u8,
                    target: f[3] as i32,
                })
            } else {
                None
            }
        })
        .collect()
}

/// The brakes were braking before the fault, and the last command on the wire releases.
pub(crate) fn assert_released_on_the_wire(record: &Path) {
    let r = read_record(record);
    assert!(!r.is_empty(), "nothing recorded in {}", record.display());
    let braking = r.iter().any(|c| match c {
        Rec::Serial { enable, torque } => *enable && *torque != [0, 0],
        Rec::Can { target, .. } => *target != 0,
    });
    assert!(
        braking,
        "the brakes never braked before the fault: vacuous row"
    );
    match r.last() {
        Some(Rec::Serial { enable, torque }) => {
            assert!(
                !enable && *torque == [0, 0],
                "last serial command is not the release: enable {enable}, torque {torque:?}"
            );
        }
        Some(Rec::Can { .. }) => {
            for node in [1u8, 2] {
                let last = r.iter().rev().find_map(|c| match c {
                    Rec::Can { node: n, target } if *n == node => Some(*target),
                    _ => None,
                });
                assert_eq!(last, Some(0), "last target torque of node {node}");
            }
        }
        None => unreachable!(),
    }
}

/// The command index (1-based) of the first command in the record after which only
/// releases follow: when the host released the brakes.
pub(crate) fn release_index(record: &Path) -> usize {
    let r = read_record(record);
    let last_braking = r
        .iter()
        .rposition(|c| match c {
            Rec::Serial { enable, torque } => *enable && *torque != [0, 0],
            Rec::Can { target, .. } => *target != 0,
        })
        .unwrap_or(0);
    last_braking + 2
}

/// A loaded test machine stalls threads for up to ≈ 100 ms (seen here with four
/// compilers running): the rows tolerate missed deadlines (except the deadline row) and
/// give the drivers 250 ms to answer, so that only the injected fault ends a run.
pub(crate) const TOLERANT: &str = "loop.max_consecutive_misses=1000000";
pub(crate) const SERIAL_TIMEOUT: &str = "serial.reply_timeout_ms=250";
/// With 2 × 250 ms of attempts the blind bound and the board's watchdog must allow them
/// (`serial.max_blind_ms` ≥ 1 tick + 500 ms ≤ `serial.watchdog_ms`; the lockstep
/// emulator's watchdog counts commands, so it does not trip on a stalled test machine).
pub(crate) const SERIAL_BLIND: &str = "serial.max_blind_ms=600";
pub(crate) const SERIAL_WATCHDOG: &str = "serial.watchdog_ms=1000";
pub(crate) const PDO_TIMEOUT: &str = "canopen.pdo_timeout_ms=250";
/// ... and for CANopen the drives' consumer of the host heartbeat must outlast them.
pub(crate) const HOST_HEARTBEAT: &str = "canopen.host_heartbeat_timeout_ms=1000";

/// The serial timeouts of a loaded test machine, consistent with the blind bound. With
/// `HAPBRAKE_TEST_LEGACY` set (running the rows against a build from before the blind
/// bound, `HAPBRAKE_TEST_BIN`) only the reply timeout, which that build knows.
pub(crate) fn slow_serial(cmd: &mut std::process::Command) {
    if std::env::var_os("HAPBRAKE_TEST_LEGACY").is_some() {
        cmd.args(["--set", SERIAL_TIMEOUT]);
        return;
    }
    for s in [SERIAL_TIMEOUT, SERIAL_BLIND, SERIAL_WATCHDOG] {
        cmd.args(["--set", s]);
    }
}
pub(crate) const HEARTBEAT_TIMEOUT: &str = "canopen.heartbeat_timeout_ms=2000";

/// The fault tick reported in the message, `… at tick N; …`.
pub(crate) fn fault_tick(msg: &str) -> u64 {
    msg.split(" at tick ")
        .nth(1)
        .and_then(|s| s.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no `at tick N` in: {msg}"))
}

/// The checks every fault row makes, in order: the exit code and `exit_reason`
/// (`expect`), exactly one error line, the fault detected at a tick in `ticks` (the
/// message's `at tick N`), a complete log ending as `last`, and the release as the last
/// command on the wire. The message and the log, for the row's own checks.
pub(crate) fn row<'a>(
    o: &'a Outcome,
    log: &Path,
    emu: &Emu,
    expect: (i32, &str),
    ticks: Option<std::ops::RangeInclusive<u64>>,
    last: Last,
) -> (&'a str, Vec<LogRow>) {
    o.expect(expect.0, expect.1);
    let msg = o.error_line();
    if let Some(t) = ticks {
        let tick = fault_tick(msg);
        assert!(
            t.contains(&tick),
            "detected at tick {tick}, expected {t:?}: {msg}"
        );
    }
    let rows = assert_log_complete(o, log, last);
    assert_released_on_the_wire(&emu.record);
    (msg, rows)
}

/// Serial-link row: the emulator with `faults`/`plant`/`tamper`, the binary for at most
/// `duration_s`; returns the outcome, the log path and the emulator.
pub(crate) fn serial_row(
    name: &str,
    faults: Faults,
    plant: Box<dyn Plant>,
    tamper: Tamper,
    duration_s: f64,
    sets: &[&str],
) -> (Outcome, PathBuf, Emu) {
    let emu = start_emu(Protocol::Serial, faults, plant, tamper);
    let log = emu.dir().join(format!("{name}.csv"));
    let mut cmd = run_cmd(&emu.backend(), &log, duration_s);
    slow_serial(&mut cmd);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let o = Bounded::spawn(cmd, name).wait(Duration::from_secs(20));
    (o, log, emu)
}

// ---------------------------------------------------------------------------------------
// The rows: serial board.

#[test]
fn disconnect_mid_run_is_a_device_error() {
    let _one = one_at_a_time();
    // the cable is pulled before the feedback of seq 400: the emulator's port is gone,
    // the host's reads fail
    let cut_at = 400;
    let (o, log, emu) = serial_row(
        "disconnect",
        Faults::default(),
        sim_plant(|_| {}),
        Box::new(move |_, b| match feedback_seq(b) {
            Some(seq) if seq >= cut_at => Act::Cut,
            _ => Act::Pass,
        }),
        10.0,
        &[TOLERANT],
    );
    o.expect(3, "device_error");
    let msg = o.error_line();
    assert!(
        msg.contains(&emu.path) && msg.contains("brakes released"),
        "{msg}"
    );
    // The hang-up is seen at the next read (no waiting for the reply timeout).
    assert!(
        msg.contains("Disconnected") && msg.contains("unplugged"),
        "names the cause and what to do: {msg}"
    );
    assert!(!msg.contains("deactivate also failed"), "no noise: {msg}");
    let elapsed = o.json["elapsed_s"].as_f64().unwrap();
    assert!(
        elapsed < 0.398 + 0.2,
        "ended {elapsed} s into the run: no timeout wait"
    );
    let tick = fault_tick(msg);
    // seq 400 is read at tick 398
    assert!(
        (u64::from(cut_at) - 3..=u64::from(cut_at)).contains(&tick),
        "detected at tick {tick}, cut after reply {cut_at}"
    );
    assert_log_complete(&o, &log, Last::ReadFailed);
    // The host cannot reach a board whose cable is gone; the board's watchdog releases
    // (tests/integration/hil_serial.rs `watchdog_releases_the_brakes_when_commands_stop`).
    // What the wire carried before the cut was braking:
    let r = read_record(&emu.record);
    assert!(r
        .iter()
        .any(|c| matches!(c, Rec::Serial { enable: true, torque } if *torque != [0, 0])));
    assert!(emu.join().is_err(), "the emulator's port was cut");
}

/// Both sides as processes: `hapbrake emulate --pty` (which prints its pty path on its
/// first stdout line) and `hapbrake run` against it; the emulator process is killed
/// mid-run.
#[test]
fn emulator_process_killed_mid_run_is_a_device_error() {
    let _one = one_at_a_time();
    let dir = temp_dir("emu-proc");
    let record = dir.path().join("record.csv");
    let rec = record.to_str().expect("utf-8 path");
    let (mut emu, path) =
        crate::support::emulate_process(&["--protocol", "serial", "--lockstep", "--record", rec]);
    let log = dir.path().join("run.csv");
    let mut cmd = run_cmd(&format!("serial:{path}"), &log, 30.0);
    cmd.args(["--set", TOLERANT]);
    slow_serial(&mut cmd);
    let mut run = Bounded::spawn(cmd, "emu-proc");
    // wait for braking (the default hand reaches the wall after ≈ 0.5 s)
    let t0 = Instant::now();
    while !read_record(&record)
        .iter()
        .skip(300)
        .any(|c| matches!(c, Rec::Serial { enable: true, torque } if *torque != [0, 0]))
    {
        assert!(t0.elapsed() < Duration::from_secs(15), "never braked");
        if run.exited() {
            panic!(
                "hapbrake run ended early: {:?}",
                run.wait(Duration::from_secs(1))
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let killed = Instant::now();
    emu.0.kill().expect("kill the emulator");
    let _ = emu.0.wait();
    let o = run.wait(Duration::from_secs(10));
    assert!(
        killed.elapsed() < Duration::from_secs(2),
        "took {:?}",
        killed.elapsed()
    );
    o.expect(3, "device_error");
    let msg = o.error_line();
    assert!(
        msg.contains(&path) && msg.contains("Disconnected") && msg.contains("unplugged"),
        "{msg}"
    );
    assert_log_complete(&o, &log, Last::ReadFailed);
}

#[test]
fn corrupt_burst_is_a_device_error_naming_the_bad_frame() {
    let _one = one_at_a_time();
    // the feedbacks of seq 300 and 301 damaged: the resend (seq 301) is damaged too (the
    // release's answers that follow get through and confirm it)
    let (o, log, emu) = serial_row(
        "corrupt-burst",
        Faults::default(),
        sim_plant(|_| {}),
        Box::new(|_, b| {
            if feedback_seq(b).is_some_and(|s| (300..302).contains(&s)) {
                damage(b);
            }
            Act::Pass
        }),
        10.0,
        &[TOLERANT],
    );
    let (msg, _) = row(
        &o,
        &log,
        &emu,
        (3, "device_error"),
        Some(296..=300),
        Last::ReadFailed,
    );
    assert!(
        msg.contains("Timeout") && msg.contains("brakes released"),
        "{msg}"
    );
    assert!(msg.contains("bad frame"), "names the bad frame: {msg}");
}

#[test]
fn single_corrupt_frame_is_recovered_by_a_resend() {
    let _one = one_at_a_time();
    let (o, log, emu) = serial_row(
        "corrupt-one",
        Faults::default(),
        sim_plant(|_| {}),
        Box::new(|_, b| {
            if feedback_seq(b) == Some(300) {
                damage(b);
            }
            Act::Pass
        }),
        0.6,
        &[TOLERANT],
    );
    o.expect(0, "completed");
    assert_eq!(o.ticks(), 600);
    // the default passivity guard watched the correct controller and saw nothing
    let g = &o.json["passivity"];
    assert_eq!(g["mode"], "monitor", "{}", o.json);
    assert_eq!(g["positive_work_ticks"], 0, "{g}");
    assert_eq!(g["tripped"], false, "{g}");
    assert_log_complete(&o, &log, Last::Logged);
    // the run ends with the release too
    assert_released_on_the_wire(&emu.record);
    assert!(
        read_record(&emu.record).len() > 600,
        "the resend is on the wire"
    );
}

#[test]
fn late_frame_beyond_the_timeout_is_a_device_error() {
    let _one = one_at_a_time();
    // the feedback of seq 300 arrives 600 ms late: longer than 2 attempts × 250 ms
    let (o, log, emu) = serial_row(
        "late",
        Faults::default(),
        sim_plant(|_| {}),
        Box::new(|_, b| {
            if feedback_seq(b) == Some(300) {
                Act::Delay(Duration::from_millis(600))
            } else {
                Act::Pass
            }
        }),
        10.0,
        &[TOLERANT],
    );
    let (msg, _) = row(
        &o,
        &log,
        &emu,
        (3, "device_error"),
        Some(297..=302),
        Last::ReadFailed,
    );
    assert!(
        msg.contains("Timeout") && msg.to_lowercase().contains("no feedback from the board"),
        "{msg}"
    );
    // the late frame of seq 300 reaches the host after it resent: either hint is right
    // (nothing came: check the cable; old frames came: the board runs behind), and both
    // name the setting that a merely slow board needs
    assert!(
        (msg.contains("check the cable") || msg.contains("runs behind"))
            && msg.contains("serial.reply_timeout_ms"),
        "what to do: {msg}"
    );
}

#[test]
fn stale_encoder_is_a_device_error() {
    let _one = one_at_a_time();
    let (o, log, emu) = serial_row(
        "stale",
        Faults {
            stale_encoder_after: Some(300),
            ..Faults::default()
        },
        sim_plant(|_| {}),
        pass(),
        10.0,
        &[TOLERANT],
    );
    // frozen from command 301 (read at tick 300), three stale ticks tolerated
    let (msg, _) = row(
        &o,
        &log,
        &emu,
        (3, "device_error"),
        Some(300..=304),
        Last::ReadFailed,
    );
    assert!(
        msg.contains("stale sample") && msg.contains("Sensor"),
        "{msg}"
    );
    assert!(msg.contains("check the encoder"), "what to do: {msg}");
}

#[test]
fn board_fault_is_a_device_error() {
    let _one = one_at_a_time();
    let (o, log, emu) = serial_row(
        "board-fault",
        Faults {
            fault_after: Some(300),
            ..Faults::default()
        },
        sim_plant(|_| {}),
        pass(),
        10.0,
        &[TOLERANT],
    );
    let (msg, _) = row(
        &o,
        &log,
        &emu,
        (3, "device_error"),
        Some(297..=301),
        Last::ReadFailed,
    );
    assert!(
        msg.contains("board fault") && msg.contains("over-current"),
        "{msg}"
    );
    assert_eq!(
        msg.matches("brakes released").count(),
        1,
        "said once: {msg}"
    );
}

/// The last command on the wire releases (for the rows whose fault comes before any
/// braking: the handshake, activate).
fn assert_last_command_releases(record: &Path) {
    match read_record(record).last() {
        Some(Rec::Serial { enable, torque }) => {
            assert!(!enable && *torque == [0, 0], "{enable} {torque:?}")
        }
        other => panic!("no release recorded: {other:?}"),
    }
}

/// `msg` with the number after `the latest ` replaced by `N` (a time measured in the run).
fn mask_latest(msg: &str) -> String {
    match msg.split_once("the latest ") {
        Some((a, b)) => format!(
            "{a}the latest N{}",
            b.trim_start_matches(|c: char| c.is_ascii_digit())
        ),
        None => msg.to_string(),
    }
}

/// Issue 18 item 3: a HelloAck in a valid frame whose content breaks the protocol used to
/// be "the board did not answer the handshake: check the cable …". It answered: the line
/// says what was wrong with the answer and which versions to check.
#[test]
fn a_bad_hello_ack_is_named_not_silence() {
    let _one = one_at_a_time();
    for (fault, what) in [
        (
            HelloAckFault::BadBrakes,
            "the board answered the handshake (seq 1), but its HelloAck is invalid: bad value 0 (0x0) in field `hello_ack.brakes`; it says protocol 2.0, as this host (2.0), so its firmware does not build HelloAck as docs/protocol.md says: check the board's firmware version",
        ),
        (
            HelloAckFault::Protocol3,
            "the board answered the handshake (seq 1) with a HelloAck of protocol 3.0, this host speaks 2.0 and 1.0 (bad value 768 (0x300) in field `hello_ack.protocol_version`): update the board's firmware or hapbrake (docs/protocol.md)",
        ),
    ] {
        let (o, log, emu) = serial_row(
            "bad-hello-ack",
            Faults {
                hello_ack: Some(fault),
                ..Faults::default()
            },
            sim_plant(|_| {}),
            pass(),
            1.0,
            &[TOLERANT],
        );
        o.expect(3, "device_error");
        assert_eq!(
            o.error_line(),
            format!(
                "{}: device error in configure (Incompatible): {what}; brakes released",
                emu.backend()
            ),
            "{fault:?}"
        );
        assert_eq!(o.ticks(), 0);
        assert_log_is_its_summary(&o, &log);
        assert_last_command_releases(&emu.record);
    }
}

/// Issue 19 item 6: a board of three brakes (a valid protocol 2.0 HelloAck) behind a
/// configuration of two is not a device error but the configuration's: one line naming
/// both counts, the key (`brakes`) and the fix, exit 2, before any braking.
#[test]
fn a_board_of_another_brake_count_is_refused_naming_the_key() {
    let _one = one_at_a_time();
    let (o, log, emu) = serial_row(
        "three-brakes",
        Faults {
            hello_ack: Some(HelloAckFault::ThreeBrakes),
            ..Faults::default()
        },
        sim_plant(|_| {}),
        pass(),
        1.0,
        &[TOLERANT],
    );
    o.expect(2, "incompatible_device");
    assert_eq!(
        o.error_line(),
        format!(
            "{}: the device does not match the configuration: the board has 3 brake(s) (its HelloAck, protocol 2.0), the host drives 2 (`brakes`: one per entry of the configuration's [brakes] torque_limit and gain, or per [[brake]] table of a --device description): connect the 2-brake board, build the board's firmware for 2 brakes (HAPBRAKE_BRAKES=2, docs/board.md), or describe the board's device and run it with --device FILE (docs/devices.md)",
            emu.backend()
        )
    );
    assert_eq!(o.ticks(), 0);
    assert_log_is_its_summary(&o, &log);
    assert!(
        read_record(&emu.record)
            .iter()
            .all(|r| matches!(r, Rec::Serial { enable: false, .. })),
        "no braking command reached the board"
    );
}

/// Issue 18 item 3: a board whose feedback to command N carries seq N − 1 used to end with
/// "the release was not confirmed … the brake may still be engaged" (from the first
/// command) or "no feedback … check the cable". The line says what happened; the
/// board's answer to the release (seq one behind, ENABLED clear) confirms it; exit 3.
#[test]
fn a_board_one_seq_behind_is_named_and_released() {
    let _one = one_at_a_time();
    let hint = "fix or update the board's firmware: a feedback must carry the seq of the command it answers (docs/protocol.md, Feedback)";
    let what = |seq: u32| {
        format!(
            "feedback for seq {} to command {seq}: the board answers the wrong command (the feedback to each of the last 2 command(s) carried the seq of the command before it, the latest N µs after its command: a firmware off-by-one in the seq echo)",
            seq - 1
        )
    };
    // from the first command: activate's release (seq 2, after the Hello's 1) is answered
    // as seq 1, its resend (seq 3) as seq 2
    let (o, log, emu) = serial_row(
        "seq-behind-0",
        Faults {
            seq_behind_after: Some(0),
            ..Faults::default()
        },
        sim_plant(|_| {}),
        pass(),
        1.0,
        &[TOLERANT],
    );
    o.expect(3, "device_error");
    let msg = o.error_line();
    assert_eq!(
        mask_latest(msg),
        format!(
            "{}: device error in activate (Protocol): {}; brakes released; {hint}",
            emu.backend(),
            what(3)
        )
    );
    assert!(
        !msg.contains("not confirmed") && !msg.contains("cable"),
        "{msg}"
    );
    assert_eq!(o.ticks(), 0);
    assert_log_is_its_summary(&o, &log);
    assert_last_command_releases(&emu.record);
    // from command 300, while braking: command 300 (seq 301), read at tick 299, is
    // answered as seq 300 and its resend (seq 302) as seq 301
    let (o, log, emu) = serial_row(
        "seq-behind-300",
        Faults {
            seq_behind_after: Some(299),
            ..Faults::default()
        },
        sim_plant(|_| {}),
        pass(),
        10.0,
        &[TOLERANT],
    );
    let (msg, _) = row(&o, &log, &emu, (3, "device_error"), None, Last::ReadFailed);
    assert_eq!(
        mask_latest(msg),
        format!(
            "{}: device error in read (Protocol): {} at tick {}; brakes released; {hint}",
            emu.backend(),
            what(302),
            o.ticks()
        )
    );
    assert_eq!(fault_tick(msg), 299, "{msg}");
}

/// A plant whose encoder 1 jumps by `jump` counts from step `at` on (a slipping encoder
/// disc, a glitch in the counter).
struct JumpPlant {
    inner: Box<dyn Plant>,
    at: u64,
    steps: u64,
    jump: i32,
}

impl Plant for JumpPlant {
    fn counts_per_rev(&self) -> [u32; 2] {
        self.inner.counts_per_rev()
    }
    fn torque_limit(&self) -> [f32; 2] {
        self.inner.torque_limit()
    }
    fn sensors(&self) -> (bool, bool) {
        self.inner.sensors()
    }
    fn step(&mut self, t: [f32; 2], dt: f64) -> PlantSample {
        self.steps += 1;
        let mut s = self.inner.step(t, dt);
        if self.steps >= self.at {
            s.counts[0] = s.counts[0].wrapping_add(self.jump);
        }
        s
    }
}

#[test]
fn encoder_jump_is_a_safety_fault() {
    let _one = one_at_a_time();
    // 4096 counts of 16384 = 1.57 rad in one tick (limit loop.max_q_jump_rad = 0.5)
    let plant = Box::new(JumpPlant {
        inner: sim_plant(|_| {}),
        at: 300,
        steps: 0,
        jump: 4096,
    });
    let (o, log, emu) = serial_row("jump", Faults::default(), plant, pass(), 10.0, &[TOLERANT]);
    // The angle jump implies an impossible shaft speed too: whichever check sees it
    // first names it (the speed check runs first).
    assert_eq!(o.code, Some(4), "{}", o.stderr);
    let reason = o.json["exit_reason"].as_str().unwrap_or("");
    assert!(
        reason == "sensor_jump" || reason == "sensor_speed",
        "{reason}"
    );
    let msg = o.error_line();
    assert!(
        (msg.contains("q1 jumped by") && msg.contains("max_q_jump_rad"))
            || (msg.contains("qdot1") && msg.contains("max_qdot_rad_s")),
        "{msg}"
    );
    let tick = fault_tick(msg);
    // step 300 answers command 300, read at tick 299: the same tick
    assert!((298..=300).contains(&tick), "detected at tick {tick}");
    let rows = assert_log_complete(&o, &log, Last::Logged);
    // the faulting tick is logged with the release as the torque written
    let last = rows.last().expect("rows");
    assert_eq!(last.tau, [0.0, 0.0], "the faulting tick wrote the release");
    assert_released_on_the_wire(&emu.record);
    // the release went out on the faulting tick itself: no braking command after it
    assert!(release_index(&emu.record) <= tick as usize + 3);
}

#[test]
fn consecutive_missed_deadlines_are_a_safety_fault() {
    let _one = one_at_a_time();
    // From seq 300 on every answer takes 3 ms: every tick ends after its deadline (but
    // within the reply timeout), the loop falls behind by 2 ms a tick, and the N-th
    // consecutive miss (loop.max_consecutive_misses = 200) ends the run at tick ≈ 497.
    // A loaded machine may stall the loop for ≥ 200 ms on its own before that: that is
    // the same fault, found earlier, and it is accepted (and said). Only a stall before
    // the brakes were braking is run again, so that the release check is not vacuous.
    const N: u64 = 200;
    for attempt in 1..=3 {
        let (o, log, emu) = serial_row(
            "deadlines",
            Faults::default(),
            sim_plant(|_| {}),
            Box::new(|_, b| {
                if feedback_seq(b).is_some_and(|s| s >= 300) {
                    Act::Delay(Duration::from_millis(3))
                } else {
                    Act::Pass
                }
            }),
            10.0,
            &[&format!("loop.max_consecutive_misses={N}")],
        );
        o.expect(4, "missed_deadlines");
        let msg = o.error_line();
        assert!(
            msg.contains(&format!("{N} consecutive missed deadlines"))
                && msg.contains("max_consecutive_misses"),
            "{msg}"
        );
        let tick = fault_tick(msg);
        // N misses in a row from tick 298 on: the fault at tick 298 + N − 1 at the latest
        assert!(tick <= 298 + N + 2, "detected at tick {tick}");
        if tick < 298 + N - 2 {
            println!(
                "attempt {attempt}: the machine stalled the loop by itself (fault at tick {tick})"
            );
        }
        assert!(
            o.json["missed_deadlines"].as_u64().unwrap() >= N,
            "{}",
            o.json
        );
        assert_log_complete(&o, &log, Last::Logged);
        let braked = read_record(&emu.record)
            .iter()
            .any(|c| matches!(c, Rec::Serial { enable: true, torque } if *torque != [0, 0]));
        if !braked && attempt < 3 {
            continue;
        }
        assert_released_on_the_wire(&emu.record);
        return;
    }
}

fn signal_row(name: &str, sig: &str) {
    let _one = one_at_a_time();
    let emu = start_emu(
        Protocol::Serial,
        Faults::default(),
        sim_plant(|_| {}),
        pass(),
    );
    let log = emu.dir().join(format!("{name}.csv"));
    let mut cmd = run_cmd(&emu.backend(), &log, 30.0);
    cmd.args(["--set", TOLERANT]);
    slow_serial(&mut cmd);
    let mut child = Bounded::spawn(cmd, name);
    // wait until the brakes are braking (≥ 400 commands on the wire), at most 10 s
    let t0 = Instant::now();
    while emu.writes.load(Ordering::Relaxed) < 400 {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "the run did not start"
        );
        if child.exited() {
            panic!(
                "hapbrake ended before the signal: {:?}",
                child.wait(Duration::from_secs(1))
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let sent = Instant::now();
    child.signal(sig);
    let o = child.wait(Duration::from_secs(10));
    assert!(
        sent.elapsed() < Duration::from_secs(2),
        "took {:?} to stop",
        sent.elapsed()
    );
    // the signal is seen at a wake-up (that tick is logged) or inside the driver's wait
    // for a feedback (that tick's read was cut short: no row)
    let last = if read_log(&log).len() as u64 == o.ticks() {
        Last::Logged
    } else {
        Last::ReadFailed
    };
    let (msg, _) = row(&o, &log, &emu, (5, "interrupted"), None, last);
    assert!(
        msg.contains("interrupted by a signal") && msg.contains("brakes released"),
        "{msg}"
    );
    // 400 writes = the HelloAck, the feedback of activate's release, 398 ticks' feedbacks
    // (fewer ticks when a loaded machine made the host repeat its Hello or a command: each
    // answer is a write too)
    assert!(o.ticks() >= 390 && o.ticks() < 30_000, "{}", o.ticks());
    assert!(o.wall < Duration::from_secs(15));
}

/// The host dies (SIGKILL: no signal handler, no release on the wire) while braking: the
/// board's watchdog releases the brakes by itself within `serial.watchdog_ms`.
#[test]
fn host_killed_the_board_watchdog_releases() {
    use hapbrake_hw::protocol::{
        encode_frame, Accumulator, Command, FrameView, Message, CMD_ENABLE, MAX_WIRE_LEN,
        ST_ENABLED, ST_WATCHDOG_TRIPPED,
    };
    use std::io::{Read, Write};
    let _one = one_at_a_time();
    // real-time emulator: its watchdog runs on the wall clock
    let emu = start_emu_with(
        Protocol::Serial,
        Faults::default(),
        false,
        sim_plant(|_| {}),
        pass(),
    );
    let log = emu.dir().join("sigkill.csv");
    let mut cmd = run_cmd(&emu.backend(), &log, 30.0);
    // 300 ms watchdog: long enough for a loaded test machine, still a bound (the blind
    // bound and the reply timeouts within it: 1 + 2 × 100 ≤ 250 ≤ 300 ms)
    cmd.args(["--set", TOLERANT])
        .args(["--set", "serial.reply_timeout_ms=100"])
        .args(["--set", "serial.max_blind_ms=250"])
        .args(["--set", "serial.watchdog_ms=300"]);
    let mut child = Bounded::spawn(cmd, "sigkill");
    let t0 = Instant::now();
    while emu.writes.load(Ordering::Relaxed) < 400 {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "the run did not start"
        );
        if child.exited() {
            panic!(
                "hapbrake ended early: {:?}",
                child.wait(Duration::from_secs(1))
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.signal("-KILL");
    let o = child.wait(Duration::from_secs(5));
    assert_eq!(o.code, None, "killed by a signal");
    // the last command the host sent was braking: nobody released the brakes
    let rec = read_record(&emu.record);
    assert!(
        matches!(rec.last(), Some(Rec::Serial { enable: true, torque }) if *torque != [0, 0]),
        "last command before the kill: {:?}",
        rec.last()
    );
    std::thread::sleep(Duration::from_millis(400));
    // another host asks the board for its state with an enabling command: the watchdog
    // tripped, the brakes are released and stay so until a command with ENABLE clear
    let mut port = hapbrake_hw::serialport::new(&emu.path, 1_000_000)
        .timeout(Duration::from_millis(200))
        .open()
        .expect("reopen the port");
    let mut buf = [0u8; MAX_WIRE_LEN];
    let n = encode_frame(
        &Message::Command(Command {
            seq: 40_000,
            flags: CMD_ENABLE,
            watchdog_ms: 300,
            torque_mnm: [100, 100].into(),
        }),
        &mut buf,
    )
    .unwrap();
    let mut acc = Accumulator::new();
    let mut rx = [0u8; 64];
    let t0 = Instant::now();
    let mut sent = 0;
    let status = 'found: loop {
        assert!(t0.elapsed() < Duration::from_secs(2), "no feedback");
        if sent < 5 && t0.elapsed() >= Duration::from_millis(100 * sent) {
            // a delimiter first: the killed host may have left half a frame behind
            port.write_all(&[0]).unwrap();
            port.write_all(&buf[..n]).unwrap();
            sent += 1;
        }
        let k = port.read(&mut rx).unwrap_or(0);
        for &b in &rx[..k] {
            if let Some(Ok(raw)) = acc.push(b) {
                if let Ok(Message::Feedback(f)) = Message::parse(&FrameView::new_unchecked(raw), 2)
                {
                    if f.seq == 40_000 {
                        break 'found f.status;
                    }
                }
            }
        }
    };
    assert_ne!(
        status & ST_WATCHDOG_TRIPPED,
        0,
        "watchdog tripped: 0x{status:04X}"
    );
    assert_eq!(status & ST_ENABLED, 0, "brakes released: 0x{status:04X}");
    // No flush on SIGKILL: the log holds what the logger's 64 KiB buffer had written,
    // complete rows except perhaps the last.
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    let mut lines: Vec<&str> = text.split_inclusive('\n').collect();
    if lines.last().is_some_and(|l| !l.ends_with('\n')) {
        lines.pop();
    }
    let cols = lines.first().map_or(0, |h| h.split(',').count());
    assert!(lines.len() > 100, "{} complete lines", lines.len());
    assert!(lines.iter().all(|l| l.split(',').count() == cols));
}

#[test]
fn passivity_guard_release_is_a_safety_fault() {
    let _one = one_at_a_time();
    // The basic interface (α = 1, no energy control) drives the normal energy negative on
    // the wall; with the guard in release mode and a floor of −0.1 mJ that ends the run.
    let (o, log, emu) = serial_row(
        "passivity",
        Faults::default(),
        sim_plant(|_| {}),
        pass(),
        10.0,
        &[
            TOLERANT,
            "controller.kind=basic",
            "loop.passivity_guard=release",
            "loop.passivity_energy_n_floor=-1e-4",
        ],
    );
    let (msg, rows) = row(&o, &log, &emu, (4, "passivity"), None, Last::Logged);
    assert!(
        msg.contains("passivity guard") && msg.contains("passivity_energy_n_floor"),
        "{msg}"
    );
    assert!(
        o.json["passivity"]["energy_bound_ticks"].as_u64() >= Some(1),
        "{}",
        o.json
    );
    assert_eq!(rows.last().unwrap().tau, [0.0, 0.0]);
}

#[test]
fn sigint_releases_and_exits_5() {
    signal_row("sigint", "-INT");
}

#[test]
fn sigterm_releases_and_exits_5() {
    signal_row("sigterm", "-TERM");
}

/// `/dev/full` (ENOSPC on every write): with `loop.on_log_error = "continue"` the run goes
/// on, releases at its end and exits 1, `log_written` 0; with the default `"stop"` the
/// brakes are released as soon as the logger fails (here: its header), exit 1.
#[test]
fn full_disk_for_the_log_is_reported() {
    let _one = one_at_a_time();
    let full = Path::new("/dev/full");
    if !full.exists() {
        println!("skipped: /dev/full does not exist here (it gives ENOSPC on write)");
        return;
    }
    for policy in ["continue", "stop"] {
        let emu = start_emu(
            Protocol::Serial,
            Faults::default(),
            sim_plant(|_| {}),
            pass(),
        );
        let mut cmd = run_cmd(&emu.backend(), full, 1.0);
        cmd.args(["--set", TOLERANT, "--force"])
            .args(["--set", &format!("loop.on_log_error={policy}")]);
        slow_serial(&mut cmd);
        let o = Bounded::spawn(cmd, "full").wait(Duration::from_secs(20));
        assert_eq!(o.code, Some(1), "log I/O error: exit 1; {}", o.stderr);
        let msg = o.error_line();
        assert!(
            msg.contains("/dev/full") && msg.contains("No space left on device"),
            "{msg}"
        );
        // nothing reached the disk, and the summary says so
        assert_eq!(o.json["log_written"], 0, "{}", o.json);
        assert!(msg.contains("0 rows reached it"), "{msg}");
        assert_eq!(o.json["exit_code"], 1, "{}", o.json);
        if policy == "continue" {
            assert_eq!(o.json["exit_reason"], "completed", "{}", o.json);
            assert_eq!(o.ticks(), 1000);
            assert!(msg.contains("the run went on"), "{msg}");
            assert_released_on_the_wire(&emu.record);
        } else {
            assert_eq!(o.json["exit_reason"], "log_error", "{}", o.json);
            assert!(o.ticks() < 1000, "stopped early: {}", o.json);
            assert!(
                msg.contains("brakes released") && msg.contains("loop.on_log_error"),
                "{msg}"
            );
            let r = read_record(&emu.record);
            assert!(
                matches!(
                    r.last(),
                    Some(Rec::Serial {
                        enable: false,
                        torque: [0, 0]
                    })
                ),
                "the last command is the release: {:?}",
                r.last()
            );
        }
    }
}

#[test]
fn singular_configuration_is_a_safety_fault() {
    let _one = one_at_a_time();
    // The hand pulls the handle along the wall beyond the arm's reach (|p| → l1 + l2 =
    // 0.3 m at x ≈ 0.224 m on y = 0.2 m): the arm stretches into the singularity.
    let plant = sim_plant(|p| {
        p.hand.path_start_m = 0.2;
        p.hand.tangential_speed_m_s = 0.1;
        p.hand.path_length_m = 0.1;
    });
    let (o, log, emu) = serial_row(
        "singular",
        Faults::default(),
        plant,
        pass(),
        10.0,
        &[TOLERANT],
    );
    let (msg, rows) = row(
        &o,
        &log,
        &emu,
        (4, "singular_configuration"),
        None,
        Last::Logged,
    );
    assert!(
        msg.contains("singular configuration") && msg.contains("det J"),
        "{msg}"
    );
    assert_eq!(rows.last().unwrap().tau, [0.0, 0.0]);
}

/// The same on the simulated device, the configuration put there with `--set` only.
#[test]
fn singular_configuration_on_the_sim_backend_via_set() {
    let _one = one_at_a_time();
    let dir = temp_dir("singular-sim");
    let log = dir.path().join("run.csv");
    let mut cmd = run_cmd("sim", &log, 5.0);
    for s in [
        TOLERANT,
        "sim.hand.path_start_m=0.2",
        "sim.hand.tangential_speed_m_s=0.1",
        "sim.hand.path_length_m=0.1",
    ] {
        cmd.args(["--set", s]);
    }
    let o = Bounded::spawn(cmd, "singular-sim").wait(Duration::from_secs(20));
    o.expect(4, "singular_configuration");
    let msg = o.error_line();
    assert!(msg.starts_with("sim: singular configuration"), "{msg}");
    assert!(o.ticks() < 5000, "{}", o.ticks());
    let rows = assert_log_complete(&o, &log, Last::Logged);
    // on the simulated device `tau` is the torque acting (it lags the release)
    assert_eq!(
        rows.last().unwrap().tau_cmd,
        [0.0, 0.0],
        "the faulting tick released"
    );
}

#[test]
fn leaving_the_workspace_is_a_safety_fault() {
    let _one = one_at_a_time();
    // The workspace ends at x = 0.1 m; the hand moves along the wall from x = 0.06 m at
    // 0.1 m/s.
    let plant = sim_plant(|p| p.hand.tangential_speed_m_s = 0.1);
    let (o, log, emu) = serial_row(
        "workspace",
        Faults::default(),
        plant,
        pass(),
        10.0,
        &[TOLERANT, "loop.workspace_max=[0.1, 0.3]"],
    );
    let (msg, rows) = row(&o, &log, &emu, (4, "left_workspace"), None, Last::Logged);
    assert!(
        msg.contains("left the workspace") && msg.contains("loop.workspace_min/max"),
        "{msg}"
    );
    assert_eq!(rows.last().unwrap().tau, [0.0, 0.0]);
}

// ---------------------------------------------------------------------------------------
// CANopen over SLCAN.

pub(crate) fn slcan_row(
    name: &str,
    faults: Faults,
    tamper: Tamper,
    sets: &[&str],
) -> (Outcome, PathBuf, Emu) {
    slcan_row_with(name, faults, sim_plant(|_| {}), tamper, sets)
}

pub(crate) fn slcan_row_with(
    name: &str,
    faults: Faults,
    plant: Box<dyn Plant>,
    tamper: Tamper,
    sets: &[&str],
) -> (Outcome, PathBuf, Emu) {
    let emu = start_emu(Protocol::Slcan, faults, plant, tamper);
    let log = emu.dir().join(format!("{name}.csv"));
    let mut cmd = run_cmd(&emu.backend(), &log, 10.0);
    cmd.args(["--set", PDO_TIMEOUT, "--set", HOST_HEARTBEAT]);
    if !sets
        .iter()
        .any(|s| s.starts_with("canopen.heartbeat_timeout_ms"))
    {
        cmd.args(["--set", HEARTBEAT_TIMEOUT]);
    }
    for s in sets {
        cmd.args(["--set", s]);
    }
    let o = Bounded::spawn(cmd, name).wait(Duration::from_secs(20));
    (o, log, emu)
}

/// Rewrite or drop SLCAN lines of one batch: `f` gets each line (without its `\r`) and
/// returns the line to send instead, or `None` to drop it.
pub(crate) fn edit_lines(bytes: &mut Vec<u8>, mut f: impl FnMut(&str) -> Option<String>) {
    let text = String::from_utf8_lossy(bytes).into_owned();
    let mut out = Vec::with_capacity(bytes.len());
    for piece in text.split_inclusive('\r') {
        let (line, cr) = match piece.strip_suffix('\r') {
            Some(l) => (l, true),
            None => (piece, false),
        };
        if line.is_empty() {
            out.extend_from_slice(piece.as_bytes());
            continue;
        }
        if let Some(l) = f(line) {
            out.extend_from_slice(l.as_bytes());
            if cr {
                out.push(b'\r');
            }
        }
    }
    *bytes = out;
}

#[test]
fn canopen_emcy_is_a_device_error() {
    let _one = one_at_a_time();
    let (o, log, emu) = slcan_row(
        "emcy",
        Faults {
            fault_after: Some(300),
            ..Faults::default()
        },
        pass(),
        &[TOLERANT],
    );
    let (msg, _) = row(
        &o,
        &log,
        &emu,
        (3, "device_error"),
        Some(297..=302),
        Last::ReadFailed,
    );
    assert!(
        msg.contains("node 2") && msg.contains("EMCY 0x2310"),
        "{msg}"
    );
    assert!(
        msg.contains("vendor bytes 48 42 45 4D 55") && !msg.contains('['),
        "no Debug dump: {msg}"
    );
    assert!(msg.contains("remove the cause"), "what to do: {msg}");
}

#[test]
fn canopen_drive_leaving_operation_enabled_is_a_device_error() {
    let _one = one_at_a_time();
    // From batch 700 on (after the SDO configuration and ≈ 300 cycles), node 2's TPDO1
    // says "Switch on disabled" (statusword 0x0040), with no EMCY: a drive whose STO
    // input opened, say.
    let (o, log, emu) = slcan_row(
        "leave-oe",
        Faults::default(),
        Box::new(|n, b| {
            if n >= 700 {
                edit_lines(b, |l| {
                    Some(match l.strip_prefix("t1826") {
                        Some(rest) if rest.len() >= 4 => format!("t18264000{}", &rest[4..]),
                        _ => l.to_string(),
                    })
                });
            }
            Act::Pass
        }),
        &[TOLERANT],
    );
    let (msg, _) = row(&o, &log, &emu, (3, "device_error"), None, Last::ReadFailed);
    assert!(
        msg.contains("node 2") && msg.contains("expected Operation enabled"),
        "{msg}"
    );
    assert!(!msg.contains("EMCY"), "{msg}");
}

#[test]
fn canopen_heartbeat_loss_is_a_device_error() {
    let _one = one_at_a_time();
    // Node 1's heartbeats (0x701, producer time 50 ms) are lost from 0.4 s into the run;
    // its PDOs still come. The consumer timeout is 200 ms (the default).
    let t0 = Instant::now();
    let (o, log, emu) = slcan_row(
        "heartbeat",
        Faults::default(),
        Box::new(move |_, b| {
            if t0.elapsed() > Duration::from_millis(400) {
                edit_lines(b, |l| (!l.starts_with("t701")).then(|| l.to_string()));
            }
            Act::Pass
        }),
        &[TOLERANT, "canopen.heartbeat_timeout_ms=200"],
    );
    let (msg, _) = row(&o, &log, &emu, (3, "device_error"), None, Last::ReadFailed);
    assert!(
        msg.contains("node 1") && msg.contains("no heartbeat") && msg.contains("timeout 200 ms"),
        "{msg}"
    );
}

#[test]
fn canopen_stale_encoder_is_a_device_error() {
    let _one = one_at_a_time();
    // From SYNC 300 the drives' positions freeze while their velocities go on. The master
    // judges only a shaft whose velocity says it moves (> 2 increments between SYNCs, ≈
    // 2000 inc/s ≈ 0.77 rad/s at 1 kHz): the hand slides along the wall at 0.1 m/s so
    // that shaft 1 does.
    let (o, log, emu) = slcan_row_with(
        "can-stale",
        Faults {
            stale_encoder_after: Some(300),
            ..Faults::default()
        },
        sim_plant(|p| p.hand.tangential_speed_m_s = 0.1),
        pass(),
        &[TOLERANT],
    );
    let (msg, _) = row(&o, &log, &emu, (3, "device_error"), None, Last::ReadFailed);
    assert!(
        msg.contains("stale encoder") && msg.contains("position frozen"),
        "{msg}"
    );
    assert!(msg.contains("check the encoder"), "what to do: {msg}");
    let tick = fault_tick(msg);
    // Frozen from the feedback of SYNC 301 (read at tick 300). The master judges a shaft
    // on a tick when its velocity PDO says it should have moved by more than 2 increments
    // since the previous SYNC (hapbrake_hw::can::canopen::master::STALE_INCREMENTS); a
    // judged tick with a frozen position counts, an unjudged one keeps the count while the
    // position stays put, and the 3rd count is the fault. The logged qdot is the velocity
    // PDO (it goes on while the position is frozen), the SYNCs went out at the end of each
    // tick's write (t, the wake-up, + read + step + write), and the faulting tick has no
    // row: so before the fault the faulting node had exactly 2 judged ticks since 300.
    // Ticks within 10 % of the threshold may go either way.
    let text = std::fs::read_to_string(&log).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let cols = [col("qdot1"), col("qdot2")];
    let [ct, cr, cs, cw] = ["t", "read_us", "step_us", "write_us"].map(col);
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap_or(0.0)).collect())
        .collect();
    let sync_at = |f: &Vec<f64>| f[ct] + (f[cr] + f[cs] + f[cw]) * 1e-6;
    let per_inc = std::f64::consts::TAU / 16384.0;
    // (surely judged, possibly judged) ticks since 300, per shaft
    let mut sure = [0u32; 2];
    let mut possible = [0u32; 2];
    for (i, f) in rows.iter().enumerate() {
        let t = i as u64 + 1;
        if t < 300 || i < 2 {
            continue;
        }
        let dt = sync_at(&rows[i - 1]) - sync_at(&rows[i - 2]);
        for j in 0..2 {
            let moved = f[cols[j]].abs() / per_inc * dt;
            sure[j] += u32::from(moved > 2.2);
            possible[j] += u32::from(moved > 1.8);
            assert!(
                sure[j] < 3,
                "missed: shaft {} judged stale at tick {t}",
                j + 1
            );
        }
    }
    let node: usize = msg
        .split("node ")
        .nth(1)
        .and_then(|r| r.split(':').next())
        .and_then(|n| n.parse().ok())
        .expect("node in the message");
    assert!(
        possible[node - 1] >= 2,
        "node {node} faulted after {} possibly judged ticks",
        possible[node - 1]
    );
    assert!(tick >= 300, "detected at tick {tick}");
}

#[test]
fn canopen_silent_node_is_a_device_error() {
    let _one = one_at_a_time();
    let (o, log, emu) = slcan_row(
        "silent",
        Faults {
            stop_after: Some(300),
            ..Faults::default()
        },
        pass(),
        &[TOLERANT],
    );
    // (the release check holds: the RPDOs, with zero torque, are on the wire even though
    // nobody answers)
    let (msg, _) = row(
        &o,
        &log,
        &emu,
        (3, "device_error"),
        Some(297..=302),
        Last::ReadFailed,
    );
    assert!(
        msg.contains("TPDO1 of node 1") && msg.contains("of SYNC"),
        "{msg}"
    );
}

/// The CANopen rows run over SLCAN with the same `CanopenDevice`; this one needs `vcan0`.
#[test]
#[cfg_attr(
    not(feature = "vcan"),
    ignore = "needs vcan0 (ip link add dev vcan0 type vcan && ip link set up vcan0): --features vcan"
)]
fn socketcan_row_on_vcan0() {
    assert!(
        Path::new("/sys/class/net/vcan0").exists(),
        "no vcan0 here (ip link add dev vcan0 type vcan && ip link set up vcan0)"
    );
    // With vcan0 and no drive on it, the run fails at configure with a clear SDO timeout.
    let _one = one_at_a_time();
    let dir = temp_dir("vcan");
    let log = dir.path().join("run.csv");
    let o = Bounded::spawn(run_cmd("can:vcan0", &log, 1.0), "vcan").wait(Duration::from_secs(20));
    assert_eq!(o.code, Some(3), "{}", o.stderr);
    let msg = o.error_line();
    assert!(msg.contains("can:vcan0") && msg.contains("SDO"), "{msg}");
}

// ---------------------------------------------------------------------------------------
// NaN: in-process, through the CLI's own `run::drive` (a NaN cannot cross the wire).

#[derive(clap::Parser)]
struct RunCli {
    #[command(flatten)]
    args: hapbrake_cli::run::RunArgs,
}

/// The simulated device, with a non-finite value injected into the sensors at read `at`.
struct NanDevice {
    inner: hapbrake_sim::SimDevice,
    reads: u64,
    at: u64,
    which: u8,
    writes: Arc<Mutex<Vec<hapbrake_core::BrakeCommand>>>,
}

impl hapbrake_cli::hints::Link for NanDevice {}

impl hapbrake_core::Device for NanDevice {
    type Error = hapbrake_sim::SimError;
    fn configure(&mut self) -> Result<hapbrake_core::DeviceInfo, Self::Error> {
        self.inner.configure()
    }
    fn activate(&mut self) -> Result<(), Self::Error> {
        self.inner.activate()
    }
    fn read(&mut self) -> Result<hapbrake_core::Sensors, Self::Error> {
        let mut s = self.inner.read()?;
        self.reads += 1;
        if self.reads == self.at {
            match self.which {
                0 => s.q.y = f32::NAN,
                1 => s.qdot.x = f32::INFINITY,
                _ => s.hand_torque = Some(hapbrake_core::Vec2::new(f32::NAN, 0.0)),
            }
        }
        Ok(s)
    }
    fn write(&mut self, c: &hapbrake_core::BrakeCommand) -> Result<(), Self::Error> {
        self.writes.lock().unwrap().push(*c);
        self.inner.write(c)
    }
    fn deactivate(&mut self) -> Result<(), Self::Error> {
        self.inner.deactivate()
    }
}

#[test]
fn nan_sensor_is_a_safety_fault() {
    use clap::Parser;
    let _one = one_at_a_time();
    let dir = temp_dir("nan");
    for which in 0..3u8 {
        let log = dir.path().join(format!("nan{which}.csv"));
        let argv = [
            "run",
            "--no-rt",
            "--duration",
            "1",
            "--set",
            TOLERANT,
            "--log",
            log.to_str().unwrap(),
        ];
        let args = RunCli::try_parse_from(argv).unwrap().args;
        let setup = args.setup().unwrap();
        let ctrl = setup.build_controller().unwrap();
        let writes = Arc::new(Mutex::new(Vec::new()));
        let dev = NanDevice {
            inner: hapbrake_cli::backend::open_sim(&setup).unwrap().0,
            reads: 0,
            at: 700,
            which,
            writes: writes.clone(),
        };
        let stop = AtomicBool::new(false);
        let r = hapbrake_cli::run::drive(
            dev,
            &setup,
            ctrl,
            &args,
            Some(1.0),
            &stop,
            None,
            hapbrake_rt::no_truth,
        );
        let r = r.expect("the session ran");
        let m = r.message.clone().unwrap_or_default();
        assert_eq!(r.code, hapbrake_cli::ExitCode::Fault, "{m}");
        assert_eq!(r.summary.run.exit_reason, "sensor_not_finite");
        assert_eq!(r.summary.run.ticks, 700);
        assert!(
            m.contains("NaN or infinite")
                && m.contains("at tick 700")
                && m.contains("brakes released"),
            "{m}"
        );
        assert!(!m.contains('\n'));
        // every tick up to and including the faulting one is in the log
        let rows = read_log(&log);
        assert_eq!(rows.len(), 700, "rows in the log");
        // tick 700 at 0.699 s, later by what stalls of the machine re-phased (drift)
        let drift = r.summary.run.drift_us * 1e-6;
        let t = rows.last().unwrap().t;
        assert!((t - 0.699 - drift).abs() < 0.05, "t {t}, drift {drift}");
        assert_eq!(rows.last().unwrap().tau, [0.0, 0.0]);
        // the faulting tick's command (write 700) is already the release, as is the last
        let w = writes.lock().unwrap();
        assert!(w
            .iter()
            .take(699)
            .any(|c| c.enable && c.torque != hapbrake_core::Vec2::ZERO));
        let first_release_after = w.iter().skip(699).all(|c| c.is_release());
        assert!(first_release_after, "a braking command after the NaN");
        assert!(!w.last().unwrap().enable);
    }
}
