//! Populations of any device class (`hapbrake evaluate --device FILE|CLASS`): seeded
//! members drawn around a description's values (the centre: `configs/knob.toml`, …, or
//! the user's file), each run with every controller at every VE rate in its class's
//! scenario ([`crate::device_sim`]), summarised as `hapbrake evaluate`'s table is.
//!
//! ## The classes and their scenarios
//!
//! | class | model | scenario |
//! |---|---|---|
//! | `rotary-1dof` | knob | an end stop (`PlaneWall::at_angle`) 0.1 rad ahead: turn into it, press, back off |
//! | `rotary-1dof-detents` | knob | detents (`Detents`, 12 per turn): turn through them at a steady rate |
//! | `linear-1dof` | slider | a wall 10 mm ahead: push into it, press, back off |
//! | `redundant-planar` | PTER | the paper's wall following: approach a plane wall, press, slide along it |
//! | `spatial-rrp` | spatial arm ([`crate::spatial_arm`], counterbalanced: [`spatial_body`]) | a plane tilted by ≈ 21° in 3-D 10 mm ahead: approach, press, slide along it ([`run_spatial`]) |
//!
//! ## The ranges (each member draws every quantity independently)
//!
//! | quantity | range around the centre | why |
//! |---|---|---|
//! | brake limit | × 0.7–1.3 | a brake's spread and a designer's margin |
//! | brake lag | × 0.5–2, log-uniform | MR brakes of 5–30 ms; the paper population's 1–10 ms |
//! | brake gain error | 0.9–1.1 | the amplifier's assumed gain vs the brake's (a few %) |
//! | residual drag | 0–3 % of the limit | MR brakes' off-state torque (a few % of the rating) |
//! | inertias, masses | × 0.7–1.5 | other knobs, grips and handles |
//! | hand stiffness | × 0.5–2, log-uniform | the paper population's 100–600 N/m is × 0.33–2 of 300 N/m |
//! | hand damping | × 0.5–2, log-uniform | the paper population's 2–10 N·s/m around 4 |
//! | hand's push limit | × 0.5–1.5 | the paper population's 1–5 N around 2.5 N |
//! | reference depth | × 0.3–3, log-uniform | |
//! | approach / sliding speed | × 0.5–2 | |
//! | wall stiffness | × 0.3–3, log-uniform | |
//!
//! The hand's centre per class is [`ClassSetup::centre_hand`]: 300 N/m, 4 N·s/m, 2.5 N
//! normal / 6 N tangential for PTER (the paper's hand, crates/sim/src/hand.rs); for the
//! slider the same stiffness and damping with a 6 N push; for the knob a grip of
//! 0.5 N·m/rad and 5 mN·m·s/rad pushing with ≤ 0.1 N·m (fingers turning a knob: a few
//! hundredths to tenths of a N·m).
//!
//! Panic contract: total.

use hapbrake_config::schema::{DeviceFile, DeviceKinematics};
use hapbrake_core::kinematics::TaskOf;
use hapbrake_core::{
    ControllerKind, Detents, Elbow, Environment, Kinematics, Linear, PlaneWall, Redundant, Rotary,
    SpatialArm, Vec2, Vec3,
};
use rayon::prelude::*;
use serde::Serialize;

use crate::axis_body::AxisBody;
use crate::body::Body;
use crate::device_plant::{DevicePlant, LockstepPlant};
use crate::device_sim::{BrakeSpec, DeviceSim, DeviceVerdict, Reference, TaskHand};
use crate::mechanism::Mechanism;
use crate::population::SplitMix64;
use crate::pter_body::PterBody;
use crate::spatial_arm::{SpatialArmParams, SpatialBody};

/// A device class: a model and its scenario (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub enum DeviceClass {
    /// A knob against an end stop.
    KnobStop,
    /// A knob through detents.
    KnobDetents,
    /// A slider against a wall.
    Linear,
    /// PTER along a plane wall.
    Pter,
    /// The spatial arm along a tilted plane ([`run_spatial`] with [`spatial_body`]).
    Spatial,
}

impl DeviceClass {
    /// Every class with a body in this simulator.
    pub const ALL: [DeviceClass; 5] = [
        DeviceClass::KnobStop,
        DeviceClass::KnobDetents,
        DeviceClass::Linear,
        DeviceClass::Pter,
        DeviceClass::Spatial,
    ];

