//! The executor as a service (`gripper-bridge executor`): a long-lived process that owns
//! a controller, knows where the object is, and takes goals over iceoryx2 — Submit,
//! Cancel, Resume, Status — publishing progress while it runs them.
//!
//! # Threads
//!
//! * The **request thread** ([`serve`]) answers requests. It blocks on the wake listener
//!   (clients notify after sending) at most [`IDLE_WAIT`] at a time, so an idle executor
//!   does not poll. Submit and Resume are decided here, under the shared state's lock, so
//!   of two concurrent submits exactly one is accepted and the other is told `busy`.
//! * The **run thread** owns the planner link, the controller and the progress publisher.
//!   It plans and executes one goal at a time with the same code as `gripper-bridge run`
//!   ([`crate::run::PlannerLink`], [`crate::bridge::Executor`]); between goals it wakes
//!   every [`IDLE_WAIT`] to take in the controller's state reports (what Status shows).
//!
//! # Where the object is
//!
//! The executor records the last configuration it completed: the goal after a success,
//! the last completed step's configuration after a cancel or a failure, nothing after a
//! pose mismatch (the object is not where the plan put it) or before the first goal. A
//! Submit without a start plans from there; a Submit with a start id places the object
//! there first when the (simulated) controller holds none.
//!
//! # Cancel, resume
//!
//! Cancel sets a flag the run watches ([`crate::bridge::Executor::set_cancel`]): the run
//! stops at once in the safe state (a command in motion is halted; nothing else is sent).
//! Resume runs the same plan again after its last completed step, in a new controller
//! session, if the last goal was cancelled or failed; the bridge's start check decides
//! whether the controller's state allows it.
//!
//! A Submit or Resume while a goal runs is refused (`busy`), not queued: a cell controller
//! that sent a goal wants it run from where the object is when it starts, which a queue
//! cannot promise (`docs/decisions.md`).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant, SystemTime};

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use planner_server::transport::create_node;
use schemas::controller::{flags, State, NO_SCHEDULE_SEQ};
use schemas::executor::{
    progress_flags, reply_flags, request_flags, ExecProgress, ExecReply, ExecRequest, ExecState,
    GoalKind, Outcome, ProgressKind, Reason, ReplyStatus, RequestKind, StartKind,
    EXECUTOR_PROTOCOL_VERSION, NO_CONFIG,
};
use schemas::ipc::{self as wire, Goal, Pose, PoseBox};
use thiserror::Error;

use crate::bridge::{Event, ExecOptions, Executor, PlanContext, RunReport};
use crate::exec_ipc::{
    create_request_service, ipc_err, notify_service, progress_service, wake_service, ExecIpcError,
};
use crate::run::{connect_controller, PlannerLink, RunError};
use crate::transport::IpcController;

/// How long the idle threads block before looking at their flags again.
pub const IDLE_WAIT: Duration = Duration::from_millis(100);

/// How the executor is set up.
#[derive(Clone, Debug)]
pub struct ServiceOptions {
    /// The executor's name (prefix of its services).
    pub name: String,
    /// The planner service.
    pub planner: String,
    /// The controller.
    pub controller: String,
    /// The graph file (default: the one the server serves).
    pub graph: Option<std::path::PathBuf>,
    /// Deadlines and timeouts of the runs.
    pub exec: ExecOptions,
}

/// Why the executor could not start or had to stop.
#[derive(Debug, Error)]
pub enum ServiceError {
    /// Its services could not be set up.
    #[error(transparent)]
    Ipc(#[from] ExecIpcError),
    /// Another live executor serves the name.
    #[error("another executor already serves `{0}`")]
    InUse(String),
    /// The planner or the controller could not be reached.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The run thread ended unexpectedly.
    #[error("the run thread stopped: {0}")]
    RunThread(String),
}

/// Counters reported when the executor stops.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ServiceStats {
    /// Requests answered.
    pub requests: u64,
    /// Goals accepted (submits and resumes).
    pub goals: u64,
    /// Progress messages published.
    pub progress: u64,
}

