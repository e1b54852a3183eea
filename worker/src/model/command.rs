//! The external-command driver: a model that is a program of the user's, in one of two
//! protocols (README, "Your own simulator").
//!
//! - *Persistent* (the default): the program is started once and kept; it reads one JSON
//!   request per line on stdin, `{"id": 7, "params": {"x1": 0.5, "x2": 3.0}}`, and writes one
//!   JSON response per line on stdout, `{"id": 7, "outputs": {"f": 1.25}}` or
//!   `{"id": 7, "error": "why"}`. An output is a number or `{"value": v, "uncertainty": u}`.
//! - *One-shot*: one process per evaluation, started in a scratch directory of its own, the
//!   request on stdin or in a file of that directory (Dakota-style, for codes that only read
//!   files), the response (the same object, `id` optional) on stdout or in a results file.
//!   The directory is removed after a success and kept after a failure.
//!
//! Every failure is one failed evaluation with its cause and the last lines of the
//! program's stderr, never a failed worker: a program that exits or crashes (restarted for
//! the next evaluation), hangs past the timeout (killed with its whole process group), prints
//! garbage or answers another request's id (killed: it is out of step), or returns a missing
//! or non-finite output. The program's stderr also goes to the worker's log, tagged with
//! the model's name, at level info.
//!
//! No orphans: a program is started through a guard (`worker guard`, [`guard`]), the leader of
//! a process group of its own, which kills the group as soon as the worker that started it is
//! gone, even after a SIGKILL of the worker, which can run no code of its own.

use super::{Failure, FailureKind, Model, Output, Spec};
use serde_json::{Map, Value};
use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

/// Lines of the program's stderr kept for the failure messages.
const STDERR_LINES: usize = 20;

/// Longest stderr line kept (longer ones are cut).
const STDERR_LINE: usize = 500;

/// Longest response accepted (a line in the persistent protocol, the whole stdout or results
/// file in one-shot).
pub const MAX_RESPONSE: usize = 1 << 20;

/// Time allowed for an evaluation when the caller gives none.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(600);

/// How the guard checks that the worker is still there.
const GUARD_POLL: Duration = Duration::from_millis(50);

/// Where a one-shot program reads its request.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Input {
    /// On stdin.
    Stdin,
    /// In a file of this name in its scratch directory.
    File(String),
}

/// Where a one-shot program writes its response.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Response {
    /// On stdout.
    Stdout,
    /// In a file of this name in its scratch directory.
    File(String),
}

/// How the program is run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Protocol {
    /// Started once, one request and one response per line.
    Persistent,
    /// One process per evaluation.
    OneShot {
        /// Where it reads the request.
        input: Input,
        /// Where it writes the response.
        response: Response,
    },
}

/// An external program as a model.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandOptions {
    /// The program and its arguments.
    pub argv: Vec<String>,
    /// The protocol it speaks.
    pub protocol: Protocol,
    /// The working directory of a persistent program, and where one-shot evaluations get
    /// their scratch directories.
    pub dir: PathBuf,
    /// The guard executable (this worker binary, whose `guard` command runs the program); no
    /// guard runs the program directly (a SIGKILLed worker then leaves it running).
    pub guard: Option<PathBuf>,
}

/// A running persistent program.
struct Running {
    child: Child,
    stdin: ChildStdin,
    lines: mpsc::Receiver<Result<String, String>>,
    stderr: Tail,
}

/// The last lines of a program's stderr, filled by a reader thread that also logs them.
#[derive(Clone, Default)]
struct Tail {
    lines: Arc<Mutex<VecDeque<String>>>,
    done: Arc<std::sync::atomic::AtomicBool>,
}

