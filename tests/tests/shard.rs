//! Sharded grids (issue 17, item 4, without Slurm): `grid --shard K/N` for every K and
//! `coordinator merge` reproduce the unsharded grid's values byte for byte, and merges of
//! shards that do not make one complete plan are refused.

use std::process::Command;
use std::time::Duration;
use stickslip_tests::{bin, finish, Background, Study};

/// A 40-point TPLHD over (K1, K2) with the LLE, into `out`.
fn grid(study: &Study, out: &str, extra: &[&str]) -> Command {
    let mut c = Command::new(bin("coordinator"));
    c.arg("grid")
        .args(["--vary", "K1=0.5:1.0", "--vary", "K2=0:0.5", "--n", "40"])
        .args(["--t-average", "400", "--workers", "2", "--quiet", "-o"])
        .arg(study.path(out))
        .args(study.coordinator_args())
        .args(extra)
        .background();
    c
}

fn merge(study: &Study, out: &str, shards: &[&str]) -> (bool, String) {
    let child = Command::new(bin("coordinator"))
        .arg("merge")
        .arg("-o")
        .arg(study.path(out))
        .args(shards.iter().map(|s| study.path(s)))
        .background()
        .spawn()
        .unwrap();
    let (status, err) = finish(child, Duration::from_secs(60));
    (status.success(), err)
}

/// The value columns of a grid output (id, point, status, sticking time, LLE and its
/// uncertainty, class, averaging time), in id order; attempts, worker and seconds differ
/// between any two runs.
fn values(path: &std::path::Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let end = header.iter().position(|c| *c == "attempts").unwrap();
    let mut rows: Vec<(u64, String)> = lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            (cells[0].parse().unwrap(), cells[..end].join(","))
        })
        .collect();
    rows.sort_by_key(|r| r.0);
    rows.into_iter().map(|r| r.1).collect()
}

#[test]
fn four_shards_merged_reproduce_the_unsharded_grid() {
    let s = Study::new("shard");
    let (status, err) = finish(
        grid(&s, "full.csv", &[]).spawn().unwrap(),
        Duration::from_secs(300),
    );
    assert!(status.success(), "{err}");
    for k in 1..=4 {
        let shard = format!("{k}/4");
        let (status, err) = finish(
            grid(&s, &format!("part-{k}.csv"), &["--shard", &shard])
                .spawn()
                .unwrap(),
            Duration::from_secs(300),
        );
        assert!(status.success(), "{shard}: {err}");
        assert_eq!(values(&s.path(&format!("part-{k}.csv"))).len(), 10);
    }
    // A shard of another box (same settings, same size) is not part of this plan.
    let other = Command::new(bin("coordinator"))
        .arg("grid")
        .args(["--vary", "K1=0.6:1.0", "--vary", "K2=0:0.5", "--n", "40"])
        .args([
            "--t-average",
            "400",
            "--workers",
            "2",
            "--quiet",
            "--shard",
            "1/4",
            "-o",
        ])
        .arg(s.path("other-1.csv"))
        .args(s.coordinator_args())
        .background()
        .spawn()
        .unwrap();
    let (status, err) = finish(other, Duration::from_secs(300));
    assert!(status.success(), "{err}");
    let (ok, err) = merge(
        &s,
        "bad.csv",
        &["other-1.csv", "part-2.csv", "part-3.csv", "part-4.csv"],
    );
    assert!(!ok && err.contains("different settings"), "{err}");
    assert!(!s.path("bad.csv").exists());
    // Incomplete sets of shards are refused, naming the problem, and write nothing.
    for (shards, msg) in [
        (
            &["part-1.csv", "part-2.csv", "part-3.csv"][..],
            "shard 4/4 is missing",
        ),
        (
            &["part-1.csv", "part-2.csv", "part-3.csv", "part-3.csv"][..],
            "shard 3/4 is given twice",
        ),
        (
            &["part-1.csv", "full.csv"][..],
            "not the output of a --shard run",
        ),
    ] {
        let (ok, err) = merge(&s, "bad.csv", shards);
        assert!(!ok && err.contains(msg), "{shards:?}: {err}");
        assert!(!s.path("bad.csv").exists());
    }
    let (ok, err) = merge(
        &s,
        "merged.csv",
        &["part-3.csv", "part-1.csv", "part-4.csv", "part-2.csv"],
    );
    assert!(ok, "{err}");
    let full = values(&s.path("full.csv"));
    assert_eq!(full.len(), 40);
    assert_eq!(values(&s.path("merged.csv")), full);
    assert_eq!(
        std::fs::read(s.path("merged.csv.settings.json")).unwrap(),
        std::fs::read(s.path("full.csv.settings.json")).unwrap()
    );
    // The merged output is a grid output like any other: a rerun of the unsharded grid
    // into it finds every point done.
    let (status, err) = finish(
        grid(&s, "merged.csv", &[]).spawn().unwrap(),
        Duration::from_secs(120),
    );
    assert!(status.success() && err.contains("40 already done"), "{err}");
    // An existing output is never overwritten by a merge.
    let (ok, err) = merge(
        &s,
        "merged.csv",
        &["part-1.csv", "part-2.csv", "part-3.csv", "part-4.csv"],
    );
    assert!(!ok && err.contains("exists"), "{err}");
}
