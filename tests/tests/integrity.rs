//! Integrity under misuse (issue 14): a rerun with other settings is refused instead of
//! mixing rows, and a second writer of the same grid output or study folder is refused
//! instead of doubling them. Each test checks the command, its exit code, its message and
//! that no file changed.

use std::process::Command;
use std::time::Duration;
use stickslip_tests::{bin, finish, read_csv, wait_until, Background, Study};

/// A quick sticking-time grid (no LLE) into `out` with extra arguments.
fn grid(study: &Study, out: &str, n: usize, extra: &[&str]) -> Command {
    let mut c = Command::new(bin("coordinator"));
    c.arg("grid")
        .args(["--vary", "K1=0.5:1.0", "--vary", "K2=0:0.5", "--n"])
        .arg(n.to_string())
        .args(["--workers", "2", "--quiet", "-o"])
        .arg(study.path(out))
        .args(study.coordinator_args())
        .args(extra)
        .background();
    c
}

/// Item 1: a grid rerun with another fixed parameter or other evaluation settings is
/// refused, naming the difference, and the file is left exactly as it was.
#[test]
fn a_grid_rerun_with_other_settings_is_refused() {
    let s = Study::new("mix");
    let first = grid(&s, "x.csv", 4, &["--set", "Omega=0.6", "--no-lle"])
        .spawn()
        .unwrap();
    let (status, err) = finish(first, Duration::from_secs(120));
    assert!(status.success(), "{err}");
    let before = std::fs::read(s.path("x.csv")).unwrap();
    assert_eq!(read_csv(&s.path("x.csv")).len(), 4);
    for (extra, names) in [
        (&["--set", "Omega=0.9", "--no-lle"][..], "fixed.Omega"),
        (&["--set", "Omega=0.6"][..], "settings.lyapunov"),
        (
            &["--set", "Omega=0.6", "--no-lle", "--rtol", "1e-6"][..],
            "settings.rtol",
        ),
    ] {
        let rerun = grid(&s, "x.csv", 4, extra).spawn().unwrap();
        let (status, err) = finish(rerun, Duration::from_secs(120));
        assert!(!status.success(), "{extra:?} was accepted: {err}");
        assert!(
            err.contains("was computed with other settings") && err.contains(names),
            "{extra:?}: {err}"
        );
        assert_eq!(std::fs::read(s.path("x.csv")).unwrap(), before, "{extra:?}");
    }
    // The same settings again: nothing to do, nothing changed.
    let same = grid(&s, "x.csv", 4, &["--set", "Omega=0.6", "--no-lle"])
        .spawn()
        .unwrap();
    let (status, err) = finish(same, Duration::from_secs(120));
    assert!(status.success(), "{err}");
    assert_eq!(std::fs::read(s.path("x.csv")).unwrap(), before);
}

/// Item 3: a second grid on the same output is refused while the first runs; the first
/// finishes with every point exactly once.
#[test]
fn a_second_grid_on_the_same_output_is_refused() {
    let s = Study::new("two");
    let first = grid(&s, "y.csv", 60, &[]).spawn().unwrap();
    let lock = s.path("y.csv.lock");
    assert!(
        wait_until(Duration::from_secs(60), || std::fs::read_to_string(&lock)
            .is_ok_and(|t| t.contains("pid"))),
        "the first grid never took its lock"
    );
    let s2 = Study::new("two");
    // Same output file, another namespace: only the lock can stop it.
    let mut second = Command::new(bin("coordinator"));
    second
        .arg("grid")
        .args(["--vary", "K1=0.5:1.0", "--vary", "K2=0:0.5", "--n", "60"])
        .args(["--workers", "1", "--quiet", "-o"])
        .arg(s.path("y.csv"))
        .args(s2.coordinator_args())
        .background();
    let (status, err) = finish(second.spawn().unwrap(), Duration::from_secs(60));
    assert!(!status.success(), "the second grid ran: {err}");
    assert!(
        err.contains("being written by another process") && err.contains("pid"),
        "{err}"
    );
    let (status, err) = finish(first, Duration::from_secs(600));
    assert!(status.success(), "{err}");
    let rows = read_csv(&s.path("y.csv"));
    let mut ids: Vec<u64> = rows.iter().map(|r| r["id"].parse().unwrap()).collect();
    ids.sort_unstable();
    assert_eq!(ids, (0..60).collect::<Vec<u64>>());
}

