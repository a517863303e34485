//! Landing after a snap or slip-off: a released whisker whose rest shape penetrates the
//! obstacle finds the equilibrium on it closest to the one it left, or continues one from where
//! the obstacle just touches its rest shape.

use super::*;

/// Solves a homotopy from the touching surface may take per friction direction, each a
/// continuation from the last (at most `statics::CONTINUATION_ITERATIONS` Newton iterations). A
/// successful one takes 6 to ~30 (steps of 1/16 of the move growing to 1/4, halved where Newton
/// fails, bisected to where a tip comes to lie flat); one that creeps toward the end of its
/// branch would otherwise take hundreds, ~1 ms each time the landing repeats.
const MAX_HOMOTOPY_SOLVES: usize = 32;

/// Failed solves (each halving the step) after which a homotopy is taken to creep toward the end
/// of its branch, short of the surface's true place. Over 10 s of the default scene and 2 s of
/// the 54-whisker wall scene, the 1201 homotopies that arrived had at most 5; the 459 that did
/// not had 13 or more (one success, one failure, the step halving, until the solve cap).
const MAX_HOMOTOPY_FAILURES: usize = 8;

/// Precision (fraction of the move) to which a homotopy locates a tip coming to lie along the
/// surface before it goes on as a tangent contact.
const FLATTEN_STEP: f64 = 1.0 / 64.0;

/// Whether the tip of an equilibrium on `spec`, with end state `y` (x, y, ψ, m), has turned
/// past lying along its surface (its tangent points out of the obstacle: the `EV_FLATTEN`
/// function of the track is negative).
pub(super) fn tip_past_flat(spec: &ContactSpec, y: &[f64; 4]) -> bool {
    let tc = [y[2].cos(), y[2].sin()];
    let g = match spec.surface {
        statics::Surface::Line { n, .. } => -(tc[0] * n[0] + tc[1] * n[1]),
        statics::Surface::Circle { c, .. } => {
            let r = [y[0] - c[0], y[1] - c[1]];
            -(tc[0] * r[0] + tc[1] * r[1])
        }
        statics::Surface::Point { .. } => return false,
    };
    g < 0.0
}

/// Whether the point at `lam` along a face of length `l` lies on it (a wall's face has no
/// ends).
fn on_face(lam: f64, l: f64) -> bool {
    l.is_infinite() || (0.0..=l).contains(&lam)
}

/// The features of an obstacle a landing may be on, in the order they are tried: per vertex of
/// a polygon the tip on the face from it, the corner, and the whisker tangent to that face; a
/// wall's tip-on-face and tangent contacts; a circle's tip-on-pole and along-the-pole contacts.
fn landing_features(shape: &Shape) -> impl Iterator<Item = Feature> + Clone {
    let (vertices, single): (usize, &'static [Feature]) = match shape {
        Shape::Polygon { vertices } => (vertices.len(), &[]),
        Shape::Wall { .. } => (0, &[Feature::TipFace(0), Feature::Face(0)]),
        Shape::Circle { .. } => (0, &[Feature::TipCircle, Feature::Circle]),
    };
    (0..vertices)
        .flat_map(|i| [Feature::TipFace(i), Feature::Vertex(i), Feature::Face(i)])
        .chain(single.iter().copied())
}

/// The tangent contact a tip contact on `feature` becomes when the tip lies along it.
fn flattened(feature: Feature) -> Option<Feature> {
    match feature {
        Feature::TipFace(f) => Some(Feature::Face(f)),
        Feature::TipCircle => Some(Feature::Circle),
        _ => None,
    }
}

