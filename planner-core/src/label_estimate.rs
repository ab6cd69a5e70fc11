//! How many entries the distance labels will have, from a sample of configurations,
//! before they are built.
//!
//! Pruned landmark labelling gives the *canonical* labels of its hub order (Akiba, Iwata
//! and Yoshida, 2013): hub `h` is in the out-label of `v` exactly when `h` outranks every
//! other configuration on every shortest plan from `v` to `h` (`v` included), and in the
//! in-label likewise. So one breadth-first search from `v` counts `v`'s out-label: along
//! the search's shortest-path DAG, carry for each configuration reached the best rank
//! among those before it on any shortest plan, and count those that outrank it. A
//! search backwards counts the in-label. The mean over sampled configurations, times
//! their number, estimates the whole; the build's batches (hubs of one batch do not
//! prune each other) add a little on top (`labels`, "Parallel build").
//!
//! A search costs what one hub's full search costs, and the labels' build costs many
//! hubs' pruned ones; on a graph whose labels do not fit, the build learns that only
//! after minutes of work it then throws away, where this takes seconds.

use crate::labels::Adjacency;
use rayon::prelude::*;

/// What [`estimate`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Estimate {
    /// Estimated entries of both directions of every configuration's labels.
    pub(crate) entries: f64,
    /// Configurations sampled (each counted both ways).
    pub(crate) sampled: usize,
}

/// Estimates the label entries of the graph `fwd` (with transpose `rev`) under hub
/// `order` (`order[rank]` is a configuration) from `samples` configurations drawn with a
/// fixed seed (every configuration when there are no more than that). Deterministic.
pub(crate) fn estimate(fwd: Adjacency, rev: Adjacency, order: &[u32], samples: usize) -> Estimate {
    estimate_seeded(fwd, rev, order, samples, 0x2545_f491_4f6c_dd1d)
}

fn estimate_seeded(
    fwd: Adjacency,
    rev: Adjacency,
    order: &[u32],
    samples: usize,
    seed: u64,
) -> Estimate {
    let n = fwd.len();
    if n == 0 || samples == 0 {
        return Estimate {
            entries: 0.0,
            sampled: 0,
        };
    }
    let mut rank = vec![0u32; n];
    for (r, &v) in order.iter().enumerate() {
        if let Some(slot) = rank.get_mut(v as usize) {
            *slot = r as u32;
        }
    }
    let roots: Vec<u32> = if samples >= n {
        (0..n as u32).collect()
    } else {
        let mut state = seed | 1;
        (0..samples)
            .map(|_| {
                // xorshift64*, as the hub order's sampling.
                state ^= state >> 12;
                state ^= state << 25;
                state ^= state >> 27;
                ((state.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 32) as usize % n) as u32
            })
            .collect()
    };
    let total: u64 = roots
        .par_iter()
        .map_init(
            || Scratch::new(n),
            |scratch, &v| {
                scratch.canonical_label_len(fwd, &rank, v)
                    + scratch.canonical_label_len(rev, &rank, v)
            },
        )
        .sum();
    Estimate {
        entries: total as f64 / roots.len() as f64 * n as f64,
        sampled: roots.len(),
    }
}

/// One search's state, all "unseen" between searches.
struct Scratch {
    /// Distance from the root, `u32::MAX` unseen.
    dist: Vec<u32>,
    /// Best (lowest) rank among the configurations before this one on any shortest plan
    /// from the root; `u32::MAX` for the root.
    best: Vec<u32>,
    queue: Vec<u32>,
}

impl Scratch {
    fn new(n: usize) -> Scratch {
        Scratch {
            dist: vec![u32::MAX; n],
            best: vec![u32::MAX; n],
            queue: Vec::new(),
        }
    }

