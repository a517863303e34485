//! The engine end to end through its library API: the three clocks give the same physics,
//! any number of threads gives the same bits, commands applied at the same ticks give the
//! same run, and bad commands or floods are refused without disturbing the loop.

use std::sync::atomic::Ordering::Relaxed;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use whisker_emu::config::Scenario;
use whisker_emu::engine::command::{AppliedCommand, Command, CommandError, CommandRequest};
use whisker_emu::engine::frame::Frame;
use whisker_emu::engine::run::{Engine, RunReport};
use whisker_emu::engine::stepper::Stepper;
use whisker_emu::model::simulation::WhiskerSample;
use whisker_emu::outlets::{Outlet, OutletError};
use whisker_emu::scenario::{build, Built, Origin};

/// An outlet that keeps every frame (on its own thread, like any outlet).
struct Collect(Arc<Mutex<Vec<Frame>>>);

impl Outlet for Collect {
    fn name(&self) -> &str {
        "collect"
    }
    fn describe(&self) -> String {
        "frames kept in memory".into()
    }
    fn frame(&mut self, frame: &Frame) -> Result<(), OutletError> {
        self.0.lock().unwrap().push(frame.clone());
        Ok(())
    }
    fn finish(&mut self) -> Result<(), OutletError> {
        Ok(())
    }
}

fn built(text: &str) -> Built {
    let s = Scenario::from_toml(text, "test").unwrap();
    build(
        &s,
        &Origin {
            name: "test".into(),
            dir: ".".into(),
        },
    )
    .unwrap()
}

/// Three whiskers (one mirrored) whisking onto a pole and a wall.
fn scene(clock: &str, duration: f64) -> String {
    format!(
        "[simulation]\nphysics_rate_hz = 20000\npublish_rate_hz = 1000\nclock = \"{clock}\"\nduration_s = {duration}\n\
         [[whiskers]]\nname = \"A\"\nlength_mm = 28.5\nbase_radius_um = 36.5\nrest_angle_deg = 60.0\n\
         [[whiskers]]\nname = \"B\"\nlength_mm = 30\nbase_radius_um = 40\nrest_angle_deg = 40.0\nintrinsic_curvature_per_mm = 0.01\n\
         [[whiskers]]\nname = \"L\"\nlength_mm = 28.5\nbase_radius_um = 36.5\nrest_angle_deg = -60.0\nside = \"left\"\n\
         [whisking]\nkind = \"sinusoid\"\nfrequency_hz = 8.0\namplitude_deg = 30.0\nphase_deg = -90.0\n\
         [[obstacles]]\nkind = \"circle\"\ncenter_mm = [3.5, 22.0]\nradius_mm = 0.5\nfriction = 0.4\n\
         [[obstacles]]\nkind = \"circle\"\ncenter_mm = [3.5, -22.0]\nradius_mm = 0.5\nfriction = 0.4\n\
         [[obstacles]]\nkind = \"wall\"\npoint_mm = [0.0, 24.0]\nnormal = [0.0, -1.0]\nfriction = 0.3\n"
    )
}

fn engine(b: &Built, lanes: usize) -> (Engine, Arc<Mutex<Vec<Frame>>>) {
    let bank = Stepper::mode_bank(b).unwrap();
    let st = Stepper::with_lanes(b, bank, lanes).unwrap();
    let mut e = Engine::new(st, b.clock, b.duration_s);
    let frames = Arc::new(Mutex::new(Vec::new()));
    e.add_outlet(Box::new(Collect(frames.clone())), 4096)
        .unwrap();
    (e, frames)
}

/// Every number of a sample as bits (NaN-safe, exact).
fn bits(s: &WhiskerSample) -> Vec<u64> {
    [
        s.kappa_per_m,
        s.dkappa_per_m_s,
        s.moment_nm,
        s.kappa_qs_per_m,
        s.contact_s,
        s.contact_point_m[0],
        s.contact_point_m[1],
        s.force_n[0],
        s.force_n[1],
        s.base_angle_rad,
        s.base_position_m[0],
        s.base_position_m[1],
    ]
    .iter()
    .map(|v| v.to_bits())
    .chain([
        s.phase as u64,
        s.flags as u64,
        s.events as u64,
        s.obstacle as u64,
    ])
    .collect()
}

