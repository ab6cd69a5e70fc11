//! Robust plans: among the plans with the fewest steps, one whose least step margin is
//! largest (`model.md`, "Capture and robustness").
//!
//! Every shortest plan runs in the *shortest-path DAG*: with `D` the fewest steps from a
//! start to a goal and `dg(v)` the fewest from `v` to a goal, a step `v -> w` lies on a
//! shortest plan exactly when `v` is on one and `dg(w) = dg(v) − 1`. The planner lays
//! that DAG out layer by layer from the starts (layer `L` holds the vertices `L` steps
//! from a start and `D − L` from a goal), then takes the max-min backwards:
//!
//! ```text
//! best(goal) = +∞,   best(v) = max over DAG steps v -> w of min(margin(v -> w), best(w))
//! ```
//!
//! and from the starts, `min(start margin, best(s))`. Each choice is exact (the
//! bottleneck value of a path is the min of its first step and the rest), so the plan
//! read off the maximising steps is a shortest plan of largest robustness; ties go to
//! the smaller id, at the start and at every step.
//!
//! `dg` comes from the distance labels when the graph has them and the goal set is small
//! (a label merge per vertex the DAG's layers look at, memoised), else from one
//! breadth-first search backwards from the goals, stopped at the level of the nearest
//! start and confined to the SCCs a plan can pass. The DAG is walked along the graph's
//! own edges only, so every plan is a real path whatever the labels hold; if they
//! disagree with the edges (a damaged file) the search answers instead.
//!
//! Cost against the plain plan (`cargo bench -p planner-core --bench capture`): see
//! the figures in the crate docs of [`super`]'s benchmark; the layers look at every
//! successor of every DAG vertex, and each look is a label merge (about as much as one
//! plain labelled plan) or, by search, one ball of radius D around the goals.

use super::index::CaptureIndex;
use super::margin::PoseBox;
use crate::graph_file::Graph;
use crate::search::{PlanError, Searcher, Unreachable};

/// Label lookups cost one merge per goal; past this many goals one search is cheaper.
const LABEL_GOALS: usize = 4;

/// A start of a robust plan: a configuration and the margin with which the object
/// reaches it (the box's margin for a capture; `+∞` for a configuration the object is
/// already in).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Start {
    /// The configuration.
    pub id: u32,
    /// Its margin; the plan's robustness is at most this.
    pub margin: f64,
}

/// What a robust plan's steps are scored by: the margin of `from`'s pose for `to`.
pub trait StepMargin {
    /// The margin of the step `from -> to` (both ids of the graph, `from -> to` an edge).
    fn step_margin(&self, from: u32, to: u32) -> f64;
}

impl StepMargin for CaptureIndex {
    fn step_margin(&self, from: u32, to: u32) -> f64 {
        self.margin_of_step(from, to).unwrap_or(f64::NEG_INFINITY)
    }
}

impl<F: Fn(u32, u32) -> f64> StepMargin for F {
    fn step_margin(&self, from: u32, to: u32) -> f64 {
        self(from, to)
    }
}

/// A shortest plan of largest robustness.
#[derive(Clone, Debug, PartialEq)]
pub struct RobustPlan {
    /// The configurations visited, start and goal included; every consecutive pair is an
    /// edge of the graph.
    pub path: Vec<u32>,
    /// The margin of each step `path[i] -> path[i + 1]`.
    pub margins: Vec<f64>,
    /// The start's margin ([`Start::margin`]).
    pub start_margin: f64,
    /// The least of `start_margin` and `margins`: `+∞` for a plan of no steps from a
    /// configuration.
    pub robustness: f64,
}

impl RobustPlan {
    /// Number of steps (edges).
    pub fn steps(&self) -> usize {
        self.path.len().saturating_sub(1)
    }
}

