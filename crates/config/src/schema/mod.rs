//! The schema: one serde type per section of a configuration, each owning the range
//! checks of its keys (`validate() -> Result<(), Invalid>`).
//!
//! | table | type | owner |
//! |---|---|---|
//! | `[kinematics]` | [`KinematicsSection`] (tagged by `type`) | here |
//! | `[brakes]` | [`BrakesSection`] | here |
//! | `[encoders]` | [`EncodersSection`] | here |
//! | `[sensors]` | [`SensorsSection`] | here |
//! | `[environment]` | [`EnvironmentSection`] (tagged by `type`) | here |
//! | `[scene]` | [`SceneSection`] (its `[[scene.shape]]` tables by `kind`; `environment.type = "scene"` only) | here |
//! | `[controller]` | [`ControllerSection`] | here |
//! | `[loop]` | [`LoopConfig`] (optional: `run` needs it), building hapbrake-rt's loop parameters | here |
//! | `[serial]` | [`SerialKeys`], serde's remote derive of hapbrake-hw's `SerialConfig` (every key optional) | here (the values and their checks: hapbrake-hw) |
//! | `[canopen]` | [`CanopenKeys`] and [`DriveKeys`], remote derives of hapbrake-hw's `CanopenConfig` and `DriveOptions` (every key optional) | here (the values and their checks: hapbrake-hw) |
//! | `[sim]` | [`SimParams`] (every key optional), which hapbrake-sim builds its models from | here |
//! | a device description's `[kinematics]`, `[[brake]]` | [`DeviceFile`] (`evaluate --device`; its own document) | here |
//! | `[ve]` | [`VeKeys`], serde's remote derive of hapbrake-ve's `VeConfig` (every key optional; `run --ve`) | here (the values and their checks: hapbrake-ve) |
//!
//! Every table's schema is here. A section's *values* may be a runtime type of the crate
//! it configures (`[serial]`, `[canopen]`: the drivers' settings; `[ve]`: the VE link's),
//! which that crate checks again whoever built them: the schema is then serde's remote
//! derive of that type ([`SerialKeys`] says why), the type's `validate` returns
//! [`Invalid`](hapbrake_core::Invalid) with dotted keys from the top of the file, and the
//! resolve stage calls it. The configured type has no serde and its crate does not know
//! this one.
//!
//! Tagged sections (`type = …`) are read by [`tagged`], so that an error inside them
//! still names its key; the names of the types are core's enums. The schema depends on
//! no other stage.

mod brakes;
mod canopen;
mod check;
mod controller;
mod device;
mod encoders;
mod environment;
mod kinematics;
mod realtime;
mod scene;
mod sensors;
mod serial;
mod sim;
pub mod tagged;
mod ve;

pub use brakes::BrakesSection;
pub use canopen::{CanopenKeys, DriveKeys, EmcyModeKeys, EncoderKeys, UnitsKeys};
pub use controller::{ControllerSection, DeltaEnd};
pub use device::{
    BrakeTable, DeviceFile, DeviceKinematics, DeviceModel, LinearKeys, RedundantKeys, RotaryKeys,
    SpatialKeys, WorkspaceTable, DEVICE_DESCRIPTIONS, DEVICE_NAMES,
};
pub use encoders::EncodersSection;
pub use environment::{CircleKeys, EnvironmentSection, FreeKeys, PlaneKeys};
pub use kinematics::{CoupledTendonKeys, KinematicsSection, TwoLinkKeys};
pub use realtime::{GuardMode, LoopConfig};
pub use scene::{keys_of, MotionTable, SceneSection, SceneSpace, ShapeError, ShapeTable};
pub use sensors::SensorsSection;
pub use serial::SerialKeys;
pub use sim::{ArmParams, BrakeParams, HandModel, HandParams, SensorParams, SimParams};
pub use ve::{OnTimeoutKeys, TransportKeys, VeKeys};

use hapbrake_core::{EnvironmentType, KinematicsType};
use hapbrake_hw::driver::canopen::CanopenConfig;
use hapbrake_hw::driver::serial::SerialConfig;
use hapbrake_ve::VeConfig;
use serde::{Deserialize, Serialize};

/// A whole configuration (a device description and how to run it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// `[kinematics]`.
    pub kinematics: KinematicsSection,
    /// `[brakes]`.
    pub brakes: BrakesSection,
    /// `[encoders]`.
    pub encoders: EncodersSection,
    /// `[sensors]`.
    pub sensors: SensorsSection,
    /// `[environment]`.
    pub environment: EnvironmentSection,
    /// `[scene]` (with `environment.type = "scene"` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene: Option<SceneSection>,
    /// `[controller]`.
    pub controller: ControllerSection,
    /// `[loop]` (required by `hapbrake run` only).
    #[serde(rename = "loop", default, skip_serializing_if = "Option::is_none")]
    pub rt: Option<LoopConfig>,
    /// `[serial]` (every key optional; the schema [`SerialKeys`]).
    #[serde(default, with = "SerialKeys")]
    pub serial: SerialConfig,
    /// `[canopen]` (every key optional; the schema [`CanopenKeys`]).
    #[serde(default, with = "CanopenKeys")]
    pub canopen: CanopenConfig,
    /// `[sim]` (every key optional).
    #[serde(default)]
    pub sim: SimParams,
    /// `[ve]` (every key optional; the schema [`VeKeys`]): the VE process's link
    /// (`hapbrake run --ve`).
    #[serde(default, with = "VeKeys")]
    pub ve: VeConfig,
}

/// Every table of the schema. serde would read a struct from an array too (`sim.hand =
/// [1, 2]` setting the first two keys in order); a value where one of these tables belongs
/// is refused instead.
pub const TABLES: [&str; 24] = [
    "kinematics",
    "brakes",
    "encoders",
    "sensors",
    "environment",
    "scene",
    "controller",
    "loop",
    "serial",
    "canopen",
    "canopen.drive1",
    "canopen.drive2",
    "canopen.drive3",
    "canopen.drive4",
    "canopen.drive5",
    "canopen.drive6",
    "canopen.drive7",
    "canopen.drive8",
    "sim",
    "sim.arm",
    "sim.brake",
    "sim.sensor",
    "sim.hand",
    "ve",
];

/// The tables whose `type` key chooses their keys.
pub const TAGGED_TABLES: [&str; 2] = ["kinematics", "environment"];

/// The keys the type named `type_name` of the tagged table `table` accepts (besides
/// `type`), or `None` when `table` is not tagged or the name is unknown.
pub fn tagged_keys(table: &str, type_name: &str) -> Option<&'static [&'static str]> {
    match table {
        "kinematics" => type_name
            .parse::<KinematicsType>()
            .ok()
            .map(KinematicsSection::keys),
        "environment" => type_name
            .parse::<EnvironmentType>()
            .ok()
            .map(EnvironmentSection::keys),
        _ => None,
    }
}
