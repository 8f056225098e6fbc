//! The ring buffer between the real-time thread and the logger: one [`Sample`] per tick,
//! preallocated and wait-free (`rtrb`); a full buffer never blocks the loop (the sample is
//! counted as dropped). Its capacity is checked against the machine before it is
//! allocated ([`check_capacity`]).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use hapbrake_core::scene::SceneReport;
use hapbrake_core::shape::{Planar, Shape};
use hapbrake_core::{Sensors, TickOutput};
use hapbrake_record::rows::LogProgress;
use hapbrake_record::SimColumns;
use rtrb::{Consumer, Producer, RingBuffer};

/// One tick's record, `Copy`, fixed size: what crosses the ring buffer, for a device of
/// shape `S` (the paper's [`Planar`] unless named).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample<S: Shape = Planar> {
    /// Time since the run's first deadline, ns.
    pub t_ns: u64,
    /// What the device measured.
    pub sensors: Sensors<S>,
    /// What the controller computed.
    pub out: TickOutput<S>,
    /// τ_vec,2 after the torque limit, without α, N·m (the log's `tau_vec_sat2`).
    pub tau_vec_sat2: f32,
    /// The handle is inside the wall: the true handle when the device knows it
    /// ([`Sample::sim`]), else the measured one.
    pub contact: bool,
    /// What a simulated device knows of the tick beyond its sensors (`None` on a real
    /// device).
    pub sim: Option<SimColumns>,
    /// In a scene: the held sample's proxy and contacts and the handle's depth (the
    /// true handle's when the device knows it) — the log's scene columns.
    pub scene: Option<SceneReport<S::Task>>,
    /// The torque written to the brakes, N·m (zero when released), one per brake.
    pub tau: S::Joint,
    /// Wake-up lateness against the deadline, ns.
    pub lateness_ns: u64,
    /// Duration of `Device::read`, ns.
    pub read_ns: u64,
    /// Duration of the step and the safety checks, ns.
    pub step_ns: u64,
    /// Duration of `Device::write`, ns.
    pub write_ns: u64,
    /// The tick ended after the next release time.
    pub missed: bool,
}

/// The real-time side of the telemetry: a producer, a drop counter and the logger's
/// progress.
pub struct TelemetryTx<S: Shape = Planar> {
    producer: Producer<Sample<S>>,
    dropped: Arc<AtomicU64>,
    pushed: u64,
    progress: Arc<LogProgress>,
}

impl<S: Shape> TelemetryTx<S> {
    /// Hand one sample to the logger; never blocks, never allocates. Returns `false` (and
    /// counts the sample as dropped) when the buffer is full.
    #[inline]
    pub fn push(&mut self, s: Sample<S>) -> bool {
        match self.producer.push(s) {
            Ok(()) => {
                self.pushed += 1;
                true
            }
            Err(_) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Samples handed over so far.
    pub fn pushed(&self) -> u64 {
        self.pushed
    }

    /// Samples dropped so far because the buffer was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Whether the logger failed to write (one atomic load; the loop asks every tick).
    #[inline]
    pub fn sink_failed(&self) -> bool {
        self.progress.failed.load(Ordering::Relaxed)
    }

    /// The logger's progress (give it to [`LoggerOptions`](super::LoggerOptions)).
    pub fn progress(&self) -> Arc<LogProgress> {
        self.progress.clone()
    }
}

/// The ring buffer does not fit the machine (see [`check_capacity`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CapacityError {
    /// The capacity asked for, samples.
    pub capacity: usize,
    /// Bytes it needs.
    pub bytes: u64,
    /// The largest capacity that fits, samples.
    pub max_capacity: u64,
    /// What limits it (`MemAvailable …`, `RLIMIT_AS …`, `the allocator refused …`).
    pub limit: String,
}

impl std::fmt::Display for CapacityError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "loop.log_buffer = {} samples needs {} ({} B per sample), more than this machine allows: {}; use at most loop.log_buffer = {}",
            self.capacity,
            mib(self.bytes),
            self.bytes / (self.capacity.max(1) as u64),
            self.limit,
            self.max_capacity
        )
    }
}

impl std::error::Error for CapacityError {}

fn mib(bytes: u64) -> String {
    format!("{:.1} MiB", bytes as f64 / (1024.0 * 1024.0))
}

/// A `kB` field of a `/proc` status file, bytes.
fn proc_kb(path: &str, key: &str) -> Option<u64> {
    let text = std::fs::read_to_string(path).ok()?;
    let line = text.lines().find(|l| l.starts_with(key))?;
    let kb: u64 = line
        .get(key.len()..)?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    kb.checked_mul(1024)
}

