//! The hoist around the rope model: actuators -> wheel and rope (with slip) -> sensors ->
//! supervision, in that order, once per tick. `Hoist` is immutable (from the config);
//! `HoistState` owns everything that changes, including the physical parameters in force
//! (an injected fault changes a copy, never the model). No allocation, no I/O.

use super::actuator::{ActuatorParams, ActuatorState};
use super::sensors::{SensorParams, SensorState};
use super::supervision::{SupervisionParams, SupervisionState};
use super::traction::{self, TractionParams, WheelState};
use super::{Drive, Input, Model, PlantFault, State};
use crate::config::Config;
use crate::model::params::Params;

/// Immutable hoist parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Hoist {
    /// Rope slip.
    pub traction: TractionParams,
    /// Drive and brake.
    pub actuators: ActuatorParams,
    /// Sensors.
    pub sensors: SensorParams,
    /// Supervision limits.
    pub supervision: SupervisionParams,
}

/// Normal stop depth of each cabin at the trip's two ends, `[top, bottom]`: the nominal branch
/// length plus the static stretch there, m.
pub fn stop_depths_m(cfg: &Config, p: &Params) -> [[f64; 2]; 2] {
    let a = cfg.trip.start_depth1_m;
    let b = cfg.trip.target_depth1_m;
    let mut out = [[0.0; 2]; 2];
    for (c, o) in out.iter_mut().enumerate() {
        let ends = if c == 0 {
            [a, b]
        } else {
            [p.depth_m - a, p.depth_m - b]
        };
        let (lo, hi) = (ends[0].min(ends[1]), ends[0].max(ends[1]));
        *o = [
            lo + p.static_elongation_m(c, lo),
            hi + p.static_elongation_m(c, hi),
        ];
    }
    out
}

impl Hoist {
    /// From a validated configuration and the model built from it.
    pub fn new(cfg: &Config, model: &Model) -> Self {
        let p = &model.params;
        let stops = stop_depths_m(cfg, p);
        Self {
            traction: TractionParams::from_config(cfg),
            actuators: ActuatorParams::from_config(cfg),
            sensors: SensorParams::from_config(cfg, stops),
            supervision: SupervisionParams::from_config(cfg, p, stops),
        }
    }
}

/// Everything of the hoist that changes.
#[derive(Debug, Clone, PartialEq)]
pub struct HoistState {
    /// Physical parameters in force (the model's, changed by injected faults).
    pub live: Params,
    /// `live` without the wheel (used while the rope slips).
    pub rope_side: Params,
    /// Wheel and slip.
    pub wheel: WheelState,
    /// Drive and brake.
    pub act: ActuatorState,
    /// Sensors.
    pub sens: SensorState,
    /// Supervision.
    pub sup: SupervisionState,
    /// Injected plant faults active now, count.
    pub faults_active: u32,
}

impl HoistState {
    /// At rest, brake applied, sensors reading the initial state (which `state.out` gets).
    pub fn new(h: &Hoist, model: &Model, state: &mut State) -> Self {
        let live = model.params.clone();
        let mut hs = Self {
            rope_side: traction::rope_side(&live),
            live,
            wheel: WheelState {
                stuck: true,
                ratio: traction::tension_ratio(
                    state.out.branch[0].tension_drum_n,
                    state.out.branch[1].tension_drum_n,
                ),
                ..WheelState::default()
            },
            act: ActuatorState::applied(),
            sens: SensorState::new(&h.sensors),
            sup: SupervisionState::default(),
            faults_active: 0,
        };
        let motor = state.out.drive_torque_nm;
        traction::fill_outputs(&hs.live, &hs.wheel, motor, &mut state.out);
        state.out.hoist.brake_torque_nm = hs.act.brake_nm(&h.actuators);
        hs.sens.read(&h.sensors, model.dt_s, &mut state.out);
        hs
    }
}

/// One tick of the whole hoist. `demand`: the drive torque the controller asks for (or
/// prescribed kinematics), and the brake demand (`brake_torque_nm > 0` = apply). A plant
/// fault latches in `state.fault` as with [`super::step`].
pub fn step(
    h: &Hoist,
    model: &Model,
    state: &mut State,
    hs: &mut HoistState,
    demand: &Input,
) -> Result<(), PlantFault> {
    if let Some(f) = state.fault {
        return Err(f);
    }
    let (demand_nm, prescribed) = match demand.drive {
        Drive::Torque { torque_nm } => (torque_nm, false),
        Drive::Prescribed => (0.0, true),
    };
    if !demand_nm.is_finite() || !demand.brake_torque_nm.is_finite() || demand.brake_torque_nm < 0.0
    {
        state.fault = Some(PlantFault::BadInput);
        return Err(PlantFault::BadInput);
    }
    let brake_apply = demand.brake_torque_nm > 0.0;
    let dt = model.dt_s;
    let limited = hs.act.step(&h.actuators, demand_nm, brake_apply, dt);
    let motor = hs.act.drive_nm;
    let brake = hs.act.brake_nm(&h.actuators);
    let r = traction::step(
        &h.traction,
        model,
        &hs.live,
        &hs.rope_side,
        state,
        &mut hs.wheel,
        motor,
        brake,
        prescribed,
    );
    let out = &mut state.out;
    traction::fill_outputs(&hs.live, &hs.wheel, motor, out);
    out.hoist.drive_demand_nm = demand_nm;
    out.hoist.drive_limited = limited;
    out.hoist.brake_torque_nm = brake;
    hs.sens.read(&h.sensors, dt, out);
    if r.is_ok() {
        hs.sup.evaluate(
            &h.supervision,
            hs.live.radius_m,
            out,
            brake_apply,
            hs.act.brake_full(),
        );
    }
    out.hoist.supervision_bits = hs.sup.latched;
    if let Err(f) = r {
        state.fault = Some(f);
    }
    r
}
