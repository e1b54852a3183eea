//! `coordinator bench-classify`: every classification sampler × the LLE problems with shipped
//! reference sets × analytic maps, N seeds (the library part is
//! [`crate::bench_classify`]). Writes `runs.csv` (every scored step of every study),
//! `summary.md` (the table at the budgets, the wall times, the stopping rule's savings) and
//! one curve PNG per problem; prints the table.

use super::{run_err, usage};
use crate::bench_classify::{
    mean_sd, run_one, share_points, stop_point_by, BenchProblem, BenchRun, BenchSampler, Simulator,
    SAMPLERS,
};
use crate::plot::{Band, Convergence, Figure, Labels, Series};
use crate::problem::preset;
use crate::sampling::testfns::{SMALL_BUMP, TANH_FRONT, TWO_BUMPS};
use anyhow::anyhow;
use clap::Args;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;
use worker::cli::CliError;

/// Picks one score of a scored step.
type Pick = fn(&crate::bench_classify::Scored) -> f64;

/// Arguments of `coordinator bench-classify`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Problems: presets P1-P5 (scored on their shipped or cached reference set, which is
    /// also the simulator: nearest reference point) and analytic maps small-bump,
    /// two-bumps, tanh-front (10 initial, 60 samples).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "P1,P2,P3,P4,P5,small-bump,two-bumps,tanh-front"
    )]
    problems: Vec<String>,
    /// Samplers: mivor-guided-uv (the default classification sampler), mivor-guided-u (the
    /// same with the cell's variance point where a class-1 cell has no class-2 neighbour),
    /// mivor-guided (the default before issue 27: crowded points to EFF), mivor (the
    /// paper's, authors' crowding), mivor-spec (literal crowding), u, eff, straddle, sur,
    /// sur-balanced, lhs.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "mivor-guided-uv,mivor-guided-u,mivor-guided,mivor,mivor-spec,u,eff,straddle,sur,sur-balanced,lhs"
    )]
    samplers: Vec<String>,
    /// Seeds of every sampler: N of them from --first-seed on (identical initial designs
    /// across samplers).
    #[arg(long, default_value_t = 20)]
    seeds: u64,
    /// The first seed: seeds FIRST, …, FIRST+N−1 (a fresh set to check a finding made on
    /// 1, …, N).
    #[arg(long, default_value_t = 1)]
    first_seed: u64,
    /// Score every this many samples (and at the budget).
    #[arg(long, default_value_t = 5)]
    every: usize,
    /// Thresholds of the stopping rule reported in the summary (estimated misclassified
    /// share of the domain).
    #[arg(long, value_delimiter = ',', default_value = "0.01,0.005,0.002")]
    stop_at: Vec<f64>,
    /// Output directory.
    #[arg(long, short, default_value = "results/bench-classify")]
    out: PathBuf,
    /// Threads [default: the number of cores].
    #[arg(long)]
    threads: Option<usize>,
    /// Cache directory of reference sets.
    #[arg(long)]
    cache: Option<PathBuf>,
    /// Kriging correlation function of every sampler (names as `run --kernel`)
    /// [default: the LLE studies' default].
    #[arg(long)]
    kernel: Option<String>,
    /// Kriging length scales of every sampler at least FLOOR · m^(−1/d) for m samples in d
    /// inputs (docs/methods.md §4.4); 0: the paper's bounds [default: the classification
    /// studies' 0.5 in two or more inputs, 0 in one].
    #[arg(long, value_name = "FLOOR")]
    length_scale_floor: Option<f64>,
}

fn load_problem(name: &str, cache: &std::path::Path) -> Result<BenchProblem, CliError> {
    let analytic = [SMALL_BUMP, TWO_BUMPS, TANH_FRONT];
    if let Some(f) = analytic.iter().find(|f| f.name == name) {
        return BenchProblem::analytic(f, 10, 60).map_err(|e| run_err(anyhow!(e)));
    }
    let p = preset(name).map_err(usage)?;
    if p.qoi != crate::problem::Qoi::Lle {
        return Err(usage(anyhow!(
            "{name} is not a classification (LLE) problem"
        )));
    }
    let r = crate::reference::find_checked(cache, &p, p.reference_size)
        .map_err(run_err)?
        .ok_or_else(|| {
            usage(anyhow!(
                "no reference set of {name} in data/reference or {} (`coordinator reference \
                 --problem {name}` computes it)",
                cache.display()
            ))
        })?;
    Ok(BenchProblem {
        name: p.name.clone(),
        lower: p.lower(),
        upper: p.upper(),
        initial: p.initial,
        budget: p.budget,
        reference_x: r.x,
        reference_y: r.y,
        simulator: Simulator::Nearest,
    })
}

