#![no_std]
#![forbid(unsafe_code)]
//! # hapbrake-core
//!
//! The control math of Cho, Song & Kim, *Energy-Based Control of a Haptic Device Using
//! Brakes* (IEEE Trans. SMC-B 37(1), 2007), for haptic devices whose actuators are
//! electric brakes. `#![no_std]`, no allocation, no `unsafe`, panic-free: the same code
//! runs in the simulator, behind the Linux drivers and inside Cortex-M4F firmware.
//!
//! ## Map from the paper to the code
//!
//! | paper | here |
//! |---|---|
//! | eq. 1a/1b passive constraint (Karnopp) | [`constraint::passive_constraint`] |
//! | eq. 2, 3 two-link `J⁻ᵀ` | [`kinematics::TwoLink`] |
//! | eq. 17, 18 coupled tendon drive | [`kinematics::CoupledTendon`] |
//! | eq. 4 reference forces | [`fme::ReferenceForces`] |
//! | Fig. 1, 2 FME regions, γ | [`fme::approximate`] |
//! | eq. 5, 11 energy; eq. 12, 14 normal energy | [`energy::EnergyObserver`] |
//! | Fig. 4, 5 SDOF interface | [`sdof::Sdof`] |
//! | eq. 10 direct control | [`controller::direct_alpha`] |
//! | eq. 15, 16 indirect control, 4-step algorithm | [`controller::indirect_alpha`], [`controller::Controller::step`] |
//! | beyond the paper: eq. 16 with a per-tick energy bound; ΔE_nd from the device | [`controller::bounded`], [`device::delta_e_nd`] |
//! | Sec. V spring wall at its own rate | [`env::PlaneWall`], `ControllerConfig::ve_divider` |
//! | beyond the paper: any shape, the FME as a projection onto the cone of displayable forces | [`shape`], [`cone`], [`kinematics`] (knob, linear, spatial, PTER) |
//!
//! Beyond the paper: [`guard`] (passivity as a runtime check) and [`plausibility`] (is a
//! sensor reading physically possible: NaN, jumps, speed, workspace), run on every tick
//! by the host's real-time loop and available to a firmware.
//!
//! ## Layers
//!
//! Each module uses only modules of the layers below it, so the core has no import
//! cycle (`.ci/modcycles.py` checks it): the leaves ([`vector`], [`number`], [`trig`],
//! [`name`], [`invalid`], [`constraint`], [`energy`], [`scene_report`] (what a scene's
//! sample found), [`env`](mod@env) (the [`Environment`] trait and the walls), [`sdof`],
//! [`plausibility`]) → [`scene`] (the shapes and their proxy, an [`Environment`]) →
//! [`any_env`] ([`AnyEnvironment`], the run-time choice of a wall or a scene) →
//! [`shape`] (the vector types and the per-tick linear algebra, the paper's [`Planar`] in
//! `shape/planar.rs`) → [`fme`] (the force approximation and its trait
//! [`fme::Approximate`]) → [`cone`] (that trait for every [`Dims<N, M>`](Dims)) →
//! [`kinematics`] → [`device`] (the description, and ΔE_nd from it) → [`controller`] →
//! [`guard`]. A lower module's function that a higher one presents keeps its old path
//! there as a re-export (`kinematics::inverse_transpose`, `fme::saturate`,
//! `controller::bounded::{saturation_alpha, box_remainder}`, `controller::delta_e_nd`,
//! `scene::{ShapeId, SceneContact, SceneReport, MAX_ACTIVE}`).
//!
//! ## Any device: the shape
//!
//! The controllers run on any brake device with n = 1, 2 or 3 task-space degrees of
//! freedom and m = 1 … 4 brakes (m ≥ n; docs/devices.md has the math and the models). The
//! design is a small trait, not const generics over arrays:
//!
//! - [`Vector`] is implemented for `f32` and glam's `Vec2`, `Vec3`, `Vec4`: a task-space
//!   vector has n components, a per-brake vector m. Its operators are glam's
//!   (component-wise IEEE arithmetic, the same bits on the host and a Cortex-M4F); its
//!   component-combining methods are written out left to right, so glam's SIMD back end
//!   cannot reorder them.
//! - [`Shape`] names a device's vector types (task, per brake), its Jacobian, its
//!   generators `G` (the force of one N·m of each brake, `J⁻ᵀ` for m = n) and the
//!   per-tick linear algebra that depends on them: the singularity test and `J⁻ᵀ`, the
//!   force approximation, the torque limit. A [`Kinematics`] model names its `Shape`, and
//!   [`Controller<K, E>`](controller::Controller) takes every type from it:
//!   `Sensors<S>`, `TickOutput<S>`, `ControllerConfig<J>`, `Contact<V>`.
//! - [`Planar`] is the paper's shape on `Vec2` / `Mat2`, and its methods are the code that
//!   computed it before the core was generic (`fme::approximate`,
//!   `kinematics::inverse_transpose`, `fme::saturate`, `bounded::saturation_alpha`): the
//!   2-DOF / 2-brake path is the same arithmetic, bit for bit (`tests/golden.rs`: every tick
//!   of every controller against digests printed before the change) and no slower.
//!   [`Dims<N, M>`](Dims) is every other shape, on `[Task; N]` Jacobian columns and
//!   `[Task; M]` generators, with the force approximation of [`cone`] — the projection onto
//!   the cone of displayable forces, which for n = m = 2 is the paper's rule and, run on
//!   the paper's device, gives its result bit for bit (`tests/shapes.rs`).
//! - Every generic type defaults to the paper's shape (`Sensors` is `Sensors<Planar>`,
//!   `BrakeCommand` is `BrakeCommand<Vec2>`, …), so code written for the paper's device
//!   reads as before; generic code over it names the shape
//!   (`K: Kinematics<Shape = Planar>`).
//!
//! Why a trait: bit identity of the paper's path is easiest when its instance keeps
//! glam's `Mat2` and the paper's functions, and the associated types let one `Controller`
//! serve a knob's scalars and a spatial arm's `Vec3` without padding either to a common
//! size. A new model is two files and a new shape one ([`kinematics::Kinematics`],
//! [`shape`] say how).
//!
//! ```
//! use hapbrake_core::{Controller, ControllerConfig, PlaneWall, Sensors, SpatialArm, Vec3};
//!
//! // the 3-DOF MR-brake arm: waist, shoulder, radial slider (a linear brake, m)
//! let arm = SpatialArm { ratio: Vec3::new(0.1, 0.125, 1.0), r0: 0.15, stroke: 0.15, height: 0.0 };
//! let floor = PlaneWall::new(Vec3::new(0.0, 0.0, 0.05), -Vec3::Z, 2.0e4, 0.0); // solid below 5 cm
//! let mut ctrl = Controller::new(arm, floor, ControllerConfig::PAPER.uniform::<Vec3>())?;
//! use hapbrake_core::Kinematics;
//! let q0 = arm.inverse(Vec3::new(0.2, 0.0, 0.049), ()).expect("reachable");
//! let q1 = arm.inverse(Vec3::new(0.2, 0.0, 0.048), ()).expect("reachable");
//! let qdot = (q1 - q0) / 0.001;
//! ctrl.step(&Sensors { q: q0, qdot, ..Sensors::default() });
//! let out = ctrl.step(&Sensors { q: q1, qdot, ..Sensors::default() });
//! assert!(out.contact.in_contact && out.command.enable);
//! // pushing down: the shoulder brake resists (its shaft turns the elevation down)
//! assert!(out.command.torque.y * qdot.y <= 0.0 && out.command.torque != Vec3::ZERO);
//! # Ok::<(), hapbrake_core::Invalid>(())
//! ```
//!
//! ## The device description
//!
//! What a device is — its kinematics, brake limits, gains and lag, encoders and optional
//! sensors — is a [`DeviceModel`] ([`device::model`]); the paper's is
//! [`DeviceModel::PAPER`], defined once here for the configuration, the simulator and the
//! firmware.
//!
//! ## Data flow
//!
//! `Device::read() → Sensors` → [`Controller::step`] `→ TickOutput { command, … }` →
//! `Device::write(&command)`. Time is passed in as the configured period; the crate owns
//! no clock and does no I/O.
//!
//! ## Example: a controller built and stepped
//!
//! The paper's device and wall; the handle is put 0.1 mm inside the wall (sensor values
//! made up from handle positions with [`Kinematics::inverse`]) and moved 0.1 mm deeper:
//! the indirect controller brakes and reports the FME region it used.
//!
//! ```
//! use hapbrake_core::{
//!     Controller, ControllerConfig, ControllerKind, CoupledTendon, Elbow, Kinematics,
//!     PlaneWall, Region, Sensors, Vec2,
//! };
//!
//! let arm = CoupledTendon::PAPER;
//! let wall = PlaneWall::paper(); // y = 0.2 m, 1e7 N/m, free space below
//! let cfg = ControllerConfig::builder()
//!     .kind(ControllerKind::Indirect)
//!     .rate_hz(1000.0)
//!     .ve_rate_hz(100.0)
//!     .build()?;
//! let mut ctrl = Controller::new(arm, wall, cfg)?;
//!
//! // two ticks: 0.1 mm inside the wall, then 0.2 mm
//! let q0 = arm.inverse(Vec2::new(0.1, 0.2001), Elbow::Negative).expect("reachable");
//! let q1 = arm.inverse(Vec2::new(0.1, 0.2002), Elbow::Negative).expect("reachable");
//! let qdot = (q1 - q0) / cfg.period_s; // what differencing the encoders gives
//! ctrl.step(&Sensors { q: q0, qdot, ..Sensors::default() });
//! let out = ctrl.step(&Sensors { q: q1, qdot, ..Sensors::default() });
//!
//! assert!(out.contact.in_contact);
//! assert!(out.command.enable);                   // brakes engaged…
//! assert!(out.command.torque.abs().max_element() <= 0.565); // …within their limit
//! assert_ne!(out.region, Region::None);
//! assert!(out.fault.is_none());
//! # Ok::<(), hapbrake_core::Invalid>(())
//! ```
//!
//! ## Scalar type: `f32`
//!
//! [`Real`] is `f32`: the Cortex-M4F has a single-precision FPU and no double-precision
//! one, so `f64` would link soft-float routines and cost ~20–50× per operation. Is single
//! precision enough at the paper's 10⁷ N/m? Position near 0.2 m has an `f32` spacing of
//! 1.5·10⁻⁸ m, i.e. 0.15 N of wall force — three orders of magnitude finer than one count
//! of a 16384-count encoder behind the k1 = 0.2 reduction (≈1.1·10⁻⁵ m at the handle,
//! 115 N). Energies are the risky part: per-tick increments of 10⁻⁶ J against totals of
//! 10⁻¹ J, so the observers use compensated (Neumaier) sums. The test
//! `f32_is_precise_enough_at_paper_stiffness` runs the wall at 10⁷ N/m for 10 s in `f32`
//! against an `f64` reference of the same arithmetic and bounds the difference.
//!
//! ## Panic contract
//!
//! No function in this crate panics, for any input: clippy denies `unwrap`, `expect`,
//! `panic!`, indexing and overflowing arithmetic here. Non-finite inputs give released
//! brakes and a reported fault ([`controller::StepFault`]), never NaN torques; singular
//! configurations give [`kinematics::Singular`].

