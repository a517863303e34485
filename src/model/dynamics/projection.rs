//! Basis change at an event: the physical displacement `U = U_qs + u` and its velocity are
//! continuous, so the dynamic part on the new basis is `u⁺ = u⁻ + ΔU_qs` and
//! `u̇⁺ = u̇⁻ + ΔU̇_qs` (ΔU_qs = U_qs(0⁻) − U_qs(0⁺)), projected with eq 35:
//! `q_i⁺ = ∫ s²·u⁺·V_i⁺ ds`. For the shock this is eq 10 (u⁻ = 0, ΔU̇_qs = −γŪ); for the
//! detachment eqs 12–13 and 15–16 (with the exact damped relation for the velocity).
//!
//! The overlap of an old mode A (κ_A) with a new mode B (κ_B) on the new domain `[a, 1]` is
//! exact through the concomitant: `(κ_B² − κ_A²)∫_a¹ s²AB = [C(A, B)]_a¹` and C vanishes at the
//! clamped base. Where the new domain is longer (contact moved toward the tip, or detachment)
//! the old displacement continues straight beyond its ε (no load there), and that piece is a
//! static shape projected by [`super::profile`]. Nearly degenerate pairs (|κ_B² − κ_A²| below
//! 1e-4·κ_Aκ_B) use the κ-derivative of an exact mode family instead of the ratio.

use super::profile::{concomitant, QsProfile};
use super::ModalState;
use crate::model::modes::{ExactMode, ModeBasis, ShapeTuple, MAX_MODES};
use crate::model::rounding::round_i64;

/// Relative gap |κ_B² − κ_A²|/(κ_Aκ_B) below which two modes count as nearly degenerate.
const DEGENERATE: f64 = 1e-4;

/// Terms of the local Taylor expansion of the mode equation.
const TAYLOR_TERMS: usize = 32;

/// A mode basis and, when available, its exact modes (needed to evaluate the modes far from
/// their own ε; table bases are evaluated near ε by the local Taylor expansion) and a grid of
/// their tuples (evaluated from the nearest node by the same expansion, instead of Bessel
/// functions).
#[derive(Debug, Clone, Copy)]
pub struct BasisRef<'a> {
    /// The basis.
    pub basis: &'a ModeBasis,
    /// Exact modes of the same basis, in the same order.
    pub exact: Option<&'a [ExactMode]>,
    /// Tuples of the same modes on a grid in s.
    pub grid: Option<&'a TupleGrid>,
}

/// The tuples of a set of modes on a geometric grid in s over `[s_lo, 1]`, so that a mode is
/// evaluated anywhere by one or two Taylor steps of its equation from the nearest node
/// ([`propagate_tuple`], accurate to rounding over such distances) — a few hundred
/// nanoseconds instead of the microseconds its Bessel form costs.
#[derive(Debug, Clone)]
pub struct TupleGrid {
    kappa: Vec<f64>,
    ln_lo: f64,
    step: f64,
    nodes: usize,
    /// Node-major: node k, mode i at `k·n + i`.
    tuples: Vec<ShapeTuple>,
}

impl TupleGrid {
    /// Relative spacing of the nodes (Δs/s).
    pub const SPACING: f64 = 0.02;

    /// The grid of `modes` over `[s_lo, 1]`.
    pub fn new(modes: &[ExactMode], s_lo: f64) -> Self {
        let n = modes.len();
        let ln_lo = s_lo.ln();
        let nodes = ((-ln_lo) / Self::SPACING).ceil().max(1.0) as usize + 1;
        let step = -ln_lo / (nodes - 1) as f64;
        let mut tuples = Vec::with_capacity(nodes * n);
        for k in 0..nodes {
            let s = Self::node_s(ln_lo, step, k, nodes);
            tuples.extend(modes.iter().map(|m| m.tuple(s)));
        }
        Self {
            kappa: modes.iter().map(|m| m.kappa).collect(),
            ln_lo,
            step,
            nodes,
            tuples,
        }
    }

    fn node_s(ln_lo: f64, step: f64, k: usize, nodes: usize) -> f64 {
        if k + 1 == nodes {
            1.0
        } else {
            (ln_lo + k as f64 * step).exp()
        }
    }

    /// Number of modes.
    pub fn len(&self) -> usize {
        self.kappa.len()
    }

