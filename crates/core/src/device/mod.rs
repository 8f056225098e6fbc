//! The read → step → write interface between a controller and a device.
//!
//! [`Sensors`] is what a device measures in one control tick, [`BrakeCommand`] is what
//! the controller asks of the brakes, and [`Device`] is the small trait that the
//! simulator, the serial and CAN drivers and a firmware's HAL all implement. The trait
//! follows embedded-hal: one associated error type whose [`DeviceError::kind`] lets
//! generic code react without knowing the driver, and a blanket impl for `&mut D`.
//!
//! A device has a lifecycle (copper-rs / ros2_control): `configure` → `activate` →
//! (`read` → `write`)* → `deactivate`. Only an active device may brake; `deactivate`
//! must leave the brakes released whatever state the device is in.
//!
//! Every type is generic over the device's shape ([`crate::shape`]): `Sensors<S>` and
//! `Device<S>` over the [`Shape`] (the paper's [`Planar`] by default, so `Sensors` and
//! `Device` alone are today's 2-DOF / 2-brake types), `BrakeCommand<J>` over the per-brake
//! vector. [`DeviceInfo`] describes any count of brakes up to [`MAX_BRAKES`] (its arrays
//! are that long; the entries past [`DeviceInfo::brakes`] are zero).
//!
//! What a device is — kinematics, brakes, encoders, sensors — is its [`DeviceModel`]
//! ([`model`]).

pub mod delta_e_nd;
pub mod model;

pub use model::DeviceModel;

use crate::shape::{Planar, Shape};
use crate::vector::Vector;
use crate::Real;
use glam::Vec2;

/// Number of joints (brakes) of the paper's planar devices ([`Planar`]).
pub const JOINTS: usize = 2;

/// The most brakes a device may report ([`DeviceInfo`]): the board protocol's limit (8).
/// Core's shapes drive up to 4 ([`crate::shape::Dims`]); a device of more is refused by
/// the configuration check, with its count.
pub const MAX_BRAKES: usize = 8;

/// One tick's measurements.
///
/// Angles are at the **brake shafts** (where encoders and brakes are), in rad;
/// velocities in rad/s. Forces in N, torques in N·m.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Sensors<S: Shape = Planar> {
    /// Device timestamp of the sample, µs (the device's own clock, unwrapped; 0 if
    /// unknown). It must never decrease: a clock that runs backwards makes every velocity
    /// derived from it meaningless, and the plausibility checks reject it
    /// ([`crate::plausibility::Implausible::TimeBackwards`]).
    pub timestamp_us: u64,
    /// Brake-shaft angles, rad (m for a linear brake).
    pub q: S::Joint,
    /// Brake-shaft angular velocities, rad/s (from the encoder, differenced or filtered).
    pub qdot: S::Joint,
    /// External (hand) torque acting on each brake shaft, N·m, if a force/torque sensor is
    /// fitted. Only its sign is used by the passive constraint in stick (eq. 1b).
    pub hand_torque: Option<S::Joint>,
    /// Hand force at the handle in task space, N, if a force sensor is fitted (used by the
    /// direct controller, eq. 10).
    pub hand_force: Option<S::Task>,
}

/// The brake torques the controller asks for, one per brake shaft, N·m.
///
/// The sign is the direction in which the torque acts on the shaft; a brake can only
/// produce a torque opposing the shaft's motion (or, in stick, the hand torque), so
/// amplifiers that set only a magnitude use [`BrakeCommand::magnitude`].
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct BrakeCommand<J: Vector = Vec2> {
    /// Signed brake torque per shaft, N·m.
    pub torque: J,
    /// Whether the brakes may be energised at all. `false` means released.
    pub enable: bool,
}

impl<J: Vector> BrakeCommand<J> {
    /// The safe state: every brake released (zero torque, disabled).
    pub const RELEASE: BrakeCommand<J> = BrakeCommand {
        torque: J::ZERO,
        enable: false,
    };

    /// An enabled command with the given signed torques, N·m.
    pub fn new(torque: J) -> Self {
        BrakeCommand {
            torque,
            enable: true,
        }
    }

    /// Absolute torque per brake, N·m, zero when disabled: what a brake amplifier sets.
    pub fn magnitude(&self) -> J {
        if self.enable {
            self.torque.abs()
        } else {
            J::ZERO
        }
    }

    /// Whether every brake is released.
    pub fn is_release(&self) -> bool {
        !self.enable || self.torque == J::ZERO
    }
}

/// The optional sensors a device has.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SensorSet {
    /// A hand (shaft) torque sensor: [`Sensors::hand_torque`] is present on every tick.
    pub hand_torque: bool,
    /// A hand force sensor at the handle: [`Sensors::hand_force`] is present on every tick.
    pub hand_force: bool,
}

impl SensorSet {
    /// No optional sensor.
    pub const NONE: SensorSet = SensorSet {
        hand_torque: false,
        hand_force: false,
    };
}

