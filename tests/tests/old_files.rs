//! Outputs of the previous protocol version (2, before models by name) are still taken up
//! by this build (issue 25): a finished grid is found done, and a study killed part-way is
//! resumed to the very samples the old build reached. The files are in
//! `tests/fixtures/protocol2/` (see its README for how they were made).

use std::path::{Path, PathBuf};
use std::time::Duration;
use stickslip_tests::{finish, Study};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/protocol2")
        .join(name)
}

#[test]
fn a_grid_of_protocol_2_is_found_done() {
    let study = Study::new("o2");
    for f in ["grid.csv", "grid.csv.settings.json"] {
        std::fs::copy(fixture(f), study.path(f)).unwrap();
    }
    let before = std::fs::read(study.path("grid.csv")).unwrap();
    let out = study.path("grid.csv").display().to_string();
    let args = [
        "grid",
        "--vary",
        "K1=0.5:1.0",
        "--vary",
        "K2=0:0.6",
        "--n",
        "6",
        "--no-lle",
        "-o",
        &out,
    ];
    let c = stickslip_tests::coordinator(&study, &args).spawn().unwrap();
    let (status, err) = finish(c, Duration::from_secs(60));
    assert!(status.success(), "{err}");
    assert!(err.contains("6 already done, 0 evaluated"), "{err}");
    assert_eq!(std::fs::read(study.path("grid.csv")).unwrap(), before);
}

#[test]
fn a_study_of_protocol_2_resumes_to_the_old_builds_samples() {
    let study = Study::new("o3");
    let dir = study.path("p0");
    std::fs::create_dir(&dir).unwrap();
    std::fs::copy(fixture("p0-journal-cut.jsonl"), dir.join("journal.jsonl")).unwrap();
    let d = dir.display().to_string();
    let c = stickslip_tests::coordinator(&study, &["resume", &d])
        .spawn()
        .unwrap();
    let (status, err) = finish(c, Duration::from_secs(120));
    assert!(status.success(), "{err}");
    assert!(err.contains("60 samples"), "{err}");
    // The 26 results of the old journal are replayed as they were; the 34 evaluated now
    // come from this build's numerics (deterministic elementary functions, issue 26), whose
    // sticking times differ from the old build's libm-based ones at the integrator's
    // tolerance (the step-size factors are computed differently, so the steps differ:
    // 4e-7 relative here; over P0's 10 000 reference points 72 % within 1e-6, the largest
    // 6e-3 where a short stick near the threshold comes or goes): the same points (the
    // sampler's choices do not flip on these), values to 1e-4 relative.
    let rows = |p: &Path| stickslip_tests::read_csv(p);
    let (new, old) = (
        rows(&dir.join("samples.csv")),
        rows(&fixture("p0-samples.csv")),
    );
    assert_eq!(new.len(), old.len());
    for (i, (n, o)) in new.iter().zip(&old).enumerate() {
        for c in ["order", "id", "batch", "class", "initial", "K1", "K2"] {
            assert_eq!(n[c], o[c], "row {i}, {c}");
        }
        let (a, b): (f64, f64) = (
            n["sticking_time"].parse().unwrap(),
            o["sticking_time"].parse().unwrap(),
        );
        if i < 26 {
            assert_eq!(
                n["sticking_time"], o["sticking_time"],
                "row {i}: a replayed result changed"
            );
        } else {
            assert!(
                (a - b).abs() <= 1e-4 * b.abs(),
                "row {i}: {a} against the old build's {b}"
            );
        }
    }
}
