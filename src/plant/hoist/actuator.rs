//! The actuators between a command and the wheel: the drive (torque limit, first-order torque
//! response) and the safety brake (dead time, linear rise and fall, fade). Exact
//! discretisations, no allocation.

/// Per-tick gain `1 - e^(-dt/tau)` of an exactly discretised first-order lag (1 for tau = 0).
pub(crate) fn first_order_gain(dt_s: f64, tau_s: f64) -> f64 {
    if tau_s > 0.0 {
        1.0 - (-dt_s / tau_s).exp()
    } else {
        1.0
    }
}

/// How the safety brake applies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum BrakeMode {
    /// Full torque after the dead time, rising linearly over the rise time.
    SingleStage,
    /// A first stage of `stage1_level` of full torque after the dead time; the rest starts
    /// rising `stage2_delay_s` after the apply demand. Both rise at the single stage's rate.
    TwoStage {
        /// First stage, fraction of full torque (0..1].
        stage1_level: f64,
        /// Apply demand to the second stage, s.
        stage2_delay_s: f64,
    },
    /// Closed loop on the wheel speed: after the dead time the brake follows a speed
    /// reference ramping down at `setpoint_m_s2` from the speed at the apply demand. The speed
    /// is low-pass filtered (`speed_filter_gain` per tick: the light wheel rings against the
    /// ropes at several hertz when the drive torque drops). Torque demand = feed-forward +
    /// `kp` x speed error + `ki` x its integral, limited to [0, full]. The feed-forward is
    /// the rigid hoist's inertia times the set-point plus the load the drive was holding when
    /// the demand came (its torque then: drive-torque memory). The brake pressure follows
    /// the demand first-order (`pressure_gain` per tick) within the rise and fall rates.
    /// Below `hold_speed_m_s` (or when the reference reaches zero) the demand is full torque,
    /// which holds the hoist.
    ConstantDeceleration {
        /// Deceleration set-point, m/s^2.
        setpoint_m_s2: f64,
        /// Proportional gain, N m per m/s of wheel surface speed above the reference.
        kp_nm_per_m_s: f64,
        /// Integral gain, N m per m of accumulated speed error.
        ki_nm_per_m: f64,
        /// The rigid hoist's inertia times the set-point, N m (part of the feed-forward).
        inertia_nm: f64,
        /// Per-tick gain of the brake pressure's first-order response, 1 - e^(-dt/tau).
        pressure_gain: f64,
        /// Per-tick gain of the speed feedback's first-order filter.
        speed_filter_gain: f64,
        /// Below this wheel surface speed: full torque, m/s.
        hold_speed_m_s: f64,
    },
}

/// Immutable actuator parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ActuatorParams {
    /// Drive torque limit, N m.
    pub(crate) drive_limit_nm: f64,
    /// Drive torque time constant, s.
    pub(crate) drive_tau_s: f64,
    /// Full safety-brake torque, N m.
    pub(crate) brake_full_nm: f64,
    /// Apply dead time, s.
    pub(crate) apply_delay_s: f64,
    /// Rise time 0 -> full, s.
    pub(crate) rise_s: f64,
    /// Release dead time, s.
    pub(crate) release_delay_s: f64,
    /// Fall time full -> 0, s.
    pub(crate) fall_s: f64,
    /// Per-tick gain of the drive's first-order response, 1 - e^(-dt/tau) (1 = instantaneous).
    pub(crate) drive_gain: f64,
    /// How the safety brake applies.
    pub(crate) brake_mode: BrakeMode,
}

/// The constant-deceleration brake's controller.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct BrakeLoop {
    /// The loop runs (the dead time after an apply demand has passed).
    pub(crate) active: bool,
    /// Wheel surface speed when the apply demand came, m/s (signed: positive raises cabin 1).
    pub(crate) speed_at_demand_m_s: f64,
    /// Drive torque when the apply demand came, N m (the load it was holding).
    pub(crate) drive_at_demand_nm: f64,
    /// Filtered wheel surface speed magnitude, m/s.
    pub(crate) filtered_m_s: f64,
    /// Speed reference, m/s (wheel surface speed magnitude).
    pub(crate) reference_m_s: f64,
    /// Integral term, N m.
    pub(crate) integral_nm: f64,
    /// Torque demand, N m.
    pub(crate) demand_nm: f64,
    /// Time since the loop started, s.
    pub(crate) active_s: f64,
    /// Holding at full torque (below the hold speed or the reference at zero).
    pub(crate) holding: bool,
}

