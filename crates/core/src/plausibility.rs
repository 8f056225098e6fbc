//! Sensor plausibility: could the device physically have produced this reading?
//!
//! A control loop must not brake on a reading that cannot be true: a NaN or infinite
//! value (a driver bug, a broken cable read as garbage), a sensor the device declared
//! that is missing from the sample (read as "no hand torque", the controller would brake
//! on stick logic against a hand it cannot feel), a device clock that ran backwards (every
//! velocity derived from it is meaningless), a brake-shaft angle that moved further in one
//! tick than the mechanism can (an encoder that skipped or wrapped), a shaft speed beyond
//! the physical bound, or a handle outside the device's workspace.
//! These checks are pure functions of the sensors, the previous angle and the
//! [`PlausibilityLimits`]; they live here, beside [`crate::guard`], so that a firmware runs
//! exactly the checks the host's real-time loop (`hapbrake-rt`'s `SafetyMonitor`) runs.
//! Loop-level faults (missed deadlines, device errors) are the runtime's business, not
//! this module's.
//!
//! The checks are *fail-safe*: every comparison is written so that a NaN — in a reading
//! or in a limit — reports the reading as implausible rather than letting it through.
//!
//! ```
//! use hapbrake_core::plausibility::{Implausible, Plausibility, PlausibilityLimits};
//! use hapbrake_core::{Sensors, Vec2};
//!
//! let mut p = Plausibility::new(PlausibilityLimits::DEFAULT);
//! let s = |q: Vec2| Sensors { q, ..Sensors::default() };
//! assert_eq!(p.check_sensors(&s(Vec2::new(1.0, 2.0))), Ok(()));
//! // 0.8 rad in one tick is more than the 0.5 rad bound: an encoder that skipped
//! assert!(matches!(
//!     p.check_sensors(&s(Vec2::new(1.8, 2.0))),
//!     Err(Implausible::Jump { joint: 0, .. })
//! ));
//! assert_eq!(p.check_sensors(&s(Vec2::new(f32::NAN, 2.0))), Err(Implausible::NotFinite));
//! assert!(p.check_position(Vec2::new(0.1, 0.2)).is_ok());
//! assert!(p.check_position(Vec2::new(0.1, 0.4)).is_err()); // outside ±0.3 m
//! ```
//!
//! Panic contract: total, allocation-free, O(1) per call.

use crate::shape::{Planar, Shape};
use crate::vector::Vector;
use crate::{Real, SensorSet, Sensors};
use glam::Vec2;

/// The bounds of a plausible reading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlausibilityLimits<T: Vector = Vec2> {
    /// Lower corner of the allowed handle positions, m.
    pub workspace_min: T,
    /// Upper corner of the allowed handle positions, m.
    pub workspace_max: T,
    /// Largest plausible change of a brake-shaft angle in one tick, rad.
    pub max_q_jump_rad: Real,
    /// Largest plausible brake-shaft speed, rad/s.
    pub max_qdot_rad_s: Real,
}

impl PlausibilityLimits<Vec2> {
    /// A ±0.3 m square workspace, 0.5 rad per tick, 500 rad/s.
    pub const DEFAULT: PlausibilityLimits = PlausibilityLimits {
        workspace_min: Vec2::splat(-0.3),
        workspace_max: Vec2::splat(0.3),
        max_q_jump_rad: 0.5,
        max_qdot_rad_s: 500.0,
    };
}

impl Default for PlausibilityLimits<Vec2> {
    fn default() -> Self {
        PlausibilityLimits::DEFAULT
    }
}

/// Why a reading is implausible.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Implausible {
    /// A sensor value was NaN or infinite.
    NotFinite,
    /// A brake-shaft angle changed by more than the physical bound in one tick.
    Jump {
        /// Shaft index (0 or 1).
        joint: usize,
        /// The change, rad.
        delta_rad: Real,
        /// The bound, rad.
        limit_rad: Real,
    },
    /// A brake-shaft speed beyond the physical bound.
    Speed {
        /// Shaft index (0 or 1).
        joint: usize,
        /// The reading, rad/s.
        qdot_rad_s: Real,
        /// The bound, rad/s.
        limit_rad_s: Real,
    },
    /// The handle is outside the workspace.
    Workspace {
        /// The handle position, m (rad for a knob): its first [`Implausible::Workspace`]
        /// `dof` components, zero past them.
        position: [Real; 3],
        /// The device's task-space degrees of freedom (2 for the paper's planar devices).
        dof: u8,
    },
    /// The device's clock went backwards between two samples.
    TimeBackwards {
        /// The previous sample's timestamp, µs.
        from_us: u64,
        /// This sample's timestamp, µs.
        to_us: u64,
    },
    /// A sensor the device declared is missing from the sample.
    SensorMissing {
        /// Which: `"hand torque"` or `"hand force"`.
        sensor: &'static str,
    },
}

