//! Safety checks on every tick, and why a run ended.
//!
//! [`SafetyMonitor`] runs core's sensor-plausibility checks
//! ([`hapbrake_core::plausibility`]: NaN, implausible jumps and speeds, the workspace) on
//! each tick's sensors and the controller's position, turns the faults core reports in a
//! [`TickOutput`] (singular configuration, missing hand force) into [`Fault`]s, and adds
//! what only a loop can see: consecutive missed deadlines and stalls of the host. Every check is O(1),
//! allocation-free, and returns a [`Fault`] that makes the loop release the brakes and
//! stop.

use hapbrake_core::guard::Violation;
use hapbrake_core::plausibility::{Implausible, Plausibility, PlausibilityLimits};
use hapbrake_core::shape::{Planar, Shape};
use hapbrake_core::vector::Vector;
use hapbrake_core::{ErrorKind, SensorSet, Sensors, StepFault, TickOutput, Vec2};

/// Bounds of the safety checks (the `[loop]` table of the configuration).
///
/// Generic over the task-space vector `T` (`Vec2` for the paper's planar devices; `f32`
/// for a knob or slider, whose workspace is an interval, rad or m; `Vec3` for a spatial
/// arm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafetyLimits<T: Vector = Vec2> {
    /// Lower corner of the allowed handle positions, m (rad for a knob).
    pub workspace_min: T,
    /// Upper corner of the allowed handle positions, m (rad for a knob).
    pub workspace_max: T,
    /// Largest plausible change of a brake-shaft angle in one tick, rad.
    pub max_q_jump_rad: f32,
    /// Largest plausible brake-shaft speed, rad/s.
    pub max_qdot_rad_s: f32,
    /// This many missed deadlines in a row are a fault.
    pub max_consecutive_misses: u32,
}

impl<T: Vector> SafetyLimits<T> {
    /// The sensor bounds, as core's plausibility checks take them.
    pub fn plausibility(&self) -> PlausibilityLimits<T> {
        PlausibilityLimits {
            workspace_min: self.workspace_min,
            workspace_max: self.workspace_max,
            max_q_jump_rad: self.max_q_jump_rad,
            max_qdot_rad_s: self.max_qdot_rad_s,
        }
    }
}

impl Default for SafetyLimits {
    fn default() -> Self {
        let p = PlausibilityLimits::DEFAULT;
        SafetyLimits {
            workspace_min: p.workspace_min,
            workspace_max: p.workspace_max,
            max_q_jump_rad: p.max_q_jump_rad,
            max_qdot_rad_s: p.max_qdot_rad_s,
            max_consecutive_misses: 10,
        }
    }
}

/// Which phase of a tick a device error came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// `Device::configure`.
    Configure,
    /// `Device::activate`.
    Activate,
    /// `Device::read`.
    Read,
    /// `Device::write`.
    Write,
    /// `Device::deactivate`.
    Deactivate,
}

impl Phase {
    /// `"configure"`, `"read"`, ….
    pub fn as_str(&self) -> &'static str {
        match self {
            Phase::Configure => "configure",
            Phase::Activate => "activate",
            Phase::Read => "read",
            Phase::Write => "write",
            Phase::Deactivate => "deactivate",
        }
    }
}

/// A reason to release the brakes and stop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fault {
    /// The device failed.
    Device {
        /// In which call.
        phase: Phase,
        /// The driver's error category.
        kind: ErrorKind,
    },
    /// A sensor reading or the handle position is implausible (core's
    /// [`hapbrake_core::plausibility`]: NaN, a jump, a speed, the workspace).
    Implausible(Implausible),
    /// The arm is at a singular configuration (|sin| of the Jacobian columns' angle).
    Singular {
        /// `det J`, m²/rad².
        det: f32,
    },
    /// The direct controller got no hand force.
    MissingHandForce,
    /// The passivity guard (in `release` mode) saw a brake about to do positive work, or
    /// the normal energy below its floor.
    Passivity(Violation),
    /// Too many consecutive missed deadlines.
    DeadlineMisses {
        /// How many in a row.
        consecutive: u32,
    },
    /// The host stalled and `loop.on_stall = "stop"`.
    Stall {
        /// How late the tick woke, ns.
        late_ns: u64,
        /// The threshold, periods (`loop.stall_periods`).
        periods: u32,
    },
    /// The VE process fell silent for longer than `ve.timeout_ms` and `ve.on_timeout =
    /// "release"` (a [`crate::TickInput`]'s fault, `hapbrake-ve`).
    VeSilent {
        /// How long it had been silent, µs (its last message's arrival to this tick).
        silent_us: u64,
        /// `ve.timeout_ms`.
        timeout_ms: u32,
    },
}

