//! The single-degree-of-freedom brake interface of Fig. 4 and its energy (Fig. 5).
//!
//! A virtual spring `k_s T z/(z−1)` (so `f_ve(k) = k_s x(k)` for a position `x(k) ≥ 0`
//! into the spring) is displayed through one brake. The hand imposes the velocity, as in
//! the paper's simulation. Two energies are kept:
//!
//! - the VE's: `E_ve(n) = Σ f_ve(k−1) v(k) T` — the sampled spring with its hold, which
//!   goes negative over a compress–restore cycle (it is active: the left Riemann sum of
//!   `k_s x dx` loses `k_s Σ Δx²`);
//! - the box area's (brake + controller): the brake is commanded `|f_vec(k−1)|` by the
//!   paper's rule (`f_vec = f_ve` during compression, `f_ve(k−1) v(k) ≥ 0`; zero during
//!   restoration) and, being a friction element, its force during the interval opposes
//!   the motion that actually happens: `E_box(n) = Σ |f_vec(k−1)| |v(k)| T ≥ 0`.
//!
//! The paper's own discrete formula `Σ f_vec(k−1) v(k) T` for the box can dip below zero
//! for one tick when the motion reverses within a hold interval (the brake cannot know
//! the reversal in advance); [`Sdof::energy_box_paper`] keeps it so that this is visible.
//! The property that holds for *every* velocity sequence is the physical one, `E_box ≥ 0`.
//!
//! Panic contract: total; non-finite velocities are treated as zero.

use crate::energy::CompensatedSum;
use crate::Real;

/// The SDOF brake interface of Fig. 4.
#[derive(Clone, Copy, Debug, Default)]
pub struct Sdof {
    /// Spring constant k_s, N/m.
    pub stiffness: Real,
    /// Sample period T, s.
    pub period_s: Real,
    x: Real,
    f_ve: Real,
    f_vec: Real,
    e_ve: CompensatedSum,
    e_box: CompensatedSum,
    e_box_paper: CompensatedSum,
}

/// One tick of the SDOF interface.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SdofTick {
    /// Spring deflection x(k), m.
    pub x: Real,
    /// f_ve(k), N.
    pub f_ve: Real,
    /// f_vec(k), N: what the brake is commanded to resist with.
    pub f_vec: Real,
    /// E_ve(k), J.
    pub energy_ve: Real,
    /// E_box(k), J (physical brake).
    pub energy_box: Real,
}

impl Sdof {
    /// A spring of `stiffness` (N/m) sampled every `period_s` (s).
    pub fn new(stiffness: Real, period_s: Real) -> Self {
        Sdof {
            stiffness,
            period_s,
            ..Default::default()
        }
    }

    /// Tick k with hand velocity `v` (m/s) over the last interval.
    pub fn step(&mut self, v: Real) -> SdofTick {
        let v = if v.is_finite() { v } else { 0.0 };
        let dx = v * self.period_s;
        // energies of the forces that acted during the interval just ended
        // (an overflowing increment is skipped rather than turning the sums into NaN)
        for (sum, inc) in [
            (&mut self.e_ve, self.f_ve * dx),
            (&mut self.e_box, libm::fabsf(self.f_vec) * libm::fabsf(dx)),
            (&mut self.e_box_paper, self.f_vec * dx),
        ] {
            if inc.is_finite() {
                sum.add(inc);
            }
        }
        let compression = self.f_ve * v >= 0.0;
        self.x = if (self.x + dx).is_finite() {
            self.x + dx
        } else {
            self.x
        };
        // the spring k_s T z/(z−1): f_ve(k) = f_ve(k−1) + k_s T v(k) = k_s x(k), only
        // while the handle is in the spring (x ≥ 0)
        self.f_ve = if self.x > 0.0 {
            self.stiffness * self.x
        } else {
            0.0
        };
        self.f_vec = if compression { self.f_ve } else { 0.0 };
        SdofTick {
            x: self.x,
            f_ve: self.f_ve,
            f_vec: self.f_vec,
            energy_ve: self.e_ve.value(),
            energy_box: self.e_box.value(),
        }
    }

    /// The box area's energy by the paper's formula `Σ f_vec(k−1) v(k) T`, J.
    pub fn energy_box_paper(&self) -> Real {
        self.e_box_paper.value()
    }
}
