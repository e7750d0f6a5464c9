#!/usr/bin/env python3
"""A stock CANopen master (python `canopen`, its EDS import, python-can's socketcand interface)
that drives a hoist trip against `hoistsim run --profile canopen`, using nothing of hoistsim
but the shipped EDS files and the shaft's TOML config: what a PLC's CANopen manager does.

usage: canopen_master.py (--port PORT | --socketcan IFACE) --config SHAFT.toml --eds-dir can-dbc/eds
                         [--host 127.0.0.1] [--lockstep] [--rate-hz 1000]
                         [--target-depth1-m M] [--settle-s 3]

Boot: wait for the drive's heartbeat, NMT pre-operational, SDO configuration (mode of operation
10 = cyclic synchronous torque, quick stop option, the drive's consumer heartbeat time for this
master, the PDO mapping read back over SDO), NMT start. Cycle: RPDO1 (controlword, target torque
in per mille of 0x6076), then SYNC; the nodes answer with their TPDOs; the master's heartbeat
every 100 ms (counted in cycles of --rate-hz). CiA 402: shutdown, switch on, enable operation
with the holding torque from the load cells and controlword bit 14 (hoistsim's "hold the brake") for 0.2 s, the trip (PD on
the drum's position actual value plus feed-forward, as tools/py_controller.py), settle, bit 14
again for 1.5 s while the brake engages, disable operation, shutdown.

--lockstep: the plant steps once per SYNC; the master waits for the drive's last TPDO of each
SYNC. Otherwise the master paces itself at --rate-hz against the plant's real-time loop.

Prints one JSON line: {"cycles", "done", "cabin1_depth_m", "statusword", "emcy"}; exit 0
when the trip finished with the drive never in fault.
"""
import argparse
import gc
import json
import logging
import math
import os
import sys
import threading
import time
import tomllib

import canopen

MASTER_ID = 0x7F
KINDS = [("drive", "hoist-drive"), ("enc1", "shaft-encoder-cabin1"), ("enc2", "shaft-encoder-cabin2"),
         ("drum", "drum-encoder"), ("cells", "rope-load-cells")]


