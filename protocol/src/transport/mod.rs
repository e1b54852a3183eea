//! The message bus: iceoryx2 0.10 shared memory on one host (the default, zero-copy), and,
//! with the crate feature `zenoh`, the same frames over TCP for workers on other hosts
//! ([`remote`]). The dispatcher and the worker see only [`CoordinatorBus`], [`WorkerBus`] and
//! [`ResultSender`]: the same messages, codec and version checks whichever backend carries
//! them.
//!
//! Layout of a study's namespace (own `global.prefix` and root path, so studies and tests
//! never see each other):
//! - `<study>/w<i>/task`: publish-subscribe of frames, coordinator → worker `i`, paired with an
//!   event service of the same name that wakes the worker;
//! - `<study>/results`: publish-subscribe of frames, every worker → coordinator, paired with
//!   an event service that wakes the coordinator.
//!
//! Delivery is broadcast and a send to a dead subscriber still "succeeds": callers track
//! what each worker holds and re-dispatch on death (see the coordinator's dispatcher).

use crate::codec::{self, DecodeError, EncodeError};
use crate::messages::Message;
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
pub use remote::{RemoteOptions, REMOTE_BASE};
use std::path::{Path as StdPath, PathBuf};
use std::time::Duration;

/// Name of the coordinator's node, which workers watch to notice its death.
pub const COORDINATOR_NODE: &str = "coordinator";

/// Tasks a worker's subscriber buffers. The dispatcher keeps in-flight tasks per worker
/// below this, so safe overflow never drops a task (and a shutdown still fits).
pub const TASK_BUFFER: usize = 8;

/// Frames the coordinator's results subscriber buffers before the oldest is overwritten.
pub const RESULTS_BUFFER: usize = 128;

/// Largest number of worker channels in one study.
pub const MAX_WORKERS: usize = 64;

/// Largest frame on the bus (bytes); shared memory is preallocated for it per buffer slot.
pub const MAX_FRAME: usize = 4096;

/// Publishers on the results service: two per worker (control and evaluation threads),
/// doubled because respawned workers briefly coexist with their dead predecessors.
const RESULTS_PUBLISHERS: usize = 4 * MAX_WORKERS + 4;

/// Nodes that may use one service at once.
const MAX_NODES: usize = RESULTS_PUBLISHERS + 4;

/// Transport failures.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The base directory of the namespaces (`--root`) cannot be used.
    #[error("namespace root {path}: {detail}")]
    Root {
        /// The directory given.
        path: std::path::PathBuf,
        /// Why.
        detail: String,
    },
    /// Another worker process serves this index of the study already.
    #[error(
        "worker index {index} of study '{study}' is served by another worker process already: \
         give each worker its own --index"
    )]
    IndexInUse {
        /// The index.
        index: u32,
        /// The study id.
        study: String,
    },
    /// A study id must be 1–32 characters of `[A-Za-z0-9_-]`.
    #[error("invalid study id '{id}': use 1-32 characters of A-Z a-z 0-9 _ -")]
    InvalidStudyId {
        /// The id given.
        id: String,
    },
    /// A worker index out of range.
    #[error("worker index {index} exceeds the limit of {MAX_WORKERS} workers")]
    WorkerIndex {
        /// Index given.
        index: u32,
    },
    /// iceoryx2 refused an operation.
    #[error("iceoryx2: {what}: {detail}")]
    Iceoryx {
        /// What was attempted.
        what: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// The message could not be encoded.
    #[error(transparent)]
    Encode(#[from] EncodeError),
    /// zenoh refused an operation.
    #[error("zenoh: {what}: {detail}")]
    Zenoh {
        /// What was attempted.
        what: String,
        /// zenoh's error.
        detail: String,
    },
    /// A malformed `--listen` / `--connect` endpoint.
    #[error("invalid endpoint '{endpoint}': {why}")]
    Endpoint {
        /// The endpoint given.
        endpoint: String,
        /// What is wrong with it.
        why: String,
    },
    /// An empty or overlong token.
    #[error("the token must be 1-{} bytes", remote::MAX_TOKEN)]
    Token,
    /// Nothing answered at a `--connect` endpoint within the connect timeout.
    #[error("no coordinator reachable at {endpoint} within {seconds} s: {detail}")]
    Unreachable {
        /// The endpoint.
        endpoint: String,
        /// The timeout.
        seconds: u64,
        /// zenoh's last error.
        detail: String,
    },
    /// SIGTERM or SIGINT arrived while connecting.
    #[error("terminated by signal while connecting")]
    Interrupted,
    /// The build has no zenoh transport.
    #[error(
        "this build has no network transport: rebuild with `cargo build --release --features \
         stickslip-coordinator/zenoh` (see the README, \"Past one machine\")"
    )]
    NoZenoh,
    /// Another coordinator already serves this study id in this namespace root.
    #[error(
        "study id '{study}' is in use by another coordinator (one coordinator per study id and \
         --root): give this run another --study"
    )]
    StudyInUse {
        /// The study id.
        study: String,
    },
}

