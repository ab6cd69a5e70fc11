//! The questions a cell asks, answered from one graph: plans from a configuration or an
//! observed pose box to a configuration, the configuration nearest a pose, or any
//! configuration in a region, plain or robust; and the captures of a box.
//!
//! The server and the command line both answer through [`Planner`], so that an answer
//! over IPC is the library's by construction. A plan's answer carries its margins
//! (`model.md`, "Capture and robustness"): the box's margin for the capture, then each
//! step's, and its robustness, the least of them.

use crate::capture::{Capture, CaptureIndex, PoseBox, RobustError, RobustPlanner, Start};
use crate::graph_file::Graph;
use crate::pose::{lever, Pose};
use crate::search::{PlanError, Searcher, Unreachable};
use schemas::ipc::Status;

/// Where a plan starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Origin {
    /// The object is held in this configuration.
    Config(u32),
    /// The object lies somewhere in this box, no pin set: the plan begins by capturing it.
    Observed(PoseBox),
}

/// Where a plan ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Destination {
    /// This configuration.
    Config(u32),
    /// The configuration nearest to this pose (pose metric, `crate::pose`).
    Nearest(Pose),
    /// Any configuration whose pose lies in this box, the fewest steps first.
    Region(PoseBox),
}

/// A plan question.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Question {
    /// Start.
    pub from: Origin,
    /// Goal.
    pub to: Destination,
    /// Most steps after the capture (`None`: no limit).
    pub max_steps: Option<u32>,
    /// Among the plans with the fewest steps, one whose robustness is the largest.
    pub robust: bool,
}

/// A plan with its margins.
#[derive(Clone, Debug, PartialEq)]
pub struct Answer {
    /// The configurations: the start (the capture, from a box) first, the goal last.
    pub path: Vec<u32>,
    /// One margin per configuration of `path`: for `path[0]` the box's margin (+∞ from a
    /// configuration), for `path[k]` that of the step `path[k-1] -> path[k]`.
    pub margins: Vec<f64>,
    /// The least of `margins`.
    pub robustness: f64,
}

impl Answer {
    /// Steps after the start (the capture is not a step).
    pub fn steps(&self) -> usize {
        self.path.len().saturating_sub(1)
    }
}

/// Why a question has no answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QueryError {
    /// The plan search said no (unknown id, unreachable, step limit).
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// No configuration captures the observed box.
    #[error(
        "no configuration captures the observed pose: every one's margin for the box is negative"
    )]
    NoCapture,
    /// No configuration's pose lies in the goal region.
    #[error("no configuration's pose lies in the goal region")]
    NoConfigInRegion,
    /// No configuration rests on the pose's base face.
    #[error("no configuration rests on base face {0}")]
    NoConfigNearPose(u32),
    /// A pose the gripper cannot hold: a face the object does not have, or a position
    /// farther from the plate than the object's size.
    #[error("{what} {} is {reason}", short(*value))]
    OffPlate {
        /// Which coordinate ("base face", "x", "y").
        what: &'static str,
        /// Its value.
        value: f64,
        /// Why it is refused.
        reason: String,
    },
}

impl QueryError {
    /// The wire protocol's status for this error.
    pub fn status(&self) -> Status {
        match self {
            QueryError::Plan(e) => e.status(),
            QueryError::NoCapture => Status::NoCapture,
            QueryError::NoConfigInRegion => Status::NoConfigInRegion,
            QueryError::NoConfigNearPose(_) => Status::NoConfigNearPose,
            QueryError::OffPlate { .. } => Status::BadField,
        }
    }
}

/// A coordinate as a message shows it: plain when it is of a plate's size, else in
/// exponent form (`1e100`, not a hundred digits).
fn short(v: f64) -> String {
    if v.abs() < 1e6 {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// The plate's bounds for poses: a base centroid may lie off the plate by at most the
/// object's size (a part that overhangs the plate's edge), no farther.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Plate {
    faces: u32,
    x: (f64, f64),
    y: (f64, f64),
}

/// Answers every question of the planner service on one graph.
pub struct Planner<'g> {
    graph: &'g Graph,
    searcher: Searcher<'g>,
    robust: RobustPlanner<'g>,
    captures: &'g CaptureIndex,
    lever: f64,
    plate: Plate,
}

