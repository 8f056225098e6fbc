//! [`SerialDevice`]: the board protocol ([`crate::wire::board`]) over a serial port,
//! implementing [`hapbrake_core::Device`].
//!
//! One tick: [`Device::write`] sends a [`Command`] with the next sequence number; the
//! board applies it and answers one [`Feedback`] with the same seq; the next
//! [`Device::read`] waits (bounded by [`SerialConfig::reply_timeout`], counted from the
//! command's sending, within a [`crate::driver::wait::Wait`] so that the host's own stalls are
//! not taken for a late board and a timeout names its cause) for exactly that feedback,
//! discarding stale ones, re-sending the command under a new seq up to
//! [`SerialConfig::retries`] times. Encoder counts become radians with the board's
//! counts per revolution (a linear brake's: metres with its counts per metre,
//! [`SerialDevice::set_linear_brakes`]), velocity is the count difference over the
//! board-timestamp difference.
//!
//! USB-serial adapters buffer input for their *latency timer* (16 ms by default on
//! Linux), which makes a 1 kHz loop impossible; [`latency_timer_diagnostic`] reads it from
//! sysfs and explains the fix, and [`SerialDevice::open`] collects that diagnostic in
//! [`SerialDevice::diagnostics`] for the CLI to print.
//!
//! Beyond the transport, the driver guards what the host does with its answers:
//!
//! - **blind time** ([`SerialConfig::max_blind`]): a command is re-sent only within
//!   `max_blind_ms` of the last accepted feedback; after that `read()` returns
//!   [`SerialError::Blind`] and the loop releases. Re-sending also feeds the board's
//!   watchdog, so without this bound a silent board would be held braking for as long as
//!   the host kept re-sending;
//! - **signals**: with [`SerialDevice::set_interrupt`] every wait (handshake, feedback)
//!   checks the flag at least every millisecond and ends with an error of kind
//!   [`ErrorKind::Interrupted`] once it is raised;
//! - **the board's clock**: the timestamp is unwrapped with *signed* differences, so a
//!   clock that runs backwards shows as a decreasing [`Sensors::timestamp_us`] (which the
//!   loop's plausibility check rejects) instead of a huge forward step that made every
//!   velocity ≈ 0; [`DeviceInfo::sensors`] says which hand sensors HelloAck declared, so
//!   that a sample without them is a fault, not a zero reading;
//! - **the release is confirmed**: [`Device::deactivate`] sends the release and waits
//!   (re-sending it, `1 + retries` attempts of `reply_timeout`) for a feedback whose
//!   status has `ENABLED` clear, to the release or to the command sent just before it
//!   (a late answer, or a board that tags its answers one seq behind: after that command
//!   only the release went out, so the brakes are off either way); otherwise
//!   [`SerialError::ReleaseUnconfirmed`];
//! - **an answer that is not a board's fault of the line**: a HelloAck in a valid frame
//!   (CRC right) that breaks the protocol — a bad field, another length, another
//!   version — is [`SerialError::BadHelloAck`], naming what is wrong and the versions,
//!   not a handshake timeout; a board whose feedback to command N carries seq N − 1 on
//!   every attempt is [`SerialError::AnswersPreviousSeq`], not a late board.
//! - **the board's brake count** (its HelloAck's `brakes`, protocol 2.0 or 1.0) must be
//!   the device's: a `SerialDevice<S>` drives a board of `S::BRAKES` brakes (the
//!   configuration's `[brakes]` entries), another count is [`SerialError::BrakeCount`], of
//!   kind [`ErrorKind::Mismatch`] (exit 2), naming both counts and the fix. A 1.0 board is
//!   accepted: its frames are 2.0's for two brakes (two slots per brake field, the second
//!   unused — and sent as 0 — on a 1.0 board of one brake);
//! - **the hand force is 2-D**: the protocol carries the handle force as x, y, so it is
//!   the device's [`Sensors::hand_force`] only for a shape of 2 DOF; a board that declares
//!   a force sensor to a device of another DOF is [`SerialError::ForceDims`] (a
//!   mismatch, exit 2).
//!
//! # Shapes
//!
//! `SerialDevice` is `SerialDevice<Planar>`, the paper's two-brake device (its frames,
//! byte for byte, those of the driver before it was generic: the generic 2-brake shape
//! `Dims<2, 2>` is tested to put the same commands on the wire and read the same bits).
//! `SerialDevice::<Knob>::open(path, cfg)`, `::<Spatial>`, `::<Planar4>` (any
//! [`Shape`] of 1 … 8 brakes) drive a board of 1, 3, 4 brakes: brake `i`'s count, angle,
//! velocity and hand torque are component `i` of the shape's per-brake vector, its
//! command torque goes out in slot `i`, converted with brake `i`'s own limit from the
//! HelloAck. `open` and `from_port` are generic: where nothing else names the shape, name
//! it (`let dev: SerialDevice = SerialDevice::open(…)?`).
//!
//! Panic contract: nothing here panics on any bytes from the board or any port error;
//! everything is a [`SerialError`]. Buffers are allocated at construction, none per tick.

mod config;
pub use config::SerialConfig;

