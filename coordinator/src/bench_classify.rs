//! The classification benchmark (`coordinator bench-classify`): every classification sampler
//! on the LLE problems and on analytic maps, many seeds, scored against the reference set
//! along the way, with the wall time of each study.
//!
//! The simulator of an LLE problem is its reference set: a sample takes the LLE of the
//! nearest reference point (normalised coordinates). That makes a study cost what the
//! sampler costs, so hundreds of studies run in minutes, and every sampler meets exactly the
//! same map; the real-simulation studies of `coordinator run` and `coordinator paper` differ
//! only by the reference's spacing. Analytic maps are evaluated exactly and scored on a
//! 10 000-point TPLHD. Seeds and initial designs (TPLHD) are identical across samplers.
//!
//! Besides `a_p`, each scored step records the **estimated misclassified share** of the
//! domain ([`misclassified_share`], which every classification study reports too), the
//! quantity behind the stopping rule `--stop-at`.

use crate::kriging::{Domain, Kernel, PredictionBuffers};
use crate::metrics::class_accuracy;
use crate::problem::Crowding;
pub use crate::sampling::{misclassified_share, share_of, share_points, SHARE_POINTS_PER_DIM};
use crate::sampling::{
    testfns::TestFunction, AdaptiveSampler, KdTree, MiVorStats, Sampler, SamplerKind, SamplingError,
};
use crate::study::sampler_config;
use std::time::Instant;

/// Where a benchmark problem's values come from.
#[derive(Debug, Clone)]
pub enum Simulator {
    /// The nearest point of the reference set.
    Nearest,
    /// An analytic function.
    Function(fn(&[f64]) -> f64),
}

/// One benchmark problem.
#[derive(Debug, Clone)]
pub struct BenchProblem {
    /// Name (P1…P5 or the analytic map's).
    pub name: String,
    /// Lower corner.
    pub lower: Vec<f64>,
    /// Upper corner.
    pub upper: Vec<f64>,
    /// Initial TPLHD size.
    pub initial: usize,
    /// Total samples.
    pub budget: usize,
    /// Reference points (original coordinates).
    pub reference_x: Vec<Vec<f64>>,
    /// Reference values.
    pub reference_y: Vec<f64>,
    /// The simulator.
    pub simulator: Simulator,
}

impl BenchProblem {
    /// An analytic map with its 10 000-point TPLHD reference.
    pub fn analytic(f: &TestFunction, initial: usize, budget: usize) -> Result<Self, String> {
        let (x, y) = f.reference(10_000).map_err(|e| e.to_string())?;
        Ok(Self {
            name: f.name.to_owned(),
            lower: f.lower.to_vec(),
            upper: f.upper.to_vec(),
            initial,
            budget,
            reference_x: x,
            reference_y: y,
            simulator: Simulator::Function(f.f),
        })
    }
}

/// A sampler of the benchmark.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchSampler {
    /// Row name.
    pub name: &'static str,
    /// Kind.
    pub kind: SamplerKind,
    /// MiVor's crowding rule.
    pub crowding: Crowding,
    /// The kriging correlation function.
    pub kernel: Kernel,
    /// The kriging length-scale floor factor
    /// ([`crate::kriging::KrigingConfig::length_scale_floor`]); `None`: the studies' default
    /// for the problem's dimension ([`crate::problem::default_length_scale_floor`]).
    pub floor: Option<f64>,
}

/// A row of [`SAMPLERS`]: the kernel and floor are the command line's (set by
/// `bench-classify`).
const fn row(name: &'static str, kind: SamplerKind, crowding: Crowding) -> BenchSampler {
    BenchSampler {
        name,
        kind,
        crowding,
        kernel: Kernel::Matern32,
        floor: None,
    }
}

/// The samplers of the benchmark, by their row names.
pub const SAMPLERS: [BenchSampler; 11] = [
    row(
        "mivor-guided-uv",
        SamplerKind::GuidedMiVorUv,
        Crowding::Authors,
    ),
    row(
        "mivor-guided-u",
        SamplerKind::GuidedMiVorU,
        Crowding::Authors,
    ),
    row("mivor-guided", SamplerKind::GuidedMiVor, Crowding::Authors),
    row("mivor", SamplerKind::MiVor, Crowding::Authors),
    row("mivor-spec", SamplerKind::MiVor, Crowding::Spec),
    row("u", SamplerKind::U, Crowding::Authors),
    row("eff", SamplerKind::Eff, Crowding::Authors),
    row("straddle", SamplerKind::Straddle, Crowding::Authors),
    row("sur", SamplerKind::Sur, Crowding::Authors),
    row("sur-balanced", SamplerKind::SurBalanced, Crowding::Authors),
    row("lhs", SamplerKind::RandomLhs, Crowding::Authors),
];

