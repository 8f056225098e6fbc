//! The emulated SLCAN adapter against the LAWICEL CAN232 manual (version 3, February
//! 2010, "ASCII Command Set"; the CANUSB manual's set is the same), over a real pty,
//! through the whole server: what `hapbrake emulate --protocol slcan` answers on the wire.
//!
//! Every command answers `CR` (OK) or `BELL` (0x07, error); each test names the command
//! and the manual's rule it checks.

use std::io::{Read, Write};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use hapbrake_hw::serialport::{SerialPort, TTYPort};

use super::*;
use crate::fault_injector::Faults;
use crate::plant::IntegratorPlant;
use crate::server::pty_pair;

const BELL: u8 = 0x07;

struct Adapter {
    host: TTYPort,
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<Result<EmulatorReport, EmulateError>>>,
    _slave_keep: Option<TTYPort>,
}

impl Adapter {
    fn start() -> Adapter {
        let (mut master, host) = pty_pair().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let handle = std::thread::spawn(move || {
            let mut plant = IntegratorPlant::default();
            let opts = EmulatorOptions {
                protocol: Protocol::Slcan,
                ..EmulatorOptions::default()
            };
            let mut link = FaultInjector::new(&mut master, Faults::default(), Protocol::Slcan)?;
            serve(&mut link, &opts, &mut plant, &s)
        });
        Adapter {
            host,
            stop,
            handle: Some(handle),
            _slave_keep: None,
        }
    }

    /// Send `line` + CR and return what comes back within 200 ms, or until `until` is
    /// seen at the end of what came.
    fn say(&mut self, line: &str, until: &[u8]) -> Vec<u8> {
        self.host.write_all(line.as_bytes()).unwrap();
        self.host.write_all(b"\r").unwrap();
        self.read_until(until, Duration::from_millis(500))
    }

    fn read_until(&mut self, until: &[u8], wait: Duration) -> Vec<u8> {
        let deadline = Instant::now() + wait;
        let mut got = Vec::new();
        let mut buf = [0u8; 256];
        while Instant::now() < deadline {
            self.host.set_timeout(Duration::from_millis(20)).unwrap();
            if let Ok(n) = self.host.read(&mut buf) {
                got.extend_from_slice(&buf[..n]);
            }
            if !until.is_empty() && got.ends_with(until) {
                break;
            }
        }
        got
    }

    fn finish(mut self) -> EmulatorReport {
        self.stop.store(true, Ordering::Relaxed);
        self.handle.take().unwrap().join().unwrap().unwrap()
    }
}

#[test]
fn c_on_a_closed_channel_is_bell() {
    // "C[CR] Close the CAN channel. This command is only active if the CAN channel is
    // open." — otherwise: BELL
    let mut a = Adapter::start();
    assert_eq!(a.say("C", &[BELL]), [BELL]);
    let r = a.finish();
    assert_eq!(r.adapter_errors, 1);
}

#[test]
fn v_n_and_f_are_answered() {
    // "V[CR] Get Version number of both CAN232 hardware and software. This command is
    // always active." → Vhhss[CR]; "N[CR] Get Serial number … always active" → Nxxxx[CR];
    // "F[CR] Read Status Flags. This command is only active if the CAN channel is open."
    // → Fxx[CR], BELL while closed
    let mut a = Adapter::start();
    let v = a.say("V", b"\r");
    assert!(
        v.len() == 6 && v[0] == b'V' && v[1..5].iter().all(u8::is_ascii_hexdigit),
        "{v:?}"
    );
    let n = a.say("N", b"\r");
    assert!(n.len() == 6 && n[0] == b'N', "{n:?}");
    assert_eq!(a.say("F", &[BELL]), [BELL], "F while closed");
    assert_eq!(a.say("S8", b"\r"), b"\r");
    assert!(a.say("O", b"\r").starts_with(b"\r"));
    let f = a.say("F", b"\r");
    assert_eq!(&f[..1], b"F");
    assert!(f.ends_with(b"\r") && f.len() >= 4, "{f:?}");
    a.finish();
}