    /// The class's name.
    pub fn name(self) -> &'static str {
        match self {
            DeviceClass::KnobStop => "rotary-1dof",
            DeviceClass::KnobDetents => "rotary-1dof-detents",
            DeviceClass::Linear => "linear-1dof",
            DeviceClass::Pter => "redundant-planar",
            DeviceClass::Spatial => "spatial-rrp",
        }
    }

    /// The classes a description's model runs (`None`: no body here yet).
    pub fn of(file: &DeviceFile) -> Option<&'static [DeviceClass]> {
        match file.kinematics {
            DeviceKinematics::Rotary(_) => Some(&[DeviceClass::KnobStop, DeviceClass::KnobDetents]),
            DeviceKinematics::Linear(_) => Some(&[DeviceClass::Linear]),
            DeviceKinematics::Redundant(_) => Some(&[DeviceClass::Pter]),
            DeviceKinematics::Spatial(_) => Some(&[DeviceClass::Spatial]),
        }
    }
}

/// One member: the description with its drawn values, and the draws of the scenario.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DeviceMember {
    /// Index in the population.
    pub index: u32,
    /// The member's class.
    pub class: DeviceClass,
    /// The member's device (the centre's file with drawn values).
    #[serde(skip)]
    pub file: DeviceFile,
    /// Gain error per brake.
    pub gain_error: Vec<f64>,
    /// Residual drag per brake, N·m (N).
    pub residual: Vec<f64>,
    /// The hand.
    pub hand: TaskHand,
    /// Reference depth behind the surface.
    pub press_depth: f64,
    /// Approach speed.
    pub approach_speed: f64,
    /// Speed along the wall.
    pub tangential_speed: f64,
    /// Wall stiffness, N/m (N·m/rad).
    pub wall_stiffness: f64,
}

/// A class's fixed numbers: the centre of its hand, wall and reference.
pub struct ClassSetup {
    /// The hand at the centre.
    pub centre_hand: TaskHand,
    /// Reference depth, approach speed, tangential speed at the centre.
    pub motion: (f64, f64, f64),
    /// Wall stiffness at the centre.
    pub wall_stiffness: f64,
}

impl DeviceClass {
    /// The class's centre (module doc).
    pub fn setup(self) -> ClassSetup {
        match self {
            DeviceClass::KnobStop | DeviceClass::KnobDetents => ClassSetup {
                centre_hand: TaskHand {
                    stiffness: 0.5,
                    damping: 0.005,
                    max_normal: 0.1,
                    max_tangential: 0.0,
                },
                motion: (0.3, 1.0, 0.0),
                wall_stiffness: 100.0,
            },
            DeviceClass::Linear => ClassSetup {
                centre_hand: TaskHand {
                    stiffness: 300.0,
                    damping: 4.0,
                    max_normal: 6.0,
                    max_tangential: 0.0,
                },
                motion: (0.02, 0.05, 0.0),
                wall_stiffness: 1.0e6,
            },
            DeviceClass::Pter | DeviceClass::Spatial => ClassSetup {
                centre_hand: TaskHand {
                    stiffness: 300.0,
                    damping: 4.0,
                    max_normal: 2.5,
                    max_tangential: 6.0,
                },
                motion: (0.02, 0.05, 0.015),
                wall_stiffness: 1.0e6,
            },
        }
    }
}

