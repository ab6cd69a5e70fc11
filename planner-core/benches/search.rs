//! Path-query latency in process on a graph file: p50/p99/p99.9 for random reachable
//! pairs and for uniformly random pairs, answered from the distance labels and by
//! bidirectional search, in the same run (same pairs, same order); with labels, also
//! read with label jumps (`Graph::add_label_jumps`, what `planner serve` adds), the two
//! ways alternating over two rounds.
//!
//! `cargo bench -p planner-core --bench search -- [GRAPH_FILE]` (default: builds the
//! bundled default graph into a temporary file first). `SEARCH_BENCH_PAIRS=N` sets the
//! number of pairs of each kind (default 20,000; fewer for graphs answered by search alone).

use planner_core::graph_file::{write_graph, Graph, GraphData};
use planner_core::pipeline::{build, EdgeMethod, Quiet};
use planner_core::search::Searcher;
use planner_core::{Gripper, Polyhedron};
use rand::{Rng, SeedableRng};
use std::time::Instant;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() as f64 - 1.0) * p).round() as usize]
}

fn main() {
    let arg = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let dir = tempfile::tempdir().expect("temporary directory");
    let path = match arg {
        Some(p) => std::path::PathBuf::from(p),
        None => {
            let built = build(
                &Polyhedron::bundled(),
                &Gripper::bundled(),
                ("bundled", "bundled"),
                EdgeMethod::Dominance,
                &Quiet,
            );
            let path = dir.path().join("default.graph");
            let data = GraphData {
                meta: &built.meta,
                configs: &built.enumeration.configs,
                edges: &built.edges,
            };
            write_graph(&path, &data).expect("write graph");
            path
        }
    };
    let t = Instant::now();
    let graph = Graph::open(&path).expect("open graph");
    let open_ms = t.elapsed().as_secs_f64() * 1e3;
    let opts = planner_core::graph_file::OpenOptions {
        verify_checksums: false,
        verify_consistency: false,
    };
    let t = Instant::now();
    let fast = Graph::open_with(&path, &opts).expect("open graph");
    let open_fast_ms = t.elapsed().as_secs_f64() * 1e3;
    drop(fast);
    println!(
        "graph {}: {} configurations, {} edges, {} label entries; open {:.2} ms (all checks), {:.3} ms (bounds only)",
        path.display(),
        graph.num_configs(),
        graph.num_edges(),
        graph.num_label_entries(),
        open_ms,
        open_fast_ms
    );
    let n = graph.num_configs() as u32;
    let mut searcher = Searcher::new(&graph);
    let pairs: usize = match std::env::var("SEARCH_BENCH_PAIRS") {
        Ok(v) => v.parse().expect("SEARCH_BENCH_PAIRS: a number of pairs"),
        Err(_) => 20_000,
    };
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    // Reachable pairs: sampled uniformly, kept when a plan exists.
    let mut reachable = Vec::new();
    while reachable.len() < pairs {
        let (a, b) = (rng.gen_range(0..n), rng.gen_range(0..n));
        if searcher.check_reachable(a, b).is_ok() && searcher.plan(a, b, None).is_ok() {
            reachable.push((a, b));
        }
    }
    let uniform: Vec<(u32, u32)> = (0..pairs)
        .map(|_| (rng.gen_range(0..n), rng.gen_range(0..n)))
        .collect();
    let mut jumped = Graph::open(&path).expect("open graph");
    let jumps = jumped.add_label_jumps(None).is_ok();
    let mut jumping = Searcher::new(&jumped);
    let ways: &[(&str, bool, bool)] = match (graph.has_labels(), jumps) {
        (true, true) => &[
            ("labels", true, false),
            ("jumps", true, true),
            ("labels", true, false),
            ("jumps", true, true),
            ("search", false, false),
        ],
        (true, false) => &[("labels", true, false), ("search", false, false)],
        _ => &[("search", false, false)],
    };
    for &(way, labels, with_jumps) in ways {
        searcher.set_use_labels(labels);
        let searcher = if with_jumps {
            &mut jumping
        } else {
            &mut searcher
        };
        for (name, pairs) in [("reachable", &reachable), ("uniform", &uniform)] {
            let mut times = Vec::with_capacity(pairs.len());
            let mut found = 0usize;
            let mut steps = 0usize;
            for &(a, b) in pairs.iter() {
                let t = Instant::now();
                let r = searcher.plan(a, b, None);
                times.push(t.elapsed().as_secs_f64() * 1e6);
                if let Ok(p) = r {
                    found += 1;
                    steps += p.steps();
                }
            }
            times.sort_by(f64::total_cmp);
            println!(
            "{way:>6} {name:>9} pairs: {} queries, {} with a plan (mean {:.1} steps); p50 {:.2} µs, p99 {:.2} µs, p99.9 {:.2} µs, max {:.1} µs",
            pairs.len(), found, steps as f64 / found.max(1) as f64,
            percentile(&times, 0.5), percentile(&times, 0.99), percentile(&times, 0.999), times[times.len() - 1]
        );
        }
    }
}
