//! Dense signals reduced to what a figure can show: per bucket of x (one bucket per pixel
//! column or so), the min, the max and the mean of the samples in it.
//!
//! α and τ′ switch between their extremes from one 1 ms tick to the next; drawn as a line
//! through 10 000 samples they are a solid block. The envelope keeps what can be read:
//! the range the signal covers (a band from min to max) and where it sits on average
//! (a line through the means). A spike survives as the band's max; a gap (NaN, an
//! unknown value) breaks both.

/// One bucket of a series: its x (the bucket's centre) and the min, mean and max of the
/// finite samples in it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bucket {
    /// Centre of the bucket, in x units.
    pub x: f64,
    /// Smallest sample.
    pub min: f64,
    /// Mean of the samples.
    pub mean: f64,
    /// Largest sample.
    pub max: f64,
}

/// Runs of consecutive non-empty buckets (a bucket with no finite sample ends a run).
pub type Runs = Vec<Vec<Bucket>>;

/// The envelope of `points` (x ascending) over `[x0, x1]` in `n` buckets (`n` ≥ 1).
/// Points outside the range or with a non-finite coordinate are left out; a bucket
/// without a finite sample separates two runs.
pub fn envelope(points: &[(f64, f64)], x0: f64, x1: f64, n: usize) -> Runs {
    let n = n.max(1);
    let width = (x1 - x0) / n as f64;
    let mut acc: Vec<Option<(f64, f64, f64, u32)>> = vec![None; n];
    if width.is_finite() && width > 0.0 {
        for &(x, y) in points {
            if !(x.is_finite() && y.is_finite()) || x < x0 || x > x1 {
                continue;
            }
            let i = (((x - x0) / width) as usize).min(n - 1);
            if let Some(slot) = acc.get_mut(i) {
                *slot = Some(match *slot {
                    None => (y, y, y, 1),
                    Some((lo, sum, hi, k)) => (lo.min(y), sum + y, hi.max(y), k.saturating_add(1)),
                });
            }
        }
    }
    let mut runs: Runs = Vec::new();
    let mut run: Vec<Bucket> = Vec::new();
    for (i, b) in acc.into_iter().enumerate() {
        match b {
            Some((min, sum, max, k)) => run.push(Bucket {
                x: x0 + (i as f64 + 0.5) * width,
                min,
                mean: sum / f64::from(k),
                max,
            }),
            None => {
                if !run.is_empty() {
                    runs.push(std::mem::take(&mut run));
                }
            }
        }
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

/// Split `points` at non-finite points into runs that can each be drawn as one line.
pub fn finite_runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    points
        .split(|p| !(p.0.is_finite() && p.1.is_finite()))
        .filter(|r| !r.is_empty())
        .map(<[(f64, f64)]>::to_vec)
        .collect()
}

/// Keep at most ≈`2n` points of a run (an x–y path, any order): per chunk of `len/n`
/// consecutive points the two with the smallest and the largest y, in their order, so
/// that turning points survive.
pub fn thin(run: &[(f64, f64)], n: usize) -> Vec<(f64, f64)> {
    let n = n.max(1);
    if run.len() <= 2 * n {
        return run.to_vec();
    }
    let per = run.len().div_ceil(n);
    let mut out = Vec::with_capacity(2 * n + 2);
    for chunk in run.chunks(per) {
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if chunk.get(lo).is_some_and(|q| p.1 < q.1) {
                lo = i;
            }
            if chunk.get(hi).is_some_and(|q| p.1 > q.1) {
                hi = i;
            }
        }
        let (a, b) = (lo.min(hi), lo.max(hi));
        out.extend(chunk.get(a).copied());
        if b != a {
            out.extend(chunk.get(b).copied());
        }
    }
    // the path's last point, so that it ends where it ends
    if let (Some(&l), Some(&o)) = (run.last(), out.last()) {
        if l != o {
            out.push(l);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_switching_signal_is_a_band_with_its_mean() {
        // α switching 0/1 every tick, 1 in 3 ticks at 1
        let pts: Vec<(f64, f64)> = (0..9000)
            .map(|k| (k as f64 * 1e-3, if k % 3 == 0 { 1.0 } else { 0.0 }))
            .collect();
        let runs = envelope(&pts, 0.0, 9.0, 300);
        assert_eq!(runs.len(), 1);
        assert_eq!(runs[0].len(), 300);
        for b in &runs[0] {
            assert_eq!((b.min, b.max), (0.0, 1.0));
            assert!((b.mean - 1.0 / 3.0).abs() < 1e-9, "{b:?}");
        }
    }

    #[test]
    fn gaps_break_runs_and_spikes_survive() {
        let mut pts: Vec<(f64, f64)> = (0..1000).map(|k| (k as f64, 0.0)).collect();
        pts[500].1 = 7.0;
        for p in &mut pts[200..300] {
            p.1 = f64::NAN;
        }
        let runs = envelope(&pts, 0.0, 999.0, 100);
        assert_eq!(runs.len(), 2);
        assert!(runs.iter().flatten().any(|b| b.max == 7.0));
        assert_eq!(finite_runs(&pts).len(), 2);
    }

    #[test]
    fn thinning_keeps_the_turning_points() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| (f64::from(i), if i == 5_555 { 100.0 } else { 0.0 }))
            .collect();
        let d = thin(&pts, 100);
        assert!(d.len() <= 203);
        assert!(d.iter().any(|p| p.1 == 100.0));
        assert_eq!(d.last(), pts.last());
    }

    proptest! {
        /// Every finite sample lies within its bucket's band, and the mean within it.
        #[test]
        fn the_band_holds_every_sample(
            ys in proptest::collection::vec(prop_oneof![-1e3f64..1e3, Just(f64::NAN)], 1..2000),
            n in 1usize..400,
        ) {
            let pts: Vec<(f64, f64)> = ys.iter().enumerate().map(|(i, &y)| (i as f64, y)).collect();
            let x1 = (pts.len() - 1) as f64;
            let runs = envelope(&pts, 0.0, x1.max(1.0), n);
            let buckets: Vec<Bucket> = runs.into_iter().flatten().collect();
            let width = x1.max(1.0) / n as f64;
            for &(x, y) in &pts {
                if !y.is_finite() { continue; }
                let i = ((x / width) as usize).min(n - 1);
                let centre = (i as f64 + 0.5) * width;
                let b = buckets.iter().find(|b| b.x == centre).unwrap();
                prop_assert!(b.min <= y && y <= b.max);
            }
            for b in &buckets {
                prop_assert!(b.min <= b.mean + 1e-9 && b.mean <= b.max + 1e-9);
            }
        }
    }
}
