//! `hoistsim replay DIR`: re-run the plant offline with the inputs a live run applied, tick
//! by tick, and compare the trace with the live one (bit-identical by construction: same
//! config, same inputs, same code path), and the plant frames of the candump log with the
//! frames the replayed outputs encode to.
//!
//! A recording cut short (kill -9, a full disk: no final `meta.json`) is replayed up to its
//! last complete trace row and reported as truncated there. The number of ticks replayed never
//! exceeds what the trace shows, whatever `meta.json` says.

use super::error::ReplayError;
use crate::can::candump;
use crate::can::dbc::PlantStatus;
use crate::plant::{Drive, Input};
use crate::record::faults::FaultRow;
use crate::record::meta::Meta;
use crate::record::{self, trace, CONFIG, FAULTS, FRAMES, INPUTS, TRACE};
use crate::rt::frames::{frame_count, plant_frames, StatusFlags, StatusView, MAX_PLANT_FRAMES};
use crate::rt::latch::CommandLatch;
use crate::rt::tick::advance_plant;
use std::io::Write;
use std::path::Path;

/// `hoistsim replay DIR`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recording directory (from `run --record`).
    pub(crate) dir: std::path::PathBuf,
    /// Output trace (default DIR/replay-trace.csv).
    #[arg(long)]
    pub(crate) out: Option<std::path::PathBuf>,
}

/// Re-run a recording offline; exit 1 unless its trace and frames are reproduced bit for bit.
pub fn exec(a: Args) -> super::Result<super::Ended> {
    let r = replay(&a.dir, a.out.as_deref())?;
    if let Some(t) = r.truncated_at {
        println!(
            "the recording is truncated at tick {t} (it did not end normally{}): replaying its complete prefix",
            r.failure
                .as_deref()
                .map(|f| format!(": {f}"))
                .unwrap_or_default()
        );
    }
    if r.identical {
        println!(
            "replay of {} ticks: trace identical to the live run",
            r.ticks
        );
    } else {
        println!(
            "replay of {} ticks differs from the live trace at line {}",
            r.ticks,
            r.first_difference.map_or("?".into(), |l| l.to_string())
        );
    }
    match r.frame_difference {
        None => println!(
            "{} logged plant frames identical to the replay's",
            r.frames_checked
        ),
        Some((tick, id)) => println!(
            "logged plant frame {id:03X} at tick {tick} differs from the replay's ({} compared)",
            r.frames_checked
        ),
    }
    Ok(if r.passed() {
        super::Ended::Pass
    } else {
        super::Ended::Failed
    })
}

/// Outcome.
#[derive(Debug)]
pub struct ReplayOutcome {
    /// Ticks replayed.
    pub ticks: u64,
    /// The replayed trace equals the recorded one byte for byte (up to the truncation).
    pub identical: bool,
    /// First differing trace line (1-based), if any.
    pub first_difference: Option<usize>,
    /// The recording ended early at this tick (no final `meta.json`, or a cut-off file).
    pub(crate) truncated_at: Option<u64>,
    /// Why, when the recording says (e.g. the disk was full).
    pub(crate) failure: Option<String>,
    /// Plant frames of the candump log compared with the replay.
    pub(crate) frames_checked: u64,
    /// The first logged plant frame that differs: (tick, id).
    pub(crate) frame_difference: Option<(u64, u32)>,
}

impl ReplayOutcome {
    /// Trace and frames identical.
    pub(crate) fn passed(&self) -> bool {
        self.identical && self.frame_difference.is_none()
    }
}

fn file_err(p: &Path, m: impl ToString) -> ReplayError {
    ReplayError::File {
        path: p.display().to_string(),
        message: m.to_string(),
    }
}

/// Largest recording file read, bytes (a 1-hour soak's trace is ~40 MB).
pub(crate) const MAX_FILE_BYTES: u64 = 8 << 30;

fn read(p: &Path) -> Result<String, ReplayError> {
    let m = std::fs::metadata(p).map_err(|e| file_err(p, e))?;
    if !m.is_file() {
        return Err(file_err(p, "not a regular file"));
    }
    if m.len() > MAX_FILE_BYTES {
        return Err(file_err(p, format!("larger than {MAX_FILE_BYTES} bytes")));
    }
    std::fs::read_to_string(p).map_err(|e| file_err(p, e))
}

/// Parse `inputs.csv` text (see [`record::inputs`]).
pub fn parse_inputs(text: &str) -> Result<Vec<(u64, Input)>, String> {
    record::inputs::parse(text).map(|(v, _)| v)
}

/// Parse `faults.csv` text (see [`record::faults`]).
pub fn parse_faults(text: &str) -> Result<Vec<FaultRow>, String> {
    record::faults::parse(text).map(|(v, _)| v)
}

/// The tick of a trace row (its first column is the plant time).
fn row_tick(row: &str, dt_s: f64) -> Option<u64> {
    let t: f64 = row.split(',').next()?.parse().ok()?;
    (t.is_finite() && t >= 0.0).then(|| (t / dt_s).round() as u64)
}

