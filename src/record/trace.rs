//! The trace file: one CSV header row, SI units in every column name, one row per traced
//! tick. Floats are written in Rust's shortest round-trip form, so equal runs give equal
//! bytes and a reader recovers the exact values.

use crate::plant::Outputs;
use std::io::{self, Write};

/// Column names, in order (documented in README.md).
pub(crate) const COLUMNS: &[&str] = &[
    "t_s",
    "drum_angle_rad",
    "drum_speed_rad_s",
    "drum_accel_rad_s2",
    "drive_torque_nm",
    "dry_friction_torque_nm",
    "drum_stuck",
    "cabin1_depth_m",
    "cabin1_velocity_m_s",
    "cabin1_accel_m_s2",
    "cabin2_depth_m",
    "cabin2_velocity_m_s",
    "cabin2_accel_m_s2",
    "length1_m",
    "elongation1_m",
    "elongation_rate1_m_s",
    "tension1_drum_n",
    "tension1_cabin_n",
    "length2_m",
    "elongation2_m",
    "elongation_rate2_m_s",
    "tension2_drum_n",
    "tension2_cabin_n",
    "kinetic_j",
    "elastic_j",
    "gravitational_j",
    "dissipated_j",
    "drive_work_j",
    "friction_work_j",
    "mass_change_work_j",
    "energy_residual_j",
    "slack_events",
    "slack_elements",
    "substeps",
    "drive_demand_nm",
    "drive_limited",
    "brake_torque_nm",
    "rope_speed_m_s",
    "slip_m",
    "slipping",
    "traction_ratio",
    "sensed_encoder_count",
    "sensed_cabin1_depth_m",
    "sensed_cabin2_depth_m",
    "sensed_tension1_drum_n",
    "sensed_tension1_cabin_n",
    "sensed_tension2_drum_n",
    "sensed_tension2_cabin_n",
    "switches",
    "supervision_bits",
    "commanded_torque_nm",
];

/// The units trace column names end in, longest suffix first: (suffix, unit as a measurement
/// file writes it, unit as FMI/Modelica names it). The one list the MF4 export and the FMU's
/// model description read.
pub(crate) const UNIT_SUFFIXES: &[(&str, &str, &str)] = &[
    ("_rad_s2", "rad/s^2", "rad/s2"),
    ("_rad_s", "rad/s", "rad/s"),
    ("_m_s2", "m/s^2", "m/s2"),
    ("_m_s", "m/s", "m/s"),
    ("_kg_m2", "kg m^2", "kg.m2"),
    ("_nm", "N m", "N.m"),
    ("_rad", "rad", "rad"),
    ("_kg", "kg", "kg"),
    ("_j", "J", "J"),
    ("_n", "N", "N"),
    ("_m", "m", "m"),
    ("_s", "s", "s"),
];

/// The unit of a column from its name's suffix: (text, FMI name); None for a count or flag.
pub(crate) fn unit_of(column: &str) -> Option<(&'static str, &'static str)> {
    UNIT_SUFFIXES
        .iter()
        .find(|(s, _, _)| column.ends_with(s))
        .map(|(_, text, fmi)| (*text, *fmi))
}

/// Write the header row.
pub(crate) fn write_header<W: Write>(w: &mut W) -> io::Result<()> {
    writeln!(w, "{}", COLUMNS.join(","))
}

/// Number of columns.
pub(crate) const WIDTH: usize = COLUMNS.len();

/// One row's values, in [`COLUMNS`] order (flags as 0/1, counts as whole numbers): what
/// [`write_row`] writes and what the FMU's outputs read.
pub(crate) fn values(o: &Outputs, initial_mechanical_j: f64) -> [f64; WIDTH] {
    let e = &o.energy;
    let h = &o.hoist;
    let s = &h.sensed;
    let [c1, c2] = &o.cabin;
    let [b1, b2] = &o.branch;
    [
        o.t_s,
        o.drum_angle_rad,
        o.drum_speed_rad_s,
        o.drum_accel_rad_s2,
        o.drive_torque_nm,
        o.dry_friction_torque_nm,
        o.drum_stuck as u8 as f64,
        c1.depth_m,
        c1.velocity_m_s,
        c1.acceleration_m_s2,
        c2.depth_m,
        c2.velocity_m_s,
        c2.acceleration_m_s2,
        b1.length_m,
        b1.elongation_m,
        b1.elongation_rate_m_s,
        b1.tension_drum_n,
        b1.tension_cabin_n,
        b2.length_m,
        b2.elongation_m,
        b2.elongation_rate_m_s,
        b2.tension_drum_n,
        b2.tension_cabin_n,
        e.kinetic_j,
        e.elastic_j,
        e.gravitational_j,
        e.dissipated_j,
        e.drive_work_j,
        e.friction_work_j,
        e.mass_change_work_j,
        e.residual_j(initial_mechanical_j),
        o.slack_events as f64,
        o.slack_elements as f64,
        o.substeps as f64,
        h.drive_demand_nm,
        h.drive_limited as u8 as f64,
        h.brake_torque_nm,
        h.rope_speed_m_s,
        h.slip_m,
        h.slipping as u8 as f64,
        h.traction_ratio,
        s.encoder_count as f64,
        s.cabin_depth_m[0],
        s.cabin_depth_m[1],
        s.tension_n[0][0],
        s.tension_n[0][1],
        s.tension_n[1][0],
        s.tension_n[1][1],
        s.switches as f64,
        h.supervision_bits as f64,
        h.commanded_torque_nm,
    ]
}

/// Write one row ([`values`] in Rust's shortest round-trip form).
pub(crate) fn write_row<W: Write>(
    w: &mut W,
    o: &Outputs,
    initial_mechanical_j: f64,
) -> io::Result<()> {
    let v = values(o, initial_mechanical_j);
    write!(w, "{}", v[0])?;
    for x in &v[1..] {
        write!(w, ",{x}")?;
    }
    writeln!(w)
}

/// Write a whole trace.
pub fn write_trace<W: Write>(
    w: &mut W,
    rows: &[Outputs],
    initial_mechanical_j: f64,
) -> io::Result<()> {
    write_header(w)?;
    for r in rows {
        write_row(w, r, initial_mechanical_j)?;
    }
    Ok(())
}

/// Read the named columns of a trace file (tools and the demo summary).
pub fn read_columns(path: &std::path::Path, names: &[&str]) -> io::Result<Vec<Vec<f64>>> {
    let text = std::fs::read_to_string(path)?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let idx: Vec<usize> = names
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == n)
                .ok_or_else(|| io::Error::other(format!("{}: no column {n}", path.display())))
        })
        .collect::<io::Result<_>>()?;
    let mut cols = vec![Vec::new(); names.len()];
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        for (c, &i) in idx.iter().enumerate() {
            cols[c].push(f.get(i).and_then(|s| s.parse().ok()).unwrap_or(f64::NAN));
        }
    }
    Ok(cols)
}
