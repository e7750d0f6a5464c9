//! One FMU instance: the FMI 2.0 state machine over a plant model/data pair. No unsafe code
//! and no C types: the C layer converts, this decides. Every refusal is an [`FmuError`] whose
//! text names the variable, the value and the rule.

use super::variables::{self, Binding, Causality, FaultInput, Kind, Var};
use crate::config::{Config, ConfigError};
use crate::plant::hoist::faults::PlantFaultEvent;
use crate::plant::{Data, Model, PlantFault};
use crate::rt::latch::CommandLatch;
use thiserror::Error;

/// Most plant ticks one `doStep` may take (10^7: 2.8 h of a 1 ms tick); a longer step is
/// refused rather than left to run for hours.
pub(crate) const MAX_TICKS_PER_STEP: u64 = 10_000_000;

/// Largest start time magnitude, s (10^9 s, 31 years: a double still resolves a 1 us tick
/// to better than 1e-7 of it there).
pub(crate) const MAX_START_S: f64 = 1e9;

/// A communication point this close to a tick boundary (a fraction of the tick) counts as on
/// it: importers add step sizes in floating point.
const ON_TICK: f64 = 1e-6;

/// Largest magnitude of a fault input's drift (counts/s) or offset (N): beyond any sensor.
const MAX_SENSOR_FAULT: f64 = 1e9;

/// The range of a (finite) Real fault input.
fn fault_range(f: FaultInput, x: f64, p: &Parameters) -> Result<(), String> {
    match f {
        FaultInput::PayloadAdded(c) => {
            let payload = if c == 0 { p.payload1_kg } else { p.payload2_kg };
            if x < -payload || x > 1e6 {
                return Err(format!(
                    "outside -{payload} (the cabin's payload, payload{}_kg) to 1e6 kg",
                    c + 1
                ));
            }
        }
        FaultInput::BrakeRemaining if !(0.0..=1.0).contains(&x) => {
            return Err("outside 0 to 1 (the fraction of the brake's torque left)".into())
        }
        FaultInput::RopeStiffness if !(x > 0.0 && x <= 1.0) => {
            return Err("outside (0, 1]: a rope loses stiffness; a stiffer one would outrun the rope integrator's step chosen at the start".into())
        }
        FaultInput::EncoderDrift | FaultInput::LoadCellOffset(..) if x.abs() > MAX_SENSOR_FAULT => {
            return Err(format!("beyond +-{MAX_SENSOR_FAULT:e}"))
        }
        _ => {}
    }
    Ok(())
}

/// The FMI 2.0 co-simulation states this instance can be in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// After instantiation or reset: parameters and inputs may be set.
    Instantiated,
    /// Initialization mode: parameters and inputs may be set, outputs read.
    Initialization,
    /// Step mode: inputs set, `doStep`, outputs read.
    Step,
    /// After terminate: outputs read.
    Terminated,
    /// After an error: outputs read, then reset or free.
    Error,
}

/// Why a call was refused.
#[derive(Debug, Error)]
pub enum FmuError {
    /// No variable of this type has this value reference.
    #[error("no {kind:?} variable has value reference {vr}")]
    UnknownVariable {
        /// Value reference.
        vr: u32,
        /// Type asked for.
        kind: Kind,
    },
    /// The variable cannot be set now (an output, or a fixed parameter after initialisation).
    #[error("{name} cannot be set {when}")]
    NotSettable {
        /// Variable.
        name: &'static str,
        /// Why.
        when: &'static str,
    },
    /// A value outside the variable's range.
    #[error("{name} = {value} is refused: {rule}")]
    BadValue {
        /// Variable.
        name: &'static str,
        /// Value.
        value: f64,
        /// Rule.
        rule: String,
    },
    /// A parameter makes the shaft's config invalid.
    #[error("the parameters make the shaft invalid")]
    Config(#[source] ConfigError),
    /// A call refused by its own rule.
    #[error("{call}: {rule}")]
    Refused {
        /// The FMI function.
        call: &'static str,
        /// Why.
        rule: String,
    },
    /// A call made in the wrong state.
    #[error("{call} is not allowed in {mode:?} mode")]
    WrongMode {
        /// The FMI function.
        call: &'static str,
        /// The state.
        mode: Mode,
    },
    /// A communication step that is not positive and finite, or that holds too many ticks.
    #[error("communication step {h_s} s refused: {rule}")]
    BadStep {
        /// Step size, s.
        h_s: f64,
        /// Rule.
        rule: String,
    },
    /// `doStep` from a time the instance is not at.
    #[error("doStep from t = {t_s} s, but the plant is at t = {at_s} s")]
    TimeMismatch {
        /// Communication point asked for, s.
        t_s: f64,
        /// The plant's time, s.
        at_s: f64,
    },
    /// The plant latched a fault during the step; its outputs hold the state it stopped in.
    #[error("the plant stopped at t = {t_s} s: {fault}")]
    Plant {
        /// Time, s.
        t_s: f64,
        /// Fault.
        fault: PlantFault,
    },
}

/// The values an importer sets: the fields of a DriveCommand, and the plant faults.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Inputs {
    torque_nm: f64,
    drive_enable: bool,
    brake_release: bool,
    emergency_stop: bool,
    faults: Faults,
}

