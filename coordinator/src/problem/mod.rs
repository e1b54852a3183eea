//! Study problems: the presets P0–P5 of docs/methods.md §1 and custom problems from TOML files, with
//! the sampler, budget and evaluation settings of a study. Validated before anything starts.

use crate::kriging::{FitObjective, Kernel, CLASSIFICATION_LENGTH_SCALE_FLOOR};
use crate::sampling::{SamplerKind, SearchSettings};
use dynamics::eval::EvalSettings;
use dynamics::params::{ParamError, ParamName, RawParams};
use serde::{Deserialize, Serialize};

mod names;
mod presets;
mod record;
mod toml;

pub use self::toml::{from_file, from_toml};
pub use names::{
    default_kernel, fit_objective_name, kernel_name, name_of, parse_crowding, parse_fit_objective,
    parse_kernel, parse_mode, parse_name, parse_nugget, parse_sampler, sampler_name, KrigingNugget,
};
pub use presets::{default_eval, preset, preset_eval, PAPER_SMALL_MU_MAP_STEP};
pub use record::{
    differing_settings, problem_from_json, problem_to_json, ModelRecord, ProblemRecord,
};

/// The quantity a study models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Qoi {
    /// Sticking time: regression.
    StickingTime,
    /// Largest Lyapunov exponent: classification of its sign.
    Lle,
    /// An output of the problem's own model ([`Problem::model`]): regression, or
    /// classification at a level.
    Model,
}

impl Qoi {
    /// Name in files (the serde name).
    pub fn as_str(self) -> &'static str {
        match self {
            Qoi::StickingTime => "sticking_time",
            Qoi::Lle => "lle",
            Qoi::Model => "model",
        }
    }
}

/// What a problem over a model of its own file learns (README, "Your own simulator").
#[derive(Debug, Clone, PartialEq)]
pub struct ModelProblem {
    /// The problem file, absolute: spawned workers read the model from it (`worker serve
    /// --model FILE`), and `resume` reads it again (and refuses a changed model).
    pub path: std::path::PathBuf,
    /// The model: declaration, identity, box and fixed values.
    pub file: worker::model::file::ModelFile,
    /// The output learned.
    pub output: String,
    /// Classification of `output ≥ classify_at`; `None`: regression of `output`.
    pub classify_at: Option<f64>,
}

impl ModelProblem {
    /// Index of the learned output among the model's.
    pub fn output_index(&self) -> Option<usize> {
        self.file
            .spec
            .outputs
            .iter()
            .position(|o| *o == self.output)
    }
}

/// How batches are formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Fixed-size batches, observed in proposal order: the result depends on neither the
    /// number of workers nor their timing or failures.
    Sync,
    /// A new proposal as soon as a worker is free; observations in arrival order.
    Async,
}

/// MiVor's crowding rule (docs/methods.md §6 vs the authors' code).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Crowding {
    /// docs/methods.md §6: crowded within `0.25 S`, replaced by the MIPT point.
    Spec,
    /// The authors' MATLAB code: within `0.35 S`, replaced with probability 0.8 by the cell's
    /// largest-variance point (otherwise MIPT).
    Authors,
}

/// The paper's published figures for a problem (docs/methods.md §8), shown beside ours.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PaperFigures {
    /// Classification: `a_p(LLE ≥ 0)`, `a_p(LLE < 0)` in percent.
    Classification {
        /// `a_p(≥ 0)` (%).
        positive: f64,
        /// `a_p(< 0)` (%).
        negative: f64,
    },
    /// Regression: MAE, RMAE, RMSE, R² at the study's budget.
    Regression {
        /// MAE (s).
        mae: f64,
        /// RMAE.
        rmae: f64,
        /// RMSE (s).
        rmse: f64,
        /// R².
        r2: f64,
    },
}

/// The largest budget of a study (see [`Problem::validate`]).
pub const MAX_BUDGET: usize = 10_000;

/// The most parameters a study varies (its box's 2^d corners are checked).
pub const MAX_DIMENSIONS: usize = 12;

