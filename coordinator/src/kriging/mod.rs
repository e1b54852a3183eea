//! Ordinary kriging surrogate (docs/methods.md §4): Matérn ARD correlation on inputs normalised to the
//! unit box, generalised-least-squares mean, concentrated likelihood, exact leave-one-out
//! errors, the condition-number nugget rule, O(n²) point insertion and a seeded
//! swarm-plus-quasi-Newton hyperparameter fit.
//!
//! How a sampler uses it:
//! 1. [`Kriging::fit`] on the initial design (global search, seeded).
//! 2. For each new observation: [`Kriging::add_point`] (bordered Cholesky, hyperparameters
//!    fixed), then ask the [`RefitSchedule`] whether to run [`Kriging::refit`] with a full
//!    (warm-started) search or a local refinement.
//! 3. To score hypothetical points, [`Kriging::believe`] adds a point at its predicted
//!    mean and [`Kriging::truncate`] rolls back; [`Kriging::predict_batch`] evaluates many
//!    candidates into caller buffers.

mod config;
mod fit;
mod kernel;
mod likelihood;
mod linalg;
mod model;

pub use config::{
    ConfigParameter, Domain, FitObjective, KrigingConfig, Nugget, RefitAction, RefitSchedule,
    ValidKrigingConfig, CLASSIFICATION_LENGTH_SCALE_FLOOR, LENGTH_SCALE_FLOOR_RANGE,
};
pub use fit::{floored_length_scale_bounds, length_scale_bounds, FitReport};
pub use kernel::Kernel;
pub use likelihood::{concentrated_objective, LikelihoodValue};
#[cfg(test)]
pub(crate) use model::without_sample;
pub(crate) use model::CovarianceFactors;
pub use model::{Hyperparameters, Kriging, Prediction, PredictionBuffers};

/// What kind of data contained a non-finite number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataKind {
    /// A sample coordinate.
    Input,
    /// An observed value.
    Output,
    /// A bound of the input box.
    Bound,
    /// A length-scale.
    LengthScale,
    /// A point at which a prediction was asked for.
    Query,
}

/// Why a kriging model cannot be built, updated or queried.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KrigingError {
    /// Fewer samples than the model needs.
    #[error("kriging needs at least {min} points, got {n}")]
    TooFewPoints {
        /// Points given.
        n: usize,
        /// Points needed.
        min: usize,
    },
    /// The input box has no dimensions.
    #[error("the input box has no dimensions")]
    NoDimensions,
    /// A slice has the wrong length for the model's dimension.
    #[error("expected {expected} numbers, got {got}")]
    DimensionMismatch {
        /// Length expected.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// The number of values differs from the number of points.
    #[error("{points} points but {values} values")]
    ValueCountMismatch {
        /// Points given.
        points: usize,
        /// Values given.
        values: usize,
    },
    /// A NaN or infinity in the data.
    #[error("non-finite {kind:?} at index {index}")]
    NonFinite {
        /// Which data.
        kind: DataKind,
        /// Flat index of the offending number.
        index: usize,
    },
    /// A lower bound is not below its upper bound.
    #[error("empty input range in dimension {dim}: [{lower}, {upper}]")]
    EmptyRange {
        /// Dimension.
        dim: usize,
        /// Lower bound.
        lower: f64,
        /// Upper bound.
        upper: f64,
    },
    /// A length-scale is not positive.
    #[error("length-scale {value} in dimension {dim} is not positive")]
    NonPositiveLengthScale {
        /// Dimension.
        dim: usize,
        /// Value given.
        value: f64,
    },
    /// All samples share one coordinate, so its length-scale bounds are empty.
    #[error("all samples have the same coordinate in dimension {dim}")]
    DegenerateDimension {
        /// Dimension.
        dim: usize,
    },
    /// A configuration parameter is out of range.
    #[error("invalid configuration: {parameter:?} = {value}")]
    InvalidConfig {
        /// Which parameter.
        parameter: ConfigParameter,
        /// Value given.
        value: f64,
    },
    /// The correlation matrix stayed numerically indefinite even after the nugget.
    #[error("correlation matrix not positive definite (pivot {pivot}, nugget {nugget:e})")]
    NotPositiveDefinite {
        /// Index of the failing pivot.
        pivot: usize,
        /// Nugget in effect.
        nugget: f64,
    },
    /// A point index beyond the number of samples.
    #[error("cannot keep {keep} points of a model with {n}")]
    TruncateBeyond {
        /// Points asked to keep.
        keep: usize,
        /// Points in the model.
        n: usize,
    },
}

/// Checks that every number is finite.
pub(crate) fn check_finite(values: &[f64], kind: DataKind) -> Result<(), KrigingError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(KrigingError::NonFinite { kind, index }),
        None => Ok(()),
    }
}
