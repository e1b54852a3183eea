//! Models besides the oscillator through the distributed evaluator (issue 25): spawned
//! workers serving a Python model (`worker serve --model FILE`) over iceoryx2 give, point for
//! point, the bits of the same function evaluated in-process; a model that reports errors,
//! crashes and hangs on known points costs exactly those points, with their causes, and
//! leaves no process behind; a worker serving another model is refused.

use coordinator::dispatch::{Completion, DispatchConfig, Dispatcher, Job};
use protocol::messages::{ModelId, Outcome, TaskErrorKind};
use protocol::transport::Namespace;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};
use stickslip_tests::{bin, Study};
use worker::model::file::ModelFile;

/// Branin's function in Python, the operations of [`branin`] in the same order, so that the
/// values agree to the bit; the scripts below start with it.
const BRANIN_DEF: &str = r#"
import json, math, os, signal, sys, time
def branin(x1, x2):
    b = 5.1 / (4.0 * math.pi * math.pi)
    c = 5.0 / math.pi
    t = 1.0 / (8.0 * math.pi)
    d = x2 - b * x1 * x1 + c * x1 - 6.0
    return d * d + 10.0 * (1.0 - t) * math.cos(x1) + 10.0
"#;

/// A persistent Branin with a fault plan keyed by the parameter `case`: case mod 100 in
/// 0..10 reports an error, 10..15 crashes (SIGSEGV), 15..17 hangs.
const BRANIN_FAULTS: &str = r#"
for line in sys.stdin:
    req = json.loads(line)
    p = req["params"]
    k = int(p["case"]) % 100
    print(f"case {int(p['case'])}", file=sys.stderr, flush=True)
    if k < 10:
        print(json.dumps({"id": req["id"], "error": f"case {int(p['case'])} refused"}), flush=True)
        continue
    if k < 15: os.kill(os.getpid(), signal.SIGSEGV)
    if k < 17: time.sleep(600)
    print(json.dumps({"id": req["id"], "outputs": {"f": branin(p["x1"], p["x2"])}}), flush=True)
"#;

const PROBLEM: &str = r#"
[model]
command = ["python3", "SCRIPT"]
outputs = ["f"]
[vary]
x1 = [-5.0, 10.0]
x2 = [0.0, 15.0]
[fixed]
case = 0
"#;

fn branin(x1: f64, x2: f64) -> f64 {
    use std::f64::consts::PI;
    let b = 5.1 / (4.0 * PI * PI);
    let c = 5.0 / PI;
    let t = 1.0 / (8.0 * PI);
    let d = x2 - b * x1 * x1 + c * x1 - 6.0;
    d * d + 10.0 * (1.0 - t) * x1.cos() + 10.0
}

/// The problem file and its model, with a script named after the study (so that a process
/// listing finds this test's programs and no other's).
fn model_file(study: &Study) -> (std::path::PathBuf, ModelFile, String) {
    let dir = study.dir.path();
    let script = format!("branin-{}.py", study.id);
    std::fs::write(dir.join(&script), format!("{BRANIN_DEF}{BRANIN_FAULTS}")).unwrap();
    let path = dir.join("branin.toml");
    std::fs::write(&path, PROBLEM.replace("SCRIPT", &script)).unwrap();
    let file = ModelFile::read(&path).unwrap().unwrap();
    assert_eq!(file.spec.params, ["case", "x1", "x2"]);
    (path, file, script)
}

/// Runs `points` (case, x1, x2) through `workers` spawned workers serving the model of
/// `path` (as `id`); the completions by job id.
fn evaluate(
    study: &Study,
    path: &Path,
    id: &ModelId,
    workers: usize,
    points: &[[f64; 3]],
) -> BTreeMap<u64, Completion> {
    let ns = Namespace::new(&study.id, &study.root()).unwrap();
    let mut cfg = DispatchConfig::new(workers, bin("worker"));
    cfg.model = Some(id.clone());
    cfg.worker_args = vec!["--model".into(), path.into()];
    let mut d = Dispatcher::start(&ns, cfg).unwrap();
    for (i, p) in points.iter().enumerate() {
        d.submit(Job::model(
            i as u64,
            id.clone(),
            p.to_vec(),
            Duration::from_secs(2),
        ));
    }
    let mut done = BTreeMap::new();
    let start = Instant::now();
    while done.len() < points.len() {
        assert!(start.elapsed() < Duration::from_secs(240), "too slow");
        for c in d.poll(Duration::from_millis(200)).unwrap() {
            assert!(done.insert(c.id(), c).is_none(), "a job completed twice");
        }
    }
    d.shutdown(Duration::from_secs(5));
    done
}

