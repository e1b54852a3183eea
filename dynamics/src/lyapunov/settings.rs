//! What an estimate is asked to do: the exponents wanted, the Jacobian estimate, times,
//! blocks, early stop, step-size control; their checks; the errors of an estimate.

use crate::ode::OdeError;

use super::{map, LyapunovEstimate, MAX_TANGENT_DIM};

/// Which exponents to compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Only `λ1`: one frame column (two perturbed trajectories).
    Largest,
    /// All `n` exponents (`2n` perturbed trajectories).
    Spectrum,
}

/// How the linearised flow along the frame is obtained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Central differences of perturbed trajectories `x ± δ q_j`.
    Perturbation {
        /// Perturbation size `δ` (Euclidean norm of the state offset).
        delta: f64,
    },
    /// Variational equations `Φ' = J(t, x) Φ` with the system's analytic Jacobian.
    Tangent,
    /// The paper's estimator (module `map`): the one-step map of classical RK4 with fixed
    /// step `step`, its Jacobian by central differences along the coordinate axes with
    /// perturbation `delta` on every component, Gram–Schmidt after every step. A finite-δ
    /// estimate (δ = 1e-4 smooths the friction law), not the small-δ limit of the other two.
    AxisJacobian {
        /// Perturbation of every state component.
        delta: f64,
        /// Fixed step `h` of the one-step map (in the system's time unit; seconds for the
        /// oscillator).
        step: f64,
    },
}

impl std::fmt::Display for Method {
    /// `perturbation (δ = 1e-6)`, `tangent`, `paper's map (δ = 0.0001, h = 0.005)`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Method::Perturbation { delta } => write!(f, "perturbation (δ = {delta:e})"),
            Method::Tangent => f.write_str("tangent"),
            Method::AxisJacobian { delta, step } => {
                write!(f, "paper's map (δ = {delta}, h = {step})")
            }
        }
    }
}

/// The paper's perturbation of every state component, `Δ = 1e-4 [1, 1, 1]ᵀ`.
pub const PAPER_DELTA: f64 = 1e-4;

/// Step of the paper estimator's one-step map for the oscillator (s); the paper names none.
pub const PAPER_MAP_STEP: f64 = 0.005;

impl Method {
    /// The paper's estimator at the paper's perturbation (`Δ = 1e-4 [1, 1, 1]ᵀ`) and the
    /// map step `h = 0.005 s` (the paper names none; at 0.01 s RK4 is unstable on the
    /// bristle dynamics).
    pub const PAPER: Method = Method::AxisJacobian {
        delta: PAPER_DELTA,
        step: PAPER_MAP_STEP,
    };

    /// `self` with a perturbation size and map step given for it (`None` keeps the current
    /// value); an override the method does not use is an error.
    pub fn with_overrides(
        self,
        delta: Option<f64>,
        map_step: Option<f64>,
    ) -> Result<Method, OverrideError> {
        Ok(match self {
            Method::AxisJacobian { delta: d, step } => Method::AxisJacobian {
                delta: delta.unwrap_or(d),
                step: map_step.unwrap_or(step),
            },
            Method::Perturbation { delta: d } => {
                if map_step.is_some() {
                    return Err(OverrideError::MapStepNeedsPaper);
                }
                Method::Perturbation {
                    delta: delta.unwrap_or(d),
                }
            }
            Method::Tangent => {
                if delta.is_some() || map_step.is_some() {
                    return Err(OverrideError::NotForTangent);
                }
                Method::Tangent
            }
        })
    }

    /// Name used on command lines and in files: `paper`, `perturbation` or `tangent`.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Perturbation { .. } => "perturbation",
            Method::Tangent => "tangent",
            Method::AxisJacobian { .. } => "paper",
        }
    }
}

