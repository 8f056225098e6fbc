//! The real-time loop of `hapbrake run` against a mock clock and a mock device.
//!
//! Index:
//! - `ticks_run_read_step_write_in_order`: thousands of ticks in milliseconds; the
//!   device sees configure, activate, (read, write)×N, release, deactivate.
//! - `every_sample_is_logged_or_counted_as_dropped`: the ring-buffer handoff, with and
//!   without a logger keeping up.
//! - `fault_*`: each fault releases the brakes (the mock records the release), keeps
//!   every sample up to and including the faulting tick, and maps to its exit code.
//! - `timing_statistics_*`: lateness and compute histograms from the mock clock.
//! - `a_stall_*`, `a_slow_device_*`: a stall of the host (resume, stop) vs a slow device;
//!   `fault_a_declared_sensor_*`, `fault_a_device_clock_*`, `a_read_cut_short_*`,
//!   `a_failing_log_*`: issue 13's loop-level cases on the mock.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use hapbrake_cli::ExitCode;
use hapbrake_core::guard::{GuardAction, GuardConfig};
use hapbrake_core::plausibility::Implausible;
use hapbrake_core::{
    AnyEnvironment, AnyKinematics, BrakeCommand, Controller, ControllerConfig, ControllerKind,
    Device, DeviceError, DeviceInfo, ErrorKind, PlaneWall, Sensors, TwoLink, Vec2,
};
use hapbrake_rt::{
    self as rt, run_session, ExitReason, Fault, LoggerOptions, LoopParams, MockClock, Phase,
    SafetyLimits, Schedule, SessionReport, TimingStats,
};

const PERIOD_NS: u64 = 1_000_000;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Event {
    Configure,
    Activate,
    Read(u64),
    Write(BrakeCommand),
    Deactivate,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct MockError(ErrorKind);

impl DeviceError for MockError {
    fn kind(&self) -> ErrorKind {
        self.0
    }
}

impl std::fmt::Display for MockError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "mock {:?}", self.0)
    }
}

type Script = Box<dyn FnMut(u64) -> Result<Sensors, MockError>>;

/// A two-link arm whose sensors come from a script; records every call.
struct MockDevice {
    events: Vec<Event>,
    reads: u64,
    script: Script,
    fail_configure: bool,
    fail_write_at: Option<u64>,
    info: DeviceInfo,
    stop_at: Option<(u64, Arc<AtomicBool>)>,
}

/// Joint angles of a comfortable, non-singular pose of a 0.15/0.15 m two-link arm.
const Q0: Vec2 = Vec2::new(0.5, 1.0);

fn steady(k: u64) -> Sensors {
    // A slow sweep of joint 1: 0.2 mrad per tick.
    let q = Q0 + Vec2::new(k as f32 * 2e-4, 0.0);
    Sensors {
        timestamp_us: k * 1000,
        q,
        qdot: Vec2::new(0.2, 0.0),
        hand_torque: Some(Vec2::new(0.1, 0.1)),
        hand_force: None,
    }
}

impl MockDevice {
    fn new(script: impl FnMut(u64) -> Result<Sensors, MockError> + 'static) -> Self {
        MockDevice {
            events: Vec::with_capacity(32_000),
            reads: 0,
            script: Box::new(script),
            fail_configure: false,
            fail_write_at: None,
            info: DeviceInfo {
                protocol_version: 1,
                brakes: 2,
                counts_per_rev: DeviceInfo::per_brake(&[16384, 16384], &[]).0,
                torque_limit: DeviceInfo::per_brake(&[], &[0.565, 0.565]).1,
                sensors: hapbrake_core::SensorSet {
                    hand_torque: true,
                    hand_force: false,
                },
            },
            stop_at: None,
        }
    }

    fn writes(&self) -> impl Iterator<Item = &BrakeCommand> {
        self.events.iter().filter_map(|e| match e {
            Event::Write(c) => Some(c),
            _ => None,
        })
    }

