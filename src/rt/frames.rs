//! The plant frames of one publish instant, encoded from the outputs and the loop's state
//! (pure: no bus, no clock). Sensor values (shaft position, load cells, encoder) go on the
//! bus; the truth stays in the trace.

use super::latch::{CommandLatch, Mode};
use crate::can::dbc::{
    PlantCabin1, PlantCabin2, PlantDrum, PlantElongation, PlantRope1, PlantRope2, PlantRope3,
    PlantRope4, PlantRope5, PlantRope6, PlantRope7, PlantRope8, PlantRopeCreepA, PlantRopeCreepB,
    PlantStatus, PlantSupervision, PlantTensions,
};
use crate::can::Frame;
use crate::plant::hoist::supervision::SupervisionState;
use crate::plant::{Drive, Input, Outputs, PlantFault};

/// Flags gathered between two status frames.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct StatusFlags {
    /// A command was rejected.
    pub(crate) bad_input: bool,
    /// The bus reported an error.
    pub(crate) bus_error: bool,
    /// A plant frame could not be queued.
    pub(crate) tx_overflow: bool,
    /// A signal was saturated.
    pub(crate) saturated: bool,
    /// The loop stalled beyond `hil.max_stall_ms` within the hold time.
    pub(crate) timing_degraded: bool,
}

/// Number of plant frames per publish instant on a shaft with one rope per side.
pub(crate) const PLANT_FRAMES: usize = 7;

/// Most plant frames per publish instant: a set of [`crate::plant::MAX_ROPES`] ropes adds one
/// `PlantRope<i>` frame per rope and the two creep frames, before the status frame.
pub(crate) const MAX_PLANT_FRAMES: usize = PLANT_FRAMES + crate::plant::MAX_ROPES + 2;

/// What the status frame reports besides the outputs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StatusView<'a> {
    /// The latch (mode, causes).
    pub(crate) latch: &'a CommandLatch,
    /// The plant's latched fault.
    pub(crate) fault: Option<PlantFault>,
    /// Flags since the last status frame.
    pub(crate) flags: StatusFlags,
}

