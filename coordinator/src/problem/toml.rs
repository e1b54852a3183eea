//! Problem files (TOML): a preset to start from or a custom problem, with `[vary]`,
//! `[fixed]`, `[study]`, `[evaluation]` and `[search]` tables. Unknown keys are errors; the
//! names of choices are those of `names`.

use super::names::{
    parse_crowding, parse_fit_objective, parse_kernel, parse_mode, parse_nugget, parse_qoi,
    parse_sampler,
};
use super::{default_eval, preset, setting, Problem, ProblemError};
use dynamics::lyapunov::{LyapunovSettings, OverrideError};
use dynamics::params::ParamName;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Exactly two numbers, `[lower, upper]`. serde's fixed-size arrays let the TOML reader drop
/// any numbers past the second (`[0.5, 0.7, 1.0]` became `[0.5, 0.7]`); this refuses them.
#[derive(Debug, Clone, Copy)]
struct Pair([f64; 2]);

impl<'de> Deserialize<'de> for Pair {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        match v[..] {
            [a, b] => Ok(Pair([a, b])),
            _ => Err(serde::de::Error::invalid_length(
                v.len(),
                &"exactly two numbers, [lower, upper]",
            )),
        }
    }
}

/// A problem file as written (TOML). Unknown keys are errors.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProblem {
    preset: Option<String>,
    name: Option<String>,
    qoi: Option<String>,
    vary: Option<BTreeMap<String, Pair>>,
    fixed: Option<BTreeMap<String, f64>>,
    study: Option<RawStudy>,
    search: Option<RawSearch>,
    evaluation: Option<RawEvaluation>,
    /// A model of the file's own (read by `worker::model::file`).
    model: Option<toml::Value>,
    learn: Option<RawLearn>,
}

/// What a model's problem learns.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLearn {
    output: Option<String>,
    classify_at: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSearch {
    candidates_per_dim: Option<usize>,
    local_starts: Option<usize>,
    local_evaluations: Option<usize>,
    vertex_seeds: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStudy {
    sampler: Option<String>,
    budget: Option<usize>,
    initial: Option<usize>,
    seed: Option<u64>,
    batch: Option<usize>,
    workers: Option<usize>,
    mode: Option<String>,
    reference_size: Option<usize>,
    crowding: Option<String>,
    nugget: Option<String>,
    fit_objective: Option<String>,
    kernel: Option<String>,
    length_scale_floor: Option<f64>,
    stop_at: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEvaluation {
    rtol: Option<f64>,
    atol: Option<f64>,
    window: Option<Pair>,
    threshold: Option<f64>,
    lle_method: Option<String>,
    delta: Option<f64>,
    map_step: Option<f64>,
    t_transient: Option<f64>,
    t_average: Option<f64>,
    blocks: Option<usize>,
}

/// Reads a problem from TOML text (an oscillator problem: a `[model]` table needs the
/// file's path, [`from_file`]).
pub fn from_toml(text: &str) -> Result<Problem, ProblemError> {
    parse(text, None)
}

/// Reads the problem file `path`: an oscillator problem, or one over the model of its
/// `[model]` table (README, "Your own simulator").
pub fn from_file(path: &Path) -> Result<Problem, ProblemError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| setting("file", format!("{}: {e}", path.display())))?;
    parse(&text, Some(path))
}

