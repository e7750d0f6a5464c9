//! The friction wheel's dry friction and mechanical brake as one stick-slip element.
//!
//! Coulomb bearing friction and the brake both act as a dry-friction torque of capacity
//! `cap` (N m). While the drum is stuck it holds any net torque up to `cap`; it breaks free
//! when the net torque exceeds it; a moving drum feels `-cap * sign(omega)` and sticks when
//! its speed crosses zero with the net torque inside the capacity. No regularisation, so
//! a braked drum really stands still.

/// Stick-slip state of the drum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StickState {
    /// The drum is held by dry friction / brake.
    pub stuck: bool,
}

/// Dry-friction torque on a moving drum: opposes `omega`, or the net torque at zero speed.
#[inline]
pub fn sliding_torque_nm(omega: f64, net_torque_nm: f64, cap_nm: f64) -> f64 {
    let dir = if omega != 0.0 {
        omega.signum()
    } else {
        net_torque_nm.signum()
    };
    -cap_nm * dir
}

/// Does a stuck drum stay stuck under `net_torque_nm` (everything but dry friction)?
#[inline]
pub fn holds(net_torque_nm: f64, cap_nm: f64) -> bool {
    net_torque_nm.abs() <= cap_nm
}

/// Speed after a step that started at `omega0` and would end at `omega1`: a zero crossing
/// with dry friction acting ends at rest (the next step decides whether it stays there).
#[inline]
pub fn clip_zero_crossing(omega0: f64, omega1: f64, cap_nm: f64) -> (f64, bool) {
    if cap_nm > 0.0 && omega0 != 0.0 && omega0 * omega1 <= 0.0 {
        (0.0, true)
    } else {
        (omega1, false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sliding_opposes_motion_and_zero_speed_opposes_the_push() {
        assert_eq!(sliding_torque_nm(1.0, -5.0, 10.0), -10.0);
        assert_eq!(sliding_torque_nm(-1.0, 5.0, 10.0), 10.0);
        assert_eq!(sliding_torque_nm(0.0, 5.0, 10.0), -10.0);
        assert!(holds(9.9, 10.0) && !holds(10.1, 10.0));
        assert_eq!(clip_zero_crossing(1.0, -0.1, 1.0), (0.0, true));
        assert_eq!(clip_zero_crossing(1.0, -0.1, 0.0), (-0.1, false));
        assert_eq!(clip_zero_crossing(1.0, 0.5, 1.0), (0.5, false));
    }
}