    /// The brakes were released: the last write is a release and deactivate came last.
    fn assert_released(&self) {
        assert_eq!(
            self.events.last(),
            Some(&Event::Deactivate),
            "deactivate last"
        );
        let last_write = self.writes().last().copied();
        assert!(
            last_write.is_none_or(|c| c.is_release()),
            "last write {last_write:?}"
        );
    }
}

impl Device for MockDevice {
    type Error = MockError;
    fn configure(&mut self) -> Result<DeviceInfo, MockError> {
        self.events.push(Event::Configure);
        if self.fail_configure {
            Err(MockError(ErrorKind::Timeout))
        } else {
            Ok(self.info)
        }
    }
    fn activate(&mut self) -> Result<(), MockError> {
        self.events.push(Event::Activate);
        Ok(())
    }
    fn read(&mut self) -> Result<Sensors, MockError> {
        let k = self.reads;
        self.reads += 1;
        self.events.push(Event::Read(k));
        if let Some((at, flag)) = &self.stop_at {
            if k == *at {
                flag.store(true, Ordering::Relaxed);
            }
        }
        (self.script)(k)
    }
    fn write(&mut self, c: &BrakeCommand) -> Result<(), MockError> {
        self.events.push(Event::Write(*c));
        let k = self.reads.saturating_sub(1);
        if self.fail_write_at == Some(k) && !c.is_release() {
            return Err(MockError(ErrorKind::Disconnected));
        }
        Ok(())
    }
    fn deactivate(&mut self) -> Result<(), MockError> {
        self.events.push(Event::Deactivate);
        Ok(())
    }
}

fn controller(kind: ControllerKind) -> Controller<AnyKinematics, AnyEnvironment> {
    // A wall the sweep runs into, so that brakes are commanded.
    let env = AnyEnvironment::Plane(PlaneWall::new(Vec2::new(0.0, 0.2), Vec2::Y, 2000.0, 0.0));
    let cfg = ControllerConfig {
        kind,
        ..ControllerConfig::PAPER
    };
    Controller::new(AnyKinematics::TwoLink(TwoLink::new(0.15, 0.15)), env, cfg).unwrap()
}

fn params(max_ticks: u64) -> LoopParams {
    LoopParams {
        period_ns: PERIOD_NS,
        max_ticks: Some(max_ticks),
        schedule: Schedule::Absolute,
        limits: SafetyLimits::default(),
        guard: Some(GuardConfig::default()),
        ..LoopParams::default()
    }
}

struct Run {
    report: SessionReport<MockError>,
    dev: MockDevice,
    csv: String,
    received: u64,
    dropped: u64,
    stats: TimingStats,
    log: rt::LoggerReport,
}

/// A `Write` that appends into shared memory, so the test can read what the logger wrote.
#[derive(Clone, Default)]
struct SharedBuf(Arc<Mutex<Vec<u8>>>);