impl Tail {
    /// Reads `stderr` to its end on a thread of its own.
    fn follow(model: &str, stderr: impl Read + Send + 'static) -> Self {
        let tail = Self::default();
        let (t, model) = (tail.clone(), model.to_owned());
        let spawned = std::thread::Builder::new()
            .name(format!("{model}-stderr"))
            .spawn(move || {
                let mut r = BufReader::new(stderr);
                let mut buf = Vec::new();
                loop {
                    buf.clear();
                    match r.by_ref().take(64 * 1024).read_until(b'\n', &mut buf) {
                        Ok(0) | Err(_) => break,
                        Ok(_) => {}
                    }
                    let line = String::from_utf8_lossy(&buf);
                    let line = line.trim_end();
                    tracing::info!(model = %model, "{line}");
                    let mut kept: String = line.chars().take(STDERR_LINE).collect();
                    if kept.len() < line.len() {
                        kept.push('…');
                    }
                    if let Ok(mut l) = t.lines.lock() {
                        if l.len() == STDERR_LINES {
                            l.pop_front();
                        }
                        l.push_back(kept);
                    }
                }
                t.done.store(true, std::sync::atomic::Ordering::SeqCst);
            });
        if spawned.is_err() {
            tail.done.store(true, std::sync::atomic::Ordering::SeqCst);
        }
        tail
    }

    /// The lines so far of a stream that stays open (the program runs on): read once no line
    /// has come for 20 ms (what it wrote before its answer may still be in the pipe), or
    /// after `max`.
    fn settled(&self, max: Duration) -> Vec<String> {
        let count = || self.lines.lock().map(|l| l.len()).unwrap_or(0);
        let end = Instant::now() + max;
        let (mut seen, mut since) = (count(), Instant::now());
        while Instant::now() < end && !self.done.load(std::sync::atomic::Ordering::SeqCst) {
            std::thread::sleep(Duration::from_millis(2));
            let now = count();
            if now != seen {
                (seen, since) = (now, Instant::now());
            } else if since.elapsed() >= Duration::from_millis(20) {
                break;
            }
        }
        self.lines(Duration::ZERO)
    }

    /// The lines so far, after waiting up to `wait` for the stream's end (a program that
    /// just exited may still have lines in the pipe).
    fn lines(&self, wait: Duration) -> Vec<String> {
        let end = Instant::now() + wait;
        while !self.done.load(std::sync::atomic::Ordering::SeqCst) && Instant::now() < end {
            std::thread::sleep(Duration::from_millis(2));
        }
        self.lines
            .lock()
            .map(|l| l.iter().cloned().collect())
            .unwrap_or_default()
    }
}

/// An external program, driven by one of the two protocols.
pub struct CommandModel {
    spec: Spec,
    opts: CommandOptions,
    running: Option<Running>,
    next_id: u64,
}

impl CommandModel {
    /// A model of `spec` run as `opts` says; the program starts at the first evaluation.
    pub fn new(spec: Spec, opts: CommandOptions) -> Result<Self, String> {
        if opts.argv.is_empty() || opts.argv[0].is_empty() {
            return Err("the model's command is empty".into());
        }
        if let Protocol::OneShot { input, response } = &opts.protocol {
            for name in [input_file(input), response_file(response)]
                .into_iter()
                .flatten()
            {
                let plain = Path::new(name)
                    .file_name()
                    .is_some_and(|f| f == std::ffi::OsStr::new(name));
                if !plain || name.starts_with('.') {
                    return Err(format!(
                        "{name:?} must be a plain file name (it is made in each evaluation's \
                         scratch directory)"
                    ));
                }
            }
        }
        Ok(Self {
            spec,
            opts,
            running: None,
            next_id: 1,
        })
    }

    /// The command that starts the program (through the guard when there is one).
    fn command(&self) -> Command {
        let mut c = match &self.opts.guard {
            Some(g) => {
                let mut c = Command::new(g);
                c.arg("guard")
                    .arg("--parent")
                    .arg(std::process::id().to_string())
                    .arg("--")
                    .args(&self.opts.argv);
                c
            }
            None => {
                let mut c = Command::new(&self.opts.argv[0]);
                c.args(&self.opts.argv[1..]);
                c
            }
        };
        // A group of its own: a timeout kills the program with everything it started.
        std::os::unix::process::CommandExt::process_group(&mut c, 0);
        c
    }

