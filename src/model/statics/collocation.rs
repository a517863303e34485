//! An independent solver of the large-deflection statics: Chebyshev–Gauss–Lobatto collocation
//! of the equilibrium ODE on [0, σ_c] (σ = σ_c·τ), all node values, the force and σ_c solved
//! together by Newton's method with a dense `faer` LU. Shares only the contact conditions with
//! the shooting solver; the rest shape comes from the closed-form parabola
//! ([`super::shooting::rest_parabola`]) instead of its ODE. Used by the tests.

use faer::prelude::*;
use faer::Mat;

use super::shooting::rest_parabola;
use super::{contact_residuals, Clamp, ContactSpec, StaticsError, Unknowns, WhiskerPoint};

/// Result of a collocation solve.
#[derive(Debug, Clone, PartialEq)]
pub struct CollocationSolution {
    /// Unknowns (m₀ is the moment at the first node).
    pub x: Unknowns,
    /// Node positions σ_j.
    pub sigma: Vec<f64>,
    /// (x, y, ψ, m) at the nodes.
    pub state: Vec<[f64; 4]>,
}

/// Chebyshev–Gauss–Lobatto nodes on [0, 1] (ascending) and the differentiation matrix.
fn cgl(n: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    // x_j = cos(jπ/n) on [−1, 1] descending; map τ = (1 − x)/2 ascending.
    let x: Vec<f64> = (0..=n)
        .map(|j| (std::f64::consts::PI * j as f64 / n as f64).cos())
        .collect();
    let c = |j: usize| if j == 0 || j == n { 2.0 } else { 1.0 };
    let mut d = vec![vec![0.0; n + 1]; n + 1];
    for i in 0..=n {
        for j in 0..=n {
            if i != j {
                let sign = if (i + j) % 2 == 0 { 1.0 } else { -1.0 };
                d[i][j] = c(i) / c(j) * sign / (x[i] - x[j]);
            }
        }
        // Negative-sum trick for the diagonal.
        d[i][i] = -(0..=n).filter(|&j| j != i).map(|j| d[i][j]).sum::<f64>();
    }
    // d/dτ = −2 d/dx.
    let tau: Vec<f64> = x.iter().map(|&xi| 0.5 * (1.0 - xi)).collect();
    let dt: Vec<Vec<f64>> = d
        .iter()
        .map(|row| row.iter().map(|v| -2.0 * v).collect())
        .collect();
    (tau, dt)
}

/// Rest curvature c_int(σ) = 2A cos³φ(σ) and its σ-derivative, from the closed-form parabola.
fn rest_curvature(a: f64, sigma: f64) -> (f64, f64) {
    if a == 0.0 {
        return (0.0, 0.0);
    }
    let (phi, _) = rest_parabola(a, sigma);
    let c = phi.cos();
    let k = 2.0 * a * c * c * c;
    (k, -6.0 * a * c * c * phi.sin() * k)
}

