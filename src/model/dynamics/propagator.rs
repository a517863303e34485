//! The exact discrete-time solution of one damped mode over a step,
//! `q̈ + 2ζωq̇ + ω²q = f(t)` with `f` linear over the step (eq 6 with the forcing of eq 42).
//!
//! Over a step h the state maps as
//! `[q, q̇](h) = Φ·[q, q̇](0) + Γ₀·f(0) + Γ₁·f(h)`, with Φ the free damped evolution and Γ the
//! integrals of the impulse response `G(t) = e^{−ζωt} sin(ω_d t)/ω_d` (eq 49) against the two
//! hat functions of the linear forcing. No truncation error for such forcing, unconditionally
//! stable, no numerical dispersion. Γ is evaluated from the particular solution when ωh ≥ ½
//! (where its cancellation costs nothing noticeable) and below from the Taylor series of the
//! impulse response, `G = Σ c_n t^n` with `c₀ = 0, c₁ = 1,
//! (n+2)(n+1)c_{n+2} = −2ζω(n+1)c_{n+1} − ω²c_n`, integrated term by term against the hats.
//!
//! Amplitudes that decay below [`FLUSH_BELOW`] are set to zero ([`flush_tiny`], which the
//! propagator applies every [`FLUSH_EVERY`] steps rather than at every one, where its compare
//! cost an eighth of a step): a whisker resting in air would otherwise decay into subnormal
//! numbers within ~20 s, where arithmetic is ~50× slower; from 1e-150 to the subnormal range
//! takes a mode seconds, not 256 steps.

/// Coefficients of one mode's step: `q' = a·q + b·q̇ + g0·f0 + g1·f1`,
/// `q̇' = c·q + d·q̇ + h0·f0 + h1·f1`.
///
/// Laid out in (q', q̇') pairs so that one step of a mode is four two-lane multiply-adds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub struct StepCoeffs {
    /// ∂q'/∂q.
    pub a: f64,
    /// ∂q̇'/∂q.
    pub c: f64,
    /// ∂q'/∂q̇.
    pub b: f64,
    /// ∂q̇'/∂q̇.
    pub d: f64,
    /// ∂q'/∂f(0).
    pub g0: f64,
    /// ∂q̇'/∂f(0).
    pub h0: f64,
    /// ∂q'/∂f(h).
    pub g1: f64,
    /// ∂q̇'/∂f(h).
    pub h1: f64,
}

/// Modal amplitudes (reduced lengths, i.e. fractions of L) and velocities below this magnitude
/// are flushed to zero: 1e-150·L is physically nothing and far above the subnormal range.
pub const FLUSH_BELOW: f64 = 1e-150;

/// Below this ωh the Γ coefficients come from the Taylor series.
const SERIES_BELOW: f64 = 0.5;

/// 1/k for k = 0..64 (entry 0 unused): the series' divisions, once.
const RECIPROCALS: [f64; 64] = {
    let mut r = [0.0; 64];
    let mut k = 1;
    while k < 64 {
        r[k] = 1.0 / k as f64;
        k += 1;
    }
    r
};

/// Steps between two flushes of tiny amplitudes.
pub const FLUSH_EVERY: u32 = 256;

/// `x`, or 0 if it is below [`FLUSH_BELOW`] in magnitude.
#[inline(always)]
pub fn flush_tiny(x: f64) -> f64 {
    if x.abs() < FLUSH_BELOW {
        0.0
    } else {
        x
    }
}

