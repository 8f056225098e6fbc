//! The serial driver allocates nothing per tick: `SerialDevice<S>`'s `read` / `write`
//! for the planar, knob, spatial and `Planar4` shapes against a board of their count
//! (hw's board session, `hapbrake_hw::peer::board`, in a thread of its own over a pty:
//! the counting allocator counts only the test's thread), the torques, counts and hand
//! torques in the driver's fixed per-brake arrays.

use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use hapbrake_core::shape::{Knob, Planar, Planar4, Shape, Spatial};
use hapbrake_core::vector::Vector;
use hapbrake_core::{BrakeCommand, Device};
use hapbrake_hw::peer::board::{BoardEvent, BoardSession};
use hapbrake_hw::serial::{SerialConfig, SerialDevice};
use hapbrake_hw::serialport::{SerialPort, TTYPort};
use hapbrake_hw::wire::board::{
    encode_frame, Accumulator, HelloAck, PerBrake, FEATURE_TORQUE_SENSOR, MAX_WIRE_LEN,
    PROTOCOL_VERSION,
};

use crate::counting_alloc::allocations;

/// A board of `n` brakes answering every command (its counts moving), until `stop`.
fn board(mut port: TTYPort, n: usize, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<()> {
    let info = HelloAck {
        seq: 0,
        protocol_version: PROTOCOL_VERSION,
        brakes: n as u8,
        features: FEATURE_TORQUE_SENSOR,
        counts_per_rev: PerBrake::splat(4096, n).unwrap(),
        torque_limit_mnm: PerBrake::splat(1000, n).unwrap(),
        gain_mnm_per_a: PerBrake::splat(1000, n).unwrap(),
        default_watchdog_ms: 20,
    };
    std::thread::spawn(move || {
        let mut session = BoardSession::new(info);
        let mut acc = Accumulator::new();
        let (mut buf, mut out) = ([0u8; 256], [0u8; MAX_WIRE_LEN]);
        let (mut t, mut counts) = (0u32, PerBrake::splat(0i32, n).unwrap());
        port.set_timeout(Duration::from_millis(5)).unwrap();
        while !stop.load(Ordering::Relaxed) {
            let k = match port.read(&mut buf) {
                Ok(k) => k,
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => continue,
                Err(_) => break,
            };
            for &b in &buf[..k] {
                let Some(Ok(raw)) = acc.push(b) else { continue };
                let reply = match session.handle_frame(raw, t) {
                    BoardEvent::Reply(m) => Some(m),
                    BoardEvent::Command(_) => {
                        t = t.wrapping_add(1000);
                        for (i, c) in counts.iter_mut().enumerate() {
                            *c += i as i32 + 1;
                        }
                        let torque = PerBrake::splat(3, n);
                        Some(session.feedback(t, counts, None, torque))
                    }
                    _ => None,
                };
                if let Some(m) = reply {
                    let w = encode_frame(&m, &mut out).unwrap();
                    port.write_all(&out[..w]).unwrap();
                }
            }
        }
    })
}

/// Allocations on this thread over `ticks` read/write pairs of a `SerialDevice<S>`, after
/// the handshake and a few warm-up ticks.
fn tick_allocations<S: Shape>(ticks: usize) -> u64 {
    let (master, slave) = TTYPort::pair().expect("pty pair");
    let stop = Arc::new(AtomicBool::new(false));
    let h = board(master, S::BRAKES, stop.clone());
    let cfg = SerialConfig {
        reply_timeout: Duration::from_millis(200),
        max_blind: Duration::from_millis(600),
        watchdog_ms: 1000,
        ..SerialConfig::default()
    };
    let mut dev = SerialDevice::<S>::from_port(Box::new(slave) as Box<dyn SerialPort>, cfg);
    assert_eq!(usize::from(dev.configure().unwrap().brakes), S::BRAKES);
    dev.activate().unwrap();
    let torque = BrakeCommand::new(S::Joint::from_fn(|i| 0.1 * (i as f32 + 1.0)));
    for _ in 0..5 {
        dev.read().unwrap();
        dev.write(&torque).unwrap();
    }
    let (last, n) = allocations(|| {
        let mut last = None;
        for _ in 0..ticks {
            last = Some(dev.read().unwrap());
            dev.write(&torque).unwrap();
        }
        last
    });
    let s = last.unwrap();
    // the ticks did run: every brake moved and its hand torque came back
    assert!((0..S::BRAKES).all(|i| s.q.get(i) > 0.0), "{:?}", s.q);
    assert!(s.hand_torque.is_some());
    dev.deactivate().unwrap();
    stop.store(true, Ordering::Relaxed);
    h.join().unwrap();
    n
}

#[test]
fn serial_device_ticks_allocate_nothing_for_every_shape() {
    for (shape, n) in [
        ("planar", tick_allocations::<Planar>(200)),
        ("knob", tick_allocations::<Knob>(200)),
        ("spatial", tick_allocations::<Spatial>(200)),
        ("planar4", tick_allocations::<Planar4>(200)),
    ] {
        assert_eq!(
            n, 0,
            "SerialDevice<{shape}> allocated {n} times in 200 ticks"
        );
    }
}
