//! The `worker` command line: evaluate one point, or write a trajectory, in-process.

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use dynamics::eval::{evaluate, EvalSettings};
use dynamics::lyapunov::{EarlyStop, ErrorControl, LyapunovSettings, Method, Mode, OverrideError};
use dynamics::ode::SolverOptions;
use dynamics::params::{ParamName, Params, RawParams, ZConvention};
use dynamics::sticking::StickingSettings;
use dynamics::trajectory::{self, Sample, TraceSettings};
use std::io::Write;
use std::path::{Path, PathBuf};

mod args;
mod commands;

pub use args::{
    ControlArg, EstimatorArgs, EvalArgs, LyapunovArgs, MethodArg, ParamArgs, ScanArgs, SolverArgs,
    StickingArgs, TraceArgs,
};
use commands::{eval, scan, trace};
pub use commands::{eval_settings, params_json};

/// Evaluate the friction oscillator: sticking time of one parameter point, or trajectories.
#[derive(Debug, Parser)]
#[command(name = "worker", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Evaluate one parameter point and print the result as JSON on standard output.
    Eval(EvalArgs),
    /// Write the time response (t, X, Xdot, z, V_R, friction) and stroboscopic samples as CSV.
    Trace(TraceArgs),
    /// Sweep one parameter: LLE (and sticking time) per value, plus stroboscopic samples of X
    /// for a bifurcation diagram (the data of the paper's Figs. 4 and 6).
    Scan(ScanArgs),
    /// Run as a worker process of a study: evaluate the tasks the coordinator publishes over
    /// iceoryx2 (same host) or zenoh (`--connect`, another host) until told to stop, SIGTERM,
    /// or the coordinator's death.
    Serve(ServeArgs),
    /// Evaluate your own model program at one point, as a worker drives it (to check that it
    /// speaks the protocol of the README's "Your own simulator"): prints the outputs as JSON;
    /// exit 1 with the cause and its stderr's last lines if the evaluation fails.
    EvalModel(EvalModelArgs),
    /// Run a model program as the guard of its process group (internal: the command driver
    /// starts every program this way, so that no program outlives its worker).
    #[command(hide = true)]
    Guard(GuardArgs),
}

/// Arguments of `worker eval-model`.
#[derive(Debug, Args)]
pub struct EvalModelArgs {
    /// The model's parameter names, in order, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    params: Vec<String>,
    /// Its output names, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    outputs: Vec<String>,
    /// The point: one value per parameter, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    at: Vec<f64>,
    /// One process per evaluation (in a scratch directory) instead of one persistent process.
    #[arg(long)]
    one_shot: bool,
    /// With --one-shot: write the request into this file of the scratch directory instead of
    /// the program's stdin.
    #[arg(long, requires = "one_shot", value_name = "NAME")]
    input_file: Option<String>,
    /// With --one-shot: read the response from this file of the scratch directory instead of
    /// the program's stdout.
    #[arg(long, requires = "one_shot", value_name = "NAME")]
    results_file: Option<String>,
    /// Seconds the evaluation may take before the program is killed.
    #[arg(long, default_value_t = 600.0)]
    timeout: f64,
    /// Working directory of the program, and where one-shot scratch directories go
    /// [default: the current directory].
    #[arg(long)]
    dir: Option<PathBuf>,
    /// The program and its arguments, after `--`.
    #[arg(last = true, required = true, value_name = "COMMAND")]
    command: Vec<String>,
}

/// Arguments of `worker guard`.
#[derive(Debug, Args)]
pub struct GuardArgs {
    /// The process whose death ends the program.
    #[arg(long)]
    parent: u32,
    /// The program and its arguments.
    #[arg(last = true, required = true)]
    command: Vec<std::ffi::OsString>,
}

