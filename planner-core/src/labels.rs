//! Exact distance labels, so that a shortest plan costs microseconds instead of a search.
//!
//! A 2-hop cover (Cohen, Halperin, Kaplan and Zwick, 2003) built by *pruned landmark
//! labelling* (Akiba, Iwata and Yoshida, SIGMOD 2013), in its directed form. Every
//! configuration `v` has an **out-label**, hubs `h` with `dist(v, h)`, and an **in-label**,
//! hubs with `dist(h, v)`. The labels cover every pair: when a plan from `s` to `t`
//! exists, some hub on a shortest one is in both `out(s)` and `in(t)`, so
//!
//! ```text
//! dist(s, t) = min over hubs h in out(s) ∩ in(t) of dist(s, h) + dist(h, t)
//! ```
//!
//! — a merge of two sorted lists of about a hundred entries each on the default graph.
//! No common hub means no plan.
//!
//! Hubs are taken in order of importance, rank 0 first. Each hub runs a breadth-first
//! search forwards (filling in-labels) and one backwards (filling out-labels), and stops
//! at every vertex for which the labels of earlier hubs already give the depth at which
//! the search reached it: that vertex, and everything behind it, is covered. Importance
//! is estimated by sampling: a vertex that lies under many others in sampled BFS trees
//! lies on many shortest paths, and labels it early prune the most.
//!
//! **Parents.** Each entry also links to an entry of a neighbour one step nearer to its
//! hub: for an out-label entry `(h, d)` of `v`, a successor of `v` with `(h, d - 1)` in
//! its out-label; for an in-label entry, a predecessor with it in its in-label (the first
//! such neighbour in adjacency order; the vertex the hub's search came from is one, since
//! the search expanded it). The link is that entry's index: a plan is read off by
//! following links from `s` forwards to the hub and from `t` backwards to it, one load a
//! step. The vertex an entry belongs to is not stored: lists are laid out in vertex
//! order, so it is the list whose range holds the index, found through a table of the
//! list at every 64th entry (`OwnerTable`, built when the labels are opened) and a search
//! among the one or two lists that block spans — off the chain of loads the walk waits
//! for. A server adds **jumps** ([`fill_jumps`]: each link followed twice, in memory),
//! and the walk then waits on one load every two steps, reading the entry in between
//! beside it.
//!
//! **Encoding.** An entry is one `u32`, `rank << 8 | dist`: ranks below 2^24, distances
//! at most [`MAX_DIST`]. Each list is sorted by rank, which is also the order in which
//! the build appends to it. A vertex's lists are `entries[offsets[v]..offsets[v + 1]]`
//! (out) and `entries[offsets[n + v]..offsets[n + v + 1]]` (in). `parents` runs parallel
//! to `entries`, one `u32` link each: the index (in `entries`) of the parent's entry for
//! the same hub; a hub's own entry (distance 0) links to itself. The graph file
//! stores these three arrays as they are (`docs/graph-format.md`).
//!
//! **Parallel build.** Hubs are processed in batches (1, 2, 4, … up to 64) whose
//! searches run in parallel and prune with the labels of earlier batches only. A search
//! that could have been pruned by a hub of its own batch adds entries that are redundant
//! but true distances, so the cover and every answer stay exact; the labels come out a
//! little larger than a sequential build's, in much less time (`docs/performance.md`,
//! "Building the default graph"). Batches
//! and their merge order are fixed by rank, so the result does not depend on the number
//! of threads: the same graph always gives the same bytes.

use crate::label_estimate;
use crate::prefetch::prefetch;
use crate::progress::Progress;
use rayon::prelude::*;
use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, PoisonError};

/// Most configurations a labelled graph can have: ranks are stored in 24 bits.
pub const MAX_CONFIGS: usize = 1 << 24;

/// Longest distance an entry can hold (8 bits, 255 is the build's "unvisited").
pub const MAX_DIST: u32 = 254;

/// Bytes per label entry in the file: the packed entry (4) and its parent link (4).
pub const BYTES_PER_ENTRY: u64 = 8;

/// Entries per block of the [`OwnerTable`].
const OWNER_BLOCK: usize = 64;

/// Configurations sampled for the first, rough estimate of the labels' size.
const ESTIMATE_FIRST_SAMPLES: usize = 16;

/// Configurations sampled for the estimate that may refuse the labels: on the 5x5, 8x8
/// and 12x12 graphs, from 16% under to 1% over the labels built, over four seeds
/// (docs/performance.md, "Building the default graph").
const ESTIMATE_SAMPLES: usize = 128;

/// How far the estimate may pass the budget before the labels are refused unbuilt: the
/// estimate reads low (the build's batches add entries), so a refusal needs the sample
/// to read high by more than this, which none of the samples tried here did.
const ESTIMATE_MARGIN: f64 = 1.1;

/// Largest batch of hubs searched in parallel.
const MAX_BATCH: usize = 64;

/// Most sampled BFS trees for the hub order.
const ORDER_SAMPLES: usize = 1024;

/// Sampled trees are grown in chunks of this many, in parallel.
const ORDER_CHUNK: usize = 64;

/// Sampling stops once the trees have visited this many times the number of vertices:
/// past this, more samples barely shrink the labels, and fewer make them grow
/// (`docs/performance.md`, "Building the default graph").
const ORDER_VISITS_PER_VERTEX: u64 = 64;

const UNSEEN: u8 = u8::MAX;
// The searches' coverage test relies on an unseen hub's distance exceeding every depth.
const _: () = assert!(MAX_DIST < UNSEEN as u32);

/// Why a graph file was written without distance labels. Plans are then found by
/// bidirectional search, which gives the same lengths, only slower.
#[derive(thiserror::Error, Debug, Clone, PartialEq, Eq)]
pub enum LabelsSkipped {
    /// The writer was asked not to build them.
    #[error("distance labels were not asked for")]
    Disabled,
    /// Too many configurations for 24-bit hub ranks.
    #[error("{n} configurations: distance labels hold at most {MAX_CONFIGS}")]
    TooManyConfigurations {
        /// Number of configurations.
        n: u64,
    },
    /// The labels grew past the byte budget before every hub was done.
    #[error(
        "distance labels passed their budget of {budget_bytes} bytes after {hubs} of {n} hubs"
    )]
    OverBudget {
        /// The budget.
        budget_bytes: u64,
        /// Hubs processed when the budget was passed.
        hubs: u64,
        /// Number of configurations (and of hubs).
        n: u64,
    },
    /// The labels' estimate, before any was built, passed the byte budget.
    #[error(
        "distance labels would take about {} (estimated from {sampled} sampled \
         configurations), more than their budget of {}; none were built",
        mib(*estimated_bytes),
        mib(*budget_bytes)
    )]
    OverEstimate {
        /// The estimate, in bytes.
        estimated_bytes: u64,
        /// The budget.
        budget_bytes: u64,
        /// Configurations the estimate sampled.
        sampled: u64,
    },
    /// A shortest plan longer than an entry can store.
    #[error("a shortest plan is longer than {MAX_DIST} steps, more than a label entry holds")]
    TooFar,
}

/// `bytes` in MiB, as the `--label-budget-mib` flag counts them.
fn mib(bytes: u64) -> String {
    format!("{:.0} MiB", bytes as f64 / (1u64 << 20) as f64)
}

impl LabelsSkipped {
    /// The budget, in MiB, that the labels would likely fit in, for a refusal by
    /// estimate: the estimate with a quarter added (it has read up to a sixth low), rounded
    /// up to 64 MiB.
    pub fn budget_to_keep_mib(&self) -> Option<u64> {
        match *self {
            LabelsSkipped::OverEstimate {
                estimated_bytes, ..
            } => {
                let mib = estimated_bytes as f64 * 1.25 / (1u64 << 20) as f64;
                Some((mib / 64.0).ceil() as u64 * 64)
            }
            _ => None,
        }
    }
}

/// One direction of a CSR adjacency.
#[derive(Clone, Copy)]
pub(crate) struct Adjacency<'a> {
    pub(crate) off: &'a [u64],
    pub(crate) tgt: &'a [u32],
}

