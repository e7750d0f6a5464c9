//! Faults injected into the plant itself (a scenario event or `hoistsim inject`): changes of
//! the physics (payload, rope stiffness and damping, brake fade) and of the sensors (encoder
//! frozen or drifting, load cell stuck or offset). Each starts at a tick and, if it has a
//! duration, is undone at a later tick; both are recorded, so `replay` reproduces the run.

use super::HoistData;
use crate::plant::Model;

/// One plant fault. `Copy`, no heap: it crosses the real-time boundary in a channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlantFaultEvent {
    /// Add `delta_kg` to cabin `cabin` (0 or 1), e.g. a skip that stays loaded.
    Payload {
        /// Cabin index (0 = cabin 1).
        cabin: usize,
        /// Mass added (negative removes), kg.
        delta_kg: f64,
    },
    /// Rope axial stiffness EA times `factor`: of every rope, or of one rope of a set (a
    /// rope that lost strands).
    RopeStiffness {
        /// Factor, -.
        factor: f64,
        /// The rope of the set (0 = rope 1), or `None` for every rope.
        rope: Option<u8>,
    },
    /// Rope damping (Kelvin-Voigt time) times `factor`.
    RopeDamping {
        /// Factor, -.
        factor: f64,
    },
    /// The safety brake keeps only `remaining` of its torque (0..1).
    BrakeFade {
        /// Remaining fraction, -.
        remaining: f64,
    },
    /// The encoder count stops changing.
    EncoderFreeze,
    /// The encoder drifts by `counts_per_s`.
    EncoderDrift {
        /// Drift, counts/s.
        counts_per_s: f64,
    },
    /// A load cell holds its last value. `branch` 0/1, `end` 0 = wheel, 1 = cabin.
    LoadCellStuck {
        /// Branch index.
        branch: usize,
        /// End index.
        end: usize,
    },
    /// A load cell reads `offset_n` high.
    LoadCellOffset {
        /// Branch index.
        branch: usize,
        /// End index.
        end: usize,
        /// Offset, N.
        offset_n: f64,
    },
}

impl PlantFaultEvent {
    /// One `faults.csv` row: tick, 1/0, kind, then up to three parameters.
    pub fn csv_row(&self, tick: u64, on: bool) -> String {
        let (a, b, c) = match *self {
            PlantFaultEvent::Payload { cabin, delta_kg } => (cabin as f64, delta_kg, 0.0),
            // The rope as 1-based, 0 for all (rows written before sets had none).
            PlantFaultEvent::RopeStiffness { factor, rope } => {
                (factor, rope.map_or(0.0, |r| f64::from(r) + 1.0), 0.0)
            }
            PlantFaultEvent::RopeDamping { factor } => (factor, 0.0, 0.0),
            PlantFaultEvent::BrakeFade { remaining } => (remaining, 0.0, 0.0),
            PlantFaultEvent::EncoderFreeze => (0.0, 0.0, 0.0),
            PlantFaultEvent::EncoderDrift { counts_per_s } => (counts_per_s, 0.0, 0.0),
            PlantFaultEvent::LoadCellStuck { branch, end } => (branch as f64, end as f64, 0.0),
            PlantFaultEvent::LoadCellOffset {
                branch,
                end,
                offset_n,
            } => (branch as f64, end as f64, offset_n),
        };
        // `{:?}` of f64 round-trips exactly.
        format!("{tick},{},{},{a:?},{b:?},{c:?}", on as u8, self.name())
    }