/// Everything a study needs.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Name (a preset's, or the file's).
    pub name: String,
    /// Quantity of interest.
    pub qoi: Qoi,
    /// Varying parameters with their bounds.
    pub vary: Vec<(ParamName, f64, f64)>,
    /// Values of the other parameters.
    pub base: RawParams,
    /// Evaluation settings.
    pub eval: EvalSettings,
    /// Sampler.
    pub sampler: SamplerKind,
    /// Total evaluations.
    pub budget: usize,
    /// Initial TPLHD size.
    pub initial: usize,
    /// Seed of the sampler's random streams.
    pub seed: u64,
    /// Points per synchronous batch.
    pub batch: usize,
    /// Local workers [default: cores].
    pub workers: Option<usize>,
    /// Batch mode.
    pub mode: Mode,
    /// Reference-set size (docs/methods.md §7: 5000 per dimension).
    pub reference_size: usize,
    /// The paper's figures, if any.
    pub paper: Option<PaperFigures>,
    /// MiVor's crowding rule.
    pub crowding: Crowding,
    /// The kriging model: `"rule"` (interpolating, the conditioning nugget of docs/methods.md §4, the
    /// default) or `"estimated"` (regression kriging, the nugget a hyperparameter).
    pub nugget: KrigingNugget,
    /// What the kriging hyperparameter search minimises (default: the likelihood).
    pub fit_objective: FitObjective,
    /// The kriging correlation function (issue 13; [`default_kernel`] per quantity).
    pub kernel: Kernel,
    /// The kriging length scales' floor factor (docs/methods.md §4.4): `None` takes
    /// [`default_length_scale_floor`] (by sampler and dimension); see
    /// [`Problem::length_scale_floor`].
    pub length_scale_floor: Option<f64>,
    /// How EIGF and MEPE maximise their criterion.
    pub search: SearchSettings,
    /// Classification only: end the study before the budget once both classes have been
    /// sampled and the estimated misclassified share of the domain is below this.
    pub stop_at: Option<f64>,
    /// A model of the problem's file instead of the oscillator (`qoi` is then
    /// [`Qoi::Model`], `vary` and `base` are empty and `eval` unused).
    pub model: Option<Box<ModelProblem>>,
}

/// The length-scale floor factor of a study of `sampler` over `dim` inputs unless one is
/// set (docs/methods.md §4.4): [`CLASSIFICATION_LENGTH_SCALE_FLOOR`] for a classification
/// sampler in two or more inputs (issue 27: the collapsed optimum it prevents has one length
/// scale far below the others, which needs two inputs), 0 — the paper's bounds — for one
/// input, EIGF, MEPE and the one-shot designs.
pub fn default_length_scale_floor(sampler: SamplerKind, dim: usize) -> f64 {
    if sampler.classifies() && dim >= 2 {
        CLASSIFICATION_LENGTH_SCALE_FLOOR
    } else {
        0.0
    }
}

/// Why a problem was rejected.
#[derive(Debug, thiserror::Error)]
pub enum ProblemError {
    /// Not a preset name.
    #[error("unknown problem '{name}' (presets: P0, P1, P2, P3, P4, P5)")]
    UnknownPreset {
        /// Name given.
        name: String,
    },
    /// The TOML does not parse or has unknown keys.
    #[error("problem file: {0}")]
    Toml(#[from] ::toml::de::Error),
    /// A parameter name or value is invalid.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// A setting is out of range.
    #[error("problem setting {name}: {reason}")]
    Setting {
        /// Setting.
        name: &'static str,
        /// Rule broken.
        reason: String,
    },
}

pub(crate) fn setting(name: &'static str, reason: impl Into<String>) -> ProblemError {
    ProblemError::Setting {
        name,
        reason: reason.into(),
    }
}

impl Problem {
    /// A custom problem of `qoi` with the study defaults, in one place: no parameter varies
    /// yet, the quantity's evaluation settings, its default sampler (guided MiVor for the
    /// LLE, EIGF for the sticking time) and kernel, 50 evaluations from a 10-point design,
    /// seed 1, synchronous batches of 4, the authors' crowding, the interpolating kriging by
    /// likelihood, the default search, no stopping rule, no paper figures.
    pub fn defaults(qoi: Qoi) -> Self {
        Self {
            name: "custom".into(),
            qoi,
            vary: Vec::new(),
            base: RawParams::default(),
            eval: default_eval(qoi),
            sampler: match qoi {
                Qoi::Lle | Qoi::Model => SamplerKind::GuidedMiVorUv,
                Qoi::StickingTime => SamplerKind::Eigf,
            },
            budget: 50,
            initial: 10,
            seed: 1,
            batch: 4,
            workers: None,
            mode: Mode::Sync,
            reference_size: 10000,
            paper: None,
            crowding: Crowding::Authors,
            nugget: KrigingNugget::Rule,
            fit_objective: FitObjective::Likelihood,
            kernel: default_kernel(qoi),
            length_scale_floor: None,
            search: SearchSettings::default(),
            stop_at: None,
            model: None,
        }
    }

    /// A problem over the model of a problem file: learn `output` (a regression, or the
    /// classification `output ≥ classify_at`) over the file's `[vary]` box, with the study
    /// defaults (guided MiVor or EIGF).
    pub fn of_model(
        path: std::path::PathBuf,
        file: worker::model::file::ModelFile,
        output: String,
        classify_at: Option<f64>,
    ) -> Self {
        let mut p = Self::defaults(Qoi::Model);
        p.name = file.spec.name.clone();
        p.sampler = match classify_at {
            Some(_) => SamplerKind::GuidedMiVorUv,
            None => SamplerKind::Eigf,
        };
        p.reference_size = 5000 * file.vary.len().clamp(1, 3);
        p.model = Some(Box::new(ModelProblem {
            path,
            file,
            output,
            classify_at,
        }));
        p
    }

    /// The length-scale floor factor the study's kriging uses: the one set, or else
    /// [`default_length_scale_floor`].
    pub fn length_scale_floor(&self) -> f64 {
        self.length_scale_floor
            .unwrap_or_else(|| default_length_scale_floor(self.sampler, self.dim()))
    }

