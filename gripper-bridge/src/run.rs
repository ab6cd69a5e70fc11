//! One plan, asked of the planner service and executed on a controller: what
//! `gripper-bridge run` does, as a function other programs (the demo) call in process.
//!
//! The steps: connect to the planner, open the graph it serves (to know the object and
//! the gripper), connect to the controller and wait for its first state report, ask for
//! the plan (or read it back from a state file to resume), execute it with the
//! [`Executor`], and record progress after every step when asked to.
//!
//! A plan may start from a configuration (the object held there) or from an observed
//! pose box (the object lying on the plate, no pin set): the server then picks a
//! configuration that captures the whole box, and the run captures the object with it
//! before the plan's first step.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use gripper_sim::geometry::ObjectModel;
use planner_core::graph_file::Graph;
use planner_server::client::{ClientError, PlannerClient};
use schemas::ipc::{Goal, PoseBox, Start as WireStart};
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
    /// A new plan from an object lying on the plate somewhere in `observed`: captured
    /// first by a configuration whose inescapable region holds the whole box.
    Capture {
        /// The observed pose and its uncertainty.
        observed: PoseBox,
        /// Goal configuration id.
        to: u32,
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
    /// Place the object at the start even if the simulated controller holds it (not
    /// for a capture: the object lies where it lies).
    pub place: bool,
    /// Among the plans with the fewest steps, ask for one whose least margin is the
    /// largest.
    pub robust: bool,
    /// Added to every command's deadline.
    pub ack_timeout: Duration,
    /// Without a state report for this long the controller counts as lost.
    pub heartbeat_timeout: Duration,
    /// How long to wait for the planner and the controller.
    pub connect_timeout: Duration,
}

