//! [`Frame`]: what leaves the physics thread at every publish tick, and the bounded queue that
//! carries frames to one outlet thread without allocating, locking or blocking.
//!
//! A [`FrameLink`] is two wait-free single-producer single-consumer rings: full frames toward
//! the outlet, empty frames back. Every frame is allocated once, when the link is made; the
//! physics thread fills a returned one in place. When the outlet is slow and none has come
//! back, that frame is dropped for that outlet and counted — the physics never waits.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::Thread;
use std::time::{Duration, Instant};

use crate::engine::command::AppliedCommand;
use crate::model::simulation::WhiskerSample;

/// Most commands one frame records (more wait for the next frame before they are applied).
pub const MAX_COMMANDS_PER_FRAME: usize = 256;

/// One published tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Physics ticks done when the frame was taken (its simulated time is `tick·dt`).
    pub tick: u64,
    /// Simulated time [ns].
    pub sim_time_ns: u64,
    /// Wall-clock time of publication, since the Unix epoch [ns].
    pub wall_time_ns: u64,
    /// Per whisker, in configuration order (world frame, SI units).
    pub samples: Vec<WhiskerSample>,
    /// Commands applied since the previous frame, with their ticks.
    pub commands: Vec<AppliedCommand>,
}

impl Frame {
    /// An empty frame with room for `whiskers` samples and the command log.
    pub fn with_capacity(whiskers: usize) -> Self {
        Self {
            tick: 0,
            sim_time_ns: 0,
            wall_time_ns: 0,
            samples: Vec::with_capacity(whiskers),
            commands: Vec::with_capacity(MAX_COMMANDS_PER_FRAME),
        }
    }
}

/// The physics thread's end of a link.
pub struct FrameSender {
    full: rtrb::Producer<Frame>,
    empty: rtrb::Consumer<Frame>,
    dropped: Arc<AtomicU64>,
    consumer: Option<Thread>,
    /// Commands of dropped frames, delivered with the next frames that get through.
    carry: Vec<AppliedCommand>,
    /// Commands lost because the carry-over was full as well.
    commands_lost: Arc<AtomicU64>,
}

/// Commands of dropped frames one link keeps for later frames.
pub const CARRY_CAPACITY: usize = 4096;

/// The outlet thread's end of a link.
pub struct FrameReceiver {
    full: rtrb::Consumer<Frame>,
    empty: rtrb::Producer<Frame>,
}

/// Makes a link holding `depth` frames of `whiskers` samples.
pub fn link(depth: usize, whiskers: usize) -> (FrameSender, FrameReceiver) {
    let depth = depth.max(1);
    let (full_tx, full_rx) = rtrb::RingBuffer::new(depth);
    let (mut empty_tx, empty_rx) = rtrb::RingBuffer::new(depth);
    for _ in 0..depth {
        // Cannot fail: the ring has room for exactly `depth`.
        let _ = empty_tx.push(Frame::with_capacity(whiskers));
    }
    (
        FrameSender {
            full: full_tx,
            empty: empty_rx,
            dropped: Arc::new(AtomicU64::new(0)),
            consumer: None,
            carry: Vec::with_capacity(CARRY_CAPACITY),
            commands_lost: Arc::new(AtomicU64::new(0)),
        },
        FrameReceiver {
            full: full_rx,
            empty: empty_tx,
        },
    )
}

impl FrameSender {
    /// The thread to wake when a frame is queued.
    pub fn wake(&mut self, consumer: Thread) {
        self.consumer = Some(consumer);
    }

    /// Frames dropped so far because the outlet had none free (a shared counter).
    pub fn dropped(&self) -> Arc<AtomicU64> {
        self.dropped.clone()
    }

    /// Commands lost for this outlet (dropped frames whose commands did not fit the carry-over).
    pub fn commands_lost(&self) -> Arc<AtomicU64> {
        self.commands_lost.clone()
    }

    /// Fills a free frame with `fill` and queues it, with `commands` (and those of frames
    /// dropped before, kept in a carry-over, oldest first); returns false (and counts a drop)
    /// when the outlet has no free frame — its commands are then carried to the next frame.
    /// No allocation as long as `fill` stays within the frame's capacities.
    pub fn publish(&mut self, commands: &[AppliedCommand], fill: impl FnOnce(&mut Frame)) -> bool {
        let Ok(mut f) = self.empty.pop() else {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            self.carry_over(commands);
            return false;
        };
        fill(&mut f);
        self.send(f, commands)
    }

