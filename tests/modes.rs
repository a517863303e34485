//! The eigenmodes of the tapered whisker against the paper's numbers, analytic limits and an
//! independent discretization.

use whisker_emu::model::modes::spectral::spectral_eigenvalues;
use whisker_emu::model::modes::{ExactModes, TipCondition};
use whisker_emu::model::quadrature::CompositeRule;
use whisker_emu::model::whisker::{Whisker, WhiskerParams};

/// ∫_ε¹ f(s) ds with Gauss–Legendre panels uniform in x = √s, fine enough for mode `kappa`.
fn integrate(eps: f64, kappa: f64, f: impl Fn(f64) -> f64) -> f64 {
    let a = eps.sqrt();
    let panels = 8 + (2.0 * kappa.sqrt() * (1.0 - a)) as usize;
    CompositeRule::new(a, 1.0, panels, 16).integrate(|x| 2.0 * x * f(x * x))
}

#[test]
fn complete_cone_gives_the_classical_clamped_free_eigenvalues() {
    // ε → 0 with a free tip: the clamped–free complete cone, κ = 8.71926, 21.1457, 38.4538.
    // Agreement to the last digit quoted (half a unit).
    let modes = ExactModes::solve(TipCondition::Free, 1e-8, 3).unwrap();
    for (m, (want, half_unit)) in
        modes
            .modes
            .iter()
            .zip([(8.71926, 5e-6), (21.1457, 5e-5), (38.4538, 5e-5)])
    {
        assert!(
            (m.kappa - want).abs() <= half_unit,
            "κ = {} vs {want}",
            m.kappa
        );
    }
    // Hence the fundamental f_FRF = κ₁/(2πk) = 1.39/k (eq 3 and below).
    assert!((modes.modes[0].kappa / (2.0 * std::f64::consts::PI) - 1.39).abs() < 0.005);
}

/// Hartmann et al. (2003) whisker as re-analysed in the paper's Methods.
fn hartmann() -> Whisker {
    Whisker::new(WhiskerParams {
        length_m: 0.053,
        base_radius_m: 105e-6,
        tip_radius_m: 5.5e-6,
        youngs_modulus_pa: 3.02e9,
        density_kg_m3: 1140.0,
        damping_ratio: 0.15,
    })
    .unwrap()
}

/// The paper rounds ε = r_tip/b = 5.5/105 = 0.0524 to 0.05 ("Assuming a conical shape, this
/// yields ε = r_tip/b = 0.05"); its numbers are for that value. (At the unrounded 0.0524 the
/// frequencies still agree to 1 % but the second prefactor is 6.21, 4.5 % below 6.5.)
const HARTMANN_EPS: f64 = 0.05;

#[test]
fn hartmann_resonance_frequencies() {
    let w = hartmann();
    let modes = ExactModes::solve(TipCondition::Free, HARTMANN_EPS, 3).unwrap();
    for (m, want) in modes.modes.iter().zip([37.9, 93.4, 175.4]) {
        let f = w.frequency_hz(m.kappa);
        assert!((f / want - 1.0).abs() < 0.01, "f = {f:.2} Hz vs {want} Hz");
    }
}

