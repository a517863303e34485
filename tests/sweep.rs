//! Whole sweeps through the contact pipeline (drive → contact → statics → modes): the physics
//! core's shock reproduced by a vertex hit, the bar experiment (eq 51), the paper's Fig 3 sweep
//! and its trends, a wall slide, and determinism.

use std::sync::Arc;

use whisker_emu::config::Scenario;
use whisker_emu::engine::stepper::Stepper;
use whisker_emu::model::contact::Obstacle;
use whisker_emu::model::drive::{BaseMotion, Drive};
use whisker_emu::model::dynamics::events::shock;
use whisker_emu::model::simulation::{
    event, ModeBank, PhaseKind, Scene, SimParams, Tick, WhiskerSample, WhiskerSetup, WhiskerSim,
};
use whisker_emu::model::whisker::Whisker;
use whisker_emu::scenario::{build, Origin};

fn reference_setup() -> WhiskerSetup {
    WhiskerSetup {
        name: "ref".into(),
        whisker: Whisker::paper_reference(),
        base_offset_m: [0.0, 0.0],
        rest_angle_rad: 0.0,
        curvature_per_m: 0.0,
        plane_height_m: 0.0,
        mirrored: false,
    }
}

/// A small triangle whose apex `p` points at the whisker, on the protraction side of the
/// direction `u` (unit) the whisker has when it meets it.
fn apex_toward(p: [f64; 2], u: [f64; 2]) -> Obstacle {
    let n = [-u[1], u[0]];
    let a = [
        p[0] + 4e-3 * n[0] - 2e-3 * u[0],
        p[1] + 4e-3 * n[1] - 2e-3 * u[1],
    ];
    let b = [
        p[0] + 4e-3 * n[0] + 2e-3 * u[0],
        p[1] + 4e-3 * n[1] + 2e-3 * u[1],
    ];
    Obstacle::polygon(vec![p, a, b], 0.0).unwrap()
}

/// Runs one whisker, returning (t, sample) every step from `from` on.
fn run(
    scene: &Scene,
    setup: WhiskerSetup,
    params: SimParams,
    until: f64,
    from: f64,
) -> Vec<(f64, WhiskerSample)> {
    let bank = Arc::new(ModeBank::new(&[setup.whisker.s_tip()], params.modes).unwrap());
    let mut sim = WhiskerSim::new(setup, params, bank);
    let mut out = Vec::new();
    let mut s = WhiskerSample::default();
    let steps = (until / params.dt).round() as usize;
    for k in 0..steps {
        let (t0, t1) = (k as f64 * params.dt, (k + 1) as f64 * params.dt);
        sim.step(scene, &Tick::new(scene, t0, t1), &mut s);
        if t1 >= from - 1e-12 {
            out.push((t1, s));
        }
    }
    out
}

#[test]
fn a_vertex_hit_at_eps_0_2_reproduces_the_physics_cores_shock() {
    // A straight reference whisker turning at 400°/s meets a corner 0.8 L from its base at
    // t = 0.5 s (the start-up ringing has decayed by e^{-14}); after the hit the pipeline
    // (nonlinear statics, table modes, drift re-projections) must follow eq 11 while the
    // deflection is small.
    let w = Whisker::paper_reference();
    let gamma = 400f64.to_radians();
    let t_hit = 0.5;
    let th = gamma * t_hit;
    let u = [th.cos(), th.sin()];
    let p = [
        0.8 * w.cone_length_m() * u[0],
        0.8 * w.cone_length_m() * u[1],
    ];
    let scene = Scene::new(
        vec![apex_toward(p, u)],
        Drive::Constant { rate: gamma },
        BaseMotion::at_rest([0.0, 0.0], 0.0),
    );
    let params = SimParams {
        modes: 16,
        ..Default::default()
    };
    let samples = run(
        &scene,
        reference_setup(),
        params,
        t_hit + 0.008,
        t_hit - 1e-3,
    );
    let first = samples
        .iter()
        .position(|(_, s)| s.events & event::CONTACT != 0)
        .expect("a contact");
    let (t_contact, s_contact) = samples[first];
    assert!(
        (t_contact - t_hit).abs() <= params.dt,
        "contact at {t_contact}"
    );
    assert_eq!(s_contact.phase, PhaseKind::Rolling);
    assert!(
        (s_contact.contact_s - 0.2).abs() < 1e-6,
        "ε = {}",
        s_contact.contact_s
    );
    let reference = shock(&w, 0.2, gamma, 16)
        .unwrap()
        .simulate(params.dt, 0.008);
    let peak = reference
        .iter()
        .map(|r| r.kappa_per_m.abs())
        .fold(0.0, f64::max);
    let dpeak = reference
        .iter()
        .map(|r| r.dkappa_per_m_s.abs())
        .fold(0.0, f64::max);
    let mut worst: (f64, f64) = (0.0, 0.0);
    for (t, s) in &samples[first..] {
        let i = ((t - t_hit) / params.dt).round() as usize;
        if i < 4 || i >= reference.len() || t - t_hit > 0.006 {
            continue;
        }
        worst.0 = worst
            .0
            .max((s.kappa_per_m - reference[i].kappa_per_m).abs() / peak);
        worst.1 = worst
            .1
            .max((s.dkappa_per_m_s - reference[i].dkappa_per_m_s).abs() / dpeak);
    }
    // Differences: nonlinear statics (θ² ~ 1e-3), ε drift re-projections, table interpolation.
    assert!(
        worst.0 < 0.01,
        "κ differs from eq 11 by {:.2e} of its peak",
        worst.0
    );
    assert!(
        worst.1 < 0.05,
        "dκ/dt differs from eq 11 by {:.2e} of its peak",
        worst.1
    );
}

