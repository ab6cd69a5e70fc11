//! Shortest plans on a mapped graph.
//!
//! A plan is a shortest sequence of configurations in which every consecutive pair is an
//! edge (`model.md`, "Plan"). [`Searcher::plan`] answers a query in three stages:
//!
//! 1. ids are checked ([`PlanError::UnknownConfig`]);
//! 2. the reachability index decides whether a plan exists at all, in O(1): different
//!    base faces, then different weakly connected components, then the SCC condensation
//!    (topological order, then the closure bitset of the component, or its interval
//!    labels where the file has no bitset; see `docs/graph-format.md`), so that
//!    unreachable pairs cost no search;
//! 3. where the file has distance labels ([`crate::labels`]), the plan is read off them:
//!    a merge of two sorted lists gives the length and the hub, parent links give the
//!    configurations, and every step is checked against the edges before the plan is
//!    handed out (a plan is always a real path of the file, labels or not). A plan found
//!    this way needs only the first two checks of stage 2 (base face, component); the
//!    condensation is asked only when the labels give none;
//! 4. otherwise a bidirectional breadth-first search over the forward and reverse CSR,
//!    expanding the smaller frontier one whole level at a time and confined to the SCCs
//!    between the two ends in topological order.
//!
//! Both give shortest plans; where several plans are shortest they may pick different
//! ones. The labels answer a reachable pair tens of times faster than the search does
//! (`docs/performance.md`, "Path queries"), which is why the search is only the
//! fallback.
//!
//! [`plan_bfs_reference`] is the plain one-directional BFS the tests compare against.

use crate::graph_file::Graph;
use crate::labels::HubMarks;
use crate::prefetch::prefetch;
use std::collections::VecDeque;

/// Why no plan exists between two configurations.
#[derive(thiserror::Error, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unreachable {
    /// The goal rests on another base face: no edge changes the base face.
    #[error("the goal rests on another base face, and no transition changes the base face")]
    OtherBaseFace,
    /// Same base face, but another weakly connected component: no edge, in either
    /// direction, links the two groups of configurations.
    #[error("the goal is in another connected component of the transition graph")]
    OtherComponent,
    /// Same weakly connected component, but no directed path from start to goal.
    #[error("no sequence of transitions leads from the start to the goal")]
    NotReachable,
}

/// Why [`Searcher::plan`] returned no plan.
#[derive(thiserror::Error, Debug, Clone, PartialEq, Eq)]
pub enum PlanError {
    /// A configuration id is not in the graph.
    #[error("unknown configuration {id}: the graph has {len} (ids 0..{len})")]
    UnknownConfig {
        /// The id asked for.
        id: u32,
        /// Number of configurations.
        len: usize,
    },
    /// No plan exists at all.
    #[error(transparent)]
    Unreachable(#[from] Unreachable),
    /// Every plan needs more than `limit` steps.
    #[error("{}", step_limit_message(*limit, *needed))]
    StepLimit {
        /// The limit asked for.
        limit: u32,
        /// The shortest plan's number of steps, when known: the distance labels always
        /// know it; a search stops at the limit, so it only knows "more than `limit`"
        /// (`None`).
        needed: Option<u32>,
    },
}

impl PlanError {
    /// The wire protocol's status for this error: one vocabulary for the server, the
    /// command lines and the clients.
    pub fn status(&self) -> schemas::ipc::Status {
        use schemas::ipc::Status;
        match self {
            PlanError::UnknownConfig { .. } => Status::UnknownConfig,
            PlanError::Unreachable(Unreachable::OtherBaseFace) => Status::UnreachableOtherBaseFace,
            PlanError::Unreachable(Unreachable::OtherComponent) => {
                Status::UnreachableOtherComponent
            }
            PlanError::Unreachable(Unreachable::NotReachable) => Status::NotReachable,
            PlanError::StepLimit { .. } => Status::StepLimitExceeded,
        }
    }
}

fn step_limit_message(limit: u32, needed: Option<u32>) -> String {
    match needed {
        Some(n) => format!("the shortest plan takes {n} steps, more than the limit of {limit}"),
        None => format!("no plan within {limit} steps (the search stops at the limit)"),
    }
}

/// A shortest plan: `path[0]` is the start, `path.last()` the goal, and every
/// consecutive pair is an edge of the graph.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Plan {
    /// The configurations visited, start and goal included.
    pub path: Vec<u32>,
}

impl Plan {
    /// Number of steps (edges), one less than the number of configurations.
    pub fn steps(&self) -> usize {
        self.path.len().saturating_sub(1)
    }
}

/// How many frontier vertices ahead of the one expanded [`Side::expand`] asks for the
/// offset of a vertex's list, and for the list itself.
const OFFSET_PREFETCH_DISTANCE: usize = 16;
const LIST_PREFETCH_DISTANCE: usize = 8;

