//! A plan as timed gripper commands.
//!
//! Step `i` (1-based) takes configuration `a = s_{i-1}` to `b = s_i` in the four phases of
//! `model.md` ("Plan and its execution"), as five commands:
//!
//! | phase | name       | command                                        | speed            |
//! |-------|------------|------------------------------------------------|------------------|
//! | 1     | `open`     | jaw to δ_hi = max(δ0(a), δ'(b))                | `jaw_speed`      |
//! | 2     | `retract`  | a's three pins to extension 0, together         | `pin_speed`      |
//! | 3     | `extend`   | b's three pins to their extensions, together    | `pin_speed`      |
//! | 4     | `close`    | jaw down to δ'(b)                              | `jaw_speed`      |
//! | 4     | `approach` | jaw down to δ0(b)                              | `approach_speed` |
//!
//! Every step has all five, a zero-length move included (duration 0), so that command
//! `seq = 5 (i - 1) + j` is the same for every plan of the same length and nothing is
//! ever skipped. Commands follow each other without overlap: each starts
//! (`time_from_start`, seconds from the plan's start, as in a ROS
//! `JointTrajectoryPoint`) when the previous one ends, and lasts its distance over its
//! speed (pins moving together take the time of the longest travel).

use planner_core::Gripper;
use schemas::controller::{Command, CommandKind, CONTROLLER_PROTOCOL_VERSION, NO_SCHEDULE_SEQ};
use schemas::ipc::PlanStep;
use serde::Serialize;

/// Commands per plan step.
pub const COMMANDS_PER_STEP: usize = 5;

/// The phases of a step (phase 4 has two segments).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// 1: jaw up to δ_hi.
    Open,
    /// 2: a's pins retract.
    Retract,
    /// 3: b's pins extend.
    Extend,
    /// 4, first segment: jaw down to δ'(b) at jaw speed.
    Close,
    /// 4, second segment: jaw down to δ0(b) at approach speed.
    Approach,
}

impl Phase {
    /// The phase number of `model.md` (1..=4).
    pub fn number(self) -> u32 {
        match self {
            Phase::Open => 1,
            Phase::Retract => 2,
            Phase::Extend => 3,
            Phase::Close | Phase::Approach => 4,
        }
    }

    /// The phase of the `j`-th command of a step.
    pub fn of_index(j: usize) -> Phase {
        match j {
            0 => Phase::Open,
            1 => Phase::Retract,
            2 => Phase::Extend,
            3 => Phase::Close,
            _ => Phase::Approach,
        }
    }
}

/// One pin's move.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PinMove {
    /// Grid column.
    pub q: u32,
    /// Grid row.
    pub r: u32,
    /// Extension before (steps).
    pub from: u32,
    /// Extension after (steps).
    pub to: u32,
}

/// What a scheduled command moves.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Motion {
    /// The jaw from `from` to `to`.
    Jaw {
        /// Separation before.
        from: f64,
        /// Separation after.
        to: f64,
    },
    /// Pins together.
    Pins {
        /// The moves.
        pins: Vec<PinMove>,
    },
}

/// One timed command of the schedule.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScheduledCommand {
    /// Number in the schedule, from 0.
    pub seq: u32,
    /// Plan step, from 1.
    pub step: u32,
    /// The step's source configuration.
    pub from_config: u32,
    /// The step's target configuration.
    pub to_config: u32,
    /// The phase.
    pub phase: Phase,
    /// The phase number of `model.md`.
    pub phase_number: u32,
    /// What moves.
    #[serde(flatten)]
    pub motion: Motion,
    /// Speed (length units per second).
    pub speed: f64,
    /// Start, seconds from the plan's start.
    pub time_from_start: f64,
    /// Duration in seconds.
    pub duration: f64,
}

