#!/usr/bin/env python3
"""Protocol-level HIL of the brake-board firmware built for N brakes, under QEMU.

An independent peer (Python standard library only, no hapbrake code): the wire format is
written from docs/protocol.md (protocol 2.0: as many torques, counts and shaft torques
per frame as the HelloAck's ``brakes``), COBS by hand, CRC-16/CCITT-FALSE from
``binascii.crc_hqx`` (the link, shared with hil.py: boardlink.py), and the host's own
1 kHz loop on the board as a described device:

1. the handshake: HelloAck of protocol 2.0 stating ``brakes`` = N, its length 6 + 8·N,
   its per-brake values those of the firmware's own report (``I`` line);
1b. with ``--hapbrake`` (firmware of 1 or 3 brakes): ``hapbrake run --device FILE`` on
   the board, FILE a description of its N brakes written here with the HelloAck's limits
   and encoders (a knob; the spatial arm geared 100:1, since the board's shafts turn
   freely): 3000 ticks, exit 0, the N brakes reported; its log one row per tick with the
   columns of N brakes; the host released the brakes itself before its last command;
2. Commands of N torques paced at 1 kHz for ``--seconds``, one outstanding at a time (as
   the host's loop; the rate reached is QEMU's and is printed): every one answered with its seq,
   a Feedback of N encoder counts and N shaft torques; braked at the torque limit the N
   shafts stand still, released each of them moves (the simulated hand turns every
   shaft: N independent plants behind one board);
3. a Command of N - 1 or N + 1 torques: not answered, counted once in ``rx_errors``;
4. the watchdog when the host goes silent: the firmware's ``W`` line, the trip within
   [watchdog, watchdog + one tick) of its clock, the enable line low, all N set-points
   zero; an ENABLE command then answered with WATCHDOG_TRIPPED and not applied;
5. a Hello of protocol 1.0: for N != 2 the board answers 2.0 (a 1.0 host refuses it);
6. with ``--hapbrake``: ``hapbrake run`` of the planar configuration (2 brakes) refuses
   the board in one line naming both counts and the key, exit 2, before any braking
   command;
7. with ``--client``: the Rust test client (hapbrake-hw's codec, ``board_client``) runs
   the same protocol checks over the same pty; its ``N passed, M failed`` line counts.

Prints one line per check and ``board HIL (N brakes): P passed, F failed``.

With ``--pty PATH`` instead of ``--elf`` the same checks run against a board already on a
pty — ``hapbrake emulate --device FILE`` (docs/emulator.md), a described device as a
board of its N brakes — less what needs the firmware's own lines: check 1 compares the
HelloAck with no ``I`` line, and check 4 is the protocol's half only (the ENABLE command
after the silence answered WATCHDOG_TRIPPED, not applied; no ``W`` line to time the trip).
"""

import argparse
import json
import os
import re
import struct
import subprocess
import sys
import time

import tempfile

from boardlink import HOST_SETTINGS, Firmware, Link, crc16, fields, raw_frame, ready, wire

V2 = 0x0200
T_HELLO, T_COMMAND, T_HELLO_ACK, T_FEEDBACK = 0x01, 0x02, 0x81, 0x82
ENABLE = 0x01
ST_ENABLED, ST_WATCHDOG, ST_FORCE, ST_TORQUE = 1 << 0, 1 << 1, 1 << 6, 1 << 7

RESULTS = []


def check(name, ok, detail=""):
    RESULTS.append(bool(ok))
    print(f"{'ok  ' if ok else 'FAIL'} {name}{': ' + detail if detail else ''}", flush=True)
    return ok


def hello(seq, version=V2):
    return wire(raw_frame(T_HELLO, seq, b"HB" + struct.pack("<H", version)))


def command(seq, torques, flags=ENABLE, watchdog_ms=0):
    return wire(raw_frame(T_COMMAND, seq, struct.pack(f"<BH{len(torques)}h", flags, watchdog_ms, *torques)))