/// One direction of the bidirectional search: which vertices it has reached (a bit
/// each), the vertex each was reached from, and every vertex reached, level by level.
///
/// The bits are what every edge looks at, and a bit a vertex keeps them in cache where
/// a record per vertex would not: on the 20x20 gripper (2.2 M configurations) both
/// directions' bits take 560 KB, the records they replaced (12 bytes a vertex) 54 MB
/// (`docs/performance.md`, "Path queries"). Parents are written once per vertex
/// reached and read only to rebuild the plan.
struct Side {
    seen: Vec<u64>,
    /// Of every vertex reached, the one it was reached from (itself for the root);
    /// meaningless elsewhere.
    parent: Vec<u32>,
    /// Every vertex reached by this query, level after level; the frontier is the last
    /// level, `reached[level..]`.
    reached: Vec<u32>,
    level: usize,
    /// How many levels have been expanded: the frontier's distance from the root.
    depth: u32,
}

impl Side {
    fn new(n: usize) -> Side {
        Side {
            seen: vec![0; n.div_ceil(64)],
            parent: vec![0; n],
            reached: Vec::new(),
            level: 0,
            depth: 0,
        }
    }

    fn start(&mut self, root: u32) {
        self.seen[(root >> 6) as usize] |= 1 << (root & 63);
        self.parent[root as usize] = root;
        self.reached.push(root);
    }

    fn frontier_len(&self) -> usize {
        self.reached.len() - self.level
    }

    /// Expands the frontier by one level along `(off, tgt)`, taking only vertices
    /// `keep` allows; returns the first vertex reached that `other` has reached too.
    fn expand(
        &mut self,
        other: &Side,
        off: &[u64],
        tgt: &[u32],
        keep: impl Fn(usize) -> bool,
    ) -> Option<u32> {
        let end = self.reached.len();
        self.depth += 1;
        for i in self.level..end {
            // The frontier's lists are scattered over the graph: each costs a miss for
            // its offset and one for its targets. Asked for a few vertices ahead (the
            // offset first, the targets once that offset has had time to arrive), they
            // overlap instead of coming one after another.
            if let Some(&ahead) = self.reached.get(i + OFFSET_PREFETCH_DISTANCE) {
                prefetch(off, ahead as usize);
            }
            if let Some(&ahead) = self.reached.get(i + LIST_PREFETCH_DISTANCE) {
                if let Some(&at) = off.get(ahead as usize) {
                    prefetch(tgt, at as usize);
                }
            }
            let u = self.reached[i];
            for &v in &tgt[off[u as usize] as usize..off[u as usize + 1] as usize] {
                let (word, bit) = ((v >> 6) as usize, 1u64 << (v & 63));
                if self.seen[word] & bit != 0 || !keep(v as usize) {
                    continue;
                }
                self.seen[word] |= bit;
                self.parent[v as usize] = u;
                self.reached.push(v);
                if other.seen[word] & bit != 0 {
                    return Some(v);
                }
            }
        }
        self.level = end;
        None
    }

    /// Forgets the query: clears the bits it set (the whole array at once when it
    /// reached more vertices than the array has words).
    fn clear(&mut self) {
        if self.reached.len() >= self.seen.len() {
            self.seen.fill(0);
        } else {
            for &v in &self.reached {
                self.seen[(v >> 6) as usize] = 0;
            }
        }
        self.reached.clear();
        self.level = 0;
        self.depth = 0;
    }

    #[cfg(test)]
    fn is_clear(&self) -> bool {
        self.seen.iter().all(|&w| w == 0) && self.reached.is_empty()
    }
}

/// Plans on one graph, reusing its scratch memory across queries.
///
/// The search's scratch (`Side` for each direction: a bit and a parent per vertex,
/// and the list of vertices reached) is allocated once; a query clears only what it
/// touched.
pub struct Searcher<'g> {
    graph: &'g Graph,
    fwd: Side,
    bwd: Side,
    /// For reading a plan's meeting off the labels (empty for a file without them).
    marks: HubMarks,
    use_labels: bool,
}

impl<'g> Searcher<'g> {
    /// A searcher for `graph`, with scratch for its size.
    pub fn new(graph: &'g Graph) -> Searcher<'g> {
        let n = graph.len();
        Searcher {
            graph,
            fwd: Side::new(n),
            bwd: Side::new(n),
            marks: HubMarks::new(if graph.has_labels() { n } else { 0 }),
            use_labels: true,
        }
    }

    /// Whether plans are read off the file's distance labels when it has them (the
    /// default) or always searched. Benchmarks and tests compare the two.
    pub fn set_use_labels(&mut self, on: bool) {
        self.use_labels = on;
    }

    /// Whether [`Searcher::plan`] answers from distance labels: they are enabled and the
    /// file has them.
    pub fn uses_labels(&self) -> bool {
        self.use_labels && self.graph.has_labels()
    }

    /// The graph searched.
    pub fn graph(&self) -> &'g Graph {
        self.graph
    }

    /// Whether the search's scratch is as a new searcher's (nothing left from a query).
    #[cfg(test)]
    pub(crate) fn scratch_is_clear(&self) -> bool {
        self.fwd.is_clear() && self.bwd.is_clear()
    }

    /// Whether a plan from `from` to `to` can exist, decided by the reachability index
    /// alone (O(1), no search). `Ok(())` means reachable, or — only for components the
    /// file stores without closure bitsets — not refuted, in which case the search
    /// decides.
    pub fn check_reachable(&self, from: u32, to: u32) -> Result<(), PlanError> {
        self.reach_verdict(from, to).map(|_| ())
    }

