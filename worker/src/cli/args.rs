//! The argument groups of the `worker` commands, shared with the coordinator's command line:
//! parameters, solver, sticking window, Lyapunov estimator; and how they become settings.

use super::*;

/// Arguments of `worker scan`.
#[derive(Debug, Args)]
pub struct ScanArgs {
    #[command(flatten)]
    pub(super) params: ParamArgs,
    #[command(flatten)]
    pub(super) solver: SolverArgs,
    #[command(flatten)]
    pub(super) lyapunov: LyapunovArgs,
    /// Parameter to sweep (any name accepted by --set).
    #[arg(long, default_value = "Omega")]
    pub(super) param: String,
    /// First value.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.2)]
    pub(super) from: f64,
    /// Last value.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1.0)]
    pub(super) to: f64,
    /// Number of values, evenly spaced including both ends.
    #[arg(long, default_value_t = 201)]
    pub(super) points: usize,
    /// Output CSV: value, lle, uncertainty, chaotic, sticking_time, rhs_calls, seconds.
    #[arg(long, short)]
    pub(super) out: PathBuf,
    /// Output CSV of stroboscopic samples: value, t, X, Xdot.
    #[arg(long)]
    pub(super) bifurcation: Option<PathBuf>,
    /// First stroboscopic time (s), after the transient.
    #[arg(long, allow_negative_numbers = true, default_value_t = 200.0)]
    pub(super) strobe_from: f64,
    /// Last stroboscopic time (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1200.0)]
    pub(super) strobe_to: f64,
    /// Threads (default: the number of cores).
    #[arg(long)]
    pub(super) threads: Option<usize>,
}

/// Parameter assignments shared by every subcommand.
#[derive(Debug, Clone, Args)]
pub struct ParamArgs {
    /// Set a model parameter, e.g. `--set K1=0.8 --set Omega=0.6`. Names: M, V0, D, mu_s, Vs,
    /// U0, N0, sigma0, sigma1, sigma2, Omega, K1, K2, mu_k, z_max, z_ba, z_ba_ratio (aliases
    /// μs, μk, σ0, σ1, σ2, Ω). Unset parameters take the defaults of docs/methods.md §1 (P0 centre: K1 = 0.75,
    /// K2 = 0.3, Ω = 0.6). Setting z_max switches to constant deflections.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
}

impl ParamArgs {
    /// Parses and validates the assignments.
    pub fn params(&self) -> Result<Params, dynamics::params::ParamError> {
        RawParams::from_assignments(&self.set)?.check()
    }
}

/// Integrator tolerances.
#[derive(Debug, Clone, Args)]
pub struct SolverArgs {
    /// Relative tolerance of the Dormand–Prince 5(4) error estimate [default: 1e-7 when the
    /// Lyapunov exponent is estimated, 1e-8 for the sticking time alone].
    #[arg(long, allow_negative_numbers = true)]
    pub rtol: Option<f64>,
    /// Absolute tolerance of the error estimate [default: 1e-9 with the Lyapunov exponent,
    /// 1e-10 for the sticking time alone].
    #[arg(long, allow_negative_numbers = true)]
    pub atol: Option<f64>,
    /// Largest integration step (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = SolverOptions::default().h_max)]
    pub h_max: f64,
}

impl SolverArgs {
    /// The solver options, completing unset tolerances from `defaults`.
    pub fn options(&self, defaults: SolverOptions) -> SolverOptions {
        SolverOptions {
            rtol: self.rtol.unwrap_or(defaults.rtol),
            atol: self.atol.unwrap_or(defaults.atol),
            h_max: self.h_max,
            ..defaults
        }
    }
}

/// Default solver options for an evaluation with or without the Lyapunov estimate.
pub(super) fn solver_defaults(lyapunov: &Option<LyapunovSettings>) -> SolverOptions {
    if lyapunov.is_some() {
        EvalSettings::default().solver
    } else {
        EvalSettings::sticking_only().solver
    }
}

/// Arguments of `worker eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    #[command(flatten)]
    pub(super) params: ParamArgs,
    #[command(flatten)]
    pub(super) solver: SolverArgs,
    #[command(flatten)]
    pub(super) sticking: StickingArgs,
    #[command(flatten)]
    pub(super) lyapunov: LyapunovArgs,
}

