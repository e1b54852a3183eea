//! The grid every distributed test evaluates, and the independent check of its output,
//! shared by the iceoryx2 tests (`distributed.rs`) and the zenoh ones (`remote.rs`).

#![allow(dead_code)]

use dynamics::eval::{evaluate, EvalSettings};
use dynamics::params::{ParamName, RawParams};
use std::collections::HashSet;
use std::process::Command;
use stickslip_tests::{bin, Background, Row, Study};

/// Shortened Lyapunov averaging keeps the grids quick; the values must still be exactly
/// those of an in-process evaluation with the same settings.
pub const LLE_ARGS: [&str; 4] = ["--t-average", "600", "--blocks", "6"];

pub fn settings() -> EvalSettings {
    let mut s = EvalSettings::default();
    let l = s.lyapunov.as_mut().unwrap();
    l.t_average = 600.0;
    l.blocks = 6;
    s
}

pub fn grid_cmd(study: &Study, out: &str, n: usize, workers: usize, extra: &[&str]) -> Command {
    let mut c = Command::new(bin("coordinator"));
    c.arg("grid")
        .args(["--vary", "K1=0.5:1.0", "--vary", "K2=0:0.6", "--n"])
        .arg(n.to_string())
        .args(["--workers", &workers.to_string(), "--quiet", "-o"])
        .arg(study.path(out))
        .args(study.coordinator_args())
        .args(extra)
        .background();
    c
}

/// The grid's points, computed independently of the coordinator.
pub fn expected_points(n: usize) -> Vec<(f64, f64)> {
    coordinator::tplhd::tplhd(n, &[0.5, 0.0], &[1.0, 0.6])
        .unwrap()
        .into_iter()
        .map(|r| (r[0], r[1]))
        .collect()
}

/// Every point exactly once, each value bit-identical to an in-process evaluation.
pub fn check_exactly_once_and_identical(rows: &[Row], n: usize) {
    let ids: Vec<usize> = rows.iter().map(|r| r["id"].parse().unwrap()).collect();
    let unique: HashSet<usize> = ids.iter().copied().collect();
    assert_eq!(ids.len(), n, "rows: {}", ids.len());
    assert_eq!(unique.len(), n, "duplicate rows");
    let pts = expected_points(n);
    let s = settings();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let evals = dynamics::parallel::parallel_map(&pts, threads, |&(k1, k2)| {
        let mut r = RawParams::default();
        r.set(ParamName::K1, k1).set(ParamName::K2, k2);
        evaluate(&r.check().unwrap(), &s).unwrap()
    });
    for row in rows {
        let id: usize = row["id"].parse().unwrap();
        assert_eq!(row["status"], "ok", "{row:?}");
        let (k1, k2) = pts[id];
        assert_eq!(row["K1"].parse::<f64>().unwrap().to_bits(), k1.to_bits());
        assert_eq!(row["K2"].parse::<f64>().unwrap().to_bits(), k2.to_bits());
        let e = &evals[id];
        let st: f64 = row["sticking_time"].parse().unwrap();
        let lle: f64 = row["lle"].parse().unwrap();
        assert_eq!(st.to_bits(), e.sticking_time.to_bits(), "id {id}");
        assert_eq!(
            lle.to_bits(),
            e.lyapunov.as_ref().unwrap().lle().to_bits(),
            "id {id}"
        );
    }
}