fn iox(what: impl Into<String>) -> impl FnOnce(&dyn std::fmt::Debug) -> TransportError {
    let what = what.into();
    move |e| TransportError::Iceoryx {
        what,
        detail: format!("{e:?}"),
    }
}

macro_rules! try_iox {
    ($e:expr, $what:expr) => {
        $e.map_err(|e| iox($what)(&e))?
    };
}

mod namespace;
pub mod remote;
mod worker;

pub use worker::{ResultLink, ResultSender, WorkerBus};

/// Why a received frame was not handed over as a message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// Not a valid frame of our protocol version.
    #[error(transparent)]
    Decode(#[from] DecodeError),
    /// Refused before decoding (a wrong or missing token, or no hello first).
    #[error("refused: {0}")]
    Refused(String),
}

/// Whether SIGTERM, SIGINT or SIGHUP arrived ([`crate::signals`]: sticky, whatever signal
/// follows).
fn termination_requested() -> bool {
    crate::signals::termination_requested().is_some()
}

/// A notifier on an event service, with the node that owns it (for a thread of its own).
#[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
struct EventNotifier {
    _node: Node<ipc::Service>,
    notifier: Notifier<ipc::Service>,
}

impl EventNotifier {
    #[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
    fn notify(&self) {
        let _ = self.notifier.notify();
    }
}

/// Opens node `node` in `ns` and a notifier on the event service `service`.
#[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
fn event_notifier(
    ns: &Namespace,
    node: &str,
    service: &str,
) -> Result<EventNotifier, TransportError> {
    let node = ns.node(node)?;
    let (_, event) = open_services(&node, service, Kind::Results)?;
    let notifier = try_iox!(
        event.notifier_builder().create(),
        format!("notifier on {service}")
    );
    Ok(EventNotifier {
        _node: node,
        notifier,
    })
}

pub use namespace::{
    default_root, default_study_id, owner_path, remove_orphaned_namespaces, Namespace,
};

/// One data channel: frames on a publish-subscribe service plus a wake-up event.
struct Sender {
    publisher: Publisher<ipc::Service, [u8], ()>,
    notifier: Notifier<ipc::Service>,
}

/// The two kinds of channel, with their service limits (identical on every side: limits
/// given when opening are minimum requirements).
#[derive(Clone, Copy)]
enum Kind {
    Task,
    Results,
}

impl Kind {
    fn publishers(self) -> usize {
        match self {
            Kind::Task => 2,
            Kind::Results => RESULTS_PUBLISHERS,
        }
    }
    fn buffer(self) -> usize {
        match self {
            Kind::Task => TASK_BUFFER,
            Kind::Results => RESULTS_BUFFER,
        }
    }
}

type DataFactory =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], ()>;
type EventFactory = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

fn open_services(
    node: &Node<ipc::Service>,
    name: &str,
    kind: Kind,
) -> Result<(DataFactory, EventFactory), TransportError> {
    let sname = try_iox!(ServiceName::new(name), "service name");
    let data = try_iox!(
        node.service_builder(&sname)
            .publish_subscribe::<[u8]>()
            .max_publishers(kind.publishers())
            .max_subscribers(1)
            .max_nodes(MAX_NODES)
            .subscriber_max_buffer_size(kind.buffer())
            .open_or_create(),
        format!("opening {name}")
    );
    let event = try_iox!(
        node.service_builder(&sname)
            .event()
            .max_notifiers(kind.publishers())
            .max_listeners(1)
            .max_nodes(MAX_NODES)
            .open_or_create(),
        format!("event {name}")
    );
    Ok((data, event))
}

