//! The first touch located against its analytic time: a straight whisker turning at a constant
//! rate onto a wall (its tip touches first) and onto a pole (touched inside its length).

use super::*;

const RATE: f64 = 2.0;

fn sim() -> WhiskerSim {
    let setup = WhiskerSetup {
        name: "ref".into(),
        whisker: Whisker::paper_reference(),
        base_offset_m: [0.0, 0.0],
        rest_angle_rad: 0.0,
        curvature_per_m: 0.0,
        plane_height_m: 0.0,
        mirrored: false,
    };
    let params = SimParams {
        modes: 4,
        ..SimParams::default()
    };
    let bank = Arc::new(ModeBank::new(&[setup.whisker.s_tip()], params.modes).unwrap());
    WhiskerSim::new(setup, params, bank)
}

fn scene(o: Obstacle) -> Scene {
    Scene::new(
        vec![o],
        Drive::Constant { rate: RATE },
        BaseMotion::at_rest([0.0, 0.0], 0.0),
    )
}

/// The touch located from a bracket of one step around `t_star`.
fn located(sim: &mut WhiskerSim, scene: &Scene, t_star: f64) -> (f64, Touch) {
    let (lo, hi) = (t_star - 2e-5, t_star + 3e-5);
    let (g_lo, g_hi) = (
        sim.gap_at(scene, 0, lo, true),
        sim.gap_at(scene, 0, hi, true),
    );
    assert!(g_lo > 0.0 && g_hi < 0.0, "a bracket: {g_lo} {g_hi}");
    sim.locate_contact(scene, 0, (lo, g_lo), (hi, g_hi))
}

/// Just past the touch, by less than the tolerance (and the rounding of the gap, ~1e-17 s).
fn assert_at(t: f64, t_star: f64) {
    assert!(
        t - t_star >= -1e-15 && t - t_star <= CONTACT_TIME_TOL_S + 1e-15,
        "located {t:.17e}, analytic {t_star:.17e} ({:.2e} s)",
        t - t_star
    );
}

#[test]
fn a_wall_is_touched_by_the_tip_at_its_analytic_time() {
    let mut sim = sim();
    let l = sim.setup.whisker.params().length_m;
    for frac in [0.1, 0.4, 0.8] {
        let y = frac * l;
        let sc = scene(Obstacle::wall([0.0, y], [0.0, -1.0], 0.3).unwrap());
        // The tip (l cos θ, l sin θ) at θ = RATE·t reaches y.
        let t_star = (y / l).asin() / RATE;
        let (t, touch) = located(&mut sim, &sc, t_star);
        assert_eq!(touch, Touch::TipOnFace { face: 0 }, "wall at {frac} L");
        assert_at(t, t_star);
    }
}

#[test]
fn a_pole_is_touched_inside_the_whisker_at_its_analytic_time_and_place() {
    let mut sim = sim();
    let l = sim.setup.whisker.params().length_m;
    let (r, c) = (0.5e-3, [0.55 * l, 0.3 * l]);
    let sc = scene(Obstacle::circle(c, r, 0.3).unwrap());
    // The whisker's line at angle θ passes at R·sin(α − θ) from the centre: r at first touch.
    let (big_r, alpha) = (c[0].hypot(c[1]), c[1].atan2(c[0]));
    let theta = alpha - (r / big_r).asin();
    let t_star = theta / RATE;
    let (t, touch) = located(&mut sim, &sc, t_star);
    let Touch::Circle { arc } = touch else {
        panic!("{touch:?}");
    };
    assert!(
        (arc - big_r * (alpha - theta).cos()).abs() < 1e-9,
        "arc {arc}"
    );
    assert_at(t, t_star);
}
