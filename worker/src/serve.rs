//! The worker process: receives tasks over the bus (iceoryx2 on the coordinator's host, or
//! zenoh from another host), evaluates them on a second thread, and sends results, hellos and
//! heartbeats back; exits on a shutdown message, on SIGTERM or SIGINT, and soon after the
//! coordinator dies.

use crate::model::Model;
use crate::wire::run_task;
use crate::wire::Served;
use protocol::messages::{Capabilities, Heartbeat, Hello, Message, ModelId, Task};
use protocol::transport::{Namespace, RemoteOptions, ResultLink, TransportError, Wake, WorkerBus};
use protocol::PROTOCOL_VERSION;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// How a worker process is run.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Study id (namespace).
    pub study: String,
    /// Worker index within the study.
    pub index: u32,
    /// Base directory of the iceoryx2 namespaces.
    pub root: PathBuf,
    /// The coordinator's process id when it spawned this worker: the worker exits as soon as
    /// its parent is no longer that process.
    pub coordinator_pid: Option<u32>,
    /// Period of heartbeats and liveness checks.
    pub heartbeat: Duration,
    /// How long to wait for a coordinator that has not appeared yet.
    pub connect_timeout: Duration,
    /// Tasks accepted in the buffer at once (announced to the coordinator).
    pub max_in_flight: u32,
    /// Join a coordinator on another host over zenoh instead of the local iceoryx2
    /// namespace (`index` and `root` are then unused: the coordinator assigns the index).
    pub connect: Option<RemoteOptions>,
    /// The model served besides the oscillator.
    pub model: Option<ModelSource>,
}

/// A model a worker serves: its identity, and how to make it (anew for each session, on the
/// evaluation thread).
#[derive(Clone)]
pub struct ModelSource {
    /// The identity announced in the hello and required of every task.
    pub id: ModelId,
    make: Arc<dyn Fn() -> Result<Box<dyn Model>, String> + Send + Sync>,
}

impl ModelSource {
    /// A source of models made by `make`, announced as `id`.
    pub fn new(
        id: ModelId,
        make: impl Fn() -> Result<Box<dyn Model>, String> + Send + Sync + 'static,
    ) -> Self {
        Self {
            id,
            make: Arc::new(make),
        }
    }
}

impl std::fmt::Debug for ModelSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ModelSource").field("id", &self.id).finish()
    }
}

impl ServeOptions {
    /// Defaults for worker `index` of study `study`.
    pub fn new(study: &str, index: u32, root: PathBuf) -> Self {
        Self {
            study: study.to_owned(),
            index,
            root,
            coordinator_pid: None,
            heartbeat: Duration::from_millis(200),
            connect_timeout: Duration::from_secs(60),
            max_in_flight: 2,
            connect: None,
            model: None,
        }
    }
}

/// Why the worker stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExitReason {
    /// The coordinator sent a shutdown message.
    Shutdown,
    /// SIGTERM or SIGINT.
    Terminated,
    /// The coordinator died or went away (for a remote worker: its link was lost, or the
    /// coordinator ended without telling us).
    CoordinatorGone,
    /// A remote coordinator went away without ever having answered us (no task, no
    /// shutdown): our frames were refused, most likely for a wrong `--token`.
    Unanswered,
    /// No coordinator appeared within the connect timeout.
    NeverConnected,
    /// The coordinator asked us to stop while an evaluation was still running (it gave up on
    /// a task that hangs): the process must exit, since the evaluation thread cannot be
    /// stopped (no `--rejoin`; the exit code is 1).
    LeftBusy,
}

/// Why the worker could not run.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The bus could not be set up or used.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The evaluation thread could not start.
    #[error("evaluation thread failed to start: {0}")]
    EvalThread(String),
}

/// Counters shared by the control and evaluation threads.
#[derive(Default)]
struct Counters {
    in_flight: AtomicU32,
    completed: AtomicU64,
    /// Set when the coordinator is gone: tasks still queued for the evaluation thread are
    /// dropped unevaluated (their results would go nowhere).
    abandon: AtomicBool,
}

