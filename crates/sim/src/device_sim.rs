//! The simulator of any brake device (issue 19): a [`Body<N>`] with m brakes, each a
//! lagged Coulomb friction element with exact stick–slip on its own shaft
//! ([`crate::friction_n`]), encoders quantising every brake shaft, a force-limited
//! spring–damper hand in task space following a reference into and along a wall, and
//! core's generic [`Controller`] closing the loop at 1 kHz with the VE at 100 or 20 Hz.
//! The paper's device keeps its own simulator ([`crate::sim`]); nothing here is on its path.
//!
//! ## One physics step (`dt` = 0.25 ms, 4 per control tick)
//!
//! 1. The hand force `F = sat(K (r − x) + B (ṙ − ẋ))` at the handle `x(q)`, `ẋ = J q̇`,
//!    its normal and tangential components limited separately (as [`crate::hand`]).
//! 2. The free velocity `v_f = q̇ + dt M(q)⁻¹ (Jᵀ F − c(q, q̇))` (semi-implicit Euler).
//! 3. Each brake's capacity follows its command through [`crate::brake::Brake`]'s lag
//!    (the same amplifier and first-order lag as the paper's brakes, reused unchanged).
//! 4. The friction step gives `v⁺` exactly ([`crate::friction_n`]; the brakes' work in the
//!    step, which is `≤ 0`, is recorded and its maximum reported), then `q += dt v⁺`.
//!
//! ## The controller's inputs
//!
//! Every brake shaft's angle `q_i = a_i · q_c` is quantised by its encoder (floor to a
//! count), its velocity is the difference of two readings over the 1 ms tick, the hand
//! force is measured at the handle, and the hand torque on shaft i is `a_i · (Jᵀ F)` (for
//! a coordinate shaft its component of `Jᵀ F`, what the paper's torque sensors read).
//! `ΔE_nd` is the device's own (core's `auto_delta_e_nd`, the bounded controller's
//! "auto", for every controller), the velocity deadband 1.3 counts per tick (the
//! simulated paper device's choice, docs/reproduction.md), the torque limits the brakes'.
//!
//! ## The verdict (as [`crate::verdict`])
//!
//! passive: `min E_n ≥ −|ΔE_nd| · ticks`; smooth: at most one separation deeper than the
//! class's threshold (0.1 mm, or 1 mrad for a knob) after the first contact; the maximum
//! penetration into the wall (m or rad).

#![allow(
    clippy::indexing_slicing,
    reason = "dense N × N and M × N arrays of const-generic size, indexed by loop variables \
              bounded by those sizes (0..N, 0..M, 0..k with k ≤ N): in bounds by construction"
)]

use hapbrake_core::device::delta_e_nd::auto_delta_e_nd;
use hapbrake_core::kinematics::{JointOf, TaskOf};
use hapbrake_core::{
    Controller, ControllerConfig, ControllerKind, Environment, Kinematics, Real, Sensors, Vector,
};
use serde::Serialize;

use crate::body::Body;
use crate::brake::Brake;
use crate::friction_n;
use crate::mechanism::Mechanism;

/// Physics steps per 1 ms control tick.
pub const SUBSTEPS: u32 = 4;
/// The control period, s.
pub const PERIOD_S: f64 = 0.001;

/// One brake of a simulated device.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BrakeSpec {
    /// Torque limit, N·m (N for a linear brake).
    pub limit: f64,
    /// Lag time constant, s.
    pub time_constant_s: f64,
    /// Encoder resolution on the shaft, rad (m) per count.
    pub resolution: f64,
    /// Residual drag with no current, N·m (N).
    pub residual: f64,
    /// True gain over the nominal one (1: exact).
    pub gain_error: f64,
}

/// The hand: a force-limited spring–damper in task space (task units: N/m or N·m/rad).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TaskHand {
    /// Stiffness, N/m (N·m/rad).
    pub stiffness: f64,
    /// Damping, N·s/m (N·m·s/rad).
    pub damping: f64,
    /// Limit of the force along the wall's normal, N (N·m).
    pub max_normal: f64,
    /// Limit of the force along the wall, N (unused in 1-D).
    pub max_tangential: f64,
}