/// A finished run (succeeded or failed: see [`RunReport::failure`]).
#[derive(Debug)]
pub struct RunOutcome {
    /// Start configuration (the capturing one for a plan from an observed box).
    pub from: u32,
    /// Goal configuration.
    pub to: u32,
    /// The observed box, for a plan that started with a capture.
    pub observed: Option<PoseBox>,
    /// The plan's configuration ids.
    pub path: Vec<u32>,
    /// One margin per configuration of `path`, as the server reports them (`model.md`,
    /// "Capture and robustness"): the box's for the capture (+∞ from a configuration),
    /// then each step's. Empty for a resumed run.
    pub margins: Vec<f64>,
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
    #[error("no plan from {} to {to}", start_name(*from))]
    NoPlan {
        /// Start ([`crate::schedule::NO_CONFIG`] for an observed box).
        from: u32,
        /// Goal.
        to: u32,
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

fn start_name(from: u32) -> String {
    if from == crate::schedule::NO_CONFIG {
        "the observed pose".into()
    } else {
        from.to_string()
    }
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
        Start::Plan { .. } | Start::Capture { .. } => None,
    };
    let setup_start = Instant::now();
    let planner_err = |source: ClientError| RunError::Planner {
        service: opts.service.clone(),
        source,
    };
    let mut client =
        PlannerClient::connect(&opts.service, opts.connect_timeout).map_err(planner_err)?;
    let info = client.info().map_err(planner_err)?;
    let graph_path = match (&opts.graph, &info.graph_path) {
        (Some(p), _) => p.clone(),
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
    let controller_err = |reason: String| RunError::Controller {
        controller: opts.controller.clone(),
        reason,
    };
    let controller = IpcController::connect(&opts.controller, opts.connect_timeout)
        .map_err(|e| controller_err(e.to_string()))?;
    let exec = ExecOptions {
        ack_timeout: opts.ack_timeout,
        heartbeat_timeout: opts.heartbeat_timeout,
        connect_timeout: opts.connect_timeout,
        force_place: opts.place,
        ..ExecOptions::default()
    };
    let mut executor = Executor::new(controller, exec, Instant::now());
    // The controller's first state report is part of connecting, not of the request.
    executor
        .prime()
        .map_err(|fault| controller_err(format!("it does not report: {fault}")))?;
    let setup_ms = setup_start.elapsed().as_secs_f64() * 1e3;

    // The reference instant: the plan request.
    let t0 = Instant::now();
    let (from, to, plan, completed, capture) = match (&record, start) {
        (Some(r), _) => {
            if r.graph_hash != info.graph_hash {
                return Err(RunError::Graph(format!(
                    "the state file's plan is from another graph (hash {:016x})",
                    r.graph_hash
                )));
            }
            let steps = r
                .path
                .iter()
                .map(|&id| client.describe(id).map_err(planner_err))
                .collect::<Result<Vec<_>, _>>()?;
            (r.from, r.to, steps, r.completed_steps, r.capture)
        }
        (
            None,
            &Start::Plan {
                from,
                to,
                completed,
            },
        ) => {
            let reply = client
                .plan_from(WireStart::Config(from), Goal::Config(to), None, opts.robust)
                .map_err(|source| RunError::NoPlan { from, to, source })?;
            (from, to, reply.configs, completed, false)
        }
        (None, &Start::Capture { observed, to }) => {
            let reply = client
                .plan_from(
                    WireStart::Observed(observed),
                    Goal::Config(to),
                    None,
                    opts.robust,
                )
                .map_err(|source| RunError::NoPlan {
                    from: crate::schedule::NO_CONFIG,
                    to,
                    source,
                })?;
            let from = reply
                .configs
                .first()
                .map(|s| s.id)
                .ok_or_else(|| planner_err(ClientError::BadReply("an empty plan".into())))?;
            (from, to, reply.configs, 0, true)
        }
        (None, Start::Resume(_)) => unreachable!("a resume has its record"),
    };
    let plan_us = t0.elapsed().as_secs_f64() * 1e6;
    let path: Vec<u32> = plan.iter().map(|s| s.id).collect();
    let margins: Vec<f64> = if record.is_some() {
        Vec::new()
    } else {
        plan.iter().map(|s| s.margin).collect()
    };
    let ctx = if capture {
        PlanContext::with_capture(plan, gripper, model)
    } else {
        PlanContext::new(plan, gripper, model)
    };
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
        graph_hash: info.graph_hash,
        capture,
        completed_steps: completed,
        status: "running".into(),
        failed_step: None,
        reason: None,
    };
    // A resumed run keeps recording into the file it resumed from, unless told otherwise.
    let state_file = opts.state_file.clone().or_else(|| match start {
        Start::Resume(p) => Some(p.clone()),
        Start::Plan { .. } | Start::Capture { .. } => None,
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
            rec.status = "failed".into();
            rec.failed_step = Some(f.step);
            rec.reason = Some(f.fault.to_string());
        }
    }
    rec.completed_steps = report.completed_steps;
    write_record(&rec)?;
    if let Some(e) = record_error {
        return Err(e);
    }
    let observed = match start {
        Start::Capture { observed, .. } => Some(*observed),
        _ => None,
    };
    Ok(RunOutcome {
        from,
        to,
        observed,
        path,
        margins,
        setup_ms,
        plan_us,
        report,
    })
}

/// The progress line `gripper-bridge run` prints for an event of a plan of `total` steps.
pub fn event_line(e: &Event, total: usize) -> String {
    match e {
        Event::Placed(id) => format!("  placed the object at configuration {id}"),
        Event::CaptureStarted(id) => {
            format!("  capture by configuration {id}: jaw open, pins out, jaw closing ...")
        }
        Event::Captured(s) => match s.pose_error {
            Some(err) => format!(
                "  capture: done in {:.1} ms, the object at configuration {}'s pose (error {err:.2e})",
                s.elapsed_ms, s.to
            ),
            None => "  capture: done (pose not reported)".to_string(),
        },
        Event::StepStarted { step, from, to, .. } => {
            format!("  step {step}/{total}: {from} -> {to} ...")
        }
        Event::StepDone(s) => match s.pose_error {
            Some(err) => format!(
                "  step {}/{total}: done in {:.1} ms, pose error {err:.2e}",
                s.step, s.elapsed_ms
            ),
            None => format!("  step {}: done (pose not reported)", s.step),
        },
    }
}
