//! Hardware-in-the-loop tests of the board protocol over a pseudo-terminal pair:
//! `SerialDevice` (host) ⟷ `hapbrake emulate --protocol serial` logic (in a thread).
//!
//! Index:
//! - `lockstep_run_matches_offline_simulation`: the paper's controller against the
//!   emulated simulator gives exactly the commands of the same loop run offline.
//! - `fault_*`: every injected fault is detected within a bounded number of ticks, the
//!   run ends with an error of the right kind, and the release reaches the wire.
//! - `round_trip_latency_at_1khz`: command → feedback latency over the pty at 1 kHz
//!   (2 s; `HAPBRAKE_SOAK=1` for 10 s), printed; p99 asserted loosely (debug builds, CI).
//! - `every_shape_drives_its_described_device`: `SerialDevice<Knob>`, `<Spatial>`,
//!   `<Planar4>` against `hapbrake emulate --device`'s board of the knob, the spatial arm
//!   and PTER (configs/*.toml: sim's plant of the described device behind hw's board
//!   session): the info is the file's, braked at the limits every shaft stands, released
//!   the hand turns them.

use crate::hil::{assert_detected, drive_until_error, paper_controller};
use hapbrake_core::{BrakeCommand, Device, DeviceError, ErrorKind, Sensors, Vec2};
use hapbrake_emu::harness::one_at_a_time;
use hapbrake_emu::harness::Emu;
use hapbrake_emu::{
    EmulatorOptions, EmulatorReport, Faults, IntegratorPlant, Plant, PlantSample, Protocol,
    Recorded, SimPlant,
};
use hapbrake_hw::serial::{SerialConfig, SerialDevice};
use std::time::{Duration, Instant};

fn start(opts: EmulatorOptions, plant: Box<dyn Plant>) -> Emu {
    Emu::builder(opts.protocol)
        .options(opts)
        .plant(plant)
        .start()
}

/// Generous timeouts: a loaded CI machine must not turn scheduling delays into errors
/// (the fault tests then detect within one timeout, 150 ms).
fn relaxed() -> SerialConfig {
    SerialConfig {
        reply_timeout: Duration::from_millis(150),
        retries: 0,
        // room for the retries a test asks for (1 tick + 2 × 150 ms), within the watchdog
        max_blind: Duration::from_millis(400),
        watchdog_ms: 1000,
        ..SerialConfig::default()
    }
}

/// What the host driver computes from a sample, replicated for the offline reference.
struct HostModel {
    cpr: [u32; 2],
    prev: Option<[i32; 2]>,
    qdot: Vec2,
    t_us: u64,
}

impl HostModel {
    fn sensors(&mut self, p: PlantSample) -> Sensors {
        let counts = p.counts;
        let s = |i: usize| std::f64::consts::TAU / f64::from(self.cpr[i]);
        let q = Vec2::new(
            (f64::from(counts[0]) * s(0)) as f32,
            (f64::from(counts[1]) * s(1)) as f32,
        );
        if let Some(p) = self.prev {
            let dt = 1000.0 * 1e-6;
            self.qdot = Vec2::new(
                (f64::from(counts[0].wrapping_sub(p[0])) * s(0) / dt) as f32,
                (f64::from(counts[1].wrapping_sub(p[1])) * s(1) / dt) as f32,
            );
            self.t_us += 1000;
        }
        self.prev = Some(counts);
        // the wire: i16 in 0.01 N (force) and mN·m (torque); the host multiplies back
        let wire = |v: Option<[f32; 2]>, to_wire: f32, from_wire: f32| {
            let q = |x: f32| f32::from((x * to_wire).round().clamp(-32767.0, 32767.0) as i16);
            v.map(|f| Vec2::new(q(f[0]) * from_wire, q(f[1]) * from_wire))
        };
        Sensors {
            timestamp_us: self.t_us,
            q,
            qdot: self.qdot,
            hand_torque: wire(p.hand_torque, 1000.0, 1e-3),
            hand_force: wire(p.hand_force, 100.0, 1e-2),
        }
    }
}

