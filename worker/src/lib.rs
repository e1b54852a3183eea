//! The worker process of a study: the wire mapping of tasks and results to the numerics of
//! the `dynamics` crate, the serving loop on the bus, and the command line (`worker eval`,
//! `worker serve`, …), and models other than the oscillator (a Rust type, or an external
//! program through the command driver).

pub mod cli;
pub mod model;
pub mod serve;
pub mod wire;
