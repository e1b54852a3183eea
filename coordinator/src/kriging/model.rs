//! The ordinary-kriging model with fixed hyperparameters: prediction (single and batched),
//! exact leave-one-out errors, bordered-Cholesky insertion, believer points and rollback.

use std::sync::OnceLock;

use nalgebra::DMatrix;

use super::likelihood::{fill_correlation, LikelihoodValue};
use super::linalg::{dot, log_det, lower_inverse, solve_lower, solve_lower_t, Factorizer};
use super::{check_finite, config, DataKind, Domain, Kernel, KrigingError, Nugget};

/// Length-scales, one per dimension, in normalised units (the box has width 1).
#[derive(Debug, Clone, PartialEq)]
pub struct Hyperparameters {
    length_scales: Vec<f64>,
}

impl Hyperparameters {
    /// Checks that every length-scale is finite and positive.
    pub fn new(length_scales: Vec<f64>) -> Result<Self, KrigingError> {
        check_finite(&length_scales, DataKind::LengthScale)?;
        if let Some((dim, &value)) = length_scales.iter().enumerate().find(|(_, &l)| l <= 0.0) {
            return Err(KrigingError::NonPositiveLengthScale { dim, value });
        }
        Ok(Self { length_scales })
    }

    pub(crate) fn from_log(theta: &[f64]) -> Self {
        Self {
            length_scales: theta.iter().map(|t| t.exp()).collect(),
        }
    }

    /// Length-scales `l_k`.
    pub fn length_scales(&self) -> &[f64] {
        &self.length_scales
    }

    /// `ln l_k`, the coordinates the optimiser works in.
    pub fn log_length_scales(&self) -> Vec<f64> {
        self.length_scales.iter().map(|l| l.ln()).collect()
    }
}

/// Kriging prediction at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// `ŷ(x0)`.
    pub mean: f64,
    /// `s²(x0) ≥ 0` (rounding below zero is clamped).
    pub variance: f64,
}

/// Reusable buffers for [`Kriging::predict_batch`]; allocation happens only when the model
/// or block size grows.
#[derive(Debug, Clone, Default)]
pub struct PredictionBuffers {
    r0: DMatrix<f64>,
    w: DMatrix<f64>,
    u: Vec<f64>,
}

impl PredictionBuffers {
    /// Empty buffers.
    pub fn new() -> Self {
        Self::default()
    }
}

/// The posterior of a kriging model at a set of points in the form its covariances are
/// computed from ([`Kriging::covariance_factors`]).
#[derive(Debug, Clone)]
pub(crate) struct CovarianceFactors {
    /// The points (normalised, row-major).
    pub points: Vec<f64>,
    /// `L⁻¹ r(u_j)`, one column per point (`n × m`).
    pub w: DMatrix<f64>,
    /// `1ᵀR⁻¹ r(u_j) − 1`.
    pub v: Vec<f64>,
    /// Kriging mean.
    pub mean: Vec<f64>,
    /// Kriging variance.
    pub var: Vec<f64>,
}

/// The samples `x` (row-major, `x.len() / y.len()` coordinates each) and values `y` without
/// sample `i`: the data of a leave-one-out refit in the tests.
#[cfg(test)]
pub(crate) fn without_sample(x: &[f64], y: &[f64], i: usize) -> (Vec<f64>, Vec<f64>) {
    let d = x.len() / y.len();
    let keep = (0..y.len()).filter(|&j| j != i);
    let xs = keep
        .clone()
        .flat_map(|j| x[j * d..(j + 1) * d].iter().copied())
        .collect();
    (xs, keep.map(|j| y[j]).collect())
}

/// Points per block of the batched prediction.
const BATCH: usize = 256;
/// Row block of the triangular product `L⁻¹ R0`, skipping the zero upper triangle.
const ROWS: usize = 64;

/// Validates samples and returns them normalised, row-major.
pub(crate) fn normalised_samples(
    domain: &Domain,
    x: &[f64],
    y: &[f64],
) -> Result<Vec<f64>, KrigingError> {
    let d = domain.dim();
    if !x.len().is_multiple_of(d) {
        return Err(KrigingError::DimensionMismatch {
            expected: d * x.len().div_ceil(d),
            got: x.len(),
        });
    }
    let n = x.len() / d;
    if n != y.len() {
        return Err(KrigingError::ValueCountMismatch {
            points: n,
            values: y.len(),
        });
    }
    if n < 2 {
        return Err(KrigingError::TooFewPoints { n, min: 2 });
    }
    check_finite(x, DataKind::Input)?;
    check_finite(y, DataKind::Output)?;
    let mut xn = vec![0.0; x.len()];
    for (row, out) in x.chunks_exact(d).zip(xn.chunks_exact_mut(d)) {
        domain.normalise_into(row, out);
    }
    Ok(xn)
}

