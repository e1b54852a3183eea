//! Sampler configuration in two stages: the raw [`SamplerConfig`] (as parsed) and the checked
//! [`ValidSamplerConfig`] that builds samplers.

use super::{AdaptiveSampler, OneShotSampler, Sampler, SamplingError};
use crate::kriging::{Domain, KrigingConfig, RefitSchedule, ValidKrigingConfig};

/// The closed set of samplers; the serde names are those of files and command lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SamplerKind {
    /// Expected improvement for global fit (Lam 2008), regression.
    Eigf,
    /// Maximum expected prediction error (Liu, Cai & Ong 2017), regression.
    Mepe,
    /// Monte Carlo Voronoi sampling of the boundary `y = 0` (Fuhg & Fau), classification.
    MiVor,
    /// MiVor guided by the kriging posterior (straddle before the first class-1 sample, EFF
    /// inside the chosen cell and in place of crowded points), the default classification
    /// sampler until issue 27.
    #[serde(rename = "mivor-guided")]
    GuidedMiVor,
    /// The guided MiVor with a crowded point sent to the global U maximiser instead of EFF's
    /// (issue 27).
    #[serde(rename = "mivor-guided-u")]
    GuidedMiVorU,
    /// `mivor-guided-u` whose variance step (a class-1 cell without a class-2 neighbour) is
    /// the global U maximiser too, in two or more inputs (issue 27), the default
    /// classification sampler.
    #[serde(rename = "mivor-guided-uv")]
    GuidedMiVorUv,
    /// The U function of AK-MCS (Echard, Gayton & Lemaire 2011), classification.
    U,
    /// Expected feasibility function (Bichon et al. 2008), classification.
    Eff,
    /// Straddle heuristic (Bryan et al. 2005), classification.
    Straddle,
    /// Stepwise uncertainty reduction of the integrated misclassification probability (Bect
    /// et al. 2012), classification.
    Sur,
    /// SUR of the class-balanced misclassification loss (each class weighted by the inverse
    /// of its estimated volume), classification.
    #[serde(rename = "sur-balanced")]
    SurBalanced,
    /// One-shot TPLHD of the whole budget.
    Tplhd,
    /// One-shot random Latin hypercube of the whole budget.
    #[serde(rename = "random", alias = "lhs")]
    RandomLhs,
}

/// Names of settings, for [`SamplingError::InvalidConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SamplerParameter {
    /// [`SamplerConfig::budget`].
    Budget,
    /// [`SamplerConfig::initial`].
    Initial,
    /// [`SamplerConfig::min_separation`].
    MinSeparation,
    /// [`SearchSettings::candidates_per_dim`].
    Candidates,
    /// [`SearchSettings::local_starts`].
    LocalStarts,
    /// [`SearchSettings::local_evaluations`].
    LocalEvaluations,
    /// [`MepeSettings::initial_alpha`].
    InitialAlpha,
    /// [`MepeSettings::alpha_factor`].
    AlphaFactor,
    /// [`MiVorSettings::exploration_rate`].
    ExplorationRate,
    /// [`MiVorSettings::decrease_factor`].
    DecreaseFactor,
    /// [`MiVorSettings::mc_points_per_sample`].
    MonteCarloPoints,
    /// [`MiVorSettings::crowding_fraction`].
    CrowdingFraction,
    /// [`MiVorSettings::mipt_alpha`].
    MiptAlpha,
    /// [`CrowdingFallback::CellVariance`]'s probability.
    CrowdingFallback,
}

/// Global maximisation of a continuous criterion (EIGF, MEPE): the best of a random Latin
/// hypercube of candidates and (optionally) seeds at the Voronoi vertices of the samples,
/// then compass searches from the best few.
/// (Serde: a record without some field gets that field's default.)
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct SearchSettings {
    /// Candidates per input dimension (`candidates_per_dim · d` in all). Default 1000.
    pub candidates_per_dim: usize,
    /// Best candidates, from distinct basins, refined by a compass search. Default 10.
    pub local_starts: usize,
    /// Criterion evaluations per compass search. Default 100.
    pub local_evaluations: usize,
    /// Also score seeds at the Voronoi vertices of the samples (where EIGF peaks). Default
    /// true; off, the search is the random candidates alone.
    pub vertex_seeds: bool,
}