/// The scores of one study at one sample count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scored {
    /// Samples.
    pub n: usize,
    /// `a_p(≥ 0)` (fraction; NaN without positive reference points).
    pub positive: f64,
    /// `a_p(< 0)`.
    pub negative: f64,
    /// Estimated misclassified share.
    pub share: f64,
    /// The same with the posterior standard deviations scaled by the leave-one-out
    /// variance calibration `√κ²` ([`crate::kriging::Kriging::loo_variance_ratio`]).
    pub loo_scaled_share: f64,
    /// The same with the sign calibration `κ` ([`crate::sampling::sign_calibration`]).
    pub calibrated_share: f64,
    /// The cross-validated share: the Voronoi volume of the samples whose leave-one-out
    /// sign is wrong ([`crate::sampling::cross_validated_share`]).
    pub cv_share: f64,
    /// The true misclassified share: the fraction of reference points whose sign the kriging
    /// mean gets wrong.
    pub true_share: f64,
    /// Whether both classes were sampled by then (the stopping rule needs it: a model that
    /// has seen one class is confidently wrong about the other).
    pub both_classes: bool,
}

impl Scored {
    /// The geometric mean of the sign-calibrated and the cross-validated shares: the first
    /// (a variance scaled until the leave-one-out signs agree) cannot see a sign change the
    /// model does not resolve, the second (errors made with one sample fewer) counts such a
    /// change with its sample's whole cell. Formed on the benchmark's seeds 1–20, where the
    /// first fell below the true share and the second above it, and checked on seeds 21–40,
    /// where it held less well (BENCHMARKS.md, issue 27): a measurement, not `--stop-at`'s
    /// estimate.
    pub fn combined_share(&self) -> f64 {
        (self.calibrated_share * self.cv_share).sqrt()
    }
}

/// One study of the benchmark.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchRun {
    /// Problem name.
    pub problem: String,
    /// Sampler row name.
    pub sampler: &'static str,
    /// Seed.
    pub seed: u64,
    /// Scores at the scored sample counts, increasing.
    pub curve: Vec<Scored>,
    /// The kriging length scales (normalised coordinates) at each scored count of `curve`.
    pub length_scales: Vec<Vec<f64>>,
    /// Wall time of the study (s), scoring excluded.
    pub seconds: f64,
    /// MiVor's move counts (explore, boundary, variance, crowded); `None` for the others.
    pub moves: Option<MiVorStats>,
    /// Median distance (normalised coordinates) of the adaptive samples to the reference
    /// class boundary: from a sample to the nearest reference point of the other class than
    /// the reference point nearest to it.
    pub boundary_distance: f64,
}

/// `x` in the normalised coordinates of `dom`.
fn normalised(dom: &Domain, x: &[f64]) -> Vec<f64> {
    let mut u = vec![0.0; x.len()];
    dom.normalise_into(x, &mut u);
    u
}

/// Reference points in normalised coordinates (row-major), for the nearest-point simulator.
fn normalised_reference(p: &BenchProblem, dom: &Domain) -> Vec<f64> {
    p.reference_x
        .iter()
        .flat_map(|x| normalised(dom, x))
        .collect()
}

