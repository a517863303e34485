//! [`ModeTable`]: the modes of one tip condition tabulated over ε and interpolated, because ε
//! drifts while a contact lasts and solving the boundary determinant costs milliseconds.
//!
//! What is tabulated is what the dynamics need (see `model::dynamics`): κ_i, the two boundary
//! values that do not vanish at ε, and `s⁴V''` and `(s⁴V'')'` at the base (V and V' vanish
//! there). Nodes are uniform in the logit u = ln(ε/(1−ε)), which resolves both the apex end and
//! the base end where the free length 1 − ε → 0. Quantities are interpolated with 6-point
//! Lagrange polynomials in u after removing their leading power of the free length ℓ = 1 − ε
//! (ln κ ~ −2 ln ℓ; V ~ ℓ^{-1/2}, V' ~ ℓ^{-3/2}, s⁴V'' ~ ℓ^{-5/2}, (s⁴V'')' ~ ℓ^{-7/2} for
//! normalized modes). The interpolation error is measured against exact modes in the tests and
//! stated in [`ModeTable::NOMINAL_ACCURACY`].

use super::exact::{root_spacing, scan_roots, ExactMode};
use super::{check_args, ModeError, ShapeTuple, TipCondition};
use crate::model::rounding::round_i64;

/// Powers of the free length removed before interpolating V, V', s⁴V'', (s⁴V'')'.
const LENGTH_POWERS: [f64; 4] = [0.5, 1.5, 2.5, 3.5];

/// Interpolation stencil width.
const STENCIL: usize = 6;

/// The modes of one condition at one ε: everything the modal dynamics use.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeBasis {
    /// Tip condition at ε.
    pub condition: TipCondition,
    /// Contact position ε (the free end for [`TipCondition::Free`]).
    pub eps: f64,
    /// Reduced eigenvalues κ_i.
    pub kappa: Vec<f64>,
    /// `[V, V', s⁴V'', (s⁴V'')']` of each mode at s = ε (two entries vanish by the condition).
    pub at_eps: Vec<ShapeTuple>,
    /// The same at the base s = 1 (V = V' = 0; `m` is V''(1), the base curvature per unit q).
    pub at_base: Vec<ShapeTuple>,
}

impl ModeBasis {
    /// An empty basis with room for `n` modes (fill it with [`ModeTable::basis_into`]).
    pub fn with_capacity(condition: TipCondition, n: usize) -> Self {
        Self {
            condition,
            eps: f64::NAN,
            kappa: Vec::with_capacity(n),
            at_eps: Vec::with_capacity(n),
            at_base: Vec::with_capacity(n),
        }
    }

    /// The basis of a set of exact modes.
    pub fn from_exact(modes: &[ExactMode]) -> Self {
        let first = modes.first().expect("at least one mode");
        Self {
            condition: first.condition,
            eps: first.eps,
            kappa: modes.iter().map(|m| m.kappa).collect(),
            at_eps: modes.iter().map(|m| m.tuple(m.eps)).collect(),
            at_base: modes.iter().map(|m| m.tuple(1.0)).collect(),
        }
    }

    /// Number of modes.
    pub fn len(&self) -> usize {
        self.kappa.len()
    }

    /// True when the basis holds no mode.
    pub fn is_empty(&self) -> bool {
        self.kappa.is_empty()
    }
}

/// Modes of one tip condition, tabulated over ε ∈ [lo, hi].
#[derive(Debug, Clone)]
pub struct ModeTable {
    condition: TipCondition,
    n_modes: usize,
    lo: f64,
    hi: f64,
    u_lo: f64,
    du: f64,
    nodes: usize,
    /// Node-major: for node k and mode i, `[ln κ, carried₀, carried₁, M(1), W(1)]`, the tuple
    /// values already multiplied by ℓ^{power}.
    data: Vec<[f64; 5]>,
}

fn logit(eps: f64) -> f64 {
    (eps / (1.0 - eps)).ln()
}

fn inv_logit(u: f64) -> f64 {
    1.0 / (1.0 + (-u).exp())
}

impl ModeTable {
    /// Default node spacing in the logit of ε.
    pub const DEFAULT_SPACING: f64 = 0.02;

