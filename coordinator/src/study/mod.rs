//! The study loop: an initial TPLHD, then the sampler's proposals until the budget, the
//! evaluations farmed out to the workers, everything journaled so that a killed study
//! resumes without repeating an evaluation, and the surrogate scored against a reference
//! set at every sample count.

mod async_loop;
mod figures;
mod outputs;
mod replay;
mod runner;
mod sync_loop;

use crate::dispatch::{DispatchConfig, DispatchError, Dispatcher};
use crate::journal::{Journal, JournalError};
use crate::metrics::{ClassAccuracy, RegressionErrors};
use crate::problem::{Crowding, Problem};
use crate::reference::ReferenceSet;
use crate::sampling::{Sampler, SamplerConfig, SamplerKind, SamplingError};
pub use figures::axis_label;
pub use outputs::write_summary;
use protocol::transport::Namespace;
pub use replay::result_record;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Study failures.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The sampler failed.
    #[error("sampler: {0}")]
    Sampling(#[from] SamplingError),
    /// Dispatch failed.
    #[error(transparent)]
    Dispatch(DispatchError),
    /// The journal failed.
    #[error(transparent)]
    Journal(#[from] JournalError),
    /// Writing an output failed.
    #[error("{path}: {detail}")]
    Output {
        /// The file.
        path: PathBuf,
        /// What failed.
        detail: String,
    },
    /// The journal cannot be resumed.
    #[error("cannot resume {path}: {detail}")]
    Resume {
        /// The journal.
        path: PathBuf,
        /// Why.
        detail: String,
    },
    /// Too many evaluations failed in this run.
    #[error(
        "{failed} evaluations failed in this run, more than the {allowed} a study of this \
         budget tolerates (10 % of the budget + 3; last: {last}); every completed evaluation is \
         journaled: remove the cause, then `coordinator resume` continues the study"
    )]
    TooManyFailures {
        /// Failures in this run.
        failed: usize,
        /// The allowance ([`failure_allowance`]).
        allowed: usize,
        /// Last reason.
        last: String,
    },
    /// A termination signal (SIGTERM, SIGINT, SIGHUP) stopped the study at a safe point.
    #[error(
        "stopped by {signal}: every completed evaluation is journaled; `coordinator resume` \
         continues the study"
    )]
    Terminated {
        /// The signal's name.
        signal: &'static str,
    },
    /// The journal is of a study with other settings than the one asked for.
    #[error("{path} holds a different study (other settings: {settings}); remove it or choose another --out")]
    OtherStudy {
        /// The study directory.
        path: PathBuf,
        /// The record keys that differ, quoted and comma-separated.
        settings: String,
    },
    /// No worker was alive for too long.
    #[error("no live worker for {0} s")]
    NoWorkers(u64),
    /// A plot could not be written.
    #[error("plot: {0}")]
    Plot(#[from] crate::plot::PlotError),
    /// Another process runs or resumes the same study.
    #[error(transparent)]
    Locked(#[from] crate::lock::LockError),
}

impl From<DispatchError> for StudyError {
    fn from(e: DispatchError) -> Self {
        match (e, protocol::signals::termination_requested()) {
            (DispatchError::Terminated, Some(sig)) => StudyError::Terminated {
                signal: protocol::signals::name(sig),
            },
            (e, _) => StudyError::Dispatch(e),
        }
    }
}

/// How many failed evaluations one run of a study of `budget` samples tolerates before it
/// gives up: 10 % of the budget plus 3.
pub fn failure_allowance(budget: usize) -> usize {
    budget / 10 + 3
}

/// [`StudyError::Terminated`] once a termination signal has arrived: the loops call it at
/// their safe points (between observations, around waits).
fn check_signals() -> Result<(), StudyError> {
    match protocol::signals::termination_requested() {
        Some(sig) => Err(StudyError::Terminated {
            signal: protocol::signals::name(sig),
        }),
        None => Ok(()),
    }
}

/// The exclusive lock on a study folder (`<dir>/lock`), held while a process writes it.
fn lock_study(dir: &Path) -> Result<crate::lock::OutputLock, StudyError> {
    Ok(crate::lock::OutputLock::acquire(dir, &dir.join("lock"))?)
}

/// Accuracy of the surrogate on the reference set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Score {
    /// Classification of `LLE ≥ 0`.
    Class(ClassAccuracy),
    /// Regression of the sticking time.
    Regression(RegressionErrors),
}

impl Score {
    fn to_json(self) -> Value {
        match self {
            Score::Class(c) => json!({
                "ap_positive": c.positive.map(|v| 100.0 * v),
                "ap_negative": c.negative.map(|v| 100.0 * v),
                "n_positive": c.n_positive,
                "n_negative": c.n_negative,
            }),
            Score::Regression(r) => {
                json!({"mae": r.mae, "rmse": r.rmse, "rmae": r.rmae, "r2": r.r2})
            }
        }
    }

