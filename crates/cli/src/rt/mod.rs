//! The real-time side of `hapbrake run`.
//!
//! - [`clock`]: the [`Clock`] trait; `clock_nanosleep(TIMER_ABSTIME)` + busy-wait, a mock
//!   clock for tests, and the naive relative-sleep loop for comparison;
//! - [`control`]: the periodic loop (generic over `Device`, `Clock`, kinematics and
//!   environment) and the device lifecycle around it;
//! - [`safety`]: per-tick checks and the [`Fault`]s that release the brakes;
//! - [`telemetry`]: the wait-free ring buffer to the logger thread (CSV, live status);
//! - [`stats`]: preallocated timing histograms;
//! - [`sched`]: SCHED_FIFO, `mlockall`, CPU pinning and `/dev/cpu_dma_latency`, each
//!   with a one-line warning and graceful fallback when refused.
//!
//! Measured timing and how to reproduce it: `docs/realtime.md`.
//!
//! The real-time thread never allocates, locks or does I/O other than the device's:
//! everything it touches (histograms, ring buffer) is allocated before the first tick.

pub mod clock;
pub mod control;
pub mod safety;
pub mod sched;
pub mod stats;
pub mod telemetry;

pub use clock::{Clock, MockClock, MonotonicClock, NaiveSleepClock};
pub use control::{
    check_device, run_loop, run_session, ExitReason, LoopOutcome, LoopParams, Schedule,
    SessionReport, State,
};
pub use safety::{Fault, Phase, SafetyLimits, SafetyMonitor};
pub use stats::{Histogram, Quantiles, TimingStats};
pub use telemetry::{channel, spawn_logger, LoggerOptions, LoggerReport, Sample, TelemetryTx};
