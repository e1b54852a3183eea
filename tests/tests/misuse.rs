//! Integrity under misuse, round 2 (issue 23): locks that hold through links, outputs
//! without their settings record, malformed rows, arguments that panicked. Each test checks
//! the exit code, the message and that the files a refusal must not touch are unchanged.

use std::os::unix::ffi::OsStrExt;
use std::process::Command;
use std::time::Duration;
use stickslip_tests::{bin, finish, read_csv, wait_until, Background, Study};

/// A sticking-time grid of `n` TPLHD points into `out` (any path) with extra arguments.
fn grid(study: &Study, out: &std::path::Path, n: usize, extra: &[&str]) -> Command {
    let mut c = Command::new(bin("coordinator"));
    c.arg("grid")
        .args([
            "--vary",
            "K1=0.5:1.0",
            "--vary",
            "K2=0:0.5",
            "--no-lle",
            "--n",
        ])
        .arg(n.to_string())
        .args(["--workers", "1", "--quiet", "-o"])
        .arg(out)
        .args(study.coordinator_args())
        .args(extra)
        .background();
    c
}

fn ids(path: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = read_csv(path).iter().map(|r| r["id"].clone()).collect();
    v.sort();
    v
}

/// Item 2 (the repro: a second grid through `ln -s` or a hard link to an output being
/// written was accepted and doubled 192 of its rows): both links are refused with exit 3
/// while the first grid runs, and the first grid ends with every point once.
#[test]
fn links_to_an_output_being_written_are_refused() {
    let s = Study::new("link");
    let out = s.path("sl.csv");
    let first = grid(&s, &out, 400, &[]).spawn().unwrap();
    assert!(
        wait_until(Duration::from_secs(60), || read_csv_len(&out) >= 2),
        "the first grid never wrote a row"
    );
    std::os::unix::fs::symlink(&out, s.path("link.csv")).unwrap();
    std::fs::hard_link(&out, s.path("hard.csv")).unwrap();
    for (name, what) in [
        ("link.csv", "being written by another process"),
        ("hard.csv", "hard link"),
    ] {
        let s2 = Study::new("link");
        let second = grid(&s2, &s.path(name), 400, &[]).spawn().unwrap();
        let (status, err) = finish(second, Duration::from_secs(60));
        assert_eq!(status.code(), Some(3), "{name}: {err}");
        assert!(err.contains(what), "{name}: {err}");
    }
    let (status, err) = finish(first, Duration::from_secs(300));
    assert!(status.success(), "{err}");
    let got = ids(&out);
    let mut unique = got.clone();
    unique.dedup();
    assert_eq!((got.len(), unique.len()), (400, 400));
    assert!(!s.path("hard.csv.settings.json").exists());
}

fn read_csv_len(p: &std::path::Path) -> usize {
    std::fs::read_to_string(p)
        .map(|t| t.lines().count().saturating_sub(1))
        .unwrap_or(0)
}

