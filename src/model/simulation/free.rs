//! The free phase: the whisker in air, checked against the obstacles it may touch (its
//! deflected shape against each, at intervals its speed allows), the first contact located and
//! started.

use super::*;

impl WhiskerSim {
    /// Contact detection over (t, t_end]: scheduled checks with a safe interval, bisection for
    /// the instant of first contact.
    pub(super) fn detect_contact(
        &mut self,
        scene: &Scene,
        t: f64,
        t_end: f64,
    ) -> Option<(f64, usize, Touch)> {
        let Phase::Free {
            mut next_check,
            mut last_clear,
            mut ignore,
        } = self.phase
        else {
            return None;
        };
        let reach = self.setup.whisker.params().length_m;
        let max_rate = scene.drive.max_rate() + scene.base.angular.abs();
        let mut found = None;
        while next_check <= t_end {
            let tc = next_check.max(t);
            let b = self.base_state(scene, tc);
            // The rest shape is placed only for obstacles other than walls (whose distance
            // needs no placed points), once.
            let mut placed = false;
            let mut dmin = f64::INFINITY;
            let (mut hit, mut hit_gap) = (None, 0.0);
            for (i, o) in scene.obstacles.iter().enumerate() {
                if !o.visible_at(self.setup.plane_height_m) {
                    continue;
                }
                let coarse = o.coarse_distance(b.position, reach, tc);
                if coarse > 0.0 {
                    dmin = dmin.min(coarse);
                    continue;
                }
                let d = match self.rest.wall_distance(b.position, b.angle, o, tc) {
                    Some(d) => d,
                    None => {
                        if !placed {
                            self.rest.placed(b.position, b.angle, &mut self.world);
                            placed = true;
                        }
                        Probe {
                            obstacle: o,
                            world: &self.world,
                            rest: &self.rest,
                            t: tc,
                        }
                        .distance()
                    }
                };
                if ignore == Some(i) {
                    if d > 0.0 {
                        ignore = None;
                    } else {
                        // Still touching the surface it left: look again very soon.
                        dmin = dmin.min(0.0);
                        continue;
                    }
                }
                // `distance` is negative exactly when the whisker penetrates (for every shape).
                if d < 0.0 {
                    hit = Some(i);
                    hit_gap = d;
                    break;
                }
                dmin = dmin.min(d);
            }
            if let Some(i) = hit {
                // Penetrating already at the last clear time (right after a release): the whisker
                // lands on the obstacle; find where by rotating back to first touch.
                let d_clear = (last_clear < tc).then(|| self.gap_at(scene, i, last_clear, true));
                if let Some(d_clear) = d_clear.filter(|&d| d >= 0.0) {
                    let (t_hit, touch) =
                        self.locate_contact(scene, i, (last_clear, d_clear), (tc, hit_gap));
                    found = Some((t_hit, i, touch));
                } else {
                    found = Some((tc, i, Touch::Landing));
                }
                break;
            }
            last_clear = tc;
            // Largest speed of any whisker point, plus the fastest obstacle.
            let obstacle_speed = scene
                .obstacles
                .iter()
                .map(|o| o.velocity[0].hypot(o.velocity[1]))
                .fold(0.0, f64::max);
            let vmax = scene
                .base
                .max_speed(self.setup.base_offset_m[0].hypot(self.setup.base_offset_m[1]) + reach)
                + max_rate * reach
                + obstacle_speed;
            let safe = if vmax > 0.0 && dmin.is_finite() {
                dmin / vmax
            } else {
                f64::INFINITY
            };
            // Never step past the safe time, but recheck at most once per step: a penetration
            // found at the next check is located back in time by bisection, and no whisker
            // point moves more than a few tens of µm in a step.
            next_check = tc + safe.max(self.params.dt);
            if !next_check.is_finite() {
                next_check = f64::INFINITY;
                break;
            }
        }
        self.phase = Phase::Free {
            next_check,
            last_clear,
            ignore,
        };
        found
    }

    /// `f` of the probe of obstacle `i` against the rest shape placed at time `t`.
    pub(super) fn probe_at<R>(
        &mut self,
        scene: &Scene,
        i: usize,
        t: f64,
        f: impl FnOnce(&Probe) -> R,
    ) -> R {
        let b = self.base_state(scene, t);
        self.rest.placed(b.position, b.angle, &mut self.world);
        f(&Probe {
            obstacle: &scene.obstacles[i],
            world: &self.world,
            rest: &self.rest,
            t,
        })
    }

    /// [`Probe::distance`] of obstacle `i` from the rest shape placed at time `t` (negative
    /// exactly when the whisker penetrates it); with `signed` false only its sign (±1).
    pub(super) fn gap_at(&mut self, scene: &Scene, i: usize, t: f64, signed: bool) -> f64 {
        self.probe_at(scene, i, t, |probe| match signed {
            true => probe.distance(),
            false if probe.penetrates() => -1.0,
            false => 1.0,
        })
    }

