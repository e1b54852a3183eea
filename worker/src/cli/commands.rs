//! `worker eval`, `worker trace` and `worker scan`: evaluations in-process, printed as JSON
//! or written as CSV.

use super::args::*;
use super::*;

/// The oscillator's states are of order 0.1–1: a tolerance above this lets the error
/// control accept any step (the integration then diverges or says nothing).
const MAX_TOLERANCE: f64 = 1e-2;

fn check_tolerances(o: &SolverOptions) -> Result<(), CliError> {
    for (flag, v) in [("--rtol", o.rtol), ("--atol", o.atol)] {
        if !(v > 0.0 && v <= MAX_TOLERANCE) {
            return Err(usage(anyhow::anyhow!(
                "{flag} {v} must lie in (0, {MAX_TOLERANCE}] for the oscillator"
            )));
        }
    }
    Ok(())
}

pub(super) fn checked_solver(a: &SolverArgs) -> Result<SolverOptions, CliError> {
    let o = a.options(SolverOptions::default());
    check_tolerances(&o)?;
    let s = EvalSettings {
        solver: o,
        ..EvalSettings::sticking_only()
    };
    s.validate().map_err(usage)?;
    Ok(o)
}

/// Evaluation settings from the shared arguments (tolerance defaults depend on whether the
/// Lyapunov exponent is estimated), validated; an invalid setting is a usage error.
pub fn eval_settings(
    solver: &SolverArgs,
    sticking: &StickingArgs,
    lyapunov: &LyapunovArgs,
) -> Result<EvalSettings, CliError> {
    let lyapunov = lyapunov.settings()?;
    let settings = EvalSettings {
        solver: solver.options(solver_defaults(&lyapunov)),
        lyapunov,
        sticking: sticking.settings(),
        ..Default::default()
    };
    check_tolerances(&settings.solver)?;
    settings.validate().map_err(usage)?;
    Ok(settings)
}

pub(super) fn eval(a: EvalArgs) -> Result<(), CliError> {
    let p = a.params.params().map_err(usage)?;
    let settings = eval_settings(&a.solver, &a.sticking, &a.lyapunov)?;
    dynamics::eval::check_stiffness(&p, &settings).map_err(usage)?;
    let r = evaluate(&p, &settings).map_err(run_err)?;
    let mut out = serde_json::json!({
        "params": params_json(&p),
        "settings": settings_json(&settings),
        "sticking_time": r.sticking_time,
        "stats": {
            "accepted_steps": r.stats.accepted,
            "rejected_steps": r.stats.rejected,
            "rhs_calls": r.stats.rhs_calls,
        },
        "seconds": r.seconds,
    });
    if let Some(l) = &r.lyapunov {
        out["lle"] = serde_json::json!({
            "value": l.lle(),
            "uncertainty": l.uncertainty[0],
            "chaotic": l.chaotic(),
            "verdict": l.verdict().name(),
            "interval95": <[f64; 2]>::from(l.interval95()),
            "t_averaged": l.t_averaged,
            "blocks": l.blocks,
        });
        if l.exponents.len() > 1 {
            out["spectrum"] = serde_json::json!({
                "exponents": l.exponents,
                "uncertainty": l.uncertainty,
            });
        }
    }
    let mut stdout = std::io::stdout().lock();
    writeln!(stdout, "{out:#}").map_err(run_err)?;
    Ok(())
}

pub(super) fn settings_json(s: &EvalSettings) -> serde_json::Value {
    let mut v = serde_json::json!({
        "rtol": s.solver.rtol,
        "atol": s.solver.atol,
        "h_max": s.solver.h_max,
        "window": [s.sticking.t_start, s.sticking.t_end],
        "threshold": s.sticking.v_threshold,
    });
    if let Some(l) = &s.lyapunov {
        let (delta, step) = match l.method {
            Method::Perturbation { delta } => (serde_json::json!(delta), serde_json::Value::Null),
            Method::Tangent => (serde_json::Value::Null, serde_json::Value::Null),
            Method::AxisJacobian { delta, step } => {
                (serde_json::json!(delta), serde_json::json!(step))
            }
        };
        v["lyapunov"] = serde_json::json!({
            "method": l.method.name(),
            "mode": match l.mode { Mode::Largest => "largest", Mode::Spectrum => "spectrum" },
            "delta": delta,
            "map_step": step,
            "t_transient": l.t_transient,
            "t_average": l.t_average,
            "blocks": l.blocks,
            "max_growth": l.max_growth,
            "early_stop": l.early_stop.map(|e| serde_json::json!({"min_blocks": e.min_blocks, "confidence": e.confidence})),
            "control": match l.control { ErrorControl::Reference => "reference", ErrorControl::All => "all" },
        });
    }
    v
}

