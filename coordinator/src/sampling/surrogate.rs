//! The observed data of a study and the kriging model kept fitted to them, following a
//! [`RefitSchedule`]; what a study scores.

use super::{check_point, SamplingError};
use crate::kriging::{
    Domain, Kriging, Prediction, PredictionBuffers, RefitSchedule, ValidKrigingConfig,
};

/// Observations in order of arrival and the kriging model of them.
///
/// The model is fitted (global search) once `min_points` observations exist; afterwards each
/// observation is added by a bordered Cholesky update and the hyperparameters are refreshed as
/// the schedule says (full warm-started search or local refinement). If an update fails the
/// model is dropped and refitted from scratch at the next observation.
#[derive(Debug, Clone)]
pub struct Surrogate {
    domain: Domain,
    points: Vec<Vec<f64>>,
    values: Vec<f64>,
    model: Option<Kriging>,
    kriging: ValidKrigingConfig,
    schedule: RefitSchedule,
    min_points: usize,
    /// Points of the first fit's design that failed to evaluate: the first fit waits for
    /// `min_points - forgone` observations instead of `min_points`.
    forgone: usize,
    added_since_fit: usize,
}

impl Surrogate {
    /// An empty surrogate that fits its first model after `min_points` (≥ 2) observations.
    pub fn new(
        domain: Domain,
        kriging: ValidKrigingConfig,
        schedule: RefitSchedule,
        min_points: usize,
    ) -> Self {
        Self {
            domain,
            points: Vec::new(),
            values: Vec::new(),
            model: None,
            kriging,
            schedule,
            min_points: min_points.max(2),
            forgone: 0,
            added_since_fit: 0,
        }
    }

    /// The input box.
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// Observed points, in order of arrival.
    pub fn samples(&self) -> &[Vec<f64>] {
        &self.points
    }

    /// Observed values, in order of arrival.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The kriging model, once fitted.
    pub fn model(&self) -> Option<&Kriging> {
        self.model.as_ref()
    }

    /// The model or why there is none.
    pub fn fitted(&self) -> Result<&Kriging, SamplingError> {
        self.model.as_ref().ok_or(SamplingError::NoSurrogate {
            observed: self.values.len(),
            needed: self.min_points,
        })
    }

    /// Kriging mean and variance at `x`.
    pub fn predict(&self, x: &[f64]) -> Result<Prediction, SamplingError> {
        Ok(self.fitted()?.predict(x)?)
    }

    /// Kriging means and variances at many points (batched).
    pub fn predict_many(&self, xs: &[Vec<f64>]) -> Result<(Vec<f64>, Vec<f64>), SamplingError> {
        let model = self.fitted()?;
        let d = self.domain.dim();
        if let Some(p) = xs.iter().find(|p| p.len() != d) {
            return Err(SamplingError::DimensionMismatch {
                expected: d,
                got: p.len(),
            });
        }
        let flat: Vec<f64> = xs.iter().flatten().copied().collect();
        let (mut mean, mut var) = (vec![0.0; xs.len()], vec![0.0; xs.len()]);
        model.predict_batch(&flat, &mut mean, &mut var, &mut PredictionBuffers::new())?;
        Ok((mean, var))
    }

    /// The predicted class of `x`: `true` for `ŷ(x) ≥ 0` (class 1 of docs/methods.md §6.4).
    pub fn classify(&self, x: &[f64]) -> Result<bool, SamplingError> {
        Ok(self.predict(x)?.mean >= 0.0)
    }

    /// Predicted classes at many points.
    pub fn classify_many(&self, xs: &[Vec<f64>]) -> Result<Vec<bool>, SamplingError> {
        Ok(self.predict_many(xs)?.0.iter().map(|&m| m >= 0.0).collect())
    }

    /// Records an observation and updates the model.
    pub(crate) fn observe(&mut self, x: &[f64], y: f64) -> Result<(), SamplingError> {
        check_point(&self.domain, x)?;
        if !y.is_finite() {
            return Err(SamplingError::NonFiniteValue {
                index: self.values.len(),
                value: y,
            });
        }
        self.points.push(x.to_vec());
        self.values.push(y);
        match self.model.take() {
            Some(mut model) => {
                model.add_point(x, y)?;
                self.added_since_fit += 1;
                model.refit(self.schedule.action(self.added_since_fit), &self.kriging)?;
                self.model = Some(model);
            }
            None => self.first_fit_if_due()?,
        }
        Ok(())
    }

    /// Records that a point of the design the first fit waits for will not be observed (its
    /// evaluation failed): the first model is fitted from the observations that did arrive,
    /// once every other point is in (and at least two are). Later failures change nothing
    /// here (the study passes their points to the sampler as pending instead).
    pub(crate) fn forgo(&mut self) -> Result<(), SamplingError> {
        if self.model.is_none() {
            self.forgone += 1;
            self.first_fit_if_due()?;
        }
        Ok(())
    }

    fn first_fit_if_due(&mut self) -> Result<(), SamplingError> {
        let n = self.values.len();
        if n >= 2 && n + self.forgone >= self.min_points {
            let flat: Vec<f64> = self.points.iter().flatten().copied().collect();
            let (model, _) = Kriging::fit(&self.domain, &flat, &self.values, &self.kriging, None)?;
            self.added_since_fit = 0;
            self.model = Some(model);
        }
        Ok(())
    }
}