/// Draw member `index` of the population with `seed` around `centre` (the centre itself
/// for `spread = false`: member 0 of `evaluate --device FILE --members 1`).
pub fn draw(
    class: DeviceClass,
    centre: &DeviceFile,
    index: u32,
    seed: u64,
    spread: bool,
) -> DeviceMember {
    let mut r = SplitMix64::new(seed ^ (u64::from(index) + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let mut u = |lo: f64, hi: f64, log: bool| {
        if !spread {
            return if log {
                (lo * hi).sqrt()
            } else {
                0.5 * (lo + hi)
            };
        }
        if log {
            r.log_uniform(lo, hi)
        } else {
            r.uniform(lo, hi)
        }
    };
    let mut file = centre.clone();
    let mut gain_error = Vec::new();
    let mut residual = Vec::new();
    for b in &mut file.brake {
        b.torque_limit *= u(0.7, 1.3, false);
        b.time_constant_s *= u(0.5, 2.0, true);
        gain_error.push(u(0.9, 1.1, false));
        residual.push(b.torque_limit * u(0.0, 0.03, false));
        b.rotor_inertia *= u(0.7, 1.5, false);
    }
    match &mut file.kinematics {
        DeviceKinematics::Rotary(k) => k.inertia *= u(0.7, 1.5, false),
        DeviceKinematics::Linear(k) => k.mass *= u(0.7, 1.5, false),
        DeviceKinematics::Redundant(k) => {
            k.mass[0] *= u(0.7, 1.5, false);
            k.mass[1] *= u(0.7, 1.5, false);
            k.handle_mass *= u(0.7, 1.5, false);
        }
        DeviceKinematics::Spatial(_) => {}
    }
    let s = class.setup();
    let h = s.centre_hand;
    let hand = TaskHand {
        stiffness: h.stiffness * u(0.5, 2.0, true),
        damping: h.damping * u(0.5, 2.0, true),
        max_normal: h.max_normal * u(0.5, 1.5, false),
        max_tangential: h.max_tangential,
    };
    // without spread the log-uniform centres of ×0.3–3 and ×0.5–2 are ×0.95 and ×1
    let (depth, approach, slide) = s.motion;
    DeviceMember {
        index,
        class,
        file,
        gain_error,
        residual,
        hand,
        press_depth: depth * u(0.3, 3.0, true),
        approach_speed: approach * u(0.5, 2.0, false),
        tangential_speed: slide * u(0.5, 2.0, false),
        wall_stiffness: s.wall_stiffness * u(0.3, 3.0, true),
    }
}

fn resolution(counts: u32, linear: bool) -> f64 {
    if linear {
        1.0 / f64::from(counts)
    } else {
        core::f64::consts::TAU / f64::from(counts)
    }
}

/// Which of member `m`'s brakes are linear (the description's model says:
/// `DeviceKinematics::linear_brakes`).
fn linear<const M: usize>(m: &DeviceMember) -> [bool; M] {
    let l = m.file.kinematics.linear_brakes();
    core::array::from_fn(|i| l.get(i).copied().unwrap_or(false))
}

fn specs<const M: usize>(m: &DeviceMember, linear: [bool; M]) -> [BrakeSpec; M] {
    core::array::from_fn(|i| {
        let b = m.file.brake.get(i);
        BrakeSpec {
            limit: b.map_or(0.0, |b| b.torque_limit),
            time_constant_s: b.map_or(0.0, |b| b.time_constant_s),
            resolution: b.map_or(1.0, |b| {
                resolution(b.counts_per_unit, linear.get(i).copied().unwrap_or(false))
            }),
            residual: m.residual.get(i).copied().unwrap_or(0.0),
            gain_error: m.gain_error.get(i).copied().unwrap_or(1.0),
        }
    })
}

/// The duration of a run in the tests and docs/devices.md's table, s.
pub const DURATION_S: f64 = 3.0;

/// What to do with a member's simulated device once its scenario is built: run its
/// closed loop ([`run_member`]) or take its plant ([`plant`]).
trait SimVisitor {
    type Out;
    fn visit<K, B, Mc, E, const N: usize, const M: usize>(
        self,
        sim: &DeviceSim<'_, K, B, Mc, E, N, M>,
    ) -> Self::Out
    where
        K: Kinematics + Copy,
        B: Body<N> + Clone + Send + 'static,
        Mc: Mechanism<N, M> + Clone + Send + 'static,
        E: Environment<Task = TaskOf<K>> + Copy;
    fn failed(self, why: &str) -> Self::Out;
}

/// Run the closed loop with a controller at a VE rate.
struct RunLoop {
    kind: ControllerKind,
    rate: f64,
}

impl SimVisitor for RunLoop {
    type Out = DeviceVerdict;
    fn visit<K, B, Mc, E, const N: usize, const M: usize>(
        self,
        sim: &DeviceSim<'_, K, B, Mc, E, N, M>,
    ) -> DeviceVerdict
    where
        K: Kinematics + Copy,
        B: Body<N> + Clone + Send + 'static,
        Mc: Mechanism<N, M> + Clone + Send + 'static,
        E: Environment<Task = TaskOf<K>> + Copy,
    {
        sim.run(self.kind, self.rate)
    }
    fn failed(self, why: &str) -> DeviceVerdict {
        failed(self.kind, self.rate, why)
    }
}

/// Take the plant (no controller).
struct TakePlant;

impl SimVisitor for TakePlant {
    type Out = Result<Box<dyn LockstepPlant>, crate::SimError>;
    fn visit<K, B, Mc, E, const N: usize, const M: usize>(
        self,
        sim: &DeviceSim<'_, K, B, Mc, E, N, M>,
    ) -> Self::Out
    where
        K: Kinematics + Copy,
        B: Body<N> + Clone + Send + 'static,
        Mc: Mechanism<N, M> + Clone + Send + 'static,
        E: Environment<Task = TaskOf<K>> + Copy,
    {
        Ok(Box::new(DevicePlant::new(sim)))
    }
    fn failed(self, why: &str) -> Self::Out {
        Err(crate::SimError::InvalidParameter(why.to_string()))
    }
}

/// What `hapbrake run --device FILE` drives, typed by the device's model: the
/// controller's kinematics and environment (the class's scenario, as [`plant`]'s hand
/// meets it), its configuration ([`DeviceSim::controller_config`]) and the simulated
/// device of the same member (`--backend sim`).
pub struct Rig<K: Kinematics, E> {
    /// Core's kinematics of the device.
    pub kinematics: K,
    /// The environment the controller renders (the class's wall, end stop or detents).
    pub env: E,
    /// The controller's configuration.
    pub config: hapbrake_core::ControllerConfig<hapbrake_core::kinematics::JointOf<K>>,
    /// ΔE_nd the configuration uses, J.
    pub delta_e_nd: f64,
    /// The class whose scenario this is.
    pub class: DeviceClass,
    /// The simulated device ([`plant`]'s).
    pub plant: Box<dyn LockstepPlant>,
}

/// What to do with a [`Rig`] (a generic function over the device's types: the caller's
/// loop, drivers and log, monomorphised per model).
pub trait RigVisitor {
    /// The result.
    type Out;
    /// Use the rig.
    fn visit<K, E>(self, rig: Rig<K, E>) -> Self::Out
    where
        K: Kinematics + Copy,
        E: Environment<Task = TaskOf<K>> + Copy;
    /// The rig could not be built (`why`: one line).
    fn failed(self, why: &str) -> Self::Out;
}

struct TakeRig<V> {
    kind: ControllerKind,
    rate: f64,
    class: DeviceClass,
    v: V,
}

impl<V: RigVisitor> SimVisitor for TakeRig<V> {
    type Out = V::Out;
    fn visit<K, B, Mc, E, const N: usize, const M: usize>(
        self,
        sim: &DeviceSim<'_, K, B, Mc, E, N, M>,
    ) -> V::Out
    where
        K: Kinematics + Copy,
        B: Body<N> + Clone + Send + 'static,
        Mc: Mechanism<N, M> + Clone + Send + 'static,
        E: Environment<Task = TaskOf<K>> + Copy,
    {
        let (config, delta_e_nd) = match sim.controller_config(self.kind, self.rate) {
            Ok(c) => c,
            Err(e) => return self.v.failed(&e),
        };
        self.v.visit(Rig {
            kinematics: sim.kinematics,
            env: sim.env,
            config,
            delta_e_nd,
            class: self.class,
            plant: Box::new(DevicePlant::new(sim)),
        })
    }
    fn failed(self, why: &str) -> V::Out {
        self.v.failed(why)
    }
}

/// The device `file` describes as a lockstep plant (`hapbrake emulate --device FILE`,
/// [`crate::device_plant`]): the centre member of its first class (for a knob the end
/// stop's, [`DeviceClass::of`]), with that scenario's hand and reference, which
/// approaches the class's wall, presses, slides along it (planar and spatial classes) and
/// then holds; the run never ends (no retreat). `Err` where the simulator has no body
/// for the model or the start is out of reach.
pub fn plant(file: &DeviceFile) -> Result<Box<dyn LockstepPlant>, crate::SimError> {
    let Some(class) = DeviceClass::of(file).and_then(|c| c.first().copied()) else {
        return Err(crate::SimError::InvalidParameter(
            "no body for this model in the simulator yet".into(),
        ));
    };
    let m = draw(class, file, 0, 0, false);
    with_sim(&m, f64::INFINITY, TakePlant)
}

/// The [`Rig`] of the device `file` describes, for `kind` at `ve_rate_hz`: the centre
/// member of its first class ([`plant`]'s), its plant's hand on the scenario of a run of
/// `duration_s` (the last 0.5 s retreating, as [`run_member`]'s; `f64::INFINITY`: never,
/// as [`plant`]'s), handed to `v`.
pub fn rig<V: RigVisitor>(
    file: &DeviceFile,
    kind: ControllerKind,
    ve_rate_hz: f64,
    duration_s: f64,
    v: V,
) -> V::Out {
    let Some(class) = DeviceClass::of(file).and_then(|c| c.first().copied()) else {
        return v.failed("no body for this model in the simulator yet");
    };
    let m = draw(class, file, 0, 0, false);
    with_sim(
        &m,
        duration_s,
        TakeRig {
            kind,
            rate: ve_rate_hz,
            class,
            v,
        },
    )
}

/// Run one member with `kind` at `rate` Hz.
pub fn run_member(
    m: &DeviceMember,
    kind: ControllerKind,
    rate: f64,
    duration_s: f64,
) -> DeviceVerdict {
    with_sim(m, duration_s, RunLoop { kind, rate })
}

/// Build member `m`'s simulated device in its class's scenario, of `duration_s`, and hand
/// it to `v`.
fn with_sim<V: SimVisitor>(m: &DeviceMember, duration_s: f64, v: V) -> V::Out {
    let ratio = |i: usize| m.file.brake.get(i).map_or(1.0, |b| b.ratio);
    let rotor = |i: usize| m.file.brake.get(i).map_or(0.0, |b| b.rotor_inertia);
    let approach = |gap: f64, point: f64, normal: f64| Reference::<1> {
        point: [point],
        normal: [normal],
        tangent: [0.0],
        gap,
        approach_speed: m.approach_speed,
        press_depth: m.press_depth,
        dwell_s: 0.3,
        tangential_speed: 0.0,
        path_length: 0.0,
        duration_s,
        retreat_s: 0.5,
    };
    match (&m.file.kinematics, m.class) {
        (DeviceKinematics::Rotary(k), DeviceClass::KnobStop | DeviceClass::KnobDetents) => {
            let kin = Rotary {
                ratio: ratio(0) as f32,
            };
            let body = AxisBody {
                handle_inertia: k.inertia,
                rotor_inertia: rotor(0),
                ratio: ratio(0),
            };
            let brakes = specs(m, linear(m));
            if m.class == DeviceClass::KnobStop {
                // the stop 0.1 rad ahead of the knob
                let stop = 0.1;
                let env = PlaneWall::at_angle(stop as f32, true, m.wall_stiffness as f32, 0.0);
                let sim = DeviceSim {
                    kinematics: kin,
                    body: &body,
                    mechanism: &kin,
                    env,
                    brakes,
                    hand: m.hand,
                    reference: approach(stop, stop, 1.0),
                    q0: [0.0],
                    separation_threshold: 1e-3,
                    wall: true,
                };
                v.visit(&sim)
            } else {
                let env = Detents {
                    period: (core::f64::consts::TAU / 12.0) as f32,
                    phase: 0.0,
                    torque: (0.5 * m.hand.max_normal) as f32,
                    damping: 0.0,
                };
                // turning at a steady rate: a reference that never stops "approaching"
                let mut reference = approach(0.0, 0.0, 1.0);
                reference.press_depth = 1e9;
                reference.retreat_s = 1e-9;
                reference.approach_speed = 2.0 * m.approach_speed;
                let sim = DeviceSim {
                    kinematics: kin,
                    body: &body,
                    mechanism: &kin,
                    env,
                    brakes,
                    hand: TaskHand {
                        stiffness: m.hand.stiffness,
                        damping: m.hand.damping,
                        max_normal: m.hand.max_normal,
                        max_tangential: 0.0,
                    },
                    reference,
                    q0: [0.0],
                    separation_threshold: 1e-3,
                    wall: false,
                };
                v.visit(&sim)
            }
        }
        (DeviceKinematics::Linear(k), _) => {
            let kin = Linear {
                ratio: ratio(0) as f32,
            };
            let body = AxisBody {
                handle_inertia: k.mass,
                rotor_inertia: rotor(0),
                ratio: ratio(0),
            };
            let wall = 0.01;
            let env = PlaneWall::at_angle(wall as f32, true, m.wall_stiffness as f32, 0.0);
            let sim = DeviceSim {
                kinematics: kin,
                body: &body,
                mechanism: &kin,
                env,
                brakes: specs(m, linear(m)),
                hand: m.hand,
                reference: approach(wall, wall, 1.0),
                q0: [0.0],
                separation_threshold: 1e-4,
                wall: true,
            };
            v.visit(&sim)
        }
        (DeviceKinematics::Redundant(k), _) => {
            let kin = Redundant {
                l1: k.l1 as f32,
                l2: k.l2 as f32,
                ratio: hapbrake_core::Vec4::new(
                    ratio(0) as f32,
                    ratio(1) as f32,
                    ratio(2) as f32,
                    ratio(3) as f32,
                ),
            };
            let rows = crate::mechanism::Mechanism::transmission(&kin);
            let body = PterBody {
                lengths: [k.l1, k.l2],
                masses: k.mass,
                handle_mass: k.handle_mass,
                ratio: [ratio(0), ratio(1)],
                rotors: core::array::from_fn(|i| {
                    (rows.get(i).copied().unwrap_or([0.0; 2]), rotor(i))
                }),
            };
            // the wall: y = 0.8 (l1 + l2) · 0.6, the handle starting 10 mm below it at
            // x = 0.3 (l1 + l2), sliding in +x
            let reach = k.l1 + k.l2;
            let (x0, yw, gap) = (0.3 * reach, 0.6 * reach, 0.01);
            let env = PlaneWall::new(
                Vec2::new(0.0, yw as f32),
                Vec2::Y,
                m.wall_stiffness as f32,
                0.0,
            );
            let Some(q) = kin.inverse(Vec2::new(x0 as f32, (yw - gap) as f32), Elbow::Negative)
            else {
                return v.failed("the start is out of reach");
            };
            // refine the f32 inverse in f64 (Newton on the plant's own kinematics)
            let mut q0 = [f64::from(q.x), f64::from(q.y)];
            for _ in 0..5 {
                let x = crate::mechanism::Mechanism::position(&kin, q0);
                let j = crate::mechanism::Mechanism::jacobian(&kin, q0);
                let e = [x0 - x[0], yw - gap - x[1]];
                let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
                if det.abs() < 1e-12 {
                    break;
                }
                q0[0] += (j[1][1] * e[0] - j[0][1] * e[1]) / det;
                q0[1] += (-j[1][0] * e[0] + j[0][0] * e[1]) / det;
            }
            let sim = DeviceSim {
                kinematics: kin,
                body: &body,
                mechanism: &kin,
                env,
                brakes: specs(m, linear(m)),
                hand: m.hand,
                reference: Reference::<2> {
                    point: [x0, yw],
                    normal: [0.0, 1.0],
                    tangent: [1.0, 0.0],
                    gap,
                    approach_speed: m.approach_speed,
                    press_depth: m.press_depth,
                    dwell_s: 0.3,
                    tangential_speed: m.tangential_speed,
                    path_length: 0.12,
                    duration_s,
                    retreat_s: 0.5,
                },
                q0,
                separation_threshold: 1e-4,
                wall: true,
            };
            v.visit(&sim)
        }
        (DeviceKinematics::Spatial(_), _) => match spatial_body(m) {
            Ok(body) => spatial_with(m, &body, duration_s, v),
            Err(e) => v.failed(&e.to_string()),
        },
        _ => v.failed("no body for this model in the simulator yet"),
    }
}

/// The spatial arm's body for member `m` ([`crate::spatial_arm`]): its defaults
/// (`SpatialArmParams::default`, the assumed desk-sized arm), the rotary brakes' rotors
/// and the linear brake's moving mass from the description (`rotor_inertia` of brakes 1,
/// 2 and 3), and the boom **counterbalanced at `r0`** — its centre of mass behind the
/// shoulder where `γ0 + m_r r0 = 0` (`l_b = (m_s L_s/2 + m_p d_p − m_r r0) / m_b`, −43 mm
/// for the defaults), as such arms are: unbalanced, its 0.75 N·m on the shoulder is 3.7 N at
/// the handle, more than the hand's push, and the arm would fall from the hand before it
/// reached the wall. Gravity stays on (what is left is `k2 g m_r (r − r0) cos ψ` on the
/// shoulder and `k3 g m_r sin ψ` on the slider).
pub fn spatial_body(m: &DeviceMember) -> Result<SpatialBody, crate::SimError> {
    let DeviceKinematics::Spatial(k) = &m.file.kinematics else {
        return Err(crate::SimError::InvalidParameter(
            "not a spatial-rrp description".into(),
        ));
    };
    let ratio = |i: usize| m.file.brake.get(i).map_or(1.0, |b| b.ratio) as f32;
    let rotor = |i: usize| m.file.brake.get(i).map_or(0.0, |b| b.rotor_inertia);
    let arm = SpatialArm {
        ratio: Vec3::new(ratio(0), ratio(1), ratio(2)),
        r0: k.r0 as f32,
        stroke: k.stroke as f32,
        height: k.height as f32,
    };
    let mut p = SpatialArmParams {
        rotor_inertia: [rotor(0), rotor(1), 0.0],
        linear_brake_moving_mass_kg: rotor(2),
        ..SpatialArmParams::default()
    };
    let m_r = p.rod_mass_kg + p.linear_brake_moving_mass_kg + p.handle_mass_kg;
    p.boom_com_m = (0.5 * p.rod_mass_kg * p.rod_length_m
        + p.linear_brake_moving_mass_kg * p.linear_brake_offset_m
        - m_r * f64::from(arm.r0))
        / p.boom_mass_kg;
    SpatialBody::new(&arm, &p)
}

/// The spatial arm's scenario with its `body` (any [`Body<3>`] in the arm's brake
/// coordinates): the handle starts at `q = 0` (waist 0, shoulder level, the slider at
/// zero: `x = (r0, 0, h)`), 10 mm in front of a plane tilted by ≈ 21° (normal
/// `(0.2, −0.3, 1)` normalised, pointing into the wall), approaches it, presses, and slides
/// along it in the plane's direction closest to +y.
pub fn run_spatial<B: Body<3> + Clone + Send + 'static>(
    m: &DeviceMember,
    body: &B,
    kind: ControllerKind,
    rate: f64,
    duration_s: f64,
) -> DeviceVerdict {
    spatial_with(m, body, duration_s, RunLoop { kind, rate })
}

/// [`run_spatial`]'s scenario handed to `v`.
fn spatial_with<B: Body<3> + Clone + Send + 'static, V: SimVisitor>(
    m: &DeviceMember,
    body: &B,
    duration_s: f64,
    v: V,
) -> V::Out {
    let DeviceKinematics::Spatial(k) = &m.file.kinematics else {
        return v.failed("not a spatial-rrp description");
    };
    let ratio = |i: usize| m.file.brake.get(i).map_or(1.0, |b| b.ratio) as f32;
    let kin = SpatialArm {
        ratio: Vec3::new(ratio(0), ratio(1), ratio(2)),
        r0: k.r0 as f32,
        stroke: k.stroke as f32,
        height: k.height as f32,
    };
    let n0 = [0.2f64, -0.3, 1.0];
    let len = n0.iter().map(|x| x * x).sum::<f64>().sqrt();
    let n = n0.map(|x| x / len);
    // the tangent: +y with its normal component removed
    let t0 = [-n[1] * n[0], 1.0 - n[1] * n[1], -n[1] * n[2]];
    let tl = t0.iter().map(|x| x * x).sum::<f64>().sqrt();
    let t = t0.map(|x| x / tl);
    let gap = 0.01;
    let x0 = [k.r0, 0.0, k.height];
    let p = [x0[0] + gap * n[0], x0[1] + gap * n[1], x0[2] + gap * n[2]];
    let env = PlaneWall::new(
        Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32),
        Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32),
        m.wall_stiffness as f32,
        0.0,
    );
    let sim = DeviceSim {
        kinematics: kin,
        body,
        mechanism: &kin,
        env,
        brakes: specs(m, linear(m)),
        hand: m.hand,
        reference: Reference::<3> {
            point: p,
            normal: n,
            tangent: t,
            gap,
            approach_speed: m.approach_speed,
            press_depth: m.press_depth,
            dwell_s: 0.3,
            tangential_speed: m.tangential_speed,
            path_length: 0.12,
            duration_s,
            retreat_s: 0.5,
        },
        q0: [0.0; 3],
        separation_threshold: 1e-4,
        wall: true,
    };
    v.visit(&sim)
}

