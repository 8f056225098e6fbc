//! Tests of the CANopen master against the drive-side session (`crate::peer::canopen`).

use super::*;
use crate::driver::can::CanBus;
use crate::peer::canopen::{self as drive, DriveConfig, DriveSession};
use crate::wire::can::CanFrame;
use crate::wire::canopen::*;
use hapbrake_core::{BrakeCommand, Device, DeviceError, ErrorKind, Sensors, Vec2};
use master::sent_before_start;
use std::collections::VecDeque;
use std::time::Duration;

/// An in-memory bus whose other end is two drive sessions: every frame sent is
/// handled by both drives at once, their answers are queued for `recv`.
struct SimBus {
    drives: Vec<DriveSession>,
    rx: VecDeque<CanFrame>,
    t_us: u32,
    epoch: std::time::Instant,
    moving: bool,
    fault_at_sync: Option<u32>,
    warn_at_sync: Option<u32>,
    frozen_after: Option<u32>,
    syncs: u32,
    /// Frames the host sent.
    sent: Vec<CanFrame>,
    /// Frames queued for the host after the next NMT start (a stale heartbeat).
    after_start: Vec<CanFrame>,
    /// Nodes whose pre-operational heartbeat, queued before the NMT start, reaches
    /// the host after it and after an Operational heartbeat of each (05, 05, 7F, 7F:
    /// the Python peer's `LatePreopHeartbeats`).
    late_preop: Vec<u8>,
    late_started: Vec<u8>,
    /// The drive at this index never sees an NMT start (it stays pre-operational).
    deaf_to_start: Option<usize>,
    /// The heartbeats of this node are lost (the test sends its own).
    mute_heartbeats_of: Option<u8>,
    /// Drive `i` moves `i + 1` times as fast as the first (distinct feedback per drive).
    spread: bool,
}

#[derive(Debug, thiserror::Error)]
#[error("never")]
struct Never;
impl DeviceError for Never {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Other
    }
}

impl CanBus for SimBus {
    type Error = Never;
    fn send(&mut self, f: &CanFrame) -> Result<(), Never> {
        self.sent.push(*f);
        self.t_us = self.epoch.elapsed().as_micros() as u32;
        let mut out = Vec::new();
        let mut sync = false;
        if f.id() == 0 && f.data().first() == Some(&1) && !self.after_start.is_empty() {
            // the drives' stale pre-operational heartbeats arrive first
            out.append(&mut self.after_start);
        }
        for d in &mut self.drives {
            d.poll(self.t_us, &mut |g| out.push(g));
        }
        let start = f.id() == 0 && f.data().first() == Some(&1);
        for (i, d) in self.drives.iter_mut().enumerate() {
            if start && self.deaf_to_start == Some(i) {
                continue;
            }
            let ev = d.handle(f, self.t_us, &mut |g| out.push(g));
            sync |= ev == drive::DriveEvent::Sync;
        }
        if start && !self.late_preop.is_empty() {
            let to = f.data().get(1).copied().unwrap_or(0);
            let hb = |node, state| Message::Heartbeat { node, state }.encode().unwrap();
            for &n in &self.late_preop {
                if (to == 0 || to == n) && !self.late_started.contains(&n) {
                    self.late_started.push(n);
                    out.push(hb(n, NmtState::Operational));
                }
            }
            if self
                .late_preop
                .iter()
                .all(|n| self.late_started.contains(n))
            {
                for n in std::mem::take(&mut self.late_preop) {
                    out.push(hb(n, NmtState::PreOperational));
                }
            }
        }
        if sync {
            self.syncs += 1;
            if self.fault_at_sync == Some(self.syncs) {
                self.drives[1].inject_fault(0x2310, &mut |g| out.push(g));
            }
            if self.warn_at_sync == Some(self.syncs) {
                self.drives[0].warn(0x4210, &mut |g| out.push(g));
            }
            for (i, d) in self.drives.iter_mut().enumerate() {
                let k = match self.frozen_after {
                    Some(n) => self.syncs.min(n),
                    None => self.syncs,
                };
                let m = if self.spread { i as i32 + 1 } else { 1 };
                let p = if self.moving { k as i32 * 10 * m } else { 0 };
                d.set_feedback(p, if self.moving { 10_000 * m } else { 0 });
                d.transmit_pdos(&mut |g| out.push(g));
            }
        }
        if let Some(n) = self.mute_heartbeats_of {
            out.retain(|g| g.id() != 0x700 + u32::from(n));
        }
        self.rx.extend(out);
        Ok(())
    }
    fn recv(&mut self, _t: Duration) -> Result<Option<CanFrame>, Never> {
        Ok(self.rx.pop_front())
    }
}

fn bus_of<const K: usize>(descs: [drive::DriveDescription; K]) -> SimBus {
    let mut drives: Vec<DriveSession> = descs
        .into_iter()
        .map(DriveSession::with_description)
        .collect();
    let mut rx = VecDeque::new();
    for d in &mut drives {
        d.boot(0, &mut |f| rx.push_back(f));
    }
    SimBus {
        drives,
        rx,
        t_us: 0,
        epoch: std::time::Instant::now(),
        moving: true,
        fault_at_sync: None,
        warn_at_sync: None,
        frozen_after: None,
        syncs: 0,
        sent: Vec::new(),
        after_start: Vec::new(),
        late_preop: Vec::new(),
        late_started: Vec::new(),
        deaf_to_start: None,
        mute_heartbeats_of: None,
        spread: false,
    }
}

fn desc(node: u8) -> drive::DriveDescription {
    drive::DriveDescription::from(DriveConfig {
        node,
        rated_torque_mnm: 1000,
        max_torque_permille: 1000,
        increments_per_rev: 4096,
        heartbeat_ms: 0,
    })
}

fn bus() -> SimBus {
    bus_of([desc(1), desc(2)])
}

fn cfg() -> CanopenConfig {
    CanopenConfig {
        sync_retries: 0,
        heartbeat_producer_ms: 0,
        ..CanopenConfig::default()
    }
}

