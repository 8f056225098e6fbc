//! The pty harness of the hardware-in-the-loop tests (feature `harness`): the emulator in
//! a thread of the test, on the master side of a pseudo-terminal pair; the host opens
//! [`Emu::path`] (or runs `hapbrake run --backend` [`Emu::backend`]) exactly as it would
//! open a USB adapter.
//!
//! Everything a test writes goes in a temporary directory removed on drop ([`temp_dir`];
//! every [`Emu`] has its own for its record file), so a test run leaves nothing in
//! `/tmp`, even when a test fails.
//!
//! ```
//! use hapbrake_core::{BrakeCommand, Device, Vec2};
//! use hapbrake_emu::harness::Emu;
//! use hapbrake_emu::{Faults, Protocol, SimPlant};
//! use hapbrake_hw::serial::{SerialConfig, SerialDevice};
//!
//! let emu = Emu::builder(Protocol::Serial)
//!     .faults(Faults { stop_after: Some(500), ..Faults::default() })
//!     .plant(Box::new(SimPlant::paper(0.001).expect("plant")))
//!     .start();
//! let mut dev: SerialDevice = SerialDevice::open(&emu.path, SerialConfig::default())?;
//! dev.configure()?;
//! dev.activate()?;
//! dev.write(&BrakeCommand::new(Vec2::new(0.1, 0.0)))?;
//! dev.deactivate()?;
//! let report = emu.finish();
//! assert!(report.recorded.last().is_some_and(|c| c.is_release()));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

use hapbrake_hw::serialport::{SerialPort, TTYPort};
use tempfile::TempDir;

use crate::error::EmulateError;
use crate::fault_injector::{FaultInjector, Faults, Tamper};
use crate::options::{EmulatorOptions, EmulatorReport};
use crate::plant::{IntegratorPlant, Plant};
use crate::protocol::Protocol;
use crate::server::{pty_pair, serve_link};

/// One at a time: tests that run a 1 kHz loop against a pty, or that load every core,
/// hold this for their duration. On a small shared machine two such tests at once turn
/// scheduling delays into faults (a tripped watchdog, a reply timeout).
pub fn one_at_a_time() -> MutexGuard<'static, ()> {
    static ONE: Mutex<()> = Mutex::new(());
    ONE.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A temporary directory `hapbrake-<name>-XXXXXX` under the system's, removed with
/// everything in it when dropped.
pub fn temp_dir(name: &str) -> TempDir {
    tempfile::Builder::new()
        .prefix(&format!("hapbrake-{name}-"))
        .tempdir()
        .expect("a temporary directory")
}

/// A running emulator (stopped and joined when dropped).
pub struct Emu {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<Result<EmulatorReport, EmulateError>>>,
    protocol: Protocol,
    /// The pty the host opens.
    pub path: String,
    /// The emulator's record file (CSV, flushed per line).
    pub record: PathBuf,
    /// Writes of the emulator that reached the wire so far.
    pub writes: Arc<AtomicU64>,
    _slave: TTYPort,
    dir: TempDir,
}

/// How to start an [`Emu`].
pub struct EmuBuilder {
    opts: EmulatorOptions,
    plant: Option<Box<dyn Plant>>,
    tamper: Option<Tamper>,
    fifo: Option<u8>,
}

impl Emu {
    /// An emulator of `protocol`: lockstep, no faults, the [`IntegratorPlant`] unless
    /// another plant is given.
    pub fn builder(protocol: Protocol) -> EmuBuilder {
        EmuBuilder {
            opts: EmulatorOptions {
                protocol,
                ..EmulatorOptions::default()
            },
            plant: None,
            tamper: None,
            fifo: None,
        }
    }

    /// `serial:PTY` or `slcan:PTY`, for `hapbrake run --backend`.
    pub fn backend(&self) -> String {
        format!("{}:{}", self.protocol.backend_kind(), self.path)
    }

    /// The emulator's temporary directory (removed with the `Emu`), for the test's own
    /// files.
    pub fn dir(&self) -> &Path {
        self.dir.path()
    }

    /// Stop the emulator (after letting the last frames drain) and return its report;
    /// panics if the emulator failed.
    pub fn finish(self) -> EmulatorReport {
        self.join().expect("emulator")
    }

    /// Stop the emulator (after letting the last frames drain); its report, or its error
    /// (e.g. for a link the test cut).
    pub fn join(mut self) -> Result<EmulatorReport, EmulateError> {
        std::thread::sleep(Duration::from_millis(20));
        self.stop.store(true, Ordering::Relaxed);
        self.handle
            .take()
            .expect("the emulator thread is joined once")
            .join()
            .expect("emulator thread")
    }
}

impl Drop for Emu {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl EmuBuilder {
    /// Inject `faults`.
    pub fn faults(mut self, faults: Faults) -> Self {
        self.opts.faults = faults;
        self
    }

    /// `false`: the plant and the board's clock (and so its watchdog) follow the wall
    /// clock.
    pub fn lockstep(mut self, lockstep: bool) -> Self {
        self.opts.lockstep = lockstep;
        self
    }

    /// All options at once (the protocol included).
    pub fn options(mut self, opts: EmulatorOptions) -> Self {
        self.opts = opts;
        self
    }

    /// The arm behind the link.
    pub fn plant(mut self, plant: Box<dyn Plant>) -> Self {
        self.plant = Some(plant);
        self
    }

    /// Pass every write through `tamper` (after the injected faults).
    pub fn tamper(mut self, tamper: Tamper) -> Self {
        self.tamper = Some(tamper);
        self
    }

    /// Run the emulator thread under SCHED_FIFO at `prio` where permitted (a refusal is
    /// printed, and the emulator runs anyway).
    pub fn fifo(mut self, prio: Option<u8>) -> Self {
        self.fifo = prio;
        self
    }

    /// Start the emulator thread.
    pub fn start(self) -> Emu {
        let dir = temp_dir(&format!("emu-{}", self.opts.protocol.backend_kind()));
        let mut opts = self.opts;
        let record = opts
            .record
            .get_or_insert_with(|| dir.path().join("record.csv"))
            .clone();
        let (mut master, slave) = pty_pair().expect("pty pair");
        let path = slave.name().expect("pty name");
        let protocol = opts.protocol;
        let writes = Arc::new(AtomicU64::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let (s, w) = (stop.clone(), writes.clone());
        let mut plant = self
            .plant
            .unwrap_or_else(|| Box::new(IntegratorPlant::default()));
        let (tamper, fifo) = (self.tamper, self.fifo);
        let (ready_tx, ready) = std::sync::mpsc::channel::<()>();
        let handle = std::thread::spawn(move || {
            if let Some(p) = fifo {
                if let Err(e) = hapbrake_rt::sched::set_fifo_priority(p) {
                    println!("emulator thread: SCHED_FIFO {p} not permitted: {e}");
                }
            }
            let mut link =
                FaultInjector::new(&mut master, opts.faults, opts.protocol)?.with_write_counter(w);
            if let Some(t) = tamper {
                link = link.with_tamper(t);
            }
            let _ = ready_tx.send(());
            serve_link(&mut link, &opts, plant.as_mut(), &s)
        });
        // Return once the emulator thread runs (on a loaded machine a new thread can wait
        // long for its first slice, and the host's first command has a short timeout). An
        // emulator that failed to start drops the sender; `join` then reports why.
        let _ = ready.recv_timeout(Duration::from_secs(10));
        Emu {
            stop,
            handle: Some(handle),
            protocol,
            path,
            record,
            writes,
            _slave: slave,
            dir,
        }
    }
}
