//! One whisker-step of the whole pipeline (drive, contact, quasi-static track, modal dynamics,
//! outputs) at 20 kHz with 8 modes, amortized over a stretch of steps in each phase: free in
//! air, rolling on a pole, sliding along a wall. The quasi-static solves in contact happen every
//! `statics_interval` steps and are included in the average. As in the engine, the drive's
//! state is evaluated once per tick for the whole array and a sample is filled every 20th step
//! (1 kHz publishing). And one integration of the quasi-static shooting, the unit of its
//! solves.

use std::hint::black_box;
use std::sync::Arc;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use whisker_emu::model::contact::Obstacle;
use whisker_emu::model::drive::{BaseMotion, Drive};
use whisker_emu::model::simulation::{
    ModeBank, PhaseKind, Scene, SimParams, Tick, WhiskerSample, WhiskerSetup, WhiskerSim,
};
use whisker_emu::model::whisker::{Whisker, WhiskerParams};

/// Physics ticks per published sample (20 kHz physics, 1 kHz publish: the engine's default).
const PUBLISH_EVERY: usize = 20;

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

/// A simulation advanced to the first step of `phase`, and the scene.
fn prepared(
    scene: &Scene,
    rest_deg: f64,
    phase: PhaseKind,
    statics_interval: u32,
) -> (WhiskerSim, u64, SimParams) {
    let params = SimParams {
        modes: 8,
        statics_interval,
        ..Default::default()
    };
    let bank = Arc::new(ModeBank::new(&[c1().s_tip()], 8).unwrap());
    let setup = WhiskerSetup {
        name: "C1".into(),
        whisker: c1(),
        base_offset_m: [0.0, 0.0],
        rest_angle_rad: rest_deg.to_radians(),
        curvature_per_m: 0.0,
        plane_height_m: 0.0,
        mirrored: false,
    };
    let mut sim = WhiskerSim::new(setup, params, bank);
    let mut s = WhiskerSample::default();
    let mut k = 0u64;
    loop {
        sim.step(
            scene,
            &Tick::new(scene, k as f64 * params.dt, (k + 1) as f64 * params.dt),
            &mut s,
        );
        k += 1;
        if s.phase == phase && (phase == PhaseKind::Free || k > 200) {
            break;
        }
        assert!(k < 400_000, "phase {phase:?} not reached");
    }
    (sim, k, params)
}

/// How a bench steps: as the engine does, or with a sample and the drive's state at every step
/// (a single whisker published at the physics rate: the worst case per step).
#[derive(Clone, Copy, PartialEq)]
enum Stepping {
    Engine,
    EverySample,
}

fn bench_phase(
    c: &mut Criterion,
    name: &str,
    scene: Scene,
    rest_deg: f64,
    phase: PhaseKind,
    stretch: u64,
    stepping: Stepping,
) {
    let (sim0, k0, params) = prepared(&scene, rest_deg, phase, 200);
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut done = 0u64;
            let mut s = WhiskerSample::default();
            // As in the engine: the drive's state is computed once per tick for the whole
            // array (`Tick`), and a sample is filled at the 1 kHz publish rate.
            let ticks: Vec<Tick> = (k0..k0 + stretch)
                .map(|k| Tick::new(&scene, k as f64 * params.dt, (k + 1) as f64 * params.dt))
                .collect();
            while done < iters {
                let mut sim = sim0.clone();
                let n = stretch.min(iters - done);
                let start = Instant::now();
                if stepping == Stepping::EverySample {
                    for k in k0..k0 + n {
                        let t0 = k as f64 * params.dt;
                        sim.step(&scene, &Tick::new(&scene, t0, t0 + params.dt), &mut s);
                    }
                }
                for (j, tick) in ticks[..n as usize].iter().enumerate() {
                    if stepping == Stepping::EverySample {
                        break;
                    }
                    if (j + 1) % PUBLISH_EVERY == 0 || j + 1 == n as usize {
                        sim.step(&scene, tick, &mut s);
                    } else {
                        black_box(sim.step_quiet(&scene, tick));
                    }
                }
                total += start.elapsed();
                black_box(&s);
                assert_eq!(s.phase, phase, "left the phase during the stretch");
                done += n;
            }
            total
        })
    });
}

fn phases(c: &mut Criterion) {
    let at_rest = BaseMotion::at_rest([0.0, 0.0], 0.0);
    // Free: whisking at 8 Hz in air.
    let air = Scene::new(
        vec![],
        Drive::Sinusoid {
            frequency_hz: 8.0,
            amplitude: 30f64.to_radians(),
            offset: 0.0,
            phase: 0.0,
        },
        at_rest,
    );
    bench_phase(
        c,
        "whisker_step/free",
        air.clone(),
        60.0,
        PhaseKind::Free,
        4000,
        Stepping::Engine,
    );
    bench_phase(
        c,
        "whisker_step/free_sample_every_step",
        air,
        60.0,
        PhaseKind::Free,
        4000,
        Stepping::EverySample,
    );
    // Rolling: turning at 100°/s against a pole.
    let pole = Scene::new(
        vec![Obstacle::circle([3.5e-3, 22e-3], 0.5e-3, 0.4).unwrap()],
        Drive::Constant {
            rate: 100f64.to_radians(),
        },
        at_rest,
    );
    bench_phase(
        c,
        "whisker_step/rolling",
        pole,
        75.0,
        PhaseKind::Rolling,
        2000,
        Stepping::Engine,
    );
    // Sliding: turning at 100°/s with the tip region along a wall.
    let wall = Scene::new(
        vec![Obstacle::wall([0.0, 22e-3], [0.0, -1.0], 0.3).unwrap()],
        Drive::Constant {
            rate: 100f64.to_radians(),
        },
        at_rest,
    );
    bench_phase(
        c,
        "whisker_step/sliding",
        wall,
        48.0,
        PhaseKind::Sliding,
        2000,
        Stepping::Engine,
    );
}

/// One integration of the equilibrium shooting (RK4 on the run-time grid, with and without the
/// sensitivities Newton needs): the unit of every quasi-static solve. Each RK4 stage waits on
/// the last through ψ' and m, so this measures that chain as much as the arithmetic.
fn shooting(c: &mut Criterion) {
    use whisker_emu::model::statics::shooting::{integrate_fixed, integrate_profile, Shot};
    use whisker_emu::model::statics::RUNTIME_STEPS;
    let mut g = c.benchmark_group("shooting");
    for (name, sigma_end) in [("contact at 0.85", 0.85), ("contact at 0.95", 0.95)] {
        let shot = Shot {
            base: [0.0, 0.0],
            angle: 0.4,
            curvature: 0.3,
            m0: -0.0258,
            force: [0.01, -0.03],
            sigma_end,
        };
        g.bench_function(
            format!("integrate_fixed, {RUNTIME_STEPS} steps, {name}"),
            |b| b.iter(|| integrate_fixed(black_box(&shot), RUNTIME_STEPS, |_, _, _| {})),
        );
        g.bench_function(format!("integrate_profile, 24 steps, {name}"), |b| {
            b.iter(|| integrate_profile(black_box(&shot), 24, |_, _| {}))
        });
    }
    g.finish();
}

criterion_group!(benches, phases, shooting);
criterion_main!(benches);
