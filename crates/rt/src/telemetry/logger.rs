//! The logger thread: it drains the ring buffer, turns each sample into the log's record
//! ([`super::record()`]), writes whole rows through hapbrake-record's [`RowWriter`] (in
//! chunks of [`CHUNK`] bytes, or every 100 ms) and refreshes the status line.

use std::io::{self, IsTerminal};
use std::sync::atomic::AtomicU64;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use hapbrake_core::shape::Shape;
use hapbrake_record::rows::{LogProgress, LogSink, RowWriter, CHUNK};
use hapbrake_record::{AxisRecord, Record, RowEncoder, SceneRecord};
use rtrb::Consumer;

use super::record::{axis_record, record};
use super::ring::{Sample, TelemetryTx};
use super::status::Status;

/// Rows are written in chunks of about [`CHUNK`] bytes, or at least this often.
const FLUSH_EVERY: Duration = Duration::from_millis(100);

/// What the logger hands every record to besides the CSV (see the module docs of
/// [`crate::telemetry`]): called on the logger's thread, once per sample, in order;
/// dropped when the logger ends (the end of the run). It must return promptly (never
/// block on I/O): the logger drains the loop's ring buffer between calls.
pub type Tap = Box<dyn FnMut(&Record) + Send>;

/// One tap that hands each record to `a`, then to `b` (either may be `None`; both `None`:
/// no tap). A run has one tap ([`LoggerOptions::tap`]): the live view's and the VE's
/// state publisher (`hapbrake-ve`) share it this way.
pub fn join_taps(a: Option<Tap>, b: Option<Tap>) -> Option<Tap> {
    match (a, b) {
        (Some(mut a), Some(mut b)) => Some(Box::new(move |r: &Record| {
            a(r);
            b(r);
        })),
        (a, None) => a,
        (None, b) => b,
    }
}

/// What the logger thread does.
pub struct LoggerOptions {
    /// Where the CSV goes (`None`: no log).
    pub csv: Option<Box<dyn LogSink>>,
    /// Print a live status line on stderr (only when stderr is a terminal).
    pub status: bool,
    /// Shared drop counter (for the status line).
    pub dropped: Arc<AtomicU64>,
    /// Where the logger publishes what it wrote ([`TelemetryTx::progress`]).
    pub progress: Arc<LogProgress>,
    /// Every record also goes here (`None`: no tap).
    pub tap: Option<Tap>,
    /// A run in a scene: the log has the scene columns ([`hapbrake_record::SCENE_COLUMNS`],
    /// after all the others).
    pub scene: bool,
}

impl LoggerOptions {
    /// Options with the status line enabled only if stderr is a terminal, reporting to
    /// `tx`'s progress.
    pub fn new<S: Shape>(
        csv: Option<Box<dyn LogSink>>,
        dropped: Arc<AtomicU64>,
        tx: &TelemetryTx<S>,
    ) -> Self {
        LoggerOptions {
            csv,
            status: io::stderr().is_terminal(),
            dropped,
            progress: tx.progress(),
            tap: None,
            scene: false,
        }
    }
}

/// What the logger thread did.
#[derive(Debug, Default)]
pub struct LoggerReport {
    /// Samples received from the ring buffer.
    pub received: u64,
    /// Rows that reached the CSV (whole rows, written and flushed).
    pub written: u64,
    /// The first I/O error on the CSV (the logger keeps draining after it).
    pub io_error: Option<io::Error>,
    /// After the error: whether the sink was cut back to its last whole row (`None`: no
    /// partial row was written; `Some(Err)`: the sink cannot be cut, e.g. a pipe).
    pub cut_back: Option<Result<(), String>>,
    /// The logger did not finish: its sink accepted nothing for a while (the runner gave
    /// up waiting; `written` is what had reached it).
    pub stalled: bool,
}

