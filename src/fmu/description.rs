//! `modelDescription.xml` (FMI 2.0, co-simulation) generated from the variable table and the
//! shaft's config: the parameters' start values are the config's, the default experiment's
//! step is the plant's tick.

use super::variables::{Binding, Causality, Kind, UNITS, VARIABLES};
use crate::config::Config;
use std::fmt::Write as _;

pub(crate) use crate::xml::escape;

/// A double in a form XML readers parse back exactly (Rust's shortest round trip).
fn real(x: f64) -> String {
    format!("{x:?}")
}

/// The model description of an FMU for `cfg`, whose config text gave `guid`.
pub(crate) fn model_description(cfg: &Config, guid: &str) -> String {
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="hoistsim" guid="{guid}" description="{}" author="hoistsim" version="{}" generationTool="hoistsim {}" variableNamingConvention="flat" numberOfEventIndicators="0">"#,
        escape(&format!(
            "Koepe (friction) hoist with distributed-mass Kelvin-Voigt ropes: {} ({} rope model)",
            cfg.description,
            cfg.model.rope.name()
        )),
        crate::provenance::VERSION,
        escape(crate::provenance::VERSION_TEXT.lines().next().unwrap_or("")),
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{}" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>"#,
        super::MODEL_IDENTIFIER
    );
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
    let _ = writeln!(x, "  <ModelVariables>");
    let defaults = [
        ("torque_command_nm", 0.0),
        ("payload1_kg", cfg.cabins.payload1_kg),
        ("payload2_kg", cfg.cabins.payload2_kg),
        ("rope_axial_stiffness_n", cfg.hoist_rope.axial_stiffness_n),
        ("rope_damping_time_s", cfg.hoist_rope.damping_time_s),
        ("brake_full_torque_nm", cfg.hil.brake_torque_nm),
    ];
    let bool_defaults = [
        ("drive_enable", false),
        ("brake_release", false),
        ("emergency_stop", false),
    ];
    let mut outputs = Vec::new();
    for (i, v) in VARIABLES.iter().enumerate() {
        let fault = match v.binding {
            Binding::Fault(f) => Some(super::instance::fault_start(f)),
            _ => None,
        };
        let (causality, variability) = match (v.causality, v.kind) {
            // A fault input is a step change, held until the next one.
            (Causality::Input, Kind::Real) if fault.is_some() => ("input", "discrete"),
            (Causality::Input, Kind::Real) => ("input", "continuous"),
            (Causality::Input, _) => ("input", "discrete"),
            (Causality::Parameter, _) => ("parameter", "fixed"),
            (Causality::Output, Kind::Real) => ("output", "continuous"),
            (Causality::Output, _) | (Causality::DiscreteOutput, _) => ("output", "discrete"),
        };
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
        let start = match v.kind {
            Kind::Real if fault.is_some() => fault.map(|s| format!(r#" start="{}""#, real(s))),
            Kind::Boolean if fault.is_some() => fault.map(|s| format!(r#" start="{}""#, s != 0.0)),
            Kind::Real => defaults
                .iter()
                .find(|(n, _)| *n == v.name)
                .map(|(_, s)| format!(r#" start="{}""#, real(*s))),
            Kind::Boolean => bool_defaults
                .iter()
                .find(|(n, _)| *n == v.name)
                .map(|(_, s)| format!(r#" start="{s}""#)),
            Kind::Integer => None,
        }
        .unwrap_or_default();
        let unit = if v.unit.is_empty() {
            String::new()
        } else {
            format!(r#" unit="{}""#, escape(v.unit))
        };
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
