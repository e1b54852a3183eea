//! The Rössler system's largest Lyapunov exponent over its (a, c) parameter plane as a Rust
//! model: a `DynamicalSystem` of the `dynamics` library and one output function, served
//! with `worker::model::serve_model`. The class is the sign of the LLE (chaotic if ≥ 0), as
//! for the oscillator.
//!
//! `cargo build --release -p stickslip-model-examples`, then
//! `coordinator run --problem examples/models/rossler.toml`.

use dynamics::prelude::*;
use worker::model::{Failure, FailureKind, Model, Output, Spec};

/// `ẋ = −y − z, ẏ = x + a y, ż = b + z (x − c)`.
struct Rossler {
    a: f64,
    b: f64,
    c: f64,
}

impl DynamicalSystem for Rossler {
    fn dim(&self) -> usize {
        3
    }

    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = -y[1] - y[2];
        dy[1] = y[0] + self.a * y[1];
        dy[2] = self.b + y[2] * (y[0] - self.c);
    }
}

/// The LLE of the Rössler flow at parameters (a, b, c), by the sign preset, from the start
/// (1, 1, 1); its standard error as the uncertainty.
struct RosslerLle(Spec);

impl Model for RosslerLle {
    fn spec(&self) -> &Spec {
        &self.0
    }

    fn check(&self, p: &[f64]) -> Result<(), String> {
        // The attractor exists for 0 < a < 0.4 or so and c > 0; outside, orbits escape.
        match p {
            [a, b, c] if *a > 0.0 && *a < 0.4 && *b > 0.0 && *c > 0.0 => Ok(()),
            _ => Err(format!(
                "(a, b, c) = {p:?}: the example needs 0 < a < 0.4, b > 0, c > 0"
            )),
        }
    }

    fn evaluate(
        &mut self,
        p: &[f64],
        _timeout: Option<std::time::Duration>,
    ) -> Result<Vec<Output>, Failure> {
        let system = Rossler {
            a: p[0],
            b: p[1],
            c: p[2],
        };
        let e = Lyapunov::new(&system)
            .preset(Preset::Sign)
            .run(&[1.0, 1.0, 1.0])
            .map_err(|e| Failure::new(FailureKind::Model, e.to_string()))?;
        Ok(vec![Output {
            value: e.lle(),
            uncertainty: Some(e.uncertainty[0]),
        }])
    }
}

fn main() {
    worker::model::serve_model(|| {
        RosslerLle(Spec::new("rossler", &["a", "b", "c"], &["lle"]).expect("a valid declaration"))
    })
}
