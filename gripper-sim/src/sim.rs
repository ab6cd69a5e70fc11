//! The simulated gripper: pins, jaw and the object, moved quasi-statically.
//!
//! The world holds the jaw separation, every pin's extension and the object's pose on its
//! base face. A command is first *simulated* on a copy ([`World::simulate`]); if anything
//! would go wrong — a target outside the gripper's ranges, a pin or the top plate driven
//! into the object, no free pose left — it is refused with a [`SimFault`] and nothing
//! moves. Otherwise the result is a [`Trajectory`] that the controller plays out (at the
//! time scale it was asked for) and then commits ([`World::apply`]).
//!
//! # The object model
//!
//! Quasi-static and frictionless, as in the paper: the object rests on its base face and
//! moves only when pushed, and then as little as possible. Pins are the real thing: each
//! is a sphere of radius ρ at its tip on a shaft no wider than the tip, i.e. a vertical
//! capsule from the tip centre up to the top plate, and the object is the real convex
//! polyhedron with bounded faces — not the infinite planes of the analysis. A pin
//! penetrates the object when the distance from its capsule's axis to the polyhedron is
//! below ρ ([`crate::geometry::PENETRATION_TOLERANCE`] allowed).
//!
//! While the jaw moves (with pins set), it moves in increments of at most
//! [`SimOptions::jaw_increment`]. After each one the object's pose is moved to the
//! *nearest free pose* in the metric `d² = Δx² + Δy² + (L Δθ)²` (L half the object's size,
//! see [`crate::geometry`]): the frictionless quasi-static rule of least displacement. The
//! projection is solved by sequential linearisation: each pin near the object gives the
//! constraint `gap_i(pose) >= 0` (gap = distance - ρ), linearised with its exact gradient,
//! and the small quadratic program of [`crate::qp`] (faer's Cholesky on the Gram matrix of
//! the active gradients) gives the next pose, until every gap is at least
//! `-CONTACT_TOLERANCE × size`. An increment that moves the object by more than ρ/4 is
//! halved, so the linearisation stays local and the object cannot tunnel through a pin.
//! No free pose at all means the jaw would crush the object: [`FaultCode::Jammed`].
//!
//! Pin moves (phases 2 and 3) are not allowed to push: a pin whose swept capsule would
//! enter the object is refused ([`FaultCode::PinCollision`]). A jaw move that pushes the
//! object faster than `approach_speed` is refused ([`FaultCode::SpeedLimit`]): that is what
//! the approach speed is for.
//!
//! No pin reaches into the bottom plate (model.md, condition 2): a command that would put
//! any pin's tip centre below ρ — a pin extended too far at the jaw it is at, or the jaw
//! closed too far on the pins that are out — is refused ([`FaultCode::PinIntoPlate`]),
//! whatever the object does.
//!
//! Not modelled: friction, dynamics, tipping (excluded by the configurations' base
//! reaction condition).

use nalgebra::Vector3;
use planner_core::Gripper;
use schemas::controller::{Command, CommandKind, FaultCode};
use schemas::ipc::Pose;

use crate::geometry::{ObjectModel, Placement, CONTACT_TOLERANCE, PENETRATION_TOLERANCE};
use crate::qp::{nearest_point, Halfspace, MAX_CONSTRAINTS};

/// Relative slack on speed limits (a speed computed as distance over time may round up).
const SPEED_SLACK: f64 = 1e-9;

/// Tuning of the simulation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimOptions {
    /// Largest jaw increment between two projections (length units).
    pub jaw_increment: f64,
}

impl SimOptions {
    /// The default for a gripper: ρ / 20, so that a pin sinks at most 5% of its radius
    /// into a face before the object is pushed out of the way.
    pub fn for_gripper(gripper: &Gripper) -> SimOptions {
        SimOptions {
            jaw_increment: gripper.pin_radius / 20.0,
        }
    }
}

/// Why a command was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct SimFault {
    /// The fault code sent back in the ack.
    pub code: FaultCode,
    /// What exactly, for people.
    pub message: String,
}