/// The parameters as a JSON object keyed by canonical names.
pub fn params_json(p: &Params) -> serde_json::Value {
    let raw = p.to_raw();
    let mut m = serde_json::Map::new();
    for name in ParamName::ALL {
        if let Some(v) = raw.get(name) {
            m.insert(name.as_str().into(), v.into());
        }
    }
    let conv = match p.z {
        ZConvention::SteadyState { .. } => "steady_state",
        ZConvention::Constant { .. } => "constant",
    };
    m.insert("z_convention".into(), conv.into());
    serde_json::Value::Object(m)
}

pub(super) fn trace(a: TraceArgs) -> Result<(), CliError> {
    let p = a.params.params().map_err(usage)?;
    let solver = checked_solver(&a.solver)?;
    let s = TraceSettings {
        solver,
        t_out_start: a.from,
        t_end: a.t_end,
        dt: a.dt,
    };
    let classify = |e: trajectory::TraceError| match e {
        trajectory::TraceError::Eval(_) => run_err(e),
        _ => usage(e),
    };
    if a.strobe.is_some() && !(p.omega > 0.0) {
        return Err(classify(trajectory::TraceError::NoForcing {
            omega: p.omega,
        }));
    }
    // Everything checked before the first file is written.
    let horizon = dynamics::sticking::MAX_HORIZON;
    if !(a.from >= 0.0 && a.from <= a.t_end && a.t_end <= horizon && a.dt > 0.0) {
        return Err(usage(anyhow::anyhow!(
            "need 0 <= --from <= --t-end <= {horizon} s and --dt > 0, got --from {}, --t-end {}, \
             --dt {}",
            a.from,
            a.t_end,
            a.dt
        )));
    }
    if let Some(strobe) = &a.strobe {
        check_strobe(&[p], a.strobe_from, a.t_end)
            .map_err(|e| usage(anyhow::anyhow!("--strobe-from {}: {e}", a.strobe_from)))?;
        distinct_outputs(&[("-o", &a.out), ("--strobe", strobe)])?;
    }
    dynamics::eval::check_time_scales(&p, a.t_end, solver.max_steps).map_err(usage)?;
    let tr = trajectory::time_response(&p, &s).map_err(classify)?;
    write_samples(&a.out, &tr).map_err(run_err)?;
    if let Some(path) = &a.strobe {
        let st = trajectory::stroboscopic(&p, solver, a.strobe_from, a.t_end).map_err(classify)?;
        write_samples(path, &st).map_err(run_err)?;
    }
    Ok(())
}