    /// [`Searcher::check_reachable`], telling also whether the index decided (`true`:
    /// reachable for sure) or only failed to refute (`false`).
    fn reach_verdict(&self, from: u32, to: u32) -> Result<bool, PlanError> {
        self.component_verdict(from, to)?;
        self.order_verdict(from, to)
    }

    /// The cheap half of the index: ids, base faces, weakly connected components (one
    /// load per end each).
    fn component_verdict(&self, from: u32, to: u32) -> Result<(), PlanError> {
        let g = self.graph;
        let len = g.len();
        let (Some(cf), Some(ct)) = (g.config(from), g.config(to)) else {
            let id = if (from as usize) < len { to } else { from };
            return Err(PlanError::UnknownConfig { id, len });
        };
        if from == to {
            return Ok(());
        }
        if cf.base_face != ct.base_face {
            return Err(Unreachable::OtherBaseFace.into());
        }
        let wcc = g.wcc_ids();
        if wcc[from as usize] != wcc[to as usize] {
            return Err(Unreachable::OtherComponent.into());
        }
        Ok(())
    }

    /// The rest of the index, for two ends of one component: the SCC condensation's
    /// order and closure (a few dependent loads).
    fn order_verdict(&self, from: u32, to: u32) -> Result<bool, PlanError> {
        if from == to {
            return Ok(true);
        }
        let scc = self.graph.scc_ids();
        match self.graph.scc_reaches(scc[from as usize], scc[to as usize]) {
            Some(false) => Err(Unreachable::NotReachable.into()),
            Some(true) => Ok(true),
            None => Ok(false),
        }
    }

    /// A shortest plan from `from` to `to` with at most `max_steps` steps (no limit when
    /// `None`). `from == to` gives the 0-step plan.
    ///
    /// Unreachable pairs are answered by the index before any search (see
    /// [`Searcher::check_reachable`]). With a limit, the search stops as soon as its
    /// two depths add up to `max_steps`, so it never explores further than a plan of
    /// that length could reach; stopping there answers [`PlanError::StepLimit`]. (For a component without closure bitsets whose pair
    /// the interval labels cannot refute, StepLimit is also what an unreachable pair
    /// gets when the limit stops the search first.)
    ///
    /// With distance labels the limit costs nothing and [`PlanError::StepLimit`] says how
    /// many steps the shortest plan needs.
    pub fn plan(&mut self, from: u32, to: u32, max_steps: Option<u32>) -> Result<Plan, PlanError> {
        self.plan_with(from, to, max_steps, |_| {})
    }

    /// [`Searcher::plan`], showing `found` a plan read off the labels before it is
    /// checked against the edges, so that a caller can ask for what it will read about
    /// the plan's configurations while the check waits on memory. What `found` sees may
    /// still be refused (a damaged file); nothing is shown for a plan found by search.
    pub fn plan_with(
        &mut self,
        from: u32,
        to: u32,
        max_steps: Option<u32>,
        found: impl FnOnce(&[u32]),
    ) -> Result<Plan, PlanError> {
        let labels = self.graph.labels().filter(|_| self.use_labels);
        // Where the label lists start is asked for first: the index's loads below do not
        // depend on it, so the cache misses of both overlap.
        if let Some(l) = labels {
            l.prefetch(from, to);
        }
        self.component_verdict(from, to)?;
        if from == to {
            return Ok(Plan { path: vec![from] });
        }
        let limit = max_steps.unwrap_or(u32::MAX);
        let Some(labels) = labels else {
            self.order_verdict(from, to)?;
            return self.bidirectional(from, to, limit);
        };
        let meeting = labels.meet_marked(labels.lists(from, to), &mut self.marks);
        if let Some(m) = meeting {
            if m.steps() > limit {
                return Err(PlanError::StepLimit {
                    limit,
                    needed: Some(m.steps()),
                });
            }
            // A plan read off the labels is checked edge by edge, so it needs no word
            // from the rest of the index.
            let mut path = Vec::with_capacity(m.steps() as usize + 1);
            if labels.path(from, to, m, &mut path) && {
                found(&path);
                self.is_path(&path, from, to)
            } {
                return Ok(Plan { path });
            }
        }
        // Exact labels say no plan: only if the index says "reachable for sure" do the
        // two disagree (a damaged file), and the search settles it.
        let decided = self.order_verdict(from, to)?;
        if meeting.is_none() && !decided {
            return Err(Unreachable::NotReachable.into());
        }
        tracing::warn!(
            from,
            to,
            file = %self.graph.path().display(),
            "the distance labels do not hold a plan the index says exists; searching"
        );
        self.bidirectional(from, to, limit)
    }

    /// Every step of `path` is an edge, from `from` to `to`.
    fn is_path(&self, path: &[u32], from: u32, to: u32) -> bool {
        // Every step's list asked for before the first lookup: one wave of cache misses
        // for the whole plan, where each lookup would wait on its own two.
        self.graph
            .prefetch_successors(&path[..path.len().saturating_sub(1)]);
        // No early exit: the lookups are independent, and without a branch on each one
        // the processor overlaps their cache misses.
        let steps = path.windows(2).fold(true, |ok, w| {
            ok & self.graph.successors(w[0]).binary_search(&w[1]).is_ok()
        });
        steps && path.first() == Some(&from) && path.last() == Some(&to)
    }