impl ScheduledCommand {
    /// The wire command for session `session` and session number `seq` (the controller's
    /// sequence, not the schedule's).
    pub fn to_wire(&self, session: u64, seq: u64) -> Command {
        let mut c = Command {
            version: CONTROLLER_PROTOCOL_VERSION,
            session,
            seq,
            schedule_seq: self.seq,
            step: self.step,
            phase: self.phase_number,
            speed: self.speed,
            duration: self.duration,
            time_from_start: self.time_from_start,
            ..Command::default()
        };
        match &self.motion {
            Motion::Jaw { to, .. } => {
                c.kind = CommandKind::Jaw as u32;
                c.jaw = *to;
            }
            Motion::Pins { pins } => {
                c.kind = CommandKind::Pins as u32;
                c.pin_count = pins.len() as u32;
                for (slot, p) in c.pins.iter_mut().zip(pins) {
                    *slot = [p.q, p.r, p.to];
                }
            }
        }
        c
    }
}

/// The Place command that puts a simulated object at configuration `s` (pins extended, jaw
/// at δ0): how a run starts on a simulator that holds no object.
pub fn place_command(s: &PlanStep, session: u64, seq: u64) -> Command {
    let mut c = Command {
        version: CONTROLLER_PROTOCOL_VERSION,
        kind: CommandKind::Place as u32,
        session,
        seq,
        schedule_seq: NO_SCHEDULE_SEQ,
        pin_count: 3,
        pins: s.pins,
        base_face: s.base_face,
        jaw: s.jaw,
        x: s.x,
        y: s.y,
        theta: s.theta,
        ..Command::default()
    };
    c.step = 0;
    c
}

/// The step number of the capture's commands: they come before step 1 of the plan.
pub const CAPTURE_STEP: u32 = 0;

/// The configuration id the capture's commands name as their source: the object lies on
/// the plate, held by no configuration.
pub const NO_CONFIG: u32 = u32::MAX;

/// The commands that capture an object lying on the plate with no pin set, in a box that
/// configuration `b` captures (`model.md`, "Capture and robustness"): jaw up to at least
/// δ'(b) (from `jaw_now`, where the controller reports it), b's pins out, jaw down to δ'(b)
/// at jaw speed, then to δ0(b) at approach speed. Four commands of step
/// [`CAPTURE_STEP`], outside the plan's numbering ([`NO_SCHEDULE_SEQ`]), so that the
/// plan's commands keep their schedule numbers whether it starts with a capture or not;
/// times count from the capture's start, and a zero-length move is kept (duration 0) so
/// that a capture is always the same four commands.
pub fn capture_commands(b: &PlanStep, jaw_now: f64, gripper: &Gripper) -> Vec<ScheduledCommand> {
    let h = gripper.height_step;
    let hi = jaw_now.max(b.jaw_usable);
    let extend: Vec<PinMove> = b
        .pins
        .iter()
        .map(|&[q, r, k]| PinMove {
            q,
            r,
            from: 0,
            to: k,
        })
        .collect();
    let pin_time = extend
        .iter()
        .map(|p| p.to as f64 * h / gripper.pin_speed)
        .fold(0.0, f64::max);
    let phases = [
        (
            Phase::Open,
            Motion::Jaw {
                from: jaw_now,
                to: hi,
            },
            gripper.jaw_speed,
        ),
        (
            Phase::Extend,
            Motion::Pins { pins: extend },
            gripper.pin_speed,
        ),
        (
            Phase::Close,
            Motion::Jaw {
                from: hi,
                to: b.jaw_usable,
            },
            gripper.jaw_speed,
        ),
        (
            Phase::Approach,
            Motion::Jaw {
                from: b.jaw_usable,
                to: b.jaw,
            },
            gripper.approach_speed,
        ),
    ];
    let mut t = 0.0;
    phases
        .into_iter()
        .map(|(phase, motion, speed)| {
            let duration = match &motion {
                Motion::Jaw { from, to } => (from - to).abs() / speed,
                Motion::Pins { .. } => pin_time,
            };
            let c = ScheduledCommand {
                seq: NO_SCHEDULE_SEQ,
                step: CAPTURE_STEP,
                from_config: NO_CONFIG,
                to_config: b.id,
                phase,
                phase_number: phase.number(),
                motion,
                speed,
                time_from_start: t,
                duration,
            };
            t += duration;
            c
        })
        .collect()
}

/// A plan's schedule.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Schedule {
    /// The configuration ids s0..sn.
    pub path: Vec<u32>,
    /// Number of steps.
    pub steps: usize,
    /// The commands, `COMMANDS_PER_STEP` per step, in order.
    pub commands: Vec<ScheduledCommand>,
    /// Nominal duration of the whole plan, seconds.
    pub total_duration: f64,
}