#[test]
fn zn_is_accepted_only_while_closed_and_stamps_received_frames() {
    // "Zn[CR] Sets Time Stamp ON/OFF for received frames only. … This command is only
    // active if the CAN channel is closed." → CR while closed, BELL while open; with Z1
    // every received frame carries 4 hex digits of milliseconds (0–EA5F) before its CR
    let mut a = Adapter::start();
    assert_eq!(a.say("Z0", b"\r"), b"\r", "Z0 on a closed channel");
    assert_eq!(a.say("Z1", b"\r"), b"\r");
    assert_eq!(a.say("S8", b"\r"), b"\r");
    // the first O boots the drives: their boot-up heartbeats (0x701, 0x702), stamped
    let got = a.say("O", b"t70210000\r");
    let text = String::from_utf8_lossy(&got).into_owned();
    let lines: Vec<&str> = text.split('\r').filter(|l| !l.is_empty()).collect();
    assert!(
        lines
            .iter()
            .any(|l| l.starts_with("t7011") && l.len() == 4 + 1 + 2 + 4),
        "{text:?}"
    );
    for l in &lines {
        let stamp = &l[l.len() - 4..];
        let ms = u16::from_str_radix(stamp, 16).unwrap();
        assert!(ms < 60_000, "{l}");
    }
    assert_eq!(a.say("Z0", &[BELL]), [BELL], "Z while open");
    a.finish();
}

#[test]
fn a_second_o_is_bell_and_s_while_open_is_bell() {
    // "O[CR] Open the CAN channel … only active if the CAN channel is closed and has been
    // set up prior with either the S or s command" — so O before S, and O again, are BELL;
    // "Sn[CR] … only active if the CAN channel is closed"
    let mut a = Adapter::start();
    assert_eq!(a.say("O", &[BELL]), [BELL], "O without a bit rate");
    assert_eq!(a.say("S9", &[BELL]), [BELL], "n is 0–8");
    assert_eq!(a.say("S8", b"\r"), b"\r");
    assert!(a.say("O", b"\r").starts_with(b"\r"));
    // the drives' boot-up frames may follow the CR: read them off
    a.read_until(b"", Duration::from_millis(100));
    assert_eq!(a.say("O", &[BELL]), [BELL], "second O");
    assert_eq!(a.say("S6", &[BELL]), [BELL], "S while open");
    assert_eq!(a.say("C", b"\r"), b"\r", "C while open");
    assert_eq!(a.say("C", &[BELL]), [BELL], "C again");
    let r = a.finish();
    assert_eq!(r.adapter_errors, 5);
}

#[test]
fn a_transmitted_frame_is_acknowledged_with_z_and_only_while_open() {
    // "tiiildd..[CR] Transmit a standard (11bit) CAN frame. This command is only active if
    // the CAN channel is open." Returns "z[CR] for OK or BELL for ERROR" (auto poll, as on
    // the CANUSB); "Tiiiiiiiildd..[CR]" (29 bit) returns "Z[CR]"
    let mut a = Adapter::start();
    assert_eq!(a.say("t0000", &[BELL]), [BELL], "closed");
    a.say("S8", b"\r");
    a.say("O", b"\r");
    a.read_until(b"", Duration::from_millis(100));
    // an SDO upload of 0x1000 from node 1: z, then the drive's answer
    let got = a.say("t60184000100000000000", b"\r");
    let text = String::from_utf8_lossy(&got).into_owned();
    assert!(text.starts_with("z\r"), "{text:?}");
    assert!(
        text.contains("t58184300100092010200"),
        "the drive answers 0x1000 = 0x00020192: {text:?}"
    );
    assert_eq!(a.say("T000001230", b"\r"), b"Z\r");
    assert_eq!(a.say("t12", &[BELL]), [BELL], "a malformed frame");
    a.finish();
}

#[test]
fn received_frames_stop_after_c() {
    // while closed the adapter is off the bus: no frame reaches the host
    let mut a = Adapter::start();
    a.say("S8", b"\r");
    a.say("O", b"\r");
    a.read_until(b"", Duration::from_millis(100));
    assert_eq!(a.say("C", b"\r"), b"\r");
    // an SDO request now: BELL, no answer
    let got = a.say("t60184000100000000000", &[BELL]);
    assert_eq!(got, [BELL]);
    assert!(a.read_until(b"", Duration::from_millis(100)).is_empty());
    a.finish();
}
