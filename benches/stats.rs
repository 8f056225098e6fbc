//! The real-time loop's timing histograms (`hapbrake_rt::Histogram`: 100 ns buckets to
//! 100 µs, 1 µs to 10 ms, preallocated) against HdrHistogram (the `hdrhistogram` crate,
//! 1 ns to 10 s, 3 significant digits, no auto-resize: it never allocates after
//! construction either). Issue 14: keep ours unless HdrHistogram measures better.
//!
//! - `histogram/record_1024/…`: 1024 wake-up latenesses of a loaded machine (mostly
//!   1–20 µs, a tail to 5 ms), what the loop records per second per phase;
//! - `histogram/quantiles/…`: p50, p99, p99.9 and the max after 60 000 values (one
//!   minute at 1 kHz), what the summary costs once per run.
//!
//! Each bench first checks that both report the same quantiles within our bucket width.
//!
//! Run: `cargo bench --bench stats`; `cargo test --benches` runs each once.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use hapbrake_rt::Histogram;

/// Latenesses, ns: a deterministic mix (xorshift) of 1–20 µs with a 1 % tail to 5 ms.
fn samples(n: usize) -> Vec<u64> {
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            if x.is_multiple_of(100) {
                50_000 + x % 4_950_000
            } else {
                1_000 + x % 19_000
            }
        })
        .collect()
}

fn hdr() -> hdrhistogram::Histogram<u64> {
    hdrhistogram::Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("valid bounds")
}

fn record(c: &mut Criterion) {
    let v = samples(1024);
    let mut g = c.benchmark_group("histogram/record_1024");
    let mut ours = Histogram::new();
    g.bench_function("hapbrake", |b| {
        b.iter(|| {
            for &ns in &v {
                ours.record(black_box(ns));
            }
        })
    });
    let mut h = hdr();
    g.bench_function("hdrhistogram", |b| {
        b.iter(|| {
            for &ns in &v {
                // in range by construction; an error would be counted, not allocated
                let _ = h.record(black_box(ns));
            }
        })
    });
    g.finish();
}

fn quantiles(c: &mut Criterion) {
    let v = samples(60_000);
    let mut ours = Histogram::new();
    let mut h = hdr();
    for &ns in &v {
        ours.record(ns);
        let _ = h.record(ns);
    }
    let qs = [0.5, 0.99, 0.999];
    for q in qs {
        let (a, b) = (ours.quantile(q), h.value_at_quantile(q));
        // ours: the upper edge of a 100 ns (below 100 µs) or 1 µs bucket; HdrHistogram:
        // within 0.1 %
        let tol = if a < 100_000 { 100 } else { 1_000 } + b / 1000;
        assert!(
            a.abs_diff(b) <= tol,
            "q {q}: ours {a} ns, hdrhistogram {b} ns"
        );
    }
    // ours keeps the exact maximum; HdrHistogram the top of its bucket (within 0.1 %)
    assert_eq!(ours.max(), *v.iter().max().unwrap_or(&0));
    assert!(h.max().abs_diff(ours.max()) <= ours.max() / 1000 + 1);
    let mut g = c.benchmark_group("histogram/quantiles");
    g.bench_function("hapbrake", |b| {
        b.iter(|| {
            let s: u64 = qs.iter().map(|&q| ours.quantile(black_box(q))).sum();
            black_box(s + ours.max())
        })
    });
    g.bench_function("hdrhistogram", |b| {
        b.iter(|| {
            let s: u64 = qs.iter().map(|&q| h.value_at_quantile(black_box(q))).sum();
            black_box(s + h.max())
        })
    });
    g.finish();
}

criterion_group!(benches, record, quantiles);
criterion_main!(benches);