pub(super) fn scan(a: ScanArgs) -> Result<(), CliError> {
    let name: ParamName = a.param.parse().map_err(usage)?;
    if !(a.from.is_finite() && a.to.is_finite()) || a.points < 2 {
        return Err(usage(anyhow::anyhow!(
            "scan range needs finite --from/--to and --points >= 2"
        )));
    }
    const MAX_POINTS: usize = 1_000_000;
    if a.points > MAX_POINTS {
        return Err(usage(anyhow::anyhow!(
            "--points {} exceeds the limit of {MAX_POINTS}",
            a.points
        )));
    }
    if a.threads == Some(0) {
        return Err(usage(anyhow::anyhow!("--threads must be at least 1")));
    }
    let swept_and_set = a.params.set.iter().any(|s| {
        s.split_once('=')
            .and_then(|(n, _)| n.trim().parse::<ParamName>().ok())
            == Some(name)
    });
    if swept_and_set {
        return Err(usage(anyhow::anyhow!(
            "parameter {name} is both swept (--param) and set (--set); give it once"
        )));
    }
    if let Some(b) = &a.bifurcation {
        distinct_outputs(&[("-o", &a.out), ("--bifurcation", b)])?;
    }
    let base = a.params.params().map_err(usage)?;
    let values: Vec<f64> = (0..a.points)
        .map(|i| a.from + (a.to - a.from) * i as f64 / (a.points - 1) as f64)
        .collect();
    // Validate every point before any work starts.
    let points: Vec<Params> = values
        .iter()
        .map(|&v| {
            let mut raw = base.to_raw();
            raw.set(name, v);
            raw.check()
        })
        .collect::<Result<_, _>>()
        .map_err(usage)?;
    let lyapunov = a.lyapunov.settings()?;
    let settings = EvalSettings {
        solver: a.solver.options(solver_defaults(&lyapunov)),
        lyapunov,
        ..Default::default()
    };
    check_tolerances(&settings.solver)?;
    settings.validate().map_err(usage)?;
    for (p, v) in points.iter().zip(&values) {
        dynamics::eval::check_stiffness(p, &settings)
            .map_err(|e| usage(anyhow::anyhow!("{name} = {v}: {e}")))?;
    }
    if a.bifurcation.is_some() {
        check_strobe(&points, a.strobe_from, a.strobe_to)
            .map_err(|e| usage(anyhow::anyhow!("--strobe-from/--strobe-to: {e}")))?;
        dynamics::eval::check_time_scales(&points[0], a.strobe_to, settings.solver.max_steps)
            .map_err(usage)?;
    }
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let results = dynamics::parallel::parallel_map(&points, threads, |p| {
        let e = evaluate(p, &settings)?;
        let strobe = match &a.bifurcation {
            Some(_) => trajectory::stroboscopic(p, settings.solver, a.strobe_from, a.strobe_to)
                .map_err(|e| match e {
                    trajectory::TraceError::Eval(e) => e,
                    other => unreachable!("strobe settings were checked: {other}"),
                })?,
            None => Vec::new(),
        };
        Ok::<_, dynamics::eval::EvalError>((e, strobe))
    });
    let mut table = format!(
        "{},lle,uncertainty,chaotic,sticking_time,rhs_calls,seconds\n",
        name.as_str()
    );
    let mut bif = format!("{},t,X,Xdot\n", name.as_str());
    let mut failures = 0;
    for (v, r) in values.iter().zip(results) {
        use std::fmt::Write as _;
        match r {
            Ok((e, strobe)) => {
                let (lle, unc, chaotic) = e
                    .lyapunov
                    .as_ref()
                    .map_or((f64::NAN, f64::NAN, String::new()), |l| {
                        (l.lle(), l.uncertainty[0], u8::from(l.chaotic()).to_string())
                    });
                let _ = writeln!(
                    table,
                    "{v},{lle},{unc},{chaotic},{},{},{}",
                    e.sticking_time, e.stats.rhs_calls, e.seconds
                );
                for s in strobe {
                    let _ = writeln!(bif, "{v},{},{},{}", s.t, s.x, s.xd);
                }
            }
            Err(e) => {
                failures += 1;
                tracing::error!("{}={v}: {e}", name.as_str());
                let _ = writeln!(table, "{v},,,,,,");
            }
        }
    }
    write_atomic(&a.out, table.as_bytes()).map_err(run_err)?;
    if let Some(path) = &a.bifurcation {
        write_atomic(path, bif.as_bytes()).map_err(run_err)?;
    }
    if failures > 0 {
        return Err(run_err(anyhow::anyhow!(
            "{failures} of {} evaluations failed (empty rows in {})",
            values.len(),
            a.out.display()
        )));
    }
    Ok(())
}

pub(super) fn check_strobe(
    points: &[Params],
    from: f64,
    to: f64,
) -> Result<(), trajectory::TraceError> {
    for p in points {
        if !(p.omega > 0.0) {
            return Err(trajectory::TraceError::NoForcing { omega: p.omega });
        }
    }
    if !(from >= 0.0 && from <= to && to.is_finite()) {
        return Err(trajectory::TraceError::Times {
            t0: from,
            t1: to,
            dt: 2.0 * std::f64::consts::PI / points[0].omega,
        });
    }
    if to > dynamics::sticking::MAX_HORIZON {
        return Err(trajectory::TraceError::TooLong { t_end: to });
    }
    Ok(())
}

/// Refuses two outputs of one command that are the same file (the second would overwrite
/// the first).
pub(super) fn distinct_outputs(outs: &[(&str, &Path)]) -> Result<(), CliError> {
    let ids: Vec<PathBuf> = outs
        .iter()
        .map(|(_, p)| {
            let parent = p
                .parent()
                .filter(|d| !d.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            std::fs::canonicalize(parent)
                .map(|d| d.join(p.file_name().unwrap_or_default()))
                .unwrap_or_else(|_| p.to_path_buf())
        })
        .collect();
    for i in 0..ids.len() {
        for j in 0..i {
            if ids[i] == ids[j] {
                return Err(usage(anyhow::anyhow!(
                    "{} and {} name the same file ({}): give each output its own path",
                    outs[j].0,
                    outs[i].0,
                    outs[i].1.display()
                )));
            }
        }
    }
    Ok(())
}

pub(super) fn write_samples(path: &Path, samples: &[Sample]) -> anyhow::Result<()> {
    let mut text = String::with_capacity(samples.len() * 100);
    text.push_str("t,X,Xdot,z,V_R,friction\n");
    for s in samples {
        use std::fmt::Write as _;
        let _ = writeln!(
            text,
            "{},{},{},{},{},{}",
            s.t, s.x, s.xd, s.z, s.vr, s.friction
        );
    }
    write_atomic(path, text.as_bytes())
}
