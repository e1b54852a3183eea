//! Workers on other hosts, end to end over zenoh: a real coordinator listening on a loopback
//! TCP port and real `worker serve --connect` processes, each test with its own port, token
//! and study id. The same guarantees as the local bus: every point exactly once and
//! bit-identical to an in-process evaluation, whatever is killed; frames without the token or
//! of garbage are refused. One test moves the workers into a network namespace of their own.
//!
//! Built only with the feature `zenoh` (the binaries must carry it too): see `.ci/run`.

#![cfg(feature = "zenoh")]

mod common;

use common::{check_exactly_once_and_identical, grid_cmd, LLE_ARGS};
use std::collections::HashSet;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};
use stickslip_tests::{bin, finish, read_csv, signal, wait_until, Background, Study};

/// A free loopback port (bound and released: another process could take it in between,
/// which would make the coordinator fail loudly, not the test pass wrongly).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

/// A token unique to this test.
fn token() -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "tok-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    )
}

/// A coordinator's grid that waits for remote workers only.
struct Remote {
    endpoint: String,
    token: String,
}

impl Remote {
    fn on(addr: &str) -> Self {
        Self {
            endpoint: format!("tcp/{addr}:{}", free_port()),
            token: token(),
        }
    }

    fn loopback() -> Self {
        Self::on("127.0.0.1")
    }

    fn grid(&self, study: &Study, out: &str, n: usize) -> Command {
        let mut args: Vec<&str> = LLE_ARGS.to_vec();
        args.extend(["--listen", &self.endpoint, "--token", &self.token]);
        let mut c = grid_cmd(study, out, n, 0, &args);
        c.env("RUST_LOG", "info");
        c
    }

    /// `n` workers of `study` with the right token, logging to `PREFIX0.log`, …: their
    /// logs' names and the processes.
    fn workers(&self, study: &Study, prefix: &str, n: usize) -> (Vec<String>, Vec<Child>) {
        let logs: Vec<String> = (0..n).map(|i| format!("{prefix}{i}.log")).collect();
        let workers = logs
            .iter()
            .map(|l| self.worker(study, &self.token, &study.id, l))
            .collect();
        (logs, workers)
    }

    /// `worker serve --connect`; stderr (its log) goes to `log` in the study directory.
    fn worker(&self, study: &Study, token: &str, study_id: &str, log: &str) -> Child {
        self.worker_via(&[], study, token, study_id, log)
    }

    fn worker_via(
        &self,
        prefix: &[&str],
        study: &Study,
        token: &str,
        study_id: &str,
        log: &str,
    ) -> Child {
        self.worker_with(prefix, &[], study, token, study_id, log)
    }

    fn worker_with(
        &self,
        prefix: &[&str],
        extra: &[&str],
        study: &Study,
        token: &str,
        study_id: &str,
        log: &str,
    ) -> Child {
        let (program, pre) = match prefix.split_first() {
            Some((p, rest)) => (p.to_string(), rest.to_vec()),
            None => (bin("worker").display().to_string(), Vec::new()),
        };
        let mut c = Command::new(program);
        c.args(pre);
        if !prefix.is_empty() {
            c.arg(bin("worker"));
        }
        c.args(["serve", "--connect", &self.endpoint, "--token", token])
            .args(["--study", study_id])
            .args(extra);
        if !extra.contains(&"--connect-timeout") {
            c.args(["--connect-timeout", "30"]);
        }
        c.env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(study.path(log)).unwrap())
            .spawn()
            .unwrap()
    }
}

/// Rows in the grid's output so far.
fn progress(out: &std::path::Path) -> usize {
    std::fs::read_to_string(out).map_or(0, |t| t.lines().count().saturating_sub(1))
}

/// Evaluations the workers of these logs made, summed over their sessions
/// ("worker stops … completed=N").
fn evaluations(logs: &str) -> u64 {
    logs.split("completed=")
        .skip(1)
        .filter_map(|t| t.split_whitespace().next()?.parse::<u64>().ok())
        .sum()
}

/// Waits for each worker to exit by itself within `limit`; their logs' texts.
fn workers_exit(study: &Study, workers: Vec<Child>, logs: &[String], limit: Duration) -> String {
    for w in workers {
        let (s, _) = finish(w, limit);
        assert!(s.success(), "worker exit status {s}");
    }
    logs.iter()
        .map(|l| std::fs::read_to_string(study.path(l)).unwrap_or_default())
        .collect()
}

