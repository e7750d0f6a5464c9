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
assert len(groups) == len(db.messages), sorted(groups)
for message in db.messages:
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
print("cantools ok", len(db.messages), "messages", sum(len(v) for v in frames.values()), "frames")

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
for message in db.messages:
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
