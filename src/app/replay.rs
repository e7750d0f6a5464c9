//! `hoistsim replay DIR`: re-run the plant offline with the inputs a live run applied, tick
//! by tick, and compare the trace with the live one (bit-identical by construction: same
//! config, same inputs, same code path).

use crate::config::Config;
use crate::plant::faults::PlantFaultEvent;
use crate::plant::hoist::{Hoist, HoistState};
use crate::plant::{Drive, Input, Model};
use crate::rt::record::{CONFIG, FAULTS, INPUTS, META, TRACE};
use crate::rt::tick::{advance_plant, replay_fault};
use crate::sim::trace;
use std::io::Write;
use std::path::Path;
use thiserror::Error;

/// Replay failure.
#[derive(Debug, Error)]
pub enum ReplayError {
    /// Files.
    #[error("{path}: {message}")]
    File {
        /// File.
        path: String,
        /// Problem.
        message: String,
    },
    /// Config.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
}

/// Outcome.
#[derive(Debug)]
pub struct ReplayOutcome {
    /// Ticks replayed.
    pub ticks: u64,
    /// The replayed trace equals the recorded one byte for byte.
    pub identical: bool,
    /// First differing line (1-based), if any.
    pub first_difference: Option<usize>,
}

fn file_err(p: &Path, m: impl ToString) -> ReplayError {
    ReplayError::File {
        path: p.display().to_string(),
        message: m.to_string(),
    }
}

/// Parse `inputs.csv`.
pub fn read_inputs(path: &Path) -> Result<Vec<(u64, Input)>, ReplayError> {
    let text = std::fs::read_to_string(path).map_err(|e| file_err(path, e))?;
    parse_inputs(&text).map_err(|m| file_err(path, m))
}

/// Parse the text of `inputs.csv` (header, then `tick,drive_torque_nm,brake_torque_nm` rows with
/// strictly increasing ticks; NaN torque = prescribed). The error names the line.
pub fn parse_inputs(text: &str) -> Result<Vec<(u64, Input)>, String> {
    let mut v: Vec<(u64, Input)> = Vec::new();
    let mut lines = text.lines();
    match lines.next() {
        Some("tick,drive_torque_nm,brake_torque_nm") => {}
        _ => return Err("line 1: expected the header tick,drive_torque_nm,brake_torque_nm".into()),
    }
    for (n, line) in lines.enumerate() {
        let bad = || {
            format!(
                "line {}: expected tick,drive_torque_nm,brake_torque_nm",
                n + 2
            )
        };
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 3 {
            return Err(bad());
        }
        let tick: u64 = f[0].parse().map_err(|_| bad())?;
        let t: f64 = f[1].parse().map_err(|_| bad())?;
        let b: f64 = f[2].parse().map_err(|_| bad())?;
        if v.last().is_some_and(|(last, _)| *last >= tick) {
            return Err(format!("line {}: tick {tick} does not increase", n + 2));
        }
        let drive = if t.is_nan() {
            Drive::Prescribed
        } else {
            Drive::Torque { torque_nm: t }
        };
        v.push((
            tick,
            Input {
                drive,
                brake_torque_nm: b,
            },
        ));
    }
    Ok(v)
}

/// One row of `faults.csv`: a plant fault starting or ending, or a supervision reset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultRow {
    /// A plant fault (start or end).
    Fault(u64, bool, PlantFaultEvent),
    /// The supervision latches were reset (recovery edge).
    Reset(u64),
}

impl FaultRow {
    /// Its tick.
    pub fn tick(&self) -> u64 {
        match self {
            FaultRow::Fault(t, _, _) | FaultRow::Reset(t) => *t,
        }
    }
}

/// Parse `faults.csv` (absent in recordings made before fault injection existed: none).
pub fn read_faults(path: &Path) -> Result<Vec<FaultRow>, ReplayError> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(path).map_err(|e| file_err(path, e))?;
    parse_faults(&text).map_err(|m| file_err(path, m))
}

