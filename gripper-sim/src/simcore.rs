//! The simulated controller's logic, without transport or timing: sessions and sequence
//! numbers, the fault latch, fault injection, and the [`World`] it drives.
//!
//! The rules for a received command, in order (see [`schemas::controller`]):
//!
//! 1. A malformed command is refused ([`FaultCode::Malformed`]).
//! 2. A new session must start at seq 1 (else [`FaultCode::SequenceGap`]); it clears the
//!    latch of the previous session — the simulator's stand-in for an operator re-enabling
//!    the controller.
//! 3. Within a session: a repeat of the last seq is acknowledged again as
//!    [`AckStatus::Duplicate`] and not executed; an older seq is ignored; a gap is refused
//!    ([`FaultCode::SequenceGap`]).
//! 4. A [`CommandKind::Halt`] is obeyed in every case (it moves nothing): it is
//!    acknowledged Done and latches the session. One that arrives during a motion stops
//!    that motion first ([`SimCore::halt`]; the process loop looks for it).
//! 5. While the e-stop is pressed every command is answered [`AckStatus::EStop`]; after a
//!    refusal or an e-stop, every further command of the session is refused
//!    ([`FaultCode::Latched`]): the controller holds where it is.
//! 6. Otherwise the motion is simulated; a fault refuses it (nothing moves), else it
//!    becomes a [`Job`] that the caller plays out and hands back to [`SimCore::finish`].
//!
//! Fault injection ([`FaultPlan`]) acts on the schedule number of a command, so that a
//! test can name "the extend of step 3" as `seq 12` from `gripper-bridge schedule`.

use std::io::Write;
use std::time::Duration;

use schemas::controller::{
    flags, Ack, AckStatus, Command, CommandKind, FaultCode, PinState, State,
    CONTROLLER_PROTOCOL_VERSION, MAX_REPORTED_PINS,
};
use serde_json::json;

use crate::sim::{SimFault, SimMotion, Trajectory, World};

/// One injected fault, acting on the command with schedule number `seq`.
#[derive(Clone, Debug, PartialEq)]
pub enum InjectedFault {
    /// The command is lost: never executed, never acknowledged.
    Drop,
    /// The command is refused with [`FaultCode::Injected`].
    Reject,
    /// The command is delivered twice (the second is a duplicate, acknowledged again).
    Duplicate,
    /// The acknowledgement is sent this much later than the motion ends.
    Delay(Duration),
    /// An emergency stop halfway through the motion, held pressed for this long.
    EStop(Duration),
    /// The simulator process dies (abort) on receiving the command.
    Crash,
    /// After the command, the object is knocked this far along x (a disturbance the
    /// bridge must notice as a pose mismatch).
    Nudge(f64),
}

/// The faults to inject, by schedule number.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FaultPlan {
    /// `(schedule seq, fault)`; each fires once.
    pub faults: Vec<(u32, InjectedFault)>,
}

impl FaultPlan {
    /// Parses `KIND@SEQ[:ARG]`: `drop@7`, `reject@7`, `duplicate@7`, `delay@7:400` (ms),
    /// `estop@7[:MS]` (held pressed, default 200 ms), `crash@7`, `nudge@7:0.5` (length).
    pub fn parse_one(spec: &str) -> Result<(u32, InjectedFault), String> {
        let bad = || {
            format!(
                "invalid fault `{spec}`: expected KIND@SEQ[:ARG] with KIND one of drop, reject, \
                 duplicate, delay, estop, crash, nudge"
            )
        };
        let (kind, rest) = spec.split_once('@').ok_or_else(bad)?;
        let (seq, arg) = match rest.split_once(':') {
            Some((s, a)) => (s, Some(a)),
            None => (rest, None),
        };
        let seq: u32 = seq.parse().map_err(|_| bad())?;
        let ms = |a: Option<&str>, default: Option<u64>| -> Result<Duration, String> {
            match (a, default) {
                (Some(a), _) => a
                    .parse::<u64>()
                    .map(Duration::from_millis)
                    .map_err(|_| bad()),
                (None, Some(d)) => Ok(Duration::from_millis(d)),
                (None, None) => Err(bad()),
            }
        };
        let fault = match kind {
            "drop" => InjectedFault::Drop,
            "reject" => InjectedFault::Reject,
            "duplicate" => InjectedFault::Duplicate,
            "delay" => InjectedFault::Delay(ms(arg, None)?),
            "estop" => InjectedFault::EStop(ms(arg, Some(200))?),
            "crash" => InjectedFault::Crash,
            "nudge" => {
                let d: f64 = arg.ok_or_else(bad)?.parse().map_err(|_| bad())?;
                if !d.is_finite() {
                    return Err(bad());
                }
                InjectedFault::Nudge(d)
            }
            _ => return Err(bad()),
        };
        if arg.is_some()
            && matches!(
                fault,
                InjectedFault::Drop
                    | InjectedFault::Reject
                    | InjectedFault::Duplicate
                    | InjectedFault::Crash
            )
        {
            return Err(bad());
        }
        Ok((seq, fault))
    }

