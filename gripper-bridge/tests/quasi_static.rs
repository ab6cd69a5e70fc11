//! The simulation and the executor in one process, on the default graph (the bundled
//! tetrahedron on the bundled 5x5 gripper):
//!
//! * §3's claim, checked by the quasi-static simulation alone: from poses inside ICS(b),
//!   closing the jaw ends at b's pose; from poses outside it, or with the jaw opened above
//!   δ*(b), it does not always.
//! * Every sampled edge, and multi-step plans, execute to the planned poses.
//! * The executor's fault handling against injected faults (the same rules the
//!   three-process tests in `tests/tests/bridge.rs` check across processes).
//!
//! The graph is built once per test binary, without distance labels (they change how fast
//! a plan is found, not the plan's length): about a second with `--profile ci`.

use std::io::Write;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use gripper_bridge::bridge::{ExecOptions, Executor, Fault, PlanContext, RunReport};
use gripper_bridge::controller::LocalController;
use gripper_bridge::schedule::COMMANDS_PER_STEP;
use gripper_sim::geometry::{ObjectModel, POSE_TOLERANCE};
use gripper_sim::sim::{SimMotion, SimOptions, World};
use gripper_sim::simcore::{FaultPlan, InjectedFault, SimCore};
use planner_core::graph_file::{write_graph_with, Graph, GraphData, WriteOptions};
use planner_core::pipeline::{build, Built, EdgeMethod, Quiet};
use planner_core::pose;
use planner_core::search::Searcher;
use planner_core::{Gripper, Polyhedron};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use schemas::ipc::{PlanStep, Pose};

struct Fixture {
    built: Built,
    gripper: Gripper,
    steps: Vec<PlanStep>,
    graph: Graph,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let gripper = Gripper::bundled();
        let built = build(
            &Polyhedron::bundled(),
            &gripper,
            ("bundled", "bundled"),
            EdgeMethod::Dominance,
            &Quiet,
        );
        let steps = built
            .enumeration
            .configs
            .iter()
            .enumerate()
            .map(|(i, r)| PlanStep::from_record(i as u32, r, gripper.jaw_max))
            .collect();
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("default.graph");
        let no_labels = WriteOptions {
            label_budget_bytes: 0,
            ..WriteOptions::default()
        };
        let data = GraphData {
            meta: &built.meta,
            configs: &built.enumeration.configs,
            edges: &built.edges,
        };
        write_graph_with(&path, &data, &no_labels).expect("write graph");
        let graph = Graph::open(&path).expect("open graph");
        assert!(!graph.has_labels());
        // The map outlives the file: the directory goes now, not never (a static is
        // not dropped at exit).
        drop(dir);
        Fixture {
            built,
            gripper,
            steps,
            graph,
        }
    })
}

fn model() -> ObjectModel {
    ObjectModel::new(Polyhedron::bundled())
}

fn world(g: &Gripper) -> World {
    World::new(model(), g.clone(), SimOptions::for_gripper(g))
}

/// A log sink the test can read back.
#[derive(Clone, Default)]
struct SharedLog(Arc<Mutex<Vec<u8>>>);

