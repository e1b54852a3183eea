//! The study's figures (PNG and SVG): convergence, samples, the surrogate against the
//! reference, the LLE curve of a 1-D study.

use super::{Score, StudyError, StudyOutcome};
use crate::problem::{sampler_name, PaperFigures, Problem, Qoi};
use crate::reference::ReferenceSet;
use crate::sampling::Sampler;
use dynamics::params::ParamName;
use std::path::Path;

/// Axis text of a parameter, with its unit.
pub fn axis_label(n: ParamName) -> String {
    match n {
        ParamName::K1 => "K₁ [N/m³]".into(),
        ParamName::K2 => "K₂ [N/m]".into(),
        ParamName::Omega => "Ω [rad/s]".into(),
        ParamName::MuK => "μk [-]".into(),
        ParamName::MuS => "μs [-]".into(),
        ParamName::M => "M [kg]".into(),
        ParamName::V0 => "V0 [m/s]".into(),
        ParamName::D => "D [N·s/m]".into(),
        ParamName::Vs => "Vs [m/s]".into(),
        ParamName::U0 => "U0 [N]".into(),
        ParamName::N0 => "N0 [N]".into(),
        ParamName::Sigma0 => "σ0 [N/m]".into(),
        ParamName::Sigma1 => "σ1 [N·s/m]".into(),
        ParamName::Sigma2 => "σ2 [N·s/m]".into(),
        other => other.as_str().into(),
    }
}

/// The paper's figures as plots in the study directory (PNG and SVG).
pub(super) fn write_plots(
    p: &Problem,
    dir: &Path,
    out: &StudyOutcome,
    reference: Option<&ReferenceSet>,
    sampler: &dyn Sampler,
) -> Result<(), StudyError> {
    if !out.convergence.is_empty() {
        convergence_figure(p, dir, out)?;
    }
    let model = sampler.surrogate();
    match p.dim() {
        1 => curve_figure(p, dir, out, reference, model),
        2 => map_figures(p, dir, out, reference, model),
        _ => Ok(()),
    }
}

/// The quantity's axis label.
fn quantity_label(p: &Problem) -> String {
    match p.qoi {
        Qoi::Lle => "LLE [1/s]".into(),
        Qoi::StickingTime => "sticking time [s]".into(),
        Qoi::Model => p.output_name().to_owned(),
    }
}

/// The axis label of varying parameter `j`: with its unit for the oscillator's, the
/// model's own name for a model's.
fn parameter_label(p: &Problem, j: usize) -> String {
    match &p.model {
        Some(m) => m.file.vary[j].0.clone(),
        None => axis_label(p.vary[j].0),
    }
}

/// The class rule as text: `LLE ≥ 0`, or `f ≥ 40` for a model's output.
fn class_rule(p: &Problem) -> String {
    match &p.model {
        Some(m) => format!("{} ≥ {}", m.output, p.threshold()),
        None => "LLE ≥ 0".into(),
    }
}

