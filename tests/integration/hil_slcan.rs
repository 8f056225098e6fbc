//! Hardware-in-the-loop tests of CANopen over SLCAN on a pseudo-terminal pair:
//! `CanopenDevice<SlcanBus>` (host) ⟷ `hapbrake emulate --protocol slcan` logic (two
//! CiA 402 drives behind an emulated Lawicel adapter, in a thread).
//!
//! Index:
//! - `lockstep_run_matches_offline_simulation`: the paper's controller against the
//!   emulated simulator gives exactly the commands of the same loop run offline.
//! - `fault_*`: stop answering, drive fault + EMCY, stale encoder, dropped and corrupted
//!   PDOs: each detected within a bounded number of ticks, with the release on the wire.
//! - `bus_load_of_two_drives_at_1khz`: the reported bus load.
//! - `socketcan_vcan0`: the same device on `vcan0` (ignored unless `--features vcan`).

use crate::hil::{assert_detected, drive_until_error, paper_controller};
use hapbrake_core::{BrakeCommand, Device, DeviceError, ErrorKind, Sensors, Vec2};
use hapbrake_emu::harness::one_at_a_time;
use hapbrake_emu::harness::Emu;
use hapbrake_emu::{EmulatorReport, Faults, IntegratorPlant, Plant, Protocol, Recorded, SimPlant};
use hapbrake_hw::can::canopen::{CanopenConfig, CanopenDevice};
use hapbrake_hw::can::slcan::SlcanBus;
use std::time::Duration;

fn start(faults: Faults, plant: Box<dyn Plant>) -> Emu {
    Emu::builder(Protocol::Slcan)
        .faults(faults)
        .plant(plant)
        .start()
}

fn cfg() -> CanopenConfig {
    CanopenConfig {
        pdo_timeout: Duration::from_millis(150),
        sync_retries: 0,
        sdo_timeout: Duration::from_millis(200),
        heartbeat_timeout: Duration::from_millis(500),
        ..CanopenConfig::default()
    }
}

fn device(path: &str) -> CanopenDevice<SlcanBus> {
    let bus = SlcanBus::open(path, 1_000_000).expect("SLCAN adapter");
    CanopenDevice::new(bus, cfg())
}

/// The emulated drives + host conversions, replicated for the offline reference.
struct Replica {
    plant: SimPlant,
    counts: [i32; 2],
    rated_mnm: i64,
    cpr: [u32; 2],
}

impl Replica {
    fn step(&mut self, cmd: &BrakeCommand) -> Sensors {
        let permille = |t: f32| -> i16 {
            if !cmd.enable {
                return 0;
            }
            let pm = f64::from(t) * 1e6 / self.rated_mnm as f64;
            pm.round().clamp(-1000.0, 1000.0) as i16
        };
        let mnm = |p: i16| (i64::from(p) * self.rated_mnm / 1000) as i32;
        let t = [
            mnm(permille(cmd.torque.x)) as f32 * 1e-3,
            mnm(permille(cmd.torque.y)) as f32 * 1e-3,
        ];
        let c = self.plant.step(t, 0.001).counts;
        let vel =
            [0, 1].map(|i| (f64::from(c[i].wrapping_sub(self.counts[i])) / 0.001).round() as i32);
        self.counts = c;
        let s = |i: usize| std::f64::consts::TAU / f64::from(self.cpr[i]);
        Sensors {
            timestamp_us: 0,
            q: Vec2::new(
                (f64::from(c[0]) * s(0)) as f32,
                (f64::from(c[1]) * s(1)) as f32,
            ),
            qdot: Vec2::new(
                (f64::from(vel[0]) * s(0)) as f32,
                (f64::from(vel[1]) * s(1)) as f32,
            ),
            hand_torque: None,
            hand_force: None,
        }
    }
}