impl SimFault {
    fn new(code: FaultCode, message: impl Into<String>) -> SimFault {
        SimFault {
            code,
            message: message.into(),
        }
    }
}

/// A validated motion.
#[derive(Clone, Debug, PartialEq)]
pub enum SimMotion {
    /// Put the object at `pose`, `pins` (`[q, r, k]`) extended and the jaw at `jaw`.
    Place {
        /// The object's pose.
        pose: Pose,
        /// The jaw separation.
        jaw: f64,
        /// Extended pins.
        pins: Vec<[u32; 3]>,
    },
    /// Jaw to `target` at `speed`.
    Jaw {
        /// Target separation.
        target: f64,
        /// Speed.
        speed: f64,
    },
    /// Pins to their extensions at `speed`, together.
    Pins {
        /// `[q, r, k]` targets.
        targets: Vec<[u32; 3]>,
        /// Speed.
        speed: f64,
    },
}

impl SimMotion {
    /// The motion a wire command asks for (the command must have been validated).
    pub fn from_command(c: &Command) -> Result<SimMotion, SimFault> {
        let kind = c
            .validate()
            .map_err(|e| SimFault::new(FaultCode::Malformed, e.to_string()))?;
        Ok(match kind {
            CommandKind::Place => SimMotion::Place {
                pose: Pose {
                    base_face: c.base_face,
                    x: c.x,
                    y: c.y,
                    theta: c.theta,
                },
                jaw: c.jaw,
                pins: c.used_pins().to_vec(),
            },
            CommandKind::Jaw => SimMotion::Jaw {
                target: c.jaw,
                speed: c.speed,
            },
            CommandKind::Pins => SimMotion::Pins {
                targets: c.used_pins().to_vec(),
                speed: c.speed,
            },
            // The controller answers a Halt itself (`SimCore::receive`); it is no motion.
            CommandKind::Halt => {
                return Err(SimFault::new(
                    FaultCode::Unsupported,
                    "a Halt is not a motion".to_string(),
                ))
            }
        })
    }
}

/// One point of a trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Nominal seconds from the start of the motion.
    pub t: f64,
    /// Jaw separation.
    pub jaw: f64,
    /// Extensions (lengths) of the trajectory's moving pins, in [`Trajectory::moving`] order.
    pub ext: Vec<f64>,
    /// The object's pose.
    pub pose: Option<Pose>,
}

/// A simulated motion, ready to be played out and committed.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Indices of the pins that move.
    pub moving: Vec<usize>,
    /// From the start state (first) to the end state (last).
    pub samples: Vec<Sample>,
    /// Whether the object was pushed.
    pub pushed: bool,
    /// Pose increments that needed the projection (statistics).
    pub projections: usize,
}

impl Trajectory {
    /// Nominal duration in seconds.
    pub fn duration(&self) -> f64 {
        self.samples.last().map_or(0.0, |s| s.t)
    }

    /// The last sample at or before nominal time `t`.
    pub fn index_at(&self, t: f64) -> usize {
        self.samples
            .partition_point(|s| s.t <= t)
            .saturating_sub(1)
            .min(self.samples.len().saturating_sub(1))
    }
}

/// One pin's clearance from the object.
#[derive(Clone, Copy, Debug)]
struct Gap {
    /// Distance from the capsule's axis to the object, minus ρ.
    gap: f64,
    /// Derivative of `gap` with respect to (x, y, θ).
    grad: [f64; 3],
    /// Pin index.
    pin: usize,
}

/// The simulated gripper and object.
#[derive(Clone, Debug)]
pub struct World {
    model: ObjectModel,
    gripper: Gripper,
    opts: SimOptions,
    jaw: f64,
    /// Extension (length) of pin `q * grid[1] + r`.
    ext: Vec<f64>,
    object: Option<Pose>,
}

impl World {
    /// An open gripper (jaw at `jaw_max`, every pin retracted) without an object.
    pub fn new(model: ObjectModel, gripper: Gripper, opts: SimOptions) -> World {
        let n = gripper.grid[0] as usize * gripper.grid[1] as usize;
        World {
            jaw: gripper.jaw_max,
            ext: vec![0.0; n],
            model,
            gripper,
            opts,
            object: None,
        }
    }

