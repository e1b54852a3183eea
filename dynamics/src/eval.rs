//! One evaluation of a parameter point: integrate the oscillator from rest and measure the
//! quantities of interest along the way.

use crate::events::RootOptions;
use crate::lyapunov::{self, LyapunovError, LyapunovEstimate, LyapunovSettings};
use crate::model::{Oscillator, VELOCITY};
use crate::ode::{Dopri5, OdeError, SolverOptions, Stats, StepStatus};
use crate::params::Params;
use crate::sticking::{StickingMeter, StickingSettings, StickingSettingsError};
use std::time::Instant;

/// Initial condition of every evaluation (docs/methods.md §1, a project's choice): at rest, bristle relaxed.
pub const INITIAL_STATE: [f64; 3] = [0.0, 0.0, 0.0];

/// Everything besides the parameters that determines an evaluation's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalSettings {
    /// Integrator tolerances and step limits.
    pub solver: SolverOptions,
    /// Sticking-time window and threshold.
    pub sticking: StickingSettings,
    /// Event search on the dense output.
    pub roots: RootOptions,
    /// Lyapunov estimate; `None` measures the sticking time alone.
    pub lyapunov: Option<LyapunovSettings>,
}

/// Integrator tolerances of evaluations that estimate the Lyapunov exponent (the sticking
/// time from the same run is then accurate to about 1e-3 s at regular points; see
/// `BENCHMARKS.md`). Looser tolerances put DOPRI5 at its stability limit on the bristle
/// dynamics and make every point look chaotic (rtol 1e-5 gave LLE ≈ +1.9 at the P2 centre).
pub const LLE_SOLVER: SolverOptions = SolverOptions {
    rtol: 1e-7,
    atol: 1e-9,
    h_max: 1.0,
    h_init: None,
    max_steps: 50_000_000,
    error_components: None,
};

impl Default for EvalSettings {
    /// Sticking time and the largest Lyapunov exponent, at the documented defaults
    /// ([`LLE_SOLVER`] tolerances).
    fn default() -> Self {
        Self {
            solver: LLE_SOLVER,
            sticking: StickingSettings::default(),
            roots: RootOptions::default(),
            lyapunov: Some(LyapunovSettings::perturbation()),
        }
    }
}

impl EvalSettings {
    /// Sticking time and the LLE by the paper's estimator ([`LyapunovSettings::paper`]), as
    /// the presets P1–P5 use it.
    pub fn paper() -> Self {
        Self {
            lyapunov: Some(LyapunovSettings::paper()),
            ..Self::default()
        }
    }

    /// Sticking time only, at the tighter default tolerances of [`SolverOptions::default`]
    /// (rtol 1e-8, atol 1e-10: converged to ~1e-5 s).
    pub fn sticking_only() -> Self {
        Self {
            solver: SolverOptions::default(),
            lyapunov: None,
            ..Self::default()
        }
    }

    /// Checks every setting before any work starts.
    pub fn validate(&self) -> Result<(), EvalError> {
        self.sticking.validate()?;
        if let Some(l) = &self.lyapunov {
            l.validate()?;
            if l.t_transient + l.t_average > crate::sticking::MAX_HORIZON {
                return Err(EvalError::Lyapunov(LyapunovError::InvalidSetting {
                    name: "t_average",
                    reason: "t_transient + t_average must be <= 1e5 s (a longer integration \
                             outlasts any task timeout)",
                }));
            }
        }
        // A throw-away integrator runs the solver-option checks.
        Dopri5::new(
            Oscillator::new(Params::default()),
            0.0,
            &INITIAL_STATE,
            self.solver,
        )?;
        Ok(())
    }
}

/// Steps of the adaptive integrator per period of the fastest motion, measured on the
/// oscillator at the default tolerances (K2 = 1e4 … 1e8: 2.7e5 … 2.5e7 accepted steps over
/// 250 s, 60–65 per period of `√(K2/M)`).
pub const STEPS_PER_PERIOD: f64 = 60.0;

