//! Shared harness of the CLI's integration tests (`fault_matrix`, `errors`): a bounded
//! `hapbrake` child (killed if the test fails first), the device emulator in a thread on
//! a pty, behind a [`Tap`] that can damage, delay or cut the link.
#![allow(dead_code)]

use hapbrake_cli::emulate::{
    serve, EmulateError, EmulatorOptions, EmulatorReport, Faults, Plant, Protocol, SimPlant,
};
use hapbrake_hw::serialport::{self, SerialPort, TTYPort};
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------------------
// Harness: one row at a time, temp files, a bounded child.

pub static SERIAL: Mutex<()> = Mutex::new(());

pub fn one_at_a_time() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

pub fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hapbrake-cli-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    let _ = std::fs::remove_file(&p);
    p
}

/// `hapbrake run` on `backend`, no real-time scheduling (the test machine is shared), a
/// JSON summary and a log. Missed deadlines are tolerated unless a row asks otherwise.
pub fn run_cmd(backend: &str, log: &Path, duration_s: f64) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hapbrake"));
    c.args(["run", "--backend", backend, "--no-rt", "--json"])
        .args(["--duration", &duration_s.to_string()])
        .arg("--log")
        .arg(log)
        .stdin(Stdio::null());
    c
}

/// A child that is killed if the test fails before it exits.
pub struct Bounded {
    pub child: Option<Child>,
    pub out: PathBuf,
    pub err: PathBuf,
}

impl Bounded {
    pub fn spawn(cmd: Command, name: &str) -> Bounded {
        Self::try_spawn(cmd, name).expect("spawn hapbrake")
    }

    /// Spawn, or the error (e.g. the binary cannot be executed as the requested user).
    pub fn try_spawn(mut cmd: Command, name: &str) -> io::Result<Bounded> {
        let out = tmp(&format!("{name}.stdout"));
        let err = tmp(&format!("{name}.stderr"));
        cmd.stdout(std::fs::File::create(&out)?)
            .stderr(std::fs::File::create(&err)?);
        let child = cmd.spawn()?;
        Ok(Bounded {
            child: Some(child),
            out,
            err,
        })
    }

    pub fn exited(&mut self) -> bool {
        self.child
            .as_mut()
            .is_none_or(|c| c.try_wait().ok().flatten().is_some())
    }

