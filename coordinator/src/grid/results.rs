//! The output CSV of a grid: created with its header and its settings side file, reopened
//! for a rerun (same plan, same settings, or a clear refusal), appended one flushed row per
//! completed point, with failed rows kept for `--retry-failed`.

use super::*;

/// The record beside a grid's CSV (`<out>.settings.json`) of everything that determines its
/// values besides the varying columns: the fixed parameters, the evaluation settings and
/// the wire protocol's version. A rerun with anything different is refused.
fn settings_record(plan: &GridPlan) -> serde_json::Value {
    let mut fixed = serde_json::Map::new();
    let mut record = match &plan.subject {
        Subject::Oscillator { points, settings } => {
            let raw = points[0].to_raw();
            for name in ParamName::ALL {
                if plan.names.iter().any(|n| n == name.as_str()) {
                    continue;
                }
                if let Some(v) = raw.get(name) {
                    fixed.insert(name.as_str().to_owned(), serde_json::json!(v));
                }
            }
            serde_json::json!({
                "protocol": protocol::PROTOCOL_VERSION,
                "fixed": fixed,
                "settings": serde_json::to_value(settings_to_wire(settings))
                    .unwrap_or(serde_json::Value::Null),
            })
        }
        Subject::Model { model, .. } => {
            for (name, v) in &model.fixed {
                if !plan.names.contains(name) {
                    fixed.insert(name.clone(), serde_json::json!(v));
                }
            }
            serde_json::json!({
                "protocol": protocol::PROTOCOL_VERSION,
                "model": {
                    "name": model.id.name,
                    "fingerprint": format!("{:016x}", model.id.fingerprint),
                    "params": model.spec.params,
                    "outputs": model.spec.outputs,
                },
                "fixed": fixed,
            })
        }
    };
    // Only a sharded run records its shard (and the plan's size, which `merge` checks), so
    // the record of an unsharded grid is what it always was.
    if let Some(s) = plan.shard {
        record["shard"] = s.to_string().into();
        record["points"] = plan.len().into();
        record["plan"] = format!("{:016x}", plan_fingerprint(plan)).into();
    }
    record
}

/// FNV-1a of the plan's parameter names and the bits of every point's values: shards of
/// one plan agree on it, shards of another box or design do not.
fn plan_fingerprint(plan: &GridPlan) -> u64 {
    let names: Vec<&str> = plan.names.iter().map(String::as_str).collect();
    fingerprint(&names, plan.values.iter().flatten().copied())
}

/// The fingerprint of parameter `names` and the point values (in id order, flattened), as
/// [`plan_fingerprint`] computes it for a plan and `merge` for the merged rows.
pub(super) fn fingerprint(names: &[&str], values: impl Iterator<Item = f64>) -> u64 {
    let mut text = String::new();
    for n in names {
        text.push_str(n);
        text.push(',');
    }
    for v in values {
        text.push_str(&format!("{:x},", v.to_bits()));
    }
    crate::problem::fnv1a(&text)
}

/// The differences between the fixed parameters and evaluation settings recorded beside the
/// grid output `out` and those of `plan` (`name: file's value, now`), or `None` when `out`
/// has no settings record. Protocol version, shard and plan size are not compared.
pub fn settings_differences(out: &Path, plan: &GridPlan) -> Result<Option<Vec<String>>, GridError> {
    let record_path = settings_path(&crate::lock::canonical(out));
    let text = match std::fs::read_to_string(&record_path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io(&record_path)(e)),
    };
    let old: serde_json::Value = serde_json::from_str(&text).map_err(|e| GridError::Csv {
        path: record_path.clone(),
        line: e.line(),
        detail: format!("not a settings record: {e}"),
    })?;
    let new = settings_record(plan);
    let mut diff = Vec::new();
    for key in ["fixed", "settings", "model"] {
        differences(&old[key], &new[key], key, &mut diff);
    }
    Ok(Some(diff))
}

