//! [`Stepper`]: advances every whisker of a scene through batches of physics steps and
//! assembles the published frame (the events and flags of all steps since the previous frame,
//! the signals of the last, in world coordinates). Commands change the scene at batch
//! boundaries. Whiskers are spread over the lanes of a [`Pool`]; each whisker's arithmetic is
//! the same whatever the lane, so the frames are bit-identical for any number of threads.

use std::sync::Arc;

use crate::engine::claims::Claims;
use crate::engine::command::{Command, Refusal, Validator};
use crate::engine::pool::Pool;
use crate::model::drive::{BaseMotion, Setpoint};
use crate::model::modes::ModeError;
use crate::model::simulation::drive_grid::DriveGrid;
use crate::model::simulation::{ModeBank, Scene, Tick, WhiskerSample, WhiskerSim};
use crate::scenario::Built;

/// Raw access to the per-whisker arrays for the lanes. Each lane steps the whiskers of its own
/// share of `order` and then helps with the others' ([`Claims`]: each position is claimed
/// exactly once per batch), so that a whisker with a costly event does not hold up the
/// whiskers queued behind it on its lane.
struct Lanes {
    sims: *mut WhiskerSim,
    work: *mut WhiskerSample,
    frame: *mut WhiskerSample,
    events: *mut u32,
    flags: *mut u32,
    order: *const usize,
    claims: *const Claims,
}

// SAFETY: lanes access disjoint indices (claimed through `claims`), and `Pool::run` returns only
// when every lane that started is done (a lane whose worker was late never starts: the lanes
// that run claim all the whiskers between them).
unsafe impl Sync for Lanes {}

// The lanes hand `&mut WhiskerSim` to other threads.
const _: () = {
    const fn send<T: Send>() {}
    send::<WhiskerSim>();
};

/// All whiskers of a scene through time.
pub struct Stepper {
    /// First: dropped (its workers joined) before the arrays its lanes write into.
    pool: Pool,
    sims: Vec<WhiskerSim>,
    /// The world scene, and its mirror image for mirrored (left-side) whiskers.
    scene: Scene,
    mirror: Option<Scene>,
    tick: u64,
    dt: f64,
    physics_rate_hz: u32,
    publish_every: u64,
    ticks: Vec<Tick>,
    work: Vec<WhiskerSample>,
    frame: Vec<WhiskerSample>,
    events: Vec<u32>,
    flags: Vec<u32>,
    /// The order in which the lanes claim whiskers: within each lane's share (a fixed range of
    /// whisker indices), those in contact at the last batch first (their steps cost most, and
    /// another lane helping out takes from the back), then the free ones.
    order: Vec<usize>,
    /// Which positions of `order` are claimed.
    claims: Claims,
    /// Drives replaced by commands, kept so that they are freed off the physics thread.
    retired: Vec<crate::model::drive::Drive>,
    /// Drive limits for commands that take the drive over.
    max_rate: f64,
    range: (f64, f64),
}

impl Stepper {
    /// Mode tables for the scenario's whiskers (the costly part of start-up).
    pub fn mode_bank(built: &Built) -> Result<Arc<ModeBank>, ModeError> {
        let tips: Vec<f64> = built.whiskers.iter().map(|w| w.whisker.s_tip()).collect();
        ModeBank::new(&tips, built.params.modes).map(Arc::new)
    }

    /// A single-threaded stepper at t = 0 with every whisker at rest.
    pub fn new(built: &Built, bank: Arc<ModeBank>) -> Self {
        Self::with_lanes(built, bank, 1).expect("one lane starts no thread")
    }