/// Item 3 (the repro: an output without its settings record was accepted with a warning, and
/// a rerun with other settings mixed rows under a new record): refused, nothing written;
/// `--adopt` takes it over after checking its rows; a refused run on an unrelated file leaves
/// no record behind.
#[test]
fn an_output_without_its_settings_record_is_refused_unless_adopted() {
    let s = Study::new("rec");
    let out = s.path("r.csv");
    let (status, err) = finish(
        grid(&s, &out, 6, &[]).spawn().unwrap(),
        Duration::from_secs(120),
    );
    assert!(status.success(), "{err}");
    let record = s.path("r.csv.settings.json");
    std::fs::remove_file(&record).unwrap();
    let before = std::fs::read(&out).unwrap();
    let (status, err) = finish(
        grid(&s, &out, 6, &["--set", "Omega=0.9"]).spawn().unwrap(),
        Duration::from_secs(60),
    );
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(
        err.contains("no settings record") && err.contains("--adopt"),
        "{err}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), before);
    assert!(!record.exists(), "a refused run wrote a record");
    let (status, err) = finish(
        grid(&s, &out, 6, &["--adopt"]).spawn().unwrap(),
        Duration::from_secs(60),
    );
    assert!(status.success(), "{err}");
    assert!(err.contains("6 already done"), "{err}");
    assert!(record.exists());

    // An unrelated CSV: refused for its columns, no record left beside it.
    let other = s.path("other.csv");
    std::fs::write(&other, "a,b\n1,2\n").unwrap();
    let (status, err) = finish(
        grid(&s, &other, 6, &["--adopt"]).spawn().unwrap(),
        Duration::from_secs(60),
    );
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(err.contains("different columns"), "{err}");
    assert!(!s.path("other.csv.settings.json").exists());
    assert_eq!(std::fs::read_to_string(&other).unwrap(), "a,b\n1,2\n");
}

/// Item 6 (the repro: merging shards with an edited coordinate, a row cut to its
/// coordinates or `status = bogus` exited 0, and the rerun counted a value-less row as
/// done): each is refused naming the row; the untouched shards still merge.
#[test]
fn malformed_rows_are_refused_by_merge_and_by_a_rerun() {
    let s = Study::new("rows");
    let mut shards = Vec::new();
    for k in 1..=2 {
        let out = s.path(&format!("s{k}.csv"));
        let (status, err) = finish(
            grid(&s, &out, 8, &["--shard", &format!("{k}/2")])
                .spawn()
                .unwrap(),
            Duration::from_secs(120),
        );
        assert!(status.success(), "{err}");
        shards.push(out);
    }
    let good = std::fs::read_to_string(&shards[1]).unwrap();
    let row = good.lines().nth(2).unwrap().to_owned();
    let cells: Vec<&str> = row.split(',').collect();
    let edited_coordinate = {
        let mut c = cells.clone();
        let bumped = format!("{}1", c[1]);
        c[1] = &bumped;
        c.join(",")
    };
    let cut = cells[..3].join(",");
    let bogus = row.replacen(",ok,", ",bogus,", 1);
    for (bad, what) in [
        (edited_coordinate, "coordinates are not those of the plan"),
        (cut, "cells where the header has"),
        (bogus, "neither ok nor failed"),
    ] {
        std::fs::write(&shards[1], good.replace(&row, &bad)).unwrap();
        let merged = s.path("m.csv");
        let out = Command::new(bin("coordinator"))
            .arg("merge")
            .args(&shards)
            .arg("-o")
            .arg(&merged)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains(what), "{what}: {err}");
        assert!(!merged.exists() && !s.path("m.csv.settings.json").exists());
    }
    // A rerun of the shard over its value-less row: refused, not counted as done.
    let value_less = {
        let mut c = cells.clone();
        c[1 + 2 + 1] = "";
        c.join(",")
    };
    std::fs::write(&shards[1], good.replace(&row, &value_less)).unwrap();
    let (status, err) = finish(
        grid(&s, &shards[1], 8, &["--shard", "2/2"])
            .spawn()
            .unwrap(),
        Duration::from_secs(60),
    );
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(err.contains("sticking_time is \"\""), "{err}");
    std::fs::write(&shards[1], &good).unwrap();
    let out = Command::new(bin("coordinator"))
        .arg("merge")
        .args(&shards)
        .arg("-o")
        .arg(s.path("m.csv"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Item 5 (the repro: `--task-timeout 1e300` and non-UTF-8 output paths panicked, leaving a
/// lock file or an empty study folder): a range error for the first, and the second works.
#[test]
fn arguments_that_panicked_are_refused_or_work() {
    let s = Study::new("args");
    let out = s.path("t.csv");
    let (status, err) = finish(
        grid(&s, &out, 4, &["--task-timeout", "1e300"])
            .spawn()
            .unwrap(),
        Duration::from_secs(60),
    );
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(err.contains("--task-timeout"), "{err}");
    assert!(!out.exists() && !s.path("t.csv.lock").exists());
    let name = std::ffi::OsStr::from_bytes(b"o\xff.csv");
    let odd = s.dir.path().join(name);
    let (status, err) = finish(
        grid(&s, &odd, 4, &[]).spawn().unwrap(),
        Duration::from_secs(60),
    );
    assert!(status.success(), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(read_csv_len(&odd), 4);
}
