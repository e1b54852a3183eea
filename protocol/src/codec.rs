//! The one place that turns messages into bytes and back.
//!
//! Frame: the magic `SSLP`, the protocol version as little-endian `u16`, then the message in
//! bincode 2.0.1's standard configuration (variable-length integers, little-endian). Swapping
//! the codec (bincode is unmaintained, RUSTSEC-2025-0141) changes this file and its byte
//! vectors only.

use crate::messages::Message;
use crate::PROTOCOL_VERSION;

/// First bytes of every frame.
pub const MAGIC: [u8; 4] = *b"SSLP";

/// Largest frame accepted or produced (bytes).
pub const MAX_MESSAGE_BYTES: usize = 64 * 1024;

const HEADER: usize = MAGIC.len() + 2;

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_MESSAGE_BYTES>()
}

/// Why a frame could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// Shorter than the header.
    #[error("truncated frame: {len} bytes, the header alone has {HEADER}")]
    Truncated {
        /// Bytes received.
        len: usize,
    },
    /// Not a frame of this protocol.
    #[error("bad magic {found:?}, expected {MAGIC:?}")]
    BadMagic {
        /// The first four bytes.
        found: [u8; 4],
    },
    /// A frame of another protocol version.
    #[error("protocol version {found}, this build speaks {expected}")]
    Version {
        /// Version in the frame.
        found: u16,
        /// Our version.
        expected: u16,
    },
    /// Larger than [`MAX_MESSAGE_BYTES`].
    #[error("frame of {len} bytes exceeds the limit of {max}")]
    TooLarge {
        /// Bytes received.
        len: usize,
        /// The limit.
        max: usize,
    },
    /// The body does not decode as a message.
    #[error("malformed message body: {detail}")]
    Malformed {
        /// The decoder's explanation.
        detail: String,
    },
    /// Bytes left over after the message.
    #[error("{count} trailing bytes after the message")]
    TrailingBytes {
        /// Extra bytes.
        count: usize,
    },
}

/// Why a message could not be encoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    /// The encoded message exceeds [`MAX_MESSAGE_BYTES`].
    #[error("message of {len} bytes exceeds the limit of {max}")]
    TooLarge {
        /// Encoded size.
        len: usize,
        /// The limit.
        max: usize,
    },
    /// The serialiser failed.
    #[error("cannot encode message: {detail}")]
    Serialize {
        /// The encoder's explanation.
        detail: String,
    },
}

/// Encodes a message as one frame.
pub fn encode(msg: &Message) -> Result<Vec<u8>, EncodeError> {
    let mut out = Vec::with_capacity(128);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&PROTOCOL_VERSION.to_le_bytes());
    let body =
        bincode::serde::encode_to_vec(msg, config()).map_err(|e| EncodeError::Serialize {
            detail: e.to_string(),
        })?;
    out.extend_from_slice(&body);
    if out.len() > MAX_MESSAGE_BYTES {
        return Err(EncodeError::TooLarge {
            len: out.len(),
            max: MAX_MESSAGE_BYTES,
        });
    }
    Ok(out)
}