/// Arguments of `worker serve`.
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// Study id: the iceoryx2 namespace shared with the coordinator, or the study's key
    /// expressions with --connect (1-32 of A-Z a-z 0-9 _ -).
    #[arg(long)]
    study: String,
    /// This worker's index (its task channel), 0-based; required without --connect (with it
    /// the coordinator assigns one).
    #[arg(long, required_unless_present = "connect", conflicts_with = "connect")]
    index: Option<u32>,
    /// Join a coordinator on another host that runs with `--listen`: a zenoh endpoint
    /// `tcp/HOST:PORT` (needs a build with the feature `zenoh`).
    #[arg(long, value_name = "tcp/HOST:PORT", requires = "token")]
    connect: Option<String>,
    /// The study's shared secret with --connect (the coordinator's --token); frames without
    /// it are refused on both sides.
    #[arg(long, env = "STICKSLIP_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// With --connect: when a study ends, wait up to --connect-timeout for the next
    /// coordinator on the same endpoint instead of exiting (`run --repeat`, several commands
    /// in one job script); exits 0 when none comes.
    #[arg(long, requires = "connect")]
    rejoin: bool,
    /// With --connect: after losing the coordinator without being told to stop (a network
    /// cut, this host or the coordinator stalled past the 3 s link lease, a coordinator
    /// killed and restarted), reconnect as a new session for up to this many seconds
    /// (with --rejoin: at least --connect-timeout); 0 leaves at once.
    #[arg(long, default_value_t = 30, value_name = "SECONDS")]
    grace: u64,
    /// Base directory of the iceoryx2 namespaces [default: `$TMPDIR/stickslip-iox2`].
    #[arg(long)]
    root: Option<PathBuf>,
    /// Exit as soon as this process is no longer our parent (set by a spawning coordinator).
    #[arg(long)]
    coordinator_pid: Option<u32>,
    /// Serve the model of this problem file (its `[model]` table: README, "Your own
    /// simulator") besides the oscillator: the program runs in the file's directory, and the
    /// coordinator admits this worker only to runs of the same model (same declaration and
    /// the same content of the files its command names).
    #[arg(long, value_name = "FILE")]
    model: Option<PathBuf>,
    /// Heartbeat and liveness-check period (ms).
    #[arg(long, default_value_t = 200)]
    heartbeat_ms: u64,
    /// Give up if no coordinator appears within this many seconds.
    #[arg(long, default_value_t = 60)]
    connect_timeout: u64,
}

/// The longest wait a command line accepts, in seconds (a year): longer is no limit, and
/// `Instant` arithmetic overflows near `u64::MAX` seconds.
pub const MAX_WAIT_SECS: u64 = 365 * 86400;

/// A failure, classified for the exit code: bad input (2), an output held by another
/// process (3) or a failed run (1).
#[derive(Debug)]
pub enum CliError {
    /// Invalid input: nothing was computed. Exit code 2.
    Usage(anyhow::Error),
    /// The work itself failed. Exit code 1.
    Run(anyhow::Error),
    /// Another process holds the output (its lock): nothing was touched. Exit code 3.
    Busy(anyhow::Error),
}

impl CliError {
    /// Process exit code.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Usage(_) => 2,
            CliError::Run(_) => 1,
            CliError::Busy(_) => 3,
        }
    }

    /// The error chain.
    pub fn error(&self) -> &anyhow::Error {
        match self {
            CliError::Usage(e) | CliError::Run(e) | CliError::Busy(e) => e,
        }
    }

    /// The message for the user: the chain of causes joined by `: `, each cause once (an
    /// error whose text already includes its source's is not followed by it again).
    pub fn message(&self) -> String {
        let mut out = String::new();
        for cause in self.error().chain() {
            let s = cause.to_string();
            if out.contains(&s) {
                continue;
            }
            if !out.is_empty() {
                out.push_str(": ");
            }
            out.push_str(&s);
        }
        out
    }
}

/// The log subscriber of both binaries: warnings and errors to stderr (`RUST_LOG`
/// overrides), with colour only when stderr is a terminal.
pub fn init_logging() {
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
                // zenoh warns at every failed connection attempt (one a second while a worker
                // waits for its coordinator): its errors only, unless RUST_LOG asks.
                tracing_subscriber::EnvFilter::new("warn,iceoryx2_bb_loggers=error,zenoh=error")
            }),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
}

