#!/usr/bin/env python3
"""The Python `canopen` library's CiA 402 master (BaseNode402) driving `hapbrake emulate
--protocol slcan` over python-can's `slcan` interface on the emulator's pty: an
independent peer for the emulated drives.

    master402.py --pty /dev/pts/N --eds crates/hw/eds/cia402-generic.eds [--fault-node 2]

Checks (each failure is one line on stdout and exit 1; success prints a JSON summary and
exits 0): the adapter's V and N answers (python-can's get_version / get_serial_number),
device type, device name 0x1008 (a segmented upload), identity 0x1018, CiA 301
abort codes (missing sub-index, wrong length), the PDO configuration read back as written
(TPDO1/RPDO1 remapped, TPDO3/4 disabled), Operation enabled through the controlword in
RPDO1 with SYNC-driven TPDOs, the target torque applied (0x6077), and with --fault-node:
its EMCY, its Fault state and its torque released to 0.
"""

import argparse
import json
import sys
import time

import can
import canopen
from canopen.sdo.exceptions import SdoAbortedError

FAILURES = []


def check(cond, what):
    if not cond:
        FAILURES.append(what)
        print("FAIL: " + what, flush=True)
    return cond


def abort_code(fn):
    try:
        fn()
    except SdoAbortedError as e:
        return e.code
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pty", required=True)
    ap.add_argument("--eds", required=True)
    ap.add_argument("--nodes", default="1,2")
    ap.add_argument("--fault-node", type=int, default=None)
    a = ap.parse_args()
    ids = [int(n) for n in a.nodes.split(",")]

    # python-can's slcan interface opens the adapter with C, S8, an empty line and O; ask
    # its V and N before canopen's notifier thread starts reading the port (CAN232 manual:
    # both "always active")
    bus = can.Bus(interface="slcan", channel=a.pty, bitrate=1000000, sleep_after_open=0.1)
    hw_sw = bus.get_version(1.0)
    serial_no = bus.get_serial_number(1.0)
    net = canopen.Network(bus)
    net.connect()
    nodes = []
    for i in ids:
        n = canopen.BaseNode402(i, a.eds)
        net.add_node(n)
        n.sdo.RESPONSE_TIMEOUT = 1.0
        nodes.append(n)
    summary = {}
    try:
        check(None not in hw_sw, f"adapter: no answer to V ({hw_sw})")
        check(serial_no is not None and len(serial_no) == 4, f"adapter: N answered {serial_no!r}")
        summary["adapter"] = {"version": list(hw_sw), "serial": serial_no}
        net.nmt.state = "PRE-OPERATIONAL"  # broadcast
        time.sleep(0.05)
        for n in nodes:
            s = {}
            s["device_type"] = n.sdo[0x1000].raw
            check(s["device_type"] & 0xFFFF == 402, f"node {n.id}: device type {s['device_type']:#x}")
            s["name"] = n.sdo[0x1008].raw  # VISIBLE_STRING: segmented upload
            check(len(s["name"]) > 4, f"node {n.id}: device name {s['name']!r}")
            s["identity"] = [n.sdo[0x1018][k].raw for k in range(1, 5)]
            s["error_register"] = n.sdo[0x1001].raw
            code = abort_code(lambda: n.sdo.upload(0x1018, 5))
            check(code == 0x06090011, f"node {n.id}: 0x1018:5 aborted with {code}, expected 0x06090011")
            code = abort_code(lambda: n.sdo.download(0x6060, 0, b"\x0a\x00\x00\x00"))
            check(code in (0x06070010, 0x06070012), f"node {n.id}: 4 bytes to 0x6060 aborted with {code}")
            code = abort_code(lambda: n.sdo.upload(0x2345, 0))
            check(code == 0x06020000, f"node {n.id}: 0x2345 aborted with {code}")

            # PDO configuration: read, remap, save, read back
            n.tpdo.read()
            n.rpdo.read()
            t1 = [(v.index, v.subindex) for v in n.tpdo[1]]
            check(t1 == [(0x6041, 0), (0x6064, 0)], f"node {n.id}: TPDO1 at boot maps {t1}")
            check(n.tpdo[3].enabled, f"node {n.id}: TPDO3 is not valid at boot")
            n.tpdo[1].clear()
            n.tpdo[1].add_variable(0x6041)
            n.tpdo[1].add_variable(0x6064)
            n.tpdo[1].trans_type = 1
            n.tpdo[1].enabled = True
            n.tpdo[2].clear()
            n.tpdo[2].add_variable(0x6077)
            n.tpdo[2].trans_type = 1
            n.tpdo[2].enabled = True
            for k in (3, 4):
                n.tpdo[k].enabled = False
            n.tpdo.save()
            n.rpdo[1].clear()
            n.rpdo[1].add_variable(0x6040)
            n.rpdo[1].add_variable(0x6071)
            n.rpdo[1].trans_type = 1
            n.rpdo[1].enabled = True
            n.rpdo.save()
            # read back from the drive by SDO
            back = {
                "tpdo2": [n.sdo[0x1A01][k].raw for k in range(1, n.sdo[0x1A01][0].raw + 1)],
                "tpdo3_cob": n.sdo[0x1802][1].raw,
                "tpdo4_cob": n.sdo[0x1803][1].raw,
                "rpdo1": [n.sdo[0x1600][k].raw for k in range(1, n.sdo[0x1600][0].raw + 1)],
            }
            check(back["tpdo2"] == [0x60770010], f"node {n.id}: TPDO2 reads back {back['tpdo2']}")
            check(back["tpdo3_cob"] & 0x80000000 != 0, f"node {n.id}: TPDO3 still valid: {back['tpdo3_cob']:#x}")
            check(back["rpdo1"] == [0x60400010, 0x60710010], f"node {n.id}: RPDO1 reads back {back['rpdo1']}")
            s["pdo_readback"] = back
            n.sdo[0x6060].raw = 10
            n.setup_402_state_machine(read_pdos=False)
            summary[n.id] = s

        net.sync.start(0.002)
        net.nmt.state = "OPERATIONAL"
        for n in nodes:
            n.nmt.state = "OPERATIONAL"
            n.rpdo[1]["Controlword"].raw = 0
            n.rpdo[1]["Target torque"].raw = 0
            n.rpdo[1].start(0.002)
        time.sleep(0.05)
        for n in nodes:
            n.state = "OPERATION ENABLED"
            summary[n.id]["state"] = n.state
            check(n.state == "OPERATION ENABLED", f"node {n.id}: state {n.state}")
        for n in nodes:
            n.rpdo[1]["Target torque"].raw = 300
        time.sleep(0.1)
        for n in nodes:
            applied = n.sdo[0x6077].raw
            summary[n.id]["torque_actual"] = applied
            check(applied == 300, f"node {n.id}: torque actual {applied} after a 300 permille target")
            check(n.tpdo[2]["Torque actual value"].raw == 300, f"node {n.id}: TPDO2 torque {n.tpdo[2]['Torque actual value'].raw}")
        if a.fault_node is not None:
            n = next(x for x in nodes if x.id == a.fault_node)
            e = n.emcy.wait(0x2310, timeout=10.0)
            check(e is not None, f"node {n.id}: no EMCY 0x2310")
            if e is not None:
                summary[n.id]["emcy"] = {"code": e.code, "register": e.register}
                check(e.register & 0x01 != 0, f"node {n.id}: EMCY register {e.register:#x} without bit 0")
            time.sleep(0.05)
            check(n.state == "FAULT", f"node {n.id}: state {n.state} after the EMCY")
            released = n.sdo[0x6077].raw
            check(released == 0, f"node {n.id}: torque {released} in Fault")
            check(n.sdo[0x1001].raw & 0x01 != 0, f"node {n.id}: 0x1001 without the generic bit in Fault")
            summary[n.id]["torque_in_fault"] = released
            other = next(x for x in nodes if x.id != a.fault_node)
            check(other.state == "OPERATION ENABLED", f"node {other.id}: {other.state} while node {n.id} is in Fault")
        for n in nodes:
            n.rpdo[1]["Target torque"].raw = 0
            n.rpdo[1].stop()
        net.sync.stop()
    finally:
        net.disconnect()  # shuts the bus down: python-can sends C
    print(json.dumps({"ok": not FAILURES, "failures": FAILURES, "nodes": summary}), flush=True)
    sys.exit(1 if FAILURES else 0)


if __name__ == "__main__":
    main()
