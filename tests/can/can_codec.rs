//! The DBC codec: round trip of every signal, and golden vectors against cantools.

use crate::common;

use common::repo;
use hoistsim::can::candump;
use hoistsim::can::dbc::{self, SIGNALS};
use hoistsim::can::Frame;
use std::io::Write;
use std::process::{Command, Stdio};

/// Encode a set of signal values of one message by name; returns the 8 bytes.
fn encode(message: &str, values: &[(&str, f64)]) -> [u8; 8] {
    macro_rules! enc {
        ($t:ty) => {{
            let mut m = <$t>::default();
            for (s, v) in values {
                assert!(m.set(s, *v), "{message}.{s}");
            }
            m.encode().unwrap_or_else(|e| panic!("{e}"))
        }};
    }
    match message {
        "PlantCabin1" => enc!(dbc::PlantCabin1),
        "PlantCabin2" => enc!(dbc::PlantCabin2),
        "PlantTensions" => enc!(dbc::PlantTensions),
        "PlantElongation" => enc!(dbc::PlantElongation),
        "PlantDrum" => enc!(dbc::PlantDrum),
        "PlantStatus" => enc!(dbc::PlantStatus),
        "PlantSupervision" => enc!(dbc::PlantSupervision),
        "PlantRope1" => enc!(dbc::PlantRope1),
        "PlantRope2" => enc!(dbc::PlantRope2),
        "PlantRope3" => enc!(dbc::PlantRope3),
        "PlantRope4" => enc!(dbc::PlantRope4),
        "PlantRope5" => enc!(dbc::PlantRope5),
        "PlantRope6" => enc!(dbc::PlantRope6),
        "PlantRope7" => enc!(dbc::PlantRope7),
        "PlantRope8" => enc!(dbc::PlantRope8),
        "PlantRopeCreepA" => enc!(dbc::PlantRopeCreepA),
        "PlantRopeCreepB" => enc!(dbc::PlantRopeCreepB),
        "DriveCommand" => enc!(dbc::DriveCommand),
        m => panic!("message {m} not covered by the test: add it"),
    }
}

fn decode(message: &str, id: u32, data: &[u8], signal: &str) -> f64 {
    let m = dbc::Message::decode(id, false, data).unwrap();
    let v = match m {
        dbc::Message::PlantCabin1(x) => x.get(signal),
        dbc::Message::PlantCabin2(x) => x.get(signal),
        dbc::Message::PlantTensions(x) => x.get(signal),
        dbc::Message::PlantElongation(x) => x.get(signal),
        dbc::Message::PlantDrum(x) => x.get(signal),
        dbc::Message::PlantStatus(x) => x.get(signal),
        dbc::Message::PlantSupervision(x) => x.get(signal),
        dbc::Message::PlantRope1(x) => x.get(signal),
        dbc::Message::PlantRope2(x) => x.get(signal),
        dbc::Message::PlantRope3(x) => x.get(signal),
        dbc::Message::PlantRope4(x) => x.get(signal),
        dbc::Message::PlantRope5(x) => x.get(signal),
        dbc::Message::PlantRope6(x) => x.get(signal),
        dbc::Message::PlantRope7(x) => x.get(signal),
        dbc::Message::PlantRope8(x) => x.get(signal),
        dbc::Message::PlantRopeCreepA(x) => x.get(signal),
        dbc::Message::PlantRopeCreepB(x) => x.get(signal),
        dbc::Message::DriveCommand(x) => x.get(signal),
    };
    v.unwrap_or_else(|| panic!("{message}.{signal}"))
}

/// Representative and extreme values of a signal: min, max, zero, negative, one LSB.
fn probe_values(s: &dbc::SignalInfo) -> Vec<f64> {
    let mut v = vec![
        s.min,
        s.max,
        0.0_f64.clamp(s.min, s.max),
        s.min + s.factor,
        s.max - s.factor,
    ];
    if s.min < 0.0 {
        v.push(-s.factor);
        v.push(s.min / 3.0);
    }
    if s.size > 1 {
        v.push(s.factor); // one LSB
        v.push(s.min + (s.max - s.min) * 0.3137);
    }
    if s.factor == 1.0 && s.offset == 0.0 {
        v.iter_mut().for_each(|x| *x = x.round()); // integer signals take integers
    }
    v
}

