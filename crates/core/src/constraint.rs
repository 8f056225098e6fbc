//! The passive constraint of a brake (paper eq. 1a/1b, Karnopp's stick-slip model).
//!
//! A brake can only produce a torque against the motion of its shaft (slip), or, when
//! the shaft is at rest (stick), against the external torque that acts on it. Slip is
//! decided with a velocity deadband `|q̇| > deadband` (Karnopp): an encoder-differenced
//! velocity is never exactly zero while the shaft moves and rarely exactly zero while it
//! rests. In stick only the *sign* of the hand torque matters (the paper reads it from a
//! force/torque sensor); without a sensor the hand torque is unknown and a stuck brake is
//! given no torque, as eq. 1b gives for `τ_h = 0`.
//!
//! Panic contract: every function here is total over all inputs, including NaN and
//! infinities (a NaN velocity or torque yields a released brake).

use crate::Real;

/// The motion state of one brake shaft.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mode {
    /// `|q̇| > deadband`: the shaft slips in the positive direction.
    SlipPositive,
    /// `|q̇| > deadband`: the shaft slips in the negative direction.
    SlipNegative,
    /// `|q̇| ≤ deadband`: the shaft sticks.
    Stick,
}

impl Mode {
    /// Classify a shaft velocity `qdot` (rad/s) against `deadband` (rad/s, ≥ 0).
    pub fn of(qdot: Real, deadband: Real) -> Mode {
        if qdot > deadband {
            Mode::SlipPositive
        } else if qdot < -deadband {
            Mode::SlipNegative
        } else {
            Mode::Stick
        }
    }
}

/// `sgn(x)` with `sgn(0) = 0` and `sgn(NaN) = 0`.
pub fn sgn(x: Real) -> Real {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The torque sign a brake can produce now: `+1`, `-1`, or `0` (none).
///
/// Slip: opposite to the velocity. Stick: opposite to the hand torque `tau_h` (N·m), or
/// none when the hand torque is unknown or zero.
pub fn available_sign(qdot: Real, tau_h: Option<Real>, deadband: Real) -> Real {
    match Mode::of(qdot, deadband) {
        Mode::SlipPositive => -1.0,
        Mode::SlipNegative => 1.0,
        Mode::Stick => -sgn(tau_h.unwrap_or(0.0)),
    }
}

/// The passive constraint, eq. 1: the brake control torque τ_c for a desired torque
/// `tau_d` (N·m) on a shaft moving at `qdot` (rad/s) with external torque `tau_h` (N·m).
///
/// Slip (eq. 1a): `τ_c = −sgn(q̇)|τ_d|` if `sgn(q̇) ≠ sgn(τ_d)`, else 0.
/// Stick (eq. 1b): `τ_c = −sgn(τ_h)|τ_d|` if `sgn(τ_h) ≠ sgn(τ_d)`, else 0.
///
/// The result is always either `τ_d` or `0`, and in slip `τ_c · q̇ ≤ 0`.
pub fn passive_constraint(tau_d: Real, qdot: Real, tau_h: Option<Real>, deadband: Real) -> Real {
    let s = match Mode::of(qdot, deadband) {
        Mode::SlipPositive | Mode::SlipNegative => sgn(qdot),
        Mode::Stick => sgn(tau_h.unwrap_or(0.0)),
    };
    if !tau_d.is_finite() || tau_d == 0.0 || qdot.is_nan() {
        return 0.0;
    }
    if s != sgn(tau_d) {
        -s * libm::fabsf(tau_d)
    } else {
        0.0
    }
}

/// Whether a desired torque is achievable as it is (the passive constraint leaves it
/// unchanged). A zero torque is always achievable.
pub fn achievable(tau_d: Real, qdot: Real, tau_h: Option<Real>, deadband: Real) -> bool {
    tau_d == 0.0 || passive_constraint(tau_d, qdot, tau_h, deadband) == tau_d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slip_opposes_motion() {
        assert_eq!(passive_constraint(-0.3, 1.0, None, 0.01), -0.3);
        assert_eq!(passive_constraint(0.3, 1.0, None, 0.01), 0.0);
        assert_eq!(passive_constraint(0.3, -1.0, None, 0.01), 0.3);
        assert_eq!(passive_constraint(-0.3, -1.0, None, 0.01), 0.0);
    }

    #[test]
    fn stick_opposes_hand_torque() {
        assert_eq!(passive_constraint(-0.3, 0.0, Some(0.2), 0.01), -0.3);
        assert_eq!(passive_constraint(0.3, 0.0, Some(0.2), 0.01), 0.0);
        assert_eq!(passive_constraint(0.3, 0.005, Some(-0.2), 0.01), 0.3);
        // unknown hand torque in stick: no torque (eq. 1b with τ_h = 0)
        assert_eq!(passive_constraint(0.3, 0.0, None, 0.01), 0.0);
    }

    #[test]
    fn nan_releases() {
        assert_eq!(passive_constraint(Real::NAN, 1.0, None, 0.01), 0.0);
        assert_eq!(passive_constraint(0.3, Real::NAN, None, 0.01), 0.0);
        assert_eq!(available_sign(Real::NAN, Some(Real::NAN), 0.01), 0.0);
    }
}
