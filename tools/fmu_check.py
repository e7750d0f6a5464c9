#!/usr/bin/env python3
"""Check a hoistsim FMU with FMPy (an importer independent of hoistsim).

  fmu_check.py validate FMU
      FMPy's model-description validation; fails on any finding.
  fmu_check.py static FMU CHECK_OUTPUT TENSION_TOL_N [SECONDS]
      Constant torque command, drive enabled, brake applied (not released), FMPy's simulate_fmu: every output stays at the
      static equilibrium `hoistsim check` printed (CHECK_OUTPUT: its text) and does not move.
  fmu_check.py replay FMU RECORDING
      Step the FMU tick by tick with the recording's inputs.csv; every traced tick of the
      FMU's outputs must equal trace.csv bit for bit (every column).
  fmu_check.py refusals FMU
      A negative step, a step from a point the instance is not at, a bad parameter, a torque
      out of range and a late parameter change are refused with fmi2Error and a logged
      message naming the rule; the instance stays usable after a refused call.
  fmu_check.py faults FMU
      FMPy's simulate_fmu with the fault inputs as inputs: brake_remaining steps from 1 to
      0.5 at 0.5 s and the brake's torque halves from then on; load_cell1_drum_offset_n
      steps to 2 kN and only that load cell's reading moves, by 2 kN.
  fmu_check.py fmi3 FMU2 FMU3
      The FMI 3.0 FMU (hoistsim fmu --fmi-version 3) validates, and FMPy's simulate_fmu
      gives the same outputs from it as from the FMI 2.0 FMU of the same shaft, bit for bit:
      from start time 2 s, steps of 0.7 ticks, the Boolean inputs enabling the drive and
      releasing the brake, a brake fade at 0.6 s.
  fmu_check.py offgrid FMU
      FMPy's simulate_fmu from start time 10 s with a step that is not a whole number of
      ticks and a stop time off every grid: it completes, and the plant (the ticks that end
      inside the run) equals a run from 0 on the tick grid, bit for bit.
Exit 0 on success; a failed check raises (exit 1) with what differed.
"""
import csv
import math
import re
import struct
import sys

from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
)
from fmpy import calloc, free

LOG = []


def _logger(env, name, status, category, message):
    LOG.append((status, category.decode(), message.decode()))


CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.logger = fmi2CallbackLoggerTYPE(_logger)
CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(free)


def bits(x):
    return struct.pack("<d", x)


def open_slave(fmu):
    md = read_model_description(fmu)
    unzipdir = extract(fmu)
    s = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzipdir,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="hoist",
    )
    try:
        s.instantiate(callbacks=CALLBACKS, loggingOn=False)
    except Exception:
        sys.exit("instantiation failed; the FMU logged: %r" % LOG)
    s.setupExperiment(startTime=0.0)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return md, s, vr


def validate(fmu):
    from fmpy.validation import validate_fmu

    problems = validate_fmu(fmu)
    assert not problems, problems
    md = read_model_description(fmu)
    assert md.fmiVersion == "2.0" and md.coSimulation is not None
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.unit is None or v.unit in units, (v.name, v.unit)
    print("validate ok:", len(md.modelVariables), "variables,", len(units), "units")


def check_values(text):
    """The trip-start block of `hoistsim check`: per branch (tension N, elongation m)."""
    start = text.index("At the trip start")
    block = text[start : text.index("At the trip end")]
    got = re.findall(
        r"branch (\d): end mass [\d.]+ kg, static tension at wheel ([\d.]+) kN, static elongation ([\d.]+) m",
        block,
    )
    assert len(got) == 2, block
    return {int(b): (float(t) * 1e3, float(e)) for b, t, e in got}


