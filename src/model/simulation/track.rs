//! The quasi-static track of a contact: equilibria solved at knots (every few physics steps,
//! ahead of the dynamics) and cubic Hermite interpolation in between, with the rates from the
//! solution's tangent at each knot. Between knots the interpolants' second derivatives are
//! linear in time, which is exactly the "forcing linear over the step" of the propagator.

use crate::model::statics::{Clamp, ContactSpec, Rates, Solution, Unknowns};

/// Interpolated quantities.
pub const NQ: usize = 8;
/// Index of m₀ (base moment; κ_qs = −m₀/L).
pub const Q_M0: usize = 0;
/// Index of σ_c.
pub const Q_SIGMA: usize = 1;
/// Index of F_x, F_y (reduced).
pub const Q_FX: usize = 2;
/// Index of F_y.
pub const Q_FY: usize = 3;
/// Index of the contact point x, y (reduced).
pub const Q_X: usize = 4;
/// Index of the contact point y.
pub const Q_Y: usize = 5;
/// Index of the clamped-shape slope datum a = U'(ε) = −(ψ_c − ψ_rest(σ_c)).
pub const Q_A: usize = 6;
/// Index of the normal force N.
pub const Q_N: usize = 7;
/// The quantities the knot control predicts: the first `NP`, the statics' unknowns m₀, σ_c and
/// F (Newton's start) …
pub const NP: usize = 4;
/// … and the rates it checks: of m₀ and σ_c.
pub const NR: usize = 2;
const _: () = assert!(Q_M0 < NR && Q_SIGMA < NR && Q_FX < NP && Q_FY < NP);

/// What a knot keeps of its equilibrium: the unknowns, the end state and the forces at the
/// contact. The solver's Jacobian and sensitivities, which only the knot's rates needed, stay
/// with the solver's memory: a knot is copied at each knot of the track and at each iterate
/// of an event's location, and is 40 % smaller without them.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct KnotSolution {
    /// The unknowns.
    pub x: Unknowns,
    /// The end state at the contact.
    pub end: KnotEnd,
    /// Normal force N (reduced).
    pub normal: f64,
    /// Tangential force T (reduced).
    pub tangential: f64,
    /// Slip coordinate q_s.
    pub slip: f64,
    /// Surface angle β of a contact on a circle (else 0).
    pub beta: f64,
    /// Determinant of the residual Jacobian.
    pub jac_det: f64,
}

/// The end state a knot keeps (see [`crate::model::statics::shooting::EndState`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct KnotEnd {
    /// (x, y, ψ, m) at the contact.
    pub y: [f64; 4],
    /// Largest |ψ − ψ_rest| along the whisker [rad].
    pub max_deflection: f64,
}

impl From<&Solution> for KnotSolution {
    fn from(s: &Solution) -> Self {
        Self {
            x: s.x,
            end: KnotEnd {
                y: s.end.y,
                max_deflection: s.end.max_deflection,
            },
            normal: s.normal,
            tangential: s.tangential,
            slip: s.slip,
            beta: s.beta,
            jac_det: s.jac_det,
        }
    }
}

/// One solved equilibrium with its rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Knot {
    /// Time [s].
    pub t: f64,
    /// The base at that time.
    pub clamp: Clamp,
    /// The contact at that time.
    pub spec: ContactSpec,
    /// The equilibrium.
    pub sol: KnotSolution,
    /// Its rates.
    pub rates: Rates,
    /// Values of the interpolated quantities.
    pub q: [f64; NQ],
    /// Their time derivatives.
    pub qd: [f64; NQ],
}

/// Value, first and second derivative of the cubic Hermite interpolant between two knots.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Interp {
    /// Values.
    pub v: [f64; NQ],
    /// d/dt.
    pub d: [f64; NQ],
    /// d²/dt².
    pub dd: [f64; NQ],
}

/// A knot's time, values and rates: what the spacing control and the predictor keep of a knot
/// the track has passed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PastKnot {
    /// Time [s].
    pub t: f64,
    /// Values of the interpolated quantities.
    pub q: [f64; NQ],
    /// Their time derivatives.
    pub qd: [f64; NQ],
}

impl PastKnot {
    /// The values and rates of `k`.
    pub fn of(k: &Knot) -> Self {
        Self {
            t: k.t,
            q: k.q,
            qd: k.qd,
        }
    }
}

