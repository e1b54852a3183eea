//! The `coordinator` binary through Cargo's own path to it (this also makes Cargo build the
//! binary for the workspace's integration-test crate).

#[test]
fn design_prints_the_spec_tplhd() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_coordinator"))
        .args(["design", "-n", "5", "--lower", "0.2", "--upper", "1.0"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let got: Vec<f64> = text.lines().map(|l| l.parse().unwrap()).collect();
    let want = [0.2, 0.36, 0.52, 0.68, 0.84];
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 1e-12, "{got:?}");
    }
}

#[test]
fn design_rejects_inverted_bounds() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_coordinator"))
        .args(["design", "-n", "5", "--lower", "1", "--upper", "0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("lower < upper"));
}

/// `bench-classify --first-seed`: the seeds run are FIRST.. (a fresh set), every share
/// estimate is in runs.csv, and a seed of 0 is a usage error.
#[test]
fn bench_classify_runs_the_seeds_from_first_seed() {
    let out = std::env::temp_dir().join(format!("stickslip-bench-seed-{}", std::process::id()));
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_coordinator"))
        .args([
            "bench-classify",
            "--problems",
            "tanh-front",
            "--samplers",
            "u",
        ])
        .args([
            "--seeds",
            "2",
            "--first-seed",
            "7",
            "--threads",
            "1",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for column in [
        "calibrated_share",
        "cv_share",
        "combined_share",
        "true_share",
    ] {
        assert!(header.contains(&column), "{header:?}");
    }
    let seed = header.iter().position(|&c| c == "seed").unwrap();
    let mut seeds: Vec<&str> = lines.map(|l| l.split(',').nth(seed).unwrap()).collect();
    seeds.dedup();
    assert_eq!(seeds, ["7", "8"]);
    // The summary names the kriging every sampler used: the classification floor by default.
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        summary.contains(
            "length scales at least 0.5 · m^(−1/d) for the adaptive samplers in two or more inputs"
        ),
        "{summary}"
    );
    let _ = std::fs::remove_dir_all(&out);
    for args in [
        [
            "bench-classify",
            "--length-scale-floor",
            "1.5",
            "--problems",
            "P2",
        ],
        ["run", "--length-scale-floor", "-1", "--problem", "P2"],
    ] {
        let bad = std::process::Command::new(env!("CARGO_BIN_EXE_coordinator"))
            .args(args)
            .arg("--out")
            .arg(out.join("never"))
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&bad.stderr);
        assert_eq!(bad.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.contains("length") && e.contains("floor"), "{e}");
    }
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_coordinator"))
        .args(["bench-classify", "--first-seed", "0", "--out"])
        .arg(out.join("never"))
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--first-seed"));
    assert!(!out.exists(), "a usage error writes nothing");
}
