//! Closed-form modes of the cone.
//!
//! With z = 2√(κs), the fourth-order operator factorizes into Bessel operators of order 2 and
//! every solution of `(s⁴V'')'' = κ²s²V` is `V = s⁻¹[c₁J₂ + c₂Y₂ + c₃I₂ + c₄K₂](z)`. With the
//! recurrences `d/dz[z^{∓n}Z_n]` one finds, for each family Z (signs σ₁, σ₃ below):
//!
//! ```text
//! V = Z₂/s,  V' = σ₁√κ s^{-3/2} Z₃,  s⁴V'' = κ s² Z₄,  (s⁴V'')' = σ₃(κs)^{3/2} Z₃
//! ```
//!
//! Conditioning: I₂ grows like e^{z} and K₂ decays like e^{-z}, so the I column is carried as
//! e^{-z₁}I₂ (z₁ = 2√κ, its largest value, at the base) and the K column as e^{z_ε}K₂
//! (z_ε = 2√(κε), its largest value, at the contact). Every entry of the 4×4 boundary matrix is
//! then of order one or less for any κ; rows and columns are equilibrated by positive factors
//! (which keep the sign of the determinant) before an LU factorization. Roots are bracketed on a
//! grid in √κ (asymptotic root spacing π/(2(1−√ε))) and refined with Brent's method to machine
//! precision. The normalization ∫s²V² is exact: for the family B(κ) with the mode's
//! coefficients, `(κ² − κ_i²)∫s²V_iB = [C(V_i, B)]_ε¹` with the concomitant
//! `C(A,B) = A·W_B − A'·M_B + M_A·B' − W_A·B` (M = s⁴V'', W = (s⁴V'')'), so
//! `∫s²V_i² = ∂_κ[C(V_i, B(κ))]_ε¹ / (2κ_i)`, which needs only Bessel values at s = ε and 1.

use super::{check_args, ModeError, ShapeTuple, TipCondition};
use crate::model::bessel::BesselSet;

/// Column order of the four Bessel families.
const J: usize = 0;
const Y: usize = 1;
const I: usize = 2;
const K: usize = 3;
/// Sign of V' ∝ Z₃ per family (J, Y, I, K).
const SIGMA1: [f64; 4] = [-1.0, -1.0, 1.0, -1.0];
/// Sign of (s⁴V'')' ∝ Z₃ per family.
const SIGMA3: [f64; 4] = [1.0, 1.0, 1.0, -1.0];
/// Sign in z·Z_n' = σ·z·Z_{n−1} − n·Z_n per family.
const SIGMA_D: [f64; 4] = [1.0, 1.0, 1.0, -1.0];

/// One exact mode: eigenvalue κ and the coefficients of the scaled Bessel families.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExactMode {
    /// Tip condition at ε.
    pub condition: TipCondition,
    /// Contact position ε.
    pub eps: f64,
    /// Reduced eigenvalue κ (ω = κ/k).
    pub kappa: f64,
    /// Coefficients of J₂, Y₂, e^{-z₁}I₂, e^{z_ε}K₂ (each divided by s).
    coeffs: [f64; 4],
}

/// Scaled family values Z_n(z(s)) for n = 0‥=4 at one point, columns J, Y, I, K.
struct FamilyValues {
    s: f64,
    z: f64,
    zn: [[f64; 5]; 4],
}

impl FamilyValues {
    fn new(kappa: f64, eps: f64, s: f64) -> Self {
        let z = 2.0 * (kappa * s).sqrt();
        let b = BesselSet::new(z);
        let z1 = 2.0 * kappa.sqrt();
        let ze = 2.0 * (kappa * eps).sqrt();
        let gi = (z - z1).exp();
        let gk = (ze - z).exp();
        let mut zn = [[0.0; 5]; 4];
        for n in 0..5 {
            zn[J][n] = b.j[n];
            zn[Y][n] = b.y[n];
            zn[I][n] = b.i_scaled[n] * gi;
            zn[K][n] = b.k_scaled[n] * gk;
        }
        Self { s, z, zn }
    }

