//! [`CanopenDevice`]: two CiA 402 torque drives (one per brake) on a [`CanBus`],
//! implementing [`hapbrake_core::Device`].
//!
//! - `configure()`: NMT pre-operational; by SDO: check device type 0x1000 (profile
//!   402), set 0x6060 = 10 (cyclic synchronous torque) and read it back from 0x6061,
//!   read rated torque 0x6076 and max torque 0x6072, the encoder resolution (0x608F, or
//!   CiA 406 0x6001, or fixed), set the heartbeat producer 0x1017, write the PDO mapping
//!   ([`pdo_mapping_writes`]); NMT start.
//! - `activate()`: controlword sequencing (with fault reset) until both drives report
//!   Operation enabled.
//! - each tick: `write()` sends RPDO1 (controlword, target torque ‰ of 0x6076) to both
//!   drives, then SYNC; the drives answer TPDO1 (statusword, position) and TPDO2
//!   (velocity); `read()` waits for those four PDOs (bounded), checks EMCY, heartbeats
//!   (consumer with timeout) and the 402 state.
//! - `deactivate()`: zero torque and "shutdown" (→ Ready to switch on).
//!
//! Panic contract: never panics on bus input; everything is a [`CanopenDeviceError`].
//! Indexing here is only into the two-element per-drive arrays with `0..2` or with a
//! position found by node id, never with a value taken from a frame.
#![allow(clippy::indexing_slicing)]

use super::cia402::{self, State};
use super::*;
use crate::can::CanBus;
use hapbrake_core::{BrakeCommand, Device, DeviceError, DeviceInfo, ErrorKind, Sensors, Vec2};
use std::time::{Duration, Instant};

/// Where the encoder increments per revolution come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EncoderResolution {
    /// Given: increments per shaft revolution per drive.
    Fixed([u32; 2]),
    /// CiA 402 0x608F: sub 1 increments / sub 2 revolutions.
    Cia402,
    /// CiA 406 0x6001: measuring units per revolution (encoder profile).
    Cia406,
}

/// Settings of a [`CanopenDevice`].
#[derive(Clone, Debug, PartialEq)]
pub struct CanopenConfig {
    /// Node ids of the drives of brake 1 and brake 2.
    pub nodes: [u8; 2],
    /// Bus bit rate, bit/s (for the load report).
    pub bitrate: u32,
    /// Timeout of one SDO transfer.
    pub sdo_timeout: Duration,
    /// How long `read()` waits for the PDOs of one SYNC.
    pub pdo_timeout: Duration,
    /// How many times `read()` repeats the cycle (RPDOs + SYNC) when the PDOs of a SYNC
    /// did not all come in time, before it reports a timeout.
    pub sync_retries: u32,
    /// Heartbeat producer time written to the drives (0x1017), ms.
    pub heartbeat_producer_ms: u16,
    /// Heartbeat consumer timeout: a drive silent for longer is an error.
    pub heartbeat_timeout: Duration,
    /// Source of the encoder resolution.
    pub encoder: EncoderResolution,
    /// Mode of operation written to 0x6060 (10 = CST, 4 = profile torque).
    pub mode: i8,
    /// Write the PDO mapping at configure (turn off for drives with a fixed mapping).
    pub map_pdos: bool,
    /// Use TPDO2 (velocity actual value 0x606C). Off: TPDO2 is disabled at configure and
    /// the velocity is the position difference over the host time between SYNCs, which
    /// cuts the bus load of two drives at 1 Mbit/s, 1 kHz from 66.5 % to 47.5 % (and
    /// loses the frozen-encoder check, which compares position with velocity).
    pub velocity_pdo: bool,
    /// Time allowed for `activate()` to reach Operation enabled.
    pub activate_timeout: Duration,
    /// Ticks with a frozen position while the velocity says it moves before a `Sensor`
    /// error.
    pub max_stale_ticks: u32,
}

