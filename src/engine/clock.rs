//! Pacing for the `realtime` clock and the measurement of how well it keeps time.
//!
//! The physics steps between two published frames run back to back; then the loop waits for
//! the frame's deadline (`start + simulated time`) — it sleeps until shortly before it and
//! spins the rest, or spins all the way (`simulation.realtime_wait = "spin"`) — and publishes.
//! Lateness (publication − deadline) goes into a histogram with 1 µs bins; a batch whose
//! computation ends after its deadline is an overrun. Nothing is absorbed silently: lateness is
//! never re-based, except across a pause.

use std::time::{Duration, Instant};

use crate::config::RealtimeWait;

/// Sleep until this long before a deadline, then spin.
const SPIN_MARGIN: Duration = Duration::from_micros(200);

/// Bins of the lateness histogram (1 µs each; later values go into the last one).
const BINS: usize = 100_000;

/// A histogram of lateness with 1 µs bins up to 100 ms, allocated once.
#[derive(Debug, Clone)]
pub struct LatenessHistogram {
    bins: Vec<u32>,
    count: u64,
    max_ns: u64,
}

impl Default for LatenessHistogram {
    fn default() -> Self {
        Self {
            bins: vec![0; BINS],
            count: 0,
            max_ns: 0,
        }
    }
}

impl LatenessHistogram {
    /// Adds one lateness [ns].
    pub fn add(&mut self, ns: u64) {
        let b = ((ns / 1000) as usize).min(BINS - 1);
        self.bins[b] = self.bins[b].saturating_add(1);
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The largest lateness [ns].
    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }

    /// The q-quantile (0..=1) [ns], to the bin's upper edge (1 µs resolution).
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let target = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut acc = 0u64;
        for (i, &c) in self.bins.iter().enumerate() {
            acc += c as u64;
            if acc >= target {
                if i == BINS - 1 {
                    return self.max_ns;
                }
                return ((i as u64 + 1) * 1000).min(self.max_ns.max(1000));
            }
        }
        self.max_ns
    }
}

/// Paces publish ticks to the monotonic clock.
#[derive(Debug)]
pub struct Pacer {
    /// Wall instant of simulated time `sim_ref_ns`.
    start: Instant,
    sim_ref_ns: u64,
    /// Lateness of every publication.
    pub lateness: LatenessHistogram,
    /// Batches whose computation ended after their deadline.
    pub overruns: u64,
    /// Sleep before spinning, or spin only.
    wait: RealtimeWait,
}

impl Pacer {
    /// Simulated time `sim_ns` is now; deadlines are waited for as `wait` says.
    pub fn new(sim_ns: u64, wait: RealtimeWait) -> Self {
        Self {
            start: Instant::now(),
            sim_ref_ns: sim_ns,
            lateness: LatenessHistogram::default(),
            overruns: 0,
            wait,
        }
    }

    /// Re-anchors after a pause: simulated time `sim_ns` is now.
    pub fn rebase(&mut self, sim_ns: u64) {
        self.start = Instant::now();
        self.sim_ref_ns = sim_ns;
    }

    /// The deadline of simulated time `sim_ns`.
    pub fn deadline(&self, sim_ns: u64) -> Instant {
        self.start + Duration::from_nanos(sim_ns.saturating_sub(self.sim_ref_ns))
    }

    /// Waits for the deadline of the frame at `sim_ns` (just computed) and records lateness
    /// and overruns. Returns the lateness [ns]. No allocation.
    pub fn wait(&mut self, sim_ns: u64) -> u64 {
        let deadline = self.deadline(sim_ns);
        let now = Instant::now();
        if now > deadline {
            self.overruns += 1;
        } else {
            if self.wait == RealtimeWait::Sleep && deadline - now > SPIN_MARGIN {
                std::thread::sleep(deadline - now - SPIN_MARGIN);
            }
            while Instant::now() < deadline {
                std::hint::spin_loop();
            }
        }
        let late = Instant::now()
            .saturating_duration_since(deadline)
            .as_nanos() as u64;
        self.lateness.add(late);
        late
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Either way of waiting publishes at or after the deadline, never before.
    #[test]
    fn never_publishes_before_the_deadline() {
        for wait in [RealtimeWait::Sleep, RealtimeWait::Spin] {
            let mut p = Pacer::new(0, wait);
            for k in 1..=5u64 {
                let sim_ns = k * 300_000;
                p.wait(sim_ns);
                assert!(Instant::now() >= p.deadline(sim_ns), "{wait:?}, frame {k}");
            }
            assert_eq!(p.lateness.count(), 5);
        }
    }

    #[test]
    fn quantiles_of_a_known_distribution() {
        let mut h = LatenessHistogram::default();
        for us in 1..=100u64 {
            h.add(us * 1000 - 500);
        }
        assert_eq!(h.count(), 100);
        assert_eq!(h.quantile_ns(0.5), 50_000);
        assert_eq!(h.quantile_ns(0.99), 99_000);
        assert_eq!(h.max_ns(), 99_500);
        h.add(10_000_000_000);
        assert_eq!(h.max_ns(), 10_000_000_000);
        assert_eq!(h.quantile_ns(1.0), 10_000_000_000);
    }
}
