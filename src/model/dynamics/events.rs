//! The paper's two canonical events, driven through the modal machinery (basis change with
//! continuity of U and U̇, then the exact propagator), with the paper's closed forms beside them
//! as an independent path.
//!
//! - [`shock`]: a whisker rotating at γ in air meets an edge at ε and stays pinned there
//!   (eqs 8–11, 43–45). Before: u = 0 on the free basis and U̇_qs = γ(1−s). After: pinned modes,
//!   U_qs = γt·h(s) with h the static shape of eq 43, so u̇(0⁺) = −γŪ (Ū of eq 45) and
//!   κ_qs = +3εγt/((1−ε)L).
//! - [`detachment`]: the whisker leaves a contact with a given quasi-static jump
//!   (ΔU_qs, ΔU̇_qs) (eqs 12–20) and rings on the free basis; α_i, β_i of eq 14 follow with the
//!   exact damped relation β_i = (q̇_i(0) + ζω_iα_i)/ω_d,i, of which eq 16 is the ζ ≪ 1 limit.

use super::profile::{Condition, QsProfile, StaticShape};
use super::projection::{reproject, BasisRef, QsJump};
use super::{dynamic_curvature, ModalState, Propagator};
use crate::model::modes::{ExactModes, ModeBasis, ModeError, TipCondition};
use crate::model::quadrature::CompositeRule;
use crate::model::whisker::Whisker;

/// Base signals at one instant after an event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventSample {
    /// Time since the event [s].
    pub t_s: f64,
    /// Base curvature κ = κ_qs + κ_dyn [1/m].
    pub kappa_per_m: f64,
    /// dκ/dt [1/(m·s)].
    pub dkappa_per_m_s: f64,
    /// Quasi-static part κ_qs [1/m].
    pub kappa_qs_per_m: f64,
    /// Dynamic part κ_dyn [1/m].
    pub kappa_dyn_per_m: f64,
}

/// The response to an event: the post-event basis, initial modal state and quasi-static
/// evolution `U_qs(s, t) = U_qs(s, 0⁺) + t·U̇_qs(s)` (constant rate).
#[derive(Debug, Clone)]
pub struct EventResponse {
    whisker: Whisker,
    modes: ExactModes,
    basis: ModeBasis,
    initial: ModalState,
    qs_at_event: QsProfile,
    qs_rate: QsProfile,
}

impl EventResponse {
    /// The whisker.
    pub fn whisker(&self) -> &Whisker {
        &self.whisker
    }
    /// The post-event modes.
    pub fn modes(&self) -> &ExactModes {
        &self.modes
    }
    /// The post-event basis.
    pub fn basis(&self) -> &ModeBasis {
        &self.basis
    }
    /// Modal state at t = 0⁺.
    pub fn initial_state(&self) -> &ModalState {
        &self.initial
    }
    /// The quasi-static profile rate U̇_qs after the event (reduced, per second).
    pub fn quasi_static_rate(&self) -> &QsProfile {
        &self.qs_rate
    }

    /// `(κ_qs, dκ_qs/dt)` at time `t_s` after the event [1/m, 1/(m·s)].
    pub fn quasi_static(&self, t_s: f64) -> (f64, f64) {
        let l = self.whisker.cone_length_m();
        let m0 = self.qs_at_event.tuple(1.0).m;
        let m1 = self.qs_rate.tuple(1.0).m;
        (-(m0 + t_s * m1) / l, -m1 / l)
    }

    /// The base signals for a modal state at time `t_s`.
    pub fn sample(&self, t_s: f64, state: &ModalState) -> EventSample {
        let (kq, kqd) = self.quasi_static(t_s);
        let (kd, kdd) = dynamic_curvature(&self.basis, state, self.whisker.cone_length_m());
        EventSample {
            t_s,
            kappa_per_m: kq + kd,
            dkappa_per_m_s: kqd + kdd,
            kappa_qs_per_m: kq,
            kappa_dyn_per_m: kd,
        }
    }