/// Why no robust plan was returned.
#[derive(thiserror::Error, Debug, Clone, PartialEq, Eq)]
pub enum RobustError {
    /// A configuration id is not in the graph.
    #[error("unknown configuration {id}: the graph has {len} (ids 0..{len})")]
    UnknownConfig {
        /// The id asked for.
        id: u32,
        /// Number of configurations.
        len: usize,
    },
    /// No start: no configuration captures the start box (or none was given).
    #[error("no configuration captures the start (every one's margin is negative)")]
    NoStart,
    /// The goal set is empty.
    #[error("the goal set is empty")]
    NoGoal,
    /// No start reaches any goal.
    #[error(transparent)]
    Unreachable(#[from] Unreachable),
}

impl From<PlanError> for RobustError {
    fn from(e: PlanError) -> RobustError {
        match e {
            PlanError::UnknownConfig { id, len } => RobustError::UnknownConfig { id, len },
            PlanError::Unreachable(u) => RobustError::Unreachable(u),
            // No limit is ever asked for.
            PlanError::StepLimit { .. } => RobustError::Unreachable(Unreachable::NotReachable),
        }
    }
}

/// One step of the DAG: node indices into the layer list and the step's margin.
#[derive(Clone, Copy)]
struct DagStep {
    from: u32,
    to: u32,
    margin: f64,
}

/// Robust plans on one graph, reusing its scratch memory across queries (generation
/// stamps, as in [`Searcher`]: no query clears anything).
pub struct RobustPlanner<'g> {
    graph: &'g Graph,
    searcher: Searcher<'g>,
    use_labels: bool,
    generation: u32,
    /// `dg` known for this generation.
    dg_stamp: Vec<u32>,
    dg: Vec<u32>,
    goal_stamp: Vec<u32>,
    start_stamp: Vec<u32>,
    /// Index into `nodes` for this generation.
    node_stamp: Vec<u32>,
    node_of: Vec<u32>,
    nodes: Vec<u32>,
    /// `nodes[layer_start[L]..layer_start[L + 1]]` is layer L.
    layer_start: Vec<usize>,
    steps: Vec<DagStep>,
    best: Vec<f64>,
    choice: Vec<(u32, f64)>,
    frontier: Vec<u32>,
    next: Vec<u32>,
}

impl<'g> RobustPlanner<'g> {
    /// A planner for `graph`, with scratch for its size.
    pub fn new(graph: &'g Graph) -> RobustPlanner<'g> {
        let n = graph.len();
        RobustPlanner {
            graph,
            searcher: Searcher::new(graph),
            use_labels: true,
            generation: 0,
            dg_stamp: vec![0; n],
            dg: vec![0; n],
            goal_stamp: vec![0; n],
            start_stamp: vec![0; n],
            node_stamp: vec![0; n],
            node_of: vec![0; n],
            nodes: Vec::new(),
            layer_start: Vec::new(),
            steps: Vec::new(),
            best: Vec::new(),
            choice: Vec::new(),
            frontier: Vec::new(),
            next: Vec::new(),
        }
    }

    /// Whether distances come from the file's distance labels when it has them (the
    /// default) or always from a search. Benchmarks and tests compare the two.
    pub fn set_use_labels(&mut self, on: bool) {
        self.use_labels = on;
    }

    /// The graph planned on.
    pub fn graph(&self) -> &'g Graph {
        self.graph
    }

    /// A robust plan from configuration `from` to configuration `to`, steps scored by
    /// the index's margins.
    pub fn plan(
        &mut self,
        from: u32,
        to: u32,
        index: &CaptureIndex,
    ) -> Result<RobustPlan, RobustError> {
        self.plan_with(
            &[Start {
                id: from,
                margin: f64::INFINITY,
            }],
            &[to],
            index,
        )
    }

    /// A robust plan from wherever in `start` the object lies: among the configurations
    /// that capture the box, those with the fewest steps to a goal, and of their plans
    /// the one of largest robustness counting the box's margin for its first
    /// configuration.
    pub fn plan_from_box(
        &mut self,
        start: &PoseBox,
        goals: &[u32],
        index: &CaptureIndex,
    ) -> Result<RobustPlan, RobustError> {
        let starts: Vec<Start> = index
            .captures(start)
            .into_iter()
            .map(|c| Start {
                id: c.id,
                margin: c.margin,
            })
            .collect();
        self.plan_with(&starts, goals, index)
    }

