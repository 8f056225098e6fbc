//! `hapbrake emulate --device FILE` (issue 19 item 6): a described device served as a
//! board of its m brakes, against a client on its pty written here from
//! docs/protocol.md with `hapbrake-hw`'s codec (not its host driver):
//!
//! - `a_described_device_is_a_board_of_its_brakes`: the knob (1 brake) and the spatial
//!   arm (3 brakes): the HelloAck's count, counts per unit, limits and torque feature
//!   from the file; 1 s of commands (1000), every one answered with its seq, the plant's
//!   clock one period per command; braked at the limit the counts stand still, released
//!   the hand moves them;
//! - `the_stdlib_board_client_drives_the_emulated_device`: the independent peer
//!   (firmware/board/tools/hil_brakes.py, Python stdlib) on the same two boards;
//! - `device_misuse_is_one_line_and_exit_2`: slcan, `--record`, `--period`, `--plant`;
//! - `run_refuses_a_board_of_another_count`: `hapbrake run` (2-DOF) against the 1- and
//!   3-brake boards exits 2 with the count line, before any braking.

use std::io::{Read, Write};
use std::time::{Duration, Instant};

use hapbrake_hw::protocol::{
    encode_frame, Accumulator, Command, FrameView, Hello, HelloAck, Message, CMD_ENABLE,
    FEATURE_TORQUE_SENSOR, MAX_WIRE_LEN,
};

use crate::support::{emulate_process, one_at_a_time, run_cmd, temp_dir, Bounded};