impl WhiskerSim {
    /// The whisker was released while its rest shape penetrates `obstacle` (after a snap or a
    /// slip-off): it lands on it.
    ///
    /// First from the equilibrium it was released from, if that was on this obstacle: solved
    /// on the tip on each face (or the pole), and tangent to each face the way the whisker
    /// pointed at its contact, friction sliding either way. The landing is the one closest to
    /// it in base moment that pushes (N > 0), slips the way its friction assumes, does not pass
    /// through the obstacle elsewhere and goes on past a look-ahead. Where neither sliding
    /// direction of a candidate is consistent, it sticks (see [`Self::stuck_landing`]).
    ///
    /// Failing that, each feature is a candidate: the tip on a face or the pole, a corner, the
    /// whisker tangent to a face at its rest shape's deepest point past it, the pole along
    /// the whisker. Its surface is first moved (along its normal, or onto the whisker for a
    /// corner) to where it just touches the rest shape, then brought back to its true place
    /// while the equilibrium on it is continued (a tip that comes to lie along the surface on
    /// the way goes on as a tangent contact). The candidate that needed the smallest move,
    /// whose equilibrium pushes and does not pass through the obstacle elsewhere, is the
    /// landing; failing that, the one whose equilibrium does (a second contact, flagged). Failing
    /// that, friction has no quasi-static answer (a jam): the landing from the released
    /// equilibrium, frictionless (flagged `friction_jam`). With none, the whisker passes through
    /// until clear (reported).
    #[inline(never)]
    pub(super) fn land(&mut self, scene: &Scene, t: f64, obstacle: usize) {
        let o = &scene.obstacles[obstacle];
        let b = self.base_state(scene, t);
        self.rest.placed(b.position, b.angle, &mut self.world);
        let features = landing_features(&o.shape);
        // First: the equilibrium the whisker snapped from, continued onto each candidate — the
        // landing closest to it in base moment (κ is continuous through a snap in reality).
        let prior = self
            .released
            .take()
            .filter(|(i, _, _)| *i == obstacle)
            .map(|(_, x, psi)| (x, psi));
        if let Some((x0, psi0)) = prior {
            if let Some((feature, k)) = self.land_from_prior(scene, t, obstacle, &b, x0, psi0, None)
            {
                self.events |= event::SNAP;
                self.start_contact(scene, obstacle, feature, k);
                return;
            }
        }
        // Landings whose equilibrium passes through the obstacle elsewhere are kept apart: the
        // last resort, a second contact the model ignores (flagged) rather than a whisker let
        // through the obstacle.
        let mut best: Option<(f64, Feature, Knot)> = None;
        let mut crossing: Option<(f64, Feature, Knot)> = None;
        for feature in features {
            let Some((shift, arc)) = self.touching_shift(o, feature, t) else {
                continue;
            };
            let size = shift[0].hypot(shift[1]);
            if best.as_ref().is_some_and(|(d, _, _)| size >= *d) {
                continue;
            }
            match self.continue_from_shift(scene, obstacle, feature, &b, t, shift, arc) {
                Some((feature, k, false)) => best = Some((size, feature, k)),
                Some((feature, k, true)) if crossing.as_ref().is_none_or(|(d, _, _)| size < *d) => {
                    crossing = Some((size, feature, k));
                }
                _ => {}
            }
        }
        let crosses = best.is_none() && crossing.is_some();
        match best.or(crossing) {
            Some((_, feature, k)) => {
                self.events |= event::SNAP;
                self.start_contact(scene, obstacle, feature, k);
                if crosses {
                    // Until tracking's own check takes over at the next knot.
                    self.second = true;
                    self.flags |= flag::SECOND_CONTACT;
                }
            }
            None => {
                // No equilibrium with friction: friction has no quasi-static answer here (a jam,
                // as for a contact whose sliding branch ends): the landing from the released
                // equilibrium, frictionless, flagged.
                let frictionless = prior.and_then(|(x0, psi0)| {
                    self.land_from_prior(scene, t, obstacle, &b, x0, psi0, Some(0.0))
                });
                if let Some((feature, k)) = frictionless {
                    self.events |= event::SNAP;
                    self.flags |= flag::FRICTION_JAM;
                    self.start_contact(scene, obstacle, feature, k);
                    return;
                }
                // Nowhere to land: report it and let the whisker through the obstacle.
                if self.diagnostics.len() < self.diagnostics.capacity() {
                    self.diagnostics.push(Diagnostic {
                        t,
                        error: Problem::NoLanding {
                            obstacle,
                            base_angle_rad: b.angle,
                        },
                    });
                }
                self.flags |= flag::SOLVE_FAILED;
                self.phase = Phase::Free {
                    next_check: t + self.params.dt,
                    last_clear: t,
                    ignore: Some(obstacle),
                };
            }
        }
    }