/// Decodes one frame, checking size, magic and version before the body.
pub fn decode(bytes: &[u8]) -> Result<Message, DecodeError> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(DecodeError::TooLarge {
            len: bytes.len(),
            max: MAX_MESSAGE_BYTES,
        });
    }
    if bytes.len() < HEADER {
        return Err(DecodeError::Truncated { len: bytes.len() });
    }
    let found = [bytes[0], bytes[1], bytes[2], bytes[3]];
    if found != MAGIC {
        return Err(DecodeError::BadMagic { found });
    }
    let version = u16::from_le_bytes([bytes[4], bytes[5]]);
    if version != PROTOCOL_VERSION {
        return Err(DecodeError::Version {
            found: version,
            expected: PROTOCOL_VERSION,
        });
    }
    let (msg, used): (Message, usize) =
        bincode::serde::decode_from_slice(&bytes[HEADER..], config()).map_err(|e| {
            DecodeError::Malformed {
                detail: e.to_string(),
            }
        })?;
    let rest = bytes.len() - HEADER - used;
    if rest != 0 {
        return Err(DecodeError::TrailingBytes { count: rest });
    }
    Ok(msg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::*;
    use proptest::prelude::*;

    fn sample_task() -> Message {
        Message::Task(Task {
            task_id: 7,
            attempt: 1,
            job: Job::Oscillator {
                params: Params {
                    m: 1.0,
                    v0: 0.1,
                    d: 0.0,
                    mu_s: 0.3,
                    vs: 0.1,
                    u0: 0.1,
                    n0: 1.0,
                    sigma0: 100.0,
                    sigma1: 10.0,
                    sigma2: 0.1,
                    omega: 0.6,
                    k1: 0.75,
                    k2: 0.3,
                    mu_k: 0.15,
                    z: ZConvention::SteadyState { ratio: 0.7 },
                },
                settings: EvalSettings {
                    rtol: 1e-7,
                    atol: 1e-9,
                    h_max: 1.0,
                    max_steps: 50_000_000,
                    window_start: 150.0,
                    window_end: 250.0,
                    threshold: 1e-4,
                    root_subdivisions: 4,
                    root_tolerance: 1e-13,
                    lyapunov: Some(LyapunovSettings {
                        spectrum: false,
                        method: LyapunovMethod::Perturbation { delta: 1e-6 },
                        t_transient: 200.0,
                        t_average: 2000.0,
                        blocks: 20,
                        early_stop: Some((4, 4.0)),
                        max_growth: 10.0,
                        control_reference_only: true,
                    }),
                },
            },
        })
    }

    fn hex(b: &[u8]) -> String {
        b.iter().map(|x| format!("{x:02x}")).collect()
    }

    #[test]
    fn fixed_wire_format() {
        // Frozen byte vectors: if one of these changes, the wire format changed and
        // PROTOCOL_VERSION must be bumped.
        assert_eq!(hex(&encode(&Message::Shutdown).unwrap()), "53534c50030004");
        let hb = Message::Heartbeat(Heartbeat {
            worker_id: 3,
            in_flight: 1,
            completed: 300,
        });
        assert_eq!(
            hex(&encode(&hb).unwrap()),
            "53534c5003000303 01fb2c01".replace(' ', "")
        );
        let hello = Message::Hello(Hello {
            worker_id: 2,
            pid: 70000,
            protocol: 2,
            capabilities: Capabilities {
                lle: true,
                spectrum: true,
                max_in_flight: 2,
                model: None,
            },
        });
        assert_eq!(
            hex(&encode(&hello).unwrap()),
            "53534c5003000002fc70110100020101 02 00".replace(' ', "")
        );
        let task = encode(&sample_task()).unwrap();
        assert_eq!(
            &task[..8],
            &[0x53, 0x53, 0x4c, 0x50, 0x03, 0x00, 0x01, 0x07]
        );
        // After the attempt, the job's variant (0: the oscillator), then the first parameter,
        // M = 1.0, as IEEE-754 little-endian bytes.
        assert_eq!(task[9], 0);
        assert_eq!(&task[10..18], &1.0f64.to_le_bytes());
        assert_eq!(task.len(), 240);
        // A model's task: the variant 1, the name, the fingerprint, the vector.
        let model = encode(&Message::Task(Task {
            task_id: 7,
            attempt: 1,
            job: Job::Model {
                model: ModelId {
                    name: "b".into(),
                    fingerprint: 5,
                },
                params: vec![0.5],
                timeout_ms: 9,
            },
        }))
        .unwrap();
        assert_eq!(
            hex(&model),
            format!(
                "53534c50030001070101016205 01{} 09",
                hex(&0.5f64.to_le_bytes())
            )
            .replace(' ', "")
        );
    }

    #[test]
    fn round_trip() {
        let m = sample_task();
        assert_eq!(decode(&encode(&m).unwrap()).unwrap(), m);
        let r = Message::Result(TaskResult {
            task_id: 9,
            attempt: 2,
            worker_id: 1,
            outcome: Outcome::Failed(TaskError {
                kind: TaskErrorKind::Integration,
                message: "step size too small".into(),
            }),
            seconds: 0.25,
            stats: StepStats {
                accepted: 10,
                rejected: 1,
                rhs_calls: 68,
            },
        });
        assert_eq!(decode(&encode(&r).unwrap()).unwrap(), r);
    }

    #[test]
    fn typed_decode_errors() {
        let good = encode(&sample_task()).unwrap();
        assert_eq!(decode(&good[..3]), Err(DecodeError::Truncated { len: 3 }));
        assert!(matches!(
            decode(b"XXXX\x01\x00\x04"),
            Err(DecodeError::BadMagic { .. })
        ));
        assert_eq!(
            decode(b"SSLP\x01\x00\x04"),
            Err(DecodeError::Version {
                found: 1,
                expected: PROTOCOL_VERSION
            })
        );
        assert!(matches!(
            decode(&good[..good.len() - 5]),
            Err(DecodeError::Malformed { .. })
        ));
        let mut long = good.clone();
        long.push(0);
        assert_eq!(decode(&long), Err(DecodeError::TrailingBytes { count: 1 }));
        let huge = vec![0u8; MAX_MESSAGE_BYTES + 1];
        assert!(matches!(decode(&huge), Err(DecodeError::TooLarge { .. })));
        // An absurd length prefix must not allocate gigabytes: the limit stops it.
        let mut bomb = b"SSLP\x01\x00\x02".to_vec();
        bomb.extend_from_slice(&[0x01, 0x01, 0x01, 0x00]);
        bomb.extend_from_slice(&[0xfd, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f]);
        assert!(decode(&bomb).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 100_000, ..ProptestConfig::default() })]
        #[test]
        fn decoder_never_panics_on_garbage(bytes in proptest::collection::vec(any::<u8>(), 0..96)) {
            let _ = decode(&bytes);
        }

        #[test]
        fn decoder_never_panics_on_mutated_frames(
            pos in 0usize..239, val in any::<u8>(), cut in 0usize..239
        ) {
            let mut f = encode(&sample_task()).unwrap();
            f[pos] = val;
            f.truncate(cut.max(pos + 1));
            let _ = decode(&f);
        }
    }
}