fn run_until_error(dev: &mut CanopenDevice<SimBus>, max: usize) -> Option<CanopenDeviceError> {
    for _ in 0..max {
        if let Err(e) = dev.read() {
            return Some(e);
        }
        dev.write(&BrakeCommand::new(Vec2::new(0.1, 0.1))).unwrap();
    }
    None
}

#[test]
fn master_configures_enables_and_runs() {
    let mut dev = CanopenDevice::new(bus(), cfg());
    let info = dev.configure().unwrap();
    assert_eq!(info.counts(), [4096, 4096]);
    assert!((info.torque_limit[0] - 1.0).abs() < 1e-6);
    assert!(dev.bus().drives.iter().all(|d| d.mode() == MODE_CST));
    dev.activate().unwrap();
    for _ in 0..10 {
        let s = dev.read().unwrap();
        assert!(s.q.x >= 0.0);
        dev.write(&BrakeCommand::new(Vec2::new(0.5, -0.25)))
            .unwrap();
    }
    assert_eq!(dev.bus().drives[0].output_permille(), 500);
    assert_eq!(dev.bus().drives[1].output_permille(), -250);
    let s = dev.read().unwrap();
    let v = 10_000.0 * std::f32::consts::TAU / 4096.0;
    assert!((s.qdot.x - v).abs() < 1e-3);
    dev.deactivate().unwrap();
    assert_eq!(dev.bus().drives[0].output_permille(), 0);
    assert_eq!(dev.bus().drives[0].state(), cia402::State::ReadyToSwitchOn);
}