/// Encode the plant frames of one publish instant, status last (lockstep controllers wait
/// for it as the end-of-tick marker): the first `frame_count(ropes)` of `out`. Returns the
/// number of saturated signals.
#[allow(clippy::too_many_arguments)]
pub(crate) fn plant_frames(
    out: &mut [Frame; MAX_PLANT_FRAMES],
    ropes: usize,
    o: &Outputs,
    view: StatusView<'_>,
    tick: u64,
    rejected_total: u64,
    input: &Input,
    hsup: &SupervisionState,
    fault_injected: bool,
    radius_m: f64,
) -> u32 {
    let mut sat = 0;
    let t_us = (o.t_s * 1e6).round() as u64;
    let c = |i: usize| &o.cabin[i];
    let b = |i: usize| &o.branch[i];
    let s = &o.hoist.sensed;
    let f1 = PlantCabin1 {
        cabin1_depth_m: s.cabin_depth_m[0],
        cabin1_velocity_m_s: c(0).velocity_m_s,
        cabin1_accel_m_s2: c(0).acceleration_m_s2,
    };
    let f2 = PlantCabin2 {
        cabin2_depth_m: s.cabin_depth_m[1],
        cabin2_velocity_m_s: c(1).velocity_m_s,
        cabin2_accel_m_s2: c(1).acceleration_m_s2,
    };
    let ft = PlantTensions {
        tension1_drum_kn: s.tension_n[0][0] / 1e3,
        tension1_cabin_kn: s.tension_n[0][1] / 1e3,
        tension2_drum_kn: s.tension_n[1][0] / 1e3,
        tension2_cabin_kn: s.tension_n[1][1] / 1e3,
    };
    let fe = PlantElongation {
        elongation1_m: b(0).elongation_m,
        elongation2_m: b(1).elongation_m,
        elongation_rate1_m_s: b(0).elongation_rate_m_s,
        elongation_rate2_m_s: b(1).elongation_rate_m_s,
    };
    let fd = PlantDrum {
        drum_speed_rad_s: o.drum_speed_rad_s,
        encoder_count: s.encoder_count,
        drive_torque_applied_knm: o.drive_torque_nm / 1e3,
    };
    let (trip_function, trip_value) = match hsup.last {
        Some(t) => {
            let v = match t.function.unit() {
                "N" => t.value / 1e3,
                _ => t.value,
            };
            (t.function as u8 + 1, if v.is_finite() { v } else { 0.0 })
        }
        None => (0, 0.0),
    };
    let sw = s.switches;
    let bit = |k: u8| sw & (1 << k) != 0;
    let ratio = o.hoist.traction_ratio;
    let fsv = PlantSupervision {
        trip_function,
        trip_value,
        traction_ratio: if ratio.is_finite() { ratio } else { 5.1 },
        slip_speed_m_s: o.drum_speed_rad_s * radius_m - o.hoist.rope_speed_m_s,
        cabin1_slowdown_top: bit(0),
        cabin1_limit_top: bit(1),
        cabin1_slowdown_bottom: bit(2),
        cabin1_limit_bottom: bit(3),
        cabin2_slowdown_top: bit(4),
        cabin2_limit_top: bit(5),
        cabin2_slowdown_bottom: bit(6),
        cabin2_limit_bottom: bit(7),
    };
    let (sup, flags, fault) = (view.latch, view.flags, view.fault);
    let mode = sup.mode(fault.is_some());
    let lb = |f: crate::plant::hoist::supervision::Function| hsup.latched & f.bit() != 0;
    use crate::plant::hoist::supervision::Function as F;
    let fs = PlantStatus {
        plant_mode: mode as u8,
        drive_enabled: drive_enabled(input, sup, mode),
        brake_released: o.hoist.brake_torque_nm == 0.0,
        drum_stuck: o.drum_stuck,
        slack_rope: o.slack_elements > 0,
        fault_watchdog: sup.watchdog_fault,
        fault_numerical: fault == Some(PlantFault::Numerical),
        fault_geometry: fault == Some(PlantFault::GeometryLimit),
        fault_bad_input: flags.bad_input || fault == Some(PlantFault::BadInput),
        fault_bus_error: flags.bus_error,
        emergency_stop_active: sup.estop,
        fault_tx_overflow: flags.tx_overflow,
        signal_saturated: flags.saturated,
        tick_counter: (tick & 0xFFFF) as u16,
        frames_rejected: (rejected_total & 0xFFFF) as u16,
        overwind: lb(F::Overwind),
        underwind: lb(F::Underwind),
        overspeed: lb(F::Overspeed),
        slack_rope_trip: lb(F::SlackRope),
        overload: lb(F::Overload),
        rope_slip: lb(F::RopeSlip),
        brake_decel_high: lb(F::BrakeDecelHigh),
        brake_decel_low: lb(F::BrakeDecelLow),
        rope_imbalance: lb(F::RopeImbalance),
        safety_circuit_open: sup.supervision_trip || sup.stall_trip,
        fault_injected,
        timing_degraded: flags.timing_degraded,
    };
    let frame = |id: u32, bytes: [u8; 8]| Frame::new(id, false, &bytes, t_us);
    out[0] = frame(PlantCabin1::ID, f1.encode_saturating(&mut sat));
    out[1] = frame(PlantCabin2::ID, f2.encode_saturating(&mut sat));
    out[2] = frame(PlantTensions::ID, ft.encode_saturating(&mut sat));
    out[3] = frame(PlantElongation::ID, fe.encode_saturating(&mut sat));
    out[4] = frame(PlantDrum::ID, fd.encode_saturating(&mut sat));
    out[5] = frame(PlantSupervision::ID, fsv.encode_saturating(&mut sat));
    let n = frame_count(ropes);
    let rope_frames = if ropes > 1 {
        ropes.min(crate::plant::MAX_ROPES)
    } else {
        0
    };
    for i in 0..rope_frames {
        let kn = |b: usize, e: usize| s.rope_tension_n[b][i][e] / 1e3;
        let (t1d, t1c, t2d, t2c) = (kn(0, 0), kn(0, 1), kn(1, 0), kn(1, 1));
        out[PLANT_FRAMES - 1 + i] = match i {
            0 => frame(
                PlantRope1::ID,
                PlantRope1 {
                    rope1_tension1_drum_kn: t1d,
                    rope1_tension1_cabin_kn: t1c,
                    rope1_tension2_drum_kn: t2d,
                    rope1_tension2_cabin_kn: t2c,
                }
                .encode_saturating(&mut sat),
            ),
            1 => frame(
                PlantRope2::ID,
                PlantRope2 {
                    rope2_tension1_drum_kn: t1d,
                    rope2_tension1_cabin_kn: t1c,
                    rope2_tension2_drum_kn: t2d,
                    rope2_tension2_cabin_kn: t2c,
                }
                .encode_saturating(&mut sat),
            ),
            2 => frame(
                PlantRope3::ID,
                PlantRope3 {
                    rope3_tension1_drum_kn: t1d,
                    rope3_tension1_cabin_kn: t1c,
                    rope3_tension2_drum_kn: t2d,
                    rope3_tension2_cabin_kn: t2c,
                }
                .encode_saturating(&mut sat),
            ),
            3 => frame(
                PlantRope4::ID,
                PlantRope4 {
                    rope4_tension1_drum_kn: t1d,
                    rope4_tension1_cabin_kn: t1c,
                    rope4_tension2_drum_kn: t2d,
                    rope4_tension2_cabin_kn: t2c,
                }
                .encode_saturating(&mut sat),
            ),
            4 => frame(
                PlantRope5::ID,
                PlantRope5 {
                    rope5_tension1_drum_kn: t1d,
                    rope5_tension1_cabin_kn: t1c,
                    rope5_tension2_drum_kn: t2d,
                    rope5_tension2_cabin_kn: t2c,
                }
                .encode_saturating(&mut sat),
            ),
            5 => frame(
                PlantRope6::ID,
                PlantRope6 {
                    rope6_tension1_drum_kn: t1d,
                    rope6_tension1_cabin_kn: t1c,
                    rope6_tension2_drum_kn: t2d,
                    rope6_tension2_cabin_kn: t2c,
                }
                .encode_saturating(&mut sat),
            ),
            6 => frame(
                PlantRope7::ID,
                PlantRope7 {
                    rope7_tension1_drum_kn: t1d,
                    rope7_tension1_cabin_kn: t1c,
                    rope7_tension2_drum_kn: t2d,
                    rope7_tension2_cabin_kn: t2c,
                }
                .encode_saturating(&mut sat),
            ),
            _ => frame(
                PlantRope8::ID,
                PlantRope8 {
                    rope8_tension1_drum_kn: t1d,
                    rope8_tension1_cabin_kn: t1c,
                    rope8_tension2_drum_kn: t2d,
                    rope8_tension2_cabin_kn: t2c,
                }
                .encode_saturating(&mut sat),
            ),
        };
    }
    if ropes > 1 {
        // The creep frames: ropes 1-4, and 5-8 for a set of more than four.
        let c = |i: usize| o.rope_creep_m[i];
        let at = PLANT_FRAMES - 1 + ropes.min(crate::plant::MAX_ROPES);
        out[at] = frame(
            PlantRopeCreepA::ID,
            PlantRopeCreepA {
                rope1_creep_m: c(0),
                rope2_creep_m: c(1),
                rope3_creep_m: c(2),
                rope4_creep_m: c(3),
            }
            .encode_saturating(&mut sat),
        );
        if ropes > 4 {
            out[at + 1] = frame(
                PlantRopeCreepB::ID,
                PlantRopeCreepB {
                    rope5_creep_m: c(4),
                    rope6_creep_m: c(5),
                    rope7_creep_m: c(6),
                    rope8_creep_m: c(7),
                }
                .encode_saturating(&mut sat),
            );
        }
    }
    let mut status_sat = 0;
    let mut st = fs;
    st.signal_saturated |= sat > 0;
    out[n - 1] = frame(PlantStatus::ID, st.encode_saturating(&mut status_sat));
    sat + status_sat
}