class Trapezoid:
    """Travel s(t) >= 0 towards the target, with speed and acceleration."""

    def __init__(self, distance_m, a, v):
        self.d, self.a = distance_m, a
        self.v = min(v, math.sqrt(a * distance_m))
        self.ta = self.v / a
        self.tc = (distance_m - self.v * self.ta) / self.v
        self.end_s = 2 * self.ta + self.tc

    def at(self, t):
        ta, tc, a, v = self.ta, self.tc, self.a, self.v
        if t <= 0:
            return 0.0, 0.0, 0.0
        if t < ta:
            return 0.5 * a * t * t, a * t, a
        if t < ta + tc:
            return 0.5 * a * ta * ta + v * (t - ta), v, 0.0
        if t < self.end_s:
            r = self.end_s - t
            return self.d - 0.5 * a * r * r, a * r, -a
        return self.d, 0.0, 0.0


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=29536)
    ap.add_argument("--socketcan", metavar="IFACE",
                    help="a SocketCAN interface (e.g. vcan0) instead of socketcand")
    ap.add_argument("--config", required=True)
    ap.add_argument("--eds-dir", required=True)
    ap.add_argument("--lockstep", action="store_true")
    ap.add_argument("--rate-hz", type=float, default=1000.0)
    ap.add_argument("--target-depth1-m", type=float)
    ap.add_argument("--settle-s", type=float, default=3.0)
    ap.add_argument("--consumer-ms", type=int, default=500,
                    help="the drive's heartbeat time-out for this master (plant time), ms")
    a = ap.parse_args()
    logging.getLogger("can").setLevel(logging.ERROR)
    cfg = tomllib.load(open(a.config, "rb"))
    co = cfg.get("canopen", {})
    ids = {"drive": co.get("drive_node_id", 1), "enc1": co.get("shaft_encoder1_node_id", 2),
           "enc2": co.get("shaft_encoder2_node_id", 3), "drum": co.get("drum_encoder_node_id", 4),
           "cells": co.get("load_cells_node_id", 5)}

    net = canopen.Network()
    if a.socketcan:
        net.connect(interface="socketcan", channel=a.socketcan)
    else:
        net.connect(interface="socketcand", host=a.host, port=a.port, channel="hoist0", tcp_tune=True)
    nodes = {}
    for key, stem in KINDS:
        nodes[key] = net.add_node(ids[key], os.path.join(a.eds_dir, stem + ".eds"))
    drive = nodes["drive"]
    emcys = []
    drive.emcy.add_callback(lambda e: emcys.append(e.code))

    drive.nmt.wait_for_heartbeat(timeout=10)
    net.nmt.state = "PRE-OPERATIONAL"
    # SDO configuration, as a CANopen manager's boot-up does.
    name = drive.sdo[0x1008].raw
    drive.sdo[0x6060].raw = 10
    drive.sdo[0x605A].raw = 2
    drive.sdo[0x1016][1].raw = (MASTER_ID << 16) | a.consumer_ms
    rated_nm = drive.sdo[0x6076].raw / 1e3
    cpr = nodes["drum"].sdo[0x6001].raw
    for n in nodes.values():
        n.tpdo.read()  # the mapping as the node has it, over SDO
    drive.rpdo.read()

    fb = {"sw": 0, "pos": None, "vel": 0, "t": [None] * 4, "depth": float("nan"), "tick": threading.Event()}

    def on_drive1(m):
        fb["sw"] = m[0].raw
        fb["pos"] = m[2].raw

    def on_drive2(m):
        fb["vel"] = m[0].raw
        fb["tick"].set()  # the drive's last TPDO of a SYNC

    def on_cells(k):
        def cb(m):
            fb["t"][2 * k], fb["t"][2 * k + 1] = m[0].raw, m[1].raw
        return cb

    def on_enc1(m):
        fb["depth"] = m[0].raw * 1e-6  # 0x6005:1 = 1000 nm steps

    drive.tpdo[1].add_callback(on_drive1)
    drive.tpdo[2].add_callback(on_drive2)
    nodes["cells"].tpdo[1].add_callback(on_cells(0))
    nodes["cells"].tpdo[2].add_callback(on_cells(1))
    nodes["enc1"].tpdo[1].add_callback(on_enc1)
    rpdo = drive.rpdo[1]
    net.nmt.state = "OPERATIONAL"

    g = cfg.get("physics", {}).get("gravity_m_s2", 9.81)
    r = cfg["drum"]["diameter_m"] / 2
    shape = cfg["drum"].get("inertia_shape", "ring")
    j = cfg["drum"].get("inertia_kg_m2") or cfg["drum"]["mass_kg"] * r * r * (1.0 if shape == "ring" else 0.5)
    cab = cfg["cabins"]
    depth = cfg["shaft"]["depth_m"]
    rho_c = cfg["hoist_rope"]["mass_per_length_kg_m"]
    rho_b = cfg["tail_rope"]["mass_per_length_kg_m"]
    m_eq = j / (r * r) + 2 * cab["empty_mass_kg"] + cab.get("payload1_kg", 0) + cab.get("payload2_kg", 0) \
        + (rho_c + rho_b) * depth
    j_eq = m_eq * r * r
    # The loop's bandwidth, 2 rad/s, lowered at slow cycle rates: the velocity gain acts on
    # the drum alone first (its own mode against the ropes), one cycle late and held for a
    # cycle, so it is kept to kd * dt / J_drum <= 0.25 (at 50 Hz on the paper's shaft 2.0
    # would oscillate the drum into rope slip; at 1 kHz it is 0.1).
    wc = min(2.0, 0.25 * j / (2 * 0.9 * j_eq / a.rate_hz))
    kp, kd = j_eq * wc * wc, 2 * 0.9 * wc * j_eq
    trip = cfg["trip"]
    target = a.target_depth1_m if a.target_depth1_m is not None else trip["target_depth1_m"]
    dist = trip["start_depth1_m"] - target
    sign = 1.0 if dist > 0 else -1.0
    law = Trapezoid(abs(dist), trip["acceleration_m_s2"], trip["max_speed_m_s"])
    limit_pm = drive.sdo[0x6072].raw
    dt = 1.0 / a.rate_hz
    # The master's heartbeat every 100 ms whatever the cycle rate (at least every cycle).
    hb_every = max(1, round(0.1 * a.rate_hz))

    cycles = 0
    pos0 = None
    hold0 = 0.0

    def cycle(cw, torque_nm):
        nonlocal cycles
        pm = max(-limit_pm, min(limit_pm, round(torque_nm / rated_nm * 1e3)))
        rpdo[0].raw = cw
        rpdo[1].raw = pm
        rpdo.transmit()
        if cycles % hb_every == 0:
            net.send_message(0x700 + MASTER_ID, bytes([5]))
        fb["tick"].clear()
        net.sync.transmit()
        cycles += 1
        if a.lockstep:
            if not fb["tick"].wait(5.0):
                raise SystemExit(json.dumps({"error": "no TPDO after a SYNC", "cycles": cycles}))
        else:
            time.sleep(max(0.0, t_next[0] - time.monotonic()))
            t_next[0] += dt

    t_next = [time.monotonic()]
    gc.disable()
    # Cycle until every TPDO the law needs has arrived (the load cells give the holding
    # torque): in lockstep the first SYNC does it, in real time it may take a few periods.
    for _ in range(int(2 * a.rate_hz)):
        cycle(0x06, 0.0)
        if None not in fb["t"] and fb["pos"] is not None and cycles >= 3:
            break
    else:
        print(json.dumps({"error": "no TPDOs from the drive and the load cells", "cycles": cycles}))
        return 3
    hold0 = r * (fb["t"][0] - fb["t"][2])
    pos0 = fb["pos"]
    cycle(0x06, hold0)
    cycle(0x07, hold0)
    # Operation enabled with controlword bit 14 (hoistsim's manufacturer-specific "hold the
    # brake"): the drive holds the shaft against the applied brake for 0.2 s before it lifts.
    for _ in range(int(0.2 * a.rate_hz)):
        cycle(0x400F, hold0)
    if fb["sw"] & 0x6F != 0x27:
        print(json.dumps({"error": "operation not enabled", "statusword": fb["sw"], "emcy": emcys}))
        return 2
    n_trip = int(round((law.end_s + a.settle_s) * a.rate_hz))
    n_brake = int(1.5 * a.rate_hz)
    for k in range(n_trip + n_brake):
        t = k * dt
        s, v, acc = law.at(min(t, law.end_s))
        theta = (fb["pos"] - pos0) * 2 * math.pi / cpr
        omega = fb["vel"] * 2 * math.pi / cpr
        hold = hold0 - 2 * g * r * (rho_c - rho_b) * sign * s
        u = hold + m_eq * r * acc * sign + kp * (sign * s / r - theta) + kd * (sign * v / r - omega)
        # After the trip and the settling: the brake applies while the drive still holds
        # (1.5 s, the brake's dead time and rise), then operation is disabled.
        cycle(0x0F if k < n_trip else 0x400F, u)
        if fb["sw"] & 0x08:
            break
    for _ in range(int(0.2 * a.rate_hz)):
        cycle(0x07, 0.0)  # disable operation: torque off, the brake holds
    for _ in range(int(0.2 * a.rate_hz)):
        cycle(0x06, 0.0)
    gc.enable()
    fault = bool(fb["sw"] & 0x08)
    net.disconnect()
    print(json.dumps({"cycles": cycles, "done": not fault, "cabin1_depth_m": fb["depth"],
                      "statusword": fb["sw"], "device": name, "emcy": emcys}))
    return 0 if not fault else 1


if __name__ == "__main__":
    sys.exit(main())
