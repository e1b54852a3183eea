//! Contour (level-set) active-learning rules, the standard peers of MiVor for classifying by
//! the sign of the response: each scores a point by the kriging mean `μ` and standard
//! deviation `σ` there, and the next sample maximises the score (the same global search as
//! EIGF and MEPE; batches by the kriging believer).
//!
//! - **U** (Echard, Gayton & Lemaire 2011, AK-MCS): minimise `U = |μ| / σ`, the number of
//!   standard deviations to the threshold 0 (scored as `−U`).
//! - **EFF** (Bichon et al. 2008, expected feasibility function) with `ε = 2σ`: the expected
//!   value of `max(ε − |G|, 0)` for `G ~ N(μ, σ²)`, in closed form.
//! - **Straddle** (Bryan et al. 2005): `1.96 σ − |μ|`.
//!
//! Also the estimated misclassified share of the domain, the mean of the same posterior's
//! wrong-sign probability `Φ(−|μ|/σ)` over fixed Monte Carlo points.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::neighbours::KdTree;
use super::{maximise, random_lhs_unit, SamplingError, SearchOutcome, SearchSettings};
use crate::kriging::{Kriging, PredictionBuffers};

/// Which contour rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContourRule {
    /// `−|μ|/σ` (Echard et al. 2011).
    U,
    /// Expected feasibility, `ε = 2σ` (Bichon et al. 2008).
    Eff,
    /// `1.96 σ − |μ|` (Bryan et al. 2005).
    Straddle,
}

