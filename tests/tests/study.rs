//! Studies end to end with the real binaries: resume after SIGKILL of the coordinator and
//! repeated worker kills give exactly the samples and metrics of an uninterrupted run.

use std::collections::HashMap;
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};
use stickslip_tests::{coordinator, kill_children_at_progress, run, signal, wait_until, Study};

const PROBLEM: &str = r#"
name = "T2"
qoi = "lle"
[vary]
K1 = [0.5, 1.0]
K2 = [0.0, 0.5]
[fixed]
Omega = 0.6
[study]
sampler = "mivor"
budget = 24
initial = 8
batch = 4
seed = 3
[evaluation]
t_average = 1500
blocks = 6
"#;

fn wait_ok(mut c: std::process::Child, limit: Duration) -> String {
    let end = Instant::now() + limit;
    loop {
        if let Some(s) = c.try_wait().unwrap() {
            let mut err = String::new();
            use std::io::Read;
            c.stderr.take().unwrap().read_to_string(&mut err).unwrap();
            assert!(s.success(), "exit {s}: {err}");
            return err;
        }
        assert!(Instant::now() < end, "exceeded {limit:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn results_in(journal: &Path) -> usize {
    std::fs::read_to_string(journal)
        .map(|t| {
            t.lines()
                .filter(|l| l.contains("\"kind\":\"result\""))
                .count()
        })
        .unwrap_or(0)
}

/// Setup shared by the tests: the problem file and a small reference set.
fn setup(study: &Study) -> (String, String) {
    let toml = study.path("t2.toml");
    std::fs::write(&toml, PROBLEM).unwrap();
    let cache = study.path("cache");
    let c = coordinator(
        study,
        &[
            "reference",
            "--problem",
            toml.to_str().unwrap(),
            "--size",
            "60",
            "--cache",
            cache.to_str().unwrap(),
        ],
    )
    .spawn()
    .unwrap();
    wait_ok(c, Duration::from_secs(120));
    let reference = std::fs::read_dir(&cache)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|e| e == "csv"))
        .expect("reference file");
    (toml.display().to_string(), reference.display().to_string())
}

fn run_args<'a>(toml: &'a str, reference: &'a str, out: &'a str) -> Vec<&'a str> {
    vec![
        "run",
        "--problem",
        toml,
        "--reference",
        reference,
        "--out",
        out,
    ]
}

fn outputs(dir: &Path) -> (String, String) {
    (
        std::fs::read_to_string(dir.join("samples.csv")).unwrap(),
        std::fs::read_to_string(dir.join("convergence.csv")).unwrap(),
    )
}

/// No evaluation id appears twice among the journal's results.
fn assert_no_repeats(journal: &Path) {
    let text = std::fs::read_to_string(journal).unwrap();
    let mut seen: HashMap<u64, usize> = HashMap::new();
    for l in text.lines() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        if v["kind"] == "result" {
            *seen.entry(v["id"].as_u64().unwrap()).or_default() += 1;
        }
    }
    let twice: Vec<_> = seen.iter().filter(|(_, n)| **n > 1).collect();
    assert!(twice.is_empty(), "evaluated twice: {twice:?}");
}

