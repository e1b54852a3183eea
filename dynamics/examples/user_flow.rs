//! The largest Lyapunov exponent of a flow defined here, outside the library, with both
//! presets: the Rössler system (a = b = 0.2, c = 5.7; published λ1 = 0.0714, Sprott 2003).
//!
//! `cargo run --release -p stickslip-dynamics --example user_flow`

use dynamics::prelude::*;
use std::time::Instant;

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

fn main() -> Result<(), LyapunovError> {
    let system = Rossler {
        a: 0.2,
        b: 0.2,
        c: 5.7,
    };
    for preset in [Preset::Sign, Preset::Value] {
        let started = Instant::now();
        let e = Lyapunov::new(&system)
            .preset(preset)
            .run(&[1.0, 1.0, 1.0])?;
        let (lo, hi) = e.interval95();
        println!(
            "{preset:?}: λ1 = {:.5}, 95 % interval [{lo:.5}, {hi:.5}], {:?}, averaged over {} \
             time units, {} steps, {:.2} s",
            e.lle(),
            e.verdict(),
            e.t_averaged,
            e.stats.accepted,
            started.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