impl Inputs {
    /// The start values: no torque, drive disabled, brake applied, no stop, no fault.
    const START: Self = Self {
        torque_nm: 0.0,
        drive_enable: false,
        brake_release: false,
        emergency_stop: false,
        faults: Faults::NONE,
    };
}

/// The fault inputs' values ([`FaultInput`]); each is a plant fault while away from its
/// neutral value.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Faults {
    payload_added_kg: [f64; 2],
    brake_remaining: f64,
    rope_stiffness: f64,
    encoder_drift_counts_s: f64,
    encoder_frozen: bool,
    load_stuck: [[bool; 2]; 2],
    load_offset_n: [[f64; 2]; 2],
}

/// A fault input's start (neutral) value (a Boolean as 0/1), for the model description.
pub(crate) fn fault_start(f: FaultInput) -> f64 {
    Faults::NONE.real(f)
}

/// Every fault input, for building a plant with the faults already set.
const FAULT_INPUTS: [FaultInput; 14] = [
    FaultInput::PayloadAdded(0),
    FaultInput::PayloadAdded(1),
    FaultInput::BrakeRemaining,
    FaultInput::RopeStiffness,
    FaultInput::EncoderDrift,
    FaultInput::EncoderFrozen,
    FaultInput::LoadCellStuck(0, 0),
    FaultInput::LoadCellStuck(0, 1),
    FaultInput::LoadCellStuck(1, 0),
    FaultInput::LoadCellStuck(1, 1),
    FaultInput::LoadCellOffset(0, 0),
    FaultInput::LoadCellOffset(0, 1),
    FaultInput::LoadCellOffset(1, 0),
    FaultInput::LoadCellOffset(1, 1),
];

impl Faults {
    const NONE: Self = Self {
        payload_added_kg: [0.0; 2],
        brake_remaining: 1.0,
        rope_stiffness: 1.0,
        encoder_drift_counts_s: 0.0,
        encoder_frozen: false,
        load_stuck: [[false; 2]; 2],
        load_offset_n: [[0.0; 2]; 2],
    };

    /// The Real value of `f` (a Boolean one as 0/1).
    fn real(&self, f: FaultInput) -> f64 {
        match f {
            FaultInput::PayloadAdded(c) => self.payload_added_kg[c],
            FaultInput::BrakeRemaining => self.brake_remaining,
            FaultInput::RopeStiffness => self.rope_stiffness,
            FaultInput::EncoderDrift => self.encoder_drift_counts_s,
            FaultInput::LoadCellOffset(b, e) => self.load_offset_n[b][e],
            FaultInput::EncoderFrozen => f64::from(u8::from(self.encoder_frozen)),
            FaultInput::LoadCellStuck(b, e) => f64::from(u8::from(self.load_stuck[b][e])),
        }
    }

    fn set(&mut self, f: FaultInput, x: f64) {
        match f {
            FaultInput::PayloadAdded(c) => self.payload_added_kg[c] = x,
            FaultInput::BrakeRemaining => self.brake_remaining = x,
            FaultInput::RopeStiffness => self.rope_stiffness = x,
            FaultInput::EncoderDrift => self.encoder_drift_counts_s = x,
            FaultInput::LoadCellOffset(b, e) => self.load_offset_n[b][e] = x,
            FaultInput::EncoderFrozen => self.encoder_frozen = x != 0.0,
            FaultInput::LoadCellStuck(b, e) => self.load_stuck[b][e] = x != 0.0,
        }
    }

    /// The plant fault `f` stands for now, `None` at its neutral value.
    fn event(&self, f: FaultInput) -> Option<PlantFaultEvent> {
        let x = self.real(f);
        match f {
            FaultInput::PayloadAdded(cabin) => {
                (x != 0.0).then_some(PlantFaultEvent::Payload { cabin, delta_kg: x })
            }
            FaultInput::BrakeRemaining => {
                (x != 1.0).then_some(PlantFaultEvent::BrakeFade { remaining: x })
            }
            FaultInput::RopeStiffness => (x != 1.0).then_some(PlantFaultEvent::RopeStiffness {
                factor: x,
                rope: None,
            }),
            FaultInput::EncoderDrift => {
                (x != 0.0).then_some(PlantFaultEvent::EncoderDrift { counts_per_s: x })
            }
            FaultInput::EncoderFrozen => (x != 0.0).then_some(PlantFaultEvent::EncoderFreeze),
            FaultInput::LoadCellStuck(branch, end) => {
                (x != 0.0).then_some(PlantFaultEvent::LoadCellStuck { branch, end })
            }
            FaultInput::LoadCellOffset(branch, end) => {
                (x != 0.0).then_some(PlantFaultEvent::LoadCellOffset {
                    branch,
                    end,
                    offset_n: x,
                })
            }
        }
    }
}