impl<'a> Adjacency<'a> {
    pub(crate) fn list(&self, u: usize) -> &'a [u32] {
        &self.tgt[self.off[u] as usize..self.off[u + 1] as usize]
    }

    pub(crate) fn len(&self) -> usize {
        self.off.len().saturating_sub(1)
    }
}

/// Labels as built, ready to be written (the three arrays of the module docs).
#[derive(Debug, Default, PartialEq, Eq)]
pub(crate) struct Labels {
    pub(crate) offsets: Vec<u64>,
    pub(crate) entries: Vec<u32>,
    pub(crate) parents: Vec<u32>,
}

fn pack(rank: u32, dist: u8) -> u32 {
    rank << 8 | u32::from(dist)
}

fn rank_of(e: u32) -> u32 {
    e >> 8
}

fn dist_of(e: u32) -> u32 {
    e & 0xff
}

/// One vertex reached by a hub's search and not covered: `v << 8 | dist`.
type Hit = u32;

/// Builds the labels of the graph with forward adjacency `fwd` and its transpose `rev`.
/// `progress` is told of the entries each batch of hubs finds, against the total the
/// estimate expects (raised to the entries found should they pass it): the first hubs
/// find most entries, so a count of hubs would crawl and then race. Fails, having used at most
/// about `budget_bytes` for entries, if the labels would take more.
pub(crate) fn build(
    fwd: Adjacency,
    rev: Adjacency,
    budget_bytes: u64,
    progress: &dyn Progress,
) -> Result<Labels, LabelsSkipped> {
    let n = fwd.len();
    if n > MAX_CONFIGS {
        return Err(LabelsSkipped::TooManyConfigurations { n: n as u64 });
    }
    // Entry indices are stored in 32 bits.
    let max_entries = (budget_bytes / BYTES_PER_ENTRY).min(u64::from(u32::MAX));
    // Building the labels visits a vertex at least once an entry, so an order that costs
    // more visits than the budget has entries would cost more than the labels may.
    let order = hub_order(
        fwd,
        rev,
        max_entries.min(ORDER_VISITS_PER_VERTEX * n as u64),
    );
    let mut expected = refuse_by_estimate(fwd, rev, &order, budget_bytes)?.max(1);
    progress.set_total(expected);
    // Entries found so far, counted by the searches as they go: on a graph whose labels
    // cannot fit, the first hubs' searches are the big ones, and waiting for the end of a
    // batch to notice would spend most of the build on labels that will be dropped.
    let used = AtomicU64::new(0);
    // Search state, one per thread and kept across batches: it is O(n), and allocating it
    // per batch (or per rayon split) would cost more than the searches on big graphs.
    let scratch: Vec<Mutex<Scratch>> = (0..rayon::current_num_threads().max(1))
        .map(|_| Mutex::new(Scratch::new(n)))
        .collect();
    // Entries only: the links are found once the lists are laid out ([`link`]), so
    // that the lists, the build's largest part, take 4 bytes an entry and not 8.
    let mut out_labels: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut in_labels: Vec<Vec<u32>> = vec![Vec::new(); n];
    // The merge of a batch's hits into the lists runs on every thread, each on its own
    // range of vertices; more ranges than threads, so that a thread that finishes early
    // takes another.
    let merge_chunk = n.div_ceil(4 * scratch.len()).max(1);
    let mut total = 0u64;
    let (mut start, mut batch) = (0usize, 1usize);
    while start < n {
        let end = (start + batch).min(n);
        let hits: Vec<(Vec<Hit>, Vec<Hit>)> = (start..end)
            .into_par_iter()
            .map(|rank| {
                let slot = rayon::current_thread_index().unwrap_or(0) % scratch.len();
                // Each thread has its own slot, so the lock is never contended.
                let mut scratch = scratch[slot].lock().unwrap_or_else(PoisonError::into_inner);
                let root = order[rank] as usize;
                // Forward search: dist(root, u), recorded in in-labels; pruned by
                // out(root) against in(u). Backward: the mirror image.
                let budget = Budget {
                    used: &used,
                    max: max_entries,
                    hubs: start as u64,
                    bytes: budget_bytes,
                    n: n as u64,
                };
                let fwd_hits =
                    scratch.pruned_bfs(root, fwd, &out_labels[root], &in_labels, &budget)?;
                let bwd_hits =
                    scratch.pruned_bfs(root, rev, &in_labels[root], &out_labels, &budget)?;
                Ok((fwd_hits, bwd_hits))
            })
            .collect::<Result<_, LabelsSkipped>>()?;
        let found = hits
            .iter()
            .map(|(f, b)| (f.len() + b.len()) as u64)
            .sum::<u64>();
        total += found;
        used.store(total, Ordering::Relaxed);
        // Forward hits go to in-labels, backward ones to out-labels (see the searches).
        let fwd_hits: Vec<&[Hit]> = hits.iter().map(|(f, _)| f.as_slice()).collect();
        let bwd_hits: Vec<&[Hit]> = hits.iter().map(|(_, b)| b.as_slice()).collect();
        merge(&fwd_hits, start, &mut in_labels, merge_chunk);
        merge(&bwd_hits, start, &mut out_labels, merge_chunk);
        if total > max_entries {
            return Err(LabelsSkipped::OverBudget {
                budget_bytes,
                hubs: end as u64,
                n: n as u64,
            });
        }
        if total > expected {
            expected = total;
            progress.set_total(expected);
        }
        progress.advance(found);
        start = end;
        batch = (batch * 2).min(MAX_BATCH);
    }

    let (offsets, entries) = flatten([out_labels, in_labels], total as usize);
    // An out-label entry's parent is a successor (the backward search came from it), an
    // in-label entry's a predecessor.
    let parents = link(&offsets, &entries, [fwd, rev], LINK_CHUNK);
    Ok(Labels {
        offsets,
        entries,
        parents,
    })
}

/// Appends the hits of one direction of a batch of hubs (`hits[i]` those of rank
/// `first + i`) to the lists, in rank order.
///
/// In parallel over ranges of `chunk` vertices: a vertex's list is only ever touched by
/// the thread of its range, in rank order, so the result is the same as a merge hit by
/// hit.
fn merge(hits: &[&[Hit]], first: usize, lists: &mut [Vec<u32>], chunk: usize) {
    let vertex = |packed: u32| (packed >> 8) as usize;
    lists
        .par_chunks_mut(chunk)
        .enumerate()
        .for_each(|(c, lists)| {
            let range = c * chunk..c * chunk + lists.len();
            for (i, hits) in hits.iter().enumerate() {
                let rank = (first + i) as u32;
                for &packed in hits.iter() {
                    let v = vertex(packed);
                    if range.contains(&v) {
                        lists[v - range.start].push(pack(rank, packed as u8));
                    }
                }
            }
        });
}

/// Lays the per-vertex lists (out-lists, then in-lists) out as the offsets and entries
/// of [`Labels`]. The lists are consumed as they are copied and their memory given back
/// as it goes, so that the build's peak is the lists' size, not the lists' plus the
/// array's.
fn flatten(directions: [Vec<Vec<u32>>; 2], total: usize) -> (Vec<u64>, Vec<u32>) {
    let n = directions[0].len();
    let mut offsets = Vec::with_capacity(2 * n + 1);
    offsets.push(0u64);
    for list in directions.iter().flatten() {
        offsets.push(offsets[offsets.len() - 1] + list.len() as u64);
    }
    let mut entries = Vec::with_capacity(total);
    let mut since_trim = 0usize;
    for list in directions.into_iter().flatten() {
        entries.extend_from_slice(&list);
        since_trim += list.len();
        drop(list);
        if since_trim >= TRIM_EVERY {
            crate::budget::return_freed_memory();
            since_trim = 0;
        }
    }
    // The last lists' pages, which a long-lived process (a demo that goes on to serve)
    // would otherwise keep.
    crate::budget::return_freed_memory();
    (offsets, entries)
}

