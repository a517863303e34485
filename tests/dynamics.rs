//! Modal dynamics: the paper's shock and detachment through the basis-change machinery, against
//! the paper's numbers, the closed forms (eqs 11, 14) on an independent path, and analytic
//! properties (dt independence, completeness, energy decay).

use whisker_emu::model::dynamics::events::{
    detachment, project_by_quadrature, release_from_edge, shock, EventSample,
};
use whisker_emu::model::dynamics::profile::{QsProfile, StaticShape};
use whisker_emu::model::dynamics::projection::{
    overlap_matrix, project_jump, project_profile, BasisRef, QsJump, TupleGrid,
};
use whisker_emu::model::modes::{ExactModes, ModeBasis, ModeTable, TipCondition};
use whisker_emu::model::quadrature::CompositeRule;
use whisker_emu::model::whisker::Whisker;

const EPS: f64 = 0.2;

fn gamma() -> f64 {
    400f64.to_radians()
}

/// Ū(s) of eq 45, typed from the paper.
fn ubar_eq45(eps: f64, s: f64) -> f64 {
    eps * (1.0 - s).powi(2) * (eps - 3.0 * s + 2.0 * s * eps) / (2.0 * (1.0 - eps).powi(2) * s * s)
}

#[test]
fn shock_quasi_static_curvature_is_three_eps_gamma_t() {
    let w = Whisker::paper_reference();
    let r = shock(&w, EPS, gamma(), 8).unwrap();
    for t in [0.0, 1e-3, 5e-3, 2e-2] {
        let (k, kd) = r.quasi_static(t);
        let want = 3.0 * EPS * gamma() * t / ((1.0 - EPS) * w.cone_length_m());
        assert!(
            (k - want).abs() <= 1e-12 * want.abs().max(1.0),
            "κ_qs({t}) = {k} vs {want}"
        );
        let want_rate = 3.0 * EPS * gamma() / ((1.0 - EPS) * w.cone_length_m());
        assert!((kd / want_rate - 1.0).abs() < 1e-12);
    }
}

#[test]
fn shock_initial_velocities_are_eq_10() {
    // q̇_i(0⁺) = −γ∫s²ŪV_i (eq 10): the machinery (static shapes, concomitant projection) against
    // eq 45 typed in and integrated numerically.
    let w = Whisker::paper_reference();
    let r = shock(&w, EPS, gamma(), 16).unwrap();
    for (i, m) in r.modes().modes.iter().enumerate() {
        let want = -gamma() * project_by_quadrature(m, |s| ubar_eq45(EPS, s));
        let got = r.initial_state().qd[i];
        assert!(
            (got - want).abs() < 1e-10 * want.abs().max(1e-3),
            "mode {}: {got} vs {want}",
            i + 1
        );
        assert_eq!(r.initial_state().q[i], 0.0);
    }
}

#[test]
fn shock_propagator_matches_closed_form_eq_11() {
    let w = Whisker::paper_reference();
    let r = shock(&w, EPS, gamma(), 32).unwrap();
    let dt = 2e-5;
    let samples = r.simulate(dt, 0.01);
    let scale = samples
        .iter()
        .map(|s| s.dkappa_per_m_s.abs())
        .fold(0.0, f64::max);
    for s in samples.iter().step_by(7) {
        let c = r.sample(s.t_s, &r.closed_form_state(s.t_s));
        assert!(
            (s.kappa_per_m - c.kappa_per_m).abs() < 1e-10 * scale * 1e-2,
            "κ at {}",
            s.t_s
        );
        assert!(
            (s.dkappa_per_m_s - c.dkappa_per_m_s).abs() < 1e-10 * scale,
            "dκ/dt at {}",
            s.t_s
        );
    }
}

fn argmin_by(samples: &[EventSample], f: impl Fn(&EventSample) -> f64) -> usize {
    (0..samples.len())
        .min_by(|&a, &b| f(&samples[a]).total_cmp(&f(&samples[b])))
        .unwrap()
}

