//! A tick's [`Record`] from its two sources, each filled in one place: the controller's
//! columns ([`Record::controller`], the same for every writer: the simulator's scenarios
//! and the real-time loop's logger) and the simulator's ([`SimColumns`], which only a
//! simulated device knows: the true state, the brakes as they acted, the hand).

use hapbrake_core::shape::Shape;
use hapbrake_core::{Sensors, TickOutput};

use crate::{component, Record};

impl Record {
    /// The columns of one controller tick: what it measured (`sensors`) and computed
    /// (`out`); `tau_vec_sat2` is τ_vec,2 after the torque limit without α (N·m, what the
    /// basic interface commands: `hapbrake_core::fme::saturate(out.tau_vec, limit).y`).
    /// The time, the torques acting, the hand force, the contact flag, the simulator's
    /// truth and the loop's timing are left unknown for the writer to fill.
    pub fn controller(sensors: &Sensors, out: &TickOutput, tau_vec_sat2: f32) -> Record {
        Record::controller_of(sensors, out, tau_vec_sat2)
    }

    /// [`Record::controller`] for a device of any shape `S`: task axis `i` in `x`/`y`,
    /// brake `i` in the columns numbered `i + 1`, empty for the axes and brakes the device
    /// does not have (a knob: `y`, `q2`, … empty); a third axis and brakes 3 and 4 are
    /// [`AxisRecord`](crate::AxisRecord)'s.
    pub fn controller_of<S: Shape>(
        sensors: &Sensors<S>,
        out: &TickOutput<S>,
        tau_vec_sat2: f32,
    ) -> Record {
        Record {
            x: component(out.position, 0),
            y: component(out.position, 1),
            vx: component(out.velocity, 0),
            vy: component(out.velocity, 1),
            q1: component(sensors.q, 0),
            q2: component(sensors.q, 1),
            qdot1: component(sensors.qdot, 0),
            qdot2: component(sensors.qdot, 1),
            fve_x: component(out.f_ve, 0),
            fve_y: component(out.f_ve, 1),
            fvec_x: component(out.f_vec, 0),
            fvec_y: component(out.f_vec, 1),
            alpha: out.alpha,
            energy: out.energy,
            energy_n: out.energy_n,
            region: out.region,
            gamma_deg: out.gamma.map_or(f64::NAN, |g| f64::from(g).to_degrees()),
            ve_contact: out.contact.in_contact,
            tau_vec1: component(out.tau_vec, 0),
            tau_vec2: component(out.tau_vec, 1),
            tau_vec_sat2,
            tau_alpha1: component(out.tau_alpha, 0),
            tau_alpha2: component(out.tau_alpha, 1),
            tau_cmd1: component(out.tau_cmd, 0),
            tau_cmd2: component(out.tau_cmd, 1),
            fault: out.fault.is_some(),
            max_outward_m: out.max_outward_m,
            tick: out.tick,
            ..Record::UNKNOWN
        }
    }
}

/// What a simulated device knows of one tick that a real one cannot tell: the columns
/// docs/log.md marks `sim`, and the simulator's values of `t`, `tau1/2`, `fh_x/y` and
/// `contact` (the simulated time, the torques the brakes actually produced, the true hand
/// force, the true handle inside the wall). `Copy` and fixed size, so that it can cross
/// the real-time loop's ring buffer with the tick's sample.
///
/// The fields are [`Record`]'s of the same names and units; [`SimColumns::apply`] writes
/// them into a record.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SimColumns {
    /// Simulated time of the tick's sample, s (`k·T`).
    pub t: f64,
    /// Brake torque acting on shaft 1, averaged over the tick, N·m.
    pub tau1: f64,
    /// Brake torque acting on shaft 2, N·m.
    pub tau2: f64,
    /// True hand force x at the tick's sample, N.
    pub fh_x: f64,
    /// True hand force y, N.
    pub fh_y: f64,
    /// The true handle is inside the wall.
    pub contact: bool,
    /// True handle x, m.
    pub true_x: f64,
    /// True handle y, m.
    pub true_y: f64,
    /// True penetration, m (0 outside).
    pub penetration_m: f64,
    /// Signed depth of the true handle behind the surface, m (negative in free space).
    pub depth_m: f64,
    /// True velocity along the wall normal (into the wall positive), m/s.
    pub normal_velocity_m_s: f64,
    /// Arc-length position of the true handle along the wall, m.
    pub arc_m: f64,
    /// Fraction of the tick brake 1 slipped.
    pub slip1: f64,
    /// Fraction of the tick brake 2 slipped.
    pub slip2: f64,
    /// True brake-shaft velocity 1, rad/s.
    pub qdot_true1: f64,
    /// True brake-shaft velocity 2, rad/s.
    pub qdot_true2: f64,
    /// The simulated hand's reference x, m.
    pub ref_x: f64,
    /// The simulated hand's reference y, m.
    pub ref_y: f64,
    /// Cumulative brake work at the end of the tick, J (≤ 0).
    pub brake_work_j: f64,
}

impl SimColumns {
    /// Write these columns into `r` (the others are left as they are).
    pub fn apply(&self, r: &mut Record) {
        r.t = self.t;
        r.tau1 = self.tau1;
        r.tau2 = self.tau2;
        r.fh_x = self.fh_x;
        r.fh_y = self.fh_y;
        r.contact = self.contact;
        r.true_x = self.true_x;
        r.true_y = self.true_y;
        r.penetration_m = self.penetration_m;
        r.depth_m = self.depth_m;
        r.normal_velocity_m_s = self.normal_velocity_m_s;
        r.arc_m = self.arc_m;
        r.slip1 = self.slip1;
        r.slip2 = self.slip2;
        r.qdot_true1 = self.qdot_true1;
        r.qdot_true2 = self.qdot_true2;
        r.ref_x = self.ref_x;
        r.ref_y = self.ref_y;
        r.brake_work_j = self.brake_work_j;
    }
}