use crate::driver::port::RxBuffer;
use crate::driver::wait::{Lateness, Wait};
use crate::wire::board::{
    self as protocol, Accumulator, Command, Feedback, Hello, HelloAck, Message, MessageType,
    PerBrake, CMD_ENABLE, CMD_FAULT_RESET, PROTOCOL_VERSION, ST_ENABLED, ST_FAULT_ENCODER,
    ST_FAULT_MASK, ST_FAULT_OVERCURRENT, ST_FAULT_OVERTEMP, ST_FAULT_SUPPLY, ST_WATCHDOG_TRIPPED,
};
use hapbrake_core::shape::{Planar, Shape};
use hapbrake_core::vector::Vector;
use hapbrake_core::{
    BrakeCommand, Device, DeviceError, DeviceInfo, ErrorKind, SensorSet, Sensors, MAX_BRAKES,
};
use serialport::SerialPort;
use std::io::{self, Write};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Counters of a [`SerialDevice`] (for the run's summary).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SerialStats {
    /// Commands sent (including re-sends).
    pub commands: u64,
    /// Feedbacks accepted.
    pub feedbacks: u64,
    /// Commands re-sent because their feedback did not come in time.
    pub resends: u64,
    /// Frames that failed to decode (COBS, CRC, length, type).
    pub bad_frames: u64,
    /// Valid frames discarded because their seq was not the awaited one.
    pub stale_frames: u64,
    /// The board's own count of bad frames it received (wrapping u8).
    pub board_rx_errors: u8,
}

/// What went wrong in a [`SerialDevice`]. Each variant names the frame or field.
#[derive(Debug, thiserror::Error)]
pub enum SerialError {
    /// The port could not be opened.
    #[error("cannot open serial port {path}: {source}")]
    Open {
        /// Port path.
        path: String,
        /// The error from the port.
        source: serialport::Error,
    },
    /// Reading from or writing to the port failed.
    #[error("serial port I/O ({during}): {source}")]
    Io {
        /// What the driver was doing.
        during: &'static str,
        /// The I/O error.
        source: io::Error,
    },
    /// No answer within the timeout; `cause` says whether the board was late or the host
    /// itself did not run ([`crate::driver::wait`]).
    #[error(
        "no {what} from the board for seq {seq} within {timeout_us} µs of sending it ({attempts} attempt(s)): {cause}{}",
        last_bad_frame.map(|e| format!("; last bad frame: {e}")).unwrap_or_default()
    )]
    Timeout {
        /// The awaited message.
        what: &'static str,
        /// The last seq sent.
        seq: u16,
        /// Timeout per attempt, µs.
        timeout_us: u128,
        /// Attempts made.
        attempts: u32,
        /// Why the last undecodable frame received during the wait was rejected.
        last_bad_frame: Option<protocol::ProtocolError>,
        /// The device was late, or the host stalled (the last attempt's verdict).
        cause: Lateness,
    },
    /// A frame could not be encoded (a bug) or a required frame was malformed.
    #[error("protocol: {0}")]
    Protocol(#[from] protocol::ProtocolError),
    /// The board answered the handshake, but with a HelloAck this host cannot use: a
    /// valid frame (its CRC is right, so the line did not damage it) whose content breaks
    /// docs/protocol.md.
    #[error("{}", bad_hello_ack(*.seq, *.version, .error))]
    BadHelloAck {
        /// Its seq (the Hello's it answers).
        seq: u16,
        /// The protocol version in its first two payload bytes, if it has them.
        version: Option<u16>,
        /// What is wrong with it.
        error: protocol::ProtocolError,
    },
    /// The board answers the wrong command: on every attempt of one wait, the feedback
    /// that came carried the seq of the command sent before the awaited one (a firmware
    /// off-by-one in the seq echo).
    #[error(
        "feedback for seq {} to command {seq}: the board answers the wrong command (the feedback to each of the last {attempts} command(s) carried the seq of the command before it, the latest {latest_us} µs after its command: a firmware off-by-one in the seq echo)",
        seq.wrapping_sub(1)
    )]
    AnswersPreviousSeq {
        /// The last command sent (its feedback came as seq − 1).
        seq: u16,
        /// Commands sent in the wait, each answered so.
        attempts: u32,
        /// When the last such feedback came after its command, µs.
        latest_us: u128,
    },
    /// The board speaks another version or has another shape.
    #[error("incompatible board: {0}")]
    Incompatible(String),
    /// The board has another number of brakes than the device's shape (`S::BRAKES` of a
    /// `SerialDevice<S>`; [`HOST_BRAKES`] for the planar one).
    #[error(
        "the board has {board} brake(s) (its HelloAck, protocol {}), the host drives {host} (`brakes`: one per entry of the configuration's [brakes] torque_limit and gain, or per [[brake]] table of a --device description): connect the {host}-brake board, build the board's firmware for {host} brakes (HAPBRAKE_BRAKES={host}, docs/board.md), or describe the board's device and run it with --device FILE (docs/devices.md)",
        version_text(*.version)
    )]
    BrakeCount {
        /// The board's count (HelloAck `brakes`).
        board: u8,
        /// The host's count.
        host: u8,
        /// The HelloAck's protocol version.
        version: u16,
    },
    /// The board declares a hand force sensor (HelloAck feature `FORCE_SENSOR`), whose
    /// force the protocol carries as 2-D (x, y), and the device's shape has another
    /// number of task-space DOF: its force cannot be read as the device's.
    #[error(
        "the board's force sensor is 2-D (its HelloAck declares FORCE_SENSOR: a hand force x, y, docs/protocol.md) and the device has {dof} DOF: build the board's firmware without the force sensor, or drive it as a 2-DOF device"
    )]
    ForceDims {
        /// The device's task-space DOF (`S::DOF`).
        dof: usize,
    },
    /// The board's watchdog tripped: it released the brakes because commands stopped.
    #[error("board watchdog tripped (no valid command for {watchdog_ms} ms): brakes released")]
    WatchdogTripped {
        /// The watchdog timeout in force, ms.
        watchdog_ms: u16,
    },
    /// The board reports a fault.
    #[error("board fault (status 0x{status:04X}: {}): brakes released", fault_names(*.status))]
    Fault {
        /// The status word.
        status: u16,
    },
    /// No fresh feedback within `max_blind_ms` of the last one: the driver stopped
    /// re-sending (the blind bound).
    #[error(
        "no fresh feedback from the board for {blind_us} µs (serial.max_blind_ms = {max_blind_ms} ms): stopped re-sending seq {seq} after {attempts} attempt(s){}",
        last_bad_frame.map(|e| format!("; last bad frame: {e}")).unwrap_or_default()
    )]
    Blind {
        /// The last seq sent.
        seq: u16,
        /// Time since the last accepted feedback, µs.
        blind_us: u128,
        /// The bound, ms.
        max_blind_ms: f64,
        /// Attempts made in this read.
        attempts: u32,
        /// Why the last undecodable frame received during the wait was rejected.
        last_bad_frame: Option<protocol::ProtocolError>,
    },
    /// The board did not confirm the release: no feedback to it, or one that still
    /// says `ENABLED`.
    #[error("{}", match status {
        Some(st) => format!("the board answered the release with status 0x{st:04X} (ENABLED) within {waited_us} µs ({attempts} attempt(s))"),
        None => format!("no answer to the release within {waited_us} µs ({attempts} attempt(s)); the board's watchdog releases {watchdog_ms} ms after the last command it got"),
    })]
    ReleaseUnconfirmed {
        /// The status of the last feedback to a release, if one came.
        status: Option<u16>,
        /// How long the driver waited, µs.
        waited_us: u128,
        /// Releases sent.
        attempts: u32,
        /// The watchdog in force, ms.
        watchdog_ms: u16,
    },
    /// The board timestamp stopped advancing: the samples are stale.
    #[error("stale sample: board timestamp stuck at {timestamp_us} µs for {ticks} ticks")]
    Stale {
        /// The repeated timestamp, µs.
        timestamp_us: u32,
        /// Consecutive stale ticks.
        ticks: u32,
    },
    /// A lifecycle call out of order.
    #[error("{0}")]
    Lifecycle(&'static str),
}