/// What the two threads share: everything a Status reply says.
#[derive(Debug)]
struct Shared {
    state: ExecState,
    goal_id: u64,
    next_goal: u64,
    step: u32,
    steps: u32,
    phase: u32,
    schedule_seq: u32,
    completed_steps: u32,
    outcome: Option<Outcome>,
    reason: Option<Reason>,
    text: String,
    configuration: Option<u32>,
    interrupted: bool,
    resumable: bool,
    controller: Option<State>,
    shutting_down: bool,
}

impl Shared {
    fn new() -> Shared {
        Shared {
            state: ExecState::Idle,
            goal_id: 0,
            next_goal: 1,
            step: 0,
            steps: 0,
            phase: 0,
            schedule_seq: NO_SCHEDULE_SEQ,
            completed_steps: 0,
            outcome: None,
            reason: None,
            text: String::new(),
            configuration: None,
            interrupted: false,
            resumable: false,
            controller: None,
            shutting_down: false,
        }
    }

    fn reply(&self, request_id: u64, status: ReplyStatus) -> ExecReply {
        let mut r = ExecReply {
            version: EXECUTOR_PROTOCOL_VERSION,
            status: status as u32,
            request_id,
            goal_id: self.goal_id,
            state: self.state as u32,
            outcome: self.outcome.map_or(0, |o| o as u32),
            reason: self.reason.map_or(0, |r| r as u32),
            configuration: self.configuration.unwrap_or(NO_CONFIG),
            step: self.step,
            steps: self.steps,
            phase: self.phase,
            completed_steps: self.completed_steps,
            schedule_seq: self.schedule_seq,
            ..ExecReply::default()
        };
        let mut f = 0;
        if self.configuration.is_some() {
            f |= reply_flags::CONFIG_KNOWN;
        }
        if self.resumable {
            f |= reply_flags::RESUMABLE;
        }
        if self.interrupted {
            f |= reply_flags::INTERRUPTED;
        }
        if let Some(s) = &self.controller {
            f |= reply_flags::CONTROLLER_ALIVE;
            r.jaw = s.jaw;
            if s.has(flags::POSE_KNOWN) {
                f |= reply_flags::POSE_KNOWN;
                r.base_face = s.base_face;
                r.x = s.x;
                r.y = s.y;
                r.theta = s.theta;
            }
        }
        r.flags = f;
        r.set_text(&self.text);
        r
    }
}

/// A goal for the run thread.
enum Job {
    Submit {
        goal_id: u64,
        start: wire::Start,
        goal: Goal,
        robust: bool,
        received: Instant,
    },
    Resume {
        goal_id: u64,
        received: Instant,
    },
}

