//! Rounding to integers without a library call: on the x86-64 baseline `f64::floor` is a call
//! into libm (`roundsd` needs SSE4.1), which the recall table's hashing makes several times per
//! solve. Both functions give exactly what `floor` then `as` gives, for every input.

/// `x.floor() as i64`, bit for bit (NaN → 0, saturating beyond the range of `i64`).
#[inline]
pub fn floor_i64(x: f64) -> i64 {
    // Truncation rounds toward zero; below zero a fraction makes it one too high. At the
    // saturated ends `t as f64` does not exceed `x`, so nothing is subtracted.
    let t = x as i64;
    if (t as f64) > x {
        t - 1
    } else {
        t
    }
}

/// `x.floor()` for 0 ≤ x < 2⁵² (where every integer part is exact in `u64` and in `f64`).
#[inline]
pub fn floor_nonneg(x: f64) -> f64 {
    debug_assert!((0.0..4_503_599_627_370_496.0).contains(&x), "{x}");
    (x as u64) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_as_floor_then_cast() {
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
            if (0.0..4.5e15).contains(&x) {
                assert_eq!(floor_nonneg(x).to_bits(), x.floor().to_bits(), "{x}");
            }
        }
    }
}