fn failed(kind: ControllerKind, rate: f64, why: &str) -> DeviceVerdict {
    DeviceVerdict {
        error: Some(why.to_string()),
        ..DeviceVerdict::before_run(kind, rate)
    }
}

/// One row of the table: a class, a controller, a rate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClassRow {
    /// The class.
    pub class: &'static str,
    /// Controller.
    pub controller: &'static str,
    /// VE rate, Hz.
    pub ve_rate_hz: f64,
    /// Runs.
    pub runs: usize,
    /// Runs that failed (a fault).
    pub errors: usize,
    /// Passive share, %.
    pub passive_pct: f64,
    /// Smooth share, % (wall classes).
    pub smooth_pct: f64,
    /// Median of the max penetration, task units (m or rad).
    pub max_penetration_median: f64,
    /// 95th percentile of the max penetration.
    pub max_penetration_p95: f64,
    /// The largest brake work in one physics step over all runs, J (≤ 0).
    pub max_brake_step_work_j: f64,
}

/// The evaluation of classes: every member × controller × rate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DeviceReport {
    /// Members per class.
    pub members: u32,
    /// Seed.
    pub seed: u64,
    /// Duration of every run, s.
    pub duration_s: f64,
    /// Rows.
    pub rows: Vec<ClassRow>,
    /// Every run (`--runs`): class, member, verdict.
    #[serde(skip)]
    pub runs: Vec<(&'static str, u32, DeviceVerdict)>,
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let i = ((v.len() as f64 - 1.0) * q).round() as usize;
    v.get(i).copied().unwrap_or(f64::NAN)
}

