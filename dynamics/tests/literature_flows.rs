//! Issue 15's acceptance, as a user of the crate would write it: chaotic flows of the
//! literature defined here (through `DynamicalSystem` only), their published largest
//! Lyapunov exponents, and the estimators' presets.
//!
//! Published values (natural log, per time unit):
//! - Rössler (a = b = 0.2, c = 5.7): 0.0714 (J. C. Sprott, *Chaos and Time-Series Analysis*,
//!   Oxford 2003, Appendix A);
//! - Sprott's case B (`ẋ = yz, ẏ = x − y, ż = 1 − xy`): 0.2101 (J. C. Sprott, "Some simple
//!   chaotic flows", Phys. Rev. E 50, R647, 1994, Table I);
//! - Chen (a = 35, b = 3, c = 28; G. Chen & T. Ueta 1999): 2.0272, the value of Sprott's
//!   tabulation of Lyapunov spectra of common flows.
//!
//! The 1 % of the value preset is the requirement; the preset's own stop is a 95 %
//! half-width of 1 %. Coverage counts the starts whose 95 % Student-t interval (the sign
//! preset's stated uncertainty) contains the published value; nominally 95 of 100.

use dynamics::ode::{Dopri5, SolverOptions};
use dynamics::prelude::*;

struct Flow {
    name: &'static str,
    n: usize,
    f: fn(f64, &[f64], &mut [f64]),
    x0: &'static [f64],
    published: f64,
}

impl DynamicalSystem for Flow {
    fn dim(&self) -> usize {
        self.n
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        (self.f)(t, y, dy)
    }
}

const FLOWS: [Flow; 3] = [
    Flow {
        name: "Rössler",
        n: 3,
        f: |_, y, d| {
            d[0] = -y[1] - y[2];
            d[1] = y[0] + 0.2 * y[1];
            d[2] = 0.2 + y[2] * (y[0] - 5.7);
        },
        x0: &[1.0, 1.0, 1.0],
        published: 0.0714,
    },
    Flow {
        name: "Sprott B",
        n: 3,
        f: |_, y, d| {
            d[0] = y[1] * y[2];
            d[1] = y[0] - y[1];
            d[2] = 1.0 - y[0] * y[1];
        },
        x0: &[0.1, 0.1, 0.1],
        published: 0.2101,
    },
    Flow {
        name: "Chen",
        n: 3,
        f: |_, y, d| {
            d[0] = 35.0 * (y[1] - y[0]);
            d[1] = (28.0 - 35.0) * y[0] - y[0] * y[2] + 28.0 * y[1];
            d[2] = y[0] * y[1] - 3.0 * y[2];
        },
        x0: &[-10.0, 0.0, 37.0],
        published: 2.0272,
    },
];

#[test]
fn value_preset_is_within_one_percent_of_the_published_exponents() {
    for f in &FLOWS {
        let e = Lyapunov::new(f).preset(Preset::Value).run(f.x0).unwrap();
        let rel = e.lle() / f.published - 1.0;
        assert!(rel.abs() <= 0.01, "{}: {} ({rel:+.4})", f.name, e.lle());
        assert_eq!(e.verdict(), Verdict::Chaotic, "{}", f.name);
    }
}

/// 100 starts on each attractor (states 37 time units apart along one trajectory after a
/// 500-unit transient). Each run averages 1000–2000 units, so neighbouring starts share
/// much of their trajectory: the count is evidence of coverage, not 100 independent trials.
#[test]
fn sign_preset_interval_covers_the_published_exponents() {
    for f in &FLOWS {
        let tight = SolverOptions {
            rtol: 1e-9,
            atol: 1e-11,
            ..SolverOptions::default()
        };
        let mut orbit = Dopri5::new(f, 0.0, f.x0, tight).unwrap();
        orbit.integrate_to(500.0).unwrap();
        let (mut covered, mut chaotic) = (0, 0);
        for k in 1..=100 {
            let t0 = 500.0 + 37.0 * k as f64;
            let x = orbit.integrate_to(t0).unwrap();
            let e = Lyapunov::new(f).start_time(t0).run(&x).unwrap();
            let (lo, hi) = e.interval95();
            covered += usize::from(lo <= f.published && f.published <= hi);
            chaotic += usize::from(e.verdict() == Verdict::Chaotic);
        }
        // A 95 % interval covers 95 of 100 starts on average; the count of independent starts
        // would fall below 90 with probability 1.1 % (binomial), and these are correlated,
        // so 90 is the least count that still says "about 95 %". (Chen: 92 since the
        // deterministic elementary functions of issue 26, which move every trajectory by
        // its last bits; the other flows are unchanged in kind.)
        eprintln!("{}: covered in {covered} of 100", f.name);
        assert!(covered >= 90, "{}: covered in {covered} of 100", f.name);
        assert_eq!(chaotic, 100, "{}", f.name);
    }
}

