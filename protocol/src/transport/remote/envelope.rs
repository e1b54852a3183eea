//! The zenoh leg's envelope: `SSZ3` + a 32-byte HMAC-SHA3-256 tag + an 8-byte sequence
//! number (big-endian) + one codec frame. The tag is keyed by the study's token and covers
//! the direction, the study id, the coordinator's zenoh session id (random per listening
//! session), the worker's session id (the key expression the payload is put on), the
//! sequence number and the frame, so that
//! - the token never crosses the network (a subscriber learns nothing it can reuse);
//! - a payload cannot be moved to another study, another worker's key, the other direction,
//!   or another coordinator session (a later phase of the same study and token);
//! - a frame cannot be altered;
//! - a frame cannot be replayed: each direction of each session numbers its frames 1, 2, 3,
//!   ... ([`Sequence`]), and the receiver admits a verified frame only if its number is
//!   above every number it admitted before ([`Window`]). zenoh delivers one publisher's puts
//!   in order over the session's link, and every sender holds its counter across the put,
//!   so a genuine frame is never refused; a captured one, put again, always is (before it is
//!   decoded, so it evaluates nothing).

use hmac::{Hmac, Mac};
use sha3::Sha3_256;

/// Magic of an envelope (distinct from the codec's `SSLP`; `SSZ2`, without sequence numbers,
/// is refused).
const MAGIC: [u8; 4] = *b"SSZ3";

/// Length of the tag.
const TAG: usize = 32;

/// Length of the sequence number.
const SEQ: usize = 8;

/// Bytes an envelope adds to its frame.
pub const OVERHEAD: usize = MAGIC.len() + TAG + SEQ;

/// The sender's side of one direction of one session: numbers 1, 2, 3, ... Hold it (behind
/// the same lock) across the put of the frame it numbers, so that numbers leave in order.
#[derive(Debug, Default)]
pub struct Sequence {
    last: u64,
}

impl Sequence {
    /// The number of the next frame.
    pub fn advance(&mut self) -> u64 {
        self.last += 1;
        self.last
    }
}

/// The receiver's side of one direction of one session: admits strictly increasing
/// numbers (gaps allowed: a frame lost with a link is not waited for).
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    last: u64,
}

impl Window {
    /// Whether a verified frame numbered `seq` is new; if so, it becomes the newest.
    pub fn admit(&mut self, seq: u64) -> bool {
        if seq > self.last {
            self.last = seq;
            true
        } else {
            false
        }
    }
}

/// Which way a payload travels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Coordinator → worker.
    ToWorker,
    /// Worker → coordinator.
    ToCoordinator,
}

/// What a tag binds besides the frame.
#[derive(Debug, Clone, Copy)]
pub struct Context<'a> {
    /// Which way.
    pub direction: Direction,
    /// The study id.
    pub study: &'a str,
    /// The coordinator's zenoh session id.
    pub coordinator: &'a str,
    /// The worker's session id (the last chunk of the key expression).
    pub session: &'a str,
}

fn mac(token: &[u8], ctx: &Context<'_>, seq: &[u8; SEQ], frame: &[u8]) -> Hmac<Sha3_256> {
    // HMAC takes keys of any length.
    let mut m = <Hmac<Sha3_256> as Mac>::new_from_slice(token).expect("HMAC accepts any key");
    m.update(match ctx.direction {
        Direction::ToWorker => b"c2w\0",
        Direction::ToCoordinator => b"w2c\0",
    });
    m.update(ctx.study.as_bytes());
    m.update(b"\0");
    m.update(ctx.coordinator.as_bytes());
    m.update(b"\0");
    m.update(ctx.session.as_bytes());
    m.update(b"\0");
    m.update(seq);
    m.update(frame);
    m
}

/// Wraps `frame`, numbered `seq`, for `ctx` with `token`.
pub fn seal(token: &[u8], ctx: &Context<'_>, seq: u64, frame: &[u8]) -> Vec<u8> {
    let seq = seq.to_be_bytes();
    let tag = mac(token, ctx, &seq, frame).finalize().into_bytes();
    let mut out = Vec::with_capacity(OVERHEAD + frame.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&tag);
    out.extend_from_slice(&seq);
    out.extend_from_slice(frame);
    out
}