    /// The landing from the released equilibrium (x0, ψ at its contact psi0), as described
    /// at [`Self::land`]; with friction μ overridden when `mu` is given.
    #[allow(clippy::too_many_arguments)]
    fn land_from_prior(
        &mut self,
        scene: &Scene,
        t: f64,
        obstacle: usize,
        b: &BaseState,
        x0: Unknowns,
        psi0: f64,
        mu: Option<f64>,
    ) -> Option<(Feature, Knot)> {
        let o = &scene.obstacles[obstacle];
        let features = landing_features(&o.shape);
        let clamp = self.clamp_at(b);
        let mut pick: Option<(f64, Feature, Knot)> = None;
        // The tip on a face or a pole; or the whisker tangent to a face at the contact it
        // had, lying along it the way it pointed there (Fig 3: off the corner it rolled on,
        // onto the face beside it).
        let tips = features
            .clone()
            .filter(|f| matches!(f, Feature::TipFace(_) | Feature::TipCircle))
            .map(|f| (f, None));
        let faces = match &o.shape {
            Shape::Polygon { vertices } => vertices.len(),
            Shape::Wall { .. } => 1,
            Shape::Circle { .. } => 0,
        };
        let tangent = (0..faces).map(|f| {
            let (_, d, _, _) = o.face(f, t);
            let along = psi0.cos() * d[0] + psi0.sin() * d[1];
            (
                Feature::Face(f),
                Some(if along >= 0.0 { 1.0 } else { -1.0 }),
            )
        });
        for (feature, orient) in tips.chain(tangent) {
            let sigma = match orient {
                None => self.sigma_tip,
                Some(_) => x0.sigma.min(self.sigma_tip - 1e-9),
            };
            let mut template = self.contact_template(o, feature, t, &clamp, sigma);
            if let Some(mu) = mu {
                template.mu = mu;
            }
            if let Some(orient) = orient {
                template.orient = orient;
            }
            let warm = Unknowns { sigma, ..x0 };
            // Straight from the released equilibrium, with friction sliding either way (the
            // frictionless branch through this state may be a different one); sticking if
            // neither way slips as its friction assumes.
            let mut slides: [Option<Knot>; 2] = [None, None];
            let mut inconsistent: [Option<Knot>; 2] = [None, None];
            for (i, dir) in [1.0, -1.0].into_iter().enumerate() {
                let spec = ContactSpec {
                    friction: Friction::Slide { dir },
                    ..template
                };
                let Ok(k) = self.continue_knot(scene, obstacle, feature, &spec, t, warm) else {
                    continue;
                };
                if k.sol.normal <= 0.0 {
                    continue;
                }
                if spec.mu == 0.0 || k.rates.slip * dir >= 0.0 {
                    slides[i] = Some(k);
                } else {
                    inconsistent[i] = Some(k);
                }
            }
            if slides.iter().all(Option::is_none) {
                for (slot, k) in slides.iter_mut().zip(&inconsistent) {
                    *slot = k
                        .as_ref()
                        .and_then(|k| self.stuck_landing(scene, obstacle, feature, k));
                }
            }
            for k in slides.into_iter().flatten() {
                let dist = (k.sol.x.m0 - x0.m0).abs();
                if pick.as_ref().is_none_or(|(d, _, _)| dist < *d)
                    && !self.deflected_penetrates(o, &k)
                    && self.goes_on(scene, obstacle, feature, &k)
                {
                    pick = Some((dist, feature, k));
                }
            }
        }
        pick.map(|(_, feature, k)| (feature, k))
    }