/// The links of laid-out labels: for every entry `(h, d)` of a vertex `v`, the index of
/// the entry `(h, d - 1)` of the first neighbour of `v` (along `adjacency[0]` for the
/// out-labels, `adjacency[1]` for the in-labels, in their order) that has one; a hub's
/// own entry (distance 0) links to itself.
///
/// Such a neighbour always exists: the search of `h` reached `v` from one, and expanded
/// it, so gave it that entry. Any of them lies on a shortest path, so the walk needs no
/// more; found here rather than recorded by the searches, the build keeps 4 bytes an
/// entry instead of 8 while its lists grow (`docs/decisions.md`, "Distance labels"). For
/// each vertex, its entries' ranks are marked with their places, and the neighbours'
/// lists are read in order, each entry one look at the marks, until every entry has its
/// link. In parallel over ranges of vertices, each with its own marks; the result does
/// not depend on the number of threads, nor on `chunk`, the entries a task takes.
fn link(offsets: &[u64], entries: &[u32], adjacency: [Adjacency; 2], chunk: u64) -> Vec<u32> {
    let n = adjacency[0].len();
    let mut parents = vec![0u32; entries.len()];
    // Ranges of lists of about `chunk` entries, each with its slice of `parents`.
    let mut chunks = Vec::new();
    let mut rest = parents.as_mut_slice();
    let (mut list, mut taken) = (0usize, 0u64);
    while list < 2 * n {
        let mut end = list + 1;
        while end < 2 * n && offsets[end] - offsets[list] < chunk {
            end += 1;
        }
        let len = (offsets[end] - taken) as usize;
        let (head, tail) = std::mem::take(&mut rest).split_at_mut(len);
        chunks.push((list..end, head));
        (rest, taken, list) = (tail, offsets[end], end);
    }
    let threads = rayon::current_num_threads().max(1);
    let marks: Vec<Mutex<Vec<u32>>> = (0..threads).map(|_| Mutex::new(vec![0; n])).collect();
    chunks.into_par_iter().for_each(|(lists, parents)| {
        let slot = rayon::current_thread_index().unwrap_or(0) % marks.len();
        // Each thread has its own slot, so the lock is never contended.
        let mut mark = marks[slot].lock().unwrap_or_else(PoisonError::into_inner);
        let base = offsets[lists.start];
        for list in lists {
            let (dir, v) = if list < n { (0, list) } else { (1, list - n) };
            let own = offsets[list] as usize..offsets[list + 1] as usize;
            let links = &mut parents[(offsets[list] - base) as usize..][..own.len()];
            let mut pending = 0usize;
            for (k, &e) in entries[own.clone()].iter().enumerate() {
                // Entry indices fit in 32 bits (the build refuses more entries).
                links[k] = (own.start + k) as u32;
                if dist_of(e) > 0 {
                    mark[rank_of(e) as usize] = k as u32 + 1;
                    pending += 1;
                }
            }
            let half = if dir == 0 { 0 } else { n };
            for &w in adjacency[dir].list(v) {
                if pending == 0 {
                    break;
                }
                let theirs =
                    offsets[half + w as usize] as usize..offsets[half + w as usize + 1] as usize;
                for (j, &e) in entries[theirs.clone()].iter().enumerate() {
                    let m = mark[rank_of(e) as usize] as usize;
                    // A mark names an entry of ours still without a link: a hit clears it.
                    if m != 0 && dist_of(entries[own.start + m - 1]) == dist_of(e) + 1 {
                        links[m - 1] = (theirs.start + j) as u32;
                        mark[rank_of(e) as usize] = 0;
                        pending -= 1;
                    }
                }
            }
            // Left marked only if the labels lack a parent (never, see above); the entry
            // then keeps its self-link, which the walk and the reader's checks refuse.
            for &e in &entries[own] {
                mark[rank_of(e) as usize] = 0;
            }
        }
    });
    parents
}

/// Entries a task of [`link`] takes at a time.
const LINK_CHUNK: u64 = 1 << 16;

/// Entries copied between two returns of freed memory while flattening: 12 bytes each
/// freed, so about 100 MB a time.
const TRIM_EVERY: usize = 1 << 23;

/// The entry budget as the parallel searches of one batch see it.
struct Budget<'a> {
    /// Entries of the finished batches plus those the running searches have reported.
    used: &'a AtomicU64,
    max: u64,
    /// For the error: hubs done before this batch, the budget, the hub count.
    hubs: u64,
    bytes: u64,
    n: u64,
}

impl Budget<'_> {
    /// Reports `k` more entries; `Err` once the total passes the budget.
    fn spend(&self, k: u64) -> Result<(), LabelsSkipped> {
        if self.used.fetch_add(k, Ordering::Relaxed) + k > self.max {
            return Err(LabelsSkipped::OverBudget {
                budget_bytes: self.bytes,
                hubs: self.hubs,
                n: self.n,
            });
        }
        Ok(())
    }
}

/// How many places ahead in a search's queue a vertex's label list is prefetched.
const LIST_PREFETCH_DISTANCE: usize = 8;

/// Entries a search finds between two reports to the shared budget.
const REPORT_EVERY: usize = 1 << 14;

/// Per-thread search state, reset after each search so it is reused without clearing.
struct Scratch {
    /// Distance from the root's own label to each hub rank, `UNSEEN` if none.
    root_dist: Vec<u8>,
    /// BFS depth of each vertex, `UNSEEN` if not reached.
    depth: Vec<u8>,
    queue: Vec<u32>,
}

impl Scratch {
    fn new(n: usize) -> Scratch {
        Scratch {
            root_dist: vec![UNSEEN; n],
            depth: vec![UNSEEN; n],
            queue: Vec::new(),
        }
    }

    /// The pruned BFS of one hub along `adj`. `own` is the root's label that pairs with
    /// the labels being filled (`others`): a vertex `u` at depth `d` is covered when some
    /// hub `h` has `own[h] + others[u][h] <= d`.
    fn pruned_bfs(
        &mut self,
        root: usize,
        adj: Adjacency,
        own: &[u32],
        others: &[Vec<u32>],
        budget: &Budget,
    ) -> Result<Vec<Hit>, LabelsSkipped> {
        for &e in own {
            self.root_dist[rank_of(e) as usize] = dist_of(e) as u8;
        }
        let mut hits = Vec::new();
        self.queue.clear();
        self.queue.push(root as u32);
        self.depth[root] = 0;
        let mut head = 0;
        let mut result = Ok(());
        while head < self.queue.len() {
            let u = self.queue[head] as usize;
            // The list of a vertex a few places on in the queue: its header was asked for
            // when the vertex was queued, so its address is at hand, and its first line
            // arrives while the vertices before it are checked. Its neighbours' offset is
            // asked for at the same time and the neighbours half as far ahead, once the
            // offset is in, for the vertex is expanded if it is not covered.
            if let Some(&w) = self.queue.get(head + LIST_PREFETCH_DISTANCE) {
                prefetch(&others[w as usize], 0);
                prefetch(adj.off, w as usize);
            }
            if let Some(&w) = self.queue.get(head + LIST_PREFETCH_DISTANCE / 2) {
                if let Some(&at) = adj.off.get(w as usize) {
                    prefetch(adj.tgt, at as usize);
                }
            }
            head += 1;
            let d = u32::from(self.depth[u]);
            // A hub the root's label lacks reads `UNSEEN`, so its sum passes every depth a
            // search reaches (`MAX_DIST < UNSEEN`): one test an entry, not two, and the
            // one left almost always goes the same way, so it is rarely mispredicted.
            let covered = others[u].iter().any(|&e| {
                let r = self.root_dist[rank_of(e) as usize];
                u32::from(r) + dist_of(e) <= d
            });
            if covered {
                continue;
            }
            hits.push((u as u32) << 8 | d);
            if hits.len().is_multiple_of(REPORT_EVERY) {
                if let Err(e) = budget.spend(REPORT_EVERY as u64) {
                    result = Err(e);
                    break;
                }
            }
            if d >= MAX_DIST {
                // Its neighbours would be further than an entry can say.
                if adj
                    .list(u)
                    .iter()
                    .any(|&v| self.depth[v as usize] == UNSEEN)
                {
                    result = Err(LabelsSkipped::TooFar);
                    break;
                }
                continue;
            }
            for &v in adj.list(u) {
                let vi = v as usize;
                if self.depth[vi] == UNSEEN {
                    self.depth[vi] = (d + 1) as u8;
                    self.queue.push(v);
                    prefetch(others, vi);
                }
            }
        }
        for &u in &self.queue {
            self.depth[u as usize] = UNSEEN;
        }
        for &e in own {
            self.root_dist[rank_of(e) as usize] = UNSEEN;
        }
        result.map(|()| hits)
    }
}