#[test]
fn resumed_and_fault_injected_studies_equal_an_uninterrupted_one() {
    let study = Study::new("r");
    let (toml, reference) = setup(&study);

    // Uninterrupted.
    let clean = study.path("clean");
    let c = coordinator(
        &study,
        &run_args(&toml, &reference, clean.to_str().unwrap()),
    )
    .spawn()
    .unwrap();
    wait_ok(c, Duration::from_secs(240));
    let (samples, convergence) = outputs(&clean);
    assert_eq!(samples.lines().count(), 1 + 24);
    assert!(convergence.lines().count() > 10);

    // SIGKILL the coordinator mid-study, then resume.
    let killed = study.path("killed");
    let c = coordinator(
        &study,
        &run_args(&toml, &reference, killed.to_str().unwrap()),
    )
    .spawn()
    .unwrap();
    let journal = killed.join("journal.jsonl");
    assert!(wait_until(Duration::from_secs(120), || results_in(
        &journal
    ) >= 10));
    signal(c.id(), "KILL");
    let mut c = c;
    let _ = c.wait();
    let done_before = results_in(&journal);
    assert!(done_before < 24, "study finished before the kill");
    std::thread::sleep(Duration::from_millis(300));
    let r = coordinator(&study, &["resume", killed.to_str().unwrap()])
        .spawn()
        .unwrap();
    let err = wait_ok(r, Duration::from_secs(240));
    assert!(
        err.contains(&format!("({} evaluated now", 24 - done_before)),
        "resume should evaluate only the {} missing points: {err}",
        24 - done_before
    );
    assert_eq!(outputs(&killed), (samples.clone(), convergence.clone()));
    assert_no_repeats(&journal);

    // Workers killed repeatedly.
    let faulty = study.path("faulty");
    let mut c = coordinator(
        &study,
        &run_args(&toml, &reference, faulty.to_str().unwrap()),
    )
    .spawn()
    .unwrap();
    // Kills paced by progress, not by the clock, so that every run sees all three.
    const KILL_AT: [usize; 3] = [4, 10, 16];
    let journal = faulty.join("journal.jsonl");
    let kills = kill_children_at_progress(
        &mut c,
        &KILL_AT,
        Duration::from_secs(300),
        || results_in(&journal),
        |kids| kids[0],
    );
    wait_ok(c, Duration::from_secs(5));
    assert_eq!(
        kills,
        KILL_AT.len(),
        "the study finished after {kills} kills"
    );
    assert_eq!(outputs(&faulty), (samples, convergence));
    assert_no_repeats(&faulty.join("journal.jsonl"));
    assert!(
        study.shm_leftovers().is_empty(),
        "{:?}",
        study.shm_leftovers()
    );
}

