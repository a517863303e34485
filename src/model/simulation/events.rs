//! Contact events: the event functions evaluated at each knot, their roots located between
//! knots by regula falsi on full solves, the end of a branch located by its solves failing past
//! it, and the second-contact check.

use super::bracket::{Bracket, End};
use super::*;

impl WhiskerSim {
    /// Event functions (≥ 0 while the contact hypothesis holds).
    pub(super) fn event_values(&self, scene: &Scene, st: &ContactState, k: &Knot) -> [f64; NE] {
        let mut g = [f64::INFINITY; NE];
        let o = &scene.obstacles[st.obstacle];
        g[EV_NORMAL] = k.sol.normal;
        // The tangent at the contact, for the features whose events read it (not a face's).
        let tangent = || {
            let psi = k.sol.end.y[2];
            [psi.cos(), psi.sin()]
        };
        let rc = [k.sol.end.y[0] * self.l, k.sol.end.y[1] * self.l];
        match st.feature {
            Feature::Vertex(v) => {
                g[EV_TIP] = self.sigma_tip - k.sol.x.sigma;
                let tc = tangent();
                let nf = o.faces();
                // The whisker beyond the corner comes to lie along an adjacent face when it points
                // along that face (away from the corner) and its normal component vanishes.
                let (_, d_prev, n_prev, _) = o.face((v + nf - 1) % nf, k.t);
                let (_, d_next, n_next, _) = o.face(v, k.t);
                // Face v−1 runs into the corner (away from it: −d), face v out of it (+d).
                if -(tc[0] * d_prev[0] + tc[1] * d_prev[1]) > 0.0 {
                    g[EV_SLIDE_PREV] = tc[0] * n_prev[0] + tc[1] * n_prev[1];
                }
                if tc[0] * d_next[0] + tc[1] * d_next[1] > 0.0 {
                    g[EV_SLIDE_NEXT] = tc[0] * n_next[0] + tc[1] * n_next[1];
                }
            }
            Feature::Face(f) | Feature::TipFace(f) => {
                let (a, d, n, len) = o.face(f, k.t);
                let lambda = (rc[0] - a[0]) * d[0] + (rc[1] - a[1]) * d[1];
                if len.is_finite() {
                    g[EV_FACE_START] = lambda;
                    g[EV_FACE_END] = len - lambda;
                }
                if matches!(st.feature, Feature::Face(_)) {
                    g[EV_TIP] = self.sigma_tip - k.sol.x.sigma;
                } else {
                    let tc = tangent();
                    g[EV_FLATTEN] = -(tc[0] * n[0] + tc[1] * n[1]);
                }
            }
            Feature::Circle => {
                g[EV_TIP] = self.sigma_tip - k.sol.x.sigma;
            }
            Feature::TipCircle => {
                if let Shape::Circle { center, .. } = &o.shape {
                    let c = add(*center, o.offset(k.t));
                    let r = [rc[0] - c[0], rc[1] - c[1]];
                    let len = r[0].hypot(r[1]);
                    let tc = tangent();
                    g[EV_FLATTEN] = -(tc[0] * r[0] + tc[1] * r[1]) / len;
                }
            }
        }
        g[EV_FRICTION] = match k.spec.friction {
            Friction::Slide { dir } => {
                if k.spec.mu > 0.0 {
                    dir * k.rates.slip
                } else {
                    f64::INFINITY
                }
            }
            Friction::Stick { .. } => k.spec.mu * k.sol.normal - k.sol.tangential.abs(),
        };
        g[EV_FOLD] = st.det_sign * k.sol.jac_det;
        // Quasi-static means slow next to the whisker's own dynamics: the contact point may not
        // move along the whisker faster than a bending wave crosses it (≈ L per k). Beyond
        // that — approaching a fold, where the rates diverge — the whisker snaps.
        g[EV_QUASI_STATIC] = 1.0 / self.setup.whisker.k_s() - k.rates.sigma.abs();
        g
    }