    /// Whether the study classifies (the sign of the LLE, or a model's output against its
    /// level) rather than regresses.
    pub fn classifies(&self) -> bool {
        match &self.model {
            Some(m) => m.classify_at.is_some(),
            None => self.qoi == Qoi::Lle,
        }
    }

    /// The level of a classification: the class of a value `y` is `y ≥ threshold`. The
    /// samplers and the surrogate see `y − threshold` (for the LLE, `y − 0`: `y` itself).
    pub fn threshold(&self) -> f64 {
        self.model
            .as_ref()
            .and_then(|m| m.classify_at)
            .unwrap_or(0.0)
    }

    /// The name of the learned quantity: `lle`, `sticking_time` or the model's output.
    pub fn output_name(&self) -> &str {
        match &self.model {
            Some(m) => &m.output,
            None => self.qoi.as_str(),
        }
    }

    /// Names of the varying parameters, in the order of a point's coordinates.
    pub fn names(&self) -> Vec<String> {
        match &self.model {
            Some(m) => m.file.vary.iter().map(|v| v.0.clone()).collect(),
            None => self.vary.iter().map(|v| v.0.as_str().to_owned()).collect(),
        }
    }

    /// Number of varying parameters.
    pub fn dim(&self) -> usize {
        match &self.model {
            Some(m) => m.file.vary.len(),
            None => self.vary.len(),
        }
    }

    /// Checks every rule; called by the constructors, and again after command-line overrides.
    pub fn validate(&self) -> Result<(), ProblemError> {
        if self.dim() == 0 {
            return Err(setting("vary", "at least one parameter must vary"));
        }
        // The name becomes a directory name (studies/NAME-…) and a file name (caches).
        let name_ok = !self.name.is_empty()
            && self.name.chars().count() <= 64
            && !self.name.starts_with('.')
            && !self
                .name
                .chars()
                .any(|c| c == '/' || c == '\\' || c.is_control());
        if !name_ok {
            return Err(setting(
                "name",
                format!(
                    "{:?} must be 1-64 characters without '/', '\\', control characters or a \
                     leading '.' (it names the study folder)",
                    self.name
                ),
            ));
        }
        match &self.model {
            Some(m) => self.validate_model(m)?,
            None => self.validate_oscillator()?,
        }
        self.validate_study()
    }

    /// The rules of a model's problem: its kind, its output and level, its box.
    fn validate_model(&self, m: &ModelProblem) -> Result<(), ProblemError> {
        if self.qoi != Qoi::Model || !self.vary.is_empty() {
            return Err(setting(
                "model",
                "a model's problem varies the model's parameters only",
            ));
        }
        if m.output_index().is_none() {
            return Err(setting(
                "learn.output",
                format!(
                    "{:?} is not an output of model {} (outputs: {})",
                    m.output,
                    m.file.spec.name,
                    m.file.spec.outputs.join(", ")
                ),
            ));
        }
        if let Some(c) = m.classify_at {
            if !c.is_finite() {
                return Err(setting("learn.classify_at", format!("{c} is not finite")));
            }
        }
        let d = m.file.vary.len();
        if d > MAX_DIMENSIONS {
            return Err(setting(
                "vary",
                format!("{d} parameters vary; at most {MAX_DIMENSIONS}"),
            ));
        }
        if !self.classifies() && self.sampler.classifies() {
            return Err(setting(
                "sampler",
                format!(
                    "{} classifies; this problem has no learn.classify_at, so it needs a \
                     regression sampler (eigf, mepe) or a one-shot design (tplhd, random)",
                    crate::problem::sampler_name(self.sampler)
                ),
            ));
        }
        Ok(())
    }