impl Default for CanopenConfig {
    fn default() -> Self {
        CanopenConfig {
            nodes: [1, 2],
            bitrate: 1_000_000,
            sdo_timeout: Duration::from_millis(50),
            pdo_timeout: Duration::from_millis(3),
            sync_retries: 1,
            heartbeat_producer_ms: 50,
            heartbeat_timeout: Duration::from_millis(200),
            encoder: EncoderResolution::Cia402,
            mode: MODE_CST,
            map_pdos: true,
            velocity_pdo: true,
            activate_timeout: Duration::from_millis(500),
            max_stale_ticks: 3,
        }
    }
}

/// What went wrong in a [`CanopenDevice`]; names the node, object or message.
#[derive(Debug, thiserror::Error)]
pub enum CanopenDeviceError {
    /// The bus failed.
    #[error("CAN bus: {source}")]
    Bus {
        /// Category from the bus error.
        kind: ErrorKind,
        /// The bus error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A frame could not be built (bad node id).
    #[error("{0}")]
    Codec(#[from] CanopenError),
    /// A drive aborted an SDO transfer.
    #[error("node {node}: SDO {op} 0x{index:04X}:{sub} aborted with 0x{code:08X} ({})", sdo_abort_description(*.code))]
    SdoAbort {
        /// Node.
        node: u8,
        /// "read" or "write".
        op: &'static str,
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// Abort code.
        code: u32,
    },
    /// No SDO answer in time.
    #[error("node {node}: no answer to SDO {op} 0x{index:04X}:{sub} within {timeout_ms} ms")]
    SdoTimeout {
        /// Node.
        node: u8,
        /// "read" or "write".
        op: &'static str,
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// Timeout, ms.
        timeout_ms: u128,
    },
    /// The drive is not what we need.
    #[error("incompatible drive: {0}")]
    Incompatible(String),
    /// The PDOs of a SYNC did not all come.
    #[error("no {missing} within {timeout_us} µs of SYNC")]
    PdoTimeout {
        /// The missing PDOs, e.g. "TPDO1 of node 2".
        missing: String,
        /// Timeout, µs.
        timeout_us: u128,
    },
    /// A drive's heartbeat stopped.
    #[error("node {node}: no heartbeat for {silent_ms} ms (timeout {timeout_ms} ms)")]
    HeartbeatTimeout {
        /// Node.
        node: u8,
        /// Time since the last heartbeat, ms.
        silent_ms: u128,
        /// Consumer timeout, ms.
        timeout_ms: u128,
    },
    /// A drive left NMT operational.
    #[error("node {node}: NMT state {state:?} (expected Operational)")]
    NmtState {
        /// Node.
        node: u8,
        /// Its state.
        state: NmtState,
    },
    /// A drive sent an emergency.
    #[error("node {node}: EMCY 0x{code:04X} ({}), error register 0x{register:02X}, vendor bytes {}", emcy_description(*.code), vendor.iter().map(|b| format!("{b:02X}")).collect::<Vec<_>>().join(" "))]
    Emcy {
        /// Node.
        node: u8,
        /// Error code.
        code: u16,
        /// Error register.
        register: u8,
        /// Vendor bytes.
        vendor: [u8; 5],
    },
    /// A drive left Operation enabled.
    #[error("node {node}: CiA 402 state {state} (statusword 0x{statusword:04X}), expected Operation enabled")]
    DriveState {
        /// Node.
        node: u8,
        /// Decoded state, if any.
        state: StateName,
        /// Statusword.
        statusword: u16,
    },
    /// `activate()` did not reach Operation enabled.
    #[error("drives did not reach Operation enabled within {timeout_ms} ms: {states}")]
    ActivateTimeout {
        /// Per node, the last state.
        states: String,
        /// Timeout, ms.
        timeout_ms: u128,
    },
    /// The position stopped changing while the velocity says the shaft moves.
    #[error("node {node}: position frozen at {position} for {ticks} ticks while velocity is {velocity} inc/s (stale encoder)")]
    Stale {
        /// Node.
        node: u8,
        /// The frozen position.
        position: i32,
        /// Reported velocity.
        velocity: i32,
        /// Ticks.
        ticks: u32,
    },
    /// A lifecycle call out of order.
    #[error("{0}")]
    Lifecycle(&'static str),
}

/// A 402 state for display, or the raw pattern.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StateName(pub Option<State>);

impl std::fmt::Display for StateName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            Some(s) => write!(f, "{s}"),
            None => f.write_str("(no valid state)"),
        }
    }
}

