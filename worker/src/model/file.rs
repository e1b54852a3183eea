//! A model described in a file: the `[model]` table of a problem file (README, "Your own
//! simulator"), with the parameter names from its `[vary]` and `[fixed]` tables, read the same
//! way by the coordinator and by `worker serve --model FILE`, so that both compute the same
//! identity ([`ModelFile::id`]).
//!
//! ```toml
//! [model]
//! command = ["python3", "branin.py"]   # run in the directory of this file
//! outputs = ["f"]
//! protocol = "persistent"              # default; or "one-shot"
//! # input_file = "params.json"         # one-shot: the request in this file, not on stdin
//! # results_file = "results.json"      # one-shot: the response in this file, not on stdout
//! # params = ["x1", "x2"]              # the order of the vector [default: the names of
//! #                                    # [vary] and [fixed], sorted]
//! # name = "branin"                    # [default: the file's stem]
//! # version = "2"                      # the identity then uses it instead of the content
//! #                                    # of the files the command names
//! # scratch = "runs"                   # one-shot: where the evaluations' directories go
//! #                                    # [default: the system's temporary directory]
//! [vary]
//! x1 = [-5.0, 10.0]
//! x2 = [0.0, 15.0]
//! ```

use super::command::{CommandModel, CommandOptions, Input, Protocol, Response};
use super::Spec;
use protocol::fnv;
use protocol::messages::ModelId;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A model file that cannot be used.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {detail}")]
pub struct ModelFileError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong.
    pub detail: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    command: Option<Vec<String>>,
    worker: Option<String>,
    outputs: Option<Vec<String>>,
    protocol: Option<String>,
    input_file: Option<String>,
    results_file: Option<String>,
    params: Option<Vec<String>>,
    name: Option<String>,
    version: Option<String>,
    scratch: Option<String>,
}

/// The tables of a problem file this module reads; the others are the coordinator's.
#[derive(Debug, Deserialize)]
struct RawFile {
    model: Option<RawModel>,
    vary: Option<BTreeMap<String, toml::Value>>,
    fixed: Option<BTreeMap<String, toml::Value>>,
}

/// How a model of a file is evaluated.
#[derive(Debug, Clone, PartialEq)]
pub enum Runs {
    /// By a program the worker drives (without a guard: the worker adds its own).
    Command(CommandOptions),
    /// In-process, by a worker binary of the user's own (a Rust model built with
    /// [`super::serve_model`]): that binary is the worker.
    Worker(PathBuf),
}

/// A model of a file: its declaration, how to run it, and its identity.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelFile {
    /// Names of parameters and outputs.
    pub spec: Spec,
    /// How it is evaluated.
    pub runs: Runs,
    /// The identity tasks carry: name and fingerprint.
    pub id: ModelId,
    /// The box of the file's `[vary]`: (name, lower, upper), sorted by name.
    pub vary: Vec<(String, f64, f64)>,
    /// The values of its `[fixed]`, sorted by name.
    pub fixed: Vec<(String, f64)>,
}