#[test]
fn lockstep_run_matches_offline_simulation() {
    let _one = one_at_a_time();
    const TICKS: usize = 1000;
    let plant = SimPlant::paper(0.001).unwrap();
    let mut r = Replica {
        cpr: plant.counts_per_rev(),
        plant,
        counts: [0, 0],
        rated_mnm: 565,
    };
    // activate(): three SYNCs of sequencing (shutdown, switch on, enable), then the
    // first read() sends one more, all with zero torque
    let mut s = Sensors::default();
    for _ in 0..4 {
        s = r.step(&BrakeCommand::RELEASE);
    }
    let mut ctrl = paper_controller();
    let mut offline = Vec::with_capacity(TICKS);
    for _ in 0..TICKS {
        let cmd = ctrl.step(&s).command;
        offline.push(cmd);
        s = r.step(&cmd);
    }

    let emu = start(Faults::default(), Box::new(SimPlant::paper(0.001).unwrap()));
    let mut dev = device(&emu.path);
    let info = dev.configure().unwrap();
    assert_eq!(info.counts(), [16384, 16384]);
    assert!((info.torque_limit[1] - 0.565).abs() < 1e-6);
    dev.activate().unwrap();
    let mut ctrl = paper_controller();
    let mut online = Vec::with_capacity(TICKS);
    for _ in 0..TICKS {
        let mut s = dev.read().unwrap();
        s.timestamp_us = 0;
        let cmd = ctrl.step(&s).command;
        online.push(cmd);
        dev.write(&cmd).unwrap();
    }
    dev.deactivate().unwrap();
    let report = emu.finish();
    let first_diff = offline.iter().zip(&online).position(|(a, b)| a != b);
    assert_eq!(
        first_diff, None,
        "emulated run diverged from the offline run"
    );
    assert!(online.iter().any(|c| c.torque != Vec2::ZERO));
    assert_released(&report);
}

fn assert_released(report: &EmulatorReport) {
    let last: Vec<_> = report.recorded.iter().rev().take(2).collect();
    assert_eq!(last.len(), 2, "no RPDOs recorded");
    for r in last {
        assert!(
            matches!(
                r,
                Recorded::Can {
                    target_permille: 0,
                    controlword: 0x0006,
                    ..
                }
            ),
            "last RPDO on the wire: {r:?}"
        );
    }
}

fn run_until_error(
    faults: Faults,
    max_ticks: u32,
) -> (
    u32,
    Option<hapbrake_hw::can::canopen::CanopenDeviceError>,
    EmulatorReport,
) {
    let emu = start(faults, Box::new(IntegratorPlant::default()));
    let mut dev = device(&emu.path);
    dev.configure().unwrap();
    // zero torque: the hand accelerates the integrator plant
    let (tick, err) = drive_until_error(&mut dev, BrakeCommand::new(Vec2::ZERO), max_ticks);
    (tick, err, emu.finish())
}

#[test]
fn fault_stop_answering_is_a_pdo_timeout() {
    let _one = one_at_a_time();
    let (tick, err, report) = run_until_error(
        Faults {
            stop_after: Some(60),
            ..Faults::default()
        },
        300,
    );
    assert_detected(tick, err, ErrorKind::Timeout, 60, &["TPDO1 of node 1"]);
    assert_released(&report);
}

#[test]
fn fault_drive_fault_is_an_emcy_device_fault() {
    let _one = one_at_a_time();
    let (tick, err, report) = run_until_error(
        Faults {
            fault_after: Some(50),
            ..Faults::default()
        },
        300,
    );
    assert_detected(tick, err, ErrorKind::DeviceFault, 50, &["node 2", "0x2310"]);
    assert_released(&report);
}

#[test]
fn fault_stale_encoder_is_a_sensor_error() {
    let _one = one_at_a_time();
    // Frozen from SYNC 201 on (read at tick 200). The master counts a tick when the
    // velocity says the shaft moved > 2 increments since the previous SYNC; the hand
    // drives the integrator at ≥ 10 000 inc/s by then, so every tick whose SYNC came
    // ≥ 0.5 ms after the previous one is judged for sure. Ticks closer together (the loop
    // catching up after a stall of this shared machine) may not be: the bound is the 3rd
    // surely judged tick, not 200 + 3.
    let emu = start(
        Faults {
            stale_encoder_after: Some(200),
            ..Faults::default()
        },
        Box::new(IntegratorPlant::default()),
    );
    let mut dev = device(&emu.path);
    dev.configure().unwrap();
    dev.activate().unwrap();
    let start = std::time::Instant::now();
    let mut sync_at = Vec::new();
    let mut result = None;
    for tick in 1..=400u32 {
        let due = start + Duration::from_millis(u64::from(tick));
        if let Some(w) = due.checked_duration_since(std::time::Instant::now()) {
            std::thread::sleep(w);
        }
        match dev.read() {
            Ok(_) => {
                dev.write(&BrakeCommand::new(Vec2::ZERO)).unwrap();
                sync_at.push(std::time::Instant::now());
            }
            Err(e) => {
                result = Some((tick, e));
                break;
            }
        }
    }
    dev.deactivate().unwrap();
    let (tick, err) = result.expect("a stale-encoder error");
    // the read at tick k judges the SYNC of tick k − 1's write against that of k − 2
    let mut sure = 0;
    let mut bound = u32::MAX;
    for k in 201..=sync_at.len() as u32 + 1 {
        let (a, b) = (k as usize - 3, k as usize - 2);
        if sync_at[b].duration_since(sync_at[a]) >= Duration::from_micros(500) {
            sure += 1;
            if sure == 3 {
                bound = k;
                break;
            }
        }
    }
    assert_detected(tick, Some(err), ErrorKind::Sensor, bound.min(400), &[]);
    assert!(tick >= 200, "detected at tick {tick}, before the freeze");
    assert_released(&emu.finish());
}