impl DeviceError for CanopenDeviceError {
    fn kind(&self) -> ErrorKind {
        use CanopenDeviceError as E;
        match self {
            E::Bus { kind, .. } => *kind,
            E::Codec(_) | E::SdoAbort { .. } => ErrorKind::Protocol,
            E::SdoTimeout { .. } | E::PdoTimeout { .. } | E::ActivateTimeout { .. } => {
                ErrorKind::Timeout
            }
            E::HeartbeatTimeout { .. } => ErrorKind::Disconnected,
            E::Incompatible(_) => ErrorKind::Incompatible,
            E::NmtState { .. } | E::Emcy { .. } | E::DriveState { .. } => ErrorKind::DeviceFault,
            E::Stale { .. } => ErrorKind::Sensor,
            E::Lifecycle(_) => ErrorKind::Other,
        }
    }
}

/// The SDO writes that set hapbrake's PDO mapping on `node`: (index, sub, value, bytes).
/// Without `velocity_pdo`, TPDO2 is left disabled (COB-ID bit 31 set).
pub fn pdo_mapping_writes(node: u8, velocity_pdo: bool) -> Vec<(u16, u8, u32, u8)> {
    let n = u32::from(node);
    if !velocity_pdo {
        let mut w = pdo_mapping_writes(node, true);
        w.truncate(w.len() - 6);
        w.push((0x1801, 1, 0x8000_0280 + n, 4)); // TPDO2 not valid
        return w;
    }
    vec![
        // RPDO1: controlword + target torque, synchronous
        (0x1400, 1, 0x8000_0200 + n, 4),
        (0x1400, 2, 1, 1),
        (0x1600, 0, 0, 1),
        (0x1600, 1, 0x6040_0010, 4),
        (0x1600, 2, 0x6071_0010, 4),
        (0x1600, 0, 2, 1),
        (0x1400, 1, 0x200 + n, 4),
        // TPDO1: statusword + position, on every SYNC
        (0x1800, 1, 0x8000_0180 + n, 4),
        (0x1800, 2, 1, 1),
        (0x1A00, 0, 0, 1),
        (0x1A00, 1, 0x6041_0010, 4),
        (0x1A00, 2, 0x6064_0020, 4),
        (0x1A00, 0, 2, 1),
        (0x1800, 1, 0x180 + n, 4),
        // TPDO2: velocity, on every SYNC
        (0x1801, 1, 0x8000_0280 + n, 4),
        (0x1801, 2, 1, 1),
        (0x1A01, 0, 0, 1),
        (0x1A01, 1, 0x606C_0020, 4),
        (0x1A01, 0, 1, 1),
        (0x1801, 1, 0x280 + n, 4),
    ]
}

#[derive(Clone, Copy, Debug, Default)]
struct Node {
    id: u8,
    statusword: u16,
    position: i32,
    velocity: i32,
    got_tpdo1: bool,
    got_tpdo2: bool,
    last_heartbeat: Option<Instant>,
    nmt: Option<NmtState>,
    emcy: Option<Emcy>,
    rated_mnm: u32,
    max_permille: u16,
    increments_per_rev: u32,
    last_cw: u16,
    frozen_ticks: u32,
    prev_position: Option<i32>,
}

impl Node {
    fn state(&self) -> Option<State> {
        State::from_statusword(self.statusword)
    }
}