/// Refuses, before any integration, a point whose fastest time scale is so short that one
/// stretch of `stretch` seconds of the adaptive integration would need more than twice the
/// step budget `max_steps`: such a point would run the whole budget (tens of seconds to
/// minutes) and fail anyway; the factor 2 keeps the estimate from refusing a point that
/// could still succeed. The time scales are the spring's `√(K1/M)` and `√(K2/M)` (at unit
/// deflection), the bristle contact's `√(σ0 N0/M)` and the forcing's `Ω`, each resolved by
/// [`STEPS_PER_PERIOD`] steps per period; the error names the fastest.
pub fn check_time_scales(p: &Params, stretch: f64, max_steps: u64) -> Result<(), EvalError> {
    let scales = [
        ("K1", p.k1, (p.k1.abs() / p.m).sqrt()),
        ("K2", p.k2, (p.k2.abs() / p.m).sqrt()),
        ("sigma0", p.sigma0, (p.sigma0 * p.n0 / p.m).abs().sqrt()),
        ("Omega", p.omega, p.omega.abs()),
    ];
    let (name, value, omega) =
        scales
            .iter()
            .copied()
            .fold(("K2", p.k2, 0.0), |a, b| if !(b.2 <= a.2) { b } else { a });
    let steps = stretch * omega / std::f64::consts::TAU * STEPS_PER_PERIOD;
    if !(steps <= 2.0 * max_steps as f64) {
        return Err(EvalError::TooFast {
            name,
            value,
            m: p.m,
            period: std::f64::consts::TAU / omega,
            stretch,
            steps,
            budget: max_steps,
        });
    }
    Ok(())
}

/// [`check_time_scales`] over the longest stretch of an evaluation with settings `s` (the
/// sticking window's end; a Lyapunov transient or block of the flow estimators, which renew
/// the step budget per stretch), after the settings' own checks.
pub fn check_stiffness(p: &Params, s: &EvalSettings) -> Result<(), EvalError> {
    s.sticking.validate()?;
    let mut stretch = s.sticking.t_end;
    if let Some(l) = &s.lyapunov {
        l.validate()?;
        if !matches!(l.method, lyapunov::Method::AxisJacobian { .. }) {
            stretch = stretch
                .max(l.t_transient)
                .max(l.t_average / l.blocks.max(1) as f64);
        }
    }
    check_time_scales(p, stretch, s.solver.max_steps)
}

/// Why an evaluation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvalError {
    /// The sticking settings are invalid.
    #[error(transparent)]
    Settings(#[from] StickingSettingsError),
    /// The integration failed.
    #[error("integration failed: {0}")]
    Ode(#[from] OdeError),
    /// The Lyapunov estimate failed (or its settings are invalid).
    #[error(transparent)]
    Lyapunov(#[from] LyapunovError),
    /// A time scale of the point is too short to integrate within the step budget
    /// ([`check_time_scales`]).
    #[error(
        "{name} = {value:e} (with M = {m:e}) makes the fastest period of the motion \
         {period:.1e} s: resolving it over {stretch} s would take about {steps:.1e} integration \
         steps, more than twice the step budget of {budget}; refused before any work"
    )]
    TooFast {
        /// The parameter behind the fastest time scale.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The mass.
        m: f64,
        /// The period (s).
        period: f64,
        /// The stretch of integration (s).
        stretch: f64,
        /// The estimated step count.
        steps: f64,
        /// The step budget.
        budget: u64,
    },
    /// The paper's estimator gave an exponent only a numerically unstable RK4 map produces.
    #[error(
        "the paper's estimator gave LLE = {lle:.3} 1/s: its RK4 map with h = {step} s is \
         unstable here (the oscillator's exponents are below {UNSTABLE_LLE} 1/s); use a \
         smaller --map-step (0.0025 s is stable on every preset)"
    )]
    UnstableMap {
        /// The exponent obtained.
        lle: f64,
        /// The map step.
        step: f64,
    },
}