#[test]
fn three_remote_workers_evaluate_a_200_point_grid_bit_identically() {
    let study = Study::new("r");
    let remote = Remote::loopback();
    let coord = remote.grid(&study, "r.csv", 200).spawn().unwrap();
    let (logs, workers) = remote.workers(&study, "w", 3);
    let (status, err) = finish(coord, Duration::from_secs(300));
    assert!(status.success(), "{err}");
    let text = workers_exit(&study, workers, &logs, Duration::from_secs(10));
    check_exactly_once_and_identical(&read_csv(&study.path("r.csv")), 200);
    // All three took part, and they were told to stop (not left to notice the loss).
    assert_eq!(err.matches("remote worker joined").count(), 3, "{err}");
    assert_eq!(text.matches("reason=Shutdown").count(), 3, "{text}");
    assert!(
        study.shm_leftovers().is_empty(),
        "{:?}",
        study.shm_leftovers()
    );
}

/// A remote worker is SIGKILLed five times while the grid runs, paced by progress as in the
/// local test, and the test starts a replacement each time (a remote host's scheduler would).
#[test]
fn remote_workers_killed_mid_grid_lose_and_duplicate_nothing() {
    const KILL_AT: [usize; 5] = [20, 45, 70, 95, 120];
    let study = Study::new("rk");
    let remote = Remote::loopback();
    let out = study.path("rk.csv");
    let mut coord = remote.grid(&study, "rk.csv", 200).spawn().unwrap();
    let (mut logs, mut workers) = remote.workers(&study, "w", 3);
    let (start, mut kills) = (Instant::now(), 0usize);
    while coord.try_wait().unwrap().is_none() {
        std::thread::sleep(Duration::from_millis(20));
        assert!(start.elapsed() < Duration::from_secs(300), "grid too slow");
        if kills < KILL_AT.len() && progress(&out) >= KILL_AT[kills] {
            let victim = kills % workers.len();
            signal(workers[victim].id(), "KILL");
            let _ = workers[victim].wait();
            let log = format!("w{}.log", logs.len());
            workers[victim] = remote.worker(&study, &remote.token, &study.id, &log);
            logs.push(log);
            kills += 1;
        }
    }
    let (status, err) = finish(coord, Duration::from_secs(5));
    assert!(status.success(), "{err}");
    assert_eq!(
        kills,
        KILL_AT.len(),
        "the grid finished after {kills} kills"
    );
    // Each loss was noticed through the connection (zenoh liveliness), not left to the 1 s
    // heartbeat timeout.
    assert!(
        err.matches("worker is gone").count() >= KILL_AT.len(),
        "{err}"
    );
    assert!(!err.contains("silent or hung"), "{err}");
    workers_exit(&study, workers, &[], Duration::from_secs(10));
    check_exactly_once_and_identical(&read_csv(&out), 200);
}

/// A killed coordinator: its remote workers notice through the connection and, by default,
/// wait for it to come back (their `--grace`, 30 s); a rerun on the same endpoint is
/// finished by the same workers, as new sessions. A worker with a short grace leaves by
/// itself, promptly.
#[test]
fn killed_coordinator_loses_its_remote_workers_and_a_rerun_finishes() {
    let study = Study::new("rc");
    let remote = Remote::loopback();
    let out = study.path("rc.csv");
    let coord = remote.grid(&study, "rc.csv", 200).spawn().unwrap();
    let (logs, mut workers) = remote.workers(&study, "a", 2);
    let brief = remote.worker_with(
        &[],
        &["--grace", "1"],
        &study,
        &remote.token,
        &study.id,
        "brief.log",
    );
    assert!(wait_until(Duration::from_secs(120), || progress(&out) > 30));
    signal(coord.id(), "KILL");
    let _ = finish(coord, Duration::from_secs(5));
    let text = workers_exit(
        &study,
        vec![brief],
        &["brief.log".into()],
        Duration::from_secs(15),
    );
    assert!(text.contains("lost the coordinator"), "{text}");
    assert!(
        text.contains("did not come back within the grace period"),
        "{text}"
    );
    for w in workers.iter_mut() {
        assert!(
            w.try_wait().unwrap().is_none(),
            "a worker left within its grace"
        );
    }
    let first: HashSet<String> = read_csv(&out)
        .into_iter()
        .map(|r| r["id"].clone())
        .collect();

    let rerun = remote.grid(&study, "rc.csv", 200).spawn().unwrap();
    let (status, err) = finish(rerun, Duration::from_secs(300));
    assert!(status.success(), "{err}");
    let text = workers_exit(&study, workers, &logs, Duration::from_secs(10));
    assert_eq!(
        text.matches("reconnecting as a new session").count(),
        2,
        "{text}"
    );
    assert_eq!(text.matches("reason=Shutdown").count(), 2, "{text}");
    assert_eq!(err.matches("remote worker joined").count(), 2, "{err}");
    assert!(
        err.contains(&format!("{} already done", first.len())),
        "rerun did not skip the {} finished points: {err}",
        first.len()
    );
    check_exactly_once_and_identical(&read_csv(&out), 200);
}