impl Default for SearchSettings {
    fn default() -> Self {
        Self {
            candidates_per_dim: 1000,
            local_starts: 10,
            local_evaluations: 100,
            vertex_seeds: true,
        }
    }
}

impl SamplerKind {
    /// Whether the sampler classifies by the sign of the response (MiVor and the contour
    /// rules) rather than fitting it everywhere.
    pub fn classifies(self) -> bool {
        matches!(
            self,
            SamplerKind::MiVor
                | SamplerKind::GuidedMiVor
                | SamplerKind::GuidedMiVorU
                | SamplerKind::GuidedMiVorUv
                | SamplerKind::U
                | SamplerKind::Eff
                | SamplerKind::Straddle
                | SamplerKind::Sur
                | SamplerKind::SurBalanced
        )
    }
}

impl SearchSettings {
    /// The same search `factor` times larger (candidates and local starts).
    pub fn scaled(&self, factor: usize) -> Self {
        Self {
            candidates_per_dim: self.candidates_per_dim * factor,
            local_starts: self.local_starts * factor,
            local_evaluations: self.local_evaluations,
            vertex_seeds: self.vertex_seeds,
        }
    }
}

/// MEPE's balance `α` (docs/methods.md §6): 0.5 at the first step, then
/// `α = alpha_factor · min(0.5 e_true² / ê(x_last), 1)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MepeSettings {
    /// `α` at the first adaptive step. Default 0.5.
    pub initial_alpha: f64,
    /// Factor in front of the update. Default 0.99.
    pub alpha_factor: f64,
}

impl Default for MepeSettings {
    fn default() -> Self {
        Self {
            initial_alpha: 0.5,
            alpha_factor: 0.99,
        }
    }
}

/// MiVor and its MIPT exploration (docs/methods.md §6); the defaults are the paper's and the authors'.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MiVorSettings {
    /// Initial exploration rate `ε`. Default 0.4.
    pub exploration_rate: f64,
    /// `ε ← ε / decrease_factor` after each exploration. Default 1.1.
    pub decrease_factor: f64,
    /// Monte Carlo points per dimension and sample, for the Voronoi cells and the MIPT
    /// candidates (`N = mc_points_per_sample · d · m`). Default 500.
    pub mc_points_per_sample: usize,
    /// A proposal is crowded if more than one sample lies within `crowding_fraction · S`.
    /// Default 0.35 (the authors' code; the method description writes 0.25).
    pub crowding_fraction: f64,
    /// MIPT's `α` in `d_min = 2α/m`. Default 0.5.
    pub mipt_alpha: f64,
    /// What replaces a crowded exploitation point. Default
    /// [`CrowdingFallback::CellVariance`] with probability 0.8 (the authors' code).
    pub crowding_fallback: CrowdingFallback,
}

/// What replaces a crowded MiVor exploitation point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CrowdingFallback {
    /// The MIPT point (docs/methods.md §6).
    Mipt,
    /// The authors' MATLAB code (`AdaptiveMIVor`, `MiVor_function`): with this probability
    /// the point of the chosen cell with the largest kriging variance, otherwise (or if that
    /// point is crowded too) the MIPT point.
    CellVariance {
        /// Probability of the variance point (the code uses 0.8).
        probability: f64,
    },
}

impl Default for MiVorSettings {
    /// The paper's exploration schedule with the authors' crowding rule (radius 0.35 S, the
    /// cell's largest-variance point with probability 0.8), the project's default;
    /// [`MiVorSettings::literal_crowding`] gives the rule as the method description writes it.
    fn default() -> Self {
        Self {
            exploration_rate: 0.4,
            decrease_factor: 1.1,
            mc_points_per_sample: 500,
            crowding_fraction: 0.35,
            mipt_alpha: 0.5,
            crowding_fallback: CrowdingFallback::CellVariance { probability: 0.8 },
        }
    }
}

impl MiVorSettings {
    /// The crowding rule as the method description writes it: radius 0.25 S, replaced by
    /// the MIPT point.
    pub fn literal_crowding(self) -> Self {
        Self {
            crowding_fraction: 0.25,
            crowding_fallback: CrowdingFallback::Mipt,
            ..self
        }
    }
}

