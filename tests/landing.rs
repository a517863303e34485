//! Landings against a wall. The right array whisking at 8 Hz, ±45° about −25°, against a wall
//! most whiskers reach: the short whiskers of the caudal arcs (B5, C5, D5, D6, A5) press on it
//! until their tangent contact's branch ends, snap, and land on it again, released while their
//! rest shape lies deep past the wall. Each landing has to be found (a tip pushed until it lies
//! along the wall, a tangent contact, a stuck one), never let through the wall (which the
//! emulator reports as a failed solve).

use whisker_emu::config::Scenario;
use whisker_emu::engine::stepper::Stepper;
use whisker_emu::model::simulation::{event, flag, PhaseKind};
use whisker_emu::scenario::{build, Origin};

const MU: f64 = 0.4;
const WALL_X_M: f64 = 0.0126;

/// The right array against a wall at x = 12.6 mm (normal −x, μ = 0.4).
const SCENE: &str = "[simulation]\nphysics_rate_hz = 20000\npublish_rate_hz = 1000\nmodes = 8\n\
     [array]\npreset = \"rat-right\"\n\
     [whisking]\nkind = \"sinusoid\"\nfrequency_hz = 8.0\namplitude_deg = 45.0\n\
     offset_deg = -25.0\nphase_deg = -90.0\n\
     [[obstacles]]\nkind = \"wall\"\npoint_mm = [12.6, 0.0]\nnormal = [-1.0, 0.0]\n\
     friction = 0.4\n";

fn stepper(text: &str) -> (Stepper, Vec<String>) {
    let scenario = Scenario::from_toml(text, "landing").unwrap();
    let built = build(
        &scenario,
        &Origin {
            name: "landing".into(),
            dir: ".".into(),
        },
    )
    .unwrap();
    let names = built.whiskers.iter().map(|w| w.name.clone()).collect();
    let st = Stepper::with_lanes(&built, Stepper::mode_bank(&built).unwrap(), 2).unwrap();
    (st, names)
}

/// Two whisk cycles: every sample free of failed solves, every contact on the wall with its
/// force pushing and inside the Coulomb cone, and the caudal whiskers' snaps landed.
#[test]
fn whiskers_snapping_off_a_wall_land_on_it_and_never_pass_through() {
    let (mut st, names) = stepper(SCENE);
    let mut landed = vec![0usize; names.len()];
    // Contact samples sliding (force on the cone's edge) and inside the cone, with friction on.
    let (mut on_cone, mut inside_cone) = (0usize, 0usize);
    while st.time() < 0.25 - 1e-9 {
        st.advance(20);
        let t = st.time();
        for (i, f) in st.frame().iter().enumerate() {
            let who = &names[i];
            assert_eq!(
                f.flags & flag::SOLVE_FAILED,
                0,
                "{who} at t = {t:.4} s: a failed solve or a landing not found"
            );
            if f.phase == PhaseKind::Free {
                continue;
            }
            if f.events & event::SNAP != 0 {
                landed[i] += 1;
            }
            let [fx, fy] = f.force_n;
            let [cx, _] = f.contact_point_m;
            assert!(
                (cx - WALL_X_M).abs() < 1e-9,
                "{who} at t = {t:.4} s: contact at x = {cx} m, off the wall"
            );
            // The wall's normal is −x: it can only push the whisker that way.
            assert!(
                fx <= 1e-12,
                "{who} at t = {t:.4} s: the wall pulls, F_x = {fx} N"
            );
            assert!(
                fy.abs() <= MU * fx.abs() * (1.0 + 1e-6) + 1e-12,
                "{who} at t = {t:.4} s: force ({fx}, {fy}) N outside the friction cone"
            );
            if f.flags & flag::FRICTION_JAM == 0 && fx < -1e-9 {
                if fy.abs() >= 0.999 * MU * fx.abs() {
                    on_cone += 1;
                } else {
                    inside_cone += 1;
                }
            }
        }
    }
    // Friction acts: contacts slide on the cone's edge and stick inside it.
    assert!(
        on_cone > 0 && inside_cone > 0,
        "{on_cone} sliding and {inside_cone} stuck contact samples"
    );
    for who in ["R_B5", "R_C5", "R_D5", "R_D6"] {
        let i = names.iter().position(|n| n == who).unwrap();
        assert!(landed[i] > 0, "{who} never landed after a snap");
    }
}

/// A block in front of the right array, into which the whisk presses R_B2 and R_C5 12–30 mm past
/// its surface: when they snap, every equilibrium on the block crosses it elsewhere. Such a
/// landing, flagged as a second contact (which the model ignores), is the last resort; the
/// whisker is never let through the block. Over the first 0.2 s: at 168 ms R_B2's contact on a
/// corner reaches the quasi-static bound and snaps, and must not land back on that branch at
/// once (it used to, until the events re-firing at one instant released it).
#[test]
fn a_whisker_pressed_deep_into_a_block_lands_with_a_second_contact_not_through_it() {
    let block = SCENE.replace(
        "[[obstacles]]\nkind = \"wall\"\npoint_mm = [12.6, 0.0]\nnormal = [-1.0, 0.0]\n",
        "[[obstacles]]\nkind = \"polygon\"\n\
         vertices_mm = [[14.0, -30.0], [24.0, -30.0], [24.0, 10.0], [14.0, 4.0]]\n",
    );
    assert!(block.contains("polygon"));
    let (mut st, names) = stepper(&block);
    let b2 = names.iter().position(|n| n == "R_B2").unwrap();
    // A landing after a snap (a sample in contact with the snap event) flagged as crossing.
    let mut second = false;
    while st.time() < 0.2 - 1e-9 {
        st.advance(20);
        for (f, who) in st.frame().iter().zip(&names) {
            assert_eq!(
                f.flags & flag::SOLVE_FAILED,
                0,
                "{who} at t = {:.4} s: a failed solve or a landing not found",
                st.time()
            );
        }
        let f = &st.frame()[b2];
        second |= f.phase != PhaseKind::Free
            && f.events & event::SNAP != 0
            && f.flags & flag::SECOND_CONTACT != 0;
    }
    assert!(second, "R_B2 never landed with a second contact");
}
