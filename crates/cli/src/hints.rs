//! What to do about an error: the second half of every one-line message a user meets.
//!
//! The drivers say *what* went wrong (`cannot open serial port /dev/ttyUSB0: Permission
//! denied`); the functions here add *what to do* (`add your user to the dialout group …`),
//! from the error's OS error code or kind, found anywhere in its `source()` chain. They are
//! pure functions of the error and never panic.
//!
//! - [`device_open`]: a backend that cannot be opened (wrong path, no permission, port in
//!   use, not a serial port, no such network interface, no SocketCAN in this kernel);
//! - [`device_fault`]: a device error during a run (timeout, disconnect, corrupt link,
//!   device fault, stale sensor), with what the driver saw on the link ([`LinkFacts`]):
//!   a board that did not answer the handshake is told apart from one that answers an
//!   earlier command (late, or its seq − 1 on every attempt: a firmware off-by-one the
//!   driver names) and from silence, because the remedies differ. A board that answered
//!   the handshake wrongly gets the driver's own line (what was wrong, which versions),
//!   no hint about the cable.
//!
//! The configuration's own suggestions ("did you mean") are hapbrake-config's
//! (`hapbrake_config::suggest`).

use std::error::Error;

/// What a driver counted on the link during a run, for the hint.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinkFacts {
    /// Valid frames that answered an earlier command than the one awaited (the serial
    /// driver's `stale_frames`: a board one command behind, or a late answer).
    pub stale_frames: u64,
}

/// A device that can say what it saw on its link ([`LinkFacts`]); the default is nothing.
pub trait Link {
    /// The facts.
    fn link_facts(&self) -> LinkFacts {
        LinkFacts::default()
    }
}

impl<S: hapbrake_core::shape::Shape> Link for hapbrake_hw::serial::SerialDevice<S> {
    fn link_facts(&self) -> LinkFacts {
        LinkFacts {
            stale_frames: self.stats().stale_frames,
        }
    }
}

impl<T: Link + ?Sized> Link for &mut T {
    fn link_facts(&self) -> LinkFacts {
        (**self).link_facts()
    }
}

impl<B: hapbrake_hw::can::CanBus, const N: usize> Link
    for hapbrake_hw::can::canopen::CanopenDevice<B, N>
{
}

impl Link for hapbrake_sim::SimDevice {}

impl<S: hapbrake_core::shape::Shape> Link for hapbrake_sim::plant_device::PlantDevice<S> {}

use nix::errno::Errno;

