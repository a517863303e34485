//! Sine and cosine for the statics' inner loop: the fdlibm kernels on [−π/4, π/4] after a
//! Cody–Waite reduction by π/2, about three times faster than the system `sincos` and, being
//! plain Rust arithmetic, the same bits on every platform. Accurate to about 1 ulp for
//! |x| ≤ 1e5 rad; larger arguments (never met by tangent angles) fall back to `f64::sin_cos`.

// The fdlibm coefficients, written as published.
#![allow(clippy::excessive_precision)]

const S1: f64 = -1.666_666_666_666_663_243_48e-1;
const S2: f64 = 8.333_333_333_322_489_461_24e-3;
const S3: f64 = -1.984_126_982_985_794_931_34e-4;
const S4: f64 = 2.755_731_370_707_006_767_89e-6;
const S5: f64 = -2.505_076_025_340_686_341_95e-8;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;

const C1: f64 = 4.166_666_666_666_660_190_37e-2;
const C2: f64 = -1.388_888_888_887_410_957_49e-3;
const C3: f64 = 2.480_158_728_947_672_941_78e-5;
const C4: f64 = -2.755_731_435_139_066_330_35e-7;
const C5: f64 = 2.087_572_321_298_174_827_90e-9;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// 2/π.
const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
/// First 33 bits of π/2.
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e0;
/// π/2 − PIO2_1.
const PIO2_1T: f64 = 6.077_100_506_506_192_249_32e-11;

#[inline(always)]
fn k_sin(x: f64) -> f64 {
    let z = x * x;
    let v = z * x;
    let r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    x + v * (S1 + z * r)
}

#[inline(always)]
fn k_cos(x: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + z * r)
}

/// 1.5·2⁵²: adding and subtracting it rounds a double of magnitude below 2⁵¹ to the nearest
/// integer (ties to even) in the default rounding mode, without a libm call.
const ROUNDER: f64 = 6_755_399_441_055_744.0;

/// Quadrant and reduced argument: `x = k·π/2 + y`, |y| ≤ π/4 (slightly more at ties).
#[inline(always)]
fn reduce(x: f64) -> (i64, f64) {
    let k = (x * INV_PIO2 + ROUNDER) - ROUNDER;
    ((k as i64) & 3, (x - k * PIO2_1) - k * PIO2_1T)
}

/// `(sin x, cos x)`.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() <= std::f64::consts::FRAC_PI_4 {
        return (k_sin(x), k_cos(x));
    }
    if x.is_nan() || x.abs() > 1e5 {
        return x.sin_cos();
    }
    let (q, y) = reduce(x);
    let (s, c) = (k_sin(y), k_cos(y));
    match q {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `cos x`.
#[inline(always)]
pub fn cos(x: f64) -> f64 {
    if x.abs() <= std::f64::consts::FRAC_PI_4 {
        return k_cos(x);
    }
    if x.is_nan() || x.abs() > 1e5 {
        return x.cos();
    }
    let (q, y) = reduce(x);
    match q {
        0 => k_cos(y),
        1 => -k_sin(y),
        2 => -k_cos(y),
        _ => k_sin(y),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_the_system_to_a_few_ulp() {
        // A deterministic sweep, dense near 0 and the reduction boundaries.
        let mut worst: f64 = 0.0;
        let mut x = -60.0f64;
        while x < 60.0 {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
            x += 0.000_731;
        }
        assert!(worst <= 4.5e-16, "largest difference {worst:e}");
        for x in [
            0.0,
            1e-300,
            -0.5,
            std::f64::consts::FRAC_PI_4,
            1e4 + 0.3,
            3e5,
        ] {
            let (s, c) = sin_cos(x);
            assert!((s - x.sin()).abs() <= 1e-15 * x.abs().max(1.0) * 1e-1 + 4.5e-16);
            assert!((c - x.cos()).abs() <= 1e-15 * x.abs().max(1.0) * 1e-1 + 4.5e-16);
        }
        assert!(sin_cos(f64::NAN).0.is_nan());
        let mut x = -20.0f64;
        while x < 20.0 {
            assert!((cos(x) - x.cos()).abs() <= 4.5e-16, "cos({x})");
            x += 0.0137;
        }
    }
}
