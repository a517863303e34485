//! Quasi-static frictional equilibrium of the whisker against one obstacle (eqs 1, 25–29 with
//! intrinsic curvature, Methods), and its small-angle limit (eqs 30, 43, 45).
//!
//! Reduced units: lengths in L, the force `F̃ = F·L²/(E·I_base)` = 4F/(πα⁴EL²) of eq 1, the
//! moment `m = s⁴(ψ' − c_int)`. The whisker is integrated from its clamped base (position,
//! angle) to the contact, where the moment vanishes; beyond the contact it is unloaded and keeps
//! its rest curvature. What the contact imposes depends on the surface touched:
//!
//! | surface | whisker point | conditions | modes |
//! |---|---|---|---|
//! | point (obstacle corner, thin bar) | free σ_c | r(σ_c) = P | pinned |
//! | line (face, wall) | free σ_c | on the line, tangent to it | clamped |
//! | circle (pole) | free σ_c | on the circle, tangent to it | pinned |
//! | line or circle | the tip | on the surface | pinned (ε = s_tip) |
//!
//! plus `m(σ_c) = 0` and a friction law. Friction leans the force by φ = atan μ against the
//! direction the whisker's material slides over the surface (read from the motion: the sign of
//! the slip rate), `T = −sgn(q̇_s)·μN`; while the tangential force needed stays inside the cone
//! the contact sticks (no relative sliding: the slip coordinate q_s keeps its value).
//! Newton's method on the shooting residuals ([`solve`]) with analytic sensitivities; the
//! tangent of the solution path ([`Solution::rates`]) gives every rate (dκ/dt, dε/dt, slip rate)
//! without finite differences. An independent collocation solver ([`collocation`]) checks it.

// Solve errors carry the full state that caused them by value: they are rare, and boxing would
// allocate on the physics thread.
#![allow(clippy::result_large_err)]

pub mod collocation;
pub mod shooting;
pub mod small_angle;

use shooting::{integrate_adaptive, integrate_fixed, EndState, Shot};
use thiserror::Error;

/// Steps of the run-time integrator (geometric in s). κ is within 3e-7 of the reference at 36
/// (9.4e-8 at 48, 13 % more instructions against a wall; BENCHMARKS.md, sixth session).
pub const RUNTIME_STEPS: usize = 36;

/// How far past the tip (in σ) an interior contact may lie and still count as on the whisker:
/// at a rolling → sliding switch at the tip both hypotheses meet there, and rounding puts the
/// solution on either side.
pub const TIP_SLACK: f64 = 1e-9;

/// The obstacle surface element in contact (reduced coordinates, obstacle frame at the instant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Surface {
    /// A corner of an obstacle or a thin bar.
    Point {
        /// Position.
        p: [f64; 2],
    },
    /// A face or a wall: points `p + λd`, outward unit normal `n` (the force on the whisker
    /// pushes along n).
    Line {
        /// A point on the line.
        p: [f64; 2],
        /// Unit direction.
        d: [f64; 2],
        /// Unit outward normal.
        n: [f64; 2],
    },
    /// A pole.
    Circle {
        /// Center.
        c: [f64; 2],
        /// Radius.
        r: f64,
    },
}

/// Which material point of the whisker touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WhiskerPoint {
    /// An interior point σ_c, an unknown (the whisker is tangent to a line or circle, or passes
    /// over a point).
    Interior,
    /// The tip σ_tip.
    Tip,
}

/// Friction state of a contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Friction {
    /// Sliding with slip rate of sign `dir` (±1): `T = −dir·μ·N`.
    Slide {
        /// Sign of the slip rate.
        dir: f64,
    },
    /// No relative sliding: the slip coordinate stays at `anchor` (for circles, `anchor` is the
    /// angle β and `sigma` the material point where sticking began).
    Stick {
        /// Slip coordinate (or circle angle) at the start of sticking.
        anchor: f64,
        /// σ_c at the start of sticking (circles).
        sigma: f64,
    },
}

/// The contact hypothesis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactSpec {
    /// Surface touched.
    pub surface: Surface,
    /// Material point of the whisker.
    pub at: WhiskerPoint,
    /// Friction coefficient μ.
    pub mu: f64,
    /// Friction state.
    pub friction: Friction,
    /// For a point: +1 when the obstacle is on the whisker's left (the protraction side),
    /// −1 otherwise.
    pub side: f64,
    /// For an interior contact on a line, `t_c·d` (±1); on a circle, `e_β·t_c` (±1), with e_β
    /// the circle's counter-clockwise tangent. Fixed for the contact's life.
    pub orient: f64,
}

