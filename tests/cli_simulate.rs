//! `whisker-emu simulate` end to end: the CSV contract of DESIGN §5, a trajectory drive read
//! from a file next to the scenario, plots, and the exit status of bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_whisker-emu"))
}

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("whisker-emu-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn simulate(args: &[&str]) -> Output {
    bin().arg("simulate").args(args).output().unwrap()
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The rows of a CSV file as header → column index and string cells.
fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

#[test]
fn the_csv_has_the_design_columns_one_row_per_whisker_per_published_tick() {
    let d = scratch("csv");
    let out = d.join("pole.csv");
    ok(&simulate(&[
        "config/pole.toml",
        "--duration",
        "0.15",
        "--out",
        out.to_str().unwrap(),
    ]));
    let (header, rows) = read_csv(&out);
    let first = [
        "t_s",
        "whisker",
        "phase",
        "contact_s",
        "base_angle_rad",
        "kappa_per_m",
        "dkappa_per_m_s",
        "moment_nm",
        "kappa_qs_per_m",
    ];
    assert_eq!(&header[..first.len()], &first);
    for extra in [
        "force_x_n",
        "force_y_n",
        "contact_x_m",
        "contact_y_m",
        "flags",
        "event",
    ] {
        col(&header, extra);
    }
    // pole.toml publishes at 1 kHz: 150 frames of one whisker.
    assert_eq!(rows.len(), 150);
    let (t, ph, eps, ev, kq) = (
        col(&header, "t_s"),
        col(&header, "phase"),
        col(&header, "contact_s"),
        col(&header, "event"),
        col(&header, "kappa_qs_per_m"),
    );
    let mut phases = Vec::new();
    let mut events = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), header.len(), "row {i}: {r:?}");
        let ti: f64 = r[t].parse().unwrap();
        assert!(
            (ti - (i + 1) as f64 * 1e-3).abs() < 1e-12,
            "row {i}: t = {ti}"
        );
        assert!(["free", "rolling", "sliding"].contains(&r[ph].as_str()));
        if r[ph] == "free" {
            assert!(r[eps].is_empty(), "contact_s while free: {r:?}");
            assert_eq!(r[kq].parse::<f64>().unwrap(), 0.0);
        } else {
            let e: f64 = r[eps].parse().unwrap();
            assert!(e > 0.0 && e < 1.0, "{r:?}");
        }
        if phases.last() != Some(&r[ph]) {
            phases.push(r[ph].clone());
        }
        if !r[ev].is_empty() {
            events.push(r[ev].clone());
        }
    }
    // Whisking at 8 Hz onto the pole: it touches during protraction and leaves on retraction.
    assert_eq!(phases, ["free", "rolling", "free"], "{events:?}");
    assert!(events.iter().any(|e| e.contains("contact")), "{events:?}");
    assert!(events.iter().any(|e| e.contains("detach")), "{events:?}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_trajectory_file_next_to_the_scenario_drives_the_base_angle() {
    let d = scratch("trajectory");
    std::fs::write(
        d.join("angles.csv"),
        "t_s,angle_deg\n0.0,0.0\n0.01,10.0\n0.02,10.0\n0.03,-5.0\n",
    )
    .unwrap();
    std::fs::write(
        d.join("scene.toml"),
        "[simulation]\nphysics_rate_hz = 20000\npublish_rate_hz = 1000\nduration_s = 0.04\n\
         [[whiskers]]\nname = \"C1\"\nlength_mm = 28.5\nbase_radius_um = 36.5\ntip_radius_um = 1.8\n\
         rest_angle_deg = 30.0\n\
         [whisking]\nkind = \"trajectory\"\nfile = \"angles.csv\"\n",
    )
    .unwrap();
    let out = d.join("out.csv");
    ok(&simulate(&[
        d.join("scene.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    let (header, rows) = read_csv(&out);
    assert_eq!(rows.len(), 40);
    let (t, a) = (col(&header, "t_s"), col(&header, "base_angle_rad"));
    for r in &rows {
        let ti: f64 = r[t].parse().unwrap();
        let deg = if ti <= 0.01 {
            1000.0 * ti
        } else if ti <= 0.02 {
            10.0
        } else if ti <= 0.03 {
            10.0 - 1500.0 * (ti - 0.02)
        } else {
            -5.0
        };
        let want = (30.0 + deg).to_radians();
        let got: f64 = r[a].parse().unwrap();
        assert!((got - want).abs() < 1e-9, "t = {ti}: {got} vs {want}");
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn plots_are_written_as_svg_and_png() {
    let d = scratch("plot");
    for ext in ["svg", "png"] {
        let plot = d.join(format!("pole.{ext}"));
        ok(&simulate(&[
            "config/pole.toml",
            "--duration",
            "0.1",
            "--out",
            d.join("pole.csv").to_str().unwrap(),
            "--plot",
            plot.to_str().unwrap(),
        ]));
        let bytes = std::fs::read(&plot).unwrap();
        assert!(bytes.len() > 10_000, "{ext}: {} bytes", bytes.len());
        if ext == "svg" {
            let text = String::from_utf8(bytes).unwrap();
            assert!(text.starts_with("<svg"), "{}", &text[..80]);
            assert!(text.contains("rolling"), "the phase legend is missing");
        } else {
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        }
    }
    std::fs::remove_dir_all(&d).ok();
}

/// Bad input: exit status 2 and a message that says what and where.
#[test]
fn bad_input_exits_2_with_a_message_naming_the_problem() {
    let d = scratch("bad");
    let bad_key = d.join("bad_key.toml");
    std::fs::write(
        &bad_key,
        "[simulation]\nphysics_rate_hz = 20000\n\n[[whiskers]]\nname = \"C1\"\nlength_mm = 28.5\n\
         base_radius_um = 36.5\ntip_radius_um = 1.8\nrest_angle_dge = 3.0\n",
    )
    .unwrap();
    let bad_value = d.join("bad_value.toml");
    std::fs::write(
        &bad_value,
        "[simulation]\nphysics_rate_hz = 20000\npublish_rate_hz = 3000\nduration_s = 0.1\n\
         [[whiskers]]\nname = \"C1\"\nlength_mm = 28.5\nbase_radius_um = 36.5\ntip_radius_um = 1.8\n",
    )
    .unwrap();
    let missing_traj = d.join("missing_traj.toml");
    std::fs::write(
        &missing_traj,
        "[simulation]\nduration_s = 0.1\n\
         [[whiskers]]\nname = \"C1\"\nlength_mm = 28.5\nbase_radius_um = 36.5\ntip_radius_um = 1.8\n\
         [whisking]\nkind = \"trajectory\"\nfile = \"nowhere.csv\"\n",
    )
    .unwrap();
    let csv = d.join("o.csv");
    let csv = csv.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &[&str])> = vec![
        (
            vec![bad_key.to_str().unwrap(), "--duration", "0.1", "--out", csv],
            &[
                "bad_key.toml:9:",
                "whiskers[0].rest_angle_dge",
                "rest_angle_deg",
            ],
        ),
        (
            vec![bad_value.to_str().unwrap(), "--out", csv],
            &["simulation.publish_rate_hz", "divide"],
        ),
        (
            vec![missing_traj.to_str().unwrap(), "--out", csv],
            &["whisking.file", "nowhere.csv"],
        ),
        (
            vec!["config/pole.toml", "--duration", "-1", "--out", csv],
            &["--duration"],
        ),
        (
            vec!["config/pole.toml", "--out", "x.parquet"],
            &["x.parquet", ".csv"],
        ),
        (
            vec!["config/pole.toml", "--out", csv, "--plot", "x.gif"],
            &["x.gif"],
        ),
        (
            vec!["no/such/file.toml", "--out", csv],
            &["no/such/file.toml"],
        ),
        (
            vec!["config/pole.toml", "--out", "/proc/no/such/dir/x.csv"],
            &["/proc/no/such/dir", "os error"],
        ),
    ];
    for (args, needles) in cases {
        let out = simulate(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: {n:?} not in: {err}");
        }
        // The cause is said once (not again as the error's source).
        assert!(err.matches("os error").count() <= 1, "{args:?}: {err}");
    }
    std::fs::remove_dir_all(&d).ok();
}