    fn request(&self, id: u64, params: &[f64]) -> String {
        let mut p = Map::new();
        for (name, v) in self.spec.params.iter().zip(params) {
            p.insert(name.clone(), Value::from(*v));
        }
        let mut m = Map::new();
        m.insert("id".into(), Value::from(id));
        m.insert("params".into(), Value::Object(p));
        Value::Object(m).to_string()
    }

    fn start(&mut self) -> Result<&mut Running, Failure> {
        if self.running.is_none() {
            let mut child = self
                .command()
                .current_dir(&self.opts.dir)
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .map_err(|e| self.cannot_start(&e))?;
            let (Some(stdin), Some(stdout), Some(stderr)) =
                (child.stdin.take(), child.stdout.take(), child.stderr.take())
            else {
                kill_group(&mut child);
                return Err(Failure::new(FailureKind::Model, "no pipes to the program"));
            };
            let stderr = Tail::follow(&self.spec.name, stderr);
            let lines = follow_lines(stdout);
            tracing::info!(model = %self.spec.name, pid = child.id(), "model program started");
            self.running = Some(Running {
                child,
                stdin,
                lines,
                stderr,
            });
        }
        self.running
            .as_mut()
            .ok_or_else(|| Failure::new(FailureKind::Model, "the program did not start"))
    }

    fn cannot_start(&self, e: &std::io::Error) -> Failure {
        Failure::new(
            FailureKind::Model,
            format!(
                "cannot start the model's command {:?}: {e}",
                self.opts.argv[0]
            ),
        )
    }

    /// Stops the persistent program (if it still runs) and says what became of it.
    fn lost(&mut self, kind: FailureKind, what: &str) -> Failure {
        let Some(mut r) = self.running.take() else {
            return Failure::new(kind, what);
        };
        drop(r.stdin);
        let status = match r.child.try_wait() {
            Ok(Some(s)) => Some(s),
            _ => {
                kill_group(&mut r.child);
                None
            }
        };
        let mut cause = what.to_owned();
        match status {
            Some(s) => cause.push_str(&format!(" (the program {})", describe(s))),
            None => {
                cause.push_str(" (the program was killed; it restarts for the next evaluation)")
            }
        }
        Failure {
            kind,
            cause,
            stderr: r.stderr.lines(Duration::from_millis(200)),
        }
    }

    fn evaluate_persistent(
        &mut self,
        params: &[f64],
        timeout: Duration,
    ) -> Result<Vec<Output>, Failure> {
        let id = self.next_id;
        self.next_id += 1;
        let request = self.request(id, params);
        let r = self.start()?;
        if writeln!(r.stdin, "{request}")
            .and_then(|()| r.stdin.flush())
            .is_err()
        {
            return Err(self.lost(
                FailureKind::Model,
                "the program exited before reading the request",
            ));
        }
        let answer = r.lines.recv_timeout(timeout);
        let line = match answer {
            Ok(Ok(line)) => line,
            Ok(Err(why)) => return Err(self.lost(FailureKind::BadAnswer, &why)),
            Err(mpsc::RecvTimeoutError::Timeout) => {
                let what = format!("no answer within {} s", secs(timeout));
                return Err(self.lost(FailureKind::Timeout, &what));
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                // Give the exit a moment to be reaped, so that the message has its status.
                if let Some(r) = self.running.as_mut() {
                    let end = Instant::now() + Duration::from_millis(500);
                    while matches!(r.child.try_wait(), Ok(None)) && Instant::now() < end {
                        std::thread::sleep(Duration::from_millis(2));
                    }
                }
                return Err(self.lost(
                    FailureKind::Model,
                    "the program closed its stdout before answering",
                ));
            }
        };
        match parse_response(&self.spec, id, true, &line) {
            Ok(v) => Ok(v),
            Err((mut f, out_of_step)) => {
                if out_of_step {
                    return Err(self.lost(f.kind, &f.cause));
                }
                if let Some(r) = &self.running {
                    f.stderr = r.stderr.settled(Duration::from_millis(200));
                }
                Err(f)
            }
        }
    }

