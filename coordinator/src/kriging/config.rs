//! Kriging configuration in two stages (raw [`KrigingConfig`] → checked
//! [`ValidKrigingConfig`]), the input box, and the refit schedule samplers follow.

use super::{check_finite, DataKind, Kernel, KrigingError};

/// The input box `[lower, upper]`; samples are normalised to `[0, 1]^d` with it.
#[derive(Debug, Clone, PartialEq)]
pub struct Domain {
    lower: Vec<f64>,
    width: Vec<f64>,
}

impl Domain {
    /// Checks that both bounds are finite, of equal non-zero length, and `lower < upper`.
    pub fn new(lower: &[f64], upper: &[f64]) -> Result<Self, KrigingError> {
        if lower.is_empty() {
            return Err(KrigingError::NoDimensions);
        }
        if upper.len() != lower.len() {
            return Err(KrigingError::DimensionMismatch {
                expected: lower.len(),
                got: upper.len(),
            });
        }
        check_finite(lower, DataKind::Bound)?;
        check_finite(upper, DataKind::Bound)?;
        for (dim, (&lo, &hi)) in lower.iter().zip(upper).enumerate() {
            if lo >= hi {
                return Err(KrigingError::EmptyRange {
                    dim,
                    lower: lo,
                    upper: hi,
                });
            }
        }
        Ok(Self {
            lower: lower.to_vec(),
            width: lower.iter().zip(upper).map(|(lo, hi)| hi - lo).collect(),
        })
    }

    /// The unit box `[0, 1]^d`.
    pub fn unit(d: usize) -> Result<Self, KrigingError> {
        Self::new(&vec![0.0; d], &vec![1.0; d])
    }

    /// Number of input dimensions.
    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    /// Lower bounds.
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }

    /// Upper bounds.
    pub fn upper(&self) -> Vec<f64> {
        self.lower
            .iter()
            .zip(&self.width)
            .map(|(l, w)| l + w)
            .collect()
    }

    /// Writes `(x − x_l)/(x_u − x_l)` into `out`; lengths are the caller's responsibility.
    pub(crate) fn normalise_into(&self, x: &[f64], out: &mut [f64]) {
        for (((o, &v), &lo), &w) in out.iter_mut().zip(x).zip(&self.lower).zip(&self.width) {
            *o = (v - lo) / w;
        }
    }

    /// Maps a normalised point back to the box.
    pub(crate) fn denormalise(&self, u: &[f64]) -> Vec<f64> {
        u.iter()
            .zip(&self.lower)
            .zip(&self.width)
            .map(|((&v, &lo), &w)| lo + v * w)
            .collect()
    }
}

/// How the diagonal of the correlation matrix is regularised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Nugget {
    /// docs/methods.md §4: if `cond(R) > max_condition`, add
    /// `τ² = (λ_max − c λ_min)/(c − 1)` so that `cond(R + τ²I) = c`.
    Rule {
        /// The threshold `c` (docs/methods.md §4.5: `1e10`).
        max_condition: f64,
    },
    /// A fixed `τ²` (used to compare with brute force, or by callers that pin it).
    Fixed(f64),
    /// Regression kriging: `τ²` (the noise variance relative to the process variance) is a
    /// hyperparameter, fitted with the length scales in `[min, max]` (log scale). The fitted
    /// model holds it as [`Nugget::Fixed`]; it predicts the smoothed mean and its variance.
    Estimated {
        /// Smallest `τ²`.
        min: f64,
        /// Largest `τ²`.
        max: f64,
    },
}

impl Nugget {
    /// The estimated nugget with the project's bounds `[1e-8, 1]`.
    pub fn estimated() -> Self {
        Nugget::Estimated {
            min: 1e-8,
            max: 1.0,
        }
    }
}

impl Default for Nugget {
    fn default() -> Self {
        Nugget::Rule {
            max_condition: 1e10,
        }
    }
}

/// Names of configuration parameters, for [`KrigingError::InvalidConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigParameter {
    /// [`KrigingConfig::swarm_size`].
    SwarmSize,
    /// [`KrigingConfig::swarm_iterations`].
    SwarmIterations,
    /// [`KrigingConfig::local_starts`].
    LocalStarts,
    /// [`KrigingConfig::local_max_iterations`].
    LocalMaxIterations,
    /// [`Nugget::Rule::max_condition`].
    MaxCondition,
    /// [`Nugget::Fixed`].
    FixedNugget,
    /// [`RefitSchedule`] periods.
    RefitPeriod,
    /// [`KrigingConfig::length_scale_floor`].
    LengthScaleFloor,
}

