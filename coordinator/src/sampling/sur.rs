//! Stepwise uncertainty reduction for the level set `y = 0` (docs/methods.md §6, SUR): the
//! next sample is the point whose observation most reduces, in expectation under the kriging
//! posterior, the integrated probability of misclassification
//! `H_n = ∫ τ_n(x) dx`, `τ_n(x) = Φ(−|m_n(x)| / s_n(x))` — the same quantity as the
//! misclassified-share estimate of the stopping rule (Bect, Ginsbourger, Li, Picheny &
//! Vazquez 2012, with the misclassification loss `min(p, 1 − p)`).
//!
//! With the hyperparameters and `σ̂²` fixed, adding an observation at `x_c` changes the
//! posterior in closed form (the kriging update formulas; Chevalier, Ginsbourger & Emery
//! 2014 for the ordinary kriging case): the new variance at `x` is
//! `s²_{n+1}(x) = s²_n(x) − k_n(x, x_c)² / (s²_n(x_c) + σ̂²τ²)` whatever the value, and the new
//! mean is Gaussian around the current one with variance `γ² = k_n(x, x_c)² / (s²_n(x_c) +
//! σ̂²τ²)`. The expected new `τ` is then a bivariate normal probability, and the expected
//! reduction at `x`, with `a = |m_n(x)|`, `ρ = γ / s_n(x)`, is
//!
//! `τ_n(x) − E[τ_{n+1}(x)] = Φ(−a/γ) − 2 Φ₂(a/s_n, −a/γ; −ρ)`,
//!
//! two small terms and no cancellation against 1. The criterion is its mean over a fixed
//! integration set of the box (a random Latin hypercube of [`INTEGRATION_PER_DIM`]` · d`
//! points), restricted at each step to the points that carry all but [`PRUNED_SHARE`] of
//! `Σ τ_n` (the reduction at a point never exceeds its `τ_n`, so the rest can change the
//! criterion by at most that share).

use std::sync::OnceLock;

use rand::Rng;

use super::contour::{normal_cdf, wrong_sign_probability};
use super::neighbours::KdTree;
use super::{maximise, SamplingError, SearchOutcome, SearchSettings};
use crate::kriging::{CovarianceFactors, Kriging};

/// Integration points of the criterion per input dimension.
pub const INTEGRATION_PER_DIM: usize = 1000;
/// Share of `Σ τ_n` left out with the integration points of smallest `τ_n`.
pub const PRUNED_SHARE: f64 = 1e-3;
/// At most this many integration points enter the criterion at one step.
pub const MAX_INTEGRATION: usize = 1000;
/// Integration points of largest `τ_n` also scored as candidates.
const TOP_SEEDS: usize = 50;

/// The search of the SUR step: fewer random candidates and compass polls than EIGF's (each
/// evaluation integrates over up to [`MAX_INTEGRATION`] points), plus the integration points
/// of largest `τ_n` as seeds.
pub const SUR_SEARCH: SearchSettings = SearchSettings {
    candidates_per_dim: 100,
    local_starts: 3,
    local_evaluations: 30,
    vertex_seeds: false,
};