    /// One-line summary for progress output.
    pub fn short(&self) -> String {
        match self {
            Score::Class(c) => format!(
                "a_p(>=0) {} a_p(<0) {}",
                c.positive
                    .map_or("-".into(), |v| format!("{:.2}%", 100.0 * v)),
                c.negative
                    .map_or("-".into(), |v| format!("{:.2}%", 100.0 * v))
            ),
            Score::Regression(r) => format!("MAE {:.3} RMSE {:.3} R2 {:.3}", r.mae, r.rmse, r.r2),
        }
    }
}

/// One observation of the study.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Evaluation id (proposal order).
    pub id: u64,
    /// Batch it was proposed in.
    pub batch: usize,
    /// Point (varying parameters).
    pub x: Vec<f64>,
    /// Quantity of interest.
    pub y: f64,
    /// The full result record.
    pub record: Value,
}

/// How a study reports progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Feedback {
    /// No progress bar.
    pub quiet: bool,
    /// JSON lines on standard output, one per observation.
    pub json: bool,
}

/// What a study needs besides its problem.
pub struct StudyRun {
    /// Study directory (journal and outputs).
    pub dir: PathBuf,
    /// Reference set for scoring, if any.
    pub reference: Option<ReferenceSet>,
    /// Worker processes.
    pub dispatch: DispatchConfig,
    /// Bus namespace.
    pub ns: Namespace,
    /// Progress output.
    pub feedback: Feedback,
    /// How long the study waits with no live worker before it gives up (`--worker-wait`).
    pub worker_wait: Duration,
}

/// What a study produced.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyOutcome {
    /// Observations in order.
    pub samples: Vec<Sample>,
    /// `(sample count, score)` after every observation (with a reference).
    pub convergence: Vec<(usize, Score)>,
    /// Classification: `(sample count, estimated misclassified share, both classes
    /// sampled)` after every observation once the surrogate is fitted (no reference needed).
    pub shares: Vec<(usize, f64, bool)>,
    /// The stopping rule ended the study before its budget.
    pub stopped_early: bool,
    /// Evaluations that failed.
    pub failed: usize,
    /// Evaluations done in this run (not taken from the journal).
    pub evaluated: usize,
}

impl StudyOutcome {
    /// Why the study ended with fewer samples than its budget (`None` when it reached it, or
    /// when the stopping rule ended it).
    pub fn shortfall(&self, budget: usize) -> Option<String> {
        let n = self.samples.len();
        (n < budget && !self.stopped_early).then(|| {
            format!(
                "{n} of its budget of {budget} samples: {} evaluations failed and the sampler \
                 had no further point to propose (a one-shot design cannot replace a failed \
                 point; an adaptive sampler needs two successful points of its initial design)",
                self.failed
            )
        })
    }

    /// The last score.
    pub fn final_score(&self) -> Option<Score> {
        self.convergence.last().map(|c| c.1)
    }
}

pub use crate::problem::{problem_from_json, problem_to_json, sampler_name};

/// The sampler configuration of a study: `kind` over the box with the study's budget,
/// initial design and seed, and MiVor's crowding rule.
pub fn sampler_config(
    kind: SamplerKind,
    lower: &[f64],
    upper: &[f64],
    budget: usize,
    initial: usize,
    seed: u64,
    crowding: Crowding,
) -> SamplerConfig {
    let mut c = SamplerConfig::new(kind, lower, upper, budget);
    c.initial = initial;
    c.seed = seed;
    if crowding == Crowding::Spec {
        c.mivor = c.mivor.literal_crowding();
    }
    c
}

fn build_sampler(p: &Problem) -> Result<Box<dyn Sampler>, SamplingError> {
    let mut c = sampler_config(
        p.sampler,
        &p.lower(),
        &p.upper(),
        p.budget,
        p.initial,
        p.seed,
        p.crowding,
    );
    c.search = p.search;
    c.kriging.nugget = p.nugget.setting();
    c.kriging.objective = p.fit_objective;
    c.kriging.kernel = p.kernel;
    c.kriging.length_scale_floor = p.length_scale_floor();
    c.validate()?.build()
}