/// The whisker's clamped base and rest shape, reduced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clamp {
    /// Base position.
    pub base: [f64; 2],
    /// Base tangent angle [rad].
    pub angle: f64,
    /// Reduced intrinsic curvature coefficient A·L (rest shape y = A·x²).
    pub curvature: f64,
    /// Position of the tip in arc length from the base, 1 − s_tip.
    pub sigma_tip: f64,
}

/// Unknowns: base moment m₀, force (F_x, F_y), contact position σ_c (ignored at the tip).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Unknowns {
    /// Base moment m₀ = ψ'(0) − c_int(0).
    pub m0: f64,
    /// Reduced force, world frame.
    pub force: [f64; 2],
    /// Contact position σ_c = 1 − ε.
    pub sigma: f64,
}

/// Time derivatives of the problem's data.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Motion {
    /// Base velocity (reduced per second).
    pub base_velocity: [f64; 2],
    /// Base angular rate [rad/s].
    pub angle_rate: f64,
    /// Obstacle velocity (reduced per second).
    pub surface_velocity: [f64; 2],
}

/// Why a static solve failed; holds the state that caused it.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum StaticsError {
    /// Newton's method did not converge.
    #[error("statics did not converge for {contact:?} with clamp {clamp:?} from {start:?}: residual {residual:.3e} after {iterations} iterations")]
    NoConvergence {
        /// The contact hypothesis.
        contact: ContactSpec,
        /// The base.
        clamp: Clamp,
        /// Initial guess.
        start: Unknowns,
        /// Residual norm at the last iterate evaluated.
        residual: f64,
        /// Iterations made.
        iterations: usize,
    },
    /// The Jacobian is singular (a fold of the solution branch).
    #[error("singular statics Jacobian (a fold) for {contact:?} at {at:?}")]
    Singular {
        /// The contact hypothesis.
        contact: ContactSpec,
        /// Where.
        at: Unknowns,
    },
    /// The contact point left the whisker.
    #[error("contact point σ_c = {sigma} left the whisker (0, {sigma_tip})")]
    OffWhisker {
        /// σ_c reached.
        sigma: f64,
        /// Tip.
        sigma_tip: f64,
    },
}

/// Which integrator evaluates the residuals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Integrator {
    /// RK4 with this many steps geometric in s (run time).
    Fixed(usize),
    /// Dormand–Prince 5(4) with this tolerance (reference).
    Adaptive(f64),
}

/// A converged equilibrium.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    /// The unknowns.
    pub x: Unknowns,
    /// End state at the contact: (x, y, ψ, m).
    pub end: EndState,
    /// Normal force N ≥ 0 pushes the whisker off the surface (reduced).
    pub normal: f64,
    /// Tangential force T along the surface tangent t_o (reduced).
    pub tangential: f64,
    /// Slip coordinate q_s.
    pub slip: f64,
    /// Surface angle β of the contact on a circle (else 0).
    pub beta: f64,
    /// Determinant of the residual Jacobian (its sign change marks a fold).
    pub jac_det: f64,
    /// cos φ of the rest tangent angle at the contact (`end.rest_angle`), which every knot
    /// made from the solution needs: computed once with it (a recalled solution brings it).
    pub rest_cos: f64,
    jac: [[f64; 4]; 4],
    dim: usize,
}

#[inline]
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// Angle wrapped into (−π, π].
pub fn wrap(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut x = a % two_pi;
    if x > std::f64::consts::PI {
        x -= two_pi;
    } else if x <= -std::f64::consts::PI {
        x += two_pi;
    }
    x
}

/// Contact residuals at the end of the whisker and their explicit partial derivatives.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContactResiduals {
    /// Residuals (first `dim` used): geometry, m(σ_c) = 0, friction or stick.
    pub r: [f64; 4],
    /// ∂r/∂(x, y, ψ, m) of the end state.
    pub dr_dy: [[f64; 4]; 4],
    /// ∂r/∂σ_c at fixed end state.
    pub dr_dsigma: [f64; 4],
    /// ∂r/∂(F_x, F_y) at fixed end state.
    pub dr_df: [[f64; 2]; 4],
    /// ∂r/∂(surface translation).
    pub dr_dp: [[f64; 2]; 4],
    /// Normal force N.
    pub normal: f64,
    /// Tangential force T.
    pub tangential: f64,
    /// Slip coordinate q_s.
    pub slip: f64,
    /// Circle angle β of the contact.
    pub beta: f64,
    /// Number of residuals.
    pub dim: usize,
}

/// Residuals and their Jacobian with respect to the unknowns (columns m₀, F_x, F_y, σ_c).
struct Linearized {
    r: [f64; 4],
    j: [[f64; 4]; 4],
    dr_dy: [[f64; 4]; 4],
    dr_dp: [[f64; 2]; 4],
    normal: f64,
    tangential: f64,
    slip: f64,
    beta: f64,
    dim: usize,
}