impl<'g> Planner<'g> {
    /// A planner on `graph` with its capture index (built once per graph with
    /// [`CaptureIndex::new`], which refuses records it cannot read).
    pub fn new(graph: &'g Graph, captures: &'g CaptureIndex) -> Planner<'g> {
        let meta = graph.meta();
        let g = &meta.gripper;
        let size = meta.object.size();
        let far = |cells: u32| (cells.saturating_sub(1)) as f64 * g.pitch + size;
        Planner {
            graph,
            searcher: Searcher::new(graph),
            robust: RobustPlanner::new(graph),
            captures,
            lever: lever(size),
            plate: Plate {
                faces: meta.object.faces.len() as u32,
                x: (-size, far(g.grid[0])),
                y: (-size, far(g.grid[1])),
            },
        }
    }

    /// The graph.
    pub fn graph(&self) -> &'g Graph {
        self.graph
    }

    /// The capture index (margins of poses, boxes and steps).
    pub fn capture_index(&self) -> &'g CaptureIndex {
        self.captures
    }

    /// The plan search (plain plans, nearest poses).
    pub fn searcher(&mut self) -> &mut Searcher<'g> {
        &mut self.searcher
    }

    /// Refuses a pose no configuration of this graph can be near.
    pub fn check_pose(&self, pose: &Pose) -> Result<(), QueryError> {
        let p = &self.plate;
        if pose.base_face >= p.faces {
            return Err(QueryError::OffPlate {
                what: "base face",
                value: f64::from(pose.base_face),
                reason: format!("not a face of the object (it has {})", p.faces),
            });
        }
        for (what, v, (lo, hi)) in [("x", pose.x, p.x), ("y", pose.y, p.y)] {
            if !(v >= lo && v <= hi) {
                return Err(QueryError::OffPlate {
                    what,
                    value: v,
                    reason: format!("off the plate (poses lie within {lo:.3} .. {hi:.3})"),
                });
            }
        }
        Ok(())
    }

    /// The configuration nearest to `pose` on its base face.
    pub fn nearest(&mut self, pose: &Pose) -> Result<u32, QueryError> {
        self.check_pose(pose)?;
        self.searcher
            .nearest(pose.base_face, pose.x, pose.y, pose.theta, self.lever)
            .ok_or(QueryError::NoConfigNearPose(pose.base_face))
    }

    /// Every configuration that captures `observed`, widest margin first (none is not an
    /// error here: the list is the answer).
    pub fn captures(&self, observed: &PoseBox) -> Result<Vec<Capture>, QueryError> {
        self.check_pose(&observed.pose())?;
        Ok(self.captures.captures(observed))
    }

    /// The answer to `q`.
    pub fn plan(&mut self, q: &Question) -> Result<Answer, QueryError> {
        // A single start or goal (the common request) is a slice of one, not a vector: a
        // server answers many of these and need not allocate for them.
        let (one_start, one_goal, many_starts, many_goals);
        let starts: &[Start] = match q.from {
            Origin::Config(id) => {
                one_start = Start {
                    id,
                    margin: f64::INFINITY,
                };
                std::slice::from_ref(&one_start)
            }
            Origin::Observed(b) => {
                let c = self.captures(&b)?;
                if c.is_empty() {
                    return Err(QueryError::NoCapture);
                }
                many_starts = c
                    .into_iter()
                    .map(|c| Start {
                        id: c.id,
                        margin: c.margin,
                    })
                    .collect::<Vec<_>>();
                &many_starts
            }
        };
        let goals: &[u32] = match q.to {
            Destination::Config(id) => {
                one_goal = id;
                std::slice::from_ref(&one_goal)
            }
            Destination::Nearest(pose) => {
                one_goal = self.nearest(&pose)?;
                std::slice::from_ref(&one_goal)
            }
            Destination::Region(b) => {
                self.check_pose(&b.pose())?;
                many_goals = self.captures.configs_in(&b);
                if many_goals.is_empty() {
                    return Err(QueryError::NoConfigInRegion);
                }
                &many_goals
            }
        };
        let answer = if q.robust {
            let r = self
                .robust
                .plan_with(starts, goals, self.captures)
                .map_err(robust_error)?;
            let mut margins = Vec::with_capacity(r.path.len());
            margins.push(r.start_margin);
            margins.extend(r.margins);
            Answer {
                path: r.path,
                margins,
                robustness: r.robustness,
            }
        } else {
            let (start, path) = self.fewest_steps(starts, goals, q.max_steps)?;
            self.with_margins(start, path)
        };
        if let Some(limit) = q.max_steps {
            if answer.steps() > limit as usize {
                return Err(QueryError::Plan(PlanError::StepLimit {
                    limit,
                    needed: Some(answer.steps() as u32),
                }));
            }
        }
        Ok(answer)
    }

    /// A plan with the fewest steps from any start to any goal: the first start (the
    /// widest capture) and the first goal win ties.
    fn fewest_steps(
        &mut self,
        starts: &[Start],
        goals: &[u32],
        max_steps: Option<u32>,
    ) -> Result<(Start, Vec<u32>), QueryError> {
        if let ([s], [g]) = (starts, goals) {
            let (captures, graph) = (self.captures, self.graph);
            // What the margins and the caller's reply read of the plan's configurations,
            // asked for while the plan is checked against the edges.
            let plan = self.searcher.plan_with(s.id, *g, max_steps, |p| {
                captures.prefetch(p);
                graph.prefetch_configs(p);
            })?;
            return Ok((*s, plan.path));
        }
        let mut best: Option<(Start, Vec<u32>)> = None;
        let mut first_error: Option<PlanError> = None;
        for s in starts {
            for &g in goals {
                // A limit one below the best so far: only shorter plans are of interest.
                let limit = match (&best, max_steps) {
                    (Some((_, p)), _) if p.len() <= 1 => break,
                    (Some((_, p)), _) => Some(p.len() as u32 - 2),
                    (None, m) => m,
                };
                match self.searcher.plan(s.id, g, limit) {
                    Ok(p) => best = Some((*s, p.path)),
                    Err(e) => {
                        if matches!(e, PlanError::UnknownConfig { .. }) {
                            return Err(e.into());
                        }
                        first_error.get_or_insert(e);
                    }
                }
            }
        }
        match (best, first_error) {
            (Some(b), _) => Ok(b),
            (None, Some(e)) => Err(e.into()),
            (None, None) => Err(PlanError::Unreachable(Unreachable::NotReachable).into()),
        }
    }

    fn with_margins(&self, start: Start, path: Vec<u32>) -> Answer {
        let mut margins = Vec::with_capacity(path.len());
        margins.push(start.margin);
        self.captures.step_margins(&path, &mut margins);
        let robustness = margins.iter().copied().fold(f64::INFINITY, f64::min);
        Answer {
            path,
            margins,
            robustness,
        }
    }
}

fn robust_error(e: RobustError) -> QueryError {
    match e {
        RobustError::UnknownConfig { id, len } => PlanError::UnknownConfig { id, len }.into(),
        RobustError::NoStart => QueryError::NoCapture,
        RobustError::NoGoal => QueryError::NoConfigInRegion,
        RobustError::Unreachable(u) => PlanError::Unreachable(u).into(),
    }
}
