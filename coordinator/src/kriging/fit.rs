//! Hyperparameter fit: a seeded particle swarm over log length-scales within the docs/methods.md §4
//! bounds, then a bounded quasi-Newton (projected BFGS) refinement with the analytic
//! gradient from the best distinct particles; warm starts and scheduled refits.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::likelihood::{LikelihoodValue, Workspace};
use super::model::{normalised_samples, Hyperparameters};
use super::{
    Domain, FitObjective, Kernel, Kriging, KrigingConfig, KrigingError, Nugget, RefitAction,
    ValidKrigingConfig,
};

/// Outcome of a hyperparameter fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitReport {
    /// Likelihood at the chosen hyperparameters.
    pub likelihood: LikelihoodValue,
    /// Best objective the swarm alone reached (`+∞` for a local-only refit).
    pub swarm_objective: f64,
    /// Likelihood evaluations (each one Cholesky factorisation).
    pub evaluations: usize,
    /// Of which also computed the gradient.
    pub gradients: usize,
    /// Quasi-Newton iterations over all local starts.
    pub local_iterations: usize,
}

/// Per-dimension length-scale bounds `[0.05 min|Δx_k|, 5 max|Δx_k|]` over pairwise gaps of
/// the normalised samples (row-major, `d` columns); the lower bound is `1e-5` if the
/// minimum gap is 0.
pub fn length_scale_bounds(x: &[f64], d: usize) -> Result<(Vec<f64>, Vec<f64>), KrigingError> {
    let mut lo = Vec::with_capacity(d);
    let mut hi = Vec::with_capacity(d);
    let mut col: Vec<f64> = Vec::with_capacity(x.len() / d.max(1));
    for k in 0..d {
        col.clear();
        col.extend(x.iter().skip(k).step_by(d));
        col.sort_by(f64::total_cmp);
        let min_gap = col
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(f64::INFINITY, f64::min);
        let max_gap = col.last().copied().unwrap_or(0.0) - col.first().copied().unwrap_or(0.0);
        if max_gap.is_nan() || max_gap <= 0.0 {
            return Err(KrigingError::DegenerateDimension { dim: k });
        }
        lo.push(if min_gap > 0.0 { 0.05 * min_gap } else { 1e-5 });
        hi.push(5.0 * max_gap);
    }
    Ok((lo, hi))
}

/// The bounds of [`length_scale_bounds`] with each lower bound raised to at least
/// `floor · m^(−1/d)` for `m` samples (docs/methods.md §4.4: the design's resolution), but
/// not above the upper bound; `floor = 0` leaves them as they are.
pub fn floored_length_scale_bounds(
    x: &[f64],
    d: usize,
    floor: f64,
) -> Result<(Vec<f64>, Vec<f64>), KrigingError> {
    let (mut lo, hi) = length_scale_bounds(x, d)?;
    if floor > 0.0 {
        let m = (x.len() / d) as f64;
        let resolution = floor * m.powf(-1.0 / d as f64);
        for (l, &h) in lo.iter_mut().zip(&hi) {
            *l = l.max(resolution).min(h);
        }
    }
    Ok((lo, hi))
}

/// The objective in log length-scales (and `ln τ²`); failures (indefinite even with the
/// nugget) are `+∞`.
struct Objective {
    ws: Workspace,
    kernel: Kernel,
    nugget: Nugget,
    which: FitObjective,
}

impl Objective {
    fn new(xn: &[f64], y: &[f64], d: usize, cfg: &KrigingConfig) -> Self {
        Self {
            ws: Workspace::new(xn, y, d),
            kernel: cfg.kernel,
            nugget: cfg.nugget,
            which: cfg.objective,
        }
    }

    fn eval(&mut self, theta: &[f64], g: Option<&mut [f64]>) -> Result<f64, KrigingError> {
        match self.which {
            FitObjective::Likelihood => self
                .ws
                .evaluate(self.kernel, theta, self.nugget, g)
                .map(|v| v.objective),
            FitObjective::LeaveOneOut => self.ws.evaluate_loo(self.kernel, theta, self.nugget, g),
        }
    }

