//! Scenes with several obstacles: 2.5-D visibility (a whisker sees only obstacles whose height
//! range crosses its plane) and the second-contact validity flag.

use whisker_emu::config::Scenario;
use whisker_emu::engine::stepper::Stepper;
use whisker_emu::model::simulation::{flag, PhaseKind};
use whisker_emu::scenario::{build, Origin};

const WHISKER: &str = "[simulation]\nphysics_rate_hz = 20000\npublish_rate_hz = 1000\n\
     [[whiskers]]\nname = \"C1\"\nlength_mm = 28.5\nbase_radius_um = 36.5\ntip_radius_um = 1.8\n\
     rest_angle_deg = 60.0\nplane_height_mm = 2.0\n\
     [whisking]\nkind = \"sinusoid\"\nfrequency_hz = 8.0\namplitude_deg = 30.0\nphase_deg = -90.0\n";

/// Phases seen and flags raised over `duration` [s].
fn run(obstacles: &str, duration: f64) -> (Vec<PhaseKind>, u32) {
    let text = format!("{WHISKER}{obstacles}");
    let scenario = Scenario::from_toml(&text, "scene").unwrap();
    let built = build(
        &scenario,
        &Origin {
            name: "scene".into(),
            dir: ".".into(),
        },
    )
    .unwrap();
    let mut st = Stepper::new(&built, Stepper::mode_bank(&built).unwrap());
    let (mut phases, mut flags) = (Vec::new(), 0);
    while st.time() < duration - 1e-9 {
        if st.step() {
            let f = st.frame()[0];
            if phases.last() != Some(&f.phase) {
                phases.push(f.phase);
            }
            flags |= f.flags;
        }
    }
    (phases, flags)
}

const POLE: &str =
    "[[obstacles]]\nkind = \"circle\"\ncenter_mm = [3.5, 22.0]\nradius_mm = 0.5\nfriction = 0.4\n";

#[test]
fn an_obstacle_is_touched_only_by_whiskers_whose_plane_it_crosses() {
    use PhaseKind::*;
    let (seen, _) = run(POLE, 0.12);
    assert_eq!(seen, [Free, Rolling, Free], "no height range: seen by all");
    let crossing = format!("{POLE}height_range_mm = [1.0, 3.0]\n");
    let (seen, _) = run(&crossing, 0.12);
    assert_eq!(seen, [Free, Rolling, Free], "crosses the plane at 2 mm");
    let above = format!("{POLE}height_range_mm = [2.5, 10.0]\n");
    let (seen, _) = run(&above, 0.12);
    assert_eq!(seen, [Free], "above the whisker's plane");
    let below = format!("{POLE}height_range_mm = [-5.0, 1.9]\n");
    let (seen, _) = run(&below, 0.12);
    assert_eq!(seen, [Free], "below the whisker's plane");
}

#[test]
fn touching_a_second_obstacle_raises_the_second_contact_flag() {
    // While the distal part rolls on the pole, the proximal part turns on and meets a second,
    // nearer pole at a larger angle.
    let (seen, flags) = run(POLE, 0.12);
    assert_eq!(flags & flag::SECOND_CONTACT, 0, "one pole alone");
    assert!(seen.contains(&PhaseKind::Rolling));
    // 10 mm from the base at 86°: the undeflected whisker reaches it only after the first pole.
    let (x, y) = (
        10.0 * 86f64.to_radians().cos(),
        10.0 * 86f64.to_radians().sin(),
    );
    let second = format!(
        "{POLE}[[obstacles]]\nkind = \"circle\"\ncenter_mm = [{x}, {y}]\nradius_mm = 0.3\nfriction = 0.4\n"
    );
    let (seen, flags) = run(&second, 0.12);
    assert!(seen.contains(&PhaseKind::Rolling), "{seen:?}");
    assert_ne!(flags & flag::SECOND_CONTACT, 0, "flags {flags:#x}");
}

fn build_text(text: &str) -> Result<whisker_emu::scenario::Built, String> {
    let s = Scenario::from_toml(text, "preset").map_err(|e| e.to_string())?;
    build(
        &s,
        &Origin {
            name: "preset".into(),
            dir: ".".into(),
        },
    )
    .map_err(|e| e.to_string())
}

