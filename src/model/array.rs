//! Whisker-array presets: the rat's mystacial arrays from published morphology
//! (`data/rat_array_belli2018_average_right.csv`, Belli et al. 2018, the "average rat").
//!
//! **Frame.** The head frame of ROS (REP 103): x rostral (forward), y to the rat's left, z dorsal,
//! origin as in the source (the base points are given in spherical coordinates about it).
//! The source's angles are horizontal angles θ measured from lateral (θ = 0) toward rostral
//! (θ > 0) and elevations φ. For the right side:
//!
//! - base point: `x = r·cos φ_bp·sin θ_bp`, `y = −r·cos φ_bp·cos θ_bp`, `z = r·sin φ_bp`;
//! - rest angle in the whisking plane, counter-clockwise from +x: `θ_w − 90°`, so protraction
//!   (rotation toward rostral) is counter-clockwise, as the model wants;
//! - whisking plane height: the mean base height z of the whisker's row (one plane per row).
//!
//! The left side is the mirror image (y → −y): there protraction is clockwise, so a left whisker
//! is simulated in the mirrored frame, where it is exactly its right twin ([`PresetWhisker::mirrored`]).
//!
//! **Planar model.** Each whisker lies in its row's horizontal whisking plane with its full arc
//! length; the elevation φ_w and the roll ζ_w of the emergence are not represented, and the
//! intrinsic curvature A of the fit y = A·x² lies in the whisking plane, concave toward
//! protraction. Base radius from the published diameter fit; tip radius = `tip_ratio` × base
//! radius (the table has none; 0.05 by default, Hartmann et al. 2003).

use thiserror::Error;

/// The embedded table (27 whiskers of the right side).
const BELLI_2018_RIGHT: &str = include_str!("data/rat_array_belli2018_average_right.csv");

/// Which array(s).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// The right array.
    RatRight,
    /// The left array.
    RatLeft,
    /// Both arrays (right first).
    RatBoth,
}

/// Side of the face.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Right (y < 0; protraction counter-clockwise).
    Right,
    /// Left (y > 0; protraction clockwise).
    Left,
}

/// One whisker of a preset, in SI units and the head frame.
#[derive(Debug, Clone, PartialEq)]
pub struct PresetWhisker {
    /// `R_C1`, `L_C1`, …
    pub name: String,
    /// Side.
    pub side: Side,
    /// Row 1..=5 (A..E).
    pub row: u8,
    /// Arc (column) 1..=6.
    pub col: u8,
    /// Arc length [m].
    pub length_m: f64,
    /// Base radius [m].
    pub base_radius_m: f64,
    /// Intrinsic curvature A of y = A·x² [1/m] (> 0: concave toward protraction).
    pub curvature_per_m: f64,
    /// Base point in the whisking plane (head frame x, y) [m].
    pub base_m: [f64; 2],
    /// Rest angle of the base tangent, counter-clockwise from +x [rad].
    pub rest_angle_rad: f64,
    /// Height of the whisking plane (the row's mean base height) [m].
    pub plane_height_m: f64,
}

impl PresetWhisker {
    /// True for the left side, simulated in the frame mirrored across the x axis.
    pub fn mirrored(&self) -> bool {
        self.side == Side::Left
    }
}

/// A malformed embedded table (a build defect, reported rather than panicking).
#[derive(Debug, Clone, PartialEq, Error)]
#[error("embedded array table, line {line}: {message}")]
pub struct ArrayTableError {
    /// 1-based line.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// A row of the source table.
#[derive(Debug, Clone, Copy)]
struct Row {
    row: u8,
    col: u8,
    arc_length_mm: f64,
    curvature_per_mm: f64,
    theta_w_deg: f64,
    r_bp_mm: f64,
    theta_bp_deg: f64,
    phi_bp_deg: f64,
    base_diameter_mm: f64,
}

fn parse() -> Result<Vec<(String, Row)>, ArrayTableError> {
    let mut lines = BELLI_2018_RIGHT.lines().enumerate();
    let header: Vec<&str> = lines
        .next()
        .map(|(_, h)| h.split(',').collect())
        .unwrap_or_default();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| ArrayTableError {
                line: 1,
                message: format!("no column `{name}`"),
            })
    };
    let idx = [
        col("name")?,
        col("row")?,
        col("col")?,
        col("arc_length_mm")?,
        col("curvature_coeff_per_mm")?,
        col("theta_w_deg")?,
        col("r_bp_mm")?,
        col("theta_bp_deg")?,
        col("phi_bp_deg")?,
        col("base_diameter_mm")?,
    ];
    let mut out = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |k: usize| -> Result<f64, ArrayTableError> {
            cells
                .get(idx[k])
                .and_then(|c| c.parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .ok_or_else(|| ArrayTableError {
                    line: i + 1,
                    message: format!("column `{}` is not a number", header[idx[k]]),
                })
        };
        let name = cells.get(idx[0]).copied().unwrap_or_default().to_string();
        out.push((
            name,
            Row {
                row: num(1)? as u8,
                col: num(2)? as u8,
                arc_length_mm: num(3)?,
                curvature_per_mm: num(4)?,
                theta_w_deg: num(5)?,
                r_bp_mm: num(6)?,
                theta_bp_deg: num(7)?,
                phi_bp_deg: num(8)?,
                base_diameter_mm: num(9)?,
            },
        ));
    }
    Ok(out)
}

