//! A device description (`hapbrake evaluate --device FILE`, docs/devices.md): any of the
//! brake devices of issue 19 — `[kinematics]` tagged by the model's name, its keys
//! (lengths, masses), and one `[[brake]]` table per brake (torque limit, lag, encoder,
//! ratio, rotor inertia). Every key is required (docs/config.md, "Device descriptions").
//!
//! ```
//! let brake = "[[brake]]\ntorque_limit = 0.4\ntime_constant_s = 0.01\n\
//!              counts_per_unit = 4096\nratio = 0.25\nrotor_inertia = 1e-6\n";
//! let text = format!("[kinematics]\ntype = \"rotary-1dof\"\ninertia = 2e-5\n\n{brake}");
//! let d = hapbrake_config::parse_device(&text, "knob.toml").unwrap();
//! assert_eq!(d.kinematics.name(), "rotary-1dof");
//! assert_eq!(d.brake.len(), 1);
//!
//! // three brakes on a knob: one line naming the key and the fix
//! let three = format!("{text}{brake}{brake}");
//! let e = hapbrake_config::parse_device(&three, "knob.toml").unwrap_err().to_string();
//! assert!(e.contains("rotary-1dof has 1 brake, this file 3"), "{e}");
//! ```
//!
//! ## The checks (besides each key's range)
//!
//! - the number of `[[brake]]` tables is the model's (1, 1, 3, 4);
//! - the brakes can display a force in every direction: the generators of the brakes with
//!   a torque limit span the task space. Since `G = J⁻ᵀ [I | Aᵀ]` (`hapbrake_core::shape`)
//!   and `J⁻ᵀ` is invertible wherever the configuration is regular, the rank of the
//!   limited brakes' generators is the rank of their transmission rows `a_i` — the same at
//!   every regular configuration of the workspace, so one check (in f64, on the rows the
//!   model's couplings and ratios give) covers the workspace; the singular configurations
//!   themselves stay a run-time fault as for the paper's device.
//!
//! The two planar types of a configuration (`coupled-tendon`, `two-link`) are described
//! by a configuration file (docs/config.md), which `hapbrake evaluate --config` takes.

use hapbrake_core::{Linear, Redundant, Rotary, SpatialArm, Vec3, Vec4};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::tagged;
use crate::{ConfigError, Layers};

/// The model names a device description's `[kinematics] type` takes (core's models'
/// `NAME`s).
pub const DEVICE_NAMES: &[&str] = &[
    Rotary::NAME,
    Linear::NAME,
    SpatialArm::NAME,
    Redundant::NAME,
];

/// The shipped descriptions (configs/*.toml), one per model: `(model name, text)`, the
/// centres of `hapbrake evaluate --device CLASS`.
pub const DEVICE_DESCRIPTIONS: [(&str, &str); 4] = [
    (Rotary::NAME, include_str!("../../configs/knob.toml")),
    (Linear::NAME, include_str!("../../configs/linear.toml")),
    (Redundant::NAME, include_str!("../../configs/pter.toml")),
    (SpatialArm::NAME, include_str!("../../configs/spatial.toml")),
];

/// A device description file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceFile {
    /// `[kinematics]`: the model and its keys.
    pub kinematics: DeviceKinematics,
    /// `[[brake]]`: one table per brake, the coordinate shafts first (module doc).
    pub brake: Vec<BrakeTable>,
    /// `[workspace]`: the box the handle must stay in when `hapbrake run --device` drives
    /// the device (optional; without it the loop checks no workspace).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub workspace: Option<WorkspaceTable>,
}

/// `[workspace]` of a device description: the box of allowed handle positions, one value
/// per task axis (the model's DOF), m (rad for a knob). Leaving it releases the brakes
/// and stops the run (docs/safety.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkspaceTable {
    /// Lower corner, m (rad for a knob), one value per task axis.
    pub min: Vec<f64>,
    /// Upper corner, m (rad for a knob), one value per task axis, each above `min`'s.
    pub max: Vec<f64>,
}

