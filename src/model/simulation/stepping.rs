//! Stepping one whisker: a physics step as a whole (the common case, taken in runs of one
//! kernel) or split at its breakpoints (contact checks, knots, drive kinks and located events),
//! the modal propagation over each piece and the forcing that drives it (eqs 42–45); and what a
//! command changes at a tick boundary (the drive's or the base's rate jumping, a reset).

use super::*;

impl WhiskerSim {
    /// Advances the whisker over `[t0, t1]` (one physics step) and writes the base signals at
    /// `t1` into `out`. No allocation.
    pub fn step(&mut self, scene: &Scene, tick: &Tick, out: &mut WhiskerSample) {
        self.advance(scene, tick);
        self.sample(scene, tick.t1, out);
    }

    /// The base signals now (after the last step, at its end `t` [s]) into `out`, as
    /// [`Self::step`] writes them after that step — but without the flags and events of the
    /// step itself when it was taken by [`Self::whole_steps_quiet`] (which returns those: the
    /// caller merges them). No allocation.
    pub fn sample_after_quiet(&mut self, scene: &Scene, t: f64, out: &mut WhiskerSample) {
        self.sample(scene, t, out);
    }

    /// [`Self::step`] without the sample, for the ticks between two published ones: returns
    /// the step's events and flags, as the sample would carry them.
    pub fn step_quiet(&mut self, scene: &Scene, tick: &Tick) -> (u32, u32) {
        self.advance(scene, tick);
        if self.second && matches!(self.phase, Phase::Contact(_)) {
            self.flags |= flag::SECOND_CONTACT;
        }
        let flags = self.flags;
        self.flags &= !flag::TRANSIENT;
        (self.events, flags)
    }

    /// [`Self::step_quiet`] through the leading `ticks` that are whole steps — no breakpoint
    /// due (no contact check, knot or drive kink), the common case — with what is the same
    /// for all of them read once. Returns how many ticks it advanced and their flags (such a
    /// step has no events); the caller takes the next tick with [`Self::step_quiet`]. Each
    /// step does the operations `step_quiet` would, in the same order: the same results, bit
    /// for bit. No allocation.
    pub fn whole_steps_quiet(&mut self, scene: &Scene, ticks: &[Tick]) -> (usize, u32) {
        if !self.started {
            return (0, 0);
        }
        // What `whole_step` checks, but the step's times: neither a whole step nor a drift
        // changes the phase or the next breakpoint.
        let (clear_until, drifts) = match &self.phase {
            Phase::Free { next_check, .. } => (*next_check, false),
            Phase::Contact(st) => (st.b.t, st.pending.is_none()),
        };
        let second = if self.second && matches!(self.phase, Phase::Contact(_)) {
            flag::SECOND_CONTACT
        } else {
            0
        };
        // The drive at each step's end is set below, before the step (it is the tick's).
        let turning_only = matches!(self.phase, Phase::Free { .. }) && scene.base.is_still();
        let dt = self.params.dt;
        let mut flags = 0;
        let mut done = 0;
        let whole = |tick: &Tick| tick.is_whole(dt) && clear_until > tick.t1;
        if turning_only && self.f_valid {
            // Free with the base at rest: the run's steps in one kernel, one θ̈ per step (what
            // the loop below does step by step; no drift, no second contact when free).
            let run = ticks.iter().take_while(|t| whole(t)).count();
            if let Some(last) = ticks[..run].last() {
                let mut accel = [0.0; 64];
                for chunk in ticks[..run].chunks(accel.len()) {
                    for (a, t) in accel.iter_mut().zip(chunk) {
                        *a = t.drive_end.accel;
                    }
                    self.propagator.step_turning_run(
                        &mut self.state,
                        &mut self.f0,
                        &mut self.f1,
                        &self.proj.rotation,
                        &accel[..chunk.len()],
                    );
                }
                self.base_cache.set(None);
                self.drive_end = (last.t1, last.drive_end);
                self.t_now = last.t1;
                flags = self.flags;
                self.flags &= !flag::TRANSIENT;
                done = run;
            }
        }
        if !turning_only && matches!(self.phase, Phase::Contact(_)) && scene.base.is_still() {
            done = self.contact_runs(scene, ticks, &whole, drifts, second, &mut flags);
        }
        for tick in &ticks[done..] {
            let t1 = tick.t1;
            if !(whole(tick) && self.f_valid) {
                break;
            }
            // As `advance`, but for what no whole step reads, set once after the run: the
            // drive at the step's start (a whole step evaluates at t1 only, and an earlier
            // step's start time never equals it) and the events (none).
            self.base_cache.set(None);
            self.drive_end = (t1, tick.drive_end);
            self.whole_step_body(scene, t1, turning_only);
            self.t_now = t1;
            if drifts {
                self.maybe_drift_after_step(scene, t1);
            }
            // As `step_quiet`.
            self.flags |= second;
            flags |= self.flags;
            self.flags &= !flag::TRANSIENT;
            done += 1;
        }
        if let Some(last) = ticks[..done].last() {
            self.events = 0;
            self.drive_start = (last.t0, last.drive_start);
        }
        (done, flags)
    }