/// Runs the benchmark.
pub(super) fn bench_classify(a: BenchArgs) -> Result<(), CliError> {
    if a.seeds == 0 || a.every == 0 {
        return Err(usage(anyhow!("--seeds and --every must be at least 1")));
    }
    if a.threads == Some(0) {
        return Err(usage(anyhow!("--threads must be at least 1")));
    }
    if a.first_seed == 0 || a.first_seed > 1_000_000 {
        return Err(usage(anyhow!("--first-seed must lie in 1..=1000000")));
    }
    if a.seeds > 10_000 {
        return Err(usage(anyhow!(
            "--seeds {} exceeds the limit of 10000",
            a.seeds
        )));
    }
    if a.stop_at.iter().any(|t| !(*t > 0.0 && *t < 0.5)) {
        return Err(usage(anyhow!("--stop-at thresholds must lie in (0, 0.5)")));
    }
    let kernel = match &a.kernel {
        Some(k) => crate::problem::parse_kernel(k).map_err(usage)?,
        None => crate::problem::default_kernel(crate::problem::Qoi::Lle),
    };
    let floor = a.length_scale_floor;
    if let Some(floor) = floor.filter(|f| !crate::kriging::LENGTH_SCALE_FLOOR_RANGE.contains(f)) {
        return Err(usage(anyhow!(
            "--length-scale-floor {floor} must lie in [0, 1] (0: the paper's bounds)"
        )));
    }
    let samplers: Vec<BenchSampler> = a
        .samplers
        .iter()
        .map(|s| {
            SAMPLERS
                .iter()
                .find(|b| b.name == s.trim())
                .map(|b| BenchSampler {
                    kernel,
                    floor,
                    ..*b
                })
                .ok_or_else(|| usage(anyhow!("--samplers: unknown sampler '{s}'")))
        })
        .collect::<Result<_, _>>()?;
    let cache = a
        .cache
        .clone()
        .unwrap_or_else(crate::reference::default_cache);
    // Every problem is loaded (and checked) before any work starts.
    let problems: Vec<BenchProblem> = a
        .problems
        .iter()
        .map(|n| load_problem(n.trim(), &cache))
        .collect::<Result<_, _>>()?;
    std::fs::create_dir_all(&a.out)
        .map_err(|e| usage(anyhow!("creating {}: {e}", a.out.display())))?;
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let started = Instant::now();
    let mut all: Vec<BenchRun> = Vec::new();
    for p in &problems {
        let pts = share_points(&p.lower, &p.upper);
        let jobs: Vec<(BenchSampler, u64)> = samplers
            .iter()
            .flat_map(|&s| (a.first_seed..a.first_seed + a.seeds).map(move |seed| (s, seed)))
            .collect();
        let t = Instant::now();
        let runs = dynamics::parallel::parallel_map(&jobs, threads, |&(s, seed)| {
            run_one(p, s, seed, a.every, &pts)
        });
        for r in runs {
            all.push(r.map_err(run_err)?);
        }
        eprintln!(
            "{}: {} studies in {:.1} s",
            p.name,
            jobs.len(),
            t.elapsed().as_secs_f64()
        );
        curves(&a, p, &samplers, &all)?;
    }
    let summary = summarise(&a, &problems, &samplers, &all);
    print!("{summary}");
    let mut csv = String::from(
        "problem,sampler,seed,n,ap_positive,ap_negative,misclassified_share,\
         loo_scaled_share,calibrated_share,cv_share,combined_share,true_share,both_classes,\
         study_seconds\n",
    );
    for r in &all {
        for s in &r.curve {
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                r.problem,
                r.sampler,
                r.seed,
                s.n,
                s.positive,
                s.negative,
                s.share,
                s.loo_scaled_share,
                s.calibrated_share,
                s.cv_share,
                s.combined_share(),
                s.true_share,
                s.both_classes,
                r.seconds
            );
        }
    }
    worker::cli::write_atomic(&a.out.join("runs.csv"), csv.as_bytes()).map_err(run_err)?;
    let header = format!(
        "# Classification benchmark\n\n`{}` ({:.0} s wall, {threads} threads)\n\n",
        crate::lock::recorded_command_line(),
        started.elapsed().as_secs_f64()
    );
    worker::cli::write_atomic(
        &a.out.join("summary.md"),
        format!("{header}{summary}").as_bytes(),
    )
    .map_err(run_err)?;
    eprintln!("{} written", a.out.join("summary.md").display());
    Ok(())
}

