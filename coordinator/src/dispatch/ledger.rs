//! The pure bookkeeping of dispatch — which worker holds which task, attempts, strikes,
//! timeouts, duplicate and stale results — unit-tested without processes.

use protocol::messages::{
    EvalSettings as WireSettings, Job as WireJob, ModelId, Params as WireParams, Task, TaskResult,
};
use protocol::transport::remote::REMOTE_BASE;
use protocol::transport::TASK_BUFFER;
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::time::{Duration, Instant};

/// One evaluation to perform.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    /// Identifier, unique within the dispatcher's life.
    pub id: u64,
    /// What to evaluate.
    pub work: WireJob,
}

impl Job {
    /// An evaluation of the oscillator.
    pub fn oscillator(id: u64, params: WireParams, settings: WireSettings) -> Self {
        Self {
            id,
            work: WireJob::Oscillator { params, settings },
        }
    }

    /// An evaluation of `model` at `params` (in the model's order), given `timeout`.
    pub fn model(id: u64, model: ModelId, params: Vec<f64>, timeout: Duration) -> Self {
        Self {
            id,
            work: WireJob::Model {
                model,
                params,
                timeout_ms: u64::try_from(timeout.as_millis()).unwrap_or(u64::MAX),
            },
        }
    }
}

/// Why a job was given up.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FailReason {
    /// Workers died or timed out while running it, `max_attempts` times.
    Strikes {
        /// Workers that died running it.
        killed: u32,
        /// Attempts that exceeded the task timeout.
        timed_out: u32,
    },
    /// The worker evaluated it and reported an error (deterministic: not retried).
    Evaluation {
        /// The worker's message.
        message: String,
    },
}

impl std::fmt::Display for FailReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FailReason::Strikes { killed, timed_out } => write!(
                f,
                "gave up after {killed} worker deaths and {timed_out} timeouts while running it"
            ),
            FailReason::Evaluation { message } => write!(f, "evaluation failed: {message}"),
        }
    }
}

/// A finished job.
#[derive(Debug, Clone, PartialEq)]
pub enum Completion {
    /// The worker's result (values or a reported evaluation error).
    Done {
        /// The result message.
        result: TaskResult,
    },
    /// Given up.
    Failed {
        /// Job id.
        id: u64,
        /// Attempts dispatched.
        attempts: u32,
        /// Why.
        reason: FailReason,
    },
}

impl Completion {
    /// The job id.
    pub fn id(&self) -> u64 {
        match self {
            Completion::Done { result } => result.task_id,
            Completion::Failed { id, .. } => *id,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SlotState {
    /// Spawned or expected; no hello yet.
    Starting,
    /// Accepting tasks.
    Ready,
    /// Gone; its tasks were re-queued.
    Dead,
}

#[derive(Debug)]
struct Slot {
    state: SlotState,
    pid: Option<u32>,
    last_seen: Instant,
    /// Tasks sent and not answered, in the order the worker runs them.
    held: VecDeque<u64>,
    /// When the front task started running.
    running_since: Instant,
    capacity: usize,
}

#[derive(Debug)]
struct Entry {
    job: Job,
    attempt: u32,
    killed: u32,
    timed_out: u32,
    holder: Option<u32>,
}

/// Limits of the bookkeeping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LedgerLimits {
    /// Tasks a worker holds at once (capped below the task buffer).
    pub max_in_flight: usize,
    /// A worker on this host silent this long is dead.
    pub heartbeat_timeout: Duration,
    /// A remote worker (index from [`REMOTE_BASE`]) silent this long is dead. Longer than the
    /// local one: a network stalls for seconds without losing anything, and a remote host
    /// that is really gone is noticed sooner by its link's lease (3 s), which closes its
    /// session.
    pub remote_heartbeat_timeout: Duration,
    /// A task running this long is abandoned and its worker presumed hung.
    pub task_timeout: Duration,
    /// Deaths plus timeouts after which a task is given up.
    pub max_attempts: u32,
}

impl Default for LedgerLimits {
    fn default() -> Self {
        Self {
            max_in_flight: 2,
            heartbeat_timeout: Duration::from_millis(1000),
            remote_heartbeat_timeout: Duration::from_secs(10),
            task_timeout: Duration::from_secs(600),
            max_attempts: 3,
        }
    }
}

/// What the housekeeping found.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct Sweep {
    /// Workers declared dead (silence or a timed-out task): kill them if they are ours.
    pub dead: Vec<u32>,
}

/// How long a starting worker keeps the others at one task each ([`Ledger::assign`]).
pub const WARMUP: Duration = Duration::from_secs(1);

/// Pure bookkeeping of workers and tasks.
#[derive(Debug)]
pub struct Ledger {
    limits: LedgerLimits,
    slots: BTreeMap<u32, Slot>,
    entries: HashMap<u64, Entry>,
    queue: VecDeque<u64>,
    done: Vec<Completion>,
    finished: std::collections::HashSet<u64>,
}

impl Ledger {
    /// An empty ledger.
    pub fn new(limits: LedgerLimits) -> Self {
        let mut limits = limits;
        limits.max_in_flight = limits.max_in_flight.clamp(1, TASK_BUFFER - 1);
        Self {
            limits,
            slots: BTreeMap::new(),
            entries: HashMap::new(),
            queue: VecDeque::new(),
            done: Vec::new(),
            finished: Default::default(),
        }
    }