/// What the hyperparameter search minimises (serde names `likelihood`, `loo`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FitObjective {
    /// The concentrated likelihood `m ln σ̂² + ln det R` (docs/methods.md §4).
    #[default]
    Likelihood,
    /// The sum of squared exact leave-one-out errors `Σ ((Qy)_i / Q_ii)²` with
    /// `Q = R⁻¹ − R⁻¹11ᵀR⁻¹ / 1ᵀR⁻¹1` (Dubrule 1983; Bachoc 2013 compares it with the
    /// likelihood under misspecification).
    #[serde(rename = "loo")]
    LeaveOneOut,
}

/// Raw kriging settings, as parsed; [`KrigingConfig::validate`] checks them.
#[derive(Debug, Clone, PartialEq)]
pub struct KrigingConfig {
    /// Correlation family (docs/methods.md §4.1: Matérn 3/2).
    pub kernel: Kernel,
    /// Diagonal regularisation.
    pub nugget: Nugget,
    /// What the hyperparameter search minimises.
    pub objective: FitObjective,
    /// Particles in the swarm (≥ 2).
    pub swarm_size: usize,
    /// Swarm iterations after initialisation (may be 0: initial sample only).
    pub swarm_iterations: usize,
    /// Distinct best particles refined by the local quasi-Newton search (≥ 1).
    pub local_starts: usize,
    /// Iteration cap of each local search (≥ 1).
    pub local_max_iterations: usize,
    /// Seed of the swarm's ChaCha RNG.
    pub seed: u64,
    /// The length scales' lower bound is at least `length_scale_floor · m^(−1/d)` for `m`
    /// samples in `d` inputs (docs/methods.md §4.4); 0 (the default) keeps the paper's bound
    /// `0.05 min|Δx_k|`. The classification studies use [`CLASSIFICATION_LENGTH_SCALE_FLOOR`].
    pub length_scale_floor: f64,
}

/// The length-scale floor of the classification studies in two or more inputs (issue 27,
/// docs/methods.md §4.4): `0.5 · m^(−1/d)`, half the spacing of `m` points spread evenly
/// over the unit box.
pub const CLASSIFICATION_LENGTH_SCALE_FLOOR: f64 = 0.5;

/// The floor factors accepted: 0 (the paper's bounds) to 1 (the even spacing itself).
pub const LENGTH_SCALE_FLOOR_RANGE: std::ops::RangeInclusive<f64> = 0.0..=1.0;

impl Default for KrigingConfig {
    fn default() -> Self {
        Self {
            kernel: Kernel::Matern32,
            nugget: Nugget::default(),
            objective: FitObjective::Likelihood,
            swarm_size: 10,
            swarm_iterations: 6,
            local_starts: 3,
            local_max_iterations: 60,
            seed: 0x5eed_c0de,
            length_scale_floor: 0.0,
        }
    }
}

impl KrigingConfig {
    /// Checks ranges and freezes the configuration.
    pub fn validate(self) -> Result<ValidKrigingConfig, KrigingError> {
        let bad = |parameter, value: usize| KrigingError::InvalidConfig {
            parameter,
            value: value as f64,
        };
        if self.swarm_size < 2 {
            return Err(bad(ConfigParameter::SwarmSize, self.swarm_size));
        }
        if self.swarm_iterations > 100_000 {
            return Err(bad(ConfigParameter::SwarmIterations, self.swarm_iterations));
        }
        if self.local_starts == 0 || self.local_starts > self.swarm_size {
            return Err(bad(ConfigParameter::LocalStarts, self.local_starts));
        }
        if self.local_max_iterations == 0 {
            return Err(bad(
                ConfigParameter::LocalMaxIterations,
                self.local_max_iterations,
            ));
        }
        validate_nugget(self.nugget)?;
        if !LENGTH_SCALE_FLOOR_RANGE.contains(&self.length_scale_floor) {
            return Err(KrigingError::InvalidConfig {
                parameter: ConfigParameter::LengthScaleFloor,
                value: self.length_scale_floor,
            });
        }
        Ok(ValidKrigingConfig(self))
    }
}