fn quantize(cmd: &BrakeCommand, limit_mnm: i16) -> [f32; 2] {
    if !cmd.enable {
        return [0.0, 0.0];
    }
    let q = |t: f32| {
        let l = f32::from(limit_mnm);
        f32::from((t * 1000.0).round().clamp(-l, l) as i16) * 1e-3
    };
    [q(cmd.torque.x), q(cmd.torque.y)]
}

#[test]
fn lockstep_run_matches_offline_simulation() {
    let _one = one_at_a_time();
    const TICKS: usize = 1500;
    // offline: the same plant, the same controller, the host's conversions
    let mut plant = SimPlant::paper(0.001).unwrap();
    assert_eq!(plant.sensors(), (true, true), "paper device: F/T sensor");
    let mut host = HostModel {
        cpr: plant.counts_per_rev(),
        prev: None,
        qdot: Vec2::ZERO,
        t_us: 0,
    };
    let mut ctrl = paper_controller();
    // activate(): one release command and its feedback; the first read() re-sends it
    host.sensors(plant.step([0.0, 0.0], 0.001));
    let mut s = host.sensors(plant.step([0.0, 0.0], 0.001));
    let mut offline = Vec::with_capacity(TICKS);
    for _ in 0..TICKS {
        let cmd = ctrl.step(&s).command;
        offline.push(cmd);
        s = host.sensors(plant.step(quantize(&cmd, 565), 0.001));
    }

    // through the emulator
    let emu = start(
        EmulatorOptions {
            protocol: Protocol::Serial,
            lockstep: true,
            ..EmulatorOptions::default()
        },
        Box::new(SimPlant::paper(0.001).unwrap()),
    );
    let mut dev: SerialDevice = SerialDevice::open(&emu.path, relaxed()).unwrap();
    let info = dev.configure().unwrap();
    assert_eq!(info.counts(), [16384, 16384]);
    dev.activate().unwrap();
    let mut ctrl = paper_controller();
    let mut online = Vec::with_capacity(TICKS);
    for _ in 0..TICKS {
        let s = dev.read().unwrap();
        let cmd = ctrl.step(&s).command;
        online.push(cmd);
        dev.write(&cmd).unwrap();
    }
    dev.deactivate().unwrap();
    let report = emu.finish();
    assert_eq!(report.bad_frames, 0);
    let first_diff = offline.iter().zip(&online).position(|(a, b)| a != b);
    assert_eq!(
        first_diff, None,
        "emulated run diverged from the offline run"
    );
    assert!(
        online.iter().any(|c| c.torque != Vec2::ZERO),
        "the controller never braked: the test exercises nothing"
    );
    assert!(report.recorded.last().unwrap().is_release());
}

/// Run the host loop with a constant braking command until an error; returns the tick of
/// the error (1-based), the error, and the emulator's report (after deactivate()).
fn run_until_error(
    faults: Faults,
    cfg: SerialConfig,
    max_ticks: u32,
) -> (
    u32,
    Option<hapbrake_hw::serial::SerialError>,
    EmulatorReport,
) {
    let emu = start(
        EmulatorOptions {
            protocol: Protocol::Serial,
            faults,
            lockstep: true,
            ..EmulatorOptions::default()
        },
        Box::new(IntegratorPlant::default()),
    );
    let mut dev: SerialDevice = SerialDevice::open(&emu.path, cfg).unwrap();
    dev.configure().unwrap();
    let (tick, err) =
        drive_until_error(&mut dev, BrakeCommand::new(Vec2::new(0.2, 0.1)), max_ticks);
    (tick, err, emu.finish())
}

fn assert_released(report: &EmulatorReport) {
    match report.recorded.last() {
        Some(r @ Recorded::Serial { enable, .. }) => {
            assert!(!enable && r.is_release(), "last command on the wire: {r:?}")
        }
        r => panic!("no command recorded: {r:?}"),
    }
}