/// Replay `dir`, writing `out` (default `DIR/replay-trace.csv`).
pub fn replay(dir: &Path, out: Option<&Path>) -> Result<ReplayOutcome, ReplayError> {
    let cfg = crate::model::load_config(&dir.join(CONFIG))?;
    let meta_p = dir.join(record::META);
    let meta = Meta::read(dir).map_err(|e| file_err(&meta_p, e))?;
    if (meta.dt_s - cfg.sim.dt_s).abs() > 1e-15 {
        return Err(file_err(&meta_p, "dt_s differs from the stored config"));
    }
    let inputs_p = dir.join(INPUTS);
    let (inputs, inputs_cut) =
        record::inputs::parse(&read(&inputs_p)?).map_err(|m| file_err(&inputs_p, m))?;
    let faults_p = dir.join(FAULTS);
    let (faults, faults_cut) = if faults_p.exists() {
        record::faults::parse(&read(&faults_p)?).map_err(|m| file_err(&faults_p, m))?
    } else {
        (Vec::new(), false)
    };
    record::faults::check_ropes(&faults, cfg.hoist_rope.ropes_per_side)
        .map_err(|m| file_err(&faults_p, m))?;
    // The live trace: its complete rows say how far the recording got.
    let live_p = dir.join(TRACE);
    let live_text = read(&live_p)?;
    let (live_body, trace_cut) = record::inputs::complete_lines(&live_text);
    let last_tick = live_body
        .lines()
        .skip(1)
        .last()
        .and_then(|r| row_tick(r, cfg.sim.dt_s))
        .ok_or_else(|| file_err(&live_p, "no complete trace row"))?;
    let truncated = !meta.complete || trace_cut || inputs_cut || faults_cut;
    let ticks = match (meta.complete, meta.ticks) {
        (true, Some(t)) if t != last_tick && !truncated => {
            return Err(file_err(
                &meta_p,
                format!("says {t} ticks, but the trace ends at tick {last_tick}: the recording is inconsistent"),
            ))
        }
        _ => last_tick,
    };

    let model = crate::model::build(&cfg);
    let mut state = crate::plant::Data::new(&model);
    let mut kf = 0;
    let e0 = state.initial_mechanical_j;
    let every = cfg.sim.trace_every as u64;
    let out_p = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| dir.join("replay-trace.csv"));
    let out_err = |e: std::io::Error| ReplayError::Output {
        path: out_p.display().to_string(),
        message: e.to_string(),
    };
    let mut w = std::io::BufWriter::new(std::fs::File::create(&out_p).map_err(out_err)?);
    let io = out_err;
    trace::write_header(&mut w).map_err(io)?;
    trace::write_row(&mut w, &state.out, e0).map_err(io)?;
    // The logged plant frames (the status frame carries the loop's state, not the plant's:
    // not compared), by tick.
    let frames_p = dir.join(FRAMES);
    let mut logged: std::collections::BTreeMap<u64, Vec<crate::can::Frame>> = Default::default();
    // A complete recording knows how many frames it logged: a frame log that is missing,
    // empty or shorter is refused (its plant frames could not be checked).
    if let (true, Some(n)) = (meta.complete, meta.frames_logged) {
        let lines = if frames_p.exists() {
            let text = read(&frames_p)?;
            let (body, _) = record::inputs::complete_lines(&text);
            body.lines().count() as u64
        } else {
            0
        };
        if lines != n {
            return Err(file_err(
                &frames_p,
                format!(
                    "holds {lines} complete frame lines, but the recording logged {n}: the frame log is missing, cut or replaced, so the plant frames cannot be checked"
                ),
            ));
        }
    }
    let canopen =
        (cfg.hil.profile == crate::config::Profile::Canopen).then(|| CanOpenCheck::of(&cfg));
    let mut remapped = std::collections::BTreeSet::new();
    if frames_p.exists() {
        let text = read(&frames_p)?;
        let (body, _) = record::inputs::complete_lines(&text);
        let dt_us = cfg.sim.dt_s * 1e6;
        // Frame times in the run (the log carries the recording's wall-clock epoch).
        let epoch_us = meta.frames_epoch_us();
        let frame_of = |line: &str| {
            candump::parse_line(line)
                .ok()
                .and_then(|(_, f)| record::meta::run_time(f, epoch_us))
        };
        if let Some(co) = &canopen {
            // Under the CANopen profile the process values of the default TPDOs are checked:
            // a node whose TPDO parameters an SDO request touched is left out (its mapping
            // may have changed), and it is said below.
            for line in body.lines() {
                if let Some(f) = frame_of(line) {
                    if let Some(node) = co.remapped_by(&f) {
                        remapped.insert(node);
                    }
                }
            }
        }
        for line in body.lines() {
            if let Some(f) = frame_of(line) {
                if let Some(co) = &canopen {
                    if co.checked(&f, &remapped) {
                        let tick = (f.t_us as f64 / dt_us).round() as u64;
                        if tick <= ticks {
                            logged.entry(tick).or_default().push(f);
                        }
                    }
                    continue;
                }
                let plant_id = crate::can::dbc::MESSAGES
                    .iter()
                    .any(|(_, id, ext)| *id == f.id && !ext)
                    && f.id != crate::can::dbc::DriveCommand::ID
                    && f.id != PlantStatus::ID;
                if plant_id {
                    let tick = (f.t_us as f64 / dt_us).round() as u64;
                    if tick <= ticks {
                        logged.entry(tick).or_default().push(f);
                    }
                }
            }
        }
    }
    let mut frames_checked = 0;
    let mut frame_difference = None;
    let mut encoded = [crate::can::Frame::default(); MAX_PLANT_FRAMES];
    let sent = frame_count(model.params.rope_count);
    let latch = CommandLatch::default();
    let mut k = 0;
    let mut input = Input {
        drive: Drive::Torque { torque_nm: 0.0 },
        brake_torque_nm: cfg.hil.brake_torque_nm,
        commanded_torque_nm: 0.0,
    };
    for tick in 1..=ticks {
        while k < inputs.len() && inputs[k].0 <= tick {
            input = inputs[k].1;
            k += 1;
        }
        while kf < faults.len() && faults[kf].tick() <= tick {
            match faults[kf] {
                FaultRow::Fault(_, on, f) => f.apply(&model, &mut state.hoist, on),
                FaultRow::Reset(_) => state.hoist.sup.reset(),
            }
            kf += 1;
        }
        advance_plant(&model, &mut state, &input);
        if tick % every == 0 || tick == ticks {
            trace::write_row(&mut w, &state.out, e0).map_err(io)?;
        }
        if let (Some(fs), Some(co)) = (logged.get(&tick), &canopen) {
            for f in fs {
                frames_checked += 1;
                if !co.matches(f, &state.out) && frame_difference.is_none() {
                    frame_difference = Some((tick, f.id));
                }
            }
        } else if let Some(fs) = logged.get(&tick) {
            plant_frames(
                &mut encoded,
                model.params.rope_count,
                &state.out,
                StatusView {
                    latch: &latch,
                    fault: state.fault,
                    flags: StatusFlags::default(),
                },
                tick,
                0,
                &input,
                &state.hoist.sup,
                false,
                state.hoist.live.radius_m,
            );
            for f in fs {
                frames_checked += 1;
                // A client may have sent a frame with a plant id at the same time (the plant
                // rejected it): a match among the replay's frames is enough.
                let same = encoded[..sent]
                    .iter()
                    .any(|e| e.id == f.id && e.payload() == f.payload());
                if !same && frame_difference.is_none() {
                    frame_difference = Some((tick, f.id));
                }
            }
        }
    }
    w.flush().map_err(io)?;
    drop(w);
    let ours = read(&out_p)?;
    let first_difference = live_body
        .lines()
        .zip(ours.lines())
        .position(|(a, b)| a != b)
        .map(|i| i + 1)
        .or_else(|| {
            let (a, b) = (live_body.lines().count(), ours.lines().count());
            (a != b).then_some(a.min(b) + 1)
        });
    Ok(ReplayOutcome {
        ticks,
        identical: first_difference.is_none(),
        first_difference,
        truncated_at: truncated.then_some(ticks),
        failure: meta.failure,
        frames_checked,
        frame_difference,
    })
}