/// An LLE above this (1/s) from the paper's estimator on the oscillator is the signature of
/// an unstable RK4 map, not of chaos: the chaotic exponents of every preset are below
/// 0.07 1/s, while RK4 beyond its stability limit on the bristle dynamics (h = 0.005 s at
/// μk ≲ 0.11) gives 3–24 1/s.
pub const UNSTABLE_LLE: f64 = 1.0;

/// Result of one evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Total sticking time in the window (s).
    pub sticking_time: f64,
    /// Lyapunov estimate, if requested.
    pub lyapunov: Option<LyapunovEstimate>,
    /// Integrator work (of the augmented system when the exponent was estimated).
    pub stats: Stats,
    /// Wall-clock time of the evaluation (s).
    pub seconds: f64,
}

/// Evaluates a parameter point: one integration from [`INITIAL_STATE`] that yields the
/// sticking time and, if requested, the Lyapunov estimate along the same reference
/// trajectory.
pub fn evaluate(p: &Params, s: &EvalSettings) -> Result<Evaluation, EvalError> {
    // The settings' own checks and the time scales, once per evaluation.
    check_stiffness(p, s)?;
    let Some(ls) = &s.lyapunov else {
        let r = measure_sticking(p, s)?;
        return Ok(Evaluation {
            sticking_time: r.sticking_time,
            lyapunov: None,
            stats: r.stats,
            seconds: r.seconds,
        });
    };
    let start = Instant::now();
    if let lyapunov::Method::AxisJacobian { .. } = ls.method {
        // The paper's map estimator runs on its own fixed-step trajectory; the sticking time
        // keeps its adaptive, event-located measurement on a separate integration.
        let sticking = measure_sticking(p, s)?;
        let est = lyapunov::estimate_exponents(
            Oscillator::new(*p),
            0.0,
            &INITIAL_STATE,
            ls,
            &s.solver,
            lyapunov::FlowExtras::default(),
        )?;
        if let lyapunov::Method::AxisJacobian { step, .. } = ls.method {
            if est.lle() > UNSTABLE_LLE {
                return Err(EvalError::UnstableMap {
                    lle: est.lle(),
                    step,
                });
            }
        }
        let stats = Stats {
            accepted: sticking.stats.accepted + est.stats.accepted,
            rejected: sticking.stats.rejected + est.stats.rejected,
            rhs_calls: sticking.stats.rhs_calls + est.stats.rhs_calls,
        };
        return Ok(Evaluation {
            sticking_time: sticking.sticking_time,
            stats,
            lyapunov: Some(est),
            seconds: start.elapsed().as_secs_f64(),
        });
    }
    let mut meter = StickingMeter::new(s.sticking, s.roots);
    let v0 = p.v0;
    let t_start = s.sticking.t_start;
    let est = lyapunov::estimate(
        Oscillator::new(*p),
        0.0,
        &INITIAL_STATE,
        ls,
        &s.solver,
        s.sticking.t_end,
        |sv| {
            if sv.t() > t_start {
                meter.observe(sv.t_prev(), sv.t(), |t| {
                    v0 - sv.interpolate_component(t, VELOCITY)
                });
            }
        },
    )?;
    Ok(Evaluation {
        sticking_time: meter.total(),
        stats: est.stats,
        lyapunov: Some(est),
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Result of a sticking-time evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StickingOutcome {
    /// Total sticking time in the window (s).
    pub sticking_time: f64,
    /// Integrator work.
    pub stats: Stats,
    /// Wall-clock time of the evaluation (s).
    pub seconds: f64,
}

/// Integrates the oscillator alone from [`INITIAL_STATE`] to the end of the sticking window
/// and returns the sticking time (the Lyapunov settings are ignored).
pub fn sticking_time(p: &Params, s: &EvalSettings) -> Result<StickingOutcome, EvalError> {
    check_stiffness(p, s)?;
    measure_sticking(p, s)
}

/// [`sticking_time`] once its checks have passed.
fn measure_sticking(p: &Params, s: &EvalSettings) -> Result<StickingOutcome, EvalError> {
    let start = Instant::now();
    let osc = Oscillator::new(*p);
    let mut solver = Dopri5::new(osc, 0.0, &INITIAL_STATE, s.solver)?;
    let mut meter = StickingMeter::new(s.sticking, s.roots);
    solver.set_stop_time(s.sticking.t_end);
    loop {
        let status = solver.step()?;
        if solver.t() > s.sticking.t_start {
            let v0 = p.v0;
            let sv = &solver;
            meter.observe(sv.t_prev(), sv.t(), |t| {
                v0 - sv.interpolate_component(t, VELOCITY)
            });
        }
        if status == StepStatus::ReachedStop {
            break;
        }
    }
    Ok(StickingOutcome {
        sticking_time: meter.total(),
        stats: solver.stats(),
        seconds: start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{ParamName, RawParams};

    fn point(k1: f64, k2: f64) -> Params {
        let mut r = RawParams::default();
        r.set(ParamName::K1, k1).set(ParamName::K2, k2);
        r.check().unwrap()
    }

    fn at_tol(p: &Params, rtol: f64) -> f64 {
        let s = EvalSettings {
            solver: SolverOptions {
                rtol,
                atol: rtol * 1e-2,
                ..Default::default()
            },
            ..Default::default()
        };
        sticking_time(p, &s).unwrap().sticking_time
    }

    /// Issue 23, item 8: K2 = 1e29 ran 50 M steps (30–135 s) before failing. The estimate of
    /// `check_time_scales` is checked against the integrator itself at K2 = 1e4 (within
    /// 25 %), and hopeless points are refused at once, naming the parameter behind the
    /// fastest time scale.
    #[test]
    fn too_fast_time_scales_are_refused_before_any_work() {
        let s = EvalSettings::sticking_only();
        let p = point(0.75, 1e4);
        let accepted = sticking_time(&p, &s).unwrap().stats.accepted as f64;
        let estimate =
            s.sticking.t_end * (1e4f64).sqrt() / std::f64::consts::TAU * STEPS_PER_PERIOD;
        assert!(
            (estimate / accepted - 1.0).abs() < 0.25,
            "estimate {estimate:.3e} vs {accepted:.3e} accepted steps"
        );
        assert!(
            check_stiffness(&point(0.75, 1e8), &s).is_ok(),
            "integrable in budget"
        );
        let name = |e: EvalError| match e {
            EvalError::TooFast { name, .. } => name,
            e => panic!("{e}"),
        };
        assert_eq!(
            name(check_stiffness(&point(0.75, 1e29), &s).unwrap_err()),
            "K2"
        );
        assert_eq!(name(evaluate(&point(1e29, 0.0), &s).unwrap_err()), "K1");
        let mut r = point(0.75, 0.3).to_raw();
        r.set(ParamName::Omega, 1e300);
        assert_eq!(
            name(check_stiffness(&r.check().unwrap(), &s).unwrap_err()),
            "Omega"
        );
        let mut r = point(0.75, 0.3).to_raw();
        r.set(ParamName::Sigma0, 1e300);
        assert_eq!(
            name(sticking_time(&r.check().unwrap(), &s).unwrap_err()),
            "sigma0"
        );
    }

    #[test]
    fn sticking_time_converges_with_tolerance() {
        // Acceptance of issue 2: at three P0 points, rtol 1e-8 and 1e-10 agree to 1e-3 s.
        for (k1, k2) in [(0.5, 0.0), (0.75, 0.3), (1.0, 0.6)] {
            let p = point(k1, k2);
            let a = at_tol(&p, 1e-8);
            let b = at_tol(&p, 1e-10);
            assert!((a - b).abs() <= 1e-3, "K1={k1} K2={k2}: {a} vs {b}");
            // Sticking time is a share of a 100 s window and "a few seconds" (docs/methods.md §2).
            assert!(b > 0.0 && b < 100.0, "K1={k1} K2={k2}: {b}");
        }
    }
}