/// Runs one study: sampler `s` with `seed` on `p`, one point per step (the paper's
/// procedure), scored every `every` samples and at the budget; `share_x` are the Monte
/// Carlo points of the share estimate.
pub fn run_one(
    p: &BenchProblem,
    s: BenchSampler,
    seed: u64,
    every: usize,
    share_x: &[f64],
) -> Result<BenchRun, SamplingError> {
    let d = p.lower.len();
    let dom = Domain::new(&p.lower, &p.upper)?;
    let npts = match p.simulator {
        Simulator::Nearest => normalised_reference(p, &dom),
        Simulator::Function(_) => Vec::new(),
    };
    let tree = KdTree::new(&npts, d);
    let eval = |x: &[f64]| match p.simulator {
        Simulator::Function(f) => f(x),
        Simulator::Nearest => p.reference_y[tree.nearest(&normalised(&dom, x)).0],
    };
    let mut cfg = sampler_config(
        s.kind, &p.lower, &p.upper, p.budget, p.initial, seed, s.crowding,
    );
    cfg.kriging.kernel = s.kernel;
    cfg.kriging.length_scale_floor = s
        .floor
        .unwrap_or_else(|| crate::problem::default_length_scale_floor(s.kind, d));
    let valid = cfg.validate()?;
    let mut adaptive = match s.kind {
        SamplerKind::Tplhd | SamplerKind::RandomLhs => None,
        _ => Some(AdaptiveSampler::new(&valid)?),
    };
    let mut one_shot = match adaptive {
        None => Some(valid.build()?),
        Some(_) => None,
    };
    let sampler: &mut dyn Sampler = match (&mut adaptive, &mut one_shot) {
        (Some(a), _) => a,
        (None, Some(o)) => o.as_mut(),
        (None, None) => return Err(SamplingError::WrongKind { kind: s.kind }),
    };
    let flat_ref: Vec<f64> = p.reference_x.iter().flatten().copied().collect();
    let mut curve = Vec::new();
    let mut length_scales = Vec::new();
    let mut seconds = 0.0;
    let mut pred = vec![0.0; p.reference_y.len()];
    let mut var = vec![0.0; p.reference_y.len()];
    let mut buf = PredictionBuffers::new();
    let n_share = share_x.len() / d;
    let (mut share_mean, mut share_var) = (vec![0.0; n_share], vec![0.0; n_share]);
    while sampler.samples().len() < p.budget {
        let t = Instant::now();
        let next = sampler.propose(1, &[])?;
        let Some(x) = next.into_iter().next() else {
            break;
        };
        sampler.observe(&x, eval(&x))?;
        seconds += t.elapsed().as_secs_f64();
        let n = sampler.samples().len();
        let due = n == p.budget || (n >= p.initial && (n - p.initial).is_multiple_of(every));
        if !due {
            continue;
        }
        let Some(model) = sampler.surrogate().model() else {
            continue;
        };
        model.predict_batch(&flat_ref, &mut pred, &mut var, &mut buf)?;
        let acc =
            class_accuracy(&p.reference_y, &pred).map_err(|_| SamplingError::NoSurrogate {
                observed: n,
                needed: p.initial,
            })?;
        length_scales.push(model.hyperparameters().length_scales().to_vec());
        // One prediction at the share points serves the three variance-based estimates.
        model.predict_batch(share_x, &mut share_mean, &mut share_var, &mut buf)?;
        let share_at = |scale: f64| share_of(&share_mean, &share_var, scale);
        curve.push(Scored {
            n,
            positive: acc.positive.unwrap_or(f64::NAN),
            negative: acc.negative.unwrap_or(f64::NAN),
            share: share_at(1.0),
            loo_scaled_share: share_at(model.loo_variance_ratio().sqrt()),
            calibrated_share: share_at(crate::sampling::sign_calibration_by_volume(model, share_x)),
            cv_share: crate::sampling::cross_validated_share(model, share_x),
            true_share: p
                .reference_y
                .iter()
                .zip(&pred)
                .filter(|(y, m)| (**y >= 0.0) != (**m >= 0.0))
                .count() as f64
                / p.reference_y.len().max(1) as f64,
            both_classes: sampler.values().iter().any(|&v| v >= 0.0)
                && sampler.values().iter().any(|&v| v < 0.0),
        });
    }
    let boundary_distance = boundary_distance(
        p,
        &dom,
        &sampler.samples()[p.initial.min(sampler.samples().len())..],
    );
    let moves = adaptive.as_ref().and_then(|a| a.mivor_state()).map(|m| m.1);
    Ok(BenchRun {
        problem: p.name.clone(),
        sampler: s.name,
        seed,
        curve,
        length_scales,
        seconds,
        moves,
        boundary_distance,
    })
}

/// Median distance of `samples` to the reference class boundary (see
/// [`BenchRun::boundary_distance`]); NaN without samples or with one class only.
fn boundary_distance(p: &BenchProblem, dom: &Domain, samples: &[Vec<f64>]) -> f64 {
    let d = p.lower.len();
    let all = normalised_reference(p, dom);
    let class: Vec<bool> = p.reference_y.iter().map(|&y| y >= 0.0).collect();
    let split = |c: bool| -> Vec<f64> {
        all.chunks_exact(d)
            .zip(&class)
            .filter(|(_, &k)| k == c)
            .flat_map(|(x, _)| x.to_vec())
            .collect()
    };
    let (pos, neg) = (split(true), split(false));
    if pos.is_empty() || neg.is_empty() || samples.is_empty() {
        return f64::NAN;
    }
    let (tall, tpos, tneg) = (
        KdTree::new(&all, d),
        KdTree::new(&pos, d),
        KdTree::new(&neg, d),
    );
    let mut dist: Vec<f64> = samples
        .iter()
        .map(|x| {
            let u = normalised(dom, x);
            let own = class[tall.nearest(&u).0];
            let other = if own { &tneg } else { &tpos };
            other.nearest(&u).1.sqrt()
        })
        .collect();
    dist.sort_by(f64::total_cmp);
    dist[dist.len() / 2]
}

