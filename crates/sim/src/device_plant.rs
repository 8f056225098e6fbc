//! The lockstep plant of any device (issue 19): the simulated device of
//! [`crate::device_sim`] without its controller, stepped one control period (1 ms) per
//! call with the brake torques someone else commands — the emulator's board of m brakes
//! (`hapbrake emulate --device FILE`, docs/emulator.md).
//!
//! One [`LockstepPlant::step`] is one tick of [`DeviceSim::run`]'s plant: each brake's
//! capacity is commanded to `|τ_i|` (clamped to `[0, limit]`), then [`crate::device_sim::SUBSTEPS`] physics
//! steps of the same code ([`crate::device_sim`]'s `PlantState::tick`) move the body under
//! the hand and the brakes' exact stick–slip; then every brake's encoder is read (floor
//! to a count) with the hand torque on its shaft. The hand is the class scenario's
//! (`device_population::plant`): it follows its reference into and along the class's
//! wall — a wall the plant does not have (the host's controller renders it with the
//! brakes) — and holds there.

use crate::body::Body;
use crate::device_sim::{BrakeSpec, DeviceSim, PlantState, Reference, TaskHand};
use crate::mechanism::Mechanism;

/// What the device's sensors read after a step.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantReadings {
    /// Encoder count of each brake shaft (floor of the shaft angle over its resolution).
    pub counts: Vec<i64>,
    /// The hand torque on each brake shaft, N·m (N for a linear brake).
    pub hand_torque: Vec<f64>,
    /// The hand's force at the handle in task space, task units (N; N·m for a knob), of
    /// the last physics step.
    pub hand_force: Vec<f64>,
    /// Plant time, s (one [`crate::device_sim::PERIOD_S`] per step).
    pub time_s: f64,
}

/// A simulated device stepped in lockstep, whatever its number of brakes.
pub trait LockstepPlant: Send {
    /// Its brakes (limits, resolutions).
    fn brakes(&self) -> &[BrakeSpec];
    /// What the sensors read now (before any step: at rest at the start).
    fn readings(&self) -> PlantReadings;
    /// Hold each brake at `|torques[i]|` (N·m or N; missing values: 0) for one period;
    /// `Err` names a fault of the body (a singular mass matrix), the state then unchanged
    /// from before the fault's step.
    fn step(&mut self, torques: &[f64]) -> Result<PlantReadings, &'static str>;
}

/// [`LockstepPlant`] of a body `B` with mechanism `Mc`, `N` DOF and `M` brakes.
#[derive(Clone, Debug)]
pub struct DevicePlant<B, Mc, const N: usize, const M: usize> {
    body: B,
    mechanism: Mc,
    brakes: [BrakeSpec; M],
    hand: TaskHand,
    reference: Reference<N>,
    transmission: [[f64; N]; M],
    state: PlantState<N, M>,
    brake_work_j: f64,
    max_step_work_j: f64,
}

impl<B: Body<N> + Clone, Mc: Mechanism<N, M> + Clone, const N: usize, const M: usize>
    DevicePlant<B, Mc, N, M>
{
    /// The plant of `sim` (its body, mechanism, brakes, hand and reference; not its
    /// controller), at rest at `sim.q0`.
    pub fn new<K, E>(sim: &DeviceSim<'_, K, B, Mc, E, N, M>) -> Self {
        DevicePlant {
            body: sim.body.clone(),
            mechanism: sim.mechanism.clone(),
            brakes: sim.brakes,
            hand: sim.hand,
            reference: sim.reference,
            transmission: sim.mechanism.transmission(),
            state: PlantState::new(&sim.brakes, sim.q0),
            brake_work_j: 0.0,
            max_step_work_j: 0.0,
        }
    }

    /// The brakes' total work so far, J (≤ 0), and their largest in one physics step.
    pub fn brake_work_j(&self) -> (f64, f64) {
        (self.brake_work_j, self.max_step_work_j)
    }
}

impl<B, Mc, const N: usize, const M: usize> LockstepPlant for DevicePlant<B, Mc, N, M>
where
    B: Body<N> + Clone + Send,
    Mc: Mechanism<N, M> + Clone + Send,
{
    fn brakes(&self) -> &[BrakeSpec] {
        &self.brakes
    }

    fn readings(&self) -> PlantReadings {
        let a = &self.transmission;
        let shafts: [f64; M] = core::array::from_fn(|i| {
            a.get(i).map_or(0.0, |row| {
                row.iter().zip(&self.state.q).map(|(x, y)| x * y).sum()
            })
        });
        PlantReadings {
            counts: shafts
                .iter()
                .zip(&self.brakes)
                .map(|(s, b)| (s / b.resolution).floor() as i64)
                .collect(),
            hand_torque: self
                .state
                .hand_torque(&self.mechanism, &self.transmission)
                .to_vec(),
            hand_force: self.state.force.to_vec(),
            time_s: self.state.t,
        }
    }

    fn step(&mut self, torques: &[f64]) -> Result<PlantReadings, &'static str> {
        let cmd: [f64; M] = core::array::from_fn(|i| {
            let lim = self.brakes.get(i).map_or(0.0, |b| b.limit);
            let t = torques.get(i).copied().unwrap_or(0.0).abs();
            if t.is_finite() {
                t.min(lim)
            } else {
                0.0
            }
        });
        let before = self.state.clone();
        if let Err(e) = self.state.tick(
            &self.body,
            &self.mechanism,
            &self.hand,
            &self.reference,
            &self.transmission,
            &cmd,
            &mut self.max_step_work_j,
            &mut self.brake_work_j,
        ) {
            self.state = before;
            return Err(e);
        }
        Ok(self.readings())
    }
}
