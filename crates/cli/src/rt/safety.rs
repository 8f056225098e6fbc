//! Safety checks on every tick, and why a run ended.
//!
//! [`SafetyMonitor`] looks at each tick's sensors (NaN, implausible jumps), at the
//! controller's output (faults reported by core: singular configuration, missing hand
//! force; leaving the workspace) and at the loop's timing (consecutive missed
//! deadlines). Every check is O(1), allocation-free, and returns a [`Fault`] that makes
//! the loop release the brakes and stop.

use hapbrake_core::guard::Violation;
use hapbrake_core::{ErrorKind, Sensors, StepFault, TickOutput, Vec2};

/// Bounds of the safety checks (from the `[loop]` table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafetyLimits {
    /// Lower corner of the allowed handle positions, m.
    pub workspace_min: Vec2,
    /// Upper corner of the allowed handle positions, m.
    pub workspace_max: Vec2,
    /// Largest plausible change of a brake-shaft angle in one tick, rad.
    pub max_q_jump_rad: f32,
    /// Largest plausible brake-shaft speed, rad/s.
    pub max_qdot_rad_s: f32,
    /// This many missed deadlines in a row are a fault.
    pub max_consecutive_misses: u32,
}

impl Default for SafetyLimits {
    fn default() -> Self {
        SafetyLimits {
            workspace_min: Vec2::splat(-0.3),
            workspace_max: Vec2::splat(0.3),
            max_q_jump_rad: 0.5,
            max_qdot_rad_s: 500.0,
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
    /// A sensor value was NaN or infinite.
    SensorNotFinite,
    /// A brake-shaft angle changed by more than the physical bound in one tick.
    SensorJump {
        /// Shaft index (0 or 1).
        joint: usize,
        /// The change, rad.
        delta_rad: f32,
        /// The bound, rad.
        limit_rad: f32,
    },
    /// A brake-shaft speed beyond the physical bound.
    SensorSpeed {
        /// Shaft index (0 or 1).
        joint: usize,
        /// The reading, rad/s.
        qdot_rad_s: f32,
        /// The bound, rad/s.
        limit_rad_s: f32,
    },
    /// The handle left the configured workspace.
    Workspace {
        /// The measured handle position, m.
        position: Vec2,
    },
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
}

impl Fault {
    /// The `exit_reason` label in the JSON summary.
    pub fn reason(&self) -> &'static str {
        match self {
            Fault::Device { .. } => "device_error",
            Fault::SensorNotFinite => "sensor_not_finite",
            Fault::SensorJump { .. } => "sensor_jump",
            Fault::SensorSpeed { .. } => "sensor_speed",
            Fault::Workspace { .. } => "left_workspace",
            Fault::Singular { .. } => "singular_configuration",
            Fault::MissingHandForce => "missing_hand_force",
            Fault::Passivity(_) => "passivity",
            Fault::DeadlineMisses { .. } => "missed_deadlines",
        }
    }
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::Device { phase, kind } => {
                write!(f, "device error in {} ({kind:?})", phase.as_str())
            }
            Fault::SensorNotFinite => write!(f, "a sensor value was NaN or infinite"),
            Fault::SensorJump {
                joint,
                delta_rad,
                limit_rad,
            } => write!(
                f,
                "brake-shaft angle q{} jumped by {delta_rad} rad in one tick (limit loop.max_q_jump_rad = {limit_rad} rad)",
                joint + 1
            ),
            Fault::SensorSpeed {
                joint,
                qdot_rad_s,
                limit_rad_s,
            } => write!(
                f,
                "brake-shaft speed qdot{} = {qdot_rad_s} rad/s is beyond the physical bound (loop.max_qdot_rad_s = {limit_rad_s} rad/s)",
                joint + 1
            ),
            Fault::Workspace { position } => write!(
                f,
                "the handle left the workspace at ({}, {}) m (loop.workspace_min/max)",
                position.x, position.y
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
                "{consecutive} consecutive missed deadlines (loop.max_consecutive_misses)"
            ),
        }
    }
}

/// The per-tick safety checks.
#[derive(Clone, Debug)]
pub struct SafetyMonitor {
    limits: SafetyLimits,
    prev_q: Option<Vec2>,
    consecutive_misses: u32,
}