#[test]
fn a_bar_moving_into_a_resting_whisker_launches_the_same_wave() {
    // Eq 51: a bar at V_bar against a resting whisker gives the shock of eq 11 with
    // γ(1 − ε)L ↔ V_bar: identical base signals.
    let w = Whisker::paper_reference();
    let v_bar = 0.060;
    let eps = 0.2;
    let l = w.cone_length_m();
    // 0.6 mm at 60 mm/s: the bar arrives after exactly 200 steps (samples align with eq 51).
    let p = [0.8 * l, 0.6e-3];
    let mut bar = apex_toward(p, [1.0, 0.0]);
    bar.velocity = [0.0, -v_bar];
    let t_hit = 0.6e-3 / v_bar;
    let scene = Scene::new(
        vec![bar],
        Drive::Constant { rate: 0.0 },
        BaseMotion::at_rest([0.0, 0.0], 0.0),
    );
    let params = SimParams {
        modes: 16,
        ..Default::default()
    };
    let samples = run(&scene, reference_setup(), params, t_hit + 0.008, 0.0);
    let first = samples
        .iter()
        .position(|(_, s)| s.events & event::CONTACT != 0)
        .expect("the bar reaches the whisker");
    let gamma_eq = v_bar / ((1.0 - eps) * l);
    let reference = shock(&w, eps, gamma_eq, 16)
        .unwrap()
        .simulate(params.dt, 0.008);
    let t_contact = t_hit;
    let peak = reference
        .iter()
        .map(|r| r.kappa_per_m.abs())
        .fold(0.0, f64::max);
    let mut worst: (f64, f64) = (0.0, 0.0);
    let mut dip = (0.0f64, 0.0f64);
    for (t, s) in &samples[first..] {
        let tau = t - t_contact;
        let i = (tau / params.dt).round() as usize;
        if i < 4 || i >= reference.len() || tau > 0.006 {
            continue;
        }
        let d = (s.kappa_per_m - reference[i].kappa_per_m).abs() / peak;
        if d > worst.0 {
            worst = (d, tau);
        }
        if s.kappa_per_m - s.kappa_qs_per_m < dip.0 {
            dip = (s.kappa_per_m - s.kappa_qs_per_m, tau);
        }
    }
    assert!(
        worst.0 < 0.01,
        "κ differs from the rotating shock by {:.2e} of its peak at {:.3} ms",
        worst.0,
        worst.1 * 1e3
    );
    // The wave reaches the base as a negative dynamic dip a few ms after the hit.
    assert!(
        dip.0 < 0.0 && (0.002..0.004).contains(&dip.1),
        "dip {:?}",
        dip
    );
}

fn fig3(mu: f64, face_y_mm: f64) -> Vec<(f64, WhiskerSample)> {
    let text = std::fs::read_to_string("config/paper-fig3.toml").unwrap();
    let mut scenario = Scenario::from_toml(&text, "config/paper-fig3.toml").unwrap();
    match &mut scenario.obstacles[0] {
        whisker_emu::config::ObstacleConfig::Rectangle {
            min_mm, friction, ..
        } => {
            min_mm[1] = face_y_mm;
            *friction = mu;
        }
        _ => panic!("fig 3 is a rectangle"),
    }
    let built = build(
        &scenario,
        &Origin::file(std::path::Path::new("config/paper-fig3.toml")),
    )
    .unwrap();
    let bank = Stepper::mode_bank(&built).unwrap();
    let mut st = Stepper::new(&built, bank);
    let mut out = Vec::new();
    // The whole sweep (also for a closer object): in air, over the corner, along the face, off
    // its far edge.
    let ticks = (0.15 * built.physics_rate_hz as f64) as u64;
    while st.tick() < ticks {
        st.step();
        out.push((st.time(), st.frame()[0]));
        if st.tick() % built.publish_every as u64 != 0 {
            out.pop();
        }
    }
    out
}

