//! Designs of experiments and adaptive samplers (docs/methods.md §5–6) as ask/tell objects.
//!
//! A study loop drives a [`Sampler`]:
//! 1. Build one from a [`SamplerConfig`]: `config.validate()?.build()?` gives a
//!    `Box<dyn Sampler>` of the [`SamplerKind`] asked for.
//! 2. Whenever `k` workers are idle, call [`Sampler::propose`]`(k, &pending)` with the
//!    points already handed out but not yet observed. It returns `k` distinct points in the
//!    original box coordinates (fewer only while the initial design is still being
//!    evaluated, or when a one-shot design is used up).
//! 3. When a result comes back, in any order, call [`Sampler::observe`]`(x, y)`.
//! 4. Score the current surrogate through [`Sampler::surrogate`]: [`Surrogate::predict_many`]
//!    for means and variances, [`Surrogate::classify`] for the class `y ≥ 0`, and the
//!    measures of [`crate::metrics`].
//!
//! Adaptive samplers ([`AdaptiveSampler`]: EIGF, MEPE, MiVor) start from a TPLHD of
//! `initial` points; one-shot baselines ([`OneShotSampler`]) hand out a whole TPLHD or
//! random Latin hypercube of `budget` points. Batches use the kriging believer for every
//! adaptive sampler: pending points, then each point already chosen for the batch, enter a
//! copy of the model at their predicted mean with the hyperparameters unchanged, and the
//! next point is chosen on that copy. With `k = 1` and nothing pending this is exactly the
//! sequential method.

mod adaptive;
mod baseline;
mod config;
mod contour;
mod eigf;
mod lhs;
mod mepe;
mod mipt;
mod mivor;
mod neighbours;
mod optimise;
mod sur;
mod surrogate;
pub mod testfns;
mod voronoi;

pub use adaptive::AdaptiveSampler;
pub use baseline::OneShotSampler;
pub use config::{
    CrowdingFallback, MepeSettings, MiVorSettings, SamplerConfig, SamplerKind, SamplerParameter,
    SearchSettings, ValidSamplerConfig,
};
pub use contour::{
    contour_criterion, cross_validated_share, misclassified_share, normal_cdf, share_of,
    share_points, sign_calibration, sign_calibration_by_volume, wrong_sign_probability,
    ContourRule, SHARE_POINTS_PER_DIM,
};
pub use eigf::eigf_criterion;
pub use lhs::{random_lhs, random_lhs_unit};
pub use mepe::{mepe_alpha, mepe_criterion};
pub use mipt::mipt_point;
pub use mivor::{MiVorMove, MiVorStats};
pub(crate) use neighbours::KdTree;
pub use optimise::{maximise, SearchOutcome};
pub use sur::{
    bivariate_normal_cdf, expected_reduction, weighted_reduction, INTEGRATION_PER_DIM,
    MAX_INTEGRATION, PRUNED_SHARE, SUR_SEARCH,
};
pub use surrogate::Surrogate;

use crate::kriging::KrigingError;
use crate::tplhd::DesignError;

/// Why a sampler cannot be built, propose or take an observation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SamplingError {
    /// The kriging model could not be fitted, updated or queried.
    #[error("kriging: {0}")]
    Kriging(#[from] KrigingError),
    /// The initial or one-shot design could not be built.
    #[error("design: {0}")]
    Design(#[from] DesignError),
    /// A configuration setting is out of range.
    #[error("invalid sampler setting {parameter:?} = {value}")]
    InvalidConfig {
        /// Which setting.
        parameter: SamplerParameter,
        /// Value given.
        value: f64,
    },
    /// A point has the wrong number of coordinates.
    #[error("a point needs {expected} coordinates, got {got}")]
    DimensionMismatch {
        /// Dimension of the box.
        expected: usize,
        /// Coordinates given.
        got: usize,
    },
    /// A coordinate is NaN or infinite, or lies outside the box.
    #[error("coordinate {dim} = {value} is outside [{lower}, {upper}]")]
    OutsideDomain {
        /// Dimension.
        dim: usize,
        /// Value given.
        value: f64,
        /// Lower bound of the box.
        lower: f64,
        /// Upper bound of the box.
        upper: f64,
    },
    /// An observed value is NaN or infinite.
    #[error("observed value {value} at sample {index} is not finite")]
    NonFiniteValue {
        /// Index the observation would have had.
        index: usize,
        /// Value given.
        value: f64,
    },
    /// The sampler type cannot run this [`SamplerKind`] (use [`ValidSamplerConfig::build`]).
    #[error("this sampler type cannot run {kind:?}")]
    WrongKind {
        /// Kind asked for.
        kind: SamplerKind,
    },
    /// The surrogate is not fitted yet (too few observations).
    #[error("no surrogate yet: {observed} of {needed} initial observations")]
    NoSurrogate {
        /// Observations so far.
        observed: usize,
        /// Observations needed before the first fit.
        needed: usize,
    },
}

/// An ask/tell sampler driven by a study loop (see the module docs).
pub trait Sampler {
    /// Up to `k` new distinct points (original coordinates) given the `pending` points
    /// (proposed earlier, not yet observed). Fewer than `k` only while the initial design
    /// waits for its results or a one-shot design is exhausted.
    fn propose(&mut self, k: usize, pending: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, SamplingError>;

    /// Records the value `y` observed at `x`, in any order, and updates the surrogate.
    fn observe(&mut self, x: &[f64], y: f64) -> Result<(), SamplingError>;

    /// Records that the evaluation of the proposed point `x` failed: the surrogate never sees
    /// it, and a first fit that waited for it is made from the points that did arrive. The
    /// caller keeps passing such points among `pending` to [`Sampler::propose`], so that an
    /// adaptive criterion does not propose the same spot again (docs/methods.md §6, failed
    /// evaluations).
    fn failed(&mut self, x: &[f64]) -> Result<(), SamplingError>;

    /// The observed data and the kriging model fitted to them.
    fn surrogate(&self) -> &Surrogate;

    /// Which sampler this is.
    fn kind(&self) -> SamplerKind;

    /// Observed points, in order of arrival.
    fn samples(&self) -> &[Vec<f64>] {
        self.surrogate().samples()
    }

    /// Observed values, in order of arrival.
    fn values(&self) -> &[f64] {
        self.surrogate().values()
    }
}

/// Checks a point's dimension, finiteness and box membership.
pub(crate) fn check_point(domain: &crate::kriging::Domain, x: &[f64]) -> Result<(), SamplingError> {
    let d = domain.dim();
    if x.len() != d {
        return Err(SamplingError::DimensionMismatch {
            expected: d,
            got: x.len(),
        });
    }
    let upper = domain.upper();
    for (dim, ((&v, &lo), &hi)) in x.iter().zip(domain.lower()).zip(&upper).enumerate() {
        // A tolerance of a few ulps of the box keeps round-tripped points inside.
        let tol = 1e-12 * (hi - lo);
        if !(v >= lo - tol && v <= hi + tol) {
            return Err(SamplingError::OutsideDomain {
                dim,
                value: v,
                lower: lo,
                upper: hi,
            });
        }
    }
    Ok(())
}
