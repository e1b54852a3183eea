//! The reproduction report: our figures for the paper's tables (docs/methods.md §8) beside the
//! published ones, with verdicts, timings and pictures, rendered as Markdown. The
//! experiments themselves are run by `coordinator paper` (`cli::paper`); this module only
//! holds their results and renders them, so that it can be tested without running anything.

use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// The paper's Table 2 (P0, mean of 20 runs): `(label, samples, [MAE, RMAE, RMSE, R²])`.
pub const PAPER_TABLE2: [(&str, usize, [f64; 4]); 4] = [
    ("TPLHD", 20, [0.31, 1.29, 0.46, 0.88]),
    ("TPLHD", 60, [0.28, 1.27, 0.38, 0.93]),
    ("EIGF", 60, [0.16, 1.00, 0.22, 0.97]),
    ("MEPE", 60, [0.17, 1.09, 0.27, 0.96]),
];

/// Mean, spread and range of one measure over repeated runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for a single run).
    pub sd: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Runs.
    pub runs: usize,
}

impl Stats {
    /// Statistics of `v`; `None` if it is empty.
    pub fn of(v: &[f64]) -> Option<Self> {
        if v.is_empty() {
            return None;
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = if v.len() > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        Some(Self {
            mean,
            sd,
            min: v.iter().copied().fold(f64::INFINITY, f64::min),
            max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            runs: v.len(),
        })
    }

    fn cell(s: Option<Self>, digits: usize) -> String {
        match s {
            Some(s) if s.runs > 1 => format!("{:.digits$} ± {:.digits$}", s.mean, s.sd),
            Some(s) => format!("{:.digits$}", s.mean),
            None => "—".into(),
        }
    }
}

/// One row of Table 2: a sampler on P0 at a sample count, repeated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegressionRow {
    /// Sampler label (TPLHD, EIGF, MEPE).
    pub label: String,
    /// Samples.
    pub samples: usize,
    /// MAE (s).
    pub mae: Option<Stats>,
    /// RMAE.
    pub rmae: Option<Stats>,
    /// RMSE (s).
    pub rmse: Option<Stats>,
    /// R².
    pub r2: Option<Stats>,
    /// Wall-clock time of all repetitions (s).
    pub seconds: f64,
    /// The paper's `[MAE, RMAE, RMSE, R²]` for this sampler and sample count.
    pub paper: Option<[f64; 4]>,
}

/// One row of the classification table: MiVor on a problem, repeated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassRow {
    /// Problem name (P1…P5), with the variant if any (e.g. "P3, literal crowding").
    pub problem: String,
    /// Initial TPLHD size.
    pub start: usize,
    /// Samples in all.
    pub budget: usize,
    /// `a_p(LLE ≥ 0)` in per cent.
    pub positive: Option<Stats>,
    /// `a_p(LLE < 0)` in per cent.
    pub negative: Option<Stats>,
    /// Reference points with LLE ≥ 0 and in all.
    pub reference: (usize, usize),
    /// The paper's `(a_p ≥ 0, a_p < 0)` in per cent.
    pub paper: Option<(f64, f64)>,
    /// Wall-clock time of all repetitions (s).
    pub seconds: f64,
}

/// Table 3: MAE (s) per sample count for kriging, SVR, RBF network, MLP (in that order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table3Row {
    /// Samples.
    pub samples: usize,
    /// Our MAE per model (`None`: the model could not be fitted).
    pub ours: [Option<f64>; 4],
    /// The paper's MAE per model.
    pub paper: Option<[f64; 4]>,
    /// Our MAE of the MLP trained with MATLAB's default division and early stopping.
    pub mlp_early_stopping: Option<f64>,
    /// Our MAE of kriging with the radial Matérn 3/2 (absent in reports before issue 13).
    #[serde(default)]
    pub kriging_radial: Option<f64>,
}

/// A picture in the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Figure {
    /// Caption.
    pub caption: String,
    /// Path relative to the report.
    pub path: String,
}

