//! The reachability index over the condensation: interval labels for every SCC, and
//! transitive-closure bitsets for the weakly connected components a budget allows.
//!
//! Reachability between SCCs only matters inside one WCC, so the closure is kept per
//! WCC, indexed by the SCCs' local ranks: a WCC with `k` SCCs takes `k` rows of
//! [`words_per_row`]`(k)` u64 words, and bit `j` of row `i` says whether its SCC of
//! local rank `i` reaches the one of rank `j` (bit `j % 64` of word `j / 64`). The rows
//! of the components that have bitsets lie one component after another, in WCC order.
//! Where a component has none, the interval labels can still refute reachability.

use super::{Components, Csr};

/// Interval labels of a DAG (GRAIL-style, one traversal): `post` is a DFS post-order
/// number and `low` the smallest post-order number below a vertex. If `a` reaches `b`
/// then `[low(b), post(b)] ⊆ [low(a), post(a)]`, so a failed containment refutes
/// reachability in O(1). Returns `(low, post)`.
pub(crate) fn interval_labels(dag: &Csr) -> (Vec<u32>, Vec<u32>) {
    const NONE: u32 = u32::MAX;
    let (off, tgt) = (&dag.off, &dag.tgt);
    let k = dag.len();
    let mut post = vec![NONE; k];
    let mut low = vec![NONE; k];
    let mut visited = vec![false; k];
    let mut stack: Vec<(u32, u64)> = Vec::new();
    let mut counter = 0u32;
    for root in 0..k {
        if visited[root] {
            continue;
        }
        visited[root] = true;
        stack.push((root as u32, off[root]));
        while let Some(top) = stack.last_mut() {
            let c = top.0 as usize;
            if top.1 < off[c + 1] {
                let d = tgt[top.1 as usize] as usize;
                top.1 += 1;
                if !visited[d] {
                    visited[d] = true;
                    stack.push((d as u32, off[d]));
                }
            } else {
                stack.pop();
                // In a DAG every successor is finished by now, so its low is final.
                let mut l = counter;
                for &d in dag.list(c) {
                    l = l.min(low[d as usize]);
                }
                post[c] = counter;
                low[c] = l;
                counter += 1;
            }
        }
    }
    (low, post)
}

/// Words in one closure row of a WCC with `num_sccs` SCCs: one bit per SCC.
pub(crate) fn words_per_row(num_sccs: u32) -> u64 {
    u64::from(num_sccs).div_ceil(64)
}

/// Transitive-closure bitsets of the components that fit a budget.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Closure {
    /// Per WCC, the first word of its rows in `words`, or `None` when the budget did
    /// not allow them.
    pub(crate) rows_at: Vec<Option<u64>>,
    /// The rows (see the module docs for the layout).
    pub(crate) words: Vec<u64>,
}

impl Closure {
    /// The closure of each component in WCC id order while the total stays within
    /// `budget_bytes` (a component that does not fit is skipped, a later smaller one may
    /// still fit). `cond` is the condensation, with topological SCC ids.
    ///
    /// Cost: O(Σ condensation edges × row words).
    pub(crate) fn build(comps: &Components, cond: &Csr, budget_bytes: u64) -> Closure {
        let mut total = 0u64;
        let mut rows_at = Vec::with_capacity(comps.wccs.len());
        for w in &comps.wccs {
            let need = u64::from(w.num_sccs) * words_per_row(w.num_sccs);
            if (total + need) * 8 <= budget_bytes {
                rows_at.push(Some(total));
                total += need;
            } else {
                rows_at.push(None);
            }
        }
        let mut words = vec![0u64; total as usize];
        // Reverse topological order: every successor's row is complete before it is used.
        for c in (0..comps.sccs.len()).rev() {
            let s = comps.sccs[c];
            let Some(at) = rows_at[s.wcc as usize] else {
                continue;
            };
            let wpr = words_per_row(comps.wccs[s.wcc as usize].num_sccs) as usize;
            let row_at = |local: u32| at as usize + local as usize * wpr;
            let (head, tail) = words.split_at_mut(row_at(s.local) + wpr);
            let row = &mut head[row_at(s.local)..];
            row[s.local as usize / 64] |= 1u64 << (s.local % 64);
            // A successor has a larger local index, so its bits below our own word are 0.
            let first_word = s.local as usize / 64;
            for &d in cond.list(c) {
                let dl = comps.sccs[d as usize].local;
                let start = row_at(dl) - (row_at(s.local) + wpr);
                let other = &tail[start..start + wpr];
                for (a, b) in row[first_word..].iter_mut().zip(&other[first_word..]) {
                    *a |= *b;
                }
            }
        }
        Closure { rows_at, words }
    }
}