    /// A stepper whose whiskers are stepped on `lanes` threads (the caller's and `lanes − 1`
    /// workers).
    pub fn with_lanes(built: &Built, bank: Arc<ModeBank>, lanes: usize) -> std::io::Result<Self> {
        let n = built.whiskers.len();
        let lanes = lanes.clamp(1, n.max(1));
        let mut scene = built.scene.clone();
        scene.drive_grid = DriveGrid::new(built.params.dt);
        let mirror = built
            .whiskers
            .iter()
            .any(|w| w.mirrored)
            .then(|| scene.mirrored());
        Ok(Self {
            sims: built
                .whiskers
                .iter()
                .map(|w| WhiskerSim::new(w.clone(), built.params, bank.clone()))
                .collect(),
            scene,
            mirror,
            tick: 0,
            dt: built.params.dt,
            physics_rate_hz: built.physics_rate_hz,
            publish_every: built.publish_every as u64,
            ticks: Vec::with_capacity(built.publish_every as usize),
            work: vec![WhiskerSample::default(); n],
            frame: vec![WhiskerSample::default(); n],
            events: vec![0; n],
            flags: vec![0; n],
            order: (0..n).collect(),
            claims: Claims::new(lanes),
            pool: Pool::new(lanes)?,
            retired: Vec::with_capacity(2),
            max_rate: built.command_max_rate,
            range: built.command_range,
        })
    }

    /// Threads stepping the whiskers.
    pub fn lanes(&self) -> usize {
        self.pool.lanes()
    }

    /// Ticks left before the next publish tick (1..=publish_every).
    pub fn ticks_to_publish(&self) -> u64 {
        self.publish_every - self.tick % self.publish_every
    }

    /// Advances one physics step; returns true when the step ends on a publish tick (then
    /// [`Self::frame`] holds the new frame). No allocation.
    pub fn step(&mut self) -> bool {
        self.advance(1)
    }

    /// Advances `n` physics steps, but never past the next publish tick; returns true when the
    /// batch ends on a publish tick (then [`Self::frame`] holds the new frame). No allocation.
    pub fn advance(&mut self, n: u64) -> bool {
        let n = n.clamp(1, self.ticks_to_publish());
        // The drive at the batch's ticks and at the knots' ticks ahead of it, once for all.
        let ahead = self.tick + n + DriveGrid::AHEAD;
        self.scene
            .drive_grid
            .cover(&self.scene.drive, self.tick, ahead);
        if let Some(m) = &mut self.mirror {
            m.drive_grid.follow(&self.scene.drive_grid);
        }
        self.ticks.clear();
        for k in self.tick..self.tick + n {
            let (t0, t1) = (k as f64 * self.dt, (k + 1) as f64 * self.dt);
            let tick = Tick::after(self.ticks.last(), &self.scene, t0, t1);
            self.ticks.push(tick);
        }
        let n_sims = self.sims.len();
        if self.pool.lanes() > 1 {
            // Whiskers in contact first within each share (a stable partition, in place).
            let work = &self.work;
            let free = |i: usize| work[i].phase == crate::model::simulation::PhaseKind::Free;
            for k in 0..self.pool.lanes() {
                // Keys are unique, so the unstable sort gives the stable order, without scratch.
                self.order[self.claims.share(n_sims, k)].sort_unstable_by_key(|&i| (free(i), i));
            }
        }
        self.claims.reset(n_sims);
        // A batch that ends on a publish tick: each lane writes its whiskers' rows of the frame
        // (the caller would otherwise assemble all of them while the other lanes wait).
        let publishes = (self.tick + n) % self.publish_every == 0;
        let arrays = Lanes {
            sims: self.sims.as_mut_ptr(),
            work: self.work.as_mut_ptr(),
            frame: self.frame.as_mut_ptr(),
            events: self.events.as_mut_ptr(),
            flags: self.flags.as_mut_ptr(),
            order: self.order.as_ptr(),
            claims: &self.claims,
        };
        let (scene, mirror, ticks) = (&self.scene, self.mirror.as_ref(), &self.ticks[..]);
        self.pool.run(&|lane| {
            let a = &arrays;
            // SAFETY: `claims` and `order` outlive the run (see `Lanes`).
            let claims = unsafe { &*a.claims };
            while let Some(k) = claims.next(lane) {
                // SAFETY: `order` is a permutation of 0..n, and position k is claimed by this
                // lane only: index i is this lane's alone during the batch.
                let i = unsafe { *a.order.add(k) };
                let sim = unsafe { &mut *a.sims.add(i) };
                let sc = match (sim.setup().mirrored, mirror) {
                    (true, Some(m)) => m,
                    _ => scene,
                };
                // Work on locals and write the shared arrays once per batch: neighbouring
                // whiskers belong to other lanes, and per-tick writes would bounce cache lines.
                let mut out = WhiskerSample::default();
                let (mut ev, mut fl) = (0u32, 0u32);
                // Only the batch's last step fills a sample (the frame is made of those).
                let mut rest = ticks;
                while let Some(last) = rest.last() {
                    // The whole steps at once, then the step with a breakpoint alone.
                    let (done, f) = sim.whole_steps_quiet(sc, rest);
                    fl |= f;
                    rest = &rest[done..];
                    match rest {
                        // The last step was whole: its flags are in `fl`, its events none.
                        [] => sim.sample_after_quiet(sc, last.t1, &mut out),
                        [tick] => sim.step(sc, tick, &mut out),
                        [tick, ..] => {
                            let (e, f) = sim.step_quiet(sc, tick);
                            ev |= e;
                            fl |= f;
                            rest = &rest[1..];
                            continue;
                        }
                    }
                    ev |= out.events;
                    fl |= out.flags;
                    break;
                }
                // SAFETY: as above.
                unsafe {
                    *a.work.add(i) = out;
                    if publishes {
                        // The frame's row: the events and flags of every step since the last
                        // frame, the signals of the last step, in world coordinates.
                        let mut s = out;
                        s.events = std::mem::take(&mut *a.events.add(i)) | ev;
                        s.flags = std::mem::take(&mut *a.flags.add(i)) | fl;
                        if sim.setup().mirrored {
                            s.mirror();
                        }
                        *a.frame.add(i) = s;
                    } else {
                        *a.events.add(i) |= ev;
                        *a.flags.add(i) |= fl;
                    }
                }
            }
        });
        self.tick += n;
        publishes
    }