    /// Bound on the relative interpolation error of κ and of each tabulated boundary value at
    /// the default spacing, for all 64 modes and ε ∈ [0.01, 0.9], checked against exact modes at
    /// cell midpoints by the tests (measured worst: 7e-11, clamped).
    pub const NOMINAL_ACCURACY: f64 = 1e-9;

    /// Tabulates the first `n_modes` modes of `condition` over ε ∈ [lo, hi] with nodes every
    /// `spacing` in ln(ε/(1−ε)).
    pub fn build(
        condition: TipCondition,
        n_modes: usize,
        lo: f64,
        hi: f64,
        spacing: f64,
    ) -> Result<Self, ModeError> {
        check_args(lo, n_modes)?;
        check_args(hi, n_modes)?;
        if lo >= hi || !(spacing.is_finite() && spacing > 0.0) {
            return Err(ModeError::TableRange(lo, hi));
        }
        let (u_lo, u_hi) = (logit(lo), logit(hi));
        let cells = ((u_hi - u_lo) / spacing).ceil().max((STENCIL - 1) as f64) as usize;
        let nodes = cells + 1;
        let du = (u_hi - u_lo) / cells as f64;
        let mut data = Vec::with_capacity(nodes * n_modes);
        // κ of the last three nodes, the latest first.
        let mut seen: [Vec<f64>; 3] = Default::default();
        for k in 0..nodes {
            let eps = inv_logit(u_lo + k as f64 * du).clamp(lo, hi);
            let modes = continue_modes(condition, eps, n_modes, &seen)?;
            seen.rotate_right(1);
            seen[0] = modes.iter().map(|m| m.kappa).collect();
            let ell = 1.0 - eps;
            let carried = condition.carried();
            for m in &modes {
                let t = m.tuple(eps).as_array();
                let b = m.tuple(1.0);
                data.push([
                    m.kappa.ln(),
                    t[carried[0]] * ell.powf(LENGTH_POWERS[carried[0]]),
                    t[carried[1]] * ell.powf(LENGTH_POWERS[carried[1]]),
                    b.m * ell.powf(LENGTH_POWERS[2]),
                    b.w * ell.powf(LENGTH_POWERS[3]),
                ]);
            }
        }
        Ok(Self {
            condition,
            n_modes,
            lo,
            hi,
            u_lo,
            du,
            nodes,
            data,
        })
    }

    /// Tip condition of the table.
    pub fn condition(&self) -> TipCondition {
        self.condition
    }
    /// Modes per node.
    pub fn n_modes(&self) -> usize {
        self.n_modes
    }
    /// Tabulated range of ε.
    pub fn range(&self) -> (f64, f64) {
        (self.lo, self.hi)
    }
    /// Number of ε nodes.
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// ε of node `k` (nodes are uniform in ln(ε/(1−ε))).
    pub fn node_eps(&self, k: usize) -> f64 {
        inv_logit(self.u_lo + k.min(self.nodes - 1) as f64 * self.du).clamp(self.lo, self.hi)
    }

    /// ε halfway (in ln(ε/(1−ε))) between nodes `k` and `k + 1`: where
    /// [`Self::nearest_node`] turns from one to the other.
    pub fn node_boundary(&self, k: usize) -> f64 {
        inv_logit(self.u_lo + (k as f64 + 0.5) * self.du)
    }

    /// The node nearest to `eps` in ln(ε/(1−ε)) (the end nodes beyond the range).
    pub fn nearest_node(&self, eps: f64) -> usize {
        let eps = eps.clamp(self.lo, self.hi);
        let u = round_i64((logit(eps) - self.u_lo) / self.du);
        (u.max(0) as usize).min(self.nodes - 1)
    }

    /// The interpolated basis at `eps` (clamped to the table range), first `n` modes.
    pub fn basis(&self, eps: f64, n: usize) -> ModeBasis {
        let mut b = ModeBasis::with_capacity(self.condition, n);
        self.basis_into(eps, n, &mut b);
        b
    }

