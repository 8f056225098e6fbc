//! What a run reports about itself, as a typed, serialisable struct: the runtime part of
//! `hapbrake run --json` (ticks, missed deadlines, the timing percentiles, drift, the
//! passivity guard, the log, energies, how it ended). The command line adds what only it
//! knows (backend, configuration, exit code) around it.
//!
//! Every value is derived from a [`RunReport`] here, once; nothing is read back by string
//! paths. [`RunReport::message`] is the one line that says why a run did not complete,
//! [`RunReport::log_message`] the clause that says what became of its log.

use std::fmt;

use hapbrake_core::guard::GuardAction;
use hapbrake_core::shape::Shape;
use hapbrake_core::ErrorKind;

use serde::Serialize;

use crate::control::{ExitReason, OnLogError, Schedule};
use crate::runner::{ClockKind, RunReport, LOG_STALL};
use crate::safety::{Fault, Phase};
use crate::sched::RtStatus;
use crate::stats::Percentiles;

/// The device's self-description, as reported.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DeviceSummary {
    /// Protocol version, `major << 8 | minor`.
    pub protocol_version: u16,
    /// Number of brakes.
    pub brakes: u8,
    /// Encoder counts per revolution of each shaft (per m of a linear brake), one per
    /// brake.
    pub counts_per_rev: Vec<u32>,
    /// Brake torque limits, N·m (N of a linear brake; rounded to 1 µN·m), one per brake.
    pub torque_limit: Vec<f64>,
}

/// The phases of a tick, µs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ComputeSummary {
    /// `Device::read`.
    pub read: Percentiles,
    /// `Controller::step` and the safety checks.
    pub step: Percentiles,
    /// `Device::write`.
    pub write: Percentiles,
    /// The whole tick, wake-up to the end of the write.
    pub tick: Percentiles,
}

/// What the passivity guard saw.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PassivitySummary {
    /// `monitor` (count) or `release` (a violation is a fault).
    pub mode: &'static str,
    /// Ticks on which a brake was asked for positive work.
    pub positive_work_ticks: u64,
    /// Ticks on which the normal energy was below its floor.
    pub energy_bound_ticks: u64,
    /// Largest brake power asked for, W.
    pub max_brake_power_w: f32,
    /// Smallest normal energy seen, J (`null` when none was seen).
    pub min_energy_n: Option<f32>,
    /// Whether the guard ended the run.
    pub tripped: bool,
}

/// The runtime part of a run's summary (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunSummary {
    /// From the first release time to the end of the last tick, s.
    pub elapsed_s: f64,
    /// Wall-clock time of the whole session (configure to deactivate), s.
    pub wall_time_s: f64,
    /// `absolute`, `naive-sleep` or `lockstep` (virtual time, [`ClockKind::Lockstep`]).
    pub schedule: &'static str,
    /// The busy-wait before each deadline, µs.
    pub busy_wait_us: u64,
    /// What the real-time setup obtained.
    pub rt: RtStatus,
    /// The device, when `configure` succeeded.
    pub device: Option<DeviceSummary>,
    /// Ticks run (including a faulting one).
    pub ticks: u64,
    /// Ticks whose write ended after the next release time.
    pub missed_deadlines: u64,
    /// Ticks whose read + step + write took longer than the period.
    pub overruns: u64,
    /// Stalls of the host: ticks that woke `loop.stall_periods` periods or more late (each
    /// released the brakes; with `loop.on_stall = "resume"` the run went on).
    pub stalls: u64,
    /// The longest stall, ms, rounded to 1 µs (how late its tick woke; 0 without stalls).
    pub max_stall_ms: f64,
    /// Whether the run's numbers follow from its inputs alone, bit for bit
    /// ([`crate::LoopOutcome::deterministic`]): on the simulated device, when neither the
    /// clock nor a signal ended it (a run of `hapbrake run --backend sim` is then the same
    /// experiment as `hapbrake sim`); always false on a real device.
    pub deterministic: bool,
    /// The ticks whose timing changed what the device did
    /// ([`crate::LoopOutcome::timing_changed_ticks`]): every missed deadline on a real
    /// device; on the simulated device none (a late tick or a stall changes nothing
    /// there), but the stall tick that ended a run with `loop.on_stall = "stop"`.
    pub timing_changed_ticks: u64,
    /// Wake-up lateness, µs.
    pub jitter_us: Percentiles,
    /// `|wake_k − wake_{k−1} − T|`, µs.
    pub period_error_us: Percentiles,
    /// The phases of a tick, µs.
    pub compute_us: ComputeSummary,
    /// The last wake-up's distance from where `ticks − 1` ideal periods put it, µs.
    pub drift_us: f64,
    /// The passivity guard (`null` when it was off or the loop never ran).
    pub passivity: Option<PassivitySummary>,
    /// Samples handed to the logger.
    pub log_samples: u64,
    /// Rows that reached the CSV log (whole rows, written and flushed: the file holds
    /// exactly these).
    pub log_written: u64,
    /// The log's sink stopped accepting data and the run did not wait for it (a pipe
    /// whose reader stopped).
    pub log_stalled: bool,
    /// Samples dropped because the ring buffer was full.
    pub log_dropped: u64,
    /// The last tick's energy, J.
    pub final_energy: Option<f32>,
    /// The last tick's normal energy, J.
    pub final_energy_n: Option<f32>,
    /// The smallest energy seen, J.
    pub min_energy: Option<f32>,
    /// The smallest normal energy seen, J.
    pub min_energy_n: Option<f32>,
    /// The share of the ticks from the first contact on with the handle inside the wall
    /// (the log's `contact`: the true handle on the simulated device, the measured one on
    /// a real device), as `hapbrake sim` reports it (`null`: never in contact).
    pub contact_fraction: Option<f64>,
    /// The furthest lifecycle state reached (`deactivated` after a normal run).
    pub state: &'static str,
    /// Why the run ended ([`ExitReason::label`]).
    pub exit_reason: &'static str,
}

