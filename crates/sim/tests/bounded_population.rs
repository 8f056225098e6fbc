//! The bounded controller in closed loop on random members of the population (devices,
//! hand models, walls, seeds, VE rates): its guarantee on every tick where its assumption
//! held, the passivity criterion on every tick and every run, and never positive
//! brake work.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::arithmetic_side_effects,
    clippy::panic,
    missing_docs
)]

use glam::DVec2;
use hapbrake_core::controller::Budget;
use hapbrake_core::ControllerKind;
use hapbrake_sim::population::{Member, Ranges};
use hapbrake_sim::scenario::Record;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// `E_n(k+1) ≥ E_n(k) − B(k)` (no tick loses more than its budget,
    /// `hapbrake_core::controller::budget`, replayed here from the recorded energies) on
    /// every tick whose measured normal displacement stayed inside the interval the
    /// controller assumed; `E_n(k) ≥ −k |ΔE_nd|` on every tick before the first violation
    /// of that assumption; `min E_n ≥ −|ΔE_nd| · ticks`, no positive brake work and no
    /// fault on every run.
    #[test]
    fn bounded_is_passive_on_random_members(
        index in 0u32..100_000,
        seed in any::<u64>(),
        rate in prop_oneof![Just(10.0f64), Just(20.0), Just(25.0), Just(50.0), Just(100.0)],
    ) {
        let m = Member::draw(index, seed, &Ranges::default());
        let s = m.scenario(ControllerKind::Bounded, rate, 3.0).unwrap();
        let de32 = s.controller.delta_e_nd;
        let de = f64::from(de32).abs();
        let mut budget = Budget::new(de32);
        let mut prev: Option<(Record, f64)> = None;
        let (mut checked, mut violated) = (0u32, 0u32);
        let (mut worst, mut worst_rate): (f64, f64) = (0.0, 0.0);
        let mut k = 0u32;
        let metrics = s.run_with(|r| {
            // the record's energy is the controller's f32 one: the replay is exact
            let b = f64::from(budget.update(r.energy_n));
            if let Some((p, pb)) = prev {
                let v = |x: f32, y: f32| DVec2::new(x.into(), y.into());
                let n = v(p.fve_x, p.fve_y).normalize_or_zero();
                let outward = -(v(r.x, r.y) - v(p.x, p.y)).dot(n);
                if n != DVec2::ZERO && outward > f64::from(p.max_outward_m) + 1.0e-7 {
                    violated += 1;
                } else {
                    checked += 1;
                    let (en0, en1) = (f64::from(p.energy_n), f64::from(r.energy_n));
                    // f32 energies: relative rounding of the running sum
                    let tol = 1.0e-5 * en0.abs().max(en1.abs()) + 1.0e-3 * de;
                    worst = worst.max(en0 - pb - tol - en1);
                }
            }
            if violated == 0 {
                let en = f64::from(r.energy_n);
                let tol = 1.0e-5 * en.abs() + 1.0e-3 * de;
                worst_rate = worst_rate.max(-de * f64::from(k) - tol - en);
            }
            k += 1;
            prev = Some((*r, b));
        }).unwrap();
        prop_assert!(worst <= 0.0, "member {index}/{seed} at {rate} Hz: a tick lost {worst} J more than its budget");
        prop_assert!(worst_rate <= 0.0, "member {index}/{seed} at {rate} Hz: E_n below −k|ΔE_nd| by {worst_rate} J");
        prop_assert!(metrics.min_energy_n >= -de * metrics.ticks as f64, "member {index}/{seed} at {rate} Hz: violated {violated} ticks: {metrics:?}");
        prop_assert_eq!(metrics.brake_positive_work_j, 0.0);
        prop_assert_eq!(metrics.faults, 0);
        prop_assert!(checked > 0);
    }
}
