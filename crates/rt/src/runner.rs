//! A whole run, wired: telemetry, the logger thread, the real-time setup, the clock and
//! the session, from plain parameters ([`RunConfig`]). This is `hapbrake run` without the
//! command line; the CLI only opens the backend and the log file and reports the result.
//!
//! The order matters and is fixed here:
//!
//! 1. [`Runner::start`]: allocate the ring buffer and the histograms, spawn the logger
//!    thread, and only then raise the calling thread to SCHED_FIFO, lock memory, pin the
//!    CPU and hold `/dev/cpu_dma_latency` (so that the logger does not inherit them);
//!    refused requests become [`Runner::warnings`], which the caller can show before the
//!    loop starts;
//! 2. [`Runner::run`]: [`run_session`](crate::run_session) (configure → check → activate → loop → release +
//!    deactivate) on the chosen clock, then wait for the logger, so that the log is
//!    complete and flushed when [`RunReport`] is returned ([`RunReport::summary`]: what to
//!    report). The wait is bounded: a logger whose sink accepts nothing for
//!    [`LOG_STALL`] (a pipe whose reader stopped), or that is still writing after
//!    [`LOG_DRAIN_MAX`], or a stop flag raised while waiting, ends the wait; the report
//!    then says the log stalled ([`LoggerReport::stalled`]) and counts what reached it.
//!
//! A driver's waits can be cut short by SIGINT/SIGTERM ([`RunConfig::wait_interrupt`],
//! the flag [`crate::signal::wait_interrupt`] raises): the runner lowers that flag again
//! just before the final `deactivate`, so that the release's own confirmation is waited
//! for (a second signal still ends the process at once).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use hapbrake_core::shape::{Planar, Shape};
use hapbrake_core::{
    BrakeCommand, Controller, Device, DeviceInfo, Environment, Kinematics, Sensors,
};
use hapbrake_record::SimColumns;

use crate::clock::{MockClock, MonotonicClock, NaiveSleepClock};
use crate::control::LoopParams;
use crate::input::{NoInput, TickInput};
use crate::sched::{self, RtGuard, RtRequest, RtStatus};
use crate::session::{check_device, run_session_with, DeviceExpectation, SessionReport};
use crate::stats::TimingStats;
use crate::telemetry::{
    self, CapacityError, LogProgress, LogSink, LoggerOptions, LoggerReport, TelemetryTx,
};

/// The logger is given up on when its sink accepted nothing for this long.
pub const LOG_STALL: Duration = Duration::from_secs(1);
/// ... or when it is still writing this long after the loop ended.
pub const LOG_DRAIN_MAX: Duration = Duration::from_secs(30);

/// Why a run could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// `log_buffer` does not fit the machine.
    #[error("{0}")]
    Buffer(#[from] CapacityError),
    /// The logger thread could not be started.
    #[error("cannot start the logger: {0}")]
    Logger(std::io::Error),
}

/// Which clock the loop sleeps on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClockKind {
    /// [`MonotonicClock`]: `clock_nanosleep(TIMER_ABSTIME)` to each deadline, busy-waiting
    /// for the last `spin_ns` ns (0: sleep only).
    Monotonic {
        /// Busy-wait, ns.
        spin_ns: u64,
    },
    /// [`NaiveSleepClock`], for comparison: `std::thread::sleep(T)` after each tick (use it
    /// with [`Schedule::Relative`](crate::Schedule)).
    NaiveSleep,
    /// Virtual time ([`MockClock`]): no sleep, each tick starts when the last one ended,
    /// every tick on time and every duration 0 (nothing is measured). For a device whose
    /// time advances with the loop's ticks (the simulator: `hapbrake run --lockstep`),
    /// never for hardware.
    Lockstep,
}

/// Everything a run needs besides the device and the controller.
pub struct RunConfig<S: Shape = Planar> {
    /// The loop: period, ticks, schedule, safety bounds, passivity guard.
    pub params: LoopParams<S>,
    /// The clock it sleeps on.
    pub clock: ClockKind,
    /// The real-time requests (`None`: ask for nothing, e.g. `--no-rt`).
    pub rt: Option<RtRequest>,
    /// Capacity of the telemetry ring buffer, samples (checked against the machine:
    /// [`telemetry::check_capacity`]).
    pub log_buffer: usize,
    /// The CSV log (`None`: samples are counted, not written).
    pub log: Option<Box<dyn LogSink>>,
    /// The flag that cuts a driver's waits short ([`crate::signal::wait_interrupt`]; the
    /// same flag given to the driver, e.g. `SerialDevice::set_interrupt`), lowered before
    /// the final `deactivate`. `None`: the driver's waits are not interruptible.
    pub wait_interrupt: Option<Arc<AtomicBool>>,
    /// What the device must match; checked after `configure`, before `activate`.
    pub expect: DeviceExpectation,
    /// Every logged record also goes to this tap, on the logger's thread (the live view;
    /// `None`: none). See [`telemetry::Tap`].
    pub tap: Option<telemetry::Tap>,
    /// A run in a scene: the log gets the scene columns.
    pub scene_log: bool,
}