    /// Finds the first event between the knots a and b, moves b there and marks it pending.
    pub(super) fn check_events(&mut self, scene: &Scene) {
        self.interp_cache.set(None);
        self.cubics = None;
        // Read in place (the contact state is large: copying it out and back costs more than
        // the events' arithmetic), changed below once the borrow ends.
        let Phase::Contact(st) = &self.phase else {
            return;
        };
        let ga = match st.g_b {
            Some((t, g)) if t == st.a.t => g,
            _ => self.event_values(scene, st, &st.a),
        };
        let gb = self.event_values(scene, st, &st.b);
        let mut first: Option<(f64, usize, Knot)> = None;
        let mut normal_event = None;
        for e in 0..NE {
            if ga[e] >= 0.0 && gb[e] < 0.0 {
                if let Some((te, k)) = self.locate_event(scene, st, e) {
                    if e == EV_NORMAL {
                        normal_event = Some((te, e, k));
                    }
                    if first.as_ref().is_none_or(|f| te < f.0) {
                        first = Some((te, e, k));
                    }
                }
            }
        }
        if let (Some(f), Some(n)) = (first.as_ref(), normal_event) {
            // When the force vanishes, the friction law and the geometry change with it: the
            // detachment wins over events located within a microsecond of it.
            if f.1 != EV_NORMAL && (n.0 - f.0).abs() < 1e-6 {
                first = Some(n);
            }
        }
        let b = first.as_ref().map_or(&st.b, |f| &f.2);
        let large = b.sol.end.max_deflection > LARGE_DEFLECTION_RAD;
        let second = self.knot_touches_another(scene, st, b);
        if large {
            self.flags |= flag::LARGE_DEFLECTION;
        }
        self.second = second;
        if let Phase::Contact(st) = &mut self.phase {
            match first {
                Some((_, e, k)) => {
                    st.b = k;
                    st.pending = Some(e);
                    st.g_b = None;
                }
                None => st.g_b = Some((st.b.t, gb)),
            }
        }
    }

    /// [`Self::touches_another`], remembered with knot `k`'s equilibrium while the obstacles
    /// are at rest (the same equilibrium meets the same obstacles).
    fn knot_touches_another(&self, scene: &Scene, st: &ContactState, k: &Knot) -> bool {
        let at_rest = scene.obstacles.iter().all(|o| o.velocity == [0.0, 0.0]);
        if !at_rest {
            return self.touches_another(scene, st, k);
        }
        let known = self
            .recall
            .borrow_mut()
            .touches(&k.clamp, &k.spec, &k.sol.x, st.obstacle);
        known.unwrap_or_else(|| {
            let t = self.touches_another(scene, st, k);
            self.recall
                .borrow_mut()
                .note_touches(&k.clamp, &k.spec, &k.sol.x, st.obstacle, t);
            t
        })
    }

    /// Whether the deflected whisker at knot `k` (approximated by base → contact → straight
    /// continuation to the tip) enters another obstacle, or the same obstacle elsewhere.
    pub(super) fn touches_another(&self, scene: &Scene, st: &ContactState, k: &Knot) -> bool {
        // The equilibrium profile at the knot (base → contact, then straight to the tip), on the
        // stack: 24 geometric RK4 steps are ample to see an obstacle cross it.
        const STEPS: usize = 24;
        let l = self.l;
        let shot = self.knot_shot(k);
        let sigma_end = shot.sigma_end;
        let mut pts = [[0.0; 2]; STEPS + 2];
        let mut n = 0;
        let end = statics::shooting::integrate_profile(&shot, STEPS, |_, y| {
            pts[n] = [y[0] * l, y[1] * l];
            n += 1;
        });
        let beyond = (self.sigma_tip - sigma_end) * l;
        let on_contact = n; // points[..n] end at the contact
        if beyond > 0.0 {
            let last = pts[n - 1];
            pts[n] = [
                last[0] + beyond * end[2].cos(),
                last[1] + beyond * end[2].sin(),
            ];
            n += 1;
        }
        let base = pts[0];
        let reach = self.setup.whisker.params().length_m;
        scene.obstacles.iter().enumerate().any(|(i, o)| {
            if !o.visible_at(self.setup.plane_height_m) || o.coarse_distance(base, reach, k.t) > 0.0
            {
                return false;
            }
            if i == st.obstacle {
                // Touching the contact surface itself near the contact does not count: only the
                // part of the whisker up to 95 % of the way to the contact is tested.
                let mut near = pts;
                let m = on_contact;
                let (a, b) = (near[m - 2], near[m - 1]);
                near[m - 1] = [a[0] + 0.5 * (b[0] - a[0]), a[1] + 0.5 * (b[1] - a[1])];
                o.intersects_polyline(&near[..m], k.t)
            } else {
                o.intersects_polyline(&pts[..n], k.t)
            }
        })
    }

