//! The runtime's configuration of one run ([`hapbrake_rt::RunConfig`]) from a resolved
//! [`Setup`]: the loop's period and ticks, its schedule and clock, the safety bounds, the
//! passivity guard and the stall and log policies of `[loop]`, the real-time requests, and
//! what the device must match (`[brakes]`, `[encoders]`). The command line's flags that
//! change them for one run are [`LoopFlags`] (`hapbrake run --no-rt`, `--no-spin`,
//! `--naive-sleep`, `--lockstep`, and whether the backend is the simulated device;
//! docs/cli.md).

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use hapbrake_rt::{ClockKind, DeviceExpectation, LogSink, LoopParams, RunConfig, Schedule};

use crate::error::ConfigError;
use crate::resolve::Setup;

/// What the command line changes in the `[loop]` settings for one run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LoopFlags {
    /// Ask for nothing of the OS: no SCHED_FIFO, mlockall, CPU pinning or
    /// /dev/cpu_dma_latency (`--no-rt`).
    pub no_rt: bool,
    /// Do not busy-wait before deadlines: sleep only (`--no-spin`).
    pub no_spin: bool,
    /// The naive loop, for comparison: a relative `sleep(T)` after each tick, no busy-wait
    /// (`--naive-sleep`).
    pub naive_sleep: bool,
    /// Virtual time: no sleep, no real-time requests, each tick when the last one ended
    /// (`--lockstep`, the simulated device only).
    pub lockstep: bool,
    /// The device's time advances one period per tick, whatever the wall clock (the
    /// simulated device: [`hapbrake_rt::LoopParams::lockstep_device`]).
    pub lockstep_device: bool,
}

impl Setup {
    /// The runtime's configuration of `command`'s run (e.g. `hapbrake run`, which needs a
    /// `[loop]`: [`Setup::realtime`]) for `duration_s` seconds (`None`: until stopped),
    /// with `flags`, writing `log`, with `wait_interrupt` the flag the driver's waits
    /// check.
    pub fn run_config(
        &self,
        command: &str,
        flags: LoopFlags,
        duration_s: Option<f64>,
        log: Option<Box<dyn LogSink>>,
        wait_interrupt: Option<Arc<AtomicBool>>,
    ) -> Result<RunConfig, ConfigError> {
        let rt = self.realtime(command)?;
        let rate_hz = self.rate_hz();
        let period_ns = (1e9 / rate_hz).round() as u64;
        let max_ticks = duration_s.map(|d| (d * rate_hz).round().max(1.0) as u64);
        let spin_us = if flags.no_spin || flags.naive_sleep {
            0
        } else {
            rt.busy_wait_us
        };
        let (schedule, clock) = if flags.lockstep {
            (Schedule::Absolute, ClockKind::Lockstep)
        } else if flags.naive_sleep {
            (Schedule::Relative, ClockKind::NaiveSleep)
        } else {
            let spin_ns = u64::from(spin_us) * 1000;
            (Schedule::Absolute, ClockKind::Monotonic { spin_ns })
        };
        Ok(RunConfig {
            params: LoopParams {
                period_ns,
                max_ticks,
                schedule,
                limits: rt.safety_limits(),
                guard: self.guard,
                stall: rt.stall_policy(),
                on_log_error: rt.on_log_error,
                declared: hapbrake_core::SensorSet::NONE,
                lockstep_device: flags.lockstep_device,
            },
            clock,
            rt: (!flags.no_rt && !flags.lockstep).then(|| rt.rt_request()),
            log_buffer: rt.log_buffer,
            log,
            wait_interrupt,
            expect: DeviceExpectation::planar(
                self.config.brakes.torque_limit,
                self.config.encoders.counts_per_rev,
            ),
            tap: None,
            scene_log: self.environment.scene().is_some(),
        })
    }
}
