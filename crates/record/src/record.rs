//! [`Record`]: one control tick, the columns of every hapbrake CSV log in their order.

use hapbrake_core::fme::Region;
use serde::{Deserialize, Serialize};

use crate::field;

/// One control tick of a run: one row of a log.
///
/// The fields are the CSV columns, in order (serde's derive names them; [`COLUMNS`] is
/// the same list as text, checked by a test). Three groups:
///
/// 1. **The contract of docs/cli.md / DESIGN.md** (`t` … `contact`): what the controller
///    measured and computed, the brake torques acting, the hand force, the FME region,
///    γ and the contact flag. Every writer fills them.
/// 2. **The controller's internals and the simulator's truth** (`ve_contact` …
///    `max_outward_m`): the controller's columns are filled by both writers; the truth
///    columns (`true_x`, `penetration_m`, `slip1`, `qdot_true1`, `ref_x`,
///    `brake_work_j`, …) only by the simulator, which knows the true state.
/// 3. **The real-time loop's timing** (`tick` … `missed`): the tick index (both writers)
///    and the loop's timing (only `hapbrake run`).
///
/// A writer that does not know a float column writes an empty field; in memory it is NaN
/// (so an absent value can never be mistaken for a measured 0). `missed` is an `Option`
/// for the same reason. Booleans are written `0`/`1`; `region` as
/// [`Region::as_str`] (`none`, `full`, `approximate`, `active`).
///
/// `Record::default()` is all zeros (`false`, region `none`, tick 0, `missed` unknown);
/// a writer starts from [`Record::UNKNOWN`] instead, so that what it does not fill stays
/// empty.
///
/// Types follow the sources: what the `f32` controller measured or computed is `f32`
/// (its exact value survives the file), the simulator's physics and the time are `f64`.
///
/// For `sdof-spring` the columns mean: `x` the spring deflection, `vx` the imposed
/// velocity, `fve_x` f_ve, `fvec_x` f_vec, `energy` the box area's (brake's) energy and
/// `energy_n` the VE's energy.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Record {
    // --- 1. the contract -------------------------------------------------------------
    /// Time of the tick since the run's start, s.
    pub t: f64,
    /// Measured handle x, m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub x: f32,
    /// Measured handle y, m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub y: f32,
    /// Measured handle velocity x, m/s.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub vx: f32,
    /// Measured handle velocity y, m/s.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub vy: f32,
    /// Measured brake-shaft angle 1, rad.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub q1: f32,
    /// Measured brake-shaft angle 2, rad.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub q2: f32,
    /// Measured brake-shaft velocity 1 (θ̇B1), rad/s.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub qdot1: f32,
    /// Measured brake-shaft velocity 2 (θ̇B2), rad/s.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub qdot2: f32,
    /// Held F_ve x, N.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub fve_x: f32,
    /// Held F_ve y, N.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub fve_y: f32,
    /// F'_vec x (after α, before the torque limit: what the energy observers integrate), N.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub fvec_x: f32,
    /// F'_vec y, N.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub fvec_y: f32,
    /// α, the indirect controller's gain (1 for the basic interface).
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub alpha: f32,
    /// E (eq. 11), J.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub energy: f32,
    /// E_n (eq. 14), J.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub energy_n: f32,
    /// Brake torque on shaft 1, N·m: acting (simulator, averaged over the tick) or
    /// written to the brakes (`hapbrake run`; 0 when released).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub tau1: f64,
    /// Brake torque on shaft 2, N·m.
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub tau2: f64,
    /// Hand force x (F_hx), N: the simulator's true force, or the device's force sensor
    /// (empty without one).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub fh_x: f64,
    /// Hand force y (F_hy), N.
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub fh_y: f64,
    /// The FME region of the desired force.
    #[serde(default, with = "field::region")]
    pub region: Region,
    /// The approximation angle γ, degrees (empty when undefined).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub gamma_deg: f64,
    /// The handle is inside the wall: the true handle (simulator) or the measured one
    /// (`hapbrake run`, which does not know the true position).
    #[serde(default, with = "field::bit")]
    pub contact: bool,

    // --- 2. the controller's internals and the simulator's truth -------------------------
    /// The controller's held VE sample says contact.
    #[serde(default, with = "field::bit")]
    pub ve_contact: bool,
    /// True handle x, m (simulator).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub true_x: f64,
    /// True handle y, m (simulator).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub true_y: f64,
    /// True penetration, m (0 outside; simulator).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub penetration_m: f64,
    /// Signed depth of the true handle behind the wall surface, m (negative in free
    /// space; simulator).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub depth_m: f64,
    /// True handle velocity along the wall normal (into the wall positive), m/s
    /// (simulator).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub normal_velocity_m_s: f64,
    /// Arc-length position of the true handle along the wall, m (simulator).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub arc_m: f64,
    /// τ_vec 1 (force approximation, before α and the limit), N·m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub tau_vec1: f32,
    /// τ_vec 2, N·m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub tau_vec2: f32,
    /// τ_vec 2 after the torque limit but without α: what the basic interface commands
    /// (the paper's τ_vec2 in Fig. 13), N·m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub tau_vec_sat2: f32,
    /// τ'_vec 1 = α τ_vec 1 (before the limit), N·m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub tau_alpha1: f32,
    /// τ'_vec 2, N·m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub tau_alpha2: f32,
    /// Commanded torque 1 (after the limit), N·m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub tau_cmd1: f32,
    /// Commanded torque 2, N·m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub tau_cmd2: f32,
    /// Fraction of the tick brake 1 slipped (simulator).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub slip1: f64,
    /// Fraction of the tick brake 2 slipped (simulator).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub slip2: f64,
    /// True brake-shaft velocity 1, rad/s (simulator).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub qdot_true1: f64,
    /// True brake-shaft velocity 2, rad/s (simulator).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub qdot_true2: f64,
    /// The simulated hand's reference x, m.
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub ref_x: f64,
    /// The simulated hand's reference y, m.
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub ref_y: f64,
    /// Cumulative brake work, J (≤ 0; simulator).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub brake_work_j: f64,
    /// The controller reported a fault this tick (and released the brakes).
    #[serde(default, with = "field::bit")]
    pub fault: bool,
    /// Bounded controller: the largest outward normal displacement over the next tick its
    /// guarantee assumed, m (0 for the others; `hapbrake_core::controller::bounded`).
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub max_outward_m: f32,

    // --- 3. the loop's timing ----------------------------------------------------------
    /// The controller's tick index k (0 for the first tick).
    #[serde(default)]
    pub tick: u64,
    /// Wake-up lateness against the deadline, µs (`hapbrake run`).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub lateness_us: f64,
    /// Duration of `Device::read`, µs (`hapbrake run`).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub read_us: f64,
    /// Duration of the controller step and the safety checks, µs (`hapbrake run`).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub step_us: f64,
    /// Duration of `Device::write`, µs (`hapbrake run`).
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub write_us: f64,
    /// The tick ended after the next release time (`hapbrake run`; empty in the
    /// simulator, which has no deadlines).
    #[serde(default, with = "field::opt_bit")]
    pub missed: Option<bool>,
}

