//! Sensors between the plant's truth and the bus: the wheel encoder (count resolution, can be
//! frozen or drift), the shaft position measurement of each cabin (a second, independent
//! position: it sees rope stretch and slip that the encoder cannot), load cells at both ends
//! of both branches (seeded Gaussian noise, first-order filter, can stick or be offset), and
//! slow-down and limit switches at configured depths. Deterministic: the noise comes from a
//! seeded generator stepped once per tick.

use crate::plant::output::Outputs;
use std::f64::consts::TAU;

/// Switch bits of [`crate::plant::Sensed::switches`]: cabin 1 slow-down at the top.
pub const SW_C1_SLOWDOWN_TOP: u8 = 1 << 0;
/// Cabin 1 limit switch at the top (beyond the stop).
pub const SW_C1_LIMIT_TOP: u8 = 1 << 1;
/// Cabin 1 slow-down at the bottom.
pub const SW_C1_SLOWDOWN_BOTTOM: u8 = 1 << 2;
// Bit 3: cabin 1's bottom limit switch; bits 4-7: cabin 2's, as cabin 1's shifted by 4.

/// Seed offset of the per-rope load cells' generator (any constant: a stream apart from the
/// branch cells').
const ROPE_STREAM: u64 = 0x9E37_79B9_7F4A_7C15;

/// Small, fast, seedable generator (SplitMix64); never allocates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// Seeded generator.
    pub(crate) fn new(seed: u64) -> Self {
        Self(seed)
    }
    /// Next 64 random bits.
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in (0, 1].
    pub(crate) fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }
    /// Standard normal (Box-Muller, one value per call).
    pub(crate) fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
    }
}

/// Immutable sensor parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SensorParams {
    /// Encoder counts per wheel revolution.
    pub(crate) counts_per_rev: f64,
    /// Shaft position resolution, m.
    pub(crate) position_resolution_m: f64,
    /// Load cell noise, N (1 sigma).
    pub(crate) load_noise_n: f64,
    /// Load cell filter time constant, s.
    pub(crate) load_tau_s: f64,
    /// Per-tick gain of the load cells' filter, 1 - e^(-dt/tau) (1 = unfiltered).
    pub(crate) load_gain: f64,
    /// Seed.
    pub(crate) seed: u64,
    /// Per cabin: slow-down switch depths (top, bottom), m.
    pub(crate) slowdown_m: [[f64; 2]; 2],
    /// Per cabin: limit switch depths (top, bottom), m.
    pub(crate) limit_m: [[f64; 2]; 2],
    /// Head ropes per side: a set (more than one) has a load cell at each end of every rope.
    pub(crate) ropes: usize,
}

/// Sensor state, including the injected sensor faults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorState {
    /// Noise generator.
    pub rng: SplitMix64,
    /// Encoder frozen at this count (injected fault).
    pub(crate) encoder_frozen: Option<i32>,
    /// Encoder drift (injected), counts/s.
    pub encoder_drift_counts_s: f64,
    /// Drift accumulated, counts.
    pub(crate) encoder_drift_counts: f64,
    /// Filtered load cell values, `[branch][end]`, N.
    pub(crate) load_filtered_n: [[f64; 2]; 2],
    /// Load cell stuck at its value (injected).
    pub(crate) load_stuck: [[bool; 2]; 2],
    /// Load cell offset (injected), N.
    pub load_offset_n: [[f64; 2]; 2],
    /// Noise generator of a set's per-rope load cells (its own stream: the branch cells'
    /// noise is the same with or without a set).
    pub(crate) rope_rng: SplitMix64,
    /// Filtered per-rope load cells, `[branch][rope][end]`, N.
    pub(crate) rope_filtered_n: [[[f64; 2]; crate::plant::MAX_ROPES]; 2],
    started: bool,
}

