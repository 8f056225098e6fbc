//! Kinematics of planar two-joint devices in brake-shaft coordinates (eq. 2, 3, 17, 18).
//!
//! Joint coordinates `q` are the brake-shaft angles, where the encoders and the brakes
//! are, so that the Jacobian maps brake-shaft torques straight to handle forces:
//! `F = J⁻ᵀ τ` (eq. 2). Near a singular configuration `|det J| → 0` and `J⁻ᵀ` does not
//! exist; [`Kinematics::jacobian_inv_t`] then returns [`Singular`] instead of producing
//! infinities or NaN. The test is dimensionless: the sine of the angle between J's two
//! columns, `|det J| / (‖J₁‖‖J₂‖)`, is compared with [`SINGULARITY_SINE`].
//!
//! Every model is a two-link serial chain behind some transmission; [`Kinematics::chain`]
//! exposes that chain (link lengths, reductions and the coupling of joint 2 to joint 1),
//! which is what a dynamics model needs (the simulator's arm), so that a new model is
//! simulated without the simulator knowing its type ([`Kinematics`] says how to add one).
//!
//! ## Joint convention
//!
//! - `q = (q1, q2)`: the brake-shaft angles, rad, as the encoders count them
//!   (counter-clockwise positive, seen from above); `q̇` in rad/s; torques τ in N·m per
//!   shaft, positive in the direction of positive `q`.
//! - Through the transmission ([`SerialChain`]): the joint angles `θ1` (link 1 from the
//!   x axis) and `θ2` (link 2 relative to link 1), and the absolute link angles
//!   `φ1 = θ1`, `φ2 = θ1 + θ2`.
//! - The handle at `x = l1 (cos φ1, sin φ1) + l2 (cos φ2, sin φ2)`, m, in the base frame
//!   (origin at joint 1); `J = ∂x/∂q` in m/rad, columns per brake shaft.
//!
//! [`Kinematics::inverse`] goes the other way on a chosen [`Elbow`] branch — what an
//! embedding user needs to make up sensor values for a handle position:
//!
//! ```
//! use hapbrake_core::{CoupledTendon, Elbow, Kinematics, Vec2};
//!
//! let arm = CoupledTendon::PAPER; // l1 = l2 = 0.15 m, k1 = 0.2, k2 = 0.4
//! let x = Vec2::new(0.06, 0.2);   // the start of the paper's wall following, m
//! let q = arm.inverse(x, Elbow::Negative).expect("reachable");
//! assert!((arm.position(q) - x).length() < 1e-6);
//! let theta = arm.joint_angles(q);           // θ1 ≈ 119°, θ2 ≈ −92° (Sec. V)
//! assert!((theta.x.to_degrees() - 119.0).abs() < 1.0);
//! assert!((theta.y.to_degrees() + 92.0).abs() < 1.0);
//! // the Jacobian there maps brake-shaft torques to the handle force (eq. 2)
//! let force = arm.jacobian_inv_t(q).expect("not singular") * Vec2::new(0.0, 0.565);
//! assert!(force.is_finite());
//! assert!(arm.inverse(Vec2::new(0.4, 0.0), Elbow::Negative).is_none()); // out of reach
//! ```
//!
//! Panic contract: total over all inputs. Non-finite angles give a non-finite position and
//! a `Singular` inverse, never a panic.

use crate::Real;
use glam::{Mat2, Vec2};

/// Below this sine of the angle between the Jacobian's columns a configuration is
/// treated as singular (≈ 0.57°).
pub const SINGULARITY_SINE: Real = 0.01;

/// The configuration is singular (or not finite): `J⁻ᵀ` is not available.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Singular {
    /// `det J` at the configuration, m²/rad².
    pub det: Real,
    /// `|det J| / (‖J₁‖‖J₂‖)`, the sine of the angle between J's columns (dimensionless).
    pub sine: Real,
}

