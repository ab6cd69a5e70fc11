//! Robust plans: among the plans with the fewest steps, one whose least step margin is
//! largest (`model.md`, "Capture and robustness").
//!
//! Every shortest plan runs in the *shortest-path DAG*: with `D` the fewest steps from
//! the starts to the goals, `ds(v)` the fewest from a start to `v` and `dg(v)` from `v`
//! to a goal, the DAG's vertices are those with `ds + dg = D`, in layers by `ds`, and
//! its steps the edges from one layer to the next. The max-min is taken backwards:
//!
//! ```text
//! best(goal) = +∞,   best(v) = max over DAG steps v -> w of min(margin(v -> w), best(w))
//! ```
//!
//! and from the starts, `min(start margin, best(s))`. Each choice is exact (the
//! bottleneck of a path is the min of its first step and the rest), so the plan read off
//! the maximising steps is a shortest plan of largest robustness; ties go to the smaller
//! id, at the start and at every step.
//!
//! **Finding the DAG, by search.** A breadth-first search forwards from the starts and
//! one backwards from the goals, each level completed, the smaller frontier expanded
//! first and both confined to the SCCs a plan can pass (as [`Searcher`]'s search is).
//! The first level at which the two meet gives `D = df + db`, and its meeting vertices
//! all have `ds = df` and `dg = db` exactly (a meeting below either depth would have
//! been found a level earlier): the *seam*, which every shortest plan crosses once. From
//! the seam the DAG is unrolled along the marks, backwards to predecessors one forward
//! level lower and forwards to successors one backward level lower. The work is two
//! balls of about radius D/2, as for a plain plan by search, only with the meeting
//! level completed.
//!
//! **By the distance labels** (when the file has them and there are at most
//! four goals): `D` from one label merge per start, then the layers from the
//! starts, a successor `w` of layer L being on the DAG when `dg(w) = D − L − 1`. A small
//! search backwards from the goals (radius 3) gives `dg` exactly near
//! them and "more than the radius" elsewhere, which settles the last layers; every
//! other candidate costs a merge, a layer's merges asked for together so that their
//! cache misses overlap. The layers follow the graph's own edges and the last must be
//! goals, so labels that disagree with the edges (a damaged file) cannot give a wrong
//! plan: the search answers instead.
//!
//! On the default graph the DAG is small, but telling its vertices apart by the labels
//! takes several merges each, so the two ways cost about the same, and a robust plan
//! costs about what a plain plan by search does (figures: `docs/performance.md`,
//! "Capture and robust plans").

use super::index::CaptureIndex;
use super::margin::PoseBox;
use crate::graph_file::Graph;
use crate::labels::{LabelView, Lists};
use crate::search::{PlanError, Searcher, Unreachable};

/// Label layering costs a merge per goal and candidate; past this many goals the two
/// searches are cheaper.
const LABEL_GOALS: usize = 4;

/// Radius of the goals' ball in label layering: a few hundred vertices on the default
/// graph, cheap next to the merges it saves, and it settles the last layers without
/// merges.
const BALL_RADIUS: u32 = 3;

/// The goals' ball stops growing past a level of this many vertices.
const BALL_LIMIT: usize = 4096;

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

/// A step of the DAG between two of its nodes (indices into the node list).
#[derive(Clone, Copy)]
struct DagStep {
    from: u32,
    to: u32,
    margin: f64,
}

/// A vertex's mark in one search: valid when `stamp` is the query's generation.
#[derive(Clone, Copy, Default)]
struct Mark {
    stamp: u32,
    dist: u32,
}

/// Robust plans on one graph, reusing its scratch memory across queries (generation
/// stamps, as in [`Searcher`]: no query clears anything).
pub struct RobustPlanner<'g> {
    graph: &'g Graph,
    searcher: Searcher<'g>,
    generation: u32,
    fwd: Vec<Mark>,
    bwd: Vec<Mark>,
    /// The start's margin (best over repeats) where `fwd` says distance 0.
    start_margin: Vec<f64>,
    /// Index into `nodes`, valid when `stamp` is current.
    node: Vec<Mark>,
    nodes: Vec<u32>,
    /// Layer `L` of the DAG is `nodes[layers[L].0..layers[L].1]`.
    layers: Vec<(usize, usize)>,
    /// Steps found unrolling towards the starts (from-layers decreasing) and towards the
    /// goals (from-layers increasing).
    steps_down: Vec<DagStep>,
    steps_up: Vec<DagStep>,
    best: Vec<f64>,
    choice: Vec<(u32, f64)>,
    fwd_frontier: Vec<u32>,
    bwd_frontier: Vec<u32>,
    next: Vec<u32>,
    seam: Vec<u32>,
    use_labels: bool,
    /// Label layering: the candidate steps of a layer, the vertices to merge, their lists.
    pending: Vec<(u32, u32)>,
    batch: Vec<u32>,
    lists: Vec<Lists>,
}

