//! The problem as the journal, `metrics.json` and `summary.json` record it: one serde
//! record, with the names of the enums' serde derives and the defaults for records written
//! by older versions in one place. (The wire format of the evaluation settings is the
//! protocol's.)

use super::{Crowding, KrigingNugget, Mode, PaperFigures, Problem, Qoi};
use crate::kriging::{FitObjective, Kernel};
use crate::sampling::{SamplerKind, SearchSettings};
use dynamics::params::{ParamName, RawParams};
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use worker::wire::{settings_from_wire, settings_to_wire};

/// A problem as recorded. Keys come out sorted (serde_json's map), as the journal has
/// always had them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProblemRecord {
    /// Name.
    pub name: String,
    /// Quantity of interest.
    pub qoi: Qoi,
    /// `[name, lower, upper]` of each varying parameter.
    pub vary: Vec<(String, f64, f64)>,
    /// The other parameters that are set.
    pub base: BTreeMap<String, f64>,
    /// Evaluation settings in their wire form.
    pub eval: protocol::messages::EvalSettings,
    /// Sampler.
    pub sampler: SamplerKind,
    /// Total evaluations.
    pub budget: usize,
    /// Initial design size.
    pub initial: usize,
    /// Seed.
    pub seed: u64,
    /// Points per synchronous batch.
    pub batch: usize,
    /// Local workers.
    pub workers: Option<usize>,
    /// Batch mode.
    pub mode: Mode,
    /// Reference-set size.
    pub reference_size: usize,
    /// MiVor's crowding rule (records before its choice: the literal rule).
    #[serde(default = "literal_crowding")]
    pub crowding: Crowding,
    /// Kriging nugget (records before issue 13: the rule).
    #[serde(default)]
    pub nugget: KrigingNugget,
    /// Fit objective (records before issue 13: the likelihood).
    #[serde(default)]
    pub fit_objective: FitObjective,
    /// Kernel (records before the kernel choice: the product Matérn 3/2).
    #[serde(default = "product_kernel")]
    pub kernel: Kernel,
    /// The kriging length-scale floor factor the study used (records before issue 27's
    /// floor: 0, the paper's bounds; not written when 0, so that such records stay as
    /// they were).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub length_scale_floor: f64,
    /// Misclassified-share stop.
    #[serde(default)]
    pub stop_at: Option<f64>,
    /// EIGF/MEPE search (records before it: the defaults).
    #[serde(default)]
    pub search: SearchSettings,
    /// The paper's figures.
    #[serde(default)]
    pub paper: Option<PaperRecord>,
    /// A model of the problem's file (absent: the oscillator, as before models).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<ModelRecord>,
}

/// A model problem as recorded: where its file is, the identity it had, what it learns.
/// (Its box and fixed values are the record's `vary` and `base`.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelRecord {
    /// The problem file, absolute.
    pub path: String,
    /// The model's name.
    pub name: String,
    /// Its fingerprint (16 hex digits).
    pub fingerprint: String,
    /// The learned output.
    pub output: String,
    /// The classification level, if it classifies.
    #[serde(default)]
    pub classify_at: Option<f64>,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// The problem's setting for a recorded floor: `None` (the default) where the default of
/// the sampler and dimension gives the same value, so that a record reads back as a problem
/// that uses the same floor (and as the problem itself unless the floor was set to its
/// default explicitly).
fn floor_setting(sampler: SamplerKind, dim: usize, floor: f64) -> Option<f64> {
    (floor != super::default_length_scale_floor(sampler, dim)).then_some(floor)
}

fn literal_crowding() -> Crowding {
    Crowding::Spec
}

fn product_kernel() -> Kernel {
    Kernel::Matern32
}

/// The paper's figures as recorded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PaperRecord {
    /// Classification, in percent.
    Classification {
        /// `a_p(≥ 0)`.
        ap_positive: f64,
        /// `a_p(< 0)`.
        ap_negative: f64,
    },
    /// Regression.
    Regression {
        /// MAE.
        mae: f64,
        /// RMAE.
        rmae: f64,
        /// RMSE.
        rmse: f64,
        /// R².
        r2: f64,
    },
}

impl From<&Problem> for ProblemRecord {
    fn from(p: &Problem) -> Self {
        let (vary, base) = match &p.model {
            Some(m) => (m.file.vary.clone(), m.file.fixed.iter().cloned().collect()),
            None => (
                p.vary
                    .iter()
                    .map(|(n, lo, hi)| (n.as_str().to_owned(), *lo, *hi))
                    .collect(),
                ParamName::ALL
                    .iter()
                    .filter_map(|&n| p.base.get(n).map(|v| (n.as_str().to_owned(), v)))
                    .collect(),
            ),
        };
        Self {
            name: p.name.clone(),
            qoi: p.qoi,
            vary,
            base,
            eval: settings_to_wire(&p.eval),
            sampler: p.sampler,
            budget: p.budget,
            initial: p.initial,
            seed: p.seed,
            batch: p.batch,
            workers: p.workers,
            mode: p.mode,
            reference_size: p.reference_size,
            crowding: p.crowding,
            nugget: p.nugget,
            fit_objective: p.fit_objective,
            length_scale_floor: p.length_scale_floor(),
            kernel: p.kernel,
            stop_at: p.stop_at,
            search: p.search,
            paper: p.paper.map(|f| match f {
                PaperFigures::Classification { positive, negative } => {
                    PaperRecord::Classification {
                        ap_positive: positive,
                        ap_negative: negative,
                    }
                }
                PaperFigures::Regression {
                    mae,
                    rmae,
                    rmse,
                    r2,
                } => PaperRecord::Regression {
                    mae,
                    rmae,
                    rmse,
                    r2,
                },
            }),
            model: p.model.as_ref().map(|m| ModelRecord {
                path: m.path.display().to_string(),
                name: m.file.id.name.clone(),
                fingerprint: format!("{:016x}", m.file.id.fingerprint),
                output: m.output.clone(),
                classify_at: m.classify_at,
            }),
        }
    }
}

