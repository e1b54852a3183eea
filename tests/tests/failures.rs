//! Nothing silently lost (issue 23): a failed point never ends a study early, and a
//! termination signal is never swallowed by the signals that follow it.

use std::path::Path;
use std::process::Command;
use std::time::Duration;
use stickslip_tests::{
    bin, children_of, coordinator, finish, kill_children_at_progress, signal, wait_until,
    Background, Study,
};

/// A quick LLE problem: 16 samples, 8 of them the initial design.
const PROBLEM: &str = r#"
name = "F1"
qoi = "lle"
[vary]
K1 = [0.5, 1.0]
K2 = [0.0, 0.5]
[fixed]
Omega = 0.6
[study]
sampler = "mivor"
budget = 16
initial = 8
batch = 4
seed = 5
[evaluation]
t_average = 1500
blocks = 6
"#;

/// Starts `coordinator run` of `problem` (the text of a problem file) into `out` with no
/// reference set and the `extra` arguments.
fn run(s: &Study, problem: &str, out: &Path, extra: &[&str]) -> std::process::Child {
    let toml = s.path("f1.toml");
    std::fs::write(&toml, problem).unwrap();
    let (toml, out) = (toml.to_str().unwrap(), out.to_str().unwrap());
    let mut args = vec!["run", "--reference", "none", "--problem", toml, "-o", out];
    args.extend(extra);
    coordinator(s, &args).spawn().unwrap()
}

fn count(journal: &Path, kind: &str) -> usize {
    let needle = format!("\"kind\":\"{kind}\"");
    std::fs::read_to_string(journal)
        .map(|t| t.lines().filter(|l| l.contains(&needle)).count())
        .unwrap_or(0)
}

/// The `x` column and the value of every row of samples.csv (the run-dependent columns,
/// worker and seconds, left out).
fn samples(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("samples.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = header
        .iter()
        .enumerate()
        .filter(|(_, h)| !matches!(**h, "worker" | "seconds" | "attempt"))
        .map(|(i, _)| i)
        .collect();
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| f[i]).collect::<Vec<_>>().join(",")
        })
        .collect()
}

/// Issue 23, item 1 (the repro: `run --max-attempts 1`, a worker SIGKILLed during the
/// initial design ended the study at 19 of 40 samples with exit 0 and no surrogate): the
/// failed points are journaled as failed, the study still reaches its budget of successful
/// samples with a fitted surrogate, and a resume from the journal cut after the first batch
/// (failures included) proposes exactly the same samples: same failures, same study.
#[test]
fn a_failed_point_of_the_initial_design_does_not_end_the_study() {
    let s = Study::new("fail");
    let dir = s.path("one");
    let journal = dir.join("journal.jsonl");
    let mut c = run(&s, PROBLEM, &dir, &["--max-attempts", "1"]);
    // Two kills inside the initial design (8 points), paced by progress.
    let kills = kill_children_at_progress(
        &mut c,
        &[1, 3],
        Duration::from_secs(300),
        || count(&journal, "result") + count(&journal, "failed"),
        |kids| kids[0],
    );
    let (status, err) = finish(c, Duration::from_secs(5));
    assert_eq!(kills, 2, "{err}");
    let failed = count(&journal, "failed");
    assert!(failed >= 1, "no point failed: the kills missed: {err}");
    assert!(status.success(), "exit {status}: {err}");
    assert!(
        err.contains(&format!(
            "16 samples ({} evaluated now, {failed} failed)",
            16 + failed
        )),
        "{err}"
    );
    assert_eq!(samples(&dir).len(), 16);
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    assert!(!metrics["hyperparameters"].is_null(), "{metrics}");

    // The same journal up to the end of the first batch, resumed: the same samples.
    let cut = s.path("cut");
    std::fs::create_dir_all(&cut).unwrap();
    let text = std::fs::read_to_string(&journal).unwrap();
    let mut kept = Vec::new();
    let mut proposals = 0;
    for line in text.lines() {
        if line.contains("\"kind\":\"proposal\"") {
            proposals += 1;
            if proposals == 2 {
                break;
            }
        }
        kept.push(line);
    }
    std::fs::write(cut.join("journal.jsonl"), kept.join("\n") + "\n").unwrap();
    let r = coordinator(&s, &["resume", cut.to_str().unwrap()])
        .spawn()
        .unwrap();
    let (status, err) = finish(r, Duration::from_secs(300));
    assert!(status.success(), "exit {status}: {err}");
    assert_eq!(samples(&cut), samples(&dir));
}

