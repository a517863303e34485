//! Integration of the equilibrium ODE from the clamped base to the contact, with the
//! sensitivities Newton needs.
//!
//! Arc length σ = 1 − s from the base (reduced units). State `y = (x, y, ψ, m)`: position,
//! tangent angle (toward the tip) and reduced moment `m = s⁴(ψ' − c_int)`:
//!
//! ```text
//! x' = cos ψ,  y' = sin ψ,  ψ' = c_int(σ) + m/s⁴,  m' = F_x sin ψ − F_y cos ψ
//! ```
//!
//! (moment balance of the tip side, eqs 25–28 in Cartesian form; `F` the reduced contact force
//! 4F/(πα⁴EL²) of eq 1, in the world frame). The intrinsic curvature of the rest parabola
//! y = A·x² is carried by its own tangent angle φ, `φ' = 2A cos³φ`, `c_int = φ'`.
//! Initial values: base position, base angle, and the unknown base moment m₀.
//! Sensitivities S = ∂y/∂(m₀, F_x, F_y) obey `S' = (∂f/∂y)S + ∂f/∂p`.
//!
//! Two integrators: [`integrate_fixed`], classical RK4 on a grid geometric in s (steps
//! proportional to the local length scale s, which sets the stiffness s⁴) — smooth in the
//! unknowns, used at run time — and [`integrate_adaptive`], Dormand–Prince 5(4) with tight error
//! control, the reference the run-time solver is measured against.

/// Number of state components.
pub const DIM: usize = 4;

/// End state and sensitivities of one integration.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EndState {
    /// (x, y, ψ, m) at the end.
    pub y: [f64; DIM],
    /// ∂y/∂(m₀, F_x, F_y) at the end, row-major [component][parameter].
    pub sens: [[f64; 3]; DIM],
    /// dy/dσ at the end (the ODE's right-hand side).
    pub slope: [f64; DIM],
    /// Rest tangent angle φ at the end (relative to the base tangent).
    pub rest_angle: f64,
    /// Largest |ψ − ψ_rest| along the integration [rad].
    pub max_deflection: f64,
}

/// Inputs of one integration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shot {
    /// Base position (reduced).
    pub base: [f64; 2],
    /// Base tangent angle [rad].
    pub angle: f64,
    /// Reduced intrinsic curvature coefficient A·L.
    pub curvature: f64,
    /// Base moment m₀.
    pub m0: f64,
    /// Contact force (reduced, world frame).
    pub force: [f64; 2],
    /// End of the integration σ_c.
    pub sigma_end: f64,
}

/// Full state with sensitivities and the rest angle: 4 + 12 + 1.
type Full = [f64; 17];

/// `(x, y, ψ, m)'` from the tangent's cosine and sine, the rest curvature `c_int`, 1/s⁴ and the
/// moment `m`: the equations every integrator here shares.
#[inline(always)]
fn profile_equations(cp: f64, sp: f64, c_int: f64, inv_s4: f64, m: f64, shot: &Shot) -> [f64; 4] {
    [
        cp,
        sp,
        c_int + m * inv_s4,
        shot.force[0] * sp - shot.force[1] * cp,
    ]
}

/// The variational equations `S' = (∂f/∂y)S + ∂f/∂p` into `d[4..16]` (rows 4..16 are
/// S[component][param] at 4 + 3·component + param of `z`).
#[inline(always)]
fn sensitivity_equations(cp: f64, sp: f64, inv_s4: f64, z: &[f64], shot: &Shot, d: &mut [f64]) {
    let dm_dpsi = shot.force[0] * cp + shot.force[1] * sp;
    for p in 0..3 {
        let spsi = z[4 + 3 * 2 + p];
        let sm = z[4 + 3 * 3 + p];
        d[4 + p] = -sp * spsi;
        d[4 + 3 + p] = cp * spsi;
        d[4 + 6 + p] = sm * inv_s4;
        d[4 + 9 + p] = dm_dpsi * spsi;
    }
    d[4 + 9 + 1] += sp; // ∂m'/∂F_x
    d[4 + 9 + 2] -= cp; // ∂m'/∂F_y
}

