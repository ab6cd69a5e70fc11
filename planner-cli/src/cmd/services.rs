//! The demo's planner server, simulated controller and executor, each on a thread of this
//! process.
//!
//! They talk iceoryx2 exactly as they do in their own processes (`planner serve`,
//! `gripper-bridge sim`, `gripper-bridge executor`): the demo's clients reach them over
//! shared memory,
//! so the demo shows the real path of a request. Dropping a [`Service`] stops its loop
//! and joins its thread, so no path out of the demo leaves one running.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::{anyhow, Context, Result};
use gripper_bridge::bridge::ExecOptions;
use gripper_bridge::service::ServiceOptions;
use gripper_bridge::sim_process::{serve, SimProcessOptions, SimSignals};
use gripper_sim::geometry::ObjectModel;
use gripper_sim::sim::{SimMotion, SimOptions, World};
use gripper_sim::simcore::{FaultPlan, SimCore};
use planner_core::graph_file::Graph;
use planner_server::server::{PlannerServer, ServerConfig, ServerControl};
use schemas::ipc::Pose;

/// How long a service may take to come up.
const READY: Duration = Duration::from_secs(30);

/// A loop running on its own thread until told to stop.
pub struct Service {
    name: &'static str,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<()>>>,
}

impl Service {
    /// The flag that stops the loop when set (for a signal handler to set too).
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        self.stop.clone()
    }

    /// Stops the loop and waits for its thread; what it failed with, if it did.
    pub fn stop(mut self) -> Result<()> {
        self.halt()
    }

    fn halt(&mut self) -> Result<()> {
        self.stop.store(true, Ordering::SeqCst);
        match self.thread.take().map(JoinHandle::join) {
            None => Ok(()),
            Some(Ok(r)) => r.with_context(|| format!("the {} failed", self.name)),
            Some(Err(_)) => Err(anyhow!("the {} panicked", self.name)),
        }
    }
}

impl Drop for Service {
    fn drop(&mut self) {
        let _ = self.halt();
    }
}

/// Spawns `body` on a thread; it calls `ready` once it serves. Returns when it does, or
/// with its error if it stops first.
fn spawn(
    name: &'static str,
    stop: Arc<AtomicBool>,
    body: impl FnOnce(&mut dyn FnMut()) -> Result<()> + Send + 'static,
) -> Result<Service> {
    let (tx, rx) = mpsc::channel();
    let thread = std::thread::Builder::new()
        .name(name.replace(' ', "-"))
        .spawn(move || {
            let mut ready = || {
                let _ = tx.send(());
            };
            body(&mut ready)
        })
        .with_context(|| format!("cannot start the {name} thread"))?;
    let mut service = Service {
        name,
        stop,
        thread: Some(thread),
    };
    match rx.recv_timeout(READY) {
        Ok(()) => Ok(service),
        // The sender is gone: the body returned before it was ready.
        Err(mpsc::RecvTimeoutError::Disconnected) => {
            service.halt()?;
            Err(anyhow!("the {name} stopped during start-up"))
        }
        Err(mpsc::RecvTimeoutError::Timeout) => {
            Err(anyhow!("the {name} did not come up within {READY:?}"))
        }
    }
}

/// The planner server on `service`, serving `graph`.
pub fn planner(graph: PathBuf, service: String) -> Result<Service> {
    let control = ServerControl::default();
    spawn("planner server", control.shutdown.clone(), move |ready| {
        let server = PlannerServer::start(ServerConfig::new(graph, service))?;
        ready();
        server.run(&control);
        Ok(())
    })
}

/// The simulated controller `controller`, for the object and gripper of `graph`, moving
/// `time_scale` real seconds per nominal second and logging every command to `log`; with
/// `object`, the object starts lying on the plate at that pose, jaw open and no pin set
/// (as `gripper-bridge sim --object-pose` does).
pub fn simulator(
    graph: &Graph,
    controller: String,
    time_scale: f64,
    log: PathBuf,
    object: Option<Pose>,
) -> Result<Service> {
    let model = ObjectModel::from_meta(&graph.meta().object)
        .context("the graph's object is not a valid mesh")?;
    let gripper = graph.meta().gripper.clone();
    let log_file = std::fs::File::create(&log)
        .with_context(|| format!("cannot create the simulator log {}", log.display()))?;
    let opts = SimOptions::for_gripper(&gripper);
    let mut world = World::new(model, gripper, opts);
    if let Some(pose) = object {
        let jaw = world.jaw();
        world
            .execute(&SimMotion::Place {
                pose,
                jaw,
                pins: Vec::new(),
            })
            .map_err(|f| anyhow!("the object cannot lie at {pose:?}: {}", f.message))?;
    }
    let core = SimCore::new(
        world,
        FaultPlan::default(),
        Some(Box::new(log_file)),
        time_scale,
    );
    let signals = SimSignals::default();
    let popts = SimProcessOptions {
        controller,
        time_scale,
        state_period: Duration::from_millis(10),
    };
    spawn(
        "simulated controller",
        signals.shutdown.clone(),
        move |ready| {
            serve(core, &popts, &signals, ready)?;
            Ok(())
        },
    )
}

/// The executor `name` (as `gripper-bridge executor` serves it), running goals planned by
/// the server on `planner` on the controller `controller`.
pub fn executor(
    name: String,
    planner: String,
    controller: String,
    graph: PathBuf,
    exec: ExecOptions,
) -> Result<Service> {
    let stop = Arc::new(AtomicBool::new(false));
    let shutdown = stop.clone();
    spawn("executor", stop, move |ready| {
        let opts = ServiceOptions {
            name,
            planner,
            controller,
            graph: Some(graph),
            exec,
        };
        gripper_bridge::service::serve(&opts, shutdown, ready)?;
        Ok(())
    })
}
