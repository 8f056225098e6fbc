//! `hapbrake analyze` input: arbitrary UTF-8 as one JSON line must never panic; the
//! result is an analysis object or an error message naming what is wrong.
#![no_main]

use hapbrake_cli::analyze::Analyzer;
use hapbrake_core::{AnyKinematics, CoupledTendon, TwoLink, Vec2};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for kin in [
        AnyKinematics::CoupledTendon(CoupledTendon::PAPER),
        AnyKinematics::TwoLink(TwoLink {
            l1: 0.15,
            l2: 0.15,
            ratio: Vec2::ONE,
        }),
    ] {
        let an = Analyzer {
            kin,
            torque_limit: Vec2::splat(0.565),
            deadband: Vec2::splat(0.02),
        };
        match an.line(text) {
            Ok(v) => assert!(v.get("region").is_some()),
            Err(e) => assert!(!e.is_empty()),
        }
    }
});
