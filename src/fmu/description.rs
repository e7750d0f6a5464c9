//! `modelDescription.xml` (FMI 2.0, co-simulation) generated from the variable table and the
//! shaft's config: the parameters' start values are the config's, the default experiment's
//! step is the plant's tick.

use super::variables::{self, Binding, Causality, Kind, UNITS, VARIABLES};
use crate::config::Config;
use std::fmt::Write as _;

pub(crate) use crate::xml::escape;

/// A double in a form XML readers parse back exactly (Rust's shortest round trip).
fn real(x: f64) -> String {
    format!("{x:?}")
}

/// The unit definitions, log categories and default experiment (the same in FMI 2.0 and 3.0).
fn units_categories_experiment(x: &mut String, cfg: &Config) {
    let _ = writeln!(x, "  <UnitDefinitions>");
    for (u, [kg, m, s, rad]) in UNITS
        .iter()
        .filter(|(u, _)| VARIABLES.iter().any(|v| v.unit == *u))
    {
        let mut b = String::new();
        for (name, e) in [("kg", kg), ("m", m), ("s", s), ("rad", rad)] {
            if *e != 0 {
                let _ = write!(b, r#" {name}="{e}""#);
            }
        }
        let _ = writeln!(x, r#"    <Unit name="{}"><BaseUnit{b}/></Unit>"#, escape(u));
    }
    let _ = writeln!(x, "  </UnitDefinitions>");
    let _ = writeln!(
        x,
        r#"  <LogCategories>
    <Category name="logError" description="Refused calls, bad values, plant faults"/>
    <Category name="logInfo" description="Instantiation, initialisation, parameter changes"/>
  </LogCategories>"#
    );
    let _ = writeln!(
        x,
        r#"  <DefaultExperiment startTime="0.0" stepSize="{}"/>"#,
        real(cfg.sim.dt_s)
    );
}

/// A variable's start value as XML text (inputs and parameters), `None` for an output.
fn start_of(v: &variables::Var, cfg: &Config) -> Option<String> {
    if let Binding::Fault(f) = v.binding {
        let s = super::instance::fault_start(f);
        return Some(match v.kind {
            Kind::Boolean => (s != 0.0).to_string(),
            _ => real(s),
        });
    }
    let reals = [
        ("torque_command_nm", 0.0),
        ("payload1_kg", cfg.cabins.payload1_kg),
        ("payload2_kg", cfg.cabins.payload2_kg),
        ("rope_axial_stiffness_n", cfg.hoist_rope.axial_stiffness_n),
        ("rope_damping_time_s", cfg.hoist_rope.damping_time_s),
        ("brake_full_torque_nm", cfg.hil.brake_torque_nm),
    ];
    let bools = ["drive_enable", "brake_release", "emergency_stop"];
    match v.kind {
        Kind::Real => reals
            .iter()
            .find(|(n, _)| *n == v.name)
            .map(|(_, s)| real(*s)),
        Kind::Boolean => bools.contains(&v.name).then(|| "false".to_string()),
        Kind::Integer => None,
    }
}

/// (causality, variability) of a variable as both FMI versions write them.
fn causality_variability(v: &variables::Var) -> (&'static str, &'static str) {
    let fault = matches!(v.binding, Binding::Fault(_));
    match (v.causality, v.kind) {
        // A fault input is a step change, held until the next one.
        (Causality::Input, Kind::Real) if fault => ("input", "discrete"),
        (Causality::Input, Kind::Real) => ("input", "continuous"),
        (Causality::Input, _) => ("input", "discrete"),
        (Causality::Parameter, _) => ("parameter", "fixed"),
        (Causality::Output, Kind::Real) => ("output", "continuous"),
        (Causality::Output, _) | (Causality::DiscreteOutput, _) => ("output", "discrete"),
    }
}

/// The XML declaration and the opening `fmiModelDescription` element of both versions:
/// `identity` is the version's own leading attributes (its `fmiVersion`, the model name, its
/// guid or instantiation token), `extra` what 2.0 adds after the naming convention.
fn open_description(x: &mut String, cfg: &Config, identity: &str, extra: &str) {
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription {identity} description="{}" author="hoistsim" version="{}" generationTool="hoistsim {}" variableNamingConvention="flat"{extra}>"#,
        escape(&format!(
            "Koepe (friction) hoist with distributed-mass Kelvin-Voigt ropes: {} ({} rope model)",
            cfg.description,
            cfg.model.rope.name()
        )),
        crate::provenance::VERSION,
        escape(crate::provenance::VERSION_TEXT.lines().next().unwrap_or("")),
    );
}

/// A variable's ` unit="..."` and ` start="..."` attributes (each empty when it has none).
fn unit_and_start(v: &variables::Var, cfg: &Config) -> (String, String) {
    let unit = if v.unit.is_empty() {
        String::new()
    } else {
        format!(r#" unit="{}""#, escape(v.unit))
    };
    let start = start_of(v, cfg)
        .map(|s| format!(r#" start="{s}""#))
        .unwrap_or_default();
    (unit, start)
}

/// The model description (FMI 3.0 co-simulation) of an FMU for `cfg`, whose config text gave
/// `token`: the same variables as 2.0's (Real as Float64, Integer as Int32) with value
/// references unique across types, the independent variable `time` at reference 0, and the
/// outputs in the model structure by reference.
pub(crate) fn model_description3(cfg: &Config, token: &str) -> String {
    let mut x = String::new();
    open_description(
        &mut x,
        cfg,
        &format!(r#"fmiVersion="3.0" modelName="hoistsim" instantiationToken="{token}""#),
        "",
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{}" needsExecutionTool="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="false" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" canHandleVariableCommunicationStepSize="true" fixedInternalStepSize="{}" hasEventMode="false"/>"#,
        super::MODEL_IDENTIFIER,
        real(cfg.sim.dt_s)
    );
    units_categories_experiment(&mut x, cfg);
    let _ = writeln!(x, "  <ModelVariables>");
    let _ = writeln!(
        x,
        r#"    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s" description="Simulation time: the last communication point, s"/>"#
    );
    let mut outputs = Vec::new();
    for v in VARIABLES.iter() {
        let (causality, variability) = causality_variability(v);
        if causality == "output" {
            outputs.push(v.vr);
        }
        let tag = match v.kind {
            Kind::Real => "Float64",
            Kind::Integer => "Int32",
            Kind::Boolean => "Boolean",
        };
        let (unit, start) = unit_and_start(v, cfg);
        let _ = writeln!(
            x,
            r#"    <{tag} name="{}" valueReference="{}" description="{}" causality="{causality}" variability="{variability}"{unit}{start}/>"#,
            escape(v.name),
            v.vr,
            escape(v.description)
        );
    }
    let _ = writeln!(x, "  </ModelVariables>\n  <ModelStructure>");
    for vr in &outputs {
        let _ = writeln!(x, r#"    <Output valueReference="{vr}"/>"#);
    }
    for vr in &outputs {
        let _ = writeln!(x, r#"    <InitialUnknown valueReference="{vr}"/>"#);
    }
    let _ = writeln!(x, "  </ModelStructure>\n</fmiModelDescription>");
    x
}

/// The model description of an FMU for `cfg`, whose config text gave `guid`.
pub(crate) fn model_description(cfg: &Config, guid: &str) -> String {
    let mut x = String::new();
    open_description(
        &mut x,
        cfg,
        &format!(r#"fmiVersion="2.0" modelName="hoistsim" guid="{guid}""#),
        r#" numberOfEventIndicators="0""#,
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{}" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>"#,
        super::MODEL_IDENTIFIER
    );
    units_categories_experiment(&mut x, cfg);
    let _ = writeln!(x, "  <ModelVariables>");
    let mut outputs = Vec::new();
    for (i, v) in VARIABLES.iter().enumerate() {
        let (causality, variability) = causality_variability(v);
        if causality == "output" {
            outputs.push(i + 1);
        }
        let _ = write!(
            x,
            r#"    <ScalarVariable name="{}" valueReference="{}" description="{}" causality="{causality}" variability="{variability}""#,
            escape(v.name),
            v.vr,
            escape(v.description)
        );
        if causality == "parameter" {
            x.push_str(r#" initial="exact""#);
        }
        x.push('>');
        let (unit, start) = unit_and_start(v, cfg);
        let tag = match v.kind {
            Kind::Real => "Real",
            Kind::Integer => "Integer",
            Kind::Boolean => "Boolean",
        };
        let _ = writeln!(x, "<{tag}{unit}{start}/></ScalarVariable>");
    }
    let _ = writeln!(x, "  </ModelVariables>");
    let _ = writeln!(x, "  <ModelStructure>\n    <Outputs>");
    for i in &outputs {
        let _ = writeln!(x, r#"      <Unknown index="{i}"/>"#);
    }
    let _ = writeln!(x, "    </Outputs>\n    <InitialUnknowns>");
    for i in &outputs {
        let _ = writeln!(x, r#"      <Unknown index="{i}"/>"#);
    }
    let _ = writeln!(x, "    </InitialUnknowns>\n  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}