#[test]
fn every_signal_round_trips_at_its_extremes_and_one_lsb() {
    for s in SIGNALS {
        for v in probe_values(s) {
            let bytes = encode(s.message, &[(s.signal, v)]);
            let back = decode(s.message, s.id, &bytes, s.signal);
            assert!(
                (back - v).abs() <= 0.5 * s.factor * (1.0 + 1e-9),
                "{}.{}: {v} -> {back}",
                s.message,
                s.signal
            );
        }
    }
}

#[test]
fn strict_encoding_refuses_nan_and_out_of_range_and_saturating_counts() {
    let m = dbc::PlantTensions {
        tension1_drum_kn: 5000.0,
        ..Default::default()
    };
    assert!(m.encode().is_err());
    let n = dbc::PlantTensions {
        tension2_cabin_kn: f64::NAN,
        ..Default::default()
    };
    let e = n.encode().unwrap_err();
    assert_eq!(e.signal, "Tension2Cabin");
    let mut sat = 0;
    let b = m.encode_saturating(&mut sat);
    assert_eq!(sat, 1);
    assert!((dbc::PlantTensions::decode(&b).unwrap().tension1_drum_kn - 3276.7).abs() < 1e-9);
    assert!(dbc::PlantCabin1::decode(&[0; 7]).is_err());
    assert!(dbc::Message::decode(0x7FF, false, &[0; 8]).is_err());
}

