//! Where the real-time budget goes: steps a scenario on one thread, whisker by whisker and tick
//! by tick, times every whisker-step and reports
//! - the publish batches whose steps sum to more than the publish period (the batches a
//!   real-time run cannot fit into its period), and the events of the slow steps inside them;
//! - the slowest whisker-steps, with the whisker, its events and flags.
//!
//! `cargo run --release --example slow_steps -- [CONFIG|default] [SECONDS] [SHOWN]`
//!
//! To see what one slow step executes, replay the whisker alone up to that tick and run the tick
//! under callgrind, collecting only inside `slow_steps::marked`:
//!
//! `valgrind --tool=callgrind --toggle-collect='slow_steps::marked'
//!  target/release/examples/slow_steps replay [CONFIG|default] WHISKER TICK`
//!
//! (TICK is the step's index, t₀ / dt, as printed.) Times are wall-clock on a shared machine:
//! compare runs taken back to back.

use std::collections::BTreeMap;
use std::time::Instant;

use whisker_emu::config::Scenario;
use whisker_emu::engine::stepper::Stepper;
use whisker_emu::model::simulation::{event, flag, Scene, Tick, WhiskerSim};
use whisker_emu::scenario::{build, Built, Origin};

/// Steps `sim` over `tick` (kept out of line so that callgrind can collect inside it alone).
#[inline(never)]
fn marked(sim: &mut WhiskerSim, scene: &Scene, tick: &Tick) -> (u32, u32) {
    sim.step_quiet(scene, tick)
}

fn names(bits: u32, all: &[&'static str]) -> String {
    let v: Vec<&str> = (0..all.len())
        .filter(|i| bits & (1 << i) != 0)
        .map(|i| all[i])
        .collect();
    if v.is_empty() {
        "-".into()
    } else {
        v.join("|")
    }
}

fn load(arg: Option<&str>) -> Built {
    let (text, name) = match arg {
        None | Some("default") => (
            whisker_emu::config::DEFAULT_TOML.to_string(),
            "default".to_string(),
        ),
        Some(path) => (
            std::fs::read_to_string(path).unwrap_or_else(|e| {
                eprintln!("cannot read {path}: {e}");
                std::process::exit(2)
            }),
            path.to_string(),
        ),
    };
    let s = Scenario::from_toml(&text, &name).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });
    build(
        &s,
        &Origin {
            name,
            dir: ".".into(),
        },
    )
    .unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    })
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("replay") {
        let built = load(args.get(1).map(String::as_str));
        let (Some(who), Some(at)) = (args.get(2), args.get(3).and_then(|s| s.parse::<u64>().ok()))
        else {
            eprintln!("usage: slow_steps replay [CONFIG|default] WHISKER TICK");
            std::process::exit(2)
        };
        replay(&built, who, at);
        return;
    }
    let built = load(args.first().map(String::as_str));
    let seconds: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(3.0);
    let shown: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    let bank = Stepper::mode_bank(&built).expect("modes");
    let mut st = Stepper::with_lanes(&built, bank, 1).expect("stepper");
    let scene = st.scene().clone();
    let mirror = scene.mirrored();
    let dt = 1.0 / built.physics_rate_hz as f64;
    let every = built.publish_every as u64;
    let budget_us = every as f64 * dt * 1e6;
    let ticks = (seconds / dt).round() as u64;
    // (µs, tick, whisker, events, flags) of every step over 50 µs.
    let mut slow: Vec<(f64, u64, usize, u32, u32)> = Vec::new();
    let (mut batch_us, mut batch_slow) = (0.0, Vec::new());
    let (mut over, mut batches, mut total_us) = (0usize, 0usize, 0.0);
    let mut in_over: BTreeMap<String, (usize, f64)> = BTreeMap::new();
    for k in 0..ticks {
        let tick = Tick::new(&scene, k as f64 * dt, (k + 1) as f64 * dt);
        for (i, sim) in st.sims_mut().iter_mut().enumerate() {
            let sc = if sim.setup().mirrored {
                &mirror
            } else {
                &scene
            };
            let t = Instant::now();
            let (e, f) = sim.step_quiet(sc, &tick);
            let us = t.elapsed().as_secs_f64() * 1e6;
            batch_us += us;
            if us > 50.0 {
                slow.push((us, k, i, e, f));
                batch_slow.push((us, e));
            }
        }
        if (k + 1) % every == 0 {
            batches += 1;
            total_us += batch_us;
            if batch_us > budget_us {
                over += 1;
                for &(us, e) in &batch_slow {
                    let c = in_over.entry(names(e, &event::NAMES)).or_default();
                    c.0 += 1;
                    c.1 += us;
                }
            }
            batch_us = 0.0;
            batch_slow.clear();
        }
    }
    println!(
        "{} whiskers, {batches} batches of {budget_us:.0} µs: {:.1} µs per batch on average, \
         {over} ({:.2} %) over the period",
        st.sims().len(),
        total_us / batches.max(1) as f64,
        100.0 * over as f64 / batches.max(1) as f64
    );
    println!("steps over 50 µs inside those batches, by their events:");
    for (k, (n, us)) in &in_over {
        println!(
            "  {k:24} {n:6} steps, {:8.1} ms, {:6.0} µs each",
            us * 1e-3,
            us / *n as f64
        );
    }
    slow.sort_by(|a, b| b.0.total_cmp(&a.0));
    println!("the {shown} slowest whisker-steps:");
    for &(us, k, i, e, f) in slow.iter().take(shown) {
        println!(
            "  {us:7.0} µs  tick {k:7} (t {:9.3} ms)  {:8} events {:20} flags {}",
            k as f64 * dt * 1e3,
            st.sims()[i].setup().name,
            names(e, &event::NAMES),
            names(f, &flag::NAMES)
        );
    }
}

fn replay(built: &Built, who: &str, at: u64) {
    let bank = Stepper::mode_bank(built).expect("modes");
    let mut st = Stepper::with_lanes(built, bank, 1).expect("stepper");
    let scene = st.scene().clone();
    let mirror = scene.mirrored();
    let dt = 1.0 / built.physics_rate_hz as f64;
    let Some(i) = st.sims().iter().position(|s| s.setup().name == who) else {
        eprintln!("no whisker named {who}");
        std::process::exit(2)
    };
    let sim = &mut st.sims_mut()[i];
    let sc = if sim.setup().mirrored {
        &mirror
    } else {
        &scene
    };
    for k in 0..at {
        sim.step_quiet(sc, &Tick::new(sc, k as f64 * dt, (k + 1) as f64 * dt));
    }
    let tick = Tick::new(sc, at as f64 * dt, (at + 1) as f64 * dt);
    let t = Instant::now();
    let (e, f) = marked(sim, sc, &tick);
    println!(
        "{who}, tick {at}: {:.0} µs, events {}, flags {}",
        t.elapsed().as_secs_f64() * 1e6,
        names(e, &event::NAMES),
        names(f, &flag::NAMES)
    );
}