/// Raw sampler settings; [`SamplerConfig::validate`] checks them.
#[derive(Debug, Clone, PartialEq)]
pub struct SamplerConfig {
    /// Which sampler.
    pub kind: SamplerKind,
    /// Lower corner of the input box.
    pub lower: Vec<f64>,
    /// Upper corner of the input box.
    pub upper: Vec<f64>,
    /// Total number of samples of the study; the size of a one-shot design.
    pub budget: usize,
    /// Size of the initial TPLHD of adaptive samplers (≥ 2, ≤ budget). Default 10.
    pub initial: usize,
    /// Seed of the sampler's ChaCha RNG (and, derived from it, of the kriging fits).
    pub seed: u64,
    /// Kriging settings (its seed is replaced by one derived from [`Self::seed`]).
    pub kriging: KrigingConfig,
    /// Full kriging refit every this many new observations. Default 5.
    pub refit_full_every: usize,
    /// Local hyperparameter refinement every this many in between. Default 1.
    pub refit_local_every: usize,
    /// Maximisation of EIGF and MEPE.
    pub search: SearchSettings,
    /// MEPE's `α` rule.
    pub mepe: MepeSettings,
    /// MiVor's settings.
    pub mivor: MiVorSettings,
    /// Candidates closer than this (normalised Euclidean distance) to a sample, pending or
    /// batch point are not proposed. Default 1e-3.
    pub min_separation: f64,
}

impl SamplerConfig {
    /// Default settings for `kind` in the box `[lower, upper]` with a total `budget`.
    pub fn new(kind: SamplerKind, lower: &[f64], upper: &[f64], budget: usize) -> Self {
        Self {
            kind,
            lower: lower.to_vec(),
            upper: upper.to_vec(),
            budget,
            initial: 10,
            seed: 0,
            kriging: KrigingConfig::default(),
            refit_full_every: 5,
            refit_local_every: 1,
            search: SearchSettings::default(),
            mepe: MepeSettings::default(),
            mivor: MiVorSettings::default(),
            min_separation: 1e-3,
        }
    }

    /// Checks every setting and freezes the configuration.
    pub fn validate(self) -> Result<ValidSamplerConfig, SamplingError> {
        use SamplerParameter as P;
        let bad = |parameter, value: f64| SamplingError::InvalidConfig { parameter, value };
        let domain = Domain::new(&self.lower, &self.upper)?;
        if self.budget < 2 {
            return Err(bad(P::Budget, self.budget as f64));
        }
        let adaptive = matches!(
            self.kind,
            SamplerKind::Eigf
                | SamplerKind::Mepe
                | SamplerKind::MiVor
                | SamplerKind::GuidedMiVor
                | SamplerKind::GuidedMiVorU
                | SamplerKind::GuidedMiVorUv
                | SamplerKind::U
                | SamplerKind::Eff
                | SamplerKind::Straddle
                | SamplerKind::Sur
                | SamplerKind::SurBalanced
        );
        if adaptive && !(2..=self.budget).contains(&self.initial) {
            return Err(bad(P::Initial, self.initial as f64));
        }
        if !(self.min_separation >= 0.0 && self.min_separation < 1.0) {
            return Err(bad(P::MinSeparation, self.min_separation));
        }
        let s = &self.search;
        if s.candidates_per_dim == 0 {
            return Err(bad(P::Candidates, 0.0));
        }
        if s.local_starts > s.candidates_per_dim * domain.dim() {
            return Err(bad(P::LocalStarts, s.local_starts as f64));
        }
        if s.local_evaluations > 1_000_000 {
            return Err(bad(P::LocalEvaluations, s.local_evaluations as f64));
        }
        let m = &self.mepe;
        if !(0.0..=1.0).contains(&m.initial_alpha) {
            return Err(bad(P::InitialAlpha, m.initial_alpha));
        }
        if !(m.alpha_factor > 0.0 && m.alpha_factor <= 1.0) {
            return Err(bad(P::AlphaFactor, m.alpha_factor));
        }
        let v = &self.mivor;
        if !(0.0..=1.0).contains(&v.exploration_rate) {
            return Err(bad(P::ExplorationRate, v.exploration_rate));
        }
        if !(v.decrease_factor >= 1.0 && v.decrease_factor.is_finite()) {
            return Err(bad(P::DecreaseFactor, v.decrease_factor));
        }
        if v.mc_points_per_sample == 0 || v.mc_points_per_sample > 100_000 {
            return Err(bad(P::MonteCarloPoints, v.mc_points_per_sample as f64));
        }
        if !(v.crowding_fraction >= 0.0 && v.crowding_fraction.is_finite()) {
            return Err(bad(P::CrowdingFraction, v.crowding_fraction));
        }
        if let CrowdingFallback::CellVariance { probability } = v.crowding_fallback {
            if !(0.0..=1.0).contains(&probability) {
                return Err(bad(P::CrowdingFallback, probability));
            }
        }
        if !(v.mipt_alpha >= 0.0 && v.mipt_alpha <= 1.0) {
            return Err(bad(P::MiptAlpha, v.mipt_alpha));
        }
        let schedule = RefitSchedule::new(self.refit_full_every, self.refit_local_every)?;
        // Decorrelate the kriging swarm from the sampler's own stream.
        let kriging_seed = self.seed ^ 0x9e37_79b9_7f4a_7c15;
        let kriging = self.kriging.clone().validate()?.with_seed(kriging_seed);
        Ok(ValidSamplerConfig {
            raw: self,
            domain,
            kriging,
            schedule,
        })
    }
}