fn cantools(req: &serde_json::Value) -> serde_json::Value {
    let py = common::python_with(&["cantools", "can"]);
    let mut child = Command::new(py)
        .arg(repo("tools/can_golden.py"))
        .arg(repo("can-dbc/hoist.dbc"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(req.to_string().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "can_golden.py failed");
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
#[ignore = "needs cantools (requirements.txt): tools/test runs it"]
fn golden_vectors_match_cantools_byte_for_byte_in_both_directions() {
    // Every signal at every probe value, plus whole realistic messages.
    let mut cases: Vec<(String, Vec<(&str, f64)>)> = Vec::new();
    for s in SIGNALS {
        for v in probe_values(s) {
            cases.push((s.message.to_string(), vec![(s.signal, v)]));
        }
    }
    cases.push((
        "PlantCabin1".into(),
        vec![
            ("Cabin1Depth", 933.798),
            ("Cabin1Velocity", -9.3105),
            ("Cabin1Accel", -0.7),
        ],
    ));
    cases.push((
        "PlantTensions".into(),
        vec![
            ("Tension1Drum", 658.47),
            ("Tension1Cabin", 586.95),
            ("Tension2Drum", 485.35),
            ("Tension2Cabin", -12.55),
        ],
    ));
    cases.push((
        "DriveCommand".into(),
        vec![
            ("TorqueCommand", -389_412.0),
            ("DriveEnable", 1.0),
            ("BrakeRelease", 1.0),
            ("AliveCounter", 7.0),
            ("CommandCrc", 0x5A as f64),
        ],
    ));
    // The dbc-codegen f32 pitfall: -12.5 with factor 0.1 must give raw -125 exactly.
    cases.push(("PlantTensions".into(), vec![("Tension1Drum", -12.5)]));
    let req = serde_json::json!({
        "encode": cases.iter().map(|(m, v)| (m.clone(), v.iter().map(|(s, x)| (s.to_string(), serde_json::json!(*x))).collect::<serde_json::Map<_, _>>())).collect::<Vec<_>>(),
        "decode": cases.iter().map(|(m, v)| (m.clone(), hex(&encode(m, v)))).collect::<Vec<_>>(),
    });
    let out = cantools(&req);
    let enc = out["encoded"].as_array().unwrap();
    let dec = out["decoded"].as_array().unwrap();
    for (i, (m, v)) in cases.iter().enumerate() {
        let ours = hex(&encode(m, v));
        assert_eq!(
            enc[i].as_str().unwrap(),
            ours,
            "{m} {v:?}: cantools vs Rust bytes"
        );
        // cantools decodes our bytes to the values we meant
        for (s, x) in v {
            let info = SIGNALS
                .iter()
                .find(|i| i.message == m && i.signal == *s)
                .unwrap();
            let theirs = dec[i][*s].as_f64().unwrap();
            assert!(
                (theirs - x).abs() <= 0.5 * info.factor * (1.0 + 1e-9),
                "{m}.{s}: {x} decoded by cantools as {theirs}"
            );
        }
    }
}

#[test]
#[ignore = "needs python-can and cantools (requirements.txt): tools/test runs it"]
fn candump_log_opens_in_python_can_and_decodes_with_cantools() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.log");
    let mut text = String::new();
    let mut line = String::new();
    let frames = [
        Frame::new(
            0x100,
            false,
            &encode("PlantCabin1", &[("Cabin1Depth", 930.0)]),
            1_000,
        ),
        Frame::new(
            0x110,
            false,
            &encode("PlantTensions", &[("Tension1Drum", 658.4)]),
            2_000,
        ),
        Frame::new(
            0x200,
            false,
            &encode("DriveCommand", &[("TorqueCommand", 1e5)]),
            1_000_002_000,
        ),
    ];
    for f in &frames {
        candump::format_line(&mut line, "hoist0", f);
        text.push_str(&line);
        text.push('\n');
        assert_eq!(candump::parse_line(&line).unwrap().1, *f);
    }
    std::fs::write(&path, &text).unwrap();
    let out = cantools(&serde_json::json!({"log": path}));
    assert_eq!(out["log_frames"], 3);
    assert_eq!(out["log_decoded"], 3);
    assert_eq!(out["cli_decoded"], 3, "`cantools decode` reads the log");
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// The DBC keeps its promises: a value table for every one-bit signal, the Vector attributes
/// tools expect (bus type, name, speed, ENUM send type, signal start values), a cycle time
/// for every message.
#[test]
fn the_dbc_has_a_value_table_for_every_bit_and_the_attributes_tools_expect() {
    let dbc =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/can-dbc/hoist.dbc")).unwrap();
    let mut msg = String::new();
    let mut bits = Vec::new();
    let mut messages = Vec::new();
    for l in dbc.lines() {
        if let Some(r) = l.strip_prefix("BO_ ") {
            msg = r.split_whitespace().next().unwrap().to_string();
            messages.push(msg.clone());
        } else if let Some(r) = l.trim_start().strip_prefix("SG_ ") {
            let name = r.split_whitespace().next().unwrap();
            if r.contains("|1@") {
                bits.push((msg.clone(), name.to_string()));
            }
        }
    }
    assert!(bits.len() >= 33, "{} one-bit signals", bits.len());
    for (m, s) in &bits {
        assert!(
            dbc.contains(&format!("VAL_ {m} {s} 0 ")),
            "no VAL_ table for {m} {s}"
        );
    }
    for m in &messages {
        assert!(
            dbc.contains(&format!("BA_ \"GenMsgCycleTime\" BO_ {m} ")),
            "no cycle time for {m}"
        );
    }
    for a in [
        "BA_DEF_  \"BusType\" STRING",
        "BA_ \"BusType\" \"CAN\";",
        "BA_ \"DBName\" \"hoist\";",
        "BA_ \"Baudrate\" 500000;",
        "BA_DEF_ BO_  \"GenMsgSendType\" ENUM",
        "BA_DEF_ SG_  \"GenSigStartValue\"",
    ] {
        assert!(dbc.contains(a), "missing {a}");
    }
    // The comments say what the plant does: the watchdog does not set EmergencyStopActive.
    assert!(!dbc.contains("EmergencyStop received or watchdog"));
}