    /// The object model.
    pub fn model(&self) -> &ObjectModel {
        &self.model
    }

    /// The gripper.
    pub fn gripper(&self) -> &Gripper {
        &self.gripper
    }

    /// The jaw separation.
    pub fn jaw(&self) -> f64 {
        self.jaw
    }

    /// The object's pose, if there is an object.
    pub fn object(&self) -> Option<Pose> {
        self.object
    }

    /// Puts the object somewhere without any check (tests that sample poses).
    pub fn set_object_unchecked(&mut self, pose: Option<Pose>) {
        self.object = pose;
    }

    /// Sets the jaw and pin extensions without any check (tests).
    pub fn set_gripper_unchecked(&mut self, jaw: f64, pins: &[[u32; 3]]) {
        self.jaw = jaw;
        self.ext.iter_mut().for_each(|e| *e = 0.0);
        for &[q, r, k] in pins {
            if let Some(i) = self.pin_index(q, r) {
                self.ext[i] = k as f64 * self.gripper.height_step;
            }
        }
    }

    /// The index of pin (q, r), if it is on the grid.
    pub fn pin_index(&self, q: u32, r: u32) -> Option<usize> {
        (q < self.gripper.grid[0] && r < self.gripper.grid[1])
            .then(|| q as usize * self.gripper.grid[1] as usize + r as usize)
    }

    fn pin_cell(&self, i: usize) -> (u32, u32) {
        let rows = self.gripper.grid[1] as usize;
        ((i / rows) as u32, (i % rows) as u32)
    }

    /// The extended pins: `(q, r, extension length)`, in grid order.
    pub fn extended_pins(&self) -> Vec<(u32, u32, f64)> {
        self.ext
            .iter()
            .enumerate()
            .filter(|(_, e)| **e > 0.0)
            .map(|(i, e)| {
                let (q, r) = self.pin_cell(i);
                (q, r, *e)
            })
            .collect()
    }

    fn tol(&self, rel: f64) -> f64 {
        rel * self.model.size()
    }

    /// Simulates `motion` from the current state without changing it.
    pub fn simulate(&self, motion: &SimMotion) -> Result<Trajectory, SimFault> {
        match motion {
            SimMotion::Place { pose, jaw, pins } => self.simulate_place(pose, *jaw, pins),
            SimMotion::Jaw { target, speed } => self.simulate_jaw(*target, *speed),
            SimMotion::Pins { targets, speed } => self.simulate_pins(targets, *speed),
        }
    }

    /// Commits sample `index` of `traj` (the last one unless the motion was cut short).
    pub fn apply(&mut self, traj: &Trajectory, index: usize, place: Option<&SimMotion>) {
        if let Some(SimMotion::Place { pins, .. }) = place {
            self.ext.iter_mut().for_each(|e| *e = 0.0);
            for &[q, r, k] in pins {
                if let Some(i) = self.pin_index(q, r) {
                    self.ext[i] = k as f64 * self.gripper.height_step;
                }
            }
        }
        let Some(s) = traj.samples.get(index) else {
            return;
        };
        self.jaw = s.jaw;
        for (&pin, &e) in traj.moving.iter().zip(&s.ext) {
            self.ext[pin] = e;
        }
        self.object = s.pose;
    }

    /// Simulates and commits in one go; returns the trajectory.
    pub fn execute(&mut self, motion: &SimMotion) -> Result<Trajectory, SimFault> {
        let traj = self.simulate(motion)?;
        let last = traj.samples.len().saturating_sub(1);
        self.apply(&traj, last, Some(motion));
        Ok(traj)
    }

    fn check_jaw_range(&self, jaw: f64) -> Result<(), SimFault> {
        let g = &self.gripper;
        let eps = self.tol(1e-12);
        if !(jaw >= g.jaw_min - eps && jaw <= g.jaw_max + eps) {
            return Err(SimFault::new(
                FaultCode::OutOfRange,
                format!("jaw {jaw} outside [{}, {}]", g.jaw_min, g.jaw_max),
            ));
        }
        Ok(())
    }