/// The fixed parameters (defaults from the config).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Parameters {
    payload1_kg: f64,
    payload2_kg: f64,
    axial_stiffness_n: f64,
    damping_time_s: f64,
    brake_torque_nm: f64,
}

impl Parameters {
    fn of(cfg: &Config) -> Self {
        Self {
            payload1_kg: cfg.cabins.payload1_kg,
            payload2_kg: cfg.cabins.payload2_kg,
            axial_stiffness_n: cfg.hoist_rope.axial_stiffness_n,
            damping_time_s: cfg.hoist_rope.damping_time_s,
            brake_torque_nm: cfg.hil.brake_torque_nm,
        }
    }
    fn apply(&self, cfg: &mut Config) {
        cfg.cabins.payload1_kg = self.payload1_kg;
        cfg.cabins.payload2_kg = self.payload2_kg;
        cfg.hoist_rope.axial_stiffness_n = self.axial_stiffness_n;
        cfg.hoist_rope.damping_time_s = self.damping_time_s;
        cfg.hil.brake_torque_nm = self.brake_torque_nm;
    }
}

/// The running plant: what `get`/`set FMUstate` save and restore.
#[derive(Debug, Clone, PartialEq)]
pub struct Sim {
    model: Model,
    data: Data,
    brake_torque_nm: f64,
    latch: CommandLatch,
    inputs: Inputs,
    /// The last communication point, the importer's time, s: the experiment's start, then
    /// the end of every `doStep`.
    comm_s: f64,
    /// The experiment's start time, s: the importer's time at the plant's t = 0.
    start_s: f64,
    /// The trace row of the current state: computed once per `doStep` (and at build), read by
    /// every `fmi2GetReal` of an output.
    row: [f64; crate::record::trace::WIDTH],
}

impl Sim {
    fn build(cfg: &Config, inputs: Inputs, start_s: f64) -> Self {
        let model = crate::model::build(cfg);
        let data = Data::new(&model);
        let mut s = Self {
            model,
            data,
            brake_torque_nm: cfg.hil.brake_torque_nm,
            latch: CommandLatch::default(),
            inputs,
            comm_s: start_s,
            start_s,
            row: [0.0; crate::record::trace::WIDTH],
        };
        for f in FAULT_INPUTS {
            if let Some(ev) = inputs.faults.event(f) {
                ev.apply(&s.model, &mut s.data.hoist, true);
            }
        }
        s.refresh();
        s
    }

    /// Change the fault input `f` to `x`: its old fault undone, its new one started (the
    /// plant's fault path, as `hoistsim inject` does), from the next tick on.
    fn set_fault(&mut self, f: FaultInput, x: f64) {
        if let Some(old) = self.inputs.faults.event(f) {
            old.apply(&self.model, &mut self.data.hoist, false);
        }
        self.inputs.faults.set(f, x);
        if let Some(new) = self.inputs.faults.event(f) {
            new.apply(&self.model, &mut self.data.hoist, true);
        }
    }

    fn refresh(&mut self) {
        self.row = crate::record::trace::values(&self.data.out, self.data.initial_mechanical_j);
    }

    /// One plant tick in the loop's stage order: the inputs latched as a DriveCommand
    /// (`rt::latch`, the one owner of the safe-state rule), a recovery resetting the
    /// supervision latches, `advance_plant`, a supervision trip opening the safety circuit.
    fn tick(&mut self) {
        let i = self.inputs;
        self.latch.apply(
            i.torque_nm,
            i.drive_enable,
            i.brake_release,
            i.emergency_stop,
        );
        if self.latch.recovered {
            self.latch.recovered = false;
            self.data.hoist.sup.reset();
        }
        let input = self
            .latch
            .input(self.data.fault.is_some(), self.brake_torque_nm);
        crate::rt::tick::advance_plant(&self.model, &mut self.data, &input);
        if self.data.hoist.sup.new_trips != 0
            && self.data.hoist.sup.trip_request
            && !self.latch.supervision_trip
        {
            self.latch.trip_supervision();
        }
    }
}

/// One FMU instance.
#[derive(Debug)]
pub struct Instance {
    base: Config,
    params: Parameters,
    inputs: Inputs,
    /// `fmi2SetupExperiment`'s start time, s (0 until it is called).
    start_s: f64,
    sim: Option<Sim>,
    mode: Mode,
}

impl Instance {
    /// An instance of the shaft in `config_text` (validated as `hoistsim check` does).
    pub fn new(config_text: &str) -> Result<Self, ConfigError> {
        let base = crate::model::parse_config(config_text)?;
        Ok(Self {
            params: Parameters::of(&base),
            inputs: Inputs::START,
            base,
            start_s: 0.0,
            sim: None,
            mode: Mode::Instantiated,
        })
    }

    /// The state.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The plant tick, s.
    pub fn dt_s(&self) -> f64 {
        self.base.sim.dt_s
    }

    /// The last communication point, the importer's time, s (the start time before the
    /// first step): `fmi2LastSuccessfulTime`.
    pub fn time_s(&self) -> f64 {
        self.sim.as_ref().map_or(self.start_s, |s| s.comm_s)
    }