    /// Bidirectional BFS, level by level, expanding the side with the smaller frontier.
    ///
    /// Meetings are detected when one side discovers a vertex the other has marked.
    /// Why the result is shortest: before a level is expanded no vertex is marked by both
    /// sides, and any path of length `<= df + db` has a vertex within `df` of the start
    /// and `db` of the goal, which both sides would have marked; so every plan is longer
    /// than `df + db`. A meeting found while one side goes one level deeper is at most
    /// `df + db + 1` long, hence shortest: so the first meeting ends the search. (Every
    /// vertex the other side has marked is at most `db` from the goal, and one nearer
    /// than `db` would give a plan of at most `df + db`, which does not exist.)
    ///
    /// The search is confined to SCCs with ids between `scc(from)` and `scc(to)`: SCC ids
    /// never decrease along an edge, so no vertex outside that range lies on a plan.
    fn bidirectional(&mut self, from: u32, to: u32, limit: u32) -> Result<Plan, PlanError> {
        let found = self.search_both(from, to, limit);
        let plan = found.map(|meet| self.reconstruct(from, to, meet));
        self.fwd.clear();
        self.bwd.clear();
        plan
    }

    /// The search of [`Searcher::bidirectional`]: the vertex where the two sides met.
    fn search_both(&mut self, from: u32, to: u32, limit: u32) -> Result<u32, PlanError> {
        let g = self.graph;
        let scc = g.scc_ids();
        let (lo, hi) = (scc[from as usize], scc[to as usize]);
        self.fwd.start(from);
        self.bwd.start(to);
        loop {
            if self.fwd.frontier_len() == 0 || self.bwd.frontier_len() == 0 {
                return Err(Unreachable::NotReachable.into());
            }
            if self.fwd.depth + self.bwd.depth >= limit {
                return Err(PlanError::StepLimit {
                    limit,
                    needed: None,
                });
            }
            let met = if self.fwd.frontier_len() <= self.bwd.frontier_len() {
                let keep = |v: usize| scc[v] <= hi;
                self.fwd
                    .expand(&self.bwd, g.fwd_offsets(), g.fwd_targets(), keep)
            } else {
                let keep = |v: usize| scc[v] >= lo;
                self.bwd
                    .expand(&self.fwd, g.rev_offsets(), g.rev_targets(), keep)
            };
            if let Some(v) = met {
                return Ok(v);
            }
        }
    }

    /// Joins the forward parents (meet back to `from`) and the backward parents (meet on
    /// to `to`).
    fn reconstruct(&self, from: u32, to: u32, meet: u32) -> Plan {
        let steps = (self.fwd.depth + self.bwd.depth) as usize;
        let mut path = Vec::with_capacity(steps + 1);
        let mut v = meet;
        path.push(v);
        while v != from {
            v = self.fwd.parent[v as usize];
            path.push(v);
        }
        path.reverse();
        let mut v = meet;
        while v != to {
            v = self.bwd.parent[v as usize];
            path.push(v);
        }
        debug_assert_eq!(path.len(), steps + 1);
        Plan { path }
    }

    /// The configuration resting on `base_face` whose pose is nearest to `(x, y, θ)`:
    /// the one minimising `d² = (x - x_c)² + (y - y_c)² + (scale · wrap(θ - θ_c))²`,
    /// `wrap` taking angles to (-π, π]. `scale` is a length (callers pass half the
    /// object's size) so that an angle error weighs as the arc it moves the object's
    /// far points through. Ties go to the smallest id; `None` if no configuration rests
    /// on that face or an input is not finite.
    ///
    /// A linear scan over the configurations, memory-bound at one cache line per
    /// configuration (`docs/performance.md`, "Nearest configuration"): it runs once per
    /// query to snap a measured pose onto the graph, next to which an index (a k-d tree
    /// per base face) would not pay for its build and storage at this project's graph
    /// sizes.
    pub fn nearest(&self, base_face: u32, x: f64, y: f64, theta: f64, scale: f64) -> Option<u32> {
        if !(x.is_finite() && y.is_finite() && theta.is_finite() && scale.is_finite()) {
            return None;
        }
        let mut best: Option<(f64, u32)> = None;
        for (id, c) in self.graph.configs().iter().enumerate() {
            if c.base_face != base_face {
                continue;
            }
            let (dx, dy, da) = (
                x - c.x,
                y - c.y,
                scale * crate::pose::wrap_angle(theta - c.theta),
            );
            let d2 = dx * dx + dy * dy + da * da;
            // A NaN (only in a damaged file opened without checksums) would never lose a
            // comparison and so stick as the answer; skip it instead.
            if d2.is_nan() {
                continue;
            }
            if best.is_none_or(|(b, _)| d2 < b) {
                best = Some((d2, id as u32));
            }
        }
        best.map(|(_, id)| id)
    }
}

