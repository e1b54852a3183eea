//! Reference solutions (docs/methods.md §7): a TPLHD of the problem's box evaluated over the workers,
//! cached under a hash of everything that determines its values.

use crate::dispatch::DispatchConfig;
use crate::grid::{Design, GridError, GridPlan, Progress};
use crate::problem::{fnv1a, Problem};
use protocol::transport::Namespace;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A problem's reference responses.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceSet {
    /// Points (varying parameters).
    pub x: Vec<Vec<f64>>,
    /// The quantity of interest there.
    pub y: Vec<f64>,
    /// Where it came from.
    pub path: PathBuf,
}

/// Reference failures.
#[derive(Debug, thiserror::Error)]
pub enum ReferenceError {
    /// Computing it failed.
    #[error(transparent)]
    Grid(#[from] GridError),
    /// The file cannot be used.
    #[error("{path}: {detail}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
}

/// The default cache directory: `$STICKSLIP_CACHE`, else `$XDG_CACHE_HOME/stickslip`, else
/// `~/.cache/stickslip`.
pub fn default_cache() -> PathBuf {
    if let Some(d) = std::env::var_os("STICKSLIP_CACHE") {
        return PathBuf::from(d);
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(d).join("stickslip");
    }
    std::env::var_os("HOME")
        .map(|h| PathBuf::from(h).join(".cache").join("stickslip"))
        .unwrap_or_else(|| std::env::temp_dir().join("stickslip-cache"))
}

/// Directory of the reference sets shipped with the project: `$STICKSLIP_DATA/reference`,
/// else `data/reference` under the current directory, else the source tree's.
pub fn shipped_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("STICKSLIP_DATA") {
        return PathBuf::from(d).join("reference");
    }
    let local = PathBuf::from("data/reference");
    if local.is_dir() {
        return local;
    }
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../data/reference"))
}

/// The reference set of `problem` with `size` points: the cached copy if it is complete and
/// sound, else the shipped one (`data/reference`), each checked by [`load`] and for exactly
/// the ids `0..size`. A corrupt cached copy is reported and passed over for a sound shipped
/// one; `Ok(None)` when neither exists complete (the caller computes it), an error when the
/// only complete copy is corrupt (naming it: remove it to recompute).
pub fn find_checked(
    cache: &Path,
    problem: &Problem,
    size: usize,
) -> Result<Option<ReferenceSet>, ReferenceError> {
    let cached = cached_path(cache, problem, size);
    let shipped = cached
        .file_name()
        .map(|n| shipped_dir().join(n))
        .unwrap_or_default();
    let mut corrupt = None;
    for path in [cached, shipped] {
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        if text.lines().count() <= size {
            continue;
        }
        let rows = text
            .lines()
            .skip(1)
            .filter(|l| !l.trim().is_empty())
            .count();
        match load(&path, problem).and_then(|r| check_rows(r, &path, rows, size)) {
            Ok(r) => return Ok(Some(r)),
            Err(e) => {
                tracing::warn!("{e}; not used");
                corrupt.get_or_insert(e);
            }
        }
    }
    match corrupt {
        Some(ReferenceError::Invalid { path, detail }) => Err(ReferenceError::Invalid {
            path,
            detail: format!("{detail} (remove the file to recompute the reference set)"),
        }),
        Some(e) => Err(e),
        None => Ok(None),
    }
}

/// Checks that a loaded set (whose file has `rows` data rows, ok and failed, ids distinct
/// by [`load`]) has exactly `size` points.
fn check_rows(
    r: ReferenceSet,
    path: &Path,
    rows: usize,
    size: usize,
) -> Result<ReferenceSet, ReferenceError> {
    if rows != size {
        return Err(ReferenceError::Invalid {
            path: path.to_path_buf(),
            detail: format!("{rows} points where the reference set has {size}"),
        });
    }
    Ok(r)
}

/// A grid CSV read whole: its column names and its data lines.
struct Table {
    path: PathBuf,
    header: Vec<String>,
    text: String,
}