/// Ordinary kriging with fixed hyperparameters (docs/methods.md §4).
#[derive(Debug, Clone)]
pub struct Kriging {
    domain: Domain,
    kernel: Kernel,
    nugget_policy: Nugget,
    hyper: Hyperparameters,
    q: Vec<f64>,
    d: usize,
    n: usize,
    x: Vec<f64>,
    y: Vec<f64>,
    /// Capacity (leading dimension) of the column-major factor `l`.
    cap: usize,
    l: Vec<f64>,
    tau2: f64,
    a: Vec<f64>,
    b: Vec<f64>,
    alpha: Vec<f64>,
    c: Vec<f64>,
    s: f64,
    mu: f64,
    sigma2: f64,
    log_det: f64,
    linv: OnceLock<DMatrix<f64>>,
}

impl Kriging {
    /// Builds the model of samples `x` (row-major `n × d`, in the box `domain`) and values
    /// `y` with the given hyperparameters.
    pub fn with_hyperparameters(
        domain: &Domain,
        x: &[f64],
        y: &[f64],
        kernel: Kernel,
        hyper: &Hyperparameters,
        nugget: Nugget,
    ) -> Result<Self, KrigingError> {
        config::validate_nugget(nugget)?;
        let d = domain.dim();
        if hyper.length_scales.len() != d {
            return Err(KrigingError::DimensionMismatch {
                expected: d,
                got: hyper.length_scales.len(),
            });
        }
        let xn = normalised_samples(domain, x, y)?;
        Self::from_normalised(
            domain.clone(),
            xn,
            y.to_vec(),
            kernel,
            hyper.clone(),
            nugget,
        )
    }

    pub(crate) fn from_normalised(
        domain: Domain,
        x: Vec<f64>,
        y: Vec<f64>,
        kernel: Kernel,
        hyper: Hyperparameters,
        nugget_policy: Nugget,
    ) -> Result<Self, KrigingError> {
        let d = domain.dim();
        let n = y.len();
        let mut q = vec![0.0; d];
        kernel.inverse_scales(&hyper.length_scales, &mut q);
        let cap = n + (n / 4).max(8);
        let mut r = vec![0.0; n * n];
        fill_correlation(&x, n, d, kernel, &q, &mut r);
        let mut l = vec![0.0; cap * cap];
        let tau2 = Factorizer::default().factor_with_nugget(&r, n, &mut l, cap, nugget_policy)?;
        let mut model = Self {
            domain,
            kernel,
            nugget_policy,
            hyper,
            q,
            d,
            n,
            x,
            y,
            cap,
            l,
            tau2,
            a: Vec::with_capacity(cap),
            b: Vec::with_capacity(cap),
            alpha: Vec::new(),
            c: Vec::new(),
            s: 0.0,
            mu: 0.0,
            sigma2: 0.0,
            log_det: 0.0,
            linv: OnceLock::new(),
        };
        model.a = vec![1.0; n];
        solve_lower(&model.l, cap, n, &mut model.a);
        model.b = model.y.clone();
        solve_lower(&model.l, cap, n, &mut model.b);
        model.log_det = log_det(&model.l, cap, n);
        model.refresh();
        Ok(model)
    }

    /// Recomputes the GLS quantities from `a = L⁻¹1` and `b = L⁻¹y` (two O(n²) solves).
    fn refresh(&mut self) {
        let n = self.n;
        self.s = dot(&self.a, &self.a);
        self.mu = dot(&self.a, &self.b) / self.s;
        let e: Vec<f64> = self
            .b
            .iter()
            .zip(&self.a)
            .map(|(b, a)| b - self.mu * a)
            .collect();
        self.sigma2 = dot(&e, &e) / n as f64;
        self.alpha = e;
        solve_lower_t(&self.l, self.cap, n, &mut self.alpha);
        self.c = self.a.clone();
        solve_lower_t(&self.l, self.cap, n, &mut self.c);
        self.linv = OnceLock::new();
    }