/// Item 2: `resume` of a study that another process is running is refused, and the
/// study's journal ends up with each result once.
#[test]
fn a_second_process_on_a_study_folder_is_refused() {
    let s = Study::new("dup");
    let dir = s.path("study");
    let mut run = Command::new(bin("coordinator"));
    run.args(["run", "--problem", "P1", "--workers", "1", "--quiet", "-o"])
        .arg(&dir)
        .args(s.coordinator_args())
        .background();
    let first = run.spawn().unwrap();
    assert!(
        wait_until(Duration::from_secs(60), || dir
            .join("journal.jsonl")
            .exists()),
        "no journal"
    );
    let s2 = Study::new("dup");
    let mut resume = Command::new(bin("coordinator"));
    resume
        .arg("resume")
        .arg(&dir)
        .args(s2.coordinator_args())
        .args(["--workers", "1", "--quiet"])
        .background();
    let (status, err) = finish(resume.spawn().unwrap(), Duration::from_secs(60));
    assert!(!status.success(), "the second process ran: {err}");
    assert!(err.contains("being written by another process"), "{err}");
    let (status, err) = finish(first, Duration::from_secs(600));
    assert!(status.success(), "{err}");
    let journal = std::fs::read_to_string(dir.join("journal.jsonl")).unwrap();
    let mut ids: Vec<u64> = journal
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|v| v["kind"] == "result")
        .filter_map(|v| v["id"].as_u64())
        .collect();
    let n = ids.len();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), n, "a result journaled twice");
    assert_eq!(n, 35, "P1's budget");
}

/// Item 5: inputs that cannot be simulated meaningfully are refused before any work, with
/// the rule's reason, a usage exit code (2) and no output file.
#[test]
fn runaway_inputs_are_refused_before_any_work() {
    let s = Study::new("bad");
    for (extra, msg) in [
        (&["--set", "D=-1"][..], "negative damping"),
        (&["--set", "K1=-1"][..], "negative cubic stiffness"),
        (&["--set", "Omega=0"][..], "forcing frequency must be > 0"),
        (&["--set", "sigma1=-1"][..], "sigma1 = -1: must be >= 0"),
        (&["--window-end", "1e308"][..], "<= 1e5 s"),
        (
            &["--t-average", "1e7"][..],
            "t_transient + t_average must be <= 1e5 s",
        ),
    ] {
        let out = Command::new(bin("coordinator"))
            .arg("grid")
            .args(["--vary", "K2=0:0.5", "--n", "3", "--quiet", "-o"])
            .arg(s.path("bad.csv"))
            .args(s.coordinator_args())
            .args(extra)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(msg), "{extra:?}: {err}");
        assert!(!s.path("bad.csv").exists(), "{extra:?} left an output");
    }
}

/// Item 8: conflicting inputs are refused (usage exit 2), nothing written.
#[test]
fn conflicting_inputs_are_refused() {
    let s = Study::new("cfl");
    std::fs::write(s.path("pts.csv"), "K1,K1\n0.6,0.7\n").unwrap();
    let pts = s.path("pts.csv").display().to_string();
    for (args, msg) in [
        (
            vec!["--vary", "K1=0.5:1.0", "--vary", "K1=0.6:0.9", "--n", "3"],
            "parameter K1 is given twice",
        ),
        (
            vec!["--vary", "K1=0.5:1.0", "--set", "K1=0.7", "--n", "3"],
            "parameter K1 is both set (--set K1=0.7) and varied (--vary)",
        ),
        (vec!["--points", &pts], "parameter K1 is given twice"),
    ] {
        let out = Command::new(bin("coordinator"))
            .arg("grid")
            .args(&args)
            .args(["--quiet", "-o"])
            .arg(s.path("c.csv"))
            .args(s.coordinator_args())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(msg), "{args:?}: {err}");
        assert!(!s.path("c.csv").exists(), "{args:?} left an output");
    }
}