impl Table {
    fn read(path: &Path) -> Result<Self, ReferenceError> {
        let text = std::fs::read_to_string(path).map_err(|e| ReferenceError::Invalid {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        let header = text
            .lines()
            .next()
            .ok_or_else(|| ReferenceError::Invalid {
                path: path.to_path_buf(),
                detail: "empty".into(),
            })?
            .split(',')
            .map(str::to_owned)
            .collect();
        Ok(Self {
            path: path.to_path_buf(),
            header,
            text,
        })
    }

    fn invalid(&self, detail: String) -> ReferenceError {
        ReferenceError::Invalid {
            path: self.path.clone(),
            detail,
        }
    }

    /// Index of column `name`.
    fn column(&self, name: &str) -> Result<usize, ReferenceError> {
        self.header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| self.invalid(format!("no column '{name}'")))
    }

    /// The data lines (after the header).
    fn rows(&self) -> impl Iterator<Item = &str> {
        self.text.lines().skip(1)
    }
}

/// Writes a compact copy of a reference grid (the columns scoring needs) and its provenance
/// next to it, for shipping under `data/reference`.
pub fn export(
    src: &Path,
    dir: &Path,
    problem: &Problem,
    size: usize,
    provenance: serde_json::Value,
) -> Result<PathBuf, ReferenceError> {
    let table = Table::read(src)?;
    let invalid = |detail: String| table.invalid(detail);
    let names = problem.names();
    let mut keep: Vec<String> = vec!["id".into()];
    keep.extend(names.iter().cloned());
    keep.push("status".into());
    match &problem.model {
        Some(m) => {
            for o in &m.file.spec.outputs {
                keep.push(o.clone());
                keep.push(format!("{o}_uncertainty"));
            }
        }
        None => keep.extend(["sticking_time", "lle", "lle_uncertainty"].map(String::from)),
    }
    let idx = keep
        .iter()
        .map(|k| table.column(k))
        .collect::<Result<Vec<_>, _>>()?;
    let mut rows: Vec<(u64, String)> = table
        .rows()
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            let id = c.first().and_then(|v| v.parse().ok()).unwrap_or(u64::MAX);
            let row: Vec<&str> = idx
                .iter()
                .map(|&i| c.get(i).copied().unwrap_or(""))
                .collect();
            (id, row.join(","))
        })
        .collect();
    rows.sort_by_key(|r| r.0);
    let mut out = keep.join(",");
    out.push('\n');
    for (_, r) in rows {
        out.push_str(&r);
        out.push('\n');
    }
    std::fs::create_dir_all(dir).map_err(|e| invalid(e.to_string()))?;
    let name = cached_path(dir, problem, size);
    worker::cli::write_atomic(&name, out.as_bytes()).map_err(|e| invalid(format!("{e:#}")))?;
    let meta = name.with_extension("json");
    worker::cli::write_atomic(&meta, format!("{provenance:#}\n").as_bytes())
        .map_err(|e| invalid(format!("{e:#}")))?;
    Ok(name)
}

/// Path of the cached reference of `problem` with `size` points.
pub fn cached_path(cache: &Path, problem: &Problem, size: usize) -> PathBuf {
    let h = fnv1a(&problem.reference_key(size));
    cache.join(format!("{}-{size}-{h:016x}.csv", problem.name))
}

/// The plan of a reference set.
pub fn plan(problem: &Problem, size: usize) -> Result<GridPlan, GridError> {
    if let Some(m) = &problem.model {
        return GridPlan::for_model(&m.file, Design::Tplhd, size);
    }
    GridPlan::from_box(
        &problem.vary,
        Design::Tplhd,
        size,
        &problem.base,
        problem.eval,
    )
}

