//! [`Engine`]: the loop of design §4. One thread owns simulated time: at the start of every
//! batch of ticks it applies pending commands, then steps all whiskers up to the next publish
//! tick (or the lockstep budget), paces the frame to the wall clock (`realtime`), and hands it
//! to every outlet's queue. Per tick nothing allocates, locks, logs or does I/O; a slow outlet
//! loses frames (counted), it never slows the physics.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime};

use thiserror::Error;

use crate::config::{ClockKind, RealtimeWait};
use crate::engine::clock::{LatenessHistogram, Pacer};
use crate::engine::command::{
    AppliedCommand, Command, CommandError, CommandInbox, CommandSender, Refusal, MAX_PER_BATCH,
};
use crate::engine::frame::{self, Frame, FrameSender, MAX_COMMANDS_PER_FRAME};
use crate::engine::stepper::Stepper;
use crate::model::simulation::Diagnostic;
use crate::outlets::{self, Outlet, OutletReport};

/// Commands the run report keeps (the frames carry every one).
pub const COMMAND_LOG_CAPACITY: usize = 65_536;

/// How long closing a link waits for its outlet to take the commands carried over from dropped
/// frames.
const LINK_CLOSE_WAIT: Duration = Duration::from_secs(1);

/// The wall clock [ns since the Unix epoch] (0 before it).
fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Frames each outlet's queue holds by default.
pub const DEFAULT_QUEUE_DEPTH: usize = 256;

/// Live counters, readable from any thread while the engine runs (for a status line).
#[derive(Debug, Default)]
pub struct LiveStats {
    /// Physics ticks done.
    pub ticks: AtomicU64,
    /// Frames published.
    pub frames: AtomicU64,
    /// Realtime: batches that ended after their deadline.
    pub overruns: AtomicU64,
    /// Realtime: the largest lateness so far [ns].
    pub max_lateness_ns: AtomicU64,
    /// Realtime: the last lateness [ns].
    pub last_lateness_ns: AtomicU64,
    /// Commands applied.
    pub commands_applied: AtomicU64,
    /// Commands refused at their tick.
    pub commands_refused: AtomicU64,
    /// Frames dropped, summed over outlets.
    pub dropped: AtomicU64,
    /// The loop is paused or waiting for step commands.
    pub idle: AtomicBool,
}

/// What a run did.
#[derive(Debug)]
pub struct RunReport {
    /// Physics ticks done.
    pub ticks: u64,
    /// Frames published.
    pub frames: u64,
    /// Simulated time [s].
    pub sim_time_s: f64,
    /// Wall time of the loop [s].
    pub wall_s: f64,
    /// Realtime: lateness of every publication.
    pub lateness: Option<LatenessHistogram>,
    /// Realtime: overruns.
    pub overruns: u64,
    /// Realtime, sleeping: the spin margin at the end (how long before a deadline sleeps ended).
    pub spin_margin: Option<Duration>,
    /// Per outlet: its report and the frames it lost.
    pub outlets: Vec<(OutletReport, u64)>,
    /// Commands: accepted into queues, rejected invalid, rejected by a full queue, applied,
    /// refused at their tick.
    pub commands: [u64; 5],
    /// The log of the commands applied, with their ticks (the first
    /// [`COMMAND_LOG_CAPACITY`]; the frames carry all of them).
    pub command_log: Vec<AppliedCommand>,
    /// Commands applied beyond the log's capacity.
    pub command_log_overflow: u64,
    /// Per outlet, commands lost because its queue was full for too long.
    pub commands_lost: Vec<u64>,
    /// The failures of the quasi-static model the whiskers reported (whisker name, what and
    /// when; the first 16 per whisker — the samples' flags mark every one).
    pub diagnostics: Vec<(String, Diagnostic)>,
    /// Whether the run ended on a stop request (SIGINT/SIGTERM or [`Engine::stop_flag`]).
    pub stopped: bool,
}

