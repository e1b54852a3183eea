//! `coordinator reference` (a problem's reference set into the cache) and `coordinator
//! compare` (the paper's Table 3 metamodels on one-shot designs).

use super::*;

/// Table 3 into `out` (sample grids, `table3.csv`), printed as it goes; returns the rows.
pub(super) fn compare(
    problem: &str,
    sizes: &[usize],
    out: &std::path::Path,
    seed: u64,
    cache: Option<PathBuf>,
    run: &RunArgs,
) -> Result<Vec<crate::compare::CompareRow>, CliError> {
    use std::fmt::Write as _;
    let p = load_problem(problem)?;
    if p.qoi != crate::problem::Qoi::StickingTime {
        return Err(usage(anyhow!(
            "compare needs a sticking-time problem (like P0)"
        )));
    }
    if sizes.is_empty()
        || sizes
            .iter()
            .any(|&n| !(2..=crate::problem::MAX_BUDGET).contains(&n))
    {
        return Err(usage(anyhow!(
            "--sizes needs sample counts in [2, {}]",
            crate::problem::MAX_BUDGET
        )));
    }
    // Every argument checked before the first file is written.
    run.dispatch_config()?;
    let cache = cache.unwrap_or_else(crate::reference::default_cache);
    let reference = obtain_reference(&p, "auto", p.reference_size, &cache, run)?
        .ok_or_else(|| run_err(anyhow!("no reference set")))?;
    std::fs::create_dir_all(out)
        .with_context(|| format!("creating {}", out.display()))
        .map_err(run_err)?;
    let mut table = String::from("n,model,mae,rmse,rmae,r2,fit_seconds,paper_mae\n");
    let mut rows = Vec::new();
    eprintln!("n     model          MAE      RMSE     R2      fit      paper MAE");
    for &n in sizes {
        let plan = GridPlan::from_box(&p.vary, Design::Tplhd, n, &p.base, p.eval).map_err(usage)?;
        let path = out.join(format!("samples-{n}.csv"));
        let (cfg, wait) = run.dispatch_config()?;
        crate::grid::run_grid(&plan, &path, &run.namespace()?, cfg, wait, &mut Quiet)
            .map_err(run_err)?;
        let samples = crate::reference::load(&path, &p).map_err(run_err)?;
        let paper = crate::compare::PAPER_P0_MAE
            .iter()
            .find(|r| r.0 == n)
            .map(|r| r.1);
        for row in crate::compare::compare(
            &p.lower(),
            &p.upper(),
            &samples.x,
            &samples.y,
            &reference,
            seed,
        ) {
            let pm = paper
                .filter(|_| p.name == "P0")
                .zip(crate::compare::MODELS.iter().position(|m| *m == row.model))
                .map(|(v, k)| v[k]);
            let pm_s = pm.map_or(String::new(), |v| v.to_string());
            match &row.errors {
                Ok(e) => {
                    let _ = writeln!(
                        table,
                        "{n},{},{},{},{},{},{},{pm_s}",
                        row.model, e.mae, e.rmse, e.rmae, e.r2, row.fit_seconds
                    );
                    eprintln!(
                        "{n:<5} {:<14} {:<8.4} {:<8.4} {:<7.4} {:<7.2}s {}",
                        row.model, e.mae, e.rmse, e.r2, row.fit_seconds, pm_s
                    );
                }
                Err(msg) => {
                    let _ = writeln!(table, "{n},{},,,,,{},{pm_s}", row.model, row.fit_seconds);
                    eprintln!("{n:<5} {:<14} failed: {msg}", row.model);
                }
            }
            rows.push(row);
        }
    }
    let path = out.join("table3.csv");
    worker::cli::write_atomic(&path, table.as_bytes()).map_err(run_err)?;
    eprintln!("{}", path.display());
    Ok(rows)
}

pub(super) fn reference(
    problem: &str,
    size: Option<usize>,
    cache: Option<PathBuf>,
    export: Option<PathBuf>,
    estimator: &EstimatorArgs,
    run: &RunArgs,
) -> Result<(), CliError> {
    let mut p = load_problem(problem)?;
    apply_estimator_args(&mut p, estimator)?;
    let size = size.unwrap_or(p.reference_size);
    const MAX_REFERENCE: usize = 1_000_000;
    if !(2..=MAX_REFERENCE).contains(&size) {
        return Err(usage(anyhow!(
            "--size {size} must lie in [2, {MAX_REFERENCE}]"
        )));
    }
    // The plan (its design) checked before the cache folder is made.
    crate::reference::plan(&p, size).map_err(usage)?;
    if let Some(dir) = &export {
        if dir.exists() && !dir.is_dir() {
            return Err(usage(anyhow!(
                "--export {}: exists and is not a directory",
                dir.display()
            )));
        }
    }
    let cache = cache.unwrap_or_else(crate::reference::default_cache);
    let (cfg, wait) = run.dispatch_config()?;
    let ns = run.namespace_for(p.model.as_ref().map(|m| m.path.as_path()))?;
    let mut progress = progress_for(run.quiet, size);
    let started = std::time::Instant::now();
    let r = crate::reference::compute(&p, size, &cache, &ns, cfg, wait, progress.as_mut())
        .map_err(run_err)?;
    eprintln!("{}: {} reference points", r.path.display(), r.x.len());
    if let Some(dir) = export {
        let provenance = serde_json::json!({
            "command": crate::lock::recorded_command_line(),
            "problem": crate::study::problem_to_json(&p),
            "size": size,
            "points_ok": r.x.len(),
            "commit": option_env!("STICKSLIP_COMMIT").map(str::to_owned)
                .or_else(|| std::env::var("STICKSLIP_COMMIT").ok()),
            "version": env!("CARGO_PKG_VERSION"),
            "wall_seconds_this_run": started.elapsed().as_secs_f64(),
            "note": "computed with the project's own workers; file name = problem-size-FNV1a(settings)",
        });
        let path =
            crate::reference::export(&r.path, &dir, &p, size, provenance).map_err(run_err)?;
        eprintln!("exported {}", path.display());
    }
    Ok(())
}
