//! The actuators between a command and the wheel: the drive (torque limit, first-order torque
//! response) and the safety brake (dead time, linear rise and fall, fade). Exact
//! discretisations, no allocation.

/// Per-tick gain `1 - e^(-dt/tau)` of an exactly discretised first-order lag (1 for tau = 0).
pub fn first_order_gain(dt_s: f64, tau_s: f64) -> f64 {
    if tau_s > 0.0 {
        1.0 - (-dt_s / tau_s).exp()
    } else {
        1.0
    }
}

/// Immutable actuator parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorParams {
    /// Drive torque limit, N m.
    pub drive_limit_nm: f64,
    /// Drive torque time constant, s.
    pub drive_tau_s: f64,
    /// Full safety-brake torque, N m.
    pub brake_full_nm: f64,
    /// Apply dead time, s.
    pub apply_delay_s: f64,
    /// Rise time 0 -> full, s.
    pub rise_s: f64,
    /// Release dead time, s.
    pub release_delay_s: f64,
    /// Fall time full -> 0, s.
    pub fall_s: f64,
    /// Per-tick gain of the drive's first-order response, 1 - e^(-dt/tau) (1 = instantaneous).
    pub drive_gain: f64,
}

/// Actuator state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorState {
    /// Drive torque acting now, N m.
    pub drive_nm: f64,
    /// Brake demand: true = apply.
    pub brake_apply: bool,
    /// Time since the brake demand last changed, s.
    pub since_change_s: f64,
    /// Brake level 0..1 of full torque (before fade).
    pub brake_level: f64,
    /// Remaining brake torque fraction (1 = healthy; an injected fade lowers it).
    pub brake_health: f64,
    /// Ticks whose demand exceeded the drive limit, count.
    pub drive_limited_ticks: u64,
}

impl ActuatorState {
    /// At rest with the brake applied (the state before the first command).
    pub fn applied() -> Self {
        Self {
            drive_nm: 0.0,
            brake_apply: true,
            since_change_s: f64::INFINITY,
            brake_level: 1.0,
            brake_health: 1.0,
            drive_limited_ticks: 0,
        }
    }

    /// Advance one tick: `demand_nm` drive torque, `brake_apply` demand. Returns whether
    /// the drive demand was limited.
    pub fn step(
        &mut self,
        p: &ActuatorParams,
        demand_nm: f64,
        brake_apply: bool,
        dt_s: f64,
    ) -> bool {
        let limited = demand_nm.abs() > p.drive_limit_nm;
        if limited {
            self.drive_limited_ticks += 1;
        }
        let target = demand_nm.clamp(-p.drive_limit_nm, p.drive_limit_nm);
        // Exact zero-order-hold response of tau T' + T = target (gain computed at start-up).
        self.drive_nm += (target - self.drive_nm) * p.drive_gain;
        if brake_apply != self.brake_apply {
            self.brake_apply = brake_apply;
            self.since_change_s = 0.0;
        }
        let t0 = self.since_change_s;
        self.since_change_s += dt_s;
        let t1 = self.since_change_s;
        if self.brake_apply {
            // Active time after the dead time within this tick.
            let run = (t1 - p.apply_delay_s).max(0.0) - (t0 - p.apply_delay_s).max(0.0);
            self.brake_level = if p.rise_s > 0.0 {
                (self.brake_level + run / p.rise_s).min(1.0)
            } else if t1 > p.apply_delay_s {
                1.0
            } else {
                self.brake_level
            };
        } else {
            let run = (t1 - p.release_delay_s).max(0.0) - (t0 - p.release_delay_s).max(0.0);
            self.brake_level = if p.fall_s > 0.0 {
                (self.brake_level - run / p.fall_s).max(0.0)
            } else if t1 > p.release_delay_s {
                0.0
            } else {
                self.brake_level
            };
        }
        limited
    }

    /// Brake torque capacity acting now, N m.
    pub fn brake_nm(&self, p: &ActuatorParams) -> f64 {
        p.brake_full_nm * self.brake_level * self.brake_health
    }

    /// The brake has reached its full (possibly faded) torque.
    pub fn brake_full(&self) -> bool {
        self.brake_apply && self.brake_level >= 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> ActuatorParams {
        ActuatorParams {
            drive_limit_nm: 100.0,
            drive_tau_s: 0.02,
            brake_full_nm: 1000.0,
            apply_delay_s: 0.1,
            rise_s: 0.2,
            release_delay_s: 0.05,
            fall_s: 0.1,
            drive_gain: 1.0 - (-0.001f64 / 0.02).exp(),
        }
    }

    #[test]
    fn brake_waits_the_dead_time_then_rises_linearly() {
        let p = p();
        let mut s = ActuatorState::applied();
        s.step(&p, 0.0, false, 0.001);
        // released: after 0.05 s dead time it falls over 0.1 s
        for _ in 0..45 {
            s.step(&p, 0.0, false, 0.001);
        }
        assert_eq!(
            s.brake_nm(&p),
            1000.0,
            "still full inside the release dead time"
        );
        for _ in 0..110 {
            s.step(&p, 0.0, false, 0.001);
        }
        assert!(s.brake_nm(&p) < 1e-6, "released after delay + fall");
        let mut t = 0.0f64;
        let mut first: Option<f64> = None;
        let mut full: Option<f64> = None;
        for _ in 0..400 {
            s.step(&p, 0.0, true, 0.001);
            t += 0.001;
            if first.is_none() && s.brake_nm(&p) > 0.0 {
                first = Some(t);
            }
            if full.is_none() && s.brake_full() {
                full = Some(t);
            }
        }
        let (first, full) = (first.unwrap(), full.unwrap());
        assert!((first - 0.101).abs() < 1.5e-3, "first torque at {first}");
        assert!((full - 0.300).abs() < 1.5e-3, "full torque at {full}");
        s.brake_health = 0.5;
        assert_eq!(s.brake_nm(&p), 500.0, "fade scales the torque");
    }

    #[test]
    fn drive_is_limited_and_lags_first_order() {
        let p = p();
        let mut s = ActuatorState::applied();
        assert!(
            s.step(&p, 500.0, false, 0.001),
            "over the limit is reported"
        );
        for _ in 0..19 {
            s.step(&p, 50.0, false, 0.001);
        }
        // after one time constant from ~0: 63 % of 50 (the first tick aimed at 100)
        assert!(
            (s.drive_nm - 50.0 * (1.0 - (-1.0f64).exp())).abs() < 2.0,
            "{}",
            s.drive_nm
        );
        for _ in 0..1000 {
            s.step(&p, 500.0, false, 0.001);
        }
        assert!((s.drive_nm - 100.0).abs() < 1e-9, "settles at the limit");
        assert_eq!(s.drive_limited_ticks, 1001);
    }
}
