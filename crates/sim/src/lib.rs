//! # hapbrake-sim
//!
//! A simulator for haptic devices that use electric brakes: the arm's rigid-body
//! dynamics, brakes as real friction elements, hands that stand for people, the sensors of
//! a real device, the paper's scenarios, the metrics that compare controllers, and seeded
//! populations of devices and hands to judge them on. It is how
//! controllers are evaluated before hardware exists, what `hapbrake run --backend sim`
//! drives, and what the property tests exercise the whole loop with.
//!
//! ## Design
//!
//! | module | what |
//! |---|---|
//! | [`arm`] | Lagrangian dynamics of the coupled tendon drive and the plain two-link arm in brake-shaft coordinates (`f64`): link, handle and rotor inertia, Coriolis terms |
//! | [`axis_body`], [`pter_body`] | the bodies of the 1-DOF devices and of PTER's arm (issue 19) |
//! | [`mechanism`] | any device's kinematics in f64 (the plant's ground truth) |
//! | [`friction_n`] | exact stick–slip of m ≤ 4 brakes on n ≤ 3 shafts |
//! | [`device_sim`] | the simulator, hand, scenarios and verdict of any device (`evaluate --device`) |
//! | [`device_plant`] | any device as a lockstep plant: m brake torques in, m encoder counts out, one period per step (`emulate --device`) |
//! | [`device_population`] | the per-class populations and their table |
//! | [`body`] | [`body::Body`]: the rigid-body dynamics (mass matrix, bias force, potential energy) of any device model in its coordinate shafts, one implementation per model |
//! | [`spatial_arm`] | [`spatial_arm::SpatialBody`]: the 3-DOF spatial arm's (`spatial-rrp`: waist, shoulder, radial slider) rigid-body dynamics under gravity, a [`body::Body`] (cross-checked against MuJoCo) |
//! | [`brake`] | amplifier, current-to-torque gain, first-order lag, and the exact stick/slip solve for two coupled Coulomb brakes (no creep, never positive work) |
//! | [`hand`] | the wall's surface and a force-limited spring–damper hand following a reference that approaches, presses into and moves along it (plane or circle) |
//! | [`person`] | the hand model of `sim.hand.model` put together from the following three |
//! | [`grasp`] | (a) the arm behind the hand: a second body of 0.5–2 kg holding the handle through the grasp |
//! | [`push`] | (b) a normal push regulated toward a force from what was felt a reaction time ago, with a limited bandwidth, less when the wall yields |
//! | [`intent`] | (c) tangential intent that slows while the handle sticks |
//! | [`sim`] | [`Simulator`] (lockstep `step(command) → Sensors`, 10 physics steps per 1 kHz tick, symplectic Euler in canonical coordinates with exact stick–slip), external loads, encoder quantisation and differenced velocity, the force/torque sensor |
//! | [`device`] | [`SimDevice`]: the simulator behind `hapbrake_core::Device` (the scenarios' device and `hapbrake run --backend sim`'s) |
//! | [`truth`] | [`Truth`]: the true state after each period, and its log columns |
//! | [`error`] | [`SimError`] |
//! | [`scenario`] | named presets (`sdof-spring`, `wall-following`, `tilted-wall`, `curved-wall`), the closed loop with `hapbrake_core::Controller`, per-tick [`Record`]s, CSV, [`Metrics`] |
//! | [`scene`] | runs in a scene: the log's scene columns, the pop-through judge (a proxy that follows the true handle at 1 kHz) and the scene's metrics |
//! | [`scenes`] | a population of scenes: the population's members, each in one of a list of scenes placed and stiffened at random (`hapbrake evaluate --scenes`) |
//! | [`params`] | [`SimParams`], the `[sim]` table: every value the paper does not give, documented with its source (its schema is hapbrake-config's, re-exported here) |
//! | [`population`] | seeded members (device × hand × wall) drawn from documented ranges |
//! | [`verdict`] | one run of one member judged: passive, smooth, penetration, the hand's forces per γ, the bounded controller's assumption |
//! | [`stats`] | Wilson score intervals, quantiles, paired comparisons, the paper's claim (3) |
//! | [`table`] | the human-readable table of a population's report (`hapbrake evaluate`) |
//! | [`evaluation`] | a population evaluation: every controller on every member at every VE rate on all cores, judged and summarised (`hapbrake evaluate`, Python's `hapbrake.evaluate`) |
//!
//! The device description the simulator shares with real devices (kinematics, brake
//! limits, gains and lag, encoder resolution, which sensors are fitted) is a
//! [`hapbrake_core::DeviceModel`] (core's, re-exported here as [`DeviceModel`] until the
//! callers have moved); the configuration builds it from a file.
//!
//! ## Numbers
//!
//! Physics in `f64`, the controller in the core's `f32`, as on a microcontroller. The
//! 10 s wall-following scenario (100 000 physics steps, 10 000 control ticks) takes
//! ≈ 11–14 ms on one core (`cargo bench --bench sim`; 2–3 friction solves per physics step
//! for the symplectic integrator's implicit term). docs/reproduction.md compares the
//! paper's figures with ours and explains the two values tuned for the simulated device,
//! [`PRESET_DELTA_E_ND`] and [`PRESET_VELOCITY_DEADBAND`].
//!
//! ## Panic contract
//!
//! Constructors validate and return [`SimError`] naming the parameter; stepping returns
//! [`SimError::Diverged`] rather than producing NaN; nothing here panics on bad input.

pub mod arm;
pub mod axis_body;
pub mod body;
pub mod brake;
pub mod device;
pub mod device_plant;
pub mod device_population;
pub mod device_sim;
pub mod error;
pub mod evaluation;
pub mod friction_n;
pub mod grasp;
pub mod hand;
pub mod intent;
pub mod mechanism;
pub mod params;
pub mod person;
pub mod plant_device;
pub mod population;
pub mod pter_body;
pub mod push;
pub mod scenario;
pub mod scene;
pub mod scenes;
pub mod sim;
pub mod spatial_arm;
pub mod stats;
pub mod table;
pub mod truth;
pub mod verdict;

pub use device::SimDevice;
pub use error::SimError;
pub use params::{ArmParams, BrakeParams, HandModel, HandParams, SensorParams, SimParams};
pub use scenario::{
    Metrics, Record, RunOutput, Scenario, ScenarioName, PRESET_DELTA_E_ND, PRESET_VELOCITY_DEADBAND,
};
pub use sim::{DeviceModel, ExternalLoad, Simulator};
pub use truth::Truth;