#[test]
fn shock_signature_dip_then_dkappa_peak_near_4_ms() {
    // Paper Fig 5D–E: a large negative dip of the dynamic base curvature, then dκ/dt has its slow
    // peak at τ_peak ≈ 4 ms (read off the plot; we require 3.4–4.2 ms).
    let w = Whisker::paper_reference();
    let r = shock(&w, EPS, gamma(), 64).unwrap();
    let samples = r.simulate(1e-5, 0.012);
    let dip = argmin_by(&samples, |s| s.kappa_per_m);
    let dyn_dip = argmin_by(&samples, |s| s.kappa_dyn_per_m);
    assert!(samples[dyn_dip].kappa_dyn_per_m < 0.0);
    // The dip is the first large excursion of κ_dyn: before it, κ_dyn never rises above a small
    // fraction of its depth (the first dynamic extremum is negative).
    let depth = -samples[dyn_dip].kappa_dyn_per_m;
    let before_max = samples[..dyn_dip]
        .iter()
        .map(|s| s.kappa_dyn_per_m)
        .fold(f64::MIN, f64::max);
    assert!(
        before_max < 0.05 * depth,
        "κ_dyn rose to {before_max} before its dip of −{depth}"
    );
    // The slow peak: the largest dκ/dt after the curvature dip.
    let after = &samples[dip..];
    let peak = (0..after.len())
        .max_by(|&a, &b| after[a].dkappa_per_m_s.total_cmp(&after[b].dkappa_per_m_s))
        .unwrap();
    let tau_peak_ms = after[peak].t_s * 1e3;
    assert!(
        (3.4..=4.2).contains(&tau_peak_ms),
        "τ_peak = {tau_peak_ms:.2} ms"
    );
    // It exceeds the quasi-static rate (Fig 6 inset).
    assert!(after[peak].dkappa_per_m_s > r.quasi_static(0.0).1);
    // Magnitudes of the paper's Discussion: peak curvature ~1e-3 /mm, dκ/dt up to ~1 /(mm·s).
    assert!((0.3..3.0).contains(&depth), "dip depth {depth} /m");
    assert!((0.3e3..3e3).contains(&after[peak].dkappa_per_m_s));
}

#[test]
fn shock_wave_travels_at_about_two_and_a_half_c_wave() {
    // Paper Fig 5B–C: in the frame of the whisker base, the first extremum of the deflection
    // (nearest the contact; opposite in sign to the long-time deflection) moves toward the base
    // at a nearly constant 2.54 c_wave. We track it every 0.05 ms and fit a line over
    // t ∈ [0.5, 2.0] ms: after the bump has formed at the contact (t < 0.5 ms it is still
    // accelerating out of the contact region) and before it nears the clamped base (s > 0.7).
    let w = Whisker::paper_reference();
    let g = gamma();
    let r = shock(&w, EPS, g, 64).unwrap();
    let grid: Vec<f64> = (0..=1600)
        .map(|k| EPS + (1.0 - EPS) * k as f64 / 1600.0)
        .collect();
    let mut points = Vec::new();
    for k in 10..=40 {
        let t = k as f64 * 0.05e-3;
        let st = r.closed_form_state(t);
        let d: Vec<f64> = grid
            .iter()
            .map(|&s| {
                r.quasi_static_deflection(t, s) + r.dynamic_deflection(&st, s) - g * t * (1.0 - s)
            })
            .collect();
        let first = (1..grid.len() - 1)
            .find(|&i| d[i] > d[i - 1] && d[i] >= d[i + 1])
            .expect("a first extremum");
        // It is opposite to the long-time deflection γtŪ < 0.
        assert!(d[first] > 0.0);
        points.push((t, grid[first]));
    }
    let n = points.len() as f64;
    let (mt, ms) = (
        points.iter().map(|p| p.0).sum::<f64>() / n,
        points.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = points.iter().map(|p| (p.0 - mt) * (p.1 - ms)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - mt).powi(2)).sum();
    let slope = sxy / sxx; // L per second
    let ss_res: f64 = points
        .iter()
        .map(|p| (p.1 - ms - slope * (p.0 - mt)).powi(2))
        .sum();
    let ss_tot: f64 = points.iter().map(|p| (p.1 - ms).powi(2)).sum();
    let speed = slope * w.cone_length_m() / w.c_wave_m_s();
    assert!(
        (speed / 2.54 - 1.0).abs() < 0.10,
        "wave speed {speed:.3} c_wave"
    );
    assert!(
        1.0 - ss_res / ss_tot > 0.99,
        "not nearly constant: r² = {}",
        1.0 - ss_res / ss_tot
    );
}

