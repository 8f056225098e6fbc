use super::*;
use crate::peer::board::{BoardEvent, BoardSession};
use crate::wire::board::{PerBrake, PROTOCOL_VERSION_1};
use hapbrake_core::Vec2;
use serialport::TTYPort;
use std::io::Read;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// A configuration whose timeouts suit a test machine: replies within `reply_ms`, one
/// resend, a blind bound and watchdog that fit them.
fn test_cfg(reply_ms: u64) -> SerialConfig {
    SerialConfig {
        reply_timeout: Duration::from_millis(reply_ms),
        max_blind: Duration::from_millis(3 * reply_ms),
        watchdog_ms: 1000,
        ..Default::default()
    }
}

fn ack(version: u16, brakes: u8) -> HelloAck {
    HelloAck {
        seq: 0,
        protocol_version: version,
        brakes,
        features: 0,
        counts_per_rev: [4096, 4096].into(),
        torque_limit_mnm: [1000, 565].into(),
        gain_mnm_per_a: [1000, 1000].into(),
        default_watchdog_ms: 20,
    }
}

/// The HelloAck of a protocol 2.0 board of `n` brakes (1 … 8).
fn ack_n(n: usize) -> HelloAck {
    HelloAck {
        brakes: n as u8,
        counts_per_rev: PerBrake::splat(4096, n).unwrap(),
        torque_limit_mnm: PerBrake::splat(565, n).unwrap(),
        gain_mnm_per_a: PerBrake::splat(1000, n).unwrap(),
        ..ack(PROTOCOL_VERSION, 2)
    }
}

/// A board on the master end of a pty: counts advance by `speed` per command,
/// timestamp by 1000 µs per command; `drop_first` commands are not answered.
fn spawn_board(
    port: TTYPort,
    info: HelloAck,
    drop_first: u32,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<Vec<Command>> {
    spawn_board_with(
        port,
        info,
        stop,
        Box::new(move |k, _| k as u32 > drop_first),
    )
}

/// An edit of the board's feedback to command `k` (from 1): whether to send it at all.
type Edit = Box<dyn FnMut(usize, &mut Message) -> bool + Send>;

/// [`spawn_board`] with `edit` deciding over every feedback.
fn spawn_board_with(
    mut port: TTYPort,
    info: HelloAck,
    stop: Arc<AtomicBool>,
    mut edit: Edit,
) -> std::thread::JoinHandle<Vec<Command>> {
    std::thread::spawn(move || {
        let mut board = BoardSession::new(info);
        let mut acc = Accumulator::new();
        let mut buf = [0u8; 256];
        let mut out = [0u8; protocol::MAX_WIRE_LEN];
        let mut seen = Vec::new();
        let mut t: u32 = 0;
        // brake i's count moves by step(i) per command (10, −5, 20, −10, …), its hand
        // torque is 5 − 12 i mN·m: distinct per brake, so that an order mix-up shows
        let slots = info.counts_per_rev.len();
        let mut counts = PerBrake::splat(0i32, slots).unwrap();
        let torques =
            PerBrake::from_slice(&(0..slots).map(|i| 5 - 12 * i as i16).collect::<Vec<_>>())
                .unwrap();
        port.set_timeout(Duration::from_millis(5)).unwrap();
        while !stop.load(Ordering::Relaxed) {
            let n = match port.read(&mut buf) {
                Ok(n) => n,
                Err(e) if e.kind() == io::ErrorKind::TimedOut => continue,
                Err(_) => break,
            };
            for &b in &buf[..n] {
                let Some(r) = acc.push(b) else { continue };
                let ev = match r {
                    Ok(raw) => board.handle_frame(raw, t),
                    Err(e) => board.reject(e),
                };
                let reply = match ev {
                    BoardEvent::Reply(m) => Some(m),
                    BoardEvent::Command(c) => {
                        seen.push(c);
                        t = t.wrapping_add(1000);
                        for (i, c) in counts.iter_mut().enumerate() {
                            *c += step(i);
                        }
                        let mut m = board.feedback(t, counts, Some([100, -200]), Some(torques));
                        edit(seen.len(), &mut m).then_some(m)
                    }
                    _ => None,
                };
                if let Some(m) = reply {
                    let k = protocol::encode_frame(&m, &mut out).unwrap();
                    port.write_all(&out[..k]).unwrap();
                }
            }
        }
        seen
    })
}

/// How far the test board moves brake `i`'s encoder per command, counts.
fn step(i: usize) -> i32 {
    let k = (i / 2 + 1) as i32;
    if i & 1 == 0 {
        10 * k
    } else {
        -5 * k
    }
}

fn pair() -> (TTYPort, Box<dyn SerialPort>) {
    let (master, slave) = TTYPort::pair().expect("pty pair");
    (master, Box::new(slave))
}

#[test]
fn handshake_tick_and_release_over_a_pty() {
    let (master, slave) = pair();
    let stop = Arc::new(AtomicBool::new(false));
    let h = spawn_board(master, ack(PROTOCOL_VERSION, 2), 0, stop.clone());
    let mut dev = SerialDevice::<Planar>::from_port(slave, test_cfg(50));
    let info = dev.configure().unwrap();
    assert_eq!(info.brakes, 2);
    assert_eq!(info.counts(), [4096, 4096]);
    assert!((info.torque_limit[1] - 0.565).abs() < 1e-6);
    dev.activate().unwrap();
    let mut last = None;
    for _ in 0..20 {
        let s = dev.read().unwrap();
        dev.write(&BrakeCommand::new(Vec2::new(0.3, -2.0))).unwrap();
        last = Some(s);
    }
    let s = last.unwrap();
    // 10 counts per ms on 4096 counts/rev
    let expect_v = 10.0 * std::f32::consts::TAU / 4096.0 / 1e-3;
    assert!(
        (s.qdot.x - expect_v).abs() < 1e-3 * expect_v,
        "{:?}",
        s.qdot
    );
    assert!(s.qdot.y < 0.0);
    assert_eq!(s.hand_force, Some(Vec2::new(1.0, -2.0)));
    let ht = s.hand_torque.unwrap();
    assert!(
        (ht - Vec2::new(0.005, -0.007)).abs().max_element() < 1e-6,
        "{ht:?}"
    );
    dev.deactivate().unwrap();
    stop.store(true, Ordering::Relaxed);
    let seen = h.join().unwrap();
    let enabled: Vec<_> = seen.iter().filter(|c| c.enable()).collect();
    assert_eq!(enabled.len(), 20);
    assert_eq!(enabled[0].torque_mnm, [300, -565], "clamped to the limit");
    let last = seen.last().unwrap();
    assert!(
        !last.enable() && last.torque_mnm == [0, 0],
        "release reached the wire"
    );
    assert_eq!(dev.stats().bad_frames, 0);
}

#[test]
fn incompatible_version_is_a_clear_error() {
    let (master, slave) = pair();
    let stop = Arc::new(AtomicBool::new(false));
    let h = spawn_board(master, ack(0x0300, 2), 0, stop.clone());
    let mut dev = SerialDevice::<Planar>::from_port(slave, SerialConfig::default());
    let e = dev.configure().unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Incompatible);
    assert!(
        e.to_string()
            .contains("HelloAck of protocol 3.0, this host speaks 2.0 and 1.0"),
        "{e}"
    );
    stop.store(true, Ordering::Relaxed);
    h.join().unwrap();
}