/// Two CiA 402 drives on a CAN bus. See the module docs.
#[derive(Debug)]
pub struct CanopenDevice<B: CanBus> {
    bus: B,
    cfg: CanopenConfig,
    nodes: [Node; 2],
    configured: bool,
    active: bool,
    sync_outstanding: bool,
    target: [i16; 2],
    epoch: Instant,
    last_sync: Option<Instant>,
    prev_read_sync: Option<Instant>,
    info: Option<DeviceInfo>,
    /// Frames that were not valid CANopen (counted, skipped).
    pub bad_frames: u64,
    /// Cycles repeated because their PDOs were late or lost.
    pub sync_retries_used: u64,
}

impl<B: CanBus> CanopenDevice<B> {
    /// A device on `bus`; nothing is sent until `configure()`.
    pub fn new(bus: B, cfg: CanopenConfig) -> Self {
        let nodes = [
            Node {
                id: cfg.nodes[0],
                ..Node::default()
            },
            Node {
                id: cfg.nodes[1],
                ..Node::default()
            },
        ];
        CanopenDevice {
            bus,
            cfg,
            nodes,
            configured: false,
            active: false,
            sync_outstanding: false,
            target: [0, 0],
            epoch: Instant::now(),
            last_sync: None,
            prev_read_sync: None,
            info: None,
            bad_frames: 0,
            sync_retries_used: 0,
        }
    }

    /// The bus (e.g. for its counters).
    pub fn bus(&self) -> &B {
        &self.bus
    }

    /// The bus, mutably (e.g. to inject faults in tests).
    pub fn bus_mut(&mut self) -> &mut B {
        &mut self.bus
    }

    /// The worst-case bus load of one cycle at the configured bit rate and `rate_hz`.
    pub fn bus_load(&self, rate_hz: f64) -> crate::can::BusLoad {
        crate::can::canopen_cycle_load(2, self.cfg.bitrate, rate_hz, self.cfg.velocity_pdo)
    }

    /// Last statusword state of each drive.
    pub fn states(&self) -> [Option<State>; 2] {
        [self.nodes[0].state(), self.nodes[1].state()]
    }

    fn bus_err(e: B::Error) -> CanopenDeviceError {
        CanopenDeviceError::Bus {
            kind: e.kind(),
            source: Box::new(e),
        }
    }

    fn send(&mut self, m: Message) -> Result<(), CanopenDeviceError> {
        let f = m.encode()?;
        self.bus.send(&f).map_err(Self::bus_err)
    }

    fn index_of(&self, node: u8) -> Option<usize> {
        self.nodes.iter().position(|n| n.id == node)
    }

    /// Update node state from one frame; returns the message if it is an SDO response.
    fn absorb(&mut self, f: &CanFrame) -> Option<(u8, SdoResponse)> {
        let m = match decode(f) {
            Ok(m) => m,
            Err(_) => {
                self.bad_frames += 1;
                return None;
            }
        };
        match m {
            Message::Tpdo1 {
                node,
                statusword,
                position,
            } => {
                if let Some(i) = self.index_of(node) {
                    let n = &mut self.nodes[i];
                    n.statusword = statusword;
                    n.position = position;
                    n.got_tpdo1 = true;
                }
            }
            Message::Tpdo2 { node, velocity } => {
                if let Some(i) = self.index_of(node) {
                    self.nodes[i].velocity = velocity;
                    self.nodes[i].got_tpdo2 = true;
                }
            }
            Message::Heartbeat { node, state } => {
                if let Some(i) = self.index_of(node) {
                    self.nodes[i].last_heartbeat = Some(Instant::now());
                    self.nodes[i].nmt = Some(state);
                }
            }
            Message::Emcy { node, emcy } => {
                if let Some(i) = self.index_of(node) {
                    self.nodes[i].emcy = (emcy.code != 0).then_some(emcy);
                }
            }
            Message::SdoResponse { node, response } => return Some((node, response)),
            _ => {}
        }
        None
    }

