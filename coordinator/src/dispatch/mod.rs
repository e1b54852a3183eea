//! Fault-tolerant dispatch of evaluations to worker processes.
//!
//! [`Ledger`] is the pure bookkeeping — which worker holds which task, attempts, strikes,
//! timeouts, duplicate and stale results — and is unit-tested without processes.
//! [`Dispatcher`] drives it: it spawns and respawns local workers, talks over the bus (to local
//! and, when listening, remote workers alike), reaps children, watches heartbeats and the
//! liveness the bus reports (iceoryx2 nodes, zenoh connections), and kills hung workers.

use protocol::messages::{Message, Outcome};
use protocol::transport::{
    CoordinatorBus, FrameError, Namespace, RemoteOptions, TransportError, Wake,
};
use protocol::PROTOCOL_VERSION;
use std::collections::HashMap;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

mod ledger;

pub use ledger::{Completion, FailReason, Job, Ledger, LedgerLimits, Sweep};

/// How the dispatcher runs its workers.
#[derive(Debug, Clone)]
pub struct DispatchConfig {
    /// Local workers to spawn (0: only accept workers started separately).
    pub spawn: usize,
    /// The `worker` executable.
    pub worker_bin: PathBuf,
    /// Bookkeeping limits.
    pub limits: LedgerLimits,
    /// Housekeeping period.
    pub tick: Duration,
    /// Heartbeat period asked of spawned workers.
    pub worker_heartbeat: Duration,
    /// Respawns allowed in total before the dispatcher stops replacing dead workers.
    pub max_respawns: usize,
    /// Also accept workers on other hosts at this zenoh endpoint.
    pub listen: Option<RemoteOptions>,
    /// The model this run evaluates besides the oscillator: only workers that serve it (and
    /// announce it in their hello) are admitted; `None` admits the oscillator's workers only.
    pub model: Option<protocol::messages::ModelId>,
    /// Extra arguments of every spawned `worker serve` (`--model FILE` for a model).
    pub worker_args: Vec<std::ffi::OsString>,
}

impl DispatchConfig {
    /// Workers of the model of the problem file `path`: only workers that serve it are
    /// admitted, and spawned ones are started with `--model PATH`; a model of a worker binary
    /// of the user's own is served by that binary.
    pub fn serve_model(&mut self, model: &worker::model::file::ModelFile, path: &std::path::Path) {
        self.model = Some(model.id.clone());
        self.worker_args = vec!["--model".into(), path.as_os_str().to_owned()];
        if let worker::model::file::Runs::Worker(bin) = &model.runs {
            self.worker_bin = bin.clone();
        }
    }

    /// Defaults: `spawn` local workers of `worker_bin`.
    pub fn new(spawn: usize, worker_bin: PathBuf) -> Self {
        Self {
            spawn,
            worker_bin,
            limits: LedgerLimits::default(),
            tick: Duration::from_millis(100),
            worker_heartbeat: Duration::from_millis(200),
            max_respawns: 50 + 20 * spawn,
            listen: None,
            model: None,
            worker_args: Vec::new(),
        }
    }
}

/// Dispatcher failures.
#[derive(Debug, thiserror::Error)]
pub enum DispatchError {
    /// The bus failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// A worker process could not be started.
    #[error("cannot start worker {index} ({bin}): {source}")]
    Spawn {
        /// Worker index.
        index: u32,
        /// Executable.
        bin: String,
        /// OS error.
        source: std::io::Error,
    },
    /// SIGTERM or SIGINT.
    #[error("terminated by signal")]
    Terminated,
    /// Spawned workers keep exiting on their own before they ever report ready: the worker
    /// binary cannot serve (wrong binary, missing library, bad arguments).
    #[error(
        "worker processes of {bin} exited {times} times in a row before reporting ready (last: \
         {status}); check --worker-bin"
    )]
    CrashLoop {
        /// Executable.
        bin: String,
        /// Consecutive early exits.
        times: usize,
        /// The last exit status.
        status: String,
    },
}

/// Consecutive exits before `hello` after which the dispatcher stops respawning.
pub const CRASH_LOOP_EXITS: usize = 5;

/// Drives the ledger with real processes over the bus.
pub struct Dispatcher {
    bus: CoordinatorBus,
    cfg: DispatchConfig,
    ledger: Ledger,
    children: HashMap<u32, Child>,
    respawns: usize,
    /// Consecutive workers that exited by themselves before their `hello`.
    early_exits: usize,
    last_tick: Instant,
    rejected_frames: u64,
    /// Workers refused for serving another model (logged once each).
    misfits: std::collections::HashSet<u32>,
}

impl Dispatcher {
    /// Opens the bus (cleaning stale resources of crashed runs) and spawns the local workers.
    pub fn start(ns: &Namespace, cfg: DispatchConfig) -> Result<Self, DispatchError> {
        let bus =
            CoordinatorBus::open_with(ns, protocol::transport::MAX_WORKERS, cfg.listen.as_ref())?;
        let mut d = Self {
            bus,
            ledger: Ledger::new(cfg.limits),
            cfg,
            children: HashMap::new(),
            respawns: 0,
            early_exits: 0,
            last_tick: Instant::now(),
            rejected_frames: 0,
            misfits: std::collections::HashSet::new(),
        };
        for i in 0..d.cfg.spawn as u32 {
            d.spawn(i)?;
        }
        Ok(d)
    }