/// `convergence.png`: two measures of the quantity against the sample count, with the
/// paper's values.
fn convergence_figure(p: &Problem, dir: &Path, out: &StudyOutcome) -> Result<(), StudyError> {
    use crate::plot::{Convergence, Figure, Labels, ReferenceLine, Series};
    let ns: Vec<usize> = out.convergence.iter().map(|c| c.0).collect();
    // Two measures per quantity, each with the paper's value if it has one.
    type Measure = (String, fn(&Score) -> f64);
    let rule = class_rule(p);
    let (measures, paper, ylabel, unit, log_y): ([Measure; 2], Option<[f64; 2]>, _, _, _) =
        match p.classifies() {
            true => (
                [
                    (format!("a_p({rule})"), |s| match s {
                        Score::Class(c) => c.positive.map_or(f64::NAN, |v| 100.0 * v),
                        Score::Regression(_) => f64::NAN,
                    }),
                    (format!("a_p({})", rule.replace('≥', "<")), |s| match s {
                        Score::Class(c) => c.negative.map_or(f64::NAN, |v| 100.0 * v),
                        Score::Regression(_) => f64::NAN,
                    }),
                ],
                match p.paper {
                    Some(PaperFigures::Classification { positive, negative }) => {
                        Some([positive, negative])
                    }
                    _ => None,
                },
                "accuracy on the reference set [%]",
                "%",
                false,
            ),
            false => (
                [
                    ("MAE".into(), |s| match s {
                        Score::Regression(r) => r.mae,
                        Score::Class(_) => f64::NAN,
                    }),
                    ("RMSE".into(), |s| match s {
                        Score::Regression(r) => r.rmse,
                        Score::Class(_) => f64::NAN,
                    }),
                ],
                match p.paper {
                    Some(PaperFigures::Regression { mae, rmse, .. }) => Some([mae, rmse]),
                    _ => None,
                },
                if p.model.is_some() {
                    "error on the reference set"
                } else {
                    "error on the reference set [s]"
                },
                if p.model.is_some() { "" } else { "s" },
                true,
            ),
        };
    let series = measures
        .iter()
        .map(|(name, f)| {
            let values: Vec<f64> = out.convergence.iter().map(|c| f(&c.1)).collect();
            Series::single(name, &ns, &values)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let refs: Vec<ReferenceLine> = paper
        .map(|v| {
            measures
                .iter()
                .zip(v)
                .enumerate()
                .map(|(i, ((name, _), y))| ReferenceLine {
                    label: format!("paper {name} = {y:.2} {unit}"),
                    y,
                    series: Some(i),
                })
                .collect()
        })
        .unwrap_or_default();
    Convergence {
        labels: Labels::new(
            format!("{}: convergence ({})", p.name, sampler_name(p.sampler)),
            "samples",
            ylabel,
        ),
        series,
        references: refs,
        y_range: None,
        log_y,
    }
    .save(&dir.join("convergence"))?;
    Ok(())
}

/// `lle-curve.png` of a 1-D study: the reference, the metamodel with ±2 s.d. and the
/// samples.
fn curve_figure(
    p: &Problem,
    dir: &Path,
    out: &StudyOutcome,
    reference: Option<&ReferenceSet>,
    model: &crate::sampling::Surrogate,
) -> Result<(), StudyError> {
    use crate::plot::{Figure, Labels, LleCurve, Prediction};
    let qname = quantity_label(p);
    let n_init = p.initial.min(out.samples.len());
    let samples: Vec<[f64; 2]> = out.samples.iter().map(|s| [s.x[0], s.y]).collect();
    let refpts: Vec<[f64; 2]> = reference
        .map(|r| r.x.iter().zip(&r.y).map(|(x, y)| [x[0], *y]).collect())
        .unwrap_or_default();
    let (lo, hi) = (p.lower()[0], p.upper()[0]);
    let grid: Vec<Vec<f64>> = (0..=400)
        .map(|i| vec![lo + (hi - lo) * i as f64 / 400.0])
        .collect();
    // The surrogate learns `y − level`: shown on the quantity's own scale.
    let level = p.threshold();
    let pred: Vec<Prediction> = match model.predict_many(&grid) {
        Ok((m, v)) => grid
            .iter()
            .zip(m.iter().zip(&v))
            .map(|(x, (m, v))| Prediction {
                x: x[0],
                mean: *m + level,
                sd: v.max(0.0).sqrt(),
            })
            .collect(),
        Err(_) => Vec::new(),
    };
    LleCurve {
        labels: Labels::new(
            format!("{}: {} with the metamodel", p.name, qname),
            parameter_label(p, 0),
            &qname,
        ),
        reference: &refpts,
        metamodel: &pred,
        samples: &samples,
        n_initial: n_init,
    }
    .save(&dir.join("lle-curve"))?;
    Ok(())
}

/// The maps of a 2-D study: samples by order, the reference and the metamodel (surfaces or
/// classifications).
fn map_figures(
    p: &Problem,
    dir: &Path,
    out: &StudyOutcome,
    reference: Option<&ReferenceSet>,
    model: &crate::sampling::Surrogate,
) -> Result<(), StudyError> {
    use crate::plot::{
        Background, ClassificationMap, Figure, Labels, ResponseSurface, SampleOrder,
    };
    let qname = quantity_label(p);
    let n_init = p.initial.min(out.samples.len());
    let (lower, upper) = (p.lower(), p.upper());
    let dom = ((lower[0], upper[0]), (lower[1], upper[1]));
    let (xl, yl) = (parameter_label(p, 0), parameter_label(p, 1));
    let samples: Vec<[f64; 2]> = out.samples.iter().map(|s| [s.x[0], s.x[1]]).collect();
    let rule = class_rule(p);
    let names = match &p.model {
        Some(_) => [rule.clone(), rule.replace('≥', "<")],
        None => crate::plot::LLE_CLASSES.map(String::from),
    };
    let classes = [names[0].as_str(), names[1].as_str()];
    // The samples by insertion order over `bg` (the reference, if any).
    let samples_plot = |bg: Background<'_>| {
        SampleOrder::new(
            Labels::new(format!("{}: samples by insertion order", p.name), &xl, &yl),
            &samples,
            n_init,
            bg,
        )
        .with_classes(classes)
        .with_domain(dom)
        .save(&dir.join("samples"))
    };
    if let Some(r) = reference {
        let pts: Vec<[f64; 2]> = r.x.iter().map(|x| [x[0], x[1]]).collect();
        let pts3: Vec<[f64; 3]> =
            r.x.iter()
                .zip(&r.y)
                .map(|(x, y)| [x[0], x[1], *y])
                .collect();
        ResponseSurface::new(
            Labels::new(format!("{}: reference {}", p.name, qname), &xl, &yl),
            &qname,
            &pts3,
        )
        .with_domain(dom)
        .save(&dir.join("reference-surface"))?;
        let predicted = model.predict_many(&r.x).map(|(m, _)| m).ok();
        if p.classifies() {
            // Classes by sign, of the values less the level (the surrogate's scale).
            let level = p.threshold();
            let values: Vec<f64> = r.y.iter().map(|y| y - level).collect();
            {
                ClassificationMap::new(
                    Labels::new(
                        format!(
                            "{}: reference classification (red: {})",
                            p.name,
                            class_rule(p)
                        ),
                        &xl,
                        &yl,
                    ),
                    &pts,
                    &values,
                )
                .with_classes(classes)
                .with_domain(dom)
                .save(&dir.join("reference-classification"))?;
                samples_plot(Background::Classification {
                    points: &pts,
                    values: &values,
                })?;
                if let Some(pr) = &predicted {
                    ClassificationMap::metamodel(
                        Labels::new(
                            format!("{}: metamodel classification (dots: misclassified)", p.name),
                            &xl,
                            &yl,
                        ),
                        &pts,
                        pr,
                        &values,
                    )
                    .with_classes(classes)
                    .with_samples(&samples)
                    .with_domain(dom)
                    .save(&dir.join("metamodel-classification"))?;
                }
            }
        } else {
            {
                samples_plot(Background::Surface { points: &pts3 })?;
                if let Some(pr) = &predicted {
                    let m3: Vec<[f64; 3]> =
                        r.x.iter().zip(pr).map(|(x, y)| [x[0], x[1], *y]).collect();
                    ResponseSurface::new(
                        Labels::new(format!("{}: metamodel {}", p.name, qname), &xl, &yl),
                        &qname,
                        &m3,
                    )
                    .with_samples(&samples)
                    .with_domain(dom)
                    .save(&dir.join("metamodel-surface"))?;
                }
            }
        }
    } else {
        samples_plot(Background::None)?;
    }
    Ok(())
}