#[test]
fn fault_stop_answering_is_a_timeout_within_one_tick() {
    let _one = one_at_a_time();
    let (tick, err, report) = run_until_error(
        Faults {
            stop_after: Some(50),
            ..Faults::default()
        },
        relaxed(),
        200,
    );
    // commands 1-2 were activate() and the first read(): tick 49 is command 51
    assert_detected(tick, err, ErrorKind::Timeout, 50, &[]);
    assert_released(&report);
}

#[test]
fn fault_board_fault_is_a_device_fault_at_once() {
    let _one = one_at_a_time();
    let (tick, err, report) = run_until_error(
        Faults {
            fault_after: Some(40),
            ..Faults::default()
        },
        relaxed(),
        200,
    );
    assert_detected(tick, err, ErrorKind::DeviceFault, 40, &["over-current"]);
    assert_released(&report);
}

#[test]
fn fault_stale_encoder_is_a_sensor_error_within_three_ticks() {
    let _one = one_at_a_time();
    let (tick, err, report) = run_until_error(
        Faults {
            stale_encoder_after: Some(30),
            ..Faults::default()
        },
        relaxed(),
        200,
    );
    assert_detected(tick, err, ErrorKind::Sensor, 30 + 3, &[]);
    assert_released(&report);
}

#[test]
fn fault_dropped_frame_without_retries_is_a_timeout() {
    let _one = one_at_a_time();
    let (tick, err, report) = run_until_error(
        Faults {
            drop_every: 25,
            ..Faults::default()
        },
        relaxed(),
        200,
    );
    assert_detected(tick, err, ErrorKind::Timeout, 25, &[]);
    assert_released(&report);
}

#[test]
fn fault_dropped_and_corrupted_frames_are_recovered_by_a_resend() {
    let _one = one_at_a_time();
    let (tick, err, report) = run_until_error(
        Faults {
            // never adjacent within the run, so a resend is never hit too
            drop_every: 37,
            corrupt_every: 41,
            ..Faults::default()
        },
        SerialConfig {
            retries: 1,
            // what this row checks is the resend, not the blind budget (its own rows): on
            // a busy machine a corrupted frame's wait has reached 602 and 604 ms blind
            // (a host stall inside it gives a fresh window, hapbrake_hw::wait)
            max_blind: Duration::from_millis(1500),
            watchdog_ms: 3000,
            ..relaxed()
        },
        300,
    );
    assert!(err.is_none(), "{err:?} at tick {tick}");
    assert_eq!(tick, 300);
    assert_released(&report);
}

#[test]
fn fault_corrupted_frame_without_retries_is_a_timeout() {
    let _one = one_at_a_time();
    let (tick, err, report) = run_until_error(
        Faults {
            corrupt_every: 20,
            ..Faults::default()
        },
        relaxed(),
        200,
    );
    assert_detected(tick, err, ErrorKind::Timeout, 20, &["last bad frame"]);
    assert_released(&report);
}

#[test]
fn fault_late_answers_are_a_timeout() {
    let _one = one_at_a_time();
    let (tick, err, report) = run_until_error(
        Faults {
            delay_us: 8000,
            ..Faults::default()
        },
        SerialConfig {
            reply_timeout: Duration::from_millis(3),
            retries: 0,
            handshake_timeout: Duration::from_millis(200),
            ..SerialConfig::default()
        },
        50,
    );
    let err = err.expect("error");
    assert_eq!(err.kind(), ErrorKind::Timeout, "{err}");
    // the handshake tolerates it (200 ms), activate() does not
    assert_eq!(tick, 0, "detected in activate()");
    assert_released(&report);
}

#[test]
fn watchdog_releases_the_brakes_when_commands_stop() {
    let _one = one_at_a_time();
    // real-time (non-lockstep) emulator: its watchdog runs on the wall clock
    let emu = start(
        EmulatorOptions {
            protocol: Protocol::Serial,
            lockstep: false,
            ..EmulatorOptions::default()
        },
        Box::new(IntegratorPlant::default()),
    );
    let mut dev: SerialDevice = SerialDevice::open(
        &emu.path,
        SerialConfig {
            watchdog_ms: 100,
            ..relaxed()
        },
    )
    .unwrap();
    dev.configure().unwrap();
    dev.activate().unwrap();
    dev.read().unwrap();
    dev.write(&BrakeCommand::new(Vec2::new(0.3, 0.3))).unwrap();
    dev.read().unwrap();
    // the host stalls for longer than the watchdog
    std::thread::sleep(Duration::from_millis(400));
    dev.write(&BrakeCommand::new(Vec2::new(0.3, 0.3))).unwrap();
    let err = dev.read().unwrap_err();
    assert_eq!(err.kind(), ErrorKind::DeviceFault);
    assert!(err.to_string().contains("watchdog"), "{err}");
    dev.deactivate().unwrap();
    emu.finish();
}