/// What a run did ([`RunReport::summary`] for the reportable part).
#[derive(Debug)]
pub struct RunReport<E, S: Shape = Planar> {
    /// The loop's parameters.
    pub params: LoopParams<S>,
    /// The clock it slept on.
    pub clock: ClockKind,
    /// The session: why it ended, the device, the loop's outcome.
    pub session: SessionReport<E, S>,
    /// The timing histograms.
    pub stats: TimingStats,
    /// What the real-time setup obtained (default when nothing was asked).
    pub rt_status: RtStatus,
    /// Wall-clock time of the session, s.
    pub wall_s: f64,
    /// Samples handed to the logger.
    pub log_samples: u64,
    /// Samples dropped because the ring buffer was full.
    pub log_dropped: u64,
    /// What the logger wrote (and its first I/O error).
    pub log: LoggerReport,
}

/// A run that is set up (logger running, real-time settings in force on this thread) and
/// ready to drive a device.
pub struct Runner<S: Shape = Planar> {
    params: LoopParams<S>,
    clock: ClockKind,
    expect: DeviceExpectation,
    tx: TelemetryTx<S>,
    dropped: Arc<AtomicU64>,
    progress: Arc<LogProgress>,
    logger: JoinHandle<LoggerReport>,
    wait_interrupt: Option<Arc<AtomicBool>>,
    stats: TimingStats,
    rt_status: RtStatus,
    _rt_guard: RtGuard,
}

impl<S: Shape> Runner<S> {
    /// Allocate the telemetry, spawn the logger, then apply the real-time requests to the
    /// calling thread. Fails when the ring buffer does not fit the machine or the logger
    /// thread cannot be started.
    pub fn start(cfg: RunConfig<S>) -> Result<Runner<S>, StartError> {
        let (tx, consumer, dropped) = telemetry::try_channel(cfg.log_buffer)?;
        let progress = tx.progress();
        let mut opts = LoggerOptions::new(cfg.log, dropped.clone(), &tx);
        opts.tap = cfg.tap;
        opts.scene = cfg.scene_log;
        let logger = telemetry::spawn_logger(consumer, opts).map_err(StartError::Logger)?;
        let stats = TimingStats::default();
        let (rt_status, rt_guard) = match &cfg.rt {
            Some(req) => sched::apply(req),
            None => (RtStatus::default(), RtGuard::default()),
        };
        Ok(Runner {
            params: cfg.params,
            clock: cfg.clock,
            expect: cfg.expect,
            tx,
            dropped,
            progress,
            logger,
            wait_interrupt: cfg.wait_interrupt,
            stats,
            rt_status,
            _rt_guard: rt_guard,
        })
    }

    /// One line per real-time request the system refused.
    pub fn warnings(&self) -> &[String] {
        &self.rt_status.warnings
    }

    /// Run the session on `dev` until the ticks are done, `stop` is raised or a fault;
    /// the brakes are released and the log is flushed when this returns. `truth(dev)`
    /// says after each tick what the device knows of it beyond its sensors (a simulated
    /// device's columns, `|d: &SimDevice| d.tick_columns()`; [`crate::no_truth`] for a
    /// real device): see [`crate::run_loop`].
    pub fn run<D, K, E, T>(
        self,
        dev: &mut D,
        ctrl: &mut Controller<K, E>,
        stop: &AtomicBool,
        truth: T,
    ) -> RunReport<D::Error, S>
    where
        D: Device<S>,
        K: Kinematics<Shape = S>,
        E: Environment<Task = S::Task>,
        T: FnMut(&D) -> Option<SimColumns>,
    {
        self.run_with(dev, ctrl, stop, truth, &mut NoInput)
    }