    fn evaluate_once(
        &mut self,
        params: &[f64],
        timeout: Duration,
        input: &Input,
        response: &Response,
    ) -> Result<Vec<Output>, Failure> {
        let id = self.next_id;
        self.next_id += 1;
        let dir = self
            .opts
            .dir
            .join(format!("eval-{}-{id}", std::process::id()));
        let io_err = |what: &str, e: std::io::Error| {
            Failure::new(FailureKind::Model, format!("{what} {}: {e}", dir.display()))
        };
        std::fs::create_dir_all(&dir).map_err(|e| io_err("cannot make", e))?;
        let request = self.request(id, params);
        if let Input::File(name) = input {
            std::fs::write(dir.join(name), format!("{request}\n"))
                .map_err(|e| io_err("cannot write the request into", e))?;
        }
        let mut c = self.command();
        c.current_dir(&dir)
            .stdin(match input {
                Input::Stdin => Stdio::piped(),
                Input::File(_) => Stdio::null(),
            })
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut child = c.spawn().map_err(|e| self.cannot_start(&e))?;
        let stderr = match child.stderr.take() {
            Some(e) => Tail::follow(&self.spec.name, e),
            None => Tail::default(),
        };
        let stdout = child.stdout.take().map(|out| {
            std::thread::spawn(move || {
                let mut buf = Vec::new();
                let n = out.take(MAX_RESPONSE as u64 + 1).read_to_end(&mut buf);
                n.map(|_| buf)
            })
        });
        if let Some(mut w) = child.stdin.take() {
            // A program that does not read its stdin is not wrong: ignore a broken pipe.
            let _ = writeln!(w, "{request}");
        }
        let kept = |f: Failure| Failure {
            cause: format!(
                "{} (its scratch directory is kept: {})",
                f.cause,
                dir.display()
            ),
            ..f
        };
        let status = match wait_with_timeout(&mut child, timeout) {
            Some(s) => s,
            None => {
                kill_group(&mut child);
                return Err(kept(Failure {
                    kind: FailureKind::Timeout,
                    cause: format!(
                        "no answer within {} s (the program was killed)",
                        secs(timeout)
                    ),
                    stderr: stderr.lines(Duration::from_millis(200)),
                }));
            }
        };
        let out = stdout.and_then(|h| h.join().ok()).and_then(Result::ok);
        let tail = stderr.lines(Duration::from_millis(200));
        if !status.success() {
            return Err(kept(Failure {
                kind: FailureKind::Model,
                cause: format!("the program {}", describe(status)),
                stderr: tail,
            }));
        }
        let text = match response {
            Response::Stdout => out.unwrap_or_default(),
            Response::File(name) => match std::fs::read(dir.join(name)) {
                Ok(b) => b,
                Err(e) => {
                    return Err(kept(Failure {
                        kind: FailureKind::BadAnswer,
                        cause: format!("the program wrote no results file {name}: {e}"),
                        stderr: tail,
                    }))
                }
            },
        };
        if text.len() > MAX_RESPONSE {
            return Err(kept(Failure {
                kind: FailureKind::BadAnswer,
                cause: format!("a response over {MAX_RESPONSE} bytes"),
                stderr: tail,
            }));
        }
        let text = String::from_utf8_lossy(&text);
        match parse_response(&self.spec, id, false, text.trim()) {
            Ok(v) => {
                // Only a success removes the directory; a failure to do so loses nothing.
                let _ = std::fs::remove_dir_all(&dir);
                Ok(v)
            }
            Err((f, _)) => Err(kept(Failure { stderr: tail, ..f })),
        }
    }
}

