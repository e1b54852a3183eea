//! The external-command driver against real programs (Python scripts written per test):
//! both protocols, every failure of issue 25 item 3 with its message, the program restarted
//! after each, and no process left behind, even after a SIGKILL of the worker.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use worker::model::command::{CommandModel, CommandOptions, Input, Protocol, Response};
use worker::model::{evaluate_checked, FailureKind, Output, Spec};

fn guard() -> Option<PathBuf> {
    Some(PathBuf::from(env!("CARGO_BIN_EXE_worker")))
}

/// A persistent model in Python whose behaviour at a request depends on `x`: `f = 3x + 1`
/// normally; x = 1 exits, 2 crashes (SIGSEGV), 3 hangs, 4 prints garbage, 5 omits an output,
/// 6 answers NaN, 7 answers the wrong id, 8 reports an error; it logs every request on stderr.
const PERSISTENT: &str = r#"
import json, os, signal, sys, time
print("model up", file=sys.stderr, flush=True)
for line in sys.stdin:
    req = json.loads(line)
    x = req["params"]["x"]
    print(f"request {req['id']} x={x}", file=sys.stderr, flush=True)
    out = {"id": req["id"], "outputs": {"f": 3 * x + 1, "g": {"value": x, "uncertainty": 0.5}}}
    if x == 1: sys.exit(3)
    if x == 2: os.kill(os.getpid(), signal.SIGSEGV)
    if x == 3: time.sleep(60)
    if x == 4: print("this is not json", flush=True); continue
    if x == 5: del out["outputs"]["g"]
    if x == 6: out["outputs"]["f"] = float("nan")
    if x == 7: out["id"] += 100
    if x == 8: out = {"id": req["id"], "error": "x = 8 is out of my range"}
    print(json.dumps(out), flush=True)
"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn spec() -> Spec {
    Spec::new("py", &["x"], &["f", "g"]).unwrap()
}

fn persistent(dir: &Path) -> CommandModel {
    let script = write(dir, "model.py", PERSISTENT);
    CommandModel::new(
        spec(),
        CommandOptions {
            argv: vec!["python3".into(), script.display().to_string()],
            protocol: Protocol::Persistent,
            dir: dir.to_owned(),
            guard: guard(),
        },
    )
    .unwrap()
}

/// Processes whose command line holds `marker`.
fn processes_with(marker: &str) -> Vec<u32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        if pid == std::process::id() {
            continue;
        }
        if let Ok(cmd) = std::fs::read(e.path().join("cmdline")) {
            if String::from_utf8_lossy(&cmd).contains(marker) {
                out.push(pid);
            }
        }
    }
    out
}

