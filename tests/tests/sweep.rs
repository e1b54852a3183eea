//! The bad-input sweep of issue 23 (`scripts/bad-inputs.py`: 658 cases, 624 of them bad
//! inputs, over every command: flags, problem files, CSVs, journals, paths, numbers,
//! Unicode) against the binaries of this build: no panic, no hang over 30 s, every refusal
//! naming its cause with a non-zero exit, nothing half-written, and the controls accepted.

use std::path::Path;
use std::process::Command;
use stickslip_tests::bin;

#[test]
fn the_bad_input_sweep_finds_no_panic_hang_or_unexplained_refusal() {
    let bins = bin("coordinator");
    let bins = bins.parent().expect("profile directory");
    bin("worker");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/bad-inputs.py");
    let out = Command::new("python3")
        .arg(&script)
        .arg("--bin-dir")
        .arg(bins)
        .args(["--jobs", "2"])
        .output()
        .expect("python3 runs the sweep (CPython 3.11, standard library only)");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let summary = stdout.lines().last().unwrap_or_default();
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let passed: usize = summary
        .split_whitespace()
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(passed >= 300, "only {passed} cases ran: {summary}");
    assert!(summary.ends_with(" 0 failed"), "{summary}");
}