/// A worker with a wrong token, and one with the right token but another study id, take no
/// part: the first is refused (and logged), the second listens on keys nobody publishes on.
#[test]
fn workers_with_a_wrong_token_or_study_evaluate_nothing() {
    let study = Study::new("rt");
    let remote = Remote::loopback();
    let coord = remote.grid(&study, "rt.csv", 40).spawn().unwrap();
    let bad = remote.worker_with(
        &[],
        &["--grace", "2"],
        &study,
        "not-the-token",
        &study.id,
        "bad.log",
    );
    let other = remote.worker(&study, &remote.token, "another-study", "other.log");
    // The intruders are there first; then the real worker.
    std::thread::sleep(Duration::from_millis(500));
    let good = remote.worker(&study, &remote.token, &study.id, "good.log");
    let (status, err) = finish(coord, Duration::from_secs(300));
    assert!(status.success(), "{err}");
    assert!(
        err.contains("refused a frame: wrong or missing token"),
        "{err}"
    );
    assert_eq!(err.matches("remote worker joined").count(), 1, "{err}");
    workers_exit(&study, vec![good], &[], Duration::from_secs(10));
    let good_log = std::fs::read_to_string(study.path("good.log")).unwrap();
    assert!(good_log.contains("completed=40"), "{good_log}");
    // The intruders leave when the coordinator is gone, having evaluated nothing, and
    // fail: the wrong token says what it was never told.
    for (w, log) in [(bad, "bad.log"), (other, "other.log")] {
        let (s, _) = finish(w, Duration::from_secs(40));
        let text = std::fs::read_to_string(study.path(log)).unwrap();
        assert!(text.contains("completed=0"), "{log}: {text} ({s})");
        assert_eq!(s.code(), Some(1), "{log}: {text}");
    }
    let bad_log = std::fs::read_to_string(study.path("bad.log")).unwrap();
    assert!(bad_log.contains("check --token"), "{bad_log}");
    assert!(bad_log.contains("never answered this worker"), "{bad_log}");
    check_exactly_once_and_identical(&read_csv(&study.path("rt.csv")), 40);
}

/// Issue 24, item 3: about 100 idle TCP connections kept every worker out (zenoh's default
/// of 100 links pending their handshake for 10 s each). With the limits the coordinator sets
/// (1024 pending, 3 s), 200 idle connections opened before the worker do not delay it: it
/// joins within 2 s (with zenoh's defaults it waited for the first idle link to time out,
/// about 10 s).
#[test]
fn idle_connections_do_not_keep_a_worker_out() {
    let study = Study::new("ri");
    let remote = Remote::loopback();
    let out = study.path("ri.csv");
    // The coordinator's log goes to a file, read while it runs: it says when the worker
    // joined (its first valid hello).
    let coord_log = study.path("coordinator.log");
    let coord = remote
        .grid(&study, "ri.csv", 20)
        .stderr(std::fs::File::create(&coord_log).unwrap())
        .spawn()
        .unwrap();
    let addr = remote.endpoint.trim_start_matches("tcp/").to_owned();
    assert!(
        wait_until(Duration::from_secs(60), || std::net::TcpStream::connect(
            &addr
        )
        .is_ok()),
        "the coordinator never listened"
    );
    let idle: Vec<std::net::TcpStream> = (0..200)
        .map(|_| std::net::TcpStream::connect(&addr).expect("an idle connection"))
        .collect();
    let start = Instant::now();
    let w = remote.worker(&study, &remote.token, &study.id, "w.log");
    assert!(wait_until(Duration::from_secs(30), || {
        std::fs::read_to_string(&coord_log).is_ok_and(|t| t.contains("remote worker joined"))
    }));
    let joined = start.elapsed();
    drop(idle);
    let (status, _) = finish(coord, Duration::from_secs(120));
    let err = std::fs::read_to_string(&coord_log).unwrap();
    assert!(status.success(), "{err}");
    workers_exit(&study, vec![w], &[], Duration::from_secs(10));
    check_exactly_once_and_identical(&read_csv(&out), 20);
    eprintln!("joined behind 200 idle connections after {joined:?}");
    assert!(
        joined < Duration::from_secs(2),
        "the worker joined after {joined:?} behind 200 idle connections"
    );
}