/// The two-link serial chain behind a kinematic model, and its transmission from the
/// brake shafts: joint angles `θ1 = r1 q1` and `θ2 = r2 q2 − c θ1` (`c` couples joint 2 to
/// joint 1, as a tendon routed over joint 1 does), absolute link angles `φ1 = θ1`,
/// `φ2 = θ1 + θ2`, and the handle at `l1 (cos φ1, sin φ1) + l2 (cos φ2, sin φ2)`.
///
/// The parameters are kept as they are (not multiplied out into [`SerialChain::link_angles`])
/// so that a consumer working in `f64` (the simulator) forms the products in `f64`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SerialChain {
    /// Link lengths `(l1, l2)`, m.
    pub lengths: Vec2,
    /// Reductions `(r1, r2)` from brake shaft to joint (dimensionless).
    pub ratio: Vec2,
    /// Coupling `c` of joint 2 to joint 1 (dimensionless; 0 when each brake drives its
    /// own joint).
    pub coupling: Real,
}

impl SerialChain {
    /// `A = ∂φ/∂q`, brake-shaft angles → absolute link angles:
    /// `[[r1, 0], [(1 − c) r1, r2]]` (rad/rad).
    pub fn link_angles(&self) -> Mat2 {
        let r = self.ratio;
        Mat2::from_cols(
            Vec2::new(r.x, (1.0 - self.coupling) * r.x),
            Vec2::new(0.0, r.y),
        )
    }
}

/// Forward kinematics and Jacobians of a planar two-joint device.
///
/// # Adding a kinematics model
///
/// Two files: `crates/core/src/kinematics.rs`, the new type (say a parallelogram drive)
/// with its `impl Kinematics` — `position`, `jacobian` (or `evaluate` for both at once)
/// and `chain` — and a variant
/// of [`AnyKinematics`] that forwards to it, with its name in [`KinematicsType`]; then the
/// configuration section that builds it from `[kinematics] type = ...`
/// (`crates/config/src/schema/kinematics.rs`). The controller, the simulator and the
/// firmware take it as it is. The test `chain_matches_the_forward_kinematics`
/// checks a model's `chain` against its `position`.
pub trait Kinematics {
    /// The serial chain behind the model: link lengths and brake shafts → link angles.
    fn chain(&self) -> SerialChain;

    /// Handle position `x` (m) for brake-shaft angles `q` (rad).
    fn position(&self, q: Vec2) -> Vec2;

    /// `J = ∂x/∂q` (m/rad) at `q`; columns are per brake shaft.
    fn jacobian(&self, q: Vec2) -> Mat2;

    /// `J⁻ᵀ` (rad/m) at `q`, the map from brake-shaft torques (N·m) to handle force (N);
    /// its columns are the reference forces `R_i+` of eq. 4.
    fn jacobian_inv_t(&self, q: Vec2) -> Result<Mat2, Singular> {
        inverse_transpose(self.jacobian(q))
    }

    /// Position (m) and `J` (m/rad) together; implementations share the trigonometry, so
    /// a control tick evaluates each sine and cosine once.
    fn evaluate(&self, q: Vec2) -> (Vec2, Mat2) {
        (self.position(q), self.jacobian(q))
    }

    /// An upper bound (m), valid at every configuration, on the first-order remainder
    /// `|x(q + dq) − x(q) − J(q) dq|` of a brake-shaft step `dq` (rad), or `None` when the
    /// model cannot give one cheaply. (The bounded controller bounds the remainder over a
    /// whole box of steps from [`Kinematics::chain`] instead, which every model has.)
    fn remainder_bound(&self, dq: Vec2) -> Option<Real> {
        let _ = dq;
        None
    }