    /// Number of samples.
    pub fn n_points(&self) -> usize {
        self.n
    }

    /// Input dimension.
    pub fn dim(&self) -> usize {
        self.d
    }

    /// The input box.
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// Correlation family.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Nugget policy the model was built with.
    pub fn nugget_policy(&self) -> Nugget {
        self.nugget_policy
    }

    /// Length-scales in use.
    pub fn hyperparameters(&self) -> &Hyperparameters {
        &self.hyper
    }

    /// GLS mean `μ̂`.
    pub fn mean_estimate(&self) -> f64 {
        self.mu
    }

    /// Process variance `σ̂²`.
    pub fn process_variance(&self) -> f64 {
        self.sigma2
    }

    /// Nugget `τ²` on the diagonal (0 unless the condition rule fired or it was fixed).
    pub fn nugget(&self) -> f64 {
        self.tau2
    }

    /// The concentrated likelihood of the current samples at the current hyperparameters.
    pub fn likelihood(&self) -> LikelihoodValue {
        LikelihoodValue {
            objective: self.n as f64 * self.sigma2.max(f64::MIN_POSITIVE).ln() + self.log_det,
            mu: self.mu,
            sigma2: self.sigma2,
            nugget: self.tau2,
            m: self.n,
        }
    }

    /// Observed values.
    pub fn values(&self) -> &[f64] {
        &self.y
    }

    /// Sample `i` in the original box coordinates.
    pub fn sample(&self, i: usize) -> Option<Vec<f64>> {
        (i < self.n).then(|| {
            self.domain
                .denormalise(&self.x[i * self.d..(i + 1) * self.d])
        })
    }

    /// Samples normalised to `[0, 1]^d`, row-major.
    pub fn normalised_samples(&self) -> &[f64] {
        &self.x
    }

    fn normalise_query(&self, x: &[f64]) -> Result<Vec<f64>, KrigingError> {
        if x.len() != self.d {
            return Err(KrigingError::DimensionMismatch {
                expected: self.d,
                got: x.len(),
            });
        }
        check_finite(x, DataKind::Query)?;
        let mut u = vec![0.0; self.d];
        self.domain.normalise_into(x, &mut u);
        Ok(u)
    }

    fn correlations(&self, u: &[f64], out: &mut [f64]) {
        for (o, xi) in out.iter_mut().zip(self.x.chunks_exact(self.d)) {
            *o = self.kernel.corr(xi, u, &self.q);
        }
    }

    fn finish(&self, r0: &[f64], w_norm2: f64) -> Prediction {
        let mean = self.mu + dot(r0, &self.alpha);
        let u0 = dot(r0, &self.c) - 1.0;
        let variance = self.sigma2 * (1.0 - w_norm2 + u0 * u0 / self.s);
        Prediction {
            mean,
            variance: variance.max(0.0),
        }
    }

    /// Mean and variance at `x` (original coordinates).
    pub fn predict(&self, x: &[f64]) -> Result<Prediction, KrigingError> {
        let u = self.normalise_query(x)?;
        let mut r0 = vec![0.0; self.n];
        self.correlations(&u, &mut r0);
        let mut w = r0.clone();
        solve_lower(&self.l, self.cap, self.n, &mut w);
        Ok(self.finish(&r0, dot(&w, &w)))
    }

