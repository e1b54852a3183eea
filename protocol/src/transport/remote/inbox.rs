//! The coordinator's bookkeeping of remote sessions, free of zenoh so that it is unit-tested:
//! which payloads are accepted, which index each session gets, which sessions are lost.

use super::envelope::{self, Context, Direction, Window};
use super::{is_session_id, REMOTE_BASE};
use crate::codec;
use crate::messages::Message;
use crate::transport::{claimed_worker, FrameError};
use std::collections::{HashMap, HashSet, VecDeque};

/// Distinct refused sessions logged one by one; after that, refusals are only counted.
const LOGGED_REFUSALS: usize = 8;

/// What the gateway's callbacks share with the coordinator.
#[derive(Debug)]
pub(crate) struct Inbox {
    study: String,
    coordinator: String,
    token: Vec<u8>,
    frames: VecDeque<Message>,
    /// Frames that verified but did not decode (only a token holder can send them).
    undecodable: VecDeque<FrameError>,
    refused: u64,
    refused_logged: HashSet<String>,
    by_session: HashMap<String, u32>,
    by_index: HashMap<u32, String>,
    /// Sequence numbers admitted per session (only after a tag verified: nobody without the
    /// token can add an entry).
    windows: HashMap<String, Window>,
    lost_sessions: HashSet<String>,
    lost: Vec<u32>,
    next: u32,
}

/// Largest payload looked at: a frame of the bus plus the envelope.
pub(crate) const MAX_PAYLOAD: usize = crate::transport::MAX_FRAME + envelope::OVERHEAD;

impl Inbox {
    /// The inbox of study `study` for the coordinator whose zenoh session id is
    /// `coordinator`.
    pub(crate) fn new(study: &str, coordinator: &str, token: &[u8]) -> Self {
        Self {
            study: study.to_owned(),
            coordinator: coordinator.to_owned(),
            token: token.to_vec(),
            frames: VecDeque::new(),
            undecodable: VecDeque::new(),
            refused: 0,
            refused_logged: HashSet::new(),
            by_session: HashMap::new(),
            by_index: HashMap::new(),
            windows: HashMap::new(),
            lost_sessions: HashSet::new(),
            lost: Vec::new(),
            next: 0,
        }
    }

    /// Counts a refused payload (logging the first of a few sessions).
    pub(crate) fn refuse(&mut self, session: &str, why: &str) {
        self.refused += 1;
        if self.refused_logged.len() < LOGGED_REFUSALS
            && self.refused_logged.insert(session.to_owned())
        {
            tracing::warn!(
                session,
                "refused a frame: {why} (further ones from this session are only counted)"
            );
            if self.refused_logged.len() == LOGGED_REFUSALS {
                tracing::warn!("refusals from other sessions are only counted from now on");
            }
        }
    }

    /// A payload put on the key of session `session`: verified, decoded, its worker id
    /// replaced by the index of that session (given on the session's first hello).
    pub(crate) fn accept(&mut self, session: &str, bytes: &[u8]) {
        if !is_session_id(session) {
            return self.refuse(session, "not a session id");
        }
        if bytes.len() > MAX_PAYLOAD {
            return self.refuse(session, "oversized");
        }
        if self.lost_sessions.contains(session) {
            return self.refuse(session, "a session that was lost (it must reconnect)");
        }
        let ctx = Context {
            direction: Direction::ToCoordinator,
            study: &self.study,
            coordinator: &self.coordinator,
            session,
        };
        let Some((seq, frame)) = envelope::unseal(&self.token, &ctx, bytes) else {
            return self.refuse(session, "wrong or missing token");
        };
        let fresh = match self.windows.get_mut(session) {
            Some(w) => w.admit(seq),
            None => self
                .windows
                .entry(session.to_owned())
                .or_default()
                .admit(seq),
        };
        if !fresh {
            return self.refuse(session, "a replayed or out-of-order frame");
        }
        let mut msg = match codec::decode(frame) {
            Ok(m) => m,
            Err(e) => {
                self.undecodable.push_back(FrameError::Decode(e));
                return;
            }
        };
        let index = match (&msg, self.by_session.get(session)) {
            (_, Some(&i)) => i,
            (Message::Hello(_), None) => {
                let Some(i) = REMOTE_BASE.checked_add(self.next) else {
                    return self.refuse(session, "no worker index left");
                };
                self.next += 1;
                self.by_session.insert(session.to_owned(), i);
                self.by_index.insert(i, session.to_owned());
                tracing::info!(session, worker = i, "remote worker joined");
                i
            }
            (_, None) => return self.refuse(session, "a frame before its hello"),
        };
        match &mut msg {
            Message::Hello(h) => h.worker_id = index,
            Message::Heartbeat(h) => h.worker_id = index,
            Message::Result(r) => r.worker_id = index,
            // Coordinator → worker messages have no business here; the dispatcher rejects
            // them as unexpected.
            Message::Task(_) | Message::Shutdown => {}
        }
        self.frames.push_back(msg);
    }

