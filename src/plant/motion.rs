//! Prescribed motion laws of the drum surface (= nominal travel of cabin 1 upwards).
//!
//! Every law accelerates from rest to `v_max`, cruises, and decelerates as the mirror image of
//! its acceleration phase, so all three cover the same acceleration-phase distance for the
//! same `a0` and `v_max` as long as their acceleration phases have the same duration.

use std::f64::consts::PI;

/// Which motion law.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LawKind {
    /// Constant acceleration, cruise, constant deceleration.
    Trapezoid,
    /// The paper's law: acceleration a1 sin(pi t / t_acc), a1 = pi a0 / 2.
    Sine,
    /// Jerk-limited trapezoid.
    SCurve,
}

/// A trip to resolve into a [`MotionLaw`] (the plant's own copy of the configured trip).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TripSpec {
    /// Law.
    pub(crate) law: LawKind,
    /// Start depth of cabin 1 (nominal branch length), m.
    pub(crate) start_depth1_m: f64,
    /// Target depth of cabin 1, m.
    pub(crate) target_depth1_m: f64,
    /// Trapezoid a0; the sine law peaks at pi/2 times this; the S-curve's maximum, m/s^2.
    pub(crate) acceleration_m_s2: f64,
    /// Cruise speed, m/s.
    pub(crate) max_speed_m_s: f64,
    /// S-curve jerk limit, m/s^3 (`None` = unlimited).
    pub(crate) jerk_m_s3: Option<f64>,
    /// Rest before the start, s.
    pub(crate) start_delay_s: f64,
}

/// Position, speed and acceleration of the drum surface at one instant (positive raises cabin 1).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Kinematics {
    /// Travel since the start, m.
    pub(crate) s_m: f64,
    /// Speed, m/s.
    pub(crate) v_m_s: f64,
    /// Acceleration, m/s^2.
    pub(crate) a_m_s2: f64,
}

/// A motion law, fully resolved to phase durations.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionLaw {
    /// Law kind.
    pub kind: LawKind,
    /// +1 raises cabin 1, -1 lowers it.
    pub(crate) direction: f64,
    /// Trip length (magnitude), m.
    pub(crate) distance_m: f64,
    /// Cruise speed, m/s.
    pub(crate) v_max_m_s: f64,
    /// Trapezoid: a0. Sine: peak a1 = pi a0 / 2. S-curve: a_max. m/s^2.
    pub(crate) a_peak_m_s2: f64,
    /// S-curve jerk, m/s^3 (0 for the other laws).
    pub(crate) jerk_m_s3: f64,
    /// Rest before the start, s.
    pub(crate) delay_s: f64,
    /// Duration of the acceleration phase (= deceleration phase), s.
    pub(crate) t_acc_s: f64,
    /// Duration of the cruise phase, s.
    pub(crate) t_cruise_s: f64,
}

impl MotionLaw {
    /// Resolve a validated trip.
    pub(crate) fn new(t: &TripSpec) -> Self {
        let d = t.start_depth1_m - t.target_depth1_m;
        let (a0, v) = (t.acceleration_m_s2, t.max_speed_m_s);
        let (a_peak, jerk, t_acc) = match t.law {
            LawKind::Trapezoid => (a0, 0.0, v / a0),
            LawKind::Sine => (PI * a0 / 2.0, 0.0, v / a0),
            LawKind::SCurve => {
                let j = t.jerk_m_s3.unwrap_or(f64::INFINITY);
                (a0, j, v / a0 + a0 / j)
            }
        };
        let d_acc = 0.5 * v * t_acc; // every law's acceleration phase is point-symmetric
        let t_cruise = ((d.abs() - 2.0 * d_acc) / v).max(0.0);
        Self {
            kind: t.law,
            direction: d.signum(),
            distance_m: d.abs(),
            v_max_m_s: v,
            a_peak_m_s2: a_peak,
            jerk_m_s3: jerk,
            delay_s: t.start_delay_s,
            t_acc_s: t_acc,
            t_cruise_s: t_cruise,
        }
    }

    /// Time at which the drum comes to rest at the target, s.
    pub fn end_time_s(&self) -> f64 {
        self.delay_s + 2.0 * self.t_acc_s + self.t_cruise_s
    }