    /// Means and variances at the row-major points `xs` (`m × d`, original coordinates)
    /// into `means` and `variances` (length `m` each). Works in blocks through GEMM with a
    /// cached `L⁻¹`; no allocation per point.
    pub fn predict_batch(
        &self,
        xs: &[f64],
        means: &mut [f64],
        variances: &mut [f64],
        buf: &mut PredictionBuffers,
    ) -> Result<(), KrigingError> {
        let (n, d) = (self.n, self.d);
        let m = means.len();
        if xs.len() != m * d {
            return Err(KrigingError::DimensionMismatch {
                expected: m * d,
                got: xs.len(),
            });
        }
        if variances.len() != m {
            return Err(KrigingError::DimensionMismatch {
                expected: m,
                got: variances.len(),
            });
        }
        check_finite(xs, DataKind::Query)?;
        let linv = self.linv();
        if buf.r0.shape() != (n, BATCH) {
            buf.r0 = DMatrix::zeros(n, BATCH);
            buf.w = DMatrix::zeros(n, BATCH);
        }
        buf.u.resize(d, 0.0);
        for (start, chunk) in (0..m).step_by(BATCH).zip(xs.chunks(BATCH * d)) {
            let cols = chunk.len() / d;
            for (j, p) in chunk.chunks_exact(d).enumerate() {
                self.domain.normalise_into(p, &mut buf.u);
                let col = &mut buf.r0.as_mut_slice()[j * n..(j + 1) * n];
                for (o, xi) in col.iter_mut().zip(self.x.chunks_exact(d)) {
                    *o = self.kernel.corr(xi, &buf.u, &self.q);
                }
            }
            let mut i0 = 0;
            while i0 < n {
                let i1 = (i0 + ROWS).min(n);
                let lv = linv.view((i0, 0), (i1 - i0, i1));
                let rv = buf.r0.view((0, 0), (i1, cols));
                buf.w
                    .view_mut((i0, 0), (i1 - i0, cols))
                    .gemm(1.0, &lv, &rv, 0.0);
                i0 = i1;
            }
            for j in 0..cols {
                let r0 = &buf.r0.as_slice()[j * n..(j + 1) * n];
                let w = &buf.w.as_slice()[j * n..(j + 1) * n];
                let p = self.finish(r0, dot(w, w));
                means[start + j] = p.mean;
                variances[start + j] = p.variance;
            }
        }
        Ok(())
    }

    /// The posterior at normalised points `us` (row-major `m × d`) in the pieces from which
    /// posterior covariances follow without refitting (docs/methods.md §6, SUR):
    /// `w_j = L⁻¹ r(u_j)` and `v_j = 1ᵀR⁻¹ r(u_j) − 1`, with the mean and variance there. The
    /// covariance of two points is `k_n(x_i, x_j) = σ̂² (r(x_i, x_j) − w_i·w_j + v_i v_j / s)`
    /// (ordinary kriging: the constant mean estimated, hyperparameters and `σ̂²` fixed).
    pub(crate) fn covariance_factors(&self, us: &[f64]) -> CovarianceFactors {
        let (n, d) = (self.n, self.d);
        let m = us.len() / d;
        let linv = self.linv();
        let mut r = DMatrix::zeros(n, m);
        for (u, col) in us
            .chunks_exact(d)
            .zip(r.as_mut_slice().chunks_exact_mut(n.max(1)))
        {
            self.correlations(u, col);
        }
        let w = linv * &r;
        let (mut v, mut mean, mut var) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
        for j in 0..m {
            let rj = &r.as_slice()[j * n..(j + 1) * n];
            let wj = &w.as_slice()[j * n..(j + 1) * n];
            v[j] = dot(rj, &self.c) - 1.0;
            let p = self.finish(rj, dot(wj, wj));
            mean[j] = p.mean;
            var[j] = p.variance;
        }
        CovarianceFactors {
            points: us.to_vec(),
            w,
            v,
            mean,
            var,
        }
    }

    /// `σ̂²` and `s = 1ᵀR⁻¹1`, the scale and the constant-mean term of the posterior
    /// covariance.
    pub(crate) fn covariance_scale(&self) -> (f64, f64) {
        (self.sigma2, self.s)
    }

    /// The correlation of two normalised points at the model's length scales.
    #[inline]
    pub(crate) fn correlation(&self, u: &[f64], v: &[f64]) -> f64 {
        self.kernel.corr(u, v, &self.q)
    }

    /// The cached `L⁻¹` (computed on first use after a change).
    fn linv(&self) -> &DMatrix<f64> {
        self.linv
            .get_or_init(|| lower_inverse(&self.l, self.cap, self.n))
    }

    /// `Q_ii` of every sample, `Q = R⁻¹ − R⁻¹11ᵀR⁻¹/(1ᵀR⁻¹1)`: the leave-one-out
    /// denominators of [`Kriging::loo_errors`] and [`Kriging::loo_predictions`].
    fn loo_diagonal(&self) -> Vec<f64> {
        let n = self.n;
        let linv = self.linv();
        (0..n)
            .map(|i| {
                let col = &linv.as_slice()[i * n + i..(i + 1) * n];
                dot(col, col) - self.c[i] * self.c[i] / self.s
            })
            .collect()
    }

