//! Eq. 16, the paper's indirect force control: the gain α from the normal-energy change
//! that the last measured motion would cause.
//!
//! With `p = f_vec_n(k) v_n(k) T` (J), the normal energy the force about to be applied
//! would add if the handle kept the velocity measured over the last tick, the paper sets
//! `α(k) = ΔE_nd / p` when the handle is in contact and `p < ΔE_nd` (a pullback that would
//! lose more than the allowed `|ΔE_nd|`), else 1. It sees a pullback only once it has been
//! measured: on the first tick of a pullback `v_n(k)` still says "inward" and α = 1 — the
//! gap that [`super::bounded`] closes.
//!
//! Panic contract: total; the result is always in (0, 1].

use crate::Real;

/// Eq. 16: `α = ΔE_nd / p` if in contact and `p < ΔE_nd`, else 1, where `p = f_vec_n v_n T`
/// (J) and `ΔE_nd < 0` (J). The result is in (0, 1].
#[inline(always)]
pub fn indirect_alpha(in_contact: bool, p: Real, delta_e_nd: Real) -> Real {
    if in_contact && delta_e_nd < 0.0 && p < delta_e_nd {
        let a = delta_e_nd / p;
        if a > 0.0 && a <= 1.0 {
            a
        } else {
            1.0
        }
    } else {
        1.0
    }
}
