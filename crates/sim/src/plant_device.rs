//! [`PlantDevice`]: a described device's simulated plant ([`LockstepPlant`]) as core's
//! [`Device`] of its shape, so that `hapbrake run --device FILE --backend sim` drives it
//! with the real-time loop exactly as it drives hardware: each `write` holds the brakes
//! one period and steps the plant, the next `read` returns the encoders and the shaft
//! torque sensors after that step (lock-step: the device's time is the loop's ticks).
//!
//! The sensors are those `hapbrake evaluate --device`'s closed loop gives its controller
//! ([`crate::device_sim::DeviceSim::run`]), computed the same way, so that the loop's run
//! of a member is that closed loop's, tick for tick: quantised encoders (floor of the
//! shaft angle over its resolution), the velocity the difference of two readings over
//! the period (in f64, then rounded), a hand-torque sensor on each brake shaft and the
//! hand's force at the handle, the timestamp one period per tick. A plant step that fails
//! (a singular mass matrix) is [`SimError::Diverged`]: the loop releases and stops.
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
    prev_meas: Option<[f64; 4]>,
    ticks: u64,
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
            prev_meas: None,
            ticks: 0,
            active: false,
            _shape: PhantomData,
        })
    }

    /// The encoder readings, rad (m): counts × resolution.
    fn measured(&self) -> [f64; 4] {
        let b = self.plant.brakes();
        core::array::from_fn(|i| {
            let counts = self.readings.counts.get(i).copied().unwrap_or(0);
            let res = b.get(i).map_or(0.0, |b| b.resolution);
            counts as f64 * res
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

    /// The brakes' limits and encoder counts (the hand sensors are not declared: they
    /// are in every sample).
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
        self.prev_meas = None;
        Ok(())
    }

    fn read(&mut self) -> Result<Sensors<S>, SimError> {
        if !self.active {
            return Err(SimError::NotActive);
        }
        let meas = self.measured();
        let vel: [f64; 4] = match self.prev_meas {
            Some(p) => core::array::from_fn(|i| {
                meas.get(i)
                    .zip(p.get(i))
                    .map_or(0.0, |(m, q)| (m - q) / PERIOD_S)
            }),
            None => [0.0; 4],
        };
        self.prev_meas = Some(meas);
        let at = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(0.0) as Real;
        let r = &self.readings;
        let s = Sensors {
            timestamp_us: self.ticks.saturating_mul(1000),
            q: S::Joint::from_fn(|i| at(&meas, i)),
            qdot: S::Joint::from_fn(|i| at(&vel, i)),
            hand_torque: Some(S::Joint::from_fn(|i| at(&r.hand_torque, i))),
            hand_force: Some(S::Task::from_fn(|i| at(&r.hand_force, i))),
        };
        self.ticks = self.ticks.saturating_add(1);
        Ok(s)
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