/// Item 7: rows that failed for a passing reason (here: a task timeout too short for the
/// evaluation) are evaluated again with `--retry-failed`, which replaces them; without it
/// a rerun keeps them.
#[test]
fn failed_rows_can_be_retried() {
    let s = Study::new("rty");
    let slow = ["--fixed-time", "--t-average", "60000", "--blocks", "2"];
    let cmd = |extra: &[&str]| {
        let mut c = grid(&s, "r.csv", 2, &slow);
        c.args(extra);
        c
    };
    let (status, err) = finish(
        cmd(&["--task-timeout", "0.5", "--max-attempts", "1"])
            .spawn()
            .unwrap(),
        Duration::from_secs(120),
    );
    let rows = read_csv(&s.path("r.csv"));
    assert_eq!(rows.len(), 2);
    let failed = rows.iter().filter(|r| r["status"] == "failed").count();
    assert!(failed >= 1, "no evaluation outlasted 0.5 s: {rows:?}");
    // Exit status: non-zero exactly when every point failed.
    assert_eq!(status.success(), failed < 2, "{err}");
    // A plain rerun: nothing to do, the failed rows stay.
    let before = std::fs::read(s.path("r.csv")).unwrap();
    let (_, err) = finish(cmd(&[]).spawn().unwrap(), Duration::from_secs(120));
    assert!(err.contains("2 already done"), "{err}");
    assert_eq!(std::fs::read(s.path("r.csv")).unwrap(), before);
    // With --retry-failed and a timeout that fits: both points evaluated, once each.
    let (status, err) = finish(
        cmd(&["--task-timeout", "300", "--retry-failed"])
            .spawn()
            .unwrap(),
        Duration::from_secs(300),
    );
    assert!(status.success(), "{err}");
    let rows = read_csv(&s.path("r.csv"));
    let mut ids: Vec<&str> = rows.iter().map(|r| r["id"].as_str()).collect();
    ids.sort_unstable();
    assert_eq!(ids, ["0", "1"], "{rows:?}");
    assert!(rows.iter().all(|r| r["status"] == "ok"), "{rows:?}");
}

/// Item 6: a worker binary that exits at once is not respawned ~90 times: after a few exits
/// before any hello the run stops, naming the binary; and `run` honours `--worker-wait`.
#[test]
fn a_worker_binary_that_cannot_serve_stops_the_run_and_worker_wait_is_honoured() {
    let s = Study::new("wkr");
    let out = Command::new(bin("coordinator"))
        .arg("grid")
        .args(["--vary", "K2=0:0.5", "--n", "3", "--no-lle", "--quiet"])
        .args(["--workers", "2", "--worker-bin", "/bin/false", "-o"])
        .arg(s.path("w.csv"))
        .args(["--study", &s.id, "--root"])
        .arg(s.root())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("/bin/false exited 5 times in a row before reporting ready"),
        "{err}"
    );
    assert!(
        s.shm_leftovers().is_empty(),
        "grid: {:?}",
        s.shm_leftovers()
    );
    // No worker at all (they would be started separately): the study gives up after the
    // --worker-wait it was given, not after a fixed minute.
    let child = Command::new(bin("coordinator"))
        .args([
            "run",
            "--problem",
            "P1",
            "--workers",
            "0",
            "--worker-wait",
            "2",
        ])
        .args(["--quiet", "-o"])
        .arg(s.path("study"))
        .args(["--study", &s.id, "--root"])
        .arg(s.root())
        .background()
        .spawn()
        .unwrap();
    let (status, err) = finish(child, Duration::from_secs(45));
    assert!(!status.success(), "{err}");
    assert!(err.contains("no live worker for 2 s"), "{err}");
    assert!(s.shm_leftovers().is_empty(), "{:?}", s.shm_leftovers());
}

/// Item 10: an error's cause is printed once, and logs written to a pipe carry no colour
/// codes.
#[test]
fn messages_say_each_cause_once_without_colour_codes() {
    let s = Study::new("msg");
    std::fs::write(s.path("bad.toml"), "preset = \"P2\"\nbogus = 1\n").unwrap();
    let out = Command::new(bin("coordinator"))
        .args(["run", "--problem"])
        .arg(s.path("bad.toml"))
        .args(["-o"])
        .arg(s.path("never"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.matches("unknown field `bogus`").count(), 1, "{err}");
    // A run that logs warnings (workers that exit at once) into a pipe.
    let out = Command::new(bin("coordinator"))
        .arg("grid")
        .args(["--vary", "K2=0:0.5", "--n", "3", "--no-lle"])
        .args(["--workers", "1", "--worker-bin", "/bin/false", "-o"])
        .arg(s.path("w.csv"))
        .args(["--study", &s.id, "--root"])
        .arg(s.root())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("WARN"), "{err}");
    assert!(!err.contains('\u{1b}'), "colour codes in a pipe: {err:?}");
    assert_eq!(err.matches("exited 5 times in a row").count(), 1, "{err}");
    // The output named as the user's own points file: refused, the file untouched.
    std::fs::write(s.path("pts.csv"), "K2\n0.1\n").unwrap();
    let out = Command::new(bin("coordinator"))
        .arg("grid")
        .arg("--points")
        .arg(s.path("pts.csv"))
        .arg("-o")
        .arg(s.path("pts.csv"))
        .args(["--study", &s.id, "--root"])
        .arg(s.root())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("is the --points file itself"), "{err}");
    assert_eq!(
        std::fs::read_to_string(s.path("pts.csv")).unwrap(),
        "K2\n0.1\n"
    );
}