/// The cubic Hermite basis on the unit interval at `u` and its first two derivatives in u:
/// weights of `(p0, h·m0, p1, h·m1)` for the value, the rate (×h) and the second derivative (×h²).
struct HermiteWeights {
    v: [f64; 4],
    d: [f64; 4],
    dd: [f64; 4],
}

impl HermiteWeights {
    fn at(u: f64) -> Self {
        let (u2, u3) = (u * u, u * u * u);
        Self {
            v: [
                2.0 * u3 - 3.0 * u2 + 1.0,
                u3 - 2.0 * u2 + u,
                -2.0 * u3 + 3.0 * u2,
                u3 - u2,
            ],
            d: [
                6.0 * u2 - 6.0 * u,
                3.0 * u2 - 4.0 * u + 1.0,
                -6.0 * u2 + 6.0 * u,
                3.0 * u2 - 2.0 * u,
            ],
            dd: [
                12.0 * u - 6.0,
                6.0 * u - 4.0,
                -12.0 * u + 6.0,
                6.0 * u - 2.0,
            ],
        }
    }
}

/// `w · (p0, m0, p1, m1)`.
#[inline(always)]
fn dot4(w: &[f64; 4], x: [f64; 4]) -> f64 {
    w[0] * x[0] + w[1] * x[1] + w[2] * x[2] + w[3] * x[3]
}

/// Values (the first [`NP`] quantities) and rates (the first [`NR`]) at `t` of the cubic
/// Hermite polynomial through `p` and `a`, extrapolated beyond `a.t`: the predictor of the next
/// knot. At `a.t + h`, with H = a.t + h − p.t, the value
/// misses by q⁗·H²h²/24 — 16·(H/h)² times the largest interpolation error on `[a.t, a.t + h]`,
/// q⁗·h⁴/384 — and the rate by q⁗·H·h·(H + h)/12.
pub fn extrapolate_cubic(p: &PastKnot, a: &PastKnot, t: f64) -> ([f64; NP], [f64; NR]) {
    let h = a.t - p.t;
    let w = HermiteWeights::at((t - p.t) / h);
    let x = |i: usize| [p.q[i], p.qd[i] * h, a.q[i], a.qd[i] * h];
    (
        std::array::from_fn(|i| dot4(&w.v, x(i))),
        std::array::from_fn(|i| dot4(&w.d, x(i)) / h),
    )
}

/// The cubic predictor's miss at a knot, `q − predicted`, with its scale H²h²
/// ([`extrapolate_cubic`]: the miss is q⁗·H²h²/24). Along a smooth stretch q⁗ changes little
/// from one knot to the next, so the next miss is about this one times the ratio of the scales:
/// adding that to the next prediction starts Newton closer to the solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictorMiss {
    /// `q − predicted` at the knot (the first [`NP`] quantities).
    pub q: [f64; NP],
    /// H²h² of that extrapolation [s⁴].
    pub scale: f64,
}

impl PredictorMiss {
    /// The miss of `predicted` (made with scale H²h²) at the knot `q`.
    pub fn of(q: &[f64; NQ], predicted: &[f64; NP], scale: f64) -> Self {
        Self {
            q: std::array::from_fn(|i| q[i] - predicted[i]),
            scale,
        }
    }

    /// `predicted` (made with scale H²h²) plus this miss carried over to it.
    pub fn corrected(&self, predicted: &[f64; NP], scale: f64) -> [f64; NP] {
        let f = scale / self.scale;
        std::array::from_fn(|i| predicted[i] + f * self.q[i])
    }
}

/// One quantity of the interpolant between two knots as a polynomial in τ = t − t_a,
/// `c₀ + c₁τ + c₂τ² + c₃τ³`: built once per stretch, for the per-step uses that need one or
/// two quantities (no weights and no division per evaluation). Equal to [`hermite`]'s numbers
/// up to rounding inside [t_a, t_b]; unlike it, it does not clamp t (callers stay inside).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Cubic {
    t_a: f64,
    /// t_b [s] (for the range check of debug builds).
    t_b: f64,
    c: [f64; 4],
}