/// Window and threshold of the sticking time.
#[derive(Debug, Clone, Args)]
pub struct StickingArgs {
    /// Start of the sticking-time window (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = StickingSettings::default().t_start)]
    pub(super) window_start: f64,
    /// End of the sticking-time window (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = StickingSettings::default().t_end)]
    pub(super) window_end: f64,
    /// Sticking means |V_R| below this (m/s).
    #[arg(long, allow_negative_numbers = true, default_value_t = StickingSettings::default().v_threshold)]
    pub(super) threshold: f64,
}

impl StickingArgs {
    /// The sticking settings (validated later with the rest).
    pub fn settings(&self) -> StickingSettings {
        StickingSettings {
            t_start: self.window_start,
            t_end: self.window_end,
            v_threshold: self.threshold,
        }
    }
}

/// Settings of the Lyapunov-exponent estimate.
#[derive(Debug, Clone, Args)]
pub struct LyapunovArgs {
    /// Measure the sticking time only (no Lyapunov exponent).
    #[arg(long)]
    pub(super) no_lle: bool,
    /// Estimate the whole spectrum instead of the largest exponent alone.
    #[arg(long)]
    pub(super) spectrum: bool,
    #[command(flatten)]
    pub(super) estimator: EstimatorArgs,
    /// Transient discarded before averaging (s) [default: 200].
    #[arg(long, allow_negative_numbers = true)]
    pub(super) t_transient: Option<f64>,
    /// Averaging time after the transient (s) [default: 2000 (perturbation, tangent), 800
    /// (paper)].
    #[arg(long, allow_negative_numbers = true)]
    pub(super) t_average: Option<f64>,
    /// Blocks of the averaging time whose spread gives the uncertainty [default: 20].
    #[arg(long)]
    pub(super) blocks: Option<usize>,
    /// Re-orthonormalise once a perturbation has grown or shrunk by this factor (1: after
    /// every step; the flow estimators only, the paper's does it every step).
    #[arg(long, allow_negative_numbers = true, default_value_t = LyapunovSettings::perturbation().max_growth)]
    pub(super) max_growth: f64,
    /// Always average the whole --t-average (no early stop once the sign is clear).
    #[arg(long, conflicts_with_all = ["min_blocks", "confidence"])]
    pub(super) fixed_time: bool,
    /// Early stop: blocks always averaged before the stopping rule applies [default: 4;
    /// paper: 5].
    #[arg(long)]
    pub(super) min_blocks: Option<usize>,
    /// Early stop: stop when |LLE| exceeds this many standard errors [default: 4; paper: 5].
    #[arg(long, allow_negative_numbers = true)]
    pub(super) confidence: Option<f64>,
    /// Step-size control on the reference trajectory only, or on every perturbed copy too.
    #[arg(long, value_enum, default_value_t = ControlArg::Reference)]
    pub(super) control: ControlArg,
}

/// Which Lyapunov estimator, with its perturbation and map step: shared by every command
/// that evaluates points (`coordinator run` and `reference` apply it over a problem's own).
#[derive(Debug, Clone, Default, Args)]
pub struct EstimatorArgs {
    /// Lyapunov estimator: `paper` (the paper's: fixed-step RK4 map, Jacobian along the
    /// coordinate axes, δ = 1e-4 on every component; the presets P1–P5 use it),
    /// `perturbation` (perturbed trajectories along the frame on the adaptive integration,
    /// δ = 1e-6: the small-δ exponent, better converged) or `tangent` (exact variational
    /// equations; systems with a Jacobian only, not the oscillator) [default: perturbation;
    /// a problem's own for `coordinator run`/`reference`].
    #[arg(long, value_enum)]
    pub lle_method: Option<MethodArg>,
    /// Perturbation size δ [default: 1e-4 (paper), 1e-6 (perturbation)].
    #[arg(long, allow_negative_numbers = true)]
    pub delta: Option<f64>,
    /// Fixed step of the paper estimator's one-step map (s) [default: 0.005].
    #[arg(long, allow_negative_numbers = true)]
    pub map_step: Option<f64>,
}

/// Command-line form of [`Method`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// The paper's axis-Jacobian map estimator.
    Paper,
    /// Perturbed trajectories along the frame.
    Perturbation,
    /// Exact variational equations.
    Tangent,
}