/// The columns of a log, in order: the header line of every hapbrake CSV log.
///
/// The first [`CONTRACT_COLUMNS`] are the contract of docs/cli.md; the names are the
/// field names of [`Record`] (a test checks that serde writes exactly this header).
pub const COLUMNS: [&str; 52] = [
    "t",
    "x",
    "y",
    "vx",
    "vy",
    "q1",
    "q2",
    "qdot1",
    "qdot2",
    "fve_x",
    "fve_y",
    "fvec_x",
    "fvec_y",
    "alpha",
    "energy",
    "energy_n",
    "tau1",
    "tau2",
    "fh_x",
    "fh_y",
    "region",
    "gamma_deg",
    "contact",
    "ve_contact",
    "true_x",
    "true_y",
    "penetration_m",
    "depth_m",
    "normal_velocity_m_s",
    "arc_m",
    "tau_vec1",
    "tau_vec2",
    "tau_vec_sat2",
    "tau_alpha1",
    "tau_alpha2",
    "tau_cmd1",
    "tau_cmd2",
    "slip1",
    "slip2",
    "qdot_true1",
    "qdot_true2",
    "ref_x",
    "ref_y",
    "brake_work_j",
    "fault",
    "max_outward_m",
    "tick",
    "lateness_us",
    "read_us",
    "step_us",
    "write_us",
    "missed",
];

/// How many of [`COLUMNS`] are the contract of docs/cli.md (`t` … `contact`).
pub const CONTRACT_COLUMNS: usize = 23;

impl Record {
    /// A record in which every float column is unknown (NaN, written empty), the booleans
    /// false, the region `none`, the tick 0 and `missed` unknown: what a writer starts
    /// from before it fills the columns it knows.
    pub const UNKNOWN: Record = Record {
        t: f64::NAN,
        x: f32::NAN,
        y: f32::NAN,
        vx: f32::NAN,
        vy: f32::NAN,
        q1: f32::NAN,
        q2: f32::NAN,
        qdot1: f32::NAN,
        qdot2: f32::NAN,
        fve_x: f32::NAN,
        fve_y: f32::NAN,
        fvec_x: f32::NAN,
        fvec_y: f32::NAN,
        alpha: f32::NAN,
        energy: f32::NAN,
        energy_n: f32::NAN,
        tau1: f64::NAN,
        tau2: f64::NAN,
        fh_x: f64::NAN,
        fh_y: f64::NAN,
        region: Region::None,
        gamma_deg: f64::NAN,
        contact: false,
        ve_contact: false,
        true_x: f64::NAN,
        true_y: f64::NAN,
        penetration_m: f64::NAN,
        depth_m: f64::NAN,
        normal_velocity_m_s: f64::NAN,
        arc_m: f64::NAN,
        tau_vec1: f32::NAN,
        tau_vec2: f32::NAN,
        tau_vec_sat2: f32::NAN,
        tau_alpha1: f32::NAN,
        tau_alpha2: f32::NAN,
        tau_cmd1: f32::NAN,
        tau_cmd2: f32::NAN,
        slip1: f64::NAN,
        slip2: f64::NAN,
        qdot_true1: f64::NAN,
        qdot_true2: f64::NAN,
        ref_x: f64::NAN,
        ref_y: f64::NAN,
        brake_work_j: f64::NAN,
        fault: false,
        max_outward_m: f32::NAN,
        tick: 0,
        lateness_us: f64::NAN,
        read_us: f64::NAN,
        step_us: f64::NAN,
        write_us: f64::NAN,
        missed: None,
    };
}
