//! `hoistsim export --mf4`: the file a measurement tool opens. asammdf (the reference MDF
//! reader in Python) reads it back: every channel, its unit, and the values of the trace; and
//! every CAN message of the recording, which cantools decodes from the frames and the DBC on
//! its own, frame by frame.

use crate::common;

use common::succeeds;
use std::process::Command;

#[test]
#[ignore = "needs asammdf, cantools and python-can (requirements.txt): tools/test runs it"]
fn an_mf4_export_reads_back_in_asammdf_with_units_and_the_traces_values() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let exe = env!("CARGO_BIN_EXE_hoistsim");
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/config/rehearsal-shaft.toml");
    succeeds(
        Command::new(exe)
            .args(["run", cfg, "--fast", "--record"])
            .arg(&rec),
        "run --fast --record",
    );
    let mf4 = dir.path().join("trip.mf4");
    let out = succeeds(
        Command::new(exe)
            .arg("export")
            .arg(&rec)
            .arg("--mf4")
            .arg(&mf4),
        "export --mf4",
    );
    assert!(
        out.contains("CAN 8 messages") && !out.contains("left out"),
        "{out}"
    );
    let check = r#"
import sys, csv
# python-can before asammdf: asammdf imports python-can, whose MF4 reader then sees a
# half-imported asammdf and turns itself off (python-can 4.6, asammdf 8.8).
import can
from asammdf import MDF
m = MDF(sys.argv[1])
rows = list(csv.reader(open(sys.argv[2])))
head, body = rows[0], rows[1:]
names = [c.name for c in m.groups[0].channels]
assert names == head, (names[:5], head[:5])
assert m.get("cabin1_depth_m").unit == "m"
assert m.get("tension1_drum_n").unit == "N"
assert m.get("drive_torque_nm").unit == "N m"
d = m.get("cabin1_depth_m")
assert len(d.samples) == len(body), (len(d.samples), len(body))
k = head.index("cabin1_depth_m")
for i in (0, len(body) // 2, len(body) - 1):
    assert d.samples[i] == float(body[i][k]), (i, d.samples[i], body[i][k])
    assert d.timestamps[i] == float(body[i][0])
print("asammdf ok", len(names), "channels", len(body), "records")

# The CAN messages, decoded by an independent decoder (cantools, from the DBC file) from the
# recording's frames.log, must equal the MF4's CAN groups: every frame, every signal, the units.
import cantools, can
db = cantools.database.load_file(sys.argv[3])
frames = {}
for msg in can.LogReader(sys.argv[4]):
    frames.setdefault(msg.arbitration_id, []).append(msg)
# (the raw bus-logging group, acquisition name "CAN", is checked below)
# frames.log's times are wall-clock; the MF4's count from its header's start
start = m.header.start_time.timestamp()
groups = {g.channel_group.acq_name: g for g in m.groups[1:] if g.channel_group.acq_name != "CAN"}
# One group per message the run sent (a one-rope shaft sends no PlantRope<i>), none missing.
present = [msg for msg in db.messages if msg.frame_id in frames]
assert len(groups) == len(present), (sorted(groups), [msg.name for msg in present])
for message in present:
    name = "%s (CAN 0x%03X)" % (message.name, message.frame_id)
    g = groups[name]
    i = m.groups.index(g)
    got = [c.name for c in g.channels]
    assert got == ["t_s"] + [s.name for s in message.signals], (name, got)
    seen = frames[message.frame_id]
    assert g.channel_group.cycles_nr == len(seen), (name, g.channel_group.cycles_nr, len(seen))
    chans = []
    for sig in message.signals:
        ch = m.get(sig.name, group=i, raw=True)  # numbers, not the value table's text
        assert (ch.unit or "") == (sig.unit or ""), (sig.name, ch.unit, sig.unit)
        chans.append((sig.name, ch.samples.tolist()))
    times = m.get(message.signals[0].name, group=i).timestamps.tolist()
    for k, f in enumerate(seen):
        want = message.decode(f.data, decode_choices=False, scaling=True)
        assert abs(start + times[k] - f.timestamp) < 1e-6, (name, k, start, times[k], f.timestamp)
        for sname, samples in chans:
            w = want[sname]
            assert abs(samples[k] - w) <= 1e-9 * max(1.0, abs(w)), (sname, k, samples[k], w)
print("cantools ok", len(present), "messages", sum(len(v) for v in frames.values()), "frames")

# Value tables are text channels: the MF4's value-to-text conversion shows the DBC's text.
status = db.get_message_by_name("PlantStatus")
i = m.groups.index(groups["PlantStatus (CAN 0x%03X)" % status.frame_id])
texts = m.get("PlantMode", group=i).samples.tolist()
raw = m.get("PlantMode", group=i, raw=True).samples.tolist()
for k, f in enumerate(frames[status.frame_id]):
    want = status.decode(f.data, decode_choices=True)["PlantMode"]
    assert texts[k].decode() == str(want), (k, texts[k], want)
    assert raw[k] == status.decode(f.data, decode_choices=False)["PlantMode"]
print("value tables ok:", sorted(set(t.decode() for t in texts)))

# The raw frames as an ASAM MDF bus-logging group: python-can's MF4Reader gives back the
# frames of frames.log, every one, with its wall-clock time.
log = list(can.LogReader(sys.argv[4]))
got = list(can.io.MF4Reader(sys.argv[1]))
assert len(got) == len(log), (len(got), len(log))
for a, b in zip(got, log):
    assert a.arbitration_id == b.arbitration_id and a.is_extended_id == b.is_extended_id, (a, b)
    assert bytes(a.data) == bytes(b.data) and a.is_remote_frame == b.is_remote_frame, (a, b)
    assert abs(a.timestamp - b.timestamp) < 1e-6, (a.timestamp, b.timestamp)
print("MF4Reader ok", len(got), "frames")

# asammdf's own bus-logging extraction decodes the raw group with the DBC into the same
# values as the MF4's decoded groups (checked against cantools above).
out = m.extract_bus_logging({"CAN": [(sys.argv[3], 0)]})
seen = 0
for message in present:
    gi = [k for k, g in enumerate(out.groups) if ("ID=0x%X " % message.frame_id) in (g.channel_group.acq_name or "")]
    assert len(gi) == 1, (message.name, [g.channel_group.acq_name for g in out.groups])
    i = m.groups.index(groups["%s (CAN 0x%03X)" % (message.name, message.frame_id)])
    names = [c.name for c in out.groups[gi[0]].channels]
    for sig in message.signals:
        n = [x for x in names if x.split(".")[-1] == sig.name]
        assert n, (sig.name, names)
        # physical values, or the value table's text where the DBC has one (both sides)
        a = out.get(n[0], group=gi[0]).samples.tolist()
        b = m.get(sig.name, group=i).samples.tolist()
        assert len(a) == len(b), (sig.name, len(a), len(b))
        if sig.choices:
            assert a == b, (sig.name, a[:3], b[:3])
        else:
            assert all(abs(x - y) <= 1e-9 * max(1.0, abs(y)) for x, y in zip(a, b)), sig.name
        seen += 1
print("extract_bus_logging ok", seen, "signals")
"#;
    succeeds(
        Command::new("python3")
            .args(["-c", check])
            .arg(&mf4)
            .arg(rec.join("trace.csv"))
            .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/can-dbc/hoist.dbc"))
            .arg(rec.join("frames.log")),
        "the asammdf and cantools check (pip install asammdf cantools python-can)",
    );
}