    /// The rules of an oscillator problem: its settings, its box and every corner of it.
    fn validate_oscillator(&self) -> Result<(), ProblemError> {
        if self.qoi == Qoi::Model {
            return Err(setting("qoi", "\"model\" needs a [model] table"));
        }
        // The settings first: the per-point checks below use them.
        self.eval
            .validate()
            .map_err(|e| setting("evaluation", e.to_string()))?;
        for (name, v) in [
            ("rtol", self.eval.solver.rtol),
            ("atol", self.eval.solver.atol),
        ] {
            // The oscillator's states are of order 0.1–1: a larger tolerance accepts any step.
            if v > 1e-2 {
                return Err(setting(
                    "evaluation",
                    format!("{name} = {v} must be at most 0.01 for the oscillator"),
                ));
            }
        }
        let mut seen = std::collections::HashSet::new();
        for &(n, lo, hi) in &self.vary {
            if !seen.insert(n) {
                return Err(setting("vary", format!("{n} appears twice")));
            }
            if matches!(n, ParamName::ZMax | ParamName::ZBa | ParamName::ZBaRatio) {
                return Err(setting("vary", format!("{n} cannot vary in a study")));
            }
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(setting(
                    "vary",
                    format!("{n}: bounds [{lo}, {hi}] must be finite with lower < upper"),
                ));
            }
            // Both ends must be valid model parameters.
            for v in [lo, hi] {
                let mut r = self.base.clone();
                r.set(n, v);
                r.check()?;
            }
        }
        self.base.check()?;
        // Every corner of the box: the joint rules (K2 < 0 needs K1 > 0) and the time scales
        // (√(K/M), √(σ0 N0/M), Ω) are extreme at corners, so a box whose corners pass has no
        // point that a rule or the step budget would refuse in the middle of a study.
        let d = self.vary.len();
        if d > MAX_DIMENSIONS {
            return Err(setting(
                "vary",
                format!("{d} parameters vary; at most {MAX_DIMENSIONS}"),
            ));
        }
        for corner in 0..1usize << d {
            let x: Vec<f64> = self
                .vary
                .iter()
                .enumerate()
                .map(|(j, &(_, lo, hi))| if corner >> j & 1 == 1 { hi } else { lo })
                .collect();
            let at = || {
                self.vary
                    .iter()
                    .zip(&x)
                    .map(|((n, _, _), v)| format!("{n} = {v}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let p = self
                .params_at(&x)
                .map_err(|e| setting("vary", format!("the corner {}: {e}", at())))?;
            dynamics::eval::check_stiffness(&p, &self.eval)
                .map_err(|e| setting("vary", format!("the corner {}: {e}", at())))?;
        }
        if self.qoi == Qoi::Lle && self.eval.lyapunov.is_none() {
            return Err(setting(
                "evaluation",
                "an LLE study needs the Lyapunov estimate",
            ));
        }
        if let Some(l) = &self.eval.lyapunov {
            if l.method == dynamics::lyapunov::Method::Tangent {
                return Err(setting(
                    "evaluation",
                    "the oscillator has no analytic Jacobian: use the perturbation method",
                ));
            }
        }
        if self.qoi == Qoi::StickingTime && self.sampler.classifies() {
            return Err(setting(
                "sampler",
                format!(
                    "{} classifies by the sign of the LLE; a sticking-time problem needs a \
                     regression sampler (eigf, mepe) or a one-shot design (tplhd, random)",
                    crate::problem::sampler_name(self.sampler)
                ),
            ));
        }
        Ok(())
    }

    /// The rules of the study settings, whatever the model.
    fn validate_study(&self) -> Result<(), ProblemError> {
        if self.budget > MAX_BUDGET {
            return Err(setting(
                "budget",
                format!(
                    "{} exceeds the limit of {MAX_BUDGET} samples (every refit factorises an \
                     n × n kriging matrix: 10⁴ samples cost about 10¹² operations each)",
                    self.budget
                ),
            ));
        }
        if self.initial < 2 {
            return Err(setting("initial", "needs at least 2 points"));
        }
        if self.budget < self.initial {
            return Err(setting(
                "budget",
                format!(
                    "{} is below the initial design of {}",
                    self.budget, self.initial
                ),
            ));
        }
        if self.batch == 0 {
            return Err(setting("batch", "must be at least 1"));
        }
        if self
            .workers
            .is_some_and(|w| w > protocol::transport::MAX_WORKERS)
        {
            return Err(setting("workers", "too many"));
        }
        if let Some(t) = self.stop_at {
            if !self.classifies() {
                return Err(setting(
                    "stop_at",
                    "the misclassified-share stopping rule needs a classification study",
                ));
            }
            if !(t > 0.0 && t < 0.5) {
                return Err(setting("stop_at", format!("{t} must lie in (0, 0.5)")));
            }
        }
        if let Some(f) = self.length_scale_floor {
            if !crate::kriging::LENGTH_SCALE_FLOOR_RANGE.contains(&f) {
                return Err(setting(
                    "length_scale_floor",
                    format!("{f} must lie in [0, 1] (0: the paper's bounds)"),
                ));
            }
        }
        if self.reference_size < 2 {
            return Err(setting("reference_size", "must be at least 2"));
        }
        let s = &self.search;
        if s.candidates_per_dim == 0 {
            return Err(setting("search.candidates_per_dim", "must be at least 1"));
        }
        if s.local_starts > s.candidates_per_dim * self.dim() {
            return Err(setting(
                "search.local_starts",
                "cannot exceed the number of candidates (candidates_per_dim × dimensions)",
            ));
        }
        if s.local_evaluations > 1_000_000 {
            return Err(setting("search.local_evaluations", "at most 1 000 000"));
        }
        Ok(())
    }

    /// Lower bounds of the varying parameters.
    pub fn lower(&self) -> Vec<f64> {
        match &self.model {
            Some(m) => m.file.vary.iter().map(|v| v.1).collect(),
            None => self.vary.iter().map(|v| v.1).collect(),
        }
    }

    /// Upper bounds of the varying parameters.
    pub fn upper(&self) -> Vec<f64> {
        match &self.model {
            Some(m) => m.file.vary.iter().map(|v| v.2).collect(),
            None => self.vary.iter().map(|v| v.2).collect(),
        }
    }

    /// The full parameter set at a point of the box.
    pub fn params_at(&self, x: &[f64]) -> Result<dynamics::params::Params, ParamError> {
        let mut r = self.base.clone();
        for (&(n, _, _), &v) in self.vary.iter().zip(x) {
            r.set(n, v);
        }
        r.check()
    }

    /// A canonical description of everything that determines reference values: varying
    /// parameters and bounds, fixed parameters, evaluation settings. Hashed for caches.
    /// A model's key has its identity (name and fingerprint), its box and fixed values
    /// instead: the reference grid holds every output, whichever the study learns.
    pub fn reference_key(&self, size: usize) -> String {
        if let Some(m) = &self.model {
            let f = &m.file;
            let mut s = format!(
                "model={}:{:016x};size={size};vary=",
                f.id.name, f.id.fingerprint
            );
            for (n, lo, hi) in &f.vary {
                s.push_str(&format!("{n}:{lo:e}:{hi:e},"));
            }
            s.push_str(";fixed=");
            for (n, v) in &f.fixed {
                s.push_str(&format!("{n}={v:e},"));
            }
            return s;
        }
        let mut s = format!("qoi={};size={size};vary=", self.qoi.as_str());
        for (n, lo, hi) in &self.vary {
            s.push_str(&format!("{n}:{lo:e}:{hi:e},"));
        }
        s.push_str(";fixed=");
        for n in ParamName::ALL {
            if let Some(v) = self.base.get(n) {
                s.push_str(&format!("{n}={v:e},"));
            }
        }
        s.push_str(&format!(
            ";eval={:?}",
            worker::wire::settings_to_wire(&self.eval)
        ));
        // The arithmetic of the values (issue 26): a set of other numerics is another set.
        s.push_str(&format!(";numerics={}", dynamics::NUMERICS));
        s
    }
}

/// FNV-1a, 64 bit: a hash that is stable across builds and platforms (unlike std's).
pub fn fnv1a(text: &str) -> u64 {
    protocol::fnv::hash(text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kriging::Nugget;

    #[test]
    fn presets_follow_the_spec_table() {
        let p2 = preset("P2").unwrap();
        assert_eq!(
            p2.vary,
            vec![(ParamName::K1, 0.5, 1.0), (ParamName::K2, 0.0, 0.5)]
        );
        assert_eq!(p2.base.get(ParamName::Omega), Some(0.6));
        assert_eq!((p2.budget, p2.initial, p2.reference_size), (65, 10, 10000));
        let p5 = preset("p5").unwrap();
        assert_eq!(p5.vary.len(), 3);
        assert_eq!(p5.base.get(ParamName::K1), Some(1.0));
        assert_eq!(preset("P0").unwrap().qoi, Qoi::StickingTime);
        assert!(preset("P9")
            .unwrap_err()
            .to_string()
            .contains("unknown problem 'P9'"));
        for name in ["P0", "P1", "P2", "P3", "P4", "P5"] {
            preset(name).unwrap();
        }
    }

    /// Issue 23, item 7: nonsense that was accepted silently, each refused naming its cause.
    #[test]
    fn nonsense_problem_files_are_refused() {
        let base = "qoi = \"lle\"\n[vary]\nK2 = [0.0, 0.4]\n";
        for (text, cause) in [
            (
                "qoi = \"lle\"\n[vary]\nK1 = [0.5, 0.7, 1.0]\n",
                "exactly two numbers",
            ),
            ("qoi = \"lle\"\n[vary]\nK1 = [0.5]\n", "exactly two numbers"),
            (
                &format!("{base}[evaluation]\nwindow = [150, 200, 250]\n"),
                "exactly two numbers",
            ),
            (
                &format!("{base}[fixed]\nOmega = 0.6\n\"Ω\" = 0.7\n"),
                "given twice",
            ),
            (
                &format!("{base}[study]\nbudget = 1000000000000\n"),
                "exceeds the limit",
            ),
            (
                "qoi = \"sticking_time\"\n[vary]\nK2 = [0.0, 0.4]\n[study]\nsampler = \"mivor\"\n",
                "needs a regression sampler",
            ),
            (&format!("{base}[fixed]\nK2 = 1e29\n"), "K2"),
            (
                "qoi = \"lle\"\n[vary]\nK2 = [1e28, 1e29]\n",
                "fastest period",
            ),
            (&format!("name = \"../up\"\n{base}"), "name"),
            (&format!("{base}[evaluation]\natol = 1\n"), "atol"),
        ] {
            let e = match from_toml(text) {
                Ok(p) => p.validate().map(|_| ()).unwrap_err().to_string(),
                Err(e) => format!("{e:#}"),
            };
            assert!(e.contains(cause), "{text}: {e}");
        }
    }

    #[test]
    fn toml_problems_and_their_errors() {
        let p = from_toml(
            "name = \"mine\"\nqoi = \"lle\"\n[vary]\nK2 = [0.0, 0.4]\n[fixed]\nOmega = 0.7\nK1 = 1.0\n\
             [study]\nsampler = \"mivor\"\nbudget = 30\ninitial = 6\nseed = 9\n",
        )
        .unwrap();
        assert_eq!(p.vary, vec![(ParamName::K2, 0.0, 0.4)]);
        assert_eq!((p.budget, p.initial, p.seed), (30, 6, 9));
        assert_eq!(p.base.get(ParamName::Omega), Some(0.7));
        assert_eq!(p.search, SearchSettings::default());
        let q = from_toml(
            "preset = \"P0\"\n[search]\ncandidates_per_dim = 50\nlocal_starts = 1\nvertex_seeds = false\n",
        )
        .unwrap();
        let want = SearchSettings {
            candidates_per_dim: 50,
            local_starts: 1,
            vertex_seeds: false,
            ..SearchSettings::default()
        };
        assert_eq!(q.search, want);
        assert_eq!(q.nugget, KrigingNugget::Rule);
        assert_eq!(q.fit_objective, FitObjective::Likelihood);
        let k = from_toml(
            "preset = \"P0\"\n[study]\nnugget = \"estimated\"\nfit_objective = \"loo\"\n",
        )
        .unwrap();
        assert_eq!(k.nugget.setting(), Nugget::estimated());
        assert_eq!(k.fit_objective, FitObjective::LeaveOneOut);
        // The kernel: the radial Matérn 3/2 unless named; every name round-trips.
        assert_eq!(q.kernel, crate::kriging::Kernel::Matern32Radial);
        assert_eq!(p.kernel, crate::kriging::Kernel::Matern32Radial);
        for kernel in [
            Kernel::Matern32,
            Kernel::Matern32Radial,
            Kernel::Matern52,
            Kernel::SquaredExponential,
        ] {
            let name = kernel_name(kernel);
            let k = from_toml(&format!("preset = \"P0\"\n[study]\nkernel = \"{name}\"\n")).unwrap();
            assert_eq!(k.kernel, kernel);
            assert_eq!(kernel_name(kernel), name);
        }
        // The length-scale floor: the classification default for a classification sampler,
        // the paper's bounds for EIGF, the one set otherwise.
        let p2 = from_toml("preset = \"P2\"\n").unwrap();
        assert_eq!(p2.length_scale_floor(), CLASSIFICATION_LENGTH_SCALE_FLOOR);
        let p1 = from_toml("preset = \"P1\"\n").unwrap();
        assert_eq!(
            p1.length_scale_floor(),
            0.0,
            "one input: the paper's bounds"
        );
        assert_eq!(q.length_scale_floor(), 0.0);
        let off = from_toml("preset = \"P2\"\n[study]\nlength_scale_floor = 0\n").unwrap();
        assert_eq!(off.length_scale_floor(), 0.0);
        let set = from_toml("preset = \"P0\"\n[study]\nlength_scale_floor = 0.5\n").unwrap();
        assert_eq!(set.length_scale_floor(), 0.5);
        let bad = [
            (
                "preset = \"P2\"\n[study]\nlength_scale_floor = 1.5\n",
                "length_scale_floor",
            ),
            (
                "preset = \"P2\"\n[study]\nlength_scale_floor = -0.1\n",
                "length_scale_floor",
            ),
            (
                "qoi = \"lle\"\n[vary]\nK2 = [0, 0.5]\n[fixed]\nK2 = 0.3\n",
                "K2 is in both [vary] and [fixed]",
            ),
            (
                "qoi = \"lle\"\n[vary]\nmu_k = [0.1, 0.2]\n\"μk\" = [0.1, 0.3]\n",
                "mu_k is listed twice",
            ),
            (
                "preset = \"P0\"\n[study]\nnugget = \"big\"\n",
                "nugget: 'big': unknown variant `big`, expected `rule` or `estimated`",
            ),
            (
                "preset = \"P0\"\n[study]\nfit_objective = \"cv\"\n",
                "'cv': unknown variant `cv`, expected `likelihood` or `loo`",
            ),
            (
                "preset = \"P0\"\n[study]\nkernel = \"rbf\"\n",
                "'rbf': unknown variant `rbf`, expected one of `matern32`, `matern52`",
            ),
            (
                "preset = \"P0\"\n[search]\nlocal_starts = 101\ncandidates_per_dim = 50\n",
                "search.local_starts",
            ),
            (
                "preset = \"P0\"\n[search]\nseeds = 1\n",
                "unknown field `seeds`",
            ),
            (
                "preset = \"P0\"\n[search]\ncandidates_per_dim = 0\n",
                "search.candidates_per_dim",
            ),
            ("preset = \"P2\"\nbogus = 1\n", "unknown field `bogus`"),
            (
                "preset = \"P2\"\n[study]\nbudget = 5\n",
                "below the initial design",
            ),
            (
                "qoi = \"lle\"\n[vary]\nK3 = [0, 1]\n",
                "unknown parameter 'K3'",
            ),
            ("qoi = \"lle\"\n[vary]\nK1 = [1, 0.5]\n", "lower < upper"),
            (
                "qoi = \"lle\"\n[vary]\nM = [-1, 1]\n",
                "parameter M must be > 0",
            ),
            (
                "preset = \"P2\"\n[study]\nsampler = \"magic\"\n",
                "'magic': unknown variant `magic`, expected one of `eigf`",
            ),
            (
                "preset = \"P2\"\n[study]\nmode = \"fast\"\n",
                "expected `sync` or `async`",
            ),
            ("preset = \"P2\"\n[evaluation]\nrtol = 2\n", "rtol"),
            ("preset = \"P2\"\n[study]\nstop_at = 0.7\n", "stop_at"),
            (
                "preset = \"P0\"\n[study]\nstop_at = 0.01\n",
                "classification",
            ),
            (
                "preset = \"P0\"\n[evaluation]\ndelta = 1e-6\n",
                "sticking-time study",
            ),
            (
                "preset = \"P1\"\n[evaluation]\nlle_method = \"wolf\"\n",
                "'wolf' is not paper, perturbation or tangent",
            ),
            (
                "preset = \"P1\"\n[evaluation]\nlle_method = \"perturbation\"\nmap_step = 0.01\n",
                "map_step",
            ),
            (
                "preset = \"P1\"\n[evaluation]\nmap_step = 0.0\n",
                "map_step",
            ),
            (
                "preset = \"P1\"\n[evaluation]\nlle_method = \"tangent\"\n",
                "no analytic Jacobian",
            ),
        ];
        for (text, msg) in bad {
            let e = from_toml(text).unwrap_err().to_string();
            assert!(e.contains(msg), "{text:?}: '{e}' lacks '{msg}'");
        }
    }

    #[test]
    fn presets_use_the_paper_estimator_and_files_can_choose() {
        use dynamics::lyapunov::{LyapunovSettings, Method};
        for name in ["P1", "P2", "P3", "P4", "P5"] {
            let p = preset(name).unwrap();
            let mut want = LyapunovSettings::paper();
            if name == "P3" || name == "P5" {
                want.method = Method::AxisJacobian {
                    delta: 1e-4,
                    step: 0.0025,
                };
            }
            assert_eq!(p.eval.lyapunov, Some(want), "{name}");
            assert_eq!(p.crowding, Crowding::Authors, "{name}");
        }
        assert_eq!(preset("P0").unwrap().eval.lyapunov, None);
        let p =
            from_toml("preset = \"P2\"\n[evaluation]\nlle_method = \"perturbation\"\n").unwrap();
        assert_eq!(p.eval.lyapunov, Some(LyapunovSettings::perturbation()));
        let p =
            from_toml("preset = \"P2\"\n[evaluation]\ndelta = 2e-4\nmap_step = 0.0025\n").unwrap();
        let l = p.eval.lyapunov.unwrap();
        assert_eq!(
            l.method,
            Method::AxisJacobian {
                delta: 2e-4,
                step: 0.0025
            }
        );
        assert_eq!(l.t_average, LyapunovSettings::paper().t_average);
        // A custom problem defaults to the better-converged small-δ estimator.
        let c = from_toml("qoi = \"lle\"\n[vary]\nK2 = [0.0, 0.4]\n").unwrap();
        assert_eq!(c.eval.lyapunov, Some(LyapunovSettings::perturbation()));
        let c = from_toml(
            "qoi = \"lle\"\n[vary]\nK2 = [0.0, 0.4]\n[evaluation]\nlle_method = \"paper\"\n",
        )
        .unwrap();
        assert_eq!(c.eval.lyapunov, Some(LyapunovSettings::paper()));
        // The estimator is part of the reference key.
        let a = preset("P2").unwrap();
        let mut b = a.clone();
        b.eval.lyapunov = Some(LyapunovSettings::perturbation());
        assert_ne!(fnv1a(&a.reference_key(100)), fnv1a(&b.reference_key(100)));
        let mut c = a.clone();
        if let Some(l) = c.eval.lyapunov.as_mut() {
            l.method = Method::AxisJacobian {
                delta: 1e-4,
                step: 0.0025,
            };
        }
        assert_ne!(fnv1a(&a.reference_key(100)), fnv1a(&c.reference_key(100)));
    }

    /// The reference sets shipped under `data/reference` for the perturbation-estimator
    /// variants were computed before protocol version 2 renamed the estimator field of the
    /// settings (`delta: Some(δ)` → `method: Perturbation { delta: δ }`), under the names
    /// P1-5000-ac89ef85ef04301a, P2-10000-5f91f52b0312772a and P2z-10000-8ad10e67c7754bd4.
    /// Those hashes of the old spelling of today's settings prove that the renamed files
    /// hold values computed with exactly the settings of these problem files.
    #[test]
    fn renamed_perturbation_references_hold_these_settings() {
        for (text, size, old) in [
            (
                include_str!("../../../docs/p1-perturbation.toml"),
                5000,
                0xac89ef85ef04301a_u64,
            ),
            (
                include_str!("../../../docs/p2-perturbation.toml"),
                10000,
                0x5f91f52b0312772a,
            ),
            (
                include_str!("../../../docs/p2z.toml"),
                10000,
                0x8ad10e67c7754bd4,
            ),
        ] {
            let p = from_toml(text).unwrap();
            let key = p.reference_key(size);
            // Before issue 26 the key had no numerics; before protocol 2 the estimator was
            // spelt by its δ alone.
            let legacy = key
                .replace(";numerics=2", "")
                .replace("method: Perturbation { delta: 1e-6 }", "delta: Some(1e-6)");
            assert_ne!(key, legacy, "{}", p.name);
            assert_eq!(fnv1a(&legacy), old, "{}: {legacy}", p.name);
        }
    }

    /// A problem over a model of its file (issue 25): defaults from `[learn]`, the study
    /// settings as for the oscillator, the identity in the reference key; each misuse refused
    /// naming its cause.
    #[test]
    fn model_problems_and_their_errors() {
        let dir = std::env::temp_dir().join(format!("stickslip-mp-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("m.py"), "print('a model')\n").unwrap();
        let model = "[model]\ncommand = [\"python3\", \"m.py\"]\noutputs = [\"f\", \"g\"]\n\
                     [vary]\nx = [0, 1]\ny = [-1, 1]\n[fixed]\nz = 2\n";
        let read = |name: &str, text: &str| {
            let path = dir.join(name);
            std::fs::write(&path, text).unwrap();
            from_file(&path)
        };
        let p = read(
            "a.toml",
            &format!("{model}[learn]\noutput = \"g\"\nclassify_at = 0.5\n[study]\nbudget = 20\n"),
        )
        .unwrap();
        assert_eq!(
            (p.qoi, p.classifies(), p.threshold()),
            (Qoi::Model, true, 0.5)
        );
        assert_eq!(
            (p.output_name(), p.names()),
            ("g", vec!["x".into(), "y".into()])
        );
        assert_eq!((p.lower(), p.upper()), (vec![0.0, -1.0], vec![1.0, 1.0]));
        assert_eq!(
            (p.sampler, p.budget, p.name.as_str()),
            (SamplerKind::GuidedMiVorUv, 20, "a")
        );
        let m = p.model.as_ref().unwrap();
        assert_eq!(m.file.vector(&[0.25, 0.5]), vec![0.25, 0.5, 2.0]);
        // The journal record gives the problem back; the key names the model's identity.
        assert_eq!(problem_from_json(&problem_to_json(&p)).unwrap(), p);
        let key = p.reference_key(100);
        assert!(
            key.starts_with(&format!("model=a:{:016x};", m.file.id.fingerprint)),
            "{key}"
        );
        let r = read("a.toml", &format!("{model}[learn]\noutput = \"f\"\n")).unwrap();
        assert_eq!((r.classifies(), r.sampler), (false, SamplerKind::Eigf));
        // The key does not depend on what is learned: one reference grid serves every output.
        assert_eq!(r.reference_key(100), key);
        for (text, cause) in [
            (model.to_string(), "2 outputs (f, g): name the one to learn"),
            (
                format!("{model}[learn]\noutput = \"h\"\n"),
                "\"h\" is not an output of model",
            ),
            (
                format!("{model}[learn]\noutput = \"f\"\n[study]\nsampler = \"mivor\"\n"),
                "mivor classifies; this problem has no learn.classify_at",
            ),
            (
                format!("{model}[learn]\noutput = \"f\"\n[study]\nstop_at = 0.01\n"),
                "needs a classification study",
            ),
            (
                format!("{model}[learn]\noutput = \"f\"\nclassify_at = nan\n"),
                "learn.classify_at: NaN is not finite",
            ),
            (
                format!("{model}[learn]\noutput = \"f\"\n[evaluation]\nrtol = 1e-6\n"),
                "[evaluation] is for the oscillator",
            ),
            (
                format!("qoi = \"lle\"\n{model}"),
                "qoi is for the oscillator",
            ),
            (
                format!("{model}[learn]\nlevel = 3\n"),
                "unknown field `level`",
            ),
        ] {
            let e = read("bad.toml", &text).unwrap_err().to_string();
            assert!(e.contains(cause), "{text}: {e}");
        }
        // [learn] without a model, and a model from text alone.
        let e = from_toml("preset = \"P1\"\n[learn]\noutput = \"lle\"\n").unwrap_err();
        assert!(
            e.to_string()
                .contains("[learn] is for a problem over a [model]"),
            "{e}"
        );
        let e = from_toml(model).unwrap_err();
        assert!(e.to_string().contains("read from its file"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn reference_keys_change_with_what_matters() {
        let a = preset("P2").unwrap();
        let mut b = a.clone();
        b.eval.solver.rtol = 1e-8;
        assert_ne!(fnv1a(&a.reference_key(100)), fnv1a(&b.reference_key(100)));
        let mut c = a.clone();
        c.budget = 99; // study settings do not change reference values
        assert_eq!(fnv1a(&a.reference_key(100)), fnv1a(&c.reference_key(100)));
        assert_ne!(fnv1a(&a.reference_key(100)), fnv1a(&a.reference_key(200)));
    }
}