    /// The first touch of obstacle `i` between `lo` (clear, gap ≥ 0) and `hi` (penetrating,
    /// gap < 0), each with its gap, to [`CONTACT_TIME_TOL_S`]: the time just past it and the
    /// feature touched. For a wall or a circle the gap is a signed distance, continuous in time:
    /// regula falsi (Anderson–Björck, as for the events); for a polygon, whose gap is only a
    /// sign inside, bisection.
    pub(super) fn locate_contact(
        &mut self,
        scene: &Scene,
        i: usize,
        lo: (f64, f64),
        hi: (f64, f64),
    ) -> (f64, Touch) {
        let signed = !matches!(scene.obstacles[i].shape, Shape::Polygon { .. });
        let mut bracket = match signed {
            true => Bracket::new(lo, hi),
            false => Bracket::of_signs(lo.0, hi.0),
        };
        for _ in 0..80 {
            let Some(tm) = bracket.next(time_tol(CONTACT_TIME_TOL_S, bracket.hi)) else {
                break;
            };
            let g = self.gap_at(scene, i, tm, signed);
            bracket.update(tm, g);
        }
        let touch = self.probe_at(scene, i, bracket.lo, |p| p.touch());
        (bracket.hi, touch)
    }

    #[inline(never)]
    pub(super) fn begin_contact(&mut self, scene: &Scene, t: f64, obstacle: usize, touch: Touch) {
        if touch == Touch::Landing {
            self.land(scene, t, obstacle);
            return;
        }
        let o = &scene.obstacles[obstacle];
        let (feature, arc) = match touch {
            Touch::Landing => unreachable!("handled above"),
            Touch::Vertex { vertex, arc } => (Feature::Vertex(vertex), arc),
            Touch::Face { face, arc } => (Feature::Face(face), arc),
            Touch::TipOnFace { face } => (Feature::TipFace(face), f64::NAN),
            Touch::Circle { arc } => (Feature::Circle, arc),
            Touch::TipOnCircle => (Feature::TipCircle, f64::NAN),
        };
        let b = self.base_state(scene, t);
        let clamp = self.clamp_at(&b);
        let sigma0 = if arc.is_nan() {
            self.sigma_tip
        } else {
            (arc / self.l).min(self.sigma_tip)
        };
        let spec = self.contact_template(o, feature, t, &clamp, sigma0);
        let warm = Unknowns {
            m0: 0.0,
            force: [0.0, 0.0],
            sigma: sigma0,
        };
        match self.solve_new_contact(scene, obstacle, feature, &spec, t, warm) {
            Ok(k) => {
                if k.spec.mu == 0.0 && spec.mu > 0.0 {
                    self.flags |= flag::FRICTION_JAM;
                }
                self.start_contact(scene, obstacle, feature, k)
            }
            Err(e) => self.fail(scene, t, e),
        }
    }

    /// The contact specification (side, orientation) of `feature` for the whisker at `clamp`,
    /// touching at σ₀.
    pub(super) fn contact_template(
        &self,
        o: &Obstacle,
        feature: Feature,
        t: f64,
        clamp: &Clamp,
        sigma0: f64,
    ) -> ContactSpec {
        let surface = self.surface_at(o, feature, t);
        let shot = statics::shooting::Shot {
            base: clamp.base,
            angle: clamp.angle,
            curvature: clamp.curvature,
            m0: 0.0,
            force: [0.0, 0.0],
            sigma_end: sigma0,
        };
        let rest_end =
            statics::shooting::integrate_profile(&shot, statics::RUNTIME_STEPS, |_, _| {});
        let psi = rest_end[2];
        let nc = [-psi.sin(), psi.cos()];
        let inside = o.interior_point(t);
        let rel = [
            inside[0] / self.l - rest_end[0],
            inside[1] / self.l - rest_end[1],
        ];
        let side = if rel[0] * nc[0] + rel[1] * nc[1] >= 0.0 {
            1.0
        } else {
            -1.0
        };
        let at = match feature {
            Feature::TipFace(_) | Feature::TipCircle => WhiskerPoint::Tip,
            _ => WhiskerPoint::Interior,
        };
        ContactSpec {
            surface,
            at,
            mu: o.friction,
            friction: Friction::Slide { dir: 1.0 },
            side,
            orient: orient_along(&surface, &rest_end),
        }
    }

