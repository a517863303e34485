//! Per-whisker cost of the modal dynamics: one step (propagator + base-curvature output) and a
//! basis change (table interpolation, propagator coefficients, reprojection).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use whisker_emu::model::dynamics::events::release_from_edge;
use whisker_emu::model::dynamics::projection::{reproject, BasisRef, QsJump};
use whisker_emu::model::dynamics::{dynamic_curvature, ModalState, Propagator};
use whisker_emu::model::modes::{ExactModes, ModeBasis, ModeTable, TipCondition};
use whisker_emu::model::whisker::Whisker;

fn seeded_state(n: usize) -> ModalState {
    let mut s = ModalState::zeros(n);
    for i in 0..n {
        s.q[i] = 1e-6 * (i as f64 + 1.0).recip();
        s.qd[i] = 1e-3 * ((i * 7919) % 13) as f64;
    }
    s
}

fn step(c: &mut Criterion) {
    let w = Whisker::paper_reference();
    let dt = 1.0 / 20_000.0;
    let mut group = c.benchmark_group("whisker_step");
    for n in [5usize, 8, 16] {
        let modes = ExactModes::solve(TipCondition::Pinned, 0.2, n).unwrap();
        let basis = ModeBasis::from_exact(&modes.modes);
        let mut prop = Propagator::new();
        prop.prepare(&basis, w.k_s(), w.damping_ratio(), dt);
        let mut state = seeded_state(n);
        group.bench_with_input(BenchmarkId::new("free_of_forcing", n), &n, |b, _| {
            b.iter(|| {
                prop.step_free(&mut state);
                black_box(dynamic_curvature(&basis, &state, w.cone_length_m()))
            })
        });
        let f0: Vec<f64> = (0..n).map(|i| 0.1 * i as f64).collect();
        let f1: Vec<f64> = (0..n).map(|i| 0.1 * i as f64 + 0.01).collect();
        group.bench_with_input(BenchmarkId::new("forced", n), &n, |b, _| {
            b.iter(|| {
                prop.step(&mut state, black_box(&f0), black_box(&f1));
                black_box(dynamic_curvature(&basis, &state, w.cone_length_m()))
            })
        });
    }
    group.finish();
}

fn basis_change(c: &mut Criterion) {
    let w = Whisker::paper_reference();
    let dt = 1.0 / 20_000.0;
    let mut group = c.benchmark_group("basis_change");
    for n in [5usize, 8, 16] {
        let pinned = ModeTable::build(
            TipCondition::Pinned,
            n,
            0.05,
            0.9,
            ModeTable::DEFAULT_SPACING,
        )
        .unwrap();
        let free = ExactModes::solve(TipCondition::Free, w.s_tip(), n).unwrap();
        let free_basis = ModeBasis::from_exact(&free.modes);
        let state = seeded_state(n);
        let mut out = ModalState::zeros(n);
        let mut overlap = vec![0.0; n * n];
        let mut next = ModeBasis::with_capacity(TipCondition::Pinned, n);
        let mut prop = Propagator::new();
        let jump = release_from_edge(0.2, 0.0, 0.0);
        let shock_jump = QsJump {
            du: jump.du,
            dv: jump.dv.scaled(-7.0),
        };
        // Contact: free (exact) → pinned at ε from the table, then the new step coefficients.
        group.bench_with_input(BenchmarkId::new("contact_free_to_pinned", n), &n, |b, _| {
            b.iter(|| {
                pinned.basis_into(black_box(0.2137), n, &mut next);
                reproject(
                    BasisRef::exact(&free_basis, &free.modes),
                    BasisRef::table(&next),
                    &state,
                    &shock_jump,
                    &mut out,
                    &mut overlap,
                );
                prop.prepare(&next, w.k_s(), w.damping_ratio(), dt);
                black_box(out.q[0])
            })
        });
        // Drift of ε during a contact: pinned (table) → pinned (table), Taylor evaluation.
        let old = pinned.basis(0.2137, n);
        group.bench_with_input(BenchmarkId::new("drift_pinned", n), &n, |b, _| {
            b.iter(|| {
                pinned.basis_into(black_box(0.2157), n, &mut next);
                reproject(
                    BasisRef::table(&old),
                    BasisRef::table(&next),
                    &state,
                    &QsJump::default(),
                    &mut out,
                    &mut overlap,
                );
                prop.prepare(&next, w.k_s(), w.damping_ratio(), dt);
                black_box(out.q[0])
            })
        });
    }
    group.finish();
}

criterion_group!(benches, step, basis_change);
criterion_main!(benches);