fn parse(text: &str, path: Option<&Path>) -> Result<Problem, ProblemError> {
    let raw: RawProblem = toml::from_str(text)?;
    if raw.model.is_some() {
        let path = path.ok_or_else(|| {
            setting(
                "model",
                "a [model] problem is read from its file (it names files beside it)",
            )
        })?;
        return model_problem(raw, path);
    }
    if raw.learn.is_some() {
        return Err(setting(
            "learn",
            "[learn] is for a problem over a [model]; an oscillator problem learns its qoi",
        ));
    }
    let mut p = match &raw.preset {
        Some(name) => preset(name)?,
        None => {
            let qoi = match raw.qoi.as_deref() {
                Some(q) => parse_qoi(q)?,
                None => return Err(setting("qoi", "give qoi or preset")),
            };
            Problem::defaults(qoi)
        }
    };
    if let Some(n) = raw.name {
        p.name = n;
    }
    if let Some(q) = raw.qoi.as_deref() {
        let q = parse_qoi(q)?;
        if q != p.qoi {
            p.qoi = q;
            p.eval = default_eval(q);
            p.paper = None;
        }
    }
    if let Some(fixed) = &raw.fixed {
        let mut given: Vec<(ParamName, &str)> = Vec::new();
        for (k, v) in fixed {
            let n: ParamName = k.parse()?;
            if let Some((_, first)) = given.iter().find(|(m, _)| *m == n) {
                return Err(setting(
                    "fixed",
                    format!("{n} is given twice (as '{first}' and '{k}'); give it once"),
                ));
            }
            given.push((n, k));
            p.base.set(n, *v);
        }
    }
    if let Some(vary) = &raw.vary {
        p.vary = vary
            .iter()
            .map(|(k, Pair([lo, hi]))| Ok((k.parse::<ParamName>()?, *lo, *hi)))
            .collect::<Result<_, ProblemError>>()?;
        for (i, (n, _, _)) in p.vary.iter().enumerate() {
            if p.vary[..i].iter().any(|v| v.0 == *n) {
                return Err(setting(
                    "vary",
                    format!("{n} is listed twice (under two of its names)"),
                ));
            }
            let fixed_too = raw.fixed.as_ref().is_some_and(|f| {
                f.keys()
                    .any(|k| k.parse::<ParamName>().is_ok_and(|m| m == *n))
            });
            if fixed_too {
                return Err(setting(
                    "vary",
                    format!("{n} is in both [vary] and [fixed]; give it once"),
                ));
            }
        }
        p.paper = None;
        p.reference_size = 5000 * p.vary.len().min(3);
    }
    apply_study(&mut p, raw.study, raw.search)?;
    if let Some(e) = raw.evaluation {
        apply_evaluation(&mut p, e)?;
    }
    p.validate()?;
    Ok(p)
}

/// A problem over the model of the file's `[model]` table: its box and fixed values are the
/// file's (read by `worker::model::file`, as the workers read them), `[learn]` names the
/// output and the classification level.
fn model_problem(raw: RawProblem, path: &Path) -> Result<Problem, ProblemError> {
    for (given, key) in [
        (raw.preset.is_some(), "preset"),
        (raw.qoi.is_some(), "qoi"),
        (raw.evaluation.is_some(), "[evaluation]"),
    ] {
        if given {
            return Err(setting(
                "model",
                format!("{key} is for the oscillator; a [model] problem has none"),
            ));
        }
    }
    let file = worker::model::file::ModelFile::read(path)
        .map_err(|e| setting("model", e.detail))?
        .ok_or_else(|| setting("model", "no [model] table"))?;
    let learn = raw.learn.unwrap_or(RawLearn {
        output: None,
        classify_at: None,
    });
    let output = match (learn.output, &file.spec.outputs[..]) {
        (Some(o), _) => o,
        (None, [only]) => only.clone(),
        (None, all) => {
            return Err(setting(
                "learn.output",
                format!(
                    "the model has {} outputs ({}): name the one to learn",
                    all.len(),
                    all.join(", ")
                ),
            ))
        }
    };
    let absolute = std::fs::canonicalize(path)
        .map_err(|e| setting("file", format!("{}: {e}", path.display())))?;
    let mut p = Problem::of_model(absolute, file, output, learn.classify_at);
    if let Some(n) = raw.name {
        p.name = n;
    }
    apply_study(&mut p, raw.study, raw.search)?;
    p.validate()?;
    Ok(p)
}