#[test]
fn shock_dkappa_converges_with_mode_count_after_0_2_ms() {
    // The series for dκ/dt converges slowly at early times (terms grow about linearly with the
    // mode index, damped only by e^{−ζωt}): for t ≥ 0.2 ms adding modes changes it less and less.
    let w = Whisker::paper_reference();
    let reference = shock(&w, EPS, gamma(), 64).unwrap().simulate(1e-5, 0.012);
    let peak = reference
        .iter()
        .map(|s| s.dkappa_per_m_s.abs())
        .fold(0.0, f64::max);
    let late_error = |n: usize| {
        let s = shock(&w, EPS, gamma(), n).unwrap().simulate(1e-5, 0.012);
        s.iter()
            .zip(&reference)
            .filter(|(a, _)| a.t_s >= 0.2e-3)
            .map(|(a, b)| (a.dkappa_per_m_s - b.dkappa_per_m_s).abs())
            .fold(0.0, f64::max)
            / peak
    };
    let errors: Vec<f64> = [8, 16, 32, 48].into_iter().map(late_error).collect();
    assert!(errors.windows(2).all(|e| e[1] < e[0]), "{errors:?}");
    assert!(
        errors[3] < 0.01,
        "48 vs 64 modes differ by {:.3} of the peak after 0.2 ms",
        errors[3]
    );
}

#[test]
fn halving_dt_changes_nothing_when_events_fall_on_steps() {
    let w = Whisker::paper_reference();
    let r = shock(&w, EPS, gamma(), 16).unwrap();
    let coarse = r.simulate(4e-5, 0.01);
    let fine = r.simulate(2e-5, 0.01);
    let scale = fine.iter().map(|s| s.kappa_per_m.abs()).fold(0.0, f64::max);
    let dscale = fine
        .iter()
        .map(|s| s.dkappa_per_m_s.abs())
        .fold(0.0, f64::max);
    for (i, c) in coarse.iter().enumerate() {
        let f = &fine[2 * i];
        assert!((c.t_s - f.t_s).abs() < 1e-15);
        assert!((c.kappa_per_m - f.kappa_per_m).abs() <= 1e-9 * scale);
        assert!((c.dkappa_per_m_s - f.dkappa_per_m_s).abs() <= 1e-9 * dscale);
    }
}

#[test]
fn modal_energy_decays_after_the_shock() {
    let w = Whisker::paper_reference();
    let r = shock(&w, EPS, gamma(), 16).unwrap();
    let omega: Vec<f64> = r.basis().kappa.iter().map(|&k| w.omega_rad_s(k)).collect();
    let mut last = r.initial_state().energy(&omega);
    for k in 1..200 {
        let e = r.closed_form_state(k as f64 * 5e-5).energy(&omega);
        assert!(e <= last * (1.0 + 1e-12));
        last = e;
    }
}

