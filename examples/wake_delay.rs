//! How late this machine wakes a thread from sleep: the quantity the realtime clock's spin
//! margin follows (`engine::clock::WakeDelay`). Runs PERIODS periods of 1 ms, each with BUSY µs
//! of spinning (a batch of physics) and then a sleep to the period's end, and prints the
//! quantiles of the wake-up delay (return from the sleep − the instant asked for), once with
//! Linux's default timer slack (50 µs for a normal thread) and once with 1 ns, as the engine
//! thread sets it.
//!
//! `cargo run --release --example wake_delay -- [PERIODS] [BUSY_US]` (defaults 10000, 15)

use std::time::{Duration, Instant};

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
        let mut delays = Vec::with_capacity(periods);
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
                delays.push(Instant::now().saturating_duration_since(deadline));
            } else {
                // Late already (a long stall): start again from now.
                deadline = now;
            }
        }
        delays.sort_unstable();
        let q = |p: f64| {
            let i = ((p * delays.len() as f64) as usize).min(delays.len().saturating_sub(1));
            delays.get(i).map_or(0, |d| d.as_micros())
        };
        println!(
            "timer slack {}: {} sleeps, wake-up delay p50 {} µs, p90 {} µs, p99 {} µs, p99.5 {} µs, p99.9 {} µs, max {} µs",
            if tightened { "1 ns" } else { "default" },
            delays.len(),
            q(0.5),
            q(0.9),
            q(0.99),
            q(0.995),
            q(0.999),
            delays.last().map_or(0, |d| d.as_micros())
        );
    }
}