#[test]
fn hartmann_tip_response_prefactors_and_completeness() {
    let eps = HARTMANN_EPS;
    let modes = ExactModes::solve(TipCondition::Free, eps, 64).unwrap();
    // V_i(ε)·∫s²V_i (eq 24) for the first three modes: 3.7, 6.5, 7.6 (by quadrature).
    let prefactor = |i: usize| {
        let m = &modes.modes[i];
        m.value(eps) * integrate(eps, m.kappa, |s| s * s * m.value(s))
    };
    for (i, want) in [3.7, 6.5, 7.6].into_iter().enumerate() {
        let p = prefactor(i).abs();
        assert!(
            (p / want - 1.0).abs() < 0.03,
            "mode {}: |V(ε)∫s²V| = {p:.3} vs {want}",
            i + 1
        );
    }
    // Σ_i V_i(ε)∫s²V_i is the modal expansion of the constant 1 evaluated at the tip: it tends to
    // 1 as modes are added (completeness). ∫s²V_i by the exact projection W_i(1)/κ_i². The
    // constant violates the clamped base condition, so the series converges slowly and
    // alternately (terms ~ 1/i): 1 lies between consecutive partial sums, the terms shrink, and
    // the mean of consecutive partial sums closes in on 1.
    let term = |i: usize| {
        let m = &modes.modes[i];
        m.value(eps) * m.tuple(1.0).w / (m.kappa * m.kappa)
    };
    let partial: Vec<f64> = (0..64)
        .scan(0.0, |acc, i| {
            *acc += term(i);
            Some(*acc)
        })
        .collect();
    for n in 2..63 {
        let (lo, hi) = (
            partial[n].min(partial[n + 1]),
            partial[n].max(partial[n + 1]),
        );
        assert!(
            lo < 1.0 && 1.0 < hi,
            "1 is not between S_{} = {} and S_{} = {}",
            n + 1,
            partial[n],
            n + 2,
            partial[n + 1]
        );
        if n >= 3 {
            // (the first four grow: 3.6, 6.3, 7.7, 7.9 — the paper's point about eq 24)
            assert!(
                term(n + 1).abs() < term(n).abs(),
                "terms do not decrease at {}",
                n + 2
            );
        }
    }
    let mean_error = |n: usize| (0.5 * (partial[n - 1] + partial[n - 2]) - 1.0).abs();
    let errors: Vec<f64> = [8, 16, 32, 64].iter().map(|&n| mean_error(n)).collect();
    assert!(
        errors.windows(2).all(|e| e[1] < e[0]),
        "no convergence to 1: {errors:?}"
    );
    assert!(errors[3] < 0.005, "64 modes: |S̄ − 1| = {}", errors[3]);
    // The projection by boundary values equals the quadrature.
    for i in 0..8 {
        assert!((term(i) - prefactor(i)).abs() < 1e-10 * prefactor(i).abs().max(1.0));
    }
}

#[test]
fn exact_and_spectral_methods_agree() {
    for cond in TipCondition::ALL {
        for eps in [0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3] {
            let exact = ExactModes::solve(cond, eps, 8).unwrap().kappas();
            let spectral = spectral_eigenvalues(cond, eps, 8, 56).unwrap();
            for (i, (a, b)) in exact.iter().zip(&spectral).enumerate() {
                assert!(
                    (a / b - 1.0).abs() < 1e-9,
                    "{cond} ε={eps} κ{}: exact {a} vs spectral {b}",
                    i + 1
                );
            }
        }
    }
}

#[test]
fn spectral_method_converges() {
    // The independent method is itself converged: raising its degree changes nothing.
    for cond in TipCondition::ALL {
        let lo = spectral_eigenvalues(cond, 0.05, 8, 48).unwrap();
        let hi = spectral_eigenvalues(cond, 0.05, 8, 72).unwrap();
        for (a, b) in lo.iter().zip(&hi) {
            assert!((a / b - 1.0).abs() < 1e-11, "{cond}: {a} vs {b}");
        }
    }
}

#[test]
fn modes_are_orthonormal() {
    for cond in TipCondition::ALL {
        for eps in [0.01, 0.1, 0.3] {
            let modes = ExactModes::solve(cond, eps, 16).unwrap();
            for (i, a) in modes.modes.iter().enumerate() {
                for b in &modes.modes[..=i] {
                    let kmax = a.kappa.max(b.kappa);
                    let g = integrate(eps, kmax, |s| s * s * a.value(s) * b.value(s));
                    let want = if a.kappa == b.kappa { 1.0 } else { 0.0 };
                    assert!(
                        (g - want).abs() < 1e-10,
                        "{cond} ε={eps}: ⟨V(κ={}), V(κ={})⟩ = {g}",
                        a.kappa,
                        b.kappa
                    );
                }
            }
        }
    }
}

