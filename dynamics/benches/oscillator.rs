//! Kernels of one evaluation: one right-hand-side call and one sticking-time evaluation.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use dynamics::eval::{evaluate, sticking_time, EvalSettings};
use dynamics::model::Oscillator;
use dynamics::params::Params;
use dynamics::params::{ParamName, RawParams};
use dynamics::system::DynamicalSystem;

fn rhs(c: &mut Criterion) {
    let o = Oscillator::new(Params::default());
    // A sliding state inside the α transition zone exercises every branch's arithmetic.
    let y = [0.1, 0.05, 0.0018];
    let mut dy = [0.0; 3];
    c.bench_function("rhs_call", |b| {
        b.iter(|| {
            o.rhs(black_box(1.234), black_box(&y), &mut dy);
            black_box(dy[1])
        })
    });
}

fn sticking(c: &mut Criterion) {
    let p = Params::default(); // P0 centre: K1 = 0.75, K2 = 0.3, Ω = 0.6
    let s = EvalSettings::sticking_only();
    let r = sticking_time(&p, &s).unwrap();
    eprintln!(
        "P0 centre: sticking time {} s, {:?}",
        r.sticking_time, r.stats
    );
    c.bench_function("sticking_time_p0_centre", |b| {
        b.iter(|| sticking_time(black_box(&p), &s).unwrap().sticking_time)
    });
}

fn p2_point(k1: f64, k2: f64) -> Params {
    let mut r = RawParams::default();
    r.set(ParamName::K1, k1)
        .set(ParamName::K2, k2)
        .set(ParamName::Omega, 0.6);
    r.check().unwrap()
}

fn lle(c: &mut Criterion) {
    let s = EvalSettings::default();
    let mut g = c.benchmark_group("lle_eval");
    g.sample_size(20);
    // A typical P2 point (clear negative LLE: early stop after 4 blocks) and the P2 centre
    // (LLE ≈ −0.005, close to zero: the whole 2000 s averaging is used).
    for (name, k1, k2) in [("p2_typical", 0.65, 0.35), ("p2_centre", 0.75, 0.25)] {
        let p = p2_point(k1, k2);
        let r = evaluate(&p, &s).unwrap();
        let l = r.lyapunov.as_ref().unwrap();
        eprintln!(
            "{name}: LLE {:.5} ± {:.5}, averaged {} s, sticking {:.4} s, {} RHS calls of the \
             augmented system ({} oscillator RHS)",
            l.lle(),
            l.uncertainty[0],
            l.t_averaged,
            r.sticking_time,
            r.stats.rhs_calls,
            3 * r.stats.rhs_calls
        );
        g.bench_function(name, |b| {
            b.iter(|| evaluate(black_box(&p), &s).unwrap().sticking_time)
        });
    }
    g.finish();
}

/// The roofline's inputs (issue 26): one right-hand side alone and in lanes, the
/// elementary functions, and one paper-estimator evaluation at identical work (800 s
/// averaging, no early stop) through the lanes and through the generic map.
fn lanes(c: &mut Criterion) {
    use dynamics::elementary::{exp, exp_lanes, ln, sin, sin_lanes};
    use dynamics::model::LANES;
    let o = Oscillator::new(Params::default());
    // States in and around the α transition zone, as the 7 states of a map step are.
    let x = [0.1; LANES];
    let v = [0.05, 0.051, 0.049, 0.05, 0.05, 0.05, 0.05, 0.05];
    let z = [
        0.0018, 0.0018, 0.0018, 0.0018, 0.0018, 0.00181, 0.00179, 0.0018,
    ];
    let mut dy = [[0.0; LANES]; 3];
    c.bench_function("rhs_lanes_8_states", |b| {
        b.iter(|| {
            o.rhs_lanes(black_box(0.01), [&x, black_box(&v), black_box(&z)], &mut dy);
            black_box(dy[1][0])
        })
    });
    let args: [f64; 8] = [-0.3, -1.2, -2.5, -0.01, -7.0, -0.6, -3.3, -0.09];
    c.bench_function("exp_scalar", |b| b.iter(|| exp(black_box(-1.25))));
    c.bench_function("exp_lanes_8", |b| b.iter(|| exp_lanes(black_box(args))));
    c.bench_function("sin_scalar", |b| b.iter(|| sin(black_box(123.4))));
    c.bench_function("sin_lanes_8", |b| b.iter(|| sin_lanes(black_box(args))));
    c.bench_function("ln_scalar", |b| b.iter(|| ln(black_box(1.0001))));
    c.bench_function("libm_exp", |b| b.iter(|| black_box(-1.25f64).exp()));
    c.bench_function("libm_sin", |b| b.iter(|| black_box(123.4f64).sin()));
}

fn paper_estimator(c: &mut Criterion) {
    use dynamics::lyapunov::{Lyapunov, LyapunovSettings};
    use dynamics::ode::SolverOptions;
    let mut s = LyapunovSettings::paper();
    s.early_stop = None;
    let solver = SolverOptions::default();
    let o = Oscillator::new(p2_point(0.75, 0.25));
    let mut g = c.benchmark_group("paper_estimator_800s");
    g.sample_size(10);
    g.bench_function("lanes", |b| {
        b.iter(|| {
            Lyapunov::with_settings(o, s, solver)
                .run(&[0.0; 3])
                .unwrap()
                .exponents[0]
        })
    });
    g.bench_function("generic", |b| {
        let gen = dynamics::system::Unspecialised(o);
        b.iter(|| {
            Lyapunov::with_settings(gen, s, solver)
                .run(&[0.0; 3])
                .unwrap()
                .exponents[0]
        })
    });
    g.finish();
}

// criterion_group! generates an undocumented public function.
#[allow(missing_docs)]
mod group {
    use super::*;
    criterion_group!(benches, rhs, sticking, lle, lanes, paper_estimator);
}
use group::benches;
criterion_main!(benches);