    /// Whether the branch of knot `k` goes on a fixed look-ahead later without a fold and
    /// still quasi-static (a landing on the crossing of two branches — a face contact at the
    /// tip, where it meets the tip-on-face branch — would fold at once and land again, at the
    /// same instant; one on a branch whose contact already runs along the whisker faster than
    /// the quasi-static bound, near its fold, would snap at once and land there again).
    pub(super) fn goes_on(
        &self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        k: &Knot,
    ) -> bool {
        let bound = 1.0 / self.setup.whisker.k_s();
        k.rates.sigma.abs() <= bound
            && self
                .look_ahead(scene, obstacle, feature, k)
                .is_ok_and(|k1| {
                    k1.sol.jac_det.signum() == k.sol.jac_det.signum()
                        && k1.rates.sigma.abs() <= bound
                })
    }

    /// Knot `k`'s contact continued a fixed look-ahead later ([`START_LOOKAHEAD_STEPS`]), from
    /// its own extrapolation: how the admissibility checks read where a branch is going.
    pub(super) fn look_ahead(
        &self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        k: &Knot,
    ) -> Result<Knot, StaticsError> {
        let ahead = k.t + START_LOOKAHEAD_STEPS * self.params.dt;
        self.continue_knot(
            scene,
            obstacle,
            feature,
            &k.spec,
            ahead,
            extrapolate(k, ahead),
        )
    }

    /// The translation [m] that brings `feature` onto the placed rest shape (`self.world`) when
    /// the rest shape penetrates it, with the touching arc length [m]; `None` if the feature is
    /// not penetrated or its touching point is off the whisker or the face.
    pub(super) fn touching_shift(
        &self,
        o: &Obstacle,
        feature: Feature,
        t: f64,
    ) -> Option<(V2, f64)> {
        let w = &self.world;
        let tip = *w.last()?;
        let len = *self.rest.arc.last()?;
        match feature {
            Feature::TipFace(f) => {
                let (a, d, n, l) = o.face(f, t);
                let lam = (tip[0] - a[0]) * d[0] + (tip[1] - a[1]) * d[1];
                let gap = (tip[0] - a[0]) * n[0] + (tip[1] - a[1]) * n[1];
                (gap < 0.0 && on_face(lam, l)).then_some(([gap * n[0], gap * n[1]], len))
            }
            Feature::TipCircle => match &o.shape {
                Shape::Circle { center, radius } => {
                    let c = add(*center, o.offset(t));
                    let q = [tip[0] - c[0], tip[1] - c[1]];
                    let dist = q[0].hypot(q[1]);
                    (dist < *radius && dist > 0.0).then(|| {
                        let k = (dist - radius) / dist;
                        ([q[0] * k, q[1] * k], len)
                    })
                }
                _ => None,
            },
            Feature::Vertex(v) => {
                let p = o.vertex(v, t);
                if o.signed_distance(p, t) > 0.0 {
                    return None;
                }
                let (g, arc, foot) = self.closest_on_rest(p)?;
                // Only a corner on the whisker's far side from the obstacle body can push it.
                let inside = o.interior_point(t);
                let e = [p[0] - foot[0], p[1] - foot[1]];
                let towards_body = e[0] * (inside[0] - foot[0]) + e[1] * (inside[1] - foot[1]);
                (towards_body < 0.0 && g > 0.0).then_some(([foot[0] - p[0], foot[1] - p[1]], arc))
            }
            Feature::Circle => match &o.shape {
                Shape::Circle { center, radius } => {
                    let c = add(*center, o.offset(t));
                    let (g, arc, foot) = self.closest_on_rest(c)?;
                    (g < *radius && g > 0.0).then(|| {
                        let k = (g - radius) / g;
                        // Move the pole away from the whisker until its surface touches the foot.
                        ([(foot[0] - c[0]) * k, (foot[1] - c[1]) * k], arc)
                    })
                }
                _ => None,
            },
            Feature::Face(f) => {
                // The rest shape's deepest point past the face, if it is interior to both and
                // a local minimum of the gap (there the rest shape is tangent to the face's
                // line; a tip deepest is `TipFace`'s, an end of the face's extent no tangency).
                let (a, d, n, l) = o.face(f, t);
                let gap = |p: &V2| (p[0] - a[0]) * n[0] + (p[1] - a[1]) * n[1];
                let (mut deepest, mut at) = (0.0, None);
                for (k, p) in w.iter().enumerate() {
                    let lam = (p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1];
                    if gap(p) < deepest && on_face(lam, l) {
                        (deepest, at) = (gap(p), Some(k));
                    }
                }
                let k = at?;
                let tangent = k > 0
                    && k + 1 < w.len()
                    && gap(&w[k - 1]) >= deepest
                    && gap(&w[k + 1]) >= deepest
                    && o.signed_distance(w[k], t) < 0.0;
                tangent.then_some(([deepest * n[0], deepest * n[1]], self.rest.arc[k]))
            }
        }
    }

