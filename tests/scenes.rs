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
