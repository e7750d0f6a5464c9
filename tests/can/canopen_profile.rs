//! The CANopen profile inside the loop, in process (virtual time, an in-memory bus): the same
//! command gives the same trace twice, a SYNC storm and a missing SYNC follow the loop's
//! policies, and a trip of the plant's safe state faults the drive with its EMCY code.

use crate::common;

use hoistsim::can::memory::MemoryBus;
use hoistsim::can::{Bus, Frame};
use hoistsim::config::{Config, Profile};

fn shaft() -> Config {
    let mut c = common::config("rehearsal-shaft.toml");
    c.hil.profile = Profile::Canopen;
    c
}

fn send(bus: &mut MemoryBus, id: u32, data: &[u8]) {
    bus.send(&Frame::new(id, false, data, 0)).unwrap();
}

fn drain(bus: &mut MemoryBus) -> Vec<Frame> {
    let mut v = Vec::new();
    while let Ok(Some(f)) = bus.recv() {
        v.push(f);
    }
    v
}

fn rpdo(bus: &mut MemoryBus, cw: u16, torque_pm: i16) {
    let c = cw.to_le_bytes();
    let t = torque_pm.to_le_bytes();
    send(bus, 0x201, &[c[0], c[1], t[0], t[1]]);
}

/// The drive's statusword in its last TPDO1 among `frames`.
fn statusword(frames: &[Frame]) -> Option<u16> {
    frames
        .iter()
        .rev()
        .find(|f| f.id == 0x181)
        .map(|f| u16::from_le_bytes([f.payload()[0], f.payload()[1]]))
}

fn emcy_codes(frames: &[Frame]) -> Vec<u16> {
    frames
        .iter()
        .filter(|f| f.id == 0x81)
        .map(|f| u16::from_le_bytes([f.payload()[0], f.payload()[1]]))
        .collect()
}

/// Start every node, enable the drive with `hold_pm` per mille (one SYNC per tick).
fn enable(lp: &mut common::MemoryLoop, bus: &mut MemoryBus, hold_pm: i16) -> Vec<Frame> {
    send(bus, 0x000, &[0x01, 0]);
    let mut seen = Vec::new();
    for cw in [0x06, 0x07, 0x0F] {
        rpdo(bus, cw, hold_pm);
        send(bus, 0x80, &[]);
        common::vtick(lp);
        seen.extend(drain(bus));
    }
    seen
}

/// The holding torque of the rehearsal shaft at rest, per mille of the default 1.5 MN m.
fn hold_pm(lp: &common::MemoryLoop) -> i16 {
    let t = lp.outputs().hoist.sensed.tension_n;
    let radius = 2.25;
    (radius * (t[0][0] - t[1][0]) / 1.5e6 * 1e3).round() as i16
}

fn trip(ticks: usize) -> (Vec<hoistsim::plant::Outputs>, Vec<Frame>) {
    let (mut lp, mut bus, _c) = common::memory_loop(&shaft());
    common::vtick(&mut lp);
    drain(&mut bus);
    let hold = hold_pm(&lp);
    let mut frames = enable(&mut lp, &mut bus, hold);
    let mut outs = Vec::new();
    for k in 0..ticks {
        rpdo(&mut bus, 0x0F, hold + (k / 10) as i16);
        send(&mut bus, 0x80, &[]);
        common::vtick(&mut lp);
        frames.extend(drain(&mut bus));
        outs.push(*lp.outputs());
    }
    (outs, frames)
}

#[test]
fn the_same_canopen_commands_give_a_bit_identical_trace_and_the_same_frames() {
    let (a, fa) = trip(1500);
    let (b, fb) = trip(1500);
    assert_eq!(a, b, "trace");
    assert_eq!(fa, fb, "frames");
    assert_eq!(
        statusword(&fa).map(|s| s & 0x6F),
        Some(0x27),
        "operation enabled"
    );
    assert!(
        a.last().unwrap().drive_torque_nm > 0.0,
        "the drive applies the target torque"
    );
}

#[test]
fn a_sync_storm_gives_one_set_of_tpdos_per_tick_and_every_sync_is_counted() {
    let (mut lp, mut bus, _c) = common::memory_loop(&shaft());
    send(&mut bus, 0x000, &[0x01, 0]);
    common::vtick(&mut lp);
    drain(&mut bus);
    for _ in 0..40 {
        send(&mut bus, 0x80, &[]);
    }
    common::vtick(&mut lp);
    let f = drain(&mut bus);
    assert_eq!(f.iter().filter(|f| f.id == 0x181).count(), 1, "{f:?}");
    assert_eq!(lp.canopen().unwrap().counters().syncs, 40);
    assert_eq!(
        lp.ticks(),
        2,
        "a SYNC storm does not step the plant faster in real time"
    );
}