    /// Session `session`'s connection is gone: its index is reported once by
    /// [`Inbox::take_lost`], frames of it not yet handed over are dropped, and later ones
    /// refused.
    pub(crate) fn session_lost(&mut self, session: &str) {
        let Some(i) = self.by_session.get(session).copied() else {
            return;
        };
        if self.lost_sessions.insert(session.to_owned()) {
            // Info, not a warning: this is also how every study's end looks. The
            // dispatcher warns when a worker it counted on is gone.
            tracing::info!(session, worker = i, "remote worker lost");
            self.lost.push(i);
            self.frames.retain(|m| claimed_worker(m) != Some(i));
        }
    }

    /// The session of index `worker`, while it is not lost.
    pub(crate) fn session_of(&self, worker: u32) -> Option<&str> {
        self.by_index
            .get(&worker)
            .map(String::as_str)
            .filter(|s| !self.lost_sessions.contains(*s))
    }

    /// Hands over the accepted frames, then the undecodable ones, then one summary of the
    /// refusals since the last call.
    pub(crate) fn drain(&mut self, f: &mut dyn FnMut(Result<Message, FrameError>)) {
        for m in self.frames.drain(..) {
            f(Ok(m));
        }
        for e in self.undecodable.drain(..) {
            f(Err(e));
        }
        if self.refused > 0 {
            let n = std::mem::take(&mut self.refused);
            f(Err(FrameError::Refused(format!(
                "{n} frame(s) without a valid token or from no known session"
            ))));
        }
    }

