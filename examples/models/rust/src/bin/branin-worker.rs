//! Branin's function as a Rust model: the same arithmetic, in the same order, as
//! `examples/models/branin_function.py`, so that a study through this worker and one
//! through the Python program give bit-identical samples.
//!
//! `cargo build --release -p stickslip-model-examples`, then
//! `coordinator run --problem examples/models/branin-rust.toml`.

use std::f64::consts::PI;
use worker::model::{Failure, Model, Output, Spec};

/// Branin's function of (x1, x2); minimum 0.397887 at (π, 2.275) and two more points.
struct Branin(Spec);

impl Model for Branin {
    fn spec(&self) -> &Spec {
        &self.0
    }

    fn evaluate(
        &mut self,
        p: &[f64],
        _timeout: Option<std::time::Duration>,
    ) -> Result<Vec<Output>, Failure> {
        let (x1, x2) = (p[0], p[1]);
        let b = 5.1 / (4.0 * PI * PI);
        let c = 5.0 / PI;
        let t = 1.0 / (8.0 * PI);
        let d = x2 - b * x1 * x1 + c * x1 - 6.0;
        Ok(vec![Output::exact(
            d * d + 10.0 * (1.0 - t) * x1.cos() + 10.0,
        )])
    }
}

fn main() {
    worker::model::serve_model(|| {
        Branin(Spec::new("branin", &["x1", "x2"], &["f"]).expect("a valid declaration"))
    })
}
