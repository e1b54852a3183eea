//! The deterministic elementary functions (`dynamics::elementary`, issue 26) against
//! 200-bit values (`tests/fixtures/elementary.csv`, written by
//! `scripts/elementary_fixture.py` with mpmath), against the platform's `libm` as an
//! independent check over many more arguments, and the lane functions against the scalar
//! ones bit for bit.

use dynamics::elementary::{exp, exp_lanes, ln, ln_lanes, sin, sin_lanes};

fn f(hex: &str) -> f64 {
    f64::from_bits(u64::from_str_radix(hex, 16).expect("hex bits"))
}

/// The error of `y` against the exact value `hi + lo` in ulps of the exact value (the
/// ulp of a subnormal being the smallest subnormal).
fn ulps(y: f64, hi: f64, lo: f64) -> f64 {
    ((y - hi) - lo).abs() / ulp(hi)
}

/// The spacing of doubles at `v`'s binade (the smallest subnormal for a subnormal `v`).
fn ulp(v: f64) -> f64 {
    if v.abs() < f64::MIN_POSITIVE {
        5e-324
    } else {
        f64::from_bits(v.abs().to_bits() & 0x7ff0_0000_0000_0000) * f64::EPSILON
    }
}

#[test]
fn within_one_ulp_of_200_bit_values_over_the_stated_domains() {
    let text = include_str!("fixtures/elementary.csv");
    let mut worst: std::collections::BTreeMap<(String, String), (f64, f64, usize)> =
        Default::default();
    for line in text.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let (x, hi, lo) = (f(c[2]), f(c[3]), f(c[4]));
        let y = match c[0] {
            "exp" => exp(x),
            "sin" => sin(x),
            "ln" => ln(x),
            other => panic!("unknown function {other}"),
        };
        let e = if c[1] == "subnormal" && c[0] == "exp" {
            // In units of the smallest subnormal (y · 2¹⁰⁷⁴ is exact).
            ((y * 2f64.powi(537) * 2f64.powi(537) - hi) - lo).abs()
        } else {
            ulps(y, hi, lo)
        };
        let w = worst
            .entry((c[0].into(), c[1].into()))
            .or_insert((0.0, 0.0, 0));
        if e > w.0 {
            *w = (e, x, w.2);
        }
        w.2 += 1;
    }
    assert_eq!(worst.len(), 10, "{worst:?}");
    for ((fun, group), (e, x, count)) in &worst {
        // The stated bound: below one ulp (a subnormal result of exp: below one unit of the
        // smallest subnormal, which the ulp of a subnormal is here).
        assert!(*e < 1.0, "{fun} ({group}): {e} ulp at x = {x:e}");
        assert!(*count >= 100, "{fun} ({group}): {count} values");
    }
}

#[test]
fn special_values() {
    assert_eq!(exp(0.0), 1.0);
    assert_eq!(exp(f64::NEG_INFINITY), 0.0);
    assert_eq!(exp(-745.2), 0.0);
    assert_eq!(exp(709.8), f64::INFINITY);
    assert_eq!(exp(f64::INFINITY), f64::INFINITY);
    assert!(exp(f64::NAN).is_nan());
    assert_eq!(exp(-745.1), 5e-324);
    assert_eq!(sin(0.0).to_bits(), 0.0f64.to_bits());
    assert_eq!(sin(-0.0).to_bits(), (-0.0f64).to_bits());
    assert_eq!(sin(5e-324), 5e-324);
    assert!(
        sin(f64::INFINITY).is_nan() && sin(f64::NEG_INFINITY).is_nan() && sin(f64::NAN).is_nan()
    );
    assert_eq!(ln(1.0), 0.0);
    assert_eq!(ln(0.0), f64::NEG_INFINITY);
    assert_eq!(ln(-0.0), f64::NEG_INFINITY);
    assert_eq!(ln(f64::INFINITY), f64::INFINITY);
    assert!(ln(-1.0).is_nan() && ln(f64::NAN).is_nan() && ln(f64::NEG_INFINITY).is_nan());
}

/// A small generator (SplitMix64), so that the test needs no crate.
struct Mix(u64);
impl Mix {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

#[test]
fn within_two_ulps_of_libm_on_a_million_arguments() {
    // glibc's exp, sin and log are within about 0.5 ulp of the exact value, so ours must be
    // within 1 + 0.5 ulp of them: an independent check of many more arguments than the
    // fixture's, with the slack of libm's own error.
    let mut g = Mix(26);
    let mut worst = [0.0f64; 3];
    for _ in 0..1_000_000 {
        let x = g.range(-50.0, 0.0);
        worst[0] = worst[0].max((exp(x) - x.exp()).abs() / ulp(x.exp()));
        let x = g.range(-2000.0, 2000.0);
        worst[1] = worst[1].max((sin(x) - x.sin()).abs() / ulp(x.sin()));
        let x = g.range(-60.0, 60.0).exp();
        worst[2] = worst[2].max((ln(x) - x.ln()).abs() / ulp(x.ln()));
    }
    assert!(
        worst.iter().all(|w| *w <= 1.5),
        "exp, sin, ln: {worst:?} ulp from libm"
    );
}

#[test]
fn the_lanes_are_the_scalar_function_bit_for_bit() {
    let mut g = Mix(7);
    for _ in 0..20_000 {
        let mut x = [0.0; 8];
        for v in &mut x {
            *v = g.range(-800.0, 800.0);
        }
        x[3] = 0.0;
        x[5] = f64::NAN;
        let (e, s) = (exp_lanes(x), sin_lanes(x));
        let l = ln_lanes(x.map(f64::abs));
        for i in 0..8 {
            assert_eq!(e[i].to_bits(), exp(x[i]).to_bits(), "exp {:e}", x[i]);
            assert_eq!(s[i].to_bits(), sin(x[i]).to_bits(), "sin {:e}", x[i]);
            assert_eq!(l[i].to_bits(), ln(x[i].abs()).to_bits(), "ln {:e}", x[i]);
        }
        // Another lane width gives the same bits too.
        let four: [f64; 4] = x[..4].try_into().unwrap();
        assert_eq!(
            exp_lanes(four).map(f64::to_bits),
            [e[0], e[1], e[2], e[3]].map(f64::to_bits)
        );
    }
}
