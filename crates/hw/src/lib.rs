//! hapbrake-hw: drivers for brake-based haptic devices, and the codecs their firmware
//! shares, in three layers (smoltcp's wire / iface / phy as the model) so that a reader
//! finds the one they need:
//!
//! - [`wire`] (`no_std`, no allocation): what goes over a link, byte by byte — the binary
//!   board protocol ([`wire::board`]: COBS, CRC-16/CCITT-FALSE, the messages), the CAN
//!   frame and bus load ([`wire::can`]), the SLCAN line codec ([`wire::slcan`]), CANopen's
//!   CiA 301/402 messages, object indices, the 402 state machine and EMCY classes
//!   ([`wire::canopen`]).
//! - [`peer`] (`no_std`): the device side of each protocol as a state machine — the
//!   board session ([`peer::board`]), an SLCAN adapter ([`peer::slcan`]), a CiA 402 drive
//!   ([`peer::canopen`]). Used by the brake board's firmware and by the emulator only.
//! - `driver` (with `std`): the host — [`driver::serial::SerialDevice`] (the board over a
//!   serial port), the [`driver::can::CanBus`] trait with SLCAN and SocketCAN, and
//!   [`driver::canopen::CanopenDevice`] (the CiA 402 master, its SDO client, EDS check and
//!   the bus probe), each implementing [`hapbrake_core::Device`]. Their settings,
//!   [`driver::serial::SerialConfig`] and [`driver::canopen::CanopenConfig`], are runtime
//!   types: the `[serial]` and `[canopen]` tables of a configuration that fill them are
//!   hapbrake-config's schema (this crate has no serde and knows no file format).
//!
//! The module paths of before the layers (`protocol`, `can`, `serial`) are kept as
//! re-exports until the callers have moved (transitional).
//!
//! Build with `default-features = false` for a firmware: only the codecs and session
//! state machines remain, and the crate is `#![no_std]`.
//!
//! Panic contract: the codecs and sessions never panic on any input (they are
//! proptested and fuzzed); the drivers return errors, never panic, on device misbehaviour.
//!
//! # Host side
//!
//! ```no_run
//! # #[cfg(feature = "std")] {
//! use hapbrake_core::{BrakeCommand, Device, Vec2};
//! use hapbrake_hw::driver::serial::{SerialConfig, SerialDevice};
//!
//! // the paper's planar board (`SerialDevice::<Knob>::open` for a one-brake board, …)
//! let mut dev: SerialDevice = SerialDevice::open("/dev/ttyUSB0", SerialConfig::default())?;
//! for d in dev.diagnostics() {
//!     eprintln!("{d}"); // e.g. the USB-serial latency timer is 16 ms
//! }
//! let info = dev.configure()?; // handshake: version, brakes, counts/rev, limits
//! dev.activate()?;
//! for _ in 0..1000 {
//!     let s = dev.read()?; // the feedback of the last command (q in rad, q̇ in rad/s)
//!     let _ = (s.q, info.torque_limit);
//!     dev.write(&BrakeCommand::new(Vec2::new(0.1, 0.0)))?; // N·m per shaft
//! }
//! dev.deactivate()?; // release on the wire
//! # }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! CANopen drives on SocketCAN or SLCAN are the same `Device`:
//!
//! ```no_run
//! # #[cfg(all(feature = "std", target_os = "linux"))] {
//! use hapbrake_core::Device;
//! use hapbrake_hw::driver::can::SlcanBus;
//! use hapbrake_hw::driver::canopen::{CanopenConfig, CanopenDevice};
//!
//! let cfg = CanopenConfig { nodes: vec![5, 6], ..CanopenConfig::default() };
//! let bus = SlcanBus::open("/dev/ttyACM0", cfg.bitrate)?;
//! let mut dev = CanopenDevice::new(bus, cfg);
//! println!("{:?}", dev.bus_load(1000.0)); // 665 bits, 66.5 % at 1 Mbit/s, 1 kHz
//! dev.configure()?; // SDO: 0x6060 = 10, 0x6076, 0x608F, 0x1016/0x6007, PDOs; NMT start
//! dev.activate()?; // CiA 402 → Operation enabled
//! # }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Board side (firmware, `no_std`)
//!
//! ```
//! use hapbrake_hw::peer::board::{BoardEvent, BoardSession};
//! use hapbrake_hw::wire::board::{encode_frame, Accumulator, HelloAck, MAX_WIRE_LEN, PROTOCOL_VERSION};
//!
//! let mut board = BoardSession::new(HelloAck {
//!     seq: 0,
//!     protocol_version: PROTOCOL_VERSION,
//!     brakes: 2,
//!     features: 0,
//!     counts_per_rev: [16384, 16384].into(),
//!     torque_limit_mnm: [565, 565].into(),
//!     gain_mnm_per_a: [250, 250].into(),
//!     default_watchdog_ms: 20,
//! });
//! let mut rx = Accumulator::new();
//! let mut tx = [0u8; MAX_WIRE_LEN];
//! # let uart_bytes: &[u8] = &[];
//! # let now_us = 0u32;
//! for &b in uart_bytes {
//!     let Some(frame) = rx.push(b) else { continue };
//!     let event = match frame {
//!         Ok(raw) => board.handle_frame(raw, now_us),
//!         Err(e) => board.reject(e),
//!     };
//!     let reply = match event {
//!         BoardEvent::Reply(m) => Some(m),
//!         BoardEvent::Command(_) => {
//!             let torques = board.output(); // mN·m, one per brake: drive the amplifiers
//!             # let _ = torques;
//!             Some(board.feedback(now_us, [0, 0].into(), None, None)) // sample the encoders
//!         }
//!         _ => None,
//!     };
//!     if let Some(m) = reply {
//!         let n = encode_frame(&m, &mut tx).unwrap_or(0);
//!         # let _ = &tx[..n]; // write to the UART
//!     }
//! }
//! if board.poll(now_us) {
//!     // the watchdog tripped: outputs are already zero
//! }
//! ```
// Tests link std even without the `std` feature, so that the codecs and sessions are tested
// on the host as a firmware builds them (`cargo test -p hapbrake-hw --no-default-features`).
#![cfg_attr(all(not(feature = "std"), not(test)), no_std)]
#![forbid(unsafe_code)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]

