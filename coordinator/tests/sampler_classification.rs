//! Acceptance (issue 5, classification; the guided MiVor of issue 12 and SUR of issue 27
//! too): MiVor at a budget of 65 samples (10 initial TPLHD
//! points) on two 2-D level-set problems, mean `a_p(y ≥ 0)` and `a_p(y < 0)` over 10 seeds
//! ≥ 98 %, better than one-shot TPLHD of 65 points; and the batch check: 4 points per
//! proposal within 1 percentage point of the sequential accuracies.
//!
//! Problems (see `coordinator::sampling::testfns`), class 1 is `y ≥ 0`:
//! - `SMALL_BUMP`: a Gaussian bump of width 0.1 at (0.75, 0.45) cut at the level that
//!   leaves a disc of radius 0.078 — 1.91 % of the unit square (cf. the paper's P2, chaos
//!   on < 1 % of the domain). No initial TPLHD point lies in the disc.
//! - `TWO_BUMPS`: two Gaussian bumps (round at (0.25, 0.3), elongated at (0.72, 0.7)) cut at
//!   0.5: two disconnected target regions (cf. the paper's P3).
//!
//! Reference: a 10 000-point TPLHD per problem (docs/methods.md §7).
//!
//! The assertions use MiVor with the crowding rule of the authors' MATLAB code
//! (`FuhgJan/AdaptiveMIVor`, `OK_model.m`, `MiVor_function`): radius `0.35 S` instead of
//! the literal rule's `0.25 S` (docs/methods.md §6.6), and a crowded point replaced, with probability 0.8, by the point of
//! the chosen cell with the largest kriging variance rather than always by the MIPT point.
//! These are the defaults. MiVor with the literal rule (`literal_crowding`) is run and printed too: it
//! misses the 98 % bar on `a_p(y ≥ 0)` because nearly every exploitation step after the
//! first boundary hits becomes crowded and the budget drains into MIPT exploration (the
//! printed per-seed figures; summarised in `docs/reproduction-notes.md`).

use coordinator::metrics::class_accuracy;
use coordinator::sampling::testfns::{drive, TestFunction, Workers, SMALL_BUMP, TWO_BUMPS};
use coordinator::sampling::{SamplerConfig, SamplerKind};

const BUDGET: usize = 65;
const INITIAL: usize = 10;
const SEEDS: u64 = 10;

/// `(a_p(y ≥ 0), a_p(y < 0))` in percent.
fn accuracy(
    f: &TestFunction,
    kind: SamplerKind,
    workers: Workers,
    spec_crowding: bool,
    seed: u64,
) -> (f64, f64) {
    let mut cfg = SamplerConfig::new(kind, f.lower, f.upper, BUDGET);
    cfg.initial = INITIAL;
    cfg.seed = seed;
    if spec_crowding {
        cfg.mivor = cfg.mivor.literal_crowding();
    }
    let mut s = cfg.validate().expect("config").build().expect("sampler");
    drive(s.as_mut(), f, BUDGET, workers, seed).expect("study");
    assert_eq!(s.samples().len(), BUDGET);
    let (xr, yr) = f.reference(10_000).expect("reference");
    let (mean, _) = s.surrogate().predict_many(&xr).expect("prediction");
    let a = class_accuracy(&yr, &mean).expect("accuracy");
    (
        100.0 * a.positive.expect("class 1 present"),
        100.0 * a.negative.expect("class 2 present"),
    )
}

fn mean_accuracy(
    f: &TestFunction,
    kind: SamplerKind,
    workers: Workers,
    spec_crowding: bool,
) -> (f64, f64) {
    let v: Vec<(f64, f64)> = (0..SEEDS)
        .map(|s| accuracy(f, kind, workers, spec_crowding, s))
        .collect();
    let label = if spec_crowding {
        "literal crowding"
    } else {
        "authors' crowding"
    };
    println!("{}: {kind:?} {workers:?} {label} per seed {v:.2?}", f.name);
    let n = v.len() as f64;
    (
        v.iter().map(|a| a.0).sum::<f64>() / n,
        v.iter().map(|a| a.1).sum::<f64>() / n,
    )
}

fn check(f: &TestFunction) {
    let tplhd = mean_accuracy(f, SamplerKind::Tplhd, Workers::Synchronous(1), true);
    let spec = mean_accuracy(f, SamplerKind::MiVor, Workers::Synchronous(1), true);
    let seq = mean_accuracy(f, SamplerKind::MiVor, Workers::Synchronous(1), false);
    let batch = mean_accuracy(f, SamplerKind::MiVor, Workers::Synchronous(4), false);
    let asy = mean_accuracy(f, SamplerKind::MiVor, Workers::Asynchronous(4), false);
    let guided = mean_accuracy(f, SamplerKind::GuidedMiVor, Workers::Synchronous(1), false);
    let guided4 = mean_accuracy(f, SamplerKind::GuidedMiVor, Workers::Synchronous(4), false);
    println!(
        "{}: a_p(>=0) / a_p(<0) %: TPLHD-65 {:.2} / {:.2}; MiVor (literal crowding) k=1 \
         {:.2} / {:.2}; MiVor (authors' crowding) k=1 {:.2} / {:.2}; k=4 sync {:.2} / {:.2}; \
         4 async workers {:.2} / {:.2}",
        f.name, tplhd.0, tplhd.1, spec.0, spec.1, seq.0, seq.1, batch.0, batch.1, asy.0, asy.1
    );
    println!(
        "{}: guided MiVor k=1 {:.2} / {:.2}; k=4 sync {:.2} / {:.2}",
        f.name, guided.0, guided.1, guided4.0, guided4.1
    );
    // Stepwise uncertainty reduction, sequential and in kriging-believer batches of 4.
    let sur = mean_accuracy(f, SamplerKind::Sur, Workers::Synchronous(1), false);
    let sur4 = mean_accuracy(f, SamplerKind::Sur, Workers::Synchronous(4), false);
    println!(
        "{}: SUR k=1 {:.2} / {:.2}; k=4 sync {:.2} / {:.2}",
        f.name, sur.0, sur.1, sur4.0, sur4.1
    );
    assert!(sur.0 >= 98.0 && sur.1 >= 98.0, "SUR {sur:?}");
    assert!(
        sur4.0 >= sur.0 - 1.0 && sur4.1 >= sur.1 - 1.0,
        "SUR k=4 {sur4:?} vs k=1 {sur:?}"
    );
    for (label, g) in [("k=1", guided), ("k=4", guided4)] {
        assert!(g.0 >= 98.0 && g.1 >= 98.0, "guided MiVor {label} {g:?}");
        assert!(
            g.0 > tplhd.0 && g.1 >= tplhd.1,
            "guided MiVor {label} {g:?} vs TPLHD {tplhd:?}"
        );
    }
    assert!(seq.0 >= 98.0 && seq.1 >= 98.0, "MiVor {seq:?}");
    assert!(
        seq.0 > tplhd.0 && seq.1 >= tplhd.1,
        "MiVor {seq:?} vs TPLHD {tplhd:?}"
    );
    assert!(
        batch.0 >= seq.0 - 1.0 && batch.1 >= seq.1 - 1.0,
        "k=4 {batch:?} vs k=1 {seq:?}"
    );
}

/// MiVor on a target class covering 1.9 % of the domain.
#[test]
fn classification_small_bump() {
    check(&SMALL_BUMP);
}

/// MiVor on two disconnected target regions.
#[test]
fn classification_two_bumps() {
    check(&TWO_BUMPS);
}
