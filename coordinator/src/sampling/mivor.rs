//! MiVor (Fuhg & Fau, arXiv 1907.01490): Monte Carlo Voronoi sampling of the boundary between
//! the classes `y ≥ 0` (class 1) and `y < 0` (class 2), with ε-greedy MIPT exploration and the
//! crowding rule of docs/methods.md §6; and the **guided MiVor**, the project's default classification
//! sampler, which keeps MiVor's allocation (the largest class-1 Voronoi cell, ε-greedy MIPT
//! exploration) but lets the kriging posterior place the point where MiVor is blind:
//! - while no class-1 sample exists, the straddle maximiser (Bryan et al. 2005) instead of
//!   MIPT: it samples where the mean is near 0 with a large variance, which finds a thin
//!   chaotic band a space-filling search misses (P2);
//! - inside the chosen cell, the Monte Carlo point of largest expected feasibility (EFF,
//!   Bichon et al. 2008) instead of the point nearest to the class-2 neighbour: the kriging's
//!   estimate of the boundary rather than the Voronoi face;
//! - a crowded point is replaced by the global EFF maximiser instead of MIPT — or, in
//!   `mivor-guided-u` (issue 27, [`MiVor::crowded_by`]) and `mivor-guided-uv`, by the
//!   global U maximiser;
//! - in `mivor-guided-uv` (the default since issue 27, [`MiVor::variance_by`]), in two or
//!   more inputs, the variance step (a class-1 cell with no class-2 sample among its `2d`
//!   nearest) is the global U maximiser too, instead of the cell's largest-variance point.
//!
//! docs/classification-sampling.md gives the measurements behind each choice.

use rand::Rng;

use super::neighbours::{by_distance, dist2, CellGrid};
use super::{
    contour_criterion, mipt_point, random_lhs_unit, ContourRule, CrowdingFallback, MiVorSettings,
    SamplingError,
};
use crate::kriging::{Kriging, PredictionBuffers};

/// How a MiVor step chose its point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MiVorMove {
    /// Exploration by MIPT (no class-1 sample yet, or `r < ε`); `ε` was decreased.
    Explore,
    /// The point of the largest class-1 cell nearest to a class-2 neighbour.
    Boundary,
    /// No class-2 sample among the `2d` nearest: the point of the cell with the largest
    /// kriging variance.
    Variance,
    /// The exploitation point was crowded (or too close to a sample): MIPT instead.
    Crowded,
    /// Guided MiVor only: a global contour step (straddle while no class-1 sample exists,
    /// EFF — U in `mivor-guided-u` and `mivor-guided-uv` — in place of a crowded point, and
    /// in `mivor-guided-uv` U in place of the variance step).
    Guided,
}

/// Counts of [`MiVorMove`]s since the sampler was built.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MiVorStats {
    /// [`MiVorMove::Explore`] steps.
    pub explore: usize,
    /// [`MiVorMove::Boundary`] steps.
    pub boundary: usize,
    /// [`MiVorMove::Variance`] steps.
    pub variance: usize,
    /// [`MiVorMove::Crowded`] steps.
    pub crowded: usize,
    /// [`MiVorMove::Guided`] steps.
    pub guided: usize,
    /// Of the [`MiVorMove::Guided`] steps, those taken in place of a variance step
    /// (`mivor-guided-uv` in two or more inputs).
    pub guided_variance: usize,
}

/// A guided MiVor's global contour step: the maximiser of the rule on the current model
/// (normalised coordinates).
pub(crate) type Guide<'a, R> =
    dyn FnMut(ContourRule, &mut R) -> Result<Vec<f64>, SamplingError> + 'a;

/// MiVor's state: the current exploration rate.
#[derive(Debug, Clone)]
pub(crate) struct MiVor {
    eps: f64,
    settings: MiVorSettings,
    /// The rule a guided MiVor asks its guide for in place of a crowded point.
    crowded_rule: ContourRule,
    /// The rule a guided MiVor asks its guide for in place of the variance step, if any.
    variance_rule: Option<ContourRule>,
    pub(crate) stats: MiVorStats,
}

impl MiVor {
    pub(crate) fn new(settings: MiVorSettings) -> Self {
        Self {
            eps: settings.exploration_rate,
            settings,
            crowded_rule: ContourRule::Eff,
            variance_rule: None,
            stats: MiVorStats::default(),
        }
    }

