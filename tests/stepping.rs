//! Shortcuts that must not change a bit: whole steps taken in runs
//! (`WhiskerSim::whole_steps_quiet`) against the same ticks taken one at a time, and basis
//! changes read from memory against derived again.

use std::sync::Arc;

use whisker_emu::model::contact::Obstacle;
use whisker_emu::model::drive::{BaseMotion, Drive};
use whisker_emu::model::simulation::{
    ModeBank, PhaseKind, Scene, SimParams, Tick, WhiskerSample, WhiskerSetup, WhiskerSim,
};
use whisker_emu::model::whisker::{Whisker, WhiskerParams};

fn whisker() -> Whisker {
    Whisker::new(WhiskerParams {
        length_m: 28.5e-3,
        base_radius_m: 36.5e-6,
        tip_radius_m: 1.8e-6,
        youngs_modulus_pa: 3e9,
        density_kg_m3: 1140.0,
        damping_ratio: 0.1,
    })
    .unwrap()
}

fn sim(bank: &Arc<ModeBank>) -> WhiskerSim {
    sim_with(bank, SimParams::default())
}

fn sim_with(bank: &Arc<ModeBank>, params: SimParams) -> WhiskerSim {
    let setup = WhiskerSetup {
        name: "C1".into(),
        whisker: whisker(),
        base_offset_m: [0.0, 0.0],
        rest_angle_rad: 60f64.to_radians(),
        curvature_per_m: 10.0,
        plane_height_m: 0.0,
        mirrored: false,
    };
    WhiskerSim::new(setup, params, bank.clone())
}

fn bits(s: &WhiskerSample) -> Vec<u64> {
    [
        s.kappa_per_m,
        s.dkappa_per_m_s,
        s.moment_nm,
        s.kappa_qs_per_m,
        s.contact_s,
        s.force_n[0],
        s.force_n[1],
        s.base_angle_rad,
    ]
    .iter()
    .map(|v| v.to_bits())
    .chain([s.phase as u64, s.flags as u64, s.events as u64])
    .collect()
}

/// Whisking onto a pole and then a wall: free flight, rolling, sliding, detachment.
fn scene() -> Scene {
    Scene::new(
        vec![
            Obstacle::circle([3.5e-3, 22e-3], 0.5e-3, 0.4).unwrap(),
            Obstacle::wall([0.0, 25e-3], [0.0, -1.0], 0.3).unwrap(),
        ],
        Drive::Sinusoid {
            frequency_hz: 8.0,
            amplitude: 30f64.to_radians(),
            offset: 0.0,
            phase: -std::f64::consts::FRAC_PI_2,
        },
        BaseMotion::at_rest([0.0, 0.0], 0.0),
    )
}

/// Eight modes take the fixed-size kernels, five the any-size path.
#[test]
fn whole_steps_in_runs_give_the_same_bits_as_one_at_a_time() {
    for modes in [8, 5] {
        runs_against_single_steps(modes);
    }
}

fn runs_against_single_steps(modes: usize) {
    let scene = scene();
    let bank = Arc::new(ModeBank::new(&[whisker().s_tip()], modes).unwrap());
    let params = SimParams {
        modes,
        ..SimParams::default()
    };
    let (mut one, mut runs) = (sim_with(&bank, params), sim_with(&bank, params));
    let dt = SimParams::default().dt;
    let batch = 20;
    let (mut in_runs, mut phases, mut events) = (0, Vec::new(), 0u32);
    let mut ticks = Vec::with_capacity(batch);
    for b in 0..250 {
        ticks.clear();
        for k in b * batch..(b + 1) * batch {
            let tick = Tick::after(ticks.last(), &scene, k as f64 * dt, (k + 1) as f64 * dt);
            ticks.push(tick);
        }
        let (last, first) = ticks.split_last().unwrap();
        // One at a time.
        let (mut ev1, mut fl1) = (0, 0);
        for tick in first {
            let (e, f) = one.step_quiet(&scene, tick);
            ev1 |= e;
            fl1 |= f;
        }
        let mut s1 = WhiskerSample::default();
        one.step(&scene, last, &mut s1);
        // In runs, as the stepper takes them.
        let (mut ev2, mut fl2) = (0, 0);
        let mut rest = first;
        while !rest.is_empty() {
            let (done, f) = runs.whole_steps_quiet(&scene, rest);
            in_runs += done;
            fl2 |= f;
            rest = &rest[done..];
            if let Some((tick, more)) = rest.split_first() {
                let (e, f) = runs.step_quiet(&scene, tick);
                ev2 |= e;
                fl2 |= f;
                rest = more;
            }
        }
        let mut s2 = WhiskerSample::default();
        runs.step(&scene, last, &mut s2);
        assert_eq!(
            bits(&s1),
            bits(&s2),
            "{modes} modes, batch {b}: {s1:?} vs {s2:?}"
        );
        assert_eq!(
            (ev1, fl1),
            (ev2, fl2),
            "{modes} modes, batch {b}: events and flags"
        );
        if phases.last() != Some(&s1.phase) {
            phases.push(s1.phase);
        }
        events |= ev1 | s1.events;
    }
    // The comparison covered contact and its events, and most steps went through the runs.
    assert!(phases.contains(&PhaseKind::Rolling), "{phases:?}");
    assert!(
        phases.contains(&PhaseKind::Free) && phases.len() >= 3,
        "{phases:?}"
    );
    assert_ne!(events, 0, "no contact event");
    assert!(in_runs > 250 * (batch - 1) / 2, "{in_runs} steps in runs");
}

#[test]
fn remembered_basis_changes_give_the_same_bits_as_derived_ones() {
    let scene = scene();
    let bank = Arc::new(ModeBank::new(&[whisker().s_tip()], 8).unwrap());
    let mut remembers = sim(&bank);
    let mut derives = sim_with(
        &bank,
        SimParams {
            recall_basis_changes: 0,
            ..SimParams::default()
        },
    );
    let dt = SimParams::default().dt;
    let (mut a, mut b) = (WhiskerSample::default(), WhiskerSample::default());
    // Three whisk cycles (each meets the changes of the one before).
    for k in 0..3 * 2500 {
        let tick = Tick::new(&scene, k as f64 * dt, (k + 1) as f64 * dt);
        remembers.step(&scene, &tick, &mut a);
        derives.step(&scene, &tick, &mut b);
        assert_eq!(bits(&a), bits(&b), "step {k}: {a:?} vs {b:?}");
    }
    let (recalled, derived) = remembers.basis_change_counts();
    assert!(
        recalled > derived && derived > 0,
        "{recalled} recalled, {derived} derived"
    );
    assert_eq!(derives.basis_change_counts().0, 0);
}