fn physics(frames: &[Frame]) -> Vec<(u64, Vec<Vec<u64>>)> {
    frames
        .iter()
        .map(|f| (f.tick, f.samples.iter().map(bits).collect()))
        .collect()
}

fn outlet_clean(r: &RunReport) {
    for (o, dropped) in &r.outlets {
        assert!(o.error.is_none(), "{:?}", o.error);
        assert_eq!(*dropped, 0, "{} dropped frames", o.name);
    }
}

#[test]
fn fast_lockstep_and_realtime_clocks_give_the_same_physics() {
    let d = 0.12;
    let (fast, ff) = engine(&built(&scene("fast", d)), 1);
    let r = fast.run();
    outlet_clean(&r);
    assert_eq!(r.frames, 120);
    let reference = physics(&ff.lock().unwrap());
    assert!(
        reference.iter().any(|(_, s)| s.iter().any(|w| w[12] != 0)),
        "the scene must make contact"
    );

    let (rt, rf) = engine(&built(&scene("realtime", d)), 2);
    let r = rt.run();
    outlet_clean(&r);
    assert!(r.wall_s >= d * 0.95, "realtime ran in {} s", r.wall_s);
    let lat = r.lateness.expect("realtime measures lateness");
    assert_eq!(lat.count(), 120);
    assert_eq!(physics(&rf.lock().unwrap()), reference, "realtime differs");

    // Lockstep: the physics advances only on step commands, here in uneven chunks.
    let (mut ls, lf) = engine(&built(&scene("lockstep", d)), 1);
    let mut tx = ls.command_sender();
    let live = ls.live();
    let h = std::thread::spawn(move || ls.run());
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(
        live.ticks.load(std::sync::atomic::Ordering::Relaxed),
        0,
        "lockstep moved without a step command"
    );
    let mut sent = 0u64;
    for chunk in [1u64, 7, 13, 999, 20, 333].iter().cycle() {
        if sent >= 2400 {
            break;
        }
        let n = (*chunk).min(2400 - sent);
        loop {
            match tx.send(&CommandRequest::Step { ticks: n }) {
                Ok(()) => break,
                Err(CommandError::Flood) => std::thread::sleep(Duration::from_millis(1)),
                Err(e) => panic!("{e}"),
            }
        }
        sent += n;
    }
    let r = h.join().unwrap();
    outlet_clean(&r);
    assert_eq!(r.ticks, 2400);
    let lframes = lf.lock().unwrap();
    assert_eq!(physics(&lframes), reference, "lockstep differs");
    // Every step command is on the record with the tick it was applied at.
    let steps: u64 = lframes
        .iter()
        .flat_map(|f| &f.commands)
        .map(|c| match c.command {
            Command::Step { ticks } => ticks,
            _ => 0,
        })
        .sum();
    assert!(steps >= 2400 - 333, "{steps} ticks of steps recorded");
}

#[test]
fn any_number_of_threads_gives_the_same_bits() {
    let text =         "[simulation]\nphysics_rate_hz = 20000\npublish_rate_hz = 1000\n[array]\npreset = \"rat-both\"\n\
         [whisking]\nkind = \"sinusoid\"\nfrequency_hz = 8.0\namplitude_deg = 25.0\nphase_deg = -90.0\n\
         [[obstacles]]\nkind = \"wall\"\npoint_mm = [38.0, 0.0]\nnormal = [-1.0, 0.0]\nfriction = 0.4\n\
         [[obstacles]]\nkind = \"circle\"\ncenter_mm = [16.0, -15.0]\nradius_mm = 0.5\nfriction = 0.3\nheight_range_mm = [-0.5, 1.0]\n\
         [[obstacles]]\nkind = \"circle\"\ncenter_mm = [16.0, 15.0]\nradius_mm = 0.5\nfriction = 0.3\nheight_range_mm = [-0.5, 1.0]\n";
    let b = built(text);
    assert_eq!(b.whiskers.len(), 54);
    let bank = Stepper::mode_bank(&b).unwrap();
    let mut one = Stepper::with_lanes(&b, bank.clone(), 1).unwrap();
    let mut three = Stepper::with_lanes(&b, bank, 3).unwrap();
    assert_eq!(three.lanes(), 3);
    let mut contacts = 0;
    for _ in 0..150 {
        assert!(one.advance(20));
        assert!(three.advance(20));
        let (a, c) = (one.frame(), three.frame());
        for (x, y) in a.iter().zip(c) {
            assert_eq!(bits(x), bits(y), "tick {}", one.tick());
            contacts += (x.phase != whisker_emu::model::simulation::PhaseKind::Free) as u32;
        }
    }
    assert!(contacts > 100, "the array must touch: {contacts}");
    // The left side mirrors the right: same signals, mirrored geometry.
    let f = one.frame();
    for i in 0..27 {
        let (r, l) = (&f[i], &f[i + 27]);
        assert_eq!(
            r.kappa_per_m.to_bits(),
            l.kappa_per_m.to_bits(),
            "whisker {i}"
        );
        assert_eq!(r.base_angle_rad, -l.base_angle_rad);
        assert_eq!(r.base_position_m[1], -l.base_position_m[1]);
    }
}