/// A checked [`SamplerConfig`].
#[derive(Debug, Clone, PartialEq)]
pub struct ValidSamplerConfig {
    raw: SamplerConfig,
    domain: Domain,
    kriging: ValidKrigingConfig,
    schedule: RefitSchedule,
}

impl ValidSamplerConfig {
    /// The checked settings.
    pub fn get(&self) -> &SamplerConfig {
        &self.raw
    }

    /// The input box.
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// The checked kriging settings, with the seed derived from the sampler's.
    pub fn kriging(&self) -> &ValidKrigingConfig {
        &self.kriging
    }

    /// The refit schedule.
    pub fn schedule(&self) -> RefitSchedule {
        self.schedule
    }

    /// The same settings with another sampler seed.
    pub fn with_seed(&self, seed: u64) -> Self {
        let kriging_seed = seed ^ 0x9e37_79b9_7f4a_7c15;
        Self {
            raw: SamplerConfig {
                seed,
                ..self.raw.clone()
            },
            kriging: self.kriging.with_seed(kriging_seed),
            ..self.clone()
        }
    }

    /// Builds the sampler of [`SamplerConfig::kind`].
    pub fn build(&self) -> Result<Box<dyn Sampler>, SamplingError> {
        Ok(match self.raw.kind {
            SamplerKind::Eigf
            | SamplerKind::Mepe
            | SamplerKind::MiVor
            | SamplerKind::GuidedMiVor
            | SamplerKind::GuidedMiVorU
            | SamplerKind::GuidedMiVorUv
            | SamplerKind::U
            | SamplerKind::Eff
            | SamplerKind::Straddle
            | SamplerKind::Sur
            | SamplerKind::SurBalanced => Box::new(AdaptiveSampler::new(self)?),
            SamplerKind::Tplhd | SamplerKind::RandomLhs => Box::new(OneShotSampler::new(self)?),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_settings_are_named() {
        let c = SamplerConfig::new(SamplerKind::MiVor, &[0.0, 0.0], &[1.0, 1.0], 65);
        assert!(c.clone().validate().is_ok());
        let mut bad = c.clone();
        bad.initial = 1;
        assert!(matches!(
            bad.validate(),
            Err(SamplingError::InvalidConfig {
                parameter: SamplerParameter::Initial,
                ..
            })
        ));
        let mut bad = c.clone();
        bad.mivor.decrease_factor = 0.9;
        assert!(matches!(
            bad.validate(),
            Err(SamplingError::InvalidConfig {
                parameter: SamplerParameter::DecreaseFactor,
                ..
            })
        ));
        let mut bad = c;
        bad.upper = vec![1.0, -1.0];
        assert!(matches!(bad.validate(), Err(SamplingError::Kriging(_))));
    }
}
