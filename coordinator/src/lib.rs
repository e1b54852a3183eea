//! The coordinator of stickslip: designs of experiments, the kriging surrogate and the
//! adaptive samplers that choose which parameter points the workers evaluate next.

pub mod bench_classify;
pub mod cli;
pub mod compare;
pub mod dispatch;
pub mod grid;
pub mod journal;
pub mod kriging;
pub mod lock;
pub mod metamodels;
pub mod metrics;
pub mod paper;
pub mod plot;
pub mod problem;
pub mod reference;
pub mod sampling;
pub mod study;
pub mod tplhd;