#[inline(always)]
fn rhs(sigma: f64, z: &Full, shot: &Shot) -> Full {
    let s = 1.0 - sigma;
    let inv_s4 = 1.0 / (s * s * s * s);
    let (sp, cp) = crate::model::trig::sin_cos(z[2]);
    let c_int = if shot.curvature == 0.0 {
        0.0
    } else {
        let cphi = crate::model::trig::cos(z[16]);
        2.0 * shot.curvature * cphi * cphi * cphi
    };
    let mut d = [0.0; 17];
    d[..4].copy_from_slice(&profile_equations(cp, sp, c_int, inv_s4, z[3], shot));
    sensitivity_equations(cp, sp, inv_s4, z, shot, &mut d);
    d[16] = c_int;
    d
}

fn initial(shot: &Shot) -> Full {
    let mut z = [0.0; 17];
    z[0] = shot.base[0];
    z[1] = shot.base[1];
    z[2] = shot.angle;
    z[3] = shot.m0;
    z[4 + 9] = 1.0; // ∂m/∂m₀ = 1 at the base
    z
}

fn finish(z: &Full, sigma: f64, shot: &Shot, max_deflection: f64) -> EndState {
    let d = rhs(sigma, z, shot);
    finish_with(z, [d[0], d[1], d[2], d[3]], max_deflection)
}

fn finish_with(z: &Full, slope: [f64; DIM], max_deflection: f64) -> EndState {
    let mut sens = [[0.0; 3]; DIM];
    for (c, row) in sens.iter_mut().enumerate() {
        for (p, v) in row.iter_mut().enumerate() {
            *v = z[4 + 3 * c + p];
        }
    }
    EndState {
        y: [z[0], z[1], z[2], z[3]],
        sens,
        slope,
        rest_angle: z[16],
        max_deflection,
    }
}

/// Grid node k of n on [0, σ_end], geometric in s = 1 − σ.
#[inline]
pub fn grid_node(k: usize, n: usize, sigma_end: f64) -> f64 {
    let s_end = 1.0 - sigma_end;
    if k == n {
        return sigma_end;
    }
    1.0 - s_end.powf(k as f64 / n as f64)
}

/// The profile part of the run-time integrator's state: `(x, y, ψ, m)`, then
/// (cos ψ, sin ψ) and the rest angle φ with (cos φ, sin φ), carried as variables of their own —
/// `(cos ψ)' = −sin ψ·ψ'`, `(sin ψ)' = cos ψ·ψ'`, and the same for φ — so that a step evaluates
/// no trigonometric function (they were two thirds of its cost). The pairs drift off the unit
/// circle by the integrator's own O(h⁴) error, no more.
///
/// It stays scalar: each RK4 stage waits on the previous one through ψ' and m, and packing these
/// into vectors only lengthens that chain (lane extracts and inserts). The sensitivities, which
/// nothing in the profile waits on, go in vectors ([`Sens`]).
type Prof = [f64; 9];

const X: usize = 0;
const Y: usize = 1;
const PSI: usize = 2;
const M: usize = 3;
const COS_PSI: usize = 4;
const SIN_PSI: usize = 5;
const PHI: usize = 6;
const COS_PHI: usize = 7;
const SIN_PHI: usize = 8;

/// `Prof'`: [`profile_equations`], the (cos, sin) pairs and φ' = c_int.
#[inline(always)]
fn profile_rhs(inv_s4: f64, z: &Prof, shot: &Shot) -> Prof {
    let (cp, sp, cphi) = (z[COS_PSI], z[SIN_PSI], z[COS_PHI]);
    let c_int = 2.0 * shot.curvature * cphi * cphi * cphi;
    let [dx, dy, psi_rate, dm] = profile_equations(cp, sp, c_int, inv_s4, z[M], shot);
    [
        dx,
        dy,
        psi_rate,
        dm,
        -sp * psi_rate,
        cp * psi_rate,
        c_int,
        -z[SIN_PHI] * c_int,
        cphi * c_int,
    ]
}