/// The reference the hand follows, in the wall's frame: it starts `gap` in front of the
/// surface point `p`, approaches along the normal `n` at `approach_speed` until it is
/// `press_depth` behind the surface, dwells `dwell_s`, then moves along `t` at
/// `tangential_speed` for `path_length` (1-D: stays), and in the last `retreat_s` of the
/// run backs out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<const N: usize> {
    /// A point of the wall's surface where the approach meets it.
    pub point: [f64; N],
    /// Unit normal into the wall.
    pub normal: [f64; N],
    /// Unit tangent (zero in 1-D).
    pub tangent: [f64; N],
    /// Start distance in front of the surface.
    pub gap: f64,
    /// Approach speed (per s).
    pub approach_speed: f64,
    /// Depth of the reference behind the surface while pressing.
    pub press_depth: f64,
    /// Dwell before sliding, s.
    pub dwell_s: f64,
    /// Speed along the wall (per s).
    pub tangential_speed: f64,
    /// Length of the slide along the wall, after which the reference stops (m).
    pub path_length: f64,
    /// Length of the run, s.
    pub duration_s: f64,
    /// The final retreat's duration, s.
    pub retreat_s: f64,
}

impl<const N: usize> Reference<N> {
    /// `(r(t), ṙ(t))`.
    pub fn at(&self, t: f64) -> ([f64; N], [f64; N]) {
        let reach = (self.gap + self.press_depth) / self.approach_speed;
        let t_slide = reach + self.dwell_s;
        let t_back = self.duration_s - self.retreat_s;
        let (d, dd) = if t < reach {
            (-self.gap + self.approach_speed * t, self.approach_speed)
        } else if t < t_back {
            (self.press_depth, 0.0)
        } else {
            let back = (self.gap + self.press_depth) / self.retreat_s.max(1e-9);
            (self.press_depth - back * (t - t_back), -back)
        };
        let t_end = t.min(t_back);
        let slid = self.tangential_speed * (t_end - t_slide);
        let (s, ds) = if t_end <= t_slide {
            (0.0, 0.0)
        } else if slid >= self.path_length {
            (self.path_length, 0.0)
        } else {
            (
                slid,
                if t < t_back {
                    self.tangential_speed
                } else {
                    0.0
                },
            )
        };
        (
            core::array::from_fn(|i| self.point[i] + d * self.normal[i] + s * self.tangent[i]),
            core::array::from_fn(|i| dd * self.normal[i] + ds * self.tangent[i]),
        )
    }
}

/// The verdict on one run of one device.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DeviceVerdict {
    /// Controller.
    pub controller: &'static str,
    /// VE rate, Hz.
    pub ve_rate_hz: f64,
    /// ΔE_nd used, J.
    pub delta_e_nd: f64,
    /// Ticks run.
    pub ticks: u64,
    /// min E_n, J.
    pub min_energy_n: f64,
    /// `min E_n ≥ −|ΔE_nd| · ticks`.
    pub passive: bool,
    /// Separations deeper than the threshold after the first contact.
    pub separations_over: u64,
    /// At most one such separation.
    pub smooth: bool,
    /// Max penetration into the wall, m (rad).
    pub max_penetration: f64,
    /// Whether the handle ever touched the wall.
    pub contact: bool,
    /// The largest work the brakes did in one physics step, J (≤ 0 always: the check).
    pub max_brake_step_work_j: f64,
    /// Total work of the brakes, J.
    pub brake_work_j: f64,
    /// A fault the controller reported, if any (the run then stops).
    pub error: Option<String>,
}

impl DeviceVerdict {
    /// The verdict of `kind` at `ve_rate_hz` before its run: nothing measured, not passive,
    /// not smooth, no error (a run fills it; a run that cannot start sets `error`).
    pub fn before_run(kind: ControllerKind, ve_rate_hz: f64) -> DeviceVerdict {
        DeviceVerdict {
            controller: kind.as_str(),
            ve_rate_hz,
            delta_e_nd: 0.0,
            ticks: 0,
            min_energy_n: 0.0,
            passive: false,
            separations_over: 0,
            smooth: false,
            max_penetration: 0.0,
            contact: false,
            max_brake_step_work_j: 0.0,
            brake_work_j: 0.0,
            error: None,
        }
    }
}

/// A whole simulated device of `N` DOF and `M` brakes.
pub struct DeviceSim<'a, K, B, Mc, E, const N: usize, const M: usize> {
    /// Core's kinematics (the controller's).
    pub kinematics: K,
    /// The body.
    pub body: &'a B,
    /// The f64 kinematics (the plant's).
    pub mechanism: &'a Mc,
    /// The environment the controller renders.
    pub env: E,
    /// The brakes.
    pub brakes: [BrakeSpec; M],
    /// The hand.
    pub hand: TaskHand,
    /// The hand's reference.
    pub reference: Reference<N>,
    /// The initial coordinate-shaft positions.
    pub q0: [f64; N],
    /// Separation threshold for "smooth", task units.
    pub separation_threshold: f64,
    /// Whether the penetration is judged against `reference`'s plane (false: detents,
    /// where only passivity is judged).
    pub wall: bool,
}

