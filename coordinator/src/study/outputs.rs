//! The study's files: `samples.csv`, `convergence.csv`, `metrics.json` and a repeated
//! study's `summary.json`.

use super::{out_err, Sample, Score, StudyError, StudyOutcome};
use crate::problem::{problem_to_json, Problem, Qoi};
use crate::reference::ReferenceSet;
use crate::sampling::Sampler;
use serde_json::{json, Value};
use std::path::Path;

/// The standard error of a sample's LLE and its verdict (`dynamics::lyapunov::verdict`:
/// the 95 % interval against the neutral margin); empty cells if the record lacks them.
pub(super) fn sample_verdict(p: &Problem, smp: &Sample) -> (String, &'static str) {
    let se = smp.record["lle_uncertainty"].as_f64();
    let t_av = smp.record["t_averaged"].as_f64();
    let Some(l) = p.eval.lyapunov else {
        return (String::new(), "");
    };
    match (se, t_av) {
        (Some(se), Some(t_av)) if t_av > 0.0 => {
            let block = l.t_average / l.blocks as f64;
            let blocks = (t_av / block).round() as usize;
            (
                se.to_string(),
                dynamics::lyapunov::verdict(smp.y, se, blocks, t_av).name(),
            )
        }
        _ => (String::new(), ""),
    }
}

pub(super) fn write_outputs(
    p: &Problem,
    dir: &Path,
    out: &StudyOutcome,
    reference: Option<&ReferenceSet>,
    sampler: &dyn Sampler,
) -> Result<(), StudyError> {
    use std::fmt::Write as _;
    let names = p.names();
    // LLE studies: the class is the paper's rule (λ1 ≥ 0, what a_p scores); beside it the
    // standard error and the verdict with its interval and margin. A model's: the class is
    // `output ≥ level`; beside it the learned output's standard error (if the model gives
    // one) and the model's other outputs.
    let lle_extra = p.qoi == Qoi::Lle;
    let others: Vec<&str> = p.model.as_ref().map_or_else(Vec::new, |m| {
        m.file
            .spec
            .outputs
            .iter()
            .filter(|o| **o != m.output)
            .map(String::as_str)
            .collect()
    });
    let extra = if lle_extra {
        ",lle_uncertainty,verdict".to_owned()
    } else if p.model.is_some() {
        let mut e = format!(",{}_uncertainty", p.output_name());
        for o in &others {
            e.push(',');
            e.push_str(o);
        }
        e
    } else {
        String::new()
    };
    let level = p.threshold();
    let mut s = format!(
        "order,id,batch,{},{},class,initial{extra}\n",
        names.join(","),
        p.output_name(),
    );
    for (i, smp) in out.samples.iter().enumerate() {
        let xs: Vec<String> = smp.x.iter().map(|v| v.to_string()).collect();
        let _ = write!(
            s,
            "{i},{},{},{},{},{},{}",
            smp.id,
            smp.batch,
            xs.join(","),
            smp.y,
            u8::from(smp.y >= level),
            u8::from(i < p.initial)
        );
        if lle_extra {
            let (se, verdict) = sample_verdict(p, smp);
            let _ = write!(s, ",{se},{verdict}");
        } else if p.model.is_some() {
            let cell = |v: &Value| v.as_f64().map_or_else(String::new, |v| v.to_string());
            let _ = write!(s, ",{}", cell(&smp.record["uncertainty"][p.output_name()]));
            for o in &others {
                let _ = write!(s, ",{}", cell(&smp.record["outputs"][*o]));
            }
        }
        s.push('\n');
    }
    let write = |name: &str, text: &str| {
        let path = dir.join(name);
        worker::cli::write_atomic(&path, text.as_bytes())
            .map_err(|e| out_err(&path, format!("{e:#}")))
    };
    write("samples.csv", &s)?;
    let mut c = String::from(if p.classifies() {
        "samples,ap_positive,ap_negative,misclassified_share\n"
    } else {
        "samples,mae,rmse,rmae,r2\n"
    });
    let share_at = |n: usize| {
        out.shares
            .iter()
            .find(|s| s.0 == n)
            .map_or(String::new(), |s| s.1.to_string())
    };
    if p.classifies() && out.convergence.is_empty() {
        // No reference: the share estimate alone.
        for (n, share, _) in &out.shares {
            let _ = writeln!(c, "{n},,,{share}");
        }
    }
    for (n, sc) in &out.convergence {
        match sc {
            Score::Class(a) => {
                let f = |v: Option<f64>| v.map_or(String::new(), |v| (100.0 * v).to_string());
                let _ = writeln!(
                    c,
                    "{n},{},{},{}",
                    f(a.positive),
                    f(a.negative),
                    share_at(*n)
                );
            }
            Score::Regression(r) => {
                let _ = writeln!(c, "{n},{},{},{},{}", r.mae, r.rmse, r.rmae, r.r2);
            }
        }
    }
    write("convergence.csv", &c)?;
    let metrics = json!({
        "problem": problem_to_json(p),
        "samples": out.samples.len(),
        "failed": out.failed,
        "final": out.final_score().map(Score::to_json),
        "misclassified_share": out.shares.last().map(|s| s.1),
        "stopped_early": out.stopped_early,
        "paper": problem_to_json(p)["paper"],
        // Absolute, as in the journal, whether the study was run or resumed.
        "reference": reference.map(|r| json!({
            "path": std::fs::canonicalize(&r.path).unwrap_or_else(|_| r.path.clone()).display().to_string(),
            "points": r.x.len(),
        })),
        "hyperparameters": sampler.surrogate().model().map(|m| m.hyperparameters().length_scales().to_vec()),
    });
    write("metrics.json", &format!("{metrics:#}\n"))?;
    Ok(())
}