#[inline(always)]
fn prof_axpy(z: &Prof, h: f64, k: &Prof) -> Prof {
    let mut out = *z;
    for i in 0..9 {
        out[i] += h * k[i];
    }
    out
}

/// One RK4 combination `z + h/6·(k1 + 2k2 + 2k3 + k4)`, component by component.
#[inline(always)]
fn prof_combine(z: &mut Prof, h: f64, k: [&Prof; 4]) {
    for i in 0..9 {
        z[i] += h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
    }
}

/// Four lanes of `f64`.
type L4 = [f64; 4];

/// The sensitivities ∂(x, y, ψ, m)/∂(m₀, F_x, F_y): one vector per component, the parameters in
/// lanes 0–2 (lane 3 stays 0). The AVX build ([`avx`]) steps each as one 4-wide vector, the
/// generic build lane by lane with the same operations in the same order: the same bits.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sens {
    x: L4,
    y: L4,
    psi: L4,
    m: L4,
}

#[inline(always)]
fn add4(a: L4, b: L4) -> L4 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]]
}

#[inline(always)]
fn sub4(a: L4, b: L4) -> L4 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]]
}

#[inline(always)]
fn mul4(a: L4, b: L4) -> L4 {
    [a[0] * b[0], a[1] * b[1], a[2] * b[2], a[3] * b[3]]
}

/// `z + h·k`.
#[inline(always)]
fn axpy4(z: L4, h: f64, k: L4) -> L4 {
    add4(z, mul4([h; 4], k))
}

/// `z + h/6·(k1 + 2k2 + 2k3 + k4)`.
#[inline(always)]
fn combine4(z: L4, h: f64, k: [L4; 4]) -> L4 {
    let sum = add4(
        add4(add4(k[0], mul4([2.0; 4], k[1])), mul4([2.0; 4], k[2])),
        k[3],
    );
    add4(z, mul4([h / 6.0; 4], sum))
}

/// The sensitivities' side of an RK4 step, lane by lane ([`Sens`]) or in AVX registers (the
/// `avx` module): the same operations in the same order, so the same bits.
trait SensLanes: Copy {
    /// At the base: only ∂m/∂m₀ = 1.
    fn initial() -> Self;
    /// The variational equations `S' = (∂f/∂y)S + ∂f/∂p` (the same operations as
    /// [`sensitivity_equations`]).
    fn rhs(inv_s4: f64, z: &Prof, s: &Self, shot: &Shot) -> Self;
    /// `self + h·k`.
    fn axpy(&self, h: f64, k: &Self) -> Self;
    /// `self + h/6·(k1 + 2k2 + 2k3 + k4)`.
    fn combine(&self, h: f64, k: [&Self; 4]) -> Self;
    /// The lanes as plain arrays.
    fn sens(&self) -> Sens;
}

impl SensLanes for Sens {
    #[inline(always)]
    fn initial() -> Self {
        Sens {
            x: [0.0; 4],
            y: [0.0; 4],
            psi: [0.0; 4],
            m: [1.0, 0.0, 0.0, 0.0],
        }
    }

    #[inline(always)]
    fn rhs(inv_s4: f64, z: &Prof, s: &Sens, shot: &Shot) -> Sens {
        let (cp, sp) = (z[COS_PSI], z[SIN_PSI]);
        let dm_dpsi = shot.force[0] * cp + shot.force[1] * sp;
        Sens {
            x: mul4([-sp; 4], s.psi),
            y: mul4([cp; 4], s.psi),
            psi: mul4(s.m, [inv_s4; 4]),
            // ∂m'/∂F_x = sin ψ, ∂m'/∂F_y = −cos ψ.
            m: sub4(mul4([dm_dpsi; 4], s.psi), [0.0, -sp, cp, 0.0]),
        }
    }

