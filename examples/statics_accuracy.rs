//! How far the run-time quasi-static interpolation is from a full solve at every step, and what
//! it costs: runs contact scenes with the knot interval fixed at one step (the reference) and
//! adaptive under several tolerances, and prints the largest difference of κ_qs and κ and the
//! time per whisker-step. Run: `cargo run --release --example statics_accuracy`.

use std::sync::Arc;
use std::time::Instant;

use whisker_emu::model::contact::Obstacle;
use whisker_emu::model::drive::{BaseMotion, Drive};
use whisker_emu::model::simulation::{
    ModeBank, PhaseKind, Scene, SimParams, Tick, WhiskerSample, WhiskerSetup, WhiskerSim,
};
use whisker_emu::model::whisker::{Whisker, WhiskerParams};

fn c1() -> Whisker {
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

/// κ_qs and κ at every step in contact, and the wall time per step in contact.
fn run(
    scene: &Scene,
    rest_deg: f64,
    params: SimParams,
    bank: &Arc<ModeBank>,
    steps: usize,
) -> (Vec<(usize, f64, f64)>, f64) {
    let setup = WhiskerSetup {
        name: "C1".into(),
        whisker: c1(),
        base_offset_m: [0.0, 0.0],
        rest_angle_rad: rest_deg.to_radians(),
        curvature_per_m: 0.0,
        plane_height_m: 0.0,
        mirrored: false,
    };
    let mut sim = WhiskerSim::new(setup, params, bank.clone());
    let mut s = WhiskerSample::default();
    let mut out = Vec::new();
    let mut contact_time = 0.0;
    for k in 0..steps {
        let t = Instant::now();
        sim.step(
            scene,
            &Tick::new(scene, k as f64 * params.dt, (k + 1) as f64 * params.dt),
            &mut s,
        );
        let el = t.elapsed().as_secs_f64();
        if s.phase != PhaseKind::Free {
            contact_time += el;
            out.push((k, s.kappa_qs_per_m, s.kappa_per_m));
        }
    }
    let n = out.len().max(1) as f64;
    (out, contact_time / n)
}

fn main() {
    let bank = Arc::new(ModeBank::new(&[c1().s_tip()], 8).unwrap());
    let at_rest = BaseMotion::at_rest([0.0, 0.0], 0.0);
    let scenes = [
        (
            "pole, 100°/s",
            Scene::new(
                vec![Obstacle::circle([3.5e-3, 22e-3], 0.5e-3, 0.4).unwrap()],
                Drive::Constant {
                    rate: 100f64.to_radians(),
                },
                at_rest,
            ),
            75.0,
            6000,
        ),
        (
            "pole, 8 Hz whisking",
            Scene::new(
                vec![Obstacle::circle([3.5e-3, 22e-3], 0.5e-3, 0.4).unwrap()],
                Drive::Sinusoid {
                    frequency_hz: 8.0,
                    amplitude: 30f64.to_radians(),
                    offset: 0.0,
                    phase: -std::f64::consts::FRAC_PI_2,
                },
                at_rest,
            ),
            60.0,
            2400,
        ),
        (
            "wall, 100°/s",
            Scene::new(
                vec![Obstacle::wall([0.0, 22e-3], [0.0, -1.0], 0.3).unwrap()],
                Drive::Constant {
                    rate: 100f64.to_radians(),
                },
                at_rest,
            ),
            48.0,
            6000,
        ),
    ];
    println!("| scene | knot control | max |Δκ_qs| / max κ_qs | max |Δκ| / max |κ| | time per step in contact |");
    println!("|---|---|---:|---:|---:|");
    for (name, scene, rest, steps) in &scenes {
        let full = SimParams {
            statics_interval: 1,
            ..SimParams::default()
        };
        let (reference, t_ref) = run(scene, *rest, full, &bank, *steps);
        let kq_max = reference.iter().map(|r| r.1.abs()).fold(0.0, f64::max);
        let k_max = reference.iter().map(|r| r.2.abs()).fold(0.0, f64::max);
        println!(
            "| {name} | solve every step | 0 | 0 | {:.2} µs |",
            t_ref * 1e6
        );
        for tol in [1e-7, 1e-6, 1e-5, 1e-4] {
            let p = SimParams {
                statics_tolerance: tol,
                ..SimParams::default()
            };
            let (r, t) = run(scene, *rest, p, &bank, *steps);
            let (mut dq, mut dk) = (0.0f64, 0.0f64);
            for (a, b) in r.iter().zip(&reference) {
                assert_eq!(a.0, b.0, "contact intervals differ");
                dq = dq.max((a.1 - b.1).abs());
                dk = dk.max((a.2 - b.2).abs());
            }
            println!(
                "| {name} | adaptive, tolerance {tol:.0e} | {:.1e} | {:.1e} | {:.2} µs |",
                dq / kq_max,
                dk / k_max,
                t * 1e6
            );
        }
    }
}