impl<'g> RobustPlanner<'g> {
    /// A planner for `graph`, with scratch for its size (about 60 bytes a
    /// configuration, allocated once).
    pub fn new(graph: &'g Graph) -> RobustPlanner<'g> {
        let n = graph.len();
        RobustPlanner {
            graph,
            searcher: Searcher::new(graph),
            generation: 0,
            fwd: vec![Mark::default(); n],
            bwd: vec![Mark::default(); n],
            start_margin: vec![f64::NEG_INFINITY; n],
            node: vec![Mark::default(); n],
            nodes: Vec::new(),
            layers: Vec::new(),
            steps_down: Vec::new(),
            steps_up: Vec::new(),
            best: Vec::new(),
            choice: Vec::new(),
            fwd_frontier: Vec::new(),
            bwd_frontier: Vec::new(),
            next: Vec::new(),
            seam: Vec::new(),
            use_labels: true,
            pending: Vec::new(),
            batch: Vec::new(),
            lists: Vec::new(),
        }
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
    /// steps scored by `margins`. A start listed twice counts with its larger margin.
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
        // Sets: only starts in a goal's weakly connected component can reach it; the
        // others would only make the searches run dry.
        let kept: Vec<Start>;
        let starts = if starts.len() > 1 || goals.len() > 1 {
            kept = self.reachable_starts(starts, goals)?;
            &kept[..]
        } else {
            starts
        };
        if self.use_labels && goals.len() <= LABEL_GOALS {
            if let Some(labels) = self.graph.labels() {
                let gen = self.next_generation();
                match self.label_layers(gen, labels, starts, goals, margins) {
                    Some(Some(d)) => {
                        return self.best_plan(d).ok_or(Unreachable::NotReachable.into())
                    }
                    // "No plan" is not taken from the labels alone (a damaged file could
                    // say so wrongly): the search settles it.
                    Some(None) => {}
                    None => tracing::warn!(
                        file = %self.graph.path().display(),
                        "the distance labels disagree with the edges; searching"
                    ),
                }
            }
        }
        // A new generation: nothing the labels said may pass for a search's mark.
        let gen = self.next_generation();
        let (df, d) = self
            .meet(gen, starts, goals)
            .ok_or(Unreachable::NotReachable)?;
        self.unroll(gen, df, d, margins);
        self.best_plan(d).ok_or(Unreachable::NotReachable.into())
    }

    /// The starts that share a weakly connected component with some goal; if there are
    /// none, why: no goal on a start's base face, or none in a start's component.
    fn reachable_starts(&self, starts: &[Start], goals: &[u32]) -> Result<Vec<Start>, RobustError> {
        let g = self.graph;
        let wcc = |v: u32| g.wcc(v);
        let face = |v: u32| g.config(v).map(|c| c.base_face);
        let kept: Vec<Start> = starts
            .iter()
            .filter(|s| goals.iter().any(|&t| wcc(t) == wcc(s.id)))
            .copied()
            .collect();
        if !kept.is_empty() {
            return Ok(kept);
        }
        let same_face = starts
            .iter()
            .any(|s| goals.iter().any(|&t| face(t) == face(s.id)));
        Err(if same_face {
            Unreachable::OtherComponent
        } else {
            Unreachable::OtherBaseFace
        }
        .into())
    }

    /// Whether `dg` comes from the file's distance labels when it has them and the goal
    /// set is small (the default), or the DAG is always found by search. Benchmarks and
    /// tests compare the two.
    pub fn set_use_labels(&mut self, on: bool) {
        self.use_labels = on;
    }

    /// `dg(v)` by the labels: the least over the goals of a label merge.
    fn label_dg(labels: &LabelView, v: u32, goals: &[u32]) -> u32 {
        goals
            .iter()
            .filter_map(|&t| labels.meet(labels.lists(v, t)).map(|m| m.steps()))
            .min()
            .unwrap_or(u32::MAX)
    }

    /// The DAG laid out layer by layer from the starts, `dg` from the labels: `D` (and
    /// the DAG in `nodes`, `layers`, `steps_up`); `Some(None)` when the labels say no
    /// start reaches a goal; `None` when a layer comes out empty before the goals (labels
    /// that disagree with the edges).
    ///
    /// A step `v -> w` out of layer L is on the DAG when `dg(w) = D − L − 1`. Most
    /// candidates are settled without a merge: the goals' own ball of radius
    /// [`BALL_RADIUS`] (one small search backwards) gives `dg` exactly inside it and
    /// says `dg > r` outside, and a vertex already placed is in its layer. The merges
    /// left are done a layer at a time, every list asked for first, so that their cache
    /// misses overlap.
    fn label_layers(
        &mut self,
        gen: u32,
        labels: LabelView,
        starts: &[Start],
        goals: &[u32],
        margins: &impl StepMargin,
    ) -> Option<Option<u32>> {
        let g = self.graph;
        // The starts' distances; the nearest ones are layer 0.
        let mut d = u32::MAX;
        for s in starts {
            let v = s.id as usize;
            if self.fwd[v].stamp != gen {
                let dg = Self::label_dg(&labels, s.id, goals);
                self.fwd[v] = Mark {
                    stamp: gen,
                    dist: dg,
                };
                self.start_margin[v] = f64::NEG_INFINITY;
            }
            self.start_margin[v] = self.start_margin[v].max(nan_low(s.margin));
            d = d.min(self.fwd[v].dist);
        }
        if d == u32::MAX {
            return Some(None);
        }
        let r = self.goal_ball(gen, goals, BALL_RADIUS.min(d));
        self.nodes.clear();
        self.steps_up.clear();
        self.steps_down.clear();
        self.layers.clear();
        for s in starts {
            if self.fwd[s.id as usize].dist == d {
                self.add_node(gen, s.id);
            }
        }
        self.layers.push((0, self.nodes.len()));
        for layer in 0..d {
            let want = d - layer - 1;
            let (a, b) = self.layers[layer as usize];
            self.pending.clear();
            self.batch.clear();
            for k in a..b {
                let v = self.nodes[k];
                for &w in g.successors(v) {
                    let wi = w as usize;
                    if self.node[wi].stamp == gen {
                        // Placed in this layer or an earlier one (the next layer is
                        // placed below): dg(w) >= D − L.
                        continue;
                    }
                    let m = self.bwd[wi];
                    if m.stamp == gen {
                        // Known exactly, or (u32::MAX) already in this layer's batch,
                        // or out of reach.
                        if m.dist == want || m.dist == u32::MAX {
                            self.pending.push((k as u32, w));
                        }
                    } else if want > r {
                        // Asked for now, merged below with the rest of the layer's.
                        self.bwd[wi] = Mark {
                            stamp: gen,
                            dist: u32::MAX,
                        };
                        self.batch.push(w);
                        self.pending.push((k as u32, w));
                    }
                    // Otherwise w is outside the goals' ball: dg(w) > r >= want.
                }
            }
            self.lists.clear();
            for &w in &self.batch {
                for &t in goals {
                    self.lists.push(labels.lists(w, t));
                }
            }
            for (j, &w) in self.batch.iter().enumerate() {
                let per = goals.len();
                let dg = self.lists[j * per..(j + 1) * per]
                    .iter()
                    .filter_map(|l| labels.meet(l.clone()).map(|m| m.steps()))
                    .min()
                    .unwrap_or(u32::MAX);
                self.bwd[w as usize].dist = dg;
            }
            for i in 0..self.pending.len() {
                let (k, w) = self.pending[i];
                let placed = self.node[w as usize].stamp == gen;
                if !placed && self.bwd[w as usize].dist != want {
                    continue;
                }
                let to = self.add_node(gen, w);
                let v = self.nodes[k as usize];
                self.steps_up.push(DagStep {
                    from: k,
                    to,
                    margin: nan_low(margins.step_margin(v, w)),
                });
            }
            if self.nodes.len() == b {
                return None;
            }
            self.layers.push((b, self.nodes.len()));
        }
        // The last layer must be goals, whatever the labels said.
        let (a, b) = self.layers[d as usize];
        let goal = |v: u32| self.bwd[v as usize].stamp == gen && self.bwd[v as usize].dist == 0;
        self.nodes[a..b].iter().all(|&v| goal(v)).then_some(Some(d))
    }

    /// Marks `dg` exactly for every vertex within `radius` of the goals (a search
    /// backwards, each level completed), stopping early once a level passes
    /// [`BALL_LIMIT`] vertices; the radius reached.
    fn goal_ball(&mut self, gen: u32, goals: &[u32], radius: u32) -> u32 {
        let g = self.graph;
        self.bwd_frontier.clear();
        for &t in goals {
            if self.bwd[t as usize].stamp != gen {
                self.bwd[t as usize] = Mark {
                    stamp: gen,
                    dist: 0,
                };
                self.bwd_frontier.push(t);
            }
        }
        let mut reached = 0;
        while reached < radius && self.bwd_frontier.len() <= BALL_LIMIT {
            reached += 1;
            self.next.clear();
            for &u in &self.bwd_frontier {
                for &p in g.predecessors(u) {
                    if self.bwd[p as usize].stamp != gen {
                        self.bwd[p as usize] = Mark {
                            stamp: gen,
                            dist: reached,
                        };
                        self.next.push(p);
                    }
                }
            }
            std::mem::swap(&mut self.bwd_frontier, &mut self.next);
        }
        reached
    }

    fn next_generation(&mut self) -> u32 {
        if self.generation == u32::MAX {
            // Stamps from 2^32 - 1 queries ago would look current again: start afresh.
            self.fwd.fill(Mark::default());
            self.bwd.fill(Mark::default());
            self.node.fill(Mark::default());
            self.generation = 0;
        }
        self.generation += 1;
        self.generation
    }

    /// The two searches, up to the first level at which they meet: `(df, D)`, with the
    /// meeting vertices (all at `ds = df`, `dg = D − df`) in `self.seam`; `None` when
    /// no start reaches a goal.
    fn meet(&mut self, gen: u32, starts: &[Start], goals: &[u32]) -> Option<(u32, u32)> {
        let g = self.graph;
        let scc = g.scc_ids();
        // SCC ids never decrease along an edge, so no plan leaves [lo, hi].
        let lo = starts.iter().map(|s| scc[s.id as usize]).min()?;
        let hi = goals.iter().map(|&v| scc[v as usize]).max()?;
        self.seam.clear();
        self.fwd_frontier.clear();
        self.bwd_frontier.clear();
        for s in starts {
            let v = s.id as usize;
            if self.fwd[v].stamp != gen {
                self.fwd[v] = Mark {
                    stamp: gen,
                    dist: 0,
                };
                self.start_margin[v] = f64::NEG_INFINITY;
                self.fwd_frontier.push(s.id);
            }
            self.start_margin[v] = self.start_margin[v].max(nan_low(s.margin));
        }
        for &t in goals {
            let v = t as usize;
            if self.bwd[v].stamp != gen {
                self.bwd[v] = Mark {
                    stamp: gen,
                    dist: 0,
                };
                self.bwd_frontier.push(t);
                if self.fwd[v].stamp == gen {
                    self.seam.push(t);
                }
            }
        }
        let (mut df, mut db) = (0u32, 0u32);
        while self.seam.is_empty() {
            if self.fwd_frontier.is_empty() || self.bwd_frontier.is_empty() {
                return None;
            }
            self.next.clear();
            if self.fwd_frontier.len() <= self.bwd_frontier.len() {
                df += 1;
                for &u in &self.fwd_frontier {
                    for &v in g.successors(u) {
                        let vi = v as usize;
                        if scc[vi] > hi || self.fwd[vi].stamp == gen {
                            continue;
                        }
                        self.fwd[vi] = Mark {
                            stamp: gen,
                            dist: df,
                        };
                        if self.bwd[vi].stamp == gen {
                            self.seam.push(v);
                        }
                        self.next.push(v);
                    }
                }
                std::mem::swap(&mut self.fwd_frontier, &mut self.next);
            } else {
                db += 1;
                for &u in &self.bwd_frontier {
                    for &v in g.predecessors(u) {
                        let vi = v as usize;
                        if scc[vi] < lo || self.bwd[vi].stamp == gen {
                            continue;
                        }
                        self.bwd[vi] = Mark {
                            stamp: gen,
                            dist: db,
                        };
                        if self.fwd[vi].stamp == gen {
                            self.seam.push(v);
                        }
                        self.next.push(v);
                    }
                }
                std::mem::swap(&mut self.bwd_frontier, &mut self.next);
            }
        }
        Some((df, df + db))
    }

    /// Adds `v` to the DAG (layer being built) if it is not there yet; its node index.
    fn add_node(&mut self, gen: u32, v: u32) -> u32 {
        let m = &mut self.node[v as usize];
        if m.stamp != gen {
            *m = Mark {
                stamp: gen,
                dist: self.nodes.len() as u32,
            };
            self.nodes.push(v);
        }
        m.dist
    }

    /// Lays out the DAG from the seam (layer `df`): towards the starts along the forward
    /// marks, towards the goals along the backward ones, scoring every step.
    fn unroll(&mut self, gen: u32, df: u32, d: u32, margins: &impl StepMargin) {
        let g = self.graph;
        self.nodes.clear();
        self.steps_down.clear();
        self.steps_up.clear();
        self.layers.clear();
        self.layers.resize(d as usize + 1, (0, 0));
        let mut seam = std::mem::take(&mut self.seam);
        seam.sort_unstable();
        for &v in &seam {
            self.add_node(gen, v);
        }
        self.seam = seam;
        self.layers[df as usize] = (0, self.nodes.len());
        for layer in (1..=df).rev() {
            let (a, b) = self.layers[layer as usize];
            for k in a..b {
                let v = self.nodes[k];
                for &p in g.predecessors(v) {
                    let m = self.fwd[p as usize];
                    if m.stamp == gen && m.dist == layer - 1 {
                        let from = self.add_node(gen, p);
                        self.steps_down.push(DagStep {
                            from,
                            to: k as u32,
                            margin: nan_low(margins.step_margin(p, v)),
                        });
                    }
                }
            }
            self.layers[layer as usize - 1] = (b, self.nodes.len());
        }
        for layer in df..d {
            let (a, b) = self.layers[layer as usize];
            let want = d - layer - 1;
            let start = self.nodes.len();
            for k in a..b {
                let v = self.nodes[k];
                for &w in g.successors(v) {
                    let m = self.bwd[w as usize];
                    if m.stamp == gen && m.dist == want {
                        let to = self.add_node(gen, w);
                        self.steps_up.push(DagStep {
                            from: k as u32,
                            to,
                            margin: nan_low(margins.step_margin(v, w)),
                        });
                    }
                }
            }
            self.layers[layer as usize + 1] = (start, self.nodes.len());
        }
    }

    /// The max-min over the DAG laid out by [`Self::unroll`] and the plan it picks.
    fn best_plan(&mut self, d: u32) -> Option<RobustPlan> {
        let len = self.nodes.len();
        let (goal_a, goal_b) = self.layers[d as usize];
        self.best.clear();
        self.best.extend((0..len).map(|k| {
            if (goal_a..goal_b).contains(&k) {
                f64::INFINITY
            } else {
                f64::NEG_INFINITY
            }
        }));
        self.choice.clear();
        self.choice.resize(len, (u32::MAX, f64::NAN));
        // From the goals' side back: every step's end is final before its start is seen.
        let order = self.steps_up.iter().rev().chain(self.steps_down.iter());
        for step in order {
            let (v, w) = (step.from as usize, step.to as usize);
            let value = step.margin.min(self.best[w]);
            let (c, _) = self.choice[v];
            let better = value > self.best[v]
                || (value == self.best[v]
                    && (c == u32::MAX || self.nodes[w] < self.nodes[c as usize]));
            if better {
                self.best[v] = value;
                self.choice[v] = (step.to, step.margin);
            }
        }
        // The start: the largest min(start margin, best), then the smallest id.
        let (a, b) = self.layers[0];
        let mut pick: Option<(f64, u32, usize)> = None;
        for k in a..b {
            let id = self.nodes[k];
            let value = self.start_margin[id as usize].min(self.best[k]);
            if pick.is_none_or(|(pv, pid, _)| value > pv || (value == pv && id < pid)) {
                pick = Some((value, id, k));
            }
        }
        let (robustness, first, mut k) = pick?;
        let mut path = Vec::with_capacity(d as usize + 1);
        path.push(first);
        let mut margins = Vec::with_capacity(d as usize);
        for _ in 0..d {
            // Every node below the goals' layer has a step; `get` only keeps a broken
            // invariant from panicking.
            let (next, m) = self.choice[k];
            k = next as usize;
            path.push(*self.nodes.get(k)?);
            margins.push(m);
        }
        Some(RobustPlan {
            start_margin: self.start_margin[first as usize],
            path,
            margins,
            robustness,
        })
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
