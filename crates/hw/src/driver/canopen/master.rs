//! [`CanopenDevice`]: `N` CiA 402 torque drives (one per brake, two by default) on a
//! [`CanBus`], implementing [`hapbrake_core::Device`] of the shape with `N` brakes:
//! `Device` (the paper's [`Planar`](hapbrake_core::shape::Planar)) for 2 drives,
//! `Device<Knob>` for 1, `Device<Spatial>` for 3, `Device<Planar4>` for 4 (drive `i` is
//! brake `i`: component `i` of the shape's per-brake vectors). Each is the
//! `configure_nodes` / `activate_nodes` / `read_nodes` / `write_nodes` /
//! `deactivate_nodes` lifecycle of the `N` drives, which any `N` of 1 … 8 also has without
//! a shape; `configure` reports `N` brakes with each drive's increments per revolution and
//! torque limit.
//!
//! - `configure()`: the EDS check of each drive that has one (`canopen.driveN.eds`,
//!   [`planned_objects`] against [`super::eds`]); NMT pre-operational; by SDO: device type
//!   0x1000 (profile 402), 0x6060 := mode and 0x6061 polled until it shows it (bounded by
//!   `mode_timeout`), rated torque 0x6076, max torque 0x6072 (optional), the encoder
//!   resolution ([`EncoderResolution`]: 0x608F, CiA 406 0x6001 or given), the units
//!   ([`Units`]), the drive's heartbeat 0x1017, the **host-loss reaction** (0x1016:1 :=
//!   the host's node id and `host_heartbeat_timeout_ms`, 0x6007 := abort connection
//!   option, 0x605A if quick stop), the PDO mapping ([`pdo_mapping_writes`]) and the
//!   drive's other PDOs disabled ([`other_pdo_writes`]); NMT start, then wait until
//!   both drives' heartbeats say Operational, at most the heartbeat consumer time
//!   `heartbeat_timeout` (the **start window**, below).
//! - **the start window**: CiA 301, a heartbeat reports the NMT state when the drive
//!   queued it, so a pre-operational heartbeat queued before the NMT start may reach the
//!   host after it — before the drive's first Operational heartbeat or after it (a
//!   controller with two transmit buffers). For `heartbeat_timeout` after its start a
//!   drive's pre-operational heartbeats are taken as sent before the start: they show it
//!   alive but do not set its state ([`CanopenDevice::stale_heartbeats`] counts them),
//!   wherever they arrive (configure, activate, the first ticks). A drive still
//!   pre-operational when the window ends is the fault ([`CanopenDeviceError::NotOperational`]
//!   at configure, [`CanopenDeviceError::NmtState`] from its first heartbeat after the
//!   window); a boot-up or stopped heartbeat is never taken as stale (the drive reset or
//!   was stopped).
//! - the host produces its own heartbeat (COB-ID 0x700 + `master_node_id`, every
//!   `host_heartbeat_ms`) from every call that touches the bus, so a drive sees the host
//!   die within `host_heartbeat_timeout_ms` and releases (0x6007).
//! - `activate()`: controlword sequencing (with fault reset) until both drives report
//!   Operation enabled.
//! - each tick: `write()` sends RPDO1 (controlword, target torque ‰ of 0x6076) to both
//!   drives, then SYNC; the drives answer TPDO1 (statusword, position) and TPDO2
//!   (velocity); `read()` waits for those four PDOs (bounded), checks EMCY (classified
//!   by [`super::config::EmcyPolicy`]: warnings are counted and kept for
//!   [`CanopenDevice::take_warnings`], errors end the run), heartbeats (consumer with
//!   timeout) and the 402 state.
//! - `deactivate()`: zero torque and "shutdown" (→ Ready to switch on), then the drives'
//!   host heartbeat consumer is switched off (0x1016:1 := 0) so that a clean exit does
//!   not look like a dead host.
//!
//! Panic contract: never panics on bus input; everything is a [`CanopenDeviceError`].
//! Indexing here is only into the `N`-element per-drive arrays with `0..N` or with a
//! position found by node id, never with a value taken from a frame.
#![allow(clippy::indexing_slicing)]

use super::config::{CanopenConfig, DriveOptions, EmcyPolicy, EncoderResolution, Units};
use super::sdo::{self, SdoLink};
use crate::driver::can::CanBus;
use crate::driver::wait::{Wait, STALL_SLACK};
use crate::wire::can::CanFrame;
use crate::wire::canopen::cia402::{self, State};
use crate::wire::canopen::emcy::Severity;
use crate::wire::canopen::*;
use hapbrake_core::shape::{Knob, Planar4, Shape, Spatial};
use hapbrake_core::vector::Vector;
use hapbrake_core::{BrakeCommand, Device, DeviceError, DeviceInfo, Sensors};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

pub use super::error::{CanopenDeviceError, StateName};
pub use super::plan::{
    other_pdo_writes, pdo_mapping_writes, planned_objects, planned_objects_of, PlannedObject, Use,
};

/// An EMCY the master received, with its class under the policy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EmcyRecord {
    /// Producer node.
    pub node: u8,
    /// The emergency.
    pub emcy: Emcy,
    /// Its class.
    pub severity: Severity,
    /// Host time since `configure()`, µs.
    pub t_us: u64,
}

impl std::fmt::Display for EmcyRecord {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let e = &self.emcy;
        write!(
            f,
            "node {}: EMCY 0x{:04X} ({}), error register 0x{:02X}",
            self.node,
            e.code,
            e.description(),
            e.register
        )?;
        let bits: Vec<&str> = crate::wire::canopen::emcy::register_bits(e.register).collect();
        if !bits.is_empty() {
            write!(f, " [{}]", bits.join(", "))?;
        }
        Ok(())
    }
}

/// A position that stays put while the velocity says it should have moved by more than
/// this many increments since the previous SYNC counts as a stale tick (2: more than the
/// ±1 of quantisation either way).
pub const STALE_INCREMENTS: f64 = 2.0;