    fn value(&mut self, theta: &[f64]) -> f64 {
        self.eval(theta, None).unwrap_or(f64::INFINITY)
    }

    fn value_grad(&mut self, theta: &[f64], g: &mut [f64]) -> f64 {
        match self.eval(theta, Some(g)) {
            Ok(v) if g.iter().all(|x| x.is_finite()) => v,
            _ => f64::INFINITY,
        }
    }
}

fn clamp_into(x: &mut [f64], lo: &[f64], hi: &[f64]) {
    for ((v, l), h) in x.iter_mut().zip(lo).zip(hi) {
        *v = v.clamp(*l, *h);
    }
}

/// Standard constriction-coefficient swarm (Clerc & Kennedy 2002); returns every
/// particle's personal best, best first.
fn swarm(
    obj: &mut Objective,
    lo: &[f64],
    hi: &[f64],
    size: usize,
    iterations: usize,
    rng: &mut ChaCha8Rng,
    warm: Option<&[f64]>,
) -> Vec<(f64, Vec<f64>)> {
    const W: f64 = 0.7298;
    const C: f64 = 1.49618;
    let d = lo.len();
    // Latin hypercube initial positions: every dimension's range is covered evenly.
    let mut pos: Vec<Vec<f64>> = vec![vec![0.0; d]; size];
    for k in 0..d {
        let mut perm: Vec<usize> = (0..size).collect();
        perm.shuffle(rng);
        for (p, &slot) in pos.iter_mut().zip(&perm) {
            p[k] = lo[k] + (hi[k] - lo[k]) * (slot as f64 + rng.gen::<f64>()) / size as f64;
        }
    }
    if let Some(w) = warm {
        pos[0].copy_from_slice(w);
        clamp_into(&mut pos[0], lo, hi);
    }
    let mut vel: Vec<Vec<f64>> = (0..size)
        .map(|_| {
            (0..d)
                .map(|k| 0.1 * (hi[k] - lo[k]) * (2.0 * rng.gen::<f64>() - 1.0))
                .collect()
        })
        .collect();
    let mut best: Vec<(f64, Vec<f64>)> = pos.iter().map(|p| (obj.value(p), p.clone())).collect();
    let mut g = best
        .iter()
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map_or_else(|| pos[0].clone(), |b| b.1.clone());
    let mut gf = best.iter().map(|b| b.0).fold(f64::INFINITY, f64::min);
    for _ in 0..iterations {
        for i in 0..size {
            for k in 0..d {
                let (r1, r2) = (rng.gen::<f64>(), rng.gen::<f64>());
                let vmax = 0.5 * (hi[k] - lo[k]);
                let v = W * vel[i][k]
                    + C * r1 * (best[i].1[k] - pos[i][k])
                    + C * r2 * (g[k] - pos[i][k]);
                vel[i][k] = v.clamp(-vmax, vmax);
                pos[i][k] += vel[i][k];
                if pos[i][k] < lo[k] || pos[i][k] > hi[k] {
                    pos[i][k] = pos[i][k].clamp(lo[k], hi[k]);
                    vel[i][k] = 0.0;
                }
            }
            let f = obj.value(&pos[i]);
            if f < best[i].0 {
                best[i] = (f, pos[i].clone());
                if f < gf {
                    gf = f;
                    g = pos[i].clone();
                }
            }
        }
    }
    best.sort_by(|a, b| a.0.total_cmp(&b.0));
    best
}