    /// Distance from `p` to the placed rest polyline, the arc length and the foot of the closest
    /// interior point; `None` at the whisker's ends.
    pub(super) fn closest_on_rest(&self, p: V2) -> Option<(f64, f64, V2)> {
        let w = &self.world;
        let (mut best, mut arc, mut foot, mut interior) = (f64::INFINITY, 0.0, [0.0, 0.0], false);
        for (k, seg) in w.windows(2).enumerate() {
            let (d, u, _) = crate::model::contact::segment_distance(seg[0], seg[1], p, p);
            if d < best {
                best = d;
                arc = self.rest.arc[k] + u * (self.rest.arc[k + 1] - self.rest.arc[k]);
                foot = [
                    seg[0][0] + u * (seg[1][0] - seg[0][0]),
                    seg[0][1] + u * (seg[1][1] - seg[0][1]),
                ];
                interior = !((k == 0 && u <= 0.0) || (k + 2 == w.len() && u >= 1.0));
            }
        }
        interior.then_some((best, arc, foot))
    }

    /// Continues the equilibrium on `feature` while its surface moves from `shift` (touching
    /// the rest shape) back to its place; the final knot, with the feature it ended on and
    /// whether its equilibrium passes through the obstacle elsewhere (true only when no
    /// admissible knot stays clear of it). A tip pushed along the way until it lies along the
    /// surface goes on as a tangent contact (as `EV_FLATTEN` does on the track): past that
    /// point the tip-on-surface equilibrium curls its tip back through the obstacle.
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    pub(super) fn continue_from_shift(
        &mut self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        b: &BaseState,
        t: f64,
        shift: V2,
        arc: f64,
    ) -> Option<(Feature, Knot, bool)> {
        let clamp = self.clamp_at(b);
        let sigma0 = (arc / self.l).min(self.sigma_tip);
        let template =
            self.contact_template(&scene.obstacles[obstacle], feature, t, &clamp, sigma0);
        let true_surface = template.surface;
        let shift = [shift[0] / self.l, shift[1] / self.l];
        // The surface a fraction `f` of the way back from touching the rest shape.
        let surface_at =
            |f: f64| translated(true_surface, [(1.0 - f) * shift[0], (1.0 - f) * shift[1]]);
        // With friction along the way (its lateral force picks the side a pushed tip bends to,
        // where a frictionless push along the whisker would meet a buckling point), either way.
        let mut found: Option<(Feature, Knot)> = None;
        let mut crossing: Option<(Feature, Knot)> = None;
        let (mut inconsistent, mut any_consistent) = ([None, None], false);
        for (i, dir) in [1.0, -1.0].into_iter().enumerate() {
            let mut spec = ContactSpec {
                friction: Friction::Slide { dir },
                ..template
            };
            let mut feat = feature;
            let mut x = Unknowns {
                m0: 0.0,
                force: [0.0, 0.0],
                sigma: sigma0,
            };
            let (mut done, mut step) = (0.0f64, 1.0 / 16.0);
            // Where (and how) the tip was first found turned past lying along the surface: the
            // far end of the bracket the flat point is bisected in.
            let mut past_flat: Option<(f64, Solution)> = None;
            let (mut solves, mut ok) = (0, true);
            let mut failures = 0;
            while ok && done < 1.0 && solves < MAX_HOMOTOPY_SOLVES {
                solves += 1;
                if let Some((hi, sol)) = past_flat.filter(|(hi, _)| hi - done <= FLATTEN_STEP) {
                    // Lying along the surface: a tangent contact from here on.
                    let Some(flat) = flattened(feat) else {
                        ok = false;
                        break;
                    };
                    let surface = surface_at(hi);
                    let tangent = ContactSpec {
                        surface,
                        at: WhiskerPoint::Interior,
                        orient: orient_along(&surface, &sol.end.y),
                        ..spec
                    };
                    let warm = Unknowns {
                        sigma: self.sigma_tip - 1e-9,
                        ..sol.x
                    };
                    match self.recall.get_mut().solve(&clamp, &tangent, warm, false) {
                        Ok(sol) => {
                            (feat, spec, x, done) = (flat, tangent, sol.x, hi);
                            past_flat = None;
                        }
                        Err(_) => ok = false,
                    }
                    continue;
                }
                let next = (done + step).min(1.0);
                spec.surface = surface_at(next);
                match self.recall.get_mut().solve(&clamp, &spec, x, true) {
                    Ok(sol) if spec.at == WhiskerPoint::Tip && tip_past_flat(&spec, &sol.end.y) => {
                        past_flat = Some((next, sol));
                        step = 0.5 * (next - done);
                    }
                    Ok(sol) => {
                        x = sol.x;
                        done = next;
                        step = match past_flat {
                            Some((hi, _)) => 0.5 * (hi - done),
                            None => (step * 1.5).min(0.25),
                        };
                    }
                    Err(_) if step < 1e-4 => ok = false,
                    Err(_) if failures >= MAX_HOMOTOPY_FAILURES => ok = false,
                    Err(_) => {
                        step *= 0.5;
                        failures += 1;
                    }
                }
            }
            if !ok || done < 1.0 {
                continue;
            }
            let spec = ContactSpec {
                surface: true_surface,
                ..spec
            };
            let Ok(k) = self.solve_knot(scene, obstacle, feat, &spec, t, x) else {
                continue;
            };
            let consistent = spec.mu == 0.0 || k.rates.slip * dir >= 0.0;
            if k.sol.normal > 0.0 {
                if consistent {
                    any_consistent = true;
                } else {
                    inconsistent[i] = Some((feat, k));
                }
            }
            if k.sol.normal > 0.0 && consistent {
                self.keep_lightest(scene, obstacle, feat, k, &mut found, &mut crossing);
            }
        }
        if !any_consistent {
            // Neither way slips as its friction assumes: the whisker lands and sticks.
            for (feat, k) in inconsistent.into_iter().flatten() {
                if let Some(k) = self.stuck_landing(scene, obstacle, feat, &k) {
                    self.keep_lightest(scene, obstacle, feat, k, &mut found, &mut crossing);
                }
            }
        }
        match (found, crossing) {
            (Some((f, k)), _) => Some((f, k, false)),
            (None, Some((f, k))) => Some((f, k, true)),
            (None, None) => None,
        }
    }

