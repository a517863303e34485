//! CSV rows of published frames: a header line, then one row per whisker per published tick
//! (design §5). Floats are written in Rust's shortest round-trip form, so a CSV file holds the
//! exact values and two identical runs give identical bytes.

use std::io::{self, Write};

use crate::model::simulation::{event, flag, WhiskerSample};

/// The header line (without newline).
pub const HEADER: &str = "t_s,whisker,phase,contact_s,base_angle_rad,kappa_per_m,dkappa_per_m_s,moment_nm,kappa_qs_per_m,force_x_n,force_y_n,contact_x_m,contact_y_m,flags,event";

/// Writes `names` of the set `bits` joined by `|`.
fn write_bits(w: &mut impl Write, bits: u32, names: &[&str]) -> io::Result<()> {
    let mut first = true;
    for (i, name) in names.iter().enumerate() {
        if bits & (1 << i) != 0 {
            if !first {
                w.write_all(b"|")?;
            }
            w.write_all(name.as_bytes())?;
            first = false;
        }
    }
    Ok(())
}

/// Writes one row for whisker `name` at time `t_s`.
pub fn write_row(w: &mut impl Write, t_s: f64, name: &str, s: &WhiskerSample) -> io::Result<()> {
    write!(w, "{t_s},{name},{},", s.phase.name())?;
    if s.contact_s.is_finite() {
        write!(w, "{}", s.contact_s)?;
    }
    write!(
        w,
        ",{},{},{},{},{},{},{},",
        s.base_angle_rad,
        s.kappa_per_m,
        s.dkappa_per_m_s,
        s.moment_nm,
        s.kappa_qs_per_m,
        s.force_n[0],
        s.force_n[1]
    )?;
    if s.contact_point_m[0].is_finite() {
        write!(w, "{},{}", s.contact_point_m[0], s.contact_point_m[1])?;
    } else {
        w.write_all(b",")?;
    }
    w.write_all(b",")?;
    write_bits(w, s.flags, &flag::NAMES)?;
    w.write_all(b",")?;
    write_bits(w, s.events, &event::NAMES)?;
    w.write_all(b"\n")
}
