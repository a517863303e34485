//! The live status line of `run` on a terminal: simulated time, speed against the wall clock,
//! lateness, overruns, drops and commands, redrawn twice a second from the engine's atomic
//! counters (the physics thread never formats anything).

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use whisker_emu::engine::run::LiveStats;

/// Draws the status line until `done` is set; clears it then.
pub fn spawn(
    live: Arc<LiveStats>,
    physics_rate_hz: u32,
    done: Arc<AtomicBool>,
) -> Option<JoinHandle<()>> {
    std::thread::Builder::new()
        .name("status".into())
        .spawn(move || {
            let (mut last_ticks, mut last_at) = (0u64, Instant::now());
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(500));
                let ticks = live.ticks.load(Ordering::Relaxed);
                let now = Instant::now();
                let rate = (ticks - last_ticks) as f64 / (now - last_at).as_secs_f64().max(1e-9);
                (last_ticks, last_at) = (ticks, now);
                let sim = ticks as f64 / physics_rate_hz as f64;
                let state = if live.idle.load(Ordering::Relaxed) {
                    " [waiting: paused or lockstep]"
                } else {
                    ""
                };
                let line = format!(
                    "t = {sim:9.3} s  {:6.2}× real time  {:8.0} ticks/s  lateness {:6} µs (max {:6} µs)  overruns {}  drops {}  commands {}/{} refused{state}",
                    rate / physics_rate_hz as f64,
                    rate,
                    live.last_lateness_ns.load(Ordering::Relaxed) / 1000,
                    live.max_lateness_ns.load(Ordering::Relaxed) / 1000,
                    live.overruns.load(Ordering::Relaxed),
                    live.dropped.load(Ordering::Relaxed),
                    live.commands_applied.load(Ordering::Relaxed),
                    live.commands_refused.load(Ordering::Relaxed),
                );
                let mut err = std::io::stderr().lock();
                let _ = write!(err, "\r\x1b[2K{line}");
                let _ = err.flush();
            }
            let _ = write!(std::io::stderr(), "\r\x1b[2K");
        })
        .ok()
}