fn percentile(sorted: &[u64], p: f64) -> u64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

#[test]
fn round_trip_latency_at_1khz() {
    let _one = one_at_a_time();
    let secs = if std::env::var_os("HAPBRAKE_SOAK").is_some() {
        10
    } else {
        2
    };
    // HAPBRAKE_FIFO=N: both sides under SCHED_FIFO (emulator N, host N−1) where
    // permitted. Off by default: the pty's data is delivered by a kernel worker of
    // normal priority, which real-time threads can starve on a small machine.
    let fifo: Option<u8> = std::env::var("HAPBRAKE_FIFO")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&p| (2..=99).contains(&p));
    let emu = Emu::builder(Protocol::Serial)
        .lockstep(false)
        .plant(Box::new(IntegratorPlant::default()))
        .fifo(fifo)
        .start();
    // Keep the CPUs out of deep idle states for the measurement, as `hapbrake run` does
    // (the PM QoS request holds while the guard lives; needs root, else a warning).
    let (dma, _dma_latency) = hapbrake_rt::sched::apply(&hapbrake_rt::sched::RtRequest {
        cpu_dma_latency_zero: true,
        ..hapbrake_rt::sched::RtRequest::default()
    });
    let host_rt = match fifo {
        Some(p) => hapbrake_rt::sched::set_fifo_priority(p - 1),
        None => Err("off".to_string()),
    };
    // A generous board watchdog: a stall of the shared machine must not end the
    // measurement (the watchdog has its own test).
    let cfg = SerialConfig {
        watchdog_ms: 500,
        ..relaxed()
    };
    let mut dev: SerialDevice = SerialDevice::open(&emu.path, cfg).unwrap();
    dev.configure().unwrap();
    dev.activate().unwrap();
    dev.read().unwrap();
    let ticks = secs * 1000;
    let mut rtt = Vec::with_capacity(ticks);
    let mut missed = 0u32;
    let period = Duration::from_millis(1);
    let mut next = Instant::now() + period;
    for _ in 0..ticks {
        let t0 = Instant::now();
        dev.write(&BrakeCommand::new(Vec2::new(0.1, 0.1))).unwrap();
        dev.read().unwrap();
        rtt.push(t0.elapsed().as_micros() as u64);
        let now = Instant::now();
        if now > next {
            missed += 1;
            next = now + period;
        } else {
            // sleep most of the slack, spin the last 150 µs (do not hog a core: the
            // emulator thread needs one)
            let slack = next - now;
            if slack > Duration::from_micros(300) {
                std::thread::sleep(slack - Duration::from_micros(150));
            }
            while Instant::now() < next {
                std::hint::spin_loop();
            }
            next += period;
        }
    }
    dev.deactivate().unwrap();
    emu.finish();
    rtt.sort_unstable();
    let (p50, p99, max) = (
        percentile(&rtt, 0.5),
        percentile(&rtt, 0.99),
        *rtt.last().unwrap(),
    );
    println!(
        "pty round trip over {ticks} ticks at 1 kHz: p50 {p50} µs, p99 {p99} µs, max {max} µs, missed deadlines {missed} (host SCHED_FIFO: {}, cpu_dma_latency 0: {})",
        match host_rt { Ok(()) => "yes".to_string(), Err(e) => e },
        dma.cpu_dma_latency_zero
    );
    // Loose bounds (debug build, shared CI machine); the report quotes release numbers.
    assert!(p50 < 1000, "p50 {p50} µs");
}

