//! The periodic loop: [`run_loop`] on an active device (the lifecycle around it is
//! [`crate::session`]).
//!
//! [`run_loop`] is the real-time part. Per tick `k`, with release time `d_k`:
//!
//! 1. `clock.sleep_until(d_k)`; `lateness = now − d_k` (the jitter statistic);
//! 2. the stop flag (SIGINT/SIGTERM) is checked;
//! 3. `read` → `step` (+ safety checks) → `write`, each timed;
//! 4. the tick *missed its deadline* when its write ended after `d_k + T`, and it
//!    *overran* when read + step + write alone took longer than `T`;
//! 5. one [`Sample`] goes to the ring buffer (or is counted as dropped), with what the
//!    device knows of the tick beyond its sensors when it knows more (`truth`: a
//!    simulated device's [`SimColumns`], its true state; [`no_truth`] for a real one);
//! 6. `d_{k+1} = d_k + T` ([`Schedule::Absolute`]), or `wake_k + T`
//!    ([`Schedule::Relative`], the naive loop). A late loop is not re-phased: the next
//!    tick runs at once, and `max_consecutive_misses` missed deadlines in a row (a loop
//!    that keeps running slow) are a fault.
//!
//! **A stall of the host** is different: a tick that wakes [`StallPolicy::periods`] or
//! more periods after its deadline (a paused VM, a descheduled process) says nothing about
//! the device. That tick still reads (the sample is logged) but its command is the
//! release: the controller's state is as old as the pause. On a lock-step device
//! ([`LoopParams::lockstep_device`], the simulator, whose time advances one period per
//! tick) the device was paused with the host: its state is not old, so a stall is only
//! counted and re-phased, and `Resume` changes nothing else. Then, by [`OnStall`]: `Stop`
//! ends the run ([`Fault::Stall`]); `Resume` re-synchronises the controller
//! ([`Controller::resync`]: observers, velocity, the held virtual environment) and the
//! sensor history, and re-phases the deadlines to the stall tick's wake-up, so that no
//! burst of catch-up ticks follows; the stall is counted ([`LoopOutcome::stalls`]). The
//! stall tick counts as one missed deadline; a device that is merely slow still misses
//! every deadline, stall or not, and ends as `max_consecutive_misses`.
//!
//! Two more reasons end the loop before a tick touches the device: the stop flag
//! (SIGINT/SIGTERM, [`ExitReason::Interrupted`]) and, with [`OnLogError::Stop`], a log
//! that could not be written ([`ExitReason::LogFailed`]). A read that a signal cut short
//! (a driver error of kind [`ErrorKind::Interrupted`]) ends as `Interrupted` too.
//!
//! On a fault the loop writes `RELEASE` at once, logs the faulting tick's sample and
//! returns. Nothing in the loop allocates, locks or does I/O other than the device's.
//!
//! **What the wall clock changes.** On a real device every late tick changes the result:
//! the world moved on while the command waited (and a stall tick releases). On a
//! lock-step device nothing a late tick or a stall does changes a sample or a command:
//! the loop's results are a function of its inputs alone, unless the clock or the outside
//! ends the run (`max_consecutive_misses`, a stall with `OnStall::Stop`, a signal, a
//! failed log): [`LoopOutcome::deterministic`], [`LoopOutcome::timing_changed_ticks`].

use std::sync::atomic::{AtomicBool, Ordering};

use hapbrake_core::guard::{GuardAction, GuardConfig, GuardStats, PassivityGuard};
use hapbrake_core::shape::{Planar, Shape};
use hapbrake_core::vector::Vector;
use hapbrake_core::{
    BrakeCommand, Controller, Device, DeviceError, Environment, ErrorKind, Kinematics, SensorSet,
    TickOutput,
};
use hapbrake_record::SimColumns;
use serde::{Deserialize, Serialize};

use crate::clock::Clock;
use crate::input::{NoInput, TickInput};
use crate::safety::{Fault, Phase, SafetyLimits, SafetyMonitor};
use crate::stats::TimingStats;
use crate::telemetry::{Sample, TelemetryTx};

/// How the next release time follows from this one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Schedule {
    /// `d_{k+1} = d_k + T`: absolute deadlines, no drift.
    Absolute,
    /// `d_{k+1} = wake_k + T`: the deadline follows the actual wake-up (relative sleeps
    /// drift; used for the naive loop, whose lateness is then its period error).
    Relative,
}

/// What follows a stall of the host (`loop.on_stall`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnStall {
    /// Re-synchronise the controller and go on (the stall is counted).
    Resume,
    /// End the run ([`Fault::Stall`], exit 4).
    Stop,
}