/// Parses this process's command line as `C`, with every value-taking option accepting a
/// value that starts with `-` and a digit: `--budget -1` is then refused by the option's own
/// parser, naming the option, instead of "unexpected argument '-1'".
pub fn parse_args<C: clap::Parser>() -> C {
    fn negatives(cmd: clap::Command) -> clap::Command {
        cmd.mut_args(|a| {
            if a.get_action().takes_values() && !a.is_positional() {
                a.allow_negative_numbers(true)
            } else {
                a
            }
        })
        .mut_subcommands(negatives)
    }
    let matches = negatives(C::command()).get_matches();
    C::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
}

/// The signal handling both binaries share: installed before anything touches iceoryx2
/// when the command `defers` termination requests to its safe points (the other commands
/// keep the default actions); exits 1 if they cannot be installed.
pub fn install_signals(defers: bool) {
    if defers {
        if let Err(e) = protocol::signals::install() {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}

/// Ends a binary after its command: the error's message and exit code, or, once a
/// termination request arrived, 128 + the signal: a request is never lost, even by a
/// command that finished its work after it (past its last safe point), unless
/// `clean_stop_succeeds` (`worker serve`, whose normal way to stop is SIGTERM).
pub fn exit_with(result: Result<(), CliError>, clean_stop_succeeds: bool) {
    let stopped = protocol::signals::termination_requested();
    match (result, stopped) {
        (Ok(()), None) => {}
        (Ok(()), Some(_)) if clean_stop_succeeds => {}
        (Ok(()), Some(sig)) => {
            eprintln!("stopped by {}", protocol::signals::name(sig));
            std::process::exit(protocol::signals::exit_status(sig));
        }
        (Err(e), stopped) => {
            eprintln!("error: {}", e.message());
            std::process::exit(stopped.map_or(e.exit_code(), protocol::signals::exit_status));
        }
    }
}

/// A usage error (bad input: exit code 2).
pub fn usage(e: impl Into<anyhow::Error>) -> CliError {
    CliError::Usage(e.into())
}

/// Another process holds the output (exit code 3).
pub fn busy(e: impl Into<anyhow::Error>) -> CliError {
    CliError::Busy(e.into())
}

/// A failure of the work itself (exit code 1).
pub fn run_err(e: impl Into<anyhow::Error>) -> CliError {
    CliError::Run(e.into())
}

impl Cli {
    /// Whether this command defers termination signals to its safe points
    /// ([`protocol::signals`]): `serve`, whose loop checks them between messages. The in-process
    /// commands (`eval`, `trace`, `scan`) keep the default actions and end at once.
    pub fn defers_signals(&self) -> bool {
        matches!(self.command, Command::Serve(_))
    }
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Eval(a) => eval(a),
        Command::Trace(a) => trace(a),
        Command::Scan(a) => scan(a),
        Command::Serve(a) => serve(a),
        Command::EvalModel(a) => eval_model(a),
        Command::Guard(a) => std::process::exit(crate::model::command::guard(a.parent, &a.command)),
    }
}

fn eval_model(a: EvalModelArgs) -> Result<(), CliError> {
    use crate::model::command::{CommandModel, CommandOptions, Input, Protocol, Response};
    use crate::model::{evaluate_checked, Spec};
    fn names(v: &[String]) -> Vec<&str> {
        v.iter().map(String::as_str).collect()
    }
    let spec = Spec::new("eval-model", &names(&a.params), &names(&a.outputs)).map_err(usage)?;
    if a.at.len() != spec.params.len() {
        return Err(usage(anyhow::anyhow!(
            "--at gives {} values for {} parameters ({})",
            a.at.len(),
            spec.params.len(),
            spec.params.join(", ")
        )));
    }
    if !(a.timeout > 0.0 && a.timeout <= MAX_WAIT_SECS as f64) {
        return Err(usage(anyhow::anyhow!(
            "--timeout must be a positive number of seconds, at most {MAX_WAIT_SECS}; got {}",
            a.timeout
        )));
    }
    let protocol = if a.one_shot {
        Protocol::OneShot {
            input: a.input_file.map_or(Input::Stdin, Input::File),
            response: a.results_file.map_or(Response::Stdout, Response::File),
        }
    } else {
        Protocol::Persistent
    };
    let dir = match a.dir {
        Some(d) => d,
        None => std::env::current_dir().map_err(run_err)?,
    };
    if !dir.is_dir() {
        return Err(usage(anyhow::anyhow!(
            "--dir {} is not a directory",
            dir.display()
        )));
    }
    let opts = CommandOptions {
        argv: a.command,
        protocol,
        dir,
        guard: std::env::current_exe().ok(),
    };
    let mut model = CommandModel::new(spec, opts).map_err(|e| usage(anyhow::anyhow!(e)))?;
    let timeout = std::time::Duration::from_secs_f64(a.timeout);
    let outputs = evaluate_checked(&mut model, &a.at, Some(timeout))
        .map_err(|f| run_err(anyhow::anyhow!("the evaluation failed: {}", f.message())))?;
    println!(
        "{}",
        outputs_json(crate::model::Model::spec(&model), &a.at, &outputs)
    );
    Ok(())
}

/// `{"params": {NAME: value}, "outputs": {NAME: {"value", "uncertainty"?}}}` of one
/// evaluation.
fn outputs_json(
    spec: &crate::model::Spec,
    at: &[f64],
    outputs: &[crate::model::Output],
) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    for (name, o) in spec.outputs.iter().zip(outputs) {
        let mut v = serde_json::Map::new();
        v.insert("value".into(), o.value.into());
        if let Some(u) = o.uncertainty {
            v.insert("uncertainty".into(), u.into());
        }
        out.insert(name.clone(), serde_json::Value::Object(v));
    }
    let mut params = serde_json::Map::new();
    for (name, x) in spec.params.iter().zip(at) {
        params.insert(name.clone(), (*x).into());
    }
    serde_json::json!({ "params": params, "outputs": out })
}

