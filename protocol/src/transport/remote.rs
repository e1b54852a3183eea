//! The cross-host leg of the bus: the same frames over Eclipse zenoh (TCP), for workers on
//! other machines. Built only with the crate feature `zenoh`; without it, asking for a remote
//! endpoint is an error that says how to rebuild.
//!
//! Layout on the zenoh network, all under `stickslip/<study>/` so that two studies on one
//! network never see each other's traffic:
//! - `c2w/<zid>`: coordinator → the remote worker whose zenoh session id is `<zid>`;
//! - `w2c/<zid>`: that worker → coordinator;
//! - `alive/coordinator` and `alive/w/<zid>`: liveliness tokens; zenoh drops them when a
//!   session's connection is lost, which is how each side notices the other's death (a
//!   remote worker cannot be watched by PID or by iceoryx2 node).
//!
//! Every payload is an *envelope*: the shared token, then one codec frame. A payload whose
//! token is wrong or missing is refused and counted, never decoded. The token is a shared
//! secret against accidental or unauthorised joins on a trusted network; TCP is not
//! encrypted, so it does not protect against someone who can read the traffic.
//!
//! The coordinator gives each remote worker an index from [`REMOTE_BASE`] on, on its first
//! valid hello, and rewrites the worker id of every frame from that session, so a remote
//! worker never needs to know its index and two hosts cannot collide.
//!
//! Network hygiene: every configuration made here turns multicast and gossip scouting off and
//! names its endpoints explicitly.

use super::TransportError;

/// Whether this build carries the zenoh transport (the crate feature `zenoh`).
pub const AVAILABLE: bool = cfg!(feature = "zenoh");

/// First index given to a remote worker (local workers use `0..MAX_WORKERS`).
pub const REMOTE_BASE: u32 = 1_000_000;

/// Tasks and results a remote session may have buffered on the receiving side before zenoh
/// applies backpressure.
#[cfg(feature = "zenoh")]
const FIFO: usize = 1024;

/// Longest token accepted.
pub const MAX_TOKEN: usize = 256;

/// Where the coordinator listens or a worker connects, and the shared token.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RemoteOptions {
    /// A zenoh TCP endpoint, `tcp/HOST:PORT`.
    pub endpoint: String,
    /// The shared secret every frame carries.
    pub token: String,
}

impl RemoteOptions {
    /// Checks the endpoint's form and the token.
    pub fn new(endpoint: &str, token: &str) -> Result<Self, TransportError> {
        let bad = |why: &str| TransportError::Endpoint {
            endpoint: endpoint.to_owned(),
            why: why.to_owned(),
        };
        let Some(addr) = endpoint.strip_prefix("tcp/") else {
            return Err(bad("only tcp/HOST:PORT endpoints are built in"));
        };
        let Some((host, port)) = addr.rsplit_once(':') else {
            return Err(bad("missing :PORT"));
        };
        if host.is_empty() {
            return Err(bad("missing host"));
        }
        match port.parse::<u16>() {
            Ok(p) if p > 0 => {}
            _ => return Err(bad("the port must be a number in 1-65535")),
        }
        if token.is_empty() || token.len() > MAX_TOKEN {
            return Err(TransportError::Token);
        }
        Ok(Self {
            endpoint: endpoint.to_owned(),
            token: token.to_owned(),
        })
    }
}

/// Magic of an envelope (distinct from the codec's).
const ENVELOPE_MAGIC: [u8; 4] = *b"SSZ1";

/// Wraps a frame with the token.
pub fn seal(token: &[u8], frame: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(6 + token.len() + frame.len());
    out.extend_from_slice(&ENVELOPE_MAGIC);
    out.extend_from_slice(&(token.len() as u16).to_le_bytes());
    out.extend_from_slice(token);
    out.extend_from_slice(frame);
    out
}