    /// Refuses a jaw at `jaw` with pins at extensions `ext` (length units) when a tip
    /// centre would be below ρ: the tip sphere would enter the bottom plate.
    fn check_floor(
        &self,
        jaw: f64,
        ext: impl IntoIterator<Item = (usize, f64)>,
    ) -> Result<(), SimFault> {
        let g = &self.gripper;
        let tol = self.tol(PENETRATION_TOLERANCE);
        for (i, e) in ext {
            let z = jaw - e;
            if !g.clears_plate(z, tol) {
                let (q, r) = self.pin_cell(i);
                return Err(SimFault::new(
                    FaultCode::PinIntoPlate,
                    format!(
                        "pin ({q}, {r}) would put its tip centre at z = {z:.6} with the jaw at                          {jaw:.6}, {:.3e} into the bottom plate (pin_radius {})",
                        g.pin_radius - z,
                        g.pin_radius
                    ),
                ));
            }
        }
        Ok(())
    }

    fn check_pin_targets(&self, pins: &[[u32; 3]]) -> Result<Vec<(usize, f64)>, SimFault> {
        let g = &self.gripper;
        let mut out: Vec<(usize, f64)> = Vec::with_capacity(pins.len());
        for &[q, r, k] in pins {
            let Some(i) = self.pin_index(q, r) else {
                return Err(SimFault::new(
                    FaultCode::OutOfRange,
                    format!(
                        "pin ({q}, {r}) is not on the {}x{} grid",
                        g.grid[0], g.grid[1]
                    ),
                ));
            };
            if k > g.max_extension {
                return Err(SimFault::new(
                    FaultCode::OutOfRange,
                    format!(
                        "pin ({q}, {r}) extension {k} above max_extension {}",
                        g.max_extension
                    ),
                ));
            }
            if out.iter().any(|(j, _)| *j == i) {
                return Err(SimFault::new(
                    FaultCode::Malformed,
                    format!("pin ({q}, {r}) named twice in one command"),
                ));
            }
            out.push((i, k as f64 * g.height_step));
        }
        Ok(out)
    }

    /// Clearance of pin `i` (capsule from the tip, at jaw `jaw` and extension `ext`, up to
    /// the top plate) from the object at `at`, with its gradient.
    fn pin_gap(&self, at: &Placement, base: u32, i: usize, jaw: f64, ext: f64) -> Gap {
        let (q, r) = self.pin_cell(i);
        let (x, y) = self.gripper.pin_xy(q as i64, r as i64);
        let tip = jaw - ext;
        let eval = |z: f64| self.model.proximity(at, &Vector3::new(x, y, z));
        let prox = if self.model.has_overhang(base) && ext > 0.0 {
            // The signed distance of a convex body is convex along a line: golden section
            // finds the shaft's nearest point.
            let (mut lo, mut hi) = (tip, jaw);
            let phi = 0.5 * (5f64.sqrt() - 1.0);
            let mut c = hi - phi * (hi - lo);
            let mut d = lo + phi * (hi - lo);
            let (mut fc, mut fd) = (eval(c).distance, eval(d).distance);
            for _ in 0..60 {
                if fc < fd {
                    hi = d;
                    d = c;
                    fd = fc;
                    c = hi - phi * (hi - lo);
                    fc = eval(c).distance;
                } else {
                    lo = c;
                    c = d;
                    fc = fd;
                    d = lo + phi * (hi - lo);
                    fd = eval(d).distance;
                }
            }
            let candidates = [eval(tip), eval(0.5 * (lo + hi)), eval(jaw)];
            candidates
                .into_iter()
                .min_by(|a, b| a.distance.total_cmp(&b.distance))
                .unwrap_or_else(|| eval(tip))
        } else {
            eval(tip)
        };
        Gap {
            gap: prox.distance - self.gripper.pin_radius,
            grad: self.model.distance_gradient(at, &prox),
            pin: i,
        }
    }