impl Sender {
    fn open(node: &Node<ipc::Service>, name: &str, kind: Kind) -> Result<Self, TransportError> {
        let (service, event) = open_services(node, name, kind)?;
        let publisher = try_iox!(
            service
                .publisher_builder()
                .initial_max_slice_len(MAX_FRAME)
                .create(),
            format!("publisher on {name}")
        );
        let notifier = try_iox!(
            event.notifier_builder().create(),
            format!("notifier on {name}")
        );
        Ok(Self {
            publisher,
            notifier,
        })
    }

    fn send(&self, msg: &Message) -> Result<(), TransportError> {
        let bytes = codec::encode(msg)?;
        self.send_bytes(&bytes)
    }

    fn send_bytes(&self, bytes: &[u8]) -> Result<(), TransportError> {
        if bytes.len() > MAX_FRAME {
            return Err(TransportError::Encode(EncodeError::TooLarge {
                len: bytes.len(),
                max: MAX_FRAME,
            }));
        }
        let sample = try_iox!(self.publisher.loan_slice_uninit(bytes.len()), "loan");
        let sample = sample.write_from_slice(bytes);
        try_iox!(sample.send(), "send");
        try_iox!(self.notifier.notify(), "notify");
        Ok(())
    }
}

/// The receiving end of a data channel.
struct Receiver {
    subscriber: Subscriber<ipc::Service, [u8], ()>,
    listener: Listener<ipc::Service>,
}

impl Receiver {
    fn open(node: &Node<ipc::Service>, name: &str, kind: Kind) -> Result<Self, TransportError> {
        let (service, event) = open_services(node, name, kind)?;
        let subscriber = try_iox!(
            service
                .subscriber_builder()
                .buffer_size(kind.buffer())
                .create(),
            format!("subscriber on {name}")
        );
        let listener = try_iox!(
            event.listener_builder().create(),
            format!("listener on {name}")
        );
        Ok(Self {
            subscriber,
            listener,
        })
    }

    /// Blocks until a notification arrives or `timeout` passes (no spinning).
    fn wait(&self, timeout: Duration) -> Result<(), TransportError> {
        match self.listener.timed_wait(|_| {}, timeout) {
            // A signal woke us; the caller checks for a termination request next.
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
            Err(e) => Err(iox("waiting")(&e)),
        }
    }

    /// Hands every pending frame, decoded, to `f`. Also drains without a notification, since
    /// one sent before our listener existed is lost.
    fn drain(&self, f: &mut dyn FnMut(Result<Message, FrameError>)) -> Result<(), TransportError> {
        let _ = self.listener.try_wait(|_| {});
        loop {
            let sample = try_iox!(self.subscriber.receive(), "receive");
            match sample {
                Some(s) => f(codec::decode(s.payload()).map_err(FrameError::Decode)),
                None => return Ok(()),
            }
        }
    }
}

/// The worker a worker → coordinator message speaks for.
pub(crate) fn claimed_worker(m: &Message) -> Option<u32> {
    match m {
        Message::Hello(h) => Some(h.worker_id),
        Message::Heartbeat(h) => Some(h.worker_id),
        Message::Result(r) => Some(r.worker_id),
        Message::Task(_) | Message::Shutdown => None,
    }
}

/// Why a wait returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// A notification arrived or the timeout passed; drain to see which.
    Ready,
    /// SIGTERM or SIGINT was received.
    Terminate,
}

/// [`Wake::Terminate`] once a termination signal arrived ([`crate::signals`]), for good.
fn termination() -> Wake {
    if termination_requested() {
        Wake::Terminate
    } else {
        Wake::Ready
    }
}

/// Takes the owner lock of `ns` (see [`owner_path`]); another live coordinator of the same
/// study holds it already.
fn take_owner(ns: &Namespace) -> Result<std::fs::File, TransportError> {
    let path = owner_path(ns.root_base(), ns.study());
    let fail = |e: std::io::Error| TransportError::Iceoryx {
        what: format!("owner file {}", path.display()),
        detail: e.to_string(),
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(fail)?;
    }
    let f = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(fail)?;
    match f.try_lock() {
        Ok(()) => Ok(f),
        Err(std::fs::TryLockError::WouldBlock) => Err(TransportError::StudyInUse {
            study: ns.study().to_owned(),
        }),
        Err(std::fs::TryLockError::Error(e)) => Err(fail(e)),
    }
}