/// The frame inside an envelope whose token equals `token`; `None` for anything else. The
/// comparison takes the same time wherever the tokens differ.
pub fn unseal<'a>(token: &[u8], bytes: &'a [u8]) -> Option<&'a [u8]> {
    let rest = bytes.strip_prefix(&ENVELOPE_MAGIC[..])?;
    let (len, rest) = rest.split_at_checked(2)?;
    let len = u16::from_le_bytes([len[0], len[1]]) as usize;
    let (given, frame) = rest.split_at_checked(len)?;
    let differ = given.len() != token.len();
    let diff = given
        .iter()
        .zip(token)
        .fold(0u8, |acc, (a, b)| acc | (a ^ b));
    (!differ && diff == 0).then_some(frame)
}

/// The key expressions of one study.
#[derive(Debug, Clone)]
pub struct Keys {
    base: String,
}

impl Keys {
    /// Keys of study `study` (already validated as a study id).
    pub fn new(study: &str) -> Self {
        Self {
            base: format!("stickslip/{study}"),
        }
    }
    /// Coordinator → worker `zid`.
    pub fn to_worker(&self, zid: &str) -> String {
        format!("{}/c2w/{zid}", self.base)
    }
    /// Worker `zid` → coordinator.
    pub fn to_coordinator(&self, zid: &str) -> String {
        format!("{}/w2c/{zid}", self.base)
    }
    /// Every worker → coordinator key.
    pub fn all_to_coordinator(&self) -> String {
        format!("{}/w2c/*", self.base)
    }
    /// The coordinator's liveliness token.
    pub fn coordinator_alive(&self) -> String {
        format!("{}/alive/coordinator", self.base)
    }
    /// Worker `zid`'s liveliness token.
    pub fn worker_alive(&self, zid: &str) -> String {
        format!("{}/alive/w/{zid}", self.base)
    }
    /// Every worker's liveliness token.
    pub fn all_workers_alive(&self) -> String {
        format!("{}/alive/w/*", self.base)
    }
}

/// The last chunk of a key expression (a session id in our layout).
#[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
fn last_chunk(key: &str) -> &str {
    key.rsplit('/').next().unwrap_or(key)
}

#[cfg(feature = "zenoh")]
pub use imp::Injector;
#[cfg(feature = "zenoh")]
pub(crate) use imp::{Gateway, RemoteSender, RemoteWorker};

#[cfg(not(feature = "zenoh"))]
pub(crate) use absent::{Gateway, RemoteSender, RemoteWorker};

/// Stand-ins of a build without zenoh: opening one says how to get it.
#[cfg(not(feature = "zenoh"))]
mod absent {
    use super::*;
    use crate::messages::Message;
    use crate::transport::{FrameError, Namespace, Wake};
    use std::time::Duration;

    fn missing() -> TransportError {
        TransportError::NoZenoh
    }

    /// Never constructed in this build.
    pub(crate) enum Gateway {}
    impl Gateway {
        pub(crate) fn listen(
            _: &Namespace,
            _: &RemoteOptions,
            _: &str,
        ) -> Result<Self, TransportError> {
            Err(missing())
        }
        pub(crate) fn send(&mut self, _: u32, _: &Message) -> Result<(), TransportError> {
            match *self {}
        }
        pub(crate) fn send_raw(&mut self, _: u32, _: &[u8]) -> Result<(), TransportError> {
            match *self {}
        }
        pub(crate) fn drain(&self, _: &mut dyn FnMut(Result<Message, FrameError>)) {
            match *self {}
        }
        pub(crate) fn take_lost(&self) -> Vec<u32> {
            match *self {}
        }
    }

    /// Never constructed in this build.
    pub(crate) enum RemoteWorker {}
    impl RemoteWorker {
        pub(crate) fn connect(
            _: &RemoteOptions,
            _: &str,
            _: Duration,
        ) -> Result<Self, TransportError> {
            Err(missing())
        }
        pub(crate) fn id(&self) -> String {
            match *self {}
        }
        pub(crate) fn send(&self, _: &Message) -> Result<(), TransportError> {
            match *self {}
        }
        pub(crate) fn sender(&self) -> RemoteSender {
            match *self {}
        }
        pub(crate) fn wait(&self, _: Duration) -> Result<Wake, TransportError> {
            match *self {}
        }
        pub(crate) fn drain(
            &self,
            _: &mut dyn FnMut(Result<Message, FrameError>),
        ) -> Result<(), TransportError> {
            match *self {}
        }
        pub(crate) fn coordinator_alive(&self) -> bool {
            match *self {}
        }
    }