    #[inline(always)]
    fn axpy(&self, h: f64, k: &Sens) -> Sens {
        Sens {
            x: axpy4(self.x, h, k.x),
            y: axpy4(self.y, h, k.y),
            psi: axpy4(self.psi, h, k.psi),
            m: axpy4(self.m, h, k.m),
        }
    }

    #[inline(always)]
    fn combine(&self, h: f64, k: [&Sens; 4]) -> Sens {
        Sens {
            x: combine4(self.x, h, [k[0].x, k[1].x, k[2].x, k[3].x]),
            y: combine4(self.y, h, [k[0].y, k[1].y, k[2].y, k[3].y]),
            psi: combine4(self.psi, h, [k[0].psi, k[1].psi, k[2].psi, k[3].psi]),
            m: combine4(self.m, h, [k[0].m, k[1].m, k[2].m, k[3].m]),
        }
    }

    #[inline(always)]
    fn sens(&self) -> Sens {
        *self
    }
}

#[inline(always)]
fn inv_s4(s: f64) -> f64 {
    let s2 = s * s;
    1.0 / (s2 * s2)
}

/// The profile at the base.
fn prof_initial(shot: &Shot) -> Prof {
    let (sa, ca) = crate::model::trig::sin_cos(shot.angle);
    let mut z = [0.0; 9];
    z[X] = shot.base[0];
    z[Y] = shot.base[1];
    z[PSI] = shot.angle;
    z[M] = shot.m0;
    z[COS_PSI] = ca;
    z[SIN_PSI] = sa;
    z[COS_PHI] = 1.0;
    z
}

/// The end state from the integrator's state at the contact.
fn finish_fast(z: &Prof, s: &Sens, s_end: f64, shot: &Shot, max_deflection: f64) -> EndState {
    let d = profile_rhs(inv_s4(s_end), z, shot);
    let lanes = |v: L4| [v[0], v[1], v[2]];
    EndState {
        y: [z[X], z[Y], z[PSI], z[M]],
        sens: [lanes(s.x), lanes(s.y), lanes(s.psi), lanes(s.m)],
        slope: [d[X], d[Y], d[PSI], d[M]],
        rest_angle: z[PHI],
        max_deflection,
    }
}

/// RK4 with `steps` steps geometric in s. Calls `node(σ, y, φ)` at every grid node (for
/// profiles). Evaluates no trigonometric function inside the loop (see [`Prof`]).
pub fn integrate_fixed(
    shot: &Shot,
    steps: usize,
    node: impl FnMut(f64, &[f64; DIM], f64),
) -> EndState {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU supports AVX (checked just above).
            return unsafe { avx::integrate_fixed(shot, steps, node) };
        }
    }
    integrate_fixed_body(shot, steps, node)
}

fn integrate_fixed_body(
    shot: &Shot,
    steps: usize,
    node: impl FnMut(f64, &[f64; DIM], f64),
) -> EndState {
    integrate_with::<Sens>(shot, steps, node)
}

