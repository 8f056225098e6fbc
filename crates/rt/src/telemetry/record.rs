//! A [`Sample`] as the log's [`Record`] (hapbrake-record's one record contract): the
//! controller's columns and the loop's timing, with the simulator's columns on the
//! simulated device (see the module docs of [`crate::telemetry`]).

use hapbrake_core::shape::Shape;
use hapbrake_record::{component, AxisRecord, Record};

use super::ring::Sample;

/// A sample as the log's [`Record`]: the controller's columns, the loop's timing, and
/// either the simulator's columns ([`Sample::sim`]) or what the loop knows of a real
/// device (the wake-up time, the torque written, the force sensor, the measured contact).
pub fn record<S: Shape>(s: &Sample<S>) -> Record {
    let us = |ns: u64| ns as f64 / 1e3;
    let force = |i: usize| {
        s.sensors
            .hand_force
            .map_or(f64::NAN, |f| component(f, i).into())
    };
    let mut r = Record {
        t: s.t_ns as f64 / 1e9,
        tau1: component(s.tau, 0).into(),
        tau2: component(s.tau, 1).into(),
        fh_x: force(0),
        fh_y: force(1),
        contact: s.contact,
        lateness_us: us(s.lateness_ns),
        read_us: us(s.read_ns),
        step_us: us(s.step_ns),
        write_us: us(s.write_ns),
        missed: Some(s.missed),
        ..Record::controller_of(&s.sensors, &s.out, s.tau_vec_sat2)
    };
    if let Some(c) = &s.sim {
        c.apply(&mut r);
    }
    r
}

/// The sample's axis columns ([`AxisRecord`]): the third task axis and brakes 3 and 4,
/// with the torques written and the force sensor's z.
pub fn axis_record<S: Shape>(s: &Sample<S>) -> AxisRecord {
    AxisRecord {
        tau3: component(s.tau, 2).into(),
        tau4: component(s.tau, 3).into(),
        fh_z: s
            .sensors
            .hand_force
            .map_or(f64::NAN, |f| component(f, 2).into()),
        ..AxisRecord::controller(&s.sensors, &s.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hapbrake_core::Vec2;
    use hapbrake_record::{RowEncoder, SimColumns};

    /// The loop's sample becomes the contract's record: the columns it knows filled (the
    /// controller's `tau_vec_sat2` among them), the simulator's truth empty.
    #[test]
    fn a_sample_is_a_record() {
        let mut s: Sample = Sample {
            t_ns: 2_000_000,
            lateness_ns: 12_345,
            missed: true,
            ..Sample::default()
        };
        s.out.tick = 2;
        s.out.alpha = 0.5;
        s.tau = Vec2::new(0.25, -0.5);
        s.contact = true;
        let r = record(&s);
        assert_eq!((r.t, r.tick, r.alpha, r.tau2), (0.002, 2, 0.5, -0.5));
        assert_eq!(
            (r.lateness_us, r.missed, r.contact),
            (12.345, Some(true), true)
        );
        assert!(r.fh_x.is_nan(), "no force sensor: unknown, not 0");
        assert!(r.true_x.is_nan() && r.slip1.is_nan());
        let mut enc = RowEncoder::new();
        let header = String::from_utf8(enc.header().unwrap().to_vec()).unwrap();
        let row = String::from_utf8(enc.encode(&r).unwrap().to_vec()).unwrap();
        assert_eq!(row.split(',').count(), header.split(',').count(), "{row}");
        let row = row.trim_end();
        assert!(
            row.starts_with("0.002,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.5,0.0,0.0,0.25,-0.5,,,none,,1,0,,,,,,,0.0,0.0,0.0,"),
            "{row}"
        );
        assert!(row.ends_with(",2,12.345,0.0,0.0,0.0,1"), "{row}");
    }

    /// On the simulated device the row takes the simulator's columns: its time, the
    /// torques acting, the true hand force and contact, the truth.
    #[test]
    fn a_simulated_sample_is_the_simulators_row() {
        let s: Sample = Sample {
            t_ns: 2_000_123,
            tau: Vec2::new(0.25, -0.5),
            contact: false,
            sim: Some(SimColumns {
                t: 0.002000000094994903,
                tau1: 0.125,
                contact: true,
                true_x: 0.06,
                ..SimColumns::default()
            }),
            ..Sample::default()
        };
        let r = record(&s);
        assert_eq!(
            (r.t, r.tau1, r.contact, r.true_x),
            (0.002000000094994903, 0.125, true, 0.06)
        );
        assert_eq!(r.tau2, 0.0, "the simulator's, not the written −0.5");
    }
}