    /// Never constructed in this build.
    pub(crate) enum RemoteSender {}
    impl RemoteSender {
        pub(crate) fn send(&self, _: &Message) -> Result<(), TransportError> {
            match *self {}
        }
    }
}

#[cfg(feature = "zenoh")]
mod imp {
    use super::*;
    use crate::codec;
    use crate::messages::Message;
    use crate::transport::{FrameError, Namespace, Wake, MAX_FRAME};
    use std::collections::{HashMap, HashSet, VecDeque};
    use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
    use std::sync::{mpsc, Arc, Mutex};
    use std::time::Duration;
    use zenoh::handlers::{FifoChannel, FifoChannelHandler};
    use zenoh::liveliness::LivelinessToken;
    use zenoh::pubsub::{Publisher, Subscriber};
    use zenoh::qos::CongestionControl;
    use zenoh::sample::{Sample, SampleKind};
    use zenoh::{Session, Wait};

    fn zerr(what: impl Into<String>) -> impl FnOnce(zenoh::Error) -> TransportError {
        let what = what.into();
        move |e| TransportError::Zenoh {
            what,
            detail: e.to_string(),
        }
    }

    /// A configuration with scouting off and only the given endpoints.
    fn config(
        mode: &str,
        listen: Option<&str>,
        connect: Option<&str>,
        connect_timeout: Duration,
    ) -> Result<zenoh::Config, TransportError> {
        let mut c = zenoh::Config::default();
        let mut set = |k: &str, v: String| {
            c.insert_json5(k, &v)
                .map_err(zerr(format!("zenoh config {k}")))
        };
        set("mode", format!("\"{mode}\""))?;
        set("scouting/multicast/enabled", "false".into())?;
        set("scouting/gossip/enabled", "false".into())?;
        set(
            "listen/endpoints",
            format!(
                "[{}]",
                listen.map(|e| format!("\"{e}\"")).unwrap_or_default()
            ),
        )?;
        set(
            "connect/endpoints",
            format!(
                "[{}]",
                connect.map(|e| format!("\"{e}\"")).unwrap_or_default()
            ),
        )?;
        if connect.is_some() {
            // Retry until the coordinator is up (Slurm starts both at once), then give up.
            set(
                "connect/timeout_ms",
                connect_timeout.as_millis().max(1).to_string(),
            )?;
            set("connect/exit_on_failure", "true".into())?;
            set(
                "connect/retry",
                "{ period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2 }".into(),
            )?;
        }
        if listen.is_some() {
            set("listen/exit_on_failure", "true".into())?;
        }
        Ok(c)
    }

    /// What the callbacks of the coordinator's gateway share with it.
    #[derive(Default)]
    struct State {
        inbox: VecDeque<Result<Message, FrameError>>,
        by_zid: HashMap<String, u32>,
        by_index: HashMap<u32, String>,
        next: u32,
        lost: Vec<u32>,
        refused_sessions: HashSet<String>,
    }