/// Plant frames per publish instant with `ropes` head ropes per side: the seven, and for a
/// set one per rope and one creep frame per four ropes.
pub(crate) fn frame_count(ropes: usize) -> usize {
    if ropes > 1 {
        let k = ropes.min(crate::plant::MAX_ROPES);
        PLANT_FRAMES + k + k.div_ceil(4)
    } else {
        PLANT_FRAMES
    }
}

/// What `PlantStatus.DriveEnabled` (and the console) reports: the plant applies a drive
/// torque, or the latched command enables the drive while the plant runs.
pub(crate) fn drive_enabled(
    input: &crate::plant::Input,
    latch: &super::latch::CommandLatch,
    mode: Mode,
) -> bool {
    matches!(input.drive, Drive::Torque { torque_nm } if torque_nm != 0.0)
        || (latch.enable && mode == Mode::Running)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::can::dbc::Message;

    /// A set's creep on the bus: one creep frame per four ropes, after the rope frames and
    /// before the status frame, carrying each rope's creep (0.1 mm), a rope the set lacks
    /// reading 0; one rope per side sends neither.
    #[test]
    fn a_sets_creep_frames_follow_its_rope_frames_and_carry_each_ropes_creep() {
        let mut o = Outputs::default();
        for (i, c) in o.rope_creep_m.iter_mut().enumerate().take(6) {
            *c = 0.0123 * (i as f64 + 1.0) * if i % 2 == 0 { 1.0 } else { -1.0 };
        }
        let latch = CommandLatch::default();
        let input = Input {
            drive: crate::plant::Drive::Torque { torque_nm: 0.0 },
            brake_torque_nm: 0.0,
            commanded_torque_nm: 0.0,
        };
        let sup = SupervisionState::default();
        for (ropes, want) in [
            (1, PLANT_FRAMES),
            (4, PLANT_FRAMES + 5),
            (6, PLANT_FRAMES + 8),
        ] {
            let mut out = [Frame::default(); MAX_PLANT_FRAMES];
            let view = StatusView {
                latch: &latch,
                fault: None,
                flags: StatusFlags::default(),
            };
            plant_frames(&mut out, ropes, &o, view, 1, 0, &input, &sup, false, 2.25);
            assert_eq!(frame_count(ropes), want);
            let ids: Vec<u32> = out[..want].iter().map(|f| f.id).collect();
            assert_eq!(ids[want - 1], PlantStatus::ID, "status last: {ids:x?}");
            let creep: Vec<f64> = out[..want]
                .iter()
                .filter_map(|f| match Message::decode(f.id, false, f.payload()) {
                    Ok(Message::PlantRopeCreepA(m)) => Some(vec![
                        m.rope1_creep_m,
                        m.rope2_creep_m,
                        m.rope3_creep_m,
                        m.rope4_creep_m,
                    ]),
                    Ok(Message::PlantRopeCreepB(m)) => Some(vec![
                        m.rope5_creep_m,
                        m.rope6_creep_m,
                        m.rope7_creep_m,
                        m.rope8_creep_m,
                    ]),
                    _ => None,
                })
                .flatten()
                .collect();
            let expect = match ropes {
                1 => 0,
                4 => 4,
                _ => 8,
            };
            assert_eq!(creep.len(), expect, "{ids:x?}");
            for (i, c) in creep.iter().enumerate() {
                let want = if i < 6 { o.rope_creep_m[i] } else { 0.0 };
                assert!(
                    (c - want).abs() <= 0.5e-4,
                    "rope {}: {c} against {want}",
                    i + 1
                );
            }
            if ropes > 1 {
                assert_eq!(
                    ids[PLANT_FRAMES - 1 + ropes],
                    PlantRopeCreepA::ID,
                    "{ids:x?}"
                );
            }
        }
    }
}
