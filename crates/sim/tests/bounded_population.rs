//! The bounded controller in closed loop on random members of the population (devices,
//! hand models, walls, seeds, VE rates): its guarantee on every tick where its assumption
//! held, the passivity criterion on every run, and never positive brake work.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::arithmetic_side_effects,
    clippy::panic,
    missing_docs
)]

use glam::DVec2;
use hapbrake_core::ControllerKind;
use hapbrake_sim::population::{Member, Ranges};
use hapbrake_sim::scenario::Record;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// `E_n(k+1) ≥ min(E_n(k), 0) − |ΔE_nd|` on every tick whose measured normal
    /// displacement stayed inside the interval the controller assumed, and
    /// `min E_n ≥ −|ΔE_nd| · ticks` and no positive brake work on every run.
    #[test]
    fn bounded_is_passive_on_random_members(
        index in 0u32..100_000,
        seed in any::<u64>(),
        rate in prop_oneof![Just(10.0f64), Just(20.0), Just(25.0), Just(50.0), Just(100.0)],
    ) {
        let m = Member::draw(index, seed, &Ranges::default());
        let s = m.scenario(ControllerKind::Bounded, rate, 3.0).unwrap();
        let de = f64::from(s.controller.delta_e_nd).abs();
        let mut prev: Option<Record> = None;
        let (mut checked, mut violated) = (0u32, 0u32);
        let mut worst: f64 = 0.0;
        let metrics = s.run_with(|r| {
            if let Some(p) = prev {
                let v = |x: f32, y: f32| DVec2::new(x.into(), y.into());
                let n = v(p.fve_x, p.fve_y).normalize_or_zero();
                let outward = -(v(r.x, r.y) - v(p.x, p.y)).dot(n);
                if n != DVec2::ZERO && outward > f64::from(p.max_outward_m) + 1.0e-7 {
                    violated += 1;
                } else {
                    checked += 1;
                    let (en0, en1) = (f64::from(p.energy_n), f64::from(r.energy_n));
                    let floor = en0.min(0.0) - de;
                    // f32 energies: relative rounding of the running sum
                    let tol = 1.0e-5 * en0.abs().max(en1.abs()) + 1.0e-3 * de;
                    worst = worst.max(floor - tol - en1);
                }
            }
            prev = Some(*r);
        }).unwrap();
        prop_assert!(worst <= 0.0, "member {index}/{seed} at {rate} Hz: E_n below the floor by {worst} J");
        prop_assert!(metrics.min_energy_n >= -de * metrics.ticks as f64, "member {index}/{seed} at {rate} Hz: violated {violated} ticks: {metrics:?}");
        prop_assert_eq!(metrics.brake_positive_work_j, 0.0);
        prop_assert_eq!(metrics.faults, 0);
        prop_assert!(checked > 0);
        let _ = violated;
    }
}