impl ModelFile {
    /// Reads the `[model]` table of `path`; `Ok(None)` if the file has none (an oscillator
    /// problem).
    pub fn read(path: &Path) -> Result<Option<Self>, ModelFileError> {
        let err = |detail: String| ModelFileError {
            path: path.to_path_buf(),
            detail,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let raw: RawFile = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
        let Some(m) = raw.model.as_ref() else {
            return Ok(None);
        };
        let number = |table: &str, k: &str, v: &toml::Value| -> Result<f64, ModelFileError> {
            match v {
                toml::Value::Float(f) => Ok(*f),
                toml::Value::Integer(i) => Ok(*i as f64),
                other => Err(err(format!("[{table}] {k} = {other}: not a number"))),
            }
        };
        let mut vary = Vec::new();
        for (k, v) in raw.vary.iter().flatten() {
            let pair = match v.as_array().map(Vec::as_slice) {
                Some([a, b]) => (number("vary", k, a)?, number("vary", k, b)?),
                _ => return Err(err(format!("[vary] {k} = {v}: expected [lower, upper]"))),
            };
            if !(pair.0.is_finite() && pair.1.is_finite() && pair.0 < pair.1) {
                return Err(err(format!(
                    "[vary] {k} = [{}, {}]: the bounds must be finite with lower < upper",
                    pair.0, pair.1
                )));
            }
            vary.push((k.clone(), pair.0, pair.1));
        }
        let mut fixed = Vec::new();
        for (k, v) in raw.fixed.iter().flatten() {
            let x = number("fixed", k, v)?;
            if !x.is_finite() {
                return Err(err(format!("[fixed] {k} = {x} is not finite")));
            }
            if vary.iter().any(|(n, ..)| n == k) {
                return Err(err(format!("{k} is both in [vary] and in [fixed]")));
            }
            fixed.push((k.clone(), x));
        }
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let dir = std::fs::canonicalize(dir).map_err(|e| err(format!("{}: {e}", dir.display())))?;
        let spec = match (&m.command, &m.worker) {
            (Some(_), Some(_)) | (None, None) => {
                return Err(err(
                    "[model]: give either command (a program the worker runs) or worker (a \
                     worker binary of your own, built with worker::model::serve_model)"
                        .into(),
                ))
            }
            (Some(_), None) => command_spec(m, &raw, path).map_err(err)?,
            (None, Some(bin)) => {
                for (given, key) in [
                    (m.params.is_some(), "params"),
                    (m.outputs.is_some(), "outputs"),
                    (m.protocol.is_some(), "protocol"),
                    (m.input_file.is_some(), "input_file"),
                    (m.results_file.is_some(), "results_file"),
                    (m.scratch.is_some(), "scratch"),
                ] {
                    if given {
                        return Err(err(format!(
                            "[model] {key} is for a command; a worker binary declares its own \
                             parameters and outputs (`{bin} describe`)"
                        )));
                    }
                }
                let described = describe(&dir.join(bin)).map_err(err)?;
                match &m.name {
                    Some(n) => Spec::new(n, &refs(&described.params), &refs(&described.outputs))
                        .map_err(|e| err(format!("[model]: {e}")))?,
                    None => described,
                }
            }
        };
        let given: Vec<&str> = vary
            .iter()
            .map(|v| v.0.as_str())
            .chain(fixed.iter().map(|f| f.0.as_str()))
            .collect();
        if let Some(p) = spec.params.iter().find(|p| !given.contains(&p.as_str())) {
            return Err(err(format!(
                "parameter {p} of the model is neither in [vary] nor in [fixed]"
            )));
        }
        if let Some(g) = given.iter().find(|g| !spec.params.iter().any(|p| p == *g)) {
            return Err(err(format!(
                "{g} is not a parameter of the model ([model] params lists {})",
                spec.params.join(", ")
            )));
        }
        let runs = match &m.worker {
            Some(bin) => Runs::Worker(dir.join(bin)),
            None => Runs::Command(command_options(m, &spec, &dir).map_err(err)?),
        };
        let fingerprint = fingerprint(&spec, m, &dir);
        Ok(Some(Self {
            id: ModelId {
                name: spec.name.clone(),
                fingerprint,
            },
            spec,
            runs,
            vary,
            fixed,
        }))
    }

    /// The model's full parameter vector (in its order) at the point `x` of its `[vary]` box
    /// (coordinates in the order of [`ModelFile::vary`]), the others from `[fixed]`.
    /// ([`ModelFile::read`] has checked that every parameter is in one of the two.)
    pub fn vector(&self, x: &[f64]) -> Vec<f64> {
        self.spec
            .params
            .iter()
            .map(|p| match self.vary.iter().position(|v| v.0 == *p) {
                Some(j) => x[j],
                None => self
                    .fixed
                    .iter()
                    .find(|f| f.0 == *p)
                    .map_or(f64::NAN, |f| f.1),
            })
            .collect()
    }

    /// The model, run under `guard` (the worker binary; `None`: unguarded).
    /// A model of a worker binary is evaluated by that binary only: an error naming it.
    pub fn model(&self, guard: Option<PathBuf>) -> Result<CommandModel, String> {
        match &self.runs {
            Runs::Command(o) => {
                let mut options = o.clone();
                options.guard = guard;
                CommandModel::new(self.spec.clone(), options)
            }
            Runs::Worker(bin) => Err(format!(
                "model {} is served by its own worker binary {}: run `{} serve --model FILE …` \
                 instead of `worker serve`",
                self.spec.name,
                bin.display(),
                bin.display()
            )),
        }
    }
}

fn refs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// The declaration of a command's model: `params` (default: the names of `[vary]` and
/// `[fixed]`, sorted), `outputs`, and the name (default: the file's stem).
fn command_spec(m: &RawModel, raw: &RawFile, path: &Path) -> Result<Spec, String> {
    let params: Vec<String> = match &m.params {
        Some(p) => p.clone(),
        None => raw
            .vary
            .iter()
            .chain(raw.fixed.iter())
            .flat_map(|t| t.keys().cloned())
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect(),
    };
    let name = match &m.name {
        Some(n) => n.clone(),
        None => path
            .file_stem()
            .map(|s| s.to_string_lossy().replace(' ', "_"))
            .unwrap_or_else(|| "model".into()),
    };
    let outputs = m
        .outputs
        .as_ref()
        .ok_or("[model]: a command needs outputs = [\"…\"], the names of its outputs")?;
    Spec::new(&name, &refs(&params), &refs(outputs)).map_err(|e| format!("[model]: {e}"))
}

/// How a command's program is run: protocol, argv, working directory.
fn command_options(m: &RawModel, spec: &Spec, dir: &Path) -> Result<CommandOptions, String> {
    let command = m.command.as_deref().unwrap_or_default();
    let protocol = match m.protocol.as_deref().unwrap_or("persistent") {
        "persistent" => {
            if m.input_file.is_some() || m.results_file.is_some() {
                return Err(
                    "[model]: input_file and results_file are for protocol = \"one-shot\"".into(),
                );
            }
            Protocol::Persistent
        }
        "one-shot" => Protocol::OneShot {
            input: m.input_file.clone().map_or(Input::Stdin, Input::File),
            response: m
                .results_file
                .clone()
                .map_or(Response::Stdout, Response::File),
        },
        other => {
            return Err(format!(
                "[model] protocol = {other:?}: expected \"persistent\" or \"one-shot\""
            ))
        }
    };
    if command.is_empty() || command[0].is_empty() {
        return Err("[model] command is empty".into());
    }
    // Arguments naming files of the model's directory are given by their full paths, so
    // that a one-shot program, which runs in a scratch directory, finds them too (the
    // identity keeps them as written: another host's directory is the same model).
    let argv = command
        .iter()
        .map(|a| {
            let p = dir.join(a);
            if !a.is_empty() && !Path::new(a).is_absolute() && p.is_file() {
                p.display().to_string()
            } else {
                a.clone()
            }
        })
        .collect();
    // A persistent program runs in the file's directory; one-shot evaluations get their
    // scratch directories under `scratch` (relative to it), by default under the
    // system's temporary directory, never in the model's own directory.
    let work = match (&protocol, &m.scratch) {
        (Protocol::Persistent, Some(_)) => {
            return Err(
                "[model] scratch is for protocol = \"one-shot\" (a persistent program runs in \
                     the file's directory)"
                    .into(),
            )
        }
        (Protocol::Persistent, None) => dir.to_path_buf(),
        (_, Some(s)) => dir.join(s),
        (_, None) => std::env::temp_dir().join("stickslip-scratch"),
    };
    let options = CommandOptions {
        argv,
        protocol,
        dir: work,
        guard: None,
    };
    // Checks the file names of a one-shot protocol.
    CommandModel::new(spec.clone(), options.clone()).map_err(|e| format!("[model]: {e}"))?;
    Ok(options)
}

/// Longest wait for `BIN describe`.
const DESCRIBE_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(20);

/// The declaration a worker binary of the user's own prints with `BIN describe`: one JSON
/// object `{"name": …, "params": […], "outputs": […]}` on stdout.
fn describe(bin: &Path) -> Result<Spec, String> {
    use std::io::Read as _;
    let shown = bin.display();
    if !bin.is_file() {
        return Err(format!(
            "[model] worker = {shown}: no such file (build it first, e.g. `cargo build --release`)"
        ));
    }
    let mut child = std::process::Command::new(bin)
        .arg("describe")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| format!("[model] worker = {shown}: cannot run it: {e}"))?;
    let started = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().map_err(|e| e.to_string())? {
            break s;
        }
        if started.elapsed() > DESCRIBE_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!(
                "[model] worker = {shown}: `describe` gave no answer within {} s",
                DESCRIBE_TIMEOUT.as_secs()
            ));
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    let mut out = String::new();
    let mut errs = String::new();
    if let Some(mut o) = child.stdout.take() {
        let _ = o.read_to_string(&mut out);
    }
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut errs);
    }
    if !status.success() {
        return Err(format!(
            "[model] worker = {shown}: `describe` failed ({status}): {} (is it a worker binary \
             built with worker::model::serve_model?)",
            errs.trim()
        ));
    }
    #[derive(Deserialize)]
    struct Described {
        name: String,
        params: Vec<String>,
        outputs: Vec<String>,
    }
    let d: Described = serde_json::from_str(out.trim()).map_err(|e| {
        format!("[model] worker = {shown}: `describe` printed no declaration ({e}): {out:?}")
    })?;
    Spec::new(&d.name, &refs(&d.params), &refs(&d.outputs))
        .map_err(|e| format!("[model] worker = {shown}: {e}"))
}