/// The differences between two settings records, `path: old → new`, leaves only.
fn differences(old: &serde_json::Value, new: &serde_json::Value, at: &str, out: &mut Vec<String>) {
    use serde_json::Value::Object;
    match (old, new) {
        (Object(a), Object(b)) => {
            let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let null = serde_json::Value::Null;
                let name = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                differences(
                    a.get(k).unwrap_or(&null),
                    b.get(k).unwrap_or(&null),
                    &name,
                    out,
                );
            }
        }
        (a, b) if a != b => out.push(format!("{at}: {a} in the file, {b} now")),
        _ => {}
    }
}

/// `out` with `suffix` appended to its file name (the files kept beside a grid output).
fn beside(out: &Path, suffix: &str) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

/// The settings record's path beside a grid output.
pub fn settings_path(out: &Path) -> PathBuf {
    beside(out, ".settings.json")
}

/// How an existing output is taken up again.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Reopen {
    /// Remove the rows of failed evaluations first, so that their points are evaluated
    /// again (`--retry-failed`).
    pub retry_failed: bool,
    /// Take over an output that has no settings record (`--adopt`): every row is checked
    /// against the plan, then this run's record is written beside it.
    pub adopt: bool,
}

/// The output CSV: created with its header, or reopened for a rerun.
pub struct ResultsFile {
    /// Whether this open created the file (and its settings record).
    pub(super) created: bool,
    _lock: crate::lock::OutputLock,
    path: PathBuf,
    file: File,
    done: HashSet<u64>,
    since_sync: Instant,
}

impl ResultsFile {
    /// Opens `path` for `plan`. An existing file must have the same header and the same
    /// point values; a torn last line (a crash mid-write) is cut off.
    pub fn open(path: &Path, plan: &GridPlan) -> Result<Self, GridError> {
        Self::open_with(path, plan, Reopen::default())
    }

