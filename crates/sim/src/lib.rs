//! # hapbrake-sim
//!
//! Simulator for brake-based haptic devices (being written): arm dynamics, stick–slip
//! brakes, a human hand, the paper's scenarios and metrics.

pub mod params;

pub use params::{ArmParams, BrakeParams, HandParams, SensorParams, SimParams};