fn gone_within(marker: &str, limit: Duration) -> bool {
    let end = Instant::now() + limit;
    while Instant::now() < end {
        if processes_with(marker).is_empty() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

#[test]
fn a_persistent_program_answers_and_every_failure_is_one_named_failed_evaluation() {
    let dir = tempfile::tempdir().unwrap();
    let mut m = persistent(dir.path());
    let t = Some(Duration::from_secs(2));
    let good = |m: &mut CommandModel, x: f64| {
        let v = evaluate_checked(m, &[x], t).unwrap();
        assert_eq!(v[0], Output::exact(3.0 * x + 1.0));
        assert_eq!(
            v[1],
            Output {
                value: x,
                uncertainty: Some(0.5)
            }
        );
    };
    // The values cross the pipe exactly: 0.1 + 0.2 is not 0.3, and both sides agree.
    let x = 0.1 + 0.2;
    let v = evaluate_checked(&mut m, &[x], t).unwrap();
    assert_eq!(v[0].value.to_bits(), (3.0 * x + 1.0f64).to_bits());
    for (x, kind, cause) in [
        (1.0, FailureKind::Model, "exited with status 3"),
        (2.0, FailureKind::Model, "killed by signal 11"),
        (3.0, FailureKind::Timeout, "no answer within 2 s"),
        (4.0, FailureKind::BadAnswer, "not a JSON response"),
        (5.0, FailureKind::BadAnswer, "output g is missing"),
        (6.0, FailureKind::BadAnswer, "non-finite output"),
        (7.0, FailureKind::BadAnswer, "answered id"),
        (
            8.0,
            FailureKind::Model,
            "reported an error: x = 8 is out of my range",
        ),
    ] {
        let f = evaluate_checked(&mut m, &[x], t).unwrap_err();
        assert_eq!(f.kind, kind, "x = {x}: {}", f.message());
        assert!(f.message().contains(cause), "x = {x}: {}", f.message());
        // The stderr tail names the request that failed.
        assert!(
            f.stderr.iter().any(|l| l.contains(&format!("x={x:?}"))),
            "x = {x}: {:?}",
            f.stderr
        );
        // And the next evaluation works: restarted where the program was lost or out of
        // step, the same process otherwise.
        good(&mut m, 10.0 + x);
    }
    drop(m);
    assert!(
        gone_within(&dir.path().display().to_string(), Duration::from_secs(2)),
        "a model process outlived its model: {:?}",
        processes_with(&dir.path().display().to_string())
    );
}

#[test]
fn one_shot_programs_read_and_write_stdin_stdout_or_files() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "once.py",
        r#"
import json, os, sys
mode = sys.argv[1]
req = json.load(open("params.json")) if mode == "files" else json.load(sys.stdin)
x = req["params"]["x"]
print(f"once x={x} in {os.getcwd()}", file=sys.stderr)
if x < 0: sys.exit(2)
out = {"outputs": {"f": 3 * x + 1, "g": x}}
if mode == "files":
    json.dump(out, open("results.json", "w"))
else:
    print(json.dumps(out))
"#,
    );
    for (mode, input, response) in [
        ("std", Input::Stdin, Response::Stdout),
        (
            "files",
            Input::File("params.json".into()),
            Response::File("results.json".into()),
        ),
    ] {
        let scratch = dir.path().join(mode);
        std::fs::create_dir(&scratch).unwrap();
        let mut m = CommandModel::new(
            spec(),
            CommandOptions {
                argv: vec!["python3".into(), script.display().to_string(), mode.into()],
                protocol: Protocol::OneShot { input, response },
                dir: scratch.clone(),
                guard: guard(),
            },
        )
        .unwrap();
        let v = evaluate_checked(&mut m, &[0.5], None).unwrap();
        assert_eq!(v, vec![Output::exact(2.5), Output::exact(0.5)], "{mode}");
        // A success leaves no scratch directory; a failure keeps its own and says where.
        assert_eq!(std::fs::read_dir(&scratch).unwrap().count(), 0, "{mode}");
        let f = evaluate_checked(&mut m, &[-1.0], None).unwrap_err();
        assert!(
            f.cause.contains("exited with status 2"),
            "{mode}: {}",
            f.message()
        );
        assert!(f.cause.contains("scratch directory is kept"), "{}", f.cause);
        assert!(
            f.stderr.iter().any(|l| l.contains("once x=-1")),
            "{:?}",
            f.stderr
        );
        let kept: Vec<_> = std::fs::read_dir(&scratch).unwrap().flatten().collect();
        assert_eq!(kept.len(), 1, "{mode}");
        assert!(f.cause.contains(&kept[0].path().display().to_string()));
        let v = evaluate_checked(&mut m, &[2.0], None).unwrap();
        assert_eq!(v[0].value, 7.0);
    }
}

#[test]
fn a_missing_program_or_results_file_is_a_failed_evaluation() {
    let dir = tempfile::tempdir().unwrap();
    let mut m = CommandModel::new(
        spec(),
        CommandOptions {
            argv: vec!["/nonexistent/model".into()],
            protocol: Protocol::Persistent,
            dir: dir.path().to_owned(),
            guard: None,
        },
    )
    .unwrap();
    let f = evaluate_checked(&mut m, &[1.0], None).unwrap_err();
    assert!(f.cause.contains("cannot start the model's command"), "{f}");
    let mut m = CommandModel::new(
        spec(),
        CommandOptions {
            argv: vec!["true".into()],
            protocol: Protocol::OneShot {
                input: Input::Stdin,
                response: Response::File("out.json".into()),
            },
            dir: dir.path().to_owned(),
            guard: guard(),
        },
    )
    .unwrap();
    let f = evaluate_checked(&mut m, &[1.0], None).unwrap_err();
    assert!(f.cause.contains("wrote no results file out.json"), "{f}");
}

/// A worker SIGKILLed while its model program hangs in an evaluation takes the program with
/// it: the guard sees its parent go and kills its process group.
#[test]
fn a_killed_worker_leaves_no_model_process() {
    let dir = tempfile::tempdir().unwrap();
    let marker = dir.path().display().to_string();
    let script = write(dir.path(), "model.py", PERSISTENT);
    let mut w = Command::new(env!("CARGO_BIN_EXE_worker"))
        .args([
            "eval-model",
            "--params",
            "x",
            "--outputs",
            "f,g",
            "--at",
            "3",
        ])
        .args(["--timeout", "60", "--", "python3"])
        .arg(&script)
        .current_dir(dir.path())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let end = Instant::now() + Duration::from_secs(20);
    // The worker, its guard and python all carry the script's path.
    while processes_with(&marker).len() < 3 {
        assert!(Instant::now() < end, "the model never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    w.kill().unwrap();
    w.wait().unwrap();
    assert!(
        gone_within(&marker, Duration::from_secs(2)),
        "model processes outlived their worker: {:?}",
        processes_with(&marker)
    );
}