impl std::io::Write for SharedBuf {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

fn run_with(
    dev: MockDevice,
    clock: MockClock,
    p: LoopParams,
    kind: ControllerKind,
    capacity: usize,
    stop: Arc<AtomicBool>,
) -> Run {
    let buf = SharedBuf::default();
    let run = run_into(
        dev,
        clock,
        p,
        kind,
        capacity,
        stop,
        Box::new(rt::telemetry::NoTruncate(buf.clone())),
    );
    assert!(run.log.io_error.is_none());
    let csv = String::from_utf8(buf.0.lock().unwrap().clone()).unwrap();
    Run { csv, ..run }
}

/// [`run_with`] logging into `sink`; `csv` is left empty.
fn run_into(
    mut dev: MockDevice,
    mut clock: MockClock,
    p: LoopParams,
    kind: ControllerKind,
    capacity: usize,
    stop: Arc<AtomicBool>,
    sink: Box<dyn rt::LogSink>,
) -> Run {
    let mut ctrl = controller(kind);
    let (mut tx, rx, dropped) = rt::channel(capacity);
    let logger = rt::spawn_logger(
        rx,
        LoggerOptions {
            csv: Some(sink),
            status: false,
            dropped: dropped.clone(),
            progress: tx.progress(),
            tap: None,
            scene: false,
        },
    )
    .unwrap();
    let mut stats = TimingStats::default();
    let report = run_session(
        &mut dev,
        &mut ctrl,
        &mut clock,
        &p,
        &stop,
        &mut tx,
        &mut stats,
        |info| {
            rt::check_device(
                info,
                &rt::DeviceExpectation::planar([0.565, 0.565], [16384, 16384]),
            )
        },
        rt::no_truth,
    );
    drop(tx);
    let log = logger.join().unwrap();
    Run {
        report,
        dev,
        csv: String::new(),
        received: log.received,
        dropped: dropped.load(Ordering::Relaxed),
        stats,
        log,
    }
}

fn run(dev: MockDevice, ticks: u64) -> Run {
    run_with(
        dev,
        MockClock::new(0),
        params(ticks),
        ControllerKind::Indirect,
        1 << 16,
        Arc::new(AtomicBool::new(false)),
    )
}

/// The `tick` column of the CSV.
fn logged_ticks(csv: &str) -> Vec<u64> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "tick").unwrap();
    lines
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn ticks_run_read_step_write_in_order() {
    let n = 5000;
    let r = run(MockDevice::new(|k| Ok(steady(k))), n);
    assert_eq!(r.report.reason, ExitReason::Completed);
    assert_eq!(ExitCode::from(&r.report.reason), ExitCode::Success);
    let o = r.report.outcome.as_ref().unwrap();
    assert_eq!(o.ticks, n);
    assert_eq!(o.missed_deadlines, 0);
    let ev = &r.dev.events;
    assert_eq!(&ev[..2], &[Event::Configure, Event::Activate]);
    for k in 0..n as usize {
        assert_eq!(ev[2 + 2 * k], Event::Read(k as u64), "tick {k}");
        assert!(matches!(ev[3 + 2 * k], Event::Write(_)), "tick {k}");
    }
    assert_eq!(ev.len(), 2 + 2 * n as usize + 2);
    r.dev.assert_released();
    // The sweep reaches the wall: some brakes were really commanded.
    assert!(r.dev.writes().any(|c| !c.is_release()));
    // Every sample reached the log, in order.
    assert_eq!(logged_ticks(&r.csv), (0..n).collect::<Vec<_>>());
    assert_eq!(r.received, n);
    assert_eq!(r.dropped, 0);
}

#[test]
fn every_sample_is_logged_or_counted_as_dropped() {
    // A tiny buffer and a fast loop: the logger cannot keep up with the mock clock.
    let n = 20_000;
    let r = run_with(
        // the sweep repeats, the device's clock goes on (a clock that ran back with the
        // sweep would be a fault: `Implausible::TimeBackwards`)
        MockDevice::new(|k| {
            Ok(Sensors {
                timestamp_us: k * 1000,
                ..steady(k % 1000)
            })
        }),
        MockClock::new(0),
        LoopParams {
            limits: SafetyLimits {
                max_q_jump_rad: 10.0,
                ..SafetyLimits::default()
            },
            ..params(n)
        },
        ControllerKind::Basic,
        16,
        Arc::new(AtomicBool::new(false)),
    );
    assert_eq!(r.report.reason, ExitReason::Completed);
    assert_eq!(
        r.received + r.dropped,
        n,
        "received {} dropped {}",
        r.received,
        r.dropped
    );
    assert!(r.dropped > 0, "the 16-sample buffer should have overflowed");
    let logged = logged_ticks(&r.csv);
    assert_eq!(logged.len() as u64, r.received);
    assert!(logged.windows(2).all(|w| w[0] < w[1]), "order kept");
}

