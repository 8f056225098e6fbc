//! The device lifecycle around the loop.
//!
//! [`run_session`] is the state machine `Unconfigured → configure → Configured →
//! (device checks) → activate → Active → run → Deactivated`. Whatever happens — a fault,
//! a signal, a device error in any phase — the session ends by writing
//! [`BrakeCommand::RELEASE`] and calling [`Device::deactivate`], whose job is to have the
//! device *confirm* the release: a `deactivate` error means it did not (a run that had
//! completed or been interrupted then ends as a device fault in the `deactivate` phase,
//! and its message says that the brake may still be engaged).
//!
//! A device error of kind [`ErrorKind::Interrupted`] (a driver's wait cut short by
//! SIGINT/SIGTERM) in configure, activate or read ends the session as
//! [`ExitReason::Interrupted`], not as a device fault.

use std::sync::atomic::{AtomicBool, Ordering};

use hapbrake_core::shape::{Planar, Shape};
use hapbrake_core::{
    BrakeCommand, Controller, Device, DeviceError, DeviceInfo, Environment, ErrorKind, Kinematics,
};
use hapbrake_record::SimColumns;

use crate::clock::Clock;
use crate::control::{run_loop_with, ExitReason, LoopOutcome, LoopParams};
use crate::input::{NoInput, TickInput};
use crate::safety::{Fault, Phase};
use crate::stats::TimingStats;
use crate::telemetry::TelemetryTx;

/// Lifecycle states of the device during a session.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    /// Not configured yet.
    Unconfigured,
    /// `configure` succeeded.
    Configured,
    /// `activate` succeeded.
    Active,
    /// The loop ran.
    Ran,
    /// `deactivate` was called (brakes released).
    Deactivated,
}

impl State {
    /// `unconfigured`, `configured`, `active`, `ran`, `deactivated`.
    pub fn as_str(&self) -> &'static str {
        match self {
            State::Unconfigured => "unconfigured",
            State::Configured => "configured",
            State::Active => "active",
            State::Ran => "ran",
            State::Deactivated => "deactivated",
        }
    }
}

/// What a session did.
#[derive(Debug)]
pub struct SessionReport<E, S: Shape = Planar> {
    /// Why it ended.
    pub reason: ExitReason,
    /// The furthest state reached before deactivation.
    pub reached: State,
    /// The device's self-description, when configure succeeded.
    pub info: Option<DeviceInfo>,
    /// The device check's complaint, when the device does not fit the configuration.
    pub incompatible: Option<String>,
    /// The device error that ended the session, if any.
    pub device_error: Option<E>,
    /// A failure of the final `deactivate` (the session's result stands).
    pub deactivate_error: Option<E>,
    /// The loop's results (`None` when the loop never ran).
    pub outcome: Option<LoopOutcome<E, S>>,
}

/// Configure, check, activate, run and deactivate `dev`.
///
/// `check` compares the device's [`DeviceInfo`] with the configuration; an `Err` message
/// aborts before activation ([`ExitReason::Incompatible`]). `truth` is [`run_loop`](crate::run_loop)'s:
/// what the device knows of each tick beyond its sensors ([`crate::no_truth`] for a real
/// device).
#[allow(clippy::too_many_arguments)]
pub fn run_session<D, C, K, E, T>(
    dev: &mut D,
    ctrl: &mut Controller<K, E>,
    clock: &mut C,
    params: &LoopParams<K::Shape>,
    stop: &AtomicBool,
    tx: &mut TelemetryTx<K::Shape>,
    stats: &mut TimingStats,
    check: impl FnOnce(&DeviceInfo) -> Result<(), String>,
    truth: T,
) -> SessionReport<D::Error, K::Shape>
where
    D: Device<K::Shape>,
    C: Clock,
    K: Kinematics,
    E: Environment<Task = <K::Shape as Shape>::Task>,
    T: FnMut(&D) -> Option<SimColumns>,
{
    run_session_with(
        dev,
        ctrl,
        clock,
        params,
        stop,
        tx,
        stats,
        check,
        truth,
        &mut NoInput,
    )
}