/// `v` when it is finite (serialised as `null` otherwise).
fn finite(v: f32) -> Option<f32> {
    v.is_finite().then_some(v)
}

impl<E, S: Shape> RunReport<E, S> {
    /// The summary of this run.
    pub fn summary(&self) -> RunSummary {
        let r = &self.session;
        let st = &self.stats;
        let o = r.outcome.as_ref();
        let period_ns = self.params.period_ns as f64;
        let last = o.and_then(|o| o.last);
        RunSummary {
            elapsed_s: o.map_or(0.0, |o| o.end_ns.saturating_sub(o.start_ns) as f64 / 1e9),
            wall_time_s: self.wall_s,
            schedule: match (self.clock, self.params.schedule) {
                (ClockKind::Lockstep, _) => "lockstep",
                (_, Schedule::Absolute) => "absolute",
                (_, Schedule::Relative) => "naive-sleep",
            },
            busy_wait_us: match self.clock {
                ClockKind::Monotonic { spin_ns } => spin_ns / 1000,
                ClockKind::NaiveSleep | ClockKind::Lockstep => 0,
            },
            rt: self.rt_status.clone(),
            device: r.info.map(|i| DeviceSummary {
                protocol_version: i.protocol_version,
                brakes: i.brakes,
                counts_per_rev: i.counts().to_vec(),
                torque_limit: i
                    .limits()
                    .iter()
                    .map(|&t| (f64::from(t) * 1e6).round() / 1e6)
                    .collect(),
            }),
            ticks: o.map_or(0, |o| o.ticks),
            missed_deadlines: o.map_or(0, |o| o.missed_deadlines),
            overruns: o.map_or(0, |o| o.overruns),
            stalls: o.map_or(0, |o| o.stalls),
            max_stall_ms: o.map_or(0.0, |o| (o.max_stall_ns / 1000) as f64 / 1e3),
            deterministic: o.is_some_and(|o| o.deterministic()),
            timing_changed_ticks: o.map_or(0, |o| o.timing_changed_ticks()),
            jitter_us: st.lateness.summary(),
            period_error_us: st.period_error.summary(),
            compute_us: ComputeSummary {
                read: st.read.summary(),
                step: st.step.summary(),
                write: st.write.summary(),
                tick: st.tick.summary(),
            },
            drift_us: o.map_or(0.0, |o| {
                let ideal = o.ticks.saturating_sub(1) as f64 * period_ns;
                (o.last_wake_ns.saturating_sub(o.start_ns) as f64 - ideal) / 1e3
            }),
            passivity: o.and_then(|o| o.guard).map(|g| PassivitySummary {
                mode: match self.params.guard.map(|c| c.action) {
                    Some(GuardAction::Release) => "release",
                    _ => "monitor",
                },
                positive_work_ticks: g.positive_work_ticks,
                energy_bound_ticks: g.energy_bound_ticks,
                max_brake_power_w: g.max_power,
                min_energy_n: finite(g.min_energy_n),
                tripped: matches!(r.reason, ExitReason::Fault(Fault::Passivity(_))),
            }),
            log_samples: self.log_samples,
            log_written: self.log.written,
            log_stalled: self.log.stalled,
            log_dropped: self.log_dropped,
            final_energy: last.map(|l| l.energy),
            final_energy_n: last.map(|l| l.energy_n),
            min_energy: o.and_then(|o| finite(o.min_energy)),
            min_energy_n: o.and_then(|o| finite(o.min_energy_n)),
            contact_fraction: o.and_then(|o| o.contact_fraction()),
            state: r.reached.as_str(),
            exit_reason: r.reason.label(),
        }
    }
}

