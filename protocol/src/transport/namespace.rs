//! Namespace housekeeping: each study's own iceoryx2 prefix and root directory, the owner
//! file its coordinator holds locked, and the removal of what crashed runs left behind.

use super::*;

/// Default base directory of the namespaces' iceoryx2 roots.
pub fn default_root() -> PathBuf {
    std::env::temp_dir().join("stickslip-iox2")
}

/// The default study id of a run of process `pid` (unique per run; see
/// [`remove_orphaned_namespaces`]).
pub fn default_study_id(pid: u32) -> String {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() % 100_000_000);
    format!("s{pid}-{t}")
}

/// The owner file of a study's namespace: `<root_base>/<study>.owner`, locked (an OS file
/// lock) by the coordinator for as long as it runs.
pub fn owner_path(root_base: &StdPath, study: &str) -> PathBuf {
    root_base.join(format!("{study}.owner"))
}

/// Whether a coordinator holds the owner lock of `study`: `Some(true)` held, `Some(false)`
/// an owner file nobody holds (its coordinator ended, however it ended), `None` no owner
/// file. A file lock does not depend on process ids, so a coordinator in another PID
/// namespace sharing the files counts as alive.
fn owner_alive(root_base: &StdPath, study: &str) -> Option<bool> {
    let f = std::fs::File::open(owner_path(root_base, study)).ok()?;
    match f.try_lock() {
        Ok(()) => Some(false),
        Err(std::fs::TryLockError::WouldBlock) => Some(true),
        Err(std::fs::TryLockError::Error(_)) => None,
    }
}

/// Removes what crashed runs left behind: shared memory and root directories of namespaces
/// older than a minute (their workers exit within seconds of the coordinator) whose
/// coordinator is gone. A namespace with an owner file is gone when nobody holds its lock
/// (any study id); one without (older runs) only for default ids (`s<pid>-<time>`) whose
/// process no longer exists. Returns the number of namespaces removed.
pub fn remove_orphaned_namespaces(root_base: &StdPath) -> usize {
    let pid_gone = |study: &str| -> bool {
        let Some(rest) = study.strip_prefix('s') else {
            return false;
        };
        let Some((pid, t)) = rest.split_once('-') else {
            return false;
        };
        if pid.is_empty()
            || !pid.bytes().all(|b| b.is_ascii_digit())
            || t.is_empty()
            || !t.bytes().all(|b| b.is_ascii_digit())
        {
            return false;
        }
        !StdPath::new(&format!("/proc/{pid}")).exists()
    };
    let owner_gone = |study: &str| -> bool {
        match owner_alive(root_base, study) {
            Some(alive) => !alive,
            None => pid_gone(study),
        }
    };
    let old = |p: &StdPath| {
        std::fs::metadata(p)
            .and_then(|m| m.modified())
            .ok()
            .and_then(|m| m.elapsed().ok())
            .is_some_and(|e| e > Duration::from_secs(60))
    };
    let mut studies = std::collections::BTreeSet::new();
    if let Ok(dir) = std::fs::read_dir("/dev/shm") {
        for e in dir.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(rest) = name.strip_prefix("ss_") {
                if let Some((study, _)) = rest.split_once('_') {
                    if owner_gone(study) && old(&e.path()) {
                        studies.insert(study.to_owned());
                    }
                }
            }
        }
    }
    if let Ok(dir) = std::fs::read_dir(root_base) {
        for e in dir.flatten() {
            let study = e.file_name().to_string_lossy().into_owned();
            // Owner files are not namespaces.
            let study = match study.strip_suffix(".owner") {
                Some(s) => s.to_owned(),
                None => study,
            };
            if owner_gone(&study) && old(&e.path()) {
                studies.insert(study);
            }
        }
    }
    for study in &studies {
        if let Ok(ns) = Namespace::new(study, root_base) {
            ns.remove_leftovers();
            let _ = std::fs::remove_file(owner_path(root_base, study));
        }
    }
    studies.len()
}

/// An isolated iceoryx2 namespace for one study.
#[derive(Debug, Clone)]
pub struct Namespace {
    study: String,
    root_base: PathBuf,
    root: PathBuf,
    config: Config,
}