def static(fmu, check_output, tension_tol_n, seconds=10.0):
    want = check_values(open(check_output).read())
    md = read_model_description(fmu)
    names = [
        "t_s",
        "tension1_drum_n",
        "tension2_drum_n",
        "elongation1_m",
        "elongation2_m",
        "cabin1_depth_m",
        "cabin2_depth_m",
        "drum_speed_rad_s",
        "encoder_count",
        "safe_state",
        "drum_held",
    ]
    import numpy as np

    # Drive enabled with a constant torque, brake not released.
    inputs = np.array(
        [(0.0, 150e3, True, False), (seconds, 150e3, True, False)],
        dtype=[
            ("time", np.float64),
            ("torque_command_nm", np.float64),
            ("drive_enable", np.bool_),
            ("brake_release", np.bool_),
        ],
    )
    r = simulate_fmu(
        fmu,
        stop_time=seconds,
        step_size=float(md.defaultExperiment.stepSize) * 10,
        output_interval=0.1,
        input=inputs,
        output=names,
        fmi_call_logger=None,
    )
    assert abs(r["t_s"][-1] - seconds) < 1e-9, r["t_s"][-1]
    for b in (1, 2):
        t_want, e_want = want[b]
        t = r["tension%d_drum_n" % b]
        e = r["elongation%d_m" % b]
        # check prints tensions to 0.1 kN and elongations to 0.1 mm.
        assert abs(t[0] - t_want) <= tension_tol_n + 50.0, (b, t[0], t_want)
        assert abs(e[0] - e_want) <= 5e-5, (b, e[0], e_want)
        for name in ("tension%d_drum_n" % b, "elongation%d_m" % b, "cabin%d_depth_m" % b):
            x = r[name]
            spread = float(x.max() - x.min())
            assert spread <= 1e-9 * max(1.0, abs(float(x[0]))), (name, spread)
    assert (r["drum_speed_rad_s"] == 0).all()
    assert (r["encoder_count"] == r["encoder_count"][0]).all()
    assert r["drum_held"].all() and not r["safe_state"].any()
    print(
        "static ok: %d samples over %.1f s; tension1 %.1f N (check %.0f N), elongation1 %.6f m (check %.4f m)"
        % (len(r), seconds, r["tension1_drum_n"][0], want[1][0], r["elongation1_m"][0], want[1][1])
    )


def read_trace(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], {round(float(r[0]) * 1e6): r for r in rows[1:]}