/// What replay checks of a CANopen recording: the process values of the default TPDOs of
/// the drive (position actual = the drum encoder count), the drum encoder (its count) and the
/// load cells (rope 1 at the wheel and at the cabin), against the replayed outputs.
struct CanOpenCheck {
    drive: u8,
    drum: u8,
    cells: u8,
}

impl CanOpenCheck {
    fn of(cfg: &crate::config::Config) -> Self {
        let ids = cfg.canopen.node_ids();
        Self {
            drive: ids[0],
            drum: ids[3],
            cells: ids[4],
        }
    }

    /// The node whose TPDO parameters (0x1800-0x1BFF) this SDO download request writes.
    fn remapped_by(&self, f: &crate::can::Frame) -> Option<u8> {
        let p = f.payload();
        let node = f.id.checked_sub(0x600)? as u8;
        let index = u16::from_le_bytes([*p.get(1)?, *p.get(2)?]);
        (f.id & 0x780 == 0x600 && p[0] >> 5 == 1 && (0x1800..0x1C00).contains(&index))
            .then_some(node)
    }

    fn checked(&self, f: &crate::can::Frame, remapped: &std::collections::BTreeSet<u8>) -> bool {
        [(self.drive, 8), (self.drum, 6), (self.cells, 8)]
            .iter()
            .any(|&(n, len)| f.id == 0x180 + n as u32 && f.len == len && !remapped.contains(&n))
    }

    fn matches(&self, f: &crate::can::Frame, o: &crate::plant::Outputs) -> bool {
        let p = f.payload();
        let s = &o.hoist.sensed;
        let count = s.encoder_count.to_le_bytes();
        if f.id == 0x180 + self.drive as u32 {
            p[4..8] == count
        } else if f.id == 0x180 + self.drum as u32 {
            p[0..4] == count
        } else {
            let a = (s.tension_n[0][0] as f32).to_le_bytes();
            let b = (s.tension_n[0][1] as f32).to_le_bytes();
            p[0..4] == a && p[4..8] == b
        }
    }
}
