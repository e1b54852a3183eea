//! Reference grids: evaluate a list of points across the workers, appending each result to
//! a CSV file as it arrives, so that a crash keeps what was done and a rerun skips it.

use crate::dispatch::{Completion, DispatchConfig, DispatchError, Dispatcher, Job};
use crate::tplhd::{tplhd, DesignError};
use dynamics::eval::EvalSettings;
use dynamics::params::{ParamError, ParamName, Params, RawParams};
use protocol::messages::Outcome;
use protocol::transport::Namespace;
use std::collections::HashSet;
use std::fmt::Write as _;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use worker::wire::{params_to_wire, settings_to_wire};

mod merge;
mod results;

pub use merge::{merge, MergeSummary};
pub use results::{format_row, settings_differences, settings_path, Reopen, ResultsFile};

/// Fixed columns after the parameter columns.
const RESULT_COLUMNS: &str =
    "status,sticking_time,lle,lle_uncertainty,chaotic,t_averaged,attempts,worker,seconds,rhs_calls,error";

/// Grid failures.
#[derive(Debug, thiserror::Error)]
pub enum GridError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// OS error.
        source: std::io::Error,
    },
    /// A points file or an existing output is malformed.
    #[error("{path}, line {line}: {detail}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        detail: String,
    },
    /// The existing output was written for another grid or another layout.
    #[error("{path} belongs to another grid ({detail}); choose another --out or remove it")]
    Mismatch {
        /// The file.
        path: PathBuf,
        /// What differs.
        detail: String,
    },
    /// The same parameter is given twice.
    #[error("parameter {0} is given twice; give each varying parameter once")]
    Duplicate(String),
    /// Another process writes the same output.
    #[error(transparent)]
    Locked(#[from] crate::lock::LockError),
    /// The existing output was made with other fixed parameters or evaluation settings.
    #[error(
        "{path} was computed with other settings: {detail}; rerun with the same settings, or \
         choose another --out"
    )]
    Settings {
        /// The output.
        path: PathBuf,
        /// The differences, `name: file's value → this run's value`.
        detail: String,
    },
    /// An existing output has no settings record: its rows' settings cannot be checked.
    #[error(
        "{path} has no settings record ({record} is missing), so its rows cannot be checked \
         against this run's fixed parameters and settings; choose another --out, or pass \
         --adopt to take it over (every row is checked against the points of this grid)"
    )]
    NoRecord {
        /// The output.
        path: PathBuf,
        /// The record that should be beside it.
        record: PathBuf,
    },
    /// A point breaks a model rule.
    #[error("point {index}: {source}")]
    Params {
        /// 0-based point index.
        index: usize,
        /// The rule broken.
        source: ParamError,
    },
    /// A point cannot be simulated with these settings (refused before any work).
    #[error("point {index}: {source}")]
    Infeasible {
        /// 0-based point index.
        index: usize,
        /// Why.
        source: dynamics::eval::EvalError,
    },
    /// The design cannot be built.
    #[error(transparent)]
    Design(#[from] DesignError),
    /// A grid needs at least one point and valid ranges.
    #[error("invalid grid: {0}")]
    Invalid(&'static str),
    /// Dispatch failed.
    #[error(transparent)]
    Dispatch(#[from] DispatchError),
    /// The points do not fit the model.
    #[error("{0}")]
    Model(String),
    /// Shards that cannot be merged.
    #[error("merge: {0}")]
    Merge(String),
    /// No worker was available for too long.
    #[error("no live worker for {seconds} s with {outstanding} points outstanding")]
    NoWorkers {
        /// Seconds waited.
        seconds: u64,
        /// Points not done.
        outstanding: usize,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> GridError + '_ {
    move |source| GridError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// What to evaluate.
#[derive(Debug, Clone, PartialEq)]
pub struct GridPlan {
    /// The parameters that vary (the CSV's leading columns).
    pub names: Vec<String>,
    /// Their values per point.
    pub values: Vec<Vec<f64>>,
    /// The model evaluated at the points.
    pub subject: Subject,
    /// The share of the points this run evaluates (`None`: all).
    pub shard: Option<Shard>,
}

/// The model a grid evaluates.
#[derive(Debug, Clone, PartialEq)]
pub enum Subject {
    /// The oscillator.
    Oscillator {
        /// Full parameter sets, validated.
        points: Vec<Params>,
        /// Evaluation settings, validated.
        settings: EvalSettings,
    },
    /// A model of a problem file (`grid --model FILE`).
    Model {
        /// The model.
        model: Box<worker::model::file::ModelFile>,
        /// Every point's full parameter vector, in the model's order.
        vectors: Vec<Vec<f64>>,
    },
}

/// Shard `index` of `count` (1-based, `K/N` on the command line): the points whose id `i`
/// has `i mod N = K − 1`. Round-robin, so that every shard gets points from the whole box
/// (neighbouring points cost alike).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// `K`, from 1.
    pub index: usize,
    /// `N`.
    pub count: usize,
}

impl Shard {
    /// Parses `K/N` with `1 ≤ K ≤ N`.
    pub fn parse(s: &str) -> Result<Self, String> {
        let bad = || format!("'{s}' is not K/N with 1 <= K <= N (e.g. 3/8)");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            k.trim().parse::<usize>().map_err(|_| bad())?,
            n.trim().parse::<usize>().map_err(|_| bad())?,
        );
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// Whether point `id` belongs to this shard.
    pub fn contains(&self, id: usize) -> bool {
        id % self.count == self.index - 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Design of a grid over a box.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Design {
    /// A TPLHD of `n` points.
    Tplhd,
    /// `n` evenly spaced levels per dimension, ends included (`n^d` points).
    Regular,
}

/// The first name given twice.
fn duplicate<T: PartialEq + ToString>(names: &[T]) -> Result<(), GridError> {
    match names
        .iter()
        .enumerate()
        .find(|(i, n)| names[..*i].contains(n))
    {
        Some((_, n)) => Err(GridError::Duplicate(n.to_string())),
        None => Ok(()),
    }
}

/// The points of `design` with `n` over the box `lower`..`upper`.
fn box_values(
    lower: &[f64],
    upper: &[f64],
    design: Design,
    n: usize,
) -> Result<Vec<Vec<f64>>, GridError> {
    if lower
        .iter()
        .zip(upper)
        .any(|(lo, hi)| !(lo.is_finite() && hi.is_finite() && lo < hi))
    {
        return Err(GridError::Invalid(
            "bounds must be finite with LO < HI in every --vary",
        ));
    }
    Ok(match design {
        Design::Tplhd => tplhd(n, lower, upper)?,
        Design::Regular => {
            if n < 2 {
                return Err(GridError::Invalid("a regular grid needs --n >= 2 levels"));
            }
            let d = lower.len();
            let total = n
                .checked_pow(d as u32)
                .filter(|t| *t <= 10_000_000)
                .ok_or(GridError::Invalid("regular grid too large"))?;
            (0..total)
                .map(|mut k| {
                    (0..d)
                        .map(|j| {
                            let i = k % n;
                            k /= n;
                            lower[j] + (upper[j] - lower[j]) * i as f64 / (n - 1) as f64
                        })
                        .collect()
                })
                .collect()
        }
    })
}

/// The header names and value rows of a points CSV.
fn read_points(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), GridError> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    let csv = |line: usize, detail: String| GridError::Csv {
        path: path.to_path_buf(),
        line,
        detail,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Err(csv(
            1,
            "empty file: expected a header of parameter names".into(),
        ));
    };
    let names: Vec<String> = header.split(',').map(|h| h.trim().to_owned()).collect();
    let mut values = Vec::new();
    for (i, line) in lines {
        let row = line
            .split(',')
            .map(|c| c.trim().parse::<f64>())
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| csv(i + 1, format!("not a number: {e}")))?;
        if row.len() != names.len() {
            return Err(csv(
                i + 1,
                format!("{} values for {} columns", row.len(), names.len()),
            ));
        }
        values.push(row);
    }
    Ok((names, values))
}

impl GridPlan {
    /// Points of the model of a problem file: `values` of the parameters `names` (a subset
    /// of the model's), the others from its `[fixed]`.
    fn build_model(
        model: &worker::model::file::ModelFile,
        names: Vec<String>,
        values: Vec<Vec<f64>>,
    ) -> Result<Self, GridError> {
        if values.is_empty() {
            return Err(GridError::Invalid("no points"));
        }
        duplicate(&names)?;
        let spec = &model.spec;
        if let Some(n) = names.iter().find(|n| !spec.params.contains(n)) {
            return Err(GridError::Model(format!(
                "{n} is not a parameter of model {} ({})",
                spec.name,
                spec.params.join(", ")
            )));
        }
        let mut slots = Vec::with_capacity(spec.params.len());
        for p in &spec.params {
            slots.push(match names.iter().position(|n| n == p) {
                Some(j) => Ok(j),
                None => match model.fixed.iter().find(|(n, _)| n == p) {
                    Some((_, v)) => Err(*v),
                    None => {
                        return Err(GridError::Model(format!(
                            "parameter {p} of model {} is neither varied nor in [fixed]",
                            spec.name
                        )))
                    }
                },
            });
        }
        let vectors = values
            .iter()
            .map(|v| {
                slots
                    .iter()
                    .map(|s| match s {
                        Ok(j) => v[*j],
                        Err(fixed) => *fixed,
                    })
                    .collect()
            })
            .collect();
        let plan = Self {
            names,
            values,
            subject: Subject::Model {
                model: Box::new(model.clone()),
                vectors,
            },
            shard: None,
        };
        let columns = plan.columns();
        if let Some((_, c)) = columns
            .iter()
            .enumerate()
            .find(|(i, c)| columns[..*i].contains(c))
        {
            return Err(GridError::Model(format!(
                "column {c} would appear twice in the output: name no parameter or output of \
                 the model id, status, attempts, worker, seconds, error or OUTPUT_uncertainty"
            )));
        }
        Ok(plan)
    }

    /// A design over the box of the model's `[vary]`.
    pub fn for_model(
        model: &worker::model::file::ModelFile,
        design: Design,
        n: usize,
    ) -> Result<Self, GridError> {
        if model.vary.is_empty() {
            return Err(GridError::Invalid(
                "the model's file has no [vary] table: give --points",
            ));
        }
        let lower: Vec<f64> = model.vary.iter().map(|v| v.1).collect();
        let upper: Vec<f64> = model.vary.iter().map(|v| v.2).collect();
        let values = box_values(&lower, &upper, design, n)?;
        let names = model.vary.iter().map(|v| v.0.clone()).collect();
        Self::build_model(model, names, values)
    }

    /// Points of the model from a CSV file whose header names some of its parameters.
    pub fn for_model_from_csv(
        model: &worker::model::file::ModelFile,
        path: &Path,
    ) -> Result<Self, GridError> {
        let (names, values) = read_points(path)?;
        Self::build_model(model, names, values)
    }

    /// Points in the plan.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Whether the plan has no point (never: plans are built with at least one).
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Every column of the output, from `id` on.
    pub(crate) fn columns(&self) -> Vec<String> {
        let mut c = vec!["id".to_owned()];
        c.extend(self.names.iter().cloned());
        c.extend_from_slice(results::Columns::of(self).names());
        c
    }

    fn build(
        names: Vec<ParamName>,
        values: Vec<Vec<f64>>,
        base: &RawParams,
        settings: EvalSettings,
    ) -> Result<Self, GridError> {
        if values.is_empty() {
            return Err(GridError::Invalid("no points"));
        }
        duplicate(&names)?;
        let points = values
            .iter()
            .enumerate()
            .map(|(index, v)| {
                let mut r = base.clone();
                for (n, x) in names.iter().zip(v) {
                    r.set(*n, *x);
                }
                let p = r
                    .check()
                    .map_err(|source| GridError::Params { index, source })?;
                dynamics::eval::check_stiffness(&p, &settings)
                    .map_err(|source| GridError::Infeasible { index, source })?;
                Ok::<_, GridError>(p)
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            names: names.iter().map(|n| n.as_str().to_owned()).collect(),
            values,
            subject: Subject::Oscillator { points, settings },
            shard: None,
        })
    }

    /// The plan restricted to `shard`.
    pub fn with_shard(mut self, shard: Shard) -> Self {
        self.shard = Some(shard);
        self
    }

    /// Whether this run evaluates point `id`.
    pub fn in_shard(&self, id: usize) -> bool {
        self.shard.is_none_or(|s| s.contains(id))
    }

    /// Points over a box: `vary` gives each varying parameter with its bounds.
    pub fn from_box(
        vary: &[(ParamName, f64, f64)],
        design: Design,
        n: usize,
        base: &RawParams,
        settings: EvalSettings,
    ) -> Result<Self, GridError> {
        if vary.is_empty() {
            return Err(GridError::Invalid("give at least one --vary NAME=LO:HI"));
        }
        let lower: Vec<f64> = vary.iter().map(|v| v.1).collect();
        let upper: Vec<f64> = vary.iter().map(|v| v.2).collect();
        let values = box_values(&lower, &upper, design, n)?;
        Self::build(vary.iter().map(|v| v.0).collect(), values, base, settings)
    }

    /// Points from a CSV file whose header names the parameters.
    pub fn from_csv(
        path: &Path,
        base: &RawParams,
        settings: EvalSettings,
    ) -> Result<Self, GridError> {
        let (header, values) = read_points(path)?;
        let names = header
            .iter()
            .map(|h| h.parse::<ParamName>())
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| GridError::Csv {
                path: path.to_path_buf(),
                line: 1,
                detail: e.to_string(),
            })?;
        Self::build(names, values, base, settings)
    }

    fn header(&self) -> String {
        self.columns().join(",")
    }
}

/// What a grid run did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GridSummary {
    /// Points in the grid.
    pub total: usize,
    /// Points already in the output before this run.
    pub skipped: usize,
    /// Points evaluated successfully in this run.
    pub ok: usize,
    /// Points recorded as failed in this run.
    pub failed: usize,
}

/// How a grid run reports progress.
pub trait Progress {
    /// Called after every batch of completions.
    fn update(&mut self, done: usize, total: usize, live_workers: usize);
    /// Called at the end.
    fn finish(&mut self) {}
}

/// No progress output.
pub struct Quiet;
impl Progress for Quiet {
    fn update(&mut self, _: usize, _: usize, _: usize) {}
}

/// A terminal progress bar (hidden when standard error is not a terminal).
pub struct Bar(indicatif::ProgressBar);

impl Bar {
    /// A bar for `total` points.
    pub fn new(total: usize) -> Self {
        let pb = indicatif::ProgressBar::new(total as u64);
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} points  {per_sec}  ETA {eta}  {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Self(pb)
    }
}

impl Progress for Bar {
    fn update(&mut self, done: usize, _total: usize, live: usize) {
        self.0.set_position(done as u64);
        self.0.set_message(format!("{live} live workers"));
    }
    fn finish(&mut self) {
        self.0.finish();
    }
}

/// Evaluates every point of `plan` not yet in `out` over the workers of `cfg`.
pub fn run_grid(
    plan: &GridPlan,
    out: &Path,
    ns: &Namespace,
    cfg: DispatchConfig,
    worker_wait: Duration,
    progress: &mut dyn Progress,
) -> Result<GridSummary, GridError> {
    run_grid_with(plan, out, ns, cfg, worker_wait, progress, Reopen::default())
}

/// [`run_grid`], taking up an existing output as `how` says (retrying failed rows,
/// adopting an output without a settings record).
pub fn run_grid_with(
    plan: &GridPlan,
    out: &Path,
    ns: &Namespace,
    cfg: DispatchConfig,
    worker_wait: Duration,
    progress: &mut dyn Progress,
    how: Reopen,
) -> Result<GridSummary, GridError> {
    let mut file = ResultsFile::open_with(out, plan, how)?;
    let mut summary = GridSummary {
        total: (0..plan.len()).filter(|&i| plan.in_shard(i)).count(),
        skipped: file.done().len(),
        ..Default::default()
    };
    let todo: Vec<usize> = (0..plan.len())
        .filter(|&i| plan.in_shard(i) && !file.done().contains(&(i as u64)))
        .collect();
    if todo.is_empty() {
        return Ok(summary);
    }
    let task_timeout = cfg.limits.task_timeout;
    let mut d = match Dispatcher::start(ns, cfg) {
        Ok(d) => d,
        Err(e) => {
            // Nothing was evaluated: a file this run created holds only its header.
            if file.created {
                let _ = std::fs::remove_file(out);
                let _ = std::fs::remove_file(settings_path(out));
            }
            return Err(e.into());
        }
    };
    match &plan.subject {
        Subject::Oscillator { points, settings } => {
            let settings = settings_to_wire(settings);
            for &i in &todo {
                d.submit(Job::oscillator(
                    i as u64,
                    params_to_wire(&points[i]),
                    settings,
                ));
            }
        }
        Subject::Model { model, vectors } => {
            // Below the task timeout: a hung program costs its evaluation, not its worker.
            let timeout = task_timeout.mul_f64(0.9);
            for &i in &todo {
                d.submit(Job::model(
                    i as u64,
                    model.id.clone(),
                    vectors[i].clone(),
                    timeout,
                ));
            }
        }
    }
    let mut no_worker_since: Option<Instant> = None;
    let result = (|| {
        while d.outstanding() > 0 {
            let batch = d.poll(Duration::from_millis(250))?;
            for c in &batch {
                match c {
                    Completion::Done { result }
                        if matches!(result.outcome, Outcome::Values(_) | Outcome::Outputs(_)) =>
                    {
                        summary.ok += 1
                    }
                    _ => summary.failed += 1,
                }
                file.append(&format_row(plan, c))?;
            }
            let live = d.live_workers();
            progress.update(
                summary.skipped + summary.ok + summary.failed,
                summary.total,
                live,
            );
            if live == 0 {
                let since = *no_worker_since.get_or_insert_with(Instant::now);
                if since.elapsed() > worker_wait {
                    return Err(GridError::NoWorkers {
                        seconds: worker_wait.as_secs(),
                        outstanding: d.outstanding(),
                    });
                }
            } else {
                no_worker_since = None;
            }
        }
        Ok(())
    })();
    progress.finish();
    file.sync()?;
    d.shutdown(Duration::from_secs(2));
    result.map(|()| summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan() -> GridPlan {
        GridPlan::from_box(
            &[(ParamName::K1, 0.5, 1.0), (ParamName::K2, 0.0, 0.6)],
            Design::Regular,
            3,
            &RawParams::default(),
            EvalSettings::sticking_only(),
        )
        .unwrap()
    }

    #[test]
    fn regular_grid_covers_the_box() {
        let p = plan();
        assert_eq!(p.values.len(), 9);
        assert_eq!(p.values[0], vec![0.5, 0.0]);
        assert_eq!(p.values[8], vec![1.0, 0.6]);
        let Subject::Oscillator { points, .. } = &p.subject else {
            panic!("an oscillator plan")
        };
        assert_eq!(points[4].k1, 0.75);
    }

    #[test]
    fn invalid_points_are_named() {
        let e = GridPlan::from_box(
            &[(ParamName::M, -1.0, 1.0)],
            Design::Regular,
            3,
            &RawParams::default(),
            EvalSettings::sticking_only(),
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("point 0: parameter M must be > 0"),
            "{e}"
        );
    }

    #[test]
    fn rerun_skips_done_rows_and_drops_a_torn_line() {
        let dir = std::env::temp_dir().join(format!("ss-grid-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("out.csv");
        let p = plan();
        let c = Completion::Failed {
            id: 4,
            attempts: 3,
            reason: crate::dispatch::FailReason::Strikes {
                killed: 3,
                timed_out: 0,
            },
        };
        {
            let mut f = ResultsFile::open(&path, &p).unwrap();
            f.append(&format_row(&p, &c)).unwrap();
            f.append("7,1,0.6,ok,1.").unwrap(); // torn: no newline
        }
        let f = ResultsFile::open(&path, &p).unwrap();
        assert_eq!(f.done().iter().copied().collect::<Vec<_>>(), vec![4]);
        drop(f);
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 2);
        // Another grid must not reuse this file.
        let mut other = p.clone();
        other.values[4][0] = 0.8;
        assert!(matches!(
            ResultsFile::open(&path, &other),
            Err(GridError::Mismatch { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn points_file_errors_name_the_line() {
        let dir = std::env::temp_dir().join(format!("ss-gridcsv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("pts.csv");
        std::fs::write(&path, "K1,K2\n0.5,0.1\n0.6,x\n").unwrap();
        let e =
            GridPlan::from_csv(&path, &RawParams::default(), EvalSettings::default()).unwrap_err();
        assert!(e.to_string().contains("line 3"), "{e}");
        std::fs::write(&path, "K1,K9\n").unwrap();
        let e =
            GridPlan::from_csv(&path, &RawParams::default(), EvalSettings::default()).unwrap_err();
        assert!(e.to_string().contains("unknown parameter 'K9'"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