def read_inputs(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    assert rows[0][:3] == ["tick", "drive_torque_nm", "brake_torque_nm"], rows[0]
    # (tick, the torque the plant applied, the brake); the controller's own request
    # (commanded_torque_nm) equals the applied torque whenever the drive is enabled.
    return [(int(r[0]), float(r[1]), float(r[2])) for r in rows[1:]]


def replay(fmu, recording):
    md, s, vr = open_slave(fmu)
    dt = float(md.defaultExperiment.stepSize)
    header, trace = read_trace(recording + "/trace.csv")
    inputs = read_inputs(recording + "/inputs.csv")
    assert not any(math.isnan(d) for _, d, _ in inputs), "prescribed kinematics in inputs.csv"
    out_vrs = [vr[c] for c in header]
    s.enterInitializationMode()
    s.exitInitializationMode()
    # inputs.csv holds the latched plant input (torque already 0 while disabled): the drive
    # stays enabled, the brake is released whenever the recorded brake torque is 0.
    s.setBoolean([vr["drive_enable"]], [True])
    last_tick = max(round(float(k) / 1e6 / dt) for k in trace)
    compared = 0
    i = 0
    t = 0.0

    def compare(tick):
        nonlocal compared
        key = round(tick * dt * 1e6)
        row = trace.get(key)
        if row is None:
            return
        got = s.getReal(out_vrs)
        for c, g, w in zip(header, got, row):
            w = float(w)
            same = bits(g) == bits(w) or (math.isnan(g) and math.isnan(w))
            assert same, "tick %d, %s: FMU %r, trace %r" % (tick, c, g, w)
        compared += 1

    compare(0)
    for tick in range(1, last_tick + 1):
        while i < len(inputs) and inputs[i][0] <= tick:
            _, torque, brake = inputs[i]
            s.setReal([vr["torque_command_nm"]], [torque])
            s.setBoolean([vr["brake_release"]], [brake == 0.0])
            i += 1
        s.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        t = tick * dt
        compare(tick)
    s.terminate()
    s.freeInstance()
    assert compared == len(trace), (compared, len(trace))
    print(
        "replay ok: %d ticks, %d traced rows x %d columns equal bit for bit, %d input changes"
        % (last_tick, compared, len(header), len(inputs))
    )


def refused(call, needle):
    LOG.clear()
    try:
        call()
    except Exception as e:  # FMPy raises FMICallException on fmi2Error
        status = getattr(e, "status", None)
        assert status == 3, (needle, status, e)
        assert any(needle in m for _, _, m in LOG), (needle, LOG)
        return LOG[-1][2]
    raise AssertionError("not refused: " + needle)


def refusals(fmu):
    md, s, vr = open_slave(fmu)
    dt = float(md.defaultExperiment.stepSize)
    m1 = refused(lambda: s.setReal([vr["payload1_kg"]], [-5.0]), "cabins.payload1_kg")
    m2 = refused(lambda: s.setReal([vr["torque_command_nm"]], [1e12]), "max_drive_torque_nm")
    m3 = refused(lambda: s.setReal([vr["torque_command_nm"]], [float("nan")]), "finite")
    s.setReal([vr["payload1_kg"]], [12000.0])
    s.enterInitializationMode()
    s.exitInitializationMode()
    m4 = refused(lambda: s.setReal([vr["payload1_kg"]], [11000.0]), "after initialisation")
    m5 = refused(
        lambda: s.doStep(currentCommunicationPoint=0.0, communicationStepSize=-dt),
        "positive finite",
    )
    m6 = refused(
        lambda: s.doStep(currentCommunicationPoint=1.0, communicationStepSize=dt),
        "the plant is at t = 0",
    )
    m7 = refused(lambda: s.getReal([99999]), "value reference 99999")
    # Still usable: a good step after the refusals.
    s.doStep(currentCommunicationPoint=0.0, communicationStepSize=10 * dt)
    t, p = s.getReal([vr["t_s"], vr["payload1_kg"]])
    assert abs(t - 10 * dt) < 1e-12 and p == 12000.0, (t, p)
    s.terminate()
    s.freeInstance()
    for m in (m1, m2, m3, m4, m5, m6, m7):
        print("refused:", m)
    print("refusals ok")


def faults(fmu):
    import numpy as np

    names = ["t_s", "brake_torque_nm", "sensed_tension1_drum_n", "sensed_tension2_drum_n"]
    dtype = [("time", np.float64), ("brake_remaining", np.float64), ("load_cell1_drum_offset_n", np.float64)]

    def run(rows):
        return simulate_fmu(
            fmu,
            stop_time=1.0,
            step_size=0.001,
            output_interval=0.01,
            input=np.array(rows, dtype=dtype),
            output=names,
        )

    base = run([(0.0, 1.0, 0.0), (1.0, 1.0, 0.0)])
    r = run([(0.0, 1.0, 0.0), (0.5, 1.0, 0.0), (0.5, 0.5, 2000.0), (1.0, 0.5, 2000.0)])
    before, after = r["t_s"] < 0.49, r["t_s"] > 0.52
    full = base["brake_torque_nm"]
    assert (r["brake_torque_nm"][before] == full[before]).all(), "no fade before 0.5 s"
    assert np.allclose(r["brake_torque_nm"][after], 0.5 * full[after], rtol=0, atol=1e-6), r["brake_torque_nm"][after][:3]
    d1 = r["sensed_tension1_drum_n"] - base["sensed_tension1_drum_n"]
    d2 = r["sensed_tension2_drum_n"] - base["sensed_tension2_drum_n"]
    assert np.allclose(d1[after], 2000.0, atol=1e-6) and (d1[before] == 0).all(), d1[after][:3]
    assert (d2 == 0).all(), "the other load cell does not move"
    print("faults ok: brake %.0f -> %.0f N m at 0.5 s; load cell 1 +%.1f N" % (full[-1], r["brake_torque_nm"][-1], d1[-1]))


def fmi3(fmu2, fmu3):
    import numpy as np
    from fmpy.validation import validate_fmu

    problems = validate_fmu(fmu3)
    assert not problems, problems
    md = read_model_description(fmu3)
    assert md.fmiVersion == "3.0" and md.coSimulation is not None, md.fmiVersion
    dtype = [
        ("time", np.float64),
        ("torque_command_nm", np.float64),
        ("drive_enable", np.bool_),
        ("brake_release", np.bool_),
        ("brake_remaining", np.float64),
    ]
    rows = [(2.0, 2e5, True, True, 1.0), (2.6, 2e5, True, True, 1.0), (2.6, 2e5, True, True, 0.5), (3.5, 2e5, True, True, 0.5)]
    names = ["t_s", "cabin1_depth_m", "tension1_drum_n", "drum_speed_rad_s", "encoder_count", "safe_state", "drum_held"]
    out = [
        simulate_fmu(f, start_time=2.0, stop_time=3.5, step_size=0.0007, output_interval=0.0007,
                     input=np.array(rows, dtype=dtype), output=names)
        for f in (fmu2, fmu3)
    ]
    a, b = out
    assert len(a) == len(b) > 2000, (len(a), len(b))
    for n in names:
        assert (a[n] == b[n]).all(), n
    assert a["drum_speed_rad_s"][-1] != 0.0, "the Boolean inputs enabled the drive"
    print("fmi3 ok: %d variables; %d samples equal to FMI 2.0 bit for bit" % (len(md.modelVariables), len(a)))


def offgrid(fmu):
    import numpy as np

    md = read_model_description(fmu)
    dt = float(md.defaultExperiment.stepSize)
    names = ["t_s", "cabin1_depth_m", "tension1_drum_n", "drum_speed_rad_s"]

    def run(start, stop, step):
        inputs = np.array(
            [(start, 2.0e5, True, True), (stop, 2.0e5, True, True)],
            dtype=[
                ("time", np.float64),
                ("torque_command_nm", np.float64),
                ("drive_enable", np.bool_),
                ("brake_release", np.bool_),
            ],
        )
        return simulate_fmu(
            fmu,
            start_time=start,
            stop_time=stop,
            step_size=step,
            output_interval=step,
            input=inputs,
            output=names,
        )

    # 0.7 ticks a step, 1234.5 ticks long, starting at 10 s
    a = run(10.0, 10.0 + 1234.5 * dt, 0.7 * dt)
    ticks = 1234
    assert abs(a["time"][-1] - (10.0 + 1234.5 * dt)) < 1e-9, a["time"][-1]
    assert abs(a["t_s"][-1] - ticks * dt) < 1e-12, a["t_s"][-1]
    b = run(0.0, ticks * dt, dt)
    assert abs(b["t_s"][-1] - ticks * dt) < 1e-12, b["t_s"][-1]
    for n in names[1:]:
        assert bits(float(a[n][-1])) == bits(float(b[n][-1])), (n, a[n][-1], b[n][-1])
    assert a["drum_speed_rad_s"][-1] != 0.0, "the drive moved the drum"
    print(
        "offgrid ok: %d steps of %.2f ticks from t = 10 s to %.6f s; the plant equals the grid run at tick %d"
        % (len(a) - 1, 0.7, a["time"][-1], ticks)
    )


if __name__ == "__main__":
    cmd, args = sys.argv[1], sys.argv[2:]
    if cmd == "validate":
        validate(*args)
    elif cmd == "static":
        static(args[0], args[1], float(args[2]), *(float(a) for a in args[3:]))
    elif cmd == "replay":
        replay(*args)
    elif cmd == "refusals":
        refusals(*args)
    elif cmd == "fmi3":
        fmi3(*args)
    elif cmd == "faults":
        faults(*args)
    elif cmd == "offgrid":
        offgrid(*args)
    else:
        sys.exit("unknown command " + cmd)