/// The number of brakes of the planar driver (`SerialDevice`, i.e. `SerialDevice<Planar>`):
/// the paper's two shafts ([`hapbrake_core::JOINTS`], `Planar::BRAKES`). A board whose
/// HelloAck states another count is refused ([`SerialError::BrakeCount`]); a
/// `SerialDevice<S>` of another shape drives `S::BRAKES`.
pub const HOST_BRAKES: u8 = hapbrake_core::JOINTS as u8;

/// `major.minor` of a protocol version.
fn version_text(v: u16) -> String {
    format!("{}.{}", v >> 8, v & 0xFF)
}

/// The line of [`SerialError::BadHelloAck`]: what was wrong with the answer and what to
/// check, by what the version field says.
fn bad_hello_ack(seq: u16, version: Option<u16>, error: &protocol::ProtocolError) -> String {
    let host = version_text(PROTOCOL_VERSION);
    match version {
        Some(v) if !protocol::version_supported(v) => format!(
            "the board answered the handshake (seq {seq}) with a HelloAck of protocol {}, this host speaks {host} and 1.0 ({error}): update the board's firmware or hapbrake (docs/protocol.md)",
            version_text(v)
        ),
        Some(v) => format!(
            "the board answered the handshake (seq {seq}), but its HelloAck is invalid: {error}; it says protocol {}, as this host ({host}), so its firmware does not build HelloAck as docs/protocol.md says: check the board's firmware version",
            version_text(v)
        ),
        None => format!(
            "the board answered the handshake (seq {seq}), but its HelloAck is invalid: {error}: check the board's firmware version (this host speaks protocol {host}, docs/protocol.md)"
        ),
    }
}

/// Names of the fault bits set in `status`, comma-separated.
pub fn fault_names(status: u16) -> String {
    let names: Vec<&str> = [
        (ST_FAULT_OVERCURRENT, "over-current"),
        (ST_FAULT_ENCODER, "encoder"),
        (ST_FAULT_SUPPLY, "supply"),
        (ST_FAULT_OVERTEMP, "over-temperature"),
        (ST_WATCHDOG_TRIPPED, "watchdog"),
    ]
    .iter()
    .filter(|(b, _)| status & b != 0)
    .map(|&(_, n)| n)
    .collect();
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}

impl From<crate::driver::port::PortError> for SerialError {
    fn from(e: crate::driver::port::PortError) -> Self {
        SerialError::Io {
            during: e.during,
            source: e.source,
        }
    }
}

impl DeviceError for SerialError {
    fn kind(&self) -> ErrorKind {
        match self {
            SerialError::Open { source, .. } => match source.kind() {
                serialport::ErrorKind::NoDevice => ErrorKind::Disconnected,
                _ => ErrorKind::Other,
            },
            SerialError::Io { source, .. } => match source.kind() {
                io::ErrorKind::TimedOut => ErrorKind::Timeout,
                io::ErrorKind::Interrupted => ErrorKind::Interrupted,
                _ => ErrorKind::Disconnected,
            },
            SerialError::Timeout { .. } | SerialError::Blind { .. } => ErrorKind::Timeout,
            SerialError::ReleaseUnconfirmed { .. } => ErrorKind::DeviceFault,
            SerialError::Protocol(_) | SerialError::AnswersPreviousSeq { .. } => {
                ErrorKind::Protocol
            }
            SerialError::Incompatible(_) | SerialError::BadHelloAck { .. } => {
                ErrorKind::Incompatible
            }
            SerialError::BrakeCount { .. } | SerialError::ForceDims { .. } => ErrorKind::Mismatch,
            SerialError::WatchdogTripped { .. } | SerialError::Fault { .. } => {
                ErrorKind::DeviceFault
            }
            SerialError::Stale { .. } => ErrorKind::Sensor,
            SerialError::Lifecycle(_) => ErrorKind::Other,
        }
    }
}

