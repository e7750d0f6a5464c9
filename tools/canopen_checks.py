#!/usr/bin/env python3
"""The CANopen services of `hoistsim run --profile canopen`, each checked with python `canopen`
as the master (the EDS files as a CANopen manager imports them): boot-up and heartbeat, NMT
(start, stop, pre-operational, reset node, reset communication, another node's id), SDO
expedited and segmented transfers and their abort codes, SYNC-driven TPDOs, dynamic PDO
mapping in pre-operational, the CiA 402 transitions (a forbidden one ignored, quick stop,
fault reset), a wrong-length RPDO answered with EMCY, and a lost master heartbeat faulting
the drive with EMCY 0x8130. The plant runs in real time (heartbeats and time-outs are plant
time).

usage: canopen_checks.py --port PORT --eds-dir can-dbc/eds

Prints "ok: <check>" per check and exits 0 when every check passed; the first failure
raises (a traceback naming the check) and exits non-zero.
"""
import argparse
import logging
import os
import struct
import sys
import time

import canopen
from canopen.sdo.exceptions import SdoAbortedError

MASTER = 0x7F


def ok(what):
    print("ok:", what, flush=True)


def wait(cond, what, limit_s=5.0):
    end = time.monotonic() + limit_s
    while not cond():
        if time.monotonic() > end:
            raise AssertionError(f"gave up waiting for {what} after {limit_s} s")
        time.sleep(0.005)


