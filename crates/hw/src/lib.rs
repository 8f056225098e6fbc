//! hapbrake-hw: drivers for brake-based haptic devices, and the codecs their firmware
//! shares.
//!
//! - [`protocol`]: the binary board protocol (COBS, CRC-16/CCITT-FALSE, sequence numbers,
//!   handshake, command, feedback) and the board-side session ([`protocol::board`]).
//!   `no_std`, no allocation.
//! - [`can`]: CAN frames, the SLCAN (Lawicel) line codec and adapter session, and CANopen
//!   (CiA 301/402 messages, the 402 state machine, EMCY classes and a drive-side
//!   session), all `no_std`; with `std` the [`can::CanBus`] trait, its SLCAN and
//!   SocketCAN implementations, [`can::canopen::CanopenDevice`], the SDO client, the EDS
//!   check and the bus probe. The `serde` feature makes [`can::canopen::CanopenConfig`]
//!   (de)serialisable: the schema of a configuration's `[canopen]` section.
//! - `serial` (with `std`): [`serial::SerialDevice`], the board protocol over a serial
//!   port, implementing [`hapbrake_core::Device`]; [`serial::SerialConfig`] is its
//!   settings and, with `serde`, the schema of a configuration's `[serial]` section.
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
//! use hapbrake_hw::serial::{SerialConfig, SerialDevice};
//!
//! let mut dev = SerialDevice::open("/dev/ttyUSB0", SerialConfig::default())?;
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
//! use hapbrake_hw::can::canopen::{CanopenConfig, CanopenDevice};
//! use hapbrake_hw::can::slcan::SlcanBus;
//!
//! let cfg = CanopenConfig { nodes: [5, 6], ..CanopenConfig::default() };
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
//! use hapbrake_hw::protocol::board::{BoardEvent, BoardSession};
//! use hapbrake_hw::protocol::{encode_frame, Accumulator, HelloAck, MAX_WIRE_LEN, PROTOCOL_VERSION};
//!
//! let mut board = BoardSession::new(HelloAck {
//!     seq: 0,
//!     protocol_version: PROTOCOL_VERSION,
//!     brakes: 2,
//!     features: 0,
//!     counts_per_rev: [16384, 16384],
//!     torque_limit_mnm: [565, 565],
//!     gain_mnm_per_a: [250, 250],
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
//!             let [t1, t2] = board.output(); // mN·m: drive the brake amplifiers
//!             # let _ = (t1, t2);
//!             Some(board.feedback(now_us, [0, 0], None, None)) // sample the encoders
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

pub mod can;
#[cfg(feature = "std")]
mod port;
pub mod protocol;
#[cfg(feature = "std")]
pub mod serial;
#[cfg(feature = "std")]
pub mod wait;

/// The `serialport` crate this crate's drivers use (re-exported so that users such as
/// the emulator open ports with the same version, without a dependency of their own).
#[cfg(feature = "std")]
pub use serialport;