def parse(raw, n):
    """(type, seq, fields) of a raw frame for a board of n brakes; ValueError if bad."""
    if len(raw) < 5 or crc16(raw[:-2]) != struct.unpack("<H", raw[-2:])[0]:
        raise ValueError("short or bad CRC")
    ty, seq, p = raw[0], struct.unpack("<H", raw[1:3])[0], raw[3:-2]
    if ty == T_HELLO_ACK:
        version, brakes, features = struct.unpack("<HBB", p[:4])
        k = 2 if version >> 8 == 1 else brakes  # 1.0: always two slots
        if len(p) != 6 + 8 * k:
            raise ValueError(f"HelloAck of {len(p)} bytes for {k} brakes")
        cpr = struct.unpack(f"<{k}I", p[4 : 4 + 4 * k])
        lim = struct.unpack(f"<{k}H", p[4 + 4 * k : 4 + 6 * k])
        gain = struct.unpack(f"<{k}H", p[4 + 6 * k : 4 + 8 * k])
        (wd,) = struct.unpack("<H", p[4 + 8 * k :])
        return ty, seq, dict(protocol_version=version, brakes=brakes, features=features,
                             counts_per_rev=list(cpr), torque_limit_mnm=list(lim),
                             gain_mnm_per_a=list(gain), default_watchdog_ms=wd, length=len(p))
    if ty == T_FEEDBACK:
        base = 7 + 4 * n
        if len(p) < base:
            raise ValueError("Feedback too short")
        ts = struct.unpack("<I", p[:4])[0]
        counts = struct.unpack(f"<{n}i", p[4 : 4 + 4 * n])
        status, rx = struct.unpack("<HB", p[4 + 4 * n : base])
        want = base + (4 if status & ST_FORCE else 0) + (2 * n if status & ST_TORQUE else 0)
        if len(p) != want:
            raise ValueError(f"Feedback of {len(p)} bytes, {want} for status 0x{status:04x}")
        at = base + (4 if status & ST_FORCE else 0)
        torque = struct.unpack(f"<{n}h", p[at:]) if status & ST_TORQUE else None
        return ty, seq, dict(timestamp_us=ts, counts=list(counts), status=status,
                             rx_errors=rx, torque=torque)
    raise ValueError(f"type 0x{ty:02x}")


def ints(text):
    return [int(x) for x in text.split(",")]


def rx_errors(link, seq, n):
    r = link.transact(command(seq, [0] * n, flags=0, watchdog_ms=1000))
    return r[2]["rx_errors"] if r and r[0] == T_FEEDBACK and r[1] == seq else None


def run_ticks(link, seq, torques, seconds, watchdog_ms=1000):
    """Commands paced at 1 kHz on the monotonic clock for `seconds`, one outstanding at a
    time as the host's loop has it (request/response: a late feedback delays the next
    command; sending on regardless overfills QEMU's byte-at-a-time UART, whose round
    trips then grow to seconds): the feedback of each (None for one not answered within
    0.2 s), the round trips in s, the next seq and the rate reached, commands/s. The
    1 s watchdog keeps a stall of the emulator (tens of ms on a loaded machine) from
    tripping it."""
    fbs, rtts = [], []
    start = time.monotonic()
    k = 0
    while time.monotonic() - start < seconds:
        due = start + k * 1e-3
        while time.monotonic() < due:
            pass
        t0 = time.monotonic()
        link.send(command(seq, torques, watchdog_ms=watchdog_ms))
        got = None
        while True:
            try:
                r = link.recv(0.2)
            except ValueError:
                continue
            if r is None:
                break
            if r[0] == T_FEEDBACK and r[1] == seq:
                got = r[2]
                rtts.append(time.monotonic() - t0)
                break
        fbs.append(got)
        seq = (seq + 1) & 0xFFFF
        k += 1
    return fbs, rtts, seq, k / (time.monotonic() - start)


def pct(xs, q):
    s = sorted(xs)
    return s[min(len(s) - 1, int(q * len(s)))] if s else float("nan")


class Emulated:
    """A board already on a pty (``--pty``): no firmware, no lines; ready at once."""

    def __init__(self, pty):
        self.pty = pty

    def lines(self):
        return []

    def wait_line(self, pred, timeout, after=0):
        return (0, "I ready") if pred("I ready") else (None, None)

    def stop(self):
        pass