#[test]
fn presets_mix_with_single_whiskers_and_are_overridden_by_name() {
    let b = build_text(
        "[array]\npreset = \"rat-both\"\ntip_ratio = 0.04\n\
         [[whiskers]]\nname = \"L_C1\"\nrest_angle_deg = 50.0\nbase_radius_um = 100.0\n\
         [[whiskers]]\nname = \"extra\"\nlength_mm = 20\nbase_radius_um = 30\n",
    )
    .unwrap();
    assert_eq!(b.whiskers.len(), 55);
    assert_eq!(b.whiskers[54].name, "extra");
    let rc1 = b.whiskers.iter().find(|w| w.name == "R_C1").unwrap();
    let lc1 = b.whiskers.iter().find(|w| w.name == "L_C1").unwrap();
    assert!(!rc1.mirrored && lc1.mirrored);
    // Published values: C1 is 52.8 mm long with a 0.1796 mm base diameter.
    assert!((rc1.whisker.params().length_m - 52.8e-3).abs() < 1e-12);
    assert!((rc1.whisker.params().base_radius_m - 89.8e-6).abs() < 1e-12);
    assert!((rc1.whisker.s_tip() - 0.04).abs() < 1e-12);
    // The override changed the rest angle (given in the world: the left whisker is set up in
    // its mirrored frame) and the base radius, keeping the preset's tip ratio and length.
    assert!((lc1.rest_angle_rad - (-50f64).to_radians()).abs() < 1e-12);
    assert!((lc1.whisker.params().base_radius_m - 100e-6).abs() < 1e-12);
    assert!((lc1.whisker.s_tip() - 0.04).abs() < 1e-12);
    assert_eq!(lc1.whisker.params().length_m, rc1.whisker.params().length_m);
    // Row planes: every whisker of a row shares one plane height.
    let row_c: Vec<f64> = b
        .whiskers
        .iter()
        .filter(|w| w.name.starts_with("R_C"))
        .map(|w| w.plane_height_m)
        .collect();
    assert!(row_c.windows(2).all(|p| p[0] == p[1]));
    // Curvature comes from the table (C1: 0.00694 /mm).
    assert!((rc1.curvature_per_m - 6.94).abs() < 1e-9);
    // A name that is not a preset whisker must be a complete whisker.
    let e = build_text(
        "[array]\npreset = \"rat-right\"\n[[whiskers]]\nname = \"R_Z9\"\nrest_angle_deg = 3\n",
    )
    .unwrap_err();
    assert!(
        e.contains("whiskers[0].length_mm") && e.contains("required"),
        "{e}"
    );
}

/// The embedded default configuration, built.
fn default_scene() -> whisker_emu::scenario::Built {
    let s = Scenario::from_toml(
        whisker_emu::config::DEFAULT_TOML,
        whisker_emu::config::DEFAULT_ORIGIN,
    )
    .unwrap();
    build(
        &s,
        &Origin {
            name: "default".into(),
            dir: ".".into(),
        },
    )
    .unwrap()
}

#[test]
fn the_embedded_default_shows_contact_sliding_and_detachment_within_a_second() {
    use whisker_emu::model::simulation::event;
    let b = default_scene();
    assert_eq!(b.whiskers.len(), 27);
    let mut st = Stepper::with_lanes(&b, Stepper::mode_bank(&b).unwrap(), 2).unwrap();
    let (mut events, mut sliding, mut peak) = (0u32, false, 0.0f64);
    while st.time() < 1.0 - 1e-9 {
        st.advance(20);
        for f in st.frame() {
            events |= f.events;
            sliding |= f.phase == PhaseKind::Sliding;
            peak = peak.max(f.kappa_qs_per_m.abs());
        }
    }
    assert_ne!(events & event::CONTACT, 0);
    assert_ne!(events & event::DETACH, 0);
    assert!(sliding, "no whisker slid");
    assert!(peak > 1.0 && peak < 200.0, "peak |κ_qs| {peak} /m");
}