    /// Queues a job (ids must be new).
    pub fn submit(&mut self, job: Job) {
        let id = job.id;
        self.entries.insert(
            id,
            Entry {
                job,
                attempt: 0,
                killed: 0,
                timed_out: 0,
                holder: None,
            },
        );
        self.queue.push_back(id);
    }

    /// Expects worker `w` (spawned, hello pending).
    pub fn expect(&mut self, w: u32, now: Instant) {
        self.slots.insert(
            w,
            Slot {
                state: SlotState::Starting,
                pid: None,
                last_seen: now,
                held: VecDeque::new(),
                running_since: now,
                capacity: self.limits.max_in_flight,
            },
        );
    }

    /// A hello from worker `w`.
    pub fn hello(&mut self, w: u32, pid: u32, max_in_flight: u32, now: Instant) {
        let cap = (max_in_flight as usize).clamp(1, self.limits.max_in_flight);
        let slot = self.slots.entry(w).or_insert(Slot {
            state: SlotState::Starting,
            pid: None,
            last_seen: now,
            held: VecDeque::new(),
            running_since: now,
            capacity: cap,
        });
        if slot.state == SlotState::Ready && slot.pid == Some(pid) {
            slot.last_seen = now;
            return;
        }
        if slot.state == SlotState::Ready && slot.pid != Some(pid) {
            // A new process took over the index: the old one is gone.
            self.worker_died(w);
        }
        if let Some(slot) = self.slots.get_mut(&w) {
            slot.state = SlotState::Ready;
            slot.pid = Some(pid);
            slot.last_seen = now;
            slot.capacity = cap;
        }
    }

    /// Any sign of life from worker `w`.
    pub fn seen(&mut self, w: u32, now: Instant) {
        if let Some(s) = self.slots.get_mut(&w) {
            if s.state == SlotState::Ready {
                s.last_seen = now;
            }
        }
    }

    /// A result message. Returns whether it was accepted (not duplicate or stale).
    pub fn result(&mut self, r: TaskResult, now: Instant) -> bool {
        self.seen(r.worker_id, now);
        let Some(e) = self.entries.get(&r.task_id) else {
            return false; // unknown or already finished: duplicate
        };
        if e.attempt != r.attempt || e.holder != Some(r.worker_id) {
            return false; // stale: answers a superseded attempt
        }
        if let Some(slot) = self.slots.get_mut(&r.worker_id) {
            if let Some(pos) = slot.held.iter().position(|&t| t == r.task_id) {
                slot.held.remove(pos);
                if pos == 0 {
                    slot.running_since = now;
                }
            }
        }
        self.entries.remove(&r.task_id);
        self.finished.insert(r.task_id);
        self.done.push(Completion::Done { result: r });
        true
    }

    /// Worker `w` is gone: re-queue what it held. The task it was running takes a strike.
    pub fn worker_died(&mut self, w: u32) {
        self.worker_gone(w, false);
    }