/// Common checks of a fault: reason, exit code, release, log up to the faulting tick.
fn assert_fault(r: &Run, expect: impl Fn(&ExitReason) -> bool, code: ExitCode, logged: u64) {
    assert!(expect(&r.report.reason), "reason {:?}", r.report.reason);
    assert_eq!(ExitCode::from(&r.report.reason), code);
    r.dev.assert_released();
    assert_eq!(logged_ticks(&r.csv), (0..logged).collect::<Vec<_>>());
    assert_eq!(r.dropped, 0);
}

#[test]
fn fault_nan_sensor_releases() {
    let r = run(
        MockDevice::new(|k| {
            let mut s = steady(k);
            if k == 100 {
                s.qdot.x = f32::NAN;
            }
            Ok(s)
        }),
        1000,
    );
    assert_fault(
        &r,
        |x| *x == ExitReason::Fault(Fault::Implausible(Implausible::NotFinite)),
        ExitCode::Fault,
        101,
    );
    // The faulting tick itself wrote a release.
    let writes: Vec<_> = r.dev.writes().collect();
    assert!(writes[100].is_release());
}

#[test]
fn fault_sensor_jump_releases() {
    let r = run(
        MockDevice::new(|k| {
            let mut s = steady(k);
            if k == 250 {
                s.q.y += 0.6;
            }
            Ok(s)
        }),
        1000,
    );
    assert_fault(
        &r,
        |x| {
            matches!(
                x,
                ExitReason::Fault(Fault::Implausible(Implausible::Jump { joint: 1, .. }))
            )
        },
        ExitCode::Fault,
        251,
    );
}

#[test]
fn fault_implausible_speed_releases() {
    let r = run(
        MockDevice::new(|k| {
            let mut s = steady(k);
            if k == 40 {
                s.qdot.x = 1.0e4;
            }
            Ok(s)
        }),
        1000,
    );
    assert_fault(
        &r,
        |x| {
            matches!(
                x,
                ExitReason::Fault(Fault::Implausible(Implausible::Speed { joint: 0, .. }))
            )
        },
        ExitCode::Fault,
        41,
    );
}

#[test]
fn fault_leaving_the_workspace_releases() {
    let mut dev = MockDevice::new(|k| {
        let mut s = steady(k);
        if k >= 300 {
            s.q.x += 0.3; // within the jump bound, outside the box below
        }
        Ok(s)
    });
    dev.events.clear();
    let start = TwoLink::new(0.15, 0.15);
    let x0 = hapbrake_core::Kinematics::position(&start, Q0);
    let r = run_with(
        dev,
        MockClock::new(0),
        LoopParams {
            limits: SafetyLimits {
                workspace_min: x0 - Vec2::splat(0.03),
                workspace_max: x0 + Vec2::splat(0.03),
                ..SafetyLimits::default()
            },
            ..params(1000)
        },
        ControllerKind::Indirect,
        1 << 16,
        Arc::new(AtomicBool::new(false)),
    );
    assert_fault(
        &r,
        |x| {
            matches!(
                x,
                ExitReason::Fault(Fault::Implausible(Implausible::Workspace { .. }))
            )
        },
        ExitCode::Fault,
        301,
    );
}

#[test]
fn fault_singular_configuration_releases() {
    // Stretch the elbow: q2 goes 1.0 → 0 in 1000 ticks (1 mrad per tick).
    let r = run(
        MockDevice::new(|k| {
            let mut s = steady(0);
            s.q.y = 1.0 - k as f32 * 1e-3;
            Ok(s)
        }),
        2000,
    );
    assert!(
        matches!(r.report.reason, ExitReason::Fault(Fault::Singular { .. })),
        "{:?}",
        r.report.reason
    );
    let ticks = r.report.outcome.as_ref().unwrap().ticks;
    assert!((980..=1001).contains(&ticks), "{ticks}");
    assert_fault(
        &r,
        |x| matches!(x, ExitReason::Fault(Fault::Singular { .. })),
        ExitCode::Fault,
        ticks,
    );
}