pub mod any_env;
pub mod cone;
pub mod constraint;
pub mod controller;
pub mod device;
pub mod energy;
pub mod env;
pub mod fme;
pub mod guard;
pub mod invalid;
pub mod kinematics;
pub mod name;
pub mod number;
pub mod plausibility;
pub mod scene;
pub mod scene_report;
pub mod sdof;
pub mod shape;
pub mod trig;
pub mod vector;

/// The scalar type of the control math (see the crate doc for why `f32`).
pub type Real = f32;

pub use any_env::{AnyEnvironment, EnvironmentType};
pub use controller::{
    Controller, ControllerConfig, ControllerConfigBuilder, ControllerKind, StepFault, TickOutput,
};
pub use device::{
    BrakeCommand, Device, DeviceError, DeviceInfo, DeviceModel, ErrorKind, SensorSet, Sensors,
    JOINTS, MAX_BRAKES,
};
pub use env::{CircleWall, Contact, Detents, Environment, PlaneWall, SurfaceShape};
pub use fme::{Approximation, Region};
pub use glam::{Mat2, Vec2, Vec3, Vec4};
pub use invalid::{Invalid, Value};
pub use kinematics::{
    AnyKinematics, CoupledTendon, Elbow, Kinematics, KinematicsType, Linear, Redundant, Rotary,
    SerialChain, Singular, SpatialArm, TwoLink,
};
pub use name::UnknownName;
pub use shape::{Dims, Knob, Planar, Planar4, Shape, Spatial};
pub use vector::Vector;
