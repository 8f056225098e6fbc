//! The device emulator in a thread of the test, on a pseudo-terminal pair: the harness
//! of the hardware-in-the-loop tests. Include it with
//! `#[path = "common/emu.rs"] mod emu;`.

use hapbrake_cli::emulate::{
    serve, set_fifo_priority, EmulateError, EmulatorOptions, EmulatorReport, Plant,
};
use hapbrake_hw::serialport::{SerialPort, TTYPort};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// A running emulator; the host side opens [`Emu::path`].
pub struct Emu {
    stop: Arc<AtomicBool>,
    handle: JoinHandle<Result<EmulatorReport, EmulateError>>,
    /// The pty the host opens.
    pub path: String,
    _slave: TTYPort,
}

/// Start the emulator with `opts` on `plant`, optionally at SCHED_FIFO priority `fifo`.
pub fn start(opts: EmulatorOptions, mut plant: Box<dyn Plant>, fifo: Option<u8>) -> Emu {
    let (mut master, slave) = TTYPort::pair().expect("pty pair");
    let path = slave.name().expect("pty name");
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    let handle = std::thread::spawn(move || {
        if let Some(p) = fifo {
            if let Err(e) = set_fifo_priority(p) {
                println!("emulator thread: {e}");
            }
        }
        serve(&mut master, &opts, plant.as_mut(), &s)
    });
    Emu {
        stop,
        handle,
        path,
        _slave: slave,
    }
}

impl Emu {
    /// Stop the emulator (after letting the last frames drain) and return its report.
    pub fn finish(self) -> EmulatorReport {
        std::thread::sleep(Duration::from_millis(20));
        self.stop.store(true, Ordering::Relaxed);
        self.handle
            .join()
            .expect("emulator thread")
            .expect("emulator")
    }
}
