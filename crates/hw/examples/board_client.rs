//! A protocol-level test client for a brake board of any brake count (1 … 8), on hapbrake-hw's
//! codec (`wire::board`) over a serial port or pty: what `.ci/board.sh` runs against the
//! QEMU firmware built for 1 and 3 brakes, whose count the planar host's 1 kHz loop
//! (`SerialDevice`, two brakes) refuses (`SerialDevice::<Knob>` / `::<Spatial>` drive
//! them as devices).
//!
//! ```text
//! cargo run -p hapbrake-hw --example board_client -- /dev/pts/N --brakes 3 [--seconds 1]
//! ```
//!
//! Checks, one line each, then `board client: P passed, F failed` (exit 1 on a failure):
//! the HelloAck states protocol 2.0 and `--brakes`; commands of that many torques at
//! 1 kHz are each answered by a Feedback of that many counts (decoded for that count:
//! the codec refuses any other length); a command of one torque more is not answered and
//! counted in `rx_errors`; after 200 ms of silence the board's watchdog has tripped (an
//! ENABLE command is answered `WATCHDOG_TRIPPED`, not `ENABLED`).

use std::io::{Read, Write};
use std::time::{Duration, Instant};

use hapbrake_hw::wire::board::{
    encode_frame, Accumulator, Command, FrameView, Hello, Message, PerBrake, CMD_ENABLE,
    MAX_WIRE_LEN, PROTOCOL_VERSION, ST_ENABLED, ST_WATCHDOG_TRIPPED,
};

struct Client {
    port: Box<dyn serialport::SerialPort>,
    acc: Accumulator,
    brakes: u8,
    passed: u32,
    failed: u32,
}

impl Client {
    fn send(&mut self, m: &Message) {
        let mut out = [0u8; MAX_WIRE_LEN];
        let n = encode_frame(m, &mut out).expect("encodes");
        self.port.write_all(&out[..n]).expect("write");
    }

    /// The next valid message within `timeout` (frames that do not decode for this
    /// board's count are skipped and counted).
    fn recv(&mut self, timeout: Duration, bad: &mut u32) -> Option<Message> {
        let end = Instant::now() + timeout;
        let mut b = [0u8; 1];
        while Instant::now() < end {
            match self.port.read(&mut b) {
                Ok(1) => {
                    if let Some(r) = self.acc.push(b[0]) {
                        match r.and_then(|raw| {
                            Message::parse(&FrameView::new_unchecked(raw), self.brakes)
                        }) {
                            Ok(m) => return Some(m),
                            Err(_) => *bad += 1,
                        }
                    }
                }
                _ => continue,
            }
        }
        None
    }

    /// Send `m` and wait for the reply with its seq.
    fn transact(&mut self, m: &Message, timeout: Duration) -> Option<Message> {
        self.send(m);
        let end = Instant::now() + timeout;
        let mut bad = 0;
        while let Some(r) = self.recv(end.saturating_duration_since(Instant::now()), &mut bad) {
            if r.seq() == m.seq() {
                return Some(r);
            }
        }
        None
    }

    fn check(&mut self, name: &str, ok: bool, detail: String) {
        if ok {
            self.passed += 1;
        } else {
            self.failed += 1;
        }
        println!("{} {name}: {detail}", if ok { "ok  " } else { "FAIL" });
    }
}

