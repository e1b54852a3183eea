//! The `coordinator` command line.

mod bench;
mod grid;
mod paper;
mod reference;
mod study;

use grid::{design, grid, merge};
pub use grid::{DesignArg, GridArgs, MergeArgs};
use reference::compare;
use reference::reference;
pub use study::RunStudyArgs;
use study::{resume_study, run_study};

use crate::dispatch::{DispatchConfig, LedgerLimits};
use crate::grid::{Bar, Design, GridPlan, Progress, Quiet};
use crate::tplhd::tplhd;
use anyhow::{anyhow, Context};
use clap::{Args, Parser, Subcommand, ValueEnum};
use dynamics::params::ParamName;
use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;
use worker::cli::{CliError, EstimatorArgs, LyapunovArgs, ParamArgs, SolverArgs, StickingArgs};

/// Plan and run stability studies of the friction oscillator.
#[derive(Debug, Parser)]
#[command(name = "coordinator", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print a TPLHD design of experiments as CSV (one row per point).
    Design {
        /// Number of points.
        #[arg(long, short)]
        n: usize,
        /// Lower bounds, one per dimension, comma-separated (e.g. `0.5,0.0`).
        #[arg(
            long,
            value_delimiter = ',',
            required = true,
            allow_negative_numbers = true
        )]
        lower: Vec<f64>,
        /// Upper bounds, one per dimension, comma-separated (e.g. `1.0,0.6`).
        #[arg(
            long,
            value_delimiter = ',',
            required = true,
            allow_negative_numbers = true
        )]
        upper: Vec<f64>,
    },
    /// Evaluate a grid of points (a CSV list, or a TPLHD/regular design over a box) across
    /// worker processes, appending each result to a CSV as it arrives. A rerun with the same
    /// arguments skips the points already in the output.
    Grid(Box<GridArgs>),
    /// Join the outputs of a sharded grid (`grid --shard K/N`, K = 1…N, e.g. the tasks of a
    /// Slurm job array) into one output with the rows in id order and one settings record;
    /// refused unless the shards are all of one plan and complete.
    Merge(MergeArgs),
    /// Run a study: initial TPLHD, then the adaptive sampler until the budget, evaluations
    /// over the workers, everything journaled. With no arguments: problem P1 with the guided
    /// MiVor.
    Run(Box<RunStudyArgs>),
    /// Benchmark the classification samplers (guided MiVor, MiVor with both crowding rules,
    /// U, EFF, straddle, one-shot LHS) on P1-P5 and analytic maps over many seeds, with the
    /// nearest reference point as the simulator; writes summary.md, runs.csv and curves.
    BenchClassify(Box<bench::BenchArgs>),
    /// Continue a killed or interrupted study from its journal.
    Resume {
        /// The study directory.
        dir: PathBuf,
        /// How the workers are run.
        #[command(flatten)]
        run: RunArgs,
        /// Progress output.
        #[command(flatten)]
        feedback: FeedbackArgs,
    },
    /// The paper's Table 3: kriging, SVR, an RBF network and an MLP fitted on the same
    /// one-shot TPLHD samples of a sticking-time problem, scored on its reference set; also
    /// the MLP trained with MATLAB's default division and early stopping (mlp-es).
    Compare {
        /// Problem preset or TOML file (a sticking-time problem).
        #[arg(long, default_value = "P0")]
        problem: String,
        /// Sample counts.
        #[arg(long, value_delimiter = ',', default_value = "20,50,100,150,200")]
        sizes: Vec<usize>,
        /// Output directory (sample grids, table3.csv).
        #[arg(long, short, default_value = "studies/table3")]
        out: PathBuf,
        /// Seed of the models' random starts.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Cache directory of reference sets.
        #[arg(long)]
        cache: Option<PathBuf>,
        /// How the workers are run.
        #[command(flatten)]
        run: RunArgs,
    },
    /// Reproduce the paper (docs/methods.md §8): Table 2 (P0: TPLHD 20 and 60, EIGF with the default
    /// and a coarse search, MEPE 60), Table 3 (kriging, SVR, RBF network, MLP, and the MLP
    /// trained MATLAB's way) and MiVor on P1-P5 at the paper's budgets with the literal and the
    /// authors' crowding rule, each repeated; writes REPORT.md with our figures beside the
    /// paper's. Interrupted runs continue where they stopped: finished studies are replayed
    /// from their journals.
    Paper(Box<paper::PaperArgs>),
    /// Compute (or complete) a problem's reference set into the cache.
    Reference {
        /// Problem preset (P0-P5) or a TOML problem file.
        #[arg(long, default_value = "P1")]
        problem: String,
        /// Points [default: the paper's 5000 per dimension].
        #[arg(long)]
        size: Option<usize>,
        /// Cache directory [default: $STICKSLIP_CACHE or ~/.cache/stickslip].
        #[arg(long)]
        cache: Option<PathBuf>,
        /// Also write a compact copy with its provenance into this directory (the project
        /// ships its reference sets in data/reference).
        #[arg(long)]
        export: Option<PathBuf>,
        /// Lyapunov estimator over the problem's own.
        #[command(flatten)]
        estimator: EstimatorArgs,
        /// How the workers are run.
        #[command(flatten)]
        run: RunArgs,
    },
}