    /// [`ResultsFile::open`], taking up an existing output as `how` says.
    ///
    /// The output is known by its identity ([`crate::lock::canonical`] and its inode), so a
    /// link to a file being written is refused like the file itself, and the settings record
    /// is the one beside the canonical path. An existing output without a record is refused
    /// unless adopted. The record of a new or adopted output is written only once every row
    /// has been checked: a refused run leaves nothing behind.
    pub fn open_with(path: &Path, plan: &GridPlan, how: Reopen) -> Result<Self, GridError> {
        let retry_failed = how.retry_failed;
        if path.is_dir() {
            return Err(GridError::Io {
                path: path.to_path_buf(),
                source: std::io::Error::other("is a directory, not a grid output file"),
            });
        }
        let mut lock = crate::lock::OutputLock::acquire_file(path, ".lock")?;
        let path = &crate::lock::canonical(path);
        let header = plan.header();
        let mut done = HashSet::new();
        let exists = path.exists();
        if exists {
            lock.hold(path)?;
        }
        let record = settings_record(plan);
        let record_path = settings_path(path);
        let mut write_record = false;
        match std::fs::read_to_string(&record_path) {
            // A record without its CSV (the CSV was removed) describes nothing: replaced.
            Ok(text) if exists => {
                let old: serde_json::Value =
                    serde_json::from_str(&text).map_err(|e| GridError::Csv {
                        path: record_path.clone(),
                        line: e.line(),
                        detail: format!("not a settings record: {e}"),
                    })?;
                // The wire's version does not change a value (protocol 3 carries the
                // oscillator's tasks as protocol 2 did): outputs of either resume.
                let unversioned = |mut r: serde_json::Value| {
                    if let Some(o) = r.as_object_mut() {
                        o.remove("protocol");
                    }
                    r
                };
                let mut diff = Vec::new();
                differences(
                    &unversioned(old),
                    &unversioned(record.clone()),
                    "",
                    &mut diff,
                );
                if !diff.is_empty() {
                    return Err(GridError::Settings {
                        path: path.into(),
                        detail: diff.join("; "),
                    });
                }
            }
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(&record_path)(e)),
            _ if exists && !how.adopt => {
                return Err(GridError::NoRecord {
                    path: path.into(),
                    record: record_path,
                })
            }
            _ => write_record = true,
        }
        let mut file = OpenOptions::new()
            .read(true)
            .append(true)
            .create(true)
            .open(path)
            .map_err(io(path))?;
        if !exists {
            lock.hold(path)?;
        }
        let status_col = 1 + plan.names.len();
        let columns = Columns::of(plan);
        let mut kept_lines: Vec<String> = Vec::new();
        let mut dropped = 0usize;
        if exists {
            let mut keep: u64 = 0;
            let mut reader = BufReader::new(&file);
            let mut line = String::new();
            let mut lineno = 0;
            loop {
                line.clear();
                let n = reader.read_line(&mut line).map_err(io(path))?;
                if n == 0 {
                    break;
                }
                if !line.ends_with('\n') {
                    tracing::warn!("{}: dropping a torn last line", path.display());
                    break;
                }
                lineno += 1;
                let l = line.trim_end();
                if lineno == 1 {
                    if l != header {
                        return Err(GridError::Mismatch {
                            path: path.into(),
                            detail: "different columns".into(),
                        });
                    }
                } else {
                    let id =
                        check_row(l, plan, &columns).map_err(|detail| GridError::Mismatch {
                            path: path.into(),
                            detail: format!("line {lineno}: {detail}"),
                        })?;
                    if retry_failed && l.split(',').nth(status_col) == Some("failed") {
                        dropped += 1;
                        keep += n as u64;
                        continue;
                    }
                    done.insert(id);
                }
                if retry_failed {
                    kept_lines.push(l.to_owned());
                }
                keep += n as u64;
            }
            drop(reader);
            if dropped > 0 {
                let tmp = beside(path, ".retry.tmp");
                let mut text = kept_lines.join("\n");
                text.push('\n');
                {
                    let mut t = File::create(&tmp).map_err(io(&tmp))?;
                    t.write_all(text.as_bytes()).map_err(io(&tmp))?;
                    t.sync_all().map_err(io(&tmp))?;
                }
                std::fs::rename(&tmp, path).map_err(io(path))?;
                file = OpenOptions::new()
                    .read(true)
                    .append(true)
                    .open(path)
                    .map_err(io(path))?;
                lock.hold(path)?;
                tracing::info!(
                    "{}: {dropped} failed rows removed for a retry",
                    path.display()
                );
            } else if keep < file.metadata().map_err(io(path))?.len() {
                file.set_len(keep).map_err(io(path))?;
            }
            file.seek(SeekFrom::End(0)).map_err(io(path))?;
            if lineno == 0 {
                writeln!(file, "{header}").map_err(io(path))?;
            }
        } else {
            writeln!(file, "{header}").map_err(io(path))?;
        }
        file.flush().map_err(io(path))?;
        if write_record {
            let text = serde_json::to_string_pretty(&record).unwrap_or_default() + "\n";
            worker::cli::write_atomic(&record_path, text.as_bytes()).map_err(|e| {
                GridError::Io {
                    path: record_path.clone(),
                    source: std::io::Error::other(format!("{e:#}")),
                }
            })?;
        }
        Ok(Self {
            created: !exists,
            _lock: lock,
            path: path.to_path_buf(),
            file,
            done,
            since_sync: Instant::now(),
        })
    }

    /// Ids already in the file.
    pub fn done(&self) -> &HashSet<u64> {
        &self.done
    }

    /// Appends one row and hands it to the kernel at once (a crash of this process loses
    /// nothing); syncs to disk at most once a second and at the end.
    pub fn append(&mut self, row: &str) -> Result<(), GridError> {
        self.file
            .write_all(row.as_bytes())
            .map_err(io(&self.path))?;
        self.file.flush().map_err(io(&self.path))?;
        if self.since_sync.elapsed() > Duration::from_secs(1) {
            self.sync()?;
        }
        Ok(())
    }

    /// Forces the file to disk.
    pub fn sync(&mut self) -> Result<(), GridError> {
        self.since_sync = Instant::now();
        self.file.sync_data().map_err(io(&self.path))
    }
}

/// The result columns of a grid's output (after the id and the varying parameters), built
/// once per output and checked against every row.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Columns {
    kind: Kind,
    /// Their names, from `status` on.
    names: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
enum Kind {
    /// The oscillator's: sticking time, and the LLE columns when `lle`.
    Oscillator { lle: bool },
    /// A model's: each output and its uncertainty.
    Model { outputs: Vec<String> },
}