pub(crate) fn validate_nugget(nugget: Nugget) -> Result<(), KrigingError> {
    match nugget {
        Nugget::Rule { max_condition } if !(max_condition > 1.0 && max_condition.is_finite()) => {
            Err(KrigingError::InvalidConfig {
                parameter: ConfigParameter::MaxCondition,
                value: max_condition,
            })
        }
        Nugget::Fixed(t) if !(t >= 0.0 && t.is_finite()) => Err(KrigingError::InvalidConfig {
            parameter: ConfigParameter::FixedNugget,
            value: t,
        }),
        Nugget::Estimated { min, max } if !(min > 0.0 && max >= min && max.is_finite()) => {
            Err(KrigingError::InvalidConfig {
                parameter: ConfigParameter::FixedNugget,
                value: if min > 0.0 { max } else { min },
            })
        }
        _ => Ok(()),
    }
}

/// A checked [`KrigingConfig`].
#[derive(Debug, Clone, PartialEq)]
pub struct ValidKrigingConfig(KrigingConfig);

impl ValidKrigingConfig {
    /// The checked settings.
    pub fn get(&self) -> &KrigingConfig {
        &self.0
    }

    /// The same settings with another seed (seeds need no checking).
    pub fn with_seed(&self, seed: u64) -> Self {
        Self(KrigingConfig {
            seed,
            ..self.0.clone()
        })
    }
}

/// What to do with the hyperparameters after a point was added.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefitAction {
    /// Global search, warm-started from the current hyperparameters.
    Full,
    /// Local quasi-Newton refinement from the current hyperparameters.
    Local,
    /// Keep the hyperparameters (the Cholesky factor was already extended).
    Keep,
}

/// Full fit every `full_every` added points, local refinement every `local_every` in
/// between, otherwise keep the hyperparameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RefitSchedule {
    full_every: usize,
    local_every: usize,
}

impl RefitSchedule {
    /// Both periods must be ≥ 1; `local_every ≥ full_every` means no local refinements.
    pub fn new(full_every: usize, local_every: usize) -> Result<Self, KrigingError> {
        for p in [full_every, local_every] {
            if p == 0 {
                return Err(KrigingError::InvalidConfig {
                    parameter: ConfigParameter::RefitPeriod,
                    value: 0.0,
                });
            }
        }
        Ok(Self {
            full_every,
            local_every,
        })
    }

    /// The action after the `added`-th point since the initial fit (counting from 1).
    pub fn action(&self, added: usize) -> RefitAction {
        if added == 0 {
            RefitAction::Keep
        } else if added.is_multiple_of(self.full_every) {
            RefitAction::Full
        } else if added.is_multiple_of(self.local_every) {
            RefitAction::Local
        } else {
            RefitAction::Keep
        }
    }
}

impl Default for RefitSchedule {
    fn default() -> Self {
        Self {
            full_every: 10,
            local_every: 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domain_rejects_bad_boxes() {
        assert!(matches!(
            Domain::new(&[0.0, 1.0], &[1.0, 1.0]),
            Err(KrigingError::EmptyRange { dim: 1, .. })
        ));
        assert!(matches!(
            Domain::new(&[f64::NAN], &[1.0]),
            Err(KrigingError::NonFinite { .. })
        ));
        assert!(matches!(
            Domain::new(&[], &[]),
            Err(KrigingError::NoDimensions)
        ));
    }

    #[test]
    fn config_validation() {
        assert!(KrigingConfig::default().validate().is_ok());
        let bad = KrigingConfig {
            swarm_size: 1,
            ..KrigingConfig::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(KrigingError::InvalidConfig {
                parameter: ConfigParameter::SwarmSize,
                ..
            })
        ));
        let bad = KrigingConfig {
            nugget: Nugget::Rule { max_condition: 0.5 },
            ..KrigingConfig::default()
        };
        assert!(bad.validate().is_err());
        for floor in [-0.1, 1.5, f64::NAN, f64::INFINITY] {
            let bad = KrigingConfig {
                length_scale_floor: floor,
                ..KrigingConfig::default()
            };
            assert!(matches!(
                bad.validate(),
                Err(KrigingError::InvalidConfig {
                    parameter: ConfigParameter::LengthScaleFloor,
                    ..
                })
            ));
        }
    }

    #[test]
    fn schedule_alternates() {
        let s = RefitSchedule::new(5, 2).unwrap();
        let acts: Vec<_> = (1..=6).map(|k| s.action(k)).collect();
        use RefitAction::*;
        assert_eq!(acts, vec![Keep, Local, Keep, Local, Full, Local]);
    }
}
