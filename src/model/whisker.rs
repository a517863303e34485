//! Whisker geometry and material → the reduced quantities of the model.
//!
//! The whisker is a truncated cone (paper, Results, first section): `L` is the length of the
//! ideal, untruncated cone, `b` its base radius, `α = b/L` the cone angle and
//! `s_tip = 1 − L_whisker/L = r_tip/b` the position of the real tip in the normalized arc length
//! `s` (0 at the cone apex, 1 at the base). The dynamics depend on the whisker only through
//! `L`, `c_wave = α·√(E/ρ)` and `ζ` (paper, Discussion), with the time scale
//! `k = 2·√(ρ/E)·L/α = 2L/c_wave` of eq 3. (The Discussion writes k as "2·c_wave·L"; the paper's
//! own numbers — k = 30.4 ms for L = 3 cm and 2.54·c_wave = 5.02 m/s — need 2L/c_wave.)

use thiserror::Error;

/// A whisker parameter outside its physical range.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("whisker parameter `{name}` = {value} is invalid: {requirement}")]
pub struct WhiskerError {
    /// Field name, as in [`WhiskerParams`].
    pub name: &'static str,
    /// The offending value.
    pub value: f64,
    /// What the value must satisfy.
    pub requirement: &'static str,
}

/// Physical description of one whisker, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WhiskerParams {
    /// Real (truncated) length `L_whisker` from base to tip [m].
    pub length_m: f64,
    /// Base radius `b` [m].
    pub base_radius_m: f64,
    /// Tip radius `r_tip` [m]; `0 < r_tip < b`.
    pub tip_radius_m: f64,
    /// Young's modulus `E` [Pa].
    pub youngs_modulus_pa: f64,
    /// Density `ρ` [kg/m³].
    pub density_kg_m3: f64,
    /// Damping ratio `ζ`, the same for every mode (eq 6); `0 ≤ ζ < 1`.
    pub damping_ratio: f64,
}

/// Largest accepted cone angle `α = b/L`: beyond it the rod is not slender and Euler–Bernoulli
/// bending (eq 2) does not describe it. Rat whiskers have α ≈ 1e-3.
pub const MAX_CONE_ANGLE: f64 = 0.05;

/// Largest accepted `s_tip = r_tip/b`: a whisker must taper.
pub const MAX_TIP_RATIO: f64 = 0.9;

/// Longest accepted whisker [m] (rat whiskers are 5–60 mm; robotic ones up to a few 100 mm).
/// Far beyond it positions and forces overflow.
pub const MAX_LENGTH_M: f64 = 1.0;

/// Thinnest accepted base [m] (rat whiskers: 30–150 µm).
pub const MIN_BASE_RADIUS_M: f64 = 1e-6;

/// Accepted Young's moduli [Pa]. Outside the material range the modal frequencies (∝ √(E/ρ))
/// leave what a double can step.
pub const YOUNGS_MODULUS_RANGE_PA: (f64, f64) = (1e5, 1e13);

/// Accepted densities [kg/m³].
pub const DENSITY_RANGE_KG_M3: (f64, f64) = (10.0, 1e5);

/// A validated whisker with its reduced quantities.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Whisker {
    params: WhiskerParams,
    cone_length_m: f64,
    alpha: f64,
    s_tip: f64,
    c_wave_m_s: f64,
    k_s: f64,
    i_base_m4: f64,
}

