//! Criterion benchmarks of one sampler step at n = 200 samples, d = 3 (Hartmann-3): a
//! proposal plus the model update it needs (bordered Cholesky insertion and the scheduled
//! hyperparameter refit), amortised over one refit cycle of 5 steps (one full fit, four
//! local refinements with the default schedule), for EIGF, MEPE and MiVor; the proposal
//! alone; a batch of 4; and the one-shot baselines (design plus the fit at n = 200). Then the
//! classification samplers' proposal alone at n = 125, d = 3 (P5's budget).

use criterion::{black_box, criterion_main, BatchSize, Criterion};

use coordinator::sampling::{AdaptiveSampler, OneShotSampler, Sampler, SamplerConfig, SamplerKind};

mod common;
use common::{hartmann3, hartmann3_level};

/// A sampler of `kind` with `n` observations (a TPLHD of `n` as its initial design).
fn sampler_n(kind: SamplerKind, f: fn(&[f64]) -> f64, n: usize) -> AdaptiveSampler {
    let mut cfg = SamplerConfig::new(kind, &[0.0; 3], &[1.0; 3], 2 * n);
    cfg.initial = n;
    let mut s = AdaptiveSampler::new(&cfg.validate().expect("config")).expect("sampler");
    for p in s.propose(n, &[]).expect("design") {
        s.observe(&p, f(&p)).expect("observation");
    }
    s
}

/// A sampler of `kind` with 200 observations.
fn sampler(kind: SamplerKind, f: fn(&[f64]) -> f64) -> AdaptiveSampler {
    sampler_n(kind, f, 200)
}

const CYCLE: usize = 5;

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("samplers");
    g.sample_size(10);
    for (kind, f) in [
        (SamplerKind::Eigf, hartmann3 as fn(&[f64]) -> f64),
        (SamplerKind::Mepe, hartmann3),
        (SamplerKind::MiVor, hartmann3_level),
    ] {
        let base = sampler(kind, f);
        let name = format!("{kind:?}").to_lowercase();
        g.bench_function(format!("{name}_cycle_of_{CYCLE}_steps_n200_d3"), |b| {
            b.iter_batched(
                || base.clone(),
                |mut s| {
                    for _ in 0..CYCLE {
                        for p in s.propose(1, &[]).expect("proposal") {
                            s.observe(&p, f(&p)).expect("observation");
                        }
                    }
                    s
                },
                BatchSize::LargeInput,
            )
        });
        g.bench_function(format!("{name}_propose_1_n200_d3"), |b| {
            b.iter_batched(
                || base.clone(),
                |mut s| black_box(s.propose(1, &[]).expect("proposal")),
                BatchSize::LargeInput,
            )
        });
        g.bench_function(format!("{name}_propose_4_n200_d3"), |b| {
            b.iter_batched(
                || base.clone(),
                |mut s| black_box(s.propose(4, &[]).expect("proposal")),
                BatchSize::LargeInput,
            )
        });
    }
    for kind in [SamplerKind::Tplhd, SamplerKind::RandomLhs] {
        let cfg = SamplerConfig::new(kind, &[0.0; 3], &[1.0; 3], 200)
            .validate()
            .expect("config");
        let name = format!("{kind:?}").to_lowercase();
        g.bench_function(format!("{name}_design_and_fit_n200_d3"), |b| {
            b.iter(|| {
                let mut s = OneShotSampler::new(&cfg).expect("sampler");
                for p in s.propose(200, &[]).expect("design") {
                    s.observe(&p, hartmann3(&p)).expect("observation");
                }
                s
            })
        });
    }
    g.finish();
    // The classification samplers' proposal latency at P5's budget (n = 125, d = 3).
    let mut g = c.benchmark_group("classification_proposal");
    g.sample_size(10);
    for kind in [
        SamplerKind::GuidedMiVorUv,
        SamplerKind::GuidedMiVorU,
        SamplerKind::GuidedMiVor,
        SamplerKind::U,
        SamplerKind::Eff,
        SamplerKind::Sur,
        SamplerKind::SurBalanced,
    ] {
        let base = sampler_n(kind, hartmann3_level, 125);
        let name = format!("{kind:?}").to_lowercase();
        g.bench_function(format!("{name}_propose_1_n125_d3"), |b| {
            b.iter_batched(
                || base.clone(),
                |mut s| black_box(s.propose(1, &[]).expect("proposal")),
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

// A private module, so the undocumented function the macro generates is not public.
mod group {
    criterion::criterion_group!(samplers, super::benches);
}
criterion_main!(group::samplers);
