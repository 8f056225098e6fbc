//! hapbrake-hw: drivers for brake-based haptic devices, and the codecs their firmware
//! shares.
//!
//! - [`protocol`]: the binary board protocol (COBS, CRC-16/CCITT-FALSE, sequence numbers,
//!   handshake, command, feedback) and the board-side session ([`protocol::board`]).
//!   `no_std`, no allocation.
//! - [`can`]: CAN frames, the SLCAN (Lawicel) line codec and CANopen (CiA 301/402
//!   messages, the 402 state machine and a drive-side session), all `no_std`; with `std`
//!   the [`can::CanBus`] trait, its SLCAN and SocketCAN implementations, and
//!   [`can::canopen::CanopenDevice`].
//! - `serial` (with `std`): [`serial::SerialDevice`], the board protocol over a serial
//!   port, implementing [`hapbrake_core::Device`].
//!
//! Build with `default-features = false` for a firmware: only the codecs and session
//! state machines remain, and the crate is `#![no_std]`.
//!
//! Panic contract: the codecs and sessions never panic on any input (they are
//! proptested and fuzzed); the drivers return errors, never panic, on device misbehaviour.
#![cfg_attr(not(feature = "std"), no_std)]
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
pub mod protocol;
#[cfg(feature = "std")]
pub mod serial;

/// The `serialport` crate this crate's drivers use (re-exported so that users such as
/// the emulator open ports with the same version, without a dependency of their own).
#[cfg(feature = "std")]
pub use serialport;