#[test]
fn fault_device_read_error_releases() {
    let r = run(
        MockDevice::new(|k| {
            if k == 100 {
                Err(MockError(ErrorKind::Timeout))
            } else {
                Ok(steady(k))
            }
        }),
        1000,
    );
    assert_fault(
        &r,
        |x| {
            *x == ExitReason::Fault(Fault::Device {
                phase: Phase::Read,
                kind: ErrorKind::Timeout,
            })
        },
        ExitCode::Device,
        100,
    );
    assert_eq!(r.report.device_error, Some(MockError(ErrorKind::Timeout)));
}

#[test]
fn fault_device_write_error_releases() {
    let mut dev = MockDevice::new(|k| Ok(steady(k)));
    // Fail the first non-release write after tick 500.
    dev.fail_write_at = Some(500);
    let r = run(dev, 1000);
    // Tick 500 may write a release (no contact yet); then no error and the run completes.
    match r.report.reason {
        ExitReason::Fault(Fault::Device {
            phase: Phase::Write,
            kind: ErrorKind::Disconnected,
        }) => assert_fault(&r, |_| true, ExitCode::Device, 501),
        other => panic!("tick 500 should command the brakes: {other:?}"),
    }
}

#[test]
fn fault_consecutive_missed_deadlines_releases() {
    // From the 200th sleep on, every wake-up is 1.5 periods late.
    let clock = MockClock::new(0).with_lateness(|i| if i >= 200 { 1_500_000 } else { 0 });
    let r = run_with(
        MockDevice::new(|k| Ok(steady(k))),
        clock,
        LoopParams {
            limits: SafetyLimits {
                max_consecutive_misses: 10,
                ..SafetyLimits::default()
            },
            ..params(1000)
        },
        ControllerKind::Indirect,
        1 << 16,
        Arc::new(AtomicBool::new(false)),
    );
    assert_fault(
        &r,
        |x| *x == ExitReason::Fault(Fault::DeadlineMisses { consecutive: 10 }),
        ExitCode::Fault,
        210,
    );
    assert_eq!(r.report.outcome.as_ref().unwrap().missed_deadlines, 10);
}

#[test]
fn isolated_misses_are_counted_not_fatal() {
    let clock = MockClock::new(0).with_lateness(|i| if i % 100 == 7 { 1_200_000 } else { 0 });
    let r = run_with(
        MockDevice::new(|k| Ok(steady(k))),
        clock,
        params(1000),
        ControllerKind::Indirect,
        1 << 16,
        Arc::new(AtomicBool::new(false)),
    );
    assert_eq!(r.report.reason, ExitReason::Completed);
    assert_eq!(r.report.outcome.as_ref().unwrap().missed_deadlines, 10);
    assert_eq!(r.stats.lateness.max(), 1_200_000);
}

#[test]
fn signal_flag_interrupts_and_releases() {
    let stop = Arc::new(AtomicBool::new(false));
    let mut dev = MockDevice::new(|k| Ok(steady(k)));
    dev.stop_at = Some((300, stop.clone()));
    let r = run_with(
        dev,
        MockClock::new(0),
        LoopParams {
            max_ticks: None,
            ..params(0)
        },
        ControllerKind::Indirect,
        1 << 16,
        stop,
    );
    assert_eq!(r.report.reason, ExitReason::Interrupted);
    assert_eq!(ExitCode::from(&r.report.reason), ExitCode::Interrupted);
    r.dev.assert_released();
    assert_eq!(logged_ticks(&r.csv), (0..301).collect::<Vec<_>>());
}

/// The command written after read `k`.
fn write_after(dev: &MockDevice, k: u64) -> BrakeCommand {
    let i = dev
        .events
        .iter()
        .position(|e| *e == Event::Read(k))
        .expect("the read");
    match dev.events.get(i + 1) {
        Some(Event::Write(c)) => *c,
        e => panic!("after read {k}: {e:?}"),
    }
}