/// How many warnings [`CanopenDevice::take_warnings`] keeps (the oldest are dropped;
/// [`CanopenDevice::warning_count`] counts them all).
pub const MAX_KEPT_WARNINGS: usize = 64;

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
    /// When the host sent this drive its NMT start (the start window opens).
    started: Option<Instant>,
    /// The last pre-operational heartbeat taken as sent before the start.
    stale_nmt: Option<NmtState>,
    stale_heartbeats: u64,
    emcy: Option<Emcy>,
    seen: bool,
    rated_mnm: u32,
    max_permille: u16,
    increments_per_rev: u32,
    /// rad (a linear drive's: m) per encoder increment.
    per_inc: f64,
    /// rad per position unit (m for a linear drive).
    pos_scale: f64,
    /// rad/s per velocity unit.
    vel_scale: f64,
    last_cw: u16,
    frozen_ticks: u32,
    prev_position: Option<i32>,
    warnings: u64,
}

impl Node {
    fn state(&self) -> Option<State> {
        State::from_statusword(self.statusword)
    }
}

/// `N` CiA 402 drives on a CAN bus (1 ≤ `N` ≤ [`MAX_NODES`]; the default 2 is the
/// device of `hapbrake run`, one drive per brake, and the only `N` with the
/// [`Device`] impl). See the module docs.
#[derive(Debug)]
pub struct CanopenDevice<B: CanBus, const N: usize = 2> {
    bus: B,
    cfg: CanopenConfig,
    policy: EmcyPolicy,
    nodes: [Node; N],
    /// Per-drive options (`canopen.drive1`, `canopen.drive2` for `N` = 2).
    drives: [DriveOptions; N],
    configured: bool,
    active: bool,
    sync_outstanding: bool,
    target: [i16; N],
    epoch: Instant,
    last_sync: Option<Instant>,
    prev_read_sync: Option<Instant>,
    last_host_heartbeat: Option<Instant>,
    host_monitoring: bool,
    info: Option<DeviceInfo>,
    warnings: VecDeque<EmcyRecord>,
    /// Frames that were not valid CANopen (counted, skipped).
    pub bad_frames: u64,
    /// Cycles repeated because their PDOs were late or lost.
    pub sync_retries_used: u64,
    /// Heartbeats the host sent.
    pub host_heartbeats: u64,
    /// Why `configure()` refuses before any frame ([`Self::new`] of a `cfg.nodes` that is
    /// not 2 ids).
    refused: Option<String>,
    /// Drive `i` moves a linear brake ([`Self::set_linear_brakes`]).
    linear: [bool; N],
}

/// Whether a heartbeat saying `state`, received `since_start` after the drive's NMT start
/// (`None`: no start sent yet), may have been sent before the start and says nothing
/// about the drive's state now: pre-operational and within `window` (the start window,
/// see the module docs).
pub fn sent_before_start(state: NmtState, since_start: Option<Duration>, window: Duration) -> bool {
    state == NmtState::PreOperational && since_start.is_some_and(|t| t < window)
}

/// The most drives one master drives (`canopen.nodes` takes 1 to 8 ids): the
/// configuration's bound ([`super::config::MAX_NODES`]).
pub use super::config::MAX_NODES;

/// Feedback of one drive from one SYNC ([`CanopenDevice::read_nodes`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NodeFeedback {
    /// Position, rad.
    pub q: f32,
    /// Velocity, rad/s (from TPDO2, or by differencing if `velocity_pdo` is off).
    pub qdot: f32,
    /// Statusword (CiA 402 0x6041) of the drive's TPDO1.
    pub statusword: u16,
}

/// Feedback of every drive from one SYNC ([`CanopenDevice::read_nodes`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Feedback<const N: usize> {
    /// The SYNC's host time since `configure()`, µs.
    pub timestamp_us: u64,
    /// Per drive, in the order of the node ids.
    pub nodes: [NodeFeedback; N],
}

impl<B: CanBus> CanopenDevice<B, 2> {
    /// A device on `bus` with the two drives of `cfg.nodes` (options `cfg.drive1`,
    /// `cfg.drive2`); nothing is sent until `configure()`. `cfg` should have passed
    /// [`CanopenConfig::validate`]; `configure()` checks it again, and refuses (before any
    /// frame) a `cfg.nodes` of another length than 2 with
    /// [`CanopenConfig::node_ids`]'s line.
    pub fn new(bus: B, cfg: CanopenConfig) -> Self {
        let drives = cfg.drive_options::<2>();
        let (ids, refused) = match cfg.node_ids::<2>("the planar device (CanopenDevice::new) has") {
            Ok(ids) => (ids, None),
            Err(line) => ([0; 2], Some(line)),
        };
        let mut dev = Self::with_nodes(bus, cfg, ids, drives);
        dev.refused = refused;
        dev
    }
}

impl<B: CanBus, const N: usize> CanopenDevice<B, N> {
    /// A master of the `N` drives `ids` (node ids, distinct, 1–127, not
    /// `cfg.master_node_id`; 1 ≤ `N` ≤ [`MAX_NODES`]) with the options `drives`; the
    /// bus-wide settings come from `cfg` (its `nodes`, `drive1` and `drive2` are not
    /// used). Nothing is sent until [`Self::configure_nodes`], which checks the ids.
    ///
    /// ```
    /// use hapbrake_hw::can::canopen::{CanopenConfig, CanopenDevice, DriveOptions};
    /// use hapbrake_hw::can::slcan::SlcanBus;
    /// fn three(bus: SlcanBus) -> CanopenDevice<SlcanBus, 3> {
    ///     let d = DriveOptions::default();
    ///     CanopenDevice::with_nodes(bus, CanopenConfig::default(), [1, 2, 3], [d.clone(), d.clone(), d])
    /// }
    /// ```
    pub fn with_nodes(bus: B, cfg: CanopenConfig, ids: [u8; N], drives: [DriveOptions; N]) -> Self {
        let nodes = ids.map(|id| Node {
            id,
            per_inc: 1.0,
            pos_scale: 1.0,
            vel_scale: 1.0,
            ..Node::default()
        });
        CanopenDevice {
            bus,
            policy: cfg.emcy_policy(),
            cfg,
            nodes,
            drives,
            configured: false,
            active: false,
            sync_outstanding: false,
            target: [0; N],
            epoch: Instant::now(),
            last_sync: None,
            prev_read_sync: None,
            last_host_heartbeat: None,
            host_monitoring: false,
            info: None,
            warnings: VecDeque::new(),
            bad_frames: 0,
            sync_retries_used: 0,
            host_heartbeats: 0,
            refused: None,
            linear: [false; N],
        }
    }