/// The RK4 loop of [`integrate_fixed`], the sensitivities stepped by `S`.
#[inline(always)]
fn integrate_with<S: SensLanes>(
    shot: &Shot,
    steps: usize,
    mut node: impl FnMut(f64, &[f64; DIM], f64),
) -> EndState {
    let mut z = prof_initial(shot);
    let mut sv = S::initial();
    let s_end = 1.0 - shot.sigma_end;
    // Ratio between consecutive s nodes.
    let ratio = s_end.powf(1.0 / steps as f64);
    let mut s = 1.0;
    // 1/s⁴ at s, carried from one step's end to the next's start.
    let mut w = inv_s4(s);
    let mut max_def: f64 = 0.0;
    node(0.0, &[z[X], z[Y], z[PSI], z[M]], z[PHI]);
    for k in 0..steps {
        let s_next = if k + 1 == steps { s_end } else { s * ratio };
        // h in σ (s decreases as σ grows).
        let h = s - s_next;
        let w_next = inv_s4(s_next);
        let w_mid = inv_s4(s - 0.5 * h);
        let k1 = profile_rhs(w, &z, shot);
        let l1 = S::rhs(w, &z, &sv, shot);
        let z2 = prof_axpy(&z, 0.5 * h, &k1);
        let k2 = profile_rhs(w_mid, &z2, shot);
        let l2 = S::rhs(w_mid, &z2, &sv.axpy(0.5 * h, &l1), shot);
        let z3 = prof_axpy(&z, 0.5 * h, &k2);
        let k3 = profile_rhs(w_mid, &z3, shot);
        let l3 = S::rhs(w_mid, &z3, &sv.axpy(0.5 * h, &l2), shot);
        let z4 = prof_axpy(&z, h, &k3);
        let k4 = profile_rhs(w_next, &z4, shot);
        let l4 = S::rhs(w_next, &z4, &sv.axpy(h, &l3), shot);
        prof_combine(&mut z, h, [&k1, &k2, &k3, &k4]);
        sv = sv.combine(h, [&l1, &l2, &l3, &l4]);
        s = s_next;
        w = w_next;
        max_def = max_def.max((z[PSI] - shot.angle - z[PHI]).abs());
        node(1.0 - s, &[z[X], z[Y], z[PSI], z[M]], z[PHI]);
    }
    finish_fast(&z, &sv.sens(), s_end, shot, max_def)
}

/// [`integrate_fixed`] with the sensitivities in AVX registers: the operations of the generic
/// build (adds, subtracts and multiplies, never fused), four lanes at a time.
#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{integrate_with, EndState, Prof, Sens, SensLanes, Shot, COS_PSI, DIM, SIN_PSI};
    use std::arch::x86_64::*;

    /// [`Sens`] in AVX registers. Only [`integrate_fixed`] steps it, and only once the CPU is
    /// known to have AVX: that is what makes the intrinsics below sound.
    #[derive(Clone, Copy)]
    struct V {
        x: __m256d,
        y: __m256d,
        psi: __m256d,
        m: __m256d,
    }

    #[inline(always)]
    fn axpy1(z: __m256d, h: __m256d, k: __m256d) -> __m256d {
        // SAFETY: AVX is present (see `V`).
        unsafe { _mm256_add_pd(z, _mm256_mul_pd(h, k)) }
    }

    #[inline(always)]
    fn combine1(z: __m256d, h6: __m256d, k: [__m256d; 4]) -> __m256d {
        // SAFETY: AVX is present (see `V`).
        unsafe {
            let two = _mm256_set1_pd(2.0);
            let sum = _mm256_add_pd(
                _mm256_add_pd(
                    _mm256_add_pd(k[0], _mm256_mul_pd(two, k[1])),
                    _mm256_mul_pd(two, k[2]),
                ),
                k[3],
            );
            _mm256_add_pd(z, _mm256_mul_pd(h6, sum))
        }
    }

    #[inline(always)]
    fn lanes(v: __m256d) -> [f64; 4] {
        let mut out = [0.0; 4];
        // SAFETY: AVX is present (see `V`); `out` holds four f64, the store is unaligned.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), v) };
        out
    }

    impl SensLanes for V {
        #[inline(always)]
        fn initial() -> Self {
            let s = Sens::initial();
            // SAFETY: AVX is present (see `V`).
            let load = |l: [f64; 4]| unsafe { _mm256_setr_pd(l[0], l[1], l[2], l[3]) };
            V {
                x: load(s.x),
                y: load(s.y),
                psi: load(s.psi),
                m: load(s.m),
            }
        }

        #[inline(always)]
        fn rhs(inv_s4: f64, z: &Prof, s: &V, shot: &Shot) -> V {
            let (cp, sp) = (z[COS_PSI], z[SIN_PSI]);
            let dm_dpsi = shot.force[0] * cp + shot.force[1] * sp;
            // SAFETY: AVX is present (see `V`).
            unsafe {
                V {
                    x: _mm256_mul_pd(_mm256_set1_pd(-sp), s.psi),
                    y: _mm256_mul_pd(_mm256_set1_pd(cp), s.psi),
                    psi: _mm256_mul_pd(s.m, _mm256_set1_pd(inv_s4)),
                    m: _mm256_sub_pd(
                        _mm256_mul_pd(_mm256_set1_pd(dm_dpsi), s.psi),
                        _mm256_setr_pd(0.0, -sp, cp, 0.0),
                    ),
                }
            }
        }

        #[inline(always)]
        fn axpy(&self, h: f64, k: &V) -> V {
            // SAFETY: AVX is present (see `V`).
            let h = unsafe { _mm256_set1_pd(h) };
            V {
                x: axpy1(self.x, h, k.x),
                y: axpy1(self.y, h, k.y),
                psi: axpy1(self.psi, h, k.psi),
                m: axpy1(self.m, h, k.m),
            }
        }

        #[inline(always)]
        fn combine(&self, h: f64, k: [&V; 4]) -> V {
            // SAFETY: AVX is present (see `V`).
            let h6 = unsafe { _mm256_set1_pd(h / 6.0) };
            V {
                x: combine1(self.x, h6, [k[0].x, k[1].x, k[2].x, k[3].x]),
                y: combine1(self.y, h6, [k[0].y, k[1].y, k[2].y, k[3].y]),
                psi: combine1(self.psi, h6, [k[0].psi, k[1].psi, k[2].psi, k[3].psi]),
                m: combine1(self.m, h6, [k[0].m, k[1].m, k[2].m, k[3].m]),
            }
        }

        #[inline(always)]
        fn sens(&self) -> Sens {
            Sens {
                x: lanes(self.x),
                y: lanes(self.y),
                psi: lanes(self.psi),
                m: lanes(self.m),
            }
        }
    }

    /// See [`super::integrate_fixed`].
    ///
    /// # Safety
    /// The CPU must have AVX.
    #[target_feature(enable = "avx")]
    pub(super) unsafe fn integrate_fixed(
        shot: &Shot,
        steps: usize,
        node: impl FnMut(f64, &[f64; DIM], f64),
    ) -> EndState {
        integrate_with::<V>(shot, steps, node)
    }
}