    /// Like [`Ledger::worker_died`]; `timed_out` counts the strike as a timeout.
    fn worker_gone(&mut self, w: u32, timed_out: bool) {
        let Some(slot) = self.slots.get_mut(&w) else {
            return;
        };
        if slot.state == SlotState::Dead {
            return;
        }
        slot.state = SlotState::Dead;
        let held: Vec<u64> = slot.held.drain(..).collect();
        for (i, id) in held.into_iter().enumerate() {
            if let Some(e) = self.entries.get_mut(&id) {
                e.holder = None;
                if i == 0 && timed_out {
                    e.timed_out += 1;
                } else if i == 0 {
                    e.killed += 1;
                }
            }
            self.requeue_or_fail(id);
        }
    }

    fn requeue_or_fail(&mut self, id: u64) {
        let Some(e) = self.entries.get(&id) else {
            return;
        };
        if e.killed + e.timed_out >= self.limits.max_attempts {
            let reason = FailReason::Strikes {
                killed: e.killed,
                timed_out: e.timed_out,
            };
            let attempts = e.attempt;
            self.entries.remove(&id);
            self.finished.insert(id);
            self.done.push(Completion::Failed {
                id,
                attempts,
                reason,
            });
        } else {
            // Re-dispatched work goes first: it has waited longest.
            self.queue.push_front(id);
        }
    }

    /// Periodic checks: silent workers, timed-out tasks.
    pub fn sweep(&mut self, now: Instant) -> Sweep {
        let mut dead = Vec::new();
        for (&w, s) in &self.slots {
            if s.state != SlotState::Ready {
                continue;
            }
            let silence = if w >= REMOTE_BASE {
                self.limits.remote_heartbeat_timeout
            } else {
                self.limits.heartbeat_timeout
            };
            if now.duration_since(s.last_seen) > silence {
                dead.push((w, false));
            } else if !s.held.is_empty()
                && now.duration_since(s.running_since) > self.limits.task_timeout
            {
                dead.push((w, true));
            }
        }
        for &(w, timed_out) in &dead {
            self.worker_gone(w, timed_out);
        }
        Sweep {
            dead: dead.into_iter().map(|(w, _)| w).collect(),
        }
    }

    /// Forgives `gap` of silence: the coordinator was not listening (stopped by SIGTSTP
    /// with its workers, or busy fitting a model between polls), so heartbeats and task
    /// clocks are moved forward by it instead of declaring every worker dead at once.
    pub fn forgive(&mut self, gap: Duration, now: Instant) {
        for s in self.slots.values_mut() {
            s.last_seen = (s.last_seen + gap).min(now);
            s.running_since = (s.running_since + gap).min(now);
        }
    }

    /// Assigns queued tasks to ready workers with room; returns the messages to send.
    ///
    /// While a spawned worker is still starting (at most `WARMUP` (1 s) after it was expected), a
    /// ready worker holds one task at a time: a short queue is spread over the workers as
    /// they arrive instead of filling the buffer of the first one to say hello.
    pub fn assign(&mut self, now: Instant) -> Vec<(u32, Task)> {
        let mut out = Vec::new();
        let warming = self.slots.values().any(|s| {
            s.state == SlotState::Starting && now.saturating_duration_since(s.last_seen) < WARMUP
        });
        loop {
            let mut progressed = false;
            // The least loaded first: a newcomer gets the next task, not a busy worker's
            // buffer.
            let mut ready: Vec<(usize, u32)> = self
                .slots
                .iter()
                .filter(|(_, s)| {
                    s.state == SlotState::Ready
                        && s.held.len() < if warming { 1 } else { s.capacity }
                })
                .map(|(&w, s)| (s.held.len(), w))
                .collect();
            ready.sort_unstable();
            let ready = ready.into_iter().map(|(_, w)| w);
            for w in ready {
                let Some(id) = self.queue.pop_front() else {
                    return out;
                };
                let Some(e) = self.entries.get_mut(&id) else {
                    continue;
                };
                e.attempt += 1;
                e.holder = Some(w);
                let task = Task {
                    task_id: id,
                    attempt: e.attempt,
                    job: e.job.work.clone(),
                };
                if let Some(s) = self.slots.get_mut(&w) {
                    if s.held.is_empty() {
                        s.running_since = now;
                    }
                    s.held.push_back(id);
                }
                out.push((w, task));
                progressed = true;
            }
            if !progressed {
                return out;
            }
        }
    }

