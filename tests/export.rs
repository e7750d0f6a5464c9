//! `hoistsim export --mf4`: the file a measurement tool opens. asammdf (the reference MDF
//! reader in Python) reads it back: every channel, its unit, and the values of the trace.

use std::process::Command;

#[test]
fn an_mf4_export_reads_back_in_asammdf_with_units_and_the_traces_values() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let exe = env!("CARGO_BIN_EXE_hoistsim");
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/config/rehearsal-shaft.toml");
    let st = Command::new(exe)
        .args(["run", cfg, "--fast", "--record"])
        .arg(&rec)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stdout)
    );
    let mf4 = dir.path().join("trip.mf4");
    let out = Command::new(exe)
        .arg("export")
        .arg(&rec)
        .arg("--mf4")
        .arg(&mf4)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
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
"#;
    let py = Command::new("python3")
        .args(["-c", check])
        .arg(&mf4)
        .arg(rec.join("trace.csv"))
        .output()
        .expect("python3 with asammdf (pip install asammdf) is needed for this test");
    assert!(
        py.status.success(),
        "{}{}",
        String::from_utf8_lossy(&py.stdout),
        String::from_utf8_lossy(&py.stderr)
    );
}