/// Residuals of the shooting problem with the Jacobian through the integration's
/// sensitivities.
fn residuals(spec: &ContactSpec, clamp: &Clamp, x: &Unknowns, e: &EndState) -> Linearized {
    let c = contact_residuals(spec, clamp, x, &e.y);
    let interior = spec.at == WhiskerPoint::Interior;
    let mut j = [[0.0; 4]; 4];
    for i in 0..c.dim {
        for k in 0..4 {
            for p in 0..3 {
                j[i][p] += c.dr_dy[i][k] * e.sens[k][p];
            }
            if interior {
                j[i][3] += c.dr_dy[i][k] * e.slope[k];
            }
        }
        j[i][1] += c.dr_df[i][0];
        j[i][2] += c.dr_df[i][1];
        if interior {
            j[i][3] += c.dr_dsigma[i];
        }
    }
    Linearized {
        r: c.r,
        j,
        dr_dy: c.dr_dy,
        dr_dp: c.dr_dp,
        normal: c.normal,
        tangential: c.tangential,
        slip: c.slip,
        beta: c.beta,
        dim: c.dim,
    }
}

/// The contact conditions at an end state `y = (x, y, ψ, m)` with force and σ_c from `x`.
pub(crate) fn contact_residuals(
    spec: &ContactSpec,
    clamp: &Clamp,
    x: &Unknowns,
    y: &[f64; 4],
) -> ContactResiduals {
    let (px, py, psi) = (y[0], y[1], y[2]);
    let (sp, cp) = psi.sin_cos();
    let tc = [cp, sp];
    let nc = [-sp, cp];
    let f = x.force;
    let interior = spec.at == WhiskerPoint::Interior;
    let dim = if interior { 4 } else { 3 };
    // Rows: residual index; columns of dr_dy: x, y, ψ, m; plus explicit ∂/∂σ_c and ∂/∂F.
    let mut r = [0.0; 4];
    let mut dy = [[0.0; 4]; 4];
    let mut dsig = [0.0; 4];
    let mut df = [[0.0; 2]; 4];
    let mut dp = [[0.0; 2]; 4];
    let mut row;
    // Surface frame for friction, with ∂/∂ψ of (t_o, n_o) when they follow the whisker.
    let (to, no, dto_dpsi, dno_dpsi, beta);
    match spec.surface {
        Surface::Point { p } => {
            r[0] = px - p[0];
            r[1] = py - p[1];
            dy[0][0] = 1.0;
            dy[1][1] = 1.0;
            dp[0][0] = -1.0;
            dp[1][1] = -1.0;
            row = 2;
            to = tc;
            no = [-spec.side * nc[0], -spec.side * nc[1]];
            dto_dpsi = nc;
            dno_dpsi = [spec.side * tc[0], spec.side * tc[1]]; // d(−side·n)/dψ = side·t
            beta = 0.0;
        }
        Surface::Line { p, d, n } => {
            r[0] = dot([px - p[0], py - p[1]], n);
            dy[0][0] = n[0];
            dy[0][1] = n[1];
            dp[0] = [-n[0], -n[1]];
            row = 1;
            if interior {
                // tangent: t_c·n = 0
                r[1] = dot(tc, n);
                dy[1][2] = dot(nc, n);
                row = 2;
            }
            to = d;
            no = n;
            dto_dpsi = [0.0, 0.0];
            dno_dpsi = [0.0, 0.0];
            beta = 0.0;
        }
        Surface::Circle { c, r: rad } => {
            let q = [px - c[0], py - c[1]];
            let dist = q[0].hypot(q[1]);
            r[0] = dist - rad;
            dy[0][0] = q[0] / dist;
            dy[0][1] = q[1] / dist;
            dp[0] = [-q[0] / dist, -q[1] / dist];
            row = 1;
            if interior {
                r[1] = dot(q, tc);
                dy[1][0] = tc[0];
                dy[1][1] = tc[1];
                dy[1][2] = dot(q, nc);
                dp[1] = [-tc[0], -tc[1]];
                row = 2;
            }
            no = [q[0] / dist, q[1] / dist];
            to = if interior { tc } else { [-no[1], no[0]] };
            dto_dpsi = if interior { nc } else { [0.0, 0.0] };
            dno_dpsi = [0.0, 0.0];
            beta = q[1].atan2(q[0]);
        }
    }
    // m(σ_c) = 0
    r[row] = y[3];
    dy[row][3] = 1.0;
    let m_row = row;
    row += 1;
    let normal = dot(f, no);
    let tangential = dot(f, to);
    // Slip coordinate and its partials.
    let (slip, dslip_dy, dslip_dsig, dslip_dp) = slip_coordinate(spec, clamp, x, y, beta);
    match spec.friction {
        Friction::Slide { dir } => {
            // T + dir·μ·N = 0
            r[row] = tangential + dir * spec.mu * normal;
            let dpsi = dot(f, dto_dpsi) + dir * spec.mu * dot(f, dno_dpsi);
            dy[row][2] = dpsi;
            df[row] = [to[0] + dir * spec.mu * no[0], to[1] + dir * spec.mu * no[1]];
            // n_o for a circle depends on position
            if let Surface::Circle { c, .. } = spec.surface {
                let q = [px - c[0], py - c[1]];
                let dist = q[0].hypot(q[1]);
                // ∂n_o/∂(x,y) = (I − n nᵀ)/dist; ∂t_o (tip case) = rotation of that
                let proj = |k: usize| {
                    let mut v = [0.0; 2];
                    for (i, vi) in v.iter_mut().enumerate() {
                        *vi = ((i == k) as u8 as f64 - no[i] * no[k]) / dist;
                    }
                    v
                };
                for k in 0..2 {
                    let dn = proj(k);
                    let dt = if interior {
                        [0.0, 0.0]
                    } else {
                        [-dn[1], dn[0]]
                    };
                    let g = dot(f, dt) + dir * spec.mu * dot(f, dn);
                    dy[row][k] += g;
                    dp[row][k] -= g;
                }
            }
        }
        Friction::Stick { anchor, .. } => {
            r[row] = slip - anchor;
            dy[row] = dslip_dy;
            dsig[row] = dslip_dsig;
            dp[row] = dslip_dp;
        }
    }
    let _ = m_row;
    ContactResiduals {
        r,
        dr_dy: dy,
        dr_dsigma: dsig,
        dr_df: df,
        dr_dp: dp,
        normal,
        tangential,
        slip,
        beta,
        dim,
    }
}

