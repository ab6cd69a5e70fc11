//! Plans on a real graph (the tetrahedron, edges by brute force) against a plain BFS.

use crate::common;
use planner_core::graph_file::{write_graph, Graph, GraphData, WriteSummary};
use planner_core::pipeline::{build, Built, EdgeMethod, Quiet};
use planner_core::search::{plan_bfs_reference, PlanError, Searcher};
use planner_core::Polyhedron;
use rand::{Rng, SeedableRng};

/// `built` written with the default options (labels included) into a temporary directory
/// that lives as long as the returned guard.
fn written(built: &Built) -> (tempfile::TempDir, Graph, WriteSummary) {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("test.graph");
    let data = GraphData {
        meta: &built.meta,
        configs: &built.enumeration.configs,
        edges: &built.edges,
    };
    let summary = write_graph(&path, &data).expect("write");
    let graph = Graph::open(&path).expect("open");
    (dir, graph, summary)
}

#[test]
fn plans_on_the_brute_force_graph_are_shortest_and_valid() {
    let g = common::gripper(3, 10.0, 20);
    let built = build(
        &Polyhedron::bundled(),
        &g,
        ("bundled", "test"),
        EdgeMethod::Brute,
        &Quiet,
    );
    let (_dir, graph, _) = written(&built);
    assert_eq!(graph.num_edges(), built.edges.len());
    let n = graph.num_configs() as u32;
    let mut searcher = Searcher::new(&graph);
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let (mut found, mut longest) = (0, 0);
    for i in 0..4000 {
        // Half the pairs from one weak component, so reachable ones are common.
        let a = rng.gen_range(0..n);
        let b = if i % 2 == 0 {
            let succ = graph.successors(a);
            if succ.is_empty() {
                rng.gen_range(0..n)
            } else {
                plan_walk(&graph, a, &mut rng)
            }
        } else {
            rng.gen_range(0..n)
        };
        let reference = plan_bfs_reference(&graph, a, b);
        match (searcher.plan(a, b, None), reference) {
            (Ok(plan), Some(want)) => {
                assert_eq!(plan.path.len(), want.len(), "{a}->{b}: not shortest");
                assert_eq!(
                    (plan.path[0], *plan.path.last().expect("non-empty")),
                    (a, b)
                );
                for w in plan.path.windows(2) {
                    assert!(
                        built.edges.binary_search(&(w[0], w[1])).is_ok(),
                        "{a}->{b}: {w:?} is no edge"
                    );
                }
                found += 1;
                longest = longest.max(plan.steps());
            }
            (Err(PlanError::Unreachable(_)), None) => {}
            (got, want) => panic!("{a}->{b}: search {got:?}, reference {want:?}"),
        }
    }
    assert!(
        found > 1000 && longest >= 3,
        "only {found} reachable pairs, longest {longest}"
    );
}

/// A configuration a few random edges downstream of `a`.
fn plan_walk(graph: &Graph, a: u32, rng: &mut rand::rngs::StdRng) -> u32 {
    let mut v = a;
    for _ in 0..rng.gen_range(1..8) {
        let s = graph.successors(v);
        if s.is_empty() {
            break;
        }
        v = s[rng.gen_range(0..s.len())];
    }
    v
}

/// On the whole default graph, plans read off the distance labels are real paths exactly
/// as long as BFS distances, for every target of sampled sources, and agree in length
/// with the bidirectional search on sampled pairs.
#[test]
fn distance_labels_agree_with_bfs_on_the_default_graph() {
    // The shared default graph, written here with its labels (about 8 s on two cores).
    let (dir, graph, summary) = written(&common::default_graph().built);
    assert_eq!(summary.labels_skipped, None, "the default graph has labels");
    assert!(graph.has_labels() && graph.num_label_entries() as u64 == summary.label_entries);
    let (reachable, longest) = labels_against_bfs(&dir.path().join("test.graph"), 30);
    assert!(
        reachable > 10_000 && longest >= 9,
        "{reachable} reachable, longest {longest}"
    );
}