    /// [`Self::whole_steps_quiet`] in contact with the base at rest: the leading whole steps
    /// whose forcing the fused contact kernel takes, in runs of one kernel each, a run ending
    /// at the step after which the basis drifts (the drift is taken there, as after a single
    /// step). Per step the same accelerations as `forcing_accels` and the same drift check as
    /// `maybe_drift`, from the same cubics. Returns how many ticks it advanced.
    pub(super) fn contact_runs(
        &mut self,
        scene: &Scene,
        ticks: &[Tick],
        whole: &impl Fn(&Tick) -> bool,
        drifts: bool,
        second: u32,
        flags: &mut u32,
    ) -> usize {
        // The stretch of the track, its tip condition and the tolerances hold for the whole
        // call (a run ends at a drift, which moves the basis only, or where `whole` fails).
        let Some(c) = self.step_cubics().copied() else {
            return 0;
        };
        let cond = self.basis.condition;
        let clamped = cond == TipCondition::Clamped;
        let tol = self.params.drift_tolerance;
        let drift_here = drifts && cond != TipCondition::Free;
        let mut done = 0;
        loop {
            if !self.f_valid {
                return done;
            }
            let [m1_d, m1_a] = self.proj.m1;
            let eps_basis = self.basis.eps;
            let (mut k, mut drift_after) = (0, false);
            for tick in ticks[done..].iter().take(CONTACT_RUN) {
                if !whole(tick) {
                    break;
                }
                let t1 = tick.t1;
                let dd_m0 = c.m0.second(t1);
                let ar = if clamped { c.a.second(t1) } else { 0.0 };
                let ddd = (dd_m0 - ar * m1_a) / m1_d;
                if !(ddd != 0.0 || ar != 0.0) {
                    // Not the fused kernel's case: left to the step-by-step loop.
                    break;
                }
                self.run_accel[k] = [tick.drive_end.accel, ddd, ar];
                k += 1;
                let eps = 1.0 - c.sigma.value(t1);
                if drift_here && (eps - eps_basis).abs() > tol && self.drift_changes(cond, eps) {
                    drift_after = true;
                    break;
                }
            }
            let Some(last) = ticks[done..done + k].last() else {
                return done;
            };
            let p = &self.proj;
            self.propagator.step_contact_run(
                &mut self.state,
                &mut self.f0,
                &mut self.f1,
                [&p.rotation, &p.disp, &p.slope],
                &self.run_accel[..k],
            );
            self.base_cache.set(None);
            self.drive_end = (last.t1, last.drive_end);
            self.t_now = last.t1;
            if drift_after {
                self.maybe_drift_after_step(scene, last.t1);
            }
            self.flags |= second;
            *flags |= self.flags;
            self.flags &= !flag::TRANSIENT;
            done += k;
            if !(drift_after || k == CONTACT_RUN) {
                return done;
            }
        }
    }

