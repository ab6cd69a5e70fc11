//! The executor's subcommands of the `gripper-bridge` binary: `executor` (the service)
//! and its clients `submit`, `cancel`, `status` and `watch`.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};

use anyhow::{Context, Result};
use clap::Args;
use cli_contract::exit::{Exit, Failure};
use cli_contract::{errln, outln};
use gripper_bridge::bridge::ExecOptions;
use gripper_bridge::exec_ipc::{ExecutorClient, ProgressWatch, DEFAULT_EXECUTOR};
use gripper_bridge::service::{serve, ServiceOptions};
use gripper_bridge::transport::DEFAULT_CONTROLLER;
use planner_server::transport::{quiet_ipc_logs, DEFAULT_SERVICE};
use schemas::executor::{
    progress_flags, reply_flags, ExecProgress, ExecReply, ExecRequest, ExecState, GoalKind,
    Outcome, ProgressKind, Reason, ReplyStatus, RequestKind, StartKind, NO_CONFIG,
};
use serde_json::{json, Value};

/// Arguments of `gripper-bridge executor`.
#[derive(Args, Debug)]
pub struct ExecutorArgs {
    /// The planner server's iceoryx2 service.
    #[arg(long, value_name = "NAME", default_value = DEFAULT_SERVICE)]
    service: String,
    /// The controller name.
    #[arg(long, value_name = "NAME", default_value = DEFAULT_CONTROLLER)]
    controller: String,
    /// The executor's name (prefix of its iceoryx2 services).
    #[arg(long, value_name = "NAME", default_value = DEFAULT_EXECUTOR)]
    name: String,
    /// The graph file, for the object and the gripper (default: the file the server
    /// serves, as it reports).
    #[arg(long, value_name = "FILE")]
    graph: Option<std::path::PathBuf>,
    /// Milliseconds added to every command's deadline.
    #[arg(long, value_name = "MS", default_value_t = 1000)]
    ack_timeout_ms: u64,
    /// Milliseconds without a state report after which the controller counts as lost.
    #[arg(long, value_name = "MS", default_value_t = 500)]
    heartbeat_timeout_ms: u64,
    /// Milliseconds to wait for the planner server and the controller.
    #[arg(long, value_name = "MS", default_value_t = 5000)]
    connect_timeout_ms: u64,
}

/// Arguments of `gripper-bridge submit`.
#[derive(Args, Debug)]
pub struct SubmitArgs {
    /// The executor's name.
    #[arg(long, value_name = "NAME", default_value = DEFAULT_EXECUTOR)]
    executor: String,
    /// Start configuration id (default: where the executor knows the object is).
    #[arg(long, value_name = "ID", conflicts_with = "resume")]
    from: Option<u32>,
    /// Goal configuration id.
    #[arg(long, value_name = "ID", required_unless_present = "resume")]
    to: Option<u32>,
    /// Among the shortest plans, take one with the widest least margin.
    #[arg(long, conflicts_with = "resume")]
    robust: bool,
    /// Continue the last cancelled or failed goal after its last completed step.
    #[arg(long)]
    resume: bool,
    /// Wait for the goal to end, printing its progress; exit 0 only if it succeeded.
    #[arg(long)]
    wait: bool,
    /// JSON on stdout (with --wait: one line per progress message, the last with
    /// "outcome").
    #[arg(long)]
    json: bool,
    /// Milliseconds to wait for the executor's reply.
    #[arg(long, value_name = "MS", default_value_t = 5000)]
    timeout_ms: u64,
}

/// Arguments of `gripper-bridge cancel` and `status`.
#[derive(Args, Debug)]
pub struct ClientArgs {
    /// The executor's name.
    #[arg(long, value_name = "NAME", default_value = DEFAULT_EXECUTOR)]
    executor: String,
    /// JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Milliseconds to wait for the executor (cancel: also for the run to stop).
    #[arg(long, value_name = "MS", default_value_t = 5000)]
    timeout_ms: u64,
}

/// Arguments of `gripper-bridge watch`.
#[derive(Args, Debug)]
pub struct WatchArgs {
    /// The executor's name.
    #[arg(long, value_name = "NAME", default_value = DEFAULT_EXECUTOR)]
    executor: String,
    /// One JSON line per message on stdout.
    #[arg(long)]
    json: bool,
    /// Exit after the first "finished" message.
    #[arg(long)]
    until_finished: bool,
}

impl SubmitArgs {
    /// Whether the output is JSON.
    pub fn json(&self) -> bool {
        self.json
    }
}

impl ClientArgs {
    /// Whether the output is JSON.
    pub fn json(&self) -> bool {
        self.json
    }
}

