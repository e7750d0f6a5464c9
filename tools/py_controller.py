#!/usr/bin/env python3
"""A best-effort 1 kHz hoist drive controller in Python, written from the README and the DBC only:
python-can (interface="socketcand") for the bus, cantools for the signals, the shaft's TOML
config for the trip. It is what an engineer would write in an afternoon to try a controller
against hoistsim, and what the real-time test of the shipped defaults runs.

usage: py_controller.py --host HOST --port PORT --config SHAFT.toml --dbc hoist.dbc
                        [--rate-hz 1000] [--counts-per-rev 8192] [--settle-s 3]

Sequence: drive enabled with the brake applied and the holding torque (0.2 s), brake released,
trapezoidal trip from trip.start_depth1_m to trip.target_depth1_m at trip.acceleration_m_s2
and trip.max_speed_m_s, hold 3 s, brake applied (1.5 s), drive disabled. Control: PD on the
drum encoder (2 rad/s bandwidth on the rigid-body inertia) plus feed-forward: the static
unbalance measured by the wheel load cells, r (T1 - T2), and the rigid-body inertia times the
reference acceleration. Commands carry the alive counter and CRC-8/SAE-J1850 (DBC comments).

Prints one JSON line at the end: {"commands", "done", "cabin1_depth_m", "max_gap_ms",
"late_periods", "plant_safe_status_frames"}; exit code 0 when the trip finished.
"""
import argparse
import gc
import json
import logging
import math
import sys
import time
import tomllib

import can
import cantools


def crc8_sae_j1850(data: bytes) -> int:
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


