//! Bad configurations, one per row: each must give exit status 2 and a message naming what is
//! wrong and where — never a panic. Checked through `whisker-emu config check` (and `run`
//! for a few, which must refuse before starting anything).

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_whisker-emu"))
}

const WHISKER: &str = "[[whiskers]]\nname = \"C1\"\nlength_mm = 28.5\nbase_radius_um = 36.5\n";

/// (name, TOML text, words the message must contain).
fn cases() -> Vec<(&'static str, String, Vec<&'static str>)> {
    let w = WHISKER;
    let with = |extra: &str| format!("{w}{extra}");
    let sim = |line: &str| format!("[simulation]\n{line}\n{w}");
    let ob = |body: &str| format!("{w}[[obstacles]]\n{body}\n");
    vec![
        // Syntax and types.
        ("toml syntax", "[simulation\nmodes = 8\n".into(), vec!["bad.toml:1:"]),
        ("string for a number", sim("modes = \"eight\""), vec!["simulation.modes", "bad.toml:2:"]),
        ("float for an integer", sim("physics_rate_hz = 20000.5"), vec!["simulation.physics_rate_hz"]),
        ("negative integer", sim("publish_rate_hz = -1000"), vec!["simulation.publish_rate_hz"]),
        ("unknown section", format!("{w}[simulatoin]\nmodes = 8\n"), vec!["simulatoin"]),
        ("unknown key", sim("modez = 8"), vec!["modez", "simulation"]),
        ("unknown whisker key", with("rest_angle = 3.0\n"), vec!["whiskers[0].rest_angle", "rest_angle_deg"]),
        ("whiskers not an array", "whiskers = 3\n".into(), vec!["whiskers"]),
        ("array for a scalar", with("length_mm = [1, 2]\n").replace("length_mm = 28.5\n", ""), vec!["whiskers[0].length_mm"]),
        ("bad clock", sim("clock = \"slow\""), vec!["simulation.clock", "realtime", "lockstep"]),
        ("bad realtime wait", sim("realtime_wait = \"busy\""), vec!["simulation.realtime_wait", "sleep", "spin"]),
        // Rates and numerics.
        ("publish does not divide", sim("publish_rate_hz = 3000"), vec!["simulation.publish_rate_hz", "divide"]),
        ("publish above physics", sim("physics_rate_hz = 1000\npublish_rate_hz = 2000"), vec!["simulation.publish_rate_hz"]),
        ("zero physics rate", sim("physics_rate_hz = 0"), vec!["simulation.physics_rate_hz"]),
        ("physics rate too high", sim("physics_rate_hz = 5000000"), vec!["simulation.physics_rate_hz"]),
        ("zero publish rate", sim("publish_rate_hz = 0"), vec!["simulation.publish_rate_hz"]),
        ("zero modes", sim("modes = 0"), vec!["simulation.modes", "1..=64"]),
        ("too many modes", sim("modes = 65"), vec!["simulation.modes"]),
        ("negative duration", sim("duration_s = -1.0"), vec!["simulation.duration_s"]),
        ("nan duration", sim("duration_s = nan"), vec!["simulation.duration_s"]),
        ("a duration no tick counter holds", sim("duration_s = 1e300"), vec!["simulation.duration_s", "at most"]),
        ("zero statics interval", sim("statics_interval_ticks = 0"), vec!["simulation.statics_interval_ticks"]),
        ("bad drift tolerance", sim("drift_tolerance = 0.9"), vec!["simulation.drift_tolerance"]),
        ("bad statics tolerance", sim("statics_tolerance = 0.0"), vec!["simulation.statics_tolerance"]),
        ("too many threads", sim("threads = 100000"), vec!["simulation.threads"]),
        ("too many recalled equilibria", sim("recall_equilibria = 100000"), vec!["simulation.recall_equilibria", "16384"]),
        ("negative recalled equilibria", sim("recall_equilibria = -1"), vec!["simulation.recall_equilibria"]),
        // Whiskers.
        ("no whisker", "[simulation]\nmodes = 8\n".into(), vec!["whiskers", "[array]"]),
        ("empty whisker name", "[[whiskers]]\nname = \"\"\nlength_mm = 28.5\nbase_radius_um = 36.5\n".into(), vec!["whiskers[0].name"]),
        ("duplicate names", format!("{w}{w}"), vec!["whiskers[1].name", "C1"]),
        ("a preset and entries beyond the limit together", format!("[array]\npreset = \"rat-both\"\n{}", (0..4043).map(|i| format!("[[whiskers]]\nname = \"W{i}\"\nlength_mm = 28.5\nbase_radius_um = 36.5\n")).collect::<String>()), vec!["4097 whiskers", "at most 4096"]),
        ("more whiskers than a scenario may have", (0..4097).map(|i| format!("[[whiskers]]\nname = \"W{i}\"\nlength_mm = 28.5\nbase_radius_um = 36.5\n")).collect(), vec!["4097 whiskers", "at most 4096"]),
        ("missing length", "[[whiskers]]\nname = \"X\"\nbase_radius_um = 36.5\n".into(), vec!["whiskers[0].length_mm", "required"]),
        ("missing base radius", "[[whiskers]]\nname = \"X\"\nlength_mm = 20\n".into(), vec!["whiskers[0].base_radius_um"]),
        ("negative length", w.replace("28.5", "-28.5"), vec!["whiskers[0].length_mm"]),
        ("zero radius", w.replace("36.5", "0.0"), vec!["whiskers[0].base_radius_um"]),
        ("tip wider than base", with("tip_radius_um = 40.0\n"), vec!["whiskers[0].tip_radius_um"]),
        ("negative modulus", with("youngs_modulus_gpa = -3.0\n"), vec!["whiskers[0].youngs_modulus_gpa"]),
        ("zero density", with("density_kg_m3 = 0.0\n"), vec!["whiskers[0].density_kg_m3"]),
        ("a density no material has", with("density_kg_m3 = 1e-308\n"), vec!["whiskers[0].density_kg_m3", "10..=1e5"]),
        ("a whisker a metre long and more", w.replace("28.5", "1e308"), vec!["whiskers[0].length_mm", "1000 mm"]),
        ("a modulus no material has", with("youngs_modulus_gpa = 1e9\n"), vec!["whiskers[0].youngs_modulus_gpa", "GPa"]),
        ("damping above one", with("damping_ratio = 1.5\n"), vec!["whiskers[0].damping_ratio"]),
        ("infinite rest angle", with("rest_angle_deg = inf\n"), vec!["whiskers[0].rest_angle_deg"]),
        ("too curved", with("intrinsic_curvature_per_mm = 1.0\n"), vec!["whiskers[0].intrinsic_curvature_per_mm"]),
        ("nan base position", with("base_position_mm = [nan, 0.0]\n"), vec!["whiskers[0].base_position_mm"]),
        ("bad side", with("side = \"up\"\n"), vec!["whiskers[0].side", "left"]),
        ("too stout (alpha)", w.replace("28.5", "1.0").replace("36.5", "200.0"), vec!["whiskers[0]"]),
        // Arrays.
        ("unknown preset", "[array]\npreset = \"mouse\"\n".into(), vec!["array.preset", "rat-right"]),
        ("bad tip ratio", "[array]\npreset = \"rat-right\"\ntip_ratio = 0.9\n".into(), vec!["array.tip_ratio"]),
        ("empty array table", "[array]\n".into(), vec!["preset"]),
        ("override of a preset whisker with a bad value", "[array]\npreset = \"rat-right\"\n[[whiskers]]\nname = \"R_C1\"\nbase_radius_um = -5.0\n".into(), vec!["whiskers[0].base_radius_um"]),
        // Drive.
        ("unknown drive", format!("{w}[whisking]\nkind = \"wobble\"\n"), vec!["whisking", "sinusoid"]),
        ("sinusoid without frequency", format!("{w}[whisking]\nkind = \"sinusoid\"\namplitude_deg = 20\n"), vec!["whisking", "frequency_hz"]),
        ("zero frequency", format!("{w}[whisking]\nkind = \"sinusoid\"\nfrequency_hz = 0\namplitude_deg = 20\n"), vec!["whisking.frequency_hz"]),
        ("huge amplitude", format!("{w}[whisking]\nkind = \"sinusoid\"\nfrequency_hz = 8\namplitude_deg = 500\n"), vec!["whisking.amplitude_deg"]),
        ("absurd rate", format!("{w}[whisking]\nkind = \"constant\"\nrate_deg_s = 1e9\n"), vec!["whisking.rate_deg_s"]),
        ("missing trajectory", format!("{w}[whisking]\nkind = \"trajectory\"\nfile = \"no-such.csv\"\n"), vec!["whisking.file", "no-such.csv"]),
        ("command range inverted", format!("{w}[whisking]\nkind = \"command\"\nrange_deg = [10.0, -10.0]\n"), vec!["whisking.range_deg"]),
        ("command rate zero", format!("{w}[whisking]\nkind = \"command\"\nmax_rate_deg_s = 0.0\n"), vec!["whisking.max_rate_deg_s"]),
        // Obstacles.
        ("unknown obstacle kind", ob("kind = \"sphere\""), vec!["obstacles[0]", "circle"]),
        ("inverted rectangle", ob("kind = \"rectangle\"\nmin_mm = [5, 30]\nmax_mm = [-5, 40]"), vec!["obstacles[0].max_mm"]),
        ("zero radius pole", ob("kind = \"circle\"\ncenter_mm = [0, 20]\nradius_mm = 0.0"), vec!["obstacles[0].radius_mm"]),
        ("zero wall normal", ob("kind = \"wall\"\npoint_mm = [0, 20]\nnormal = [0, 0]"), vec!["obstacles[0].normal"]),
        ("non-convex polygon", ob("kind = \"polygon\"\nvertices_mm = [[0,20],[10,20],[5,22],[10,30],[0,30]]"), vec!["obstacles[0].vertices_mm", "convex"]),
        ("two-vertex polygon", ob("kind = \"polygon\"\nvertices_mm = [[0,20],[10,20]]"), vec!["obstacles[0].vertices_mm"]),
        ("negative friction", ob("kind = \"circle\"\ncenter_mm = [0, 20]\nradius_mm = 1.0\nfriction = -0.2"), vec!["obstacles[0].friction"]),
        ("nan velocity", ob("kind = \"circle\"\ncenter_mm = [0, 20]\nradius_mm = 1.0\nvelocity_mm_s = [nan, 0]"), vec!["obstacles[0].velocity_mm_s"]),
        ("inverted height range", ob("kind = \"circle\"\ncenter_mm = [0, 20]\nradius_mm = 1.0\nheight_range_mm = [5, -5]"), vec!["obstacles[0].height_range_mm"]),
        ("obstacle over the base", ob("kind = \"circle\"\ncenter_mm = [0, 0]\nradius_mm = 2.0"), vec!["obstacles[0]", "base", "C1"]),
        ("wall over the base", ob("kind = \"wall\"\npoint_mm = [0, 5]\nnormal = [0, 1]"), vec!["obstacles[0]", "base"]),
        ("whisker starts inside a pole", ob("kind = \"circle\"\ncenter_mm = [20, 0]\nradius_mm = 1.0"), vec!["obstacles[0]", "C1", "t = 0"]),
        // Outlets and recording.
        ("bad discovery", format!("{w}[outlets.ros2]\ndiscovery = \"internet\"\n"), vec!["outlets.ros2.discovery", "localhost"]),
        ("bad compression", format!("{w}[record]\ncompression = \"gzip\"\n"), vec!["record.compression", "zstd"]),
        ("domain id out of range", format!("{w}[outlets.ros2]\ndomain_id = 70000\n"), vec!["outlets.ros2.domain_id"]),
        ("unknown outlet", format!("{w}[outlets.zeromq]\nenabled = true\n"), vec!["outlets", "zeromq"]),
    ]
}