/// The commands of a run: (ticks to step before it, request).
fn script() -> Vec<(u64, CommandRequest)> {
    vec![
        (
            150,
            CommandRequest::Whisk {
                frequency_hz: 12.0,
                amplitude_rad: 0.3,
            },
        ),
        (
            233,
            CommandRequest::Angle {
                angle_rad: f64::NAN,
            },
        ), // invalid: refused at the sender
        (
            0,
            CommandRequest::Twist {
                linear_m_s: [0.02, 0.0],
                angular_rad_s: 0.5,
            },
        ),
        (411, CommandRequest::Angle { angle_rad: 0.4 }),
        (
            97,
            CommandRequest::Reset {
                whisker: Some("B".into()),
            },
        ),
        (600, CommandRequest::Velocity { rate_rad_s: -3.0 }),
        (
            1,
            CommandRequest::Reset {
                whisker: Some("nobody".into()), // invalid
            },
        ),
        (
            300,
            CommandRequest::Twist {
                linear_m_s: [0.0, 0.0],
                angular_rad_s: 0.0,
            },
        ),
        (400, CommandRequest::Reset { whisker: None }),
    ]
}

#[test]
fn commands_applied_at_the_same_ticks_give_the_same_run() {
    let d = 0.15;
    let (mut ls, lf) = engine(&built(&scene("lockstep", d)), 2);
    let mut tx = ls.command_sender();
    let h = std::thread::spawn(move || ls.run());
    let mut rejected = 0;
    let mut stepped = 0;
    for (before, req) in script() {
        if before > 0 {
            tx.send(&CommandRequest::Step { ticks: before }).unwrap();
            stepped += before;
        }
        if tx.send(&req).is_err() {
            rejected += 1;
        }
    }
    tx.send(&CommandRequest::Step {
        ticks: 3000 - stepped,
    })
    .unwrap();
    let r = h.join().unwrap();
    outlet_clean(&r);
    assert_eq!(rejected, 2);
    assert_eq!(r.commands[1], 2, "invalid commands counted");
    let log: Vec<AppliedCommand> = r
        .command_log
        .iter()
        .filter(|c| !matches!(c.command, Command::Step { .. }))
        .copied()
        .collect();
    assert_eq!(log.len(), 7);
    assert!(log.iter().all(|c| c.refused.is_none()));
    // Applied at the tick the steps reached (commands queue behind steps in order).
    assert_eq!(log[0].tick, 150);
    assert_eq!(log[1].tick, 383);
    assert_eq!(log[2].tick, 794);
    let lockstep = physics(&lf.lock().unwrap());

    // The same commands scheduled at their ticks on the fast clock: the same run, bit for bit.
    let (mut fast, ff) = engine(&built(&scene("fast", d)), 1);
    fast.schedule(log.clone())
        .expect("the log's commands are valid");
    let r = fast.run();
    outlet_clean(&r);
    let fast_frames = ff.lock().unwrap();
    assert_eq!(physics(&fast_frames), lockstep);
    let recorded: Vec<(u64, Command)> = fast_frames
        .iter()
        .flat_map(|f| f.commands.iter().map(|c| (c.tick, c.command)))
        .collect();
    assert_eq!(
        recorded,
        log.iter().map(|c| (c.tick, c.command)).collect::<Vec<_>>()
    );
    // And the commands did something: without them the run differs.
    let (plain, pf) = engine(&built(&scene("fast", d)), 1);
    plain.run();
    assert_ne!(physics(&pf.lock().unwrap()), lockstep);
}