impl Whisker {
    /// Validates `params` and derives the reduced quantities. Every parameter must be finite;
    /// an invalid one is reported by name.
    pub fn new(params: WhiskerParams) -> Result<Self, WhiskerError> {
        let p = params;
        positive("length_m", p.length_m)?;
        within(
            "length_m",
            p.length_m,
            (0.0, MAX_LENGTH_M),
            "must be at most 1 m (1000 mm)",
        )?;
        within(
            "base_radius_m",
            p.base_radius_m,
            (MIN_BASE_RADIUS_M, f64::INFINITY),
            "must be at least 1 µm",
        )?;
        positive("tip_radius_m", p.tip_radius_m)?;
        within(
            "youngs_modulus_pa",
            p.youngs_modulus_pa,
            YOUNGS_MODULUS_RANGE_PA,
            "must be within 1e-4..=1e4 GPa (1e5..=1e13 Pa: rubber to beyond diamond)",
        )?;
        within(
            "density_kg_m3",
            p.density_kg_m3,
            DENSITY_RANGE_KG_M3,
            "must be within 10..=1e5 kg/m³ (foam to beyond osmium)",
        )?;
        if !(p.damping_ratio.is_finite() && (0.0..1.0).contains(&p.damping_ratio)) {
            return Err(WhiskerError {
                name: "damping_ratio",
                value: p.damping_ratio,
                requirement: "must satisfy 0 ≤ ζ < 1 (the modes are underdamped, eq 7)",
            });
        }
        let s_tip = p.tip_radius_m / p.base_radius_m;
        if s_tip > MAX_TIP_RATIO {
            return Err(WhiskerError {
                name: "tip_radius_m",
                value: p.tip_radius_m,
                requirement: "must be at most 0.9 × base_radius_m (the model is a tapered cone)",
            });
        }
        let cone_length_m = p.length_m / (1.0 - s_tip);
        let alpha = p.base_radius_m / cone_length_m;
        if alpha > MAX_CONE_ANGLE {
            return Err(WhiskerError {
                name: "base_radius_m",
                value: p.base_radius_m,
                requirement: "must be at most 0.05 × the cone length (a slender rod)",
            });
        }
        let c_wave_m_s = alpha * (p.youngs_modulus_pa / p.density_kg_m3).sqrt();
        Ok(Self {
            params,
            cone_length_m,
            alpha,
            s_tip,
            c_wave_m_s,
            k_s: 2.0 * cone_length_m / c_wave_m_s,
            i_base_m4: std::f64::consts::PI * p.base_radius_m.powi(4) / 4.0,
        })
    }

    /// The paper's reference whisker: ideal cone length L = 30 mm and k = 30.4 ms (Results,
    /// "Dependence of the whisker resonance frequency…"), with Hartmann et al. (2003)'s material
    /// (E = 3.02 GPa, ρ = 1140 kg/m³), their tip ratio r_tip/b = 0.05 and ζ = 0.1. The base radius
    /// follows from k: b = α·L with α = 2L/(k·√(E/ρ)) ≈ 36.4 µm.
    pub fn paper_reference() -> Self {
        let cone_length_m = 0.030;
        let k_s = 0.0304;
        let youngs_modulus_pa: f64 = 3.02e9;
        let density_kg_m3 = 1140.0;
        let tip_ratio = 0.05;
        let alpha = 2.0 * cone_length_m / (k_s * (youngs_modulus_pa / density_kg_m3).sqrt());
        let base_radius_m = alpha * cone_length_m;
        Self::new(WhiskerParams {
            length_m: cone_length_m * (1.0 - tip_ratio),
            base_radius_m,
            tip_radius_m: tip_ratio * base_radius_m,
            youngs_modulus_pa,
            density_kg_m3,
            damping_ratio: 0.1,
        })
        .expect("the paper's reference whisker is valid")
    }

    /// The physical parameters this whisker was built from.
    pub fn params(&self) -> &WhiskerParams {
        &self.params
    }
    /// Ideal (untruncated) cone length `L` [m]; the unit of every reduced length.
    pub fn cone_length_m(&self) -> f64 {
        self.cone_length_m
    }
    /// Cone angle `α = b/L` [rad].
    pub fn alpha(&self) -> f64 {
        self.alpha
    }
    /// Position of the real tip, `s_tip = 1 − L_whisker/L = r_tip/b`.
    pub fn s_tip(&self) -> f64 {
        self.s_tip
    }
    /// Bending-wave velocity scale `c_wave = α·√(E/ρ)` [m/s].
    pub fn c_wave_m_s(&self) -> f64 {
        self.c_wave_m_s
    }
    /// Time scale `k = 2L/c_wave` [s] of eq 3: mode `i` has `ω_i = κ_i/k`.
    pub fn k_s(&self) -> f64 {
        self.k_s
    }
    /// Damping ratio `ζ`.
    pub fn damping_ratio(&self) -> f64 {
        self.params.damping_ratio
    }
    /// Area moment of inertia at the base, `I_base = π b⁴/4` [m⁴].
    pub fn i_base_m4(&self) -> f64 {
        self.i_base_m4
    }
    /// Bending stiffness at the base, `E·I_base` [N·m²]; the base moment is `M = E·I_base·κ`.
    pub fn ei_base_n_m2(&self) -> f64 {
        self.params.youngs_modulus_pa * self.i_base_m4
    }
    /// Angular frequency [rad/s] of a reduced eigenvalue `κ_i`: `ω_i = κ_i/k`.
    pub fn omega_rad_s(&self, kappa: f64) -> f64 {
        kappa / self.k_s
    }
    /// Frequency [Hz] of a reduced eigenvalue: `f_i = κ_i/(2πk)`.
    pub fn frequency_hz(&self, kappa: f64) -> f64 {
        kappa / (2.0 * std::f64::consts::PI * self.k_s)
    }
}