/// The nodes in `(0, 1)` and weights of the Gauss–Legendre rule of even order `n` on
/// `[−1, 1]` (the other half is the mirror image), by Newton's method on `P_n`.
fn gauss_legendre_half(n: usize) -> Vec<(f64, f64)> {
    (1..=n / 2)
        .map(|i| {
            let mut x = (std::f64::consts::PI * (i as f64 - 0.25) / (n as f64 + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            (x, 2.0 / ((1.0 - x * x) * dp * dp))
        })
        .collect()
}

/// The 6-, 12- and 20-point rules of Genz's bivariate normal algorithm.
fn rules() -> &'static [Vec<(f64, f64)>; 3] {
    static RULES: OnceLock<[Vec<(f64, f64)>; 3]> = OnceLock::new();
    RULES.get_or_init(|| {
        [
            gauss_legendre_half(6),
            gauss_legendre_half(12),
            gauss_legendre_half(20),
        ]
    })
}

/// `P(X > h, Y > k)` for standard normals of correlation `r` (Genz 2004, *Statistics and
/// Computing* 14: Drezner–Wesolowsky's integral in `asin r` for `|r| < 0.925`, Genz's
/// expansion about `|r| = 1` beyond). Absolute error about that of [`normal_cdf`] (≈1e-7).
fn bvnu(h: f64, k: f64, r: f64) -> f64 {
    use std::f64::consts::TAU;
    if h == f64::INFINITY || k == f64::INFINITY {
        return 0.0;
    }
    if h == f64::NEG_INFINITY {
        return if k == f64::NEG_INFINITY {
            1.0
        } else {
            normal_cdf(-k)
        };
    }
    if k == f64::NEG_INFINITY {
        return normal_cdf(-h);
    }
    if r == 0.0 {
        return normal_cdf(-h) * normal_cdf(-k);
    }
    let rule = &rules()[if r.abs() < 0.3 {
        0
    } else if r.abs() < 0.75 {
        1
    } else {
        2
    }];
    let mut hk = h * k;
    let mut bvn = 0.0;
    if r.abs() < 0.925 {
        let hs = (h * h + k * k) / 2.0;
        let asr = r.asin();
        for &(x, w) in rule {
            for t in [1.0 + x, 1.0 - x] {
                let sn = (asr * t / 2.0).sin();
                bvn += w * ((sn * hk - hs) / (1.0 - sn * sn)).exp();
            }
        }
        bvn = bvn * asr / (2.0 * TAU) + normal_cdf(-h) * normal_cdf(-k);
    } else {
        let mut k = k;
        if r < 0.0 {
            k = -k;
            hk = -hk;
        }
        if r.abs() < 1.0 {
            let as_ = (1.0 - r) * (1.0 + r);
            let mut a = as_.sqrt();
            let bs = (h - k) * (h - k);
            let c = (4.0 - hk) / 8.0;
            let d = (12.0 - hk) / 16.0;
            bvn = a
                * (-(bs / as_ + hk) / 2.0).exp()
                * (1.0 - c * (bs - as_) * (1.0 - d * bs / 5.0) / 3.0 + c * d * as_ * as_ / 5.0);
            if hk > -160.0 {
                let b = bs.sqrt();
                bvn -= (-hk / 2.0).exp()
                    * TAU.sqrt()
                    * normal_cdf(-b / a)
                    * b
                    * (1.0 - c * bs * (1.0 - d * bs / 5.0) / 3.0);
            }
            a /= 2.0;
            for &(x, w) in rule {
                for t in [1.0 + x, 1.0 - x] {
                    let xs = (a * t) * (a * t);
                    let rs = (1.0 - xs).sqrt();
                    let asr = -(bs / xs + hk) / 2.0;
                    if asr > -100.0 {
                        bvn += a
                            * w
                            * asr.exp()
                            * ((-hk * xs / (2.0 * (1.0 + rs) * (1.0 + rs))).exp() / rs
                                - (1.0 + c * xs * (1.0 + d * xs)));
                    }
                }
            }
            bvn = -bvn / TAU;
        }
        if r > 0.0 {
            bvn += normal_cdf(-h.max(k));
        } else {
            bvn = -bvn;
            if k > h {
                bvn += if h < 0.0 {
                    normal_cdf(k) - normal_cdf(h)
                } else {
                    normal_cdf(-h) - normal_cdf(-k)
                };
            }
        }
    }
    bvn.clamp(0.0, 1.0)
}

/// The bivariate normal distribution function `Φ₂(h, k; r) = P(X ≤ h, Y ≤ k)` for standard
/// normals of correlation `r ∈ [−1, 1]`.
pub fn bivariate_normal_cdf(h: f64, k: f64, r: f64) -> f64 {
    bvnu(-h, -k, r)
}

/// The expected reduction of the misclassification probability `τ = Φ(−|m|/s)` at a point of
/// kriging mean `mean` and variance `var` when an observation changes its mean by a Gaussian
/// of variance `gamma2` (and its variance to `var − gamma2`): `τ − E[Φ(−|M|/s')]`, in
/// `[0, τ]` (see the module docs for the formula).
pub fn expected_reduction(mean: f64, var: f64, gamma2: f64) -> f64 {
    weighted_reduction(mean, var, gamma2, 1.0, 1.0)
}

/// [`expected_reduction`] of the class-weighted loss: a point of class `≥ 0` taken for `< 0`
/// costs `w_pos`, the other way round `w_neg`; the class taken is the sign of the mean. With
/// `a = |m|`, `B = Φ₂(a/s, −a/γ; −γ/s)` and `w` the weight of the class the mean does not
/// predict now, the reduction is `w Φ(−a/γ) − (w_pos + w_neg) B` (docs/methods.md §6, SUR).
/// It is at most `3 max(w) Φ(−a/γ)`; below `a/γ = 6` it is computed, beyond it is 0.
pub fn weighted_reduction(mean: f64, var: f64, gamma2: f64, w_pos: f64, w_neg: f64) -> f64 {
    if !(var > 0.0) || !(gamma2 > 0.0) {
        return 0.0;
    }
    let s = var.sqrt();
    let a = mean.abs();
    // The weight of the error made now: taking the point for `≥ 0` errs if it is `< 0`.
    let w_now = if mean >= 0.0 { w_neg } else { w_pos };
    if gamma2 >= var {
        // The observation settles the sign.
        return w_now * normal_cdf(-a / s);
    }
    if a * a > 36.0 * gamma2 {
        return 0.0;
    }
    let g = gamma2.sqrt();
    let b = bivariate_normal_cdf(a / s, -a / g, -g / s);
    w_now * normal_cdf(-a / g) - (w_pos + w_neg) * b
}

/// The SUR criterion of one model over its integration points, ready to score candidates.
pub(crate) struct SurCriterion<'m> {
    model: &'m Kriging,
    /// The integration points kept (those carrying all but [`PRUNED_SHARE`] of `Σ τ`).
    kept: CovarianceFactors,
    /// All integration points, for the mean.
    total: usize,
    /// `σ̂² τ²`, the variance of an observation's noise.
    noise: f64,
    /// The loss of taking a point of class `≥ 0` for `< 0`, and the other way round.
    weights: (f64, f64),
    /// `Σ τ_n / total` over all integration points: the current estimate of the
    /// misclassified share (read by the tests).
    #[cfg_attr(not(test), allow(dead_code))]
    pub share: f64,
    /// `Σ τ_n / total` over the integration points left out: the most the pruning can change
    /// the criterion by (read by the tests).
    #[cfg_attr(not(test), allow(dead_code))]
    pub omitted: f64,
}