/// Item 10: a second coordinator on a study id already in use is told so (not an iceoryx2
/// error code), and leaves no header-only output behind.
#[test]
fn a_study_id_in_use_is_named_and_leaves_nothing() {
    let s = Study::new("use");
    let first = grid(&s, "a.csv", 60, &[]).spawn().unwrap();
    assert!(
        wait_until(Duration::from_secs(60), || read_csv_len(&s.path("a.csv"))
            > 0),
        "the first grid never wrote a row"
    );
    let mut second = grid(&s, "b.csv", 4, &["--no-lle"]);
    let (status, err) = finish(second.spawn().unwrap(), Duration::from_secs(60));
    assert!(!status.success(), "{err}");
    assert!(
        err.contains(&format!(
            "study id '{}' is in use by another coordinator",
            s.id
        )),
        "{err}"
    );
    assert!(!err.contains("ExceedsMaxSupportedSubscribers"), "{err}");
    assert!(!s.path("b.csv").exists(), "a header-only output was left");
    let (status, err) = finish(first, Duration::from_secs(600));
    assert!(status.success(), "{err}");
}

fn read_csv_len(path: &std::path::Path) -> usize {
    std::fs::read_to_string(path).map_or(0, |t| t.lines().count().saturating_sub(1))
}

/// Item 10: metrics.json names its reference set by the same absolute path whether the
/// study was given it relative to the working directory or resumed from elsewhere.
#[test]
fn metrics_name_the_reference_by_its_absolute_path() {
    let s = Study::new("ref");
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = s.path("study");
    let out = Command::new(bin("coordinator"))
        .current_dir(&repo)
        .args([
            "run",
            "--problem",
            "P1",
            "--budget",
            "8",
            "--workers",
            "1",
            "--quiet",
        ])
        .args([
            "--reference",
            "data/reference/P1-5000-3c9c9201358cfb3f.csv",
            "-o",
        ])
        .arg(&dir)
        .args(s.coordinator_args())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    let path = m["reference"]["path"].as_str().unwrap().to_owned();
    assert!(std::path::Path::new(&path).is_absolute(), "{path}");
    let want =
        std::fs::canonicalize(repo.join("data/reference/P1-5000-3c9c9201358cfb3f.csv")).unwrap();
    assert_eq!(std::path::PathBuf::from(&path), want);
}

/// Item 9: a corrupt cached reference set (a point duplicated) is never scored: with no
/// sound copy to fall back on, the study is refused naming the file, which is left as it
/// was.
#[test]
fn a_corrupt_cached_reference_is_refused() {
    let s = Study::new("crp");
    let cache = s.path("cache");
    let out = Command::new(bin("coordinator"))
        .args([
            "reference",
            "--problem",
            "P1",
            "--size",
            "4",
            "--quiet",
            "--cache",
        ])
        .arg(&cache)
        .args(s.coordinator_args())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_dir(&cache)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "csv"))
        .expect("the cached reference CSV");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[2] = lines[1]; // the first row's point twice, another point gone
    let corrupt = lines.join("\n") + "\n";
    std::fs::write(&csv, &corrupt).unwrap();
    let out = Command::new(bin("coordinator"))
        .args([
            "run",
            "--problem",
            "P1",
            "--budget",
            "6",
            "--reference-size",
            "4",
        ])
        .args(["--quiet", "--workers", "1", "--cache"])
        .arg(&cache)
        .arg("-o")
        .arg(s.path("study"))
        .args(s.coordinator_args())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("appears twice (lines 2 and 3)") && err.contains("remove the file"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), corrupt);
}