    /// `[V, V', s⁴V'', (s⁴V'')']` of family `f`.
    fn tuple(&self, f: usize, kappa: f64) -> [f64; 4] {
        let s = self.s;
        let z = &self.zn[f];
        let sk = kappa.sqrt();
        [
            z[2] / s,
            SIGMA1[f] * sk * z[3] / (s * s.sqrt()),
            kappa * s * s * z[4],
            SIGMA3[f] * (kappa * s) * (kappa * s).sqrt() * z[3],
        ]
    }

    /// ∂/∂κ of [`Self::tuple`] at fixed s, including the κ-dependence of the column scale
    /// factors (λ = 2κ·d ln(scale)/dκ: 0 for J, Y; −z₁ for I; +z_ε for K).
    fn dtuple_dkappa(&self, f: usize, kappa: f64, eps: f64) -> [f64; 4] {
        let s = self.s;
        let z = self.z;
        let zn = &self.zn[f];
        let lambda = match f {
            I => -2.0 * kappa.sqrt(),
            K => 2.0 * (kappa * eps).sqrt(),
            _ => 0.0,
        };
        let zd = |n: usize| SIGMA_D[f] * z * zn[n - 1] - n as f64 * zn[n];
        let sk = kappa.sqrt();
        [
            (lambda * zn[2] + zd(2)) / (2.0 * kappa * s),
            SIGMA1[f] * (lambda * zn[3] + zn[3] + zd(3)) / (2.0 * sk * s * s.sqrt()),
            0.5 * s * s * (lambda * zn[4] + 2.0 * zn[4] + zd(4)),
            SIGMA3[f] * s * s.sqrt() * 0.5 * sk * (lambda * zn[3] + 3.0 * zn[3] + zd(3)),
        ]
    }
}

/// The 4×4 boundary matrix: rows V(1), V'(1) and the two vanishing values at ε; columns J, Y,
/// I, K (scaled).
fn boundary_matrix(condition: TipCondition, eps: f64, kappa: f64) -> [[f64; 4]; 4] {
    let base = FamilyValues::new(kappa, eps, 1.0);
    let tip = FamilyValues::new(kappa, eps, eps);
    let [a, b] = condition.vanishing();
    let mut m = [[0.0; 4]; 4];
    for f in 0..4 {
        let tb = base.tuple(f, kappa);
        let te = tip.tuple(f, kappa);
        m[0][f] = tb[0];
        m[1][f] = tb[1];
        m[2][f] = te[a];
        m[3][f] = te[b];
    }
    m
}

/// Divides rows, then columns, by their largest magnitude; returns the column factors applied.
fn equilibrate(m: &mut [[f64; 4]; 4]) -> [f64; 4] {
    for row in m.iter_mut() {
        let big = row.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        if big > 0.0 {
            row.iter_mut().for_each(|x| *x /= big);
        }
    }
    let mut col_scale = [1.0; 4];
    for (c, scale) in col_scale.iter_mut().enumerate() {
        let big = (0..4).fold(0.0f64, |a, r| a.max(m[r][c].abs()));
        if big > 0.0 {
            *scale = 1.0 / big;
            (0..4).for_each(|r| m[r][c] /= big);
        }
    }
    col_scale
}

/// Determinant by LU with partial pivoting.
fn det4(mut m: [[f64; 4]; 4]) -> f64 {
    let mut det = 1.0;
    for c in 0..4 {
        let p = (c..4)
            .max_by(|&a, &b| m[a][c].abs().total_cmp(&m[b][c].abs()))
            .unwrap_or(c);
        if m[p][c] == 0.0 {
            return 0.0;
        }
        if p != c {
            m.swap(p, c);
            det = -det;
        }
        det *= m[c][c];
        for r in c + 1..4 {
            let f = m[r][c] / m[c][c];
            for k in c..4 {
                m[r][k] -= f * m[c][k];
            }
        }
    }
    det
}

