//! Throughput of the paper's estimator with points one at a time (`evaluate`) and two side
//! by side in the lanes (`evaluate_many`), measured alternately in one run on the same 16
//! P2 points (K1, K2 on a 4 × 4 grid of P2's box, Ω = 0.6), at identical work (800 s, no
//! early stop) and with the study default (early stop). Also checks that both give the
//! same bits. The figures of BENCHMARKS.md ("Points side by side", issue 26).
//!
//! `cargo run --release -p stickslip-dynamics --example side_by_side`

use dynamics::eval::{evaluate, evaluate_many, EvalSettings, Evaluation};
use dynamics::params::{ParamName, Params, RawParams};
use std::time::Instant;

fn p2(k1: f64, k2: f64) -> Params {
    let mut r = RawParams::default();
    r.set(ParamName::K1, k1)
        .set(ParamName::K2, k2)
        .set(ParamName::Omega, 0.6);
    r.check().expect("a P2 point")
}

fn one_at_a_time(points: &[Params], s: &EvalSettings) -> (f64, Vec<Evaluation>) {
    let t = Instant::now();
    let out = points.iter().map(|p| evaluate(p, s).unwrap()).collect();
    (t.elapsed().as_secs_f64(), out)
}

fn side_by_side(points: &[Params], s: &EvalSettings) -> (f64, Vec<Evaluation>) {
    let t = Instant::now();
    let mut out: Vec<Option<Evaluation>> = vec![None; points.len()];
    let mut queue = points.iter().copied().enumerate();
    evaluate_many(&mut || queue.next(), s, &mut |i, r| {
        out[i] = Some(r.unwrap())
    });
    let out = out
        .into_iter()
        .map(|e| e.expect("every point done"))
        .collect();
    (t.elapsed().as_secs_f64(), out)
}

fn lle_bits(e: &[Evaluation]) -> Vec<u64> {
    e.iter()
        .map(|e| e.lyapunov.as_ref().unwrap().lle().to_bits())
        .collect()
}

fn main() {
    // P2's box: K1 ∈ [0.5, 1], K2 ∈ [0, 0.25] (docs/methods.md §6).
    let mut points = Vec::new();
    for i in 0..4 {
        for j in 0..4 {
            points.push(p2(
                0.5 + 0.5 * (i as f64 + 0.5) / 4.0,
                0.25 * (j as f64 + 0.5) / 4.0,
            ));
        }
    }
    let mut fixed = EvalSettings::paper();
    if let Some(l) = fixed.lyapunov.as_mut() {
        l.early_stop = None;
    }
    let default = EvalSettings::paper();
    println!("| settings | one at a time, ms/point | side by side, ms/point | throughput ratio |");
    println!("|---|---|---|---|");
    for (name, s) in [
        ("800 s, no early stop", &fixed),
        ("study default (early stop)", &default),
    ] {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for _ in 0..3 {
            let (ta, ea) = one_at_a_time(&points, s);
            let (tb, eb) = side_by_side(&points, s);
            assert_eq!(lle_bits(&ea), lle_bits(&eb), "the same bits either way");
            a.push(ta);
            b.push(tb);
        }
        let med = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (ta, tb) = (med(&mut a), med(&mut b));
        let n = points.len() as f64;
        println!(
            "| {name} | {:.1} | {:.1} | {:.2}× |",
            1e3 * ta / n,
            1e3 * tb / n,
            ta / tb
        );
    }
}