impl Implausible {
    /// A stable label: `sensor_not_finite`, `sensor_jump`, `sensor_speed`,
    /// `left_workspace`, `device_time_backwards`, `sensor_missing` (the `exit_reason` of
    /// `hapbrake run`).
    pub fn as_str(&self) -> &'static str {
        match self {
            Implausible::NotFinite => "sensor_not_finite",
            Implausible::Jump { .. } => "sensor_jump",
            Implausible::Speed { .. } => "sensor_speed",
            Implausible::Workspace { .. } => "left_workspace",
            Implausible::TimeBackwards { .. } => "device_time_backwards",
            Implausible::SensorMissing { .. } => "sensor_missing",
        }
    }
}

/// The first sensor of `declared` that `s` lacks.
pub fn check_declared<S: Shape>(declared: SensorSet, s: &Sensors<S>) -> Result<(), Implausible> {
    if declared.hand_torque && s.hand_torque.is_none() {
        return Err(Implausible::SensorMissing {
            sensor: "hand torque",
        });
    }
    if declared.hand_force && s.hand_force.is_none() {
        return Err(Implausible::SensorMissing {
            sensor: "hand force",
        });
    }
    Ok(())
}

/// A device timestamp `to_us` earlier than the previous `from_us` (equal is not judged
/// here: a clock that stops is a stale sample, the driver's business).
pub fn check_time(from_us: u64, to_us: u64) -> Result<(), Implausible> {
    if to_us < from_us {
        Err(Implausible::TimeBackwards { from_us, to_us })
    } else {
        Ok(())
    }
}

/// Whether every value of `s` is finite (the optional hand sensors only when present).
pub fn is_finite<S: Shape>(s: &Sensors<S>) -> bool {
    s.q.is_finite()
        && s.qdot.is_finite()
        && s.hand_torque.is_none_or(|t| t.is_finite())
        && s.hand_force.is_none_or(|f| f.is_finite())
}

/// The first shaft whose speed `|q̇_i|` exceeds `limit_rad_s` (a NaN speed or limit
/// exceeds), for any number of brakes (`Vec2` for the paper's two).
pub fn check_speed<J: Vector>(qdot: J, limit_rad_s: Real) -> Result<(), Implausible> {
    for joint in 0..J::DIM {
        let w = qdot.get(joint);
        if !(w.abs() <= limit_rad_s) {
            return Err(Implausible::Speed {
                joint,
                qdot_rad_s: w,
                limit_rad_s,
            });
        }
    }
    Ok(())
}

/// The first shaft whose angle moved by more than `limit_rad` from `prev` to `q` (a NaN
/// change or limit exceeds).
pub fn check_jump<J: Vector>(prev: J, q: J, limit_rad: Real) -> Result<(), Implausible> {
    for joint in 0..J::DIM {
        let delta_rad = libm::fabsf(q.get(joint) - prev.get(joint));
        if !(delta_rad <= limit_rad) {
            return Err(Implausible::Jump {
                joint,
                delta_rad,
                limit_rad,
            });
        }
    }
    Ok(())
}

/// Whether the handle position `p` (m; rad for a knob) lies in the closed box
/// `[min, max]` (a NaN position or bound is outside), in any task space.
pub fn check_workspace<T: Vector>(p: T, min: T, max: T) -> Result<(), Implausible> {
    if (0..T::DIM).all(|i| p.get(i) >= min.get(i) && p.get(i) <= max.get(i)) {
        Ok(())
    } else {
        Err(Implausible::Workspace {
            position: [p.get(0), p.get(1), p.get(2)],
            dof: u8::try_from(T::DIM).unwrap_or(u8::MAX),
        })
    }
}

/// The per-tick checks with the history they need (the last plausible brake-shaft angles
/// and device timestamp) and the sensors the device declared.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plausibility<S: Shape = Planar> {
    limits: PlausibilityLimits<S::Task>,
    declared: SensorSet,
    prev_q: Option<S::Joint>,
    prev_t: Option<u64>,
}

impl Plausibility {
    /// The paper's planar device's checks with no history (the first reading is not
    /// checked for a jump) and no declared optional sensor; [`Plausibility::of_shape`]
    /// for any other device.
    pub const fn new(limits: PlausibilityLimits) -> Self {
        Plausibility::of_shape(limits)
    }
}

impl<S: Shape> Plausibility<S> {
    /// Checks of a device of shape `S` (its workspace a box in its task space), with no
    /// history and no declared optional sensor.
    pub const fn of_shape(limits: PlausibilityLimits<S::Task>) -> Self {
        Plausibility {
            limits,
            declared: SensorSet::NONE,
            prev_q: None,
            prev_t: None,
        }
    }

    /// The same, requiring the sensors in `declared` on every reading (what the device
    /// said it has, [`crate::DeviceInfo::sensors`]).
    pub const fn with_declared(mut self, declared: SensorSet) -> Self {
        self.declared = declared;
        self
    }

    /// The limits.
    pub fn limits(&self) -> &PlausibilityLimits<S::Task> {
        &self.limits
    }