fn lock(shared: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    // A poisoned lock means the other thread panicked while holding it; the data is
    // still the last consistent state written, so keep serving it.
    shared.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs the executor until `shutdown` is set; `ready` is called once it takes requests.
pub fn serve(
    opts: &ServiceOptions,
    shutdown: Arc<AtomicBool>,
    ready: &mut dyn FnMut(),
) -> Result<ServiceStats, ServiceError> {
    let name = opts.name.clone();
    let node = create_node("gripper-executor").map_err(|e| ipc_err(&name, "node", e))?;
    let _ = node.try_cleanup_dead_nodes();
    let service = create_request_service(&node, &name)?;
    if service.dynamic_config().number_of_servers() > 0 {
        return Err(ServiceError::InUse(name));
    }
    let wake = wake_service(&node, &name)?;
    let listener = wake
        .listener_builder()
        .create()
        .map_err(|e| ipc_err(&name, "wake listener", e))?;

    let shared = Arc::new(Mutex::new(Shared::new()));
    let cancel = Arc::new(AtomicBool::new(false));
    let progress_count = Arc::new(AtomicU64::new(0));
    let (jobs_tx, jobs_rx) = mpsc::channel::<Job>();
    let (ready_tx, ready_rx) = mpsc::channel::<Result<(), ServiceError>>();
    let worker = {
        let (opts, shared, cancel, shutdown, count) = (
            opts.clone(),
            shared.clone(),
            cancel.clone(),
            shutdown.clone(),
            progress_count.clone(),
        );
        std::thread::Builder::new()
            .name("executor-run".into())
            .spawn(move || match Worker::start(&opts, shared, cancel, count) {
                Ok(mut w) => {
                    let _ = ready_tx.send(Ok(()));
                    w.run(&jobs_rx, &shutdown);
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                }
            })
            .map_err(|e| ServiceError::RunThread(e.to_string()))?
    };
    match ready_rx.recv() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(e),
        Err(_) => return Err(ServiceError::RunThread("it ended while starting".into())),
    }
    // The port last: clients that see a server may send at once.
    let port = service
        .server_builder()
        .create()
        .map_err(|e| ipc_err(&name, "server port", e))?;
    ready();
    let mut stats = ServiceStats::default();
    while !shutdown.load(Ordering::SeqCst) {
        while let Some(active) = port
            .receive()
            .map_err(|e| ipc_err(&name, "receive a request", e))?
        {
            let request = *active.payload();
            let reply = answer(&request, &shared, &cancel, &jobs_tx, &mut stats);
            // A client that gave up is no reason to stop.
            let _ = active.send_copy(reply);
            stats.requests += 1;
        }
        if worker.is_finished() {
            return Err(ServiceError::RunThread("it ended unexpectedly".into()));
        }
        let _ = listener.timed_wait(|_| {}, IDLE_WAIT);
    }
    // Stopping: a running goal is cancelled (safe state), then the run thread ends.
    lock(&shared).shutting_down = true;
    cancel.store(true, Ordering::SeqCst);
    drop(jobs_tx);
    if worker.join().is_err() {
        return Err(ServiceError::RunThread("it panicked".into()));
    }
    stats.progress = progress_count.load(Ordering::SeqCst);
    Ok(stats)
}

/// The reply to one request (Submit and Resume hand their goal to the run thread).
fn answer(
    request: &ExecRequest,
    shared: &Mutex<Shared>,
    cancel: &AtomicBool,
    jobs: &Sender<Job>,
    stats: &mut ServiceStats,
) -> ExecReply {
    let received = Instant::now();
    let mut s = lock(shared);
    let id = request.request_id;
    let kind = match request.validate() {
        Ok(k) => k,
        Err(e) => {
            let mut r = s.reply(id, ReplyStatus::BadRequest);
            r.set_text(&e.to_string());
            return r;
        }
    };
    if s.shutting_down && kind != RequestKind::Status {
        return s.reply(id, ReplyStatus::ShuttingDown);
    }
    let running = s.state != ExecState::Idle;
    match kind {
        RequestKind::Status => s.reply(id, ReplyStatus::Ok),
        RequestKind::Cancel => {
            if !running {
                let mut r = s.reply(id, ReplyStatus::NotRunning);
                r.set_text("no goal is running");
                return r;
            }
            cancel.store(true, Ordering::SeqCst);
            s.state = ExecState::Cancelling;
            s.reply(id, ReplyStatus::Ok)
        }
        RequestKind::Submit | RequestKind::Resume if running => {
            let mut r = s.reply(id, ReplyStatus::Busy);
            r.set_text(&format!(
                "goal {} is {}: a new goal is refused until it ends (not queued)",
                s.goal_id,
                s.state.name()
            ));
            r
        }
        RequestKind::Resume => {
            if !s.resumable {
                let mut r = s.reply(id, ReplyStatus::NothingToResume);
                r.set_text(match s.outcome {
                    Some(Outcome::Succeeded) => "the last goal succeeded",
                    _ => "no cancelled or failed goal with a plan to resume",
                });
                return r;
            }
            let goal_id = accept(&mut s, cancel, stats);
            if jobs.send(Job::Resume { goal_id, received }).is_err() {
                return stopped(&mut s, id);
            }
            s.reply(id, ReplyStatus::Ok)
        }
        RequestKind::Submit => {
            let (start, goal) = match decode_submit(request, s.configuration) {
                Ok(x) => x,
                Err((status, text)) => {
                    let mut r = s.reply(id, status);
                    r.set_text(&text);
                    return r;
                }
            };
            let goal_id = accept(&mut s, cancel, stats);
            let job = Job::Submit {
                goal_id,
                start,
                goal,
                robust: request.flags & request_flags::ROBUST != 0,
                received,
            };
            if jobs.send(job).is_err() {
                return stopped(&mut s, id);
            }
            s.reply(id, ReplyStatus::Ok)
        }
    }
}