/// q_s and its partials (∂/∂y, ∂/∂σ_c, ∂/∂surface translation).
fn slip_coordinate(
    spec: &ContactSpec,
    _clamp: &Clamp,
    x: &Unknowns,
    y: &[f64; 4],
    beta: f64,
) -> (f64, [f64; 4], f64, [f64; 2]) {
    let interior = spec.at == WhiskerPoint::Interior;
    match spec.surface {
        Surface::Point { .. } => (-x.sigma, [0.0; 4], -1.0, [0.0; 2]),
        Surface::Line { p, d, .. } => {
            let lambda = dot([y[0] - p[0], y[1] - p[1]], d);
            if interior {
                (
                    lambda - spec.orient * x.sigma,
                    [d[0], d[1], 0.0, 0.0],
                    -spec.orient,
                    [-d[0], -d[1]],
                )
            } else {
                (lambda, [d[0], d[1], 0.0, 0.0], 0.0, [-d[0], -d[1]])
            }
        }
        Surface::Circle { c, r } => {
            // q_s = r·o·wrap(β − β₀) − (σ_c − σ₀) for interior, r·wrap(β − β₀) at the tip, with
            // the anchor (β₀, σ₀) taken from a Stick state (else β₀ = 0, σ₀ = 0).
            let (b0, s0) = match spec.friction {
                Friction::Stick { anchor, sigma } => (anchor, sigma),
                _ => (0.0, 0.0),
            };
            let q = [y[0] - c[0], y[1] - c[1]];
            let d2 = q[0] * q[0] + q[1] * q[1];
            let dbeta = [-q[1] / d2, q[0] / d2];
            let db = wrap(beta - b0);
            let o = if interior { spec.orient } else { 1.0 };
            let value = r * o * db - if interior { x.sigma - s0 } else { 0.0 };
            // With a Stick state the residual compares this with anchor: make anchor 0-based.
            let value = match spec.friction {
                Friction::Stick { anchor, .. } => value + anchor,
                _ => value,
            };
            (
                value,
                [r * o * dbeta[0], r * o * dbeta[1], 0.0, 0.0],
                if interior { -1.0 } else { 0.0 },
                [-r * o * dbeta[0], -r * o * dbeta[1]],
            )
        }
    }
}

fn shoot(clamp: &Clamp, spec: &ContactSpec, x: &Unknowns, integ: Integrator) -> EndState {
    let sigma_end = match spec.at {
        WhiskerPoint::Interior => x.sigma,
        WhiskerPoint::Tip => clamp.sigma_tip,
    };
    let shot = Shot {
        base: clamp.base,
        angle: clamp.angle,
        curvature: clamp.curvature,
        m0: x.m0,
        force: x.force,
        sigma_end,
    };
    match integ {
        Integrator::Fixed(n) => integrate_fixed(&shot, n, |_, _, _| {}),
        Integrator::Adaptive(tol) => integrate_adaptive(&shot, tol),
    }
}

