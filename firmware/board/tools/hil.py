#!/usr/bin/env python3
"""Hardware-in-the-loop test of the brake-board firmware under QEMU (Python stdlib only).

Starts ``qemu-system-arm -M mps2-an386`` with the board firmware (UART0 on a pty, the
firmware's report on UART1 into a file) and checks, against docs/protocol.md:

1. ``hapbrake run --backend serial:PTY --duration 3 --json``: the handshake reports the
   board's info (as the firmware's own report states it), 3000 ticks, completed, and
   the board saw no bad frame;
2. SIGKILL of a running ``hapbrake run``: the firmware's watchdog releases the brakes
   (enable low, set-points zero) within ``watchdog_ms`` + one tick of its own clock (its
   report's ``W`` line), the latched trip is visible over the wire (an ENABLE command is
   answered with WATCHDOG_TRIPPED and not applied) and the next Hello clears it (its
   report's ``H ... cleared_watchdog=1``);
3. fault injection from the host side: a corrupt frame, a burst of garbage, a wrong
   protocol version, bad Hello magic, an unknown type, reserved flag bits, a too-long
   watchdog, idle fill, a board-to-host frame, an over-limit torque — each gets exactly
   the answer the protocol promises (no answer and one more ``rx_errors``, or the
   documented reply);
4. the board clock against the host's monotonic clock over ~2 s of 1 kHz commands.

The wire format here is written from docs/protocol.md independently of the Rust codec:
COBS by hand, CRC-16/CCITT-FALSE from Python's ``binascii.crc_hqx`` (init 0xFFFF); the
link, QEMU and the report are boardlink.py's, shared with hil_brakes.py.

``--icount`` instead runs the firmware under ``-icount shift=0`` (one instruction per ns
of virtual time) and reports the instructions of one Command -> Feedback.

Prints one line per check and ``board HIL: N passed, M failed``; exits 1 on a failure.
"""

import argparse
import json
import os
import random
import re
import signal
import struct
import subprocess
import sys
import time

from boardlink import (HOST_SETTINGS, Firmware, Link, cobs_decode, crc16, fields, raw_frame,
                       ready, wire)

PROTOCOL_VERSION = 0x0200  # 2.0; a two-brake board's frames are 1.0's
T_HELLO, T_COMMAND, T_HELLO_ACK, T_FEEDBACK = 0x01, 0x02, 0x81, 0x82
ENABLE, FAULT_RESET = 0x01, 0x02
ST_ENABLED, ST_WATCHDOG, ST_CLAMPED = 1 << 0, 1 << 1, 1 << 8
ST_FORCE, ST_TORQUE = 1 << 6, 1 << 7

RESULTS = []


def check(name, ok, detail=""):
    RESULTS.append(bool(ok))
    print(f"{'ok  ' if ok else 'FAIL'} {name}{': ' + detail if detail else ''}", flush=True)
    return ok


# ---- wire format (docs/protocol.md) -------------------------------------------------------


def hello(seq, version=PROTOCOL_VERSION, magic=b"HB"):
    return wire(raw_frame(T_HELLO, seq, magic + struct.pack("<H", version)))


def command(seq, flags=0, watchdog_ms=0, t1=0, t2=0):
    return wire(raw_frame(T_COMMAND, seq, struct.pack("<BHhh", flags, watchdog_ms, t1, t2)))