impl<'m> SurCriterion<'m> {
    /// The criterion of `model` over `integration` (normalised, row-major) for the loss
    /// `weights` (`≥ 0` taken for `< 0`, `< 0` taken for `≥ 0`; `None`: the balanced weights
    /// of [`balanced_weights`]); `prune` leaves out the points of smallest weighted `τ_n` (see
    /// the module docs), else every point is kept.
    pub(crate) fn new(
        model: &'m Kriging,
        integration: &[f64],
        weights: Option<(f64, f64)>,
        prune: bool,
    ) -> Self {
        let d = model.dim();
        let all = model.covariance_factors(integration);
        let total = all.mean.len();
        let weights = weights.unwrap_or_else(|| balanced_weights(&all.mean, &all.var));
        let tau: Vec<f64> = all
            .mean
            .iter()
            .zip(&all.var)
            .map(|(&m, &v)| {
                wrong_sign_probability(m, v, 1.0) * if m >= 0.0 { weights.1 } else { weights.0 }
            })
            .collect();
        let sum: f64 = tau.iter().sum();
        let mut order: Vec<usize> = (0..total).filter(|&j| tau[j] > 0.0).collect();
        if prune {
            order.sort_by(|&a, &b| tau[b].total_cmp(&tau[a]).then(a.cmp(&b)));
            let mut acc = 0.0;
            let mut keep = 0;
            for &j in &order {
                if keep == MAX_INTEGRATION || acc >= (1.0 - PRUNED_SHARE) * sum {
                    break;
                }
                acc += tau[j];
                keep += 1;
            }
            order.truncate(keep);
        }
        let kept_sum: f64 = order.iter().map(|&j| tau[j]).sum();
        // The kept points' columns of the factors already computed for all of them.
        let kept = CovarianceFactors {
            points: order
                .iter()
                .flat_map(|&j| all.points[j * d..(j + 1) * d].iter().copied())
                .collect(),
            w: all.w.select_columns(order.iter()),
            v: order.iter().map(|&j| all.v[j]).collect(),
            mean: order.iter().map(|&j| all.mean[j]).collect(),
            var: order.iter().map(|&j| all.var[j]).collect(),
        };
        Self {
            model,
            kept,
            total,
            noise: model.process_variance() * model.nugget(),
            weights,
            share: if total == 0 { 0.0 } else { sum / total as f64 },
            omitted: if total == 0 {
                0.0
            } else {
                (sum - kept_sum).max(0.0) / total as f64
            },
        }
    }

