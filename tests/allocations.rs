//! The real-time loop allocates nothing in steady state: a counting global allocator watches
//! every thread of the process (physics lanes, the CSV outlet thread) while the engine runs a
//! 54-whisker array through contacts, slides and detachments, with commands arriving.
//!
//! A plain `main` (`harness = false` in Cargo.toml): libtest's harness allocates on its own
//! thread when a test runs over 60 s, which the process-wide count would see.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use whisker_emu::config::Scenario;
use whisker_emu::engine::command::CommandRequest;
use whisker_emu::engine::run::Engine;
use whisker_emu::engine::stepper::Stepper;
use whisker_emu::outlets::csv::CsvOutlet;
use whisker_emu::outlets::RunInfo;
use whisker_emu::scenario::{build, Origin};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn main() {
    the_steady_state_loop_does_not_allocate();
    println!("test the_steady_state_loop_does_not_allocate ... ok");
}

fn the_steady_state_loop_does_not_allocate() {
    let text = "[simulation]\nphysics_rate_hz = 20000\npublish_rate_hz = 1000\nclock = \"fast\"\nthreads = 2\n\
        [array]\npreset = \"rat-both\"\n\
        [whisking]\nkind = \"sinusoid\"\nfrequency_hz = 8.0\namplitude_deg = 25.0\nphase_deg = -90.0\n\
        [[obstacles]]\nkind = \"wall\"\npoint_mm = [38.0, 0.0]\nnormal = [-1.0, 0.0]\nfriction = 0.4\n\
        [[obstacles]]\nkind = \"circle\"\ncenter_mm = [16.0, -15.0]\nradius_mm = 0.5\nfriction = 0.3\nheight_range_mm = [-0.5, 1.0]\n";
    let s = Scenario::from_toml(text, "alloc").unwrap();
    let b = build(
        &s,
        &Origin {
            name: "alloc".into(),
            dir: ".".into(),
        },
    )
    .unwrap();
    let bank = Stepper::mode_bank(&b).unwrap();
    let st = Stepper::with_lanes(&b, bank, 2).unwrap();
    let mut e = Engine::new(st, b.clock, None);
    let dir = std::env::temp_dir().join(format!("whisker-emu-alloc-{}", std::process::id()));
    let info = RunInfo {
        whiskers: b.whiskers.iter().map(|w| w.name.clone()).collect(),
        physics_rate_hz: b.physics_rate_hz,
        publish_rate_hz: 1000,
        config_toml: text.into(),
    };
    let csv = CsvOutlet::create(&dir.join("frames.csv"), &info).unwrap();
    e.add_outlet(Box::new(csv), 64).unwrap();
    let mut tx = e.command_sender();
    // Warm up: first contacts, first basis changes, every thread started.
    e.run_until(Some(2_000));
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    // Commands queued before the measured stretch (sending is the transport's business).
    tx.send(&CommandRequest::Twist {
        linear_m_s: [0.01, 0.0],
        angular_rad_s: 0.2,
    })
    .unwrap();
    e.run_until(Some(12_000));
    tx.send(&CommandRequest::Angle { angle_rad: 0.2 }).unwrap();
    e.run_until(Some(22_000));
    let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
    let frames = e.live().frames.load(Ordering::Relaxed);
    let report = e.finish(false);
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(frames, 1100);
    assert_eq!(report.commands[3], 2);
    assert_eq!(
        during, 0,
        "{during} allocations in 20000 ticks of the steady-state loop"
    );
}