    impl State {
        /// A payload from session `zid`: checked, decoded, its worker id replaced by ours.
        fn accept(&mut self, token: &[u8], zid: &str, bytes: &[u8]) {
            let Some(frame) = unseal(token, bytes) else {
                if self.refused_sessions.insert(zid.to_owned()) {
                    tracing::warn!(
                        session = zid,
                        "refused a frame with a wrong or missing token (further ones from \
                         this session are refused silently)"
                    );
                }
                self.inbox.push_back(Err(FrameError::Refused(format!(
                    "session {zid}: wrong or missing token"
                ))));
                return;
            };
            let msg = match codec::decode(frame) {
                Ok(m) => m,
                Err(e) => {
                    self.inbox.push_back(Err(FrameError::Decode(e)));
                    return;
                }
            };
            let index = match (&msg, self.by_zid.get(zid)) {
                (_, Some(&i)) => i,
                (Message::Hello(_), None) => {
                    let i = REMOTE_BASE + self.next;
                    self.next += 1;
                    self.by_zid.insert(zid.to_owned(), i);
                    self.by_index.insert(i, zid.to_owned());
                    tracing::info!(session = zid, worker = i, "remote worker joined");
                    i
                }
                (_, None) => {
                    self.inbox.push_back(Err(FrameError::Refused(format!(
                        "session {zid} sent a frame other than hello before its hello"
                    ))));
                    return;
                }
            };
            let mut msg = msg;
            match &mut msg {
                Message::Hello(h) => h.worker_id = index,
                Message::Heartbeat(h) => h.worker_id = index,
                Message::Result(r) => r.worker_id = index,
                _ => {}
            }
            self.inbox.push_back(Ok(msg));
        }
    }

    /// The coordinator's zenoh side: listens on an endpoint, takes frames of remote workers
    /// into an inbox and wakes the coordinator's iceoryx2 wait, so that one wait serves local
    /// and remote workers alike.
    pub(crate) struct Gateway {
        session: Session,
        keys: Keys,
        token: Arc<[u8]>,
        state: Arc<Mutex<State>>,
        publishers: HashMap<u32, Publisher<'static>>,
        _frames: Subscriber<()>,
        _workers: Subscriber<()>,
        _alive: LivelinessToken,
        stop: Arc<AtomicBool>,
        waker: Option<std::thread::JoinHandle<()>>,
    }

    impl Gateway {
        /// Listens on `opts.endpoint` for the study of `ns`; `results_event` is the service
        /// whose listener the coordinator blocks on.
        pub(crate) fn listen(
            ns: &Namespace,
            opts: &RemoteOptions,
            results_event: &str,
        ) -> Result<Self, TransportError> {
            let keys = Keys::new(ns.study());
            let token: Arc<[u8]> = opts.token.as_bytes().into();
            let cfg = config("router", Some(&opts.endpoint), None, Duration::ZERO)?;
            let session = zenoh::open(cfg)
                .wait()
                .map_err(zerr(format!("listening on {}", opts.endpoint)))?;
            let state = Arc::new(Mutex::new(State::default()));
            let stop = Arc::new(AtomicBool::new(false));
            let (wake_tx, wake_rx) = mpsc::channel::<()>();
            let waker = spawn_waker(ns, results_event, wake_rx, stop.clone())?;
            let (st, tk, tx) = (state.clone(), token.clone(), wake_tx.clone());
            let frames = session
                .declare_subscriber(keys.all_to_coordinator())
                .callback(move |s: Sample| {
                    let zid = last_chunk(s.key_expr().as_str()).to_owned();
                    let bytes = s.payload().to_bytes();
                    if let Ok(mut st) = st.lock() {
                        st.accept(&tk, &zid, &bytes);
                    }
                    let _ = tx.send(());
                })
                .wait()
                .map_err(zerr("subscribing to the workers' frames"))?;
            let (st, tx) = (state.clone(), wake_tx);
            let workers = session
                .liveliness()
                .declare_subscriber(keys.all_workers_alive())
                .callback(move |s: Sample| {
                    if s.kind() != SampleKind::Delete {
                        return;
                    }
                    let zid = last_chunk(s.key_expr().as_str());
                    if let Ok(mut st) = st.lock() {
                        if let Some(&i) = st.by_zid.get(zid) {
                            // Info, not a warning: this is also how every study's end looks. The
                            // dispatcher warns when a worker it counted on is gone.
                            tracing::info!(session = zid, worker = i, "remote worker lost");
                            st.lost.push(i);
                        }
                    }
                    let _ = tx.send(());
                })
                .wait()
                .map_err(zerr("watching the workers' liveliness"))?;
            let alive = session
                .liveliness()
                .declare_token(keys.coordinator_alive())
                .wait()
                .map_err(zerr("declaring the coordinator's liveliness"))?;
            tracing::info!(endpoint = %opts.endpoint, study = ns.study(), "listening for remote workers");
            Ok(Self {
                session,
                keys,
                token,
                state,
                publishers: HashMap::new(),
                _frames: frames,
                _workers: workers,
                _alive: alive,
                stop,
                waker: Some(waker),
            })
        }