/// Makes the in-process model of a worker binary of the user's own ([`crate::model::serve_model`]).
pub type MakeModel = std::sync::Arc<dyn Fn() -> Box<dyn crate::model::Model> + Send + Sync>;

fn serve(a: ServeArgs) -> Result<(), CliError> {
    serve_with(a, None)
}

/// The model source of `worker serve --model FILE` (`own`: the in-process model of a
/// worker binary of the user's own, which FILE must name).
fn model_source(
    path: &Path,
    own: Option<MakeModel>,
) -> Result<crate::serve::ModelSource, CliError> {
    use crate::model::file::{ModelFile, Runs};
    let file = ModelFile::read(path)
        .map_err(usage)?
        .ok_or_else(|| usage(anyhow::anyhow!("{} has no [model] table", path.display())))?;
    tracing::info!(model = %file.id.name, fingerprint = %format!("{:016x}", file.id.fingerprint), "serving a model");
    match (&file.runs, own) {
        (Runs::Command(_), None) => {
            let guard = std::env::current_exe().ok();
            Ok(crate::serve::ModelSource::new(file.id.clone(), move || {
                file.model(guard.clone())
                    .map(|m| Box::new(m) as Box<dyn crate::model::Model>)
            }))
        }
        (Runs::Worker(bin), None) => Err(usage(anyhow::anyhow!(
            "{}: model {} is served by its own worker binary: run `{} serve --model {} …` \
             instead of `worker serve`",
            path.display(),
            file.spec.name,
            bin.display(),
            path.display()
        ))),
        (Runs::Command(_), Some(_)) => Err(usage(anyhow::anyhow!(
            "{}: its [model] runs a command; this binary serves its own model (a [model] table \
             with worker = \"…\" names it)",
            path.display()
        ))),
        (Runs::Worker(bin), Some(make)) => {
            let mine = make();
            let spec = mine.spec();
            if spec.params != file.spec.params || spec.outputs != file.spec.outputs {
                return Err(usage(anyhow::anyhow!(
                    "{}: worker = {} declares parameters ({}) and outputs ({}), but this binary's \
                     model takes ({}) and gives ({}): the file names another binary",
                    path.display(),
                    bin.display(),
                    file.spec.params.join(", "),
                    file.spec.outputs.join(", "),
                    spec.params.join(", "),
                    spec.outputs.join(", ")
                )));
            }
            Ok(crate::serve::ModelSource::new(file.id.clone(), move || {
                Ok(make())
            }))
        }
    }
}