impl SensorState {
    /// Fresh sensors.
    pub(crate) fn new(p: &SensorParams) -> Self {
        Self {
            rng: SplitMix64::new(p.seed),
            encoder_frozen: None,
            encoder_drift_counts_s: 0.0,
            encoder_drift_counts: 0.0,
            load_filtered_n: [[0.0; 2]; 2],
            load_stuck: [[false; 2]; 2],
            load_offset_n: [[0.0; 2]; 2],
            rope_rng: SplitMix64::new(p.seed ^ ROPE_STREAM),
            rope_filtered_n: [[[0.0; 2]; crate::plant::MAX_ROPES]; 2],
            started: false,
        }
    }

    /// Current raw encoder count (without freeze), counts.
    pub(crate) fn encoder_raw(&self, p: &SensorParams, wheel_angle_rad: f64) -> i32 {
        let c = (wheel_angle_rad / TAU * p.counts_per_rev + self.encoder_drift_counts).floor();
        if c.is_finite() {
            (c as i64) as i32 // wraps like a 32-bit counter
        } else {
            0
        }
    }

    /// Read every sensor from the truth in `out` into `out.hoist.sensed`.
    pub(crate) fn read(&mut self, p: &SensorParams, dt_s: f64, out: &mut Outputs) {
        self.encoder_drift_counts += self.encoder_drift_counts_s * dt_s;
        let count = match self.encoder_frozen {
            Some(c) => c,
            None => self.encoder_raw(p, out.drum_angle_rad),
        };
        let sensed = &mut out.hoist.sensed;
        sensed.encoder_count = count;
        let res = p.position_resolution_m;
        let mut sw = 0u8;
        for c in 0..2 {
            let d = out.cabin[c].depth_m;
            sensed.cabin_depth_m[c] = if res > 0.0 {
                (d / res).round() * res
            } else {
                d
            };
            let bits = [
                d <= p.slowdown_m[c][0],
                d <= p.limit_m[c][0],
                d >= p.slowdown_m[c][1],
                d >= p.limit_m[c][1],
            ];
            for (k, on) in bits.iter().enumerate() {
                if *on {
                    sw |= 1 << (k + 4 * c);
                }
            }
        }
        sensed.switches = sw;
        let k = p.load_gain;
        for b in 0..2 {
            let truth = [out.branch[b].tension_drum_n, out.branch[b].tension_cabin_n];
            for e in 0..2 {
                // The generator advances every tick for every cell, so a stuck cell does not
                // shift the other cells' noise (faults stay local).
                let noise = p.load_noise_n * self.rng.normal();
                if self.load_stuck[b][e] {
                    continue;
                }
                let raw = truth[e] + noise;
                let f = &mut self.load_filtered_n[b][e];
                if self.started {
                    *f += (raw - *f) * k;
                } else {
                    *f = raw;
                }
            }
        }
        // A set's per-rope cells: the same noise and filter, their own generator.
        if p.ropes > 1 {
            for b in 0..2 {
                for i in 0..p.ropes.min(crate::plant::MAX_ROPES) {
                    for e in 0..2 {
                        let raw =
                            out.rope_tension_n[b][i][e] + p.load_noise_n * self.rope_rng.normal();
                        let f = &mut self.rope_filtered_n[b][i][e];
                        if self.started {
                            *f += (raw - *f) * k;
                        } else {
                            *f = raw;
                        }
                    }
                }
            }
        }
        self.started = true;
        for b in 0..2 {
            for e in 0..2 {
                out.hoist.sensed.tension_n[b][e] =
                    self.load_filtered_n[b][e] + self.load_offset_n[b][e];
            }
        }
        if p.ropes > 1 {
            out.hoist.sensed.rope_tension_n = self.rope_filtered_n;
        } else {
            for b in 0..2 {
                out.hoist.sensed.rope_tension_n[b][0] = out.hoist.sensed.tension_n[b];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generator_is_seeded_and_normal_has_unit_variance() {
        let mut a = SplitMix64::new(7);
        let mut b = SplitMix64::new(7);
        assert_eq!(a.next_u64(), b.next_u64());
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let x = a.normal();
            s += x;
            s2 += x * x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "variance {var}");
    }
}
