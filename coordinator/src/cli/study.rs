//! `coordinator run` and `coordinator resume`: an adaptive study, repeated or not, and
//! the resumption of an interrupted one.

use super::*;

/// Arguments of `coordinator run`.
#[derive(Debug, Args)]
pub struct RunStudyArgs {
    /// Problem preset (P0-P5) or a TOML problem file.
    #[arg(long, default_value = "P1")]
    problem: String,
    /// Sampler: mivor-guided-uv (the default for LLE problems), mivor-guided-u (without the
    /// variance step to U), mivor-guided (before issue 27), mivor (the paper's), u, eff,
    /// straddle, sur, sur-balanced (classification; sur: stepwise uncertainty reduction);
    /// eigf, mepe (regression); tplhd or random (one-shot)
    /// [default: the problem's].
    #[arg(long)]
    sampler: Option<String>,
    /// Total evaluations [default: the problem's, e.g. 35 for P1].
    #[arg(long)]
    budget: Option<usize>,
    /// Initial TPLHD size [default: the problem's].
    #[arg(long)]
    initial: Option<usize>,
    /// Seed of the sampler [default: the problem's, 1].
    #[arg(long)]
    seed: Option<u64>,
    /// Points per synchronous batch [default 4].
    #[arg(long)]
    batch: Option<usize>,
    /// sync (default; independent of worker count and timing) or async.
    #[arg(long)]
    mode: Option<String>,
    /// MiVor's crowding rule: authors (the authors' MATLAB code, default) or spec (the
    /// literal rule of the method description).
    #[arg(long)]
    crowding: Option<String>,
    /// Kriging nugget: rule (interpolating, the conditioning rule of docs/methods.md §4; default) or
    /// estimated (regression kriging: the noise ratio fitted with the length scales).
    #[arg(long)]
    nugget: Option<String>,
    /// What the kriging hyperparameter search minimises: likelihood (default) or loo
    /// (the exact leave-one-out errors).
    #[arg(long)]
    fit_objective: Option<String>,
    /// Kriging correlation function: matern32 (the product Matérn 3/2 of the paper),
    /// matern32-radial (Matérn 3/2 of the scaled Euclidean distance), matern52 or
    /// squared-exponential [default: per quantity, see README].
    #[arg(long)]
    kernel: Option<String>,
    /// Kriging length scales at least FLOOR · m^(−1/d) for m samples in d inputs
    /// (docs/methods.md §4.4); 0 keeps the paper's bounds [default: 0.5 for the
    /// classification samplers in two or more inputs, 0 in one input and for EIGF, MEPE and
    /// the one-shot designs].
    #[arg(long, value_name = "FLOOR")]
    length_scale_floor: Option<f64>,
    /// Lyapunov estimator over the problem's own (P1–P5: paper).
    #[command(flatten)]
    estimator: EstimatorArgs,
    /// Classification: stop before the budget once both classes are sampled and the
    /// estimated misclassified share of the domain (the kriging's mean probability of a
    /// wrong sign over fixed Monte Carlo points, in convergence.csv) falls below SHARE,
    /// e.g. 0.005.
    #[arg(long, value_name = "SHARE")]
    stop_at: Option<f64>,
    /// Run this many seeds (seed, seed+1, …) and report mean and spread.
    #[arg(long, default_value_t = 1)]
    repeat: usize,
    /// Study directory [default: `studies/PROBLEM-SAMPLER-sSEED`].
    #[arg(long, short)]
    out: Option<PathBuf>,
    /// Reference set: auto (cached, computed if missing), none, or a grid CSV file.
    #[arg(long, default_value = "auto")]
    reference: String,
    /// Reference-set size [default: the problem's].
    #[arg(long)]
    reference_size: Option<usize>,
    /// Cache directory of reference sets.
    #[arg(long)]
    cache: Option<PathBuf>,
    #[command(flatten)]
    run: RunArgs,
    #[command(flatten)]
    feedback: FeedbackArgs,
}

