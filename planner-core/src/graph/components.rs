//! Strongly and weakly connected components, and how the first nest in the second.
//!
//! SCC ids are a topological order of the condensation (along every edge the id never
//! decreases), which is what lets a query refute `a -> b` when `scc(a) > scc(b)`. WCC ids
//! follow the smallest vertex of each component. Both traversals use explicit stacks:
//! graphs may have millions of vertices, far beyond what recursion can take.

use super::Csr;

/// Marks a vertex not reached yet.
const NONE: u32 = u32::MAX;

/// The components of a graph.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Components {
    /// SCC of each vertex.
    pub(crate) scc: Vec<u32>,
    /// WCC of each vertex.
    pub(crate) wcc: Vec<u32>,
    /// Per SCC, in id order.
    pub(crate) sccs: Vec<Scc>,
    /// Per WCC, in id order.
    pub(crate) wccs: Vec<Wcc>,
}

/// What is known of one strongly connected component.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Scc {
    /// Number of vertices.
    pub(crate) len: u32,
    /// The weakly connected component containing it.
    pub(crate) wcc: u32,
    /// Its rank among the SCCs of its WCC, in id order.
    pub(crate) local: u32,
}

/// What is known of one weakly connected component.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Wcc {
    /// Number of vertices.
    pub(crate) len: u32,
    /// Number of SCCs inside it.
    pub(crate) num_sccs: u32,
    /// Its smallest vertex.
    pub(crate) first: u32,
}

impl Components {
    /// The components of the graph with successor lists `fwd` and their transpose `rev`.
    pub(crate) fn of(fwd: &Csr, rev: &Csr) -> Components {
        let (scc, k) = topological_sccs(fwd);
        let (wcc, w) = weak_components(fwd, rev);
        let mut sccs = vec![Scc::default(); k];
        let mut wccs = vec![Wcc::default(); w];
        for (v, (&c, &d)) in scc.iter().zip(&wcc).enumerate() {
            let (c, d) = (c as usize, d as usize);
            sccs[c].len += 1;
            sccs[c].wcc = d as u32;
            if wccs[d].len == 0 {
                wccs[d].first = v as u32;
            }
            wccs[d].len += 1;
        }
        for s in &mut sccs {
            let d = &mut wccs[s.wcc as usize];
            s.local = d.num_sccs;
            d.num_sccs += 1;
        }
        Components {
            scc,
            wcc,
            sccs,
            wccs,
        }
    }
}

/// SCC ids in a topological order of the condensation, and how many there are.
fn topological_sccs(fwd: &Csr) -> (Vec<u32>, usize) {
    let completed = tarjan(fwd);
    let k = completed.iter().map(|&c| c as usize + 1).max().unwrap_or(0);
    // Tarjan completes sinks first; reversing its numbering gives a topological order.
    let ids = completed
        .iter()
        .map(|&c| (k - 1 - c as usize) as u32)
        .collect();
    (ids, k)
}

/// Tarjan's SCC algorithm with an explicit stack. Returns the SCC of each vertex in
/// completion order: an SCC is completed only after every SCC it reaches.
fn tarjan(fwd: &Csr) -> Vec<u32> {
    let off = &fwd.off;
    let n = fwd.len();
    let mut index = vec![NONE; n];
    let mut low = vec![0u32; n];
    let mut comp = vec![NONE; n];
    let mut stack: Vec<u32> = Vec::new();
    let mut call: Vec<(u32, u64)> = Vec::new();
    let mut next_index = 0u32;
    let mut next_comp = 0u32;
    for root in 0..n {
        if index[root] != NONE {
            continue;
        }
        index[root] = next_index;
        low[root] = next_index;
        next_index += 1;
        stack.push(root as u32);
        call.push((root as u32, off[root]));
        while let Some(top) = call.last_mut() {
            let v = top.0 as usize;
            if top.1 < off[v + 1] {
                let w = fwd.tgt[top.1 as usize] as usize;
                top.1 += 1;
                if index[w] == NONE {
                    index[w] = next_index;
                    low[w] = next_index;
                    next_index += 1;
                    stack.push(w as u32);
                    call.push((w as u32, off[w]));
                } else if comp[w] == NONE {
                    // Visited and not yet assigned means: still on the Tarjan stack.
                    low[v] = low[v].min(index[w]);
                }
            } else {
                call.pop();
                if let Some(&(p, _)) = call.last() {
                    low[p as usize] = low[p as usize].min(low[v]);
                }
                if low[v] == index[v] {
                    while let Some(x) = stack.pop() {
                        comp[x as usize] = next_comp;
                        if x as usize == v {
                            break;
                        }
                    }
                    next_comp += 1;
                }
            }
        }
    }
    comp
}

/// Weakly connected components, numbered in order of their smallest vertex, and how
/// many there are.
fn weak_components(fwd: &Csr, rev: &Csr) -> (Vec<u32>, usize) {
    let n = fwd.len();
    let mut wcc = vec![NONE; n];
    let mut queue: Vec<u32> = Vec::new();
    let mut next = 0u32;
    for root in 0..n {
        if wcc[root] != NONE {
            continue;
        }
        wcc[root] = next;
        queue.clear();
        queue.push(root as u32);
        let mut head = 0;
        while head < queue.len() {
            let u = queue[head] as usize;
            head += 1;
            for &v in fwd.list(u).iter().chain(rev.list(u)) {
                if wcc[v as usize] == NONE {
                    wcc[v as usize] = next;
                    queue.push(v);
                }
            }
        }
        next += 1;
    }
    (wcc, next as usize)
}