#[test]
fn without_sync_no_tpdo_goes_out_and_rpdo_silence_faults_the_drive_with_emcy_0x8250() {
    let cfg = shaft();
    let (mut lp, mut bus, counters) = common::memory_loop(&cfg);
    common::vtick(&mut lp);
    drain(&mut bus);
    let hold = hold_pm(&lp);
    enable(&mut lp, &mut bus, hold);
    // RPDOs go on without SYNC: applied (type 255), no TPDOs, no watchdog.
    for _ in 0..50 {
        rpdo(&mut bus, 0x0F, hold);
        common::vtick(&mut lp);
        let f = drain(&mut bus);
        assert!(
            f.iter()
                .all(|f| f.id & 0x780 != 0x180 && f.id & 0x780 != 0x280),
            "{f:?}"
        );
    }
    assert_eq!(
        counters
            .watchdog_trips
            .load(std::sync::atomic::Ordering::Relaxed),
        0
    );
    // Silence: past the watchdog the drive faults with the RPDO time-out's EMCY.
    let watchdog_ticks = (cfg.hil.watchdog_socketcan_ms / (cfg.sim.dt_s * 1e3)).ceil() as usize + 2;
    let mut f = Vec::new();
    for _ in 0..watchdog_ticks {
        common::vtick(&mut lp);
        f.extend(drain(&mut bus));
    }
    assert_eq!(
        counters
            .watchdog_trips
            .load(std::sync::atomic::Ordering::Relaxed),
        1
    );
    assert_eq!(emcy_codes(&f), vec![0x8250], "{f:?}");
    send(&mut bus, 0x80, &[]);
    common::vtick(&mut lp);
    let sw = statusword(&drain(&mut bus)).unwrap();
    assert_eq!(sw & 0x4F, 0x08, "fault: 0x{sw:04X}");
}

#[test]
fn the_shafts_emergency_stop_faults_the_drive_with_0xff20_and_a_fault_reset_clears_it_with_emcy_0()
{
    let (mut lp, mut bus, _c) = common::memory_loop(&shaft());
    common::vtick(&mut lp);
    drain(&mut bus);
    let hold = hold_pm(&lp);
    enable(&mut lp, &mut bus, hold);
    lp.apply(hoistsim::rt::action::Action::EmergencyStop, true);
    rpdo(&mut bus, 0x0F, hold);
    send(&mut bus, 0x80, &[]);
    common::vtick(&mut lp);
    let f = drain(&mut bus);
    assert_eq!(emcy_codes(&f), vec![0xFF20], "{f:?}");
    // A second SYNC: fault reaction is over, the drive is in fault.
    rpdo(&mut bus, 0x0F, hold);
    send(&mut bus, 0x80, &[]);
    common::vtick(&mut lp);
    assert_eq!(statusword(&drain(&mut bus)).unwrap() & 0x4F, 0x08);
    // Fault reset: EMCY 0x0000, switch on disabled.
    rpdo(&mut bus, 0x80, 0);
    send(&mut bus, 0x80, &[]);
    common::vtick(&mut lp);
    let f = drain(&mut bus);
    assert_eq!(emcy_codes(&f), vec![0x0000], "{f:?}");
    assert_eq!(statusword(&f).unwrap() & 0x4F, 0x40);
}