/// Parse the text of `faults.csv`; ticks must not decrease. The error names the line.
pub fn parse_faults(text: &str) -> Result<Vec<FaultRow>, String> {
    let header = crate::plant::faults::CSV_HEADER;
    let mut lines = text.lines();
    if lines.next() != Some(header) {
        return Err(format!("line 1: expected the header {header}"));
    }
    let reset = format!(",1,{},0.0,0.0,0.0", crate::plant::faults::RESET_KIND);
    let mut v: Vec<FaultRow> = Vec::new();
    for (n, line) in lines.enumerate() {
        let bad = || format!("line {}: expected {header}", n + 2);
        let row = match line.strip_suffix(reset.as_str()) {
            Some(t) => FaultRow::Reset(t.parse().map_err(|_| bad())?),
            None => {
                let (t, on, f) = PlantFaultEvent::parse_csv_row(line).ok_or_else(bad)?;
                FaultRow::Fault(t, on, f)
            }
        };
        if v.last().is_some_and(|last| last.tick() > row.tick()) {
            return Err(format!("line {}: tick {} goes back", n + 2, row.tick()));
        }
        v.push(row);
    }
    Ok(v)
}

/// Replay `dir`, writing `out` (default `DIR/replay-trace.csv`).
pub fn replay(dir: &Path, out: Option<&Path>) -> Result<ReplayOutcome, ReplayError> {
    let cfg = Config::load(&dir.join(CONFIG))?;
    let inputs = read_inputs(&dir.join(INPUTS))?;
    let meta_p = dir.join(META);
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&meta_p).map_err(|e| file_err(&meta_p, e))?)
            .map_err(|e| file_err(&meta_p, e))?;
    let ticks = meta["ticks"]
        .as_u64()
        .ok_or_else(|| file_err(&meta_p, "no ticks"))?;
    let model = Model::new(&cfg);
    let mut state = model.initial_state();
    let hoist = Hoist::new(&cfg, &model);
    let mut hs = HoistState::new(&hoist, &model, &mut state);
    let faults = read_faults(&dir.join(FAULTS))?;
    let mut kf = 0;
    let e0 = state.initial_mechanical_j;
    let every = cfg.sim.trace_every as u64;
    let out_p = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| dir.join("replay-trace.csv"));
    let mut w =
        std::io::BufWriter::new(std::fs::File::create(&out_p).map_err(|e| file_err(&out_p, e))?);
    let io = |e: std::io::Error| file_err(&out_p, e);
    trace::write_header(&mut w).map_err(io)?;
    trace::write_row(&mut w, &state.out, e0).map_err(io)?;
    let mut k = 0;
    let mut input = Input {
        drive: Drive::Torque { torque_nm: 0.0 },
        brake_torque_nm: cfg.hil.brake_torque_nm,
    };
    for tick in 1..=ticks {
        while k < inputs.len() && inputs[k].0 <= tick {
            input = inputs[k].1;
            k += 1;
        }
        while kf < faults.len() && faults[kf].tick() <= tick {
            match faults[kf] {
                FaultRow::Fault(_, on, f) => replay_fault(&hoist, &model, &mut hs, &f, on),
                FaultRow::Reset(_) => hs.sup.reset(),
            }
            kf += 1;
        }
        advance_plant(&hoist, &model, &mut state, &mut hs, &input);
        if tick % every == 0 || tick == ticks {
            trace::write_row(&mut w, &state.out, e0).map_err(io)?;
        }
    }
    w.flush().map_err(io)?;
    drop(w);
    let live_p = dir.join(TRACE);
    let live = std::fs::read_to_string(&live_p).map_err(|e| file_err(&live_p, e))?;
    let ours = std::fs::read_to_string(&out_p).map_err(|e| file_err(&out_p, e))?;
    let first_difference = live
        .lines()
        .zip(ours.lines())
        .position(|(a, b)| a != b)
        .map(|i| i + 1)
        .or_else(|| {
            let (a, b) = (live.lines().count(), ours.lines().count());
            (a != b).then_some(a.min(b) + 1)
        });
    Ok(ReplayOutcome {
        ticks,
        identical: first_difference.is_none(),
        first_difference,
    })
}