    /// True when the grid holds no mode.
    pub fn is_empty(&self) -> bool {
        self.kappa.is_empty()
    }

    /// Tuple of mode `i` at `s` (within the grid's range).
    pub fn at(&self, i: usize, s: f64) -> ShapeTuple {
        let n = self.kappa.len();
        let k = (round_i64((s.ln() - self.ln_lo) / self.step).max(0) as usize).min(self.nodes - 1);
        let sk = Self::node_s(self.ln_lo, self.step, k, self.nodes);
        propagate_tuple(self.kappa[i], sk, self.tuples[k * n + i], s)
    }
}

impl<'a> BasisRef<'a> {
    /// A basis without exact modes.
    pub fn table(basis: &'a ModeBasis) -> Self {
        Self {
            basis,
            exact: None,
            grid: None,
        }
    }

    /// A basis with its exact modes.
    pub fn exact(basis: &'a ModeBasis, exact: &'a [ExactMode]) -> Self {
        Self {
            basis,
            exact: Some(exact),
            grid: None,
        }
    }

    /// A basis with its exact modes and their tuple grid (used wherever it covers s).
    pub fn gridded(basis: &'a ModeBasis, exact: &'a [ExactMode], grid: &'a TupleGrid) -> Self {
        Self {
            basis,
            exact: Some(exact),
            grid: Some(grid),
        }
    }

    /// Tuple of mode `i` at `s` in the basis' domain `[ε, 1]`.
    pub fn tuple_at(&self, i: usize, s: f64) -> ShapeTuple {
        let b = self.basis;
        if s == b.eps {
            b.at_eps[i]
        } else if s == 1.0 {
            b.at_base[i]
        } else if let Some(g) = self.grid.filter(|g| i < g.len()) {
            g.at(i, s)
        } else if let Some(ex) = self.exact {
            ex[i].tuple(s)
        } else {
            propagate_tuple(b.kappa[i], b.eps, b.at_eps[i], s)
        }
    }
}

/// Carries a solution of `(s⁴V'')'' = κ²s²V` from `s0` (tuple `t0`) to `s1` by Taylor steps of
/// the ODE (terms by recurrence from the equation; steps of at most ¼ of the distance to the
/// apex and ½ rad of local phase). Accurate to rounding over short distances; the exponential
/// solutions make long distances ill-conditioned for high modes, which is why only table bases
/// near their own ε use it.
pub fn propagate_tuple(kappa: f64, s0: f64, t0: ShapeTuple, s1: f64) -> ShapeTuple {
    let mut s = s0;
    let mut t = t0;
    while s != s1 {
        let low = s.min(s1);
        let hmax = (0.25 * low).min(0.5 * (low / kappa).sqrt());
        let h = (s1 - s).clamp(-hmax, hmax);
        t = taylor_step(kappa, s, t, h);
        s = if (s1 - s).abs() <= hmax { s1 } else { s + h };
    }
    t
}

fn taylor_step(kappa: f64, s0: f64, t0: ShapeTuple, h: f64) -> ShapeTuple {
    let s2 = s0 * s0;
    let p = [s2 * s2, 4.0 * s2 * s0, 6.0 * s2, 4.0 * s0, 1.0];
    let q = [s2, 2.0 * s0, 1.0];
    let k2 = kappa * kappa;
    let mut v = [0.0; TAYLOR_TERMS + 4];
    let mut m = [0.0; TAYLOR_TERMS + 2];
    v[0] = t0.v;
    v[1] = t0.dv;
    v[2] = t0.d2v(s0) / 2.0;
    v[3] = t0.d3v(s0) / 6.0;
    m[0] = t0.m;
    m[1] = t0.w;
    // Stop once two successive terms are negligible at this step.
    let scale_v = t0.v.abs() + (t0.dv * h).abs() + 1e-300;
    let scale_m = t0.m.abs() + (t0.w * h).abs() + 1e-300;
    let mut hn = h * h * h * h;
    let mut terms = TAYLOR_TERMS + 4;
    let mut quiet = 0;
    for n in 0..TAYLOR_TERMS {
        let mut acc = 0.0;
        for (j, qj) in q.iter().enumerate().take(n.min(2) + 1) {
            acc += qj * v[n - j];
        }
        m[n + 2] = k2 * acc / ((n + 2) * (n + 1)) as f64;
        let mut rhs = m[n + 2];
        for (j, pj) in p.iter().enumerate().skip(1) {
            let idx = n + 4 - j;
            rhs -= pj * (idx as f64 * (idx as f64 - 1.0)) * v[idx];
        }
        v[n + 4] = rhs / (p[0] * ((n + 4) * (n + 3)) as f64);
        if (v[n + 4] * hn).abs() < 1e-17 * scale_v
            && (m[n + 2] * hn / (h * h)).abs() < 1e-17 * scale_m
        {
            quiet += 1;
            if quiet == 2 {
                terms = n + 5;
                break;
            }
        } else {
            quiet = 0;
        }
        hn *= h;
    }
    // Horner sums of V, V', M, W.
    let (mut val, mut dval) = (0.0, 0.0);
    for n in (0..terms).rev() {
        val = val * h + v[n];
        if n >= 1 {
            dval = dval * h + n as f64 * v[n];
        }
    }
    let (mut mm, mut ww) = (0.0, 0.0);
    for n in (0..(terms - 2).min(TAYLOR_TERMS + 2)).rev() {
        mm = mm * h + m[n];
        if n >= 1 {
            ww = ww * h + n as f64 * m[n];
        }
    }
    ShapeTuple {
        v: val,
        dv: dval,
        m: mm,
        w: ww,
    }
}