/// The whiskers of `preset` (right side first, each side in table order: rows A..E, arcs
/// rostral-ward).
pub fn rat(preset: Preset) -> Result<Vec<PresetWhisker>, ArrayTableError> {
    let rows = parse()?;
    // Mean base height per row.
    let mut height = [(0.0, 0usize); 6];
    for (_, r) in &rows {
        let z = r.r_bp_mm * r.phi_bp_deg.to_radians().sin();
        let h = &mut height[r.row.min(5) as usize];
        h.0 += z;
        h.1 += 1;
    }
    let sides: &[Side] = match preset {
        Preset::RatRight => &[Side::Right],
        Preset::RatLeft => &[Side::Left],
        Preset::RatBoth => &[Side::Right, Side::Left],
    };
    let mut out = Vec::new();
    for &side in sides {
        for (name, r) in &rows {
            let (tb, pb) = (r.theta_bp_deg.to_radians(), r.phi_bp_deg.to_radians());
            let rho = r.r_bp_mm * 1e-3 * pb.cos();
            let (x, y) = (rho * tb.sin(), -rho * tb.cos());
            let rest = (r.theta_w_deg - 90.0).to_radians();
            let (y, rest) = match side {
                Side::Right => (y, rest),
                Side::Left => (-y, -rest),
            };
            let (hs, hn) = height[r.row.min(5) as usize];
            let prefix = match side {
                Side::Right => "R",
                Side::Left => "L",
            };
            out.push(PresetWhisker {
                name: format!("{prefix}_{name}"),
                side,
                row: r.row,
                col: r.col,
                length_m: r.arc_length_mm * 1e-3,
                base_radius_m: 0.5 * r.base_diameter_mm * 1e-3,
                curvature_per_m: r.curvature_per_mm * 1e3,
                base_m: [x, y],
                rest_angle_rad: rest,
                plane_height_m: hs / hn.max(1) as f64 * 1e-3,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_right_array_has_27_whiskers_with_the_published_values() {
        let a = rat(Preset::RatRight).unwrap();
        assert_eq!(a.len(), 27);
        let c1 = a.iter().find(|w| w.name == "R_C1").unwrap();
        assert_eq!(c1.length_m, 52.8e-3);
        assert!((c1.base_radius_m - 0.0898e-3).abs() < 1e-12);
        // The diameter column follows the published fit d = 0.041 + 0.002 S + 0.011 row − 0.0039 (col − 1).
        for w in &a {
            let d = 0.041 + 0.002 * w.length_m * 1e3 + 0.011 * w.row as f64
                - 0.0039 * (w.col as f64 - 1.0);
            assert!((2.0 * w.base_radius_m * 1e3 - d).abs() < 6e-4, "{}", w.name);
            assert!(w.base_m[1] < 0.0, "right side is at y < 0: {}", w.name);
        }
        // Rostral whiskers sit rostral of caudal ones and point more forward.
        let c6 = a.iter().find(|w| w.name == "R_C6").unwrap();
        assert!(c6.base_m[0] > c1.base_m[0]);
        assert!(c6.rest_angle_rad > c1.rest_angle_rad);
        // Row planes: A above E.
        let (pa, pe) = (
            a.iter().find(|w| w.name == "R_A1").unwrap().plane_height_m,
            a.iter().find(|w| w.name == "R_E2").unwrap().plane_height_m,
        );
        assert!(pa > 0.0 && pe < 0.0, "{pa} {pe}");
    }

    #[test]
    fn the_left_array_is_the_mirror_image() {
        let r = rat(Preset::RatRight).unwrap();
        let l = rat(Preset::RatLeft).unwrap();
        let both = rat(Preset::RatBoth).unwrap();
        assert_eq!(both.len(), 54);
        for (a, b) in r.iter().zip(&l) {
            assert_eq!(b.name, a.name.replacen("R_", "L_", 1));
            assert_eq!(b.base_m, [a.base_m[0], -a.base_m[1]]);
            assert_eq!(b.rest_angle_rad, -a.rest_angle_rad);
            assert_eq!(b.plane_height_m, a.plane_height_m);
            assert!(b.mirrored() && !a.mirrored());
        }
    }
}