impl SafetyMonitor {
    /// A monitor with no history.
    pub fn new(limits: SafetyLimits) -> Self {
        SafetyMonitor {
            limits,
            prev_q: None,
            consecutive_misses: 0,
        }
    }

    /// The limits.
    pub fn limits(&self) -> &SafetyLimits {
        &self.limits
    }

    /// Check one tick's sensors before the controller runs.
    pub fn check_sensors(&mut self, s: &Sensors) -> Result<(), Fault> {
        let finite = s.q.is_finite()
            && s.qdot.is_finite()
            && s.hand_torque.is_none_or(|t| t.is_finite())
            && s.hand_force.is_none_or(|f| f.is_finite());
        if !finite {
            return Err(Fault::SensorNotFinite);
        }
        for (joint, w) in [s.qdot.x, s.qdot.y].into_iter().enumerate() {
            if w.abs() > self.limits.max_qdot_rad_s {
                return Err(Fault::SensorSpeed {
                    joint,
                    qdot_rad_s: w,
                    limit_rad_s: self.limits.max_qdot_rad_s,
                });
            }
        }
        if let Some(prev) = self.prev_q {
            let d = (s.q - prev).abs();
            for (joint, delta) in [d.x, d.y].into_iter().enumerate() {
                if delta > self.limits.max_q_jump_rad {
                    return Err(Fault::SensorJump {
                        joint,
                        delta_rad: delta,
                        limit_rad: self.limits.max_q_jump_rad,
                    });
                }
            }
        }
        self.prev_q = Some(s.q);
        Ok(())
    }

    /// Check the controller's output: core's faults and the workspace.
    pub fn check_output(&self, out: &TickOutput) -> Result<(), Fault> {
        match out.fault {
            Some(StepFault::NonFiniteSensor) => return Err(Fault::SensorNotFinite),
            Some(StepFault::Singular(s)) => return Err(Fault::Singular { det: s.det }),
            Some(StepFault::MissingHandForce) => return Err(Fault::MissingHandForce),
            None => {}
        }
        let p = out.position;
        let inside =
            p.cmpge(self.limits.workspace_min).all() && p.cmple(self.limits.workspace_max).all();
        if inside {
            Ok(())
        } else {
            Err(Fault::Workspace { position: p })
        }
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

    fn sensors(q: Vec2) -> Sensors {
        Sensors {
            q,
            ..Sensors::default()
        }
    }

    #[test]
    fn nan_and_jump() {
        let mut m = SafetyMonitor::new(SafetyLimits::default());
        assert!(m.check_sensors(&sensors(Vec2::new(0.0, 0.0))).is_ok());
        assert!(m.check_sensors(&sensors(Vec2::new(0.4, 0.0))).is_ok());
        assert!(matches!(
            m.check_sensors(&sensors(Vec2::new(0.4, 1.0))),
            Err(Fault::SensorJump { joint: 1, .. })
        ));
        let fast = Sensors {
            q: Vec2::new(0.4, 0.0),
            qdot: Vec2::new(0.0, -600.0),
            ..Sensors::default()
        };
        assert!(matches!(
            m.check_sensors(&fast),
            Err(Fault::SensorSpeed { joint: 1, .. })
        ));
        assert_eq!(
            m.check_sensors(&sensors(Vec2::new(f32::NAN, 0.0))),
            Err(Fault::SensorNotFinite)
        );
        let s = Sensors {
            hand_force: Some(Vec2::new(f32::INFINITY, 0.0)),
            ..Sensors::default()
        };
        assert_eq!(m.check_sensors(&s), Err(Fault::SensorNotFinite));
    }

    #[test]
    fn workspace() {
        let m = SafetyMonitor::new(SafetyLimits::default());
        let mut out = TickOutput {
            position: Vec2::new(0.1, 0.2),
            ..TickOutput::default()
        };
        assert!(m.check_output(&out).is_ok());
        out.position = Vec2::new(0.1, 0.31);
        assert!(matches!(m.check_output(&out), Err(Fault::Workspace { .. })));
    }

    #[test]
    fn consecutive_misses() {
        let mut m = SafetyMonitor::new(SafetyLimits {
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
}