/// Standard normal density.
fn pdf(t: f64) -> f64 {
    (-0.5 * t * t).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// Standard normal distribution function from the complementary error function (Numerical
/// Recipes' Chebyshev fit `erfcc`, fractional error below 1.2e-7 everywhere: ample for an
/// acquisition function).
pub fn normal_cdf(t: f64) -> f64 {
    let x = -t / std::f64::consts::SQRT_2;
    let z = x.abs();
    let u = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + u * (1.000_023_68
            + u * (0.374_091_96
                + u * (0.096_784_18
                    + u * (-0.186_288_06
                        + u * (0.278_868_07
                            + u * (-1.135_203_98
                                + u * (1.488_515_87 + u * (-0.822_152_23 + u * 0.170_872_77))))))));
    let erfc = u * poly.exp();
    let erfc = if x >= 0.0 { erfc } else { 2.0 - erfc };
    0.5 * erfc
}

/// The score of `rule` where the kriging mean is `mean` and the variance `var` (larger is
/// better). A zero variance (a sample) scores `−∞` for U, `−|μ|` for straddle and 0 for EFF.
pub fn contour_criterion(rule: ContourRule, mean: f64, var: f64) -> f64 {
    let sd = var.max(0.0).sqrt();
    match rule {
        ContourRule::U => {
            if sd > 0.0 {
                -mean.abs() / sd
            } else {
                f64::NEG_INFINITY
            }
        }
        ContourRule::Straddle => 1.96 * sd - mean.abs(),
        ContourRule::Eff => {
            if sd <= 0.0 {
                return 0.0;
            }
            let eps = 2.0 * sd;
            let t = -mean / sd;
            let (tm, tp) = (t - 2.0, t + 2.0);
            mean * (2.0 * normal_cdf(t) - normal_cdf(tm) - normal_cdf(tp))
                - sd * (2.0 * pdf(t) - pdf(tm) - pdf(tp))
                + eps * (normal_cdf(tp) - normal_cdf(tm))
        }
    }
}

/// The maximiser of `rule` on `model` over the unit box (normalised coordinates); points
/// within `min_separation` of a sample are excluded.
pub(crate) fn contour_search<R: Rng + ?Sized>(
    model: &Kriging,
    rule: ContourRule,
    settings: &SearchSettings,
    min_separation: f64,
    rng: &mut R,
) -> Result<SearchOutcome, SamplingError> {
    let d = model.dim();
    let dom = model.domain();
    let tree = KdTree::new(model.normalised_samples(), d);
    let min_sep2 = min_separation * min_separation;
    let buf =
        std::cell::RefCell::new((PredictionBuffers::new(), Vec::new(), Vec::new(), Vec::new()));
    let mut score = |us: &[f64], out: &mut [f64]| -> Result<(), SamplingError> {
        let (pb, flat, mean, var) = &mut *buf.borrow_mut();
        flat.clear();
        for u in us.chunks_exact(d) {
            flat.extend(dom.denormalise(u));
        }
        mean.resize(out.len(), 0.0);
        var.resize(out.len(), 0.0);
        model.predict_batch(flat, mean, var, pb)?;
        for (j, u) in us.chunks_exact(d).enumerate() {
            out[j] = if tree.nearest(u).1 < min_sep2 {
                f64::NEG_INFINITY
            } else {
                contour_criterion(rule, mean[j], var[j])
            };
        }
        Ok(())
    };
    let single = |u: &[f64]| -> Result<f64, SamplingError> {
        if tree.nearest(u).1 < min_sep2 {
            return Ok(f64::NEG_INFINITY);
        }
        let (pb, _, _, _) = &mut *buf.borrow_mut();
        let (mut m, mut v) = ([0.0], [0.0]);
        model.predict_batch(&dom.denormalise(u), &mut m, &mut v, pb)?;
        Ok(contour_criterion(rule, m[0], v[0]))
    };
    maximise(d, settings, rng, &[], &mut score, single)
}

/// Monte Carlo points per input dimension of the misclassified-share estimate.
pub const SHARE_POINTS_PER_DIM: usize = 2000;

/// The estimated share of the domain whose sign the model gets wrong:
/// `mean_j Φ(−|μ(x_j)| / σ(x_j))` over the points `xs` (original coordinates, row-major),
/// the probability, under the kriging posterior, that the true sign differs from the
/// predicted one, integrated by Monte Carlo.
pub fn misclassified_share(model: &Kriging, xs: &[f64]) -> Result<f64, SamplingError> {
    let n = xs.len() / model.dim();
    if n == 0 {
        return Ok(0.0);
    }
    let (mut mean, mut var) = (vec![0.0; n], vec![0.0; n]);
    model.predict_batch(xs, &mut mean, &mut var, &mut PredictionBuffers::new())?;
    Ok(share_of(&mean, &var, 1.0))
}

/// `Φ(−|μ|/(scale · σ))` for a posterior of mean `mean` and variance `var`: the probability
/// that the sign of the mean is wrong, with the standard deviation scaled by `scale`; 0 where
/// the variance is 0.
pub fn wrong_sign_probability(mean: f64, var: f64, scale: f64) -> f64 {
    let sd = var.max(0.0).sqrt() * scale;
    if sd > 0.0 {
        normal_cdf(-mean.abs() / sd)
    } else {
        0.0
    }
}

/// The mean [`wrong_sign_probability`] over predictions (`means`, `variances`): the
/// misclassified share of the points they were made at; 0 without points.
pub fn share_of(means: &[f64], variances: &[f64], scale: f64) -> f64 {
    if means.is_empty() {
        return 0.0;
    }
    let sum: f64 = means
        .iter()
        .zip(variances)
        .map(|(&m, &v)| wrong_sign_probability(m, v, scale))
        .sum();
    sum / means.len() as f64
}

/// The leave-one-out calibration of the wrong-sign probability: the factor `κ` on every
/// posterior standard deviation for which the leave-one-out predictions at the samples
/// expect as many wrong signs as they make, `Σ_i Φ(−|μ_{−i}|/(κ σ_{−i})) = #{i: sign μ_{−i} ≠
/// sign y_i} + 1/2` (the half keeps `κ` finite when no sign is wrong), solved by bisection
/// in `ln κ` within `[0.1, 10]` (docs/methods.md §6.1, stopping).
pub fn sign_calibration(model: &Kriging) -> f64 {
    let n = model.n_points();
    calibrate(model, &vec![1.0; n])
}

/// [`sign_calibration`] with each sample weighted by the share of the box nearer to it than
/// to any other sample (its Voronoi cell's volume, counted on the points `xs`, original
/// coordinates, row-major), so that samples crowded at the boundary by an adaptive design
/// count for the volume they represent; weights scaled to mean 1.
pub fn sign_calibration_by_volume(model: &Kriging, xs: &[f64]) -> f64 {
    calibrate(model, &voronoi_weights(model, xs))
}

/// The cross-validated misclassified share: the share of the box (counted on the points
/// `xs`, original coordinates, row-major) nearer to a sample whose sign the leave-one-out
/// prediction gets wrong than to any other sample, `Σ_i v_i [sign μ_{−i} ≠ sign y_i] / Σ_i
/// v_i` with `v_i` the Voronoi volumes of [`sign_calibration_by_volume`]. It estimates the
/// error rate from the errors the model makes rather than from its posterior variance, so
/// that a sign change the model cannot resolve (a speckle around one sample) counts with
/// the volume that sample stands for (docs/methods.md §6.1, stopping).
pub fn cross_validated_share(model: &Kriging, xs: &[f64]) -> f64 {
    let w = voronoi_weights(model, xs);
    let total: f64 = w.iter().sum();
    if !(total > 0.0) {
        return 0.0;
    }
    let loo = model.loo_predictions();
    let wrong = loo
        .iter()
        .zip(model.values())
        .zip(&w)
        .filter(|((p, &y), _)| loo_sign_wrong(p.mean, y))
        .fold(0.0, |sum, (_, w)| sum + w);
    wrong / total
}

/// Whether a leave-one-out mean gets the sign of the sample's value wrong (`≥ 0` is the
/// positive class); a non-finite mean (a degenerate leave-one-out system) counts as wrong,
/// not as the negative class.
fn loo_sign_wrong(mean: f64, y: f64) -> bool {
    !mean.is_finite() || (mean >= 0.0) != (y >= 0.0)
}

/// Each sample's share of the points `xs` nearest to it (its Voronoi cell's volume),
/// scaled to mean 1; all 1 without points.
fn voronoi_weights(model: &Kriging, xs: &[f64]) -> Vec<f64> {
    let (n, d) = (model.n_points(), model.dim());
    let tree = KdTree::new(model.normalised_samples(), d);
    let mut count = vec![0.0; n];
    let mut u = vec![0.0; d];
    for x in xs.chunks_exact(d) {
        model.domain().normalise_into(x, &mut u);
        count[tree.nearest(&u).0] += 1.0;
    }
    let total: f64 = count.iter().sum();
    if total > 0.0 {
        count.iter_mut().for_each(|c| *c *= n as f64 / total);
    } else {
        count.iter_mut().for_each(|c| *c = 1.0);
    }
    count
}

/// The `κ` of the weighted equation `Σ_i v_i Φ(−|μ_{−i}|/(κ σ_{−i})) = Σ_i v_i wrong_i + 1/2`.
fn calibrate(model: &Kriging, weights: &[f64]) -> f64 {
    let loo = model.loo_predictions();
    let y = model.values();
    let wrong = loo
        .iter()
        .zip(y)
        .zip(weights)
        .filter(|((p, &y), _)| loo_sign_wrong(p.mean, y))
        .fold(0.0, |sum, (_, w)| sum + w);
    let target = wrong + 0.5;
    let expected = |kappa: f64| -> f64 {
        loo.iter()
            .zip(weights)
            .map(|(p, w)| w * wrong_sign_probability(p.mean, p.variance, kappa))
            .sum()
    };
    let (mut lo, mut hi) = (0.1_f64.ln(), 10.0_f64.ln());
    if expected(lo.exp()) >= target {
        return lo.exp();
    }
    if expected(hi.exp()) <= target {
        return hi.exp();
    }
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if expected(mid.exp()) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (0.5 * (lo + hi)).exp()
}

/// Fixed Monte Carlo points of the share estimate for a box (seeded, so every sampler and
/// seed uses the same ones).
pub fn share_points(lower: &[f64], upper: &[f64]) -> Vec<f64> {
    let d = lower.len();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5EED_5A4E);
    let u = random_lhs_unit(SHARE_POINTS_PER_DIM * d, d, &mut rng);
    u.chunks_exact(d)
        .flat_map(|p| {
            p.iter()
                .zip(lower.iter().zip(upper))
                .map(|(t, (lo, hi))| lo + t * (hi - lo))
                .collect::<Vec<_>>()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The leave-one-out tests' surface on the unit square, with a zero level crossing it.
    fn surface(p: &[f64]) -> f64 {
        (7.0 * p[0]).sin() * (5.0 * p[1]).cos() + 0.1
    }

    /// Kriging on the unit square with fixed hyperparameters (radial Matérn 3/2, length 0.3,
    /// no nugget), so that a refit without one sample differs only by that sample.
    fn fixed_fit(x: &[f64], y: &[f64]) -> Kriging {
        use crate::kriging::{Domain, Hyperparameters, Kernel, Nugget};
        let dom = Domain::new(&[0.0, 0.0], &[1.0, 1.0]).unwrap();
        let h = Hyperparameters::new(vec![0.3, 0.3]).unwrap();
        Kriging::with_hyperparameters(&dom, x, y, Kernel::Matern32Radial, &h, Nugget::Fixed(0.0))
            .unwrap()
    }

    #[test]
    fn normal_cdf_matches_tables() {
        // Abramowitz & Stegun, Table 26.1.
        for (t, want) in [
            (0.0, 0.5),
            (1.0, 0.841_344_746),
            (-1.0, 0.158_655_254),
            (1.96, 0.975_002_105),
            (-3.0, 0.001_349_898),
        ] {
            assert!((normal_cdf(t) - want).abs() < 2e-7 * want.max(1e-3), "{t}");
        }
    }

    /// EFF against a direct quadrature of `E[max(ε − |G|, 0)]`, `G ~ N(μ, σ²)`, `ε = 2σ`:
    /// an independent computation of the same expectation.
    #[test]
    fn eff_equals_its_defining_expectation() {
        for (mean, sd) in [
            (0.0, 1.0),
            (0.5, 0.3),
            (-1.2, 0.7),
            (3.0, 0.5),
            (0.01, 0.02),
        ] {
            let eps = 2.0 * sd;
            let n = 200_000;
            let (lo, hi) = (-eps, eps);
            let h = (hi - lo) / n as f64;
            let integral: f64 = (0..n)
                .map(|i| {
                    let g = lo + (i as f64 + 0.5) * h;
                    (eps - g.abs()) * pdf((g - mean) / sd) / sd
                })
                .sum::<f64>()
                * h;
            let eff = contour_criterion(ContourRule::Eff, mean, sd * sd);
            assert!(
                (eff - integral).abs() < 1e-6 * sd.max(integral),
                "μ {mean} σ {sd}: {eff} vs {integral}"
            );
        }
    }

    /// The sign calibration solves its defining equation: at the returned `κ` the
    /// leave-one-out predictions expect as many wrong signs (plus one half) as they make,
    /// computed here from refits without each sample (no closed form).
    #[test]
    fn sign_calibration_matches_refitted_leave_one_out() {
        let n = 30;
        let x: Vec<f64> = (0..n)
            .flat_map(|k| {
                [
                    (k as f64 * 0.754_877_7) % 1.0,
                    (k as f64 * 0.569_840_3 + 0.1) % 1.0,
                ]
            })
            .collect();
        let y: Vec<f64> = x.chunks_exact(2).map(surface).collect();
        let m = fixed_fit(&x, &y);
        let kappa = sign_calibration(&m);
        let (mut wrong, mut expected) = (0.0, 0.0);
        for i in 0..n {
            let (xs, ys) = crate::kriging::without_sample(&x, &y, i);
            let r = fixed_fit(&xs, &ys);
            let p = r.predict(&x[2 * i..2 * i + 2]).unwrap();
            let sd = (p.variance / r.process_variance() * m.process_variance()).sqrt();
            expected += normal_cdf(-p.mean.abs() / (kappa * sd));
            if (p.mean >= 0.0) != (y[i] >= 0.0) {
                wrong += 1.0;
            }
        }
        assert!(wrong > 0.0, "the case should have wrong signs");
        assert!(kappa > 0.1 && kappa < 10.0, "{kappa}");
        assert!(
            (expected - (wrong + 0.5)).abs() < 1e-6,
            "{expected} vs {wrong} + 1/2"
        );
    }

    /// With samples at the centres of a 5 × 5 grid of cells and the counting points on a
    /// 50 × 50 grid of cell centres, every sample's cell holds exactly 100 points: the
    /// volume weights are all 1 and the two calibrations agree exactly; with the counting
    /// points crowded into one corner they differ.
    #[test]
    fn volume_weights_reduce_to_the_plain_calibration_on_equal_cells() {
        use crate::kriging::{Domain, Hyperparameters, Kernel, Nugget};
        let dom = Domain::new(&[0.0, 0.0], &[1.0, 1.0]).unwrap();
        let x: Vec<f64> = (0..25)
            .flat_map(|k| [0.1 + 0.2 * (k % 5) as f64, 0.1 + 0.2 * (k / 5) as f64])
            .collect();
        let y: Vec<f64> = x
            .chunks_exact(2)
            .map(|p| (7.0 * p[0]).sin() * (5.0 * p[1]).cos() + 0.1)
            .collect();
        let h = Hyperparameters::new(vec![0.3, 0.3]).unwrap();
        let m = Kriging::with_hyperparameters(
            &dom,
            &x,
            &y,
            Kernel::Matern32Radial,
            &h,
            Nugget::Fixed(0.0),
        )
        .unwrap();
        let pts: Vec<f64> = (0..2500)
            .flat_map(|k| [0.01 + 0.02 * (k % 50) as f64, 0.01 + 0.02 * (k / 50) as f64])
            .collect();
        assert_eq!(sign_calibration_by_volume(&m, &pts), sign_calibration(&m));
        let corner: Vec<f64> = pts.iter().map(|v| 0.3 * v).collect();
        assert_ne!(
            sign_calibration_by_volume(&m, &corner),
            sign_calibration(&m)
        );
    }

    /// The cross-validated share on equal cells (a 5 × 5 grid of samples, counting points on
    /// the 50 × 50 grid of cell centres: each sample stands for 1/25 of the box) is the
    /// count of samples whose sign a refit without them gets wrong, over 25; with every
    /// counting point in one sample's cell it is 1 or 0 as that sample's sign is wrong.
    #[test]
    fn cross_validated_share_counts_refitted_wrong_signs_by_volume() {
        let x: Vec<f64> = (0..25)
            .flat_map(|k| [0.1 + 0.2 * (k % 5) as f64, 0.1 + 0.2 * (k / 5) as f64])
            .collect();
        let y: Vec<f64> = x.chunks_exact(2).map(surface).collect();
        let m = fixed_fit(&x, &y);
        let wrong: Vec<bool> = (0..25)
            .map(|i| {
                let (xs, ys) = crate::kriging::without_sample(&x, &y, i);
                let p = fixed_fit(&xs, &ys).predict(&x[2 * i..2 * i + 2]).unwrap();
                (p.mean >= 0.0) != (y[i] >= 0.0)
            })
            .collect();
        let count = wrong.iter().filter(|&&w| w).count();
        assert!(
            count > 0 && count < 25,
            "the case should have some wrong signs"
        );
        let pts: Vec<f64> = (0..2500)
            .flat_map(|k| [0.01 + 0.02 * (k % 50) as f64, 0.01 + 0.02 * (k / 50) as f64])
            .collect();
        let share = cross_validated_share(&m, &pts);
        assert!(
            (share - count as f64 / 25.0).abs() < 1e-12,
            "{share} vs {count}/25"
        );
        for i in [
            wrong.iter().position(|&w| w).unwrap(),
            wrong.iter().position(|&w| !w).unwrap(),
        ] {
            let near: Vec<f64> = (0..10).flat_map(|_| [x[2 * i], x[2 * i + 1]]).collect();
            let expected: f64 = if wrong[i] { 1.0 } else { 0.0 };
            // Bits, so that a share of −0 (an empty sum) fails too.
            assert_eq!(
                cross_validated_share(&m, &near).to_bits(),
                expected.to_bits(),
                "sample {i}"
            );
        }
        // Unequal volumes: 3 of the 4 counting points next to a wrong sample, 1 next to a
        // right one.
        let (bad, good) = (
            wrong.iter().position(|&w| w).unwrap(),
            wrong.iter().position(|&w| !w).unwrap(),
        );
        let mixed: Vec<f64> = [bad, bad, bad, good]
            .iter()
            .flat_map(|&i| [x[2 * i], x[2 * i + 1]])
            .collect();
        let share = cross_validated_share(&m, &mixed);
        assert!((share - 0.75).abs() < 1e-12, "{share}");
    }

    #[test]
    fn rules_prefer_uncertain_points_near_zero() {
        for rule in [ContourRule::U, ContourRule::Eff, ContourRule::Straddle] {
            let near = contour_criterion(rule, 0.01, 0.04);
            let far = contour_criterion(rule, 1.0, 0.04);
            let sure = contour_criterion(rule, 0.01, 1e-8);
            assert!(near > far, "{rule:?}");
            assert!(near > sure, "{rule:?}");
        }
        assert_eq!(
            contour_criterion(ContourRule::U, 0.3, 0.0),
            f64::NEG_INFINITY
        );
        assert!((contour_criterion(ContourRule::Straddle, -0.5, 1.0) - 1.46).abs() < 1e-12);
    }
}