/// Progress output of a study.
#[derive(Debug, Clone, Args)]
pub struct FeedbackArgs {
    /// Progress as JSON lines on standard output (one per observation).
    #[arg(long)]
    json: bool,
}

/// How the workers are run.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// Local worker processes to spawn [default: the number of cores]; 0 evaluates with
    /// workers started separately (`worker serve --study ID --index I`, or with --listen
    /// `worker serve --connect ...` on other hosts).
    #[arg(long)]
    workers: Option<usize>,
    /// Also accept workers from other hosts at this zenoh endpoint, `tcp/ADDR:PORT` (they
    /// join with `worker serve --connect tcp/THIS-HOST:PORT --token ... --study ID`); needs a
    /// build with the feature `zenoh`.
    #[arg(long, value_name = "tcp/ADDR:PORT", requires = "token")]
    listen: Option<String>,
    /// The shared secret remote workers must present with --listen; frames without it are
    /// refused and logged.
    #[arg(long, env = "STICKSLIP_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// Study id: the iceoryx2 namespace [default: a fresh one per run].
    #[arg(long)]
    study: Option<String>,
    /// Base directory of the iceoryx2 namespaces [default: `$TMPDIR/stickslip-iox2`].
    #[arg(long)]
    root: Option<PathBuf>,
    /// The worker executable [default: `worker` next to this executable].
    #[arg(long, env = "STICKSLIP_WORKER")]
    worker_bin: Option<PathBuf>,
    /// Abandon a task (and kill its worker) after this many seconds.
    #[arg(long, default_value_t = 600.0)]
    task_timeout: f64,
    /// Deaths or timeouts of workers running a task before it is recorded as failed.
    #[arg(long, default_value_t = 3)]
    max_attempts: u32,
    /// Tasks sent ahead to each worker (2 hides the bus latency behind the running task).
    #[arg(long, default_value_t = 2)]
    max_in_flight: usize,
    /// Give up when no worker is alive for this many seconds.
    #[arg(long, default_value_t = 60)]
    worker_wait: u64,
    /// With --listen: remote workers that lose their link reconnect within their own
    /// --grace (default 30 s); wait at least this long for them, whatever --worker-wait.
    #[arg(long, default_value_t = 30, value_name = "SECONDS")]
    grace: u64,
    /// With --listen: a remote worker silent this long is given up on (its tasks go to
    /// others). A closed or silent link is noticed sooner, within its 3 s lease.
    #[arg(long, default_value_t = 10.0, value_name = "SECONDS")]
    remote_heartbeat_timeout: f64,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

