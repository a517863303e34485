//! Modal dynamics about the quasi-static profile (Results, "Whisker resonant dynamics";
//! Methods, eqs 36–50).
//!
//! The whisker's displacement is `U = U_qs + u` with `u = Σ q_i V_i` on the current mode basis
//! (reduced units: lengths in L, s from apex to base; U positive in the direction of
//! protraction, so the angle is θ = −U' and the base curvature κ = θ'(1)/L = −U''(1)/L).
//! Each mode obeys `q̈_i + 2ζω_i q̇_i + ω_i² q_i = f_i`, `f_i = −∫ s²Ü_qs V_i ds` (eq 42),
//! advanced by [`propagator`] exactly for forcing linear over a step. At an event the basis
//! changes and [`projection`] carries `(u, u̇)` across with continuity of U and U̇.
//! Outputs: `κ = κ_qs + κ_dyn` with `κ_dyn = −Σ q_i V_i''(1)/L` and
//! `dκ_dyn/dt = −Σ q̇_i V_i''(1)/L` (from the modal velocities, never by differencing κ).

pub mod events;
pub mod profile;
pub mod projection;
pub mod propagator;

use crate::model::modes::{ModeBasis, MAX_MODES};
pub use propagator::StepCoeffs;

/// Modal amplitudes and velocities on a basis (reduced length units; velocities per second).
#[derive(Debug, Clone, PartialEq)]
pub struct ModalState {
    /// q_i.
    pub q: Vec<f64>,
    /// q̇_i.
    pub qd: Vec<f64>,
}

impl ModalState {
    /// `n` modes at rest, with room for [`MAX_MODES`] so that later resizes do not allocate.
    pub fn zeros(n: usize) -> Self {
        let mut s = Self {
            q: Vec::with_capacity(MAX_MODES),
            qd: Vec::with_capacity(MAX_MODES),
        };
        s.resize(n);
        s
    }

    /// Sets the number of modes to `n` (≤ capacity: no allocation), all at rest.
    pub fn resize(&mut self, n: usize) {
        self.q.clear();
        self.qd.clear();
        self.q.resize(n, 0.0);
        self.qd.resize(n, 0.0);
    }

    /// Number of modes.
    pub fn len(&self) -> usize {
        self.q.len()
    }

    /// True when there is no mode.
    pub fn is_empty(&self) -> bool {
        self.q.is_empty()
    }

    /// Mechanical energy of the dynamic part in reduced units, `½Σ(q̇_i² + ω_i²q_i²)`.
    pub fn energy(&self, omega: &[f64]) -> f64 {
        self.q
            .iter()
            .zip(&self.qd)
            .zip(omega)
            .map(|((q, v), w)| 0.5 * (v * v + w * w * q * q))
            .sum()
    }
}

/// One step's coefficients for every mode of a basis.
#[derive(Debug, Clone, PartialEq)]
pub struct Propagator {
    coeffs: Vec<StepCoeffs>,
    dt: f64,
    /// Steps since tiny amplitudes were last flushed to zero.
    since_flush: u32,
}

impl Propagator {
    /// An empty propagator with room for [`MAX_MODES`] modes.
    pub fn new() -> Self {
        Self {
            coeffs: Vec::with_capacity(MAX_MODES),
            dt: 0.0,
            since_flush: 0,
        }
    }

    /// Coefficients for `basis` with time scale `k_s` (ω_i = κ_i/k), damping `zeta` and step
    /// `dt` [s]. No allocation.
    pub fn prepare(&mut self, basis: &ModeBasis, k_s: f64, zeta: f64, dt: f64) {
        self.coeffs.clear();
        self.coeffs.extend(
            basis
                .kappa
                .iter()
                .map(|&k| StepCoeffs::new(k / k_s, zeta, dt)),
        );
        self.dt = dt;
    }

    /// The step [s].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Advances `state` one step with modal forcing `f0` at the step's start and `f1` at its
    /// end (eq 42, reduced units per s²).
    #[inline]
    pub fn step(&mut self, state: &mut ModalState, f0: &[f64], f1: &[f64]) {
        let n = self.coeffs.len();
        let (q, qd) = (&mut state.q[..n], &mut state.qd[..n]);
        for i in 0..n {
            (q[i], qd[i]) = self.coeffs[i].apply(q[i], qd[i], f0[i], f1[i]);
        }
        self.count_step(state);
    }

    /// Flushes tiny amplitudes every [`propagator::FLUSH_EVERY`] steps.
    #[inline]
    fn count_step(&mut self, state: &mut ModalState) {
        self.since_flush += 1;
        if self.since_flush >= propagator::FLUSH_EVERY {
            self.since_flush = 0;
            for v in state.q.iter_mut().chain(state.qd.iter_mut()) {
                *v = propagator::flush_tiny(*v);
            }
        }
    }

    /// Advances `state` one step without forcing.
    #[inline]
    pub fn step_free(&mut self, state: &mut ModalState) {
        let n = self.coeffs.len();
        let (q, qd) = (&mut state.q[..n], &mut state.qd[..n]);
        for i in 0..n {
            (q[i], qd[i]) = self.coeffs[i].apply_free(q[i], qd[i]);
        }
        self.count_step(state);
    }
}

impl Default for Propagator {
    fn default() -> Self {
        Self::new()
    }
}

/// `(κ_dyn [1/m], dκ_dyn/dt [1/(m·s)])` of a modal state: `−Σ q_i V_i''(1)/L` and
/// `−Σ q̇_i V_i''(1)/L`, with `cone_length_m` = L.
#[inline]
pub fn dynamic_curvature(basis: &ModeBasis, state: &ModalState, cone_length_m: f64) -> (f64, f64) {
    let (mut k, mut kd) = (0.0, 0.0);
    for ((b, q), qd) in basis.at_base.iter().zip(&state.q).zip(&state.qd) {
        k += q * b.m;
        kd += qd * b.m;
    }
    (-k / cone_length_m, -kd / cone_length_m)
}
