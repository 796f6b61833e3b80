//! `cos θ` and `sin θ` together for the road's cosine terms, evaluated at every right-hand
//! side: a table of the 256 angles `2πj/256` and short Taylor series of the remainder,
//! without a call into the C library.
//!
//! θ is reduced by `2π/256` in three parts (Cody–Waite: the first two carry 26 significant
//! bits each, so that their products with the multiple `k` are exact for `|k| < 2²⁷`, i.e.
//! `|θ| < 3.2·10⁶` rad), leaving `|x| ≤ 2π/256`, where the series to `x⁷` (sine) and `x⁶`
//! (cosine) are exact to below 10⁻²⁰. The result lies within 2.3·10⁻¹⁶ of glibc's (at most two
//! units in the last place, mostly one). Beyond that range,
//! and for a non-finite θ, the standard library's functions answer. The result is a function of
//! θ alone, so a road evaluated this way is the same function of time for any step schedule.

use std::f64::consts::PI;
use std::sync::LazyLock;

/// Table size: the angles `2πj/N`.
const N: usize = 256;

/// Largest |θ| reduced by the table [rad]: `2²⁷` multiples of `2π/N`.
const REDUCED: f64 = (1u64 << 27) as f64 * (2.0 * PI / N as f64);

/// `(cos, sin)` of `2πj/N`, `j = 0 … N − 1`: of the nearest `f64` angle, corrected to the
/// exact angle (the angle's rounding error and π's tail, by the first-order term).
static TABLE: LazyLock<[(f64, f64); N]> = LazyLock::new(|| {
    let (hi, mid, lo) = SPLIT;
    std::array::from_fn(|j| {
        let k = j as f64;
        let a = k * (2.0 * PI / N as f64);
        // The exact angle minus `a` (`k·hi − a` and `k·mid` are exact).
        let d = ((k * hi - a) + k * mid) + k * lo;
        let (s, c) = a.sin_cos();
        (c - d * s, s + d * c)
    })
});

/// `π − PI`: the part of π below `f64`'s resolution.
const PI_TAIL: f64 = 1.224_646_799_147_353_2e-16;

/// `v` keeping the top 26 of its 53 significant bits.
const fn top_bits(v: f64) -> f64 {
    f64::from_bits(v.to_bits() & !((1u64 << 27) - 1))
}

/// `2π/N` as `hi + mid + lo` (see the module documentation).
const fn split() -> (f64, f64, f64) {
    let step = 2.0 * PI / N as f64;
    let hi = top_bits(step);
    let mid = top_bits(step - hi);
    let lo = (step - hi - mid) + PI_TAIL * (2.0 / N as f64);
    (hi, mid, lo)
}

/// The split of [`split`].
const SPLIT: (f64, f64, f64) = split();

/// `(cos θ, sin θ)` (see the module documentation).
#[inline]
pub fn cos_sin(theta: f64) -> (f64, f64) {
    if theta.abs() >= REDUCED || theta.is_nan() {
        return (theta.cos(), theta.sin());
    }
    let (hi, mid, lo) = SPLIT;
    // The nearest multiple (ties and negative arguments rounded toward zero: |x| stays within
    // one table step either way).
    let k = (theta * (N as f64 / (2.0 * PI)) + 0.5) as i64;
    let kf = k as f64;
    let x = ((theta - kf * hi) - kf * mid) - kf * lo;
    let (c0, s0) = TABLE[(k as usize) & (N - 1)];
    let x2 = x * x;
    let sin_x = x + x * x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 - x2 / 5040.0));
    let cos_x_minus_1 = x2 * (-0.5 + x2 * (1.0 / 24.0 - x2 / 720.0));
    (
        c0 + (c0 * cos_x_minus_1 - s0 * sin_x),
        s0 + (s0 * cos_x_minus_1 + c0 * sin_x),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_pcg::Pcg64;

    /// The largest difference from the standard library's functions over `args`.
    fn worst(args: impl Iterator<Item = f64>) -> f64 {
        args.map(|t| {
            let (c, s) = cos_sin(t);
            (c - t.cos()).abs().max((s - t.sin()).abs())
        })
        .fold(0.0, f64::max)
    }

    #[test]
    fn agrees_with_the_standard_library_over_the_reduced_range() {
        let mut rng = Pcg64::seed_from_u64(3);
        let uniform = (0..200_000).map(|_| (2.0 * rng.random::<f64>() - 1.0) * REDUCED);
        let w = worst(uniform);
        assert!(w < 2.5e-16, "{w:e}");
        // A road's arguments: ω·t over a long run, on both sides of 0 and at table angles.
        let road = (0..200_000).map(|i| 7.3 * (i as f64 * 1.7e-3 - 50.0));
        assert!(worst(road) < 2.5e-16);
        let table = (-600..600).map(|j| 2.0 * PI * j as f64 / N as f64);
        assert!(worst(table) < 2.5e-16);
        assert_eq!(cos_sin(0.0), (1.0, 0.0));
    }

    #[test]
    fn beyond_the_range_and_non_finite_the_standard_library_answers() {
        for t in [REDUCED, -REDUCED, 1e7, -3e9, 1e300] {
            assert_eq!(cos_sin(t), (t.cos(), t.sin()));
        }
        let (c, s) = cos_sin(f64::NAN);
        assert!(c.is_nan() && s.is_nan());
        let (c, s) = cos_sin(f64::INFINITY);
        assert!(c.is_nan() && s.is_nan());
    }
}
