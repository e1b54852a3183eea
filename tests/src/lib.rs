//! Helpers for the integration tests: locating and running the workspace's binaries,
//! isolated study namespaces, and process inspection for fault injection.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// Path of a binary of this workspace, built by the same `cargo test` run.
///
/// Cargo builds a package's binaries only for that package's own integration tests, so every
/// package whose binaries these tests run (`worker`, `coordinator`, the model examples) has
/// integration tests of its own; the binaries land in the profile directory, one level above
/// this test executable's `deps/`.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let profile_dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("target/<profile>/deps layout");
    let path = profile_dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(
        path.exists(),
        "{} not found: run the tests with `cargo test --workspace`, which builds it",
        path.display()
    );
    path
}

/// How the tests run a binary in the background: no input, no standard output, and the
/// standard error (its log) piped for [`finish`] to return.
pub trait Background {
    /// Sets those three streams.
    fn background(&mut self) -> &mut Self;
}

impl Background for Command {
    fn background(&mut self) -> &mut Self {
        use std::process::Stdio;
        self.stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
    }
}

/// A `coordinator` command in `study` (its namespace and worker binary) with two spawned
/// workers, quiet, in the background.
pub fn coordinator(study: &Study, args: &[&str]) -> Command {
    let mut c = Command::new(bin("coordinator"));
    c.args(args)
        .args(study.coordinator_args())
        .args(["--quiet", "--workers", "2"])
        .background();
    c
}

/// Runs a binary with arguments and returns its output.
pub fn run(name: &str, args: &[&str]) -> Output {
    Command::new(bin(name))
        .args(args)
        .output()
        .expect("spawning the binary")
}

/// A study id unique to this test process and call, plus its own namespace root; removes
/// the namespace's files when dropped.
pub struct Study {
    /// Study id.
    pub id: String,
    /// Temporary directory: namespace root and outputs.
    pub dir: tempfile::TempDir,
}

impl Study {
    /// A fresh study named after `tag`.
    pub fn new(tag: &str) -> Self {
        static COUNTER: AtomicU32 = AtomicU32::new(0);
        let id = format!(
            "t{}{}{}",
            tag,
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::SeqCst)
        );
        Self {
            id,
            dir: tempfile::tempdir().expect("temp dir"),
        }
    }

    /// Base directory of the namespace roots.
    pub fn root(&self) -> PathBuf {
        self.dir.path().join("iox2")
    }

    /// A path inside the study's directory.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// Arguments that put a coordinator into this study.
    pub fn coordinator_args(&self) -> Vec<String> {
        vec![
            "--study".into(),
            self.id.clone(),
            "--root".into(),
            self.root().display().to_string(),
            "--worker-bin".into(),
            bin("worker").display().to_string(),
        ]
    }

    /// Shared-memory files of this study left in `/dev/shm`.
    pub fn shm_leftovers(&self) -> Vec<String> {
        let prefix = format!("ss_{}_", self.id);
        std::fs::read_dir("/dev/shm")
            .map(|d| {
                d.flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| n.starts_with(&prefix))
                    .collect()
            })
            .unwrap_or_default()
    }
}

impl Drop for Study {
    fn drop(&mut self) {
        let prefix = format!("ss_{}_", self.id);
        if let Ok(d) = std::fs::read_dir("/dev/shm") {
            for e in d.flatten() {
                if e.file_name().to_string_lossy().starts_with(&prefix) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }
}

/// Direct children of process `pid` that are still running.
pub fn children_of(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in dir.flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        if let Some((ppid, state)) = stat(p) {
            if ppid == pid && state != 'Z' {
                out.push(p);
            }
        }
    }
    out
}

/// `(parent pid, state)` of a process from `/proc/<pid>/stat`.
fn stat(pid: u32) -> Option<(u32, char)> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name is parenthesised and may contain spaces: parse after the last ')'.
    let rest = &s[s.rfind(')')? + 2..];
    let mut it = rest.split_whitespace();
    let state = it.next()?.chars().next()?;
    let ppid = it.next()?.parse().ok()?;
    Some((ppid, state))
}

/// Whether `pid` is running (zombies count as gone).
pub fn alive(pid: u32) -> bool {
    stat(pid).is_some_and(|(_, s)| s != 'Z')
}

/// Sends a signal (`"KILL"`, `"TERM"`, …) to a process.
pub fn signal(pid: u32, sig: &str) {
    let _ = Command::new("kill")
        .args([format!("-{sig}"), pid.to_string()])
        .status();
}

/// Fault injection paced by progress, not by the clock: while `parent` runs, SIGKILLs one of
/// its children (chosen by `pick`) each time `progress()` reaches the next threshold of
/// `kill_at`, so that a fast machine and a slow one see the same kills. Returns the number of
/// kills once `parent` has exited; panics if it runs longer than `limit`.
pub fn kill_children_at_progress(
    parent: &mut Child,
    kill_at: &[usize],
    limit: Duration,
    mut progress: impl FnMut() -> usize,
    mut pick: impl FnMut(&[u32]) -> u32,
) -> usize {
    let (start, mut kills) = (Instant::now(), 0);
    while parent.try_wait().unwrap().is_none() {
        std::thread::sleep(Duration::from_millis(20));
        assert!(start.elapsed() < limit, "did not finish within {limit:?}");
        let Some(&at) = kill_at.get(kills) else {
            continue;
        };
        let kids = children_of(parent.id());
        if progress() >= at && !kids.is_empty() {
            signal(pick(&kids), "KILL");
            kills += 1;
        }
    }
    kills
}

/// Waits for a child with a hard limit, killing it if it overruns; its exit status and
/// stderr (when piped).
pub fn finish(mut child: Child, limit: Duration) -> (std::process::ExitStatus, String) {
    let end = Instant::now() + limit;
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            if let Some(mut e) = child.stderr.take() {
                use std::io::Read;
                let _ = e.read_to_string(&mut err);
            }
            return (status, err);
        }
        if Instant::now() > end {
            let _ = child.kill();
            let _ = child.wait();
            panic!("process exceeded {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits until `cond` holds or `timeout` passes; returns whether it held.
pub fn wait_until(timeout: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    cond()
}

/// One row of a grid output, keyed by column name.
pub type Row = HashMap<String, String>;

/// Reads a grid output CSV.
pub fn read_csv(path: &Path) -> Vec<Row> {
    let text = std::fs::read_to_string(path).expect("reading the grid output");
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_owned)
        .collect();
    lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(str::to_owned))
                .collect()
        })
        .collect()
}
