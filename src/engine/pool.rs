//! A fork–join pool of persistent worker threads for the physics: `run(job)` calls `job(k)` for
//! every lane k = 0..lanes (lane 0 on the caller) and returns when all are done. No allocation,
//! no lock: a job is published through an epoch counter, idle workers spin briefly and then park,
//! completion is an atomic countdown.

use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::{JoinHandle, Thread};
use std::time::Duration;

/// A job: called once per lane with the lane index.
type Job = dyn Fn(usize) + Sync;

struct Shared {
    /// Incremented to publish a job.
    epoch: AtomicU64,
    /// Workers still running the current job.
    pending: AtomicUsize,
    stop: AtomicBool,
    /// The current job, valid while `pending > 0` (written before the epoch is published).
    job: UnsafeCell<Option<*const Job>>,
}

// SAFETY: `job` is written only by the thread that owns the pool, before it publishes a new
// epoch (Release), and read by workers after they observe that epoch (Acquire); the pointee is
// kept alive by `Pool::run`, which does not return before every worker has finished with it.
unsafe impl Sync for Shared {}
unsafe impl Send for Shared {}

/// Persistent workers for `lanes − 1` lanes; lane 0 runs on the calling thread.
pub struct Pool {
    shared: Arc<Shared>,
    threads: Vec<Thread>,
    handles: Vec<JoinHandle<()>>,
    /// `run` publishes one job at a time: the pool must not be shared between threads.
    _not_sync: std::marker::PhantomData<std::cell::Cell<()>>,
}

/// How long an idle worker spins before it parks.
const SPIN: Duration = Duration::from_micros(50);

impl Pool {
    /// A pool with `lanes` lanes (1 = no worker thread at all).
    pub fn new(lanes: usize) -> std::io::Result<Self> {
        let shared = Arc::new(Shared {
            epoch: AtomicU64::new(0),
            pending: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            job: UnsafeCell::new(None),
        });
        // Built first, so that a failed spawn drops it and stops the workers already started.
        let mut pool = Self {
            shared,
            threads: Vec::new(),
            handles: Vec::new(),
            _not_sync: std::marker::PhantomData,
        };
        for lane in 1..lanes.max(1) {
            let sh = pool.shared.clone();
            let h = std::thread::Builder::new()
                .name(format!("physics-{lane}"))
                .spawn(move || worker(&sh, lane))?;
            pool.threads.push(h.thread().clone());
            pool.handles.push(h);
        }
        Ok(pool)
    }

    /// Number of lanes.
    pub fn lanes(&self) -> usize {
        self.handles.len() + 1
    }

    /// Runs `job(k)` for every lane and returns when all have returned. A panic in any lane's
    /// job aborts the process (the physics state would be torn, and other lanes may still be
    /// using the job's borrowed data).
    pub fn run(&mut self, job: &(dyn Fn(usize) + Sync)) {
        if self.handles.is_empty() {
            job(0);
            return;
        }
        // SAFETY: see `Shared`. The lifetime is erased only for the duration of this call.
        let ptr: *const Job =
            unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync), &'static Job>(job) };
        unsafe { *self.shared.job.get() = Some(ptr) };
        self.shared
            .pending
            .store(self.handles.len(), Ordering::Relaxed);
        self.shared.epoch.fetch_add(1, Ordering::Release);
        for t in &self.threads {
            t.unpark();
        }
        let mine = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| job(0)));
        let mut spins = 0u32;
        while self.shared.pending.load(Ordering::Acquire) != 0 {
            spins += 1;
            if spins < 20_000 {
                std::hint::spin_loop();
            } else {
                // A worker was descheduled: give the core back instead of burning a time slice.
                std::thread::yield_now();
            }
        }
        if mine.is_err() {
            eprintln!("whisker-emu: the physics thread panicked while stepping; aborting");
            std::process::abort();
        }
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        self.shared.epoch.fetch_add(1, Ordering::Release);
        for t in &self.threads {
            t.unpark();
        }
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

fn worker(sh: &Shared, lane: usize) {
    let mut seen = 0u64;
    loop {
        // Wait for a new epoch: spin a little (batches follow each other closely when running
        // fast), then park (unpark wakes us; the timeout guards against a missed wake-up).
        let start = std::time::Instant::now();
        let epoch = loop {
            let e = sh.epoch.load(Ordering::Acquire);
            if e != seen {
                break e;
            }
            if start.elapsed() < SPIN {
                std::hint::spin_loop();
            } else {
                std::thread::park_timeout(Duration::from_millis(10));
            }
        };
        seen = epoch;
        if sh.stop.load(Ordering::Acquire) {
            return;
        }
        // SAFETY: the epoch was published after the job was stored; the caller waits for us.
        let job = unsafe { (*sh.job.get()).expect("a job is published with its epoch") };
        let result =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| unsafe { (*job)(lane) }));
        if result.is_err() {
            eprintln!("whisker-emu: a physics worker panicked; aborting");
            std::process::abort();
        }
        sh.pending.fetch_sub(1, Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_lane_runs_once_per_job() {
        let mut pool = Pool::new(3).unwrap();
        assert_eq!(pool.lanes(), 3);
        let hits: Vec<AtomicUsize> = (0..3).map(|_| AtomicUsize::new(0)).collect();
        for _ in 0..1000 {
            pool.run(&|k| {
                hits[k].fetch_add(1, Ordering::Relaxed);
            });
        }
        for h in &hits {
            assert_eq!(h.load(Ordering::Relaxed), 1000);
        }
    }
}