/// Issue 13 item 10: one 12 ms stall of the host (the VM paused) is not a fault: the
/// stall tick releases, the loop re-synchronises and re-phases, and goes on — no burst of
/// catch-up ticks, one missed deadline, the stall counted. (Before: 12 catch-up misses,
/// `max_consecutive_misses = 10`, exit 4.)
#[test]
fn a_stall_releases_then_resumes_without_a_burst() {
    let clock = MockClock::new(0).with_lateness(|i| if i == 500 { 12_000_000 } else { 0 });
    let r = run_with(
        MockDevice::new(|k| Ok(steady(k))),
        clock,
        LoopParams {
            limits: SafetyLimits {
                max_consecutive_misses: 10,
                ..SafetyLimits::default()
            },
            ..params(1000)
        },
        ControllerKind::Indirect,
        1 << 16,
        Arc::new(AtomicBool::new(false)),
    );
    assert_eq!(r.report.reason, ExitReason::Completed);
    let o = r.report.outcome.as_ref().unwrap();
    assert_eq!((o.ticks, o.stalls, o.missed_deadlines), (1000, 1, 1));
    assert!(o.max_stall_ns >= 12_000_000, "{}", o.max_stall_ns);
    // braking before and after, the release on the stall tick itself
    assert!(!write_after(&r.dev, 499).is_release(), "braking before");
    assert!(
        write_after(&r.dev, 500).is_release(),
        "the stall tick releases"
    );
    assert!(
        (510..1000).any(|k| !write_after(&r.dev, k).is_release()),
        "resumed braking"
    );
    r.dev.assert_released();
    assert_eq!(logged_ticks(&r.csv), (0..1000).collect::<Vec<_>>());
    // the tick after the stall starts afresh: no velocity across the pause
    let v_after = {
        let mut lines = r.csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = header.iter().position(|h| *h == "vx").unwrap();
        let row = lines.nth(501).unwrap();
        row.split(',').nth(col).unwrap().parse::<f64>().unwrap()
    };
    assert_eq!(v_after, 0.0, "the controller was re-synchronised");
}

#[test]
fn a_stall_with_on_stall_stop_is_a_fault() {
    let clock = MockClock::new(0).with_lateness(|i| if i == 500 { 12_000_000 } else { 0 });
    let r = run_with(
        MockDevice::new(|k| Ok(steady(k))),
        clock,
        LoopParams {
            stall: rt::StallPolicy {
                periods: 5,
                action: rt::OnStall::Stop,
            },
            ..params(1000)
        },
        ControllerKind::Indirect,
        1 << 16,
        Arc::new(AtomicBool::new(false)),
    );
    assert_fault(
        &r,
        |x| matches!(x, ExitReason::Fault(Fault::Stall { periods: 5, late_ns }) if *late_ns >= 12_000_000),
        ExitCode::Fault,
        501,
    );
    assert!(write_after(&r.dev, 500).is_release());
}

/// A slow device is not a stall: every tick misses, and the misses end the run even
/// though the lateness keeps crossing the stall threshold.
#[test]
fn a_slow_device_still_ends_as_consecutive_misses() {
    // every wake-up 2 periods late: each tick is a miss, and with the absolute schedule the
    // lateness grows until it is a stall, which re-phases, and so on
    let clock = MockClock::new(0).with_lateness(|i| if i >= 200 { 2_000_000 } else { 0 });
    let r = run_with(
        MockDevice::new(|k| Ok(steady(k))),
        clock,
        LoopParams {
            limits: SafetyLimits {
                max_consecutive_misses: 50,
                ..SafetyLimits::default()
            },
            ..params(5000)
        },
        ControllerKind::Indirect,
        1 << 16,
        Arc::new(AtomicBool::new(false)),
    );
    assert!(
        matches!(
            r.report.reason,
            ExitReason::Fault(Fault::DeadlineMisses { consecutive: 50 })
        ),
        "{:?}",
        r.report.reason
    );
    assert!(r.report.outcome.as_ref().unwrap().stalls > 0);
    r.dev.assert_released();
}