    /// Root of event function `e` between knots a and b, to [`EVENT_TIME_TOL_S`] (regula falsi with the
    /// Anderson–Björck modification, on solves).
    pub(super) fn locate_event(
        &self,
        scene: &Scene,
        st: &ContactState,
        e: usize,
    ) -> Option<(f64, Knot)> {
        let (mut lo, mut hi) = (st.a, st.b);
        let g_lo = self.event_values(scene, st, &lo)[e];
        let g_hi = self.event_values(scene, st, &hi)[e];
        let mut bracket = Bracket::new((lo.t, g_lo), (hi.t, g_hi));
        for _ in 0..60 {
            let Some(tm) = bracket.next(time_tol(EVENT_TIME_TOL_S, hi.t)) else {
                break;
            };
            let warm = unknowns_of(&hermite(&lo, &hi, tm).v);
            let k = match self.continue_knot(scene, st.obstacle, st.feature, &lo.spec, tm, warm) {
                Ok(k) => k,
                Err(_) => {
                    // The branch ends before tm: treat the failure point as the event side.
                    hi = Knot { t: tm, ..hi };
                    bracket.failed_at(tm);
                    continue;
                }
            };
            let g = self.event_values(scene, st, &k)[e];
            match bracket.update(tm, g) {
                End::Lo => lo = k,
                End::Hi => hi = k,
            }
        }
        Some((lo.t, lo))
    }

    /// The solve failed somewhere after the last good knot a, by tb (`failed` there): find the
    /// last good time, to [`FOLD_TIME_TOL_S`], and snap there. A contact inside the whisker mostly ends by leaving
    /// it past the tip: the solves fail once σ_c passes it. How far σ_c is from that edge is
    /// known at each good knot and at each failure that left the whisker, and smooth in time:
    /// regula falsi on it ([`Bracket`]) finds the end in a few solves. Other failures give a
    /// side only (bisection), as does a contact at the tip; two steps in a row that do not
    /// halve the bracket are followed by a bisection.
    pub(super) fn locate_failure(&mut self, scene: &Scene, tb: f64, failed: &StaticsError) {
        let Phase::Contact(mut st) = self.phase else {
            return;
        };
        let (sigma_tip, bound) = (self.sigma_tip, 1.0 / self.setup.whisker.k_s());
        let edge = sigma_tip + statics::TIP_SLACK;
        let interior = st.a.spec.at == WhiskerPoint::Interior;
        // How far past the edge a failure left the whisker (< 0), if it did.
        let past_edge = |e: &StaticsError| match *e {
            StaticsError::OffWhisker {
                sigma,
                sigma_tip: tip,
            } if interior && tip == sigma_tip && edge - sigma < 0.0 => Some(edge - sigma),
            _ => None,
        };
        let mut lo = st.a;
        let mut bracket = match interior {
            true => Bracket::new(
                (lo.t, (edge - lo.sol.x.sigma).max(0.0)),
                (tb, past_edge(failed).unwrap_or(f64::NAN)),
            ),
            false => Bracket::of_signs(lo.t, tb),
        };
        let mut stalled = 0;
        for _ in 0..60 {
            // To 10 ns: far below a step, and each evaluation is a solve.
            let Some(mut tm) = bracket.next(time_tol(FOLD_TIME_TOL_S, bracket.hi)) else {
                break;
            };
            if stalled >= 2 {
                tm = 0.5 * (bracket.lo + bracket.hi);
                stalled = 0;
            }
            let width = bracket.hi - bracket.lo;
            match self.continue_knot(
                scene,
                st.obstacle,
                st.feature,
                &lo.spec,
                tm,
                extrapolate(&lo, tm),
            ) {
                // Knots whose rates already break the quasi-static assumption count as past the
                // end of the branch (their rates would make the interpolation overshoot).
                Ok(k) if k.rates.sigma.abs() <= bound => {
                    let g = if interior { edge - k.sol.x.sigma } else { 1.0 };
                    bracket.update(tm, g.max(0.0));
                    lo = k;
                }
                // Past the end of the branch: the failure is what locates it, not an error (the
                // snap that follows is the report).
                Ok(_) => bracket.unknown_at(tm),
                Err(e) => match past_edge(&e) {
                    Some(g) => {
                        bracket.update(tm, g);
                    }
                    None => bracket.unknown_at(tm),
                },
            }
            stalled = if bracket.hi - bracket.lo > 0.5 * width {
                stalled + 1
            } else {
                0
            };
        }
        st.b = lo;
        st.pending = Some(EV_FOLD);
        self.phase = Phase::Contact(st);
    }
}