/// `[kinematics]` of a device description.
#[derive(Clone, Debug, PartialEq)]
pub enum DeviceKinematics {
    /// `type = "rotary-1dof"`: a knob behind a gear.
    Rotary(RotaryKeys),
    /// `type = "linear-1dof"`: a slider.
    Linear(LinearKeys),
    /// `type = "spatial-rrp"`: waist, shoulder, radial slider.
    Spatial(SpatialKeys),
    /// `type = "redundant-planar"`: PTER's four brakes on a two-link arm.
    Redundant(RedundantKeys),
}

/// The keys of `type = "rotary-1dof"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotaryKeys {
    /// Inertia of the knob and the hand's grip about the knob axis, kg·m² (the brake's
    /// rotor is the brake's `rotor_inertia`).
    pub inertia: f64,
}

/// The keys of `type = "linear-1dof"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearKeys {
    /// The moving mass (slider, rod, handle), kg.
    pub mass: f64,
}

/// The keys of `type = "spatial-rrp"` (core's `SpatialArm`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpatialKeys {
    /// Radius of the handle with the slider at its zero, m.
    pub r0: f64,
    /// Stroke of the slider beyond `r0`, m.
    pub stroke: f64,
    /// Height of the shoulder axis above the base origin, m.
    pub height: f64,
}

/// The keys of `type = "redundant-planar"` (core's `Redundant`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RedundantKeys {
    /// Length of link A (proximal), m.
    pub l1: f64,
    /// Length of the distal link, m.
    pub l2: f64,
    /// Masses of link A and of the distal link (uniform rods), kg.
    pub mass: [f64; 2],
    /// The handle's mass at the distal link's tip, kg.
    pub handle_mass: f64,
}

/// `[[brake]]`: one brake.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BrakeTable {
    /// The brake's maximum torque on its shaft, N·m (N for a linear brake).
    pub torque_limit: f64,
    /// First-order lag of the brake's torque behind its command, s.
    pub time_constant_s: f64,
    /// Encoder counts per revolution of the brake's shaft (per m for a linear brake).
    pub counts_per_unit: u32,
    /// The brake's transmission: the model's ratio of this shaft (rotary-1dof: knob rad
    /// per brake rad; linear-1dof: m per unit of the brake's coordinate; spatial-rrp:
    /// `k1, k2, k3`; redundant-planar: `r1 … r4`, docs/devices.md).
    pub ratio: f64,
    /// Inertia of the brake's rotor on its own shaft, kg·m² (kg for a linear brake's
    /// moving part).
    pub rotor_inertia: f64,
}

/// The resolved model of a validated description (core's kinematics, f32).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DeviceModel {
    /// A knob.
    Rotary(Rotary),
    /// A slider.
    Linear(Linear),
    /// The spatial arm.
    Spatial(SpatialArm),
    /// PTER's arm.
    Redundant(Redundant),
}

impl DeviceKinematics {
    /// The model's name (`type`).
    pub fn name(&self) -> &'static str {
        match self {
            DeviceKinematics::Rotary(_) => Rotary::NAME,
            DeviceKinematics::Linear(_) => Linear::NAME,
            DeviceKinematics::Spatial(_) => SpatialArm::NAME,
            DeviceKinematics::Redundant(_) => Redundant::NAME,
        }
    }

    /// The keys of the type named `name` (besides `type`), `None` for another name.
    pub fn keys(name: &str) -> Option<&'static [&'static str]> {
        Some(match name {
            n if n == Rotary::NAME => tagged::fields::<RotaryKeys>(),
            n if n == Linear::NAME => tagged::fields::<LinearKeys>(),
            n if n == SpatialArm::NAME => tagged::fields::<SpatialKeys>(),
            n if n == Redundant::NAME => tagged::fields::<RedundantKeys>(),
            _ => return None,
        })
    }

    /// Task-space degrees of freedom n.
    pub fn dof(&self) -> usize {
        match self {
            DeviceKinematics::Rotary(_) | DeviceKinematics::Linear(_) => 1,
            DeviceKinematics::Spatial(_) => 3,
            DeviceKinematics::Redundant(_) => 2,
        }
    }

    /// Which of the model's brakes are linear (a slider's brake, its encoder counting per
    /// m, its `torque_limit` in N): the linear device's only brake, the spatial arm's
    /// third; every other brake is rotary. One entry per brake ([`Self::brakes`]).
    pub fn linear_brakes(&self) -> Vec<bool> {
        match self {
            DeviceKinematics::Rotary(_) => vec![false],
            DeviceKinematics::Linear(_) => vec![true],
            DeviceKinematics::Spatial(_) => vec![false, false, true],
            DeviceKinematics::Redundant(_) => vec![false; 4],
        }
    }

    /// The number of brakes m the model has.
    pub fn brakes(&self) -> usize {
        match self {
            DeviceKinematics::Rotary(_) | DeviceKinematics::Linear(_) => 1,
            DeviceKinematics::Spatial(_) => 3,
            DeviceKinematics::Redundant(_) => 4,
        }
    }
}

