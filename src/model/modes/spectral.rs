//! An independent method for the eigenvalues: a Legendre–Galerkin (Rayleigh–Ritz)
//! discretization of the weak form `∫s⁴V''W'' = κ²∫s²VW`, solved with `faer`.
//!
//! The variable is x = √s, in which the Bessel argument z = 2√κ·x is linear and the solutions
//! are far smoother near the apex than in s. With s = x²:
//! `∫s⁴V''W'' ds = ⅛∫x³(xV_xx − V_x)(xW_xx − W_x) dx` and `∫s²VW ds = 2∫x⁵VW dx`.
//! Trial functions are `g(t)·P_n(t)` on t ∈ [−1, 1] (x = a + (1−a)(1+t)/2, a = √ε) with
//! `g = (1−t)²` for the clamped base, times `(1+t)` for a pinned and `(1+t)²` for a clamped tip:
//! the essential conditions are built in, the natural ones (V'' = 0, (s⁴V'')' = 0) come out of
//! the weak form. Both matrices are assembled exactly by Gauss–Legendre quadrature (polynomial
//! integrands). The generalized problem `K c = κ² M c` is reduced through the Cholesky factor of
//! the (diagonally scaled) stiffness, `L⁻¹ M L⁻ᵀ y = κ⁻² y`, so that the lowest κ — the largest
//! eigenvalues of that symmetric matrix — carry full relative precision.

use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Mat, Par, Side};

use super::{check_args, ModeError, TipCondition};
use crate::model::quadrature::gauss_legendre;

/// Eigenvalues κ₁ < κ₂ < … of the first `n` modes at ε, from a Galerkin basis of `degree`
/// polynomials (`degree` ≥ `n` + 8; accuracy grows geometrically with it).
pub fn spectral_eigenvalues(
    condition: TipCondition,
    eps: f64,
    n: usize,
    degree: usize,
) -> Result<Vec<f64>, ModeError> {
    check_args(eps, n)?;
    if degree < n + 8 {
        return Err(ModeError::Spectral(format!(
            "degree {degree} is too small for {n} modes (needs ≥ n + 8)"
        )));
    }
    let a = eps.sqrt();
    let c = 0.5 * (1.0 - a); // dx/dt
    let (nodes, weights) = gauss_legendre(degree + 12);
    let mut stiff = Mat::<f64>::zeros(degree, degree);
    let mut mass = Mat::<f64>::zeros(degree, degree);
    let mut phi = vec![0.0; degree];
    let mut bend = vec![0.0; degree];
    for (&t, &w) in nodes.iter().zip(&weights) {
        let x = a + c * (1.0 + t);
        let (g, g1, g2) = envelope(condition, t);
        // Legendre P_n, P_n', P_n'' by P_{n+1} = ((2n+1)tP_n − nP_{n−1})/(n+1) and
        // P'_{n+1} = P'_{n−1} + (2n+1)P_n, P''_{n+1} = P''_{n−1} + (2n+1)P'_n.
        let (mut p0, mut p1) = (1.0, t);
        let (mut d0, mut d1) = (0.0, 1.0);
        let (mut e0, mut e1) = (0.0, 0.0);
        for (k, (ph, be)) in phi.iter_mut().zip(bend.iter_mut()).enumerate() {
            let (p, dp, ddp) = if k == 0 { (p0, d0, e0) } else { (p1, d1, e1) };
            let f = g * p;
            let ft = g1 * p + g * dp;
            let ftt = g2 * p + 2.0 * g1 * dp + g * ddp;
            let fx = ft / c;
            let fxx = ftt / (c * c);
            *ph = f;
            *be = x * fxx - fx;
            if k >= 1 {
                let kf = k as f64;
                let p2 = ((2.0 * kf + 1.0) * t * p1 - kf * p0) / (kf + 1.0);
                let d2 = d0 + (2.0 * kf + 1.0) * p1;
                let e2 = e0 + (2.0 * kf + 1.0) * d1;
                p0 = p1;
                p1 = p2;
                d0 = d1;
                d1 = d2;
                e0 = e1;
                e1 = e2;
            }
        }
        let wk = w * c * 0.125 * x * x * x;
        let wm = w * c * 2.0 * x.powi(5);
        for i in 0..degree {
            for j in 0..=i {
                stiff[(i, j)] += wk * bend[i] * bend[j];
                mass[(i, j)] += wm * phi[i] * phi[j];
            }
        }
    }
    for i in 0..degree {
        for j in 0..i {
            stiff[(j, i)] = stiff[(i, j)];
            mass[(j, i)] = mass[(i, j)];
        }
    }
    // Jacobi scaling of the stiffness.
    let d: Vec<f64> = (0..degree).map(|i| 1.0 / stiff[(i, i)].sqrt()).collect();
    for i in 0..degree {
        for j in 0..degree {
            stiff[(i, j)] *= d[i] * d[j];
            mass[(i, j)] *= d[i] * d[j];
        }
    }
    let llt = stiff
        .llt(Side::Lower)
        .map_err(|e| ModeError::Spectral(format!("stiffness not positive definite: {e:?}")))?;
    let l = llt.L();
    // B = L⁻¹ M L⁻ᵀ: solve L X = M, then L Bᵀ = Xᵀ.
    let mut x = mass.clone();
    solve_lower_triangular_in_place(l, x.as_mut(), Par::Seq);
    let mut b = x.transpose().to_owned();
    solve_lower_triangular_in_place(l, b.as_mut(), Par::Seq);
    let mu = b
        .self_adjoint_eigenvalues(Side::Lower)
        .map_err(|e| ModeError::Spectral(format!("eigensolver failed: {e:?}")))?;
    // Largest μ = 1/κ² first.
    let mut kappas: Vec<f64> = mu.iter().rev().take(n).map(|&m| 1.0 / m.sqrt()).collect();
    kappas.sort_by(f64::total_cmp);
    Ok(kappas)
}

/// `g, g', g''` of the envelope that builds the essential conditions into the trial space.
fn envelope(condition: TipCondition, t: f64) -> (f64, f64, f64) {
    let u = 1.0 - t; // clamped base at t = 1: (1−t)²
    let v = 1.0 + t;
    match condition {
        TipCondition::Free => (u * u, -2.0 * u, 2.0),
        // (1−t)²(1+t)
        TipCondition::Pinned => (u * u * v, -2.0 * u * v + u * u, 2.0 * v - 4.0 * u),
        // (1−t)²(1+t)²
        TipCondition::Clamped => {
            let g = u * u * v * v;
            let g1 = -2.0 * u * v * v + 2.0 * u * u * v;
            let g2 = 2.0 * v * v - 8.0 * u * v + 2.0 * u * u;
            (g, g1, g2)
        }
    }
}