/// The Taylor-series Γ coefficients `[g0, g1, h0, h1]` over a step h of a mode with
/// 2σh = `two_sigma_h` and ω²h² = `w2h2` (see the module doc).
#[inline(always)]
fn series(two_sigma_h: f64, w2h2: f64, h: f64) -> [f64; 4] {
    // With r = h − τ: g0 = ∫₀ʰ G(r)·r/h dr, g1 = ∫₀ʰ G(r)(1 − r/h) dr, and h0, h1 the
    // same with Ġ. Term n of G (c_n rⁿ) contributes c_n hⁿ⁺¹/(n+2), c_n hⁿ⁺¹/((n+1)(n+2)),
    // n c_n hⁿ/(n+1) and c_n hⁿ/(n+1).
    // d_n = c_n·hⁿ; start at n = 1 with d₀ = 0, d₁ = h.
    let (mut c_prev, mut c) = (0.0f64, h);
    let (mut g0, mut g1, mut h0, mut h1) = (0.0, 0.0, 0.0, 0.0);
    let mut k = 1usize;
    loop {
        // Reciprocals from the table: no division in the loop.
        let (n, r1, r2) = (k as f64, RECIPROCALS[k + 1], RECIPROCALS[k + 2]);
        let ch = c * h;
        g0 += ch * r2;
        g1 += ch * r1 * r2;
        h0 += n * c * r1;
        h1 += c * r1;
        // (n+1)n·d_{n+1} = −2σ n h·d_n − ω²h²·d_{n−1}
        let next = -(two_sigma_h * n * c + w2h2 * c_prev) * r1 * RECIPROCALS[k];
        c_prev = c;
        c = next;
        k += 1;
        if (c.abs() < 1e-18 * h1.abs() && c_prev.abs() < 1e-18 * h1.abs()) || k > 60 {
            break;
        }
    }
    [g0, g1, h0, h1]
}

/// [`series`] of four modes at once, lane by lane the same operations (bit for bit): each lane
/// stops where its own series would, the loop where the last one does.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn series4_avx(two_sigma_h: [f64; 4], w2h2: [f64; 4], h: f64) -> [[f64; 4]; 4] {
    use std::arch::x86_64::*;
    let ld = |x: &[f64; 4]| _mm256_loadu_pd(x.as_ptr());
    let (tsh, w2, hv) = (ld(&two_sigma_h), ld(&w2h2), _mm256_set1_pd(h));
    let sign = _mm256_set1_pd(-0.0);
    let tiny = _mm256_set1_pd(1e-18);
    let (mut c_prev, mut c) = (_mm256_setzero_pd(), hv);
    let (mut g0, mut g1, mut h0, mut h1) = (
        _mm256_setzero_pd(),
        _mm256_setzero_pd(),
        _mm256_setzero_pd(),
        _mm256_setzero_pd(),
    );
    // All ones: the lanes still summing.
    let mut active = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    let pick = |on: __m256d, new: __m256d, old: __m256d| _mm256_blendv_pd(old, new, on);
    let mut k = 1usize;
    loop {
        let n = _mm256_set1_pd(k as f64);
        let (r1, r2) = (
            _mm256_set1_pd(RECIPROCALS[k + 1]),
            _mm256_set1_pd(RECIPROCALS[k + 2]),
        );
        let ch = _mm256_mul_pd(c, hv);
        g0 = pick(active, _mm256_add_pd(g0, _mm256_mul_pd(ch, r2)), g0);
        g1 = pick(
            active,
            _mm256_add_pd(g1, _mm256_mul_pd(_mm256_mul_pd(ch, r1), r2)),
            g1,
        );
        h0 = pick(
            active,
            _mm256_add_pd(h0, _mm256_mul_pd(_mm256_mul_pd(n, c), r1)),
            h0,
        );
        h1 = pick(active, _mm256_add_pd(h1, _mm256_mul_pd(c, r1)), h1);
        let sum = _mm256_add_pd(
            _mm256_mul_pd(_mm256_mul_pd(tsh, n), c),
            _mm256_mul_pd(w2, c_prev),
        );
        let next = _mm256_mul_pd(
            _mm256_mul_pd(_mm256_xor_pd(sum, sign), r1),
            _mm256_set1_pd(RECIPROCALS[k]),
        );
        c_prev = pick(active, c, c_prev);
        c = pick(active, next, c);
        k += 1;
        let bound = _mm256_mul_pd(tiny, _mm256_andnot_pd(sign, h1));
        let done = _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_andnot_pd(sign, c), bound),
            _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_andnot_pd(sign, c_prev), bound),
        );
        active = _mm256_andnot_pd(done, active);
        if _mm256_movemask_pd(active) == 0 || k > 60 {
            break;
        }
    }
    let st = |v: __m256d| {
        let mut o = [0.0; 4];
        _mm256_storeu_pd(o.as_mut_ptr(), v);
        o
    };
    let (g0, g1, h0, h1) = (st(g0), st(g1), st(h0), st(h1));
    std::array::from_fn(|i| [g0[i], g1[i], h0[i], h1[i]])
}