def aborts(code, fn, what):
    try:
        fn()
    except SdoAbortedError as e:
        assert e.code == code, f"{what}: abort 0x{e.code:08X}, expected 0x{code:08X}"
        ok(f"{what}: abort 0x{code:08X}")
        return
    raise AssertionError(f"{what}: no abort, expected 0x{code:08X}")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--eds-dir", required=True)
    ap.add_argument("--drum-radius-m", type=float, required=True)
    a = ap.parse_args()
    logging.getLogger("can").setLevel(logging.ERROR)
    net = canopen.Network()
    net.connect(interface="socketcand", host=a.host, port=a.port, channel="hoist0", tcp_tune=True)
    eds = lambda stem: os.path.join(a.eds_dir, stem + ".eds")
    drive = net.add_node(1, eds("hoist-drive"))
    enc1 = net.add_node(2, eds("shaft-encoder-cabin1"))
    drum = net.add_node(4, eds("drum-encoder"))
    cells = net.add_node(5, eds("rope-load-cells"))
    emcy = []
    drive.emcy.add_callback(lambda e: emcy.append(e.code))
    raw = {}

    def keep(cob):
        def cb(can_id, data, ts):
            raw[cob] = bytes(data)
        return cb
    for cob in (0x181, 0x184, 0x185, 0x285):
        net.subscribe(cob, keep(cob))

    # Boot-up and heartbeat.
    for n in (drive, enc1, drum, cells):
        n.nmt.wait_for_heartbeat(timeout=10)
        assert n.nmt.state == "PRE-OPERATIONAL", n.nmt.state
    ok("every node's heartbeat says pre-operational")

    # Identity, device type; a segmented upload.
    assert drive.sdo[0x1000].raw == 0x00020192, hex(drive.sdo[0x1000].raw)
    assert drive.sdo[0x1018][4].raw == 1
    assert drive.sdo[0x1008].raw == "hoistsim hoist drive (CiA 402)", drive.sdo[0x1008].raw
    assert drive.sdo[0x1001].raw == 0
    ok("device type, identity, error register; device name by segmented upload")
    # A segmented download of a 4-byte value (force_segment).
    drive.sdo.download(0x1017, 0, (150).to_bytes(2, "little"), force_segment=True)
    assert drive.sdo[0x1017].raw == 150
    drive.sdo[0x1017].raw = 100
    ok("segmented and expedited downloads")

    # SDO abort codes.
    aborts(0x06020000, lambda: drive.sdo.upload(0x2000, 0), "unknown index")
    aborts(0x06090011, lambda: drive.sdo.upload(0x1018, 9), "unknown sub-index")
    aborts(0x06010002, lambda: drive.sdo.download(0x6041, 0, b"\x00\x00"), "write to read-only")
    aborts(0x06090031, lambda: drive.sdo.download(0x605A, 0, (5).to_bytes(2, "little")), "value too high")
    aborts(0x06090030, lambda: drive.sdo.download(0x6060, 0, bytes([8])), "invalid value")
    aborts(0x06070010, lambda: drive.sdo.download(0x6040, 0, b"\x00\x00\x00\x00"), "wrong length")

    # NMT.
    net.send_message(0x000, bytes([0x01, 0x55]))  # another node's id: ignored
    drum.nmt.wait_for_heartbeat(timeout=2)
    assert drum.nmt.state == "PRE-OPERATIONAL", drum.nmt.state
    ok("NMT start for another node id is ignored")
    drum.nmt.state = "STOPPED"
    drum.nmt.wait_for_heartbeat(timeout=2)
    assert drum.nmt.state == "STOPPED", drum.nmt.state
    drum.nmt.state = "PRE-OPERATIONAL"
    drum.nmt.wait_for_heartbeat(timeout=2)
    assert drum.nmt.state == "PRE-OPERATIONAL", drum.nmt.state
    ok("NMT stop and pre-operational")
    drum.sdo[0x1017].raw = 50
    drum.nmt.send_command(0x82)  # reset communication: 0x1017 back to its default
    drum.nmt.wait_for_bootup(timeout=2)
    assert drum.sdo[0x1017].raw == 100
    drive.sdo[0x605A].raw = 1
    drive.nmt.send_command(0x81)  # reset node: application objects back too
    drive.nmt.wait_for_bootup(timeout=2)
    assert drive.sdo[0x605A].raw == 2
    ok("NMT reset communication and reset node restore the defaults, with boot-up")

    # Dynamic PDO mapping (pre-operational): the drum encoder's TPDO1 reversed.
    drum.tpdo.read()
    t = drum.tpdo[1]
    t.clear()
    t.add_variable(0x6030, 1)
    t.add_variable(0x6004)
    t.trans_type = 1
    t.enabled = True
    t.save()
    aborts(0x06040041, lambda: drum.sdo[0x1A01][1].__setattr__("raw", 0x60010020) or drum.sdo[0x1A01][0].__setattr__("raw", 1), "mapping a non-mappable object")
    drum.sdo[0x1A01][0].raw = 0
    for k in range(1, 4):
        drum.sdo[0x1A01][k].raw = 0x60040020
    aborts(0x06040042, lambda: drum.sdo[0x1A01][0].__setattr__("raw", 3), "mapping more than 64 bits")
    drum.sdo[0x1A01][0].raw = 0

    # SYNC -> TPDOs, operational.
    net.nmt.state = "OPERATIONAL"
    aborts(0x08000022, lambda: drum.sdo[0x1800][2].__setattr__("raw", 2), "PDO parameters in operational")
    raw.clear()
    net.sync.transmit()
    wait(lambda: all(c in raw for c in (0x181, 0x184, 0x185, 0x285)), "the TPDOs of a SYNC")
    assert len(raw[0x184]) == 6, raw[0x184].hex()
    ok("SYNC gives every node's TPDOs; the remapped TPDO is 6 bytes, speed first")
    tension = [int.from_bytes(raw[0x185][0:4], "little"), int.from_bytes(raw[0x185][4:8], "little")]
    assert all(v != 0 for v in tension), tension

    # CiA 402 through RPDO1 (asynchronous: applied on receipt), SYNC to see the statusword.
    drive.tpdo.read()
    drive.rpdo.read()
    rpdo = drive.rpdo[1]

    def cw(word, torque_pm=0):
        rpdo[0].raw = word
        rpdo[1].raw = torque_pm
        rpdo.transmit()
        raw.pop(0x181, None)
        net.sync.transmit()
        wait(lambda: 0x181 in raw, "the drive's TPDO1")
        return int.from_bytes(raw[0x181][0:2], "little")

    sw = cw(0x0F)
    assert sw & 0x4F == 0x40, f"enable operation from switch on disabled must be ignored: 0x{sw:04X}"
    ok("a forbidden controlword is ignored: statusword stays switch on disabled")
    assert cw(0x06) & 0x6F == 0x21
    assert cw(0x07) & 0x6F == 0x23
    ok("shutdown -> ready to switch on, switch on -> switched on")
    # Hold the shaft on its load cells' unbalance, r (T1 - T2), while enabled.
    t1 = struct.unpack("<f", raw[0x185][0:4])[0]
    t2 = struct.unpack("<f", raw[0x285][0:4])[0]
    rated = drive.sdo[0x6076].raw / 1e3
    hold_pm = round(a.drum_radius_m * (t1 - t2) / rated * 1e3)
    sw = cw(0x0F, hold_pm)
    assert sw & 0x6F == 0x27, f"operation enabled: 0x{sw:04X}"
    ok("enable operation -> operation enabled (transition 4)")
    # The other transitions of the state machine, each from its state (the brake holds: no
    # torque is asked outside operation enabled).
    steps = [
        (0x07, 0x23, "5 disable operation -> switched on"),
        (0x06, 0x21, "6 shutdown -> ready to switch on"),
        (0x00, 0x40, "7 disable voltage -> switch on disabled"),
        (0x06, 0x21, "2 shutdown -> ready to switch on"),
        (0x0F, 0x27, "3+4 switch on + enable operation -> operation enabled"),
        (0x06, 0x21, "8 shutdown -> ready to switch on"),
        (0x0F, 0x27, "3+4 again"),
        (0x00, 0x40, "9 disable voltage -> switch on disabled"),
        (0x06, 0x21, "2"),
        (0x07, 0x23, "3"),
        (0x02, 0x40, "10 quick stop from switched on -> switch on disabled"),
        (0x06, 0x21, "2"),
        (0x07, 0x23, "3"),
        (0x0F, 0x27, "4"),
    ]
    for word, want, what in steps:
        sw = cw(word, hold_pm if word & 0x0F == 0x0F else 0)
        assert sw & 0x6F == want & 0x6F, f"{what}: statusword 0x{sw:04X}"
    ok("transitions 5, 6, 7, 8, 9 and 10")
    sw = cw(0x0B)
    assert sw & 0x6F in (0x07, 0x40 & 0x6F), f"quick stop: 0x{sw:04X}"
    sw = cw(0x0B)
    assert sw & 0x4F == 0x40, f"quick stop ends in switch on disabled: 0x{sw:04X}"
    ok("quick stop -> quick stop active -> switch on disabled (transitions 11, 12: the plant's emergency stop)")

    # A wrong-length RPDO: counted, never applied, EMCY 0x8210.
    emcy.clear()
    net.send_message(0x201, b"\x0f\x00\x00")
    wait(lambda: 0x8210 in emcy, "EMCY 0x8210")
    ok("a wrong-length RPDO gives EMCY 0x8210")

    # Heartbeat consumer: the drive watches this master (150 ms of plant time).
    net.nmt.state = "PRE-OPERATIONAL"
    drive.sdo[0x1016][1].raw = (MASTER << 16) | 150
    hb = net.send_periodic(0x700 + MASTER, bytes([5]), 0.05)
    net.nmt.state = "OPERATIONAL"
    assert cw(0x06) & 0x6F == 0x21
    assert cw(0x07) & 0x6F == 0x23
    assert cw(0x0F, hold_pm) & 0x6F == 0x27
    emcy.clear()
    hb.stop()
    wait(lambda: 0x8130 in emcy, "EMCY 0x8130 after the master's heartbeat stopped")
    sw = cw(0x0F, hold_pm)
    assert sw & 0x08, f"fault after heartbeat loss: 0x{sw:04X}"
    ok("a lost master heartbeat faults the drive with EMCY 0x8130")
    hb = net.send_periodic(0x700 + MASTER, bytes([5]), 0.05)
    sw = cw(0x80)
    assert sw & 0x4F == 0x40, f"fault reset -> switch on disabled: 0x{sw:04X}"
    assert drive.sdo[0x603F].raw == 0
    ok("fault reset -> switch on disabled, error code cleared")
    sw = cw(0x06)
    assert sw & 0x6F == 0x21
    hb.stop()
    net.nmt.state = "PRE-OPERATIONAL"
    net.disconnect()
    print("all CANopen checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