    /// Keeps landing `k` on `feature` in `found`, or in `crossing` if its equilibrium passes
    /// through the obstacle elsewhere, when its base moment is the smallest there so far and its
    /// branch goes on past a look-ahead.
    fn keep_lightest(
        &mut self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        k: Knot,
        found: &mut Option<(Feature, Knot)>,
        crossing: &mut Option<(Feature, Knot)>,
    ) {
        let lighter = |slot: &Option<(Feature, Knot)>| {
            slot.as_ref()
                .is_none_or(|(_, f)| k.sol.x.m0.abs() < f.sol.x.m0.abs())
        };
        // A clear landing as light or lighter makes `k` useless either way.
        if !lighter(found) {
            return;
        }
        let slot = if self.deflected_penetrates(&scene.obstacles[obstacle], &k) {
            if found.is_some() || !lighter(crossing) {
                return;
            }
            crossing
        } else {
            found
        };
        if self.goes_on(scene, obstacle, feature, &k) {
            *slot = Some((feature, k));
        }
    }

    /// A landing `k` found sliding, but slipping against its friction's assumed direction
    /// (neither direction being consistent): the contact sticks instead, where the frictionless
    /// equilibrium continued from `k` touches, as a new contact does (its tangential force then
    /// starts inside the cone; the friction events take over). `None` unless that contact
    /// pushes with its force inside the cone.
    fn stuck_landing(
        &self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        k: &Knot,
    ) -> Option<Knot> {
        let frictionless = ContactSpec {
            mu: 0.0,
            friction: Friction::Slide { dir: 1.0 },
            ..k.spec
        };
        let k0 = self
            .continue_knot(scene, obstacle, feature, &frictionless, k.t, k.sol.x)
            .ok()?;
        let spec = ContactSpec {
            friction: stick_anchor_for(&k0, &k.spec),
            ..k.spec
        };
        let nk = self
            .continue_knot(scene, obstacle, feature, &spec, k.t, k0.sol.x)
            .ok()?;
        (nk.sol.normal > 0.0 && nk.sol.tangential.abs() <= spec.mu * nk.sol.normal).then_some(nk)
    }