impl Fault {
    /// The `exit_reason` label in the JSON summary.
    pub fn reason(&self) -> &'static str {
        match self {
            Fault::Device { .. } => "device_error",
            Fault::Implausible(i) => i.as_str(),
            Fault::Singular { .. } => "singular_configuration",
            Fault::MissingHandForce => "missing_hand_force",
            Fault::Passivity(_) => "passivity",
            Fault::DeadlineMisses { .. } => "missed_deadlines",
            Fault::Stall { .. } => "stall",
            Fault::VeSilent { .. } => "ve_timeout",
        }
    }
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::Device { phase, kind } => {
                write!(f, "device error in {} ({kind:?})", phase.as_str())
            }
            Fault::Implausible(Implausible::NotFinite) => {
                write!(f, "a sensor value was NaN or infinite")
            }
            Fault::Implausible(Implausible::Jump {
                joint,
                delta_rad,
                limit_rad,
            }) => write!(
                f,
                "brake-shaft angle q{} jumped by {delta_rad} rad in one tick (limit loop.max_q_jump_rad = {limit_rad} rad)",
                joint + 1
            ),
            Fault::Implausible(Implausible::Speed {
                joint,
                qdot_rad_s,
                limit_rad_s,
            }) => write!(
                f,
                "brake-shaft speed qdot{} = {qdot_rad_s} rad/s is beyond the physical bound (loop.max_qdot_rad_s = {limit_rad_s} rad/s)",
                joint + 1
            ),
            Fault::Implausible(Implausible::Workspace { position, dof }) => {
                let [x, y, z] = *position;
                match dof {
                    1 => write!(
                        f,
                        "the handle left the workspace at {x} (the device description's [workspace])"
                    ),
                    3 => write!(
                        f,
                        "the handle left the workspace at ({x}, {y}, {z}) m (the device description's [workspace])"
                    ),
                    _ => write!(
                        f,
                        "the handle left the workspace at ({x}, {y}) m (loop.workspace_min/max; with --device, the description's [workspace])"
                    ),
                }
            }
            Fault::Implausible(Implausible::TimeBackwards { from_us, to_us }) => write!(
                f,
                "the device's clock ran backwards by {} µs (from {from_us} to {to_us} µs): its velocities cannot be trusted; check the device's firmware",
                from_us - to_us
            ),
            Fault::Implausible(Implausible::SensorMissing { sensor }) => write!(
                f,
                "the device declared a {sensor} sensor but its sample has none: the sensor or its link failed"
            ),
            Fault::Singular { det } => {
                write!(f, "singular configuration (det J = {det:e} m²/rad²)")
            }
            Fault::MissingHandForce => write!(
                f,
                "the direct controller needs a hand force sensor and the device sent none"
            ),
            Fault::Passivity(Violation::PositiveWork { brake, power }) => write!(
                f,
                "passivity guard: brake {} would deliver {power} W to the arm (loop.passivity_power_tolerance_w)",
                brake + 1
            ),
            Fault::Passivity(Violation::EnergyBound { energy_n }) => write!(
                f,
                "passivity guard: normal energy {energy_n} J fell below loop.passivity_energy_n_floor"
            ),
            Fault::DeadlineMisses { consecutive } => write!(
                f,
                "{consecutive} consecutive missed deadlines (loop.max_consecutive_misses): the host \
                 could not keep the period; give the loop real-time priority (run as root or \
                 raise `ulimit -r`, docs/realtime.md), keep other load off its CPU (loop.cpu), \
                 or lower controller.rate_hz"
            ),
            Fault::Stall { late_ns, periods } => write!(
                f,
                "the host stalled: a tick woke {:.1} ms late, ≥ {periods} periods (loop.stall_periods; loop.on_stall = \"stop\")",
                *late_ns as f64 * 1e-6
            ),
            Fault::VeSilent {
                silent_us,
                timeout_ms,
            } => write!(
                f,
                "the VE fell silent: no message for {:.1} ms (ve.timeout_ms = {timeout_ms}; \
                 ve.on_timeout = \"release\"): check the VE process, or send heartbeats \
                 (docs/ve.md)",
                *silent_us as f64 * 1e-3
            ),
        }
    }
}

/// The per-tick safety checks.
#[derive(Clone, Debug)]
pub struct SafetyMonitor<S: Shape = Planar> {
    limits: SafetyLimits<S::Task>,
    sensors: Plausibility<S>,
    consecutive_misses: u32,
}

impl<S: Shape> SafetyMonitor<S> {
    /// A monitor with no history.
    pub fn new(limits: SafetyLimits<S::Task>) -> Self {
        SafetyMonitor {
            limits,
            sensors: Plausibility::of_shape(limits.plausibility()),
            consecutive_misses: 0,
        }
    }

