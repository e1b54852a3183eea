//! Determinism and batch invariants of the samplers (issue 5, items 3 and 5): the same seed
//! and the same observations in the same order give identical proposals; a batch holds `k`
//! distinct points away from the pending ones. Problem: `TANH_FRONT` and `TWO_BUMPS` from
//! `coordinator::sampling::testfns`.

use coordinator::sampling::testfns::{drive, TestFunction, Workers, TANH_FRONT, TWO_BUMPS};
use coordinator::sampling::{Sampler, SamplerConfig, SamplerKind};

fn study(f: &TestFunction, kind: SamplerKind, seed: u64) -> Box<dyn Sampler> {
    let mut cfg = SamplerConfig::new(kind, f.lower, f.upper, 30);
    cfg.seed = seed;
    let mut s = cfg.validate().expect("config").build().expect("sampler");
    // Three asynchronous workers: results come back out of order (order seeded too).
    drive(s.as_mut(), f, 30, Workers::Asynchronous(3), 11).expect("study");
    s
}

/// Same seed and observation order ⇒ bit-identical samples and next batch (exact equality
/// is the point here, so no tolerance); another seed ⇒ a different study.
#[test]
fn same_seed_same_proposals() {
    for (f, kind) in [
        (&TANH_FRONT, SamplerKind::Eigf),
        (&TANH_FRONT, SamplerKind::Mepe),
        (&TWO_BUMPS, SamplerKind::MiVor),
    ] {
        let mut a = study(f, kind, 5);
        let mut b = study(f, kind, 5);
        assert_eq!(a.samples(), b.samples(), "{kind:?}");
        assert_eq!(a.values(), b.values(), "{kind:?}");
        let pa = a.propose(4, &[]).expect("proposal");
        let pb = b.propose(4, &[]).expect("proposal");
        assert_eq!(pa, pb, "{kind:?}");
        let c = study(f, kind, 6);
        assert_ne!(a.samples(), c.samples(), "{kind:?}");
    }
}

/// `propose(k, pending)` gives `k` points in the box, pairwise distinct and away from the
/// pending points and the samples.
#[test]
fn batches_are_distinct_and_avoid_pending_points() {
    for (f, kind) in [
        (&TANH_FRONT, SamplerKind::Eigf),
        (&TANH_FRONT, SamplerKind::Mepe),
        (&TWO_BUMPS, SamplerKind::MiVor),
    ] {
        let mut s = study(f, kind, 1);
        let pending = s.propose(3, &[]).expect("first batch");
        assert_eq!(pending.len(), 3);
        let batch = s.propose(5, &pending).expect("second batch");
        assert_eq!(batch.len(), 5);
        let all: Vec<&Vec<f64>> = s.samples().iter().chain(&pending).chain(&batch).collect();
        for (i, p) in all.iter().enumerate() {
            assert!(p.iter().all(|v| (0.0..=1.0).contains(v)));
            for q in &all[i + 1..] {
                let dist: f64 = p.iter().zip(q.iter()).map(|(a, b)| (a - b).powi(2)).sum();
                assert!(dist.sqrt() > 1e-4, "{kind:?}: {p:?} and {q:?} coincide");
            }
        }
    }
}

/// The initial design comes first and the sampler waits (returns nothing) until its
/// results are in; observations are validated.
#[test]
fn initial_phase_and_input_errors() {
    let f = &TANH_FRONT;
    let cfg = SamplerConfig::new(SamplerKind::Eigf, f.lower, f.upper, 20);
    let mut s = cfg.validate().expect("config").build().expect("sampler");
    let first = s.propose(6, &[]).expect("design");
    let rest = s.propose(6, &first).expect("design");
    assert_eq!((first.len(), rest.len()), (6, 4));
    assert!(s.propose(2, &[]).expect("waiting").is_empty());
    assert!(s.surrogate().model().is_none());
    assert!(s.observe(&[0.5], 1.0).is_err());
    assert!(s.observe(&[0.5, 1.5], 1.0).is_err());
    assert!(s.observe(&[0.5, 0.5], f64::NAN).is_err());
    for p in first.iter().chain(&rest) {
        s.observe(p, f.eval(p)).expect("observation");
    }
    assert!(s.surrogate().model().is_some());
    assert_eq!(s.propose(2, &[]).expect("adaptive").len(), 2);
}

/// A 1-D level set with several windows: `sin(12 x) + 0.3` on `[0, 1]`.
const WINDOWS_1D: TestFunction = TestFunction {
    name: "windows-1d",
    lower: &[0.0],
    upper: &[1.0],
    f: |x| (12.0 * x[0]).sin() + 0.3,
};

/// `mivor-guided-uv` (the default) is `mivor-guided-u` step for step in one input, where
/// the variance step stays; in two inputs it takes no variance step — each goes to U — where
/// `mivor-guided-u` takes some.
#[test]
fn the_default_sends_variance_steps_to_u_in_two_or_more_inputs() {
    use coordinator::sampling::AdaptiveSampler;
    let run = |f: &TestFunction, kind: SamplerKind, budget: usize| {
        let mut cfg = SamplerConfig::new(kind, f.lower, f.upper, budget);
        cfg.seed = 3;
        cfg.initial = 6;
        let mut s = AdaptiveSampler::new(&cfg.validate().expect("config")).expect("sampler");
        drive(&mut s, f, budget, Workers::Synchronous(1), 1).expect("study");
        s
    };
    let u = run(&WINDOWS_1D, SamplerKind::GuidedMiVorU, 25);
    let uv = run(&WINDOWS_1D, SamplerKind::GuidedMiVorUv, 25);
    assert_eq!(u.samples(), uv.samples());
    let (_, s1) = u.mivor_state().unwrap();
    assert!(s1.variance > 0, "no variance step to keep: {s1:?}");
    let (_, stats) = uv.mivor_state().unwrap();
    assert_eq!((stats.variance, stats.guided_variance), (s1.variance, 0));
    let u = run(&TANH_FRONT, SamplerKind::GuidedMiVorU, 40);
    let uv = run(&TANH_FRONT, SamplerKind::GuidedMiVorUv, 40);
    let (_, su) = u.mivor_state().unwrap();
    let (_, suv) = uv.mivor_state().unwrap();
    assert!(su.variance > 0, "{su:?}");
    assert_eq!(su.guided_variance, 0, "{su:?}");
    assert_eq!(suv.variance, 0, "{suv:?}");
    assert!(suv.guided_variance > 0, "{suv:?}");
    assert_ne!(u.samples(), uv.samples());
}