    /// Steps the modal state with the exact propagator (no forcing: U_qs is linear in time
    /// after the event) and samples every step from t = 0 to `duration_s`.
    pub fn simulate(&self, dt_s: f64, duration_s: f64) -> Vec<EventSample> {
        let mut prop = Propagator::new();
        prop.prepare(
            &self.basis,
            self.whisker.k_s(),
            self.whisker.damping_ratio(),
            dt_s,
        );
        let steps = (duration_s / dt_s).round() as usize;
        let mut state = self.initial.clone();
        let mut out = Vec::with_capacity(steps + 1);
        out.push(self.sample(0.0, &state));
        for n in 1..=steps {
            prop.step_free(&mut state);
            out.push(self.sample(n as f64 * dt_s, &state));
        }
        out
    }

    /// The modal state at `t_s` by the closed form of eq 14 (eq 11 for the shock) from the
    /// initial state.
    pub fn closed_form_state(&self, t_s: f64) -> ModalState {
        let zeta = self.whisker.damping_ratio();
        let mut out = ModalState::zeros(self.basis.len());
        for i in 0..self.basis.len() {
            let w = self.whisker.omega_rad_s(self.basis.kappa[i]);
            let (q, qd) = super::propagator::damped_response(
                w,
                zeta,
                self.initial.q[i],
                self.initial.qd[i],
                0.0,
                t_s,
            );
            out.q[i] = q;
            out.qd[i] = qd;
        }
        out
    }

    /// The dynamic deflection `u(s) = Σ q_i V_i(s)` of a state, reduced units.
    pub fn dynamic_deflection(&self, state: &ModalState, s: f64) -> f64 {
        self.modes
            .modes
            .iter()
            .zip(&state.q)
            .map(|(m, q)| q * m.value(s))
            .sum()
    }

    /// The quasi-static deflection `U_qs(s, t)`, reduced units.
    pub fn quasi_static_deflection(&self, t_s: f64, s: f64) -> f64 {
        self.qs_at_event.value(s) + t_s * self.qs_rate.value(s)
    }

    /// `(α_i, β_i)` of eq 14: the exact damped relation `β_i = (q̇_i(0) + ζω_iα_i)/ω_d,i`.
    pub fn eq14_coefficients(&self) -> Vec<(f64, f64)> {
        let zeta = self.whisker.damping_ratio();
        (0..self.basis.len())
            .map(|i| {
                let w = self.whisker.omega_rad_s(self.basis.kappa[i]);
                let wd = w * (1.0 - zeta * zeta).sqrt();
                let a = self.initial.q[i];
                (a, (self.initial.qd[i] + zeta * w * a) / wd)
            })
            .collect()
    }
}

/// The static shape of eq 43 per unit γt: U(1) = 0, U'(1) = −1, U(ε) = 0, U''(ε) = 0.
pub fn pinned_rotation_shape(eps: f64) -> StaticShape {
    StaticShape::from_conditions([
        Condition {
            s: 1.0,
            which: 0,
            value: 0.0,
        },
        Condition {
            s: 1.0,
            which: 1,
            value: -1.0,
        },
        Condition {
            s: eps,
            which: 0,
            value: 0.0,
        },
        Condition {
            s: eps,
            which: 2,
            value: 0.0,
        },
    ])
    .expect("the pinned rotation shape is determined for 0 < ε < 1")
}

/// Ū(s) of eq 45 (per unit γ): `U̇_qs(0⁺) − U̇_qs(0⁻) = h(s) − (1 − s)`, as a profile with the
/// contact at ε.
pub fn shock_velocity_jump_shape(eps: f64) -> QsProfile {
    let h = pinned_rotation_shape(eps);
    QsProfile::with_contact(eps, h.combine(1.0, &StaticShape::linear(1.0, -1.0), -1.0))
}