impl Columns {
    fn new(kind: Kind) -> Self {
        let names = match &kind {
            Kind::Oscillator { .. } => RESULT_COLUMNS.split(',').map(str::to_owned).collect(),
            Kind::Model { outputs } => {
                let mut c = vec!["status".to_owned()];
                for o in outputs {
                    c.push(o.clone());
                    c.push(format!("{o}_uncertainty"));
                }
                c.extend(["attempts", "worker", "seconds", "error"].map(String::from));
                c
            }
        };
        Self { kind, names }
    }

    /// The columns of `plan`.
    pub(crate) fn of(plan: &GridPlan) -> Self {
        Self::new(match &plan.subject {
            Subject::Oscillator { settings, .. } => Kind::Oscillator {
                lle: settings.lyapunov.is_some(),
            },
            Subject::Model { model, .. } => Kind::Model {
                outputs: model.spec.outputs.clone(),
            },
        })
    }

    /// The columns recorded in a grid's settings record (for `merge`).
    pub(crate) fn of_record(record: &serde_json::Value) -> Self {
        Self::new(match record["model"]["outputs"].as_array() {
            Some(o) => Kind::Model {
                outputs: o
                    .iter()
                    .filter_map(|v| v.as_str().map(str::to_owned))
                    .collect(),
            },
            None => Kind::Oscillator {
                lle: !record["settings"]["lyapunov"].is_null(),
            },
        })
    }

    /// Their names, from `status` on.
    pub(crate) fn names(&self) -> &[String] {
        &self.names
    }
}

/// Checks the result cells of a grid row (the cells after the `names` parameter columns):
/// as many cells as the header has columns, a status of the vocabulary (`ok`, `failed`), and
/// for `ok` the values present and numeric (the oscillator's LLE columns when the grid
/// computed them, empty otherwise; a model's every output, its uncertainty empty or a number).
/// A row cut short, an edited status or a value-less `ok` row is refused, not counted as done.
pub(crate) fn check_result_cells(
    cells: &[&str],
    names: usize,
    columns: &Columns,
) -> Result<(), String> {
    let all = columns.names();
    let want = 1 + names + all.len();
    if cells.len() != want {
        return Err(format!(
            "{} cells where the header has {want} columns (a row cut short or edited)",
            cells.len()
        ));
    }
    let col = |name: &str| {
        let k = all.iter().position(|c| c == name).unwrap_or(0);
        cells[1 + names + k]
    };
    let number = |name: &str| -> Result<(), String> {
        col(name)
            .parse::<f64>()
            .map(|_| ())
            .map_err(|_| format!("{name} is {:?}, not a number, in an ok row", col(name)))
    };
    match (col("status"), &columns.kind) {
        ("failed", _) => Ok(()),
        ("ok", Kind::Model { outputs }) => {
            for o in outputs {
                number(o)?;
                let u = format!("{o}_uncertainty");
                if !col(&u).is_empty() {
                    number(&u)?;
                }
            }
            Ok(())
        }
        ("ok", Kind::Oscillator { lle }) => {
            number("sticking_time")?;
            let lle_cols = ["lle", "lle_uncertainty", "chaotic", "t_averaged"];
            if *lle {
                for c in lle_cols {
                    number(c)?;
                }
                if !matches!(col("chaotic"), "0" | "1") {
                    return Err(format!("chaotic is {:?}, not 0 or 1", col("chaotic")));
                }
            } else if let Some(c) = lle_cols.iter().find(|c| !col(c).is_empty()) {
                return Err(format!("{c} has a value in a grid without the LLE"));
            }
            Ok(())
        }
        (other, _) => Err(format!("status {other:?} is neither ok nor failed")),
    }
}

