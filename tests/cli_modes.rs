//! `whisker-emu modes` end to end: the binary, its JSON contract and its errors.

use std::process::Command;

use whisker_emu::model::modes::{ExactModes, TipCondition};
use whisker_emu::model::whisker::Whisker;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_whisker-emu"))
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = bin().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn json_contract_for_the_reference_whisker() {
    let v = json(&[
        "modes",
        "--bc",
        "pinned",
        "--contact-s",
        "0.2",
        "--count",
        "5",
        "--json",
    ]);
    assert_eq!(v["bc"], "pinned");
    assert_eq!(v["contact_s"], 0.2);
    assert_eq!(v["k_s"], 0.0304);
    let modes = v["modes"].as_array().unwrap();
    assert_eq!(modes.len(), 5);
    let exact = ExactModes::solve(TipCondition::Pinned, 0.2, 5).unwrap();
    for (m, e) in modes.iter().zip(&exact.modes) {
        let kappa = m["kappa"].as_f64().unwrap();
        assert_eq!(kappa, e.kappa);
        assert!((m["omega_rad_s"].as_f64().unwrap() - kappa / 0.0304).abs() < 1e-9);
        assert!(
            (m["frequency_hz"].as_f64().unwrap() - kappa / (2.0 * std::f64::consts::PI * 0.0304))
                .abs()
                < 1e-9
        );
    }
}

#[test]
fn free_condition_defaults_to_the_tip() {
    let v = json(&["modes", "--bc", "free", "--json"]);
    assert_eq!(
        v["contact_s"].as_f64().unwrap(),
        Whisker::paper_reference().s_tip()
    );
    assert_eq!(v["modes"].as_array().unwrap().len(), 8);
}

#[test]
fn whisker_from_a_configuration() {
    let dir = std::env::temp_dir().join(format!("whisker-emu-cli-modes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("one.toml");
    std::fs::write(&path, "[[whiskers]]\nname = \"C1\"\nlength_mm = 28.5\nbase_radius_um = 36.5\ntip_radius_um = 1.8\n").unwrap();
    let p = path.to_str().unwrap();
    let v = json(&[
        "modes",
        "--bc",
        "free",
        "--config",
        p,
        "--whisker",
        "C1",
        "--count",
        "3",
        "--json",
    ]);
    let s_tip = 1.8 / 36.5;
    assert!((v["contact_s"].as_f64().unwrap() - s_tip).abs() < 1e-15);
    // k = 2L/c_wave with the default material (E = 3 GPa, ρ = 1140 kg/m³).
    let l = 28.5e-3 / (1.0 - s_tip);
    let k = 2.0 * l / (36.5e-6 / l * (3.0e9f64 / 1140.0).sqrt());
    assert!((v["k_s"].as_f64().unwrap() / k - 1.0).abs() < 1e-12);
    let out = bin()
        .args(["modes", "--bc", "free", "--config", p, "--whisker", "D9"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no whisker named `D9`"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_input_exits_2_with_a_message() {
    let cases: &[(&[&str], &str)] = &[
        (&["modes", "--bc", "pinned"], "--contact-s is required"),
        (&["modes", "--bc", "hinged"], "unknown tip condition"),
        (&["modes", "--bc", "free", "--count", "0"], "outside 1..=64"),
        (
            &["modes", "--bc", "free", "--count", "65"],
            "outside 1..=64",
        ),
        (
            &["modes", "--bc", "clamped", "--contact-s", "1.5"],
            "outside (0, 1)",
        ),
        (
            &["modes", "--bc", "clamped", "--contact-s", "NaN"],
            "outside (0, 1)",
        ),
        (
            &["modes", "--bc", "clamped", "--contact-s", "0.01"],
            "beyond the tip",
        ),
        (
            &[
                "modes",
                "--bc",
                "free",
                "--config",
                "/nonexistent/x.toml",
                "--whisker",
                "C1",
            ],
            "cannot read configuration",
        ),
        (&["modes", "--bc", "free", "--whisker", "C1"], "--config"),
    ];
    for (args, needle) in cases {
        let out = bin().args(*args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn readable_table_and_help() {
    let out = bin()
        .args([
            "modes",
            "--bc",
            "clamped",
            "--contact-s",
            "0.1",
            "--count",
            "2",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("clamped tip at ε = 0.100000"));
    assert_eq!(text.lines().count(), 4, "{text}");
    let help = bin().args(["modes", "--help"]).output().unwrap();
    assert!(help.status.success());
    assert!(String::from_utf8_lossy(&help.stdout).contains("reference whisker"));
}