#[test]
fn master_writes_the_host_loss_reaction_and_a_dead_host_releases() {
    let mut dev = CanopenDevice::new(bus(), cfg());
    dev.configure().unwrap();
    // 0x1016:1 = host 127, 60 ms; 0x6007 = 2 (disable voltage)
    for d in 1..=2u8 {
        assert_eq!(
            dev.sdo_read(d, OD_CONSUMER_HEARTBEAT, 1).unwrap(),
            (127 << 16) | 60
        );
        assert_eq!(dev.sdo_read(d, OD_ABORT_CONNECTION, 0).unwrap(), 2);
    }
    dev.activate().unwrap();
    for _ in 0..50 {
        dev.read().unwrap();
        dev.write(&BrakeCommand::new(Vec2::new(0.5, 0.5))).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(dev.host_heartbeats >= 2, "{}", dev.host_heartbeats);
    assert!(dev
        .bus()
        .sent
        .iter()
        .any(|f| f.id() == 0x77F && f.data() == [0x05]));
    assert_eq!(dev.bus().drives[0].output_permille(), 500);
    // the host dies: nothing more is sent; the drives only see time pass
    let mut b = std::mem::replace(dev.bus_mut(), bus());
    let t0 = std::time::Instant::now();
    let released = loop {
        std::thread::sleep(Duration::from_millis(1));
        let now = b.epoch.elapsed().as_micros() as u32;
        for d in &mut b.drives {
            d.poll(now, &mut |_| {});
        }
        if b.drives.iter().all(|d| d.output_permille() == 0) {
            break t0.elapsed();
        }
        assert!(t0.elapsed() < Duration::from_secs(2), "never released");
    };
    assert!(b.drives.iter().all(|d| d.host_lost()));
    assert_eq!(b.drives[0].state(), cia402::State::SwitchOnDisabled);
    // within the consumer time plus one host period of the last heartbeat
    assert!(
        released <= Duration::from_millis(60 + 20 + 50),
        "{released:?}"
    );
}

#[test]
fn a_clean_exit_switches_the_host_monitoring_off() {
    let mut dev = CanopenDevice::new(bus(), cfg());
    dev.configure().unwrap();
    dev.activate().unwrap();
    dev.read().unwrap();
    dev.deactivate().unwrap();
    assert_eq!(dev.sdo_read(1, OD_CONSUMER_HEARTBEAT, 1).unwrap(), 0);
}

/// Drives producing a heartbeat every 10 ms, and a master consuming it with a 100 ms
/// timeout (the start window).
fn heartbeat_bus() -> SimBus {
    let mut b = bus();
    for (i, node) in [1u8, 2].into_iter().enumerate() {
        b.drives[i] = DriveSession::with_description(drive::DriveDescription {
            config: DriveConfig {
                heartbeat_ms: 10,
                ..desc(node).config
            },
            ..desc(node)
        });
        b.drives[i].boot(0, &mut |_| {});
    }
    b
}

fn heartbeat_cfg() -> CanopenConfig {
    CanopenConfig {
        heartbeat_producer_ms: 10,
        heartbeat_timeout: Duration::from_millis(100),
        ..cfg()
    }
}

fn runs_clean(mut dev: CanopenDevice<SimBus>) -> CanopenDevice<SimBus> {
    dev.configure().unwrap();
    dev.activate().unwrap();
    for _ in 0..20 {
        dev.read().unwrap();
        dev.write(&BrakeCommand::RELEASE).unwrap();
    }
    dev
}

#[test]
fn a_stale_preoperational_heartbeat_after_the_start_is_not_an_error() {
    let mut b = heartbeat_bus();
    for node in [1u8, 2] {
        b.after_start.push(
            Message::Heartbeat {
                node,
                state: NmtState::PreOperational,
            }
            .encode()
            .unwrap(),
        );
    }
    let dev = runs_clean(CanopenDevice::new(b, heartbeat_cfg()));
    assert_eq!(dev.stale_heartbeats(), [1, 1]);
}

/// Issue 18 item 2: the pre-operational heartbeat arrives after the drive's first
/// Operational one, when configure has already seen both drives Operational; it used
/// to end the run in activate ("node 1: NMT state PreOperational").
#[test]
fn a_preoperational_heartbeat_behind_the_first_operational_one_is_not_an_error() {
    let mut b = heartbeat_bus();
    b.late_preop = vec![1, 2];
    let dev = runs_clean(CanopenDevice::new(b, heartbeat_cfg()));
    assert_eq!(dev.stale_heartbeats(), [1, 1]);
    assert!(dev.bus().late_preop.is_empty(), "the race was staged");
}

#[test]
fn a_drive_that_stays_preoperational_is_the_fault_when_the_window_ends() {
    let mut b = heartbeat_bus();
    b.deaf_to_start = Some(1);
    let mut dev = CanopenDevice::new(b, heartbeat_cfg());
    let t0 = std::time::Instant::now();
    let e = dev.configure().unwrap_err();
    let took = t0.elapsed();
    assert_eq!(
        e.to_string(),
        "node 2: NMT state PreOperational 100 ms after NMT start (expected Operational)"
    );
    assert_eq!(e.kind(), ErrorKind::DeviceFault);
    // (the simulated drives produce when the host sends: its heartbeat every 20 ms)
    assert!(
        dev.stale_heartbeats()[1] >= 2,
        "{:?}",
        dev.stale_heartbeats()
    );
    // the window is counted from the start, sent after the SDO configuration
    assert!(took >= Duration::from_millis(100), "{took:?}");
}

#[test]
fn outside_the_window_a_preoperational_heartbeat_is_the_fault_and_a_boot_up_always() {
    let mut dev = runs_clean(CanopenDevice::new(heartbeat_bus(), heartbeat_cfg()));
    // past the window (the drives' heartbeats go on while the loop runs)
    let t0 = std::time::Instant::now();
    while t0.elapsed() < Duration::from_millis(110) {
        dev.read().unwrap();
        dev.write(&BrakeCommand::RELEASE).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    let hb = |node, state| Message::Heartbeat { node, state }.encode().unwrap();
    // the last heartbeat of node 1 says pre-operational (none of its own follows)
    dev.bus_mut().mute_heartbeats_of = Some(1);
    dev.bus_mut().rx.push_back(hb(1, NmtState::PreOperational));
    let e = run_until_error(&mut dev, 5).expect("the fault");
    assert_eq!(
        e.to_string(),
        "node 1: NMT state PreOperational (expected Operational)"
    );
    // inside the window: a boot-up is a drive that reset, never a stale heartbeat
    let mut b = heartbeat_bus();
    b.after_start.push(hb(2, NmtState::BootUp));
    let mut dev = CanopenDevice::new(b, heartbeat_cfg());
    let e = dev.configure().unwrap_err();
    assert_eq!(
        e.to_string(),
        "node 2: NMT state BootUp (expected Operational)"
    );
}

#[test]
fn the_start_window_takes_only_preoperational_heartbeats_inside_it_as_stale() {
    let w = Duration::from_millis(200);
    let ms = Duration::from_millis;
    assert!(sent_before_start(NmtState::PreOperational, Some(ms(0)), w));
    assert!(sent_before_start(
        NmtState::PreOperational,
        Some(ms(199)),
        w
    ));
    assert!(!sent_before_start(
        NmtState::PreOperational,
        Some(ms(200)),
        w
    ));
    assert!(!sent_before_start(NmtState::PreOperational, None, w));
    for s in [NmtState::BootUp, NmtState::Stopped, NmtState::Operational] {
        assert!(!sent_before_start(s, Some(ms(1)), w), "{s:?}");
    }
}

#[test]
fn encoder_source_falls_back_and_names_the_key_when_there_is_none() {
    let mut d1 = desc(1);
    d1.has_encoder_resolution = false;
    let mut dev = CanopenDevice::new(bus_of([d1, desc(2)]), cfg());
    assert_eq!(dev.configure().unwrap().counts(), [4096, 4096], "0x6001");
    d1.has_cia406 = false;
    let mut dev = CanopenDevice::new(bus_of([d1, desc(2)]), cfg());
    let e = dev.configure().unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Incompatible);
    assert!(
        e.to_string().contains("canopen.drive1.encoder = \"fixed\""),
        "{e}"
    );
    let mut c = cfg();
    c.drive1.encoder = config::EncoderResolution::Fixed;
    c.drive1.increments_per_rev = Some(2000);
    let mut dev = CanopenDevice::new(bus_of([d1, desc(2)]), c);
    assert_eq!(dev.configure().unwrap().counts(), [2000, 4096]);
}

#[test]
fn mode_display_is_polled_until_it_follows() {
    let mut d2 = desc(2);
    d2.mode_display_delay_us = 10_000;
    let mut dev = CanopenDevice::new(bus_of([desc(1), d2]), cfg());
    dev.configure().unwrap();
    let mut c = cfg();
    c.mode_timeout = Duration::from_millis(2);
    d2.mode_display_delay_us = 200_000;
    let mut dev = CanopenDevice::new(bus_of([desc(1), d2]), c);
    let e = dev.configure().unwrap_err();
    assert!(e.to_string().contains("0x6061 shows 0, not 10"), "{e}");
    assert!(e.to_string().contains("canopen.mode_timeout_ms"), "{e}");
}

#[test]
fn the_drives_other_pdos_are_disabled() {
    let mut dev = CanopenDevice::new(bus(), cfg());
    dev.configure().unwrap();
    dev.activate().unwrap();
    dev.read().unwrap();
    let ids: Vec<u32> = dev.bus().rx.iter().map(|f| f.id()).collect();
    dev.write(&BrakeCommand::RELEASE).unwrap();
    let ids2: Vec<u32> = dev.bus().rx.iter().map(|f| f.id()).collect();
    for id in ids.iter().chain(&ids2) {
        assert!(
            ![0x381, 0x382, 0x481, 0x482].contains(id),
            "{ids:X?} {ids2:X?}"
        );
    }
    assert!(ids2.contains(&0x181) && ids2.contains(&0x282), "{ids2:X?}");
    assert_eq!(dev.bad_frames, 0);
    // without disabling, TPDO3/4 reach the host (and are counted as foreign)
    let mut dev = CanopenDevice::new(
        bus(),
        CanopenConfig {
            disable_other_pdos: false,
            ..cfg()
        },
    );
    dev.configure().unwrap();
    dev.activate().unwrap();
    dev.read().unwrap();
    dev.write(&BrakeCommand::RELEASE).unwrap();
    dev.read().unwrap();
    assert!(dev.bad_frames > 0);
}

#[test]
fn an_emcy_warning_is_counted_and_the_run_goes_on() {
    let mut b = bus();
    b.warn_at_sync = Some(10);
    let mut dev = CanopenDevice::new(b, cfg());
    dev.configure().unwrap();
    dev.activate().unwrap();
    assert!(run_until_error(&mut dev, 40).is_none());
    assert_eq!(dev.warning_count(), [1, 0]);
    let w = dev.take_warnings();
    assert_eq!(w.len(), 1);
    assert_eq!(w[0].emcy.code, 0x4210);
    assert!(
        w[0].to_string()
            .contains("node 1: EMCY 0x4210 (temperature)"),
        "{}",
        w[0]
    );
    // the same warning is an error under `all-errors`, or listed
    for c in [
        CanopenConfig {
            emcy_mode: config::EmcyMode::AllErrors,
            ..cfg()
        },
        CanopenConfig {
            emcy_errors: vec![emcy::CodePattern::parse("0x42xx").unwrap()],
            ..cfg()
        },
    ] {
        let mut b = bus();
        b.warn_at_sync = Some(10);
        let mut dev = CanopenDevice::new(b, c);
        dev.configure().unwrap();
        dev.activate().unwrap();
        let e = run_until_error(&mut dev, 40).expect("an error");
        assert!(e.to_string().contains("EMCY 0x4210"), "{e}");
    }
}

#[test]
fn probe_finds_both_drives_and_judges_them() {
    let mut d2 = desc(2);
    d2.supported_modes = 1 << 3; // profile torque only
    d2.has_encoder_resolution = false;
    d2.has_cia406 = false;
    let mut b = bus_of([desc(1), d2]);
    let cfg = probe::ProbeConfig {
        listen: Duration::from_millis(1),
        sdo_timeout: Duration::from_millis(1),
        first: 1,
        last: 5,
    };
    let r = probe::probe(&mut b, &cfg).unwrap();
    assert_eq!(r.iter().map(|n| n.node).collect::<Vec<_>>(), [1, 2]);
    assert_eq!(
        r[0].name.as_deref(),
        Some("hapbrake emulated CiA 402 brake drive")
    );
    assert_eq!(
        r[0].identity,
        [Some(0xDEF), Some(0x402), Some(0x10000), Some(1)]
    );
    assert!(r[0].verdict.usable, "{:?}", r[0].verdict);
    assert_eq!(r[0].encoder, Some((4096, "0x608F")));
    assert!(r[1].verdict.usable, "{:?}", r[1].verdict);
    let why = r[1].verdict.reasons.join("; ");
    assert!(
        why.contains("canopen.mode = 4") && why.contains("increments_per_rev"),
        "{why}"
    );
    // zero torque was the only write
    let writes: Vec<_> = b
        .sent
        .iter()
        .filter(|f| f.id() & 0x780 == 0x600 && f.data()[0] & 0xE0 == 0x20)
        .map(|f| (f.data()[1], f.data()[2], f.data()[4], f.data()[5]))
        .collect();
    assert_eq!(writes, [(0x71, 0x60, 0, 0), (0x71, 0x60, 0, 0)]);
}

#[test]
fn empty_table_says_what_to_check() {
    assert!(probe::table(&[]).contains("bit rate"));
}

#[test]
fn segmented_upload_reads_the_device_name() {
    let mut dev = CanopenDevice::new(bus(), cfg());
    let v = dev.sdo_upload(2, OD_DEVICE_NAME, 0).unwrap();
    assert_eq!(
        String::from_utf8(v).unwrap(),
        "hapbrake emulated CiA 402 brake drive"
    );
}

#[test]
fn a_node_that_never_answers_is_named() {
    let mut dev = CanopenDevice::new(
        bus(),
        CanopenConfig {
            nodes: vec![1, 9],
            ..cfg()
        },
    );
    let e = dev.configure().unwrap_err();
    assert!(e.to_string().starts_with("no node 9 answers"), "{e}");
    assert_eq!(e.kind(), ErrorKind::Disconnected);
}

#[test]
fn units_from_si_and_given() {
    let mut c = cfg();
    c.drive1.units = config::Units::Given;
    c.drive1.position_unit_rad = Some(0.5);
    c.drive1.velocity_unit_rad_s = Some(0.25);
    let mut dev = CanopenDevice::new(bus(), c);
    dev.configure().unwrap();
    dev.activate().unwrap();
    dev.read().unwrap();
    dev.write(&BrakeCommand::RELEASE).unwrap();
    let s = dev.read().unwrap();
    let pos = dev.bus().syncs as f32 * 10.0;
    assert!(
        (s.q.x - 0.5 * (pos - 10.0)).abs() < 1e-3 || (s.q.x - 0.5 * pos).abs() < 1e-3,
        "{:?}",
        s.q
    );
    assert!((s.qdot.x - 0.25 * 10_000.0).abs() < 1e-3, "{:?}", s.qdot);
    // factor group on a drive without 0x6091/0x6092/0x6096: identity (increments)
    let mut c = cfg();
    c.drive2.units = config::Units::FactorGroup;
    let mut dev = CanopenDevice::new(bus(), c);
    dev.configure().unwrap();
    dev.activate().unwrap();
    dev.read().unwrap();
    dev.write(&BrakeCommand::RELEASE).unwrap();
    let s = dev.read().unwrap();
    assert!(
        (s.qdot.y - 10_000.0 * std::f32::consts::TAU / 4096.0).abs() < 1e-3,
        "{:?}",
        s.qdot
    );
    // SI: 0x00B44700 = rpm: 1 rpm = 2π/60 rad/s
    let rpm = master::si_scale(0x00B4_4700, 1.0, true).unwrap();
    assert!((rpm - std::f64::consts::TAU / 60.0).abs() < 1e-12);
    let milli_rpm = master::si_scale(0xFDB4_4700, 1.0, true).unwrap();
    assert!((milli_rpm - rpm * 1e-3).abs() < 1e-15);
    assert_eq!(master::si_scale(0x00B5_0000, 0.01, false), Some(0.01));
    assert_eq!(
        master::si_scale(0x0001_0300, 1.0, true),
        None,
        "metres are no angle"
    );
}

#[test]
fn emcy_ends_the_run_with_the_decoded_code() {
    let mut b = bus();
    b.fault_at_sync = Some(20);
    let mut dev = CanopenDevice::new(b, cfg());
    dev.configure().unwrap();
    dev.activate().unwrap();
    let err = loop {
        match dev.read() {
            Ok(_) => dev.write(&BrakeCommand::new(Vec2::new(0.1, 0.1))).unwrap(),
            Err(e) => break e,
        }
    };
    assert_eq!(err.kind(), ErrorKind::DeviceFault);
    let msg = err.to_string();
    assert!(msg.contains("node 2") && msg.contains("0x2310"), "{msg}");
    // while the condition persists, activate() cannot reset it and says why
    let e = dev.activate().unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Timeout);
    let msg = e.to_string();
    assert!(msg.contains("node 2: Fault (EMCY 0x2310"), "{msg}");
    // activate() resets the fault once the condition is gone
    dev.bus_mut().drives[1].clear_fault_condition();
    dev.activate().unwrap();
}

