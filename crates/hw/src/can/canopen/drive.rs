//! A CiA 402 torque drive as a reusable `no_std` state machine: what a brake drive's
//! firmware (or the emulator) runs to speak to [`super::master::CanopenDevice`].
//!
//! Feed every bus frame to [`DriveSession::handle`]; on [`DriveEvent::Sync`] apply
//! [`DriveSession::output_permille`], sample, [`DriveSession::set_feedback`] and send
//! [`DriveSession::transmit_pdos`]; call [`DriveSession::poll`] for the heartbeat.
//! Frames to send go through an `FnMut(CanFrame)` sink, so nothing is allocated.
//!
//! Panic contract: never panics; unknown frames are ignored, bad SDOs are aborted with
//! the CiA 301 abort code.

use super::cia402::{State, CW_FAULT_RESET, SW_REMOTE, SW_VOLTAGE_ENABLED};
use super::*;

/// Static description of an emulated drive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DriveConfig {
    /// Node id, 1–127.
    pub node: u8,
    /// Rated torque (0x6076), mN·m.
    pub rated_torque_mnm: u32,
    /// Max torque (0x6072), ‰ of rated.
    pub max_torque_permille: u16,
    /// Encoder increments per shaft revolution (0x608F:1, and CiA 406 0x6001).
    pub increments_per_rev: u32,
    /// Heartbeat producer time at boot (0x1017), ms; 0 = off.
    pub heartbeat_ms: u16,
}

/// What the caller must do after a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DriveEvent {
    /// Nothing to do.
    None,
    /// SYNC received while operational: apply the output, sample, send the TPDOs.
    Sync,
    /// An RPDO1 was applied (new target).
    Target,
    /// An NMT reset: the caller may reset its own state.
    Reset,
}

/// Drive-side CANopen + CiA 402 state.
#[derive(Clone, Debug)]
pub struct DriveSession {
    cfg: DriveConfig,
    nmt: NmtState,
    state: State,
    last_cw: u16,
    target: i16,
    mode: i8,
    position: i32,
    velocity: i32,
    heartbeat_ms: u16,
    last_heartbeat_us: Option<u32>,
    fault: Option<Emcy>,
    silent: bool,
    tpdo2_enabled: bool,
}

const ABORT_NO_OBJECT: u32 = 0x0602_0000;
const ABORT_READ_ONLY: u32 = 0x0601_0002;
const ABORT_BAD_VALUE: u32 = 0x0609_0030;
const ABORT_NO_SUB: u32 = 0x0609_0011;
const ABORT_STATE: u32 = 0x0800_0022;

impl DriveSession {
    /// A drive that has not booted yet (call [`DriveSession::boot`]).
    pub fn new(cfg: DriveConfig) -> Self {
        DriveSession {
            cfg,
            nmt: NmtState::BootUp,
            state: State::NotReadyToSwitchOn,
            last_cw: 0,
            target: 0,
            mode: 0,
            position: 0,
            velocity: 0,
            heartbeat_ms: cfg.heartbeat_ms,
            last_heartbeat_us: None,
            fault: None,
            silent: false,
            tpdo2_enabled: true,
        }
    }

    /// Boot: send the boot-up message and enter pre-operational / Switch on disabled.
    pub fn boot(&mut self, now_us: u32, out: &mut impl FnMut(CanFrame)) {
        self.send(
            Message::Heartbeat {
                node: self.cfg.node,
                state: NmtState::BootUp,
            },
            out,
        );
        self.nmt = NmtState::PreOperational;
        self.state = if self.fault.is_some() {
            State::Fault
        } else {
            State::SwitchOnDisabled
        };
        self.target = 0;
        self.last_heartbeat_us = Some(now_us);
    }

    /// Node id.
    pub fn node(&self) -> u8 {
        self.cfg.node
    }

    /// NMT state.
    pub fn nmt_state(&self) -> NmtState {
        self.nmt
    }

    /// CiA 402 state.
    pub fn state(&self) -> State {
        self.state
    }

    /// Mode of operation (0x6060).
    pub fn mode(&self) -> i8 {
        self.mode
    }

    /// The statusword now.
    pub fn statusword(&self) -> u16 {
        let mut sw = self.state.statusword_bits() | SW_REMOTE;
        if matches!(
            self.state,
            State::SwitchedOn | State::OperationEnabled | State::QuickStopActive
        ) {
            sw |= SW_VOLTAGE_ENABLED;
        }
        sw
    }

    /// The torque to apply now, ‰ of rated torque: the target clamped to max torque in
    /// Operation enabled with NMT operational and a torque mode, otherwise 0.
    pub fn output_permille(&self) -> i16 {
        let torque_mode = self.mode == MODE_CST || self.mode == MODE_PROFILE_TORQUE;
        if self.state == State::OperationEnabled && self.nmt == NmtState::Operational && torque_mode
        {
            let m = i16::try_from(self.cfg.max_torque_permille).unwrap_or(i16::MAX);
            self.target.clamp(m.saturating_neg(), m)
        } else {
            0
        }
    }