/// Actuator state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorState {
    /// Drive torque acting now, N m.
    pub drive_nm: f64,
    /// Brake demand: true = apply.
    pub brake_apply: bool,
    /// Time since the brake demand last changed, s.
    pub(crate) since_change_s: f64,
    /// Brake level 0..1 of full torque (before fade).
    pub brake_level: f64,
    /// Remaining brake torque fraction (1 = healthy; an injected fade lowers it).
    pub(crate) brake_health: f64,
    /// Ticks whose demand exceeded the drive limit, count.
    pub(crate) drive_limited_ticks: u64,
    /// The constant-deceleration controller (idle in the other modes).
    pub(crate) brake_loop: BrakeLoop,
}

impl ActuatorState {
    /// At rest with the brake applied (the state before the first command).
    pub(crate) fn applied() -> Self {
        Self {
            drive_nm: 0.0,
            brake_apply: true,
            since_change_s: f64::INFINITY,
            brake_level: 1.0,
            brake_health: 1.0,
            drive_limited_ticks: 0,
            brake_loop: BrakeLoop::default(),
        }
    }

    /// Advance one tick: `demand_nm` drive torque, `brake_apply` demand, `wheel_speed_m_s` the
    /// wheel's surface speed measured at the end of the last tick (the constant-deceleration
    /// brake's feedback). Returns whether the drive demand was limited.
    pub(crate) fn step(
        &mut self,
        p: &ActuatorParams,
        demand_nm: f64,
        brake_apply: bool,
        wheel_speed_m_s: f64,
        dt_s: f64,
    ) -> bool {
        let limited = demand_nm.abs() > p.drive_limit_nm;
        if limited {
            self.drive_limited_ticks += 1;
        }
        if brake_apply != self.brake_apply {
            self.brake_apply = brake_apply;
            self.since_change_s = 0.0;
            if brake_apply {
                // What the constant-deceleration loop remembers of the moment of the demand
                // (the drive torque before this tick cuts it).
                self.brake_loop = BrakeLoop {
                    speed_at_demand_m_s: wheel_speed_m_s,
                    drive_at_demand_nm: self.drive_nm,
                    filtered_m_s: wheel_speed_m_s.abs(),
                    ..BrakeLoop::default()
                };
            }
        }
        let target = demand_nm.clamp(-p.drive_limit_nm, p.drive_limit_nm);
        // Exact zero-order-hold response of tau T' + T = target (gain computed at start-up).
        self.drive_nm += (target - self.drive_nm) * p.drive_gain;
        let t0 = self.since_change_s;
        self.since_change_s += dt_s;
        let t1 = self.since_change_s;
        // Time after a dead time `d` within this tick (a demand standing since the start has
        // an infinite age: the whole tick).
        let after = |d: f64| {
            if t0.is_finite() {
                (t1 - d).max(0.0) - (t0 - d).max(0.0)
            } else {
                dt_s
            }
        };
        if !self.brake_apply {
            self.brake_loop = BrakeLoop::default();
            let run = after(p.release_delay_s);
            self.brake_level = if p.fall_s > 0.0 {
                (self.brake_level - run / p.fall_s).max(0.0)
            } else if t1 > p.release_delay_s {
                0.0
            } else {
                self.brake_level
            };
            return limited;
        }
        // Active time after the dead time within this tick.
        let run = after(p.apply_delay_s);
        match p.brake_mode {
            BrakeMode::SingleStage => self.rise_towards(p, 1.0, run, t1),
            BrakeMode::TwoStage {
                stage1_level,
                stage2_delay_s,
            } => {
                // Stage 2 rises from its own start, at the same rate, on top of stage 1.
                let run2 = after(stage2_delay_s);
                let target = if t1 > stage2_delay_s {
                    1.0
                } else {
                    stage1_level
                };
                let run = if t1 > stage2_delay_s && self.brake_level >= stage1_level {
                    run2
                } else {
                    run
                };
                self.rise_towards(p, target, run, t1);
            }
            BrakeMode::ConstantDeceleration {
                setpoint_m_s2,
                kp_nm_per_m_s,
                ki_nm_per_m,
                inertia_nm,
                pressure_gain,
                speed_filter_gain,
                hold_speed_m_s,
            } => {
                let l = &mut self.brake_loop;
                l.filtered_m_s += (wheel_speed_m_s.abs() - l.filtered_m_s) * speed_filter_gain;
                if run <= 0.0 {
                    return limited;
                }
                let v = l.filtered_m_s;
                if !l.active {
                    // The torque the set-point needs: the inertia's share plus the load the
                    // drive held against the motion (a drive lifting the load torque `T` in
                    // the direction of motion leaves T less to the brake; holding it back
                    // while lowering, T more). Bumpless: never below what acts now.
                    let dir = if l.speed_at_demand_m_s < 0.0 {
                        -1.0
                    } else {
                        1.0
                    };
                    let feedforward = (inertia_nm - dir * l.drive_at_demand_nm).max(0.0);
                    l.active = true;
                    l.reference_m_s = l.speed_at_demand_m_s.abs();
                    l.integral_nm = feedforward.max(self.brake_level * p.brake_full_nm);
                }
                l.active_s += run;
                // The reference ramps down at the set-point but never lags the speed by more
                // than the error at which the proportional term alone asks for the set-point's
                // inertia torque again: the loop controls the deceleration from here on, it
                // does not try to make up the distance lost before it took over.
                let max_error_m_s = 0.25 * inertia_nm / kp_nm_per_m_s.max(1e-9);
                l.reference_m_s = (l.reference_m_s - setpoint_m_s2 * run)
                    .max(v - max_error_m_s)
                    .max(0.0);
                l.holding = l.holding || v <= hold_speed_m_s || l.reference_m_s <= 0.0;
                let full = p.brake_full_nm;
                l.demand_nm = if l.holding {
                    full
                } else {
                    let e = v - l.reference_m_s;
                    l.integral_nm = (l.integral_nm + ki_nm_per_m * e * run).clamp(0.0, full);
                    (l.integral_nm + kp_nm_per_m_s * e).clamp(0.0, full)
                };
                let target = if full > 0.0 { l.demand_nm / full } else { 1.0 };
                let step = (target - self.brake_level) * pressure_gain;
                let up = if p.rise_s > 0.0 { run / p.rise_s } else { 1.0 };
                let down = if p.fall_s > 0.0 { run / p.fall_s } else { 1.0 };
                // max/min, not clamp: nothing here may panic, whatever the numbers.
                let step = step.max(-down).min(up);
                self.brake_level = (self.brake_level + step).clamp(0.0, 1.0);
            }
        }
        limited
    }