#[test]
fn frozen_position_with_velocity_is_stale() {
    let mut b = bus();
    b.frozen_after = Some(10);
    let mut dev = CanopenDevice::new(b, cfg());
    dev.configure().unwrap();
    dev.activate().unwrap();
    let mut ticks = 0;
    let err = loop {
        ticks += 1;
        match dev.read() {
            Ok(_) => dev.write(&BrakeCommand::RELEASE).unwrap(),
            Err(e) => break e,
        }
        // ticks 1 ms apart: the position should move 10 increments per tick
        std::thread::sleep(Duration::from_millis(1));
    };
    assert_eq!(err.kind(), ErrorKind::Sensor);
    assert!(ticks <= 15, "detected after {ticks} ticks");
    assert!(err.to_string().contains("stale encoder"), "{err}");
}

#[test]
fn a_silent_heartbeat_is_detected_while_pdos_go_on() {
    let mut dev = CanopenDevice::new(
        bus(),
        CanopenConfig {
            heartbeat_producer_ms: 10,
            heartbeat_timeout: Duration::from_millis(150),
            ..cfg()
        },
    );
    dev.configure().unwrap();
    dev.activate().unwrap();
    for _ in 0..30 {
        dev.read().unwrap();
        dev.write(&BrakeCommand::RELEASE).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    // node 2 stops producing heartbeats (0x1017 := 0) but still answers SYNC
    dev.sdo_write(2, OD_HEARTBEAT_TIME, 0, 0, 2).unwrap();
    let t0 = std::time::Instant::now();
    let err = loop {
        match dev.read() {
            Ok(_) => dev.write(&BrakeCommand::RELEASE).unwrap(),
            Err(e) => break e,
        }
        std::thread::sleep(Duration::from_millis(1));
        assert!(t0.elapsed() < Duration::from_secs(2), "never detected");
    };
    assert_eq!(err.kind(), ErrorKind::Disconnected, "{err}");
    assert!(err.to_string().contains("node 2: no heartbeat"), "{err}");
}

#[test]
fn without_tpdo2_velocity_is_differenced_and_the_load_drops() {
    let mut dev = CanopenDevice::new(
        bus(),
        CanopenConfig {
            velocity_pdo: false,
            ..cfg()
        },
    );
    assert_eq!(dev.bus_load(1000.0).bits, 475);
    dev.configure().unwrap();
    dev.activate().unwrap();
    let mut last = None;
    for _ in 0..20 {
        last = Some(dev.read().unwrap());
        dev.write(&BrakeCommand::RELEASE).unwrap();
        // the drives answer the SYNC with TPDO1 only
        let ids: Vec<u32> = dev.bus().rx.iter().map(|f| f.id()).collect();
        assert!(ids.contains(&0x181) && ids.contains(&0x182), "{ids:X?}");
        assert!(!ids.iter().any(|id| id & 0x780 == 0x280), "{ids:X?}");
        std::thread::sleep(Duration::from_millis(1));
    }
    let s = last.unwrap();
    // 10 increments per SYNC, ≥ 1 ms apart on the host clock
    assert!(s.qdot.x > 0.0, "{:?}", s.qdot);
    assert!(s.qdot.x < 10.0 * std::f32::consts::TAU / 4096.0 / 0.9e-3);
}

#[test]
fn wrong_profile_is_incompatible() {
    struct NotADrive;
    impl CanBus for NotADrive {
        type Error = Never;
        fn send(&mut self, _f: &CanFrame) -> Result<(), Never> {
            Ok(())
        }
        fn recv(&mut self, _t: Duration) -> Result<Option<CanFrame>, Never> {
            Ok(Some(
                Message::SdoResponse {
                    node: 1,
                    response: SdoResponse::Upload {
                        index: OD_DEVICE_TYPE,
                        sub: 0,
                        data: 0x0001_0191u32.to_le_bytes(),
                        len: 4,
                    },
                }
                .encode()
                .unwrap(),
            ))
        }
    }
    let mut dev = CanopenDevice::new(NotADrive, cfg());
    let e = dev.configure().unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Incompatible);
    assert!(e.to_string().contains("401"), "{e}");
}