    /// [`Runner::run`] whose loop takes `input` at each tick boundary (a VE process's
    /// inbox: [`crate::run_loop_with`]).
    pub fn run_with<D, K, E, T, I>(
        mut self,
        dev: &mut D,
        ctrl: &mut Controller<K, E>,
        stop: &AtomicBool,
        mut truth: T,
        input: &mut I,
    ) -> RunReport<D::Error, S>
    where
        D: Device<S>,
        K: Kinematics<Shape = S>,
        E: Environment<Task = S::Task>,
        T: FnMut(&D) -> Option<SimColumns>,
        I: TickInput<E, S> + ?Sized,
    {
        let expect = self.expect.clone();
        let check = |info: &DeviceInfo| check_device(info, &expect);
        let wall = Instant::now();
        let mut dev = ConfirmRelease {
            dev,
            wait_interrupt: self.wait_interrupt.clone(),
        };
        let dev = &mut dev;
        let (params, tx, stats) = (&self.params, &mut self.tx, &mut self.stats);
        let truth = |d: &ConfirmRelease<'_, D>| truth(d.dev);
        let session = match self.clock {
            ClockKind::NaiveSleep => {
                let mut clock = NaiveSleepClock {
                    period_ns: params.period_ns,
                };
                run_session_with(
                    dev, ctrl, &mut clock, params, stop, tx, stats, check, truth, input,
                )
            }
            ClockKind::Monotonic { spin_ns } => {
                let mut clock = MonotonicClock::new(spin_ns);
                run_session_with(
                    dev, ctrl, &mut clock, params, stop, tx, stats, check, truth, input,
                )
            }
            ClockKind::Lockstep => {
                let mut clock = MockClock::new(0);
                run_session_with(
                    dev, ctrl, &mut clock, params, stop, tx, stats, check, truth, input,
                )
            }
        };
        let wall_s = wall.elapsed().as_nanos() as f64 / 1e9;
        let log_samples = self.tx.pushed();
        drop(self.tx);
        let log = await_logger(self.logger, &self.progress, stop);
        RunReport {
            params: self.params,
            clock: self.clock,
            session,
            stats: self.stats,
            rt_status: self.rt_status,
            wall_s,
            log_samples,
            log_dropped: self.dropped.load(Ordering::Relaxed),
            log,
        }
    }
}

/// Wait for the logger to drain and flush, bounded (see the module docs): the report, or
/// what the progress says when it was given up on.
fn await_logger(
    logger: JoinHandle<LoggerReport>,
    progress: &LogProgress,
    stop: &AtomicBool,
) -> LoggerReport {
    let t0 = Instant::now();
    let stop_before = stop.load(Ordering::Relaxed);
    let mut bytes = progress.bytes.load(Ordering::Relaxed);
    let mut since = Instant::now();
    while !logger.is_finished() {
        std::thread::sleep(Duration::from_millis(2));
        let b = progress.bytes.load(Ordering::Relaxed);
        if b != bytes {
            bytes = b;
            since = Instant::now();
        }
        let signalled = !stop_before && stop.load(Ordering::Relaxed);
        if since.elapsed() >= LOG_STALL || t0.elapsed() >= LOG_DRAIN_MAX || signalled {
            // the thread is left blocked in its write; the process exit ends it
            return LoggerReport {
                written: progress.rows.load(Ordering::Relaxed),
                stalled: true,
                ..LoggerReport::default()
            };
        }
    }
    logger.join().unwrap_or_else(|_| LoggerReport {
        io_error: Some(std::io::Error::other("the logger thread panicked")),
        written: progress.rows.load(Ordering::Relaxed),
        ..LoggerReport::default()
    })
}

/// The device as the session sees it: the driver's waits stop being interruptible just
/// before the final `deactivate`, which must see the release confirmed.
struct ConfirmRelease<'a, D> {
    dev: &'a mut D,
    wait_interrupt: Option<Arc<AtomicBool>>,
}

impl<S: Shape, D: Device<S>> Device<S> for ConfirmRelease<'_, D> {
    type Error = D::Error;
    fn configure(&mut self) -> Result<DeviceInfo, D::Error> {
        self.dev.configure()
    }
    fn activate(&mut self) -> Result<(), D::Error> {
        self.dev.activate()
    }
    fn read(&mut self) -> Result<Sensors<S>, D::Error> {
        self.dev.read()
    }
    fn write(&mut self, command: &BrakeCommand<S::Joint>) -> Result<(), D::Error> {
        self.dev.write(command)
    }
    fn deactivate(&mut self) -> Result<(), D::Error> {
        if let Some(f) = &self.wait_interrupt {
            f.store(false, Ordering::Relaxed);
        }
        self.dev.deactivate()
    }
}
