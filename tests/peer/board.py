#!/usr/bin/env python3
"""A brake board of n brakes on a pseudo-terminal, for the host driver's tests
(crates/hw/tests/peer_board_shapes.rs): Python standard library only, written from
docs/protocol.md (protocol 2.0) independently of hapbrake-hw's codec and board session —
the frame, COBS and CRC are firmware/board/tools/boardlink.py's, themselves from the
document.

It opens a pty, prints its slave path as the first stdout line, and answers:

- Hello → HelloAck: version 2.0, ``--brakes`` n, features (shaft torques; the force sensor
  with ``--force``), per brake ``--counts`` counts per revolution and ``--limits`` mN·m,
  gain 1000 mN·m/A, default watchdog 20 ms;
- Command → Feedback echoing its seq: the timestamp advances 1000 µs per command; each
  brake's encoder count advances by the brake's commanded torque in mN·m (clamped to its
  limit, 0 unless ENABLE): the host's velocity of brake i is then torque_i · 2π/cpr_i /
  1 ms, so a torque or a count in the wrong slot shows; the shaft torque of brake i is
  (−1)^i · 100 (i + 1) mN·m; with ``--force`` the handle force (1.5 N, −2.5 N).

When stdin closes it prints one JSON line: the commands received, the last enabled one's
torques, the last command's flags and torques, the frames it could not decode.
"""

import argparse
import json
import os
import select
import struct
import sys
import tty

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "firmware", "board", "tools"))
from boardlink import cobs_decode, crc16, raw_frame, wire  # noqa: E402

HELLO, HELLO_ACK, COMMAND, FEEDBACK = 0x01, 0x81, 0x02, 0x82
FEATURE_FORCE, FEATURE_TORQUE = 0x01, 0x02
ST_ENABLED, ST_FORCE_VALID, ST_TORQUE_VALID, ST_CLAMPED = 1, 1 << 6, 1 << 7, 1 << 8


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--brakes", type=int, required=True)
    ap.add_argument("--counts", required=True, help="counts per revolution, comma-separated")
    ap.add_argument("--limits", required=True, help="torque limits mN·m, comma-separated")
    ap.add_argument("--force", action="store_true")
    a = ap.parse_args()
    n = a.brakes
    cpr = [int(x) for x in a.counts.split(",")]
    lim = [int(x) for x in a.limits.split(",")]
    assert len(cpr) == n and len(lim) == n
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    print(os.ttyname(slave), flush=True)
    features = FEATURE_TORQUE | (FEATURE_FORCE if a.force else 0)
    counts = [0] * n
    t_us = 0
    buf = bytearray()
    summary = {"commands": 0, "last_enabled": None, "last": None, "bad_frames": 0}
    stdin_open = True
    while stdin_open:
        r, _, _ = select.select([master, sys.stdin], [], [], 1.0)
        if sys.stdin in r and not sys.stdin.readline():
            stdin_open = False
        if master not in r:
            continue
        buf += os.read(master, 1024)
        while b"\x00" in buf:
            i = buf.index(b"\x00")
            chunk, buf = bytes(buf[:i]), buf[i + 1 :]
            try:
                raw = cobs_decode(chunk)
            except ValueError:
                summary["bad_frames"] += 1
                continue
            if len(raw) < 5 or crc16(raw[:-2]) != struct.unpack("<H", raw[-2:])[0]:
                summary["bad_frames"] += 1
                continue
            ty, seq = raw[0], struct.unpack("<H", raw[1:3])[0]
            p = raw[3:-2]
            if ty == HELLO and len(p) == 4 and p[:2] == b"HB":
                ack = struct.pack("<HBB", 0x0200, n, features)
                ack += struct.pack(f"<{n}I", *cpr) + struct.pack(f"<{n}H", *lim)
                ack += struct.pack(f"<{n}H", *[1000] * n) + struct.pack("<H", 20)
                os.write(master, wire(raw_frame(HELLO_ACK, seq, ack)))
            elif ty == COMMAND and len(p) == 3 + 2 * n:
                flags, _watchdog = struct.unpack("<BH", p[:3])
                torque = list(struct.unpack(f"<{n}h", p[3:]))
                summary["commands"] += 1
                summary["last"] = {"flags": flags, "torque": torque}
                enabled = flags & 1 != 0
                out = [max(-l, min(l, x)) if enabled else 0 for x, l in zip(torque, lim)]
                if enabled:
                    summary["last_enabled"] = torque
                clamped = out != torque and enabled
                t_us = (t_us + 1000) & 0xFFFFFFFF
                counts = [c + o for c, o in zip(counts, out)]
                status = ST_TORQUE_VALID | (ST_ENABLED if enabled else 0)
                status |= (ST_CLAMPED if clamped else 0) | (ST_FORCE_VALID if a.force else 0)
                fb = struct.pack("<I", t_us) + struct.pack(f"<{n}i", *counts)
                fb += struct.pack("<HB", status, summary["bad_frames"] & 0xFF)
                if a.force:
                    fb += struct.pack("<hh", 150, -250)
                hand = [(-1) ** i * 100 * (i + 1) for i in range(n)]
                fb += struct.pack(f"<{n}h", *hand)
                os.write(master, wire(raw_frame(FEEDBACK, seq, fb)))
            else:
                summary["bad_frames"] += 1
    print(json.dumps(summary), flush=True)


if __name__ == "__main__":
    main()