#[test]
fn detachment_initial_state_is_the_projection_of_the_jump() {
    // Eqs 12–16: α_i = ∫s²ΔU_qs V_i and q̇_i(0) = ∫s²ΔU̇_qs V_i over the free whisker
    // [s_tip, 1], ΔU continued straight beyond the contact; compared with quadrature of the
    // jump typed from eq 45 (ΔU = θ_rel·Ū, ΔU̇ = γ·Ū for a release from a pinned edge).
    let w = Whisker::paper_reference();
    let theta_rel = gamma() * 0.01;
    let jump = release_from_edge(EPS, theta_rel, gamma());
    let d = detachment(&w, None, &jump, 16).unwrap();
    let straight = |s: f64| {
        if s >= EPS {
            ubar_eq45(EPS, s)
        } else {
            let h = 1e-6;
            let slope = (ubar_eq45(EPS, EPS + h) - ubar_eq45(EPS, EPS)) / h;
            let slope2 = (ubar_eq45(EPS, EPS + 2.0 * h) - ubar_eq45(EPS, EPS)) / (2.0 * h);
            ubar_eq45(EPS, EPS) + (2.0 * slope - slope2) * (s - EPS)
        }
    };
    for (i, m) in d.modes().modes.iter().enumerate() {
        // Split the quadrature at the contact, where ΔU has a shear discontinuity.
        let a = |lo: f64, hi: f64| {
            let rule = CompositeRule::new(lo.sqrt(), hi.sqrt(), 40, 16);
            rule.integrate(|x| 2.0 * x * x.powi(4) * straight(x * x) * m.value(x * x))
        };
        let proj = a(w.s_tip(), EPS) + a(EPS, 1.0);
        let (alpha, qd0) = (d.initial_state().q[i], d.initial_state().qd[i]);
        assert!(
            (alpha - theta_rel * proj).abs() < 1e-7 * (theta_rel * proj).abs().max(1e-6),
            "α_{}",
            i + 1
        );
        assert!(
            (qd0 - gamma() * proj).abs() < 1e-7 * (gamma() * proj).abs().max(1e-4),
            "q̇_{}(0)",
            i + 1
        );
    }
}

#[test]
fn detachment_preserves_the_profile_and_matches_eq_14() {
    let w = Whisker::paper_reference();
    let jump = release_from_edge(EPS, gamma() * 0.01, gamma());
    // Continuity (eq 12): Σα_iV_i → ΔU_qs on [s_tip, 1] as modes are added.
    let mut errors = Vec::new();
    for n in [8, 16, 32] {
        let d = detachment(&w, None, &jump, n).unwrap();
        let (mut num, mut den) = (0.0, 0.0);
        for k in 0..=400 {
            let s = w.s_tip() + (1.0 - w.s_tip()) * k as f64 / 400.0;
            let (u, du) = (d.dynamic_deflection(d.initial_state(), s), jump.du.value(s));
            num += s * s * (u - du).powi(2);
            den += s * s * du * du;
        }
        errors.push((num / den).sqrt());
    }
    assert!(errors.windows(2).all(|e| e[1] < 0.5 * e[0]), "{errors:?}");
    assert!(errors[2] < 1e-4, "{errors:?}");
    // The propagator against eq 14 with the exact damped β.
    let d = detachment(&w, None, &jump, 16).unwrap();
    let zeta = w.damping_ratio();
    let coeffs = d.eq14_coefficients();
    for s in d.simulate(2e-5, 0.01).iter().step_by(11) {
        let mut k = 0.0;
        for (i, &(a, b)) in coeffs.iter().enumerate() {
            let om = w.omega_rad_s(d.basis().kappa[i]);
            let wd = om * (1.0 - zeta * zeta).sqrt();
            let q = (a * (wd * s.t_s).cos() + b * (wd * s.t_s).sin()) * (-zeta * om * s.t_s).exp();
            k -= q * d.basis().at_base[i].m / w.cone_length_m();
        }
        assert!(
            (s.kappa_per_m - k).abs() < 1e-9 * k.abs().max(1e-3),
            "t = {}",
            s.t_s
        );
        assert_eq!(s.kappa_qs_per_m, 0.0);
    }
}