#[test]
fn a_python_model_over_the_bus_equals_the_function_in_process_and_fails_only_where_planned() {
    let study = Study::new("mo");
    let (path, file, script) = model_file(&study);
    // 200 points: case = the index, x on a 20 × 10 lattice of the box.
    let points: Vec<[f64; 3]> = (0..200)
        .map(|i| {
            let (a, b) = ((i % 20) as f64, (i / 20) as f64);
            [i as f64, -5.0 + 15.0 * a / 19.0, 15.0 * b / 9.0]
        })
        .collect();
    let done = evaluate(&study, &path, &file.id, 2, &points);
    let mut failed = [0usize; 3];
    for (i, p) in points.iter().enumerate() {
        let Completion::Done { result } = &done[&(i as u64)] else {
            panic!("point {i}: {:?}", done[&(i as u64)]);
        };
        match (i % 100, &result.outcome) {
            (0..10, Outcome::Failed(e)) => {
                assert_eq!(e.kind, TaskErrorKind::Model, "{i}: {e:?}");
                assert!(e.message.contains(&format!("case {i} refused")), "{e:?}");
                failed[0] += 1;
            }
            (10..15, Outcome::Failed(e)) => {
                assert_eq!(e.kind, TaskErrorKind::Model, "{i}: {e:?}");
                assert!(e.message.contains("signal 11"), "{i}: {}", e.message);
                assert!(
                    e.message.contains(&format!("case {i}")),
                    "stderr tail: {}",
                    e.message
                );
                failed[1] += 1;
            }
            (15..17, Outcome::Failed(e)) => {
                assert_eq!(e.kind, TaskErrorKind::Timeout, "{i}: {e:?}");
                assert!(e.message.contains("no answer within 2 s"), "{}", e.message);
                failed[2] += 1;
            }
            (_, Outcome::Outputs(o)) if i % 100 >= 17 => {
                let want = branin(p[1], p[2]);
                assert_eq!(o.len(), 1);
                assert_eq!(o[0].value.to_bits(), want.to_bits(), "point {i}");
                assert_eq!(o[0].uncertainty, None);
            }
            (_, other) => panic!("point {i}: {other:?}"),
        }
    }
    assert_eq!(failed, [20, 10, 4]);
    // The programs went with their workers.
    let marker = script;
    let end = Instant::now() + Duration::from_secs(3);
    while !processes_with(&marker).is_empty() {
        assert!(
            Instant::now() < end,
            "model processes left: {:?}",
            processes_with(&marker)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_worker_serving_another_model_is_refused() {
    let study = Study::new("mr");
    let (path, file, _) = model_file(&study);
    let other = ModelId {
        name: file.id.name.clone(),
        fingerprint: file.id.fingerprint ^ 1,
    };
    let ns = Namespace::new(&study.id, &study.root()).unwrap();
    let mut cfg = DispatchConfig::new(1, bin("worker"));
    cfg.model = Some(other.clone());
    cfg.worker_args = vec!["--model".into(), path.into()];
    let mut d = Dispatcher::start(&ns, cfg).unwrap();
    d.submit(Job::model(
        0,
        other,
        vec![50.0, 1.0, 2.0],
        Duration::from_secs(2),
    ));
    // Refused at its hello and asked to leave; respawned, refused again, until the
    // dispatcher calls it a crash loop.
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(3) {
        match d.poll(Duration::from_millis(200)) {
            Ok(done) => assert!(done.is_empty(), "{done:?}"),
            Err(e) => {
                assert!(e.to_string().contains("worker"), "{e}");
                break;
            }
        }
        assert_eq!(d.live_workers(), 0, "a misfit was admitted");
    }
    assert!(d.rejected_frames() > 0);
    d.shutdown(Duration::from_secs(2));
}

/// Processes whose command line holds `marker`.
fn processes_with(marker: &str) -> Vec<u32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        if let Ok(cmd) = std::fs::read(e.path().join("cmdline")) {
            if pid != std::process::id() && String::from_utf8_lossy(&cmd).contains(marker) {
                out.push(pid);
            }
        }
    }
    out
}

/// A clean persistent Branin (no faults) in `dir`, as `branin.py`, with its problem file;
/// points with x1 > 9.5 are refused by the model.
fn clean_model(dir: &Path) -> std::path::PathBuf {
    let body = r#"
for line in sys.stdin:
    req = json.loads(line)
    x1, x2 = req["params"]["x1"], req["params"]["x2"]
    if x1 > 9.5:
        print(json.dumps({"id": req["id"], "error": "x1 beyond 9.5"}), flush=True)
        continue
    out = {"f": branin(x1, x2), "g": {"value": x1 * x2, "uncertainty": 0.125}}
    print(json.dumps({"id": req["id"], "outputs": out}), flush=True)
"#;
    std::fs::write(dir.join("branin.py"), format!("{BRANIN_DEF}{body}")).unwrap();
    let path = dir.join("branin.toml");
    std::fs::write(
        &path,
        "[model]\ncommand = [\"python3\", \"branin.py\"]\noutputs = [\"f\", \"g\"]\n\
         [vary]\nx1 = [-5.0, 10.0]\nx2 = [0.0, 15.0]\n",
    )
    .unwrap();
    path
}

fn grid(study: &Study, args: &[&str]) -> (std::process::ExitStatus, String) {
    let out = stickslip_tests::coordinator(study, &["grid"])
        .args(args)
        .output()
        .unwrap();
    (
        out.status,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `coordinator grid --model`: a model's grid over the workers, every value the bits of the
/// function in-process, failures as rows with their cause; a rerun skips what is done, a
/// changed script is another model (refused), and two shards merge into the same rows.
#[test]
fn a_grid_over_a_python_model_resumes_shards_and_refuses_a_changed_script() {
    let study = Study::new("mg");
    let problem = clean_model(study.dir.path());
    let problem = problem.display().to_string();
    let out = study.path("out.csv");
    let out_s = out.display().to_string();
    let (status, err) = grid(&study, &["--model", &problem, "--n", "40", "-o", &out_s]);
    assert!(status.success(), "{err}");
    let rows = stickslip_tests::read_csv(&out);
    assert_eq!(rows.len(), 40);
    for r in &rows {
        let (x1, x2): (f64, f64) = (r["x1"].parse().unwrap(), r["x2"].parse().unwrap());
        if x1 > 9.5 {
            assert_eq!(r["status"], "failed", "{r:?}");
            assert!(r["error"].contains("x1 beyond 9.5"), "{r:?}");
            continue;
        }
        assert_eq!(r["status"], "ok", "{r:?}");
        let f: f64 = r["f"].parse().unwrap();
        assert_eq!(f.to_bits(), branin(x1, x2).to_bits(), "{r:?}");
        assert_eq!(r["f_uncertainty"], "");
        assert_eq!(r["g"].parse::<f64>().unwrap(), x1 * x2);
        assert_eq!(r["g_uncertainty"], "0.125");
    }
    let (status, err) = grid(&study, &["--model", &problem, "--n", "40", "-o", &out_s]);
    assert!(status.success(), "{err}");
    assert!(err.contains("40 already done"), "{err}");
    // Two shards and a merge give the same rows (values, status, error) as the whole grid.
    let mut shards = Vec::new();
    for k in ["1/2", "2/2"] {
        let s = study.path(&format!("s{}.csv", &k[..1]));
        let s_s = s.display().to_string();
        let (status, err) = grid(
            &study,
            &["--model", &problem, "--n", "40", "--shard", k, "-o", &s_s],
        );
        assert!(status.success(), "{err}");
        shards.push(s_s);
    }
    let merged = study.path("merged.csv").display().to_string();
    let mut args = vec!["merge", "-o", &merged];
    args.extend(shards.iter().map(String::as_str));
    let m = stickslip_tests::run("coordinator", &args);
    assert!(m.status.success(), "{}", String::from_utf8_lossy(&m.stderr));
    let key = |r: &stickslip_tests::Row| {
        [
            "id",
            "x1",
            "x2",
            "status",
            "f",
            "g",
            "g_uncertainty",
            "error",
        ]
        .map(|c| r[c].clone())
    };
    let whole: Vec<_> = rows.iter().map(key).collect();
    let mut parts: Vec<_> = stickslip_tests::read_csv(std::path::Path::new(&merged))
        .iter()
        .map(key)
        .collect();
    let mut whole_sorted = whole.clone();
    whole_sorted.sort();
    parts.sort();
    assert_eq!(parts, whole_sorted);
    // The script changes: another model, refused for this output.
    let script = study.dir.path().join("branin.py");
    let mut text = std::fs::read_to_string(&script).unwrap();
    text.push_str("# edited\n");
    std::fs::write(&script, text).unwrap();
    let (status, err) = grid(&study, &["--model", &problem, "--n", "40", "-o", &out_s]);
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(err.contains("model.fingerprint"), "{err}");
}

/// The copyable examples of `examples/models/` (README, "Your own simulator"): the
/// persistent and the one-shot Branin give the same values as the function in-process.
#[test]
fn the_shipped_model_examples_run() {
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/models");
    for file in ["branin.toml", "oneshot.toml"] {
        let study = Study::new("me");
        let out = study.path("out.csv");
        let problem = examples.join(file).display().to_string();
        let (status, err) = grid(
            &study,
            &[
                "--model",
                &problem,
                "--n",
                "12",
                "-o",
                &out.display().to_string(),
            ],
        );
        assert!(status.success(), "{file}: {err}");
        let rows = stickslip_tests::read_csv(&out);
        assert_eq!(rows.len(), 12, "{file}");
        for r in &rows {
            let (x1, x2): (f64, f64) = (r["x1"].parse().unwrap(), r["x2"].parse().unwrap());
            assert_eq!(r["status"], "ok", "{file}: {r:?}");
            let f: f64 = r["f"].parse().unwrap();
            assert_eq!(f.to_bits(), branin(x1, x2).to_bits(), "{file}: {r:?}");
        }
        // Nothing is written into the examples' directory.
        let left: Vec<_> = std::fs::read_dir(&examples)
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with("eval-"))
            .collect();
        assert!(
            left.is_empty(),
            "{file}: scratch directories left: {left:?}"
        );
    }
}

/// Issue 25's acceptance grid through the command line: 200 points over the model with the
/// fault plan (10 % errors, 5 % crashes, 2 % hangs, by the point's `case`): exactly those
/// points are failed rows with their causes, every other row is the function in-process to
/// the bit, and no model process is left.
#[test]
fn a_faulty_models_grid_fails_exactly_the_planned_points() {
    let study = Study::new("mf");
    let (path, _, script) = model_file(&study);
    let mut points = String::from("case,x1,x2\n");
    for i in 0..200 {
        let (a, b) = ((i % 20) as f64, (i / 20) as f64);
        points.push_str(&format!(
            "{i},{},{}\n",
            -5.0 + 15.0 * a / 19.0,
            15.0 * b / 9.0
        ));
    }
    std::fs::write(study.path("points.csv"), points).unwrap();
    let out = study.path("out.csv");
    let (status, err) = grid(
        &study,
        &[
            "--model",
            &path.display().to_string(),
            "--points",
            &study.path("points.csv").display().to_string(),
            // The model gets 0.9 of it: 2.07 s before a hung program is killed.
            "--task-timeout",
            "2.3",
            "-o",
            &out.display().to_string(),
        ],
    );
    assert!(status.success(), "{err}");
    assert!(
        err.contains("200 points, 0 already done, 166 evaluated, 34 failed"),
        "{err}"
    );
    let rows = stickslip_tests::read_csv(&out);
    assert_eq!(rows.len(), 200);
    for r in &rows {
        let case: usize = r["case"].parse().unwrap();
        let (x1, x2): (f64, f64) = (r["x1"].parse().unwrap(), r["x2"].parse().unwrap());
        let want = match case % 100 {
            0..10 => Some("refused"),
            10..15 => Some("signal 11"),
            15..17 => Some("no answer within"),
            _ => None,
        };
        match want {
            Some(cause) => {
                assert_eq!(r["status"], "failed", "{r:?}");
                assert!(r["error"].contains(cause), "{case}: {}", r["error"]);
            }
            None => {
                assert_eq!(r["status"], "ok", "{r:?}");
                let f: f64 = r["f"].parse().unwrap();
                assert_eq!(f.to_bits(), branin(x1, x2).to_bits(), "{r:?}");
            }
        }
    }
    let end = Instant::now() + Duration::from_secs(3);
    while !processes_with(&script).is_empty() {
        assert!(Instant::now() < end, "left: {:?}", processes_with(&script));
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Copies the Python Branin example (program, function, problem file) into `dir` and writes
/// beside it the same problem over the Rust model's worker binary; returns both files.
fn branin_studies(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/models");
    for f in ["branin.py", "branin_function.py", "branin.toml"] {
        std::fs::copy(examples.join(f), dir.join(f)).unwrap();
    }
    let rust = std::fs::read_to_string(examples.join("branin-rust.toml"))
        .unwrap()
        .replace(
            "\"../../target/release/branin-worker\"",
            &format!("{:?}", bin("branin-worker").display().to_string()),
        );
    assert!(rust.contains(&bin("branin-worker").display().to_string()));
    std::fs::write(dir.join("branin-rust.toml"), rust).unwrap();
    (dir.join("branin.toml"), dir.join("branin-rust.toml"))
}

/// `coordinator run` over a model, in this study's namespace and cache, with `args`.
fn study_run(study: &Study, args: &[&str]) -> std::process::Output {
    let cache = study.path("cache").display().to_string();
    stickslip_tests::coordinator(study, &["run", "--cache", &cache])
        .args(args)
        .output()
        .unwrap()
}

/// Issue 25's acceptance: a study of an external Python model of an analytic classification
/// map (Branin's level set f ≥ 40) gives the same samples and the same a_p after every
/// sample as the same function compiled into a worker binary and evaluated in-process
/// (`worker::model::serve_model`), bit for bit in sync mode; every sample is the function's
/// value at its point, and its class is f ≥ 40.
#[test]
fn a_study_of_a_python_model_equals_the_same_function_in_process() {
    let study = Study::new("ms");
    let (python, rust) = branin_studies(study.dir.path());
    let mut outputs = Vec::new();
    for (tag, problem) in [("py", &python), ("rs", &rust)] {
        let out = study.path(tag);
        let o = study_run(
            &study,
            &[
                "--problem",
                &problem.display().to_string(),
                "--budget",
                "26",
                "--reference-size",
                "400",
                "-o",
                &out.display().to_string(),
            ],
        );
        assert!(
            o.status.success(),
            "{tag}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        outputs.push(out);
    }
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(
        read(&outputs[0], "samples.csv"),
        read(&outputs[1], "samples.csv")
    );
    assert_eq!(
        read(&outputs[0], "convergence.csv"),
        read(&outputs[1], "convergence.csv")
    );
    let rows = stickslip_tests::read_csv(&outputs[0].join("samples.csv"));
    assert_eq!(rows.len(), 26);
    for r in &rows {
        let (x1, x2): (f64, f64) = (r["x1"].parse().unwrap(), r["x2"].parse().unwrap());
        let f: f64 = r["f"].parse().unwrap();
        assert_eq!(f.to_bits(), branin(x1, x2).to_bits(), "{r:?}");
        assert_eq!(r["class"], if f >= 40.0 { "1" } else { "0" }, "{r:?}");
    }
    // Both classes were found, and the map is learned (issue 25 asks for any threshold).
    assert!(rows.iter().any(|r| r["class"] == "1") && rows.iter().any(|r| r["class"] == "0"));
    let last = stickslip_tests::read_csv(&outputs[0].join("convergence.csv"))
        .pop()
        .unwrap();
    let (pos, neg): (f64, f64) = (
        last["ap_positive"].parse().unwrap(),
        last["ap_negative"].parse().unwrap(),
    );
    assert!(pos > 90.0 && neg > 90.0, "{last:?}");
    // The a_p recomputed here from the reference grid of the Python model: the share of the
    // reference points of each class (f ≥ 40 or not) that the metamodel puts in it cannot be
    // recomputed without the metamodel, but the reference itself is Branin's function.
    let metrics: serde_json::Value =
        serde_json::from_str(&read(&outputs[0], "metrics.json")).unwrap();
    let reference = metrics["reference"]["path"].as_str().unwrap();
    let refrows = stickslip_tests::read_csv(Path::new(reference));
    assert_eq!(refrows.len(), 400);
    for r in &refrows {
        let (x1, x2): (f64, f64) = (r["x1"].parse().unwrap(), r["x2"].parse().unwrap());
        assert_eq!(
            r["f"].parse::<f64>().unwrap().to_bits(),
            branin(x1, x2).to_bits()
        );
    }
    let m = &metrics["problem"]["model"];
    assert_eq!(
        (m["output"].as_str(), m["classify_at"].as_f64()),
        (Some("f"), Some(40.0))
    );
}

/// A study over a model killed mid-way resumes to the samples of an uninterrupted run (its
/// journal holds the model's outputs by name); a study whose model changed since is refused
/// with the cause; a regression (no `classify_at`) of another output reports MAE and R².
#[test]
fn a_model_study_resumes_refuses_a_changed_model_and_regresses() {
    let study = Study::new("mr");
    let (python, _) = branin_studies(study.dir.path());
    let problem = python.display().to_string();
    let whole = study.path("whole");
    let base = [
        "--problem",
        &problem,
        "--budget",
        "24",
        "--reference",
        "none",
    ];
    let o = study_run(
        &study,
        &[&base[..], &["-o", &whole.display().to_string()]].concat(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The same study, its coordinator SIGKILLed once 14 results are journaled.
    let cut = study.path("cut");
    let cache = study.path("cache").display().to_string();
    let mut child = stickslip_tests::coordinator(&study, &["run", "--cache", &cache])
        .args(base)
        .args(["-o", &cut.display().to_string()])
        .spawn()
        .unwrap();
    let journal = cut.join("journal.jsonl");
    let start = Instant::now();
    loop {
        let results = std::fs::read_to_string(&journal)
            .map(|t| t.matches("\"kind\":\"result\"").count())
            .unwrap_or(0);
        if results >= 14 {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no progress");
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before the cut"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    stickslip_tests::signal(child.id(), "KILL");
    child.wait().unwrap();
    let resume = |dir: &Path| {
        stickslip_tests::coordinator(&study, &["resume", &dir.display().to_string()])
            .output()
            .unwrap()
    };
    let o = resume(&cut);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |d: &Path| std::fs::read_to_string(d.join("samples.csv")).unwrap();
    assert_eq!(read(&cut), read(&whole));
    // The program changes: the journal's model is no longer this one.
    let journal = std::fs::read_to_string(cut.join("journal.jsonl")).unwrap();
    let lines: Vec<&str> = journal.lines().collect();
    let edited = study.path("edited");
    std::fs::create_dir_all(&edited).unwrap();
    std::fs::write(edited.join("journal.jsonl"), lines[..8].join("\n") + "\n").unwrap();
    let script = study.dir.path().join("branin.py");
    std::fs::write(
        &script,
        std::fs::read_to_string(&script).unwrap() + "# edited\n",
    )
    .unwrap();
    let o = resume(&edited);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("is no longer the one this study ran"), "{err}");
    // A regression of the model's second output over its own box.
    let reg = study.path("reg");
    std::fs::create_dir_all(&reg).unwrap();
    let body = r#"
for line in sys.stdin:
    req = json.loads(line)
    x1, x2 = req["params"]["x1"], req["params"]["x2"]
    out = {"f": branin(x1, x2), "g": {"value": x1 * x2, "uncertainty": 0.125}}
    print(json.dumps({"id": req["id"], "outputs": out}), flush=True)
"#;
    std::fs::write(reg.join("two.py"), format!("{BRANIN_DEF}{body}")).unwrap();
    let two = reg.join("two.toml");
    std::fs::write(
        &two,
        "[model]\ncommand = [\"python3\", \"two.py\"]\noutputs = [\"f\", \"g\"]\n\
         [vary]\nx1 = [-5.0, 10.0]\nx2 = [0.0, 15.0]\n[learn]\noutput = \"g\"\n\
         [study]\nbudget = 14\ninitial = 8\n",
    )
    .unwrap();
    let out = study.path("reg-out");
    let o = study_run(
        &study,
        &[
            "--problem",
            &two.display().to_string(),
            "--reference-size",
            "100",
            "-o",
            &out.display().to_string(),
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = stickslip_tests::read_csv(&out.join("samples.csv"));
    for r in &rows {
        let (x1, x2): (f64, f64) = (r["x1"].parse().unwrap(), r["x2"].parse().unwrap());
        assert_eq!(r["g"].parse::<f64>().unwrap(), x1 * x2, "{r:?}");
        assert_eq!(r["g_uncertainty"], "0.125");
        assert_eq!(
            r["f"].parse::<f64>().unwrap().to_bits(),
            branin(x1, x2).to_bits()
        );
    }
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    // g = x1·x2 is smooth: 14 samples fit it closely.
    assert!(
        metrics["final"]["r2"].as_f64().unwrap() > 0.99,
        "{metrics:#}"
    );
    assert_eq!(metrics["problem"]["sampler"], "eigf");
}

/// The Rust model examples (`examples/models/rust`, `worker::model::serve_model`): the
/// Rössler plane's study from the shipped problem file, the binary's `eval` against the
/// published exponent, and each misuse of a worker binary refused naming its cause.
#[test]
fn the_rust_model_examples_serve_and_refuse_misuse() {
    let study = Study::new("mx");
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/models");
    let rossler_bin = bin("rossler-worker").display().to_string();
    let rossler = std::fs::read_to_string(examples.join("rossler.toml"))
        .unwrap()
        .replace(
            "\"../../target/release/rossler-worker\"",
            &format!("{rossler_bin:?}"),
        );
    assert!(rossler.contains(&rossler_bin));
    let problem = study.path("rossler.toml");
    std::fs::write(&problem, &rossler).unwrap();
    let out = study.path("out");
    let o = study_run(
        &study,
        &[
            "--problem",
            &problem.display().to_string(),
            "--budget",
            "14",
            "--reference",
            "none",
            "-o",
            &out.display().to_string(),
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = stickslip_tests::read_csv(&out.join("samples.csv"));
    assert_eq!(rows.len(), 14);
    for r in &rows {
        let lle: f64 = r["lle"].parse().unwrap();
        let se: f64 = r["lle_uncertainty"].parse().unwrap();
        assert!(lle.is_finite() && se > 0.0, "{r:?}");
        assert_eq!(r["class"], if lle >= 0.01 { "1" } else { "0" }, "{r:?}");
    }
    // Rössler's classic point: λ1 = 0.0714 (Sprott 2003, Table A.1), within 4 standard
    // errors of the sign preset's estimate.
    let e = stickslip_tests::run("rossler-worker", &["eval", "--at", "0.2,0.2,5.7"]);
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    let v: serde_json::Value = serde_json::from_slice(&e.stdout).unwrap();
    let (lle, se) = (
        v["outputs"]["lle"]["value"].as_f64().unwrap(),
        v["outputs"]["lle"]["uncertainty"].as_f64().unwrap(),
    );
    assert!((lle - 0.0714).abs() < 4.0 * se, "{v}");
    let d = stickslip_tests::run("rossler-worker", &["describe"]);
    assert_eq!(
        String::from_utf8_lossy(&d.stdout).trim(),
        r#"{"name":"rossler","outputs":["lle"],"params":["a","b","c"]}"#
    );
    // Misuse: the stock worker for a worker binary's file, the binary without the file or
    // with a command's file, a file whose box names no parameter of the binary, no binary.
    let (python, rust) = branin_studies(study.dir.path());
    let (python, rust) = (python.display().to_string(), rust.display().to_string());
    let serve = [
        "serve",
        "--study",
        &study.id,
        "--index",
        "0",
        "--connect-timeout",
        "1",
    ];
    for (binary, extra, cause) in [
        (
            "worker",
            vec!["--model", rust.as_str()],
            "is served by its own worker binary",
        ),
        ("branin-worker", vec![], "serve needs --model FILE"),
        (
            "branin-worker",
            vec!["--model", python.as_str()],
            "its [model] runs a command",
        ),
    ] {
        let o = stickslip_tests::run(binary, &[&serve[..], &extra[..]].concat());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{binary} {extra:?}: {err}");
        assert!(err.contains(cause), "{binary} {extra:?}: {err}");
    }
    for (text, cause) in [
        (
            format!("[model]\nworker = {rossler_bin:?}\n[vary]\nx1 = [0, 1]\n"),
            "parameter a of the model is neither in [vary] nor in [fixed]",
        ),
        (
            "[model]\nworker = \"no-such-binary\"\n[vary]\na = [0.1, 0.2]\n".to_owned(),
            "no such file",
        ),
        (
            format!(
                "[model]\nworker = {rossler_bin:?}\noutputs = [\"lle\"]\n[vary]\na = [0.1, 0.2]\n"
            ),
            "outputs is for a command",
        ),
    ] {
        let path = study.path("bad.toml");
        std::fs::write(&path, &text).unwrap();
        let o = study_run(&study, &["--problem", &path.display().to_string()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(err.contains(cause), "{text}: {err}");
    }
}