/// Settings of one estimate: the oscillator studies' ([`LyapunovSettings::perturbation`],
/// [`LyapunovSettings::paper`]) or a preset's ([`super::Lyapunov::settings`]). There is no
/// `Default`, so that the presets' are the library's one set of defaults:
///
/// ```compile_fail,E0599
/// let s = dynamics::lyapunov::LyapunovSettings::default();
/// ```
///
/// and the estimate functions behind the builder are not public (the builder, with
/// [`super::Lyapunov::with_settings`] for whole settings, is the one entry):
///
/// ```compile_fail,E0603
/// use dynamics::lyapunov::estimate;
/// ```
///
/// ```compile_fail,E0603
/// use dynamics::lyapunov::estimate_exponents;
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LyapunovSettings {
    /// Exponents wanted.
    pub mode: Mode,
    /// Jacobian estimate.
    pub method: Method,
    /// Transient discarded before averaging (in the system's time unit).
    pub t_transient: f64,
    /// Longest averaging time after the transient (in the system's time unit).
    pub t_average: f64,
    /// Number of equal blocks of `t_average`; the spread of the block estimates gives the
    /// uncertainty. At least 2.
    pub blocks: usize,
    /// Stop averaging early once the sign is clear; `None` always averages `t_average`.
    pub early_stop: Option<EarlyStop>,
    /// Re-orthonormalise once a frame column has grown or shrunk by this factor (or after
    /// 32 steps, and at every block boundary). `1` re-orthonormalises after every step, the
    /// literal procedure of docs/methods.md §3; larger values give the same exponents for the
    /// linearised flow (the log-growth telescopes) and save the re-evaluation of the
    /// companions' derivative that each reset costs. The perturbation stays within
    /// `δ · max_growth` of the reference.
    pub max_growth: f64,
    /// Which components the step-size control watches.
    pub control: ErrorControl,
}

/// Why an estimator override does not fit the chosen method (callers word it in their own
/// terms: command-line flags or problem-file keys).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum OverrideError {
    /// A map step was given for a method without a map.
    #[error("a map step applies to the paper's estimator only")]
    MapStepNeedsPaper,
    /// A perturbation size or map step was given for the tangent method.
    #[error("a perturbation size or map step does not apply to the tangent method")]
    NotForTangent,
}

/// The most blocks an estimate averages over (the block sums are kept in memory).
pub const MAX_BLOCKS: usize = 100_000;

/// Sequential stopping rule: after at least `min_blocks` blocks, stop as soon as
/// `|λ1| > confidence × standard error`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EarlyStop {
    /// Blocks always averaged (at least 2).
    pub min_blocks: usize,
    /// Required ratio of `|λ1|` to its standard error.
    pub confidence: f64,
}

/// Which part of the augmented system the step-size control watches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorControl {
    /// The reference trajectory only: companions take the reference's steps, so estimates
    /// with different methods or δ share one reference trajectory (the default).
    Reference,
    /// Every component, companions included.
    All,
}

impl LyapunovSettings {
    /// The oscillator studies' perturbation estimator (`--lle-method perturbation`), chosen
    /// from the convergence study in `BENCHMARKS.md` (issue 3): on 41 P1 points it gives the
    /// sign of a 4000 s, rtol 1e-10 reference wherever that reference is more than two
    /// standard errors from zero, at about 35 ms per point. There is deliberately no
    /// `Default`: for any other system start from a [`super::Preset`] through
    /// [`super::Lyapunov`], whose settings are the library's one set of defaults.
    pub fn perturbation() -> Self {
        Self {
            mode: Mode::Largest,
            method: Method::Perturbation { delta: 1e-6 },
            t_transient: 200.0,
            t_average: 2000.0,
            blocks: 20,
            early_stop: Some(EarlyStop {
                min_blocks: 4,
                confidence: 4.0,
            }),
            max_growth: 10.0,
            control: ErrorControl::Reference,
        }
    }
}

/// `; estimate so far: …` for the errors that carry the blocks completed before them.
fn so_far_text(so_far: &Option<Box<LyapunovEstimate>>) -> String {
    so_far.as_ref().map_or(String::new(), |e| {
        format!(
            "; estimate so far: λ1 = {:.6} ± {:.6} (standard error) over {} time units",
            e.lle(),
            e.uncertainty[0],
            e.t_averaged
        )
    })
}