/// The profile alone: RK4 on the same grid as [`integrate_fixed`] without sensitivities (a
/// third of the work), calling `node(σ, y)` at every grid node; returns the end state. Same
/// operations on these components as [`integrate_fixed`], so the same values.
pub fn integrate_profile(
    shot: &Shot,
    steps: usize,
    mut node: impl FnMut(f64, &[f64; DIM]),
) -> [f64; DIM] {
    let mut z = prof_initial(shot);
    let s_end = 1.0 - shot.sigma_end;
    let ratio = s_end.powf(1.0 / steps as f64);
    let mut s = 1.0;
    let mut w = inv_s4(s);
    node(0.0, &[z[X], z[Y], z[PSI], z[M]]);
    for k in 0..steps {
        let s_next = if k + 1 == steps { s_end } else { s * ratio };
        let h = s - s_next;
        let w_next = inv_s4(s_next);
        let w_mid = inv_s4(s - 0.5 * h);
        let k1 = profile_rhs(w, &z, shot);
        let k2 = profile_rhs(w_mid, &prof_axpy(&z, 0.5 * h, &k1), shot);
        let k3 = profile_rhs(w_mid, &prof_axpy(&z, 0.5 * h, &k2), shot);
        let k4 = profile_rhs(w_next, &prof_axpy(&z, h, &k3), shot);
        prof_combine(&mut z, h, [&k1, &k2, &k3, &k4]);
        s = s_next;
        w = w_next;
        node(1.0 - s, &[z[X], z[Y], z[PSI], z[M]]);
    }
    [z[X], z[Y], z[PSI], z[M]]
}