/// Evaluate `classes` (each with its centre description) over `members` members.
pub fn evaluate(
    classes: &[(DeviceClass, DeviceFile)],
    members: u32,
    seed: u64,
    controllers: &[ControllerKind],
    rates: &[f64],
    duration_s: f64,
) -> DeviceReport {
    let mut jobs = Vec::new();
    for (class, centre) in classes {
        for i in 0..members {
            let m = draw(*class, centre, i, seed, members > 1);
            for &k in controllers {
                for &r in rates {
                    jobs.push((m.clone(), k, r));
                }
            }
        }
    }
    let runs: Vec<(&'static str, u32, DeviceVerdict)> = jobs
        .par_iter()
        .map(|(m, k, r)| (m.class.name(), m.index, run_member(m, *k, *r, duration_s)))
        .collect();
    let mut rows = Vec::new();
    for (class, _) in classes {
        for &k in controllers {
            for &r in rates {
                let sel: Vec<&DeviceVerdict> = runs
                    .iter()
                    .filter(|(c, _, v)| {
                        *c == class.name() && v.controller == k.as_str() && v.ve_rate_hz == r
                    })
                    .map(|(_, _, v)| v)
                    .collect();
                let n = sel.len();
                let pct = |f: &dyn Fn(&DeviceVerdict) -> bool| {
                    100.0 * sel.iter().filter(|v| f(v)).count() as f64 / (n.max(1) as f64)
                };
                rows.push(ClassRow {
                    class: class.name(),
                    controller: k.as_str(),
                    ve_rate_hz: r,
                    runs: n,
                    errors: sel.iter().filter(|v| v.error.is_some()).count(),
                    passive_pct: pct(&|v| v.passive),
                    smooth_pct: pct(&|v| v.smooth),
                    max_penetration_median: quantile(
                        sel.iter().map(|v| v.max_penetration).collect(),
                        0.5,
                    ),
                    max_penetration_p95: quantile(
                        sel.iter().map(|v| v.max_penetration).collect(),
                        0.95,
                    ),
                    max_brake_step_work_j: sel
                        .iter()
                        .map(|v| v.max_brake_step_work_j)
                        .fold(f64::NEG_INFINITY, f64::max),
                });
            }
        }
    }
    DeviceReport {
        members,
        seed,
        duration_s,
        rows,
        runs,
    }
}

impl DeviceReport {
    /// The table `hapbrake evaluate --device` prints.
    pub fn table(&self) -> String {
        let mut s = format!(
            "device population: {} members per class, seed {}, {} s per run\n\
             {:<20} {:<9} {:>5} {:>5} {:>6} {:>9} {:>8} {:>14} {:>14}\n",
            self.members,
            self.seed,
            self.duration_s,
            "class",
            "control",
            "Hz",
            "runs",
            "faults",
            "passive%",
            "smooth%",
            "max pen p50",
            "max pen p95"
        );
        for r in &self.rows {
            if r.class == DeviceClass::KnobDetents.name() {
                // no wall: passivity only
                s.push_str(&format!(
                    "{:<20} {:<9} {:>5} {:>5} {:>6} {:>9.1} {:>8} {:>14} {:>14}\n",
                    r.class,
                    r.controller,
                    r.ve_rate_hz,
                    r.runs,
                    r.errors,
                    r.passive_pct,
                    "—",
                    "—",
                    "—"
                ));
                continue;
            }
            let unit = if r.class.starts_with("rotary") {
                "rad"
            } else {
                "mm"
            };
            let scale = if unit == "mm" { 1e3 } else { 1.0 };
            s.push_str(&format!(
                "{:<20} {:<9} {:>5} {:>5} {:>6} {:>9.1} {:>8.1} {:>10.4} {unit:<3} {:>10.4} {unit:<3}\n",
                r.class, r.controller, r.ve_rate_hz, r.runs, r.errors, r.passive_pct, r.smooth_pct,
                r.max_penetration_median * scale, r.max_penetration_p95 * scale
            ));
        }
        s
    }
}
