//! A fork–join pool of persistent worker threads for the physics: `run(job)` calls `job(0)` on
//! the caller and offers `job(k)` to the worker of every other lane k, and returns when each
//! worker has either run its call or was too late to start it. A job therefore claims its work
//! so that whichever lanes run, all of it gets done (the stepper's lanes take their own share
//! and then the others', `engine::claims`); a worker that a sleeping CPU wakes late no longer
//! holds up the batch (the caller does the work and withdraws the offer). No allocation, no
//! lock: a job is published through an epoch counter, idle workers spin briefly and then park,
//! and each worker's offer is one atomic state. A panic in any lane's job (a bug) is re-raised
//! on the caller once every lane has left the job, so that the caller's owners unwind (the
//! engine then still drains its outlets).

use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::sync::Arc;
use std::thread::{JoinHandle, Thread};
use std::time::Duration;

/// A job: called once per lane with the lane index.
type Job = dyn Fn(usize) + Sync;

/// A worker's offer: none (or withdrawn, or done).
const IDLE: u8 = 0;
/// A job is offered to the worker.
const OFFERED: u8 = 1;
/// The worker took the offer and runs the job.
const RUNNING: u8 = 2;

struct Shared {
    /// Incremented to publish a job.
    epoch: AtomicU64,
    /// Per worker (lane k at k − 1): [`IDLE`], [`OFFERED`] or [`RUNNING`].
    offers: Box<[AtomicU8]>,
    stop: AtomicBool,
    /// A worker's job panicked (re-raised by `run` on the caller).
    panicked: AtomicBool,
    /// The current job, valid while an offer is out (written before the offers).
    job: UnsafeCell<Option<*const Job>>,
}