/// The latency-timer diagnostic for a serial port path, if there is one to give.
///
/// For a `ttyUSB*` device (symlinks such as `/dev/serial/by-id/...` are resolved) reads
/// `/sys/bus/usb-serial/devices/<tty>/latency_timer`; returns a message explaining the
/// fix when it is above 1 ms. `None` for other ports or when the file is not there.
pub fn latency_timer_diagnostic(path: &str) -> Option<String> {
    latency_timer_diagnostic_in(Path::new("/sys/bus/usb-serial/devices"), path)
}

/// [`latency_timer_diagnostic`] with another sysfs directory (for tests).
pub fn latency_timer_diagnostic_in(sysfs_usb_serial: &Path, path: &str) -> Option<String> {
    let resolved = std::fs::canonicalize(path).unwrap_or_else(|_| Path::new(path).into());
    let tty = resolved.file_name()?.to_str()?.to_owned();
    if !tty.starts_with("ttyUSB") {
        return None;
    }
    let file = sysfs_usb_serial.join(&tty).join("latency_timer");
    let ms: u32 = std::fs::read_to_string(&file).ok()?.trim().parse().ok()?;
    (ms > 1).then(|| {
        format!(
            "warning: {path} is a USB-serial adapter whose latency timer is {ms} ms \
             ({}): received bytes wait up to {ms} ms in the adapter, which breaks a 1 kHz \
             loop. Set it to 1 ms: `echo 1 | sudo tee {}` or `setserial /dev/{tty} \
             low_latency` (a udev rule makes it permanent).",
            file.display(),
            file.display()
        )
    })
}

/// A brake-amplifier board on a serial port, driven as a device of shape `S` (the
/// paper's [`Planar`] two-brake device unless named; `SerialDevice::<Knob>`,
/// `SerialDevice::<Spatial>`, … for a board of `S::BRAKES` brakes). See the module docs.
pub struct SerialDevice<S: Shape = Planar> {
    port: Box<dyn SerialPort>,
    cfg: SerialConfig,
    acc: Accumulator,
    rx: RxBuffer<256>,
    tx: [u8; protocol::MAX_WIRE_LEN],
    seq: u16,
    outstanding: Option<u16>,
    /// When the outstanding command went out (its reply timeout counts from there).
    sent_at: Instant,
    last_cmd: Command,
    info: Option<HelloAck>,
    /// Values per per-brake field on the wire: the board's count (2.0), two (1.0);
    /// `S::BRAKES` before the handshake.
    slots: u8,
    /// Brake `i` is linear (counts per metre): [`SerialDevice::set_linear_brakes`].
    linear: [bool; MAX_BRAKES],
    active: bool,
    prev: Option<(u32, PerBrake<i32>)>,
    qdot: S::Joint,
    time_us: u64,
    last_fresh: Option<Instant>,
    stale_ticks: u32,
    last_feedback: Option<Feedback>,
    last_bad_frame: Option<protocol::ProtocolError>,
    stats: SerialStats,
    diagnostics: Vec<String>,
}

/// A frame whose CRC is right but whose content is no valid message: the board sent it
/// so (the line did not damage it).
#[derive(Clone, Copy, Debug)]
struct Malformed {
    ty: u8,
    seq: u16,
    /// The first two payload bytes, little-endian (a HelloAck's protocol version).
    head: Option<u16>,
    error: protocol::ProtocolError,
}

impl<S: Shape> std::fmt::Debug for SerialDevice<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialDevice")
            .field("port", &self.port.name())
            .field("seq", &self.seq)
            .field("active", &self.active)
            .field("stats", &self.stats)
            .finish()
    }
}

/// The release (enable clear, every torque 0) with `slots` torques.
fn release_command(slots: u8) -> Command {
    Command {
        torque_mnm: PerBrake::splat(0, usize::from(slots)).unwrap_or_default(),
        ..Command::default()
    }
}

/// `S::BRAKES` as the protocol's `u8` count (a shape has at most 4 brakes).
fn shape_brakes<S: Shape>() -> u8 {
    u8::try_from(S::BRAKES).unwrap_or(u8::MAX)
}

/// Where the unwrapped board clock starts, µs: 2³² µs (≈ 71.6 min) above zero, so that a
/// board clock that runs backwards shows as a decrease instead of saturating at 0.
const TIME_ORIGIN_US: u64 = 1 << 32;

impl<S: Shape> SerialDevice<S> {
    /// Open `path` (8N1, no flow control) and check its latency timer.
    ///
    /// `SerialDevice::open` leaves the shape to be inferred: name it where nothing else
    /// does (`let dev: SerialDevice = …` for the planar board,
    /// `SerialDevice::<Knob>::open(…)` for a one-brake board).
    pub fn open(path: &str, cfg: SerialConfig) -> Result<Self, SerialError> {
        let port = serialport::new(path, cfg.baud_rate)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(cfg.reply_timeout)
            .open()
            .map_err(|source| SerialError::Open {
                path: path.into(),
                source,
            })?;
        let mut dev = Self::from_port(port, cfg);
        dev.diagnostics.extend(latency_timer_diagnostic(path));
        Ok(dev)
    }