    /// Acceleration phase from rest, `tau` in [0, t_acc].
    fn accel_phase(&self, tau: f64) -> Kinematics {
        let ta = self.t_acc_s;
        match self.kind {
            LawKind::Trapezoid => {
                let a = self.a_peak_m_s2;
                Kinematics {
                    s_m: 0.5 * a * tau * tau,
                    v_m_s: a * tau,
                    a_m_s2: a,
                }
            }
            LawKind::Sine => {
                let a1 = self.a_peak_m_s2;
                let w = PI / ta;
                Kinematics {
                    s_m: a1 / w * (tau - (w * tau).sin() / w),
                    v_m_s: a1 / w * (1.0 - (w * tau).cos()),
                    a_m_s2: a1 * (w * tau).sin(),
                }
            }
            LawKind::SCurve => {
                let (a, j) = (self.a_peak_m_s2, self.jerk_m_s3);
                let tj = a / j;
                let tc = ta - 2.0 * tj; // constant-acceleration part
                let v1 = 0.5 * j * tj * tj;
                let s1 = j * tj.powi(3) / 6.0;
                if tau < tj {
                    Kinematics {
                        s_m: j * tau.powi(3) / 6.0,
                        v_m_s: 0.5 * j * tau * tau,
                        a_m_s2: j * tau,
                    }
                } else if tau < tj + tc {
                    let u = tau - tj;
                    Kinematics {
                        s_m: s1 + v1 * u + 0.5 * a * u * u,
                        v_m_s: v1 + a * u,
                        a_m_s2: a,
                    }
                } else {
                    let v2 = v1 + a * tc;
                    let s2 = s1 + v1 * tc + 0.5 * a * tc * tc;
                    let u = tau - tj - tc;
                    Kinematics {
                        s_m: s2 + v2 * u + 0.5 * a * u * u - j * u.powi(3) / 6.0,
                        v_m_s: v2 + a * u - 0.5 * j * u * u,
                        a_m_s2: a - j * u,
                    }
                }
            }
        }
    }

    /// Kinematics at time `t_s` since the start of the simulation.
    pub(crate) fn at(&self, t_s: f64) -> Kinematics {
        let t = t_s - self.delay_s;
        let ta = self.t_acc_s;
        let vm = self.v_max_m_s;
        let d_acc = 0.5 * vm * ta;
        let k = if t <= 0.0 {
            Kinematics::default()
        } else if t < ta {
            self.accel_phase(t)
        } else if t < ta + self.t_cruise_s {
            Kinematics {
                s_m: d_acc + vm * (t - ta),
                v_m_s: vm,
                a_m_s2: 0.0,
            }
        } else if t < 2.0 * ta + self.t_cruise_s {
            let tau = t - ta - self.t_cruise_s;
            let m = self.accel_phase(tau);
            Kinematics {
                s_m: d_acc + vm * self.t_cruise_s + vm * tau - m.s_m,
                v_m_s: vm - m.v_m_s,
                a_m_s2: -m.a_m_s2,
            }
        } else {
            Kinematics {
                s_m: self.distance_m,
                v_m_s: 0.0,
                a_m_s2: 0.0,
            }
        };
        Kinematics {
            s_m: self.direction * k.s_m,
            v_m_s: self.direction * k.v_m_s,
            a_m_s2: self.direction * k.a_m_s2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trip(law: LawKind) -> TripSpec {
        TripSpec {
            start_depth1_m: 930.0,
            target_depth1_m: 30.0,
            law,
            acceleration_m_s2: 0.7,
            max_speed_m_s: 9.31,
            jerk_m_s3: Some(0.5),
            start_delay_s: 1.0,
        }
    }

    #[test]
    fn every_law_ends_at_the_target_at_rest_and_is_continuous() {
        for law in [LawKind::Trapezoid, LawKind::Sine, LawKind::SCurve] {
            let m = MotionLaw::new(&trip(law));
            let end = m.at(m.end_time_s() + 1.0);
            assert!((end.s_m - 900.0).abs() < 1e-9, "{law:?} {end:?}");
            let mut prev = m.at(0.0);
            let dt = 1e-3;
            let mut t = dt;
            while t < m.end_time_s() + 0.5 {
                let k = m.at(t);
                // position integrates speed (trapezoidal rule), speed integrates acceleration
                let ds = 0.5 * (k.v_m_s + prev.v_m_s) * dt;
                assert!((k.s_m - prev.s_m - ds).abs() < 1e-5, "{law:?} t={t}");
                let dv = 0.5 * (k.a_m_s2 + prev.a_m_s2) * dt;
                // the trapezoid law has acceleration steps: allow one step of a0*dt there
                assert!(
                    (k.v_m_s - prev.v_m_s - dv).abs() < 0.36 * dt + 1e-9,
                    "{law:?} t={t}"
                );
                assert!(k.v_m_s <= 9.31 + 1e-9 && k.v_m_s >= -1e-9);
                prev = k;
                t += dt;
            }
        }
    }

    #[test]
    fn sine_law_peak_is_pi_a0_over_2_and_phases_match_the_paper() {
        let m = MotionLaw::new(&trip(LawKind::Sine));
        assert!((m.a_peak_m_s2 - 1.0995574287564276).abs() < 1e-12);
        assert!((m.t_acc_s - 13.3).abs() < 1e-12);
        let mid = m.at(1.0 + 13.3 / 2.0);
        assert!((mid.a_m_s2 - m.a_peak_m_s2).abs() < 1e-12);
    }

    #[test]
    fn lowering_trip_runs_backwards() {
        let mut t = trip(LawKind::Trapezoid);
        std::mem::swap(&mut t.start_depth1_m, &mut t.target_depth1_m);
        let m = MotionLaw::new(&t);
        assert_eq!(m.direction, -1.0);
        assert!((m.at(1e6).s_m + 900.0).abs() < 1e-9);
    }
}
