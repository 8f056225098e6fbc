//! Benchmarks of hapbrake-sim: the 10 s wall-following scenario of Fig. 12 (10 kHz physics
//! under the 1 kHz controller, 100 000 physics steps, 10 000 control ticks) on one core —
//! the target is ≤ 10 ms, i.e. ≥ 1000× real time — and a 64-point sweep on all cores
//! (the `hapbrake sweep` path: rayon over `Scenario::run_metrics`).
//!
//! Run: `cargo bench --bench sim`; `cargo test --benches` runs each once as a smoke test.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use hapbrake_core::ControllerKind;
use hapbrake_sim::scenario::{Scenario, ScenarioName};

fn wall(kind: ControllerKind) -> Scenario {
    Scenario::preset(ScenarioName::WallFollowing, kind, 100.0).expect("preset")
}

fn bench_scenario(c: &mut Criterion) {
    let mut g = c.benchmark_group("wall_following_10s");
    g.sample_size(30).measurement_time(Duration::from_secs(5));
    for kind in [ControllerKind::Basic, ControllerKind::Indirect] {
        let s = wall(kind);
        g.bench_function(format!("{}_metrics", kind.as_str()), |b| {
            b.iter(|| black_box(s.run_metrics().expect("run")))
        });
        g.bench_function(format!("{}_records", kind.as_str()), |b| {
            b.iter(|| black_box(s.run().expect("run").records.len()))
        });
    }
    g.finish();
}

fn bench_sweep(c: &mut Criterion) {
    // 64 points: ΔE_nd over 32 decades-spaced values × basic/indirect
    let mut points = Vec::new();
    for i in 0..32 {
        for kind in [ControllerKind::Basic, ControllerKind::Indirect] {
            let mut s = wall(kind);
            s.controller.delta_e_nd = -(10f32.powf(-2.0 - 6.0 * i as f32 / 31.0));
            points.push(s);
        }
    }
    let mut g = c.benchmark_group("sweep");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    g.bench_function("64_points_all_cores", |b| {
        b.iter(|| {
            let r = hapbrake_cli::sweep::run_all(&points, || {});
            black_box(r.len())
        })
    });
    g.finish();
}

criterion_group!(benches, bench_scenario, bench_sweep);
criterion_main!(benches);