    /// Use an already opened port (e.g. one end of a pseudo-terminal pair).
    pub fn from_port(port: Box<dyn SerialPort>, cfg: SerialConfig) -> Self {
        let slots = shape_brakes::<S>();
        SerialDevice {
            port,
            cfg,
            acc: Accumulator::new(),
            rx: RxBuffer::new(),
            tx: [0; protocol::MAX_WIRE_LEN],
            seq: 0,
            outstanding: None,
            sent_at: Instant::now(),
            last_cmd: release_command(slots),
            info: None,
            slots,
            linear: [false; MAX_BRAKES],
            active: false,
            prev: None,
            qdot: S::Joint::ZERO,
            time_us: TIME_ORIGIN_US,
            last_fresh: None,
            stale_ticks: 0,
            last_feedback: None,
            last_bad_frame: None,
            stats: SerialStats::default(),
            diagnostics: Vec::new(),
        }
    }

    /// End every wait of the driver early (an error of kind [`ErrorKind::Interrupted`])
    /// once `flag` is raised: `hapbrake_rt::signal::wait_interrupt`'s flag. `None`: waits
    /// run to their timeouts.
    pub fn set_interrupt(&mut self, flag: Option<Arc<AtomicBool>>) {
        self.rx.set_interrupt(flag);
    }

    /// Human-readable warnings about the link (the latency timer), for the CLI to print.
    pub fn diagnostics(&self) -> &[String] {
        &self.diagnostics
    }

    /// Mark the linear brakes (a slider's brake read by a linear scale, its HelloAck
    /// `counts_per_rev` then counts **per metre**): brake `i`'s [`Sensors::q`] and
    /// [`Sensors::qdot`] are then m and m/s (a count is 1/cpr m) instead of rad and rad/s
    /// (2π/cpr). The HelloAck names no brake kind; the device's description does (the
    /// spatial arm's third brake, the linear device's only one: docs/devices.md).
    /// `linear[i]` is brake `i`'s; brakes past the slice, and every brake by default,
    /// are rotary.
    pub fn set_linear_brakes(&mut self, linear: &[bool]) {
        self.linear = std::array::from_fn(|i| linear.get(i).copied().unwrap_or(false));
    }

    /// Counters since the port was opened.
    pub fn stats(&self) -> SerialStats {
        self.stats
    }

    /// The board's HelloAck, after `configure()`.
    pub fn board_info(&self) -> Option<&HelloAck> {
        self.info.as_ref()
    }

    /// The last feedback accepted (raw counts, status bits).
    pub fn last_feedback(&self) -> Option<&Feedback> {
        self.last_feedback.as_ref()
    }

    fn send(&mut self, msg: &Message) -> Result<(), SerialError> {
        let n = protocol::encode_frame(msg, &mut self.tx)?;
        let bytes = self.tx.get(..n).unwrap_or(&[]);
        self.port
            .write_all(bytes)
            .map_err(|source| SerialError::Io {
                during: "sending a frame",
                source,
            })?;
        Ok(())
    }

    fn send_command(&mut self, mut cmd: Command) -> Result<u16, SerialError> {
        self.seq = self.seq.wrapping_add(1);
        cmd.seq = self.seq;
        // 0 would mean "board default"; above the protocol's maximum the board would
        // reject the frame: keep it in 1..=1000 ms.
        cmd.watchdog_ms = self.cfg.watchdog_ms.clamp(1, protocol::MAX_WATCHDOG_MS);
        self.last_cmd = cmd;
        self.send(&Message::Command(cmd))?;
        self.sent_at = Instant::now();
        self.stats.commands += 1;
        self.outstanding = Some(cmd.seq);
        Ok(cmd.seq)
    }

    /// Next decoded message, or `None` when `wait` is over. Bad frames are counted;
    /// those damaged on the way (COBS, CRC) are skipped, one with a right CRC but no
    /// valid content is returned as [`Malformed`] (the board sent it so).
    fn recv_until(
        &mut self,
        wait: &mut Wait,
    ) -> Result<Option<Result<Message, Malformed>>, SerialError> {
        loop {
            let Some(b) = self.rx.next_byte_in(&mut *self.port, wait)? else {
                return Ok(None);
            };
            let e = match self.acc.push(b) {
                None => continue,
                Some(Ok(raw)) => {
                    let view = protocol::FrameView::new_unchecked(raw);
                    match Message::parse(&view, self.slots) {
                        Ok(m) => return Ok(Some(Ok(m))),
                        Err(error) if view.check().is_ok() => {
                            self.stats.bad_frames += 1;
                            self.last_bad_frame = Some(error);
                            let head = match view.payload() {
                                [a, b, ..] => Some(u16::from_le_bytes([*a, *b])),
                                _ => None,
                            };
                            return Ok(Some(Err(Malformed {
                                ty: view.type_byte(),
                                seq: view.seq(),
                                head,
                                error,
                            })));
                        }
                        Err(e) => e,
                    }
                }
                Some(Err(e)) => e,
            };
            self.stats.bad_frames += 1;
            self.last_bad_frame = Some(e);
        }
    }