/// Writes `summary.json` of repeated studies: mean, minimum and maximum of the final scores.
pub fn write_summary(p: &Problem, dir: &Path, finals: &[Option<Score>]) -> Result<(), StudyError> {
    let stats = |v: Vec<f64>| {
        if v.is_empty() {
            return Value::Null;
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
        json!({"mean": mean, "sd": sd, "min": v.iter().cloned().fold(f64::INFINITY, f64::min),
               "max": v.iter().cloned().fold(f64::NEG_INFINITY, f64::max), "runs": v.len()})
    };
    let pick = |f: &dyn Fn(&Score) -> Option<f64>| -> Vec<f64> {
        finals.iter().flatten().filter_map(f).collect()
    };
    let summary = match p.classifies() {
        true => json!({
            "ap_positive": stats(pick(&|s| match s { Score::Class(c) => c.positive.map(|v| 100.0 * v), _ => None })),
            "ap_negative": stats(pick(&|s| match s { Score::Class(c) => c.negative.map(|v| 100.0 * v), _ => None })),
        }),
        false => json!({
            "mae": stats(pick(&|s| match s { Score::Regression(r) => Some(r.mae), _ => None })),
            "rmse": stats(pick(&|s| match s { Score::Regression(r) => Some(r.rmse), _ => None })),
            "rmae": stats(pick(&|s| match s { Score::Regression(r) => Some(r.rmae), _ => None })),
            "r2": stats(pick(&|s| match s { Score::Regression(r) => Some(r.r2), _ => None })),
        }),
    };
    let text = json!({"problem": problem_to_json(p), "repeats": finals.len(), "final": summary});
    let path = dir.join("summary.json");
    worker::cli::write_atomic(&path, format!("{text:#}\n").as_bytes())
        .map_err(|e| out_err(&path, format!("{e:#}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An LLE sample's verdict comes from its journal record: blocks from the averaging time
    /// over the problem's block length, then the 95 % interval against the margin.
    #[test]
    fn sample_verdicts_follow_the_record() {
        let p = crate::problem::preset("P1").unwrap();
        let l = p.eval.lyapunov.unwrap();
        let block = l.t_average / l.blocks as f64;
        let sample = |y: f64, se: f64, blocks: f64| Sample {
            id: 0,
            batch: 0,
            x: vec![0.5],
            y,
            record: json!({"lle_uncertainty": se, "t_averaged": blocks * block}),
        };
        assert_eq!(sample_verdict(&p, &sample(0.05, 0.001, 5.0)).1, "chaotic");
        assert_eq!(sample_verdict(&p, &sample(-0.05, 0.001, 5.0)).1, "regular");
        // Within the margin ln(1000)/200 s = 0.035 of zero.
        assert_eq!(
            sample_verdict(&p, &sample(0.02, 0.0001, 5.0)).1,
            "undecided"
        );
        // The interval with 4 degrees of freedom is ±2.78 s.e.: 0.05 ± 0.0167 reaches 0.033.
        assert_eq!(sample_verdict(&p, &sample(0.05, 0.006, 5.0)).1, "undecided");
        let mut none = sample(0.05, 0.001, 5.0);
        none.record = json!({});
        assert_eq!(sample_verdict(&p, &none), (String::new(), ""));
    }
}