/// Projected BFGS on the box `[lo, hi]`: variables at a bound with the gradient pushing
/// outwards are frozen, the step is projected, Armijo backtracking on the projected path.
fn local_search(
    obj: &mut Objective,
    x0: &[f64],
    lo: &[f64],
    hi: &[f64],
    max_iter: usize,
) -> (f64, Vec<f64>, usize) {
    let d = x0.len();
    let mut x = x0.to_vec();
    clamp_into(&mut x, lo, hi);
    let mut g = vec![0.0; d];
    let mut f = obj.value_grad(&x, &mut g);
    if !f.is_finite() {
        return (f, x, 0);
    }
    let identity = |scale: f64| {
        let mut h = vec![0.0; d * d];
        for k in 0..d {
            h[k * d + k] = scale;
        }
        h
    };
    let gmax = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut h = identity(1.0 / gmax.max(1.0));
    let mut scaled = false;
    let (mut xt, mut gt, mut p) = (vec![0.0; d], vec![0.0; d], vec![0.0; d]);
    let mut iters = 0;
    for _ in 0..max_iter {
        iters += 1;
        let free: Vec<bool> = (0..d)
            .map(|k| !((x[k] <= lo[k] && g[k] > 0.0) || (x[k] >= hi[k] && g[k] < 0.0)))
            .collect();
        let pg = (0..d)
            .filter(|&k| free[k])
            .fold(0.0f64, |m, k| m.max(g[k].abs()));
        if pg <= 1e-9 * (1.0 + f.abs()) {
            break;
        }
        for k in 0..d {
            p[k] = if free[k] {
                -(0..d)
                    .filter(|&j| free[j])
                    .map(|j| h[k * d + j] * g[j])
                    .sum::<f64>()
            } else {
                0.0
            };
        }
        if p.iter().zip(&g).map(|(a, b)| a * b).sum::<f64>() >= 0.0 {
            h = identity(1.0 / gmax.max(1.0));
            for k in 0..d {
                p[k] = if free[k] { -h[k * d + k] * g[k] } else { 0.0 };
            }
        }
        // At most a factor e² per step in any length-scale.
        let pmax = p.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if pmax > 2.0 {
            p.iter_mut().for_each(|v| *v *= 2.0 / pmax);
        }
        let mut t = 1.0;
        let mut accepted = None;
        for trial in 0..30 {
            for k in 0..d {
                xt[k] = (x[k] + t * p[k]).clamp(lo[k], hi[k]);
            }
            let descent: f64 = (0..d).map(|k| g[k] * (xt[k] - x[k])).sum();
            let ft = if trial == 0 {
                obj.value_grad(&xt, &mut gt)
            } else {
                obj.value(&xt)
            };
            if ft.is_finite() && ft <= f + 1e-4 * descent {
                if trial > 0 {
                    obj.value_grad(&xt, &mut gt);
                }
                accepted = Some(ft);
                break;
            }
            t *= 0.3;
        }
        let Some(ft) = accepted else { break };
        let s: Vec<f64> = (0..d).map(|k| xt[k] - x[k]).collect();
        let y: Vec<f64> = (0..d).map(|k| gt[k] - g[k]).collect();
        let sy: f64 = s.iter().zip(&y).map(|(a, b)| a * b).sum();
        let yy: f64 = y.iter().map(|v| v * v).sum();
        let ss: f64 = s.iter().map(|v| v * v).sum();
        if sy > 1e-12 * (ss * yy).sqrt() {
            if !scaled {
                h = identity(sy / yy);
                scaled = true;
            }
            // H ← (I − ρsyᵀ) H (I − ρysᵀ) + ρssᵀ.
            let rho = 1.0 / sy;
            let hy: Vec<f64> = (0..d)
                .map(|i| (0..d).map(|j| h[i * d + j] * y[j]).sum())
                .collect();
            let yhy: f64 = y.iter().zip(&hy).map(|(a, b)| a * b).sum();
            for i in 0..d {
                for j in 0..d {
                    h[i * d + j] += -rho * (hy[i] * s[j] + s[i] * hy[j])
                        + (rho * rho * yhy + rho) * s[i] * s[j];
                }
            }
        }
        let decrease = f - ft;
        x.copy_from_slice(&xt);
        g.copy_from_slice(&gt);
        f = ft;
        if decrease <= 1e-13 * (1.0 + f.abs()) && ss.sqrt() < 1e-8 {
            break;
        }
    }
    (f, x, iters)
}

