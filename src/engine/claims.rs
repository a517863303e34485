//! Work items shared out over the lanes of a [`crate::engine::pool::Pool`] with affinity: each
//! lane owns a fixed range of the items and claims them from its front; a lane whose range is
//! used up steals from the back of the others'. A whisker is then stepped on the same core
//! batch after batch and its state stays in that core's caches (claimed from one shared
//! counter, whiskers moved between the cores from batch to batch), and the lanes still finish
//! together. Every item is claimed exactly once per [`Claims::reset`], whichever lanes run.
//! No allocation, no lock.

use std::sync::atomic::{AtomicU64, Ordering};

/// One lane's remaining range, `front | back << 32`, alone on its cache line (the owner writes
/// it at every claim).
#[repr(align(64))]
struct Range(AtomicU64);

const fn pack(front: u32, back: u32) -> u64 {
    (front as u64) | ((back as u64) << 32)
}

const fn unpack(r: u64) -> (u32, u32) {
    (r as u32, (r >> 32) as u32)
}

/// The ranges of `lanes` lanes over the items `0..n`.
pub struct Claims {
    ranges: Box<[Range]>,
}

impl Claims {
    /// Ranges for `lanes` lanes (at least one), all empty.
    pub fn new(lanes: usize) -> Self {
        Self {
            ranges: (0..lanes.max(1))
                .map(|_| Range(AtomicU64::new(0)))
                .collect(),
        }
    }

    /// The items lane `k` owns when there are `n`: the k-th of `lanes` nearly equal parts.
    pub fn share(&self, n: usize, k: usize) -> std::ops::Range<usize> {
        let lanes = self.ranges.len();
        k * n / lanes..(k + 1) * n / lanes
    }

    /// Hands out the items `0..n` afresh (call between runs, not while lanes claim). Items
    /// beyond `u32::MAX` are not supported (whisker arrays are far smaller).
    pub fn reset(&self, n: usize) {
        let n = u32::try_from(n).expect("fewer than 2³² items");
        for (k, r) in self.ranges.iter().enumerate() {
            let s = self.share(n as usize, k);
            r.0.store(pack(s.start as u32, s.end as u32), Ordering::Relaxed);
        }
    }

    /// The next item for lane `lane`: the front of its own range, else the back of another's;
    /// None when every item is claimed.
    pub fn next(&self, lane: usize) -> Option<usize> {
        let lanes = self.ranges.len();
        let own = lane % lanes;
        if let Some(i) = Self::take(&self.ranges[own], true) {
            return Some(i);
        }
        (1..lanes).find_map(|d| Self::take(&self.ranges[(own + d) % lanes], false))
    }

    /// Takes the front (the owner) or the back (a thief) of one range.
    fn take(r: &Range, front: bool) -> Option<usize> {
        let mut cur = r.0.load(Ordering::Relaxed);
        loop {
            let (f, b) = unpack(cur);
            if f >= b {
                return None;
            }
            let (new, item) = if front {
                (pack(f + 1, b), f)
            } else {
                (pack(f, b - 1), b - 1)
            };
            match r
                .0
                .compare_exchange_weak(cur, new, Ordering::Relaxed, Ordering::Relaxed)
            {
                Ok(_) => return Some(item as usize),
                Err(now) => cur = now,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicUsize;

    /// One lane alone (the others' workers late) claims every item: its own from the front,
    /// then the others' from their backs.
    #[test]
    fn a_lone_lane_claims_everything() {
        let c = Claims::new(3);
        c.reset(10);
        assert_eq!(c.share(10, 0), 0..3);
        assert_eq!(c.share(10, 2), 6..10);
        let got: Vec<usize> = std::iter::from_fn(|| c.next(1)).collect();
        assert_eq!(got, vec![3, 4, 5, 9, 8, 7, 6, 2, 1, 0]);
        assert_eq!(c.next(0), None);
    }

    /// Lanes claiming at once, some stealing: every item exactly once, and a lane that owns
    /// items and keeps up takes (nearly) only its own.
    #[test]
    fn concurrent_lanes_claim_each_item_once() {
        const N: usize = 54;
        let c = Claims::new(3);
        for round in 0..500 {
            c.reset(N);
            let done: Vec<AtomicUsize> = (0..N).map(|_| AtomicUsize::new(0)).collect();
            std::thread::scope(|s| {
                for lane in 0..3 {
                    let (c, done) = (&c, &done);
                    s.spawn(move || {
                        while let Some(i) = c.next(lane) {
                            done[i].fetch_add(1, Ordering::Relaxed);
                        }
                    });
                }
            });
            for (i, d) in done.iter().enumerate() {
                assert_eq!(d.load(Ordering::Relaxed), 1, "item {i}, round {round}");
            }
        }
        let one = Claims::new(1);
        one.reset(4);
        assert_eq!(std::iter::from_fn(|| one.next(0)).count(), 4);
    }
}