#[test]
fn fault_dropped_pdos_are_a_timeout() {
    let _one = one_at_a_time();
    let (tick, err, report) = run_until_error(
        Faults {
            drop_every: 40,
            ..Faults::default()
        },
        300,
    );
    assert_detected(tick, err, ErrorKind::Timeout, 40, &[]);
    assert_released(&report);
}

#[test]
fn fault_lost_and_corrupted_pdos_are_recovered_by_a_repeated_sync() {
    let _one = one_at_a_time();
    let emu = start(
        Faults {
            drop_every: 37,
            corrupt_every: 41,
            ..Faults::default()
        },
        Box::new(IntegratorPlant::default()),
    );
    let bus = SlcanBus::open(&emu.path, 1_000_000).expect("SLCAN adapter");
    let mut dev = CanopenDevice::new(
        bus,
        CanopenConfig {
            sync_retries: 1,
            ..cfg()
        },
    );
    dev.configure().unwrap();
    dev.activate().unwrap();
    for tick in 0..300 {
        if let Err(e) = dev.read() {
            panic!("tick {tick}: {e}");
        }
        dev.write(&BrakeCommand::new(Vec2::ZERO)).unwrap();
    }
    assert!(dev.sync_retries_used >= 7, "{}", dev.sync_retries_used);
    dev.deactivate().unwrap();
    assert_released(&emu.finish());
}

#[test]
fn fault_corrupted_pdo_is_a_timeout_naming_it() {
    let _one = one_at_a_time();
    let (tick, err, report) = run_until_error(
        Faults {
            corrupt_every: 30,
            ..Faults::default()
        },
        300,
    );
    assert_detected(tick, err, ErrorKind::Timeout, 30, &["TPDO1 of node 1"]);
    assert!(report.bad_frames == 0, "the host's line was fine");
    assert_released(&report);
}

#[test]
fn bus_load_of_two_drives_at_1khz() {
    let _one = one_at_a_time();
    let emu = start(Faults::default(), Box::new(IntegratorPlant::default()));
    let dev = device(&emu.path);
    let load = dev.bus_load(1000.0);
    println!(
        "CANopen cycle, 2 drives, 1 Mbit/s: {} frames, {} bits worst case, {:.0} µs, load {:.1} % at 1 kHz, max {:.0} Hz",
        load.frames,
        load.bits,
        load.time_us,
        load.load * 100.0,
        load.max_rate_hz
    );
    assert_eq!(load.bits, 665);
    assert!(load.load < 1.0);
    drop(dev);
    emu.finish();
}

#[cfg(target_os = "linux")]
#[test]
#[cfg_attr(
    not(feature = "vcan"),
    ignore = "needs vcan0 (modprobe vcan; ip link add vcan0 type vcan; ip link set up vcan0): --features vcan"
)]
fn socketcan_vcan0() {
    let _one = one_at_a_time();
    use hapbrake_hw::can::socketcan::SocketCanBus;
    assert!(
        SocketCanBus::interface_exists("vcan0"),
        "no vcan0 here (sudo modprobe vcan && sudo ip link add vcan0 type vcan && sudo ip link set up vcan0)"
    );
    // A drive-less bus: configure() must time out on the first SDO, naming it.
    let bus = SocketCanBus::open("vcan0").expect("vcan0");
    let mut dev = CanopenDevice::new(bus, cfg());
    let e = dev.configure().unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Timeout, "{e}");
    assert!(e.to_string().contains("0x1000"), "{e}");
}
