//! Which device a run drives, in one place: the backends' names, `sim`, `serial:PATH`,
//! `can:IFACE` and `slcan:PATH` (the `--backend` syntax of `hapbrake run` and `hapbrake
//! probe`), parsed and printed ([`Backend`]); checked against the configuration before
//! anything is opened ([`check`]: the blind bound, the loop rate against the board's
//! watchdog or the drives' consumer of the host heartbeat); and opened ([`open_sim`],
//! [`open_serial`], [`open_socketcan`], [`open_slcan`]), a refusal explained with a hint
//! (exit 3). Each opener returns its own device type, so that the loop is monomorphised
//! for it (`run::drive` is generic over `D: Device`).

use std::fmt;
use std::str::FromStr;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use hapbrake_config::{ConfigError, Setup};
use hapbrake_hw::serial::{SerialConfig, SerialDevice};

use crate::{CliError, ExitCode};

/// A device backend.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Backend {
    /// The simulated arm (`hapbrake-sim`), advanced one period per tick.
    Sim,
    /// The board protocol over a serial port.
    Serial(String),
    /// CANopen CiA 402 drives on a SocketCAN interface.
    Can(String),
    /// CANopen CiA 402 drives behind an SLCAN (Lawicel) serial adapter.
    Slcan(String),
}

impl Backend {
    /// `sim`, `serial`, `can` or `slcan`.
    pub fn kind(&self) -> &'static str {
        match self {
            Backend::Sim => "sim",
            Backend::Serial(_) => "serial",
            Backend::Can(_) => "can",
            Backend::Slcan(_) => "slcan",
        }
    }

    /// The port or interface (empty for `sim`).
    pub fn target(&self) -> &str {
        match self {
            Backend::Serial(t) | Backend::Can(t) | Backend::Slcan(t) => t,
            Backend::Sim => "",
        }
    }
}

impl fmt::Display for Backend {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Backend::Sim => f.write_str("sim"),
            other => write!(f, "{}:{}", other.kind(), other.target()),
        }
    }
}

impl FromStr for Backend {
    type Err = String;

    /// `sim`, `serial:PATH`, `can:IFACE` or `slcan:PATH`; the error says which forms exist.
    fn from_str(s: &str) -> Result<Backend, String> {
        let bad =
            || format!("invalid backend `{s}`: expected sim, serial:PATH, can:IFACE or slcan:PATH");
        if s == "sim" {
            return Ok(Backend::Sim);
        }
        let (kind, arg) = s.split_once(':').ok_or_else(bad)?;
        if arg.is_empty() {
            return Err(bad());
        }
        match kind {
            "serial" => Ok(Backend::Serial(arg.to_string())),
            "can" => Ok(Backend::Can(arg.to_string())),
            "slcan" => Ok(Backend::Slcan(arg.to_string())),
            _ => Err(bad()),
        }
    }
}

/// Parse `--backend` ([`Backend`]'s `FromStr`).
pub fn parse(s: &str) -> Result<Backend, String> {
    s.parse()
}

/// The checks between `backend`'s settings in `setup` and the loop period (issue 13: the
/// blind bound, the loop rate against the board's watchdog or the drives' consumer of the
/// host heartbeat): run before `backend` is opened; the error names the key to change
/// and where it was set.
pub fn check(setup: &Setup, backend: &Backend) -> Result<(), ConfigError> {
    let period = Duration::from_secs_f64(setup.period_s());
    let r = match backend {
        Backend::Sim => Ok(()),
        Backend::Serial(_) => setup.serial.check_timing(period),
        Backend::Can(_) | Backend::Slcan(_) => {
            hapbrake_hw::can::canopen::timing::check_timing(&setup.canopen, period)
        }
    };
    r.map_err(|e| hapbrake_config::blame::invalid(&setup.layers, e))
}

/// A refusal to open `kind:target`, with what to do about it (exit 3).
pub(crate) fn open_error(
    kind: &str,
    target: &str,
    e: &(dyn std::error::Error + 'static),
) -> CliError {
    let hint = crate::hints::device_open(kind, target, e);
    CliError::new(ExitCode::Device, format!("{kind}:{target}: {e}{hint}"))
}

/// The simulated device of `setup` (`--backend sim`: its device, `[sim]` and environment,
/// advanced by the controller's period, [`hapbrake_sim::Simulator::for_controller`], as
/// `hapbrake sim`'s scenarios build it — the same experiment), and the duration of its
/// hand's whole path, s (10 s when the hand has no end). A `[sim]` the simulator refuses
/// is a usage error naming the configuration.
pub fn open_sim(setup: &Setup) -> Result<(hapbrake_sim::SimDevice, f64), CliError> {
    let sim = hapbrake_sim::Simulator::for_controller(
        setup.device,
        setup.sim.clone(),
        &setup.environment,
        &setup.controller,
    )
    .map_err(|e| {
        CliError::new(
            ExitCode::Usage,
            format!("{}: [sim]: {e}", setup.layers.base()),
        )
    })?;
    let default_duration = sim
        .hand()
        .map(|h| h.t_end)
        .filter(|t| t.is_finite())
        .unwrap_or(10.0);
    Ok((hapbrake_sim::SimDevice::new(sim), default_duration))
}

/// The board at `path` with `config` (`[serial]`), its diagnostics printed as warnings.
pub fn open_serial(path: &str, config: SerialConfig) -> Result<SerialDevice, CliError> {
    let dev = SerialDevice::open(path, config).map_err(|e| open_error("serial", path, &e))?;
    for d in dev.diagnostics() {
        eprintln!("hapbrake: warning: serial:{path}: {d}");
    }
    Ok(dev)
}

/// The SocketCAN interface `iface`.
#[cfg(target_os = "linux")]
pub fn open_socketcan(iface: &str) -> Result<hapbrake_hw::can::socketcan::SocketCanBus, CliError> {
    hapbrake_hw::can::socketcan::SocketCanBus::open(iface).map_err(|e| open_error("can", iface, &e))
}

/// The SLCAN adapter at `path`, at `bitrate` bit/s; `adapter_timeout` bounds each of the
/// adapter's answers (`None`: the driver's default); `interrupt` is the flag its waits
/// check.
pub fn open_slcan(
    path: &str,
    bitrate: u32,
    adapter_timeout: Option<Duration>,
    interrupt: Option<Arc<AtomicBool>>,
) -> Result<hapbrake_hw::can::slcan::SlcanBus, CliError> {
    use hapbrake_hw::can::slcan::SlcanBus;
    let mut bus = match adapter_timeout {
        Some(t) => SlcanBus::open_with_timeout(path, bitrate, t),
        None => SlcanBus::open(path, bitrate),
    }
    .map_err(|e| open_error("slcan", path, &e))?;
    if interrupt.is_some() {
        bus.set_interrupt(interrupt);
    }
    Ok(bus)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backends_parse_and_print() {
        for (text, b) in [
            ("sim", Backend::Sim),
            (
                "serial:/dev/ttyACM0",
                Backend::Serial("/dev/ttyACM0".into()),
            ),
            ("can:can0", Backend::Can("can0".into())),
            ("slcan:/dev/ttyUSB0", Backend::Slcan("/dev/ttyUSB0".into())),
        ] {
            assert_eq!(text.parse::<Backend>(), Ok(b.clone()));
            assert_eq!(b.to_string(), text);
        }
        for bad in ["", "serial", "serial:", "usb:x", "simulator"] {
            let e = bad.parse::<Backend>().unwrap_err();
            assert!(e.contains("serial:PATH"), "{bad}: {e}");
        }
    }
}