    /// Whether the equilibrium of knot `k` passes through obstacle `o` away from the contact.
    pub(super) fn deflected_penetrates(&mut self, o: &Obstacle, k: &Knot) -> bool {
        let l = self.l;
        let shot = self.knot_shot(k);
        let sigma_end = shot.sigma_end;
        self.deflected.clear();
        let buf = &mut self.deflected;
        let end = statics::shooting::integrate_profile(&shot, statics::RUNTIME_STEPS, |_, y| {
            buf.push([y[0] * l, y[1] * l])
        });
        let beyond = (self.sigma_tip - sigma_end) * l;
        let n = self.deflected.len();
        // Drop the last two nodes (the contact and the one before it) and test the rest, then
        // the free end.
        let probe_pts = &self.deflected[..n.saturating_sub(2)];
        if o.intersects_polyline(probe_pts, k.t) {
            return true;
        }
        // Tangent to a face of this (convex) obstacle, the straight part beyond the contact
        // runs along the face's line: it cannot enter the obstacle.
        let along_face = k.spec.at == WhiskerPoint::Interior
            && matches!(k.spec.surface, statics::Surface::Line { .. });
        if beyond > 1e-9 && !along_face {
            let c = self.deflected[n - 1];
            let from = [
                c[0] + 1e-3 * beyond * end[2].cos(),
                c[1] + 1e-3 * beyond * end[2].sin(),
            ];
            let tip = [c[0] + beyond * end[2].cos(), c[1] + beyond * end[2].sin()];
            return o.intersects_polyline(&[from, tip], k.t);
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_vertex_of_a_many_sided_polygon_is_a_landing_candidate() {
        let n = 24;
        let vertices = (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n as f64;
                [0.02 + 0.003 * a.cos(), 0.003 * a.sin()]
            })
            .collect();
        let shape = Shape::Polygon { vertices };
        let all: Vec<Feature> = landing_features(&shape).collect();
        assert_eq!(all.len(), 3 * n);
        for i in 0..n {
            assert_eq!(
                &all[3 * i..3 * i + 3],
                &[Feature::TipFace(i), Feature::Vertex(i), Feature::Face(i)]
            );
        }
        let wall = Shape::Wall {
            point: [0.01, 0.0],
            normal: [-1.0, 0.0],
        };
        let wall: Vec<Feature> = landing_features(&wall).collect();
        assert_eq!(wall, [Feature::TipFace(0), Feature::Face(0)]);
        let pole = Shape::Circle {
            center: [0.01, 0.0],
            radius: 0.001,
        };
        let pole: Vec<Feature> = landing_features(&pole).collect();
        assert_eq!(pole, [Feature::TipCircle, Feature::Circle]);
    }
}
