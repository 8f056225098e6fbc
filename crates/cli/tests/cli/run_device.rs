//! `hapbrake run --device FILE` (issue 19): the 1 kHz loop on a described device.
//!
//! - `every_shipped_device_runs_on_its_simulated_plant`: the knob, the slider, PTER and
//!   the spatial arm on their simulated plants in lock-step, bounded controller: the run
//!   completes, the summary reports the description's brakes, the log has one row per
//!   tick with the columns of the axes and brakes the device has and empty ones for those
//!   it has not, every commanded torque within its brake's limit and opposing its shaft's
//!   measured motion where the shaft slips (no positive brake work), and the handle reached
//!   the class's wall;
//! - `a_described_device_runs_on_its_board`: the knob and the spatial arm as boards of 1
//!   and 3 brakes (`hapbrake emulate --device`, another process on a pty) driven in real
//!   time through protocol 2.0;
//! - `a_board_of_another_count_is_refused`: the knob's description against the arm's
//!   3-brake board: one line naming both counts, exit 2, no tick;
//! - `a_described_device_runs_on_python_canopen_drives`: the knob and the spatial arm on
//!   1 and 3 CiA 402 drives of the Python `canopen` library (an independent peer,
//!   `tests/peer/drive402.py`, behind an SLCAN adapter on a pty), `--backend slcan:PTY
//!   --set canopen.nodes=[…]`: the run completes, the device reports the description's
//!   brakes, the log has the device's columns, each shaft turns (or the slider slides)
//!   at the peer's hand velocity in rad/s (m/s for the linear brake: its resolution per
//!   m); a `canopen.nodes` of another count, and PTER's 4 drives whose cycle does not
//!   fit the bus at 1 kHz, are one line each (both counts; the load and the way out),
//!   exit 2, before the adapter is opened;
//! - `device_run_misuse_is_one_line_and_exit_2`: a CANopen node count that is not the
//!   description's brakes, another rate, a missing file.

use std::time::Duration;

use crate::support::{emulate_process, hapbrake_bin, one_at_a_time, temp_dir, Bounded};

