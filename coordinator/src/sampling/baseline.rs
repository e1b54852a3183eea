//! One-shot baselines: the whole budget as one TPLHD or one seeded random Latin hypercube,
//! handed out in order; the surrogate is fitted once every point is observed.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::{
    check_point, random_lhs, Sampler, SamplerKind, SamplingError, Surrogate, ValidSamplerConfig,
};
use crate::tplhd::tplhd;

/// A fixed design of `budget` points as an ask/tell sampler.
#[derive(Debug, Clone)]
pub struct OneShotSampler {
    kind: SamplerKind,
    design: Vec<Vec<f64>>,
    issued: usize,
    surrogate: Surrogate,
}

impl OneShotSampler {
    /// Builds the design of `config.kind` (TPLHD or random LHS) with `config.budget` points.
    pub fn new(config: &ValidSamplerConfig) -> Result<Self, SamplingError> {
        let raw = config.get();
        let dom = config.domain();
        let design = match raw.kind {
            SamplerKind::Tplhd => tplhd(raw.budget, dom.lower(), &dom.upper())?,
            SamplerKind::RandomLhs => {
                random_lhs(raw.budget, dom, &mut ChaCha8Rng::seed_from_u64(raw.seed))
            }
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
            | SamplerKind::SurBalanced => return Err(SamplingError::WrongKind { kind: raw.kind }),
        };
        Ok(Self {
            kind: raw.kind,
            surrogate: Surrogate::new(
                dom.clone(),
                config.kriging().clone(),
                config.schedule(),
                raw.budget,
            ),
            design,
            issued: 0,
        })
    }

    /// The whole design.
    pub fn design(&self) -> &[Vec<f64>] {
        &self.design
    }
}

impl Sampler for OneShotSampler {
    fn propose(&mut self, k: usize, _pending: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, SamplingError> {
        let end = (self.issued + k).min(self.design.len());
        let out = self.design[self.issued..end].to_vec();
        self.issued = end;
        Ok(out)
    }

    fn observe(&mut self, x: &[f64], y: f64) -> Result<(), SamplingError> {
        self.surrogate.observe(x, y)
    }

    fn failed(&mut self, x: &[f64]) -> Result<(), SamplingError> {
        check_point(self.surrogate.domain(), x)?;
        self.surrogate.forgo()
    }

    fn surrogate(&self) -> &Surrogate {
        &self.surrogate
    }

    fn kind(&self) -> SamplerKind {
        self.kind
    }
}
