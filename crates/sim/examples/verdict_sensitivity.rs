//! How much the population verdicts of docs/robustness.md move when nothing that matters
//! changes, and what the brakes' lag does to them.
//!
//! ```text
//! cargo run --release -p hapbrake-sim --example verdict_sensitivity -- noise [SEED] [MEMBERS]
//! cargo run --release -p hapbrake-sim --example verdict_sensitivity -- lag SECONDS [SEED] [MEMBERS]
//! ```
//!
//! - `noise`: every member with the paper's indirect controller twice, once with ΔE_nd
//!   scaled by `1 + ε` (ε = 10⁻⁶, 10⁻⁴): the share of members whose perturbed mean
//!   penetration is within twice the unperturbed one — the paired penetration criterion of
//!   issue 10 applied to a controller and itself — and how often the smooth and passive
//!   verdicts agree. The closed loop is chaotic (stick–slip), so this is the floor under
//!   any paired criterion.
//! - `lag`: every member's brake time constant set to SECONDS, every controller at 100
//!   and 20 Hz: smooth and passive shares (the population's own lags are 1–10 ms).
//!
//! Runs on all cores with scoped threads; prints a table.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::arithmetic_side_effects,
    clippy::panic,
    missing_docs
)]

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use hapbrake_core::ControllerKind;
use hapbrake_sim::population::{sample, Member, Ranges};
use hapbrake_sim::scenario::Metrics;

const DURATION_S: f64 = 10.0;

/// `f` on every item, on all cores, in order.
fn par_map<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::new());
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(i) else { break };
                let r = f(item);
                out.lock().unwrap().push((i, r));
            });
        }
    });
    let mut v = out.into_inner().unwrap();
    v.sort_by_key(|(i, _)| *i);
    v.into_iter().map(|(_, r)| r).collect()
}

fn run(m: &Member, kind: ControllerKind, rate: f64, scale: f32) -> Metrics {
    let mut s = m.scenario(kind, rate, DURATION_S).unwrap();
    s.controller.delta_e_nd *= scale;
    s.run_with(|_| {}).unwrap()
}

fn passive(m: &Metrics) -> bool {
    m.min_energy_n >= -m.delta_e_nd.abs() * m.ticks as f64
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mode = args.first().map_or("noise", String::as_str);
    let rest = if mode == "lag" {
        &args[2.min(args.len())..]
    } else {
        &args[1.min(args.len())..]
    };
    let seed: u64 = rest.first().map_or(1, |s| s.parse().unwrap());
    let n: u32 = rest.get(1).map_or(200, |s| s.parse().unwrap());
    let mut members = sample(n, seed, &Ranges::default());
    match mode {
        "noise" => {
            println!("seed {seed}, {n} members, indirect against itself with ΔE_nd × (1 + ε)");
            for rate in [100.0, 20.0] {
                let base = par_map(&members, |m| run(m, ControllerKind::Indirect, rate, 1.0));
                for eps in [1.0e-6f32, 1.0e-4] {
                    let pert = par_map(&members, |m| {
                        run(m, ControllerKind::Indirect, rate, 1.0 + eps)
                    });
                    let (mut pen, mut smooth, mut pass, mut both) = (0, 0, 0, 0);
                    for (a, b) in base.iter().zip(&pert) {
                        let (pa, pb) = (
                            a.mean_penetration_m.unwrap_or(0.0),
                            b.mean_penetration_m.unwrap_or(0.0),
                        );
                        pen += usize::from(pb <= 2.0 * pa);
                        both += usize::from(pb <= 2.0 * pa && pa <= 2.0 * pb);
                        smooth += usize::from(
                            (a.separations_over_0_1mm <= 1) == (b.separations_over_0_1mm <= 1),
                        );
                        pass += usize::from(passive(a) == passive(b));
                    }
                    println!(
                        "  {rate:5.0} Hz  ε = {eps:.0e}: perturbed pen ≤ 2 × base {pen}/{n}, \
                         within 2× both ways {both}/{n}; smooth verdict agrees {smooth}/{n}, \
                         passive verdict agrees {pass}/{n}"
                    );
                }
            }
        }
        "lag" => {
            let tc: f64 = args
                .get(1)
                .map(|s| s.parse().unwrap())
                .expect("lag SECONDS");
            for m in &mut members {
                m.model.time_constant_s = tc;
                m.time_constant_s = tc;
            }
            println!("seed {seed}, {n} members, every brake time constant {tc} s");
            for rate in [100.0, 20.0] {
                for kind in ControllerKind::ALL {
                    let r = par_map(&members, |m| run(m, kind, rate, 1.0));
                    let smooth = r.iter().filter(|m| m.separations_over_0_1mm <= 1).count();
                    let pass = r.iter().filter(|m| passive(m)).count();
                    println!(
                        "  {rate:5.0} Hz  {:9} smooth {smooth}/{n}  passive {pass}/{n}",
                        kind.as_str()
                    );
                }
            }
        }
        other => panic!("unknown mode {other}: noise or lag"),
    }
}