/// The rectangle of `config/paper-fig3.toml`: its corners toward the base [m].
const NEAR_CORNER_X: f64 = 5.5e-3;
const FAR_CORNER_X: f64 = -6.2e-3;

struct SweepSummary {
    contact_at: f64,
    first_eps: f64,
    /// The phases from the first contact on, repeats merged.
    phases: Vec<PhaseKind>,
    eps_range: (f64, f64),
    /// Contact points [m] while sliding.
    sliding: Vec<[f64; 2]>,
    /// When the contact leaves the face (at its far edge).
    off_face_at: f64,
    /// κ_qs [1/m] 3 ms after the first contact (the whisker still nearly straight).
    early_kappa_qs: f64,
    /// κ_qs at the last rolling sample and the first sliding one, and the events of the latter.
    onto_face: (f64, f64, u32),
    /// When the whisker is free again, and the events then.
    end_at: f64,
    end_event: u32,
    peak_kappa_qs: f64,
    min_kappa_qs: f64,
}

fn summarize(s: &[(f64, WhiskerSample)]) -> SweepSummary {
    let c = s
        .iter()
        .position(|(_, x)| x.events & event::CONTACT != 0)
        .expect("contact");
    let end = c + s[c..]
        .iter()
        .position(|(_, x)| x.phase == PhaseKind::Free)
        .expect("the whisker leaves the object");
    let contact = &s[c..end];
    let mut phases = vec![contact[0].1.phase];
    for (_, x) in contact {
        if *phases.last().unwrap() != x.phase {
            phases.push(x.phase);
        }
    }
    phases.push(PhaseKind::Free);
    let last_sliding = contact
        .iter()
        .rposition(|(_, x)| x.phase == PhaseKind::Sliding)
        .expect("a sliding phase");
    let first_sliding = contact
        .iter()
        .position(|(_, x)| x.phase == PhaseKind::Sliding)
        .expect("a sliding phase");
    let early = contact
        .iter()
        .find(|(t, _)| *t >= s[c].0 + 3e-3 - 1e-9)
        .expect("3 ms of contact");
    let eps = contact.iter().map(|(_, x)| x.contact_s);
    let kqs = contact.iter().map(|(_, x)| x.kappa_qs_per_m);
    SweepSummary {
        contact_at: s[c].0,
        first_eps: s[c].1.contact_s,
        phases,
        eps_range: (
            eps.clone().fold(f64::INFINITY, f64::min),
            eps.fold(0.0, f64::max),
        ),
        sliding: contact
            .iter()
            .filter(|(_, x)| x.phase == PhaseKind::Sliding)
            .map(|(_, x)| x.contact_point_m)
            .collect(),
        off_face_at: s[c + last_sliding + 1].0,
        early_kappa_qs: early.1.kappa_qs_per_m,
        onto_face: (
            contact[first_sliding - 1].1.kappa_qs_per_m,
            contact[first_sliding].1.kappa_qs_per_m,
            contact[first_sliding].1.events,
        ),
        end_at: s[end].0,
        end_event: s[end].1.events,
        peak_kappa_qs: kqs.clone().fold(0.0, f64::max),
        min_kappa_qs: kqs.fold(f64::INFINITY, f64::min),
    }
}