impl<E: fmt::Display, S: Shape> RunReport<E, S> {
    /// Why the run did not complete, in one line naming `backend` (`sim`,
    /// `serial:/dev/ttyACM0`, …: the name it prints as; `None` when it
    /// completed cleanly): the fault and the device's error, the tick, that the brakes
    /// were released — or, when `deactivate` failed, that the release was not confirmed
    /// and the brake may still be engaged. `hint(kind, line)` adds what to do about a
    /// device error of `kind` (the caller's advice; `""` for none). A failed log is
    /// [`RunReport::log_message`]'s to word: [`ExitReason::LogFailed`] gives `None` here.
    pub fn message(
        &self,
        backend: &dyn fmt::Display,
        hint: impl FnOnce(ErrorKind, &str) -> String,
    ) -> Option<String> {
        let r = &self.session;
        // After a disconnect, the deactivate's failure to reach the device says nothing new.
        let gone = matches!(
            r.reason,
            ExitReason::Fault(Fault::Device {
                kind: ErrorKind::Disconnected,
                ..
            })
        );
        let unconfirmed = r.deactivate_error.as_ref().filter(|_| !gone);
        if let (
            Some(e),
            ExitReason::Fault(Fault::Device {
                phase: Phase::Deactivate,
                ..
            }),
        ) = (unconfirmed, r.reason)
        {
            return Some(format!(
                "{backend}: the release was not confirmed: {e}; the brake may still be engaged"
            ));
        }
        let msg = match r.reason {
            ExitReason::Completed | ExitReason::LogFailed => None,
            ExitReason::Interrupted => Some("interrupted by a signal; brakes released".into()),
            ExitReason::Incompatible => Some(format!(
                "{backend}: the device does not match the configuration: {}",
                match (&r.incompatible, &r.device_error) {
                    (Some(m), _) => m.clone(),
                    (None, Some(e)) => e.to_string(),
                    (None, None) => "?".into(),
                }
            )),
            ExitReason::Fault(f) => {
                let tick = r.outcome.as_ref().map(|o| format!(" at tick {}", o.ticks));
                let dev = r.device_error.as_ref().map(|e| format!(": {e}"));
                let what = format!(
                    "{backend}: {f}{}{}",
                    dev.unwrap_or_default(),
                    tick.unwrap_or_default()
                );
                let released = if what.contains("brakes released") || unconfirmed.is_some() {
                    ""
                } else {
                    "; brakes released"
                };
                let hint = match f {
                    Fault::Device { kind, .. } => hint(kind, &what),
                    _ => String::new(),
                };
                Some(format!("{what}{released}{hint}"))
            }
        };
        match (unconfirmed, msg) {
            (Some(e), Some(m)) => Some(format!(
                "{m}; the release was written but not confirmed: {e}; the brake may still be engaged"
            )),
            (Some(e), None) => Some(format!(
                "{backend}: the release was not confirmed: {e}; the brake may still be engaged"
            )),
            (None, m) => m,
        }
    }
}

