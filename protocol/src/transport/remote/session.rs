//! The zenoh sessions: the coordinator's [`Gateway`], the worker's [`RemoteWorker`] and its
//! thread-shareable [`RemoteSender`], and a fault-injection [`Injector`].

use super::envelope::{self, Context, Direction, Sequence, Window};
use super::inbox::{Inbox, MAX_PAYLOAD};
use super::{is_session_id, last_chunk, Keys, RemoteOptions, TransportError};
use crate::codec;
use crate::messages::Message;
use crate::transport::{FrameError, Namespace, Wake, MAX_FRAME};
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

/// Frames a worker's subscriber holds before zenoh applies backpressure.
const FIFO: usize = 1024;

/// A link silent this long is closed (4 keep-alives per lease): how long a host that
/// vanishes without closing its connections (a crash, a cut cable) takes to be noticed. A
/// killed process closes its connections and is noticed at once.
const LEASE_MS: u64 = 3000;

/// One connection attempt of a worker; attempts repeat until the connect timeout, with a
/// check for SIGTERM between them.
const ATTEMPT: Duration = Duration::from_secs(1);

fn zerr(what: impl Into<String>) -> impl FnOnce(zenoh::Error) -> TransportError {
    let what = what.into();
    move |e| TransportError::Zenoh {
        what,
        detail: e.to_string(),
    }
}

/// Incoming links a listening coordinator lets wait for their handshake at once.
const ACCEPT_PENDING: usize = 1024;

/// How long an incoming link has to complete its handshake (ms): ample on any network a
/// study runs over, short enough that idle connections free their places quickly.
const ACCEPT_TIMEOUT_MS: u64 = 3000;

/// A configuration with scouting off and only the given endpoints.
fn config(
    mode: &str,
    listen: Option<&str>,
    connect: Option<&str>,
    attempt: Duration,
) -> Result<zenoh::Config, TransportError> {
    let mut c = zenoh::Config::default();
    let mut set = |k: &str, v: String| {
        c.insert_json5(k, &v)
            .map_err(zerr(format!("zenoh config {k}")))
    };
    // Endpoints were checked by `RemoteOptions::new`: no quote can break the strings.
    let list = |e: Option<&str>| format!("[{}]", e.map(|e| format!("\"{e}\"")).unwrap_or_default());
    set("mode", format!("\"{mode}\""))?;
    set("scouting/multicast/enabled", "false".into())?;
    set("scouting/gossip/enabled", "false".into())?;
    set("listen/endpoints", list(listen))?;
    set("connect/endpoints", list(connect))?;
    set("transport/link/tx/lease", LEASE_MS.to_string())?;
    // Nothing of ours is larger than a frame; zenoh's default would reassemble up to 1 GiB.
    set(
        "transport/link/rx/max_message_size",
        (MAX_PAYLOAD + 1024).to_string(),
    )?;
    if connect.is_some() {
        set("connect/timeout_ms", attempt.as_millis().max(1).to_string())?;
        set("connect/exit_on_failure", "true".into())?;
        set(
            "connect/retry",
            "{ period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2 }".into(),
        )?;
    }
    if listen.is_some() {
        set("listen/exit_on_failure", "true".into())?;
        // zenoh's defaults (100 links pending their handshake, 10 s each) let about 100 idle
        // TCP connections keep every worker out: room for 1024, each given 3 s.
        set(
            "transport/unicast/accept_pending",
            ACCEPT_PENDING.to_string(),
        )?;
        set(
            "transport/unicast/accept_timeout",
            ACCEPT_TIMEOUT_MS.to_string(),
        )?;
    }
    Ok(c)
}