fn config(name: &str) -> String {
    format!("{}/../../configs/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn device_cmd(
    file: &str,
    backend: &str,
    log: &std::path::Path,
    extra: &[&str],
) -> std::process::Command {
    let mut c = std::process::Command::new(hapbrake_bin());
    c.args([
        "run",
        "--device",
        file,
        "--backend",
        backend,
        "--no-rt",
        "--json",
    ])
    .arg("--log")
    .arg(log)
    .args(extra)
    .stdin(std::process::Stdio::null());
    c
}

/// The log as a header and rows of fields.
fn read_log(path: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).expect("the log");
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap_or_default()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> Option<usize> {
    header.iter().position(|h| h == name)
}

#[test]
fn every_shipped_device_runs_on_its_simulated_plant() {
    let mut slipping_braked = 0u64;
    // which brakes are linear (their encoders count per m)
    for (file, n, m, linear) in [
        ("knob.toml", 1usize, 1usize, &[false][..]),
        ("linear.toml", 1, 1, &[true][..]),
        ("pter.toml", 2, 4, &[false; 4][..]),
        ("spatial.toml", 3, 3, &[false, false, true][..]),
    ] {
        let path = config(file);
        let desc = hapbrake_config::load_device(std::path::Path::new(&path)).unwrap();
        assert_eq!(desc.brake.len(), m, "{file}");
        let dir = temp_dir("run-device");
        let log = dir.path().join("log.csv");
        let o = Bounded::spawn(
            device_cmd(
                &path,
                "sim",
                &log,
                &["--lockstep", "--controller", "bounded"],
            ),
            "run-device",
        )
        .wait(Duration::from_secs(120));
        o.expect(0, "completed");
        assert_eq!(o.ticks(), 3000, "{file}: 3 s at 1 kHz");
        let j = &o.json;
        assert_eq!(j["device_file"].as_str(), Some(path.as_str()), "{file}");
        assert_eq!(j["device"]["brakes"].as_u64(), Some(m as u64), "{file}");
        let limits: Vec<f64> = desc.brake.iter().map(|b| b.torque_limit).collect();
        let reported: Vec<f64> = j["device"]["torque_limit"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(reported, limits, "{file}: one limit per brake");
        assert!(
            j["contact_fraction"].as_f64().is_some_and(|c| c > 0.0),
            "{file}: the handle reached the wall: {}",
            j["contact_fraction"]
        );

        let (header, rows) = read_log(&log);
        assert_eq!(rows.len() as u64, o.ticks(), "{file}: one row per tick");
        let axes = n > 2 || m > 2;
        assert_eq!(
            col(&header, "q3").is_some(),
            axes,
            "{file}: the axis columns"
        );
        assert_eq!(col(&header, "z").is_some(), axes, "{file}");
        let brake_cols = |stem: &str| -> Vec<usize> {
            (1..=4)
                .filter_map(|i| col(&header, &format!("{stem}{i}")))
                .collect()
        };
        let (q, qd, cmd) = (brake_cols("q"), brake_cols("qdot"), brake_cols("tau_cmd"));
        let task = ["x", "y", "z"].map(|c| col(&header, c));
        // slipping: faster than 1.3 encoder counts per tick (the controller's deadband)
        let deadband: Vec<f64> = desc
            .brake
            .iter()
            .zip(linear)
            .map(|(b, &lin)| {
                let unit = if lin { 1.0 } else { std::f64::consts::TAU };
                1.3 * unit / f64::from(b.counts_per_unit) / 1e-3
            })
            .collect();
        let mut braked = 0u64;
        for (k, r) in rows.iter().enumerate() {
            let num = |i: usize| r[i].parse::<f64>().ok();
            // the axes and brakes the device has are filled, the others empty
            for (i, &c) in q.iter().enumerate() {
                assert_eq!(num(c).is_some(), i < m, "{file} row {k}: q{}", i + 1);
            }
            for (i, c) in task.iter().enumerate() {
                if let Some(c) = *c {
                    assert_eq!(num(c).is_some(), i < n, "{file} row {k}: task axis {i}");
                }
            }
            for i in 0..m {
                let t = num(cmd[i]).unwrap();
                let w = num(qd[i]).unwrap();
                assert!(
                    t.abs() <= limits[i] * (1.0 + 1e-6),
                    "{file} row {k}: tau_cmd{} = {t} beyond its limit {}",
                    i + 1,
                    limits[i]
                );
                braked += u64::from(t != 0.0);
                if w.abs() > deadband[i] && t != 0.0 {
                    slipping_braked += 1;
                    assert!(
                        t * w <= 1e-6,
                        "{file} row {k}: brake {} does positive work ({t} N·m at {w} rad/s)",
                        i + 1
                    );
                }
            }
        }
        assert!(braked > 0, "{file}: the brakes were commanded");
    }
    assert!(
        slipping_braked > 0,
        "some brake braked a slipping shaft (the sign check above is not vacuous)"
    );
}

#[test]
fn a_described_device_runs_on_its_board() {
    let _one = one_at_a_time();
    for (file, m) in [("knob.toml", 1usize), ("spatial.toml", 3)] {
        let path = config(file);
        let (_emu, pty) = emulate_process(&["--device", &path, "--no-rt"]);
        let dir = temp_dir("run-device-board");
        let log = dir.path().join("log.csv");
        let o = Bounded::spawn(
            device_cmd(
                &path,
                &format!("serial:{pty}"),
                &log,
                // the board HIL's host settings (firmware/board/tools/boardlink.py): a late
                // feedback waited for, missed deadlines counted, not fatal — the row is
                // about the board and the loop's shape, not real-time performance on a
                // shared machine (at load 2.6: 10 missed deadlines in a row, and a 4 ms
                // reply timeout, with the shipped settings)
                &[
                    "--duration",
                    "2",
                    "--controller",
                    "bounded",
                    "--no-spin",
                    "--set",
                    "serial.reply_timeout_ms=49",
                    "--set",
                    "serial.watchdog_ms=100",
                    "--set",
                    "serial.max_blind_ms=100",
                    "--set",
                    "loop.max_consecutive_misses=1000000",
                ],
            ),
            "run-device-board",
        )
        .wait(Duration::from_secs(60));
        o.expect(0, "completed");
        assert!(o.ticks() >= 1900, "{file}: {} ticks", o.ticks());
        assert_eq!(
            o.json["device"]["brakes"].as_u64(),
            Some(m as u64),
            "{file}"
        );
        assert_eq!(
            o.json["device"]["protocol_version"].as_u64(),
            Some(0x0200),
            "{file}: protocol 2.0"
        );
        let (header, rows) = read_log(&log);
        assert_eq!(rows.len() as u64, o.ticks(), "{file}");
        let q = col(&header, &format!("q{m}")).unwrap();
        let moved = rows
            .iter()
            .filter_map(|r| r[q].parse::<f64>().ok())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        assert!(
            moved.1 > moved.0,
            "{file}: the hand moved brake {m}'s shaft"
        );
        let tau = col(&header, &format!("tau{m}")).unwrap();
        assert!(
            rows.iter()
                .any(|r| r[tau].parse::<f64>().is_ok_and(|t| t != 0.0)),
            "{file}: brake {m} was commanded"
        );
    }
}

#[test]
fn a_board_of_another_count_is_refused() {
    let _one = one_at_a_time();
    let (_emu, pty) = emulate_process(&["--device", &config("spatial.toml"), "--no-rt"]);
    let dir = temp_dir("run-device-count");
    let log = dir.path().join("log.csv");
    let o = Bounded::spawn(
        device_cmd(
            &config("knob.toml"),
            &format!("serial:{pty}"),
            &log,
            &["--duration", "1"],
        ),
        "run-device-count",
    )
    .wait(Duration::from_secs(60));
    o.expect(2, "incompatible_device");
    let line = o.error_line();
    assert!(line.contains("3 brake") && line.contains('1'), "{line}");
    assert_eq!(o.ticks(), 0);
}

/// The settings of a Python drive on a shared machine (`peer_canopen::host`'s): its
/// answers take ~1 ms, sometimes 10.
const PEER_SETS: [&str; 5] = [
    "canopen.pdo_timeout_ms=100",
    "canopen.host_heartbeat_timeout_ms=300",
    "canopen.sdo_timeout_ms=1000",
    "canopen.heartbeat_timeout_ms=2000",
    "loop.max_consecutive_misses=1000000",
];

/// A description on the Python drives: (its file, the peer's arguments, the run's `--set`s,
/// each brake's expected velocity, rad/s or m/s).
type PeerCase = (&'static str, Vec<&'static str>, Vec<&'static str>, Vec<f64>);

#[test]
fn a_described_device_runs_on_python_canopen_drives() {
    let Some(py) = crate::peer_canopen::python() else {
        return;
    };
    let _one = one_at_a_time();
    let tau = std::f64::consts::TAU;
    let cases: [PeerCase; 2] = [
        (
            "knob.toml",
            // 4096 increments per revolution (the knob's counts_per_unit), 565 mN·m
            vec![
                "--nodes",
                "1",
                "--increments",
                "4096",
                "--hand=300",
                "--start=0",
            ],
            vec!["canopen.nodes=[1]"],
            vec![300.0 * tau / 4096.0],
        ),
        (
            "spatial.toml",
            // 30 N·m rated (the arm's 5 N·m and the slider's 30 N within it); the
            // slider's drive counts 200000 per m (fixed: the peer's 0x608F is 16384)
            vec![
                "--nodes",
                "4,5,6",
                "--increments",
                "16384",
                "--rated-mnm",
                "30000",
                "--hand=500,-500,2000",
                "--start=0,0,0",
            ],
            vec![
                "canopen.nodes=[4, 5, 6]",
                "canopen.drive3.encoder=\"fixed\"",
                "canopen.drive3.increments_per_rev=200000",
            ],
            vec![
                500.0 * tau / 16384.0,
                -500.0 * tau / 16384.0,
                2000.0 / 200000.0,
            ],
        ),
    ];
    for (file, drives, sets, velocity) in cases {
        let path = config(file);
        let m = velocity.len();
        let (peer, pty) = crate::peer_canopen::start_drives(&py, &drives);
        let dir = temp_dir("run-device-canopen");
        let log = dir.path().join("log.csv");
        let mut extra = vec!["--duration", "1.5"];
        for s in PEER_SETS.iter().chain(&sets) {
            extra.extend(["--set", s]);
        }
        let o = Bounded::spawn(
            device_cmd(&path, &format!("slcan:{pty}"), &log, &extra),
            "run-device-canopen",
        )
        .wait(Duration::from_secs(60));
        drop(peer);
        o.expect(0, "completed");
        assert!(o.ticks() >= 1400, "{file}: {} ticks", o.ticks());
        let dev = &o.json["device"];
        assert_eq!(dev["brakes"].as_u64(), Some(m as u64), "{file}: {dev}");
        assert_eq!(dev["protocol_version"].as_u64(), Some(402), "{file}");
        assert_eq!(
            o.json["emcy_warnings"].as_array().map(Vec::len),
            Some(m),
            "{file}: one EMCY count per drive"
        );
        let (header, rows) = read_log(&log);
        assert_eq!(rows.len() as u64, o.ticks(), "{file}");
        for i in 1..=m {
            let (q, qdot) = (
                col(&header, &format!("q{i}")).unwrap(),
                col(&header, &format!("qdot{i}")).unwrap(),
            );
            assert!(col(&header, &format!("tau{i}")).is_some(), "{file}: tau{i}");
            let last = rows.last().unwrap();
            let v: f64 = last[qdot].parse().unwrap();
            let want = velocity[i - 1];
            // the peer's shaft moves at its hand velocity while released (trunc. inc/s)
            assert!(
                (v - want).abs() <= want.abs() * 0.01,
                "{file}: qdot{i} = {v}, the peer's hand {want}"
            );
            let moved: f64 = last[q].parse::<f64>().unwrap() - rows[0][q].parse::<f64>().unwrap();
            assert!(
                moved * want > 0.0 && moved.abs() > want.abs() * 0.5,
                "{file}: q{i} moved {moved} in 1.5 s at {want}"
            );
        }
        if m == 3 {
            assert!(col(&header, "z").is_some() && col(&header, "q3").is_some());
        }
    }
    // another count: one line naming canopen.nodes and both counts, exit 2, no adapter
    // opened (the path does not exist)
    let dir = temp_dir("run-device-canopen-count");
    let o = std::process::Command::new(hapbrake_bin())
        .args(["run", "--device", &config("spatial.toml"), "--no-rt"])
        .args(["--backend", "slcan:/no/such/adapter", "--duration", "0.5"])
        .args(["--set", "canopen.nodes=[1, 2]"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert!(
        err.contains("--set canopen.nodes=[1, 2]: canopen.nodes = [1, 2] has 2 node id(s)")
            && err.contains("describes 3 brake(s)")
            && err.contains("canopen.nodes=[1, 2, 3]"),
        "{err}"
    );
    // PTER's 4 drives do not fit a 1 Mbit/s bus at 1 kHz with TPDO2 (127.5 %): one line
    // with the load and the way out, exit 2, before the adapter; without TPDO2 (89.5 %)
    // the run goes on to open it (exit 3: no such adapter)
    let pter = |extra: &[&str]| {
        std::process::Command::new(hapbrake_bin())
            .args(["run", "--device", &config("pter.toml"), "--no-rt"])
            .args(["--backend", "slcan:/no/such/adapter", "--duration", "0.5"])
            .args(["--set", "canopen.nodes=[1, 2, 3, 4]"])
            .args(extra)
            .current_dir(dir.path())
            .output()
            .unwrap()
    };
    let o = pter(&[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert!(
        err.contains("a cycle of 4 drives (13 frames, 1275 bits worst case) takes 127.5 %")
            && err.contains("canopen.velocity_pdo = false (the velocity differenced: 89.5 %)"),
        "{err}"
    );
    let o = pter(&["--set", "canopen.velocity_pdo=false"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("slcan:/no/such/adapter"), "{err}");
    // the planar configuration's drives are its 2 brakes': 3 ids loaded, refused by the run
    let o = std::process::Command::new(hapbrake_bin())
        .args(["run", "--no-rt", "--backend", "slcan:/no/such/adapter"])
        .args(["--set", "canopen.nodes=[1, 2, 3]"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert!(
        err.contains("--set canopen.nodes=[1, 2, 3]: canopen.nodes = [1, 2, 3] has 3 node id(s), the configuration's [brakes] describe 2 brake(s)"),
        "{err}"
    );
}

#[test]
fn device_run_misuse_is_one_line_and_exit_2() {
    let knob = config("knob.toml");
    let dir = temp_dir("run-device-misuse");
    for (args, want) in [
        (
            // the default nodes [1, 2] for the knob's one brake, before /dev/null is opened
            vec!["--backend", "slcan:/dev/null"],
            "canopen.nodes = [1, 2] has 2 node id(s), ",
        ),
        (
            vec!["--set", "controller.rate_hz=500"],
            "a described device's controller runs at 1000 Hz",
        ),
    ] {
        let o = std::process::Command::new(hapbrake_bin())
            .args(["run", "--device", &knob, "--no-rt", "--duration", "0.1"])
            .args(&args)
            .current_dir(dir.path())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: one line: {err}");
    }
    let o = std::process::Command::new(hapbrake_bin())
        .args(["run", "--device", "no-such-device.toml", "--no-rt"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("no-such-device.toml"), "{err}");
}

/// The loop on a described device's simulated plant is `hapbrake evaluate --device`'s
/// closed loop of the same member, tick for tick: for every shipped description (PTER and
/// the spatial arm with basic, indirect and bounded; the knob and the slider, whose
/// minimum is 0 for every controller, with bounded; 100 Hz), `run --device --lockstep`'s lowest
/// normal energy is bit for bit the device simulator's (`DeviceSim::run`, which never
/// goes through hapbrake-rt) — the spatial arm's and PTER's basic interfaces are not
/// passive, so the numbers compared are not zeros.
#[test]
fn the_loop_on_a_simulated_device_is_the_device_simulators_closed_loop() {
    use hapbrake_core::ControllerKind;
    use hapbrake_sim::device_population::{draw, run_member, DeviceClass};
    let mut negative = 0;
    for file in ["knob.toml", "linear.toml", "pter.toml", "spatial.toml"] {
        let path = config(file);
        let desc = hapbrake_config::load_device(std::path::Path::new(&path)).unwrap();
        let class = DeviceClass::of(&desc).unwrap()[0];
        let member = draw(class, &desc, 0, 0, false);
        // the 1-DOF classes' minimum is 0 for every controller: bounded alone there
        let kinds: &[ControllerKind] = if file == "knob.toml" || file == "linear.toml" {
            &[ControllerKind::Bounded]
        } else {
            &[
                ControllerKind::Basic,
                ControllerKind::Indirect,
                ControllerKind::Bounded,
            ]
        };
        for &kind in kinds {
            let v = run_member(&member, kind, 100.0, 3.0);
            assert!(v.error.is_none(), "{file} {kind:?}: {:?}", v.error);
            let dir = temp_dir("run-device-parity");
            let log = dir.path().join("log.csv");
            let cmd = device_cmd(
                &path,
                "sim",
                &log,
                &["--lockstep", "--controller", kind.as_str()],
            );
            let o = Bounded::spawn(cmd, "run-device-parity").wait(Duration::from_secs(120));
            o.expect(0, "completed");
            assert_eq!(o.ticks(), v.ticks, "{file} {kind:?}");
            let run_min = o.json["min_energy_n"].as_f64().unwrap() as f32;
            // the simulator's minimum starts at 0 (the loop's at +inf)
            let sim_min = v.min_energy_n as f32;
            assert_eq!(
                run_min.min(0.0).to_bits(),
                sim_min.to_bits(),
                "{file} {kind:?}: run {run_min} J, simulator {sim_min} J"
            );
            negative += usize::from(sim_min < 0.0);
        }
    }
    assert!(negative > 0, "some compared minimum is not zero");
}