    /// Gaps of every pin that could be within `margin` of the object at `pose`.
    fn gaps(&self, pose: &Pose, jaw: f64, ext: &[f64], margin: f64, out: &mut Vec<Gap>) {
        out.clear();
        let at = self.model.placement(pose);
        let reach = self.model.radius(pose.base_face) + self.gripper.pin_radius + margin;
        for (i, &e) in ext.iter().enumerate() {
            let (q, r) = self.pin_cell(i);
            let (x, y) = self.gripper.pin_xy(q as i64, r as i64);
            if (x - pose.x).hypot(y - pose.y) > reach {
                continue;
            }
            let g = self.pin_gap(&at, pose.base_face, i, jaw, e);
            if g.gap < margin {
                out.push(g);
            }
        }
    }

    /// The free pose nearest to `pose` (metric of the module docs) with the jaw at `jaw`
    /// and extensions `ext`, or a Jammed fault.
    fn settle(&self, pose: &Pose, jaw: f64, ext: &[f64]) -> Result<(Pose, bool), SimFault> {
        let lever = self.model.lever();
        let tol = self.tol(CONTACT_TOLERANCE);
        let margin = self.gripper.pin_radius;
        let target = [pose.x, pose.y, lever * pose.theta];
        let mut cur = *pose;
        let mut gaps = Vec::new();
        let mut rows = Vec::new();
        for iter in 0..40 {
            self.gaps(&cur, jaw, ext, margin, &mut gaps);
            let worst = gaps.iter().map(|g| g.gap).fold(f64::INFINITY, f64::min);
            if worst >= -tol {
                return Ok((cur, iter > 0));
            }
            gaps.sort_by(|a, b| a.gap.total_cmp(&b.gap));
            gaps.truncate(MAX_CONSTRAINTS);
            let z = [cur.x, cur.y, lever * cur.theta];
            rows.clear();
            rows.extend(gaps.iter().map(|g| {
                let a = [g.grad[0], g.grad[1], g.grad[2] / lever];
                Halfspace {
                    a,
                    b: a[0] * z[0] + a[1] * z[1] + a[2] * z[2] - g.gap,
                }
            }));
            let Some(next) = nearest_point(target, &rows, 0.25 * tol) else {
                let (q, r) = self.pin_cell(gaps[0].pin);
                return Err(SimFault::new(
                    FaultCode::Jammed,
                    format!(
                        "jaw at {jaw:.6}: no free pose left for the object (pin ({q}, {r}) \
                         {:.3e} deep)",
                        -gaps[0].gap
                    ),
                ));
            };
            cur = Pose {
                base_face: pose.base_face,
                x: next[0],
                y: next[1],
                theta: next[2] / lever,
            };
        }
        Err(SimFault::new(
            FaultCode::Jammed,
            format!("jaw at {jaw:.6}: the object's pose did not settle"),
        ))
    }

    fn check_plate(&self, pose: &Pose, jaw: f64) -> Result<(), SimFault> {
        let top = self.model.height(pose.base_face);
        if top > jaw + self.tol(PENETRATION_TOLERANCE) {
            return Err(SimFault::new(
                FaultCode::PlateCollision,
                format!("the top plate at {jaw:.6} would enter the object (top at {top:.6})"),
            ));
        }
        Ok(())
    }

