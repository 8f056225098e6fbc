//! The live one-line status on stderr while a run logs (only when stderr is a terminal).

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use hapbrake_core::shape::{Planar, Shape};

use super::ring::Sample;

/// The live one-line status on stderr, refreshed 5 times a second.
pub(super) struct Status<S: Shape = Planar> {
    last_print: Instant,
    window: Vec<u64>,
    window_ticks: u64,
    window_start_ns: Option<u64>,
    last: Sample<S>,
    contact: bool,
    printed: bool,
}

impl<S: Shape> Status<S> {
    pub(super) fn new() -> Self {
        Status {
            last_print: Instant::now(),
            window: Vec::with_capacity(2048),
            window_ticks: 0,
            window_start_ns: None,
            last: Sample::default(),
            contact: false,
            printed: false,
        }
    }

    pub(super) fn add(&mut self, s: &Sample<S>, dropped: &AtomicU64) {
        self.window.push(s.lateness_ns);
        self.window_ticks += 1;
        self.window_start_ns.get_or_insert(s.t_ns);
        self.last = *s;
        self.contact = s.contact;
        if self.last_print.elapsed() >= Duration::from_millis(200) {
            self.print(dropped.load(Ordering::Relaxed));
        }
    }

    fn print(&mut self, dropped: u64) {
        let span_ns = self
            .last
            .t_ns
            .saturating_sub(self.window_start_ns.unwrap_or(self.last.t_ns));
        let rate = if span_ns > 0 {
            (self.window_ticks.saturating_sub(1)) as f64 / (span_ns as f64 * 1e-9)
        } else {
            0.0
        };
        self.window.sort_unstable();
        let n = self.window.len();
        let p99 = self
            .window
            .get(((n as f64 * 0.99) as usize).min(n.saturating_sub(1)))
            .copied()
            .unwrap_or(0);
        let max = self.window.last().copied().unwrap_or(0);
        let o = &self.last.out;
        eprint!(
            "\r\x1b[2K t {:7.2} s | {:7.1} Hz | late p99 {:6.1} µs max {:7.1} µs | contact {} | E {:+.5} J  En {:+.5} J | dropped {}",
            self.last.t_ns as f64 * 1e-9,
            rate,
            p99 as f64 * 1e-3,
            max as f64 * 1e-3,
            if self.contact { "yes" } else { "no " },
            o.energy,
            o.energy_n,
            dropped
        );
        self.printed = true;
        self.window.clear();
        self.window_ticks = 0;
        self.window_start_ns = None;
        self.last_print = Instant::now();
    }

    pub(super) fn finish(self) {
        if self.printed {
            eprintln!();
        }
    }
}