impl RunArgs {
    fn dispatch_config(&self) -> Result<(DispatchConfig, Duration), CliError> {
        let spawn = self
            .workers
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        if spawn > protocol::transport::MAX_WORKERS {
            return Err(usage(anyhow!(
                "--workers {spawn} exceeds the limit of {}",
                protocol::transport::MAX_WORKERS
            )));
        }
        let bin = match &self.worker_bin {
            Some(b) => b.clone(),
            None => std::env::current_exe()
                .map_err(run_err)?
                .with_file_name(format!("worker{}", std::env::consts::EXE_SUFFIX)),
        };
        if spawn > 0 && !bin.exists() {
            return Err(usage(anyhow!(
                "worker executable {} not found (use --worker-bin)",
                bin.display()
            )));
        }
        if spawn > 0 {
            use std::os::unix::fs::PermissionsExt;
            let executable = std::fs::metadata(&bin)
                .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0);
            if !executable {
                return Err(usage(anyhow!(
                    "worker executable {} is not an executable file (use --worker-bin)",
                    bin.display()
                )));
            }
        }
        // A year at most: `Duration` holds far more, but a longer timeout is no timeout.
        const MAX_TASK_TIMEOUT: f64 = 365.0 * 86400.0;
        if !(self.task_timeout > 0.0 && self.task_timeout <= MAX_TASK_TIMEOUT) {
            return Err(usage(anyhow!(
                "--task-timeout must be a positive number of seconds, at most {MAX_TASK_TIMEOUT} \
                 (a year); got {}",
                self.task_timeout
            )));
        }
        if self.max_attempts == 0 {
            return Err(usage(anyhow!("--max-attempts must be at least 1")));
        }
        for (flag, v) in [("--worker-wait", self.worker_wait), ("--grace", self.grace)] {
            if v > worker::cli::MAX_WAIT_SECS {
                return Err(usage(anyhow!(
                    "{flag} {v} exceeds the limit of {} s (a year)",
                    worker::cli::MAX_WAIT_SECS
                )));
            }
        }
        // Below the local timeout it would write off remote workers for a stall that local
        // ones survive; above an hour it no longer watches anything.
        if !(1.0..=3600.0).contains(&self.remote_heartbeat_timeout) {
            return Err(usage(anyhow!(
                "--remote-heartbeat-timeout must lie in [1, 3600] seconds; got {}",
                self.remote_heartbeat_timeout
            )));
        }
        let mut cfg = DispatchConfig::new(spawn, bin);
        if let Some(endpoint) = &self.listen {
            if !protocol::transport::remote::AVAILABLE {
                return Err(usage(protocol::transport::TransportError::NoZenoh));
            }
            let token = self.token.as_deref().unwrap_or_default();
            cfg.listen =
                Some(protocol::transport::RemoteOptions::new(endpoint, token).map_err(usage)?);
        }
        if self.max_in_flight == 0 || self.max_in_flight >= protocol::transport::TASK_BUFFER {
            return Err(usage(anyhow!(
                "--max-in-flight must lie in [1, {}]",
                protocol::transport::TASK_BUFFER - 1
            )));
        }
        cfg.limits = LedgerLimits {
            task_timeout: Duration::from_secs_f64(self.task_timeout),
            max_attempts: self.max_attempts,
            max_in_flight: self.max_in_flight,
            remote_heartbeat_timeout: Duration::from_secs_f64(self.remote_heartbeat_timeout),
            ..LedgerLimits::default()
        };
        let wait = match cfg.listen {
            Some(_) => self.worker_wait.max(self.grace),
            None => self.worker_wait,
        };
        Ok((cfg, Duration::from_secs(wait)))
    }

    fn namespace(&self) -> Result<protocol::transport::Namespace, CliError> {
        self.namespace_for(None)
    }

    /// [`RunArgs::namespace`] of a run of the model of problem file `model`, which remote
    /// workers must serve too.
    fn namespace_for(
        &self,
        model: Option<&std::path::Path>,
    ) -> Result<protocol::transport::Namespace, CliError> {
        let study = self
            .study
            .clone()
            .unwrap_or_else(|| protocol::transport::default_study_id(std::process::id()));
        let root = self
            .root
            .clone()
            .unwrap_or_else(protocol::transport::default_root);
        let removed = protocol::transport::remove_orphaned_namespaces(&root);
        if removed > 0 {
            tracing::info!(removed, "removed namespaces left by crashed runs");
        }
        let ns = protocol::transport::Namespace::new(&study, &root).map_err(usage)?;
        if let Some(endpoint) = &self.listen {
            // Shown whatever the log level: remote workers need the study id to join. A
            // wildcard address is not one they can connect to: name this host instead.
            let endpoint = endpoint
                .replace("tcp/0.0.0.0:", &format!("tcp/{}:", crate::lock::hostname()))
                .replace("tcp/[::]:", &format!("tcp/{}:", crate::lock::hostname()));
            let model = model.map_or_else(String::new, |m| {
                format!(" --model {} (a copy with the same files)", m.display())
            });
            eprintln!(
                "remote workers join with: worker serve --connect {endpoint} --study {study}{model} \
                 (and the same --token or STICKSLIP_TOKEN)"
            );
        }
        Ok(ns)
    }
}

/// A progress bar for `total` points, or nothing with `--quiet`.
fn progress_for(quiet: bool, total: usize) -> Box<dyn Progress> {
    if quiet {
        Box::new(Quiet)
    } else {
        Box::new(Bar::new(total))
    }
}

use worker::cli::{run_err, usage};

impl Cli {
    /// Whether this command defers termination signals to its safe points
    /// ([`protocol::signals`]): the commands that drive workers over the bus (studies, grids,
    /// references, the paper's and Table 3's runs), whose journals and rows make stopping at a
    /// safe point lossless. The others (`design`, `merge`, `bench-classify`) keep the default
    /// actions and end at once.
    pub fn defers_signals(&self) -> bool {
        match self.command {
            Command::Run(_)
            | Command::Resume { .. }
            | Command::Grid(_)
            | Command::Reference { .. }
            | Command::Compare { .. }
            | Command::Paper(_) => true,
            Command::Design { .. } | Command::Merge(_) | Command::BenchClassify(_) => false,
        }
    }
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Design { n, lower, upper } => design(n, &lower, &upper),
        Command::Grid(a) => grid(*a),
        Command::Merge(a) => merge(a),
        Command::Run(a) => run_study(*a),
        Command::Resume { dir, run, feedback } => resume_study(&dir, &run, &feedback),
        Command::Reference {
            problem,
            size,
            cache,
            export,
            estimator,
            run,
        } => reference(&problem, size, cache, export, &estimator, &run),
        Command::Compare {
            problem,
            sizes,
            out,
            seed,
            cache,
            run,
        } => compare(&problem, &sizes, &out, seed, cache, &run).map(|_| ()),
        Command::Paper(a) => paper::reproduce(*a),
        Command::BenchClassify(a) => bench::bench_classify(*a),
    }
}

