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
//! - `device_run_misuse_is_one_line_and_exit_2`: CANopen, another rate, a missing file.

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
                // missed deadlines are counted, not fatal: the row is about the board and
                // the loop's shape, not real-time performance on a shared machine
                &[
                    "--duration",
                    "2",
                    "--controller",
                    "bounded",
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

#[test]
fn device_run_misuse_is_one_line_and_exit_2() {
    let knob = config("knob.toml");
    let dir = temp_dir("run-device-misuse");
    for (args, want) in [
        (
            vec!["--backend", "slcan:/dev/null"],
            "CANopen drives of a described device are not driven",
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
/// closed loop of the same member, tick for tick: for every shipped description and the
/// basic, indirect and bounded controllers (100 Hz), `run --device --lockstep`'s lowest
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
        for kind in [
            ControllerKind::Basic,
            ControllerKind::Indirect,
            ControllerKind::Bounded,
        ] {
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
