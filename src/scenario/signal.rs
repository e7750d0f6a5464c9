//! Named plant quantities that scenario triggers and expectations refer to (the plant's truth,
//! SI units in every name).

use crate::plant::Outputs;

/// A named quantity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Signal {
    /// Plant time, s.
    TimeS,
    /// Cabin 1 depth, m.
    Cabin1DepthM,
    /// Cabin 2 depth, m.
    Cabin2DepthM,
    /// Cabin 1 speed (magnitude), m/s.
    Cabin1SpeedMS,
    /// Cabin 2 speed (magnitude), m/s.
    Cabin2SpeedMS,
    /// Wheel surface speed (magnitude), m/s.
    WheelSpeedMS,
    /// Rope tension at the wheel, branch 1, N.
    Tension1DrumN,
    /// Rope tension at cabin 1, N.
    Tension1CabinN,
    /// Rope tension at the wheel, branch 2, N.
    Tension2DrumN,
    /// Rope tension at cabin 2, N.
    Tension2CabinN,
    /// Highest of the four rope tensions, N.
    MaxTensionN,
    /// Lowest of the four rope tensions, N.
    MinTensionN,
    /// Accumulated slip (magnitude), m.
    SlipM,
    /// Tension ratio across the wheel, -.
    TractionRatio,
    /// Drive torque acting, N m.
    DriveTorqueNm,
    /// Safety brake torque acting, N m.
    BrakeTorqueNm,
    /// Cabin 1 acceleration (magnitude), m/s^2.
    Cabin1AccelMS2,
}

/// Every signal with its name.
pub(crate) const SIGNALS: [(Signal, &str); 17] = [
    (Signal::TimeS, "time_s"),
    (Signal::Cabin1DepthM, "cabin1_depth_m"),
    (Signal::Cabin2DepthM, "cabin2_depth_m"),
    (Signal::Cabin1SpeedMS, "cabin1_speed_m_s"),
    (Signal::Cabin2SpeedMS, "cabin2_speed_m_s"),
    (Signal::WheelSpeedMS, "wheel_speed_m_s"),
    (Signal::Tension1DrumN, "tension1_drum_n"),
    (Signal::Tension1CabinN, "tension1_cabin_n"),
    (Signal::Tension2DrumN, "tension2_drum_n"),
    (Signal::Tension2CabinN, "tension2_cabin_n"),
    (Signal::MaxTensionN, "max_tension_n"),
    (Signal::MinTensionN, "min_tension_n"),
    (Signal::SlipM, "slip_m"),
    (Signal::TractionRatio, "traction_ratio"),
    (Signal::DriveTorqueNm, "drive_torque_nm"),
    (Signal::BrakeTorqueNm, "brake_torque_nm"),
    (Signal::Cabin1AccelMS2, "cabin1_accel_m_s2"),
];

impl Signal {
    /// By name.
    pub(crate) fn parse(s: &str) -> Option<Self> {
        SIGNALS.iter().find(|(_, n)| *n == s).map(|(x, _)| *x)
    }
    /// Its name.
    pub(crate) fn name(self) -> &'static str {
        SIGNALS
            .iter()
            .find(|(x, _)| *x == self)
            .map(|(_, n)| *n)
            .unwrap_or("?")
    }
    /// All names, for error messages.
    pub(crate) fn all_names() -> String {
        SIGNALS
            .iter()
            .map(|(_, n)| *n)
            .collect::<Vec<_>>()
            .join(", ")
    }
    /// Its value in `o` (`radius_m` converts the wheel speed).
    pub(crate) fn value(self, o: &Outputs, radius_m: f64) -> f64 {
        let t = |b: usize, e: usize| {
            if e == 0 {
                o.branch[b].tension_drum_n
            } else {
                o.branch[b].tension_cabin_n
            }
        };
        let all = [t(0, 0), t(0, 1), t(1, 0), t(1, 1)];
        match self {
            Signal::TimeS => o.t_s,
            Signal::Cabin1DepthM => o.cabin[0].depth_m,
            Signal::Cabin2DepthM => o.cabin[1].depth_m,
            Signal::Cabin1SpeedMS => o.cabin[0].velocity_m_s.abs(),
            Signal::Cabin2SpeedMS => o.cabin[1].velocity_m_s.abs(),
            Signal::WheelSpeedMS => (o.drum_speed_rad_s * radius_m).abs(),
            Signal::Tension1DrumN => all[0],
            Signal::Tension1CabinN => all[1],
            Signal::Tension2DrumN => all[2],
            Signal::Tension2CabinN => all[3],
            Signal::MaxTensionN => all.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            Signal::MinTensionN => all.iter().copied().fold(f64::INFINITY, f64::min),
            Signal::SlipM => o.hoist.slip_m.abs(),
            Signal::TractionRatio => o.hoist.traction_ratio,
            Signal::DriveTorqueNm => o.drive_torque_nm,
            Signal::BrakeTorqueNm => o.hoist.brake_torque_nm,
            Signal::Cabin1AccelMS2 => o.cabin[0].acceleration_m_s2.abs(),
        }
    }
}