/// The sequence number and the frame inside `bytes` if its tag verifies for `ctx` and
/// `token` (compared in constant time); `None` for anything else. Whether the number is new
/// is the receiver's [`Window`]'s business.
pub fn unseal<'a>(token: &[u8], ctx: &Context<'_>, bytes: &'a [u8]) -> Option<(u64, &'a [u8])> {
    let rest = bytes.strip_prefix(&MAGIC[..])?;
    let (tag, rest) = rest.split_at_checked(TAG)?;
    let (seq, frame) = rest.split_at_checked(SEQ)?;
    let seq: [u8; SEQ] = seq.try_into().ok()?;
    mac(token, ctx, &seq, frame).verify_slice(tag).ok()?;
    Some((u64::from_be_bytes(seq), frame))
}

#[cfg(test)]
mod tests {
    use super::*;

    const CTX: Context<'static> = Context {
        direction: Direction::ToCoordinator,
        study: "s1",
        coordinator: "c0de",
        session: "f00d",
    };

    #[test]
    fn envelopes_open_only_with_their_token_and_context() {
        let frame = b"SSLP-frame";
        let sealed = seal(b"secret", &CTX, 7, frame);
        assert_eq!(unseal(b"secret", &CTX, &sealed), Some((7, &frame[..])));
        assert!(
            !sealed.windows(6).any(|w| w == b"secret"),
            "token on the wire"
        );
        for token in [&b"secreT"[..], b"secret-longer", b""] {
            assert_eq!(unseal(token, &CTX, &sealed), None);
        }
        let moved = [
            Context {
                direction: Direction::ToWorker,
                ..CTX
            },
            Context { study: "s2", ..CTX },
            Context {
                coordinator: "c0df",
                ..CTX
            },
            Context {
                session: "beef",
                ..CTX
            },
        ];
        for ctx in &moved {
            assert_eq!(unseal(b"secret", ctx, &sealed), None, "{ctx:?}");
        }
        let mut altered = sealed.clone();
        *altered.last_mut().unwrap() ^= 1;
        assert_eq!(unseal(b"secret", &CTX, &altered), None, "altered frame");
        // A captured frame renumbered to pass a receiver's window: the tag covers the number.
        let mut renumbered = sealed.clone();
        renumbered[4 + TAG + SEQ - 1] ^= 0x10;
        assert_eq!(unseal(b"secret", &CTX, &renumbered), None, "renumbered");
        let mut old = sealed.clone();
        old[..4].copy_from_slice(b"SSZ2");
        assert_eq!(unseal(b"secret", &CTX, &old), None, "the previous format");
        assert_eq!(unseal(b"secret", &CTX, frame), None, "no envelope");
        assert_eq!(unseal(b"secret", &CTX, &sealed[..20]), None, "torn");
        assert_eq!(unseal(b"secret", &CTX, b""), None);
    }

    /// RFC 2104 HMAC over SHA3-256, checked against an independent computation (Python's
    /// `hmac.new(b"key", b"w2c\0s1\0c0de\0f00d\0" + (258).to_bytes(8, "big") + b"frame",
    /// hashlib.sha3_256)`).
    #[test]
    fn the_tag_is_standard_hmac_sha3_256() {
        let sealed = seal(b"key", &CTX, 258, b"frame");
        let hex: String = sealed[4..36].iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(hex, EXPECTED_TAG);
        assert_eq!(&sealed[36..44], &[0, 0, 0, 0, 0, 0, 1, 2]);
        assert_eq!(&sealed[44..], b"frame");
    }

    #[test]
    fn windows_admit_each_number_once_and_in_order() {
        let (mut tx, mut rx) = (Sequence::default(), Window::default());
        let sent: Vec<u64> = (0..5).map(|_| tx.advance()).collect();
        assert_eq!(sent, [1, 2, 3, 4, 5]);
        assert!(rx.admit(1) && rx.admit(2));
        assert!(!rx.admit(2), "a repeat");
        assert!(!rx.admit(1), "an old one");
        assert!(!rx.admit(0), "no frame is numbered 0");
        assert!(rx.admit(5), "a gap (frames lost with a link) is allowed");
        assert!(!rx.admit(3) && !rx.admit(4), "but not filled in later");
    }

    const EXPECTED_TAG: &str = "0376f2d63ef4afc9b5b9d69284b7106b5ba2a40caf7bb68f91bb199817b4b565";
}