    pub(super) fn advance(&mut self, scene: &Scene, tick: &Tick) {
        let (t0, t1) = (tick.t0, tick.t1);
        self.events = 0;
        // The scene is fixed within a step, not across steps (commands may change it).
        self.base_cache.set(None);
        self.drive_end = (t1, tick.drive_end);
        self.drive_start = (t0, tick.drive_start);
        if !self.started {
            self.start(scene, t0);
        }
        if !(tick.smooth && self.whole_step(scene, t0, t1)) {
            self.advance_by_breakpoints(scene, t0, t1);
            self.renew_forcing(scene, t1);
        }
        self.t_now = t1;
        if let Phase::Contact(st) = &self.phase {
            if st.pending.is_none() {
                self.maybe_drift_after_step(scene, t1);
            }
        }
    }

    /// The first step: the drive and the base's twist start at t = 0 from rest, a velocity
    /// jump of the base frame.
    #[cold]
    #[inline(never)]
    pub(super) fn start(&mut self, scene: &Scene, t0: f64) {
        self.started = true;
        let b = self.base_state(scene, t0);
        let (s, c) = b.angle.sin_cos();
        let v_perp = (-s * b.velocity[0] + c * b.velocity[1]) / self.l;
        for i in 0..self.basis.len() {
            self.state.qd[i] -= b.rate * self.proj.rotation[i] + v_perp * self.proj.translation[i];
        }
    }

    /// [`Self::advance`] through the step's breakpoints (kinks, contacts, knots).
    #[inline(never)]
    pub(super) fn advance_by_breakpoints(&mut self, scene: &Scene, t0: f64, t1: f64) {
        let mut t = t0;
        for _ in 0..MAX_BREAKPOINTS_PER_STEP {
            if t >= t1 {
                return;
            }
            let (tb, action) = self.next_breakpoint(scene, t, t1);
            self.advance_modal(scene, t, tb);
            t = tb;
            match action {
                Action::None => {}
                Action::Kink(dr) => self.apply_kink(scene, t, dr),
                Action::Contact(o, touch) => self.begin_contact(scene, t, o, touch),
                Action::Knot => self.advance_track(scene),
            }
        }
        if t < t1 {
            // Events that keep re-firing at one instant: a contact the model cannot follow.
            // Reported and released (it stays free until it moves on), and the step completed.
            self.fail_with(scene, t, Problem::EventLoop);
            self.advance_modal(scene, t, t1);
        }
    }

    /// The common step, taken whole: no contact check due (free) or no knot (in contact)
    /// before `t1` — a knot at `t1` itself is reached at the step's end — a whole physics step
    /// (the caller checks that no drive kink lies inside it). Returns false (and does nothing)
    /// otherwise. The same operations as the general path, without its breakpoint search.
    #[inline]
    pub(super) fn whole_step(&mut self, scene: &Scene, t0: f64, t1: f64) -> bool {
        let (clear, knot_at_end) = match &self.phase {
            Phase::Free { next_check, .. } => (*next_check > t1, false),
            Phase::Contact(st) => (st.b.t > t1, st.b.t == t1),
        };
        if !(clear || knot_at_end)
            || !self.f_valid
            || (t1 - t0 - self.params.dt).abs() > 1e-9 * self.params.dt
        {
            return false;
        }
        let turning_only = matches!(self.phase, Phase::Free { .. })
            && scene.base.is_still()
            && t1 == self.drive_end.0;
        self.whole_step_body(scene, t1, turning_only);
        if knot_at_end {
            // As the general path at its knot breakpoint, then at the step's end.
            self.advance_track(scene);
            self.renew_forcing(scene, t1);
        }
        true
    }