/// Start the logger thread. It drains `consumer` until the producer is dropped and the
/// buffer is empty, then flushes the CSV and returns its report. The header is written
/// at once, so that a sink that cannot be written is known before the loop brakes.
pub fn spawn_logger<S: Shape>(
    mut consumer: Consumer<Sample<S>>,
    mut opts: LoggerOptions,
) -> io::Result<JoinHandle<LoggerReport>> {
    std::thread::Builder::new()
        .name("hapbrake-log".into())
        .spawn(move || {
            let mut received = 0u64;
            let mut csv = opts
                .csv
                .take()
                .map(|w| RowWriter::new(w, opts.progress.clone()));
            let mut enc = RowEncoder::new();
            let scene = opts.scene;
            let axes = AxisRecord::needed::<S>();
            if let Some(w) = csv.as_mut() {
                let header = enc.header_with(scene, axes);
                match header {
                    Ok(line) => w.push_header(line),
                    Err(e) => w.fail(e),
                }
                let _ = w.flush();
            }
            let mut last_flush = Instant::now();
            let mut status = opts.status.then(Status::new);
            loop {
                let mut got = false;
                while let Ok(s) = consumer.pop() {
                    got = true;
                    received += 1;
                    if let Some(st) = status.as_mut() {
                        st.add(&s, &opts.dropped);
                    }
                    let logging = csv.as_ref().is_some_and(|w| w.error().is_none());
                    let rec = (logging || opts.tap.is_some()).then(|| record(&s));
                    if let (Some(tap), Some(r)) = (opts.tap.as_mut(), rec.as_ref()) {
                        tap(r);
                    }
                    if let (Some(w), Some(r)) =
                        (csv.as_mut().filter(|w| w.error().is_none()), rec.as_ref())
                    {
                        let sc = scene.then(|| {
                            s.scene
                                .as_ref()
                                .map_or(SceneRecord::UNKNOWN, SceneRecord::of)
                        });
                        let ax = axes.then(|| axis_record(&s));
                        let line = enc.encode_with(r, sc.as_ref(), ax.as_ref());
                        match line {
                            Ok(line) => w.push_row(line),
                            Err(e) => w.fail(e),
                        }
                        if w.pending() >= CHUNK {
                            let _ = w.flush();
                            last_flush = Instant::now();
                        }
                    }
                }
                if !got {
                    if consumer.is_abandoned() && consumer.is_empty() {
                        break;
                    }
                    if let Some(w) = csv.as_mut().filter(|w| w.pending() > 0) {
                        if last_flush.elapsed() >= FLUSH_EVERY {
                            let _ = w.flush();
                            last_flush = Instant::now();
                        }
                    }
                    std::thread::sleep(Duration::from_millis(2));
                }
            }
            if let Some(w) = csv.as_mut() {
                let _ = w.flush();
            }
            if let Some(st) = status {
                st.finish();
            }
            match csv {
                Some(w) => {
                    let done = w.into_parts();
                    LoggerReport {
                        received,
                        written: done.rows,
                        io_error: done.error,
                        cut_back: done.cut_back,
                        stalled: false,
                    }
                }
                None => LoggerReport {
                    received,
                    ..LoggerReport::default()
                },
            }
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The view's tap and the VE's publisher share the run's one tap: each record goes to
    /// the first, then to the second, in order; one alone is itself, none is none.
    #[test]
    fn joined_taps_see_every_record_in_order() {
        use std::sync::Mutex;
        let seen = Arc::new(Mutex::new(Vec::new()));
        let tap = |name: &'static str| -> Tap {
            let seen = seen.clone();
            Box::new(move |r: &Record| seen.lock().unwrap().push((name, r.tick)))
        };
        let mut both = join_taps(Some(tap("view")), Some(tap("ve"))).unwrap();
        for tick in 1..=2 {
            both(&Record {
                tick,
                ..Record::default()
            });
        }
        assert_eq!(
            *seen.lock().unwrap(),
            [("view", 1), ("ve", 1), ("view", 2), ("ve", 2)]
        );
        let mut one = join_taps(None, Some(tap("ve"))).unwrap();
        one(&Record::default());
        assert_eq!(seen.lock().unwrap().last(), Some(&("ve", 0)));
        assert!(join_taps(None, None).is_none());
    }
}