    /// The same with a guided step of `rule` (instead of EFF) in place of a crowded point:
    /// `mivor-guided-u` takes U.
    pub(crate) fn crowded_by(self, rule: ContourRule) -> Self {
        Self {
            crowded_rule: rule,
            ..self
        }
    }

    /// The same with a guided step of `rule` in place of the variance step (the chosen
    /// class-1 cell has no class-2 sample among its `2d` nearest): `mivor-guided-uv` takes U
    /// in two or more inputs. Without a guide the variance step stays.
    pub(crate) fn variance_by(self, rule: ContourRule) -> Self {
        Self {
            variance_rule: Some(rule),
            ..self
        }
    }

    /// Current exploration rate `ε`.
    pub(crate) fn exploration_rate(&self) -> f64 {
        self.eps
    }

    fn mipt<R: Rng + ?Sized>(&self, model: &Kriging, rng: &mut R) -> Vec<f64> {
        let (d, m) = (model.dim(), model.n_points());
        let n = self.settings.mc_points_per_sample * d * m;
        mipt_point(
            model.normalised_samples(),
            d,
            n,
            self.settings.mipt_alpha,
            rng,
        )
    }

    /// One MiVor step on `model` (whose values give the sample classes); the point is in
    /// normalised coordinates. With a `guide` the step is the guided MiVor's (module docs).
    pub(crate) fn pick<R: Rng + ?Sized>(
        &mut self,
        model: &Kriging,
        min_separation: f64,
        rng: &mut R,
        mut guide: Option<&mut Guide<'_, R>>,
    ) -> Result<(Vec<f64>, MiVorMove), SamplingError> {
        let (d, m) = (model.dim(), model.n_points());
        let xs = model.normalised_samples();
        let ys = model.values();
        let r: f64 = rng.gen();
        let none_yet = !ys.iter().any(|&y| y >= 0.0);
        if let (true, Some(g)) = (none_yet, guide.as_deref_mut()) {
            if r < self.eps {
                self.eps /= self.settings.decrease_factor;
            }
            self.stats.guided += 1;
            return Ok((g(ContourRule::Straddle, rng)?, MiVorMove::Guided));
        }
        if none_yet || r < self.eps {
            self.eps /= self.settings.decrease_factor;
            self.stats.explore += 1;
            return Ok((self.mipt(model, rng), MiVorMove::Explore));
        }
        let n_mc = self.settings.mc_points_per_sample * d * m;
        let mc = random_lhs_unit(n_mc, d, rng);
        let tree = CellGrid::new(xs, d);
        let owner: Vec<usize> = mc.chunks_exact(d).map(|p| tree.nearest(p).0).collect();
        let mut count = vec![0usize; m];
        for &o in &owner {
            count[o] += 1;
        }
        let mut istar = None;
        for i in (0..m).filter(|&i| ys[i] >= 0.0) {
            if istar.is_none_or(|b: usize| count[i] > count[b]) {
                istar = Some(i);
            }
        }
        let Some(istar) = istar.filter(|&i| count[i] > 0) else {
            self.stats.crowded += 1;
            return Ok((self.mipt(model, rng), MiVorMove::Crowded));
        };
        let cell: Vec<usize> = (0..n_mc).filter(|&j| owner[j] == istar).collect();
        let xi = &xs[istar * d..(istar + 1) * d];
        let neighbour = by_distance(xs, d, xi)
            .into_iter()
            .filter(|&j| j != istar)
            .take(2 * d)
            .find(|&j| ys[j] < 0.0);
        let (point, mv) = match neighbour {
            Some(_) if guide.is_some() => (
                best_in_cell(model, &mc, &cell, |mean, var| {
                    contour_criterion(ContourRule::Eff, mean, var)
                })?,
                MiVorMove::Boundary,
            ),
            Some(j) => {
                let xj = &xs[j * d..(j + 1) * d];
                let best = cell
                    .iter()
                    .copied()
                    .min_by(|&a, &b| {
                        dist2(&mc[a * d..(a + 1) * d], xj)
                            .total_cmp(&dist2(&mc[b * d..(b + 1) * d], xj))
                    })
                    .unwrap_or(cell[0]);
                (mc[best * d..(best + 1) * d].to_vec(), MiVorMove::Boundary)
            }
            None => {
                if let (Some(rule), Some(g)) = (self.variance_rule, guide.as_deref_mut()) {
                    self.stats.guided += 1;
                    self.stats.guided_variance += 1;
                    return Ok((g(rule, rng)?, MiVorMove::Guided));
                }
                (
                    best_in_cell(model, &mc, &cell, |_, var| var)?,
                    MiVorMove::Variance,
                )
            }
        };
        if self.crowded(xs, d, &point, min_separation) {
            if let Some(g) = guide {
                self.stats.guided += 1;
                return Ok((g(self.crowded_rule, rng)?, MiVorMove::Guided));
            }
            self.stats.crowded += 1;
            if let CrowdingFallback::CellVariance { probability } = self.settings.crowding_fallback
            {
                if rng.gen::<f64>() < probability {
                    let p = best_in_cell(model, &mc, &cell, |_, var| var)?;
                    if !self.crowded(xs, d, &p, min_separation) {
                        return Ok((p, MiVorMove::Crowded));
                    }
                }
            }
            return Ok((self.mipt(model, rng), MiVorMove::Crowded));
        }
        match mv {
            MiVorMove::Boundary => self.stats.boundary += 1,
            _ => self.stats.variance += 1,
        }
        Ok((point, mv))
    }