    /// The limits.
    pub fn limits(&self) -> &SafetyLimits<S::Task> {
        &self.limits
    }

    /// Require the sensors in `declared` on every tick (the device's declaration).
    pub fn declare(&mut self, declared: SensorSet) {
        self.sensors = Plausibility::of_shape(self.limits.plausibility()).with_declared(declared);
    }

    /// After a stall of the host: forget the previous angles (a large real motion across
    /// the pause is not a jump); the device's clock still may not run backwards.
    pub fn resync(&mut self) {
        self.sensors.resync();
    }

    /// Check one tick's sensors before the controller runs.
    pub fn check_sensors(&mut self, s: &Sensors<S>) -> Result<(), Fault> {
        self.sensors.check_sensors(s).map_err(Fault::Implausible)
    }

    /// Check the controller's output: core's faults and the workspace.
    pub fn check_output(&self, out: &TickOutput<S>) -> Result<(), Fault> {
        match out.fault {
            Some(StepFault::NonFiniteSensor) => {
                return Err(Fault::Implausible(Implausible::NotFinite))
            }
            Some(StepFault::Singular(s)) => return Err(Fault::Singular { det: s.det }),
            Some(StepFault::MissingHandForce) => return Err(Fault::MissingHandForce),
            None => {}
        }
        self.sensors
            .check_position(out.position)
            .map_err(Fault::Implausible)
    }

    /// Account one tick's deadline; `missed` when its work ended after the next release.
    pub fn deadline(&mut self, missed: bool) -> Result<(), Fault> {
        if missed {
            self.consecutive_misses += 1;
            if self.consecutive_misses >= self.limits.max_consecutive_misses {
                return Err(Fault::DeadlineMisses {
                    consecutive: self.consecutive_misses,
                });
            }
        } else {
            self.consecutive_misses = 0;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensor_faults_come_from_core_with_their_labels() {
        let mut m: SafetyMonitor = SafetyMonitor::new(SafetyLimits::default());
        let at = |q| Sensors {
            q,
            ..Sensors::default()
        };
        assert!(m.check_sensors(&at(Vec2::new(0.0, 0.0))).is_ok());
        let f = m.check_sensors(&at(Vec2::new(0.0, 1.0))).unwrap_err();
        assert!(matches!(
            f,
            Fault::Implausible(Implausible::Jump { joint: 1, .. })
        ));
        assert_eq!(f.reason(), "sensor_jump");
        assert!(f.to_string().contains("q2 jumped by 1 rad"), "{f}");
        assert!(f.to_string().contains("loop.max_q_jump_rad = 0.5"), "{f}");
        let nan = m.check_sensors(&at(Vec2::new(f32::NAN, 0.0))).unwrap_err();
        assert_eq!(nan.reason(), "sensor_not_finite");
    }

    #[test]
    fn workspace_and_core_faults() {
        let m: SafetyMonitor = SafetyMonitor::new(SafetyLimits::default());
        let mut out = TickOutput {
            position: Vec2::new(0.1, 0.2),
            ..TickOutput::default()
        };
        assert!(m.check_output(&out).is_ok());
        out.position = Vec2::new(0.1, 0.31);
        let f = m.check_output(&out).unwrap_err();
        assert_eq!(f.reason(), "left_workspace");
        assert!(f.to_string().contains("left the workspace"), "{f}");
        out.position = Vec2::new(0.1, 0.2);
        out.fault = Some(StepFault::NonFiniteSensor);
        assert_eq!(
            m.check_output(&out),
            Err(Fault::Implausible(Implausible::NotFinite))
        );
    }

    #[test]
    fn consecutive_misses() {
        let mut m: SafetyMonitor = SafetyMonitor::new(SafetyLimits {
            max_consecutive_misses: 3,
            ..SafetyLimits::default()
        });
        assert!(m.deadline(true).is_ok());
        assert!(m.deadline(true).is_ok());
        assert!(m.deadline(false).is_ok());
        assert!(m.deadline(true).is_ok());
        assert!(m.deadline(true).is_ok());
        assert_eq!(
            m.deadline(true),
            Err(Fault::DeadlineMisses { consecutive: 3 })
        );
    }

    /// Issue 13 item 11: the message names the key and what to do about it.
    #[test]
    fn missed_deadlines_name_the_key_and_a_remedy() {
        let m = Fault::DeadlineMisses { consecutive: 10 }.to_string();
        for w in [
            "loop.max_consecutive_misses",
            "ulimit -r",
            "docs/realtime.md",
            "controller.rate_hz",
        ] {
            assert!(m.contains(w), "`{w}` missing in: {m}");
        }
    }
}
