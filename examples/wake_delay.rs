//! How late this machine wakes a thread from sleep: the quantity the realtime clock's spin
//! margin follows (`engine::clock::WakeDelay`). Runs PERIODS periods of 1 ms, each with BUSY µs
//! of spinning (a batch of physics) and then a sleep to the period's end, and prints the
//! quantiles of the wake-up delay (return from the sleep − the instant asked for), once with
//! Linux's default timer slack (50 µs for a normal thread) and once with 1 ns, as the engine
//! thread sets it.
//!
//! `cargo run --release --example wake_delay -- [PERIODS] [BUSY_US]` (defaults 10000, 15)

use std::time::{Duration, Instant};

use whisker_emu::engine::clock::LatenessHistogram;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let periods: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let busy = Duration::from_micros(args.get(2).and_then(|s| s.parse().ok()).unwrap_or(15));
    let period = Duration::from_millis(1);
    for tightened in [false, true] {
        if tightened {
            // As the engine thread does.
            whisker_emu::engine::clock::tighten_timer_slack();
        }
        // The engine's own histogram of lateness (1 µs bins; quantiles to a bin's upper edge).
        let mut delays = LatenessHistogram::default();
        let mut deadline = Instant::now();
        for _ in 0..periods {
            let start = Instant::now();
            while start.elapsed() < busy {
                std::hint::spin_loop();
            }
            deadline += period;
            let now = Instant::now();
            if now < deadline {
                std::thread::sleep(deadline - now);
                delays.add(
                    Instant::now()
                        .saturating_duration_since(deadline)
                        .as_nanos() as u64,
                );
            } else {
                // Late already (a long stall): start again from now.
                deadline = now;
            }
        }
        let q = |p: f64| delays.quantile_ns(p) / 1000;
        println!(
            "timer slack {}: {} sleeps, wake-up delay p50 {} µs, p90 {} µs, p99 {} µs, p99.5 {} µs, p99.9 {} µs, max {} µs",
            if tightened { "1 ns" } else { "default" },
            delays.count(),
            q(0.5),
            q(0.9),
            q(0.99),
            q(0.995),
            q(0.999),
            delays.max_ns() / 1000
        );
    }
}