fn shutdown_flag() -> Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, flag.clone()).context("cannot install signal handler")?;
    }
    Ok(flag)
}

/// `gripper-bridge executor`: serves until SIGINT/SIGTERM (a running goal is cancelled
/// first, in the safe state).
pub fn executor(a: ExecutorArgs) -> Result<Exit> {
    quiet_ipc_logs();
    let shutdown = shutdown_flag()?;
    let opts = ServiceOptions {
        name: a.name.clone(),
        planner: a.service.clone(),
        controller: a.controller.clone(),
        graph: a.graph.clone(),
        exec: ExecOptions {
            ack_timeout: Duration::from_millis(a.ack_timeout_ms),
            heartbeat_timeout: Duration::from_millis(a.heartbeat_timeout_ms),
            connect_timeout: Duration::from_millis(a.connect_timeout_ms),
            ..ExecOptions::default()
        },
    };
    let stats = serve(&opts, shutdown, &mut || {
        errln!(
            "gripper-bridge executor: `{}` ready (pid {}, planner `{}`, controller `{}`)",
            a.name,
            std::process::id(),
            a.service,
            a.controller
        );
    })
    .context("the executor failed")?;
    errln!(
        "gripper-bridge executor: stopped ({} requests, {} goals, {} progress messages)",
        stats.requests,
        stats.goals,
        stats.progress
    );
    Ok(Exit::Success)
}

fn connect(name: &str, timeout_ms: u64) -> Result<ExecutorClient> {
    ExecutorClient::connect(name, Duration::from_millis(timeout_ms)).map_err(|e| {
        anyhow::Error::new(Failure::new(
            Exit::Unreachable,
            "no_executor",
            e.to_string(),
        ))
    })
}

fn request(client: &mut ExecutorClient, r: ExecRequest) -> Result<ExecReply> {
    client.request(r).map_err(|e| {
        anyhow::Error::new(Failure::new(
            Exit::Unreachable,
            "connection_lost",
            e.to_string(),
        ))
    })
}

fn code<T>(v: u32, f: impl Fn(u32) -> Option<T>) -> Option<T> {
    if v == 0 {
        None
    } else {
        f(v)
    }
}

fn config(v: u32) -> Value {
    if v == NO_CONFIG {
        Value::Null
    } else {
        v.into()
    }
}

/// The JSON of a reply: the executor's state and its last goal.
fn reply_json(r: &ExecReply) -> Value {
    let pose = (r.flags & reply_flags::POSE_KNOWN != 0)
        .then(|| json!({"base_face": r.base_face, "x": r.x, "y": r.y, "theta": r.theta}));
    json!({
        "status": ReplyStatus::from_u32(r.status).map_or("unknown", ReplyStatus::name),
        "state": ExecState::from_u32(r.state).map_or("unknown", ExecState::name),
        "goal_id": r.goal_id,
        "outcome": code(r.outcome, Outcome::from_u32).map(Outcome::name),
        "reason": code(r.reason, Reason::from_u32).map(Reason::name),
        "configuration": config(r.configuration),
        "step": r.step,
        "steps": r.steps,
        "phase": r.phase,
        "schedule_seq": (r.schedule_seq != u32::MAX).then_some(r.schedule_seq),
        "completed_steps": r.completed_steps,
        "resumable": r.flags & reply_flags::RESUMABLE != 0,
        "interrupted": r.flags & reply_flags::INTERRUPTED != 0,
        "controller_alive": r.flags & reply_flags::CONTROLLER_ALIVE != 0,
        "controller_pose": pose,
        "controller_jaw": (r.flags & reply_flags::CONTROLLER_ALIVE != 0).then_some(r.jaw),
        "text": r.text().unwrap_or(""),
    })
}

/// A refused request as a failure: exit 1 for "busy" and "not running" (a valid question
/// the executor's state says no to), 2 for the others.
fn refused(r: &ExecReply) -> anyhow::Error {
    let status = ReplyStatus::from_u32(r.status).unwrap_or(ReplyStatus::BadRequest);
    let exit = match status {
        ReplyStatus::Busy | ReplyStatus::NotRunning | ReplyStatus::NothingToResume => Exit::NoPlan,
        _ => Exit::BadInput,
    };
    let text = r.text().unwrap_or("");
    anyhow::Error::new(Failure::new(
        exit,
        status.name(),
        format!("the executor answers {}: {text}", status.name()),
    ))
}