    /// Leave-one-out errors `e_i = y_i − ŷ_{−i}(x_i) = (Qy)_i / Q_ii` in closed form
    /// (Dubrule 1983), `Q = R⁻¹ − R⁻¹11ᵀR⁻¹/(1ᵀR⁻¹1)`, hyperparameters fixed.
    pub fn loo_errors(&self) -> Vec<f64> {
        // Qy = R⁻¹(y − μ̂1) = α.
        self.loo_diagonal()
            .iter()
            .zip(&self.alpha)
            .map(|(q_ii, a)| a / q_ii)
            .collect()
    }

    /// The mean squared standardised leave-one-out residual `κ² = mean_i e_i² / s²_{−i}`, with
    /// `e_i` as in [`Kriging::loo_errors`] and `s²_{−i} = σ̂² / Q_ii` the leave-one-out
    /// kriging variance (Dubrule 1983): 1 for a model whose variance is calibrated on its
    /// own samples, above 1 for an over-confident one.
    pub fn loo_variance_ratio(&self) -> f64 {
        let n = self.n;
        if n == 0 || !(self.sigma2 > 0.0) {
            return 1.0;
        }
        let sum: f64 = self
            .loo_diagonal()
            .iter()
            .zip(&self.alpha)
            .map(|(q_ii, a)| a * a / (q_ii * self.sigma2))
            .sum();
        sum / n as f64
    }

    /// The leave-one-out predictions at the samples in closed form (Dubrule 1983): mean
    /// `y_i − e_i` ([`Kriging::loo_errors`]) and variance `σ̂² / Q_ii`, hyperparameters fixed.
    pub fn loo_predictions(&self) -> Vec<Prediction> {
        self.loo_diagonal()
            .iter()
            .zip(self.y.iter().zip(&self.alpha))
            .map(|(q_ii, (y, a))| Prediction {
                mean: y - a / q_ii,
                variance: (self.sigma2 / q_ii).max(0.0),
            })
            .collect()
    }

    /// Index of and normalised Euclidean distance to the sample nearest to `x`.
    pub fn nearest_sample(&self, x: &[f64]) -> Result<(usize, f64), KrigingError> {
        let u = self.normalise_query(x)?;
        let (mut best, mut dist2) = (0, f64::INFINITY);
        for (i, xi) in self.x.chunks_exact(self.d).enumerate() {
            let s: f64 = xi.iter().zip(&u).map(|(a, b)| (a - b) * (a - b)).sum();
            if s < dist2 {
                best = i;
                dist2 = s;
            }
        }
        Ok((best, dist2.sqrt()))
    }

    /// Adds a sample with the hyperparameters (and nugget) unchanged by bordering the
    /// Cholesky factor: O(n²). If the new pivot proves `cond > c` under the nugget rule, the
    /// matrix is refactored with the rule instead (O(n³), nugget re-chosen).
    pub fn add_point(&mut self, x: &[f64], y: f64) -> Result<(), KrigingError> {
        let u = self.normalise_query(x)?;
        check_finite(&[y], DataKind::Output)?;
        let n = self.n;
        let mut w = vec![0.0; n];
        self.correlations(&u, &mut w);
        solve_lower(&self.l, self.cap, n, &mut w);
        let pivot2 = 1.0 + self.tau2 - dot(&w, &w);
        // λ_max ≥ 1 for a correlation matrix and λ_min ≤ pivot², so pivot² < 1/c ⇒ cond > c.
        let refactor = match self.nugget_policy {
            Nugget::Rule { max_condition } => pivot2.is_nan() || pivot2 * max_condition <= 1.0,
            Nugget::Fixed(_) | Nugget::Estimated { .. } => pivot2.is_nan() || pivot2 <= 0.0,
        };
        self.x.extend_from_slice(&u);
        self.y.push(y);
        if refactor {
            let rebuilt = Self::from_normalised(
                self.domain.clone(),
                std::mem::take(&mut self.x),
                std::mem::take(&mut self.y),
                self.kernel,
                self.hyper.clone(),
                self.nugget_policy,
            );
            return match rebuilt {
                Ok(m) => {
                    *self = m;
                    Ok(())
                }
                Err(e) => Err(e),
            };
        }
        if n + 1 > self.cap {
            self.grow(2 * self.cap);
        }
        let cap = self.cap;
        for (j, &wj) in w.iter().enumerate() {
            self.l[j * cap + n] = wj;
        }
        let dn = pivot2.sqrt();
        self.l[n * cap + n] = dn;
        self.a.push((1.0 - dot(&w, &self.a)) / dn);
        self.b.push((y - dot(&w, &self.b)) / dn);
        self.log_det += 2.0 * dn.ln();
        self.n = n + 1;
        self.refresh();
        Ok(())
    }