/// The coordinator's end of the bus.
pub struct CoordinatorBus {
    /// Remote workers over zenoh, when listening. First, so that it is dropped (its port
    /// released) before the owner lock below.
    remote: Option<remote::Gateway>,
    ns: Namespace,
    /// The owner lock of the namespace, held for the bus's lifetime.
    _owner: std::fs::File,
    node: Node<ipc::Service>,
    results: Receiver,
    tasks: Vec<Option<Sender>>,
    max_workers: usize,
}

impl CoordinatorBus {
    /// Opens the coordinator's ports; first removes what crashed processes left in this
    /// namespace.
    pub fn open(ns: &Namespace, max_workers: usize) -> Result<Self, TransportError> {
        Self::open_with(ns, max_workers, None)
    }

    /// As [`CoordinatorBus::open`], and also listens for remote workers on `listen`'s
    /// endpoint (needs the feature `zenoh`).
    pub fn open_with(
        ns: &Namespace,
        max_workers: usize,
        listen: Option<&RemoteOptions>,
    ) -> Result<Self, TransportError> {
        let max_workers = max_workers.clamp(1, MAX_WORKERS);
        let owner = take_owner(ns)?;
        let node = ns.node(COORDINATOR_NODE)?;
        let cleaned = node.try_cleanup_dead_nodes();
        if cleaned.cleanups > 0 || cleaned.failed_cleanups > 0 {
            tracing::info!(
                cleaned = cleaned.cleanups,
                failed = cleaned.failed_cleanups,
                "removed stale iceoryx2 resources of dead processes"
            );
        }
        // The results channel has one subscriber: ours, or another coordinator's.
        let results =
            Receiver::open(&node, &ns.results_service(), Kind::Results).map_err(|e| match e {
                TransportError::Iceoryx { ref detail, .. }
                    if detail.contains("ExceedsMaxSupportedSubscribers") =>
                {
                    TransportError::StudyInUse {
                        study: ns.study().to_owned(),
                    }
                }
                other => other,
            })?;
        let remote = match listen {
            Some(opts) => Some(remote::Gateway::listen(ns, opts)?),
            None => None,
        };
        Ok(Self {
            ns: ns.clone(),
            _owner: owner,
            node,
            results,
            tasks: (0..max_workers).map(|_| None).collect(),
            max_workers,
            remote,
        })
    }

    /// The namespace.
    pub fn namespace(&self) -> &Namespace {
        &self.ns
    }

    fn channel(&mut self, worker: u32) -> Result<&Sender, TransportError> {
        let i = worker as usize;
        if i >= self.max_workers {
            return Err(TransportError::WorkerIndex { index: worker });
        }
        if self.tasks[i].is_none() {
            self.tasks[i] = Some(Sender::open(
                &self.node,
                &self.ns.task_service(worker),
                Kind::Task,
            )?);
        }
        self.tasks[i]
            .as_ref()
            .ok_or(TransportError::WorkerIndex { index: worker })
    }

    /// Whether `worker` is a remote worker's index.
    pub fn is_remote(worker: u32) -> bool {
        worker >= REMOTE_BASE
    }

    fn gateway(&mut self, worker: u32) -> Result<&mut remote::Gateway, TransportError> {
        self.remote
            .as_mut()
            .ok_or(TransportError::WorkerIndex { index: worker })
    }

    /// Sends a message to worker `worker`, creating its task channel on first use.
    pub fn send(&mut self, worker: u32, msg: &Message) -> Result<(), TransportError> {
        if Self::is_remote(worker) {
            return self.gateway(worker)?.send(worker, msg);
        }
        self.channel(worker)?.send(msg)
    }

    /// Sends raw bytes on a worker's task channel (for fault-injection tests).
    pub fn send_raw(&mut self, worker: u32, bytes: &[u8]) -> Result<(), TransportError> {
        if Self::is_remote(worker) {
            return self.gateway(worker)?.send_raw(worker, bytes);
        }
        self.channel(worker)?.send_bytes(bytes)
    }

    /// Blocks until a frame may be waiting or `timeout` passes.
    pub fn wait(&self, timeout: Duration) -> Result<Wake, TransportError> {
        if termination() == Wake::Terminate {
            return Ok(Wake::Terminate);
        }
        self.results.wait(timeout)?;
        Ok(termination())
    }

