//! Deterministic elementary functions: `exp`, `sin` and `ln` from IEEE-754 additions,
//! multiplications, divisions and bit operations only (no fused multiply-add, no table, no
//! call into the platform's `libm`), so that a value depends on its argument alone — not on
//! the C library (glibc's, musl's and macOS's differ in the last bit for some arguments),
//! the processor, the lane width or the batch (docs/methods.md §3.4).
//!
//! Each function is written once over `[f64; L]` lanes of straight-line arithmetic (a branch
//! is a select of values computed on every lane), and the scalar function is its one-lane
//! case: a vector path and a scalar path do the same operations on every element and give
//! the same bits. The range reductions are Cody & Waite's; the polynomials of `sin`, `cos`
//! and `ln` are the minimax fits of Sun's fdlibm (1993: "Permission to use, copy, modify,
//! and distribute this software is freely granted, provided that this notice is
//! preserved"), that of `exp` the Taylor polynomial of degree 13.
//!
//! Error bounds, measured against 200-bit values (`tests/elementary.rs`, fixture by
//! `scripts/elementary_fixture.py`):
//! - [`exp`]: < 0.91 ulp for normal results (x ∈ [−708.39, 709.78]); a subnormal result
//!   within one unit of the smallest subnormal; 0 below −745.14, +∞ above 709.79, NaN for
//!   NaN.
//! - [`sin`]: < 0.72 ulp for |x| ≤ 2²⁰·π/2 ≈ 1.65·10⁶ (the reduction is exact there, next
//!   to multiples of π/2 too); beyond, still deterministic, with an absolute error growing
//!   with |x| (≈ 7·10⁻¹⁰ at 10⁷, 6·10⁻⁵ at 10¹², meaningless from about 10¹⁵ on, where the
//!   spacing of doubles exceeds 0.1 rad; NaN at the largest doubles); NaN for ±∞ and NaN.
//! - [`ln`]: < 0.79 ulp for every positive normal or subnormal x; −∞ at ±0, NaN below 0 and
//!   for NaN, +∞ at +∞.

// The constants are written as their sources publish them (fdlibm's, with 21 digits), so
// that they can be checked against them; each rounds to the double the source intends.
#![allow(clippy::excessive_precision)]

/// 1.5·2⁵²: adding and subtracting it rounds a double of magnitude < 2⁵¹ to an integer
/// (round to nearest, ties to even), and the integer sits in the low bits of the sum.
const ROUND: f64 = 6755399441055744.0;

const LOG2_E: f64 = std::f64::consts::LOG2_E;
/// ln 2 in two parts; the first has 32 significant bits so that `k · LN2_HI` is exact for
/// |k| < 2²¹.
const LN2_HI: f64 = 6.93147180369123816490e-01;
const LN2_LO: f64 = 1.90821492927058770002e-10;

// exp(r) on |r| ≤ ln2/2 by its Taylor polynomial of degree 13: the truncation
// is below 2⁻⁵⁸ relative, and there is no division (a lane's division costs as much as ten
// multiplications).
const E2: f64 = 1.0 / 2.0;
const E3: f64 = 1.0 / 6.0;
const E4: f64 = 1.0 / 24.0;
const E5: f64 = 1.0 / 120.0;
const E6: f64 = 1.0 / 720.0;
const E7: f64 = 1.0 / 5040.0;
const E8: f64 = 1.0 / 40320.0;
const E9: f64 = 1.0 / 362880.0;
const E10: f64 = 1.0 / 3628800.0;
const E11: f64 = 1.0 / 39916800.0;
const E12: f64 = 1.0 / 479001600.0;
const E13: f64 = 1.0 / 6227020800.0;

/// Below it exp underflows to 0 (after rounding); above the next it overflows.
const EXP_MIN: f64 = -746.0;
const EXP_MAX: f64 = 710.0;

/// `exp` of every lane (see the module for the error bound).
///
/// The lane functions index into an output array rather than call `x.map(exp_one)`: the
/// compiler vectorises the loop and not the `map` (the paper's estimator took 153 ms
/// instead of 106 with `map`).
#[inline(always)]
pub fn exp_lanes<const L: usize>(x: [f64; L]) -> [f64; L] {
    let mut out = [0.0; L];
    for i in 0..L {
        out[i] = exp_one(x[i]);
    }
    out
}