impl Serialize for DeviceKinematics {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let name = self.name();
        match self {
            DeviceKinematics::Rotary(k) => tagged::serialize(name, k, s),
            DeviceKinematics::Linear(k) => tagged::serialize(name, k, s),
            DeviceKinematics::Spatial(k) => tagged::serialize(name, k, s),
            DeviceKinematics::Redundant(k) => tagged::serialize(name, k, s),
        }
    }
}

impl<'de> Deserialize<'de> for DeviceKinematics {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let (name, rest) = tagged::split_refusing(d, DEVICE_NAMES, |tag| {
            hapbrake_core::KinematicsType::NAMES
                .contains(&tag)
                .then(|| {
                    format!(
                        "`{tag}` is a planar arm of a configuration, not a device description: \
                     describe it in a configuration (`--config`, docs/config.md), which `hapbrake sim`, `run` and `evaluate` take"
                    )
                })
        })?;
        match name {
            n if n == Rotary::NAME => tagged::variant(rest).map(DeviceKinematics::Rotary),
            n if n == Linear::NAME => tagged::variant(rest).map(DeviceKinematics::Linear),
            n if n == SpatialArm::NAME => tagged::variant(rest).map(DeviceKinematics::Spatial),
            _ => tagged::variant(rest).map(DeviceKinematics::Redundant),
        }
    }
}

/// `lo ≤ x ≤ hi` (finite) for the key `key`, else its one line.
fn within(
    layers: &Layers,
    key: &str,
    x: f64,
    lo: f64,
    hi: f64,
    allowed: &str,
) -> Result<(), ConfigError> {
    if x.is_finite() && (lo..=hi).contains(&x) {
        Ok(())
    } else {
        Err(ConfigError::rejected(layers.locate(key), key, x, allowed))
    }
}

const LENGTH: &str = "0.001 ≤ length ≤ 10 m";
const MASS: &str = "1e-9 ≤ inertia or mass ≤ 1000 (kg·m² or kg)";