/// Computes (or completes) the reference set into the cache and loads it.
pub fn compute(
    problem: &Problem,
    size: usize,
    cache: &Path,
    ns: &Namespace,
    mut cfg: DispatchConfig,
    worker_wait: Duration,
    progress: &mut dyn Progress,
) -> Result<ReferenceSet, ReferenceError> {
    if let Some(m) = &problem.model {
        cfg.serve_model(&m.file, &m.path);
    }
    let path = cached_path(cache, problem, size);
    std::fs::create_dir_all(cache).map_err(|e| ReferenceError::Invalid {
        path: cache.to_path_buf(),
        detail: e.to_string(),
    })?;
    let plan = plan(problem, size)?;
    // A cache file is named by the hash of its settings: one without its settings record
    // (a cache from before the records) is adopted, its rows checked against the plan.
    let adopt = crate::grid::Reopen {
        adopt: true,
        ..Default::default()
    };
    crate::grid::run_grid_with(&plan, &path, ns, cfg, worker_wait, progress, adopt)?;
    load(&path, problem)
}

/// The share of each range of the box that a reference set's points must span.
const MIN_SPAN: f64 = 0.8;

/// Refuses a reference grid that does not describe `problem`: a point outside its box, or a
/// settings record beside it (a grid output's) whose fixed parameters or evaluation settings
/// differ from the problem's. A file without a record (a compact export, found by the hash
/// in its name; a hand-made table) is checked for its box only.
fn check_fits(
    path: &Path,
    problem: &Problem,
    rows: &[(u64, Vec<f64>, f64)],
    invalid: &dyn Fn(String) -> ReferenceError,
) -> Result<(), ReferenceError> {
    let (names, lower, upper) = (problem.names(), problem.lower(), problem.upper());
    for (j, name) in names.iter().enumerate() {
        let (lo, hi) = (lower[j], upper[j]);
        // A regular grid's last level may overshoot the bound by an ulp or so.
        let slack = 1e-12 * (hi - lo).abs().max(hi.abs());
        if let Some((id, x, _)) = rows
            .iter()
            .find(|r| !(lo - slack..=hi + slack).contains(&r.1[j]))
        {
            return Err(invalid(format!(
                "point {id} has {name} = {}, outside the problem's box [{lo}, {hi}]: a \
                 reference of another box",
                x[j]
            )));
        }
        // A design of n points over the box spans about (n − 1)/n of each range (a TPLHD
        // exactly); a set over a part of the box would score the surrogate on that part only.
        let (min, max) = rows
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| {
                (a.min(r.1[j]), b.max(r.1[j]))
            });
        let n = rows.len() as f64;
        if max - min < MIN_SPAN * (n - 1.0) / n * (hi - lo) {
            return Err(invalid(format!(
                "its points span {name} ∈ [{min}, {max}], less than {:.0} % of what {n} points \
                 over the problem's range [{lo}, {hi}] span: a reference of another box",
                100.0 * MIN_SPAN
            )));
        }
    }
    match crate::grid::settings_differences(path, &plan(problem, 2)?)? {
        Some(diff) if !diff.is_empty() => Err(invalid(format!(
            "computed with other fixed parameters or settings than problem {}: {}",
            problem.name,
            diff.join("; ")
        ))),
        Some(_) | None => Ok(()),
    }
}

