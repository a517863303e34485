//! Small-angle static profiles: solutions of `(s⁴U'')'' = 0` (eq 30), the shapes of the
//! quasi-static evolution in the linearized model, and their exact projection on modes.
//!
//! Every solution is `U = c₀ + c₁s + c₂/s + c₃/s²`, so `s⁴U'' = 2c₂s + 6c₃` and
//! `(s⁴U'')' = 2c₂`. A [`QsProfile`] is such a shape on `[split, 1]` continued straight on the
//! tip side of `split` (beyond a contact the whisker carries no load, so it is straight).
//!
//! Projection: for a mode V with `(s⁴V'')'' = κ²s²V` and a static φ, integrating by parts twice
//! gives `κ²∫_p^q s²φV ds = [C(φ, V)]_p^q` with the concomitant
//! `C(A, B) = A·W_B − A'·M_B + M_A·B' − W_A·B` (M = s⁴(·)'', W = (s⁴(·)'')'), so the projection
//! needs only the mode's values at the ends of each piece — no quadrature.

use crate::model::modes::ShapeTuple;

/// The concomitant `C(A, B) = A·W_B − A'·M_B + M_A·B' − W_A·B` at one point.
#[inline]
pub fn concomitant(a: &ShapeTuple, b: &ShapeTuple) -> f64 {
    a.v * b.w - a.dv * b.m + a.m * b.dv - a.w * b.v
}

/// A solution `U = c₀ + c₁s + c₂/s + c₃/s²` of the small-angle static equation (eq 30).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StaticShape {
    /// Coefficients of 1, s, 1/s, 1/s².
    pub c: [f64; 4],
}

/// One linear condition on a static shape: component `which` (0 = U, 1 = U', 2 = s⁴U'',
/// 3 = (s⁴U'')') at `s` equals `value`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Condition {
    /// Position s.
    pub s: f64,
    /// Component index into [`ShapeTuple::as_array`].
    pub which: usize,
    /// Imposed value.
    pub value: f64,
}

impl StaticShape {
    /// The shape `a + b·s` (rigid motion: translation and rotation).
    pub fn linear(a: f64, b: f64) -> Self {
        Self {
            c: [a, b, 0.0, 0.0],
        }
    }

    /// The static shape meeting four conditions (two at each end of a contact span, as the
    /// modes' boundary conditions). `None` when they do not determine a shape.
    pub fn from_conditions(conds: [Condition; 4]) -> Option<Self> {
        let mut m = [[0.0; 5]; 4];
        for (row, cond) in m.iter_mut().zip(&conds) {
            let basis = basis_tuples(cond.s);
            for (k, b) in basis.iter().enumerate() {
                row[k] = b[cond.which];
            }
            row[4] = cond.value;
        }
        solve4(m).map(|c| Self { c })
    }

    /// `[U, U', s⁴U'', (s⁴U'')']` at s.
    pub fn tuple(&self, s: f64) -> ShapeTuple {
        let [c0, c1, c2, c3] = self.c;
        ShapeTuple {
            v: c0 + c1 * s + c2 / s + c3 / (s * s),
            dv: c1 - c2 / (s * s) - 2.0 * c3 / (s * s * s),
            m: 2.0 * c2 * s + 6.0 * c3,
            w: 2.0 * c2,
        }
    }

    /// `a·self + b·other`.
    pub fn combine(&self, a: f64, other: &Self, b: f64) -> Self {
        let mut c = [0.0; 4];
        for (k, ck) in c.iter_mut().enumerate() {
            *ck = a * self.c[k] + b * other.c[k];
        }
        Self { c }
    }
}

/// Tuples of the four basis functions 1, s, 1/s, 1/s² at s.
fn basis_tuples(s: f64) -> [[f64; 4]; 4] {
    [
        [1.0, 0.0, 0.0, 0.0],
        [s, 1.0, 0.0, 0.0],
        [1.0 / s, -1.0 / (s * s), 2.0 * s, 2.0],
        [1.0 / (s * s), -2.0 / (s * s * s), 6.0, 0.0],
    ]
}

/// Solves a 4×4 system given as an augmented matrix, partial pivoting.
fn solve4(mut m: [[f64; 5]; 4]) -> Option<[f64; 4]> {
    for c in 0..4 {
        let p = (c..4).max_by(|&a, &b| m[a][c].abs().total_cmp(&m[b][c].abs()))?;
        if m[p][c].abs() < 1e-300 {
            return None;
        }
        m.swap(p, c);
        for r in 0..4 {
            if r != c {
                let f = m[r][c] / m[c][c];
                for k in c..5 {
                    m[r][k] -= f * m[c][k];
                }
            }
        }
    }
    let x = [
        m[0][4] / m[0][0],
        m[1][4] / m[1][1],
        m[2][4] / m[2][2],
        m[3][4] / m[3][3],
    ];
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// A quasi-static profile on `[s_tip, 1]` (reduced units, displacement in the direction of
/// protraction): `outer` on `[split, 1]`, continued straight below `split`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct QsProfile {
    /// Where the static shape ends and the straight continuation begins (the contact point;
    /// any value ≤ s_tip for a whisker without contact).
    pub split: f64,
    /// The static shape on `[split, 1]`.
    pub outer: StaticShape,
}