/// Checks that a row of an existing output matches the plan and its `columns`; returns its
/// id.
fn check_row(line: &str, plan: &GridPlan, columns: &Columns) -> Result<u64, String> {
    let cells: Vec<&str> = line.split(',').collect();
    let id: u64 = cells
        .first()
        .and_then(|c| c.parse().ok())
        .ok_or("no id in the first column")?;
    let values = plan
        .values
        .get(id as usize)
        .ok_or_else(|| format!("id {id} is beyond the {} points", plan.values.len()))?;
    if !plan.in_shard(id as usize) {
        return Err(format!(
            "id {id} is not in shard {}",
            plan.shard.map_or_else(String::new, |s| s.to_string())
        ));
    }
    for (j, v) in values.iter().enumerate() {
        let got: f64 = cells
            .get(1 + j)
            .and_then(|c| c.parse().ok())
            .ok_or_else(|| format!("id {id}: missing {}", plan.names[j]))?;
        if got.to_bits() != v.to_bits() {
            return Err(format!(
                "id {id}: {} is {got} in the file but {v} in this grid",
                plan.names[j]
            ));
        }
    }
    check_result_cells(&cells, plan.names.len(), columns).map_err(|e| format!("id {id}: {e}"))?;
    Ok(id)
}

/// Formats the row of one completion.
pub fn format_row(plan: &GridPlan, c: &Completion) -> String {
    let id = c.id();
    let mut row = id.to_string();
    for v in &plan.values[id as usize] {
        let _ = write!(row, ",{v}");
    }
    if let Subject::Model { model, .. } = &plan.subject {
        let blanks = ",".repeat(2 * model.spec.outputs.len());
        match c {
            Completion::Done { result } => match &result.outcome {
                Outcome::Outputs(o) if o.len() == model.spec.outputs.len() => {
                    row.push_str(",ok");
                    for v in o {
                        let u = v.uncertainty.map_or_else(String::new, |u| u.to_string());
                        let _ = write!(row, ",{},{u}", v.value);
                    }
                    let _ = write!(
                        row,
                        ",{},{},{},",
                        result.attempt, result.worker_id, result.seconds
                    );
                }
                other => {
                    let why = match other {
                        Outcome::Failed(e) => format!("{:?}: {}", e.kind, e.message),
                        _ => "not this model's outputs".to_owned(),
                    };
                    let _ = write!(
                        row,
                        ",failed{blanks},{},{},{},{}",
                        result.attempt,
                        result.worker_id,
                        result.seconds,
                        sanitize(&why)
                    );
                }
            },
            Completion::Failed {
                attempts, reason, ..
            } => {
                let _ = write!(
                    row,
                    ",failed{blanks},{attempts},,,{}",
                    sanitize(&reason.to_string())
                );
            }
        }
        row.push('\n');
        return row;
    }
    match c {
        Completion::Done { result } => match &result.outcome {
            Outcome::Values(v) => {
                let (lle, unc, chaotic, tav) = match &v.lyapunov {
                    Some(l) => (
                        l.exponents[0].to_string(),
                        l.uncertainty[0].to_string(),
                        u8::from(l.exponents[0] >= 0.0).to_string(),
                        l.t_averaged.to_string(),
                    ),
                    None => Default::default(),
                };
                let _ = write!(
                    row,
                    ",ok,{},{lle},{unc},{chaotic},{tav},{},{},{},{},",
                    v.sticking_time,
                    result.attempt,
                    result.worker_id,
                    result.seconds,
                    result.stats.rhs_calls
                );
            }
            Outcome::Failed(e) => {
                let _ = write!(
                    row,
                    ",failed,,,,,,{},{},{},{},{}",
                    result.attempt,
                    result.worker_id,
                    result.seconds,
                    result.stats.rhs_calls,
                    sanitize(&e.message)
                );
            }
            // Only the oscillator's workers are admitted to an oscillator grid.
            Outcome::Outputs(_) => {
                let _ = write!(
                    row,
                    ",failed,,,,,,{},{},{},{},a model's outputs for an oscillator point",
                    result.attempt, result.worker_id, result.seconds, result.stats.rhs_calls,
                );
            }
        },
        Completion::Failed {
            attempts, reason, ..
        } => {
            let _ = write!(
                row,
                ",failed,,,,,,{attempts},,,,{}",
                sanitize(&reason.to_string())
            );
        }
    }
    row.push('\n');
    row
}

fn sanitize(s: &str) -> String {
    s.replace([',', '\n', '\r'], ";")
}