#[cfg(feature = "std")]
pub mod driver;
pub mod peer;
pub mod wire;

// The paths of before the layers (issue 18), kept as re-exports until the callers have
// moved (transitional): `protocol` = wire::board + peer::board, `can` = wire::{can,
// slcan, canopen} + peer::{slcan, canopen} + driver::{can, canopen}, `serial` =
// driver::serial.

/// The board protocol: [`wire::board`] and, as `protocol::board`, [`peer::board`]
/// (transitional path).
pub mod protocol {
    pub use crate::peer::board;
    pub use crate::wire::board::*;
}

/// CAN: [`wire::can`], [`wire::slcan`], [`wire::canopen`], the peers and (std) the
/// drivers under their former paths (transitional).
pub mod can {
    #[cfg(all(feature = "std", target_os = "linux"))]
    pub use crate::driver::can::socketcan;
    #[cfg(feature = "std")]
    pub use crate::driver::can::CanBus;
    pub use crate::wire::can::*;

    /// SLCAN: [`crate::wire::slcan`], the adapter [`crate::peer::slcan`] (as `adapter`)
    /// and (std) [`crate::driver::can::slcan`] (transitional path).
    pub mod slcan {
        #[cfg(feature = "std")]
        pub use crate::driver::can::slcan::{SlcanBus, SlcanBusError, COMMAND_TIMEOUT};
        pub use crate::peer::slcan as adapter;
        pub use crate::wire::slcan::*;
    }

    /// CANopen: [`crate::wire::canopen`], the drive [`crate::peer::canopen`] (as `drive`)
    /// and (std) [`crate::driver::canopen`] (transitional path).
    pub mod canopen {
        #[cfg(feature = "std")]
        pub use crate::driver::canopen::*;
        pub use crate::peer::canopen as drive;
        pub use crate::wire::canopen::*;
    }
}

/// The serial driver, [`driver::serial`] (transitional path).
#[cfg(feature = "std")]
pub use driver::serial;

/// The `serialport` crate this crate's drivers use (re-exported so that users such as
/// the emulator open ports with the same version, without a dependency of their own).
#[cfg(feature = "std")]
pub use serialport;