    /// Note an error: the instance stays readable until reset.
    pub fn fail(&mut self) {
        self.mode = Mode::Error;
    }

    /// `fmi2Reset`: back to the instantiated state with the config's parameters.
    pub fn reset(&mut self) {
        let fresh = Self {
            params: Parameters::of(&self.base),
            inputs: Inputs::START,
            base: self.base.clone(),
            start_s: 0.0,
            sim: None,
            mode: Mode::Instantiated,
        };
        *self = fresh;
    }

    fn expect(&self, call: &'static str, ok: &[Mode]) -> Result<(), FmuError> {
        if ok.contains(&self.mode) {
            Ok(())
        } else {
            Err(FmuError::WrongMode {
                call,
                mode: self.mode,
            })
        }
    }

    /// `fmi2SetupExperiment`: only before initialisation. Any finite start time within
    /// [`MAX_START_S`]: the plant starts at rest at its own t = 0, which is the importer's
    /// `startTime` (the trace's `t_s` counts from there). A tolerance is not used (fixed tick).
    pub fn setup_experiment(&mut self, start_time_s: f64) -> Result<(), FmuError> {
        self.expect("fmi2SetupExperiment", &[Mode::Instantiated])?;
        if !(start_time_s.is_finite() && start_time_s.abs() <= MAX_START_S) {
            return Err(FmuError::Refused {
                call: "fmi2SetupExperiment",
                rule: format!(
                    "startTime {start_time_s:e} s refused: it must be finite and within +-{MAX_START_S:e} s (beyond that a double cannot resolve the plant's tick)"
                ),
            });
        }
        self.start_s = start_time_s;
        Ok(())
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization(&mut self) -> Result<(), FmuError> {
        self.expect("fmi2EnterInitializationMode", &[Mode::Instantiated])?;
        self.mode = Mode::Initialization;
        Ok(())
    }

    /// `fmi2ExitInitializationMode`: the plant is built (at rest, brake applied) from the
    /// config and the parameters.
    pub fn exit_initialization(&mut self) -> Result<(), FmuError> {
        self.expect("fmi2ExitInitializationMode", &[Mode::Initialization])?;
        self.sim()?;
        self.mode = Mode::Step;
        Ok(())
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Result<(), FmuError> {
        self.expect("fmi2Terminate", &[Mode::Step, Mode::Error])?;
        self.mode = Mode::Terminated;
        Ok(())
    }

    /// The plant, built on first use after a parameter change (validated as a config).
    fn sim(&mut self) -> Result<&mut Sim, FmuError> {
        if self.sim.is_none() {
            let mut cfg = self.base.clone();
            self.params.apply(&mut cfg);
            cfg.validate().map_err(FmuError::Config)?;
            crate::model::check_config(&cfg).map_err(FmuError::Config)?;
            self.sim = Some(Sim::build(&cfg, self.inputs, self.start_s));
        }
        Ok(self.sim.as_mut().expect("built above"))
    }

    fn var(vr: u32, kind: Kind) -> Result<&'static Var, FmuError> {
        variables::find(vr, kind).ok_or(FmuError::UnknownVariable { vr, kind })
    }

    fn readable(&self, call: &'static str) -> Result<(), FmuError> {
        self.expect(
            call,
            &[
                Mode::Initialization,
                Mode::Step,
                Mode::Terminated,
                Mode::Error,
            ],
        )
    }

    /// `fmi2GetReal` of one variable.
    pub fn get_real(&mut self, vr: u32) -> Result<f64, FmuError> {
        self.readable("fmi2GetReal")?;
        let v = Self::var(vr, Kind::Real)?;
        let p = self.params;
        Ok(match v.binding {
            Binding::DriveTorque => self.inputs.torque_nm,
            Binding::Payload1 => p.payload1_kg,
            Binding::Payload2 => p.payload2_kg,
            Binding::AxialStiffness => p.axial_stiffness_n,
            Binding::DampingTime => p.damping_time_s,
            Binding::BrakeTorque => p.brake_torque_nm,
            Binding::Trace(i) => self.sim()?.row[i],
            Binding::Fault(f) => self.inputs.faults.real(f),
            _ => return Err(FmuError::UnknownVariable { vr, kind: v.kind }),
        })
    }

    /// Every Real trace output at once, in trace-column order (tests).
    #[cfg(test)]
    fn trace_row(&mut self) -> Result<[f64; crate::record::trace::WIDTH], FmuError> {
        self.readable("fmi2GetReal")?;
        Ok(self.sim()?.row)
    }

    /// `fmi2GetInteger` of one variable.
    pub fn get_integer(&mut self, vr: u32) -> Result<i32, FmuError> {
        self.readable("fmi2GetInteger")?;
        let v = Self::var(vr, Kind::Integer)?;
        let s = self.sim()?;
        Ok(match v.binding {
            Binding::EncoderCount => s.data.out.hoist.sensed.encoder_count,
            Binding::SupervisionBits => s.data.hoist.sup.latched as i32,
            Binding::PlantFault => match s.data.fault {
                None => 0,
                Some(PlantFault::Numerical) => 1,
                Some(PlantFault::GeometryLimit) => 2,
                Some(PlantFault::BadInput) => 3,
            },
            Binding::PlantMode => s.latch.mode(s.data.fault.is_some()) as i32,
            _ => return Err(FmuError::UnknownVariable { vr, kind: v.kind }),
        })
    }

    /// `fmi2GetBoolean` of one variable.
    pub fn get_boolean(&mut self, vr: u32) -> Result<bool, FmuError> {
        self.readable("fmi2GetBoolean")?;
        let v = Self::var(vr, Kind::Boolean)?;
        let i = self.inputs;
        Ok(match v.binding {
            Binding::DriveEnable => i.drive_enable,
            Binding::BrakeRelease => i.brake_release,
            Binding::EmergencyStop => i.emergency_stop,
            Binding::Slipping => self.sim()?.data.out.hoist.slipping,
            Binding::SafeState => self.sim()?.latch.safe,
            Binding::DrumStuck => self.sim()?.data.out.drum_stuck,
            Binding::Fault(f) => self.inputs.faults.real(f) != 0.0,
            _ => return Err(FmuError::UnknownVariable { vr, kind: v.kind }),
        })
    }

    fn settable(&self, v: &Var) -> Result<(), FmuError> {
        let ok = match v.causality {
            Causality::Input => matches!(
                self.mode,
                Mode::Instantiated | Mode::Initialization | Mode::Step
            ),
            Causality::Parameter => matches!(self.mode, Mode::Instantiated | Mode::Initialization),
            Causality::Output | Causality::DiscreteOutput => {
                return Err(FmuError::NotSettable {
                    name: v.name,
                    when: "(it is an output)",
                })
            }
        };
        if ok {
            Ok(())
        } else if v.causality == Causality::Parameter {
            Err(FmuError::NotSettable {
                name: v.name,
                when: "after initialisation (a fixed parameter: it shapes the static equilibrium the plant starts from; reset the FMU to change it)",
            })
        } else {
            Err(FmuError::NotSettable {
                name: v.name,
                when: "in this mode",
            })
        }
    }

    /// `fmi2SetReal` of one variable.
    pub fn set_real(&mut self, vr: u32, value: f64) -> Result<(), FmuError> {
        let v = Self::var(vr, Kind::Real)?;
        self.settable(v)?;
        let bad = |rule: String| FmuError::BadValue {
            name: v.name,
            value,
            rule,
        };
        if !value.is_finite() {
            return Err(bad("not a finite number".into()));
        }
        if v.binding == Binding::DriveTorque {
            let max = self.base.hil.max_drive_torque_nm;
            if value.abs() > max {
                return Err(bad(format!(
                    "outside +-{max} N m (hil.max_drive_torque_nm), the range a drive command on the bus may have"
                )));
            }
            self.inputs.torque_nm = value;
            if let Some(s) = self.sim.as_mut() {
                s.inputs = self.inputs;
            }
            return Ok(());
        }
        if let Binding::Fault(f) = v.binding {
            fault_range(f, value, &self.params).map_err(bad)?;
            self.set_fault(f, value);
            return Ok(());
        }
        let mut p = self.params;
        match v.binding {
            Binding::Payload1 => p.payload1_kg = value,
            Binding::Payload2 => p.payload2_kg = value,
            Binding::AxialStiffness => p.axial_stiffness_n = value,
            Binding::DampingTime => p.damping_time_s = value,
            Binding::BrakeTorque => p.brake_torque_nm = value,
            _ => return Err(FmuError::UnknownVariable { vr, kind: v.kind }),
        }
        // Validated now, as the config key it stands for, so the error names this call.
        let mut cfg = self.base.clone();
        p.apply(&mut cfg);
        cfg.validate()
            .and_then(|_| crate::model::check_config(&cfg))
            .map_err(|e| bad(e.to_string()))?;
        if p != self.params {
            self.params = p;
            self.sim = None;
        }
        Ok(())
    }

    /// A fault input changed: kept with the inputs and, once the plant exists, applied to it.
    fn set_fault(&mut self, f: FaultInput, x: f64) {
        match self.sim.as_mut() {
            Some(s) => {
                s.set_fault(f, x);
                self.inputs = s.inputs;
            }
            None => self.inputs.faults.set(f, x),
        }
    }

    /// `fmi2SetInteger`: this FMU has no Integer inputs or parameters.
    pub fn set_integer(&mut self, vr: u32, _value: i32) -> Result<(), FmuError> {
        let v = Self::var(vr, Kind::Integer)?;
        self.settable(v)
    }

    /// `fmi2SetBoolean` of one variable.
    pub fn set_boolean(&mut self, vr: u32, value: bool) -> Result<(), FmuError> {
        let v = Self::var(vr, Kind::Boolean)?;
        self.settable(v)?;
        match v.binding {
            Binding::DriveEnable => self.inputs.drive_enable = value,
            Binding::BrakeRelease => self.inputs.brake_release = value,
            Binding::EmergencyStop => self.inputs.emergency_stop = value,
            Binding::Fault(f) => {
                self.set_fault(f, f64::from(u8::from(value)));
                return Ok(());
            }
            _ => return Err(FmuError::UnknownVariable { vr, kind: v.kind }),
        }
        if let Some(s) = self.sim.as_mut() {
            s.inputs = self.inputs;
        }
        Ok(())
    }

    /// `fmi2DoStep`: advance from the communication point `t_s` (the end of the previous
    /// step, or the start time) by `h_s`, any positive size. The rule: the plant runs whole
    /// ticks of `sim.dt_s`, every tick that ends at or before `t_s + h_s` (within
    /// [`ON_TICK`] of a tick); the outputs at a communication point are those of the last
    /// such tick, so they lag the point by less than one tick (none on the tick grid), and a
    /// step shorter than what is left of a tick runs none. Inputs set before the step act
    /// from its first tick. Steps may vary; the stop time need not be on the grid.
    pub fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), FmuError> {
        self.expect("fmi2DoStep", &[Mode::Step])?;
        let dt = self.dt_s();
        let bad = |rule: String| FmuError::BadStep { h_s, rule };
        if !(h_s.is_finite() && h_s > 0.0) {
            return Err(bad("must be a positive finite number".into()));
        }
        let s = self.sim()?;
        let at = s.comm_s;
        if !t_s.is_finite() || (t_s - at).abs() > 1e-3 * dt {
            return Err(FmuError::TimeMismatch { t_s, at_s: at });
        }
        let end = t_s + h_s;
        let target = ((end - s.start_s) / dt + ON_TICK).floor();
        let n = target - s.data.tick as f64;
        if n > MAX_TICKS_PER_STEP as f64 {
            return Err(bad(format!(
                "more than {MAX_TICKS_PER_STEP} plant ticks in one step"
            )));
        }
        let had_fault = s.data.fault.is_some();
        for _ in 0..n.max(0.0) as u64 {
            s.tick();
        }
        s.comm_s = end;
        s.refresh();
        match s.data.fault {
            Some(fault) if !had_fault => Err(FmuError::Plant {
                t_s: s.data.t_s,
                fault,
            }),
            _ => Ok(()),
        }
    }