/// The JSON of a progress message (with its latency, measured here).
fn progress_json(p: &ExecProgress, latency_us: f64) -> Value {
    let pose = (p.flags & progress_flags::POSE_KNOWN != 0)
        .then(|| json!({"base_face": p.base_face, "x": p.x, "y": p.y, "theta": p.theta}));
    let mut v = json!({
        "kind": ProgressKind::from_u32(p.kind).map_or("unknown", ProgressKind::name),
        "goal_id": p.goal_id,
        "msg_seq": p.msg_seq,
        "step": p.step,
        "steps": p.steps,
        "phase": p.phase,
        "schedule_seq": (p.schedule_seq != u32::MAX).then_some(p.schedule_seq),
        "command_seq": p.command_seq,
        "from": config(p.from_config),
        "to": config(p.to_config),
        "completed_steps": p.completed_steps,
        "pose": pose,
        "jaw": p.jaw,
        "fault": (p.flags & progress_flags::FAULT != 0).then(|| p.text().unwrap_or("")),
        "since_request_us": p.since_request_us,
        "latency_us": latency_us,
    });
    if p.kind == ProgressKind::Finished as u32 {
        v["outcome"] = code(p.outcome, Outcome::from_u32).map(Outcome::name).into();
        v["reason"] = code(p.reason, Reason::from_u32).map(Reason::name).into();
        v["configuration"] = config(p.to_config);
    }
    v
}

fn progress_line(p: &ExecProgress) -> String {
    let kind = ProgressKind::from_u32(p.kind).map_or("unknown", ProgressKind::name);
    let at = format!("goal {} #{}", p.goal_id, p.msg_seq);
    match ProgressKind::from_u32(p.kind) {
        Some(ProgressKind::Accepted) => format!("{at} accepted"),
        Some(ProgressKind::Placed) => format!("{at} placed the object at {}", p.to_config),
        Some(ProgressKind::Planned) => format!(
            "{at} planned: {} steps {} -> {}",
            p.steps, p.from_config, p.to_config
        ),
        Some(ProgressKind::StepStarted) => format!(
            "{at} step {}/{}: {} -> {}",
            p.step, p.steps, p.from_config, p.to_config
        ),
        Some(ProgressKind::CommandSent | ProgressKind::CommandDone) => format!(
            "{at} {kind}: step {}/{} phase {} command {} (seq {})",
            p.step, p.steps, p.phase, p.schedule_seq, p.command_seq
        ),
        Some(ProgressKind::Finished) => format!(
            "{at} finished: {}{}{}",
            code(p.outcome, Outcome::from_u32).map_or("?", Outcome::name),
            code(p.reason, Reason::from_u32)
                .map(|r| format!(" ({})", r.name()))
                .unwrap_or_default(),
            p.text()
                .filter(|t| !t.is_empty())
                .map(|t| format!(": {t}"))
                .unwrap_or_default()
        ),
        _ => format!("{at} {kind}: step {}/{}", p.step, p.steps),
    }
}

fn latency_us(p: &ExecProgress) -> f64 {
    let now = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    now.saturating_sub(p.sent_unix_ns) as f64 / 1e3
}

/// `gripper-bridge submit`.
pub fn submit(a: SubmitArgs) -> Result<Exit> {
    quiet_ipc_logs();
    // Subscribe before submitting, so that no message of the goal is missed.
    let mut watch = if a.wait {
        Some(ProgressWatch::open(&a.executor).context("cannot watch the executor")?)
    } else {
        None
    };
    let mut client = connect(&a.executor, a.timeout_ms)?;
    let r = if a.resume {
        ExecRequest::new(RequestKind::Resume)
    } else {
        let mut r = ExecRequest::new(RequestKind::Submit);
        if let Some(from) = a.from {
            r.start_kind = StartKind::Config as u32;
            r.start = from;
        }
        r.goal_kind = GoalKind::Config as u32;
        r.goal = a.to.unwrap_or(0);
        if a.robust {
            r.flags |= schemas::executor::request_flags::ROBUST;
        }
        r
    };
    let reply = request(&mut client, r)?;
    if reply.status != ReplyStatus::Ok as u32 {
        return Err(refused(&reply));
    }
    let goal = reply.goal_id;
    let Some(watch) = watch.as_mut() else {
        if a.json {
            cli_contract::out::json(json!({"status": "ok", "goal_id": goal}));
        } else {
            outln!("goal {goal} accepted");
        }
        return Ok(Exit::Success);
    };
    let json_out = a.json;
    // Prints a message of this goal; the exit status once it is the last.
    let show = |p: &ExecProgress| -> Option<Exit> {
        if p.goal_id != goal {
            return None;
        }
        if json_out {
            cli_contract::out::json(progress_json(p, latency_us(p)));
        } else {
            errln!("{}", progress_line(p));
        }
        (p.kind == ProgressKind::Finished as u32).then(|| exit_of(p.outcome))
    };
    // Progress first; a status request now and then notices an executor that went away,
    // or a goal whose last message was lost.
    let mut last_check = Instant::now();
    loop {
        if let Some(p) = watch.next(Duration::from_millis(200))? {
            if let Some(exit) = show(&p) {
                return Ok(exit);
            }
        }
        if last_check.elapsed() < Duration::from_secs(1) {
            continue;
        }
        last_check = Instant::now();
        let s = request(&mut client, ExecRequest::new(RequestKind::Status))?;
        let ended = s.goal_id != goal || s.state == ExecState::Idle as u32;
        if !ended {
            continue;
        }
        // Whatever is still queued comes first.
        while let Some(p) = watch.next(Duration::from_millis(50))? {
            if let Some(exit) = show(&p) {
                return Ok(exit);
            }
        }
        if s.goal_id != goal {
            anyhow::bail!("the executor no longer reports goal {goal}");
        }
        errln!("warning: the last progress message of goal {goal} was lost; its status:");
        if a.json {
            cli_contract::out::json(reply_json(&s));
        }
        return Ok(exit_of(s.outcome));
    }
}