    /// Hands every pending frame from the workers, local and remote, to `f`.
    pub fn drain(
        &self,
        mut f: impl FnMut(Result<Message, FrameError>),
    ) -> Result<(), TransportError> {
        // A local frame speaks for a local index only (remote ones are the gateway's to give).
        self.results.drain(&mut |frame| match frame {
            Ok(m) if claimed_worker(&m).is_some_and(|w| w as usize >= MAX_WORKERS) => f(Err(
                FrameError::Refused("a local frame claiming a remote worker's index".into()),
            )),
            other => f(other),
        })?;
        if let Some(g) = &self.remote {
            g.drain(&mut f);
        }
        Ok(())
    }

    /// Which of `started_separately` (workers this coordinator did not spawn) are known to be
    /// gone: a dead iceoryx2 node for a local one, a lost zenoh connection for a remote one.
    pub fn gone(&mut self, started_separately: &[u32]) -> Vec<u32> {
        let mut gone = self
            .remote
            .as_mut()
            .map(remote::Gateway::take_lost)
            .unwrap_or_default();
        let local: Vec<u32> = started_separately
            .iter()
            .copied()
            .filter(|w| !Self::is_remote(*w))
            .collect();
        if !local.is_empty() {
            let nodes = self.ns.nodes();
            for w in local {
                let name = format!("worker-{w}");
                let alive = nodes.iter().any(|(n, a)| *a && *n == name);
                let dead = nodes.iter().any(|(n, a)| !*a && *n == name);
                if dead && !alive {
                    gone.push(w);
                }
            }
        }
        gone
    }

    /// Stops listening for remote workers (after their shutdown messages were sent: zenoh
    /// delivers what was put before closing), so that none joins a coordinator on its way out.
    pub fn close_remote(&mut self) {
        self.remote = None;
    }

    /// Removes the resources of dead nodes (crashed workers).
    pub fn cleanup_dead_nodes(&self) -> u64 {
        self.node.try_cleanup_dead_nodes().cleanups
    }
}

/// Raw access to a study's channels for fault-injection tests and debugging: sends
/// arbitrary bytes where a coordinator or a worker would send frames.
/// Its senders stay open while it lives, so that receivers can still read what was sent.
pub struct Injector {
    node: Node<ipc::Service>,
    ns: Namespace,
    tasks: std::collections::HashMap<u32, Sender>,
    results: Option<Sender>,
}

impl Injector {
    /// Opens an injector node in the namespace.
    pub fn open(ns: &Namespace) -> Result<Self, TransportError> {
        Ok(Self {
            node: ns.node("injector")?,
            ns: ns.clone(),
            tasks: Default::default(),
            results: None,
        })
    }

    /// Sends `bytes` on worker `worker`'s task channel.
    pub fn to_worker(&mut self, worker: u32, bytes: &[u8]) -> Result<(), TransportError> {
        if !self.tasks.contains_key(&worker) {
            let s = Sender::open(&self.node, &self.ns.task_service(worker), Kind::Task)?;
            self.tasks.insert(worker, s);
        }
        match self.tasks.get(&worker) {
            Some(s) => s.send_bytes(bytes),
            None => Err(TransportError::WorkerIndex { index: worker }),
        }
    }