/// The operations of one lane of [`exp_lanes`]: straight-line, selects only.
#[inline(always)]
fn exp_one(x: f64) -> f64 {
    // Clamp (NaN stays NaN): the scaling below stays finite in k.
    let xc = x.clamp(EXP_MIN, EXP_MAX);
    let kr = xc * LOG2_E + ROUND;
    let k = kr - ROUND;
    let hi = xc - k * LN2_HI;
    let lo = k * LN2_LO;
    let r = hi - lo;
    // q(r) = (e^r − 1 − r)/r² = Σ r^(i−2)/i!, i = 2…13, by Estrin's scheme (a tree of depth
    // 4 instead of Horner's chain of 11: a lane's latency, not its operation count, bounds
    // the map estimator's step); its rounding errors are scaled by r² ≤ 0.121 below.
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let a = (E2 + E3 * r) + (E4 + E5 * r) * r2;
    let b = (E6 + E7 * r) + (E8 + E9 * r) * r2;
    let c = (E10 + E11 * r) + (E12 + E13 * r) * r2;
    let q = (a + b * r4) + c * r8;
    // e^r = 1 + r + r² q with r = hi − lo and hi exact: the linear term as hi − lo keeps
    // the rounding of r out of it (fdlibm's arrangement).
    let y = 1.0 + (hi - (lo - r2 * q));
    // 2^k as two factors 2^(k1)·2^(k − k1), each normal for k ∈ [−1077, 1024].
    // k1 = round(k/2) and k2 = k − k1, exact in floating point; their biased exponents
    // are the low bits of k1 + ROUND (64-bit adds and left shifts only: lanes have no
    // 64-bit arithmetic right shift before AVX-512).
    let k1r = k * 0.5 + ROUND;
    let k1 = k1r - ROUND;
    let k2r = (k - k1) + ROUND;
    let bias = ROUND.to_bits().wrapping_sub(1023);
    let s1 = f64::from_bits(k1r.to_bits().wrapping_sub(bias) << 52);
    let s2 = f64::from_bits(k2r.to_bits().wrapping_sub(bias) << 52);
    let v = y * s1 * s2;
    if x.is_nan() {
        x
    } else {
        v
    }
}

/// e^x, deterministic (see the module for the error bound).
#[inline]
pub fn exp(x: f64) -> f64 {
    exp_lanes([x])[0]
}

// π/2 in three parts of 33 bits (fdlibm e_rem_pio2.c) and the tail of the third.
const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
const PIO2_1: f64 = 1.57079632673412561417e+00;
const PIO2_2: f64 = 6.07710050630396597660e-11;
const PIO2_3: f64 = 2.02226624871116645580e-21;
const PIO2_3T: f64 = 8.47842766036889956997e-32;

// fdlibm k_sin.c and k_cos.c on [−π/4, π/4].
const S1: f64 = -1.66666666666666324348e-01;
const S2: f64 = 8.33333333332248946124e-03;
const S3: f64 = -1.98412698298579493134e-04;
const S4: f64 = 2.75573137070700676789e-06;
const S5: f64 = -2.50507602534068634195e-08;
const S6: f64 = 1.58969099521155010221e-10;
const C1: f64 = 4.16666666666666019037e-02;
const C2: f64 = -1.38888888888741095749e-03;
const C3: f64 = 2.48015872894767294178e-05;
const C4: f64 = -2.75573143513906633035e-07;
const C5: f64 = 2.08757232129817482790e-09;
const C6: f64 = -1.13596475577881948265e-11;

/// `sin` of every lane (see the module for the error bound).
#[inline(always)]
pub fn sin_lanes<const L: usize>(x: [f64; L]) -> [f64; L] {
    let mut out = [0.0; L];
    for i in 0..L {
        out[i] = sin_one(x[i]);
    }
    out
}

/// `a + b` as an unevaluated pair (sum, error), exactly (Knuth's TwoSum).
#[inline(always)]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

#[inline(always)]
fn sin_one(x: f64) -> f64 {
    // x = k·π/2 + r, |r| ≤ π/4 (+ rounding), r as a pair hi + lo: k·PIO2_1, k·PIO2_2 and
    // k·PIO2_3 are exact for |k| < 2²⁰, x − k·PIO2_1 is exact by Sterbenz's lemma, the
    // next two subtractions are exact pairs, and only k·PIO2_3T is rounded.
    let kr = x * INV_PIO2 + ROUND;
    let k = kr - ROUND;
    let r1 = x - k * PIO2_1;
    let (s2, e2) = two_sum(r1, -(k * PIO2_2));
    let (s3, e3) = two_sum(s2, -(k * PIO2_3));
    let tail = (e2 + e3) - k * PIO2_3T;
    let hi = s3 + tail;
    let lo = tail - (hi - s3);
    let z = hi * hi;
    // sin(hi + lo) and cos(hi + lo) by fdlibm's kernels with the tail.
    let v = z * hi;
    let p = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    let sr = hi - ((z * (0.5 * lo - v * p) - lo) - v * S1);
    let cp = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let cr = w + (((1.0 - w) - hz) + (z * cp - hi * lo));
    let q = kr.to_bits() & 3;
    let base = if q & 1 == 0 { sr } else { cr };
    let v = if q & 2 == 0 { base } else { -base };
    // sin(±0) = ±0 exactly.
    if x == 0.0 {
        x
    } else {
        v
    }
}

