//! No panic on bad input, however bad: every key that `config explain` lists, set to hostile
//! values (NaN, infinities, extremes, wrong types, empty arrays and tables) on each shipped
//! scenario, is either refused with a message or accepted — and what is accepted then steps
//! for 0.1 s of simulated time (long enough for the default scene's first contacts) without
//! a panic and with finite signals.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use whisker_emu::config::keys::KEYS;
use whisker_emu::config::{Scenario, DEFAULT_TOML};
use whisker_emu::engine::stepper::Stepper;
use whisker_emu::scenario::{build, Built, Origin};

const HOSTILE: &[&str] = &[
    "0",
    "-1",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    "1e-308",
    "-0.0",
    "0.5",
    "100000",
    "4294967296",
    "true",
    "\"\"",
    "\"abc\"",
    "[]",
    "[1.0, 2.0, 3.0]",
    "[nan, 1.0]",
    "[1e308, -1e308]",
    "{}",
];

fn scenarios() -> Vec<(String, Origin)> {
    let mut v = vec![(
        DEFAULT_TOML.to_string(),
        Origin {
            name: "default".into(),
            dir: ".".into(),
        },
    )];
    for f in ["config/pole.toml", "config/paper-fig3.toml"] {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(f);
        v.push((std::fs::read_to_string(&p).unwrap(), Origin::file(&p)));
    }
    v
}

/// The scenario with `set` applied: built, or the error's message (which must say something).
fn load(text: &str, origin: &Origin, set: &str) -> Option<Built> {
    let sets = [set.to_string()];
    match Scenario::with_overrides(text, &origin.name, &sets) {
        Err(e) => {
            assert!(!e.to_string().trim().is_empty(), "{set}: empty message");
            None
        }
        Ok((s, _)) => match build(&s, origin) {
            Err(e) => {
                assert!(!e.to_string().trim().is_empty(), "{set}: empty message");
                None
            }
            Ok(b) => Some(b),
        },
    }
}

/// Steps `b` for 0.1 s on one thread; every published signal must be finite.
fn step(b: &Built, what: &str) {
    let bank = match Stepper::mode_bank(b) {
        Ok(bank) => bank,
        // A runtime failure with a message (exit 1 at the CLI) is an answer, not a panic.
        Err(e) => {
            assert!(!e.to_string().is_empty(), "{what}");
            return;
        }
    };
    let mut st = Stepper::new(b, bank);
    let ticks = (0.1 * b.physics_rate_hz as f64) as u64;
    while st.tick() < ticks {
        if st.advance(ticks - st.tick()) {
            for s in st.frame() {
                assert!(
                    s.kappa_per_m.is_finite() && s.dkappa_per_m_s.is_finite(),
                    "{what}: κ = {}, dκ/dt = {} at tick {}",
                    s.kappa_per_m,
                    s.dkappa_per_m_s,
                    st.tick()
                );
            }
        }
    }
}

#[test]
fn hostile_values_of_every_key_are_refused_or_run() {
    let mut panics = Vec::new();
    let mut accepted = Vec::new();
    let mut tried = 0;
    for (text, origin) in &scenarios() {
        for doc in KEYS {
            let key = doc.key.replace("[]", "[0]");
            for v in HOSTILE {
                let set = format!("{key}={v}");
                tried += 1;
                match catch_unwind(AssertUnwindSafe(|| load(text, origin, &set))) {
                    Err(_) => panics.push(format!("{}: --set {set} (loading)", origin.name)),
                    Ok(Some(b)) => accepted.push((format!("{}: --set {set}", origin.name), b)),
                    Ok(None) => {}
                }
            }
        }
    }
    // A scenario whose physics differ from its base's (each accepted value) is stepped.
    for (what, b) in &accepted {
        if catch_unwind(AssertUnwindSafe(|| step(b, what))).is_err() {
            panics.push(format!("{what} (stepping)"));
        }
    }
    assert!(
        panics.is_empty(),
        "{} of {tried} panicked: {panics:#?}",
        panics.len()
    );
    // The test exercises both paths: most hostile values are refused, some are fine.
    assert!(
        accepted.len() > 50 && accepted.len() < tried / 4,
        "{} of {tried}",
        accepted.len()
    );
}

#[test]
fn the_extremes_of_the_accepted_ranges_run() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/pole.toml");
    let (text, origin) = (std::fs::read_to_string(&p).unwrap(), Origin::file(&p));
    let mut failures = Vec::new();
    for e in ["1e-4", "1e4"] {
        for rho in ["10.0", "1e5"] {
            for (len, b) in [
                ("1.0", "1.0"),
                ("1.0", "30.0"),
                ("1000.0", "1.0"),
                ("1000.0", "2000.0"),
            ] {
                for zeta in ["0.0", "0.999"] {
                    let sets = [
                        format!("whiskers[0].youngs_modulus_gpa={e}"),
                        format!("whiskers[0].density_kg_m3={rho}"),
                        format!("whiskers[0].length_mm={len}"),
                        format!("whiskers[0].base_radius_um={b}"),
                        format!(
                            "whiskers[0].tip_radius_um={}",
                            0.05 * b.parse::<f64>().unwrap()
                        ),
                        format!("whiskers[0].damping_ratio={zeta}"),
                    ];
                    let what = sets.join(" ");
                    let r = catch_unwind(AssertUnwindSafe(|| {
                        let (s, _) = Scenario::with_overrides(&text, &origin.name, &sets)?;
                        build(&s, &origin).map(|b| step(&b, &what))
                    }));
                    match r {
                        Err(_) => failures.push(format!("{what}: panicked")),
                        Ok(Err(err)) => failures.push(format!("{what}: refused: {err}")),
                        Ok(Ok(())) => {}
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn every_line_of_the_shipped_scenarios_can_be_missing() {
    let mut panics = Vec::new();
    let mut stepped = 0;
    for (text, origin) in &scenarios() {
        let lines: Vec<&str> = text.lines().collect();
        for skip in 0..lines.len() {
            if lines[skip].trim().is_empty() || lines[skip].trim_start().starts_with('#') {
                continue;
            }
            let cut: String = lines
                .iter()
                .enumerate()
                .filter(|&(i, _)| i != skip)
                .map(|(_, l)| format!("{l}\n"))
                .collect();
            let what = format!("{} without line {}: {}", origin.name, skip + 1, lines[skip]);
            let r = catch_unwind(AssertUnwindSafe(|| {
                let Ok(s) = Scenario::from_toml(&cut, &origin.name) else {
                    return false;
                };
                match build(&s, origin) {
                    Ok(b) => {
                        step(&b, &what);
                        true
                    }
                    Err(e) => {
                        assert!(!e.to_string().trim().is_empty(), "{what}");
                        false
                    }
                }
            }));
            match r {
                Err(_) => panics.push(what),
                Ok(ran) => stepped += usize::from(ran),
            }
        }
    }
    assert!(panics.is_empty(), "{panics:#?}");
    assert!(stepped > 20, "{stepped} scenarios stepped");
}