/// [`run_session`] whose loop takes `input` at each tick boundary
/// ([`run_loop_with`]).
#[allow(clippy::too_many_arguments)]
pub fn run_session_with<D, C, K, E, T, I>(
    dev: &mut D,
    ctrl: &mut Controller<K, E>,
    clock: &mut C,
    params: &LoopParams<K::Shape>,
    stop: &AtomicBool,
    tx: &mut TelemetryTx<K::Shape>,
    stats: &mut TimingStats,
    check: impl FnOnce(&DeviceInfo) -> Result<(), String>,
    truth: T,
    input: &mut I,
) -> SessionReport<D::Error, K::Shape>
where
    D: Device<K::Shape>,
    C: Clock,
    K: Kinematics,
    E: Environment<Task = <K::Shape as Shape>::Task>,
    T: FnMut(&D) -> Option<SimColumns>,
    I: TickInput<E, K::Shape> + ?Sized,
{
    let mut r = SessionReport {
        reason: ExitReason::Completed,
        reached: State::Unconfigured,
        info: None,
        incompatible: None,
        device_error: None,
        deactivate_error: None,
        outcome: None,
    };
    let device_fault = |phase: Phase, e: &D::Error| {
        if e.kind() == ErrorKind::Interrupted {
            ExitReason::Interrupted
        } else if e.kind() == ErrorKind::Mismatch {
            // the device is not the configured one: the configuration's error, before
            // any braking (the driver's message names the key)
            ExitReason::Incompatible
        } else {
            ExitReason::Fault(Fault::Device {
                phase,
                kind: e.kind(),
            })
        }
    };
    let mut params = *params;
    'session: {
        match dev.configure() {
            Ok(info) => {
                r.info = Some(info);
                params.declared = info.sensors;
                r.reached = State::Configured;
                if let Err(msg) = check(&info) {
                    r.reason = ExitReason::Incompatible;
                    r.incompatible = Some(msg);
                    break 'session;
                }
            }
            Err(e) => {
                r.reason = device_fault(Phase::Configure, &e);
                r.device_error = Some(e);
                break 'session;
            }
        }
        if let Err(e) = dev.activate() {
            r.reason = device_fault(Phase::Activate, &e);
            r.device_error = Some(e);
            break 'session;
        }
        r.reached = State::Active;
        if stop.load(Ordering::Relaxed) {
            r.reason = ExitReason::Interrupted;
            break 'session;
        }
        let mut o = run_loop_with(dev, ctrl, clock, &params, stop, tx, stats, truth, input);
        r.reached = State::Ran;
        r.reason = o.reason;
        r.device_error = o.device_error.take();
        r.outcome = Some(o);
    }
    // Always leave the brakes released.
    let _ = dev.write(&BrakeCommand::<<K::Shape as Shape>::Joint>::RELEASE);
    if let Err(e) = dev.deactivate() {
        if matches!(
            r.reason,
            ExitReason::Completed | ExitReason::Interrupted | ExitReason::LogFailed
        ) {
            r.reason = ExitReason::Fault(Fault::Device {
                phase: Phase::Deactivate,
                kind: e.kind(),
            });
        }
        r.deactivate_error = Some(e);
    }
    r.reached = if r.reached == State::Unconfigured {
        State::Unconfigured
    } else {
        State::Deactivated
    };
    r
}

/// What the device must match (from the configuration's `[brakes]` and `[encoders]`, or a
/// device description's `[[brake]]` tables): one entry per brake, the count the device
/// must have.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceExpectation {
    /// The configured brake torque limits, N·m (N for a linear brake); the device's must
    /// not be lower.
    pub torque_limit: Vec<f64>,
    /// The configured encoder resolutions, counts/rev (per m for a linear brake; a device
    /// reporting 0 is not checked).
    pub counts_per_rev: Vec<u32>,
    /// The device description the values come from (its path, for the messages), `None`
    /// for the configuration's planar `[brakes]` and `[encoders]`.
    pub description: Option<String>,
}

impl DeviceExpectation {
    /// The paper's planar device's expectation: two brakes from `[brakes]` and
    /// `[encoders]`.
    pub fn planar(torque_limit: [f64; 2], counts_per_rev: [u32; 2]) -> Self {
        DeviceExpectation {
            torque_limit: torque_limit.to_vec(),
            counts_per_rev: counts_per_rev.to_vec(),
            description: None,
        }
    }
}

/// Compare a device's self-description with the configured brakes and encoders
/// ([`DeviceExpectation`]: one entry per configured brake).
pub fn check_device(info: &DeviceInfo, expect: &DeviceExpectation) -> Result<(), String> {
    let n = expect.torque_limit.len();
    let (limit_key, counts_key) = match &expect.description {
        Some(_) => ("torque_limit", "counts_per_unit"),
        None => ("brakes.torque_limit", "encoders.counts_per_rev"),
    };
    let key = |k: &str, i: usize| match &expect.description {
        Some(file) => format!("{file}: brake[{i}].{k}"),
        None => format!("{k}[{i}]"),
    };
    if usize::from(info.brakes) != n {
        return Err(match &expect.description {
            None => format!(
                "the device has {} brakes; the configuration describes a planar device with {n} (for another device give its description: --device FILE, docs/devices.md)",
                info.brakes
            ),
            Some(file) => format!(
                "the device has {} brakes; {file} describes {n} ([[brake]] tables): describe the device that is connected",
                info.brakes
            ),
        });
    }
    for (i, (&limit, &counts)) in expect
        .torque_limit
        .iter()
        .zip(&expect.counts_per_rev)
        .enumerate()
    {
        let dev_limit = f64::from(info.torque_limit.get(i).copied().unwrap_or(0.0));
        if limit > dev_limit * (1.0 + 1e-6) {
            return Err(format!(
                "{} = {limit} N·m exceeds the device's limit of {dev_limit} N·m",
                key(limit_key, i)
            ));
        }
        let dev_counts = info.counts_per_rev.get(i).copied().unwrap_or(0);
        if dev_counts != 0 && dev_counts != counts {
            return Err(format!(
                "{} = {counts} but the device reports {dev_counts}",
                key(counts_key, i)
            ));
        }
    }
    Ok(())
}