    /// Applies a command at the current tick boundary (before the next step). Pause, resume and
    /// step are the clock's business and do nothing here. No allocation.
    pub fn apply(&mut self, c: &Command) -> Result<(), Refusal> {
        let t = self.time();
        match *c {
            Command::Whisk {
                frequency_hz,
                amplitude_rad,
            } => self.change_drive(
                t,
                Setpoint::Whisk {
                    frequency_hz,
                    amplitude: amplitude_rad,
                },
            ),
            Command::Angle { angle_rad } => self.change_drive(t, Setpoint::Angle(angle_rad)),
            Command::Velocity { rate_rad_s } => {
                self.change_drive(t, Setpoint::Velocity(rate_rad_s))
            }
            Command::Twist {
                linear_m_s,
                angular_rad_s,
            } => {
                let old_drive = self.scene.drive.state(t);
                let old_base = self.scene.base;
                self.scene.base.set_twist(t, linear_m_s, angular_rad_s);
                if let Some(m) = &mut self.mirror {
                    m.base = self.scene.base.mirrored();
                }
                self.notify(t, old_drive, &old_base);
            }
            Command::Reset { whisker } => match whisker {
                Some(i) => match self.sims.get_mut(i as usize) {
                    Some(s) => s.reset(t),
                    None => return Err(Refusal::NoSuchWhisker),
                },
                None => {
                    for s in &mut self.sims {
                        s.reset(t);
                    }
                }
            },
            Command::Pause | Command::Resume | Command::Step { .. } => {}
        }
        Ok(())
    }

    fn change_drive(&mut self, t: f64, sp: Setpoint) {
        let old_drive = self.scene.drive.state(t);
        let old_base = self.scene.base;
        let (c, old) = self.scene.drive.commanded_at(t, self.max_rate, self.range);
        c.apply(t, sp);
        self.scene.drive_grid.clear();
        // A drive with heap data (a trajectory) is kept, not freed here (once: at most two).
        if let Some(old) = old.filter(|_| self.retired.len() < self.retired.capacity()) {
            self.retired.push(old);
        }
        if let Some(m) = &mut self.mirror {
            // A commanded drive holds no heap data: this clone does not allocate.
            let old = std::mem::replace(&mut m.drive, self.scene.drive.clone());
            m.drive_grid.clear();
            if self.retired.len() < self.retired.capacity() {
                self.retired.push(old);
            }
        }
        self.notify(t, old_drive, &old_base);
    }