impl MethodArg {
    /// The estimator's name in files (see [`Method::name`]).
    pub fn name(self) -> &'static str {
        match self {
            MethodArg::Paper => "paper",
            MethodArg::Perturbation => "perturbation",
            MethodArg::Tangent => "tangent",
        }
    }
}

impl EstimatorArgs {
    /// `current` with the given options ([`LyapunovSettings::overridden`]): a change of
    /// method brings that method's defaults along; `--delta`/`--map-step` that the chosen
    /// method does not use are usage errors.
    pub fn apply_to(&self, current: LyapunovSettings) -> Result<LyapunovSettings, CliError> {
        let switch_to = self
            .lle_method
            .and_then(|m| LyapunovSettings::for_method(m.name()));
        current
            .overridden(switch_to, self.delta, self.map_step)
            .map_err(|e| {
                usage(anyhow::anyhow!(match e {
                    OverrideError::MapStepNeedsPaper =>
                        "--map-step applies to --lle-method paper only",
                    OverrideError::NotForTangent =>
                        "--delta and --map-step do not apply to --lle-method tangent",
                }))
            })
    }

    /// Whether any option was given.
    pub fn any(&self) -> bool {
        self.lle_method.is_some() || self.delta.is_some() || self.map_step.is_some()
    }
}

/// Command-line form of [`ErrorControl`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ControlArg {
    /// The reference trajectory only.
    Reference,
    /// Every component.
    All,
}

pub(super) fn default_early_stop() -> EarlyStop {
    LyapunovSettings::perturbation()
        .early_stop
        .unwrap_or(EarlyStop {
            min_blocks: 4,
            confidence: 4.0,
        })
}

impl LyapunovArgs {
    /// The Lyapunov settings, or `None` with `--no-lle`: the chosen method's defaults
    /// ([`LyapunovSettings::paper`] or [`LyapunovSettings::perturbation`]) with the options given.
    pub fn settings(&self) -> Result<Option<LyapunovSettings>, CliError> {
        if self.no_lle {
            if self.estimator.any() {
                return Err(usage(anyhow::anyhow!(
                    "--no-lle conflicts with --lle-method, --delta and --map-step"
                )));
            }
            return Ok(None);
        }
        let base = self.estimator.apply_to(LyapunovSettings::perturbation())?;
        let method = base.method;
        if method == Method::Tangent {
            return Err(usage(anyhow::anyhow!(
                "--lle-method tangent needs an analytic Jacobian, which the friction oscillator \
                 does not provide (its friction law is non-smooth): use paper or perturbation"
            )));
        }
        let early_stop = if self.fixed_time {
            None
        } else if self.min_blocks.is_some() || self.confidence.is_some() {
            let d = base.early_stop.unwrap_or_else(default_early_stop);
            Some(EarlyStop {
                min_blocks: self.min_blocks.unwrap_or(d.min_blocks),
                confidence: self.confidence.unwrap_or(d.confidence),
            })
        } else {
            base.early_stop
        };
        Ok(Some(LyapunovSettings {
            mode: if self.spectrum {
                Mode::Spectrum
            } else {
                Mode::Largest
            },
            method,
            t_transient: self.t_transient.unwrap_or(base.t_transient),
            t_average: self.t_average.unwrap_or(base.t_average),
            blocks: self.blocks.unwrap_or(base.blocks),
            max_growth: self.max_growth,
            early_stop,
            control: match self.control {
                ControlArg::Reference => ErrorControl::Reference,
                ControlArg::All => ErrorControl::All,
            },
        }))
    }
}

/// Arguments of `worker trace`.
#[derive(Debug, Args)]
pub struct TraceArgs {
    #[command(flatten)]
    pub(super) params: ParamArgs,
    #[command(flatten)]
    pub(super) solver: SolverArgs,
    /// Output CSV of the time response.
    #[arg(long, short)]
    pub(super) out: PathBuf,
    /// First output time (s).
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.0)]
    pub(super) from: f64,
    /// Last time (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 250.0)]
    pub(super) t_end: f64,
    /// Output spacing (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.01)]
    pub(super) dt: f64,
    /// Also write stroboscopic samples (X at t0 + 2πk/Ω) to this CSV.
    #[arg(long)]
    pub(super) strobe: Option<PathBuf>,
    /// First stroboscopic time t0 (s), after the transient.
    #[arg(long, allow_negative_numbers = true, default_value_t = 150.0)]
    pub(super) strobe_from: f64,
}