#[test]
fn silent_drive_times_out_naming_the_pdo() {
    let mut b = bus();
    let mut dev = CanopenDevice::new(
        {
            b.moving = true;
            b
        },
        cfg(),
    );
    dev.configure().unwrap();
    dev.activate().unwrap();
    dev.bus_mut().drives[1].set_silent(true);
    let e = dev.read().unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Timeout);
    assert!(e.to_string().contains("TPDO1 of node 2"), "{e}");
}

// ---- the master of N drives (1 and 3), without the 2-DOF Device ----

fn n_master<const N: usize>(b: SimBus, c: CanopenConfig, ids: [u8; N]) -> CanopenDevice<SimBus, N> {
    let drives = std::array::from_fn(|_| DriveOptions::default());
    CanopenDevice::with_nodes(b, c, ids, drives)
}

/// Start-up to Operational and Operation enabled, a distinct set-point per drive reaches
/// that drive, the feedback of every drive is read, deactivate releases every drive.
fn n_nodes_run<const N: usize>(ids: [u8; N]) {
    let mut dev = n_master(bus_of(ids.map(desc)), cfg(), ids);
    dev.configure_nodes().unwrap();
    assert_eq!(dev.bus().drives.len(), N);
    assert!(dev.bus().drives.iter().all(|d| d.mode() == MODE_CST));
    for id in ids {
        // the host-loss reaction is written on every drive
        assert_eq!(
            dev.sdo_read(id, OD_CONSUMER_HEARTBEAT, 1).unwrap(),
            (127 << 16) | 60
        );
    }
    // NMT start reached every drive: a drive outputs torque only when Operational
    dev.activate_nodes().unwrap();
    assert!(dev
        .states()
        .iter()
        .all(|s| *s == Some(cia402::State::OperationEnabled)));
    let set: [f32; N] =
        std::array::from_fn(|k| 0.1 * (k as f32 + 1.0) * if k % 2 == 0 { 1.0 } else { -1.0 });
    let mut last = None;
    for _ in 0..10 {
        let f = dev.read_nodes().unwrap();
        last = Some(f);
        dev.write_nodes(true, set).unwrap();
    }
    for (k, d) in dev.bus().drives.iter().enumerate() {
        assert_eq!(
            f32::from(d.output_permille()),
            (set[k] * 1000.0).round(),
            "node {}",
            d.node()
        );
    }
    let f = dev.read_nodes().unwrap();
    let v = 10_000.0 * std::f32::consts::TAU / 4096.0;
    let prev = last.unwrap();
    for (k, n) in f.nodes.into_iter().enumerate() {
        assert!((n.qdot - v).abs() < 1e-3, "node {}: {n:?}", ids[k]);
        // the position of each drive moved by 10 increments since the previous SYNC
        let step = (n.q - prev.nodes[k].q) / (std::f32::consts::TAU / 4096.0);
        assert!((step - 10.0).abs() < 1e-2, "node {}: {step}", ids[k]);
        assert_eq!(n.statusword, dev.bus().drives[k].statusword());
    }
    dev.deactivate_nodes().unwrap();
    for d in &dev.bus().drives {
        assert_eq!(d.output_permille(), 0);
        assert_eq!(d.state(), cia402::State::ReadyToSwitchOn);
    }
    for id in ids {
        assert_eq!(dev.sdo_read(id, OD_CONSUMER_HEARTBEAT, 1).unwrap(), 0);
    }
}