/// The scaled boundary determinant; its zeros in κ > 0 are the eigenvalues. The sign is that of
/// the unscaled determinant of the scaled Bessel columns.
pub fn boundary_determinant(condition: TipCondition, eps: f64, kappa: f64) -> f64 {
    let mut m = boundary_matrix(condition, eps, kappa);
    equilibrate(&mut m);
    det4(m)
}

/// A null vector of a (numerically) rank-3 matrix, by elimination with complete pivoting.
fn null_vector(mut m: [[f64; 4]; 4]) -> [f64; 4] {
    let mut perm = [0usize, 1, 2, 3]; // column permutation
    for c in 0..3 {
        // complete pivot in the trailing block
        let (mut pr, mut pc, mut big) = (c, c, -1.0);
        for (r, row) in m.iter().enumerate().skip(c) {
            for (k, x) in row.iter().enumerate().skip(c) {
                if x.abs() > big {
                    big = x.abs();
                    pr = r;
                    pc = k;
                }
            }
        }
        m.swap(pr, c);
        if pc != c {
            for row in m.iter_mut() {
                row.swap(pc, c);
            }
            perm.swap(pc, c);
        }
        for r in c + 1..4 {
            let f = m[r][c] / m[c][c];
            for k in c..4 {
                m[r][k] -= f * m[c][k];
            }
        }
    }
    // Upper-triangular 3×3 block times y[0..3] = −column 3 · y3, with y3 = 1.
    let mut y = [0.0; 4];
    y[3] = 1.0;
    for r in (0..3).rev() {
        let mut acc = -m[r][3];
        for k in r + 1..3 {
            acc -= m[r][k] * y[k];
        }
        y[r] = acc / m[r][r];
    }
    let mut out = [0.0; 4];
    for (pos, &col) in perm.iter().enumerate() {
        out[col] = y[pos];
    }
    out
}