impl Write for SharedLog {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl SharedLog {
    fn lines(&self) -> Vec<serde_json::Value> {
        let bytes = self.0.lock().unwrap_or_else(|e| e.into_inner()).clone();
        String::from_utf8_lossy(&bytes)
            .lines()
            .map(|l| serde_json::from_str(l).expect("log line is JSON"))
            .collect()
    }
}

fn local(g: &Gripper, faults: FaultPlan, log: &SharedLog) -> LocalController {
    LocalController::new(SimCore::new(
        world(g),
        faults,
        Some(Box::new(log.clone())),
        0.0,
    ))
}

fn context(plan: Vec<PlanStep>) -> PlanContext {
    PlanContext::new(plan, fixture().gripper.clone(), model())
}

fn quick() -> ExecOptions {
    ExecOptions {
        ack_timeout: Duration::from_millis(100),
        heartbeat_timeout: Duration::from_millis(50),
        ..ExecOptions::default()
    }
}

/// Closes the jaw from `start_jaw` to δ0(b) with b's pins set and the object at `pose`.
/// `None` if the start itself is not free (a pin inside the object); else whether the
/// object ended at b's pose.
fn close_from(w: &World, b: &PlanStep, pose: Pose, start_jaw: f64) -> Option<bool> {
    let mut w = w.clone();
    // The Place check refuses a start where a pin is already in the object.
    w.execute(&SimMotion::Place {
        pose,
        jaw: start_jaw,
        pins: b.pins.to_vec(),
    })
    .ok()?;
    let g = w.gripper().clone();
    Some(
        match w.simulate(&SimMotion::Jaw {
            target: b.jaw,
            speed: g.approach_speed,
        }) {
            Ok(t) => t.samples.last().and_then(|s| s.pose).is_some_and(|p| {
                w.model().pose_error(&p, &pose::of_step(b)) <= w.model().pose_tolerance()
            }),
            // Jammed or a collision: certainly not at b.
            Err(_) => false,
        },
    )
}

fn sample_near(rng: &mut StdRng, b: &PlanStep, span: f64, turn: f64) -> Pose {
    Pose {
        base_face: b.base_face,
        x: b.x + rng.gen_range(-span..span),
        y: b.y + rng.gen_range(-span..span),
        theta: b.theta + rng.gen_range(-turn..turn),
    }
}

#[test]
fn closing_from_inside_ics_ends_at_b_and_from_outside_not_always() {
    let f = fixture();
    let m = model();
    let w = world(&f.gripper);
    let mut rng = StdRng::seed_from_u64(2024);
    let slack = -m.penetration_tolerance(); // strictly inside, away from the boundary
    let (mut inside, mut inside_ok) = (0usize, 0usize);
    let (mut outside, mut outside_ok) = (0usize, 0usize);
    let (mut above, mut above_ok) = (0usize, 0usize);
    let mut configs = 0;
    while configs < 40 {
        let b = &f.steps[rng.gen_range(0..f.steps.len())];
        let usable = b.jaw_usable;
        if usable - b.jaw < 0.05 {
            continue; // an ICS too thin to sample
        }
        configs += 1;
        let (mut n_in, mut n_out) = (0, 0);
        for _ in 0..4000 {
            if n_in >= 10 && n_out >= 10 {
                break;
            }
            let pose = sample_near(&mut rng, b, 4.0, 0.3);
            let is_in = m.in_v(&f.gripper, b, &pose, usable, slack);
            if is_in && n_in < 10 {
                n_in += 1;
                inside += 1;
                // Inside ICS(b) the start is always free (each pin clears its own face's
                // plane, hence the convex object).
                let reached = close_from(&w, b, pose, usable).expect("free start inside ICS");
                inside_ok += reached as usize;
                assert!(
                    reached,
                    "config {}: from {pose:?} inside ICS(b) closing missed b",
                    b.id
                );
            } else if !is_in && n_out < 10 {
                if let Some(reached) = close_from(&w, b, pose, usable) {
                    n_out += 1;
                    outside += 1;
                    outside_ok += reached as usize;
                }
            }
        }
        // Above δ*: poses caged at a larger jaw but outside V_b(δ*).
        if b.jaw_usable < f.gripper.jaw_max - 1.0 {
            let high =
                (b.jaw_usable + 0.5 * (b.jaw_usable - b.jaw).max(1.0)).min(f.gripper.jaw_max);
            let mut n = 0;
            for _ in 0..4000 {
                if n >= 10 {
                    break;
                }
                let pose = sample_near(&mut rng, b, 6.0, 0.5);
                if m.in_v(&f.gripper, b, &pose, high, slack)
                    && !m.in_v(&f.gripper, b, &pose, usable, 0.0)
                {
                    if let Some(reached) = close_from(&w, b, pose, high) {
                        n += 1;
                        above += 1;
                        above_ok += reached as usize;
                    }
                }
            }
        }
    }
    eprintln!(
        "inside ICS(b): {inside_ok}/{inside} reach b; outside: {outside_ok}/{outside}; \
         in V(δ > δ*) but outside ICS: {above_ok}/{above}"
    );
    assert!(inside >= 200, "too few inside samples: {inside}");
    assert_eq!(inside_ok, inside);
    assert!(
        outside >= 100 && outside_ok < outside,
        "outside ICS(b) every start reached b"
    );
    assert!(
        above >= 50 && above_ok < above,
        "above δ* every start reached b"
    );
}

#[test]
fn sampled_edges_execute_to_the_planned_pose() {
    let f = fixture();
    let mut rng = StdRng::seed_from_u64(5);
    let mut worst = 0.0f64;
    let start = Instant::now();
    let trials = 400;
    for _ in 0..trials {
        let (a, b) = f.built.edges[rng.gen_range(0..f.built.edges.len())];
        let ctx = context(vec![f.steps[a as usize], f.steps[b as usize]]);
        let log = SharedLog::default();
        let mut ex = Executor::new(
            local(&f.gripper, FaultPlan::default(), &log),
            quick(),
            Instant::now(),
        );
        let rep = ex.run(&ctx, 0, &mut |_| {});
        assert!(rep.failure.is_none(), "edge {a} -> {b}: {:?}", rep.failure);
        let err = rep
            .final_pose_error
            .expect("the simulator reports the pose");
        worst = worst.max(err);
        // Place + five commands.
        assert_eq!(rep.sent.len(), 1 + COMMANDS_PER_STEP);
    }
    let tol = POSE_TOLERANCE * model().size();
    eprintln!(
        "{trials} edges: worst final pose error {worst:.3e} ({:.2e} x size; tolerance {tol:.3e}); \
         {:.2} ms per step",
        worst / model().size(),
        start.elapsed().as_secs_f64() * 1e3 / trials as f64
    );
    assert!(worst <= tol);
}

/// A plan of at least `min_steps` steps, found by BFS from random starts.
fn plan_of(min_steps: usize, seed: u64) -> Vec<PlanStep> {
    let f = fixture();
    let mut rng = StdRng::seed_from_u64(seed);
    let mut searcher = Searcher::new(&f.graph);
    for _ in 0..2000 {
        let a = rng.gen_range(0..f.steps.len() as u32);
        let b = rng.gen_range(0..f.steps.len() as u32);
        if let Ok(p) = searcher.plan(a, b, None) {
            if p.steps() >= min_steps {
                return p.path.iter().map(|&i| f.steps[i as usize]).collect();
            }
        }
    }
    panic!("no plan of {min_steps} steps found");
}

#[test]
fn multi_step_plans_execute_and_every_command_is_sent_once_in_order() {
    let f = fixture();
    for seed in 0..5 {
        let plan = plan_of(4, seed);
        let goal = *plan.last().expect("goal");
        let ctx = context(plan);
        let log = SharedLog::default();
        let mut ex = Executor::new(
            local(&f.gripper, FaultPlan::default(), &log),
            quick(),
            Instant::now(),
        );
        let rep = ex.run(&ctx, 0, &mut |_| {});
        assert!(rep.failure.is_none(), "{:?}", rep.failure);
        assert_eq!(rep.completed_steps, ctx.steps());
        let fin = rep.final_pose.expect("pose");
        let p = Pose {
            base_face: fin.base_face,
            x: fin.x,
            y: fin.y,
            theta: fin.theta,
        };
        assert!(model().pose_error(&p, &pose::of_step(&goal)) <= model().pose_tolerance());
        let sched: Vec<u32> = rep.sent.iter().skip(1).map(|s| s.schedule_seq).collect();
        assert_eq!(
            sched,
            (0..(ctx.steps() * COMMANDS_PER_STEP) as u32).collect::<Vec<_>>()
        );
        let seqs: Vec<u64> = ex.controller().received.iter().map(|c| c.seq).collect();
        assert_eq!(seqs, (1..=seqs.len() as u64).collect::<Vec<_>>());
    }
}

/// Runs a 4-step plan with `fault` injected at schedule number `at`.
fn run_with(fault: InjectedFault, at: u32) -> (PlanContext, RunReport, LocalController, SharedLog) {
    let f = fixture();
    let ctx = context(plan_of(4, 42));
    let log = SharedLog::default();
    let faults = FaultPlan {
        faults: vec![(at, fault)],
    };
    let mut ex = Executor::new(local(&f.gripper, faults, &log), quick(), Instant::now());
    let rep = ex.run(&ctx, 0, &mut |_| {});
    (ctx, rep, ex.into_controller(), log)
}

/// What the controller saw: schedule numbers of the commands it received, in order.
fn received(c: &LocalController) -> Vec<u32> {
    c.received.iter().map(|c| c.schedule_seq).collect()
}

fn assert_stopped_at(rep: &RunReport, ctl: &LocalController, at: u32) {
    let f = rep.failure.as_ref().expect("the run must fail");
    let step = at as usize / COMMANDS_PER_STEP + 1;
    assert_eq!(f.step, step, "{f:?}");
    assert_eq!(f.completed_steps, step - 1);
    assert_eq!(f.schedule_seq, Some(at));
    // Nothing after the failing command was sent, nothing skipped, nothing repeated.
    let mut want = vec![u32::MAX];
    want.extend(0..=at);
    assert_eq!(received(ctl), want);
    let sent: Vec<u32> = rep.sent.iter().map(|s| s.schedule_seq).collect();
    assert_eq!(sent, want);
}

#[test]
fn injected_faults_stop_the_run_at_the_failing_command() {
    let at = 7; // step 2, phase 3 (extend)
    let (_, rep, ctl, log) = run_with(InjectedFault::Drop, at);
    assert!(matches!(
        rep.failure.as_ref().map(|f| &f.fault),
        Some(Fault::Timeout { .. })
    ));
    assert_stopped_at(&rep, &ctl, at);
    assert!(log
        .lines()
        .iter()
        .any(|l| l["action"] == "dropped" && l["schedule_seq"] == at));

    let (_, rep, ctl, _) = run_with(InjectedFault::Reject, at);
    match rep.failure.as_ref().map(|f| &f.fault) {
        Some(Fault::Refused { code, .. }) => assert_eq!(code, "injected"),
        other => panic!("{other:?}"),
    }
    assert_stopped_at(&rep, &ctl, at);

    let (_, rep, ctl, _) = run_with(InjectedFault::EStop(Duration::ZERO), at);
    assert!(matches!(
        rep.failure.as_ref().map(|f| &f.fault),
        Some(Fault::EStop { .. })
    ));
    assert_stopped_at(&rep, &ctl, at);

    let (_, rep, ctl, _) = run_with(InjectedFault::Crash, at);
    assert!(matches!(
        rep.failure.as_ref().map(|f| &f.fault),
        Some(Fault::ControllerLost { .. })
    ));
    assert_stopped_at(&rep, &ctl, at);

    // A knock after the approach of step 2 shows as a pose mismatch at the end of step 2.
    let (_, rep, ctl, _) = run_with(InjectedFault::Nudge(0.5), 9);
    let fl = rep.failure.as_ref().expect("mismatch");
    assert!(matches!(fl.fault, Fault::PoseMismatch { .. }), "{fl:?}");
    assert_eq!((fl.step, fl.completed_steps), (2, 1));
    let mut want = vec![u32::MAX];
    want.extend(0..=9);
    assert_eq!(received(&ctl), want);
}

#[test]
fn duplicates_are_executed_once_and_their_acks_ignored() {
    let (ctx, rep, ctl, log) = run_with(InjectedFault::Duplicate, 7);
    assert!(rep.failure.is_none(), "{:?}", rep.failure);
    assert!(rep.ignored_acks >= 1);
    let n = ctx.steps() * COMMANDS_PER_STEP;
    let mut want = vec![u32::MAX];
    want.extend(0..n as u32);
    assert_eq!(received(&ctl), want);
    let lines = log.lines();
    let executed: Vec<u64> = lines
        .iter()
        .filter(|l| l["action"] == "executing")
        .map(|l| l["seq"].as_u64().unwrap_or(0))
        .collect();
    assert_eq!(executed, (1..=n as u64 + 1).collect::<Vec<_>>());
    assert_eq!(
        lines.iter().filter(|l| l["action"] == "duplicate").count(),
        1
    );
}

#[test]
fn a_failed_run_resumes_from_the_last_completed_step() {
    // E-stop during the approach of step 3 (the object partly moved), then resume.
    let at = 2 * COMMANDS_PER_STEP as u32 + 4;
    let (ctx, rep, ctl, log) = run_with(InjectedFault::EStop(Duration::ZERO), at);
    let failure = rep.failure.clone().expect("e-stop");
    assert_eq!(failure.completed_steps, 2);
    // The same executor refuses to go on (latched)...
    // ...a new one (a new session) resumes after step 2.
    let mut ex = Executor::new(ctl, quick(), Instant::now());
    let rep2 = ex.run(&ctx, failure.completed_steps, &mut |_| {});
    assert!(rep2.failure.is_none(), "{:?}", rep2.failure);
    assert_eq!(rep2.completed_steps, ctx.steps());
    // It re-ran step 3 from its first command, with no Place (the controller still held
    // the object, caged by step 3's pins).
    assert_eq!(rep2.sent[0].schedule_seq, 2 * COMMANDS_PER_STEP as u32);
    assert!(rep2
        .final_pose_error
        .is_some_and(|e| e <= model().pose_tolerance()));
    assert!(log.lines().iter().any(|l| l["action"] == "estopped"));
}

#[test]
fn steps_that_are_not_edges_fail_in_the_simulator_and_stop_the_run() {
    // b's pins dropped around an object that is not in ICS(b): they land on it (refused),
    // or the object slips and ends elsewhere (pose mismatch), or gets crushed (jammed).
    let f = fixture();
    let mut rng = StdRng::seed_from_u64(77);
    let mut outcomes = std::collections::BTreeMap::<String, usize>::new();
    let mut tried = 0;
    while tried < 150 {
        let a = &f.steps[rng.gen_range(0..f.steps.len())];
        let b = &f.steps[rng.gen_range(0..f.steps.len())];
        let near = (a.x - b.x).hypot(a.y - b.y) < 6.0;
        if a.id == b.id
            || a.base_face != b.base_face
            || !near
            || f.graph.successors(a.id).contains(&b.id)
        {
            continue;
        }
        tried += 1;
        let ctx = context(vec![*a, *b]);
        let log = SharedLog::default();
        let mut ex = Executor::new(
            local(&f.gripper, FaultPlan::default(), &log),
            quick(),
            Instant::now(),
        );
        let rep = ex.run(&ctx, 0, &mut |_| {});
        let key = match &rep.failure {
            None => "reached b".to_string(),
            Some(fl) => {
                // Whatever failed, nothing was sent after it.
                let last = rep.sent.last().map(|s| s.schedule_seq);
                if let Some(at) = fl.schedule_seq {
                    assert_eq!(last, Some(at));
                } else {
                    assert!(matches!(fl.fault, Fault::PoseMismatch { .. }));
                    assert_eq!(last, Some(COMMANDS_PER_STEP as u32 - 1));
                }
                match &fl.fault {
                    Fault::Refused { code, .. } => format!("refused: {code}"),
                    Fault::PoseMismatch { .. } => "pose mismatch".to_string(),
                    other => format!("{other}"),
                }
            }
        };
        *outcomes.entry(key).or_default() += 1;
    }
    eprintln!("150 steps a -> b that are not edges: {outcomes:?}");
    assert!(outcomes.get("refused: pin_collision").copied().unwrap_or(0) > 0);
    assert!(outcomes.get("pose mismatch").copied().unwrap_or(0) > 0);
    assert!(outcomes.get("reached b").copied().unwrap_or(0) < 150);
}

/// A command that would put a pin's tip sphere into the bottom plate is refused with
/// `pin_into_plate`, object or not, and nothing moves; the same pin one step shorter
/// executes.
#[test]
fn the_controller_refuses_a_pin_into_the_bottom_plate() {
    use gripper_bridge::controller::Controller;
    use schemas::controller::{
        Ack, AckStatus, Command, CommandKind, FaultCode, CONTROLLER_PROTOCOL_VERSION,
    };
    let g = fixture().gripper.clone();
    let log = SharedLog::default();
    let mut ctl = local(&g, FaultPlan::default(), &log);
    let mut seq = 0;
    let mut send = |ctl: &mut LocalController, kind: CommandKind, jaw: f64, pins: &[[u32; 3]]| {
        seq += 1;
        let mut c = Command {
            version: CONTROLLER_PROTOCOL_VERSION,
            kind: kind as u32,
            session: 7,
            seq,
            pin_count: pins.len() as u32,
            ..Command::default()
        };
        c.pins[..pins.len()].copy_from_slice(pins);
        match kind {
            CommandKind::Place => {
                // The object far from pin (0, 0), so only the plate can object.
                (c.x, c.y, c.theta, c.jaw) = (30.0, 30.0, 0.0, jaw);
            }
            CommandKind::Jaw => (c.jaw, c.speed) = (jaw, g.jaw_speed),
            CommandKind::Pins => c.speed = g.pin_speed,
            CommandKind::Halt => {}
        }
        ctl.send(&c).expect("delivered");
        let ack: Ack = ctl.try_ack().expect("transport").expect("an answer");
        ack.validate().expect("a valid ack")
    };
    let jaw = 30.0;
    assert_eq!(
        send(&mut ctl, CommandKind::Place, jaw, &[]).0,
        AckStatus::Done
    );
    // Tip centre at jaw - k h: extension 7 leaves it at 2 mm, 8 would put it at -2 mm.
    let deep = ((jaw - g.pin_radius) / g.height_step).floor() as u32 + 1;
    let ok = send(&mut ctl, CommandKind::Pins, 0.0, &[[0, 0, deep - 1]]);
    assert_eq!(ok.0, AckStatus::Done);
    let (status, fault) = send(&mut ctl, CommandKind::Pins, 0.0, &[[0, 0, deep]]);
    assert_eq!(
        (status, fault),
        (AckStatus::Refused, Some(FaultCode::PinIntoPlate))
    );
    let pins = ctl.core().world().extended_pins();
    let held = (deep - 1) as f64 * g.height_step;
    assert!(
        pins.len() == 1 && (pins[0].2 - held).abs() < 1e-12,
        "the refused command moved a pin: {pins:?}"
    );
}