/// `--lle-method`, `--delta`, `--map-step` over a problem's estimator; a change of method
/// brings that method's defaults (averaging time, early stop) along.
fn apply_estimator_args(
    p: &mut crate::problem::Problem,
    e: &EstimatorArgs,
) -> Result<(), CliError> {
    if !e.any() {
        return Ok(());
    }
    let Some(l) = p.eval.lyapunov.as_mut() else {
        return Err(usage(anyhow!(
            "--lle-method, --delta and --map-step need an LLE problem ({} models {})",
            p.name,
            match p.qoi {
                crate::problem::Qoi::Model => "another model",
                _ => "the sticking time",
            }
        )));
    };
    *l = e.apply_to(*l)?;
    p.validate().map_err(usage)
}

fn load_problem(name: &str) -> Result<crate::problem::Problem, CliError> {
    let path = std::path::Path::new(name);
    if path.extension().is_some_and(|e| e == "toml") || path.exists() {
        if !path.is_file() {
            return Err(usage(anyhow!("{}: no such problem file", path.display())));
        }
        crate::problem::from_file(path)
            .with_context(|| format!("in {}", path.display()))
            .map_err(usage)
    } else {
        crate::problem::preset(name).map_err(usage)
    }
}

/// Refuses a compact reference export (`coordinator reference --export`) computed for
/// another problem: its provenance record's problem must give `p`'s reference key (varying
/// parameters and box, fixed parameters, evaluation settings) at the export's size.
fn check_provenance(path: &std::path::Path, p: &crate::problem::Problem) -> anyhow::Result<()> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let size = v["size"]
        .as_u64()
        .ok_or_else(|| anyhow!("{}: no size in the provenance record", path.display()))?
        as usize;
    let theirs = crate::problem::problem_from_json(&v["problem"])
        .map_err(|e| anyhow!("{}: {e}", path.display()))?;
    if theirs.reference_key(size) != p.reference_key(size) {
        return Err(anyhow!(
            "{}: this reference set was computed for problem {} with other parameters or \
             evaluation settings than problem {} (reference keys {} and {})",
            path.display(),
            theirs.name,
            p.name,
            theirs.reference_key(size),
            p.reference_key(size)
        ));
    }
    Ok(())
}

fn obtain_reference(
    p: &crate::problem::Problem,
    choice: &str,
    size: usize,
    cache: &std::path::Path,
    run: &RunArgs,
) -> Result<Option<crate::reference::ReferenceSet>, CliError> {
    match choice {
        "none" => Ok(None),
        "auto" => {
            let path = crate::reference::cached_path(cache, p, size);
            if let Some(found) = crate::reference::find_checked(cache, p, size).map_err(run_err)? {
                return Ok(Some(found));
            }
            {
                eprintln!(
                    "computing the {} reference set ({size} points) into {} ...",
                    p.name,
                    path.display()
                );
                let (cfg, wait) = run.dispatch_config()?;
                let ns = run.namespace_for(p.model.as_ref().map(|m| m.path.as_path()))?;
                let mut progress = progress_for(run.quiet, size);
                crate::reference::compute(p, size, cache, &ns, cfg, wait, progress.as_mut())
                    .map(Some)
                    .map_err(run_err)
            }
        }
        "" => Err(usage(anyhow!(
            "--reference is empty: give auto, none or a grid CSV file"
        ))),
        file => {
            let path = std::path::Path::new(file);
            let r = crate::reference::load(path, p).map_err(usage)?;
            let canonical = crate::lock::canonical(path);
            let provenance = canonical.with_extension("json");
            let has_record = crate::grid::settings_path(&canonical).exists();
            if !has_record && provenance.is_file() {
                // A compact export: its provenance names the problem it was computed for.
                check_provenance(&provenance, p).map_err(usage)?;
            }
            if !has_record && !provenance.is_file() {
                return Err(usage(anyhow!(
                    "{file}: no settings record ({file}.settings.json) beside it, so its fixed \
                     parameters and evaluation settings cannot be checked against problem {}; \
                     use the grid output with its record, or a reference set of `coordinator \
                     reference`",
                    p.name
                )));
            }
            Ok(Some(r))
        }
    }
}