#[test]
#[ignore = "needs python3 (tools/test runs it)"]
fn the_shipped_eds_files_pass_the_cia_306_rules_of_an_independent_checker() {
    let py = common::python_with(&["configparser"]);
    let eds: Vec<_> = std::fs::read_dir(common::repo("can-dbc/eds"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(eds.len(), 5, "{eds:?}");
    let out = common::succeeds(
        std::process::Command::new(py)
            .arg(common::repo("tools/eds_check.py"))
            .args(&eds),
        "tools/eds_check.py",
    );
    assert_eq!(
        out.lines().filter(|l| l.starts_with("ok: ")).count(),
        5,
        "{out}"
    );
}

/// python `canopen` imports every EDS (for node ids 1-5, as the config's defaults), and every
/// numeric default it reads (but the live process values the plant writes each tick: the
/// read-only, PDO-mappable ones) is what the node's SDO server answers: the EDS and the device
/// cannot disagree.
#[test]
#[ignore = "needs python canopen (requirements.txt): tools/test runs it"]
fn python_canopen_imports_every_eds_and_its_defaults_are_what_the_nodes_serve() {
    let py = common::python_with(&["canopen"]);
    let script = r#"
import canopen, sys
for node, stem in enumerate(["hoist-drive", "shaft-encoder-cabin1", "shaft-encoder-cabin2", "drum-encoder", "rope-load-cells"], 1):
    od = canopen.import_od(f"{sys.argv[1]}/{stem}.eds", node_id=node)
    for obj in od.values():
        vs = obj.values() if hasattr(obj, "values") else [obj]
        for v in vs:
            live = v.access_type == "ro" and v.pdo_mappable
            if isinstance(v.default, int) and not live:
                print(node, v.index, v.subindex, v.default & 0xFFFFFFFF)
"#;
    let out = common::succeeds(
        std::process::Command::new(py)
            .args(["-c", script])
            .arg(common::repo("can-dbc/eds")),
        "python canopen's EDS import",
    );
    let mut co = hoistsim::can::canopen::CanOpen::new(Default::default());
    let mut buf = [Frame::default(); 64];
    co.feed(&Frame::default(), 0, &mut buf); // the boot-ups out of the way
    let mut checked = 0;
    for line in out.lines() {
        let w: Vec<u64> = line.split(' ').map(|x| x.parse().unwrap()).collect();
        let (node, index, sub, want) = (w[0] as u32, w[1] as u16, w[2] as u8, w[3] as u32);
        let i = index.to_le_bytes();
        let req = Frame::new(0x600 + node, false, &[0x40, i[0], i[1], sub, 0, 0, 0, 0], 0);
        let (n, ..) = co.feed(&req, 0, &mut buf);
        let resp = buf[..n]
            .iter()
            .find(|f| f.id == 0x580 + node)
            .unwrap_or_else(|| panic!("no SDO answer for node {node} 0x{index:04X}:{sub}"));
        let p = resp.payload();
        assert_eq!(
            p[0] & 0xE0,
            0x40,
            "node {node} 0x{index:04X}:{sub} aborted: {p:02X?}"
        );
        let got = u32::from_le_bytes([p[4], p[5], p[6], p[7]]);
        let bytes = 4 - ((p[0] >> 2) & 3) as u32;
        let mask = if bytes == 4 {
            u32::MAX
        } else {
            (1 << (8 * bytes)) - 1
        };
        assert_eq!(got & mask, want & mask, "node {node} 0x{index:04X}:{sub}");
        checked += 1;
    }
    assert!(checked > 80, "only {checked} defaults compared:\n{out}");
}

/// The EDS files `hoistsim eds` writes for the shipped four-rope shaft, in a temporary
/// directory.
fn set_eds() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    common::succeeds(
        std::process::Command::new(env!("CARGO_BIN_EXE_hoistsim"))
            .args(["eds"])
            .arg(common::repo("config/paper-case2-4ropes.toml"))
            .arg("--out")
            .arg(dir.path()),
        "hoistsim eds",
    );
    dir
}

/// One SDO expedited upload from node `node` of `index:sub`: the 4 data bytes, or the abort
/// code as the error.
fn sdo_upload(
    lp: &mut common::MemoryLoop,
    bus: &mut MemoryBus,
    node: u32,
    index: u16,
    sub: u8,
) -> Result<[u8; 4], u32> {
    let i = index.to_le_bytes();
    send(bus, 0x600 + node, &[0x40, i[0], i[1], sub, 0, 0, 0, 0]);
    common::vtick(lp);
    let f = drain(bus)
        .into_iter()
        .find(|f| f.id == 0x580 + node)
        .expect("an SDO answer");
    let p = f.payload();
    let data = [p[4], p[5], p[6], p[7]];
    if p[0] == 0x80 {
        Err(u32::from_le_bytes(data))
    } else {
        Ok(data)
    }
}

/// A head-rope set's load cells over CANopen: on the shipped four-rope shaft the load-cell
/// node (5) serves the branches' sums at 0x6130:1-4 and each rope's four cells at
/// 0x6130:5-20 (rope-major: branch 1 wheel, cabin 1, branch 2 wheel, cabin 2), the values the
/// sensors read this tick (REAL32); 0x6130:21 and, on the one-rope shaft, 0x6130:5 are
/// refused with "sub-index does not exist" (0x06090011). The EDS of the set (`hoistsim eds`)
/// lists the same twenty channels, and its sub-index count is what the node answers.
#[test]
fn a_sets_per_rope_load_cells_are_served_over_sdo_and_listed_in_its_eds() {
    let mut c = common::config("paper-case2-4ropes.toml");
    c.hil.profile = Profile::Canopen;
    let (mut lp, mut bus, _c) = common::memory_loop(&c);
    common::vtick(&mut lp);
    drain(&mut bus);
    let f32_at = |lp: &mut common::MemoryLoop, bus: &mut MemoryBus, sub: u8| {
        sdo_upload(lp, bus, 5, 0x6130, sub).map(f32::from_le_bytes)
    };
    for rope in 0..4 {
        for (q, (b, e)) in [(0, 0), (0, 1), (1, 0), (1, 1)].into_iter().enumerate() {
            let sub = 5 + 4 * rope as u8 + q as u8;
            let got = f32_at(&mut lp, &mut bus, sub).expect("served");
            // The SDO answer comes a tick after the value was written: read the cell the
            // sensors gave in the tick before this one's (the node's object is the last
            // published view).
            let want = lp.outputs().hoist.sensed.rope_tension_n[b][rope][e];
            assert!(
                (got as f64 - want).abs() < 2e3,
                "0x6130:{sub}: {got} N against the cell's {want} N"
            );
            assert!(got > 5e4, "a loaded rope: {got}");
        }
    }
    // The sum of the ropes' cells is near the branch's cell.
    let sum: f32 = (0..4)
        .map(|r| f32_at(&mut lp, &mut bus, 6 + 4 * r).unwrap())
        .sum();
    let branch = f32_at(&mut lp, &mut bus, 2).unwrap();
    assert!((sum - branch).abs() < 6e3, "{sum} against {branch}");
    assert_eq!(
        sdo_upload(&mut lp, &mut bus, 5, 0x6130, 21),
        Err(0x0609_0011)
    );
    assert_eq!(
        sdo_upload(&mut lp, &mut bus, 5, 0x6130, 0).map(|d| d[0]),
        Ok(20)
    );
    let (mut one, mut one_bus, _c) = common::memory_loop(&shaft());
    common::vtick(&mut one);
    drain(&mut one_bus);
    assert_eq!(
        sdo_upload(&mut one, &mut one_bus, 5, 0x6130, 5),
        Err(0x0609_0011)
    );
    // The EDS of the set.
    let dir = set_eds();
    let eds = std::fs::read_to_string(dir.path().join("rope-load-cells.eds")).unwrap();
    assert!(
        eds.contains("[6130sub14]\nParameterName=Rope 4 branch 2 at cabin 2 (N)"),
        "{eds}"
    );
    assert!(!eds.contains("[6130sub15]"), "{eds}");
    assert!(eds.contains("[6130sub0]"), "{eds}");
}

/// python `canopen` imports the EDS `hoistsim eds` writes for the four-rope shaft: the
/// load-cell node's 0x6130 has the branches' four sums and the sixteen per-rope channels,
/// each a read-only, PDO-mappable REAL32 named after its rope, branch and end.
#[test]
#[ignore = "needs python canopen (requirements.txt): tools/test runs it"]
fn python_canopen_imports_a_sets_eds_with_each_ropes_cells() {
    let py = common::python_with(&["canopen"]);
    let dir = set_eds();
    let script = r#"
import canopen, sys
od = canopen.import_od(sys.argv[1], node_id=5)
arr = od[0x6130]
for sub in range(1, 21):
    v = arr[sub]
    print(sub, v.access_type, int(v.pdo_mappable), v.data_type, v.name)
"#;
    let out = common::succeeds(
        std::process::Command::new(py)
            .args(["-c", script])
            .arg(dir.path().join("rope-load-cells.eds")),
        "python canopen's EDS import",
    );
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 20, "{out}");
    for l in &lines {
        assert!(
            l.contains(" ro 1 8 "),
            "read-only, mappable REAL32 (0x08): {l}"
        );
    }
    assert!(
        lines[19].ends_with("Rope 4 branch 2 at cabin 2 (N)"),
        "{out}"
    );
    assert!(
        lines[0].ends_with("Branch 1 at the wheel, all ropes (N)"),
        "{out}"
    );
}
