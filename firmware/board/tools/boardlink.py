"""The host end of the brake board's serial link under QEMU, shared by the HIL clients
(hil.py for the two-brake firmware with ``hapbrake run``, hil_brakes.py for any count).

Python standard library only, written from docs/protocol.md independently of the Rust
codec: COBS by hand, CRC-16/CCITT-FALSE from ``binascii.crc_hqx`` (init 0xFFFF), the
frame (type, seq, payload, CRC) and its COBS wire form; the pty opened raw
(:class:`Link`, with the client's decoder, since the layout depends on the brake count);
QEMU's ``mps2-an386`` with the firmware and its report file (:class:`Firmware`); the
report's ``key=value`` lines (:func:`fields`); the wait until the firmware answers
(:func:`ready`); the settings of ``hapbrake run`` against the emulated board
(:data:`HOST_SETTINGS`).
"""

import binascii
import os
import re
import select
import struct
import subprocess
import termios
import time
import tty


# Why these settings (docs/board.md, "HIL"): the emulated UART needs thread hand-offs in
# QEMU for every byte, so on a loaded 2-core machine a feedback can take several ms:
# - --no-spin: the host's busy-wait before each deadline (SCHED_FIFO) takes the CPU the
#   emulator needs; with it the round trip grows several-fold;
# - serial.reply_timeout_ms=49: a late feedback is waited for instead of re-sent;
# - serial.watchdog_ms=100: a VM pause (up to ~12 ms) plus emulator delays must not trip
#   the board's watchdog during the run (hil.py's trip test uses the same value);
# - serial.max_blind_ms=100: the host may wait for both attempts (1 tick + 2 × 49 ms) but
#   not beyond the board's watchdog (the blind bound: docs/safety.md);
# - loop.max_consecutive_misses: missed deadlines are counted and reported, not fatal:
#   this test is about the protocol, not about real-time performance.
HOST_SETTINGS = ["--no-spin", "--set", "serial.reply_timeout_ms=49", "--set",
                 "serial.watchdog_ms=100", "--set", "serial.max_blind_ms=100", "--set",
                 "loop.max_consecutive_misses=1000000"]


def crc16(data):
    return binascii.crc_hqx(data, 0xFFFF)


assert crc16(b"123456789") == 0x29B1, "CRC-16/CCITT-FALSE check value"


def cobs_encode(data):
    out, block = bytearray(), bytearray()
    for b in data:
        if b == 0:
            out.append(len(block) + 1)
            out += block
            block = bytearray()
        else:
            block.append(b)
            if len(block) == 254:
                out.append(255)
                out += block
                block = bytearray()
    out.append(len(block) + 1)
    out += block
    return bytes(out)


def cobs_decode(data):
    out, i = bytearray(), 0
    while i < len(data):
        code = data[i]
        if code == 0:
            raise ValueError("COBS: zero byte")
        if i + code > len(data):
            raise ValueError("COBS: code points past the end")
        out += data[i + 1 : i + code]
        i += code
        if code != 255 and i < len(data):
            out.append(0)
    return bytes(out)


# Vectors from Cheshire & Baker's COBS (as on the usual references).
assert cobs_encode(b"\x00") == b"\x01\x01"
assert cobs_encode(b"\x11\x22\x00\x33") == b"\x03\x11\x22\x02\x33"
assert cobs_encode(b"\x11\x00\x00\x00") == b"\x02\x11\x01\x01\x01"
assert cobs_decode(b"\x03\x11\x22\x02\x33") == b"\x11\x22\x00\x33"


def raw_frame(ty, seq, payload, crc=None):
    body = bytes([ty]) + struct.pack("<H", seq) + payload
    c = crc16(body) if crc is None else crc
    return body + struct.pack("<H", c)


def wire(raw):
    return cobs_encode(raw) + b"\x00"


class Link:
    """The host end of the pty, opened raw and kept open for the whole test."""

    def __init__(self, path, parse):
        """``parse(raw) -> (type, seq, fields)``, raising ValueError: the client's decoder
        (the frames' layout depends on the board's brake count)."""
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.fd)
        self.buf = bytearray()
        self.parse = parse

    def flush(self):
        termios.tcflush(self.fd, termios.TCIFLUSH)
        self.buf.clear()
        while self._read(0.02):
            self.buf.clear()

    def _read(self, timeout):
        r, _, _ = select.select([self.fd], [], [], timeout)
        if not r:
            return False
        try:
            self.buf += os.read(self.fd, 512)
        except BlockingIOError:
            return False
        return True

    def send(self, data):
        view = memoryview(data)
        while view:
            try:
                n = os.write(self.fd, view)
                view = view[n:]
            except BlockingIOError:
                select.select([], [self.fd], [], 0.1)

    def recv(self, timeout):
        """Next frame (type, seq, fields), None on timeout. Undecodable frames raise."""
        end = time.monotonic() + timeout
        while True:
            while 0 in self.buf:
                i = self.buf.index(0)
                enc = bytes(self.buf[:i])
                del self.buf[: i + 1]
                if enc:
                    return self.parse(cobs_decode(enc))
            left = end - time.monotonic()
            if left <= 0 or not self._read(left):
                if time.monotonic() >= end:
                    return None

    def transact(self, data, timeout=0.5):
        self.send(data)
        return self.recv(timeout)


class Firmware:
    def __init__(self, elf, report, icount=False):
        self.report_path = report
        if os.path.exists(report):
            os.unlink(report)
        cmd = ["qemu-system-arm", "-M", "mps2-an386", "-cpu", "cortex-m4", "-nographic",
               "-monitor", "none", "-serial", "pty", "-serial", f"file:{report}"]
        if icount:
            cmd += ["-icount", "shift=0"]
        cmd += ["-kernel", elf]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        line = b""
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            m = re.search(rb"/dev/pts/\d+", line)
            if m:
                self.pty = m.group(0).decode()
                break
            if not line and self.proc.poll() is not None:
                raise RuntimeError("qemu exited before offering a pty")
        else:
            raise RuntimeError("qemu did not print its pty")

    def lines(self):
        try:
            with open(self.report_path, encoding="ascii", errors="replace") as f:
                text = f.read()
            # only whole lines: the firmware may be in the middle of one
            return text[: text.rfind("\n") + 1].splitlines()
        except FileNotFoundError:
            return []

    def wait_line(self, pred, timeout, after=0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            ls = self.lines()
            for i, l in enumerate(ls[after:], after):
                if pred(l):
                    return i, l
            time.sleep(0.02)
        return None, None

    def stop(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()


def fields(line):
    return dict(kv.split("=", 1) for kv in line.split()[1:] if "=" in kv)


def ready(fw, link, hello, timeout=10.0):
    """Boot finished and QEMU reads the pty (it notices a new reader within ~1 s)."""
    i, _ = fw.wait_line(lambda l: l == "I ready", timeout)
    if i is None:
        return False
    end = time.monotonic() + timeout
    seq = 0xF000
    while time.monotonic() < end:
        seq = (seq + 1) & 0xFFFF
        link.send(hello(seq))
        until = time.monotonic() + 0.2
        while time.monotonic() < until:
            try:
                r = link.recv(until - time.monotonic())
            except ValueError:
                continue
            if r and r[0] == 0x81 and r[1] == seq:
                link.flush()
                return True
    return False