    /// Wait for the feedback of the outstanding command, re-sending it on timeout, but
    /// never later than `max_blind` after the last accepted feedback.
    fn await_feedback(&mut self) -> Result<Feedback, SerialError> {
        let attempts = self.cfg.retries.saturating_add(1);
        self.last_bad_frame = None;
        let start = Instant::now();
        let blind_deadline = self.last_fresh.unwrap_or(start) + self.cfg.max_blind;
        let mut made = 0;
        let mut cause = Lateness::Device {
            host_stalled: Duration::ZERO,
        };
        // attempts answered only by one feedback carrying the previous command's seq,
        // and when the latest came after its command
        let mut behind = Behind::default();
        for attempt in 0..attempts {
            let seq = match self.outstanding {
                Some(s) if attempt == 0 => s,
                _ => {
                    if Instant::now() >= blind_deadline {
                        return Err(behind
                            .error(made, self.seq)
                            .unwrap_or_else(|| self.blind_error(made)));
                    }
                    if attempt > 0 {
                        self.stats.resends += 1;
                    }
                    let c = self.last_cmd;
                    self.send_command(c)?
                }
            };
            made += 1;
            // the reply timeout counts from the command's sending (the host's own stalls
            // since then give the board a fresh window: crate::driver::wait); a resend's window
            // ends at the blind bound. The first window is whole: the command was the
            // loop's own (after a stall of the host it must still be answered, e.g. with
            // the board's watchdog state)
            let timeout = if attempt == 0 {
                self.cfg.reply_timeout
            } else {
                self.cfg
                    .reply_timeout
                    .min(blind_deadline.saturating_duration_since(self.sent_at))
            };
            let mut wait = Wait::new(self.sent_at, timeout);
            let mut answers = Answers::default();
            while let Some(m) = self.recv_until(&mut wait)? {
                match m {
                    Ok(Message::Feedback(f)) if f.seq == seq => {
                        self.outstanding = None;
                        self.stats.feedbacks += 1;
                        self.stats.board_rx_errors = f.rx_errors;
                        self.last_fresh = Some(Instant::now());
                        return Ok(f);
                    }
                    Ok(Message::Feedback(f)) if f.seq == seq.wrapping_sub(1) => {
                        self.stats.stale_frames += 1;
                        answers.previous += 1;
                        answers.after = Some(self.sent_at.elapsed());
                    }
                    Ok(_) => {
                        self.stats.stale_frames += 1;
                        answers.other += 1;
                    }
                    Err(_) => answers.other += 1,
                }
            }
            behind.add(&answers);
            cause = wait.verdict();
            if Instant::now() >= blind_deadline && attempt + 1 < attempts {
                return Err(behind
                    .error(made, self.seq)
                    .unwrap_or_else(|| self.blind_error(made)));
            }
        }
        if let Some(e) = behind.error(made, self.seq) {
            return Err(e);
        }
        Err(SerialError::Timeout {
            what: "feedback",
            seq: self.seq,
            timeout_us: self.cfg.reply_timeout.as_micros(),
            attempts,
            last_bad_frame: self.last_bad_frame,
            cause,
        })
    }

    fn blind_error(&self, attempts: u32) -> SerialError {
        let since = self.last_fresh.unwrap_or_else(Instant::now);
        SerialError::Blind {
            seq: self.seq,
            blind_us: since.elapsed().as_micros(),
            max_blind_ms: self.cfg.max_blind.as_secs_f64() * 1e3,
            attempts,
            last_bad_frame: self.last_bad_frame,
        }
    }

    fn check_status(&self, f: &Feedback) -> Result<(), SerialError> {
        if f.status & ST_FAULT_MASK != 0 {
            return Err(SerialError::Fault { status: f.status });
        }
        if f.status & ST_WATCHDOG_TRIPPED != 0 {
            return Err(SerialError::WatchdogTripped {
                watchdog_ms: self.cfg.watchdog_ms,
            });
        }
        Ok(())
    }

    fn make_sensors(&mut self, f: &Feedback) -> Result<Sensors<S>, SerialError> {
        let info = self
            .info
            .ok_or(SerialError::Lifecycle("read() before configure()"))?;
        let linear = self.linear;
        let scale = |i: usize| {
            let cpr = info.counts_per_rev.get(i).copied().unwrap_or(1).max(1);
            if linear.get(i).copied().unwrap_or(false) {
                1.0 / f64::from(cpr)
            } else {
                std::f64::consts::TAU / f64::from(cpr)
            }
        };
        // the feedback was decoded for the board's slots, which configure() checked hold
        // the shape's brakes
        let counts = f.counts;
        if counts.len() < S::BRAKES {
            return Err(SerialError::Lifecycle(
                "a feedback without an encoder count per brake (the board's count was checked)",
            ));
        }
        let count = |c: &PerBrake<i32>, i: usize| c.get(i).copied().unwrap_or(0);
        let q = S::Joint::from_fn(|i| (f64::from(count(&counts, i)) * scale(i)) as f32);
        if let Some((pts, pc)) = self.prev {
            // signed: a clock that ran backwards is a negative step, not a 71-minute one
            let dt_us = f.timestamp_us.wrapping_sub(pts) as i32;
            if dt_us == 0 {
                self.stale_ticks += 1;
                if self.stale_ticks >= self.cfg.max_stale_ticks {
                    return Err(SerialError::Stale {
                        timestamp_us: f.timestamp_us,
                        ticks: self.stale_ticks,
                    });
                }
            } else if dt_us < 0 {
                // no velocity from a negative interval; the decreasing timestamp is for
                // the plausibility check to reject
                self.stale_ticks = 0;
                self.time_us = self.time_us.saturating_sub(u64::from(dt_us.unsigned_abs()));
            } else {
                self.stale_ticks = 0;
                let dt = f64::from(dt_us) * 1e-6;
                self.qdot = S::Joint::from_fn(|i| {
                    let d = count(&counts, i).wrapping_sub(count(&pc, i));
                    (f64::from(d) * scale(i) / dt) as f32
                });
                self.time_us = self.time_us.saturating_add(u64::from(dt_us.unsigned_abs()));
            }
        }
        self.prev = Some((f.timestamp_us, counts));
        // the protocol's hand force is 2-D (x, y): a task vector of a 2-DOF shape only
        // (configure() refused a force-sensing board for any other)
        let hand_force = f.force.filter(|_| S::DOF == 2).map(|force| {
            S::Task::from_fn(|i| f32::from(force.get(i).copied().unwrap_or(0)) * 1e-2)
        });
        let hand_torque = f
            .torque
            .filter(|t| t.len() >= S::BRAKES)
            .map(|t| S::Joint::from_fn(|i| f32::from(t.get(i).copied().unwrap_or(0)) * 1e-3));
        self.last_feedback = Some(*f);
        Ok(Sensors {
            timestamp_us: self.time_us,
            q,
            qdot: self.qdot,
            hand_torque,
            hand_force,
        })
    }