fn mat_t_vec<const N: usize>(j: &[[f64; N]; N], f: &[f64; N]) -> [f64; N] {
    core::array::from_fn(|s| (0..N).map(|t| j[t][s] * f[t]).sum())
}

fn mat_vec<const N: usize>(j: &[[f64; N]; N], v: &[f64; N]) -> [f64; N] {
    core::array::from_fn(|t| (0..N).map(|s| j[t][s] * v[s]).sum())
}

fn dot<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl<K, B, Mc, E, const N: usize, const M: usize> DeviceSim<'_, K, B, Mc, E, N, M>
where
    K: Kinematics + Copy,
    B: Body<N>,
    Mc: Mechanism<N, M>,
    E: Environment<Task = TaskOf<K>> + Copy,
{
    /// ΔE_nd of this device at its start configuration: `−κ min_i F_i δ_i` over the
    /// coordinate shafts (core's `auto_delta_e_nd`), or `None` where it is undefined.
    pub fn delta_e_nd(&self) -> Option<f64> {
        let j = self.mechanism.jacobian(self.q0);
        let jit = inverse_transpose(&j)?;
        let mut best: Option<f64> = None;
        for i in 0..N {
            let col: [f64; N] = core::array::from_fn(|t| j[t][i]);
            let g: [f64; N] = core::array::from_fn(|t| jit[t][i]);
            let res = self.brakes[i].resolution * dot(&col, &col).sqrt();
            let force = self.brakes[i].limit * dot(&g, &g).sqrt();
            let e = f64::from(auto_delta_e_nd(res as Real, force as Real).ok()?);
            best = Some(best.map_or(e, |b: f64| b.max(e)));
        }
        best
    }

    /// The controller configuration of `kind` at `ve_rate_hz` (dividing 1000) on this
    /// device, and ΔE_nd (J) it uses: the brakes' limits, resolutions and slowest lag,
    /// a velocity deadband of 1.3 encoder steps per tick, the paper's 1 kHz. `Err` names
    /// why ΔE_nd is undefined. One home: [`DeviceSim::run`] and `hapbrake run --device`.
    pub fn controller_config(
        &self,
        kind: ControllerKind,
        ve_rate_hz: f64,
    ) -> Result<(ControllerConfig<JointOf<K>>, f64), String> {
        let Some(den) = self.delta_e_nd() else {
            return Err("ΔE_nd undefined at the start configuration".into());
        };
        let res = JointOf::<K>::from_fn(|i| self.brakes[i].resolution as Real);
        let cfg = ControllerConfig {
            kind,
            period_s: PERIOD_S as Real,
            ve_divider: (1000.0 / ve_rate_hz).round() as u32,
            delta_e_nd: den as Real,
            torque_limit: JointOf::<K>::from_fn(|i| self.brakes[i].limit as Real),
            velocity_deadband: JointOf::<K>::from_fn(|i| {
                (1.3 * self.brakes[i].resolution / PERIOD_S) as Real
            }),
            encoder_resolution: res,
            brake_time_constant_s: self
                .brakes
                .iter()
                .fold(0.0f64, |m, b| m.max(b.time_constant_s))
                as Real,
        };
        Ok((cfg, den))
    }

    /// Run `kind` at `ve_rate_hz` (dividing 1000).
    pub fn run(&self, kind: ControllerKind, ve_rate_hz: f64) -> DeviceVerdict {
        let mut v = DeviceVerdict::before_run(kind, ve_rate_hz);
        let (cfg, den) = match self.controller_config(kind, ve_rate_hz) {
            Ok(c) => c,
            Err(e) => {
                v.error = Some(e);
                return v;
            }
        };
        v.delta_e_nd = den;
        let mut c = match Controller::new(self.kinematics, self.env, cfg) {
            Ok(c) => c,
            Err(e) => {
                v.error = Some(format!("controller: {e:?}"));
                return v;
            }
        };
        let a = self.mechanism.transmission();
        let mut st = PlantState::new(&self.brakes, self.q0);
        let ticks = (self.reference.duration_s / PERIOD_S).round() as u64;
        let mut first_contact = false;
        let mut in_contact = false;
        let mut gap_max = 0.0f64;
        let mut min_en = 0.0f64;
        for tick in 0..ticks {
            // measure
            let meas = st.measure(&self.brakes, &a);
            let vel: [f64; M] = match st.prev_meas {
                Some(p) => core::array::from_fn(|i| (meas[i] - p[i]) / PERIOD_S),
                None => [0.0; M],
            };
            st.prev_meas = Some(meas);
            let tau_h = st.hand_torque(self.mechanism, &a);
            let force = st.force;
            let s = Sensors::<K::Shape> {
                timestamp_us: tick.saturating_mul(1000),
                q: JointOf::<K>::from_fn(|i| meas[i] as Real),
                qdot: JointOf::<K>::from_fn(|i| vel[i] as Real),
                hand_torque: Some(JointOf::<K>::from_fn(|i| tau_h[i] as Real)),
                hand_force: Some(TaskOf::<K>::from_fn(|i| force[i] as Real)),
            };
            let out = c.step(&s);
            min_en = min_en.min(f64::from(out.energy_n));
            if let Some(f) = out.fault {
                v.error = Some(format!("tick {tick}: {f:?}"));
                v.ticks = tick;
                break;
            }
            let cmd: [f64; M] = core::array::from_fn(|i| {
                if out.command.enable {
                    f64::from(out.command.torque.get(i)).abs()
                } else {
                    0.0
                }
            });
            if let Err(e) = st.tick(
                self.body,
                self.mechanism,
                &self.hand,
                &self.reference,
                &a,
                &cmd,
                &mut v.max_brake_step_work_j,
                &mut v.brake_work_j,
            ) {
                v.error = Some(e.into());
                return v;
            }
            let q = st.q;
            // the verdict's ground truth, once per tick
            if self.wall {
                let x = self.mechanism.position(q);
                let d: [f64; N] = core::array::from_fn(|i| x[i] - self.reference.point[i]);
                let pen = dot(&d, &self.reference.normal);
                v.max_penetration = v.max_penetration.max(pen);
                if pen > 0.0 {
                    if !in_contact && first_contact && gap_max > self.separation_threshold {
                        v.separations_over = v.separations_over.saturating_add(1);
                    }
                    first_contact = true;
                    in_contact = true;
                    gap_max = 0.0;
                } else {
                    in_contact = false;
                    gap_max = gap_max.max(-pen);
                }
            }
            v.ticks = tick.saturating_add(1);
        }
        // a separation still open at the end counts if deep
        if first_contact && !in_contact && gap_max > self.separation_threshold {
            v.separations_over = v.separations_over.saturating_add(1);
        }
        v.contact = first_contact;
        v.min_energy_n = min_en;
        v.passive = v.error.is_none() && min_en >= -den.abs() * v.ticks as f64;
        v.smooth = v.error.is_none() && v.separations_over <= 1;
        v
    }
}