/// A Markdown table header: `first`, then one column per problem (with its budget if
/// `budget`).
fn header(s: &mut String, first: &str, problems: &[BenchProblem], budget: bool) {
    let _ = write!(s, "| {first} |");
    for p in problems {
        if budget {
            let _ = write!(s, " {} ({}) |", p.name, p.budget);
        } else {
            let _ = write!(s, " {} |", p.name);
        }
    }
    let _ = write!(s, "\n|---|");
    for _ in problems {
        let _ = write!(s, "---|");
    }
    s.push('\n');
}

fn runs_of<'a>(all: &'a [BenchRun], p: &str, s: &str) -> Vec<&'a BenchRun> {
    all.iter()
        .filter(|r| r.problem == p && r.sampler == s)
        .collect()
}

/// The tables: a_p at the budget (mean ± sd) and the wall time per study; the stopping
/// rule's samples and a_p per threshold.
fn summarise(
    a: &BenchArgs,
    problems: &[BenchProblem],
    samplers: &[BenchSampler],
    all: &[BenchRun],
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Kriging of every sampler: {}, length scales at least {} and the paper's \
         0.05 min|Δx_k|.\n\na_p(≥0) / a_p(<0) in % at the budget, mean ± sd over {} seeds \
         ({}–{}); wall time per study (s)\n",
        samplers
            .first()
            .map_or_else(String::new, |b| crate::problem::kernel_name(b.kernel)),
        match samplers.first().and_then(|b| b.floor) {
            Some(c) if c > 0.0 => format!("{c} · m^(−1/d)"),
            Some(_) => "the paper's bound".to_owned(),
            None => format!(
                "{} · m^(−1/d) for the adaptive samplers in two or more inputs (the studies' \
                 default; lhs and one-input maps: the paper's bound)",
                crate::kriging::CLASSIFICATION_LENGTH_SCALE_FLOOR
            ),
        },
        a.seeds,
        a.first_seed,
        a.first_seed + a.seeds - 1
    );
    header(&mut s, "sampler", problems, true);
    for b in samplers {
        let _ = write!(s, "| {} |", b.name);
        for p in problems {
            let runs = runs_of(all, &p.name, b.name);
            let last = |f: fn(&crate::bench_classify::Scored) -> f64| -> Vec<f64> {
                runs.iter()
                    .filter_map(|r| r.curve.last().map(|c| 100.0 * f(c)))
                    .collect()
            };
            let (pm, ps) = mean_sd(&last(|c| c.positive));
            let (nm, ns) = mean_sd(&last(|c| c.negative));
            let (tm, _) = mean_sd(&runs.iter().map(|r| r.seconds).collect::<Vec<_>>());
            let _ = write!(s, " {pm:.1} ± {ps:.1} / {nm:.2} ± {ns:.2} ({tm:.2} s) |");
        }
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "\nStopping rule: stop at the first scored count whose estimated misclassified share is \
         below the threshold. Mean samples used (budget if never) and a_p(≥0) / a_p(<0) in % \
         there, against the budget's.\n"
    );
    for (b, (label, pick)) in samplers.iter().flat_map(|b| {
        [
            ("", (|c| c.share) as Pick),
            (", sign-calibrated", |c| c.calibrated_share),
            (", cross-validated", |c| c.cv_share),
            (", combined", |c| c.combined_share()),
        ]
        .map(move |x| (b, x))
    }) {
        header(
            &mut s,
            &format!("{}{label} threshold", b.name),
            problems,
            false,
        );
        for &t in &a.stop_at {
            let _ = write!(s, "| {t} |");
            for p in problems {
                let runs = runs_of(all, &p.name, b.name);
                let stops: Vec<_> = runs
                    .iter()
                    .filter_map(|r| stop_point_by(r, t, pick))
                    .collect();
                let (n, _) = mean_sd(&stops.iter().map(|x| x.n as f64).collect::<Vec<_>>());
                let (pm, _) =
                    mean_sd(&stops.iter().map(|x| 100.0 * x.positive).collect::<Vec<_>>());
                let (nm, _) =
                    mean_sd(&stops.iter().map(|x| 100.0 * x.negative).collect::<Vec<_>>());
                let _ = write!(s, " {n:.0} ({pm:.1} / {nm:.2}) |");
            }
            s.push('\n');
        }
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "Calibration of the misclassified-share estimate at the budget: the true share (the \
         fraction of reference points whose sign the kriging mean gets wrong, mean over seeds, \
         in %), then the median over seeds of estimated / true, of the estimate with the \
         leave-one-out variance ratio / true, of the sign-calibrated estimate (samples \
         weighted by their Voronoi volumes) / true, of the cross-validated share (the \
         Voronoi volume of the samples whose leave-one-out sign is wrong) / true, and of the \
         combined estimate (the geometric mean of the last two) / true.\n"
    );
    header(&mut s, "sampler", problems, false);
    for b in samplers {
        let _ = write!(s, "| {} |", b.name);
        for p in problems {
            let runs = runs_of(all, &p.name, b.name);
            let lasts: Vec<_> = runs.iter().filter_map(|r| r.curve.last()).collect();
            let (t, _) = mean_sd(
                &lasts
                    .iter()
                    .map(|c| 100.0 * c.true_share)
                    .collect::<Vec<_>>(),
            );
            let median = |f: &dyn Fn(&crate::bench_classify::Scored) -> f64| -> f64 {
                let mut v: Vec<f64> = lasts
                    .iter()
                    .filter(|c| c.true_share > 0.0)
                    .map(|c| f(c) / c.true_share)
                    .collect();
                v.sort_by(f64::total_cmp);
                v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
            };
            let _ = write!(
                s,
                " {t:.2} % · {:.2} · {:.2} · {:.2} · {:.2} · {:.2} |",
                median(&|c| c.share),
                median(&|c| c.loo_scaled_share),
                median(&|c| c.calibrated_share),
                median(&|c| c.cv_share),
                median(&|c| c.combined_share())
            );
        }
        s.push('\n');
    }
    s.push('\n');
    let _ = writeln!(
        s,
        "Kriging length scales (normalised coordinates) through the study: the geometric mean \
         over the inputs, median over seeds, at the first scored count, half-way and at the \
         budget.\n"
    );
    header(&mut s, "sampler", problems, false);
    for b in samplers {
        let _ = write!(s, "| {} |", b.name);
        for p in problems {
            let runs = runs_of(all, &p.name, b.name);
            let at = |frac: f64| -> f64 {
                let mut v: Vec<f64> = runs
                    .iter()
                    .filter(|r| !r.length_scales.is_empty())
                    .map(|r| {
                        let k = ((r.length_scales.len() - 1) as f64 * frac).round() as usize;
                        let l = &r.length_scales[k];
                        (l.iter().map(|x| x.ln()).sum::<f64>() / l.len() as f64).exp()
                    })
                    .collect();
                v.sort_by(f64::total_cmp);
                v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
            };
            let _ = write!(s, " {:.3} → {:.3} → {:.3} |", at(0.0), at(0.5), at(1.0));
        }
        s.push('\n');
    }
    s.push('\n');
    let _ = writeln!(
        s,
        "Where the adaptive samples go: median distance (normalised) of the samples after the \
         initial design to the reference class boundary, mean over seeds; for MiVor also the \
         shares of its steps that explored (MIPT), exploited toward the other class, took the \
         cell's variance point, were crowded, or (guided MiVor) took a global contour step \
         (in brackets: the share of all steps that were such a step in place of a variance step).\n"
    );
    header(&mut s, "sampler", problems, false);
    for b in samplers {
        let _ = write!(s, "| {} |", b.name);
        for p in problems {
            let runs = runs_of(all, &p.name, b.name);
            let (dm, _) = mean_sd(&runs.iter().map(|r| r.boundary_distance).collect::<Vec<_>>());
            let _ = write!(s, " {dm:.4}");
            let tot = runs
                .iter()
                .filter_map(|r| r.moves)
                .fold([0usize; 6], |a, m| {
                    [
                        a[0] + m.explore,
                        a[1] + m.boundary,
                        a[2] + m.variance,
                        a[3] + m.crowded,
                        a[4] + m.guided,
                        a[5] + m.guided_variance,
                    ]
                });
            let n: usize = tot[..5].iter().sum();
            if n > 0 {
                let pc = |k: usize| 100.0 * tot[k] as f64 / n as f64;
                let _ = write!(
                    s,
                    " (explore {:.0} %, boundary {:.0} %, variance {:.0} %, crowded {:.0} %, \
                     guided {:.0} % [{:.0} %])",
                    pc(0),
                    pc(1),
                    pc(2),
                    pc(3),
                    pc(4),
                    pc(5)
                );
            }
            s.push_str(" |");
        }
        s.push('\n');
    }
    s
}