#[test]
fn eq_16_is_the_small_damping_limit_of_the_exact_relation() {
    let mut p = *Whisker::paper_reference().params();
    let jump = release_from_edge(EPS, gamma() * 0.01, gamma());
    // β_i = (q̇_i(0) + ζω_iα_i)/ω_d,i vs eq 16's q̇_i(0)/ω_i: they differ by ≈ ζω_iα_i/q̇_i(0)
    // (here α/q̇ = θ_rel/γ = 10 ms), which vanishes with ζ and is large for ζ = 0.1.
    for zeta in [1e-7, 0.1] {
        p.damping_ratio = zeta;
        let w = Whisker::new(p).unwrap();
        let d = detachment(&w, None, &jump, 8).unwrap();
        for (i, &(alpha, beta)) in d.eq14_coefficients().iter().enumerate() {
            let om = w.omega_rad_s(d.basis().kappa[i]);
            let qd0 = d.initial_state().qd[i];
            let beta16 = qd0 / om; // eq 16
            let predicted = (1.0 + zeta * om * alpha / qd0) / (1.0 - zeta * zeta).sqrt() - 1.0;
            let diff = beta / beta16 - 1.0;
            assert!(
                (diff - predicted).abs() < 1e-9 * predicted.abs().max(1e-6),
                "ζ = {zeta}, mode {}: {diff} vs {predicted}",
                i + 1
            );
            if zeta == 0.1 {
                assert!(
                    diff.abs() > 0.05,
                    "the exact relation matters at ζ = 0.1: {diff}"
                );
            } else {
                assert!(diff.abs() < 1e-3);
            }
        }
    }
}

#[test]
fn detachment_carries_a_ringing_state_across() {
    // A shock, 3 ms of ringing, then release: the machinery projects the pinned modes (continued
    // straight beyond ε) onto the free ones. The projected dynamic displacement must reproduce
    // the pinned one on [ε, 1] and its straight continuation below.
    let w = Whisker::paper_reference();
    let t = 3e-3;
    let n = 24;
    let s = shock(&w, EPS, gamma(), n).unwrap();
    let state = s.closed_form_state(t);
    let no_jump = Default::default();
    let d = detachment(&w, Some((s.modes(), &state)), &no_jump, 48).unwrap();
    let u_before = |x: f64| {
        if x >= EPS {
            s.dynamic_deflection(&state, x)
        } else {
            let (v, dv) = s
                .modes()
                .modes
                .iter()
                .zip(&state.q)
                .fold((0.0, 0.0), |acc, (m, q)| {
                    let tpl = m.tuple(EPS);
                    (acc.0 + q * tpl.v, acc.1 + q * tpl.dv)
                });
            v + dv * (x - EPS)
        }
    };
    let (mut num, mut den) = (0.0, 0.0);
    for k in 0..=400 {
        let x = w.s_tip() + (1.0 - w.s_tip()) * k as f64 / 400.0;
        let (a, b) = (d.dynamic_deflection(d.initial_state(), x), u_before(x));
        num += x * x * (a - b).powi(2);
        den += x * x * b * b;
    }
    assert!(
        (num / den).sqrt() < 1e-3,
        "relative L² error {}",
        (num / den).sqrt()
    );
}

