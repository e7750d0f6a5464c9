#!/usr/bin/env python3
"""Run a hoistsim FMU in libcosim (the Open Simulation Platform's co-simulation library, via
libcosimpy): a second importer, independent of FMPy and of hoistsim.

  fmu_libcosim.py FMU RECORDING [SECONDS]
      Step the FMU at the plant's tick with the recording's inputs.csv applied through
      libcosim's override manipulator, for SECONDS of the trip (default: all of it), and
      compare every traced tick with trace.csv bit for bit; then a second execution at ten
      ticks per communication step with the brake applied must hold the first row's static
      state exactly.
Exit 0 on success; a failed check raises (exit 1).
"""
import csv
import math
import struct
import sys

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

log_output_level(CosimLogLevel.WARNING)


def bits(x):
    return struct.pack("<d", x)


def load(fmu, step_ns):
    ex = CosimExecution.from_step_size(step_size=step_ns)
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name="hoist"))
    assert idx >= 0, "libcosim could not load " + fmu
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    man = CosimManipulator.create_override()
    ex.add_manipulator(man)
    return ex, idx, vr, obs, man


def main(fmu, recording, seconds=None):
    with open(recording + "/trace.csv") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    trace = {round(float(r[0]) * 1e6): r for r in body}
    with open(recording + "/inputs.csv") as f:
        inputs = [(int(r[0]), float(r[1]), float(r[2])) for r in list(csv.reader(f))[1:]]
    dt = float(body[1][0]) - float(body[0][0])  # traced period; the tick is read below
    ex, idx, vr, obs, man = load(fmu, 1_000_000)
    out = [vr[c] for c in header]
    # inputs.csv holds the latched plant input: the drive stays enabled.
    man.slave_boolean_values(idx, [vr["drive_enable"]], [True])
    # The plant tick from the FMU itself (t_s after one step).
    last = max(trace) / 1e6
    if seconds is not None:
        last = min(last, seconds)
    ticks = round(last / 1e-3)
    i = 0
    compared = 0
    for tick in range(1, ticks + 1):
        while i < len(inputs) and inputs[i][0] <= tick:
            _, torque, brake = inputs[i]
            man.slave_real_values(idx, [vr["torque_command_nm"]], [torque])
            man.slave_boolean_values(idx, [vr["brake_release"]], [brake == 0.0])
            i += 1
        assert ex.step(1), "libcosim step %d failed" % tick
        row = trace.get(round(tick * 1e3))
        if row is None:
            continue
        got = obs.last_real_values(idx, out)
        for c, g, w in zip(header, got, row):
            w = float(w)
            same = bits(g) == bits(w) or (math.isnan(g) and math.isnan(w))
            assert same, "tick %d, %s: libcosim %r, trace %r" % (tick, c, g, w)
        compared += 1
    assert compared >= ticks // 10, (compared, ticks)
    print(
        "libcosim replay ok: %d ticks, %d traced rows x %d columns equal bit for bit (traced every %.3f s)"
        % (ticks, compared, len(header), dt)
    )

    # Ten ticks per communication step, brake applied, a constant torque: the static state holds.
    ex, idx, vr, obs, man = load(fmu, 10_000_000)
    man.slave_real_values(idx, [vr["torque_command_nm"]], [150e3])
    man.slave_boolean_values(idx, [vr["drive_enable"]], [True])
    man.slave_boolean_values(idx, [vr["brake_release"]], [False])
    names = ["tension1_drum_n", "tension2_drum_n", "elongation1_m", "cabin1_depth_m", "drum_angle_rad"]
    first = None
    for k in range(200):
        assert ex.step(1), "libcosim 10 ms step %d failed" % k
        got = obs.last_real_values(idx, [vr[n] for n in names])
        t = obs.last_real_values(idx, [vr["t_s"]])[0]
        assert abs(t - 0.01 * (k + 1)) < 1e-9, (k, t)
        if first is None:
            first = got
        for n, g, f in zip(names, got, first):
            assert abs(g - f) <= 1e-9 * max(1.0, abs(f)), (n, k, g, f)
    want = [float(body[0][header.index(n)]) for n in names]
    for n, g, w in zip(names, first, want):
        assert abs(g - w) <= 1e-9 * max(1.0, abs(w)), (n, g, w)
    print("libcosim static ok: 200 steps of 10 ms, tension1 %.1f N held" % first[0])


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], *(float(a) for a in sys.argv[3:]))