    /// Mark the drives of linear brakes (a slider's brake, its encoder counting **per
    /// metre**: the resolution 0x608F or `increments_per_rev` is increments per m): drive
    /// `i`'s position and velocity are then m and m/s (an increment is 1/resolution m)
    /// instead of rad and rad/s (2π/resolution), with `units = "increments"`, or the
    /// given `position_unit_rad` / `velocity_unit_rad_s` read as m and m/s per unit; the
    /// angle units of `"si"` and `"factor-group"` are refused for them at configure. The
    /// drives name no brake kind; the device's description does (docs/devices.md).
    /// `linear[i]` is drive `i`'s; drives past the slice, and every drive by default,
    /// are rotary. Call before `configure()`.
    pub fn set_linear_brakes(&mut self, linear: &[bool]) {
        self.linear = core::array::from_fn(|i| linear.get(i).copied().unwrap_or(false));
    }

    /// The settings.
    pub fn config(&self) -> &CanopenConfig {
        &self.cfg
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
    pub fn bus_load(&self, rate_hz: f64) -> crate::wire::can::BusLoad {
        crate::wire::can::canopen_cycle_load(
            N as u32,
            self.cfg.bitrate,
            rate_hz,
            self.cfg.velocity_pdo,
        )
    }

    /// Last statusword state of each drive.
    pub fn states(&self) -> [Option<State>; N] {
        self.nodes.map(|n| n.state())
    }

    /// The node ids, in the order of [`Self::states`] and [`Feedback::nodes`].
    pub fn node_ids(&self) -> [u8; N] {
        self.nodes.map(|n| n.id)
    }

    /// EMCY warnings received since the last call (at most [`MAX_KEPT_WARNINGS`]).
    pub fn take_warnings(&mut self) -> Vec<EmcyRecord> {
        self.warnings.drain(..).collect()
    }

    /// EMCY warnings received per drive since `configure()`.
    pub fn warning_count(&self) -> [u64; N] {
        self.nodes.map(|n| n.warnings)
    }

    /// Pre-operational heartbeats per drive taken as sent before its NMT start (within
    /// the start window, see the module docs), since `configure()`.
    pub fn stale_heartbeats(&self) -> [u64; N] {
        self.nodes.map(|n| n.stale_heartbeats)
    }

    fn bus_err(e: B::Error) -> CanopenDeviceError {
        CanopenDeviceError::Bus {
            kind: e.kind(),
            source: Box::new(e),
        }
    }

    fn send(&mut self, m: Message) -> Result<(), CanopenDeviceError> {
        let f = m.encode()?;
        self.bus.send(&f).map_err(Self::bus_err)?;
        self.host_heartbeat()
    }

    /// Send the host's heartbeat if its period is over.
    fn host_heartbeat(&mut self) -> Result<(), CanopenDeviceError> {
        let period = self.cfg.host_heartbeat_ms;
        if period == 0 {
            return Ok(());
        }
        let now = Instant::now();
        let due = self.last_host_heartbeat.is_none_or(|t| {
            now.saturating_duration_since(t) >= Duration::from_millis(u64::from(period))
        });
        if !due {
            return Ok(());
        }
        self.last_host_heartbeat = Some(now);
        self.host_heartbeats += 1;
        let f = Message::Heartbeat {
            node: self.cfg.master_node_id,
            state: NmtState::Operational,
        }
        .encode()?;
        self.bus.send(&f).map_err(Self::bus_err)
    }

    /// Receive one frame, waiting at most `wait` (cut to the host heartbeat's period so
    /// that the heartbeat goes on while the host waits).
    fn recv(&mut self, wait: Duration) -> Result<Option<CanFrame>, CanopenDeviceError> {
        self.host_heartbeat()?;
        let wait = if self.cfg.host_heartbeat_ms > 0 {
            wait.min(Duration::from_millis(u64::from(self.cfg.host_heartbeat_ms)))
        } else {
            wait
        };
        self.bus.recv(wait).map_err(Self::bus_err)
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
        let from = match m {
            Message::Tpdo1 { node, .. }
            | Message::Tpdo2 { node, .. }
            | Message::Heartbeat { node, .. }
            | Message::Emcy { node, .. }
            | Message::SdoResponse { node, .. } => self.index_of(node),
            _ => None,
        };
        if let Some(i) = from {
            self.nodes[i].seen = true;
        }
        match (m, from) {
            (
                Message::Tpdo1 {
                    statusword,
                    position,
                    ..
                },
                Some(i),
            ) => {
                let n = &mut self.nodes[i];
                n.statusword = statusword;
                n.position = position;
                n.got_tpdo1 = true;
            }
            (Message::Tpdo2 { velocity, .. }, Some(i)) => {
                self.nodes[i].velocity = velocity;
                self.nodes[i].got_tpdo2 = true;
            }
            (Message::Heartbeat { state, .. }, Some(i)) => {
                let now = Instant::now();
                let window = self.cfg.heartbeat_timeout;
                let n = &mut self.nodes[i];
                n.last_heartbeat = Some(now);
                let since = n.started.map(|t| now.saturating_duration_since(t));
                if sent_before_start(state, since, window) {
                    n.stale_heartbeats += 1;
                    n.stale_nmt = Some(state);
                } else {
                    n.nmt = Some(state);
                }
            }
            (Message::Emcy { node, emcy }, Some(i)) => match self.policy.classify(&emcy) {
                Severity::Reset => self.nodes[i].emcy = None,
                Severity::Error => self.nodes[i].emcy = Some(emcy),
                Severity::Warning => {
                    self.nodes[i].warnings += 1;
                    if self.warnings.len() >= MAX_KEPT_WARNINGS {
                        self.warnings.pop_front();
                    }
                    self.warnings.push_back(EmcyRecord {
                        node,
                        emcy,
                        severity: Severity::Warning,
                        t_us: self.epoch.elapsed().as_micros() as u64,
                    });
                }
            },
            (Message::SdoResponse { node, response }, Some(_)) => return Some((node, response)),
            _ => {}
        }
        None
    }

    /// SDO upload of `index:sub` from `node`: the value's bytes (expedited or segmented).
    pub fn sdo_upload(
        &mut self,
        node: u8,
        index: u16,
        sub: u8,
    ) -> Result<Vec<u8>, CanopenDeviceError> {
        let t = self.cfg.sdo_timeout;
        let r = sdo::upload(self, node, index, sub, t);
        self.no_node(node, r)
    }

    /// SDO upload of `index:sub` from `node`, as u32 (little-endian, zero-extended).
    pub fn sdo_read(&mut self, node: u8, index: u16, sub: u8) -> Result<u32, CanopenDeviceError> {
        self.sdo_upload(node, index, sub).map(|v| sdo::le_u32(&v))
    }

    /// SDO download of the `len` low bytes of `value` to `node`'s `index:sub`.
    pub fn sdo_write(
        &mut self,
        node: u8,
        index: u16,
        sub: u8,
        value: u32,
        len: u8,
    ) -> Result<(), CanopenDeviceError> {
        let b = value.to_le_bytes();
        let data = b.get(..usize::from(len.clamp(1, 4))).unwrap_or(&b);
        let t = self.cfg.sdo_timeout;
        let r = sdo::download(self, node, index, sub, data, t);
        self.no_node(node, r)
    }

    /// A timeout from a node that never sent anything is "no node N answers".
    fn no_node<T>(
        &self,
        node: u8,
        r: Result<T, CanopenDeviceError>,
    ) -> Result<T, CanopenDeviceError> {
        match r {
            Err(CanopenDeviceError::SdoTimeout {
                index,
                sub,
                timeout_ms,
                ..
            }) if self.index_of(node).is_some_and(|i| !self.nodes[i].seen) => {
                Err(CanopenDeviceError::NoNode {
                    node,
                    index,
                    sub,
                    timeout_ms,
                })
            }
            r => r,
        }
    }

    /// Read an optional object: `Ok(None)` when the drive says it does not exist.
    fn sdo_read_optional(
        &mut self,
        node: u8,
        index: u16,
        sub: u8,
    ) -> Result<Option<u32>, CanopenDeviceError> {
        match self.sdo_read(node, index, sub) {
            Ok(v) => Ok(Some(v)),
            Err(CanopenDeviceError::SdoAbort { code, .. }) if is_missing(code) => Ok(None),
            Err(e) => Err(e),
        }
    }

    fn poll_mode(&mut self, node: u8) -> Result<(), CanopenDeviceError> {
        let mode = self.cfg.mode;
        self.sdo_write(node, OD_MODES_OF_OPERATION, 0, u32::from(mode as u8), 1)?;
        let deadline = Instant::now() + self.cfg.mode_timeout;
        let mut polls = 0u32;
        loop {
            let shown = self.sdo_read(node, OD_MODES_DISPLAY, 0)? as u8 as i8;
            polls += 1;
            if shown == mode {
                return Ok(());
            }
            if Instant::now() >= deadline {
                return Err(CanopenDeviceError::Incompatible(format!(
                    "node {node}: mode of operation 0x6061 shows {shown}, not {mode}, {} ms after writing {mode} to 0x6060 ({polls} reads; canopen.mode_timeout_ms)",
                    self.cfg.mode_timeout.as_millis()
                )));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn encoder_resolution(&mut self, i: usize) -> Result<u32, CanopenDeviceError> {
        let node = self.nodes[i].id;
        let d = self.drives[i].clone();
        let key = format!("canopen.drive{}", i + 1);
        let from_402 = |dev: &mut Self| -> Result<Option<u32>, CanopenDeviceError> {
            let Some(inc) = dev.sdo_read_optional(node, OD_ENCODER_RESOLUTION, 1)? else {
                return Ok(None);
            };
            let revs = dev
                .sdo_read_optional(node, OD_ENCODER_RESOLUTION, 2)?
                .unwrap_or(1)
                .max(1);
            Ok(Some(inc / revs))
        };
        let inc = match d.encoder {
            EncoderResolution::Fixed => d.increments_per_rev.unwrap_or(0),
            EncoderResolution::Cia402 => from_402(self)?.ok_or_else(|| {
                CanopenDeviceError::Incompatible(format!(
                    "node {node}: no position encoder resolution 0x608F (optional in CiA 402): set {key}.encoder = \"cia406\" or \"fixed\" with {key}.increments_per_rev"
                ))
            })?,
            EncoderResolution::Cia406 => self.sdo_read(node, OD_406_UNITS_PER_REV, 0)?,
            EncoderResolution::Auto => match from_402(self)? {
                Some(v) => v,
                None => self
                    .sdo_read_optional(node, OD_406_UNITS_PER_REV, 0)?
                    .ok_or_else(|| {
                        CanopenDeviceError::Incompatible(format!(
                            "node {node}: neither 0x608F (CiA 402) nor 0x6001 (CiA 406) gives the encoder resolution: set {key}.encoder = \"fixed\" and {key}.increments_per_rev"
                        ))
                    })?,
            },
        };
        if inc == 0 {
            return Err(CanopenDeviceError::Incompatible(format!(
                "node {node}: encoder resolution is 0 increments per revolution"
            )));
        }
        Ok(inc)
    }

    /// rad per position unit and rad/s per velocity unit of drive `i`.
    fn unit_scales(&mut self, i: usize, inc: u32) -> Result<(f64, f64), CanopenDeviceError> {
        let node = self.nodes[i].id;
        let d = self.drives[i].clone();
        let per_inc = if self.linear[i] {
            1.0 / f64::from(inc.max(1))
        } else {
            std::f64::consts::TAU / f64::from(inc.max(1))
        };
        if self.linear[i] && matches!(d.units, Units::Si | Units::FactorGroup) {
            return Err(CanopenDeviceError::Incompatible(format!(
                "node {node} moves a linear brake (its position in m): canopen.drive{}.units = \"si\" and \"factor-group\" give angles; use \"increments\" (the resolution per m) or \"given\" (position_unit_rad and velocity_unit_rad_s as m and m/s per unit)",
                i + 1
            )));
        }
        Ok(match d.units {
            Units::Increments => (per_inc, per_inc),
            Units::Given => (
                d.position_unit_rad.unwrap_or(per_inc),
                d.velocity_unit_rad_s.unwrap_or(per_inc),
            ),
            Units::Si => {
                let pos = match self.sdo_read_optional(node, OD_SI_UNIT_POSITION, 0)? {
                    Some(v) => si_scale(v, per_inc, false)
                        .ok_or_else(|| si_error(node, OD_SI_UNIT_POSITION, v, i))?,
                    None => per_inc,
                };
                let v = self.sdo_read(node, OD_SI_UNIT_VELOCITY, 0)?;
                let vel = si_scale(v, per_inc, true)
                    .ok_or_else(|| si_error(node, OD_SI_UNIT_VELOCITY, v, i))?;
                (pos, vel)
            }
            Units::FactorGroup => {
                let ratio = |dev: &mut Self, index: u16| -> Result<f64, CanopenDeviceError> {
                    let a = dev.sdo_read_optional(node, index, 1)?;
                    let b = dev.sdo_read_optional(node, index, 2)?;
                    Ok(match (a, b) {
                        (Some(a), Some(b)) if a != 0 && b != 0 => f64::from(a) / f64::from(b),
                        _ => 1.0,
                    })
                };
                let gear = ratio(self, OD_GEAR_RATIO)?;
                let feed = ratio(self, OD_FEED_CONSTANT)?;
                // increments per position unit = encoder × gear / feed; the encoder part
                // is already in `per_inc`
                let pos_factor = gear / feed;
                let vel_factor = match (
                    self.sdo_read_optional(node, OD_VELOCITY_FACTOR, 1)?,
                    self.sdo_read_optional(node, OD_VELOCITY_FACTOR, 2)?,
                ) {
                    (Some(a), Some(b)) if a != 0 && b != 0 => f64::from(a) / f64::from(b),
                    _ => pos_factor,
                };
                (per_inc * pos_factor, per_inc * vel_factor)
            }
        })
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
        self.poll_mode(node)?;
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
        let inc = self.encoder_resolution(i)?;
        let (pos_scale, vel_scale) = self.unit_scales(i, inc)?;
        let per_inc = if self.linear[i] {
            1.0 / f64::from(inc.max(1))
        } else {
            std::f64::consts::TAU / f64::from(inc.max(1))
        };
        let hb = self.cfg.heartbeat_producer_ms;
        self.sdo_write(node, OD_HEARTBEAT_TIME, 0, u32::from(hb), 2)?;
        if self.cfg.host_heartbeat_ms > 0 {
            let host = u32::from(self.cfg.master_node_id);
            let t = u32::from(self.cfg.host_heartbeat_timeout_ms);
            // CiA 301: changing an active entry may be refused; clear it first.
            self.sdo_write(node, OD_CONSUMER_HEARTBEAT, 1, 0, 4)?;
            self.sdo_write(node, OD_CONSUMER_HEARTBEAT, 1, (host << 16) | t, 4)?;
            let opt = self.cfg.abort_connection_option;
            self.sdo_write(node, OD_ABORT_CONNECTION, 0, u32::from(opt as u16), 2)?;
            if let Some(q) = self.cfg.quick_stop_option {
                self.sdo_write(node, OD_QUICK_STOP_OPTION, 0, u32::from(q as u16), 2)?;
            }
            self.host_monitoring = true;
        }
        if self.cfg.map_pdos {
            for (index, sub, value, len) in pdo_mapping_writes(node, self.cfg.velocity_pdo) {
                self.sdo_write(node, index, sub, value, len)?;
            }
        }
        if self.cfg.disable_other_pdos {
            for (index, sub, value, len) in other_pdo_writes(node, self.cfg.velocity_pdo) {
                match self.sdo_write(node, index, sub, value, len) {
                    Err(CanopenDeviceError::SdoAbort { code, .. }) if is_missing(code) => {}
                    r => r?,
                }
            }
        }
        self.nodes[i].statusword = self.sdo_read(node, OD_STATUSWORD, 0)? as u16;
        let n = &mut self.nodes[i];
        n.rated_mnm = rated;
        n.max_permille = max;
        n.increments_per_rev = inc;
        n.per_inc = per_inc;
        n.pos_scale = pos_scale;
        n.vel_scale = vel_scale;
        Ok(())
    }

    /// After NMT start: wait until both drives' heartbeats say Operational, at most the
    /// start window (`heartbeat_timeout` from the last start; [`Self::absorb`] does not
    /// take a pre-operational heartbeat inside it as the drive's state). A boot-up or
    /// stopped heartbeat ends the wait at once, a pre-operational one after the window
    /// (or none Operational by then) as [`CanopenDeviceError::NotOperational`].
    fn await_operational(&mut self) -> Result<(), CanopenDeviceError> {
        if self.cfg.heartbeat_producer_ms == 0 {
            return Ok(());
        }
        let window = self.cfg.heartbeat_timeout;
        let last_start = self
            .nodes
            .iter()
            .filter_map(|n| n.started)
            .max()
            .unwrap_or_else(Instant::now);
        // the host's own stalls give the drives a fresh window (crate::driver::wait)
        let mut wait = Wait::new(last_start, window);
        loop {
            for n in &self.nodes {
                match n.nmt {
                    Some(NmtState::Operational) | None => {}
                    // counted only after the window: the drive stayed pre-operational
                    Some(NmtState::PreOperational) => {
                        return Err(CanopenDeviceError::NotOperational {
                            node: n.id,
                            state: n.nmt,
                            timeout_ms: window.as_millis(),
                        })
                    }
                    Some(state) => return Err(CanopenDeviceError::NmtState { node: n.id, state }),
                }
            }
            if self
                .nodes
                .iter()
                .all(|n| n.nmt == Some(NmtState::Operational))
            {
                return Ok(());
            }
            let Some(left) = wait.left() else {
                let (node, state) = self
                    .nodes
                    .iter()
                    .find(|n| n.nmt != Some(NmtState::Operational))
                    .map(|n| (n.id, n.stale_nmt))
                    .unwrap_or((0, None));
                return Err(CanopenDeviceError::NotOperational {
                    node,
                    state,
                    timeout_ms: window.as_millis(),
                });
            };
            let f = self.recv(left)?;
            wait.returned(f.is_some());
            if let Some(f) = f {
                self.absorb(&f);
            }
        }
    }

    fn send_cycle(&mut self, controlwords: [u16; N]) -> Result<(), CanopenDeviceError> {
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

    /// How long [`Self::recv`] really blocks when asked for `wait`.
    fn recv_cut(&self, wait: Duration) -> Duration {
        if self.cfg.host_heartbeat_ms > 0 {
            wait.min(Duration::from_millis(u64::from(self.cfg.host_heartbeat_ms)))
        } else {
            wait
        }
    }

    /// Wait for the PDOs of the last SYNC: `pdo_timeout` counted from the SYNC's sending,
    /// within a [`Wait`] (the host's own stalls give the drives a fresh window, and a
    /// timeout names its cause).
    fn await_pdos(&mut self) -> Result<(), CanopenDeviceError> {
        let sent = self.last_sync.unwrap_or_else(Instant::now);
        let mut wait = Wait::new(sent, self.cfg.pdo_timeout);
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
            let Some(left) = wait.left() else {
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
                    cause: wait.verdict(),
                });
            };
            let f = self.recv(left)?;
            wait.returned(f.is_some());
            if let Some(f) = f {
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

    fn check_eds(&self) -> Result<(), CanopenDeviceError> {
        for i in 0..N {
            let Some(path) = self.drives[i].eds.clone() else {
                continue;
            };
            let node = self.nodes[i].id;
            let od = super::eds::ObjectDictionary::load(&path)
                .map_err(|e| CanopenDeviceError::Eds(format!("canopen.drive{}.eds: {e}", i + 1)))?;
            let mut missing = od.check(&planned_objects_of(&self.cfg, &self.drives[i]));
            if self.drives[i].encoder == EncoderResolution::Auto
                && od.get(OD_ENCODER_RESOLUTION, 1).is_none()
                && od.get(OD_406_UNITS_PER_REV, 0).is_none()
            {
                missing.push(format!(
                    "neither 0x608F:1 (CiA 402) nor 0x6001 (CiA 406) is in the EDS, so the encoder resolution cannot be read: set canopen.drive{}.encoder = \"fixed\" and canopen.drive{}.increments_per_rev",
                    i + 1,
                    i + 1
                ));
            }
            if let Some(m) = missing.into_iter().next() {
                return Err(CanopenDeviceError::Eds(format!(
                    "node {node}: {} (canopen.drive{}.eds = {})",
                    m,
                    i + 1,
                    path.display()
                )));
            }
        }
        Ok(())
    }
}

/// Abort codes that mean "this object (or sub-index) does not exist".
fn is_missing(code: u32) -> bool {
    matches!(code, 0x0602_0000 | 0x0609_0011)
}

/// rad (or rad/s) per unit of a CiA 303-2 SI unit value `v` (byte 3 exponent, byte 2
/// unit, byte 1 time unit), `per_inc` rad per encoder increment; `None` if the unit is
/// not an angle this master knows.
pub fn si_scale(v: u32, per_inc: f64, velocity: bool) -> Option<f64> {
    let [_, time, unit, exp] = v.to_le_bytes();
    let unit = match unit {
        0x10 => 1.0,                          // rad
        0x41 => std::f64::consts::PI / 180.0, // degree
        0xB4 => std::f64::consts::TAU,        // revolution
        0xB5 => per_inc,                      // increments
        _ => return None,
    };
    let time = match (velocity, time) {
        (false, _) => 1.0,
        (true, 0x03) => 1.0,    // s
        (true, 0x47) => 60.0,   // min
        (true, 0x48) => 3600.0, // h
        _ => return None,
    };
    Some(unit * 10f64.powi(i32::from(exp as i8)) / time)
}

fn si_error(node: u8, index: u16, v: u32, i: usize) -> CanopenDeviceError {
    CanopenDeviceError::Incompatible(format!(
        "node {node}: SI unit 0x{index:04X} = 0x{v:08X} is no angle (rad, degree, revolution, increments) per s/min/h: set canopen.drive{}.units = \"given\"",
        i + 1
    ))
}

impl<B: CanBus, const N: usize> SdoLink for CanopenDevice<B, N> {
    fn send_frame(&mut self, f: &CanFrame) -> Result<(), CanopenDeviceError> {
        self.bus.send(f).map_err(Self::bus_err)?;
        self.host_heartbeat()
    }

    fn recv_sdo(
        &mut self,
        node: u8,
        deadline: Instant,
    ) -> Result<Option<SdoResponse>, CanopenDeviceError> {
        // the host's own stalls do not use up the drive's time to answer
        let mut deadline = deadline;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            let asked = self.recv_cut(left);
            let t0 = Instant::now();
            let f = self.recv(left)?;
            let over = t0.elapsed().saturating_sub(asked);
            if over > STALL_SLACK {
                deadline += over;
            }
            let Some(f) = f else {
                continue;
            };
            if let Some((from, r)) = self.absorb(&f) {
                if from == node {
                    return Ok(Some(r));
                }
            }
        }
    }
}

/// The lifecycle of the `N` drives: what [`Device`] does for `N` = 1 … 4 (the shape of
/// `N` brakes), with per-drive arrays in place of [`Sensors`] and [`BrakeCommand`], for
/// any `N` of 1 … [`MAX_NODES`].
impl<B: CanBus, const N: usize> CanopenDevice<B, N> {
    /// The node ids: 1 ≤ `N` ≤ [`MAX_NODES`], each 1–127, distinct, not the host's.
    fn check_ids(&self) -> Result<(), CanopenDeviceError> {
        let ids = self.node_ids();
        let bad = |why: String| Err(CanopenDeviceError::Config(why));
        if let Some(line) = &self.refused {
            return bad(line.clone());
        }
        if !(1..=MAX_NODES).contains(&N) {
            return bad(format!(
                "canopen.nodes: {N} nodes; the master takes 1 to {MAX_NODES}"
            ));
        }
        for (k, id) in ids.iter().enumerate() {
            if !(1..=127).contains(id) {
                return bad(format!("canopen.nodes: node id {id} is not in 1..=127"));
            }
            if ids[..k].contains(id) {
                return bad(format!("canopen.nodes: node id {id} is given twice"));
            }
            if *id == self.cfg.master_node_id {
                return bad(format!(
                    "canopen.nodes: node id {id} is the host's (canopen.master_node_id)"
                ));
            }
        }
        Ok(())
    }

    /// [`Device::configure`] of the `N` drives: the EDS checks, SDO configuration of
    /// each, NMT start of each, then every drive Operational within the start window
    /// (module docs).
    pub fn configure_nodes(&mut self) -> Result<(), CanopenDeviceError> {
        self.active = false;
        self.configured = false;
        self.check_ids()?;
        self.cfg
            .validate()
            .map_err(|e| CanopenDeviceError::Config(e.to_string()))?;
        self.check_eds()?;
        self.epoch = Instant::now();
        for i in 0..N {
            let node = self.nodes[i].id;
            self.send(Message::Nmt {
                command: NmtCommand::PreOperational,
                node,
            })?;
            self.nodes[i].emcy = None;
            self.nodes[i].nmt = None;
            self.nodes[i].started = None;
            self.nodes[i].stale_nmt = None;
            self.nodes[i].stale_heartbeats = 0;
            self.nodes[i].warnings = 0;
        }
        for i in 0..N {
            self.configure_node(i)?;
        }
        self.target = [0; N];
        for i in 0..N {
            let node = self.nodes[i].id;
            self.nodes[i].nmt = None;
            self.send(Message::Nmt {
                command: NmtCommand::Start,
                node,
            })?;
            let now = Instant::now();
            self.nodes[i].started = Some(now);
            self.nodes[i].last_heartbeat = Some(now);
        }
        self.await_operational()?;
        self.epoch = Instant::now();
        for n in &mut self.nodes {
            n.last_heartbeat = Some(self.epoch.max(n.last_heartbeat.unwrap_or(self.epoch)));
        }
        self.configured = true;
        Ok(())
    }
}

impl<B: CanBus, const N: usize> CanopenDevice<B, N> {
    /// The [`DeviceInfo`] of the `N` configured drives: CiA 402, `N` brakes, each
    /// drive's increments per revolution and torque limit (its rated torque 0x6076 times
    /// its max torque 0x6072, N·m), no hand sensors.
    fn nodes_info(&self) -> DeviceInfo {
        let counts: [u32; N] = core::array::from_fn(|i| self.nodes[i].increments_per_rev);
        let limits: [f32; N] = core::array::from_fn(|i| {
            let n = &self.nodes[i];
            (f64::from(n.rated_mnm) * f64::from(n.max_permille) * 1e-6) as f32
        });
        let (counts_per_rev, torque_limit) = DeviceInfo::per_brake(&counts, &limits);
        DeviceInfo {
            protocol_version: 402,
            brakes: N as u8,
            counts_per_rev,
            torque_limit,
            // CiA 402 drives carry no hand sensors
            sensors: hapbrake_core::SensorSet::NONE,
        }
    }
}

/// `Device<$shape>` for the master of `$n` drives (one per brake of the shape, drive `i`
/// brake `i`), on the `*_nodes` lifecycle.
macro_rules! shaped_device {
    ($n:literal, $shape:ty) => {
        impl<B: CanBus> Device<$shape> for CanopenDevice<B, $n> {
            type Error = CanopenDeviceError;

            fn configure(&mut self) -> Result<DeviceInfo, CanopenDeviceError> {
                self.configure_nodes()?;
                let info = self.nodes_info();
                self.info = Some(info);
                Ok(info)
            }

            fn activate(&mut self) -> Result<(), CanopenDeviceError> {
                self.activate_nodes()
            }

            fn read(&mut self) -> Result<Sensors<$shape>, CanopenDeviceError> {
                let f = self.read_nodes()?;
                let node = |i: usize| f.nodes.get(i).copied().unwrap_or_default();
                Ok(Sensors {
                    timestamp_us: f.timestamp_us,
                    q: Vector::from_fn(|i| node(i).q),
                    qdot: Vector::from_fn(|i| node(i).qdot),
                    hand_torque: None,
                    hand_force: None,
                })
            }

            fn write(
                &mut self,
                command: &BrakeCommand<<$shape as Shape>::Joint>,
            ) -> Result<(), CanopenDeviceError> {
                let t = command.torque;
                self.write_nodes(command.enable, core::array::from_fn(|i| t.get(i)))
            }

            fn deactivate(&mut self) -> Result<(), CanopenDeviceError> {
                self.deactivate_nodes()
            }
        }
    };
}

shaped_device!(1, Knob);
shaped_device!(2, hapbrake_core::Planar);
shaped_device!(3, Spatial);
shaped_device!(4, Planar4);

impl<B: CanBus, const N: usize> CanopenDevice<B, N> {
    /// [`Device::activate`] of the `N` drives: controlword sequencing (with fault reset)
    /// until every drive reports Operation enabled, at most `activate_timeout`.
    pub fn activate_nodes(&mut self) -> Result<(), CanopenDeviceError> {
        if !self.configured {
            return Err(CanopenDeviceError::Lifecycle(
                "activate() before configure()",
            ));
        }
        self.target = [0; N];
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
            let cws = self.nodes.map(|n| match n.state() {
                Some(s) => s.controlword_towards_enabled(n.last_cw),
                None => cia402::CW_DISABLE_VOLTAGE,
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

    /// [`Device::read`] of the `N` drives: the feedback of the last SYNC (sent now if
    /// [`Self::write_nodes`] did not), then the health of every drive (EMCY, NMT,
    /// heartbeat consumer, 402 state, a stale encoder): any drive's fault is the error.
    pub fn read_nodes(&mut self) -> Result<Feedback<N>, CanopenDeviceError> {
        if !self.configured {
            return Err(CanopenDeviceError::Lifecycle("read() before configure()"));
        }
        if !self.sync_outstanding {
            let cw = if self.active {
                cia402::CW_ENABLE_OPERATION
            } else {
                cia402::CW_SHUTDOWN
            };
            self.send_cycle([cw; N])?;
        }
        let mut attempt = 0;
        loop {
            match self.await_pdos() {
                Ok(()) => break,
                Err(e) if attempt >= self.cfg.sync_retries => return Err(e),
                Err(_) => {
                    attempt += 1;
                    self.sync_retries_used += 1;
                    let cws = self.nodes.map(|n| n.last_cw);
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
        let mut out = [NodeFeedback::default(); N];
        for (o, n) in out.iter_mut().zip(self.nodes.iter_mut()) {
            let q_rad = f64::from(n.position) * n.pos_scale;
            o.q = q_rad as f32;
            o.statusword = n.statusword;
            let v_rad_s = if self.cfg.velocity_pdo {
                f64::from(n.velocity) * n.vel_scale
            } else {
                // velocity by differencing at the SYNC instants (the drives sample there)
                match (n.prev_position, dt) {
                    (Some(p), Some(dt)) if dt > 0.0 => {
                        f64::from(n.position.wrapping_sub(p)) * n.pos_scale / dt
                    }
                    _ => 0.0,
                }
            };
            o.qdot = v_rad_s as f32;
            // stale encoder: the position did not move since the previous SYNC although
            // the velocity says it should have moved by more than 2 increments in the
            // time between the two SYNCs (SYNCs closer together, e.g. a loop catching up
            // after a stall, are too close to judge: they neither count nor reset)
            let inc_s = v_rad_s / n.per_inc;
            let expected = dt.map_or(0.0, |dt| inc_s.abs() * dt);
            let still = n.prev_position == Some(n.position);
            if self.cfg.velocity_pdo && still && expected > STALE_INCREMENTS {
                n.frozen_ticks += 1;
                if n.frozen_ticks >= self.cfg.max_stale_ticks {
                    return Err(CanopenDeviceError::Stale {
                        node: n.id,
                        position: n.position,
                        velocity: inc_s.round() as i32,
                        ticks: n.frozen_ticks,
                    });
                }
            } else if !still {
                n.frozen_ticks = 0;
            }
            n.prev_position = Some(n.position);
        }
        Ok(Feedback {
            timestamp_us: now.saturating_duration_since(self.epoch).as_micros() as u64,
            nodes: out,
        })
    }

    /// [`Device::write`] of the `N` drives: the target torques `torque_nm` (N·m, one
    /// per drive in the order of the node ids, as ‰ of each drive's rated torque,
    /// limited to its max torque) if `enable` and active, else zero, by RPDO1 to
    /// every drive, then SYNC.
    pub fn write_nodes(
        &mut self,
        enable: bool,
        torque_nm: [f32; N],
    ) -> Result<(), CanopenDeviceError> {
        if !self.configured {
            return Err(CanopenDeviceError::Lifecycle("write() before configure()"));
        }
        let release = !enable || torque_nm.iter().all(|t| *t == 0.0);
        if !self.active && !release {
            return Err(CanopenDeviceError::Lifecycle(
                "write() of a braking command on an inactive device",
            ));
        }
        let enable = enable && self.active;
        self.target = if enable {
            core::array::from_fn(|i| self.torque_permille(i, torque_nm[i]))
        } else {
            [0; N]
        };
        let cw = if self.active {
            cia402::CW_ENABLE_OPERATION
        } else {
            cia402::CW_SHUTDOWN
        };
        self.send_cycle([cw; N])
    }

    /// [`Device::deactivate`] of the `N` drives: zero torque and "shutdown" to every
    /// drive (the release, also after any drive's fault), then, if every drive
    /// answered, their host heartbeat consumers off.
    pub fn deactivate_nodes(&mut self) -> Result<(), CanopenDeviceError> {
        self.active = false;
        self.target = [0; N];
        if !self.configured {
            return Ok(());
        }
        self.send_cycle([cia402::CW_SHUTDOWN; N])?;
        let answered = self.await_pdos().is_ok();
        if answered && self.host_monitoring {
            // a clean exit: the drives are disabled; stop them watching the host so
            // that its silence from now on is not a "host lost" fault
            for i in 0..N {
                let node = self.nodes[i].id;
                let _ = self.sdo_write(node, OD_CONSUMER_HEARTBEAT, 1, 0, 4);
            }
            self.host_monitoring = false;
        }
        Ok(())
    }
}