impl ModelRecord {
    /// The model problem back: its file read again, and refused if the model, its box or
    /// its fixed values are no longer those the study was run with.
    fn into_model(
        self,
        vary: &[(String, f64, f64)],
        fixed: &BTreeMap<String, f64>,
    ) -> Result<super::ModelProblem, String> {
        let path = std::path::PathBuf::from(&self.path);
        let file = worker::model::file::ModelFile::read(&path)
            .map_err(|e| format!("the study's model: {e}"))?
            .ok_or_else(|| format!("the study's model: {} has no [model] table", self.path))?;
        let now = format!("{:016x}", file.id.fingerprint);
        if file.id.name != self.name || now != self.fingerprint {
            return Err(format!(
                "the model of {} is no longer the one this study ran ({} {}, now {} {}): a \
                 changed program or declaration is another model; start a new study, or \
                 restore the model",
                self.path, self.name, self.fingerprint, file.id.name, now
            ));
        }
        let fixed_now: BTreeMap<String, f64> = file.fixed.iter().cloned().collect();
        if file.vary != vary || &fixed_now != fixed {
            return Err(format!(
                "{}: its [vary] or [fixed] table differs from the study's (box {:?}, fixed \
                 {:?}): a study continues over the box it started with",
                self.path, vary, fixed
            ));
        }
        Ok(super::ModelProblem {
            path,
            file,
            output: self.output,
            classify_at: self.classify_at,
        })
    }
}

impl ProblemRecord {
    /// The problem, checked.
    pub fn into_problem(self) -> Result<Problem, String> {
        if let Some(m) = self.model.clone() {
            return self.into_model_problem(m);
        }
        let vary = self
            .vary
            .iter()
            .map(|(n, lo, hi)| {
                n.parse::<ParamName>()
                    .map(|n| (n, *lo, *hi))
                    .map_err(|e| e.to_string())
            })
            .collect::<Result<Vec<_>, String>>()?;
        let mut base = RawParams::default();
        for (k, x) in &self.base {
            base.set(k.parse().map_err(|e| format!("{e}"))?, *x);
        }
        let p = Problem {
            name: self.name,
            qoi: self.qoi,
            vary,
            base,
            eval: settings_from_wire(&self.eval).map_err(|e| e.to_string())?,
            sampler: self.sampler,
            budget: self.budget,
            initial: self.initial,
            seed: self.seed,
            batch: self.batch,
            workers: self.workers,
            mode: self.mode,
            reference_size: self.reference_size,
            paper: self.paper.map(|r| match r {
                PaperRecord::Classification {
                    ap_positive,
                    ap_negative,
                } => PaperFigures::Classification {
                    positive: ap_positive,
                    negative: ap_negative,
                },
                PaperRecord::Regression {
                    mae,
                    rmae,
                    rmse,
                    r2,
                } => PaperFigures::Regression {
                    mae,
                    rmae,
                    rmse,
                    r2,
                },
            }),
            crowding: self.crowding,
            nugget: self.nugget,
            fit_objective: self.fit_objective,
            kernel: self.kernel,
            length_scale_floor: floor_setting(
                self.sampler,
                self.vary.len(),
                self.length_scale_floor,
            ),
            search: self.search,
            stop_at: self.stop_at,
            model: None,
        };
        p.validate().map_err(|e| e.to_string())?;
        Ok(p)
    }

    fn into_model_problem(self, m: ModelRecord) -> Result<Problem, String> {
        let m = m.into_model(&self.vary, &self.base)?;
        let mut p = Problem::of_model(m.path.clone(), m.file.clone(), m.output, m.classify_at);
        p.name = self.name;
        p.sampler = self.sampler;
        p.budget = self.budget;
        p.initial = self.initial;
        p.seed = self.seed;
        p.batch = self.batch;
        p.workers = self.workers;
        p.mode = self.mode;
        p.reference_size = self.reference_size;
        p.crowding = self.crowding;
        p.nugget = self.nugget;
        p.fit_objective = self.fit_objective;
        p.kernel = self.kernel;
        p.length_scale_floor =
            floor_setting(self.sampler, self.vary.len(), self.length_scale_floor);
        p.search = self.search;
        p.stop_at = self.stop_at;
        p.validate().map_err(|e| e.to_string())?;
        Ok(p)
    }
}