/// Bounds of the optimiser's coordinates: log length-scales, then `ln τ²` for an estimated
/// nugget.
fn log_bounds(
    xn: &[f64],
    d: usize,
    cfg: &KrigingConfig,
) -> Result<(Vec<f64>, Vec<f64>), KrigingError> {
    let nugget = cfg.nugget;
    let (lo, hi) = floored_length_scale_bounds(xn, d, cfg.length_scale_floor)?;
    let (mut lo, mut hi): (Vec<f64>, Vec<f64>) = (
        lo.iter().map(|v| v.ln()).collect(),
        hi.iter().map(|v| v.ln()).collect(),
    );
    if let Nugget::Estimated { min, max } = nugget {
        lo.push(min.ln());
        hi.push(max.ln());
    }
    Ok((lo, hi))
}

/// The optimiser's start from a model: log length-scales, then `ln τ²` for an estimated
/// nugget (the model's, or the middle of the bounds if it has none).
fn start_of(h: &Hyperparameters, tau2: f64, nugget: Nugget) -> Vec<f64> {
    let mut t = h.log_length_scales();
    if let Nugget::Estimated { min, max } = nugget {
        let mid = 0.5 * (min.ln() + max.ln());
        t.push(if tau2 > 0.0 {
            tau2.ln().clamp(min.ln(), max.ln())
        } else {
            mid
        });
    }
    t
}

/// The hyperparameters and the model's nugget policy at the optimiser's coordinates `x`.
fn from_coordinates(x: &[f64], d: usize, nugget: Nugget) -> (Hyperparameters, Nugget) {
    let hyper = Hyperparameters::from_log(&x[..d]);
    match (nugget, x.get(d)) {
        (Nugget::Estimated { .. }, Some(t)) => (hyper, Nugget::Fixed(t.exp())),
        _ => (hyper, nugget),
    }
}

fn report(
    obj: &Objective,
    likelihood: LikelihoodValue,
    swarm_objective: f64,
    local_iterations: usize,
) -> FitReport {
    FitReport {
        likelihood,
        swarm_objective,
        evaluations: obj.ws.evaluations,
        gradients: obj.ws.gradients,
        local_iterations,
    }
}