/// Runs the worker until it has a reason to stop. A worker that was the namespace's last
/// process (no live node, no coordinator holding the owner lock) removes the namespace's
/// files on its way out, as a coordinator does at its end.
pub fn serve(opts: &ServeOptions) -> Result<ExitReason, ServeError> {
    if let Some(remote) = &opts.connect {
        let bus = match WorkerBus::connect(remote, &opts.study, opts.connect_timeout) {
            Ok(b) => b,
            Err(TransportError::Interrupted) => return Ok(ExitReason::Terminated),
            Err(e) => return Err(e.into()),
        };
        return serve_on(opts, bus);
    }
    let ns = Namespace::new(&opts.study, &opts.root)?;
    let reason = WorkerBus::open(&ns, opts.index)
        .map_err(ServeError::from)
        .and_then(|bus| serve_on(opts, bus));
    // The last process of the namespace cleans it up. Our own nodes (the loop's, and the
    // evaluation thread's, which may be mid-evaluation) go with this process and are not
    // waited for: a worker whose coordinator died exits within a heartbeat.
    let own = [
        format!("worker-{}", opts.index),
        format!("worker-{}-eval", opts.index),
    ];
    let last = !ns
        .nodes()
        .iter()
        .any(|(name, alive)| *alive && !own.contains(name));
    if last && ns.owner_alive() != Some(true) {
        ns.remove_leftovers();
    }
    reason
}

fn serve_on(opts: &ServeOptions, bus: WorkerBus) -> Result<ExitReason, ServeError> {
    let counters = Arc::new(Counters::default());
    let (tasks, evaluator) = spawn_evaluator(
        bus.result_link(),
        opts.index,
        opts.model.clone(),
        counters.clone(),
    )?;
    let reason = serve_loop(opts, &bus, &tasks, &counters)?;
    let busy = counters.in_flight.load(Ordering::SeqCst) > 0;
    let reason = match reason {
        ExitReason::Shutdown if busy => {
            tracing::warn!("asked to stop with an evaluation still running");
            ExitReason::LeftBusy
        }
        // A remote coordinator is gone (a lost link, a killed coordinator) while we evaluate:
        // finish what we hold (its results go nowhere), then leave or rejoin with a clean
        // slate. A local worker exits, which ends its evaluation with it.
        r @ (ExitReason::CoordinatorGone | ExitReason::Unanswered)
            if busy && bus.namespace().is_none() =>
        {
            counters.abandon.store(true, Ordering::SeqCst);
            drop(tasks);
            tracing::info!("coordinator gone: finishing the evaluation in hand first");
            loop {
                if evaluator.is_finished() {
                    break r;
                }
                if bus.wait(Duration::from_millis(100))? == Wake::Terminate {
                    break ExitReason::Terminated;
                }
            }
        }
        r => r,
    };
    tracing::info!(
        ?reason,
        completed = counters.completed.load(Ordering::SeqCst),
        "worker stops"
    );
    Ok(reason)
}

