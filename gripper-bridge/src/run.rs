//! One plan, asked of the planner service and executed on a controller: what
//! `gripper-bridge run` does, as a function other programs (the demo) call in process.
//!
//! The steps: connect to the planner, open the graph it serves (to know the object and
//! the gripper), connect to the controller and wait for its first state report, ask for
//! the plan (or read it back from a state file to resume), execute it with the
//! [`Executor`], and record progress after every step when asked to.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use gripper_sim::geometry::ObjectModel;
use planner_core::graph_file::Graph;
use planner_core::Gripper;
use planner_server::client::{ClientError, PlannerClient, ServerInfo};
use schemas::ipc::{self, Goal};
use thiserror::Error;

use crate::bridge::{Event, ExecOptions, Executor, PlanContext, RunRecord, RunReport};
use crate::transport::IpcController;

/// What to run.
#[derive(Clone, Debug)]
pub enum Start {
    /// A new plan between two configurations; `completed` steps count as done already
    /// (the controller holds the object at that step's configuration).
    Plan {
        /// Start configuration id.
        from: u32,
        /// Goal configuration id.
        to: u32,
        /// Steps already done (0 for a fresh run).
        completed: usize,
    },
    /// The plan and progress recorded in a state file.
    Resume(PathBuf),
}

/// How to run it.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// The planner service.
    pub service: String,
    /// The controller name.
    pub controller: String,
    /// The graph file (default: the one the server says it serves).
    pub graph: Option<PathBuf>,
    /// Where to record progress (a resumed run records into the file it resumed from
    /// unless this says otherwise).
    pub state_file: Option<PathBuf>,
    /// Place the object at the start even if the simulated controller holds it.
    pub place: bool,
    /// Added to every command's deadline.
    pub ack_timeout: Duration,
    /// Without a state report for this long the controller counts as lost.
    pub heartbeat_timeout: Duration,
    /// How long to wait for the planner and the controller.
    pub connect_timeout: Duration,
    /// Once set, the run stops in the safe state ([`Executor::set_cancel`]);
    /// `gripper-bridge run` sets it on SIGINT/SIGTERM.
    pub cancel: Option<Arc<AtomicBool>>,
}

/// A finished run (succeeded or failed: see [`RunReport::failure`]).
#[derive(Debug)]
pub struct RunOutcome {
    /// Start configuration.
    pub from: u32,
    /// Goal configuration.
    pub to: u32,
    /// The plan's configuration ids.
    pub path: Vec<u32>,
    /// Milliseconds spent connecting before the plan request.
    pub setup_ms: f64,
    /// Microseconds of the plan request.
    pub plan_us: f64,
    /// What the executor did.
    pub report: RunReport,
}

/// Why a run could not start, or its progress could not be recorded.
#[derive(Debug, Error)]
pub enum RunError {
    /// The planner service did not answer, or refused a request.
    #[error("the planner server on `{service}`")]
    Planner {
        /// The service.
        service: String,
        /// What went wrong.
        #[source]
        source: ClientError,
    },
    /// The planner found no plan.
    #[error("no plan from {from} to {to}")]
    NoPlan {
        /// Start.
        from: String,
        /// Goal.
        to: String,
        /// The planner's answer.
        #[source]
        source: ClientError,
    },
    /// The graph file is missing, unreadable or not the one served.
    #[error("{0}")]
    Graph(String),
    /// The controller did not answer.
    #[error("cannot reach the controller `{controller}`: {reason}")]
    Controller {
        /// The controller name.
        controller: String,
        /// Why.
        reason: String,
    },
    /// The state file could not be read or written.
    #[error("state file {}: {reason}", path.display())]
    StateFile {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A resume asks for more steps than the plan has.
    #[error("resume after {completed} steps: the plan has only {steps}")]
    ResumeBeyondPlan {
        /// Steps said to be done.
        completed: usize,
        /// Steps in the plan.
        steps: usize,
    },
}

/// Progress of a run, as it happens.
pub enum Progress<'a> {
    /// The plan is known and execution starts after `completed` steps.
    Planned {
        /// The plan's configuration ids.
        path: &'a [u32],
        /// Steps already done.
        completed: usize,
    },
    /// An executor event.
    Event(&'a Event<'a>),
}

/// The planner side of a run: a client of the planner service, and the object and
/// gripper of the graph it serves (read from the graph file, checked against the server's
/// hash). `gripper-bridge run` makes one per run, the executor one for its lifetime.
pub struct PlannerLink {
    /// The client.
    pub client: PlannerClient,
    /// What the server said about itself when connecting.
    pub info: ServerInfo,
    /// The gripper of the graph.
    pub gripper: Gripper,
    /// The object of the graph.
    pub model: ObjectModel,
    service: String,
}