    /// [`Self::whole_step`] once its conditions hold; `turning_only`: free, with the base at
    /// rest and the step's end drive at hand.
    #[inline(always)]
    pub(super) fn whole_step_body(&mut self, scene: &Scene, t1: f64, turning_only: bool) {
        std::mem::swap(&mut self.f0, &mut self.f1);
        if turning_only {
            // In air with the base at rest: the forcing is the turning frame's alone (what
            // `forcing` computes then), fused into the step.
            let theta_dd = self.drive_end.1.accel;
            self.propagator.step_turning(
                &mut self.state,
                &self.f0,
                &mut self.f1,
                &self.proj.rotation,
                theta_dd,
            );
        } else {
            let (a_perp, accel) = self.forcing_accels(scene, t1);
            if a_perp == 0.0 && (accel[1] != 0.0 || accel[2] != 0.0) {
                // A base at rest in contact: the forcing fused into the step (what `forcing`
                // computes then).
                let p = &self.proj;
                self.propagator.step_contact(
                    &mut self.state,
                    &self.f0,
                    &mut self.f1,
                    [&p.rotation, &p.disp, &p.slope],
                    accel,
                );
            } else {
                self.forcing_from(a_perp, accel, false);
                self.propagator.step(&mut self.state, &self.f0, &self.f1);
            }
        }
    }

    pub(super) fn next_breakpoint(&mut self, scene: &Scene, t: f64, t1: f64) -> (f64, Action) {
        // Drive rate jumps.
        let mut best = (t1, Action::None);
        scene.drive.kinks(t, t1, |tk, dr| {
            // A kink exactly at t1 belongs to this step (the next one looks after t1 only).
            if tk > t && (tk < best.0 || (tk == best.0 && matches!(best.1, Action::None))) {
                best = (tk, Action::Kink(dr));
            }
        });
        match self.phase {
            Phase::Free { .. } => {
                if let Some((tc, o, touch)) = self.detect_contact(scene, t, best.0) {
                    if tc < best.0 || matches!(best.1, Action::None) {
                        best = (tc, Action::Contact(o, touch));
                    }
                }
            }
            Phase::Contact(st) => {
                if st.b.t <= best.0 && (st.b.t < best.0 || matches!(best.1, Action::None)) {
                    best = (st.b.t.max(t), Action::Knot);
                }
            }
        }
        best
    }

    /// Advances the modal state from `ta` to `tb` within one step, with forcing linear in time.
    pub(super) fn advance_modal(&mut self, scene: &Scene, ta: f64, tb: f64) {
        let h = tb - ta;
        if h <= 0.0 {
            return;
        }
        if self.f_valid {
            std::mem::swap(&mut self.f0, &mut self.f1);
        } else {
            self.forcing(scene, ta, true);
        }
        self.forcing(scene, tb, false);
        self.f_valid = true;
        let n = self.basis.len();
        // A whole step (t1 − t0 differs from dt by rounding: ~1e-16·t, which outgrows 1e-12·dt
        // after a fraction of a second) uses the precomputed propagator.
        if (h - self.params.dt).abs() <= 1e-9 * self.params.dt {
            self.propagator.step(&mut self.state, &self.f0, &self.f1);
        } else {
            let (k_s, zeta) = (self.setup.whisker.k_s(), self.setup.whisker.damping_ratio());
            let avx = self.propagator.avx();
            // Eight modes' coefficients at a time (their series four at a time).
            for start in (0..n).step_by(8) {
                let m = (n - start).min(8);
                let mut omega = [0.0; 8];
                for (w, kappa) in omega.iter_mut().zip(&self.basis.kappa[start..start + m]) {
                    *w = kappa / k_s;
                }
                let mut coeffs = [StepCoeffs::default(); 8];
                StepCoeffs::new_many(&omega[..m], zeta, h, &mut coeffs[..m], avx);
                for (j, c) in coeffs[..m].iter().enumerate() {
                    let i = start + j;
                    (self.state.q[i], self.state.qd[i]) =
                        c.apply(self.state.q[i], self.state.qd[i], self.f0[i], self.f1[i]);
                }
            }
        }
    }