impl Schedule {
    /// The commands of step `step` (1-based).
    pub fn step_commands(&self, step: usize) -> &[ScheduledCommand] {
        let lo = (step.saturating_sub(1) * COMMANDS_PER_STEP).min(self.commands.len());
        let hi = (step * COMMANDS_PER_STEP).min(self.commands.len());
        &self.commands[lo..hi]
    }
}

/// The schedule of plan `plan` (configurations s0..sn) on `gripper`.
pub fn build_schedule(plan: &[PlanStep], gripper: &Gripper) -> Schedule {
    let h = gripper.height_step;
    let mut commands = Vec::with_capacity(plan.len().saturating_sub(1) * COMMANDS_PER_STEP);
    let mut t = 0.0;
    for (i, pair) in plan.windows(2).enumerate() {
        let (a, b) = (&pair[0], &pair[1]);
        let step = i as u32 + 1;
        let hi = a.jaw.max(b.jaw_usable);
        let pin_time = |pins: &[PinMove]| {
            pins.iter()
                .map(|p| (p.from as f64 - p.to as f64).abs() * h / gripper.pin_speed)
                .fold(0.0, f64::max)
        };
        let retract: Vec<PinMove> = a
            .pins
            .iter()
            .map(|&[q, r, k]| PinMove {
                q,
                r,
                from: k,
                to: 0,
            })
            .collect();
        let extend: Vec<PinMove> = b
            .pins
            .iter()
            .map(|&[q, r, k]| PinMove {
                q,
                r,
                from: 0,
                to: k,
            })
            .collect();
        let phases = [
            (
                Motion::Jaw {
                    from: a.jaw,
                    to: hi,
                },
                gripper.jaw_speed,
            ),
            (Motion::Pins { pins: retract }, gripper.pin_speed),
            (Motion::Pins { pins: extend }, gripper.pin_speed),
            (
                Motion::Jaw {
                    from: hi,
                    to: b.jaw_usable,
                },
                gripper.jaw_speed,
            ),
            (
                Motion::Jaw {
                    from: b.jaw_usable,
                    to: b.jaw,
                },
                gripper.approach_speed,
            ),
        ];
        for (j, (motion, speed)) in phases.into_iter().enumerate() {
            let duration = match &motion {
                Motion::Jaw { from, to } => (from - to).abs() / speed,
                Motion::Pins { pins } => pin_time(pins),
            };
            let phase = Phase::of_index(j);
            commands.push(ScheduledCommand {
                seq: (i * COMMANDS_PER_STEP + j) as u32,
                step,
                from_config: a.id,
                to_config: b.id,
                phase,
                phase_number: phase.number(),
                motion,
                speed,
                time_from_start: t,
                duration,
            });
            t += duration;
        }
    }
    Schedule {
        path: plan.iter().map(|s| s.id).collect(),
        steps: plan.len().saturating_sub(1),
        commands,
        total_duration: t,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(id: u32, jaw: f64, usable: f64, pins: [[u32; 3]; 3]) -> PlanStep {
        PlanStep {
            id,
            pins,
            jaw,
            jaw_usable: usable,
            ..PlanStep::default()
        }
    }

    #[test]
    fn phases_timing_and_numbering_follow_the_model() {
        let g = Gripper::bundled();
        let a = step(3, 30.0, 34.0, [[0, 0, 2], [1, 0, 5], [2, 2, 1]]);
        let b = step(8, 28.0, 36.0, [[0, 1, 3], [2, 0, 4], [1, 2, 2]]);
        let c = step(9, 40.0, 41.0, [[0, 0, 1], [3, 0, 2], [1, 3, 3]]);
        let s = build_schedule(&[a, b, c], &g);
        assert_eq!(s.steps, 2);
        assert_eq!(s.commands.len(), 10);
        assert_eq!(s.step_commands(2)[0].seq, 5);
        let first = &s.commands[..5];
        // δ_hi = max(30, 36) = 36: 6 mm at 20 mm/s.
        assert_eq!(
            first[0].motion,
            Motion::Jaw {
                from: 30.0,
                to: 36.0
            }
        );
        assert!((first[0].duration - 0.3).abs() < 1e-12);
        // Retract: the longest travel is 5 steps of 4 mm at 10 mm/s.
        assert!((first[1].duration - 2.0).abs() < 1e-12);
        assert!((first[2].duration - 1.6).abs() < 1e-12);
        // δ_hi == δ'(b): a zero-length close, still scheduled.
        assert_eq!(first[3].duration, 0.0);
        assert_eq!(
            first[4].motion,
            Motion::Jaw {
                from: 36.0,
                to: 28.0
            }
        );
        assert!((first[4].duration - 4.0).abs() < 1e-12);
        assert_eq!(first[4].speed, g.approach_speed);
        // Back to back, no gaps.
        for w in s.commands.windows(2) {
            assert!((w[0].time_from_start + w[0].duration - w[1].time_from_start).abs() < 1e-12);
        }
        // Step 2: δ0(a) = 28 < δ'(c) = 41, so δ_hi = 41, then 4a is zero again; with a
        // larger δ0(a) the close segment takes the difference.
        let second = s.step_commands(2);
        assert_eq!(
            second[0].motion,
            Motion::Jaw {
                from: 28.0,
                to: 41.0
            }
        );
        let s2 = build_schedule(&[c, b], &g);
        assert_eq!(
            s2.commands[0].motion,
            Motion::Jaw {
                from: 40.0,
                to: 40.0
            }
        );
        assert_eq!(
            s2.commands[3].motion,
            Motion::Jaw {
                from: 40.0,
                to: 36.0
            }
        );
        let wire = s.commands[2].to_wire(77, 4);
        assert_eq!(wire.validate(), Ok(CommandKind::Pins));
        assert_eq!(wire.pins, b.pins);
        assert_eq!(wire.schedule_seq, 2);
        assert_eq!(
            s.commands[4].to_wire(77, 6).validate(),
            Ok(CommandKind::Jaw)
        );
        assert_eq!(place_command(&a, 77, 1).validate(), Ok(CommandKind::Place));
    }

    #[test]
    fn a_capture_opens_to_at_least_the_usable_jaw_then_extends_closes_and_approaches() {
        let g = Gripper::bundled();
        let b = step(8, 28.0, 36.0, [[0, 1, 3], [2, 0, 4], [1, 2, 2]]);
        // From a jaw below δ'(b): up to δ'(b), and the close segment is zero.
        let low = capture_commands(&b, 30.0, &g);
        let phases: Vec<Phase> = low.iter().map(|c| c.phase).collect();
        assert_eq!(
            phases,
            [Phase::Open, Phase::Extend, Phase::Close, Phase::Approach]
        );
        assert_eq!(
            low[0].motion,
            Motion::Jaw {
                from: 30.0,
                to: 36.0
            }
        );
        assert!((low[0].duration - 6.0 / g.jaw_speed).abs() < 1e-12);
        // The longest pin travel, 4 steps.
        assert!((low[1].duration - 4.0 * g.height_step / g.pin_speed).abs() < 1e-12);
        assert_eq!(low[2].duration, 0.0);
        assert_eq!(
            low[3].motion,
            Motion::Jaw {
                from: 36.0,
                to: 28.0
            }
        );
        assert_eq!(low[3].speed, g.approach_speed);
        // From the open gripper: no opening, the pins go out high, the jaw comes down.
        let high = capture_commands(&b, g.jaw_max, &g);
        assert_eq!(high[0].duration, 0.0);
        assert_eq!(
            high[2].motion,
            Motion::Jaw {
                from: g.jaw_max,
                to: 36.0
            }
        );
        for c in low.iter().chain(&high) {
            assert_eq!(
                (c.seq, c.step, c.to_config),
                (NO_SCHEDULE_SEQ, CAPTURE_STEP, 8)
            );
            assert!(c.to_wire(5, 1).validate().is_ok(), "{c:?}");
        }
        for w in high.windows(2) {
            assert!((w[0].time_from_start + w[0].duration - w[1].time_from_start).abs() < 1e-12);
        }
    }
}