    pub fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, |c| c.id())
    }

    pub fn signal(&self, sig: &str) {
        let ok = Command::new("kill")
            .args([sig, &self.pid().to_string()])
            .status()
            .expect("kill")
            .success();
        assert!(ok, "kill {sig} failed");
    }

    /// Wait at most `limit`; on timeout kill the child and fail.
    pub fn wait(mut self, limit: Duration) -> Outcome {
        let t0 = Instant::now();
        let mut child = self.child.take().expect("child");
        let status = loop {
            if let Some(s) = child.try_wait().expect("try_wait") {
                break s;
            }
            if t0.elapsed() > limit {
                let _ = child.kill();
                let _ = child.wait();
                let stderr = std::fs::read_to_string(&self.err).unwrap_or_default();
                panic!("hapbrake did not exit within {limit:?}; killed. stderr:\n{stderr}");
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        let stdout = std::fs::read_to_string(&self.out).unwrap_or_default();
        let stderr = std::fs::read_to_string(&self.err).unwrap_or_default();
        let json = serde_json::from_str(stdout.trim()).unwrap_or(serde_json::Value::Null);
        Outcome {
            code: status.code(),
            json,
            stdout,
            stderr,
            wall: t0.elapsed(),
        }
    }
}

impl Drop for Bounded {
    fn drop(&mut self) {
        if let Some(c) = self.child.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

#[derive(Debug)]
pub struct Outcome {
    pub code: Option<i32>,
    pub json: serde_json::Value,
    pub stdout: String,
    pub stderr: String,
    pub wall: Duration,
}

impl Outcome {
    pub fn ticks(&self) -> u64 {
        self.json["ticks"].as_u64().unwrap_or(0)
    }

    /// The one error line (without the `hapbrake: error: ` prefix); fails unless there is
    /// exactly one and stderr has no panic, backtrace or Debug dump.
    pub fn error_line(&self) -> &str {
        let errors: Vec<&str> = self
            .stderr
            .lines()
            .filter_map(|l| l.strip_prefix("hapbrake: error: "))
            .collect();
        assert_eq!(
            errors.len(),
            1,
            "want one error line; stderr:\n{}",
            self.stderr
        );
        for bad in [
            "panicked",
            "backtrace",
            "RUST_BACKTRACE",
            " { ",
            "Custom {",
            "Os {",
        ] {
            assert!(
                !self.stderr.contains(bad),
                "stderr has `{bad}`:\n{}",
                self.stderr
            );
        }
        errors[0]
    }

    pub fn expect(&self, code: i32, reason: &str) {
        assert_eq!(
            self.code,
            Some(code),
            "exit code; stderr:\n{}\nstdout:\n{}",
            self.stderr,
            self.stdout
        );
        assert_eq!(self.json["exit_reason"], reason, "{}", self.json);
        assert_eq!(self.json["exit_code"], code, "{}", self.json);
    }
}

// ---------------------------------------------------------------------------------------
// The emulator in a thread, behind a tap that can damage the link.

/// What the tap does with one write of the emulator (one reply frame on the serial link,
/// one batch of lines on SLCAN).
pub enum Act {
    /// Send the (possibly edited) bytes.
    Pass,
    /// Send them after this delay.
    Delay(Duration),
    /// Cut the link: this and every later read and write fail.
    Cut,
}

pub type Tamper = Box<dyn FnMut(u64, &mut Vec<u8>) -> Act + Send>;

/// The emulator's side of the link, wrapped: every write goes through `tamper`.
pub struct Tap {
    pub inner: TTYPort,
    pub tamper: Tamper,
    pub writes: Arc<AtomicU64>,
    pub cut: bool,
}

pub fn cut_error() -> io::Error {
    io::Error::new(io::ErrorKind::BrokenPipe, "link cut by the test")
}

impl Read for Tap {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if self.cut {
            return Err(cut_error());
        }
        self.inner.read(buf)
    }
}

impl Write for Tap {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        if self.cut {
            return Err(cut_error());
        }
        let n = self.writes.fetch_add(1, Ordering::Relaxed) + 1;
        let mut bytes = buf.to_vec();
        match (self.tamper)(n, &mut bytes) {
            Act::Pass => {}
            Act::Delay(d) => std::thread::sleep(d),
            Act::Cut => {
                self.cut = true;
                return Err(cut_error());
            }
        }
        self.inner.write_all(&bytes)?;
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

macro_rules! delegate {
    ($($name:ident(&self $(, $a:ident: $t:ty)*) -> $r:ty;)* | $($mname:ident(&mut self $(, $ma:ident: $mt:ty)*) -> $mr:ty;)*) => {
        $(fn $name(&self $(, $a: $t)*) -> $r { self.inner.$name($($a),*) })*
        $(fn $mname(&mut self $(, $ma: $mt)*) -> $mr { self.inner.$mname($($ma),*) })*
    };
}

impl SerialPort for Tap {
    delegate! {
        name(&self) -> Option<String>;
        baud_rate(&self) -> serialport::Result<u32>;
        data_bits(&self) -> serialport::Result<serialport::DataBits>;
        flow_control(&self) -> serialport::Result<serialport::FlowControl>;
        parity(&self) -> serialport::Result<serialport::Parity>;
        stop_bits(&self) -> serialport::Result<serialport::StopBits>;
        timeout(&self) -> Duration;
        bytes_to_read(&self) -> serialport::Result<u32>;
        bytes_to_write(&self) -> serialport::Result<u32>;
        clear(&self, b: serialport::ClearBuffer) -> serialport::Result<()>;
        try_clone(&self) -> serialport::Result<Box<dyn SerialPort>>;
        set_break(&self) -> serialport::Result<()>;
        clear_break(&self) -> serialport::Result<()>;
        |
        set_baud_rate(&mut self, b: u32) -> serialport::Result<()>;
        set_data_bits(&mut self, d: serialport::DataBits) -> serialport::Result<()>;
        set_flow_control(&mut self, f: serialport::FlowControl) -> serialport::Result<()>;
        set_parity(&mut self, p: serialport::Parity) -> serialport::Result<()>;
        set_stop_bits(&mut self, s: serialport::StopBits) -> serialport::Result<()>;
        set_timeout(&mut self, t: Duration) -> serialport::Result<()>;
        write_request_to_send(&mut self, l: bool) -> serialport::Result<()>;
        write_data_terminal_ready(&mut self, l: bool) -> serialport::Result<()>;
        read_clear_to_send(&mut self) -> serialport::Result<bool>;
        read_data_set_ready(&mut self) -> serialport::Result<bool>;
        read_ring_indicator(&mut self) -> serialport::Result<bool>;
        read_carrier_detect(&mut self) -> serialport::Result<bool>;
    }
}

pub struct Emu {
    pub stop: Arc<AtomicBool>,
    pub handle: Option<JoinHandle<Result<EmulatorReport, EmulateError>>>,
    pub path: String,
    pub record: PathBuf,
    pub writes: Arc<AtomicU64>,
    pub _slave: TTYPort,
}

impl Emu {
    /// A lockstep emulator (one plant period per command).
    pub fn start(
        name: &str,
        protocol: Protocol,
        faults: Faults,
        plant: Box<dyn Plant>,
        tamper: Tamper,
    ) -> Emu {
        Self::start_with(name, protocol, faults, true, plant, tamper)
    }

    /// `lockstep: false`: the plant and the board's clock (and so its watchdog) follow
    /// the wall clock.
    pub fn start_with(
        name: &str,
        protocol: Protocol,
        faults: Faults,
        lockstep: bool,
        mut plant: Box<dyn Plant>,
        tamper: Tamper,
    ) -> Emu {
        // `pair()`'s descriptors are inherited by children: a `hapbrake` child would keep
        // the master open and never see the hang-up when the emulator's end closes.
        // Replace both by close-on-exec duplicates (the originals close here).
        let (master, slave) = {
            let (m, s) = TTYPort::pair().expect("pty pair");
            (
                m.try_clone_native().expect("dup master"),
                s.try_clone_native().expect("dup slave"),
            )
        };
        let path = slave.name().expect("pty name");
        let record = tmp(&format!("{name}.record.csv"));
        let opts = EmulatorOptions {
            protocol,
            faults,
            lockstep,
            record: Some(record.clone()),
            ..EmulatorOptions::default()
        };
        let writes = Arc::new(AtomicU64::new(0));
        let mut tap = Tap {
            inner: master,
            tamper,
            writes: writes.clone(),
            cut: false,
        };
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let handle = std::thread::spawn(move || serve(&mut tap, &opts, plant.as_mut(), &s));
        Emu {
            stop,
            handle: Some(handle),
            path,
            record,
            writes,
            _slave: slave,
        }
    }

    pub fn backend(&self, protocol: Protocol) -> String {
        match protocol {
            Protocol::Serial => format!("serial:{}", self.path),
            Protocol::Slcan => format!("slcan:{}", self.path),
        }
    }

    /// Stop the emulator thread; its report (or error, for a cut link).
    pub fn finish(mut self) -> Result<EmulatorReport, EmulateError> {
        self.stop.store(true, Ordering::Relaxed);
        self.handle
            .take()
            .expect("handle")
            .join()
            .expect("emulator thread")
    }
}

impl Drop for Emu {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The seq of a board Feedback frame (the seq of the command it answers), if `b` is one.
/// The host sends Hello (seq 1), activate's release (seq 2), then one command per tick:
/// tick k reads the feedback of seq k + 2.
pub fn feedback_seq(b: &[u8]) -> Option<u16> {
    match hapbrake_hw::protocol::decode_frame(b) {
        Ok(hapbrake_hw::protocol::Message::Feedback(f)) => Some(f.seq),
        _ => None,
    }
}

pub fn damage(b: &mut [u8]) {
    let i = b.len() / 2;
    b[i] ^= 0x5A;
    if b[i] == 0 {
        b[i] = 0x5A;
    }
}

pub fn pass() -> Tamper {
    Box::new(|_, _| Act::Pass)
}

/// The paper's device and wall, with a hand that starts 2 mm from the wall (contact, so
/// braking, within ≈0.1 s) and `edit` applied to the simulator's parameters.
pub fn sim_plant(edit: impl FnOnce(&mut hapbrake_sim::SimParams)) -> Box<dyn Plant> {
    let mut p = hapbrake_sim::SimParams::default();
    p.hand.start_gap_m = 0.002;
    p.hand.dwell_s = 0.05;
    edit(&mut p);
    let env = hapbrake_core::AnyEnvironment::Plane(hapbrake_core::PlaneWall::paper());
    let sim =
        hapbrake_sim::Simulator::new(hapbrake_sim::DeviceModel::paper(), p, &env, 0.001).unwrap();
    Box::new(SimPlant::new(sim))
}

/// A child process killed (and reaped) when dropped.
pub struct KillOnDrop(pub Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}
