//! # hapbrake-emu
//!
//! A device emulator: a simulated arm behind a real link, for testing drivers and the
//! real-time loop without hardware (`hapbrake emulate` is its command line).
//!
//! The emulator speaks either the board protocol ([`Protocol::Serial`],
//! `docs/protocol.md`, served by [`board`] with `hapbrake-hw`'s `BoardSession`) or CANopen
//! CiA 402 over an SLCAN adapter ([`Protocol::Slcan`], two `DriveSession`s, nodes 1 and 2
//! by default, served by [`slcan`]) on any serial port — in practice the master side of a
//! pseudo-terminal pair, whose slave the host's driver opens as it would open a USB
//! adapter.
//!
//! ## Design
//!
//! - **A [`Plant`] behind the protocol** ([`plant`]): the simulator ([`SimPlant`]) or a
//!   trivial integrator ([`IntegratorPlant`]); another model is one more `impl Plant`.
//!   A described device of any brake count (`hapbrake emulate --device FILE`) is a
//!   [`DeviceBoard`] ([`device_board`]): the board server takes any [`BoardPlant`].
//!   With [`EmulatorOptions::lockstep`] the plant steps exactly one control period per
//!   command (serial) or SYNC (CANopen) and board timestamps advance by exactly one
//!   period, so a run through the emulator reproduces the offline simulation bit for bit;
//!   otherwise it follows the wall clock.
//! - **Faults on the reply path, not in the servers** ([`fault_injector`], after
//!   smoltcp's `phy/fault_injector.rs`): the servers tag what they send (the answer to
//!   command `k`, other device traffic, the adapter's acks) and ask the injector which
//!   device faults to act out; dropping, damaging, delaying and silencing answers, and
//!   the counting behind "every N-th" and "after N", happen in one place ([`Faults`]).
//!   A test adds its own [`Tamper`] there (edit, delay, cut the link).
//! - **The recorder** ([`record`]): every command received, in memory and optionally as
//!   CSV flushed per line, so that a test can check that the release reached the wire.
//! - **A pty harness** for tests (`harness`, behind the feature `harness`): the
//!   emulator in a thread on a pseudo-terminal pair, with a temporary directory removed
//!   on drop.
//!
//! Modules: [`protocol`], [`options`] (settings, their range checks, the report),
//! [`plant`], [`device_board`], [`fault_injector`], [`board`] and [`slcan`] (the two
//! servers), [`record`], [`server`] (serving on a port or a new pty), [`error`],
//! `harness`.
//!
//! Panic contract: no byte sequence from the host makes the emulator panic (it runs the
//! `no_std` codecs and sessions of `hapbrake-hw`, which are fuzzed); port errors end
//! [`serve()`] with an [`EmulateError`].
//!
//! ## Example
//!
//! A board on a pseudo-terminal, the real driver on the other end:
//!
//! ```
//! use std::sync::atomic::AtomicBool;
//! use std::sync::Arc;
//! use hapbrake_core::Device;
//! use hapbrake_emu::{serve, EmulatorOptions, SimPlant};
//! use hapbrake_hw::serial::{SerialConfig, SerialDevice};
//! use hapbrake_hw::serialport::{SerialPort, TTYPort};
//!
//! let (mut master, slave) = TTYPort::pair()?;
//! let path = slave.name().expect("a pty has a name");
//! let stop = Arc::new(AtomicBool::new(false));
//! let s = stop.clone();
//! let emulator = std::thread::spawn(move || {
//!     let mut plant = SimPlant::paper(0.001).expect("the paper's device");
//!     serve(&mut master, &EmulatorOptions::default(), &mut plant, &s)
//! });
//! let mut dev: SerialDevice = SerialDevice::open(&path, SerialConfig::default())?;
//! let info = dev.configure()?; // the emulated board's HelloAck
//! assert_eq!(info.brakes, 2);
//! stop.store(true, std::sync::atomic::Ordering::Relaxed);
//! let report = emulator.join().expect("emulator thread")?;
//! println!("{} commands", report.commands);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod board;
pub mod description;
pub mod device_board;
pub mod error;
pub mod fault_injector;
#[cfg(feature = "harness")]
pub mod harness;
pub mod options;
pub mod plant;
pub mod protocol;
pub mod record;
pub mod server;
pub mod slcan;
pub mod trace;

pub use board::{BoardPlant, BoardSample};
pub use description::{BoardInfo, DeviceDescription, EmcyBehaviour};
pub use device_board::DeviceBoard;
pub use error::EmulateError;
pub use fault_injector::{
    Act, Batch, DeviceFaults, FaultInjector, Faults, HelloAckFault, Reply, Tamper,
};
pub use options::{EmulatorOptions, EmulatorReport};
pub use plant::{IntegratorPlant, Plant, PlantKind, PlantSample, SimPlant, StepTime};
pub use protocol::Protocol;
pub use record::{Recorded, Recorder};
pub use server::{pty_pair, serve, serve_board_on, serve_link, serve_on, Endpoint};