    /// Sends `bytes` on the results channel, as a worker would.
    pub fn to_coordinator(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        if self.results.is_none() {
            self.results = Some(Sender::open(
                &self.node,
                &self.ns.results_service(),
                Kind::Results,
            )?);
        }
        match &self.results {
            Some(s) => s.send_bytes(bytes),
            None => Err(TransportError::WorkerIndex { index: 0 }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::Heartbeat;

    #[test]
    fn orphaned_default_namespaces_are_removed() {
        // Pid 999999999 is above Linux's pid_max, so its owner is certainly gone.
        let base = tempdir().join("orphans");
        let study = "s999999999-1";
        std::fs::create_dir_all(base.join(study)).unwrap();
        let shm = std::path::PathBuf::from(format!("/dev/shm/ss_{study}_test_leftover"));
        let live = std::path::PathBuf::from(format!(
            "/dev/shm/ss_s{}-1_test_leftover",
            std::process::id()
        ));
        let old = std::time::SystemTime::now() - Duration::from_secs(3600);
        for p in [&shm, &live] {
            std::fs::File::create(p).unwrap().set_modified(old).unwrap();
        }
        assert!(remove_orphaned_namespaces(&base) >= 1);
        assert!(!shm.exists() && !base.join(study).exists());
        assert!(live.exists(), "a live process's namespace must stay");
        std::fs::remove_file(&live).unwrap();
        let _ = std::fs::remove_dir_all(&base);
    }

    /// Liveness by the owner lock, not by PID: a namespace whose owner lock is held stays even
    /// if its id names a dead PID (a coordinator in another PID namespace); a custom study id
    /// whose owner file nobody holds (a SIGKILLed coordinator) is removed.
    #[test]
    fn owner_locks_decide_which_namespaces_are_orphaned() {
        let base = tempdir().join("owners");
        std::fs::create_dir_all(&base).unwrap();
        let old = std::time::SystemTime::now() - Duration::from_secs(3600);
        let shm = |study: &str| {
            let p = std::path::PathBuf::from(format!("/dev/shm/ss_{study}_test_leftover"));
            std::fs::File::create(&p)
                .unwrap()
                .set_modified(old)
                .unwrap();
            p
        };
        let pid = std::process::id();
        // Held by a live coordinator: an id whose PID is dead, and a custom id.
        let held = [format!("s999999998-{pid}"), format!("mine{pid}")];
        let mut locks = Vec::new();
        let mut kept = Vec::new();
        for s in &held {
            let f = std::fs::File::create(owner_path(&base, s)).unwrap();
            f.try_lock().unwrap();
            locks.push(f);
            kept.push(shm(s));
        }
        // A custom id whose coordinator was killed: its owner file is not held.
        let dead = format!("crashed{pid}");
        std::fs::File::create(owner_path(&base, &dead))
            .unwrap()
            .set_modified(old)
            .unwrap();
        let gone = shm(&dead);
        assert!(remove_orphaned_namespaces(&base) >= 1);
        assert!(!gone.exists(), "an orphaned custom namespace must go");
        assert!(!owner_path(&base, &dead).exists());
        for p in &kept {
            assert!(p.exists(), "{} belongs to a live coordinator", p.display());
            std::fs::remove_file(p).unwrap();
        }
        drop(locks);
        let _ = std::fs::remove_dir_all(&base);
    }

    #[test]
    fn study_ids_are_checked() {
        let base = std::env::temp_dir();
        assert!(Namespace::new("ok_id-1", &base).is_ok());
        for bad in ["", "has space", "slash/", &"x".repeat(33)] {
            assert!(matches!(
                Namespace::new(bad, &base),
                Err(TransportError::InvalidStudyId { .. })
            ));
        }
    }

    /// Removes the namespace's files even when the test fails.
    struct Cleanup(Namespace, PathBuf);
    impl Drop for Cleanup {
        fn drop(&mut self) {
            self.0.remove_leftovers();
            let _ = std::fs::remove_dir_all(&self.1);
        }
    }

    #[test]
    fn frames_cross_between_coordinator_and_worker() {
        let base = tempdir();
        let ns = Namespace::new(&format!("unit{}", std::process::id()), &base).unwrap();
        let _cleanup = Cleanup(ns.clone(), base.clone());
        let mut c = CoordinatorBus::open(&ns, 2).unwrap();
        let w = WorkerBus::open(&ns, 1).unwrap();
        assert!(w.coordinator_alive());
        let hb = Message::Heartbeat(Heartbeat {
            worker_id: 1,
            in_flight: 0,
            completed: 5,
        });
        w.send(&hb).unwrap();
        assert_eq!(c.wait(Duration::from_secs(2)).unwrap(), Wake::Ready);
        let mut got = Vec::new();
        c.drain(|m| got.push(m)).unwrap();
        assert_eq!(got, vec![Ok(hb)]);
        c.send(1, &Message::Shutdown).unwrap();
        w.wait(Duration::from_secs(2)).unwrap();
        let mut got = Vec::new();
        w.drain(|m| got.push(m)).unwrap();
        assert_eq!(got, vec![Ok(Message::Shutdown)]);
    }

    fn tempdir() -> PathBuf {
        let d = std::env::temp_dir().join(format!("ss-transport-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }
}