#[test]
fn one_node_starts_runs_and_releases() {
    n_nodes_run([5]);
}

#[test]
fn three_nodes_start_run_and_release() {
    n_nodes_run([1, 2, 3]);
    n_nodes_run([9, 4, 127 - 1]);
}

#[test]
fn the_node_ids_are_checked_at_configure() {
    let e = |ids: [u8; 3]| {
        n_master(bus_of(ids.map(desc)), cfg(), ids)
            .configure_nodes()
            .unwrap_err()
            .to_string()
    };
    assert_eq!(e([1, 2, 1]), "canopen.nodes: node id 1 is given twice");
    assert_eq!(e([1, 0, 3]), "canopen.nodes: node id 0 is not in 1..=127");
    assert_eq!(
        e([1, 127, 3]),
        "canopen.nodes: node id 127 is the host's (canopen.master_node_id)"
    );
    let nine = n_master(bus(), cfg(), [1, 2, 3, 4, 5, 6, 7, 8, 9])
        .configure_nodes()
        .unwrap_err();
    assert_eq!(
        nine.to_string(),
        "canopen.nodes: 9 nodes; the master takes 1 to 8"
    );
}

/// Every RPDO1 to `id` after the `from`-th frame the host sent says Shutdown at 0 ‰.
fn shutdown_sent_to(b: &SimBus, from: usize, id: u8) -> bool {
    b.sent[from..].iter().any(|f| {
        f.id() == 0x200 + u32::from(id) && f.data().get(..4) == Some(&[0x06, 0x00, 0x00, 0x00])
    })
}