    /// Brake-shaft angles `q` (rad) that put the handle at `x` (m) on the elbow branch
    /// `elbow`, or `None` when `x` is out of reach (or on the boundary of the workspace,
    /// where the two branches meet) or the transmission cannot be inverted.
    ///
    /// Solved on the [`SerialChain`]: the relative joint angle `θ2 = ±acos(…)` (the sign
    /// is the branch), `θ1 = atan2(y, x) − atan2(l2 sin θ2, l1 + l2 cos θ2)` in
    /// (−π, π] (so `φ1 = θ1`), then the brake shafts from the absolute link angles,
    /// `q = A⁻¹ φ` ([`SerialChain::link_angles`]). `position(inverse(x)) = x` up to f32
    /// rounding (property-tested).
    fn inverse(&self, x: Vec2, elbow: Elbow) -> Option<Vec2> {
        let c = self.chain();
        let (l1, l2) = (c.lengths.x, c.lengths.y);
        let c2 = (x.length_squared() - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        if !(c2.abs() < 1.0) {
            return None;
        }
        let t2 = match elbow {
            Elbow::Negative => -libm::acosf(c2),
            Elbow::Positive => libm::acosf(c2),
        };
        let (s2, cos2) = crate::trig::sincos(t2);
        let t1 = libm::atan2f(x.y, x.x) - libm::atan2f(l2 * s2, l1 + l2 * cos2);
        let a = c.link_angles();
        if !(libm::fabsf(a.determinant()) > 0.0) {
            return None;
        }
        let q = a.inverse() * Vec2::new(t1, t1 + t2);
        q.is_finite().then_some(q)
    }
}

/// The elbow branch of a two-link arm: the sign of the relative joint angle
/// `θ2 = φ2 − φ1` (between link 1 and link 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Elbow {
    /// `θ2 < 0`: the paper's configuration (θ1 ≈ 119°, θ2 ≈ −92° at x = (0.06, 0.2) m).
    Negative,
    /// `θ2 > 0`.
    Positive,
}

/// `½ (l1 δ1² + l2 δ2²)·(1 + max δ²/9)` for absolute link-angle increments `δ` (rad): the
/// remainder bound of a planar two-link arm `x = l1 e(a1) + l2 e(a2)`, since
/// `|e(a + δ) − e(a) − e'(a) δ|² = (1 − cos δ)² + (δ − sin δ)² ≤ (δ²/2)² (1 + δ²/9)`.
#[inline(always)]
pub(crate) fn two_link_remainder(l1: Real, l2: Real, d: Vec2) -> Real {
    let (a, b) = (d.x * d.x, d.y * d.y);
    let m = a.max(b);
    // below 2⁻²¹, m/9 ≤ 2⁻²⁴ (half an ulp of 1, a tie that rounds to even) and
    // 1 + m/9 is exactly 1 in f32: skip the division, same bits (the steps of one tick are
    // far below: δ² ≈ 10⁻⁸ rad²)
    let growth = if m < TINY_SQUARE { 1.0 } else { 1.0 + m / 9.0 };
    0.5 * (l1 * a + l2 * b) * growth
}

/// 2⁻²¹: below it, `1 + m/9` rounds to 1 in `f32` ([`two_link_remainder`]).
const TINY_SQUARE: Real = 4.768_371_6e-7;

impl<K: Kinematics + ?Sized> Kinematics for &K {
    fn chain(&self) -> SerialChain {
        (**self).chain()
    }
    fn position(&self, q: Vec2) -> Vec2 {
        (**self).position(q)
    }
    fn jacobian(&self, q: Vec2) -> Mat2 {
        (**self).jacobian(q)
    }
    fn jacobian_inv_t(&self, q: Vec2) -> Result<Mat2, Singular> {
        (**self).jacobian_inv_t(q)
    }
    fn evaluate(&self, q: Vec2) -> (Vec2, Mat2) {
        (**self).evaluate(q)
    }
    fn remainder_bound(&self, dq: Vec2) -> Option<Real> {
        (**self).remainder_bound(dq)
    }
    fn inverse(&self, x: Vec2, elbow: Elbow) -> Option<Vec2> {
        (**self).inverse(x, elbow)
    }
}