/// Loads a reference grid CSV (as written by `coordinator grid` or `reference`).
pub fn load(path: &Path, problem: &Problem) -> Result<ReferenceSet, ReferenceError> {
    let table = Table::read(path)?;
    let invalid = |detail: String| table.invalid(detail);
    let col = |name: &str| table.column(name);
    let xcols = problem
        .names()
        .iter()
        .map(|n| col(n))
        .collect::<Result<Vec<_>, _>>()?;
    let ycol = col(problem.output_name())?;
    let status = col("status")?;
    let id = col("id")?;
    let mut rows: Vec<(u64, Vec<f64>, f64)> = Vec::new();
    let mut failed = 0;
    let mut seen: std::collections::HashMap<u64, usize> = std::collections::HashMap::new();
    for (i, l) in table.rows().enumerate() {
        let c: Vec<&str> = l.split(',').collect();
        let line = i + 2;
        let row_id: u64 = c
            .get(id)
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| invalid(format!("line {line}: no point id")))?;
        if let Some(first) = seen.insert(row_id, line) {
            return Err(invalid(format!(
                "point {row_id} appears twice (lines {first} and {line})"
            )));
        }
        match c.get(status) {
            Some(&"ok") => {}
            Some(&"failed") => {
                failed += 1;
                continue;
            }
            other => {
                return Err(invalid(format!(
                    "line {line}: status {:?} is neither ok nor failed",
                    other.copied().unwrap_or("")
                )))
            }
        }
        let num = |j: usize| -> Result<f64, ReferenceError> {
            c.get(j)
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| invalid(format!("line {}: bad number in column {j}", i + 2)))
        };
        let x = xcols
            .iter()
            .map(|&j| num(j))
            .collect::<Result<Vec<_>, _>>()?;
        rows.push((row_id, x, num(ycol)?));
    }
    if failed > 0 {
        tracing::warn!(
            "{}: {failed} failed points left out of the reference",
            path.display()
        );
    }
    if rows.is_empty() {
        return Err(invalid("no successful points".into()));
    }
    check_fits(path, problem, &rows, &invalid)?;
    rows.sort_by_key(|r| r.0);
    Ok(ReferenceSet {
        x: rows.iter().map(|r| r.1.clone()).collect(),
        y: rows.iter().map(|r| r.2).collect(),
        path: path.to_path_buf(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::preset;

    fn temp_cache(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("stickslip-ref-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A corrupt cached copy is never scored: garbage lines and duplicated points are
    /// errors naming the line, a copy with points missing is incomplete (recomputed), and a
    /// corrupt cached copy gives way to the sound shipped one.
    #[test]
    fn corrupt_reference_sets_are_refused_or_replaced() {
        let p = preset("P1").unwrap();
        let cache = temp_cache("c");
        let path = cached_path(&cache, &p, 3);
        let head = "id,Omega,status,sticking_time,lle,lle_uncertainty\n";
        let good = "0,0.2,ok,1,-0.1,0.01\n1,0.6,failed,,,\n2,1.0,ok,1,0.05,0.01\n";
        std::fs::write(&path, format!("{head}{good}")).unwrap();
        let r = find_checked(&cache, &p, 3).unwrap().unwrap();
        assert_eq!(r.y, vec![-0.1, 0.05]);
        for (body, msg) in [
            (
                "0,0.2,ok,1,-0.1,0.01\n1,0.6,garbage,,,\n2,1.0,ok,1,0.05,0.01\n",
                "status \"garbage\" is neither ok nor failed",
            ),
            (
                "0,0.2,ok,1,-0.1,0.01\n1,0.6,ok,1,0.1,0.1\n1,0.6,ok,1,0.1,0.1\n",
                "point 1 appears twice (lines 3 and 4)",
            ),
        ] {
            std::fs::write(&path, format!("{head}{body}")).unwrap();
            let e = find_checked(&cache, &p, 3).unwrap_err().to_string();
            assert!(e.contains(msg) && e.contains("remove the file"), "{e}");
        }
        std::fs::write(&path, format!("{head}0,0.2,ok,1,-0.1,0.01\n")).unwrap();
        assert!(find_checked(&cache, &p, 3).unwrap().is_none());
        // The shipped P1 set behind a corrupt cached copy of the same name.
        let shipped = shipped_dir().join(
            cached_path(&cache, &p, p.reference_size)
                .file_name()
                .unwrap(),
        );
        let text = std::fs::read_to_string(&shipped).unwrap();
        let mut lines: Vec<&str> = text.lines().collect();
        lines[10] = "9,0.5,ok,not-a-number,,";
        std::fs::write(
            cached_path(&cache, &p, p.reference_size),
            lines.join("\n") + "\n",
        )
        .unwrap();
        let r = find_checked(&cache, &p, p.reference_size).unwrap().unwrap();
        assert_eq!(r.path, shipped);
        assert_eq!(r.x.len(), 5000);
        std::fs::remove_dir_all(&cache).unwrap();
    }
}
