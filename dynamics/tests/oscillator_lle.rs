//! The Lyapunov exponent of the friction oscillator: consistency between modes, sign
//! reliability against stricter settings, and one integration for both quantities.

use dynamics::eval::{evaluate, sticking_time, EvalSettings};
use dynamics::lyapunov::{LyapunovSettings, Mode};
use dynamics::parallel::parallel_map;
use dynamics::params::{ParamName, Params, RawParams};

/// Problem P1 (docs/methods.md §1): K1 = 1, K2 = 0, μk = 0.15, Ω varies in [0.2, 1.0].
fn p1(omega: f64) -> Params {
    let mut r = RawParams::default();
    r.set(ParamName::K1, 1.0)
        .set(ParamName::K2, 0.0)
        .set(ParamName::Omega, omega);
    r.check().unwrap()
}

fn lle_with(p: &Params, s: &EvalSettings) -> (f64, f64) {
    let l = evaluate(p, s).unwrap().lyapunov.unwrap();
    (l.lle(), l.uncertainty[0])
}

fn threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

#[test]
fn sign_at_defaults_matches_stricter_settings() {
    // 20 P1 points; stricter: half the tolerances, twice the averaging, no early stop.
    let omegas: Vec<f64> = (0..20)
        .map(|i| 0.2 + 0.8 * (i as f64 + 0.5) / 20.0)
        .collect();
    let def = EvalSettings::default();
    let mut strict = def;
    strict.solver.rtol /= 2.0;
    strict.solver.atol /= 2.0;
    let l = strict.lyapunov.as_mut().unwrap();
    l.t_average *= 2.0;
    l.blocks *= 2;
    l.early_stop = None;
    let pairs = parallel_map(&omegas, threads(), |&o| {
        let p = p1(o);
        (lle_with(&p, &def), lle_with(&p, &strict))
    });
    let mut compared = 0;
    for (o, ((a, ua), (b, _))) in omegas.iter().zip(&pairs) {
        if a.abs() > *ua {
            compared += 1;
            assert_eq!(
                *a >= 0.0,
                *b >= 0.0,
                "Ω = {o}: default {a} ± {ua}, strict {b}"
            );
        }
    }
    assert!(compared >= 15, "only {compared} of 20 points were decisive");
}

#[test]
fn largest_only_and_spectrum_agree_in_sign() {
    let omegas = [0.25, 0.44, 0.5, 0.6, 0.88, 0.92];
    let one = EvalSettings::default();
    let mut full = one;
    full.lyapunov = Some(LyapunovSettings {
        mode: Mode::Spectrum,
        ..LyapunovSettings::perturbation()
    });
    let res = parallel_map(&omegas, threads(), |&o| {
        let p = p1(o);
        let a = evaluate(&p, &one).unwrap().lyapunov.unwrap();
        let b = evaluate(&p, &full).unwrap().lyapunov.unwrap();
        (a, b)
    });
    for (o, (a, b)) in omegas.iter().zip(res) {
        assert_eq!(b.exponents.len(), 3);
        // Ordered spectrum, and the bristle makes the last exponent strongly negative.
        assert!(b.exponents[0] >= b.exponents[1] && b.exponents[1] >= b.exponents[2]);
        if a.lle().abs() > 3.0 * a.uncertainty[0] {
            assert_eq!(a.chaotic(), b.chaotic(), "Ω = {o}: {a:?} vs {b:?}");
        }
    }
}

#[test]
fn one_integration_gives_both_quantities() {
    // The sticking time measured along the Lyapunov run (looser default tolerances, error
    // control on the reference) matches the sticking-time-only evaluation to 1e-3 s.
    // Regular points only: in chaos the sticking time depends on the integration error.
    for o in [0.5, 0.6, 0.75] {
        let p = p1(o);
        let both = evaluate(&p, &EvalSettings::default()).unwrap();
        let alone = sticking_time(&p, &EvalSettings::sticking_only()).unwrap();
        assert!(both.lyapunov.is_some());
        assert!(
            (both.sticking_time - alone.sticking_time).abs() <= 1e-3,
            "Ω = {o}: {} vs {}",
            both.sticking_time,
            alone.sticking_time
        );
    }
}
