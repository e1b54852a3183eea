//! The numerics of stickslip, usable on their own: a Dormand–Prince integrator with dense
//! output and events, Lyapunov exponents for any [`DynamicalSystem`] (the perturbation,
//! tangent and the paper's map estimators), and the friction oscillator of Fuhg & Fau (2019)
//! with its sticking time. The only dependency is `thiserror`; the worker process, the bus
//! and the coordinator live in other crates.
//!
//! Studying your own system: implement [`DynamicalSystem`] and run [`Lyapunov`] (the
//! README's example, kept equal to it by `tests/readme_example.rs`):
//!
//! ```
//! use dynamics::prelude::*;
//!
//! struct Rossler;
//! impl DynamicalSystem for Rossler {
//!     fn dim(&self) -> usize {
//!         3
//!     }
//!     fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
//!         dy[0] = -y[1] - y[2];
//!         dy[1] = y[0] + 0.2 * y[1];
//!         dy[2] = 0.2 + y[2] * (y[0] - 5.7);
//!     }
//! }
//!
//! let e = Lyapunov::new(&Rossler).run(&[1.0, 1.0, 1.0])?;
//! println!("{e}"); // λ1 = 0.074 ± 0.008 (95 % [0.056, 0.092]) over 1000 in 10 blocks: chaotic
//! assert_eq!(e.verdict(), Verdict::Chaotic);
//! # Ok::<(), LyapunovError>(())
//! ```
//!
//! A decaying flow, whose exponents are known:
//!
//! ```
//! use dynamics::prelude::*;
//!
//! /// A damped oscillator `x'' + 0.5 x' + x = 0`: both exponents are −0.25.
//! struct Damped;
//! impl DynamicalSystem for Damped {
//!     fn dim(&self) -> usize {
//!         2
//!     }
//!     fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
//!         dy[0] = y[1];
//!         dy[1] = -0.5 * y[1] - y[0];
//!     }
//! }
//!
//! let e = Lyapunov::new(&Damped).preset(Preset::Sign).run(&[1.0, 0.0])?;
//! assert!((e.lle() + 0.25).abs() < 1e-4, "{e:?}");
//! assert_eq!(e.verdict(), Verdict::Regular);
//! # Ok::<(), LyapunovError>(())
//! ```
//!
//! Bringing the system onto its attractor first, then estimating from there (what
//! `.transient(t)` does inside one run; hold the state yourself to start several estimates
//! from it or to look at it):
//!
//! ```
//! use dynamics::prelude::*;
//!
//! struct Rossler;
//! impl DynamicalSystem for Rossler {
//!     fn dim(&self) -> usize {
//!         3
//!     }
//!     fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
//!         dy[0] = -y[1] - y[2];
//!         dy[1] = y[0] + 0.2 * y[1];
//!         dy[2] = 0.2 + y[2] * (y[0] - 5.7);
//!     }
//! }
//!
//! let mut orbit = Dopri5::new(&Rossler, 0.0, &[1.0, 1.0, 1.0], SolverOptions::default())?;
//! let x = orbit.integrate_to(500.0)?;
//! assert_eq!(orbit.t(), 500.0);
//! let e = Lyapunov::new(&Rossler).transient(0.0).start_time(500.0).run(&x)?;
//! let (lo, hi) = e.interval95();
//! assert!(lo < 0.0714 && 0.0714 < hi, "{e}"); // Sprott (2003): 0.0714
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! [`Preset::Sign`] is fast and gives the sign with an honest interval; [`Preset::Value`]
//! gives the exponent itself to 1 % at 11–700 × the cost (0.3–14 s on the fourteen flows of
//! `BENCHMARKS.md`, and [`LyapunovEstimate::met_target`] says where it stopped at its cap
//! first). `examples/user_flow.rs` studies a
//! chaotic flow defined outside the crate.

pub mod elementary;
pub mod eval;
pub mod events;
pub mod lyapunov;
pub mod model;
pub mod ode;
pub mod parallel;
pub mod params;
pub mod stats;
pub mod sticking;
pub mod system;
pub mod systems;
pub mod trajectory;

pub use lyapunov::{Lyapunov, LyapunovError, LyapunovEstimate, Preset, Verdict};

/// The version of the crate's numerics, the arithmetic that makes a value: 1 the platform's
/// `libm` (up to issue 25), 2 the crate's deterministic [`elementary`] functions everywhere
/// (issue 26). Values of different versions differ in their last bits (and chaotic ones
/// beyond), so reference sets and caches keyed by it are never mixed.
pub const NUMERICS: u32 = 2;
pub use system::DynamicalSystem;

/// What a user of the estimators needs: `use dynamics::prelude::*;`.
pub mod prelude {
    pub use crate::lyapunov::{
        Lyapunov, LyapunovError, LyapunovEstimate, LyapunovSettings, Method, Preset, Verdict,
    };
    pub use crate::ode::{Dopri5, SolverOptions};
    pub use crate::system::DynamicalSystem;
}