    /// The length of the canonical label of `root` in the direction of `adj` (out-label
    /// for the forward adjacency): the configurations reached that outrank everything
    /// before them on every shortest plan, the root itself included.
    fn canonical_label_len(&mut self, adj: Adjacency, rank: &[u32], root: u32) -> u64 {
        self.queue.clear();
        self.queue.push(root);
        self.dist[root as usize] = 0;
        self.best[root as usize] = u32::MAX;
        let mut head = 0;
        let mut count = 0u64;
        // First in, first out: every predecessor of a configuration on its shortest plans
        // (one level nearer) is expanded before it, so its `best` is final when it is.
        while head < self.queue.len() {
            let u = self.queue[head] as usize;
            head += 1;
            let (du, bu) = (self.dist[u], self.best[u]);
            count += u64::from(rank[u] < bu);
            let through = bu.min(rank[u]);
            for &w in adj.list(u) {
                let w = w as usize;
                if self.dist[w] == u32::MAX {
                    self.dist[w] = du + 1;
                    self.best[w] = through;
                    self.queue.push(w as u32);
                } else if self.dist[w] == du + 1 {
                    self.best[w] = self.best[w].min(through);
                }
            }
        }
        for &u in &self.queue {
            self.dist[u as usize] = u32::MAX;
            self.best[u as usize] = u32::MAX;
        }
        count
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::labels;
    use crate::labels::tests::{bfs_along, random_edges, TestGraph};

    /// The canonical labels' size by their definition, over all pairs: `h` is in `v`'s
    /// out-label when no other `w` outranking `h` has `d(v, w) + d(w, h) = d(v, h)`.
    fn brute_force(fwd: Adjacency, rev: Adjacency, order: &[u32]) -> u64 {
        let n = fwd.off.len() - 1;
        let mut rank = vec![0u32; n];
        for (r, &v) in order.iter().enumerate() {
            rank[v as usize] = r as u32;
        }
        let mut count = 0;
        for adj in [fwd, rev] {
            let d: Vec<Vec<Option<u32>>> = (0..n).map(|s| bfs_along(adj, s)).collect();
            for v in 0..n {
                for h in 0..n {
                    let Some(dvh) = d[v][h] else { continue };
                    let covered = (0..n).any(|w| {
                        w != h
                            && rank[w] < rank[h]
                            && matches!((d[v][w], d[w][h]), (Some(a), Some(b)) if a + b == dvh)
                    });
                    count += u64::from(!covered);
                }
            }
        }
        count
    }

    #[test]
    fn every_configuration_sampled_gives_the_canonical_size_and_the_build_no_less() {
        for (seed, n, p) in [(1, 30, 0.08), (2, 40, 0.05), (3, 25, 0.2), (4, 50, 0.03)] {
            let g = TestGraph::new(n, &random_edges(seed, n, p));
            let (fwd, rev) = (g.fwd(), g.rev());
            // An order that is not the identity, so that ranks and ids differ.
            let order: Vec<u32> = (0..n as u32).map(|i| (i * 7 + 3) % n as u32).collect();
            let mut seen = order.clone();
            seen.sort_unstable();
            assert_eq!(seen, (0..n as u32).collect::<Vec<_>>(), "a permutation");
            let exact = brute_force(fwd, rev, &order);
            let est = estimate(fwd, rev, &order, n);
            assert_eq!(est.sampled, n);
            assert_eq!(est.entries, exact as f64, "seed {seed}");
            // The build, with its own order, is canonical for that order plus its batches'
            // redundant entries: never fewer than the estimate under the same order.
            let built =
                labels::build(fwd, rev, u64::MAX / 2, &crate::progress::Quiet).expect("labels");
            let built_order = labels::hub_order_for_tests(fwd, rev);
            let est_built = estimate(fwd, rev, &built_order, n);
            assert!(
                built.entries.len() as f64 >= est_built.entries,
                "seed {seed}: built {} < canonical {}",
                built.entries.len(),
                est_built.entries
            );
        }
    }

    /// How near the estimate comes to the labels of a graph file, for several sample sizes
    /// and seeds: `PLANNER_CHECK_GRAPH=F cargo test --profile ci -p planner-core --lib --
    /// --ignored --nocapture estimate_against_a_given_file`.
    #[test]
    #[ignore = "needs PLANNER_CHECK_GRAPH, a graph file with labels"]
    fn estimate_against_a_given_file() {
        let path = std::env::var("PLANNER_CHECK_GRAPH").expect("PLANNER_CHECK_GRAPH");
        let g = crate::graph_file::Graph::open(std::path::Path::new(&path)).expect("open");
        let fwd = Adjacency {
            off: g.fwd_offsets(),
            tgt: g.fwd_targets(),
        };
        let rev = Adjacency {
            off: g.rev_offsets(),
            tgt: g.rev_targets(),
        };
        let t = std::time::Instant::now();
        let order = labels::hub_order_for_tests(fwd, rev);
        println!("order {:.2} s", t.elapsed().as_secs_f64());
        let actual = g.num_label_entries() as f64;
        for samples in [32, 64, 128, 256] {
            for seed in 1..=4u64 {
                let t = std::time::Instant::now();
                let e = estimate_seeded(fwd, rev, &order, samples, seed * 0x9e37_79b9);
                println!(
                    "samples {samples:>4} seed {seed}: {:.1} a configuration against {:.1} ({:+.1}%), {:.2} s",
                    e.entries / g.num_configs() as f64,
                    actual / g.num_configs() as f64,
                    (e.entries / actual - 1.0) * 100.0,
                    t.elapsed().as_secs_f64()
                );
            }
        }
    }

    #[test]
    fn empty_graphs_and_no_samples_estimate_nothing() {
        let off = [0u64];
        let adj = Adjacency {
            off: &off,
            tgt: &[],
        };
        assert_eq!(estimate(adj, adj, &[], 10).entries, 0.0);
        let g = TestGraph::new(10, &random_edges(5, 10, 0.1));
        let (fwd, rev) = (g.fwd(), g.rev());
        let order: Vec<u32> = (0..10).collect();
        assert_eq!(estimate(fwd, rev, &order, 0).sampled, 0);
        // Sampled configurations are drawn with a fixed seed: the same estimate each time.
        assert_eq!(estimate(fwd, rev, &order, 4), estimate(fwd, rev, &order, 4));
    }
}