/// sin x, deterministic (see the module for the error bound and domain).
#[inline]
pub fn sin(x: f64) -> f64 {
    sin_lanes([x])[0]
}

// fdlibm e_log.c: log(1 + f) = f − hfsq + s(hfsq + R(z)), s = f/(2 + f), z = s².
const LG1: f64 = 6.666666666666735130e-01;
const LG2: f64 = 3.999999999940941908e-01;
const LG3: f64 = 2.857142874366239149e-01;
const LG4: f64 = 2.222219843214978396e-01;
const LG5: f64 = 1.818357216161805012e-01;
const LG6: f64 = 1.531383769920937332e-01;
const LG7: f64 = 1.479819860511658591e-01;

/// `ln` of every lane (see the module for the error bound).
#[inline(always)]
pub fn ln_lanes<const L: usize>(x: [f64; L]) -> [f64; L] {
    let mut out = [0.0; L];
    for i in 0..L {
        out[i] = ln_one(x[i]);
    }
    out
}

/// 2⁵⁴, which brings a subnormal into the normal range.
const TWO54: f64 = 18014398509481984.0;
/// 2⁵², whose bits or-ed with an integer below 2⁵² give 2⁵² plus that integer.
const TWO52: f64 = 4503599627370496.0;
/// The fraction bits of √2: a mantissa at or above it is halved into [√2/2, √2).
const SQRT2_FRACTION: u64 = 0x0006_a09e_667f_3bcd;

#[inline(always)]
fn ln_one(x: f64) -> f64 {
    let sub = x < f64::MIN_POSITIVE;
    let xs = if sub { x * TWO54 } else { x };
    let bits = xs.to_bits();
    let fraction = bits & 0x000f_ffff_ffff_ffff;
    let big = fraction >= SQRT2_FRACTION;
    let mant = f64::from_bits(
        fraction
            | if big {
                0x3fe0_0000_0000_0000
            } else {
                0x3ff0_0000_0000_0000
            },
    );
    // The biased exponent (11 bits of a positive x) as a double, without an integer
    // conversion: 2⁵² + e − 2⁵² is exact.
    let biased = f64::from_bits(TWO52.to_bits() | (bits >> 52)) - TWO52;
    let dk = (biased - if sub { 1077.0 } else { 1023.0 }) + if big { 1.0 } else { 0.0 };
    let f = mant - 1.0;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let r = t2 + t1;
    let hfsq = 0.5 * f * f;
    let v = dk * LN2_HI - ((hfsq - (s * (hfsq + r) + dk * LN2_LO)) - f);
    // −∞ at ±0, NaN below 0 and for NaN, +∞ at +∞.
    if x == 0.0 {
        f64::NEG_INFINITY
    } else if !(x > 0.0) {
        f64::NAN
    } else if x == f64::INFINITY {
        x
    } else {
        v
    }
}

/// ln x, deterministic (see the module for the error bound).
#[inline]
pub fn ln(x: f64) -> f64 {
    ln_lanes([x])[0]
}

/// `x^y` for `x > 0` (or `x = 0` and `y > 0`) as `exp(y ln x)`: deterministic, with an
/// error of about `|y ln x| + 2` ulp (the integrator's step-size factors, where
/// `|y ln x| < 10`); not a general `pow`.
#[inline]
pub fn pow_positive(x: f64, y: f64) -> f64 {
    exp(y * ln(x))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pow_positive_is_exp_of_y_ln_x() {
        assert_eq!(pow_positive(0.0, 0.2), 0.0);
        assert_eq!(pow_positive(1.0, 0.3), 1.0);
        for (x, y) in [(2.0, 0.5), (1e-8, 0.2), (3.7, -0.08), (1e5, 0.2)] {
            let (ours, libm) = (pow_positive(x, y), f64::powf(x, y));
            assert!(
                (ours - libm).abs() <= 8.0 * f64::EPSILON * libm,
                "{x}^{y}: {ours} vs {libm}"
            );
        }
    }
}