/// Why an estimate could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LyapunovError {
    /// A setting is out of range.
    #[error("invalid Lyapunov setting {name}: {reason}")]
    InvalidSetting {
        /// Setting name.
        name: &'static str,
        /// Rule broken.
        reason: &'static str,
    },
    /// The tangent method was asked of a system without a Jacobian.
    #[error("the tangent method needs an analytic Jacobian, which this system does not provide")]
    NoJacobian,
    /// The tangent method supports dimensions up to [`MAX_TANGENT_DIM`].
    #[error("the tangent method supports dimension <= {MAX_TANGENT_DIM}, got {dim}")]
    TooLarge {
        /// System dimension.
        dim: usize,
    },
    /// The frame collapsed (a zero column), typically from a δ far too small.
    #[error("degenerate frame at t = {t}: column {column} has zero length (δ too small?)")]
    Degenerate {
        /// Time.
        t: f64,
        /// Column index.
        column: usize,
    },
    /// The initial state does not have the system's dimension.
    #[error("initial state has {got} components, the system has dimension {expected}")]
    DimensionMismatch {
        /// System dimension.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// The trajectory (or its linearisation) left the finite numbers.
    #[error("trajectory diverged at t = {t}{}", so_far_text(so_far))]
    Diverged {
        /// Time it was noticed: the first non-finite state, or the first state so large
        /// that perturbations of size δ no longer resolve the linearised flow.
        t: f64,
        /// The estimate from the blocks completed before, if any.
        so_far: Option<Box<LyapunovEstimate>>,
    },
    /// The system's right-hand side returned a NaN or an infinity at a finite state (of the
    /// trajectory itself, or of one of its perturbed copies).
    #[error(
        "the right-hand side returned {value} for component {component} at t = {t} (at {}){}",
        match (*companion, *tangent) {
            (false, _) => "the trajectory's state",
            (true, false) => "a perturbed copy of the state",
            (true, true) => "a tangent column: the Jacobian times the frame",
        },
        so_far_text(so_far)
    )]
    RhsNotFinite {
        /// Time of the evaluation.
        t: f64,
        /// Component of the derivative (index into the system's state).
        component: usize,
        /// The value returned.
        value: f64,
        /// `true` if the state was a companion (a perturbed copy, or with the tangent
        /// method a tangent column, whose derivative comes from the Jacobian) rather than
        /// the trajectory.
        companion: bool,
        /// The tangent method: a companion's derivative is the Jacobian's doing.
        tangent: bool,
        /// The estimate from the blocks completed before, if any.
        so_far: Option<Box<LyapunovEstimate>>,
    },
    /// The trajectory escaped: its largest component passed the escape bound
    /// ([`super::Lyapunov::escape_bound`]).
    #[error(
        "the trajectory escaped: max |y_i| = {norm:.4e} passed the escape bound {bound:.4e} at \
         t = {t}{}",
        so_far_text(so_far)
    )]
    Escaped {
        /// Time it was noticed.
        t: f64,
        /// `max |y_i|` then.
        norm: f64,
        /// The bound.
        bound: f64,
        /// The estimate from the blocks completed before, if any.
        so_far: Option<Box<LyapunovEstimate>>,
    },
    /// A stretch (the transient, or one block) used up the integrator's step budget
    /// ([`crate::ode::SolverOptions::max_steps`]).
    #[error(
        "more than {steps} integrator steps in one stretch before t = {t}, at max |y_i| = \
         {norm:.4e} with a last step of {step:.3e} (if the step is small and |y| large, the \
         orbit is escaping or the system is stiff){}",
        so_far_text(so_far)
    )]
    StepBudget {
        /// Time reached.
        t: f64,
        /// The budget of the stretch.
        steps: u64,
        /// `max |y_i|` of the trajectory then.
        norm: f64,
        /// The last accepted step size.
        step: f64,
        /// The estimate from the blocks completed before, if any.
        so_far: Option<Box<LyapunovEstimate>>,
    },
    /// The averaging blocks are shorter than the system's own time scale, so that their
    /// spread cannot measure the uncertainty.
    #[error(
        "averaging blocks of {block:e} time units are shorter than the system's own time \
         scale at the start of the averaging, 1/max_j |∂f/∂y_j| = {scale:.4e}: lengthen the \
         averaging time (`average`) or use fewer blocks"
    )]
    TooShort {
        /// Length of one block.
        block: f64,
        /// `1 / max_j |∂f/∂y_j|` (the fastest linearised rate) at the start of the averaging.
        scale: f64,
    },
    /// Integration failed.
    #[error("integration failed: {0}")]
    Ode(#[from] OdeError),
}

impl LyapunovSettings {
    /// The paper's estimator ([`Method::PAPER`]: δ = 1e-4 on every axis, RK4 map with
    /// h = 0.005 s) with a 200 s transient and up to 800 s of averaging in 20 blocks of 40 s,
    /// stopped after 5 blocks or later once `|λ1|` exceeds 5 standard errors: the settings
    /// behind the shipped reference sets of P1, P2 and P4 (P3 and P5, whose μk goes down to
    /// 0.08 and 0.10, need h = 0.0025 s for RK4 to stay stable). On P1 at 201 points the early stop
    /// changes no sign against the full 800 s and saves 35 % of the time (see
    /// `docs/lyapunov-estimators.md` and `BENCHMARKS.md`).
    pub fn paper() -> Self {
        Self {
            mode: Mode::Largest,
            method: Method::PAPER,
            t_transient: 200.0,
            t_average: 800.0,
            blocks: 20,
            early_stop: Some(EarlyStop {
                min_blocks: 5,
                confidence: 5.0,
            }),
            ..Self::perturbation()
        }
    }

