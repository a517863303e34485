//! Rounding to integers without a library call: on the x86-64 baseline `f64::floor` and
//! `f64::round` are calls into libm (`roundsd` needs SSE4.1), which the recall table's hashing
//! and the drift's node lookup make several times per step. Each function gives exactly what
//! the library function then `as` gives, for every input.

/// `x.floor() as i64`, bit for bit (NaN → 0, saturating beyond the range of `i64`).
#[inline]
pub fn floor_i64(x: f64) -> i64 {
    // Truncation rounds toward zero; below zero a fraction makes it one too high (and below
    // −2⁶³, where `t` has saturated, the correction saturates too).
    let t = x as i64;
    if (t as f64) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// `x.round() as i64` (half away from zero), bit for bit (NaN → 0, saturating).
#[inline]
pub fn round_i64(x: f64) -> i64 {
    // Below 2⁶³ in magnitude the fraction x − trunc(x) is exact; beyond, `t` saturates and
    // so does the correction.
    let t = x as i64;
    let frac = x - t as f64;
    if frac >= 0.5 {
        t.saturating_add(1)
    } else if frac <= -0.5 {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// `x.floor()` for 0 ≤ x < 2⁵² (where every integer part is exact in `u64` and in `f64`),
/// but for −0, which gives +0.
#[inline]
pub fn floor_nonneg(x: f64) -> f64 {
    debug_assert!((0.0..4_503_599_627_370_496.0).contains(&x), "{x}");
    (x as u64) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_as_the_library_then_cast() {
        let mut xs = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            -1.0 + f64::EPSILON,
            1.0 - f64::EPSILON / 2.0,
            -2.5,
            2.5,
            1e15 + 0.5,
            -1e15 - 0.5,
            9.2e18,
            -9.2e18,
            9.3e18,
            -9.3e18,
            f64::MAX,
            f64::MIN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            -5e-324,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.499_999_999_999_999_94,
            -0.499_999_999_999_999_94,
            4_503_599_627_370_495.5,
            -4_503_599_627_370_495.5,
            9.223_372_036_854_775e18,
            -9.223_372_036_854_775e18,
        ];
        // And a sweep of ordinary values (bins of ~1e-11 rad, as the recall table makes).
        let mut x = -7.3;
        while x < 7.3 {
            xs.push(x / 1e-11);
            xs.push(x);
            x += 0.013_7;
        }
        for x in xs {
            assert_eq!(floor_i64(x), x.floor() as i64, "{x}");
            assert_eq!(round_i64(x), x.round() as i64, "{x}");
            if (0.0..4.5e15).contains(&x) && x.to_bits() != (-0.0f64).to_bits() {
                assert_eq!(floor_nonneg(x).to_bits(), x.floor().to_bits(), "{x}");
            }
        }
    }
}