fn stopped(s: &mut Shared, id: u64) -> ExecReply {
    s.state = ExecState::Idle;
    s.reply(id, ReplyStatus::ShuttingDown)
}

/// Marks a new goal as running; returns its id.
fn accept(s: &mut Shared, cancel: &AtomicBool, stats: &mut ServiceStats) -> u64 {
    let goal_id = s.next_goal;
    s.next_goal += 1;
    s.goal_id = goal_id;
    s.state = ExecState::Planning;
    s.outcome = None;
    s.reason = None;
    s.text.clear();
    s.step = 0;
    s.phase = 0;
    s.schedule_seq = NO_SCHEDULE_SEQ;
    // A cancel asked before this goal is not for it.
    cancel.store(false, Ordering::SeqCst);
    stats.goals += 1;
    goal_id
}

/// The start and goal of a Submit.
fn decode_submit(
    r: &ExecRequest,
    current: Option<u32>,
) -> Result<(wire::Start, Goal), (ReplyStatus, String)> {
    let bad = |what: &str| (ReplyStatus::BadRequest, what.to_string());
    let start = match StartKind::from_u32(r.start_kind).ok_or_else(|| bad("start kind"))? {
        StartKind::Current => match current {
            Some(c) => wire::Start::Config(c),
            None => {
                return Err((
                    ReplyStatus::StartUnknown,
                    "the executor does not know where the object is (no goal completed yet, \
                     or the last one ended in a pose mismatch): give a start"
                        .into(),
                ))
            }
        },
        StartKind::Config => wire::Start::Config(r.start),
        StartKind::Observed => wire::Start::Observed(PoseBox {
            pose: Pose {
                base_face: r.observed_base_face,
                x: r.observed_x,
                y: r.observed_y,
                theta: r.observed_theta,
            },
            dx: r.observed_dx,
            dy: r.observed_dy,
            dtheta: r.observed_dtheta,
        }),
    };
    let pose = Pose {
        base_face: r.goal_base_face,
        x: r.goal_x,
        y: r.goal_y,
        theta: r.goal_theta,
    };
    let goal = match GoalKind::from_u32(r.goal_kind).ok_or_else(|| bad("goal kind"))? {
        GoalKind::Config => Goal::Config(r.goal),
        GoalKind::Pose => Goal::Pose(pose),
        GoalKind::Region => Goal::Region(PoseBox {
            pose,
            dx: r.goal_dx,
            dy: r.goal_dy,
            dtheta: r.goal_dtheta,
        }),
    };
    Ok((start, goal))
}

/// The run thread.
struct Worker {
    link: PlannerLink,
    executor: Executor<IpcController>,
    /// The plan of the last goal and its completed steps, kept for a Resume.
    last: Option<(PlanContext, usize)>,
    shared: Arc<Mutex<Shared>>,
    cancel: Arc<AtomicBool>,
    progress: ProgressOut,
}

/// The progress publisher and its notifier.
struct ProgressOut {
    // Ports before services before the node.
    publisher: Publisher<ipc::Service, ExecProgress, ()>,
    notifier: Notifier<ipc::Service>,
    _service: crate::exec_ipc::ProgressService,
    _notify: iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
    _node: iceoryx2::node::Node<ipc::Service>,
    msg_seq: u64,
    count: Arc<AtomicU64>,
}