    /// Send a release with FAULT_RESET: asks the board to clear latched faults whose
    /// condition is gone. Returns the status of its feedback.
    pub fn fault_reset(&mut self) -> Result<u16, SerialError> {
        self.send_command(Command {
            flags: CMD_FAULT_RESET,
            ..release_command(self.slots)
        })?;
        let f = self.await_feedback()?;
        self.last_cmd = release_command(self.slots);
        Ok(f.status)
    }
}

fn bad_ack_error(bad: Malformed) -> SerialError {
    SerialError::BadHelloAck {
        seq: bad.seq,
        version: bad.head,
        error: bad.error,
    }
}

/// What came during one attempt's wait other than the awaited feedback.
#[derive(Clone, Copy, Debug, Default)]
struct Answers {
    /// Feedbacks carrying the previous command's seq.
    previous: u32,
    /// When the last of them came after the command, from its sending.
    after: Option<Duration>,
    /// Any other frame.
    other: u32,
}

/// Over the attempts of one wait: how many were answered by exactly one feedback that
/// carried the previous command's seq and nothing else ([`SerialError::AnswersPreviousSeq`]
/// when all were).
#[derive(Clone, Copy, Debug, Default)]
struct Behind {
    attempts: u32,
    latest: Option<Duration>,
    spoiled: bool,
}

impl Behind {
    fn add(&mut self, a: &Answers) {
        if a.previous == 1 && a.other == 0 {
            self.attempts += 1;
            self.latest = a.after;
        } else {
            self.spoiled = true;
        }
    }

    /// The error when each of the `made` attempts (the last sent as `seq`) was answered
    /// so; `None` otherwise.
    fn error(&self, made: u32, seq: u16) -> Option<SerialError> {
        (!self.spoiled && made > 0 && self.attempts == made).then(|| {
            SerialError::AnswersPreviousSeq {
                seq,
                attempts: made,
                latest_us: self.latest.unwrap_or_default().as_micros(),
            }
        })
    }
}

/// A Command's `slots` torques (mN·m) of the per-brake `torque` (N·m): brake `i`'s in
/// slot `i`, converted and clamped with brake `i`'s limit (`limits_mnm`, the HelloAck's);
/// slots past the vector's brakes (a 1.0 board of one brake) are 0.
fn command_torques<J: Vector>(torque: J, limits_mnm: &PerBrake<u16>, slots: u8) -> PerBrake<i16> {
    let mut out = PerBrake::splat(0, usize::from(slots)).unwrap_or_default();
    for (i, slot) in out.iter_mut().enumerate().take(J::DIM) {
        let limit = limits_mnm.get(i).copied().unwrap_or(0);
        *slot = torque_to_mnm(torque.get(i), limit);
    }
    out
}

fn torque_to_mnm(t: f32, limit_mnm: u16) -> i16 {
    if !t.is_finite() {
        return 0;
    }
    let lim = f32::from(limit_mnm.min(i16::MAX as u16));
    (t * 1000.0).round().clamp(-lim, lim) as i16
}

impl<S: Shape> Device<S> for SerialDevice<S> {
    type Error = SerialError;