/// A recording carries its wall-clock start: `frames.log`'s lines are the start plus the
/// run's time (so can-utils' `log2asc` writes the real date, once, and python-can's BLF and
/// ASC writers their real start), the MF4's header starts there, and `replay` still finds the
/// logged frames identical.
#[test]
#[ignore = "needs can-utils (log2asc), asammdf and python-can (requirements.txt): tools/test runs it"]
fn a_recording_starts_at_its_wall_clock_time_in_candump_asc_blf_and_mf4() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let exe = env!("CARGO_BIN_EXE_hoistsim");
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/config/rehearsal-shaft.toml");
    succeeds(
        Command::new(exe)
            .args(["run", cfg, "--fast", "--duration-s", "3", "--record"])
            .arg(&rec),
        "run --fast --record",
    );
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rec.join("meta.json")).unwrap()).unwrap();
    let epoch_us = meta["frames_epoch_us"].as_u64().expect("frames_epoch_us");
    let now_us = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_micros() as u64;
    assert!(
        epoch_us <= now_us && now_us - epoch_us < 3_600_000_000,
        "the epoch is the recording's start: {epoch_us} (now {now_us})"
    );
    let started = meta["provenance"]["started_utc"].as_str().unwrap();
    let log = std::fs::read_to_string(rec.join("frames.log")).unwrap();
    let first = hoistsim::can::candump::parse_line(log.lines().next().unwrap())
        .unwrap()
        .1;
    assert!(
        first.t_us >= epoch_us && first.t_us - epoch_us < 10_000,
        "the first frame at the start: {} vs {epoch_us}",
        first.t_us
    );
    let replay = succeeds(Command::new(exe).arg("replay").arg(&rec), "replay");
    assert!(replay.contains("logged plant frames identical"), "{replay}");
    let asc = dir.path().join("log2asc.asc");
    let st = Command::new("log2asc")
        .arg("-I")
        .arg(rec.join("frames.log"))
        .arg("-O")
        .arg(&asc)
        .arg("hoist0")
        .status()
        .expect("log2asc (can-utils: apt-get install can-utils)");
    assert!(st.success(), "log2asc");
    let mf4 = dir.path().join("trip.mf4");
    succeeds(
        Command::new(exe)
            .arg("export")
            .arg(&rec)
            .arg("--mf4")
            .arg(&mf4),
        "export --mf4",
    );
    let check = r#"