    /// The torque to apply now, mN·m.
    pub fn output_mnm(&self) -> i32 {
        let r = i64::from(self.cfg.rated_torque_mnm);
        (i64::from(self.output_permille()) * r / 1000) as i32
    }

    /// Set the sensor values the next TPDOs report (increments, increments/s).
    pub fn set_feedback(&mut self, position: i32, velocity: i32) {
        self.position = position;
        self.velocity = velocity;
    }

    /// Stop answering anything (emulates a dead node: no PDOs, no SDOs, no heartbeat).
    pub fn set_silent(&mut self, silent: bool) {
        self.silent = silent;
    }

    /// Go to Fault and send an EMCY with `code` (e.g. 0x2310 over-current).
    pub fn inject_fault(&mut self, code: u16, out: &mut impl FnMut(CanFrame)) {
        let emcy = Emcy {
            code,
            register: 0x01
                | if (0x2000..0x3000).contains(&code) {
                    0x02
                } else {
                    0
                },
            vendor: *b"HBEMU",
        };
        self.fault = Some(emcy);
        self.state = State::Fault;
        self.target = 0;
        self.send(
            Message::Emcy {
                node: self.cfg.node,
                emcy,
            },
            out,
        );
    }

    /// Clear the fault condition (a later fault reset then succeeds).
    pub fn clear_fault_condition(&mut self) {
        self.fault = None;
    }

    fn send(&self, m: Message, out: &mut impl FnMut(CanFrame)) {
        if self.silent {
            return;
        }
        if let Ok(f) = m.encode() {
            out(f);
        }
    }

    /// Send TPDO1 (statusword, position) and TPDO2 (velocity), if operational.
    pub fn transmit_pdos(&self, out: &mut impl FnMut(CanFrame)) {
        if self.nmt != NmtState::Operational {
            return;
        }
        let node = self.cfg.node;
        self.send(
            Message::Tpdo1 {
                node,
                statusword: self.statusword(),
                position: self.position,
            },
            out,
        );
        if self.tpdo2_enabled {
            self.send(
                Message::Tpdo2 {
                    node,
                    velocity: self.velocity,
                },
                out,
            );
        }
    }

    /// Heartbeat producer: send one if its period elapsed at `now_us`.
    pub fn poll(&mut self, now_us: u32, out: &mut impl FnMut(CanFrame)) {
        if self.heartbeat_ms == 0 || self.nmt == NmtState::BootUp {
            return;
        }
        let period = u32::from(self.heartbeat_ms).saturating_mul(1000);
        let due = match self.last_heartbeat_us {
            Some(t) => now_us.wrapping_sub(t) >= period,
            None => true,
        };
        if due {
            self.last_heartbeat_us = Some(now_us);
            self.send(
                Message::Heartbeat {
                    node: self.cfg.node,
                    state: self.nmt,
                },
                out,
            );
        }
    }

    /// Handle one bus frame.
    pub fn handle(
        &mut self,
        frame: &CanFrame,
        now_us: u32,
        out: &mut impl FnMut(CanFrame),
    ) -> DriveEvent {
        if self.silent {
            return DriveEvent::None;
        }
        let Ok(msg) = decode(frame) else {
            return DriveEvent::None;
        };
        let me = self.cfg.node;
        match msg {
            Message::Nmt { command, node } if node == 0 || node == me => {
                match command {
                    NmtCommand::Start => self.nmt = NmtState::Operational,
                    NmtCommand::Stop => self.nmt = NmtState::Stopped,
                    NmtCommand::PreOperational => self.nmt = NmtState::PreOperational,
                    NmtCommand::ResetNode | NmtCommand::ResetCommunication => {
                        self.heartbeat_ms = self.cfg.heartbeat_ms;
                        self.boot(now_us, out);
                        return DriveEvent::Reset;
                    }
                }
                if self.nmt != NmtState::Operational {
                    self.target = 0;
                }
                DriveEvent::None
            }
            Message::Sync { .. } if self.nmt == NmtState::Operational => DriveEvent::Sync,
            Message::Rpdo1 {
                node,
                controlword,
                target_torque,
            } if node == me && self.nmt == NmtState::Operational => {
                self.apply_controlword(controlword, out);
                self.target = target_torque;
                DriveEvent::Target
            }
            Message::SdoRequest { node, request }
                if node == me && self.nmt != NmtState::Stopped =>
            {
                // A client's abort ends the transfer; it is not answered.
                if !matches!(request, SdoRequest::Abort { .. }) {
                    let response = self.sdo(request, out);
                    self.send(Message::SdoResponse { node: me, response }, out);
                }
                DriveEvent::None
            }
            _ => DriveEvent::None,
        }
    }