impl OnStall {
    /// `resume`, `stop`.
    pub fn as_str(&self) -> &'static str {
        match self {
            OnStall::Resume => "resume",
            OnStall::Stop => "stop",
        }
    }
}

/// What a stall of the host is, and what follows it (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StallPolicy {
    /// A tick that wakes this many periods or more after its deadline is a stall (0: no
    /// stall detection).
    pub periods: u32,
    /// What follows.
    pub action: OnStall,
}

impl Default for StallPolicy {
    /// 5 periods, resume (the shipped configuration's).
    fn default() -> Self {
        StallPolicy {
            periods: 5,
            action: OnStall::Resume,
        }
    }
}

/// What a failing log does to the run (`loop.on_log_error`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnLogError {
    /// Release the brakes and end the run ([`ExitReason::LogFailed`], exit 1).
    Stop,
    /// Go on without the log (the run's exit status is 1 at its end).
    Continue,
}

impl OnLogError {
    /// `stop`, `continue`.
    pub fn as_str(&self) -> &'static str {
        match self {
            OnLogError::Stop => "stop",
            OnLogError::Continue => "continue",
        }
    }
}

/// Parameters of the loop, for a device of shape `S` (the paper's [`Planar`] unless
/// named: the workspace box and the guard's deadbands are per task axis and per brake).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopParams<S: Shape = Planar> {
    /// The period T, ns.
    pub period_ns: u64,
    /// Stop (completed) after this many ticks; `None`: until the stop flag.
    pub max_ticks: Option<u64>,
    /// Absolute or relative deadlines.
    pub schedule: Schedule,
    /// Safety bounds.
    pub limits: SafetyLimits<S::Task>,
    /// The passivity guard (core's `PassivityGuard`): `None` off; in `Monitor` mode it
    /// counts brake-power and energy violations, in `Release` mode a violation is a fault.
    pub guard: Option<GuardConfig<S::Joint>>,
    /// What a stall of the host is and what follows it.
    pub stall: StallPolicy,
    /// Whether a failed log ends the run.
    pub on_log_error: OnLogError,
    /// The optional sensors the device declared: each must be in every sample
    /// ([`run_session`](crate::run_session) sets this from the device's
    /// `DeviceInfo::sensors`; for [`run_loop`] alone, give what the device has).
    pub declared: SensorSet,
    /// The device's time advances one period per tick, whatever the wall clock (the
    /// simulated device): a stall of the host then stalled the device too, so it is
    /// counted and re-phased but releases nothing and re-synchronises nothing (see the
    /// module docs), and the run can be [`LoopOutcome::deterministic`].
    pub lockstep_device: bool,
}

impl Default for LoopParams {
    /// 1 kHz until stopped, absolute deadlines, the default safety bounds and stall policy,
    /// no guard, a failed log stops the run, no declared sensors, a real device.
    fn default() -> Self {
        LoopParams {
            period_ns: 1_000_000,
            max_ticks: None,
            schedule: Schedule::Absolute,
            limits: SafetyLimits::default(),
            guard: None,
            stall: StallPolicy::default(),
            on_log_error: OnLogError::Stop,
            declared: SensorSet::NONE,
            lockstep_device: false,
        }
    }
}

/// Why the loop (or the session) ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ExitReason {
    /// `max_ticks` ticks ran.
    Completed,
    /// The stop flag was raised (SIGINT/SIGTERM).
    Interrupted,
    /// A fault released the brakes.
    Fault(Fault),
    /// The device does not match the configuration (see [`SessionReport::incompatible`](crate::SessionReport::incompatible)).
    Incompatible,
    /// The log could not be written and [`OnLogError::Stop`] released the brakes.
    LogFailed,
}

impl ExitReason {
    /// The `exit_reason` label of the JSON summary.
    pub fn label(&self) -> &'static str {
        match self {
            ExitReason::Completed => "completed",
            ExitReason::Interrupted => "interrupted",
            ExitReason::Fault(f) => f.reason(),
            ExitReason::Incompatible => "incompatible_device",
            ExitReason::LogFailed => "log_error",
        }
    }
}