    fn spawn(&mut self, index: u32) -> Result<(), DispatchError> {
        let ns = self.bus.namespace();
        let root = ns.root_base().to_path_buf();
        let child = Command::new(&self.cfg.worker_bin)
            .arg("serve")
            .args(["--study", ns.study()])
            .args(["--index", &index.to_string()])
            .arg("--root")
            .arg(&root)
            .args(["--coordinator-pid", &std::process::id().to_string()])
            .args([
                "--heartbeat-ms",
                &self.cfg.worker_heartbeat.as_millis().to_string(),
            ])
            .args(&self.cfg.worker_args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .spawn()
            .map_err(|source| DispatchError::Spawn {
                index,
                bin: self.cfg.worker_bin.display().to_string(),
                source,
            })?;
        tracing::debug!(index, pid = child.id(), "spawned worker");
        self.children.insert(index, child);
        self.ledger.expect(index, Instant::now());
        Ok(())
    }

    /// Queues a job.
    pub fn submit(&mut self, job: Job) {
        self.ledger.submit(job);
    }

    /// Jobs submitted and not finished.
    pub fn outstanding(&self) -> usize {
        self.ledger.outstanding()
    }

    /// Workers ready for tasks.
    pub fn live_workers(&self) -> usize {
        self.ledger.live()
    }

    /// Frames rejected so far (garbage, wrong version).
    pub fn rejected_frames(&self) -> u64 {
        self.rejected_frames
    }

    /// PIDs of the spawned workers currently running (for fault-injection tools).
    pub fn worker_pids(&self) -> Vec<u32> {
        self.children.values().map(Child::id).collect()
    }

    /// Runs the loop until completions are available or `timeout` passes; returns them.
    pub fn poll(&mut self, timeout: Duration) -> Result<Vec<Completion>, DispatchError> {
        let deadline = Instant::now() + timeout;
        loop {
            self.dispatch()?;
            let done = self.ledger.take_done();
            if !done.is_empty() {
                return Ok(done);
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(Vec::new());
            }
            let wait = self.cfg.tick.min(deadline - now);
            if self.bus.wait(wait)? == Wake::Terminate {
                return Err(DispatchError::Terminated);
            }
            self.receive();
            let since = self.last_tick.elapsed();
            if since >= self.cfg.tick {
                // Longer than a few ticks without a look: we were stopped (SIGTSTP) or busy
                // between polls; the workers' silence in that time is not theirs.
                if since > 4 * self.cfg.tick {
                    self.ledger.forgive(since - self.cfg.tick, Instant::now());
                }
                self.last_tick = Instant::now();
                self.housekeeping()?;
            }
        }
    }

    fn dispatch(&mut self) -> Result<(), DispatchError> {
        for (w, task) in self.ledger.assign(Instant::now()) {
            if let Err(e) = self.bus.send(w, &Message::Task(task)) {
                tracing::error!(worker = w, "send failed, treating worker as dead: {e}");
                self.ledger.worker_died(w);
            }
        }
        Ok(())
    }

    fn receive(&mut self) {
        let now = Instant::now();
        let mut frames = Vec::new();
        if let Err(e) = self.bus.drain(|f| frames.push(f)) {
            tracing::error!("receiving: {e}");
        }
        for f in frames {
            match f {
                Ok(Message::Hello(h)) => {
                    if h.protocol != PROTOCOL_VERSION {
                        self.rejected_frames += 1;
                        tracing::error!(
                            worker = h.worker_id,
                            "worker speaks protocol {}, we speak {PROTOCOL_VERSION}",
                            h.protocol
                        );
                        continue;
                    }
                    if h.capabilities.model != self.cfg.model {
                        self.rejected_frames += 1;
                        let serves = |m: &Option<protocol::messages::ModelId>| match m {
                            Some(m) => format!("model {} ({:016x})", m.name, m.fingerprint),
                            None => "the oscillator".to_owned(),
                        };
                        if self.misfits.insert(h.worker_id) {
                            tracing::error!(
                                worker = h.worker_id,
                                "a worker that serves {} joined a run of {}: asked to leave",
                                serves(&h.capabilities.model),
                                serves(&self.cfg.model)
                            );
                        }
                        let _ = self.bus.send(h.worker_id, &Message::Shutdown);
                        continue;
                    }
                    self.ledger
                        .hello(h.worker_id, h.pid, h.capabilities.max_in_flight, now);
                }
                Ok(Message::Heartbeat(hb)) => self.ledger.seen(hb.worker_id, now),
                Ok(Message::Result(r)) => {
                    if let Outcome::Failed(e) = &r.outcome {
                        tracing::warn!(task = r.task_id, "evaluation error: {}", e.message);
                    }
                    let id = r.task_id;
                    if !self.ledger.result(r, now) {
                        tracing::debug!(task = id, "ignored duplicate or stale result");
                    }
                }
                Ok(other) => {
                    self.rejected_frames += 1;
                    tracing::error!(?other, "unexpected message on the results channel");
                }
                Err(FrameError::Refused(why)) => {
                    // The bus logs the first refusal of each session; the rest only count.
                    self.rejected_frames += 1;
                    tracing::debug!("refused frame: {why}");
                }
                Err(e) => {
                    self.rejected_frames += 1;
                    tracing::error!("rejected frame on the results channel: {e}");
                }
            }
        }
    }

    fn housekeeping(&mut self) -> Result<(), DispatchError> {
        let now = Instant::now();
        // 1. Reap children that exited.
        let mut exited = Vec::new();
        for (&w, c) in self.children.iter_mut() {
            if let Ok(Some(status)) = c.try_wait() {
                exited.push((w, status));
            }
        }
        let ready = self.ledger.ready_workers();
        for (w, status) in &exited {
            // An exit by itself (not a signal) before the worker ever said hello.
            if status.code().is_some() && !ready.contains(w) {
                self.early_exits += 1;
                if self.early_exits >= CRASH_LOOP_EXITS {
                    return Err(DispatchError::CrashLoop {
                        bin: self.cfg.worker_bin.display().to_string(),
                        times: self.early_exits,
                        status: status.to_string(),
                    });
                }
            } else {
                self.early_exits = 0;
            }
            tracing::warn!(worker = w, %status, "worker exited");
            self.children.remove(w);
            self.ledger.worker_died(*w);
        }
        // 2. Liveness of workers started separately, as the bus knows it (a dead iceoryx2
        // node, a lost zenoh connection).
        let external: Vec<u32> = self
            .ledger
            .ready_workers()
            .into_iter()
            .filter(|w| !self.children.contains_key(w))
            .collect();
        for w in self.bus.gone(&external) {
            if self.ledger.is_alive(w) {
                tracing::warn!(worker = w, "worker is gone");
                self.ledger.worker_died(w);
            }
        }
        // 3. Silence and timeouts.
        let sweep = self.ledger.sweep(now);
        for w in &sweep.dead {
            tracing::warn!(worker = w, "worker silent or hung: giving up on it");
            if let Some(mut c) = self.children.remove(w) {
                let _ = c.kill();
                let _ = c.wait();
            } else {
                // Not ours: ask it to leave; a late result is stale anyway.
                let _ = self.bus.send(*w, &Message::Shutdown);
            }
        }
        // 4. Respawn ours.
        let mut respawn: Vec<u32> = exited.iter().map(|(w, _)| *w).collect();
        respawn.extend(
            sweep
                .dead
                .iter()
                .filter(|w| (**w as usize) < self.cfg.spawn),
        );
        respawn.sort_unstable();
        respawn.dedup();
        if !respawn.is_empty() {
            self.bus.cleanup_dead_nodes();
        }
        for w in respawn {
            if (w as usize) >= self.cfg.spawn || self.children.contains_key(&w) {
                continue;
            }
            if self.respawns >= self.cfg.max_respawns {
                tracing::error!(worker = w, "respawn limit reached; not replacing worker");
                continue;
            }
            self.respawns += 1;
            self.spawn(w)?;
        }
        Ok(())
    }

    /// Asks every worker to stop, waits up to `grace` for spawned ones, kills stragglers,
    /// and removes the namespace's files once no process of ours is left.
    pub fn shutdown(mut self, grace: Duration) {
        let mut told = self.ledger.ready_workers();
        told.extend(0..self.cfg.spawn as u32);
        told.sort_unstable();
        told.dedup();
        for w in told {
            let _ = self.bus.send(w, &Message::Shutdown);
        }
        // No remote worker may join us now (a `--rejoin` worker looks for the next
        // coordinator at once).
        self.bus.close_remote();
        let deadline = Instant::now() + grace;
        while !self.children.is_empty() && Instant::now() < deadline {
            self.children
                .retain(|_, c| !matches!(c.try_wait(), Ok(Some(_))));
            std::thread::sleep(Duration::from_millis(10));
        }
        for (_, mut c) in self.children.drain() {
            let _ = c.kill();
            let _ = c.wait();
        }
        let ns = self.bus.namespace().clone();
        // Workers started separately were asked to leave too: give them the same grace.
        let external_alive = || {
            ns.nodes()
                .iter()
                .any(|(n, a)| *a && n.starts_with("worker-"))
        };
        let deadline = Instant::now() + grace;
        while external_alive() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        let external = external_alive();
        // Our node and ports go with `self`; only then may the namespace's files go.
        drop(self);
        if !external {
            ns.remove_leftovers();
        }
    }
}

impl Drop for Dispatcher {
    /// On an error path (or a signal) the spawned workers must not outlive us: kill them.
    /// After [`Dispatcher::shutdown`] there is nothing left to kill.
    fn drop(&mut self) {
        for (_, mut c) in self.children.drain() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}