/// Issue 19 item 6: a board of another brake count than the host's (2) is refused with
/// one line naming both counts, the key and the fix, as a mismatch (exit 2), whether it
/// speaks 2.0 (1, 3, 8 brakes) or 1.0 (1 brake in the two-slot layout).
#[test]
fn a_board_of_another_brake_count_is_a_mismatch_naming_the_key() {
    let one_v1 = HelloAck {
        counts_per_rev: [4096, 0].into(),
        ..ack(PROTOCOL_VERSION_1, 1)
    };
    for (info, board, version) in [
        (ack_n(1), 1, "2.0"),
        (ack_n(3), 3, "2.0"),
        (ack_n(8), 8, "2.0"),
        (one_v1, 1, "1.0"),
    ] {
        let (master, slave) = pair();
        let stop = Arc::new(AtomicBool::new(false));
        let h = spawn_board(master, info, 0, stop.clone());
        let mut dev = SerialDevice::<Planar>::from_port(slave, SerialConfig::default());
        let e = dev.configure().unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Mismatch);
        assert_eq!(
            e.to_string(),
            format!("the board has {board} brake(s) (its HelloAck, protocol {version}), the host drives 2 (`brakes`: one per entry of the configuration's [brakes] torque_limit and gain, or per [[brake]] table of a --device description): connect the 2-brake board, build the board's firmware for 2 brakes (HAPBRAKE_BRAKES=2, docs/board.md), or describe the board's device and run it with --device FILE (docs/devices.md)")
        );
        assert!(dev.activate().is_err(), "not configured");
        stop.store(true, Ordering::Relaxed);
        h.join().unwrap();
    }
}

/// A 1.0 board of two brakes is driven by this 2.0 host: the same frames.
#[test]
fn a_protocol_1_0_board_of_two_brakes_is_driven() {
    let (master, slave) = pair();
    let stop = Arc::new(AtomicBool::new(false));
    let h = spawn_board(master, ack(PROTOCOL_VERSION_1, 2), 0, stop.clone());
    let mut dev = SerialDevice::<Planar>::from_port(slave, test_cfg(20));
    let info = dev.configure().unwrap();
    assert_eq!(info.protocol_version, 0x0100);
    dev.activate().unwrap();
    for _ in 0..5 {
        dev.read().unwrap();
        dev.write(&BrakeCommand::new(Vec2::new(0.1, -0.2))).unwrap();
    }
    dev.deactivate().unwrap();
    stop.store(true, Ordering::Relaxed);
    let seen = h.join().unwrap();
    assert!(seen
        .iter()
        .any(|c| c.enable() && c.torque_mnm == [100, -200]));
}

