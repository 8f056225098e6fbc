//! # hapbrake-sim
//!
//! Simulator for brake-based haptic devices: arm dynamics, stick–slip brakes, a human
//! hand, the paper's scenarios and metrics.

pub mod arm;
pub mod brake;
pub mod hand;
pub mod params;
pub mod scenario;
pub mod sim;

pub use params::{ArmParams, BrakeParams, HandParams, SensorParams, SimParams};
pub use scenario::{
    Metrics, Record, RunOutput, Scenario, ScenarioName, PRESET_DELTA_E_ND, PRESET_VELOCITY_DEADBAND,
};
pub use sim::{DeviceModel, SimDevice, SimError, Simulator, Truth};