impl Drop for CommandModel {
    fn drop(&mut self) {
        if let Some(mut r) = self.running.take() {
            // Closing stdin is the program's cue to exit; it gets a moment, then the group
            // is killed.
            drop(r.stdin);
            let end = Instant::now() + Duration::from_millis(500);
            while matches!(r.child.try_wait(), Ok(None)) && Instant::now() < end {
                std::thread::sleep(Duration::from_millis(5));
            }
            kill_group(&mut r.child);
        }
    }
}

impl Model for CommandModel {
    fn spec(&self) -> &Spec {
        &self.spec
    }

    fn evaluate(
        &mut self,
        params: &[f64],
        timeout: Option<Duration>,
    ) -> Result<Vec<Output>, Failure> {
        let timeout = timeout.unwrap_or(DEFAULT_TIMEOUT);
        match self.opts.protocol.clone() {
            Protocol::Persistent => self.evaluate_persistent(params, timeout),
            Protocol::OneShot { input, response } => {
                self.evaluate_once(params, timeout, &input, &response)
            }
        }
    }
}

fn input_file(i: &Input) -> Option<&str> {
    match i {
        Input::File(f) => Some(f),
        Input::Stdin => None,
    }
}

fn response_file(r: &Response) -> Option<&str> {
    match r {
        Response::File(f) => Some(f),
        Response::Stdout => None,
    }
}

fn secs(d: Duration) -> String {
    format!("{}", d.as_secs_f64())
}

/// "exited with status 3", "was killed by signal 9".
fn describe(s: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (s.code(), s.signal()) {
        (Some(c), _) => format!("exited with status {c}"),
        (None, Some(sig)) => format!("was killed by signal {sig}"),
        _ => format!("ended: {s}"),
    }
}

/// Kills the process group led by `child` (the guard or the program, and everything it
/// started), then reaps `child`.
fn kill_group(child: &mut Child) {
    // `kill` with a negative id signals the group; std has no safe call for it.
    let _ = Command::new("kill")
        .args(["-KILL", "--", &format!("-{}", child.id())])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
    let _ = child.kill();
    let _ = child.wait();
}

/// Waits for `child` up to `timeout`; `None` if it still runs.
fn wait_with_timeout(child: &mut Child, timeout: Duration) -> Option<ExitStatus> {
    let end = Instant::now() + timeout;
    let mut nap = Duration::from_micros(100);
    loop {
        if let Ok(Some(s)) = child.try_wait() {
            return Some(s);
        }
        let now = Instant::now();
        if now >= end {
            return None;
        }
        std::thread::sleep(nap.min(end - now));
        nap = (nap * 2).min(Duration::from_millis(5));
    }
}

/// Reads `stdout` line by line on a thread of its own; the channel closes at its end. A
/// line over [`MAX_RESPONSE`] is sent as an error and ends the reading.
fn follow_lines(stdout: impl Read + Send + 'static) -> mpsc::Receiver<Result<String, String>> {
    let (tx, rx) = mpsc::channel();
    let _ = std::thread::Builder::new()
        .name("model-stdout".into())
        .spawn(move || {
            let mut r = BufReader::new(stdout);
            let mut buf = Vec::new();
            loop {
                buf.clear();
                match r
                    .by_ref()
                    .take(MAX_RESPONSE as u64 + 1)
                    .read_until(b'\n', &mut buf)
                {
                    Ok(0) | Err(_) => break,
                    Ok(_) => {}
                }
                if buf.len() > MAX_RESPONSE {
                    let _ = tx.send(Err(format!("a response line over {MAX_RESPONSE} bytes")));
                    break;
                }
                let line = String::from_utf8_lossy(&buf).trim().to_owned();
                // Blank lines are not answers.
                if !line.is_empty() && tx.send(Ok(line)).is_err() {
                    break;
                }
            }
        });
    rx
}