/// Solves `A·x = b` (n ≤ 4) by partial pivoting; `None` if singular. Also returns det(A).
fn solve_small(a: &[[f64; 4]; 4], b: &[f64; 4], n: usize) -> (Option<[f64; 4]>, f64) {
    let mut m = [[0.0; 5]; 4];
    for i in 0..n {
        m[i][..n].copy_from_slice(&a[i][..n]);
        m[i][4] = b[i];
    }
    let mut det = 1.0;
    let scale = (0..n)
        .map(|i| (0..n).map(|k| a[i][k].abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    for c in 0..n {
        let p = (c..n)
            .max_by(|&x, &y| m[x][c].abs().total_cmp(&m[y][c].abs()))
            .unwrap_or(c);
        if m[p][c] == 0.0 || !m[p][c].is_finite() || scale == 0.0 {
            return (None, 0.0);
        }
        if p != c {
            m.swap(p, c);
            det = -det;
        }
        det *= m[c][c];
        for r in c + 1..n {
            let f = m[r][c] / m[c][c];
            for k in c..5 {
                m[r][k] -= f * m[c][k];
            }
        }
    }
    let mut x = [0.0; 4];
    for r in (0..n).rev() {
        let mut acc = m[r][4];
        for k in r + 1..n {
            acc -= m[r][k] * x[k];
        }
        x[r] = acc / m[r][r];
    }
    (Some(x), det)
}

/// Newton iterations a solve may take ([`solve`]); a continuation from a nearby solution
/// needs 1–4, a first contact from the rest shape up to ~20 (σ_c moves at most 0.02 each).
pub const MAX_ITERATIONS: usize = 40;

/// Newton iterations a continuation from a nearby solution may take before the solve counts
/// as failed ([`solve_runtime_continued`]): past the end of a branch it cannot converge, and
/// the caller is bisecting toward that end.
pub const CONTINUATION_ITERATIONS: usize = 12;

/// Newton's method from `start`. Converged when the scaled step falls below 1e-13.
pub fn solve(
    clamp: &Clamp,
    spec: &ContactSpec,
    start: Unknowns,
    integ: Integrator,
) -> Result<Solution, StaticsError> {
    solve_within(clamp, spec, start, integ, MAX_ITERATIONS)
}

/// [`solve`] with at most `max_iter` Newton iterations.
pub fn solve_within(
    clamp: &Clamp,
    spec: &ContactSpec,
    start: Unknowns,
    integ: Integrator,
    max_iter: usize,
) -> Result<Solution, StaticsError> {
    let mut x = start;
    if spec.at == WhiskerPoint::Tip {
        x.sigma = clamp.sigma_tip;
    }
    let mut last_norm = f64::INFINITY;
    // The residual scaled as the convergence test scales it (geometric rows absolutely, load
    // rows relative to the load), at the previous iterate, and whether the step from there was
    // a full Newton step.
    let (mut last_scaled, mut last_full) = (f64::INFINITY, false);
    let mut taken = 0;
    for it in 0..max_iter {
        taken = it + 1;
        if spec.at == WhiskerPoint::Interior
            && !(x.sigma > 0.0 && x.sigma <= clamp.sigma_tip + TIP_SLACK)
        {
            return Err(StaticsError::OffWhisker {
                sigma: x.sigma,
                sigma_tip: clamp.sigma_tip,
            });
        }
        let e = shoot(clamp, spec, &x, integ);
        let lin = residuals(spec, clamp, &x, &e);
        let n = lin.dim;
        let rhs = {
            let mut b = [0.0; 4];
            for i in 0..n {
                b[i] = -lin.r[i];
            }
            b
        };
        let (step, det) = solve_small(&lin.j, &rhs, n);
        let Some(dx) = step else {
            return Err(StaticsError::Singular {
                contact: *spec,
                at: x,
            });
        };
        let norm = (0..n).map(|i| lin.r[i].abs()).fold(0.0, f64::max);
        // Converged when the step is negligible: relative to the load for m₀ and F (whose scale
        // can be anything from 0 at first touch upward), absolute for σ_c.
        let load = x.force[0].hypot(x.force[1]).max(x.m0.abs());
        let load_step = dx[0].abs().max(dx[1].abs()).max(dx[2].abs());
        let sigma_step = if n == 4 { dx[3].abs() } else { 0.0 };
        // Or when the residuals reach the rounding floor: geometric rows (O(1) in units of L)
        // absolutely, the moment and friction rows relative to the load.
        let load_rows = [lin.dim - 2, lin.dim - 1];
        let stick = matches!(spec.friction, Friction::Stick { .. });
        let (mut geo, mut loadr) = (0.0f64, 0.0f64);
        for i in 0..n {
            if i == load_rows[0] || (i == load_rows[1] && !stick) {
                loadr = loadr.max(lin.r[i].abs());
            } else {
                geo = geo.max(lin.r[i].abs());
            }
        }
        let at_floor = it > 0 && geo <= 1e-15 && loadr <= 1e-13 * load;
        // A negligible step only means convergence if the residuals are small as well (a near-
        // singular Jacobian makes steps tiny far from any solution).
        let small_residual = geo <= 1e-10 && loadr <= 1e-8 * load.max(1e-300);
        if (((load_step <= 1e-13 * load || load_step == 0.0) && sigma_step <= 1e-14)
            && small_residual)
            || at_floor
        {
            let finite = x.m0.is_finite()
                && x.force.iter().all(|f| f.is_finite())
                && e.y.iter().all(|v| v.is_finite());
            if !finite || (n == 4 && !(x.sigma > 0.0 && x.sigma <= clamp.sigma_tip + TIP_SLACK)) {
                return Err(StaticsError::OffWhisker {
                    sigma: x.sigma,
                    sigma_tip: clamp.sigma_tip,
                });
            }
            return Ok(Solution {
                x,
                end: e,
                normal: lin.normal,
                tangential: lin.tangential,
                slip: lin.slip,
                beta: lin.beta,
                jac_det: det,
                rest_cos: e.rest_angle.cos(),
                jac: lin.j,
                dim: n,
            });
        }
        // A step this small leaves a quadratic remainder far below the tolerance: take it and
        // update the end state by its linearization instead of integrating once more.
        if matches!(integ, Integrator::Fixed(_)) && small_step(n, &x, &dx, clamp) {
            let mut xn = x;
            xn.m0 += dx[0];
            xn.force[0] += dx[1];
            xn.force[1] += dx[2];
            let ds = if n == 4 { dx[3] } else { 0.0 };
            xn.sigma += ds;
            let mut en = e;
            for c in 0..4 {
                en.y[c] += e.sens[c][0] * dx[0]
                    + e.sens[c][1] * dx[1]
                    + e.sens[c][2] * dx[2]
                    + e.slope[c] * ds;
            }
            let l2 = residuals(spec, clamp, &xn, &en);
            return Ok(Solution {
                x: xn,
                end: en,
                normal: l2.normal,
                tangential: l2.tangential,
                slip: l2.slip,
                beta: l2.beta,
                jac_det: det,
                rest_cos: en.rest_angle.cos(),
                jac: lin.j,
                dim: n,
            });
        }
        // Damping: σ_c moves by at most 0.02 per iteration (solutions are continued from
        // nearby ones; larger steps jump branches) and stays on the whisker.
        let mut lambda = 1.0;
        // Where σ_c already sits in the slack past the tip and the step pushes it further, the
        // load still takes its step and σ_c stops at the slack's end (scaling the whole step
        // by a room ≤ 0 would turn it backwards).
        let mut sigma_cap = f64::INFINITY;
        if n == 4 {
            lambda = (0.02 / dx[3].abs()).min(1.0);
            let target = x.sigma + lambda * dx[3];
            if target <= 0.0 || target > clamp.sigma_tip + TIP_SLACK {
                let room = if dx[3] > 0.0 {
                    clamp.sigma_tip - x.sigma
                } else {
                    x.sigma
                };
                if room > 0.0 {
                    lambda = lambda.min(0.5 * room / dx[3].abs());
                } else {
                    sigma_cap = clamp.sigma_tip + TIP_SLACK;
                }
            }
        }
        x.m0 += lambda * dx[0];
        x.force[0] += lambda * dx[1];
        x.force[1] += lambda * dx[2];
        if n == 4 {
            x.sigma = (x.sigma + lambda * dx[3]).min(sigma_cap);
        }
        if it > 8 && norm > 10.0 * last_norm {
            last_norm = norm;
            break;
        }
        // A continuation from a nearby solution converges quadratically from its first
        // iterations; one whose residual no longer halves after a full Newton step is past the
        // end of its branch (a fold, the tip): give up now rather than after all its
        // iterations. (After a damped step — σ_c limited per iteration or held off the tip —
        // slow progress is expected, and the test waits.)
        let scaled = geo.max(loadr / load.max(f64::MIN_POSITIVE));
        if max_iter <= CONTINUATION_ITERATIONS && it >= 2 && last_full && scaled > 0.5 * last_scaled
        {
            last_norm = norm;
            break;
        }
        last_norm = norm;
        last_scaled = scaled;
        last_full = lambda == 1.0 && sigma_cap.is_infinite();
    }
    Err(StaticsError::NoConvergence {
        contact: *spec,
        clamp: *clamp,
        start,
        residual: last_norm,
        iterations: taken,
    })
}

/// Whether a Newton step is small enough to be taken without checking it: its quadratic
/// remainder (~ step²) lies below 1e-10 of the load and 1e-10 in σ_c — below the run-time
/// integrator's own error (3e-7).
fn small_step(n: usize, x: &Unknowns, dx: &[f64; 4], clamp: &Clamp) -> bool {
    let load = x.force[0].hypot(x.force[1]).max(x.m0.abs());
    if load == 0.0 {
        return false;
    }
    let rel = dx[0].abs().max(dx[1].abs()).max(dx[2].abs()) / load;
    let ds = if n == 4 { dx[3].abs() } else { 0.0 };
    let target = x.sigma + if n == 4 { dx[3] } else { 0.0 };
    rel < 1e-5 && ds < 1e-5 && (n == 3 || (target > 0.0 && target <= clamp.sigma_tip + TIP_SLACK))
}

/// Time derivatives along the solution path.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Rates {
    /// dm₀/dt.
    pub m0: f64,
    /// dF/dt.
    pub force: [f64; 2],
    /// dσ_c/dt.
    pub sigma: f64,
    /// d(end state)/dt.
    pub end: [f64; 4],
    /// Slip rate dq_s/dt.
    pub slip: f64,
    /// dN/dt.
    pub normal: f64,
}

impl Rates {
    /// The rates times `k` (those of the motion scaled by `k`: rates are linear in it).
    pub fn scaled(&self, k: f64) -> Rates {
        Rates {
            m0: self.m0 * k,
            force: self.force.map(|f| f * k),
            sigma: self.sigma * k,
            end: self.end.map(|v| v * k),
            slip: self.slip * k,
            normal: self.normal * k,
        }
    }
}

impl Solution {
    /// The rates of the solution when the base and the obstacle move as `motion`: the tangent
    /// `J·ẋ = −∂r/∂t` of the residuals, with the same Jacobian Newton used.
    pub fn rates(&self, clamp: &Clamp, spec: &ContactSpec, motion: &Motion) -> Rates {
        let e = &self.end;
        let f = self.x.force;
        // Explicit time derivative of the end state at fixed unknowns: rotating the base rotates
        // the configuration, so ∂y/∂θ_b = generator − S_F·(k̂ × F); translation moves x, y.
        let gen = [-(e.y[1] - clamp.base[1]), e.y[0] - clamp.base[0], 1.0, 0.0];
        let mut dy_dt = [0.0; 4];
        for c in 0..4 {
            let dtheta = gen[c] - (e.sens[c][1] * (-f[1]) + e.sens[c][2] * f[0]);
            dy_dt[c] = dtheta * motion.angle_rate;
        }
        dy_dt[0] += motion.base_velocity[0];
        dy_dt[1] += motion.base_velocity[1];
        let lin = residuals(spec, clamp, &self.x, e);
        let n = self.dim;
        let mut b = [0.0; 4];
        for i in 0..n {
            let mut g = 0.0;
            for c in 0..4 {
                g += lin.dr_dy[i][c] * dy_dt[c];
            }
            g += lin.dr_dp[i][0] * motion.surface_velocity[0]
                + lin.dr_dp[i][1] * motion.surface_velocity[1];
            b[i] = -g;
        }
        let (sol, _) = solve_small(&self.jac, &b, n);
        let xd = sol.unwrap_or([0.0; 4]);
        let sigma_rate = if n == 4 { xd[3] } else { 0.0 };
        let mut end = [0.0; 4];
        for c in 0..4 {
            end[c] = dy_dt[c]
                + e.sens[c][0] * xd[0]
                + e.sens[c][1] * xd[1]
                + e.sens[c][2] * xd[2]
                + e.slope[c] * sigma_rate;
        }
        // Slip and normal-force rates from the same linearization.
        let (_, dq_dy, dq_dsig, dq_dp) = slip_coordinate(spec, clamp, &self.x, &e.y, self.beta);
        let sv = motion.surface_velocity;
        let slip = (0..4).map(|c| dq_dy[c] * end[c]).sum::<f64>()
            + dq_dsig * sigma_rate
            + dq_dp[0] * sv[0]
            + dq_dp[1] * sv[1];
        let fd = [xd[1], xd[2]];
        // dN/dt with N = F·n_o: ṅ_o follows the whisker normal (point), nothing (line) or the
        // radial direction (circle).
        let (sp, cp) = e.y[2].sin_cos();
        let no_dot = match spec.surface {
            Surface::Point { .. } => [spec.side * cp * end[2], spec.side * sp * end[2]],
            Surface::Line { .. } => [0.0, 0.0],
            Surface::Circle { c, .. } => {
                let q = [e.y[0] - c[0], e.y[1] - c[1]];
                let dist = q[0].hypot(q[1]);
                let n = [q[0] / dist, q[1] / dist];
                let v = [end[0] - sv[0], end[1] - sv[1]];
                let along = dot(n, v);
                [(v[0] - n[0] * along) / dist, (v[1] - n[1] * along) / dist]
            }
        };
        let no = match spec.surface {
            Surface::Point { .. } => [spec.side * sp, -spec.side * cp],
            Surface::Line { n, .. } => n,
            Surface::Circle { c, .. } => {
                let q = [e.y[0] - c[0], e.y[1] - c[1]];
                let dist = q[0].hypot(q[1]);
                [q[0] / dist, q[1] / dist]
            }
        };
        let normal = dot(fd, no) + dot(f, no_dot);
        Rates {
            m0: xd[0],
            force: fd,
            sigma: sigma_rate,
            end,
            slip,
            normal,
        }
    }

    /// Contact position ε = 1 − σ_c (or s_tip at the tip).
    pub fn contact_s(&self, clamp: &Clamp, spec: &ContactSpec) -> f64 {
        match spec.at {
            WhiskerPoint::Interior => 1.0 - self.x.sigma,
            WhiskerPoint::Tip => 1.0 - clamp.sigma_tip,
        }
    }
}

/// Solves with the run-time integrator.
pub fn solve_runtime(
    clamp: &Clamp,
    spec: &ContactSpec,
    start: Unknowns,
) -> Result<Solution, StaticsError> {
    solve(clamp, spec, start, Integrator::Fixed(RUNTIME_STEPS))
}

/// Solves with the run-time integrator, continuing from a nearby solution: at most
/// [`CONTINUATION_ITERATIONS`] Newton iterations.
pub fn solve_runtime_continued(
    clamp: &Clamp,
    spec: &ContactSpec,
    start: Unknowns,
) -> Result<Solution, StaticsError> {
    solve_within(
        clamp,
        spec,
        start,
        Integrator::Fixed(RUNTIME_STEPS),
        CONTINUATION_ITERATIONS,
    )
}

/// Solves with the adaptive reference integrator (tolerance 1e-13).
pub fn solve_reference(
    clamp: &Clamp,
    spec: &ContactSpec,
    start: Unknowns,
) -> Result<Solution, StaticsError> {
    solve(clamp, spec, start, Integrator::Adaptive(1e-13))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The assembled Jacobian against central differences of the residuals, for every surface,
    /// whisker point and friction law.
    #[test]
    fn jacobian_matches_finite_differences() {
        let clamp = Clamp {
            base: [0.01, -0.02],
            angle: 0.3,
            curvature: 0.2,
            sigma_tip: 0.95,
        };
        let x = Unknowns {
            m0: -0.01,
            force: [0.004, -0.03],
            sigma: 0.78,
        };
        let surfaces = [
            Surface::Point { p: [0.7, 0.3] },
            Surface::Line {
                p: [0.5, 0.4],
                d: [0.8, 0.6],
                n: [0.6, -0.8],
            },
            Surface::Circle {
                c: [0.6, 0.5],
                r: 0.05,
            },
        ];
        for surface in surfaces {
            for at in [WhiskerPoint::Interior, WhiskerPoint::Tip] {
                if matches!(surface, Surface::Point { .. }) && at == WhiskerPoint::Tip {
                    continue;
                }
                for friction in [
                    Friction::Slide { dir: 1.0 },
                    Friction::Slide { dir: -1.0 },
                    Friction::Stick {
                        anchor: 0.1,
                        sigma: 0.7,
                    },
                ] {
                    let spec = ContactSpec {
                        surface,
                        at,
                        mu: 0.4,
                        friction,
                        side: -1.0,
                        orient: 1.0,
                    };
                    let integ = Integrator::Adaptive(1e-13);
                    let x0 = if at == WhiskerPoint::Tip {
                        Unknowns {
                            sigma: clamp.sigma_tip,
                            ..x
                        }
                    } else {
                        x
                    };
                    let e = shoot(&clamp, &spec, &x0, integ);
                    let lin = residuals(&spec, &clamp, &x0, &e);
                    for col in 0..lin.dim {
                        let h = 1e-6;
                        let bump = |sgn: f64| {
                            let mut y = x0;
                            match col {
                                0 => y.m0 += sgn * h,
                                1 => y.force[0] += sgn * h,
                                2 => y.force[1] += sgn * h,
                                _ => y.sigma += sgn * h,
                            }
                            let e = shoot(&clamp, &spec, &y, integ);
                            residuals(&spec, &clamp, &y, &e).r
                        };
                        let (p, m) = (bump(1.0), bump(-1.0));
                        for row in 0..lin.dim {
                            let fd = (p[row] - m[row]) / (2.0 * h);
                            assert!(
                                (fd - lin.j[row][col]).abs() < 1e-6 * (1.0 + fd.abs()),
                                "{surface:?} {at:?} {friction:?}: J[{row}][{col}] = {} vs {fd}",
                                lin.j[row][col]
                            );
                        }
                    }
                }
            }
        }
    }
}