impl<E, S: Shape> RunReport<E, S> {
    /// What went wrong with the log at `path`, in one clause naming the file (`None` when
    /// nothing did): a write error (and whether the file was cut back to its last whole
    /// row, and what `on_log_error`, `loop.on_log_error`, did), or a sink that stalled.
    pub fn log_message(&self, path: &str, on_log_error: OnLogError) -> Option<String> {
        let l = &self.log;
        if l.stalled {
            return Some(format!(
                "the log {path} stalled: it accepted nothing for {} s (a pipe whose reader stopped?); {} rows reached it, the rest were not written",
                LOG_STALL.as_secs_f64(),
                l.written
            ));
        }
        let e = l.io_error.as_ref()?;
        let cut = match &l.cut_back {
            Some(Ok(())) => "; the file was cut back to its last whole row".to_string(),
            Some(Err(why)) => format!("; it ends in a partial row (it cannot be cut back: {why})"),
            None => String::new(),
        };
        let policy = match self.session.reason {
            ExitReason::LogFailed => "; brakes released (loop.on_log_error = \"stop\")".to_string(),
            _ if on_log_error == OnLogError::Continue => {
                "; the run went on without it (loop.on_log_error = \"continue\")".to_string()
            }
            _ => String::new(),
        };
        Some(format!(
            "writing the log {path} failed: {e}; {} rows reached it{cut}{policy}",
            l.written
        ))
    }
}

impl fmt::Display for RunSummary {
    /// One line: how it ended, ticks, deadlines, lateness, step time, the log.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let j = &self.jitter_us;
        write!(
            f,
            "{} — {} ticks in {:.3} s, {} missed deadlines, {} overruns; lateness p50 {} / p99 {} / p99.9 {} / max {} µs; step p99 {} µs; log {} rows, {} dropped",
            self.exit_reason,
            self.ticks,
            self.elapsed_s,
            self.missed_deadlines,
            self.overruns,
            j.p50,
            j.p99,
            j.p999,
            j.max,
            self.compute_us.step.p99,
            self.log_written,
            self.log_dropped,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::LoopParams;
    use crate::session::{SessionReport, State};
    use crate::stats::TimingStats;
    use crate::telemetry::LoggerReport;

    fn report(
        reason: ExitReason,
        deactivate_error: Option<&'static str>,
    ) -> RunReport<&'static str> {
        RunReport {
            params: LoopParams::default(),
            clock: ClockKind::Monotonic { spin_ns: 200_000 },
            session: SessionReport {
                reason,
                reached: State::Deactivated,
                info: None,
                incompatible: None,
                device_error: Some("port gone"),
                deactivate_error,
                outcome: None,
            },
            stats: TimingStats::default(),
            rt_status: RtStatus::default(),
            wall_s: 0.0,
            log_samples: 0,
            log_dropped: 0,
            log: LoggerReport::default(),
        }
    }

    #[test]
    fn the_one_line_says_what_ended_the_run() {
        let b = "serial:/dev/ttyUSB0";
        let no_hint = |_: ErrorKind, _: &str| String::new();
        assert_eq!(
            report(ExitReason::Completed, None).message(&b, no_hint),
            None
        );
        let m = report(ExitReason::Interrupted, None).message(&b, no_hint);
        assert_eq!(
            m.as_deref(),
            Some("interrupted by a signal; brakes released")
        );
        let gone = ExitReason::Fault(Fault::Device {
            phase: Phase::Read,
            kind: ErrorKind::Disconnected,
        });
        let m = report(gone, Some("no port")).message(&b, |k, _| format!(" (hint for {k:?})"));
        assert_eq!(
            m.as_deref(),
            Some("serial:/dev/ttyUSB0: device error in read (Disconnected): port gone; brakes released (hint for Disconnected)"),
            "a disconnect makes the failed deactivate say nothing new"
        );
        let m = report(ExitReason::Completed, Some("no port")).message(&b, no_hint);
        assert_eq!(
            m.as_deref(),
            Some("serial:/dev/ttyUSB0: the release was not confirmed: no port; the brake may still be engaged")
        );
        let unconfirmed = ExitReason::Fault(Fault::Device {
            phase: Phase::Deactivate,
            kind: ErrorKind::DeviceFault,
        });
        let m = report(unconfirmed, Some("status ENABLED")).message(&b, no_hint);
        assert_eq!(
            m.as_deref(),
            Some("serial:/dev/ttyUSB0: the release was not confirmed: status ENABLED; the brake may still be engaged")
        );
        let timeout = ExitReason::Fault(Fault::Device {
            phase: Phase::Read,
            kind: ErrorKind::Timeout,
        });
        let m = report(timeout, Some("no answer"))
            .message(&b, no_hint)
            .unwrap();
        assert!(
            !m.contains("brakes released") && m.ends_with("the brake may still be engaged"),
            "{m}"
        );
        let s = report(ExitReason::Completed, None).summary();
        assert_eq!(
            (s.state, s.schedule, s.busy_wait_us),
            ("deactivated", "absolute", 200)
        );
        assert_eq!(s.ticks, 0);
    }
}