/// `out[i·n_old + j] = ∫_{ε_new}^1 s²·V_i^new·Ṽ_j^old ds`, Ṽ the old mode continued straight
/// below its ε. `out` must hold `new.len() × old.len()` values.
pub fn overlap_matrix(old: BasisRef<'_>, new: BasisRef<'_>, out: &mut [f64]) {
    let (bo, bn) = (old.basis, new.basis);
    let (no, nn) = (bo.len(), bn.len());
    assert!(out.len() >= no * nn, "overlap buffer too small");
    if bo.condition == bn.condition && bo.eps == bn.eps && bo.kappa == bn.kappa {
        for i in 0..nn {
            for j in 0..no {
                out[i * no + j] = if i == j { 1.0 } else { 0.0 };
            }
        }
        return;
    }
    let a = bo.eps.max(bn.eps);
    let mut to = [ShapeTuple::default(); MAX_MODES];
    let mut tn = [ShapeTuple::default(); MAX_MODES];
    for (j, t) in to.iter_mut().enumerate().take(no) {
        *t = old.tuple_at(j, a);
    }
    for (i, t) in tn.iter_mut().enumerate().take(nn) {
        *t = new.tuple_at(i, a);
    }
    let extended = bn.eps < bo.eps;
    for i in 0..nn {
        let kn = bn.kappa[i];
        for j in 0..no {
            let ko = bo.kappa[j];
            let gap = kn * kn - ko * ko;
            let core = if gap.abs() > DEGENERATE * kn * ko {
                -concomitant(&to[j], &tn[i]) / gap
            } else {
                degenerate_overlap(old, new, i, j, a, &to[j], &tn[i])
                    .unwrap_or_else(|| -concomitant(&to[j], &tn[i]) / gap)
            };
            let ext = if extended {
                let at_old = ShapeTuple {
                    v: to[j].v,
                    dv: to[j].dv,
                    m: 0.0,
                    w: 0.0,
                };
                let at_new_eps = ShapeTuple {
                    v: to[j].v + to[j].dv * (bn.eps - bo.eps),
                    dv: to[j].dv,
                    m: 0.0,
                    w: 0.0,
                };
                (concomitant(&at_old, &tn[i]) - concomitant(&at_new_eps, &bn.at_eps[i])) / (kn * kn)
            } else {
                0.0
            };
            out[i * no + j] = core + ext;
        }
    }
}