    /// The general query: a shortest plan from any of `starts` to any of `goals` (the
    /// fewest steps first), of largest robustness `min(start margin, step margins)`,
    /// steps scored by `margins`.
    pub fn plan_with(
        &mut self,
        starts: &[Start],
        goals: &[u32],
        margins: &impl StepMargin,
    ) -> Result<RobustPlan, RobustError> {
        let n = self.graph.len();
        let unknown = |id: u32| RobustError::UnknownConfig { id, len: n };
        if let Some(s) = starts.iter().find(|s| s.id as usize >= n) {
            return Err(unknown(s.id));
        }
        if let Some(&g) = goals.iter().find(|&&g| g as usize >= n) {
            return Err(unknown(g));
        }
        if starts.is_empty() {
            return Err(RobustError::NoStart);
        }
        if goals.is_empty() {
            return Err(RobustError::NoGoal);
        }
        // One pair: the index tells why there is no plan, in O(1).
        if let ([s], [g]) = (starts, goals) {
            self.searcher.check_reachable(s.id, *g)?;
        }
        if self.use_labels && self.graph.has_labels() && goals.len() <= LABEL_GOALS {
            let gen = self.begin(starts, goals);
            if let Some(plan) = self.layered(gen, starts, goals, margins, true) {
                return plan;
            }
            tracing::warn!(
                file = %self.graph.path().display(),
                "the distance labels disagree with the edges; searching"
            );
        }
        // A new generation: what the labels said must not pass for the search's marks.
        let gen = self.begin(starts, goals);
        self.backward_search(gen, starts, goals);
        match self.layered(gen, starts, goals, margins, false) {
            Some(plan) => plan,
            None => Err(Unreachable::NotReachable.into()),
        }
    }

    /// A new generation with the goals and starts marked.
    fn begin(&mut self, starts: &[Start], goals: &[u32]) -> u32 {
        let gen = self.next_generation();
        for &g in goals {
            self.goal_stamp[g as usize] = gen;
        }
        for s in starts {
            self.start_stamp[s.id as usize] = gen;
        }
        gen
    }

    fn next_generation(&mut self) -> u32 {
        if self.generation == u32::MAX {
            for v in [
                &mut self.dg_stamp,
                &mut self.goal_stamp,
                &mut self.start_stamp,
                &mut self.node_stamp,
            ] {
                v.fill(0);
            }
            self.generation = 0;
        }
        self.generation += 1;
        self.generation
    }

    /// Breadth-first search backwards from the goals, level by level, until a level holds
    /// a start (that level completed): `dg` for every vertex within it.
    fn backward_search(&mut self, gen: u32, starts: &[Start], goals: &[u32]) {
        let g = self.graph;
        let scc = g.scc_ids();
        // SCC ids never decrease along an edge: a plan never visits an SCC below its
        // start's.
        let lo = starts.iter().map(|s| scc[s.id as usize]).min().unwrap_or(0);
        self.frontier.clear();
        let mut found = false;
        for &v in goals {
            if self.dg_stamp[v as usize] != gen {
                self.dg_stamp[v as usize] = gen;
                self.dg[v as usize] = 0;
                self.frontier.push(v);
                found |= self.start_stamp[v as usize] == gen;
            }
        }
        let mut level = 0;
        while !found && !self.frontier.is_empty() {
            level += 1;
            self.next.clear();
            for &u in &self.frontier {
                for &p in g.predecessors(u) {
                    let pi = p as usize;
                    if scc[pi] < lo || self.dg_stamp[pi] == gen {
                        continue;
                    }
                    self.dg_stamp[pi] = gen;
                    self.dg[pi] = level;
                    found |= self.start_stamp[pi] == gen;
                    self.next.push(p);
                }
            }
            std::mem::swap(&mut self.frontier, &mut self.next);
        }
    }

    /// `dg(v)`, from the labels (memoised) or from the search's marks (`u32::MAX`: more
    /// than the search went, or no path).
    fn dg(&mut self, gen: u32, v: u32, goals: &[u32], labels: bool) -> u32 {
        let vi = v as usize;
        if self.dg_stamp[vi] == gen {
            return self.dg[vi];
        }
        if !labels {
            return u32::MAX;
        }
        let d = if self.goal_stamp[vi] == gen {
            0
        } else {
            match self.graph.labels() {
                Some(l) => goals
                    .iter()
                    .filter_map(|&g| l.meet(l.lists(v, g)).map(|m| m.steps()))
                    .min()
                    .unwrap_or(u32::MAX),
                None => u32::MAX,
            }
        };
        self.dg_stamp[vi] = gen;
        self.dg[vi] = d;
        d
    }