    fn sdo(&mut self, node: u8, request: SdoRequest) -> Result<SdoResponse, CanopenDeviceError> {
        let (index, sub, op) = match request {
            SdoRequest::Download { index, sub, .. } => (index, sub, "write"),
            SdoRequest::Upload { index, sub } => (index, sub, "read"),
            SdoRequest::Abort { index, sub, .. } => (index, sub, "abort"),
        };
        self.send(Message::SdoRequest { node, request })?;
        let deadline = Instant::now() + self.cfg.sdo_timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(CanopenDeviceError::SdoTimeout {
                    node,
                    op,
                    index,
                    sub,
                    timeout_ms: self.cfg.sdo_timeout.as_millis(),
                });
            }
            let Some(f) = self.bus.recv(left).map_err(Self::bus_err)? else {
                continue;
            };
            let Some((from, r)) = self.absorb(&f) else {
                continue;
            };
            let (ri, rs) = match r {
                SdoResponse::DownloadAck { index, sub }
                | SdoResponse::Upload { index, sub, .. }
                | SdoResponse::Abort { index, sub, .. } => (index, sub),
            };
            if from != node || ri != index || rs != sub {
                continue;
            }
            if let SdoResponse::Abort { code, .. } = r {
                return Err(CanopenDeviceError::SdoAbort {
                    node,
                    op,
                    index,
                    sub,
                    code,
                });
            }
            return Ok(r);
        }
    }

    /// SDO expedited upload of `index:sub` from `node`, as u32 (little-endian, zero-extended).
    pub fn sdo_read(&mut self, node: u8, index: u16, sub: u8) -> Result<u32, CanopenDeviceError> {
        match self.sdo(node, SdoRequest::Upload { index, sub })? {
            SdoResponse::Upload { data, len, .. } => {
                let mut b = [0u8; 4];
                for (i, (o, d)) in b.iter_mut().zip(data).enumerate() {
                    if i < usize::from(len) {
                        *o = d;
                    }
                }
                Ok(u32::from_le_bytes(b))
            }
            _ => Err(CanopenDeviceError::Incompatible(format!(
                "node {node}: answer to SDO read 0x{index:04X}:{sub} is not an upload"
            ))),
        }
    }

    /// SDO expedited download of `len` bytes of `value` to `node`'s `index:sub`.
    pub fn sdo_write(
        &mut self,
        node: u8,
        index: u16,
        sub: u8,
        value: u32,
        len: u8,
    ) -> Result<(), CanopenDeviceError> {
        self.sdo(
            node,
            SdoRequest::Download {
                index,
                sub,
                data: value.to_le_bytes(),
                len,
            },
        )?;
        Ok(())
    }

    fn configure_node(&mut self, i: usize) -> Result<(), CanopenDeviceError> {
        let node = self.nodes[i].id;
        let dt = self.sdo_read(node, OD_DEVICE_TYPE, 0)?;
        if dt & 0xFFFF != 402 {
            return Err(CanopenDeviceError::Incompatible(format!(
                "node {node}: device type 0x{dt:08X} is not a CiA 402 drive (profile {} instead of 402)",
                dt & 0xFFFF
            )));
        }
        let mode = self.cfg.mode;
        self.sdo_write(node, OD_MODES_OF_OPERATION, 0, u32::from(mode as u8), 1)?;
        let shown = self.sdo_read(node, OD_MODES_DISPLAY, 0)? as u8 as i8;
        if shown != mode {
            return Err(CanopenDeviceError::Incompatible(format!(
                "node {node}: mode of operation 0x6061 shows {shown} after writing {mode} to 0x6060"
            )));
        }
        let rated = self.sdo_read(node, OD_RATED_TORQUE, 0)?;
        if rated == 0 {
            return Err(CanopenDeviceError::Incompatible(format!(
                "node {node}: rated torque 0x6076 is 0 mN·m"
            )));
        }
        let max = match self.sdo_read(node, OD_MAX_TORQUE, 0) {
            Ok(v) => (v as u16).clamp(1, 10_000),
            Err(CanopenDeviceError::SdoAbort { .. }) => 1000,
            Err(e) => return Err(e),
        };
        let inc = match self.cfg.encoder {
            EncoderResolution::Fixed(v) => v[i],
            EncoderResolution::Cia402 => {
                let inc = self.sdo_read(node, OD_ENCODER_RESOLUTION, 1)?;
                let revs = self.sdo_read(node, OD_ENCODER_RESOLUTION, 2)?.max(1);
                inc / revs
            }
            EncoderResolution::Cia406 => self.sdo_read(node, OD_406_UNITS_PER_REV, 0)?,
        };
        if inc == 0 {
            return Err(CanopenDeviceError::Incompatible(format!(
                "node {node}: encoder resolution is 0 increments per revolution"
            )));
        }
        let hb = self.cfg.heartbeat_producer_ms;
        self.sdo_write(node, OD_HEARTBEAT_TIME, 0, u32::from(hb), 2)?;
        if self.cfg.map_pdos {
            for (index, sub, value, len) in pdo_mapping_writes(node, self.cfg.velocity_pdo) {
                self.sdo_write(node, index, sub, value, len)?;
            }
        }
        self.nodes[i].statusword = self.sdo_read(node, OD_STATUSWORD, 0)? as u16;
        let n = &mut self.nodes[i];
        n.rated_mnm = rated;
        n.max_permille = max;
        n.increments_per_rev = inc;
        Ok(())
    }

    fn send_cycle(&mut self, controlwords: [u16; 2]) -> Result<(), CanopenDeviceError> {
        for (i, cw) in controlwords.into_iter().enumerate() {
            let node = self.nodes[i].id;
            self.nodes[i].last_cw = cw;
            self.send(Message::Rpdo1 {
                node,
                controlword: cw,
                target_torque: self.target[i],
            })?;
            self.nodes[i].got_tpdo1 = false;
            self.nodes[i].got_tpdo2 = false;
        }
        self.send(Message::Sync { counter: None })?;
        self.last_sync = Some(Instant::now());
        self.sync_outstanding = true;
        Ok(())
    }

    fn await_pdos(&mut self) -> Result<(), CanopenDeviceError> {
        let deadline = Instant::now() + self.cfg.pdo_timeout;
        loop {
            let need_v = self.cfg.velocity_pdo;
            if self
                .nodes
                .iter()
                .all(|n| n.got_tpdo1 && (n.got_tpdo2 || !need_v))
            {
                self.sync_outstanding = false;
                return Ok(());
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                self.sync_outstanding = false;
                let missing: Vec<String> = self
                    .nodes
                    .iter()
                    .flat_map(|n| {
                        [
                            (!n.got_tpdo1).then(|| format!("TPDO1 of node {}", n.id)),
                            (!n.got_tpdo2 && need_v).then(|| format!("TPDO2 of node {}", n.id)),
                        ]
                    })
                    .flatten()
                    .collect();
                return Err(CanopenDeviceError::PdoTimeout {
                    missing: missing.join(", "),
                    timeout_us: self.cfg.pdo_timeout.as_micros(),
                });
            }
            if let Some(f) = self.bus.recv(left).map_err(Self::bus_err)? {
                self.absorb(&f);
            }
        }
    }

    fn check_health(&self) -> Result<(), CanopenDeviceError> {
        let now = Instant::now();
        for n in &self.nodes {
            if let Some(e) = n.emcy {
                return Err(CanopenDeviceError::Emcy {
                    node: n.id,
                    code: e.code,
                    register: e.register,
                    vendor: e.vendor,
                });
            }
            if let Some(state) = n.nmt {
                if state != NmtState::Operational {
                    return Err(CanopenDeviceError::NmtState { node: n.id, state });
                }
            }
            if self.cfg.heartbeat_producer_ms > 0 {
                let last = n.last_heartbeat.unwrap_or(self.epoch);
                let silent = now.saturating_duration_since(last);
                if silent > self.cfg.heartbeat_timeout {
                    return Err(CanopenDeviceError::HeartbeatTimeout {
                        node: n.id,
                        silent_ms: silent.as_millis(),
                        timeout_ms: self.cfg.heartbeat_timeout.as_millis(),
                    });
                }
            }
            if self.active && n.state() != Some(State::OperationEnabled) {
                return Err(CanopenDeviceError::DriveState {
                    node: n.id,
                    state: StateName(n.state()),
                    statusword: n.statusword,
                });
            }
        }
        Ok(())
    }

    fn torque_permille(&self, i: usize, torque_nm: f32) -> i16 {
        let n = &self.nodes[i];
        if !torque_nm.is_finite() || n.rated_mnm == 0 {
            return 0;
        }
        let pm = f64::from(torque_nm) * 1e6 / f64::from(n.rated_mnm);
        let lim = f64::from(n.max_permille.min(i16::MAX as u16));
        pm.round().clamp(-lim, lim) as i16
    }
}