    /// The state to save (`fmi2GetFMUstate`): the whole plant, inputs and safe latch (the
    /// plant is built first if it is not yet).
    pub fn save(&mut self) -> Result<Box<Sim>, FmuError> {
        self.readable("fmi2GetFMUstate")?;
        Ok(Box::new(self.sim()?.clone()))
    }

    /// Restore a saved state (`fmi2SetFMUstate`).
    pub fn restore(&mut self, s: &Sim) -> Result<(), FmuError> {
        self.expect(
            "fmi2SetFMUstate",
            &[
                Mode::Initialization,
                Mode::Step,
                Mode::Terminated,
                Mode::Error,
            ],
        )?;
        self.inputs = s.inputs;
        self.sim = Some(s.clone());
        if self.mode == Mode::Error || self.mode == Mode::Terminated {
            self.mode = Mode::Step;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn instance() -> Instance {
        let text = crate::config::read_text(std::path::Path::new("config/paper-case2-damped.toml"))
            .unwrap();
        Instance::new(&text).unwrap()
    }

    fn vr(name: &str) -> u32 {
        variables::VARIABLES
            .iter()
            .find(|v| v.name == name)
            .unwrap()
            .vr
    }

    #[test]
    fn the_state_machine_refuses_calls_out_of_order() {
        let mut i = instance();
        assert!(matches!(
            i.do_step(0.0, 0.001),
            Err(FmuError::WrongMode { .. })
        ));
        assert!(i.get_real(vr("cabin1_depth_m")).is_err());
        i.enter_initialization().unwrap();
        i.set_real(vr("payload1_kg"), 12_000.0).unwrap();
        i.exit_initialization().unwrap();
        let e = i.set_real(vr("payload1_kg"), 1.0).unwrap_err();
        assert!(e.to_string().contains("after initialisation"), "{e}");
        assert!(i.set_real(vr("cabin1_depth_m"), 1.0).is_err());
        assert!(i.set_real(9999, 1.0).is_err());
    }

    #[test]
    fn any_step_runs_the_ticks_that_end_inside_it_from_any_start_time() {
        let mut i = instance();
        i.setup_experiment(100.0).unwrap();
        i.enter_initialization().unwrap();
        i.exit_initialization().unwrap();
        assert_eq!(i.time_s(), 100.0);
        assert!(i.do_step(100.0, f64::NAN).is_err());
        assert!(i.do_step(100.0, 0.0).is_err());
        assert!(i.do_step(100.0, 1e9).is_err(), "too many ticks in one step");
        // 1.5 ticks: one tick runs, the outputs are its; the next 0.5 tick completes the second
        i.do_step(100.0, 0.0015).unwrap();
        assert_eq!(i.get_real(vr("t_s")).unwrap(), 0.001);
        assert_eq!(i.time_s(), 100.0015);
        // a communication point the instance is not at
        assert!(matches!(
            i.do_step(100.001, 0.001),
            Err(FmuError::TimeMismatch { .. })
        ));
        i.do_step(100.0015, 0.0005).unwrap();
        assert_eq!(i.get_real(vr("t_s")).unwrap(), 0.002);
        // shorter than what is left of a tick: no tick
        i.do_step(100.002, 0.0004).unwrap();
        assert_eq!(i.get_real(vr("t_s")).unwrap(), 0.002);
        // floating-point sums of 0.1 ms land on the tick
        let mut t = i.time_s();
        for _ in 0..16 {
            i.do_step(t, 0.0001).unwrap();
            t += 0.0001;
        }
        assert_eq!(i.get_real(vr("t_s")).unwrap(), 0.004);
        let mut j = instance();
        assert!(j.setup_experiment(f64::NAN).is_err());
        assert!(j.setup_experiment(1e10).is_err());
        j.setup_experiment(-5.0).unwrap();
    }

    fn col(name: &str) -> usize {
        crate::record::trace::COLUMNS
            .iter()
            .position(|c| *c == name)
            .unwrap()
    }

    /// The fault inputs are the plant's faults: a brake fade halves the brake, a frozen
    /// encoder stops counting while the drum turns, a load-cell offset shows on that cell
    /// alone, and each is undone at its neutral value; out-of-range values are refused.
    #[test]
    fn fault_inputs_drive_the_plants_faults_and_undo_them() {
        let mut i = instance();
        i.enter_initialization().unwrap();
        i.exit_initialization().unwrap();
        let full = i.trace_row().unwrap()[col("brake_torque_nm")];
        assert!(full > 0.0);
        i.set_real(vr("brake_remaining"), 0.5).unwrap();
        i.do_step(0.0, 0.01).unwrap();
        assert_eq!(i.trace_row().unwrap()[col("brake_torque_nm")], 0.5 * full);
        assert_eq!(i.get_real(vr("brake_remaining")).unwrap(), 0.5);
        i.set_real(vr("brake_remaining"), 1.0).unwrap();
        i.do_step(0.01, 0.01).unwrap();
        assert_eq!(i.trace_row().unwrap()[col("brake_torque_nm")], full);
        for (name, bad) in [
            ("brake_remaining", 1.5),
            ("rope_stiffness_factor", 0.0),
            ("rope_stiffness_factor", 1.5),
            ("payload1_added_kg", -1e9),
            ("encoder_drift_counts_s", 1e12),
        ] {
            let e = i.set_real(vr(name), bad).unwrap_err();
            assert!(
                matches!(e, FmuError::BadValue { .. }),
                "{name} = {bad}: {e}"
            );
        }
        // A frozen encoder while the drive turns the drum; then counting again.
        i.set_boolean(vr("drive_enable"), true).unwrap();
        i.set_boolean(vr("brake_release"), true).unwrap();
        i.set_real(vr("torque_command_nm"), 2.0e5).unwrap();
        i.do_step(0.02, 0.5).unwrap();
        i.set_boolean(vr("encoder_frozen"), true).unwrap();
        let frozen = i.get_integer(vr("encoder_count")).unwrap();
        i.do_step(0.52, 0.5).unwrap();
        assert!(i.trace_row().unwrap()[col("drum_speed_rad_s")] != 0.0);
        assert_eq!(i.get_integer(vr("encoder_count")).unwrap(), frozen);
        assert!(i.get_boolean(vr("encoder_frozen")).unwrap());
        i.set_boolean(vr("encoder_frozen"), false).unwrap();
        i.do_step(1.02, 0.5).unwrap();
        assert_ne!(i.get_integer(vr("encoder_count")).unwrap(), frozen);
    }

    /// A load-cell offset moves that cell's reading by the offset and nothing else (the same
    /// run without it, the same noise seed); a payload added during the run loads its rope.
    #[test]
    fn a_load_cell_offset_and_an_added_payload_show_where_they_should() {
        let run = |offset: f64, added: f64| {
            let mut i = instance();
            i.set_real(vr("load_cell1_drum_offset_n"), offset).unwrap();
            i.enter_initialization().unwrap();
            i.exit_initialization().unwrap();
            i.do_step(0.0, 0.2).unwrap();
            i.set_real(vr("payload1_added_kg"), added).unwrap();
            i.do_step(0.2, 3.0).unwrap();
            i.trace_row().unwrap()
        };
        let (a, b) = (run(0.0, 0.0), run(1234.5, 0.0));
        let s = col("sensed_tension1_drum_n");
        assert!((b[s] - a[s] - 1234.5).abs() < 1e-6, "{} vs {}", b[s], a[s]);
        for (k, name) in crate::record::trace::COLUMNS.iter().enumerate() {
            if k != s {
                assert_eq!(a[k].to_bits(), b[k].to_bits(), "{name}");
            }
        }
        let c = run(0.0, 5000.0);
        let t = col("tension1_cabin_n");
        let g = 9.81;
        let rise = c[t] - a[t];
        assert!(
            rise > 0.5 * 5000.0 * g && rise < 1.5 * 5000.0 * g,
            "5 t more in cabin 1: its rope's cabin-end tension rose {rise} N"
        );
    }

    /// A fault input is part of the saved state: restored, the fault and its value return.
    #[test]
    fn fault_inputs_are_saved_and_restored_with_the_state() {
        let mut i = instance();
        i.enter_initialization().unwrap();
        i.exit_initialization().unwrap();
        let saved = i.save().unwrap();
        let full = i.trace_row().unwrap()[col("brake_torque_nm")];
        i.set_real(vr("brake_remaining"), 0.25).unwrap();
        let faded = i.save().unwrap();
        i.restore(&saved).unwrap();
        assert_eq!(i.get_real(vr("brake_remaining")).unwrap(), 1.0);
        i.do_step(0.0, 0.01).unwrap();
        assert_eq!(i.trace_row().unwrap()[col("brake_torque_nm")], full);
        i.restore(&faded).unwrap();
        assert_eq!(i.get_real(vr("brake_remaining")).unwrap(), 0.25);
    }

    /// A run stepped on the tick grid and the same run stepped off it agree at the common
    /// points: the plant integrates the same ticks.
    #[test]
    fn off_grid_steps_give_the_same_plant_as_whole_ticks() {
        let run = |h: f64, n: usize| {
            let mut i = instance();
            i.enter_initialization().unwrap();
            i.exit_initialization().unwrap();
            i.set_boolean(vr("drive_enable"), true).unwrap();
            i.set_boolean(vr("brake_release"), true).unwrap();
            i.set_real(vr("torque_command_nm"), 2.0e5).unwrap();
            let mut t = 0.0;
            for _ in 0..n {
                i.do_step(t, h).unwrap();
                t += h;
            }
            i.get_real(vr("cabin1_depth_m")).unwrap()
        };
        assert_eq!(run(0.01, 50), run(0.0025, 200));
        assert_eq!(run(0.01, 50), run(0.00125, 400));
    }

    #[test]
    fn bad_values_are_refused_with_the_rule() {
        let mut i = instance();
        let e = i
            .set_real(vr("torque_command_nm"), f64::INFINITY)
            .unwrap_err();
        assert!(e.to_string().contains("finite"), "{e}");
        let e = i.set_real(vr("torque_command_nm"), 1e12).unwrap_err();
        assert!(e.to_string().contains("max_drive_torque_nm"), "{e}");
        let e = i.set_real(vr("payload1_kg"), -5.0).unwrap_err();
        assert!(e.to_string().contains("cabins.payload1_kg"), "{e}");
        let e = i.set_real(vr("brake_full_torque_nm"), 1.0).unwrap_err();
        assert!(e.to_string().contains("run away"), "{e}");
    }

    #[test]
    fn an_emergency_stop_latches_until_the_drive_is_disabled_and_enabled_again() {
        let mut i = instance();
        i.enter_initialization().unwrap();
        i.exit_initialization().unwrap();
        let safe = vr("safe_state");
        let mode = vr("plant_mode");
        assert_eq!(i.get_integer(mode).unwrap(), 1, "ready before any tick");
        i.set_boolean(vr("drive_enable"), true).unwrap();
        i.set_boolean(vr("brake_release"), true).unwrap();
        i.do_step(0.0, 0.01).unwrap();
        assert_eq!(i.get_integer(mode).unwrap(), 2);
        i.set_boolean(vr("emergency_stop"), true).unwrap();
        i.do_step(0.01, 0.01).unwrap();
        assert!(i.get_boolean(safe).unwrap());
        assert_eq!(i.get_integer(mode).unwrap(), 3);
        i.set_boolean(vr("emergency_stop"), false).unwrap();
        i.do_step(0.02, 0.01).unwrap();
        assert!(i.get_boolean(safe).unwrap(), "latched");
        i.set_boolean(vr("drive_enable"), false).unwrap();
        i.do_step(0.03, 0.01).unwrap();
        assert!(i.get_boolean(safe).unwrap(), "disabled, not yet enabled");
        i.set_boolean(vr("drive_enable"), true).unwrap();
        i.do_step(0.04, 0.01).unwrap();
        assert!(!i.get_boolean(safe).unwrap());
    }

    #[test]
    fn a_saved_state_restores_bit_for_bit() {
        let mut i = instance();
        i.enter_initialization().unwrap();
        i.exit_initialization().unwrap();
        i.set_boolean(vr("drive_enable"), true).unwrap();
        i.set_boolean(vr("brake_release"), true).unwrap();
        i.set_real(vr("torque_command_nm"), 450_000.0).unwrap();
        i.do_step(0.0, 0.5).unwrap();
        let s = i.save().unwrap();
        i.do_step(0.5, 0.5).unwrap();
        let a = i.trace_row().unwrap();
        i.restore(&s).unwrap();
        i.do_step(0.5, 0.5).unwrap();
        let b = i.trace_row().unwrap();
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
}
