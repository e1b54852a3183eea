//! `coordinator grid` (any list or design of points over the workers) and `coordinator
//! design` (a TPLHD printed as CSV).

use super::*;

/// Design of a grid over a box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DesignArg {
    /// Translational-propagation Latin hypercube of --n points.
    Tplhd,
    /// --n evenly spaced levels per dimension, ends included.
    Regular,
}

/// Arguments of `coordinator grid`.
#[derive(Debug, Args)]
pub struct GridArgs {
    /// Output CSV (created, or resumed if it exists).
    #[arg(long, short)]
    out: PathBuf,
    /// Points to evaluate: a CSV whose header names the parameters that vary.
    #[arg(long, conflicts_with_all = ["vary"])]
    points: Option<PathBuf>,
    /// Evaluate the model of this problem file (its `[model]` table: README, "Your own
    /// simulator") instead of the oscillator, over the box of its `[vary]` (or at --points),
    /// its `[fixed]` values held; spawned workers serve it with `worker serve --model FILE`,
    /// and remote ones must too.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["vary"])]
    model: Option<PathBuf>,
    /// A parameter that varies over [LO, HI], e.g. `--vary K1=0.5:1.0 --vary K2=0:0.6`.
    #[arg(long, value_name = "NAME=LO:HI")]
    vary: Vec<String>,
    /// Design over the box given by --vary.
    #[arg(long, value_enum, default_value_t = DesignArg::Tplhd)]
    design: DesignArg,
    /// Points of a TPLHD, or levels per dimension of a regular grid.
    #[arg(long, short, default_value_t = 100)]
    n: usize,
    /// Evaluate again the points whose rows record a failure (e.g. workers that died for a
    /// passing reason); their old rows are removed first.
    #[arg(long)]
    retry_failed: bool,
    /// Take over an existing output that has no settings record (written by an old version,
    /// or copied without it): every row is checked against this grid's points, then this
    /// run's settings are recorded beside it. Without it such an output is refused, since
    /// its rows' settings cannot be checked.
    #[arg(long)]
    adopt: bool,
    /// Evaluate only shard K of N of the points (ids i with i mod N = K − 1), e.g. one task
    /// of a job array; `coordinator merge` joins the N outputs into the full grid.
    #[arg(long, value_name = "K/N", allow_hyphen_values = true)]
    shard: Option<String>,
    #[command(flatten)]
    params: ParamArgs,
    #[command(flatten)]
    solver: SolverArgs,
    #[command(flatten)]
    sticking: StickingArgs,
    #[command(flatten)]
    lyapunov: LyapunovArgs,
    #[command(flatten)]
    run: RunArgs,
}

pub(super) fn design(n: usize, lower: &[f64], upper: &[f64]) -> Result<(), CliError> {
    if lower.len() != upper.len() {
        return Err(usage(anyhow!(
            "--lower has {} bounds but --upper has {}",
            lower.len(),
            upper.len()
        )));
    }
    for (k, (lo, hi)) in lower.iter().zip(upper).enumerate() {
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(usage(anyhow!(
                "dimension {k}: bounds [{lo}, {hi}] must be finite with lower < upper"
            )));
        }
    }
    let x = tplhd(n, lower, upper).map_err(usage)?;
    let mut out = std::io::stdout().lock();
    for row in x {
        let line: Vec<String> = row.iter().map(|v| v.to_string()).collect();
        writeln!(out, "{}", line.join(",")).map_err(run_err)?;
    }
    Ok(())
}

pub(super) fn parse_vary(s: &str) -> anyhow::Result<(ParamName, f64, f64)> {
    let (name, range) = s
        .split_once('=')
        .with_context(|| format!("--vary '{s}': expected NAME=LO:HI"))?;
    let (lo, hi) = range
        .split_once(':')
        .with_context(|| format!("--vary '{s}': expected NAME=LO:HI"))?;
    let name: ParamName = name.trim().parse()?;
    let lo: f64 = lo
        .trim()
        .parse()
        .with_context(|| format!("--vary '{s}': bad LO"))?;
    let hi: f64 = hi
        .trim()
        .parse()
        .with_context(|| format!("--vary '{s}': bad HI"))?;
    Ok((name, lo, hi))
}