impl StepCoeffs {
    /// Coefficients for angular frequency `omega` [rad/s] (> 0), damping ratio `zeta`
    /// (0 ≤ ζ < 1) and step `h` [s] (≥ 0).
    pub fn new(omega: f64, zeta: f64, h: f64) -> Self {
        match Self::unless_series(omega, zeta, h) {
            Ok(c) => c,
            Err((mut c, [two_sigma_h, w2h2])) => {
                [c.g0, c.g1, c.h0, c.h1] = series(two_sigma_h, w2h2, h);
                c
            }
        }
    }

    /// [`Self::new`] for every `omega` into `out` (as long), bit for bit; the Taylor series
    /// of four modes at a time where `avx` says the CPU has AVX. No allocation.
    pub fn new_many(omega: &[f64], zeta: f64, h: f64, out: &mut [StepCoeffs], avx: bool) {
        // The modes whose series is due, with its arguments (at most 8 at once on the stack).
        let mut due = [(0usize, [0.0f64; 2]); 8];
        let mut pending = 0;
        let n = omega.len().min(out.len());
        for i in 0..n {
            match Self::unless_series(omega[i], zeta, h) {
                Ok(c) => out[i] = c,
                Err((c, args)) => {
                    out[i] = c;
                    due[pending] = (i, args);
                    pending += 1;
                }
            }
            if pending == due.len() || (i + 1 == n && pending > 0) {
                Self::sum_series(&due[..pending], h, out, avx);
                pending = 0;
            }
        }
    }

    /// The series of the modes `due` (index, [2σh, ω²h²]) into their coefficients.
    fn sum_series(due: &[(usize, [f64; 2])], h: f64, out: &mut [StepCoeffs], avx: bool) {
        let mut rest = due;
        #[cfg(target_arch = "x86_64")]
        if avx {
            while let Some((four, more)) = rest.split_first_chunk::<4>() {
                let tsh = four.map(|d| d.1[0]);
                let w2h2 = four.map(|d| d.1[1]);
                // SAFETY: the caller checked that the CPU supports AVX.
                let g = unsafe { series4_avx(tsh, w2h2, h) };
                for (d, g) in four.iter().zip(g) {
                    let o = &mut out[d.0];
                    [o.g0, o.g1, o.h0, o.h1] = g;
                }
                rest = more;
            }
        }
        let _ = avx;
        for &(i, [two_sigma_h, w2h2]) in rest {
            let o = &mut out[i];
            [o.g0, o.g1, o.h0, o.h1] = series(two_sigma_h, w2h2, h);
        }
    }

    /// The coefficients, or — below [`SERIES_BELOW`] in ωh — all but the Γ ones, with the
    /// arguments of their series (2σh, ω²h²).
    #[inline(always)]
    fn unless_series(omega: f64, zeta: f64, h: f64) -> Result<Self, (Self, [f64; 2])> {
        let sigma = zeta * omega;
        let wd = omega * (1.0 - zeta * zeta).sqrt();
        let e = (-sigma * h).exp();
        let (sn, cs) = (wd * h).sin_cos();
        let a = e * (cs + sigma / wd * sn);
        let b = e * sn / wd;
        let c = -omega * omega * b;
        let d = e * (cs - sigma / wd * sn);
        let free = Self {
            a,
            b,
            c,
            d,
            ..Self::default()
        };
        let closed = omega * h >= SERIES_BELOW;
        if !closed {
            return Err((free, [2.0 * sigma * h, omega * omega * h * h]));
        }
        // Particular solution q_p = α + βτ of the linear forcing f0 + (f1 − f0)τ/h.
        let w2 = omega * omega;
        // α = f0/ω² − 2σ(f1 − f0)/(hω⁴), β = (f1 − f0)/(hω²)
        let da_df0 = 1.0 / w2 + 2.0 * sigma / (h * w2 * w2);
        let da_df1 = -2.0 * sigma / (h * w2 * w2);
        let db_df0 = -1.0 / (h * w2);
        let db_df1 = 1.0 / (h * w2);
        // q(h) = a(q0 − α) + b(q̇0 − β) + α + βh ; q̇(h) = c(q0 − α) + d(q̇0 − β) + β
        let (qa, qb) = (1.0 - a, h - b);
        let (va, vb) = (-c, 1.0 - d);
        Ok(Self {
            g0: qa * da_df0 + qb * db_df0,
            g1: qa * da_df1 + qb * db_df1,
            h0: va * da_df0 + vb * db_df0,
            h1: va * da_df1 + vb * db_df1,
            ..free
        })
    }

