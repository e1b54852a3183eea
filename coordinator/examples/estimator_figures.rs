//! The two estimator figures of the reproduction (docs/lyapunov-estimators.md): λ1 along P1
//! by the paper's estimator and by the small-δ perturbation estimator, each with its ±2
//! standard-error band, and the P2 map of the paper's classification with the points where
//! the perturbation estimator's sign differs. Prints the P1 and P2 figures of the comparison.
//!
//! `scripts/estimators.sh` runs it after scanning P1 with both estimators:
//! `cargo run --release -p stickslip-coordinator --example estimator_figures -- \
//!     P1-PAPER.csv P1-PERTURBATION.csv P2-PAPER.csv P2-PERTURBATION.csv OUT_DIR`
//! (P1 files: `worker scan` output; P2 files: reference sets with the same TPLHD design).

use coordinator::plot::{BandCurves, BandSeries, ClassificationMap, Figure, Labels, Prediction};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

type BoxError = Box<dyn std::error::Error>;

/// Columns of a CSV file by name, as numbers (empty or non-numeric cells become NaN).
fn columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<f64>>, BoxError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| format!("reading {}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or("empty file")?.split(',').collect();
    let idx = names
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == n)
                .ok_or_else(|| format!("{}: no column '{n}'", path.display()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut out = vec![Vec::new(); names.len()];
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        for (o, &i) in out.iter_mut().zip(&idx) {
            o.push(
                cells
                    .get(i)
                    .and_then(|c| c.parse().ok())
                    .unwrap_or(f64::NAN),
            );
        }
    }
    Ok(out)
}

fn p1_series(path: &Path, name: &str) -> Result<BandSeries, BoxError> {
    let c = columns(path, &["Omega", "lle", "uncertainty"])?;
    let points = (0..c[0].len())
        .map(|i| Prediction {
            x: c[0][i],
            mean: c[1][i],
            sd: c[2][i],
        })
        .collect();
    Ok(BandSeries {
        name: name.into(),
        points,
    })
}

fn main() -> Result<(), BoxError> {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let [p1_paper, p1_pert, p2_paper, p2_pert, out] = args.as_slice() else {
        return Err("usage: estimator_figures P1-PAPER.csv P1-PERTURBATION.csv \
                    P2-PAPER.csv P2-PERTURBATION.csv OUT_DIR"
            .into());
    };
    std::fs::create_dir_all(out)?;

    let paper = p1_series(p1_paper, "paper's estimator")?;
    let pert = p1_series(p1_pert, "perturbation estimator")?;
    for (s, label) in [(&paper, "paper"), (&pert, "perturbation")] {
        let n = s.points.len();
        let chaotic = s.points.iter().filter(|p| p.mean >= 0.0).count();
        let near = s
            .points
            .iter()
            .filter(|p| p.mean.abs() <= 2.0 * p.sd)
            .count();
        let changes = s
            .points
            .windows(2)
            .filter(|w| (w[0].mean >= 0.0) != (w[1].mean >= 0.0))
            .count();
        println!(
            "P1 {label}: {chaotic}/{n} chaotic, {near} within 2 s.e. of zero, {changes} sign changes"
        );
    }
    BandCurves {
        labels: Labels::new(
            "P1: λ₁ by the paper's (δ = 1e-4 per axis) and the perturbation (δ = 1e-6) estimator",
            "Ω [rad/s]",
            "λ₁ [1/s]",
        ),
        series: vec![pert, paper],
    }
    .save(&out.join("p1-estimators"))?;

    // P2: the same TPLHD design with both estimators, matched by K1, K2.
    let a = columns(p2_paper, &["K1", "K2", "lle", "lle_uncertainty"])?;
    let b = columns(p2_pert, &["K1", "K2", "lle", "lle_uncertainty"])?;
    let key = |k1: f64, k2: f64| (k1.to_bits(), k2.to_bits());
    let other: HashMap<_, _> = (0..b[0].len())
        .map(|i| (key(b[0][i], b[1][i]), (b[2][i], b[3][i])))
        .collect();
    let (mut points, mut lle_paper, mut lle_pert) = (Vec::new(), Vec::new(), Vec::new());
    let mut disagree_near = 0;
    for (((&k1, &k2), &la), &ua) in a[0].iter().zip(&a[1]).zip(&a[2]).zip(&a[3]) {
        let Some(&(l, u)) = other.get(&key(k1, k2)) else {
            continue;
        };
        if !(la.is_finite() && l.is_finite()) {
            continue;
        }
        if (la >= 0.0) != (l >= 0.0) && (la.abs() <= 2.0 * ua || l.abs() <= 2.0 * u) {
            disagree_near += 1;
        }
        points.push([k1, k2]);
        lle_paper.push(la);
        lle_pert.push(l);
    }
    if points.is_empty() {
        return Err("the two P2 sets share no point (not the same design?)".into());
    }
    let n = points.len();
    let cp = lle_paper.iter().filter(|v| **v >= 0.0).count();
    let cq = lle_pert.iter().filter(|v| **v >= 0.0).count();
    let both = (0..n)
        .filter(|&i| lle_paper[i] >= 0.0 && lle_pert[i] >= 0.0)
        .count();
    let disagree = (0..n)
        .filter(|&i| (lle_paper[i] >= 0.0) != (lle_pert[i] >= 0.0))
        .count();
    println!(
        "P2 ({n} points): chaotic by the paper's estimator {cp}, by the perturbation \
         estimator {cq}, by both {both}; signs differ at {disagree} ({disagree_near} of \
         them within 2 s.e. of zero for at least one estimator)"
    );
    ClassificationMap::metamodel(
        Labels::new(
            "P2 by the paper's estimator; dots: the perturbation estimator gives the other sign",
            "K₁ [N/m³]",
            "K₂ [N/m]",
        ),
        &points,
        &lle_paper,
        &lle_pert,
    )
    .with_mismatch_label("other sign")
    .with_domain(((0.5, 1.0), (0.0, 0.5)))
    .save(&out.join("p2-estimator-disagreement"))?;
    println!(
        "wrote {}/p1-estimators.png and p2-estimator-disagreement.png",
        out.display()
    );
    Ok(())
}
