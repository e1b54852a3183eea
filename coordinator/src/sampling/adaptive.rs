//! The adaptive samplers EIGF, MEPE, MiVor (plain and guided), the contour rules (U, EFF,
//! straddle) and SUR behind
//! one ask/tell object: a TPLHD start,
//! then one criterion step per proposed point, batched by the kriging believer.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::contour::{contour_search, ContourRule};
use super::eigf::{NearestRule, NearestScorer};
use super::mivor::{Guide, MiVor, MiVorStats};
use super::sur::{sur_search, INTEGRATION_PER_DIM};
use super::voronoi::{corners, vertices};
use super::{
    check_point, maximise, mepe_alpha, random_lhs_unit, MepeSettings, Sampler, SamplerKind,
    SamplingError, SearchOutcome, SearchSettings, Surrogate, ValidSamplerConfig,
};
use crate::kriging::Kriging;
use crate::tplhd::tplhd;

/// The criterion and its state.
#[derive(Debug, Clone)]
enum Rule {
    Eigf,
    Mepe {
        alpha: f64,
        settings: MepeSettings,
    },
    MiVor {
        mivor: MiVor,
        guided: bool,
    },
    Contour(ContourRule),
    /// SUR over a fixed integration set (normalised, row-major), of the plain or the
    /// class-balanced misclassification loss.
    Sur {
        integration: Vec<f64>,
        balanced: bool,
    },
}

/// EIGF, MEPE or MiVor as an ask/tell sampler (see the [module docs](super)).
///
/// Before the first fit it hands out the initial TPLHD; afterwards each proposed point is one
/// step of the method on a copy of the model into which the pending points and the points
/// already chosen for this batch were believed (kriging believer, hyperparameters fixed).
#[derive(Debug, Clone)]
pub struct AdaptiveSampler {
    kind: SamplerKind,
    surrogate: Surrogate,
    design: Vec<Vec<f64>>,
    issued: usize,
    rule: Rule,
    search: SearchSettings,
    min_separation: f64,
    rng: ChaCha8Rng,
}

impl AdaptiveSampler {
    /// Builds the sampler of `config.kind` (EIGF, MEPE or MiVor).
    pub fn new(config: &ValidSamplerConfig) -> Result<Self, SamplingError> {
        let raw = config.get();
        let rule = match raw.kind {
            SamplerKind::Eigf => Rule::Eigf,
            SamplerKind::Mepe => Rule::Mepe {
                alpha: raw.mepe.initial_alpha,
                settings: raw.mepe,
            },
            SamplerKind::MiVor => Rule::MiVor {
                mivor: MiVor::new(raw.mivor),
                guided: false,
            },
            SamplerKind::GuidedMiVor => Rule::MiVor {
                mivor: MiVor::new(raw.mivor),
                guided: true,
            },
            SamplerKind::GuidedMiVorU | SamplerKind::GuidedMiVorUv => {
                let mivor = MiVor::new(raw.mivor).crowded_by(ContourRule::U);
                // In one input the variance step stays: sending it to U cost P1 2.2 and 3.1
                // points in bench-classify (seeds 1–20 and 41–60;
                // docs/classification-sampling.md).
                let uv = raw.kind == SamplerKind::GuidedMiVorUv && raw.lower.len() >= 2;
                Rule::MiVor {
                    mivor: if uv {
                        mivor.variance_by(ContourRule::U)
                    } else {
                        mivor
                    },
                    guided: true,
                }
            }
            SamplerKind::U => Rule::Contour(ContourRule::U),
            SamplerKind::Eff => Rule::Contour(ContourRule::Eff),
            SamplerKind::Straddle => Rule::Contour(ContourRule::Straddle),
            SamplerKind::Sur | SamplerKind::SurBalanced => {
                let d = raw.lower.len();
                // Its own stream, so that the integration set does not shift the search's.
                let mut rng = ChaCha8Rng::seed_from_u64(raw.seed ^ 0x5352_5F49_4E54_4547);
                Rule::Sur {
                    integration: random_lhs_unit(INTEGRATION_PER_DIM * d, d, &mut rng),
                    balanced: raw.kind == SamplerKind::SurBalanced,
                }
            }
            SamplerKind::Tplhd | SamplerKind::RandomLhs => {
                return Err(SamplingError::WrongKind { kind: raw.kind })
            }
        };
        let dom = config.domain();
        Ok(Self {
            kind: raw.kind,
            surrogate: Surrogate::new(
                dom.clone(),
                config.kriging().clone(),
                config.schedule(),
                raw.initial,
            ),
            design: tplhd(raw.initial, dom.lower(), &dom.upper())?,
            issued: 0,
            rule,
            search: raw.search,
            min_separation: raw.min_separation,
            rng: ChaCha8Rng::seed_from_u64(raw.seed),
        })
    }

    /// MEPE's current `α` (`None` for other samplers).
    pub fn mepe_alpha(&self) -> Option<f64> {
        match self.rule {
            Rule::Mepe { alpha, .. } => Some(alpha),
            _ => None,
        }
    }

    /// MiVor's (or the guided MiVor's) current exploration rate and move counts (`None` for
    /// other samplers).
    pub fn mivor_state(&self) -> Option<(f64, MiVorStats)> {
        match &self.rule {
            Rule::MiVor { mivor: m, .. } => Some((m.exploration_rate(), m.stats)),
            _ => None,
        }
    }

