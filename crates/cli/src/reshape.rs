//! [`Reshape`]: a [`Device`] of one shape seen as a device of another shape with the same
//! brake and task counts.
//!
//! `hapbrake run --device FILE` drives the loop of the description's shape `K::Shape`,
//! which its visitor only knows generically; the CANopen master implements `Device` for
//! the concrete shape of each drive count (`Knob` for 1 drive, `Planar` for 2, `Spatial`
//! for 3, `Planar4` for 4). The run matches the brake count at run time and wraps the
//! master of that count in a `Reshape` to the description's shape: the two shapes are
//! then the same type (the shipped descriptions), and each per-brake and per-axis value
//! is copied component by component (`Vector::from_fn` / `get`): the identity. The
//! counts are checked at construction, so no component is dropped or invented.

use std::marker::PhantomData;

use hapbrake_core::shape::Shape;
use hapbrake_core::{BrakeCommand, Device, DeviceInfo, Sensors, Vector};

use crate::hints::{Link, LinkFacts};

/// `D`, a `Device<S1>`, as a `Device<S2>` (see the module docs).
#[derive(Debug)]
pub struct Reshape<D, S1: Shape, S2: Shape> {
    dev: D,
    shapes: PhantomData<(S1, S2)>,
}

/// Copy a vector of one type into another of the same length, component by component.
fn copy<A: Vector, B: Vector>(a: A) -> B {
    B::from_fn(|i| a.get(i))
}

impl<D, S1: Shape, S2: Shape> Reshape<D, S1, S2> {
    /// Whether `S1` and `S2` have the same brakes (m) and task axes (n); the error says
    /// which differ.
    pub fn compatible() -> Result<(), String> {
        if S1::BRAKES == S2::BRAKES && S1::DOF == S2::DOF {
            Ok(())
        } else {
            Err(format!(
                "a device of {} brake(s) and {} task axis/axes is driven as one of {} brake(s) and {} axis/axes",
                S2::BRAKES,
                S2::DOF,
                S1::BRAKES,
                S1::DOF
            ))
        }
    }

    /// `dev` as a device of shape `S2`, or [`Self::compatible`]'s error.
    pub fn new(dev: D) -> Result<Self, String> {
        Self::compatible()?;
        Ok(Reshape {
            dev,
            shapes: PhantomData,
        })
    }

    /// The device inside.
    pub fn inner_mut(&mut self) -> &mut D {
        &mut self.dev
    }
}

impl<D: Device<S1>, S1: Shape, S2: Shape> Device<S2> for Reshape<D, S1, S2> {
    type Error = D::Error;

    fn configure(&mut self) -> Result<DeviceInfo, Self::Error> {
        self.dev.configure()
    }

    fn activate(&mut self) -> Result<(), Self::Error> {
        self.dev.activate()
    }

    fn read(&mut self) -> Result<Sensors<S2>, Self::Error> {
        let s = self.dev.read()?;
        Ok(Sensors {
            timestamp_us: s.timestamp_us,
            q: copy(s.q),
            qdot: copy(s.qdot),
            hand_torque: s.hand_torque.map(copy),
            hand_force: s.hand_force.map(copy),
        })
    }

    fn write(&mut self, command: &BrakeCommand<S2::Joint>) -> Result<(), Self::Error> {
        self.dev.write(&BrakeCommand {
            torque: copy(command.torque),
            enable: command.enable,
        })
    }

    fn deactivate(&mut self) -> Result<(), Self::Error> {
        self.dev.deactivate()
    }
}

impl<D: Link, S1: Shape, S2: Shape> Link for Reshape<D, S1, S2> {
    fn link_facts(&self) -> LinkFacts {
        self.dev.link_facts()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hapbrake_core::shape::{Knob, Planar, Planar4, Spatial};

    /// A device of shape `S` that records the last command and reads back fixed values.
    #[derive(Default)]
    struct Fixed<S: Shape> {
        last: Option<BrakeCommand<S::Joint>>,
    }

    impl<S: Shape> Device<S> for Fixed<S> {
        type Error = hapbrake_sim::SimError;
        fn configure(&mut self) -> Result<DeviceInfo, Self::Error> {
            let (counts_per_rev, torque_limit) = DeviceInfo::per_brake(&[], &[]);
            Ok(DeviceInfo {
                protocol_version: 0,
                brakes: S::BRAKES as u8,
                counts_per_rev,
                torque_limit,
                sensors: hapbrake_core::SensorSet::NONE,
            })
        }
        fn activate(&mut self) -> Result<(), Self::Error> {
            Ok(())
        }
        fn read(&mut self) -> Result<Sensors<S>, Self::Error> {
            Ok(Sensors {
                timestamp_us: 7,
                q: S::Joint::from_fn(|i| i as f32 + 0.5),
                qdot: S::Joint::from_fn(|i| -(i as f32)),
                hand_torque: None,
                hand_force: Some(S::Task::from_fn(|i| 10.0 + i as f32)),
            })
        }
        fn write(&mut self, c: &BrakeCommand<S::Joint>) -> Result<(), Self::Error> {
            self.last = Some(*c);
            Ok(())
        }
        fn deactivate(&mut self) -> Result<(), Self::Error> {
            Ok(())
        }
    }

    #[test]
    fn the_same_counts_copy_every_component_and_others_are_refused() {
        let mut r = Reshape::<_, Spatial, Spatial>::new(Fixed::<Spatial>::default()).unwrap();
        let s = Device::<Spatial>::read(&mut r).unwrap();
        assert_eq!(s.timestamp_us, 7);
        for i in 0..3 {
            assert_eq!(s.q.get(i), i as f32 + 0.5);
            assert_eq!(s.qdot.get(i), -(i as f32));
            assert_eq!(s.hand_force.map(|f| f.get(i)), Some(10.0 + i as f32));
        }
        let torque = <Spatial as Shape>::Joint::from_fn(|i| 0.1 * (i as f32 + 1.0));
        Device::<Spatial>::write(
            &mut r,
            &BrakeCommand {
                torque,
                enable: true,
            },
        )
        .unwrap();
        let last = r.inner_mut().last.unwrap();
        assert!(last.enable);
        assert_eq!(last.torque, torque);
        assert!(Reshape::<(), Knob, Knob>::compatible().is_ok());
        assert!(Reshape::<(), Planar, Planar>::compatible().is_ok());
        // a 2-brake device that is not planar, a knob as an arm: refused, naming counts
        let e = Reshape::<(), Planar, Planar4>::compatible().unwrap_err();
        assert!(e.contains("4 brake(s)") && e.contains("2 brake(s)"), "{e}");
        assert!(Reshape::<_, Knob, Spatial>::new(Fixed::<Knob>::default()).is_err());
    }
}