    /// Takes the completions gathered so far.
    pub fn take_done(&mut self) -> Vec<Completion> {
        std::mem::take(&mut self.done)
    }

    /// Jobs submitted and not finished.
    pub fn outstanding(&self) -> usize {
        self.entries.len()
    }

    /// Workers ready for tasks.
    pub fn live(&self) -> usize {
        self.slots
            .values()
            .filter(|s| s.state == SlotState::Ready)
            .count()
    }

    /// Whether worker `w` is known and not dead.
    pub fn is_alive(&self, w: u32) -> bool {
        self.slots
            .get(&w)
            .is_some_and(|s| s.state != SlotState::Dead)
    }

    /// Workers known to the ledger that are ready.
    pub fn ready_workers(&self) -> Vec<u32> {
        self.slots
            .iter()
            .filter(|(_, s)| s.state == SlotState::Ready)
            .map(|(&w, _)| w)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::messages::{Outcome, StepStats, Values};

    fn job(id: u64) -> Job {
        let p = worker::wire::params_to_wire(&dynamics::params::Params::default());
        let s = worker::wire::settings_to_wire(&dynamics::eval::EvalSettings::sticking_only());
        Job::oscillator(id, p, s)
    }

    fn result(t: &Task, w: u32) -> TaskResult {
        TaskResult {
            task_id: t.task_id,
            attempt: t.attempt,
            worker_id: w,
            outcome: Outcome::Values(Values {
                sticking_time: 1.0,
                lyapunov: None,
            }),
            seconds: 0.0,
            stats: StepStats::default(),
        }
    }

    fn ledger() -> (Ledger, Instant) {
        let t0 = Instant::now();
        let mut l = Ledger::new(LedgerLimits::default());
        l.hello(0, 100, 2, t0);
        l.hello(1, 101, 2, t0);
        (l, t0)
    }

    #[test]
    fn assigns_within_capacity_and_completes_once() {
        let (mut l, t0) = ledger();
        for i in 0..6 {
            l.submit(job(i));
        }
        let sent = l.assign(t0);
        assert_eq!(sent.len(), 4, "two workers × two in flight");
        assert!(l.assign(t0).is_empty());
        let (w, t) = sent[0].clone();
        assert!(l.result(result(&t, w), t0));
        assert!(!l.result(result(&t, w), t0), "duplicate ignored");
        assert_eq!(l.take_done().len(), 1);
        assert_eq!(l.assign(t0).len(), 1, "room for one more");
    }

    /// Issue 23 review: after Ctrl-Z and `fg` (coordinator and workers stopped together)
    /// every worker looked silent for the length of the stop; forgiven, none is dead.
    #[test]
    fn a_gap_the_coordinator_did_not_listen_through_is_forgiven() {
        let (mut l, t0) = ledger();
        l.submit(job(0));
        assert_eq!(l.assign(t0).len(), 1);
        let later = t0 + Duration::from_secs(5);
        l.forgive(Duration::from_secs(5), later);
        assert!(l.sweep(later).dead.is_empty());
        assert_eq!(
            l.sweep(later + Duration::from_secs(2)).dead.len(),
            2,
            "silence after it counts"
        );
    }

    /// Issue 23, item 9: a 2-point grid went to the first worker to say hello while the
    /// other idled. While a worker is starting, the ready ones get one task each; the rest
    /// waits for the newcomer, and after the warm-up the buffers fill as before.
    #[test]
    fn a_short_queue_waits_for_a_starting_worker() {
        let mut l = Ledger::new(LedgerLimits::default());
        let t0 = Instant::now();
        l.expect(0, t0);
        l.expect(1, t0);
        l.hello(0, 100, 2, t0);
        for i in 0..2 {
            l.submit(job(i));
        }
        let first = l.assign(t0);
        assert_eq!(first.iter().map(|(w, _)| *w).collect::<Vec<_>>(), [0]);
        l.hello(1, 101, 2, t0);
        let second = l.assign(t0);
        assert_eq!(second.iter().map(|(w, _)| *w).collect::<Vec<_>>(), [1]);
        // A worker that never starts holds nobody back past the warm-up.
        let mut l = Ledger::new(LedgerLimits::default());
        l.expect(0, t0);
        l.expect(1, t0);
        l.hello(0, 100, 2, t0);
        for i in 0..2 {
            l.submit(job(i));
        }
        assert_eq!(l.assign(t0).len(), 1);
        assert_eq!(
            l.assign(t0 + WARMUP).len(),
            1,
            "the buffer fills after the warm-up"
        );
    }

    #[test]
    fn death_requeues_and_blames_the_running_task_only() {
        let (mut l, t0) = ledger();
        for i in 0..4 {
            l.submit(job(i));
        }
        let sent = l.assign(t0);
        let on0: Vec<&Task> = sent
            .iter()
            .filter(|(w, _)| *w == 0)
            .map(|(_, t)| t)
            .collect();
        l.worker_died(0);
        // A late result of the dead worker's attempt is stale.
        assert!(!l.result(result(on0[0], 0), t0));
        l.hello(0, 200, 2, t0); // respawned
        let again = l.assign(t0);
        assert_eq!(again.len(), 2);
        assert!(again.iter().all(|(_, t)| t.attempt == 2));
        let front = l.entries.get(&on0[0].task_id).unwrap();
        assert_eq!(front.killed, 1);
        let second = l.entries.get(&on0[1].task_id).unwrap();
        assert_eq!(second.killed, 0);
    }

    #[test]
    fn a_task_that_kills_three_workers_fails() {
        let t0 = Instant::now();
        let mut l = Ledger::new(LedgerLimits::default());
        l.submit(job(42));
        for pid in 0..3 {
            l.hello(0, 1000 + pid, 1, t0);
            let sent = l.assign(t0);
            assert_eq!(sent.len(), 1);
            l.worker_died(0);
        }
        let done = l.take_done();
        assert_eq!(
            done,
            vec![Completion::Failed {
                id: 42,
                attempts: 3,
                reason: FailReason::Strikes {
                    killed: 3,
                    timed_out: 0
                }
            }]
        );
        assert_eq!(l.outstanding(), 0);
        l.hello(0, 2000, 1, t0);
        assert!(l.assign(t0).is_empty(), "never retried");
    }

    #[test]
    fn silence_and_timeouts_are_detected() {
        let limits = LedgerLimits {
            task_timeout: Duration::from_secs(5),
            ..Default::default()
        };
        let t0 = Instant::now();
        let mut l = Ledger::new(limits);
        l.hello(0, 1, 1, t0);
        l.hello(1, 2, 1, t0);
        l.submit(job(1));
        let sent = l.assign(t0);
        let busy = sent[0].0;
        let idle = 1 - busy;
        // Both keep beating; the busy one exceeds the task timeout.
        let t1 = t0 + Duration::from_millis(5500);
        l.seen(0, t1 - Duration::from_millis(100));
        l.seen(1, t1 - Duration::from_millis(100));
        assert_eq!(l.sweep(t1).dead, vec![busy]);
        assert_eq!(l.entries.get(&1).unwrap().timed_out, 1);
        assert_eq!(l.entries.get(&1).unwrap().killed, 0);
        // Re-dispatched to the other worker; then that one goes silent.
        let again = l.assign(t1);
        assert_eq!(again[0].0, idle);
        let t2 = t1 + Duration::from_millis(1500);
        assert_eq!(l.sweep(t2).dead, vec![idle]);
        assert_eq!(l.live(), 0);
    }

    /// Issue 24: a remote worker stalled for a few seconds (a network hiccup, a stopped
    /// process) is not written off at the local 1 s, only after the remote timeout.
    #[test]
    fn remote_workers_are_given_the_longer_silence() {
        let t0 = Instant::now();
        let mut l = Ledger::new(LedgerLimits::default());
        let (local, remote) = (0, REMOTE_BASE);
        l.hello(local, 1, 1, t0);
        l.hello(remote, 0, 1, t0);
        let t1 = t0 + Duration::from_secs(3);
        assert_eq!(l.sweep(t1).dead, vec![local]);
        assert!(l.is_alive(remote));
        let t2 = t0 + LedgerLimits::default().remote_heartbeat_timeout + Duration::from_millis(1);
        assert_eq!(l.sweep(t2).dead, vec![remote]);
    }
}
