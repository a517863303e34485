//! The interpolated mode table against exact modes at the worst place for interpolation, cell
//! midpoints, for all 64 modes.

use whisker_emu::model::modes::{ExactModes, ModeTable, TipCondition};

#[test]
fn interpolation_meets_the_stated_accuracy() {
    let (lo, hi) = (0.01, 0.9);
    for cond in TipCondition::ALL {
        let table = ModeTable::build(cond, 64, lo, hi, ModeTable::DEFAULT_SPACING).unwrap();
        let logit = |e: f64| (e / (1.0 - e)).ln();
        let cells = table.nodes() - 1;
        let du = (logit(hi) - logit(lo)) / cells as f64;
        let mut worst: f64 = 0.0;
        for c in (0..cells).step_by(23) {
            let u = logit(lo) + (c as f64 + 0.5) * du;
            let eps = 1.0 / (1.0 + (-u).exp());
            let basis = table.basis(eps, 64);
            let exact = ExactModes::solve(cond, eps, 64).unwrap();
            for (i, m) in exact.modes.iter().enumerate() {
                let (t, b) = (m.tuple(eps).as_array(), m.tuple(1.0));
                let got = basis.at_eps[i].as_array();
                let mut errs = vec![
                    (basis.kappa[i] / m.kappa - 1.0).abs(),
                    (basis.at_base[i].m / b.m - 1.0).abs(),
                    (basis.at_base[i].w / b.w - 1.0).abs(),
                ];
                for q in cond.carried() {
                    errs.push((got[q] / t[q] - 1.0).abs());
                }
                for q in cond.vanishing() {
                    assert_eq!(got[q], 0.0);
                }
                worst = errs.into_iter().fold(worst, f64::max);
            }
        }
        println!("{cond}: worst relative error {worst:.2e}");
        assert!(
            worst < ModeTable::NOMINAL_ACCURACY,
            "{cond}: worst relative error {worst:.2e}"
        );
    }
}

#[test]
fn table_nodes_are_exact() {
    let table = ModeTable::build(TipCondition::Pinned, 8, 0.05, 0.5, 0.05).unwrap();
    let b = table.basis(0.05, 8);
    let x = ExactModes::solve(TipCondition::Pinned, 0.05, 8).unwrap();
    for (k, m) in b.kappa.iter().zip(&x.modes) {
        assert!((k / m.kappa - 1.0).abs() < 1e-14);
    }
}

#[test]
fn out_of_range_contacts_are_clamped_to_the_table() {
    let table = ModeTable::build(TipCondition::Clamped, 4, 0.1, 0.4, 0.05).unwrap();
    assert_eq!(table.basis(0.01, 4).eps, 0.1);
    assert_eq!(table.basis(0.9, 4).eps, 0.4);
    assert!(ModeTable::build(TipCondition::Clamped, 4, 0.4, 0.1, 0.05).is_err());
    assert!(ModeTable::build(TipCondition::Clamped, 0, 0.1, 0.4, 0.05).is_err());
    assert!(ModeTable::build(TipCondition::Clamped, 65, 0.1, 0.4, 0.05).is_err());
}
