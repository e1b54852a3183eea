//! The paper's Lyapunov estimator on the friction oscillator, against an independent
//! implementation of the same procedure (the figures quoted in
//! `docs/lyapunov-estimators.md`: RK4 with h = 0.005 s, central differences with δ = 1e-4 on
//! every axis, 200 s transient, 800 s average, from rest).

use dynamics::eval::{evaluate, EvalSettings};
use dynamics::lyapunov::Method;
use dynamics::params::{ParamName, RawParams};

fn p1_point(omega: f64) -> dynamics::params::Params {
    let mut r = RawParams::default();
    r.set(ParamName::Omega, omega)
        .set(ParamName::K1, 1.0)
        .set(ParamName::K2, 0.0);
    r.check().unwrap()
}

/// The literal procedure: no early stop, the whole 800 s average.
fn literal() -> EvalSettings {
    let mut s = EvalSettings::paper();
    if let Some(l) = s.lyapunov.as_mut() {
        l.early_stop = None;
    }
    s
}

#[test]
fn p1_regular_points_match_the_independent_implementation() {
    // Independent implementation: λ1 ≈ −0.021 at Ω = 0.20 and −0.010 at Ω = 0.30 (quoted to
    // two digits; the tolerance is that rounding plus 1e-3 for summation order and libm).
    for (omega, want) in [(0.20, -0.021), (0.30, -0.010)] {
        let e = evaluate(&p1_point(omega), &literal()).unwrap();
        let l = e.lyapunov.unwrap();
        assert!(
            (l.lle() - want).abs() <= 1.5e-3,
            "Ω = {omega}: {} ± {}",
            l.lle(),
            l.uncertainty[0]
        );
        assert!(!l.chaotic());
        assert_eq!(l.t_averaged, 800.0);
        // 200 s + 800 s of 0.005 s map steps, 7 one-step maps of 4 stages each.
        assert_eq!(l.stats.accepted, 200_000);
        assert_eq!(l.stats.rhs_calls, 200_000 * 28);
    }
}

#[test]
fn p1_chaotic_window_is_chaotic_and_h_changes_the_value_not_the_sign() {
    // Ω = 0.45 lies in the chaotic window 0.40–0.47 of the independent implementation.
    let e = evaluate(&p1_point(0.45), &literal()).unwrap();
    let l = e.lyapunov.unwrap();
    assert!(l.lle() > 2.0 * l.uncertainty[0], "{l:?}");
    // At Ω = 0.2 a finer map step moves the exponent (−0.035 at h = 0.001 in the independent
    // implementation) but keeps it negative.
    let mut fine = literal();
    if let Some(l) = fine.lyapunov.as_mut() {
        l.method = Method::AxisJacobian {
            delta: 1e-4,
            step: 0.001,
        };
    }
    let l = evaluate(&p1_point(0.2), &fine).unwrap().lyapunov.unwrap();
    assert!(
        (l.lle() + 0.035).abs() <= 4e-3,
        "{} ± {}",
        l.lle(),
        l.uncertainty[0]
    );
}

#[test]
fn sticking_time_does_not_depend_on_the_estimator() {
    // The paper's estimator measures the sticking time on its own adaptive integration with
    // the same tolerances as the perturbation estimator's reference trajectory, so both give
    // the same value up to the integrations' differences in step sequence (~1e-3 s).
    let p = p1_point(0.6);
    let a = evaluate(&p, &EvalSettings::paper()).unwrap().sticking_time;
    let b = evaluate(&p, &EvalSettings::default())
        .unwrap()
        .sticking_time;
    assert!((a - b).abs() < 2e-3, "{a} vs {b}");
}

#[test]
fn an_unstable_map_is_an_error_not_chaos() {
    // P3's corner μk = 0.08: RK4 at h = 0.005 s is beyond its stability limit on the bristle
    // dynamics (λ1 ≈ +18 1/s, no physical exponent of the oscillator exceeds 0.1 1/s); at
    // 0.0025 s it is stable and the exponent is small.
    let mut r = RawParams::default();
    r.set(ParamName::K1, 1.0)
        .set(ParamName::K2, 0.2)
        .set(ParamName::MuK, 0.08);
    let p = r.check().unwrap();
    let e = evaluate(&p, &EvalSettings::paper()).unwrap_err();
    assert!(
        matches!(e, dynamics::eval::EvalError::UnstableMap { step, .. } if step == 0.005),
        "{e}"
    );
    assert!(e.to_string().contains("--map-step"), "{e}");
    let mut fine = EvalSettings::paper();
    if let Some(l) = fine.lyapunov.as_mut() {
        l.method = Method::AxisJacobian {
            delta: 1e-4,
            step: 0.0025,
        };
    }
    let l = evaluate(&p, &fine).unwrap().lyapunov.unwrap();
    assert!(l.lle().abs() < 0.1, "{l:?}");
}
