//! Steps the both-sides array of `benches/engine.rs` (54 whiskers, 20 kHz, 8 modes, 8 Hz
//! whisking, in air or against the wall) or the embedded default scene for a given simulated
//! time after a 0.25 s warm-up and prints the time per millisecond simulated and the spread of
//! the time per 1 ms batch: a quick figure between criterion runs, the batches a real-time run
//! must fit into its millisecond, and a target for `perf record` that leaves the start-up out.
//!
//! `cargo run --release --example array_scene -- [air|wall|default] [SECONDS] [THREADS] [RECALL]`
//! (RECALL: `simulation.recall_equilibria`, default that of the configuration).

use std::fmt::Write as _;
use std::time::Instant;

use whisker_emu::config::Scenario;
use whisker_emu::engine::stepper::Stepper;
use whisker_emu::model::simulation::{PhaseKind, WhiskerSim};
use whisker_emu::scenario::{build, Origin};

const WALL: &str =
    "[[obstacles]]\nkind = \"wall\"\npoint_mm = [12.6, 0.0]\nnormal = [-1.0, 0.0]\nfriction = 0.4\n";

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scene = args.get(1).map_or("wall", String::as_str);
    let seconds: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let threads: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let recall: Option<usize> = args.get(4).and_then(|s| s.parse().ok());
    let obstacles = match scene {
        "air" | "default" => "",
        "wall" => WALL,
        other => {
            eprintln!("unknown scene `{other}` (air | wall | default)");
            std::process::exit(2);
        }
    };
    let text = if scene == "default" {
        whisker_emu::config::DEFAULT_TOML.to_string()
    } else {
        format!(
            "[simulation]\nphysics_rate_hz = 20000\npublish_rate_hz = 1000\nmodes = 8\n\
             [array]\npreset = \"rat-both\"\n\
             [whisking]\nkind = \"sinusoid\"\nfrequency_hz = 8.0\namplitude_deg = 45.0\noffset_deg = -25.0\nphase_deg = -90.0\n{obstacles}"
        )
    };
    let mut s = Scenario::from_toml(&text, "array_scene").expect("scenario");
    if let Some(n) = recall {
        s.simulation.recall_equilibria = n;
    }
    let origin = Origin {
        name: "array_scene".into(),
        dir: ".".into(),
    };
    let b = build(&s, &origin).expect("build");
    let bank = Stepper::mode_bank(&b).expect("modes");
    let mut st = Stepper::with_lanes(&b, bank, threads).expect("stepper");
    while st.time() < 0.25 {
        st.advance(20);
    }
    let batches = (seconds * 1000.0).round().max(1.0) as u64;
    let every = b.publish_every as u64;
    let whiskers = st.frame().len();
    let mut in_contact = 0usize;
    let mut batch_us = Vec::with_capacity(batches as usize);
    let sum = |st: &Stepper, f: fn(&WhiskerSim) -> (u64, u64)| {
        st.sims()
            .iter()
            .map(f)
            .fold((0, 0), |a, c| (a.0 + c.0, a.1 + c.1))
    };
    let recalled = |st: &Stepper| sum(st, WhiskerSim::recall_counts);
    let before = recalled(&st);
    let start = Instant::now();
    for _ in 0..batches {
        let t = Instant::now();
        st.advance(every);
        batch_us.push(t.elapsed().as_secs_f64() * 1e6);
        in_contact += st
            .frame()
            .iter()
            .filter(|s| s.phase != PhaseKind::Free)
            .count();
    }
    let el = start.elapsed().as_secs_f64();
    let after = recalled(&st);
    let (hits, solves) = (after.0 - before.0, after.1 - before.1);
    let batch_s = every as f64 / b.physics_rate_hz as f64;
    let per_ms = el * 1e-3 / (batches as f64 * batch_s);
    batch_us.sort_by(f64::total_cmp);
    let q = |p: f64| batch_us[((batch_us.len() - 1) as f64 * p).round() as usize];
    let over = batch_us.iter().filter(|&&t| t > batch_s * 1e6).count();
    // The report is written at once, and a closed pipe (`| head -1`) ends it quietly.
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{scene}, {threads} thread(s): {:.1} µs per ms simulated ({:.2}× real time), {:.0} ns per whisker-step, {:.1} of {whiskers} whiskers in contact on average",
        per_ms * 1e6,
        1e-3 / per_ms,
        el * 1e9 / (batches as f64 * every as f64 * whiskers as f64),
        in_contact as f64 / batches as f64
    );
    let _ = writeln!(
        out,
        "  time per {:.0} ms batch: p50 {:.0} µs, p99 {:.0} µs, p99.9 {:.0} µs, max {:.0} µs; {over} of {batches} longer than the batch",
        batch_s * 1e3,
        q(0.5),
        q(0.99),
        q(0.999),
        q(1.0)
    );
    let _ = writeln!(
        out,
        "  equilibria: {hits} recalled, {solves} solved ({:.0} % recalled)",
        100.0 * hits as f64 / (hits + solves).max(1) as f64
    );
    let (known, derived) = sum(&st, WhiskerSim::basis_change_counts);
    let _ = writeln!(
        out,
        "  basis changes (whole run): {known} recalled, {derived} derived ({:.0} % recalled)",
        100.0 * known as f64 / (known + derived).max(1) as f64
    );
    let _ = std::io::Write::write_all(&mut std::io::stdout(), out.as_bytes());
}