        pub(crate) fn send(&mut self, worker: u32, msg: &Message) -> Result<(), TransportError> {
            let frame = codec::encode(msg)?;
            self.send_raw(worker, &frame)
        }

        pub(crate) fn send_raw(&mut self, worker: u32, frame: &[u8]) -> Result<(), TransportError> {
            if frame.len() > MAX_FRAME {
                return Err(TransportError::Encode(codec::EncodeError::TooLarge {
                    len: frame.len(),
                    max: MAX_FRAME,
                }));
            }
            if !self.publishers.contains_key(&worker) {
                let zid = self
                    .state
                    .lock()
                    .ok()
                    .and_then(|s| s.by_index.get(&worker).cloned())
                    .ok_or(TransportError::WorkerIndex { index: worker })?;
                let p = self
                    .session
                    .declare_publisher(self.keys.to_worker(&zid))
                    .congestion_control(CongestionControl::Block)
                    .wait()
                    .map_err(zerr("publisher to a remote worker"))?;
                self.publishers.insert(worker, p);
            }
            let p = self
                .publishers
                .get(&worker)
                .ok_or(TransportError::WorkerIndex { index: worker })?;
            p.put(seal(&self.token, frame))
                .wait()
                .map_err(zerr("sending to a remote worker"))
        }

        pub(crate) fn drain(&self, f: &mut dyn FnMut(Result<Message, FrameError>)) {
            let frames: Vec<_> = match self.state.lock() {
                Ok(mut s) => s.inbox.drain(..).collect(),
                Err(_) => return,
            };
            frames.into_iter().for_each(f);
        }

        /// Remote workers whose connection was lost since the last call.
        pub(crate) fn take_lost(&self) -> Vec<u32> {
            self.state
                .lock()
                .map(|mut s| std::mem::take(&mut s.lost))
                .unwrap_or_default()
        }
    }

    impl Drop for Gateway {
        fn drop(&mut self) {
            self.stop.store(true, Ordering::SeqCst);
            if let Some(h) = self.waker.take() {
                let _ = h.join();
            }
        }
    }

    /// The thread that turns "a frame arrived" into an iceoryx2 notification (iceoryx2 ports
    /// are not `Send`, so it owns its node and notifier); ends with the gateway.
    fn spawn_waker(
        ns: &Namespace,
        results_event: &str,
        rx: mpsc::Receiver<()>,
        stop: Arc<AtomicBool>,
    ) -> Result<std::thread::JoinHandle<()>, TransportError> {
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), TransportError>>();
        let (ns, name) = (ns.clone(), results_event.to_owned());
        let h = std::thread::Builder::new()
            .name("zenoh-waker".into())
            .spawn(move || {
                let notifier = match super::super::event_notifier(&ns, "zenoh-gateway", &name) {
                    Ok(n) => {
                        let _ = ready_tx.send(Ok(()));
                        n
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                while !stop.load(Ordering::SeqCst) {
                    match rx.recv_timeout(Duration::from_millis(100)) {
                        Ok(()) => {
                            while rx.try_recv().is_ok() {}
                            notifier.notify();
                        }
                        Err(mpsc::RecvTimeoutError::Timeout) => {}
                        Err(mpsc::RecvTimeoutError::Disconnected) => break,
                    }
                }
            })
            .map_err(|e| TransportError::Zenoh {
                what: "starting the gateway's waker thread".into(),
                detail: e.to_string(),
            })?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(h),
            Ok(Err(e)) => Err(e),
            Err(_) => Err(TransportError::Zenoh {
                what: "starting the gateway's waker thread".into(),
                detail: "it ended early".into(),
            }),
        }
    }

    const UNKNOWN: u8 = 0;
    const ALIVE: u8 = 1;
    const GONE: u8 = 2;

