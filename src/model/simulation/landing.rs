//! Landing after a snap or slip-off: a released whisker whose rest shape penetrates the
//! obstacle finds the equilibrium on it closest to the one it left, or continues one from where
//! the obstacle just touches its rest shape.

use super::*;

/// Solves a homotopy from the touching surface may take per friction direction. A successful one
/// takes 6 to ~20 (steps of 1/16 of the move growing to 1/4, halved where Newton fails); one
/// that creeps toward the end of its branch would otherwise take hundreds, ~1 ms each time the
/// landing repeats.
const MAX_HOMOTOPY_SOLVES: usize = 32;

impl WhiskerSim {
    /// The whisker was released while its rest shape penetrates `obstacle` (after a snap or a
    /// slip-off): it lands on it.
    ///
    /// First from the equilibrium it was released from, if that was on this obstacle: solved
    /// on the tip on each face (or the pole), and tangent to each face the way the whisker
    /// pointed at its contact, friction sliding either way. The landing is the one closest to
    /// it in base moment that pushes (N > 0), slips the way its friction assumes, does not pass
    /// through the obstacle elsewhere and goes on past a look-ahead.
    ///
    /// Failing that, each feature is a candidate. Its surface is first moved (along its normal,
    /// or onto the whisker for a corner) to where it just touches the rest shape, then brought
    /// back to its true place while the equilibrium on it is continued. The candidate that
    /// needed the smallest move, whose equilibrium pushes and does not pass through the
    /// obstacle elsewhere, is the landing. With none, the whisker passes through until clear
    /// (reported).
    pub(super) fn land(&mut self, scene: &Scene, t: f64, obstacle: usize) {
        let o = &scene.obstacles[obstacle];
        let b = self.base_state(scene, t);
        self.rest.placed(b.position, b.angle, &mut self.world);
        let mut features = [None; 34];
        match &o.shape {
            Shape::Polygon { vertices } => {
                for i in 0..vertices.len().min(16) {
                    features[2 * i] = Some(Feature::TipFace(i));
                    features[2 * i + 1] = Some(Feature::Vertex(i));
                }
            }
            Shape::Wall { .. } => {
                features[0] = Some(Feature::TipFace(0));
            }
            Shape::Circle { .. } => {
                features[0] = Some(Feature::TipCircle);
                features[1] = Some(Feature::Circle);
            }
        }
        // First: the equilibrium the whisker snapped from, continued onto each candidate — the
        // landing closest to it in base moment (κ is continuous through a snap in reality).
        let prior = self
            .released
            .take()
            .filter(|(i, _, _)| *i == obstacle)
            .map(|(_, x, psi)| (x, psi));
        if let Some((x0, psi0)) = prior {
            let clamp = self.clamp_at(&b);
            let mut pick: Option<(f64, Feature, Knot)> = None;
            // The tip on a face or a pole; or the whisker tangent to a face at the contact it
            // had, lying along it the way it pointed there (Fig 3: off the corner it rolled on,
            // onto the face beside it).
            let tips = features
                .into_iter()
                .flatten()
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
                if let Some(orient) = orient {
                    template.orient = orient;
                }
                let warm = Unknowns { sigma, ..x0 };
                // Straight from the released equilibrium, with friction sliding either way (the
                // frictionless branch through this state may be a different one).
                for dir in [1.0, -1.0] {
                    let spec = ContactSpec {
                        friction: Friction::Slide { dir },
                        ..template
                    };
                    let Ok(k) = self.continue_knot(scene, obstacle, feature, &spec, t, warm) else {
                        continue;
                    };
                    let consistent = spec.mu == 0.0 || k.rates.slip * dir >= 0.0;
                    let dist = (k.sol.x.m0 - x0.m0).abs();
                    if k.sol.normal > 0.0
                        && consistent
                        && pick.as_ref().is_none_or(|(d, _, _)| dist < *d)
                        && !self.deflected_penetrates(o, &k)
                        && self.goes_on(scene, obstacle, feature, &k)
                    {
                        pick = Some((dist, feature, k));
                    }
                }
            }
            if let Some((_, feature, k)) = pick {
                self.events |= event::SNAP;
                self.start_contact(scene, obstacle, feature, k);
                return;
            }
        }
        let mut best: Option<(f64, Feature, Knot)> = None;
        for feature in features.into_iter().flatten() {
            let Some((shift, arc)) = self.touching_shift(o, feature, t) else {
                continue;
            };
            let size = shift[0].hypot(shift[1]);
            if best.as_ref().is_some_and(|(d, _, _)| size >= *d) {
                continue;
            }
            if let Some(k) = self.continue_from_shift(scene, obstacle, feature, &b, t, shift, arc) {
                best = Some((size, feature, k));
            }
        }
        match best {
            Some((_, feature, k)) => {
                self.events |= event::SNAP;
                self.start_contact(scene, obstacle, feature, k);
            }
            None => {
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

    /// Whether the branch of knot `k` goes on a fixed look-ahead later without a fold (a
    /// landing on the crossing of two branches — a face contact at the tip, where it meets the
    /// tip-on-face branch — would fold at once and land again, at the same instant).
    pub(super) fn goes_on(
        &self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        k: &Knot,
    ) -> bool {
        let ahead = k.t + START_LOOKAHEAD_STEPS * self.params.dt;
        self.continue_knot(
            scene,
            obstacle,
            feature,
            &k.spec,
            ahead,
            extrapolate(k, ahead),
        )
        .is_ok_and(|k1| k1.sol.jac_det.signum() == k.sol.jac_det.signum())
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
                (gap < 0.0 && (0.0..=l).contains(&lam)).then_some(([gap * n[0], gap * n[1]], len))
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
            Feature::Face(_) => None,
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
    /// the rest shape) back to its place; the final knot if admissible.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn continue_from_shift(
        &mut self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        b: &BaseState,
        t: f64,
        shift: V2,
        arc: f64,
    ) -> Option<Knot> {
        let o = &scene.obstacles[obstacle];
        let clamp = self.clamp_at(b);
        let sigma0 = (arc / self.l).min(self.sigma_tip);
        let template = self.contact_template(o, feature, t, &clamp, sigma0);
        let true_surface = template.surface;
        // With friction along the way (its lateral force picks the side a pushed tip bends to,
        // where a frictionless push along the whisker would meet a buckling point), either way.
        let mut found: Option<Knot> = None;
        for dir in [1.0, -1.0] {
            let mut spec = ContactSpec {
                friction: Friction::Slide { dir },
                ..template
            };
            let mut x = Unknowns {
                m0: 0.0,
                force: [0.0, 0.0],
                sigma: sigma0,
            };
            let (mut done, mut step) = (0.0f64, 1.0 / 16.0);
            let mut ok = true;
            for _ in 0..MAX_HOMOTOPY_SOLVES {
                if done >= 1.0 {
                    break;
                }
                let next = (done + step).min(1.0);
                let k = 1.0 - next;
                spec.surface =
                    translated(true_surface, [k * shift[0] / self.l, k * shift[1] / self.l]);
                match statics::solve_runtime(&clamp, &spec, x) {
                    Ok(sol) => {
                        x = sol.x;
                        done = next;
                        step = (step * 1.5).min(0.25);
                    }
                    Err(_) if step < 1e-4 => {
                        ok = false;
                        break;
                    }
                    Err(_) => step *= 0.5,
                }
            }
            if !ok || done < 1.0 {
                continue;
            }
            let spec = ContactSpec {
                surface: true_surface,
                ..spec
            };
            let Ok(k) = self.solve_knot(scene, obstacle, feature, &spec, t, x) else {
                continue;
            };
            let consistent = spec.mu == 0.0 || k.rates.slip * dir >= 0.0;
            if k.sol.normal > 0.0
                && consistent
                && found
                    .as_ref()
                    .is_none_or(|f| k.sol.x.m0.abs() < f.sol.x.m0.abs())
                && !self.deflected_penetrates(o, &k)
                && self.goes_on(scene, obstacle, feature, &k)
            {
                found = Some(k);
            }
        }
        found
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
        // Drop the last node (the contact itself) and test the rest, then the free end.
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