/// Solves with `n` collocation intervals starting from the shooting-like guess `start` (whose
/// profile is obtained by integrating the rest shape bent by `start`'s force and moment).
pub fn solve_collocation(
    clamp: &Clamp,
    spec: &ContactSpec,
    start: Unknowns,
    n: usize,
) -> Result<CollocationSolution, StaticsError> {
    let interior = spec.at == WhiskerPoint::Interior;
    let (tau, d) = cgl(n);
    let nn = n + 1;
    // Unknown layout: [z_j (4 each) for j = 0..=n] + F_x, F_y + [σ_c].
    let nz = 4 * nn;
    let nu = nz + 2 + interior as usize;
    let mut u = vec![0.0; nu];
    let sigma0 = if interior {
        start.sigma
    } else {
        clamp.sigma_tip
    };
    // Initial profile: integrate the guess with the adaptive shooting integrator at the nodes.
    {
        use super::shooting::{integrate_adaptive, Shot};
        for (j, &t) in tau.iter().enumerate() {
            let sig = sigma0 * t;
            let st = if sig <= 0.0 {
                [clamp.base[0], clamp.base[1], clamp.angle, start.m0]
            } else {
                integrate_adaptive(
                    &Shot {
                        base: clamp.base,
                        angle: clamp.angle,
                        curvature: clamp.curvature,
                        m0: start.m0,
                        force: start.force,
                        sigma_end: sig,
                    },
                    1e-12,
                )
                .y
            };
            u[4 * j..4 * j + 4].copy_from_slice(&st);
        }
    }
    u[nz] = start.force[0];
    u[nz + 1] = start.force[1];
    if interior {
        u[nz + 2] = sigma0;
    }
    for _iter in 0..60 {
        let sig_c = if interior { u[nz + 2] } else { clamp.sigma_tip };
        let (fx, fy) = (u[nz], u[nz + 1]);
        let mut res = vec![0.0; nu];
        let mut jac = Mat::<f64>::zeros(nu, nu);
        let mut row = 0;
        // Base conditions x, y, ψ.
        for c in 0..3 {
            res[row] = u[c] - [clamp.base[0], clamp.base[1], clamp.angle][c];
            jac[(row, c)] = 1.0;
            row += 1;
        }
        // Collocation at nodes 1..=n: (1/σ_c)·Σ_k D_jk z_k − f(σ_j, z_j) = 0.
        for j in 1..nn {
            let sig = sig_c * tau[j];
            let s = 1.0 - sig;
            let s4 = s * s * s * s;
            let z = &u[4 * j..4 * j + 4];
            let (sp, cp) = z[2].sin_cos();
            let (cint, dcint) = rest_curvature(clamp.curvature, sig);
            let f = [cp, sp, cint + z[3] / s4, fx * sp - fy * cp];
            for c in 0..4 {
                let mut deriv = 0.0;
                for k in 0..nn {
                    deriv += d[j][k] * u[4 * k + c];
                    jac[(row + c, 4 * k + c)] += d[j][k] / sig_c;
                }
                res[row + c] = deriv / sig_c - f[c];
                if interior {
                    // ∂/∂σ_c of (1/σ_c)·Dz − f(σ_c τ_j, z_j)
                    let df_dsig = match c {
                        2 => dcint + 4.0 * z[3] / (s4 * s),
                        _ => 0.0,
                    };
                    jac[(row + c, nz + 2)] += -deriv / (sig_c * sig_c) - df_dsig * tau[j];
                }
            }
            // −∂f/∂z
            jac[(row, 4 * j + 2)] -= -sp;
            jac[(row + 1, 4 * j + 2)] -= cp;
            jac[(row + 2, 4 * j + 3)] -= 1.0 / s4;
            jac[(row + 3, 4 * j + 2)] -= fx * cp + fy * sp;
            jac[(row + 3, nz)] -= sp;
            jac[(row + 3, nz + 1)] -= -cp;
            row += 4;
        }
        // Contact conditions at the last node.
        let end = [u[4 * n], u[4 * n + 1], u[4 * n + 2], u[4 * n + 3]];
        let x = Unknowns {
            m0: u[3],
            force: [fx, fy],
            sigma: sig_c,
        };
        let cr = contact_residuals(spec, clamp, &x, &end);
        for i in 0..cr.dim {
            res[row] = cr.r[i];
            for c in 0..4 {
                jac[(row, 4 * n + c)] += cr.dr_dy[i][c];
            }
            jac[(row, nz)] += cr.dr_df[i][0];
            jac[(row, nz + 1)] += cr.dr_df[i][1];
            if interior {
                jac[(row, nz + 2)] += cr.dr_dsigma[i];
            }
            row += 1;
        }
        debug_assert_eq!(row, nu);
        let rhs = Mat::<f64>::from_fn(nu, 1, |i, _| -res[i]);
        let lu = jac.partial_piv_lu();
        let step = lu.solve(&rhs);
        let mut big: f64 = 0.0;
        for i in 0..nu {
            let dx = step[(i, 0)];
            if !dx.is_finite() {
                return Err(StaticsError::Singular {
                    contact: *spec,
                    at: x,
                });
            }
            u[i] += dx;
            big = big.max(dx.abs() / (1.0 + u[i].abs()));
        }
        if big < 1e-14 {
            let sig_c = if interior { u[nz + 2] } else { clamp.sigma_tip };
            return Ok(CollocationSolution {
                x: Unknowns {
                    m0: u[3],
                    force: [u[nz], u[nz + 1]],
                    sigma: sig_c,
                },
                sigma: tau.iter().map(|t| t * sig_c).collect(),
                state: (0..nn)
                    .map(|j| [u[4 * j], u[4 * j + 1], u[4 * j + 2], u[4 * j + 3]])
                    .collect(),
            });
        }
    }
    Err(StaticsError::NoConvergence {
        contact: *spec,
        clamp: *clamp,
        start,
        residual: f64::NAN,
        iterations: 60,
    })
}