/// `a_p(≥ 0)` and `a_p(< 0)` against the sample count, mean ± sd band per sampler.
fn curves(
    a: &BenchArgs,
    p: &BenchProblem,
    samplers: &[BenchSampler],
    all: &[BenchRun],
) -> Result<(), CliError> {
    for (what, pick, file) in [
        (
            "a_p(LLE ≥ 0)",
            (|c: &crate::bench_classify::Scored| c.positive) as fn(&_) -> f64,
            "positive",
        ),
        ("a_p(LLE < 0)", |c| c.negative, "negative"),
    ] {
        let mut series = Vec::new();
        for b in samplers {
            let runs = runs_of(all, &p.name, b.name);
            let Some(first) = runs.first() else { continue };
            let n: Vec<usize> = first.curve.iter().map(|c| c.n).collect();
            let values: Vec<Vec<f64>> = runs
                .iter()
                .filter(|r| r.curve.len() == n.len())
                .map(|r| r.curve.iter().map(pick).collect())
                .collect();
            series.push(
                Series::from_repeats(b.name, &n, &values, Band::StdDev(1.0)).map_err(run_err)?,
            );
        }
        Convergence {
            labels: Labels::new(
                format!("{}: {what}, mean ± sd over {} seeds", p.name, a.seeds),
                "samples",
                what,
            ),
            series,
            y_range: Some((0.0, 1.0)),
            ..Default::default()
        }
        .save(&a.out.join(format!("{}-{file}", p.name)))
        .map_err(run_err)?;
    }
    // The share estimates against the true misclassified share, for the first sampler.
    let Some(b) = samplers.first() else {
        return Ok(());
    };
    let runs = runs_of(all, &p.name, b.name);
    let Some(first) = runs.first() else {
        return Ok(());
    };
    let n: Vec<usize> = first.curve.iter().map(|c| c.n).collect();
    let mut series = Vec::new();
    for (name, pick) in [
        ("true share", (|c| c.true_share) as Pick),
        ("estimated share", |c| c.share),
        ("sign-calibrated estimate", |c| c.calibrated_share),
        ("cross-validated share", |c| c.cv_share),
        ("combined estimate", |c| c.combined_share()),
    ] {
        let values: Vec<Vec<f64>> = runs
            .iter()
            .filter(|r| r.curve.len() == n.len())
            .map(|r| r.curve.iter().map(pick).collect())
            .collect();
        series.push(Series::from_repeats(name, &n, &values, Band::StdDev(1.0)).map_err(run_err)?);
    }
    Convergence {
        labels: Labels::new(
            format!(
                "{}: misclassified share, {}, mean ± sd over {} seeds",
                p.name, b.name, a.seeds
            ),
            "samples",
            "share of the box",
        ),
        series,
        log_y: true,
        ..Default::default()
    }
    .save(&a.out.join(format!("{}-share", p.name)))
    .map_err(run_err)?;
    Ok(())
}