/// What the loop did.
#[derive(Debug)]
pub struct LoopOutcome<E, S: Shape = Planar> {
    /// Why it ended.
    pub reason: ExitReason,
    /// The device error, when `reason` is a device fault.
    pub device_error: Option<E>,
    /// Ticks run (including the faulting one).
    pub ticks: u64,
    /// Ticks whose write ended after the next release time.
    pub missed_deadlines: u64,
    /// Ticks whose read + step + write took longer than the period.
    pub overruns: u64,
    /// The first release time, ns (clock time).
    pub start_ns: u64,
    /// The end of the last tick, ns (clock time).
    pub end_ns: u64,
    /// The wake-up of the last tick, ns (clock time).
    pub last_wake_ns: u64,
    /// The last tick's controller output.
    pub last: Option<TickOutput<S>>,
    /// Minimum normal energy seen, J.
    pub min_energy_n: f32,
    /// Minimum energy seen, J.
    pub min_energy: f32,
    /// Ticks from the first one with the handle inside the wall (the log's `contact`: the
    /// true handle when the device knows it, else the measured one) to the end.
    pub ticks_since_contact: u64,
    /// Of these, the ticks with the handle inside the wall.
    pub contact_ticks: u64,
    /// What the passivity guard saw (`None` when it was off).
    pub guard: Option<GuardStats>,
    /// Stalls of the host (ticks that woke [`StallPolicy::periods`] or more late).
    pub stalls: u64,
    /// The longest stall, ns (how late its tick woke).
    pub max_stall_ns: u64,
    /// The device was a lock-step one ([`LoopParams::lockstep_device`]).
    pub lockstep_device: bool,
}

impl<E, S: Shape> LoopOutcome<E, S> {
    /// The share of the ticks from the first contact on with the handle inside the wall
    /// (`None`: it never was), as `hapbrake sim` reports `contact_fraction`.
    pub fn contact_fraction(&self) -> Option<f64> {
        (self.ticks_since_contact > 0)
            .then(|| self.contact_ticks as f64 / self.ticks_since_contact as f64)
    }

    /// The ticks whose timing changed what the device did. On a real device, every missed
    /// deadline (its command reached a device that had moved on; the stall ticks, which
    /// released, are among them). On a `lockstep_device` (its time advances one period per
    /// tick whatever the wall clock: the simulator) none, since a late tick read the same
    /// sample and wrote the same command as an on-time one and a stall is only counted —
    /// except the stall that ended a run with `OnStall::Stop`, whose tick released.
    pub fn timing_changed_ticks(&self) -> u64 {
        if self.lockstep_device {
            u64::from(matches!(
                self.reason,
                ExitReason::Fault(Fault::Stall { .. })
            ))
        } else {
            self.missed_deadlines
        }
    }

    /// Whether the run's results are a function of its inputs alone, so that the same run
    /// gives the same numbers bit for bit: only on a `lockstep_device`, and only when
    /// neither the wall clock nor the outside ended it (`max_consecutive_misses`, a stall
    /// with `OnStall::Stop`, a signal, a failed log). A fault the samples cause (a sensor,
    /// the workspace, the passivity guard) is as deterministic as a completed run. A real
    /// device is never deterministic: it moves in real time, whatever the loop does.
    pub fn deterministic(&self) -> bool {
        let by_clock = matches!(
            self.reason,
            ExitReason::Interrupted
                | ExitReason::LogFailed
                | ExitReason::Fault(Fault::DeadlineMisses { .. } | Fault::Stall { .. })
        );
        self.lockstep_device && !by_clock
    }
}

/// What a device knows of a tick beyond its sensors: nothing (every real device). The
/// `truth` of [`run_loop`], [`run_session`](crate::run_session) and
/// [`Runner::run`](crate::Runner::run) for them.
pub fn no_truth<D: ?Sized>(_: &D) -> Option<SimColumns> {
    None
}

/// The torque actually written by a command, N·m.
fn written_torque<J: Vector>(c: &BrakeCommand<J>) -> J {
    if c.enable {
        c.torque
    } else {
        J::ZERO
    }
}

/// Run the periodic loop on an **active** device until `max_ticks`, the stop flag or a
/// fault. Allocation-free. `truth(dev)` is asked after each tick's successful write what
/// the device knows of that tick beyond its sensors (a simulated device's
/// [`SimColumns`]; [`no_truth`] for a real one): it goes into the tick's [`Sample`] and
/// decides its `contact`. It runs on the real-time thread: no allocation, lock or I/O.
#[allow(clippy::too_many_arguments)]
pub fn run_loop<D, C, K, E, T>(
    dev: &mut D,
    ctrl: &mut Controller<K, E>,
    clock: &mut C,
    params: &LoopParams<K::Shape>,
    stop: &AtomicBool,
    tx: &mut TelemetryTx<K::Shape>,
    stats: &mut TimingStats,
    truth: T,
) -> LoopOutcome<D::Error, K::Shape>
where
    D: Device<K::Shape>,
    C: Clock,
    K: Kinematics,
    E: Environment<Task = <K::Shape as Shape>::Task>,
    T: FnMut(&D) -> Option<SimColumns>,
{
    run_loop_with(
        dev,
        ctrl,
        clock,
        params,
        stop,
        tx,
        stats,
        truth,
        &mut NoInput,
    )
}