impl QsProfile {
    /// A rigid profile `a + b·s` everywhere.
    pub fn rigid(a: f64, b: f64) -> Self {
        Self {
            split: 0.0,
            outer: StaticShape::linear(a, b),
        }
    }

    /// A static shape on `[split, 1]`, straight beyond.
    pub fn with_contact(split: f64, outer: StaticShape) -> Self {
        Self { split, outer }
    }

    /// `[U, U', s⁴U'', (s⁴U'')']` at s (the straight part has no moment and no shear).
    pub fn tuple(&self, s: f64) -> ShapeTuple {
        if s >= self.split {
            self.outer.tuple(s)
        } else {
            let at = self.outer.tuple(self.split);
            ShapeTuple {
                v: at.v + at.dv * (s - self.split),
                dv: at.dv,
                m: 0.0,
                w: 0.0,
            }
        }
    }

    /// `U(s)`.
    pub fn value(&self, s: f64) -> f64 {
        self.tuple(s).v
    }

    /// `a·self`.
    pub fn scaled(&self, a: f64) -> Self {
        Self {
            split: self.split,
            outer: self.outer.combine(a, &self.outer, 0.0),
        }
    }

    /// `a·self + b·other`; both must share `split`.
    pub fn combine(&self, a: f64, other: &Self, b: f64) -> Self {
        debug_assert!(self.split == other.split || a == 0.0 || b == 0.0);
        let split = if a == 0.0 { other.split } else { self.split };
        Self {
            split,
            outer: self.outer.combine(a, &other.outer, b),
        }
    }

    /// `∫_ε¹ s²·U·V ds` for a mode with eigenvalue `kappa` on `[eps, 1]`, from the mode's tuples
    /// at ε, at 1 and — when the profile's split lies inside (ε, 1) — at the split.
    pub fn project(
        &self,
        kappa: f64,
        eps: f64,
        at_eps: &ShapeTuple,
        at_base: &ShapeTuple,
        at_split: Option<&ShapeTuple>,
    ) -> f64 {
        let top = concomitant(&self.outer.tuple(1.0), at_base);
        let total = if self.split > eps && self.split < 1.0 {
            let mid = at_split.expect(
                "mode values at the split are needed when the split lies inside the domain",
            );
            let at = self.outer.tuple(self.split);
            let straight = ShapeTuple {
                v: at.v,
                dv: at.dv,
                m: 0.0,
                w: 0.0,
            };
            let outer_part = top - concomitant(&at, mid);
            let inner_part = concomitant(&straight, mid) - concomitant(&self.tuple(eps), at_eps);
            outer_part + inner_part
        } else {
            top - concomitant(&self.tuple(eps), at_eps)
        };
        total / (kappa * kappa)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shock_profile_is_eq_43() {
        // U(1) = 0, U'(1) = −1, U(ε) = 0, U''(ε) = 0: the quasi-static profile after the shock
        // per unit γt (eq 43).
        let eps = 0.2;
        let h = StaticShape::from_conditions([
            Condition {
                s: 1.0,
                which: 0,
                value: 0.0,
            },
            Condition {
                s: 1.0,
                which: 1,
                value: -1.0,
            },
            Condition {
                s: eps,
                which: 0,
                value: 0.0,
            },
            Condition {
                s: eps,
                which: 2,
                value: 0.0,
            },
        ])
        .unwrap();
        for k in 0..=20 {
            let s = eps + (1.0 - eps) * k as f64 / 20.0;
            let eq43 = (1.0 - s) * (2.0 * s * s + eps * eps * (1.0 + s) - eps * s * (3.0 + s))
                / (2.0 * (1.0 - eps).powi(2) * s * s);
            assert!((h.tuple(s).v - eq43).abs() < 1e-14, "s = {s}");
        }
        // U''(1) = −3ε/(1−ε), i.e. κ_qs = θ'(1) = −U''(1) = +3εγt/(1−ε).
        assert!((h.tuple(1.0).m + 3.0 * eps / (1.0 - eps)).abs() < 1e-13);
    }

    #[test]
    fn continuation_is_straight_and_tangent() {
        let p = QsProfile::with_contact(
            0.3,
            StaticShape {
                c: [0.1, -0.2, 0.05, -0.01],
            },
        );
        let at = p.tuple(0.3);
        let below = p.tuple(0.1);
        assert!((below.v - (at.v + at.dv * (0.1 - 0.3))).abs() < 1e-15);
        assert_eq!(below.dv, at.dv);
        assert_eq!((below.m, below.w), (0.0, 0.0));
    }
}