import sys, time, datetime
import can  # before asammdf (see the test above)
from asammdf import MDF
epoch = int(sys.argv[1]) / 1e6
asc, log, blf, pyasc, mf4, started = sys.argv[2:8]
# can-utils' log2asc: one header, dated at the recording's start (it prints localtime).
lines = open(asc).read().splitlines()
dates = [l for l in lines if l.startswith("date ")]
assert len(dates) == 1, (len(dates), dates[:3])
want = time.strftime("%a %b %d %H:%M:%S %Y", time.localtime(int(epoch)))
assert " ".join(dates[0][5:].split()) == " ".join(want.split()), (dates[0], want)
# python-can's converters: BLF's start and ASC's trigger block are the recording's start.
msgs = list(can.LogReader(log))
with can.BLFWriter(blf) as w:
    for m in msgs: w.on_message_received(m)
r = can.BLFReader(blf)
assert abs(r.start_timestamp - epoch) < 0.002, (r.start_timestamp, epoch)
back = list(r)
assert len(back) == len(msgs) and abs(back[0].timestamp - msgs[0].timestamp) < 1e-5
with can.ASCWriter(pyasc) as w:
    for m in msgs: w.on_message_received(m)
trig = [l for l in open(pyasc) if l.startswith("Begin Triggerblock")]
assert len(trig) == 1, trig
# (python-can 4.6 writes the milliseconds without zero padding: ".95" for 95 ms.)
wd, mon, day, hms, year = trig[0].split()[2:7]
hms, ms = hms.split(".")
t = datetime.datetime.strptime(" ".join([mon, day, hms, year]), "%b %d %H:%M:%S %Y").timestamp() + int(ms) / 1000
assert abs(t - epoch) < 0.002, (trig, epoch)
# The MF4's measurement starts at the epoch; the trace counts from it.
m = MDF(mf4)
start = m.header.start_time.timestamp()
assert abs(start - epoch) < 1e-6, (start, epoch)
su = datetime.datetime.strptime(started, "%Y-%m-%dT%H:%M:%SZ").replace(tzinfo=datetime.timezone.utc).timestamp()
assert su == int(epoch), (started, epoch)
print("start times ok", m.header.start_time)
"#;
    succeeds(
        Command::new("python3")
            .args(["-c", check, &epoch_us.to_string()])
            .arg(&asc)
            .arg(rec.join("frames.log"))
            .arg(dir.path().join("py.blf"))
            .arg(dir.path().join("py.asc"))
            .arg(&mf4)
            .arg(started),
        "the log2asc, python-can and asammdf start-time check",
    );
}

/// Run `script` (python with cantools and python-can) on the DBC and a recorded `frames.log`;
/// its stdout is JSON.
fn cantools_json(script: &str, frames: &std::path::Path) -> serde_json::Value {
    let py = common::python_with(&["cantools", "can"]);
    let out = Command::new(py)
        .arg("-c")
        .arg(script)
        .arg(common::repo("can-dbc/hoist.dbc"))
        .arg(frames)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// A set's per-rope load cells on the bus: a live plant on the shipped four-rope shaft (`run
/// --fast`, the reference controller in the loop) records its frames; cantools decodes them
/// with the DBC. Every publish carries PlantRope1..4 and PlantRopeCreepA (and no PlantRope5 or
/// PlantRopeCreepB) between the other plant frames and PlantStatus, and at rest rope 4 (stretched 10 mm) reads about
/// `EA_i / l x 10 mm` = 12.7 kN less than rope 1 at cabin 2's conveyance (the 30 m branch),
/// while the four ropes add up to the branch's own load cell.
#[test]
#[ignore = "needs cantools and python-can (requirements.txt): tools/test runs it"]
fn a_sets_per_rope_load_cells_are_on_the_bus_and_cantools_decodes_them() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let exe = env!("CARGO_BIN_EXE_hoistsim");
    let cfg = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/config/paper-case2-4ropes.toml"
    );
    succeeds(
        Command::new(exe)
            .args(["run", cfg, "--fast", "--duration-s", "3", "--record"])
            .arg(&rec),
        "run --fast --record",
    );
    let script = r#"
import json, sys
import can, cantools
db = cantools.database.load_file(sys.argv[1])
ids = {m.frame_id: m.name for m in db.messages}
counts, first, order = {}, {}, []
for f in can.LogReader(sys.argv[2]):
    name = ids.get(f.arbitration_id)
    if name is None or not name.startswith("Plant"):
        continue
    counts[name] = counts.get(name, 0) + 1
    if name not in first:
        first[name] = db.decode_message(f.arbitration_id, f.data, decode_choices=False)
    if len(order) < 14:
        order.append(name)