/// A worker binary of the user's own: `serve` (as `worker serve`, its model in-process),
/// `describe` (the declaration, as JSON), `eval --at` (one point, as JSON).
#[derive(Debug, Parser)]
#[command(
    about = "A worker of a model of your own (built with worker::model::serve_model): the \
             coordinator starts it as `BIN serve --model FILE …` for a problem file whose [model] \
             table says worker = \"BIN\"",
    long_about = None
)]
struct OwnCli {
    #[command(subcommand)]
    command: OwnCommand,
}

#[derive(Debug, Subcommand)]
enum OwnCommand {
    /// Run as a worker process of a study, the model evaluated in this process (the options
    /// of `worker serve`; --model FILE is required: it gives the model's identity).
    Serve(ServeArgs),
    /// Print the model's declaration as JSON: {"name", "params", "outputs"}.
    Describe,
    /// Evaluate the model at one point and print the outputs as JSON.
    Eval {
        /// The point: one value per parameter, in the declared order, comma-separated.
        #[arg(long, value_delimiter = ',', required = true)]
        at: Vec<f64>,
    },
}

/// The `main` of a worker binary of the user's own (see [`crate::model::serve_model`]).
pub fn own_model_main(make: MakeModel) -> ! {
    init_logging();
    let cli: OwnCli = parse_args();
    install_signals(matches!(cli.command, OwnCommand::Serve(_)));
    let result = match cli.command {
        OwnCommand::Serve(a) => {
            if a.model.is_none() {
                Err(usage(anyhow::anyhow!(
                    "serve needs --model FILE: the problem file that names this binary (worker = \
                     \"…\") gives the model's identity, which the coordinator checks"
                )))
            } else {
                serve_with(a, Some(make))
            }
        }
        OwnCommand::Describe => {
            let m = make();
            let spec = m.spec();
            println!(
                "{}",
                serde_json::json!({"name": spec.name, "params": spec.params, "outputs": spec.outputs})
            );
            Ok(())
        }
        OwnCommand::Eval { at } => {
            let mut m = make();
            match crate::model::evaluate_checked(m.as_mut(), &at, None) {
                Ok(outputs) => {
                    println!("{}", outputs_json(m.spec(), &at, &outputs));
                    Ok(())
                }
                Err(f) => Err(run_err(anyhow::anyhow!(f.message()))),
            }
        }
    };
    exit_with(result, true);
    std::process::exit(0)
}

