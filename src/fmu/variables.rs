//! The FMU's variables, one table for the model description and the instance: value
//! references, names, types, causality and units. Outputs are the plant's trace columns (the
//! same names and values as `trace.csv`) plus typed views of the counts and flags.

use crate::record::trace::{COLUMNS, DESCRIPTIONS};

/// FMI base type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// fmi2Real.
    Real,
    /// fmi2Integer.
    Integer,
    /// fmi2Boolean.
    Boolean,
}

/// FMI causality (and the variability that goes with it here).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Set by the importer at any time (continuous for Real, discrete otherwise).
    Input,
    /// Fixed parameter: set before or during initialisation only (it shapes the static
    /// equilibrium the plant starts from).
    Parameter,
    /// Computed; continuous for Real, discrete otherwise.
    Output,
    /// Computed, but a whole number or flag stored as Real (trace columns): discrete.
    DiscreteOutput,
}

/// What a variable is bound to in the instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Binding {
    /// Input: the drive torque, N m.
    DriveTorque,
    /// Input: drive enable.
    DriveEnable,
    /// Input: brake release.
    BrakeRelease,
    /// Input: emergency stop.
    EmergencyStop,
    /// Parameter: payload of cabin 1, kg.
    Payload1,
    /// Parameter: payload of cabin 2, kg.
    Payload2,
    /// Parameter: hoisting rope EA, N.
    AxialStiffness,
    /// Parameter: Kelvin-Voigt damping time, s.
    DampingTime,
    /// Parameter: the safety brake's full torque, N m.
    BrakeTorque,
    /// Output: a trace column by index.
    Trace(usize),
    /// Output: encoder count.
    EncoderCount,
    /// Output: supervision bits.
    SupervisionBits,
    /// Output: plant fault code.
    PlantFault,
    /// Output: the plant mode as on the bus.
    PlantMode,
    /// Output: rope slipping on the wheel.
    Slipping,
    /// Output: safe state latched.
    SafeState,
    /// Output: drum held by the brake (stuck).
    DrumStuck,
    /// Input: a plant fault held while the input is away from its neutral value.
    Fault(FaultInput),
}

/// The plant faults an importer drives as inputs (the faults `hoistsim inject` and the
/// scenarios inject, `plant::hoist::faults`), each neutral at its start value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum FaultInput {
    /// Mass added to cabin `0` or `1` during the run, kg (neutral 0).
    PayloadAdded(usize),
    /// Fraction of the safety brake's torque left (neutral 1).
    BrakeRemaining,
    /// Factor on the hoisting rope's axial stiffness (neutral 1).
    RopeStiffness,
    /// Encoder drift, counts/s (neutral 0).
    EncoderDrift,
    /// Encoder frozen at its count (neutral false).
    EncoderFrozen,
    /// Load cell `[branch][end]` holds its last value (neutral false).
    LoadCellStuck(usize, usize),
    /// Load cell `[branch][end]` reads this much high, N (neutral 0).
    LoadCellOffset(usize, usize),
}

/// One variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Var {
    /// Value reference.
    pub vr: u32,
    /// Name.
    pub(crate) name: &'static str,
    /// Type.
    pub kind: Kind,
    /// Causality.
    pub(crate) causality: Causality,
    /// FMI unit name ("" for none).
    pub(crate) unit: &'static str,
    /// Description.
    pub(crate) description: &'static str,
    /// Binding.
    pub(crate) binding: Binding,
}

/// First value reference of the trace outputs (trace column `i` is `TRACE_VR0 + i`).
pub(crate) const TRACE_VR0: u32 = 100;

const fn v(
    vr: u32,
    name: &'static str,
    kind: Kind,
    causality: Causality,
    unit: &'static str,
    description: &'static str,
    binding: Binding,
) -> Var {
    Var {
        vr,
        name,
        kind,
        causality,
        unit,
        description,
        binding,
    }
}

