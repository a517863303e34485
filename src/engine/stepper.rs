//! [`Stepper`]: advances every whisker of a scene by one physics step and assembles the
//! published frame (the events and flags of all steps since the previous frame, the signals of
//! the last). Deterministic: the same scenario gives the same frames bit for bit.

use std::sync::Arc;

use crate::model::modes::ModeError;
use crate::model::simulation::{ModeBank, Scene, Tick, WhiskerSample, WhiskerSim};
use crate::scenario::Built;

/// All whiskers of a scene through time.
pub struct Stepper {
    sims: Vec<WhiskerSim>,
    scene: Scene,
    tick: u64,
    dt: f64,
    publish_every: u64,
    work: Vec<WhiskerSample>,
    frame: Vec<WhiskerSample>,
    events: Vec<u32>,
    flags: Vec<u32>,
}

impl Stepper {
    /// Mode tables for the scenario's whiskers (the costly part of start-up).
    pub fn mode_bank(built: &Built) -> Result<Arc<ModeBank>, ModeError> {
        let tips: Vec<f64> = built.whiskers.iter().map(|w| w.whisker.s_tip()).collect();
        ModeBank::new(&tips, built.params.modes).map(Arc::new)
    }

    /// A stepper at t = 0 with every whisker at rest.
    pub fn new(built: &Built, bank: Arc<ModeBank>) -> Self {
        let n = built.whiskers.len();
        Self {
            sims: built
                .whiskers
                .iter()
                .map(|w| WhiskerSim::new(w.clone(), built.params, bank.clone()))
                .collect(),
            scene: built.scene.clone(),
            tick: 0,
            dt: built.params.dt,
            publish_every: built.publish_every as u64,
            work: vec![WhiskerSample::default(); n],
            frame: vec![WhiskerSample::default(); n],
            events: vec![0; n],
            flags: vec![0; n],
        }
    }

    /// Advances one physics step; returns true when the step ends on a publish tick (then
    /// [`Self::frame`] holds the new frame). No allocation.
    pub fn step(&mut self) -> bool {
        let (t0, t1) = (self.tick as f64 * self.dt, (self.tick + 1) as f64 * self.dt);
        let tick = Tick::new(&self.scene, t0, t1);
        for (i, sim) in self.sims.iter_mut().enumerate() {
            sim.step(&self.scene, &tick, &mut self.work[i]);
            self.events[i] |= self.work[i].events;
            self.flags[i] |= self.work[i].flags;
        }
        self.tick += 1;
        if self.tick % self.publish_every == 0 {
            for i in 0..self.frame.len() {
                self.frame[i] = self.work[i];
                self.frame[i].events = std::mem::take(&mut self.events[i]);
                self.frame[i].flags = std::mem::take(&mut self.flags[i]);
            }
            true
        } else {
            false
        }
    }

    /// The last published frame, in whisker order.
    pub fn frame(&self) -> &[WhiskerSample] {
        &self.frame
    }

    /// Physics steps done.
    pub fn tick(&self) -> u64 {
        self.tick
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

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
}
