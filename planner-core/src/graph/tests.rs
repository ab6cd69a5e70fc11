//! The algorithms against the brute-force references, on random graphs with several
//! SCCs per WCC and several WCCs.

use super::reference::{reach_matrix, weak_matrix};
use super::*;
use rand::{Rng, SeedableRng};

/// A random graph on `n` vertices: sorted edges without duplicates or self-loops, dense
/// inside clusters of ids and mostly forward between them.
fn random_edges(seed: u64, n: usize, clusters: usize) -> Vec<(u32, u32)> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let cluster: Vec<usize> = (0..n).map(|_| rng.gen_range(0..clusters)).collect();
    let mut edges = Vec::new();
    for u in 0..n {
        for v in 0..n {
            let p = match cluster[u].cmp(&cluster[v]) {
                std::cmp::Ordering::Equal => 0.25,
                std::cmp::Ordering::Less => 0.04,
                std::cmp::Ordering::Greater => 0.005,
            };
            if u != v && rng.gen_bool(p) {
                edges.push((u as u32, v as u32));
            }
        }
    }
    edges
}

/// A DAG of `n` vertices, each joined to a few of the next ones: one SCC per vertex, so
/// components wider than one closure word.
fn forward_dag(seed: u64, n: usize) -> Vec<(u32, u32)> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut edges = Vec::new();
    for u in 0..n {
        for v in u + 1..(u + 4).min(n) {
            if rng.gen_bool(0.5) {
                edges.push((u as u32, v as u32));
            }
        }
    }
    edges
}

/// Graphs from empty to a few dozen vertices, and two DAGs of over 128 SCCs.
fn cases() -> impl Iterator<Item = (usize, Vec<(u32, u32)>)> {
    let small = (0..40u64).map(|seed| {
        let n = (seed as usize * 7) % 45;
        (n, random_edges(seed, n, 1 + seed as usize % 6))
    });
    small.chain([(150, forward_dag(1, 150)), (140, forward_dag(2, 140))])
}

#[test]
fn csr_lists_are_the_sorted_successors_and_predecessors() {
    for (n, edges) in cases() {
        let (fwd, rev) = (Csr::forward(n, &edges), Csr::reverse(n, &edges));
        assert_eq!((fwd.len(), rev.len()), (n, n));
        assert_eq!((fwd.tgt.len(), rev.tgt.len()), (edges.len(), edges.len()));
        for u in 0..n as u32 {
            let succ: Vec<u32> = edges.iter().filter(|e| e.0 == u).map(|e| e.1).collect();
            let pred: Vec<u32> = edges.iter().filter(|e| e.1 == u).map(|e| e.0).collect();
            assert_eq!(fwd.list(u as usize), succ.as_slice());
            assert_eq!(rev.list(u as usize), pred.as_slice());
        }
    }
}

#[test]
fn components_match_the_reference() {
    for (n, edges) in cases() {
        let (fwd, rev) = (Csr::forward(n, &edges), Csr::reverse(n, &edges));
        let comps = Components::of(&fwd, &rev);
        let (reach, weak) = (reach_matrix(n, &edges), weak_matrix(n, &edges));
        for u in 0..n {
            for v in 0..n {
                let (cu, cv) = (comps.scc[u], comps.scc[v]);
                assert_eq!(cu == cv, reach[u][v] && reach[v][u], "scc of {u}, {v}");
                assert_eq!(comps.wcc[u] == comps.wcc[v], weak[u][v], "wcc of {u}, {v}");
                if reach[u][v] {
                    assert!(cu <= cv, "SCC ids are topological");
                }
            }
        }
        // Every id is used, and WCCs are numbered in order of their smallest vertex.
        assert_eq!(
            comps.scc.iter().map(|&c| c as usize + 1).max().unwrap_or(0),
            comps.sccs.len()
        );
        let mut firsts = Vec::new();
        for (v, &d) in comps.wcc.iter().enumerate() {
            if d as usize == firsts.len() {
                firsts.push(v as u32);
            }
            assert!(
                (d as usize) < firsts.len(),
                "WCC {d} appears before WCC {}",
                firsts.len()
            );
        }
        assert_eq!(firsts.len(), comps.wccs.len());
        // The summaries agree with the per-vertex ids.
        for (c, s) in comps.sccs.iter().enumerate() {
            let members: Vec<usize> = (0..n).filter(|&v| comps.scc[v] as usize == c).collect();
            assert_eq!(s.len as usize, members.len());
            assert!(members.iter().all(|&v| comps.wcc[v] == s.wcc));
            let earlier = comps.sccs[..c].iter().filter(|e| e.wcc == s.wcc).count();
            assert_eq!(s.local as usize, earlier, "local rank of SCC {c}");
        }
        for (d, w) in comps.wccs.iter().enumerate() {
            let members = (0..n).filter(|&v| comps.wcc[v] as usize == d).count();
            let sccs = comps.sccs.iter().filter(|s| s.wcc as usize == d).count();
            assert_eq!((w.len as usize, w.num_sccs as usize), (members, sccs));
            assert_eq!(w.first, firsts[d]);
        }
    }
}

