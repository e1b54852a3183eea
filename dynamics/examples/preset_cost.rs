//! What the two presets cost and deliver on fourteen chaotic flows of the literature (issue
//! 28): time (one thread) of one sign-preset and one value-preset run per flow, the value preset's
//! 95 % half-width relative to |λ1|, whether it met its 1 % target, and whether the value
//! lies in the sign preset's 95 % interval. The numbers behind README's statement of the
//! value preset's cost (BENCHMARKS.md, "The dynamics presets over fourteen flows").
//!
//! `cargo run --release -p stickslip-dynamics --example preset_cost`
//!
//! Right-hand sides and parameters from the flows' original papers as tabulated by
//! J. C. Sprott, *Elegant Chaos* (World Scientific 2010) and *Chaos and Time-Series
//! Analysis* (Oxford 2003), Appendix A; starts near each attractor.

use dynamics::prelude::*;
use std::time::Instant;

struct Flow {
    name: &'static str,
    f: fn(f64, &[f64], &mut [f64]),
    x0: [f64; 3],
}

impl DynamicalSystem for Flow {
    fn dim(&self) -> usize {
        3
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        (self.f)(t, y, dy)
    }
}

const FLOWS: [Flow; 14] = [
    Flow {
        name: "Lorenz",
        f: |_, y, d| {
            d[0] = 10.0 * (y[1] - y[0]);
            d[1] = y[0] * (28.0 - y[2]) - y[1];
            d[2] = y[0] * y[1] - 8.0 / 3.0 * y[2];
        },
        x0: [1.0, 1.0, 1.0],
    },
    Flow {
        name: "Rössler",
        f: |_, y, d| {
            d[0] = -y[1] - y[2];
            d[1] = y[0] + 0.2 * y[1];
            d[2] = 0.2 + y[2] * (y[0] - 5.7);
        },
        x0: [1.0, 1.0, 1.0],
    },
    Flow {
        name: "Nosé–Hoover (Sprott A)",
        f: |_, y, d| {
            d[0] = y[1];
            d[1] = -y[0] + y[1] * y[2];
            d[2] = 1.0 - y[1] * y[1];
        },
        x0: [0.0, 5.0, 0.0],
    },
    Flow {
        name: "Sprott B",
        f: |_, y, d| {
            d[0] = y[1] * y[2];
            d[1] = y[0] - y[1];
            d[2] = 1.0 - y[0] * y[1];
        },
        x0: [0.1, 0.1, 0.1],
    },
    Flow {
        name: "Chen",
        f: |_, y, d| {
            d[0] = 35.0 * (y[1] - y[0]);
            d[1] = -7.0 * y[0] - y[0] * y[2] + 28.0 * y[1];
            d[2] = y[0] * y[1] - 3.0 * y[2];
        },
        x0: [-10.0, 0.0, 37.0],
    },
    Flow {
        name: "Lü",
        f: |_, y, d| {
            d[0] = 36.0 * (y[1] - y[0]);
            d[1] = -y[0] * y[2] + 20.0 * y[1];
            d[2] = y[0] * y[1] - 3.0 * y[2];
        },
        x0: [1.0, 1.0, 1.0],
    },
    Flow {
        name: "Rucklidge",
        f: |_, y, d| {
            d[0] = -2.0 * y[0] + 6.7 * y[1] - y[1] * y[2];
            d[1] = y[0];
            d[2] = -y[2] + y[1] * y[1];
        },
        x0: [1.0, 0.0, 4.5],
    },
    Flow {
        name: "Halvorsen",
        f: |_, y, d| {
            let a = 1.27;
            d[0] = -a * y[0] - 4.0 * y[1] - 4.0 * y[2] - y[1] * y[1];
            d[1] = -a * y[1] - 4.0 * y[2] - 4.0 * y[0] - y[2] * y[2];
            d[2] = -a * y[2] - 4.0 * y[0] - 4.0 * y[1] - y[0] * y[0];
        },
        x0: [-5.0, 0.0, 0.0],
    },
    Flow {
        name: "Thomas",
        f: |_, y, d| {
            let b = 0.18;
            d[0] = y[1].sin() - b * y[0];
            d[1] = y[2].sin() - b * y[1];
            d[2] = y[0].sin() - b * y[2];
        },
        x0: [0.1, 0.0, 0.0],
    },
    Flow {
        name: "Dadras",
        f: |_, y, d| {
            d[0] = y[1] - 3.0 * y[0] + 2.7 * y[1] * y[2];
            d[1] = 1.7 * y[1] - y[0] * y[2] + y[2];
            d[2] = 2.0 * y[0] * y[1] - 9.0 * y[2];
        },
        x0: [1.0, 1.0, 1.0],
    },
    Flow {
        name: "Genesio–Tesi",
        f: |_, y, d| {
            d[0] = y[1];
            d[1] = y[2];
            d[2] = -y[0] - 1.1 * y[1] - 0.44 * y[2] + y[0] * y[0];
        },
        x0: [0.1, 0.1, 0.1],
    },
    Flow {
        name: "Sprott jerk (A = 2.017)",
        f: |_, y, d| {
            d[0] = y[1];
            d[1] = y[2];
            d[2] = -2.017 * y[2] + y[1] * y[1] - y[0];
        },
        x0: [-1.0, 0.0, 0.0],
    },
    Flow {
        name: "Ueda (forced Duffing)",
        f: |t, y, d| {
            d[0] = y[1];
            d[1] = -0.05 * y[1] - y[0] * y[0] * y[0] + 7.5 * t.cos();
            d[2] = 0.0;
        },
        x0: [2.5, 0.0, 0.0],
    },
    Flow {
        name: "Sakarya",
        f: |_, y, d| {
            d[0] = -y[0] + y[1] + y[1] * y[2];
            d[1] = -y[0] - y[1] + 0.4 * y[0] * y[2];
            d[2] = y[2] - 0.3 * y[0] * y[1];
        },
        x0: [1.0, -1.0, 1.0],
    },
];

fn main() {
    println!(
        "| flow | sign λ1 (95 %) | sign s | value λ1 | value half-width | met 1 % | value s | value/sign | value in sign's 95 % |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for f in &FLOWS {
        // Wall time of one thread on an otherwise idle machine: its CPU time.
        let t0 = Instant::now();
        let sign = Lyapunov::new(f).run(&f.x0);
        let ts = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let value = Lyapunov::new(f).preset(Preset::Value).run(&f.x0);
        let tv = t1.elapsed().as_secs_f64();
        match (sign, value) {
            (Ok(s), Ok(v)) => {
                let (lo, hi) = s.interval95();
                let (vlo, vhi) = v.interval95();
                let half = 0.5 * (vhi - vlo) / v.lle().abs();
                println!(
                    "| {} | {:.4} [{lo:.4}, {hi:.4}] | {ts:.3} | {:.4} | {:.2} % | {} | {tv:.2} | {:.0}× | {} |",
                    f.name,
                    s.lle(),
                    v.lle(),
                    100.0 * half,
                    if v.met_target() == Some(true) { "yes" } else { "no" },
                    tv / ts,
                    if lo <= v.lle() && v.lle() <= hi { "yes" } else { "no" },
                );
            }
            (s, v) => println!(
                "| {} | {} | {ts:.3} | {} | | | {tv:.2} | | |",
                f.name,
                s.map_or_else(|e| format!("error: {e}"), |s| format!("{:.4}", s.lle())),
                v.map_or_else(|e| format!("error: {e}"), |v| format!("{:.4}", v.lle())),
            ),
        }
    }
}