/// Everything the report shows.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Reproduction {
    /// Table 2 rows (empty when not run).
    pub table2: Vec<RegressionRow>,
    /// Table 3 rows (empty when not run).
    pub table3: Vec<Table3Row>,
    /// Wall-clock time of Table 3 (s).
    pub table3_seconds: f64,
    /// Classification rows (empty when not run).
    pub classification: Vec<ClassRow>,
    /// Pictures.
    pub figures: Vec<Figure>,
    /// The command that produced it.
    pub command: String,
    /// Commit, machine and date.
    pub provenance: String,
    /// Hand-written analysis of the differences (Markdown), appended verbatim; not saved
    /// with the results (it is read afresh when the report is rendered).
    #[serde(skip)]
    pub analysis: String,
}

/// The paper's Table 2 figures for `sampler` (TPLHD, EIGF, MEPE) at `samples`, if it has them.
pub fn paper_table2(sampler: &str, samples: usize) -> Option<[f64; 4]> {
    PAPER_TABLE2
        .iter()
        .find(|(l, n, _)| *l == sampler && *n == samples)
        .map(|r| r.2)
}

impl Reproduction {
    /// Wall-clock time of all parts (s).
    pub fn seconds(&self) -> f64 {
        self.table2.iter().map(|r| r.seconds).sum::<f64>()
            + self.table3_seconds
            + self.classification.iter().map(|r| r.seconds).sum::<f64>()
    }
}

/// `yes` / `no` / `—`.
fn verdict(ok: Option<bool>) -> &'static str {
    match ok {
        Some(true) => "yes",
        Some(false) => "**no**",
        None => "—",
    }
}

/// Renders the report as Markdown.
pub fn render(r: &Reproduction) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Reproduction of the paper's results\n");
    let _ = writeln!(
        s,
        "Produced by `{}` ({}); total wall-clock time {:.1} min. Ours: mean ± standard \
         deviation over the repetitions. Regenerate with `scripts/reproduce-paper.sh`.\n",
        r.command,
        r.provenance,
        r.seconds() / 60.0
    );
    if !r.table2.is_empty() {
        table2(&mut s, r);
    }
    if !r.table3.is_empty() {
        table3(&mut s, r);
    }
    if !r.classification.is_empty() {
        classification(&mut s, r);
    }
    if !r.figures.is_empty() {
        let _ = writeln!(s, "## Pictures\n");
        for f in &r.figures {
            let _ = writeln!(s, "**{}**\n\n![{}]({})\n", f.caption, f.caption, f.path);
        }
    }
    if !r.analysis.trim().is_empty() {
        let _ = writeln!(s, "{}", r.analysis.trim_end());
    }
    s
}

/// The label suffix of the Table 2 rows run with the studies' default kernel instead of the
/// paper's product Matérn 3/2.
pub const DEFAULT_KERNEL_SUFFIX: &str = ", default kernel (radial Matérn 3/2)";

