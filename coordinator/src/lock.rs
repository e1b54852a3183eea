//! Exclusive advisory locks on the outputs a process writes (a study folder, a grid CSV), so
//! that a second writer is refused, naming the holder, instead of interleaving its rows with
//! the first one's.
//!
//! The lock is an OS file lock (`flock`-style, [`std::fs::File::try_lock`]) on a small lock
//! file that also records who holds it. The OS drops the lock when the holder exits, however
//! it exits (a SIGKILL included), so a stale lock file never blocks a rerun; the file itself
//! is left in place (removing it would let a third process lock a fresh file while a second
//! still holds the old one).

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Why an output could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process holds the lock.
    #[error(
        "{output} is being written by another process ({holder}); wait for it to finish, \
         stop it, or choose another output"
    )]
    Held {
        /// The locked output.
        output: PathBuf,
        /// What the holder wrote into the lock file.
        holder: String,
    },
    /// The lock file could not be opened or written.
    #[error("lock file {path}: {source}")]
    Io {
        /// The lock file.
        path: PathBuf,
        /// OS error.
        source: std::io::Error,
    },
}

/// An exclusive lock, held until dropped.
#[derive(Debug)]
pub struct OutputLock {
    _file: File,
    /// The output file itself, once [`OutputLock::hold`] locked it: its inode is its
    /// identity, so a hard link (another name, another lock file) finds it locked.
    _data: Option<File>,
    path: PathBuf,
}

/// The identity of an output path: canonical (symbolic links, `.` and `..` resolved) when
/// it exists; otherwise its canonical parent joined with its name (the path itself if even
/// the parent does not exist, which the open then reports). Locks and records beside an
/// output are keyed by it, so that two names of one file share them.
pub fn canonical(path: &Path) -> PathBuf {
    canonical_within(path, 40)
}

fn canonical_within(path: &Path, links: usize) -> PathBuf {
    if let Ok(c) = std::fs::canonicalize(path) {
        return c;
    }
    // A dangling symbolic link: the identity is that of its (future) target.
    if links > 0 {
        if let Ok(target) = std::fs::read_link(path) {
            let base = path.parent().unwrap_or(Path::new("."));
            return canonical_within(&base.join(target), links - 1);
        }
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    match (std::fs::canonicalize(parent), path.file_name()) {
        (Ok(dir), Some(name)) => dir.join(name),
        _ => path.to_path_buf(),
    }
}

impl OutputLock {
    /// Locks `output` through the lock file `lock_path`, recording this process (PID and
    /// command line) in it; fails at once if another process holds it.
    pub fn acquire(output: &Path, lock_path: &Path) -> Result<Self, LockError> {
        let io = |source| LockError::Io {
            path: lock_path.to_path_buf(),
            source,
        };
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(lock_path)
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                return Err(LockError::Held {
                    output: output.to_path_buf(),
                    holder: if holder.is_empty() {
                        "a process that has not yet recorded itself".into()
                    } else {
                        holder.to_owned()
                    },
                });
            }
            Err(TryLockError::Error(e)) => return Err(io(e)),
        }
        let command = recorded_command_line();
        file.set_len(0).map_err(io)?;
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        writeln!(
            file,
            "pid {} on {}: {}",
            std::process::id(),
            hostname(),
            command
        )
        .map_err(io)?;
        file.flush().map_err(io)?;
        Ok(Self {
            _file: file,
            _data: None,
            path: lock_path.to_path_buf(),
        })
    }

    /// [`OutputLock::acquire`] for an output file: the lock file beside its canonical path
    /// (`<canonical><lock_suffix>`), so that a symbolic link to the output finds the same
    /// lock. The writer then locks the file itself with [`OutputLock::hold`] once it has it
    /// open, so that a hard link (another name, another lock file) finds its inode locked.
    pub fn acquire_file(output: &Path, lock_suffix: &str) -> Result<Self, LockError> {
        let output = canonical(output);
        let mut lock_path = output.clone().into_os_string();
        lock_path.push(lock_suffix);
        Self::acquire(&output, Path::new(&lock_path))
    }

    /// Also locks the file at `output` itself (`flock` on its inode, through a descriptor
    /// of its own), refused if another process holds it: the writer of a hard link to it.
    /// Replaces an inode held before (a file rewritten and renamed into place).
    pub fn hold(&mut self, output: &Path) -> Result<(), LockError> {
        let io = |source| LockError::Io {
            path: output.to_path_buf(),
            source,
        };
        let data = File::open(output).map_err(io)?;
        match data.try_lock() {
            Ok(()) => {
                self._data = Some(data);
                Ok(())
            }
            Err(TryLockError::WouldBlock) => Err(LockError::Held {
                output: output.to_path_buf(),
                holder: "a process that writes it under another name (a hard link)".into(),
            }),
            Err(TryLockError::Error(e)) => Err(io(e)),
        }
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// This process's command line as files record it, with the value of `--token` (a shared
/// secret) replaced by `***`.
pub fn recorded_command_line() -> String {
    // `args_os`: `std::env::args` panics on an argument that is not UTF-8 (a file name).
    redact_token(std::env::args_os().map(|a| a.to_string_lossy().into_owned())).join(" ")
}

fn redact_token(args: impl IntoIterator<Item = String>) -> Vec<String> {
    let mut out = Vec::new();
    let mut hide_next = false;
    for a in args {
        if hide_next {
            out.push("***".into());
            hide_next = false;
        } else if a == "--token" {
            out.push(a);
            hide_next = true;
        } else if a.starts_with("--token=") {
            out.push("--token=***".into());
        } else {
            out.push(a);
        }
    }
    out
}

/// This host's name (for records and messages).
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_owned())
        .unwrap_or_else(|_| "this host".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recorded_command_lines_hide_the_token() {
        let args = [
            "coordinator",
            "grid",
            "--token",
            "s3cret",
            "--listen",
            "tcp/h:1",
            "--token=x",
        ]
        .map(String::from);
        let r = redact_token(args).join(" ");
        assert_eq!(
            r,
            "coordinator grid --token *** --listen tcp/h:1 --token=***"
        );
    }

    #[test]
    fn a_second_holder_is_refused_until_the_first_drops() {
        let dir = std::env::temp_dir().join(format!("stickslip-lock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("out.csv");
        let lock = dir.join("out.csv.lock");
        let first = OutputLock::acquire(&out, &lock).unwrap();
        let err = OutputLock::acquire(&out, &lock).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("being written by another process")
                && msg.contains(&format!("pid {}", std::process::id())),
            "{msg}"
        );
        drop(first);
        let again = OutputLock::acquire(&out, &lock).unwrap();
        assert_eq!(again.path(), lock);
        drop(again);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