#[test]
fn bad_problems_are_rejected_before_anything_starts() {
    let study = Study::new("b");
    let toml = study.path("bad.toml");
    std::fs::write(&toml, "preset = \"P2\"\n[study]\nbudgit = 5\n").unwrap();
    let out = study.path("never");
    let o = coordinator(
        &study,
        &[
            "run",
            "--problem",
            toml.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    )
    .output()
    .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown field `budgit`"));
    assert!(!out.exists(), "nothing may be written for a bad problem");
    let o = coordinator(&study, &["run", "--problem", "P7"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown problem 'P7'"));
}

#[test]
fn async_mode_reaches_the_budget() {
    let study = Study::new("a");
    let toml = study.path("t2.toml");
    std::fs::write(&toml, PROBLEM).unwrap();
    let out = study.path("async");
    let c = coordinator(
        &study,
        &[
            "run",
            "--problem",
            toml.to_str().unwrap(),
            "--mode",
            "async",
            "--reference",
            "none",
            "--budget",
            "14",
            "--out",
            out.to_str().unwrap(),
        ],
    )
    .spawn()
    .unwrap();
    wait_ok(c, Duration::from_secs(240));
    let (samples, _) = outputs(&out);
    assert_eq!(samples.lines().count(), 1 + 14);
    for f in ["metrics.json", "journal.jsonl"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
}

#[test]
fn json_progress_stream_reports_every_observation() {
    let study = Study::new("j");
    let toml = study.path("t2.toml");
    std::fs::write(&toml, PROBLEM).unwrap();
    let out = study.path("json");
    let o = coordinator(
        &study,
        &[
            "run",
            "--problem",
            toml.to_str().unwrap(),
            "--reference",
            "none",
            "--budget",
            "10",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ],
    )
    .stdout(Stdio::piped())
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    assert!(lines
        .iter()
        .all(|v| v["event"] == "progress" && v["budget"] == 10));
    let samples: Vec<u64> = lines.iter().filter_map(|v| v["samples"].as_u64()).collect();
    for n in 1..=10 {
        assert!(
            samples.contains(&n),
            "no progress line at {n} samples: {samples:?}"
        );
    }
}

/// `coordinator paper` on one part: the report sets our a_p beside the paper's, a rerun
/// replays the journals without evaluating, `--render-only` re-renders, and a bad part
/// name is a usage error that writes nothing.
#[test]
fn paper_reproduction_of_one_part_reports_and_resumes() {
    let study = Study::new("p");
    let out = study.path("paper");
    let args = [
        "paper",
        "--only",
        "P1",
        "--repeats",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    let err = wait_ok(
        coordinator(&study, &args).spawn().unwrap(),
        Duration::from_secs(360),
    );
    assert!(err.contains("35 evaluated now"), "{err}");
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    assert!(report.contains("| P1 | 5 | 35 | 1 |"), "{report}");
    assert!(report.contains("/ 99.11 %"), "{report}");
    assert!(
        report.contains("| P1, literal crowding | 5 | 35 | 1 |"),
        "{report}"
    );
    // The project's samplers beside the paper's: the former defaults, today's, SUR.
    for label in [
        "P1, guided MiVor (radial Matérn 3/2; the default until issue 27)",
        "P1, guided MiVor, crowded points to U (radial Matérn 3/2)",
        "P1, guided MiVor, crowded points and variance steps to U (radial Matérn 3/2; the default since issue 27)",
        "P1, SUR, class-balanced (radial Matérn 3/2)",
    ] {
        assert!(
            report.contains(&format!("| {label} | 5 | 35 | 1 |")),
            "{report}"
        );
    }
    assert!(report.contains("## Differences explained"), "{report}");
    assert!(out.join("figures/p1-lle-curve.png").exists());
    let json = std::fs::read_to_string(out.join("reproduction.json")).unwrap();
    assert!(json.contains("\"classification\""));

    let again = wait_ok(
        coordinator(&study, &args).spawn().unwrap(),
        Duration::from_secs(240),
    );
    assert!(again.contains("(0 evaluated now"), "{again}");
    assert!(!again.contains("35 evaluated now"), "{again}");
    let rerendered = wait_ok(
        coordinator(
            &study,
            &["paper", "--render-only", "--out", out.to_str().unwrap()],
        )
        .spawn()
        .unwrap(),
        Duration::from_secs(30),
    );
    assert!(rerendered.contains("rendered"), "{rerendered}");
    // Rendering takes every saved result: a selection of parts, rows or repeats beside it
    // would be silently ignored, so it is a usage error that leaves the report alone.
    let rendered = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    for extra in [["--only", "P9"], ["--rows", "default"], ["--repeats", "3"]] {
        let mut args = vec!["paper", "--render-only", "--out", out.to_str().unwrap()];
        args.extend(extra);
        let o = run("coordinator", &args);
        assert_eq!(o.status.code(), Some(2), "{extra:?}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains("--render-only") && e.contains(extra[0]), "{e}");
        assert_eq!(
            std::fs::read_to_string(out.join("REPORT.md")).unwrap(),
            rendered
        );
    }

    // P1's default row alone, one repeat, into `dir` (waited for).
    let default_row_into = |dir: &std::path::Path| {
        run(
            "coordinator",
            &[
                "paper",
                "--only",
                "P1",
                "--rows",
                "default",
                "--repeats",
                "1",
                "--out",
                dir.to_str().unwrap(),
            ],
        )
    };
    // Some rows into the directory of all six would rewrite its report with those alone:
    // refused, naming what it would drop, and nothing changes.
    let saved = std::fs::read_to_string(out.join("reproduction.json")).unwrap();
    let o = default_row_into(&out);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("would drop") && e.contains("`P1, literal crowding`"),
        "{e}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("reproduction.json")).unwrap(),
        saved
    );
    // In a directory of its own the row runs, with the pictures of its own studies.
    let part = study.path("part");
    let err = wait_ok(
        coordinator(
            &study,
            &[
                "paper",
                "--only",
                "P1",
                "--rows",
                "default,",
                "--repeats",
                "1",
                "--out",
                part.to_str().unwrap(),
            ],
        )
        .spawn()
        .unwrap(),
        Duration::from_secs(240),
    );
    assert!(err.contains("35 evaluated now"), "{err}");
    let report = std::fs::read_to_string(part.join("REPORT.md")).unwrap();
    assert!(
        report.contains("| P1, guided MiVor, crowded points and variance steps to U (radial Matérn 3/2; the default since issue 27) | 5 | 35 | 1 |"),
        "{report}"
    );
    assert!(!report.contains("| P1 | 5 | 35 | 1 |"), "{report}");
    assert!(
        report.contains("the default guided MiVor samples"),
        "{report}"
    );
    assert!(part.join("figures/p1-lle-curve.png").exists());

    // A journal of other settings where a row's study belongs (the guided MiVor's, cut to its
    // start record, in the default row's place) is refused before it is resumed: named by
    // the setting that differs, nothing evaluated, the journal as it was.
    let swap = study
        .path("swap")
        .join("classification/P1-guided-uv/rep-01");
    std::fs::create_dir_all(&swap).unwrap();
    let guided =
        std::fs::read_to_string(out.join("classification/P1-guided/rep-01/journal.jsonl")).unwrap();
    let start = format!("{}\n", guided.lines().next().unwrap());
    std::fs::write(swap.join("journal.jsonl"), &start).unwrap();
    let o = default_row_into(&study.path("swap"));
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("holds a different study") && e.contains("`sampler`"),
        "{e}"
    );
    assert_eq!(
        std::fs::read_to_string(swap.join("journal.jsonl")).unwrap(),
        start
    );

    let bad_out = study.path("bad");
    let o = run(
        "coordinator",
        &["paper", "--only", "P9", "--out", bad_out.to_str().unwrap()],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown part `P9`"));
    assert!(!bad_out.exists());
    let o = run(
        "coordinator",
        &[
            "paper",
            "--rows",
            "default,nope",
            "--out",
            bad_out.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown row `nope`"));
    assert!(!bad_out.exists());
}

/// `--stop-at`: the study ends before its budget once both classes are sampled and the
/// estimated misclassified share is below the threshold; the share is in convergence.csv
/// and metrics.json, and a study without the rule runs to its budget.
#[test]
fn stopping_rule_ends_a_classification_study_early() {
    let study = Study::new("stop");
    let toml = study.path("p1.toml");
    // P1's box: the initial TPLHD has chaotic and regular points.
    std::fs::write(
        &toml,
        "name = \"S1\"\nqoi = \"lle\"\n[vary]\nOmega = [0.2, 1.0]\n[fixed]\nK1 = 1.0\nK2 = 0.0\n\
         [study]\nbudget = 20\ninitial = 8\nbatch = 2\n[evaluation]\nt_average = 600\nblocks = 6\n",
    )
    .unwrap();
    let run = |out: &str, extra: &[&str]| {
        let dir = study.path(out);
        let mut args = vec![
            "run",
            "--problem",
            toml.to_str().unwrap(),
            "--reference",
            "none",
            "--out",
            dir.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        wait_ok(
            coordinator(&study, &args).spawn().unwrap(),
            Duration::from_secs(240),
        );
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap())
                .unwrap();
        let conv = std::fs::read_to_string(dir.join("convergence.csv")).unwrap();
        (m, conv)
    };
    let (m, conv) = run("stopped", &["--stop-at", "0.45"]);
    assert_eq!(m["stopped_early"], true, "{m}");
    let n = m["samples"].as_u64().unwrap();
    assert!((8..20).contains(&n), "{m}");
    let mut lines = conv.lines();
    assert_eq!(
        lines.next(),
        Some("samples,ap_positive,ap_negative,misclassified_share")
    );
    let shares: Vec<f64> = lines
        .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(!shares.is_empty() && shares.iter().all(|s| (0.0..=0.5).contains(s)));
    assert!(*shares.last().unwrap() < 0.45);
    let (m, _) = run("full", &[]);
    assert_eq!(m["stopped_early"], false, "{m}");
    assert_eq!(m["samples"].as_u64(), Some(20));
    // A threshold outside (0, 0.5) is a usage error.
    let bad = coordinator(
        &study,
        &[
            "run",
            "--problem",
            toml.to_str().unwrap(),
            "--stop-at",
            "0.9",
        ],
    )
    .output()
    .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("stop_at"));
}

/// A journal of the format before the one problem record (issue 16; a P1 study of the
/// guided MiVor, 35 results, committed in `coordinator/tests/fixtures`) still resumes:
/// the whole journal is replayed without evaluating anything, and with its last 5 results
/// and end record removed, `resume` evaluates exactly those 5 and writes the same outputs.
#[test]
fn a_journal_of_the_previous_format_resumes() {
    let study = Study::new("old");
    let fixture = include_str!("../../coordinator/tests/fixtures/journal-p1-format1.jsonl");
    let reference = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../data/reference/P1-5000-3c9c9201358cfb3f.csv")
        .canonicalize()
        .unwrap();
    let mut lines: Vec<String> = fixture.lines().map(str::to_owned).collect();
    let mut start: serde_json::Value = serde_json::from_str(&lines[0]).unwrap();
    start["reference"] = reference.display().to_string().into();
    lines[0] = start.to_string();
    let write = |name: &str, lines: &[String]| {
        let dir = study.path(name);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("journal.jsonl"), lines.join("\n") + "\n").unwrap();
        dir
    };
    let full = write("full", &lines);
    let r = coordinator(&study, &["resume", full.to_str().unwrap()])
        .spawn()
        .unwrap();
    let err = wait_ok(r, Duration::from_secs(120));
    assert!(err.contains("(0 evaluated now"), "{err}");
    let mut cut = lines.clone();
    assert_eq!(cut.pop().as_deref(), Some("{\"kind\":\"end\"}"));
    for _ in 0..5 {
        let i = cut
            .iter()
            .rposition(|l| l.contains("\"kind\":\"result\""))
            .unwrap();
        cut.remove(i);
    }
    let partial = write("partial", &cut);
    let r = coordinator(&study, &["resume", partial.to_str().unwrap()])
        .spawn()
        .unwrap();
    let err = wait_ok(r, Duration::from_secs(120));
    assert!(err.contains("(5 evaluated now"), "{err}");
    // The 30 replayed results are the old journal's to the bit; the 5 evaluated now come
    // from this build's numerics (issue 26), which differ from the libm of the journal's
    // build in the last bits, and at chaotic P1 points a last bit is a new draw of the
    // finite-time exponent: the same points, and values within 4 standard errors.
    let rows = |d: &Path| stickslip_tests::read_csv(&d.join("samples.csv"));
    let (new, old) = (rows(&partial), rows(&full));
    assert_eq!(new.len(), 35);
    assert_eq!(old.len(), 35);
    let mut redrawn = Vec::new();
    for (i, (n, o)) in new.iter().zip(&old).enumerate() {
        for c in ["order", "id", "batch", "Omega", "initial"] {
            assert_eq!(n[c], o[c], "row {i}, {c}");
        }
        if n == o {
            continue;
        }
        redrawn.push(i);
        let v = |r: &stickslip_tests::Row, c: &str| -> f64 { r[c].parse().unwrap() };
        let bound = 4.0 * v(n, "lle_uncertainty").hypot(v(o, "lle_uncertainty"));
        assert!(
            (v(n, "lle") - v(o, "lle")).abs() <= bound,
            "row {i}: {n:?} against the old build's {o:?}"
        );
    }
    assert!(redrawn.len() <= 5, "{redrawn:?}");
    // The convergence rows before the first re-evaluated sample are the old ones.
    let first = redrawn.first().copied().unwrap_or(35);
    let conv = |d: &Path| stickslip_tests::read_csv(&d.join("convergence.csv"));
    for (n, o) in conv(&partial).iter().zip(&conv(&full)) {
        if n["samples"].parse::<usize>().unwrap() <= first {
            assert_eq!(n, o);
        }
    }
}