impl DeviceFile {
    /// Check every key's range, the brake count and the rank (module doc); `layers` says
    /// where each key was written.
    pub fn validate(&self, layers: &Layers) -> Result<(), ConfigError> {
        let k = &self.kinematics;
        match k {
            DeviceKinematics::Rotary(r) => {
                within(layers, "kinematics.inertia", r.inertia, 1e-9, 1000.0, MASS)?
            }
            DeviceKinematics::Linear(l) => {
                within(layers, "kinematics.mass", l.mass, 1e-9, 1000.0, MASS)?
            }
            DeviceKinematics::Spatial(s) => {
                within(layers, "kinematics.r0", s.r0, 1e-3, 10.0, LENGTH)?;
                within(
                    layers,
                    "kinematics.stroke",
                    s.stroke,
                    0.0,
                    10.0,
                    "0 ≤ stroke ≤ 10 m",
                )?;
                within(
                    layers,
                    "kinematics.height",
                    s.height,
                    -10.0,
                    10.0,
                    "−10 ≤ height ≤ 10 m",
                )?;
            }
            DeviceKinematics::Redundant(p) => {
                within(layers, "kinematics.l1", p.l1, 1e-3, 10.0, LENGTH)?;
                within(layers, "kinematics.l2", p.l2, 1e-3, 10.0, LENGTH)?;
                for (i, m) in p.mass.iter().enumerate() {
                    within(
                        layers,
                        &format!("kinematics.mass[{i}]"),
                        *m,
                        1e-9,
                        1000.0,
                        MASS,
                    )?;
                }
                within(
                    layers,
                    "kinematics.handle_mass",
                    p.handle_mass,
                    0.0,
                    1000.0,
                    "0 ≤ handle_mass ≤ 1000 kg",
                )?;
            }
        }
        if let Some(w) = &self.workspace {
            let n = k.dof();
            for (key, v) in [("workspace.min", &w.min), ("workspace.max", &w.max)] {
                if v.len() != n {
                    return Err(ConfigError::Bad {
                        at: layers.locate(key),
                        message: format!(
                            "{key} has {} value(s), {} has {n} task axis/axes: give one per axis, m (rad for a knob)",
                            v.len(),
                            k.name()
                        ),
                    });
                }
                for (i, x) in v.iter().enumerate() {
                    within(
                        layers,
                        &format!("{key}[{i}]"),
                        *x,
                        -100.0,
                        100.0,
                        "−100 ≤ corner ≤ 100 (m, or rad for a knob)",
                    )?;
                }
            }
            if let Some(i) = (0..n).find(|&i| w.min[i] >= w.max[i]) {
                return Err(ConfigError::Bad {
                    at: layers.locate("workspace.max"),
                    message: format!(
                        "workspace.max[{i}] = {} is not above workspace.min[{i}] = {}: the upper corner must be above the lower one on every axis",
                        w.max[i], w.min[i]
                    ),
                });
            }
        }
        let (want, have) = (k.brakes(), self.brake.len());
        if want != have {
            let s = if want == 1 { "" } else { "s" };
            return Err(ConfigError::Bad {
                at: layers.locate_table("brake"),
                message: format!(
                    "[[brake]]: {} has {want} brake{s}, this file {have}: give exactly {want} \
                     [[brake]] table{s}, the coordinate shafts first (docs/devices.md)",
                    k.name()
                ),
            });
        }
        for (i, b) in self.brake.iter().enumerate() {
            let key = |f: &str| format!("brake[{i}].{f}");
            within(
                layers,
                &key("torque_limit"),
                b.torque_limit,
                0.0,
                1.0e4,
                "0 ≤ torque_limit ≤ 10000 N·m (or N)",
            )?;
            within(
                layers,
                &key("time_constant_s"),
                b.time_constant_s,
                0.0,
                1.0,
                "0 ≤ time_constant_s ≤ 1 s",
            )?;
            if b.counts_per_unit == 0 {
                return Err(ConfigError::rejected(
                    layers.locate(&key("counts_per_unit")),
                    &key("counts_per_unit"),
                    0,
                    "counts_per_unit ≥ 1",
                ));
            }
            if !(b.ratio.is_finite() && (1e-3..=1e3).contains(&b.ratio.abs())) {
                return Err(ConfigError::rejected(
                    layers.locate(&key("ratio")),
                    &key("ratio"),
                    b.ratio,
                    "0.001 ≤ |ratio| ≤ 1000 (a zero ratio moves nothing: the model is singular)",
                ));
            }
            within(
                layers,
                &key("rotor_inertia"),
                b.rotor_inertia,
                0.0,
                1000.0,
                "0 ≤ rotor_inertia ≤ 1000 kg·m² (or kg)",
            )?;
        }
        self.check_rank(layers)
    }

    /// The transmission rows `a_i` (f64, n components each) of the model (module doc).
    pub fn transmission(&self) -> Vec<Vec<f64>> {
        let r: Vec<f64> = self.brake.iter().map(|b| b.ratio).collect();
        let n = self.kinematics.dof();
        let mut rows: Vec<Vec<f64>> = (0..n.min(r.len()))
            .map(|i| (0..n).map(|k| f64::from(u8::from(i == k))).collect())
            .collect();
        if let (DeviceKinematics::Redundant(_), [r1, r2, r3, r4]) = (&self.kinematics, r.as_slice())
        {
            rows.push(vec![r1 / r3, -r2 / r3]);
            rows.push(vec![r1 / r4, r2 / r4]);
        }
        rows
    }