/// The control loop: tasks to the evaluation thread, hellos and heartbeats out, and the
/// coordinator's liveness; returns why it ended.
fn serve_loop(
    opts: &ServeOptions,
    bus: &WorkerBus,
    tasks: &mpsc::Sender<Task>,
    counters: &Counters,
) -> Result<ExitReason, ServeError> {
    let hello = Message::Hello(Hello {
        worker_id: opts.index,
        pid: std::process::id(),
        protocol: PROTOCOL_VERSION,
        capabilities: Capabilities {
            lle: true,
            spectrum: true,
            max_in_flight: opts.max_in_flight,
            model: opts.model.as_ref().map(|m| m.id.clone()),
        },
    });
    // All ports exist now: announce.
    bus.send(&hello)?;
    tracing::info!(worker = %bus.label(), pid = std::process::id(), "worker ready");

    let started = Instant::now();
    let remote = bus.namespace().is_none();
    // Gone, for a remote worker that the coordinator never answered, says why.
    let gone = |heard: bool| {
        if remote && !heard {
            ExitReason::Unanswered
        } else {
            ExitReason::CoordinatorGone
        }
    };
    let mut heard_from_coordinator = false;
    let mut seen_coordinator = false;
    let mut warned_unheard = false;
    let mut rejected: u64 = 0;
    let mut last_beat = Instant::now();
    loop {
        if bus.wait(opts.heartbeat)? == Wake::Terminate {
            return Ok(ExitReason::Terminated);
        }
        let mut shutdown = false;
        bus.drain(|frame| match frame {
            Ok(Message::Task(t)) => {
                heard_from_coordinator = true;
                counters.in_flight.fetch_add(1, Ordering::SeqCst);
                // The evaluation thread outlives this loop; a send fails only if it died,
                // and then the process is about to exit anyway.
                let _ = tasks.send(t);
            }
            Ok(Message::Shutdown) => {
                heard_from_coordinator = true;
                shutdown = true
            }
            Ok(other) => tracing::warn!(?other, "unexpected message on the task channel"),
            Err(e) => {
                rejected += 1;
                // The first few, then every power of two: a flood cannot flood the log.
                if rejected <= 4 || rejected.is_power_of_two() {
                    tracing::error!(worker = %bus.label(), rejected, "rejected frame: {e}");
                }
            }
        })?;
        if shutdown {
            return Ok(ExitReason::Shutdown);
        }
        if last_beat.elapsed() >= opts.heartbeat {
            last_beat = Instant::now();
            let msg = if heard_from_coordinator {
                Message::Heartbeat(Heartbeat {
                    worker_id: opts.index,
                    in_flight: counters.in_flight.load(Ordering::SeqCst),
                    completed: counters.completed.load(Ordering::SeqCst),
                })
            } else {
                // Repeated until the coordinator answers: a hello sent before it listened
                // is lost.
                hello.clone()
            };
            bus.send(&msg)?;
            if let Some(pid) = opts.coordinator_pid {
                if std::os::unix::process::parent_id() != pid {
                    return Ok(ExitReason::CoordinatorGone);
                }
            }
            if bus.coordinator_gone() {
                // Seen and gone, however briefly: this session of ours is written off.
                return Ok(gone(heard_from_coordinator));
            }
            let alive = bus.coordinator_alive();
            if alive {
                seen_coordinator = true;
                if !heard_from_coordinator
                    && !warned_unheard
                    && started.elapsed() > opts.connect_timeout
                {
                    // Normal when the study has no work for us; a refused token looks the
                    // same from here (the coordinator says nothing to a refused session).
                    warned_unheard = true;
                    tracing::warn!(
                        worker = %bus.label(),
                        "no task from the coordinator yet: if it has work, check --token and \
                         --study"
                    );
                }
            } else if seen_coordinator {
                return Ok(gone(heard_from_coordinator));
            } else if started.elapsed() > opts.connect_timeout {
                return Ok(ExitReason::NeverConnected);
            }
        }
    }
}

/// Starts the evaluation thread, which owns its own results publisher; returns once that
/// publisher exists.
fn spawn_evaluator(
    link: ResultLink,
    index: u32,
    source: Option<ModelSource>,
    counters: Arc<Counters>,
) -> Result<(mpsc::Sender<Task>, std::thread::JoinHandle<()>), ServeError> {
    let (task_tx, task_rx) = mpsc::channel::<Task>();
    let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
    let handle = std::thread::Builder::new()
        .name(format!("eval-{index}"))
        .spawn(move || {
            let mut model = match source.as_ref().map(|s| (s.make)()).transpose() {
                Ok(m) => m,
                Err(e) => {
                    let _ = ready_tx.send(Err(format!("the model cannot be made: {e}")));
                    return;
                }
            };
            let sender = match link.open() {
                Ok(s) => {
                    let _ = ready_tx.send(Ok(()));
                    s
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e.to_string()));
                    return;
                }
            };
            for task in task_rx {
                if counters.abandon.load(Ordering::SeqCst) {
                    counters.in_flight.fetch_sub(1, Ordering::SeqCst);
                    continue;
                }
                // A panic here would leave the task held forever: die instead, so that the
                // coordinator sees the death and re-dispatches (or gives up after three).
                let served = source.as_ref().zip(model.as_mut()).map(|(s, m)| Served {
                    id: &s.id,
                    model: m.as_mut(),
                });
                let run = std::panic::AssertUnwindSafe(|| run_task(&task, index, served));
                let Ok(result) = std::panic::catch_unwind(run) else {
                    tracing::error!(task = task.task_id, "evaluation panicked; exiting");
                    std::process::exit(70);
                };
                // The evaluation is over: no longer in flight, whatever the send does.
                counters.in_flight.fetch_sub(1, Ordering::SeqCst);
                counters.completed.fetch_add(1, Ordering::SeqCst);
                if let Err(e) = sender.send(&Message::Result(result)) {
                    tracing::error!(task = task.task_id, "cannot send result: {e}");
                }
            }
        })
        .map_err(|e| ServeError::EvalThread(e.to_string()))?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok((task_tx, handle)),
        Ok(Err(e)) => Err(ServeError::EvalThread(e)),
        Err(_) => Err(ServeError::EvalThread("exited before start".into())),
    }
}