/// The state of a study being run or resumed.
struct Runner<'a> {
    p: &'a Problem,
    run: &'a StudyRun,
    journal: Journal,
    sampler: Box<dyn Sampler>,
    dispatcher: Option<Dispatcher>,
    outcome: StudyOutcome,
    bar: Option<indicatif::ProgressBar>,
    next_id: u64,
    batch_no: usize,
    last_failure: String,
    /// Points whose evaluation failed, in observation order: passed to the sampler as
    /// pending at every proposal (the surrogate never sees them).
    failed_points: Vec<Vec<f64>>,
    /// Failures observed in this run (not replayed from the journal): the allowance of
    /// [`failure_allowance`] is per run, so `resume` continues a study that gave up.
    failed_now: usize,
    /// Ids whose result or failure this run journaled (the rest were replayed).
    fresh_ids: std::collections::HashSet<u64>,
    /// Fixed Monte Carlo points of the misclassified-share estimate.
    share_points: Vec<f64>,
    /// The evaluation settings in their wire form, sent with every task.
    wire_settings: protocol::messages::EvalSettings,
    /// The reference values less the classification level (regression: the values).
    reference_y: Vec<f64>,
}

/// Runs a new study of `p` in `run.dir` (which must not hold a journal yet).
pub fn run(p: &Problem, run: &StudyRun) -> Result<StudyOutcome, StudyError> {
    // A sampler that cannot be built (an impossible design) is refused before the study
    // folder exists.
    build_sampler(p)?;
    std::fs::create_dir_all(&run.dir).map_err(|e| out_err(&run.dir, e))?;
    let _lock = lock_study(&run.dir)?;
    let path = run.dir.join("journal.jsonl");
    let (mut journal, records) = Journal::open(&path)?;
    if !records.is_empty() {
        return Err(StudyError::Resume {
            path,
            detail: "a journal exists already: use `coordinator resume` or another --out".into(),
        });
    }
    // Absolute, so that `resume` from another directory finds the same reference set.
    let reference = run.reference.as_ref().map(|r| {
        std::fs::canonicalize(&r.path)
            .unwrap_or_else(|_| r.path.clone())
            .display()
            .to_string()
    });
    journal.append(&json!({
        "kind": "start", "format": JOURNAL_FORMAT, "problem": problem_to_json(p), "reference": reference,
    }))?;
    let mut r = Runner::new(p, run, journal)?;
    if let Err(e) = r.main_loop(&[]) {
        r.abort();
        return Err(e);
    }
    r.finish()
}

/// Resumes the study journaled in `dir`.
pub fn resume(dir: &Path, run: StudyRun) -> Result<(Problem, StudyOutcome), StudyError> {
    resume_checked(dir, run, None)
}

/// Resumes the study journaled in `dir` if it is a study of `expected`; otherwise refuses
/// with [`StudyError::OtherStudy`] before evaluating anything.
pub fn resume_as(
    dir: &Path,
    run: StudyRun,
    expected: &Problem,
) -> Result<StudyOutcome, StudyError> {
    Ok(resume_checked(dir, run, Some(expected))?.1)
}

fn resume_checked(
    dir: &Path,
    mut run: StudyRun,
    expected: Option<&Problem>,
) -> Result<(Problem, StudyOutcome), StudyError> {
    let path = dir.join("journal.jsonl");
    if !path.exists() {
        return Err(StudyError::Resume {
            path,
            detail: "no journal".into(),
        });
    }
    let _lock = lock_study(dir)?;
    let (journal, records) = Journal::open(&path)?;
    let bad = |detail: String| StudyError::Resume {
        path: path.clone(),
        detail,
    };
    let start = records
        .first()
        .filter(|r| r["kind"] == "start")
        .ok_or_else(|| bad("the journal does not begin with a start record".into()))?;
    check_journal_format(start).map_err(bad)?;
    let p = problem_from_json(&start["problem"]).map_err(bad)?;
    if let Some(e) = expected {
        let keys = crate::problem::differing_settings(&p, e);
        if !keys.is_empty() {
            let quoted: Vec<String> = keys.iter().map(|k| format!("`{k}`")).collect();
            return Err(StudyError::OtherStudy {
                path: dir.to_path_buf(),
                settings: quoted.join(", "),
            });
        }
    }
    run.dir = dir.to_path_buf();
    let mut r = Runner::new(&p, &run, journal)?;
    if let Err(e) = r.main_loop(&records[1..]) {
        r.abort();
        return Err(e);
    }
    let out = r.finish()?;
    Ok((p, out))
}

/// The journal format this build writes and reads.
pub const JOURNAL_FORMAT: u64 = 1;

/// Refuses a start record of another journal format (a journal written by a newer build,
/// or edited): its records might mean something else.
pub fn check_journal_format(start: &Value) -> Result<(), String> {
    match start.get("format") {
        Some(f) if f.as_u64() == Some(JOURNAL_FORMAT) => Ok(()),
        Some(f) => Err(format!(
            "journal format {f}, but this build reads format {JOURNAL_FORMAT} only (a journal \
             of another version, or edited)"
        )),
        None => Err("the start record has no journal format".into()),
    }
}