#[test]
fn floods_and_refusals_are_counted_and_never_stall_the_loop() {
    let (mut e, frames) = engine(&built(&scene("fast", 0.2)), 1);
    let mut tx = e.command_sender();
    // A step outside lockstep is valid but refused at its tick.
    tx.send(&CommandRequest::Step { ticks: 5 }).unwrap();
    let mut flooded = 0;
    for _ in 0..5000 {
        match tx.send(&CommandRequest::Resume) {
            Ok(()) => {}
            Err(CommandError::Flood) => flooded += 1,
            Err(e) => panic!("{e}"),
        }
    }
    assert!(flooded >= 5000 - 1024, "{flooded}");
    let r = e.run();
    outlet_clean(&r);
    assert_eq!(r.ticks, 4000, "the run completed");
    assert_eq!(r.commands[2], flooded, "floods counted");
    assert_eq!(r.commands[4], 1, "the step was refused at its tick");
    let f = frames.lock().unwrap();
    let refused: Vec<_> = f
        .iter()
        .flat_map(|f| &f.commands)
        .filter(|c| c.refused.is_some())
        .collect();
    assert_eq!(refused.len(), 1);
    assert_eq!(refused[0].tick, 0);
    // At most 64 commands per batch: 1024 queued commands spread over ≥ 16 frames.
    let per_frame: Vec<usize> = f.iter().map(|f| f.commands.len()).collect();
    assert!(per_frame.iter().all(|&n| n <= 64), "{per_frame:?}");
}

#[test]
fn a_stop_while_paused_still_records_the_commands() {
    // Paused from tick 0, the loop never reaches a publish tick: the pause (and what follows
    // it) must still reach the outlets when the run stops.
    let (mut e, frames) = engine(&built(&scene("fast", 0.2)), 1);
    let mut tx = e.command_sender();
    tx.send(&CommandRequest::Pause).unwrap();
    tx.send(&CommandRequest::Angle { angle_rad: 0.1 }).unwrap();
    let stop = e.stop_flag();
    let live = e.live();
    let h = std::thread::spawn(move || e.run());
    // Once both are applied and the loop waits, paused.
    let start = std::time::Instant::now();
    while !(live.commands_applied.load(Relaxed) == 2 && live.idle.load(Relaxed)) {
        assert!(start.elapsed() < Duration::from_secs(60), "never paused");
        std::thread::sleep(Duration::from_millis(5));
    }
    stop.store(true, Relaxed);
    let r = h.join().unwrap();
    outlet_clean(&r);
    assert!(r.stopped);
    assert_eq!(r.ticks, 0, "paused from the start");
    let f = frames.lock().unwrap();
    let recorded: Vec<(u64, Command)> = f
        .iter()
        .flat_map(|f| f.commands.iter().map(|c| (c.tick, c.command)))
        .collect();
    assert_eq!(
        recorded,
        vec![(0, Command::Pause), (0, Command::Angle { angle_rad: 0.1 })]
    );
    assert!(
        f.iter().all(|f| f.samples.is_empty()),
        "no tick was published"
    );
}

