use super::drive::{DriveConfig, DriveSession};
use super::*;
use proptest::prelude::*;

#[test]
fn known_frames() {
    let f = Message::Rpdo1 {
        node: 3,
        controlword: 0x000F,
        target_torque: -250,
    }
    .encode()
    .unwrap();
    assert_eq!(f.id(), 0x203);
    assert_eq!(f.data(), &[0x0F, 0x00, 0x06, 0xFF]);
    let f = Message::Nmt {
        command: NmtCommand::Start,
        node: 0,
    }
    .encode()
    .unwrap();
    assert_eq!((f.id(), f.data()), (0, &[1u8, 0][..]));
    let f = Message::SdoRequest {
        node: 1,
        request: SdoRequest::Download {
            index: 0x6060,
            sub: 0,
            data: [10, 0, 0, 0],
            len: 1,
        },
    }
    .encode()
    .unwrap();
    assert_eq!(f.id(), 0x601);
    assert_eq!(f.data(), &[0x2F, 0x60, 0x60, 0x00, 10, 0, 0, 0]);
    assert_eq!(
        decode(&CanFrame::new(0x080, &[]).unwrap()),
        Ok(Message::Sync { counter: None })
    );
}

#[test]
fn sdo_abort_and_emcy_are_decoded() {
    let f = CanFrame::new(0x582, &[0x80, 0x60, 0x60, 0x00, 0x30, 0x00, 0x09, 0x06]).unwrap();
    match decode(&f).unwrap() {
        Message::SdoResponse {
            node: 2,
            response: SdoResponse::Abort { index, sub, code },
        } => {
            assert_eq!((index, sub, code), (0x6060, 0, 0x0609_0030));
            assert_eq!(
                sdo_abort_description(code),
                "invalid value for parameter (download only)"
            );
        }
        m => panic!("{m:?}"),
    }
    let f = CanFrame::new(0x081, &[0x10, 0x23, 0x03, 1, 2, 3, 4, 5]).unwrap();
    match decode(&f).unwrap() {
        Message::Emcy { node: 1, emcy } => {
            assert_eq!(emcy.code, 0x2310);
            assert_eq!(emcy.register, 3);
            assert_eq!(emcy.vendor, [1, 2, 3, 4, 5]);
            assert_eq!(emcy.description(), "continuous over-current");
        }
        m => panic!("{m:?}"),
    }
}

#[test]
fn errors_name_the_cob_id() {
    assert_eq!(
        decode(&CanFrame::new(0x181, &[1, 2]).unwrap()),
        Err(CanopenError::BadLength {
            cob_id: 0x181,
            expected: 6,
            got: 2
        })
    );
    assert_eq!(
        decode(&CanFrame::new(0x581, &[0x01, 0, 0, 0, 0, 0, 0, 0]).unwrap()),
        Err(CanopenError::BadSdoCommand {
            cob_id: 0x581,
            command: 1
        })
    );
    assert_eq!(
        decode(&CanFrame::new(0x701, &[0x33]).unwrap()),
        Err(CanopenError::BadNmtState {
            node: 1,
            state: 0x33
        })
    );
    assert!(Message::Heartbeat {
        node: 0,
        state: NmtState::Operational
    }
    .encode()
    .is_err());
}

fn drive(node: u8) -> DriveSession {
    DriveSession::new(DriveConfig {
        node,
        rated_torque_mnm: 1000,
        max_torque_permille: 1000,
        increments_per_rev: 4096,
        heartbeat_ms: 0,
    })
}