/// An engine dropped without [`Engine::finish`] — unwinding from a panic in the physics (a
/// bug), or a caller that stops early — still closes its outlets and waits for them to drain
/// and finish: the recording so far is complete.
impl Drop for Engine {
    fn drop(&mut self) {
        if self.handles.is_empty() {
            return;
        }
        self.close_outlets();
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

/// A command given to [`Engine::schedule`] that fails validation.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("scheduled command {index} (`{command}` at tick {tick}): {error}")]
pub struct ScheduleError {
    /// Its position in the list given.
    pub index: usize,
    /// The tick it was scheduled at.
    pub tick: u64,
    /// The command.
    pub command: Command,
    /// Why it is invalid (in the message).
    pub error: CommandError,
}

/// The engine: a stepper, its clock, its command inbox and its outlets.
pub struct Engine {
    stepper: Stepper,
    inbox: CommandInbox,
    links: Vec<(FrameSender, Arc<AtomicU64>)>,
    handles: Vec<JoinHandle<OutletReport>>,
    names: Vec<String>,
    described: Vec<String>,
    stop: Arc<AtomicBool>,
    live: Arc<LiveStats>,
    clock: ClockKind,
    end_tick: Option<u64>,
    physics_rate_hz: u64,
    schedule: Vec<AppliedCommand>,
    next_scheduled: usize,
    pending: Vec<AppliedCommand>,
    log: Vec<AppliedCommand>,
    log_overflow: u64,
    paused: bool,
    step_budget: u64,
    pacer: Option<Pacer>,
    /// How the realtime clock waits for deadlines.
    wait: RealtimeWait,
    started: Option<Instant>,
    frames: u64,
}

impl Engine {
    /// An engine over `stepper`, with `clock`, stopping after `duration_s` of simulated time,
    /// rounded up to whole frames (None: until stopped; a duration beyond what the tick
    /// counter holds runs until stopped too; one that is not positive, or NaN, runs no tick —
    /// the configuration and the CLI refuse those).
    pub fn new(stepper: Stepper, clock: ClockKind, duration_s: Option<f64>) -> Self {
        let inbox = CommandInbox::new(stepper.validator());
        let physics_rate_hz = stepper.physics_rate_hz().max(1);
        let every = stepper.publish_every().max(1);
        let end_tick = duration_s.map(|d| {
            // Rounded to the nearest tick (a duration given in decimal seconds is a hair off
            // the tick grid), but a positive duration is at least one tick.
            let ticks = (d * physics_rate_hz as f64).round();
            if d.is_nan() || d <= 0.0 {
                0
            } else if ticks < (u64::MAX / 2) as f64 {
                (ticks as u64).max(1).div_ceil(every) * every
            } else {
                u64::MAX
            }
        });
        Self {
            end_tick,
            stepper,
            inbox,
            links: Vec::new(),
            handles: Vec::new(),
            names: Vec::new(),
            described: Vec::new(),
            stop: Arc::new(AtomicBool::new(false)),
            live: Arc::new(LiveStats::default()),
            clock,
            physics_rate_hz: physics_rate_hz as u64,
            schedule: Vec::new(),
            next_scheduled: 0,
            pending: Vec::with_capacity(MAX_COMMANDS_PER_FRAME),
            log: Vec::with_capacity(COMMAND_LOG_CAPACITY),
            log_overflow: 0,
            paused: false,
            step_budget: 0,
            pacer: None,
            wait: RealtimeWait::Sleep,
            started: None,
            frames: 0,
        }
    }

    /// A new command queue into this engine (take them all before running).
    pub fn command_sender(&mut self) -> CommandSender {
        self.inbox.sender()
    }

    /// Commands to apply at given ticks (a recorded run replayed), in tick order; each is
    /// applied at the start of its tick, before any queued command. Each is checked as a
    /// request would be; if one fails, none is scheduled.
    pub fn schedule(&mut self, mut commands: Vec<AppliedCommand>) -> Result<(), ScheduleError> {
        let v = self.inbox.validator();
        for (index, c) in commands.iter_mut().enumerate() {
            c.command = v.check_command(&c.command).map_err(|error| ScheduleError {
                index,
                tick: c.tick,
                command: c.command,
                error,
            })?;
        }
        commands.sort_by_key(|c| c.tick);
        self.schedule = commands;
        self.next_scheduled = 0;
        Ok(())
    }

    /// Runs `outlet` on its own thread behind a queue of `depth` frames.
    pub fn add_outlet(&mut self, outlet: Box<dyn Outlet>, depth: usize) -> std::io::Result<()> {
        let (mut tx, rx) = frame::link(depth, self.stepper.frame().len());
        self.described.push(outlet.describe());
        self.names.push(outlet.name().to_string());
        let h = outlets::spawn(outlet, rx)?;
        tx.wake(h.thread().clone());
        let dropped = tx.dropped();
        self.links.push((tx, dropped));
        self.handles.push(h);
        Ok(())
    }

    /// What the outlets publish to (one line each).
    pub fn outlet_descriptions(&self) -> &[String] {
        &self.described
    }

    /// Uses `stop` as the stop flag (e.g. one the signal handlers were registered on before the
    /// engine existed).
    pub fn with_stop_flag(mut self, stop: Arc<AtomicBool>) -> Self {
        self.stop = stop;
        self
    }

    /// How the realtime clock waits for each frame's deadline (default: sleep, then spin).
    pub fn with_realtime_wait(mut self, wait: RealtimeWait) -> Self {
        self.wait = wait;
        self
    }

    /// Setting this flag ends the run at the next batch boundary (signal handlers set it).
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        self.stop.clone()
    }

    /// Live counters.
    pub fn live(&self) -> Arc<LiveStats> {
        self.live.clone()
    }

    /// The stepper (whiskers, scene, last frame).
    pub fn stepper(&self) -> &Stepper {
        &self.stepper
    }

    fn sim_ns(&self, tick: u64) -> u64 {
        ((tick as u128 * 1_000_000_000) / self.physics_rate_hz as u128) as u64
    }

    /// Applies one command at the current tick; records it.
    fn apply(&mut self, c: Command) {
        let tick = self.stepper.tick();
        let refused = match c {
            Command::Pause | Command::Resume if self.clock == ClockKind::Lockstep => {
                Some(Refusal::PauseLockstep)
            }
            Command::Pause => {
                self.paused = true;
                None
            }
            Command::Resume => {
                if self.paused {
                    self.paused = false;
                    let now = self.sim_ns(tick);
                    if let Some(p) = &mut self.pacer {
                        p.rebase(now);
                    }
                }
                None
            }
            Command::Step { ticks } => {
                if self.clock == ClockKind::Lockstep {
                    self.step_budget = self.step_budget.saturating_add(ticks);
                    None
                } else {
                    Some(Refusal::StepNotLockstep)
                }
            }
            other => self.stepper.apply(&other).err(),
        };
        let a = AppliedCommand {
            tick,
            command: c,
            refused,
        };
        if refused.is_some() {
            self.live.commands_refused.fetch_add(1, Ordering::Relaxed);
        } else {
            self.live.commands_applied.fetch_add(1, Ordering::Relaxed);
        }
        self.pending.push(a);
        if self.log.len() < self.log.capacity() {
            self.log.push(a);
        } else {
            self.log_overflow += 1;
        }
    }

    /// Applies the commands due at the current tick: scheduled ones, then queued ones (at most
    /// [`MAX_PER_BATCH`], and never more than a frame can record).
    fn take_commands(&mut self) {
        let tick = self.stepper.tick();
        // Scheduled (replayed) commands all apply at their own tick, however many.
        while self.next_scheduled < self.schedule.len()
            && self.schedule[self.next_scheduled].tick <= tick
        {
            if self.pending.len() >= MAX_COMMANDS_PER_FRAME {
                self.flush_commands();
            }
            let c = self.schedule[self.next_scheduled].command;
            self.next_scheduled += 1;
            self.apply(c);
        }
        let mut taken = 0;
        let lockstep = self.clock == ClockKind::Lockstep;
        while taken < MAX_PER_BATCH {
            // In lockstep, commands are taken in order with the steps: what follows a step
            // applies when that step is done.
            if lockstep && self.step_budget > 0 {
                break;
            }
            let Some(c) = self.inbox.pop() else { break };
            if self.pending.len() >= MAX_COMMANDS_PER_FRAME {
                self.flush_commands();
            }
            self.apply(c);
            taken += 1;
        }
    }

    /// Runs batches until `end_tick` ticks are done, the configured duration ends or a stop is
    /// requested; returns whether a stop was requested. Can be called repeatedly. No
    /// allocation once running.
    pub fn run_until(&mut self, end_tick: Option<u64>) -> bool {
        if self.started.is_none() {
            self.started = Some(Instant::now());
        }
        if self.clock == ClockKind::Realtime {
            // Anchored at entry: the time between two calls is not lateness.
            let now = self.sim_ns(self.stepper.tick());
            match &mut self.pacer {
                Some(p) => p.rebase(now),
                None => self.pacer = Some(Pacer::new(now, self.wait)),
            }
        }
        let end = match (end_tick, self.end_tick) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        loop {
            if self.stop.load(Ordering::Relaxed) {
                return true;
            }
            let tick = self.stepper.tick();
            if end.is_some_and(|e| tick >= e) {
                return false;
            }
            self.take_commands();
            let mut n = self.stepper.ticks_to_publish();
            let idle = match self.clock {
                ClockKind::Lockstep => self.step_budget == 0,
                _ => self.paused,
            };
            if idle {
                self.live.idle.store(true, Ordering::Relaxed);
                // Wait for a command: spin briefly (a controller stepping tick by tick gets its
                // step at once), then sleep in short slices.
                let since = Instant::now();
                while self.inbox.is_empty()
                    && !self.stop.load(Ordering::Relaxed)
                    && since.elapsed() < Duration::from_micros(50)
                {
                    std::hint::spin_loop();
                }
                if self.inbox.is_empty() {
                    std::thread::sleep(Duration::from_micros(100));
                }
                continue;
            }
            self.live.idle.store(false, Ordering::Relaxed);
            if self.clock == ClockKind::Lockstep {
                n = n.min(self.step_budget);
            }
            if let Some(e) = end {
                n = n.min(e - tick);
            }
            if let Some(next) = self.schedule.get(self.next_scheduled) {
                if next.tick > tick {
                    n = n.min(next.tick - tick);
                }
            }
            let published = self.stepper.advance(n);
            let done = self.stepper.tick() - tick;
            if self.clock == ClockKind::Lockstep {
                self.step_budget -= done;
            }
            self.live
                .ticks
                .store(self.stepper.tick(), Ordering::Relaxed);
            if published {
                self.publish();
            }
        }
    }

    fn publish(&mut self) {
        let sim_ns = self.sim_ns(self.stepper.tick());
        if let Some(p) = &mut self.pacer {
            let late = p.wait(sim_ns);
            self.live.last_lateness_ns.store(late, Ordering::Relaxed);
            self.live.max_lateness_ns.fetch_max(late, Ordering::Relaxed);
            self.live.overruns.store(p.overruns, Ordering::Relaxed);
        }
        self.send_frame(true);
        self.frames += 1;
        self.live.frames.store(self.frames, Ordering::Relaxed);
    }

    /// Publishes the pending commands in a frame without samples (the command log filled up
    /// between publish ticks, e.g. while the clock waits): nothing is held back or lost.
    fn flush_commands(&mut self) {
        self.send_frame(false);
    }

    /// Hands every link a frame of the current tick with the pending commands, and the samples
    /// unless `samples` is false; updates the live drop count. No allocation.
    fn send_frame(&mut self, samples: bool) {
        let stamp = self.stamp();
        let rows = if samples { self.stepper.frame() } else { &[] };
        let commands = &self.pending[..];
        let mut dropped = 0;
        for (link, d) in &mut self.links {
            link.publish(commands, |f| {
                stamp(f);
                f.samples.clear();
                f.samples.extend_from_slice(rows);
            });
            dropped += d.load(Ordering::Relaxed);
        }
        self.live.dropped.store(dropped, Ordering::Relaxed);
        self.pending.clear();
    }

    /// What fills a frame's header now: the tick, its simulated time and the wall clock.
    fn stamp(&self) -> impl Fn(&mut Frame) {
        let tick = self.stepper.tick();
        let (sim_ns, wall_ns) = (self.sim_ns(tick), wall_ns());
        move |f| {
            f.tick = tick;
            f.sim_time_ns = sim_ns;
            f.wall_time_ns = wall_ns;
        }
    }

    /// Runs to the end (duration or stop), then closes every outlet and waits for it to drain
    /// and finish.
    pub fn run(mut self) -> RunReport {
        let stopped = self.run_until(None);
        self.finish(stopped)
    }

    /// Closes every link (its outlet then drains and finishes): first the commands applied
    /// since the last frame go out, then those still carried over from dropped frames (in
    /// frames without samples, at most [`LINK_CLOSE_WAIT`] per link; what is left counts as
    /// lost).
    fn close_outlets(&mut self) {
        if !self.pending.is_empty() {
            self.flush_commands();
        }
        let stamp = self.stamp();
        for (link, _) in self.links.drain(..) {
            link.close(LINK_CLOSE_WAIT, |f| {
                stamp(f);
                f.samples.clear();
            });
        }
    }

    /// The whiskers' diagnostics, taken.
    fn diagnostics(&mut self) -> Vec<(String, Diagnostic)> {
        let mut out = Vec::new();
        let mut taken = Vec::new();
        for sim in self.stepper.sims_mut() {
            sim.take_diagnostics(&mut taken);
            let name = &sim.setup().name;
            out.extend(taken.drain(..).map(|d| (name.clone(), d)));
        }
        out
    }

    /// Closes the outlets (they drain and finish) and reports. Commands applied since the
    /// last frame (a stop while paused, or between publish ticks) go out in a last frame
    /// without samples first: the record has every one.
    pub fn finish(mut self, stopped: bool) -> RunReport {
        let wall_s = self.started.map_or(0.0, |s| s.elapsed().as_secs_f64());
        let counters: Vec<_> = self
            .links
            .iter()
            .map(|(l, d)| (d.clone(), l.commands_lost()))
            .collect();
        self.close_outlets();
        let (drops, lost): (Vec<u64>, Vec<u64>) = counters
            .iter()
            .map(|(d, l)| (d.load(Ordering::Relaxed), l.load(Ordering::Relaxed)))
            .unzip();
        let names = std::mem::take(&mut self.names);
        let outlets = self
            .handles
            .drain(..)
            .zip(drops)
            .zip(names)
            .map(|((h, d), name)| {
                let r = h.join().unwrap_or_else(|_| OutletReport {
                    name: name.clone(),
                    frames: 0,
                    error: Some(outlets::OutletError::Other {
                        outlet: name,
                        message: "the outlet thread panicked".into(),
                    }),
                });
                (r, d)
            })
            .collect();
        let c = self.inbox.counters();
        let (spin_margin, overruns, lateness) = match self.pacer.take() {
            Some(p) => (p.spin_margin(), p.overruns, Some(p.lateness)),
            None => (None, 0, None),
        };
        RunReport {
            ticks: self.stepper.tick(),
            frames: self.frames,
            sim_time_s: self.stepper.time(),
            wall_s,
            lateness,
            overruns,
            spin_margin,
            outlets,
            commands: [
                c.accepted.load(Ordering::Relaxed),
                c.invalid.load(Ordering::Relaxed),
                c.flooded.load(Ordering::Relaxed),
                self.live.commands_applied.load(Ordering::Relaxed),
                self.live.commands_refused.load(Ordering::Relaxed),
            ],
            command_log: std::mem::take(&mut self.log),
            command_log_overflow: self.log_overflow,
            commands_lost: lost,
            diagnostics: self.diagnostics(),
            stopped,
        }
    }
}