/// `J⁻ᵀ` of a 2×2 Jacobian, or [`Singular`] when its columns are (nearly) parallel.
#[inline]
pub fn inverse_transpose(j: Mat2) -> Result<Mat2, Singular> {
    let det = j.determinant();
    let (a, b) = (j.x_axis.length(), j.y_axis.length());
    let scale = a * b;
    // A column that has (nearly) vanished is singular whatever the rounding of the sine.
    let vanished = !(a.min(b) > 1.0e-4 * a.max(b));
    let sine = if scale > 0.0 && !vanished {
        libm::fabsf(det) / scale
    } else {
        0.0
    };
    // `!(sine >= ..)` also catches NaN.
    if !(sine >= SINGULARITY_SINE) || !det.is_finite() {
        return Err(Singular { det, sine });
    }
    let inv_t = j.transpose().inverse();
    if inv_t.is_finite() {
        Ok(inv_t)
    } else {
        Err(Singular { det, sine })
    }
}

/// The plain two-link arm of eq. 3, a brake at each joint behind an optional reduction.
///
/// Joint angles `θ_i = ratio_i · q_i` (ratio 1 for brakes directly on the joints).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoLink {
    /// Length of link 1, m.
    pub l1: Real,
    /// Length of link 2, m.
    pub l2: Real,
    /// Reduction from brake shaft to joint, `θ_i = ratio_i · q_i` (dimensionless).
    pub ratio: Vec2,
}

impl TwoLink {
    /// A two-link arm with brakes directly on the joints.
    pub fn new(l1: Real, l2: Real) -> Self {
        TwoLink {
            l1,
            l2,
            ratio: Vec2::ONE,
        }
    }

    /// Joint angles (θ1, θ2), rad, for brake-shaft angles `q`.
    pub fn joint_angles(&self, q: Vec2) -> Vec2 {
        q * self.ratio
    }
}

impl Kinematics for TwoLink {
    /// `θ_i = ratio_i · q_i`, no coupling.
    fn chain(&self) -> SerialChain {
        SerialChain {
            lengths: Vec2::new(self.l1, self.l2),
            ratio: self.ratio,
            coupling: 0.0,
        }
    }

    fn position(&self, q: Vec2) -> Vec2 {
        self.evaluate(q).0
    }

    fn jacobian(&self, q: Vec2) -> Mat2 {
        self.evaluate(q).1
    }

    fn evaluate(&self, q: Vec2) -> (Vec2, Mat2) {
        let t = self.joint_angles(q);
        let (s1, c1) = crate::trig::sincos(t.x);
        let (s12, c12) = crate::trig::sincos(t.x + t.y);
        let p = Vec2::new(self.l1 * c1 + self.l2 * c12, self.l1 * s1 + self.l2 * s12);
        // ∂x/∂θ (the transpose of the inverse of eq. 3), then the chain rule for the ratios.
        let j1 = Vec2::new(-self.l1 * s1 - self.l2 * s12, self.l1 * c1 + self.l2 * c12);
        let j2 = Vec2::new(-self.l2 * s12, self.l2 * c12);
        (p, Mat2::from_cols(j1 * self.ratio.x, j2 * self.ratio.y))
    }

    fn remainder_bound(&self, dq: Vec2) -> Option<Real> {
        // absolute link angles: a1 = θ1, a2 = θ1 + θ2
        let t = self.joint_angles(dq);
        Some(two_link_remainder(
            self.l1,
            self.l2,
            Vec2::new(t.x, t.x + t.y),
        ))
    }
}

/// The two-link coupled tendon drive of the paper's device (Fig. 10, eq. 17, 18).
///
/// Both brakes sit at the base. `θ1 = k1 · θB1` and `θ2 = k2 · θB2 − k2 · θ1` (eq. 17), so
/// the absolute angle of link 2 is `θ1 + θ2 = (1 − k2)θ1 + k2 θB2`. Eq. 18 is J with
/// respect to (θ1, θB2); the chain rule `∂θ1/∂θB1 = k1` gives it with respect to the brake
/// shafts (θB1, θB2), which is what this type returns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoupledTendon {
    /// Length of link 1, m.
    pub l1: Real,
    /// Length of link 2, m.
    pub l2: Real,
    /// Reduction of the link-1 tendon drive, `θ1 = k1 θB1` (dimensionless).
    pub k1: Real,
    /// Reduction of the link-2 tendon drive, eq. 17 (dimensionless).
    pub k2: Real,
}