    fn grow(&mut self, cap: usize) {
        let mut l = vec![0.0; cap * cap];
        for j in 0..self.n {
            l[j * cap + j..j * cap + self.n]
                .copy_from_slice(&self.l[j * self.cap + j..j * self.cap + self.n]);
        }
        self.l = l;
        self.cap = cap;
    }

    /// Kriging believer: adds `x` with its predicted mean as the value (hyperparameters
    /// unchanged) and returns that value. Roll back with [`Kriging::truncate`].
    pub fn believe(&mut self, x: &[f64]) -> Result<f64, KrigingError> {
        let mean = self.predict(x)?.mean;
        self.add_point(x, mean)?;
        Ok(mean)
    }

    /// Keeps the first `keep` samples. The factor of a leading block is the leading block of
    /// the factor, so this costs O(n²) (a refactor inside [`Kriging::add_point`] is not undone).
    pub fn truncate(&mut self, keep: usize) -> Result<(), KrigingError> {
        if keep > self.n {
            return Err(KrigingError::TruncateBeyond { keep, n: self.n });
        }
        if keep < 2 {
            return Err(KrigingError::TooFewPoints { n: keep, min: 2 });
        }
        if keep == self.n {
            return Ok(());
        }
        self.n = keep;
        self.x.truncate(keep * self.d);
        self.y.truncate(keep);
        self.a.truncate(keep);
        self.b.truncate(keep);
        self.log_det = log_det(&self.l, self.cap, keep);
        self.refresh();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn data() -> (Domain, Vec<f64>, Vec<f64>) {
        let dom = Domain::new(&[-5.0, 0.0], &[10.0, 15.0]).unwrap();
        let mut x = Vec::new();
        let mut y = Vec::new();
        for i in 0..30 {
            let u = [
                ((i * 7) % 30) as f64 / 29.0,
                ((i * 11) % 30) as f64 / 29.0 + 0.01,
            ];
            let p = dom.denormalise(&u);
            y.push((p[0] / 3.0).sin() * p[1] + 0.1 * p[1] * p[1]);
            x.extend(p);
        }
        (dom, x, y)
    }

    fn model(x: &[f64], y: &[f64], dom: &Domain) -> Kriging {
        let h = Hyperparameters::new(vec![0.3, 0.5]).unwrap();
        Kriging::with_hyperparameters(dom, x, y, Kernel::Matern32, &h, Nugget::default()).unwrap()
    }

    #[test]
    fn batch_equals_single() {
        let (dom, x, y) = data();
        let m = model(&x, &y, &dom);
        let qs: Vec<f64> = (0..600)
            .flat_map(|k| dom.denormalise(&[(k as f64 * 0.37) % 1.0, (k as f64 * 0.73) % 1.0]))
            .collect();
        let (mut mu, mut var) = (vec![0.0; 600], vec![0.0; 600]);
        m.predict_batch(&qs, &mut mu, &mut var, &mut PredictionBuffers::new())
            .unwrap();
        for k in 0..600 {
            let p = m.predict(&qs[2 * k..2 * k + 2]).unwrap();
            assert_relative_eq!(p.mean, mu[k], epsilon = 1e-10);
            assert_relative_eq!(p.variance, var[k], epsilon = 1e-10 * m.process_variance());
        }
    }

    #[test]
    fn add_point_equals_refit_and_truncate_rolls_back() {
        let (dom, x, y) = data();
        let mut inc = model(&x[..40], &y[..20], &dom);
        let before = inc.predict(&[1.0, 2.0]).unwrap();
        for i in 20..30 {
            inc.add_point(&x[2 * i..2 * i + 2], y[i]).unwrap();
        }
        let full = model(&x, &y, &dom);
        assert_relative_eq!(
            inc.mean_estimate(),
            full.mean_estimate(),
            max_relative = 1e-10
        );
        assert_relative_eq!(
            inc.process_variance(),
            full.process_variance(),
            max_relative = 1e-10
        );
        assert_relative_eq!(
            inc.likelihood().objective,
            full.likelihood().objective,
            max_relative = 1e-10
        );
        let (p, q) = (
            inc.predict(&[1.0, 2.0]).unwrap(),
            full.predict(&[1.0, 2.0]).unwrap(),
        );
        assert_relative_eq!(p.mean, q.mean, max_relative = 1e-10);
        assert_relative_eq!(p.variance, q.variance, max_relative = 1e-8);
        inc.truncate(20).unwrap();
        let after = inc.predict(&[1.0, 2.0]).unwrap();
        assert_relative_eq!(before.mean, after.mean, max_relative = 1e-12);
        assert_relative_eq!(before.variance, after.variance, max_relative = 1e-10);
    }

    /// The leave-one-out variance ratio against refits without each sample in turn (same
    /// hyperparameters; each refit's variance taken relative to its own `σ̂²` and scaled by
    /// the full model's, as the closed form does).
    #[test]
    fn loo_variance_ratio_equals_refits() {
        let (dom, x, y) = data();
        let m = model(&x, &y, &dom);
        let n = y.len();
        let closed = m.loo_predictions();
        let mut sum = 0.0;
        for i in 0..n {
            let (xs, ys) = without_sample(&x, &y, i);
            let r = model(&xs, &ys, &dom);
            let p = r.predict(&x[2 * i..2 * i + 2]).unwrap();
            let v = p.variance / r.process_variance() * m.process_variance();
            sum += (y[i] - p.mean).powi(2) / v;
            assert_relative_eq!(closed[i].mean, p.mean, epsilon = 1e-9);
            assert_relative_eq!(closed[i].variance, v, max_relative = 1e-8);
        }
        assert_relative_eq!(m.loo_variance_ratio(), sum / n as f64, max_relative = 1e-8);
    }

    #[test]
    fn believer_keeps_mean_and_shrinks_variance() {
        let (dom, x, y) = data();
        let mut m = model(&x, &y, &dom);
        let probe = [3.0, 7.0];
        let before = m.predict(&probe).unwrap();
        let mu = m.believe(&[2.5, 6.0]).unwrap();
        let after = m.predict(&probe).unwrap();
        assert_relative_eq!(before.mean, after.mean, max_relative = 1e-9);
        // σ̂² shrinks by m/(m+1) since the new residual is zero.
        assert!(after.variance < before.variance);
        assert!(mu.is_finite());
        m.truncate(30).unwrap();
        assert_relative_eq!(
            m.predict(&probe).unwrap().variance,
            before.variance,
            max_relative = 1e-10
        );
    }

    #[test]
    fn duplicate_point_triggers_nugget() {
        let (dom, x, y) = data();
        let mut m = model(&x, &y, &dom);
        assert_eq!(m.nugget(), 0.0);
        m.add_point(&x[..2], y[0] + 0.5).unwrap();
        assert!(m.nugget() > 0.0);
        assert_eq!(m.n_points(), 31);
        assert!(m.predict(&x[..2]).unwrap().variance >= 0.0);
    }

    #[test]
    fn input_errors_are_typed() {
        let (dom, x, y) = data();
        let h = Hyperparameters::new(vec![0.3, 0.5]).unwrap();
        let k = Kernel::Matern32;
        let nug = Nugget::default();
        assert!(matches!(
            Kriging::with_hyperparameters(&dom, &x[..3], &y[..1], k, &h, nug),
            Err(KrigingError::DimensionMismatch { .. })
        ));
        assert!(matches!(
            Kriging::with_hyperparameters(&dom, &x[..2], &y[..1], k, &h, nug),
            Err(KrigingError::TooFewPoints { n: 1, min: 2 })
        ));
        assert!(matches!(
            Kriging::with_hyperparameters(&dom, &x, &y[..5], k, &h, nug),
            Err(KrigingError::ValueCountMismatch { .. })
        ));
        let mut bad = y.clone();
        bad[3] = f64::NAN;
        assert!(matches!(
            Kriging::with_hyperparameters(&dom, &x, &bad, k, &h, nug),
            Err(KrigingError::NonFinite {
                kind: DataKind::Output,
                index: 3
            })
        ));
        assert!(Hyperparameters::new(vec![0.0, 1.0]).is_err());
        let m = model(&x, &y, &dom);
        assert!(m.predict(&[1.0]).is_err());
        assert_eq!(m.nearest_sample(&x[4..6]).unwrap().0, 2);
    }
}