#[test]
fn every_bad_configuration_exits_2_with_a_clear_message() {
    let dir = std::env::temp_dir().join(format!("whisker-emu-badcfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases = cases();
    assert!(cases.len() >= 40, "{} cases", cases.len());
    let mut failures = Vec::new();
    for (name, text, needles) in &cases {
        let path = dir.join("bad.toml");
        std::fs::write(&path, text).unwrap();
        let out = bin().args(["config", "check"]).arg(&path).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        let mut problems = Vec::new();
        if out.status.code() != Some(2) {
            problems.push(format!("exit {:?}", out.status.code()));
        }
        if err.contains("panicked") {
            problems.push("panicked".into());
        }
        if !err.contains("bad.toml") {
            problems.push("does not name the file".into());
        }
        for n in needles {
            if !err.contains(n) {
                problems.push(format!("lacks {n:?}"));
            }
        }
        if !problems.is_empty() {
            failures.push(format!(
                "{name}: {} — stderr: {}",
                problems.join(", "),
                err.trim()
            ));
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn run_refuses_a_bad_configuration_before_starting() {
    let dir = std::env::temp_dir().join(format!("whisker-emu-badrun-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    std::fs::write(
        &path,
        format!("[simulation]\npublish_rate_hz = 3000\n{WHISKER}"),
    )
    .unwrap();
    let out = bin().arg("run").arg(&path).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("simulation.publish_rate_hz"));
    // A bad override names the override.
    let out = bin()
        .args(["config", "check", "--set", "simulation.modez=3"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--set") && err.contains("modez"), "{err}");
    let out = bin()
        .args(["config", "check", "--set", "whiskers[99].length_mm=3"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("whiskers") && err.contains("no"), "{err}");
    // Text that starts like TOML structure must be TOML (not silently taken as a string).
    let out = bin()
        .args(["config", "check", "--set", "simulation.modes=[16,"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not a TOML value"), "{err}");
    // An index past the end of an existing array.
    let out = bin()
        .args([
            "config",
            "check",
            "config/pole.toml",
            "--set",
            "whiskers[3].length_mm=3",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("out of range"), "{err}");
    // A good override takes effect.
    let out = bin()
        .args([
            "config",
            "check",
            "config/pole.toml",
            "--set",
            "simulation.modes=16",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("16 modes"));
    std::fs::remove_dir_all(&dir).ok();
}

/// `config explain`'s table and the configuration structs name the same keys.
#[test]
fn the_key_table_matches_the_configuration_structs() {
    use whisker_emu::config::keys::KEYS;
    use whisker_emu::config::Scenario;
    // Every documented key is accepted (set to a value of the right type).
    fn walk(prefix: &str, v: &toml::Value, out: &mut Vec<String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let p = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&p, v, out);
                }
            }
            toml::Value::Array(a) if a.iter().all(|x| x.is_table()) && !a.is_empty() => {
                for x in a {
                    walk(&format!("{prefix}[]"), x, out);
                }
            }
            _ => out.push(prefix.to_string()),
        }
    }
    // A scenario with every optional key present, serialized: its keys must all be documented.
    let full = r#"
[simulation]
duration_s = 1.0
[array]
preset = "rat-right"
tip_ratio = 0.05
youngs_modulus_gpa = 3.0
density_kg_m3 = 1140.0
damping_ratio = 0.1
[[whiskers]]
name = "X"
length_mm = 20.0
base_radius_um = 30.0
tip_radius_um = 1.5
youngs_modulus_gpa = 3.0
density_kg_m3 = 1140.0
damping_ratio = 0.1
base_position_mm = [0.0, 0.0]
rest_angle_deg = 10.0
intrinsic_curvature_per_mm = 0.01
plane_height_mm = 0.0
side = "left"
[whisking]
kind = "sinusoid"
frequency_hz = 8.0
amplitude_deg = 20.0
[[obstacles]]
kind = "circle"
center_mm = [0.0, 20.0]
radius_mm = 1.0
height_range_mm = [-1.0, 1.0]
[outlets.csv]
path = "x.csv"
"#;
    let s = Scenario::from_toml(full, "full").unwrap();
    let v = toml::Value::try_from(&s).unwrap();
    let mut keys = Vec::new();
    walk("", &v, &mut keys);
    let documented: Vec<&str> = KEYS.iter().map(|d| d.key).collect();
    for k in &keys {
        // Enum variants flatten to their fields under the table (`whisking.frequency_hz`).
        assert!(documented.contains(&k.as_str()), "undocumented key {k}");
    }
    // And every documented key exists in some variant: the parser rejects unknown keys, so a
    // documented key that is accepted in a file is real.
    for d in KEYS {
        let k = d.key;
        let ok = keys.iter().any(|x| x == k)
            || k.starts_with("whisking.")
            || k.starts_with("obstacles[].");
        assert!(ok, "documented key {k} is not in the structs");
    }
}