    /// Rise linearly at the single stage's rate (`run` seconds of it this tick) towards
    /// `target` (never lowering a level above it).
    fn rise_towards(&mut self, p: &ActuatorParams, target: f64, run: f64, t1: f64) {
        self.brake_level = if p.rise_s > 0.0 {
            if self.brake_level >= target {
                self.brake_level
            } else {
                (self.brake_level + run / p.rise_s).min(target)
            }
        } else if t1 > p.apply_delay_s {
            self.brake_level.max(target)
        } else {
            self.brake_level
        };
    }

    /// Brake torque capacity acting now, N m.
    pub(crate) fn brake_nm(&self, p: &ActuatorParams) -> f64 {
        p.brake_full_nm * self.brake_level * self.brake_health
    }

    /// The brake has developed the torque it decelerates with (what the supervision's stop
    /// deceleration is measured from): full torque (single stage), the first stage (two
    /// stage), or the loop running for a rise time (constant deceleration).
    pub(crate) fn brake_developed(&self, p: &ActuatorParams) -> bool {
        if !self.brake_apply {
            return false;
        }
        match p.brake_mode {
            BrakeMode::SingleStage => self.brake_level >= 1.0,
            BrakeMode::TwoStage { stage1_level, .. } => self.brake_level >= stage1_level,
            BrakeMode::ConstantDeceleration { .. } => {
                self.brake_loop.active && self.brake_loop.active_s >= p.rise_s
            }
        }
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
            brake_mode: BrakeMode::SingleStage,
        }
    }

    #[test]
    fn brake_waits_the_dead_time_then_rises_linearly() {
        let p = p();
        let mut s = ActuatorState::applied();
        s.step(&p, 0.0, false, 0.0, 0.001);
        // released: after 0.05 s dead time it falls over 0.1 s
        for _ in 0..45 {
            s.step(&p, 0.0, false, 0.0, 0.001);
        }
        assert_eq!(
            s.brake_nm(&p),
            1000.0,
            "still full inside the release dead time"
        );
        for _ in 0..110 {
            s.step(&p, 0.0, false, 0.0, 0.001);
        }
        assert!(s.brake_nm(&p) < 1e-6, "released after delay + fall");
        let mut t = 0.0f64;
        let mut first: Option<f64> = None;
        let mut full: Option<f64> = None;
        for _ in 0..400 {
            s.step(&p, 0.0, true, 0.0, 0.001);
            t += 0.001;
            if first.is_none() && s.brake_nm(&p) > 0.0 {
                first = Some(t);
            }
            if full.is_none() && s.brake_developed(&p) {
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
            s.step(&p, 500.0, false, 0.0, 0.001),
            "over the limit is reported"
        );
        for _ in 0..19 {
            s.step(&p, 50.0, false, 0.0, 0.001);
        }
        // after one time constant from ~0: 63 % of 50 (the first tick aimed at 100)
        assert!(
            (s.drive_nm - 50.0 * (1.0 - (-1.0f64).exp())).abs() < 2.0,
            "{}",
            s.drive_nm
        );
        for _ in 0..1000 {
            s.step(&p, 500.0, false, 0.0, 0.001);
        }
        assert!((s.drive_nm - 100.0).abs() < 1e-9, "settles at the limit");
        assert_eq!(s.drive_limited_ticks, 1001);
    }

    #[test]
    fn two_stage_brake_holds_the_first_stage_until_the_second_is_due() {
        let p = ActuatorParams {
            brake_mode: BrakeMode::TwoStage {
                stage1_level: 0.4,
                stage2_delay_s: 1.0,
            },
            ..p()
        };
        let mut s = ActuatorState::applied();
        for _ in 0..300 {
            s.step(&p, 0.0, false, 0.0, 0.001);
        }
        assert!(s.brake_level < 1e-12);
        let mut levels = Vec::new();
        for _ in 0..1500 {
            s.step(&p, 0.0, true, 0.0, 0.001);
            levels.push(s.brake_level);
        }
        // Dead time 0.1 s, then 0.4 at the single stage's rate (0.08 s), held to 1.0 s, then
        // the rest (0.12 s more).
        assert!(levels[99] < 1e-12);
        assert!((levels[180] - 0.4).abs() < 1e-9, "{}", levels[180]);
        assert!((levels[998] - 0.4).abs() < 1e-9, "{}", levels[998]);
        assert!(levels[1050] > 0.4 && levels[1050] < 1.0);
        assert!((levels[1130] - 1.0).abs() < 1e-9, "{}", levels[1130]);
        assert!(s.brake_developed(&p));
    }

    /// A rigid hoist of 120 t at the rim with an unknown unbalance of +-100 kN: the
    /// closed-loop brake decelerates it at its set-point either way (a fixed torque could
    /// not: the two directions differ by twice the unbalance), then holds it.
    #[test]
    fn constant_deceleration_brake_follows_its_set_point_whatever_the_load() {
        let (m, r, full) = (120_000.0, 2.25, 2.0e6);
        let a_set = 1.5;
        let wc = 2.0 * std::f64::consts::PI * 0.3;
        let p = ActuatorParams {
            drive_limit_nm: 1.0e6,
            brake_full_nm: full,
            rise_s: 0.6,
            brake_mode: BrakeMode::ConstantDeceleration {
                setpoint_m_s2: a_set,
                kp_nm_per_m_s: m * r * wc,
                ki_nm_per_m: m * r * wc * wc / 4.0,
                inertia_nm: m * r * a_set,
                pressure_gain: first_order_gain(0.001, 0.05),
                speed_filter_gain: first_order_gain(0.001, 0.1),
                hold_speed_m_s: 0.1,
            },
            ..p()
        };
        for unbalance_n in [-100e3, 100e3] {
            let mut s = ActuatorState::applied();
            // Moving at 9 m/s with the brake released, the drive holding the unbalance (which
            // accelerates (+) or decelerates (-) the motion); the demand cuts the drive.
            for _ in 0..300 {
                s.step(&p, -unbalance_n * r, false, 9.0, 0.001);
            }
            let mut v: f64 = 9.0;
            let (mut t, mut v_at_2s, mut v_at_4s) = (0.0, 0.0, 0.0);
            let mut stopped_at = None;
            for _ in 0..20_000 {
                s.step(&p, 0.0, true, v, 0.001);
                let brake_force = s.brake_nm(&p) / r;
                if v > 0.0 {
                    v = (v + (unbalance_n - brake_force) / m * 0.001).max(0.0);
                } else if stopped_at.is_none() {
                    stopped_at = Some(t);
                }
                t += 0.001;
                if (t - 2.0f64).abs() < 5e-4 {
                    v_at_2s = v;
                }
                if (t - 4.0f64).abs() < 5e-4 {
                    v_at_4s = v;
                }
            }
            let decel = (v_at_2s - v_at_4s) / 2.0;
            assert!(
                (decel - a_set).abs() < 0.1,
                "unbalance {unbalance_n} N: deceleration {decel} m/s^2"
            );
            let stop = stopped_at.expect("stops");
            // 9 m/s at 1.5 m/s^2 is 6 s, plus the dead time and the pressure build-up, less
            // what a decelerating load takes off during the dead time once the drive is cut.
            assert!((5.8..7.5).contains(&stop), "stopped after {stop} s");
            assert!(s.brake_loop.holding && (s.brake_level - 1.0).abs() < 1e-9);
        }
    }
}
