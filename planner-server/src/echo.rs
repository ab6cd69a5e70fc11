//! The raw IPC baseline: a service with the planner's exact message types whose server
//! answers every request with `echo_len` steps and no computation.
//!
//! The load test sends the echo service the same requests, from the same client code, and
//! asks for as many steps as the planner's answer to the same pair has: the difference
//! between the two latency distributions is what planning (and validating) costs on top
//! of shared-memory transport. It waits for requests as the planner does (polling, then
//! blocking with the wake-up protocol of [`crate::wake`]), so that a paced load test
//! compares like with like.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use schemas::ipc::{PlanStep, ReplyHeader, Status, MAX_REPLY_CONFIGS, PROTOCOL_VERSION};
use thiserror::Error;

use crate::transport;
use crate::wake::{self, ServerIdle, ServerWake, IDLE_WAIT};

/// Why the echo server could not start.
#[derive(Debug, Error)]
pub enum EchoError {
    /// iceoryx2 refused to set up the node, service or port.
    #[error("echo service `{service}`: {reason}")]
    Setup {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// The echo thread ended before it was ready.
    #[error("echo service `{0}`: the server thread died during start-up")]
    Died(String),
}

/// A running echo server (on its own thread, with its own node). Stops when dropped.
pub struct EchoServer {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<u64>>,
    service: String,
}

impl EchoServer {
    /// Starts an echo server on `service` and returns once it accepts requests.
    pub fn spawn(service: &str) -> Result<EchoServer, EchoError> {
        EchoServer::spawn_with(service, IDLE_WAIT)
    }

    /// [`EchoServer::spawn`] with the longest the idle server blocks at a time. Requests
    /// (and [`EchoServer::stop`]) wake it whatever this is; a test sets it long so that a
    /// lost wake-up shows as a request that times out.
    pub fn spawn_with(service: &str, idle_wait: Duration) -> Result<EchoServer, EchoError> {
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
        let thread = {
            let stop = stop.clone();
            let name = service.to_string();
            std::thread::Builder::new()
                .name("echo-server".into())
                .spawn(move || run_echo(&name, &stop, idle_wait, ready_tx))
                .map_err(|e| EchoError::Setup {
                    service: service.to_string(),
                    reason: e.to_string(),
                })?
        };
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(EchoServer {
                stop,
                thread: Some(thread),
                service: service.to_string(),
            }),
            Ok(Err(reason)) => {
                let _ = thread.join();
                Err(EchoError::Setup {
                    service: service.to_string(),
                    reason,
                })
            }
            Err(_) => {
                let _ = thread.join();
                Err(EchoError::Died(service.to_string()))
            }
        }
    }

    /// The service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Stops the server and returns how many requests it answered.
    pub fn stop(mut self) -> u64 {
        self.shutdown()
    }

    fn shutdown(&mut self) -> u64 {
        self.stop.store(true, Ordering::SeqCst);
        if self.thread.is_some() {
            // Wakes the thread if it blocks (the flag is looked at after every wake-up). If
            // the notification cannot be sent, the thread still notices within its idle
            // wait.
            if let Err(e) = wake::wake_server(&self.service) {
                tracing::debug!(error = %e, "could not wake the echo server to stop it");
            }
        }
        self.thread.take().map_or(0, |t| t.join().unwrap_or(0))
    }
}

impl Drop for EchoServer {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn run_echo(
    service: &str,
    stop: &AtomicBool,
    idle_wait: Duration,
    ready: mpsc::Sender<Result<(), String>>,
) -> u64 {
    let setup = || -> Result<_, String> {
        let name = transport::service_name(service)?;
        let node = transport::create_node("planner-echo")?;
        node.try_cleanup_dead_nodes();
        let svc = transport::create_service(&node, &name)
            .map_err(|e| format!("cannot open or create the service: {e:?}"))?;
        let wake = ServerWake::create(&node, service).map_err(|e| e.to_string())?;
        let port = transport::create_server_port(&svc)?;
        Ok((port, wake, svc, node))
    };
    let (port, wake, _svc, _node) = match setup() {
        Ok(v) => v,
        Err(reason) => {
            let _ = ready.send(Err(reason));
            return 0;
        }
    };
    let _ = ready.send(Ok(()));
    let mut answered = 0u64;
    let mut idle = ServerIdle::new();
    // Reused so that the echo does no per-request allocation, like the planner.
    let mut steps: Vec<PlanStep> = Vec::new();
    // Same batching as the planner (see `server.rs`): take every waiting request, then
    // answer them in order, so that the baseline schedules clients the same way.
    let mut queue = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        while let Ok(Some(active)) = port.receive() {
            queue.push(active);
        }
        if queue.is_empty() {
            // The planner's policy (see `server.rs`): poll for a millisecond, then block.
            idle.idle(&wake, &port, idle_wait, true, || {
                stop.load(Ordering::Relaxed)
            });
            continue;
        }
        idle.busy();
        for active in queue.drain(..) {
            let wire = *active.payload();
            // One reply's worth at most, like the planner.
            let n = (wire.echo_len as usize).min(MAX_REPLY_CONFIGS);
            if steps.len() < n {
                steps.resize(n, PlanStep::default());
            }
            for (i, s) in steps[..n].iter_mut().enumerate() {
                s.id = i as u32;
            }
            let header = ReplyHeader {
                version: PROTOCOL_VERSION,
                status: Status::Ok as u32,
                request_id: wire.request_id,
                kind: wire.kind,
                steps: n.saturating_sub(1) as u32,
                total: n as u32,
                ..ReplyHeader::default()
            };
            if let Ok(mut reply) = active.loan_slice_uninit(n) {
                *reply.user_header_mut() = header;
                let _ = reply.write_from_slice(&steps[..n]).send();
            }
            wake.replied(active.user_header());
            answered += 1;
        }
        wake.hand_over();
    }
    wake.wake_all_clients();
    // Ports before the service before the node.
    drop(port);
    drop(wake);
    answered
}
