//! `[serial]`: the board-protocol driver's settings (`--backend serial:PATH`).
//!
//! The schema is hapbrake-hw's own type, [`hapbrake_hw::serial::SerialConfig`] (its
//! `serde` feature): every key optional with the driver's default, all of them printed in
//! the effective configuration, the ranges and the blind bound owned by it
//! (`SerialConfig::validate`, and `SerialConfig::check_timing` against the loop period).

/// `[serial]`.
pub type SerialSection = hapbrake_hw::serial::SerialConfig;
