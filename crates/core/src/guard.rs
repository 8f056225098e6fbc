//! Passivity as a runtime guard.
//!
//! A brake can only dissipate: a correct controller never commands a slipping brake to
//! do positive work on the arm (`τ_i · q̇_i > 0`), and with indirect control the normal
//! energy E_n stays above its initial value minus the few ΔE_nd steps the controller
//! allows. [`PassivityGuard`] watches both on every tick's [`TickOutput`]:
//!
//! - **brake power**: `P_i = τ_i · q̇_i` (W) for every shaft that slips
//!   (`|q̇_i| > deadband`); a tick with `P_i > power_tolerance` is a *positive-work* tick;
//! - **normal energy**: a tick with `E_n < energy_n_floor` (J) breaks the energy bound.
//!
//! In [`GuardAction::Monitor`] the guard only counts and reports; in
//! [`GuardAction::Release`] a violation also replaces the tick's command by
//! [`BrakeCommand::RELEASE`] and latches (the guard stays tripped until [`PassivityGuard::reset`]).
//!
//! Panic contract: total; non-finite values count as violations.

use crate::controller::TickOutput;
use crate::device::BrakeCommand;
use crate::shape::Shape;
use crate::vector::Vector;
use crate::Real;
use glam::Vec2;

crate::name::named_enum! {
    /// What the guard does on a violation (`loop.passivity_guard`, with `"off"` for no
    /// guard).
    pub enum GuardAction ("passivity guard action") {
        /// Count and report only.
        Monitor = "monitor",
        /// Release the brakes and latch.
        Release = "release",
    }
}

/// Guard thresholds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuardConfig<J: Vector = Vec2> {
    /// Largest brake power tolerated on a slipping shaft, W (≥ 0).
    pub power_tolerance: Real,
    /// Lowest normal energy tolerated, J (≤ 0); `-inf` disables the energy bound.
    pub energy_n_floor: Real,
    /// Stick deadband per shaft, rad/s: power is only judged on slipping shafts.
    pub deadband: J,
    /// What to do on a violation.
    pub action: GuardAction,
}

impl<J: Vector> Default for GuardConfig<J> {
    fn default() -> Self {
        GuardConfig {
            power_tolerance: 1.0e-6,
            energy_n_floor: Real::NEG_INFINITY,
            deadband: J::splat(0.02),
            action: GuardAction::Monitor,
        }
    }
}

/// Why the guard fired.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Violation {
    /// Brake `brake` (0-based) would deliver `power` W to the arm.
    PositiveWork {
        /// Which brake.
        brake: u8,
        /// The power, W.
        power: Real,
    },
    /// The normal energy fell to `energy_n` J, below the floor.
    EnergyBound {
        /// E_n, J.
        energy_n: Real,
    },
}

/// Counts of what the guard saw.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GuardStats {
    /// Ticks checked.
    pub ticks: u64,
    /// Ticks on which some brake would have done positive work.
    pub positive_work_ticks: u64,
    /// Ticks on which E_n was below the floor.
    pub energy_bound_ticks: u64,
    /// The largest brake power seen on a slipping shaft, W.
    pub max_power: Real,
    /// The lowest E_n seen, J.
    pub min_energy_n: Real,
}

/// The passivity guard.
#[derive(Clone, Copy, Debug)]
pub struct PassivityGuard<J: Vector = Vec2> {
    cfg: GuardConfig<J>,
    stats: GuardStats,
    tripped: Option<Violation>,
}

impl<J: Vector> PassivityGuard<J> {
    /// A guard with the given thresholds.
    pub fn new(cfg: GuardConfig<J>) -> Self {
        PassivityGuard {
            cfg,
            stats: GuardStats {
                max_power: Real::NEG_INFINITY,
                min_energy_n: Real::INFINITY,
                ..GuardStats::default()
            },
            tripped: None,
        }
    }

