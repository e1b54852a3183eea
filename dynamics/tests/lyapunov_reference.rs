//! Lyapunov estimators against systems with published exponents.

use dynamics::lyapunov::{
    ErrorControl, Lyapunov, LyapunovError, LyapunovEstimate, LyapunovSettings, Method, Mode,
};
use dynamics::ode::SolverOptions;
use dynamics::system::DynamicalSystem;
use dynamics::systems::{Lorenz, Molaie};

/// An estimate with whole settings, `TIGHT` tolerances and the studies' step-size control
/// (reference trajectory only), as these checks were made.
fn run<S: DynamicalSystem>(
    sys: S,
    x0: &[f64],
    s: &LyapunovSettings,
) -> Result<LyapunovEstimate, LyapunovError> {
    Lyapunov::with_settings(sys, *s, TIGHT)
        .reference_control_only()
        .run(x0)
}

fn spectrum_settings(method: Method, t_average: f64) -> LyapunovSettings {
    LyapunovSettings {
        mode: Mode::Spectrum,
        method,
        t_transient: 100.0,
        t_average,
        blocks: 10,
        early_stop: None,
        max_growth: 10.0,
        control: ErrorControl::Reference,
    }
}

const TIGHT: SolverOptions = SolverOptions {
    rtol: 1e-9,
    atol: 1e-9,
    h_max: 1.0,
    h_init: None,
    max_steps: 50_000_000,
    error_components: None,
};

#[test]
fn molaie_perturbation_matches_tangent_and_classifies() {
    // Molaie et al. (2013): periodic at a = 3.30, chaotic at a = 3.40; divergence −4.
    for a in [3.30, 3.35, 3.40] {
        let sys = Molaie { a };
        let exact = spectrum_settings(Method::Tangent, 2000.0);
        let pert = spectrum_settings(Method::Perturbation { delta: 1e-4 }, 2000.0);
        let e = run(sys, &Molaie::X0, &exact).unwrap();
        let p = run(sys, &Molaie::X0, &pert).unwrap();
        assert!(
            (e.lle() - p.lle()).abs() <= 0.003,
            "a = {a}: tangent {} vs perturbation {}",
            e.lle(),
            p.lle()
        );
        for est in [&e, &p] {
            let sum: f64 = est.exponents.iter().sum();
            assert!((sum + 4.0).abs() <= 0.04, "a = {a}: sum {sum}");
        }
        if a == 3.30 {
            // Periodic: λ1 is the zero exponent of the flow direction (within its error),
            // λ2 clearly negative.
            assert!(p.lle().abs() < 3.0 * p.uncertainty[0].max(1e-3), "{p:?}");
            assert!(p.exponents[1] < -0.05, "{p:?}");
        }
        if a == 3.40 {
            assert!(p.lle() > 10.0 * p.uncertainty[0] && p.lle() > 0.03, "{p:?}");
            assert!(p.chaotic());
        }
    }
}

#[test]
fn lorenz_matches_sprott() {
    // Sprott, Chaos and Time-Series Analysis (2003), Table A.1: 0.9056, 0, −14.5723.
    for method in [Method::Tangent, Method::Perturbation { delta: 1e-4 }] {
        let s = spectrum_settings(method, 2000.0);
        let e = run(Lorenz::default(), &[1.0, 1.0, 1.0], &s).unwrap();
        let l = &e.exponents;
        assert!((l[0] - 0.9056).abs() <= 0.02 * 0.9056, "{method:?}: {l:?}");
        assert!(
            (l[2] + 14.5723).abs() <= 0.01 * 14.5723,
            "{method:?}: {l:?}"
        );
        assert!(l[1].abs() < 0.01, "{method:?}: {l:?}");
    }
}