#[test]
fn the_papers_fig3_sweep() {
    // μ = 0.4, D = 0.83 L, 400°/s. The paper's sequence: the whisker first meets the object's
    // corner at ε = 0.15 and rolls over it; then slides along the face at distance D; then
    // leaves the object at the face's far edge — ε within 0.08–0.15 throughout. Here the
    // rolling branch folds a little before the contact angle vanishes (at 0.19 rad): the
    // whisker snaps from the corner onto the face beside it and slides from there. At the far
    // edge it snaps off.
    let s = summarize(&fig3(0.4, 24.9));
    assert!(
        (s.first_eps - 0.15).abs() < 0.002,
        "first contact at ε = {}",
        s.first_eps
    );
    assert_eq!(
        s.phases,
        [PhaseKind::Rolling, PhaseKind::Sliding, PhaseKind::Free]
    );
    // Onto the face by a snap, the quasi-static moment dropping (MODEL.md §6: ~2.3 → 1.6 /m).
    let (before, after, events) = s.onto_face;
    assert_ne!(events & event::SNAP, 0);
    assert!(
        after < 0.8 * before && after > 0.5 * before,
        "κ_qs {before} → {after}"
    );
    assert!(
        s.eps_range.0 >= 0.079 && s.eps_range.1 <= 0.1501,
        "ε range {:?}",
        s.eps_range
    );
    // Sliding: on the face toward the base (y = D), from the near corner across to the far one.
    assert!(s.sliding.iter().all(|p| (p[1] - 24.9e-3).abs() < 1e-9));
    assert!(s.sliding.windows(2).all(|w| w[1][0] < w[0][0]));
    let (first, last) = (s.sliding[0][0], s.sliding.last().unwrap()[0]);
    assert!(
        first > NEAR_CORNER_X - 0.5e-3,
        "sliding starts at x = {first}"
    );
    assert!(last < FAR_CORNER_X + 0.5e-3, "sliding ends at x = {last}");
    // The object bends the whisker against protraction throughout.
    assert!(s.min_kappa_qs > 0.0, "κ_qs down to {}", s.min_kappa_qs);
    // The whisker snaps off the far edge: the corner there cannot hold it.
    assert_eq!(s.end_at, s.off_face_at);
    assert!(s.end_event & event::SNAP != 0);
    assert!(s.off_face_at > s.contact_at + 0.05);
}

#[test]
fn fig3_friction_delays_the_end_and_raises_the_moment() {
    // Paper Fig 3B: higher μ (0.2 … 0.8) delays detachment and amplifies the base moment.
    let runs: Vec<SweepSummary> = [0.2, 0.4, 0.6, 0.8]
        .into_iter()
        .map(|mu| summarize(&fig3(mu, 24.9)))
        .collect();
    for p in runs.windows(2) {
        assert!(
            p[1].end_at > p[0].end_at,
            "off the object at {} then {}",
            p[0].end_at,
            p[1].end_at
        );
        assert!(
            p[1].peak_kappa_qs > p[0].peak_kappa_qs,
            "peak {} then {}",
            p[0].peak_kappa_qs,
            p[1].peak_kappa_qs
        );
        // The early, barely bent part of the sweep hardly depends on friction (Fig 3B): the
        // curves collapse there, and fan out later.
        assert!((p[1].contact_at - p[0].contact_at).abs() < 1e-9);
        let early = p[1].early_kappa_qs / p[0].early_kappa_qs - 1.0;
        assert!((0.0..0.01).contains(&early), "early κ_qs +{early}");
    }
    let spread = |f: fn(&SweepSummary) -> f64| f(&runs[3]) / f(&runs[0]) - 1.0;
    assert!(spread(|r| r.early_kappa_qs) < 0.03);
    assert!(spread(|r| r.peak_kappa_qs) > 0.2);
}

#[test]
fn fig3_a_closer_object_raises_the_moment_strongly() {
    // Paper Fig 3C: D reduced by 10 % multiplies the maximum base moment several times.
    let far = summarize(&fig3(0.4, 24.9));
    let near = summarize(&fig3(0.4, 24.9 * 0.9));
    assert!(
        near.peak_kappa_qs > 2.0 * far.peak_kappa_qs,
        "{} vs {}",
        near.peak_kappa_qs,
        far.peak_kappa_qs
    );
}