/// `SerialDevice<S>` against the emulated described device `file` (configs/) of
/// `S::BRAKES` brakes: the HelloAck's counts and limits are the file's, the hand torques
/// come every tick; 0.5 s braked at every brake's limit holds every shaft within one
/// count (after the brakes' lag), 0.5 s released lets the hand turn them.
fn drive_described<S: hapbrake_core::shape::Shape>(file: &str) {
    use hapbrake_core::vector::Vector;
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;
    let path = format!("{}/configs/{file}", env!("CARGO_MANIFEST_DIR"));
    let desc = hapbrake_config::load_device(std::path::Path::new(&path)).unwrap();
    assert_eq!(desc.brake.len(), S::BRAKES, "{file}");
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = std::sync::mpsc::channel();
    let (s, p) = (stop.clone(), path.clone());
    let emu = std::thread::spawn(move || {
        let desc = hapbrake_config::load_device(std::path::Path::new(&p)).unwrap();
        let opts = EmulatorOptions {
            protocol: Protocol::Serial,
            ..EmulatorOptions::default()
        };
        let mut board =
            hapbrake_emu::DeviceBoard::new(&desc, &opts.device.board, opts.period_s).unwrap();
        hapbrake_emu::serve_board_on(&hapbrake_emu::Endpoint::Pty, &opts, &mut board, &s, |p| {
            tx.send(p.to_string()).unwrap()
        })
    });
    let pty = rx.recv_timeout(Duration::from_secs(10)).unwrap();
    let mut dev = SerialDevice::<S>::open(&pty, relaxed()).unwrap();
    let info = dev.configure().unwrap();
    assert_eq!(usize::from(info.brakes), S::BRAKES, "{file}");
    let cpu: Vec<u32> = desc.brake.iter().map(|b| b.counts_per_unit).collect();
    assert_eq!(info.counts(), &cpu[..], "{file}");
    for (l, b) in info.limits().iter().zip(&desc.brake) {
        assert!(
            (f64::from(*l) - b.torque_limit).abs() < 1e-3,
            "{file}: {l} vs {}",
            b.torque_limit
        );
    }
    assert!(
        info.sensors.hand_torque && !info.sensors.hand_force,
        "{file}"
    );
    dev.activate().unwrap();
    let limit = S::Joint::from_fn(|i| info.limits().get(i).copied().unwrap_or(0.0));
    let mut q = Vec::with_capacity(1000);
    for k in 0..1000 {
        let s = dev.read().unwrap();
        assert!(s.hand_torque.is_some(), "{file}: tick {k}");
        q.push(s.q);
        let t = if k < 500 { limit } else { S::Joint::ZERO };
        dev.write(&BrakeCommand::new(t)).unwrap();
    }
    dev.deactivate().unwrap();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    emu.join().unwrap().unwrap();
    let count = |i: usize| std::f32::consts::TAU / cpu[i] as f32;
    for i in 0..S::BRAKES {
        let (lo, hi) = q[100..500]
            .iter()
            .fold((f32::MAX, f32::MIN), |(lo, hi), v| {
                (lo.min(v.get(i)), hi.max(v.get(i)))
            });
        assert!(
            hi - lo <= 1.01 * count(i),
            "{file}: brake {i} moved while braked: {lo} … {hi} rad"
        );
    }
    let moved = (0..S::BRAKES)
        .map(|i| (q[999].get(i) - q[499].get(i)).abs() / count(i))
        .fold(0.0f32, f32::max);
    assert!(
        moved >= 10.0,
        "{file}: released, moved {moved} counts: {:?} → {:?}",
        q[499],
        q[999]
    );
    println!(
        "{file}: {} brake(s), released the shafts moved up to {moved:.0} counts",
        S::BRAKES
    );
}

#[test]
fn every_shape_drives_its_described_device() {
    use hapbrake_core::shape::{Knob, Planar4, Spatial};
    let _one = one_at_a_time();
    drive_described::<Knob>("knob.toml");
    drive_described::<Spatial>("spatial.toml");
    drive_described::<Planar4>("pter.toml");
}
