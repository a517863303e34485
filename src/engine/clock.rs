//! Pacing for the `realtime` clock and the measurement of how well it keeps time.
//!
//! The physics steps between two published frames run back to back; then the loop waits for
//! the frame's deadline (`start + simulated time`) — it sleeps until shortly before it and
//! spins the rest, or spins all the way (`simulation.realtime_wait = "spin"`) — and publishes.
//! How long before the deadline a sleep ends (the spin margin) follows this machine: it tracks
//! the 99.5th percentile of how late sleeps wake ([`WakeDelay`]), so that about one frame in
//! two hundred finds its sleep too long (leaving room in the p99 for frames late for other
//! reasons: a batch that overran, a CPU taken away mid-spin), whether the host wakes us in
//! 20 µs or in 500 — a noisier host is spun through for longer. The engine thread's timer
//! slack is set to 1 ns (Linux lets a normal thread's sleeps end up to 50 µs late).
//! Lateness (publication − deadline) goes into a histogram with 1 µs bins; a batch whose
//! computation ends after its deadline is an overrun. Nothing is absorbed silently: lateness is
//! never re-based, except across a pause.

use std::time::{Duration, Instant};

use crate::config::RealtimeWait;

/// The spin margin before any sleep has been measured [ns].
const INITIAL_MARGIN_NS: f64 = 200_000.0;

/// The spin margin's bounds [ns]: at least the time to get from the check of the clock into the
/// sleep and back out; at most 2 ms (a host that late is spun through).
const MARGIN_RANGE_NS: (f64, f64) = (20_000.0, 2_000_000.0);

/// The quantile of the wake-up delay the spin margin tracks.
const WAKE_QUANTILE: f64 = 0.995;

/// Step of the quantile tracker [ns]: a wake-up later than the estimate raises it by 0.995 of
/// the step, any other lowers it by 0.005 of it (so the estimate comes down from a 500 µs
/// stretch in ~4 s at 1 kHz).
const WAKE_STEP_NS: f64 = 20_000.0;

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

/// A running estimate of a high quantile of the wake-up delay (how much later than asked a
/// frame's sleep returned; 0 for a frame that did not sleep), by stochastic approximation: each
/// measurement moves the estimate up by `q·step` if it was larger, down by `(1 − q)·step`
/// otherwise; the estimate settles where a fraction `1 − q` of the delays exceed it, and follows
/// the host when its wake-ups slow down or speed up. Constant memory, no allocation.
#[derive(Debug, Clone, Copy)]
pub struct WakeDelay {
    estimate_ns: f64,
}

impl Default for WakeDelay {
    fn default() -> Self {
        Self {
            estimate_ns: INITIAL_MARGIN_NS,
        }
    }
}

impl WakeDelay {
    /// Takes in one measured delay [ns].
    pub fn add(&mut self, delay_ns: u64) {
        let step = if delay_ns as f64 > self.estimate_ns {
            WAKE_QUANTILE * WAKE_STEP_NS
        } else {
            -(1.0 - WAKE_QUANTILE) * WAKE_STEP_NS
        };
        self.estimate_ns = (self.estimate_ns + step).clamp(MARGIN_RANGE_NS.0, MARGIN_RANGE_NS.1);
    }

    /// The spin margin: the estimated quantile, within [`MARGIN_RANGE_NS`].
    pub fn margin(&self) -> Duration {
        Duration::from_nanos(self.estimate_ns as u64)
    }
}

/// Sets the calling thread's timer slack to 1 ns, so that its sleeps end when asked rather than
/// up to 50 µs later (the default slack of a normal thread). Best effort: elsewhere a no-op.
pub fn tighten_timer_slack() {
    #[cfg(target_os = "linux")]
    // SAFETY: PR_SET_TIMERSLACK takes an integer and changes only this thread's slack.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0);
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
    /// How late this thread's sleeps wake: the spin margin.
    wake: WakeDelay,
}

impl Pacer {
    /// Simulated time `sim_ns` is now; deadlines are waited for as `wait` says. Call it on the
    /// thread that will wait (it sets that thread's timer slack).
    pub fn new(sim_ns: u64, wait: RealtimeWait) -> Self {
        if wait == RealtimeWait::Sleep {
            tighten_timer_slack();
        }
        Self {
            start: Instant::now(),
            sim_ref_ns: sim_ns,
            lateness: LatenessHistogram::default(),
            overruns: 0,
            wait,
            wake: WakeDelay::default(),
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
        // The delay this frame's sleep added (none when it did not sleep: a frame with less
        // time left than the margin, or an overrun), so that the tracked quantile is over frames
        // and a margin grown to the whole period comes down again to try a sleep.
        let mut delay_ns = 0;
        if now > deadline {
            self.overruns += 1;
        } else {
            let margin = self.wake.margin();
            if self.wait == RealtimeWait::Sleep && deadline - now > margin {
                let wake_at = deadline - margin;
                std::thread::sleep(wake_at - now);
                delay_ns = Instant::now().saturating_duration_since(wake_at).as_nanos() as u64;
            }
            while Instant::now() < deadline {
                std::hint::spin_loop();
            }
        }
        if self.wait == RealtimeWait::Sleep {
            self.wake.add(delay_ns);
        }
        let late = Instant::now()
            .saturating_duration_since(deadline)
            .as_nanos() as u64;
        self.lateness.add(late);
        late
    }

    /// The current spin margin (how long before a deadline a sleep ends); none when spinning
    /// all the way.
    pub fn spin_margin(&self) -> Option<Duration> {
        (self.wait == RealtimeWait::Sleep).then(|| self.wake.margin())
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

    /// The tracker settles at the 99.5th percentile of a known distribution of delays, from
    /// above and from below, and within its bounds.
    #[test]
    fn the_margin_tracks_the_wake_up_delay_quantile() {
        // Delays uniform on [0, 1 ms) (xorshift64): the 99.5th percentile is 995 µs, the 99th
        // 990 µs. The estimate jitters by about a step; its mean over the last half of the run
        // sits on the quantile.
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let mut delay = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            ((x >> 11) as f64 / (1u64 << 53) as f64 * 1e6) as u64
        };
        for start_ns in [20_000.0, 2_000_000.0] {
            let mut w = WakeDelay {
                estimate_ns: start_ns,
            };
            let (n, mut sum) = (600_000, 0.0);
            for k in 0..n {
                w.add(delay());
                if k >= n / 2 {
                    sum += w.margin().as_nanos() as f64;
                }
            }
            let mean = sum / (n / 2) as f64;
            assert!(
                (mean - 995_000.0).abs() < 3_000.0,
                "from {start_ns}: {mean}"
            );
        }
        let mut w = WakeDelay::default();
        for _ in 0..100_000 {
            w.add(0);
        }
        assert_eq!(w.margin(), Duration::from_nanos(MARGIN_RANGE_NS.0 as u64));
        for _ in 0..1_000 {
            w.add(u64::MAX);
        }
        assert_eq!(w.margin(), Duration::from_nanos(MARGIN_RANGE_NS.1 as u64));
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
