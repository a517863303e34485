//! The contact's quasi-static track: its knots solved (or recalled) at the whisker's base
//! state, spaced on the step grid so that the cubic Hermite interpolant between two stays within
//! `statics_tolerance` (its error estimated from the predictor's miss), advanced knot by knot,
//! and the modal basis drifting with the contact point along it.

use super::*;

impl WhiskerSim {
    /// A knot solved at `t` from `warm` (at most [`statics::MAX_ITERATIONS`] Newton
    /// iterations) rather than continued along the track: a contact starting, a landing, a
    /// follow-up contact at an event.
    pub(super) fn solve_knot(
        &self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        spec_base: &ContactSpec,
        t: f64,
        warm: Unknowns,
    ) -> Result<Knot, StaticsError> {
        self.solve_knot_from(scene, obstacle, feature, spec_base, t, warm, false)
    }

    /// A knot continued along the track from a prediction (at most
    /// [`statics::CONTINUATION_ITERATIONS`] Newton iterations).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn continue_knot(
        &self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        spec_base: &ContactSpec,
        t: f64,
        warm: Unknowns,
    ) -> Result<Knot, StaticsError> {
        self.solve_knot_from(scene, obstacle, feature, spec_base, t, warm, true)
    }

    /// The knot at `t` on `feature` of `obstacle`: the equilibrium (recalled, or solved from
    /// `warm`) and its rates at the whisker's base state then, refused as the end of the branch
    /// when it is not finite, moves too fast for a quasi-static description, deflects too far,
    /// or puts the contact off a finite face.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn solve_knot_from(
        &self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        spec_base: &ContactSpec,
        t: f64,
        warm: Unknowns,
        continued: bool,
    ) -> Result<Knot, StaticsError> {
        let b = self.base_state(scene, t);
        let clamp = self.clamp_at(&b);
        let mut spec = *spec_base;
        spec.surface = self.surface_at(&scene.obstacles[obstacle], feature, t);
        let motion = self.motion_at(&b, obstacle, scene);
        let k = {
            let mut recall = self.recall.borrow_mut();
            let (sol, rates) = recall.solve_with_rates(&clamp, &spec, warm, continued, &motion)?;
            self.pack(t, clamp, spec, &sol, rates, &b)
        };
        // A knot must be usable for interpolation: finite, and with rates that a quasi-static
        // description can follow (a knot beyond that counts as the end of the branch).
        let bound = 10.0 / self.setup.whisker.k_s();
        if k.q.iter().chain(k.qd.iter()).any(|v| !v.is_finite())
            || k.rates.sigma.abs() > bound
            || k.qd[Q_M0].abs() > bound
            || k.sol.end.max_deflection > MAX_DEFLECTION_RAD
        {
            return Err(StaticsError::Singular {
                contact: spec,
                at: k.sol.x,
            });
        }
        // The contact point must lie on the surface element (faces are finite).
        if let Feature::Face(f) | Feature::TipFace(f) = feature {
            let (a, d, _, len) = scene.obstacles[obstacle].face(f, t);
            let rc = [k.q[Q_X] * self.l, k.q[Q_Y] * self.l];
            let lam = (rc[0] - a[0]) * d[0] + (rc[1] - a[1]) * d[1];
            let slack = 0.05 * len.min(self.l);
            if len.is_finite() && !(-slack..=len + slack).contains(&lam) {
                return Err(StaticsError::OffWhisker {
                    sigma: lam / len,
                    sigma_tip: 1.0,
                });
            }
        }
        Ok(k)
    }

    pub(super) fn pack(
        &self,
        t: f64,
        clamp: Clamp,
        spec: ContactSpec,
        sol: &Solution,
        rates: statics::Rates,
        b: &BaseState,
    ) -> Knot {
        let sigma = if spec.at == WhiskerPoint::Tip {
            clamp.sigma_tip
        } else {
            sol.x.sigma
        };
        let phi = sol.end.rest_angle;
        let c_int = 2.0 * clamp.curvature * sol.rest_cos.powi(3);
        let a = -(sol.end.y[2] - clamp.angle - phi);
        let ad = -(rates.end[2] - b.rate - c_int * rates.sigma);
        let mut q = [0.0; NQ];
        let mut qd = [0.0; NQ];
        q[Q_M0] = sol.x.m0;
        qd[Q_M0] = rates.m0;
        q[Q_SIGMA] = sigma;
        qd[Q_SIGMA] = rates.sigma;
        q[Q_FX] = sol.x.force[0];
        q[Q_FY] = sol.x.force[1];
        qd[Q_FX] = rates.force[0];
        qd[Q_FY] = rates.force[1];
        q[Q_X] = sol.end.y[0];
        q[Q_Y] = sol.end.y[1];
        qd[Q_X] = rates.end[0];
        qd[Q_Y] = rates.end[1];
        q[Q_A] = a;
        qd[Q_A] = ad;
        q[Q_N] = sol.normal;
        qd[Q_N] = rates.normal;
        Knot {
            t,
            clamp,
            spec,
            sol: KnotSolution::from(sol),
            rates,
            q,
            qd,
        }
    }

    pub(super) fn schedule_next_knot(&mut self, scene: &Scene) {
        self.f_valid = false;
        self.interp_cache.set(None);
        self.cubics = None;
        // Read in place (copying the contact state out and back costs more than a recalled
        // solve); what changes is written back after the search.
        let Phase::Contact(st) = &self.phase else {
            return;
        };
        let dt = self.params.dt;
        // The next knot lies `interval` steps ahead on the step grid (deterministic placement).
        let ta = st.a.t;
        let grid = floor_nonneg(ta / dt + 1e-9);
        let tol = self.params.statics_tolerance;
        let max = self.params.statics_interval.max(1);
        let mut interval = st.interval.clamp(1, max);
        let (tb, solved, e, miss_record) = loop {
            let tb = (grid + interval.max(1) as f64) * dt;
            // An event a hair before a grid point (a stroke reversal falls on the grid) would put
            // the next knot at the instant the new friction law starts, where its event function
            // is zero to rounding and may read as crossed: judge it a step on instead.
            let tb = if tb - ta <= FRICTION_INSTANT_S {
                tb + dt
            } else {
                tb
            };
            let h = tb - ta;
            // Predictor: the cubic through the previous knot and a where the path is smooth
            // there, else the tangent at a. Not across more than twice the previous interval
            // (extrapolation amplifies the knots' own errors as (h/h_p)³).
            let prev = st.prev.filter(|p| ta - p.t >= 0.5 * h);
            let (predicted, predicted_rate) = match &prev {
                Some(p) => extrapolate_cubic(p, &PastKnot::of(&st.a), tb),
                None => (
                    std::array::from_fn(|i| st.a.q[i] + st.a.qd[i] * h),
                    std::array::from_fn(|i| st.a.qd[i]),
                ),
            };
            // Newton starts from the prediction plus the last knot's miss carried over (the
            // miss is systematic, q⁗ changing slowly), unless that moves it by more than
            // 1e-3 (the relative miss that already suggests another branch); the control below
            // still reads the cubic's own miss.
            let scale = prev.map(|p| {
                let big = h + (ta - p.t);
                big * big * h * h
            });
            let start = match (scale, &st.last_miss) {
                (Some(scale), Some(m)) => {
                    let c = m.corrected(&predicted, scale);
                    let m_scale = st.a.q[Q_M0].abs().max(M0_SCALE_FLOOR);
                    if track_distance(&c, &predicted, m_scale) < 1e-3 {
                        c
                    } else {
                        predicted
                    }
                }
                _ => predicted,
            };
            let r = self.continue_knot(
                scene,
                st.obstacle,
                st.feature,
                &st.a.spec,
                tb,
                unknowns_of(&start),
            );
            let kb = match &r {
                Ok(kb) => kb,
                // Past the end of the branch (a fold, the tip): close in on it with shorter
                // intervals, so that the last knots before it are dense where its rates grow.
                Err(_) if interval > 1 => {
                    interval = (interval / 4).max(1);
                    continue;
                }
                Err(_) => break (tb, r, 0.0, None),
            };
            // Error of the predictor: relative to the base moment (κ_qs), absolute in ε.
            let m_scale = kb.q[Q_M0].abs().max(M0_SCALE_FLOOR);
            let miss = track_distance(&kb.q, &predicted, m_scale);
            // A knot far off the predictor may sit on another branch of solutions (Newton
            // jumped): retry closer before accepting it.
            if miss > 8e-3 && interval > 1 {
                interval = (interval / 4).max(1);
                continue;
            }
            // q⁗ of the path (relative to the moment scale; ε absolute), estimated from the
            // predictor's miss.
            let q4 = match &prev {
                // The cubic predictor misses the value by q⁗·H²h²/24 and the rate by
                // q⁗·H·h·(H + h)/12 (H = h + h_p); the rate's miss grows first where the path
                // stops being polynomial (approaching a fold).
                Some(p) => {
                    let big = h + (ta - p.t);
                    let rate_miss = track_distance(&kb.qd, &predicted_rate, m_scale);
                    (miss * 24.0 / (big * big * h * h))
                        .max(rate_miss * 12.0 / (big * h * (big + h)))
                }
                // Without history: from the interpolant's own third derivative (an estimate of
                // order h⁻¹ in q⁗, conservative for small h).
                None => {
                    let third = |i: usize| {
                        (6.0 * (st.a.qd[i] + kb.qd[i]) / (h * h)
                            - 12.0 * (kb.q[i] - st.a.q[i]) / (h * h * h))
                            .abs()
                    };
                    2.0 * (third(Q_M0) / m_scale).max(third(Q_SIGMA)) / h
                }
            };
            // The Hermite interpolant's largest error on [a, b], q⁗h⁴/384. (Its second
            // derivative, which forces the modes, errs by O(q⁗h²) but with zero mean over each
            // interval: the modes, far slower than 1/h, respond to it at the order of h⁴ too.)
            let e = q4 * h.powi(4) / 384.0 / tol;
            // Rejected above the tolerance (the interval shrinks and b is solved again).
            if e > 1.0 && interval > 1 {
                interval = shrink(interval, e);
                continue;
            }
            let miss_record = scale.map(|scale| PredictorMiss::of(&kb.q, &predicted, scale));
            break (tb, r, e, miss_record);
        };
        let Phase::Contact(st) = &mut self.phase else {
            return;
        };
        st.last_miss = miss_record;
        st.interval = interval;
        match solved {
            Ok(kb) => {
                // Step-size control: the error estimate grows as h²…h⁴; aim at 0.5·tol, at
                // most doubling per knot.
                st.interval = if e < 0.5 / 16.0 {
                    (interval * 2).min(max)
                } else if e > 1.0 {
                    shrink(interval, e)
                } else {
                    let grow = (0.5 / e).sqrt().sqrt();
                    (((interval as f64) * grow) as u32).clamp(1, max)
                };
                st.b = kb;
                st.pending = None;
                self.check_events(scene);
            }
            Err(failed) => {
                // Close in from the last good knot on where the branch ends.
                st.b = st.a;
                self.locate_failure(scene, tb, &failed);
            }
        }
    }

    /// Called when the dynamics reach knot b: apply a pending event or move on.
    #[inline(never)]
    pub(super) fn advance_track(&mut self, scene: &Scene) {
        self.f_valid = false;
        self.interp_cache.set(None);
        self.cubics = None;
        let Phase::Contact(st) = &mut self.phase else {
            return;
        };
        if let Some(e) = st.pending {
            let b = st.b;
            self.transition(scene, e, b);
            return;
        }
        if st.b.t > st.a.t {
            st.prev = Some(PastKnot::of(&st.a));
        }
        st.a = st.b;
        let t = st.a.t;
        self.maybe_drift(scene, t);
        self.schedule_next_knot(scene);
    }

    /// Moves the basis with the contact: when ε has drifted more than the drift tolerance from
    /// the basis' ε, to the table node nearest to it — through the drift ladder once the basis
    /// sits on a node (a contact starts, and events happen, at any ε).
    #[inline]
    pub(super) fn maybe_drift(&mut self, scene: &Scene, t: f64) {
        let cond = self.basis.condition;
        if cond == TipCondition::Free {
            return;
        }
        let Some(c) = self.step_cubics() else {
            return;
        };
        let eps = 1.0 - c.sigma.value(t);
        if (eps - self.basis.eps).abs() <= self.params.drift_tolerance {
            return;
        }
        self.drift(scene, cond, eps);
    }

    /// After a step whose end made the forcing stale (a knot there starts a new stretch of
    /// the track; an event changes the basis): the forcing at its end `t` on what it ended
    /// with, the numbers the next step would compute at its start — so that the next step can
    /// be whole. Only where the track has a stretch ahead of t (or the whisker is free).
    #[inline]
    pub(super) fn renew_forcing(&mut self, scene: &Scene, t: f64) {
        let ahead = match &self.phase {
            Phase::Free { .. } => true,
            Phase::Contact(st) => st.a.t <= t && st.b.t > t,
        };
        if !self.f_valid && ahead {
            self.forcing(scene, t, false);
            self.f_valid = true;
        }
    }

    /// [`Self::maybe_drift`] at the end of a step, at `t`. A drift invalidates the forcing
    /// at t (it is projected on the basis): it is computed again on the new basis, the numbers
    /// the next step would compute at its start, so that the next step can still be whole.
    #[inline]
    pub(super) fn maybe_drift_after_step(&mut self, scene: &Scene, t: f64) {
        let valid = self.f_valid;
        self.maybe_drift(scene, t);
        if valid && !self.f_valid {
            self.forcing(scene, t, false);
            self.f_valid = true;
        }
    }

    /// The node of `ladder` a drift to `eps` goes to: the nearest one, but for hysteresis — a
    /// neighbouring node must be closer than the current one by half the tolerance, or a
    /// contact resting near a midpoint between nodes would switch back and forth (each switch
    /// a truncated projection).
    #[inline(always)]
    pub(super) fn drift_target(&self, ladder: &DriftLadder, eps: f64) -> usize {
        let Some(k) = self.node else {
            return ladder.nearest(eps);
        };
        let target = ladder.nearest_from(k, eps);
        if target != k
            && (eps - ladder.eps(target)).abs() + 0.5 * self.params.drift_tolerance
                >= (eps - ladder.eps(k)).abs()
        {
            k
        } else {
            target
        }
    }

    /// Whether [`Self::drift`] to `eps` would change anything: move the basis, or flag ε
    /// outside the mode table. Within the hysteresis band past the tolerance it does not,
    /// and a run of whole steps goes on through it.
    #[inline(always)]
    pub(super) fn drift_changes(&self, cond: TipCondition, eps: f64) -> bool {
        let (lo, hi) = self.bank.pinned.range();
        let ladder = self.bank.ladder(cond);
        match self.node {
            Some(k) if (lo..=hi).contains(&eps) && ladder.modes() == self.basis.len() => {
                self.drift_target(ladder, eps) != k
            }
            _ => true,
        }
    }

    /// [`Self::maybe_drift`] past the tolerance: to the node nearest `eps`.
    #[inline(never)]
    pub(super) fn drift(&mut self, scene: &Scene, cond: TipCondition, eps: f64) {
        let (lo, hi) = self.bank.pinned.range();
        if !(lo..=hi).contains(&eps) {
            self.flags |= flag::OUTSIDE_TABLE;
        }
        // Borrowed from the bank's field (not through `self`): the state is written while it
        // is read.
        let ladder = self.bank.ladder(cond);
        let target = self.drift_target(ladder, eps);
        match self.node {
            _ if ladder.modes() != self.basis.len() => {
                self.change_basis(cond, eps, &QsJump::default());
            }
            Some(k) if k == target => {}
            Some(k) => {
                ladder.climb(k, target, &mut self.state, &mut self.scratch);
                copy_basis(ladder.basis(target), &mut self.basis);
                self.proj.copy_from(ladder.projections(target));
                let cache = &mut self.node_rows[usize::from(cond == TipCondition::Clamped)];
                let n = self.basis.len();
                match cache.get(target) {
                    Some(rows) => self.propagator.load(rows, n, self.params.dt),
                    None => {
                        let (k_s, zeta) =
                            (self.setup.whisker.k_s(), self.setup.whisker.damping_ratio());
                        self.propagator
                            .prepare(&self.basis, k_s, zeta, self.params.dt);
                        cache.keep(target, self.propagator.rows());
                    }
                }
                self.f_valid = false;
                self.node = Some(target);
                // A sliding contact drifts on in the same direction, a few steps later: the
                // next node's rows asked for from memory now (each whisker keeps its own, and
                // a large array's do not stay in the caches).
                let ahead = if target > k {
                    target + 1
                } else {
                    target.wrapping_sub(1)
                };
                if let Some(rows) = cache.get(ahead) {
                    prefetch(rows);
                }
            }
            None => {
                let eps_node = ladder.eps(target);
                self.change_basis(cond, eps_node, &QsJump::default());
                self.node = Some(target);
            }
        }
        let _ = scene;
    }
}