fn friction_n_mat_vec<const N: usize>(m: &[[f64; N]; N], v: &[f64; N]) -> [f64; N] {
    core::array::from_fn(|r| dot(&m[r], v))
}

/// `J⁻ᵀ` (`None`: singular).
fn inverse_transpose<const N: usize>(j: &[[f64; N]; N]) -> Option<[[f64; N]; N]> {
    let inv = friction_n::inverse(j)?;
    Some(core::array::from_fn(|r| {
        core::array::from_fn(|c| inv[c][r])
    }))
}

/// The hand's force at the handle `x` moving at `xd` at time `t` s: `sat(K (r − x) +
/// B (ṙ − ẋ))`, its normal and tangential components limited separately.
fn hand_force<const N: usize>(
    h: &TaskHand,
    reference: &Reference<N>,
    t: f64,
    x: &[f64; N],
    xd: &[f64; N],
) -> [f64; N] {
    let (r, rd) = reference.at(t);
    let f: [f64; N] =
        core::array::from_fn(|i| h.stiffness * (r[i] - x[i]) + h.damping * (rd[i] - xd[i]));
    let n = &reference.normal;
    let fnorm = dot(&f, n);
    let ft: [f64; N] = core::array::from_fn(|i| f[i] - fnorm * n[i]);
    let ftl = dot(&ft, &ft).sqrt();
    let fn_c = fnorm.clamp(-h.max_normal, h.max_normal);
    let scale = if ftl > h.max_tangential {
        h.max_tangential / ftl
    } else {
        1.0
    };
    core::array::from_fn(|i| fn_c * n[i] + scale * ft[i])
}