def parse(raw):
    """Decode a raw frame into (type, seq, fields) or raise ValueError."""
    if len(raw) < 5:
        raise ValueError("short")
    if crc16(raw[:-2]) != struct.unpack("<H", raw[-2:])[0]:
        raise ValueError("crc")
    ty, seq = raw[0], struct.unpack("<H", raw[1:3])[0]
    p = raw[3:-2]
    if ty == T_HELLO_ACK:
        if len(p) != 22:
            raise ValueError("HelloAck length")
        f = struct.unpack("<HBBIIHHHHH", p)
        keys = ("protocol_version", "brakes", "features", "cpr1", "cpr2", "limit1", "limit2",
                "gain1", "gain2", "default_watchdog_ms")
        return ty, seq, dict(zip(keys, f))
    if ty == T_FEEDBACK:
        if len(p) < 15:
            raise ValueError("Feedback length")
        ts, c1, c2, status, rx_errors = struct.unpack("<IiiHB", p[:15])
        n = 15 + (4 if status & ST_FORCE else 0) + (4 if status & ST_TORQUE else 0)
        if len(p) != n:
            raise ValueError("Feedback length for status")
        extra = struct.unpack("<" + "h" * ((n - 15) // 2), p[15:])
        return ty, seq, dict(timestamp_us=ts, counts=(c1, c2), status=status,
                             rx_errors=rx_errors, extra=extra)
    raise ValueError(f"unexpected type 0x{ty:02x}")



# ---- the checks --------------------------------------------------------------------------


def run_host(args, fw, extra, duration):
    cmd = [args.hapbrake, "run", "--backend", f"serial:{fw.pty}", "--duration", str(duration),
           "--json"] + HOST_SETTINGS + extra
    return cmd


WATCHDOG_MS = 100


def check_run(args, fw, info):
    n_before = len(fw.lines())
    t0 = time.monotonic()
    p = subprocess.run(run_host(args, fw, [], 3), capture_output=True, text=True, timeout=120)
    wall = time.monotonic() - t0
    try:
        s = json.loads(p.stdout)
    except json.JSONDecodeError:
        check("hapbrake run --json printed a summary", False, p.stderr.strip()[-400:])
        return
    dev = s.get("device") or {}
    want = dict(protocol_version=PROTOCOL_VERSION, brakes=2,
                counts_per_rev=[int(x) for x in info["counts_per_rev"].split(",")],
                torque_limit=[int(x) / 1000 for x in info["torque_limit_mnm"].split(",")])
    check("handshake reports the board's info", all(dev.get(k) == v for k, v in want.items()),
          f"device={dev} firmware={want}")
    check("run completed: 3000 ticks, exit 0, no error",
          p.returncode == 0 and s.get("ticks") == 3000 and s.get("exit_reason") == "completed"
          and s.get("error") is None,
          f"rc={p.returncode} ticks={s.get('ticks')} exit_reason={s.get('exit_reason')} "
          f"error={s.get('error')}")
    r = s.get("compute_us", {}).get("read", {})
    print(f"     run: {wall:.1f} s wall, missed deadlines {s.get('missed_deadlines')}, "
          f"read() p50 {r.get('p50')} / p99 {r.get('p99')} / max {r.get('max')} us", flush=True)
    # The run's end: the host's release, then (no more commands) the watchdog trip and
    # the board's counters for the session.
    i, w = fw.wait_line(lambda l: l.startswith("W "), 3.0, n_before)
    st = None
    if i is not None:
        _, st = fw.wait_line(lambda l: l.startswith("S "), 3.0, i)
    if st:
        f = fields(st)
        check("the board saw no bad frame during the run",
              f.get("rejected") == "0" and f.get("link_errors") == "0",
              f"rejected={f.get('rejected')} link_errors={f.get('link_errors')} "
              f"commands={f.get('commands')}")
    else:
        check("the board reported its counters after the run", False)
    return s


def check_kill(args, fw, link, attempt=1):
    n_before = len(fw.lines())
    p = subprocess.Popen(run_host(args, fw, [], 60), stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True)
    i, h = fw.wait_line(lambda l: l.startswith("H "), 10.0, n_before)
    time.sleep(1.0)  # running at 1 kHz now
    alive = p.poll() is None
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    check("hapbrake run was running when killed", h is not None and alive,
          "" if alive else (p.stderr.read() or "")[-300:])
    i, w = fw.wait_line(lambda l: l.startswith("W "), 3.0, n_before)
    if not check("the firmware reports a watchdog trip after the kill", w is not None):
        return
    f = {k: int(v) if re.fullmatch(r"-?\d+", v) else v for k, v in fields(w).items()}
    bound = f["watchdog_us"] + f["tick_us"]
    host_released = 0 <= f["amp_off_at_us"] < f["last_command_us"]
    late = not f["watchdog_us"] <= f["elapsed_us"] < bound
    if attempt == 1 and (host_released or late):
        # Two ways a busy machine spoils this row without a fault of the firmware, each
        # measured: the host released the brakes itself before its last command (its stall
        # handling, at load 7: enable fell 20 ms before the last command), so the kill
        # found nothing for the watchdog to release; or the VM paused QEMU's vCPU over the
        # trip, so the tick that trips ran late on the board's clock too (102 443 us for a
        # bound of 101 000 us, at load 2.4). Once more; a firmware that is late or does not
        # release fails both times.
        why = (f"the host had released the brakes {f['last_command_us'] - f['amp_off_at_us']} us "
               f"before its last command" if host_released else
               f"the trip came {f['elapsed_us']} us after the last command (bound {bound} us)")
        print(f"     note: {why}: killing a second run", flush=True)
        link.flush()
        link.transact(hello(90))  # clears the latched trip
        return check_kill(args, fw, link, attempt=2)
    check("watchdog released within watchdog_ms + one tick of the board clock",
          f["watchdog_us"] == WATCHDOG_MS * 1000 and f["watchdog_us"] <= f["elapsed_us"] < bound,
          f"elapsed {f['elapsed_us']} us since the last command, bound [{f['watchdog_us']}, "
          f"{bound}) us")
    check("released: enable low and set-points zero, by the trip",
          f["amp_enable"] == 0 and f["amp_ma"] == "0,0"
          and 0 <= f["amp_off_at_us"] - f["at_us"] < f["tick_us"],
          f"amp_enable={f['amp_enable']} amp_ma={f['amp_ma']} enable fell at "
          f"{f['amp_off_at_us']} us (trip at {f['at_us']} us), set-points before "
          f"{f['amp_off_from_ma']} mA")
    # Over the wire: the trip is latched until a Hello (or a release command).
    link.flush()
    r = link.transact(command(100, ENABLE, 0, 300, 300))
    ok = r is not None and r[0] == T_FEEDBACK and r[1] == 100
    check("latched: an ENABLE command is answered with WATCHDOG_TRIPPED and not applied",
          ok and r[2]["status"] & ST_WATCHDOG and not r[2]["status"] & ST_ENABLED,
          f"status=0x{r[2]['status']:04x}" if ok else f"reply {r}")
    n = len(fw.lines())
    r = link.transact(hello(101))
    ok = r is not None and r[0] == T_HELLO_ACK and r[1] == 101
    _, hl = fw.wait_line(lambda l: l.startswith("H ") and "seq=101" in l, 2.0, n)
    check("the next Hello is answered and clears the latched trip (firmware report)",
          ok and hl is not None and "cleared_watchdog=1" in hl, hl or f"reply {r}")
    r = link.transact(command(102, ENABLE, 0, 300, 300))
    check("after the Hello an ENABLE command drives the brakes again",
          r is not None and r[0] == T_FEEDBACK and r[2]["status"] & ST_ENABLED
          and not r[2]["status"] & ST_WATCHDOG, f"{r}")
    link.transact(command(103))  # release


def rx_errors(link, seq):
    r = link.transact(command(seq, 0, 0))
    if r is None or r[0] != T_FEEDBACK or r[1] != seq:
        raise RuntimeError(f"no feedback for a valid command (seq {seq}): {r}")
    return r[2]["rx_errors"]


def silent(link, data, timeout=0.2):
    link.send(data)
    return link.recv(timeout) is None


def check_faults(link):
    link.flush()
    seq = 200
    base = rx_errors(link, seq)

    def expect_rejected(name, data, count=1):
        nonlocal seq, base
        quiet = silent(link, data)
        seq += 1
        now = rx_errors(link, seq)
        check(f"{name}: not answered, rx_errors +{count}", quiet and now == (base + count) % 256,
              f"rx_errors {base} -> {now}, {'silent' if quiet else 'ANSWERED'}")
        base = now

    good = raw_frame(T_COMMAND, 300, struct.pack("<BHhh", ENABLE, 20, 100, 100))
    bad = bytearray(good)
    bad[5] ^= 0x10
    expect_rejected("corrupt frame (one bit flipped, CRC wrong)", wire(bytes(bad)))
    expect_rejected("frame with a wrong CRC trailer",
                    wire(raw_frame(T_COMMAND, 301, struct.pack("<BHhh", 0, 20, 0, 0), crc=0x1234)))
    expect_rejected("unknown message type 0x7F", wire(raw_frame(0x7F, 302, b"\x01\x02")))
    expect_rejected("Command with a wrong payload length",
                    wire(raw_frame(T_COMMAND, 303, b"\x01\x00\x14\x00")))
    expect_rejected("Command with reserved flag bits", command(304, 0x04, 20))
    expect_rejected("Command with watchdog_ms = 1001", command(305, 0, 1001))
    expect_rejected("Hello with bad magic", hello(306, magic=b"XY"))
    expect_rejected("frame shorter than header + CRC", wire(b"\x02\x01\x00"))
    rng = random.Random(12)
    burst = bytes(rng.randrange(1, 256) for _ in range(300)) + b"\x00"
    expect_rejected("burst of 300 garbage bytes (longer than the receive buffer)", burst)
    chunks = [bytes(rng.randrange(1, 256) for _ in range(rng.randrange(1, 40))) for _ in range(20)]
    burst = b"\x00".join(chunks) + b"\x00"
    for c in chunks:  # none of them may be a valid frame, or the count would differ
        try:
            parse(cobs_decode(c))
            raise RuntimeError("a garbage chunk decodes; change the seed")
        except ValueError:
            pass
    expect_rejected("burst of 20 garbage frames", burst, count=20)
    quiet = silent(link, b"\x00\x00\x00\x00")
    seq += 1
    now = rx_errors(link, seq)
    check("idle fill (empty frames) ignored, not counted", quiet and now == base,
          f"rx_errors {base} -> {now}")
    base = now
    fb = wire(raw_frame(T_FEEDBACK, 307, struct.pack("<IiiHB", 1, 2, 3, 0, 0)))
    quiet = silent(link, fb)
    seq += 1
    now = rx_errors(link, seq)
    check("a board-to-host frame from the host is ignored, not counted", quiet and now == base,
          f"rx_errors {base} -> {now}")
    base = now
    r = link.transact(hello(400, version=0x0300))
    check("Hello of another protocol version: HelloAck with the board's version 0x0200",
          r is not None and r[0] == T_HELLO_ACK and r[1] == 400
          and r[2]["protocol_version"] == PROTOCOL_VERSION,
          f"{r}")
    r = link.transact(hello(402, version=0x0100))
    check("Hello of protocol 1.0: a two-brake 2.0 board answers as 1.0 (the same frames)",
          r is not None and r[0] == T_HELLO_ACK and r[1] == 402
          and r[2]["protocol_version"] == 0x0100 and r[2]["brakes"] == 2,
          f"{r}")
    r = link.transact(command(401, ENABLE, 20, 30000, -30000))
    check("over-limit torque is clamped and says so (TORQUE_CLAMPED)",
          r is not None and r[0] == T_FEEDBACK and r[1] == 401 and r[2]["status"] & ST_CLAMPED
          and r[2]["status"] & ST_ENABLED, f"{r}")
    r = link.transact(command(402, 0, 20))
    check("a release command is answered with ENABLED clear",
          r is not None and r[1] == 402 and not r[2]["status"] & ST_ENABLED, f"{r}")


def check_clock(link, seconds=2.0):
    """Board timestamps against the host's monotonic clock, ~1 kHz commands."""
    link.flush()
    pts = []
    seq = 1000
    t_end = time.monotonic() + seconds
    nxt = time.monotonic()
    while time.monotonic() < t_end:
        seq = (seq + 1) & 0xFFFF
        t0 = time.monotonic()
        r = link.transact(command(seq, 0, 200), 0.2)
        t1 = time.monotonic()
        if r and r[0] == T_FEEDBACK and r[1] == seq:
            pts.append(((t0 + t1) / 2, r[2]["timestamp_us"], t1 - t0))
        nxt += 0.001
        time.sleep(max(0.0, nxt - time.monotonic()))
    if len(pts) < 100:
        check("clock: enough samples", False, f"{len(pts)}")
        return
    # unwrap the u32 µs clock, fit board = a + b * host over the fastest half of the
    # round trips (their midpoints are closest to the sampling instant)
    base, prev, xs, ys = 0, None, [], []
    fast = sorted(p[2] for p in pts)[len(pts) // 2]
    for h, b, rtt in pts:
        if prev is not None and b < prev:
            base += 1 << 32
        prev = b
        if rtt <= fast:
            xs.append(h)
            ys.append((b + base) * 1e-6)
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
    res = [y - (my + slope * (x - mx)) for x, y in zip(xs, ys)]
    rtts = sorted(p[2] for p in pts)
    n_all = len(rtts)
    ppm = (slope - 1) * 1e6
    span = xs[-1] - xs[0]
    print(f"     clock: {n_all} round trips over {span:.2f} s, fit over the {n} fastest: "
          f"board/host rate {slope:.6f} ({ppm:+.0f} ppm), residual max "
          f"{max(abs(r) for r in res) * 1e6:.0f} us (round trip p50 "
          f"{rtts[n_all // 2] * 1e6:.0f} us, max {rtts[-1] * 1e6:.0f} us)", flush=True)
    check("board clock tracks the host clock (rate within 0.5 %)", abs(ppm) < 5000,
          f"{ppm:+.0f} ppm")


def icount_measure(args):
    fw = Firmware(args.elf, args.report, icount=True)
    try:
        i, c = fw.wait_line(lambda l: l.startswith("C selftest"), 60)
        if not check("selftest under -icount", c is not None):
            return
        f = fields(c)
        ins = {k: int(f[f"ticks_{k}"]) * 40 for k in ("min", "mean", "max")}
        print(f"     Command -> Feedback, board logic over the in-memory HAL ({f['commands']} "
              f"commands): min {ins['min']} / mean {ins['mean']} / max {ins['max']} "
              f"instructions (25 MHz counts x 40, +-40)", flush=True)
        _, parts = fw.wait_line(lambda l: l.startswith("C parts"), 30)
        if parts:
            f = fields(parts)
            print(f"     of which: receiving a Command (COBS, CRC, parse) "
                  f"{int(f['receive_command_ticks_mean']) * 40}, encoding a Feedback (CRC, COBS) "
                  f"{int(f['encode_feedback_ticks_mean']) * 40} instructions", flush=True)
        link = Link(fw.pty, parse)
        if not check("pty ready under -icount", ready(fw, link, hello, 20)):
            return
        seq = 0
        for seq in range(1, 501):
            link.transact(command(seq, ENABLE, 1000, 200, 200), 2.0)
        n = len(fw.lines())
        link.transact(hello(9999), 2.0)
        _, m = fw.wait_line(lambda l: l.startswith("M "), 5.0, n)
        if check("live measurement under -icount", m is not None):
            f = fields(m)
            ins = {k: int(f[f"ticks_{k}"]) * 40 for k in ("min", "mean", "max")}
            print(f"     Command -> Feedback on the QEMU HAL (UART MMIO, plant), "
                  f"{f['feedbacks']} commands: min {ins['min']} / mean {ins['mean']} / max "
                  f"{ins['max']} instructions", flush=True)
    finally:
        fw.stop()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--elf", required=True)
    ap.add_argument("--hapbrake", help="the hapbrake binary")
    ap.add_argument("--report", default="board-report.txt", help="the firmware's UART1 log")
    ap.add_argument("--icount", action="store_true", help="instruction-count measurement only")
    args = ap.parse_args()
    if args.icount:
        icount_measure(args)
    else:
        fw = Firmware(args.elf, args.report)
        try:
            link = Link(fw.pty, parse)
            if check("firmware booted and answers on the pty", ready(fw, link, hello)):
                _, info = fw.wait_line(lambda l: l.startswith("I hapbrake-board-qemu"), 1)
                info = fields(info)
                print(f"     pty {fw.pty}; firmware: protocol {info['protocol']}, tick "
                      f"{info['tick_us']} us, counts_per_rev {info['counts_per_rev']}, "
                      f"torque_limit_mnm {info['torque_limit_mnm']}", flush=True)
                check_run(args, fw, info)
                check_kill(args, fw, link)
                check_faults(link)
                check_clock(link)
        finally:
            fw.stop()
    passed, failed = sum(RESULTS), len(RESULTS) - sum(RESULTS)
    print(f"board HIL: {passed} passed, {failed} failed", flush=True)
    sys.exit(1 if failed or not RESULTS else 0)


if __name__ == "__main__":
    main()