#[test]
fn drive_session_configures_and_enables() {
    let mut d = drive(1);
    let mut out = Vec::new();
    d.boot(0, &mut |f| out.push(f));
    assert_eq!(
        decode(&out[0]),
        Ok(Message::Heartbeat {
            node: 1,
            state: NmtState::BootUp
        })
    );
    out.clear();
    let sdo = Message::SdoRequest {
        node: 1,
        request: SdoRequest::Download {
            index: OD_MODES_OF_OPERATION,
            sub: 0,
            data: [10, 0, 0, 0],
            len: 1,
        },
    }
    .encode()
    .unwrap();
    d.handle(&sdo, 0, &mut |f| out.push(f));
    assert!(matches!(
        decode(&out[0]),
        Ok(Message::SdoResponse {
            node: 1,
            response: SdoResponse::DownloadAck { .. }
        })
    ));
    let start = Message::Nmt {
        command: NmtCommand::Start,
        node: 0,
    }
    .encode()
    .unwrap();
    d.handle(&start, 0, &mut |f| out.push(f));
    let mut cw = 0;
    for _ in 0..4 {
        let next = d.state().controlword_towards_enabled(cw);
        let rpdo = Message::Rpdo1 {
            node: 1,
            controlword: next,
            target_torque: 300,
        }
        .encode()
        .unwrap();
        d.handle(&rpdo, 0, &mut |f| out.push(f));
        cw = next;
    }
    assert_eq!(d.state(), cia402::State::OperationEnabled);
    assert_eq!(d.output_permille(), 300);
    assert_eq!(d.output_mnm(), 300);
    out.clear();
    d.inject_fault(0x2310, &mut |f| out.push(f));
    assert_eq!(d.output_permille(), 0);
    assert!(matches!(decode(&out[0]), Ok(Message::Emcy { node: 1, .. })));
}

fn arb_message() -> impl Strategy<Value = Message> {
    let node = 1u8..=127;
    let nmt = prop_oneof![
        Just(NmtCommand::Start),
        Just(NmtCommand::Stop),
        Just(NmtCommand::PreOperational),
        Just(NmtCommand::ResetNode),
        Just(NmtCommand::ResetCommunication)
    ];
    let state = prop_oneof![
        Just(NmtState::BootUp),
        Just(NmtState::Stopped),
        Just(NmtState::Operational),
        Just(NmtState::PreOperational)
    ];
    prop_oneof![
        (nmt, 0u8..=127).prop_map(|(command, node)| Message::Nmt { command, node }),
        proptest::option::of(any::<u8>()).prop_map(|counter| Message::Sync { counter }),
        (node.clone(), any::<u16>(), any::<u8>(), any::<[u8; 5]>()).prop_map(
            |(node, code, register, vendor)| Message::Emcy {
                node,
                emcy: Emcy {
                    code,
                    register,
                    vendor
                }
            }
        ),
        (node.clone(), any::<u16>(), any::<i32>()).prop_map(|(node, statusword, position)| {
            Message::Tpdo1 {
                node,
                statusword,
                position,
            }
        }),
        (node.clone(), any::<i32>()).prop_map(|(node, velocity)| Message::Tpdo2 { node, velocity }),
        (node.clone(), any::<u16>(), any::<i16>()).prop_map(
            |(node, controlword, target_torque)| Message::Rpdo1 {
                node,
                controlword,
                target_torque
            }
        ),
        (
            node.clone(),
            any::<u16>(),
            any::<u8>(),
            any::<[u8; 4]>(),
            1u8..=4
        )
            .prop_map(|(node, index, sub, data, len)| Message::SdoRequest {
                node,
                request: SdoRequest::Download {
                    index,
                    sub,
                    data,
                    len
                }
            }),
        (node.clone(), any::<u16>(), any::<u8>()).prop_map(|(node, index, sub)| {
            Message::SdoRequest {
                node,
                request: SdoRequest::Upload { index, sub },
            }
        }),
        (
            node.clone(),
            any::<u16>(),
            any::<u8>(),
            any::<[u8; 4]>(),
            1u8..=4
        )
            .prop_map(|(node, index, sub, data, len)| Message::SdoResponse {
                node,
                response: SdoResponse::Upload {
                    index,
                    sub,
                    data,
                    len
                }
            }),
        (node.clone(), any::<u16>(), any::<u8>(), any::<u32>()).prop_map(
            |(node, index, sub, code)| Message::SdoResponse {
                node,
                response: SdoResponse::Abort { index, sub, code }
            }
        ),
        (node.clone(), any::<u16>(), any::<u8>()).prop_map(|(node, index, sub)| {
            Message::SdoResponse {
                node,
                response: SdoResponse::DownloadAck { index, sub },
            }
        }),
        (node, state).prop_map(|(node, state)| Message::Heartbeat { node, state }),
    ]
}