    /// Parse a `faults.csv` row: (tick, on, fault).
    pub fn parse_csv_row(line: &str) -> Option<(u64, bool, Self)> {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 6 {
            return None;
        }
        let tick: u64 = f[0].parse().ok()?;
        let on = match f[1] {
            "1" => true,
            "0" => false,
            _ => return None,
        };
        let a: f64 = f[3].parse().ok()?;
        let b: f64 = f[4].parse().ok()?;
        let c: f64 = f[5].parse().ok()?;
        if !(a.is_finite() && b.is_finite() && c.is_finite()) {
            return None;
        }
        let idx = |x: f64| -> Option<usize> { (x == 0.0 || x == 1.0).then_some(x as usize) };
        let ev = match f[2] {
            "payload" => PlantFaultEvent::Payload {
                cabin: idx(a)?,
                delta_kg: b,
            },
            "rope-stiffness" if a > 0.0 => PlantFaultEvent::RopeStiffness {
                factor: a,
                rope: match b {
                    0.0 => None,
                    r if (1.0..=crate::plant::MAX_ROPES as f64).contains(&r)
                        && r.fract() == 0.0 =>
                    {
                        Some(r as u8 - 1)
                    }
                    _ => return None,
                },
            },
            "rope-damping" if a > 0.0 => PlantFaultEvent::RopeDamping { factor: a },
            "brake-fade" if (0.0..=1.0).contains(&a) => PlantFaultEvent::BrakeFade { remaining: a },
            "encoder-freeze" => PlantFaultEvent::EncoderFreeze,
            "encoder-drift" => PlantFaultEvent::EncoderDrift { counts_per_s: a },
            "load-cell-stuck" => PlantFaultEvent::LoadCellStuck {
                branch: idx(a)?,
                end: idx(b)?,
            },
            "load-cell-offset" => PlantFaultEvent::LoadCellOffset {
                branch: idx(a)?,
                end: idx(b)?,
                offset_n: c,
            },
            _ => return None,
        };
        Some((tick, on, ev))
    }

    /// Short name (reports, recording).
    pub(crate) fn name(&self) -> &'static str {
        match self {
            PlantFaultEvent::Payload { .. } => "payload",
            PlantFaultEvent::RopeStiffness { .. } => "rope-stiffness",
            PlantFaultEvent::RopeDamping { .. } => "rope-damping",
            PlantFaultEvent::BrakeFade { .. } => "brake-fade",
            PlantFaultEvent::EncoderFreeze => "encoder-freeze",
            PlantFaultEvent::EncoderDrift { .. } => "encoder-drift",
            PlantFaultEvent::LoadCellStuck { .. } => "load-cell-stuck",
            PlantFaultEvent::LoadCellOffset { .. } => "load-cell-offset",
        }
    }

    /// Start (`on`) or undo (`!on`) the fault.
    pub(crate) fn apply(&self, model: &Model, hs: &mut HoistData, on: bool) {
        let base = &model.params;
        match *self {
            PlantFaultEvent::Payload { cabin, delta_kg } => {
                let c = cabin.min(1);
                hs.live.cabin_mass_kg[c] += if on { delta_kg } else { -delta_kg };
            }
            PlantFaultEvent::RopeStiffness { factor, rope: None } => {
                hs.live
                    .scale_stiffness_from(base, if on { factor } else { 1.0 });
            }
            PlantFaultEvent::RopeStiffness {
                factor,
                rope: Some(i),
            } => {
                hs.live.scale_rope_stiffness_from(
                    base,
                    usize::from(i),
                    if on { factor } else { 1.0 },
                );
            }
            PlantFaultEvent::RopeDamping { factor } => {
                hs.live.eta_s = if on { base.eta_s * factor } else { base.eta_s };
            }
            PlantFaultEvent::BrakeFade { remaining } => {
                hs.act.brake_health = if on { remaining.clamp(0.0, 1.0) } else { 1.0 };
            }
            PlantFaultEvent::EncoderFreeze => {
                hs.sens.encoder_frozen = if on {
                    Some(
                        hs.sens
                            .encoder_raw(&model.hoist.sensors, hs.wheel.body.angle_rad),
                    )
                } else {
                    None
                };
            }
            PlantFaultEvent::EncoderDrift { counts_per_s } => {
                hs.sens.encoder_drift_counts_s = if on { counts_per_s } else { 0.0 };
            }
            PlantFaultEvent::LoadCellStuck { branch, end } => {
                hs.sens.load_stuck[branch.min(1)][end.min(1)] = on;
            }
            PlantFaultEvent::LoadCellOffset {
                branch,
                end,
                offset_n,
            } => {
                hs.sens.load_offset_n[branch.min(1)][end.min(1)] = if on { offset_n } else { 0.0 };
            }
        }
        hs.faults_active = if on {
            hs.faults_active.saturating_add(1)
        } else {
            hs.faults_active.saturating_sub(1)
        };
    }
}