    /// Lays out the DAG, takes the max-min and reads off the plan. `None` when the DAG
    /// does not reach a goal although `dg` said it would (labels that disagree with the
    /// edges; by search it cannot happen).
    fn layered(
        &mut self,
        gen: u32,
        starts: &[Start],
        goals: &[u32],
        margins: &impl StepMargin,
        labels: bool,
    ) -> Option<Result<RobustPlan, RobustError>> {
        let mut d = u32::MAX;
        for s in starts {
            d = d.min(self.dg(gen, s.id, goals, labels));
        }
        if d == u32::MAX {
            // By labels an exact "no plan"; by search, the search ran dry.
            return Some(Err(Unreachable::NotReachable.into()));
        }
        self.nodes.clear();
        self.layer_start.clear();
        self.steps.clear();
        self.best.clear();
        self.choice.clear();
        self.layer_start.push(0);
        // Layer 0: the starts at distance d, each once with its best margin.
        for s in starts {
            if self.dg(gen, s.id, goals, labels) != d {
                continue;
            }
            let si = s.id as usize;
            let m = nan_low(s.margin);
            if self.node_stamp[si] == gen {
                let k = self.node_of[si] as usize;
                self.best[k] = self.best[k].max(m);
            } else {
                self.node_stamp[si] = gen;
                self.node_of[si] = self.nodes.len() as u32;
                self.nodes.push(s.id);
                self.best.push(m);
            }
        }
        self.layer_start.push(self.nodes.len());
        // The start margins are kept aside: `best` is reused for the max-min below.
        let start_margins: Vec<f64> = self.best.clone();
        for level in 0..d {
            let want = d - level - 1;
            let (a, b) = (self.layer_start[level as usize], self.nodes.len());
            for k in a..b {
                let v = self.nodes[k];
                for &w in self.graph.successors(v) {
                    let wi = w as usize;
                    let on = if want == 0 {
                        self.goal_stamp[wi] == gen
                    } else {
                        self.goal_stamp[wi] != gen && self.dg(gen, w, goals, labels) == want
                    };
                    if !on {
                        continue;
                    }
                    if self.node_stamp[wi] != gen {
                        self.node_stamp[wi] = gen;
                        self.node_of[wi] = self.nodes.len() as u32;
                        self.nodes.push(w);
                    }
                    self.steps.push(DagStep {
                        from: k as u32,
                        to: self.node_of[wi],
                        margin: nan_low(margins.step_margin(v, w)),
                    });
                }
            }
            if self.nodes.len() == b {
                return None;
            }
            self.layer_start.push(self.nodes.len());
        }

        // Max-min backwards: steps were appended layer by layer, so in reverse every
        // step's end is final before its start is looked at.
        let len = self.nodes.len();
        let last = self.layer_start[d as usize];
        self.best.clear();
        self.best.extend((0..len).map(|k| {
            if k >= last {
                f64::INFINITY
            } else {
                f64::NEG_INFINITY
            }
        }));
        self.choice.clear();
        self.choice.resize(len, (u32::MAX, f64::NAN));
        for step in self.steps.iter().rev() {
            let (v, w) = (step.from as usize, step.to as usize);
            let value = step.margin.min(self.best[w]);
            let better = value > self.best[v]
                || (value == self.best[v]
                    && (self.choice[v].0 == u32::MAX
                        || self.nodes[w] < self.nodes[self.choice[v].0 as usize]));
            if better {
                self.best[v] = value;
                self.choice[v] = (step.to, step.margin);
            }
        }
        // The start: the largest min(start margin, best), then the smallest id.
        let mut pick: Option<(f64, u32, usize)> = None;
        for (k, &m) in start_margins.iter().enumerate() {
            let value = m.min(self.best[k]);
            let id = self.nodes[k];
            if pick.is_none_or(|(pv, pid, _)| value > pv || (value == pv && id < pid)) {
                pick = Some((value, id, k));
            }
        }
        let (robustness, _, first) = pick?;
        let mut k = first;
        let mut path = Vec::with_capacity(d as usize + 1);
        path.push(self.nodes[k]);
        let mut step_margins = Vec::with_capacity(d as usize);
        while k < last {
            // Every node below the last layer has a step; `get` only keeps a broken
            // invariant from panicking.
            let (next, m) = self.choice[k];
            k = next as usize;
            path.push(*self.nodes.get(k)?);
            step_margins.push(m);
        }
        Some(Ok(RobustPlan {
            start_margin: start_margins[first],
            path,
            margins: step_margins,
            robustness,
        }))
    }
}

/// NaN scores as the worst margin, so that it never wins a max.
fn nan_low(m: f64) -> f64 {
    if m.is_nan() {
        f64::NEG_INFINITY
    } else {
        m
    }
}