pub(super) fn grid(a: GridArgs) -> Result<(), CliError> {
    if let Some(points) = &a.points {
        let same = match (std::fs::canonicalize(points), std::fs::canonicalize(&a.out)) {
            (Ok(p), Ok(o)) => p == o,
            _ => points == &a.out,
        };
        if same {
            return Err(usage(anyhow!(
                "-o {} is the --points file itself: the results go to another file",
                a.out.display()
            )));
        }
    }
    let design = match a.design {
        DesignArg::Tplhd => Design::Tplhd,
        DesignArg::Regular => Design::Regular,
    };
    if let Some(path) = &a.model {
        return model_grid(&a, path, design);
    }
    let base = dynamics::params::RawParams::from_assignments(&a.params.set).map_err(usage)?;
    base.check().map_err(usage)?;
    let settings = worker::cli::eval_settings(&a.solver, &a.sticking, &a.lyapunov)?;
    let plan = match &a.points {
        Some(path) => GridPlan::from_csv(path, &base, settings),
        None => {
            let vary = a
                .vary
                .iter()
                .map(|v| parse_vary(v))
                .collect::<anyhow::Result<Vec<_>>>()
                .map_err(usage)?;
            GridPlan::from_box(&vary, design, a.n, &base, settings)
        }
    }
    .map_err(usage)?;
    let plan = with_shard(plan, a.shard.as_deref())?;
    // A parameter both fixed by --set and varied would silently lose one of the two.
    for s in &a.params.set {
        let name = s.split_once('=').map_or(s.as_str(), |(n, _)| n).trim();
        if let Ok(n) = name.parse::<ParamName>() {
            if plan.names.iter().any(|v| v == n.as_str()) {
                return Err(usage(anyhow!(
                    "parameter {n} is both set (--set {s}) and varied ({}); give it once",
                    if a.points.is_some() {
                        "a column of --points"
                    } else {
                        "--vary"
                    }
                )));
            }
        }
    }
    let (cfg, wait) = a.run.dispatch_config()?;
    let ns = a.run.namespace()?;
    run_plan(&a, &plan, cfg, wait, ns)
}

fn with_shard(plan: GridPlan, shard: Option<&str>) -> Result<GridPlan, CliError> {
    Ok(match shard {
        Some(s) => plan
            .with_shard(crate::grid::Shard::parse(s).map_err(|e| usage(anyhow!("--shard: {e}")))?),
        None => plan,
    })
}

/// `grid --model FILE`: the points of the model's box (or of --points) over workers that
/// serve it.
fn model_grid(a: &GridArgs, path: &std::path::Path, design: Design) -> Result<(), CliError> {
    // The oscillator's own arguments have no meaning for another model: refuse them rather
    // than ignore them.
    if !a.params.set.is_empty() {
        return Err(usage(anyhow!(
            "--set fixes an oscillator parameter; a model's fixed values are its file's [fixed]"
        )));
    }
    let file = worker::model::file::ModelFile::read(path)
        .map_err(usage)?
        .ok_or_else(|| usage(anyhow!("{} has no [model] table", path.display())))?;
    let plan = match &a.points {
        Some(points) => GridPlan::for_model_from_csv(&file, points),
        None => GridPlan::for_model(&file, design, a.n),
    }
    .map_err(usage)?;
    let plan = with_shard(plan, a.shard.as_deref())?;
    let (mut cfg, wait) = a.run.dispatch_config()?;
    let canonical = std::fs::canonicalize(path).map_err(run_err)?;
    cfg.serve_model(&file, &canonical);
    let ns = a.run.namespace_for(Some(path))?;
    run_plan(a, &plan, cfg, wait, ns)
}

fn run_plan(
    a: &GridArgs,
    plan: &GridPlan,
    cfg: crate::dispatch::DispatchConfig,
    wait: Duration,
    ns: protocol::transport::Namespace,
) -> Result<(), CliError> {
    tracing::info!(study = ns.study(), points = plan.len(), "grid starts");
    let mut progress = progress_for(a.run.quiet, plan.len());
    let summary = crate::grid::run_grid_with(
        plan,
        &a.out,
        &ns,
        cfg,
        wait,
        progress.as_mut(),
        crate::grid::Reopen {
            retry_failed: a.retry_failed,
            adopt: a.adopt,
        },
    )
    .map_err(|e| match e {
        crate::grid::GridError::Mismatch { .. }
        | crate::grid::GridError::Settings { .. }
        | crate::grid::GridError::NoRecord { .. } => usage(e),
        crate::grid::GridError::Locked(_) => worker::cli::busy(e),
        other => run_err(other),
    })?;
    eprintln!(
        "{}: {} points, {} already done, {} evaluated, {} failed",
        a.out.display(),
        summary.total,
        summary.skipped,
        summary.ok,
        summary.failed
    );
    if summary.failed > 0 && summary.ok == 0 {
        return Err(run_err(anyhow!(
            "every one of the {} points evaluated failed (their rows, with the reason in the \
             error column, are in {})",
            summary.failed,
            a.out.display()
        )));
    }
    Ok(())
}

/// Arguments of `coordinator merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The merged output CSV (must not exist); its settings record is written beside it.
    #[arg(long, short)]
    out: PathBuf,
    /// The outputs of `grid --shard K/N`, one per K (any order).
    #[arg(required = true)]
    shards: Vec<PathBuf>,
}

/// `coordinator merge`.
pub(super) fn merge(a: MergeArgs) -> Result<(), CliError> {
    let s = crate::grid::merge(&a.shards, &a.out).map_err(|e| match e {
        crate::grid::GridError::Locked(_) => worker::cli::busy(e),
        e => usage(e),
    })?;
    eprintln!(
        "{}: {} rows from {} shards ({} failed)",
        a.out.display(),
        s.rows,
        s.shards,
        s.failed
    );
    Ok(())
}
