//! No panic is reachable from the estimators' public API (issue 28): random systems of
//! dimension 0–6 (linear, with a quadratic term, with a right-hand side that turns NaN
//! below y_0 = −2, where some starts and perturbed copies begin),
//! random settings through every builder call, random starts (non-finite included), and
//! random interval levels. Every run ends in `Ok` or a typed `Err` whose message is not
//! empty; the runs are kept short (averaging ≤ 40 units, small step budgets) so that the
//! whole property costs seconds. `NO_PANIC_SHOW=1` prints each case's outcome (with
//! `--nocapture`), to see which paths the cases reach: on 256 cases about a tenth end in a
//! value, the rest in validation errors and in escapes, divergences, NaN from the system,
//! blocks too short, degenerate frames and spent step budgets.

use dynamics::prelude::*;
use proptest::prelude::*;

/// `ẏ = A y + c (y_0² e_last)`, and, if `domain`, `+ 0·√(y_0 + 2)` on every component (NaN
/// once `y_0 < −2`). With `jacobian`, the exact Jacobian for the tangent method.
#[derive(Debug, Clone)]
struct Random {
    n: usize,
    a: Vec<f64>,
    c: f64,
    domain: bool,
    jacobian: bool,
}

impl DynamicalSystem for Random {
    fn dim(&self) -> usize {
        self.n
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        let n = self.n;
        for (d, row) in dy.iter_mut().zip(self.a.chunks_exact(n.max(1))) {
            *d = row.iter().zip(y).map(|(a, v)| a * v).sum();
        }
        if n > 0 {
            dy[n - 1] += self.c * y[0] * y[0];
            if self.domain {
                let r = 0.0 * (y[0] + 2.0).sqrt();
                dy.iter_mut().for_each(|d| *d += r);
            }
        }
    }
    fn jacobian(&self, _t: f64, y: &[f64], j: &mut [f64]) -> bool {
        if !self.jacobian {
            return false;
        }
        j.copy_from_slice(&self.a);
        if self.n > 0 {
            j[(self.n - 1) * self.n] += 2.0 * self.c * y[0];
        }
        true
    }
}

/// A system and a start: of the system's dimension nine times in ten, else of another.
fn system_and_start() -> impl Strategy<Value = (Random, Vec<f64>)> {
    (0usize..=6)
        .prop_flat_map(|n| {
            let len = prop_oneof![9 => Just(n), 1 => 0usize..=7];
            (
                Just(n),
                prop::collection::vec(-1.5f64..1.0, n * n),
                -0.5f64..0.5,
                any::<bool>(),
                any::<bool>(),
                len.prop_flat_map(|len| {
                    prop_oneof![
                        9 => prop::collection::vec(-3.0f64..3.0, len),
                        1 => prop::collection::vec(odd(-2.0..2.0), len),
                    ]
                }),
            )
        })
        .prop_map(|(n, a, c, domain, jacobian, x0)| {
            (
                Random {
                    n,
                    a,
                    c,
                    domain,
                    jacobian,
                },
                x0,
            )
        })
}

/// A value for a time or tolerance: mostly sensible, sometimes absurd.
fn odd(sensible: std::ops::Range<f64>) -> impl Strategy<Value = f64> {
    prop_oneof![
        30 => sensible,
        1 => Just(0.0),
        1 => Just(-1.0),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(1e-12),
    ]
}

#[derive(Debug, Clone)]
struct Calls {
    preset: Option<Preset>,
    method: Option<Method>,
    transient: Option<f64>,
    average: Option<f64>,
    blocks: Option<usize>,
    no_early_stop: bool,
    spectrum: bool,
    rtol: Option<f64>,
    atol: Option<f64>,
    escape: Option<f64>,
    start_time: Option<f64>,
    reference_only: bool,
}