/// The shock of a whisker rotating at `gamma_rad_s` against an edge at `eps`, on `n_modes`
/// pinned modes (eqs 8–11, 43–45). t = 0 is the contact; the reference line is the whisker at
/// that instant.
pub fn shock(
    whisker: &Whisker,
    eps: f64,
    gamma_rad_s: f64,
    n_modes: usize,
) -> Result<EventResponse, ModeError> {
    let free = ExactModes::solve(TipCondition::Free, whisker.s_tip(), n_modes)?;
    let free_basis = ModeBasis::from_exact(&free.modes);
    let pinned = ExactModes::solve(TipCondition::Pinned, eps, n_modes)?;
    let basis = ModeBasis::from_exact(&pinned.modes);
    // U̇_qs(0⁻) − U̇_qs(0⁺) = γ(1−s) − γh = −γŪ; U_qs itself is continuous (zero).
    let ubar = shock_velocity_jump_shape(eps);
    let jump = QsJump {
        du: QsProfile::with_contact(eps, StaticShape::default()),
        dv: ubar.scaled(-gamma_rad_s),
    };
    let before = ModalState::zeros(n_modes);
    let mut initial = ModalState::zeros(n_modes);
    let mut overlap = vec![0.0; n_modes * n_modes];
    reproject(
        BasisRef::exact(&free_basis, &free.modes),
        BasisRef::exact(&basis, &pinned.modes),
        &before,
        &jump,
        &mut initial,
        &mut overlap,
    );
    let h = pinned_rotation_shape(eps);
    Ok(EventResponse {
        whisker: *whisker,
        modes: pinned,
        basis,
        initial,
        qs_at_event: QsProfile::with_contact(eps, StaticShape::default()),
        qs_rate: QsProfile::with_contact(eps, h.combine(gamma_rad_s, &h, 0.0)),
    })
}

/// The quasi-static jump of a whisker released from an edge at `eps` after its base turned by
/// `theta_rel_rad` since first contact, still rotating at `gamma_rad_s`:
/// `ΔU_qs = θ_rel·Ū` and `ΔU̇_qs = γ·Ū` (Ū of eq 45), the bent pinned profile minus the
/// straight one.
pub fn release_from_edge(eps: f64, theta_rel_rad: f64, gamma_rad_s: f64) -> QsJump {
    let ubar = shock_velocity_jump_shape(eps);
    QsJump {
        du: ubar.scaled(theta_rel_rad),
        dv: ubar.scaled(gamma_rad_s),
    }
}

/// The detachment of a whisker from a contact with quasi-static jump `jump` (eqs 12–20), onto
/// `n_modes` free modes on `[s_tip, 1]`. `prior` is the dynamic state before the event and its
/// (exact) modes, if the whisker was still ringing; `None` means u = 0 before. After the event
/// the quasi-static motion is rigid, so κ_qs = 0.
pub fn detachment(
    whisker: &Whisker,
    prior: Option<(&ExactModes, &ModalState)>,
    jump: &QsJump,
    n_modes: usize,
) -> Result<EventResponse, ModeError> {
    let free = ExactModes::solve(TipCondition::Free, whisker.s_tip(), n_modes)?;
    let basis = ModeBasis::from_exact(&free.modes);
    let mut initial = ModalState::zeros(n_modes);
    match prior {
        Some((modes, state)) => {
            let old = ModeBasis::from_exact(&modes.modes);
            let mut overlap = vec![0.0; n_modes * old.len()];
            reproject(
                BasisRef::exact(&old, &modes.modes),
                BasisRef::exact(&basis, &free.modes),
                state,
                jump,
                &mut initial,
                &mut overlap,
            );
        }
        None => {
            let zero = ModalState::zeros(n_modes);
            let mut overlap = vec![0.0; n_modes * n_modes];
            reproject(
                BasisRef::exact(&basis, &free.modes),
                BasisRef::exact(&basis, &free.modes),
                &zero,
                jump,
                &mut initial,
                &mut overlap,
            );
        }
    }
    Ok(EventResponse {
        whisker: *whisker,
        modes: free,
        basis,
        initial,
        qs_at_event: QsProfile::default(),
        qs_rate: QsProfile::default(),
    })
}

/// `∫_ε¹ s²·f(s)·V(s) ds` by composite Gauss–Legendre quadrature in x = √s, panels scaled to
/// the mode's oscillation; the independent (quadrature) path used beside the exact projections.
pub fn project_by_quadrature(mode: &crate::model::modes::ExactMode, f: impl Fn(f64) -> f64) -> f64 {
    let a = mode.eps.sqrt();
    let panels = 8 + (2.0 * mode.kappa.sqrt() * (1.0 - a) / 1.0) as usize;
    let rule = CompositeRule::new(a, 1.0, panels, 16);
    rule.integrate(|x| {
        let s = x * x;
        2.0 * x * s * s * f(s) * mode.value(s)
    })
}