    /// Enters the contact phase with knot `k`: basis change and the quasi-static field's jump
    /// (the field before is that of a free whisker, zero).
    pub(super) fn start_contact(
        &mut self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        k: Knot,
    ) {
        let st = ContactState {
            obstacle,
            feature,
            a: k,
            b: k,
            pending: None,
            det_sign: k.sol.jac_det.signum(),
            interval: 4,
            prev: None,
            last_miss: None,
            g_b: None,
        };
        self.phase = Phase::Contact(st);
        let eps = 1.0 - k.q[Q_SIGMA];
        self.change_basis(feature.condition(), eps, &QsJump::default());
        let (u, ud) = self.knot_qs(&k);
        self.add_jump_on_current(&QsJump {
            du: u.scaled(-1.0),
            dv: ud.scaled(-1.0),
        });
        self.events |= event::CONTACT;
        self.schedule_next_knot(scene);
    }

    /// Solves a contact that starts at t: frictionless first, because the direction in which
    /// the whisker slides over the surface follows from the kinematics, then with friction
    /// leaning against it (or sticking if it does not slide).
    pub(super) fn solve_new_contact(
        &self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        template: &ContactSpec,
        t: f64,
        warm: Unknowns,
    ) -> Result<Knot, StaticsError> {
        let mut spec = *template;
        let mu = spec.mu;
        spec.mu = 0.0;
        spec.friction = Friction::Slide { dir: 1.0 };
        let k0 = self.solve_knot(scene, obstacle, feature, &spec, t, warm)?;
        if mu == 0.0 {
            return Ok(k0);
        }
        spec.mu = mu;
        spec.friction = slide_or_stick(&k0, mu);
        if matches!(spec.friction, Friction::Stick { .. }) {
            // A contact starts with (nearly) zero force, where sticking is singular (an
            // inextensible whisker cannot hold a point by bending alone) and the first-order slip
            // may vanish (a whisker turning about its base keeps its distance to a point it
            // touches): it starts sliding in the direction of the second-order motion, read a
            // couple of steps ahead (a fixed look-ahead, so that the choice does not depend on
            // the knot spacing); the friction events take over from there.
            let ahead = t + START_LOOKAHEAD_STEPS * self.params.dt;
            let mut probe = spec;
            probe.mu = 0.0;
            probe.friction = Friction::Slide { dir: 1.0 };
            let dir = match self.solve_knot(scene, obstacle, feature, &probe, ahead, k0.sol.x) {
                Ok(k1) if k1.sol.slip != k0.sol.slip => (k1.sol.slip - k0.sol.slip).signum(),
                _ => 1.0,
            };
            spec.friction = Friction::Slide { dir };
        }
        let kf = match self.solve_knot(scene, obstacle, feature, &spec, t, k0.sol.x) {
            Ok(k) => k,
            Err(e) => {
                // Friction changes the solution, and with it the direction of slip: the
                // frictionless direction need not be the frictional one. The other direction is
                // taken if it is consistent (the contact then slips that way); if neither is,
                // the contact sticks where it is (the frictionless solution holds it with no
                // tangential force; the friction events take over from there).
                let Friction::Slide { dir } = spec.friction else {
                    return Err(e);
                };
                let mut other = spec;
                other.friction = Friction::Slide { dir: -dir };
                match self.solve_knot(scene, obstacle, feature, &other, t, k0.sol.x) {
                    Ok(k) if k.rates.slip * -dir >= 0.0 => k,
                    _ => {
                        let mut stick = spec;
                        stick.friction = stick_anchor_for(&k0, &spec);
                        self.solve_knot(scene, obstacle, feature, &stick, t, k0.sol.x)
                            .map_err(|_| e)?
                    }
                }
            }
        };
        // At (nearly) zero force: within one step's change of it. At a first touch the force
        // is zero only up to where detection placed the touch, the integrator's error
        // (1e-7–1e-6 reduced), which an absolute threshold would make decide the jam.
        let at_zero = kf.sol.normal.abs() < kf.rates.normal.abs() * self.params.dt;
        if kf.rates.normal < 0.0 && k0.rates.normal > 0.0 && at_zero {
            // Frictional jam: the contact presses without friction, but with friction leaning
            // against its slip the force would have to pull. The quasi-static model has no
            // answer (the contact slips to first order, so it cannot stick either); it goes on
            // frictionless and the caller flags it.
            return Ok(k0);
        }
        Ok(kf)
    }

    /// Adds the projection of a quasi-static jump on the current basis to the modal state.
    pub(super) fn add_jump_on_current(&mut self, jump: &QsJump) {
        let n = self.basis.len();
        let bref = self.basis_ref();
        let mut bu = [0.0; crate::model::modes::MAX_MODES];
        let mut bv = [0.0; crate::model::modes::MAX_MODES];
        project_jump(bref, jump, &mut bu[..n], &mut bv[..n]);
        for i in 0..n {
            self.state.q[i] += bu[i];
            self.state.qd[i] += bv[i];
        }
    }
}
