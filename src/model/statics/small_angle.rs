//! Small-angle closed forms of the contact statics: solutions of `(s⁴U'')'' = 0` (eq 30) on
//! `[ε, 1]` for a whisker whose base lies at the origin with its tangent along +x, U being the
//! displacement along +y (the protraction side), lengths reduced by L. They are the run-time
//! fast path for barely deflected whiskers (a fresh contact) and the oracles the nonlinear
//! statics are tested against. With `θ = −U'`, the reduced base curvature is `κ = −U''(1)` and
//! the transverse contact force is `F_y = (s⁴U'')'` (shear, constant between base and contact).

use crate::model::dynamics::profile::{Condition, StaticShape};
use crate::model::modes::exact::brent;

/// A small-angle equilibrium.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmallAngle {
    /// Contact position ε.
    pub eps: f64,
    /// Static shape on [ε, 1].
    pub shape: StaticShape,
}

impl SmallAngle {
    /// Reduced base curvature `−U''(1)`.
    pub fn kappa(&self) -> f64 {
        -self.shape.tuple(1.0).m
    }
    /// Reduced transverse contact force `(s⁴U'')'`.
    pub fn force_y(&self) -> f64 {
        self.shape.tuple(1.0).w
    }
    /// Displacement at the contact.
    pub fn deflection(&self) -> f64 {
        self.shape.tuple(self.eps).v
    }
}

fn clamped_base(eps: f64, c3: Condition, c4: Condition) -> StaticShape {
    let _ = eps;
    StaticShape::from_conditions([
        Condition {
            s: 1.0,
            which: 0,
            value: 0.0,
        },
        Condition {
            s: 1.0,
            which: 1,
            value: 0.0,
        },
        c3,
        c4,
    ])
    .expect("clamped-base static shapes are determined for 0 < ε < 1")
}

/// The whisker pinned at ε with displacement `d` there and no moment (rolling over a point):
/// `U(ε) = d, (s⁴U'')(ε) = 0`. For a base rotated by θ against a fixed point this is eq 43
/// with d = −θ(1 − ε).
pub fn pinned(eps: f64, d: f64) -> SmallAngle {
    SmallAngle {
        eps,
        shape: clamped_base(
            eps,
            Condition {
                s: eps,
                which: 0,
                value: d,
            },
            Condition {
                s: eps,
                which: 2,
                value: 0.0,
            },
        ),
    }
}

/// The whisker passing over the point (x, y): ε = 1 − x, U(ε) = y.
pub fn over_point(x: f64, y: f64) -> SmallAngle {
    pinned(1.0 - x, y)
}

/// The whisker tangent to the line `y = y0 + slope·x` with no moment at the contact (sliding on
/// a face): finds ε ∈ (1 − sigma_tip, 1) with `U(ε) = y0 + slope·(1 − ε)`, `U'(ε) = −slope`.
pub fn tangent_to_line(y0: f64, slope: f64, sigma_tip: f64) -> Option<SmallAngle> {
    let shape_at = |eps: f64| {
        clamped_base(
            eps,
            Condition {
                s: eps,
                which: 1,
                value: -slope,
            },
            Condition {
                s: eps,
                which: 2,
                value: 0.0,
            },
        )
    };
    let g = |eps: f64| shape_at(eps).tuple(eps).v - (y0 + slope * (1.0 - eps));
    let eps = bracket_root(g, 1.0 - sigma_tip, 1.0 - 1e-9)?;
    Some(SmallAngle {
        eps,
        shape: shape_at(eps),
    })
}

/// The whisker tangent to the circle (center (xc, yc), radius r) lying on its `side`
/// (−1: the whisker passes below the circle, +1: above), pinned with no moment.
pub fn tangent_to_circle(
    xc: f64,
    yc: f64,
    r: f64,
    side: f64,
    sigma_tip: f64,
) -> Option<SmallAngle> {
    // Circle boundary seen from the whisker: y(x) = yc + side·√(r² − (x − xc)²), with the
    // whisker's slope dU/dσ ≈ dy/dx there.
    let surf = |x: f64| {
        let q = (r * r - (x - xc) * (x - xc)).max(0.0).sqrt();
        (yc + side * q, -side * (x - xc) / q.max(1e-300))
    };
    let h = |eps: f64| {
        let (y, dy) = surf(1.0 - eps);
        let sa = pinned(eps, y);
        -sa.shape.tuple(eps).dv - dy
    };
    let lo = (1.0 - sigma_tip).max(1.0 - xc - r + 1e-12);
    let hi = (1.0 - xc + r - 1e-12).min(1.0 - 1e-9);
    let eps = bracket_root(h, lo, hi)?;
    Some(pinned(eps, surf(1.0 - eps).0))
}

/// The tip (σ_tip) resting on the line `y = y0 + slope·x`.
pub fn tip_on_line(y0: f64, slope: f64, sigma_tip: f64) -> SmallAngle {
    pinned(1.0 - sigma_tip, y0 + slope * sigma_tip)
}

/// A root of `g` in [lo, hi] found by scanning 400 cells and refining with Brent's method.
fn bracket_root(g: impl Fn(f64) -> f64, lo: f64, hi: f64) -> Option<f64> {
    if lo >= hi || lo.is_nan() || hi.is_nan() {
        return None;
    }
    let n = 400;
    let mut a = lo;
    let mut ga = g(a);
    for k in 1..=n {
        let b = lo + (hi - lo) * k as f64 / n as f64;
        let gb = g(b);
        if ga == 0.0 {
            return Some(a);
        }
        if (ga > 0.0) != (gb > 0.0) {
            return Some(brent(&g, a, b, ga, gb));
        }
        a = b;
        ga = gb;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pinned_rotation_is_eq_43() {
        // A base rotated by θ against a fixed point at ε: d = −θ(1 − ε); then κ = 3εθ/(1 − ε)
        // (the quasi-static part of the shock, κ_qs = 3εγt/(1 − ε)).
        let (eps, theta) = (0.2, 1e-3);
        let sa = pinned(eps, -theta * (1.0 - eps));
        assert!((sa.kappa() - 3.0 * eps * theta / (1.0 - eps)).abs() < 1e-15);
    }

    #[test]
    fn line_tangency_holds() {
        // Analytically y0 = −slope·(1 − ε)/(1 + 2ε): ε = 1/3 for y0 = −0.02, slope = 0.05.
        let sa = tangent_to_line(-0.02, 0.05, 0.95).unwrap();
        assert!((sa.eps - 1.0 / 3.0).abs() < 1e-12);
        let t = sa.shape.tuple(sa.eps);
        assert!((t.dv + 0.05).abs() < 1e-12);
        assert!(t.m.abs() < 1e-12);
        assert!((t.v - (-0.02 + 0.05 * (1.0 - sa.eps))).abs() < 1e-12);
    }
}