    /// A sender of frames to the coordinator, cloneable across a worker's threads.
    #[derive(Clone)]
    pub(crate) struct RemoteSender {
        publisher: Arc<Publisher<'static>>,
        token: Arc<[u8]>,
    }

    impl RemoteSender {
        pub(crate) fn send(&self, msg: &Message) -> Result<(), TransportError> {
            let frame = codec::encode(msg)?;
            self.publisher
                .put(seal(&self.token, &frame))
                .wait()
                .map_err(zerr("sending to the coordinator"))
        }
    }

    /// A worker's zenoh side: a client session connected to the coordinator's endpoint.
    pub(crate) struct RemoteWorker {
        _session: Session,
        zid: String,
        token: Arc<[u8]>,
        sender: RemoteSender,
        frames: Subscriber<FifoChannelHandler<Sample>>,
        pending: Mutex<VecDeque<Sample>>,
        coordinator: Arc<AtomicU8>,
        _watch: Subscriber<()>,
        _alive: LivelinessToken,
    }

    impl RemoteWorker {
        pub(crate) fn connect(
            opts: &RemoteOptions,
            study: &str,
            connect_timeout: Duration,
        ) -> Result<Self, TransportError> {
            let keys = Keys::new(study);
            let cfg = config("client", None, Some(&opts.endpoint), connect_timeout)?;
            let session = zenoh::open(cfg)
                .wait()
                .map_err(zerr(format!("connecting to {}", opts.endpoint)))?;
            let zid = session.zid().to_string();
            let token: Arc<[u8]> = opts.token.as_bytes().into();
            let frames = session
                .declare_subscriber(keys.to_worker(&zid))
                .with(FifoChannel::new(FIFO))
                .wait()
                .map_err(zerr("subscribing to our tasks"))?;
            let publisher = session
                .declare_publisher(keys.to_coordinator(&zid))
                .congestion_control(CongestionControl::Block)
                .wait()
                .map_err(zerr("publisher to the coordinator"))?;
            let coordinator = Arc::new(AtomicU8::new(UNKNOWN));
            let c = coordinator.clone();
            let watch = session
                .liveliness()
                .declare_subscriber(keys.coordinator_alive())
                .history(true)
                .callback(move |s: Sample| {
                    let v = if s.kind() == SampleKind::Put {
                        ALIVE
                    } else {
                        GONE
                    };
                    c.store(v, Ordering::SeqCst);
                })
                .wait()
                .map_err(zerr("watching the coordinator's liveliness"))?;
            let alive = session
                .liveliness()
                .declare_token(keys.worker_alive(&zid))
                .wait()
                .map_err(zerr("declaring our liveliness"))?;
            Ok(Self {
                _session: session,
                zid,
                sender: RemoteSender {
                    publisher: Arc::new(publisher),
                    token: token.clone(),
                },
                token,
                frames,
                pending: Mutex::new(VecDeque::new()),
                coordinator,
                _watch: watch,
                _alive: alive,
            })
        }

        /// Our zenoh session id (the last chunk of our key expressions).
        pub(crate) fn id(&self) -> String {
            self.zid.clone()
        }

        pub(crate) fn send(&self, msg: &Message) -> Result<(), TransportError> {
            self.sender.send(msg)
        }

        pub(crate) fn sender(&self) -> RemoteSender {
            self.sender.clone()
        }

        pub(crate) fn wait(&self, timeout: Duration) -> Result<Wake, TransportError> {
            if super::super::termination_requested() {
                return Ok(Wake::Terminate);
            }
            let empty = self.pending.lock().map(|p| p.is_empty()).unwrap_or(true);
            if empty {
                if let Ok(Some(s)) = self.frames.recv_timeout(timeout) {
                    if let Ok(mut p) = self.pending.lock() {
                        p.push_back(s);
                    }
                }
            }
            Ok(if super::super::termination_requested() {
                Wake::Terminate
            } else {
                Wake::Ready
            })
        }