/// `value` finite and within `range` (bounds included).
fn within(
    name: &'static str,
    value: f64,
    range: (f64, f64),
    requirement: &'static str,
) -> Result<(), WhiskerError> {
    if value.is_finite() && (range.0..=range.1).contains(&value) {
        Ok(())
    } else {
        Err(WhiskerError {
            name,
            value,
            requirement,
        })
    }
}

fn positive(name: &'static str, value: f64) -> Result<(), WhiskerError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(WhiskerError {
            name,
            value,
            requirement: "must be finite and > 0",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hartmann() -> WhiskerParams {
        WhiskerParams {
            length_m: 0.053,
            base_radius_m: 105e-6,
            tip_radius_m: 5.5e-6,
            youngs_modulus_pa: 3.02e9,
            density_kg_m3: 1140.0,
            damping_ratio: 0.15,
        }
    }

    #[test]
    fn reduced_quantities_of_hartmann_whisker() {
        let w = Whisker::new(hartmann()).unwrap();
        // L = L_whisker·b/(b − r_tip) = 53·105/99.5 mm.
        assert!((w.cone_length_m() - 0.053 * 105.0 / 99.5).abs() < 1e-15);
        assert!((w.s_tip() - 5.5 / 105.0).abs() < 1e-15);
        let alpha = 105e-6 / w.cone_length_m();
        assert!((w.alpha() - alpha).abs() < 1e-18);
        let c_wave = alpha * (3.02e9f64 / 1140.0).sqrt();
        assert!((w.c_wave_m_s() - c_wave).abs() < 1e-12);
        assert!((w.k_s() - 2.0 * w.cone_length_m() / c_wave).abs() < 1e-15);
        // k = 2·√(ρ/E)·L/α, the paper's eq 3 definition.
        assert!(
            (w.k_s() - 2.0 * (1140.0f64 / 3.02e9).sqrt() * w.cone_length_m() / alpha).abs() < 1e-15
        );
        assert!((w.i_base_m4() - std::f64::consts::PI * 105e-6f64.powi(4) / 4.0).abs() < 1e-30);
    }

    #[test]
    fn paper_reference_has_the_papers_k_and_l() {
        let w = Whisker::paper_reference();
        assert!((w.k_s() - 0.0304).abs() < 1e-15);
        assert!((w.cone_length_m() - 0.030).abs() < 1e-15);
        // 2.54·c_wave = 5.02 m/s (Results, "Shock against the object's edge").
        assert!((2.54 * w.c_wave_m_s() - 5.02).abs() < 0.01);
    }

    #[test]
    fn invalid_parameters_are_named() {
        type Mutation = fn(&mut WhiskerParams);
        let cases: [(Mutation, &str); 9] = [
            (|p| p.length_m = -1.0, "length_m"),
            (|p| p.length_m = f64::NAN, "length_m"),
            (|p| p.base_radius_m = 0.0, "base_radius_m"),
            (|p| p.tip_radius_m = 0.0, "tip_radius_m"),
            (|p| p.tip_radius_m = 104e-6, "tip_radius_m"),
            (|p| p.youngs_modulus_pa = f64::INFINITY, "youngs_modulus_pa"),
            (|p| p.density_kg_m3 = -3.0, "density_kg_m3"),
            (|p| p.damping_ratio = 1.0, "damping_ratio"),
            (|p| p.base_radius_m = 0.01, "base_radius_m"),
        ];
        for (mutate, name) in cases {
            let mut p = hartmann();
            mutate(&mut p);
            let err = Whisker::new(p).unwrap_err();
            assert_eq!(err.name, name, "{err}");
            assert!(err.to_string().contains(name));
        }
    }
}
