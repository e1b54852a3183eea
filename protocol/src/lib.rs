//! Wire protocol between the coordinator and the workers: message types, the codec, and
//! the iceoryx2 transport.
//!
//! This crate is the only owner of serialised types. Coordinator and worker map these to
//! and from their own types.

pub mod codec;
pub mod fnv;
pub mod messages;
pub mod signals;
pub mod transport;

/// Version of the wire protocol; a frame of another version is rejected before its body is
/// read.
///
/// History: 2 — `LyapunovSettings::method` (the paper's axis-Jacobian estimator) replaced
/// the optional perturbation size. 3 — models by name: `Task::job` (the oscillator, or a
/// model's identity and parameter vector), `Outcome::Outputs`, `Capabilities::model`, and
/// the model failure kinds.
pub const PROTOCOL_VERSION: u16 = 3;