    /// The accelerations that force the modes at t: of the base perpendicular to the whisker
    /// (reduced, per s²), the base's turning θ̈ [rad/s²], and in contact the contact's
    /// quasi-static displacement and slope (reduced, per s²).
    #[inline(always)]
    pub(super) fn forcing_accels(&mut self, scene: &Scene, t: f64) -> (f64, [f64; 3]) {
        let at_rest = scene.base.is_still();
        let (a_perp, theta_dd) = if at_rest && t == self.drive_end.0 {
            // A base at rest, at the step's end: the drive's acceleration alone (what the
            // base state would give), without composing the base state.
            (0.0, self.drive_end.1.accel)
        } else if at_rest && t == self.drive_start.0 {
            // The same at the step's start (the step after a knot or an event).
            (0.0, self.drive_start.1.accel)
        } else {
            let b = self.base_state(scene, t);
            let a_perp = if b.accel == [0.0, 0.0] {
                0.0
            } else {
                let (s, c) = b.angle.sin_cos();
                (-s * b.accel[0] + c * b.accel[1]) / self.l
            };
            (a_perp, b.angular_accel)
        };
        let (mut ddd, mut add) = (0.0, 0.0);
        let clamped = self.basis.condition == TipCondition::Clamped;
        let [m1_d, m1_a] = self.proj.m1;
        if let Some(c) = self.step_cubics() {
            // Only the two accelerations are needed here (not the whole interpolant); the
            // same cubics whether or not the step is sampled.
            let dd_m0 = c.m0.second(t);
            let ar = if clamped { c.a.second(t) } else { 0.0 };
            ddd = (dd_m0 - ar * m1_a) / m1_d;
            add = ar;
        }
        (a_perp, [theta_dd, ddd, add])
    }

    /// Modal forcing `f_i(t) = −∫s²(a_frame + Ü_qs)V_i` into f0 (`start`) or f1.
    pub(super) fn forcing(&mut self, scene: &Scene, t: f64, start: bool) {
        let (a_perp, accel) = self.forcing_accels(scene, t);
        self.forcing_from(a_perp, accel, start);
    }

    /// [`Self::forcing`] from its accelerations (as [`Self::forcing_accels`] gives them).
    pub(super) fn forcing_from(
        &mut self,
        a_perp: f64,
        [theta_dd, ddd, add]: [f64; 3],
        start: bool,
    ) {
        let n = self.basis.len();
        let p = &self.proj;
        let out = if start { &mut self.f0 } else { &mut self.f1 };
        if a_perp == 0.0 && ddd == 0.0 && add == 0.0 {
            // In air with the base at rest (the common case): the turning frame only.
            for (o, ro) in out[..n].iter_mut().zip(&p.rotation[..n]) {
                *o = -(theta_dd * ro);
            }
            return;
        }
        let (ro, di, sl) = (&p.rotation[..n], &p.disp[..n], &p.slope[..n]);
        let out = &mut out[..n];
        if a_perp == 0.0 {
            // A base at rest in contact: no translation term.
            for i in 0..n {
                out[i] = -(theta_dd * ro[i] + ddd * di[i] + add * sl[i]);
            }
            return;
        }
        let tr = &p.translation[..n];
        for i in 0..n {
            out[i] = -(a_perp * tr[i] + theta_dd * ro[i] + ddd * di[i] + add * sl[i]);
        }
    }

    /// A jump `dr` of the drive rate at t: the frame's impulse, and in contact the jump of the
    /// quasi-static velocity (the track restarts at t).
    #[inline(never)]
    pub(super) fn apply_kink(&mut self, scene: &Scene, t: f64, dr: f64) {
        self.apply_base_jump(scene, t, dr, 0.0);
    }