/// One of 3 drives falls silent (no PDO, SDO or heartbeat): the next read names it
/// within `pdo_timeout` × (1 + `sync_retries`) of the SYNC, and deactivate sends every
/// drive Shutdown at 0 ‰; the others leave Operation enabled.
#[test]
fn one_silent_node_of_three_releases_every_node() {
    let ids = [1, 2, 3];
    for silent in 0..3 {
        let c = CanopenConfig {
            sync_retries: 1,
            ..cfg()
        };
        let mut dev = n_master(bus_of(ids.map(desc)), c, ids);
        dev.configure_nodes().unwrap();
        dev.activate_nodes().unwrap();
        for _ in 0..5 {
            dev.read_nodes().unwrap();
            dev.write_nodes(true, [0.5; 3]).unwrap();
        }
        assert!(dev.bus().drives.iter().all(|d| d.output_permille() == 500));
        dev.read_nodes().unwrap();
        dev.bus_mut().drives[silent].set_silent(true);
        let t0 = std::time::Instant::now();
        dev.write_nodes(true, [0.5; 3]).unwrap();
        let e = dev.read_nodes().unwrap_err();
        let detected = t0.elapsed();
        let from = dev.bus().sent.len();
        dev.deactivate_nodes().unwrap();
        let released = t0.elapsed();
        assert!(
            matches!(&e, CanopenDeviceError::PdoTimeout { missing, .. } if missing == &format!("TPDO1 of node {}, TPDO2 of node {}", ids[silent], ids[silent])),
            "{e}"
        );
        // the bound of docs/safety.md: pdo_timeout (4 ms) × (1 + sync_retries) from the
        // SYNC, host stalls excepted (this machine is shared: a wide margin above it; a
        // wait for the heartbeat timeout instead, 200 ms, would fail)
        eprintln!(
            "node {} silent: detected {detected:?}, released {released:?}",
            ids[silent]
        );
        assert!(detected >= Duration::from_millis(8), "{detected:?}");
        assert!(detected < Duration::from_millis(8 + 60), "{detected:?}");
        assert!(released < Duration::from_millis(8 + 90), "{released:?}");
        for (k, d) in dev.bus().drives.iter().enumerate() {
            assert!(shutdown_sent_to(dev.bus(), from, ids[k]), "node {}", ids[k]);
            if k != silent {
                assert_eq!(d.output_permille(), 0);
                assert_eq!(d.state(), cia402::State::ReadyToSwitchOn);
            }
        }
    }
}