#[test]
fn a_foreign_coordinator_token_has_no_effect_on_a_running_grid() {
    let study = Study::new("rf");
    let remote = Remote::loopback();
    let out = study.path("rf.csv");
    let coord = remote.grid(&study, "rf.csv", 60).spawn().unwrap();
    let (logs, workers) = remote.workers(&study, "w", 2);
    assert!(wait_until(Duration::from_secs(60), || progress(&out) > 3));
    let inj = protocol::transport::remote::Injector::connect(&remote.endpoint, &study.id).unwrap();
    let foreign = inj
        .declare_coordinator_alive("0123456789abcdef0123456789abcdef")
        .unwrap();
    let twin = inj.declare_coordinator_alive(inj.coordinator()).unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    drop(twin);
    let (status, err) = finish(coord, Duration::from_secs(300));
    drop(foreign);
    assert!(status.success(), "{err}");
    let text = workers_exit(&study, workers, &logs, Duration::from_secs(10));
    assert_eq!(err.matches("remote worker joined").count(), 2, "{err}");
    assert_eq!(text.matches("reason=Shutdown").count(), 2, "{text}");
    assert!(!text.contains("lost the coordinator"), "{text}");
    assert_eq!(
        text.matches("not our coordinator's").count(),
        2,
        "each worker logs the foreign token: {text}"
    );
    check_exactly_once_and_identical(&read_csv(&out), 60);
}

/// Issue 24, item 2: a remote worker stopped for 3 s (SIGSTOP, as a host stalls) with the
/// default flags: the grid completes, every point once and identical, and the worker is
/// not sent away for its silence (the remote heartbeat timeout is 10 s; if the link's 3 s
/// lease closed its session, it comes back as a new one).
#[test]
fn a_worker_stopped_for_three_seconds_loses_nothing() {
    let study = Study::new("rp");
    let remote = Remote::loopback();
    let out = study.path("rp.csv");
    let coord = remote.grid(&study, "rp.csv", 300).spawn().unwrap();
    let (logs, workers) = remote.workers(&study, "w", 2);
    assert!(wait_until(Duration::from_secs(60), || progress(&out) > 10));
    signal(workers[0].id(), "STOP");
    std::thread::sleep(Duration::from_secs(3));
    signal(workers[0].id(), "CONT");
    let (status, err) = finish(coord, Duration::from_secs(300));
    assert!(status.success(), "{err}");
    assert!(!err.contains("silent or hung"), "{err}");
    let text = workers_exit(&study, workers, &logs, Duration::from_secs(10));
    assert_eq!(text.matches("reason=Shutdown").count(), 2, "{text}");
    check_exactly_once_and_identical(&read_csv(&out), 300);
}

/// Issue 24, item 4: a second of a grid's traffic, recorded by a client with no token
/// and put again three times, evaluate nothing: every replayed frame is refused on both
/// sides before it is decoded, and the workers evaluate each point exactly once.
#[test]
fn replayed_frames_evaluate_nothing() {
    let study = Study::new("rr");
    let remote = Remote::loopback();
    let out = study.path("rr.csv");
    let coord = remote.grid(&study, "rr.csv", 300).spawn().unwrap();
    let (logs, workers) = remote.workers(&study, "w", 2);
    assert!(wait_until(Duration::from_secs(60), || progress(&out) > 5));
    let inj = protocol::transport::remote::Injector::connect(&remote.endpoint, &study.id).unwrap();
    let recorded = inj.record(Duration::from_secs(1)).unwrap();
    let tasks = recorded.iter().filter(|(k, _)| k.contains("/c2w/")).count();
    let results = recorded.iter().filter(|(k, _)| k.contains("/w2c/")).count();
    assert!(
        tasks > 0 && results > 0,
        "recorded {tasks} frames to workers and {results} to the coordinator"
    );
    for _ in 0..3 {
        inj.replay(&recorded).unwrap();
    }
    let (status, err) = finish(coord, Duration::from_secs(300));
    assert!(status.success(), "{err}");
    let text = workers_exit(&study, workers, &logs, Duration::from_secs(10));
    let evaluated = evaluations(&text);
    assert_eq!(evaluated, 300, "evaluations for 300 points: {text}");
    assert!(text.contains("a replayed or out-of-order frame"), "{text}");
    assert!(
        err.contains("refused a frame: a replayed or out-of-order frame"),
        "{err}"
    );
    check_exactly_once_and_identical(&read_csv(&out), 300);
}