/// The coordinator's zenoh side: listens on an endpoint, takes frames of remote workers
/// into an [`Inbox`] and wakes the coordinator's iceoryx2 wait, so that one wait serves local
/// and remote workers alike.
pub(crate) struct Gateway {
    session: Session,
    keys: Keys,
    study: String,
    zid: String,
    token: Arc<[u8]>,
    inbox: Arc<Mutex<Inbox>>,
    /// Per remote worker: its session id, our publisher to it and our frames' numbers (a
    /// lost session's entry goes, and the session is never sent to again).
    publishers: HashMap<u32, (String, Publisher<'static>, Sequence)>,
    _frames: Subscriber<()>,
    _workers: Subscriber<()>,
    alive: Option<LivelinessToken>,
    stop: Arc<AtomicBool>,
    poke: mpsc::Sender<()>,
    waker: Option<std::thread::JoinHandle<()>>,
}

impl Gateway {
    /// Listens on `opts.endpoint` for the study of `ns`, waking the coordinator's wait on
    /// the results service of `ns`.
    pub(crate) fn listen(ns: &Namespace, opts: &RemoteOptions) -> Result<Self, TransportError> {
        let keys = Keys::new(ns.study());
        let token: Arc<[u8]> = opts.token.as_bytes().into();
        let cfg = config("router", Some(&opts.endpoint), None, Duration::ZERO)?;
        let session = zenoh::open(cfg)
            .wait()
            .map_err(zerr(format!("listening on {}", opts.endpoint)))?;
        let zid = session.zid().to_string();
        let inbox = Arc::new(Mutex::new(Inbox::new(ns.study(), &zid, &token)));
        let stop = Arc::new(AtomicBool::new(false));
        let (wake_tx, wake_rx) = mpsc::channel::<()>();
        let waker = spawn_waker(ns, wake_rx, stop.clone())?;
        let (ib, tx) = (inbox.clone(), wake_tx.clone());
        let frames = session
            .declare_subscriber(keys.all_to_coordinator())
            .callback(move |s: Sample| {
                let session = last_chunk(s.key_expr().as_str());
                if let Ok(mut ib) = ib.lock() {
                    if s.payload().len() > MAX_PAYLOAD {
                        // Refused without copying it.
                        ib.refuse(session, "oversized");
                    } else {
                        ib.accept(session, &s.payload().to_bytes());
                    }
                }
                let _ = tx.send(());
            })
            .wait()
            .map_err(zerr("subscribing to the workers' frames"))?;
        let (ib, tx) = (inbox.clone(), wake_tx.clone());
        let workers = session
            .liveliness()
            .declare_subscriber(keys.all_workers_alive())
            .callback(move |s: Sample| {
                if s.kind() != SampleKind::Delete {
                    return;
                }
                if let Ok(mut ib) = ib.lock() {
                    ib.session_lost(last_chunk(s.key_expr().as_str()));
                }
                let _ = tx.send(());
            })
            .wait()
            .map_err(zerr("watching the workers' liveliness"))?;
        let alive = session
            .liveliness()
            .declare_token(keys.coordinator_alive(&zid))
            .wait()
            .map_err(zerr("declaring the coordinator's liveliness"))?;
        tracing::info!(endpoint = %opts.endpoint, study = ns.study(), "listening for remote workers");
        Ok(Self {
            session,
            keys,
            study: ns.study().to_owned(),
            zid,
            token,
            inbox,
            publishers: HashMap::new(),
            _frames: frames,
            _workers: workers,
            alive: Some(alive),
            stop,
            poke: wake_tx,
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
                .inbox
                .lock()
                .ok()
                .and_then(|ib| ib.session_of(worker).map(str::to_owned))
                .ok_or(TransportError::WorkerIndex { index: worker })?;
            let p = self
                .session
                .declare_publisher(self.keys.to_worker(&zid))
                .congestion_control(CongestionControl::Block)
                .wait()
                .map_err(zerr("publisher to a remote worker"))?;
            self.publishers
                .insert(worker, (zid, p, Sequence::default()));
        }
        let (zid, p, sequence) = self
            .publishers
            .get_mut(&worker)
            .ok_or(TransportError::WorkerIndex { index: worker })?;
        let ctx = Context {
            direction: Direction::ToWorker,
            study: &self.study,
            coordinator: &self.zid,
            session: zid,
        };
        // One thread sends (`&mut self`): numbers leave in order.
        let seq = sequence.advance();
        p.put(envelope::seal(&self.token, &ctx, seq, frame))
            .wait()
            .map_err(zerr("sending to a remote worker"))
    }

    pub(crate) fn drain(&self, f: &mut dyn FnMut(Result<Message, FrameError>)) {
        if let Ok(mut ib) = self.inbox.lock() {
            ib.drain(f);
        }
    }

    /// Remote workers whose connection was lost since the last call (their publishers go).
    pub(crate) fn take_lost(&mut self) -> Vec<u32> {
        let lost = self
            .inbox
            .lock()
            .map(|mut ib| ib.take_lost())
            .unwrap_or_default();
        for w in &lost {
            self.publishers.remove(w);
        }
        lost
    }
}

impl Drop for Gateway {
    fn drop(&mut self) {
        // Withdraw our liveliness token first: the workers see the coordinator go at once
        // and none joins it on its way out. Then stop the waker without waiting for its
        // timeout; the session closes (delivering what was put) when the fields drop.
        if let Some(t) = self.alive.take() {
            let _ = t.undeclare().wait();
        }
        self.stop.store(true, Ordering::SeqCst);
        let _ = self.poke.send(());
        if let Some(h) = self.waker.take() {
            let _ = h.join();
        }
    }
}

/// The thread that turns "a frame arrived" into an iceoryx2 notification (iceoryx2 ports
/// are not `Send`, so it owns its node and notifier); ends with the gateway.
fn spawn_waker(
    ns: &Namespace,
    rx: mpsc::Receiver<()>,
    stop: Arc<AtomicBool>,
) -> Result<std::thread::JoinHandle<()>, TransportError> {
    let (ready_tx, ready_rx) = mpsc::channel::<Result<(), TransportError>>();
    let (ns, name) = (ns.clone(), ns.results_service());
    let failed = |detail: String| TransportError::Zenoh {
        what: "starting the gateway's waker thread".into(),
        detail,
    };
    let h = std::thread::Builder::new()
        .name("zenoh-waker".into())
        .spawn(move || {
            let notifier = match crate::transport::event_notifier(&ns, "zenoh-gateway", &name) {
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
        .map_err(|e| failed(e.to_string()))?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(h),
        Ok(Err(e)) => Err(e),
        Err(_) => Err(failed("it ended early".into())),
    }
}

const UNKNOWN: u8 = 0;
const ALIVE: u8 = 1;
const GONE: u8 = 2;

/// A sender of frames to the coordinator, cloneable across a worker's threads.
#[derive(Clone)]
pub(crate) struct RemoteSender {
    publisher: Arc<Publisher<'static>>,
    /// Our frames' numbers, locked across each put so that they leave in order whichever
    /// thread sends.
    sequence: Arc<Mutex<Sequence>>,
    token: Arc<[u8]>,
    study: Arc<str>,
    coordinator: Arc<str>,
    zid: Arc<str>,
}

impl RemoteSender {
    /// What this worker's envelopes bind, one way or the other.
    fn context(&self, direction: Direction) -> Context<'_> {
        Context {
            direction,
            study: &self.study,
            coordinator: &self.coordinator,
            session: &self.zid,
        }
    }

    pub(crate) fn send(&self, msg: &Message) -> Result<(), TransportError> {
        let frame = codec::encode(msg)?;
        let ctx = self.context(Direction::ToCoordinator);
        // A poisoned lock only means another thread panicked mid-send: the counter is fine.
        let mut sequence = self.sequence.lock().unwrap_or_else(|p| p.into_inner());
        let seq = sequence.advance();
        self.publisher
            .put(envelope::seal(&self.token, &ctx, seq, &frame))
            .wait()
            .map_err(zerr("sending to the coordinator"))
    }
}

/// A worker's zenoh side: a client session connected to the coordinator's endpoint.
pub(crate) struct RemoteWorker {
    _session: Session,
    /// Our session's envelopes, both ways (its fields are the session's identity).
    sender: RemoteSender,
    frames: Subscriber<FifoChannelHandler<Sample>>,
    pending: Mutex<VecDeque<Sample>>,
    /// The coordinator's frames admitted so far (replays refused).
    window: Mutex<Window>,
    coordinator: Arc<AtomicU8>,
    _watch: Subscriber<()>,
    _alive: LivelinessToken,
}

/// Opens a client session to `endpoint`, retrying until `timeout`; gives up early on SIGTERM.
/// Returns the session and the zenoh id of the router it is connected to (the coordinator).
fn connect_session(endpoint: &str, timeout: Duration) -> Result<(Session, String), TransportError> {
    let deadline = Instant::now() + timeout;
    loop {
        if crate::transport::termination_requested() {
            return Err(TransportError::Interrupted);
        }
        let left = deadline.saturating_duration_since(Instant::now());
        let cfg = config("client", None, Some(endpoint), left.min(ATTEMPT))?;
        match zenoh::open(cfg).wait() {
            Ok(s) => {
                // A client has exactly one router: its peer on the connection.
                let router = s.info().routers_zid().wait().next();
                match router {
                    Some(r) => return Ok((s, r.to_string())),
                    None if Instant::now() >= deadline => {
                        return Err(TransportError::Unreachable {
                            endpoint: endpoint.to_owned(),
                            seconds: timeout.as_secs(),
                            detail: "connected, but to no router".into(),
                        })
                    }
                    None => continue,
                }
            }
            Err(e) if Instant::now() >= deadline => {
                return Err(TransportError::Unreachable {
                    endpoint: endpoint.to_owned(),
                    seconds: timeout.as_secs(),
                    detail: e.to_string(),
                })
            }
            Err(_) => {}
        }
    }
}

impl RemoteWorker {
    pub(crate) fn connect(
        opts: &RemoteOptions,
        study: &str,
        connect_timeout: Duration,
    ) -> Result<Self, TransportError> {
        let keys = Keys::new(study);
        let (session, coordinator_zid) = connect_session(&opts.endpoint, connect_timeout)?;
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
        let (c, ours) = (coordinator.clone(), coordinator_zid.clone());
        let foreign = AtomicU64::new(0);
        // Only the token of our coordinator's session counts. It is the router we are
        // connected to, so its token reaches us from it and nobody else: zenoh forwards one
        // declaration per key expression to a subscriber, and withdraws it only when the last
        // token on that key goes, which for ours is when its session closes or loses the
        // link to us. Anyone else's token under `alive/coordinator/*` (a client with no
        // token at all can declare one) is logged and ignored.
        let watch = session
            .liveliness()
            .declare_subscriber(keys.any_coordinator_alive())
            .history(true)
            .callback(move |s: Sample| {
                let theirs = last_chunk(s.key_expr().as_str());
                if theirs != ours {
                    let foreign = foreign.fetch_add(1, Ordering::Relaxed) + 1;
                    if foreign <= 4 || foreign.is_power_of_two() {
                        tracing::warn!(
                            session = theirs,
                            ours = %ours,
                            foreign,
                            "ignoring a liveliness token under this study that is not our \
                             coordinator's"
                        );
                    }
                } else if s.kind() == SampleKind::Put {
                    let _ = c.compare_exchange(UNKNOWN, ALIVE, Ordering::SeqCst, Ordering::SeqCst);
                } else {
                    // Ours went: the coordinator ended, or the link to it was lost (zenoh
                    // may reconnect this session, even to a later phase on the same
                    // endpoint). Once gone, always gone: the coordinator has written this
                    // session off (and our envelopes name the old one); the worker comes
                    // back as a new session.
                    c.store(GONE, Ordering::SeqCst);
                }
            })
            .wait()
            .map_err(zerr("watching the coordinator's liveliness"))?;
        let alive = session
            .liveliness()
            .declare_token(keys.worker_alive(&zid))
            .wait()
            .map_err(zerr("declaring our liveliness"))?;
        debug_assert!(is_session_id(&zid));
        Ok(Self {
            _session: session,
            sender: RemoteSender {
                publisher: Arc::new(publisher),
                sequence: Arc::new(Mutex::new(Sequence::default())),
                token: token.clone(),
                study: study.into(),
                coordinator: coordinator_zid.as_str().into(),
                zid: zid.as_str().into(),
            },
            frames,
            pending: Mutex::new(VecDeque::new()),
            window: Mutex::new(Window::default()),
            coordinator,
            _watch: watch,
            _alive: alive,
        })
    }

    /// Our zenoh session id (the last chunk of our key expressions).
    pub(crate) fn id(&self) -> String {
        self.sender.zid.to_string()
    }

    pub(crate) fn send(&self, msg: &Message) -> Result<(), TransportError> {
        self.sender.send(msg)
    }

    pub(crate) fn sender(&self) -> RemoteSender {
        self.sender.clone()
    }

    pub(crate) fn wait(&self, timeout: Duration) -> Result<Wake, TransportError> {
        if crate::transport::termination_requested() {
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
        Ok(if crate::transport::termination_requested() {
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
        let ctx = self.sender.context(Direction::ToWorker);
        let mut window = self.window.lock().unwrap_or_else(|p| p.into_inner());
        for s in batch {
            if s.payload().len() > MAX_PAYLOAD {
                f(Err(FrameError::Refused("an oversized payload".into())));
                continue;
            }
            let bytes = s.payload().to_bytes();
            match envelope::unseal(&self.sender.token, &ctx, &bytes) {
                Some((seq, frame)) if window.admit(seq) => {
                    f(codec::decode(frame).map_err(FrameError::Decode))
                }
                Some(_) => f(Err(FrameError::Refused(
                    "a replayed or out-of-order frame".into(),
                ))),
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

    /// Whether the coordinator was seen and is gone (for good: see `connect`).
    pub(crate) fn coordinator_gone(&self) -> bool {
        self.coordinator.load(Ordering::SeqCst) == GONE
    }
}

/// Raw access to a study's key expressions for fault-injection tests: a client session
/// that puts arbitrary payloads where workers or the coordinator would.
pub struct Injector {
    session: Session,
    coordinator: String,
    keys: Keys,
}

impl Injector {
    /// Connects to `endpoint` for study `study`.
    pub fn connect(endpoint: &str, study: &str) -> Result<Self, TransportError> {
        let (session, coordinator) = connect_session(endpoint, Duration::from_secs(10))?;
        Ok(Self {
            session,
            coordinator,
            keys: Keys::new(study),
        })
    }

    /// The zenoh session id of the coordinator it is connected to.
    pub fn coordinator(&self) -> &str {
        &self.coordinator
    }

    /// Puts `payload` on the key of worker session `session` towards the coordinator.
    pub fn to_coordinator(&self, session: &str, payload: &[u8]) -> Result<(), TransportError> {
        self.put(self.keys.to_coordinator(session), payload)
    }

    /// Puts `payload` on the task key of worker session `session` (`*`: every worker).
    pub fn to_worker(&self, session: &str, payload: &[u8]) -> Result<(), TransportError> {
        self.put(self.keys.to_worker(session), payload)
    }

    fn put(&self, key: String, payload: &[u8]) -> Result<(), TransportError> {
        self.session
            .put(key, payload.to_vec())
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(zerr("injecting"))
    }

    /// Declares a coordinator's liveliness token for session id `zid` under the study, as
    /// any client on the network can (no token needed); withdrawn when the handle drops.
    pub fn declare_coordinator_alive(&self, zid: &str) -> Result<InjectedToken, TransportError> {
        self.session
            .liveliness()
            .declare_token(self.keys.coordinator_alive(zid))
            .wait()
            .map(InjectedToken)
            .map_err(zerr("declaring a liveliness token"))
    }

    /// Every payload put on the study's task and result keys during `span`, with its key
    /// expression, in order of arrival (what anyone who can reach the port can record).
    pub fn record(&self, span: Duration) -> Result<Vec<(String, Vec<u8>)>, TransportError> {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let mut subs = Vec::new();
        for key in [self.keys.to_worker("*"), self.keys.all_to_coordinator()] {
            let seen = seen.clone();
            subs.push(
                self.session
                    .declare_subscriber(key)
                    .callback(move |s: Sample| {
                        if let Ok(mut v) = seen.lock() {
                            v.push((s.key_expr().to_string(), s.payload().to_bytes().to_vec()));
                        }
                    })
                    .wait()
                    .map_err(zerr("recording"))?,
            );
        }
        std::thread::sleep(span);
        drop(subs);
        let v = seen.lock().map(|mut v| std::mem::take(&mut *v));
        Ok(v.unwrap_or_default())
    }

    /// Puts recorded payloads again, each on its own key.
    pub fn replay(&self, recorded: &[(String, Vec<u8>)]) -> Result<(), TransportError> {
        for (key, payload) in recorded {
            self.put(key.clone(), payload)?;
        }
        Ok(())
    }
}

/// A liveliness token declared by an [`Injector`]; withdrawn on drop.
pub struct InjectedToken(#[allow(dead_code)] LivelinessToken);
