//! The messages exchanged between the coordinator and the workers.
//!
//! These are wire types: changing a field changes the format, so every change bumps
//! [`crate::PROTOCOL_VERSION`] and the fixed byte vectors of `codec.rs`.

use serde::{Deserialize, Serialize};

/// Everything that crosses the bus.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Message {
    /// A worker announces itself once its ports exist (repeated until it hears from the
    /// coordinator, since a notification sent before the other side listens is lost).
    Hello(Hello),
    /// The coordinator hands a worker one evaluation.
    Task(Task),
    /// A worker returns the outcome of one task.
    Result(TaskResult),
    /// A worker is alive.
    Heartbeat(Heartbeat),
    /// The coordinator asks a worker to exit.
    Shutdown,
}

/// A worker's self-description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    /// Index of the worker within its study (its task channel).
    pub worker_id: u32,
    /// Operating-system process id.
    pub pid: u32,
    /// The protocol version the worker speaks (also checked in the envelope).
    pub protocol: u16,
    /// What the worker can do.
    pub capabilities: Capabilities,
}

/// What a worker can evaluate.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Capabilities {
    /// Sticking time and largest Lyapunov exponent.
    pub lle: bool,
    /// Full Lyapunov spectrum.
    pub spectrum: bool,
    /// Tasks the worker accepts in its buffer at once.
    pub max_in_flight: u32,
    /// The model it serves besides the oscillator (`worker serve --model`, or a Rust model's
    /// own worker binary); `None`: the oscillator only.
    pub model: Option<ModelId>,
}

/// Which model a task is for: its name and a fingerprint of its declaration (parameters,
/// outputs, command line and the content of the files it names, or a user's version
/// string), so that a worker serving another model, or another version of it, refuses the
/// task instead of computing something else.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ModelId {
    /// The model's name.
    pub name: String,
    /// FNV-1a 64 of its declaration.
    pub fingerprint: u64,
}

/// One evaluation request. Workers are stateless: this is all they need.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Task {
    /// Identifier chosen by the coordinator, unique within a study.
    pub task_id: u64,
    /// 1 for the first dispatch, incremented on every re-dispatch.
    pub attempt: u32,
    /// What to evaluate.
    pub job: Job,
}

/// What a task evaluates.
// The oscillator's variant is the large one and the common one: boxing it would allocate
// for every task to spare the rarer model tasks a few hundred bytes.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Job {
    /// The built-in friction oscillator (docs/methods.md §1).
    Oscillator {
        /// The full parameter set.
        params: Params,
        /// The evaluation settings.
        settings: EvalSettings,
    },
    /// Any other model, by identity: a parameter vector in the model's declared order.
    Model {
        /// The model.
        model: ModelId,
        /// One value per declared parameter.
        params: Vec<f64>,
        /// Time the evaluation may take (ms): past it the worker kills the program and
        /// reports a failed evaluation (the coordinator sets it below its task timeout, so
        /// that a hung program costs one evaluation, not the worker).
        timeout_ms: u64,
    },
}

/// Model parameters (docs/methods.md §1), every one explicit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// Mass `M`.
    pub m: f64,
    /// Belt velocity `V0`.
    pub v0: f64,
    /// Damping `D`.
    pub d: f64,
    /// Static friction coefficient `μs`.
    pub mu_s: f64,
    /// Stribeck velocity `Vs`.
    pub vs: f64,
    /// Forcing amplitude `U0`.
    pub u0: f64,
    /// Normal load `N0`.
    pub n0: f64,
    /// Bristle stiffness `σ0`.
    pub sigma0: f64,
    /// Bristle damping `σ1`.
    pub sigma1: f64,
    /// Viscous friction `σ2`.
    pub sigma2: f64,
    /// Forcing frequency `Ω`.
    pub omega: f64,
    /// Cubic stiffness `K1`.
    pub k1: f64,
    /// Linear stiffness `K2`.
    pub k2: f64,
    /// Kinetic friction coefficient `μk`.
    pub mu_k: f64,
    /// Bristle-deflection convention.
    pub z: ZConvention,
}

/// Bristle-deflection convention.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ZConvention {
    /// `z_max = g(V_R)/σ0`, `z_ba = ratio · z_max`.
    SteadyState {
        /// `z_ba / z_max`.
        ratio: f64,
    },
    /// Constant deflections.
    Constant {
        /// Maximal deflection.
        z_max: f64,
        /// Break-away deflection.
        z_ba: f64,
    },
}