impl<B: CanBus> Device for CanopenDevice<B> {
    type Error = CanopenDeviceError;

    fn configure(&mut self) -> Result<DeviceInfo, CanopenDeviceError> {
        self.active = false;
        self.configured = false;
        for i in 0..2 {
            let node = self.nodes[i].id;
            self.send(Message::Nmt {
                command: NmtCommand::PreOperational,
                node,
            })?;
            self.nodes[i].emcy = None;
            self.nodes[i].nmt = None;
        }
        for i in 0..2 {
            self.configure_node(i)?;
        }
        self.target = [0, 0];
        for i in 0..2 {
            let node = self.nodes[i].id;
            self.send(Message::Nmt {
                command: NmtCommand::Start,
                node,
            })?;
            self.nodes[i].nmt = None;
            self.nodes[i].last_heartbeat = Some(Instant::now());
        }
        self.epoch = Instant::now();
        self.configured = true;
        let info = DeviceInfo {
            protocol_version: 402,
            brakes: 2,
            counts_per_rev: [
                self.nodes[0].increments_per_rev,
                self.nodes[1].increments_per_rev,
            ],
            torque_limit: [0, 1].map(|i| {
                let n = &self.nodes[i];
                (f64::from(n.rated_mnm) * f64::from(n.max_permille) * 1e-6) as f32
            }),
        };
        self.info = Some(info);
        Ok(info)
    }

