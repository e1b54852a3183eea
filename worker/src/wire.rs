//! Mapping between the wire types of `protocol` and the worker's own types, and the
//! evaluation of one task message.

use dynamics::eval::{evaluate, EvalError, EvalSettings};
use dynamics::events::RootOptions;
use dynamics::lyapunov::{EarlyStop, ErrorControl, LyapunovError, LyapunovSettings, Method, Mode};
use dynamics::ode::SolverOptions;
use dynamics::params::{ParamError, Params, ZConvention};
use dynamics::sticking::StickingSettings;
use protocol::messages as wire;
use std::time::Instant;

/// Parameters as sent on the wire.
pub fn params_to_wire(p: &Params) -> wire::Params {
    wire::Params {
        m: p.m,
        v0: p.v0,
        d: p.d,
        mu_s: p.mu_s,
        vs: p.vs,
        u0: p.u0,
        n0: p.n0,
        sigma0: p.sigma0,
        sigma1: p.sigma1,
        sigma2: p.sigma2,
        omega: p.omega,
        k1: p.k1,
        k2: p.k2,
        mu_k: p.mu_k,
        z: match p.z {
            ZConvention::SteadyState { ratio } => wire::ZConvention::SteadyState { ratio },
            ZConvention::Constant { z_max, z_ba } => wire::ZConvention::Constant { z_max, z_ba },
        },
    }
}

/// Parameters from the wire, validated by the same rules as local input.
pub fn params_from_wire(w: &wire::Params) -> Result<Params, ParamError> {
    // An unchecked `Params` only carries the values into `to_raw`; `check` validates them.
    Params {
        m: w.m,
        v0: w.v0,
        d: w.d,
        mu_s: w.mu_s,
        vs: w.vs,
        u0: w.u0,
        n0: w.n0,
        sigma0: w.sigma0,
        sigma1: w.sigma1,
        sigma2: w.sigma2,
        omega: w.omega,
        k1: w.k1,
        k2: w.k2,
        mu_k: w.mu_k,
        z: match w.z {
            wire::ZConvention::SteadyState { ratio } => ZConvention::SteadyState { ratio },
            wire::ZConvention::Constant { z_max, z_ba } => ZConvention::Constant { z_max, z_ba },
        },
    }
    .to_raw()
    .check()
}

/// Settings as sent on the wire.
pub fn settings_to_wire(s: &EvalSettings) -> wire::EvalSettings {
    wire::EvalSettings {
        rtol: s.solver.rtol,
        atol: s.solver.atol,
        h_max: s.solver.h_max,
        max_steps: s.solver.max_steps,
        window_start: s.sticking.t_start,
        window_end: s.sticking.t_end,
        threshold: s.sticking.v_threshold,
        root_subdivisions: s.roots.subdivisions as u32,
        root_tolerance: s.roots.t_tol,
        lyapunov: s.lyapunov.map(|l| wire::LyapunovSettings {
            spectrum: l.mode == Mode::Spectrum,
            method: match l.method {
                Method::Perturbation { delta } => wire::LyapunovMethod::Perturbation { delta },
                Method::Tangent => wire::LyapunovMethod::Tangent,
                Method::AxisJacobian { delta, step } => {
                    wire::LyapunovMethod::AxisJacobian { delta, step }
                }
            },
            t_transient: l.t_transient,
            t_average: l.t_average,
            blocks: l.blocks as u32,
            early_stop: l.early_stop.map(|e| (e.min_blocks as u32, e.confidence)),
            max_growth: l.max_growth,
            control_reference_only: l.control == ErrorControl::Reference,
        }),
    }
}

/// Settings from the wire, validated.
pub fn settings_from_wire(w: &wire::EvalSettings) -> Result<EvalSettings, EvalError> {
    let s = EvalSettings {
        solver: SolverOptions {
            rtol: w.rtol,
            atol: w.atol,
            h_max: w.h_max,
            h_init: None,
            max_steps: w.max_steps,
            error_components: None,
        },
        sticking: StickingSettings {
            t_start: w.window_start,
            t_end: w.window_end,
            v_threshold: w.threshold,
        },
        roots: RootOptions {
            subdivisions: w.root_subdivisions as usize,
            t_tol: w.root_tolerance,
        },
        lyapunov: w.lyapunov.map(|l| LyapunovSettings {
            mode: if l.spectrum {
                Mode::Spectrum
            } else {
                Mode::Largest
            },
            method: match l.method {
                wire::LyapunovMethod::Perturbation { delta } => Method::Perturbation { delta },
                wire::LyapunovMethod::Tangent => Method::Tangent,
                wire::LyapunovMethod::AxisJacobian { delta, step } => {
                    Method::AxisJacobian { delta, step }
                }
            },
            t_transient: l.t_transient,
            t_average: l.t_average,
            blocks: l.blocks as usize,
            early_stop: l.early_stop.map(|(m, c)| EarlyStop {
                min_blocks: m as usize,
                confidence: c,
            }),
            max_growth: l.max_growth,
            control: if l.control_reference_only {
                ErrorControl::Reference
            } else {
                ErrorControl::All
            },
        }),
    };
    s.validate()?;
    Ok(s)
}