fn out_err(path: &Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Output {
        path: path.to_path_buf(),
        detail: e.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::SearchSettings;

    /// A study's kriging takes the problem's length-scale floor: on a rough response the
    /// P2 default's first fit stays above `0.5 · m^(−1/2)`, and with the floor set to 0 the
    /// same data fit below it (so the check can fail).
    #[test]
    fn the_study_kriging_takes_the_length_scale_floor() {
        let fit_of = |floor: Option<f64>| {
            let mut p = crate::problem::preset("P2").unwrap();
            p.length_scale_floor = floor;
            let mut s = build_sampler(&p).unwrap();
            let (lo, hi) = (p.lower(), p.upper());
            let design = s.propose(p.initial, &[]).unwrap();
            for x in &design {
                let u: Vec<f64> = (0..2).map(|k| (x[k] - lo[k]) / (hi[k] - lo[k])).collect();
                s.observe(x, (25.0 * u[0]).sin() + (20.0 * u[1]).cos())
                    .unwrap();
            }
            let m = s.surrogate().model().unwrap();
            (m.hyperparameters().length_scales().to_vec(), m.n_points())
        };
        let (floored, m) = fit_of(None);
        let bound = crate::kriging::CLASSIFICATION_LENGTH_SCALE_FLOOR * (m as f64).powf(-0.5);
        assert!(
            floored.iter().all(|&l| l >= bound * (1.0 - 1e-12)),
            "{floored:?}"
        );
        let (free, _) = fit_of(Some(0.0));
        assert!(free.iter().any(|&l| l < bound), "{free:?} vs {bound}");
    }

    /// A journal written before protocol version 2 carried `"delta"` where today's has
    /// `"method"`; it still resumes, with the estimator it was run with.
    #[test]
    fn journals_of_protocol_version_1_still_resume() {
        let mut p = crate::problem::preset("P2").unwrap();
        p.eval.lyapunov = Some(dynamics::lyapunov::LyapunovSettings::perturbation());
        let mut v = problem_to_json(&p);
        let l = v["eval"]["lyapunov"].as_object_mut().unwrap();
        assert!(l.remove("method").is_some());
        l.insert("delta".into(), json!(1e-6));
        assert_eq!(problem_from_json(&v).unwrap(), p);
        let l = v["eval"]["lyapunov"].as_object_mut().unwrap();
        l.insert("delta".into(), Value::Null);
        let e = problem_from_json(&v).unwrap_err();
        assert!(e.contains("analytic Jacobian"), "{e}");
    }

    /// Issue 23, item 7: a journal with `"format": 2` resumed.
    #[test]
    fn journals_of_another_format_are_refused() {
        assert!(check_journal_format(&json!({"kind": "start", "format": 1})).is_ok());
        let e = check_journal_format(&json!({"kind": "start", "format": 2})).unwrap_err();
        assert!(e.contains("journal format 2"), "{e}");
        assert!(check_journal_format(&json!({"kind": "start"})).is_err());
    }

    /// Every preset, and one with a non-default search, comes back from its journal record
    /// unchanged (resume depends on it).
    #[test]
    fn problems_round_trip_through_the_journal_record() {
        for name in ["P0", "P1", "P2", "P3", "P4", "P5"] {
            let mut p = crate::problem::preset(name).unwrap();
            if name == "P0" {
                p.search = SearchSettings {
                    candidates_per_dim: 50,
                    local_starts: 1,
                    local_evaluations: 20,
                    vertex_seeds: false,
                };
            }
            let back = problem_from_json(&problem_to_json(&p)).unwrap();
            assert_eq!(problem_to_json(&back), problem_to_json(&p), "{name}");
            assert_eq!(back.search, p.search, "{name}");
        }
        // A record written before the search was journaled gets the defaults.
        let mut v = problem_to_json(&crate::problem::preset("P2").unwrap());
        v.as_object_mut().unwrap().remove("search");
        assert_eq!(
            problem_from_json(&v).unwrap().search,
            SearchSettings::default()
        );
    }

    /// The kernel is journaled; a record written before the kernel choice resumes with the
    /// kernel it was run with, the product Matérn 3/2, not today's default.
    #[test]
    fn the_kernel_round_trips_and_old_records_keep_the_product_form() {
        let p = crate::problem::preset("P0").unwrap();
        assert_eq!(p.kernel, crate::kriging::Kernel::Matern32Radial);
        let mut v = problem_to_json(&p);
        assert_eq!(problem_from_json(&v).unwrap().kernel, p.kernel);
        v.as_object_mut().unwrap().remove("kernel");
        assert_eq!(
            problem_from_json(&v).unwrap().kernel,
            crate::kriging::Kernel::Matern32
        );
    }
}
