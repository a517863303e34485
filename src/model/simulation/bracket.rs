//! A sign change of a function of time narrowed to a tolerance: regula falsi with the
//! Anderson–Björck modification, the root finder of the events (between knots, on full solves)
//! and of the first touch (on the rest shape's gap). Each evaluation is costly (a solve, a
//! placement of the whisker): the iterates are what the caller evaluates, one at a time.

/// Which end an evaluation replaced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// The end where g ≥ 0 (before the event).
    Lo,
    /// The end where g < 0 (the event has happened).
    Hi,
}

/// Times `lo < hi` [s] with g(lo) ≥ 0 > g(hi).
#[derive(Debug, Clone, Copy)]
pub struct Bracket {
    /// Before the sign change.
    pub lo: f64,
    /// After it.
    pub hi: f64,
    g_lo: f64,
    g_hi: f64,
    /// The end replaced last (None at the start).
    last: Option<End>,
    /// Values are used (else g is only a sign: bisection).
    values: bool,
}

impl Bracket {
    /// The bracket `[lo, hi]` with g's values there.
    pub fn new((lo, g_lo): (f64, f64), (hi, g_hi): (f64, f64)) -> Self {
        Self {
            lo,
            hi,
            g_lo,
            g_hi,
            last: None,
            values: true,
        }
    }

    /// The bracket `[lo, hi]` of a function known only by its sign: bisection.
    pub fn of_signs(lo: f64, hi: f64) -> Self {
        Self {
            values: false,
            ..Self::new((lo, 1.0), (hi, -1.0))
        }
    }

    /// The next time to evaluate, or None once the bracket is `tol` [s] wide or less.
    pub fn next(&self, tol: f64) -> Option<f64> {
        let (lo, hi) = (self.lo, self.hi);
        if hi - lo <= tol {
            return None;
        }
        let (g_lo, g_hi) = (self.g_lo, self.g_hi);
        let mut tm = if self.values && g_lo.is_finite() && g_hi.is_finite() && g_lo != g_hi {
            lo + (hi - lo) * g_lo / (g_lo - g_hi)
        } else {
            0.5 * (lo + hi)
        };
        // Outside the bracket (or not a number): bisect.
        if !(tm >= lo && tm <= hi) {
            tm = 0.5 * (lo + hi);
        }
        // An estimate within the tolerance of an end (or rounded onto it: a root at that end,
        // g there ~1e-16) is as good as that end: half the tolerance past it instead, which
        // closes the bracket if the root lies that close. (Bisecting such estimates took up
        // to 30 evaluations.)
        Some(tm.clamp(lo + 0.5 * tol, hi - 0.5 * tol))
    }

    /// Records g at `t` (a time from [`Self::next`]): g ≥ 0 replaces lo, else hi. When one
    /// end is replaced twice in a row, the other's value is scaled down by 1 − g/g_replaced
    /// (halved if that is not positive), so that it moves too.
    pub fn update(&mut self, t: f64, g: f64) -> End {
        if g >= 0.0 {
            if self.last == Some(End::Lo) {
                let m = 1.0 - g / self.g_lo;
                self.g_hi *= if m > 0.0 { m } else { 0.5 };
            }
            (self.lo, self.g_lo) = (t, g);
            self.last = Some(End::Lo);
            End::Lo
        } else {
            if self.last == Some(End::Hi) {
                let m = 1.0 - g / self.g_hi;
                self.g_lo *= if m > 0.0 { m } else { 0.5 };
            }
            (self.hi, self.g_hi) = (t, g);
            self.last = Some(End::Hi);
            End::Hi
        }
    }

    /// g cannot be evaluated at `t` (a solve failed there, past the end of its branch): `t`
    /// counts as after the sign change, with g = −1.
    pub fn failed_at(&mut self, t: f64) {
        (self.hi, self.g_hi) = (t, -1.0);
    }