#[test]
fn garbage_on_the_study_key_expressions_is_rejected_and_the_grid_completes() {
    let study = Study::new("rg");
    let remote = Remote::loopback();
    let out = study.path("rg.csv");
    let coord = remote.grid(&study, "rg.csv", 60).spawn().unwrap();
    let (logs, workers) = remote.workers(&study, "w", 2);
    assert!(wait_until(Duration::from_secs(60), || progress(&out) > 2));
    {
        use protocol::transport::remote::envelope::{seal, Context, Direction};
        use protocol::transport::remote::Injector;
        // The real workers' session ids, from their logs ("worker=remote <zid>").
        let zids: Vec<String> = logs
            .iter()
            .filter_map(|l| {
                let text = std::fs::read_to_string(study.path(l)).ok()?;
                let rest = text.split("worker=remote ").nth(1)?;
                Some(rest.split_whitespace().next()?.to_owned())
            })
            .collect();
        assert_eq!(zids.len(), 2, "worker logs without their session ids");
        let inj = Injector::connect(&remote.endpoint, &study.id).unwrap();
        let shutdown = protocol::codec::encode(&protocol::messages::Message::Shutdown).unwrap();
        let mut wrong_version = shutdown.clone();
        wrong_version[4] = 99;
        let garbage: Vec<Vec<u8>> = vec![
            vec![0xde, 0xad, 0xbe, 0xef, 0x01, 0x02, 0x03],
            b"SSLP\x01\x00\xff\xff\xff".to_vec(),
            wrong_version.clone(),
        ];
        let tok = remote.token.as_bytes();
        // A session id of nobody's, for frames sealed right (as only a token holder could)
        // around garbage: numbered from 1 in its own window, so that they pass it and reach
        // the decoder. Sealed for a real worker's session, a high number would shut that
        // worker's own frames out (a token holder can do that; nobody else can).
        let fake = "0123456789abcdef0123456789abcdef";
        let fake_ctx = Context {
            direction: Direction::ToCoordinator,
            study: &study.id,
            coordinator: inj.coordinator(),
            session: fake,
        };
        for (n, g) in garbage.iter().enumerate() {
            inj.to_coordinator(fake, &seal(tok, &fake_ctx, n as u64 + 1, g))
                .unwrap();
        }
        for zid in &zids {
            let to_c = Context {
                direction: Direction::ToCoordinator,
                study: &study.id,
                coordinator: inj.coordinator(),
                session: zid,
            };
            let to_w = Context {
                direction: Direction::ToWorker,
                ..to_c
            };
            for g in &garbage {
                // Raw, and sealed with a wrong token.
                inj.to_coordinator(zid, g).unwrap();
                inj.to_coordinator(zid, &seal(b"wrong", &to_c, 1 << 40, g))
                    .unwrap();
                inj.to_worker(zid, g).unwrap();
                // Sealed right but numbered 0: refused as a replay, before decoding.
                inj.to_worker(zid, &seal(tok, &to_w, 0, g)).unwrap();
            }
            // A real worker's identity without the token: refused, whatever it says.
            inj.to_coordinator(zid, &seal(b"wrong", &to_c, 1 << 40, &shutdown))
                .unwrap();
            // Valid shutdowns without the token, or sealed for the other worker, must not
            // stop a worker.
            inj.to_worker(zid, &shutdown).unwrap();
            inj.to_worker(zid, &seal(b"wrong", &to_w, 1 << 40, &shutdown))
                .unwrap();
            let other = zids.iter().find(|z| *z != zid).unwrap();
            let elsewhere = Context {
                session: other,
                ..to_w
            };
            inj.to_worker(zid, &seal(tok, &elsewhere, 1 << 40, &shutdown))
                .unwrap();
        }
        // Garbage on every worker's key at once, and on keys that are no session's.
        inj.to_worker("*", &garbage[0]).unwrap();
        inj.to_coordinator("*", &garbage[0]).unwrap();
        inj.to_coordinator("not-a-session", &garbage[0]).unwrap();
        std::thread::sleep(Duration::from_millis(300));
    }
    let (status, err) = finish(coord, Duration::from_secs(300));
    assert!(status.success(), "{err}");
    let text = workers_exit(&study, workers, &logs, Duration::from_secs(10));
    assert!(
        err.contains("refused a frame: wrong or missing token"),
        "{err}"
    );
    assert!(
        err.contains("rejected frame on the results channel"),
        "{err}"
    );
    assert!(err.contains("protocol version 99"), "{err}");
    assert!(err.contains("refused a frame: not a session id"), "{err}");
    assert!(text.contains("wrong or missing token"), "{text}");
    assert!(text.contains("a replayed or out-of-order frame"), "{text}");
    assert_eq!(text.matches("reason=Shutdown").count(), 2, "{text}");
    check_exactly_once_and_identical(&read_csv(&out), 60);
}