/// Exit 0 for a goal that succeeded, 1 for one that failed or was cancelled.
fn exit_of(outcome: u32) -> Exit {
    if outcome == Outcome::Succeeded as u32 {
        Exit::Success
    } else {
        Exit::NoPlan
    }
}

/// `gripper-bridge cancel`: asks, then waits for the run to stop and says where it did.
pub fn cancel(a: ClientArgs) -> Result<Exit> {
    quiet_ipc_logs();
    let mut client = connect(&a.executor, a.timeout_ms)?;
    let reply = request(&mut client, ExecRequest::new(RequestKind::Cancel))?;
    if reply.status != ReplyStatus::Ok as u32 {
        return Err(refused(&reply));
    }
    let goal = reply.goal_id;
    let start = Instant::now();
    let status = loop {
        let s = request(&mut client, ExecRequest::new(RequestKind::Status))?;
        if s.goal_id != goal || s.state == ExecState::Idle as u32 {
            break s;
        }
        if start.elapsed() > Duration::from_millis(a.timeout_ms) {
            anyhow::bail!("goal {goal} did not stop within {} ms", a.timeout_ms);
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    if a.json {
        cli_contract::out::json(reply_json(&status));
    } else {
        outln!(
            "goal {goal}: {} at step {} phase {} ({} of {} steps completed; object at {})",
            code(status.outcome, Outcome::from_u32).map_or("?", Outcome::name),
            status.step,
            status.phase,
            status.completed_steps,
            status.steps,
            if status.configuration == NO_CONFIG {
                "an unknown configuration".to_string()
            } else {
                format!("configuration {}", status.configuration)
            }
        );
    }
    Ok(Exit::Success)
}

/// `gripper-bridge status`.
pub fn status(a: ClientArgs) -> Result<Exit> {
    quiet_ipc_logs();
    let mut client = connect(&a.executor, a.timeout_ms)?;
    let s = request(&mut client, ExecRequest::new(RequestKind::Status))?;
    let v = reply_json(&s);
    if a.json {
        cli_contract::out::json(v);
    } else {
        outln!(
            "executor `{}`: {}, goal {} {}, object at {}",
            a.executor,
            v["state"].as_str().unwrap_or("?"),
            s.goal_id,
            v["outcome"].as_str().unwrap_or("(no outcome yet)"),
            if s.configuration == NO_CONFIG {
                "an unknown configuration".to_string()
            } else {
                format!("configuration {}", s.configuration)
            }
        );
    }
    Ok(Exit::Success)
}

/// `gripper-bridge watch`: one line per progress message until SIGINT/SIGTERM.
pub fn watch(a: WatchArgs) -> Result<Exit> {
    quiet_ipc_logs();
    let shutdown = shutdown_flag()?;
    let mut w = ProgressWatch::open(&a.executor).context("cannot watch the executor")?;
    errln!("gripper-bridge watch: watching `{}`", a.executor);
    while !shutdown.load(Ordering::SeqCst) {
        if let Some(p) = w.next(Duration::from_millis(100))? {
            let latency = latency_us(&p);
            if a.json {
                cli_contract::out::json(progress_json(&p, latency));
            } else {
                outln!("{}", progress_line(&p));
            }
            if a.until_finished && p.kind == ProgressKind::Finished as u32 {
                break;
            }
        }
    }
    Ok(Exit::Success)
}