#[test]
fn commands_built_outside_a_transport_are_checked_too() {
    let (mut e, _) = engine(&built(&scene("fast", 0.01)), 1);
    let mut tx = e.command_sender();
    let nan = Command::Angle {
        angle_rad: f64::NAN,
    };
    assert!(matches!(
        tx.send_command(nan),
        Err(CommandError::NotFinite { .. })
    ));
    let beyond = Command::Reset { whisker: Some(3) };
    assert_eq!(
        tx.send_command(beyond),
        Err(CommandError::NoSuchWhisker { index: 3, count: 3 })
    );
    tx.send_command(Command::Reset { whisker: Some(2) })
        .unwrap();
    // A replayed record with a bad entry is refused whole, naming the entry.
    let record = vec![
        AppliedCommand {
            tick: 20,
            command: Command::Pause,
            refused: None,
        },
        AppliedCommand {
            tick: 40,
            command: Command::Step { ticks: 0 },
            refused: None,
        },
    ];
    let err = e.schedule(record).unwrap_err();
    assert_eq!((err.index, err.tick), (1, 40));
    assert!(err.to_string().contains("step"), "{err}");
    let r = e.run();
    outlet_clean(&r);
    assert_eq!(r.commands[1], 2, "invalid commands counted");
    assert_eq!(
        (r.commands[3], r.commands[4]),
        (1, 0),
        "the valid reset applied"
    );
    assert_eq!(r.ticks, 200, "nothing was scheduled: no pause");
}

/// An outlet whose finish takes a while, and says when it is done.
struct SlowFinish(Arc<Mutex<(u64, bool)>>);

impl Outlet for SlowFinish {
    fn name(&self) -> &str {
        "slow-finish"
    }
    fn describe(&self) -> String {
        "counts frames; finishing takes 200 ms".into()
    }
    fn frame(&mut self, _: &Frame) -> Result<(), OutletError> {
        self.0.lock().unwrap().0 += 1;
        Ok(())
    }
    fn finish(&mut self) -> Result<(), OutletError> {
        std::thread::sleep(Duration::from_millis(200));
        self.0.lock().unwrap().1 = true;
        Ok(())
    }
}

#[test]
fn an_engine_dropped_without_finish_still_drains_its_outlets() {
    // What unwinding from a panic in the physics does: the engine is dropped mid-run.
    let b = built(&scene("fast", 1.0));
    let st = Stepper::new(&b, Stepper::mode_bank(&b).unwrap());
    let mut e = Engine::new(st, b.clock, b.duration_s);
    let seen = Arc::new(Mutex::new((0, false)));
    e.add_outlet(Box::new(SlowFinish(seen.clone())), 4096)
        .unwrap();
    assert!(!e.run_until(Some(200)));
    drop(e);
    assert_eq!(
        *seen.lock().unwrap(),
        (10, true),
        "every frame, then finished"
    );
}

/// An outlet slower than the fast clock: keeps the frames' commands, 3 ms per frame.
struct Slow(Arc<Mutex<Vec<AppliedCommand>>>);

impl Outlet for Slow {
    fn name(&self) -> &str {
        "slow"
    }
    fn describe(&self) -> String {
        "keeps commands, 3 ms per frame".into()
    }
    fn frame(&mut self, frame: &Frame) -> Result<(), OutletError> {
        std::thread::sleep(Duration::from_millis(3));
        self.0.lock().unwrap().extend_from_slice(&frame.commands);
        Ok(())
    }
    fn finish(&mut self) -> Result<(), OutletError> {
        Ok(())
    }
}

#[test]
fn commands_of_the_last_dropped_frames_still_reach_a_slow_outlet() {
    // A queue of one frame behind an outlet that takes 3 ms each: at the fast clock nearly
    // every frame is dropped, and the commands applied in the last batch ride in the carry-over
    // when the run ends; closing the link must deliver them.
    let b = built(&scene("fast", 0.05));
    let st = Stepper::new(&b, Stepper::mode_bank(&b).unwrap());
    let mut e = Engine::new(st, b.clock, b.duration_s);
    let kept = Arc::new(Mutex::new(Vec::new()));
    e.add_outlet(Box::new(Slow(kept.clone())), 1).unwrap();
    let late: Vec<AppliedCommand> = (0..10)
        .map(|i| AppliedCommand {
            tick: 980,
            command: Command::Angle {
                angle_rad: 0.01 * i as f64,
            },
            refused: None,
        })
        .collect();
    e.schedule(late.clone()).unwrap();
    let r = e.run();
    assert!(r.outlets[0].0.error.is_none());
    assert!(
        r.outlets[0].1 > 10,
        "frames were dropped: {}",
        r.outlets[0].1
    );
    assert_eq!(r.commands_lost, vec![0]);
    assert_eq!(*kept.lock().unwrap(), late);
}