    /// `t` is after the sign change, g's value there unknown: the next estimate bisects.
    pub fn unknown_at(&mut self, t: f64) {
        (self.hi, self.g_hi) = (t, f64::NAN);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Narrows the bracket of `g` on [lo, hi] to `tol`; returns it and the evaluations.
    fn solve(g: impl Fn(f64) -> f64, lo: f64, hi: f64, tol: f64) -> (Bracket, usize) {
        let mut b = Bracket::new((lo, g(lo)), (hi, g(hi)));
        let mut n = 0;
        while let Some(t) = b.next(tol) {
            b.update(t, g(t));
            n += 1;
            assert!(n < 200, "no convergence");
        }
        (b, n)
    }

    fn assert_brackets(b: &Bracket, root: f64, tol: f64) {
        assert!(b.lo <= root && root <= b.hi, "{b:?} misses {root}");
        assert!(b.hi - b.lo <= tol, "{b:?} wider than {tol}");
    }

    #[test]
    fn a_straight_line_is_bracketed_in_two_evaluations() {
        let (root, tol) = (0.37, 1e-12);
        let (b, n) = solve(|t| root - t, 0.0, 1.0, tol);
        assert_brackets(&b, root, tol);
        assert!(n <= 2, "{n} evaluations");
    }

    /// A root at the bracket's end, where g is zero to rounding: the estimate rounds onto the
    /// end, and the next evaluation half a tolerance past it closes the bracket (bisecting
    /// such estimates took ~30 evaluations).
    #[test]
    fn a_root_at_the_end_is_closed_at_once() {
        let (lo, tol) = (1.25, 1e-12);
        let g = |t: f64| {
            if t <= lo {
                4e-16
            } else {
                -3e-2 * (t - lo) / 1e-4
            }
        };
        let (b, n) = solve(g, lo, lo + 1e-4, tol);
        assert!(b.hi - b.lo <= tol && b.lo == lo, "{b:?}");
        assert!(n <= 2, "{n} evaluations");
    }

    #[test]
    fn a_curved_function_takes_far_fewer_evaluations_than_bisection() {
        let tol = 1e-12;
        // Bisection takes 40 evaluations on [0, 1]. Roots of 1 − e^{k(t − r)} near either end
        // and in the middle, and of cos t − c on [0, 2].
        for k in [1.0, 3.0] {
            for r in [0.01, 0.5, 0.97] {
                let (b, n) = solve(|t| 1.0 - (k * (t - r)).exp(), 0.0, 1.0, tol);
                assert_brackets(&b, r, tol);
                assert!(n <= 10, "k {k}, root {r}: {n} evaluations");
            }
        }
        for c in [0.9, 0.3, -0.3] {
            let (b, n) = solve(|t| t.cos() - c, 0.0, 2.0, tol);
            assert_brackets(&b, c.acos(), 2.0 * tol);
            assert!(n <= 10, "cos t = {c}: {n} evaluations");
        }
        // A strongly convex one (e^{10 t} across the bracket) converges, more slowly: the
        // scaling moves the far end only by halves of its value.
        let (b, n) = solve(|t| 1.0 - (10.0 * (t - 0.5)).exp(), 0.0, 1.0, tol);
        assert_brackets(&b, 0.5, tol);
        assert!(n < 40, "{n} evaluations");
    }

    #[test]
    fn signs_alone_bisect() {
        let (root, tol) = (0.3, 1e-9);
        let mut b = Bracket::of_signs(0.0, 1.0);
        let mut n = 0;
        while let Some(t) = b.next(tol) {
            b.update(t, if t < root { 1.0 } else { -1.0 });
            n += 1;
        }
        assert_brackets(&b, root, tol);
        assert_eq!(n, (1.0 / tol).log2().ceil() as usize);
    }

    #[test]
    fn an_unknown_value_bisects_once() {
        let mut b = Bracket::new((0.0, 1.0), (1.0, -1.0));
        b.unknown_at(0.8);
        assert_eq!(b.next(1e-12), Some(0.4));
        b.update(0.4, 0.5);
        // Values at both ends again: regula falsi, 0.4 + 0.2·0.5/(0.5 + 0.5).
        b.update(0.6, -0.5);
        assert_eq!(b.next(1e-12), Some(0.5));
    }

    #[test]
    fn a_failed_evaluation_closes_in_from_the_far_side() {
        let mut b = Bracket::new((0.0, 1.0), (1.0, -1.0));
        b.failed_at(0.5);
        assert_eq!((b.lo, b.hi), (0.0, 0.5));
        assert_eq!(b.next(1e-12), Some(0.25));
    }
}
