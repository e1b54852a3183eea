//! The distributed evaluator end to end: a real coordinator and real worker processes over
//! iceoryx2, with workers and coordinators killed mid-grid and garbage on the channels.

mod common;

use common::{check_exactly_once_and_identical, grid_cmd, LLE_ARGS};
use std::collections::HashSet;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use stickslip_tests::{
    alive, bin, children_of, finish, kill_children_at_progress, read_csv, signal, wait_until, Study,
};

#[test]
fn three_workers_evaluate_a_200_point_grid_exactly_once() {
    let study = Study::new("g");
    let child = grid_cmd(&study, "g.csv", 200, 3, &LLE_ARGS)
        .spawn()
        .unwrap();
    let (status, err) = finish(child, Duration::from_secs(240));
    assert!(status.success(), "{err}");
    check_exactly_once_and_identical(&read_csv(&study.path("g.csv")), 200);
    assert!(
        study.shm_leftovers().is_empty(),
        "{:?}",
        study.shm_leftovers()
    );
}

/// Five workers are SIGKILLed while the grid runs. The kills are paced by progress (one
/// each time another 25 rows reach the output, the last with 80 points still to go), not by
/// the clock: a fast machine or a slow one sees the same number of kills, so the test cannot
/// pass by finishing early or fail by being quick.
#[test]
fn grid_survives_workers_killed_mid_grid() {
    const KILL_AT: [usize; 5] = [20, 45, 70, 95, 120];
    let study = Study::new("k");
    let out = study.path("k.csv");
    let child = grid_cmd(&study, "k.csv", 200, 3, &LLE_ARGS)
        .spawn()
        .unwrap();
    let mut child = child;
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let kills = kill_children_at_progress(
        &mut child,
        &KILL_AT,
        Duration::from_secs(300),
        // Header line plus one line per result.
        || std::fs::read_to_string(&out).map_or(0, |t| t.lines().count().saturating_sub(1)),
        |kids| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            kids[(seed >> 33) as usize % kids.len()]
        },
    );
    let (status, err) = finish(child, Duration::from_secs(10));
    assert!(status.success(), "{err}");
    assert_eq!(
        kills,
        KILL_AT.len(),
        "the grid finished after {kills} kills: the output was not written incrementally"
    );
    check_exactly_once_and_identical(&read_csv(&out), 200);
    assert!(
        study.shm_leftovers().is_empty(),
        "{:?}",
        study.shm_leftovers()
    );
}

#[test]
fn killed_coordinator_takes_its_workers_and_a_rerun_finishes() {
    let study = Study::new("c");
    let out = study.path("c.csv");
    let child = grid_cmd(&study, "c.csv", 200, 3, &LLE_ARGS)
        .spawn()
        .unwrap();
    let coord = child.id();
    assert!(wait_until(Duration::from_secs(120), || {
        std::fs::read_to_string(&out).map_or(0, |t| t.lines().count()) > 30
    }));
    let workers = children_of(coord);
    assert_eq!(workers.len(), 3, "{workers:?}");
    signal(coord, "KILL");
    let (_, _) = finish(child, Duration::from_secs(5));
    let killed_at = Instant::now();
    assert!(
        wait_until(Duration::from_secs(2), || workers
            .iter()
            .all(|&w| !alive(w))),
        "workers still running 2 s after the coordinator died: {:?}",
        workers.iter().filter(|&&w| alive(w)).collect::<Vec<_>>()
    );
    eprintln!(
        "workers gone {:?} after the coordinator",
        killed_at.elapsed()
    );
    let first: HashSet<String> = read_csv(&out)
        .into_iter()
        .map(|r| r["id"].clone())
        .collect();

    let rerun = grid_cmd(&study, "c.csv", 200, 3, &LLE_ARGS)
        .spawn()
        .unwrap();
    let (status, err) = finish(rerun, Duration::from_secs(240));
    assert!(status.success(), "{err}");
    assert!(
        err.contains(&format!("{} already done", first.len())),
        "rerun did not skip the {} finished points: {err}",
        first.len()
    );
    check_exactly_once_and_identical(&read_csv(&out), 200);
    assert!(
        study.shm_leftovers().is_empty(),
        "{:?}",
        study.shm_leftovers()
    );
}

#[test]
fn two_grids_in_separate_namespaces_do_not_interfere() {
    let a = Study::new("a");
    let b = Study::new("b");
    let ca = grid_cmd(&a, "a.csv", 60, 2, &LLE_ARGS).spawn().unwrap();
    let cb = grid_cmd(&b, "b.csv", 60, 2, &LLE_ARGS).spawn().unwrap();
    let (sa, ea) = finish(ca, Duration::from_secs(240));
    let (sb, eb) = finish(cb, Duration::from_secs(240));
    assert!(sa.success(), "{ea}");
    assert!(sb.success(), "{eb}");
    let ra = read_csv(&a.path("a.csv"));
    let rb = read_csv(&b.path("b.csv"));
    check_exactly_once_and_identical(&ra, 60);
    check_exactly_once_and_identical(&rb, 60);
}