    fn activate(&mut self) -> Result<(), CanopenDeviceError> {
        if !self.configured {
            return Err(CanopenDeviceError::Lifecycle(
                "activate() before configure()",
            ));
        }
        self.target = [0, 0];
        let deadline = Instant::now() + self.cfg.activate_timeout;
        loop {
            let states = self.states();
            if states.iter().all(|s| *s == Some(State::OperationEnabled)) {
                break;
            }
            if Instant::now() >= deadline {
                let states = self
                    .nodes
                    .iter()
                    .map(|n| match n.emcy {
                        Some(e) => format!(
                            "node {}: {} (EMCY 0x{:04X}, {})",
                            n.id,
                            StateName(n.state()),
                            e.code,
                            e.description()
                        ),
                        None => format!("node {}: {}", n.id, StateName(n.state())),
                    })
                    .collect::<Vec<_>>()
                    .join(", ");
                return Err(CanopenDeviceError::ActivateTimeout {
                    states,
                    timeout_ms: self.cfg.activate_timeout.as_millis(),
                });
            }
            let cws = [0, 1].map(|i| {
                let n = &self.nodes[i];
                match n.state() {
                    Some(s) => s.controlword_towards_enabled(n.last_cw),
                    None => cia402::CW_DISABLE_VOLTAGE,
                }
            });
            self.send_cycle(cws)?;
            // A drive in fault may miss PDOs; keep sequencing until the deadline.
            let _ = self.await_pdos();
            for n in &mut self.nodes {
                if n.state().is_some_and(|s| !s.is_fault()) {
                    n.emcy = None;
                }
            }
        }
        self.active = true;
        for n in &mut self.nodes {
            n.prev_position = None;
            n.frozen_ticks = 0;
        }
        self.prev_read_sync = None;
        self.check_health()
    }