/// The model a worker serves besides the oscillator, with its identity.
pub struct Served<'a> {
    /// Its identity (as announced in the hello).
    pub id: &'a wire::ModelId,
    /// The model.
    pub model: &'a mut dyn crate::model::Model,
}

/// Evaluates a task message; every failure becomes a typed error in the result, never a
/// panic. A model's task is evaluated by `served` if it is that model.
pub fn run_task(task: &wire::Task, worker_id: u32, served: Option<Served<'_>>) -> wire::TaskResult {
    let start = Instant::now();
    let fail = |kind, message: String| wire::Outcome::Failed(wire::TaskError { kind, message });
    let mut stats = wire::StepStats::default();
    let outcome = match &task.job {
        wire::Job::Oscillator { params, settings } => {
            match (params_from_wire(params), settings_from_wire(settings)) {
                (Err(e), _) => fail(wire::TaskErrorKind::InvalidParams, e.to_string()),
                (_, Err(e)) => fail(wire::TaskErrorKind::InvalidSettings, e.to_string()),
                (Ok(p), Ok(s)) => match evaluate(&p, &s) {
                    Ok(e) => {
                        stats = wire::StepStats {
                            accepted: e.stats.accepted,
                            rejected: e.stats.rejected,
                            rhs_calls: e.stats.rhs_calls,
                        };
                        wire::Outcome::Values(values_to_wire(&e))
                    }
                    Err(EvalError::Lyapunov(LyapunovError::NoJacobian)) => fail(
                        wire::TaskErrorKind::Unsupported,
                        LyapunovError::NoJacobian.to_string(),
                    ),
                    Err(e) => fail(wire::TaskErrorKind::Integration, e.to_string()),
                },
            }
        }
        wire::Job::Model {
            model,
            params,
            timeout_ms,
        } => match served {
            Some(s) if s.id == model => {
                let timeout = std::time::Duration::from_millis(*timeout_ms);
                match crate::model::evaluate_checked(s.model, params, Some(timeout)) {
                    Ok(out) => wire::Outcome::Outputs(
                        out.iter()
                            .map(|o| wire::OutputValue {
                                value: o.value,
                                uncertainty: o.uncertainty,
                            })
                            .collect(),
                    ),
                    Err(f) => {
                        use crate::model::FailureKind as K;
                        let kind = match f.kind {
                            K::InvalidParams => wire::TaskErrorKind::InvalidParams,
                            K::Model => wire::TaskErrorKind::Model,
                            K::Timeout => wire::TaskErrorKind::Timeout,
                            K::BadAnswer => wire::TaskErrorKind::BadAnswer,
                        };
                        fail(kind, f.message())
                    }
                }
            }
            Some(s) => fail(
                wire::TaskErrorKind::Unsupported,
                format!(
                    "this worker serves model {} (fingerprint {:016x}), not {} ({:016x})",
                    s.id.name, s.id.fingerprint, model.name, model.fingerprint
                ),
            ),
            None => fail(
                wire::TaskErrorKind::Unsupported,
                format!(
                    "this worker serves the oscillator only, not model {} (start it with \
                     --model)",
                    model.name
                ),
            ),
        },
    };
    wire::TaskResult {
        task_id: task.task_id,
        attempt: task.attempt,
        worker_id,
        outcome,
        seconds: start.elapsed().as_secs_f64(),
        stats,
    }
}

/// The values of an evaluation as sent on the wire.
pub fn values_to_wire(e: &dynamics::eval::Evaluation) -> wire::Values {
    wire::Values {
        sticking_time: e.sticking_time,
        lyapunov: e.lyapunov.as_ref().map(|l| wire::Lyapunov {
            exponents: l.exponents.clone(),
            uncertainty: l.uncertainty.clone(),
            t_averaged: l.t_averaged,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_and_params_round_trip() {
        let s = EvalSettings::default();
        assert_eq!(settings_from_wire(&settings_to_wire(&s)).unwrap(), s);
        let s = EvalSettings::sticking_only();
        assert_eq!(settings_from_wire(&settings_to_wire(&s)).unwrap(), s);
        let p = Params::default();
        assert_eq!(params_from_wire(&params_to_wire(&p)).unwrap(), p);
    }

    #[test]
    fn bad_task_gives_typed_error() {
        let mut w = params_to_wire(&Params::default());
        w.m = -1.0;
        let task = wire::Task {
            task_id: 1,
            attempt: 1,
            job: wire::Job::Oscillator {
                params: w,
                settings: settings_to_wire(&EvalSettings::sticking_only()),
            },
        };
        let r = run_task(&task, 0, None);
        match r.outcome {
            wire::Outcome::Failed(e) => {
                assert_eq!(e.kind, wire::TaskErrorKind::InvalidParams);
                assert!(e.message.contains("parameter M must be > 0"));
            }
            other => panic!("expected failure, got {other:?}"),
        }
    }
}