    /// The kept integration points (normalised, row-major), largest `τ_n` first when pruned.
    pub(crate) fn kept_points(&self) -> &[f64] {
        &self.kept.points
    }

    /// The criterion at the normalised points `us` (row-major) into `out`: the expected
    /// reduction of the integrated misclassification probability, as a share of the box.
    pub(crate) fn score(&self, us: &[f64], out: &mut [f64]) {
        if self.total == 0 {
            out.fill(0.0);
            return;
        }
        let cands = self.model.covariance_factors(us);
        let m = self.kept.mean.len();
        let cross = self.kept.w.tr_mul(&cands.w);
        let (sigma2, s) = self.model.covariance_scale();
        let d = self.model.dim();
        for (c, o) in out.iter_mut().enumerate() {
            let sc2 = cands.var[c] + self.noise;
            if !(sc2 > 0.0) {
                *o = 0.0;
                continue;
            }
            let uc = &cands.points[c * d..(c + 1) * d];
            let col = &cross.as_slice()[c * m..(c + 1) * m];
            let mut sum = 0.0;
            let kept = self.kept.points.chunks_exact(d).zip(col);
            for ((uj, &cross_j), ((&mean, &var), &v)) in
                kept.zip(self.kept.mean.iter().zip(&self.kept.var).zip(&self.kept.v))
            {
                let k = sigma2 * (self.model.correlation(uj, uc) - cross_j + v * cands.v[c] / s);
                let gamma2 = k * k / sc2;
                // Below ρ² = 1e-8 the reduction is below 1e-8 τ: skip the bivariate normal.
                if gamma2 > 1e-8 * var {
                    sum += weighted_reduction(mean, var, gamma2, self.weights.0, self.weights.1);
                }
            }
            *o = sum / self.total as f64;
        }
    }
}

/// Loss weights that count both classes alike whatever their volumes: `1 / (2 V)` for the
/// class of estimated volume share `V = mean Φ(±m/s)` over the points, `V` kept in
/// `[0.01, 0.99]` (a class not seen yet weighs at most 50).
pub(crate) fn balanced_weights(mean: &[f64], var: &[f64]) -> (f64, f64) {
    if mean.is_empty() {
        return (1.0, 1.0);
    }
    let pos: f64 = mean
        .iter()
        .zip(var)
        .map(|(&m, &v)| {
            let sd = v.max(0.0).sqrt();
            if sd > 0.0 {
                normal_cdf(m / sd)
            } else if m >= 0.0 {
                1.0
            } else {
                0.0
            }
        })
        .sum::<f64>()
        / mean.len() as f64;
    let pos = pos.clamp(0.01, 0.99);
    (0.5 / pos, 0.5 / (1.0 - pos))
}