/// A drive whose rate jumps exactly at the end of a physics step gives the base frame its
/// impulse there, as it does a nanosecond later (inside the next step): the two responses agree.
#[test]
fn a_drive_kink_on_the_step_grid_is_not_lost() {
    use std::sync::Arc;
    use whisker_emu::model::drive::{BaseMotion, Drive, Trajectory};
    use whisker_emu::model::simulation::{
        ModeBank, Scene, SimParams, Tick, WhiskerSample, WhiskerSetup, WhiskerSim,
    };
    use whisker_emu::model::whisker::Whisker;
    let whisker = Whisker::paper_reference();
    let params = SimParams {
        modes: 8,
        ..Default::default()
    };
    let bank = Arc::new(ModeBank::new(&[whisker.s_tip()], 8).unwrap());
    let dt = params.dt;
    // At rest, then turning at 200°/s from the kink on.
    let kappa = |kink: f64| -> Vec<f64> {
        let rate = 200f64.to_radians();
        let drive = Drive::Trajectory(
            Trajectory::new(vec![0.0, kink, 0.05], vec![0.0, 0.0, rate * (0.05 - kink)]).unwrap(),
        );
        let scene = Scene::new(vec![], drive, BaseMotion::at_rest([0.0, 0.0], 0.0));
        let setup = WhiskerSetup {
            name: "C1".into(),
            whisker,
            base_offset_m: [0.0, 0.0],
            rest_angle_rad: 1.0,
            curvature_per_m: 0.0,
            plane_height_m: 0.0,
            mirrored: false,
        };
        let mut sim = WhiskerSim::new(setup, params, bank.clone());
        let mut s = WhiskerSample::default();
        (0..600u64)
            .map(|k| {
                let (t0, t1) = (k as f64 * dt, (k + 1) as f64 * dt);
                sim.step(&scene, &Tick::new(&scene, t0, t1), &mut s);
                s.kappa_per_m
            })
            .collect()
    };
    let on_grid = 200.0 * dt;
    let (a, b) = (kappa(on_grid), kappa(on_grid + 1e-9));
    let peak = b.iter().fold(0.0f64, |m, k| m.max(k.abs()));
    assert!(peak > 0.0, "the kink excites the whisker");
    let worst = a
        .iter()
        .zip(&b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(worst < 1e-3 * peak, "κ differs by {worst} of a peak {peak}");
}

/// The default scene's first whisk, 0.1 s, without a failed solve. In the protraction the tip
/// of R_C1 meets the wall at an angle where, sliding, the friction-leaned force turns along the
/// whisker: the sliding branch's Jacobian is singular there without the equilibrium ending, and
/// the tip sticks and holds on. R_D1's tip touches it where friction would make the force pull
/// from the first instant: a jam at the touch, it goes on frictionless (flagged). The tips of R_C2 and R_D2 slide until they lie flat
/// along the wall; the stuck contact along it that follows ends at once (its branch meets the
/// tip contact's there), and they find no sliding equilibrium at the wall's μ: a frictional jam,
/// they go on frictionless (flagged). Both used to release the whisker, which found nowhere to
/// land and went through the wall.
#[test]
fn the_first_whisk_of_the_default_scene_has_no_failed_solve() {
    use whisker_emu::model::simulation::flag;
    let b = default_scene();
    let names: Vec<&str> = b.whiskers.iter().map(|w| w.name.as_str()).collect();
    let mut st = Stepper::new(&b, Stepper::mode_bank(&b).unwrap());
    let mut touched = [false; 2];
    let mut jammed = [false; 2];
    while st.time() < 0.1 - 1e-9 {
        st.step();
        for (f, name) in st.frame().iter().zip(&names) {
            assert_eq!(
                f.flags & flag::SOLVE_FAILED,
                0,
                "{name} at t = {:.6} s",
                st.time()
            );
            for (i, n) in ["R_D1", "R_C1"].iter().enumerate() {
                touched[i] |= name == n && f.phase != PhaseKind::Free && st.time() < 0.03;
            }
            for (i, n) in ["R_C2", "R_D2"].iter().enumerate() {
                jammed[i] |= name == n && f.flags & flag::FRICTION_JAM != 0;
            }
        }
    }
    assert_eq!(touched, [true, true]);
    assert_eq!(jammed, [true, true], "the jams of R_C2 and R_D2");
}

/// The default scene for its first 5 s (40 whisks): no whisker is ever let through an
/// obstacle or released (no failed solve). Where no landing with friction exists after a snap
/// (R_E2 at 4.53 s with 36 RK4 steps), the whisker lands frictionless (a jam) instead.
#[test]
fn the_default_scene_never_lets_a_whisker_through_in_five_seconds() {
    use whisker_emu::model::simulation::flag;
    let b = default_scene();
    let names: Vec<&str> = b.whiskers.iter().map(|w| w.name.as_str()).collect();
    let mut st = Stepper::with_lanes(&b, Stepper::mode_bank(&b).unwrap(), 2).unwrap();
    while st.time() < 5.0 - 1e-9 {
        st.advance(20);
        for (f, name) in st.frame().iter().zip(&names) {
            assert_eq!(
                f.flags & flag::SOLVE_FAILED,
                0,
                "{name} at t = {:.4} s",
                st.time()
            );
        }
    }
}

/// A first touch where friction would have the force pull from the first instant jams: the
/// contact goes on frictionless (flagged) instead of leaving at once. In the default scene's
/// first half second no contact starts and ends within one published ms, and R_D1's first
/// touches are such jams. The test for "zero force" at a touch was once |N| < 1e-6 (reduced);
/// the integrator's own error in N at a touch is about that (1.5e-6 with 36 RK4 steps), and
/// above it the frictional contact was taken, its force falling, to detach within the step
/// (with that test, R_D1's touch at 10 ms is no jam and this fails). It is now one step's
/// change of N.
#[test]
fn a_first_touch_that_jams_holds_on() {
    use whisker_emu::model::simulation::event;
    let b = default_scene();
    let names: Vec<&str> = b.whiskers.iter().map(|w| w.name.as_str()).collect();
    let mut st = Stepper::with_lanes(&b, Stepper::mode_bank(&b).unwrap(), 2).unwrap();
    let mut flickers = Vec::new();
    let mut jams_at_touch = 0;
    let mut was_free = vec![true; names.len()];
    while st.time() < 0.5 - 1e-9 {
        st.advance(20);
        for (i, (f, name)) in st.frame().iter().zip(&names).enumerate() {
            if f.events & event::CONTACT != 0 && f.events & event::DETACH != 0 {
                flickers.push((name.to_string(), st.time()));
            }
            if *name == "R_D1" && was_free[i] && f.phase != PhaseKind::Free {
                assert_ne!(f.flags & flag::FRICTION_JAM, 0, "R_D1 at {}", st.time());
                jams_at_touch += 1;
            }
            was_free[i] = f.phase == PhaseKind::Free;
        }
    }
    assert!(
        flickers.is_empty(),
        "touched and left within 1 ms: {flickers:?}"
    );
    assert!(jams_at_touch >= 3, "R_D1 touched {jams_at_touch} times");
}

/// With a solve at every step (`simulation.statics_interval_ticks = 1`, the reference the
/// adaptive track is measured against), R_C5 of the right array slides along a wall into a
/// stroke reversal that falls exactly on the step grid (t = 21/16 s at 8 Hz). It sticks there a
/// hair before the grid point, and the next knot, on that point, used to judge the stuck law
/// at the instant it started, where μN − |T| is zero to rounding: the law flipped three times
/// at one instant and the whisker was released (`solve_failed`). The knot now falls a step on.
#[test]
fn a_solve_at_every_step_sticks_through_a_stroke_reversal_on_the_grid() {
    use whisker_emu::model::simulation::flag;
    let text = "[simulation]\nphysics_rate_hz = 20000\npublish_rate_hz = 1000\nmodes = 8\n\
        statics_interval_ticks = 1\n[array]\npreset = \"rat-right\"\n\
        [whisking]\nkind = \"sinusoid\"\nfrequency_hz = 8.0\namplitude_deg = 45.0\n\
        offset_deg = -25.0\nphase_deg = -90.0\n\
        [[obstacles]]\nkind = \"wall\"\npoint_mm = [12.6, 0.0]\nnormal = [-1.0, 0.0]\n\
        friction = 0.4\n";
    let mut b = build_text(text).unwrap();
    b.whiskers.retain(|w| w.name == "R_C5");
    assert_eq!(b.whiskers.len(), 1);
    let mut st = Stepper::new(&b, Stepper::mode_bank(&b).unwrap());
    let mut phases = Vec::new();
    while st.time() < 1.32 - 1e-9 {
        st.advance(20);
        let f = &st.frame()[0];
        assert_eq!(
            f.flags & flag::SOLVE_FAILED,
            0,
            "R_C5 at {:.4} s",
            st.time()
        );
        if st.time() > 1.3 && phases.last() != Some(&f.phase) {
            phases.push(f.phase);
        }
    }
    assert!(
        phases.contains(&PhaseKind::Sliding),
        "R_C5 slides into the reversal: {phases:?}"
    );
}

/// Whisking periodically against a wall meets the same equilibrium problems every cycle, and
/// the whiskers answer them from memory (`simulation.recall_equilibria`) instead of solving
/// them again. What that changes is round-off: the same events at the same ticks, κ_qs and κ
/// the same to far below the track's tolerance (1e-6) — while most problems are recalled.
#[test]
fn recalled_equilibria_change_only_round_off() {
    let text = "[simulation]\nphysics_rate_hz = 20000\npublish_rate_hz = 1000\nmodes = 8\n\
        [array]\npreset = \"rat-right\"\n\
        [whisking]\nkind = \"sinusoid\"\nfrequency_hz = 8.0\namplitude_deg = 45.0\n\
        offset_deg = -25.0\nphase_deg = -90.0\n\
        [[obstacles]]\nkind = \"wall\"\npoint_mm = [12.6, 0.0]\nnormal = [-1.0, 0.0]\n\
        friction = 0.4\n";
    let names = ["R_B3", "R_C2", "R_C3", "R_D3", "R_E4"];
    let run = |recall: usize| {
        let mut b = build_text(text).unwrap();
        b.whiskers.retain(|w| names.contains(&w.name.as_str()));
        b.params.recall_equilibria = recall;
        let mut st = Stepper::new(&b, Stepper::mode_bank(&b).unwrap());
        let mut frames = Vec::new();
        while st.time() < 0.6 - 1e-9 {
            st.advance(20);
            frames.push(st.frame().to_vec());
        }
        let counts = st
            .sims()
            .iter()
            .map(|s| s.recall_counts())
            .fold((0, 0), |a, c| (a.0 + c.0, a.1 + c.1));
        (frames, counts)
    };
    let (solved, (none, _)) = run(0);
    let (recalled, (hits, solves)) = run(2048);
    assert_eq!(none, 0, "nothing is recalled without room");
    assert!(
        hits > solves,
        "most problems come back: {hits} recalled, {solves} solved"
    );
    let mut peak = [0.0f64; 5];
    for f in &solved {
        for (p, s) in peak.iter_mut().zip(f) {
            *p = p.max(s.kappa_per_m.abs());
        }
    }
    let mut events = 0;
    for (k, (a, b)) in solved.iter().zip(&recalled).enumerate() {
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            let at = format!("{} at {} ms", names[i], k + 1);
            assert_eq!(
                (x.phase, x.events, x.flags),
                (y.phase, y.events, y.flags),
                "{at}"
            );
            assert!(
                (x.kappa_per_m - y.kappa_per_m).abs() <= 1e-7 * peak[i],
                "κ of {at}"
            );
            assert!(
                (x.kappa_qs_per_m - y.kappa_qs_per_m).abs() <= 1e-9 * peak[i],
                "κ_qs of {at}"
            );
            events += (x.events != 0) as usize;
        }
    }
    assert!(
        events >= 40,
        "contacts, slides, rolls and detachments: {events}"
    );
}