    fn read(&mut self) -> Result<Sensors, CanopenDeviceError> {
        if !self.configured {
            return Err(CanopenDeviceError::Lifecycle("read() before configure()"));
        }
        if !self.sync_outstanding {
            let cw = if self.active {
                cia402::CW_ENABLE_OPERATION
            } else {
                cia402::CW_SHUTDOWN
            };
            self.send_cycle([cw, cw])?;
        }
        let mut attempt = 0;
        loop {
            match self.await_pdos() {
                Ok(()) => break,
                Err(e) if attempt >= self.cfg.sync_retries => return Err(e),
                Err(_) => {
                    attempt += 1;
                    self.sync_retries_used += 1;
                    let cws = [self.nodes[0].last_cw, self.nodes[1].last_cw];
                    self.send_cycle(cws)?;
                }
            }
        }
        self.check_health()?;
        let now = self.last_sync.unwrap_or(self.epoch);
        let dt = self
            .prev_read_sync
            .map(|p| now.saturating_duration_since(p).as_secs_f64());
        self.prev_read_sync = Some(now);
        let mut q = [0f32; 2];
        let mut qdot = [0f32; 2];
        for (i, n) in self.nodes.iter_mut().enumerate() {
            let scale = std::f64::consts::TAU / f64::from(n.increments_per_rev.max(1));
            q[i] = (f64::from(n.position) * scale) as f32;
            if !self.cfg.velocity_pdo {
                // velocity by differencing at the SYNC instants (the drives sample there)
                n.velocity = match (n.prev_position, dt) {
                    (Some(p), Some(dt)) if dt > 0.0 => {
                        (f64::from(n.position.wrapping_sub(p)) / dt).round() as i32
                    }
                    _ => 0,
                };
            }
            qdot[i] = (f64::from(n.velocity) * scale) as f32;
            // stale encoder: the position does not move although the velocity says it
            // moves by more than 2 increments per 1 ms tick
            if self.cfg.velocity_pdo
                && n.prev_position == Some(n.position)
                && n.velocity.unsigned_abs() > 2000
            {
                n.frozen_ticks += 1;
                if n.frozen_ticks >= self.cfg.max_stale_ticks {
                    return Err(CanopenDeviceError::Stale {
                        node: n.id,
                        position: n.position,
                        velocity: n.velocity,
                        ticks: n.frozen_ticks,
                    });
                }
            } else {
                n.frozen_ticks = 0;
            }
            n.prev_position = Some(n.position);
        }
        Ok(Sensors {
            timestamp_us: now.saturating_duration_since(self.epoch).as_micros() as u64,
            q: Vec2::from(q),
            qdot: Vec2::from(qdot),
            hand_torque: None,
            hand_force: None,
        })
    }

    fn write(&mut self, command: &BrakeCommand) -> Result<(), CanopenDeviceError> {
        if !self.configured {
            return Err(CanopenDeviceError::Lifecycle("write() before configure()"));
        }
        if !self.active && !command.is_release() {
            return Err(CanopenDeviceError::Lifecycle(
                "write() of a braking command on an inactive device",
            ));
        }
        let enable = command.enable && self.active;
        self.target = if enable {
            [
                self.torque_permille(0, command.torque.x),
                self.torque_permille(1, command.torque.y),
            ]
        } else {
            [0, 0]
        };
        let cw = if self.active {
            cia402::CW_ENABLE_OPERATION
        } else {
            cia402::CW_SHUTDOWN
        };
        self.send_cycle([cw, cw])
    }

    fn deactivate(&mut self) -> Result<(), CanopenDeviceError> {
        self.active = false;
        self.target = [0, 0];
        if !self.configured {
            return Ok(());
        }
        self.send_cycle([cia402::CW_SHUTDOWN, cia402::CW_SHUTDOWN])?;
        let _ = self.await_pdos();
        Ok(())
    }
}