    fn configure(&mut self) -> Result<DeviceInfo, SerialError> {
        self.active = false;
        let _ = self.port.clear(serialport::ClearBuffer::Input);
        self.acc.clear();
        self.rx.clear();
        self.last_bad_frame = None;
        let mut ack = None;
        let mut bad_ack = None;
        let mut cause = Lateness::Device {
            host_stalled: Duration::ZERO,
        };
        'attempts: for _ in 0..self.cfg.handshake_attempts.max(1) {
            self.seq = self.seq.wrapping_add(1);
            let seq = self.seq;
            self.send(&Message::Hello(Hello {
                seq,
                host_version: PROTOCOL_VERSION,
            }))?;
            let mut wait = Wait::from_now(self.cfg.handshake_timeout);
            while let Some(m) = self.recv_until(&mut wait)? {
                match m {
                    Ok(Message::HelloAck(a)) if a.seq == seq => {
                        ack = Some(a);
                        break 'attempts;
                    }
                    // the board did answer a Hello, with a HelloAck that it cannot mean
                    Err(bad) if bad.ty == MessageType::HelloAck as u8 => {
                        if bad.seq == seq {
                            return Err(bad_ack_error(bad));
                        }
                        bad_ack = Some(bad);
                    }
                    Err(_) => {}
                    Ok(_) => self.stats.stale_frames += 1,
                }
            }
            cause = wait.verdict();
        }
        if let (None, Some(bad)) = (ack, bad_ack) {
            // an earlier Hello's answer, late: the board answers, wrongly
            return Err(bad_ack_error(bad));
        }
        let ack = ack.ok_or(SerialError::Timeout {
            what: "HelloAck",
            seq: self.seq,
            timeout_us: self.cfg.handshake_timeout.as_micros(),
            attempts: self.cfg.handshake_attempts.max(1),
            last_bad_frame: self.last_bad_frame,
            cause,
        })?;
        if !protocol::version_supported(ack.protocol_version) {
            return Err(SerialError::Incompatible(format!(
                "board speaks protocol {}, this host speaks {} and 1.0: update the board's firmware or hapbrake (docs/protocol.md)",
                version_text(ack.protocol_version),
                version_text(PROTOCOL_VERSION),
            )));
        }
        let host = shape_brakes::<S>();
        let n = S::BRAKES;
        if ack.brakes != host || ack.counts_per_rev.len() < n || ack.torque_limit_mnm.len() < n {
            return Err(SerialError::BrakeCount {
                board: ack.brakes,
                host,
                version: ack.protocol_version,
            });
        }
        let hand_force = ack.features & protocol::FEATURE_FORCE_SENSOR != 0;
        if hand_force && S::DOF != 2 {
            return Err(SerialError::ForceDims { dof: S::DOF });
        }
        // 1.0 frames have two slots per brake field whatever the count (docs/protocol.md)
        self.slots = if protocol::version_major(ack.protocol_version) == 1 {
            2
        } else {
            ack.brakes
        };
        if self.last_cmd.torque_mnm.len() != usize::from(self.slots) {
            // a 1.0 board of one brake: its frames have two slots
            self.last_cmd = release_command(self.slots);
        }
        self.info = Some(ack);
        self.outstanding = None;
        self.prev = None;
        self.last_fresh = None;
        let limits: [f32; MAX_BRAKES] = std::array::from_fn(|i| {
            ack.torque_limit_mnm
                .get(i)
                .map_or(0.0, |&t| f32::from(t) * 1e-3)
        });
        let (counts_per_rev, torque_limit) = DeviceInfo::per_brake(
            ack.counts_per_rev.get(..n).unwrap_or(&[]),
            limits.get(..n).unwrap_or(&[]),
        );
        Ok(DeviceInfo {
            protocol_version: ack.protocol_version,
            brakes: ack.brakes,
            counts_per_rev,
            torque_limit,
            sensors: SensorSet {
                hand_force,
                hand_torque: ack.features & protocol::FEATURE_TORQUE_SENSOR != 0,
            },
        })
    }

    fn activate(&mut self) -> Result<(), SerialError> {
        if self.info.is_none() {
            return Err(SerialError::Lifecycle("activate() before configure()"));
        }
        self.send_command(release_command(self.slots))?;
        let f = self.await_feedback()?;
        self.check_status(&f)?;
        self.prev = None;
        self.stale_ticks = 0;
        self.qdot = S::Joint::ZERO;
        self.make_sensors(&f)?;
        self.active = true;
        Ok(())
    }

    fn read(&mut self) -> Result<Sensors<S>, SerialError> {
        if self.info.is_none() {
            return Err(SerialError::Lifecycle("read() before configure()"));
        }
        let f = self.await_feedback()?;
        if self.active {
            self.check_status(&f)?;
        }
        self.make_sensors(&f)
    }

    fn write(&mut self, command: &BrakeCommand<S::Joint>) -> Result<(), SerialError> {
        let Some(info) = self.info else {
            return Err(SerialError::Lifecycle("write() before configure()"));
        };
        if !self.active && !command.is_release() {
            return Err(SerialError::Lifecycle(
                "write() of a braking command on an inactive device",
            ));
        }
        let enable = command.enable && self.active;
        let mut cmd = release_command(self.slots);
        if enable {
            cmd.flags = CMD_ENABLE;
            cmd.torque_mnm = command_torques(command.torque, &info.torque_limit_mnm, self.slots);
        }
        self.send_command(cmd)?;
        Ok(())
    }

    fn deactivate(&mut self) -> Result<(), SerialError> {
        self.active = false;
        if self.info.is_none() {
            // never configured: nothing was enabled by this host; a release on the wire
            // does no harm (best effort, nothing to confirm it against)
            let _ = self.send_command(release_command(self.slots));
            return Ok(());
        }
        // The release, and its confirmation from the board's own status: a feedback to
        // it with ENABLED clear. Re-sent like any command; a board that stays silent or
        // still says ENABLED is an error (the brake may still be engaged).
        let start = Instant::now();
        let attempts = self.cfg.retries.saturating_add(1);
        let mut status = None;
        for _ in 0..attempts {
            let seq = self.send_command(release_command(self.slots))?;
            let mut wait = Wait::from_now(self.cfg.reply_timeout);
            loop {
                match self.recv_until(&mut wait) {
                    // to the release, or to the command just before it: ENABLED clear
                    // there means off, and only the release followed (module docs)
                    Ok(Some(Ok(Message::Feedback(f))))
                        if (f.seq == seq || f.seq == seq.wrapping_sub(1))
                            && f.status & ST_ENABLED == 0 =>
                    {
                        self.outstanding = None;
                        return Ok(());
                    }
                    Ok(Some(Ok(Message::Feedback(f)))) if f.seq == seq => {
                        self.outstanding = None;
                        status = Some(f.status);
                        break;
                    }
                    Ok(Some(Ok(_))) => self.stats.stale_frames += 1,
                    Ok(Some(Err(_))) => {}
                    Ok(None) => break,
                    Err(e) => return Err(e),
                }
            }
        }
        Err(SerialError::ReleaseUnconfirmed {
            status,
            waited_us: start.elapsed().as_micros(),
            attempts,
            watchdog_ms: self.cfg.watchdog_ms,
        })
    }
}

#[cfg(test)]
mod tests;