/// FNV-1a 64 over the declaration: name, parameters, outputs, protocol and command line, and
/// either the user's version string or the content of every command argument that names a
/// file (relative to the model's directory): a changed script is another model.
fn fingerprint(spec: &Spec, m: &RawModel, dir: &Path) -> u64 {
    let mut text = String::new();
    let mut add = |s: &str| {
        text.push_str(s);
        text.push('\0');
    };
    add("stickslip-model-1");
    add(&spec.name);
    spec.params.iter().for_each(|p| add(p));
    add("|");
    spec.outputs.iter().for_each(|o| add(o));
    add("|");
    // A command's model hashes as it always has; a worker binary's adds its kind.
    let files: Vec<String> = match (&m.command, &m.worker) {
        (Some(command), _) => {
            add(m.protocol.as_deref().unwrap_or("persistent"));
            add(m.input_file.as_deref().unwrap_or(""));
            add(m.results_file.as_deref().unwrap_or(""));
            command.iter().for_each(|a| add(a));
            command.clone()
        }
        (None, worker) => {
            add("worker-binary");
            let bin = worker.clone().unwrap_or_default();
            add(&bin);
            vec![bin]
        }
    };
    let mut h = fnv::hash(text.as_bytes());
    match &m.version {
        Some(v) => h = fnv::extend(h, format!("version\0{v}").as_bytes()),
        None => {
            for a in &files {
                let p = dir.join(a);
                let bytes = if p.is_file() {
                    std::fs::read(&p).ok()
                } else {
                    None
                };
                if let Some(bytes) = bytes {
                    h = fnv::extend(fnv::extend(h, a.as_bytes()), &bytes);
                }
            }
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    const BRANIN: &str = r#"
[model]
command = ["python3", "branin.py"]
outputs = ["f"]
[vary]
x2 = [0.0, 15.0]
x1 = [-5.0, 10.0]
"#;

    #[test]
    fn a_model_table_is_read_and_its_identity_follows_its_files() {
        let d = tempfile::tempdir().unwrap();
        file(d.path(), "branin.py", "print(1)\n");
        let p = file(d.path(), "branin.toml", BRANIN);
        let m = ModelFile::read(&p).unwrap().unwrap();
        assert_eq!(m.spec.name, "branin");
        assert_eq!(m.spec.params, ["x1", "x2"], "sorted");
        assert_eq!(m.spec.outputs, ["f"]);
        assert_eq!(
            m.vary,
            [
                ("x1".to_string(), -5.0, 10.0),
                ("x2".to_string(), 0.0, 15.0)
            ]
        );
        assert!(m.fixed.is_empty());
        assert!(matches!(&m.runs, Runs::Command(o) if o.protocol == Protocol::Persistent));
        assert_eq!(m.id, ModelFile::read(&p).unwrap().unwrap().id, "stable");
        // Another script is another model; a version string pins the identity instead.
        file(d.path(), "branin.py", "print(2)\n");
        let changed = ModelFile::read(&p).unwrap().unwrap();
        assert_ne!(m.id.fingerprint, changed.id.fingerprint);
        let pinned = BRANIN.replace("outputs = [\"f\"]", "outputs = [\"f\"]\nversion = \"1\"");
        let p = file(d.path(), "branin.toml", &pinned);
        let a = ModelFile::read(&p).unwrap().unwrap().id;
        file(d.path(), "branin.py", "print(3)\n");
        assert_eq!(a, ModelFile::read(&p).unwrap().unwrap().id);
    }

    #[test]
    fn files_without_a_model_or_with_a_bad_one() {
        let d = tempfile::tempdir().unwrap();
        let p = file(d.path(), "osc.toml", "preset = \"P1\"\n");
        assert!(ModelFile::read(&p).unwrap().is_none());
        for (text, want) in [
            ("[model]\ncommand = []\noutputs = [\"f\"]\n[vary]\nx = [0, 1]\n", "command is empty"),
            ("[model]\ncommand = [\"a\"]\noutputs = []\n[vary]\nx = [0, 1]\n", "outputs"),
            ("[model]\ncommand = [\"a\"]\noutputs = [\"f\"]\n", "parameter"),
            (
                "[model]\ncommand = [\"a\"]\noutputs = [\"f\"]\nprotocol = \"x\"\n[vary]\nx = [0, 1]\n",
                "expected \"persistent\" or \"one-shot\"",
            ),
            (
                "[model]\ncommand = [\"a\"]\noutputs = [\"f\"]\ninput_file = \"p\"\n[vary]\nx = [0, 1]\n",
                "are for protocol",
            ),
            (
                "[model]\ncommand = [\"a\"]\noutputs = [\"f\"]\nprotocol = \"one-shot\"\ninput_file = \"../p\"\n[vary]\nx = [0, 1]\n",
                "plain file name",
            ),
            ("[model]\ncommand = [\"a\"]\noutputs = [\"f\"]\nbogus = 1\n", "unknown field"),
            (
                "[model]\ncommand = [\"a\"]\noutputs = [\"f\"]\nparams = [\"x\", \"y\"]\n[vary]\nx = [0, 1]\n",
                "y of the model is neither",
            ),
            (
                "[model]\ncommand = [\"a\"]\noutputs = [\"f\"]\nparams = [\"x\"]\n[vary]\nx = [0, 1]\n[fixed]\nz = 1\n",
                "z is not a parameter",
            ),
            ("[model]\ncommand = [\"a\"]\noutputs = [\"f\"]\n[vary]\nx = [1, 0]\n", "lower < upper"),
            ("[model]\ncommand = [\"a\"]\noutputs = [\"f\"]\n[vary]\nx = [0, 1, 2]\n", "expected [lower, upper]"),
            ("[model]\ncommand = [\"a\"]\noutputs = [\"f\"]\n[vary]\nx = [0, 1]\n[fixed]\nx = 1\n", "both in"),
        ] {
            let p = file(d.path(), "m.toml", text);
            let e = ModelFile::read(&p).unwrap_err().to_string();
            assert!(e.contains(want), "{text}: {e}");
        }
    }
}