impl PlannerLink {
    /// Connects to the planner service and opens the graph it serves (`graph`, or the
    /// file the server names), waiting up to `timeout` for the server.
    pub fn connect(
        service: &str,
        graph: Option<&Path>,
        timeout: Duration,
    ) -> Result<PlannerLink, RunError> {
        let planner_err = |source: ClientError| RunError::Planner {
            service: service.to_string(),
            source,
        };
        let mut client = PlannerClient::connect(service, timeout).map_err(planner_err)?;
        let info = client.info().map_err(planner_err)?;
        let graph_path = match (graph, &info.graph_path) {
            (Some(p), _) => p.to_path_buf(),
            (None, Some(p)) => p.clone(),
            (None, None) => {
                return Err(RunError::Graph(
                    "the server did not say which graph it serves; pass the graph file".into(),
                ))
            }
        };
        let graph = Graph::open(&graph_path).map_err(|e| RunError::Graph(e.to_string()))?;
        if graph.graph_hash() != info.graph_hash {
            return Err(RunError::Graph(format!(
                "{} (hash {:016x}) is not the graph the server serves (hash {:016x})",
                graph_path.display(),
                graph.graph_hash(),
                info.graph_hash
            )));
        }
        let model = ObjectModel::from_meta(&graph.meta().object)
            .map_err(|e| RunError::Graph(format!("the graph's object is not a valid mesh: {e}")))?;
        let gripper = graph.meta().gripper.clone();
        Ok(PlannerLink {
            client,
            info,
            gripper,
            model,
            service: service.to_string(),
        })
    }

    fn planner_err(&self, source: ClientError) -> RunError {
        RunError::Planner {
            service: self.service.clone(),
            source,
        }
    }

    /// The plan from `start` to `goal` (robust if asked), ready to execute.
    pub fn plan(
        &mut self,
        start: ipc::Start,
        goal: Goal,
        robust: bool,
    ) -> Result<PlanContext, RunError> {
        let reply = self
            .client
            .plan_from(start, goal, None, robust)
            .map_err(|source| RunError::NoPlan {
                from: describe_start(&start),
                to: describe_goal(&goal),
                source,
            })?;
        Ok(PlanContext::new(
            reply.configs,
            self.gripper.clone(),
            self.model.clone(),
        ))
    }

    /// The plan through the configurations `path` (a recorded plan), ready to execute.
    pub fn plan_of_path(&mut self, path: &[u32]) -> Result<PlanContext, RunError> {
        let steps = path
            .iter()
            .map(|&id| self.client.describe(id).map_err(|e| self.planner_err(e)))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(PlanContext::new(
            steps,
            self.gripper.clone(),
            self.model.clone(),
        ))
    }
}

/// A start, for messages.
pub fn describe_start(start: &ipc::Start) -> String {
    match start {
        ipc::Start::Config(id) => id.to_string(),
        ipc::Start::Observed(b) => format!(
            "the observed pose (base {}, x {}, y {}, θ {} ± {}, {}, {})",
            b.pose.base_face, b.pose.x, b.pose.y, b.pose.theta, b.dx, b.dy, b.dtheta
        ),
    }
}

/// A goal, for messages.
pub fn describe_goal(goal: &Goal) -> String {
    match goal {
        Goal::Config(id) => id.to_string(),
        Goal::Pose(p) => format!(
            "the configuration nearest to (base {}, x {}, y {}, θ {})",
            p.base_face, p.x, p.y, p.theta
        ),
        Goal::Region(b) => format!(
            "the region (base {}, x {}, y {}, θ {} ± {}, {}, {})",
            b.pose.base_face, b.pose.x, b.pose.y, b.pose.theta, b.dx, b.dy, b.dtheta
        ),
    }
}

/// Connects to controller `name` and waits for its first state report: an executor ready
/// to run plans on it.
pub fn connect_controller(
    name: &str,
    exec: ExecOptions,
) -> Result<Executor<IpcController>, RunError> {
    let controller_err = |reason: String| RunError::Controller {
        controller: name.to_string(),
        reason,
    };
    let controller = IpcController::connect(name, exec.connect_timeout)
        .map_err(|e| controller_err(e.to_string()))?;
    let mut executor = Executor::new(controller, exec, Instant::now());
    // The controller's first state report is part of connecting, not of the request.
    executor
        .prime()
        .map_err(|fault| controller_err(format!("it does not report: {fault}")))?;
    Ok(executor)
}