    fn simulate_place(
        &self,
        pose: &Pose,
        jaw: f64,
        pins: &[[u32; 3]],
    ) -> Result<Trajectory, SimFault> {
        if !self.model.has_face(pose.base_face) {
            return Err(SimFault::new(
                FaultCode::OutOfRange,
                format!("the object has no face {}", pose.base_face),
            ));
        }
        self.check_jaw_range(jaw)?;
        let targets = self.check_pin_targets(pins)?;
        let mut ext = vec![0.0; self.ext.len()];
        for &(i, e) in &targets {
            ext[i] = e;
        }
        self.check_floor(jaw, ext.iter().copied().enumerate())?;
        self.check_plate(pose, jaw)?;
        let at = self.model.placement(pose);
        let pen = self.tol(PENETRATION_TOLERANCE);
        for (i, &e) in ext.iter().enumerate() {
            let g = self.pin_gap(&at, pose.base_face, i, jaw, e);
            if g.gap < -pen {
                let (q, r) = self.pin_cell(i);
                return Err(SimFault::new(
                    FaultCode::PinCollision,
                    format!("pin ({q}, {r}) would be {:.3e} inside the object", -g.gap),
                ));
            }
        }
        let moving: Vec<usize> = (0..ext.len()).collect();
        Ok(Trajectory {
            samples: vec![Sample {
                t: 0.0,
                jaw,
                ext: ext.clone(),
                pose: Some(*pose),
            }],
            moving,
            pushed: false,
            projections: 0,
        })
    }

    fn simulate_pins(&self, targets: &[[u32; 3]], speed: f64) -> Result<Trajectory, SimFault> {
        let g = &self.gripper;
        if speed > g.pin_speed * (1.0 + SPEED_SLACK) {
            return Err(SimFault::new(
                FaultCode::SpeedLimit,
                format!("pin speed {speed} above the limit {}", g.pin_speed),
            ));
        }
        let targets = self.check_pin_targets(targets)?;
        self.check_floor(self.jaw, targets.iter().copied())?;
        let moving: Vec<usize> = targets.iter().map(|(i, _)| *i).collect();
        let start: Vec<f64> = moving.iter().map(|&i| self.ext[i]).collect();
        let end: Vec<f64> = targets.iter().map(|(_, e)| *e).collect();
        let travel = start
            .iter()
            .zip(&end)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let duration = travel / speed;
        if let Some(pose) = self.object {
            // The capsule from the lowest tip position up to the plate contains every
            // position the pin passes through, so one check covers the whole sweep.
            let at = self.model.placement(&pose);
            let pen = self.tol(PENETRATION_TOLERANCE);
            for (k, &i) in moving.iter().enumerate() {
                let deepest = start[k].max(end[k]);
                let gap = self.pin_gap(&at, pose.base_face, i, self.jaw, deepest);
                if gap.gap < -pen {
                    let (q, r) = self.pin_cell(i);
                    return Err(SimFault::new(
                        FaultCode::PinCollision,
                        format!(
                            "pin ({q}, {r}) moving to extension {:.4} would enter the object by {:.3e}",
                            end[k], -gap.gap
                        ),
                    ));
                }
            }
        }
        // Samples for playback only: the object does not move.
        let n = ((travel / self.opts.jaw_increment.max(1e-12)).ceil() as usize).clamp(1, 1000);
        let samples = (0..=n)
            .map(|s| {
                let u = s as f64 / n as f64;
                Sample {
                    t: u * duration,
                    jaw: self.jaw,
                    ext: start
                        .iter()
                        .zip(&end)
                        .map(|(a, b)| if s == n { *b } else { a + u * (b - a) })
                        .collect(),
                    pose: self.object,
                }
            })
            .collect();
        Ok(Trajectory {
            moving,
            samples,
            pushed: false,
            projections: 0,
        })
    }