# The board's shafts turn freely under its simulated hand (radians in a second): the
# arm's brakes are geared down 100:1 (`ratio`, joint per shaft) so that 3 s of it keep
# the arm far from its singular shoulder angle (±90°) and its slider in its stroke.
DEVICE_KINEMATICS = {
    1: ('[kinematics]\ntype = "rotary-1dof"\ninertia = 1.0e-5\n', 1.0),
    3: ('[kinematics]\ntype = "spatial-rrp"\nr0 = 0.5\nstroke = 0.1\nheight = 0.0\n', 0.01),
}


def check_device_run(args, fw, link, n, ack):
    """``hapbrake run --device FILE`` on the board: a description of its n brakes with the
    HelloAck's limits and encoders, 3 s at 1 kHz, then the host's release and the
    board's counters."""
    with tempfile.TemporaryDirectory() as d:
        desc = os.path.join(d, f"board-{n}.toml")
        log = os.path.join(d, "run.csv")
        kinematics, ratio = DEVICE_KINEMATICS[n]
        with open(desc, "w") as f:
            f.write(kinematics)
            for lim, cpr in zip(ack.get("torque_limit_mnm", []), ack.get("counts_per_rev", [])):
                f.write(f"\n[[brake]]\ntorque_limit = {lim / 1000}\ntime_constant_s = 0.01\n"
                        f"counts_per_unit = {cpr}\nratio = {ratio}\nrotor_inertia = 1.0e-5\n")
        n_before = len(fw.lines())
        p = subprocess.run([args.hapbrake, "run", "--device", desc, "--backend", f"serial:{fw.pty}",
                            "--duration", "3", "--json", "--log", log] + HOST_SETTINGS,
                           capture_output=True, text=True, timeout=120)
        try:
            s = json.loads(p.stdout.strip().splitlines()[-1])
        except (ValueError, IndexError):
            s = {}
        dev = s.get("device") or {}
        check(f"hapbrake run --device (a {n}-brake description): 3000 ticks, exit 0, the board's "
              f"{n} brakes reported",
              p.returncode == 0 and s.get("exit_reason") == "completed" and s.get("ticks") == 3000
              and dev.get("brakes") == n and dev.get("counts_per_rev") == ack.get("counts_per_rev"),
              f"rc={p.returncode} ticks={s.get('ticks')} exit_reason={s.get('exit_reason')} "
              f"device={dev} missed={s.get('missed_deadlines')} error={s.get('error') or p.stderr.strip()[-300:]}")
        rows, header = 0, []
        if os.path.exists(log):
            with open(log) as f:
                header = f.readline().strip().split(",")
                rows = sum(1 for _ in f)
        want = [f"q{i + 1}" for i in range(n)] + [f"tau_cmd{i + 1}" for i in range(n)]
        check(f"its log: one row per tick, the columns of {n} brakes",
              rows == s.get("ticks") and all(c in header for c in want)
              and (n > 2) == ("q3" in header),
              f"{rows} rows, {len(header)} columns")
        # the host's release at the end: the brakes' enable fell before the run's last
        # command (hil.py's criterion), the watchdog then tripped on a released board;
        # no link error
        i, w = fw.wait_line(lambda l: l.startswith("W "), 3.0, n_before)
        wf = fields(w or "W")
        st = fw.wait_line(lambda l: l.startswith("S "), 3.0, i)[1] if i is not None else None
        sf = fields(st or "S")
        off, last = int(wf.get("amp_off_at_us", -1)), int(wf.get("last_command_us", -1))
        check(f"after the run: the host released its {n} brakes itself, no link error",
              w is not None and 0 <= off < last and sf.get("link_errors") == "0",
              f"{w} / {st}")
    link.flush()
    link.transact(hello(91))  # clears the watchdog's latch for the checks that follow


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--elf", help="the firmware, run under QEMU")
    src.add_argument("--pty", help="a board already on this pty (hapbrake emulate --device FILE)")
    ap.add_argument("--brakes", type=int, required=True, help="the count the firmware was built for")
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--report", default="board-report-n.txt")
    ap.add_argument("--hapbrake", help="the hapbrake binary (its refusal is checked)")
    ap.add_argument("--client", help="the Rust test client (board_client) to run on the pty")
    args = ap.parse_args()
    n = args.brakes
    emulated = args.pty is not None
    fw = Emulated(args.pty) if emulated else Firmware(args.elf, args.report)
    try:
        link = Link(fw.pty, lambda raw: parse(raw, n))
        what = "emulated board" if emulated else "firmware booted and"
        if not check(f"{n}-brake {what} answers on the pty", ready(fw, link, hello)):
            return
        info = fields(fw.wait_line(lambda l: l.startswith("I hapbrake-board-qemu"), 1)[1] or "I")
        # 1. handshake
        r = link.transact(hello(1))
        a = r[2] if r and r[0] == T_HELLO_ACK and r[1] == 1 else {}
        if emulated:
            check(f"HelloAck: protocol 2.0, brakes = {n}, {6 + 8 * n} payload bytes (emulated: no I line)",
                  a.get("protocol_version") == V2 and a.get("brakes") == n
                  and a.get("length") == 6 + 8 * n, f"{a}")
        else:
            check(f"HelloAck: protocol 2.0, brakes = {n}, {6 + 8 * n} payload bytes, the firmware's own values",
                  a.get("protocol_version") == V2 and a.get("brakes") == n == int(info.get("brakes", -1))
                  and a.get("length") == 6 + 8 * n
                  and a.get("counts_per_rev") == ints(info.get("counts_per_rev", "0"))
                  and a.get("torque_limit_mnm") == ints(info.get("torque_limit_mnm", "0"))
                  and a.get("gain_mnm_per_a") == ints(info.get("gain_mnm_per_a", "0")),
                  f"{a} / I line {info}")
        # 1b. hapbrake run on a described device of n brakes (docs/devices.md, "Running a
        # described device"): the board's brakes as a knob (1) or the spatial arm (3);
        # the board's shafts are independent, so this drives the protocol, the loop and
        # the release, not the model's physics (first: the shafts
        # start at 0, the arm far from its singular configurations)
        if args.hapbrake and n in (1, 3) and not emulated:
            check_device_run(args, fw, link, n, a)
        limit = a.get("torque_limit_mnm", [565] * n)
        # 2. 1 kHz, braked then released
        seq = 10
        held, rtt_h, seq, rate = run_ticks(link, seq, limit, args.seconds * 0.5)
        free, rtt_f, seq, _ = run_ticks(link, seq, [0] * n, args.seconds * 0.5)
        fbs, rtts = held + free, rtt_h + rtt_f
        answered = [f for f in fbs if f is not None]
        shape_ok = all(len(f["counts"]) == n and f["torque"] is not None and len(f["torque"]) == n
                       and f["status"] & ST_ENABLED for f in answered)
        check(f"{len(fbs)} commands of {n} torques at 1 kHz: each answered with its seq, "
              f"{n} counts and {n} shaft torques, ENABLED",
              len(answered) == len(fbs) and shape_ok and len(fbs) >= 100,
              f"answered {len(answered)}/{len(fbs)} ({rate:.0f} commands/s); round trip p50 {pct(rtts, .5) * 1e3:.2f} ms, "
              f"p99 {pct(rtts, .99) * 1e3:.2f} ms, max {max(rtts) * 1e3:.2f} ms")
        # braked at the limit (> the hand's 0.05 N·m) every shaft sticks after the coil's lag
        h = [f for f in held[len(held) // 4 :] if f]
        still = h and all(h[-1]["counts"][i] == h[0]["counts"][i] for i in range(n))
        check(f"braked at the torque limit, all {n} shafts stand still",
              still, f"counts {h[0]['counts'] if h else '?'} -> {h[-1]['counts'] if h else '?'}")
        fr = [f for f in free if f]
        moved = fr and all(fr[-1]["counts"][i] != fr[0]["counts"][i] for i in range(n))
        check(f"released, each of the {n} shafts moves under the simulated hand",
              moved, f"counts {fr[0]['counts'] if fr else '?'} -> {fr[-1]['counts'] if fr else '?'}")
        # 3. another count
        link.flush()
        base = rx_errors(link, seq, n)
        seq += 1
        bad = [n - 1, n + 1] if n > 1 else [n + 1, n + 2]
        quiet = True
        for m in bad:
            link.send(command(seq, [100] * m))
            try:
                quiet &= link.recv(0.2) is None
            except ValueError:
                quiet = False
            seq += 1
        now = rx_errors(link, seq, n)
        seq += 1
        check(f"Commands of {bad[0]} and {bad[1]} torques: not answered, each counted once in rx_errors",
              quiet and base is not None and now == (base + 2) % 256, f"rx_errors {base} -> {now}")
        # 4. the watchdog (a timing check: re-run once when the trip came late, as the
        # project's timing tests are, and both results are printed)
        for attempt in (1, 2):
            after = len(fw.lines())
            link.transact(command(seq, [0] * n, flags=0, watchdog_ms=1000))  # re-arm
            link.transact(command(seq + 1, limit, watchdog_ms=50))
            seq += 2
            time.sleep(0.3)
            if emulated:
                w = "(emulated: no W line)"
                break
            i, w = fw.wait_line(lambda l: l.startswith("W "), 2, after)
            wf = fields(w or "W")
            el = int(wf.get("elapsed_us", -1))
            tick = int(wf.get("tick_us", 1000))
            ma = ints(wf.get("amp_ma", "-1"))
            ok = (50_000 <= el < 50_000 + tick and wf.get("amp_enable") == "0" and ma == [0] * n
                  and len(ints(wf.get("amp_off_from_ma", "0"))) == n)
            if ok or attempt == 2:
                break
            print(f"     (attempt 1 late: {w}; load {os.getloadavg()[0]:.1f}; re-running)", flush=True)
        if not emulated:
            check(f"host silent: the watchdog releases all {n} brakes within [50 ms, 50 ms + one tick)",
                  ok, f"{w}")
        r = link.transact(command(seq, limit))
        seq += 1
        st = r[2]["status"] if r and r[0] == T_FEEDBACK else None
        check("then an ENABLE command is answered WATCHDOG_TRIPPED, not applied",
              st is not None and st & ST_WATCHDOG and not st & ST_ENABLED, f"status {st}")
        # 5. a 1.0 host
        r = link.transact(hello(77, version=0x0100))
        a1 = r[2] if r and r[0] == T_HELLO_ACK else {}
        want = 0x0100 if n == 2 else V2
        check(f"Hello of protocol 1.0: answered as {want >> 8}.0 ({n} brakes)",
              a1.get("protocol_version") == want and a1.get("brakes") == n, f"{a1}")
        link.flush()
        # 6. the planar host refuses
        if args.hapbrake and n != 2:
            p = subprocess.run([args.hapbrake, "run", "--backend", f"serial:{fw.pty}", "--duration",
                                "1", "--json", "--no-spin"], capture_output=True, text=True, timeout=60)
            try:
                j = json.loads(p.stdout.strip().splitlines()[-1])
            except (ValueError, IndexError):
                j = {}
            err = [l for l in p.stderr.splitlines() if "brake(s)" in l]
            check(f"hapbrake run (2 brakes) refuses the {n}-brake board: exit 2, one line naming the counts and `brakes`",
                  p.returncode == 2 and j.get("exit_reason") == "incompatible_device" and len(err) == 1
                  and f"the board has {n} brake(s)" in err[0] and "`brakes`" in err[0]
                  and j.get("ticks", 0) == 0,
                  f"exit {p.returncode}; {err[0] if err else p.stderr.strip()[-300:]}")
        # 7. the Rust client
        if args.client:
            time.sleep(0.2)
            p = subprocess.run([args.client, fw.pty, "--brakes", str(n)], capture_output=True,
                               text=True, timeout=120)
            sys.stdout.write("".join("     rust: " + l + "\n" for l in p.stdout.splitlines()))
            m = re.search(r"(\d+) passed, (\d+) failed", p.stdout)
            check("the Rust test client (hapbrake-hw's codec) over the same pty",
                  p.returncode == 0 and m and int(m.group(1)) > 0 and m.group(2) == "0",
                  m.group(0) if m else p.stderr.strip()[-300:])
    except Exception as e:  # an error of this script is a failed check, never a silent stop
        check("the HIL ran to its end", False, f"{type(e).__name__}: {e}")
        raise
    finally:
        fw.stop()
        passed, failed = sum(RESULTS), len(RESULTS) - sum(RESULTS)
        print(f"board HIL ({n} brakes): {passed} passed, {failed} failed", flush=True)
        sys.exit(1 if failed or not RESULTS else 0)


if __name__ == "__main__":
    main()