/// One of 3 drives' heartbeat stops (its PDOs go on): the heartbeat consumer names it
/// within `heartbeat_timeout`, and every drive is released.
#[test]
fn one_of_three_heartbeats_stopping_releases_every_node() {
    let ids = [1, 2, 3];
    let mut b = bus_of(ids.map(desc));
    for (i, node) in ids.into_iter().enumerate() {
        b.drives[i] = DriveSession::with_description(drive::DriveDescription {
            config: DriveConfig {
                heartbeat_ms: 10,
                ..desc(node).config
            },
            ..desc(node)
        });
        b.drives[i].boot(0, &mut |_| {});
    }
    let mut dev = n_master(b, heartbeat_cfg(), ids);
    dev.configure_nodes().unwrap();
    dev.activate_nodes().unwrap();
    for _ in 0..20 {
        dev.read_nodes().unwrap();
        dev.write_nodes(true, [0.2; 3]).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    dev.bus_mut().mute_heartbeats_of = Some(3);
    let t0 = std::time::Instant::now();
    let e = loop {
        match dev.read_nodes() {
            Err(e) => break e,
            Ok(_) => dev.write_nodes(true, [0.2; 3]).unwrap(),
        }
        std::thread::sleep(Duration::from_millis(1));
        assert!(t0.elapsed() < Duration::from_secs(2), "never detected");
    };
    let detected = t0.elapsed();
    eprintln!("node 3's heartbeat muted: detected {detected:?}");
    assert!(
        matches!(e, CanopenDeviceError::HeartbeatTimeout { node: 3, .. }),
        "{e}"
    );
    // the heartbeat_timeout (100 ms) from the last heartbeat, sent ≤ 10 ms before the mute
    assert!(detected >= Duration::from_millis(100 - 10), "{detected:?}");
    assert!(detected < Duration::from_millis(100 + 30), "{detected:?}");
    dev.deactivate_nodes().unwrap();
    for d in &dev.bus().drives {
        assert_eq!(d.output_permille(), 0);
        assert_eq!(d.state(), cia402::State::ReadyToSwitchOn);
    }
}

/// Three drives through `Device<Spatial>`: the info names each drive's increments and
/// torque limit, brake `i`'s torque reaches drive `i` (‰ of its own rated torque), and
/// drive `i`'s angle and velocity come back as component `i`.
#[test]
fn three_drives_are_a_spatial_device() {
    use hapbrake_core::shape::Spatial;
    use hapbrake_core::Vec3;
    let (incs, rated, max) = ([4096, 8192, 2048], [1000, 2000, 500], [1000, 400, 800]);
    let descs: [_; 3] = std::array::from_fn(|i| {
        drive::DriveDescription::from(DriveConfig {
            node: i as u8 + 1,
            rated_torque_mnm: rated[i],
            max_torque_permille: max[i],
            increments_per_rev: incs[i],
            heartbeat_ms: 0,
        })
    });
    let mut b = bus_of(descs);
    b.spread = true;
    let mut dev = n_master(b, cfg(), [1, 2, 3]);
    let info = Device::<Spatial>::configure(&mut dev).unwrap();
    assert_eq!(info.brakes, 3);
    assert_eq!(info.counts(), incs);
    let want = [1.0, 0.8, 0.4];
    for (l, w) in info.limits().iter().zip(want) {
        assert!((l - w).abs() < 1e-6, "{:?}", info.limits());
    }
    Device::<Spatial>::activate(&mut dev).unwrap();
    let torque = Vec3::new(0.3, -0.5, 0.2);
    let mut prev = None;
    for _ in 0..10 {
        let s: Sensors<Spatial> = dev.read().unwrap();
        prev = Some(s);
        dev.write(&BrakeCommand::new(torque)).unwrap();
    }
    let out: Vec<i16> = dev
        .bus()
        .drives
        .iter()
        .map(|d| d.output_permille())
        .collect();
    assert_eq!(out, [300, -250, 400]);
    let s: Sensors<Spatial> = dev.read().unwrap();
    let prev = prev.unwrap();
    for (i, &inc) in incs.iter().enumerate() {
        let per_inc = std::f32::consts::TAU / inc as f32;
        let v = 10_000.0 * (i as f32 + 1.0) * per_inc;
        assert!((s.qdot[i] - v).abs() < 1e-3 * v, "brake {i}: {:?}", s.qdot);
        let step = (s.q[i] - prev.q[i]) / per_inc;
        assert!(
            (step - 10.0 * (i as f32 + 1.0)).abs() < 1e-2,
            "brake {i}: {step}"
        );
    }
    assert_eq!((s.hand_force, s.hand_torque), (None, None));
    Device::<Spatial>::deactivate(&mut dev).unwrap();
    assert!(dev
        .bus()
        .drives
        .iter()
        .all(|d| d.output_permille() == 0 && d.state() == cia402::State::ReadyToSwitchOn));
}

/// One drive through `Device<Knob>` and four through `Device<Planar4>`: the shapes'
/// commands reach their drives.
#[test]
fn one_and_four_drives_are_a_knob_and_a_planar4_device() {
    use hapbrake_core::shape::{Knob, Planar4};
    use hapbrake_core::Vec4;
    let mut knob = n_master(bus_of([desc(7)]), cfg(), [7]);
    let info = Device::<Knob>::configure(&mut knob).unwrap();
    assert_eq!((info.brakes, info.counts()), (1, &[4096][..]));
    Device::<Knob>::activate(&mut knob).unwrap();
    for _ in 0..3 {
        let _: Sensors<Knob> = knob.read().unwrap();
        knob.write(&BrakeCommand::new(-0.125f32)).unwrap();
    }
    assert_eq!(knob.bus().drives[0].output_permille(), -125);
    Device::<Knob>::deactivate(&mut knob).unwrap();
    assert_eq!(knob.bus().drives[0].output_permille(), 0);

    let ids = [1, 2, 3, 4];
    let mut p4 = n_master(bus_of(ids.map(desc)), cfg(), ids);
    assert_eq!(Device::<Planar4>::configure(&mut p4).unwrap().brakes, 4);
    Device::<Planar4>::activate(&mut p4).unwrap();
    for _ in 0..3 {
        let _: Sensors<Planar4> = p4.read().unwrap();
        p4.write(&BrakeCommand::new(Vec4::new(0.1, -0.2, 0.3, -0.4)))
            .unwrap();
    }
    let out: Vec<i16> = p4
        .bus()
        .drives
        .iter()
        .map(|d| d.output_permille())
        .collect();
    assert_eq!(out, [100, -200, 300, -400]);
    Device::<Planar4>::deactivate(&mut p4).unwrap();
}

/// `new` (the planar device of 2 drives) with a `nodes` list of another length refuses
/// at configure with the line naming `canopen.nodes` and both counts, before any frame.
#[test]
fn new_with_another_count_of_nodes_refuses_before_any_frame() {
    let mut dev = CanopenDevice::new(
        bus(),
        CanopenConfig {
            nodes: vec![1, 2, 3],
            ..cfg()
        },
    );
    let e = dev.configure().unwrap_err();
    assert!(matches!(e, CanopenDeviceError::Config(_)), "{e:?}");
    let text = e.to_string();
    assert!(
        text.contains("canopen.nodes = [1, 2, 3] has 3 node id(s)") && text.contains("2 brake(s)"),
        "{text}"
    );
    assert!(dev.bus().sent.is_empty(), "{:?}", dev.bus().sent);
}

/// 1 to 8 different ids validate; a repeated id among 3, a ninth id, none: one error
/// each, naming `canopen.nodes`.
#[test]
fn nodes_of_one_to_eight_validate() {
    let with = |nodes: Vec<u8>| CanopenConfig {
        nodes,
        master_node_id: 100,
        ..CanopenConfig::default()
    };
    for n in 1..=8u8 {
        assert_eq!(with((1..=n).collect()).errors(), vec![], "{n} nodes");
    }
    let e = with(vec![4, 5, 4]).validate().unwrap_err();
    assert_eq!(e.field, "canopen.nodes");
    assert!(e.to_string().contains("different node ids"), "{e}");
    let e = with((1..=9).collect()).validate().unwrap_err();
    assert!(e.to_string().contains("1 to 8 node ids"), "{e}");
    assert!(with(vec![]).validate().is_err());
    let e = with(vec![1, 100]).validate().unwrap_err();
    assert_eq!(e.field, "canopen.master_node_id");
    // drive 3's options are checked under their own key
    let mut c = with(vec![1, 2, 3]);
    c.drive3.encoder = EncoderResolution::Fixed;
    assert_eq!(
        c.validate().unwrap_err().field,
        "canopen.drive3.increments_per_rev"
    );
}

/// A linear brake's drive (`set_linear_brakes`: the spatial arm's third) reads in m and
/// m/s, its resolution per m; the rotary drives beside it keep rad; "si" units (angles)
/// are refused for it at configure, naming the key.
#[test]
fn a_linear_drive_reads_in_metres() {
    let ids = [1, 2, 3];
    let mut b = bus_of(ids.map(desc));
    b.moving = true;
    let mut dev = n_master(b, cfg(), ids);
    dev.set_linear_brakes(&[false, false, true]);
    dev.configure_nodes().unwrap();
    dev.activate_nodes().unwrap();
    dev.read_nodes().unwrap();
    let f = dev.read_nodes().unwrap();
    // the sim bus moves every shaft at 10 000 increments/s; the resolution is 4096
    let rotary = 10_000.0 * std::f32::consts::TAU / 4096.0;
    let linear = 10_000.0 / 4096.0;
    assert!((f.nodes[0].qdot - rotary).abs() < 1e-3, "{:?}", f.nodes[0]);
    assert!((f.nodes[1].qdot - rotary).abs() < 1e-3, "{:?}", f.nodes[1]);
    assert!((f.nodes[2].qdot - linear).abs() < 1e-4, "{:?}", f.nodes[2]);
    dev.deactivate_nodes().unwrap();

    let mut c = cfg();
    c.drive3.units = Units::Si;
    let drives = c.drive_options::<3>();
    let mut dev = CanopenDevice::with_nodes(bus_of(ids.map(desc)), c, ids, drives);
    dev.set_linear_brakes(&[false, false, true]);
    let e = dev.configure_nodes().unwrap_err();
    assert!(
        e.to_string().contains("canopen.drive3.units") && e.to_string().contains("linear"),
        "{e}"
    );
}
