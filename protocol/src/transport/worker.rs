//! The worker's ends of the bus: [`WorkerBus`] (the control thread) and [`ResultSender`]
//! (the evaluation thread, opened from a [`ResultLink`]), each over iceoryx2 or zenoh.

use super::{
    remote, termination, Kind, Namespace, Receiver, RemoteOptions, Sender, TransportError, Wake,
    COORDINATOR_NODE, MAX_WORKERS,
};
use crate::messages::Message;
use crate::transport::FrameError;
use iceoryx2::prelude::*;
use std::time::Duration;

/// A worker's control end: receives tasks, sends hellos and heartbeats.
pub struct WorkerBus {
    inner: WorkerSide,
}

// One per worker process (or thread), made once: the size of the local variant is harmless.
#[allow(clippy::large_enum_variant)]
enum WorkerSide {
    Local {
        ns: Namespace,
        index: u32,
        /// Owns the ports below (termination is `crate::signals`' to tell, not the node's).
        _node: Node<ipc::Service>,
        tasks: Receiver,
        results: Sender,
    },
    Remote(remote::RemoteWorker),
}

impl WorkerBus {
    /// Opens worker `index`'s ports (task receiver, results sender).
    pub fn open(ns: &Namespace, index: u32) -> Result<Self, TransportError> {
        if index as usize >= MAX_WORKERS {
            return Err(TransportError::WorkerIndex { index });
        }
        let node = ns.node(&format!("worker-{index}"))?;
        // The task channel has one subscriber: a second worker of the same index is refused.
        let tasks =
            Receiver::open(&node, &ns.task_service(index), Kind::Task).map_err(|e| match e {
                TransportError::Iceoryx { ref detail, .. }
                    if detail.contains("ExceedsMaxSupportedSubscribers") =>
                {
                    TransportError::IndexInUse {
                        index,
                        study: ns.study().to_owned(),
                    }
                }
                other => other,
            })?;
        let results = Sender::open(&node, &ns.results_service(), Kind::Results)?;
        Ok(Self {
            inner: WorkerSide::Local {
                ns: ns.clone(),
                index,
                _node: node,
                tasks,
                results,
            },
        })
    }

    /// Joins study `study` of the coordinator listening at `opts.endpoint` (needs the
    /// feature `zenoh`); retries the connection for up to `connect_timeout`.
    pub fn connect(
        opts: &RemoteOptions,
        study: &str,
        connect_timeout: Duration,
    ) -> Result<Self, TransportError> {
        Namespace::check_study_id(study)?;
        Ok(Self {
            inner: WorkerSide::Remote(remote::RemoteWorker::connect(opts, study, connect_timeout)?),
        })
    }

    /// The iceoryx2 namespace of a local worker; `None` for a remote one.
    pub fn namespace(&self) -> Option<&Namespace> {
        match &self.inner {
            WorkerSide::Local { ns, .. } => Some(ns),
            WorkerSide::Remote(_) => None,
        }
    }

    /// How this worker is known in logs: `local <index>` or `remote <zenoh session id>`.
    pub fn label(&self) -> String {
        match &self.inner {
            WorkerSide::Local { index, .. } => format!("local {index}"),
            WorkerSide::Remote(r) => format!("remote {}", r.id()),
        }
    }

    /// What another thread needs to open its own sender of results.
    #[cfg_attr(not(feature = "zenoh"), allow(unreachable_code))]
    pub fn result_link(&self) -> ResultLink {
        match &self.inner {
            WorkerSide::Local { ns, index, .. } => ResultLink(LinkSide::Local {
                ns: ns.clone(),
                index: *index,
            }),
            WorkerSide::Remote(r) => ResultLink(LinkSide::Remote(r.sender())),
        }
    }

    /// Sends a message to the coordinator.
    pub fn send(&self, msg: &Message) -> Result<(), TransportError> {
        match &self.inner {
            WorkerSide::Local { results, .. } => results.send(msg),
            WorkerSide::Remote(r) => r.send(msg),
        }
    }

    /// Blocks until a task may be waiting or `timeout` passes.
    pub fn wait(&self, timeout: Duration) -> Result<Wake, TransportError> {
        match &self.inner {
            WorkerSide::Local { tasks, .. } => {
                if termination() == Wake::Terminate {
                    return Ok(Wake::Terminate);
                }
                tasks.wait(timeout)?;
                Ok(termination())
            }
            WorkerSide::Remote(r) => r.wait(timeout),
        }
    }

    /// Hands every pending frame from the coordinator to `f`.
    pub fn drain(
        &self,
        mut f: impl FnMut(Result<Message, FrameError>),
    ) -> Result<(), TransportError> {
        match &self.inner {
            WorkerSide::Local { tasks, .. } => tasks.drain(&mut f),
            WorkerSide::Remote(r) => r.drain(&mut f),
        }
    }

    /// Whether the coordinator was there and is gone for good: a remote worker's
    /// coordinator session ended (a local worker goes by [`WorkerBus::coordinator_alive`]).
    pub fn coordinator_gone(&self) -> bool {
        match &self.inner {
            WorkerSide::Local { .. } => false,
            WorkerSide::Remote(r) => r.coordinator_gone(),
        }
    }

    /// Whether the coordinator is alive: its iceoryx2 node, or its zenoh liveliness token.
    pub fn coordinator_alive(&self) -> bool {
        match &self.inner {
            WorkerSide::Local { ns, .. } => ns.node_liveness(COORDINATOR_NODE).0 > 0,
            WorkerSide::Remote(r) => r.coordinator_alive(),
        }
    }
}

/// What a worker's evaluation thread needs to open its [`ResultSender`] (`Send`, unlike the
/// iceoryx2 ports themselves).
pub struct ResultLink(LinkSide);

// One per worker process (or thread), made once: the size of the local variant is harmless.
#[allow(clippy::large_enum_variant)]
enum LinkSide {
    Local { ns: Namespace, index: u32 },
    Remote(remote::RemoteSender),
}

impl ResultLink {
    /// Opens the sender; call it on the thread that will use it.
    pub fn open(self) -> Result<ResultSender, TransportError> {
        match self.0 {
            LinkSide::Local { ns, index } => ResultSender::open(&ns, index),
            LinkSide::Remote(r) => Ok(ResultSender(SenderSide::Remote(r))),
        }
    }
}

/// A sender of results from another thread of a worker (its own node and publisher, since
/// iceoryx2 ports are not `Send`).
pub struct ResultSender(SenderSide);

// One per worker process (or thread), made once: the size of the local variant is harmless.
#[allow(clippy::large_enum_variant)]
enum SenderSide {
    Local {
        _node: Node<ipc::Service>,
        results: Sender,
    },
    Remote(remote::RemoteSender),
}

impl ResultSender {
    /// Opens a results publisher for worker `index`'s evaluation thread.
    pub fn open(ns: &Namespace, index: u32) -> Result<Self, TransportError> {
        let node = ns.node(&format!("worker-{index}-eval"))?;
        let results = Sender::open(&node, &ns.results_service(), Kind::Results)?;
        Ok(Self(SenderSide::Local {
            _node: node,
            results,
        }))
    }

    /// Sends a message to the coordinator.
    pub fn send(&self, msg: &Message) -> Result<(), TransportError> {
        match &self.0 {
            SenderSide::Local { results, .. } => results.send(msg),
            SenderSide::Remote(r) => r.send(msg),
        }
    }
}