/// The OS error (as `nix`'s [`Errno`]) and the kind of the first I/O error in `e`'s chain
/// (serialport's errors count: their kind says `NotFound`, `PermissionDenied`, …).
fn io_cause(e: &(dyn Error + 'static)) -> (Option<Errno>, Option<std::io::ErrorKind>, String) {
    let mut cur: Option<&(dyn Error + 'static)> = Some(e);
    let mut text = String::new();
    while let Some(err) = cur {
        text.push_str(&err.to_string());
        text.push('\n');
        if let Some(io) = err.downcast_ref::<std::io::Error>() {
            return (
                io.raw_os_error().map(Errno::from_raw),
                Some(io.kind()),
                text,
            );
        }
        if let Some(sp) = err.downcast_ref::<hapbrake_hw::serialport::Error>() {
            let kind = match sp.kind() {
                hapbrake_hw::serialport::ErrorKind::Io(k) => Some(k),
                _ => None,
            };
            return (None, kind, text);
        }
        cur = err.source();
    }
    (None, None, text)
}

/// `; <what to do>` for a backend (`serial:PATH`, `slcan:PATH`, `can:IFACE`) that could
/// not be opened, or an empty string when there is nothing useful to add.
pub fn device_open(backend_kind: &str, target: &str, e: &(dyn Error + 'static)) -> String {
    use std::io::ErrorKind as K;
    let (errno, kind, text) = io_cause(e);
    let hint = if backend_kind == "can" {
        match errno {
            Some(Errno::ENODEV) => format!(
                "no network interface {target}: list them with `ip link`; for a virtual bus: `ip link add dev {target} type vcan && ip link set up {target}`"
            ),
            Some(Errno::EAFNOSUPPORT) => "this kernel has no SocketCAN (`modprobe can_raw`), or use an SLCAN adapter with --backend slcan:PATH".to_string(),
            Some(Errno::ENETDOWN) => format!(
                "interface {target} is down: `ip link set {target} up type can bitrate 1000000`"
            ),
            Some(Errno::EPERM | Errno::EACCES) => "no permission to open a CAN socket".to_string(),
            _ => String::new(),
        }
    } else if text.contains("exclusive lock")
        || text.contains("shared lock")
        || errno == Some(Errno::EBUSY)
        || text.contains("Device or resource busy")
    {
        format!("the port is in use by another program: close it (`fuser {target}` shows which)")
    } else if kind == Some(K::NotFound) || errno == Some(Errno::ENOENT) {
        "check the path and that the device is plugged in (`ls /dev/serial/by-id/`)".to_string()
    } else if kind == Some(K::PermissionDenied) || errno == Some(Errno::EACCES) {
        "add your user to the `dialout` group (`sudo usermod -aG dialout $USER`, then log in again) or give the device a udev rule".to_string()
    } else if errno == Some(Errno::ENOTTY)
        || text.contains("Not a typewriter")
        || text.contains("Inappropriate ioctl")
    {
        format!("{target} is not a serial port: check the path (`ls /dev/serial/by-id/`)")
    } else {
        String::new()
    };
    if hint.is_empty() {
        hint
    } else {
        format!("; {hint}")
    }
}

/// `; <what to do>` after a device error of category `kind` during a run on a backend of
/// kind `backend_kind` (`serial`, `can`, `slcan`, `sim`) on `target` (the path or the
/// interface), or an empty string. `text` is the error's message: the SocketCAN errors
/// that have their own remedy are recognised in it (the interface is down; no node
/// acknowledges the frames), as is the serial handshake; `link` is what the driver saw.
/// Each hint names a setting that affects what failed (issue 13: the handshake does not
/// depend on `serial.reply_timeout_ms`, so its hint does not name it).
pub fn device_fault(
    backend_kind: &str,
    target: &str,
    kind: hapbrake_core::ErrorKind,
    text: &str,
    link: LinkFacts,
) -> String {
    use hapbrake_core::ErrorKind as K;
    let can = backend_kind == "can" || backend_kind == "slcan";
    let serial = backend_kind == "serial";
    if serial && kind == K::Timeout && text.contains("HelloAck") {
        return "; the board did not answer the handshake: check the cable, the board's power \
                and that it runs at serial.baud_rate (`hapbrake probe --backend serial:PATH` \
                shows its answer)"
            .to_string();
    }
    if serial && kind == K::Protocol && text.contains("answers the wrong command") {
        return "; fix or update the board's firmware: a feedback must carry the seq of the command it answers (docs/protocol.md, Feedback)".to_string();
    }
    if serial && kind == K::Timeout && link.stale_frames > 0 {
        return format!(
            "; the board answers, but {} frame(s) came for an earlier command (an old seq): \
             it runs behind the commands — check its firmware against docs/protocol.md \
             (feedback echoes the command's seq), or raise serial.reply_timeout_ms if it is \
             only slow",
            link.stale_frames
        );
    }
    if backend_kind == "can" && text.contains("Network is down") {
        return format!(
            "; the interface is down: `ip link set {target} up type can bitrate 1000000`"
        );
    }
    if backend_kind == "can" && text.contains("No buffer space available") {
        return "; the bus does not take the frames (no node acknowledges): check the drives' power, the bus termination and the bit rate".to_string();
    }
    if can && text.contains("no node ") && text.contains(" answers") {
        return "; check canopen.nodes against the drives' node ids, and that they run at canopen.bitrate (`hapbrake probe` lists the nodes on the bus)".to_string();
    }
    if can && kind == K::Timeout && text.contains("SDO") {
        return "; the drive is there but slow to answer SDOs: raise canopen.sdo_timeout_ms"
            .to_string();
    }
    if can && kind == K::DeviceFault && text.contains("after NMT start") {
        return "; the drive did not start: check its state (`hapbrake probe`), or raise canopen.heartbeat_timeout_ms (the time it has to report Operational)".to_string();
    }
    let hint = match kind {
        K::Timeout if can => "check the bus wiring and termination, the drives' power and canopen.nodes, or raise canopen.pdo_timeout_ms",
        K::Incompatible if can => "the drive lacks or refuses an object the master uses: docs/canopen.md lists the [canopen] options that work around it (canopen.driveN.eds checks a drive's EDS before the run)",
        K::Timeout => "check the cable, the board's power and serial.baud_rate, or raise serial.reply_timeout_ms",
        K::Disconnected if can => "a drive went silent: check its power and the bus",
        K::Disconnected => "the device was unplugged or powered off: reconnect it and run again",
        K::Protocol => "the link corrupts data: check the cable, its shielding and the bit rate",
        K::DeviceFault => "remove the cause of the device's fault, then run again",
        K::Sensor => "check the encoder and its wiring",
        _ => "",
    };
    if hint.is_empty() || backend_kind == "sim" {
        String::new()
    } else {
        format!("; {hint}")
    }
}