class Trapezoid:
    """Travel s(t) >= 0 of the rope towards the target, with speed and acceleration."""

    def __init__(self, distance_m: float, a: float, v: float):
        self.d, self.a = distance_m, a
        self.v = min(v, math.sqrt(a * distance_m))
        self.ta = self.v / a
        self.tc = (distance_m - self.v * self.ta) / self.v
        self.end_s = 2 * self.ta + self.tc

    def at(self, t: float):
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
    ap.add_argument("--config", required=True)
    ap.add_argument("--dbc", required=True)
    ap.add_argument("--rate-hz", type=float, default=1000.0)
    ap.add_argument("--counts-per-rev", type=int, default=8192)
    ap.add_argument("--settle-s", type=float, default=3.0)
    a = ap.parse_args()

    # python-can's socketcand reader warns about every message split across two TCP reads.
    logging.getLogger("can").setLevel(logging.ERROR)
    cfg = tomllib.load(open(a.config, "rb"))
    db = cantools.database.load_file(a.dbc)
    cmd_msg = db.get_message_by_name("DriveCommand")

    g = cfg.get("physics", {}).get("gravity_m_s2", 9.81)
    r = cfg["drum"]["diameter_m"] / 2
    shape = cfg["drum"].get("inertia_shape", "ring")
    j = cfg["drum"].get("inertia_kg_m2") or cfg["drum"]["mass_kg"] * r * r * (1.0 if shape == "ring" else 0.5)
    cab = cfg["cabins"]
    depth = cfg["shaft"]["depth_m"]
    rho = cfg["hoist_rope"]["mass_per_length_kg_m"] + cfg["tail_rope"]["mass_per_length_kg_m"]
    m_eq = j / (r * r) + 2 * cab["empty_mass_kg"] + cab.get("payload1_kg", 0) + cab.get("payload2_kg", 0) + rho * depth
    j_eq = m_eq * r * r
    wc = 2.0
    kp, kd = j_eq * wc * wc, 2 * 0.9 * wc * j_eq
    trip = cfg["trip"]
    dist = trip["start_depth1_m"] - trip["target_depth1_m"]  # > 0: cabin 1 rises
    sign = 1.0 if dist > 0 else -1.0
    law = Trapezoid(abs(dist), trip["acceleration_m_s2"], trip["max_speed_m_s"])
    limit = cfg.get("hil", {}).get("max_drive_torque_nm", 3.0e6)

    # tcp_tune: TCP_NODELAY (and quick ACKs), or Nagle's algorithm batches the 1 kHz commands
    # into bursts every few ms.
    bus = can.Bus(interface="socketcand", host=a.host, port=a.port, channel="hoist0", tcp_tune=True)
    ids = {m.frame_id: m for m in db.messages}
    meas = {"count0": None, "count": 0, "speed": 0.0, "t1": None, "t2": None, "depth": float("nan"), "mode": 0}
    safe_frames = 0

    def drain():
        nonlocal safe_frames
        while True:
            m = bus.recv(timeout=0.0)
            if m is None:
                return
            msg = ids.get(m.arbitration_id)
            if msg is None:
                continue
            try:
                s = msg.decode(m.data, decode_choices=False)
            except Exception:
                continue
            if msg.name == "PlantDrum":
                c = s["EncoderCount"]
                if meas["count0"] is None:
                    meas["count0"] = c
                meas["count"] = c
                meas["speed"] = s["DrumSpeed"]
            elif msg.name == "PlantTensions":
                meas["t1"], meas["t2"] = s["Tension1Drum"] * 1e3, s["Tension2Drum"] * 1e3
            elif msg.name == "PlantCabin1":
                meas["depth"] = s["Cabin1Depth"]
            elif msg.name == "PlantStatus":
                meas["mode"] = s["PlantMode"]
                if s["PlantMode"] in (3, 4):
                    safe_frames += 1

    def send(torque, enable, release, alive):
        torque = max(-limit, min(limit, torque))
        data = bytearray(cmd_msg.encode({"TorqueCommand": round(torque), "DriveEnable": int(enable),
                                         "BrakeRelease": int(release), "EmergencyStop": 0,
                                         "AliveCounter": alive % 16, "CommandCrc": 0}))
        data[7] = crc8_sae_j1850(bytes(data[:7]))
        bus.send(can.Message(arbitration_id=cmd_msg.frame_id, data=data, is_extended_id=False))

    # Wait for the plant's first frames (its load cells give the holding torque).
    t_wait = time.monotonic() + 10
    while meas["t1"] is None or meas["count0"] is None:
        drain()
        if time.monotonic() > t_wait:
            print(json.dumps({"error": "no plant frames"}))
            return 3
        time.sleep(0.001)

    gc.disable()  # a collection pause of tens of ms would starve the plant's watchdog
    period = 1.0 / a.rate_hz
    t0 = time.monotonic()
    nxt = t0
    alive = 0
    commands = 0
    late = 0
    max_gap = 0.0
    last = None
    phases = [("enable", 0.2), ("trip", law.end_s), ("settle", a.settle_s), ("brake", 1.5), ("done", 0.2)]
    phase, phase_t0 = 0, t0
    rho_c = cfg["hoist_rope"]["mass_per_length_kg_m"]
    rho_b = cfg["tail_rope"]["mass_per_length_kg_m"]
    hold0 = r * (meas["t1"] - meas["t2"])
    while True:
        now = time.monotonic()
        if now - phase_t0 >= phases[phase][1]:
            phase += 1
            phase_t0 = now
            if phase == len(phases):
                break
        name = phases[phase][0]
        drain()
        if name == "enable":
            # The static unbalance at rest, from the wheel load cells.
            hold0 = r * (meas["t1"] - meas["t2"])
        theta = (meas["count"] - meas["count0"]) * 2 * math.pi / a.counts_per_rev
        if name == "enable":
            send(hold0, True, False, alive)
        elif name in ("trip", "settle", "brake"):
            s, v, acc = law.at(now - phase_t0 if name == "trip" else law.end_s)
            # Moving cabin 1 by s trades hoisting rope for tail rope on both branches.
            hold = hold0 - 2 * g * r * (rho_c - rho_b) * sign * s
            ff = hold + m_eq * r * acc * sign
            u = ff + kp * (sign * s / r - theta) + kd * (sign * v / r - meas["speed"])
            send(u, True, name != "brake", alive)
        else:
            send(0.0, False, False, alive)
        alive += 1
        commands += 1
        if last is not None:
            max_gap = max(max_gap, now - last)
        last = now
        nxt += period
        delay = nxt - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        elif -delay > period:
            late += int(-delay / period)
            nxt = time.monotonic()  # best effort: skip, do not burst
    drain()
    bus.shutdown()
    print(json.dumps({"commands": commands, "done": True, "cabin1_depth_m": meas["depth"],
                      "max_gap_ms": round(max_gap * 1e3, 2), "late_periods": late,
                      "plant_safe_status_frames": safe_frames}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