    /// Check one tick's output against the measured shaft velocities `qdot` (rad/s). In
    /// `Release` mode a violation (now or latched earlier) replaces the command by the
    /// release command. Returns this tick's violation, if any.
    pub fn check<S: Shape<Joint = J>>(
        &mut self,
        out: &mut TickOutput<S>,
        qdot: J,
    ) -> Option<Violation> {
        self.stats.ticks = self.stats.ticks.saturating_add(1);
        let mut found = None;
        let tau = out.command.torque;
        for i in 0..J::DIM {
            let (t, w, db) = (tau.get(i), qdot.get(i), self.cfg.deadband.get(i));
            let slipping = !(libm::fabsf(w) <= db);
            if !out.command.enable || !slipping {
                continue;
            }
            let p = t * w;
            if p > self.stats.max_power || p.is_nan() {
                self.stats.max_power = p;
            }
            if !(p <= self.cfg.power_tolerance) && found.is_none() {
                found = Some(Violation::PositiveWork {
                    brake: u8::try_from(i).unwrap_or(u8::MAX),
                    power: p,
                });
            }
        }
        if found.is_some() {
            self.stats.positive_work_ticks = self.stats.positive_work_ticks.saturating_add(1);
        }
        let en = out.energy_n;
        if en < self.stats.min_energy_n || en.is_nan() {
            self.stats.min_energy_n = en;
        }
        if !(en >= self.cfg.energy_n_floor) {
            self.stats.energy_bound_ticks = self.stats.energy_bound_ticks.saturating_add(1);
            if found.is_none() {
                found = Some(Violation::EnergyBound { energy_n: en });
            }
        }
        if self.cfg.action == GuardAction::Release {
            if self.tripped.is_none() {
                self.tripped = found;
            }
            if self.tripped.is_some() {
                out.command = BrakeCommand::RELEASE;
                out.tau_cmd = J::ZERO;
            }
        }
        found
    }

    /// The first violation that tripped a `Release` guard, if it has tripped.
    pub fn tripped(&self) -> Option<Violation> {
        self.tripped
    }

    /// What the guard has seen.
    pub fn stats(&self) -> GuardStats {
        self.stats
    }

    /// Clear the latch and the counts.
    pub fn reset(&mut self) {
        *self = PassivityGuard::new(self.cfg);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn out(t: Vec2, en: Real) -> TickOutput {
        TickOutput {
            command: BrakeCommand::new(t),
            energy_n: en,
            ..TickOutput::default()
        }
    }

    #[test]
    fn flags_positive_work_and_latches_release() {
        let mut g = PassivityGuard::new(GuardConfig {
            action: GuardAction::Release,
            ..GuardConfig::default()
        });
        let mut ok = out(Vec2::new(-0.2, 0.1), 0.0);
        assert_eq!(g.check(&mut ok, Vec2::new(1.0, -1.0)), None);
        assert!(ok.command.enable);
        let mut bad = out(Vec2::new(0.2, 0.0), 0.0);
        assert!(matches!(
            g.check(&mut bad, Vec2::new(1.0, 0.0)),
            Some(Violation::PositiveWork { brake: 0, .. })
        ));
        assert!(bad.command.is_release());
        // latched
        let mut next = out(Vec2::new(-0.2, 0.0), 0.0);
        assert_eq!(g.check(&mut next, Vec2::new(1.0, 0.0)), None);
        assert!(next.command.is_release());
        assert_eq!(g.stats().positive_work_ticks, 1);
    }

    #[test]
    fn stuck_shafts_are_not_judged_and_energy_bound_fires() {
        let mut g = PassivityGuard::new(GuardConfig {
            energy_n_floor: -0.01,
            ..GuardConfig::default()
        });
        let mut o = out(Vec2::new(0.3, 0.0), -0.02);
        assert!(matches!(
            g.check(&mut o, Vec2::new(0.01, 0.0)),
            Some(Violation::EnergyBound { .. })
        ));
        assert!(o.command.enable, "monitor mode leaves the command");
    }
}