    fn simulate_jaw(&self, target: f64, speed: f64) -> Result<Trajectory, SimFault> {
        let g = &self.gripper;
        self.check_jaw_range(target)?;
        // The jaw moves monotonically: its target is its lowest point.
        self.check_floor(target.min(self.jaw), self.ext.iter().copied().enumerate())?;
        if speed > g.jaw_speed * (1.0 + SPEED_SLACK) {
            return Err(SimFault::new(
                FaultCode::SpeedLimit,
                format!("jaw speed {speed} above the limit {}", g.jaw_speed),
            ));
        }
        let start = Sample {
            t: 0.0,
            jaw: self.jaw,
            ext: Vec::new(),
            pose: self.object,
        };
        let mut samples = vec![start];
        let Some(mut pose) = self.object else {
            samples.push(Sample {
                t: (target - self.jaw).abs() / speed,
                jaw: target,
                ext: Vec::new(),
                pose: None,
            });
            return Ok(Trajectory {
                moving: Vec::new(),
                samples,
                pushed: false,
                projections: 0,
            });
        };
        let closing = target < self.jaw;
        let max_step = self.opts.jaw_increment;
        let min_step = self.tol(1e-9);
        let max_move = 0.25 * g.pin_radius;
        let push_eps = self.tol(1e-9);
        let mut h = max_step;
        let mut jaw = self.jaw;
        let mut t = 0.0;
        let mut pushed = false;
        let mut projections = 0;
        while jaw != target {
            let remaining = (target - jaw).abs();
            let (next, step) = if remaining <= h {
                (target, remaining)
            } else if closing {
                (jaw - h, h)
            } else {
                (jaw + h, h)
            };
            if closing {
                self.check_plate(&pose, next)?;
            }
            match self.settle(&pose, next, &self.ext) {
                Ok((np, moved)) => {
                    let d = self.model.pose_error(&np, &pose);
                    if d > max_move && h > min_step {
                        h *= 0.5;
                        continue;
                    }
                    if moved {
                        projections += 1;
                    }
                    if d > push_eps {
                        pushed = true;
                        if speed > g.approach_speed * (1.0 + SPEED_SLACK) {
                            return Err(SimFault::new(
                                FaultCode::SpeedLimit,
                                format!(
                                    "the jaw at {speed} (above approach_speed {}) would push the \
                                     object at jaw {next:.6}",
                                    g.approach_speed
                                ),
                            ));
                        }
                    }
                    t += step / speed;
                    jaw = next;
                    pose = np;
                    samples.push(Sample {
                        t,
                        jaw,
                        ext: Vec::new(),
                        pose: Some(pose),
                    });
                    if d < 0.25 * max_move {
                        h = (2.0 * h).min(max_step);
                    }
                }
                Err(fault) => {
                    if h > min_step {
                        h *= 0.5;
                        continue;
                    }
                    return Err(fault);
                }
            }
        }
        Ok(Trajectory {
            moving: Vec::new(),
            samples,
            pushed,
            projections,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use planner_core::Polyhedron;

    fn world() -> World {
        let g = Gripper::bundled();
        let opts = SimOptions::for_gripper(&g);
        World::new(ObjectModel::new(Polyhedron::bundled()), g, opts)
    }

    #[test]
    fn ranges_and_speeds_are_enforced() {
        let w = world();
        let g = w.gripper().clone();
        let refuse = |m: SimMotion, code: FaultCode| {
            let e = w.simulate(&m).expect_err("must be refused");
            assert_eq!(e.code, code, "{m:?}: {e}");
        };
        refuse(
            SimMotion::Jaw {
                target: g.jaw_max + 1.0,
                speed: 1.0,
            },
            FaultCode::OutOfRange,
        );
        refuse(
            SimMotion::Jaw {
                target: 50.0,
                speed: g.jaw_speed * 2.0,
            },
            FaultCode::SpeedLimit,
        );
        refuse(
            SimMotion::Pins {
                targets: vec![[g.grid[0], 0, 1]],
                speed: 1.0,
            },
            FaultCode::OutOfRange,
        );
        refuse(
            SimMotion::Pins {
                targets: vec![[0, 0, g.max_extension + 1]],
                speed: 1.0,
            },
            FaultCode::OutOfRange,
        );
        refuse(
            SimMotion::Pins {
                targets: vec![[0, 0, 1], [0, 0, 2]],
                speed: 1.0,
            },
            FaultCode::Malformed,
        );
        refuse(
            SimMotion::Pins {
                targets: vec![[0, 0, 1]],
                speed: g.pin_speed * 1.5,
            },
            FaultCode::SpeedLimit,
        );
    }

    #[test]
    fn plate_and_pins_may_not_enter_the_object() {
        let mut w = world();
        let pose = Pose {
            base_face: 0,
            x: 20.0,
            y: 20.0,
            theta: 0.3,
        };
        w.set_object_unchecked(Some(pose));
        w.set_gripper_unchecked(60.0, &[]);
        let top = w.model().height(0);
        // The plate may come down to the top, not below.
        let e = w
            .simulate(&SimMotion::Jaw {
                target: top - 1.0,
                speed: 1.0,
            })
            .expect_err("plate into object");
        assert_eq!(e.code, FaultCode::PlateCollision);
        // A pin right above the object's top, extended down into it.
        let e = w
            .simulate(&SimMotion::Pins {
                targets: vec![[2, 2, 10]],
                speed: 1.0,
            })
            .expect_err("pin into object");
        assert_eq!(e.code, FaultCode::PinCollision, "{e}");
        // A pin far away may extend.
        let ok = w.simulate(&SimMotion::Pins {
            targets: vec![[0, 4, 10]],
            speed: 1.0,
        });
        assert!(ok.is_ok(), "{ok:?}");
        // Closing onto a pin that presses on a sloped face pushes the object sideways,
        // and only at approach speed.
        let pose = Pose { x: 17.0, ..pose };
        w.set_object_unchecked(Some(pose));
        w.set_gripper_unchecked(60.0, &[[1, 2, 5]]);
        let traj = w.simulate(&SimMotion::Jaw {
            target: 30.0,
            speed: w.gripper().approach_speed,
        });
        let traj = traj.expect("pushing is allowed");
        let end = traj.samples.last().and_then(|s| s.pose).expect("pose");
        assert!(traj.pushed && w.model().pose_error(&end, &pose) > 0.1);
        let e = w
            .simulate(&SimMotion::Jaw {
                target: 30.0,
                speed: w.gripper().jaw_speed,
            })
            .expect_err("too fast while pushing");
        assert_eq!(e.code, FaultCode::SpeedLimit);
        // Refusal changes nothing.
        assert_eq!(w.object(), Some(pose));
        assert_eq!(w.jaw(), 60.0);
    }

    #[test]
    fn pins_never_reach_into_the_bottom_plate() {
        let mut w = world();
        let g = w.gripper().clone();
        // No object at all: the plate rule holds whatever the object does.
        w.set_object_unchecked(None);
        w.set_gripper_unchecked(30.0, &[]);
        // Jaw 30, step 4: extension 7 puts the tip centre at 2, extension 8 at -2.
        let ok = w.simulate(&SimMotion::Pins {
            targets: vec![[0, 0, 7]],
            speed: g.pin_speed,
        });
        assert!(ok.is_ok(), "{ok:?}");
        let e = w
            .simulate(&SimMotion::Pins {
                targets: vec![[0, 0, 8]],
                speed: g.pin_speed,
            })
            .expect_err("pin into the plate");
        assert_eq!(e.code, FaultCode::PinIntoPlate, "{e}");
        // A pin that is out, and the jaw closed until its tip would pass z = ρ.
        w.set_gripper_unchecked(30.0, &[[4, 4, 7]]);
        let tip = 30.0 - 7.0 * g.height_step;
        let ok = w.simulate(&SimMotion::Jaw {
            target: 30.0 - (tip - g.pin_radius),
            speed: g.jaw_speed,
        });
        assert!(ok.is_ok(), "down to the plate is allowed: {ok:?}");
        let e = w
            .simulate(&SimMotion::Jaw {
                target: 30.0 - (tip - g.pin_radius) - 0.01,
                speed: g.jaw_speed,
            })
            .expect_err("jaw pushes a tip into the plate");
        assert_eq!(e.code, FaultCode::PinIntoPlate, "{e}");
        // A placement with a pin below the plate.
        let e = w
            .simulate(&SimMotion::Place {
                pose: Pose {
                    base_face: 0,
                    x: 20.0,
                    y: 20.0,
                    theta: 0.3,
                },
                jaw: 30.0,
                pins: vec![[4, 4, 8]],
            })
            .expect_err("placed into the plate");
        assert_eq!(e.code, FaultCode::PinIntoPlate, "{e}");
        assert_eq!(w.jaw(), 30.0);
    }
}