/// Evaluation settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EvalSettings {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// Largest step.
    pub h_max: f64,
    /// Step budget.
    pub max_steps: u64,
    /// Sticking window start.
    pub window_start: f64,
    /// Sticking window end.
    pub window_end: f64,
    /// Sticking threshold on `|V_R|`.
    pub threshold: f64,
    /// Sub-intervals of the event search per step.
    pub root_subdivisions: u32,
    /// Absolute time tolerance of located events.
    pub root_tolerance: f64,
    /// Lyapunov estimate, if requested.
    pub lyapunov: Option<LyapunovSettings>,
}

/// Lyapunov-estimate settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LyapunovSettings {
    /// All exponents (`true`) or the largest only.
    pub spectrum: bool,
    /// Estimator of the linearised dynamics.
    pub method: LyapunovMethod,
    /// Transient (s).
    pub t_transient: f64,
    /// Longest averaging time (s).
    pub t_average: f64,
    /// Blocks of the averaging time.
    pub blocks: u32,
    /// Early stop: `(min_blocks, confidence)`.
    pub early_stop: Option<(u32, f64)>,
    /// Re-orthonormalisation growth factor.
    pub max_growth: f64,
    /// Step-size control on the reference only (`true`) or on every component.
    pub control_reference_only: bool,
}

/// Estimator of the linearised dynamics in a Lyapunov estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum LyapunovMethod {
    /// Perturbed trajectories along the frame, perturbation size `delta`.
    Perturbation {
        /// Euclidean size of the perturbation.
        delta: f64,
    },
    /// Exact variational equations.
    Tangent,
    /// The paper's estimator: fixed-step map, Jacobian along the coordinate axes.
    AxisJacobian {
        /// Perturbation of every component.
        delta: f64,
        /// Map step (s).
        step: f64,
    },
}

/// The outcome of one task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskResult {
    /// Task identifier.
    pub task_id: u64,
    /// Attempt this result answers.
    pub attempt: u32,
    /// Worker that computed it.
    pub worker_id: u32,
    /// Values or a typed error.
    pub outcome: Outcome,
    /// Wall-clock time of the evaluation (s).
    pub seconds: f64,
    /// Integrator work.
    pub stats: StepStats,
}

/// Values or error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Outcome {
    /// The oscillator's evaluation succeeded.
    Values(Values),
    /// The evaluation failed.
    Failed(TaskError),
    /// A model's evaluation succeeded: one output per declared output, in order.
    Outputs(Vec<OutputValue>),
}

/// One output of a model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OutputValue {
    /// The value.
    pub value: f64,
    /// Its standard error, if the model gives one.
    pub uncertainty: Option<f64>,
}

/// The quantities of interest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Values {
    /// Sticking time (s).
    pub sticking_time: f64,
    /// Lyapunov estimate, if requested.
    pub lyapunov: Option<Lyapunov>,
}

/// A Lyapunov estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lyapunov {
    /// Exponents, largest first.
    pub exponents: Vec<f64>,
    /// Standard error of each exponent.
    pub uncertainty: Vec<f64>,
    /// Averaging time used (s).
    pub t_averaged: f64,
}

/// Why a task failed on the worker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskError {
    /// Class of the failure.
    pub kind: TaskErrorKind,
    /// Human-readable detail.
    pub message: String,
}

/// Classes of task failures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TaskErrorKind {
    /// The parameters broke a rule of the model.
    InvalidParams,
    /// The settings are out of range.
    InvalidSettings,
    /// The integration failed (step size, step budget, non-finite state).
    Integration,
    /// The worker does not support what was asked (another model, or none).
    Unsupported,
    /// A model (or its program) failed: it reported an error, exited or crashed.
    Model,
    /// A model's program gave no answer in the time allowed and was killed.
    Timeout,
    /// A model's answer was not one: garbage, a wrong id, a missing or non-finite output.
    BadAnswer,
}

/// Integrator work counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct StepStats {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Right-hand-side calls.
    pub rhs_calls: u64,
}

/// A worker's periodic sign of life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Heartbeat {
    /// Worker index.
    pub worker_id: u32,
    /// Tasks received and not yet answered.
    pub in_flight: u32,
    /// Tasks answered since the worker started.
    pub completed: u64,
}