    /// Indices of sessions lost since the last call.
    pub(crate) fn take_lost(&mut self) -> Vec<u32> {
        std::mem::take(&mut self.lost)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::{Capabilities, Heartbeat, Hello};

    const STUDY: &str = "s1";
    const COORD: &str = "c0de";
    const TOKEN: &[u8] = b"token";
    const A: &str = "aaaa";
    const B: &str = "bbbb";

    /// Numbers frames as a sender would: 1, 2, 3, ... whatever the session.
    fn seq() -> u64 {
        use std::sync::atomic::{AtomicU64, Ordering};
        static N: AtomicU64 = AtomicU64::new(1);
        N.fetch_add(1, Ordering::SeqCst)
    }

    fn sealed(session: &str, token: &[u8], msg: &Message) -> Vec<u8> {
        sealed_for(COORD, session, token, msg)
    }

    fn sealed_for(coordinator: &str, session: &str, token: &[u8], msg: &Message) -> Vec<u8> {
        let ctx = Context {
            direction: Direction::ToCoordinator,
            study: STUDY,
            coordinator,
            session,
        };
        envelope::seal(token, &ctx, seq(), &codec::encode(msg).unwrap())
    }

    fn hello(claimed: u32) -> Message {
        Message::Hello(Hello {
            worker_id: claimed,
            pid: 7,
            protocol: crate::PROTOCOL_VERSION,
            capabilities: Capabilities {
                lle: true,
                spectrum: true,
                max_in_flight: 2,
                model: None,
            },
        })
    }

    fn beat(claimed: u32) -> Message {
        Message::Heartbeat(Heartbeat {
            worker_id: claimed,
            in_flight: 0,
            completed: 0,
        })
    }

    fn drained(inbox: &mut Inbox) -> (Vec<Message>, Vec<FrameError>) {
        let (mut ok, mut err) = (Vec::new(), Vec::new());
        inbox.drain(&mut |r| match r {
            Ok(m) => ok.push(m),
            Err(e) => err.push(e),
        });
        (ok, err)
    }

    #[test]
    fn sessions_get_their_own_indices_and_cannot_claim_others() {
        let mut inbox = Inbox::new(STUDY, COORD, TOKEN);
        inbox.accept(A, &sealed(A, TOKEN, &hello(0)));
        inbox.accept(B, &sealed(B, TOKEN, &hello(0)));
        // B claims A's index in its heartbeat: the claim is overwritten with B's own.
        inbox.accept(B, &sealed(B, TOKEN, &beat(REMOTE_BASE)));
        // A repeats its hello: same index.
        inbox.accept(A, &sealed(A, TOKEN, &hello(5)));
        let (ok, err) = drained(&mut inbox);
        assert!(err.is_empty(), "{err:?}");
        let ids: Vec<u32> = ok.iter().map(|m| claimed_worker(m).unwrap()).collect();
        assert_eq!(
            ids,
            vec![REMOTE_BASE, REMOTE_BASE + 1, REMOTE_BASE + 1, REMOTE_BASE]
        );
        assert_eq!(inbox.session_of(REMOTE_BASE), Some(A));
        assert_eq!(inbox.session_of(REMOTE_BASE + 1), Some(B));
    }

    #[test]
    fn payloads_without_the_token_or_out_of_place_are_refused() {
        let mut inbox = Inbox::new(STUDY, COORD, TOKEN);
        inbox.accept(A, &sealed(A, b"wrong", &hello(0))); // wrong token
        inbox.accept(A, &codec::encode(&hello(0)).unwrap()); // no envelope
        inbox.accept(B, &sealed(A, TOKEN, &hello(0))); // A's payload on B's key
        inbox.accept("*", &sealed("*", TOKEN, &hello(0))); // not a session id
        inbox.accept(A, &sealed(A, TOKEN, &beat(0))); // a heartbeat before any hello
        inbox.accept(A, &vec![0u8; MAX_PAYLOAD + 1]); // oversized
        inbox.accept(A, &sealed_for("c0df", A, TOKEN, &hello(0))); // an earlier coordinator's
        let (ok, err) = drained(&mut inbox);
        assert!(ok.is_empty(), "{ok:?}");
        assert_eq!(err.len(), 1, "one summary: {err:?}");
        assert!(
            matches!(&err[0], FrameError::Refused(s) if s.starts_with("7 frame(s)")),
            "{err:?}"
        );
        assert_eq!(inbox.session_of(REMOTE_BASE), None, "nobody joined");
        let (ok, err) = drained(&mut inbox);
        assert!(ok.is_empty() && err.is_empty(), "the count was reset");
    }

    #[test]
    fn a_verified_frame_that_does_not_decode_is_reported() {
        let mut inbox = Inbox::new(STUDY, COORD, TOKEN);
        let ctx = Context {
            direction: Direction::ToCoordinator,
            study: STUDY,
            coordinator: COORD,
            session: A,
        };
        inbox.accept(A, &envelope::seal(TOKEN, &ctx, 1, b"SSLP\x63\x00garbage"));
        let (ok, err) = drained(&mut inbox);
        assert!(ok.is_empty());
        assert!(matches!(err.as_slice(), [FrameError::Decode(_)]), "{err:?}");
    }

    #[test]
    fn replayed_and_reordered_frames_are_refused_before_decoding() {
        let mut inbox = Inbox::new(STUDY, COORD, TOKEN);
        let (h, b1, b2) = (
            sealed(A, TOKEN, &hello(0)),
            sealed(A, TOKEN, &beat(0)),
            sealed(A, TOKEN, &beat(0)),
        );
        inbox.accept(A, &h);
        inbox.accept(A, &b2);
        inbox.accept(A, &h); // replayed
        inbox.accept(A, &b2); // replayed
        inbox.accept(A, &b1); // older than one admitted
                              // Another session's numbers are its own.
        inbox.accept(B, &sealed(B, TOKEN, &hello(0)));
        let (ok, err) = drained(&mut inbox);
        assert_eq!(ok.len(), 3, "{ok:?}");
        assert!(
            matches!(&err[..], [FrameError::Refused(s)] if s.starts_with("3 frame(s)")),
            "{err:?}"
        );
        // A forged number does not advance the window: a wrong-token frame numbered high is
        // refused for its token, and the session's next genuine frame still passes.
        let ctx = Context {
            direction: Direction::ToCoordinator,
            study: STUDY,
            coordinator: COORD,
            session: A,
        };
        let beat_frame = codec::encode(&beat(0)).unwrap();
        inbox.accept(A, &envelope::seal(b"wrong", &ctx, u64::MAX, &beat_frame));
        inbox.accept(A, &sealed(A, TOKEN, &beat(0)));
        let (ok, err) = drained(&mut inbox);
        assert_eq!((ok.len(), err.len()), (1, 1), "{ok:?} {err:?}");
    }

    #[test]
    fn a_lost_session_is_reported_once_and_never_taken_back() {
        let mut inbox = Inbox::new(STUDY, COORD, TOKEN);
        inbox.accept(A, &sealed(A, TOKEN, &hello(0)));
        inbox.accept(A, &sealed(A, TOKEN, &beat(0)));
        // Lost before the coordinator drained: its pending frames go too, so a hello cannot
        // make a dead worker ready after its loss was handled.
        inbox.session_lost(A);
        inbox.session_lost(A);
        inbox.session_lost(B); // never joined: nothing
        assert_eq!(inbox.take_lost(), vec![REMOTE_BASE]);
        assert!(inbox.take_lost().is_empty());
        let (ok, _) = drained(&mut inbox);
        assert!(ok.is_empty(), "{ok:?}");
        // It comes back with the same session id (zenoh reconnected it): refused.
        inbox.accept(A, &sealed(A, TOKEN, &hello(0)));
        let (ok, err) = drained(&mut inbox);
        assert!(ok.is_empty() && err.len() == 1, "{ok:?} {err:?}");
        assert_eq!(inbox.session_of(REMOTE_BASE), None);
    }
}