/// A shortest path by plain one-directional BFS over the forward lists: the reference
/// [`Searcher::plan`] is tested against. `None` if an id is unknown or there is no path;
/// `from == to` gives `[from]`.
pub fn plan_bfs_reference(graph: &Graph, from: u32, to: u32) -> Option<Vec<u32>> {
    let n = graph.len();
    if from as usize >= n || to as usize >= n {
        return None;
    }
    let mut parent = vec![u32::MAX; n];
    parent[from as usize] = from;
    let mut queue = VecDeque::from([from]);
    while let Some(u) = queue.pop_front() {
        if u == to {
            let mut path = vec![to];
            let mut v = to;
            while v != from {
                v = parent[v as usize];
                path.push(v);
            }
            path.reverse();
            return Some(path);
        }
        for &v in graph.successors(u) {
            if parent[v as usize] == u32::MAX {
                parent[v as usize] = u;
                queue.push_back(v);
            }
        }
    }
    None
}

/// Two configurations far apart with a plan both ways, and the steps between them: the
/// pair `planner demo` executes.
///
/// The rule: take the largest strongly connected component (ties: the smallest SCC id),
/// its member with the smallest id as the start, run a breadth-first search from it within
/// the component, and take as the goal the member farthest from it without going over
/// `max_steps` (ties: the smallest id). Inside one SCC a plan exists both ways, so the pair
/// is always plannable; the cap keeps the execution short.
pub fn far_pair(g: &Graph, max_steps: u32) -> Option<(u32, u32, u32)> {
    let n = g.num_configs() as u32;
    let mut size = std::collections::BTreeMap::<u32, usize>::new();
    for i in 0..n {
        *size.entry(g.scc(i)?).or_default() += 1;
    }
    let (&scc, _) = size.iter().max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))?;
    let start = (0..n).find(|&i| g.scc(i) == Some(scc))?;
    let mut dist = vec![u32::MAX; n as usize];
    dist[start as usize] = 0;
    let mut queue = std::collections::VecDeque::from([start]);
    let mut best = (0u32, start);
    while let Some(u) = queue.pop_front() {
        let d = dist[u as usize];
        if d > best.0 || (d == best.0 && u < best.1 && d > 0) {
            best = (d, u);
        }
        if d >= max_steps {
            continue;
        }
        for &v in g.successors(u) {
            if g.scc(v) == Some(scc) && dist[v as usize] == u32::MAX {
                dist[v as usize] = d + 1;
                queue.push_back(v);
            }
        }
    }
    (best.0 > 0).then_some((start, best.1, best.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph_file::test_support::*;
    use crate::graph_file::{
        JumpsSkipped, WriteOptions, DEFAULT_CLOSURE_BUDGET, DEFAULT_LABEL_BUDGET,
    };
    use schemas::ConfigRecord;

    /// A graph with distance labels and closure bitsets within `budget`.
    fn graph(configs: &[ConfigRecord], edges: &[(u32, u32)], budget: u64) -> Graph {
        graph_with(configs, edges, budget, DEFAULT_LABEL_BUDGET)
    }

    fn graph_with(
        configs: &[ConfigRecord],
        edges: &[(u32, u32)],
        closure_budget_bytes: u64,
        label_budget_bytes: u64,
    ) -> Graph {
        let bytes = graph_bytes(
            configs,
            edges,
            &WriteOptions {
                closure_budget_bytes,
                label_budget_bytes,
            },
        );
        let g = open_bytes(&bytes).expect("valid graph");
        assert_eq!(g.has_labels(), label_budget_bytes > 0);
        g
    }

    /// `check` on a searcher using the labels, then on one that searches.
    fn both_ways(g: &Graph, check: impl Fn(&mut Searcher)) {
        let mut s = Searcher::new(g);
        assert!(s.uses_labels());
        check(&mut s);
        s.set_use_labels(false);
        assert!(!s.uses_labels());
        check(&mut s);
    }

    /// What a plan `steps` long says when the limit is below it: labels know the length.
    fn too_long(s: &Searcher, limit: u32, steps: u32) -> PlanError {
        PlanError::StepLimit {
            limit,
            needed: s.uses_labels().then_some(steps),
        }
    }

    fn is_edge(g: &Graph, u: u32, v: u32) -> bool {
        g.successors(u).binary_search(&v).is_ok()
    }

    /// Every ordered pair against the reference BFS, with and without step limits.
    fn check_all_pairs(g: &Graph, s: &mut Searcher) {
        let n = g.len() as u32;
        let edges: Vec<(u32, u32)> = g.edges().collect();
        let weak = weak_matrix(n as usize, &edges);
        for from in 0..n {
            for to in 0..n {
                let reference = plan_bfs_reference(g, from, to);
                let got = s.plan(from, to, None);
                assert!(s.scratch_is_clear(), "{from} -> {to}");
                match (&reference, &got) {
                    (Some(r), Ok(p)) => {
                        assert_eq!(p.steps(), r.len() - 1, "{from} -> {to}");
                        assert_eq!((p.path[0], *p.path.last().expect("non-empty")), (from, to));
                        assert!(
                            p.path.windows(2).all(|w| is_edge(g, w[0], w[1])),
                            "{:?}",
                            p.path
                        );
                        // A plan read off the labels is shown before it is checked;
                        // one found by search, never.
                        let mut shown = None;
                        let again = s.plan_with(from, to, None, |p| shown = Some(p.to_vec()));
                        assert_eq!(again.as_ref(), Ok(p));
                        let by_labels = s.uses_labels() && from != to;
                        assert_eq!(shown.as_ref(), by_labels.then_some(&p.path));
                        let steps = p.steps() as u32;
                        assert_eq!(
                            s.plan(from, to, Some(steps)).map(|p| p.steps()),
                            Ok(p.steps())
                        );
                        if steps > 0 {
                            assert_eq!(
                                s.plan(from, to, Some(steps - 1)),
                                Err(too_long(s, steps - 1, steps)),
                                "{from} -> {to}"
                            );
                        }
                    }
                    (None, Err(PlanError::Unreachable(why))) => {
                        let (cf, ct) = (g.configs()[from as usize], g.configs()[to as usize]);
                        let expect = if cf.base_face != ct.base_face {
                            Unreachable::OtherBaseFace
                        } else if !weak[from as usize][to as usize] {
                            Unreachable::OtherComponent
                        } else {
                            Unreachable::NotReachable
                        };
                        assert_eq!(*why, expect, "{from} -> {to}");
                        // A limit does not turn "unreachable" into "too long".
                        assert_eq!(
                            s.plan(from, to, Some(1)),
                            Err(PlanError::Unreachable(expect))
                        );
                        assert_eq!(
                            s.check_reachable(from, to),
                            Err(PlanError::Unreachable(expect))
                        );
                    }
                    _ => panic!("{from} -> {to}: reference {reference:?}, searcher {got:?}"),
                }
            }
        }
    }

    #[test]
    fn plans_match_the_reference_on_random_graphs() {
        for seed in 0..12u64 {
            let n = 20 + 15 * (seed as usize % 5);
            let (configs, edges) = random_graph(
                seed,
                n,
                1 + (seed as u32 % 3),
                1 + seed as usize % 6,
                0.15,
                0.03,
            );
            let g = graph(&configs, &edges, DEFAULT_CLOSURE_BUDGET);
            both_ways(&g, |s| check_all_pairs(&g, s));
            let g = graph_with(&configs, &edges, DEFAULT_CLOSURE_BUDGET, 0);
            check_all_pairs(&g, &mut Searcher::new(&g));
        }
    }

    #[test]
    fn fallback_without_closure_gives_the_same_answers() {
        for seed in 20..26u64 {
            let (configs, edges) = random_graph(seed, 60, 2, 5, 0.12, 0.04);
            for (budget, labels) in [(0, 0), (200, 0), (0, DEFAULT_LABEL_BUDGET)] {
                let g = graph_with(&configs, &edges, budget, labels);
                let without = (0..g.num_wccs() as u32)
                    .filter(|&w| !g.has_closure(w))
                    .count();
                assert!(without > 0 && (budget == 0) == (without == g.num_wccs()));
                let mut s = Searcher::new(&g);
                let n = g.len() as u32;
                for from in 0..n {
                    for to in 0..n {
                        let reference = plan_bfs_reference(&g, from, to);
                        match (reference, s.plan(from, to, None)) {
                            (Some(r), Ok(p)) => {
                                assert_eq!(p.steps(), r.len() - 1);
                                assert!(p.path.windows(2).all(|w| is_edge(&g, w[0], w[1])));
                            }
                            (None, Err(PlanError::Unreachable(_))) => {}
                            (r, p) => panic!("{from} -> {to}: reference {r:?}, searcher {p:?}"),
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn sparse_long_paths_and_dense_graphs() {
        // Long chains with shortcuts: many levels, several meetings per level.
        let mut rng_configs = random_graph(5, 200, 1, 1, 0.0, 0.0).0;
        rng_configs.iter_mut().for_each(|c| c.base_face = 0);
        let mut edges: Vec<(u32, u32)> = (0..199).map(|i| (i, i + 1)).collect();
        edges.extend((0..190).step_by(7).map(|i| (i, i + 5)));
        edges.extend((10..200).step_by(13).map(|i| (i, i - 10)));
        edges.sort_unstable();
        edges.dedup();
        let g = graph(&rng_configs, &edges, DEFAULT_CLOSURE_BUDGET);
        both_ways(&g, |s| check_all_pairs(&g, s));

        let (configs, edges) = random_graph(77, 50, 1, 1, 0.5, 0.0);
        let g = graph(&configs, &edges, DEFAULT_CLOSURE_BUDGET);
        both_ways(&g, |s| check_all_pairs(&g, s));
    }

    /// Label jumps (the links followed twice) change how a plan is read, not which: every
    /// pair gets the same plan with them as without, on short and on long plans.
    #[test]
    fn label_jumps_give_the_same_plans() {
        let mut chain = random_graph(5, 200, 1, 1, 0.0, 0.0).0;
        chain.iter_mut().for_each(|c| c.base_face = 0);
        let mut chain_edges: Vec<(u32, u32)> = (0..199).map(|i| (i, i + 1)).collect();
        chain_edges.extend((10..200).step_by(13).map(|i| (i, i - 10)));
        chain_edges.sort_unstable();
        let mut cases = vec![(chain, chain_edges)];
        cases.extend((40..44u64).map(|seed| random_graph(seed, 70, 2, 4, 0.1, 0.03)));
        for (configs, edges) in cases {
            let plain = graph(&configs, &edges, DEFAULT_CLOSURE_BUDGET);
            let mut jumped = graph(&configs, &edges, DEFAULT_CLOSURE_BUDGET);
            assert!(matches!(
                jumped.add_label_jumps(Some(64)),
                Err(JumpsSkipped::OverMemory { available: 64, .. })
            ));
            assert_eq!(jumped.label_jumps_bytes(), 0, "refused: nothing taken");
            let bytes = jumped.add_label_jumps(None).expect("jumps");
            assert!(bytes > 0 && bytes.is_multiple_of(4));
            assert_eq!(
                jumped.add_label_jumps(Some(0)).ok(),
                Some(bytes),
                "asked again"
            );
            assert_eq!(jumped.label_jumps_bytes(), bytes);
            let (mut a, mut b) = (Searcher::new(&plain), Searcher::new(&jumped));
            let n = plain.len() as u32;
            let mut longest = 0;
            for from in 0..n {
                for to in 0..n {
                    let (pa, pb) = (a.plan(from, to, None), b.plan(from, to, None));
                    assert_eq!(pa, pb, "{from} -> {to}");
                    longest = longest.max(pa.map_or(0, |p| p.steps()));
                }
            }
            assert!(longest >= 3, "plans long enough to jump");
        }
        let g = graph_with(&[], &[], DEFAULT_CLOSURE_BUDGET, 0);
        let mut g = g;
        assert!(matches!(
            g.add_label_jumps(None),
            Err(JumpsSkipped::NoLabels)
        ));
    }

    #[test]
    fn the_shortest_meeting_wins_over_the_first_one() {
        // 0 -> 1 -> 2 -> 3 -> 9 (4 steps) and 0 -> 4 -> 5 -> 9 (3 steps); ids make the
        // long branch discovered first. Plus a bypass whose meeting vertex is found late
        // in the level.
        let (mut configs, _) = random_graph(1, 12, 1, 1, 0.0, 0.0);
        configs.iter_mut().for_each(|c| c.base_face = 0);
        let mut edges = vec![
            (0, 1),
            (1, 2),
            (2, 3),
            (3, 9),
            (0, 4),
            (4, 5),
            (5, 9),
            (0, 6),
            (6, 7),
            (7, 8),
            (8, 10),
            (10, 9),
        ];
        edges.sort_unstable();
        let g = graph(&configs, &edges, DEFAULT_CLOSURE_BUDGET);
        both_ways(&g, |s| {
            let p = s.plan(0, 9, None).expect("reachable");
            assert_eq!(p.path, vec![0, 4, 5, 9]);
            assert_eq!(p.steps(), 3);
            check_all_pairs(&g, s);
        });
    }

    #[test]
    fn trivial_and_invalid_queries() {
        let (configs, edges) = random_graph(3, 30, 2, 3, 0.2, 0.05);
        let g = graph(&configs, &edges, DEFAULT_CLOSURE_BUDGET);
        both_ways(&g, |s| trivial_and_invalid(&g, &edges, s));
    }

    fn trivial_and_invalid(g: &Graph, edges: &[(u32, u32)], s: &mut Searcher) {
        for v in 0..30 {
            let p = s.plan(v, v, Some(0)).expect("0 steps");
            assert_eq!((p.path.clone(), p.steps()), (vec![v], 0));
        }
        assert_eq!(
            s.plan(30, 0, None),
            Err(PlanError::UnknownConfig { id: 30, len: 30 })
        );
        assert_eq!(
            s.plan(0, u32::MAX, None),
            Err(PlanError::UnknownConfig {
                id: u32::MAX,
                len: 30
            })
        );
        assert_eq!(plan_bfs_reference(g, 0, 30), None);
        let msg = PlanError::UnknownConfig { id: 30, len: 30 }.to_string();
        assert!(msg.contains("30"), "{msg}");
        assert!(PlanError::from(Unreachable::OtherBaseFace)
            .to_string()
            .contains("base face"));
        assert!(PlanError::StepLimit {
            limit: 4,
            needed: None
        }
        .to_string()
        .contains('4'));
        assert!(PlanError::StepLimit {
            limit: 4,
            needed: Some(6)
        }
        .to_string()
        .contains('6'));
        // Reachable pairs with a zero limit.
        if let Some(&(u, v)) = edges.first() {
            assert_eq!(s.plan(u, v, Some(0)), Err(too_long(s, 0, 1)));
            assert_eq!(s.plan(u, v, Some(1)).map(|p| p.path), Ok(vec![u, v]));
        }
    }

    #[test]
    fn every_search_leaves_its_scratch_clear() {
        // Queries in every order on one searcher, with and without limits: each must
        // leave no vertex marked, whatever way it ended, or a later one would meet on a
        // stale mark.
        let (configs, edges) = random_graph(11, 45, 2, 4, 0.15, 0.04);
        let g = graph(&configs, &edges, DEFAULT_CLOSURE_BUDGET);
        let mut s = Searcher::new(&g);
        s.set_use_labels(false);
        for round in 0..3u32 {
            for from in 0..45 {
                for to in (0..45).rev() {
                    let want = plan_bfs_reference(&g, from, to).map(|p| p.len() - 1);
                    let got = s.plan(from, to, None).ok().map(|p| p.steps());
                    assert_eq!(got, want, "round {round}: {from} -> {to}");
                    assert!(s.scratch_is_clear(), "{from} -> {to}");
                    let _ = s.plan(from, to, Some(round));
                    assert!(s.scratch_is_clear(), "{from} -> {to} within {round}");
                }
            }
        }
        // A long chain: short queries reach a few vertices of many words (cleared word by
        // word), long ones most of them (cleared whole).
        let (mut configs, _) = random_graph(4, 1000, 1, 1, 0.0, 0.0);
        configs.iter_mut().for_each(|c| c.base_face = 0);
        let mut edges: Vec<(u32, u32)> = (0..999).flat_map(|i| [(i, i + 1), (i + 1, i)]).collect();
        edges.sort_unstable();
        // (Distances beyond what a label entry holds: no labels.)
        let g = graph_with(&configs, &edges, DEFAULT_CLOSURE_BUDGET, 0);
        let mut s = Searcher::new(&g);
        for (from, to) in [
            (500, 503),
            (0, 999),
            (70, 64),
            (999, 0),
            (130, 131),
            (3, 900),
        ] {
            let p = s.plan(from, to, None).expect("a chain both ways");
            assert_eq!(p.steps(), from.abs_diff(to) as usize);
            assert!(s.scratch_is_clear(), "{from} -> {to}");
            assert_eq!(
                s.plan(from, to, Some(1)).map(|p| p.steps()),
                if from.abs_diff(to) <= 1 {
                    Ok(1)
                } else {
                    Err(too_long(&s, 1, 0))
                }
            );
            assert!(s.scratch_is_clear(), "{from} -> {to} within 1");
        }
    }

    #[test]
    fn nearest_matches_a_brute_force_scan() {
        let (configs, edges) = random_graph(9, 80, 3, 2, 0.05, 0.01);
        let g = graph(&configs, &edges, DEFAULT_CLOSURE_BUDGET);
        let s = Searcher::new(&g);
        let mut rng = rand::rngs::mock::StepRng::new(17, 0x9e37_79b9_7f4a_7c15);
        use rand::Rng;
        for _ in 0..300 {
            let face = rng.gen_range(0..4u32);
            let (x, y) = (rng.gen_range(-40.0..40.0), rng.gen_range(-40.0..40.0));
            let theta = rng.gen_range(-10.0..10.0);
            let scale = rng.gen_range(0.0..20.0);
            let brute = configs
                .iter()
                .enumerate()
                .filter(|(_, c)| c.base_face == face)
                .map(|(i, c)| {
                    let mut da = (theta - c.theta) % std::f64::consts::TAU;
                    if da > std::f64::consts::PI {
                        da -= std::f64::consts::TAU;
                    } else if da <= -std::f64::consts::PI {
                        da += std::f64::consts::TAU;
                    }
                    (
                        (x - c.x).powi(2) + (y - c.y).powi(2) + (scale * da).powi(2),
                        i as u32,
                    )
                })
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
                .map(|(_, i)| i);
            assert_eq!(s.nearest(face, x, y, theta, scale), brute, "face {face}");
        }
        assert_eq!(s.nearest(0, f64::NAN, 0.0, 0.0, 1.0), None);
        // Exactly on a configuration, with the angle a full turn away.
        let c = configs[5];
        let tau = std::f64::consts::TAU;
        assert_eq!(
            s.nearest(c.base_face, c.x, c.y, c.theta + 3.0 * tau, 10.0),
            Some(5)
        );
    }

    #[test]
    fn nearest_weighs_angles_across_the_wrap() {
        let (mut configs, _) = random_graph(2, 2, 1, 1, 0.0, 0.0);
        let pi = std::f64::consts::PI;
        configs[0] = ConfigRecord {
            base_face: 0,
            x: 0.0,
            y: 0.0,
            theta: pi - 0.01,
            ..configs[0]
        };
        configs[1] = ConfigRecord {
            base_face: 0,
            x: 0.5,
            y: 0.0,
            theta: 0.0,
            ..configs[1]
        };
        let g = graph(&configs, &[], DEFAULT_CLOSURE_BUDGET);
        let s = Searcher::new(&g);
        // θ = -π + 0.01 is 0.02 rad from config 0 across the wrap, π from config 1.
        assert_eq!(s.nearest(0, 0.25, 0.0, -pi + 0.01, 1.0), Some(0));
        // With no weight on angles, position alone decides (a tie goes to the lower id).
        assert_eq!(s.nearest(0, 0.25, 0.0, -pi + 0.01, 0.0), Some(0));
        assert_eq!(s.nearest(0, 0.3, 0.0, -pi + 0.01, 0.0), Some(1));
        assert_eq!(s.nearest(1, 0.0, 0.0, 0.0, 1.0), None);
    }
}