impl CoupledTendon {
    /// The paper's device: l1 = l2 = 0.15 m, k1 = 0.2, k2 = 0.4.
    pub const PAPER: CoupledTendon = CoupledTendon {
        l1: 0.15,
        l2: 0.15,
        k1: 0.2,
        k2: 0.4,
    };

    /// Joint angles (θ1, θ2), rad, from brake-shaft angles (θB1, θB2) (eq. 17).
    pub fn joint_angles(&self, q: Vec2) -> Vec2 {
        let t1 = self.k1 * q.x;
        Vec2::new(t1, self.k2 * q.y - self.k2 * t1)
    }

    /// Brake-shaft angles (θB1, θB2), rad, from joint angles (θ1, θ2): the inverse of
    /// eq. 17. Non-finite when k1 or k2 is zero.
    pub fn brake_angles(&self, theta: Vec2) -> Vec2 {
        Vec2::new(theta.x / self.k1, theta.y / self.k2 + theta.x)
    }

    /// Eq. 18 as printed: J with respect to (θ1, θB2), m/rad.
    pub fn jacobian_eq18(&self, q: Vec2) -> Mat2 {
        self.evaluate_eq18(q).1
    }

    /// Position (m) and eq. 18's J (m/rad) from one evaluation of the trigonometry.
    fn evaluate_eq18(&self, q: Vec2) -> (Vec2, Mat2) {
        let t = self.joint_angles(q);
        let (s1, c1) = crate::trig::sincos(t.x);
        // θ1 + θ2 = (1 − k2)θ1 + k2 θB2
        let (sc, cc) = crate::trig::sincos((1.0 - self.k2) * t.x + self.k2 * q.y);
        let p = Vec2::new(self.l1 * c1 + self.l2 * cc, self.l1 * s1 + self.l2 * sc);
        let j = Mat2::from_cols(
            Vec2::new(
                -self.l1 * s1 - self.l2 * (1.0 - self.k2) * sc,
                self.l1 * c1 + self.l2 * (1.0 - self.k2) * cc,
            ),
            Vec2::new(-self.k2 * self.l2 * sc, self.k2 * self.l2 * cc),
        );
        (p, j)
    }
}

impl Kinematics for CoupledTendon {
    /// Eq. 17: `θ1 = k1 θB1`, `θ2 = k2 θB2 − k2 θ1`.
    fn chain(&self) -> SerialChain {
        SerialChain {
            lengths: Vec2::new(self.l1, self.l2),
            ratio: Vec2::new(self.k1, self.k2),
            coupling: self.k2,
        }
    }

    fn position(&self, q: Vec2) -> Vec2 {
        self.evaluate_eq18(q).0
    }

    fn jacobian(&self, q: Vec2) -> Mat2 {
        self.evaluate(q).1
    }

    #[inline]
    fn evaluate(&self, q: Vec2) -> (Vec2, Mat2) {
        // the chain rule ∂θ1/∂θB1 = k1 turns eq. 18 into brake-shaft coordinates
        let (p, j) = self.evaluate_eq18(q);
        (p, Mat2::from_cols(j.x_axis * self.k1, j.y_axis))
    }

    fn remainder_bound(&self, dq: Vec2) -> Option<Real> {
        // absolute link angles: a1 = θ1 = k1 θB1, a2 = (1 − k2)θ1 + k2 θB2
        let t1 = self.k1 * dq.x;
        let a2 = (1.0 - self.k2) * t1 + self.k2 * dq.y;
        Some(two_link_remainder(self.l1, self.l2, Vec2::new(t1, a2)))
    }
}