#[test]
fn overlaps_match_quadrature() {
    // Exact bases: pinned and clamped at the same ε, a free basis on a longer domain (straight
    // continuation), and a shorter one.
    let cases = [
        (TipCondition::Pinned, 0.2, TipCondition::Clamped, 0.2),
        (TipCondition::Pinned, 0.2, TipCondition::Free, 0.05),
        (TipCondition::Free, 0.05, TipCondition::Pinned, 0.2),
        (TipCondition::Clamped, 0.15, TipCondition::Clamped, 0.25),
    ];
    for (co, eo, cn, en) in cases {
        let old = ExactModes::solve(co, eo, 12).unwrap();
        let new = ExactModes::solve(cn, en, 12).unwrap();
        let (bo, bn) = (
            ModeBasis::from_exact(&old.modes),
            ModeBasis::from_exact(&new.modes),
        );
        let mut p = vec![0.0; 144];
        overlap_matrix(
            BasisRef::exact(&bo, &old.modes),
            BasisRef::exact(&bn, &new.modes),
            &mut p,
        );
        for (i, b) in new.modes.iter().enumerate() {
            for (j, a) in old.modes.iter().enumerate() {
                let ext = |s: f64| {
                    if s >= eo {
                        a.value(s)
                    } else {
                        let t = a.tuple(eo);
                        t.v + t.dv * (s - eo)
                    }
                };
                // Split at the old ε, where the continuation has a curvature jump.
                let part = |lo: f64, hi: f64| {
                    CompositeRule::new(lo.sqrt(), hi.sqrt(), 60, 16)
                        .integrate(|x| 2.0 * x.powi(5) * ext(x * x) * b.value(x * x))
                };
                let quad = if en < eo {
                    part(en, eo) + part(eo, 1.0)
                } else {
                    part(en, 1.0)
                };
                let got = p[i * 12 + j];
                assert!(
                    (got - quad).abs() < 1e-9,
                    "{co}({eo})→{cn}({en}) [{i},{j}]: {got} vs {quad}"
                );
            }
        }
    }
}

#[test]
fn nearly_degenerate_overlaps_use_the_exact_family() {
    // Two pinned bases a hair apart: the same-index overlaps are ≈ 1 and the plain ratio formula
    // would divide two tiny numbers. The result must match quadrature.
    let (e1, e2) = (0.2, 0.2 + 1e-7);
    let old = ExactModes::solve(TipCondition::Pinned, e1, 6).unwrap();
    let new = ExactModes::solve(TipCondition::Pinned, e2, 6).unwrap();
    let (bo, bn) = (
        ModeBasis::from_exact(&old.modes),
        ModeBasis::from_exact(&new.modes),
    );
    let mut p = vec![0.0; 36];
    overlap_matrix(
        BasisRef::exact(&bo, &old.modes),
        BasisRef::exact(&bn, &new.modes),
        &mut p,
    );
    for i in 0..6 {
        let quad = project_by_quadrature(&new.modes[i], |s| old.modes[i].value(s));
        assert!(
            (p[i * 6 + i] - quad).abs() < 1e-9,
            "mode {}: {} vs {quad}",
            i + 1,
            p[i * 6 + i]
        );
        assert!((p[i * 6 + i] - 1.0).abs() < 1e-5);
    }
}

#[test]
fn table_bases_project_like_exact_ones() {
    // A drift of ε within a contact (table bases, local Taylor evaluation) against exact modes.
    let table = ModeTable::build(
        TipCondition::Clamped,
        8,
        0.05,
        0.5,
        ModeTable::DEFAULT_SPACING,
    )
    .unwrap();
    for (e1, e2) in [(0.2, 0.203), (0.2, 0.197)] {
        let (t1, t2) = (table.basis(e1, 8), table.basis(e2, 8));
        let (x1, x2) = (
            ExactModes::solve(TipCondition::Clamped, e1, 8).unwrap(),
            ExactModes::solve(TipCondition::Clamped, e2, 8).unwrap(),
        );
        let (b1, b2) = (
            ModeBasis::from_exact(&x1.modes),
            ModeBasis::from_exact(&x2.modes),
        );
        let (mut pt, mut px) = (vec![0.0; 64], vec![0.0; 64]);
        overlap_matrix(BasisRef::table(&t1), BasisRef::table(&t2), &mut pt);
        overlap_matrix(
            BasisRef::exact(&b1, &x1.modes),
            BasisRef::exact(&b2, &x2.modes),
            &mut px,
        );
        for (a, b) in pt.iter().zip(&px) {
            assert!((a - b).abs() < 1e-7, "{e1}→{e2}: table {a} vs exact {b}");
        }
    }
}