#[test]
fn a_lost_feedback_is_recovered_by_resending() {
    let (master, slave) = pair();
    let stop = Arc::new(AtomicBool::new(false));
    let h = spawn_board(master, ack(PROTOCOL_VERSION, 2), 1, stop.clone());
    let mut dev = SerialDevice::<Planar>::from_port(slave, test_cfg(20));
    dev.configure().unwrap();
    dev.activate().unwrap();
    assert_eq!(dev.stats().resends, 1);
    stop.store(true, Ordering::Relaxed);
    h.join().unwrap();
}

#[test]
fn silent_board_times_out() {
    let (_master, slave) = pair();
    let mut dev = SerialDevice::<Planar>::from_port(
        slave,
        SerialConfig {
            handshake_timeout: Duration::from_millis(10),
            handshake_attempts: 2,
            ..Default::default()
        },
    );
    let e = dev.configure().unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Timeout);
    assert!(e.to_string().contains("HelloAck"), "{e}");
}

/// Issue 13, item 1: a board that goes silent is not held braking by re-sends beyond
/// `max_blind`, however many retries are allowed.
#[test]
fn a_silent_board_is_not_kept_braking_beyond_the_blind_bound() {
    let (master, slave) = pair();
    let stop = Arc::new(AtomicBool::new(false));
    // HelloAck, activate's feedback, then 5 ticks answered; silent from command 7 on
    let h = spawn_board_with(
        master,
        ack(PROTOCOL_VERSION, 2),
        stop.clone(),
        Box::new(|k, _| k <= 6),
    );
    let cfg = SerialConfig {
        reply_timeout: Duration::from_millis(4),
        retries: 100,
        max_blind: Duration::from_millis(40),
        watchdog_ms: 1000,
        ..Default::default()
    };
    let mut dev = SerialDevice::<Planar>::from_port(slave, cfg);
    dev.configure().unwrap();
    dev.activate().unwrap();
    let e = loop {
        match dev.read() {
            Ok(_) => dev.write(&BrakeCommand::new(Vec2::new(0.3, 0.3))).unwrap(),
            Err(e) => break e,
        }
    };
    assert!(matches!(e, SerialError::Blind { .. }), "{e}");
    assert_eq!(e.kind(), ErrorKind::Timeout);
    assert!(e.to_string().contains("serial.max_blind_ms = 40"), "{e}");
    // at most max_blind / reply_timeout resends (+1 for the rounding), not 100
    let resends = dev.stats().resends;
    assert!((1..=11).contains(&resends), "{resends} resends");
    stop.store(true, Ordering::Relaxed);
    let seen = h.join().unwrap();
    assert!(
        seen.len() <= 6 + 1 + 11,
        "{} commands on the wire",
        seen.len()
    );
}

/// Issue 13, item 2: a raised interrupt flag ends a long wait at once, with its own kind.
#[test]
fn an_interrupt_ends_a_wait_at_once() {
    let (master, slave) = pair();
    let stop = Arc::new(AtomicBool::new(false));
    let h = spawn_board_with(
        master,
        ack(PROTOCOL_VERSION, 2),
        stop.clone(),
        Box::new(|k, _| k <= 3),
    );
    let cfg = SerialConfig {
        reply_timeout: Duration::from_millis(900),
        retries: 0,
        max_blind: Duration::from_millis(950),
        watchdog_ms: 1000,
        ..Default::default()
    };
    let mut dev = SerialDevice::<Planar>::from_port(slave, cfg);
    let flag = Arc::new(AtomicBool::new(false));
    dev.set_interrupt(Some(flag.clone()));
    dev.configure().unwrap();
    dev.activate().unwrap();
    dev.read().unwrap();
    dev.write(&BrakeCommand::new(Vec2::new(0.3, 0.3))).unwrap();
    dev.read().unwrap();
    dev.write(&BrakeCommand::new(Vec2::new(0.3, 0.3))).unwrap();
    let f = flag.clone();
    let raiser = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(50));
        f.store(true, Ordering::Relaxed);
        Instant::now()
    });
    let e = dev.read().unwrap_err();
    let raised = raiser.join().unwrap();
    let late = raised.elapsed();
    assert_eq!(e.kind(), ErrorKind::Interrupted, "{e}");
    // generous for a loaded machine; the wait itself would be 900 ms
    assert!(
        late < Duration::from_millis(600),
        "returned {late:?} after the flag"
    );
    stop.store(true, Ordering::Relaxed);
    h.join().unwrap();
}