#[test]
fn long_paths_need_no_recursion() {
    // A 300 000-vertex cycle plus a tail into it: recursive traversals would overflow.
    let n = 300_000u32;
    let mut edges: Vec<(u32, u32)> = (0..n).map(|i| (i, (i + 1) % n)).collect();
    edges.extend((n..n + 9).map(|i| (i, i + 1)));
    edges.push((n + 9, 0));
    edges.sort_unstable();
    let total = n as usize + 10;
    let (fwd, rev) = (Csr::forward(total, &edges), Csr::reverse(total, &edges));
    let comps = Components::of(&fwd, &rev);
    assert_eq!((comps.sccs.len(), comps.wccs.len()), (11, 1));
    assert_eq!(comps.sccs[comps.scc[0] as usize].len, n);
    assert!(comps.scc[n as usize] < comps.scc[0]);
    let cond = condensation(comps.sccs.len(), &comps.scc, &fwd);
    let (low, post) = interval_labels(&cond);
    let (tail, cycle) = (comps.scc[n as usize] as usize, comps.scc[0] as usize);
    assert!(low[tail] <= low[cycle] && post[cycle] <= post[tail]);
}

/// SCC `a` reaches SCC `b`, by the reference.
fn scc_reach(comps: &Components, reach: &[Vec<bool>], a: usize, b: usize) -> bool {
    let rep = |c: usize| {
        comps
            .scc
            .iter()
            .position(|&x| x as usize == c)
            .expect("non-empty")
    };
    reach[rep(a)][rep(b)]
}

#[test]
fn condensation_lists_the_other_sccs_each_scc_enters() {
    for (n, edges) in cases() {
        let fwd = Csr::forward(n, &edges);
        let comps = Components::of(&fwd, &Csr::reverse(n, &edges));
        let k = comps.sccs.len();
        let cond = condensation(k, &comps.scc, &fwd);
        assert_eq!(cond.len(), k);
        for c in 0..k as u32 {
            let mut want: Vec<u32> = edges
                .iter()
                .map(|&(u, v)| (comps.scc[u as usize], comps.scc[v as usize]))
                .filter(|&(a, b)| a == c && b != c)
                .map(|(_, b)| b)
                .collect();
            want.sort_unstable();
            want.dedup();
            assert_eq!(cond.list(c as usize), want.as_slice(), "SCC {c}");
            assert!(want.iter().all(|&d| d > c), "topological ids");
        }
    }
}

#[test]
fn interval_labels_contain_everything_reached() {
    for (n, edges) in cases() {
        let fwd = Csr::forward(n, &edges);
        let comps = Components::of(&fwd, &Csr::reverse(n, &edges));
        let k = comps.sccs.len();
        let (low, post) = interval_labels(&condensation(k, &comps.scc, &fwd));
        let mut order = post.clone();
        order.sort_unstable();
        assert!(order.iter().copied().eq(0..k as u32), "post is a numbering");
        let reach = reach_matrix(n, &edges);
        for a in 0..k {
            assert!(low[a] <= post[a]);
            for b in 0..k {
                if scc_reach(&comps, &reach, a, b) {
                    assert!(low[a] <= low[b] && post[b] <= post[a], "{a} -> {b}");
                }
            }
        }
    }
}

#[test]
fn closure_rows_are_exact_and_within_the_budget() {
    for (n, edges) in cases() {
        let fwd = Csr::forward(n, &edges);
        let comps = Components::of(&fwd, &Csr::reverse(n, &edges));
        let k = comps.sccs.len();
        let cond = condensation(k, &comps.scc, &fwd);
        let reach = reach_matrix(n, &edges);
        for budget in [0, 8, 24, 64, u64::MAX / 16] {
            let closure = Closure::build(&comps, &cond, budget);
            assert!(closure.words.len() as u64 * 8 <= budget);
            assert_eq!(closure.rows_at.len(), comps.wccs.len());
            // Components with rows lie one after another, in WCC order.
            let mut next = 0u64;
            for (w, at) in comps.wccs.iter().zip(&closure.rows_at) {
                if let Some(at) = *at {
                    assert_eq!(at, next);
                    next += u64::from(w.num_sccs) * words_per_row(w.num_sccs);
                }
            }
            assert_eq!(next, closure.words.len() as u64);
            if budget == u64::MAX / 16 {
                assert!(closure.rows_at.iter().all(Option::is_some));
            }
            for a in 0..k {
                let sa = comps.sccs[a];
                let Some(at) = closure.rows_at[sa.wcc as usize] else {
                    continue;
                };
                let wpr = words_per_row(comps.wccs[sa.wcc as usize].num_sccs);
                for b in (0..k).filter(|&b| comps.sccs[b].wcc == sa.wcc) {
                    let lb = comps.sccs[b].local;
                    let word = at + u64::from(sa.local) * wpr + u64::from(lb / 64);
                    let bit = closure.words[word as usize] >> (lb % 64) & 1 == 1;
                    assert_eq!(bit, scc_reach(&comps, &reach, a, b), "{a} -> {b}");
                }
            }
        }
    }
}