/// The outputs in a response, or why it is not one and whether the program is out of step
/// (garbage, a wrong id: its next answer cannot be trusted to be the next request's).
fn parse_response(
    spec: &Spec,
    id: u64,
    id_required: bool,
    text: &str,
) -> Result<Vec<Output>, (Failure, bool)> {
    let bad =
        |why: String, out_of_step: bool| (Failure::new(FailureKind::BadAnswer, why), out_of_step);
    let shown: String = text.chars().take(200).collect();
    let v: Value = match serde_json::from_str(text) {
        Ok(v) => v,
        // Python's json writes NaN and Infinity, which are not JSON.
        Err(_) if ["NaN", "Infinity"].iter().any(|t| text.contains(t)) => {
            return Err(bad(
                format!("a non-finite output (NaN or Infinity, which JSON cannot carry): {shown}"),
                false,
            ))
        }
        Err(e) => return Err(bad(format!("not a JSON response ({e}): {shown}"), true)),
    };
    let Some(obj) = v.as_object() else {
        return Err(bad(
            format!("the response is not a JSON object: {shown}"),
            true,
        ));
    };
    match obj.get("id") {
        Some(got) if got.as_u64() != Some(id) => {
            return Err(bad(format!("answered id {got} to request {id}"), true))
        }
        None if id_required => {
            return Err(bad(
                format!("the response to request {id} has no id: {shown}"),
                true,
            ))
        }
        _ => {}
    }
    if let Some(e) = obj.get("error") {
        let msg = e.as_str().map_or_else(|| e.to_string(), str::to_owned);
        return Err((
            Failure::new(
                FailureKind::Model,
                format!("the program reported an error: {msg}"),
            ),
            false,
        ));
    }
    let Some(outputs) = obj.get("outputs").and_then(Value::as_object) else {
        return Err(bad(
            format!("the response has neither \"outputs\" (an object) nor \"error\": {shown}"),
            false,
        ));
    };
    let mut out = Vec::with_capacity(spec.outputs.len());
    for name in &spec.outputs {
        let o = match outputs.get(name) {
            None => return Err(bad(format!("output {name} is missing: {shown}"), false)),
            Some(Value::Number(n)) => Output::exact(n.as_f64().unwrap_or(f64::NAN)),
            Some(Value::Object(o)) => {
                let num = |k: &str| o.get(k).and_then(Value::as_f64);
                let Some(value) = num("value") else {
                    return Err(bad(
                        format!("output {name} has no numeric \"value\": {shown}"),
                        false,
                    ));
                };
                let uncertainty = match o.get("uncertainty") {
                    None | Some(Value::Null) => None,
                    Some(u) => match u.as_f64() {
                        Some(u) => Some(u),
                        None => {
                            return Err(bad(
                                format!("output {name} has a non-numeric \"uncertainty\": {shown}"),
                                false,
                            ))
                        }
                    },
                };
                Output { value, uncertainty }
            }
            Some(other) => {
                return Err(bad(
                    format!("output {name} = {other} is not a number"),
                    false,
                ))
            }
        };
        out.push(o);
    }
    Ok(out)
}