fn calls() -> impl Strategy<Value = Calls> {
    let method = prop_oneof![
        Just(None),
        odd(1e-8..1e-2).prop_map(|delta| Some(Method::Perturbation { delta })),
        Just(Some(Method::Tangent)),
        (
            odd(1e-6..1e-2),
            prop_oneof![Just(0.01), Just(0.05), Just(0.3), Just(-0.1)]
        )
            .prop_map(|(delta, step)| Some(Method::AxisJacobian { delta, step })),
    ];
    (
        (
            prop::option::of(prop_oneof![Just(Preset::Sign), Just(Preset::Value)]),
            method,
            prop::option::of(odd(0.0..10.0)),
            prop::option::of(odd(0.5..40.0)),
            prop::option::of(0usize..30),
            any::<bool>(),
        ),
        (
            any::<bool>(),
            prop::option::of(odd(1e-9..1e-4)),
            prop::option::of(odd(1e-12..1e-6)),
            prop::option::of(odd(1.0..1e6)),
            prop::option::of(odd(-5.0..5.0)),
            any::<bool>(),
        ),
    )
        .prop_map(
            |(
                (preset, method, transient, average, blocks, no_early_stop),
                (spectrum, rtol, atol, escape, start_time, reference_only),
            )| Calls {
                preset,
                method,
                transient,
                average,
                blocks,
                no_early_stop,
                spectrum,
                rtol,
                atol,
                escape,
                start_time,
                reference_only,
            },
        )
}

/// The builder with `calls` applied; the value preset's cap and every absent time are
/// bounded so that a run stays short (the property is about panics, not about values).
fn build(sys: Random, c: &Calls) -> Lyapunov<Random> {
    let mut b = Lyapunov::new(sys);
    if let Some(p) = c.preset {
        b = b.preset(p);
    }
    b = b
        .transient(c.transient.unwrap_or(5.0))
        .average(c.average.unwrap_or(20.0));
    if let Some(m) = c.method {
        b = b.method(m);
    }
    if let Some(n) = c.blocks {
        b = b.blocks(n);
    }
    if c.no_early_stop {
        b = b.no_early_stop();
    }
    if c.spectrum {
        b = b.spectrum();
    }
    if let Some(r) = c.rtol {
        b = b.rtol(r);
    }
    if let Some(a) = c.atol {
        b = b.atol(a);
    }
    if let Some(e) = c.escape {
        b = b.escape_bound(e);
    }
    if let Some(t) = c.start_time {
        b = b.start_time(t);
    }
    if c.reference_only {
        b = b.reference_control_only();
    }
    let mut o = b.solver_options();
    o.max_steps = 20_000;
    b.solver(o)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn no_input_makes_the_estimators_panic(
        (sys, x0) in system_and_start(),
        c in calls(),
        level in odd(0.0..1.0),
    ) {
        let n = sys.n;
        let b = build(sys, &c);
        // The resolved settings and options can always be read.
        let _ = (b.settings(), b.solver_options());
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| b.run(&x0)));
        let result = outcome.map_err(|_| TestCaseError::fail(format!("panicked: {c:?} {x0:?}")))?;
        if std::env::var_os("NO_PANIC_SHOW").is_some() {
            eprintln!("{}", result.as_ref().map_or_else(|e| format!("err {e}"), |e| format!("ok {}", e.lle())));
        }
        match result {
            Ok(e) => {
                prop_assert!(!e.exponents.is_empty());
                let _ = (e.to_string(), e.verdict(), e.interval95(), e.met_target());
                match e.interval(level) {
                    Ok((lo, hi)) => prop_assert!(level > 0.0 && level < 1.0 && !(lo > hi)),
                    Err(err) => prop_assert!(!(level > 0.0 && level < 1.0), "{err}"),
                }
            }
            Err(err) => {
                prop_assert!(!err.to_string().is_empty());
                // A right-hand side's NaN is always named in the system's own numbering,
                // never leaked as an integrator error on the augmented system.
                prop_assert!(
                    !matches!(err, LyapunovError::Ode(dynamics::ode::OdeError::NonFiniteRhs { .. })),
                    "{err:?}"
                );
                if let LyapunovError::RhsNotFinite { component, .. } = &err {
                    prop_assert!(*component < n, "{err:?}");
                }
                // The estimate so far is a real one: at least one block, finite values.
                if let Some(e) = err.so_far() {
                    prop_assert!(!e.blocks.is_empty() && e.lle().is_finite(), "{err:?}");
                }
            }
        }
    }
}