impl Namespace {
    /// The namespace of study `study`, with its iceoryx2 root directory under `root_base`.
    pub fn new(study: &str, root_base: &StdPath) -> Result<Self, TransportError> {
        Self::check_study_id(study)?;
        let root = root_base.join(study);
        let mut config = Config::default();
        config.global.prefix = try_iox!(
            FileName::new(Self::prefix_of(study).as_bytes()),
            "namespace prefix"
        );
        let bad_root = |detail: String| TransportError::Root {
            path: root_base.to_path_buf(),
            detail,
        };
        let mut root_str = match root.to_str() {
            Some(r) => r.to_owned(),
            None => {
                return Err(bad_root(
                    "not valid UTF-8, which iceoryx2's paths must be: choose another --root".into(),
                ))
            }
        };
        if root_base.exists() && !root_base.is_dir() {
            return Err(bad_root("exists and is not a directory".into()));
        }
        root_str.push('/');
        let root_path = Path::new(root_str.as_bytes()).map_err(|e| {
            bad_root(format!(
                "not a path iceoryx2 accepts ({e:?}: at most a few hundred bytes, without \
                     control characters or any of < > : \" | ? * \\)"
            ))
        })?;
        config.global.set_root_path(&root_path);
        Ok(Self {
            study: study.to_owned(),
            root_base: root_base.to_path_buf(),
            root,
            config,
        })
    }

    /// Checks a study id: 1-32 characters of `[A-Za-z0-9_-]` (it names files and key
    /// expressions).
    pub fn check_study_id(study: &str) -> Result<(), TransportError> {
        let ok = !study.is_empty()
            && study.len() <= 32
            && study
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
        if ok {
            Ok(())
        } else {
            Err(TransportError::InvalidStudyId {
                id: study.to_owned(),
            })
        }
    }

    fn prefix_of(study: &str) -> String {
        format!("ss_{study}_")
    }

    /// The study id.
    pub fn study(&self) -> &str {
        &self.study
    }

    /// The base directory given to [`Namespace::new`].
    pub fn root_base(&self) -> &StdPath {
        &self.root_base
    }

    /// The iceoryx2 configuration of this namespace.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Whether a coordinator holds this namespace's owner lock (`None`: no owner file).
    pub fn owner_alive(&self) -> Option<bool> {
        owner_alive(&self.root_base, &self.study)
    }

    /// Removes what the namespace leaves behind once every process of the study has ended:
    /// its root directory and its shared-memory files. Never call it while a process of the
    /// study may still run.
    pub fn remove_leftovers(&self) {
        let _ = std::fs::remove_dir_all(&self.root);
        let _ = std::fs::remove_file(owner_path(&self.root_base, &self.study));
        let prefix = Self::prefix_of(&self.study);
        if let Ok(dir) = std::fs::read_dir("/dev/shm") {
            for e in dir.flatten() {
                if e.file_name().to_string_lossy().starts_with(&prefix) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }

    pub(super) fn task_service(&self, worker: u32) -> String {
        format!("{}/w{worker}/task", self.study)
    }

    pub(super) fn results_service(&self) -> String {
        format!("{}/results", self.study)
    }

    pub(super) fn node(&self, name: &str) -> Result<Node<ipc::Service>, TransportError> {
        // Our handlers replace iceoryx2's (which keep only the last signal): the waits
        // check `crate::signals`, not the node.
        crate::signals::install().map_err(|e| TransportError::Iceoryx {
            what: "signal handlers".into(),
            detail: e.to_string(),
        })?;
        let name = try_iox!(NodeName::new(name), "node name");
        Ok(try_iox!(
            NodeBuilder::new()
                .name(&name)
                .config(&self.config)
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<ipc::Service>(),
            "creating node"
        ))
    }

    /// Names of this namespace's nodes with their liveness (`true`: alive, `false`: dead
    /// and not yet cleaned up).
    pub fn nodes(&self) -> Vec<(String, bool)> {
        let mut out = Vec::new();
        let _ = Node::<ipc::Service>::list(&self.config, |state| {
            match &state {
                NodeState::Alive(v) => {
                    if let Some(d) = v.details() {
                        out.push((d.name().as_str().to_owned(), true));
                    }
                }
                NodeState::Dead(v) => {
                    if let Some(d) = v.details() {
                        out.push((d.name().as_str().to_owned(), false));
                    }
                }
                _ => {}
            }
            CallbackProgression::Continue
        });
        out
    }

    /// Liveness of the nodes of this namespace whose name is `name`: `(alive, dead)` counts.
    pub fn node_liveness(&self, name: &str) -> (usize, usize) {
        let nodes = self.nodes();
        let alive = nodes.iter().filter(|(n, a)| *a && n == name).count();
        let dead = nodes.iter().filter(|(n, a)| !*a && n == name).count();
        (alive, dead)
    }
}