/// Issue 13, item 4: the release is confirmed from the board's own status.
#[test]
fn the_release_must_be_confirmed_by_the_board() {
    // a board that answers everything with ENABLED set, releases included
    let (master, slave) = pair();
    let stop = Arc::new(AtomicBool::new(false));
    let h = spawn_board_with(
        master,
        ack(PROTOCOL_VERSION, 2),
        stop.clone(),
        Box::new(|_, m| {
            if let Message::Feedback(f) = m {
                f.status |= ST_ENABLED;
            }
            true
        }),
    );
    let mut dev = SerialDevice::<Planar>::from_port(slave, test_cfg(50));
    dev.configure().unwrap();
    dev.activate().unwrap();
    dev.read().unwrap();
    dev.write(&BrakeCommand::new(Vec2::new(0.3, 0.3))).unwrap();
    let e = dev.deactivate().unwrap_err();
    assert!(
        matches!(e, SerialError::ReleaseUnconfirmed { status: Some(s), attempts: 2, .. } if s & ST_ENABLED != 0),
        "{e}"
    );
    assert!(e.to_string().contains("(ENABLED)"), "{e}");
    stop.store(true, Ordering::Relaxed);
    let seen = h.join().unwrap();
    assert!(
        seen.iter().rev().take(2).all(|c| !c.enable()),
        "two releases sent"
    );
    // an honest board confirms
    let (master, slave) = pair();
    let stop = Arc::new(AtomicBool::new(false));
    let h = spawn_board(master, ack(PROTOCOL_VERSION, 2), 0, stop.clone());
    let mut dev = SerialDevice::<Planar>::from_port(slave, test_cfg(50));
    dev.configure().unwrap();
    dev.activate().unwrap();
    dev.read().unwrap();
    dev.write(&BrakeCommand::new(Vec2::new(0.3, 0.3))).unwrap();
    dev.deactivate().unwrap();
    stop.store(true, Ordering::Relaxed);
    h.join().unwrap();
}

/// Issue 13, item 3: the board's clock is unwrapped with signed steps (a clock that runs
/// backwards gives decreasing timestamps), and HelloAck's features are declared sensors.
#[test]
fn a_backwards_clock_shows_and_features_are_declared() {
    let (master, slave) = pair();
    let stop = Arc::new(AtomicBool::new(false));
    let mut info = ack(PROTOCOL_VERSION, 2);
    info.features = protocol::FEATURE_TORQUE_SENSOR;
    let h = spawn_board_with(
        master,
        info,
        stop.clone(),
        Box::new(|k, m| {
            if let Message::Feedback(f) = m {
                // from command 5 on the clock runs backwards by 1 ms per command
                if k >= 5 {
                    f.timestamp_us = 10_000u32.wrapping_sub(1000 * k as u32);
                }
            }
            true
        }),
    );
    let mut dev = SerialDevice::<Planar>::from_port(slave, test_cfg(50));
    let di = dev.configure().unwrap();
    assert_eq!(
        di.sensors,
        SensorSet {
            hand_torque: true,
            hand_force: false
        }
    );
    dev.activate().unwrap();
    let mut t = Vec::new();
    for _ in 0..6 {
        t.push(dev.read().unwrap().timestamp_us);
        dev.write(&BrakeCommand::RELEASE).unwrap();
    }
    assert!(t[1] > t[0] && t[2] > t[1], "{t:?}");
    assert!(
        t[4] < t[3] && t[5] < t[4],
        "decreasing once the clock runs back: {t:?}"
    );
    stop.store(true, Ordering::Relaxed);
    h.join().unwrap();
}

