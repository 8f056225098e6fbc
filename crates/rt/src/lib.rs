//! # hapbrake-rt
//!
//! The 1 kHz real-time runtime of hapbrake: a periodic loop that reads a
//! [`Device`](hapbrake_core::Device), steps a core [`Controller`](hapbrake_core::Controller)
//! and writes the brake command, inside a lifecycle that always ends with the brakes
//! released, with the timing measured and every tick logged from another thread.
//!
//! ## Design
//!
//! - **Generic in the loop, plain data around it.** [`run_loop`] and [`run_session`] are
//!   generic over the device, the [`Clock`], the kinematics and the environment, so the
//!   loop is monomorphised per backend (no `dyn` per tick). Everything else is a plain
//!   parameter struct ([`RunConfig`], [`LoopParams`], [`SafetyLimits`],
//!   [`sched::RtRequest`]): this crate knows nothing of configuration files (the `[loop]`
//!   table's schema is hapbrake-config's `LoopConfig`, which builds these) or the command
//!   line, and says why a run ended ([`ExitReason`]) without choosing a process exit code.
//! - **Allocate before the first tick** (rtrb's rule): the ring buffer, the histograms and
//!   the logger thread exist before the loop starts; the loop never allocates, locks or
//!   does I/O other than the device's (`tests/no_alloc` counts it).
//! - **A lifecycle** (ros2_control, copper-rs): configure → check → activate → run →
//!   release + deactivate, whatever happens ([`session`]).
//! - **The simulated device is the simulator's experiment.** A device may know more of a
//!   tick than its sensors (the simulator's truth: the `truth` argument of [`run_loop`],
//!   [`hapbrake_record::SimColumns`]), which goes into the log; and a lock-step device
//!   ([`LoopParams::lockstep_device`]) is not released on a stall of the host, which
//!   stalled it too: on it the loop's results are a function of its inputs
//!   ([`LoopOutcome::deterministic`]), `hapbrake sim`'s bit for bit (docs/realtime.md).
//! - **Safety per tick**: the sensor-plausibility checks are core's
//!   ([`hapbrake_core::plausibility`], the same a firmware runs); [`SafetyMonitor`] adds
//!   the loop-level faults (missed deadlines) and maps everything to a [`Fault`].
//! - **Real-time setup degrades gracefully**: SCHED_FIFO, `mlockall`, CPU pinning and
//!   `/dev/cpu_dma_latency` are requested and, where refused, reported as one-line
//!   warnings ([`sched`]).
//!
//! Modules: [`clock`] (the [`Clock`] trait: absolute sleeps with a busy-wait, a mock, the
//! naive loop), [`control`] (the loop), [`input`] (what the loop takes in at each tick
//! boundary besides the device: a VE process's scene updates), [`session`] (the lifecycle), [`safety`],
//! [`telemetry`] (the ring buffer and the CSV logger), [`stats`] (preallocated
//! histograms), [`sched`], [`signal`] (SIGINT/SIGTERM), [`runner`] (all of it wired),
//! [`summary`] (what a run reports, typed and serialisable).
//! Measured timing and how to reproduce it: `docs/realtime.md`.
//!
//! ## Example
//!
//! The simulated device for 100 ticks, on a mock clock (instant), without a log:
//!
//! ```
//! use std::sync::atomic::AtomicBool;
//! use hapbrake_core::{AnyEnvironment, AnyKinematics, Controller, ControllerConfig, CoupledTendon, PlaneWall};
//! use hapbrake_rt::{channel, run_session, ExitReason, LoopParams, MockClock, SafetyLimits, Schedule, TimingStats};
//!
//! let env = AnyEnvironment::Plane(PlaneWall::paper());
//! let kin = AnyKinematics::CoupledTendon(CoupledTendon::PAPER);
//! let mut ctrl = Controller::new(kin, env, ControllerConfig::PAPER).expect("the paper's controller");
//! let sim = hapbrake_sim::Simulator::for_controller(
//!     hapbrake_core::DeviceModel::PAPER, hapbrake_sim::SimParams::default(), &env, ctrl.config())?;
//! let mut dev = hapbrake_sim::SimDevice::new(sim);
//!
//! let params = LoopParams {
//!     period_ns: 1_000_000,
//!     max_ticks: Some(100),
//!     schedule: Schedule::Absolute,
//!     limits: SafetyLimits::default(),
//!     ..LoopParams::default()
//! };
//! let (mut tx, _rx, _dropped) = channel(128);
//! let mut stats = TimingStats::default();
//! let report = run_session(
//!     &mut dev, &mut ctrl, &mut MockClock::new(0), &params, &AtomicBool::new(false),
//!     &mut tx, &mut stats, |_info| Ok(()), |d: &hapbrake_sim::SimDevice| d.tick_columns(),
//! );
//! assert_eq!(report.reason, ExitReason::Completed);
//! assert_eq!(report.outcome.map(|o| o.ticks), Some(100));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! On real time, with the logger and the real-time setup, [`Runner::start`] then
//! [`Runner::run`] does what `hapbrake run` does.

pub mod clock;
pub mod control;
pub mod input;
pub mod runner;
pub mod safety;
pub mod sched;
pub mod session;
pub mod signal;
pub mod stats;
pub mod summary;
pub mod telemetry;

pub use clock::{Clock, MockClock, MonotonicClock, NaiveSleepClock};
pub use control::{
    no_truth, run_loop, run_loop_with, ExitReason, LoopOutcome, LoopParams, OnLogError, OnStall,
    Schedule, StallPolicy,
};
pub use input::{NoInput, TickInput};
pub use runner::{ClockKind, RunConfig, RunReport, Runner, StartError};
pub use safety::{Fault, Phase, SafetyLimits, SafetyMonitor};
pub use session::{
    check_device, run_session, run_session_with, DeviceExpectation, SessionReport, State,
};
pub use stats::{Histogram, Percentiles, Quantiles, TimingStats};
pub use summary::RunSummary;
pub use telemetry::{
    channel, spawn_logger, try_channel, LogSink, LoggerOptions, LoggerReport, Sample, Tap,
    TelemetryTx,
};