    /// The generators of the brakes with a torque limit span the task space (module doc).
    fn check_rank(&self, layers: &Layers) -> Result<(), ConfigError> {
        let n = self.kinematics.dof();
        let rows = self.transmission();
        let live: Vec<usize> = (0..rows.len())
            .filter(|&i| self.brake.get(i).is_some_and(|b| b.torque_limit > 0.0))
            .collect();
        let rank_of =
            |set: &[usize]| rank(set.iter().filter_map(|&i| rows.get(i).cloned()).collect());
        let have = rank_of(&live);
        if have >= n {
            return Ok(());
        }
        // the first brake without a limit that would restore a dimension
        let fix = (0..rows.len())
            .filter(|i| !live.contains(i))
            .find(|&i| {
                let mut s = live.clone();
                s.push(i);
                rank_of(&s) > have
            })
            .unwrap_or(0);
        let key = format!("brake[{fix}].torque_limit");
        let with: Vec<String> = live.iter().map(|i| format!("brake[{i}]")).collect();
        let with = if with.is_empty() {
            "no brake".to_string()
        } else {
            with.join(", ")
        };
        Err(ConfigError::Bad {
            at: layers.locate(&key),
            message: format!(
                "{key} = 0: rank-deficient: the brakes with a torque limit ({with}) display \
                 forces in only {have} of the {n} directions of {}, at every configuration: \
                 give {key} a limit > 0",
                self.kinematics.name()
            ),
        })
    }

    /// The resolved model (of a validated description).
    pub fn model(&self) -> DeviceModel {
        let r = |i: usize| self.brake.get(i).map_or(1.0, |b| b.ratio) as f32;
        match &self.kinematics {
            DeviceKinematics::Rotary(_) => DeviceModel::Rotary(Rotary { ratio: r(0) }),
            DeviceKinematics::Linear(_) => DeviceModel::Linear(Linear { ratio: r(0) }),
            DeviceKinematics::Spatial(s) => DeviceModel::Spatial(SpatialArm {
                ratio: Vec3::new(r(0), r(1), r(2)),
                r0: s.r0 as f32,
                stroke: s.stroke as f32,
                height: s.height as f32,
            }),
            DeviceKinematics::Redundant(p) => DeviceModel::Redundant(Redundant {
                l1: p.l1 as f32,
                l2: p.l2 as f32,
                ratio: Vec4::new(r(0), r(1), r(2), r(3)),
            }),
        }
    }
}

/// The rank of a set of rows (Gaussian elimination with partial pivoting, relative
/// tolerance 1e-9).
fn rank(mut rows: Vec<Vec<f64>>) -> usize {
    let cols = rows.first().map_or(0, Vec::len);
    let scale = rows
        .iter()
        .flatten()
        .fold(0.0f64, |m, x| m.max(x.abs()))
        .max(f64::MIN_POSITIVE);
    let mut rank = 0;
    for c in 0..cols {
        let pivot = (rank..rows.len()).max_by(|&a, &b| {
            let va = rows.get(a).and_then(|r| r.get(c)).map_or(0.0, |x| x.abs());
            let vb = rows.get(b).and_then(|r| r.get(c)).map_or(0.0, |x| x.abs());
            va.total_cmp(&vb)
        });
        let Some(p) = pivot else { break };
        let pv = rows.get(p).and_then(|r| r.get(c)).copied().unwrap_or(0.0);
        if pv.abs() <= 1e-9 * scale {
            continue;
        }
        rows.swap(rank, p);
        let top = rows.get(rank).cloned().unwrap_or_default();
        for r in rows.iter_mut().skip(rank + 1) {
            let f = r.get(c).copied().unwrap_or(0.0) / pv;
            for (x, t) in r.iter_mut().zip(&top) {
                *x -= f * t;
            }
        }
        rank += 1;
    }
    rank
}

#[cfg(test)]
mod tests {
    use super::rank;

    #[test]
    fn rank_of_rows() {
        assert_eq!(rank(vec![vec![1.0, 0.0], vec![2.0, 0.0]]), 1);
        assert_eq!(rank(vec![vec![1.0, -1.0], vec![1.0, 1.0]]), 2);
        assert_eq!(rank(vec![]), 0);
        assert_eq!(rank(vec![vec![0.0]]), 0);
    }
}