#[test]
fn a_whisker_tip_on_a_wall_comes_to_slide_along_it() {
    // Tip contact (pinned at s_tip), the tip dragged along the wall until the whisker lies
    // along it, then sliding with the contact moving toward the base as the whisker presses.
    let text = "[simulation]\nphysics_rate_hz = 20000\npublish_rate_hz = 2000\nduration_s = 0.08\n\
                [[whiskers]]\nname = \"C1\"\nlength_mm = 28.5\nbase_radius_um = 36.5\ntip_radius_um = 1.8\nrest_angle_deg = 40.0\n\
                [whisking]\nkind = \"constant\"\nrate_deg_s = 400.0\n\
                [[obstacles]]\nkind = \"wall\"\npoint_mm = [0.0, 22.0]\nnormal = [0.0, -1.0]\nfriction = 0.3\n";
    let scenario = Scenario::from_toml(text, "wall").unwrap();
    let built = build(
        &scenario,
        &Origin {
            name: "wall".into(),
            dir: ".".into(),
        },
    )
    .unwrap();
    let mut st = Stepper::new(&built, Stepper::mode_bank(&built).unwrap());
    let (mut phases, mut last_eps, mut kqs) = (Vec::new(), 0.0, 0.0);
    while st.time() < 0.08 - 1e-9 {
        if st.step() {
            let f = st.frame()[0];
            if phases.last() != Some(&f.phase) {
                phases.push(f.phase);
            }
            if f.phase == PhaseKind::Sliding {
                assert!(f.contact_s >= last_eps - 1e-9, "ε decreased while pressing");
                assert!(f.kappa_qs_per_m >= kqs - 1e-9);
                last_eps = f.contact_s;
                kqs = f.kappa_qs_per_m;
            }
        }
    }
    assert_eq!(
        phases,
        vec![PhaseKind::Free, PhaseKind::Rolling, PhaseKind::Sliding]
    );
    assert!(last_eps > 0.09, "ε reached {last_eps}");
}

#[test]
fn the_same_configuration_gives_bit_identical_output() {
    let bin = env!("CARGO_BIN_EXE_whisker-emu");
    let dir = std::env::temp_dir().join(format!("whisker-emu-determinism-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut outs = Vec::new();
    for k in 0..2 {
        let out = dir.join(format!("run{k}.csv"));
        let status = std::process::Command::new(bin)
            .args([
                "simulate",
                "config/pole.toml",
                "--duration",
                "0.12",
                "--out",
            ])
            .arg(&out)
            .status()
            .unwrap();
        assert!(status.success());
        outs.push(std::fs::read(&out).unwrap());
    }
    assert!(outs[0].len() > 10_000);
    assert!(outs[0] == outs[1], "two runs differ");
    std::fs::remove_dir_all(&dir).ok();
}

/// The quasi-static track is solved at adaptive knots and interpolated between them; a full
/// solve at every step must give the same signal. Regression: a contact whose first-order slip
/// vanishes at touch once read its sliding direction one knot interval ahead, so the friction
/// law (and the moment, by 13 %) depended on the knot spacing.
#[test]
fn adaptive_statics_knots_match_a_solve_at_every_step() {
    let c1 = Whisker::new(whisker_emu::model::whisker::WhiskerParams {
        length_m: 28.5e-3,
        base_radius_m: 36.5e-6,
        tip_radius_m: 1.8e-6,
        youngs_modulus_pa: 3e9,
        density_kg_m3: 1140.0,
        damping_ratio: 0.1,
    })
    .unwrap();
    let setup = WhiskerSetup {
        name: "C1".into(),
        whisker: c1,
        base_offset_m: [0.0, 0.0],
        rest_angle_rad: 60f64.to_radians(),
        curvature_per_m: 0.0,
        plane_height_m: 0.0,
        mirrored: false,
    };
    // Whisking at 8 Hz onto a pole with friction: the contact rolls, sticks at the turn of the
    // whisk and slides back.
    let scene = Scene::new(
        vec![Obstacle::circle([3.5e-3, 22e-3], 0.5e-3, 0.4).unwrap()],
        Drive::Sinusoid {
            frequency_hz: 8.0,
            amplitude: 30f64.to_radians(),
            offset: 0.0,
            phase: -std::f64::consts::FRAC_PI_2,
        },
        BaseMotion::at_rest([0.0, 0.0], 0.0),
    );
    let every = SimParams {
        statics_interval: 1,
        ..SimParams::default()
    };
    let adaptive = SimParams::default();
    let a = run(&scene, setup.clone(), every, 0.09, 0.0);
    let b = run(&scene, setup, adaptive, 0.09, 0.0);
    let contact = a.iter().filter(|(_, s)| s.phase != PhaseKind::Free).count();
    assert!(contact > 500, "only {contact} steps in contact");
    let k_max = a
        .iter()
        .map(|(_, s)| s.kappa_per_m.abs())
        .fold(0.0, f64::max);
    for ((t, sa), (_, sb)) in a.iter().zip(&b) {
        assert_eq!(sa.phase, sb.phase, "phase at t = {t}");
        assert!(
            (sa.kappa_per_m - sb.kappa_per_m).abs() <= 1e-5 * k_max,
            "t = {t}: κ {} (every step) vs {} (adaptive)",
            sa.kappa_per_m,
            sb.kappa_per_m
        );
    }
}