/// The plant's state between control ticks: what the closed loop ([`DeviceSim::run`]) and
/// the lockstep plant ([`crate::device_plant`]) both step, one home for the physics.
#[derive(Clone, Debug)]
pub(crate) struct PlantState<const N: usize, const M: usize> {
    /// Coordinate-shaft positions, rad (m).
    pub q: [f64; N],
    /// Their velocities.
    pub qd: [f64; N],
    /// The friction step's stick pattern.
    pub pattern: [i8; M],
    /// Plant time, s.
    pub t: f64,
    /// The hand force of the last physics step, task units.
    pub force: [f64; N],
    /// The brakes (capacity and lag).
    pub brakes: [Brake; M],
    /// Each brake's lag decay over one physics step.
    pub decay: [f64; M],
    /// The previous tick's encoder readings (the closed loop's velocity).
    pub prev_meas: Option<[f64; M]>,
}

impl<const N: usize, const M: usize> PlantState<N, M> {
    /// At rest at `q0`, brakes released.
    pub fn new(specs: &[BrakeSpec; M], q0: [f64; N]) -> Self {
        let brakes: [Brake; M] = core::array::from_fn(|i| {
            let b = specs[i];
            Brake::new(b.limit, 1.0, b.gain_error, b.residual, b.time_constant_s)
        });
        let dt = PERIOD_S / f64::from(SUBSTEPS);
        let decay: [f64; M] = core::array::from_fn(|i| brakes[i].decay(dt));
        PlantState {
            q: q0,
            qd: [0.0; N],
            pattern: [0; M],
            t: 0.0,
            force: [0.0; N],
            brakes,
            decay,
            prev_meas: None,
        }
    }

    /// Every brake shaft's angle quantised by its encoder (floor to a count), rad (m).
    pub fn measure(&self, specs: &[BrakeSpec; M], a: &[[f64; N]; M]) -> [f64; M] {
        let shafts: [f64; M] = core::array::from_fn(|i| dot(&a[i], &self.q));
        core::array::from_fn(|i| (shafts[i] / specs[i].resolution).floor() * specs[i].resolution)
    }

    /// The hand torque on each brake shaft, `a_i · (Jᵀ F)`, N·m (N).
    pub fn hand_torque<Mc: Mechanism<N, M>>(&self, mechanism: &Mc, a: &[[f64; N]; M]) -> [f64; M] {
        let jm = mechanism.jacobian(self.q);
        let tau_h = mat_t_vec(&jm, &self.force);
        core::array::from_fn(|i| dot(&a[i], &tau_h))
    }

    /// One control tick: command each brake's capacity to `cmd` (≥ 0, N·m or N), then
    /// [`SUBSTEPS`] physics steps; the brakes' work per step goes into `max_work` (its
    /// maximum) and `work` (its sum), J.
    #[allow(
        clippy::too_many_arguments,
        reason = "the plant's parts, borrowed apart"
    )]
    pub fn tick<B: Body<N>, Mc: Mechanism<N, M>>(
        &mut self,
        body: &B,
        mechanism: &Mc,
        hand: &TaskHand,
        reference: &Reference<N>,
        a: &[[f64; N]; M],
        cmd: &[f64; M],
        max_work: &mut f64,
        work: &mut f64,
    ) -> Result<(), &'static str> {
        for (b, c) in self.brakes.iter_mut().zip(cmd) {
            b.command(*c);
        }
        let dt = PERIOD_S / f64::from(SUBSTEPS);
        for _ in 0..SUBSTEPS {
            let (q, qd) = (self.q, self.qd);
            let x = mechanism.position(q);
            let j = mechanism.jacobian(q);
            let xd = mat_vec(&j, &qd);
            self.force = hand_force(hand, reference, self.t, &x, &xd);
            let tau = mat_t_vec(&j, &self.force);
            let m = body.mass_matrix(q);
            let Some(mi) = friction_n::inverse(&m) else {
                return Err("singular mass matrix");
            };
            let cb = body.bias(q, qd);
            let acc = friction_n_mat_vec(&mi, &core::array::from_fn(|k| tau[k] - cb[k]));
            let vf: [f64; N] = core::array::from_fn(|k| qd[k] + dt * acc[k]);
            for (b, d) in self.brakes.iter_mut().zip(&self.decay) {
                b.advance(*d);
            }
            let pmax: [f64; M] = core::array::from_fn(|i| dt * self.brakes[i].capacity.max(0.0));
            let st = friction_n::step(&m, &mi, vf, a, pmax, self.pattern);
            self.pattern = st.pattern;
            *max_work = max_work.max(st.work);
            *work += st.work;
            self.qd = st.v;
            for k in 0..N {
                self.q[k] += dt * self.qd[k];
            }
            self.t += dt;
        }
        Ok(())
    }
}