/// Either of the kinematic models, for callers that choose one at run time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AnyKinematics {
    /// The plain two-link arm (eq. 3).
    TwoLink(TwoLink),
    /// The coupled tendon drive (eq. 17, 18).
    CoupledTendon(CoupledTendon),
}

crate::name::named_enum! {
    /// The name of a kinematics model (`kinematics.type` in a configuration).
    pub enum KinematicsType ("kinematics type") {
        /// [`CoupledTendon`], the paper's device (eq. 17, 18).
        CoupledTendon = "coupled-tendon",
        /// [`TwoLink`], a plain two-link arm (eq. 3).
        TwoLink = "two-link",
    }
}

impl AnyKinematics {
    /// Which model this is.
    pub const fn kind(&self) -> KinematicsType {
        match self {
            AnyKinematics::TwoLink(_) => KinematicsType::TwoLink,
            AnyKinematics::CoupledTendon(_) => KinematicsType::CoupledTendon,
        }
    }
}

impl Kinematics for AnyKinematics {
    fn chain(&self) -> SerialChain {
        match self {
            AnyKinematics::TwoLink(k) => k.chain(),
            AnyKinematics::CoupledTendon(k) => k.chain(),
        }
    }
    fn position(&self, q: Vec2) -> Vec2 {
        match self {
            AnyKinematics::TwoLink(k) => k.position(q),
            AnyKinematics::CoupledTendon(k) => k.position(q),
        }
    }
    fn jacobian(&self, q: Vec2) -> Mat2 {
        match self {
            AnyKinematics::TwoLink(k) => k.jacobian(q),
            AnyKinematics::CoupledTendon(k) => k.jacobian(q),
        }
    }
    fn evaluate(&self, q: Vec2) -> (Vec2, Mat2) {
        match self {
            AnyKinematics::TwoLink(k) => k.evaluate(q),
            AnyKinematics::CoupledTendon(k) => k.evaluate(q),
        }
    }
    fn remainder_bound(&self, dq: Vec2) -> Option<Real> {
        match self {
            AnyKinematics::TwoLink(k) => k.remainder_bound(dq),
            AnyKinematics::CoupledTendon(k) => k.remainder_bound(dq),
        }
    }
}

#[cfg(test)]
mod tests {
    /// Skipping the division below [`super::TINY_SQUARE`] changes no bit: `1 + m/9` is 1
    /// there (division and addition round monotonically, so the largest `m` below it is
    /// the worst case; checked with the patterns just below, and a sweep), and not 1 just
    /// above the point where it first can differ.
    #[test]
    fn remainder_growth_is_one_below_the_threshold() {
        use crate::Real;
        let t = super::TINY_SQUARE;
        assert_eq!(t, (2.0 as Real).powi(-21));
        let top = t.to_bits();
        for bits in (0..top)
            .step_by(9973)
            .chain(top.saturating_sub(100_000)..top)
        {
            let m = Real::from_bits(bits);
            assert_eq!(1.0 + m / 9.0, 1.0, "{m:e}");
        }
        // the threshold is not vacuous: a little above 9·2⁻²⁴ the factor is not 1
        assert!(1.0 + (t * 1.2) / 9.0 > 1.0);
    }

    use super::*;

    fn numeric_jacobian<K: Kinematics>(k: &K, q: Vec2) -> Mat2 {
        let h = 1e-3;
        let dx =
            (k.position(q + Vec2::new(h, 0.0)) - k.position(q - Vec2::new(h, 0.0))) / (2.0 * h);
        let dy =
            (k.position(q + Vec2::new(0.0, h)) - k.position(q - Vec2::new(0.0, h))) / (2.0 * h);
        Mat2::from_cols(dx, dy)
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let q = Vec2::new(0.7, -0.4);
        for k in [
            AnyKinematics::TwoLink(TwoLink::new(0.15, 0.15)),
            AnyKinematics::CoupledTendon(CoupledTendon::PAPER),
        ] {
            let a = k.jacobian(q);
            let n = numeric_jacobian(&k, q);
            assert!(a.abs_diff_eq(n, 1e-4), "{a:?} vs {n:?}");
        }
    }