    /// Fills `out` with the interpolated first `n ≤ n_modes` modes at `eps` (clamped to the
    /// range). Allocation-free once `out` has capacity `n`.
    pub fn basis_into(&self, eps: f64, n: usize, out: &mut ModeBasis) {
        let n = n.min(self.n_modes);
        let eps = eps.clamp(self.lo, self.hi);
        let u = (logit(eps) - self.u_lo) / self.du;
        let first = (u.floor() as isize - (STENCIL as isize / 2 - 1))
            .clamp(0, (self.nodes - STENCIL) as isize) as usize;
        let mut w = [0.0; STENCIL];
        for (j, wj) in w.iter_mut().enumerate() {
            let mut p = 1.0;
            for m in 0..STENCIL {
                if m != j {
                    p *= (u - (first + m) as f64) / (j as f64 - m as f64);
                }
            }
            *wj = p;
        }
        let ell = 1.0 - eps;
        let carried = self.condition.carried();
        let unscale = |q: usize| ell.powf(-LENGTH_POWERS[q]);
        let (c0, c1, cm, cw) = (
            unscale(carried[0]),
            unscale(carried[1]),
            unscale(2),
            unscale(3),
        );
        out.condition = self.condition;
        out.eps = eps;
        out.kappa.clear();
        out.at_eps.clear();
        out.at_base.clear();
        for i in 0..n {
            let mut acc = [0.0; 5];
            for (j, wj) in w.iter().enumerate() {
                let row = &self.data[(first + j) * self.n_modes + i];
                for (a, r) in acc.iter_mut().zip(row) {
                    *a += wj * r;
                }
            }
            out.kappa.push(acc[0].exp());
            let mut tip = [0.0; 4];
            tip[carried[0]] = acc[1] * c0;
            tip[carried[1]] = acc[2] * c1;
            out.at_eps.push(ShapeTuple::from_array(tip));
            out.at_base.push(ShapeTuple {
                v: 0.0,
                dv: 0.0,
                m: acc[3] * cm,
                w: acc[4] * cw,
            });
        }
    }
}

/// The first `n` exact modes at ε, continuing from the eigenvalues `prev` of a nearby ε: each
/// root is bracketed between the midpoints of its neighbours, which holds as long as roots move
/// by less than half their spacing between nodes; otherwise (or without `prev`) a full scan.
fn continue_modes(
    condition: TipCondition,
    eps: f64,
    n: usize,
    seen: &[Vec<f64>; 3],
) -> Result<Vec<ExactMode>, ModeError> {
    let prev = &seen[0];
    if prev.len() == n {
        let x: Vec<f64> = prev.iter().map(|k| k.sqrt()).collect();
        let mut edges = Vec::with_capacity(n + 1);
        edges.push(0.5 * x[0]);
        for p in x.windows(2) {
            edges.push(0.5 * (p[0] + p[1]));
        }
        edges.push(
            x[n - 1] + 0.5 * root_spacing(eps).min(x[n - 1] - if n > 1 { x[n - 2] } else { 0.0 }),
        );
        let mut out = Vec::with_capacity(n);
        for i in 0..n {
            let (lo, hi) = (edges[i], edges[i + 1]);
            // Nodes are uniform in the logit, where √κ is smooth: the parabola through the
            // three previous nodes misses by a small part of the step between them. Brent
            // from a bracket a twenty-fifth of that step wide around it needs fewer
            // evaluations than from one between the neighbours' midpoints, the fallback.
            let near = (seen[1].len() == n && seen[2].len() == n).then(|| {
                let (x1, x2) = (seen[1][i].sqrt(), seen[2][i].sqrt());
                let guess = 3.0 * x[i] - 3.0 * x1 + x2;
                let w = 0.02 * (x[i] - x1).abs() + 1e-12 * x[i];
                ((guess - w).max(lo), (guess + w).min(hi))
            });
            let found = near
                .filter(|(a, b)| a < b)
                .and_then(|(a, b)| ExactMode::in_bracket(condition, eps, a * a, b * b))
                .or_else(|| ExactMode::in_bracket(condition, eps, lo * lo, hi * hi));
            match found {
                Some(m) => out.push(m),
                None => break,
            }
        }
        if out.len() == n && out.windows(2).all(|p| p[0].kappa < p[1].kappa) {
            return Ok(out);
        }
    }
    Ok(scan_roots(condition, eps, n)?
        .into_iter()
        .map(|k| ExactMode::at_root(condition, eps, k))
        .collect())
}