/// Issue 13 item 3: a sensor the device declared that disappears from the samples.
#[test]
fn fault_a_declared_sensor_that_disappears() {
    let r = run(
        MockDevice::new(|k| {
            let mut s = steady(k);
            if k >= 300 {
                s.hand_torque = None;
            }
            Ok(s)
        }),
        1000,
    );
    assert_fault(
        &r,
        |x| {
            *x == ExitReason::Fault(Fault::Implausible(Implausible::SensorMissing {
                sensor: "hand torque",
            }))
        },
        ExitCode::Fault,
        301,
    );
    assert!(write_after(&r.dev, 300).is_release());
}

/// Issue 13 item 3: the device's clock runs backwards.
#[test]
fn fault_a_device_clock_running_backwards() {
    let r = run(
        MockDevice::new(|k| {
            let mut s = steady(k);
            if k >= 300 {
                s.timestamp_us = 299_000 - (k - 299) * 1000;
            }
            Ok(s)
        }),
        1000,
    );
    assert_fault(
        &r,
        |x| {
            matches!(
                x,
                ExitReason::Fault(Fault::Implausible(Implausible::TimeBackwards { .. }))
            )
        },
        ExitCode::Fault,
        301,
    );
}

/// Issue 13 item 2: a read that a signal cut short ends the run as interrupted (exit 5),
/// not as a device error.
#[test]
fn a_read_cut_short_by_a_signal_is_an_interrupt() {
    let r = run(
        MockDevice::new(|k| {
            if k == 300 {
                Err(MockError(ErrorKind::Interrupted))
            } else {
                Ok(steady(k))
            }
        }),
        1000,
    );
    assert_eq!(r.report.reason, ExitReason::Interrupted);
    assert_eq!(ExitCode::from(&r.report.reason), ExitCode::Interrupted);
    assert!(r.report.device_error.is_none());
    r.dev.assert_released();
    assert_eq!(logged_ticks(&r.csv), (0..300).collect::<Vec<_>>());
}

/// A sink that fails every write (a `/dev/full`).
struct Full;