    fn take(&mut self, seq: u32) -> Vec<InjectedFault> {
        let mut out = Vec::new();
        self.faults.retain(|(s, f)| {
            if *s == seq {
                out.push(f.clone());
                false
            } else {
                true
            }
        });
        out
    }
}

/// A command accepted for execution.
#[derive(Clone, Debug)]
pub struct Job {
    /// The command.
    pub command: Command,
    /// The motion.
    pub motion: SimMotion,
    /// Its simulated trajectory.
    pub trajectory: Trajectory,
    /// Microseconds spent simulating it.
    pub compute_us: u64,
    /// Deliver the command a second time after it finishes.
    pub duplicate: bool,
    /// Hold the acknowledgement back this long.
    pub ack_delay: Duration,
    /// Stop halfway with an e-stop held this long.
    pub estop: Option<Duration>,
    /// Knock the object along x after the command.
    pub nudge: Option<f64>,
}

/// What to do with a received command.
#[derive(Clone, Debug)]
pub enum Received {
    /// Nothing (lost by injection, or a stale repeat).
    Ignore,
    /// Send this acknowledgement now (refusal, duplicate).
    Reply(Box<Ack>),
    /// Execute: play the job out, then [`SimCore::finish`] it.
    Start(Box<Job>),
    /// Die now (injected crash).
    Crash,
}

/// The simulated controller's state machine.
pub struct SimCore {
    world: World,
    faults: FaultPlan,
    log: Option<Box<dyn Write + Send>>,
    time_scale: f64,
    session: u64,
    last_seq: u64,
    last_ack: Option<Ack>,
    latched: bool,
    estop_pressed: bool,
    heartbeat: u64,
}