    /// The defaults of the estimator named `name` (`paper`, `perturbation`, `tangent`).
    pub fn for_method(name: &str) -> Option<Self> {
        match name {
            "paper" => Some(Self::paper()),
            "perturbation" => Some(Self::perturbation()),
            "tangent" => Some(Self {
                method: Method::Tangent,
                ..Self::perturbation()
            }),
            _ => None,
        }
    }

    /// `self` switched to the estimator of `switch_to` (taking all its defaults) unless that
    /// is already the current one, then with `delta` and `map_step` applied: the one rule
    /// behind `--lle-method/--delta/--map-step` and `[evaluation]` in problem files.
    pub fn overridden(
        self,
        switch_to: Option<Self>,
        delta: Option<f64>,
        map_step: Option<f64>,
    ) -> Result<Self, OverrideError> {
        let mut l = match switch_to {
            Some(f) if f.method.name() != self.method.name() => f,
            _ => self,
        };
        l.method = l.method.with_overrides(delta, map_step)?;
        Ok(l)
    }

    /// Checks every setting. (Evaluations of the oscillator also cap `t_transient +
    /// t_average` at `sticking::MAX_HORIZON`, in `EvalSettings::validate`.)
    pub fn validate(&self) -> Result<(), LyapunovError> {
        let bad = |name, reason| Err(LyapunovError::InvalidSetting { name, reason });
        match self.method {
            Method::Perturbation { delta } | Method::AxisJacobian { delta, .. }
                if !(delta > 0.0 && delta < 1.0) =>
            {
                return bad("delta", "must lie in (0, 1)");
            }
            Method::AxisJacobian { step, .. } if !(step > 0.0 && step <= 1.0) => {
                return bad("map_step", "must lie in (0, 1] time units");
            }
            _ => {}
        }
        if !(self.t_transient >= 0.0 && self.t_transient.is_finite()) {
            return bad("t_transient", "must be >= 0 and finite");
        }
        if !(self.t_average > 0.0 && self.t_average.is_finite()) {
            return bad("t_average", "must be > 0 and finite");
        }
        if !(2..=MAX_BLOCKS).contains(&self.blocks) {
            return bad("blocks", "must lie in [2, 100000]");
        }
        if let Method::AxisJacobian { step, .. } = self.method {
            // The map advances in whole steps: the transient and the blocks must be made of
            // them.
            map::steps_of(self.t_transient, step, "t_transient")?;
            map::steps_of(
                self.t_average / self.blocks as f64,
                step,
                "t_average / blocks",
            )?;
        }
        if !(self.max_growth >= 1.0 && self.max_growth.is_finite()) {
            return bad("max_growth", "must be >= 1 and finite");
        }
        if let Some(es) = self.early_stop {
            if es.min_blocks < 2 || es.min_blocks > self.blocks {
                return bad("min_blocks", "must lie in [2, blocks]");
            }
            if !(es.confidence > 0.0 && es.confidence.is_finite()) {
                return bad("confidence", "must be > 0 and finite");
            }
        }
        Ok(())
    }

    /// Number of frame columns for a system of dimension `n`.
    pub fn columns(&self, n: usize) -> usize {
        match self.mode {
            Mode::Largest => 1,
            Mode::Spectrum => n,
        }
    }
}

impl LyapunovError {
    /// The estimate from the blocks completed before the error, if it carries one.
    pub fn so_far(&self) -> Option<&LyapunovEstimate> {
        match self {
            LyapunovError::Diverged { so_far, .. }
            | LyapunovError::RhsNotFinite { so_far, .. }
            | LyapunovError::Escaped { so_far, .. }
            | LyapunovError::StepBudget { so_far, .. } => so_far.as_deref(),
            _ => None,
        }
    }

    /// `self` with `snapshot()` as the estimate so far, for the errors that carry one
    /// (called only when some blocks are done).
    pub(super) fn with_so_far(mut self, snapshot: impl FnOnce() -> LyapunovEstimate) -> Self {
        match &mut self {
            LyapunovError::Diverged { so_far, .. }
            | LyapunovError::RhsNotFinite { so_far, .. }
            | LyapunovError::Escaped { so_far, .. }
            | LyapunovError::StepBudget { so_far, .. }
                if so_far.is_none() =>
            {
                *so_far = Some(Box::new(snapshot()));
            }
            _ => {}
        }
        self
    }
}