/// Refuses, before any hub's search, labels whose estimate ([`label_estimate`]) passes
/// `budget_bytes` by more than the estimate's uncertainty. A few configurations are
/// sampled first; only when those put the labels near the budget (from half to twice
/// it, well within their error) is the full sample taken. So a graph whose labels
/// plainly fit (the default) or plainly do not (a large grid on the default budget) pays
/// a fraction of a second. `Ok`: the entries the estimate expects.
fn refuse_by_estimate(
    fwd: Adjacency,
    rev: Adjacency,
    order: &[u32],
    budget_bytes: u64,
) -> Result<u64, LabelsSkipped> {
    let bytes = |e: label_estimate::Estimate| e.entries * BYTES_PER_ENTRY as f64;
    let budget = budget_bytes as f64;
    let first = label_estimate::estimate(fwd, rev, order, ESTIMATE_FIRST_SAMPLES);
    let estimate = if bytes(first) <= budget / 2.0 {
        return Ok(first.entries as u64);
    } else if bytes(first) > budget * 2.0 {
        first
    } else {
        let full = label_estimate::estimate(fwd, rev, order, ESTIMATE_SAMPLES);
        if bytes(full) <= budget * ESTIMATE_MARGIN {
            return Ok(full.entries as u64);
        }
        full
    };
    Err(LabelsSkipped::OverEstimate {
        estimated_bytes: bytes(estimate) as u64,
        budget_bytes,
        sampled: estimate.sampled as u64,
    })
}

/// The hub order [`build`] uses when its budget does not limit the order's sampling.
#[cfg(test)]
pub(crate) fn hub_order_for_tests(fwd: Adjacency, rev: Adjacency) -> Vec<u32> {
    hub_order(fwd, rev, ORDER_VISITS_PER_VERTEX * fwd.len() as u64)
}

/// Vertices by decreasing importance: the total size of the subtrees under them in
/// sampled BFS trees, taken alternately forwards and backwards and summed each way, the
/// smaller of the two sums first; ties by degree, then id. A hub covers a pair only when
/// it lies on a shortest plan between them, so one that many plans from the sampled
/// starts pass but few to the sampled goals (or the other way round) covers fewer pairs
/// than its total suggests: ranking by the smaller sum gives smaller labels, sooner
/// (docs/decisions.md, "Distance labels"; the figures in docs/performance.md).
/// Deterministic: the sample roots come from a fixed-seed generator.
fn hub_order(fwd: Adjacency, rev: Adjacency, max_visits: u64) -> Vec<u32> {
    let n = fwd.len();
    let mut order: Vec<u32> = (0..n as u32).collect();
    if n == 0 {
        return order;
    }
    let samples = ORDER_SAMPLES.min(2 * n);
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let roots: Vec<usize> = (0..samples)
        .map(|_| {
            // xorshift64*: any fixed, well-spread sequence will do.
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 32) as usize % n
        })
        .collect();
    // Samples in chunks, until the trees have made `max_visits` visits (at most
    // `ORDER_VISITS_PER_VERTEX` times the vertex count: enough for a stable order), which
    // bounds the work on big graphs, where a single tree can span most of the graph.
    // `score[v]` sums the forward trees, `score[n + v]` the backward ones.
    let mut score = vec![0u64; 2 * n];
    let mut visits = 0u64;
    for (c, chunk) in roots.chunks(ORDER_CHUNK).enumerate() {
        let (part, seen) = chunk
            .par_iter()
            .enumerate()
            .with_min_len(ORDER_CHUNK / 4)
            .fold(
                || {
                    (
                        vec![0u64; 2 * n],
                        vec![u32::MAX; n],
                        vec![0u64; n],
                        Vec::new(),
                        0u64,
                    )
                },
                |(mut score, mut parent, mut below, mut queue, seen), (i, &root)| {
                    let (adj, at) = if (c * ORDER_CHUNK + i).is_multiple_of(2) {
                        (fwd, 0)
                    } else {
                        (rev, n)
                    };
                    queue.clear();
                    queue.push(root as u32);
                    parent[root] = root as u32;
                    let mut head = 0;
                    while head < queue.len() {
                        let u = queue[head] as usize;
                        head += 1;
                        for &v in adj.list(u) {
                            if parent[v as usize] == u32::MAX {
                                parent[v as usize] = u as u32;
                                queue.push(v);
                            }
                        }
                    }
                    for &u in &queue {
                        below[u as usize] = 1;
                    }
                    for &u in queue.iter().rev() {
                        let (ui, p) = (u as usize, parent[u as usize] as usize);
                        score[at + ui] += below[ui];
                        if p != ui {
                            below[p] += below[ui];
                        }
                    }
                    for &u in &queue {
                        parent[u as usize] = u32::MAX;
                    }
                    let seen = seen + queue.len() as u64;
                    (score, parent, below, queue, seen)
                },
            )
            .map(|(score, _, _, _, seen)| (score, seen))
            .reduce(
                || (vec![0u64; 2 * n], 0),
                |(mut a, sa), (b, sb)| {
                    for (x, y) in a.iter_mut().zip(b) {
                        *x += y;
                    }
                    (a, sa + sb)
                },
            );
        for (x, y) in score.iter_mut().zip(part) {
            *x += y;
        }
        visits += seen;
        if visits >= max_visits {
            break;
        }
    }
    let degree = |v: usize| (fwd.list(v).len() + 1) as u64 * (rev.list(v).len() + 1) as u64;
    order.sort_by_key(|&v| {
        let v = v as usize;
        let both = score[v].min(score[n + v]);
        (std::cmp::Reverse(both), std::cmp::Reverse(degree(v)), v)
    });
    order
}

/// Scratch for [`LabelView::meet_marked`]: a byte per hub rank (one per vertex), all zero
/// between calls.
#[derive(Clone, Debug, Default)]
pub(crate) struct HubMarks {
    dist: Vec<u8>,
}

impl HubMarks {
    /// Marks for labels of `n` vertices.
    pub(crate) fn new(n: usize) -> HubMarks {
        HubMarks { dist: vec![0; n] }
    }
}

/// Where a shortest plan meets its hub: `dist(s, hub) = to_hub`, `dist(hub, t) = from_hub`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Meeting {
    pub(crate) hub_rank: u32,
    pub(crate) to_hub: u32,
    pub(crate) from_hub: u32,
    /// Index of the hub's entry in `s`'s out-label and in `t`'s in-label.
    out_entry: usize,
    in_entry: usize,
}

impl Meeting {
    /// The plan's number of steps.
    pub(crate) fn steps(&self) -> u32 {
        self.to_hub + self.from_hub
    }
}

/// Where the two label lists of a query are ([`LabelView::lists`]).
#[derive(Clone, Debug)]
pub(crate) struct Lists {
    out: Range<usize>,
    into: Range<usize>,
}

/// Labels viewed in place (from a graph file or from [`Labels`]).
///
/// Every method is safe on any bytes: lists are bounds-checked slices and walks stop
/// after at most [`MAX_DIST`] steps, so a damaged file gives wrong answers at worst, and
/// [`crate::search`] checks every plan against the edges before handing it out.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LabelView<'a> {
    n: usize,
    offsets: &'a [u64],
    entries: &'a [u32],
    parents: &'a [u32],
    owners: &'a OwnerTable,
    /// [`fill_jumps`] of `parents`, or empty: the walk then takes one link at a time.
    jumps: &'a [u32],
}

