//! The presets P0–P5 (docs/methods.md §1) with the paper's budgets and initial designs, and
//! the evaluation settings of each quantity.

use super::{PaperFigures, Problem, ProblemError, Qoi};
use crate::sampling::SamplerKind;
use dynamics::eval::EvalSettings;
use dynamics::lyapunov::Method;
use dynamics::params::{ParamName, RawParams};

/// A preset: P0–P5 of docs/methods.md §1 with the paper's budget and initial design; the sampler is the
/// paper's for P0 (EIGF) and the default classification sampler (guided MiVor) for P1–P5
/// (`coordinator paper` runs the paper's MiVor beside it).
pub fn preset(name: &str) -> Result<Problem, ProblemError> {
    use ParamName::*;
    let p = |omega, k1, k2, mu_k| {
        let mut r = RawParams::default();
        r.set(Omega, omega).set(K1, k1).set(K2, k2).set(MuK, mu_k);
        r
    };
    let cls = |positive, negative| Some(PaperFigures::Classification { positive, negative });
    let (qoi, vary, base, sampler, budget, initial, paper) =
        match name.to_ascii_uppercase().as_str() {
            "P0" => (
                Qoi::StickingTime,
                vec![(K1, 0.5, 1.0), (K2, 0.0, 0.6)],
                p(0.6, 0.75, 0.3, 0.15),
                SamplerKind::Eigf,
                60,
                20,
                Some(PaperFigures::Regression {
                    mae: 0.16,
                    rmae: 1.00,
                    rmse: 0.22,
                    r2: 0.97,
                }),
            ),
            "P1" => (
                Qoi::Lle,
                vec![(Omega, 0.2, 1.0)],
                p(0.6, 1.0, 0.0, 0.15),
                SamplerKind::GuidedMiVorUv,
                35,
                5,
                cls(99.11, 99.23),
            ),
            "P2" => (
                Qoi::Lle,
                vec![(K1, 0.5, 1.0), (K2, 0.0, 0.5)],
                p(0.6, 0.75, 0.25, 0.15),
                SamplerKind::GuidedMiVorUv,
                65,
                10,
                cls(98.93, 99.91),
            ),
            "P3" => (
                Qoi::Lle,
                vec![(K2, 0.0, 0.5), (MuK, 0.08, 0.18)],
                p(0.6, 1.0, 0.25, 0.15),
                SamplerKind::GuidedMiVorUv,
                105,
                5,
                cls(98.53, 99.19),
            ),
            "P4" => (
                Qoi::Lle,
                vec![(K1, 0.5, 1.0), (K2, 0.0, 0.6)],
                p(0.7, 0.75, 0.3, 0.15),
                SamplerKind::GuidedMiVorUv,
                115,
                5,
                cls(97.12, 97.32),
            ),
            "P5" => (
                Qoi::Lle,
                vec![(Omega, 0.6, 0.9), (K2, 0.0, 0.5), (MuK, 0.10, 0.15)],
                p(0.75, 1.0, 0.25, 0.125),
                SamplerKind::GuidedMiVorUv,
                125,
                5,
                cls(98.0, 98.0),
            ),
            _ => {
                return Err(ProblemError::UnknownPreset {
                    name: name.to_owned(),
                })
            }
        };
    let d = vary.len();
    let mut eval = preset_eval(qoi);
    if matches!(name.to_ascii_uppercase().as_str(), "P3" | "P5") {
        // μk down to 0.08 (P3) and 0.10 (P5): RK4 at 0.005 s is unstable on the bristle
        // dynamics below μk ≈ 0.10-0.11 (λ1 of 3-24 1/s at 1745 of 10 000 P3 points), at
        // 0.0025 s it is stable over both boxes (docs/lyapunov-estimators.md).
        if let Some(l) = eval.lyapunov.as_mut() {
            l.method = Method::AxisJacobian {
                delta: dynamics::lyapunov::PAPER_DELTA,
                step: PAPER_SMALL_MU_MAP_STEP,
            };
        }
    }
    let problem = Problem {
        name: name.to_ascii_uppercase(),
        qoi,
        reference_size: match d {
            1 => 5000,
            2 => 10000,
            _ => 15000,
        },
        vary,
        base,
        eval,
        sampler,
        budget,
        initial,
        paper,
        ..Problem::defaults(qoi)
    };
    problem.validate()?;
    Ok(problem)
}

/// Map step of the paper's estimator on the presets whose μk goes below 0.15 (P3, P5).
pub const PAPER_SMALL_MU_MAP_STEP: f64 = 0.0025;

/// Evaluation settings of the presets: LLE problems use the paper's estimator
/// ([`EvalSettings::paper`]), which made the paper's maps.
pub fn preset_eval(qoi: Qoi) -> EvalSettings {
    match qoi {
        Qoi::StickingTime | Qoi::Model => EvalSettings::sticking_only(),
        Qoi::Lle => EvalSettings::paper(),
    }
}

/// Default evaluation settings of a quantity in a custom problem: for the LLE the
/// small-δ perturbation estimator on the adaptive integration (better converged than the
/// paper's; `lle_method = "paper"` selects that one).
pub fn default_eval(qoi: Qoi) -> EvalSettings {
    match qoi {
        Qoi::StickingTime | Qoi::Model => EvalSettings::sticking_only(),
        Qoi::Lle => EvalSettings::default(),
    }
}
