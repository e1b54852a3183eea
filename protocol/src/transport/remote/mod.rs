//! The cross-host leg of the bus: the same frames over Eclipse zenoh (TCP), for workers on
//! other machines. Built only with the crate feature `zenoh`; without it, asking for a remote
//! endpoint is an error that says how to rebuild.
//!
//! Layout on the zenoh network, all under `stickslip/<study>/` so that two studies on one
//! network never see each other's traffic:
//! - `c2w/<zid>`: coordinator → the remote worker whose zenoh session id is `<zid>`;
//! - `w2c/<zid>`: that worker → coordinator;
//! - `alive/coordinator/<zid>` and `alive/w/<zid>`: liveliness tokens; zenoh drops them when a
//!   session's connection is lost, which is how each side notices the other's death (a
//!   remote worker cannot be watched by PID or by iceoryx2 node).
//!
//! Every payload is an *envelope* (module `envelope`): one codec frame behind a MAC keyed by the
//! study's token over the direction, the study id, the coordinator's session id (random per
//! listening session) and the worker's session id of the key it is put on.
//! The token itself never crosses the network; a payload whose MAC does not verify is refused
//! and counted, never decoded, and one session cannot speak for another (its session id is
//! in the MAC). TCP is not encrypted: anyone who can reach the port may *read* the frames
//! (parameter points and results), not forge or alter them.
//!
//! The coordinator gives each remote worker an index from [`REMOTE_BASE`] on, on its first
//! valid hello, and rewrites the worker id of every frame from that session (module `inbox`), so a
//! remote worker never needs to know its index and two hosts cannot collide. A session that
//! was lost is never taken back: its worker must reconnect as a new session.
//!
//! Network hygiene: every configuration made here turns multicast and gossip scouting off and
//! names its endpoints explicitly.

use super::TransportError;

/// Whether this build carries the zenoh transport (the crate feature `zenoh`).
pub const AVAILABLE: bool = cfg!(feature = "zenoh");

/// First index given to a remote worker (local workers use `0..MAX_WORKERS`).
pub const REMOTE_BASE: u32 = 1_000_000;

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
        // Host names, IPv4 and bracketed IPv6 addresses; nothing that could break out of the
        // quoted string of the zenoh configuration.
        if !host
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b".-:[]_".contains(&b))
        {
            return Err(bad(
                "the host may hold letters, digits and . - : [ ] _ only",
            ));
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
    /// The liveliness token of the coordinator whose zenoh session id is `zid`.
    pub fn coordinator_alive(&self, zid: &str) -> String {
        format!("{}/alive/coordinator/{zid}", self.base)
    }
    /// Every coordinator's liveliness token.
    pub fn any_coordinator_alive(&self) -> String {
        format!("{}/alive/coordinator/*", self.base)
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

/// Whether `chunk` has the form of a zenoh session id (1-32 lowercase hex digits); anything
/// else on a session's key (a wildcard, a made-up name) is refused.
pub fn is_session_id(chunk: &str) -> bool {
    (1..=32).contains(&chunk.len())
        && chunk
            .bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
}

#[cfg(feature = "zenoh")]
pub mod envelope;
#[cfg(feature = "zenoh")]
mod inbox;
#[cfg(feature = "zenoh")]
mod session;

#[cfg(feature = "zenoh")]
pub(crate) use session::{Gateway, RemoteSender, RemoteWorker};
#[cfg(feature = "zenoh")]
pub use session::{InjectedToken, Injector};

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
        pub(crate) fn listen(_: &Namespace, _: &RemoteOptions) -> Result<Self, TransportError> {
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
        pub(crate) fn take_lost(&mut self) -> Vec<u32> {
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
        pub(crate) fn coordinator_gone(&self) -> bool {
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

#[cfg(test)]
mod tests {
    use super::*;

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
            "tcp/ho\"st:7447",
            "tcp/host name:7447",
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
    fn session_ids_are_recognised() {
        assert!(is_session_id("8ebf052ccce5346fff53a78b549eb4a2"));
        assert!(is_session_id("f00d"));
        for bad in ["", "*", "**", "F00D", "xyz", &"a".repeat(33), "ab/cd"] {
            assert!(!is_session_id(bad), "{bad}");
        }
    }

    #[test]
    fn keys_separate_studies() {
        let (a, b) = (Keys::new("a"), Keys::new("b"));
        assert_ne!(a.to_worker("z"), b.to_worker("z"));
        assert_eq!(a.all_to_coordinator(), "stickslip/a/w2c/*");
        assert_eq!(last_chunk(&a.to_coordinator("abc")), "abc");
    }
}
