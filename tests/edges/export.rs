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
groups = {g.channel_group.acq_name: g for g in m.groups[1:]}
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
        ch = m.get(sig.name, group=i)
        assert (ch.unit or "") == (sig.unit or ""), (sig.name, ch.unit, sig.unit)
        chans.append((sig.name, ch.samples.tolist()))
    times = m.get(message.signals[0].name, group=i).timestamps.tolist()
    for k, f in enumerate(seen):
        want = message.decode(f.data, decode_choices=False, scaling=True)
        assert abs(times[k] - f.timestamp) < 1e-6, (name, k)
        for sname, samples in chans:
            w = want[sname]
            assert abs(samples[k] - w) <= 1e-9 * max(1.0, abs(w)), (sname, k, samples[k], w)
print("cantools ok", len(db.messages), "messages", sum(len(v) for v in frames.values()), "frames")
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
