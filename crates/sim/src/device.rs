//! [`SimDevice`]: the [`Simulator`] behind core's [`Device`] trait, for the real-time
//! loop's `--backend sim`, with the simulator's columns of each tick's log row
//! ([`SimDevice::tick_columns`]).

use hapbrake_core::{BrakeCommand, Device, DeviceInfo, Sensors};
use hapbrake_record::SimColumns;

use crate::error::SimError;
use crate::hand::Surface;
use crate::sim::Simulator;

/// The simulator behind the [`Device`] trait, for the real-time loop's `--backend sim`:
/// the same device, in the same order, as a scenario's closed loop
/// ([`crate::scenario::Scenario::run`]).
///
/// `read` returns the measurement at the current simulated time (the initial one after
/// `activate`); the first `write` after a `read` applies its command for one control
/// period — the physics advances by T — exactly as a scenario's `step(command)` does
/// after the controller's tick. A `write` with no `read` before it (the release the loop
/// and the session write when a run ends) changes nothing: the simulated world does not
/// move between ticks, whatever the wall clock does. So `read → step → write` for `N`
/// ticks simulates `N` periods, and tick `k`'s sample is taken at `k·T`.
///
/// After each advancing `write`, [`SimDevice::tick_columns`] gives the simulator's columns
/// of that tick's log row (the true state, the torques acting, the hand), which a
/// scenario's log has too. Only an active device accepts commands: `read`/`write` before
/// `activate` or after `deactivate` are [`SimError::NotActive`].
#[derive(Clone, Debug)]
pub struct SimDevice {
    sim: Simulator,
    surface: Option<Surface>,
    configured: bool,
    active: bool,
    /// A `read` since the last advance: the next `write` advances.
    sampled: bool,
    /// Ticks simulated (advancing writes).
    ticks: u64,
    /// The columns of the last advancing write's tick (`None` after a `read`).
    columns: Option<SimColumns>,
}

impl SimDevice {
    /// Wrap a simulator.
    pub fn new(sim: Simulator) -> SimDevice {
        SimDevice {
            surface: sim.person().map(|p| p.hand.surface),
            sim,
            configured: false,
            active: false,
            sampled: false,
            ticks: 0,
            columns: None,
        }
    }

    /// The simulator (its truth, parameters, …).
    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    /// The simulator's columns of the tick whose command the last `write` applied
    /// ([`Truth::log_columns`](crate::Truth::log_columns)); `None` before the first tick, after a `read`,
    /// and when that `write` failed or did not advance.
    pub fn tick_columns(&self) -> Option<SimColumns> {
        self.columns
    }
}

impl Device for SimDevice {
    type Error = SimError;

    fn configure(&mut self) -> Result<DeviceInfo, SimError> {
        self.configured = true;
        let m = self.sim.model();
        let (counts_per_rev, torque_limit) = DeviceInfo::per_brake(
            &m.counts_per_rev,
            &[m.torque_limit_n_m[0] as f32, m.torque_limit_n_m[1] as f32],
        );
        Ok(DeviceInfo {
            protocol_version: 1,
            brakes: 2,
            counts_per_rev,
            torque_limit,
            sensors: hapbrake_core::SensorSet {
                hand_torque: m.hand_torque_sensor,
                hand_force: m.hand_force_sensor,
            },
        })
    }

    fn activate(&mut self) -> Result<(), SimError> {
        if !self.configured {
            return Err(SimError::NotActive);
        }
        self.active = true;
        Ok(())
    }

    fn read(&mut self) -> Result<Sensors, SimError> {
        if !self.active {
            return Err(SimError::NotActive);
        }
        self.sampled = true;
        self.columns = None;
        Ok(self.sim.sensors())
    }

    fn write(&mut self, command: &BrakeCommand) -> Result<(), SimError> {
        if !self.active {
            return Err(SimError::NotActive);
        }
        if !self.sampled {
            return Ok(());
        }
        self.sampled = false;
        let before = *self.sim.truth();
        self.sim.step(command)?;
        let k = self.ticks;
        self.ticks = k.saturating_add(1);
        self.columns = Some(before.log_columns(
            self.sim.truth(),
            k,
            self.sim.period(),
            self.surface.as_ref(),
        ));
        Ok(())
    }

    fn deactivate(&mut self) -> Result<(), SimError> {
        self.active = false;
        self.sampled = false;
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use hapbrake_core::{AnyEnvironment, DeviceModel, PlaneWall};

    use crate::params::SimParams;

    fn sim() -> Simulator {
        Simulator::new(
            DeviceModel::PAPER,
            SimParams::default(),
            &AnyEnvironment::Plane(PlaneWall::paper()),
            0.001,
        )
        .unwrap()
    }

    #[test]
    fn device_lifecycle() {
        let mut d = SimDevice::new(sim());
        assert!(d.read().is_err());
        d.configure().unwrap();
        d.activate().unwrap();
        let s0 = d.read().unwrap();
        assert_eq!(d.tick_columns(), None);
        let x0 = d.simulator().truth().x;
        d.write(&BrakeCommand::RELEASE).unwrap();
        let c = d.tick_columns().expect("the write advanced one period");
        // the tick's sample is the state before the period; its brake work the one after
        assert_eq!((c.t, c.true_x, c.true_y), (0.0, x0.x, x0.y));
        assert_eq!(c.brake_work_j, d.simulator().truth().brake_work_j);
        // a write without a read (a run's final release) does not advance
        let t = d.simulator().truth().t_s;
        d.write(&BrakeCommand::RELEASE).unwrap();
        assert_eq!(d.simulator().truth().t_s, t);
        let s1 = d.read().unwrap();
        assert_eq!(s1.timestamp_us, 1000);
        assert_eq!(s0.timestamp_us, 0);
        assert_eq!(d.tick_columns(), None);
        d.write(&BrakeCommand::RELEASE).unwrap();
        assert_eq!(d.tick_columns().map(|c| c.t), Some(0.001));
        d.deactivate().unwrap();
        assert_eq!(d.write(&BrakeCommand::RELEASE), Err(SimError::NotActive));
    }
}
