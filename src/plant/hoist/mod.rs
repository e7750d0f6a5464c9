//! The hoist layer around the rope model: actuators -> wheel and rope (with slip) -> sensors
//! -> supervision, in that order, once per tick. [`HoistParams`] is immutable (part of the
//! plant [`Model`]); [`HoistData`] owns everything of the layer that changes, including the
//! physical parameters in force (an injected fault changes that copy, never the model). No
//! allocation, no I/O.

pub(crate) mod actuator;
pub mod faults;
pub mod sensors;
pub mod supervision;
pub(crate) mod traction;

use super::params::Params;
use super::{Data, Drive, Input, Model, PlantFault};
use actuator::{ActuatorParams, ActuatorState};
use sensors::{SensorParams, SensorState};
use supervision::{SupervisionParams, SupervisionState};
use traction::{TractionParams, WheelState};

/// Immutable hoist-layer parameters.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct HoistParams {
    /// Rope slip.
    pub(crate) traction: TractionParams,
    /// Drive and brake.
    pub(crate) actuators: ActuatorParams,
    /// Sensors.
    pub(crate) sensors: SensorParams,
    /// Supervision limits.
    pub(crate) supervision: SupervisionParams,
}

/// Everything of the hoist layer that changes.
#[derive(Debug, Clone, PartialEq)]
pub struct HoistData {
    /// Physical parameters in force: the model's, changed by injected faults. The only
    /// parameter set a tick reads (the rope-side set while the rope slips is derived from it).
    pub live: Params,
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

impl HoistData {
    /// At rest with the brake applied; does not touch the outputs (see [`start`]).
    pub(crate) fn at_rest(model: &Model) -> Self {
        Self {
            live: model.params,
            wheel: WheelState {
                body: super::drum::DrumState::held(),
                ..WheelState::default()
            },
            act: ActuatorState::applied(),
            sens: SensorState::new(&model.hoist.sensors),
            sup: SupervisionState::default(),
            faults_active: 0,
        }
    }
}

/// Fill the hoist layer's view of the initial state: the wheel's tension ratio, the applied
/// brake and the sensors reading the rope layer's initial outputs.
pub fn start(model: &Model, data: &mut Data) {
    let h = &mut data.hoist;
    h.wheel.ratio = traction::tension_ratio(
        data.out.branch[0].tension_drum_n,
        data.out.branch[1].tension_drum_n,
    );
    h.wheel.body.motor_nm = data.out.drive_torque_nm;
    traction::fill_outputs(&h.live, &h.wheel, &mut data.out);
    data.out.hoist.brake_torque_nm = h.act.brake_nm(&model.hoist.actuators);
    h.sens.read(&model.hoist.sensors, model.dt_s, &mut data.out);
}

/// One tick of the whole hoist. `demand`: the drive torque the controller asks for (or
/// prescribed kinematics), and the brake demand (`brake_torque_nm > 0` = apply). A plant
/// fault latches in `data.fault` as with [`super::rope::step`].
pub(crate) fn step(model: &Model, data: &mut Data, demand: &Input) -> Result<(), PlantFault> {
    if let Some(f) = data.fault {
        return Err(f);
    }
    let (demand_nm, prescribed) = match demand.drive {
        Drive::Torque { torque_nm } => (torque_nm, false),
        Drive::Prescribed => (0.0, true),
    };
    if !demand_nm.is_finite() || !demand.brake_torque_nm.is_finite() || demand.brake_torque_nm < 0.0
    {
        data.fault = Some(PlantFault::BadInput);
        return Err(PlantFault::BadInput);
    }
    let hp = &model.hoist;
    let brake_apply = demand.brake_torque_nm > 0.0;
    let dt = model.dt_s;
    // The brake's speed feedback: the wheel's surface speed at the end of the last tick.
    let wheel_m_s = data.hoist.wheel.body.speed_rad_s * data.hoist.live.radius_m;
    let limited = data
        .hoist
        .act
        .step(&hp.actuators, demand_nm, brake_apply, wheel_m_s, dt);
    let motor = data.hoist.act.drive_nm;
    let brake = data.hoist.act.brake_nm(&hp.actuators);
    let r = traction::step(model, data, motor, brake, prescribed);
    let (h, out) = (&mut data.hoist, &mut data.out);
    traction::fill_outputs(&h.live, &h.wheel, out);
    out.hoist.drive_demand_nm = demand_nm;
    out.hoist.commanded_torque_nm = demand.commanded_torque_nm;
    out.hoist.drive_limited = limited;
    out.hoist.brake_torque_nm = brake;
    h.sens.read(&hp.sensors, dt, out);
    if r.is_ok() {
        let developed = h.act.brake_developed(&hp.actuators);
        h.sup.evaluate(&hp.supervision, out, brake_apply, developed);
    }
    out.hoist.supervision_bits = h.sup.latched;
    if let Err(f) = r {
        data.fault = Some(f);
    }
    r
}