/// Synchronous studies do not depend on who evaluates or what fails: two seeds of P1 with
/// one local and one remote worker (SIGKILLed mid-study and replaced; it rejoins for the
/// second study, as in a job script) give the same samples, bit for bit, as with two local
/// workers.
#[test]
fn studies_with_local_and_remote_workers_equal_local_ones() {
    let study = Study::new("rs");
    let remote = Remote::loopback();
    let run = |dir: &str, extra: &[&str]| {
        let mut c = Command::new(bin("coordinator"));
        c.args([
            "run",
            "--problem",
            "P1",
            "--repeat",
            "2",
            "--quiet",
            "--out",
        ])
        .arg(study.path(dir))
        .args(study.coordinator_args())
        .args(extra)
        .env("RUST_LOG", "info")
        .background();
        c
    };
    let local = run("local", &["--workers", "2"]).spawn().unwrap();
    let (status, err) = finish(local, Duration::from_secs(300));
    assert!(status.success(), "{err}");
    let mixed = run(
        "mixed",
        &[
            "--workers",
            "1",
            "--listen",
            &remote.endpoint,
            "--token",
            &remote.token,
        ],
    )
    .spawn()
    .unwrap();
    let rejoining = |log: &str| {
        remote.worker_with(
            &[],
            &["--rejoin", "--connect-timeout", "5"],
            &study,
            &remote.token,
            &study.id,
            log,
        )
    };
    let mut w = rejoining("w.log");
    // Two more remote workers that stay: several sessions rejoin the second study at once.
    let others: Vec<Child> = ["x1.log", "x2.log"].iter().map(|l| rejoining(l)).collect();
    // The first remote worker is SIGKILLed in the middle of the first study and replaced.
    let journal = study.path("mixed/rep-01/journal.jsonl");
    let results = || {
        std::fs::read_to_string(&journal).map_or(0, |t| t.matches("\"kind\":\"result\"").count())
    };
    assert!(
        wait_until(Duration::from_secs(120), || results() >= 15),
        "the first study did not reach 15 results"
    );
    signal(w.id(), "KILL");
    let _ = w.wait();
    let w = rejoining("w2.log");
    let (status, err) = finish(mixed, Duration::from_secs(300));
    assert!(status.success(), "{err}");
    let mut all = vec![w];
    all.extend(others);
    let logs: Vec<String> = ["w2.log", "x1.log", "x2.log"].map(String::from).to_vec();
    let text = workers_exit(&study, all, &logs, Duration::from_secs(30));
    assert!(text.matches("reason=Shutdown").count() >= 5, "{text}");
    assert_eq!(
        text.matches("no further coordinator: leaving").count(),
        3,
        "{text}"
    );
    // Nothing of ours was refused: every rejoin found the right coordinator.
    assert!(!err.contains("refused a frame"), "{err}");
    let evaluated = evaluations(&text);
    assert!(evaluated > 0, "the remote worker took no part: {text}");
    for rep in ["rep-01", "rep-02"] {
        let a = std::fs::read_to_string(study.path(&format!("local/{rep}/samples.csv"))).unwrap();
        let b = std::fs::read_to_string(study.path(&format!("mixed/{rep}/samples.csv"))).unwrap();
        assert_eq!(a, b, "{rep}: samples differ");
    }
}

/// A network namespace with one end of a veth pair, the other end on the host; removed on
/// drop (the namespace takes its end of the pair with it).
struct NetNs {
    name: String,
    /// The host's end of the veth pair.
    host_if: String,
}