proptest! {
    #[test]
    fn decode_never_panics(id in 0u32..0x800, ext in any::<bool>(), rtr in any::<bool>(),
                           data in proptest::collection::vec(any::<u8>(), 0..=8)) {
        let f = if rtr {
            CanFrame::remote(id, ext, data.len() as u8).unwrap()
        } else {
            CanFrame::with_id(id, ext, &data).unwrap()
        };
        let _ = decode(&f);
        let mut d = drive(1);
        let _ = d.handle(&f, 0, &mut |_| {});
        let _ = d.output_permille();
    }

    #[test]
    fn encode_decode_round_trips(m in arb_message()) {
        let f = m.encode().unwrap();
        prop_assert_eq!(decode(&f), Ok(m));
    }

    #[test]
    fn drive_never_panics_on_message_streams(ms in proptest::collection::vec(arb_message(), 0..40)) {
        let mut d = drive(5);
        for (t, m) in ms.iter().enumerate() {
            let f = m.encode().unwrap();
            d.handle(&f, t as u32, &mut |_| {});
            d.poll(t as u32 * 1000, &mut |_| {});
            d.transmit_pdos(&mut |_| {});
        }
    }
}

#[cfg(feature = "std")]
mod master_tests {
    use super::*;
    use crate::can::CanBus;
    use hapbrake_core::{BrakeCommand, Device, DeviceError, ErrorKind, Vec2};
    use std::collections::VecDeque;
    use std::time::Duration;

    /// An in-memory bus whose other end is two drive sessions: every frame sent is
    /// handled by both drives at once, their answers are queued for `recv`.
    struct SimBus {
        drives: Vec<DriveSession>,
        rx: VecDeque<CanFrame>,
        t_us: u32,
        moving: bool,
        fault_at_sync: Option<u32>,
        frozen_after: Option<u32>,
        syncs: u32,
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
            let mut out = Vec::new();
            let mut sync = false;
            for d in &mut self.drives {
                let ev = d.handle(f, self.t_us, &mut |g| out.push(g));
                sync |= ev == drive::DriveEvent::Sync;
            }
            if sync {
                self.syncs += 1;
                self.t_us += 1000;
                if self.fault_at_sync == Some(self.syncs) {
                    self.drives[1].inject_fault(0x2310, &mut |g| out.push(g));
                }
                for d in &mut self.drives {
                    let k = match self.frozen_after {
                        Some(n) => self.syncs.min(n),
                        None => self.syncs,
                    };
                    let p = if self.moving { k as i32 * 10 } else { 0 };
                    d.set_feedback(p, if self.moving { 10_000 } else { 0 });
                    d.transmit_pdos(&mut |g| out.push(g));
                    d.poll(self.t_us, &mut |g| out.push(g));
                }
            }
            self.rx.extend(out);
            Ok(())
        }
        fn recv(&mut self, _t: Duration) -> Result<Option<CanFrame>, Never> {
            Ok(self.rx.pop_front())
        }
    }

    fn bus() -> SimBus {
        let mut drives = vec![drive(1), drive(2)];
        let mut rx = VecDeque::new();
        for d in &mut drives {
            d.boot(0, &mut |f| rx.push_back(f));
        }
        SimBus {
            drives,
            rx,
            t_us: 0,
            moving: true,
            fault_at_sync: None,
            frozen_after: None,
            syncs: 0,
        }
    }

    fn cfg() -> CanopenConfig {
        CanopenConfig {
            sync_retries: 0,
            heartbeat_producer_ms: 0,
            ..CanopenConfig::default()
        }
    }

    #[test]
    fn master_configures_enables_and_runs() {
        let mut dev = CanopenDevice::new(bus(), cfg());
        let info = dev.configure().unwrap();
        assert_eq!(info.counts_per_rev, [4096, 4096]);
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
}