impl Cubic {
    /// Quantity `i` between `a` and `b` (constant at b's value if they coincide).
    pub fn between(a: &Knot, b: &Knot, i: usize) -> Self {
        let h = b.t - a.t;
        if h <= 0.0 {
            return Self {
                t_a: b.t,
                t_b: b.t,
                c: [b.q[i], 0.0, 0.0, 0.0],
            };
        }
        let (p0, p1, m0, m1) = (a.q[i], b.q[i], a.qd[i], b.qd[i]);
        Self {
            t_a: a.t,
            t_b: b.t,
            c: [
                p0,
                m0,
                (3.0 * (p1 - p0) - h * (2.0 * m0 + m1)) / (h * h),
                (2.0 * (p0 - p1) + h * (m0 + m1)) / (h * h * h),
            ],
        }
    }

    /// Whether `t` lies in the stretch (up to rounding), where the cubic is the interpolant.
    fn covers(&self, t: f64) -> bool {
        let slack = 1e-9 * t.abs().max(1.0) * 1e-3;
        t >= self.t_a - slack && t <= self.t_b + slack
    }

    /// The value at `t` [s].
    #[inline]
    pub fn value(&self, t: f64) -> f64 {
        debug_assert!(self.covers(t), "{t} outside [{}, {}]", self.t_a, self.t_b);
        let x = t - self.t_a;
        self.c[0] + x * (self.c[1] + x * (self.c[2] + x * self.c[3]))
    }

    /// The second time derivative at `t` [s].
    #[inline]
    pub fn second(&self, t: f64) -> f64 {
        debug_assert!(self.covers(t), "{t} outside [{}, {}]", self.t_a, self.t_b);
        2.0 * self.c[2] + 6.0 * self.c[3] * (t - self.t_a)
    }
}

/// The quantities a step reads from the track without a sample: m₀ and a (the forcing's
/// accelerations) and σ_c (the drift check), between the knots at `key` = (t_a, t_b).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepCubics {
    /// (t_a, t_b) [s] of the stretch.
    pub key: (f64, f64),
    /// m₀.
    pub m0: Cubic,
    /// The clamped slope datum a.
    pub a: Cubic,
    /// σ_c.
    pub sigma: Cubic,
}

impl StepCubics {
    /// The cubics between `a` and `b`.
    pub fn between(a: &Knot, b: &Knot) -> Self {
        Self {
            key: (a.t, b.t),
            m0: Cubic::between(a, b, Q_M0),
            a: Cubic::between(a, b, Q_A),
            sigma: Cubic::between(a, b, Q_SIGMA),
        }
    }
}