/// A one-shot design whose point fails cannot reach its budget: the study says so and exits
/// non-zero, with its outputs written.
#[test]
fn a_study_that_cannot_reach_its_budget_exits_non_zero() {
    let s = Study::new("short");
    let dir = s.path("two");
    let journal = dir.join("journal.jsonl");
    let mut c = run(
        &s,
        &PROBLEM.replace("\"mivor\"", "\"tplhd\""),
        &dir,
        &["--max-attempts", "1"],
    );
    kill_children_at_progress(
        &mut c,
        &[1, 3],
        Duration::from_secs(300),
        || count(&journal, "result") + count(&journal, "failed"),
        |kids| kids[0],
    );
    let (status, err) = finish(c, Duration::from_secs(5));
    let failed = count(&journal, "failed");
    assert!(failed >= 1, "no point failed: the kills missed: {err}");
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("{} of its budget of 16 samples", 16 - failed)),
        "{err}"
    );
    assert!(dir.join("samples.csv").exists());
}

/// Issue 23, item 4 (the repro: SIGTERM, then SIGCONT, as `timeout` sends them, and the
/// coordinator ran on): the study stops at the next safe point with the signal's status
/// (143) and message, its workers stop with it, and `resume` finishes it.
#[test]
fn a_sigterm_followed_by_sigcont_stops_the_study() {
    let s = Study::new("term");
    let dir = s.path("three");
    let journal = dir.join("journal.jsonl");
    let c = run(
        &s,
        &PROBLEM.replace("budget = 16", "budget = 40"),
        &dir,
        &[],
    );
    assert!(wait_until(Duration::from_secs(120), || count(
        &journal, "result"
    ) >= 9));
    let kids = children_of(c.id());
    // The end-to-end behaviour (status, message, workers, resume). Whether the old flag
    // would have lost this SIGTERM depends on where the coordinator was when the SIGCONT
    // came (the repro hit a long kriging fit); that the flag survives any later signal is
    // shown deterministically in protocol/tests/signals.rs.
    signal(c.id(), "STOP");
    signal(c.id(), "TERM");
    signal(c.id(), "CONT");
    let (status, err) = finish(c, Duration::from_secs(60));
    assert_eq!(status.code(), Some(143), "{err}");
    assert!(err.contains("stopped by SIGTERM"), "{err}");
    assert!(count(&journal, "result") < 40, "the study ran to its end");
    assert!(
        wait_until(Duration::from_secs(5), || kids
            .iter()
            .all(|&k| !stickslip_tests::alive(k))),
        "workers left running"
    );
    let r = coordinator(&s, &["resume", dir.to_str().unwrap()])
        .spawn()
        .unwrap();
    let (status, err) = finish(r, Duration::from_secs(300));
    assert!(status.success(), "exit {status}: {err}");
    assert_eq!(samples(&dir).len(), 40);
}

/// Issue 23 review: the in-process commands (no safe points) keep the default action of a
/// termination signal: a long `worker scan` ends at once on SIGTERM, not after its work.
#[test]
fn in_process_commands_end_at_once_on_sigterm() {
    use std::os::unix::process::ExitStatusExt;
    let s = Study::new("scan");
    let c = Command::new(bin("worker"))
        .args([
            "scan", "--param", "K1", "--from", "0.5", "--to", "1.0", "--points", "40",
        ])
        .args([
            "--threads",
            "1",
            "--lle-method",
            "perturbation",
            "--t-average",
            "99000",
            "-o",
        ])
        .arg(s.path("scan.csv"))
        .background()
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    signal(c.id(), "TERM");
    let (status, err) = finish(c, Duration::from_secs(10));
    assert_eq!(status.signal(), Some(15), "{status}: {err}");
    assert!(!s.path("scan.csv").exists());
}

/// Issue 23 review (Ctrl-Z, then `fg`): a coordinator stopped together with its workers for
/// longer than the heartbeat timeout does not take their silence for deaths when it
/// continues: no worker is given up on and no point fails, even with one attempt per point.
#[test]
fn a_study_stopped_and_continued_with_its_workers_loses_no_worker() {
    let s = Study::new("tstp");
    let dir = s.path("four");
    let journal = dir.join("journal.jsonl");
    let c = run(
        &s,
        &PROBLEM.replace("budget = 16", "budget = 40"),
        &dir,
        &["--max-attempts", "1"],
    );
    assert!(wait_until(Duration::from_secs(120), || count(
        &journal, "result"
    ) >= 9));
    let mut all = vec![c.id()];
    all.extend(children_of(c.id()));
    for &p in &all {
        signal(p, "STOP");
    }
    std::thread::sleep(Duration::from_millis(2500));
    for &p in &all {
        signal(p, "CONT");
    }
    let (status, err) = finish(c, Duration::from_secs(300));
    assert!(status.success(), "exit {status}: {err}");
    assert!(!err.contains("silent or hung"), "{err}");
    assert_eq!(count(&journal, "failed"), 0, "{err}");
    assert_eq!(samples(&dir).len(), 40);
}