/// Dormand–Prince 5(4) with relative and absolute tolerance `tol` on every component, the
/// reference integrator.
pub fn integrate_adaptive(shot: &Shot, tol: f64) -> EndState {
    const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
    const A: [[f64; 6]; 7] = [
        [0.0; 6],
        [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
        [
            19372.0 / 6561.0,
            -25360.0 / 2187.0,
            64448.0 / 6561.0,
            -212.0 / 729.0,
            0.0,
            0.0,
        ],
        [
            9017.0 / 3168.0,
            -355.0 / 33.0,
            46732.0 / 5247.0,
            49.0 / 176.0,
            -5103.0 / 18656.0,
            0.0,
        ],
        [
            35.0 / 384.0,
            0.0,
            500.0 / 1113.0,
            125.0 / 192.0,
            -2187.0 / 6784.0,
            11.0 / 84.0,
        ],
    ];
    const B5: [f64; 7] = [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
        0.0,
    ];
    const B4: [f64; 7] = [
        5179.0 / 57600.0,
        0.0,
        7571.0 / 16695.0,
        393.0 / 640.0,
        -92097.0 / 339200.0,
        187.0 / 2100.0,
        1.0 / 40.0,
    ];
    let mut z = initial(shot);
    let end = shot.sigma_end;
    let mut sig = 0.0;
    let mut h = 1e-3 * (1.0 - end).max(1e-3);
    let mut max_def: f64 = 0.0;
    let mut guard = 0;
    while sig < end && guard < 2_000_000 {
        guard += 1;
        if sig + h > end {
            h = end - sig;
        }
        let mut k = [[0.0; 17]; 7];
        for st in 0..7 {
            let mut zi = z;
            for (j, kj) in k.iter().enumerate().take(st) {
                let a = A[st][j];
                if a != 0.0 {
                    for i in 0..17 {
                        zi[i] += h * a * kj[i];
                    }
                }
            }
            k[st] = rhs(sig + C[st] * h, &zi, shot);
        }
        let mut z5 = z;
        let mut err: f64 = 0.0;
        for i in 0..17 {
            let (mut d5, mut d4) = (0.0, 0.0);
            for st in 0..7 {
                d5 += B5[st] * k[st][i];
                d4 += B4[st] * k[st][i];
            }
            z5[i] += h * d5;
            let scale = tol * (1.0 + z[i].abs().max(z5[i].abs()));
            err = err.max((h * (d5 - d4)).abs() / scale);
        }
        if err <= 1.0 {
            sig += h;
            z = z5;
            max_def = max_def.max((z[2] - shot.angle - z[16]).abs());
        }
        let factor = if err == 0.0 {
            5.0
        } else {
            (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
        };
        // Never step further than a quarter of the local length scale s.
        h = (h * factor).min(0.25 * (1.0 - sig)).max(1e-14);
    }
    finish(&z, end, shot, max_def)
}

/// Rest tangent angle φ(σ) of the parabola y = A·x² (reduced A) at arc length σ from the base,
/// from the closed-form arc length `σ(x) = [2Ax√(1+4A²x²) + asinh(2Ax)]/(4A)` inverted by
/// Newton; with its position `(x, A·x²)` in the whisker's own frame. Independent of the ODE
/// form used by the integrators (the collocation solver and the tests use it).
pub fn rest_parabola(a: f64, sigma: f64) -> (f64, [f64; 2]) {
    if a == 0.0 {
        return (0.0, [sigma, 0.0]);
    }
    let arc = |x: f64| {
        let u = 2.0 * a * x;
        (u * (1.0 + u * u).sqrt() + u.asinh()) / (4.0 * a)
    };
    let mut x = sigma;
    for _ in 0..60 {
        let u = 2.0 * a * x;
        let dx = (arc(x) - sigma) / (1.0 + u * u).sqrt();
        x -= dx;
        if dx.abs() < 1e-16 * (1.0 + x.abs()) {
            break;
        }
    }
    ((2.0 * a * x).atan(), [x, a * x * x])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 build of the integrator (used when the CPU has it) and the generic one give the
    /// same bits: results do not depend on the machine's vector width.
    #[test]
    fn vector_width_does_not_change_results() {
        for steps in [24, 48] {
            let a = integrate_fixed(&shot(), steps, |_, _, _| {});
            let b = integrate_fixed_body(&shot(), steps, |_, _, _| {});
            assert_eq!(a, b);
        }
    }

    fn shot() -> Shot {
        Shot {
            base: [0.1, -0.2],
            angle: 0.4,
            curvature: 0.3,
            m0: -0.02,
            force: [0.01, -0.03],
            sigma_end: 0.88,
        }
    }

    #[test]
    fn fixed_grid_converges_to_the_adaptive_reference() {
        let r = integrate_adaptive(&shot(), 1e-13);
        let mut last = f64::INFINITY;
        for steps in [16, 32, 64, 128] {
            let f = integrate_fixed(&shot(), steps, |_, _, _| {});
            let mut nodes = 0;
            let p = integrate_profile(&shot(), steps, |_, _| nodes += 1);
            assert_eq!(
                (p, nodes),
                (f.y, steps + 1),
                "the profile alone gives the same values"
            );
            let e = (0..4).map(|i| (f.y[i] - r.y[i]).abs()).fold(0.0, f64::max);
            assert!(e < last / 8.0 || e < 1e-12, "steps {steps}: {e}");
            last = e;
        }
        // Fourth order: 4.5e-5, 2.7e-6, 1.6e-7, 1.0e-8 at 16…128 steps.
        assert!(last < 2e-8);
    }

    /// The run-time integrator's sensitivities (in vectors) and slope agree with the reference's
    /// to the fixed grid's own fourth-order error.
    #[test]
    fn fixed_grid_sensitivities_match_the_reference() {
        let r = integrate_adaptive(&shot(), 1e-13);
        let f = integrate_fixed(&shot(), 128, |_, _, _| {});
        for c in 0..DIM {
            assert!((f.slope[c] - r.slope[c]).abs() < 1e-7, "slope {c}");
            for p in 0..3 {
                let (a, b) = (f.sens[c][p], r.sens[c][p]);
                assert!(
                    (a - b).abs() < 1e-7 * (1.0 + b.abs()),
                    "S[{c}][{p}] {a} vs {b}"
                );
            }
        }
        assert!((f.y[3] - r.y[3]).abs() < 1e-9, "m {} vs {}", f.y[3], r.y[3]);
        assert!((f.rest_angle - r.rest_angle).abs() < 1e-9);
    }

    #[test]
    fn sensitivities_match_finite_differences() {
        let base = integrate_adaptive(&shot(), 1e-13);
        for p in 0..3 {
            let h = 1e-7;
            let (mut a, mut b) = (shot(), shot());
            match p {
                0 => {
                    a.m0 += h;
                    b.m0 -= h;
                }
                1 => {
                    a.force[0] += h;
                    b.force[0] -= h;
                }
                _ => {
                    a.force[1] += h;
                    b.force[1] -= h;
                }
            }
            let (ya, yb) = (integrate_adaptive(&a, 1e-13), integrate_adaptive(&b, 1e-13));
            for c in 0..4 {
                let fd = (ya.y[c] - yb.y[c]) / (2.0 * h);
                assert!(
                    (fd - base.sens[c][p]).abs() < 1e-6 * (1.0 + fd.abs()),
                    "S[{c}][{p}] {} vs {fd}",
                    base.sens[c][p]
                );
            }
        }
    }

    #[test]
    fn rest_shape_is_the_parabola() {
        // Unloaded (m₀ = 0, F = 0): the whisker follows y = A x² in its own frame.
        let a = 0.35;
        let s = Shot {
            base: [0.0, 0.0],
            angle: 0.0,
            curvature: a,
            m0: 0.0,
            force: [0.0, 0.0],
            sigma_end: 0.9,
        };
        let e = integrate_adaptive(&s, 1e-13);
        let (phi, p) = rest_parabola(a, 0.9);
        assert!((e.y[0] - p[0]).abs() < 1e-11 && (e.y[1] - p[1]).abs() < 1e-11);
        assert!((e.y[2] - phi).abs() < 1e-11 && (e.rest_angle - phi).abs() < 1e-11);
        assert!(e.max_deflection < 1e-12);
    }
}
