//! Array throughput on the fast clock: the both-sides rat array (54 whiskers), 20 kHz physics,
//! 8 modes, whisking at 8 Hz between 70° of retraction and 20° of protraction — in air, and
//! against a wall 12.6 mm ahead of the head's origin that 46 of the 54 whiskers touch during
//! protraction (all are clear of it fully retracted, where the run starts). One iteration = one publish batch (20 ticks, 1 ms of
//! simulated time) of the whole array on every core; the real-time factor is 1 ms divided by
//! the time per iteration. The scene is advanced 0.25 s first (every whisker past its first
//! contacts), and the measurement spans whole whisk cycles.

use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode, Throughput};
use whisker_emu::config::Scenario;
use whisker_emu::engine::stepper::Stepper;
use whisker_emu::scenario::{build, Origin};

fn stepper(obstacles: &str, lanes: usize) -> Stepper {
    let text = format!(
        "[simulation]\nphysics_rate_hz = 20000\npublish_rate_hz = 1000\nmodes = 8\n\
         [array]\npreset = \"rat-both\"\n\
         [whisking]\nkind = \"sinusoid\"\nfrequency_hz = 8.0\namplitude_deg = 45.0\noffset_deg = -25.0\nphase_deg = -90.0\n{obstacles}"
    );
    let s = Scenario::from_toml(&text, "bench").unwrap();
    let b = build(
        &s,
        &Origin {
            name: "bench".into(),
            dir: ".".into(),
        },
    )
    .unwrap();
    let bank = Stepper::mode_bank(&b).unwrap();
    let mut st = Stepper::with_lanes(&b, bank, lanes).unwrap();
    while st.time() < 0.25 {
        st.advance(20);
    }
    st
}

const WALL: &str =
    "[[obstacles]]\nkind = \"wall\"\npoint_mm = [12.6, 0.0]\nnormal = [-1.0, 0.0]\nfriction = 0.4\n";

fn throughput(c: &mut Criterion) {
    let lanes = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut g = c.benchmark_group("array_54_whiskers_20khz");
    // Every sample the same length, from the same start: each covers the same whisk cycles
    // (with criterion's default linear sampling the short samples see only the first cycle).
    g.sampling_mode(SamplingMode::Flat);
    // Whisker-steps per iteration.
    g.throughput(Throughput::Elements(54 * 20));
    for (name, obstacles) in [("air", ""), ("wall", WALL)] {
        let mut touching = 0;
        {
            let mut st = stepper(obstacles, 1);
            for _ in 0..125 {
                st.advance(20);
                touching = touching.max(
                    st.frame()
                        .iter()
                        .filter(|s| s.phase != whisker_emu::model::simulation::PhaseKind::Free)
                        .count(),
                );
            }
        }
        eprintln!("{name}: at most {touching} of 54 whiskers in contact at once");
        for lanes in [1, lanes] {
            g.bench_function(format!("{name}/{lanes}_threads"), |b| {
                b.iter_custom(|iters| {
                    // A fresh copy of the scene per sample, advanced through whole batches.
                    let mut st = stepper(obstacles, lanes);
                    let start = Instant::now();
                    for _ in 0..iters {
                        st.advance(20);
                    }
                    let el = start.elapsed();
                    std::hint::black_box(st.frame());
                    el.max(Duration::from_nanos(1))
                })
            });
        }
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(Duration::from_secs(20));
    targets = throughput
}
criterion_main!(benches);