impl ProgressOut {
    fn open(name: &str, count: Arc<AtomicU64>) -> Result<ProgressOut, ExecIpcError> {
        let node =
            create_node("gripper-executor-progress").map_err(|e| ipc_err(name, "node", e))?;
        let service = progress_service(&node, name)?;
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(|e| ipc_err(name, "progress publisher", e))?;
        let notify = notify_service(&node, name)?;
        let notifier = notify
            .notifier_builder()
            .create()
            .map_err(|e| ipc_err(name, "progress notifier", e))?;
        Ok(ProgressOut {
            publisher,
            notifier,
            _service: service,
            _notify: notify,
            _node: node,
            msg_seq: 0,
            count,
        })
    }

    /// Publishes `p` (numbered and stamped here). Losing a message to a transport error
    /// must not stop the run: the goal's outcome is also in Status.
    fn publish(&mut self, mut p: ExecProgress) {
        self.msg_seq += 1;
        p.version = EXECUTOR_PROTOCOL_VERSION;
        p.msg_seq = self.msg_seq;
        p.sent_unix_ns = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        if self.publisher.send_copy(p).is_ok() {
            self.count.fetch_add(1, Ordering::SeqCst);
        }
        let _ = self.notifier.notify();
    }
}

/// A progress message of `kind` for `goal_id`, `received` being its request.
fn message(kind: ProgressKind, goal_id: u64, received: Instant) -> ExecProgress {
    ExecProgress {
        kind: kind as u32,
        goal_id,
        since_request_us: received.elapsed().as_micros() as u64,
        schedule_seq: NO_SCHEDULE_SEQ,
        from_config: NO_CONFIG,
        to_config: NO_CONFIG,
        ..ExecProgress::default()
    }
}

impl Worker {
    fn start(
        opts: &ServiceOptions,
        shared: Arc<Mutex<Shared>>,
        cancel: Arc<AtomicBool>,
        count: Arc<AtomicU64>,
    ) -> Result<Worker, ServiceError> {
        let link = PlannerLink::connect(
            &opts.planner,
            opts.graph.as_deref(),
            opts.exec.connect_timeout,
        )?;
        let mut executor = connect_controller(&opts.controller, opts.exec)?;
        executor.set_cancel(cancel.clone());
        let progress = ProgressOut::open(&opts.name, count)?;
        Ok(Worker {
            link,
            executor,
            last: None,
            shared,
            cancel,
            progress,
        })
    }