/// Interpolates between `a` and `b` at `t` (clamped into [a.t, b.t]).
pub fn hermite(a: &Knot, b: &Knot, t: f64) -> Interp {
    let h = b.t - a.t;
    let mut out = Interp::default();
    if h <= 0.0 {
        out.v = b.q;
        out.d = b.qd;
        return out;
    }
    let w = HermiteWeights::at(((t - a.t) / h).clamp(0.0, 1.0));
    for i in 0..NQ {
        let x = [a.q[i], a.qd[i] * h, b.q[i], b.qd[i] * h];
        out.v[i] = dot4(&w.v, x);
        out.d[i] = dot4(&w.d, x) / h;
        out.dd[i] = dot4(&w.dd, x) / (h * h);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a quartic (q⁗ constant) the miss carried from one knot to the next, scaled, is the
    /// next miss exactly: the corrected prediction is the value.
    #[test]
    fn a_carried_miss_corrects_the_prediction_where_the_fourth_derivative_is_steady() {
        let knot = |t: f64| {
            let mut k = PastKnot {
                t,
                q: [0.0; NQ],
                qd: [0.0; NQ],
            };
            (k.q[0], k.qd[0]) = (0.3 * t.powi(4) - t, 1.2 * t.powi(3) - 1.0);
            k
        };
        let (p, a, b, c) = (knot(0.2), knot(0.5), knot(0.7), knot(1.0));
        let (pred_b, _) = extrapolate_cubic(&p, &a, b.t);
        let scale = |p: &PastKnot, a: &PastKnot, t: f64| {
            let (big, h) = (t - p.t, t - a.t);
            big * big * h * h
        };
        let miss = PredictorMiss::of(&b.q, &pred_b, scale(&p, &a, b.t));
        let (pred_c, _) = extrapolate_cubic(&a, &b, c.t);
        let corrected = miss.corrected(&pred_c, scale(&a, &b, c.t));
        assert!((pred_c[0] - c.q[0]).abs() > 1e-3);
        assert!(
            (corrected[0] - c.q[0]).abs() < 1e-12,
            "{}",
            corrected[0] - c.q[0]
        );
    }

    #[test]
    fn cubic_extrapolation_is_exact_for_cubics_and_has_the_stated_error_for_quartics() {
        let knot = |t: f64, f: &dyn Fn(f64) -> (f64, f64)| {
            let mut k = PastKnot {
                t,
                q: [0.0; NQ],
                qd: [0.0; NQ],
            };
            (k.q[0], k.qd[0]) = f(t);
            k
        };
        let cubic = |t: f64| (1.0 - 2.0 * t + 0.5 * t * t * t, -2.0 + 1.5 * t * t);
        let quartic = |t: f64| (t.powi(4), 4.0 * t.powi(3));
        let (hp, h) = (0.2, 0.1);
        for (f, q4) in [
            (&cubic as &dyn Fn(f64) -> (f64, f64), 0.0),
            (&quartic, 24.0),
        ] {
            let (p, a) = (knot(0.3, f), knot(0.5, f));
            let (v, d) = extrapolate_cubic(&p, &a, 0.5 + h);
            let big = hp + h;
            let err = v[0] - f(0.5 + h).0;
            let stated = q4 * big * big * h * h / 24.0;
            assert!((err.abs() - stated).abs() < 1e-13, "{err} vs {stated}");
            let err = d[0] - f(0.5 + h).1;
            let stated = q4 * big * h * (big + h) / 12.0;
            assert!((err.abs() - stated).abs() < 1e-12, "{err} vs {stated}");
        }
    }

    #[test]
    fn hermite_reproduces_cubics() {
        // q(t) = 1 + 2t − t² + 0.5t³ on [0.1, 0.4].
        let f = |t: f64| 1.0 + 2.0 * t - t * t + 0.5 * t * t * t;
        let df = |t: f64| 2.0 - 2.0 * t + 1.5 * t * t;
        let knot = |t: f64| {
            let mut q = [0.0; NQ];
            let mut qd = [0.0; NQ];
            q[0] = f(t);
            qd[0] = df(t);
            (t, q, qd)
        };
        let (ta, qa, qda) = knot(0.1);
        let (tb, qb, qdb) = knot(0.4);
        let dummy = crate::model::statics::solve_runtime(
            &Clamp {
                base: [0.0, 0.0],
                angle: 0.0,
                curvature: 0.0,
                sigma_tip: 0.95,
            },
            &ContactSpec {
                surface: crate::model::statics::Surface::Point { p: [0.8, 0.0] },
                at: crate::model::statics::WhiskerPoint::Interior,
                mu: 0.0,
                friction: crate::model::statics::Friction::Slide { dir: 1.0 },
                side: 1.0,
                orient: 1.0,
            },
            crate::model::statics::Unknowns {
                sigma: 0.8,
                ..Default::default()
            },
        )
        .unwrap();
        let mk = |t, q, qd| Knot {
            t,
            clamp: Clamp {
                base: [0.0, 0.0],
                angle: 0.0,
                curvature: 0.0,
                sigma_tip: 0.95,
            },
            spec: dummy_spec(),
            sol: KnotSolution::from(&dummy),
            rates: Rates::default(),
            q,
            qd,
        };
        let (a, b) = (mk(ta, qa, qda), mk(tb, qb, qdb));
        for t in [0.1, 0.2, 0.33, 0.4] {
            let i = hermite(&a, &b, t);
            let c = Cubic::between(&a, &b, 0);
            assert!((c.value(t) - i.v[0]).abs() < 1e-15);
            assert!((c.second(t) - i.dd[0]).abs() < 1e-13);
            assert!((i.v[0] - f(t)).abs() < 1e-14);
            assert!((i.d[0] - df(t)).abs() < 1e-13);
            assert!((i.dd[0] - (-2.0 + 3.0 * t)).abs() < 1e-12);
        }
    }

    fn dummy_spec() -> ContactSpec {
        ContactSpec {
            surface: crate::model::statics::Surface::Point { p: [0.8, 0.0] },
            at: crate::model::statics::WhiskerPoint::Interior,
            mu: 0.0,
            friction: crate::model::statics::Friction::Slide { dir: 1.0 },
            side: 1.0,
            orient: 1.0,
        }
    }
}