fn table2(s: &mut String, r: &Reproduction) {
    let _ = writeln!(s, "## Table 2: sticking time on P0\n");
    let _ = writeln!(
        s,
        "| samples | sampler | runs | MAE (s) ours / paper | RMAE ours / paper | RMSE (s) ours / paper | R² ours / paper | all four at least the paper's | time |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for row in &r.table2 {
        let paper = row.paper;
        let ours = [row.mae, row.rmae, row.rmse, row.r2];
        let meets = paper.and_then(|p| {
            let m: Option<Vec<bool>> = ours
                .iter()
                .zip(p)
                .enumerate()
                .map(|(k, (o, pv))| o.map(|o| if k == 3 { o.mean >= pv } else { o.mean <= pv }))
                .collect();
            m.map(|v| v.iter().all(|&b| b))
        });
        let cell = |k: usize, digits: usize| {
            let p = paper.map_or("—".into(), |p| format!("{:.2}", p[k]));
            format!("{} / {p}", Stats::cell(ours[k], digits))
        };
        let runs = row.mae.map_or(0, |m| m.runs);
        let _ = writeln!(
            s,
            "| {} | {} | {runs} | {} | {} | {} | {} | {} | {:.0} s |",
            row.samples,
            row.label,
            cell(0, 3),
            cell(1, 2),
            cell(2, 3),
            cell(3, 3),
            verdict(meets),
            row.seconds
        );
    }
    // The paper's claim: the adaptive samplers beat one-shot TPLHD at equal budget (with
    // the same kernel: the default-kernel rows against the default-kernel TPLHD).
    for a in r
        .table2
        .iter()
        .filter(|x| !x.label.starts_with("TPLHD") && x.samples == 60)
    {
        let label = &a.label;
        let against = if label.ends_with(DEFAULT_KERNEL_SUFFIX) {
            format!("TPLHD{DEFAULT_KERNEL_SUFFIX}")
        } else {
            "TPLHD".to_owned()
        };
        let tplhd = r
            .table2
            .iter()
            .find(|x| x.label == against && x.samples == 60);
        if let Some(t) = tplhd {
            let better = [
                a.mae.zip(t.mae).map(|(a, t)| a.mean < t.mean),
                a.rmse.zip(t.rmse).map(|(a, t)| a.mean < t.mean),
                a.r2.zip(t.r2).map(|(a, t)| a.mean > t.mean),
            ];
            let all = better.iter().all(|b| *b == Some(true));
            let _ = writeln!(
                s,
                "\n{label} with 60 samples beats one-shot TPLHD with 60 in MAE, RMSE and R²: {}.",
                if all { "yes" } else { "**no**" }
            );
        }
    }
    let _ = writeln!(s);
}

fn table3(s: &mut String, r: &Reproduction) {
    let _ = writeln!(
        s,
        "## Table 3: MAE (s) of the metamodels on one-shot TPLHD samples of P0\n"
    );
    let _ = writeln!(
        s,
        "| samples | kriging ours / paper | SVR ours / paper | RBF network ours / paper | MLP ours / paper | kriging ranks first (ours) | MLP, MATLAB division + early stopping (ours) | kriging, radial Matérn 3/2 (ours) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for row in &r.table3 {
        let mut line = format!("| {} |", row.samples);
        for k in 0..4 {
            let o = row.ours[k].map_or("failed".into(), |v| format!("{v:.3}"));
            let p = row.paper.map_or("—".into(), |p| format!("{:.2}", p[k]));
            let _ = write!(line, " {o} / {p} |");
        }
        let first = row.ours[0].map(|k| row.ours[1..].iter().flatten().all(|&o| k <= o));
        let es = row
            .mlp_early_stopping
            .map_or("—".into(), |v| format!("{v:.3}"));
        let radial = row.kriging_radial.map_or("—".into(), |v| format!("{v:.3}"));
        let _ = writeln!(s, "{line} {} | {es} | {radial} |", verdict(first));
    }
    let _ = writeln!(s, "\nTime: {:.0} s.\n", r.table3_seconds);
}