/// [`run_loop`] with a [`TickInput`]: at each tick boundary, before the device is read,
/// `input` applies what arrived to the controller's environment (a VE process's scene
/// updates), and sees the step's output after it; an `Err` of it releases the brakes and
/// ends the run with its fault (the tick is read, stepped and logged, its command the
/// release). Allocation-free as long as `input` is.
#[allow(clippy::too_many_arguments)]
pub fn run_loop_with<D, C, K, E, T, I>(
    dev: &mut D,
    ctrl: &mut Controller<K, E>,
    clock: &mut C,
    params: &LoopParams<K::Shape>,
    stop: &AtomicBool,
    tx: &mut TelemetryTx<K::Shape>,
    stats: &mut TimingStats,
    mut truth: T,
    input: &mut I,
) -> LoopOutcome<D::Error, K::Shape>
where
    D: Device<K::Shape>,
    C: Clock,
    K: Kinematics,
    E: Environment<Task = <K::Shape as Shape>::Task>,
    T: FnMut(&D) -> Option<SimColumns>,
    I: TickInput<E, K::Shape> + ?Sized,
{
    let period = params.period_ns.max(1);
    let mut safety = SafetyMonitor::new(params.limits);
    // Start one period from now, so that the first tick has a real deadline.
    let start = clock.now().saturating_add(period);
    let mut deadline = start;
    let mut o = LoopOutcome {
        reason: ExitReason::Completed,
        device_error: None,
        ticks: 0,
        missed_deadlines: 0,
        overruns: 0,
        start_ns: start,
        end_ns: start,
        last_wake_ns: start,
        last: None,
        min_energy_n: f32::INFINITY,
        min_energy: f32::INFINITY,
        ticks_since_contact: 0,
        contact_ticks: 0,
        guard: None,
        stalls: 0,
        max_stall_ns: 0,
        lockstep_device: params.lockstep_device,
    };
    let mut guard = params.guard.map(PassivityGuard::new);
    safety.declare(params.declared);
    let stall_ns = u64::from(params.stall.periods).saturating_mul(period);
    loop {
        if params.max_ticks.is_some_and(|m| o.ticks >= m) {
            o.reason = ExitReason::Completed;
            break;
        }
        clock.sleep_until(deadline);
        let wake = clock.now();
        let lateness = wake.saturating_sub(deadline);
        stats.lateness.record(lateness);
        if o.ticks > 0 {
            let interval = wake.saturating_sub(o.last_wake_ns);
            stats.period_error.record(interval.abs_diff(period));
        }
        let before_tick = if stop.load(Ordering::Relaxed) {
            Some(ExitReason::Interrupted)
        } else if params.on_log_error == OnLogError::Stop && tx.sink_failed() {
            Some(ExitReason::LogFailed)
        } else {
            None
        };
        if let Some(reason) = before_tick {
            o.reason = reason;
            let _ = dev.write(&BrakeCommand::RELEASE);
            o.end_ns = wake;
            break;
        }
        let stalled = stall_ns > 0 && lateness >= stall_ns;
        // a lock-step device stood still with the host: the controller's state is as fresh
        // as after an on-time tick, nothing to release or re-synchronise
        let stale = stalled && !params.lockstep_device;
        if stalled {
            o.stalls += 1;
            o.max_stall_ns = o.max_stall_ns.max(lateness);
        }
        // what arrived from outside the loop, applied between two steps
        let input_fault = input
            .before_step(ctrl.environment_mut(), o.ticks, wake)
            .err();
        o.ticks += 1;
        o.last_wake_ns = wake;
        // read
        let t0 = clock.now();
        let sensors = match dev.read() {
            Ok(s) => s,
            Err(e) => {
                o.reason = if e.kind() == ErrorKind::Interrupted {
                    ExitReason::Interrupted
                } else {
                    let kind = e.kind();
                    o.device_error = Some(e);
                    ExitReason::Fault(Fault::Device {
                        phase: Phase::Read,
                        kind,
                    })
                };
                let _ = dev.write(&BrakeCommand::RELEASE);
                o.end_ns = clock.now();
                break;
            }
        };
        // step + safety checks
        let t1 = clock.now();
        let mut out = ctrl.step(&sensors);
        input.after_step(&out);
        let mut fault = safety
            .check_sensors(&sensors)
            .and_then(|()| safety.check_output(&out))
            .err()
            .or(input_fault);
        if stalled && fault.is_none() && params.stall.action == OnStall::Stop {
            fault = Some(Fault::Stall {
                late_ns: lateness,
                periods: params.stall.periods,
            });
        }
        if let (Some(g), None, false) = (guard.as_mut(), fault, stale) {
            if let Some(v) = g.check(&mut out, sensors.qdot) {
                if params
                    .guard
                    .is_some_and(|c| c.action == GuardAction::Release)
                {
                    fault = Some(Fault::Passivity(v));
                }
            }
        }
        // a stall tick releases: the controller's state is as old as the pause; the tick's
        // output then says so, as the passivity guard's release does (`tau_cmd` 0)
        if fault.is_some() || stale {
            out.command = BrakeCommand::RELEASE;
            out.tau_cmd = Vector::ZERO;
        }
        let command = out.command;
        // write
        let t2 = clock.now();
        let written = dev.write(&command);
        let t3 = clock.now();
        stats.read.record(t1 - t0);
        stats.step.record(t2 - t1);
        stats.write.record(t3 - t2);
        stats.tick.record(t3 - wake);
        let missed = t3 > deadline.saturating_add(period);
        if missed {
            o.missed_deadlines += 1;
        }
        if t3 - t0 > period {
            o.overruns += 1;
        }
        o.min_energy = o.min_energy.min(out.energy);
        o.min_energy_n = o.min_energy_n.min(out.energy_n);
        let sim = if written.is_ok() { truth(dev) } else { None };
        // a scene's held contacts and the handle's depth in it (the true handle's when the
        // device knows it): a few dot products per shape
        let at = sim.as_ref().map_or(out.position, |c| {
            Vector::from_fn(|i| match i {
                0 => c.true_x as f32,
                _ => c.true_y as f32,
            })
        });
        let scene = ctrl.environment().scene_report(at);
        let contact = match (&sim, &scene) {
            (Some(c), _) => c.contact,
            // in a scene: the measured handle inside a shape (not a second proxy solve)
            (None, Some(r)) => r.depth > 0.0,
            (None, None) => {
                ctrl.environment()
                    .evaluate(out.position, out.velocity)
                    .in_contact
            }
        };
        if contact || o.ticks_since_contact > 0 {
            o.ticks_since_contact += 1;
        }
        if contact {
            o.contact_ticks += 1;
        }
        o.last = Some(out);
        o.end_ns = t3;
        tx.push(Sample {
            t_ns: wake.saturating_sub(start),
            sensors,
            out,
            contact,
            // brake 2's (a 1-brake device has none: unknown, not 0)
            tau_vec_sat2: if <K::Shape as Shape>::BRAKES >= 2 {
                <K::Shape as Shape>::saturate(out.tau_vec, ctrl.config().torque_limit).get(1)
            } else {
                f32::NAN
            },
            sim,
            scene,
            tau: if written.is_ok() {
                written_torque(&command)
            } else {
                Vector::ZERO
            },
            lateness_ns: lateness,
            read_ns: t1 - t0,
            step_ns: t2 - t1,
            write_ns: t3 - t2,
            missed,
        });
        if let Err(e) = written {
            o.reason = ExitReason::Fault(Fault::Device {
                phase: Phase::Write,
                kind: e.kind(),
            });
            o.device_error = Some(e);
            let _ = dev.write(&BrakeCommand::RELEASE);
            break;
        }
        if let Some(f) = fault {
            o.reason = ExitReason::Fault(f);
            break;
        }
        if let Err(f) = safety.deadline(missed) {
            o.reason = ExitReason::Fault(f);
            let _ = dev.write(&BrakeCommand::RELEASE);
            break;
        }
        if stalled {
            // OnStall::Resume (Stop ended above): start afresh from the next sample (not on
            // a lock-step device, which did not move), and re-phase the deadlines so that no
            // burst of catch-up ticks follows
            if stale {
                ctrl.resync();
                safety.resync();
            }
            deadline = wake;
        }
        deadline = match params.schedule {
            Schedule::Absolute => deadline.saturating_add(period),
            Schedule::Relative => wake.saturating_add(period),
        };
    }
    o.guard = guard.map(|g| g.stats());
    o
}
