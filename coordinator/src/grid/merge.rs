//! `coordinator merge`: the outputs of a sharded grid (`grid --shard K/N` for every `K`)
//! into one output, as the unsharded run would have written it (rows by id), with the
//! settings record without the shard. Refused, naming the reason, unless the shards are
//! `1/N … N/N` of one plan (same settings record, same header) and each is complete.

use super::{settings_path, GridError, Shard};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What a merge wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MergeSummary {
    /// Shards merged.
    pub shards: usize,
    /// Rows written.
    pub rows: usize,
    /// Of which record a failure.
    pub failed: usize,
}

fn err(msg: impl Into<String>) -> GridError {
    GridError::Merge(msg.into())
}

/// One shard's settings record and rows.
struct ShardFile {
    path: PathBuf,
    shard: Shard,
    points: usize,
    settings: serde_json::Value,
    header: String,
    rows: Vec<(u64, String)>,
}

fn read_shard(path: &Path) -> Result<ShardFile, GridError> {
    if !path.is_file() {
        return Err(err(format!(
            "{}: {}",
            path.display(),
            if path.exists() {
                "not a regular file (a shard output CSV)"
            } else {
                "no such shard output"
            }
        )));
    }
    let side = settings_path(&crate::lock::canonical(path));
    let text = std::fs::read_to_string(&side).map_err(|e| {
        err(format!(
            "{}: {e} (a shard's settings record)",
            side.display()
        ))
    })?;
    let mut settings: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| err(format!("{}: {e}", side.display())))?;
    let obj = settings
        .as_object_mut()
        .ok_or_else(|| err(format!("{}: not a settings record", side.display())))?;
    let shard = obj
        .remove("shard")
        .and_then(|v| v.as_str().map(Shard::parse))
        .ok_or_else(|| {
            err(format!(
                "{} is not the output of a --shard run",
                path.display()
            ))
        })?
        .map_err(|e| err(format!("{}: shard {e}", side.display())))?;
    let points =
        obj.remove("points")
            .and_then(|v| v.as_u64())
            .ok_or_else(|| err(format!("{}: no point count", side.display())))? as usize;
    // The plan's fingerprint stays in `settings`, which all shards must share (it is not
    // written to the merged record, which is the unsharded run's).
    if !obj.contains_key("plan") {
        return Err(err(format!("{}: no plan fingerprint", side.display())));
    }
    let csv = std::fs::read_to_string(path).map_err(|e| err(format!("{}: {e}", path.display())))?;
    // A torn last line (no newline: its writer was killed mid-row) is not a row; the
    // completeness check then asks for the shard to be finished.
    let complete = if csv.ends_with('\n') {
        csv.len()
    } else {
        csv.rfind('\n').map_or(0, |i| i + 1)
    };
    let mut lines = csv[..complete].lines();
    let header = lines
        .next()
        .ok_or_else(|| err(format!("{}: empty", path.display())))?
        .to_owned();
    let mut rows = Vec::new();
    for (k, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let id: u64 = line
            .split(',')
            .next()
            .and_then(|c| c.parse().ok())
            .ok_or_else(|| err(format!("{}:{}: no id", path.display(), k + 2)))?;
        if !shard.contains(id as usize) || id as usize >= points {
            return Err(err(format!(
                "{}:{}: id {id} is not a point of shard {shard} of {points}",
                path.display(),
                k + 2
            )));
        }
        rows.push((id, line.to_owned()));
    }
    Ok(ShardFile {
        path: path.to_path_buf(),
        shard,
        points,
        settings,
        header,
        rows,
    })
}