impl SimCore {
    /// A controller driving `world`, injecting `faults`, logging every received command
    /// as a JSON line to `log`. `time_scale` is only reported.
    pub fn new(
        world: World,
        faults: FaultPlan,
        log: Option<Box<dyn Write + Send>>,
        time_scale: f64,
    ) -> SimCore {
        SimCore {
            world,
            faults,
            log,
            time_scale,
            session: 0,
            last_seq: 0,
            last_ack: None,
            latched: false,
            estop_pressed: false,
            heartbeat: 0,
        }
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Presses (true) or releases (false) the emergency stop. Pressing latches the
    /// session.
    pub fn set_estop(&mut self, pressed: bool) {
        self.estop_pressed = pressed;
        if pressed {
            self.latched = true;
        }
    }

    /// Whether the e-stop is pressed.
    pub fn estop_pressed(&self) -> bool {
        self.estop_pressed
    }

    fn log(&mut self, c: &Command, action: &str, detail: &str) {
        let pose = self
            .world
            .object()
            .map(|p| json!({"base_face": p.base_face, "x": p.x, "y": p.y, "theta": p.theta}));
        let jaw = self.world.jaw();
        if let Some(w) = self.log.as_mut() {
            let line = json!({
                "pose": pose,
                "jaw": jaw,
                "session": c.session,
                "seq": c.seq,
                "schedule_seq": c.schedule_seq,
                "step": c.step,
                "phase": c.phase,
                "kind": c.kind,
                "action": action,
                "detail": detail,
            });
            // The log is evidence for tests and people; losing a line must not stop the
            // controller, and a crash right after must still find it on disk.
            let _ = writeln!(w, "{line}");
            let _ = w.flush();
        }
    }

    fn base_ack(&self, c: &Command, status: AckStatus) -> Ack {
        let mut a = Ack {
            version: CONTROLLER_PROTOCOL_VERSION,
            status: status as u32,
            session: c.session,
            seq: c.seq,
            schedule_seq: c.schedule_seq,
            flags: self.flags(false),
            jaw: self.world.jaw(),
            ..Ack::default()
        };
        if let Some(p) = self.world.object() {
            a.base_face = p.base_face;
            a.x = p.x;
            a.y = p.y;
            a.theta = p.theta;
        }
        a
    }

    fn refuse(&mut self, c: &Command, code: FaultCode, text: &str) -> Received {
        self.latched = true;
        let mut a = self.base_ack(c, AckStatus::Refused);
        a.fault = code as u32;
        a.flags = self.flags(false);
        a.set_text(text);
        self.log(c, "refused", text);
        self.last_ack = Some(a);
        Received::Reply(Box::new(a))
    }

    /// Decides what to do with a command just received.
    pub fn receive(&mut self, c: &Command) -> Received {
        if let Err(e) = c.validate() {
            let text = e.to_string();
            if c.session != 0 && c.session == self.session {
                self.last_seq = self.last_seq.max(c.seq);
            }
            return self.refuse(c, FaultCode::Malformed, &text);
        }
        if c.session != self.session {
            if c.seq != 1 {
                let text = format!("new session {} starts at seq {}, not 1", c.session, c.seq);
                return self.refuse(c, FaultCode::SequenceGap, &text);
            }
            self.session = c.session;
            self.last_seq = 0;
            self.last_ack = None;
            self.latched = false;
        }
        if c.seq == self.last_seq {
            self.log(c, "duplicate", "acknowledged again, not executed");
            let mut a = self
                .last_ack
                .unwrap_or_else(|| self.base_ack(c, AckStatus::Done));
            a.status = AckStatus::Duplicate as u32;
            a.fault = 0;
            return Received::Reply(Box::new(a));
        }
        if c.seq < self.last_seq {
            self.log(c, "stale", "older than the last command, ignored");
            return Received::Ignore;
        }
        if c.seq > self.last_seq + 1 {
            let text = format!("seq {} after {}: a command was lost", c.seq, self.last_seq);
            self.last_seq = c.seq;
            return self.refuse(c, FaultCode::SequenceGap, &text);
        }
        if c.kind == CommandKind::Halt as u32 {
            // A Halt is always obeyed, latched or not: it asks for nothing to move. It
            // latches the session so that nothing sent after it is executed.
            self.last_seq = c.seq;
            self.latched = true;
            let mut a = self.base_ack(c, AckStatus::Done);
            a.set_text("halted: jaw and pins held");
            self.log(c, "halt", "nothing in motion; holding");
            self.last_ack = Some(a);
            return Received::Reply(Box::new(a));
        }
        let injected = self.faults.take(c.schedule_seq);
        if injected.contains(&InjectedFault::Crash) {
            self.log(c, "crash", "injected crash");
            return Received::Crash;
        }
        if injected.contains(&InjectedFault::Drop) {
            self.log(c, "dropped", "injected loss");
            return Received::Ignore;
        }
        self.last_seq = c.seq;
        if self.estop_pressed {
            let mut a = self.base_ack(c, AckStatus::EStop);
            a.set_text("the emergency stop is pressed: nothing moves");
            self.latched = true;
            self.log(c, "refused", "e-stop pressed");
            self.last_ack = Some(a);
            return Received::Reply(Box::new(a));
        }
        if self.latched {
            return self.refuse(
                c,
                FaultCode::Latched,
                "the controller is latched after a refusal or an e-stop in this session",
            );
        }
        if injected.contains(&InjectedFault::Reject) {
            return self.refuse(c, FaultCode::Injected, "injected refusal");
        }
        let motion = match SimMotion::from_command(c) {
            Ok(m) => m,
            Err(SimFault { code, message }) => return self.refuse(c, code, &message),
        };
        let start = std::time::Instant::now();
        let trajectory = match self.world.simulate(&motion) {
            Ok(t) => t,
            Err(SimFault { code, message }) => return self.refuse(c, code, &message),
        };
        let compute_us = start.elapsed().as_micros() as u64;
        let mut job = Job {
            command: *c,
            motion,
            trajectory,
            compute_us,
            duplicate: false,
            ack_delay: Duration::ZERO,
            estop: None,
            nudge: None,
        };
        for f in injected {
            match f {
                InjectedFault::Duplicate => job.duplicate = true,
                InjectedFault::Delay(d) => job.ack_delay = d,
                InjectedFault::EStop(d) => job.estop = Some(d),
                InjectedFault::Nudge(d) => job.nudge = Some(d),
                _ => {}
            }
        }
        self.log(c, "executing", "");
        Received::Start(Box::new(job))
    }

    /// Commits `job` up to trajectory sample `index` (its last unless stopped) and returns
    /// its acknowledgement: Done, or EStop if `estopped`.
    pub fn finish(&mut self, job: &Job, index: usize, estopped: bool, motion_us: u64) -> Ack {
        self.world.apply(&job.trajectory, index, Some(&job.motion));
        if let Some(d) = job.nudge {
            if let Some(mut p) = self.world.object() {
                p.x += d;
                self.world.set_object_unchecked(Some(p));
            }
        }
        let status = if estopped {
            self.latched = true;
            AckStatus::EStop
        } else {
            AckStatus::Done
        };
        let mut a = self.base_ack(&job.command, status);
        a.compute_us = job.compute_us;
        a.motion_us = motion_us;
        if estopped {
            a.set_text("motion halted, jaw and pins held");
        }
        self.last_ack = Some(a);
        let c = job.command;
        self.log(&c, if estopped { "estopped" } else { "done" }, "");
        a
    }

    /// Commits `job` up to trajectory sample `index`, where a Halt stopped it, latches
    /// the session and returns the job's acknowledgement ([`AckStatus::Halted`]).
    pub fn halt(&mut self, job: &Job, index: usize, motion_us: u64) -> Ack {
        self.world.apply(&job.trajectory, index, Some(&job.motion));
        self.latched = true;
        let mut a = self.base_ack(&job.command, AckStatus::Halted);
        a.compute_us = job.compute_us;
        a.motion_us = motion_us;
        a.set_text("motion halted on request, jaw and pins held");
        self.last_ack = Some(a);
        let c = job.command;
        self.log(&c, "halted", &format!("at sample {index}"));
        a
    }

    fn flags(&self, busy: bool) -> u32 {
        let mut f = flags::SIMULATED;
        if self.world.object().is_some() {
            f |= flags::POSE_KNOWN | flags::HAS_OBJECT;
        }
        if self.estop_pressed {
            f |= flags::ESTOP;
        }
        if self.latched {
            f |= flags::LATCHED;
        }
        if busy {
            f |= flags::BUSY;
        }
        f
    }

    /// The state report, optionally mid-way through `job` at sample `index`.
    pub fn state(&mut self, during: Option<(&Job, usize)>) -> State {
        self.heartbeat += 1;
        let mut s = State {
            version: CONTROLLER_PROTOCOL_VERSION,
            flags: self.flags(during.is_some()),
            session: self.session,
            last_seq: self.last_seq,
            heartbeat: self.heartbeat,
            time_scale: self.time_scale,
            jaw: self.world.jaw(),
            ..State::default()
        };
        let mut pins = self.world.extended_pins();
        let mut pose = self.world.object();
        if let Some((job, index)) = during {
            s.executing_seq = job.command.seq;
            if let Some(sample) = job.trajectory.samples.get(index) {
                s.jaw = sample.jaw;
                pose = sample.pose;
                let rows = self.world.gripper().grid[1];
                for (&pin, &e) in job.trajectory.moving.iter().zip(&sample.ext) {
                    let (q, r) = ((pin as u32) / rows, (pin as u32) % rows);
                    pins.retain(|p| (p.0, p.1) != (q, r));
                    if e > 0.0 {
                        pins.push((q, r, e));
                    }
                }
                pins.sort_by_key(|p| (p.0, p.1));
            }
        }
        if let Some(p) = pose {
            s.base_face = p.base_face;
            s.x = p.x;
            s.y = p.y;
            s.theta = p.theta;
        }
        s.extended_total = pins.len() as u32;
        for (slot, (q, r, e)) in s.pins.iter_mut().zip(pins.iter().take(MAX_REPORTED_PINS)) {
            *slot = PinState {
                q: *q,
                r: *r,
                extension: *e,
            };
        }
        s.pin_count = pins.len().min(MAX_REPORTED_PINS) as u32;
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_specs_parse() {
        assert_eq!(FaultPlan::parse_one("drop@7"), Ok((7, InjectedFault::Drop)));
        assert_eq!(
            FaultPlan::parse_one("delay@3:250"),
            Ok((3, InjectedFault::Delay(Duration::from_millis(250))))
        );
        assert_eq!(
            FaultPlan::parse_one("estop@0"),
            Ok((0, InjectedFault::EStop(Duration::from_millis(200))))
        );
        assert_eq!(
            FaultPlan::parse_one("nudge@4:0.5"),
            Ok((4, InjectedFault::Nudge(0.5)))
        );
        for bad in [
            "drop",
            "drop@x",
            "delay@3",
            "explode@1",
            "drop@1:5",
            "nudge@1:nan",
        ] {
            assert!(FaultPlan::parse_one(bad).is_err(), "{bad}");
        }
    }
}