impl NetNs {
    /// The namespace number `net` of this test process (names unique per process and
    /// test); an error (with the reason) where namespaces cannot be made: not root, no `ip`.
    fn create_tagged(net: u8, host_addr: &str, ns_addr: &str) -> Result<Self, String> {
        let tag = format!("{}x{net}", std::process::id() % 100_000);
        let (host_if, ns_if) = (format!("ssh{tag}"), format!("ssn{tag}"));
        let me = Self {
            name: format!("ssw{tag}"),
            host_if: host_if.clone(),
        };
        let steps: Vec<Vec<String>> = vec![
            vec!["netns".into(), "add".into(), me.name.clone()],
            vec![
                "link".into(),
                "add".into(),
                host_if.clone(),
                "type".into(),
                "veth".into(),
                "peer".into(),
                "name".into(),
                ns_if.clone(),
            ],
            vec![
                "link".into(),
                "set".into(),
                ns_if.clone(),
                "netns".into(),
                me.name.clone(),
            ],
            vec![
                "addr".into(),
                "add".into(),
                format!("{host_addr}/30"),
                "dev".into(),
                host_if.clone(),
            ],
            vec!["link".into(), "set".into(), host_if, "up".into()],
        ];
        let in_ns: Vec<Vec<String>> = vec![
            vec![
                "addr".into(),
                "add".into(),
                format!("{ns_addr}/30"),
                "dev".into(),
                ns_if.clone(),
            ],
            vec!["link".into(), "set".into(), ns_if, "up".into()],
            vec!["link".into(), "set".into(), "lo".into(), "up".into()],
        ];
        let run = |args: &[String]| -> Result<(), String> {
            let o = Command::new("ip")
                .args(args)
                .output()
                .map_err(|e| format!("ip: {e}"))?;
            if o.status.success() {
                Ok(())
            } else {
                Err(format!(
                    "ip {}: {}",
                    args.join(" "),
                    String::from_utf8_lossy(&o.stderr).trim()
                ))
            }
        };
        for s in &steps {
            run(s)?;
        }
        for s in &in_ns {
            let mut a = vec!["-n".to_string(), me.name.clone()];
            a.extend(s.iter().cloned());
            run(&a)?;
        }
        Ok(me)
    }

    /// Takes the link down (both ends lose it) for `span`, then up again.
    fn cut(&self, span: Duration) {
        let set = |state: &str| {
            let ok = Command::new("ip")
                .args(["link", "set", &self.host_if, state])
                .status()
                .is_ok_and(|s| s.success());
            assert!(ok, "ip link set {} {state}", self.host_if);
        };
        set("down");
        std::thread::sleep(span);
        set("up");
    }
}

impl Drop for NetNs {
    fn drop(&mut self) {
        let _ = Command::new("ip")
            .args(["netns", "del", &self.name])
            .status();
    }
}

/// A network namespace for a test, or `None` (skip) where none can be made; CI, which has
/// root and `ip`, sets `STICKSLIP_REQUIRE_NETNS` so that a skip there would fail instead of
/// hiding a broken test. Each test takes its own pair of /30 addresses (`net` in 0..64).
fn netns_or_skip(net: u8) -> Option<(NetNs, String, String)> {
    let (host_addr, ns_addr) = (
        format!("10.213.{}.1", 40 + net),
        format!("10.213.{}.2", 40 + net),
    );
    match NetNs::create_tagged(net, &host_addr, &ns_addr) {
        Ok(ns) => Some((ns, host_addr, ns_addr)),
        Err(why) if std::env::var_os("STICKSLIP_REQUIRE_NETNS").is_some() => {
            panic!("STICKSLIP_REQUIRE_NETNS is set but no namespace could be made: {why}")
        }
        Err(why) => {
            eprintln!("skipped: cannot create a network namespace here ({why})");
            None
        }
    }
}

/// The workers live in their own network namespace, joined to the coordinator's by a veth
/// pair with addresses of that private link only: they reach the coordinator as another host
/// would, through a real interface, not through loopback or shared memory.
#[test]
fn workers_in_another_network_namespace_join_over_a_veth_link() {
    let Some((ns, host_addr, _)) = netns_or_skip(7) else {
        return;
    };
    let host_addr = host_addr.as_str();
    let study = Study::new("rn");
    let remote = Remote::on(host_addr);
    let coord = remote.grid(&study, "rn.csv", 60).spawn().unwrap();
    let via = ["ip", "netns", "exec", ns.name.as_str()];
    let logs: Vec<String> = (0..2).map(|i| format!("w{i}.log")).collect();
    let workers: Vec<Child> = logs
        .iter()
        .map(|l| remote.worker_via(&via, &study, &remote.token, &study.id, l))
        .collect();
    let (status, err) = finish(coord, Duration::from_secs(300));
    assert!(status.success(), "{err}");
    let text = workers_exit(&study, workers, &logs, Duration::from_secs(10));
    assert_eq!(err.matches("remote worker joined").count(), 2, "{err}");
    assert_eq!(text.matches("reason=Shutdown").count(), 2, "{text}");
    check_exactly_once_and_identical(&read_csv(&study.path("rn.csv")), 60);
    drop(ns);
}

