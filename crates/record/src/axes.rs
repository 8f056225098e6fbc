//! [`AxisRecord`]: the columns a run on a device beyond the paper's shape appends to its
//! log, after every column of [`Record`](crate::Record): its third task axis (`z` …) and
//! its third and fourth brakes (`q3`, `q4`, …). A device of at most two task axes and two
//! brakes writes none of them (a knob's angle is `x`, its brake `q1`/`tau1`, and the
//! columns of the axes and brakes it does not have are empty), so the paper's logs are
//! what they were; a reader that does not know them ignores them (columns are matched by
//! name). docs/log.md, "Other devices".

use hapbrake_core::shape::Shape;
use hapbrake_core::vector::Vector;
use hapbrake_core::{Sensors, TickOutput};
use serde::{Deserialize, Serialize};

use crate::field;

/// The columns of one tick for the task axis z and brakes 3 and 4: the same quantities,
/// units and writers as [`Record`](crate::Record)'s columns of the same stem (`x` → `z`,
/// `q2` → `q3`), empty where the device has no such axis or brake.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AxisRecord {
    /// Measured handle z, m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub z: f32,
    /// Measured handle velocity z, m/s.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub vz: f32,
    /// Held F_ve z, N.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub fve_z: f32,
    /// F'_vec z, N.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub fvec_z: f32,
    /// Hand force z, N (the force sensor's; empty without one).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub fh_z: f64,
    /// Measured brake-shaft angle 3, rad (m for a linear brake).
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub q3: f32,
    /// Measured brake-shaft angle 4, rad.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub q4: f32,
    /// Measured brake-shaft velocity 3, rad/s.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub qdot3: f32,
    /// Measured brake-shaft velocity 4, rad/s.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub qdot4: f32,
    /// Brake torque written to brake 3, N·m (N for a linear brake; 0 when released).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub tau3: f64,
    /// Brake torque written to brake 4, N·m.
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub tau4: f64,
    /// τ_vec 3 (force approximation, before α and the limit), N·m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub tau_vec3: f32,
    /// τ_vec 4, N·m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub tau_vec4: f32,
    /// τ'_vec 3 = α τ_vec 3, N·m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub tau_alpha3: f32,
    /// τ'_vec 4, N·m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub tau_alpha4: f32,
    /// Commanded torque 3 (after the limit), N·m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub tau_cmd3: f32,
    /// Commanded torque 4, N·m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub tau_cmd4: f32,
}

/// The axis columns, in order (after [`COLUMNS`](crate::COLUMNS)).
pub const AXIS_COLUMNS: [&str; 17] = [
    "z",
    "vz",
    "fve_z",
    "fvec_z",
    "fh_z",
    "q3",
    "q4",
    "qdot3",
    "qdot4",
    "tau3",
    "tau4",
    "tau_vec3",
    "tau_vec4",
    "tau_alpha3",
    "tau_alpha4",
    "tau_cmd3",
    "tau_cmd4",
];

/// Component `i` of `v`, NaN past its last one (an axis or brake the device does not
/// have is unknown, never 0).
pub fn component<V: Vector>(v: V, i: usize) -> f32 {
    if i < V::DIM {
        v.get(i)
    } else {
        f32::NAN
    }
}

impl AxisRecord {
    /// Nothing known.
    pub const UNKNOWN: AxisRecord = AxisRecord {
        z: f32::NAN,
        vz: f32::NAN,
        fve_z: f32::NAN,
        fvec_z: f32::NAN,
        fh_z: f64::NAN,
        q3: f32::NAN,
        q4: f32::NAN,
        qdot3: f32::NAN,
        qdot4: f32::NAN,
        tau3: f64::NAN,
        tau4: f64::NAN,
        tau_vec3: f32::NAN,
        tau_vec4: f32::NAN,
        tau_alpha3: f32::NAN,
        tau_alpha4: f32::NAN,
        tau_cmd3: f32::NAN,
        tau_cmd4: f32::NAN,
    };

    /// Whether a device of shape `S` needs these columns: more than two task axes or
    /// more than two brakes.
    pub fn needed<S: Shape>() -> bool {
        S::DOF > 2 || S::BRAKES > 2
    }

    /// The controller's columns of z and of brakes 3 and 4 (the written torques `tau3/4`
    /// and the hand force `fh_z` are the writer's, as in [`Record`](crate::Record)).
    pub fn controller<S: Shape>(sensors: &Sensors<S>, out: &TickOutput<S>) -> AxisRecord {
        AxisRecord {
            z: component(out.position, 2),
            vz: component(out.velocity, 2),
            fve_z: component(out.f_ve, 2),
            fvec_z: component(out.f_vec, 2),
            q3: component(sensors.q, 2),
            q4: component(sensors.q, 3),
            qdot3: component(sensors.qdot, 2),
            qdot4: component(sensors.qdot, 3),
            tau_vec3: component(out.tau_vec, 2),
            tau_vec4: component(out.tau_vec, 3),
            tau_alpha3: component(out.tau_alpha, 2),
            tau_alpha4: component(out.tau_alpha, 3),
            tau_cmd3: component(out.tau_cmd, 2),
            tau_cmd4: component(out.tau_cmd, 3),
            ..AxisRecord::UNKNOWN
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use hapbrake_core::shape::{Knob, Spatial};
    use hapbrake_core::Vec3;

    /// The names are the struct's fields, in order.
    #[test]
    fn columns_are_the_fields() {
        let mut w = csv::WriterBuilder::new().from_writer(Vec::new());
        w.serialize(AxisRecord::UNKNOWN).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        assert_eq!(header, AXIS_COLUMNS);
    }

    /// A spatial arm fills z and brake 3, brake 4 stays unknown; a knob needs no axis
    /// columns at all.
    #[test]
    fn a_spatial_tick_fills_z_and_brake_3() {
        assert!(AxisRecord::needed::<Spatial>() && !AxisRecord::needed::<Knob>());
        let s = Sensors::<Spatial> {
            q: Vec3::new(0.1, 0.2, 0.3),
            ..Sensors::default()
        };
        let out = TickOutput::<Spatial> {
            position: Vec3::new(1.0, 2.0, 3.0),
            tau_cmd: Vec3::new(-1.0, -2.0, -3.0),
            ..TickOutput::default()
        };
        let a = AxisRecord::controller(&s, &out);
        assert_eq!((a.z, a.q3, a.tau_cmd3), (3.0, 0.3, -3.0));
        assert!(a.q4.is_nan() && a.tau_cmd4.is_nan() && a.tau3.is_nan());
    }
}