/// Mean and (sample) standard deviation of the finite values.
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    let f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if f.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = f.iter().sum::<f64>() / f.len() as f64;
    if f.len() < 2 {
        return (m, 0.0);
    }
    let var = f.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (f.len() - 1) as f64;
    (m, var.sqrt())
}

/// The first scored sample count at which both classes have been sampled and the share
/// estimate `share` (the plain one for the stopping rule of the studies, or a calibrated
/// one) is below `threshold`, with the scores there; the budget's scores if never.
pub fn stop_point_by(
    run: &BenchRun,
    threshold: f64,
    share: impl Fn(&Scored) -> f64,
) -> Option<Scored> {
    run.curve
        .iter()
        .find(|s| s.both_classes && share(s) < threshold)
        .or(run.curve.last())
        .copied()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::normal_cdf;
    use crate::sampling::testfns::{SMALL_BUMP, TANH_FRONT};

    fn by_name(name: &str) -> BenchSampler {
        *SAMPLERS.iter().find(|s| s.name == name).unwrap()
    }

    #[test]
    fn share_estimate_is_the_mean_wrong_sign_probability() {
        let p = BenchProblem::analytic(&TANH_FRONT, 10, 30).unwrap();
        let pts = share_points(&p.lower, &p.upper);
        assert_eq!(pts.len(), 2 * SHARE_POINTS_PER_DIM * 2);
        let r = run_one(&p, by_name("u"), 1, 5, &pts).unwrap();
        for s in &r.curve {
            assert!((0.0..=0.5).contains(&s.share), "{s:?}");
        }
        // Independently, point by point through the single-point prediction.
        let cfg = sampler_config(
            SamplerKind::U,
            &p.lower,
            &p.upper,
            30,
            10,
            1,
            Crowding::Authors,
        );
        let mut sampler = cfg.validate().unwrap().build().unwrap();
        for x in crate::tplhd::tplhd(12, &p.lower, &p.upper).unwrap() {
            let y = TANH_FRONT.eval(&x);
            sampler.observe(&x, y).unwrap();
        }
        let model = sampler.surrogate().model().unwrap();
        let direct: f64 = pts
            .chunks_exact(2)
            .map(|x| {
                let q = model.predict(x).unwrap();
                let sd = q.variance.max(0.0).sqrt();
                if sd > 0.0 {
                    normal_cdf(-q.mean.abs() / sd)
                } else {
                    0.0
                }
            })
            .sum::<f64>()
            / (pts.len() / 2) as f64;
        let batch = misclassified_share(model, &pts).unwrap();
        assert!((direct - batch).abs() < 1e-9, "{direct} vs {batch}");
        assert!(batch > 0.0);
    }

    /// The nearest-reference simulator gives the same study as the exact function up to the
    /// reference's resolution: on the curved front with a 10 000-point reference, the final
    /// scores agree closely.
    #[test]
    fn nearest_simulator_tracks_the_function() {
        let exact = BenchProblem::analytic(&TANH_FRONT, 10, 40).unwrap();
        let mut near = exact.clone();
        near.simulator = Simulator::Nearest;
        let pts = share_points(&exact.lower, &exact.upper);
        let a = run_one(&exact, by_name("u"), 2, 30, &pts).unwrap();
        let b = run_one(&near, by_name("u"), 2, 30, &pts).unwrap();
        let (a, b) = (a.curve.last().unwrap(), b.curve.last().unwrap());
        assert!((a.negative - b.negative).abs() < 0.01, "{a:?} {b:?}");
        assert!((a.positive - b.positive).abs() < 0.01, "{a:?} {b:?}");
    }

    #[test]
    fn contour_rules_trace_the_front_and_mivor_finds_the_small_bump() {
        // The tanh front (both classes in the initial design): U, straddle and both SUR
        // rows trace it to > 97 % of each class with 60 samples.
        let p = BenchProblem::analytic(&TANH_FRONT, 10, 60).unwrap();
        let pts = share_points(&p.lower, &p.upper);
        for s in [
            by_name("u"),
            by_name("straddle"),
            by_name("sur"),
            by_name("sur-balanced"),
        ] {
            let r = run_one(&p, s, 3, 50, &pts).unwrap();
            let last = r.curve.last().unwrap();
            assert!(
                last.positive > 0.97 && last.negative > 0.97,
                "{}: {last:?}",
                s.name
            );
        }
        // The 1.9 % disc that no initial point hits: MiVor's exploration finds it.
        let p = BenchProblem::analytic(&SMALL_BUMP, 10, 60).unwrap();
        for name in ["mivor", "mivor-guided", "mivor-guided-u", "mivor-guided-uv"] {
            let m = run_one(&p, by_name(name), 1, 50, &pts).unwrap();
            assert!(m.curve.last().unwrap().positive > 0.5, "{name}: {m:?}");
        }
    }
}