fn fit_normalised(
    domain: &Domain,
    xn: Vec<f64>,
    y: Vec<f64>,
    config: &ValidKrigingConfig,
    warm: Option<(&Hyperparameters, f64)>,
) -> Result<(Kriging, FitReport), KrigingError> {
    let cfg = config.get();
    let d = domain.dim();
    let (lo, hi) = log_bounds(&xn, d, cfg)?;
    let mut obj = Objective::new(&xn, &y, d, cfg);
    let warm_theta = match warm {
        Some((h, tau2)) if h.length_scales().len() == d => Some(start_of(h, tau2, cfg.nugget)),
        Some((h, _)) => {
            return Err(KrigingError::DimensionMismatch {
                expected: d,
                got: h.length_scales().len(),
            })
        }
        None => None,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let particles = swarm(
        &mut obj,
        &lo,
        &hi,
        cfg.swarm_size,
        cfg.swarm_iterations,
        &mut rng,
        warm_theta.as_deref(),
    );
    // Distinct starting points: at least a tenth of the box diagonal apart (log space).
    let diag: f64 = lo
        .iter()
        .zip(&hi)
        .map(|(l, h)| (h - l).powi(2))
        .sum::<f64>()
        .sqrt();
    let mut starts: Vec<&Vec<f64>> = Vec::new();
    for (f, p) in &particles {
        if starts.len() == cfg.local_starts || !f.is_finite() {
            break;
        }
        let far = starts.iter().all(|s| {
            s.iter()
                .zip(p)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt()
                > 0.1 * diag
        });
        if far {
            starts.push(p);
        }
    }
    let swarm_best = particles.first().map_or(f64::INFINITY, |p| p.0);
    let mut best = particles
        .first()
        .map_or_else(|| (f64::INFINITY, lo.clone()), |p| (p.0, p.1.clone()));
    let mut iters = 0;
    for s in starts {
        let (f, x, it) = local_search(&mut obj, s, &lo, &hi, cfg.local_max_iterations);
        iters += it;
        if f < best.0 {
            best = (f, x);
        }
    }
    let (hyper, nugget) = from_coordinates(&best.1, d, cfg.nugget);
    let model = Kriging::from_normalised(domain.clone(), xn, y, cfg.kernel, hyper, nugget)?;
    let lik = model.likelihood();
    Ok((model, report(&obj, lik, swarm_best, iters)))
}

impl Kriging {
    /// Fits the hyperparameters of samples `x` (row-major `n × d`, in the box `domain`) and
    /// values `y` by swarm plus local refinement, warm-started from `warm` if given, and
    /// returns the model with its fit report. Deterministic for a given seed.
    pub fn fit(
        domain: &Domain,
        x: &[f64],
        y: &[f64],
        config: &ValidKrigingConfig,
        warm: Option<&Hyperparameters>,
    ) -> Result<(Kriging, FitReport), KrigingError> {
        let xn = normalised_samples(domain, x, y)?;
        fit_normalised(domain, xn, y.to_vec(), config, warm.map(|h| (h, 0.0)))
    }

    /// Applies a [`RefitAction`] to the current samples: a full warm-started fit, a local
    /// refinement from the current hyperparameters, or nothing. Kernel and nugget policy
    /// come from `config`.
    pub fn refit(
        &mut self,
        action: RefitAction,
        config: &ValidKrigingConfig,
    ) -> Result<Option<FitReport>, KrigingError> {
        let cfg = config.get();
        let (xn, y) = (self.normalised_samples().to_vec(), self.values().to_vec());
        let (model, rep) = match action {
            RefitAction::Keep => return Ok(None),
            RefitAction::Full => fit_normalised(
                self.domain(),
                xn,
                y,
                config,
                Some((self.hyperparameters(), self.nugget())),
            )?,
            RefitAction::Local => {
                let d = self.dim();
                let (lo, hi) = log_bounds(&xn, d, cfg)?;
                let mut obj = Objective::new(&xn, &y, d, cfg);
                let theta = start_of(self.hyperparameters(), self.nugget(), cfg.nugget);
                let (_, x, it) = local_search(&mut obj, &theta, &lo, &hi, cfg.local_max_iterations);
                let (hyper, nugget) = from_coordinates(&x, d, cfg.nugget);
                let model = Kriging::from_normalised(
                    self.domain().clone(),
                    xn,
                    y,
                    cfg.kernel,
                    hyper,
                    nugget,
                )?;
                let lik = model.likelihood();
                let rep = report(&obj, lik, f64::INFINITY, it);
                (model, rep)
            }
        };
        *self = model;
        Ok(Some(rep))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kriging::KrigingConfig;

    fn branin_data(n: usize) -> (Domain, Vec<f64>, Vec<f64>) {
        let dom = Domain::new(&[-5.0, 0.0], &[10.0, 15.0]).unwrap();
        let design = crate::tplhd::tplhd(n, dom.lower(), &dom.upper()).unwrap();
        let x: Vec<f64> = design.iter().flatten().copied().collect();
        let y = design
            .iter()
            .map(|p| {
                let (a, b, c) = (
                    1.0,
                    5.1 / (4.0 * std::f64::consts::PI.powi(2)),
                    5.0 / std::f64::consts::PI,
                );
                a * (p[1] - b * p[0] * p[0] + c * p[0] - 6.0).powi(2)
                    + 10.0 * (1.0 - 1.0 / (8.0 * std::f64::consts::PI)) * p[0].cos()
                    + 10.0
            })
            .collect();
        (dom, x, y)
    }

    #[test]
    fn bounds_follow_spec() {
        let x = [0.0, 0.5, 0.25, 0.5, 1.0, 0.9];
        let (lo, hi) = length_scale_bounds(&x, 2).unwrap();
        assert!((lo[0] - 0.05 * 0.25).abs() < 1e-15 && (hi[0] - 5.0).abs() < 1e-15);
        assert!((lo[1] - 1e-5).abs() < 1e-20 && (hi[1] - 5.0 * 0.4).abs() < 1e-14);
        assert!(matches!(
            length_scale_bounds(&[0.5, 0.1, 0.5, 0.2], 2),
            Err(KrigingError::DegenerateDimension { dim: 0 })
        ));
    }

    /// The floor raises a lower bound below `floor · m^(−1/d)` to it, keeps one above, and
    /// never passes the upper bound; 0 is the paper's bounds.
    #[test]
    fn floored_bounds_raise_the_lower_bounds_only() {
        // 4 points in 2 inputs: the resolution m^(−1/2) = 0.5.
        let x = [0.0, 0.0, 0.02, 1.0, 0.9, 0.3, 1.0, 0.4];
        let (lo, hi) = length_scale_bounds(&x, 2).unwrap();
        assert_eq!(
            floored_length_scale_bounds(&x, 2, 0.0).unwrap(),
            (lo.clone(), hi.clone())
        );
        let (flo, fhi) = floored_length_scale_bounds(&x, 2, 0.3).unwrap();
        assert_eq!(fhi, hi);
        // Spec lower bounds 0.05 · 0.02 and 0.05 · 0.1: both below 0.3 · 0.5.
        assert!((lo[0] - 0.001).abs() < 1e-15 && (lo[1] - 0.005).abs() < 1e-15);
        assert_eq!(flo, vec![0.15, 0.15]);
        // A floor below a spec bound keeps it: 0.004 · 0.5 = 0.002 raises the first only.
        let (klo, _) = floored_length_scale_bounds(&x, 2, 0.004).unwrap();
        assert_eq!(klo[0], 0.002);
        assert_eq!(klo[1], lo[1]);
        // A floor above an upper bound stops at it (one input spans 0.02 only).
        let narrow = [0.5, 0.0, 0.52, 1.0];
        let (_, h) = length_scale_bounds(&narrow, 2).unwrap();
        let (l, _) = floored_length_scale_bounds(&narrow, 2, 1.0).unwrap();
        assert_eq!(l[0], h[0]);
        assert!(l[0] < 1.0 * 2f64.powf(-0.5));
    }

    /// A fit under the floor keeps every length scale inside the floored bounds — full fits
    /// with and without a warm start below them, and the local refinement — on data whose
    /// unfloored fit goes below the floor (so that the check can fail).
    #[test]
    fn floored_fit_respects_its_bounds() {
        let dom = Domain::unit(2).unwrap();
        let design = crate::tplhd::tplhd(20, &[0.0, 0.0], &[1.0, 1.0]).unwrap();
        let x: Vec<f64> = design.iter().flatten().copied().collect();
        let y: Vec<f64> = design
            .iter()
            .map(|p| (25.0 * p[0]).sin() + (20.0 * p[1]).cos())
            .collect();
        let floor = 0.9;
        let xn = normalised_samples(&dom, &x, &y).unwrap();
        let (lo, hi) = floored_length_scale_bounds(&xn, 2, floor).unwrap();
        let plain = KrigingConfig::default().validate().unwrap();
        let (free, _) = Kriging::fit(&dom, &x, &y, &plain, None).unwrap();
        assert!(
            free.hyperparameters()
                .length_scales()
                .iter()
                .zip(&lo)
                .any(|(l, b)| l < b),
            "the unfloored fit {:?} is already above the floor {lo:?}",
            free.hyperparameters().length_scales()
        );
        let cfg = KrigingConfig {
            length_scale_floor: floor,
            ..KrigingConfig::default()
        }
        .validate()
        .unwrap();
        let inside = |m: &Kriging| {
            for (k, l) in m.hyperparameters().length_scales().iter().enumerate() {
                assert!(
                    *l >= lo[k] * (1.0 - 1e-12) && *l <= hi[k] * (1.0 + 1e-12),
                    "{k}: {l} outside [{}, {}]",
                    lo[k],
                    hi[k]
                );
            }
        };
        let warm = Hyperparameters::new(vec![1e-3, 1e-3]).unwrap();
        for w in [None, Some(&warm)] {
            inside(&Kriging::fit(&dom, &x, &y, &cfg, w).unwrap().0);
        }
        // The local refinement from the unfloored (too short) length scales.
        let mut m = free.clone();
        m.refit(RefitAction::Local, &cfg).unwrap();
        inside(&m);
    }

    #[test]
    fn fit_is_deterministic_and_refines_swarm() {
        let (dom, x, y) = branin_data(20);
        let cfg = KrigingConfig::default().validate().unwrap();
        let (m1, r1) = Kriging::fit(&dom, &x, &y, &cfg, None).unwrap();
        let (m2, r2) = Kriging::fit(&dom, &x, &y, &cfg, None).unwrap();
        assert_eq!(m1.hyperparameters(), m2.hyperparameters());
        assert_eq!(r1, r2);
        assert!(r1.likelihood.objective <= r1.swarm_objective);
        // Snapshot of the work done, so a change in the search shows up in review.
        assert!(r1.evaluations < 400, "evaluations {}", r1.evaluations);
    }

    /// Regression kriging recovers the noise: a smooth function plus independent noise of
    /// standard deviation 0.1, 80 points. The fitted nugget times the process variance is
    /// the noise variance 0.01 within a factor 2 (the estimate of a variance from 80 residuals
    /// with 4 hyperparameters fitted has a relative spread of about √(2/76) ≈ 16 %), and the
    /// smoothed mean is closer to the noise-free function than the interpolating model.
    #[test]
    fn estimated_nugget_recovers_the_noise_variance() {
        use rand::Rng;
        let dom = Domain::unit(2).unwrap();
        let design = crate::tplhd::tplhd(80, &[0.0, 0.0], &[1.0, 1.0]).unwrap();
        let f = |p: &[f64]| (3.0 * p[0]).sin() + p[1] * p[1];
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        // Box–Muller normal noise.
        let mut noise = || {
            let (u1, u2): (f64, f64) = (rng.gen::<f64>().max(1e-300), rng.gen());
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        };
        let x: Vec<f64> = design.iter().flatten().copied().collect();
        let y: Vec<f64> = design.iter().map(|p| f(p) + 0.1 * noise()).collect();
        let est = KrigingConfig {
            nugget: Nugget::estimated(),
            ..KrigingConfig::default()
        }
        .validate()
        .unwrap();
        let (m, _) = Kriging::fit(&dom, &x, &y, &est, None).unwrap();
        let noise_var = m.nugget() * m.process_variance();
        assert!(
            (0.005..0.02).contains(&noise_var),
            "noise variance {noise_var}"
        );
        let (pure, _) = Kriging::fit(
            &dom,
            &x,
            &y,
            &KrigingConfig::default().validate().unwrap(),
            None,
        )
        .unwrap();
        let test = crate::tplhd::tplhd(400, &[0.0, 0.0], &[1.0, 1.0]).unwrap();
        let rmse = |k: &Kriging| {
            (test
                .iter()
                .map(|p| (k.predict(p).unwrap().mean - f(p)).powi(2))
                .sum::<f64>()
                / test.len() as f64)
                .sqrt()
        };
        let (r_est, r_pure) = (rmse(&m), rmse(&pure));
        assert!(r_est < r_pure, "smoothed {r_est} vs interpolating {r_pure}");
        // Refits keep the nugget a hyperparameter: a full refit after adding points.
        let mut m = m;
        m.add_point(&[0.5, 0.5], f(&[0.5, 0.5])).unwrap();
        m.refit(RefitAction::Full, &est).unwrap();
        assert!(m.nugget() > 1e-6, "{}", m.nugget());
    }

    #[test]
    fn warm_local_refit_does_not_worsen() {
        let (dom, x, y) = branin_data(20);
        let cfg = KrigingConfig::default().validate().unwrap();
        let (mut m, _) = Kriging::fit(&dom, &x[..30], &y[..15], &cfg, None).unwrap();
        for i in 15..20 {
            m.add_point(&x[2 * i..2 * i + 2], y[i]).unwrap();
        }
        let before = m.likelihood().objective;
        let rep = m.refit(RefitAction::Local, &cfg).unwrap().unwrap();
        assert!(rep.likelihood.objective <= before + 1e-12 * before.abs());
        assert!(m.refit(RefitAction::Keep, &cfg).unwrap().is_none());
        let full = m.refit(RefitAction::Full, &cfg).unwrap().unwrap();
        assert!(
            full.likelihood.objective
                <= rep.likelihood.objective + 1e-9 * rep.likelihood.objective.abs()
        );
    }
}