/// `∫_a¹ s²·A·B` for nearly degenerate κ_A ≈ κ_B via the κ-derivative of an exact family:
/// with `G(κ) = [C(A, B(κ))]_a¹ = (κ² − κ_A²)∫s²A·B(κ)` and `G(κ_A) = 0`, the integral is the
/// divided difference of G in κ², evaluated as `dG/d(κ²)` at the mean of κ_A², κ_B²
/// (error O(Δκ⁴)). Uses the new mode's family when exact, else the old one's.
fn degenerate_overlap(
    old: BasisRef<'_>,
    new: BasisRef<'_>,
    i: usize,
    j: usize,
    a: f64,
    ta: &ShapeTuple,
    tb: &ShapeTuple,
) -> Option<f64> {
    let (ka, kb) = (old.basis.kappa[j], new.basis.kappa[i]);
    let km = (0.5 * (ka * ka + kb * kb)).sqrt();
    if let Some(ex) = new.exact {
        let (_, d1) = ex[i].family_tuple(1.0, km);
        let (_, da) = ex[i].family_tuple(a, km);
        let top = concomitant(&old.basis.at_base[j], &d1);
        Some((top - concomitant(ta, &da)) / (2.0 * km))
    } else if let Some(ex) = old.exact {
        let (_, d1) = ex[j].family_tuple(1.0, km);
        let (_, da) = ex[j].family_tuple(a, km);
        let top = concomitant(&d1, &new.basis.at_base[i]);
        Some(-(top - concomitant(&da, tb)) / (2.0 * km))
    } else {
        None
    }
}

/// The quasi-static jump at an event: `du = U_qs(0⁻) − U_qs(0⁺)` and `dv = U̇_qs(0⁻) − U̇_qs(0⁺)`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct QsJump {
    /// Displacement jump ΔU_qs (reduced).
    pub du: QsProfile,
    /// Velocity jump ΔU̇_qs (reduced, per second).
    pub dv: QsProfile,
}

/// `∫_ε¹ s²·p·V_i` for every mode of `basis`.
pub fn project_profile(basis: BasisRef<'_>, p: &QsProfile, out: &mut [f64]) {
    let b = basis.basis;
    for (i, o) in out.iter_mut().enumerate().take(b.len()) {
        let mid = (p.split > b.eps && p.split < 1.0).then(|| basis.tuple_at(i, p.split));
        *o = p.project(b.kappa[i], b.eps, &b.at_eps[i], &b.at_base[i], mid.as_ref());
    }
}

/// [`project_profile`] of a jump's displacement and velocity profiles at once: when they split
/// at the same point (they do: both change at the contact), each mode's shape there is
/// evaluated once for both. The same numbers as two calls.
pub fn project_jump(basis: BasisRef<'_>, jump: &QsJump, out_u: &mut [f64], out_v: &mut [f64]) {
    let (du, dv) = (&jump.du, &jump.dv);
    if du.split != dv.split {
        project_profile(basis, du, out_u);
        project_profile(basis, dv, out_v);
        return;
    }
    let b = basis.basis;
    let inside = du.split > b.eps && du.split < 1.0;
    for (i, (ou, ov)) in out_u
        .iter_mut()
        .zip(out_v.iter_mut())
        .enumerate()
        .take(b.len())
    {
        let mid = inside.then(|| basis.tuple_at(i, du.split));
        *ou = du.project(b.kappa[i], b.eps, &b.at_eps[i], &b.at_base[i], mid.as_ref());
        *ov = dv.project(b.kappa[i], b.eps, &b.at_eps[i], &b.at_base[i], mid.as_ref());
    }
}

/// Re-expresses `state` (on `old`) on `new` across an event with quasi-static jump `jump`,
/// writing `out`. `overlap` is scratch for `new.len() × old.len()` values; no allocation.
pub fn reproject(
    old: BasisRef<'_>,
    new: BasisRef<'_>,
    state: &ModalState,
    jump: &QsJump,
    out: &mut ModalState,
    overlap: &mut [f64],
) {
    overlap_matrix(old, new, overlap);
    reproject_with(old.basis.len(), new, state, jump, out, overlap);
}

/// [`reproject`] with its overlap matrix (`new.len() × n_old`, from [`overlap_matrix`])
/// already at hand: the same numbers.
pub fn reproject_with(
    n_old: usize,
    new: BasisRef<'_>,
    state: &ModalState,
    jump: &QsJump,
    out: &mut ModalState,
    overlap: &[f64],
) {
    let (no, nn) = (n_old, new.basis.len());
    out.resize(nn);
    project_jump(new, jump, &mut out.q, &mut out.qd);
    for i in 0..nn {
        let row = &overlap[i * no..(i + 1) * no];
        let (mut q, mut qd) = (0.0, 0.0);
        for j in 0..no {
            q += row[j] * state.q[j];
            qd += row[j] * state.qd[j];
        }
        out.q[i] += q;
        out.qd[i] += qd;
    }
}