fn serve_with(a: ServeArgs, own: Option<MakeModel>) -> Result<(), CliError> {
    let mut o = crate::serve::ServeOptions::new(
        &a.study,
        a.index.unwrap_or(0),
        a.root.unwrap_or_else(protocol::transport::default_root),
    );
    if let Some(endpoint) = &a.connect {
        if !protocol::transport::remote::AVAILABLE {
            return Err(usage(protocol::transport::TransportError::NoZenoh));
        }
        let token = a.token.as_deref().unwrap_or_default();
        o.connect = Some(protocol::transport::RemoteOptions::new(endpoint, token).map_err(usage)?);
    }
    o.coordinator_pid = a.coordinator_pid;
    if let Some(path) = &a.model {
        o.model = Some(model_source(path, own)?);
    }
    if !(10..=60_000).contains(&a.heartbeat_ms) {
        return Err(usage(anyhow::anyhow!(
            "--heartbeat-ms {} must lie in [10, 60000]",
            a.heartbeat_ms
        )));
    }
    for (flag, v) in [
        ("--connect-timeout", a.connect_timeout),
        ("--grace", a.grace),
    ] {
        if v > MAX_WAIT_SECS {
            return Err(usage(anyhow::anyhow!(
                "{flag} {v} exceeds the limit of {MAX_WAIT_SECS} s (a year)"
            )));
        }
    }
    o.heartbeat = std::time::Duration::from_millis(a.heartbeat_ms);
    o.connect_timeout = std::time::Duration::from_secs(a.connect_timeout);
    protocol::transport::Namespace::new(&o.study, &o.root).map_err(usage)?;
    use crate::serve::{ExitReason, ServeError};
    use protocol::transport::TransportError;
    use std::time::Duration;
    let remote = o.connect.is_some();
    let grace = Duration::from_secs(if a.rejoin {
        a.grace.max(a.connect_timeout)
    } else {
        a.grace
    });
    let first_timeout = o.connect_timeout;
    // Sessions served; whether the last one ended in a loss (we are reconnecting within the
    // grace) and whether any coordinator ever answered us.
    let (mut sessions, mut after_loss, mut answered) = (0usize, false, false);
    loop {
        let reason = match crate::serve::serve(&o) {
            Ok(r) => r,
            // Nothing listening any more after a study we served: the job is over.
            Err(ServeError::Transport(TransportError::Unreachable { .. })) if sessions > 0 => {
                ExitReason::NeverConnected
            }
            Err(e @ ServeError::Transport(TransportError::IndexInUse { .. })) => {
                return Err(usage(e))
            }
            Err(e) => return Err(run_err(e)),
        };
        answered |= !matches!(reason, ExitReason::Unanswered | ExitReason::NeverConnected);
        match reason {
            ExitReason::NeverConnected if after_loss && !answered => {
                return Err(run_err(anyhow::anyhow!(
                    "the coordinator of study '{}' never answered this worker and is gone \
                     (not back within {} s): its frames were refused, most likely for a wrong \
                     --token (the coordinator logs \"refused a frame\")",
                    o.study,
                    grace.as_secs()
                )))
            }
            ExitReason::NeverConnected if after_loss => {
                tracing::warn!(
                    grace = grace.as_secs(),
                    "the coordinator did not come back within the grace period: leaving"
                );
                return Ok(());
            }
            ExitReason::NeverConnected if sessions > 0 => {
                tracing::info!(sessions, "no further coordinator: leaving");
                return Ok(());
            }
            ExitReason::NeverConnected => {
                return Err(run_err(anyhow::anyhow!(
                    "no coordinator appeared in study '{}' within {} s",
                    o.study,
                    first_timeout.as_secs()
                )))
            }
            // A spawned worker asked to stop mid-evaluation (its study ended, failed or was
            // stopped; its coordinator reaps it) just goes; a worker started by hand, local
            // or remote, says why, since it may have been given up on.
            ExitReason::LeftBusy if a.coordinator_pid.is_some() => {
                tracing::info!("asked to stop during an evaluation: abandoning it");
                return Ok(());
            }
            ExitReason::LeftBusy => {
                return Err(run_err(anyhow::anyhow!(
                    "the coordinator asked this worker to stop while an evaluation was still \
                     running (the study was stopped or failed, or the coordinator gave up on a \
                     task that took too long): exiting, since the evaluation cannot be stopped"
                )))
            }
            ExitReason::Shutdown if a.rejoin => {
                sessions += 1;
                after_loss = false;
                o.connect_timeout = first_timeout;
                tracing::info!(sessions, "study over: waiting for the next coordinator");
            }
            ExitReason::CoordinatorGone | ExitReason::Unanswered if remote && !grace.is_zero() => {
                sessions += 1;
                after_loss = true;
                o.connect_timeout = grace;
                if reason == ExitReason::Unanswered {
                    tracing::warn!(
                        "the coordinator went away without ever answering this worker: if it \
                         had work, check --token and --study"
                    );
                }
                tracing::warn!(
                    grace = grace.as_secs(),
                    "lost the coordinator (the link to it, or the coordinator itself): \
                     reconnecting as a new session"
                );
            }
            ExitReason::Unanswered => {
                return Err(run_err(anyhow::anyhow!(
                    "the coordinator of study '{}' went away without ever answering this \
                     worker: its frames were refused, most likely for a wrong --token",
                    o.study
                )))
            }
            _ => return Ok(()),
        }
        // Let a finishing coordinator close its endpoint, so as not to join it on its way
        // out.
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// Writes a whole file or nothing: a temporary file in the same directory, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .with_context(|| format!("{} is not a file path", path.display()))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let res = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res.with_context(|| format!("writing {}", path.display()))
}