// SAFETY: `job` is written only by the thread that owns the pool, while every offer is IDLE,
// before it makes the offers (Release); a worker reads it only after taking an offer
// (OFFERED → RUNNING, Acquire). The pointee is kept alive by `Pool::run`, which does not
// return while any offer is OFFERED or RUNNING.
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
            offers: (1..lanes.max(1)).map(|_| AtomicU8::new(IDLE)).collect(),
            stop: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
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

    /// Runs `job(0)` here and offers `job(k)` to the other lanes' workers; returns when each
    /// worker has returned from its call or had not started it when `job(0)` returned (the
    /// offer is then withdrawn: that lane's call never happens). A panic in any lane's job is
    /// re-raised here once no lane runs the job any more (none still uses its borrowed data);
    /// what the job was updating is then torn, and the caller's owners are expected to unwind.
    pub fn run(&mut self, job: &(dyn Fn(usize) + Sync)) {
        if self.handles.is_empty() {
            job(0);
            return;
        }
        // SAFETY: see `Shared`. The lifetime is erased only for the duration of this call.
        let ptr: *const Job =
            unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync), &'static Job>(job) };
        unsafe { *self.shared.job.get() = Some(ptr) };
        for o in self.shared.offers.iter() {
            o.store(OFFERED, Ordering::Release);
        }
        self.shared.epoch.fetch_add(1, Ordering::Release);
        for t in &self.threads {
            t.unpark();
        }
        let mine = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| job(0)));
        for o in self.shared.offers.iter() {
            // Withdrawn if not taken yet (the worker is still waking up: its share of the work
            // was claimed here); else wait for the worker to finish.
            if o.compare_exchange(OFFERED, IDLE, Ordering::Acquire, Ordering::Acquire)
                .is_ok()
            {
                continue;
            }
            let mut spins = 0u32;
            while o.load(Ordering::Acquire) != IDLE {
                spins += 1;
                if spins < 20_000 {
                    std::hint::spin_loop();
                } else {
                    // A worker was descheduled mid-job: give the core back instead of burning a
                    // time slice.
                    std::thread::yield_now();
                }
            }
        }
        let worker_panicked = self.shared.panicked.swap(false, Ordering::Acquire);
        if let Err(payload) = mine {
            std::panic::resume_unwind(payload);
        }
        if worker_panicked {
            panic!("a physics worker panicked while stepping (its message is above)");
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
    let offer = &sh.offers[lane - 1];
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
        // Too late (the caller withdrew the offer and did the work): wait for the next one.
        if offer
            .compare_exchange(OFFERED, RUNNING, Ordering::Acquire, Ordering::Relaxed)
            .is_err()
        {
            continue;
        }
        // SAFETY: the job was stored before the offer we took; the caller waits for us.
        let job = unsafe { (*sh.job.get()).expect("a job is published with its offer") };
        let result =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| unsafe { (*job)(lane) }));
        if result.is_err() {
            // The panic hook has printed it; the caller re-raises it once this lane is idle.
            sh.panicked.store(true, Ordering::Release);
        }
        offer.store(IDLE, Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicUsize;

    /// Jobs that claim their items from a counter, as the stepper's do: every item of every
    /// job is done exactly once and before `run` returns, whichever lanes took their offer;
    /// the caller's lane runs every job, a worker's at most every job.
    #[test]
    fn every_item_is_done_once_whichever_lanes_run() {
        const ITEMS: usize = 64;
        const JOBS: usize = 2000;
        let mut pool = Pool::new(3).unwrap();
        assert_eq!(pool.lanes(), 3);
        let runs: Vec<AtomicUsize> = (0..3).map(|_| AtomicUsize::new(0)).collect();
        let done: Vec<AtomicUsize> = (0..ITEMS).map(|_| AtomicUsize::new(0)).collect();
        for j in 0..JOBS {
            let next = AtomicUsize::new(0);
            pool.run(&|k| {
                runs[k].fetch_add(1, Ordering::Relaxed);
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= ITEMS {
                        break;
                    }
                    done[i].fetch_add(1, Ordering::Relaxed);
                }
            });
            for (i, d) in done.iter().enumerate() {
                assert_eq!(d.load(Ordering::Relaxed), j + 1, "item {i} of job {j}");
            }
        }
        assert_eq!(runs[0].load(Ordering::Relaxed), JOBS);
        for r in &runs[1..] {
            assert!(r.load(Ordering::Relaxed) <= JOBS);
        }
    }

    /// Waits (at most 10 s) until `flag` is set: lane 0 giving a worker time to take its offer.
    fn wait_for(flag: &AtomicBool) {
        let t = std::time::Instant::now();
        while !flag.load(Ordering::Acquire) && t.elapsed() < Duration::from_secs(10) {
            std::thread::yield_now();
        }
    }

    /// A panic in a worker's job comes back on the caller (after every lane left the job),
    /// every time and only then; the pool goes on working; when both lanes panic, the caller's
    /// own panic comes back, and the worker's leaves nothing behind for the next job.
    #[test]
    fn a_worker_panic_is_raised_on_the_caller() {
        let mut pool = Pool::new(2).unwrap();
        let (mut started, mut raised) = (0, 0);
        for _ in 0..20 {
            let went = AtomicBool::new(false);
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                pool.run(&|k| {
                    if k == 1 {
                        went.store(true, Ordering::Release);
                        panic!("lane 1 fails");
                    }
                    wait_for(&went);
                })
            }));
            started += usize::from(went.load(Ordering::Acquire));
            raised += usize::from(r.is_err());
        }
        assert_eq!(raised, started);
        assert!(started > 0);
        let worker_ran = AtomicBool::new(false);
        pool.run(&|k| {
            if k == 1 {
                worker_ran.store(true, Ordering::Release);
            } else {
                wait_for(&worker_ran);
            }
        });
        assert!(
            worker_ran.load(Ordering::Acquire),
            "the worker still takes jobs"
        );
        let went = AtomicBool::new(false);
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pool.run(&|k| {
                if k == 1 {
                    went.store(true, Ordering::Release);
                    panic!("lane 1 fails too");
                }
                wait_for(&went);
                std::panic::panic_any(7u32);
            })
        }));
        assert_eq!(r.unwrap_err().downcast_ref::<u32>(), Some(&7));
        assert!(went.load(Ordering::Acquire));
        pool.run(&|_| {}); // no stale worker panic raised here
    }

    /// A pool of one lane runs every job on the caller.
    #[test]
    fn one_lane_runs_on_the_caller() {
        let mut pool = Pool::new(1).unwrap();
        let me = std::thread::current().id();
        let ran = AtomicUsize::new(0);
        pool.run(&|k| {
            assert_eq!((k, std::thread::current().id()), (0, me));
            ran.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(ran.load(Ordering::Relaxed), 1);
    }
}