/// The `[study]` and `[search]` tables, whatever the model.
fn apply_study(
    p: &mut Problem,
    study: Option<RawStudy>,
    search: Option<RawSearch>,
) -> Result<(), ProblemError> {
    if let Some(s) = study {
        if let Some(v) = s.sampler {
            p.sampler = parse_sampler(&v)?;
        }
        if let Some(v) = s.budget {
            p.budget = v;
        }
        if let Some(v) = s.initial {
            p.initial = v;
        }
        if let Some(v) = s.seed {
            p.seed = v;
        }
        if let Some(v) = s.batch {
            p.batch = v;
        }
        if s.workers.is_some() {
            p.workers = s.workers;
        }
        if let Some(v) = s.mode {
            p.mode = parse_mode(&v)?;
        }
        if let Some(v) = s.reference_size {
            p.reference_size = v;
        }
        if let Some(v) = s.crowding {
            p.crowding = parse_crowding(&v)?;
        }
        if let Some(v) = s.nugget {
            p.nugget = parse_nugget(&v)?;
        }
        if let Some(v) = s.fit_objective {
            p.fit_objective = parse_fit_objective(&v)?;
        }
        if let Some(v) = s.kernel {
            p.kernel = parse_kernel(&v)?;
        }
        if s.length_scale_floor.is_some() {
            p.length_scale_floor = s.length_scale_floor;
        }
        if s.stop_at.is_some() {
            p.stop_at = s.stop_at;
        }
    }
    if let Some(s) = search {
        let t = &mut p.search;
        t.candidates_per_dim = s.candidates_per_dim.unwrap_or(t.candidates_per_dim);
        t.local_starts = s.local_starts.unwrap_or(t.local_starts);
        t.local_evaluations = s.local_evaluations.unwrap_or(t.local_evaluations);
        t.vertex_seeds = s.vertex_seeds.unwrap_or(t.vertex_seeds);
    }
    Ok(())
}

/// The `[evaluation]` table of an oscillator problem.
fn apply_evaluation(p: &mut Problem, e: RawEvaluation) -> Result<(), ProblemError> {
    {
        let ev = &mut p.eval;
        if let Some(v) = e.rtol {
            ev.solver.rtol = v;
        }
        if let Some(v) = e.atol {
            ev.solver.atol = v;
        }
        if let Some(Pair([a, b])) = e.window {
            ev.sticking.t_start = a;
            ev.sticking.t_end = b;
        }
        if let Some(v) = e.threshold {
            ev.sticking.v_threshold = v;
        }
        let lyap = [e.delta, e.map_step, e.t_transient, e.t_average]
            .iter()
            .any(Option::is_some)
            || e.blocks.is_some()
            || e.lle_method.is_some();
        if lyap {
            let Some(l) = ev.lyapunov.as_mut() else {
                return Err(setting(
                    "evaluation",
                    "Lyapunov settings given for a sticking-time study",
                ));
            };
            let switch_to = match e.lle_method.as_deref() {
                Some(m) => Some(LyapunovSettings::for_method(m).ok_or_else(|| {
                    setting(
                        "evaluation.lle_method",
                        format!("'{m}' is not paper, perturbation or tangent"),
                    )
                })?),
                None => None,
            };
            *l = l
                .overridden(switch_to, e.delta, e.map_step)
                .map_err(|err| match err {
                    OverrideError::MapStepNeedsPaper => setting(
                        "evaluation.map_step",
                        "applies to lle_method = \"paper\" only",
                    ),
                    OverrideError::NotForTangent => setting(
                        "evaluation",
                        "delta and map_step do not apply to the tangent method",
                    ),
                })?;
            if let Some(v) = e.t_transient {
                l.t_transient = v;
            }
            if let Some(v) = e.t_average {
                l.t_average = v;
            }
            if let Some(v) = e.blocks {
                l.blocks = v;
            }
        }
    }
    Ok(())
}
