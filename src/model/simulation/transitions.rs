//! Phase transitions at located events: the follow-up contact (carried over under load, or
//! solved afresh as a jump), the friction law changing at a fold, release and failure.

use super::*;

impl WhiskerSim {
    /// The same contact goes on from knot `nk` under another friction law: its track restarts
    /// there (no basis change, no history for the knot spacing).
    fn restart_track(&mut self, scene: &Scene, st: ContactState, nk: Knot) {
        self.phase = Phase::Contact(ContactState {
            a: nk,
            b: nk,
            prev: None,
            last_miss: None,
            pending: None,
            det_sign: nk.sol.jac_det.signum(),
            g_b: None,
            ..st
        });
        self.schedule_next_knot(scene);
    }

    /// Continues the contact on `feature` with knot `nk` after an event at which the
    /// quasi-static field was `(u_old, ud_old)`: basis change carrying (u, u̇), then the swap
    /// of the quasi-static field (its jump excites the modes).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn switch_contact(
        &mut self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        nk: Knot,
        u_old: QsProfile,
        ud_old: QsProfile,
        ev: u32,
    ) {
        self.phase = Phase::Contact(ContactState {
            obstacle,
            feature,
            a: nk,
            b: nk,
            pending: None,
            det_sign: nk.sol.jac_det.signum(),
            interval: 4,
            prev: None,
            last_miss: None,
            g_b: None,
        });
        let eps = 1.0 - nk.q[Q_SIGMA];
        let jump = QsJump {
            du: u_old,
            dv: ud_old,
        };
        self.change_basis(feature.condition(), eps, &jump);
        let (u_new, ud_new) = self.knot_qs(&nk);
        self.add_jump_on_current(&QsJump {
            du: u_new.scaled(-1.0),
            dv: ud_new.scaled(-1.0),
        });
        self.events |= ev;
        self.schedule_next_knot(scene);
    }

    /// At a fold of a stuck contact's branch, the contact slipping (a stick-slip event: the
    /// equilibrium jumps). It slips the way its tangential force resists, T = −dir·μN. The
    /// sliding equilibrium is reached by a homotopy in the friction coefficient: with μ' = |T|/N
    /// the stuck state is itself a sliding one (its force on that cone's edge), and μ' is
    /// raised to μ, each solve warm from the last. Accepted if it presses, slips the way it
    /// assumes and goes on past a fixed look-ahead. If the sliding branch ends before μ' reaches
    /// μ, friction has no quasi-static answer (a jam, MODEL.md §8): the contact goes on
    /// frictionless, and the second value is true (the caller flags it).
    pub(super) fn slip_through_fold(
        &self,
        scene: &Scene,
        st: &ContactState,
        k: &Knot,
    ) -> Option<(Knot, bool)> {
        if !matches!(k.spec.friction, Friction::Stick { .. }) {
            return None;
        }
        let (n, tangential) = (k.sol.normal, k.sol.tangential);
        if n <= 0.0 || tangential == 0.0 {
            return None;
        }
        let dir = -tangential.signum();
        let mu0 = (tangential.abs() / n).min(k.spec.mu);
        let admissible = |nk: &Knot, dir: f64| {
            let in_range = k.spec.at == WhiskerPoint::Tip
                || nk.sol.x.sigma <= self.sigma_tip + statics::TIP_SLACK;
            nk.sol.normal > 0.0
                && (nk.spec.mu == 0.0 || nk.rates.slip * dir >= 0.0)
                && in_range
                && self.goes_on(scene, st.obstacle, st.feature, nk)
        };
        let solve_at = |f: f64, x: Unknowns| {
            let spec = ContactSpec {
                mu: mu0 + (k.spec.mu - mu0) * f,
                friction: Friction::Slide { dir },
                ..k.spec
            };
            self.continue_knot(scene, st.obstacle, st.feature, &spec, k.t, x)
        };
        // μ' from mu0 to μ in SLIP_HOMOTOPY_STEPS equal steps, halved (three times in all at
        // most) where a solve fails or lands across a fold (det J changes sign).
        if let Ok(mut nk) = solve_at(0.0, k.sol.x) {
            let sign = nk.sol.jac_det.signum();
            let full = 1.0 / SLIP_HOMOTOPY_STEPS as f64;
            let (mut done, mut step, mut halvings) = (0.0f64, full, 0);
            let reached = loop {
                if done >= 1.0 {
                    break true;
                }
                let next = (done + step).min(1.0);
                match solve_at(next, nk.sol.x) {
                    Ok(n2) if n2.sol.jac_det.signum() == sign => {
                        nk = n2;
                        done = next;
                        step = full;
                    }
                    _ if halvings < 3 => {
                        step *= 0.5;
                        halvings += 1;
                    }
                    _ => break false,
                }
            };
            if reached {
                return admissible(&nk, dir).then_some((nk, false));
            }
        }
        let spec = ContactSpec {
            mu: 0.0,
            friction: Friction::Slide { dir: 1.0 },
            ..k.spec
        };
        let nk = self
            .solve_knot(scene, st.obstacle, st.feature, &spec, k.t, k.sol.x)
            .ok()?;
        admissible(&nk, 1.0).then_some((nk, true))
    }

    /// At a fold of a sliding contact's branch, the contact sticking instead. A tip sliding on
    /// a face, for one, meets a singular Jacobian where the friction-leaned force turns along
    /// the whisker (axially rigid, it does not deflect under it), without the equilibrium
    /// ending: the force then lies inside the friction cone, and the tip holds by sticking.
    /// The stuck contact at the fold's instant, if it still holds a fixed look-ahead later
    /// (pressing, with its force inside the cone); `None` if the branch really ends.
    pub(super) fn stick_through_fold(
        &self,
        scene: &Scene,
        st: &ContactState,
        k: &Knot,
    ) -> Option<Knot> {
        if k.spec.mu == 0.0 || !matches!(k.spec.friction, Friction::Slide { .. }) {
            return None;
        }
        let spec = ContactSpec {
            friction: stick_anchor(k),
            ..k.spec
        };
        let nk = self
            .continue_knot(scene, st.obstacle, st.feature, &spec, k.t, k.sol.x)
            .ok()?;
        let k1 = self.look_ahead(scene, st.obstacle, st.feature, &nk).ok()?;
        let holds = k1.sol.normal > 0.0
            && k1.sol.tangential.abs() < spec.mu * k1.sol.normal
            && k1.sol.jac_det.signum() == nk.sol.jac_det.signum();
        holds.then_some(nk)
    }

    /// The contact of knot `k` sliding (either way) so that it still slips the way its friction
    /// assumes, presses, and has not crossed a fold (det J keeps its sign) a fixed look-ahead
    /// later.
    pub(super) fn consistent_slide(
        &self,
        scene: &Scene,
        st: &ContactState,
        k: &Knot,
    ) -> Option<Knot> {
        // The reverse of the direction it slid last first (friction resists sliding: a stuck
        // contact last slid against its tangential force).
        let first = match k.spec.friction {
            Friction::Slide { dir } => -dir,
            Friction::Stick { .. } => k.sol.tangential.signum(),
        };
        [first, -first].into_iter().find_map(|dir| {
            let spec = ContactSpec {
                friction: Friction::Slide { dir },
                ..k.spec
            };
            let nk = self
                .continue_knot(scene, st.obstacle, st.feature, &spec, k.t, k.sol.x)
                .ok()?;
            let k1 = self.look_ahead(scene, st.obstacle, st.feature, &nk).ok()?;
            let holds = nk.sol.normal > 0.0
                && k1.sol.normal > 0.0
                && k1.rates.slip * dir > 0.0
                && k1.sol.jac_det.signum() == nk.sol.jac_det.signum();
            holds.then_some(nk)
        })
    }

    /// Counts a friction transition at `t`; whether it is the third at this one instant (the
    /// law flipping back to the one that just failed).
    pub(super) fn friction_chatters(&mut self, t: f64) -> bool {
        let (at, n) = self.friction_switches;
        let n = if (t - at).abs() <= FRICTION_INSTANT_S {
            n.saturating_add(1)
        } else {
            1
        };
        self.friction_switches = (t, n);
        n >= 3
    }

    /// The contact of knot `k` made frictionless, continued from `k` by lowering μ to zero in
    /// steps (a quarter of μ at first, halved where a solve fails, down to 1/64).
    pub(super) fn frictionless_from(
        &self,
        scene: &Scene,
        st: &ContactState,
        k: &Knot,
    ) -> Option<Knot> {
        let mu = k.spec.mu;
        let dir = match k.spec.friction {
            Friction::Slide { dir } => dir,
            Friction::Stick { .. } => -k.sol.tangential.signum(),
        };
        let friction = Friction::Slide {
            dir: if dir.is_finite() { dir } else { 1.0 },
        };
        let (mut done, mut step, mut x) = (0.0f64, 0.25, k.sol.x);
        let mut last = None;
        while done < 1.0 {
            let next = (done + step).min(1.0);
            let spec = ContactSpec {
                mu: mu * (1.0 - next),
                friction,
                ..k.spec
            };
            match self.continue_knot(scene, st.obstacle, st.feature, &spec, k.t, x) {
                Ok(nk) => {
                    x = nk.sol.x;
                    done = next;
                    last = Some(nk);
                }
                _ if step > 1.0 / 64.0 => step *= 0.5,
                _ => return None,
            }
        }
        // The last solve was at μ = 0.
        last.filter(|nk| nk.sol.normal > 0.0 && self.goes_on(scene, st.obstacle, st.feature, nk))
    }

    /// Whether the tip contact `k` still presses into its surface a fixed look-ahead later,
    /// pointing into it (not lying back along it).
    pub(super) fn tip_holds(
        &self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        k: &Knot,
    ) -> bool {
        self.look_ahead(scene, obstacle, feature, k)
            .is_ok_and(|k1| k1.sol.normal > 0.0 && !landing::tip_past_flat(&k1.spec, &k1.sol.end.y))
    }

    /// Whether the contact `k` on a corner, just carried over from face `f` ending there, turns
    /// the whisker's straight part beyond the corner into that face (read a fixed look-ahead
    /// later, as a new contact reads its slip direction).
    pub(super) fn tip_turns_into(
        &self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        k: &Knot,
        f: usize,
    ) -> bool {
        // No solution there either: the corner does not hold the whisker.
        let Ok(k1) = self.look_ahead(scene, obstacle, feature, k) else {
            return true;
        };
        let (_, _, n, _) = scene.obstacles[obstacle].face(f, k1.t);
        let psi = k1.sol.end.y[2];
        psi.cos() * n[0] + psi.sin() * n[1] < 0.0
    }

    /// A loaded contact that moves onto another surface element of its obstacle (off a face's
    /// end onto its corner, off a corner onto a face, the tip coming to lie along a face): at
    /// the event the equilibrium it had is, to the event's location tolerance, one of the new
    /// element's, with the force leaned the same way. The new contact goes on from it, sliding
    /// the way its own motion goes, or sticking where it is if neither way is consistent.
    /// `None` if no solution of the new contact continues the old one's base moment (the
    /// caller then solves the contact afresh, as a jump).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn carry_over(
        &self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        spec: &ContactSpec,
        t: f64,
        from: &Knot,
        warm: Unknowns,
    ) -> Option<Knot> {
        let x = &from.sol.x;
        let scale = x.m0.abs() + x.force[0].hypot(x.force[1]);
        let near = |k: &Knot| (k.sol.x.m0 - x.m0).abs() <= CARRY_OVER_TOL * scale;
        if spec.mu == 0.0 {
            let s = ContactSpec {
                friction: Friction::Slide { dir: 1.0 },
                ..*spec
            };
            return self
                .continue_knot(scene, obstacle, feature, &s, t, warm)
                .ok()
                .filter(near);
        }
        if matches!(from.spec.friction, Friction::Stick { .. }) {
            // Stuck, it stays stuck where it is if its force stays inside the cone.
            let s = ContactSpec {
                friction: stick_here(spec, from),
                ..*spec
            };
            if let Ok(k) = self.continue_knot(scene, obstacle, feature, &s, t, warm) {
                if near(&k) && k.sol.tangential.abs() <= s.mu * k.sol.normal {
                    return Some(k);
                }
            }
        }
        let mut inconsistent = None;
        for dir in [1.0, -1.0] {
            let s = ContactSpec {
                friction: Friction::Slide { dir },
                ..*spec
            };
            if let Ok(k) = self.continue_knot(scene, obstacle, feature, &s, t, warm) {
                if near(&k) {
                    if k.rates.slip * dir >= 0.0 {
                        return Some(k);
                    }
                    inconsistent = Some(k);
                }
            }
        }
        let k = inconsistent?;
        let s = ContactSpec {
            friction: stick_anchor(&k),
            ..*spec
        };
        self.continue_knot(scene, obstacle, feature, &s, t, k.sol.x)
            .ok()
            .filter(near)
    }

    /// Applies the transition flagged by event function `e` at knot `k`.
    #[inline(never)]
    pub(super) fn transition(&mut self, scene: &Scene, e: usize, k: Knot) {
        self.f_valid = false;
        self.interp_cache.set(None);
        self.cubics = None;
        let Phase::Contact(st) = self.phase else {
            return;
        };
        let o = &scene.obstacles[st.obstacle];
        let t = k.t;
        let (u_old, mut ud_old) = self.knot_qs(&k);
        if e == EV_FOLD || e == EV_QUASI_STATIC {
            // At a fold the quasi-static rates diverge; the whisker leaves it with the velocity
            // it had on the branch a fixed lead before it (not at the last knot, which would
            // make the release depend on where the knots fell).
            // Only within the current stretch of the track (after a, whose contact and friction
            // law hold there), and on the branch it followed.
            let tl = t - FOLD_LEAD_STEPS * self.params.dt;
            let lead = if tl > st.a.t {
                let warm = unknowns_of(&hermite(&st.a, &k, tl).v);
                self.solve_knot(scene, st.obstacle, st.feature, &st.a.spec, tl, warm)
                    .ok()
                    .filter(|l| l.sol.jac_det.signum() == st.det_sign)
            } else {
                None
            };
            ud_old = self.knot_qs(lead.as_ref().unwrap_or(&st.a)).1;
        }
        if e == EV_FOLD {
            if let Some(nk) = self.stick_through_fold(scene, &st, &k) {
                // Not the end of the equilibrium: the friction law changes (as EV_FRICTION).
                // The shape goes on, its rates do not: the modes take the difference, so that
                // U̇ stays continuous (with the velocity read before the singular point).
                let (_, ud_new) = self.knot_qs(&nk);
                self.add_velocity_jump(&QsJump {
                    du: QsProfile::default(),
                    dv: ud_old.combine(1.0, &ud_new, -1.0),
                });
                self.restart_track(scene, st, nk);
                return;
            }
        }
        // Candidate follow-ups, tried in order; None = free.
        let mut candidates: [Option<(Feature, WhiskerPoint)>; 2] = [None, None];
        let mut ev = event::DETACH;
        let chatter = e == EV_FRICTION && self.friction_chatters(t);
        match (e, st.feature) {
            (EV_FRICTION, _) if chatter => {
                // The friction law has flipped back and forth at this instant: neither sticking
                // nor the sliding it came from is consistent here. Sliding either way, if one
                // holds; else friction has no quasi-static answer (a jam) and the contact goes
                // on frictionless until its next transition.
                if let Some(nk) = self.consistent_slide(scene, &st, &k) {
                    self.restart_track(scene, st, nk);
                    return;
                }
                match self.frictionless_from(scene, &st, &k) {
                    Some(nk) => {
                        self.flags |= flag::FRICTION_JAM;
                        self.restart_track(scene, st, nk);
                    }
                    None => {
                        // No quasi-static answer at all: the whisker is let through until clear
                        // (landing would find the equilibrium that just failed).
                        self.fail_with(scene, t, Problem::FrictionChatter);
                        self.released = None;
                        if let Phase::Free { ignore, .. } = &mut self.phase {
                            *ignore = Some(st.obstacle);
                        }
                    }
                }
                return;
            }
            (EV_FRICTION, _) => {
                // Friction state change: same contact, new friction law, no basis change.
                let mut spec = k.spec;
                spec.friction = match k.spec.friction {
                    Friction::Slide { .. } => stick_anchor(&k),
                    Friction::Stick { .. } => Friction::Slide {
                        dir: -k.sol.tangential.signum(),
                    },
                };
                match self.solve_knot(scene, st.obstacle, st.feature, &spec, t, k.sol.x) {
                    Ok(nk) => self.restart_track(scene, st, nk),
                    // A friction change as the force vanishes is a detachment.
                    Err(_)
                        if k.sol.normal
                            <= 1e-9
                                * (k.sol.x.force[0].hypot(k.sol.x.force[1])
                                    + k.sol.x.m0.abs()
                                    + 1e-12) =>
                    {
                        self.release(scene, t, &u_old, &ud_old, event::DETACH);
                    }
                    Err(err) => self.fail(scene, t, err),
                }
                return;
            }
            (EV_NORMAL, _) => {}
            (EV_TIP, Feature::Vertex(v)) => {
                ev = event::SLIP_OFF;
                let nf = o.faces();
                candidates = [
                    Some((Feature::TipFace((v + nf - 1) % nf), WhiskerPoint::Tip)),
                    Some((Feature::TipFace(v), WhiskerPoint::Tip)),
                ];
            }
            (EV_TIP, Feature::Circle) => {
                ev = event::SLIP_OFF;
                candidates[0] = Some((Feature::TipCircle, WhiskerPoint::Tip));
            }
            (EV_TIP, Feature::Face(f)) => {
                ev = event::ROLL;
                candidates[0] = Some((Feature::TipFace(f), WhiskerPoint::Tip));
            }
            (EV_SLIDE_PREV, Feature::Vertex(v)) => {
                ev = event::SLIDE;
                let nf = o.faces();
                candidates[0] = Some((Feature::Face((v + nf - 1) % nf), WhiskerPoint::Interior));
            }
            (EV_SLIDE_NEXT, Feature::Vertex(v)) => {
                ev = event::SLIDE;
                candidates[0] = Some((Feature::Face(v), WhiskerPoint::Interior));
            }
            (EV_FACE_START, Feature::Face(f)) => {
                ev = event::ROLL;
                candidates[0] = Some((Feature::Vertex(f), WhiskerPoint::Interior));
            }
            (EV_FACE_END, Feature::Face(f)) => {
                ev = event::ROLL;
                candidates[0] =
                    Some((Feature::Vertex((f + 1) % o.faces()), WhiskerPoint::Interior));
            }
            (EV_FACE_START | EV_FACE_END, Feature::TipFace(_)) => {
                ev = event::SLIP_OFF;
            }
            (EV_FLATTEN, Feature::TipFace(f)) => {
                ev = event::SLIDE;
                candidates[0] = Some((Feature::Face(f), WhiskerPoint::Interior));
            }
            (EV_FLATTEN, Feature::TipCircle) => {
                ev = event::SLIDE;
                candidates[0] = Some((Feature::Circle, WhiskerPoint::Interior));
            }
            (EV_FOLD | EV_QUASI_STATIC, _) => {
                ev = event::SNAP;
                if let Some((nk, jammed)) = self.slip_through_fold(scene, &st, &k) {
                    if jammed {
                        self.flags |= flag::FRICTION_JAM;
                    }
                    self.switch_contact(scene, st.obstacle, st.feature, nk, u_old, ud_old, ev);
                    return;
                }
                // A tangent contact whose branch ends as its point reaches the tip: the branch
                // meets the tip-on-surface one there, and the whisker rolls onto its tip (as at
                // EV_TIP, which a branch ending tangent to σ_tip does not cross).
                if self.sigma_tip - k.sol.x.sigma < TIP_FOLD_TOL {
                    candidates[0] = match st.feature {
                        Feature::Face(f) => Some((Feature::TipFace(f), WhiskerPoint::Tip)),
                        Feature::Circle => Some((Feature::TipCircle, WhiskerPoint::Tip)),
                        _ => None,
                    };
                    if candidates[0].is_some() {
                        ev = event::ROLL;
                    }
                }
            }
            _ => {}
        }
        for cand in candidates.into_iter().flatten() {
            let (feature, at) = cand;
            let mut spec = k.spec;
            spec.at = at;
            spec.surface = self.surface_at(o, feature, t);
            if matches!(
                (feature, spec.surface),
                (Feature::Face(_), Surface::Line { .. })
                    | (Feature::Circle, Surface::Circle { .. })
            ) {
                spec.orient = orient_along(&spec.surface, &k.sol.end.y);
            }
            if let Feature::Vertex(_) = feature {
                // Which side of the whisker the obstacle is on at the new vertex.
                let inside = o.interior_point(t);
                let psi = k.sol.end.y[2];
                let rel = [
                    inside[0] / self.l - k.sol.end.y[0],
                    inside[1] / self.l - k.sol.end.y[1],
                ];
                spec.side = if -psi.sin() * rel[0] + psi.cos() * rel[1] >= 0.0 {
                    1.0
                } else {
                    -1.0
                };
            }
            spec.mu = o.friction;
            let warm = Unknowns {
                sigma: if at == WhiskerPoint::Tip {
                    self.sigma_tip
                } else {
                    k.sol.x.sigma.min(self.sigma_tip - 1e-9)
                },
                ..k.sol.x
            };
            let carried = self.carry_over(scene, st.obstacle, feature, &spec, t, &k, warm);
            let solved = carried.map_or_else(
                || self.solve_new_contact(scene, st.obstacle, feature, &spec, t, warm),
                Ok,
            );
            // Off a face's end onto its corner with the straight tip part lying back over the
            // face (it points along +d at the face's start, −d at its end), the corner holds
            // the whisker only if that part turns away from the face; else it snaps off the
            // edge (the paper's detachment at the far edge). A tip part overhanging past the
            // corner bends over the edge, outside the (convex) obstacle: rolling, as at Fig 3's
            // first corner.
            let left_face = match (e, st.feature) {
                (EV_FACE_START, Feature::Face(f)) if k.spec.orient > 0.0 => Some(f),
                (EV_FACE_END, Feature::Face(f)) if k.spec.orient < 0.0 => Some(f),
                _ => None,
            };
            // Rolled onto the tip where a tangent contact's branch ended, the tip must press
            // into the surface: if it lies back along it at once, that is the branch that
            // ended, and the whisker snaps off its tip instead.
            let rolled = matches!(e, EV_FOLD | EV_QUASI_STATIC) && at == WhiskerPoint::Tip;
            let solved = solved.and_then(|nk| {
                if rolled && !self.tip_holds(scene, st.obstacle, feature, &nk) {
                    Err(StaticsError::Singular {
                        contact: nk.spec,
                        at: nk.sol.x,
                    })
                } else {
                    Ok(nk)
                }
            });
            let solved = solved.and_then(|nk| match left_face {
                Some(f) if self.tip_turns_into(scene, st.obstacle, feature, &nk, f) => {
                    Err(StaticsError::Singular {
                        contact: nk.spec,
                        at: nk.sol.x,
                    })
                }
                _ => Ok(nk),
            });
            if let Ok(nk) = solved {
                if nk.spec.mu == 0.0 && spec.mu > 0.0 {
                    self.flags |= flag::FRICTION_JAM;
                }
                if nk.sol.normal > 0.0
                    && (at == WhiskerPoint::Tip
                        || nk.sol.x.sigma <= self.sigma_tip + statics::TIP_SLACK)
                {
                    self.switch_contact(scene, st.obstacle, feature, nk, u_old, ud_old, ev);
                    return;
                }
            }
        }
        // Free.
        if ev == event::ROLL || ev == event::SLIDE {
            ev = event::SNAP;
        }
        self.release(scene, t, &u_old, &ud_old, ev);
    }

    pub(super) fn release(
        &mut self,
        scene: &Scene,
        t: f64,
        u_old: &QsProfile,
        ud_old: &QsProfile,
        ev: u32,
    ) {
        // After a detachment the whisker leaves the surface with zero force: it touches it at
        // this instant without penetrating, so that obstacle waits until it is cleared.
        let ignore = match (&self.phase, ev) {
            (Phase::Contact(st), event::DETACH) => Some(st.obstacle),
            _ => None,
        };
        self.released = match &self.phase {
            Phase::Contact(st) => Some((
                st.obstacle,
                unknowns_of(&hermite(&st.a, &st.b, t).v),
                st.b.sol.end.y[2],
            )),
            Phase::Free { .. } => None,
        };
        self.phase = Phase::Free {
            next_check: t,
            last_clear: t,
            ignore,
        };
        self.second = false;
        self.change_basis(
            TipCondition::Free,
            1.0 - self.sigma_tip,
            &QsJump {
                du: *u_old,
                dv: *ud_old,
            },
        );
        self.events |= ev;
        // If the rest shape now penetrates something, contact is found at once (the search
        // starts at t).
        let _ = scene;
    }

    pub(super) fn fail(&mut self, scene: &Scene, t: f64, e: StaticsError) {
        self.fail_with(scene, t, Problem::Solve(e));
    }

    /// Reports `problem`, flags the sample and releases the whisker (a failed first solve: it
    /// stays free, and does not retry before it moves on).
    pub(super) fn fail_with(&mut self, scene: &Scene, t: f64, problem: Problem) {
        if self.diagnostics.len() < self.diagnostics.capacity() {
            self.diagnostics.push(Diagnostic { t, error: problem });
        }
        self.flags |= flag::SOLVE_FAILED;
        let (u, ud) = match &self.phase {
            Phase::Contact(st) => {
                let ip = hermite(&st.a, &st.b, t);
                (self.qs_profiles(&ip.v, &ip.d).0, self.knot_qs(&st.a).1)
            }
            Phase::Free { .. } => (QsProfile::default(), QsProfile::default()),
        };
        if matches!(self.phase, Phase::Contact(_)) {
            self.release(scene, t, &u, &ud, event::SNAP);
        } else {
            // A failed first solve: stay free, but do not retry before the whisker moves on.
            self.phase = Phase::Free {
                next_check: t + self.params.dt,
                last_clear: t,
                ignore: None,
            };
        }
    }
}