#[test]
fn largest_only_mode_equals_first_spectrum_column() {
    // The first frame column evolves independently of the others, so with shared steps
    // both modes produce the same λ1; they differ only through when the frame is
    // re-orthonormalised (the contracting columns trigger it earlier in spectrum mode),
    // an O(δ) nonlinear effect: 1e-6 is far below the 1e-3 scale of interest.
    let sys = Molaie { a: 3.40 };
    let mut s = spectrum_settings(Method::Perturbation { delta: 1e-6 }, 500.0);
    let full = run(sys, &Molaie::X0, &s).unwrap();
    s.mode = Mode::Largest;
    let one = run(sys, &Molaie::X0, &s).unwrap();
    assert_eq!(one.exponents.len(), 1);
    assert!(
        (one.lle() - full.lle()).abs() < 1e-6,
        "{} vs {}",
        one.lle(),
        full.lle()
    );
}

/// The paper's estimator (axis-wise central differences of the RK4 one-step map, δ = 1e-4,
/// h = 0.005) on the smooth validation systems: there δ = 1e-4 is small against the
/// attractor, so it must agree with the exact tangent method. Both are independent
/// trajectories (fixed RK4 steps vs adaptive Dormand–Prince), so "agree" means within three
/// combined standard errors, plus RK4's O(h⁴) bias, which is far below that at h = 0.005.
#[test]
fn paper_estimator_matches_tangent_on_smooth_systems() {
    let paper = |t_average| LyapunovSettings {
        method: Method::PAPER,
        ..spectrum_settings(Method::PAPER, t_average)
    };
    let check = |name: &str,
                 p: &dynamics::lyapunov::LyapunovEstimate,
                 e: &dynamics::lyapunov::LyapunovEstimate| {
        for j in 0..3 {
            let tol = 3.0 * (p.uncertainty[j].powi(2) + e.uncertainty[j].powi(2)).sqrt();
            assert!(
                (p.exponents[j] - e.exponents[j]).abs() <= tol.max(2e-3),
                "{name} λ{}: paper {} ± {} vs tangent {} ± {}",
                j + 1,
                p.exponents[j],
                p.uncertainty[j],
                e.exponents[j],
                e.uncertainty[j]
            );
        }
    };
    let sys = Molaie { a: 3.40 };
    let s = paper(2000.0);
    let p = run(sys, &Molaie::X0, &s).unwrap();
    let exact = spectrum_settings(Method::Tangent, 2000.0);
    let e = run(sys, &Molaie::X0, &exact).unwrap();
    check("Molaie a = 3.40", &p, &e);
    assert!(p.chaotic() && p.lle() > 10.0 * p.uncertainty[0], "{p:?}");
    // The map's Jacobian determinant is the flow's over one step: the exponents sum to the
    // divergence, −4.
    let sum: f64 = p.exponents.iter().sum();
    assert!((sum + 4.0).abs() < 1e-3, "sum {sum}");

    let l = paper(1000.0);
    let p = run(Lorenz::default(), &[1.0, 1.0, 1.0], &l).unwrap();
    let exact = spectrum_settings(Method::Tangent, 1000.0);
    let e = run(Lorenz::default(), &[1.0, 1.0, 1.0], &exact).unwrap();
    check("Lorenz", &p, &e);
    // Sprott (2003): 0.9056, 0, −14.5723.
    assert!((p.exponents[0] - 0.9056).abs() <= 0.02 * 0.9056, "{p:?}");
    assert!((p.exponents[2] + 14.5723).abs() <= 0.01 * 14.5723, "{p:?}");
}

#[test]
fn paper_estimator_rejects_a_state_of_the_wrong_length() {
    let s = LyapunovSettings::paper();
    let e = run(Molaie { a: 3.4 }, &[1.0, 2.0], &s).unwrap_err();
    assert!(
        matches!(
            e,
            LyapunovError::DimensionMismatch {
                expected: 3,
                got: 2
            }
        ),
        "{e:?}"
    );
    let e = run(
        Molaie { a: 3.4 },
        &[1.0],
        &spectrum_settings(Method::Tangent, 1.0),
    )
    .unwrap_err();
    assert!(
        matches!(e, LyapunovError::DimensionMismatch { .. }),
        "{e:?}"
    );
}
