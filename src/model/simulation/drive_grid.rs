//! The drive's state at the physics grid's times ahead of the current step, evaluated once for
//! the whole array. Knots of the quasi-static track lie on that grid, up to
//! `statics_interval_ticks` ahead: without this table every whisker in contact evaluated the
//! drive (a sin/cos) at each of its knots, the same times as its neighbours'.
//!
//! An entry is found by its time, compared to the bit, so a lookup answers exactly what
//! [`Drive::state`] would (the same function of the same time), or nothing.

use crate::model::drive::{Drive, DriveState};
use crate::model::rounding::round_i64;

/// Entries of the ring (a power of two): the batch and [`DriveGrid::AHEAD`] ticks beyond it.
const SLOTS: usize = 1024;

/// Drive states at times `k·dt` of the physics grid, for a window of ticks `k`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DriveGrid {
    dt: f64,
    /// Slot `k % SLOTS` holds tick k's time and drive state (NaN time: empty).
    slots: Vec<(f64, DriveState)>,
    /// The first tick not yet evaluated.
    next: u64,
}

impl DriveGrid {
    /// Ticks beyond the current batch evaluated in advance.
    pub const AHEAD: u64 = 256;

    /// An empty table for step `dt` [s] (allocated here, once).
    pub fn new(dt: f64) -> Self {
        Self {
            dt,
            slots: vec![(f64::NAN, DriveState::default()); SLOTS],
            next: 0,
        }
    }

    /// The physics step of the grid [s] (0 for a table made by `default`).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Evaluates `drive` at the ticks `from..=to` not evaluated yet (at most `SLOTS` of them:
    /// earlier ones are skipped). No allocation.
    pub fn cover(&mut self, drive: &Drive, from: u64, to: u64) {
        if self.slots.is_empty() {
            return;
        }
        let first = self.next.max(from).max(to.saturating_sub(SLOTS as u64 - 1));
        for k in first..=to {
            let t = k as f64 * self.dt;
            self.slots[k as usize % SLOTS] = (t, drive.state(t));
        }
        self.next = self.next.max(to + 1);
    }

    /// Copies the entries `src` (a table of the same drive and step) evaluated since this one
    /// last did (a mirrored scene's drive is the world's). No allocation.
    pub fn follow(&mut self, src: &DriveGrid) {
        if self.slots.len() != src.slots.len() {
            return;
        }
        let first = self.next.max(src.next.saturating_sub(SLOTS as u64));
        for k in first..src.next {
            let i = k as usize % SLOTS;
            self.slots[i] = src.slots[i];
        }
        self.next = self.next.max(src.next);
    }

    /// Forgets every entry (the drive changed).
    pub fn clear(&mut self) {
        for s in &mut self.slots {
            s.0 = f64::NAN;
        }
        self.next = 0;
    }

    /// The drive state at time `t` [s] if `t` is a grid time in the table.
    #[inline]
    pub fn get(&self, t: f64) -> Option<DriveState> {
        if self.slots.is_empty() || t.is_nan() || t < 0.0 {
            return None;
        }
        let k = round_i64(t / self.dt);
        let (tk, d) = self.slots[(k as u64 % SLOTS as u64) as usize];
        (tk == t).then_some(d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drive() -> Drive {
        Drive::Sinusoid {
            frequency_hz: 8.0,
            amplitude: 0.7,
            offset: -0.4,
            phase: -1.5,
        }
    }

    /// Grid times give the drive's own values to the bit; other times, and times outside the
    /// window, give nothing.
    #[test]
    fn answers_what_the_drive_answers_or_nothing() {
        let dt = 1.0 / 20_000.0;
        let d = drive();
        let mut g = DriveGrid::new(dt);
        assert_eq!(g.get(0.0), None);
        g.cover(&d, 0, 300);
        g.cover(&d, 20, 320);
        for k in 0..=320u64 {
            let t = k as f64 * dt;
            assert_eq!(g.get(t), Some(d.state(t)), "tick {k}");
            assert_eq!(g.get(t + 0.3 * dt), None);
        }
        assert_eq!(g.get(321.0 * dt), None);
        assert_eq!(g.get(-dt), None);
        assert_eq!(g.get(f64::NAN), None);
        // Far ahead: the old ticks are overwritten, not answered for.
        g.cover(&d, 5000, 5000 + DriveGrid::AHEAD);
        assert_eq!(g.get(5000.0 * dt), Some(d.state(5000.0 * dt)));
        assert_eq!(g.get(100.0 * dt), None);
        assert_eq!(g.get((5000 - SLOTS as u64) as f64 * dt), None);
        // A follower answers the same.
        let mut m = DriveGrid::new(dt);
        m.follow(&g);
        for k in 5000..=5000 + DriveGrid::AHEAD {
            assert_eq!(m.get(k as f64 * dt), g.get(k as f64 * dt), "tick {k}");
        }
        g.clear();
        assert_eq!(g.get(5000.0 * dt), None);
        // The default table holds nothing.
        assert_eq!(DriveGrid::default().get(0.0), None);
    }
}
