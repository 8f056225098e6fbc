//! [`PlantDevice`]: a described device's simulated plant ([`LockstepPlant`]) as core's
//! [`Device`] of its shape, so that `hapbrake run --device FILE --backend sim` drives it
//! with the real-time loop exactly as it drives hardware: each `write` holds the brakes
//! one period and steps the plant, the next `read` returns the encoders and the shaft
//! torque sensors after that step (lock-step: the device's time is the loop's ticks).
//!
//! The plant's sensors are quantised encoders (floor of the shaft angle over its
//! resolution) and a hand-torque sensor on each brake shaft; no handle force sensor, so
//! the direct controller (which needs one) reports `MissingHandForce` here. The encoder
//! velocity is the difference of two readings over the period, as hardware's. A plant
//! step that fails (a singular mass matrix) is [`SimError::Diverged`]: the loop releases
//! and stops.
//!
//! The plant's readings are `Vec`s ([`PlantReadings`]): one allocation per tick in the
//! simulated device, never in the controller or the loop.

use core::marker::PhantomData;

use hapbrake_core::shape::Shape;
use hapbrake_core::{BrakeCommand, Device, DeviceInfo, Real, SensorSet, Sensors, Vector};

use crate::device_plant::{LockstepPlant, PlantReadings};
use crate::device_sim::PERIOD_S;
use crate::SimError;

/// A [`LockstepPlant`] as a [`Device`] of shape `S` (its brake count must be
/// `S::BRAKES`: [`PlantDevice::new`] checks it).
pub struct PlantDevice<S: Shape> {
    plant: Box<dyn LockstepPlant>,
    counts_per_unit: Vec<u32>,
    readings: PlantReadings,
    prev_q: Option<S::Joint>,
    active: bool,
    _shape: PhantomData<S>,
}

impl<S: Shape> PlantDevice<S> {
    /// The device of `plant`, whose encoders have `counts_per_unit` counts per revolution
    /// (per m of a linear brake: the description's `counts_per_unit`, which it reports);
    /// `Err` when its brake count is not the shape's.
    pub fn new(plant: Box<dyn LockstepPlant>, counts_per_unit: Vec<u32>) -> Result<Self, SimError> {
        if plant.brakes().len() != S::BRAKES || counts_per_unit.len() != S::BRAKES {
            return Err(SimError::InvalidParameter(format!(
                "the plant has {} brakes, the controller's shape {}",
                plant.brakes().len(),
                S::BRAKES
            )));
        }
        let readings = plant.readings();
        Ok(PlantDevice {
            plant,
            counts_per_unit,
            readings,
            prev_q: None,
            active: false,
            _shape: PhantomData,
        })
    }

    fn angles(&self) -> S::Joint {
        let b = self.plant.brakes();
        S::Joint::from_fn(|i| {
            let counts = self.readings.counts.get(i).copied().unwrap_or(0);
            let res = b.get(i).map_or(0.0, |b| b.resolution);
            (counts as f64 * res) as Real
        })
    }
}

impl<S: Shape> core::fmt::Debug for PlantDevice<S> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("PlantDevice")
            .field("brakes", &self.plant.brakes().len())
            .field("time_s", &self.readings.time_s)
            .finish()
    }
}

impl<S: Shape> Device<S> for PlantDevice<S> {
    type Error = SimError;

    /// The brakes' limits and encoder counts, no hand force sensor (the shaft torque
    /// sensors are not declared: the torque is always there).
    fn configure(&mut self) -> Result<DeviceInfo, SimError> {
        let b = self.plant.brakes();
        let limits: Vec<Real> = b.iter().map(|b| b.limit as Real).collect();
        let (counts_per_rev, torque_limit) = DeviceInfo::per_brake(&self.counts_per_unit, &limits);
        Ok(DeviceInfo {
            protocol_version: 0,
            brakes: u8::try_from(b.len()).unwrap_or(u8::MAX),
            counts_per_rev,
            torque_limit,
            sensors: SensorSet::NONE,
        })
    }

    fn activate(&mut self) -> Result<(), SimError> {
        self.active = true;
        self.prev_q = None;
        Ok(())
    }

    fn read(&mut self) -> Result<Sensors<S>, SimError> {
        if !self.active {
            return Err(SimError::NotActive);
        }
        let q = self.angles();
        let qdot = match self.prev_q {
            Some(p) => S::Joint::from_fn(|i| (q.get(i) - p.get(i)) / PERIOD_S as Real),
            None => S::Joint::ZERO,
        };
        self.prev_q = Some(q);
        let ht = &self.readings.hand_torque;
        Ok(Sensors {
            timestamp_us: (self.readings.time_s * 1e6).round() as u64,
            q,
            qdot,
            hand_torque: Some(S::Joint::from_fn(|i| {
                ht.get(i).copied().unwrap_or(0.0) as Real
            })),
            hand_force: None,
        })
    }

    fn write(&mut self, command: &BrakeCommand<S::Joint>) -> Result<(), SimError> {
        if !self.active {
            return Err(SimError::NotActive);
        }
        let m = command.magnitude();
        let torques: [f64; 4] = core::array::from_fn(|i| f64::from(m.get(i)));
        let n = S::BRAKES.min(4);
        match self.plant.step(torques.get(..n).unwrap_or(&torques)) {
            Ok(r) => {
                self.readings = r;
                Ok(())
            }
            Err(_) => Err(SimError::Diverged {
                t_s: self.readings.time_s,
            }),
        }
    }

    fn deactivate(&mut self) -> Result<(), SimError> {
        self.active = false;
        Ok(())
    }
}