/// The list holding every 64th label entry: with the offsets, which list (so which
/// vertex) an entry index belongs to, in a few loads. Built from the offsets in one pass.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(crate) struct OwnerTable {
    /// `lists[b]`: the list holding entry `b * OWNER_BLOCK`, then one past the last list.
    lists: Vec<u32>,
}

impl OwnerTable {
    /// The table of labels laid out by `offsets` (2n + 1 of them; empty for none) over
    /// `entries` entries. Any offsets give a table (a damaged file gives wrong owners,
    /// which the walk's checks catch).
    pub(crate) fn new(offsets: &[u64], entries: usize) -> OwnerTable {
        let num_lists = offsets.len().saturating_sub(1);
        let mut lists = Vec::with_capacity(entries / OWNER_BLOCK + 2);
        let mut list = 0usize;
        for k in (0..entries).step_by(OWNER_BLOCK) {
            while list + 1 < num_lists && offsets[list + 1] <= k as u64 {
                list += 1;
            }
            lists.push(list as u32);
        }
        lists.push(num_lists.saturating_sub(1) as u32);
        OwnerTable { lists }
    }

    /// The vertex whose list (of either direction) holds entry `k`, if any.
    fn vertex(&self, offsets: &[u64], n: usize, k: usize) -> Option<u32> {
        let b = k / OWNER_BLOCK;
        let (mut list, last) = (
            *self.lists.get(b)? as usize,
            *self.lists.get(b + 1)? as usize,
        );
        // Lists average more entries than a block, so this runs once or twice.
        while list < last && *offsets.get(list + 1)? <= k as u64 {
            list += 1;
        }
        let (start, end) = (*offsets.get(list)?, *offsets.get(list + 1)?);
        (start as usize <= k && k < end as usize)
            .then(|| (if list < n { list } else { list - n }) as u32)
    }
}

impl<'a> LabelView<'a> {
    /// A view of `n` vertices' labels; `None` for a file without labels (empty offsets).
    /// `owners` is [`OwnerTable::new`] of these offsets.
    pub(crate) fn new(
        n: usize,
        offsets: &'a [u64],
        entries: &'a [u32],
        parents: &'a [u32],
        owners: &'a OwnerTable,
    ) -> Option<LabelView<'a>> {
        (!offsets.is_empty()).then_some(LabelView {
            n,
            offsets,
            entries,
            parents,
            owners,
            jumps: &[],
        })
    }

    /// This view with `jumps`, [`fill_jumps`] of its parents (one `u32` an entry), which
    /// halve the chain of loads a plan's walk waits on.
    pub(crate) fn with_jumps(self, jumps: &'a [u32]) -> LabelView<'a> {
        LabelView { jumps, ..self }
    }

    /// Number of entries, both directions.
    pub(crate) fn num_entries(&self) -> usize {
        self.entries.len()
    }

    fn range(&self, list: usize) -> Range<usize> {
        match (self.offsets.get(list), self.offsets.get(list + 1)) {
            (Some(&a), Some(&b)) if a <= b && b as usize <= self.entries.len() => {
                a as usize..b as usize
            }
            _ => 0..0,
        }
    }

    fn out_list(&self, v: u32) -> Range<usize> {
        self.range(v as usize)
    }

    fn in_list(&self, v: u32) -> Range<usize> {
        self.range(self.n + v as usize)
    }

    /// The shortest distance from `s` to `t` and a hub on a shortest plan; `None` when
    /// no plan exists. (The search takes the two steps apart; tests ask this way, and
    /// every answer is the merge's and the marking's both.)
    #[cfg(test)]
    pub(crate) fn distance(&self, s: u32, t: u32) -> Option<Meeting> {
        let merged = self.meet(self.lists(s, t));
        // Room for every rank the entries hold (tests build views whose ranks exceed n).
        let ranks = self.entries.iter().map(|&e| rank_of(e) as usize + 1).max();
        let mut marks = HubMarks::new(ranks.unwrap_or(0).max(self.n));
        let marked = self.meet_marked(self.lists(s, t), &mut marks);
        assert!(marks.dist.iter().all(|&d| d == 0), "marks left behind");
        // Tests of damaged lists (which may give two meetings) call both themselves.
        assert_eq!(merged, marked, "{s} -> {t}");
        merged
    }

    /// Asks the processor to fetch where `s`'s out-label and `t`'s in-label start, and
    /// returns at once: the caller's next loads overlap with these.
    pub(crate) fn prefetch(&self, s: u32, t: u32) {
        prefetch(self.offsets, s as usize);
        prefetch(self.offsets, self.n + t as usize);
    }

    /// Where `s`'s out-label and `t`'s in-label are, with every cache line of both asked
    /// for: those loads are independent, so their misses overlap, where the merge alone
    /// would take them one after another as it reaches each line.
    pub(crate) fn lists(&self, s: u32, t: u32) -> Lists {
        let lists = Lists {
            out: self.out_list(s),
            into: self.in_list(t),
        };
        for k in lists
            .out
            .clone()
            .step_by(16)
            .chain(lists.into.clone().step_by(16))
        {
            prefetch(self.entries, k);
        }
        lists
    }

    /// The shortest distance through a hub common to both lists, and that hub; `None`
    /// when they share none. Of several hubs on shortest plans, the one of lowest rank.
    ///
    /// A merge of two rank-sorted lists, four entries of each at a time: the sixteen
    /// comparisons of two blocks are independent, where an entry-by-entry merge waits on
    /// each load and comparison before the next. The block whose last rank is smaller
    /// moves on (both, on a tie): every hub of that block that is in the other list at
    /// all is in the other's current block, since the other list's later blocks hold
    /// larger ranks and its earlier ones have been compared already. Hubs are therefore
    /// found in increasing rank, as in a plain merge, so the result is the same.
    pub(crate) fn meet(&self, lists: Lists) -> Option<Meeting> {
        const BLOCK: usize = 4;
        let (a0, b0) = (lists.out.start, lists.into.start);
        let (a, b) = (&self.entries[lists.out], &self.entries[lists.into]);
        let mut best: Option<Meeting> = None;
        let mut consider = |i: usize, j: usize| {
            let (x, y) = (a[i], b[j]);
            let steps = dist_of(x) + dist_of(y);
            if best.is_none_or(|m| steps < m.steps()) {
                best = Some(Meeting {
                    hub_rank: rank_of(x),
                    to_hub: dist_of(x),
                    from_hub: dist_of(y),
                    out_entry: a0 + i,
                    in_entry: b0 + j,
                });
            }
        };
        let (mut i, mut j) = (0, 0);
        while i + BLOCK <= a.len() && j + BLOCK <= b.len() {
            let ra: [u32; BLOCK] = std::array::from_fn(|k| rank_of(a[i + k]));
            let rb: [u32; BLOCK] = std::array::from_fn(|k| rank_of(b[j + k]));
            let hit = ra.iter().fold(false, |h, &x| {
                h | rb.iter().fold(false, |h, &y| h | (x == y))
            });
            if hit {
                for (ka, &x) in ra.iter().enumerate() {
                    if let Some(kb) = rb.iter().position(|&y| y == x) {
                        consider(i + ka, j + kb);
                    }
                }
            }
            let (last_a, last_b) = (ra[BLOCK - 1], rb[BLOCK - 1]);
            i += BLOCK * usize::from(last_a <= last_b);
            j += BLOCK * usize::from(last_b <= last_a);
        }
        while i < a.len() && j < b.len() {
            let (rx, ry) = (rank_of(a[i]), rank_of(b[j]));
            if rx == ry {
                consider(i, j);
            }
            i += usize::from(rx <= ry);
            j += usize::from(ry <= rx);
        }
        best
    }

    /// [`LabelView::meet`] by marking instead of merging: the hubs of the out-list are
    /// marked in `marks` with their distances, the in-list's hubs are looked up one by
    /// one, and the marks are cleared. The same meeting on valid lists (the in-list is
    /// looked at in increasing rank, so of tied hubs the lowest wins, as there), faster
    /// on long lists: its loads and stores are independent of each other, where each
    /// step of a merge waits on the comparison before it (docs/performance.md). On
    /// damaged lists (unsorted, ranks out of range) it answers something, maybe another
    /// meeting than the merge; every plan is checked against the edges.
    pub(crate) fn meet_marked(&self, lists: Lists, marks: &mut HubMarks) -> Option<Meeting> {
        let (a0, b0) = (lists.out.start, lists.into.start);
        let (a, b) = (&self.entries[lists.out], &self.entries[lists.into]);
        let marked = &mut marks.dist;
        for &x in a {
            if let Some(m) = marked.get_mut(rank_of(x) as usize) {
                // A distance of a valid entry is at most MAX_DIST (254): one more fits.
                *m = dist_of(x).min(MAX_DIST) as u8 + 1;
            }
        }
        let (mut best, mut at) = (u32::MAX, 0);
        for (j, &y) in b.iter().enumerate() {
            let m = marked.get(rank_of(y) as usize).copied().unwrap_or(0);
            let steps = if m == 0 {
                u32::MAX
            } else {
                u32::from(m - 1) + dist_of(y)
            };
            if steps < best {
                (best, at) = (steps, j);
            }
        }
        for &x in a {
            if let Some(m) = marked.get_mut(rank_of(x) as usize) {
                *m = 0;
            }
        }
        if best == u32::MAX {
            return None;
        }
        let hub = rank_of(b[at]);
        let i = a.binary_search_by_key(&hub, |&x| rank_of(x)).ok()?;
        Some(Meeting {
            hub_rank: hub,
            to_hub: dist_of(a[i]),
            from_hub: dist_of(b[at]),
            out_entry: a0 + i,
            in_entry: b0 + at,
        })
    }

    /// The link of entry `k`, which must be for hub `rank` at distance `dist`: the index
    /// of the parent's entry for that hub; `None` if the entry is not what it should be
    /// (damaged labels).
    fn link(&self, k: usize, rank: u32, dist: u32) -> Option<usize> {
        let e = *self.entries.get(k)?;
        let next = *self.parents.get(k)? as usize;
        (rank_of(e) == rank && dist_of(e) == dist).then_some(next)
    }

    /// Writes a shortest plan from `s` to `t` through `m` into `path` (start and goal
    /// included). `false` if the labels do not hold the chains they should (a damaged
    /// file); `path` is then unspecified.
    ///
    /// Two passes. First the links, from `s` forwards to the hub and from `t` backwards to
    /// it: each a load that waits on the one before, so the two chains are taken in
    /// lock-step to overlap their cache misses, and nothing else is read on the way. With
    /// jumps ([`LabelView::with_jumps`]) each chain goes two links at a time, the entry in
    /// between read beside the jump, off the chain. Then
    /// the vertex of every entry reached, through the [`OwnerTable`]: loads independent
    /// of each other, which the processor overlaps freely.
    pub(crate) fn path(&self, s: u32, t: u32, m: Meeting, path: &mut Vec<u32>) -> bool {
        self.walk_both(s, t, m, path).is_some()
    }

    fn walk_both(&self, s: u32, t: u32, m: Meeting, path: &mut Vec<u32>) -> Option<()> {
        let (hub_at, rank) = (m.to_hub as usize, m.hub_rank);
        let last = m.steps() as usize;
        path.clear();
        path.resize(last + 1, 0);
        let (mut ka, mut da) = (m.out_entry, m.to_hub);
        let (mut kb, mut db) = (m.in_entry, m.from_hub);
        // Entry indices fit in 32 bits (the build refuses more entries).
        path[0] = u32::try_from(ka).ok()?;
        path[last] = u32::try_from(kb).ok()?;
        // Only the links are read on the way: an entry's hub and distance would be a
        // second cache miss each step, on the chain's critical path, and they check
        // nothing the end does not (the walk's length is fixed by the distances, both
        // chains must end on the hub's own entries of one vertex, and the caller checks
        // every step against the edges).
        // Two links a load while both chains have two to go: the jump's load is the only
        // one the next waits on; the parent's beside it fills in the entry in between.
        if !self.jumps.is_empty() {
            while da > 1 || db > 1 {
                if da > 1 {
                    let between = *self.parents.get(ka)?;
                    ka = *self.jumps.get(ka)? as usize;
                    da -= 2;
                    path[hub_at - da as usize - 1] = between;
                    path[hub_at - da as usize] = u32::try_from(ka).ok()?;
                }
                if db > 1 {
                    let between = *self.parents.get(kb)?;
                    kb = *self.jumps.get(kb)? as usize;
                    db -= 2;
                    path[hub_at + db as usize + 1] = between;
                    path[hub_at + db as usize] = u32::try_from(kb).ok()?;
                }
            }
        }
        while da > 0 || db > 0 {
            if da > 0 {
                ka = *self.parents.get(ka)? as usize;
                da -= 1;
                path[hub_at - da as usize] = u32::try_from(ka).ok()?;
            }
            if db > 0 {
                kb = *self.parents.get(kb)? as usize;
                db -= 1;
                path[hub_at + db as usize] = u32::try_from(kb).ok()?;
            }
        }
        // Both chains end on the hub's own entries (distance 0, linking to themselves),
        // one in its out-label and one in its in-label.
        if self.link(ka, rank, 0)? != ka || self.link(kb, rank, 0)? != kb {
            return None;
        }
        let owner = |k: usize| self.owners.vertex(self.offsets, self.n, k);
        if owner(ka)? != owner(kb)? {
            return None;
        }
        for v in path.iter_mut() {
            *v = owner(*v as usize)?;
        }
        (path[0] == s && path[last] == t).then_some(())
    }
}