    /// Closes the link: what the carry-over still holds goes out in frames that `fill` makes
    /// (without samples) as the outlet frees them, for at most `wait`; whatever is left then
    /// counts as lost. Counts no dropped frame.
    pub fn close(mut self, wait: Duration, fill: impl Fn(&mut Frame)) {
        let start = Instant::now();
        while !self.carry.is_empty() {
            match self.empty.pop() {
                Ok(mut f) => {
                    fill(&mut f);
                    self.send(f, &[]);
                }
                Err(_) if start.elapsed() < wait => std::thread::sleep(Duration::from_millis(1)),
                Err(_) => break,
            }
        }
        self.commands_lost
            .fetch_add(self.carry.len() as u64, Ordering::Relaxed);
    }

    /// Queues `f` with the carried commands first (as many as fit), then `commands`; what does
    /// not fit waits in the carry-over.
    fn send(&mut self, mut f: Frame, commands: &[AppliedCommand]) -> bool {
        f.commands.clear();
        let room = f.commands.capacity();
        let from_carry = self.carry.len().min(room);
        f.commands.extend_from_slice(&self.carry[..from_carry]);
        self.carry.drain(..from_carry);
        let fit = commands.len().min(room - from_carry);
        f.commands.extend_from_slice(&commands[..fit]);
        self.carry_over(&commands[fit..]);
        // Cannot fail: frames circulate between the two rings of equal capacity.
        let ok = self.full.push(f).is_ok();
        if let Some(t) = &self.consumer {
            t.unpark();
        }
        ok
    }

    /// Keeps `commands` for a later frame, as many as the carry-over holds; counts the rest lost.
    fn carry_over(&mut self, commands: &[AppliedCommand]) {
        let keep = commands.len().min(self.carry.capacity() - self.carry.len());
        self.carry.extend_from_slice(&commands[..keep]);
        self.commands_lost
            .fetch_add((commands.len() - keep) as u64, Ordering::Relaxed);
    }
}

impl Drop for FrameSender {
    fn drop(&mut self) {
        // Wake the consumer so that it sees the link closed and drains.
        if let Some(t) = &self.consumer {
            t.unpark();
        }
    }
}

/// What [`FrameReceiver::recv`] found.
pub enum Received {
    /// A frame; hand it back with [`FrameReceiver::recycle`].
    Frame(Frame),
    /// Nothing yet.
    Idle,
    /// The sender is gone and every frame has been taken.
    Closed,
}

impl FrameReceiver {
    /// The next frame, waiting at most `timeout` (parked; the sender wakes this thread).
    pub fn recv(&mut self, timeout: Duration) -> Received {
        if let Ok(f) = self.full.pop() {
            return Received::Frame(f);
        }
        if let Some(r) = self.closed() {
            return r;
        }
        std::thread::park_timeout(timeout);
        if let Ok(f) = self.full.pop() {
            return Received::Frame(f);
        }
        self.closed().unwrap_or(Received::Idle)
    }

    /// After the sender is gone: the frames it pushed last (visible only after the fence rtrb
    /// asks for), then `Closed`.
    fn closed(&mut self) -> Option<Received> {
        if !self.full.is_abandoned() {
            return None;
        }
        std::sync::atomic::fence(Ordering::Acquire);
        Some(match self.full.pop() {
            Ok(f) => Received::Frame(f),
            Err(_) => Received::Closed,
        })
    }

    /// Returns a frame for reuse.
    pub fn recycle(&mut self, f: Frame) {
        let _ = self.empty.push(f);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slow_outlet_loses_frames_but_never_blocks_the_sender() {
        let (mut tx, mut rx) = link(2, 3);
        let mut published = 0;
        for k in 0..5u64 {
            if tx.publish(&[], |f| f.tick = k) {
                published += 1;
            }
        }
        assert_eq!(published, 2);
        assert_eq!(tx.dropped().load(Ordering::Relaxed), 3);
        let Received::Frame(f) = rx.recv(Duration::ZERO) else {
            panic!("a frame")
        };
        assert_eq!(f.tick, 0);
        rx.recycle(f);
        assert!(tx.publish(&[], |f| f.tick = 9));
        drop(tx);
        let mut seen = vec![];
        loop {
            match rx.recv(Duration::ZERO) {
                Received::Frame(f) => {
                    seen.push(f.tick);
                    rx.recycle(f);
                }
                Received::Idle => {}
                Received::Closed => break,
            }
        }
        assert_eq!(seen, vec![1, 9]);
    }
}
