//! The zenoh leg's envelope: `SSZ2` + a 32-byte HMAC-SHA3-256 tag + one codec frame. The tag
//! is keyed by the study's token and covers the direction, the study id, the coordinator's
//! zenoh session id (random per listening session), the worker's session id (the key
//! expression the payload is put on), and the frame, so that
//! - the token never crosses the network (a subscriber learns nothing it can reuse);
//! - a payload cannot be moved to another study, another worker's key, the other direction,
//!   or another coordinator session (a later phase of the same study and token);
//! - a frame cannot be altered.
//!
//! Replaying a captured payload on its own key within the same coordinator session is
//! possible and harmless: tasks are pure functions of their contents, a repeated result is a
//! duplicate or stale (the ledger takes one result per task attempt, from its holder), a
//! repeated hello or heartbeat changes nothing, and a session's shutdown is sent once, at its
//! end.

use hmac::{Hmac, Mac};
use sha3::Sha3_256;

/// Magic of an envelope (distinct from the codec's `SSLP`).
const MAGIC: [u8; 4] = *b"SSZ2";

/// Length of the tag.
const TAG: usize = 32;

/// Bytes an envelope adds to its frame.
pub const OVERHEAD: usize = MAGIC.len() + TAG;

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

fn mac(token: &[u8], ctx: &Context<'_>, frame: &[u8]) -> Hmac<Sha3_256> {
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
    m.update(frame);
    m
}

/// Wraps `frame` for `ctx` with `token`.
pub fn seal(token: &[u8], ctx: &Context<'_>, frame: &[u8]) -> Vec<u8> {
    let tag = mac(token, ctx, frame).finalize().into_bytes();
    let mut out = Vec::with_capacity(OVERHEAD + frame.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&tag);
    out.extend_from_slice(frame);
    out
}

/// The frame inside `bytes` if its tag verifies for `ctx` and `token` (compared in constant
/// time); `None` for anything else.
pub fn unseal<'a>(token: &[u8], ctx: &Context<'_>, bytes: &'a [u8]) -> Option<&'a [u8]> {
    let rest = bytes.strip_prefix(&MAGIC[..])?;
    let (tag, frame) = rest.split_at_checked(TAG)?;
    mac(token, ctx, frame).verify_slice(tag).ok()?;
    Some(frame)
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
        let sealed = seal(b"secret", &CTX, frame);
        assert_eq!(unseal(b"secret", &CTX, &sealed), Some(&frame[..]));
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
        assert_eq!(unseal(b"secret", &CTX, frame), None, "no envelope");
        assert_eq!(unseal(b"secret", &CTX, &sealed[..20]), None, "torn");
        assert_eq!(unseal(b"secret", &CTX, b""), None);
    }

    /// RFC 2104 HMAC over SHA3-256, checked against an independent computation (Python's
    /// `hmac.new(b"key", b"w2c\0s1\0c0de\0f00d\0frame", hashlib.sha3_256)`).
    #[test]
    fn the_tag_is_standard_hmac_sha3_256() {
        let sealed = seal(b"key", &CTX, b"frame");
        let hex: String = sealed[4..36].iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(hex, EXPECTED_TAG);
    }

    const EXPECTED_TAG: &str = "3541e3954ebed61d6edca447aea9500b405e3ef40fce8cf0ae3a02c7fd3f5cab";
}