/// Runs one plan (see the module docs); `progress` sees the plan and every event.
pub fn run(
    start: &Start,
    opts: &RunOptions,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<RunOutcome, RunError> {
    let record = match start {
        Start::Resume(p) => Some(RunRecord::read(p).map_err(|e| RunError::StateFile {
            path: p.clone(),
            reason: e.to_string(),
        })?),
        Start::Plan { .. } => None,
    };
    let setup_start = Instant::now();
    let mut link =
        PlannerLink::connect(&opts.service, opts.graph.as_deref(), opts.connect_timeout)?;
    let exec = ExecOptions {
        ack_timeout: opts.ack_timeout,
        heartbeat_timeout: opts.heartbeat_timeout,
        connect_timeout: opts.connect_timeout,
        force_place: opts.place,
        ..ExecOptions::default()
    };
    let mut executor = connect_controller(&opts.controller, exec)?;
    if let Some(flag) = &opts.cancel {
        executor.set_cancel(flag.clone());
    }
    let setup_ms = setup_start.elapsed().as_secs_f64() * 1e3;
    let info_hash = link.info.graph_hash;

    // The reference instant: the plan request.
    let t0 = Instant::now();
    let (from, to, ctx, completed) = match (&record, start) {
        (Some(r), _) => {
            if r.graph_hash != info_hash {
                return Err(RunError::Graph(format!(
                    "the state file's plan is from another graph (hash {:016x})",
                    r.graph_hash
                )));
            }
            (r.from, r.to, link.plan_of_path(&r.path)?, r.completed_steps)
        }
        (
            None,
            &Start::Plan {
                from,
                to,
                completed,
            },
        ) => {
            let ctx = link.plan(ipc::Start::Config(from), Goal::Config(to), false)?;
            (from, to, ctx, completed)
        }
        (None, Start::Resume(_)) => unreachable!("a resume has its record"),
    };
    let plan_us = t0.elapsed().as_secs_f64() * 1e6;
    let path: Vec<u32> = ctx.plan.iter().map(|s| s.id).collect();
    if completed > ctx.steps() {
        return Err(RunError::ResumeBeyondPlan {
            completed,
            steps: ctx.steps(),
        });
    }
    let mut rec = RunRecord {
        from,
        to,
        path: path.clone(),
        graph_hash: info_hash,
        completed_steps: completed,
        status: "running".into(),
        failed_step: None,
        reason: None,
    };
    // A resumed run keeps recording into the file it resumed from, unless told otherwise.
    let state_file = opts.state_file.clone().or_else(|| match start {
        Start::Resume(p) => Some(p.clone()),
        Start::Plan { .. } => None,
    });
    let write_record = |rec: &RunRecord| -> Result<(), RunError> {
        match &state_file {
            Some(p) => rec.write(p).map_err(|e| RunError::StateFile {
                path: p.clone(),
                reason: e.to_string(),
            }),
            None => Ok(()),
        }
    };
    write_record(&rec)?;
    progress(Progress::Planned {
        path: &path,
        completed,
    });
    executor.set_reference(t0);
    let mut record_error = None;
    let report = executor.run(&ctx, completed, &mut |e| {
        progress(Progress::Event(&e));
        if let Event::StepDone(s) = &e {
            rec.completed_steps = s.step;
            if let Err(err) = write_record(&rec) {
                record_error.get_or_insert(err);
            }
        }
    });
    match &report.failure {
        None => rec.status = "succeeded".into(),
        Some(f) => {
            rec.status = f.fault.outcome().name().into();
            rec.failed_step = Some(f.step);
            rec.reason = Some(f.fault.to_string());
        }
    }
    rec.completed_steps = report.completed_steps;
    write_record(&rec)?;
    if let Some(e) = record_error {
        return Err(e);
    }
    Ok(RunOutcome {
        from,
        to,
        path,
        setup_ms,
        plan_us,
        report,
    })
}

/// The progress line `gripper-bridge run` prints for an event of a plan of `total` steps
/// (none for the events of single commands).
pub fn event_line(e: &Event, total: usize) -> Option<String> {
    Some(match e {
        Event::Placed(id) => format!("  placed the object at configuration {id}"),
        Event::StepStarted { step, from, to, .. } => {
            format!("  step {step}/{total}: {from} -> {to} ...")
        }
        Event::CommandSent { .. } | Event::CommandDone { .. } => return None,
        Event::StepDone(s) => match s.pose_error {
            Some(err) => format!(
                "  step {}/{total}: done in {:.1} ms, pose error {err:.2e}",
                s.step, s.elapsed_ms
            ),
            None => format!("  step {}: done (pose not reported)", s.step),
        },
    })
}