/// Fills `jumps` (as long as `parents`) with every entry's link followed twice: the entry
/// two steps nearer its hub (a hub's own entry links to itself, so it jumps to itself), or
/// `u32::MAX` where the first link leaves the entries (damaged labels: a walk through it
/// then stops, as one through the link would). Derived in memory when a graph is served
/// ([`crate::graph_file::Graph::add_label_jumps`]), never stored: a file cannot make them
/// disagree with its links.
pub(crate) fn fill_jumps(parents: &[u32], jumps: &mut [u32]) {
    jumps
        .par_iter_mut()
        .zip(parents.par_iter())
        .with_min_len(1 << 16)
        .for_each(|(jump, &parent)| {
            *jump = parents.get(parent as usize).copied().unwrap_or(u32::MAX);
        });
}

/// The checks a reader runs when asked to verify consistency: every list strictly
/// increasing by rank with ranks below `n`, every link to an entry of the same direction,
/// and a distance-0 entry, and only it, linking to itself. `Err` names the first
/// offending list. Whether a link's target is for the same hub one step nearer, on a
/// neighbour, is not checked here (a random read per entry); the walk checks the hub and
/// distance at every step, and every plan is checked against the edges.
pub(crate) fn check_entries(view: &LabelView) -> Result<(), String> {
    let n = view.n;
    let total = view.entries.len();
    for list in 0..2 * n {
        let range = view.range(list);
        let (dir, v, base) = if list < n {
            ("out", list, 0)
        } else {
            ("in", list - n, n)
        };
        let mut prev: i64 = -1;
        for k in range {
            let e = view.entries[k];
            let rank = rank_of(e);
            let at = view.parents.get(k).map_or(usize::MAX, |&p| p as usize);
            if i64::from(rank) <= prev || rank as usize >= n {
                return Err(format!(
                    "{dir}-label of {v}: hub ranks not strictly increasing below {n} \
                     ({rank} after {prev})"
                ));
            }
            prev = i64::from(rank);
            let own = dist_of(e) == 0;
            let bound = |i: usize| view.offsets.get(i).map_or(0, |&o| o as usize);
            let half = bound(base)..bound(base + n);
            if !half.contains(&at) || own != (at == k) || at >= total {
                return Err(format!(
                    "{dir}-label of {v}: entry for hub {rank} at distance {} links to entry \
                     {at}, not one of the {dir}-labels' other entries",
                    dist_of(e)
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A test graph in the library's own CSR (`crate::graph::Csr`, checked against its
    /// references in `graph::tests`), both directions.
    pub(crate) struct TestGraph {
        fwd: crate::graph::Csr,
        rev: crate::graph::Csr,
    }

    impl TestGraph {
        pub(crate) fn new(n: usize, edges: &[(u32, u32)]) -> TestGraph {
            let mut e = edges.to_vec();
            e.sort_unstable();
            e.dedup();
            TestGraph {
                fwd: crate::graph::Csr::forward(n, &e),
                rev: crate::graph::Csr::reverse(n, &e),
            }
        }

        pub(crate) fn fwd(&self) -> Adjacency<'_> {
            Adjacency {
                off: &self.fwd.off,
                tgt: &self.fwd.tgt,
            }
        }

        pub(crate) fn rev(&self) -> Adjacency<'_> {
            Adjacency {
                off: &self.rev.off,
                tgt: &self.rev.tgt,
            }
        }

        fn build(&self, budget: u64) -> Result<Labels, LabelsSkipped> {
            build(self.fwd(), self.rev(), budget, &crate::progress::Quiet)
        }

        /// Plain BFS distances from `s`: the reference the labels are checked against.
        fn bfs(&self, s: usize) -> Vec<Option<u32>> {
            bfs_along(self.fwd(), s)
        }
    }

    /// Plain BFS distances from `s` along `adj` (forwards or backwards).
    pub(crate) fn bfs_along(adj: Adjacency, s: usize) -> Vec<Option<u32>> {
        let mut dist = vec![None; adj.len()];
        dist[s] = Some(0);
        let mut queue = std::collections::VecDeque::from([s]);
        while let Some(u) = queue.pop_front() {
            for &v in adj.list(u) {
                if dist[v as usize].is_none() {
                    dist[v as usize] = dist[u].map(|d| d + 1);
                    queue.push_back(v as usize);
                }
            }
        }
        dist
    }

    fn view<'a>(n: usize, l: &'a Labels, owners: &'a OwnerTable) -> LabelView<'a> {
        LabelView::new(n, &l.offsets, &l.entries, &l.parents, owners).expect("labels present")
    }

    fn jumps(l: &Labels) -> Vec<u32> {
        let mut jumps = vec![0; l.parents.len()];
        fill_jumps(&l.parents, &mut jumps);
        jumps
    }

    fn owners(l: &Labels) -> OwnerTable {
        OwnerTable::new(&l.offsets, l.entries.len())
    }

    /// Every pair: the label distance is the BFS distance, and the plan read off the
    /// parents is a path of exactly that many real edges from s to t.
    fn check_all_pairs(n: usize, edges: &[(u32, u32)]) {
        let g = TestGraph::new(n, edges);
        let labels = g.build(u64::MAX).expect("labels");
        let table = owners(&labels);
        let v = view(n, &labels, &table);
        let jumped = jumps(&labels);
        let vj = v.with_jumps(&jumped);
        check_entries(&v).expect("consistent");
        let adjacency = [g.fwd(), g.rev()];
        let links = links_reference(&labels, adjacency);
        assert_eq!(labels.parents, links, "links against the reference");
        for chunk in [1, 7] {
            let again = link(&labels.offsets, &labels.entries, adjacency, chunk);
            assert_eq!(again, links, "links in tasks of {chunk} entries");
        }
        let (mut path, mut path_jumped) = (Vec::new(), Vec::new());
        for s in 0..n {
            let truth = g.bfs(s);
            for (t, &want) in truth.iter().enumerate() {
                let got = v.distance(s as u32, t as u32);
                assert_eq!(got.map(|m| m.steps()), want, "distance {s} -> {t}");
                let Some(m) = got else { continue };
                assert!(v.path(s as u32, t as u32, m, &mut path), "path {s} -> {t}");
                assert!(vj.path(s as u32, t as u32, m, &mut path_jumped));
                assert_eq!(path_jumped, path, "the walk with jumps, {s} -> {t}");
                assert_eq!(path.len() as u32, m.steps() + 1);
                assert_eq!(
                    (path[0], *path.last().expect("non-empty")),
                    (s as u32, t as u32)
                );
                for w in path.windows(2) {
                    assert!(
                        g.fwd().list(w[0] as usize).contains(&w[1]),
                        "{s} -> {t}: {} -> {} is not an edge",
                        w[0],
                        w[1]
                    );
                }
            }
        }
    }

    /// What [`link`] should give, the slow way: for each entry `(h, d > 0)` of a vertex,
    /// its neighbours in order, each list searched for `(h, d - 1)` entry by entry; a
    /// hub's own entry links to itself. Panics if an entry has no such neighbour.
    fn links_reference(labels: &Labels, adjacency: [Adjacency; 2]) -> Vec<u32> {
        let n = adjacency[0].len();
        let list = |l: usize| labels.offsets[l] as usize..labels.offsets[l + 1] as usize;
        let mut links = Vec::new();
        for l in 0..2 * n {
            let (dir, v, half) = if l < n { (0, l, 0) } else { (1, l - n, n) };
            for k in list(l) {
                let e = labels.entries[k];
                if dist_of(e) == 0 {
                    links.push(k as u32);
                    continue;
                }
                let want = pack(rank_of(e), (dist_of(e) - 1) as u8);
                let found = adjacency[dir]
                    .list(v)
                    .iter()
                    .find_map(|&w| list(half + w as usize).find(|&j| labels.entries[j] == want))
                    .unwrap_or_else(|| panic!("entry {k} of list {l} has no parent"));
                links.push(found as u32);
            }
        }
        links
    }

    /// Every ordered pair of `n` vertices an edge with probability `p`, from `seed`.
    pub(crate) fn random_edges(seed: u64, n: usize, p: f64) -> Vec<(u32, u32)> {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut edges = Vec::new();
        for u in 0..n as u32 {
            for v in 0..n as u32 {
                if u != v && rng.gen_bool(p) {
                    edges.push((u, v));
                }
            }
        }
        edges
    }

    #[test]
    fn exact_on_random_graphs_of_every_density() {
        for (seed, n, p) in [
            (1, 60, 0.01),
            (2, 60, 0.03),
            (3, 80, 0.06),
            (4, 50, 0.3),
            (5, 120, 0.02),
        ] {
            check_all_pairs(n, &random_edges(seed, n, p));
        }
    }

    #[test]
    fn exact_on_paths_cycles_and_empty_graphs() {
        check_all_pairs(0, &[]);
        check_all_pairs(1, &[]);
        check_all_pairs(5, &[]);
        let chain: Vec<(u32, u32)> = (0..99).map(|i| (i, i + 1)).collect();
        check_all_pairs(100, &chain);
        let mut cycle = chain.clone();
        cycle.push((99, 0));
        check_all_pairs(100, &cycle);
        // Two ladders joined at one end: many shortest paths of equal length.
        let mut ladder = Vec::new();
        for i in 0..30u32 {
            ladder.extend([(i, i + 1), (31 + i, 32 + i), (i, 32 + i), (31 + i, i + 1)]);
        }
        check_all_pairs(62, &ladder);
    }

    /// The plain entry-by-entry merge the block merge must agree with.
    fn merge_reference(a: &[u32], b: &[u32], b0: usize) -> Option<Meeting> {
        let (mut i, mut j) = (0, 0);
        let mut best: Option<Meeting> = None;
        while i < a.len() && j < b.len() {
            let (rx, ry) = (rank_of(a[i]), rank_of(b[j]));
            let steps = dist_of(a[i]) + dist_of(b[j]);
            if rx == ry && best.is_none_or(|m| steps < m.steps()) {
                best = Some(Meeting {
                    hub_rank: rx,
                    to_hub: dist_of(a[i]),
                    from_hub: dist_of(b[j]),
                    out_entry: i,
                    in_entry: b0 + j,
                });
            }
            i += usize::from(rx <= ry);
            j += usize::from(ry <= rx);
        }
        best
    }

    proptest::proptest! {
        /// Lists of every length around the block size, sharing many hubs (with tied
        /// distances) or none.
        #[test]
        fn the_block_merge_is_the_plain_merge(
            out in proptest::collection::btree_map(0u32..64, 0u8..4, 0..40),
            into in proptest::collection::btree_map(0u32..64, 0u8..4, 0..40),
        ) {
            let pack_all = |m: &std::collections::BTreeMap<u32, u8>| -> Vec<u32> {
                m.iter().map(|(&r, &d)| pack(r, d)).collect()
            };
            let (a, b) = (pack_all(&out), pack_all(&into));
            let entries: Vec<u32> = a.iter().chain(&b).copied().collect();
            // One vertex: its out-list, then its in-list.
            let offsets = [0, a.len() as u64, entries.len() as u64];
            let parents = vec![0u32; entries.len()];
            let table = OwnerTable::new(&offsets, entries.len());
            let view = LabelView::new(1, &offsets, &entries, &parents, &table).expect("labels");
            let reference = merge_reference(&a, &b, a.len());
            proptest::prop_assert_eq!(view.distance(0, 0), reference);
            let mut marks = HubMarks::new(64);
            proptest::prop_assert_eq!(view.meet_marked(view.lists(0, 0), &mut marks), reference);
        }
    }

    #[test]
    fn a_distance_beyond_an_entry_is_refused() {
        // On a chain of 600 every vertex has 255 or more vertices on one side, so the
        // first hub's unpruned search goes deeper than an entry can hold.
        let chain = |n: u32| (0..n - 1).map(|i| (i, i + 1)).collect::<Vec<_>>();
        assert_eq!(
            TestGraph::new(600, &chain(600)).build(u64::MAX),
            Err(LabelsSkipped::TooFar)
        );
        // 255 vertices: no search goes deeper than MAX_DIST, which fits.
        let n = MAX_DIST as usize + 1;
        let g = TestGraph::new(n, &chain(n as u32));
        let labels = g.build(u64::MAX).expect("fits");
        let table = owners(&labels);
        let m = view(n, &labels, &table)
            .distance(0, n as u32 - 1)
            .expect("reachable");
        assert_eq!(m.steps(), MAX_DIST);
    }

    /// What a build told its progress: every `set_total` and the sum of the advances.
    #[derive(Default)]
    struct Recorded {
        totals: Mutex<Vec<u64>>,
        done: AtomicU64,
    }

    impl Progress for Recorded {
        fn start(&self, _: &str, _: u64) {}
        fn advance(&self, n: u64) {
            let before = self.done.fetch_add(n, Ordering::Relaxed);
            let total = self.totals.lock().expect("totals").last().copied();
            assert!(
                total.is_some_and(|t| before + n <= t),
                "advanced to {} past the total {total:?}",
                before + n
            );
        }
        fn finish(&self) {}
        fn set_total(&self, total: u64) {
            self.totals.lock().expect("totals").push(total);
        }
    }

    #[test]
    fn progress_counts_the_entries_against_their_estimate() {
        for (seed, n, p) in [(3, 150, 0.02), (4, 300, 0.01), (5, 40, 0.2)] {
            let g = TestGraph::new(n, &random_edges(seed, n, p));
            let recorded = Recorded::default();
            let labels = build(g.fwd(), g.rev(), u64::MAX / 2, &recorded).expect("labels");
            let totals = recorded.totals.into_inner().expect("totals");
            let entries = labels.entries.len() as u64;
            assert_eq!(recorded.done.into_inner(), entries, "seed {seed}");
            // First the estimate, then only raises, the last at least what was found.
            assert!(totals.windows(2).all(|w| w[0] < w[1]), "{totals:?}");
            assert!(totals.last().is_some_and(|&t| t >= entries), "{totals:?}");
            let estimate = label_estimate::estimate(
                g.fwd(),
                g.rev(),
                &hub_order_for_tests(g.fwd(), g.rev()),
                ESTIMATE_FIRST_SAMPLES,
            );
            assert_eq!(totals[0], (estimate.entries as u64).max(1), "seed {seed}");
        }
    }

    #[test]
    fn the_budget_is_kept() {
        let edges = random_edges(9, 200, 0.03);
        let g = TestGraph::new(200, &edges);
        let full = g.build(u64::MAX).expect("labels");
        let bytes = full.entries.len() as u64 * BYTES_PER_ENTRY;
        assert_eq!(g.build(bytes).as_ref(), Ok(&full));
        assert!(matches!(
            g.build(bytes - 1),
            Err(LabelsSkipped::OverBudget { n: 200, .. })
        ));
    }

    #[test]
    fn labels_far_over_the_budget_are_refused_by_their_estimate_before_a_search() {
        let edges = random_edges(9, 400, 0.02);
        let g = TestGraph::new(400, &edges);
        let full = g.build(u64::MAX).expect("labels");
        let bytes = full.entries.len() as u64 * BYTES_PER_ENTRY;
        let searched = Recorded::default();
        let refused = build(g.fwd(), g.rev(), bytes / 4, &searched);
        let Err(
            why @ LabelsSkipped::OverEstimate {
                estimated_bytes, ..
            },
        ) = refused
        else {
            panic!("refused by the estimate: {refused:?}");
        };
        assert_eq!(searched.done.into_inner(), 0, "no hub was searched");
        let ratio = estimated_bytes as f64 / bytes as f64;
        assert!(
            (0.75..=1.1).contains(&ratio),
            "estimate {estimated_bytes} of {bytes}"
        );
        // The budget it suggests holds the labels; a budget near the need is still tried.
        let keep = why.budget_to_keep_mib().expect("a budget") << 20;
        assert!(keep >= bytes, "{keep} < {bytes}");
        assert!(matches!(
            g.build(bytes * 95 / 100),
            Err(LabelsSkipped::OverBudget { .. })
        ));
    }

    #[test]
    fn the_build_is_deterministic() {
        let edges = random_edges(11, 300, 0.02);
        let g = TestGraph::new(300, &edges);
        let a = g.build(u64::MAX).expect("labels");
        // One thread takes its four ranges one after another; three take twelve, at
        // other ends.
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            let b = pool.install(|| g.build(u64::MAX)).expect("labels");
            assert_eq!(a, b, "{threads} threads");
        }
    }

    #[test]
    fn damaged_labels_never_panic_or_loop() {
        let edges = random_edges(13, 40, 0.08);
        let g = TestGraph::new(40, &edges);
        let labels = g.build(u64::MAX).expect("labels");
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let mut path = Vec::new();
        for _ in 0..200 {
            let mut bad = Labels {
                offsets: labels.offsets.clone(),
                entries: labels.entries.clone(),
                parents: labels.parents.clone(),
            };
            for _ in 0..3 {
                let k = rng.gen_range(0..bad.entries.len());
                match rng.gen_range(0..3) {
                    0 => bad.entries[k] = rng.gen(),
                    1 => bad.parents[k] = rng.gen_range(0..bad.entries.len() as u32 + 5),
                    _ => {
                        let i = rng.gen_range(0..bad.offsets.len());
                        bad.offsets[i] = rng.gen_range(0..bad.entries.len() as u64 + 5);
                    }
                }
            }
            let table = owners(&bad);
            let v = view(40, &bad, &table);
            let jumped = jumps(&bad);
            let vj = v.with_jumps(&jumped);
            let mut marks = HubMarks::new(40);
            let mut path_jumped = Vec::new();
            for s in 0..40 {
                for t in 0..40 {
                    let merged = v.meet(v.lists(s, t));
                    let marked = v.meet_marked(v.lists(s, t), &mut marks);
                    for m in [merged, marked].into_iter().flatten() {
                        let plain = v.path(s, t, m, &mut path);
                        assert!(path.len() <= 2 * 256 + 2);
                        // The jumps are the links followed twice: the same answer.
                        let jumped = vj.path(s, t, m, &mut path_jumped);
                        assert_eq!(jumped, plain, "{s} -> {t}");
                        if plain {
                            assert_eq!(path_jumped, path, "{s} -> {t}");
                        }
                    }
                }
            }
        }
    }
}