/// [`distance_labels_agree_with_bfs_on_the_default_graph`] on the graph file named by
/// `PLANNER_CHECK_GRAPH`, written with labels (say, for a larger grid: `cargo test
/// --profile ci -p planner-core --test it -- --ignored labels_agree_with_bfs_on_a_given`).
/// Fails without it, so that it cannot pass by checking nothing.
#[test]
#[ignore = "needs PLANNER_CHECK_GRAPH, a graph file with labels"]
fn labels_agree_with_bfs_on_a_given_graph() {
    let path = std::env::var_os("PLANNER_CHECK_GRAPH").expect("PLANNER_CHECK_GRAPH");
    let graph = Graph::open(std::path::Path::new(&path)).expect("open");
    assert!(graph.has_labels(), "{path:?} has no labels");
    drop(graph);
    let (reachable, longest) = labels_against_bfs(std::path::Path::new(&path), 10);
    eprintln!("{path:?}: {reachable} reachable pairs checked, the longest {longest} steps");
    assert!(reachable > 0, "no reachable pair among the sampled sources");
}

/// Every target of `sources` sampled sources of the graph file at `path`: the labels'
/// plan is a path as long as the BFS distance (or there is none, and BFS reaches nothing
/// either), read with label jumps it is the same plan, read off the labels (not found by
/// the search a failed walk falls back to), and every 97th agrees in length with the
/// bidirectional search. Returns the reachable pairs checked and the longest plan.
fn labels_against_bfs(path: &std::path::Path, sources: usize) -> (usize, usize) {
    let graph = &Graph::open(path).expect("open");
    let mut jumped = Graph::open(path).expect("open");
    jumped.add_label_jumps(None).expect("label jumps");
    let mut jumping = Searcher::new(&jumped);
    let n = graph.num_configs();
    let mut labels = Searcher::new(graph);
    let mut search = Searcher::new(graph);
    search.set_use_labels(false);
    let mut rng = rand::rngs::StdRng::seed_from_u64(17);
    let (mut reachable, mut longest) = (0usize, 0usize);
    for _ in 0..sources {
        let s = rng.gen_range(0..n as u32);
        // BFS distances from s.
        let mut dist = vec![u32::MAX; n];
        dist[s as usize] = 0;
        let mut queue = std::collections::VecDeque::from([s]);
        while let Some(u) = queue.pop_front() {
            for &v in graph.successors(u) {
                if dist[v as usize] == u32::MAX {
                    dist[v as usize] = dist[u as usize] + 1;
                    queue.push_back(v);
                }
            }
        }
        for t in 0..n as u32 {
            match (labels.plan(s, t, None), dist[t as usize]) {
                (Ok(p), d) if d != u32::MAX => {
                    assert_eq!(p.steps(), d as usize, "{s} -> {t}");
                    assert_eq!((p.path[0], *p.path.last().expect("non-empty")), (s, t));
                    assert!(p
                        .path
                        .windows(2)
                        .all(|w| graph.successors(w[0]).binary_search(&w[1]).is_ok()));
                    let mut shown = None;
                    let q = jumping.plan_with(s, t, None, |p| shown = Some(p.to_vec()));
                    assert_eq!(q.as_ref(), Ok(&p), "{s} -> {t} with jumps");
                    assert!(
                        s == t || shown.as_ref() == Some(&p.path),
                        "{s} -> {t}: read off"
                    );
                    reachable += 1;
                    longest = longest.max(p.steps());
                    if reachable % 97 == 0 {
                        let q = search.plan(s, t, None).expect("the search finds it too");
                        assert_eq!(q.steps(), p.steps(), "{s} -> {t}: search and labels");
                    }
                }
                (Err(PlanError::Unreachable(_)), u32::MAX) => {}
                (got, d) => panic!("{s} -> {t}: labels {got:?}, BFS distance {d}"),
            }
        }
    }
    (reachable, longest)
}