    fn nearest_rule(&self) -> Option<NearestRule> {
        match self.rule {
            Rule::Eigf => Some(NearestRule::Eigf),
            Rule::Mepe { alpha, .. } => Some(NearestRule::Mepe { alpha }),
            Rule::MiVor { .. } | Rule::Contour(_) | Rule::Sur { .. } => None,
        }
    }

    /// One step of the method on `model`, in normalised coordinates.
    fn step(&mut self, model: &Kriging) -> Result<Vec<f64>, SamplingError> {
        let rule = match &mut self.rule {
            Rule::Eigf => NearestRule::Eigf,
            Rule::Mepe { alpha, .. } => NearestRule::Mepe { alpha: *alpha },
            Rule::MiVor { mivor, guided } => {
                let (search, min_sep) = (self.search, self.min_separation);
                let mut contour = |rule, rng: &mut ChaCha8Rng| {
                    Ok(contour_search(model, rule, &search, min_sep, rng)?.point)
                };
                let guide: Option<&mut Guide<'_, ChaCha8Rng>> = match guided {
                    true => Some(&mut contour),
                    false => None,
                };
                return Ok(mivor.pick(model, min_sep, &mut self.rng, guide)?.0);
            }
            Rule::Sur {
                integration,
                balanced,
            } => {
                let weights = if *balanced { None } else { Some((1.0, 1.0)) };
                return Ok(sur_search(
                    model,
                    integration,
                    weights,
                    self.min_separation,
                    &mut self.rng,
                )?
                .point);
            }
            Rule::Contour(c) => {
                let c = *c;
                return Ok(contour_search(
                    model,
                    c,
                    &self.search,
                    self.min_separation,
                    &mut self.rng,
                )?
                .point);
            }
        };
        Ok(search(
            model,
            rule,
            &self.search,
            self.min_separation,
            &mut self.rng,
        )?
        .point)
    }

    /// For EIGF and MEPE: the criterion values the default search and a `factor`-times
    /// larger one (10 × candidates and local starts, independent RNG seeded by `seed`) reach
    /// for the next sequential point on the current model. The sampler's state is unchanged.
    /// `None` for MiVor or before the first fit.
    pub fn search_comparison(
        &self,
        factor: usize,
        seed: u64,
    ) -> Result<Option<(SearchOutcome, SearchOutcome)>, SamplingError> {
        let (Some(rule), Some(model)) = (self.nearest_rule(), self.surrogate.model()) else {
            return Ok(None);
        };
        let mut rng = self.rng.clone();
        let base = search(model, rule, &self.search, self.min_separation, &mut rng)?;
        let mut big_rng = ChaCha8Rng::seed_from_u64(seed);
        let big = search(
            model,
            rule,
            &self.search.scaled(factor),
            self.min_separation,
            &mut big_rng,
        )?;
        Ok(Some((base, big)))
    }
}

/// Global maximisation of EIGF or MEPE on `model`, seeded at the Voronoi vertices.
fn search(
    model: &Kriging,
    rule: NearestRule,
    settings: &SearchSettings,
    min_separation: f64,
    rng: &mut ChaCha8Rng,
) -> Result<SearchOutcome, SamplingError> {
    let scorer = std::cell::RefCell::new(NearestScorer::new(model, rule, min_separation));
    let mut seeds = Vec::new();
    if settings.vertex_seeds {
        seeds = corners(model.dim());
        let v = vertices(model.normalised_samples(), model.dim());
        scorer.borrow_mut().vertex_seeds(&v, &mut seeds)?;
    }
    maximise(
        model.dim(),
        settings,
        rng,
        &seeds,
        |us, out| scorer.borrow_mut().batch(us, out),
        |u| scorer.borrow_mut().single(u),
    )
}

impl Sampler for AdaptiveSampler {
    fn propose(&mut self, k: usize, pending: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, SamplingError> {
        let dom = self.surrogate.domain().clone();
        for p in pending {
            check_point(&dom, p)?;
        }
        if self.issued < self.design.len() {
            let end = (self.issued + k).min(self.design.len());
            let out = self.design[self.issued..end].to_vec();
            self.issued = end;
            return Ok(out);
        }
        let Some(model) = self.surrogate.model() else {
            return Ok(Vec::new());
        };
        if k == 0 {
            return Ok(Vec::new());
        }
        let mut work = model.clone();
        for p in pending {
            work.believe(p)?;
        }
        let mut out = Vec::with_capacity(k);
        for j in 0..k {
            let u = self.step(&work)?;
            let x = dom.denormalise(&u);
            if j + 1 < k {
                work.believe(&x)?;
            }
            out.push(x);
        }
        Ok(out)
    }

    fn observe(&mut self, x: &[f64], y: f64) -> Result<(), SamplingError> {
        // MEPE's e_true needs the previous model's prediction at the new point.
        let previous = match (&self.rule, self.surrogate.model()) {
            (Rule::Mepe { .. }, Some(m)) => {
                check_point(self.surrogate.domain(), x)?;
                Some(m.predict(x)?.mean)
            }
            _ => None,
        };
        self.surrogate.observe(x, y)?;
        if let (Rule::Mepe { alpha, settings }, Some(prev)) = (&mut self.rule, previous) {
            if let Some(model) = self.surrogate.model() {
                let loo = model.loo_errors();
                let e_loo = loo.last().copied().unwrap_or(0.0);
                *alpha = mepe_alpha(settings, (prev - y).abs(), e_loo);
            }
        }
        Ok(())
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