#[test]
fn garbage_on_the_channels_is_rejected_and_the_grid_goes_on() {
    let study = Study::new("x");
    let out = study.path("x.csv");
    let child = grid_cmd(&study, "x.csv", 60, 2, &LLE_ARGS)
        .env("RUST_LOG", "error")
        .spawn()
        .unwrap();
    assert!(wait_until(Duration::from_secs(60), || {
        std::fs::read_to_string(&out).map_or(0, |t| t.lines().count()) > 2
    }));
    {
        let ns = protocol::transport::Namespace::new(&study.id, &study.root()).unwrap();
        let mut inj = protocol::transport::Injector::open(&ns).unwrap();
        let good = protocol::codec::encode(&protocol::messages::Message::Shutdown).unwrap();
        let mut wrong_version = good.clone();
        wrong_version[4] = 99;
        let frames: Vec<Vec<u8>> = vec![
            vec![0xde, 0xad, 0xbe, 0xef, 0x01, 0x02, 0x03],
            good[..3].to_vec(),
            wrong_version,
            b"SSLP\x01\x00\xff\xff\xff".to_vec(),
        ];
        for f in &frames {
            inj.to_coordinator(f).unwrap();
            inj.to_worker(0, f).unwrap();
            inj.to_worker(1, f).unwrap();
        }
        std::thread::sleep(Duration::from_millis(300));
    }
    let (status, err) = finish(child, Duration::from_secs(240));
    assert!(status.success(), "{err}");
    assert!(
        err.contains("rejected frame on the results channel"),
        "{err}"
    );
    assert!(err.contains("rejected frame: bad magic"), "{err}");
    assert!(err.contains("protocol version 99"), "{err}");
    check_exactly_once_and_identical(&read_csv(&out), 60);
}

#[test]
fn separately_started_workers_serve_and_leave_on_shutdown() {
    let study = Study::new("e");
    let root = study.root().display().to_string();
    let coord = grid_cmd(&study, "e.csv", 30, 0, &LLE_ARGS).spawn().unwrap();
    let workers: Vec<Child> = (0..2)
        .map(|i| {
            Command::new(bin("worker"))
                .args(["serve", "--study", &study.id, "--root", &root, "--index"])
                .arg(i.to_string())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    let (status, err) = finish(coord, Duration::from_secs(240));
    assert!(status.success(), "{err}");
    for w in workers {
        let (s, _) = finish(w, Duration::from_secs(5));
        assert!(s.success(), "worker exit status {s}");
    }
    check_exactly_once_and_identical(&read_csv(&study.path("e.csv")), 30);
    // A `--workers 0` run leaves nothing behind (issue 14, item 4).
    assert!(
        study.shm_leftovers().is_empty(),
        "{:?}",
        study.shm_leftovers()
    );
}

#[test]
fn worker_exits_cleanly_on_sigterm() {
    let study = Study::new("s");
    let w = Command::new(bin("worker"))
        .args(["serve", "--study", &study.id, "--index", "0", "--root"])
        .arg(study.root())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    assert!(
        wait_until(Duration::from_secs(10), || !study
            .shm_leftovers()
            .is_empty()),
        "the worker never opened its ports"
    );
    std::thread::sleep(Duration::from_millis(400));
    signal(w.id(), "TERM");
    let (status, _) = finish(w, Duration::from_secs(5));
    assert!(status.success(), "exit status {status}");
    // The namespace's last process leaves nothing behind (issue 14, item 4).
    assert!(
        study.shm_leftovers().is_empty(),
        "{:?}",
        study.shm_leftovers()
    );
}

#[test]
fn a_task_that_keeps_timing_out_is_recorded_as_failed() {
    let study = Study::new("t");
    // One point whose evaluation takes far longer than the timeout.
    let child = grid_cmd(
        &study,
        "t.csv",
        1,
        1,
        &[
            "--fixed-time",
            "--t-average",
            "90000",
            "--blocks",
            "2",
            "--task-timeout",
            "0.5",
            "--max-attempts",
            "2",
        ],
    )
    .spawn()
    .unwrap();
    let (status, err) = finish(child, Duration::from_secs(60));
    // Every point of the grid failed: the grid says so with a non-zero exit (issue 14),
    // the failed row kept with its reason.
    assert!(!status.success(), "{err}");
    assert!(
        err.contains("every one of the 1 points evaluated failed"),
        "{err}"
    );
    let rows = read_csv(&study.path("t.csv"));
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0]["status"], "failed");
    assert!(rows[0]["error"].contains("2 timeouts"), "{:?}", rows[0]);
    assert!(
        study.shm_leftovers().is_empty(),
        "{:?}",
        study.shm_leftovers()
    );
}