pub(super) fn run_study(a: RunStudyArgs) -> Result<(), CliError> {
    let mut p = load_problem(&a.problem)?;
    if let Some(s) = &a.sampler {
        p.sampler = crate::problem::parse_sampler(s).map_err(usage)?;
    }
    if let Some(v) = a.budget {
        p.budget = v;
    }
    if let Some(v) = a.initial {
        p.initial = v;
    }
    if let Some(v) = a.seed {
        p.seed = v;
    }
    if let Some(v) = a.batch {
        p.batch = v;
    }
    if let Some(m) = &a.mode {
        p.mode = crate::problem::parse_mode(m).map_err(usage)?;
    }
    if let Some(c) = &a.crowding {
        p.crowding = crate::problem::parse_crowding(c).map_err(usage)?;
    }
    if let Some(c) = &a.nugget {
        p.nugget = crate::problem::parse_nugget(c).map_err(usage)?;
    }
    if let Some(c) = &a.fit_objective {
        p.fit_objective = crate::problem::parse_fit_objective(c).map_err(usage)?;
    }
    if let Some(c) = &a.kernel {
        p.kernel = crate::problem::parse_kernel(c).map_err(usage)?;
    }
    if a.length_scale_floor.is_some() {
        p.length_scale_floor = a.length_scale_floor;
    }
    if let Some(v) = a.reference_size {
        p.reference_size = v;
    }
    apply_estimator_args(&mut p, &a.estimator)?;
    if a.stop_at.is_some() {
        p.stop_at = a.stop_at;
    }
    p.validate().map_err(usage)?;
    const MAX_REPEAT: usize = 1000;
    if !(1..=MAX_REPEAT).contains(&a.repeat) {
        return Err(usage(anyhow!(
            "--repeat {} must lie in [1, {MAX_REPEAT}]",
            a.repeat
        )));
    }
    let mut run_args = a.run.clone();
    if run_args.workers.is_none() {
        run_args.workers = p.workers;
    }
    let (cfg, wait) = run_args.dispatch_config()?;
    let cache = a
        .cache
        .clone()
        .unwrap_or_else(crate::reference::default_cache);
    let reference = obtain_reference(&p, &a.reference, p.reference_size, &cache, &run_args)?;
    // The default directory never clobbers an earlier study: -2, -3, … are appended.
    let base = a.out.clone().unwrap_or_else(|| {
        let stem = PathBuf::from("studies").join(format!(
            "{}-{}-s{}",
            p.name,
            crate::study::sampler_name(p.sampler),
            p.seed
        ));
        (1..)
            .map(|i| {
                if i == 1 {
                    stem.clone()
                } else {
                    PathBuf::from(format!("{}-{i}", stem.display()))
                }
            })
            .find(|d| !d.exists())
            .unwrap_or(stem)
    });
    let feedback = crate::study::Feedback {
        quiet: a.run.quiet,
        json: a.feedback.json,
    };
    let mut finals = Vec::new();
    let mut short = Vec::new();
    for rep in 0..a.repeat {
        let mut pr = p.clone();
        pr.seed = p.seed.wrapping_add(rep as u64);
        let dir = if a.repeat == 1 {
            base.clone()
        } else {
            base.join(format!("rep-{:02}", rep + 1))
        };
        if dir.join("journal.jsonl").exists() {
            return Err(usage(anyhow!(
                "{} holds a study already: `coordinator resume {}` continues it",
                dir.display(),
                dir.display()
            )));
        }
        let run = crate::study::StudyRun {
            dir: dir.clone(),
            reference: reference.clone(),
            dispatch: cfg.clone(),
            ns: run_args.namespace_for(pr.model.as_ref().map(|m| m.path.as_path()))?,
            feedback,
            worker_wait: wait,
        };
        let out = crate::study::run(&pr, &run).map_err(study_err)?;
        report(&pr, &dir, &out, run.reference.is_some());
        finals.push(out.final_score());
        if let Some(why) = out.shortfall(pr.budget) {
            short.push(format!("{}: {why}", dir.display()));
        }
    }
    if a.repeat > 1 {
        crate::study::write_summary(&p, &base, &finals).map_err(run_err)?;
    }
    shortfall_error(short)
}