    fn run(&mut self, jobs: &Receiver<Job>, shutdown: &AtomicBool) {
        while !shutdown.load(Ordering::SeqCst) {
            match jobs.recv_timeout(IDLE_WAIT) {
                Ok(job) => self.job(job),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
            let state = self.executor.refresh_state();
            lock(&self.shared).controller = state;
        }
    }

    fn job(&mut self, job: Job) {
        let (goal_id, received) = match &job {
            Job::Submit {
                goal_id, received, ..
            }
            | Job::Resume { goal_id, received } => (*goal_id, *received),
        };
        self.progress
            .publish(message(ProgressKind::Accepted, goal_id, received));
        let (ctx, completed) = match job {
            Job::Resume { .. } => match self.last.take() {
                Some(x) => x,
                None => {
                    // The request thread checked; this is only a safety net.
                    self.finish_early(
                        goal_id,
                        received,
                        Outcome::Failed,
                        Some(Reason::StartState),
                        "nothing to resume",
                    );
                    return;
                }
            },
            Job::Submit {
                start,
                goal,
                robust,
                ..
            } => match self.link.plan(start, goal, robust) {
                Ok(ctx) => (ctx, 0),
                Err(e) => {
                    let text = format!("{e}: {}", source_text(&e));
                    self.finish_early(
                        goal_id,
                        received,
                        Outcome::Failed,
                        Some(Reason::Planner),
                        &text,
                    );
                    return;
                }
            },
        };
        if self.cancel.load(Ordering::SeqCst) {
            self.last = Some((ctx, completed));
            self.finish_early(
                goal_id,
                received,
                Outcome::Cancelled,
                None,
                "cancelled before the first command",
            );
            return;
        }
        let mut planned = message(ProgressKind::Planned, goal_id, received);
        planned.steps = ctx.steps() as u32;
        planned.completed_steps = completed as u32;
        planned.from_config = ctx.plan.first().map_or(NO_CONFIG, |s| s.id);
        planned.to_config = ctx.plan.last().map_or(NO_CONFIG, |s| s.id);
        self.progress.publish(planned);
        {
            let mut s = lock(&self.shared);
            if s.state == ExecState::Planning {
                s.state = ExecState::Running;
            }
            s.steps = ctx.steps() as u32;
            s.completed_steps = completed as u32;
        }
        let report = self.execute(goal_id, &ctx, completed, received);
        self.conclude(goal_id, received, ctx, &report);
    }

    fn execute(
        &mut self,
        goal_id: u64,
        ctx: &PlanContext,
        completed: usize,
        received: Instant,
    ) -> RunReport {
        // One controller session per run; the reference instant is the request, so that
        // the report's first command time is the submit-to-first-command time.
        self.executor.renew(received);
        let total = ctx.steps() as u32;
        let (progress, shared) = (&mut self.progress, &self.shared);
        self.executor.run(ctx, completed, &mut |e| {
            let mut m = message(ProgressKind::StepStarted, goal_id, received);
            m.steps = total;
            match &e {
                Event::Placed(id) => {
                    m.kind = ProgressKind::Placed as u32;
                    m.to_config = *id;
                }
                Event::StepStarted { step, from, to, .. } => {
                    m.step = *step as u32;
                    m.from_config = *from;
                    m.to_config = *to;
                    m.completed_steps = *step as u32 - 1;
                    let mut s = lock(shared);
                    s.step = *step as u32;
                }
                Event::CommandSent {
                    step,
                    phase,
                    schedule_seq,
                    seq,
                } => {
                    m.kind = ProgressKind::CommandSent as u32;
                    m.completed_steps = (*step as u32).saturating_sub(1);
                    m.step = *step as u32;
                    m.phase = *phase;
                    m.schedule_seq = *schedule_seq;
                    m.command_seq = *seq;
                    let mut s = lock(shared);
                    s.phase = *phase;
                    s.schedule_seq = *schedule_seq;
                }
                Event::CommandDone {
                    step,
                    phase,
                    schedule_seq,
                    seq,
                    ack,
                } => {
                    m.kind = ProgressKind::CommandDone as u32;
                    m.completed_steps = (*step as u32).saturating_sub(1);
                    m.step = *step as u32;
                    m.phase = *phase;
                    m.schedule_seq = *schedule_seq;
                    m.command_seq = *seq;
                    m.jaw = ack.jaw;
                    if ack.flags & flags::POSE_KNOWN != 0 {
                        m.flags |= progress_flags::POSE_KNOWN;
                        m.base_face = ack.base_face;
                        m.x = ack.x;
                        m.y = ack.y;
                        m.theta = ack.theta;
                    }
                }
                Event::StepDone(r) => {
                    m.kind = ProgressKind::StepDone as u32;
                    m.step = r.step as u32;
                    m.from_config = r.from;
                    m.to_config = r.to;
                    m.completed_steps = r.step as u32;
                    if let Some(p) = r.pose {
                        m.flags |= progress_flags::POSE_KNOWN;
                        m.base_face = p.base_face;
                        m.x = p.x;
                        m.y = p.y;
                        m.theta = p.theta;
                    }
                    let mut s = lock(shared);
                    s.completed_steps = r.step as u32;
                    s.configuration = Some(r.to);
                }
            }
            progress.publish(m);
        })
    }

    /// Records how the goal ended and publishes it.
    fn conclude(&mut self, goal_id: u64, received: Instant, ctx: PlanContext, report: &RunReport) {
        let mut m = message(ProgressKind::Finished, goal_id, received);
        m.steps = report.total_steps as u32;
        m.completed_steps = report.completed_steps as u32;
        let state = self.executor.refresh_state();
        if let Some(st) = state.filter(|s| s.has(flags::POSE_KNOWN)) {
            m.flags |= progress_flags::POSE_KNOWN;
            m.base_face = st.base_face;
            m.x = st.x;
            m.y = st.y;
            m.theta = st.theta;
            m.jaw = st.jaw;
        }
        let here = ctx.plan.get(report.completed_steps).map(|s| s.id);
        let mut s = lock(&self.shared);
        s.controller = state;
        s.completed_steps = report.completed_steps as u32;
        s.steps = report.total_steps as u32;
        match &report.failure {
            None => {
                s.outcome = Some(Outcome::Succeeded);
                s.reason = None;
                s.text = match report.first_command_us {
                    Some(us) => format!("succeeded; first command {:.0} µs after the request", us),
                    None => "succeeded".into(),
                };
                s.configuration = ctx.plan.last().map(|c| c.id);
                s.interrupted = false;
                s.resumable = false;
                s.step = report.total_steps as u32;
                self.last = None;
            }
            Some(f) => {
                s.outcome = Some(f.fault.outcome());
                s.reason = f.fault.reason();
                s.text = f.fault.to_string();
                s.step = f.step as u32;
                s.phase = f.phase.unwrap_or(0);
                s.schedule_seq = f.schedule_seq.unwrap_or(NO_SCHEDULE_SEQ);
                // The object is where the last completed step left it, or, after a pose
                // mismatch, nowhere the plan knows.
                s.configuration = match f.fault {
                    crate::bridge::Fault::PoseMismatch { .. } => None,
                    _ => here,
                };
                s.interrupted = report
                    .sent
                    .iter()
                    .any(|c| c.step as usize == f.step && c.schedule_seq != NO_SCHEDULE_SEQ);
                s.resumable = true;
                m.step = f.step as u32;
                m.phase = f.phase.unwrap_or(0);
                m.schedule_seq = f.schedule_seq.unwrap_or(NO_SCHEDULE_SEQ);
                m.flags |= progress_flags::FAULT;
                m.set_text(&s.text);
                self.last = Some((ctx, f.completed_steps));
            }
        }
        m.outcome = s.outcome.map_or(0, |o| o as u32);
        m.reason = s.reason.map_or(0, |r| r as u32);
        m.to_config = s.configuration.unwrap_or(NO_CONFIG);
        s.state = ExecState::Idle;
        drop(s);
        self.progress.publish(m);
    }

    /// Ends a goal that never reached the controller.
    fn finish_early(
        &mut self,
        goal_id: u64,
        received: Instant,
        outcome: Outcome,
        reason: Option<Reason>,
        text: &str,
    ) {
        let mut m = message(ProgressKind::Finished, goal_id, received);
        m.outcome = outcome as u32;
        m.reason = reason.map_or(0, |r| r as u32);
        m.flags |= progress_flags::FAULT;
        m.set_text(text);
        {
            let mut s = lock(&self.shared);
            s.outcome = Some(outcome);
            s.reason = reason;
            s.text = text.to_string();
            s.resumable = self.last.is_some();
            s.state = ExecState::Idle;
            m.to_config = s.configuration.unwrap_or(NO_CONFIG);
        }
        self.progress.publish(m);
    }
}

/// The causes of an error, joined.
fn source_text(e: &dyn std::error::Error) -> String {
    let mut parts = Vec::new();
    let mut cause = e.source();
    while let Some(c) = cause {
        parts.push(c.to_string());
        cause = c.source();
    }
    parts.join(": ")
}