        pub(crate) fn drain(
            &self,
            f: &mut dyn FnMut(Result<Message, FrameError>),
        ) -> Result<(), TransportError> {
            let mut batch: Vec<Sample> = self
                .pending
                .lock()
                .map(|mut p| p.drain(..).collect())
                .unwrap_or_default();
            while let Ok(Some(s)) = self.frames.try_recv() {
                batch.push(s);
            }
            for s in batch {
                let bytes = s.payload().to_bytes();
                match unseal(&self.token, &bytes) {
                    Some(frame) => f(codec::decode(frame).map_err(FrameError::Decode)),
                    None => f(Err(FrameError::Refused(
                        "a frame with a wrong or missing token".into(),
                    ))),
                }
            }
            Ok(())
        }

        pub(crate) fn coordinator_alive(&self) -> bool {
            self.coordinator.load(Ordering::SeqCst) == ALIVE
        }
    }

    /// Raw access to a study's key expressions for fault-injection tests: a client session
    /// that puts arbitrary payloads where workers or the coordinator would.
    pub struct Injector {
        session: Session,
        keys: Keys,
    }

    impl Injector {
        /// Connects to `endpoint` for study `study`.
        pub fn connect(endpoint: &str, study: &str) -> Result<Self, TransportError> {
            let cfg = config("client", None, Some(endpoint), Duration::from_secs(10))?;
            let session = zenoh::open(cfg)
                .wait()
                .map_err(zerr(format!("connecting to {endpoint}")))?;
            Ok(Self {
                session,
                keys: Keys::new(study),
            })
        }

        /// Puts `payload` as if from worker session `zid`.
        pub fn to_coordinator(&self, zid: &str, payload: &[u8]) -> Result<(), TransportError> {
            self.put(self.keys.to_coordinator(zid), payload)
        }

        /// Puts `payload` on every remote worker's task key (`c2w/*`).
        pub fn to_workers(&self, payload: &[u8]) -> Result<(), TransportError> {
            self.put(self.keys.to_worker("*"), payload)
        }

        fn put(&self, key: String, payload: &[u8]) -> Result<(), TransportError> {
            self.session
                .put(key, payload.to_vec())
                .congestion_control(CongestionControl::Block)
                .wait()
                .map_err(zerr("injecting"))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelopes_open_only_with_their_token() {
        let frame = b"SSLP-frame";
        let sealed = seal(b"secret", frame);
        assert_eq!(unseal(b"secret", &sealed), Some(&frame[..]));
        assert_eq!(unseal(b"secreT", &sealed), None);
        assert_eq!(unseal(b"secret-longer", &sealed), None);
        assert_eq!(unseal(b"", &sealed), None);
        assert_eq!(unseal(b"secret", frame), None, "no envelope");
        assert_eq!(unseal(b"secret", &sealed[..7]), None, "torn");
        assert_eq!(unseal(b"secret", b""), None);
    }

    #[test]
    fn endpoints_and_tokens_are_checked() {
        assert!(RemoteOptions::new("tcp/127.0.0.1:7447", "t").is_ok());
        assert!(RemoteOptions::new("tcp/node-3.cluster:7447", "t").is_ok());
        for bad in [
            "127.0.0.1:7447",
            "udp/127.0.0.1:7447",
            "tcp/127.0.0.1",
            "tcp/:7447",
            "tcp/127.0.0.1:0",
            "tcp/127.0.0.1:99999",
        ] {
            assert!(
                matches!(
                    RemoteOptions::new(bad, "t"),
                    Err(TransportError::Endpoint { .. })
                ),
                "{bad}"
            );
        }
        assert!(matches!(
            RemoteOptions::new("tcp/127.0.0.1:7447", ""),
            Err(TransportError::Token)
        ));
    }

    #[test]
    fn keys_separate_studies() {
        let (a, b) = (Keys::new("a"), Keys::new("b"));
        assert_ne!(a.to_worker("z"), b.to_worker("z"));
        assert_eq!(a.all_to_coordinator(), "stickslip/a/w2c/*");
        assert_eq!(last_chunk(&a.to_coordinator("abc")), "abc");
    }
}