/// Merges the shard outputs `shards` into `out` (which must not exist).
pub fn merge(shards: &[PathBuf], out: &Path) -> Result<MergeSummary, GridError> {
    if out.exists() || settings_path(out).exists() {
        return Err(err(format!(
            "{} exists: merge writes a new output",
            out.display()
        )));
    }
    // The shards are read (and every check below made) before the output is locked, so a
    // refused merge leaves nothing behind, not even a lock file.
    let files: Vec<ShardFile> = shards
        .iter()
        .map(|p| read_shard(p))
        .collect::<Result<_, _>>()?;
    let first = files.first().ok_or_else(|| err("no shard given"))?;
    let n = first.shard.count;
    let mut seen = vec![None::<&Path>; n];
    for f in &files {
        if f.shard.count != n || f.points != first.points {
            return Err(err(format!(
                "{} is shard {} of {} points, {} shard {} of {}",
                f.path.display(),
                f.shard,
                f.points,
                first.path.display(),
                first.shard,
                first.points
            )));
        }
        if f.settings != first.settings {
            return Err(err(format!(
                "{} and {} were computed with different settings",
                f.path.display(),
                first.path.display()
            )));
        }
        if f.header != first.header {
            return Err(err(format!(
                "{} and {} have different columns",
                f.path.display(),
                first.path.display()
            )));
        }
        if let Some(other) = seen[f.shard.index - 1].replace(&f.path) {
            return Err(err(format!(
                "shard {} is given twice: {} and {}",
                f.shard,
                other.display(),
                f.path.display()
            )));
        }
    }
    if let Some(k) = seen.iter().position(Option::is_none) {
        return Err(err(format!("shard {}/{n} is missing", k + 1)));
    }
    // Every row's result cells, and the coordinates of all rows against the plan's
    // fingerprint (the shards do not carry the plan itself): an edited coordinate, a row cut
    // short or a status outside the vocabulary is refused.
    let names: Vec<&str> = first
        .header
        .split(',')
        .skip(1)
        .take_while(|c| *c != "status")
        .collect();
    let columns = super::results::Columns::of_record(&first.settings);
    for f in &files {
        for (id, line) in &f.rows {
            let cells: Vec<&str> = line.split(',').collect();
            super::results::check_result_cells(&cells, names.len(), &columns)
                .map_err(|e| err(format!("{}: id {id}: {e}", f.path.display())))?;
        }
    }
    let mut rows: BTreeMap<u64, &str> = BTreeMap::new();
    for f in &files {
        let want = (0..f.points).filter(|&i| f.shard.contains(i)).count();
        for (id, line) in &f.rows {
            if rows.insert(*id, line).is_some() {
                return Err(err(format!("{}: id {id} twice", f.path.display())));
            }
        }
        let have = f.rows.len();
        if have != want {
            return Err(err(format!(
                "{} (shard {}) has {have} of its {want} points: finish it first (rerun its \
                 grid command)",
                f.path.display(),
                f.shard
            )));
        }
    }
    let mut coords = Vec::with_capacity(rows.len() * names.len());
    for (id, line) in &rows {
        for cell in line.split(',').skip(1).take(names.len()) {
            coords.push(
                cell.parse::<f64>()
                    .map_err(|_| err(format!("id {id}: coordinate {cell:?} is not a number")))?,
            );
        }
    }
    let plan = first.settings["plan"].as_str().unwrap_or_default();
    let got = format!(
        "{:016x}",
        super::results::fingerprint(&names, coords.into_iter())
    );
    if got != plan {
        return Err(err(format!(
            "the rows' coordinates are not those of the plan the shards were computed for \
             (fingerprint {got}, recorded {plan}): a row was edited or comes from another grid"
        )));
    }
    let status_col = first.header.split(',').position(|c| c == "status");
    let failed = rows
        .values()
        .filter(|l| status_col.and_then(|c| l.split(',').nth(c)) == Some("failed"))
        .count();
    let mut text = first.header.clone();
    text.push('\n');
    for line in rows.values() {
        text.push_str(line);
        text.push('\n');
    }
    let mut record = first.settings.clone();
    if let Some(o) = record.as_object_mut() {
        o.remove("plan");
    }
    let settings = serde_json::to_string_pretty(&record).map_err(|e| err(e.to_string()))? + "\n";
    // One writer of `out` at a time, as for any grid output.
    let _lock = crate::lock::OutputLock::acquire_file(out, ".lock")?;
    let out = &crate::lock::canonical(out);
    if out.exists() || settings_path(out).exists() {
        return Err(err(format!(
            "{} exists: merge writes a new output",
            out.display()
        )));
    }
    // The rows first: a settings record alone would block every later merge.
    worker::cli::write_atomic(out, text.as_bytes())
        .map_err(|e| err(format!("{}: {e:#}", out.display())))?;
    worker::cli::write_atomic(&settings_path(out), settings.as_bytes())
        .map_err(|e| err(format!("{}: {e:#}", settings_path(out).display())))?;
    Ok(MergeSummary {
        shards: n,
        rows: rows.len(),
        failed,
    })
}