    /// Tells every whisker that the scene changed at t; the drive state and base motion before
    /// the change are given (the mirrored scene is already updated).
    fn notify(
        &mut self,
        t: f64,
        old_drive: crate::model::drive::DriveState,
        old_base: &BaseMotion,
    ) {
        let old_mirror = old_base.mirrored();
        for sim in &mut self.sims {
            match (sim.setup().mirrored, &self.mirror) {
                (true, Some(m)) => sim.scene_changed(old_drive, &old_mirror, m, t),
                _ => sim.scene_changed(old_drive, old_base, &self.scene, t),
            }
        }
    }

    /// Limits for commands on this scene.
    pub fn validator(&self) -> Validator {
        Validator::new(
            self.sims.iter().map(|s| s.setup().name.clone()).collect(),
            self.max_rate,
            self.range,
        )
    }

    /// The last published frame, in whisker order.
    pub fn frame(&self) -> &[WhiskerSample] {
        &self.frame
    }

    /// Physics steps done.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Physics steps per second [Hz].
    pub fn physics_rate_hz(&self) -> u32 {
        self.physics_rate_hz
    }

    /// Physics steps per published frame.
    pub fn publish_every(&self) -> u64 {
        self.publish_every
    }

    /// Simulated time [s].
    pub fn time(&self) -> f64 {
        self.tick as f64 * self.dt
    }

    /// The whiskers.
    pub fn sims(&self) -> &[WhiskerSim] {
        &self.sims
    }

    /// Mutable access to the whiskers (diagnostics).
    pub fn sims_mut(&mut self) -> &mut [WhiskerSim] {
        &mut self.sims
    }

    /// The scene (world frame).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The quasi-static profile of whisker `i` at the current time, in the world [m]
    /// (allocates; for plots).
    pub fn profile(&self, i: usize) -> Vec<[f64; 2]> {
        let sim = &self.sims[i];
        match (sim.setup().mirrored, &self.mirror) {
            (true, Some(m)) => sim
                .profile(m, self.time())
                .into_iter()
                .map(|p| [p[0], -p[1]])
                .collect(),
            _ => sim.profile(&self.scene, self.time()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Scenario;
    use crate::scenario::{build, Origin};

    /// The drive table of the scene (and of its mirror) answers what the drive answers, through
    /// commands that replace the drive.
    #[test]
    fn the_drive_table_follows_every_drive_change() {
        let text = "[simulation]\nphysics_rate_hz = 20000\npublish_rate_hz = 1000\nmodes = 4\n\
                    [[whiskers]]\nname = \"R\"\nlength_mm = 28.5\nbase_radius_um = 36.5\n\
                    [[whiskers]]\nname = \"L\"\nlength_mm = 28.5\nbase_radius_um = 36.5\nside = \"left\"\n\
                    [whisking]\nkind = \"sinusoid\"\nfrequency_hz = 8.0\namplitude_deg = 30.0\n";
        let s = Scenario::from_toml(text, "test").unwrap();
        let origin = Origin {
            name: "test".into(),
            dir: ".".into(),
        };
        let b = build(&s, &origin).unwrap();
        let bank = Stepper::mode_bank(&b).unwrap();
        let mut st = Stepper::new(&b, bank);
        assert!(st.mirror.is_some(), "both sides: a mirrored scene");
        let check = |st: &Stepper, when: &str| {
            let mut answered = 0;
            for sc in std::iter::once(&st.scene).chain(st.mirror.as_ref()) {
                for k in st.tick..st.tick + 2 * DriveGrid::AHEAD {
                    let t = k as f64 * st.dt;
                    if let Some(d) = sc.drive_grid.get(t) {
                        assert_eq!(d, sc.drive.state(t), "{when}: tick {k}");
                        answered += 1;
                    }
                }
            }
            assert!(answered > 0, "{when}: the table is in use");
        };
        let commands = [
            Command::Whisk {
                frequency_hz: 5.0,
                amplitude_rad: 0.3,
            },
            Command::Angle { angle_rad: 0.2 },
            Command::Velocity { rate_rad_s: -1.0 },
            Command::Twist {
                linear_m_s: [0.01, 0.0],
                angular_rad_s: 0.1,
            },
        ];
        for c in &commands {
            for _ in 0..3 {
                st.advance(20);
            }
            check(&st, "before");
            st.apply(c).unwrap();
            st.advance(7);
            check(&st, &format!("after {c:?}"));
        }
    }
}