/// What a device reports about itself at configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeviceInfo {
    /// Protocol or firmware version the device speaks.
    pub protocol_version: u16,
    /// Number of brakes (the entries of the arrays below that mean something).
    pub brakes: u8,
    /// Encoder counts per revolution of each brake shaft (per m for a linear brake; 0:
    /// not reported), brake `i` at index `i`, zero past [`DeviceInfo::brakes`].
    pub counts_per_rev: [u32; MAX_BRAKES],
    /// Maximum torque of each brake, N·m (N for a linear brake), zero past
    /// [`DeviceInfo::brakes`].
    pub torque_limit: [Real; MAX_BRAKES],
    /// The optional sensors the device declares: each must then be in every sample (a
    /// declared sensor missing from a sample is a fault, not a zero reading).
    pub sensors: SensorSet,
}

impl DeviceInfo {
    /// The per-brake arrays of a device of `brakes.len()` brakes (at most
    /// [`MAX_BRAKES`]; more are cut): `counts[i]` and `limits[i]` at index `i`, zero past
    /// them.
    pub fn per_brake(counts: &[u32], limits: &[Real]) -> ([u32; MAX_BRAKES], [Real; MAX_BRAKES]) {
        let c = core::array::from_fn(|i| counts.get(i).copied().unwrap_or(0));
        let l = core::array::from_fn(|i| limits.get(i).copied().unwrap_or(0.0));
        (c, l)
    }

    /// The counts per revolution of the [`DeviceInfo::brakes`] brakes.
    pub fn counts(&self) -> &[u32] {
        self.counts_per_rev
            .get(..usize::from(self.brakes))
            .unwrap_or(&self.counts_per_rev)
    }

    /// The torque limits of the [`DeviceInfo::brakes`] brakes, N·m.
    pub fn limits(&self) -> &[Real] {
        self.torque_limit
            .get(..usize::from(self.brakes))
            .unwrap_or(&self.torque_limit)
    }
}

/// The category of a device error, so that generic code can react to it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// No answer in time.
    Timeout,
    /// The link is gone (port closed, cable out, interface down).
    Disconnected,
    /// Bytes arrived that do not form a valid message (CRC, framing, sequence).
    Protocol,
    /// The device reports a fault of its own (amplifier fault, CiA 402 Fault, EMCY).
    DeviceFault,
    /// The device speaks another protocol version or has another shape.
    Incompatible,
    /// The device is not the one the configuration describes (a board's brake count, a
    /// bus's drives): a configuration error, found when the device is configured; the
    /// run ends before activation as a device that does not match the configuration
    /// (exit 2).
    Mismatch,
    /// A sensor value is stale or implausible.
    Sensor,
    /// A wait of the driver was cut short because the run is being stopped (SIGINT,
    /// SIGTERM): not a fault of the device.
    Interrupted,
    /// Anything else.
    Other,
}

/// An error from a [`Device`].
pub trait DeviceError: core::fmt::Debug {
    /// The category of this error.
    fn kind(&self) -> ErrorKind;
}

impl DeviceError for core::convert::Infallible {
    fn kind(&self) -> ErrorKind {
        match *self {}
    }
}

/// A brake-based haptic device: something that can be read and braked once per tick, of
/// shape `S` (the paper's [`Planar`] unless named).
pub trait Device<S: Shape = Planar> {
    /// The driver's error type.
    type Error: DeviceError;

    /// Check the device and learn its shape. Called once before [`Device::activate`].
    fn configure(&mut self) -> Result<DeviceInfo, Self::Error>;

    /// Bring the device into the state in which it accepts brake commands.
    fn activate(&mut self) -> Result<(), Self::Error>;

    /// Read one tick's measurements. May block until the tick's sample is there.
    fn read(&mut self) -> Result<Sensors<S>, Self::Error>;

    /// Send one tick's brake command.
    fn write(&mut self, command: &BrakeCommand<S::Joint>) -> Result<(), Self::Error>;

    /// Release the brakes and leave the active state. Must be safe to call in any state
    /// and more than once.
    fn deactivate(&mut self) -> Result<(), Self::Error>;
}

impl<S: Shape, D: Device<S> + ?Sized> Device<S> for &mut D {
    type Error = D::Error;
    fn configure(&mut self) -> Result<DeviceInfo, Self::Error> {
        (**self).configure()
    }
    fn activate(&mut self) -> Result<(), Self::Error> {
        (**self).activate()
    }
    fn read(&mut self) -> Result<Sensors<S>, Self::Error> {
        (**self).read()
    }
    fn write(&mut self, command: &BrakeCommand<S::Joint>) -> Result<(), Self::Error> {
        (**self).write(command)
    }
    fn deactivate(&mut self) -> Result<(), Self::Error> {
        (**self).deactivate()
    }
}