/// A jump's two profiles projected at once: the same bits as one at a time, whether they split
/// at one point (each mode's shape there evaluated once) or not.
#[test]
fn a_jump_projects_as_its_two_profiles() {
    let table = ModeTable::build(
        TipCondition::Pinned,
        8,
        0.05,
        0.5,
        ModeTable::DEFAULT_SPACING,
    )
    .unwrap();
    let basis = table.basis(0.2, 8);
    let b = BasisRef::table(&basis);
    let shape = StaticShape {
        c: [0.01, -0.03, 0.004, -0.0005],
    };
    for (su, sv) in [(0.23, 0.23), (0.23, 0.26), (0.1, 0.1)] {
        let jump = QsJump {
            du: QsProfile::with_contact(su, shape),
            dv: QsProfile::with_contact(
                sv,
                StaticShape {
                    c: [-2.0, 3.0, 0.5, 0.1],
                },
            ),
        };
        let (mut u1, mut v1, mut u2, mut v2) = ([0.0; 8], [0.0; 8], [0.0; 8], [0.0; 8]);
        project_profile(b, &jump.du, &mut u1);
        project_profile(b, &jump.dv, &mut v1);
        project_jump(b, &jump, &mut u2, &mut v2);
        assert_eq!((u1, v1), (u2, v2), "splits {su}, {sv}");
        assert!(u1.iter().any(|x| *x != 0.0) && v1.iter().any(|x| *x != 0.0));
    }
}

#[test]
fn shock_response_is_linear_in_the_rotation_rate() {
    // Eq 11 is proportional to γ (Fig 6: the peak amplitude scales linearly with γ).
    let w = Whisker::paper_reference();
    let a = shock(&w, EPS, gamma(), 8).unwrap().simulate(5e-5, 0.005);
    let b = shock(&w, EPS, 2.0 * gamma(), 8)
        .unwrap()
        .simulate(5e-5, 0.005);
    for (x, y) in a.iter().zip(&b) {
        assert!(
            (2.0 * x.kappa_per_m - y.kappa_per_m).abs() <= 1e-12 * y.kappa_per_m.abs().max(1.0)
        );
        assert!(
            (2.0 * x.dkappa_per_m_s - y.dkappa_per_m_s).abs()
                <= 1e-12 * y.dkappa_per_m_s.abs().max(1.0)
        );
    }
}

/// The free modes' tuple grid (Taylor steps from the nearest node) against their Bessel form,
/// over the whole whisker, for 16 modes; and a first-contact overlap computed either way.
#[test]
fn tuple_grid_matches_the_exact_modes() {
    let tip = 0.05;
    let free = ExactModes::solve(TipCondition::Free, tip, 16).unwrap();
    let grid = TupleGrid::new(&free.modes, tip);
    let mut worst: f64 = 0.0;
    for k in 0..=400 {
        let s = tip + (1.0 - tip) * k as f64 / 400.0 * 0.999_7 + 1.3e-4;
        for (i, m) in free.modes.iter().enumerate() {
            let (a, b) = (grid.at(i, s).as_array(), m.tuple(s).as_array());
            // Scale: the mode's size there (its tuple components mix units of s).
            let scale = b.iter().fold(0.0f64, |x, v| x.max(v.abs())).max(1e-3);
            for c in 0..4 {
                worst = worst.max((a[c] - b[c]).abs() / scale);
            }
        }
    }
    assert!(worst < 1e-9, "grid vs Bessel: {worst:e}");
    let fb = ModeBasis::from_exact(&free.modes);
    let pinned = ExactModes::solve(TipCondition::Pinned, 0.23, 16).unwrap();
    let pb = ModeBasis::from_exact(&pinned.modes);
    let (mut o1, mut o2) = (vec![0.0; 256], vec![0.0; 256]);
    overlap_matrix(
        BasisRef::exact(&fb, &free.modes),
        BasisRef::exact(&pb, &pinned.modes),
        &mut o1,
    );
    overlap_matrix(
        BasisRef::gridded(&fb, &free.modes, &grid),
        BasisRef::exact(&pb, &pinned.modes),
        &mut o2,
    );
    for (a, b) in o1.iter().zip(&o2) {
        assert!((a - b).abs() < 1e-9 * (1.0 + a.abs()), "{a} vs {b}");
    }
}