    /// The crowding rule: more than one sample within `crowding_fraction · S` of `p`, with
    /// `S = ½ max_i min_{j≠i} ‖x_i − x_j‖`; also any sample within `min_separation`.
    fn crowded(&self, xs: &[f64], d: usize, p: &[f64], min_separation: f64) -> bool {
        let m = xs.len() / d;
        let mut s_max: f64 = 0.0;
        for i in 0..m {
            let xi = &xs[i * d..(i + 1) * d];
            let nearest = (0..m)
                .filter(|&j| j != i)
                .map(|j| dist2(xi, &xs[j * d..(j + 1) * d]))
                .fold(f64::INFINITY, f64::min);
            if nearest.is_finite() {
                s_max = s_max.max(nearest);
            }
        }
        let radius = self.settings.crowding_fraction * 0.5 * s_max.sqrt();
        let near: Vec<f64> = xs.chunks_exact(d).map(|x| dist2(x, p)).collect();
        let within = near.iter().filter(|&&s| s <= radius * radius).count();
        within > 1 || near.iter().any(|&s| s < min_separation * min_separation)
    }
}

/// The Monte Carlo point of `cell` (indices into the row-major normalised `mc`) with the
/// largest `score(mean, variance)` of the kriging there (the first on ties).
fn best_in_cell(
    model: &Kriging,
    mc: &[f64],
    cell: &[usize],
    score: impl Fn(f64, f64) -> f64,
) -> Result<Vec<f64>, SamplingError> {
    let d = model.dim();
    let dom = model.domain();
    let flat: Vec<f64> = cell
        .iter()
        .flat_map(|&j| dom.denormalise(&mc[j * d..(j + 1) * d]))
        .collect();
    let (mut mean, mut var) = (vec![0.0; cell.len()], vec![0.0; cell.len()]);
    model.predict_batch(&flat, &mut mean, &mut var, &mut PredictionBuffers::new())?;
    let s: Vec<f64> = mean.iter().zip(&var).map(|(&m, &v)| score(m, v)).collect();
    let best = (0..cell.len())
        .max_by(|&a, &b| s[a].total_cmp(&s[b]).then(b.cmp(&a)))
        .unwrap_or(0);
    let j = cell[best];
    Ok(mc[j * d..(j + 1) * d].to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kriging::{Domain, Hyperparameters, Kernel, Nugget};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn disc_model() -> Kriging {
        let dom = Domain::unit(2).unwrap();
        let design = crate::tplhd::tplhd(20, &[0.0, 0.0], &[1.0, 1.0]).unwrap();
        let f = |p: &[f64]| 0.15 - ((p[0] - 0.5).powi(2) + (p[1] - 0.45).powi(2)).sqrt();
        let y: Vec<f64> = design.iter().map(|p| f(p)).collect();
        let x: Vec<f64> = design.iter().flatten().copied().collect();
        let h = Hyperparameters::new(vec![0.3, 0.3]).unwrap();
        Kriging::with_hyperparameters(&dom, &x, &y, Kernel::Matern32, &h, Nugget::default())
            .unwrap()
    }

    #[test]
    fn exploits_toward_the_other_class_and_decays_epsilon() {
        let model = disc_model();
        let mut mv = MiVor::new(MiVorSettings {
            exploration_rate: 0.0,
            ..MiVorSettings::default()
        });
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let (p, how) = mv.pick(&model, 1e-3, &mut rng, None).unwrap();
        assert!(
            matches!(how, MiVorMove::Boundary | MiVorMove::Crowded),
            "{how:?}"
        );
        assert!(p.iter().all(|v| (0.0..=1.0).contains(v)));
        let mut always = MiVor::new(MiVorSettings {
            exploration_rate: 1.0,
            ..MiVorSettings::default()
        });
        let (_, how) = always.pick(&model, 1e-3, &mut rng, None).unwrap();
        assert_eq!(how, MiVorMove::Explore);
        approx::assert_relative_eq!(always.exploration_rate(), 1.0 / 1.1);
    }

    /// The guided MiVor calls its guide with straddle while no class-1 sample exists and with
    /// EFF for a crowded point; its in-cell point maximises EFF over the cell's Monte Carlo
    /// points, where the kriging mean is near 0 (the disc's rim), not at the Voronoi face.
    #[test]
    fn guided_steps_use_the_posterior() {
        let calls = std::cell::RefCell::new(Vec::new());
        let mut guide = |rule: ContourRule, _: &mut ChaCha8Rng| {
            calls.borrow_mut().push(rule);
            Ok(vec![0.5, 0.5])
        };
        // No class-1 sample: every value negative.
        let dom = Domain::unit(2).unwrap();
        let design = crate::tplhd::tplhd(12, &[0.0, 0.0], &[1.0, 1.0]).unwrap();
        let x: Vec<f64> = design.iter().flatten().copied().collect();
        let y: Vec<f64> = design.iter().map(|p| -1.0 - p[0]).collect();
        let h = Hyperparameters::new(vec![0.3, 0.3]).unwrap();
        let negative =
            Kriging::with_hyperparameters(&dom, &x, &y, Kernel::Matern32, &h, Nugget::default())
                .unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut mv = MiVor::new(MiVorSettings::default());
        let (p, how) = mv
            .pick(&negative, 1e-3, &mut rng, Some(&mut guide))
            .unwrap();
        assert_eq!((p, how), (vec![0.5, 0.5], MiVorMove::Guided));
        assert_eq!(*calls.borrow(), [ContourRule::Straddle]);
        assert_eq!(mv.stats.guided, 1);
        assert_eq!(mv.stats.explore, 0);
        // Both classes, no exploration: boundary steps land near the rim |x - c| = 0.15
        // (EFF's peak where the mean crosses 0), or the guide takes a crowded step with EFF.
        let model = disc_model();
        let mut mv = MiVor::new(MiVorSettings {
            exploration_rate: 0.0,
            ..MiVorSettings::default()
        });
        calls.borrow_mut().clear();
        for _ in 0..10 {
            let (p, how) = mv.pick(&model, 1e-3, &mut rng, Some(&mut guide)).unwrap();
            match how {
                MiVorMove::Boundary => {
                    let r = ((p[0] - 0.5).powi(2) + (p[1] - 0.45).powi(2)).sqrt();
                    assert!((r - 0.15).abs() < 0.08, "{p:?} r = {r}");
                }
                MiVorMove::Guided => {
                    assert_eq!(calls.borrow().last(), Some(&ContourRule::Eff))
                }
                other => panic!("unexpected move {other:?}"),
            }
        }
        assert!(mv.stats.boundary > 0, "{:?}", mv.stats);
        assert_eq!(mv.stats.explore + mv.stats.crowded + mv.stats.variance, 0);
        // `mivor-guided-u`: the same steps, the crowded one asked of the guide as U.
        let mut mu = MiVor::new(MiVorSettings {
            exploration_rate: 0.0,
            ..MiVorSettings::default()
        })
        .crowded_by(ContourRule::U);
        calls.borrow_mut().clear();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for _ in 0..100 {
            if mu.stats.guided > 0 {
                break;
            }
            mu.pick(&model, 0.2, &mut rng, Some(&mut guide)).unwrap();
        }
        assert_eq!(mu.stats.guided, 1, "{:?}", mu.stats);
        assert_eq!(*calls.borrow(), [ContourRule::U]);
    }

    /// `variance_by`: where the chosen class-1 cell has no class-2 sample among its `2d`
    /// nearest, the plain guided MiVor takes the cell's largest-variance point and a MiVor
    /// with `variance_by(U)` asks its guide for U instead (its crowded steps keep their own
    /// rule, EFF here, so that the two can be told apart); steps with a class-2 neighbour stay
    /// in-cell boundary steps.
    #[test]
    fn the_variance_step_goes_to_the_guide() {
        // Class 1 except the two samples nearest to the corner (0, 0): some class-1 cells
        // have a class-2 sample among their 4 nearest, most do not.
        let dom = Domain::unit(2).unwrap();
        let design = crate::tplhd::tplhd(20, &[0.0, 0.0], &[1.0, 1.0]).unwrap();
        let mut by_corner: Vec<usize> = (0..design.len()).collect();
        let r = |p: &[f64]| p[0] * p[0] + p[1] * p[1];
        by_corner.sort_by(|&a, &b| r(&design[a]).total_cmp(&r(&design[b])));
        let x: Vec<f64> = design.iter().flatten().copied().collect();
        let y: Vec<f64> = (0..design.len())
            .map(|i| {
                if by_corner[..2].contains(&i) {
                    -1.0
                } else {
                    1.0 + design[i][0]
                }
            })
            .collect();
        let h = Hyperparameters::new(vec![0.3, 0.3]).unwrap();
        let model =
            Kriging::with_hyperparameters(&dom, &x, &y, Kernel::Matern32, &h, Nugget::default())
                .unwrap();
        let calls = std::cell::RefCell::new(Vec::new());
        let mut guide = |rule: ContourRule, _: &mut ChaCha8Rng| {
            calls.borrow_mut().push(rule);
            Ok(vec![0.5, 0.5])
        };
        let settings = MiVorSettings {
            exploration_rate: 0.0,
            ..MiVorSettings::default()
        };
        let run = |model: &Kriging, mv: &mut MiVor, guide: &mut Guide<'_, ChaCha8Rng>| {
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            (0..40)
                .map(|_| mv.pick(model, 1e-3, &mut rng, Some(&mut *guide)).unwrap())
                .collect::<Vec<_>>()
        };
        let mut plain = MiVor::new(settings);
        run(&model, &mut plain, &mut guide);
        assert!(plain.stats.variance > 0, "{:?}", plain.stats);
        let plain_calls = calls.borrow().len();
        assert!(calls.borrow().iter().all(|&r| r == ContourRule::Eff));
        let mut uv = MiVor::new(settings).variance_by(ContourRule::U);
        calls.borrow_mut().clear();
        let picks = run(&model, &mut uv, &mut guide);
        // The guide ignores the random stream, so both runs draw the same cells: every
        // variance step of the plain run is a guided U step here, the rest alike.
        assert_eq!(uv.stats.variance, 0, "{:?}", uv.stats);
        assert_eq!(uv.stats.guided_variance, plain.stats.variance);
        assert_eq!(uv.stats.guided, plain.stats.guided + plain.stats.variance);
        assert_eq!(uv.stats.boundary, plain.stats.boundary);
        let count = |rule| calls.borrow().iter().filter(|&&r| r == rule).count();
        assert_eq!(count(ContourRule::U), plain.stats.variance);
        assert_eq!(count(ContourRule::Eff), plain_calls);
        assert!(picks.contains(&(vec![0.5, 0.5], MiVorMove::Guided)));
        // Where the chosen cells have class-2 neighbours (the disc's rim) nothing changes:
        // the same boundary steps, point for point.
        let disc = disc_model();
        let mut plain = MiVor::new(settings);
        let mut uv = MiVor::new(settings).variance_by(ContourRule::U);
        let a = run(&disc, &mut plain, &mut guide);
        let b = run(&disc, &mut uv, &mut guide);
        assert!(plain.stats.boundary > 0, "{:?}", plain.stats);
        assert_eq!(a, b);
        assert_eq!(plain.stats, uv.stats);
        // Without a guide the variance step stays.
        let mut unguided = MiVor::new(settings).variance_by(ContourRule::U);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..40 {
            unguided.pick(&model, 1e-3, &mut rng, None).unwrap();
        }
        assert!(unguided.stats.variance > 0, "{:?}", unguided.stats);
        assert_eq!(unguided.stats.guided, 0);
    }
}
