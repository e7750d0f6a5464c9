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

/// What each column of [`COLUMNS`] is, in words with its unit (the FMU's output
/// descriptions, and what `docs` say of the trace): same order, one each.
pub(crate) const DESCRIPTIONS: [&str; WIDTH] = [
    "Plant time since the start, s",
    "Drum (friction wheel) angle since the start, rad",
    "Drum speed, rad/s",
    "Drum angular acceleration, rad/s^2",
    "Drive (motor) torque acting on the drum, N m",
    "Torque of the dry friction and the safety brake acting on the drum now, N m",
    "1 while the brake and dry friction hold the drum, else 0",
    "Cabin 1 depth below the wheel axis (unstretched rope length plus elongation), m",
    "Cabin 1 velocity, positive downwards, m/s",
    "Cabin 1 acceleration, positive downwards, m/s^2",
    "Cabin 2 depth below the wheel axis (unstretched rope length plus elongation), m",
    "Cabin 2 velocity, positive downwards, m/s",
    "Cabin 2 acceleration, positive downwards, m/s^2",
    "Unstretched length of hoisting-rope branch 1 (wheel to cabin 1), m",
    "Elongation of branch 1 at cabin 1, m",
    "Rate of the elongation of branch 1 at cabin 1, m/s",
    "Branch 1 rope tension where it leaves the wheel, N",
    "Branch 1 rope tension at the cabin 1 attachment, N",
    "Unstretched length of hoisting-rope branch 2 (wheel to cabin 2), m",
    "Elongation of branch 2 at cabin 2, m",
    "Rate of the elongation of branch 2 at cabin 2, m/s",
    "Branch 2 rope tension where it leaves the wheel, N",
    "Branch 2 rope tension at the cabin 2 attachment, N",
    "Kinetic energy of drum, ropes and cabins, J",
    "Elastic strain energy of the hoisting rope, J",
    "Gravitational potential energy, reference the wheel axis, J",
    "Energy dissipated by the ropes' Kelvin-Voigt damping since the start, J",
    "Work done by the drive torque since the start, J",
    "Energy taken by drum friction and the brake since the start, J",
    "Work done by the changing tail-rope mass since the start, J",
    "Energy balance residual: mechanical energy minus what entered and left, relative to the start, J",
    "Rope elements that went slack since the start (lumped model), count",
    "Rope elements slack now (lumped model), count",
    "Sub-steps the rope integrator took in the last tick, count",
    "Drive torque demanded of the drive after the safety chain (0 while safe or disabled), N m",
    "1 when the demand exceeded the drive's torque limit this tick, else 0",
    "Safety brake torque capacity acting now, N m",
    "Rope speed at the wheel, positive raising cabin 1, m/s",
    "Wheel surface travel minus rope travel since the start (accumulated rope slip), m",
    "1 while the rope slips on the wheel, else 0",
    "Tension ratio across the wheel, high side over low side (infinite when the low side is slack), 1",
    "Wheel encoder count since the start as on the bus, counts",
    "Shaft position measurement of cabin 1 (quantised), m",
    "Shaft position measurement of cabin 2 (quantised), m",
    "Load cell, branch 1 at the wheel (noisy, filtered), N",
    "Load cell, branch 1 at cabin 1 (noisy, filtered), N",
    "Load cell, branch 2 at the wheel (noisy, filtered), N",
    "Load cell, branch 2 at cabin 2 (noisy, filtered), N",
    "Slow-down and limit switches of both cabins, one bit each, bits",
    "Supervision functions tripped and latched, one bit each, bits",
    "Torque the controller asked for before the safety chain (its last valid command), N m",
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