    /// Forget the previous reading (e.g. after the device was re-activated).
    pub fn reset(&mut self) {
        self.prev_q = None;
        self.prev_t = None;
    }

    /// Forget the previous angles but not the device time: after the loop lost time (a
    /// stall of the host) a large but real motion is not a jump, and the clock still may
    /// not run backwards.
    pub fn resync(&mut self) {
        self.prev_q = None;
    }

    /// Check one tick's sensors: finite, every declared sensor present, the device time
    /// not running backwards, speeds within bound, no jump from the last plausible
    /// reading. Only a plausible reading becomes the new reference.
    pub fn check_sensors(&mut self, s: &Sensors<S>) -> Result<(), Implausible> {
        if !is_finite(s) {
            return Err(Implausible::NotFinite);
        }
        check_declared(self.declared, s)?;
        if let Some(prev) = self.prev_t {
            check_time(prev, s.timestamp_us)?;
        }
        check_speed(s.qdot, self.limits.max_qdot_rad_s)?;
        if let Some(prev) = self.prev_q {
            check_jump(prev, s.q, self.limits.max_q_jump_rad)?;
        }
        self.prev_q = Some(s.q);
        self.prev_t = Some(s.timestamp_us);
        Ok(())
    }

    /// Check the handle position (m) against the workspace.
    pub fn check_position(&self, p: S::Task) -> Result<(), Implausible> {
        check_workspace(p, self.limits.workspace_min, self.limits.workspace_max)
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
    fn nan_jump_and_speed() {
        let mut m = Plausibility::new(PlausibilityLimits::DEFAULT);
        assert!(m.check_sensors(&sensors(Vec2::new(0.0, 0.0))).is_ok());
        assert!(m.check_sensors(&sensors(Vec2::new(0.4, 0.0))).is_ok());
        assert!(matches!(
            m.check_sensors(&sensors(Vec2::new(0.4, 1.0))),
            Err(Implausible::Jump { joint: 1, .. })
        ));
        let fast = Sensors {
            q: Vec2::new(0.4, 0.0),
            qdot: Vec2::new(0.0, -600.0),
            ..Sensors::default()
        };
        assert!(matches!(
            m.check_sensors(&fast),
            Err(Implausible::Speed { joint: 1, .. })
        ));
        assert_eq!(
            m.check_sensors(&sensors(Vec2::new(Real::NAN, 0.0))),
            Err(Implausible::NotFinite)
        );
        let s = Sensors {
            hand_force: Some(Vec2::new(Real::INFINITY, 0.0)),
            ..Sensors::default()
        };
        assert_eq!(m.check_sensors(&s), Err(Implausible::NotFinite));
    }

    #[test]
    fn workspace() {
        let m = Plausibility::new(PlausibilityLimits::DEFAULT);
        assert!(m.check_position(Vec2::new(0.1, 0.2)).is_ok());
        assert!(matches!(
            m.check_position(Vec2::new(0.1, 0.31)),
            Err(Implausible::Workspace { .. })
        ));
        assert!(m.check_position(Vec2::new(Real::NAN, 0.0)).is_err());
    }

    #[test]
    fn a_declared_sensor_must_be_there_and_time_must_not_run_backwards() {
        let declared = SensorSet {
            hand_torque: true,
            hand_force: false,
        };
        let mut m = Plausibility::new(PlausibilityLimits::DEFAULT).with_declared(declared);
        let at = |t: u64, torque: Option<Vec2>| Sensors {
            timestamp_us: t,
            hand_torque: torque,
            ..Sensors::default()
        };
        assert_eq!(m.check_sensors(&at(1000, Some(Vec2::ZERO))), Ok(()));
        assert_eq!(
            m.check_sensors(&at(2000, None)),
            Err(Implausible::SensorMissing {
                sensor: "hand torque"
            })
        );
        // the same clock value again is a stale sample (the driver's), not backwards
        assert_eq!(m.check_sensors(&at(1000, Some(Vec2::ZERO))), Ok(()));
        assert_eq!(
            m.check_sensors(&at(999, Some(Vec2::ZERO))),
            Err(Implausible::TimeBackwards {
                from_us: 1000,
                to_us: 999
            })
        );
        // the rejected reading is not the new reference, and a resync keeps the time
        m.resync();
        assert!(m.check_sensors(&at(998, Some(Vec2::ZERO))).is_err());
        m.reset();
        assert_eq!(m.check_sensors(&at(5, Some(Vec2::ZERO))), Ok(()));
        // nothing declared: absence is fine
        let mut none = Plausibility::new(PlausibilityLimits::DEFAULT);
        assert_eq!(none.check_sensors(&at(0, None)), Ok(()));
    }

    #[test]
    fn a_nan_limit_fails_safe() {
        let mut m = Plausibility::new(PlausibilityLimits {
            max_qdot_rad_s: Real::NAN,
            ..PlausibilityLimits::DEFAULT
        });
        assert!(m.check_sensors(&sensors(Vec2::ZERO)).is_err());
    }
}