    /// Advances `(q, q̇)` by one step with forcing `f0` at its start and `f1` at its end.
    #[inline(always)]
    pub fn apply(&self, q: f64, qd: f64, f0: f64, f1: f64) -> (f64, f64) {
        (
            self.a * q + self.b * qd + self.g0 * f0 + self.g1 * f1,
            self.c * q + self.d * qd + self.h0 * f0 + self.h1 * f1,
        )
    }

    /// Advances `(q, q̇)` by one step without forcing.
    #[inline(always)]
    pub fn apply_free(&self, q: f64, qd: f64) -> (f64, f64) {
        (self.a * q + self.b * qd, self.c * q + self.d * qd)
    }
}

/// Closed-form response of one mode from `(q0, q̇0)` under constant forcing `f`, at time `t`
/// (eq 7 with the static offset f/ω²; β from the exact damped relation). Used as the reference
/// the propagator is tested against.
pub fn damped_response(omega: f64, zeta: f64, q0: f64, qd0: f64, f: f64, t: f64) -> (f64, f64) {
    let sigma = zeta * omega;
    let wd = omega * (1.0 - zeta * zeta).sqrt();
    let qs = f / (omega * omega);
    let alpha = q0 - qs;
    let beta = (qd0 + sigma * alpha) / wd;
    let e = (-sigma * t).exp();
    let (s, c) = (wd * t).sin_cos();
    let q = qs + e * (alpha * c + beta * s);
    let qd = e * ((-sigma * alpha + wd * beta) * c + (-sigma * beta - wd * alpha) * s);
    (q, qd)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `new_many` gives `new`'s coefficients bit for bit, with the four-lane series and
    /// without, for modes on both sides of the series' threshold and steps from 0 to the
    /// whole step, in groups of every size.
    #[test]
    fn many_modes_at_once_are_each_mode_alone_to_the_bit() {
        let bits = |c: &StepCoeffs| [c.a, c.b, c.c, c.d, c.g0, c.g1, c.h0, c.h1].map(f64::to_bits);
        let omegas: Vec<f64> = (0..13).map(|i| 40.0 * 2.1f64.powi(i)).collect();
        let avx = crate::model::dynamics::cpu_has_avx();
        let mut series_modes = 0;
        for h in [0.0, 1e-9, 3.7e-7, 1.1e-5, 2.5e-5, 4.99e-5, 5e-5] {
            for zeta in [0.0, 0.1, 0.35] {
                for len in 1..=omegas.len() {
                    for first in [0, omegas.len() - len] {
                        let w = &omegas[first..first + len];
                        series_modes += w.iter().filter(|&&w| w * h < SERIES_BELOW).count();
                        for lanes in [false, avx] {
                            let mut out = vec![StepCoeffs::default(); len];
                            StepCoeffs::new_many(w, zeta, h, &mut out, lanes);
                            for (w, o) in w.iter().zip(&out) {
                                let one = StepCoeffs::new(*w, zeta, h);
                                assert_eq!(
                                    bits(o),
                                    bits(&one),
                                    "ω {w}, ζ {zeta}, h {h}, avx {lanes}"
                                );
                            }
                        }
                    }
                }
            }
        }
        assert!(series_modes > 1000, "the series is exercised");
    }

    #[test]
    fn matches_closed_form_free_and_forced() {
        for &(omega, zeta, h) in &[
            (287.0, 0.1, 5e-5),
            (3.0e5, 0.1, 5e-5),
            (1.6e6, 0.15, 5e-5),
            (50.0, 0.0, 1e-3),
            (2.0e4, 0.5, 5e-5),
        ] {
            let c = StepCoeffs::new(omega, zeta, h);
            let (mut q, mut v) = (1e-3, -0.4);
            let f = 7.0;
            let steps = 2000;
            for _ in 0..steps {
                (q, v) = c.apply(q, v, f, f);
            }
            let (qe, ve) = damped_response(omega, zeta, 1e-3, -0.4, f, steps as f64 * h);
            let qscale = 1e-3f64.max(f / (omega * omega)).max(0.4 / omega);
            assert!((q - qe).abs() < 1e-11 * qscale, "ω={omega}: q {q} vs {qe}");
            assert!(
                (v - ve).abs() < 1e-11 * qscale * omega,
                "ω={omega}: q̇ {v} vs {ve}"
            );
        }
    }

    #[test]
    fn linear_forcing_is_exact() {
        // f = f0 + r·t has the particular solution q_p = (f0 + r t)/ω² − 2ζr/ω³.
        let (omega, zeta, h) = (900.0, 0.12, 2e-4);
        let (f0, r) = (3.0, 400.0);
        let qp = |t: f64| (f0 + r * t) / (omega * omega) - 2.0 * zeta * r / (omega * omega * omega);
        let vp = r / (omega * omega);
        let c = StepCoeffs::new(omega, zeta, h);
        let (mut q, mut v) = (qp(0.0), vp);
        for n in 0..500 {
            let t = n as f64 * h;
            (q, v) = c.apply(q, v, f0 + r * t, f0 + r * (t + h));
        }
        let t = 500.0 * h;
        assert!((q / qp(t) - 1.0).abs() < 1e-12, "{q} vs {}", qp(t));
        assert!((v / vp - 1.0).abs() < 1e-10, "{v} vs {vp}");
    }

    #[test]
    fn both_forms_agree_at_the_switch() {
        let (zeta, h) = (0.1, 1e-4);
        let below = StepCoeffs::new(SERIES_BELOW * (1.0 - 1e-13) / h, zeta, h);
        let above = StepCoeffs::new(SERIES_BELOW / h, zeta, h);
        for (x, y) in [
            (below.g0, above.g0),
            (below.g1, above.g1),
            (below.h0, above.h0),
            (below.h1, above.h1),
        ] {
            assert!((x / y - 1.0).abs() < 2e-13, "{x} vs {y}");
        }
    }

    #[test]
    fn energy_decays_without_forcing() {
        let (omega, zeta) = (5000.0, 0.05);
        let c = StepCoeffs::new(omega, zeta, 5e-5);
        let (mut q, mut v) = (0.0, 1.0);
        let mut last = 0.5 * v * v;
        for _ in 0..10_000 {
            (q, v) = c.apply_free(q, v);
            let energy = 0.5 * (v * v + omega * omega * q * q);
            assert!(energy <= last * (1.0 + 1e-12));
            last = energy;
        }
        assert!(last < 1e-10);
    }

    #[test]
    fn decayed_amplitudes_become_exact_zeros() {
        let c = StepCoeffs::new(5000.0, 0.1, 1e-3);
        let (mut q, mut v) = (1.0, 0.0);
        for k in 0..100_000 {
            (q, v) = c.apply_free(q, v);
            if k % FLUSH_EVERY == 0 {
                (q, v) = (flush_tiny(q), flush_tiny(v));
            }
            assert!(q == 0.0 || q.abs() >= f64::MIN_POSITIVE, "subnormal {q}");
            assert!(v == 0.0 || v.abs() >= f64::MIN_POSITIVE);
        }
        assert_eq!((q, v), (0.0, 0.0));
    }
}