/// The most bytes a ring buffer may take here, and why: half of `MemAvailable` (the
/// buffer is touched once and, with `mlockall`, locked: it must fit in RAM beside
/// everything else), and half of what `RLIMIT_AS` (`ulimit -v`) leaves beyond the
/// process's current size. `None` when neither is known.
pub fn buffer_limit() -> Option<(u64, String)> {
    let mut best: Option<(u64, String)> = None;
    let mut take = |bytes: u64, why: String| {
        if best.as_ref().is_none_or(|(b, _)| bytes < *b) {
            best = Some((bytes, why));
        }
    };
    if let Some(avail) = proc_kb("/proc/meminfo", "MemAvailable:") {
        take(
            avail / 2,
            format!(
                "half of MemAvailable ({}) is {}",
                mib(avail),
                mib(avail / 2)
            ),
        );
    }
    if let Ok((soft, _)) = nix::sys::resource::getrlimit(nix::sys::resource::Resource::RLIMIT_AS) {
        if soft != nix::sys::resource::RLIM_INFINITY {
            let used = proc_kb("/proc/self/status", "VmSize:").unwrap_or(0);
            let left = soft.saturating_sub(used) / 2;
            take(
                left,
                format!(
                    "RLIMIT_AS (ulimit -v) is {} and the process uses {}: half of the rest is {}",
                    mib(soft),
                    mib(used),
                    mib(left)
                ),
            );
        }
    }
    best
}

/// Whether a ring buffer of `capacity` samples fits the machine ([`buffer_limit`]), and
/// the allocator grants it (probed with `try_reserve_exact`, then freed).
pub fn check_capacity<S: Shape>(capacity: usize) -> Result<(), CapacityError> {
    let size = std::mem::size_of::<Sample<S>>().max(1) as u64;
    let bytes = (capacity as u64).saturating_mul(size);
    if let Some((limit, why)) = buffer_limit() {
        if bytes > limit {
            return Err(CapacityError {
                capacity,
                bytes,
                max_capacity: limit / size,
                limit: why,
            });
        }
    }
    let mut probe: Vec<Sample<S>> = Vec::new();
    if let Err(e) = probe.try_reserve_exact(capacity) {
        return Err(CapacityError {
            capacity,
            bytes,
            max_capacity: 0,
            limit: format!("the allocator refused it ({e})"),
        });
    }
    Ok(())
}

/// A telemetry channel: the real-time producer, the logger's consumer, the shared drop
/// counter.
pub type Channel<S> = (TelemetryTx<S>, Consumer<Sample<S>>, Arc<AtomicU64>);

/// [`channel`] after [`check_capacity`]: `loop.log_buffer` too large for the machine is
/// an error, not an abort.
pub fn try_channel<S: Shape>(capacity: usize) -> Result<Channel<S>, CapacityError> {
    check_capacity::<S>(capacity.max(1))?;
    Ok(channel(capacity))
}

/// A ring buffer of `capacity` samples (allocated here, once): the real-time producer
/// and the logger's consumer. Aborts if the allocation fails; [`try_channel`] checks
/// first.
pub fn channel<S: Shape>(capacity: usize) -> Channel<S> {
    let (mut producer, mut consumer) = RingBuffer::new(capacity.max(1));
    // Touch every slot once now, so that the loop never takes a page fault on the
    // buffer (with or without mlockall).
    while producer.push(Sample::default()).is_ok() {}
    while consumer.pop().is_ok() {}
    let dropped = Arc::new(AtomicU64::new(0));
    (
        TelemetryTx {
            producer,
            dropped: dropped.clone(),
            pushed: 0,
            progress: Arc::new(LogProgress::default()),
        },
        consumer,
        dropped,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_is_small() {
        // 65 536 samples (the default buffer, 65 s at 1 kHz) stay within 29 MiB (448 B each), the
        // simulator's columns (≈ 160 B, `None` on hardware) and a scene's report (≈ 40 B,
        // `None` without a scene) included.
        let size = std::mem::size_of::<Sample>();
        assert!(size <= 464, "{size}");
    }

    #[test]
    fn a_buffer_beyond_the_machine_is_refused_in_one_line() {
        let e = check_capacity::<Planar>(usize::MAX / 1024).unwrap_err();
        let m = e.to_string();
        assert!(m.starts_with("loop.log_buffer = "), "{m}");
        assert!(!m.contains('\n'), "{m}");
        check_capacity::<Planar>(65536).unwrap();
        assert!(try_channel::<Planar>(1 << 10).is_ok());
    }

    #[test]
    fn full_buffer_counts_and_never_blocks() {
        let (mut tx, mut rx, dropped) = channel::<Planar>(4);
        for _ in 0..10 {
            tx.push(Sample::default());
        }
        assert_eq!(tx.pushed(), 4);
        assert_eq!(dropped.load(Ordering::Relaxed), 6);
        assert!(rx.pop().is_ok());
        assert!(tx.push(Sample::default()));
    }
}