fn command(seq: u16, flags: u8, watchdog_ms: u16, torque: PerBrake<i16>) -> Message {
    Message::Command(Command {
        seq,
        flags,
        watchdog_ms,
        torque_mnm: torque,
    })
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: board_client PORT --brakes N [--seconds S]";
    let path = args.get(1).expect(usage).clone();
    let opt = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .map(|v| v.parse::<f64>().expect(usage))
    };
    let n = opt("--brakes").expect(usage) as usize;
    let seconds = opt("--seconds").unwrap_or(1.0);
    let zeros = PerBrake::splat(0i16, n).expect("--brakes is 1 … 8");
    let port = serialport::new(&path, 1_000_000)
        .timeout(Duration::from_millis(2))
        .open()
        .expect("open the port");
    let mut c = Client {
        port,
        acc: Accumulator::new(),
        brakes: n as u8,
        passed: 0,
        failed: 0,
    };
    let _ = c.port.clear(serialport::ClearBuffer::Input);

    // handshake
    let ack = c.transact(&Message::Hello(Hello::new(1)), Duration::from_millis(500));
    let ok = matches!(ack, Some(Message::HelloAck(a))
        if a.protocol_version == PROTOCOL_VERSION && usize::from(a.brakes) == n
            && a.counts_per_rev.len() == n);
    c.check(
        &format!("HelloAck of protocol 2.0 stating {n} brake(s)"),
        ok,
        format!("{ack:?}"),
    );
    let limit = match ack {
        Some(Message::HelloAck(a)) => a.torque_limit_mnm.map(|t| t as i16),
        _ => zeros,
    };

    // 1 kHz of commands
    let (mut answered, mut sent, mut bad, mut shape) = (0u32, 0u32, 0u32, true);
    let mut rtt = Vec::new();
    let start = Instant::now();
    let mut seq = 10u16;
    while start.elapsed().as_secs_f64() < seconds {
        let due = start + Duration::from_micros(u64::from(sent) * 1000);
        while Instant::now() < due {}
        let t0 = Instant::now();
        c.send(&command(seq, CMD_ENABLE, 1000, limit));
        sent += 1;
        let end = t0 + Duration::from_millis(200);
        while let Some(m) = c.recv(end.saturating_duration_since(Instant::now()), &mut bad) {
            if let Message::Feedback(f) = m {
                if f.seq == seq {
                    answered += 1;
                    shape &= f.counts.len() == n && f.status & ST_ENABLED != 0;
                    rtt.push(t0.elapsed().as_secs_f64() * 1e3);
                    break;
                }
            }
        }
        seq = seq.wrapping_add(1);
    }
    rtt.sort_by(f64::total_cmp);
    let p50 = rtt.get(rtt.len() / 2).copied().unwrap_or(f64::NAN);
    c.check(
        &format!("commands of {n} torques at 1 kHz, each answered by a feedback of {n} counts"),
        answered == sent && shape && bad == 0 && sent > 0,
        format!("{answered}/{sent} answered, {bad} undecodable, round trip p50 {p50:.2} ms"),
    );

    // another count
    let before = match c.transact(&command(seq, 0, 1000, zeros), Duration::from_millis(500)) {
        Some(Message::Feedback(f)) => Some(f.rx_errors),
        _ => None,
    };
    seq = seq.wrapping_add(1);
    let more = PerBrake::splat(100i16, n + 1).unwrap_or(zeros);
    let answer = c.transact(
        &command(seq, CMD_ENABLE, 1000, more),
        Duration::from_millis(200),
    );
    seq = seq.wrapping_add(1);
    let after = match c.transact(&command(seq, 0, 1000, zeros), Duration::from_millis(500)) {
        Some(Message::Feedback(f)) => Some(f.rx_errors),
        _ => None,
    };
    seq = seq.wrapping_add(1);
    c.check(
        &format!(
            "a command of {} torques is not answered, counted once",
            n + 1
        ),
        answer.is_none() && before.is_some() && after == before.map(|b| b.wrapping_add(1)),
        format!("rx_errors {before:?} -> {after:?}"),
    );

    // the watchdog
    c.send(&command(seq, CMD_ENABLE, 50, limit));
    seq = seq.wrapping_add(1);
    std::thread::sleep(Duration::from_millis(200));
    let _ = c.port.clear(serialport::ClearBuffer::Input);
    c.acc.clear();
    let r = c.transact(
        &command(seq, CMD_ENABLE, 50, limit),
        Duration::from_millis(500),
    );
    let st = match r {
        Some(Message::Feedback(f)) => Some(f.status),
        _ => None,
    };
    c.check(
        "after 200 ms of silence the watchdog has released: WATCHDOG_TRIPPED, not ENABLED",
        st.is_some_and(|s| s & ST_WATCHDOG_TRIPPED != 0 && s & ST_ENABLED == 0),
        format!("status {st:?}"),
    );
    // leave it released and re-armed
    let _ = c.transact(
        &command(seq.wrapping_add(1), 0, 0, zeros),
        Duration::from_millis(500),
    );

    println!("board client: {} passed, {} failed", c.passed, c.failed);
    std::process::exit(i32::from(c.failed > 0));
}