/// Brent's method for a root of `f` in `[a, b]` with `f(a)·f(b) ≤ 0`.
pub(crate) fn brent(
    mut f: impl FnMut(f64) -> f64,
    mut a: f64,
    mut b: f64,
    mut fa: f64,
    mut fb: f64,
) -> f64 {
    if fa == 0.0 {
        return a;
    }
    if fb == 0.0 {
        return b;
    }
    let (mut c, mut fc) = (a, fa);
    let mut d = b - a;
    let mut e = d;
    for _ in 0..200 {
        if (fb > 0.0) == (fc > 0.0) {
            c = a;
            fc = fa;
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        let tol = 2.0 * f64::EPSILON * b.abs() + 1e-300;
        let m = 0.5 * (c - b);
        if m.abs() <= tol || fb == 0.0 {
            return b;
        }
        if e.abs() >= tol && fa.abs() > fb.abs() {
            let s = fb / fa;
            let (mut p, mut q);
            if a == c {
                p = 2.0 * m * s;
                q = 1.0 - s;
            } else {
                let qa = fa / fc;
                let r = fb / fc;
                p = s * (2.0 * m * qa * (qa - r) - (b - a) * (r - 1.0));
                q = (qa - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if p > 0.0 {
                q = -q;
            } else {
                p = -p;
            }
            if 2.0 * p < (3.0 * m * q - (tol * q).abs()).min((e * q).abs()) {
                e = d;
                d = p / q;
            } else {
                d = m;
                e = m;
            }
        } else {
            d = m;
            e = m;
        }
        a = b;
        fa = fb;
        b += if d.abs() > tol { d } else { tol.copysign(m) };
        fb = f(b);
    }
    b
}

/// Asymptotic spacing of consecutive roots in x = √κ: the argument range z₁ − z_ε = 2x(1 − √ε)
/// advances by about π per mode.
pub(crate) fn root_spacing(eps: f64) -> f64 {
    std::f64::consts::PI / (2.0 * (1.0 - eps.sqrt()))
}

impl ExactMode {
    /// Builds the normalized mode at an eigenvalue `kappa` (a root of
    /// [`boundary_determinant`]).
    pub fn at_root(condition: TipCondition, eps: f64, kappa: f64) -> Self {
        let mut m = boundary_matrix(condition, eps, kappa);
        let col_scale = equilibrate(&mut m);
        let y = null_vector(m);
        let mut coeffs = [0.0; 4];
        for f in 0..4 {
            coeffs[f] = y[f] * col_scale[f];
        }
        let mut mode = Self {
            condition,
            eps,
            kappa,
            coeffs,
        };
        let norm = mode.norm_squared_exact();
        let base = mode.tuple(1.0);
        let sign = if base.m < 0.0 { -1.0 } else { 1.0 };
        let scale = sign / norm.sqrt();
        mode.coeffs.iter_mut().for_each(|c| *c *= scale);
        mode
    }

    /// Finds the eigenvalue in `[kappa_lo, kappa_hi]` (which must bracket exactly one) and
    /// builds its mode.
    pub fn in_bracket(
        condition: TipCondition,
        eps: f64,
        kappa_lo: f64,
        kappa_hi: f64,
    ) -> Option<Self> {
        let f = |x: f64| boundary_determinant(condition, eps, x * x);
        let (xa, xb) = (kappa_lo.sqrt(), kappa_hi.sqrt());
        let (fa, fb) = (f(xa), f(xb));
        if (fa > 0.0) == (fb > 0.0) && fa != 0.0 && fb != 0.0 {
            return None;
        }
        let x = brent(f, xa, xb, fa, fb);
        Some(Self::at_root(condition, eps, x * x))
    }

    /// `[V, V', s⁴V'', (s⁴V'')']` at `s ∈ [ε, 1]`.
    pub fn tuple(&self, s: f64) -> ShapeTuple {
        let fv = FamilyValues::new(self.kappa, self.eps, s);
        let mut out = [0.0; 4];
        for f in 0..4 {
            let t = fv.tuple(f, self.kappa);
            for (o, x) in out.iter_mut().zip(t) {
                *o += self.coeffs[f] * x;
            }
        }
        ShapeTuple::from_array(out)
    }

    /// The mode's coefficient family evaluated at another eigenvalue parameter: the tuple of
    /// `B(s; κ) = Σ c_f F_f(s; κ)` and its κ-derivative at fixed s. `B(·; κ)` solves the mode
    /// equation for parameter κ (not the boundary conditions unless κ is this mode's); used to
    /// evaluate overlap integrals between nearly degenerate modes exactly.
    pub fn family_tuple(&self, s: f64, kappa: f64) -> (ShapeTuple, ShapeTuple) {
        let fv = FamilyValues::new(kappa, self.eps, s);
        let mut t = [0.0; 4];
        let mut dt = [0.0; 4];
        for f in 0..4 {
            let a = fv.tuple(f, kappa);
            let d = fv.dtuple_dkappa(f, kappa, self.eps);
            for q in 0..4 {
                t[q] += self.coeffs[f] * a[q];
                dt[q] += self.coeffs[f] * d[q];
            }
        }
        (ShapeTuple::from_array(t), ShapeTuple::from_array(dt))
    }

    /// The shape sampled on `points ≥ 2` nodes from ε to 1, uniform in x = √s (where the
    /// oscillation is uniform): s, V, V', V'' and (s⁴V'')' at each node.
    pub fn sample(&self, points: usize) -> SampledShape {
        let points = points.max(2);
        let (a, mut out) = (self.eps.sqrt(), SampledShape::default());
        for k in 0..points {
            let x = a + (1.0 - a) * k as f64 / (points - 1) as f64;
            let s = if k + 1 == points {
                1.0
            } else {
                (x * x).max(self.eps)
            };
            let t = self.tuple(s);
            out.s.push(s);
            out.v.push(t.v);
            out.dv.push(t.dv);
            out.d2v.push(t.d2v(s));
            out.shear.push(t.w);
        }
        out
    }

    /// `V(s)`.
    pub fn value(&self, s: f64) -> f64 {
        self.tuple(s).v
    }

    /// `V''(1)`, the mode's base curvature.
    pub fn base_curvature(&self) -> f64 {
        self.tuple(1.0).m
    }

    /// ∫_ε¹ s²V² ds of the current coefficients by the κ-derivative of the concomitant.
    fn norm_squared_exact(&self) -> f64 {
        let (k, e) = (self.kappa, self.eps);
        let mut total = 0.0;
        for (s, sign) in [(1.0, 1.0), (e, -1.0)] {
            let fv = FamilyValues::new(k, e, s);
            let mut a = [0.0; 4];
            let mut db = [0.0; 4];
            for f in 0..4 {
                let t = fv.tuple(f, k);
                let dt = fv.dtuple_dkappa(f, k, e);
                for q in 0..4 {
                    a[q] += self.coeffs[f] * t[q];
                    db[q] += self.coeffs[f] * dt[q];
                }
            }
            // ∂C(A, B) = A·∂W_B − A'·∂M_B + M_A·∂B' − W_A·∂B
            let dc = a[0] * db[3] - a[1] * db[2] + a[2] * db[1] - a[3] * db[0];
            total += sign * dc;
        }
        total / (2.0 * k)
    }

    /// The scaled coefficients (J₂, Y₂, e^{-z₁}I₂, e^{z_ε}K₂); for diagnostics and tests.
    pub fn coefficients(&self) -> [f64; 4] {
        self.coeffs
    }
}

/// A mode shape on a grid (see [`ExactMode::sample`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SampledShape {
    /// Nodes s, ascending from ε to 1.
    pub s: Vec<f64>,
    /// V(s).
    pub v: Vec<f64>,
    /// V'(s).
    pub dv: Vec<f64>,
    /// V''(s); `d2v.last()` is the exact base curvature V''(1).
    pub d2v: Vec<f64>,
    /// (s⁴V'')'(s), the reduced shear force.
    pub shear: Vec<f64>,
}

/// The first `n` exact modes for one condition and ε.
#[derive(Debug, Clone, PartialEq)]
pub struct ExactModes {
    /// Tip condition.
    pub condition: TipCondition,
    /// Contact position ε.
    pub eps: f64,
    /// Modes by ascending κ.
    pub modes: Vec<ExactMode>,
}

impl ExactModes {
    /// Computes the first `n` modes (1 ≤ n ≤ 64) at `0 < ε < 1`.
    pub fn solve(condition: TipCondition, eps: f64, n: usize) -> Result<Self, ModeError> {
        check_args(eps, n)?;
        let kappas = scan_roots(condition, eps, n)?;
        Ok(Self {
            condition,
            eps,
            modes: kappas
                .into_iter()
                .map(|k| ExactMode::at_root(condition, eps, k))
                .collect(),
        })
    }

    /// Eigenvalues κ_i.
    pub fn kappas(&self) -> Vec<f64> {
        self.modes.iter().map(|m| m.kappa).collect()
    }
}

/// Scans x = √κ upward from x = 1 in steps of 1/16 of the asymptotic root spacing and refines
/// every sign change; returns the first `n` eigenvalues κ.
pub fn scan_roots(condition: TipCondition, eps: f64, n: usize) -> Result<Vec<f64>, ModeError> {
    check_args(eps, n)?;
    let spacing = root_spacing(eps);
    let step = (spacing / 16.0).min(0.25);
    let x_max = 2.0 + spacing * (2 * n + 8) as f64;
    let f = |x: f64| boundary_determinant(condition, eps, x * x);
    let mut roots = Vec::with_capacity(n);
    let mut x = 1.0;
    let mut fx = f(x);
    while roots.len() < n && x < x_max {
        let xn = x + step;
        let fxn = f(xn);
        if fxn == 0.0 || (fx > 0.0) != (fxn > 0.0) {
            let r = brent(f, x, xn, fx, fxn);
            roots.push(r * r);
        }
        x = xn;
        fx = fxn;
    }
    if roots.len() < n {
        return Err(ModeError::RootsNotFound {
            condition,
            eps,
            found: roots.len(),
            wanted: n,
            kappa_max: x_max * x_max,
        });
    }
    Ok(roots)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::quadrature::CompositeRule;

    /// ∫ f over [ε, 1] with panels uniform in x = √s (uniform in the Bessel argument).
    fn integrate(eps: f64, kappa: f64, f: impl Fn(f64) -> f64) -> f64 {
        let a = eps.sqrt();
        let panels = 8 + (2.0 * kappa.sqrt() * (1.0 - a) / 1.5) as usize;
        let rule = CompositeRule::new(a, 1.0, panels, 16);
        rule.integrate(|x| 2.0 * x * f(x * x))
    }

    #[test]
    fn complete_cone_free_eigenvalues() {
        // Classical clamped–free cone (ε → 0): 8.71926, 21.1457, 38.4538.
        let m = ExactModes::solve(TipCondition::Free, 1e-7, 3).unwrap();
        let k = m.kappas();
        for (got, want) in k.iter().zip([8.71926, 21.1457, 38.4538]) {
            assert!((got / want - 1.0).abs() < 2e-6, "{got} vs {want}");
        }
    }

    #[test]
    fn exact_normalization_matches_quadrature() {
        for cond in TipCondition::ALL {
            for eps in [0.01, 0.1, 0.3, 0.7] {
                let modes = ExactModes::solve(cond, eps, 12).unwrap();
                for m in &modes.modes {
                    let n = integrate(eps, m.kappa, |s| s * s * m.value(s).powi(2));
                    assert!(
                        (n - 1.0).abs() < 1e-11,
                        "{cond} ε={eps} κ={}: ∫s²V² = {n}",
                        m.kappa
                    );
                    assert!(m.base_curvature() > 0.0);
                }
            }
        }
    }

    #[test]
    fn sampled_shape_spans_the_domain() {
        let m = ExactModes::solve(TipCondition::Pinned, 0.2, 3).unwrap();
        let g = m.modes[2].sample(200);
        assert_eq!((g.s[0], *g.s.last().unwrap()), (0.2, 1.0));
        assert!(
            g.v[0].abs() < 1e-12
                && g.d2v[0].abs() < 1e-9 * g.d2v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
        );
        assert_eq!(*g.d2v.last().unwrap(), m.modes[2].base_curvature());
        // Trapezoidal V' integrates back to V.
        let mut v = g.v[0];
        for k in 1..g.s.len() {
            v += 0.5 * (g.dv[k] + g.dv[k - 1]) * (g.s[k] - g.s[k - 1]);
        }
        assert!(v.abs() < 1e-3);
    }

    #[test]
    fn boundary_conditions_hold() {
        for cond in TipCondition::ALL {
            let modes = ExactModes::solve(cond, 0.15, 64).unwrap();
            for m in &modes.modes {
                let base = m.tuple(1.0);
                let tip = m.tuple(0.15).as_array();
                let scale = base.m.abs() + base.w.abs();
                assert!(
                    base.v.abs() < 1e-12 * scale && base.dv.abs() < 1e-12 * scale,
                    "{cond} base BC κ={}",
                    m.kappa
                );
                let tscale = tip.iter().fold(0.0f64, |a, x| a.max(x.abs()));
                for q in cond.vanishing() {
                    assert!(
                        tip[q].abs() < 1e-10 * tscale,
                        "{cond} tip BC {q} κ={}: {:?}",
                        m.kappa,
                        tip
                    );
                }
            }
        }
    }
}