/// The `worker guard` command: runs `argv` as a child of this process, in this process's
/// group, and exits with its status; kills the whole group as soon as this process's parent
/// is no longer `parent` (the worker died, however). Returns the exit code.
pub fn guard(parent: u32, argv: &[std::ffi::OsString]) -> i32 {
    use std::os::unix::process::ExitStatusExt;
    let Some((program, args)) = argv.split_first() else {
        eprintln!("guard: no command");
        return 2;
    };
    if std::os::unix::process::parent_id() != parent {
        return 137;
    }
    let mut child = match Command::new(program).args(args).spawn() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("cannot start {}: {e}", program.to_string_lossy());
            return 127;
        }
    };
    // The program's exit wakes us at once (a waiting thread); the parent is looked at
    // between waits.
    let (tx, rx) = mpsc::channel();
    let waiter = std::thread::spawn(move || {
        let _ = tx.send(child.wait());
    });
    loop {
        match rx.recv_timeout(GUARD_POLL) {
            Ok(Ok(s)) => {
                let _ = waiter.join();
                if let Some(sig) = s.signal() {
                    eprintln!("the model program was killed by signal {sig}");
                    return 128 + sig;
                }
                return s.code().unwrap_or(1);
            }
            Ok(Err(_)) | Err(mpsc::RecvTimeoutError::Disconnected) => return 1,
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
        if std::os::unix::process::parent_id() != parent {
            // Our group: us and everything the program started.
            let _ = Command::new("kill")
                .args(["-KILL", "--", &format!("-{}", std::process::id())])
                .status();
            return 137;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> Spec {
        Spec::new("m", &["x"], &["f", "g"]).unwrap()
    }

    #[test]
    fn responses_are_parsed_strictly() {
        let s = spec();
        let ok = parse_response(
            &s,
            3,
            true,
            r#"{"id":3,"outputs":{"f":1.5,"g":{"value":2,"uncertainty":0.1}}}"#,
        )
        .unwrap();
        assert_eq!(
            ok,
            vec![
                Output::exact(1.5),
                Output {
                    value: 2.0,
                    uncertainty: Some(0.1)
                }
            ]
        );
        // The digits survive exactly (serde_json's float_roundtrip).
        let x = 0.1f64 + 0.2;
        let line = format!(r#"{{"id":1,"outputs":{{"f":{x:?},"g":1e-300}}}}"#);
        assert_eq!(
            parse_response(&s, 1, true, &line).unwrap()[0]
                .value
                .to_bits(),
            x.to_bits()
        );
        for (text, want, out_of_step) in [
            ("garbage", "not a JSON response", true),
            ("[1,2]", "not a JSON object", true),
            (
                r#"{"id":4,"outputs":{"f":1,"g":2}}"#,
                "answered id 4 to request 3",
                true,
            ),
            (r#"{"outputs":{"f":1,"g":2}}"#, "has no id", true),
            (
                r#"{"id":3,"error":"diverged"}"#,
                "reported an error: diverged",
                false,
            ),
            (
                r#"{"id":3,"outputs":{"f":1}}"#,
                "output g is missing",
                false,
            ),
            (
                r#"{"id":3,"outputs":{"f":NaN,"g":1}}"#,
                "non-finite output",
                false,
            ),
            (
                r#"{"id":3,"outputs":{"f":"1","g":1}}"#,
                "is not a number",
                false,
            ),
            (
                r#"{"id":3,"outputs":{"f":{"v":1},"g":1}}"#,
                "no numeric \"value\"",
                false,
            ),
            (r#"{"id":3}"#, "neither", false),
        ] {
            let (f, step) = parse_response(&s, 3, true, text).unwrap_err();
            assert!(f.cause.contains(want), "{text}: {}", f.cause);
            assert_eq!(step, out_of_step, "{text}");
        }
        // One-shot responses need no id.
        assert!(parse_response(&s, 3, false, r#"{"outputs":{"f":1,"g":2}}"#).is_ok());
    }

    #[test]
    fn one_shot_file_names_must_be_plain() {
        for bad in ["../x", "a/b", ".hidden", ""] {
            let opts = CommandOptions {
                argv: vec!["true".into()],
                protocol: Protocol::OneShot {
                    input: Input::File(bad.into()),
                    response: Response::Stdout,
                },
                dir: std::env::temp_dir(),
                guard: None,
            };
            assert!(CommandModel::new(spec(), opts).is_err(), "{bad:?}");
        }
    }
}
