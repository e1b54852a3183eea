//! The example model binaries answer `describe` and `eval` as a worker binary must.
//!
//! Besides checking them, this integration test is what makes `cargo test --workspace`
//! build these binaries on a clean checkout: Cargo builds a package's binaries only for
//! that package's own integration tests, and the studies in `tests/tests/models.rs` run
//! them from the profile directory.

use std::process::Command;

fn run(bin: &str, args: &[&str]) -> String {
    let out = Command::new(bin)
        .args(args)
        .output()
        .expect("run the example binary");
    assert!(
        out.status.success(),
        "{bin} {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8 output")
}

#[test]
fn branin_declares_itself_and_has_its_published_minimum() {
    let bin = env!("CARGO_BIN_EXE_branin-worker");
    assert_eq!(
        run(bin, &["describe"]).trim(),
        r#"{"name":"branin","outputs":["f"],"params":["x1","x2"]}"#
    );
    // Branin's global minimum 5/(4π) = 0.397887357729738 at (π, 2.275) (Dixon & Szegő):
    // the expression at the rounded π loses at most a few ulps of the terms (~1e-14).
    let answer = run(bin, &["eval", "--at", "3.141592653589793,2.275"]);
    let v: f64 = answer
        .split("\"value\":")
        .nth(1)
        .and_then(|s| s.split('}').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no value in {answer:?}"));
    assert!(
        (v - 5.0 / (4.0 * std::f64::consts::PI)).abs() < 1e-12,
        "{v}"
    );
}

#[test]
fn rossler_declares_its_parameters_and_output() {
    let bin = env!("CARGO_BIN_EXE_rossler-worker");
    assert_eq!(
        run(bin, &["describe"]).trim(),
        r#"{"name":"rossler","outputs":["lle"],"params":["a","b","c"]}"#
    );
}