#[test]
fn latency_timer_pitfall_is_explained() {
    let dir = std::env::temp_dir().join(format!("hapbrake-sysfs-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("ttyUSB7")).unwrap();
    std::fs::write(dir.join("ttyUSB7/latency_timer"), "16\n").unwrap();
    let msg = latency_timer_diagnostic_in(&dir, "/dev/ttyUSB7").unwrap();
    assert!(msg.contains("16 ms") && msg.contains("echo 1") && msg.contains("low_latency"));
    std::fs::write(dir.join("ttyUSB7/latency_timer"), "1\n").unwrap();
    assert!(latency_timer_diagnostic_in(&dir, "/dev/ttyUSB7").is_none());
    assert!(latency_timer_diagnostic_in(&dir, "/dev/ttyACM0").is_none());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn torque_conversion_saturates_and_rejects_nan() {
    assert_eq!(torque_to_mnm(0.5656, 565), 565);
    assert_eq!(torque_to_mnm(-0.1234, 565), -123);
    assert_eq!(torque_to_mnm(f32::NAN, 565), 0);
    assert_eq!(torque_to_mnm(1e9, 60000), i16::MAX);
}

/// Issue 18 item 3: a board that answers the handshake with a HelloAck it cannot mean
/// (brakes = 0 in a valid frame) is told so, not "no HelloAck".
#[test]
fn a_helloack_with_a_bad_field_is_named_not_taken_for_silence() {
    let (master, slave) = pair();
    let stop = Arc::new(AtomicBool::new(false));
    let h = spawn_board(master, ack(PROTOCOL_VERSION, 0), 0, stop.clone());
    let mut dev = SerialDevice::<Planar>::from_port(slave, SerialConfig::default());
    let e = dev.configure().unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Incompatible);
    assert_eq!(
        e.to_string(),
        "the board answered the handshake (seq 1), but its HelloAck is invalid: bad value 0 (0x0) in field `hello_ack.brakes`; it says protocol 2.0, as this host (2.0), so its firmware does not build HelloAck as docs/protocol.md says: check the board's firmware version"
    );
    stop.store(true, Ordering::Relaxed);
    h.join().unwrap();
}

/// ... and one of another major version, whose HelloAck has another length, is named by
/// its version (it used to be "no HelloAck": the length check came before the version's).
#[test]
fn a_helloack_of_another_major_and_length_names_both_versions() {
    let (mut master, slave) = pair();
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    let h = std::thread::spawn(move || {
        let mut acc = Accumulator::new();
        let mut buf = [0u8; 64];
        master.set_timeout(Duration::from_millis(5)).unwrap();
        while !s.load(Ordering::Relaxed) {
            let Ok(n) = master.read(&mut buf) else {
                continue;
            };
            for &b in &buf[..n] {
                let Some(Ok(raw)) = acc.push(b) else { continue };
                let Ok(Message::Hello(hello)) =
                    Message::parse(&protocol::FrameView::new_unchecked(raw), 2)
                else {
                    continue;
                };
                // protocol 3.0: the 2.0 fields and 4 more bytes
                let mut body = vec![protocol::MessageType::HelloAck as u8];
                body.extend_from_slice(&hello.seq.to_le_bytes());
                body.extend_from_slice(&0x0300u16.to_le_bytes());
                body.extend_from_slice(&[0u8; protocol::HELLO_ACK_LEN + 2]);
                let mut out = [0u8; 64];
                let m = protocol::encode_raw_frame(&body, &mut out).unwrap();
                master.write_all(&out[..m]).unwrap();
            }
        }
    });
    let mut dev = SerialDevice::<Planar>::from_port(slave, SerialConfig::default());
    let e = dev.configure().unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Incompatible);
    assert_eq!(
        e.to_string(),
        "the board answered the handshake (seq 1) with a HelloAck of protocol 3.0, this host speaks 2.0 and 1.0 (bad value 768 (0x300) in field `hello_ack.protocol_version`): update the board's firmware or hapbrake (docs/protocol.md)"
    );
    stop.store(true, Ordering::Relaxed);
    h.join().unwrap();
}

/// Issue 18 item 3: a board that answers command N with seq N − 1 (a firmware
/// off-by-one) is named as such, and its answer to the release (tagged with the seq of
/// the command before it, ENABLED clear) confirms the release.
#[test]
fn a_board_answering_each_command_with_the_previous_seq_is_named_and_released() {
    for from in [1usize, 6] {
        let (master, slave) = pair();
        let stop = Arc::new(AtomicBool::new(false));
        let h = spawn_board_with(
            master,
            ack(PROTOCOL_VERSION, 2),
            stop.clone(),
            Box::new(move |k, m| {
                if let Message::Feedback(f) = m {
                    if k >= from {
                        f.seq = f.seq.wrapping_sub(1);
                    }
                }
                true
            }),
        );
        let mut dev = SerialDevice::<Planar>::from_port(slave, test_cfg(50));
        dev.configure().unwrap();
        let e = if from == 1 {
            dev.activate().unwrap_err()
        } else {
            dev.activate().unwrap();
            let mut run = || -> Result<(), SerialError> {
                loop {
                    dev.read()?;
                    dev.write(&BrakeCommand::new(Vec2::new(0.3, 0.3)))?;
                }
            };
            run().unwrap_err()
        };
        assert_eq!(e.kind(), ErrorKind::Protocol, "{e}");
        let SerialError::AnswersPreviousSeq {
            seq,
            attempts: 2,
            latest_us,
        } = e
        else {
            panic!("{e}");
        };
        // the Hello was seq 1; command k is seq k + 1; from command `from` on each answer
        // is one behind: the first wait that fails is command `from`'s, resent once
        assert_eq!(usize::from(seq), from + 2, "{e}");
        assert_eq!(
            e.to_string(),
            format!(
                "feedback for seq {} to command {seq}: the board answers the wrong command (the feedback to each of the last 2 command(s) carried the seq of the command before it, the latest {latest_us} µs after its command: a firmware off-by-one in the seq echo)",
                seq - 1
            )
        );
        assert!(latest_us < 50_000, "{e}");
        dev.write(&BrakeCommand::RELEASE).unwrap();
        dev.deactivate().unwrap();
        stop.store(true, Ordering::Relaxed);
        let seen = h.join().unwrap();
        let last = seen.last().unwrap();
        assert!(!last.enable() && last.torque_mnm == [0, 0]);
        if from > 1 {
            assert!(seen.iter().any(|c| c.enable()), "it braked before");
        }
    }
}

/// The HelloAck of a protocol 2.0 board of `counts.len()` brakes with these counts per
/// revolution and torque limits (mN·m) and features.
fn ack_of(counts: &[u32], limits: &[u16], features: u8) -> HelloAck {
    HelloAck {
        brakes: counts.len() as u8,
        features,
        counts_per_rev: PerBrake::from_slice(counts).unwrap(),
        torque_limit_mnm: PerBrake::from_slice(limits).unwrap(),
        gain_mnm_per_a: PerBrake::splat(1000, counts.len()).unwrap(),
        ..ack(PROTOCOL_VERSION, 2)
    }
}

/// Drive a board of `S::BRAKES` brakes through `Device<S>`: configure (its count and
/// limits), activate, `ticks` commands of `torque`, release. Returns the last sample, the
/// info and the commands the board received.
fn drive_shape<S: Shape>(
    info: HelloAck,
    torque: S::Joint,
    ticks: usize,
) -> (Sensors<S>, DeviceInfo, Vec<Command>) {
    let (master, slave) = pair();
    let stop = Arc::new(AtomicBool::new(false));
    let h = spawn_board(master, info, 0, stop.clone());
    let mut dev = SerialDevice::<S>::from_port(slave, test_cfg(50));
    let di = dev.configure().unwrap();
    dev.activate().unwrap();
    let mut last = None;
    for _ in 0..ticks {
        last = Some(dev.read().unwrap());
        dev.write(&BrakeCommand::new(torque)).unwrap();
    }
    dev.deactivate().unwrap();
    stop.store(true, Ordering::Relaxed);
    let seen = h.join().unwrap();
    assert_eq!(dev.stats().bad_frames, 0);
    (last.unwrap(), di, seen)
}

/// Each brake's velocity is its own count step over 1 ms on its own counts per
/// revolution, its angle the same number of steps, its hand torque its own.
fn assert_per_brake<J: Vector>(q: J, qdot: J, torque: Option<J>, cpr: &[u32]) {
    let ticks = q.get(0) / qdot.get(0) / 1e-3;
    assert!(ticks > 1.0, "{q:?} {qdot:?}");
    for (i, &c) in cpr.iter().enumerate() {
        let per_count = std::f32::consts::TAU / c as f32;
        let v = step(i) as f32 * per_count / 1e-3;
        assert!(
            (qdot.get(i) - v).abs() < 1e-4 * v.abs(),
            "brake {i}: {qdot:?}"
        );
        let want_q = step(i) as f32 * per_count * ticks;
        assert!((q.get(i) - want_q).abs() < 1e-4, "brake {i}: {q:?}");
        let t = torque.unwrap().get(i);
        assert!(
            (t - (5 - 12 * i as i32) as f32 * 1e-3).abs() < 1e-6,
            "{torque:?}"
        );
    }
}

/// A 1-brake board through `Device<Knob>`: the count and limit it states, its torque in
/// mN·m on the wire (clamped to its limit), its angle and velocity back; the 2-D force
/// the board sends (undeclared) is no 1-DOF device's hand force.
#[test]
fn a_one_brake_board_is_driven_as_a_knob() {
    use hapbrake_core::shape::Knob;
    let (s, info, seen) = drive_shape::<Knob>(ack_of(&[2048], &[400], 0), -0.25, 10);
    assert_eq!(info.brakes, 1);
    assert_eq!(info.counts(), [2048]);
    assert_eq!(info.limits(), [0.4]);
    assert_per_brake(s.q, s.qdot, s.hand_torque, &[2048]);
    assert_eq!(s.hand_force, None);
    let enabled: Vec<_> = seen.iter().filter(|c| c.enable()).collect();
    assert_eq!(enabled.len(), 10);
    assert!(enabled.iter().all(|c| c.torque_mnm == [-250]));
    assert!(seen.iter().all(|c| c.torque_mnm.len() == 1));
    let (_, _, seen) = drive_shape::<Knob>(ack_of(&[2048], &[400], 0), 3.0, 2);
    assert!(seen.iter().any(|c| c.enable() && c.torque_mnm == [400]));
    assert!(seen
        .last()
        .is_some_and(|c| !c.enable() && c.torque_mnm == [0]));
}

/// A 3-brake board through `Device<Spatial>`: per-brake counts and limits, distinct
/// per-brake torques on the wire in order, distinct per-brake angles back in order.
#[test]
fn a_three_brake_board_is_driven_as_a_spatial_device() {
    use hapbrake_core::shape::Spatial;
    use hapbrake_core::Vec3;
    let cpr = [4096, 8192, 2048];
    let (s, info, seen) = drive_shape::<Spatial>(
        ack_of(&cpr, &[1000, 565, 300], FEATURE_TORQUE),
        Vec3::new(0.2, -0.4, 0.9),
        10,
    );
    assert_eq!(info.brakes, 3);
    assert_eq!(info.counts(), cpr);
    assert_eq!(info.limits(), [1.0, 0.565, 0.3]);
    assert_eq!(&info.torque_limit[3..], [0.0; 5]);
    assert!(info.sensors.hand_torque && !info.sensors.hand_force);
    assert_per_brake(s.q, s.qdot, s.hand_torque, &cpr);
    assert_eq!(s.hand_force, None);
    let enabled: Vec<_> = seen.iter().filter(|c| c.enable()).collect();
    assert_eq!(enabled.len(), 10);
    assert!(
        enabled.iter().all(|c| c.torque_mnm == [200, -400, 300]),
        "{:?}",
        enabled[0]
    );
    assert!(seen
        .last()
        .is_some_and(|c| !c.enable() && c.torque_mnm == [0, 0, 0]));
}

const FEATURE_TORQUE: u8 = protocol::FEATURE_TORQUE_SENSOR;

/// A 4-brake planar board with a force sensor through `Device<Planar4>`: its 2-D force
/// is the device's hand force.
#[test]
fn a_four_brake_planar_board_reads_its_force() {
    use hapbrake_core::shape::Planar4;
    use hapbrake_core::Vec4;
    let cpr = [4096, 4096, 1024, 1024];
    let (s, info, seen) = drive_shape::<Planar4>(
        ack_of(
            &cpr,
            &[500, 500, 500, 500],
            protocol::FEATURE_FORCE_SENSOR | FEATURE_TORQUE,
        ),
        Vec4::new(0.1, 0.2, -0.3, -0.4),
        5,
    );
    assert_eq!(info.counts(), cpr);
    assert!(info.sensors.hand_force);
    assert_eq!(s.hand_force, Some(Vec2::new(1.0, -2.0)));
    assert_per_brake(s.q, s.qdot, s.hand_torque, &cpr);
    assert!(seen
        .iter()
        .any(|c| c.enable() && c.torque_mnm == [100, 200, -300, -400]));
}

/// The generic two-brake shape `Dims<2, 2>` puts the same commands on the wire and reads
/// the same samples, bit for bit, as the planar driver.
#[test]
fn the_generic_two_brake_shape_is_the_planar_driver() {
    use hapbrake_core::shape::Dims;
    let info = ack_of(&[4096, 1000], &[1000, 565], protocol::FEATURE_FORCE_SENSOR);
    let t = Vec2::new(0.3, -2.0);
    let (a, ia, sa) = drive_shape::<Planar>(info, t, 20);
    let (b, ib, sb) = drive_shape::<Dims<2, 2>>(info, t, 20);
    assert_eq!(ia, ib);
    assert_eq!(sa, sb);
    let bits = |v: Vec2| v.to_array().map(f32::to_bits);
    assert_eq!(bits(a.q), bits(b.q));
    assert_eq!(bits(a.qdot), bits(b.qdot));
    assert_eq!(a.hand_force.map(bits), b.hand_force.map(bits));
    assert_eq!(a.hand_torque.map(bits), b.hand_torque.map(bits));
    assert_eq!(a.timestamp_us, b.timestamp_us);
}

/// A board of another count than the shape's is the mismatch naming both counts; a
/// board with a (2-D) force sensor is refused for a device of 1 or 3 DOF.
#[test]
fn a_shape_refuses_another_count_and_a_force_sensor_of_other_dims() {
    use hapbrake_core::shape::{Knob, Spatial};
    fn configure<S: Shape>(info: HelloAck) -> SerialError {
        let (master, slave) = pair();
        let stop = Arc::new(AtomicBool::new(false));
        let h = spawn_board(master, info, 0, stop.clone());
        let mut dev = SerialDevice::<S>::from_port(slave, SerialConfig::default());
        let e = dev.configure().unwrap_err();
        assert!(dev.activate().is_err(), "not configured");
        stop.store(true, Ordering::Relaxed);
        let seen = h.join().unwrap();
        assert!(seen.iter().all(|c| !c.enable()), "{seen:?}");
        e
    }
    let count = |board: u8, version: &str, host: u8| {
        format!("the board has {board} brake(s) (its HelloAck, protocol {version}), the host drives {host} (`brakes`: one per entry of the configuration's [brakes] torque_limit and gain, or per [[brake]] table of a --device description): connect the {host}-brake board, build the board's firmware for {host} brakes (HAPBRAKE_BRAKES={host}, docs/board.md), or describe the board's device and run it with --device FILE (docs/devices.md)")
    };
    for (e, board, version, host) in [
        (configure::<Knob>(ack_n(2)), 2, "2.0", 1),
        (configure::<Knob>(ack_n(3)), 3, "2.0", 1),
        (configure::<Spatial>(ack_n(1)), 1, "2.0", 3),
        (
            configure::<Spatial>(ack(PROTOCOL_VERSION_1, 2)),
            2,
            "1.0",
            3,
        ),
    ] {
        assert!(
            matches!(e, SerialError::BrakeCount { board: b, host: h, .. } if b == board && h == host),
            "{e:?}"
        );
        assert_eq!(e.kind(), ErrorKind::Mismatch);
        assert_eq!(e.to_string(), count(board, version, host));
    }
    let force = protocol::FEATURE_FORCE_SENSOR;
    for (e, dof) in [
        (configure::<Knob>(ack_of(&[4096], &[500], force)), 1),
        (
            configure::<Spatial>(ack_of(&[4096; 3], &[500; 3], force | FEATURE_TORQUE)),
            3,
        ),
    ] {
        assert!(
            matches!(e, SerialError::ForceDims { dof: d } if d == dof),
            "{e:?}"
        );
        assert_eq!(e.kind(), ErrorKind::Mismatch);
        let line = e.to_string();
        assert!(
            line.contains("force sensor is 2-D") && line.contains(&format!("has {dof} DOF")),
            "{line}"
        );
        assert!(!line.contains('\n'));
    }
}

/// A protocol 1.0 board of one brake (two slots, the second unused) is driven as a knob:
/// its commands keep the two slots, the second 0.
#[test]
fn a_protocol_1_0_board_of_one_brake_is_driven_as_a_knob() {
    use hapbrake_core::shape::Knob;
    let info = HelloAck {
        counts_per_rev: [4096, 0].into(),
        ..ack(PROTOCOL_VERSION_1, 1)
    };
    let (s, di, seen) = drive_shape::<Knob>(info, 0.5, 5);
    assert_eq!(di.brakes, 1);
    assert_eq!(di.counts(), [4096]);
    assert_eq!(di.limits(), [1.0]);
    assert_per_brake(s.q, s.qdot, s.hand_torque, &[4096]);
    assert!(seen.iter().all(|c| c.torque_mnm.len() == 2));
    assert!(seen.iter().any(|c| c.enable() && c.torque_mnm == [500, 0]));
}

/// A linear brake (the spatial arm's slider: counts per metre) reads in m and m/s once
/// marked; the rotary brakes keep 2π per revolution.
#[test]
fn a_linear_brake_reads_in_metres() {
    use hapbrake_core::shape::Spatial;
    use hapbrake_core::Vec3;
    let cpr = [4096, 4096, 200_000];
    let info = ack_of(&cpr, &[500, 500, 500], FEATURE_TORQUE);
    let run = |linear: &[bool]| {
        let (master, slave) = pair();
        let stop = Arc::new(AtomicBool::new(false));
        let h = spawn_board(master, info, 0, stop.clone());
        let mut dev = SerialDevice::<Spatial>::from_port(slave, test_cfg(50));
        dev.set_linear_brakes(linear);
        dev.configure().unwrap();
        dev.activate().unwrap();
        let mut s = dev.read().unwrap();
        for _ in 0..5 {
            dev.write(&BrakeCommand::new(Vec3::ZERO)).unwrap();
            s = dev.read().unwrap();
        }
        dev.deactivate().unwrap();
        stop.store(true, Ordering::Relaxed);
        h.join().unwrap();
        s
    };
    let rotary = run(&[]);
    let linear = run(&[false, false, true]);
    // the slider's 20 counts per ms on 200 000 counts per m: 0.1 m/s
    assert!((linear.qdot.z - 0.1).abs() < 1e-6, "{:?}", linear.qdot);
    assert!((rotary.qdot.z - 0.1 * std::f32::consts::TAU).abs() < 1e-5);
    assert_eq!(linear.qdot.x, rotary.qdot.x);
    assert_eq!(linear.qdot.y, rotary.qdot.y);
    assert!((linear.q.z * std::f32::consts::TAU - rotary.q.z).abs() < 1e-6);
}

mod encoding {
    use super::*;
    use hapbrake_core::{Vec3, Vec4};
    use proptest::prelude::*;

    fn torque() -> impl Strategy<Value = f32> {
        prop_oneof![
            -40.0f32..40.0,
            Just(f32::NAN),
            Just(f32::INFINITY),
            Just(-f32::INFINITY),
            any::<f32>(),
        ]
    }

    proptest! {
        /// The planar Command's torques are the formula of the planar driver before it was
        /// generic (`[torque_to_mnm(τ.x, limit₀), torque_to_mnm(τ.y, limit₁)]`), for any
        /// torque and limit: the same bytes on the wire.
        #[test]
        fn the_planar_command_is_the_planar_formula(x in torque(), y in torque(), l0: u16, l1: u16) {
            let limits = PerBrake::from([l0, l1]);
            let got = command_torques(Vec2::new(x, y), &limits, 2);
            prop_assert_eq!(got, [torque_to_mnm(x, l0), torque_to_mnm(y, l1)]);
        }

        /// Every shape's brake i goes to slot i with brake i's limit; a two-slot (1.0)
        /// board of one brake gets 0 in its second slot.
        #[test]
        fn each_brake_has_its_slot_and_its_limit(t in proptest::array::uniform4(torque()), l in proptest::array::uniform4(any::<u16>())) {
            let one = command_torques(t[0], &PerBrake::from([l[0]]), 1);
            prop_assert_eq!(one, [torque_to_mnm(t[0], l[0])]);
            let v1 = command_torques(t[0], &PerBrake::from([l[0], 7]), 2);
            prop_assert_eq!(v1, [torque_to_mnm(t[0], l[0]), 0]);
            let three = command_torques(Vec3::new(t[0], t[1], t[2]), &PerBrake::from([l[0], l[1], l[2]]), 3);
            prop_assert_eq!(three, [0, 1, 2].map(|i| torque_to_mnm(t[i], l[i])));
            let four = command_torques(Vec4::from_array(t), &PerBrake::from(l), 4);
            prop_assert_eq!(four, [0, 1, 2, 3].map(|i| torque_to_mnm(t[i], l[i])));
        }
    }
}