json.dump({"counts": counts, "first": first, "order": order}, sys.stdout)
"#;
    let v = cantools_json(script, &rec.join("frames.log"));
    let counts = &v["counts"];
    let status = counts["PlantStatus"].as_u64().unwrap();
    assert!(status > 10, "{v}");
    for i in 1..=4 {
        assert_eq!(
            counts[format!("PlantRope{i}")].as_u64(),
            Some(status),
            "rope {i} every publish: {v}"
        );
    }
    assert!(
        counts.get("PlantRope5").is_none(),
        "no frame for a rope the shaft lacks: {v}"
    );
    let order: Vec<&str> = v["order"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    let status_at = order.iter().position(|n| *n == "PlantStatus").unwrap();
    assert_eq!(
        &order[status_at - 5..status_at],
        [
            "PlantRope1",
            "PlantRope2",
            "PlantRope3",
            "PlantRope4",
            "PlantRopeCreepA"
        ],
        "{order:?}"
    );
    assert!(
        counts.get("PlantRopeCreepB").is_none(),
        "no second creep frame for four ropes: {v}"
    );
    let first = &v["first"];
    let cell = |m: &str, s: &str| first[m][s].as_f64().unwrap();
    let spread =
        cell("PlantRope1", "Rope1Tension2Cabin") - cell("PlantRope4", "Rope4Tension2Cabin");
    assert!(
        (spread - 12.7).abs() < 3.0,
        "rope 1 - rope 4 at cabin 2: {spread} kN"
    );
    let sum: f64 = (1..=4)
        .map(|i| cell(&format!("PlantRope{i}"), &format!("Rope{i}Tension2Cabin")))
        .sum();
    let branch = cell("PlantTensions", "Tension2Cabin");
    assert!(
        (sum - branch).abs() < 6.0,
        "the ropes ({sum} kN) add up to the branch's cell ({branch} kN)"
    );
}

/// The rope-imbalance bit on the bus: the shipped four-rope shaft (rope 4 stretched 10 mm, 7.9 %
/// below its set's mean on the 30 m branch at rest) with the imbalance limit armed at 5 % and
/// set to report. A live plant (`run --fast`) trips it on the first tick; cantools decodes
/// `PlantStatus.RopeImbalance` = 1 from the first status frame on and
/// `PlantSupervision.TripFunction` = RopeImbalance with the deviation as `TripValue`. The run
/// ends FAILED (exit 1), naming the trip: a reported trip is still a finding; and
/// `--duration-s 3` ends it after 3000 ticks (a `--fast` run used to ignore the flag).
#[test]
#[ignore = "needs cantools and python-can (requirements.txt): tools/test runs it"]
fn a_rope_imbalance_trip_is_on_the_bus_and_cantools_decodes_it() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let cfg = dir.path().join("shaft.toml");
    let base = std::fs::read_to_string(common::repo("config/paper-case2-4ropes.toml")).unwrap();
    std::fs::write(
        &cfg,
        format!("{base}\n[supervision]\nrope_imbalance_fraction = 0.05\nrope_imbalance_action = \"report\"\n"),
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_hoistsim"))
        .args(["run", "--fast", "--duration-s", "3", "--record"])
        .arg(&rec)
        .arg(&cfg)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(
        text.contains("verdict: FAILED") && text.contains("rope-imbalance"),
        "{text}"
    );
    assert!(
        text.contains("fast run: 3000 ticks"),
        "--duration-s ends a --fast run too: {text}"
    );
    let script = r#"
import json, sys
import can, cantools
db = cantools.database.load_file(sys.argv[1])
st, sv = [], []
for f in can.LogReader(sys.argv[2]):
    if f.arbitration_id == db.get_message_by_name("PlantStatus").frame_id:
        st.append(db.decode_message(f.arbitration_id, f.data, decode_choices=False)["RopeImbalance"])
    if f.arbitration_id == db.get_message_by_name("PlantSupervision").frame_id:
        sv.append(db.decode_message(f.arbitration_id, f.data))
last = sv[-1]
json.dump({"status": st, "function": str(last["TripFunction"]), "value": last["TripValue"]}, sys.stdout)
"#;
    let v = cantools_json(script, &rec.join("frames.log"));
    let status: Vec<u64> = v["status"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect();
    assert!(status.len() > 10, "{v}");
    assert!(
        status.iter().all(|b| *b == 1),
        "latched from the first frame: {v}"
    );
    assert_eq!(v["function"], "RopeImbalance", "{v}");
    let value = v["value"].as_f64().unwrap();
    assert!((value - 0.079).abs() < 0.003, "the deviation {value}");
}
