//! The drum coordinate and its dry friction, shared by every rope model and by the wheel.
//!
//! [`DrumState`] is one rigid rotating body: the rope travel coordinate of the rope models
//! (the wheel and the rope on it while the rope grips) and, while the rope slips, the wheel
//! on its own. Coulomb bearing friction and the mechanical brake act on it as one dry-friction
//! torque of capacity `cap` (N m): a stuck drum holds any net torque up to `cap`; it breaks
//! free when the net torque exceeds it; a moving drum feels `-cap * sign(omega)` and sticks
//! when its speed crosses zero with the net torque inside the capacity. No regularisation, so
//! a braked drum really stands still. [`DrumState::resolve`] is the one stick-slip decision;
//! every integrator calls it and [`DrumState::kick`] instead of carrying its own copy.
//!
//! Invariant: a stuck drum has zero speed (`resolve` and `kick` keep it, and releasing the
//! drum ([`DrumState::release_at`]) clears `stuck`).

/// State of one drum body (the rope travel coordinate, or the wheel while the rope slips).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DrumState {
    /// Angle, rad (positive raises cabin 1).
    pub angle_rad: f64,
    /// Speed, rad/s.
    pub(crate) speed_rad_s: f64,
    /// Acceleration, rad/s^2.
    pub(crate) accel_rad_s2: f64,
    /// Held by dry friction and the brake.
    pub stuck: bool,
    /// Drive torque acting on it, N m.
    pub(crate) motor_nm: f64,
    /// Dry-friction (bearing + brake) torque acting on it, N m.
    pub(crate) dry_nm: f64,
}

impl DrumState {
    /// At rest at angle 0, held.
    pub(crate) fn held() -> Self {
        Self {
            stuck: true,
            ..Self::default()
        }
    }

    /// The stick-slip decision at the current speed: `net_nm` is every torque on the body but
    /// dry friction, `cap_nm` the dry-friction capacity, `inertia_kg_m2` the body's inertia.
    /// Sets `stuck`, `dry_nm` and `accel_rad_s2`; leaves the speed alone.
    #[inline]
    pub(crate) fn resolve(&mut self, net_nm: f64, cap_nm: f64, inertia_kg_m2: f64) {
        let omega = self.speed_rad_s;
        if (self.stuck || omega == 0.0) && holds(net_nm, cap_nm) {
            self.stuck = true;
            self.dry_nm = -net_nm;
            self.accel_rad_s2 = 0.0;
        } else {
            self.stuck = false;
            self.dry_nm = sliding_torque_nm(omega, net_nm, cap_nm);
            self.accel_rad_s2 = (net_nm + self.dry_nm) / inertia_kg_m2;
        }
    }

    /// Advance the speed by `accel * dt_s`, ending at rest (stuck) where dry friction of
    /// capacity `cap_nm` stops the body within the step. Returns the unclipped speed when the
    /// step was clipped (the caller books the kinetic energy the stop took), else `None`.
    #[inline]
    pub(crate) fn kick(&mut self, dt_s: f64, cap_nm: f64) -> Option<f64> {
        let w0 = self.speed_rad_s;
        let w_dyn = w0 + self.accel_rad_s2 * dt_s;
        let (w, stuck) = clip_zero_crossing(w0, w_dyn, cap_nm);
        self.speed_rad_s = w;
        self.stuck = stuck;
        stuck.then_some(w_dyn)
    }

    /// Write this body into the drum fields of the outputs (angle, speed, acceleration,
    /// drive and dry-friction torques, held).
    pub(crate) fn write_outputs(&self, out: &mut super::Outputs) {
        out.drum_angle_rad = self.angle_rad;
        out.drum_speed_rad_s = self.speed_rad_s;
        out.drum_accel_rad_s2 = self.accel_rad_s2;
        out.drive_torque_nm = self.motor_nm;
        out.dry_friction_torque_nm = self.dry_nm;
        out.drum_stuck = self.stuck;
    }

    /// Set the speed of a body that is moving (the rope grips the wheel again after a slip and
    /// both take their common speed), rad/s.
    pub(crate) fn release_at(&mut self, omega_rad_s: f64) {
        self.speed_rad_s = omega_rad_s;
        self.stuck = false;
    }
}

/// Dry-friction torque on a moving drum: opposes `omega`, or the net torque at zero speed.
#[inline]
pub(crate) fn sliding_torque_nm(omega: f64, net_torque_nm: f64, cap_nm: f64) -> f64 {
    let dir = if omega != 0.0 {
        omega.signum()
    } else {
        net_torque_nm.signum()
    };
    -cap_nm * dir
}

/// Does a stuck drum stay stuck under `net_torque_nm` (everything but dry friction)?
#[inline]
pub(crate) fn holds(net_torque_nm: f64, cap_nm: f64) -> bool {
    net_torque_nm.abs() <= cap_nm
}

/// Speed after a step that started at `omega0` and would end at `omega1`: a zero crossing
/// with dry friction acting ends at rest (the next step decides whether it stays there).
#[inline]
pub(crate) fn clip_zero_crossing(omega0: f64, omega1: f64, cap_nm: f64) -> (f64, bool) {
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

    #[test]
    fn resolve_holds_within_capacity_and_breaks_free_beyond() {
        let mut d = DrumState::held();
        d.resolve(9.0, 10.0, 2.0);
        assert!(d.stuck && d.dry_nm == -9.0 && d.accel_rad_s2 == 0.0);
        d.resolve(14.0, 10.0, 2.0);
        assert!(!d.stuck && d.dry_nm == -10.0 && d.accel_rad_s2 == 2.0);
        // Moving: friction opposes the motion whatever the net torque.
        d.speed_rad_s = -1.0;
        d.resolve(5.0, 10.0, 1.0);
        assert!(!d.stuck && d.dry_nm == 10.0 && d.accel_rad_s2 == 15.0);
    }

    #[test]
    fn kick_stops_at_zero_and_reports_the_unclipped_speed() {
        let mut d = DrumState {
            speed_rad_s: 1.0,
            accel_rad_s2: -20.0,
            ..DrumState::default()
        };
        assert_eq!(d.kick(0.1, 5.0), Some(-1.0));
        assert!(d.stuck && d.speed_rad_s == 0.0);
        d.release_at(2.0);
        d.accel_rad_s2 = 1.0;
        assert_eq!(d.kick(0.5, 5.0), None);
        assert!(!d.stuck && d.speed_rad_s == 2.5);
    }
}
