//! Reference solutions (SPEC §7): a TPLHD of the problem's box evaluated over the workers,
//! cached under a hash of everything that determines its values.

use crate::dispatch::DispatchConfig;
use crate::grid::{run_grid, Design, GridError, GridPlan, Progress};
use crate::problem::{fnv1a, Problem, Qoi};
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

/// Finds a complete reference set for `problem` with `size` points: in the cache, then
/// among the shipped ones. The file name carries the hash of the settings, so a match is
/// a reference computed with exactly these settings.
pub fn find(cache: &Path, problem: &Problem, size: usize) -> Option<PathBuf> {
    let name = cached_path(cache, problem, size);
    let shipped = shipped_dir().join(name.file_name()?);
    [name, shipped]
        .into_iter()
        .find(|p| std::fs::read_to_string(p).is_ok_and(|t| t.lines().count() > size))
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
    let mut keep: Vec<&str> = vec!["id"];
    keep.extend(problem.vary.iter().map(|v| v.0.as_str()));
    keep.extend(["status", "sticking_time", "lle", "lle_uncertainty"]);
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
    cfg: DispatchConfig,
    worker_wait: Duration,
    progress: &mut dyn Progress,
) -> Result<ReferenceSet, ReferenceError> {
    let path = cached_path(cache, problem, size);
    std::fs::create_dir_all(cache).map_err(|e| ReferenceError::Invalid {
        path: cache.to_path_buf(),
        detail: e.to_string(),
    })?;
    let plan = plan(problem, size)?;
    run_grid(&plan, &path, ns, cfg, worker_wait, progress)?;
    load(&path, problem)
}

/// Loads a reference grid CSV (as written by `coordinator grid` or `reference`).
pub fn load(path: &Path, problem: &Problem) -> Result<ReferenceSet, ReferenceError> {
    let table = Table::read(path)?;
    let invalid = |detail: String| table.invalid(detail);
    let col = |name: &str| table.column(name);
    let xcols = problem
        .vary
        .iter()
        .map(|(n, _, _)| col(n.as_str()))
        .collect::<Result<Vec<_>, _>>()?;
    let ycol = col(match problem.qoi {
        Qoi::Lle => "lle",
        Qoi::StickingTime => "sticking_time",
    })?;
    let status = col("status")?;
    let id = col("id")?;
    let mut rows: Vec<(u64, Vec<f64>, f64)> = Vec::new();
    let mut failed = 0;
    for (i, l) in table.rows().enumerate() {
        let c: Vec<&str> = l.split(',').collect();
        if c.get(status) != Some(&"ok") {
            failed += 1;
            continue;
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
        let idv = num(id)? as u64;
        rows.push((idv, x, num(ycol)?));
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
    rows.sort_by_key(|r| r.0);
    Ok(ReferenceSet {
        x: rows.iter().map(|r| r.1.clone()).collect(),
        y: rows.iter().map(|r| r.2).collect(),
        path: path.to_path_buf(),
    })
}
