//! Eigenmodes of the tapered whisker: `(s⁴V'')'' = κ²s²V` on `[ε, 1]` (eq 4 with κ = kω),
//! base clamped `V(1) = V'(1) = 0`, and one of three conditions at `s = ε` (Results, "Dependence
//! of the whisker resonance frequency on the contact point location"):
//!
//! | condition | at ε | phase |
//! |---|---|---|
//! | [`TipCondition::Free`] | `V'' = (s⁴V'')' = 0` | in air, after detachment (ε = s_tip) |
//! | [`TipCondition::Pinned`] | `V = V'' = 0` | rolling over an edge, vertex or pole |
//! | [`TipCondition::Clamped`] | `V = V' = 0` | sliding along a flat face |
//!
//! Modes are normalized `∫_ε¹ s²V_i² ds = 1` (eq 34) and signed so that `V_i''(1) > 0`.
//! In reduced units the problem depends only on ε and the condition, so one [`ModeTable`] per
//! condition serves every whisker of an array; a whisker's `k` only turns `κ_i` into `ω_i`.
//!
//! - [`exact`]: the closed-form solution `V = s⁻¹[c₁J₂ + c₂Y₂ + c₃I₂ + c₄K₂](2√(κs))` with
//!   roots of the scaled 4×4 boundary determinant and exact normalization.
//! - [`spectral`]: an independent Legendre–Galerkin discretization solved with `faer`
//!   (used by the tests to check [`exact`]).
//! - [`table`]: [`ModeTable`], modes tabulated over ε and interpolated.

pub mod exact;
pub mod spectral;
pub mod table;

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use exact::{ExactMode, ExactModes, SampledShape};
pub use table::{ModeBasis, ModeTable};

/// Largest number of modes per whisker.
pub const MAX_MODES: usize = 64;

/// Boundary condition at the contact point (or the free tip) `s = ε`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TipCondition {
    /// `V'' = (s⁴V'')' = 0`: no moment, no force (whisker in air).
    Free,
    /// `V = V'' = 0`: fixed position, no moment (rolling over an edge).
    Pinned,
    /// `V = V' = 0`: fixed position and orientation (sliding along a face).
    Clamped,
}

impl TipCondition {
    /// All three conditions.
    pub const ALL: [TipCondition; 3] = [Self::Free, Self::Pinned, Self::Clamped];

    /// The lowercase name used by the CLI and configuration.
    pub fn name(self) -> &'static str {
        match self {
            Self::Free => "free",
            Self::Pinned => "pinned",
            Self::Clamped => "clamped",
        }
    }

    /// The two boundary values that vanish at ε, as indices into [`ShapeTuple::as_array`]
    /// (0 = V, 1 = V', 2 = s⁴V'', 3 = (s⁴V'')').
    pub fn vanishing(self) -> [usize; 2] {
        match self {
            Self::Free => [2, 3],
            Self::Pinned => [0, 2],
            Self::Clamped => [0, 1],
        }
    }

    /// The two boundary values that do not vanish at ε (complement of [`Self::vanishing`]).
    pub fn carried(self) -> [usize; 2] {
        match self {
            Self::Free => [0, 1],
            Self::Pinned => [1, 3],
            Self::Clamped => [2, 3],
        }
    }
}

impl fmt::Display for TipCondition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A tip condition name that is none of `free`, `pinned`, `clamped`.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("unknown tip condition `{0}`: expected one of free, pinned, clamped")]
pub struct UnknownTipCondition(pub String);

impl FromStr for TipCondition {
    type Err = UnknownTipCondition;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "free" => Ok(Self::Free),
            "pinned" => Ok(Self::Pinned),
            "clamped" => Ok(Self::Clamped),
            other => Err(UnknownTipCondition(other.to_string())),
        }
    }
}

/// A mode's value and derivatives at one point, in reduced units: the four quantities that the
/// boundary conditions, the projections and the base curvature are made of.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ShapeTuple {
    /// `V(s)`.
    pub v: f64,
    /// `V'(s)`.
    pub dv: f64,
    /// `s⁴V''(s)`, the reduced bending moment.
    pub m: f64,
    /// `(s⁴V'')'(s)`, the reduced shear force.
    pub w: f64,
}

impl ShapeTuple {
    /// `[V, V', s⁴V'', (s⁴V'')']`.
    pub fn as_array(&self) -> [f64; 4] {
        [self.v, self.dv, self.m, self.w]
    }
    /// Builds a tuple from `[V, V', s⁴V'', (s⁴V'')']`.
    pub fn from_array(a: [f64; 4]) -> Self {
        Self {
            v: a[0],
            dv: a[1],
            m: a[2],
            w: a[3],
        }
    }
    /// `V''(s) = m/s⁴`.
    pub fn d2v(&self, s: f64) -> f64 {
        self.m / (s * s * s * s)
    }
    /// `V'''(s) = (w − 4s³V'')/s⁴`.
    pub fn d3v(&self, s: f64) -> f64 {
        let s4 = s * s * s * s;
        (self.w - 4.0 * s * s * s * self.m / s4) / s4
    }
}

/// Why modes could not be computed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModeError {
    /// ε outside the open interval the model is defined on.
    #[error("contact position ε = {0} is outside (0, 1): it must lie strictly between the cone apex and the base")]
    ContactOutOfRange(f64),
    /// A mode count outside 1‥=64.
    #[error("mode count {0} is outside 1..=64")]
    ModeCount(usize),
    /// Root finding did not bracket the requested number of eigenvalues.
    #[error("found only {found} of {wanted} eigenvalues for the {condition} condition at ε = {eps} below κ = {kappa_max:.3e}")]
    RootsNotFound {
        /// Tip condition.
        condition: TipCondition,
        /// Contact position.
        eps: f64,
        /// Eigenvalues found.
        found: usize,
        /// Eigenvalues requested.
        wanted: usize,
        /// Largest κ scanned.
        kappa_max: f64,
    },
    /// The discretized eigenproblem failed (spectral method).
    #[error("spectral eigenproblem failed: {0}")]
    Spectral(String),
    /// A table was asked for an empty or inverted ε range.
    #[error("mode table range [{0}, {1}] is empty or outside (0, 1)")]
    TableRange(f64, f64),
}

/// Checks `0 < ε < 1` and `1 ≤ n ≤ 64`.
pub(crate) fn check_args(eps: f64, n: usize) -> Result<(), ModeError> {
    if !(eps.is_finite() && eps > 0.0 && eps < 1.0) {
        return Err(ModeError::ContactOutOfRange(eps));
    }
    if n == 0 || n > MAX_MODES {
        return Err(ModeError::ModeCount(n));
    }
    Ok(())
}