impl std::io::Write for Full {
    fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
        Err(std::io::Error::from_raw_os_error(28))
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Issue 13 item 5: a log that cannot be written stops the run (`on_log_error = stop`)
/// or not (`continue`); either way the count of rows written is what reached it: none.
#[test]
fn a_failing_log_stops_the_run_or_not() {
    let r = run_into(
        MockDevice::new(|k| Ok(steady(k))),
        MockClock::new(0),
        LoopParams {
            max_ticks: None,
            ..params(0)
        },
        ControllerKind::Indirect,
        1 << 16,
        Arc::new(AtomicBool::new(false)),
        Box::new(rt::telemetry::NoTruncate(Full)),
    );
    assert_eq!(r.report.reason, ExitReason::LogFailed);
    assert_eq!(ExitCode::from(&r.report.reason), ExitCode::Failure);
    assert_eq!(r.report.reason.label(), "log_error");
    r.dev.assert_released();
    assert_eq!(r.log.written, 0);
    assert!(r.log.io_error.is_some());
    let r = run_into(
        MockDevice::new(|k| Ok(steady(k))),
        MockClock::new(0),
        LoopParams {
            on_log_error: rt::OnLogError::Continue,
            ..params(3000)
        },
        ControllerKind::Indirect,
        1 << 16,
        Arc::new(AtomicBool::new(false)),
        Box::new(rt::telemetry::NoTruncate(Full)),
    );
    assert_eq!(r.report.reason, ExitReason::Completed);
    assert_eq!(r.report.outcome.as_ref().unwrap().ticks, 3000);
    assert_eq!(r.log.written, 0);
}

#[test]
fn fault_missing_hand_force_releases() {
    let r = run_with(
        MockDevice::new(|k| Ok(steady(k))),
        MockClock::new(0),
        params(1000),
        ControllerKind::Direct,
        1 << 16,
        Arc::new(AtomicBool::new(false)),
    );
    // The direct controller needs a hand force as soon as it is asked for α (contact).
    assert!(
        matches!(r.report.reason, ExitReason::Fault(Fault::MissingHandForce)),
        "{:?}",
        r.report.reason
    );
    let ticks = r.report.outcome.as_ref().unwrap().ticks;
    assert_fault(&r, |_| true, ExitCode::Fault, ticks);
}

#[test]
fn configure_failure_never_activates() {
    let mut dev = MockDevice::new(|k| Ok(steady(k)));
    dev.fail_configure = true;
    let r = run(dev, 100);
    assert_eq!(ExitCode::from(&r.report.reason), ExitCode::Device);
    assert!(!r.dev.events.contains(&Event::Activate));
    assert!(!r.dev.events.iter().any(|e| matches!(e, Event::Read(_))));
    assert_eq!(r.dev.events.last(), Some(&Event::Deactivate));
    assert!(r.report.outcome.is_none());
}

#[test]
fn incompatible_device_never_activates() {
    let mut dev = MockDevice::new(|k| Ok(steady(k)));
    dev.info.torque_limit[1] = 0.3;
    let r = run(dev, 100);
    assert_eq!(r.report.reason, ExitReason::Incompatible);
    // the configuration's error, found before any braking (issue 19: exit 2, was 3)
    assert_eq!(ExitCode::from(&r.report.reason), ExitCode::Usage);
    let msg = r.report.incompatible.clone().unwrap();
    assert!(msg.contains("brakes.torque_limit[1]"), "{msg}");
    assert!(!r.dev.events.contains(&Event::Activate));
    assert_eq!(r.dev.events.last(), Some(&Event::Deactivate));
}

#[test]
fn passivity_guard_monitors_and_can_release() {
    // Monitor (the default): a correct controller never makes a brake do positive work.
    let r = run(MockDevice::new(|k| Ok(steady(k))), 2000);
    let g = r.report.outcome.as_ref().unwrap().guard.unwrap();
    assert_eq!(g.ticks, 2000);
    assert_eq!(g.positive_work_ticks, 0);
    // Release: a floor above the start (E_n = 0) trips the guard on the first tick.
    let r = run_with(
        MockDevice::new(|k| Ok(steady(k))),
        MockClock::new(0),
        LoopParams {
            guard: Some(GuardConfig {
                energy_n_floor: 1e-9,
                action: GuardAction::Release,
                ..GuardConfig::default()
            }),
            ..params(2000)
        },
        ControllerKind::Basic,
        1 << 16,
        Arc::new(AtomicBool::new(false)),
    );
    assert_fault(
        &r,
        |x| matches!(x, ExitReason::Fault(Fault::Passivity(_))),
        ExitCode::Fault,
        1,
    );
    assert!(r.dev.writes().all(|c| c.is_release()));
}

#[test]
fn timing_statistics_from_the_mock_clock() {
    // Each clock reading costs 1 µs: read, step and write each take 1 µs.
    let clock = MockClock::new(0)
        .with_tick_cost(1_000)
        .with_lateness(|i| (i % 10) * 1_000);
    let r = run_with(
        MockDevice::new(|k| Ok(steady(k))),
        clock,
        params(3000),
        ControllerKind::Indirect,
        1 << 16,
        Arc::new(AtomicBool::new(false)),
    );
    assert_eq!(r.report.reason, ExitReason::Completed);
    let s = &r.stats;
    assert_eq!(s.lateness.count(), 3000);
    assert_eq!(s.read.quantile(0.5), 1_000);
    assert_eq!(s.step.max(), 1_000);
    assert_eq!(s.write.max(), 1_000);
    // Injected lateness 0..9 µs plus the 1 µs of the wake-up reading.
    assert_eq!(s.lateness.max(), 10_000);
    assert_eq!(r.report.outcome.as_ref().unwrap().missed_deadlines, 0);
}