/// The exit class of a study's failure: 3 when another process holds the study folder.
fn study_err(e: crate::study::StudyError) -> CliError {
    match e {
        crate::study::StudyError::Locked(_) => worker::cli::busy(e),
        // A journal that cannot be resumed (edited, of another format or build): bad input.
        crate::study::StudyError::Resume { .. } => usage(e),
        e => run_err(e),
    }
}

/// A study that could not reach its budget is not a success: exit 1, saying why.
fn shortfall_error(short: Vec<String>) -> Result<(), CliError> {
    if short.is_empty() {
        return Ok(());
    }
    Err(run_err(anyhow!(
        "{} (its outputs are written)",
        short.join("; ")
    )))
}

pub(super) fn resume_study(
    dir: &std::path::Path,
    run: &RunArgs,
    feedback: &FeedbackArgs,
) -> Result<(), CliError> {
    let (cfg, wait) = run.dispatch_config()?;
    let journal = dir.join("journal.jsonl");
    if !journal.is_file() {
        return Err(usage(anyhow!(
            "{} has no journal.jsonl{}",
            dir.display(),
            if journal.exists() {
                " file (it is not a regular file)"
            } else {
                ""
            }
        )));
    }
    // The reference set of the journaled problem, if cached.
    let (records_problem, reference) = {
        let text = std::fs::read_to_string(&journal)
            .with_context(|| format!("reading {}", journal.display()))
            .map_err(usage)?;
        let first: serde_json::Value = text
            .lines()
            .next()
            .and_then(|l| serde_json::from_str(l).ok())
            .ok_or_else(|| usage(anyhow!("{}: no start record", journal.display())))?;
        crate::study::check_journal_format(&first)
            .map_err(|e| usage(anyhow!("{}: {e}", journal.display())))?;
        let p = crate::study::problem_from_json(&first["problem"])
            .map_err(|e| usage(anyhow!("{}: {e}", journal.display())))?;
        // The reference set the study was started with, else the cached one.
        let path = first["reference"]
            .as_str()
            .map(PathBuf::from)
            .unwrap_or_else(|| {
                crate::reference::cached_path(
                    &crate::reference::default_cache(),
                    &p,
                    p.reference_size,
                )
            });
        let r = match crate::reference::load(&path, &p) {
            Ok(r) => Some(r),
            Err(e) => {
                tracing::warn!("no reference set for scoring: {e}");
                None
            }
        };
        (p, r)
    };
    let run_cfg = crate::study::StudyRun {
        dir: dir.to_path_buf(),
        reference,
        dispatch: cfg,
        ns: run.namespace_for(records_problem.model.as_ref().map(|m| m.path.as_path()))?,
        feedback: crate::study::Feedback {
            quiet: run.quiet,
            json: feedback.json,
        },
        worker_wait: wait,
    };
    let has_reference = run_cfg.reference.is_some();
    let (p, out) = crate::study::resume(dir, run_cfg).map_err(study_err)?;
    debug_assert_eq!(p.name, records_problem.name);
    report(&p, dir, &out, has_reference);
    shortfall_error(
        out.shortfall(p.budget)
            .map(|why| format!("{}: {why}", dir.display()))
            .into_iter()
            .collect(),
    )
}

pub(super) fn report(
    p: &crate::problem::Problem,
    dir: &std::path::Path,
    out: &crate::study::StudyOutcome,
    has_reference: bool,
) {
    let score = match (out.final_score(), has_reference) {
        (Some(s), _) => s.short(),
        (None, false) => "no reference set: no score".into(),
        (None, true) => "no surrogate was fitted: no score".into(),
    };
    let paper = match p.paper {
        Some(crate::problem::PaperFigures::Classification { positive, negative }) => {
            format!(" (paper: a_p(>=0) {positive:.2}% a_p(<0) {negative:.2}%)")
        }
        Some(crate::problem::PaperFigures::Regression { mae, rmse, r2, .. }) => {
            format!(" (paper: MAE {mae:.2} RMSE {rmse:.2} R2 {r2:.2})")
        }
        None => String::new(),
    };
    eprintln!(
        "{}: {} samples ({} evaluated now, {} failed); {score}{paper}",
        dir.display(),
        out.samples.len(),
        out.evaluated,
        out.failed
    );
}