/// The SUR step on `model`: the maximiser of the criterion over the unit box (random
/// candidates, the integration points of largest `τ_n`, compass searches), points within
/// `min_separation` of a sample excluded; `weights` as in [`SurCriterion::new`].
pub(crate) fn sur_search<R: Rng + ?Sized>(
    model: &Kriging,
    integration: &[f64],
    weights: Option<(f64, f64)>,
    min_separation: f64,
    rng: &mut R,
) -> Result<SearchOutcome, SamplingError> {
    let d = model.dim();
    let crit = SurCriterion::new(model, integration, weights, true);
    let tree = KdTree::new(model.normalised_samples(), d);
    let min_sep2 = min_separation * min_separation;
    let top = crit.kept_points().len().min(TOP_SEEDS * d);
    let seeds = crit.kept_points()[..top].to_vec();
    let allowed = |u: &[f64]| tree.nearest(u).1 >= min_sep2;
    maximise(
        d,
        &SUR_SEARCH,
        rng,
        &seeds,
        |us: &[f64], out: &mut [f64]| -> Result<(), SamplingError> {
            crit.score(us, out);
            for (o, u) in out.iter_mut().zip(us.chunks_exact(d)) {
                if !allowed(u) {
                    *o = f64::NEG_INFINITY;
                }
            }
            Ok(())
        },
        |u: &[f64]| -> Result<f64, SamplingError> {
            if !allowed(u) {
                return Ok(f64::NEG_INFINITY);
            }
            let mut o = [0.0];
            crit.score(u, &mut o);
            Ok(o[0])
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kriging::{Domain, Hyperparameters, Kernel, Nugget};

    /// The rules integrate `x^p` exactly up to degree `2n − 1` and their weights sum to 2.
    #[test]
    fn gauss_legendre_rules_are_exact() {
        for n in [6, 12, 20] {
            let half = gauss_legendre_half(n);
            assert_eq!(half.len(), n / 2);
            for p in (0..2 * n).step_by(2) {
                let q: f64 = half.iter().map(|(x, w)| 2.0 * w * x.powi(p as i32)).sum();
                let exact = 2.0 / (p as f64 + 1.0);
                assert!((q - exact).abs() < 1e-14, "n {n} p {p}: {q} vs {exact}");
            }
        }
    }

    /// `Φ₂` against its analytic values (`Φ₂(0, 0; r) = 1/4 + asin(r)/(2π)`, independence,
    /// `r = ±1`) and against an independent computation: `∫_{−∞}^h φ(x) Φ((k − r x)/√(1−r²)) dx`
    /// by Simpson's rule on 40 001 points.
    #[test]
    fn bivariate_normal_matches_analytic_values_and_quadrature() {
        for r in [-0.999, -0.95, -0.8, -0.5, -0.1, 0.2, 0.6, 0.9, 0.97, 0.9999] {
            let want = 0.25 + f64::asin(r) / std::f64::consts::TAU;
            let got = bivariate_normal_cdf(0.0, 0.0, r);
            assert!((got - want).abs() < 5e-7, "r {r}: {got} vs {want}");
        }
        assert!(
            (bivariate_normal_cdf(0.3, -1.1, 0.0) - normal_cdf(0.3) * normal_cdf(-1.1)).abs()
                < 1e-12
        );
        assert!((bivariate_normal_cdf(0.3, -1.1, 1.0) - normal_cdf(-1.1)).abs() < 5e-7);
        assert!(bivariate_normal_cdf(0.3, -1.1, -1.0) < 5e-7);
        let phi = |x: f64| (-0.5 * x * x).exp() / std::f64::consts::TAU.sqrt();
        let quad = |h: f64, k: f64, r: f64| {
            let (lo, n) = (-9.0_f64, 40_000);
            let step = (h - lo) / n as f64;
            let sr = (1.0 - r * r).sqrt();
            let f = |x: f64| phi(x) * normal_cdf((k - r * x) / sr);
            let mut s = f(lo) + f(h);
            for i in 1..n {
                s += if i % 2 == 1 { 4.0 } else { 2.0 } * f(lo + i as f64 * step);
            }
            s * step / 3.0
        };
        for &(h, k) in &[
            (0.5, -0.7),
            (-1.3, 2.1),
            (2.5, 2.5),
            (-2.0, -0.4),
            (1.0, -3.0),
        ] {
            for r in [-0.99, -0.93, -0.6, -0.2, 0.25, 0.7, 0.93, 0.99] {
                let got = bivariate_normal_cdf(h, k, r);
                let want = quad(h, k, r);
                assert!(
                    (got - want).abs() < 1e-6,
                    "h {h} k {k} r {r}: {got} vs {want}"
                );
            }
        }
    }

    /// The closed form of the expected reduction against a quadrature over the future mean.
    #[test]
    fn expected_reduction_equals_its_defining_expectation() {
        for &(m, var, g2) in &[
            (0.0, 1.0, 0.3),
            (0.4, 0.5, 0.2),
            (-1.5, 0.8, 0.7),
            (0.05, 0.01, 0.0099),
            (2.0, 1.0, 0.01),
        ] {
            let s2 = var - g2;
            let g = f64::sqrt(g2);
            let n = 200_000;
            let (lo, hi) = (-10.0, 10.0);
            let h = (hi - lo) / n as f64;
            let mut e = 0.0;
            for i in 0..n {
                let z = lo + (i as f64 + 0.5) * h;
                let mm: f64 = m + g * z;
                e += (-0.5 * z * z).exp() / std::f64::consts::TAU.sqrt()
                    * normal_cdf(-mm.abs() / s2.sqrt())
                    * h;
            }
            let want = wrong_sign_probability(m, var, 1.0) - e;
            let got = expected_reduction(m, var, g2);
            assert!((got - want).abs() < 2e-6, "{m} {var} {g2}: {got} vs {want}");
            assert!(got >= 0.0 && got <= wrong_sign_probability(m, var, 1.0));
        }
        assert_eq!(expected_reduction(0.3, 0.0, 0.1), 0.0);
        assert_eq!(expected_reduction(0.3, 1.0, 0.0), 0.0);
    }

    fn small_model(kernel: Kernel, nugget: Nugget) -> Kriging {
        let dom = Domain::new(&[0.0, 0.0], &[1.0, 1.0]).unwrap();
        let x = [
            0.1, 0.2, 0.8, 0.3, 0.4, 0.9, 0.6, 0.55, 0.25, 0.7, 0.95, 0.85,
        ];
        let f = |a: f64, b: f64| (3.0 * a).sin() + b * b - 0.8;
        let y: Vec<f64> = x.chunks_exact(2).map(|p| f(p[0], p[1])).collect();
        let h = Hyperparameters::new(vec![0.35, 0.5]).unwrap();
        Kriging::with_hyperparameters(&dom, &x, &y, kernel, &h, nugget).unwrap()
    }

    /// The criterion against brute force: for each candidate, the model refitted with the
    /// candidate observed (hyperparameters fixed, `σ̂²` held at the current value); the new
    /// mean at an integration point is affine in the observed value (checked at three values)
    /// and its variance does not depend on it (checked), so the expected new loss is a
    /// one-dimensional integral over the observation's predictive distribution, done by the
    /// midpoint rule on 20 000 cells split where the new mean changes sign (the weighted loss
    /// jumps there). No update formula and no bivariate normal enter the brute force.
    #[test]
    fn criterion_equals_refitting_per_candidate() {
        use rand::SeedableRng;
        let phi = |z: f64| (-0.5 * z * z).exp() / std::f64::consts::TAU.sqrt();
        for (kernel, nugget) in [
            (Kernel::Matern32Radial, Nugget::Fixed(0.0)),
            (Kernel::Matern52, Nugget::Fixed(0.0)),
            (Kernel::Matern32Radial, Nugget::Fixed(1e-2)),
        ] {
            let model = small_model(kernel, nugget);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
            let integ = super::super::random_lhs_unit(40, 2, &mut rng);
            let cands = [0.5, 0.5, 0.15, 0.8, 0.9, 0.1, 0.33, 0.41];
            let sigma2 = model.process_variance();
            for (wp, wn) in [(1.0, 1.0), (3.0, 0.5)] {
                let loss = |m: f64, v: f64| {
                    wrong_sign_probability(m, v, 1.0) * if m >= 0.0 { wn } else { wp }
                };
                let crit = SurCriterion::new(&model, &integ, Some((wp, wn)), false);
                let mut got = [0.0; 4];
                crit.score(&cands, &mut got);
                let now: Vec<f64> = integ
                    .chunks_exact(2)
                    .map(|u| {
                        let p = model.predict(u).unwrap();
                        loss(p.mean, p.variance)
                    })
                    .collect();
                for (c, u) in cands.chunks_exact(2).enumerate() {
                    let pc = model.predict(u).unwrap();
                    let sd = (pc.variance + sigma2 * model.nugget()).sqrt();
                    let refit = |z: f64| {
                        let mut m2 = model.clone();
                        m2.add_point(u, pc.mean + sd * z).unwrap();
                        m2
                    };
                    let (m0, m1, m2) = (refit(0.0), refit(1.0), refit(-1.7));
                    let mut future = 0.0;
                    for x in integ.chunks_exact(2) {
                        let (p0, p1, p2) = (
                            m0.predict(x).unwrap(),
                            m1.predict(x).unwrap(),
                            m2.predict(x).unwrap(),
                        );
                        let slope = p1.mean - p0.mean;
                        assert!((p2.mean - (p0.mean - 1.7 * slope)).abs() < 1e-10);
                        let v0 = p0.variance / m0.process_variance();
                        let v1 = p1.variance / m1.process_variance();
                        assert!((v0 - v1).abs() < 1e-10 * v0.max(1e-12));
                        let var = v0 * sigma2;
                        let (lo, hi, cells) = (-9.0_f64, 9.0_f64, 20_000);
                        let zs = if slope != 0.0 {
                            -p0.mean / slope
                        } else {
                            f64::NAN
                        };
                        let pieces: Vec<(f64, f64)> = if zs > lo && zs < hi {
                            vec![(lo, zs), (zs, hi)]
                        } else {
                            vec![(lo, hi)]
                        };
                        for (a, b) in pieces {
                            let k = ((cells as f64 * (b - a) / (hi - lo)).ceil() as usize).max(1);
                            let h = (b - a) / k as f64;
                            for i in 0..k {
                                let z = a + (i as f64 + 0.5) * h;
                                future += h * phi(z) * loss(p0.mean + slope * z, var);
                            }
                        }
                    }
                    let brute = (now.iter().sum::<f64>() - future) / now.len() as f64;
                    assert!(
                        (got[c] - brute).abs() < 1e-6 * brute.abs().max(1e-2),
                        "{kernel:?} {nugget:?} weights ({wp}, {wn}) candidate {c}: {} vs brute force {brute}",
                        got[c]
                    );
                    assert!(brute.abs() > 1e-4);
                }
                if (wp, wn) == (1.0, 1.0) {
                    // The share is the mean misclassification probability.
                    let share = now.iter().sum::<f64>() / now.len() as f64;
                    assert!((crit.share - share).abs() < 1e-12);
                }
            }
        }
    }

    /// Pruning changes the criterion by at most the pruned share of `Σ τ`.
    #[test]
    fn pruning_bounds_the_change() {
        use rand::SeedableRng;
        let model = small_model(Kernel::Matern32Radial, Nugget::Fixed(0.0));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let integ = super::super::random_lhs_unit(3000, 2, &mut rng);
        let full = SurCriterion::new(&model, &integ, Some((1.0, 1.0)), false);
        let pruned = SurCriterion::new(&model, &integ, Some((1.0, 1.0)), true);
        assert!(pruned.kept_points().len() < full.kept_points().len());
        assert!(pruned.omitted > 0.0 && pruned.omitted < 0.5 * full.share);
        let cands = super::super::random_lhs_unit(20, 2, &mut rng);
        let (mut a, mut b) = (vec![0.0; 20], vec![0.0; 20]);
        full.score(&cands, &mut a);
        pruned.score(&cands, &mut b);
        for (x, y) in a.iter().zip(&b) {
            assert!(y <= x && x - y <= pruned.omitted + 1e-12, "{x} {y}");
        }
    }
}