    fn apply_controlword(&mut self, cw: u16, out: &mut impl FnMut(CanFrame)) {
        let prev = self.last_cw;
        self.last_cw = cw;
        if self.state == State::Fault {
            if cw & CW_FAULT_RESET != 0 && prev & CW_FAULT_RESET == 0 && self.fault.is_none() {
                self.state = State::SwitchOnDisabled;
                // CiA 301: an EMCY with code 0 signals the error reset.
                self.send(
                    Message::Emcy {
                        node: self.cfg.node,
                        emcy: Emcy {
                            code: 0,
                            register: 0,
                            vendor: [0; 5],
                        },
                    },
                    out,
                );
            }
            return;
        }
        self.state = self.state.on_controlword(cw, prev);
    }

    fn sdo(&mut self, req: SdoRequest, out: &mut impl FnMut(CanFrame)) -> SdoResponse {
        match req {
            SdoRequest::Upload { index, sub } => {
                let value: Result<(u32, u8), u32> = match (index, sub) {
                    (OD_DEVICE_TYPE, 0) => Ok((0x0002_0192, 4)),
                    (OD_HEARTBEAT_TIME, 0) => Ok((u32::from(self.heartbeat_ms), 2)),
                    (OD_STATUSWORD, 0) => Ok((u32::from(self.statusword()), 2)),
                    (OD_CONTROLWORD, 0) => Ok((u32::from(self.last_cw), 2)),
                    (OD_MODES_OF_OPERATION, 0) | (OD_MODES_DISPLAY, 0) => {
                        Ok((u32::from(self.mode as u8), 1))
                    }
                    (OD_POSITION_ACTUAL, 0) => Ok((self.position as u32, 4)),
                    (OD_VELOCITY_ACTUAL, 0) => Ok((self.velocity as u32, 4)),
                    (OD_TARGET_TORQUE, 0) => Ok((u32::from(self.target as u16), 2)),
                    (OD_MAX_TORQUE, 0) => Ok((u32::from(self.cfg.max_torque_permille), 2)),
                    (OD_RATED_TORQUE, 0) => Ok((self.cfg.rated_torque_mnm, 4)),
                    (OD_ENCODER_RESOLUTION, 1) => Ok((self.cfg.increments_per_rev, 4)),
                    (OD_ENCODER_RESOLUTION, 2) => Ok((1, 4)),
                    (OD_ENCODER_RESOLUTION, _) => Err(ABORT_NO_SUB),
                    (OD_406_UNITS_PER_REV, 0) => Ok((self.cfg.increments_per_rev, 4)),
                    (OD_406_POSITION, 0) => Ok((self.position as u32, 4)),
                    (0x1400..=0x1BFF, _) => Ok((0, 4)),
                    _ => Err(ABORT_NO_OBJECT),
                };
                match value {
                    Ok((v, len)) => SdoResponse::Upload {
                        index,
                        sub,
                        data: v.to_le_bytes(),
                        len,
                    },
                    Err(code) => SdoResponse::Abort { index, sub, code },
                }
            }
            SdoRequest::Download {
                index, sub, data, ..
            } => {
                let v = u32::from_le_bytes(data);
                let r: Result<(), u32> = match (index, sub) {
                    (OD_HEARTBEAT_TIME, 0) => {
                        self.heartbeat_ms = v as u16;
                        Ok(())
                    }
                    (OD_MODES_OF_OPERATION, 0) => {
                        let m = v as u8 as i8;
                        if m == MODE_CST || m == MODE_PROFILE_TORQUE {
                            if self.state == State::OperationEnabled {
                                Err(ABORT_STATE)
                            } else {
                                self.mode = m;
                                Ok(())
                            }
                        } else {
                            Err(ABORT_BAD_VALUE)
                        }
                    }
                    (OD_CONTROLWORD, 0) => {
                        self.apply_controlword(v as u16, out);
                        Ok(())
                    }
                    (OD_TARGET_TORQUE, 0) => {
                        self.target = v as u16 as i16;
                        Ok(())
                    }
                    (0x1801, 1) => {
                        // TPDO2 COB-ID: bit 31 = PDO not valid
                        self.tpdo2_enabled = v & 0x8000_0000 == 0;
                        Ok(())
                    }
                    (0x1400..=0x1BFF, _) => Ok(()), // PDO parameters: fixed mapping, accepted
                    (OD_DEVICE_TYPE, 0)
                    | (OD_STATUSWORD, 0)
                    | (OD_POSITION_ACTUAL, 0)
                    | (OD_VELOCITY_ACTUAL, 0)
                    | (OD_RATED_TORQUE, 0)
                    | (OD_MODES_DISPLAY, 0) => Err(ABORT_READ_ONLY),
                    _ => Err(ABORT_NO_OBJECT),
                };
                match r {
                    Ok(()) => SdoResponse::DownloadAck { index, sub },
                    Err(code) => SdoResponse::Abort { index, sub, code },
                }
            }
            SdoRequest::Abort { index, sub, code } => SdoResponse::Abort { index, sub, code },
        }
    }
}