fn classification(s: &mut String, r: &Reproduction) {
    let _ = writeln!(
        s,
        "## Classification: the paper's MiVor beside the project's samplers, a_p(LLE ≥ 0) / a_p(LLE < 0)\n"
    );
    let _ = writeln!(
        s,
        "| problem | start | samples | runs | chaotic reference points | a_p ≥ 0 ours / paper | range | a_p < 0 ours / paper | range | both at least the paper's | time |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for row in &r.classification {
        let range =
            |x: Option<Stats>| x.map_or("—".into(), |x| format!("{:.2}–{:.2}", x.min, x.max));
        let pap = |k: usize| {
            row.paper.map_or("—".into(), |p| {
                let v = if k == 0 { p.0 } else { p.1 };
                if row.problem.starts_with("P5") {
                    format!("> {v:.0} %")
                } else {
                    format!("{v:.2} %")
                }
            })
        };
        let meets = row
            .paper
            .and_then(|(pp, pn)| Some(row.positive?.mean >= pp && row.negative?.mean >= pn));
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} of {} | {} % / {} | {} | {} % / {} | {} | {} | {:.0} s |",
            row.problem,
            row.start,
            row.budget,
            row.positive.map_or(0, |x| x.runs),
            row.reference.0,
            row.reference.1,
            Stats::cell(row.positive, 2),
            pap(0),
            range(row.positive),
            Stats::cell(row.negative, 2),
            pap(1),
            range(row.negative),
            verdict(meets),
            row.seconds
        );
    }
    let _ = writeln!(s);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn st(v: &[f64]) -> Option<Stats> {
        Stats::of(v)
    }

    #[test]
    fn stats_are_mean_sample_sd_and_range() {
        let s = Stats::of(&[1.0, 2.0, 3.0, 6.0]).unwrap();
        assert_eq!((s.mean, s.min, s.max, s.runs), (3.0, 1.0, 6.0, 4));
        approx::assert_relative_eq!(s.sd, (14.0f64 / 3.0).sqrt(), max_relative = 1e-12);
        assert_eq!(Stats::of(&[2.5]).unwrap().sd, 0.0);
        assert!(Stats::of(&[]).is_none());
    }

    #[test]
    fn report_sets_ours_beside_the_paper_with_verdicts() {
        let r = Reproduction {
            table2: vec![
                RegressionRow {
                    label: "TPLHD".into(),
                    samples: 60,
                    mae: st(&[0.30, 0.32]),
                    rmae: st(&[1.3]),
                    rmse: st(&[0.4]),
                    r2: st(&[0.9]),
                    seconds: 3.0,
                    paper: paper_table2("TPLHD", 60),
                },
                RegressionRow {
                    label: "EIGF".into(),
                    samples: 60,
                    mae: st(&[0.15]),
                    rmae: st(&[0.9]),
                    rmse: st(&[0.2]),
                    r2: st(&[0.98]),
                    seconds: 9.0,
                    paper: paper_table2("EIGF", 60),
                },
            ],
            table3: vec![Table3Row {
                samples: 20,
                ours: [Some(0.36), Some(0.43), Some(1.74), Some(0.33)],
                paper: Some([0.31, 0.37, 0.46, 0.84]),
                mlp_early_stopping: Some(0.9),
                kriging_radial: Some(0.1),
            }],
            classification: vec![ClassRow {
                problem: "P1".into(),
                start: 5,
                budget: 35,
                positive: st(&[99.5, 99.9]),
                negative: st(&[99.0, 99.2]),
                reference: (1270, 5000),
                paper: Some((99.11, 99.23)),
                seconds: 12.0,
            }],
            command: "coordinator paper".into(),
            provenance: "test".into(),
            analysis: "## Differences\n\nBecause.\n".into(),
            ..Reproduction::default()
        };
        let md = render(&r);
        assert!(
            md.contains("| 60 | TPLHD | 2 | 0.310 ± 0.014 / 0.28 |"),
            "{md}"
        );
        // TPLHD misses the paper's MAE; EIGF meets all four.
        assert!(md.contains("| 0.900 / 0.93 | **no** | 3 s |"), "{md}");
        assert!(md.contains("| 0.980 / 0.97 | yes | 9 s |"), "{md}");
        assert!(md.contains(
            "EIGF with 60 samples beats one-shot TPLHD with 60 in MAE, RMSE and R²: yes."
        ));
        // Kriging is beaten by the MLP at 20 samples.
        assert!(
            md.contains(
                "| 20 | 0.360 / 0.31 | 0.430 / 0.37 | 1.740 / 0.46 | 0.330 / 0.84 | **no** | 0.900 |"
            ),
            "{md}"
        );
        // a_p ≥ 0 meets, a_p < 0 misses (99.10 < 99.23).
        assert!(md.contains("| P1 | 5 | 35 | 2 | 1270 of 5000 | 99.70 ± 0.28 % / 99.11 % | 99.50–99.90 | 99.10 ± 0.14 % / 99.23 % | 99.00–99.20 | **no** | 12 s |"), "{md}");
        assert!(md.trim_end().ends_with("Because."));
    }
}