const FIXED: &[Var] = &[
    v(1, "torque_command_nm", Kind::Real, Causality::Input, "N.m",
      "Drive torque command (DriveCommand.TorqueCommand; positive raises cabin 1); |T| <= hil.max_drive_torque_nm", Binding::DriveTorque),
    v(2, "drive_enable", Kind::Boolean, Causality::Input, "",
      "Drive enabled (DriveCommand.DriveEnable); disabled, the drive gives no torque; disabling and enabling again leaves the safe state", Binding::DriveEnable),
    v(3, "brake_release", Kind::Boolean, Causality::Input, "",
      "Release the safety brake (DriveCommand.BrakeRelease); the brake follows actuators.* (rise time, mode)", Binding::BrakeRelease),
    v(4, "emergency_stop", Kind::Boolean, Causality::Input, "",
      "Emergency stop (DriveCommand.EmergencyStop): the safe state (drive torque 0, brake applied), latched as on the bus", Binding::EmergencyStop),
    v(20, "payload1_added_kg", Kind::Real, Causality::Input, "kg",
      "Mass added to cabin 1 during the run (loading at a level; negative unloads, at most its payload), a plant fault while not 0", Binding::Fault(FaultInput::PayloadAdded(0))),
    v(21, "payload2_added_kg", Kind::Real, Causality::Input, "kg",
      "Mass added to cabin 2 during the run (negative unloads, at most its payload), a plant fault while not 0", Binding::Fault(FaultInput::PayloadAdded(1))),
    v(22, "brake_remaining", Kind::Real, Causality::Input, "",
      "Fraction of the safety brake's full torque it still gives (brake fade), 0 to 1; a plant fault while below 1", Binding::Fault(FaultInput::BrakeRemaining)),
    v(23, "rope_stiffness_factor", Kind::Real, Causality::Input, "",
      "Factor on the hoisting rope's axial stiffness EA (a damaged rope), above 0 and at most 1; a plant fault while below 1", Binding::Fault(FaultInput::RopeStiffness)),
    v(24, "encoder_drift_counts_s", Kind::Real, Causality::Input, "",
      "Drift of the drum encoder, counts/s; a sensor fault while not 0", Binding::Fault(FaultInput::EncoderDrift)),
    v(25, "load_cell1_drum_offset_n", Kind::Real, Causality::Input, "N",
      "Offset of the branch 1 load cell at the wheel (it reads this much high), N; a sensor fault while not 0", Binding::Fault(FaultInput::LoadCellOffset(0, 0))),
    v(26, "load_cell1_cabin_offset_n", Kind::Real, Causality::Input, "N",
      "Offset of the branch 1 load cell at cabin 1, N; a sensor fault while not 0", Binding::Fault(FaultInput::LoadCellOffset(0, 1))),
    v(27, "load_cell2_drum_offset_n", Kind::Real, Causality::Input, "N",
      "Offset of the branch 2 load cell at the wheel, N; a sensor fault while not 0", Binding::Fault(FaultInput::LoadCellOffset(1, 0))),
    v(28, "load_cell2_cabin_offset_n", Kind::Real, Causality::Input, "N",
      "Offset of the branch 2 load cell at cabin 2, N; a sensor fault while not 0", Binding::Fault(FaultInput::LoadCellOffset(1, 1))),
    v(30, "encoder_frozen", Kind::Boolean, Causality::Input, "",
      "The drum encoder count stops changing (a sensor fault while true)", Binding::Fault(FaultInput::EncoderFrozen)),
    v(31, "load_cell1_drum_stuck", Kind::Boolean, Causality::Input, "",
      "The branch 1 load cell at the wheel holds its last value (a sensor fault while true)", Binding::Fault(FaultInput::LoadCellStuck(0, 0))),
    v(32, "load_cell1_cabin_stuck", Kind::Boolean, Causality::Input, "",
      "The branch 1 load cell at cabin 1 holds its last value (a sensor fault while true)", Binding::Fault(FaultInput::LoadCellStuck(0, 1))),
    v(33, "load_cell2_drum_stuck", Kind::Boolean, Causality::Input, "",
      "The branch 2 load cell at the wheel holds its last value (a sensor fault while true)", Binding::Fault(FaultInput::LoadCellStuck(1, 0))),
    v(34, "load_cell2_cabin_stuck", Kind::Boolean, Causality::Input, "",
      "The branch 2 load cell at cabin 2 holds its last value (a sensor fault while true)", Binding::Fault(FaultInput::LoadCellStuck(1, 1))),
    v(10, "payload1_kg", Kind::Real, Causality::Parameter, "kg",
      "Payload of cabin 1 (cabins.payload1_kg)", Binding::Payload1),
    v(11, "payload2_kg", Kind::Real, Causality::Parameter, "kg",
      "Payload of cabin 2 (cabins.payload2_kg)", Binding::Payload2),
    v(12, "rope_axial_stiffness_n", Kind::Real, Causality::Parameter, "N",
      "Hoisting rope axial stiffness EA (hoist_rope.axial_stiffness_n)", Binding::AxialStiffness),
    v(13, "rope_damping_time_s", Kind::Real, Causality::Parameter, "s",
      "Kelvin-Voigt damping time eta of the hoisting rope (hoist_rope.damping_time_s)", Binding::DampingTime),
    v(14, "brake_full_torque_nm", Kind::Real, Causality::Parameter, "N.m",
      "Full torque of the safety brake (hil.brake_torque_nm)", Binding::BrakeTorque),
    v(200, "encoder_count", Kind::Integer, Causality::Output, "",
      "Drum encoder count (sensors.*), as in PlantDrum.EncoderCount", Binding::EncoderCount),
    v(201, "supervision_latched_bits", Kind::Integer, Causality::Output, "",
      "Latched supervision trips, bit i = function i (as PlantStatus bits 48-55)", Binding::SupervisionBits),
    v(202, "plant_fault", Kind::Integer, Causality::Output, "",
      "Latched plant fault: 0 none, 1 numerical, 2 geometry limit, 3 bad input", Binding::PlantFault),
    v(203, "plant_mode", Kind::Integer, Causality::Output, "",
      "As PlantStatus.PlantMode: 1 ready, 2 running, 3 safe state, 4 fault", Binding::PlantMode),
    v(204, "rope_slipping", Kind::Boolean, Causality::Output, "",
      "The rope slips on the friction wheel", Binding::Slipping),
    v(205, "safe_state", Kind::Boolean, Causality::Output, "",
      "Safe state latched (emergency stop or supervision trip): drive torque 0, brake applied", Binding::SafeState),
    v(206, "drum_held", Kind::Boolean, Causality::Output, "",
      "The drum is held still by the brake and dry friction", Binding::DrumStuck),
];

