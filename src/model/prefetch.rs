//! Hints to the memory system: ask for data a whisker will read soon, so that the wait for
//! main memory overlaps work already at hand. A hint changes no value and no order of
//! operations — only when the bytes arrive.

/// Bytes per cache line.
const LINE: usize = 64;

/// Asks for every cache line of `*value` (a value or a slice) to be brought into the caches
/// (no effect where the target has no prefetch instruction).
#[inline(always)]
pub fn prefetch<T: ?Sized>(value: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let start = (value as *const T).cast::<i8>();
        let size = std::mem::size_of_val(value);
        // From the line that holds the first byte, as many lines as the value can straddle
        // (for a sized value a constant count: the loop unrolls).
        let first = start.wrapping_sub(start as usize % LINE);
        let lines = if size == 0 {
            0
        } else {
            size.div_ceil(LINE) + 1
        };
        for k in 0..lines {
            // SAFETY: a prefetch never faults and reads nothing the program sees (the address
            // is only a hint, and `wrapping_add` keeps its computation defined).
            unsafe { _mm_prefetch::<_MM_HINT_T0>(first.wrapping_add(k * LINE)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = value;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values, slices across line boundaries, empty slices and zero-sized values: hints only,
    /// the data unchanged.
    #[test]
    fn hints_change_nothing() {
        let v: Vec<f64> = (0..100).map(f64::from).collect();
        prefetch(&v[3..77]);
        prefetch(&v[..0]);
        prefetch(&());
        let a = [1u8; 200];
        prefetch(&a);
        prefetch(&a[63..65]);
        assert_eq!(v[76], 76.0);
        assert_eq!(a.iter().map(|&x| u32::from(x)).sum::<u32>(), 200);
    }
}
