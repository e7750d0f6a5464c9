#!/usr/bin/env python3
"""A stock python-can client against hoistsim's socketcand server (no kernel CAN needed).

usage: socketcand_client.py HOST PORT DBC [--frames N] [--torque NM] [--count K]

Receives N frames and decodes every one it knows with cantools, then sends K DriveCommand
frames (alive counter 0.., CRC-8/SAE-J1850 over bytes 0-6) with the given torque, drive
enabled and brake released. Prints one JSON line: {"received": N, "decoded": {name: count},
"last": {signal: value}}.
"""
import argparse
import json
import time

import can
import cantools


def crc8_sae_j1850(data: bytes) -> int:
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def command(db, torque_nm: float, alive: int) -> can.Message:
    msg = db.get_message_by_name("DriveCommand")
    data = bytearray(msg.encode({"TorqueCommand": torque_nm, "DriveEnable": 1, "BrakeRelease": 1,
                                 "EmergencyStop": 0, "AliveCounter": alive % 16, "CommandCrc": 0}))
    data[7] = crc8_sae_j1850(bytes(data[:7]))
    return can.Message(arbitration_id=msg.frame_id, data=data, is_extended_id=False)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("host")
    ap.add_argument("port", type=int)
    ap.add_argument("dbc")
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--torque", type=float, default=0.0)
    ap.add_argument("--count", type=int, default=1)
    a = ap.parse_args()
    db = cantools.database.load_file(a.dbc)
    bus = can.Bus(interface="socketcand", host=a.host, port=a.port, channel="hoist0")
    decoded, last, n = {}, {}, 0
    deadline = time.time() + 20
    while n < a.frames and time.time() < deadline:
        m = bus.recv(timeout=1.0)
        if m is None:
            continue
        n += 1
        try:
            msg = db.get_message_by_frame_id(m.arbitration_id)
        except KeyError:
            continue
        last.update(msg.decode(m.data, decode_choices=False))
        decoded[msg.name] = decoded.get(msg.name, 0) + 1
    for k in range(a.count):
        bus.send(command(db, a.torque, k))
    bus.shutdown()
    print(json.dumps({"received": n, "decoded": decoded, "last": last}))


if __name__ == "__main__":
    main()