#[test]
fn shapes_satisfy_the_mode_equation() {
    // Finite differences of the evaluated shape values: V' = dV/ds, V'' = d(V')/ds,
    // (s⁴V'')' = d(s⁴V'')/ds and the equation itself, d((s⁴V'')')/ds = κ²s²V.
    let h = 1e-4;
    let d = |f: &dyn Fn(f64) -> f64, s: f64| {
        (f(s - 2.0 * h) - 8.0 * f(s - h) + 8.0 * f(s + h) - f(s + 2.0 * h)) / (12.0 * h)
    };
    for cond in TipCondition::ALL {
        let eps = 0.12;
        let modes = ExactModes::solve(cond, eps, 12).unwrap();
        for m in &modes.modes {
            let scale = |s: f64| {
                let t = m.tuple(s);
                (t.v.abs(), t.dv.abs(), t.m.abs() + t.w.abs() * s)
            };
            for k in 1..20 {
                let s = eps + (1.0 - eps) * k as f64 / 20.0;
                let t = m.tuple(s);
                let (sv, _, sm) = scale(s);
                let vmax = (0..=50)
                    .map(|j| m.value(eps + (1.0 - eps) * j as f64 / 50.0).abs())
                    .fold(0.0, f64::max);
                let wave = (m.kappa / s).sqrt();
                let dv = d(&|x| m.value(x), s);
                assert!(
                    (dv - t.dv).abs() < 1e-7 * vmax * wave,
                    "{cond} κ={} s={s}: V' {dv} vs {}",
                    m.kappa,
                    t.dv
                );
                let d2 = d(&|x| m.tuple(x).dv, s);
                assert!(
                    (d2 - t.d2v(s)).abs() < 1e-7 * vmax * wave * wave,
                    "{cond} κ={} s={s}: V''",
                    m.kappa
                );
                let dm = d(&|x| m.tuple(x).m, s);
                assert!(
                    (dm - t.w).abs() < 1e-7 * (sm * wave + t.w.abs()),
                    "{cond} κ={} s={s}: M'",
                    m.kappa
                );
                let dw = d(&|x| m.tuple(x).w, s);
                let rhs = m.kappa * m.kappa * s * s * t.v;
                let tol = 1e-7 * m.kappa * m.kappa * s * s * vmax.max(sv);
                assert!(
                    (dw - rhs).abs() < tol,
                    "{cond} κ={} s={s}: residual {} (tol {tol})",
                    m.kappa,
                    dw - rhs
                );
            }
        }
    }
}

#[test]
fn sixty_four_modes_for_every_condition() {
    for cond in TipCondition::ALL {
        for eps in [0.01, 0.2, 0.6] {
            let modes = ExactModes::solve(cond, eps, 64).unwrap();
            let k = modes.kappas();
            assert_eq!(k.len(), 64);
            assert!(k.windows(2).all(|p| p[1] > p[0]));
            // Asymptotically consecutive √κ are π/(2(1−√ε)) apart.
            let spacing = k[63].sqrt() - k[62].sqrt();
            let asym = std::f64::consts::PI / (2.0 * (1.0 - eps.sqrt()));
            assert!(
                (spacing / asym - 1.0).abs() < 0.02,
                "{cond} ε={eps}: spacing {spacing} vs {asym}"
            );
            // The last mode is still normalized (the scaled determinant stays well conditioned).
            let last = &modes.modes[63];
            let n = integrate(eps, last.kappa, |s| s * s * last.value(s).powi(2));
            assert!((n - 1.0).abs() < 1e-9, "{cond} ε={eps}: ∫s²V₆₄² = {n}");
        }
    }
}

#[test]
fn frequencies_rise_as_the_contact_moves_to_the_base() {
    // Paper Fig 4C: κ₁, κ₂ of the pinned condition increase with ε; the clamped ones lie above.
    let mut last = [0.0, 0.0];
    for k in 1..=20 {
        let eps = 0.01 * k as f64;
        let p = ExactModes::solve(TipCondition::Pinned, eps, 2)
            .unwrap()
            .kappas();
        let c = ExactModes::solve(TipCondition::Clamped, eps, 2)
            .unwrap()
            .kappas();
        assert!(p[0] > last[0] && p[1] > last[1]);
        assert!(c[0] > p[0] && c[1] > p[1]);
        last = [p[0], p[1]];
    }
}