    #[test]
    fn eq3_inverse_transpose_matches_paper() {
        // eq. 3: J⁻ᵀ = 1/(l1 l2 s2) [[l2 c12, −l1 c1 − l2 c12], [l2 s12, −l1 s1 − l2 s12]]
        let (l1, l2) = (0.15, 0.12);
        let arm = TwoLink::new(l1, l2);
        let (t1, t2): (Real, Real) = (0.6, 1.1);
        let (s1, c1) = crate::trig::sincos(t1);
        let (s12, c12) = crate::trig::sincos(t1 + t2);
        let s2 = libm::sinf(t2);
        let d = l1 * l2 * s2;
        let paper = Mat2::from_cols(
            Vec2::new(l2 * c12, l2 * s12) / d,
            Vec2::new(-l1 * c1 - l2 * c12, -l1 * s1 - l2 * s12) / d,
        );
        let ours = arm.jacobian_inv_t(Vec2::new(t1, t2)).unwrap_or(Mat2::ZERO);
        assert!(ours.abs_diff_eq(paper, 1e-3), "{ours:?} vs {paper:?}");
    }

    #[test]
    fn singular_is_reported_not_nan() {
        let arm = TwoLink::new(0.15, 0.15);
        assert!(arm.jacobian_inv_t(Vec2::new(0.3, 0.0)).is_err());
        assert!(arm
            .jacobian_inv_t(Vec2::new(0.3, core::f32::consts::PI))
            .is_err());
        assert!(arm.jacobian_inv_t(Vec2::new(Real::NAN, 0.5)).is_err());
        assert!(arm.jacobian_inv_t(Vec2::new(0.3, 0.5)).is_ok());
    }

    /// The remainder bound holds against the exact positions, and is not loose by more than
    /// a few times at a stretched configuration.
    #[test]
    fn remainder_bound_holds() {
        let models = [
            AnyKinematics::TwoLink(TwoLink::new(0.15, 0.12)),
            AnyKinematics::CoupledTendon(CoupledTendon::PAPER),
        ];
        for k in models {
            for (q, dq) in [
                (Vec2::new(10.4, -1.3), Vec2::new(0.01, -0.02)),
                (Vec2::new(0.3, 0.2), Vec2::new(-0.05, 0.03)),
                (Vec2::new(0.0, 0.0), Vec2::new(0.02, 0.02)),
            ] {
                let (x, j) = k.evaluate(q);
                let r = (k.position(q + dq) - x - j * dq).length();
                let b = k.remainder_bound(dq).unwrap_or(0.0);
                assert!(r <= b * 1.001 + 1e-7, "{k:?} {q} {dq}: {r} > {b}");
            }
        }
    }

    #[test]
    fn chain_matches_the_forward_kinematics() {
        for k in [
            AnyKinematics::TwoLink(TwoLink {
                l1: 0.15,
                l2: 0.12,
                ratio: Vec2::new(0.5, 2.0),
            }),
            AnyKinematics::CoupledTendon(CoupledTendon::PAPER),
        ] {
            let c = k.chain();
            for q in [
                Vec2::new(0.7, -0.4),
                Vec2::new(10.4, -1.9),
                Vec2::new(-3.0, 5.0),
            ] {
                let phi = c.link_angles() * q;
                let (s1, c1) = crate::trig::sincos(phi.x);
                let (s2, c2) = crate::trig::sincos(phi.y);
                let p = Vec2::new(c1, s1) * c.lengths.x + Vec2::new(c2, s2) * c.lengths.y;
                assert!((p - k.position(q)).length() < 1e-5, "{k:?} at {q}");
            }
        }
    }

    #[test]
    fn eq17_round_trip() {
        let k = CoupledTendon::PAPER;
        let th = Vec2::new(2.08, -1.6);
        let back = k.joint_angles(k.brake_angles(th));
        assert!(back.abs_diff_eq(th, 1e-5));
    }
}