/// The journal record of a problem.
pub fn problem_to_json(p: &Problem) -> Value {
    serde_json::to_value(ProblemRecord::from(p)).unwrap_or(Value::Null)
}

/// Journals written before protocol version 2 record the Lyapunov estimator as an optional
/// perturbation size (`"delta": 1e-6`, or `null` for the tangent method); map it to the
/// `method` of today's settings so that those studies still resume.
fn upgrade_eval_json(eval: &Value) -> Value {
    let mut e = eval.clone();
    if let Some(l) = e.get_mut("lyapunov").and_then(Value::as_object_mut) {
        if !l.contains_key("method") {
            if let Some(d) = l.remove("delta") {
                let method = match d.as_f64() {
                    Some(delta) => json!({"Perturbation": {"delta": delta}}),
                    None => json!("Tangent"),
                };
                l.insert("method".into(), method);
            }
        }
    }
    e
}

/// The keys of the problem records of `a` and `b` that differ, sorted (empty: the same
/// study settings).
pub fn differing_settings(a: &Problem, b: &Problem) -> Vec<String> {
    let (a, b) = (problem_to_json(a), problem_to_json(b));
    match (a.as_object(), b.as_object()) {
        (Some(a), Some(b)) => a
            .keys()
            .chain(b.keys())
            .filter(|k| a.get(*k) != b.get(*k))
            .cloned()
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect(),
        _ if a == b => Vec::new(),
        _ => vec!["problem".into()],
    }
}

/// The problem back from its journal record.
pub fn problem_from_json(v: &Value) -> Result<Problem, String> {
    let mut v = v.clone();
    if let Some(e) = v.get("eval") {
        v["eval"] = upgrade_eval_json(e);
    }
    let r: ProblemRecord = serde_path_to_error::deserialize(v)
        .map_err(|e| format!("problem record, {}: {}", e.path(), e.inner()))?;
    r.into_problem()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The problem record of a journal written before this record type (a P1 study) reads
    /// back (as that time's P1 preset) and is written again byte for byte; so are every
    /// preset's.
    #[test]
    fn records_are_byte_identical_to_the_previous_format() {
        let fixture = include_str!("../../tests/fixtures/journal-p1-format1.jsonl");
        let start: Value = serde_json::from_str(fixture.lines().next().unwrap()).unwrap();
        let p = problem_from_json(&start["problem"]).unwrap();
        // The preset of that time: issue 27 made `mivor-guided-u`, then `mivor-guided-uv`,
        // the default sampler.
        let mut then = crate::problem::preset("P1").unwrap();
        then.sampler = crate::sampling::SamplerKind::GuidedMiVor;
        // (Its length-scale bounds are the paper's, as the floor's default has them in one
        // input; a record without the floor in two inputs: the test below.)
        assert_eq!(p, then);
        assert_eq!(
            serde_json::to_string(&problem_to_json(&p)).unwrap(),
            serde_json::to_string(&start["problem"]).unwrap()
        );
        for name in ["P0", "P1", "P2", "P3", "P4", "P5"] {
            let p = crate::problem::preset(name).unwrap();
            assert_eq!(
                problem_from_json(&problem_to_json(&p)).unwrap(),
                p,
                "{name}"
            );
        }
    }

    /// The settings two problems differ in are named by their record keys.
    #[test]
    fn differing_settings_name_the_record_keys() {
        let p2 = crate::problem::preset("P2").unwrap();
        assert!(differing_settings(&p2, &p2.clone()).is_empty());
        let mut other = p2.clone();
        other.length_scale_floor = Some(0.0);
        other.seed = 7;
        assert_eq!(
            differing_settings(&p2, &other),
            ["length_scale_floor", "seed"]
        );
    }

    /// Records of older versions lack the later keys and get the defaults of their time.
    #[test]
    fn missing_keys_get_the_defaults_of_their_time() {
        // Non-default values first, so that each default below is read, not kept.
        let mut p2 = crate::problem::preset("P2").unwrap();
        p2.nugget = KrigingNugget::Estimated;
        p2.fit_objective = FitObjective::LeaveOneOut;
        p2.stop_at = Some(0.01);
        p2.search.candidates_per_dim = 50;
        let mut v = problem_to_json(&p2);
        for k in [
            "crowding",
            "nugget",
            "fit_objective",
            "kernel",
            "length_scale_floor",
            "stop_at",
            "search",
        ] {
            assert!(v.as_object_mut().unwrap().remove(k).is_some(), "{k}");
        }
        let p = problem_from_json(&v).unwrap();
        assert_eq!(p.crowding, Crowding::Spec);
        assert_eq!(p.kernel, Kernel::Matern32);
        assert_eq!(p.nugget, KrigingNugget::Rule);
        assert_eq!(p.fit_objective, FitObjective::Likelihood);
        assert_eq!(p.stop_at, None);
        assert_eq!(p.length_scale_floor(), 0.0);
        assert_eq!(p.search, SearchSettings::default());
        v["sampler"] = "magic".into();
        assert!(problem_from_json(&v).unwrap_err().contains("magic"));
    }
}