/// Trace columns that hold a count or a flag (discrete).
const DISCRETE_COLUMNS: &[&str] = &[
    "drum_stuck",
    "slack_events",
    "slack_elements",
    "substeps",
    "drive_limited",
    "slipping",
    "sensed_encoder_count",
    "switches",
    "supervision_bits",
];

/// The FMI unit of a trace column ([`crate::record::trace::unit_of`]); "" for a count or flag.
pub(crate) fn fmi_unit(column: &str) -> &'static str {
    crate::record::trace::unit_of(column).map_or("", |(_, fmi)| fmi)
}

/// Every unit used, with its SI base-unit exponents (kg, m, s, rad) for the model description.
pub(crate) const UNITS: &[(&str, [i8; 4])] = &[
    ("m", [0, 1, 0, 0]),
    ("m/s", [0, 1, -1, 0]),
    ("m/s2", [0, 1, -2, 0]),
    ("rad", [0, 0, 0, 1]),
    ("rad/s", [0, 0, -1, 1]),
    ("rad/s2", [0, 0, -2, 1]),
    ("N", [1, 1, -2, 0]),
    ("N.m", [1, 2, -2, 0]),
    ("J", [1, 2, -2, 0]),
    ("kg", [1, 0, 0, 0]),
    ("kg.m2", [1, 2, 0, 0]),
    ("s", [0, 0, 1, 0]),
];

const fn trace_vars() -> [Var; COLUMNS.len()] {
    let mut out = [v(
        0,
        "",
        Kind::Real,
        Causality::Output,
        "",
        "",
        Binding::Trace(0),
    ); COLUMNS.len()];
    let mut i = 0;
    while i < COLUMNS.len() {
        out[i] = v(
            TRACE_VR0 + i as u32,
            COLUMNS[i],
            Kind::Real,
            Causality::Output,
            "",
            DESCRIPTIONS[i],
            Binding::Trace(i),
        );
        i += 1;
    }
    out
}

const TRACE: [Var; COLUMNS.len()] = trace_vars();

/// The whole table, in model-description order: inputs, parameters, trace outputs, typed
/// outputs; the trace columns carry the unit their names end in and are discrete when they
/// hold a count or a flag.
pub static VARIABLES: std::sync::LazyLock<Vec<Var>> = std::sync::LazyLock::new(all);

fn all() -> Vec<Var> {
    let mut v: Vec<Var> = FIXED.iter().filter(|x| x.vr < TRACE_VR0).copied().collect();
    for t in TRACE.iter() {
        let mut t = *t;
        t.unit = fmi_unit(t.name);
        if DISCRETE_COLUMNS.contains(&t.name) {
            t.causality = Causality::DiscreteOutput;
        }
        v.push(t);
    }
    v.extend(FIXED.iter().filter(|x| x.vr >= TRACE_VR0).copied());
    v
}

/// The variable of a value reference and kind.
pub(crate) fn find(vr: u32, kind: Kind) -> Option<&'static Var> {
    VARIABLES.iter().find(|v| v.vr == vr && v.kind == kind)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_references_are_unique_per_type_and_units_are_declared() {
        let vars = &*VARIABLES;
        for (i, a) in vars.iter().enumerate() {
            for b in &vars[i + 1..] {
                assert!(
                    !(a.vr == b.vr && a.kind == b.kind),
                    "{} / {}",
                    a.name,
                    b.name
                );
                assert_ne!(a.name, b.name);
            }
            assert!(
                a.unit.is_empty() || UNITS.iter().any(|(u, _)| *u == a.unit),
                "{}: {}",
                a.name,
                a.unit
            );
        }
        assert_eq!(
            find(TRACE_VR0 + 7, Kind::Real).unwrap().name,
            "cabin1_depth_m"
        );
        assert_eq!(find(TRACE_VR0 + 7, Kind::Real).unwrap().unit, "m");
        assert!(find(1, Kind::Boolean).is_none());
    }

    /// Every variable says in words what it is; a trace output's words end with the unit its
    /// name ends in (so a description and a unit cannot disagree).
    #[test]
    fn every_variable_is_described_with_its_unit() {
        for v in VARIABLES.iter() {
            assert!(
                v.description.len() > 12 && v.description != "trace.csv column",
                "{}: {:?}",
                v.name,
                v.description
            );
        }
        for (c, d) in COLUMNS.iter().zip(DESCRIPTIONS) {
            if let Some((unit, _)) = crate::record::trace::unit_of(c) {
                assert!(
                    d.ends_with(&format!(", {unit}")),
                    "{c}: {d:?} (unit {unit})"
                );
            }
        }
    }
}