    /// The scene changed at the step boundary `t` (a command: a new drive, setpoint or twist;
    /// `old` is the scene before). The angle and the pose are continuous; a jump of the base's
    /// turning rate or velocity is an impulse in the base frame, applied here exactly as the
    /// drive's own kinks are. No allocation.
    pub fn scene_changed(
        &mut self,
        old_drive: DriveState,
        old_base: &BaseMotion,
        new: &Scene,
        t: f64,
    ) {
        self.base_cache.set(None);
        self.drive_end = (f64::NAN, DriveState::default());
        self.drive_start = (f64::NAN, DriveState::default());
        self.f_valid = false;
        if let Phase::Free {
            last_clear, ignore, ..
        } = self.phase
        {
            // Speeds changed: the safe interval of the contact search is stale.
            self.phase = Phase::Free {
                next_check: t,
                last_clear,
                ignore,
            };
        }
        if !self.started {
            // Not started yet: the start applies the velocity of the new scene from rest.
            return;
        }
        let b0 = self.base_from(old_base, old_drive, t);
        let b1 = self.base_state(new, t);
        self.base_cache.set(None);
        let (s, c) = b1.angle.sin_cos();
        let dv = [
            b1.velocity[0] - b0.velocity[0],
            b1.velocity[1] - b0.velocity[1],
        ];
        let dv_perp = (-s * dv[0] + c * dv[1]) / self.l;
        let dr = b1.rate - b0.rate;
        // In contact the track restarts at t even without a jump across the whisker: a change
        // along it (or of the drive's acceleration) changes the quasi-static rates too.
        if dr != 0.0 || dv_perp != 0.0 || matches!(self.phase, Phase::Contact(_)) {
            self.apply_base_jump(new, t, dr, dv_perp);
        }
    }

    /// Returns the whisker to rest (undeflected, no vibration, free) at the step boundary `t`;
    /// a whisker that is then inside an obstacle lands on it at the next step.
    pub fn reset(&mut self, t: f64) {
        self.base_cache.set(None);
        self.interp_cache.set(None);
        self.cubics = None;
        self.f_valid = false;
        self.phase = Phase::Free {
            next_check: t,
            last_clear: t,
            ignore: None,
        };
        self.released = None;
        self.recall.get_mut().clear();
        self.second = false;
        self.node = None;
        self.friction_switches = (f64::NAN, 0);
        self.set_free_basis();
        for i in 0..self.state.q.len() {
            self.state.q[i] = 0.0;
            self.state.qd[i] = 0.0;
        }
    }

    /// A jump of the base's turning rate `dr` [rad/s] and of its normal velocity `dv_perp`
    /// [reduced: L/s] at t: the frame's impulse on the modes, and in contact the jump of the
    /// quasi-static velocity (the track restarts at t).
    pub(super) fn apply_base_jump(&mut self, scene: &Scene, t: f64, dr: f64, dv_perp: f64) {
        self.f_valid = false;
        self.interp_cache.set(None);
        self.cubics = None;
        for i in 0..self.basis.len() {
            self.state.qd[i] -= dr * self.proj.rotation[i] + dv_perp * self.proj.translation[i];
        }
        if let Phase::Contact(st) = self.phase {
            // Old quasi-static velocity just before t (interpolated on the old rates), new one
            // from a fresh solve after the jump.
            let ip_before = hermite(&st.a, &st.b, t);
            let (_, ud_before) = self.qs_profiles(&ip_before.v, &ip_before.d);
            let feature = st.feature;
            match self.solve_knot(
                scene,
                st.obstacle,
                feature,
                &st.a.spec,
                t,
                unknowns_of(&ip_before.v),
            ) {
                Ok(k) => {
                    let (_, ud_after) = self.knot_qs(&k);
                    let jump = QsJump {
                        du: QsProfile::default(),
                        dv: ud_before.combine(1.0, &ud_after, -1.0),
                    };
                    let mut ns = st;
                    ns.a = k;
                    ns.g_b = None;
                    ns.prev = None;
                    ns.last_miss = None;
                    ns.pending = None;
                    ns.det_sign = k.sol.jac_det.signum();
                    self.phase = Phase::Contact(ns);
                    self.add_velocity_jump(&jump);
                    self.schedule_next_knot(scene);
                }
                Err(e) => self.fail(scene, t, e),
            }
        }
    }

    pub(super) fn add_velocity_jump(&mut self, jump: &QsJump) {
        let n = self.basis.len();
        let bref = self.basis_ref();
        let mut buf = [0.0; crate::model::modes::MAX_MODES];
        project_profile(bref, &jump.dv, &mut buf[..n]);
        for i in 0..n {
            self.state.qd[i] += buf[i];
        }
    }
}