fn config(name: &str) -> String {
    format!("{}/../../configs/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// A board client on `path`: one request, one answer.
struct Client {
    port: Box<dyn hapbrake_hw::serialport::SerialPort>,
    acc: Accumulator,
    brakes: u8,
}

impl Client {
    fn open(path: &str) -> Client {
        Client {
            port: hapbrake_hw::serialport::new(path, 1_000_000)
                .timeout(Duration::from_millis(20))
                .open()
                .expect("open the emulator's pty"),
            acc: Accumulator::new(),
            brakes: 2,
        }
    }

    fn ask(&mut self, m: &Message) -> Message {
        let mut out = [0u8; MAX_WIRE_LEN];
        let n = encode_frame(m, &mut out).unwrap();
        self.port.write_all(&out[..n]).unwrap();
        let t0 = Instant::now();
        let mut rx = [0u8; 256];
        loop {
            assert!(t0.elapsed() < Duration::from_secs(2), "no answer to {m:?}");
            let k = match self.port.read(&mut rx) {
                Ok(k) => k,
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => continue,
                Err(e) => panic!("{e}"),
            };
            for &b in &rx[..k] {
                if let Some(Ok(raw)) = self.acc.push(b) {
                    return Message::parse(&FrameView::new_unchecked(raw), self.brakes)
                        .expect("a valid frame");
                }
            }
        }
    }
}

#[test]
fn a_described_device_is_a_board_of_its_brakes() {
    let _one = one_at_a_time();
    for (file, m) in [("knob.toml", 1usize), ("spatial.toml", 3)] {
        let path = config(file);
        let desc = hapbrake_config::load_device(std::path::Path::new(&path)).unwrap();
        assert_eq!(desc.brake.len(), m);
        let (_emu, pty) = emulate_process(&["--device", &path, "--no-rt"]);
        let mut c = Client::open(&pty);
        let ack: HelloAck = match c.ask(&Message::Hello(Hello::new(1))) {
            Message::HelloAck(a) => a,
            other => panic!("{file}: {other:?}"),
        };
        assert_eq!(usize::from(ack.brakes), m, "{file}");
        let cpu: Vec<u32> = desc.brake.iter().map(|b| b.counts_per_unit).collect();
        assert_eq!(ack.counts_per_rev.as_slice(), &cpu[..], "{file}");
        let lim: Vec<u16> = desc
            .brake
            .iter()
            .map(|b| (b.torque_limit * 1000.0).round() as u16)
            .collect();
        assert_eq!(ack.torque_limit_mnm.as_slice(), &lim[..], "{file}");
        assert_ne!(ack.features & FEATURE_TORQUE_SENSOR, 0, "{file}");
        c.brakes = ack.brakes;
        // 1 s: 0.5 s braked at each brake's limit, then 0.5 s released
        let mut counts: Vec<Vec<i32>> = Vec::new();
        let mut stamps: Vec<u32> = Vec::new();
        for k in 0..1000u16 {
            let braked = k < 500;
            let torque: Vec<i16> = lim
                .iter()
                .map(|&l| if braked { l as i16 } else { 0 })
                .collect();
            let seq = k + 2;
            let cmd = Message::Command(Command {
                seq,
                flags: CMD_ENABLE,
                watchdog_ms: 200,
                torque_mnm: hapbrake_hw::protocol::PerBrake::from_slice(&torque).unwrap(),
            });
            match c.ask(&cmd) {
                Message::Feedback(f) => {
                    assert_eq!(f.seq, seq, "{file}: every command answered with its seq");
                    assert_eq!(f.counts.len(), m, "{file}");
                    assert_eq!(
                        f.torque.map(|t| t.len()),
                        Some(m),
                        "{file}: the hand torques"
                    );
                    counts.push(f.counts.to_vec());
                    stamps.push(f.timestamp_us);
                }
                other => panic!("{file}: command {k}: {other:?}"),
            }
        }
        assert_eq!(counts.len(), 1000, "{file}");
        assert!(
            stamps.windows(2).all(|w| w[1].wrapping_sub(w[0]) == 1000),
            "{file}: one 1 ms plant step per command"
        );
        // the brakes' lag (≤ 30 ms) settled: braked at the limit the encoders stand still
        // (within one count: the spatial arm starts at q = 0, on a count's edge, where a
        // stuck shaft's round-off of 1e-17 rad reads −1 or 0)
        let held = &counts[100..500];
        for i in 0..m {
            let (lo, hi) = held.iter().fold((i32::MAX, i32::MIN), |(lo, hi), c| {
                (lo.min(c[i]), hi.max(c[i]))
            });
            assert!(
                hi - lo <= 1,
                "{file}: brake {i} moved while braked: counts {lo} … {hi}"
            );
        }
        // released, the hand (its reference kept moving) turns them
        let moved: i64 = (0..m)
            .map(|i| (i64::from(counts[999][i]) - i64::from(counts[499][i])).abs())
            .max()
            .unwrap();
        assert!(
            moved >= 10,
            "{file}: released, the counts moved by {moved}: {:?} → {:?}",
            counts[499],
            counts[999]
        );
        println!(
            "{file}: {m} brake(s), counts braked {:?}, released {:?} → {:?}",
            held[0], counts[499], counts[999]
        );
    }
}

#[test]
fn run_refuses_a_board_of_another_count() {
    let _one = one_at_a_time();
    for (file, m) in [("knob.toml", 1), ("spatial.toml", 3)] {
        let path = config(file);
        let (_emu, pty) = emulate_process(&["--device", &path, "--no-rt"]);
        let dir = temp_dir("emulate-device");
        let log = dir.path().join("log.csv");
        let o = Bounded::spawn(
            run_cmd(&format!("serial:{pty}"), &log, 1.0),
            "emulate-device",
        )
        .wait(Duration::from_secs(60));
        o.expect(2, "incompatible_device");
        assert!(
            o.error_line().contains(&format!(
                "the device does not match the configuration: the board has {m} brake(s) (its HelloAck, protocol 2.0), the host drives 2"
            )),
            "{file}: {}",
            o.error_line()
        );
        assert_eq!(o.ticks(), 0, "{file}");
    }
}

/// What `--device` cannot do is one line and exit 2: CANopen (two drives), `--record` of a
/// board of other than 2 brakes, `--plant` beside it, a period other than the simulator's.
#[test]
fn device_misuse_is_one_line_and_exit_2() {
    let knob = config("knob.toml");
    let spatial = config("spatial.toml");
    for (args, want) in [
        (
            vec!["--device", knob.as_str(), "--protocol", "slcan"],
            "--device with --protocol slcan: allowed the board protocol only",
        ),
        (
            vec!["--device", spatial.as_str(), "--record", "/dev/null"],
            "--record with a board of 3 brakes: allowed a board of 2 brakes",
        ),
        (
            vec!["--device", knob.as_str(), "--period", "0.002"],
            "--period 0.002 s: allowed 0.001 s with --device",
        ),
        (
            vec!["--device", knob.as_str(), "--plant", "integrator"],
            "cannot be used with",
        ),
    ] {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_hapbrake"))
            .arg("emulate")
            .args(&args)
            .args(["--pty", "--no-rt"])
            .stdin(std::process::Stdio::null())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        if !want.starts_with("cannot") {
            assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        }
    }
}

/// The independent peer: firmware/board/tools/hil_brakes.py (Python standard library
/// only, written from docs/protocol.md; the board HIL's client) with `--pty` against the
/// emulated knob (1 brake) and spatial arm (3): the HelloAck, 1 s of commands at 1 kHz
/// each answered, braked still, released every shaft moves, commands of another count
/// not answered and counted, the watchdog's WATCHDOG_TRIPPED, a 1.0 Hello answered 2.0,
/// and `hapbrake run` refusing the board (exit 2, the count line). Skips, saying so,
/// without python3.
#[test]
fn the_stdlib_board_client_drives_the_emulated_device() {
    let _one = one_at_a_time();
    if std::process::Command::new("python3")
        .arg("--version")
        .output()
        .is_err()
    {
        println!("skipped: no python3");
        return;
    }
    let tools = format!("{}/../../firmware/board/tools", env!("CARGO_MANIFEST_DIR"));
    for (file, m) in [("knob.toml", "1"), ("spatial.toml", "3")] {
        let path = config(file);
        let (_emu, pty) = emulate_process(&["--device", &path, "--no-rt"]);
        let o = std::process::Command::new("python3")
            .current_dir(&tools)
            .args([
                "hil_brakes.py",
                "--pty",
                &pty,
                "--brakes",
                m,
                "--seconds",
                "1",
            ])
            .args(["--hapbrake", env!("CARGO_BIN_EXE_hapbrake")])
            .stdin(std::process::Stdio::null())
            .output()
            .unwrap();
        let out = String::from_utf8_lossy(&o.stdout);
        println!("{out}");
        assert_eq!(
            o.status.code(),
            Some(0),
            "{file}: {out}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        // 9 checks: the 8 of the protocol (less the firmware-line halves) and the refusal
        let want = 9;
        assert!(
            out.contains(&format!("board HIL ({m} brakes): {want} passed, 0 failed")),
            "{file}: {out}"
        );
    }
}
