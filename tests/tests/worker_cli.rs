//! The `worker` binary's command line: evaluation output and input rejection.

use stickslip_tests::run;

#[test]
fn eval_prints_json_matching_the_library() {
    let out = run(
        "worker",
        &[
            "eval",
            "--set",
            "K1=0.5",
            "--set",
            "K2=0",
            "--t-average",
            "300",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    let st = v["sticking_time"].as_f64().expect("sticking_time");
    // Independent in-process computation through the library.
    let mut raw = dynamics::params::RawParams::default();
    raw.set(dynamics::params::ParamName::K1, 0.5)
        .set(dynamics::params::ParamName::K2, 0.0);
    let mut settings = dynamics::eval::EvalSettings::default();
    if let Some(l) = settings.lyapunov.as_mut() {
        l.t_average = 300.0;
    }
    let lib = dynamics::eval::evaluate(&raw.check().unwrap(), &settings).unwrap();
    assert_eq!(st.to_bits(), lib.sticking_time.to_bits());
    let lle = lib.lyapunov.expect("LLE requested by default");
    assert_eq!(
        v["lle"]["value"].as_f64().map(f64::to_bits),
        Some(lle.lle().to_bits())
    );
    assert_eq!(v["lle"]["chaotic"].as_bool(), Some(lle.chaotic()));
    assert_eq!(v["lle"]["verdict"].as_str(), Some(lle.verdict().name()));
    assert_eq!(
        v["lle"]["interval95"][0].as_f64().map(f64::to_bits),
        Some(lle.interval95().0.to_bits())
    );
    assert_eq!(v["params"]["K1"].as_f64(), Some(0.5));
    assert!(v["stats"]["rhs_calls"].as_u64().unwrap() > 0);
}

#[test]
fn eval_with_the_paper_estimator_reports_it_and_matches_the_library() {
    let out = run(
        "worker",
        &[
            "eval",
            "--set",
            "Omega=0.3",
            "--set",
            "K1=1",
            "--set",
            "K2=0",
            "--lle-method",
            "paper",
            "--t-average",
            "200",
            "--blocks",
            "5",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let l = &v["settings"]["lyapunov"];
    assert_eq!(l["method"], "paper");
    assert_eq!(l["delta"].as_f64(), Some(1e-4));
    assert_eq!(l["map_step"].as_f64(), Some(0.005));
    let mut raw = dynamics::params::RawParams::default();
    raw.set_assignment("Omega=0.3").unwrap();
    raw.set_assignment("K1=1").unwrap();
    raw.set_assignment("K2=0").unwrap();
    let mut settings = dynamics::eval::EvalSettings::paper();
    if let Some(l) = settings.lyapunov.as_mut() {
        l.t_average = 200.0;
        l.blocks = 5;
    }
    let lib = dynamics::eval::evaluate(&raw.check().unwrap(), &settings).unwrap();
    assert_eq!(
        v["lle"]["value"].as_f64().map(f64::to_bits),
        lib.lyapunov.map(|l| l.lle().to_bits())
    );
}

#[test]
fn invalid_input_exits_2_with_a_message_and_no_output() {
    let cases: &[(&[&str], &str)] = &[
        (&["eval", "--set", "K9=1"], "unknown parameter 'K9'"),
        (&["eval", "--set", "M=0"], "parameter M must be > 0"),
        (&["eval", "--set", "mu_s=0.1"], "mu_s must be >= mu_k"),
        (&["eval", "--set", "K1=x"], "'x' is not a number"),
        (&["eval", "--rtol", "0"], "rtol"),
        (&["eval", "--window-start", "300"], "sticking window"),
        (&["eval", "--threshold", "-1"], "sticking threshold"),
        (&["eval", "--bogus"], "unexpected argument"),
        (&["eval", "--delta", "0"], "delta"),
        (&["eval", "--blocks", "1"], "blocks"),
        (&["eval", "--t-average", "-5"], "t_average"),
        (&["eval", "--lle-method", "wolf"], "invalid value 'wolf'"),
        (
            &["eval", "--lle-method", "paper", "--map-step", "0"],
            "map_step",
        ),
        (
            &["eval", "--lle-method", "paper", "--map-step", "2"],
            "map_step",
        ),
        (&["eval", "--lle-method", "paper", "--delta", "1"], "delta"),
        (
            &["eval", "--lle-method", "paper", "--t-average", "801.001"],
            "whole number of map steps",
        ),
        (&["eval", "--map-step", "0.01"], "--lle-method paper only"),
        (
            &["eval", "--lle-method", "tangent", "--delta", "1e-4"],
            "do not apply",
        ),
        (
            &["eval", "--no-lle", "--lle-method", "paper"],
            "--no-lle conflicts",
        ),
        (&["eval", "--lle-method", "tangent"], "analytic Jacobian"),
    ];
    for (args, msg) in cases {
        let out = run("worker", args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(msg), "{args:?}: '{err}' lacks '{msg}'");
        assert!(out.stdout.is_empty(), "{args:?} printed output");
    }
}

#[test]
fn trace_writes_csv_and_nothing_on_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("trace.csv");
    let strobe = dir.path().join("strobe.csv");
    let out = run(
        "worker",
        &[
            "trace",
            "--set",
            "Omega=0.5",
            "--set",
            "K1=1",
            "--set",
            "K2=0",
            "--t-end",
            "60",
            "--dt",
            "0.5",
            "--strobe-from",
            "10",
            "--out",
            csv.to_str().unwrap(),
            "--strobe",
            strobe.to_str().unwrap(),
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,X,Xdot,z,V_R,friction"));
    assert_eq!(lines.count(), 121);
    let strobe_text = std::fs::read_to_string(&strobe).unwrap();
    // t0 = 10, period 2π/0.5 ≈ 12.57: samples at 10, 22.6, 35.1, 47.7 (≤ 60).
    assert_eq!(strobe_text.lines().count(), 1 + 4);

    let bad = dir.path().join("bad.csv");
    let out = run(
        "worker",
        &["trace", "--set", "Vs=0", "--out", bad.to_str().unwrap()],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(!bad.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
}