/// Van der Pol, `x'' − μ(1 − x²)x' + x = 0` with μ = 1: an autonomous limit cycle, whose
/// largest exponent is the neutral 0. Never chaotic, from any of several starts.
#[test]
fn a_limit_cycle_is_never_chaotic() {
    let vdp = Flow {
        name: "Van der Pol",
        n: 2,
        f: |_, y, d| {
            d[0] = y[1];
            d[1] = (1.0 - y[0] * y[0]) * y[1] - y[0];
        },
        x0: &[0.0, 0.0],
        published: 0.0,
    };
    for x0 in [[0.1, 0.0], [2.0, 0.0], [-1.0, 3.0], [0.0, -0.5], [3.0, 3.0]] {
        for preset in [Preset::Sign, Preset::Value] {
            let e = Lyapunov::new(&vdp).preset(preset).run(&x0).unwrap();
            assert_ne!(
                e.verdict(),
                Verdict::Chaotic,
                "{} from {x0:?}: {e:?}",
                vdp.name
            );
        }
    }
}

/// `x'' + 0.5 x' + x = 0`: both exponents are −0.25 (the real part of the eigenvalues
/// −0.25 ± 0.968i). Once the reference is below `atol`, only the companions' frame in the
/// step-size control keeps the estimate right; the estimator without it is measured too.
#[test]
fn a_decaying_trajectory_gets_its_exponents_to_1e_4() {
    let damped = Flow {
        name: "damped",
        n: 2,
        f: |_, y, d| {
            d[0] = y[1];
            d[1] = -0.5 * y[1] - y[0];
        },
        x0: &[1.0, 0.0],
        published: -0.25,
    };
    let e = Lyapunov::new(&damped).spectrum().run(damped.x0).unwrap();
    for l in &e.exponents {
        assert!((l + 0.25).abs() <= 1e-4, "{e:?}");
    }
    assert_eq!(e.verdict(), Verdict::Regular);
    // The same settings with the reference-only control (`reference_control_only`, as the
    // oscillator's studies integrate, whose trajectories do not decay to rest) are off by ten times more
    // (measured 5.6e-4 against 5.5e-5).
    let old = Lyapunov::new(&damped)
        .spectrum()
        .reference_control_only()
        .run(damped.x0)
        .unwrap();
    assert!((old.lle() + 0.25).abs() > 3e-4, "{old:?}");
}

#[test]
fn a_state_of_the_wrong_length_is_a_typed_error() {
    let f = &FLOWS[0];
    for method in [
        Method::Perturbation { delta: 1e-6 },
        Method::AxisJacobian {
            delta: 1e-4,
            step: 0.01,
        },
    ] {
        let e = Lyapunov::new(f)
            .method(method)
            .run(&[1.0, 1.0])
            .unwrap_err();
        assert_eq!(
            e,
            LyapunovError::DimensionMismatch {
                expected: 3,
                got: 2
            }
        );
    }
}

/// `ẋ = x`: the state grows until `x ± δq` rounds to `x` (near t = 15 for δ = 1e-6); the
/// error says the trajectory diverged, with the estimate of the blocks before (λ1 = 1).
#[test]
fn a_diverging_trajectory_is_a_typed_error_with_the_estimate_so_far() {
    let growth = Flow {
        name: "growth",
        n: 1,
        f: |_, y, d| d[0] = y[0],
        x0: &[1.0],
        published: 1.0,
    };
    let run = |bound: Option<f64>| {
        let b = Lyapunov::new(&growth)
            .transient(0.0)
            .average(100.0)
            .blocks(20)
            .no_early_stop();
        match bound {
            Some(x) => b.escape_bound(x),
            None => b,
        }
        .run(growth.x0)
        .unwrap_err()
    };
    // By default the orbit counts as escaped once it is 10³ times beyond its start
    // (t = ln 1000 = 6.9), with the blocks before.
    let err = run(None);
    let LyapunovError::Escaped { t, bound, .. } = &err else {
        panic!("{err:?}");
    };
    assert!((t - 1000f64.ln()).abs() < 0.2 && *bound == 1e3, "{err}");
    assert!((err.so_far().unwrap().lle() - 1.0).abs() < 1e-6, "{err}");
    // Without the bound it runs until δ no longer resolves the linearised flow.
    let err = run(Some(f64::INFINITY));
    let LyapunovError::Diverged { t, so_far } = &err else {
        panic!("{err:?}");
    };
    assert!((5.0..=40.0).contains(t), "{err}");
    let so_far = so_far.as_ref().expect("blocks before the divergence");
    assert!((so_far.lle() - 1.0).abs() < 1e-6, "{so_far:?}");
    assert!(
        err.to_string().starts_with("trajectory diverged at t = "),
        "{err}"
    );
    assert!(
        err.to_string().contains("estimate so far: λ1 = 1.0000"),
        "{err}"
    );
}