/// Issue 24, item 2: the link between the coordinator and its workers goes down for 5 s
/// (longer than the 3 s lease: both sides close the connection) mid-grid, with the README's
/// flags. The workers reconnect as new sessions within their grace, the coordinator waits
/// for them and re-dispatches what the lost sessions held: the grid completes, every point
/// once and identical to an in-process evaluation.
#[test]
fn a_five_second_link_cut_loses_nothing() {
    let Some((ns, host_addr, _)) = netns_or_skip(8) else {
        return;
    };
    let study = Study::new("rl");
    let remote = Remote::on(&host_addr);
    let out = study.path("rl.csv");
    let coord = remote.grid(&study, "rl.csv", 120).spawn().unwrap();
    let via = ["ip", "netns", "exec", ns.name.as_str()];
    let logs: Vec<String> = (0..2).map(|i| format!("w{i}.log")).collect();
    let workers: Vec<Child> = logs
        .iter()
        .map(|l| remote.worker_via(&via, &study, &remote.token, &study.id, l))
        .collect();
    assert!(wait_until(Duration::from_secs(120), || progress(&out) > 10));
    let before = progress(&out);
    ns.cut(Duration::from_secs(5));
    let (status, err) = finish(coord, Duration::from_secs(300));
    assert!(status.success(), "{err}");
    assert!(before < 120, "the grid ended before the cut");
    let text = workers_exit(&study, workers, &logs, Duration::from_secs(10));
    assert_eq!(text.matches("reason=Shutdown").count(), 2, "{text}");
    assert_eq!(
        text.matches("reconnecting as a new session").count(),
        2,
        "both workers lost the link: {text}"
    );
    check_exactly_once_and_identical(&read_csv(&out), 120);
    drop(ns);
}

/// Issue 25: a model of one's own over zenoh. A grid of a Python model with remote workers
/// only, each given the same problem file (`worker serve --model FILE --connect`); a remote
/// worker without it (the oscillator's) is refused; every value equals the function
/// in-process to the bit.
#[test]
fn remote_workers_serve_a_model_of_ones_own() {
    let study = Study::new("rm");
    let remote = Remote::loopback();
    std::fs::write(
        study.path("sum.py"),
        "import json, sys\nfor line in sys.stdin:\n    r = json.loads(line)\n    p = r[\"params\"]\n    \
         print(json.dumps({\"id\": r[\"id\"], \"outputs\": {\"f\": p[\"x1\"] * p[\"x2\"] + 0.1}}), flush=True)\n",
    )
    .unwrap();
    let problem = study.path("sum.toml");
    std::fs::write(
        &problem,
        "[model]\ncommand = [\"python3\", \"sum.py\"]\noutputs = [\"f\"]\n[vary]\nx1 = [0, 1]\nx2 = [-1, 1]\n",
    )
    .unwrap();
    let problem = problem.display().to_string();
    let out = study.path("sum.csv");
    let mut c = Command::new(bin("coordinator"));
    c.args([
        "grid",
        "--model",
        &problem,
        "--n",
        "40",
        "--workers",
        "0",
        "--quiet",
        "-o",
    ])
    .arg(&out)
    .args(study.coordinator_args())
    .args(["--listen", &remote.endpoint, "--token", &remote.token])
    .env("RUST_LOG", "info")
    .background();
    let coord = c.spawn().unwrap();
    let with_model = ["--model", problem.as_str()];
    let workers: Vec<Child> = ["w0.log", "w1.log"]
        .iter()
        .map(|l| remote.worker_with(&[], &with_model, &study, &remote.token, &study.id, l))
        .collect();
    let stranger = remote.worker_with(
        &[],
        &["--grace", "0"],
        &study,
        &remote.token,
        &study.id,
        "oscillator.log",
    );
    let (status, err) = finish(coord, Duration::from_secs(120));
    assert!(status.success(), "{err}");
    assert!(
        err.contains("a worker that serves the oscillator joined a run of model sum"),
        "{err}"
    );
    workers_exit(&study, workers, &[], Duration::from_secs(10));
    let _ = finish(stranger, Duration::from_secs(40));
    let text = std::fs::read_to_string(study.path("oscillator.log")).unwrap();
    assert!(text.contains("completed=0"), "{text}");
    let rows = read_csv(&out);
    assert_eq!(rows.len(), 40);
    for r in &rows {
        let (x1, x2): (f64, f64) = (r["x1"].parse().unwrap(), r["x2"].parse().unwrap());
        assert_eq!(r["status"], "ok", "{r:?}");
        let f: f64 = r["f"].parse().unwrap();
        assert_eq!(f.to_bits(), (x1 * x2 + 0.1).to_bits(), "{r:?}");
    }
}
